//! `rlscape reproduce chapter3`: the off-policy half of the thesis (§3.2–§3.4). Convergent SAC
//! on the chapter-3 spacecraft over N seeds (the acceptance: attitude error and rate at the end
//! of the deterministic 500-step rollout), the divergent configuration over N seeds put in the
//! thesis's two divergent cases, ADHDP (chapter-4 sizes) on the same plant, and SAC on the
//! continuous cart-pole; final and temporal critic landscapes (on the global PCA plane), all
//! figures. The runs are the built-in plan `plans/chapter3.toml` (`--quick`:
//! `plans/chapter3-quick.toml`) run by the sweep engine; this module keeps only the chapter's
//! own report and Table 3.1 with the thesis's values beside ours.

use crate::chapter::{self, embedded, Builtin, Mode};
use crate::results::{CriticNorm, RunResult};
use crate::say::fmt_opt;
use crate::train::Summary;
use anyhow::{Context, Result};
use landscape::Indices;
use serde::Serialize;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

const FULL: Builtin = Builtin {
    chapter: "chapter3",
    plan: embedded::CHAPTER3_PLAN,
    flags: &[],
    configs: embedded::CHAPTER3_CONFIGS,
};

const QUICK: Builtin = Builtin {
    chapter: "chapter3",
    plan: embedded::CHAPTER3_QUICK_PLAN,
    flags: &["--quick"],
    configs: embedded::CHAPTER3_QUICK_CONFIGS,
};

/// Acceptance thresholds at the end of the 500-step rollout (issue text): 5° and 0.01 rad/s.
const MAX_ERROR_DEG: f64 = 5.0;
const MAX_RATE: f64 = 0.01;

/// Thesis Table 3.1 (sharpness, basin area, log κ).
const THESIS_SAC: (f64, Option<f64>, f64) = (0.725596, Some(1252.259644), 3.718889);
const THESIS_ADHDP: (f64, Option<f64>, f64) = (0.108401, None, 10.390625);

/// One run's results.
#[derive(Serialize, Clone)]
struct RunRow {
    experiment: String,
    seed: u64,
    dir: PathBuf,
    summary: Summary,
    /// 2·acos(|q₀|) in degrees and ‖ω‖ at the end of the deterministic rollout (spacecraft)
    final_error_deg: Option<f64>,
    final_rate: Option<f64>,
    /// Σ r over the deterministic rollout
    rollout_return: f64,
    rollout_steps: u64,
    stabilised: Option<bool>,
    explained_variance: Vec<f64>,
    indices: Indices,
    indices_grid_relative: Indices,
    /// the temporal landscapes built (their names)
    temporal: Vec<String>,
    /// the critic's weight norm over training, and the divergent case it makes
    critic_norm: Option<CriticNorm>,
}

/// `seeds`: 0..N of convergent and of divergent SAC (default: the plan's 5).
pub fn chapter3(out: &Path, seeds: Option<u64>, quick: bool, mode: &Mode) -> Result<()> {
    let b = if quick { &QUICK } else { &FULL };
    let Some(results) = chapter::run(b, out, seeds, mode)? else {
        return Ok(());
    };
    chapter::no_errors(&results)?;
    let rows = results
        .iter()
        .map(|r| row(out, r))
        .collect::<Result<Vec<RunRow>>>()?;
    let seeds = rows
        .iter()
        .filter(|r| r.experiment == "sac-spacecraft")
        .count() as u64;
    let md = report_md(&rows, seeds, quick);
    run::write_atomic(
        &out.join("runs.json"),
        serde_json::to_string_pretty(&rows)?.as_bytes(),
    )?;
    run::write_atomic(&out.join("chapter3.md"), md.as_bytes())?;
    let (tj, tmd) = table_3_1(&rows);
    chapter::write_report(out, "table_3_1", &tj, &tmd)?;
    println!("{tmd}\n{md}");
    // seed 0 of each configuration: the runs with the temporal landscapes
    let first: Vec<&RunResult> = results.iter().filter(|r| r.seed == 0).collect();
    chapter::report(out, &first)
}

