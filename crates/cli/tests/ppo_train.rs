//! `rlscape train configs/ch3-ppo-spacecraft.toml` end to end: a short PPO run is trained,
//! evaluated and drawn; its evaluation rollout acts with the Gaussian's mean μ(x) of the last
//! snapshot (the run format's deterministic `gaussian` head), clipped to the plant's bound.

#[allow(dead_code)] // the Slurm helpers serve other test files
mod common;
use common::ok;

#[test]
fn a_short_ppo_run_trains_evaluates_and_acts_with_its_mean() {
    let t = tempfile::tempdir().unwrap();
    let dir = t.path().join("ppo");
    let cfg = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../configs/ch3-ppo-spacecraft.toml"
    );
    ok(&[
        "train",
        cfg,
        "--out",
        dir.to_str().unwrap(),
        "--set",
        "ppo.total_steps=4096",
        "--set",
        "ppo.reference_steps=[3000]",
    ]);
    let run = run::Run::open(&dir).unwrap();
    assert_eq!(run.manifest.status, run::Status::Complete);
    assert_eq!(run.step, [0, 2048, 2048, 4096, 4096]);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert!(summary["j_tilde_h"].as_f64().unwrap().is_finite());
    assert!(dir.join("figures").is_dir());
    // the rollout's first action, by hand: μ(x₀) of the last snapshot's policy MLP (tanh hidden
    // layers, the log-std after the MLP's parameters left out), clipped to ±5
    let actor = run.actor.row(run.step.len() - 1);
    let layers = &run.analysis().networks.actor.mlp.layers;
    let plant = run.manifest.plant.as_ref().unwrap();
    let mut h = plant.initial_state();
    let mut off = 0;
    for (l, w) in layers.windows(2).enumerate() {
        let (i, o) = (w[0], w[1]);
        h = (0..o)
            .map(|r| {
                let z = actor[off + i * o + r]
                    + (0..i).map(|c| actor[off + r * i + c] * h[c]).sum::<f64>();
                if l + 2 < layers.len() {
                    z.tanh()
                } else {
                    z
                }
            })
            .collect();
        off += i * o + o;
    }
    assert_eq!(
        off + 3,
        actor.len(),
        "the actor row ends with the 3 log-stds"
    );
    let csv = std::fs::read_to_string(dir.join("rollout.csv")).unwrap();
    let mut lines = csv.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let first: Vec<f64> = lines
        .next()
        .unwrap()
        .split(',')
        .map(|v| v.parse().unwrap())
        .collect();
    for (j, mu) in h.iter().enumerate().take(3) {
        let k = head
            .iter()
            .position(|&c| c == format!("u{}", j + 1))
            .unwrap();
        let want = mu.clamp(-5.0, 5.0);
        assert!(
            (first[k] - want).abs() < 1e-5,
            "u{}: {} vs μ {want}",
            j + 1,
            first[k]
        );
    }
}
