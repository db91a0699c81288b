//! A contour's levels (log-spaced, quantiles or even; 1e-12 noise merged; labelled as offsets
//! when their digits read alike) and the field they cut: isolines and the filled bands
//! (marching squares).

use crate::labels::{self, Scale};
use crate::Surface;

const LEVELS: usize = 15;
/// Target raster resolution of the fill along each axis.
const RASTER: usize = 240;

/// `[min, isoline levels strictly between…, max]` of the (finite) `values`: log-spaced when
/// they are positive and span more than a decade (a landscape's walls would otherwise take
/// every level), else at quantiles when most values sit near the minimum, else evenly.
pub(crate) fn bounds(mut values: Vec<f64>) -> Vec<f64> {
    values.sort_by(f64::total_cmp);
    let (Some(&lo), Some(&hi)) = (values.first(), values.last()) else {
        return vec![];
    };
    let median = values[values.len() / 2];
    let decades = lo > 0.0 && hi > 10.0 * lo;
    let skewed = median - lo < 0.1 * (hi - lo);
    let mut out: Vec<f64> = (1..=LEVELS)
        .map(|k| k as f64 / (LEVELS + 1) as f64)
        .map(|q| match (decades, skewed) {
            (true, _) => lo * (hi / lo).powf(q),
            (false, true) => values[(q * (values.len() - 1) as f64).round() as usize],
            (false, false) => lo + q * (hi - lo),
        })
        .filter(|&l| l > lo && l < hi)
        .collect();
    out.dedup();
    out.insert(0, lo);
    out.push(hi);
    out
}

/// Relative float noise of a loss: bounds closer than this times the largest magnitude are one
/// level (a quantile 1e-12 above the minimum drew a band edge of rounding noise).
pub(crate) const NOISE: f64 = 1e-12;

/// The ascending `bounds` with those within [`NOISE`] of the last kept one dropped, the maximum
/// kept as the top bound; one value when all are equal up to noise.
pub(crate) fn merge_noise(bounds: &[f64]) -> Vec<f64> {
    let (Some(&lo), Some(&hi)) = (bounds.first(), bounds.last()) else {
        return vec![];
    };
    let tol = NOISE * lo.abs().max(hi.abs());
    let mut out: Vec<f64> = vec![];
    for &v in bounds {
        if out.last().is_none_or(|&l| v - l > tol) {
            out.push(v);
        }
    }
    if let [_, .., last] = &mut out[..] {
        *last = hi;
    }
    out
}

/// The bounds drawn and their colour bar's labels: [`merge_noise`]d, then, while two
/// neighbouring labels read alike even at the most digits a label shows, the upper one of the
/// pair merged into its band (the maximum stays).
pub(crate) fn labelled(bounds: &[f64]) -> (Vec<f64>, Scale) {
    let mut b = merge_noise(bounds);
    loop {
        let scale = labels::levels(&b);
        let same = scale.labels.windows(2).position(|w| w[0] == w[1]);
        match same {
            Some(i) if b.len() > 2 => {
                b.remove(if i + 2 == b.len() { i } else { i + 1 });
            }
            _ => return (b, scale),
        }
    }
}

/// Marching squares: the isoline segments of `level` over the finite cells of the grid.
pub(super) fn isoline(s: &Surface, level: f64) -> Vec<[(f64, f64); 2]> {
    let (na, nb) = s.dims();
    let mut segs = vec![];
    for i in 1..na {
        for j in 1..nb {
            let corners =
                [(i - 1, j - 1), (i, j - 1), (i, j), (i - 1, j)].map(|(i, j)| s.node(i, j));
            let [Some(c0), Some(c1), Some(c2), Some(c3)] = corners else {
                continue;
            };
            let c = [c0, c1, c2, c3];
            let above = c.map(|p| p.2 >= level);
            let cross: Vec<(f64, f64)> = (0..4)
                .filter(|&e| above[e] != above[(e + 1) % 4])
                .map(|e| {
                    let (p, q) = (c[e], c[(e + 1) % 4]);
                    let f = (level - p.2) / (q.2 - p.2);
                    (p.0 + f * (q.0 - p.0), p.1 + f * (q.1 - p.1))
                })
                .collect();
            match cross[..] {
                [a, b] => segs.push([a, b]),
                // saddle: edges 0..3 all crossed; the centre value decides which pairs join
                [e0, e1, e2, e3] => {
                    let centre = c.iter().map(|p| p.2).sum::<f64>() / 4.0 >= level;
                    if centre == above[0] {
                        segs.extend([[e0, e1], [e2, e3]]);
                    } else {
                        segs.extend([[e3, e0], [e1, e2]]);
                    }
                }
                _ => {}
            }
        }
    }
    segs
}

