//! Filled contour map of a loss surface with isolines (marching squares) and the optimisation
//! path on top. Levels are quantiles when the loss is concentrated near its minimum (e.g. spans
//! decades), evenly spaced otherwise; the colour bar shows one band per level interval.

use crate::common::{
    finite, fmt_sig, font, legend, mark, note, padded_range, tick, viridis, ColorBar, DrawResult,
    Figure, Mark, AXIS, NO_DATA, TICK,
};
use crate::labels::{self, Scale};
use crate::stroke::Stroke;
use crate::{PathPoint, Surface};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::ops::Range;

pub(crate) struct Contour<'a> {
    pub title: &'a str,
    pub surface: &'a Surface<'a>,
    pub path: &'a [PathPoint],
    pub marks: &'a crate::ContourMarks<'a>,
}

/// Contours side by side under one title.
pub(crate) struct Row<'a> {
    pub title: &'a str,
    pub panels: Vec<Contour<'a>>,
}

impl Figure for Row<'_> {
    fn size(&self) -> (u32, u32) {
        let (w, h) = (1000, 750);
        (w * self.panels.len().max(1) as u32, h + 50)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        let area = crate::title::titled(root, self.title, 30)?;
        let cells = area.split_evenly((1, self.panels.len().max(1)));
        for (p, cell) in self.panels.iter().zip(&cells) {
            p.draw(cell)?;
        }
        Ok(())
    }
}

const LEVELS: usize = 15;
/// Target raster resolution of the fill along each axis.
const RASTER: usize = 240;

/// `[min, isoline levels strictly between…, max]` of the (finite) `values`: log-spaced when
/// they are positive and span more than a decade (a landscape's walls would otherwise take
/// every level), else at quantiles when most values sit near the minimum, else evenly.
pub(crate) fn bounds(mut values: Vec<f64>) -> Vec<f64> {
    values.sort_by(f64::total_cmp);
    let (Some(&lo), Some(&hi)) = (values.first(), values.last()) else {
        return vec![];
    };
    let median = values[values.len() / 2];
    let decades = lo > 0.0 && hi > 10.0 * lo;
    let skewed = median - lo < 0.1 * (hi - lo);
    let mut out: Vec<f64> = (1..=LEVELS)
        .map(|k| k as f64 / (LEVELS + 1) as f64)
        .map(|q| match (decades, skewed) {
            (true, _) => lo * (hi / lo).powf(q),
            (false, true) => values[(q * (values.len() - 1) as f64).round() as usize],
            (false, false) => lo + q * (hi - lo),
        })
        .filter(|&l| l > lo && l < hi)
        .collect();
    out.dedup();
    out.insert(0, lo);
    out.push(hi);
    out
}

/// Relative float noise of a loss: bounds closer than this times the largest magnitude are one
/// level (a quantile 1e-12 above the minimum drew a band edge of rounding noise).
pub(crate) const NOISE: f64 = 1e-12;

/// The ascending `bounds` with those within [`NOISE`] of the last kept one dropped, the maximum
/// kept as the top bound; one value when all are equal up to noise.
pub(crate) fn merge_noise(bounds: &[f64]) -> Vec<f64> {
    let (Some(&lo), Some(&hi)) = (bounds.first(), bounds.last()) else {
        return vec![];
    };
    let tol = NOISE * lo.abs().max(hi.abs());
    let mut out: Vec<f64> = vec![];
    for &v in bounds {
        if out.last().is_none_or(|&l| v - l > tol) {
            out.push(v);
        }
    }
    if let [_, .., last] = &mut out[..] {
        *last = hi;
    }
    out
}

/// The bounds drawn and their colour bar's labels: [`merge_noise`]d, then, while two
/// neighbouring labels read alike even at the most digits a label shows, the upper one of the
/// pair merged into its band (the maximum stays).
pub(crate) fn labelled(bounds: &[f64]) -> (Vec<f64>, Scale) {
    let mut b = merge_noise(bounds);
    loop {
        let scale = labels::levels(&b);
        let same = scale.labels.windows(2).position(|w| w[0] == w[1]);
        match same {
            Some(i) if b.len() > 2 => {
                b.remove(if i + 2 == b.len() { i } else { i + 1 });
            }
            _ => return (b, scale),
        }
    }
}

