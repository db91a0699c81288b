//! Values by category (issue 34): a column of points per category and group on a categorical
//! axis (one tick per category, named; no ticks between), each group its own colour, named in a
//! key beside the plot with its count (a group with no value is not named). When the categories
//! are a series (times of training), each group's medians are joined by a line over its shaded
//! interquartile band; else each category shows its median as a short bar, and no line joins
//! categories that are not a series.

use crate::axis::Axis;
use crate::common::{
    finite, font, note, padded_range, palette, DrawResult, Figure, AXIS, NO_DATA, TICK,
};
use crate::StripGroup;
use plotters::coord::Shift;
use plotters::prelude::*;

pub(crate) struct Strip<'a> {
    pub title: &'a str,
    pub subtitle: &'a str,
    pub x_label: &'a str,
    pub y_label: &'a str,
    pub categories: &'a [String],
    pub groups: &'a [StripGroup],
    pub joined: bool,
}

/// Half the width of a category that a group's column of points may take.
const COLUMN: f64 = 0.32;

impl StripGroup {
    fn finite(&self) -> impl Iterator<Item = (usize, f64)> + '_ {
        self.values
            .iter()
            .enumerate()
            .flat_map(|(k, v)| v.iter().map(move |&y| (k, y)))
            .filter(|p| finite(p.1))
    }

    fn stated(&self) -> impl Iterator<Item = (usize, [f64; 3])> + '_ {
        self.quartiles
            .iter()
            .enumerate()
            .filter_map(|(k, q)| Some((k, (*q)?)))
            .filter(|(_, q)| q.iter().all(|v| finite(*v)))
    }

    fn drawn(&self) -> bool {
        self.finite().next().is_some()
    }
}

impl Strip<'_> {
    /// Each shown group's x offset within its category: side by side, centred.
    fn offsets(&self) -> Vec<f64> {
        let n = self.groups.iter().filter(|g| g.drawn()).count().max(1);
        let step = 2.0 * COLUMN / n as f64;
        (0..n).map(|i| -COLUMN + step * (i as f64 + 0.5)).collect()
    }

    /// The key in its own column: the group's marker (on a line, when joined) and its name.
    fn key<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        let rows: Vec<(&str, RGBColor, bool)> = self
            .groups
            .iter()
            .filter(|g| g.drawn())
            .map(|g| (g.name.as_str(), palette(g.colour), g.hollow))
            .collect();
        crate::scatter::key_column(area, &rows, self.joined)
    }
}

fn marker<C>(at: C, c: RGBColor, hollow: bool) -> Circle<C, i32> {
    match hollow {
        true => Circle::new(at, 4, c.stroke_width(2)),
        false => Circle::new(at, 4, c.mix(0.8).filled()),
    }
}

/// A fixed spread of the `i`th of `n` points across a column of half-width `w` (the golden
/// ratio's sequence: points apart without a random draw, the same for the same data).
fn spread(i: usize, n: usize, w: f64) -> f64 {
    if n <= 1 {
        return 0.0;
    }
    let u = (i as f64 * 0.618_033_988_749_895).fract();
    (u - 0.5) * 2.0 * w
}

