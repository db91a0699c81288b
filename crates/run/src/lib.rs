//! The run directory, format `rlscape-run/1` — the public contract between trainers and analysis.
//!
//! ```text
//! RUN/run.json                    manifest (status, plant, config, networks, how far it got)
//! RUN/snapshots.safetensors       "critic" [N, Pc], "actor" [N, Pa], "step" [N], "episode" [N];
//!                                 SAC adds "critic2", "critic_target", "critic2_target" [N, Pc],
//!                                 "log_alpha" [N]
//! RUN/reference/LABEL.safetensors "states", "actions", "costs" (SAC: "rewards"), "next_states",
//!                                 "next_actions", "dones", "td_targets", optional "episode" [1],
//!                                 "step" [1]; SAC adds "next_noise"
//! RUN/steps.csv                   step, episode, td_error, critic_loss, actor_signal, cost, u1..um
//! RUN/episodes.csv                episode, steps, return, failed, critic_lr
//! RUN/trace.safetensors           optional: "actor_step" [K], "actor" [K, Pa] (actor weights
//!                                 every k steps); "state_step" [S], "states" [S, n], "state_td" [S]
//! ```
//! Whole files are written to a temporary name and renamed, so a killed run never leaves a
//! half-written one; a kill between two renames can leave a file one checkpoint ahead of the
//! manifest, so readers take the manifest's row counts and match reference batches to their
//! snapshot by the episode recorded in them. The two logs grow by appending; `run.json` records how many rows of each were
//! complete at the last checkpoint, and readers take exactly that many — a torn last line from a
//! kill is never read. Analysis depends on this crate, never on the trainer.

mod io;
mod reader;
mod writer;

pub use io::{decode, encode, iso8601_now, write_atomic, Decoded, Tensor, TensorData};
pub use reader::{EpisodeRow, Matrix, Run, StepRow, SAC_CRITICS};
pub use writer::RunWriter;

use nn::MlpSpec;
use serde::{Deserialize, Serialize};

pub const FORMAT: &str = "rlscape-run/1";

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

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Networks {
    pub critic: MlpSpec,
    pub actor: MlpSpec,
}

/// Who is writing a `running` run, so a reader can tell a live run from a killed one.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Writer {
    pub pid: u32,
    pub host: String,
}

/// `run.json`. The fields after `finished` extend the contract (readers of the published
/// fields can ignore them).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    pub format: String,
    pub status: Status,
    pub diverged_at_step: Option<u64>,
    pub algorithm: String,
    pub plant: plants::Plant,
    pub config: serde_json::Value,
    pub seed: u64,
    pub networks: Networks,
    pub rlscape_version: String,
    pub started: String,
    pub finished: Option<String>,
    /// why the run was marked diverged (e.g. "critic loss is NaN")
    #[serde(default)]
    pub divergence_reason: Option<String>,
    /// complete data rows in steps.csv / episodes.csv at the last checkpoint
    #[serde(default)]
    pub steps_logged: u64,
    #[serde(default)]
    pub episodes_logged: u64,
    /// snapshot rows in snapshots.safetensors
    #[serde(default)]
    pub snapshots: u64,
    /// reference batch labels written so far
    #[serde(default)]
    pub references: Vec<String>,
    #[serde(default)]
    pub writer: Option<Writer>,
}

/// A reference batch (SPEC §4): one episode's transitions (ADHDP) or a fixed batch of
/// transitions (SAC) with the TD targets computed at recording from the snapshot taken at the
/// same point. `next_actions` is the action the target bootstraps on at `next_states`, so
/// targets can be recomputed exactly. `costs` holds the stage costs of an ADHDP run and the
/// rewards of a SAC run (stored as "rewards"); SAC actions are in the actor's [−1, 1] units.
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
    /// SAC: the standard-normal draws ε′ [M, m] behind `next_actions` (a′ = tanh(μ + σε′)), so
    /// the soft targets can be recomputed exactly; empty for ADHDP
    pub next_noise: Vec<f64>,
}

impl ReferenceBatch {
    pub fn len(&self) -> usize {
        self.costs.len()
    }
    pub fn is_empty(&self) -> bool {
        self.costs.is_empty()
    }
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
}

/// Errors name the file and say what to do.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error("{path}: {message}")]
    File { path: String, message: String },
    #[error("{path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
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
            source,
        }
    }
}
