//! Run headers for the synthetic runs of these tests: the analysis section of a deterministic
//! actor with one cost critic (the ADHDP form) or of a squashed-Gaussian actor with twin
//! critics (the SAC form), written out here so each test says what its run is.

#![allow(dead_code)]

use nn::MlpSpec;
use run::{ActionSpace, Analysis, Head, Net, Role};

fn net(mlp: MlpSpec, head: Head) -> Net {
    Net {
        mlp,
        bias: true,
        head,
    }
}

/// A deterministic tanh actor bounded by its output scale, one cost critic J(x, u) matched to
/// the frozen targets, the actor loss of eq. 4.4 over the trace's states; no plant.
pub fn cost_critic(critic: MlpSpec, actor: MlpSpec) -> run::Header {
    let (n, m, bound) = (actor.n_inputs(), actor.n_outputs(), actor.output_scale);
    header(Analysis {
        networks: run::Networks {
            critic: net(critic, Head::Linear),
            actor: net(actor, Head::Tanh),
        },
        snapshots: Role::named(&[Role::Critic, Role::Actor]),
        gamma: 0.95,
        state_dim: n,
        action: ActionSpace::symmetric(m, bound, 1.0),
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
    })
}

/// A squashed-Gaussian actor ([n, ..., 2m]) with twin reward critics, their targets and log α;
/// the match loss of the critics in `match_critics` with `coefficient`, SB3's soft actor loss.
pub fn soft(
    critic: MlpSpec,
    actor: MlpSpec,
    match_critics: &[Role],
    coefficient: f64,
) -> run::Header {
    let (n, m) = (actor.n_inputs(), actor.n_outputs() / 2);
    header(Analysis {
        networks: run::Networks {
            critic: net(critic, Head::Linear),
            actor: net(
                actor,
                Head::SquashedGaussian {
                    log_std_min: -20.0,
                    log_std_max: 2.0,
                },
            ),
        },
        snapshots: Role::named(&[
            Role::Critic,
            Role::Critic2,
            Role::CriticTarget,
            Role::Critic2Target,
            Role::Actor,
            Role::LogAlpha,
        ]),
        gamma: 0.99,
        state_dim: n,
        action: ActionSpace::symmetric(m, 2.0, 2.0),
        signal: run::Signal::Reward,
        signal_divisor: 1.0,
        dtype: run::Dtype::F64,
        dt: None,
        learning_starts: 0,
        critic_loss: run::CriticLoss::td(match_critics.to_vec(), coefficient),
        actor_loss: run::ActorLoss::Soft {
            critics: vec![Role::Critic, Role::Critic2],
        },
        labels: Default::default(),
    })
}

pub fn header(analysis: Analysis) -> run::Header {
    run::Header {
        algorithm: "test".into(),
        plant: None,
        environment: Some("a synthetic run".into()),
        config: serde_json::Value::Null,
        seed: None,
        analysis,
    }
}

/// A tanh MLP by hand, independent of `nn`: per layer weight [out, in] row-major then bias;
/// output tanh or linear, times `scale`.
pub fn mlp(layers: &[usize], out_tanh: bool, scale: f64, w: &[f64], x: &[f64]) -> Vec<f64> {
    let mut a = x.to_vec();
    let mut off = 0;
    for l in 0..layers.len() - 1 {
        let (ni, no) = (layers[l], layers[l + 1]);
        let last = l + 2 == layers.len();
        a = (0..no)
            .map(|o| {
                let z =
                    w[off + ni * no + o] + (0..ni).map(|i| w[off + o * ni + i] * a[i]).sum::<f64>();
                if !last || out_tanh {
                    z.tanh()
                } else {
                    z
                }
            })
            .collect();
        off += (ni + 1) * no;
    }
    a.iter().map(|v| v * scale).collect()
}
