//! `rlscape reproduce chapter3`: the off-policy half of the thesis (§3.2–§3.4). Convergent SAC
//! on the chapter-3 spacecraft over N seeds (the acceptance: attitude error and rate at the end
//! of the deterministic 500-step rollout), the divergent configuration over N seeds classified
//! into the thesis's two divergent cases, ADHDP (chapter-4 sizes) on the same plant, and SAC on
//! the continuous cart-pole; final and temporal critic match loss landscapes (on the global PCA
//! plane), all figures, and Table 3.1 with the thesis's values beside ours.

use crate::train::{load_config, train_and_report, Summary};
use crate::{build_landscape, fmt_opt, usage, write_landscape};
use anyhow::Result;
use landscape::{Indices, Options, Reference};
use rayon::prelude::*;
use serde::Serialize;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

const SAC_SPACECRAFT: &str = include_str!("../../../configs/ch3-sac-spacecraft.toml");
const SAC_DIVERGENT: &str = include_str!("../../../configs/ch3-sac-divergent.toml");
const SAC_CARTPOLE: &str = include_str!("../../../configs/ch3-sac-cartpole.toml");
const ADHDP_SPACECRAFT: &str = include_str!("../../../configs/ch3-adhdp-spacecraft.toml");

/// Acceptance thresholds at the end of the 500-step rollout (issue text): 5° and 0.01 rad/s.
const MAX_ERROR_DEG: f64 = 5.0;
const MAX_RATE: f64 = 0.01;

/// Thesis Table 3.1 (sharpness, basin area, log κ).
const THESIS_SAC: (f64, Option<f64>, f64) = (0.725596, Some(1252.259644), 3.718889);
const THESIS_ADHDP: (f64, Option<f64>, f64) = (0.108401, None, 10.390625);

#[derive(Clone, Copy, PartialEq, Eq)]
enum Kind {
    Convergent,
    Divergent,
    Adhdp,
    Cartpole,
}

struct Job {
    kind: Kind,
    name: &'static str,
    config: &'static str,
    seed: u64,
    /// --quick: the config's lengths divided by this
    sets: Vec<String>,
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
    rollout_steps: usize,
    stabilised: Option<bool>,
    explained_variance: Vec<f64>,
    indices: Indices,
    indices_grid_relative: Indices,
    /// the temporal snapshots built (labels)
    temporal: Vec<String>,
    /// divergent runs: critic weight norm at the first learning snapshot, mid-run and the end
    critic_norms: Option<[f64; 3]>,
    /// share of consecutive snapshot pairs in the second half whose critic norm grows
    critic_norm_rising_share: Option<f64>,
    classification: Option<String>,
}

/// The thesis's two divergent cases (§3.4.3), decided from the critic's weight norm: it "keeps
/// growing" when the run was marked diverged, or when the norm at the end is at least 1.5× the
/// mid-run norm and rises between at least 80 % of the consecutive snapshots of the second
/// half. Otherwise the critic converged, and the control outcome says the rest.
fn classify(norms: &[f64], diverged: bool, stabilised: bool) -> (String, [f64; 3], f64) {
    let n = norms.len();
    let (first, mid, last) = (norms[0], norms[n / 2], norms[n - 1]);
    let half = &norms[n / 2..];
    let pairs = half.len().saturating_sub(1).max(1);
    let rising = half.windows(2).filter(|w| w[1] > w[0]).count() as f64 / pairs as f64;
    let growing = diverged || (last >= 1.5 * mid && rising >= 0.8);
    let class = if growing {
        "critic parameters diverge"
    } else if !stabilised {
        "critic converges but control fails"
    } else {
        "converges and stabilises"
    };
    (class.into(), [first, mid, last], rising)
}

