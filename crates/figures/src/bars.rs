//! One bar per episode (episodes numbered from 1), with a running mean when there are many.
//! Non-finite values get no bar.

use crate::common::{
    finite, font, legend, note, padded_range, palette, tick, DrawResult, Figure, AXIS, NO_DATA,
    TICK,
};
use crate::stroke::Stroke;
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
        let area = root.titled(self.title, font(26))?;
        let n = self.values.len();
        let y = padded_range(self.values.iter().copied().chain([0.0]), 0.05).unwrap_or(0.0..1.0);
        let y = if self.fraction {
            0.0..1.0
        } else if y.start > -0.05 * (y.end - y.start) {
            0.0..y.end
        } else {
            y
        };
        let mut chart = ChartBuilder::on(&area)
            .margin(15)
            .margin_right(30)
            .x_label_area_size(50)
            .y_label_area_size(80)
            .build_cartesian_2d(0.5..n.max(1) as f64 + 0.5, y)?;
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

        // leave a gap between bars only while they are wide enough to show it
        let px_per_bar = chart.plotting_area().dim_in_pixel().0 as f64 / n as f64;
        let half = if px_per_bar >= 5.0 { 0.4 } else { 0.5 };
        let bars = self.values.iter().enumerate().filter(|(_, &v)| finite(v));
        chart.draw_series(bars.map(|(i, &v)| {
            let x = (i + 1) as f64;
            Rectangle::new(
                [(x - half, 0.0), (x + half, v)],
                palette(0).mix(0.85).filled(),
            )
        }))?;
        if n >= 20 {
            let w = (n / 20).max(3);
            let mean = palette(1).stroke_width(3);
            let clip = chart.plotting_area().get_pixel_range();
            chart
                .draw_series([Stroke::new(running_mean(self.values, w), mean, clip)])?
                .label(format!("running mean ({w} episodes)"))
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 22, y)], mean));
            legend(&mut chart, SeriesLabelPosition::UpperLeft)?;
        }
        Ok(())
    }
}
