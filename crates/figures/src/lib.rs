//! Static figures (PNG and SVG) for rlscape, drawn from plain data — this crate knows nothing of
//! runs or learners. Every function writes `STEM.png` and `STEM.svg` with the bundled DejaVu Sans
//! font (so output does not depend on system fonts), each file written to a temporary name and
//! renamed (missing directories are created). Values that are not finite, or beyond ±1e300, are
//! skipped; a figure with nothing left to draw says "no finite data". `cargo run -p figures
//! --release --example gallery -- DIR` renders a sample of every kind.

mod axis;
mod bars;
mod common;
mod contour;
mod curve;
#[doc(hidden)]
pub mod gallery;
mod labels;
mod legend;
pub mod lint;
mod panels;
mod scatter;
mod space;
mod strip;
mod stroke;
mod surface;
mod text;
mod title;

use std::path::Path;

pub use text::text_width;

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
    panels_with(stem, title, x_label, panels, XAxis::default())
}

/// How the x axis of [`panels_with`] is drawn.
#[derive(Clone, Copy, Debug, Default)]
pub struct XAxis {
    /// log10 (points at x ≤ 0 dropped): for a run whose learning is in its first percent
    pub log: bool,
    /// each panel its own x range, ticks and name (panels whose data stop at very different
    /// x: runs that fail early beside runs that go on), instead of one shared range
    pub per_panel: bool,
}

/// [`panels`] with the x axis drawn as `x` says.
pub fn panels_with(
    stem: &Path,
    title: &str,
    x_label: &str,
    panels: &[Panel],
    x: XAxis,
) -> Result<(), FigureError> {
    common::save(
        stem,
        &panels::Panels {
            title,
            x_label,
            panels,
            x,
        },
    )
}

/// 3-D surface of the landscape (log-free, raw values), title as given.
pub fn surface_3d(stem: &Path, title: &str, surface: &Surface) -> Result<(), FigureError> {
    surface_3d_with(stem, title, surface, &[], false)
}

/// [`surface_3d_with`] of a value that is not a loss (`value` names its axis: "return", ...),
/// linear; the path's heights are each snapshot's own value (a return surface: the return of
/// the snapshot's own policy, which lies off the plane), not the surface's under it.
pub fn surface_3d_of(
    stem: &Path,
    title: &str,
    surface: &Surface,
    path: &[(f64, f64, f64)],
    value: &str,
) -> Result<(), FigureError> {
    common::save(
        stem,
        &surface::Surface3d {
            title,
            surface,
            path,
            path_name: &format!("path, at each snapshot's own {value}"),
            z_name: value,
            z_axis: value,
        },
    )
}

/// [`surface_3d`] with the optimisation path drawn on it (`path`: α, β and the plane's loss
/// there, the last point the reference, marked), and with `log`, of log₁₀ loss (cells with a
/// loss ≤ 0 left blank): for a landscape whose walls are decades above its floor, where the
/// linear surface shows only the walls.
pub fn surface_3d_with(
    stem: &Path,
    title: &str,
    surface: &Surface,
    path: &[(f64, f64, f64)],
    log: bool,
) -> Result<(), FigureError> {
    let z = |v: f64| match (log, v > 0.0) {
        (false, _) => v,
        (true, true) => v.log10(),
        (true, false) => f64::NAN,
    };
    let loss: Vec<Vec<f64>> = surface
        .loss
        .iter()
        .map(|r| r.iter().map(|&v| z(v)).collect())
        .collect();
    let path: Vec<(f64, f64, f64)> = path.iter().map(|&(a, b, l)| (a, b, z(l))).collect();
    let s = Surface {
        alpha: surface.alpha,
        beta: surface.beta,
        loss: &loss,
    };
    common::save(
        stem,
        &surface::Surface3d {
            title,
            surface: &s,
            path: &path,
            path_name: "path, at the plane's loss",
            z_name: if log { "log₁₀ loss" } else { "loss" },
            z_axis: if log { "log₁₀ loss" } else { "loss" },
        },
    )
}

