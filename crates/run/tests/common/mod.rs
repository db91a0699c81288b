//! What the run format's test files share: a small cart-pole run's networks and header.
#![allow(dead_code)]

use nn::{Activation, MlpSpec};
use run::{Head, Role};

pub fn nets() -> run::Networks {
    let spec = |layers: Vec<usize>, out, head| run::Net {
        mlp: MlpSpec {
            layers,
            hidden_activation: Activation::Tanh,
            output_activation: out,
            output_scale: 1.0,
        },
        bias: true,
        head,
    };
    run::Networks {
        critic: spec(vec![5, 3, 1], Activation::Identity, Head::Linear),
        actor: spec(vec![4, 2, 1], Activation::Tanh, Head::Tanh),
    }
}

/// A cart-pole run with a cost critic and a deterministic actor (the ADHDP form).
pub fn header() -> run::Header {
    run::Header {
        algorithm: "adhdp".into(),
        plant: plants::Plant::preset("cartpole-discrete"),
        environment: None,
        config: serde_json::json!({"x": 1}),
        seed: Some(7),
        analysis: run::Analysis {
            networks: nets(),
            snapshots: Role::named(&[Role::Critic, Role::Actor]),
            gamma: 0.95,
            state_dim: 4,
            action: run::ActionSpace::symmetric(1, 1.0, 1.0),
            signal: run::Signal::Cost,
            signal_divisor: 1.0,
            dtype: run::Dtype::F64,
            dt: Some(0.02),
            learning_starts: 0,
            critic_loss: run::CriticLoss::td(vec![Role::Critic], 1.0),
            actor_loss: run::ActorLoss::CriticValue {
                critic: Role::Critic,
                sign: 1.0,
                probe: run::Probe::Trace,
            },
            labels: Default::default(),
        },
    }
}

/// A run of `episodes` three-step episodes, a snapshot and a checkpoint after each.
pub fn write_run(dir: &std::path::Path, episodes: u64) -> run::RunWriter {
    let n = nets();
    let (pc, pa) = (n.critic.n_params(), n.actor.n_params());
    let mut w = run::RunWriter::create(dir, header()).unwrap();
    for ep in 1..=episodes {
        for s in 0..3u64 {
            let step = (ep - 1) * 3 + s + 1;
            w.log_step(step, ep, 0.1 * step as f64, 0.01, -0.5, 0.0, &[1.0 / 3.0])
                .unwrap();
        }
        w.log_episode(ep, 3, 0.0, false, 0.01).unwrap();
        let c: Vec<f64> = (0..pc).map(|i| i as f64 + ep as f64).collect();
        let a: Vec<f64> = (0..pa).map(|i| -(i as f64) * 0.5 - ep as f64).collect();
        w.snapshot(ep * 3, ep, &[("critic", &c), ("actor", &a)])
            .unwrap();
        w.checkpoint().unwrap();
    }
    w
}
