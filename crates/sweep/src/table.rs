//! The merged table of a sweep: `sweep.csv` (one row per run, in plan order, the same bytes
//! however the sweep was run), `sweep.json`, and `stats.md` with the figures.

use crate::plan::Plan;
use crate::plan::RunSpec;
use crate::results::{index_values, result_path, write_shared, RunResult, INDEX_COLUMNS};
use anyhow::{Context, Result};
use serde::Serialize;
use std::path::Path;

/// `sweep.csv` and `sweep.json` from every run's result, in plan order.
pub(super) fn merge_runs(out: &Path, plan: &Plan, runs: &[RunSpec]) -> Result<Vec<RunResult>> {
    let results = read_results(out, runs)?;
    write_shared(&out.join("sweep.csv"), csv(plan, &results).as_bytes())?;
    write_shared(
        &out.join("stats.md"),
        crate::statistics::markdown(plan, &results).as_bytes(),
    )?;
    crate::statistics::figures(out, plan, &results)?;
    if let Some(claims) = crate::claims::markdown(plan, &results) {
        write_shared(&out.join("claims.md"), claims.as_bytes())?;
    }
    #[derive(Serialize)]
    struct SweepJson<'a> {
        format: &'static str,
        plan: &'a str,
        runs: &'a [RunResult],
    }
    let json = SweepJson {
        format: "rlscape-sweep/1",
        plan: &plan.text,
        runs: &results,
    };
    write_shared(
        &out.join("sweep.json"),
        serde_json::to_string_pretty(&json)?.as_bytes(),
    )?;
    Ok(results)
}

/// Every run's result, in plan order.
pub(super) fn read_results(out: &Path, runs: &[RunSpec]) -> Result<Vec<RunResult>> {
    runs.iter()
        .map(|r| {
            let p = result_path(out, &r.id);
            let bytes = std::fs::read(&p).with_context(|| format!("{}", p.display()))?;
            serde_json::from_slice::<RunResult>(&bytes)
                .map_err(|e| anyhow::anyhow!("{}: not a run result ({e})", p.display()))
        })
        .collect()
}

/// The views' columns (`views = true`).
const VIEW_COLUMNS: [&str; 5] = [
    "td_mean_abs",
    "td_std",
    "td_max_abs",
    "cost_divisor",
    "final_episode_saturation",
];

/// One row per run. Wall time is left out (it is in sweep.json): the table is then the same,
/// byte for byte, however the sweep was split or scheduled.
fn csv(plan: &Plan, results: &[RunResult]) -> String {
    let mut head: Vec<String> = vec!["id".into(), "config".into()];
    head.extend(plan.factors.iter().map(|(n, _)| n.clone()));
    head.extend(
        [
            "seed",
            "status",
            "outcome",
            "j_tilde_h",
            "episodes",
            "steps",
            "diverged_at_step",
            "rollout.steps",
            "rollout.return",
            "rollout.final_error_deg",
            "rollout.final_rate",
            "critic_norm.first",
            "critic_norm.mid",
            "critic_norm.last",
            "critic_norm.rising_share",
            "critic_case",
        ]
        .map(String::from),
    );
    for l in &plan.landscapes {
        let n = l.name();
        for c in INDEX_COLUMNS {
            head.push(format!("{n}.{c}"));
        }
        for c in INDEX_COLUMNS {
            head.push(format!("{n}.grid.{c}"));
        }
        head.push(format!("{n}.nonfinite_fraction"));
        head.push(format!("{n}.pc1"));
        head.push(format!("{n}.pc2"));
    }
    if plan.views {
        for c in VIEW_COLUMNS {
            head.push(format!("views.{c}"));
        }
    }
    head.push("error".into());
    let mut s = head.iter().map(|h| field(h)).collect::<Vec<_>>().join(",");
    s.push('\n');
    // shortest round-trip form, with an exponent where one is shorter
    let num = |v: Option<f64>| v.map(|x| format!("{x:?}")).unwrap_or_default();
    for r in results {
        let mut row: Vec<String> = vec![field(&r.id), field(&r.config)];
        row.extend(r.levels.iter().map(|l| field(l)));
        row.push(r.seed.to_string());
        row.push(field(&r.status));
        row.push(field(r.outcome.map_or("", |o| o.as_str())));
        row.push(num(r.j_tilde_h));
        row.push(r.episodes.map(|v| v.to_string()).unwrap_or_default());
        row.push(r.steps.map(|v| v.to_string()).unwrap_or_default());
        row.push(
            r.diverged_at_step
                .map(|v| v.to_string())
                .unwrap_or_default(),
        );
        match &r.rollout {
            Some(o) => row.extend([
                o.steps.to_string(),
                num(Some(o.return_)),
                num(o.final_error_deg),
                num(o.final_rate),
            ]),
            None => row.extend(std::iter::repeat_n(String::new(), 4)),
        }
        match &r.critic_norm {
            Some(c) => {
                row.extend([c.first, c.mid, c.last, c.rising_share].map(|x| num(Some(x))));
                row.push(field(&c.case));
            }
            None => row.extend(std::iter::repeat_n(String::new(), 5)),
        }
        for l in &plan.landscapes {
            match r.landscapes.iter().find(|x| x.name == l.name()) {
                Some(x) => {
                    row.extend(index_values(&x.indices).map(num));
                    row.extend(index_values(&x.indices_grid_relative).map(num));
                    row.push(num(Some(x.nonfinite_fraction)));
                    row.push(num(x.explained_variance.first().copied()));
                    row.push(num(x.explained_variance.get(1).copied()));
                }
                None => row.extend(std::iter::repeat_n(String::new(), 11)),
            }
        }
        if plan.views {
            match &r.views {
                Some(v) => row.extend(
                    [
                        v.td_mean_abs,
                        v.td_std,
                        v.td_max_abs,
                        v.cost_divisor,
                        v.final_episode_saturation,
                    ]
                    .map(|x| num(Some(x))),
                ),
                None => row.extend(std::iter::repeat_n(String::new(), VIEW_COLUMNS.len())),
            }
        }
        row.push(field(r.error.as_deref().unwrap_or("")));
        s.push_str(&row.join(","));
        s.push('\n');
    }
    s
}

/// A CSV field, quoted when it holds a comma, a quote or a line break.
fn field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}
