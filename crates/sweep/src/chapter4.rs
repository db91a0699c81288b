//! `rlscape reproduce chapter4`: the four ADHDP variants of thesis §4.3 on the chapter-4
//! spacecraft, each over N seeds, with the four views (critic and actor landscapes, time–TD–actor,
//! state–TD) and saturation; `variants.json` / `variants.md` compare them, and the plan's
//! declared claims (`claims.md`, written by the sweep's merge) check the thesis's against them. The runs are the built-in plan
//! `plans/chapter4.toml` run by the sweep engine (so `DIR` is a sweep: `sweep.csv`, `stats.md`,
//! `runs/ch4-adhdp-V.seedK/`); this module keeps only the chapter's own tables.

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
    chapter: "chapter4",
    plan: embedded::CHAPTER4_PLAN,
    flags: &[],
    configs: embedded::CHAPTER4_CONFIGS,
};

/// variants.md's declaration in `plans/chapter4.toml`.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Table {
    /// the landscapes of the critic and actor indices
    critic: String,
    actor: String,
    /// the columns, in order
    variants: Vec<Variant>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Variant {
    /// the plan's config (its stem)
    config: String,
    /// its short name in variants.json
    name: String,
    label: String,
}

#[derive(Serialize, Clone)]
struct Row {
    variant: String,
    seed: u64,
    summary: Summary,
    critic: Indices,
    critic_grid_relative: Indices,
    actor: Indices,
    actor_grid_relative: Indices,
    actor_pc1_share: Option<f64>,
    td_mean_abs: f64,
    td_last_episode_mean_abs: f64,
    td_max_abs: f64,
    td_std: f64,
    /// the cost divisor of eq. 4.8: TD × this is in the original cost's units
    cost_divisor: f64,
    final_episode_saturation: f64,
}

/// `seeds`: 0..N per variant (default: the plan's 5).
pub fn chapter4(out: &Path, seeds: Option<u64>, mode: &Mode) -> Result<()> {
    let Some(results) = chapter::run(&BUILTIN, out, seeds, mode)? else {
        return Ok(());
    };
    chapter::no_errors(&results)?;
    let table: Table = chapter::data(BUILTIN.plan);
    let rows = results
        .iter()
        .map(|r| row(out, r, &table))
        .collect::<Result<Vec<Row>>>()?;
    let seeds = rows.iter().map(|r| r.seed + 1).max().unwrap_or(0);
    let md = variants_md(&rows, seeds, &table);
    chapter::write_report(out, "variants", &rows, &md)?;
    // the claims are the plan's, decided by the sweep's merge
    let claims = std::fs::read_to_string(out.join("claims.md")).context("claims.md")?;
    println!("{md}\n{claims}");
    // the first seed of each variant, side by side
    let first: Vec<&RunResult> = results.iter().filter(|r| r.seed == 0).collect();
    chapter::report(out, &first)
}

/// The chapter's row of one finished run of the plan.
fn row(out: &Path, r: &RunResult, table: &Table) -> Result<Row> {
    let variant = table
        .variants
        .iter()
        .find(|v| v.config == r.config)
        .with_context(|| format!("{}: config {} is no variant of the table", r.id, r.config))?
        .name
        .clone();
    let summary: Summary = chapter::summary(out, r)?;
    let land = |name: &str| {
        r.landscapes
            .iter()
            .find(|l| l.name == name)
            .with_context(|| format!("{}: no landscape {name}", r.id))
    };
    let (critic, actor) = (land(&table.critic)?, land(&table.actor)?);
    let v = r
        .views
        .as_ref()
        .with_context(|| format!("{}: no views", r.id))?;
    Ok(Row {
        variant,
        seed: r.seed,
        summary,
        critic: critic.indices.clone(),
        critic_grid_relative: critic.indices_grid_relative.clone(),
        actor: actor.indices.clone(),
        actor_grid_relative: actor.indices_grid_relative.clone(),
        actor_pc1_share: v.actor_pc1_share,
        td_mean_abs: v.td_mean_abs,
        td_last_episode_mean_abs: v.td_last_episode_mean_abs,
        td_max_abs: v.td_max_abs,
        td_std: v.td_std,
        cost_divisor: v.cost_divisor,
        final_episode_saturation: v.final_episode_saturation,
    })
}