/// Marching squares: the isoline segments of `level` over the finite cells of the grid.
fn isoline(s: &Surface, level: f64) -> Vec<[(f64, f64); 2]> {
    let (na, nb) = s.dims();
    let mut segs = vec![];
    for i in 1..na {
        for j in 1..nb {
            let corners =
                [(i - 1, j - 1), (i, j - 1), (i, j), (i - 1, j)].map(|(i, j)| s.node(i, j));
            let [Some(c0), Some(c1), Some(c2), Some(c3)] = corners else {
                continue;
            };
            let c = [c0, c1, c2, c3];
            let above = c.map(|p| p.2 >= level);
            let cross: Vec<(f64, f64)> = (0..4)
                .filter(|&e| above[e] != above[(e + 1) % 4])
                .map(|e| {
                    let (p, q) = (c[e], c[(e + 1) % 4]);
                    let f = (level - p.2) / (q.2 - p.2);
                    (p.0 + f * (q.0 - p.0), p.1 + f * (q.1 - p.1))
                })
                .collect();
            match cross[..] {
                [a, b] => segs.push([a, b]),
                // saddle: edges 0..3 all crossed; the centre value decides which pairs join
                [e0, e1, e2, e3] => {
                    let centre = c.iter().map(|p| p.2).sum::<f64>() / 4.0 >= level;
                    if centre == above[0] {
                        segs.extend([[e0, e1], [e2, e3]]);
                    } else {
                        segs.extend([[e3, e0], [e1, e2]]);
                    }
                }
                _ => {}
            }
        }
    }
    segs
}

/// The fill as rectangles of constant band, bilinearly interpolated on a fine raster and merged
/// into runs along alpha (keeps the SVG small).
fn fill(s: &Surface, levels: &[f64]) -> Vec<([(f64, f64); 2], usize)> {
    let (na, nb) = s.dims();
    if na < 2 || nb < 2 {
        return vec![];
    }
    let (sa, sb) = (RASTER.div_ceil(na - 1), RASTER.div_ceil(nb - 1));
    let lerp =
        |x: &[f64], i: usize, k: usize, n: usize| x[i] + (x[i + 1] - x[i]) * k as f64 / n as f64;
    let mut rects = vec![];
    for j in 0..nb - 1 {
        for v in 0..sb {
            let (b0, b1) = (lerp(s.beta, j, v, sb), lerp(s.beta, j, v + 1, sb));
            let fy = (v as f64 + 0.5) / sb as f64;
            let mut run: Option<(f64, f64, usize)> = None;
            for i in 0..na - 1 {
                let c = [(i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1)].map(|(i, j)| s.node(i, j));
                for u in 0..sa {
                    let (a0, a1) = (lerp(s.alpha, i, u, sa), lerp(s.alpha, i, u + 1, sa));
                    let band = match c {
                        [Some(p), Some(q), Some(r), Some(t)] => {
                            let fx = (u as f64 + 0.5) / sa as f64;
                            let low = p.2 + (q.2 - p.2) * fx;
                            let high = t.2 + (r.2 - t.2) * fx;
                            Some(levels.partition_point(|&l| l <= low + (high - low) * fy))
                        }
                        _ => None,
                    };
                    run = match (run, band) {
                        (Some((start, _, k)), Some(b)) if k == b => Some((start, a1, k)),
                        (prev, band) => {
                            if let Some((start, end, k)) = prev {
                                rects.push(([(start, b0), (end, b1)], k));
                            }
                            band.map(|b| (a0, a1, b))
                        }
                    };
                }
            }
            if let Some((start, end, k)) = run {
                rects.push(([(start, b0), (end, b1)], k));
            }
        }
    }
    rects
}

