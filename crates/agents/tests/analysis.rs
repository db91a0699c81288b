//! The analysis section each trainer writes (`rlscape-run/2`) against the one a reader derives
//! for an `rlscape-run/1` run of the same config: a /1 run must be analysed exactly as the
//! trainer that wrote it would describe it today.

use agents::Config;

/// The run.json `rlscape train` wrote in format /1 for `cfg` (its published fields).
fn v1_manifest(cfg: &Config) -> String {
    let nets = cfg.networks();
    serde_json::json!({
        "format": "rlscape-run/1",
        "status": "complete",
        "diverged_at_step": null,
        "algorithm": cfg.algorithm.name(),
        "plant": cfg.plant,
        "config": cfg.to_json(),
        "seed": cfg.seed,
        "networks": {"critic": nets.critic.mlp, "actor": nets.actor.mlp},
        "rlscape_version": "0.1.0",
        "started": "2026-12-01T00:00:00Z",
        "finished": "2026-12-01T00:00:01Z",
        "snapshots": 3,
    })
    .to_string()
}

#[test]
fn every_preset_reads_from_format_1_with_the_analysis_its_trainer_writes() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs");
    let mut presets: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    presets.sort();
    assert!(presets.len() >= 11, "{presets:?}");
    let mut seen = std::collections::BTreeSet::new();
    for p in &presets {
        let text = std::fs::read_to_string(p).unwrap();
        // the presets as they are, and in the other precision
        let base = Config::from_toml(&text, &[]).unwrap();
        let other = format!(
            "{}.dtype=\"{}\"",
            base.algorithm.name(),
            if base.analysis().dtype == run::Dtype::F32 {
                "f64"
            } else {
                "f32"
            }
        );
        for cfg in [base, Config::from_toml(&text, &[other]).unwrap()] {
            let written = cfg.analysis();
            written.validate().unwrap();
            let v1 = run::Manifest::from_json(&v1_manifest(&cfg));
            // format /1 knew ADHDP and SAC; an algorithm added since has no /1 runs to read
            if !["adhdp", "sac"].contains(&cfg.algorithm.name()) {
                let e = v1.err().unwrap().to_string();
                assert!(e.contains("is not one rlscape-run/1 knew"), "{e}");
                continue;
            }
            let read = v1.unwrap().analysis;
            assert_eq!(read, written, "{}", p.display());
            seen.insert((
                serde_json::to_string(&written.actor_loss).unwrap(),
                written.labels.critic_loss.clone(),
                written.networks.actor.bias,
                written.signal_divisor.to_bits(),
            ));
        }
    }
    // the presets cover both actor losses, Huber and ½e², bias-free nets and cost scaling
    assert!(seen.len() >= 4, "{seen:?}");
}

#[test]
fn the_analysis_says_what_each_trainer_optimises() {
    let sac = Config::from_toml(
        include_str!("../../../configs/ch3-sac-spacecraft.toml"),
        &[],
    )
    .unwrap()
    .analysis();
    // the thesis's SAC landscape is of the primary critic alone (§3.3.2)
    assert_eq!(sac.critic_loss.critics, vec![run::Role::Critic]);
    assert_eq!(sac.signal, run::Signal::Reward);
    assert!(matches!(
        sac.actor_loss,
        run::ActorLoss::Soft { ref critics } if critics.len() == 2
    ));
    // the plant sees u = 5 a for a ∈ [−1, 1]
    assert_eq!(sac.action.apply(&[0.5, -1.0, 0.0]), vec![2.5, -5.0, 0.0]);
    assert_eq!(sac.action.high, vec![5.0; 3]);
    let ch4 = Config::from_toml(
        include_str!("../../../configs/ch4-adhdp-stabilizers-tps.toml"),
        &[],
    )
    .unwrap()
    .analysis();
    // eq. 4.8's cost scaling 1/10, and the actor's tanh output already in N·m
    assert_eq!(ch4.signal_divisor, 10.0);
    assert_eq!(ch4.action.apply(&[0.25, -0.5, 0.0]), vec![0.25, -0.5, 0.0]);
    assert_eq!(ch4.networks.actor.mlp.output_scale, 0.5);
    assert!(matches!(
        ch4.actor_loss,
        run::ActorLoss::CriticValue { sign, .. } if sign == 1.0
    ));
}
