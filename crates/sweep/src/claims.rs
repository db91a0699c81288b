//! `claims.md` of a sweep whose plan declares claims (`[[claims]]`): each decided once, from the
//! same metrics as `stats.md`, by the medians over seeds of the configs it names, with the
//! Mann–Whitney test of the two for a comparison. A chapter's claims are its plan's.

use crate::plan::{Claim, Plan};
use crate::results::RunResult;
use crate::statistics::{metric, pvalue};
use std::fmt::Write as _;

/// The finite values of a claim's metric over the runs of config `stem`, in plan order.
fn values(results: &[RunResult], stem: &str, f: &crate::statistics::Metric) -> Vec<f64> {
    results
        .iter()
        .filter(|r| r.config == stem)
        .filter_map(f)
        .filter(|v| v.is_finite())
        .collect()
}

fn list(v: &[f64]) -> String {
    v.iter()
        .map(|x| format!("{x:.4}"))
        .collect::<Vec<_>>()
        .join(", ")
}

fn verdict(ok: bool) -> &'static str {
    if ok {
        "**agrees**"
    } else {
        "**does not agree**"
    }
}

/// The claims of `plan` against `results`, or `None` when it declares none.
pub(crate) fn markdown(plan: &Plan, results: &[RunResult]) -> Option<String> {
    if plan.claims.is_empty() {
        return None;
    }
    let seeds = results.iter().map(|r| r.seed + 1).max().unwrap_or(0);
    let mut s = format!(
        "# The plan's claims against its runs\n\nEach claim is decided by the medians over seeds 0–{} of the configs it \
         names, on the metrics of `stats.md` (TD in the original cost's units); a comparison whose medians lie within its \
         tolerance of each other decides nothing. The Mann–Whitney p-value beside a comparison is the two configs' test; \
         `stats.md` has every setting's interval and every pair's effect size.\n\n",
        seeds.saturating_sub(1)
    );
    for (k, c) in plan.claims.iter().enumerate() {
        let (label, f) = metric(&c.metric, c.landscape.as_deref());
        let _ = writeln!(
            s,
            "{}. *{}* — {label}: {}\n",
            k + 1,
            c.claim,
            decide(c, results, &f)
        );
    }
    Some(s)
}