impl Figure for Strip<'_> {
    fn size(&self) -> (u32, u32) {
        (1000, 700)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        let mut area = crate::title::titled(root, self.title, 26)?;
        if !self.subtitle.is_empty() {
            area = crate::title::titled(&area, self.subtitle, AXIS)?;
        }
        let ys = self.groups.iter().flat_map(|g| {
            let q = g.stated().flat_map(|(_, q)| q);
            g.finite().map(|p| p.1).chain(q).collect::<Vec<_>>()
        });
        let Some(y) = padded_range(ys, 0.05) else {
            return note(&area, NO_DATA);
        };
        let names = self
            .groups
            .iter()
            .filter(|g| g.drawn())
            .map(|g| g.name.as_str());
        let side = crate::scatter::key_width(names);
        let (w, _) = area.dim_in_pixel();
        let (main, key) = area.split_horizontally(w.saturating_sub(side));

        let x = Axis::categories(self.categories);
        let y_axis = Axis::linear(y, 8);
        let (xl, yl) = (x.labels(), y_axis.labels());
        let mut chart = ChartBuilder::on(&main)
            .margin(15)
            .margin_right(20)
            .x_label_area_size(50)
            .y_label_area_size(85)
            .build_cartesian_2d(x, y_axis)?;
        // the category names at the largest tick size (down to 14) that fits a category's width
        let each =
            f64::from(chart.plotting_area().dim_in_pixel().0) / self.categories.len().max(1) as f64;
        let fits = |s: u32| {
            self.categories
                .iter()
                .all(|c| crate::text::text_width(c, f64::from(s)) + 8.0 <= each)
        };
        let size = (14..=TICK).rev().find(|&s| fits(s)).unwrap_or(14);
        let x_fmt = |v: &f64| xl.of(*v);
        let y_fmt = |v: &f64| yl.of(*v);
        chart
            .configure_mesh()
            .light_line_style(BLACK.mix(0.04))
            .bold_line_style(BLACK.mix(0.12))
            .label_style(font(TICK))
            .x_label_style(font(size))
            .axis_desc_style(font(AXIS))
            .x_label_formatter(&x_fmt)
            .y_label_formatter(&y_fmt)
            .x_desc(self.x_label)
            .y_desc(self.y_label)
            .x_labels(self.categories.len())
            .y_labels(8)
            .draw()?;

        let offsets = self.offsets();
        // half the width of one group's column within a category
        let width = COLUMN / offsets.len() as f64;
        for (g, dx) in self.groups.iter().filter(|g| g.drawn()).zip(offsets) {
            let c = palette(g.colour);
            if self.joined {
                let stated: Vec<(usize, [f64; 3])> = g.stated().collect();
                // the interquartile band, then the median's line over it
                for run in stated.windows(2).filter(|w| w[1].0 == w[0].0 + 1) {
                    let (a, b) = (run[0], run[1]);
                    let (xa, xb) = (a.0 as f64 + dx, b.0 as f64 + dx);
                    let band = vec![(xa, a.1[0]), (xb, b.1[0]), (xb, b.1[2]), (xa, a.1[2])];
                    chart.draw_series(std::iter::once(Polygon::new(band, c.mix(0.15).filled())))?;
                }
                let line: Vec<(f64, f64)> =
                    stated.iter().map(|(k, q)| (*k as f64 + dx, q[1])).collect();
                for part in split_runs(&stated, &line) {
                    chart
                        .draw_series(std::iter::once(PathElement::new(part, c.stroke_width(3))))?;
                }
            }
            for (k, vals) in g.values.iter().enumerate() {
                let n = vals.len();
                let pts = vals
                    .iter()
                    .enumerate()
                    .filter(|(_, v)| finite(**v))
                    .map(|(i, &v)| (k as f64 + dx + spread(i, n, 0.8 * width), v));
                chart.draw_series(pts.map(|p| marker(p, c, g.hollow)))?;
            }
            // each category's median as a short bar across its column (when joined, where no
            // line reaches it: a median with no stated neighbour)
            let stated: Vec<usize> = g.stated().map(|(k, _)| k).collect();
            let neighboured =
                |k: usize| stated.contains(&(k + 1)) || k > 0 && stated.contains(&(k - 1));
            for (k, q) in g.stated().filter(|(k, _)| !self.joined || !neighboured(*k)) {
                let x0 = k as f64 + dx;
                let bar = [(x0 - width, q[1]), (x0 + width, q[1])];
                chart.draw_series(std::iter::once(PathElement::new(bar, c.stroke_width(3))))?;
            }
        }
        self.key(&key)
    }
}

/// The median line in pieces, broken where a category between has no stated quartiles.
fn split_runs(stated: &[(usize, [f64; 3])], line: &[(f64, f64)]) -> Vec<Vec<(f64, f64)>> {
    let mut out: Vec<Vec<(f64, f64)>> = vec![];
    for (i, p) in line.iter().enumerate() {
        let joined = i > 0 && stated[i].0 == stated[i - 1].0 + 1;
        match (joined, out.last_mut()) {
            (true, Some(run)) => run.push(*p),
            _ => out.push(vec![*p]),
        }
    }
    out
}
