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
mod engine;
mod mid;
pub mod paths;
mod plan;
pub mod simulate;
mod statistics;
mod table;
pub mod train;

pub use chapter::Mode;
pub use chapter2::chapter2;
pub use chapter3::chapter3;
pub use chapter4::chapter4;
pub use engine::{merge, shard, slurm, sweep};
pub use paths::{open_run, staged, writable_out};

use anyhow::{Context, Result};
use std::path::Path;

/// Bad input: one line, exit 2.
#[derive(Debug)]
pub struct UsageError(pub String);
impl std::fmt::Display for UsageError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}
impl std::error::Error for UsageError {}

/// Stopped by Ctrl-C or SIGTERM before the work was done: exit 130, with what resumes it.
#[derive(Debug)]
pub struct Interrupted(pub String);
impl std::fmt::Display for Interrupted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "interrupted; {}", self.0)
    }
}
impl std::error::Error for Interrupted {}

pub fn usage(msg: impl Into<String>) -> anyhow::Error {
    UsageError(msg.into()).into()
}

/// Bad input (exit 2) for an error of the outputs crate: its input errors, and a path that
/// cannot be written, which is the caller's to change as well.
pub fn outputs_error(e: outputs::Error) -> anyhow::Error {
    match e {
        outputs::Error::Input(m) | outputs::Error::Output(m) => usage(m),
    }
}

pub fn fmt_opt(v: Option<f64>) -> String {
    v.map(|x| format!("{x:.6}")).unwrap_or_else(|| "n/a".into())
}

/// Open a run and build its landscape (nothing written yet), with a progress bar.
/// `actor`: the actor loss landscape (eq. 4.4) instead of the critic's.
pub fn build_landscape(
    run_dir: &Path,
    opts: &landscape::Options,
    actor: bool,
    bar: bool,
) -> Result<landscape::Landscape> {
    let pb = progress_bar(bar, (opts.grid * opts.grid) as u64, "grid");
    let l = outputs::landscape(run_dir, opts, actor, &|| pb.inc(1)).map_err(outputs_error)?;
    pb.finish_and_clear();
    Ok(l)
}

pub fn write_landscape(l: &landscape::Landscape, out: &Path) -> Result<()> {
    outputs::write_landscape(l, out)
        .map_err(outputs_error)
        .context("writing the landscape")
}

pub fn progress_bar(show: bool, len: u64, what: &str) -> indicatif::ProgressBar {
    if !show {
        return indicatif::ProgressBar::hidden();
    }
    let pb = indicatif::ProgressBar::new(len);
    pb.set_style(
        indicatif::ProgressStyle::with_template("{prefix:>9} [{bar:40}] {pos}/{len} {msg} ({eta})")
            .expect("valid template")
            .progress_chars("=> "),
    );
    pb.set_prefix(what.to_string());
    pb
}