/// The claim's numbers and its verdict.
fn decide(c: &Claim, results: &[RunResult], f: &crate::statistics::Metric) -> String {
    let med = |v: &[f64]| stats::median(v).unwrap_or(f64::NAN);
    if let (Some(a), Some(b)) = (&c.smaller, &c.larger) {
        let (va, vb) = (values(results, a, f), values(results, b, f));
        let (ma, mb) = (med(&va), med(&vb));
        let call = if !(ma.is_finite() && mb.is_finite()) {
            "**cannot be decided** (no finite values)"
        } else if (mb - ma).abs() < c.tolerance * ma.abs().max(mb.abs()) {
            "**too close to call**"
        } else {
            verdict(ma < mb)
        };
        let p = stats::mann_whitney(&va, &vb)
            .map(|m| format!(", Mann–Whitney p = {}", pvalue(m.p)))
            .unwrap_or_default();
        return format!(
            "{a} {ma:.4} against {b} {mb:.4} (expected smaller first; tolerance {:.0} %) → {call}{p}.\n   Per seed: {a} [{}], {b} [{}].",
            100.0 * c.tolerance,
            list(&va),
            list(&vb)
        );
    }
    let bound = c.at_least.expect("the plan checked the claim's kind");
    let mut stems: Vec<&str> = Vec::new();
    for r in results {
        if !stems.contains(&r.config.as_str()) {
            stems.push(&r.config);
        }
    }
    let meds: Vec<(&str, f64)> = stems
        .iter()
        .map(|s| (*s, med(&values(results, s, f))))
        .collect();
    let all = meds.iter().all(|(_, m)| *m >= bound);
    format!(
        "every config's median at least {bound}: {} → {}.",
        meds.iter()
            .map(|(n, m)| format!("{n} {m:.3}"))
            .collect::<Vec<_>>()
            .join(", "),
        verdict(all)
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    /// A run of config `c` and seed `s` with views whose TD std is `td` (cost divisor `div`)
    /// and whose final-episode saturation is `sat`.
    fn run(c: &str, s: u64, td: f64, div: f64, sat: f64) -> RunResult {
        serde_json::from_value(serde_json::json!({
            "id": format!("{c}.seed{s}"), "config": c, "levels": [], "seed": s,
            "status": "complete", "outcome": "stabilised", "j_tilde_h": 0.1, "episodes": 1,
            "steps": 1, "diverged_at_step": null, "landscapes": [], "error": null,
            "wall_seconds": 0.0,
            "views": { "td_mean_abs": 0.0, "td_std": td, "td_max_abs": 0.0,
                       "cost_divisor": div, "final_episode_saturation": sat },
        }))
        .unwrap()
    }

    fn plan(claims: &str) -> Result<Plan, anyhow::Error> {
        let text = format!(
            "configs = [\"a.toml\", \"b.toml\"]\nseeds = [0, 1, 2]\nviews = true\n[[landscapes]]\nnet = \"critic\"\n{claims}"
        );
        Plan::parse(Path::new("plans/p.toml"), &text)
    }

    fn results(a: [f64; 3], b: [f64; 3], div_b: f64) -> Vec<RunResult> {
        let mut r: Vec<RunResult> = (0..3)
            .map(|s| run("a", s, a[s as usize], 1.0, 0.9))
            .collect();
        r.extend((0..3).map(|s| run("b", s, b[s as usize], div_b, 0.4)));
        r
    }

    const SMALLER: &str = "[[claims]]\nclaim = \"a is calmer\"\nmetric = \"td_std\"\nsmaller = \"a\"\nlarger = \"b\"\n";

    #[test]
    fn a_comparison_is_decided_by_the_medians_in_cost_units() {
        let p = plan(SMALLER).unwrap();
        // medians a 1.0, b 2.0: agrees
        let md = markdown(&p, &results([0.5, 1.0, 9.0], [2.0, 1.5, 3.0], 1.0)).unwrap();
        assert!(md.contains("a 1.0000 against b 2.0000"), "{md}");
        assert!(md.contains("**agrees**"), "{md}");
        // b's TD is in units divided by 4: in cost units its median is 0.5, below a's
        let md = markdown(&p, &results([0.5, 1.0, 9.0], [0.125, 0.1, 0.2], 4.0)).unwrap();
        assert!(md.contains("a 1.0000 against b 0.5000"), "{md}");
        assert!(md.contains("**does not agree**"), "{md}");
        // within the 10 % tolerance of the larger: nothing decided
        let md = markdown(&p, &results([1.0, 1.0, 1.0], [1.05, 1.05, 1.05], 1.0)).unwrap();
        assert!(md.contains("**too close to call**"), "{md}");
    }

    #[test]
    fn a_bound_holds_only_when_every_config_reaches_it() {
        let p = plan(
            "[[claims]]\nclaim = \"all saturate\"\nmetric = \"final_episode_saturation\"\nat_least = 0.5\n",
        )
        .unwrap();
        let md = markdown(&p, &results([1.0; 3], [1.0; 3], 1.0)).unwrap();
        assert!(md.contains("a 0.900, b 0.400 → **does not agree**"), "{md}");
        let p = plan(
            "[[claims]]\nclaim = \"all saturate\"\nmetric = \"final_episode_saturation\"\nat_least = 0.4\n",
        )
        .unwrap();
        let md = markdown(&p, &results([1.0; 3], [1.0; 3], 1.0)).unwrap();
        assert!(md.contains("**agrees**"), "{md}");
    }

    #[test]
    fn a_plan_without_claims_writes_none() {
        assert!(markdown(&plan("").unwrap(), &results([1.0; 3], [1.0; 3], 1.0)).is_none());
    }

    #[test]
    fn a_bad_claim_is_refused_naming_its_key() {
        for (claim, key) in [
            ("metric = \"td_sd\"\nsmaller = \"a\"\nlarger = \"b\"", "claims[0].metric"),
            ("metric = \"td_std\"\nsmaller = \"c\"\nlarger = \"b\"", "claims[0].smaller"),
            ("metric = \"td_std\"\nsmaller = \"a\"", "claims[0]"),
            ("metric = \"td_std\"\nsmaller = \"a\"\nlarger = \"b\"\nat_least = 1.0", "claims[0]"),
            ("metric = \"sharpness_grid_relative\"\nat_least = 1.0", "claims[0].landscape"),
            (
                "metric = \"sharpness_grid_relative\"\nlandscape = \"actor-final-pca\"\nat_least = 1.0",
                "claims[0].landscape",
            ),
            ("metric = \"td_std\"\nsmaller = \"a\"\nlarger = \"b\"\ntolerance = 1.5", "claims[0].tolerance"),
        ] {
            let e = plan(&format!("[[claims]]\nclaim = \"x\"\n{claim}\n"))
                .err()
                .unwrap_or_else(|| panic!("{claim}: accepted"))
                .to_string();
            assert!(e.contains(&format!("{key}:")), "{claim}: {e}");
            assert_eq!(e.lines().count(), 1, "{e}");
        }
    }
}
