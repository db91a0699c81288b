//! `rlscape report`'s work, for the binary and the Python package alike.

use crate::{outputs_error, writable_out};
use anyhow::Result;
use std::path::{Path, PathBuf};

/// The offline page of `runs` side by side in `out` (report.html, plotly.min.js, and with `gif`
/// each run's movie as movie-K.gif): the runs and the grid are checked before plotly.js is
/// fetched or anything written. Returns the movies written, then the page.
pub fn report(
    runs: &[PathBuf],
    out: &Path,
    grid: usize,
    gif: bool,
    progress: &dyn Fn(usize, &str),
) -> Result<(Vec<PathBuf>, PathBuf)> {
    let runs: Vec<outputs::report::Entry> = runs
        .iter()
        .map(|r| outputs::report::Entry {
            name: r.display().to_string(),
            run: r.clone(),
            built: None,
        })
        .collect();
    outputs::report::check(&runs, grid).map_err(outputs_error)?;
    writable_out(out)?;
    let plotly = outputs::report::plotly().map_err(outputs_error)?;
    let movies =
        outputs::report::write(&runs, out, grid, &plotly, gif, progress).map_err(outputs_error)?;
    Ok((movies, out.join("report.html")))
}
