//! One number format per colour bar (and per 3-D z axis): every label of a scale in the same
//! notation, with the digits it takes to tell neighbours apart, and, when a nearly flat loss
//! cannot be told apart in its own digits, offsets from a base the bar's title states.
//!
//! - Evenly spaced or linear scales (ticks, quantile and even levels): fixed decimals shared by
//!   every label; when the largest magnitude is ≥ 1e5 or < 1e-3, one shared exponent instead
//!   ("0.6e5, 0.8e5, 1.0e5, 1.2e5", never "80000, 1e5").
//! - Log-spaced levels (positive, a decade or more, not evenly spaced): the same number of
//!   significant digits on every label, in plain notation when every label fits in
//!   [`PLAIN_CHARS`] characters, else in scientific notation for all.
//! - At most [`MAX_SIG`] significant digits; when the labels are still not distinct, offsets
//!   from a base: the minimum, stated in the fewest decimals that put it within 5 % of the
//!   smallest gap between labels (the minimum's own label reads "0"), the offsets labelled by
//!   the rules above (a loss whose levels crowd at its minimum gets log-spaced offsets, in effect
//!   a log(L − L*) bar).

/// Most significant digits a label shows before the scale switches to offsets from a base.
pub(crate) const MAX_SIG: usize = 7;
/// Longest label of a log-spaced scale in plain notation ("0.000123", "1230000").
pub(crate) const PLAIN_CHARS: usize = 8;

/// The labels of one scale, and the base subtracted from every value when it takes one.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Scale {
    /// the base (its text as stated in the title) subtracted before labelling, if any
    pub base: Option<(f64, String)>,
    pub labels: Vec<String>,
}

impl Scale {
    /// The scale's title: `name`, or "name − base" when the labels are offsets.
    pub(crate) fn title(&self, name: &str) -> String {
        match &self.base {
            Some((_, b)) => format!("{name} − {b}"),
            None => name.to_string(),
        }
    }

    /// Whether every neighbouring pair of labels differs.
    #[cfg(test)]
    pub(crate) fn distinct(&self) -> bool {
        distinct(&self.labels)
    }
}

fn distinct(labels: &[String]) -> bool {
    labels.windows(2).all(|w| w[0] != w[1])
}

/// Labels for tick positions (nice round values of a linear axis): each label states its value
/// exactly, all with the same decimals (or the same exponent).
pub(crate) fn ticks(values: &[f64]) -> Scale {
    scale(values, 1, true)
}

/// [`ticks`] as offsets from `base` when it is given (a 3-D surface's vertical axis beside its
/// colour bar, so that both state the same base).
pub(crate) fn ticks_from(values: &[f64], base: Option<&(f64, String)>) -> Scale {
    let Some((b, text)) = base else {
        return ticks(values);
    };
    let offsets: Vec<f64> = values.iter().map(|v| v - b).collect();
    let labels = fixed(&offsets, 1, true)
        .or_else(|| fixed(&offsets, 1, false))
        .unwrap_or_else(|| fixed_at(&offsets, MAX_SIG));
    Scale {
        base: Some((*b, text.clone())),
        labels,
    }
}

/// Longest tick label of a log axis in plain notation ("0.0001", "100000"): an axis's label area
/// holds six digits beside its title ("0.000001" ran into it).
pub(crate) const AXIS_PLAIN_CHARS: usize = 6;

/// Labels for the ticks of a log axis (1-2-5 times powers of ten, say): each states its value
/// with the fewest significant digits that are exact for all, in plain notation when every label
/// fits in [`AXIS_PLAIN_CHARS`] characters, else all in scientific notation ("1e-6 … 1e2").
pub(crate) fn log_ticks(values: &[f64]) -> Vec<String> {
    let exact = |labels: &[String]| {
        labels.iter().zip(values).all(|(l, v)| {
            l.parse::<f64>()
                .is_ok_and(|x| (x - v).abs() <= 1e-9 * v.abs())
        })
    };
    let mut last = vec![];
    for sig in 1..=MAX_SIG {
        let plain: Vec<String> = values.iter().map(|&v| sig_label(v, sig, false)).collect();
        let labels = match plain.iter().all(|l| l.chars().count() <= AXIS_PLAIN_CHARS) {
            true => plain,
            false => values.iter().map(|&v| sig_label(v, sig, true)).collect(),
        };
        if exact(&labels) && distinct(&labels) {
            return labels;
        }
        last = labels;
    }
    last
}

