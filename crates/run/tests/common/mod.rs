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