/// The chapter's row of one finished run of the plan.
fn row(out: &Path, r: &RunResult) -> Result<RunRow> {
    let summary = chapter::summary(out, r)?;
    let experiment = r.config.trim_start_matches("ch3-").to_string();
    let land = r
        .landscapes
        .iter()
        .find(|l| l.name == "critic-final-pca")
        .with_context(|| format!("{}: no landscape critic-final-pca", r.id))?;
    let temporal = r
        .landscapes
        .iter()
        .filter(|l| l.name.starts_with("critic-") && l.name != "critic-final-pca")
        .map(|l| l.name.clone())
        .collect();
    // the full rollout, with (spacecraft) the attitude and rate bounds at its end
    let full = summary.outcome != eval::perf::Outcome::Failed
        && summary.rollout_steps as usize == summary.horizon;
    let stabilised = match (summary.final_error_deg, summary.final_rate) {
        (Some(e), Some(w)) => Some(full && e < MAX_ERROR_DEG && w < MAX_RATE),
        _ => Some(full),
    };
    Ok(RunRow {
        experiment,
        seed: r.seed,
        dir: out.join("runs").join(&r.id),
        final_error_deg: summary.final_error_deg,
        final_rate: summary.final_rate,
        rollout_return: summary.rollout_return,
        rollout_steps: summary.rollout_steps,
        stabilised,
        explained_variance: land.explained_variance.clone(),
        indices: land.indices.clone(),
        indices_grid_relative: land.indices_grid_relative.clone(),
        temporal,
        critic_norm: r.critic_norm.clone(),
        summary,
    })
}

fn f(v: Option<f64>) -> String {
    fmt_opt(v)
}

fn report_md(rows: &[RunRow], seeds: u64, quick: bool) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# Chapter 3 reproduction{}\n",
        if quick {
            " (--quick: a tenth of every run; not the thesis's settings)"
        } else {
            ""
        }
    );
    let conv: Vec<&RunRow> = rows
        .iter()
        .filter(|r| r.experiment == "sac-spacecraft")
        .collect();
    let ok = conv.iter().filter(|r| r.stabilised == Some(true)).count();
    let present = conv.len();
    let _ = writeln!(
        s,
        "## Convergent SAC on the chapter-3 spacecraft\n\n{ok} of {present} seeds run ({seeds} asked for) stabilise \
         (error angle 2·acos|q₀| < {MAX_ERROR_DEG}° and ‖ω‖ < {MAX_RATE} rad/s at the end of the \
         deterministic {}-step rollout; acceptance: at least 4 of 5).\n",
        conv.first().map(|r| r.rollout_steps).unwrap_or(500)
    );
    let _ = writeln!(s, "| seed | status | error angle [°] | ‖ω‖ [rad/s] | rollout return | J̃_H | stabilised | train steps/s |");
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|");
    for r in &conv {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {:.2} | {:.4} | {} | {:.0} |",
            r.seed,
            r.summary.status,
            f(r.final_error_deg),
            f(r.final_rate),
            r.rollout_return,
            r.summary.j_tilde_h,
            r.stabilised.unwrap_or(false),
            r.summary.env_steps_per_second
        );
    }
    let div: Vec<&RunRow> = rows
        .iter()
        .filter(|r| r.experiment == "sac-divergent")
        .collect();
    let _ = writeln!(
        s,
        "\n## Divergent SAC configuration\n\nEach run is classified by its critic's weight norm \
         (\"keeps growing\": marked diverged, or the final norm ≥ 1.5× the mid-run norm and \
         rising between ≥ 80 % of the snapshots of the second half), then by the control \
         outcome.\n"
    );
    let _ = writeln!(s, "| seed | status | critic ‖w‖ first / mid / last | rising share | error angle [°] | ‖ω‖ | class |");
    let _ = writeln!(s, "|---|---|---|---|---|---|---|");
    for r in &div {
        let c = r.critic_norm.as_ref();
        let n = c.map(|c| [c.first, c.mid, c.last]).unwrap_or([f64::NAN; 3]);
        let _ = writeln!(
            s,
            "| {} | {} | {:.3e} / {:.3e} / {:.3e} | {} | {} | {} | {} |",
            r.seed,
            r.summary.status,
            n[0],
            n[1],
            n[2],
            f(c.map(|c| c.rising_share)),
            f(r.final_error_deg),
            f(r.final_rate),
            c.map(|c| c.case.as_str()).unwrap_or("-")
        );
    }
    for class in [
        "critic parameters diverge",
        "critic converges but control fails",
    ] {
        match div
            .iter()
            .find(|r| r.critic_norm.as_ref().is_some_and(|c| c.case == class))
        {
            Some(r) => {
                let _ = writeln!(
                    s,
                    "\nShown for *{class}*: seed {} (`{}`).",
                    r.seed,
                    r.dir.display()
                );
            }
            None => {
                let _ = writeln!(s, "\nNo run fell into *{class}*.");
            }
        }
    }
    for name in ["adhdp-spacecraft", "sac-cartpole"] {
        if let Some(r) = rows.iter().find(|r| r.experiment == name) {
            let _ = writeln!(
                s,
                "\n## {name}\n\nstatus {}, outcome {}, rollout {} steps, return {:.2}, J̃_H {:.4}{}",
                r.summary.status,
                r.summary.outcome,
                r.rollout_steps,
                r.rollout_return,
                r.summary.j_tilde_h,
                if name == "sac-cartpole" {
                    format!(
                        "; balances the full rollout: {}",
                        r.stabilised == Some(true)
                    )
                } else {
                    String::new()
                }
            );
        }
    }
    s
}

