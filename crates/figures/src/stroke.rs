//! Thick polylines drawn right on bitmaps. plotters turns a path wider than a pixel into one
//! polygon with mitred corners: a sharp turn becomes a long spike, nothing is clipped to the
//! plot area, and a non-finite point lands at pixel 0 (a line to the image edge). [`Stroke`]
//! drops non-finite points (splitting the path there) and repeated pixels, and on a bitmap draws
//! each segment as a quad and each joint as a round disc, every one clipped to the plot
//! rectangle. Vector output keeps one `<polyline>` per piece (an SVG renderer joins and clips
//! correctly), with its segments clipped the same way.

use plotters::element::{Drawable, PointCollection};
use plotters::style::ShapeStyle;
use plotters_backend::{BackendCoord, DrawingBackend, DrawingErrorKind};
use std::cell::Cell;

thread_local! {
    /// Set while a figure draws its SVG (see `common::save`).
    static VECTOR: Cell<bool> = const { Cell::new(false) };
}

/// Runs `f` with strokes drawn for vector output.
pub(crate) fn vector<T>(f: impl FnOnce() -> T) -> T {
    VECTOR.with(|v| v.set(true));
    let out = f();
    VECTOR.with(|v| v.set(false));
    out
}

/// A polyline in chart coordinates, clipped to `clip` (pixel x and y ranges, the chart's
/// plotting area: `chart.plotting_area().get_pixel_range()`).
pub(crate) struct Stroke<C = (f64, f64)> {
    /// the finite points, and where the path breaks (a non-finite point stood before them)
    points: Vec<C>,
    breaks: Vec<usize>,
    style: ShapeStyle,
    clip: Rect,
}

#[derive(Clone, Copy)]
struct Rect {
    x0: f64,
    x1: f64,
    y0: f64,
    y1: f64,
}

impl<C> Stroke<C> {
    /// Points already finite (a 3-D path), in any chart's coordinates.
    pub(crate) fn of(
        points: Vec<C>,
        style: ShapeStyle,
        clip: (std::ops::Range<i32>, std::ops::Range<i32>),
    ) -> Stroke<C> {
        let (xr, yr) = clip;
        Stroke {
            points,
            breaks: Vec::new(),
            style,
            clip: Rect {
                x0: xr.start as f64,
                x1: xr.end as f64,
                y0: yr.start as f64,
                y1: yr.end as f64,
            },
        }
    }
}

impl Stroke {
    pub(crate) fn new(
        points: impl IntoIterator<Item = (f64, f64)>,
        style: ShapeStyle,
        clip: (std::ops::Range<i32>, std::ops::Range<i32>),
    ) -> Stroke {
        let (mut kept, mut breaks) = (Vec::new(), Vec::new());
        for (x, y) in points {
            if x.is_finite() && y.is_finite() {
                kept.push((x, y));
            } else if breaks.last() != Some(&kept.len()) {
                breaks.push(kept.len());
            }
        }
        Stroke {
            breaks,
            ..Stroke::of(kept, style, clip)
        }
    }
}

impl<'a, C: 'a> PointCollection<'a, C> for &'a Stroke<C> {
    type Point = &'a C;
    type IntoIter = &'a [C];
    fn point_iter(self) -> &'a [C] {
        &self.points
    }
}

impl<C, DB: DrawingBackend> Drawable<DB> for Stroke<C> {
    fn draw<I: Iterator<Item = BackendCoord>>(
        &self,
        pos: I,
        backend: &mut DB,
        _: (u32, u32),
    ) -> Result<(), DrawingErrorKind<DB::ErrorType>> {
        let px: Vec<(f64, f64)> = pos.map(|(x, y)| (x as f64, y as f64)).collect();
        let mut start = 0;
        for end in self.breaks.iter().copied().chain([px.len()]) {
            let mut piece: Vec<(f64, f64)> = px[start..end.min(px.len())].to_vec();
            piece.dedup();
            start = end;
            if piece.len() < 2 {
                continue;
            }
            if VECTOR.with(Cell::get) || self.style.stroke_width <= 1 {
                for run in clip_polyline(&piece, self.clip) {
                    let run: Vec<BackendCoord> = run.iter().map(|&p| to_px(p)).collect();
                    backend.draw_path(run, &self.style)?;
                }
            } else {
                // a third of a pixel more each side: filled polygons leave their right and
                // bottom edges out, which drew steep 2-px lines 1 px wide
                let h = self.style.stroke_width as f64 / 2.0 + 0.35;
                let mut shapes: Vec<Vec<(f64, f64)>> =
                    piece.windows(2).map(|w| quad(w[0], w[1], h)).collect();
                shapes.extend(piece[1..piece.len() - 1].iter().map(|&c| disc(c, h)));
                for s in shapes {
                    let s = clip_polygon(&s, self.clip);
                    if s.len() >= 3 {
                        let s: Vec<BackendCoord> = s.iter().map(|&p| to_px(p)).collect();
                        backend.fill_polygon(s, &self.style.color)?;
                    }
                }
            }
        }
        Ok(())
    }
}

