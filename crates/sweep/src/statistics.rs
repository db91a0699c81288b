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

/// `DIR/figures/`: each index against J̃_H coloured by outcome, per landscape; the ROC curves of
/// each index for failure, a curve per landscape; and each index over training (the
/// landscapes in training order), median and quartiles of the failed runs beside the
/// successful ones.
pub fn figures(dir: &std::path::Path, plan: &Plan, results: &[RunResult]) -> anyhow::Result<()> {
    let dir = dir.join("figures");
    let err = |e: figures::FigureError| anyhow::anyhow!("{e}");
    critic_norms(&dir, results).map_err(err)?;
    let landscapes = plan.landscape_names();
    if landscapes.is_empty() {
        return Ok(());
    }
    // a setting's runs one colour, a ring each for those that failed
    let mut settings: Vec<String> = results.iter().map(setting).collect();
    settings.dedup();
    let settings: Vec<String> = settings
        .iter()
        .enumerate()
        .filter(|(k, s)| !settings[..*k].contains(s))
        .map(|(_, s)| s.clone())
        .collect();
    for l in &landscapes {
        for ix in INDICES {
            let mut groups = vec![];
            for (k, name) in settings.iter().enumerate() {
                for ok in [true, false] {
                    let points: Vec<(f64, f64)> = results
                        .iter()
                        .filter(|r| setting(r) == *name && success(r) == ok)
                        .filter_map(|r| Some((index(r, l, ix)?, r.j_tilde_h?)))
                        .collect();
                    if points.is_empty() {
                        continue;
                    }
                    let outcome = if ok { "succeeded" } else { "failed" };
                    groups.push(figures::Group {
                        name: match settings.len() {
                            1 => format!("{outcome} ({})", points.len()),
                            _ => format!("{name}: {outcome} ({})", points.len()),
                        },
                        points,
                        colour: k,
                        hollow: !ok,
                    });
                }
            }
            let n: usize = groups.iter().map(|g| g.points.len()).sum();
            figures::scatter_groups(
                &dir.join(format!("{ix}-vs-jh-{l}")),
                &format!("{ix} at {l} against the run's J̃_H ({n} runs)"),
                ix,
                "J̃_H",
                &groups,
            )
            .map_err(err)?;
        }
    }
    for ix in INDICES {
        let series: Vec<figures::Series> = landscapes
            .iter()
            .filter_map(|l| {
                let group = |want: bool| -> Vec<f64> {
                    results
                        .iter()
                        .filter(|r| success(r) == want)
                        .filter_map(|r| index(r, l, ix))
                        .collect()
                };
                let (fail, succ) = (group(false), group(true));
                (fail.len() >= MIN_GROUP && succ.len() >= MIN_GROUP).then(|| figures::Series {
                    name: format!(
                        "{l} (AUC {:.2})",
                        stats::auc(&fail, &succ).unwrap_or(f64::NAN)
                    ),
                    points: roc(&fail, &succ),
                })
            })
            .collect();
        if series.is_empty() {
            continue;
        }
        let mut all = series;
        all.push(figures::Series {
            name: "chance".into(),
            points: vec![(0.0, 0.0), (1.0, 1.0)],
        });
        figures::panels(
            &dir.join(format!("roc-{ix}")),
            &format!("ROC of {ix} for failure (larger = failing)"),
            "false-positive rate (successful runs flagged)",
            &[figures::Panel {
                title: String::new(),
                y_label: "true-positive rate (failed runs flagged)".into(),
                series: all,
                log_y: false,
            }],
        )
        .map_err(err)?;
    }
    over_training(&dir, &landscapes, results).map_err(err)
}

/// "1 run", "5 runs".
fn runs_n(n: usize) -> String {
    match n {
        1 => "1 run".into(),
        n => format!("{n} runs"),
    }
}

/// A landscape name's net, reference and directions ("critic", "episode 2", "pca").
fn parts(name: &str) -> (String, String, String) {
    let p: Vec<&str> = name.split('-').collect();
    let net = p.first().copied().unwrap_or("");
    let dirs = if p.len() > 1 { p[p.len() - 1] } else { "" };
    let reference = p.get(1..p.len().saturating_sub(1)).unwrap_or(&[]).join("-");
    // "episode 2", "step 20000"; "mid-learning" and "final" as they are
    let reference = match reference.split_once('-') {
        Some((k @ ("episode" | "step"), n)) => format!("{k} {n}"),
        _ => reference,
    };
    (net.to_string(), reference, dirs.to_string())
}

