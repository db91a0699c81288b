//! The statistics of seed sweeps: ranks, Spearman's ρ, the Mann–Whitney U test, the AUC,
//! medians, and bootstrap percentile intervals. Ranks and the U test are statrs's (its p-value
//! is scipy's asymptotic one, with the continuity correction); the rest is a few lines each on
//! top of them. Every function is checked against numpy and scipy on the committed fixtures of
//! `scripts/stats-fixtures.py` (tests/fixtures/stats).
//!
//! Non-finite values are not data: every function here takes finite samples, and the callers
//! drop the runs whose index is undefined (and say how many).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use statrs::statistics::{Data, OrderStatistics, RankTieBreaker};
use statrs::stats_tests::mannwhitneyu::{mannwhitneyu, MannWhitneyUMethod};
use statrs::stats_tests::Alternative;

/// Ranks from 1, ties given their average rank (scipy's `rankdata`).
pub fn ranks(x: &[f64]) -> Vec<f64> {
    Data::new(x.to_vec()).ranks(RankTieBreaker::Average)
}

/// Pearson's r; `None` when either sample is constant (or shorter than 2).
pub fn pearson(x: &[f64], y: &[f64]) -> Option<f64> {
    assert_eq!(x.len(), y.len(), "pearson: paired samples");
    if x.len() < 2 {
        return None;
    }
    let n = x.len() as f64;
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (a, b) in x.iter().zip(y) {
        let (dx, dy) = (a - mx, b - my);
        sxy += dx * dy;
        sxx += dx * dx;
        syy += dy * dy;
    }
    (sxx > 0.0 && syy > 0.0).then(|| (sxy / (sxx * syy).sqrt()).clamp(-1.0, 1.0))
}

/// Spearman's ρ: Pearson's r of the average ranks (scipy's `spearmanr`).
pub fn spearman(x: &[f64], y: &[f64]) -> Option<f64> {
    pearson(&ranks(x), &ranks(y))
}

/// A two-sided Mann–Whitney U test of x against y.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MannWhitney {
    /// U of x: the pairs with x > y, plus half the ties
    pub u: f64,
    /// two-sided, from the normal approximation with the tie and continuity corrections
    pub p: f64,
}

/// The test, or `None` when a sample is empty.
pub fn mann_whitney(x: &[f64], y: &[f64]) -> Option<MannWhitney> {
    let (u, p) = mannwhitneyu(
        x,
        y,
        MannWhitneyUMethod::AsymptoticInclContinuityCorrection,
        Alternative::TwoSided,
    )
    .ok()?;
    Some(MannWhitney { u, p })
}

/// The AUC of a score that should be larger for `pos`: P(X_pos > X_neg) + ½·P(X_pos = X_neg),
/// i.e. U / (n_pos · n_neg). `None` when a group is empty.
pub fn auc(pos: &[f64], neg: &[f64]) -> Option<f64> {
    let m = mann_whitney(pos, neg)?;
    Some(m.u / (pos.len() * neg.len()) as f64)
}

/// The median (the mean of the middle two for an even count); `None` for no data.
pub fn median(x: &[f64]) -> Option<f64> {
    let mut s = x.to_vec();
    s.sort_by(f64::total_cmp);
    let n = s.len();
    match n {
        0 => None,
        _ if n % 2 == 1 => Some(s[n / 2]),
        _ => Some(0.5 * (s[n / 2 - 1] + s[n / 2])),
    }
}

/// The q-quantile (0 ≤ q ≤ 1) of ascending `sorted`, linear between order statistics
/// (numpy's default `percentile` method).
pub fn quantile_sorted(sorted: &[f64], q: f64) -> f64 {
    let h = (sorted.len() - 1) as f64 * q;
    let lo = h.floor() as usize;
    let hi = (lo + 1).min(sorted.len() - 1);
    sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo])
}

/// The central `level` interval of the values (a bootstrap distribution), by percentiles;
/// `None` for no values.
pub fn percentile_interval(values: &[f64], level: f64) -> Option<(f64, f64)> {
    if values.is_empty() {
        return None;
    }
    let mut s = values.to_vec();
    s.sort_by(f64::total_cmp);
    let a = (1.0 - level) / 2.0;
    Some((quantile_sorted(&s, a), quantile_sorted(&s, 1.0 - a)))
}

/// Bootstrap replicates of a statistic of one sample of `n`: `reps` resamples of n indices
/// drawn with replacement from a ChaCha8 stream seeded with `seed` (the same seed, the same
/// resamples, on any machine). A resample on which the statistic is undefined is dropped.
pub fn bootstrap(
    n: usize,
    reps: usize,
    seed: u64,
    stat: impl Fn(&[usize]) -> Option<f64>,
) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut idx = vec![0; n];
    (0..reps)
        .filter_map(|_| {
            idx.iter_mut().for_each(|i| *i = rng.gen_range(0..n));
            stat(&idx)
        })
        .collect()
}

/// The same for a statistic of two independent groups, each resampled within itself.
pub fn bootstrap2(
    n1: usize,
    n2: usize,
    reps: usize,
    seed: u64,
    stat: impl Fn(&[usize], &[usize]) -> Option<f64>,
) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut a, mut b) = (vec![0; n1], vec![0; n2]);
    (0..reps)
        .filter_map(|_| {
            a.iter_mut().for_each(|i| *i = rng.gen_range(0..n1));
            b.iter_mut().for_each(|i| *i = rng.gen_range(0..n2));
            stat(&a, &b)
        })
        .collect()
}

/// The values at `idx`.
pub fn pick(x: &[f64], idx: &[usize]) -> Vec<f64> {
    idx.iter().map(|&i| x[i]).collect()
}