impl Figure for Contour<'_> {
    fn size(&self) -> (u32, u32) {
        (1000, 750)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        let area = crate::title::titled(root, self.title, 26)?;
        let s = self.surface;
        let path: Vec<&PathPoint> = self
            .path
            .iter()
            .filter(|p| finite(p.alpha) && finite(p.beta))
            .collect();
        // the axes are the grid's: a landscape's grid holds its whole path, and a plane zoomed
        // on its centre (`--half-width`) shows the part of the path inside it
        let alphas = s.nodes().map(|p| p.0);
        let betas = s.nodes().map(|p| p.1);
        let (Some(a), Some(b)) = (padded_range(alphas, 0.0), padded_range(betas, 0.0)) else {
            return note(&area, NO_DATA);
        };
        let given = match self.marks.levels {
            Some(b) => b.to_vec(),
            None => bounds(s.nodes().map(|p| p.2).collect()),
        };
        let (bounds, scale) = labelled(&given);
        let levels = match bounds.len() {
            0 | 1 => &[][..],
            n => &bounds[1..n - 1],
        };
        let colour = |k: usize| viridis(k as f64 / levels.len().max(1) as f64);
        // one equal-height band per level interval, labelled at the bounds; a constant field
        // is one band with its one value in the middle
        let cells: Vec<_> = (0..=levels.len())
            .map(|k| (k as f64, (k + 1) as f64, colour(k)))
            .collect();
        let ticks: Vec<(f64, String)> = match bounds.len() {
            1 => vec![(0.5, scale.labels[0].clone())],
            _ => scale
                .labels
                .iter()
                .cloned()
                .enumerate()
                .map(|(k, l)| (k as f64, l))
                .collect(),
        };
        let bar = ColorBar {
            scale: None,
            y: 0.0..cells.len() as f64,
            cells,
            ticks,
            title: scale.title(self.marks.value),
        };
        let width = area.dim_in_pixel().0;
        let (main, bar_area) = area.split_horizontally(width.saturating_sub(bar.width()));
        // the legend inside the plot where it covers nothing drawn over the field, else beside
        // the plot, which narrows to make room for it (a legend over the basin's edge hid it)
        let overlay = Overlay::new(self, &path, (&a, &b), plot_size(&main, &a, &b)?);
        let size = crate::legend::size(&overlay.names());
        let spot = {
            let chart = build(&main, &a, &b)?;
            crate::legend::clear_spot(&overlay.pixels(&chart), dims(&chart), size)
        };
        let narrowed;
        let (plot_area, overlay, spot) = match (overlay.keyed(), spot) {
            (true, None) => {
                // the names depend on the plot's size (markers drawn on one another say so),
                // so the column is sized from the narrowed plot's own names
                let mut size = size;
                let (p, column, o) = loop {
                    let w = main.dim_in_pixel().0;
                    let (p, c) = main.split_horizontally(w.saturating_sub(legend_column(size)));
                    let o = Overlay::new(self, &path, (&a, &b), plot_size(&p, &a, &b)?);
                    let s = crate::legend::size(&o.names());
                    if s.0 <= size.0 {
                        break (p, c, o);
                    }
                    size = s;
                };
                narrowed = p;
                (&narrowed, o, Spot::Beside(column))
            }
            (_, s) => (
                &main,
                overlay,
                s.map_or(Spot::Inside((10, 10)), Spot::Inside),
            ),
        };
        let mut chart = build(plot_area, &a, &b)?;
        let (a_span, b_span) = (a.end - a.start, b.end - b.start);
        // the axes are not to scale: say how long a unit of β is drawn beside a unit of α (a PC2
        // holding 1 % of the variance otherwise looks as large as PC1)
        let (pw, ph) = chart.plotting_area().dim_in_pixel();
        let stretch = (ph as f64 / b_span) / (pw as f64 / a_span);
        let y_desc = match self.marks.axes {
            Some((_, y)) => y.to_string(),
            None if (stretch - 1.0).abs() > 0.05 && stretch.is_finite() => {
                format!("β (η direction; a unit drawn {}× α's)", fmt_sig(stretch, 3))
            }
            None => "β (η direction, to scale)".to_string(),
        };
        let (a_fmt, b_fmt) = (|v: &f64| tick(*v, a_span), |v: &f64| tick(*v, b_span));
        chart
            .configure_mesh()
            .disable_mesh()
            .label_style(font(TICK))
            .axis_desc_style(font(AXIS))
            .x_label_formatter(&a_fmt)
            .y_label_formatter(&b_fmt)
            .x_desc(self.marks.axes.map_or("α (δ direction)", |a| a.0))
            .y_desc(&y_desc)
            .draw()?;

        if bounds.is_empty() {
            note(&chart.plotting_area().strip_coord_spec(), NO_DATA)?;
        } else {
            chart.draw_series(
                fill(s, levels)
                    .into_iter()
                    .map(|(r, k)| Rectangle::new(r, colour(k).filled())),
            )?;
            let line = BLACK.mix(0.45).stroke_width(1);
            for &l in levels {
                chart.draw_series(
                    isoline(s, l)
                        .into_iter()
                        .map(|seg| PathElement::new(seg, line)),
                )?;
            }
            bar.draw(&bar_area)?;
        }
        overlay.draw(&mut chart)?;
        if overlay.keyed() {
            match spot {
                Spot::Inside(at) => overlay.key(&mut chart, at)?,
                // a chart of its own (plotters keeps what a plot draws inside it), the legend
                // level with the plot's top
                Spot::Beside(column) => {
                    let mut key =
                        ChartBuilder::on(&column).build_cartesian_2d(0.0..1.0, 0.0..1.0)?;
                    overlay.key(&mut key, (0, MARGIN as i32))?;
                }
            }
        }
        Ok(())
    }
}