/// Table 3.1: the final landscapes of convergent SAC (seed 0) and ADHDP, the thesis's beside.
fn table_3_1(rows: &[RunRow]) -> (serde_json::Value, String) {
    let sac = rows
        .iter()
        .find(|r| r.experiment == "sac-spacecraft" && r.seed == 0);
    let adhdp = rows.iter().find(|r| r.experiment == "adhdp-spacecraft");
    let entry = |r: Option<&RunRow>, thesis: (f64, Option<f64>, f64)| {
        serde_json::json!({
            "ours": r.map(|r| serde_json::json!({
                "sharpness": r.indices.sharpness,
                "basin_area_total": r.indices.basin_area_total,
                "basin_area_component": r.indices.basin_area_component,
                "basin_closed": r.indices.basin_closed,
                "log_kappa": r.indices.log_kappa,
                "hessian_eigenvalues": r.indices.hessian_eigenvalues,
                "grid_relative": r.indices_grid_relative,
                "j_tilde_h": r.summary.j_tilde_h,
                "explained_variance": r.explained_variance,
            })),
            "thesis": {"sharpness": thesis.0, "basin_area": thesis.1, "log_kappa": thesis.2},
        })
    };
    let json = serde_json::json!({
        "sac": entry(sac, THESIS_SAC),
        "adhdp": entry(adhdp, THESIS_ADHDP),
        "epsilon": 0.1, "rho": 0.25,
    });
    let mut s = String::from(
        "# Table 3.1: critic match loss landscape, SAC against ADHDP (chapter-3 spacecraft)\n\n\
         Plane units (the thesis's), ε = 0.1, ρ = 0.25; grid-relative in parentheses. \
         SAC: seed 0.\n\n\
         | metric | SAC (ours) | SAC (thesis) | ADHDP (ours) | ADHDP (thesis) |\n|---|---|---|---|---|\n",
    );
    let basin = |r: &RunRow| match r.indices.basin_area_component {
        None => "no basin".to_string(),
        Some(a) => format!(
            "{a:.4} ({}){}",
            f(r.indices_grid_relative.basin_area_component),
            if r.indices.basin_closed == Some(true) {
                ""
            } else {
                ", open"
            }
        ),
    };
    let cell = |r: Option<&RunRow>, g: &dyn Fn(&RunRow) -> String| r.map(g).unwrap_or("-".into());
    type Cell<'a> = Box<dyn Fn(&RunRow) -> String + 'a>;
    let rowsm: [(&str, Cell, String, String); 5] = [
        (
            "Sharpness",
            Box::new(|r| {
                format!(
                    "{} ({})",
                    f(r.indices.sharpness),
                    f(r.indices_grid_relative.sharpness)
                )
            }),
            format!("{}", THESIS_SAC.0),
            format!("{}", THESIS_ADHDP.0),
        ),
        (
            "Basin A_ρ (component)",
            Box::new(basin),
            format!("{}", THESIS_SAC.1.unwrap()),
            "Non-existent".into(),
        ),
        (
            "log κ",
            Box::new(|r| match r.indices.log_kappa {
                Some(k) => format!("{k:.4}"),
                None => format!(
                    "n/a (eigenvalues {:?})",
                    r.indices
                        .hessian_eigenvalues
                        .iter()
                        .map(|e| format!("{e:.3e}"))
                        .collect::<Vec<_>>()
                ),
            }),
            format!("{}", THESIS_SAC.2),
            format!("{}", THESIS_ADHDP.2),
        ),
        (
            "J̃_H",
            Box::new(|r| format!("{:.4}", r.summary.j_tilde_h)),
            "-".into(),
            "-".into(),
        ),
        (
            "PC1 / PC2 variance",
            Box::new(|r| {
                format!(
                    "{:.3} / {:.3}",
                    r.explained_variance.first().copied().unwrap_or(f64::NAN),
                    r.explained_variance.get(1).copied().unwrap_or(f64::NAN)
                )
            }),
            "-".into(),
            "-".into(),
        ),
    ];
    for (name, g, ts, ta) in rowsm.iter() {
        let _ = writeln!(
            s,
            "| {name} | {} | {ts} | {} | {ta} |",
            cell(sac, g),
            cell(adhdp, g)
        );
    }
    (json, s)
}