fn to_px((x, y): (f64, f64)) -> BackendCoord {
    (x.round() as i32, y.round() as i32)
}

/// The rectangle around segment a→b, `h` to each side.
fn quad(a: (f64, f64), b: (f64, f64), h: f64) -> Vec<(f64, f64)> {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let l = (dx * dx + dy * dy).sqrt();
    let (nx, ny) = (-dy / l * h, dx / l * h);
    vec![
        (a.0 + nx, a.1 + ny),
        (b.0 + nx, b.1 + ny),
        (b.0 - nx, b.1 - ny),
        (a.0 - nx, a.1 - ny),
    ]
}

/// A disc of radius `h` as a 16-gon (the round joint).
fn disc(c: (f64, f64), h: f64) -> Vec<(f64, f64)> {
    (0..16)
        .map(|k| {
            let t = k as f64 * std::f64::consts::TAU / 16.0;
            (c.0 + h * t.cos(), c.1 + h * t.sin())
        })
        .collect()
}

/// Sutherland–Hodgman: a polygon cut to the rectangle (the rectangle's pixels included).
fn clip_polygon(poly: &[(f64, f64)], r: Rect) -> Vec<(f64, f64)> {
    // each edge as (inside test, intersection with the edge's line)
    type Edge = (
        fn(&(f64, f64), &Rect) -> bool,
        fn((f64, f64), (f64, f64), &Rect) -> (f64, f64),
    );
    let edges: [Edge; 4] = [
        (|p, r| p.0 >= r.x0, |a, b, r| x_cut(a, b, r.x0)),
        (|p, r| p.0 <= r.x1 - 1.0, |a, b, r| x_cut(a, b, r.x1 - 1.0)),
        (|p, r| p.1 >= r.y0, |a, b, r| y_cut(a, b, r.y0)),
        (|p, r| p.1 <= r.y1 - 1.0, |a, b, r| y_cut(a, b, r.y1 - 1.0)),
    ];
    let mut out = poly.to_vec();
    for (inside, cut) in edges {
        let input = std::mem::take(&mut out);
        for (k, &p) in input.iter().enumerate() {
            let q = input[(k + input.len() - 1) % input.len()];
            match (inside(&p, &r), inside(&q, &r)) {
                (true, true) => out.push(p),
                (true, false) => {
                    out.push(cut(q, p, &r));
                    out.push(p);
                }
                (false, true) => out.push(cut(q, p, &r)),
                (false, false) => {}
            }
        }
        if out.is_empty() {
            break;
        }
    }
    out
}

fn x_cut(a: (f64, f64), b: (f64, f64), x: f64) -> (f64, f64) {
    (x, a.1 + (b.1 - a.1) * (x - a.0) / (b.0 - a.0))
}

fn y_cut(a: (f64, f64), b: (f64, f64), y: f64) -> (f64, f64) {
    (a.0 + (b.0 - a.0) * (y - a.1) / (b.1 - a.1), y)
}

