//! `stats.md` of a sweep: what a reviewer asks of a seed study. Per setting (config and factor
//! levels): outcome counts, and the median of J̃_H and of every index with a bootstrap 95 %
//! interval. Between settings: every pair, on J̃_H, the views' TD statistics and saturation and
//! each landscape's grid-relative sharpness, a Mann–Whitney test with the effect size (the
//! AUC, P(B > A)) and the difference of medians, with intervals. Whether the
//! geometry predicts failure: per landscape and index, Spearman's ρ with J̃_H and the AUC for
//! the eventual outcome, with intervals, and the earliest landscape at which an index
//! separates the runs that will fail.
//!
//! Intervals are bootstrap percentile intervals of 2000 resamples, seeded in the table's order,
//! so the file is the same bytes for the same results.

use crate::plan::Plan;
use crate::results::RunResult;
use eval::perf::Outcome;
use std::fmt::Write as _;

mod plots;
pub use plots::figures;

const REPS: usize = 2000;
const LEVEL: f64 = 0.95;
/// Fewest runs per group for a correlation, an AUC or a test: below it a bootstrap of the
/// few resamples there are says nothing (two failed runs and one success give AUC 1 [1, 1]).
pub(crate) const MIN_GROUP: usize = 5;
/// Up to this many settings every pair is compared; beyond, each against the first (24
/// settings would be 276 rows a metric).
const MAX_PAIRWISE: usize = 8;

/// A run that reached the goal: the cart-pole balanced, the spacecraft stabilised.
/// A run's setting: its config with its factor levels (its id without the seed).
fn setting(r: &RunResult) -> String {
    match r.levels.is_empty() {
        true => r.config.clone(),
        false => format!("{} {}", r.config, r.levels.join(" ")),
    }
}

pub(crate) fn success(r: &RunResult) -> bool {
    r.outcome.is_some_and(|o| o.is_success())
}

/// The plane-unit indices a sweep tabulates, by name (the table's columns).
pub(crate) const INDICES: [&str; 4] = crate::results::INDEX_COLUMNS;

pub(crate) fn index(r: &RunResult, landscape: &str, name: &str) -> Option<f64> {
    let l = r.landscapes.iter().find(|l| l.name == landscape)?;
    let k = INDICES.iter().position(|n| *n == name)?;
    crate::results::index_values(&l.indices)[k].filter(|v| v.is_finite())
}

/// Seeds for the bootstraps, one per statistic, in the order the file is written.
struct Seeds(u64);
impl Seeds {
    fn next(&mut self) -> u64 {
        self.0 += 1;
        self.0
    }
}

/// A metric of a run.
pub(crate) type Metric = Box<dyn Fn(&RunResult) -> Option<f64>>;

/// The metric a key of [`crate::plan::CLAIM_METRICS`] names, with its label in `stats.md`
/// (`landscape`: the landscape of `sharpness_grid_relative`).
pub(crate) fn metric(key: &str, landscape: Option<&str>) -> (String, Metric) {
    match key {
        "j_tilde_h" => ("J̃_H".into(), Box::new(|r| r.j_tilde_h)),
        "td_std" => (
            "std of TD (cost units)".into(),
            Box::new(|r| r.views.as_ref().map(|v| v.td_std * v.cost_divisor)),
        ),
        "td_max_abs" => (
            "max |TD| (cost units)".into(),
            Box::new(|r| r.views.as_ref().map(|v| v.td_max_abs * v.cost_divisor)),
        ),
        "final_episode_saturation" => (
            "final-episode saturation".into(),
            Box::new(|r| r.views.as_ref().map(|v| v.final_episode_saturation)),
        ),
        "sharpness_grid_relative" => {
            let name = landscape.expect("the plan checked it").to_string();
            (
                format!("`{name}` grid-relative sharpness"),
                Box::new(move |r| {
                    r.landscapes
                        .iter()
                        .find(|x| x.name == name)?
                        .indices_grid_relative
                        .sharpness
                }),
            )
        }
        other => unreachable!("the plan checked the metric `{other}`"),
    }
}

/// What settings are compared on: J̃_H; with views, the TD's spread and peak in cost units and
/// the torque saturation; each landscape's grid-relative sharpness.
fn metrics(plan: &Plan) -> Vec<(String, Metric)> {
    let mut m = vec![metric("j_tilde_h", None)];
    if plan.views() {
        for key in ["td_std", "td_max_abs", "final_episode_saturation"] {
            m.push(metric(key, None));
        }
    }
    for l in plan.landscape_names() {
        m.push(metric("sharpness_grid_relative", Some(&l)));
    }
    m
}