/// Where a contour's legend goes: at a spot of the plot (pixels from its top-left), or in a
/// column beside it.
enum Spot<DB: DrawingBackend> {
    Inside((i32, i32)),
    Beside(DrawingArea<DB, Shift>),
}

/// The chart's margin around its plot and label areas.
const MARGIN: u32 = 15;

type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// The contour's chart on `on`, nothing drawn yet.
fn build<'a, DB: DrawingBackend>(
    on: &'a DrawingArea<DB, Shift>,
    a: &Range<f64>,
    b: &Range<f64>,
) -> Result<Chart<'a, DB>, Box<dyn std::error::Error>>
where
    DB::ErrorType: 'static,
{
    Ok(ChartBuilder::on(on)
        .margin(MARGIN)
        .x_label_area_size(62)
        .y_label_area_size(85)
        .build_cartesian_2d(a.clone(), b.clone())?)
}

fn dims<DB: DrawingBackend>(chart: &Chart<'_, DB>) -> (i32, i32) {
    let (w, h) = chart.plotting_area().dim_in_pixel();
    (w as i32, h as i32)
}

/// The plot's size in pixels when the chart is built on `on`.
fn plot_size<DB: DrawingBackend>(
    on: &DrawingArea<DB, Shift>,
    a: &Range<f64>,
    b: &Range<f64>,
) -> Result<(i32, i32), Box<dyn std::error::Error>>
where
    DB::ErrorType: 'static,
{
    Ok(dims(&build(on, a, b)?))
}

/// The width taken from the plot's side for a legend of `size`: the legend and a gap before the
/// colour bar.
fn legend_column(size: (i32, i32)) -> u32 {
    (size.0 + 10).max(0) as u32
}

type Segment = [(f64, f64); 2];

/// What is drawn over the field, in the plane's coordinates, each with its legend entry: the
/// basin's edge and the sharpness ring, the marked points, the path and its markers.
struct Overlay<'c> {
    basin: Option<(Vec<Segment>, String)>,
    ring: Option<(Vec<(f64, f64)>, String)>,
    points: Option<(&'c str, &'c [(f64, f64)])>,
    path: Vec<(f64, f64)>,
    /// the path's on-plane points inside the plane, dotted when the path is short
    dots: Vec<(f64, f64)>,
    off: Vec<(f64, f64)>,
    off_name: &'c str,
    ends: Vec<(Mark, (f64, f64), String)>,
}

