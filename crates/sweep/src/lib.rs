//! The engine behind `rlscape`: training orchestration (a config trained, its run evaluated
//! and drawn), plans and their parser, the sweep engine (local, `--shard`, `--resume`, Slurm
//! scripts), merging, the sweep statistics, the PD simulator, and the thesis's chapters as
//! plans. The binary parses arguments and calls in here; nothing here parses a command line.
//!
//! Errors are `anyhow` errors; a [`UsageError`] is bad input (the binary exits 2) and an
//! [`Interrupted`] a stop by Ctrl-C or SIGTERM (exit 130), told apart by downcasting.

mod chapter;
mod chapter2;
mod chapter3;
mod chapter4;
mod claims;
mod engine;
mod error;
mod landscapes;
mod mid;
mod page;
pub mod paths;
mod plan;
mod report;
mod results;
mod say;
pub mod simulate;
mod statistics;
pub mod surfaces;
mod table;
pub mod train;

pub use chapter::Mode;
pub use chapter2::chapter2;
pub use chapter3::chapter3;
pub use chapter4::chapter4;
pub use engine::{merge, shard, slurm, sweep};
pub use error::{outputs_error, usage, Interrupted, UsageError};
pub use landscapes::{build_landscape, write_landscape};
pub use paths::{open_run, staged, writable_out};
pub use report::{is_sweep, report, sweep_report};
pub use say::{fmt_opt, progress_bar};
