//! A curve in 3-D, coloured from start (dark) to end (yellow) by its points' order, with start
//! and end marked. A point with a non-finite coordinate breaks the curve.

use crate::common::{legend, mark, note, quiet_corner, viridis, DrawResult, Figure, Mark, NO_DATA};
use crate::space::{at, bounds, frame, usable};
use crate::stroke::Stroke;
use plotters::coord::Shift;
use plotters::prelude::*;

pub(crate) struct Line3d<'a> {
    pub title: &'a str,
    pub labels: [&'a str; 3],
    pub points: &'a [[f64; 3]],
}

/// Colour steps along the curve (consecutive segments of one step are one polyline).
const STEPS: f64 = 64.0;

/// The polylines of the curve with their colour step: runs of consecutive usable points cut
/// wherever the step changes (the cut point shared) or a point is unusable.
fn pieces(points: &[[f64; 3]]) -> Vec<(usize, Vec<[f64; 3]>)> {
    let idx: Vec<usize> = (0..points.len()).filter(|&i| usable(&points[i])).collect();
    let (Some(&first), Some(&last)) = (idx.first(), idx.last()) else {
        return vec![];
    };
    let len = (last - first).max(1) as f64;
    // the step of the segment from point i to i + 1
    let step =
        |i: usize| ((((i - first) as f64 + 0.5) / len * STEPS) as usize).min(STEPS as usize - 1);
    let mut out: Vec<(usize, Vec<[f64; 3]>)> = vec![];
    let mut end = None; // index of the last point of the last piece
    for w in idx.windows(2) {
        let (i, j) = (w[0], w[1]);
        if j != i + 1 {
            continue;
        }
        let s = step(i);
        match out.last_mut() {
            Some((k, line)) if *k == s && end == Some(i) => line.push(points[j]),
            _ => out.push((s, vec![points[i], points[j]])),
        }
        end = Some(j);
    }
    out
}

/// The colour of step `k`.
fn colour(k: usize) -> RGBColor {
    viridis((k as f64 + 0.5) / STEPS)
}

impl Figure for Line3d<'_> {
    fn size(&self) -> (u32, u32) {
        (1000, 750)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        let area = crate::title::titled(root, self.title, 26)?;
        let idx: Vec<usize> = (0..self.points.len())
            .filter(|&i| usable(&self.points[i]))
            .collect();
        let finite: Vec<[f64; 3]> = idx.iter().map(|&i| self.points[i]).collect();
        let Some(ranges) = bounds(&finite) else {
            return note(&area, NO_DATA);
        };
        let mut chart = frame(&area, &ranges, self.labels)?;

        let coord = chart.as_coord_spec().clone();
        // a piece as it is drawn: points closer than 4 px on screen to the last one kept are
        // dropped (the last point stays), since a wide polyline through sub-pixel zig-zags
        // comes out hairy
        let on_screen = |line: &[[f64; 3]]| {
            let mut out: Vec<(f64, f64, f64)> = vec![];
            let mut last: Option<(i32, i32)> = None;
            for (k, &p) in line.iter().enumerate() {
                let (q, s) = (at(p), coord.translate(&at(p)));
                let far = match last {
                    Some(l) => (s.0 - l.0).pow(2) + (s.1 - l.1).pow(2) >= 16,
                    None => true,
                };
                if !far && k + 1 == line.len() && out.len() > 1 {
                    out.pop();
                }
                if far || k + 1 == line.len() {
                    out.push(q);
                    last = Some(s);
                }
            }
            out
        };
        let pieces = pieces(self.points);
        let floor = ranges[2].start;
        let shadow = BLACK.mix(0.3).stroke_width(1);
        chart.draw_series(pieces.iter().map(|(_, line)| {
            let flat: Vec<[f64; 3]> = line.iter().map(|p| [p[0], p[1], floor]).collect();
            PathElement::new(on_screen(&flat), shadow)
        }))?;
        let clip = chart.plotting_area().get_pixel_range();
        chart.draw_series(pieces.iter().map(|(k, line)| {
            Stroke::of(on_screen(line), colour(*k).stroke_width(2), clip.clone())
        }))?;
        // isolated points (both neighbours unusable) as dots
        let (first, last) = (idx[0], idx[idx.len() - 1]);
        let lone = idx.iter().filter(|&&i| {
            let ok = |j: Option<usize>| {
                j.is_some_and(|j| j < self.points.len() && usable(&self.points[j]))
            };
            !ok(i.checked_sub(1)) && !ok(Some(i + 1))
        });
        chart.draw_series(lone.map(|&i| {
            let t = (i - first) as f64 / (last - first).max(1) as f64;
            Circle::new(at(self.points[i]), 3, viridis(t).filled())
        }))?;

        let mut ends = vec![(Mark::Start, first, "start")];
        ends.extend((last != first).then_some((Mark::End, last, "end")));
        for (kind, i, label) in ends {
            chart
                .draw_series([mark(kind, at(self.points[i]))])?
                .label(label)
                .legend(move |c| mark(kind, c));
        }
        let (xs, ys) = chart.plotting_area().get_pixel_range();
        let norm = |p: &[f64; 3]| {
            let (px, py) = coord.translate(&at(*p));
            (
                f64::from(px - xs.start) / f64::from((xs.end - xs.start).max(1)),
                1.0 - f64::from(py - ys.start) / f64::from((ys.end - ys.start).max(1)),
            )
        };
        legend(&mut chart, quiet_corner(finite.iter().map(norm)))?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pieces_follow_the_colour_steps_and_break_at_gaps() {
        let line: Vec<[f64; 3]> = (0..1001).map(|i| [i as f64, 0.0, 0.0]).collect();
        let p = pieces(&line);
        assert_eq!(p.len(), STEPS as usize);
        assert!(p.windows(2).all(|w| w[0].0 + 1 == w[1].0));
        // the pieces share their cut points and together hold every segment once
        assert_eq!(p.iter().map(|(_, l)| l.len() - 1).sum::<usize>(), 1000);
        assert!(p.windows(2).all(|w| w[0].1.last() == w[1].1.first()));

        let mut holed = line[..10].to_vec();
        holed[4][1] = f64::NAN;
        let p = pieces(&holed);
        let segments: usize = p.iter().map(|(_, l)| l.len() - 1).sum();
        assert_eq!(
            segments,
            9 - 2,
            "the two segments touching the hole are gone"
        );
        assert!(pieces(&[]).is_empty() && pieces(&[[f64::NAN; 3]]).is_empty());
        assert!(pieces(&line[..1]).is_empty());
    }
}