/// Each index by landscape, failed against successful runs, on a categorical axis:
/// `over-training-*` over the landscapes of the first landscape's net and directions, in training
/// order, medians joined over their interquartile bands (when two or more times share them);
/// and, when the plan's landscapes are of more than one net or directions (not one series),
/// `by-landscape-*`, every landscape a column of points and its median, nothing joined.
fn over_training(
    dir: &std::path::Path,
    landscapes: &[String],
    results: &[RunResult],
) -> Result<(), figures::FigureError> {
    let kind = |n: &str| {
        let (net, _, dirs) = parts(n);
        (net, dirs)
    };
    let first = kind(&landscapes[0]);
    let mut ordered: Vec<&String> = landscapes.iter().filter(|n| kind(n) == first).collect();
    ordered.sort_by_key(|n| training_order(n));
    let mixed = landscapes.iter().any(|n| kind(n) != first);
    let nets: Vec<String> = landscapes.iter().map(|n| parts(n).0).collect();
    let one_net = nets.iter().all(|n| *n == nets[0]);
    for ix in INDICES {
        if ordered.len() >= 2 {
            let names: Vec<String> = ordered.iter().map(|n| parts(n).1).collect();
            let (groups, subtitle) = outcome_groups(&ordered, results, ix, true);
            figures::strip(
                &dir.join(format!("over-training-{ix}")),
                &format!(
                    "{ix} over training ({} {} landscapes): failed against successful runs",
                    first.0, first.1
                ),
                &subtitle,
                ("landscape, in training order", ix),
                &names,
                &groups,
                true,
            )?;
        }
        if mixed {
            let mut all: Vec<&String> = landscapes.iter().collect();
            all.sort_by_key(|n| training_order(n));
            let names: Vec<String> = all
                .iter()
                .map(|n| {
                    let (net, reference, dirs) = parts(n);
                    match one_net {
                        true => format!("{reference} {dirs}"),
                        false => format!("{net} {reference} {dirs}"),
                    }
                })
                .collect();
            let (groups, subtitle) = outcome_groups(&all, results, ix, false);
            figures::strip(
                &dir.join(format!("by-landscape-{ix}")),
                &format!("{ix} by landscape: failed against successful runs"),
                &subtitle,
                ("landscape", ix),
                &names,
                &groups,
                false,
            )?;
        }
    }
    Ok(())
}

/// The failed and the successful runs' values of `ix` at each landscape, with quartiles where a
/// group has `MIN_GROUP` values; and the subtitle: which group has no value, and what is drawn.
fn outcome_groups(
    landscapes: &[&String],
    results: &[RunResult],
    ix: &str,
    joined: bool,
) -> (Vec<figures::StripGroup>, String) {
    let mut groups = vec![];
    let mut missing = vec![];
    for (name, want, colour) in [("succeeded", true, 0), ("failed", false, 3)] {
        let runs: Vec<&RunResult> = results.iter().filter(|r| success(r) == want).collect();
        let values: Vec<Vec<f64>> = landscapes
            .iter()
            .map(|l| runs.iter().filter_map(|r| index(r, l, ix)).collect())
            .collect();
        let quartiles = values
            .iter()
            .map(|v| {
                (v.len() >= MIN_GROUP).then(|| {
                    let mut s = v.clone();
                    s.sort_by(f64::total_cmp);
                    [0.25, 0.5, 0.75].map(|p| stats::quantile_sorted(&s, p))
                })
            })
            .collect();
        let with = runs
            .iter()
            .filter(|r| landscapes.iter().any(|l| index(r, l, ix).is_some()))
            .count();
        let (who, adj) = match want {
            true => ("succeeded", "successful"),
            false => ("failed", "failed"),
        };
        match (runs.len(), with) {
            (0, _) => missing.push(format!("no run {who}")),
            (n, 0) => missing.push(format!("none of the {n} {adj} runs has {ix} here")),
            _ => {}
        }
        groups.push(figures::StripGroup {
            name: format!("{name} ({})", runs_n(with)),
            colour,
            hollow: !want,
            values,
            quartiles,
        });
    }
    let mut subtitle = match joined {
        true => format!("dots: runs; line and band: median and quartiles where ≥ {MIN_GROUP} runs"),
        false => format!("dots: runs; bar: median where ≥ {MIN_GROUP} runs"),
    };
    for m in missing {
        subtitle.push_str("; ");
        subtitle.push_str(&m);
    }
    (groups, subtitle)
}