/// 2-D filled contour (with isolines) of the landscape, the optimisation path overlaid with
/// start, middle and end marked (legend), off-plane points drawn distinctly.
pub fn contour_2d(
    stem: &Path,
    title: &str,
    surface: &Surface,
    path: &[PathPoint],
) -> Result<(), FigureError> {
    let marks = ContourMarks {
        value: "loss",
        off_plane: "far from plane",
        basin: None,
        epsilon: None,
        levels: None,
        points: None,
        axes: None,
    };
    contour_2d_with(stem, title, surface, path, &marks)
}

/// What a contour can show of the indices beside the path.
pub struct ContourMarks<'a> {
    /// the colour bar's name for the values ("loss", "return", ...)
    pub value: &'a str,
    /// the legend's name for the off-plane points (say what "far" is)
    pub off_plane: &'a str,
    /// the basin's boundary: the isoline at this loss, drawn and named with its ρ (eq. 2.12)
    pub basin: Option<(f64, f64)>,
    /// the sharpness ring's radius ε around the reference (eq. 2.11), in plane units
    pub epsilon: Option<f64>,
    /// the colour bands' bounds `[min, levels…, max]`, when several contours share one scale
    /// (a movie's frames; [`contour_levels`] of all their losses); else the surface's own
    pub levels: Option<&'a [f64]>,
    /// named points drawn as crosses (a gradient scan's cliffs)
    pub points: Option<(&'a str, &'a [(f64, f64)])>,
    /// the x and y axes' names, when they are not the plane's α and β
    pub axes: Option<(&'a str, &'a str)>,
}

/// The bounds `[min, isoline levels…, max]` a contour of these losses draws (log-spaced over
/// decades, else quantiles when most sit near the minimum, else even): pass them as
/// [`ContourMarks::levels`] to draw several surfaces on one scale.
pub fn contour_levels(losses: impl IntoIterator<Item = f64>) -> Vec<f64> {
    contour::bounds(losses.into_iter().filter(|v| common::finite(*v)).collect())
}

/// One frame of a landscape movie: a contour as [`contour_2d_with`] draws it.
pub struct ContourFrame<'a> {
    pub title: String,
    pub surface: Surface<'a>,
    pub path: Vec<PathPoint>,
    pub marks: ContourMarks<'a>,
}

/// The frames side by side in one figure under `title` (a return surface beside the losses of
/// the same policies).
pub fn contour_row(stem: &Path, title: &str, frames: &[ContourFrame]) -> Result<(), FigureError> {
    let panels: Vec<contour::Contour> = frames
        .iter()
        .map(|f| contour::Contour {
            title: &f.title,
            surface: &f.surface,
            path: &f.path,
            marks: &f.marks,
        })
        .collect();
    common::save(stem, &contour::Row { title, panels })
}

/// The frames as one looping animated GIF (`path`, written to a temporary name and renamed),
/// `delay_ms` per frame: the landscape movie for slides.
pub fn contour_gif(path: &Path, frames: &[ContourFrame], delay_ms: u32) -> Result<(), FigureError> {
    let figs: Vec<contour::Contour> = frames
        .iter()
        .map(|f| contour::Contour {
            title: &f.title,
            surface: &f.surface,
            path: &f.path,
            marks: &f.marks,
        })
        .collect();
    common::save_gif(path, &figs, delay_ms)
}

