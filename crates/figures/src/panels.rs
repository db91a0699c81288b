//! Vertically stacked line panels sharing one x axis (training curves, state histories), or
//! each with its own ([`crate::XAxis`]). Non-finite points (on a log axis also those outside
//! 1e-100..=1e100, e.g. non-positive ones) break a line instead of ending it; a series with no
//! point left is not named in the legend.

use crate::axis::Axis;
use crate::common::{
    finite, font, legend, log_range, loggable, note, padded_range, palette, DrawResult, Figure,
    AXIS, NO_DATA, TICK,
};
use crate::stroke::Stroke;
use crate::{Panel, XAxis};
use plotters::coord::CoordTranslate;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::ops::Range;

pub(crate) struct Panels<'a> {
    pub title: &'a str,
    pub x_label: &'a str,
    pub panels: &'a [Panel],
    pub x: XAxis,
}

/// Room below the last panel for the shared x tick labels and x label.
const X_AXIS_ROOM: u32 = 55;

impl Panel {
    /// The names of the series with points to draw, in order of appearance: a colour and a
    /// legend entry each (a name with no point is no entry: "failed: median" with no line).
    fn names(&self, x: XAxis) -> Vec<&str> {
        let mut out: Vec<&str> = vec![];
        for s in &self.series {
            let drawn = s.points.iter().any(|&p| self.usable(p, x));
            if drawn && !out.contains(&s.name.as_str()) {
                out.push(&s.name);
            }
        }
        out
    }

    fn usable(&self, (x, y): (f64, f64), axis: XAxis) -> bool {
        finite(x) && finite(y) && (!self.log_y || loggable(y)) && (!axis.log || loggable(x))
    }

    /// Each series as runs of consecutive usable points.
    fn runs(&self, x: XAxis) -> Vec<Vec<Vec<(f64, f64)>>> {
        self.series
            .iter()
            .map(|s| {
                s.points
                    .split(|&p| !self.usable(p, x))
                    .filter(|r| !r.is_empty())
                    .map(<[_]>::to_vec)
                    .collect()
            })
            .collect()
    }
}

/// The x range of these runs' points: padded (linear), or whole decades around them (log).
fn x_range<'a>(runs: impl Iterator<Item = &'a Vec<Vec<(f64, f64)>>>, log: bool) -> Range<f64> {
    let xs = runs.flatten().flatten().map(|p| p.0);
    match log {
        true => log_range(xs),
        false => padded_range(xs, 0.0).unwrap_or(0.0..1.0),
    }
}

impl Figure for Panels<'_> {
    fn size(&self) -> (u32, u32) {
        (1000, (100 + 240 * self.panels.len() as u32).max(700))
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        let area = crate::title::titled(root, self.title, 26)?.margin(0, 5, 0, 0);
        let n = self.panels.len() as u32;
        if n == 0 {
            return note(&area, NO_DATA);
        }
        let runs: Vec<_> = self.panels.iter().map(|p| p.runs(self.x)).collect();
        let shared_x = x_range(runs.iter().flatten(), self.x.log);
        // panels with their own x axes each carry its ticks and name; else only the last
        let room = if self.x.per_panel { 0 } else { X_AXIS_ROOM };
        let each = (area.dim_in_pixel().1.saturating_sub(room) / n).max(1);
        let breaks: Vec<u32> = (1..n).map(|i| i * each).collect();
        let areas = area.split_by_breakpoints::<u32, u32, _, _>([], breaks);
        // a name in more than one panel (a setting's runs, panel by panel) keeps its colour
        // across them, and every panel names what it shows
        let everyone: Vec<Vec<&str>> = self.panels.iter().map(|p| p.names(self.x)).collect();
        let mut shared: Vec<&str> = vec![];
        for names in &everyone {
            for n in names {
                if !shared.contains(n) {
                    shared.push(n);
                }
            }
        }
        let across = shared
            .iter()
            .any(|n| everyone.iter().filter(|ns| ns.contains(n)).count() > 1);
        for (i, ((panel, runs), sub)) in self.panels.iter().zip(&runs).zip(&areas).enumerate() {
            let last = i + 1 == n as usize;
            let ys = runs.iter().flatten().flatten().map(|p| p.1);
            let x = match self.x.per_panel {
                true => x_range(runs.iter(), self.x.log),
                false => shared_x.clone(),
            };
            let draw = PanelDraw {
                panel,
                runs,
                x,
                x_log: self.x.log,
                x_label: (last || self.x.per_panel).then_some(self.x_label),
                colours: across.then_some(shared.as_slice()),
                axis: self.x,
            };
            // a log axis within one decade would show a single tick label (or none): linear.
            // The range is the data's own, not widened to whole decades: the 1-2-3-5 ticks
            // label a range that holds no power of ten
            let logged = panel.log_y.then(|| {
                let r = padded_range(ys.clone().map(f64::log10), 0.05).unwrap_or(0.0..1.0);
                10f64.powf(r.start)..10f64.powf(r.end)
            });
            match logged {
                Some(r) if r.end >= 10.0 * r.start => draw.draw(sub, r, true)?,
                _ => draw.draw(
                    sub,
                    readable(padded_range(ys, 0.05).unwrap_or(0.0..1.0)),
                    false,
                )?,
            }
        }
        Ok(())
    }
}

