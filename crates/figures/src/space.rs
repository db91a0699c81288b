//! The 3-D frame of the curve and scatter figures: surface_3d's view, axes and tick labels, the
//! data's (x, y) on the floor and z vertical (as the surface's α, β and loss), and the three
//! axis names beside their edges.

use crate::common::{finite, font, padded_range, tick};
use plotters::coord::cartesian::Cartesian3d;
use plotters::coord::ranged1d::Ranged;
use plotters::coord::ranged3d::{ProjectionMatrix, ProjectionMatrixBuilder};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::error::Error;
use std::ops::Range;

pub(crate) type Chart3d<'a, DB> =
    ChartContext<'a, DB, Cartesian3d<RangedCoordf64, RangedCoordf64, RangedCoordf64>>;

/// The view of every 3-D figure.
pub(crate) fn view(mut p: ProjectionMatrixBuilder) -> ProjectionMatrix {
    p.yaw = 0.65;
    p.pitch = 0.45;
    p.scale = 0.85;
    p.into_matrix()
}

/// A data point `[x, y, z]` in plotters' axis order (its y axis is the vertical one).
pub(crate) fn at(p: [f64; 3]) -> (f64, f64, f64) {
    (p[0], p[2], p[1])
}

/// Whether all three coordinates are drawable.
pub(crate) fn usable(p: &[f64; 3]) -> bool {
    p.iter().all(|&v| finite(v))
}

/// The padded data ranges of x, y and z over `points` (all [`usable`]), `None` if empty.
pub(crate) fn bounds(points: &[[f64; 3]]) -> Option<[Range<f64>; 3]> {
    let axis = |k: usize| padded_range(points.iter().map(|p| p[k]), 0.03);
    Some([axis(0)?, axis(1)?, axis(2)?])
}

const TICK: i32 = 5;
/// the tick labels of every figure (14.5 px)
const LABEL_PX: u32 = crate::common::TICK;
const NAME_PX: u32 = 18;

/// The 3-D chart over `ranges` with its axes drawn and named by `labels` (x, y, z).
pub(crate) fn frame<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    ranges: &[Range<f64>; 3],
    labels: [&str; 3],
) -> Result<Chart3d<'a, DB>, Box<dyn Error>>
where
    DB::ErrorType: 'static,
{
    let [x, y, z] = ranges.clone();
    let mut chart = ChartBuilder::on(area)
        .margin(20)
        .margin_bottom(55)
        .build_cartesian_3d(x.clone(), z.clone(), y.clone())?;
    chart.with_projection(view);
    let spans = ranges.clone().map(|r| r.end - r.start);
    let fmt = |axis: usize| move |v: &f64| tick(*v, spans[axis]);
    let (fx, fz) = (fmt(0), fmt(2));
    // the y labels end short of the front corner, where the last x label is
    let y_end = y.end;
    let fy = move |v: &f64| match y_end - v < 0.1 * spans[1] {
        true => String::new(),
        false => tick(*v, spans[1]),
    };
    chart
        .configure_axes()
        .label_style(font(LABEL_PX))
        .tick_size(TICK)
        .x_formatter(&fx)
        .y_formatter(&fz)
        .z_formatter(&fy)
        .x_labels(6)
        .y_labels(6)
        .z_labels(6)
        .light_grid_style(BLACK.mix(0.04))
        .draw()?;

    // Each axis name sits beside the edge plotters labels for this view, pushed out from the
    // box (perpendicular to the edge on screen) past that edge's tick labels; the vertical
    // name turned upright.
    let mid = |r: &Range<f64>| (r.start + r.end) / 2.0;
    let (x0, x1, y0, y1, z0, z1) = (x.start, x.end, y.start, y.end, z.start, z.end);
    let centre = [mid(&x), mid(&y), mid(&z)];
    let label_size =
        |text: &str, px: u32| area.estimate_text_size(text, &font(px)).unwrap_or((0, 0));
    let widest = |r: &Range<f64>, f: &dyn Fn(&f64) -> String| {
        let keys = RangedCoordf64::from(r.clone()).key_points(6);
        let sizes = keys.iter().map(|v| label_size(&f(v), LABEL_PX));
        sizes.fold((0, 0), |(w, h), (a, b)| (w.max(a), h.max(b)))
    };
    let coord = chart.as_coord_spec().clone();
    let px = |p: [f64; 3]| {
        let (u, v) = coord.translate(&at(p));
        (f64::from(u), f64::from(v))
    };
    // (name, labelled edge from, to, its widest tick label, whether the name stands upright)
    type Edge<'s> = (&'s str, [f64; 3], [f64; 3], (u32, u32), bool);
    let edges: [Edge; 3] = [
        (
            labels[0],
            [x0, y1, z0],
            [x1, y1, z0],
            widest(&x, &fx),
            false,
        ),
        (
            labels[1],
            [x1, y0, z0],
            [x1, y1, z0],
            widest(&y, &fy),
            false,
        ),
        (labels[2], [x0, y1, z0], [x0, y1, z1], widest(&z, &fz), true),
    ];
    let c = px(centre);
    for (text, a, b, ticks, upright) in edges {
        let m = [0, 1, 2].map(|k| (a[k] + b[k]) / 2.0);
        let ((ua, va), (ub, vb), (um, vm)) = (px(a), px(b), px(m));
        let len = (ub - ua).hypot(vb - va).max(1e-9);
        let mut n = ((vb - va) / len, -(ub - ua) / len);
        if n.0 * (um - c.0) + n.1 * (vm - c.1) < 0.0 {
            n = (-n.0, -n.1);
        }
        let (w, h) = label_size(text, NAME_PX);
        let (w, h) = if upright { (h, w) } else { (w, h) };
        let (nx, ny) = (n.0.abs(), n.1.abs());
        let ticks = nx * f64::from(ticks.0) + ny * f64::from(ticks.1);
        let d = f64::from(2 * TICK) + ticks + 12.0 + (nx * f64::from(w) + ny * f64::from(h)) / 2.0;
        let offset = ((n.0 * d).round() as i32, (n.1 * d).round() as i32);
        let mut style = font(NAME_PX).pos(Pos::new(HPos::Center, VPos::Center));
        if upright {
            style = style.transform(FontTransform::Rotate270);
        }
        let name = EmptyElement::at(at(m)) + Text::new(text.to_string(), offset, style);
        chart.plotting_area().draw(&name)?;
    }
    Ok(chart)
}
