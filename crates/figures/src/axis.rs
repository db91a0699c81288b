//! A 2-D chart's axis whose ticks and labels we choose (issue 34): one number format per axis,
//! through the colour bars' formatter ([`crate::labels`]), log axes with enough labelled ticks,
//! and categorical axes (one tick per category, none between).
//!
//! - linear: plotters' own tick positions and grid, every label of the set formatted at once by
//!   [`crate::labels::ticks`] ("0.9e5, 1.0e5, 1.1e5", never "90000, 1e5, 1.1e5");
//! - log: ticks at 1·10ᵏ, or 1-3, 1-2-5, 1-2-3-5 times the decades, the sparsest set that gives
//!   three labels or more within `max`, every kth decade when the decades alone are too many
//!   ([`log_keys`]); labelled by [`crate::labels::log_ticks`]; the light grid at 1…9·10ᵏ;
//! - categories: ticks at 0, 1, …, n − 1 on −0.5..n − 0.5, named by the caller, no light grid.

use plotters::coord::combinators::{IntoLogRange, LogCoord};
use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint, Ranged};
use plotters::coord::types::RangedCoordf64;
use std::ops::Range;

enum Scale {
    Linear(RangedCoordf64),
    Log(LogCoord<f64>),
}

/// An axis over `f64` with its tick positions and their labels fixed when it is made.
pub(crate) struct Axis {
    scale: Scale,
    bold: Vec<f64>,
    light: Option<Vec<f64>>,
    labels: Vec<String>,
}

/// The tick labels of an [`Axis`], for the mesh's formatter (the axis itself moves into the
/// chart).
#[derive(Clone, Debug)]
pub(crate) struct Labels {
    keys: Vec<f64>,
    labels: Vec<String>,
    span: f64,
    log: bool,
}

impl Labels {
    /// The label of the tick at `v` (a position the axis gave the mesh).
    pub(crate) fn of(&self, v: f64) -> String {
        // a log axis's ticks are decades apart: matched relative to the value, not the span
        let tol = match self.log {
            true => 1e-9 * v.abs(),
            false => 1e-9 * self.span.max(v.abs()),
        };
        match self.keys.iter().position(|k| (k - v).abs() <= tol) {
            Some(i) => self.labels[i].clone(),
            // not one of ours (plotters asks only for those): say the value plainly
            None => crate::common::fmt_sig(v, 5),
        }
    }
}

impl Axis {
    /// A linear axis over `r` with at most `n` labelled ticks (plotters' positions).
    pub(crate) fn linear(r: Range<f64>, n: usize) -> Axis {
        let keys = crate::common::key_points(r.start, r.end, n);
        let labels = crate::labels::ticks(&keys).labels;
        Axis {
            scale: Scale::Linear(r.into()),
            bold: keys,
            light: None,
            labels,
        }
    }

    /// A log axis over `r` (positive) with at most `n` labelled ticks.
    pub(crate) fn log(r: Range<f64>, n: usize) -> Axis {
        let keys = log_keys(r.start, r.end, n);
        let labels = crate::labels::log_ticks(&keys);
        let light = light_log(r.start, r.end);
        Axis {
            scale: Scale::Log(r.log_scale().into()),
            bold: keys,
            light: Some(light),
            labels,
        }
    }

    /// A categorical axis: ticks at 0..n − 1 named `names`, on −0.5..n − 0.5.
    pub(crate) fn categories(names: &[String]) -> Axis {
        let n = names.len().max(1) as f64;
        Axis {
            scale: Scale::Linear((-0.5..n - 0.5).into()),
            bold: (0..names.len()).map(|k| k as f64).collect(),
            light: Some(vec![]),
            labels: names.to_vec(),
        }
    }

    pub(crate) fn labels(&self) -> Labels {
        let r = self.range();
        Labels {
            keys: self.bold.clone(),
            labels: self.labels.clone(),
            span: (r.end - r.start).abs(),
            log: matches!(self.scale, Scale::Log(_)),
        }
    }
}

impl Ranged for Axis {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        match &self.scale {
            Scale::Linear(s) => s.map(value, limit),
            Scale::Log(s) => s.map(value, limit),
        }
    }

    fn key_points<Hint: KeyPointHint>(&self, hint: Hint) -> Vec<f64> {
        if !hint.weight().allow_light_points() {
            return self.bold.clone();
        }
        match (&self.light, &self.scale) {
            (Some(l), _) => l.clone(),
            // a linear axis keeps plotters' light grid
            (None, Scale::Linear(s)) => s.key_points(hint),
            (None, Scale::Log(s)) => s.key_points(hint),
        }
    }

    fn range(&self) -> Range<f64> {
        match &self.scale {
            Scale::Linear(s) => s.range(),
            Scale::Log(s) => s.range(),
        }
    }
}

