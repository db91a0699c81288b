//! `rlscape robustness` (issue 13, part 3): at size 0 every sampled plant is the nominal one, so
//! each flies as training's own evaluation did; draws are the same for any thread count; bad
//! requests are refused before anything is written, the thesis's chapter-2 inertia (no rigid
//! body's) among them.

#[allow(dead_code)] // the Slurm helpers serve other test files
mod common;

use common::{ok, rlscape};

fn json(p: &std::path::Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(p).unwrap()).unwrap()
}

/// A physical inertia for the chapter-2 spacecraft (its own breaks the triangle inequality).
const BODY: &str = "plant.inertia=[[1.0, 0.1, 0.1], [0.1, 0.8, 0.1], [0.1, 0.1, 0.9]]";

fn trained(dir: &std::path::Path, config: &str, episodes: &str, sets: &[&str]) {
    let cfg = format!("{}/../../configs/{config}", env!("CARGO_MANIFEST_DIR"));
    let ep = format!("adhdp.episodes={episodes}");
    let mut a = vec![
        "train",
        &cfg,
        "--out",
        dir.to_str().unwrap(),
        "--set",
        &ep,
        "--set",
        "record.reference_episodes=[]",
        "--no-figures",
    ];
    for s in sets {
        a.extend(["--set", s]);
    }
    ok(&a);
}

#[test]
fn at_size_zero_every_plant_flies_as_the_evaluation_did_and_draws_keep_their_bits() {
    let t = tempfile::tempdir().unwrap();
    for (config, episodes, sets) in [
        ("ch2-adhdp-spacecraft.toml", "3", vec![BODY]),
        ("ch4-adhdp-basic.toml", "2", vec![]),
    ] {
        let run = t.path().join(config);
        trained(&run, config, episodes, &sets);
        let r = run.to_str().unwrap();
        let go = |threads: &str, out: &std::path::Path| {
            ok(&[
                "--threads",
                threads,
                "robustness",
                r,
                "--out",
                out.to_str().unwrap(),
                "--plants",
                "12",
                "--sizes",
                "0,20",
                "--horizon",
                "300",
            ]);
            std::fs::read(out.join("robustness.safetensors")).unwrap()
        };
        let (a, b) = (
            t.path().join(format!("{config}-a")),
            t.path().join(format!("{config}-b")),
        );
        assert_eq!(go("1", &a), go("2", &b), "{config}: one thread and two");
        let j = json(&a.join("robustness.json"));
        let s0 = &j["sizes"][0];
        // size 0: twelve copies of the nominal plant, each J̃_H the nominal's
        assert_eq!(s0["j_tilde_h_q10"], s0["j_tilde_h_q90"], "{config}");
        assert_eq!(s0["j_tilde_h_median"], j["nominal_j_tilde_h"]);
        assert_eq!(s0["rejected"], 0);
        // ±20 %: twelve different plants
        let d = run::decode(&a.join("robustness.safetensors")).unwrap();
        let (shape, inertia) = &d.tensors["inertia"];
        assert_eq!(shape, &[2, 12, 3, 3]);
        let nominal: Vec<f64> = j["nominal_inertia"]
            .as_array()
            .unwrap()
            .iter()
            .flat_map(|r| r.as_array().unwrap().iter().map(|v| v.as_f64().unwrap()))
            .collect();
        assert!(inertia[..12 * 9].chunks(9).all(|m| m == nominal.as_slice()));
        assert!(inertia[12 * 9..].chunks(9).all(|m| m != nominal.as_slice()));
        assert!(a.join("robustness.png").is_file());
    }
    // the full-length evaluation at size 0 is train's own: its J̃_H is the summary's
    let run = t.path().join("ch2-adhdp-spacecraft.toml");
    let out = t.path().join("full");
    ok(&[
        "robustness",
        run.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--plants",
        "2",
        "--sizes",
        "0",
    ]);
    let j = json(&out.join("robustness.json"));
    assert_eq!(
        j["nominal_j_tilde_h"],
        json(&run.join("summary.json"))["j_tilde_h"]
    );
}

#[test]
fn bad_requests_are_refused_and_nothing_is_written() {
    let t = tempfile::tempdir().unwrap();
    let sc = t.path().join("sc");
    trained(&sc, "ch2-adhdp-spacecraft.toml", "2", &[BODY]);
    let thesis = t.path().join("thesis");
    trained(&thesis, "ch2-adhdp-spacecraft.toml", "2", &[]);
    let cp = t.path().join("cp");
    trained(&cp, "ch2-adhdp-cartpole.toml", "2", &[]);
    let out = t.path().join("out");
    let o = out.to_str().unwrap();
    for (run, args, says) in [
        (&sc, vec!["--sizes", "0,100"], "--sizes 100"),
        (&sc, vec!["--plants", "0"], "--plants 0"),
        (&sc, vec!["--attitude", "200"], "--attitude 200"),
        (&cp, vec![], "needs a spacecraft plant"),
        // the thesis's J: principal moments 0.079, 0.839, 1.081 (1.081 > 0.918), refused at
        // any size before a flight, where the sampling at ±5 % once redrew forever
        (
            &thesis,
            vec!["--plants", "16"],
            "0.079, 0.839, 1.081 (1.081 > 0.079 + 0.839 breaks the triangle inequality)",
        ),
        (&thesis, vec!["--sizes", "0"], "triangle inequality"),
        (&sc, vec!["--plants", "100000000"], "use at most --plants"),
        (
            &sc,
            vec!["--horizon", "100000000000"],
            "use at most --horizon",
        ),
    ] {
        let mut a = vec!["robustness", run.to_str().unwrap(), "--out", o];
        a.extend(args);
        let p = rlscape(&a);
        let err = String::from_utf8_lossy(&p.stderr);
        assert_eq!(p.status.code(), Some(2), "{a:?}: {err}");
        assert!(
            err.contains(says) && err.trim().lines().count() == 1,
            "{err}"
        );
        assert!(!out.exists());
    }
}
