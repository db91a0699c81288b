//! What `reproduce chapter2/3/4` share: each chapter is a built-in plan (`plans/chapterN.toml`)
//! run by the sweep engine, and only its own tables and claims are the chapter's. The plan is
//! stored in DIR with its configs (`DIR/plan.toml` naming `configs/NAME.toml`), so DIR is a
//! sweep like any other: resumable, splittable into Slurm shards (`rlscape sweep DIR/plan.toml
//! --out DIR --resume`), and analysable again with `--analyse-only`.

use crate::engine;
use crate::error::usage;
use crate::results::RunResult;
use crate::train::Summary;
use anyhow::{Context, Result};
use std::path::Path;

/// The chapters' plans and the configs each names, embedded by `build.rs` from the plan's own
/// list.
pub(crate) mod embedded {
    include!(concat!(env!("OUT_DIR"), "/builtin.rs"));
}

/// The `[chapter]` table of a chapter's plan: the configs its tables name, their roles and the
/// thesis's values, as data (the plans are built in, so a bad table is a test's failure).
pub(crate) fn data<T: serde::de::DeserializeOwned>(plan: &str) -> T {
    #[derive(serde::Deserialize)]
    struct WithChapter<T> {
        chapter: T,
    }
    toml::from_str::<WithChapter<T>>(plan)
        .map(|w| w.chapter)
        .unwrap_or_else(|e| panic!("a chapter's [chapter] table: {e}"))
}

/// A chapter's built-in plan and the configs it names (by file name).
pub(crate) struct Builtin {
    pub(crate) chapter: &'static str,
    pub(crate) plan: &'static str,
    /// the `reproduce` flags that choose this plan (`--quick`)
    pub(crate) flags: &'static [&'static str],
    pub(crate) configs: &'static [(&'static str, &'static str)],
}

/// How a chapter runs: here (fresh, or `resume` keeping finished runs), or as Slurm shards, or
/// not at all (`analyse_only`: the chapter's tables from the runs already in DIR).
pub struct Mode {
    pub resume: bool,
    pub analyse_only: bool,
    /// replace an earlier output of this chapter in DIR (only what a chapter writes there)
    pub force: bool,
    pub jobs: Option<usize>,
    /// `--slurm`: (tasks, submit)
    pub slurm: Option<(Option<usize>, bool)>,
}

/// Runs the chapter's plan (with seeds `0..seeds` where given) into `out`, and returns its
/// results in plan order; `None` when the runs were handed to Slurm (its merge job then runs
/// `reproduce CHAPTER --analyse-only`).
pub(crate) fn run(
    b: &Builtin,
    out: &Path,
    seeds: Option<u64>,
    mode: &Mode,
) -> Result<Option<Vec<RunResult>>> {
    if mode.force {
        replace_earlier(b, out)?;
    } else if !mode.resume
        && !mode.analyse_only
        && mode.slurm.is_none()
        && out.join("plan.toml").exists()
        && holds_this_chapter(b, out)?
    {
        // the README's first command, run twice
        return Err(usage(format!(
            "{}: holds an earlier `reproduce {}{}` output; add --resume to keep its finished runs, --force to replace it, or choose a new --out",
            out.display(),
            b.chapter,
            b.flags.iter().map(|f| format!(" {f}")).collect::<String>()
        )));
    }
    if mode.analyse_only {
        if !out.join("plan.toml").exists() {
            return Err(usage(format!(
                "{}: holds no {} runs to analyse; run without --analyse-only",
                out.display(),
                b.chapter
            )));
        }
        // the plan DIR holds must be this one, whatever its seeds
        if !holds_this_chapter(b, out)? {
            return Err(usage(format!(
                "{}: holds another plan than `reproduce {}{}`: give the flags it was run with (--quick?), or, for the output of an earlier rlscape whose plan differs, run the chapter again with --force",
                out.display(),
                b.chapter,
                b.flags.iter().map(|f| format!(" {f}")).collect::<String>()
            )));
        }
        return engine::merge_dir(out).map(Some);
    }
    if seeds == Some(0) {
        return Err(usage(format!(
            "--seeds 0: {} needs at least one seed",
            b.chapter
        )));
    }
    let text = plan_text(b, seeds);
    let path = out.join("plan.toml");
    let read = |p: &Path| -> Result<String> {
        let name = p.file_name().and_then(|n| n.to_str()).unwrap_or("");
        b.configs
            .iter()
            .find(|c| c.0 == name)
            .map(|c| c.1.to_string())
            .ok_or_else(|| anyhow::anyhow!("built-in {} plan: no config {name}", b.chapter))
    };
    let prepared = engine::prepare_text(&path, &text, &read)?;
    if let Some((tasks, submit)) = mode.slurm {
        let mut merge = vec!["reproduce", b.chapter, "--analyse-only"];
        merge.extend(b.flags);
        merge.push("--out");
        engine::slurm_prepared(prepared, None, out, tasks, mode.jobs, submit, &merge)?;
        return Ok(None);
    }
    let again = format!(
        "rlscape reproduce {}{} --out {} --resume{}",
        b.chapter,
        b.flags.iter().map(|f| format!(" {f}")).collect::<String>(),
        out.display(),
        seeds.map(|s| format!(" --seeds {s}")).unwrap_or_default()
    );
    let results = engine::run_prepared(prepared, out, mode.jobs, Some("0/1"), mode.resume, &again)?
        .expect("one shard runs every run");
    Ok(Some(results))
}