/// [`contour_2d`] with the basin boundary, the ε ring and a named off-plane threshold.
pub fn contour_2d_with(
    stem: &Path,
    title: &str,
    surface: &Surface,
    path: &[PathPoint],
    marks: &ContourMarks,
) -> Result<(), FigureError> {
    common::save(
        stem,
        &contour::Contour {
            title,
            surface,
            path,
            marks,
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
    bars_of(stem, title, y_label, values, false)
}

/// [`per_episode_bars`] of fractions (saturation): the y axis is [0, 1].
pub fn fraction_per_episode_bars(
    stem: &Path,
    title: &str,
    y_label: &str,
    values: &[f64],
) -> Result<(), FigureError> {
    bars_of(stem, title, y_label, values, true)
}

fn bars_of(
    stem: &Path,
    title: &str,
    y_label: &str,
    values: &[f64],
    fraction: bool,
) -> Result<(), FigureError> {
    common::save(
        stem,
        &bars::Bars {
            title,
            y_label,
            values,
            fraction,
        },
    )
}

/// A curve through `points` = `[x, y, z]` in 3-D (the view of [`surface_3d`]: x and y on the
/// floor, z vertical; axes named by `labels` in that order), coloured viridis from start to end
/// by point order, start and end marked (legend). A point with a non-finite coordinate breaks
/// the curve.
pub fn line_3d(
    stem: &Path,
    title: &str,
    labels: [&str; 3],
    points: &[[f64; 3]],
) -> Result<(), FigureError> {
    common::save(
        stem,
        &curve::Line3d {
            title,
            labels,
            points,
        },
    )
}

/// Points `[x, y, value]` as small discs at (x, y) coloured viridis by `value`, with a colour
/// bar named `color_label`; `log_y` for a log10 y axis (y outside 1e-100..=1e100 dropped).
/// Points with a non-finite value are skipped. Meant for up to some 20 000 points: an SVG shows
/// at most 20 000 discs (evenly spaced, with a note saying so), the PNG all of them.
pub fn scatter_2d(
    stem: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    color_label: &str,
    points: &[[f64; 3]],
    log_y: bool,
) -> Result<(), FigureError> {
    common::save(
        stem,
        &scatter::Scatter2d {
            title,
            x_label,
            y_label,
            color_label,
            points,
            log_y,
        },
    )
}

/// One category of a [`scatter_groups`] figure: its points, its name in the key, its colour
/// (an index into the figures' palette) and whether its markers are rings (else discs).
#[derive(Clone, Debug)]
pub struct Group {
    pub name: String,
    pub points: Vec<(f64, f64)>,
    pub colour: usize,
    pub hollow: bool,
}

/// Points of several categories (settings × outcomes, say), each group its own colour and
/// marker, named in a key beside the plot; the x axis logarithmic when every x is positive and
/// they span three decades or more. Non-finite points are skipped.
pub fn scatter_groups(
    stem: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    groups: &[Group],
) -> Result<(), FigureError> {
    common::save(
        stem,
        &scatter::Groups {
            title,
            x_label,
            y_label,
            groups,
        },
    )
}

/// Points `[x, y, z, value]` as discs in 3-D (the view of [`line_3d`], axes named by `labels`),
/// coloured viridis by `value` with a colour bar named `color_label`, drawn far to near.
/// Points with a non-finite value are skipped; an SVG shows at most 20 000 discs, as in
/// [`scatter_2d`].
pub fn scatter_3d(
    stem: &Path,
    title: &str,
    labels: [&str; 3],
    color_label: &str,
    points: &[[f64; 4]],
) -> Result<(), FigureError> {
    common::save(
        stem,
        &scatter::Scatter3d {
            title,
            labels,
            color_label,
            points,
        },
    )
}

/// One group of a [`strip`] (an outcome, say): its values in each category, drawn as points,
/// and, where it has enough of them to state, their quartiles.
#[derive(Clone, Debug)]
pub struct StripGroup {
    /// its name in the key (with its count, say); a group with no finite value is not named
    pub name: String,
    /// an index into the figures' palette
    pub colour: usize,
    /// rings, else discs
    pub hollow: bool,
    /// `values[k]`: the group's values in category `k`
    pub values: Vec<Vec<f64>>,
    /// `quartiles[k]`: lower quartile, median and upper quartile in category `k`, where stated
    pub quartiles: Vec<Option<[f64; 3]>>,
}

/// Values by category on a categorical x axis (one named tick per category): each group's
/// values as a column of points in its colour. With `joined` (the categories are a series:
/// times of training) each group's medians are joined by a line over its shaded interquartile
/// band; else each category shows the group's median as a short bar. `subtitle` (if not empty)
/// is a second title line. A key beside the plot names the groups that have values.
pub fn strip(
    stem: &Path,
    title: &str,
    subtitle: &str,
    (x_label, y_label): (&str, &str),
    categories: &[String],
    groups: &[StripGroup],
    joined: bool,
) -> Result<(), FigureError> {
    common::save(
        stem,
        &strip::Strip {
            title,
            subtitle,
            x_label,
            y_label,
            categories,
            groups,
            joined,
        },
    )
}
