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
use serde::{Deserialize, Serialize};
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

/// chapter3.md's and Table 3.1's declaration in `plans/chapter3.toml` (the quick plan's
/// runs are read the same way).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Tables {
    /// the landscape the indices come from
    landscape: String,
    /// the acceptance at the end of the deterministic rollout: error angle and rate
    max_error_deg: f64,
    max_rate: f64,
    convergent: Experiment,
    divergent: Experiment,
    /// one seed each, said in a line
    others: Vec<Experiment>,
    /// ours beside the thesis's (issue 32's PPO): over the plan's seeds, with the convergent
    /// case's acceptance
    #[serde(default)]
    ours: Vec<Experiment>,
    table_3_1: Table31,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Experiment {
    /// the plan's config (its stem)
    config: String,
    /// its name in chapter3.md and runs.json
    name: String,
    /// a balancing task: its line says whether it balances the full rollout
    #[serde(default)]
    balances: bool,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Table31 {
    sac: Thesis31,
    adhdp: Thesis31,
    /// ours, with no thesis column beside it
    #[serde(default)]
    ppo: Option<Ours31>,
}

/// A column of ours in Table 3.1, not in the thesis.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Ours31 {
    config: String,
}

/// A column of the thesis's Table 3.1, and the config whose run stands beside it.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Thesis31 {
    config: String,
    sharpness: f64,
    /// none: the thesis found no basin
    basin_area: Option<f64>,
    log_kappa: f64,
}

impl Tables {
    fn experiments(&self) -> impl Iterator<Item = &Experiment> {
        [&self.convergent, &self.divergent]
            .into_iter()
            .chain(&self.others)
            .chain(&self.ours)
    }
}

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
    // the full plan declares the tables of both
    let t: Tables = chapter::data(FULL.plan);
    let rows = results
        .iter()
        .map(|r| row(out, r, &t))
        .collect::<Result<Vec<RunRow>>>()?;
    let seeds = rows
        .iter()
        .filter(|r| r.experiment == t.convergent.name)
        .count() as u64;
    let md = report_md(&rows, seeds, quick, &t);
    run::write_atomic(
        &out.join("runs.json"),
        serde_json::to_string_pretty(&rows)?.as_bytes(),
    )?;
    run::write_atomic(&out.join("chapter3.md"), md.as_bytes())?;
    let (tj, tmd) = table_3_1(&rows, &t);
    chapter::write_report(out, "table_3_1", &tj, &tmd)?;
    println!("{tmd}\n{md}");
    // seed 0 of each configuration: the runs with the temporal landscapes
    let first: Vec<&RunResult> = results.iter().filter(|r| r.seed == 0).collect();
    chapter::report(out, &first)
}

