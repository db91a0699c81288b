//! The run directory, format `rlscape-run/3` — the public contract between whatever trains and
//! the analysis (`docs/run-format.md` spells it out tensor by tensor).
//!
//! ```text
//! RUN/run.json                    manifest: status, how far it got, provenance (algorithm, plant
//!                                 or environment, config, seed) and the `analysis` section
//!                                 ([`Analysis`]): networks with heads, snapshot roles, γ, action
//!                                 space, the critic match loss and the actor loss as data
//! RUN/snapshots.safetensors       one [N, P] tensor per snapshot role the analysis names
//!                                 (critic, actor, critic2, critic_target, ...; log_alpha [N]),
//!                                 "step" [N], "episode" [N]
//! RUN/reference/LABEL.safetensors "states", "actions", "costs" or "rewards", "next_states",
//!                                 "next_actions", "dones", "td_targets", optional "episode" [1],
//!                                 "step" [1], "next_noise"
//! RUN/steps.zst                   step, episode, td_error, critic_loss, actor_signal, cost, u1..um:
//!                                 binary columns, zstd-compressed ([`steps_log`]; /1 and /2
//!                                 runs: steps.csv)
//! RUN/episodes.csv                episode, steps, return, failed, critic_lr
//! RUN/trace.safetensors           optional: "actor_step" [K], "actor" [K, Pa] (actor weights
//!                                 every k steps); "state_step" [S], "states" [S, n], "state_td" [S]
//! ```
//! While a run is written its snapshots and trace are appended raw, tensor by tensor, under
//! `RUN/snapshots/` and `RUN/trace/` (`append.rs`), and the two logs are appended too; `run.json`
//! records at each checkpoint how many rows of each were complete, and readers take exactly that
//! many — a torn last row from a kill is never read. So recording N snapshots writes O(N) bytes
//! with flat memory. A finishing writer joins the appended files into the two `.safetensors`
//! files above, then points the manifest at them. Every other file is written whole to a
//! temporary name and renamed, so a killed run never leaves half of one; a reference batch may
//! be a checkpoint behind the manifest, and is matched to its snapshot by the episode or step
//! recorded in it. Runs in the earlier formats are read too: `rlscape-run/2` differs only in its
//! per-step log (`steps.csv`, text), and for `rlscape-run/1` [`compat`] derives the analysis
//! section. Analysis depends on this crate, never on the trainer.

pub mod analysis;
mod append;
mod compat;
mod io;
pub mod limits;
mod reader;
pub mod steps_log;
mod writer;

pub use analysis::{
    ActionSpace, ActorLoss, Analysis, CriticLoss, CriticOf, Dtype, Form, Head, Labels, Net,
    NetKind, Networks, Probe, Role, Signal, Targets, ValueClip,
};
pub use io::{
    decode, encode, iso8601_now, read_tensors, write_atomic, Decoded, Stored, Tensor, TensorData,
    Visit,
};
pub use reader::{
    read_episodes, read_manifest, read_steps, visit_snapshots, visit_trace, EpisodeRow, Matrix,
    Run, StepRow,
};
pub use writer::{Header, RunWriter};

use serde::{Deserialize, Serialize};

pub const FORMAT: &str = "rlscape-run/3";
/// The earlier formats, still read: /2 is /3 with its per-step log as text (`steps.csv`).
pub const FORMAT_V2: &str = "rlscape-run/2";
pub const FORMAT_V1: &str = "rlscape-run/1";
/// The per-step log's file in format /3.
pub const STEPS_LOG: &str = "steps.zst";

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Status {
    Running,
    Complete,
    Diverged,
    Interrupted,
}

impl Status {
    pub fn as_str(self) -> &'static str {
        match self {
            Status::Running => "running",
            Status::Complete => "complete",
            Status::Diverged => "diverged",
            Status::Interrupted => "interrupted",
        }
    }
}

/// Who is writing a `running` run, so a reader can tell a live run from a killed one.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Writer {
    pub pid: u32,
    pub host: String,
}