/// The fill as rectangles of constant band, bilinearly interpolated on a fine raster and merged
/// into runs along alpha (keeps the SVG small).
pub(super) fn fill(s: &Surface, levels: &[f64]) -> Vec<([(f64, f64); 2], usize)> {
    let (na, nb) = s.dims();
    if na < 2 || nb < 2 {
        return vec![];
    }
    let (sa, sb) = (RASTER.div_ceil(na - 1), RASTER.div_ceil(nb - 1));
    let lerp =
        |x: &[f64], i: usize, k: usize, n: usize| x[i] + (x[i + 1] - x[i]) * k as f64 / n as f64;
    let mut rects = vec![];
    for j in 0..nb - 1 {
        for v in 0..sb {
            let (b0, b1) = (lerp(s.beta, j, v, sb), lerp(s.beta, j, v + 1, sb));
            let fy = (v as f64 + 0.5) / sb as f64;
            let mut run: Option<(f64, f64, usize)> = None;
            for i in 0..na - 1 {
                let c = [(i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1)].map(|(i, j)| s.node(i, j));
                for u in 0..sa {
                    let (a0, a1) = (lerp(s.alpha, i, u, sa), lerp(s.alpha, i, u + 1, sa));
                    let band = match c {
                        [Some(p), Some(q), Some(r), Some(t)] => {
                            let fx = (u as f64 + 0.5) / sa as f64;
                            let low = p.2 + (q.2 - p.2) * fx;
                            let high = t.2 + (r.2 - t.2) * fx;
                            Some(levels.partition_point(|&l| l <= low + (high - low) * fy))
                        }
                        _ => None,
                    };
                    run = match (run, band) {
                        (Some((start, _, k)), Some(b)) if k == b => Some((start, a1, k)),
                        (prev, band) => {
                            if let Some((start, end, k)) = prev {
                                rects.push(([(start, b0), (end, b1)], k));
                            }
                            band.map(|b| (a0, a1, b))
                        }
                    };
                }
            }
            if let Some((start, end, k)) = run {
                rects.push(([(start, b0), (end, b1)], k));
            }
        }
    }
    rects
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bowl(n: usize) -> (Vec<f64>, Vec<Vec<f64>>) {
        let g: Vec<f64> = (0..n)
            .map(|i| -1.0 + 2.0 * i as f64 / (n - 1) as f64)
            .collect();
        let loss = g
            .iter()
            .map(|a| g.iter().map(|b| a * a + b * b).collect())
            .collect();
        (g, loss)
    }

    #[test]
    fn isolines_of_a_bowl_lie_on_their_circle() {
        let (g, loss) = bowl(41);
        let s = Surface {
            alpha: &g,
            beta: &g,
            loss: &loss,
        };
        for level in [0.123, 0.517, 0.871] {
            let segs = isoline(&s, level);
            // a closed ring: every endpoint is shared by exactly two segments
            assert!(segs.len() > 20, "{level}: {} segments", segs.len());
            let mut ends = std::collections::HashMap::new();
            for &(a, b) in segs.iter().flatten() {
                let r2 = a * a + b * b;
                assert!((r2 - level).abs() < 2e-3, "{level}: point at r² = {r2}");
                *ends
                    .entry(((a * 1e9).round() as i64, (b * 1e9).round() as i64))
                    .or_insert(0) += 1;
            }
            assert!(ends.values().all(|&n| n == 2), "{level}: ring not closed");
        }
        assert!(isoline(&s, 3.0).is_empty(), "above the maximum");
    }

    #[test]
    fn levels_are_log_spaced_over_decades_and_even_within_one() {
        // 1 … 1000: three decades, each level the same factor above the last
        let b = bounds((0..=300).map(|k| 10f64.powf(k as f64 / 100.0)).collect());
        assert_eq!(b.len(), LEVELS + 2);
        let r: Vec<f64> = b.windows(2).map(|w| w[1] / w[0]).collect();
        let f = 1000f64.powf(1.0 / (LEVELS + 1) as f64);
        assert!(r.iter().all(|x| (x - f).abs() < 1e-9), "{r:?}");
        // 5 … 9, uniform: within a decade, evenly spaced
        let b = bounds((0..=400).map(|k| 5.0 + k as f64 / 100.0).collect());
        let d: Vec<f64> = b.windows(2).map(|w| w[1] - w[0]).collect();
        assert!(d.iter().all(|x| (x - 0.25).abs() < 1e-9), "{d:?}");
    }

    #[test]
    fn saddle_cells_give_two_segments_and_skip_non_finite_cells() {
        let g = [0.0, 1.0];
        let saddle = vec![vec![1.0, 0.0], vec![0.0, 1.0]];
        let s = Surface {
            alpha: &g,
            beta: &g,
            loss: &saddle,
        };
        assert_eq!(isoline(&s, 0.5).len(), 2);
        let holed = vec![vec![1.0, 0.0], vec![f64::NAN, 1.0]];
        let s = Surface {
            alpha: &g,
            beta: &g,
            loss: &holed,
        };
        assert!(isoline(&s, 0.5).is_empty());
    }

    #[test]
    fn levels_are_linear_for_a_bowl_and_quantiles_for_decades() {
        let (_, loss) = bowl(21);
        let b = bounds(loss.concat());
        assert_eq!(b.len(), LEVELS + 2);
        assert_eq!((b[0], b[LEVELS + 1]), (0.0, 2.0));
        assert!((b[1] - 2.0 / 16.0).abs() < 1e-12 && (b[8] - 1.0).abs() < 1e-12);

        let decades: Vec<f64> = (0..1000).map(|i| 10f64.powf(i as f64 / 200.0)).collect();
        let b = bounds(decades);
        assert!(b.windows(2).all(|w| w[0] < w[1]));
        // quantile spacing: each level about the same factor above the previous one
        let ratio = |i: usize| b[i + 1] / b[i];
        assert!((ratio(3) / ratio(12) - 1.0).abs() < 0.05, "{b:?}");
        assert!(bounds(vec![]).is_empty());
        assert_eq!(bounds(vec![3.0; 5]), [3.0, 3.0]);
    }

    #[test]
    fn fill_covers_every_finite_cell_once_with_the_right_band() {
        let (g, mut loss) = bowl(11);
        loss[10][10] = f64::NAN;
        let s = Surface {
            alpha: &g,
            beta: &g,
            loss: &loss,
        };
        let levels = [0.5, 1.0];
        let rects = fill(&s, &levels);
        let area: f64 = rects
            .iter()
            .map(|([p, q], _)| (q.0 - p.0) * (q.1 - p.1))
            .sum();
        let cell = 0.2 * 0.2;
        assert!((area - (100.0 - 1.0) * cell).abs() < 1e-9, "area {area}");
        // each run is one band along a row, so its midpoint lies in that band, up to the
        // bilinear interpolation error of a²+b² (at most h²/2 = 0.02 for grid step h = 0.2)
        for ([p, q], band) in rects {
            let (a, b) = ((p.0 + q.0) / 2.0, (p.1 + q.1) / 2.0);
            let at = |v: f64| levels.partition_point(|&l| l <= v);
            let v = a * a + b * b;
            assert!(
                (at(v - 0.021)..=at(v + 0.021)).contains(&band),
                "({a}, {b}): band {band}"
            );
        }
    }
}

