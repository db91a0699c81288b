//! Scatter plots in 2-D and 3-D, each point a small disc coloured (viridis) by one more value,
//! with a colour bar of that value. A point with any non-finite value (on a log y axis also one
//! outside 1e-100..=1e100) is skipped. Discs drawn in input order (in 3-D far to near); a disc
//! exactly covered by a later one (same pixel, same colour) is left out, and an SVG shows at
//! most [`SVG_MARKERS`] of them, evenly spaced, saying so.

use crate::axis::Axis;
use crate::common::{
    finite, font, log_range, loggable, note, padded_range, thin, thinned_note, uncovered, viridis,
    ColorBar, DrawResult, Figure, AXIS, NO_DATA, SVG_MARKERS, TICK,
};
use crate::space::{at, bounds, frame};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::ops::Range;

/// Disc radius in pixels for `n` points.
fn radius(n: usize) -> u32 {
    if n <= 2000 {
        3
    } else {
        2
    }
}

/// The colour of `v` on the scale `c`.
fn shade(v: f64, c: &Range<f64>) -> RGBColor {
    viridis((v - c.start) / (c.end - c.start))
}

/// The colour bar of `c`, named `label`.
fn bar(c: &Range<f64>, label: &str) -> ColorBar {
    ColorBar::gradient(c.start, c.end, 8, label)
}

/// Draws `markers` (pixel, colour, position) as discs of radius `r`, thinned in an SVG.
fn discs<DB, CT>(
    chart: &mut ChartContext<DB, CT>,
    markers: Vec<((i32, i32), RGBColor, CT::From)>,
    r: u32,
    svg: bool,
) -> DrawResult
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
    CT: plotters::coord::CoordTranslate,
    CT::From: Clone + 'static,
{
    let markers = uncovered(markers);
    let total = markers.len();
    let shown = if svg {
        thin(markers, SVG_MARKERS)
    } else {
        markers
    };
    let n = shown.len();
    chart.draw_series(
        shown
            .into_iter()
            .map(|(_, c, p)| Circle::new(p, r, c.filled())),
    )?;
    if n < total {
        thinned_note(&chart.plotting_area().strip_coord_spec(), n, total)?;
    }
    Ok(())
}

type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<Axis, Axis>>;

/// A 2-D scatter's chart on `area`, its mesh, ticks (each axis's labels in one format) and axis
/// names drawn.
fn framed<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    x: Axis,
    y: Axis,
    (x_label, y_label): (&str, &str),
) -> Result<Chart<'a, DB>, DrawingAreaErrorKind<DB::ErrorType>> {
    let (xl, yl) = (x.labels(), y.labels());
    let mut chart = ChartBuilder::on(area)
        .margin(15)
        .margin_right(20)
        .x_label_area_size(50)
        .y_label_area_size(85)
        .build_cartesian_2d(x, y)?;
    let x_fmt = |v: &f64| xl.of(*v);
    let y_fmt = |v: &f64| yl.of(*v);
    chart
        .configure_mesh()
        .light_line_style(BLACK.mix(0.04))
        .bold_line_style(BLACK.mix(0.12))
        .label_style(font(TICK))
        .axis_desc_style(font(AXIS))
        .x_label_formatter(&x_fmt)
        .y_label_formatter(&y_fmt)
        .x_desc(x_label)
        .y_desc(y_label)
        .x_labels(10)
        .y_labels(8)
        .draw()?;
    Ok(chart)
}

pub(crate) struct Scatter2d<'a> {
    pub title: &'a str,
    pub x_label: &'a str,
    pub y_label: &'a str,
    pub color_label: &'a str,
    pub points: &'a [[f64; 3]],
    pub log_y: bool,
}

