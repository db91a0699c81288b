//! A run's landscape built with a progress bar, and written.

use crate::error::outputs_error;
use crate::say::progress_bar;
use anyhow::{Context, Result};
use std::path::Path;

/// Open a run and build its landscape (nothing written yet), with a progress bar.
/// `net`: the critic match loss landscape (eq. 2.9) or the actor loss landscape (eq. 4.4).
pub fn build_landscape(
    run_dir: &Path,
    opts: &landscape::Options,
    net: run::NetKind,
    bar: bool,
) -> Result<landscape::Landscape> {
    let pb = progress_bar(bar, (opts.grid * opts.grid) as u64, "grid");
    let l = outputs::landscape(run_dir, opts, net, &|| pb.inc(1)).map_err(outputs_error)?;
    pb.finish_and_clear();
    Ok(l)
}

pub fn write_landscape(l: &landscape::Landscape, out: &Path) -> Result<()> {
    outputs::write_landscape(l, out)
        .map_err(outputs_error)
        .context("writing the landscape")
}
