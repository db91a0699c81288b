//! Learners that train controllers and write runs (`rlscape-run/1`). Analysis never imports
//! this crate: it reads the runs.

pub mod adhdp;
pub mod config;
pub mod sac;

pub use adhdp::{train, AdhdpConfig, Progress, TrainOutcome};
pub use config::{Config, ConfigError};