/// Labels for a colour bar's level bounds (arbitrary values, ascending): at least three
/// significant digits on the largest, more until neighbours differ.
pub(crate) fn levels(values: &[f64]) -> Scale {
    scale(values, 3, false)
}

fn scale(values: &[f64], min_sig: usize, exact: bool) -> Scale {
    let plain = |labels| Scale { base: None, labels };
    let (lo, hi) = values
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    if values.is_empty() || !(lo.is_finite() && hi.is_finite()) {
        return plain(values.iter().map(|v| format!("{v}")).collect());
    }
    if lo == hi {
        return plain(vec![trimmed(sig_label(lo, MAX_SIG, false)); values.len()]);
    }
    if let Some(l) = geometric(values, min_sig) {
        return plain(l);
    }
    if let Some(l) = fixed(values, min_sig, exact) {
        return plain(l);
    }
    // offsets from a base: the minimum, stated to 5 % of the smallest gap between levels
    let gap = values
        .windows(2)
        .map(|w| (w[1] - w[0]).abs())
        .filter(|&d| d > 0.0)
        .fold(hi - lo, f64::min);
    let (base, text) = base_near(lo, 0.05 * gap);
    let offsets: Vec<f64> = values
        .iter()
        .map(|v| v - base)
        .map(|o| if o.abs() <= 0.05 * gap { 0.0 } else { o })
        .collect();
    let labels = geometric(&offsets, min_sig)
        .or_else(|| fixed(&offsets, min_sig, exact))
        .or_else(|| fixed(&offsets, 1, false))
        .unwrap_or_else(|| fixed_at(&offsets, MAX_SIG));
    Scale {
        base: Some((base, text)),
        labels,
    }
}

/// `v` in the fewest decimals that state it to within `tol`, and that text's value.
fn base_near(v: f64, tol: f64) -> (f64, String) {
    (0..=17)
        .map(|d| trimmed(format!("{v:.d$}")))
        .map(|t| (t.parse().unwrap_or(v), t))
        .find(|(b, _): &(f64, String)| (b - v).abs() <= tol)
        .unwrap_or_else(|| (v, format!("{v}")))
}

/// Same significant digits on every label of a log-spaced positive scale.
fn geometric(values: &[f64], min_sig: usize) -> Option<Vec<String>> {
    // a leading 0 (an offset from the minimum) is labelled "0"; the rest must be positive
    let positive: Vec<f64> = values.iter().copied().skip_while(|&v| v == 0.0).collect();
    let (Some(&lo), Some(&hi)) = (positive.first(), positive.last()) else {
        return None;
    };
    let sorted = values.windows(2).all(|w| w[0] <= w[1]);
    if !(sorted && lo > 0.0 && hi >= 10.0 * lo) || evenly_spaced(values) {
        return None;
    }
    let mut last = None;
    for sig in min_sig.max(2)..=MAX_SIG {
        let plain: Vec<String> = values.iter().map(|&v| sig_label(v, sig, false)).collect();
        let labels = match plain.iter().all(|l| l.chars().count() <= PLAIN_CHARS) {
            true => plain,
            false => values.iter().map(|&v| sig_label(v, sig, true)).collect(),
        };
        if distinct(&labels) {
            return Some(labels);
        }
        last = Some(labels);
    }
    last
}

fn trimmed(s: String) -> String {
    match s.contains('.') {
        true => s.trim_end_matches('0').trim_end_matches('.').to_string(),
        false => s,
    }
}

fn evenly_spaced(values: &[f64]) -> bool {
    let d: Vec<f64> = values.windows(2).map(|w| w[1] - w[0]).collect();
    let first = d.first().copied().unwrap_or(0.0);
    d.iter().all(|x| (x - first).abs() <= 1e-6 * first.abs())
}

/// `v` with `sig` significant digits, trailing zeros kept (so every label has the same digits):
/// plain, or `m.mme±x` when `sci`.
fn sig_label(v: f64, sig: usize, sci: bool) -> String {
    if v == 0.0 {
        return "0".into();
    }
    if sci {
        return format!("{:.*e}", sig.max(1) - 1, v);
    }
    let decimals = (sig as i32 - 1 - v.abs().log10().floor() as i32).max(0) as usize;
    format!("{v:.decimals$}")
}

