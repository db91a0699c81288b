//! What a contour draws over its field, each with its legend entry: the basin's edge, the
//! sharpness ring, the marked points, the path and its markers; and the legend itself.

use super::{isoline, Chart, Contour};
use crate::common::{legend, mark, DrawResult, Mark};
use crate::stroke::Stroke;
use crate::PathPoint;
use plotters::prelude::*;
use std::ops::Range;

type Segment = [(f64, f64); 2];

/// What is drawn over the field, in the plane's coordinates, each with its legend entry: the
/// basin's edge and the sharpness ring, the marked points, the path and its markers.
pub(super) struct Overlay<'c> {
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
    pub(super) fn new(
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
    pub(super) fn keyed(&self) -> bool {
        !self.path.is_empty() || self.points.is_some()
    }

    /// The legend's entries, in the order drawn.
    pub(super) fn names(&self) -> Vec<&str> {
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
    pub(super) fn pixels<DB: DrawingBackend>(&self, chart: &Chart<'_, DB>) -> Vec<(i32, i32)> {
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
    pub(super) fn draw<'a, DB: DrawingBackend + 'a>(&self, chart: &mut Chart<'a, DB>) -> DrawResult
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
    pub(super) fn key<'a, DB: DrawingBackend + 'a>(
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