#[cfg(test)]
mod actor_levels {
    use super::*;

    /// The bounds of two chapter-4 actor contours (`ch4-adhdp-basic.seed0` and
    /// `ch4-adhdp-target.seed0`, final PCA plane) as the old colour bars printed them.
    const BASIC: [f64; 12] = [
        223.337922204535,
        223.337922204535,
        223.337922204539,
        223.337922204826,
        223.337922237734,
        223.337927695128,
        223.339512818508,
        223.614943450648,
        239.060010209553,
        291.246734214881,
        333.093792724445,
        415.098257769867,
    ];
    const TARGET: [f64; 17] = [
        247.0039121686,
        247.0050193058,
        247.0053615023,
        247.0054299511,
        247.0054401097,
        247.0054411708,
        247.0054412411,
        247.0054412438,
        247.0054412439,
        247.0116615767,
        247.0831301316,
        247.5367271113,
        249.4023820102,
        255.7656383408,
        266.3281523579,
        272.9184076143,
        278.0485721923,
    ];

    /// Flat at 223.337922204535 up to ±3e-12 of rounding noise for α < 0, rising beyond.
    fn flat_then_rising(n: usize) -> (Vec<f64>, Vec<Vec<f64>>) {
        let g: Vec<f64> = (0..n)
            .map(|i| -1.0 + 2.0 * i as f64 / (n - 1) as f64)
            .collect();
        let loss = (0..n)
            .map(|i| {
                (0..n)
                    .map(|j| {
                        let noise = 1e-12 * (((i * 31 + j * 17) % 7) as f64 - 3.0);
                        223.337922204535 + noise + 50.0 * g[i].max(0.0).powi(2)
                    })
                    .collect()
            })
            .collect();
        (g, loss)
    }