pub(crate) fn pvalue(p: f64) -> String {
    if p >= 1e-3 {
        format!("{p:.3}")
    } else {
        format!("{p:.1e}")
    }
}

/// An AUC with its bootstrap interval.
type Auc = (f64, Option<(f64, f64)>);

fn g(v: f64) -> String {
    format!("{v:.4}")
}

fn ci(v: Option<(f64, f64)>) -> String {
    v.map(|(a, b)| format!("[{}, {}]", g(a), g(b)))
        .unwrap_or_else(|| "–".into())
}

/// The AUC P(pos > neg) with its bootstrap interval, when each group has `MIN_GROUP` runs.
fn auc_ci(pos: &[f64], neg: &[f64], seed: u64) -> Option<Auc> {
    if pos.len() < MIN_GROUP || neg.len() < MIN_GROUP {
        return None;
    }
    let a = stats::auc(pos, neg)?;
    let b = stats::bootstrap2(pos.len(), neg.len(), REPS, seed, |i, j| {
        stats::auc(&stats::pick(pos, i), &stats::pick(neg, j))
    });
    Some((a, stats::percentile_interval(&b, LEVEL)))
}

/// "median [lo, hi]" of finite values, or "–".
fn median_ci(x: &[f64], seeds: &mut Seeds) -> String {
    let seed = seeds.next();
    match stats::median(x) {
        None => "–".into(),
        Some(m) => {
            let b = stats::bootstrap(x.len(), REPS, seed, |i| stats::median(&stats::pick(x, i)));
            format!("{} {}", g(m), ci(stats::percentile_interval(&b, LEVEL)))
        }
    }
}

/// The settings of a plan in its order, each with its runs.
pub(crate) fn settings(results: &[RunResult]) -> Vec<(String, Vec<&RunResult>)> {
    let mut out: Vec<(String, Vec<&RunResult>)> = Vec::new();
    for r in results {
        let mut key = r.config.clone();
        for l in &r.levels {
            key.push_str(" · ");
            key.push_str(l);
        }
        match out.iter_mut().find(|(k, _)| *k == key) {
            Some((_, v)) => v.push(r),
            None => out.push((key, vec![r])),
        }
    }
    out
}