/// The chapter's row of one finished run of the plan.
fn row(out: &Path, r: &RunResult, t: &Tables) -> Result<RunRow> {
    let summary = chapter::summary(out, r)?;
    let experiment = t
        .experiments()
        .find(|e| e.config == r.config)
        .with_context(|| format!("{}: config {} has no role in the chapter", r.id, r.config))?
        .name
        .clone();
    let land = r
        .landscapes
        .iter()
        .find(|l| l.name == t.landscape)
        .with_context(|| format!("{}: no landscape {}", r.id, t.landscape))?;
    // the critic's other landscapes: the temporal snapshots
    let critic = format!("{}-", run::NetKind::Critic.as_str());
    let temporal = r
        .landscapes
        .iter()
        .filter(|l| l.name.starts_with(&critic) && l.name != t.landscape)
        .map(|l| l.name.clone())
        .collect();
    // the full rollout, with (spacecraft) the attitude and rate bounds at its end
    let full = summary.outcome != eval::perf::Outcome::Failed
        && summary.rollout_steps as usize == summary.horizon;
    let stabilised = match (summary.final_error_deg, summary.final_rate) {
        (Some(e), Some(w)) => Some(full && e < t.max_error_deg && w < t.max_rate),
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

fn report_md(rows: &[RunRow], seeds: u64, quick: bool, t: &Tables) -> String {
    let (max_error_deg, max_rate) = (t.max_error_deg, t.max_rate);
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
        .filter(|r| r.experiment == t.convergent.name)
        .collect();
    let ok = conv.iter().filter(|r| r.stabilised == Some(true)).count();
    let present = conv.len();
    let _ = writeln!(
        s,
        "## Convergent SAC on the chapter-3 spacecraft\n\n{ok} of {present} seeds run ({seeds} asked for) stabilise \
         (error angle 2·acos|q₀| < {max_error_deg}° and ‖ω‖ < {max_rate} rad/s at the end of the \
         deterministic {}-step rollout; acceptance: at least 4 of 5).\n",
        conv.first().map(|r| r.rollout_steps).unwrap_or(500)
    );
    stabilisation_table(&mut s, &conv);
    let div: Vec<&RunRow> = rows
        .iter()
        .filter(|r| r.experiment == t.divergent.name)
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
    for e in &t.others {
        let name = &e.name;
        if let Some(r) = rows.iter().find(|r| &r.experiment == name) {
            let _ = writeln!(
                s,
                "\n## {name}\n\nstatus {}, outcome {}, rollout {} steps, return {:.2}, J̃_H {:.4}{}",
                r.summary.status,
                r.summary.outcome,
                r.rollout_steps,
                r.rollout_return,
                r.summary.j_tilde_h,
                if e.balances {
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
    for e in &t.ours {
        let runs: Vec<&RunRow> = rows.iter().filter(|r| r.experiment == e.name).collect();
        let ok = runs.iter().filter(|r| r.stabilised == Some(true)).count();
        let _ = writeln!(
            s,
            "\n## {} (ours, not the thesis's)\n\n{ok} of {} seeds stabilise, by the convergent SAC's \
             bounds.\n",
            e.name,
            runs.len()
        );
        stabilisation_table(&mut s, &runs);
    }
    s
}

/// One line per run: its control outcome against the chapter's bounds.
fn stabilisation_table(s: &mut String, runs: &[&RunRow]) {
    let _ = writeln!(s, "| seed | status | error angle [°] | ‖ω‖ [rad/s] | rollout return | J̃_H | stabilised | train steps/s |");
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|");
    for r in runs {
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
}

/// Table 3.1: the final landscapes of convergent SAC (seed 0) and ADHDP, the thesis's beside.
fn table_3_1(rows: &[RunRow], t: &Tables) -> (serde_json::Value, String) {
    let (ts, ta) = (&t.table_3_1.sac, &t.table_3_1.adhdp);
    // the run of a column's config: its first seed
    let of = |c: &str| {
        let name = &t.experiments().find(|e| e.config == c)?.name;
        rows.iter().find(|r| &r.experiment == name && r.seed == 0)
    };
    let (sac, adhdp) = (of(&ts.config), of(&ta.config));
    // ours beside, when the plan declares it (PPO's critic is its value function)
    let ppo = t.table_3_1.ppo.as_ref().map(|p| of(&p.config));
    let ours = |r: &RunRow| {
        serde_json::json!({
                "sharpness": r.indices.sharpness,
                "basin_area_total": r.indices.basin_area_total,
                "basin_area_component": r.indices.basin_area_component,
                "basin_closed": r.indices.basin_closed,
                "log_kappa": r.indices.log_kappa,
                "hessian_eigenvalues": r.indices.hessian_eigenvalues,
                "grid_relative": r.indices_grid_relative,
                "j_tilde_h": r.summary.j_tilde_h,
                "explained_variance": r.explained_variance,
        })
    };
    let entry = |r: Option<&RunRow>, thesis: &Thesis31| {
        serde_json::json!({
            "ours": r.map(ours),
            "thesis": {"sharpness": thesis.sharpness, "basin_area": thesis.basin_area, "log_kappa": thesis.log_kappa},
        })
    };
    let mut json = serde_json::json!({
        "sac": entry(sac, ts),
        "adhdp": entry(adhdp, ta),
        "epsilon": 0.1, "rho": 0.25,
    });
    if let Some(p) = ppo {
        json["ppo"] = serde_json::json!({"ours": p.map(ours), "thesis": null});
    }
    let mut s = String::from(
        "# Table 3.1: critic match loss landscape, SAC against ADHDP (chapter-3 spacecraft)\n\n\
         Plane units (the thesis's), ε = 0.1, ρ = 0.25; grid-relative in parentheses. \
         SAC: seed 0.",
    );
    s.push_str(match ppo {
        Some(_) => " PPO: seed 0, ours (not in the thesis); its critic is the value function V(s), \
         matched to its rollout's returns.\n\n\
         | metric | SAC (ours) | SAC (thesis) | ADHDP (ours) | ADHDP (thesis) | PPO (ours) |\n|---|---|---|---|---|---|\n",
        None => "\n\n\
         | metric | SAC (ours) | SAC (thesis) | ADHDP (ours) | ADHDP (thesis) |\n|---|---|---|---|---|\n",
    });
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
    let thesis_basin = |t: &Thesis31| {
        t.basin_area
            .map_or("Non-existent".into(), |a| format!("{a}"))
    };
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
            format!("{}", ts.sharpness),
            format!("{}", ta.sharpness),
        ),
        (
            "Basin A_ρ (component)",
            Box::new(basin),
            thesis_basin(ts),
            thesis_basin(ta),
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
            format!("{}", ts.log_kappa),
            format!("{}", ta.log_kappa),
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
        let _ = write!(
            s,
            "| {name} | {} | {ts} | {} | {ta} |",
            cell(sac, g),
            cell(adhdp, g)
        );
        match ppo {
            Some(p) => {
                let _ = writeln!(s, " {} |", cell(p, g));
            }
            None => s.push('\n'),
        }
    }
    (json, s)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The tables' declaration reads, and gives every config of both plans (full and quick) a
    /// role, in the plans' order.
    #[test]
    fn the_plan_declares_a_role_for_each_of_its_configs() {
        let t: Tables = chapter::data(FULL.plan);
        for b in [&FULL, &QUICK] {
            let plan = crate::plan::Plan::parse(Path::new("plans/chapter3.toml"), b.plan).unwrap();
            assert!(plan.landscape_names().contains(&t.landscape));
            let stems: Vec<&str> = plan.configs.iter().map(|c| c.stem.as_str()).collect();
            assert_eq!(
                t.experiments()
                    .map(|e| e.config.as_str())
                    .collect::<Vec<_>>(),
                stems
            );
        }
        assert!(
            stems_have(&t, &t.table_3_1.sac.config) && stems_have(&t, &t.table_3_1.adhdp.config)
        );
        assert!(t.table_3_1.ppo.iter().all(|p| stems_have(&t, &p.config)));
    }

    fn stems_have(t: &Tables, c: &str) -> bool {
        t.experiments().any(|e| e.config == c)
    }
}
