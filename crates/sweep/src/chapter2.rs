//! `rlscape reproduce chapter2`: both chapter-2 runs over seeds, their landscapes (final policy
//! with PCA, random and filter-normalised directions; the mid-training temporal snapshot), every
//! figure, and Table 2.1 with the thesis's values beside ours, from the first cart-pole seed
//! that balances and the spacecraft's first seed; seeds.md gives every seed with outcome counts
//! and index medians. The runs are the built-in plan `plans/chapter2.toml` run by the sweep
//! engine; this module keeps only the chapter's tables.

use crate::chapter::{self, embedded, Builtin, Mode};
use crate::results::RunResult;
use crate::say::fmt_opt;
use crate::train::Summary;
use anyhow::{Context, Result};
use landscape::Indices;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::Path;

const BUILTIN: Builtin = Builtin {
    chapter: "chapter2",
    plan: embedded::CHAPTER2_PLAN,
    flags: &[],
    configs: embedded::CHAPTER2_CONFIGS,
};

/// Table 2.1's declaration in `plans/chapter2.toml`.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Table {
    /// the landscape every column reads
    landscape: String,
    columns: Vec<Column>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Column {
    name: String,
    /// the plan's config (its stem)
    config: String,
    /// chapter 2 is a contrast and needs the convergent case: Table 2.1 takes the first seed
    /// that succeeds, as the thesis selects representative runs (seeds.md has every seed)
    first_success: bool,
    thesis: ThesisRow,
}

/// Table 2.1 of the thesis.
#[derive(Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ThesisRow {
    control: String,
    shape: String,
    /// PC1, PC2 explained variance of the critic trajectory (§2.4.1, §2.4.2)
    explained_variance: [f64; 2],
    sharpness: f64,
    basin_area: f64,
    log_kappa: f64,
    j_tilde_h: f64,
}

#[derive(Serialize)]
struct Row {
    /// seeds before this one that did not succeed
    unsuccessful_seeds: Vec<u64>,
    summary: Summary,
    explained_variance: Vec<f64>,
    indices: Indices,
    indices_grid_relative: Indices,
    nonfinite_fraction: f64,
    thesis: ThesisRow,
}

/// `seeds`: 0..N per plant (default: the plan's 10).
pub fn chapter2(out: &Path, seeds: Option<u64>, mode: &Mode) -> Result<()> {
    let Some(results) = chapter::run(&BUILTIN, out, seeds, mode)? else {
        return Ok(());
    };
    chapter::no_errors(&results)?;
    // Fig. 2.5: the PD reference the spacecraft runs are judged against
    if !out.join("pd-baseline").exists() {
        crate::simulate::simulate("pd-baseline", &out.join("pd-baseline"), 100.0)?;
    }
    let table: Table = chapter::data(BUILTIN.plan);
    let mut rows = Vec::new();
    let mut picked = Vec::new();
    for e in &table.columns {
        let runs: Vec<&RunResult> = results.iter().filter(|r| r.config == e.config).collect();
        let pick = if e.first_success {
            runs.iter()
                .position(|r| r.outcome.is_some_and(|o| o.is_success()))
        } else {
            None
        }
        .unwrap_or(0);
        let r = runs[pick];
        picked.push(r);
        let l = r
            .landscapes
            .iter()
            .find(|l| l.name == table.landscape)
            .with_context(|| format!("{}: no landscape {}", r.id, table.landscape))?;
        rows.push((
            e.name.as_str(),
            Row {
                unsuccessful_seeds: runs[..pick].iter().map(|r| r.seed).collect(),
                summary: chapter::summary(out, r)?,
                explained_variance: l.explained_variance.clone(),
                indices: l.indices.clone(),
                indices_grid_relative: l.indices_grid_relative.clone(),
                nonfinite_fraction: l.nonfinite_fraction,
                thesis: e.thesis.clone(),
            },
        ));
    }
    let json: serde_json::Map<String, serde_json::Value> = rows
        .iter()
        .map(|(n, r)| {
            (
                n.to_string(),
                serde_json::to_value(r).expect("row serialises"),
            )
        })
        .collect();
    let md = table_md(&rows);
    chapter::write_report(out, "table_2_1", &json, &md)?;
    println!("{md}");
    seeds_md(out, &results, &table)?;
    // the two runs of Table 2.1
    chapter::report(out, &picked)
}

