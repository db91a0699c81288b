//! 3-D view of a loss surface: one viridis-coloured quad per grid cell whose four corners are
//! finite, painted back to front, with a colour bar of the raw loss values.

use crate::common::{
    finite, font, key_points, legend, mark, note, padded_range, tick, viridis, ColorBar,
    DrawResult, Figure, Mark, NO_DATA, TICK,
};
use crate::stroke::Stroke;
use crate::Surface;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

pub(crate) struct Surface3d<'a> {
    pub title: &'a str,
    pub surface: &'a Surface<'a>,
    /// the path on the surface (α, β, loss), its last point the reference
    pub path: &'a [(f64, f64, f64)],
    /// the path's legend entry, saying what its heights are
    pub path_name: &'a str,
    /// the vertical axis's name on the colour bar ("loss", "log₁₀ loss") and beside the axis
    /// (kept inside the figure's left edge)
    pub z_name: &'a str,
    pub z_axis: &'a str,
}

impl Surface<'_> {
    /// Grid size actually usable (tolerates ragged input).
    pub(crate) fn dims(&self) -> (usize, usize) {
        let na = self.alpha.len().min(self.loss.len());
        let nb = self.loss[..na].iter().map(Vec::len).min().unwrap_or(0);
        (na, nb.min(self.beta.len()))
    }

    /// (alpha, beta, loss) at a grid node, if all three are finite.
    pub(crate) fn node(&self, i: usize, j: usize) -> Option<(f64, f64, f64)> {
        let p = (self.alpha[i], self.beta[j], self.loss[i][j]);
        (finite(p.0) && finite(p.1) && finite(p.2)).then_some(p)
    }

    /// All finite nodes.
    pub(crate) fn nodes(&self) -> impl Iterator<Item = (f64, f64, f64)> + '_ {
        let (na, nb) = self.dims();
        (0..na).flat_map(move |i| (0..nb).filter_map(move |j| self.node(i, j)))
    }
}

fn mid(r: &std::ops::Range<f64>) -> f64 {
    (r.start + r.end) / 2.0
}