pub fn markdown(plan: &Plan, results: &[RunResult]) -> String {
    let mut seeds = Seeds(0);
    let mut s = String::new();
    let ok = results.iter().filter(|r| r.error.is_none()).count();
    let _ = writeln!(
        s,
        "# Sweep statistics\n\n{} runs ({} trained and analysed, {} errors). A run succeeds when \
         its evaluation rollout balanced or stabilised. Intervals: bootstrap percentile, 95 %, \
         {REPS} resamples. Indices are in plane units; runs where an index is undefined are left \
         out of its statistics (n says how many remain); a correlation, an AUC or a test needs \
         {MIN_GROUP} runs in each group (– below).\n",
        results.len(),
        ok,
        results.len() - ok
    );
    let sets = settings(results);
    let landscapes: Vec<String> = plan.landscape_names();

    // per setting
    let _ = writeln!(s, "## Per setting\n");
    let _ = writeln!(
        s,
        "| setting | runs | succeeded | failed | not settled | errors | median J̃_H |\n|---|---|---|---|---|---|---|"
    );
    for (k, rs) in &sets {
        let count = |f: &dyn Fn(&RunResult) -> bool| rs.iter().filter(|r| f(r)).count();
        let j: Vec<f64> = rs
            .iter()
            .filter_map(|r| r.j_tilde_h)
            .filter(|v| v.is_finite())
            .collect();
        let _ = writeln!(
            s,
            "| {k} | {} | {} | {} | {} | {} | {} |",
            rs.len(),
            count(&|r| success(r)),
            count(&|r| r.outcome == Some(Outcome::Failed)),
            count(&|r| r.outcome == Some(Outcome::NotSettled)),
            count(&|r| r.error.is_some()),
            median_ci(&j, &mut seeds)
        );
    }
    for l in &landscapes {
        let _ = writeln!(s, "\n### `{l}`: median of each index\n");
        let _ = writeln!(
            s,
            "| setting | {} |\n|---|{}",
            INDICES.join(" | "),
            "---|".repeat(INDICES.len())
        );
        for (k, rs) in &sets {
            let cells: Vec<String> = INDICES
                .iter()
                .map(|ix| {
                    let v: Vec<f64> = rs.iter().filter_map(|r| index(r, l, ix)).collect();
                    format!("{} (n {})", median_ci(&v, &mut seeds), v.len())
                })
                .collect();
            let _ = writeln!(s, "| {k} | {} |", cells.join(" | "));
        }
    }

    // between settings: every pair, on every metric
    if sets.len() > 1 {
        let _ = writeln!(
            s,
            "\n## Between settings\n\n{}. On each metric: Mann–Whitney U, two-sided; effect \
             size: the AUC, P(B > A), 0.5 for no difference; and the difference of medians \
             B − A. TD values are in the cost's own units (× the run's cost divisor, eq. 4.8).\n",
            if sets.len() <= MAX_PAIRWISE {
                "Every pair of settings, A before B in the plan".to_string()
            } else {
                format!(
                    "Each setting (B) against the first (A); with {} settings every pair would be \
                     {} comparisons a metric",
                    sets.len(),
                    sets.len() * (sets.len() - 1) / 2
                )
            }
        );
        let _ = writeln!(
            s,
            "| metric | A | B | n A / B | p | AUC P(B > A) | median B − A |\n|---|---|---|---|---|---|---|"
        );
        for (metric, get) in metrics(plan) {
            let values = |rs: &[&RunResult]| -> Vec<f64> {
                rs.iter()
                    .filter_map(|r| get(r))
                    .filter(|v| v.is_finite())
                    .collect()
            };
            let firsts = if sets.len() <= MAX_PAIRWISE {
                sets.len()
            } else {
                1
            };
            for i in 0..firsts {
                for j in i + 1..sets.len() {
                    let (a, b) = (values(&sets[i].1), values(&sets[j].1));
                    let (s1, s2) = (seeds.next(), seeds.next());
                    let cells = match (stats::mann_whitney(&b, &a), stats::auc(&b, &a)) {
                        (Some(m), Some(u)) if a.len() >= MIN_GROUP && b.len() >= MIN_GROUP => {
                            let bu = stats::bootstrap2(b.len(), a.len(), REPS, s1, |i, j| {
                                stats::auc(&stats::pick(&b, i), &stats::pick(&a, j))
                            });
                            let dm = |i: &[usize], j: &[usize]| {
                                Some(
                                    stats::median(&stats::pick(&b, i))?
                                        - stats::median(&stats::pick(&a, j))?,
                                )
                            };
                            let bd = stats::bootstrap2(b.len(), a.len(), REPS, s2, dm);
                            let d = stats::median(&b).zip(stats::median(&a)).map(|(x, y)| x - y);
                            format!(
                                "{} | {} {} | {} {}",
                                pvalue(m.p),
                                g(u),
                                ci(stats::percentile_interval(&bu, LEVEL)),
                                d.map(g).unwrap_or_else(|| "–".into()),
                                ci(stats::percentile_interval(&bd, LEVEL))
                            )
                        }
                        _ => "– | – | –".into(),
                    };
                    let _ = writeln!(
                        s,
                        "| {metric} | {} | {} | {} / {} | {cells} |",
                        sets[i].0,
                        sets[j].0,
                        a.len(),
                        b.len()
                    );
                }
            }
        }
    }

    // (last: the bootstrap seeds of the sections before stay those they always had)
    if landscapes.is_empty() {
        critic_cases(&mut s, &sets, results, &landscapes, &mut seeds);
        return s;
    }
    // does geometry predict failure?
    let _ = writeln!(
        s,
        "\n## Does landscape geometry predict failure?\n\nOver all runs. ρ: Spearman's \
         correlation of the index with J̃_H. AUC: P(index of a failed run > index of a \
         successful run); 0.5 is chance, ≥ 0.8 or ≤ 0.2 separates.\n"
    );
    let _ = writeln!(
        s,
        "| landscape | index | n (failed / succeeded) | ρ with J̃_H | AUC for failure |\n|---|---|---|---|---|"
    );
    // (landscape, index) → (AUC, interval), for the early warning
    let mut aucs: Vec<(String, &str, Option<Auc>)> = Vec::new();
    for l in &landscapes {
        for ix in INDICES {
            let rows: Vec<(&RunResult, f64)> = results
                .iter()
                .filter_map(|r| Some((r, index(r, l, ix)?)))
                .collect();
            let paired: Vec<(f64, f64)> = rows
                .iter()
                .filter_map(|(r, v)| Some((*v, r.j_tilde_h.filter(|j| j.is_finite())?)))
                .collect();
            let (xs, js): (Vec<f64>, Vec<f64>) = paired.iter().copied().unzip();
            let s1 = seeds.next();
            let rho = stats::spearman(&xs, &js)
                .filter(|_| xs.len() >= MIN_GROUP)
                .map(|r| {
                    let b = stats::bootstrap(xs.len(), REPS, s1, |i| {
                        stats::spearman(&stats::pick(&xs, i), &stats::pick(&js, i))
                    });
                    format!("{} {}", g(r), ci(stats::percentile_interval(&b, LEVEL)))
                });
            let fail: Vec<f64> = rows
                .iter()
                .filter(|(r, _)| !success(r))
                .map(|p| p.1)
                .collect();
            let succ: Vec<f64> = rows
                .iter()
                .filter(|(r, _)| success(r))
                .map(|p| p.1)
                .collect();
            let auc = auc_ci(&fail, &succ, seeds.next());
            let _ = writeln!(
                s,
                "| {l} | {ix} | {} ({} / {}) | {} | {} |",
                rows.len(),
                fail.len(),
                succ.len(),
                rho.unwrap_or_else(|| "–".into()),
                auc.map(|(a, c)| format!("{} {}", g(a), ci(c)))
                    .unwrap_or_else(|| "–".into())
            );
            aucs.push((l.clone(), ix, auc));
        }
    }

    // early warning: the landscapes in training order (episode N, step N, then final)
    let mut ordered = landscapes.clone();
    ordered.sort_by_key(|n| training_order(n));
    let _ =
        writeln!(
        s,
        "\n## Early warning\n\nThe earliest landscape (in training order: {}) at which an index \
         separates the runs that will fail (AUC ≥ 0.8 or ≤ 0.2, its interval clear of 0.5).\n",
        ordered.iter().map(|n| format!("`{n}`")).collect::<Vec<_>>().join(", ")
    );
    let _ = writeln!(s, "| index | earliest | AUC |\n|---|---|---|");
    for ix in INDICES {
        let hit = ordered.iter().find_map(|l| {
            let (_, _, a) = aucs.iter().find(|(n, i, _)| n == l && *i == ix)?;
            let (a, c) = (*a)?;
            let (lo, hi) = c?;
            ((a >= 0.8 && lo > 0.5) || (a <= 0.2 && hi < 0.5)).then_some((l, a, (lo, hi)))
        });
        let _ = match hit {
            Some((l, a, c)) => writeln!(s, "| {ix} | `{l}` | {} {} |", g(a), ci(Some(c))),
            None => writeln!(s, "| {ix} | none | – |"),
        };
    }
    critic_cases(&mut s, &sets, results, &landscapes, &mut seeds);
    s
}