/// Whether DIR's stored plan is this chapter's built-in one, whatever its seeds.
fn holds_this_chapter(b: &Builtin, out: &Path) -> Result<bool> {
    let stored = std::fs::read_to_string(out.join("plan.toml"))?;
    let without_seeds = |t: &str| {
        t.parse::<toml::Table>().ok().map(|mut p| {
            p.remove("seeds");
            p
        })
    };
    Ok(without_seeds(&stored) == without_seeds(&plan_text(b, None)))
}

/// What a chapter writes into its DIR (the sweep's files, the chapters' tables, the report):
/// `--force` removes these and nothing else.
const WRITTEN: &[&str] = &[
    "plan.toml",
    "configs",
    "runs",
    "results",
    "figures",
    "report",
    "slurm",
    "sweep.csv",
    "sweep.json",
    "stats.md",
    "sweep.sbatch",
    "merge.sbatch",
    "pd-baseline",
    "table_2_1.json",
    "table_2_1.md",
    "seeds.json",
    "seeds.md",
    "chapter3.md",
    "runs.json",
    "table_3_1.json",
    "table_3_1.md",
    "variants.json",
    "variants.md",
    "claims.md",
];

/// `--force`: an earlier output of this chapter in DIR is removed (only what a chapter writes
/// there); a DIR that holds another plan, or files and no plan, is refused.
fn replace_earlier(b: &Builtin, out: &Path) -> Result<()> {
    let flags = b.flags.iter().map(|f| format!(" {f}")).collect::<String>();
    if !out.exists() || std::fs::read_dir(out)?.next().is_none() {
        return Ok(());
    }
    if !out.join("plan.toml").exists() || !holds_this_chapter(b, out)? {
        return Err(usage(format!(
            "{}: holds no earlier `reproduce {}{flags}` output; --force replaces only that, so choose a new --out",
            out.display(),
            b.chapter
        )));
    }
    // a file the chapter did not write stays, and the chapter cannot then run into DIR: say
    // so before removing anything
    if let Some(other) = std::fs::read_dir(out)?
        .filter_map(|e| e.ok()?.file_name().into_string().ok())
        .find(|n| !WRITTEN.contains(&n.as_str()))
    {
        return Err(usage(format!(
            "{}: holds {other}, which `reproduce {}` did not write; move it, or choose a new --out",
            out.display(),
            b.chapter
        )));
    }
    for name in WRITTEN {
        let p = out.join(name);
        if p.is_dir() {
            std::fs::remove_dir_all(&p)
        } else if p.exists() {
            std::fs::remove_file(&p)
        } else {
            Ok(())
        }
        .with_context(|| format!("--force: cannot remove {}", p.display()))?;
    }
    Ok(())
}