/// A range too narrow to read beside its magnitude (a saturated actor's 0.5 ± 1e-12, whose
/// ticks came out as 0.499999999994, …) widened to ±0.05 % of it, so ticks need four digits.
fn readable(r: Range<f64>) -> Range<f64> {
    let (mid, half) = ((r.start + r.end) / 2.0, (r.end - r.start) / 2.0);
    let least = 5e-4 * mid.abs();
    if half < least {
        mid - least..mid + least
    } else {
        r
    }
}

struct PanelDraw<'a> {
    panel: &'a Panel,
    runs: &'a [Vec<Vec<(f64, f64)>>],
    x: Range<f64>,
    x_log: bool,
    axis: XAxis,
    /// Only the bottom panel carries the x tick labels and the x label.
    x_label: Option<&'a str>,
    /// The figure's names in colour order, when names recur across panels: then a name's colour
    /// is its place here, and a panel of one name has a legend too.
    colours: Option<&'a [&'a str]>,
}

impl PanelDraw<'_> {
    /// The panel with its y range `y`; when it has a legend and no spot of the plot is free of
    /// the lines, the range's top is raised until a band above them is.
    fn draw<DB>(&self, area: &DrawingArea<DB, Shift>, y: Range<f64>, log: bool) -> DrawResult
    where
        DB: DrawingBackend,
        DB::ErrorType: 'static,
    {
        let area = crate::title::titled(area, &self.panel.title, AXIS)?;
        let names = self.panel.names(self.axis);
        let size = crate::legend::size(&names);
        let mut top = y.end;
        if self.keyed(&names) {
            let chart = self
                .builder(&area)
                .build_cartesian_2d(self.x_axis(), y_axis(y.clone(), log))?;
            let (marks, (pw, ph)) = self.marks(&chart);
            if crate::legend::clear_spot(&marks, (pw, ph), size).is_none() {
                let max = self
                    .runs
                    .iter()
                    .flatten()
                    .flatten()
                    .map(|p| p.1)
                    .fold(y.start, f64::max);
                top = crate::legend::raise(
                    y.start,
                    y.end,
                    max,
                    crate::legend::band(size.1),
                    f64::from(ph),
                    log,
                );
            }
        }
        self.draw_in(&area, y_axis(y.start..top, log), size)
    }

    fn x_axis(&self) -> Axis {
        match self.x_log {
            true => Axis::log(self.x.clone(), 12),
            false => Axis::linear(self.x.clone(), 12),
        }
    }

    /// Whether the panel has a legend: several names, or names that recur across panels.
    fn keyed(&self, names: &[&str]) -> bool {
        names.len() > 1 || self.colours.is_some() && !names.is_empty()
    }

    fn builder<'a, 'b, DB: DrawingBackend>(
        &self,
        area: &'a DrawingArea<DB, Shift>,
    ) -> ChartBuilder<'a, 'b, DB> {
        let mut b = ChartBuilder::on(area);
        b.margin(8)
            .margin_right(25)
            .y_label_area_size(85)
            .x_label_area_size(if self.x_label.is_some() { 50 } else { 0 });
        b
    }

    /// The lines' pixels on `chart`, relative to its plot, sampled every 2 px; and the plot's size.
    fn marks<DB, CT>(&self, chart: &ChartContext<'_, DB, CT>) -> (Vec<(i32, i32)>, (i32, i32))
    where
        DB: DrawingBackend,
        CT: CoordTranslate<From = (f64, f64)>,
    {
        let (bx, by) = chart.plotting_area().get_base_pixel();
        let (pw, ph) = chart.plotting_area().dim_in_pixel();
        let mut out = vec![];
        for r in self.runs.iter().flatten() {
            let line: Vec<(i32, i32)> = r
                .iter()
                .map(|p| {
                    let (a, b) = chart.as_coord_spec().translate(p);
                    (a - bx, b - by)
                })
                .collect();
            crate::legend::sample(&line, &mut out);
        }
        (out, (pw as i32, ph as i32))
    }

    fn draw_in<DB>(
        &self,
        area: &DrawingArea<DB, Shift>,
        y: Axis,
        legend_size: (i32, i32),
    ) -> DrawResult
    where
        DB: DrawingBackend,
        DB::ErrorType: 'static,
    {
        let x = self.x_axis();
        let (xl, yl) = (x.labels(), y.labels());
        let mut chart = self.builder(area).build_cartesian_2d(x, y)?;
        // every label of an axis in one format, chosen for the whole set of ticks
        let x_fmt = |v: &f64| xl.of(*v);
        let y_fmt = |v: &f64| yl.of(*v);
        let mut mesh = chart.configure_mesh();
        mesh.light_line_style(BLACK.mix(0.04))
            .bold_line_style(BLACK.mix(0.12))
            .label_style(font(TICK))
            .axis_desc_style(font(AXIS))
            .y_desc(&self.panel.y_label)
            .x_label_formatter(&x_fmt)
            .y_label_formatter(&y_fmt)
            .x_labels(12)
            .y_labels(6);
        if let Some(label) = self.x_label {
            mesh.x_desc(label);
        }
        mesh.draw()?;

        let longest = self.runs.iter().flatten().map(Vec::len).max().unwrap_or(0);
        if longest == 0 {
            return note(&chart.plotting_area().strip_coord_spec(), NO_DATA);
        }
        let width = if longest > 1500 { 1 } else { 2 };
        // series of one name are one thing (a setting's runs): one colour, one legend entry
        let names = self.panel.names(self.axis);
        let order = self.colours.unwrap_or(&names);
        for (series, runs) in self.panel.series.iter().zip(self.runs) {
            let k = order.iter().position(|n| *n == series.name).unwrap_or(0);
            // the entry goes with the first series of the name that has a line to show
            let first = self
                .panel
                .series
                .iter()
                .zip(self.runs)
                .position(|(s, r)| s.name == series.name && !r.is_empty());
            let style = palette(k).stroke_width(width);
            let clip = chart.plotting_area().get_pixel_range();
            let lines = runs
                .iter()
                .map(|r| Stroke::new(r.iter().copied(), style, clip.clone()));
            let anno = chart.draw_series(lines)?;
            if first.is_some_and(|f| std::ptr::eq(&self.panel.series[f], series)) {
                anno.label(&series.name).legend(move |(x, y)| {
                    PathElement::new([(x, y), (x + 22, y)], palette(k).stroke_width(3))
                });
            }
            let singles = runs.iter().filter(|r| r.len() == 1);
            chart.draw_series(singles.map(|r| Circle::new(r[0], 3, palette(k).filled())))?;
        }
        if self.keyed(&names) {
            let (marks, plot) = self.marks(&chart);
            let (x, y) = crate::legend::clear_spot(&marks, plot, legend_size).unwrap_or((10, 10));
            legend(&mut chart, SeriesLabelPosition::Coordinate(x, y))?;
        }
        Ok(())
    }
}

/// A y axis over `y`: log10 when `log`, at most 6 labelled ticks either way.
fn y_axis(y: Range<f64>, log: bool) -> Axis {
    match log {
        true => Axis::log(y, 6),
        false => Axis::linear(y, 6),
    }
}
