//! The sweep page's data (`outputs::sweep::SweepPage`) from a sweep's results: a row per run
//! with its setting, outcome and values (J̃_H, the views' statistics, every landscape's
//! indices), the ROC curves of each index for failure, and `stats.md`'s tables.

use crate::plan::Plan;
use crate::results::RunResult;
use crate::statistics::{self, INDICES, MIN_GROUP};
use eval::perf::Outcome;
use outputs::sweep::{Curve, Roc, Row, Strip, SweepPage};
use std::collections::BTreeMap;

/// The outcomes a run can have on the page, in the order the bars stack, with their colours.
const OUTCOMES: [(&str, &str); 5] = [
    ("succeeded", "#2ca02c"),
    ("failed", "#d62728"),
    ("not settled", "#ff7f0e"),
    ("error", "#7f7f7f"),
    ("no outcome", "#9467bd"),
];

/// What became of a run, in the words of `stats.md`'s per-setting table.
pub(crate) fn outcome(r: &RunResult) -> &'static str {
    match (&r.error, r.outcome) {
        (Some(_), _) => "error",
        (None, Some(o)) if o.is_success() => "succeeded",
        (None, Some(Outcome::Failed)) => "failed",
        (None, Some(_)) => "not settled",
        (None, None) => "no outcome",
    }
}

/// The values a run's row holds: the metrics the settings are compared on (J̃_H, the views'),
/// then each landscape's indices, as "landscape index".
fn values(plan: &Plan) -> Vec<(String, String, statistics::Metric)> {
    let mut v = vec![];
    let mut keys = vec!["j_tilde_h"];
    if plan.views() {
        keys.extend(["td_std", "td_max_abs", "final_episode_saturation"]);
    }
    let group = match plan.views() {
        true => "the evaluation and the views",
        false => "the evaluation",
    };
    for key in keys {
        let (name, get) = statistics::metric(key, None);
        v.push((group.to_string(), name, get));
    }
    for l in plan.landscape_names() {
        for ix in INDICES {
            let name = format!("{l} {ix}");
            let l = l.clone();
            v.push((
                format!("landscape `{l}`"),
                name,
                Box::new(move |r: &RunResult| statistics::index(r, &l, ix)),
            ));
        }
    }
    v
}

/// The ROC of `ix` for failure on each landscape where the failed and the successful runs
/// each number [`MIN_GROUP`] (as `stats.md` gives an AUC), its AUC in the curve's name.
pub(crate) fn roc_curves(results: &[RunResult], landscapes: &[String], ix: &str) -> Vec<Curve> {
    landscapes
        .iter()
        .filter_map(|l| {
            let group = |want: bool| -> Vec<f64> {
                results
                    .iter()
                    .filter(|r| statistics::success(r) == want)
                    .filter_map(|r| statistics::index(r, l, ix))
                    .collect()
            };
            let (fail, succ) = (group(false), group(true));
            (fail.len() >= MIN_GROUP && succ.len() >= MIN_GROUP).then(|| Curve {
                name: format!(
                    "{l} (AUC {:.2})",
                    stats::auc(&fail, &succ).unwrap_or(f64::NAN)
                ),
                points: statistics::roc(&fail, &succ),
            })
        })
        .collect()
}