/// Liang–Barsky: the polyline's parts inside the rectangle, each a run of points.
fn clip_polyline(pts: &[(f64, f64)], r: Rect) -> Vec<Vec<(f64, f64)>> {
    let mut runs: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut open = false;
    for w in pts.windows(2) {
        let (a, b) = (w[0], w[1]);
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let (mut t0, mut t1) = (0.0f64, 1.0f64);
        let mut keep = true;
        for (p, q) in [
            (-dx, a.0 - r.x0),
            (dx, r.x1 - 1.0 - a.0),
            (-dy, a.1 - r.y0),
            (dy, r.y1 - 1.0 - a.1),
        ] {
            if p == 0.0 {
                keep &= q >= 0.0;
            } else {
                let t = q / p;
                if p < 0.0 {
                    t0 = t0.max(t);
                } else {
                    t1 = t1.min(t);
                }
            }
        }
        if !keep || t0 > t1 {
            open = false;
            continue;
        }
        let (s, e) = (
            (a.0 + t0 * dx, a.1 + t0 * dy),
            (a.0 + t1 * dx, a.1 + t1 * dy),
        );
        if !open || t0 > 0.0 {
            runs.push(vec![s]);
        }
        runs.last_mut().expect("a run was opened").push(e);
        open = t1 >= 1.0;
    }
    runs
}

#[cfg(test)]
mod tests {
    use super::*;
    use plotters::prelude::*;

    /// A zig-zag with hairpin turns, repeated points, a NaN and points far outside, drawn 6 px
    /// wide on a white bitmap with the plot rectangle [40, 160) × [30, 130): no pixel outside
    /// the rectangle may change, and the path must be drawn inside it. (plotters' own thick
    /// `PathElement` fails both: its hairpin spikes and its NaN line reach the image edge.)
    #[test]
    fn a_sharp_path_stays_inside_the_plot_rectangle() {
        let (w, h) = (200u32, 160u32);
        let mut buf = vec![255u8; (w * h * 3) as usize];
        {
            let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
            // chart coordinates that are the pixels (y down), on the whole image
            let mut chart = ChartBuilder::on(&root)
                .build_cartesian_2d(0f64..w as f64, h as f64..0f64)
                .unwrap();
            let path = vec![
                (45.0, 35.0),
                (155.0, 40.0),
                (50.0, 45.0),
                (50.0, 45.0),
                (155.0, 50.0),
                (f64::NAN, 60.0),
                (60.0, 125.0),
                (150.0, 70.0),
                (60.0, 71.0),
                (400.0, 300.0),
                (-50.0, 100.0),
            ];
            chart
                .draw_series([Stroke::new(path, BLACK.stroke_width(6), (40..160, 30..130))])
                .unwrap();
            root.present().unwrap();
        }
        let (mut inside, mut outside) = (0, 0);
        for y in 0..h {
            for x in 0..w {
                let k = ((y * w + x) * 3) as usize;
                if buf[k..k + 3] != [255, 255, 255] {
                    if (40..160).contains(&x) && (30..130).contains(&y) {
                        inside += 1;
                    } else {
                        outside += 1;
                    }
                }
            }
        }
        assert_eq!(outside, 0, "pixels drawn outside the plot rectangle");
        assert!(inside > 2000, "the path is drawn: {inside} pixels");
    }

    #[test]
    fn polylines_are_cut_at_the_rectangle() {
        let r = super::Rect {
            x0: 0.0,
            x1: 11.0,
            y0: 0.0,
            y1: 11.0,
        };
        // in, out and back in: two runs, each ending on the border
        let runs = clip_polyline(&[(5.0, 5.0), (20.0, 5.0), (5.0, 8.0)], r);
        assert_eq!(runs.len(), 2, "{runs:?}");
        assert_eq!(runs[0], vec![(5.0, 5.0), (10.0, 5.0)]);
        assert_eq!(runs[1][1], (5.0, 8.0));
        assert!((runs[1][0].0 - 10.0).abs() < 1e-12);
        // wholly outside: nothing
        assert!(clip_polyline(&[(20.0, 20.0), (30.0, 25.0)], r).is_empty());
        // a square half outside is cut to the part inside
        let sq = clip_polygon(&[(5.0, 5.0), (15.0, 5.0), (15.0, 15.0), (5.0, 15.0)], r);
        assert!(
            sq.iter().all(|p| p.0 <= 10.0 && p.1 <= 10.0 && p.0 >= 5.0),
            "{sq:?}"
        );
        assert_eq!(sq.len(), 4);
    }
}