/// `resume`: keep finished runs; `analyse_only`: also train nothing, reporting what is there.
pub fn chapter3(
    out: &Path,
    seeds: u64,
    quick: bool,
    resume: bool,
    analyse_only: bool,
) -> Result<()> {
    let resume = resume || analyse_only;
    if seeds == 0 {
        return Err(usage(
            "--seeds 0: chapter 3 needs at least one seed (default 5)",
        ));
    }
    if !resume && out.exists() && std::fs::read_dir(out)?.next().is_some() {
        return Err(usage(format!(
            "{}: is not empty; choose a new --out directory, or --resume to keep its finished runs",
            out.display()
        )));
    }
    // --quick: a tenth of every run, for a first look (not the thesis's settings)
    let q = |sets: &[&str]| -> Vec<String> {
        if quick {
            sets.iter().map(|s| s.to_string()).collect()
        } else {
            vec![]
        }
    };
    let mut jobs = vec![];
    for seed in 0..seeds {
        jobs.push(Job {
            kind: Kind::Convergent,
            name: "sac-spacecraft",
            config: SAC_SPACECRAFT,
            seed,
            sets: q(&[
                "sac.total_steps=20000",
                "sac.snapshot_every=1000",
                "sac.reference_steps=[2000, 5000, 10000, 20000]",
            ]),
        });
        jobs.push(Job {
            kind: Kind::Divergent,
            name: "sac-divergent",
            config: SAC_DIVERGENT,
            seed,
            sets: q(&[
                "sac.total_steps=2000",
                "sac.snapshot_every=50",
                "sac.reference_steps=[500, 1000]",
            ]),
        });
    }
    jobs.push(Job {
        kind: Kind::Adhdp,
        name: "adhdp-spacecraft",
        config: ADHDP_SPACECRAFT,
        seed: 0,
        sets: q(&["adhdp.episodes=40", "record.reference_episodes=[10, 20]"]),
    });
    jobs.push(Job {
        kind: Kind::Cartpole,
        name: "sac-cartpole",
        config: SAC_CARTPOLE,
        seed: 0,
        sets: q(&[
            "sac.total_steps=5000",
            "sac.snapshot_every=500",
            "sac.reference_steps=[2000, 5000]",
        ]),
    });
    // longest first, so the two cores stay busy to the end
    jobs.sort_by_key(|j| match j.kind {
        Kind::Convergent => 0,
        Kind::Cartpole => 1,
        Kind::Divergent => 2,
        Kind::Adhdp => 3,
    });
    let grid = if quick { 25 } else { 51 };
    let pb = crate::progress_bar(true, jobs.len() as u64, "runs");
    let rows: Vec<Result<Option<RunRow>>> = jobs
        .par_iter()
        .map(|j| {
            let r = one(out, j, grid, resume, analyse_only);
            pb.inc(1);
            r
        })
        .collect();
    pb.finish_and_clear();
    let rows: Vec<RunRow> = rows
        .into_iter()
        .collect::<Result<Vec<Option<RunRow>>>>()?
        .into_iter()
        .flatten()
        .collect();
    if rows.is_empty() {
        return Err(usage(format!(
            "{}: holds no finished chapter-3 run to analyse; run without --analyse-only",
            out.display()
        )));
    }
    run::write_atomic(
        &out.join("runs.json"),
        serde_json::to_string_pretty(&rows)?.as_bytes(),
    )?;
    let md = report_md(&rows, seeds, quick);
    run::write_atomic(&out.join("chapter3.md"), md.as_bytes())?;
    let (tj, tmd) = table_3_1(&rows);
    run::write_atomic(
        &out.join("table_3_1.json"),
        serde_json::to_string_pretty(&tj)?.as_bytes(),
    )?;
    run::write_atomic(&out.join("table_3_1.md"), tmd.as_bytes())?;
    println!("{tmd}\n{md}");
    Ok(())
}

