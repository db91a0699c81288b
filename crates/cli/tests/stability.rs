//! `rlscape stability` (issue 13, part 2): an actor's exact gain (through the network) against
//! central differences of the same policy, the CLI's table, and a bang-bang plant refused.

#[allow(dead_code)] // the Slurm helpers serve other test files
mod common;

use common::{ok, rlscape};

#[test]
fn an_actors_exact_gain_matches_central_differences_and_every_snapshot_is_tabled() {
    let t = tempfile::tempdir().unwrap();
    let dir = t.path().join("run");
    let cfg = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../configs/ch4-adhdp-basic.toml"
    );
    ok(&[
        "train",
        cfg,
        "--out",
        dir.to_str().unwrap(),
        "--set",
        "adhdp.episodes=3",
        "--set",
        "record.reference_episodes=[]",
        "--no-figures",
    ]);
    let r = run::Run::open(&dir).unwrap();
    let plant = r.manifest.plant.clone().unwrap();
    let a = r.analysis().clone();
    for k in [0, r.actor.rows - 1] {
        let w = r.actor.row(k);
        let exact = eval::stability::of_actor(&r, &plant, w).unwrap();
        let act = |x: &[f64]| eval::perf::Policy::of(&a).act(w, x, &mut nn::Workspace::default());
        let fd = eval::stability::linearise(&plant, &act, None).unwrap();
        for (e, f) in exact.jacobian.iter().zip(&fd.jacobian) {
            assert!((e - f).abs() <= 1e-7, "snapshot {k}: {e} vs {f}");
        }
    }
    let out = t.path().join("stab");
    ok(&[
        "stability",
        dir.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let csv = std::fs::read_to_string(out.join("stability.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + r.actor.rows);
    let j: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("stability.json")).unwrap()).unwrap();
    // the last snapshot's J̃_H is the one train's summary reports of the final policy
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(
        j["j_tilde_h"].as_array().unwrap().last().unwrap(),
        &summary["j_tilde_h"]
    );
    assert!(out.join("stability.png").is_file());

    let cp = t.path().join("cp");
    let cfg = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../configs/ch2-adhdp-cartpole.toml"
    );
    ok(&[
        "train",
        cfg,
        "--out",
        cp.to_str().unwrap(),
        "--set",
        "adhdp.episodes=2",
        "--set",
        "record.reference_episodes=[]",
        "--no-figures",
    ]);
    let o = t.path().join("no");
    let p = rlscape(&[
        "stability",
        cp.to_str().unwrap(),
        "--out",
        o.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&p.stderr);
    assert_eq!(p.status.code(), Some(2), "{err}");
    assert!(err.contains("bang-bang"), "{err}");
    assert!(!o.exists());
}
