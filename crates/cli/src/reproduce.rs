//! `rlscape reproduce chapter2`: both chapter-2 runs, their landscapes (final policy with PCA,
//! random and filter-normalised directions; the mid-training temporal snapshot), every figure,
//! and Table 2.1 with the thesis's values beside ours. With `--seeds N`, also N seeds per plant
//! with outcome counts and index medians.

use crate::train::{load_config, train_and_report, Summary};
use crate::{build_landscape, fmt_opt, usage, write_landscape};
use anyhow::Result;
use landscape::{DirectionKind, Indices, Options, Reference};
use rayon::prelude::*;
use serde::Serialize;
use std::fmt::Write as _;
use std::path::Path;

pub const CH2_CARTPOLE: &str = include_str!("../../../configs/ch2-adhdp-cartpole.toml");
pub const CH2_SPACECRAFT: &str = include_str!("../../../configs/ch2-adhdp-spacecraft.toml");

struct Experiment {
    name: &'static str,
    config: &'static str,
    /// chapter 2 is a contrast and needs the convergent case: take the first seed from the
    /// config's that succeeds (at most 10 tries), as the thesis selects representative runs —
    /// the tried seeds are kept and reported, and `--seeds` gives the rates
    first_success: bool,
    /// the thesis's mid-training snapshot (§2.4.5)
    mid_episode: u64,
    thesis: ThesisRow,
}

/// Table 2.1 of the thesis.
#[derive(Clone, Serialize)]
struct ThesisRow {
    control: &'static str,
    shape: &'static str,
    /// PC1, PC2 explained variance of the critic trajectory (§2.4.1, §2.4.2)
    explained_variance: [f64; 2],
    sharpness: f64,
    basin_area: f64,
    log_kappa: f64,
    j_tilde_h: f64,
}

const EXPERIMENTS: [Experiment; 2] = [
    Experiment {
        name: "cartpole",
        config: CH2_CARTPOLE,
        first_success: true,
        mid_episode: 50,
        thesis: ThesisRow {
            control: "stable",
            shape: "sloped",
            explained_variance: [0.699, 0.257],
            sharpness: 0.341747,
            basin_area: 4.196473,
            log_kappa: 1.445154,
            j_tilde_h: 0.001029,
        },
    },
    Experiment {
        name: "spacecraft",
        config: CH2_SPACECRAFT,
        first_success: false,
        mid_episode: 150,
        thesis: ThesisRow {
            control: "unstable",
            shape: "non-convex",
            explained_variance: [0.817, 0.084],
            sharpness: 0.267753,
            basin_area: 20.596623,
            log_kappa: 2.651535,
            j_tilde_h: 0.148814,
        },
    },
];

#[derive(Serialize)]
struct Row {
    /// seeds trained before this one that did not succeed (kept under `tried/`)
    unsuccessful_seeds: Vec<u64>,
    summary: Summary,
    explained_variance: Vec<f64>,
    indices: Indices,
    indices_grid_relative: Indices,
    nonfinite_fraction: f64,
    thesis: ThesisRow,
}