impl<'c> Overlay<'c> {
    /// The overlay of `c` on a plot of `plot` pixels over the ranges `a`, `b` (its size decides
    /// which markers are drawn on one another).
    fn new(
        c: &'c Contour<'c>,
        path: &[&PathPoint],
        (a, b): (&Range<f64>, &Range<f64>),
        (pw, ph): (i32, i32),
    ) -> Overlay<'c> {
        let basin = c.marks.basin.and_then(|(level, rho)| {
            let segs = isoline(c.surface, level);
            (!segs.is_empty()).then(|| (segs, format!("basin edge: (L − L*)/IQR = ρ = {rho}")))
        });
        let ring = c.marks.epsilon.map(|eps| {
            let ring = (0..=96)
                .map(|k| {
                    let t = k as f64 * std::f64::consts::TAU / 96.0;
                    (eps * t.cos(), eps * t.sin())
                })
                .collect();
            (ring, format!("sharpness ring, ε = {eps}"))
        });
        let xy: Vec<(f64, f64)> = path.iter().map(|p| (p.alpha, p.beta)).collect();
        // marks only where the plane is drawn (the line is clipped to it)
        let inside =
            |c: &(f64, f64)| (a.start..=a.end).contains(&c.0) && (b.start..=b.end).contains(&c.1);
        let on = |off: bool| -> Vec<(f64, f64)> {
            path.iter()
                .filter(|p| p.off_plane == off)
                .map(|p| (p.alpha, p.beta))
                .filter(inside)
                .collect()
        };
        let dots = if path.len() <= 150 { on(false) } else { vec![] };
        let n = xy.len();
        // a one- or two-point path has no distinct middle (or end)
        let mut ends = vec![];
        ends.extend((n >= 1).then_some((Mark::Start, 0, "start")));
        ends.extend((n >= 3).then_some((Mark::Middle, n / 2, "middle")));
        ends.extend((n >= 2).then_some((Mark::End, n.saturating_sub(1), "end")));
        // a marker drawn where an earlier one is (cart-pole: the weights stop moving, so middle
        // and end sit on the reference) says so in the legend, or it would read as missing
        let near = |p: (f64, f64), q: (f64, f64)| {
            let dx = (p.0 - q.0) / (a.end - a.start) * pw as f64;
            let dy = (p.1 - q.1) / (b.end - b.start) * ph as f64;
            dx * dx + dy * dy < 64.0
        };
        let mut drawn: Vec<(usize, &str)> = Vec::new();
        let mut named = vec![];
        for (kind, i, label) in ends.into_iter().filter(|e| inside(&xy[e.1])) {
            let under: Vec<&str> = drawn
                .iter()
                .filter(|(j, _)| near(xy[*j], xy[i]))
                .map(|(_, l)| *l)
                .collect();
            let name = match under.is_empty() {
                true => label.to_string(),
                false => format!("{label} (on the {})", under.join(", ")),
            };
            named.push((kind, xy[i], name));
            drawn.push((i, label));
        }
        Overlay {
            basin,
            ring,
            points: c.marks.points,
            off: if xy.is_empty() { vec![] } else { on(true) },
            path: xy,
            dots,
            off_name: c.marks.off_plane,
            ends: named,
        }
    }

    /// Whether a legend is drawn: for a path or marked points.
    fn keyed(&self) -> bool {
        !self.path.is_empty() || self.points.is_some()
    }

    /// The legend's entries, in the order drawn.
    fn names(&self) -> Vec<&str> {
        let mut out: Vec<&str> = vec![];
        out.extend(self.basin.as_ref().map(|b| b.1.as_str()));
        out.extend(self.ring.as_ref().map(|r| r.1.as_str()));
        out.extend(self.points.map(|p| p.0));
        if !self.path.is_empty() {
            out.push("path");
            if !self.off.is_empty() {
                out.push(self.off_name);
            }
            out.extend(self.ends.iter().map(|e| e.2.as_str()));
        }
        out
    }

    /// The pixels (from the plot's top-left) a legend must not cover: the path and the marked
    /// points, the basin's edge and the ring, sampled along their lines.
    fn pixels<DB: DrawingBackend>(&self, chart: &Chart<'_, DB>) -> Vec<(i32, i32)> {
        let (bx, by) = chart.plotting_area().get_base_pixel();
        let px = |p: &(f64, f64)| {
            let (x, y) = chart.backend_coord(p);
            (x - bx, y - by)
        };
        let mut out: Vec<(i32, i32)> = vec![];
        if let Some((_, pts)) = self.points {
            out.extend(pts.iter().map(px));
        }
        let line: Vec<(i32, i32)> = self.path.iter().map(px).collect();
        crate::legend::sample(&line, &mut out);
        for seg in self.basin.iter().flat_map(|b| &b.0) {
            crate::legend::sample(&[px(&seg[0]), px(&seg[1])], &mut out);
        }
        if let Some((ring, _)) = &self.ring {
            let line: Vec<(i32, i32)> = ring.iter().map(px).collect();
            crate::legend::sample(&line, &mut out);
        }
        out
    }

    /// Every mark over the field.
    fn draw<'a, DB: DrawingBackend + 'a>(&self, chart: &mut Chart<'a, DB>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        let clip = chart.plotting_area().get_pixel_range();
        if let Some((segs, _)) = &self.basin {
            chart.draw_series(
                segs.iter()
                    .map(|seg| Stroke::new(*seg, EDGE.stroke_width(2), clip.clone())),
            )?;
        }
        if let Some((ring, _)) = &self.ring {
            chart.draw_series([Stroke::new(
                ring.iter().copied(),
                BLACK.stroke_width(2),
                clip.clone(),
            )])?;
        }
        if let Some((_, pts)) = self.points {
            chart.draw_series(pts.iter().map(|&c| Cross::new(c, 7, CROSS.stroke_width(3))))?;
        }
        if self.path.is_empty() {
            return Ok(());
        }
        // the path: white line with a dark halo, small dots for on-plane points
        for style in [BLACK.stroke_width(4), WHITE.stroke_width(2)] {
            chart.draw_series([Stroke::new(self.path.iter().copied(), style, clip.clone())])?;
        }
        chart.draw_series(self.dots.iter().map(|&c| mark(Mark::Dot, c)))?;
        chart.draw_series(self.off.iter().map(|&c| mark(Mark::OffPlane, c)))?;
        for &(kind, at, _) in &self.ends {
            chart.draw_series([mark(kind, at)])?;
        }
        Ok(())
    }

    /// The legend, its entries in [`Overlay::names`]'s order, drawn on `chart` at `at` (pixels
    /// from its plot's top-left): entries of empty series, so that the same legend is drawn on
    /// the contour's chart or on a chart of its own beside it.
    fn key<'a, DB: DrawingBackend + 'a>(
        &self,
        chart: &mut Chart<'a, DB>,
        at: (i32, i32),
    ) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        let none = || std::iter::empty::<Circle<(f64, f64), i32>>();
        if let Some((_, name)) = &self.basin {
            chart.draw_series(none())?.label(name).legend(|(x, y)| {
                PathElement::new([(x - 10, y), (x + 12, y)], EDGE.stroke_width(2))
            });
        }
        if let Some((_, name)) = &self.ring {
            chart
                .draw_series(none())?
                .label(name)
                .legend(|(x, y)| Circle::new((x + 1, y), 6, BLACK.stroke_width(2)));
        }
        if let Some((name, _)) = self.points {
            chart
                .draw_series(none())?
                .label(name)
                .legend(|c| Cross::new(c, 7, CROSS.stroke_width(3)));
        }
        if !self.path.is_empty() {
            chart.draw_series(none())?.label("path").legend(|(x, y)| {
                EmptyElement::at((x, y))
                    + PathElement::new([(-10, 0), (12, 0)], BLACK.stroke_width(4))
                    + PathElement::new([(-10, 0), (12, 0)], WHITE.stroke_width(2))
            });
            if !self.off.is_empty() {
                chart
                    .draw_series(none())?
                    .label(self.off_name)
                    .legend(|c| mark(Mark::OffPlane, c));
            }
            for (kind, _, name) in &self.ends {
                let kind = *kind;
                chart
                    .draw_series(none())?
                    .label(name)
                    .legend(move |c| mark(kind, c));
            }
        }
        legend(chart, SeriesLabelPosition::Coordinate(at.0, at.1))
    }
}