/// Ticks for a log axis over `lo..hi` (positive): the sparsest of 1, 1-3, 1-2-5 and 1-2-3-5
/// times the powers of ten that puts three or more inside, at most `max` (else the densest set
/// within `max`); when the decades alone are more than `max`, every kth decade.
pub(crate) fn log_keys(lo: f64, hi: f64, max: usize) -> Vec<f64> {
    let max = max.max(2);
    let (d0, d1) = (lo.log10().floor() as i32, hi.log10().ceil() as i32);
    let inside = |v: &f64| *v >= lo * (1.0 - 1e-12) && *v <= hi * (1.0 + 1e-12);
    let decades: Vec<f64> = (d0..=d1).map(pow10).filter(inside).collect();
    if decades.len() > max {
        let k = decades.len().div_ceil(max);
        // every kth decade, counted from a multiple of k so neighbouring figures agree
        return (d0..=d1)
            .filter(|d| d.rem_euclid(k as i32) == 0)
            .map(pow10)
            .filter(inside)
            .collect();
    }
    let sets: [&[f64]; 4] = [&[1.0], &[1.0, 3.0], &[1.0, 2.0, 5.0], &[1.0, 2.0, 3.0, 5.0]];
    let at = |m: &[f64]| -> Vec<f64> {
        (d0..=d1)
            .flat_map(|d| m.iter().map(move |f| f * pow10(d)))
            .filter(inside)
            .collect()
    };
    let fitting: Vec<Vec<f64>> = sets
        .iter()
        .map(|m| at(m))
        .filter(|k| k.len() <= max)
        .collect();
    fitting
        .iter()
        .find(|k| k.len() >= 3)
        .or(fitting.last())
        .cloned()
        .unwrap_or(decades)
}

/// 10ᵈ, exact for the decades a figure shows (`powi` drifts in the last bit for d < 0).
fn pow10(d: i32) -> f64 {
    format!("1e{d}").parse().unwrap_or(f64::NAN)
}

/// The light grid of a log axis: 1…9 times each power of ten inside `lo..hi`.
fn light_log(lo: f64, hi: f64) -> Vec<f64> {
    let (d0, d1) = (lo.log10().floor() as i32, hi.log10().ceil() as i32);
    if d1 - d0 > 12 {
        return vec![];
    }
    (d0..=d1)
        .flat_map(|d| (1..=9).map(move |m| m as f64 * pow10(d)))
        .filter(|v| *v >= lo && *v <= hi)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_log_axis_of_one_decade_has_three_labelled_ticks() {
        // chapter 4's critic norms: 6..80 showed the single label "10" (plotters' decades)
        assert_eq!(log_keys(6.0, 80.0, 6), [10.0, 20.0, 50.0]);
        assert_eq!(log_keys(6.0, 40.0, 6), [10.0, 20.0, 30.0]);
        assert_eq!(log_keys(1.0, 10.0, 6), [1.0, 3.0, 10.0]);
        // chapter 2's 2..150: 1-3 per decade
        assert_eq!(log_keys(2.0, 150.0, 6), [3.0, 10.0, 30.0, 100.0]);
        // many decades: every decade, then every other
        let k = log_keys(1e-4, 1e1, 6);
        assert_eq!(k, [1e-4, 1e-3, 1e-2, 1e-1, 1.0, 10.0]);
        let k = log_keys(1e-8, 1e3, 6);
        assert_eq!(k, [1e-8, 1e-6, 1e-4, 1e-2, 1.0, 1e2]);
    }

    #[test]
    fn each_log_tick_gets_its_own_label() {
        // the spacecraft's critic loss: 1e-8 and 1e-7 both read "1e-8" (matched within the span)
        let a = Axis::log(3e-9..300.0, 6);
        let l = a.labels();
        let shown: Vec<String> = a.bold.iter().map(|&v| l.of(v)).collect();
        let mut unique = shown.clone();
        unique.dedup();
        assert_eq!(unique, shown);
        assert_eq!(shown, ["1e-8", "1e-6", "1e-4", "1e-2", "1e0", "1e2"]);
    }

    #[test]
    fn a_linear_axis_labels_its_ticks_in_one_format() {
        let a = Axis::linear(85000.0..115000.0, 12);
        let l = a.labels();
        let shown: Vec<String> = a.bold.iter().map(|&v| l.of(v)).collect();
        assert!(shown.iter().all(|s| s.ends_with("e5")), "{shown:?}");
        assert!(shown.contains(&"1.00e5".to_string()), "{shown:?}");
    }
}
