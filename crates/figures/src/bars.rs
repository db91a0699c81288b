//! One bar per episode (episodes numbered from 1), with a running mean when there are many.
//! Non-finite values get no bar.

use crate::common::{
    finite, font, legend, note, padded_range, palette, tick, DrawResult, Figure, AXIS, NO_DATA,
    TICK,
};
use crate::stroke::Stroke;
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;

pub(crate) struct Bars<'a> {
    pub title: &'a str,
    pub y_label: &'a str,
    pub values: &'a [f64],
    /// the values are fractions: the axis is [0, 1] whatever they are
    pub fraction: bool,
}

/// Mean of the finite values in a trailing window of `w` episodes.
fn running_mean(values: &[f64], w: usize) -> Vec<(f64, f64)> {
    (0..values.len())
        .filter_map(|i| {
            let win = values[(i + 1).saturating_sub(w)..=i]
                .iter()
                .filter(|&&v| finite(v));
            let (sum, n) = win.fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
            (n > 0).then(|| ((i + 1) as f64, sum / n as f64))
        })
        .collect()
}

impl Figure for Bars<'_> {
    fn size(&self) -> (u32, u32) {
        (1000, 600)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        let area = crate::title::titled(root, self.title, 26)?;
        let n = self.values.len();
        let y = padded_range(self.values.iter().copied().chain([0.0]), 0.05).unwrap_or(0.0..1.0);
        let y = if self.fraction {
            0.0..1.0
        } else if y.start > -0.05 * (y.end - y.start) {
            0.0..y.end
        } else {
            y
        };
        let x = 0.5..n.max(1) as f64 + 0.5;
        let build = |top: f64| {
            ChartBuilder::on(&area)
                .margin(15)
                .margin_right(30)
                .x_label_area_size(50)
                .y_label_area_size(80)
                .build_cartesian_2d(x.clone(), y.start..top)
        };
        let mut chart = build(y.end)?;
        // leave a gap between bars only while they are wide enough to show it
        let px_per_bar = chart.plotting_area().dim_in_pixel().0 as f64 / n.max(1) as f64;
        let half = if px_per_bar >= 5.0 { 0.4 } else { 0.5 };
        let w = (n / 20).max(3);
        let mean = (n >= 20).then(|| running_mean(self.values, w));
        let label = format!("running mean ({w} episodes)");
        // the legend where it hides no bar and no stretch of the mean, else above them all
        let mut spot = None;
        if let Some(m) = &mean {
            let size = crate::legend::size(&[&label]);
            let (pw, ph) = chart.plotting_area().dim_in_pixel();
            let marks =
                |chart: &ChartContext<'_, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>| {
                    let (bx, by) = chart.plotting_area().get_base_pixel();
                    let px = |p: (f64, f64)| {
                        let (a, b) = chart.backend_coord(&p);
                        (a - bx, b - by)
                    };
                    let mut out = vec![];
                    for (i, &v) in self.values.iter().enumerate().filter(|(_, v)| finite(**v)) {
                        let x = (i + 1) as f64;
                        // a bar's outline and its middle, top to bottom
                        let (l, r) = (px((x - half, v)), px((x + half, 0.0)));
                        crate::legend::sample(
                            &[(l.0, l.1), (r.0, l.1), (r.0, r.1), (l.0, r.1), (l.0, l.1)],
                            &mut out,
                        );
                        crate::legend::sample(&[px((x, v)), px((x, 0.0))], &mut out);
                    }
                    let line: Vec<(i32, i32)> = m.iter().map(|&p| px(p)).collect();
                    crate::legend::sample(&line, &mut out);
                    out
                };
            let pw_ph = (pw as i32, ph as i32);
            spot = crate::legend::clear_spot(&marks(&chart), pw_ph, size);
            if spot.is_none() {
                let max = self
                    .values
                    .iter()
                    .copied()
                    .chain(m.iter().map(|p| p.1))
                    .filter(|v| finite(*v))
                    .fold(y.start, f64::max);
                let top = crate::legend::raise(
                    y.start,
                    y.end,
                    max,
                    crate::legend::band(size.1),
                    ph as f64,
                    false,
                );
                chart = build(top)?;
                spot = crate::legend::clear_spot(&marks(&chart), pw_ph, size);
            }
        }
        let x_fmt = |v: &f64| match (v - v.round()).abs() < 1e-9 {
            true => format!("{}", v.round()),
            false => String::new(),
        };
        let span = chart.y_range().end - chart.y_range().start;
        let y_fmt = |v: &f64| tick(*v, span);
        chart
            .configure_mesh()
            .disable_x_mesh()
            .light_line_style(BLACK.mix(0.04))
            .bold_line_style(BLACK.mix(0.12))
            .label_style(font(TICK))
            .axis_desc_style(font(AXIS))
            .x_label_formatter(&x_fmt)
            .y_label_formatter(&y_fmt)
            .x_desc("episode")
            .y_desc(self.y_label)
            .draw()?;
        if !self.values.iter().any(|&v| finite(v)) {
            return note(&chart.plotting_area().strip_coord_spec(), NO_DATA);
        }

        let bars = self.values.iter().enumerate().filter(|(_, &v)| finite(v));
        chart.draw_series(bars.map(|(i, &v)| {
            let x = (i + 1) as f64;
            Rectangle::new(
                [(x - half, 0.0), (x + half, v)],
                palette(0).mix(0.85).filled(),
            )
        }))?;
        if let Some(m) = mean {
            let style = palette(1).stroke_width(3);
            let clip = chart.plotting_area().get_pixel_range();
            chart
                .draw_series([Stroke::new(m, style, clip)])?
                .label(label)
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 22, y)], style));
            let (x, y) = spot.unwrap_or((10, 10));
            legend(&mut chart, SeriesLabelPosition::Coordinate(x, y))?;
        }
        Ok(())
    }
}
