//! Static figures (PNG and SVG) for rlscape, drawn from plain data — this crate knows nothing of
//! runs or learners. Every function writes `STEM.png` and `STEM.svg` with the bundled DejaVu Sans
//! font (so output does not depend on system fonts), each file written to a temporary name and
//! renamed (missing directories are created). Values that are not finite, or beyond ±1e300, are
//! skipped; a figure with nothing left to draw says "no finite data". `cargo run -p figures
//! --release --example gallery -- DIR` renders a sample of every kind.

mod bars;
mod common;
mod contour;
mod panels;
mod surface;
mod text;

use std::path::Path;

#[derive(Debug, thiserror::Error)]
pub enum FigureError {
    #[error("cannot write figure {path}: {message}")]
    Write { path: String, message: String },
}

/// One named line.
#[derive(Clone, Debug)]
pub struct Series {
    pub name: String,
    pub points: Vec<(f64, f64)>,
}

/// One panel of a stacked figure.
#[derive(Clone, Debug)]
pub struct Panel {
    pub title: String,
    pub y_label: String,
    pub series: Vec<Series>,
    /// log10 y axis (values outside 1e-100..=1e100, e.g. non-positive ones, dropped)
    pub log_y: bool,
}

/// A point on a landscape trajectory.
#[derive(Clone, Debug)]
pub struct PathPoint {
    pub alpha: f64,
    pub beta: f64,
    /// far from the plane (its residual is large): drawn hollow / in another colour
    pub off_plane: bool,
}

/// A loss surface over a regular grid: `loss[i][j]` at (alpha[i], beta[j]). Non-finite values
/// are left blank.
#[derive(Clone, Debug)]
pub struct Surface<'a> {
    pub alpha: &'a [f64],
    pub beta: &'a [f64],
    pub loss: &'a [Vec<f64>],
}

/// Stacked panels sharing an x axis (training curves, state/action histories).
pub fn panels(
    stem: &Path,
    title: &str,
    x_label: &str,
    panels: &[Panel],
) -> Result<(), FigureError> {
    common::save(
        stem,
        &panels::Panels {
            title,
            x_label,
            panels,
        },
    )
}

/// 3-D surface of the landscape (log-free, raw values), title as given.
pub fn surface_3d(stem: &Path, title: &str, surface: &Surface) -> Result<(), FigureError> {
    common::save(stem, &surface::Surface3d { title, surface })
}

/// 2-D filled contour (with isolines) of the landscape, the optimisation path overlaid with
/// start, middle and end marked (legend), off-plane points drawn distinctly.
pub fn contour_2d(
    stem: &Path,
    title: &str,
    surface: &Surface,
    path: &[PathPoint],
) -> Result<(), FigureError> {
    common::save(
        stem,
        &contour::Contour {
            title,
            surface,
            path,
        },
    )
}

/// Bar-like plot of one value per episode (e.g. steps survived per episode).
pub fn per_episode_bars(
    stem: &Path,
    title: &str,
    y_label: &str,
    values: &[f64],
) -> Result<(), FigureError> {
    common::save(
        stem,
        &bars::Bars {
            title,
            y_label,
            values,
        },
    )
}
