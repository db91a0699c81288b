//! Learners that train controllers and write runs (`rlscape-run/3`). The algorithm is a type
//! here ([`Algorithm`], one of [`ALGORITHMS`]) and nowhere else: each one writes what its run's
//! analysis needs into the run's analysis section, and analysis reads the runs, never this crate.

pub mod adhdp;
pub mod algorithm;
pub mod config;
pub mod ppo;
pub mod replay;
pub mod sac;
mod section;
pub mod td3;

pub use adhdp::AdhdpConfig;
pub use algorithm::{AlgorithmSpec, Entry, Outcome, Progress, Section};
pub use config::{Algorithm, Config, ConfigError};
pub use sac::SacConfig;

/// Every algorithm `rlscape train` knows, one line each: the only list of them. The config's
/// `algorithm` values, its sections and their errors all come from here.
pub static ALGORITHMS: &[Entry] = &[
    Entry::of::<AdhdpConfig>(),
    Entry::of::<SacConfig>(),
    Entry::of::<td3::Td3Config>(),
    Entry::of::<ppo::PpoConfig>(),
];

use run::{RunError, RunWriter};
use std::sync::atomic::AtomicBool;

/// Train `cfg`'s algorithm, writing the run into `writer` (created with [`Config::header`]).
/// Stops early (status `interrupted`) when `stop` is set; a diverging run is marked `diverged`
/// and its snapshots end at the last finite one.
pub fn train(
    cfg: &Config,
    writer: RunWriter,
    stop: &AtomicBool,
    progress: &mut dyn FnMut(Progress),
) -> Result<Outcome, RunError> {
    cfg.algorithm.spec().train(cfg, writer, stop, progress)
}
