//! `rlscape report`'s work, for the binary and the Python package alike: the page of runs side
//! by side, or a sweep's page (`sweep.html`) with each run's own page (`runs/ID.html`).

use crate::error::usage;
use crate::results::RunResult;
use crate::{outputs_error, staged, writable_out};
use anyhow::Result;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Whether `dir` is a sweep's directory (its plan and its results), not a run's.
pub fn is_sweep(dir: &Path) -> bool {
    dir.join("plan.toml").is_file() && dir.join("results").is_dir()
}

/// The offline page of `runs` side by side in `out` (report.html, plotly.min.js, and with `gif`
/// each run's movie as movie-K.gif), `grid` points an axis (51 when none): the runs and the
/// grid are checked before plotly.js is fetched or anything written. One sweep directory
/// instead writes its sweep page (see [`sweep_report`]), into `out` or `SWEEP_DIR/report`.
/// `progress` is told each page's run as it starts, in words. Returns the other files written
/// (the movies, or a sweep's run pages), then the page.
pub fn report(
    runs: &[PathBuf],
    out: Option<&Path>,
    grid: Option<usize>,
    gif: bool,
    progress: &(dyn Fn(&str) + Sync),
) -> Result<(Vec<PathBuf>, PathBuf)> {
    if let Some(s) = runs.iter().find(|r| is_sweep(r)) {
        if runs.len() > 1 {
            return Err(usage(format!(
                "{}: is a sweep directory; give it alone (its page holds every run), or give run directories only (a sweep's are SWEEP_DIR/runs/ID/run)",
                s.display()
            )));
        }
        if gif {
            return Err(usage(format!(
                "--gif: a sweep's run pages carry no movie GIF (it would make the report too large); give {}/runs/ID/run for a run's movie",
                s.display()
            )));
        }
        let out = out.map_or_else(|| s.join("report"), Path::to_path_buf);
        return sweep_report(s, &out, grid, progress);
    }
    let Some(out) = out else {
        return Err(usage(
            "--out: give the directory the page goes in (only a sweep directory has a default, SWEEP_DIR/report)",
        ));
    };
    let grid = grid.unwrap_or(51);
    let runs: Vec<outputs::report::Entry> = runs
        .iter()
        .map(|r| outputs::report::Entry {
            name: r.display().to_string(),
            run: r.clone(),
            built: None,
        })
        .collect();
    outputs::report::check(&runs, grid).map_err(outputs_error)?;
    writable_out(out)?;
    let plotly = outputs::report::plotly().map_err(outputs_error)?;
    let n = runs.len();
    let told = |k: usize, name: &str| progress(&format!("{name} ({} of {n})", k + 1));
    let movies =
        outputs::report::write(&runs, out, grid, &plotly, gif, &told).map_err(outputs_error)?;
    Ok((movies, out.join("report.html")))
}

/// The sweep in `dir` as one offline page in `out`: `sweep.html` (outcomes per setting, each
/// value's distribution per setting and outcome, the ROC curves, `stats.md`'s tables, every
/// point a link to its run's page), `plotly.min.js`, and each run's own page `runs/ID.html`
/// (reading the sweep's landscapes; `grid` points an axis for those it builds, by default that of the
/// plan's final critic landscape). Staged, so an error leaves `out` as it was. Returns the run
/// pages, then the sweep page.
pub fn sweep_report(
    dir: &Path,
    out: &Path,
    grid: Option<usize>,
    progress: &(dyn Fn(&str) + Sync),
) -> Result<(Vec<PathBuf>, PathBuf)> {
    let (plan, results) = crate::engine::finished(dir)?;
    // the grid of the landscapes the run pages read, so they are not built again
    let grid = grid.unwrap_or_else(|| {
        let l = &plan.landscapes;
        l.iter()
            .find(|l| l.name() == "critic-final-pca")
            .or(l.first())
            .map_or(51, |l| l.grid())
    });
    // a grid no page can use is refused before any work (each run's memory is checked with
    // its page)
    outputs::report::check(&[], grid).map_err(outputs_error)?;
    writable_out(out)?;
    let plotly = outputs::report::plotly().map_err(outputs_error)?;
    let js = std::fs::read(&plotly)
        .map_err(|e| anyhow::anyhow!("{}: cannot read ({e})", plotly.display()))?;
    // the chapter's page of its representative runs, when there is one beside this
    let mut others = vec![];
    if out.join("report.html").is_file() {
        others.push((
            "The chapter's report of its representative runs".to_string(),
            "report.html".to_string(),
        ));
    }
    let mut written = vec![];
    staged(out, |stage| {
        let (links, notes) = run_pages(dir, stage, &results, grid, progress)?;
        written = links
            .values()
            .map(|l| out.join(l))
            .collect::<Vec<PathBuf>>();
        let page = crate::page::page(dir, &plan, &results, &links, &notes, others);
        let html = outputs::sweep::html(&page).map_err(outputs_error)?;
        run::write_atomic(&stage.join("plotly.min.js"), &js)?;
        run::write_atomic(&stage.join("sweep.html"), html.as_bytes())?;
        Ok(())
    })?;
    Ok((written, out.join("sweep.html")))
}

/// Each run's own page in `stage/runs/ID.html`: the links (relative to the sweep page) by id,
/// and for a run without a page, why (a run that failed has no run to draw; a run whose page
/// cannot be drawn says so, and the others still get theirs). A file that cannot be written
/// stops the report.
type Pages = (BTreeMap<String, String>, BTreeMap<String, String>);
fn run_pages(
    dir: &Path,
    stage: &Path,
    results: &[RunResult],
    grid: usize,
    progress: &(dyn Fn(&str) + Sync),
) -> Result<Pages> {
    use rayon::prelude::*;
    std::fs::create_dir_all(stage.join("runs"))?;
    let (mut links, mut notes) = (BTreeMap::new(), BTreeMap::new());
    let n = results.len();
    // the pages side by side, each written as it is drawn (its own file: the bytes do not
    // depend on the order)
    let pages: Vec<(&RunResult, std::result::Result<String, String>)> = results
        .par_iter()
        .enumerate()
        .filter(|(_, r)| r.error.is_none())
        .map(|(k, r)| -> Result<_> {
            progress(&format!("run {} of {n}, {}", k + 1, r.id));
            let entry = outputs::report::Entry {
                name: r.id.clone(),
                run: dir.join("runs").join(&r.id).join("run"),
                built: Some(dir.join("runs").join(&r.id)),
            };
            let html = outputs::report::check(std::slice::from_ref(&entry), grid)
                .and_then(|()| outputs::report::sweep_run_page(&entry, grid));
            match html {
                Ok(html) => {
                    let link = format!("runs/{}.html", r.id);
                    run::write_atomic(&stage.join(&link), html.as_bytes())?;
                    Ok((r, Ok(link)))
                }
                Err(outputs::Error::Input(e)) => Ok((r, Err(format!("no page: {e}")))),
                Err(e) => Err(outputs_error(e)),
            }
        })
        .collect::<Result<_>>()?;
    for (r, page) in pages {
        match page {
            Ok(link) => links.insert(r.id.clone(), link),
            Err(note) => notes.insert(r.id.clone(), note),
        };
    }
    Ok((links, notes))
}