/// The basin's edge, and the marked points' crosses.
const EDGE: RGBColor = RGBColor(255, 64, 160);
const CROSS: RGBColor = RGBColor(230, 20, 20);

#[cfg(test)]
mod tests {
    use super::*;

    fn bowl(n: usize) -> (Vec<f64>, Vec<Vec<f64>>) {
        let g: Vec<f64> = (0..n)
            .map(|i| -1.0 + 2.0 * i as f64 / (n - 1) as f64)
            .collect();
        let loss = g
            .iter()
            .map(|a| g.iter().map(|b| a * a + b * b).collect())
            .collect();
        (g, loss)
    }

    #[test]
    fn isolines_of_a_bowl_lie_on_their_circle() {
        let (g, loss) = bowl(41);
        let s = Surface {
            alpha: &g,
            beta: &g,
            loss: &loss,
        };
        for level in [0.123, 0.517, 0.871] {
            let segs = isoline(&s, level);
            // a closed ring: every endpoint is shared by exactly two segments
            assert!(segs.len() > 20, "{level}: {} segments", segs.len());
            let mut ends = std::collections::HashMap::new();
            for &(a, b) in segs.iter().flatten() {
                let r2 = a * a + b * b;
                assert!((r2 - level).abs() < 2e-3, "{level}: point at r² = {r2}");
                *ends
                    .entry(((a * 1e9).round() as i64, (b * 1e9).round() as i64))
                    .or_insert(0) += 1;
            }
            assert!(ends.values().all(|&n| n == 2), "{level}: ring not closed");
        }
        assert!(isoline(&s, 3.0).is_empty(), "above the maximum");
    }