fn table_md(rows: &[(&str, Row)]) -> String {
    let mut s = String::from("# Table 2.1: ADHDP on the two plants (ours | thesis)\n\n");
    s.push_str("Indices in plane units on the final-policy PCA landscape (51×51); the thesis's values beside ours. ");
    s.push_str("Plane units scale with the network's weights, so the grid-relative indices (ε = 5 % of the half-width, ");
    s.push_str("areas as fractions of the grid) are the ones that compare across runs.\n\n");
    s.push_str("| | ");
    for (n, _) in rows {
        let _ = write!(s, "{n} (ours) | {n} (thesis) | ");
    }
    s.push('\n');
    s.push_str(&"|---".repeat(1 + 2 * rows.len()));
    s.push_str("|\n");
    let mut line = |label: &str, f: &dyn Fn(&Row) -> (String, String)| {
        let _ = write!(s, "| {label} | ");
        for (_, r) in rows {
            let (a, b) = f(r);
            let _ = write!(s, "{a} | {b} | ");
        }
        s.push('\n');
    };
    line("Control result", &|r| {
        (
            format!("{} ({})", r.summary.outcome, r.summary.status),
            r.thesis.control.clone(),
        )
    });
    line("Seed (seeds before it that did not succeed)", &|r| {
        (
            format!("{} ({:?})", r.summary.seed, r.unsuccessful_seeds),
            "-".into(),
        )
    });
    line("Episodes run / final episode steps", &|r| {
        (
            format!("{} / {}", r.summary.episodes, r.summary.final_episode_steps),
            "-".into(),
        )
    });
    line("PC1, PC2 variance", &|r| {
        (
            format!(
                "{:.1} %, {:.1} %",
                100.0 * r.explained_variance[0],
                100.0 * r.explained_variance[1]
            ),
            format!(
                "{:.1} %, {:.1} %",
                100.0 * r.thesis.explained_variance[0],
                100.0 * r.thesis.explained_variance[1]
            ),
        )
    });
    line("Sharpness Sharp_ε (ε = 0.1)", &|r| {
        (
            fmt_opt(r.indices.sharpness),
            format!("{:.6}", r.thesis.sharpness),
        )
    });
    line("Basin area A_ρ total (ρ = 0.25)", &|r| {
        (
            fmt_opt(r.indices.basin_area_total),
            format!("{:.6}", r.thesis.basin_area),
        )
    });
    line("Basin area, reference component", &|r| {
        let c = match (r.indices.basin_area_component, r.indices.basin_closed) {
            (Some(a), Some(closed)) => {
                format!("{a:.6} ({})", if closed { "closed" } else { "open" })
            }
            _ => "no basin".into(),
        };
        (c, "-".into())
    });
    line("Local anisotropy log κ", &|r| {
        let ev = r
            .indices
            .hessian_eigenvalues
            .iter()
            .map(|v| format!("{v:.3}"))
            .collect::<Vec<_>>()
            .join(", ");
        (
            format!("{} (λ: {ev})", fmt_opt(r.indices.log_kappa)),
            format!("{:.6}", r.thesis.log_kappa),
        )
    });
    line("Normalised cost J̃_H", &|r| {
        (
            format!("{:.6}", r.summary.j_tilde_h),
            format!("{:.6}", r.thesis.j_tilde_h),
        )
    });
    line("Grid-relative: sharpness / basin fraction / log κ", &|r| {
        let g = &r.indices_grid_relative;
        (
            format!(
                "{} / {} / {}",
                fmt_opt(g.sharpness),
                fmt_opt(g.basin_area_total),
                fmt_opt(g.log_kappa)
            ),
            "-".into(),
        )
    });
    s
}

#[derive(Serialize)]
struct SeedResult {
    seed: u64,
    outcome: eval::perf::Outcome,
    status: String,
    final_episode_steps: u64,
    j_tilde_h: f64,
    sharpness: Option<f64>,
    basin_area_total: Option<f64>,
    log_kappa: Option<f64>,
    hessian_eigenvalues: Vec<f64>,
    sharpness_grid_relative: Option<f64>,
    basin_fraction: Option<f64>,
    log_kappa_grid_relative: Option<f64>,
}