/// `run.json`. `algorithm`, `plant`, `environment`, `config` and `seed` are provenance, for people
/// and for re-running; analysis reads `analysis` (and `plant`, for what needs a fresh rollout).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    pub format: String,
    pub status: Status,
    pub diverged_at_step: Option<u64>,
    /// why the run was marked diverged (e.g. "critic loss is NaN")
    #[serde(default)]
    pub divergence_reason: Option<String>,
    /// who trained it, in words ("adhdp", "sac", "sb3:TD3", ...); nothing branches on it
    pub algorithm: String,
    /// the plant, when it is one rlscape can step (absent for a Gymnasium environment)
    #[serde(default)]
    pub plant: Option<plants::Plant>,
    /// the environment in words when there is no plant (e.g. "gymnasium:Pendulum-v1")
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub environment: Option<String>,
    pub config: serde_json::Value,
    #[serde(default)]
    pub seed: Option<u64>,
    pub analysis: Analysis,
    pub rlscape_version: String,
    pub started: String,
    pub finished: Option<String>,
    /// complete data rows in the step log / episodes.csv at the last checkpoint
    #[serde(default)]
    pub steps_logged: u64,
    #[serde(default)]
    pub episodes_logged: u64,
    /// complete snapshot rows at the last checkpoint
    #[serde(default)]
    pub snapshots: u64,
    /// the snapshot and trace rows are still in the appended files under `snapshots/` and
    /// `trace/` (a run being written, or killed mid-way); a finished writer joins them into
    /// snapshots.safetensors and trace.safetensors and drops this
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub appending: bool,
    /// complete rows of the trace's groups at the last checkpoint, while appending
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub trace_rows: Option<TraceRows>,
    /// reference batch labels written so far
    #[serde(default)]
    pub references: Vec<String>,
    #[serde(default)]
    pub writer: Option<Writer>,
}

impl Manifest {
    /// Parse `run.json`'s text, in either format (a /1 manifest gets the analysis section its
    /// algorithm implied), and validate its analysis section. Errors say what is wrong in one
    /// line, naming the field.
    pub fn from_json(text: &str) -> Result<Manifest, String> {
        let invalid = |e: String| format!("not a valid rlscape run manifest ({e})");
        let value: serde_json::Value =
            serde_json::from_str(text).map_err(|e| invalid(e.to_string()))?;
        let m: Manifest = match value["format"].as_str() {
            Some(FORMAT | FORMAT_V2) => {
                serde_json::from_value(value).map_err(|e| invalid(e.to_string()))?
            }
            Some(FORMAT_V1) => compat::manifest_from_v1(value).map_err(invalid)?,
            other => {
                return Err(format!(
                    "format is {}; this rlscape reads `{FORMAT}`, `{FORMAT_V2}` and `{FORMAT_V1}`",
                    other.map_or("missing".into(), |f| format!("`{f}`"))
                ))
            }
        };
        m.analysis.validate()?;
        Ok(m)
    }

    /// The per-step log's file name: `steps.zst` in this format, `steps.csv` before it.
    pub fn steps_file(&self) -> &'static str {
        if self.format == FORMAT {
            STEPS_LOG
        } else {
            "steps.csv"
        }
    }

    /// The plant, or an error that says which analysis needs one (`what`, e.g. "J̃_H").
    pub fn plant_for(&self, what: &str) -> Result<&plants::Plant, String> {
        self.plant.as_ref().ok_or_else(|| {
            format!(
                "{what} skipped: the run has no plant rlscape can step ({})",
                self.environment
                    .as_deref()
                    .unwrap_or("no environment named")
            )
        })
    }
}