pub fn chapter2(out: &Path, seeds: u64) -> Result<()> {
    if out.exists() && std::fs::read_dir(out)?.next().is_some() {
        return Err(usage(format!(
            "{}: is not empty; choose a new --out directory",
            out.display()
        )));
    }
    // Fig. 2.5: the PD reference the spacecraft runs are judged against
    crate::simulate("pd-baseline", &out.join("pd-baseline"), 100.0)?;
    let mut rows = Vec::new();
    for e in &EXPERIMENTS {
        eprintln!("== {}: training", e.name);
        let mut cfg = load_config(e.config, None, &[])
            .map_err(|err| anyhow::anyhow!("built-in {} config: {err}", e.name))?;
        let dir = out.join(e.name);
        let run_dir = dir.join("run");
        let mut unsuccessful = vec![];
        let summary = loop {
            let s = train_and_report(&cfg, &run_dir, true, true)?;
            if !e.first_success
                || s.outcome == "balanced"
                || s.outcome == "stabilised"
                || unsuccessful.len() == 9
            {
                break s;
            }
            eprintln!("   seed {}: {}, trying the next seed", cfg.seed, s.outcome);
            std::fs::create_dir_all(dir.join("tried"))?;
            std::fs::rename(
                &run_dir,
                dir.join("tried").join(format!("seed-{}", cfg.seed)),
            )?;
            unsuccessful.push(cfg.seed);
            cfg.seed += 1;
        };
        eprintln!(
            "   {}: {} after {} episodes, J̃_H = {:.6}",
            e.name, summary.outcome, summary.episodes, summary.j_tilde_h
        );
        let mut main = None;
        let variants = [
            ("landscape-final-pca", DirectionKind::Pca, Reference::Final),
            (
                "landscape-final-random",
                DirectionKind::Random,
                Reference::Final,
            ),
            (
                "landscape-final-filter",
                DirectionKind::Filter,
                Reference::Final,
            ),
            (
                "landscape-mid-pca",
                DirectionKind::Pca,
                Reference::Episode(e.mid_episode),
            ),
        ];
        for (name, directions, reference) in variants {
            let opts = Options {
                directions,
                reference: reference.clone(),
                ..Default::default()
            };
            match build_landscape(&run_dir, &opts, false, true) {
                Ok(l) => {
                    write_landscape(&l, &dir.join(name))?;
                    if main.is_none() {
                        main = Some(l.json);
                    }
                }
                // A run that stopped before the mid point has no such snapshot: say so, go on.
                Err(err) if matches!(reference, Reference::Episode(_)) => {
                    eprintln!("   {name}: skipped ({err:#})");
                }
                Err(err) => return Err(err),
            }
        }
        let l = main.expect("the final PCA landscape was built or we returned");
        rows.push((
            e.name,
            Row {
                unsuccessful_seeds: unsuccessful,
                summary,
                explained_variance: l.explained_variance,
                indices: l.indices,
                indices_grid_relative: l.indices_grid_relative,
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
    run::write_atomic(
        &out.join("table_2_1.json"),
        serde_json::to_string_pretty(&json)?.as_bytes(),
    )?;
    run::write_atomic(&out.join("table_2_1.md"), table_md(&rows).as_bytes())?;
    println!("{}", table_md(&rows));
    if seeds > 0 {
        seed_sweep(out, seeds)?;
    }
    Ok(())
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
            r.thesis.control.into(),
        )
    });
    line("Seed (unsuccessful seeds tried first)", &|r| {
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
    outcome: String,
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

fn median(mut v: Vec<f64>) -> Option<f64> {
    v.retain(|x| x.is_finite());
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    })
}

/// N seeds per plant, two at a time (training is sequential per run; results per seed do not
/// depend on the scheduling).
fn seed_sweep(out: &Path, seeds: u64) -> Result<()> {
    let mut report = serde_json::Map::new();
    let mut md = String::from("# Chapter 2 over seeds\n\n");
    for e in &EXPERIMENTS {
        eprintln!("== {}: {seeds} seeds", e.name);
        let pb = crate::progress_bar(true, seeds, "seeds");
        let results: Vec<Result<SeedResult>> = (0..seeds)
            .into_par_iter()
            .map(|seed| {
                let cfg = load_config(e.config, Some(seed), &[])
                    .map_err(|err| anyhow::anyhow!("{err}"))?;
                let run_dir = out.join("seeds").join(format!("{}-{seed}", e.name));
                let s = train_and_report(&cfg, &run_dir, false, false)?;
                let l = build_landscape(&run_dir, &Options::default(), false, false)?;
                l.write(&run_dir.join("landscape-final-pca"))
                    .map_err(|err| anyhow::anyhow!(err.0))?;
                pb.inc(1);
                let (ix, g) = (&l.json.indices, &l.json.indices_grid_relative);
                Ok(SeedResult {
                    seed,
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
                })
            })
            .collect();
        pb.finish_and_clear();
        let results: Vec<SeedResult> = results.into_iter().collect::<Result<_>>()?;
        let ok = results
            .iter()
            .filter(|r| r.outcome == "balanced" || r.outcome == "stabilised")
            .count();
        let col =
            |f: fn(&SeedResult) -> Option<f64>| median(results.iter().filter_map(f).collect());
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
        for r in &results {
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
        report.insert(e.name.into(), serde_json::json!({ "successes": ok, "seeds": seeds, "medians": medians, "runs": results }));
    }
    run::write_atomic(
        &out.join("seeds.json"),
        serde_json::to_string_pretty(&report)?.as_bytes(),
    )?;
    run::write_atomic(&out.join("seeds.md"), md.as_bytes())?;
    println!("{md}");
    Ok(())
}