    #[test]
    fn levels_are_log_spaced_over_decades_and_even_within_one() {
        // 1 … 1000: three decades, each level the same factor above the last
        let b = bounds((0..=300).map(|k| 10f64.powf(k as f64 / 100.0)).collect());
        assert_eq!(b.len(), LEVELS + 2);
        let r: Vec<f64> = b.windows(2).map(|w| w[1] / w[0]).collect();
        let f = 1000f64.powf(1.0 / (LEVELS + 1) as f64);
        assert!(r.iter().all(|x| (x - f).abs() < 1e-9), "{r:?}");
        // 5 … 9, uniform: within a decade, evenly spaced
        let b = bounds((0..=400).map(|k| 5.0 + k as f64 / 100.0).collect());
        let d: Vec<f64> = b.windows(2).map(|w| w[1] - w[0]).collect();
        assert!(d.iter().all(|x| (x - 0.25).abs() < 1e-9), "{d:?}");
    }

    #[test]
    fn saddle_cells_give_two_segments_and_skip_non_finite_cells() {
        let g = [0.0, 1.0];
        let saddle = vec![vec![1.0, 0.0], vec![0.0, 1.0]];
        let s = Surface {
            alpha: &g,
            beta: &g,
            loss: &saddle,
        };
        assert_eq!(isoline(&s, 0.5).len(), 2);
        let holed = vec![vec![1.0, 0.0], vec![f64::NAN, 1.0]];
        let s = Surface {
            alpha: &g,
            beta: &g,
            loss: &holed,
        };
        assert!(isoline(&s, 0.5).is_empty());
    }

    #[test]
    fn levels_are_linear_for_a_bowl_and_quantiles_for_decades() {
        let (_, loss) = bowl(21);
        let b = bounds(loss.concat());
        assert_eq!(b.len(), LEVELS + 2);
        assert_eq!((b[0], b[LEVELS + 1]), (0.0, 2.0));
        assert!((b[1] - 2.0 / 16.0).abs() < 1e-12 && (b[8] - 1.0).abs() < 1e-12);

        let decades: Vec<f64> = (0..1000).map(|i| 10f64.powf(i as f64 / 200.0)).collect();
        let b = bounds(decades);
        assert!(b.windows(2).all(|w| w[0] < w[1]));
        // quantile spacing: each level about the same factor above the previous one
        let ratio = |i: usize| b[i + 1] / b[i];
        assert!((ratio(3) / ratio(12) - 1.0).abs() < 0.05, "{b:?}");
        assert!(bounds(vec![]).is_empty());
        assert_eq!(bounds(vec![3.0; 5]), [3.0, 3.0]);
    }

    #[test]
    fn fill_covers_every_finite_cell_once_with_the_right_band() {
        let (g, mut loss) = bowl(11);
        loss[10][10] = f64::NAN;
        let s = Surface {
            alpha: &g,
            beta: &g,
            loss: &loss,
        };
        let levels = [0.5, 1.0];
        let rects = fill(&s, &levels);
        let area: f64 = rects
            .iter()
            .map(|([p, q], _)| (q.0 - p.0) * (q.1 - p.1))
            .sum();
        let cell = 0.2 * 0.2;
        assert!((area - (100.0 - 1.0) * cell).abs() < 1e-9, "area {area}");
        // each run is one band along a row, so its midpoint lies in that band, up to the
        // bilinear interpolation error of a²+b² (at most h²/2 = 0.02 for grid step h = 0.2)
        for ([p, q], band) in rects {
            let (a, b) = ((p.0 + q.0) / 2.0, (p.1 + q.1) / 2.0);
            let at = |v: f64| levels.partition_point(|&l| l <= v);
            let v = a * a + b * b;
            assert!(
                (at(v - 0.021)..=at(v + 0.021)).contains(&band),
                "({a}, {b}): band {band}"
            );
        }
    }
}

#[cfg(test)]
mod actor_levels {
    use super::*;