/// Fixed decimals shared by every label (after one shared exponent when the magnitudes call for
/// it), from `min_sig` digits on the largest up to [`MAX_SIG`]; `None` when neighbours still
/// coincide (or, with `exact`, some value is not stated exactly).
fn fixed(values: &[f64], min_sig: usize, exact: bool) -> Option<Vec<String>> {
    let (e, top) = exponent(values)?;
    let first = (min_sig as i32 - 1 - top).max(0);
    let last = MAX_SIG as i32 - 1 - top;
    (first..=last.max(first)).find_map(|d| {
        let labels = with_decimals(values, e, d as usize);
        let ok = distinct(&labels) && (!exact || states_exactly(values, e, d));
        ok.then_some(labels)
    })
}

/// [`fixed`] at exactly `sig` digits on the largest value (the last resort: may repeat).
fn fixed_at(values: &[f64], sig: usize) -> Vec<String> {
    match exponent(values) {
        Some((e, top)) => with_decimals(values, e, (sig as i32 - 1 - top).max(0) as usize),
        None => vec!["0".into(); values.len()],
    }
}

/// The shared exponent (0 for plain notation) and the decade of the largest scaled magnitude;
/// `None` when every value is 0.
fn exponent(values: &[f64]) -> Option<(i32, i32)> {
    let amax = values.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if amax == 0.0 {
        return None;
    }
    let decade = amax.log10().floor() as i32;
    let e = if (1e-3..1e5).contains(&amax) {
        0
    } else {
        decade
    };
    Some((e, decade - e))
}

fn scaled(v: f64, e: i32) -> f64 {
    match e {
        0 => v,
        e if e > 0 => v / 10f64.powi(e),
        e => v * 10f64.powi(-e),
    }
}

fn with_decimals(values: &[f64], e: i32, d: usize) -> Vec<String> {
    values
        .iter()
        .map(|&v| {
            let m = format!("{:.d$}", scaled(v, e));
            // "-0.0" reads as a value below zero
            let m = match m
                .trim_start_matches('-')
                .chars()
                .all(|c| c == '0' || c == '.')
            {
                true => m.trim_start_matches('-').to_string(),
                false => m,
            };
            match e {
                0 => m,
                // zero needs no exponent ("0", not "0.0e6")
                _ if v == 0.0 => "0".into(),
                e => format!("{m}e{e}"),
            }
        })
        .collect()
}