/// The built-in plan as DIR keeps it: its seeds `0..seeds` where given, and its configs named
/// `configs/FILE` (where the engine keeps their copies), so the stored plan runs by itself.
fn plan_text(b: &Builtin, seeds: Option<u64>) -> String {
    let mut plan: toml::Table = b.plan.parse().expect("a built-in plan parses");
    if let Some(n) = seeds {
        let mut range = toml::Table::new();
        range.insert("start".into(), 0.into());
        range.insert("end".into(), (n as i64).into());
        plan.insert("seeds".into(), range.into());
    }
    let local = |p: &str| {
        let name = Path::new(p)
            .file_name()
            .and_then(|n| n.to_str())
            .unwrap_or(p);
        toml::Value::from(format!("configs/{name}"))
    };
    if let Some(toml::Value::Array(configs)) = plan.get_mut("configs") {
        for c in configs.iter_mut() {
            match c {
                toml::Value::String(p) => *c = local(p),
                toml::Value::Table(t) => {
                    if let Some(p) = t.get("path").and_then(|v| v.as_str()).map(str::to_string) {
                        t.insert("path".into(), local(&p));
                    }
                }
                _ => {}
            }
        }
    }
    toml::to_string(&plan).expect("a plan serialises")
}

/// `DIR/report/report.html`, the chapter's interactive report (`rlscape report`) of the runs
/// its tables rest on, and beside it `sweep.html`, the page of all its runs (`rlscape report
/// DIR`). A machine without plotly.js (no npm to fetch it) still gets the
/// chapter's tables: the report is then skipped with a line saying why.
pub(crate) fn report(out: &Path, runs: &[&RunResult]) -> Result<()> {
    let plotly = match outputs::report::plotly() {
        Ok(p) => p,
        Err(e) => {
            eprintln!("report skipped: {e}");
            return Ok(());
        }
    };
    // the sweep built their landscapes already: the page reads them
    let runs: Vec<outputs::report::Entry> = runs
        .iter()
        .map(|r| outputs::report::Entry {
            name: r.id.clone(),
            run: out.join("runs").join(&r.id).join("run"),
            built: Some(out.join("runs").join(&r.id)),
        })
        .collect();
    let n = runs.len();
    let progress = |k: usize, name: &str| eprintln!("report: {name} ({} of {n})", k + 1);
    let dir = out.join("report");
    outputs::report::write(&runs, &dir, 51, &plotly, true, &progress)
        .map_err(|e| anyhow::anyhow!("report: {e}"))?;
    println!("{}", dir.join("report.html").display());
    // beside it the page of the whole sweep, each run's own page a click away
    let (_, page) =
        crate::report::sweep_report(out, &dir, None, &|line| eprintln!("report: {line}"))?;
    println!("{}", page.display());
    Ok(())
}

/// A finished run's `summary.json`.
pub(crate) fn summary(out: &Path, r: &RunResult) -> Result<Summary> {
    let p = out.join("runs").join(&r.id).join("run/summary.json");
    serde_json::from_slice(&std::fs::read(&p).with_context(|| format!("{}", p.display()))?)
        .with_context(|| format!("{}", p.display()))
}

/// The first run that could not be trained or analysed, as an error: a chapter's tables need
/// every run.
pub(crate) fn no_errors(results: &[RunResult]) -> Result<()> {
    match results.iter().find(|r| r.error.is_some()) {
        Some(r) => Err(anyhow::anyhow!(
            "{}: {}",
            r.id,
            r.error.as_deref().unwrap_or_default()
        )),
        None => Ok(()),
    }
}

/// `name.json` (pretty) and `name.md` in `out`, atomically.
pub(crate) fn write_report(
    out: &Path,
    name: &str,
    json: &impl serde::Serialize,
    md: &str,
) -> Result<()> {
    run::write_atomic(
        &out.join(format!("{name}.json")),
        serde_json::to_string_pretty(json)?.as_bytes(),
    )?;
    run::write_atomic(&out.join(format!("{name}.md")), md.as_bytes())?;
    Ok(())
}

/// The median of the finite values (`None` without one).
pub(crate) fn median(v: impl IntoIterator<Item = f64>) -> Option<f64> {
    let v: Vec<f64> = v.into_iter().filter(|x| x.is_finite()).collect();
    stats::median(&v)
}