impl Scatter2d<'_> {
    fn usable(&self, p: &[f64; 3]) -> bool {
        p.iter().all(|&v| finite(v)) && (!self.log_y || loggable(p[1]))
    }

    fn render<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, svg: bool) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        let area = crate::title::titled(root, self.title, 26)?;
        let pts: Vec<[f64; 3]> = self
            .points
            .iter()
            .copied()
            .filter(|p| self.usable(p))
            .collect();
        let axis = |k: usize| padded_range(pts.iter().map(|p| p[k]), 0.04);
        let (Some(x), Some(y), Some(c)) = (
            axis(0),
            axis(1),
            padded_range(pts.iter().map(|p| p[2]), 0.0),
        ) else {
            return note(&area, NO_DATA);
        };
        let bar = bar(&c, self.color_label);
        let width = area.dim_in_pixel().0;
        let (main, side) = area.split_horizontally(width.saturating_sub(bar.width()));
        let y = match self.log_y {
            true => Axis::log(log_range(pts.iter().map(|p| p[1])), 8),
            false => Axis::linear(y, 8),
        };
        self.plot(&main, (Axis::linear(x, 10), y), &pts, &c, svg)?;
        bar.draw(&side)
    }

    fn plot<DB>(
        &self,
        area: &DrawingArea<DB, Shift>,
        (x, y): (Axis, Axis),
        pts: &[[f64; 3]],
        c: &Range<f64>,
        svg: bool,
    ) -> DrawResult
    where
        DB: DrawingBackend,
        DB::ErrorType: 'static,
    {
        let mut chart = framed(area, x, y, (self.x_label, self.y_label))?;
        let coord = chart.as_coord_spec();
        let markers = pts
            .iter()
            .map(|p| {
                let xy = (p[0], p[1]);
                (coord.translate(&xy), shade(p[2], c), xy)
            })
            .collect();
        discs(&mut chart, markers, radius(pts.len()), svg)
    }
}

impl Figure for Scatter2d<'_> {
    fn size(&self) -> (u32, u32) {
        (1000, 750)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        self.render(root, false)
    }

    fn draw_svg<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        self.render(root, true)
    }
}

pub(crate) struct Scatter3d<'a> {
    pub title: &'a str,
    pub labels: [&'a str; 3],
    pub color_label: &'a str,
    pub points: &'a [[f64; 4]],
}

impl Scatter3d<'_> {
    fn render<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, svg: bool) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        let area = crate::title::titled(root, self.title, 26)?;
        let pts: Vec<[f64; 4]> = self
            .points
            .iter()
            .copied()
            .filter(|p| p.iter().all(|&v| finite(v)))
            .collect();
        let xyz: Vec<[f64; 3]> = pts.iter().map(|p| [p[0], p[1], p[2]]).collect();
        let (Some(ranges), Some(c)) = (bounds(&xyz), padded_range(pts.iter().map(|p| p[3]), 0.0))
        else {
            return note(&area, NO_DATA);
        };
        let bar = bar(&c, self.color_label);
        let width = area.dim_in_pixel().0;
        let (main, side) = area.split_horizontally(width.saturating_sub(bar.width()));
        let mut chart = frame(&main, &ranges, self.labels)?;
        let coord = chart.as_coord_spec();
        let mut markers: Vec<_> = pts
            .iter()
            .map(|p| {
                let q = at([p[0], p[1], p[2]]);
                let depth = coord.projected_depth(&q.0, &q.1, &q.2);
                (depth, (coord.translate(&q), shade(p[3], &c), q))
            })
            .collect();
        markers.sort_by_key(|m| std::cmp::Reverse(m.0)); // far (large depth) first
        let markers = markers.into_iter().map(|(_, m)| m).collect();
        discs(&mut chart, markers, radius(pts.len()), svg)?;
        bar.draw(&side)
    }
}

impl Figure for Scatter3d<'_> {
    fn size(&self) -> (u32, u32) {
        (1000, 750)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        self.render(root, false)
    }

    fn draw_svg<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        self.render(root, true)
    }
}

/// A scatter of categories (issue 34): each group its own colour and marker, filled or a ring,
/// named in a legend beside the plot (so it covers no point); the x axis logarithmic when the
/// values are positive and span three decades or more.
pub(crate) struct Groups<'a> {
    pub title: &'a str,
    pub x_label: &'a str,
    pub y_label: &'a str,
    pub groups: &'a [crate::Group],
}

/// Whether `xs` (finite) call for a log axis: all positive, spanning ≥ 10³.
fn decades(xs: &[f64]) -> bool {
    let (lo, hi) = xs
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| {
            (l.min(v), h.max(v))
        });
    lo > 0.0 && loggable(lo) && loggable(hi) && hi / lo >= 1e3
}

