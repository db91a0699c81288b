//! Filled contour map of a loss surface with isolines (marching squares) and the optimisation
//! path on top. Levels are quantiles when the loss is concentrated near its minimum (e.g. spans
//! decades), evenly spaced otherwise; the colour bar shows one band per level interval.

use crate::common::{
    finite, fmt_sig, font, note, padded_range, tick, viridis, ColorBar, DrawResult, Figure, AXIS,
    NO_DATA, TICK,
};
use crate::{PathPoint, Surface};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::ops::Range;

mod levels;
mod overlay;
pub(crate) use levels::{bounds, labelled};
use levels::{fill, isoline};
use overlay::Overlay;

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
