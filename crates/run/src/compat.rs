//! Reading `rlscape-run/1` runs. A /1 manifest named its algorithm ("adhdp" or "sac") instead of
//! describing its losses; this is the one place that turns that name into the `analysis`
//! section the two trainers of that format implied, so the rest of rlscape reads a /1 run as it
//! reads a /2 one. (A test pins it to what today's trainers write for the same configs.)

use crate::analysis::*;
use crate::{Manifest, Status, Writer};
use nn::MlpSpec;
use serde::Deserialize;

/// `run.json` as rlscape-run/1 wrote it.
#[derive(Deserialize)]
struct ManifestV1 {
    format: String,
    status: Status,
    diverged_at_step: Option<u64>,
    algorithm: String,
    plant: plants::Plant,
    config: serde_json::Value,
    seed: u64,
    networks: NetworksV1,
    rlscape_version: String,
    started: String,
    finished: Option<String>,
    #[serde(default)]
    divergence_reason: Option<String>,
    #[serde(default)]
    steps_logged: u64,
    #[serde(default)]
    episodes_logged: u64,
    #[serde(default)]
    snapshots: u64,
    #[serde(default)]
    references: Vec<String>,
    #[serde(default)]
    writer: Option<Writer>,
}

#[derive(Deserialize)]
struct NetworksV1 {
    critic: MlpSpec,
    actor: MlpSpec,
}

/// The /1 manifest `v` as a /2 manifest (its `format` still says /1).
pub(crate) fn manifest_from_v1(v: serde_json::Value) -> Result<Manifest, String> {
    let m: ManifestV1 = serde_json::from_value(v).map_err(|e| e.to_string())?;
    let analysis = analysis_from_v1(&m.algorithm, &m.config, &m.plant, m.networks)?;
    Ok(Manifest {
        format: m.format,
        status: m.status,
        diverged_at_step: m.diverged_at_step,
        divergence_reason: m.divergence_reason,
        algorithm: m.algorithm,
        plant: Some(m.plant),
        environment: None,
        config: m.config,
        seed: Some(m.seed),
        analysis,
        rlscape_version: m.rlscape_version,
        started: m.started,
        finished: m.finished,
        steps_logged: m.steps_logged,
        episodes_logged: m.episodes_logged,
        snapshots: m.snapshots,
        // a /1 writer rewrote whole files
        appending: false,
        trace_rows: None,
        references: m.references,
        writer: m.writer,
    })
}

fn analysis_from_v1(
    algorithm: &str,
    config: &serde_json::Value,
    plant: &plants::Plant,
    nets: NetworksV1,
) -> Result<Analysis, String> {
    let section = &config[algorithm];
    let num = |key: &str, default: f64| section[key].as_f64().unwrap_or(default);
    let dtype = |default| match section["dtype"].as_str() {
        Some("f32") => Dtype::F32,
        Some("f64") => Dtype::F64,
        _ => default,
    };
    let (m, bound) = (plant.action_dim(), plant.action_bound());
    let critic = Net {
        mlp: nets.critic,
        bias: true,
        head: Head::Linear,
    };
    match algorithm {
        // the chapter-3 trainer: SB3's SAC, the thesis's primary-critic landscape (§3.3.2)
        "sac" => Ok(Analysis {
            networks: Networks {
                critic,
                actor: Net {
                    mlp: nets.actor,
                    bias: true,
                    head: Head::SquashedGaussian {
                        log_std_min: nn::squashed::LOG_STD_MIN,
                        log_std_max: nn::squashed::LOG_STD_MAX,
                    },
                },
            },
            snapshots: Role::named(&[
                Role::Critic,
                Role::Critic2,
                Role::CriticTarget,
                Role::Critic2Target,
                Role::Actor,
                Role::LogAlpha,
            ]),
            gamma: num("gamma", 0.99),
            state_dim: plant.state_dim(),
            action: ActionSpace::symmetric(m, bound, bound),
            signal: Signal::Reward,
            signal_divisor: 1.0,
            dtype: dtype(Dtype::F32),
            dt: Some(plant.dt()),
            learning_starts: section["learning_starts"].as_u64().unwrap_or(0),
            critic_loss: CriticLoss::td(vec![Role::Critic], 1.0),
            actor_loss: ActorLoss::Soft {
                critics: vec![Role::Critic, Role::Critic2],
            },
            labels: sac_labels(),
        }),
        "adhdp" => Ok(Analysis {
            networks: Networks {
                critic: Net {
                    bias: section["biases"].as_bool().unwrap_or(true),
                    ..critic
                },
                actor: Net {
                    mlp: nets.actor,
                    bias: section["biases"].as_bool().unwrap_or(true),
                    head: Head::Tanh,
                },
            },
            snapshots: Role::named(&[Role::Critic, Role::Actor]),
            gamma: num("gamma", 0.95),
            state_dim: plant.state_dim(),
            // the actor's tanh output is scaled to the bound already: policy units are the plant's
            action: ActionSpace::symmetric(m, bound, 1.0),
            signal: Signal::Cost,
            signal_divisor: num("cost_divisor", 1.0),
            dtype: dtype(Dtype::F64),
            dt: Some(plant.dt()),
            learning_starts: 0,
            critic_loss: CriticLoss::td(vec![Role::Critic], 1.0),
            actor_loss: ActorLoss::CriticValue {
                critic: Role::Critic,
                sign: 1.0,
                probe: Probe::Trace,
            },
            labels: adhdp_labels(
                section["critic_loss"].as_str() == Some("huber"),
                num("huber_kappa", 1.0),
            ),
        }),
        other => Err(format!(
            "algorithm `{other}` is not one rlscape-run/1 knew (adhdp, sac)"
        )),
    }
}

/// The figure labels of the chapter-3 SAC trainer's logs (as `agents` writes them).
fn sac_labels() -> Labels {
    Labels {
        td_error: "mean |y − Q₁|".into(),
        critic_loss: "critic loss ½(MSE₁ + MSE₂)".into(),
        actor_signal: "actor loss mean(α log π − min Q)".into(),
    }
}

/// The figure labels of the ADHDP trainer's logs (its critic loss is ½e² or Huber).
fn adhdp_labels(huber: bool, kappa: f64) -> Labels {
    Labels {
        td_error: "TD error e_c".into(),
        critic_loss: if huber {
            format!("critic loss Huber(e_c), κ = {kappa}")
        } else {
            "critic loss ½e_c²".into()
        },
        actor_signal: "actor signal ∂J/∂u".into(),
    }
}
