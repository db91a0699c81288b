//! Vertically stacked line panels sharing one x axis (training curves, state histories).
//! Non-finite points (on a log axis also those outside 1e-100..=1e100, e.g. non-positive ones)
//! break a line instead of ending it.

use crate::common::{
    finite, font, legend, log_range, loggable, note, padded_range, palette, tick, DrawResult,
    Figure, AXIS, NO_DATA, TICK,
};
use crate::stroke::Stroke;
use crate::Panel;
use plotters::coord::ranged1d::{AsRangedCoord, ValueFormatter};
use plotters::coord::CoordTranslate;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::ops::Range;

pub(crate) struct Panels<'a> {
    pub title: &'a str,
    pub x_label: &'a str,
    pub panels: &'a [Panel],
}

/// Room below the last panel for the shared x tick labels and x label.
const X_AXIS_ROOM: u32 = 55;

impl Panel {
    /// The series' distinct names in order of appearance: a colour and a legend entry each.
    fn names(&self) -> Vec<&str> {
        let mut out: Vec<&str> = vec![];
        for s in &self.series {
            if !out.contains(&s.name.as_str()) {
                out.push(&s.name);
            }
        }
        out
    }

    fn usable(&self, (x, y): (f64, f64)) -> bool {
        finite(x) && finite(y) && (!self.log_y || loggable(y))
    }

    /// Each series as runs of consecutive usable points.
    fn runs(&self) -> Vec<Vec<Vec<(f64, f64)>>> {
        self.series
            .iter()
            .map(|s| {
                s.points
                    .split(|&p| !self.usable(p))
                    .filter(|r| !r.is_empty())
                    .map(<[_]>::to_vec)
                    .collect()
            })
            .collect()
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
        let runs: Vec<_> = self.panels.iter().map(Panel::runs).collect();
        let all_x = runs.iter().flatten().flatten().flatten().map(|p| p.0);
        let x = padded_range(all_x, 0.0).unwrap_or(0.0..1.0);
        let each = (area.dim_in_pixel().1.saturating_sub(X_AXIS_ROOM) / n).max(1);
        let breaks: Vec<u32> = (1..n).map(|i| i * each).collect();
        let areas = area.split_by_breakpoints::<u32, u32, _, _>([], breaks);
        // a name in more than one panel (a setting's runs, panel by panel) keeps its colour
        // across them, and every panel names what it shows
        let everyone: Vec<Vec<&str>> = self.panels.iter().map(Panel::names).collect();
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
            let draw = PanelDraw {
                panel,
                runs,
                x: x.clone(),
                x_label: last.then_some(self.x_label),
                colours: across.then_some(shared.as_slice()),
            };
            // a log axis within one decade would show a single tick label (or none): linear
            let logged = panel.log_y.then(|| log_range(ys.clone()));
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
        let names = self.panel.names();
        let size = crate::legend::size(&names);
        let mut top = y.end;
        if self.keyed(&names) {
            let (marks, (pw, ph)) = if log {
                self.marks(
                    &self
                        .builder(&area)
                        .build_cartesian_2d(self.x.clone(), y.clone().log_scale())?,
                )
            } else {
                self.marks(
                    &self
                        .builder(&area)
                        .build_cartesian_2d(self.x.clone(), y.clone())?,
                )
            };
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
        if log {
            self.draw_in(&area, (y.start..top).log_scale(), true, size)
        } else {
            self.draw_in(&area, y.start..top, false, size)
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

    fn draw_in<DB, Y>(
        &self,
        area: &DrawingArea<DB, Shift>,
        y: Y,
        log: bool,
        legend_size: (i32, i32),
    ) -> DrawResult
    where
        DB: DrawingBackend,
        DB::ErrorType: 'static,
        Y: AsRangedCoord<Value = f64>,
        Y::CoordDescType: ValueFormatter<f64>,
    {
        let mut chart = self.builder(area).build_cartesian_2d(self.x.clone(), y)?;
        let x_span = self.x.end - self.x.start;
        let y_span = if log {
            0.0
        } else {
            chart.y_range().end - chart.y_range().start
        };
        let x_fmt = |v: &f64| tick(*v, x_span);
        let y_fmt = |v: &f64| tick(*v, y_span);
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
        let names = self.panel.names();
        let order = self.colours.unwrap_or(&names);
        for (series, runs) in self.panel.series.iter().zip(self.runs) {
            let k = order.iter().position(|n| *n == series.name).unwrap_or(0);
            let first = self.panel.series.iter().position(|s| s.name == series.name);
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