/// The page of the sweep in `dir` (named so in its title): `links` are the runs' own pages
/// by id, relative to the page (a run without one has its reason in `notes`), `others` the
/// sweep's other pages.
pub(crate) fn page(
    dir: &std::path::Path,
    plan: &Plan,
    results: &[RunResult],
    links: &BTreeMap<String, String>,
    notes: &BTreeMap<String, String>,
    others: Vec<(String, String)>,
) -> SweepPage {
    let sets = statistics::settings(results);
    let setting_of = |r: &RunResult| -> String {
        sets.iter()
            .find(|(_, rs)| rs.iter().any(|x| x.id == r.id))
            .map(|(k, _)| k.clone())
            .unwrap_or_default()
    };
    let values = values(plan);
    let rows = results
        .iter()
        .map(|r| Row {
            id: r.id.clone(),
            setting: setting_of(r),
            outcome: outcome(r).into(),
            values: values
                .iter()
                .filter_map(|(_, name, get)| {
                    Some((name.clone(), get(r).filter(|v| v.is_finite())?))
                })
                .collect(),
            link: links.get(&r.id).cloned(),
            note: match (&r.error, notes.get(&r.id)) {
                (Some(e), _) => format!("error: {e}"),
                (None, Some(n)) => n.clone(),
                (None, None) => String::new(),
            },
        })
        .collect();
    let strips = values
        .iter()
        .map(|(group, name, _)| {
            let (title, axis) = match name.rsplit_once(' ') {
                Some((l, ix)) if INDICES.contains(&ix) => (format!("{ix} at {l}"), ix.to_string()),
                _ => (name.clone(), name.clone()),
            };
            Strip {
                title,
                value: name.clone(),
                axis,
                group: group.clone(),
            }
        })
        .collect();
    let landscapes = plan.landscape_names();
    let rocs = match landscapes.is_empty() {
        true => vec![],
        false => INDICES
            .iter()
            .map(|ix| Roc {
                title: format!("{ix} (larger = failing)"),
                curves: roc_curves(results, &landscapes, ix),
                note: format!(
                    "{ix}: no ROC, fewer than {MIN_GROUP} failed or {MIN_GROUP} successful runs have it (stats.md gives no AUC either)"
                ),
            })
            .collect(),
    };
    let ok = results.iter().filter(|r| r.error.is_none()).count();
    SweepPage {
        title: format!(
            "rlscape sweep: {}",
            dir.file_name()
                .map_or_else(|| dir.display().to_string(), |n| n.to_string_lossy().into())
        ),
        summary: format!(
            "{} runs of {} settings in {} ({ok} trained and analysed, {} errors).",
            results.len(),
            sets.len(),
            dir.display(),
            results.len() - ok
        ),
        plan: plan.text.clone(),
        settings: sets.iter().map(|(k, _)| k.clone()).collect(),
        outcomes: OUTCOMES
            .iter()
            .map(|(o, c)| (o.to_string(), c.to_string()))
            .collect(),
        rows,
        strips,
        rocs,
        tables: outputs::sweep::blocks(&statistics::markdown(plan, results)),
        links: others,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    /// An index set with only its sharpness defined.
    fn indices(sharpness: Option<f64>) -> serde_json::Value {
        serde_json::json!({
            "sharpness": sharpness, "epsilon": 0.1, "basin_area_total": null,
            "basin_area_component": null, "basin_closed": null, "reference_is_local_min": false,
            "rho": 0.25, "log_kappa": null, "hessian_eigenvalues": [], "fit_radius": 3.0, "iqr": 1.0,
        })
    }

    /// A run of config `c`, seed `s`, outcome `o` (or an error), with the final critic
    /// landscape's sharpness `sharp`.
    fn run(c: &str, s: u64, o: Option<&str>, sharp: Option<f64>) -> RunResult {
        serde_json::from_value(serde_json::json!({
            "id": format!("{c}.seed{s}"), "config": c, "levels": [], "seed": s,
            "status": if o.is_some() { "complete" } else { "error" },
            "outcome": o, "j_tilde_h": o.map(|_| 0.1 * s as f64), "episodes": 1,
            "steps": 1, "diverged_at_step": null, "error": if o.is_none() { Some("boom") } else { None },
            "wall_seconds": 0.0,
            "landscapes": [{ "name": "critic-final-pca", "indices": indices(sharp),
                             "indices_grid_relative": indices(sharp), "nonfinite_fraction": 0.0,
                             "explained_variance": [] }],
        }))
        .unwrap()
    }

    fn plan() -> Plan {
        let text = "configs = [\"a.toml\", \"b.toml\"]\nseeds = { start = 0, end = 12 }\n[[landscapes]]\nnet = \"critic\"\n";
        Plan::parse(Path::new("plans/p.toml"), text).unwrap()
    }

    /// 12 runs of a: 6 stabilised (sharpness 0..5), 5 failed (sharpness 3..7, so the ROC is
    /// neither perfect nor chance, with a tie at 3 and 4), one not settled; 4 of b: 2 failed,
    /// one an error, one balanced.
    fn results() -> Vec<RunResult> {
        let mut r = vec![];
        for s in 0..6 {
            r.push(run("a", s, Some("stabilised"), Some(s as f64)));
        }
        for s in 6..11 {
            r.push(run("a", s, Some("failed"), Some(s as f64 - 3.0)));
        }
        r.push(run("a", 11, Some("not-settled"), None));
        r.push(run("b", 0, Some("failed"), Some(9.0)));
        r.push(run("b", 1, Some("failed"), Some(8.0)));
        r.push(run("b", 2, None, None));
        r.push(run("b", 3, Some("balanced"), Some(1.0)));
        r
    }

    fn page_of(results: &[RunResult]) -> SweepPage {
        let links = results
            .iter()
            .filter(|r| r.error.is_none())
            .map(|r| (r.id.clone(), format!("runs/{}.html", r.id)))
            .collect();
        page(
            Path::new("/s"),
            &plan(),
            results,
            &links,
            &BTreeMap::new(),
            vec![],
        )
    }

    /// The page's outcome counts per setting against `stats.md`'s per-setting table (runs,
    /// succeeded, failed, not settled, errors), cell by cell.
    #[test]
    fn outcome_counts_per_setting_are_stats_md_s() {
        let rs = results();
        let p = page_of(&rs);
        let md = statistics::markdown(&plan(), &rs);
        assert_eq!(p.settings, ["a", "b"]);
        for s in &p.settings {
            let line = md
                .lines()
                .find(|l| l.starts_with(&format!("| {s} | ")))
                .unwrap_or_else(|| panic!("no row for {s}:\n{md}"));
            let cells: Vec<&str> = line.split(" | ").collect();
            let count = |o: &str| {
                p.rows
                    .iter()
                    .filter(|r| r.setting == *s && (o.is_empty() || r.outcome == o))
                    .count()
                    .to_string()
            };
            let mine = [
                count(""),
                count("succeeded"),
                count("failed"),
                count("not settled"),
                count("error"),
            ];
            assert_eq!(cells[1..6], mine, "{line}");
        }
        // every outcome a row has is one the page draws
        let known: Vec<&str> = p.outcomes.iter().map(|(o, _)| o.as_str()).collect();
        assert!(p.rows.iter().all(|r| known.contains(&r.outcome.as_str())));
        // the runs that have a page link to it; the error says why it has none
        let b2 = p.rows.iter().find(|r| r.id == "b.seed2").unwrap();
        assert_eq!(
            (b2.link.as_deref(), b2.note.as_str()),
            (None, "error: boom")
        );
        assert_eq!(p.rows[0].link.as_deref(), Some("runs/a.seed0.html"));
    }

    /// The ROC runs from (0, 0) to (1, 1), its area (trapezoids, so a tie counts a half) is
    /// the AUC `stats.md` gives, and the curve's name says it.
    #[test]
    fn the_roc_ends_at_the_corners_and_its_area_is_the_auc() {
        let rs = results();
        let p = page_of(&rs);
        let roc = p
            .rocs
            .iter()
            .find(|r| r.title.starts_with("sharpness"))
            .unwrap();
        assert_eq!(roc.curves.len(), 1, "{}", roc.note);
        let c = &roc.curves[0];
        assert_eq!(c.points.first(), Some(&(0.0, 0.0)));
        assert_eq!(c.points.last(), Some(&(1.0, 1.0)));
        let area: f64 = c
            .points
            .windows(2)
            .map(|w| (w[1].0 - w[0].0) * (w[1].1 + w[0].1) / 2.0)
            .sum();
        let group = |ok: bool| -> Vec<f64> {
            rs.iter()
                .filter(|r| statistics::success(r) == ok)
                .filter_map(|r| statistics::index(r, "critic-final-pca", "sharpness"))
                .collect()
        };
        let auc = stats::auc(&group(false), &group(true)).unwrap();
        assert!((area - auc).abs() < 1e-12, "area {area}, AUC {auc}");
        assert!(auc > 0.5 && auc < 1.0, "{auc}");
        assert_eq!(c.name, format!("critic-final-pca (AUC {auc:.2})"));
        // stats.md's "Does landscape geometry predict failure?" row gives the same AUC
        let md = statistics::markdown(&plan(), &rs);
        let row = md
            .lines()
            .find(|l| l.starts_with("| critic-final-pca | sharpness |"))
            .unwrap();
        assert!(row.contains(&format!("| {auc:.4} [")), "{row}: {auc}");
        // an index no run has: no curve, and the panel says why
        let none = p
            .rocs
            .iter()
            .find(|r| r.title.starts_with("log_kappa"))
            .unwrap();
        assert!(none.curves.is_empty() && none.note.contains("fewer than 5"));
    }

    /// Each strip's values are the runs' own, keyed as the strip names them.
    #[test]
    fn every_strip_names_values_the_rows_hold() {
        let rs = results();
        let p = page_of(&rs);
        let sharp = p
            .strips
            .iter()
            .find(|s| s.title == "sharpness at critic-final-pca")
            .unwrap();
        let a3 = p.rows.iter().find(|r| r.id == "a.seed3").unwrap();
        assert_eq!(a3.values.get(&sharp.value), Some(&3.0));
        assert_eq!(a3.values.get("J̃_H"), Some(&(0.1 * 3.0)));
        assert!(p.strips.iter().any(|s| s.value == "J̃_H"));
    }
}
