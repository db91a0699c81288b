//! `DIR/figures/` of a sweep: what stats.md tabulates, drawn (each index against J̃_H, the ROC
//! curves, each index over training, the critic's weight norm by the thesis's cases).

use super::{cases_of, index, setting, success, training_order, INDICES, MIN_GROUP};
use crate::plan::Plan;
use crate::results::RunResult;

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
        let series: Vec<figures::Series> = crate::page::roc_curves(results, &landscapes, ix)
            .into_iter()
            .map(|c| figures::Series {
                name: c.name,
                points: c.points,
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