/// seeds.md and seeds.json: every seed of each plant, with outcome counts and index medians.
fn seeds_md(out: &Path, results: &[RunResult], table: &Table) -> Result<()> {
    let mut report = serde_json::Map::new();
    let mut md = String::from("# Chapter 2 over seeds\n\n");
    for e in &table.columns {
        let mut rows = Vec::new();
        for r in results.iter().filter(|r| r.config == e.config) {
            let s = chapter::summary(out, r)?;
            let l = r
                .landscapes
                .iter()
                .find(|l| l.name == table.landscape)
                .with_context(|| format!("{}: no landscape {}", r.id, table.landscape))?;
            let (ix, g) = (&l.indices, &l.indices_grid_relative);
            rows.push(SeedResult {
                seed: r.seed,
                outcome: s.outcome,
                status: s.status,
                final_episode_steps: s.final_episode_steps,
                j_tilde_h: s.j_tilde_h,
                sharpness: ix.sharpness,
                basin_area_total: ix.basin_area_total,
                log_kappa: ix.log_kappa,
                hessian_eigenvalues: ix.hessian_eigenvalues.clone(),
                sharpness_grid_relative: g.sharpness,
                basin_fraction: g.basin_area_total,
                log_kappa_grid_relative: g.log_kappa,
            });
        }
        let seeds = rows.len();
        let ok = rows.iter().filter(|r| r.outcome.is_success()).count();
        let col = |f: fn(&SeedResult) -> Option<f64>| chapter::median(rows.iter().filter_map(f));
        let medians = serde_json::json!({
            "sharpness": col(|r| r.sharpness), "basin_area_total": col(|r| r.basin_area_total),
            "log_kappa": col(|r| r.log_kappa), "j_tilde_h": col(|r| Some(r.j_tilde_h)),
            "sharpness_grid_relative": col(|r| r.sharpness_grid_relative),
            "basin_fraction": col(|r| r.basin_fraction), "log_kappa_grid_relative": col(|r| r.log_kappa_grid_relative),
        });
        let _ = writeln!(
            md,
            "## {}: {ok} of {seeds} seeds balanced / stabilised\n",
            e.name
        );
        md.push_str("| seed | outcome | status | final episode steps | J̃_H | sharpness | basin total | log κ (Hessian eigenvalues) | grid-relative sharpness / basin fraction / log κ |\n|---|---|---|---|---|---|---|---|---|\n");
        for r in &rows {
            let ev = r
                .hessian_eigenvalues
                .iter()
                .map(|v| format!("{v:.3}"))
                .collect::<Vec<_>>()
                .join(", ");
            let _ = writeln!(
                md,
                "| {} | {} | {} | {} | {:.6} | {} | {} | {} ({ev}) | {} / {} / {} |",
                r.seed,
                r.outcome,
                r.status,
                r.final_episode_steps,
                r.j_tilde_h,
                fmt_opt(r.sharpness),
                fmt_opt(r.basin_area_total),
                fmt_opt(r.log_kappa),
                fmt_opt(r.sharpness_grid_relative),
                fmt_opt(r.basin_fraction),
                fmt_opt(r.log_kappa_grid_relative)
            );
        }
        let _ = writeln!(md, "\nMedians: {medians}\n");
        report.insert(e.name.clone(), serde_json::json!({ "successes": ok, "seeds": seeds, "medians": medians, "runs": rows }));
    }
    chapter::write_report(out, "seeds", &report, &md)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Table 2.1's declaration reads, and names the plan's own configs and landscape.
    #[test]
    fn the_plan_declares_table_2_1_over_its_own_configs() {
        let t: Table = chapter::data(BUILTIN.plan);
        let plan =
            crate::plan::Plan::parse(Path::new("plans/chapter2.toml"), BUILTIN.plan).unwrap();
        assert!(plan.landscape_names().contains(&t.landscape));
        let stems: Vec<&str> = plan.configs.iter().map(|c| c.stem.as_str()).collect();
        assert_eq!(
            t.columns
                .iter()
                .map(|c| c.config.as_str())
                .collect::<Vec<_>>(),
            stems
        );
    }
}