impl Figure for Surface3d<'_> {
    fn size(&self) -> (u32, u32) {
        (1000, 750)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        let area = crate::title::titled(root, self.title, 26)?;
        let s = self.surface;
        let ranges = (
            padded_range(s.nodes().map(|p| p.0), 0.0),
            padded_range(s.nodes().map(|p| p.1), 0.0),
            padded_range(s.nodes().map(|p| p.2), 0.02),
        );
        let (Some(a), Some(b), Some(l)) = ranges else {
            return note(&area, NO_DATA);
        };
        let (lo, hi) = (l.start, l.end);
        // the colour bar and the vertical axis in one format (a constant surface: one band)
        let flat = s
            .nodes()
            .all(|p| Some(p.2) == s.nodes().next().map(|q| q.2));
        let bar = match flat {
            true => ColorBar::gradient(mid(&l), mid(&l), 8, self.z_name),
            false => ColorBar::gradient(lo, hi, 8, self.z_name),
        };
        let z_keys = key_points(lo, hi, 6);
        let base = bar.scale.as_ref().and_then(|s| s.base.as_ref());
        let z_scale = crate::labels::ticks_from(&z_keys, base);
        let z_label = |v: &f64| {
            let near = z_keys
                .iter()
                .position(|k| (k - v).abs() <= 1e-9 * (hi - lo));
            near.map_or_else(|| tick(*v, hi - lo), |i| z_scale.labels[i].clone())
        };
        let z_axis = z_scale.title(self.z_axis);
        let width = area.dim_in_pixel().0;
        let (main, bar_area) = area.split_horizontally(width.saturating_sub(bar.width()));
        let mut chart = ChartBuilder::on(&main)
            .margin(20)
            .margin_bottom(55)
            .build_cartesian_3d(a.clone(), l.clone(), b.clone())?;
        chart.with_projection(crate::space::view);
        let spans = [&a, &l, &b].map(|r| r.end - r.start);
        let fmt = |axis: usize| move |v: &f64| tick(*v, spans[axis]);
        let fa = fmt(0);
        // α's and β's last ticks meet at the front corner: only α's is printed there (the two
        // were drawn one over the other)
        let corner = key_points(a.start, a.end, 6)
            .iter()
            .any(|k| (k - a.end).abs() <= 1e-9 * spans[0]);
        let fb = |v: &f64| match corner && (v - b.end).abs() <= 1e-9 * spans[2] {
            true => String::new(),
            false => tick(*v, spans[2]),
        };
        chart
            .configure_axes()
            .label_style(font(TICK))
            .x_formatter(&fa)
            .y_formatter(&z_label)
            .z_formatter(&fb)
            .x_labels(6)
            .y_labels(6)
            .z_labels(6)
            .light_grid_style(BLACK.mix(0.04))
            .draw()?;

        let (na, nb) = s.dims();
        let coord = chart.as_coord_spec().clone();
        let mut quads: Vec<_> = (1..na)
            .flat_map(|i| (1..nb).map(move |j| (i, j)))
            .filter_map(|(i, j)| {
                let c = [(i - 1, j - 1), (i, j - 1), (i, j), (i - 1, j)].map(|(i, j)| s.node(i, j));
                let c = [c[0]?, c[1]?, c[2]?, c[3]?].map(|(a, b, l)| (a, l, b));
                let mean = c.iter().map(|p| p.1).sum::<f64>() / 4.0;
                let (ca, cb) = ((c[0].0 + c[2].0) / 2.0, (c[0].2 + c[2].2) / 2.0);
                Some((coord.projected_depth(&ca, &mean, &cb), mean, c))
            })
            .collect();
        quads.sort_by_key(|q| std::cmp::Reverse(q.0)); // far (large depth) first
                                                       // cell outlines while cells are big enough for them not to darken the whole surface
        let outline = na.max(nb) <= 60;
        for (_, mean, c) in &quads {
            let colour = viridis((mean - lo) / (hi - lo));
            chart.draw_series([Polygon::new(c.to_vec(), colour.filled())])?;
            if outline {
                let ring = vec![c[0], c[1], c[2], c[3], c[0]];
                chart.draw_series([PathElement::new(ring, BLACK.mix(0.25))])?;
            }
        }

        // Axis names, placed just outside the edges plotters labels for this view angle, each
        // centred there but moved right as far as it takes to start inside the figure (the
        // vertical axis's name sits near the left edge: "return" lost its first letter there)
        let left = font(18).pos(Pos::new(HPos::Left, VPos::Center));
        let (da, db) = ((a.end - a.start) * 0.18, (b.end - b.start) * 0.18);
        let (bx, by) = main.get_base_pixel();
        for (text, at) in [
            ("α", (mid(&a), lo, b.end + db)),
            ("β", (a.end + da, lo, mid(&b))),
            (z_axis.as_str(), (a.start - da, mid(&l), b.end + db)),
        ] {
            let (x, y) = chart.as_coord_spec().translate(&at);
            let w = crate::text::text_width(text, 18.0);
            let x = ((x - bx) as f64 - w / 2.0).max(4.0).round() as i32;
            main.draw(&Text::new(text, (x, y - by), left.clone()))?;
        }

        // the path over the surface (drawn last, so a hill in front does not hide it), and the
        // reference it ends at
        let on: Vec<(f64, f64, f64)> = self
            .path
            .iter()
            .filter(|p| p.0.is_finite() && p.1.is_finite() && p.2.is_finite())
            .map(|&(a, b, l)| (a, l.clamp(lo, hi), b))
            .collect();
        if on.len() >= 2 {
            let clip = chart.plotting_area().get_pixel_range();
            chart.draw_series([Stroke::of(on.clone(), BLACK.stroke_width(4), clip.clone())])?;
            chart
                .draw_series([Stroke::of(on.clone(), WHITE.stroke_width(2), clip)])?
                .label(self.path_name)
                .legend(|(x, y)| {
                    EmptyElement::at((x, y))
                        + PathElement::new([(-10, 0), (12, 0)], BLACK.stroke_width(4))
                        + PathElement::new([(-10, 0), (12, 0)], WHITE.stroke_width(2))
                });
        }
        if let Some(&r) = on.last() {
            chart
                .draw_series([mark(Mark::End, r)])?
                .label("reference")
                .legend(|c| mark(Mark::End, c));
            legend(&mut chart, SeriesLabelPosition::UpperLeft)?;
        }
        bar.draw(&bar_area)
    }
}
