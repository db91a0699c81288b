//! Where a legend goes so that it hides no data (issue 34): the legend's box measured as
//! plotters will draw it, tried at the plot's corners and edges against the marks' pixels, and
//! when every spot would cover some, room made for it above the data by raising the y axis's top
//! (line panels, bars) or beside the plot by narrowing it (a contour, whose axes are the plane's).

use crate::common::font;
use plotters::element::MultiLineText;

/// The box (w, h) in pixels of the legend [`crate::common::legend`] draws for these labels:
/// plotters' own text layout, plus its 30 px swatch column and 10 px margins.
pub(crate) fn size(labels: &[&str]) -> (i32, i32) {
    let style = font(14);
    let mut text = MultiLineText::<_, &str>::new((0, 0), &style);
    for l in labels {
        text.push_line(*l);
    }
    let (w, h) = text
        .estimate_dimension()
        .unwrap_or((12 * 20, 18 * labels.len() as i32));
    (w + 30 + 20, h + 20)
}

/// Gap between the legend and the plot's edge, and around the legend that marks must keep.
const INSET: i32 = 10;
const CLEAR: i32 = 3;

/// The spots tried, in order (upper corners, upper middle, lower corners, lower middle, the
/// sides' middles), for a box of `size` on a plot of `plot` pixels: the box's top-left corners.
fn spots((pw, ph): (i32, i32), (w, h): (i32, i32)) -> [(i32, i32); 8] {
    let (l, r, m) = (INSET, pw - w - INSET, (pw - w) / 2);
    let (t, b, c) = (INSET, ph - h - INSET, (ph - h) / 2);
    [
        (l, t),
        (r, t),
        (m, t),
        (l, b),
        (r, b),
        (m, b),
        (l, c),
        (r, c),
    ]
}

/// Every spot tried, in order: the corners and edges' middles ([`spots`]), then every 16 px
/// across the plot, so a clear spot between lines is found when the edges have none.
fn all_spots(plot: (i32, i32), size: (i32, i32)) -> impl Iterator<Item = (i32, i32)> {
    let (xs, ys) = (plot.0 - size.0 - INSET, plot.1 - size.1 - INSET);
    let grid = (0..)
        .map(move |k| INSET + 16 * k)
        .take_while(move |&y| y <= ys)
        .flat_map(move |y| {
            (0..)
                .map(move |k| INSET + 16 * k)
                .take_while(move |&x| x <= xs)
                .map(move |x| (x, y))
        });
    spots(plot, size).into_iter().chain(grid)
}

fn covers(m: (i32, i32), (x, y): (i32, i32), (w, h): (i32, i32)) -> bool {
    m.0 >= x - CLEAR && m.0 <= x + w + CLEAR && m.1 >= y - CLEAR && m.1 <= y + h + CLEAR
}

/// The first spot (top-left corner, in pixels from the plot's top-left) where a legend of `size`
/// covers none of `marks` (pixels relative to the plot, sampled along lines and bars), if any.
pub(crate) fn clear_spot(
    marks: &[(i32, i32)],
    plot: (i32, i32),
    size: (i32, i32),
) -> Option<(i32, i32)> {
    if size.0 + 2 * INSET > plot.0 || size.1 + 2 * INSET > plot.1 {
        return None;
    }
    all_spots(plot, size).find(|&spot| !marks.iter().any(|&m| covers(m, spot, size)))
}

/// Points every 2 px along a polyline in pixels, its vertices included.
pub(crate) fn sample(line: &[(i32, i32)], out: &mut Vec<(i32, i32)>) {
    out.extend(line.first());
    for s in line.windows(2) {
        let ((x0, y0), (x1, y1)) = (s[0], s[1]);
        let n = ((x1 - x0).abs().max((y1 - y0).abs()) / 2).max(1);
        out.extend((1..=n).map(|k| (x0 + (x1 - x0) * k / n, y0 + (y1 - y0) * k / n)));
    }
}

/// The top of the y range lo..hi raised so that the top `band` pixels of a plot `ph` pixels
/// tall lie above every value up to `max` (the data's largest): on a linear axis,
/// ph·(top − max)/(top − lo) ≥ band; on a log axis the same in log₁₀. Unchanged when the data
/// already stay below the band, or when the band would take most of the plot.
pub(crate) fn raise(lo: f64, hi: f64, max: f64, band: f64, ph: f64, log: bool) -> f64 {
    if band.is_nan() || band >= 0.6 * ph || !max.is_finite() {
        return hi;
    }
    let (l, h, m) = if log {
        (lo.log10(), hi.log10(), max.log10())
    } else {
        (lo, hi, max)
    };
    let top = ((m * ph - l * band) / (ph - band)).max(h);
    if log {
        10f64.powf(top)
    } else {
        top
    }
}

/// The band a legend of height `h` needs at the top of a plot.
pub(crate) fn band(h: i32) -> f64 {
    f64::from(h + INSET + 2 * CLEAR)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_clear_spot_is_taken_and_none_when_everything_is_covered() {
        let plot = (400, 300);
        let size = (100, 40);
        // a line along the top: the upper spots are covered, the lower left is free
        let mut top = vec![];
        sample(&[(0, 30), (400, 30)], &mut top);
        assert_eq!(
            clear_spot(&top, plot, size),
            Some((INSET, 300 - 40 - INSET))
        );
        // lines along the top and the bottom: a spot between them, off the edges
        let mut ring = top.clone();
        sample(&[(0, 270), (400, 270)], &mut ring);
        let spot = clear_spot(&ring, plot, size).expect("a spot between the lines");
        assert!(spot.1 > 30 + CLEAR && spot.1 + 40 < 270 - CLEAR, "{spot:?}");
        // horizontal lines every 40 px leave no room for a 40 px box anywhere
        let mut all = vec![];
        for y in (0..=300).step_by(40) {
            sample(&[(0, y), (400, y)], &mut all);
        }
        assert_eq!(clear_spot(&all, plot, size), None);
        // a box too big for the plot has no spot
        assert_eq!(clear_spot(&[], (100, 50), size), None);
    }

    #[test]
    fn raising_the_top_leaves_the_band_above_the_data() {
        // linear: data up to 10 on 0..10, a 60 px band on a 300 px plot
        let top = raise(0.0, 10.0, 10.0, 60.0, 300.0, false);
        let px = |v: f64| 300.0 * (top - v) / (top - 0.0);
        assert!((px(10.0) - 60.0).abs() < 1e-9, "{top}");
        // log: the same in decades
        let top = raise(1e-3, 1e2, 1e2, 60.0, 300.0, true);
        let px = |v: f64| 300.0 * (top.log10() - v.log10()) / (top.log10() - (-3.0));
        assert!((px(1e2) - 60.0).abs() < 1e-9, "{top}");
        // data already clear of the band: unchanged
        assert_eq!(raise(0.0, 10.0, 5.0, 60.0, 300.0, false), 10.0);
    }
}