/// Median over seeds of `f` for one variant.
fn med(rows: &[Row], variant: &str, f: impl Fn(&Row) -> Option<f64>) -> f64 {
    chapter::median(rows.iter().filter(|r| r.variant == variant).filter_map(f)).unwrap_or(f64::NAN)
}

fn variants_md(rows: &[Row], seeds: u64, table: &Table) -> String {
    let mut s = format!(
        "# Chapter 4: the four ADHDP variants\n\nMedians over seeds 0–{} (final-policy PCA landscapes, 51×51; grid-relative indices in \
         parentheses). TD in the units the critic trained on (variants 3–4 divide the cost by 10).\n\n",
        seeds - 1
    );
    s.push_str("| | ");
    for v in &table.variants {
        let _ = write!(s, "{} | ", v.label);
    }
    s.push_str("\n|---|---|---|---|---|\n");
    let mut line = |label: &str, f: &dyn Fn(&str) -> String| {
        let _ = write!(s, "| {label} | ");
        for v in &table.variants {
            let _ = write!(s, "{} | ", f(&v.name));
        }
        s.push('\n');
    };
    let f6 = |v: f64| fmt_opt(v.is_finite().then_some(v));
    line("outcomes", &|v| {
        let mut outs: Vec<String> = rows
            .iter()
            .filter(|r| r.variant == v)
            .map(|r| r.summary.outcome.to_string())
            .collect();
        outs.sort();
        outs.dedup_by(|a, b| a == b);
        outs.join(", ")
    });
    line("J̃_H", &|v| {
        f6(med(rows, v, |r| Some(r.summary.j_tilde_h)))
    });
    line("final episode steps", &|v| {
        format!(
            "{:.0}",
            med(rows, v, |r| Some(r.summary.final_episode_steps as f64))
        )
    });
    type Get = fn(&Row) -> &Indices;
    type Index = fn(&Indices) -> Option<f64>;
    let nets: [(&str, Get, Get); 2] = [
        ("critic", |r| &r.critic, |r| &r.critic_grid_relative),
        ("actor", |r| &r.actor, |r| &r.actor_grid_relative),
    ];
    let indices: [(&str, Index); 3] = [
        ("sharpness", |i| i.sharpness),
        ("basin area", |i| i.basin_area_total),
        ("log κ", |i| i.log_kappa),
    ];
    for (net, plane, rel) in nets {
        for (name, get) in indices {
            line(&format!("{net} {name}"), &|v| {
                let (a, b) = (
                    med(rows, v, |r| get(plane(r))),
                    med(rows, v, |r| get(rel(r))),
                );
                format!("{} ({})", f6(a), f6(b))
            });
        }
    }
    line("actor PC1 share (trace)", &|v| {
        f6(med(rows, v, |r| r.actor_pc1_share))
    });
    line("TD: mean abs / last-episode mean abs / max abs", &|v| {
        format!(
            "{} / {} / {}",
            f6(med(rows, v, |r| Some(r.td_mean_abs))),
            f6(med(rows, v, |r| Some(r.td_last_episode_mean_abs))),
            f6(med(rows, v, |r| Some(r.td_max_abs)))
        )
    });
    line("final-episode saturation", &|v| {
        f6(med(rows, v, |r| Some(r.final_episode_saturation)))
    });
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// variants.md's declaration reads, and names the plan's own configs and landscapes.
    #[test]
    fn the_plan_declares_its_variants_over_its_own_configs() {
        let t: Table = chapter::data(BUILTIN.plan);
        let plan =
            crate::plan::Plan::parse(Path::new("plans/chapter4.toml"), BUILTIN.plan).unwrap();
        let names = plan.landscape_names();
        assert!(names.contains(&t.critic) && names.contains(&t.actor));
        let stems: Vec<&str> = plan.configs.iter().map(|c| c.stem.as_str()).collect();
        assert_eq!(
            t.variants
                .iter()
                .map(|v| v.config.as_str())
                .collect::<Vec<_>>(),
            stems
        );
    }
}