/// Train one job, build its landscapes (final, and the temporal snapshots of the first seed),
/// and measure the rollout.
fn one(
    out: &Path,
    j: &Job,
    grid: usize,
    resume: bool,
    analyse_only: bool,
) -> Result<Option<RunRow>> {
    let cfg = load_config(j.config, Some(j.seed), &j.sets)
        .map_err(|e| anyhow::anyhow!("built-in {} config: {e}", j.name))?;
    let dir = out.join(j.name).join(format!("seed-{}", j.seed));
    let run_dir = dir.join("run");
    let summary = match finished(&run_dir, &cfg) {
        Some(s) if resume => s,
        _ if analyse_only => return Ok(None),
        _ => {
            if resume && run_dir.exists() {
                // an unfinished or different run: train it again from the start
                std::fs::remove_dir_all(&run_dir)?;
            }
            train_and_report(&cfg, &run_dir, true, false)?
        }
    };
    let run = run::Run::open(&run_dir)?;
    let opts = Options {
        grid,
        ..Default::default()
    };
    let l = build_landscape(&run_dir, &opts, false, false)?;
    write_landscape(&l, &dir.join("landscape-final"))?;
    // the actor's view of the same run (SAC: α·log π − min Q frozen at the reference; ADHDP:
    // eq. 4.4)
    let a = build_landscape(&run_dir, &opts, true, false)?;
    write_landscape(&a, &dir.join("actor-landscape-final"))?;
    // temporal snapshots on the global plane (§3.4.3): the first seed of each experiment
    let mut temporal = vec![];
    if j.seed == 0 {
        for label in run.manifest.references.iter().filter(|l| *l != "final") {
            let reference = Reference::parse(label).map_err(|e| anyhow::anyhow!(e.0))?;
            let o = Options {
                reference,
                ..opts.clone()
            };
            let t = build_landscape(&run_dir, &o, false, false)?;
            write_landscape(&t, &dir.join(format!("landscape-{label}")))?;
            temporal.push(label.clone());
        }
    }
    // the deterministic rollout of the final (or last finite) actor
    let plant = run
        .manifest
        .plant_for("the control result")
        .map_err(anyhow::Error::msg)?;
    let policy = landscape::perf::Policy::of(run.analysis());
    let actor = run.actor.row(run.actor.rows - 1);
    let roll = landscape::perf::rollout(plant, policy, actor, plant.max_steps());
    // a kept run trained with --no-figures gets its training figures here
    if !run_dir.join("figures").exists() {
        outputs::plots::training(&run, plant, &roll, &run_dir.join("figures"))
            .map_err(crate::cli_error)?;
    }
    let rollout_return = -roll.costs.iter().sum::<f64>();
    let last = roll.states.last().expect("rollout has the initial state");
    let (err, rate) = match plant {
        plants::Plant::SpacecraftQuat(_) => {
            let e = 2.0 * last[0].abs().min(1.0).acos();
            let w = (last[4] * last[4] + last[5] * last[5] + last[6] * last[6]).sqrt();
            (Some(e.to_degrees()), Some(w))
        }
        _ => (None, None),
    };
    let full = roll.failed_at.is_none() && roll.actions.len() == plant.max_steps();
    let stabilised = match (err, rate) {
        (Some(e), Some(w)) => Some(full && e < MAX_ERROR_DEG && w < MAX_RATE),
        _ => Some(full),
    };
    let (mut classification, mut critic_norms, mut rising) = (None, None, None);
    if j.kind == Kind::Divergent {
        let norms: Vec<f64> = (0..run.critic.rows)
            .map(|k| run.critic.row(k).iter().map(|v| v * v).sum::<f64>().sqrt())
            .collect();
        let diverged = run.manifest.status == run::Status::Diverged;
        let (c, n3, r) = classify(&norms, diverged, stabilised == Some(true));
        classification = Some(c);
        critic_norms = Some(n3);
        rising = Some(r);
    }
    Ok(Some(RunRow {
        experiment: j.name.into(),
        seed: j.seed,
        dir,
        summary,
        final_error_deg: err,
        final_rate: rate,
        rollout_return,
        rollout_steps: roll.actions.len(),
        stabilised,
        explained_variance: l.json.explained_variance,
        indices: l.json.indices,
        indices_grid_relative: l.json.indices_grid_relative,
        temporal,
        critic_norms,
        critic_norm_rising_share: rising,
        classification,
    }))
}

/// The summary of a finished run of exactly this config in `run_dir` (what `--resume` keeps).
fn finished(run_dir: &Path, cfg: &agents::Config) -> Option<Summary> {
    let run = run::Run::open(run_dir).ok()?;
    let done = matches!(
        run.manifest.status,
        run::Status::Complete | run::Status::Diverged
    );
    let same = run.manifest.config == cfg.to_json() && run.manifest.seed == Some(cfg.seed);
    let text = std::fs::read_to_string(run_dir.join("summary.json")).ok()?;
    (done && same).then(|| serde_json::from_str(&text).ok())?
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
        let n = r.critic_norms.unwrap_or([f64::NAN; 3]);
        let _ = writeln!(
            s,
            "| {} | {} | {:.3e} / {:.3e} / {:.3e} | {} | {} | {} | {} |",
            r.seed,
            r.summary.status,
            n[0],
            n[1],
            n[2],
            f(r.critic_norm_rising_share),
            f(r.final_error_deg),
            f(r.final_rate),
            r.classification.as_deref().unwrap_or("-")
        );
    }
    for class in [
        "critic parameters diverge",
        "critic converges but control fails",
    ] {
        match div
            .iter()
            .find(|r| r.classification.as_deref() == Some(class))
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