    /// The bounds of two chapter-4 actor contours (`ch4-adhdp-basic.seed0` and
    /// `ch4-adhdp-target.seed0`, final PCA plane) as the old colour bars printed them.
    const BASIC: [f64; 12] = [
        223.337922204535,
        223.337922204535,
        223.337922204539,
        223.337922204826,
        223.337922237734,
        223.337927695128,
        223.339512818508,
        223.614943450648,
        239.060010209553,
        291.246734214881,
        333.093792724445,
        415.098257769867,
    ];
    const TARGET: [f64; 17] = [
        247.0039121686,
        247.0050193058,
        247.0053615023,
        247.0054299511,
        247.0054401097,
        247.0054411708,
        247.0054412411,
        247.0054412438,
        247.0054412439,
        247.0116615767,
        247.0831301316,
        247.5367271113,
        249.4023820102,
        255.7656383408,
        266.3281523579,
        272.9184076143,
        278.0485721923,
    ];

    /// Flat at 223.337922204535 up to ±3e-12 of rounding noise for α < 0, rising beyond.
    fn flat_then_rising(n: usize) -> (Vec<f64>, Vec<Vec<f64>>) {
        let g: Vec<f64> = (0..n)
            .map(|i| -1.0 + 2.0 * i as f64 / (n - 1) as f64)
            .collect();
        let loss = (0..n)
            .map(|i| {
                (0..n)
                    .map(|j| {
                        let noise = 1e-12 * (((i * 31 + j * 17) % 7) as f64 - 3.0);
                        223.337922204535 + noise + 50.0 * g[i].max(0.0).powi(2)
                    })
                    .collect()
            })
            .collect();
        (g, loss)
    }

    #[test]
    fn the_flat_half_is_one_band_not_a_staircase_of_noise() {
        let (g, loss) = flat_then_rising(41);
        let s = Surface {
            alpha: &g,
            beta: &g,
            loss: &loss,
        };
        let raw = bounds(s.nodes().map(|p| p.2).collect());
        let bands_left = |levels: &[f64]| {
            let mut b: Vec<usize> = fill(&s, levels)
                .into_iter()
                .filter(|([p, q], _)| p.0 < -0.05 && q.0 > -0.95)
                .map(|(_, k)| k)
                .collect();
            b.sort();
            b.dedup();
            b
        };
        // the quantile levels alone fall inside the noise: the flat half in several bands
        assert!(bands_left(&raw[1..raw.len() - 1]).len() > 1, "{raw:?}");
        let (kept, scale) = labelled(&raw);
        assert_eq!(bands_left(&kept[1..kept.len() - 1]), [0], "{kept:?}");
        assert!(scale.distinct(), "{scale:?}");
    }

    #[test]
    fn actor_bars_label_offsets_from_the_minimum_and_merge_noise() {
        for b in [&BASIC[..], &TARGET[..]] {
            let (kept, s) = labelled(b);
            assert_eq!(kept.len(), s.labels.len());
            assert!(s.distinct(), "{s:?}");
            // no band narrower than the float noise of a loss of this size
            assert!(
                kept.windows(2).all(|w| w[1] - w[0] > NOISE * 300.0),
                "{kept:?}"
            );
            assert_eq!((kept[0], kept.last()), (b[0], b.last()));
            let (base, text) = s.base.clone().expect("offsets from a base");
            assert!(
                s.title("loss").ends_with(&text) && text.len() <= 15,
                "{text}"
            );
            assert_eq!(s.labels[0], "0");
            assert!((base - b[0]).abs() < 1e-9, "{base}");
            // one format: scientific, the same mantissa digits; at most 10 characters
            let mantissa = |l: &str| l.split_once('e').map(|(m, _)| m.len());
            let digits: Vec<_> = s.labels[1..].iter().map(|l| mantissa(l)).collect();
            assert!(
                digits.windows(2).all(|w| w[0] == w[1] && w[0].is_some()),
                "{s:?}"
            );
            assert!(s.labels.iter().all(|l| l.len() <= 10), "{s:?}");
            // base + label gives the bound back
            for (l, v) in s.labels.iter().zip(&kept) {
                let off: f64 = l.parse().unwrap();
                assert!(
                    (base + off - v).abs() <= 5e-3 * (v - b[0]) + 1e-9,
                    "{l}: {v}"
                );
            }
        }
        // the old labels: 223.337922204535 twice, 247.005441 four times at the old 10 digits
        let (kept, _) = labelled(&BASIC);
        assert_eq!(kept.len(), BASIC.len() - 3);
    }
}