    #[test]
    fn the_flat_half_is_one_band_not_a_staircase_of_noise() {
        let (g, loss) = flat_then_rising(41);
        let s = Surface {
            alpha: &g,
            beta: &g,
            loss: &loss,
        };
        let raw = bounds(s.nodes().map(|p| p.2).collect());
        let bands_left = |levels: &[f64]| {
            let mut b: Vec<usize> = fill(&s, levels)
                .into_iter()
                .filter(|([p, q], _)| p.0 < -0.05 && q.0 > -0.95)
                .map(|(_, k)| k)
                .collect();
            b.sort();
            b.dedup();
            b
        };
        // the quantile levels alone fall inside the noise: the flat half in several bands
        assert!(bands_left(&raw[1..raw.len() - 1]).len() > 1, "{raw:?}");
        let (kept, scale) = labelled(&raw);
        assert_eq!(bands_left(&kept[1..kept.len() - 1]), [0], "{kept:?}");
        assert!(scale.distinct(), "{scale:?}");
    }

    #[test]
    fn actor_bars_label_offsets_from_the_minimum_and_merge_noise() {
        for b in [&BASIC[..], &TARGET[..]] {
            let (kept, s) = labelled(b);
            assert_eq!(kept.len(), s.labels.len());
            assert!(s.distinct(), "{s:?}");
            // no band narrower than the float noise of a loss of this size
            assert!(
                kept.windows(2).all(|w| w[1] - w[0] > NOISE * 300.0),
                "{kept:?}"
            );
            assert_eq!((kept[0], kept.last()), (b[0], b.last()));
            let (base, text) = s.base.clone().expect("offsets from a base");
            assert!(
                s.title("loss").ends_with(&text) && text.len() <= 15,
                "{text}"
            );
            assert_eq!(s.labels[0], "0");
            assert!((base - b[0]).abs() < 1e-9, "{base}");
            // one format: scientific, the same mantissa digits; at most 10 characters
            let mantissa = |l: &str| l.split_once('e').map(|(m, _)| m.len());
            let digits: Vec<_> = s.labels[1..].iter().map(|l| mantissa(l)).collect();
            assert!(
                digits.windows(2).all(|w| w[0] == w[1] && w[0].is_some()),
                "{s:?}"
            );
            assert!(s.labels.iter().all(|l| l.len() <= 10), "{s:?}");
            // base + label gives the bound back
            for (l, v) in s.labels.iter().zip(&kept) {
                let off: f64 = l.parse().unwrap();
                assert!(
                    (base + off - v).abs() <= 5e-3 * (v - b[0]) + 1e-9,
                    "{l}: {v}"
                );
            }
        }
        // the old labels: 223.337922204535 twice, 247.005441 four times at the old 10 digits
        let (kept, _) = labelled(&BASIC);
        assert_eq!(kept.len(), BASIC.len() - 3);
    }
}