/// The critic cases the runs fall in, in order of first appearance.
fn cases_of(results: &[RunResult]) -> Vec<&str> {
    let mut cases: Vec<&str> = Vec::new();
    for c in results.iter().filter_map(|r| r.critic_norm.as_ref()) {
        if !cases.contains(&c.case.as_str()) {
            cases.push(&c.case);
        }
    }
    cases
}

/// The thesis's divergent cases (§3.4.3) the runs fall in, per setting; and, where the two
/// divergent cases each hold `MIN_GROUP` runs, whether each landscape index tells them apart.
fn critic_cases(
    s: &mut String,
    sets: &[(String, Vec<&RunResult>)],
    results: &[RunResult],
    landscapes: &[String],
    seeds: &mut Seeds,
) {
    const DIVERGE: &str = "critic parameters diverge";
    const FAILS: &str = "critic converges but control fails";
    let case = |r: &RunResult| r.critic_norm.as_ref().map(|c| c.case.clone());
    let cases = cases_of(results);
    if cases.is_empty() {
        return;
    }
    let _ = writeln!(
        s,
        "\n## The critic's weight norm: the thesis's cases (§3.4.3)\n\n*critic parameters \
         diverge*: the run was marked diverged, or its critic norm ends ≥ 1.5× its mid-run norm \
         and rises between ≥ 80 % of the second half's snapshots; otherwise the critic converged, \
         and the outcome says whether the control failed. Median last / mid norm ratio with its \
         interval.\n"
    );
    let _ = writeln!(
        s,
        "| setting | {} | last / mid |\n|---|{}---|",
        cases.join(" | "),
        "---|".repeat(cases.len())
    );
    for (k, rs) in sets {
        let counts: Vec<String> = cases
            .iter()
            .map(|c| {
                rs.iter()
                    .filter(|r| case(r).as_deref() == Some(*c))
                    .count()
                    .to_string()
            })
            .collect();
        let ratio: Vec<f64> = rs
            .iter()
            .filter_map(|r| r.critic_norm.as_ref())
            .map(|c| c.last / c.mid)
            .filter(|v| v.is_finite())
            .collect();
        let _ = writeln!(
            s,
            "| {k} | {} | {} |",
            counts.join(" | "),
            median_ci(&ratio, seeds)
        );
    }
    let group = |want: &str| -> Vec<&RunResult> {
        results
            .iter()
            .filter(|r| case(r).as_deref() == Some(want))
            .collect()
    };
    let (div, fails) = (group(DIVERGE), group(FAILS));
    if landscapes.is_empty() || div.len() < MIN_GROUP || fails.len() < MIN_GROUP {
        return;
    }
    let _ = writeln!(
        s,
        "\n### Does the geometry tell the two divergent cases apart?\n\nOver all runs in either \
         case ({} and {}). AUC: P(index of a run whose critic diverges > index of one whose \
         critic converges); Mann–Whitney p, two-sided; plane units, and grid-relative sharpness.\n",
        div.len(),
        fails.len()
    );
    let _ = writeln!(
        s,
        "| landscape | index | n (diverge / converge) | p | AUC |\n|---|---|---|---|---|"
    );
    for l in landscapes {
        type Get<'a> = Box<dyn Fn(&RunResult) -> Option<f64> + 'a>;
        let mut getters: Vec<(&str, Get)> = INDICES
            .iter()
            .map(|ix| (*ix, Box::new(move |r: &RunResult| index(r, l, ix)) as Get))
            .collect();
        getters.push((
            "grid-relative sharpness",
            Box::new(move |r: &RunResult| {
                r.landscapes
                    .iter()
                    .find(|x| &x.name == l)?
                    .indices_grid_relative
                    .sharpness
                    .filter(|v| v.is_finite())
            }),
        ));
        for (ix, get) in getters {
            let a: Vec<f64> = div.iter().filter_map(|r| get(r)).collect();
            let b: Vec<f64> = fails.iter().filter_map(|r| get(r)).collect();
            let auc = auc_ci(&a, &b, seeds.next());
            let p = stats::mann_whitney(&a, &b)
                .filter(|_| auc.is_some())
                .map(|m| pvalue(m.p))
                .unwrap_or_else(|| "–".into());
            let _ = writeln!(
                s,
                "| {l} | {ix} | {} / {} | {p} | {} |",
                a.len(),
                b.len(),
                auc.map(|(v, c)| format!("{} {}", g(v), ci(c)))
                    .unwrap_or_else(|| "–".into())
            );
        }
    }
}

/// The ROC of a score that should be larger for `pos`: (FPR, TPR) from (0, 0) to (1, 1), a
/// point per distinct threshold.
pub(crate) fn roc(pos: &[f64], neg: &[f64]) -> Vec<(f64, f64)> {
    let mut t: Vec<f64> = pos.iter().chain(neg).copied().collect();
    t.sort_by(|a, b| b.total_cmp(a));
    t.dedup();
    let rate = |x: &[f64], th: f64| x.iter().filter(|&&v| v >= th).count() as f64 / x.len() as f64;
    let mut pts = vec![(0.0, 0.0)];
    pts.extend(t.iter().map(|&th| (rate(neg, th), rate(pos, th))));
    pts
}

/// Landscapes in training order: `episode-N` and `step-N` by N, then `mid-learning`, then `final`.
fn training_order(name: &str) -> (u8, u64) {
    let parts: Vec<&str> = name.split('-').collect();
    match parts.as_slice() {
        [_, "episode" | "step", n, ..] => (0, n.parse().unwrap_or(u64::MAX)),
        // halfway along the critic's path: before the end
        [_, "mid", "learning", ..] => (1, 0),
        _ => (2, 0),
    }
}