/// Whether `d` decimals (after the exponent `e`) state every value exactly, to 0.1 % of the
/// last digit (the float error of a tick position or an offset).
fn states_exactly(values: &[f64], e: i32, d: i32) -> bool {
    let unit = 10f64.powi(-d);
    values.iter().all(|&v| {
        let w = scaled(v, e);
        (w - (w / unit).round() * unit).abs() <= 1e-3 * unit
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The notation of a label: its exponent (if any) and its decimals.
    fn format_of(label: &str) -> (Option<&str>, usize) {
        let (m, e) = match label.split_once('e') {
            Some((m, e)) => (m, Some(e)),
            None => (label, None),
        };
        (e, m.split_once('.').map_or(0, |(_, d)| d.len()))
    }

    fn one_format(labels: &[String]) -> bool {
        let nonzero: Vec<_> = labels.iter().filter(|l| *l != "0").collect();
        nonzero
            .windows(2)
            .all(|w| format_of(w[0]) == format_of(w[1]))
    }

    #[test]
    fn ticks_in_the_hundred_thousands_share_one_exponent() {
        let s = ticks(&[60000.0, 80000.0, 100000.0, 120000.0]);
        assert_eq!(s.labels, ["0.6e5", "0.8e5", "1.0e5", "1.2e5"]);
        assert_eq!(s.base, None);
        let s = ticks(&[0.0, 0.25, 0.5, 0.75, 1.0]);
        assert_eq!(s.labels, ["0.00", "0.25", "0.50", "0.75", "1.00"]);
        let s = ticks(&[-2.0, 0.0, 2.0, 4.0]);
        assert_eq!(s.labels, ["-2", "0", "2", "4"]);
    }

    #[test]
    fn levels_of_one_decade_share_their_decimals() {
        let s = levels(&[0.577, 1.2, 4.62]);
        assert_eq!(s.labels, ["0.58", "1.20", "4.62"]);
        assert!(one_format(&s.labels));
        let s = levels(&[0.577, 4.62]);
        assert!(one_format(&s.labels) && s.distinct(), "{s:?}");
        assert!(!s.labels.iter().any(|l| l.contains('e')), "{s:?}");
    }

    #[test]
    fn log_spaced_levels_keep_their_significant_digits_in_one_notation() {
        let b: Vec<f64> = (0..=16)
            .map(|k| 9e-3 * (1.52e5f64 / 9e-3).powf(k as f64 / 16.0))
            .collect();
        let s = levels(&b);
        assert!(s.distinct(), "{s:?}");
        assert!(s.labels.iter().all(|l| !l.contains('e')), "{s:?}");
        assert_eq!(
            (s.labels[0].as_str(), s.labels[16].as_str()),
            ("0.00900", "152000")
        );
        // beyond plain notation's width: scientific for every label
        let b: Vec<f64> = (0..=8)
            .map(|k| 10f64.powi(-9 + k))
            .map(|v| v * 1.5)
            .collect();
        let s = levels(&b);
        assert!(s.labels.iter().all(|l| l.contains('e')), "{s:?}");
    }

    #[test]
    fn a_nearly_flat_loss_is_labelled_as_offsets_from_a_stated_base() {
        let base = 223.337922204535;
        let v: Vec<f64> = (0..6).map(|k| base + k as f64 * 2e-9).collect();
        let s = levels(&v);
        assert!(s.distinct(), "{s:?}");
        let (b, text) = s.base.clone().expect("a base");
        assert!(b <= base && base - b < 1e-8, "{b}");
        assert!(
            s.title("loss").starts_with("loss − 223.33792"),
            "{}",
            s.title("loss")
        );
        assert!(s.labels.iter().all(|l| l.len() <= 8), "{s:?}");
        assert!(one_format(&s.labels), "{s:?}");
        // base + label gives the value back to the labels' precision
        for (l, x) in s.labels.iter().zip(&v) {
            let off: f64 = l.parse().unwrap();
            assert!((b + off - x).abs() < 2e-10, "{l} vs {x}");
        }
        assert!(text.len() < 20, "{text}");
        // 1e-12 apart: still distinct
        let v: Vec<f64> = (0..5).map(|k| base + k as f64 * 1e-12).collect();
        let s = levels(&v);
        assert!(s.base.is_some() && s.distinct(), "{s:?}");
    }

    #[test]
    fn a_narrow_continuous_bar_and_its_axis_state_one_base() {
        let (lo, hi) = (223.337922204535, 223.337922204535 + 1e-8);
        let bar = crate::common::ColorBar::gradient(lo, hi, 8, "loss");
        let scale = bar.scale.clone().expect("a scale");
        assert!(scale.base.is_some() && scale.distinct(), "{scale:?}");
        assert!(one_format(&scale.labels), "{scale:?}");
        let keys = crate::common::key_points(lo, hi, 6);
        let axis = ticks_from(&keys, scale.base.as_ref());
        assert_eq!(axis.title("loss"), bar.title);
        assert!(axis.distinct() && one_format(&axis.labels), "{axis:?}");
    }

    #[test]
    fn log_ticks_state_their_values_in_one_notation() {
        assert_eq!(log_ticks(&[10.0, 20.0, 30.0]), ["10", "20", "30"]);
        assert_eq!(log_ticks(&[0.3, 1.0, 3.0, 10.0]), ["0.3", "1", "3", "10"]);
        let wide = log_ticks(&[1e-8, 1e-6, 1e-4, 1e-2, 1.0, 1e2]);
        assert_eq!(wide, ["1e-8", "1e-6", "1e-4", "1e-2", "1e0", "1e2"]);
    }

    #[test]
    fn a_constant_scale_has_one_label() {
        let s = levels(&[1.0, 1.0]);
        assert_eq!(s.labels, ["1", "1"]);
        assert_eq!(levels(&[223.337922204535]).labels, ["223.3379"]);
        assert_eq!(levels(&[0.0]).labels, ["0"]);
    }
}