/// `critic-norm`: each run's critic weight norm over training (log scale), a panel per case of
/// §3.4.3 with its own step range, so the two divergent cases are seen rather than only counted.
fn critic_norms(dir: &std::path::Path, results: &[RunResult]) -> Result<(), figures::FigureError> {
    let cases = cases_of(results);
    let panels: Vec<figures::Panel> = cases
        .iter()
        .map(|case| {
            let runs: Vec<&RunResult> = results
                .iter()
                .filter(|r| r.critic_norm.as_ref().is_some_and(|c| c.case == *case))
                .collect();
            figures::Panel {
                title: format!("{case} ({})", runs_n(runs.len())),
                y_label: "critic ‖w‖".into(),
                series: runs
                    .iter()
                    .filter_map(|r| {
                        let c = r.critic_norm.as_ref()?;
                        // a colour per setting (the runs of one config and levels), not
                        // per run: 18 runs made 18 legend entries and repeated colours
                        Some(figures::Series {
                            name: setting(r),
                            points: c
                                .steps
                                .iter()
                                .map(|&s| s as f64)
                                .zip(c.norms.iter().copied())
                                .collect(),
                        })
                    })
                    .collect(),
                log_y: true,
            }
        })
        .collect();
    if panels.is_empty() {
        return Ok(());
    }
    // each case its own step range: the runs of one case can stop thousands of steps in while
    // those of another go to 10⁶ (chapter 2's failures were a sliver at x ≈ 0)
    figures::panels_with(
        &dir.join("critic-norm"),
        "critic weight norm over training, by the case of §3.4.3 it makes",
        "env step",
        &panels,
        figures::XAxis {
            log: false,
            per_panel: true,
        },
    )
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A run whose critic norm is recorded up to `last_step`, with a critic PCA landscape at each
    /// of `at` (sharpness `sharp`), succeeded or not.
    fn run(seed: u64, ok: bool, at: &[&str], sharp: f64, last_step: u64) -> RunResult {
        let indices = serde_json::json!({
            "sharpness": sharp, "epsilon": 0.1, "basin_area_total": 1.0,
            "basin_area_component": null, "basin_closed": null, "reference_is_local_min": false,
            "rho": 0.25, "log_kappa": 1.0, "hessian_eigenvalues": [2.0, 1.0], "fit_radius": 3.0,
            "iqr": 0.1 });
        let landscapes: Vec<serde_json::Value> = at
            .iter()
            .map(|n| {
                serde_json::json!({ "name": n, "indices": indices,
                "indices_grid_relative": indices, "nonfinite_fraction": 0.0,
                "explained_variance": [1.0, 0.0] })
            })
            .collect();
        let steps: Vec<u64> = (0..=10).map(|k| k * last_step / 10).collect();
        let norms: Vec<f64> = (0..=10).map(|k| 3.0 * 1.5f64.powi(k)).collect();
        let case = match ok {
            true => "converges and controls",
            false => "critic converges but control fails",
        };
        serde_json::from_value(serde_json::json!({
            "id": format!("c.seed{seed}"), "config": "c", "levels": [], "seed": seed,
            "status": "complete", "outcome": if ok { "balanced" } else { "failed" },
            "j_tilde_h": 0.5, "episodes": 10, "steps": last_step, "diverged_at_step": null,
            "landscapes": landscapes, "error": null, "wall_seconds": 0.0,
            "critic_norm": { "first": 3.0, "mid": 8.0, "last": 13.0, "rising_share": 0.0,
                "case": case, "norms": norms, "steps": steps } }))
        .unwrap()
    }

    fn texts(svg: &str) -> Vec<String> {
        svg.split("<text")
            .skip(1)
            .filter_map(|t| {
                Some(
                    t.split_once('>')?
                        .1
                        .split_once("</text>")?
                        .0
                        .trim()
                        .to_string(),
                )
            })
            .collect()
    }

    fn plan(refs: &[&str], dirs: &[&str]) -> Plan {
        let mut text = "configs = [\"c.toml\"]\nseeds = [0, 1]\n".to_string();
        for (r, d) in refs.iter().zip(dirs) {
            text.push_str(&format!(
                "[[landscapes]]\nreference = \"{r}\"\ndirections = \"{d}\"\n"
            ));
        }
        Plan::parse(std::path::Path::new("plans/p.toml"), &text).unwrap()
    }

    #[test]
    fn over_training_has_one_named_tick_per_landscape_and_no_empty_legend_entry() {
        let dir = tempfile::tempdir().unwrap();
        let names = [
            "critic-episode-2-pca",
            "critic-episode-5-pca",
            "critic-final-pca",
        ];
        // six successful runs with every landscape; six failed runs that stopped before any
        let mut results: Vec<RunResult> = (0..6)
            .map(|s| run(s, true, &names, 0.01 * (s + 1) as f64, 900_000))
            .collect();
        results.extend((6..12).map(|s| run(s, false, &[], 0.0, 5_000)));
        let p = plan(&["episode-2", "episode-5", "final"], &["pca", "pca", "pca"]);
        figures(dir.path(), &p, &results).unwrap();
        let svg = std::fs::read_to_string(dir.path().join("figures/over-training-sharpness.svg"))
            .unwrap();
        let t = texts(&svg);
        for want in ["episode 2", "episode 5", "final"] {
            assert_eq!(t.iter().filter(|x| *x == want).count(), 1, "{want}: {t:?}");
        }
        // no fractional positions between landscapes, no key of positions in the title
        assert!(!t.iter().any(|x| x == "0.5" || x == "1.5"), "{t:?}");
        assert!(!svg.contains("0: critic-episode-2-pca"), "{t:?}");
        // the failed runs have no landscape: not named in the key, said in the subtitle
        assert!(
            t.iter().any(|x| x.starts_with("succeeded (6 runs)")),
            "{t:?}"
        );
        assert!(!t.iter().any(|x| x.starts_with("failed")), "{t:?}");
        assert!(
            t.iter()
                .any(|x| x.contains("none of the 6 failed runs has sharpness")),
            "{t:?}"
        );
        // one kind of directions: no strip across landscapes
        assert!(!dir
            .path()
            .join("figures/by-landscape-sharpness.svg")
            .exists());
    }

    #[test]
    fn landscapes_of_several_directions_get_a_strip_not_a_series() {
        let dir = tempfile::tempdir().unwrap();
        let names = ["critic-episode-5-pca", "critic-final-random"];
        let results: Vec<RunResult> = (0..10)
            .map(|s| run(s, s % 2 == 0, &names, 0.01 * (s + 1) as f64, 1000))
            .collect();
        let p = plan(&["episode-5", "final"], &["pca", "random"]);
        figures(dir.path(), &p, &results).unwrap();
        let f = dir.path().join("figures");
        assert!(!f.join("over-training-sharpness.svg").exists());
        let t = texts(&std::fs::read_to_string(f.join("by-landscape-sharpness.svg")).unwrap());
        for want in [
            "episode 5 pca",
            "final random",
            "succeeded (5 runs)",
            "failed (5 runs)",
        ] {
            assert!(t.iter().any(|x| x == want), "{want}: {t:?}");
        }
    }

    #[test]
    fn each_critic_norm_panel_has_its_own_step_range() {
        let dir = tempfile::tempdir().unwrap();
        // failures stop at step 5000, successes go to 10⁶: the failures' panel reads to 5000
        let mut results: Vec<RunResult> =
            (0..3).map(|s| run(s, true, &[], 0.0, 1_000_000)).collect();
        results.extend((3..6).map(|s| run(s, false, &[], 0.0, 5_000)));
        let p = plan(&[], &[]);
        figures(dir.path(), &p, &results).unwrap();
        let svg = std::fs::read_to_string(dir.path().join("figures/critic-norm.svg")).unwrap();
        let t = texts(&svg);
        assert!(t.iter().any(|x| x == "5000"), "{t:?}");
        assert!(t.iter().any(|x| x == "1.0e6"), "{t:?}");
        // the log y axes (3…173) label three ticks or more each, not "10" and "100" alone
        let ys: Vec<&String> = t
            .iter()
            .filter(|x| ["3", "10", "30", "100"].contains(&x.as_str()))
            .collect();
        assert!(ys.len() >= 6, "{t:?}");
    }
}