/// A reference batch (SPEC §4): one episode's transitions (ADHDP) or a fixed batch of
/// transitions (SAC) with the TD targets computed at recording from the snapshot taken at the
/// same point. `next_actions` is the action the target bootstraps on at `next_states`, so
/// targets can be recomputed exactly. `costs` holds the run's signal (stored as "costs" or
/// "rewards", [`Analysis::signal`]); actions are in the policy's units ([`ActionSpace`]).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ReferenceBatch {
    pub state_dim: usize,
    pub action_dim: usize,
    pub states: Vec<f64>,
    pub actions: Vec<f64>,
    pub costs: Vec<f64>,
    pub next_states: Vec<f64>,
    pub next_actions: Vec<f64>,
    pub dones: Vec<f64>,
    pub td_targets: Vec<f64>,
    /// the episode whose end snapshot gave the targets (tensor "episode" [1]; absent in files
    /// from other tools)
    pub episode: Option<u64>,
    /// the training step of the snapshot that gave the targets (tensor "step" [1]; SAC runs)
    pub step: Option<u64>,
    /// the standard-normal draws ε′ [M, m] behind `next_actions` of a squashed-Gaussian actor
    /// (a′ = tanh(μ + σε′)), so soft targets can be recomputed exactly; empty otherwise
    pub next_noise: Vec<f64>,
    /// an on-policy learner's rollout buffer as it had it at that update (PPO, A2C); `None`
    /// for a replay sample or an episode
    pub rollout: Option<Rollout>,
}

/// The columns a rollout buffer adds to its transitions, [M] each, as SB3's `RolloutBuffer` and
/// CleanRL's storage hold them when the update starts.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Rollout {
    /// V(s) of the snapshot that collected the rollout
    pub old_values: Vec<f64>,
    /// log π(a|s) of that snapshot's policy
    pub old_log_probs: Vec<f64>,
    /// the GAE(λ) advantages, unnormalised
    pub advantages: Vec<f64>,
    /// advantages + old_values: the value function's targets
    pub returns: Vec<f64>,
    /// 1 where the sample is the first of an episode
    pub episode_starts: Vec<f64>,
}

impl Rollout {
    /// Tensor names in the batch file, in this order.
    pub const TENSORS: [&'static str; 5] = [
        "old_values",
        "old_log_probs",
        "advantages",
        "returns",
        "episode_starts",
    ];

    pub fn columns(&self) -> [&Vec<f64>; 5] {
        [
            &self.old_values,
            &self.old_log_probs,
            &self.advantages,
            &self.returns,
            &self.episode_starts,
        ]
    }
}

impl ReferenceBatch {
    pub fn len(&self) -> usize {
        self.costs.len()
    }
    pub fn is_empty(&self) -> bool {
        self.costs.is_empty()
    }
}

/// How many rows of each group of the trace were complete at the last checkpoint.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct TraceRows {
    /// "actor_step", "actor"
    pub actor: u64,
    /// "state_step", "states", "state_td"
    pub states: u64,
    /// "peak_step", "peak_states", "peak_td"
    pub peaks: u64,
}

/// What is sampled every few steps besides the episode-end snapshots (SPEC §4): actor weights
/// for the time–TD–actor trajectory, states with their TD error for the state–TD map.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Trace {
    pub actor_step: Vec<u64>,
    /// [K, Pa] row-major
    pub actor: Vec<f64>,
    pub state_step: Vec<u64>,
    /// [S, n] row-major
    pub states: Vec<f64>,
    pub state_td: Vec<f64>,
    /// per bin of `state_every` steps, the step whose |TD| was largest, its state and TD (the
    /// state–TD map: a sample every `state_every` steps misses the peaks it is read for)
    pub peak_step: Vec<u64>,
    /// [B, n] row-major
    pub peak_states: Vec<f64>,
    pub peak_td: Vec<f64>,
}

/// Errors name the file and say what to do.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error("{path}: {message}")]
    File { path: String, message: String },
    // the OS error is in the message and not a `source`: a caller printing the chain would
    // say it twice
    #[error("{path}: {error}")]
    Io { path: String, error: std::io::Error },
}

impl RunError {
    pub(crate) fn file(path: &std::path::Path, message: impl Into<String>) -> Self {
        RunError::File {
            path: path.display().to_string(),
            message: message.into(),
        }
    }
    pub(crate) fn io(path: &std::path::Path, source: std::io::Error) -> Self {
        RunError::Io {
            path: path.display().to_string(),
            error: source,
        }
    }
}