impl Groups<'_> {
    fn plot<DB>(&self, area: &DrawingArea<DB, Shift>, x: Axis, y: Range<f64>) -> DrawResult
    where
        DB: DrawingBackend,
        DB::ErrorType: 'static,
    {
        let mut chart = framed(area, x, Axis::linear(y, 8), (self.x_label, self.y_label))?;
        for g in self.groups {
            let c = crate::common::palette(g.colour);
            let pts = g.points.iter().filter(|p| finite(p.0) && finite(p.1));
            if g.hollow {
                chart.draw_series(pts.map(|&p| Circle::new(p, 5, c.stroke_width(2))))?;
            } else {
                chart.draw_series(pts.map(|&p| Circle::new(p, 5, c.filled())))?;
            }
        }
        Ok(())
    }

    /// The legend in its own column: a marker and the group's name a row.
    fn key<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        let rows: Vec<(&str, RGBColor, bool)> = self
            .groups
            .iter()
            .map(|g| (g.name.as_str(), crate::common::palette(g.colour), g.hollow))
            .collect();
        key_column(area, &rows, false)
    }
}

/// A key in its own column beside a plot: a row per (name, colour, ring), its marker (on a line
/// swatch when `line`) and its name.
pub(crate) fn key_column<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    rows: &[(&str, RGBColor, bool)],
    line: bool,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    for (k, (name, c, hollow)) in rows.iter().enumerate() {
        let y = 70 + 24 * k as i32;
        if line {
            area.draw(&PathElement::new([(3, y), (25, y)], c.stroke_width(3)))?;
        }
        let style = if *hollow {
            c.stroke_width(2)
        } else {
            c.filled()
        };
        area.draw(&Circle::new((14, y), 5, style))?;
        area.draw(&Text::new(
            name.to_string(),
            (28, y),
            font(TICK).pos(plotters::style::text_anchor::Pos::new(
                plotters::style::text_anchor::HPos::Left,
                plotters::style::text_anchor::VPos::Center,
            )),
        ))?;
    }
    Ok(())
}

/// The width of a [`key_column`]: its longest name, within 120..420 px.
pub(crate) fn key_width<'a>(names: impl Iterator<Item = &'a str>) -> u32 {
    let widest = names
        .map(|n| crate::text::text_width(n, f64::from(TICK)))
        .fold(0.0, f64::max);
    (widest + 45.0).clamp(120.0, 420.0) as u32
}

impl Figure for Groups<'_> {
    fn size(&self) -> (u32, u32) {
        (1000, 750)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        let area = crate::title::titled(root, self.title, 26)?;
        let pts: Vec<(f64, f64)> = self
            .groups
            .iter()
            .flat_map(|g| g.points.iter().copied())
            .filter(|p| finite(p.0) && finite(p.1))
            .collect();
        let xs: Vec<f64> = pts.iter().map(|p| p.0).collect();
        let (Some(x), Some(y)) = (
            padded_range(xs.iter().copied(), 0.04),
            padded_range(pts.iter().map(|p| p.1), 0.04),
        ) else {
            return note(&area, NO_DATA);
        };
        // the key's column: as wide as its longest name
        let side = key_width(self.groups.iter().map(|g| g.name.as_str()));
        let (w, _) = area.dim_in_pixel();
        let (main, key) = area.split_horizontally(w.saturating_sub(side));
        let x = match decades(&xs) {
            true => Axis::log(log_range(xs.iter().copied()), 10),
            false => Axis::linear(x, 10),
        };
        self.plot(&main, x, y)?;
        self.key(&key)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn covered_markers_are_dropped_and_thinning_is_even() {
        let (a, b) = (RGBColor(1, 2, 3), RGBColor(3, 2, 1));
        let m = vec![
            ((0, 0), a, 0),
            ((0, 0), b, 1),
            ((0, 0), a, 2),
            ((1, 0), a, 3),
        ];
        let kept: Vec<i32> = uncovered(m).into_iter().map(|m| m.2).collect();
        assert_eq!(kept, [1, 2, 3], "the first is under the identical third");

        let t = thin((0..10).collect(), 4);
        assert_eq!(t, [0, 2, 5, 7]);
        assert_eq!(thin((0..3).collect(), 4), [0, 1, 2]);
        assert_eq!(
            thin((0..25_000).collect::<Vec<_>>(), SVG_MARKERS).len(),
            SVG_MARKERS
        );
    }
}
