//! `rlscape sweep PLAN --out DIR`: many runs from one plan (base configs × factor levels ×
//! seeds), each trained, analysed (landscapes, views) and summarised, in parallel on one
//! machine or as the shards of a cluster array; `rlscape sweep merge DIR` gathers the runs'
//! results into `sweep.csv` and `sweep.json` (done by the sweep itself once every run is in).
//!
//! DIR holds `plan.toml` (the plan as given: a resumed sweep or another shard must bring the
//! same), `runs/ID/run` and `runs/ID/landscape-NAME` (each run and its analyses) and
//! `results/ID.json`, written last and atomically: a run is finished exactly when its result
//! exists. A killed sweep resumes from the results; a run directory without one is a run cut
//! off mid-way, and is done again. Shards take the runs k ≡ i (mod n) of the plan's order, so
//! they never write the same file, and the merge lists runs in plan order, whoever ran them.

use crate::error::usage;
use crate::landscapes::{build_landscape, write_landscape};
use crate::say::progress_bar;
use crate::train::{load_config, train_and_report, STOP};
use anyhow::{Context, Result};
use rayon::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;

use crate::mid::mid_learning_run;
use crate::plan::Plan;
use crate::plan::RunSpec;
use crate::results::{
    critic_norm, result_path, write_shared, LandscapeRow, RolloutRow, RunResult, ViewsRow,
};
use crate::table::merge_runs;

/// `--shard i/n` (0 ≤ i < n), else the Slurm array task's position in its array, else 0/1.
pub fn shard(arg: Option<&str>) -> Result<(usize, usize)> {
    let parse = |s: &str| -> Option<(usize, usize)> {
        let (i, n) = s.split_once('/')?;
        let (i, n) = (i.trim().parse().ok()?, n.trim().parse().ok()?);
        (n > 0 && i < n).then_some((i, n))
    };
    if let Some(s) = arg {
        return parse(s).ok_or_else(|| {
            usage(format!(
                "--shard {s}: write i/n with 0 ≤ i < n, e.g. --shard 0/4"
            ))
        });
    }
    let var = |k: &str| std::env::var(k).ok().and_then(|v| v.parse::<usize>().ok());
    match (
        var("SLURM_ARRAY_TASK_ID"),
        var("SLURM_ARRAY_TASK_COUNT"),
        var("SLURM_ARRAY_TASK_MIN"),
    ) {
        (Some(id), Some(n), min)
            if n > 0 && id >= min.unwrap_or(0) && id - min.unwrap_or(0) < n =>
        {
            Ok((id - min.unwrap_or(0), n))
        }
        _ => Ok((0, 1)),
    }
}

/// A plan read and checked, with every run's config loaded (nothing written yet).
pub(crate) struct Prepared {
    text: String,
    /// each config's stem and text, as the runs were loaded from
    configs: Vec<(String, String)>,
    plan: Plan,
    runs: Vec<RunSpec>,
    cfgs: Vec<agents::Config>,
}

fn prepare(plan_path: &Path) -> Result<Prepared> {
    let text = std::fs::read_to_string(plan_path).map_err(|e| {
        usage(format!(
            "{}: cannot read the plan ({e})",
            plan_path.display()
        ))
    })?;
    prepare_text(plan_path, &text, &|p: &Path| {
        std::fs::read_to_string(p).map_err(|e| {
            usage(format!(
                "{}: configs: {}: cannot read ({e})",
                plan_path.display(),
                p.display()
            ))
        })
    })
}

/// A plan's text checked, its configs read through `read` (files, or a chapter's built-in
/// ones) and every run's config loaded with its overrides and seed, before anything is
/// written.
pub(crate) fn prepare_text(
    plan_path: &Path,
    text: &str,
    read: &dyn Fn(&Path) -> Result<String>,
) -> Result<Prepared> {
    let plan = Plan::parse(plan_path, text)?;
    let mut texts = Vec::new();
    for c in &plan.configs {
        texts.push((c.stem.clone(), read(&c.path)?));
    }
    let runs = plan.runs();
    let mut cfgs = Vec::new();
    for r in &runs {
        let t = &texts
            .iter()
            .find(|(s, _)| *s == r.config)
            .expect("a plan config")
            .1;
        let cfg = load_config(t, Some(r.seed), &r.sets)
            .map_err(|e| usage(format!("{}: run {}: {e}", plan_path.display(), r.id)))?;
        cfgs.push(cfg);
    }
    Ok(Prepared {
        text: text.to_string(),
        configs: texts,
        plan,
        runs,
        cfgs,
    })
}

/// DIR new or empty, or holding this plan's sweep when `same_ok` (its configs unchanged since
/// it began: a resumed sweep must not mix runs of two versions of a config); then made, with
/// plan.toml and a copy of each config under configs/.
fn claim_out(out: &Path, p: &Prepared, same_ok: bool) -> Result<()> {
    let plan_copy = out.join("plan.toml");
    let config_copy = |stem: &str| out.join("configs").join(format!("{stem}.toml"));
    if out.exists() && std::fs::read_dir(out)?.next().is_some() {
        match std::fs::read_to_string(&plan_copy) {
            Ok(t) if t == p.text => {
                if !same_ok {
                    return Err(usage(format!(
                        "{}: holds this sweep already; add --resume to finish it, or choose a new --out",
                        out.display()
                    )));
                }
                for (stem, text) in &p.configs {
                    match std::fs::read_to_string(config_copy(stem)) {
                        Ok(t) if t != *text => {
                            return Err(usage(format!(
                                "{}: config `{stem}` has changed since this sweep began (its copy is {}); restore it, or start a new --out",
                                out.display(),
                                config_copy(stem).display()
                            )))
                        }
                        _ => {}
                    }
                }
            }
            Ok(_) => {
                return Err(usage(format!(
                    "{}: holds a sweep of another plan; choose a new --out",
                    out.display()
                )))
            }
            Err(_) => {
                return Err(usage(format!(
                    "{}: is not empty and holds no sweep; choose a new --out",
                    out.display()
                )))
            }
        }
    }
    std::fs::create_dir_all(out.join("results"))
        .with_context(|| format!("{}: cannot create", out.display()))?;
    std::fs::create_dir_all(out.join("configs"))
        .with_context(|| format!("{}: cannot create", out.display()))?;
    for (stem, text) in &p.configs {
        write_shared(&config_copy(stem), text.as_bytes())?;
    }
    write_shared(&plan_copy, p.text.as_bytes())
}

/// `rlscape sweep PLAN --out DIR`.
pub fn sweep(
    plan_path: &Path,
    out: &Path,
    jobs: Option<usize>,
    shard_arg: Option<&str>,
    resume: bool,
) -> Result<()> {
    let p = prepare(plan_path)?;
    let again = format!(
        "rlscape sweep {} --out {} --resume",
        plan_path.display(),
        out.display()
    );
    run_prepared(p, out, jobs, shard_arg, resume, &again).map(|_| ())
}

/// Runs this shard's unfinished runs of a prepared plan into `out`, and merges when every run
/// of the plan is in: then its results, in plan order. `again` is the command that resumes it.
pub(crate) fn run_prepared(
    p: Prepared,
    out: &Path,
    jobs: Option<usize>,
    shard_arg: Option<&str>,
    resume: bool,
    again: &str,
) -> Result<Option<Vec<RunResult>>> {
    let (i, n) = shard(shard_arg)?;
    if jobs == Some(0) {
        return Err(usage(
            "--jobs 0: use at least 1 (the default is one per core)",
        ));
    }
    // DIR: new, or (resuming, or one shard of several) the same plan's
    claim_out(out, &p, resume || n > 1)?;
    let Prepared {
        plan, runs, cfgs, ..
    } = p;

    let mine: Vec<usize> = (0..runs.len())
        .filter(|k| k % n == i)
        .filter(|&k| !result_path(out, &runs[k].id).exists())
        .collect();
    let done_before = runs.iter().skip(i).step_by(n).count() - mine.len();
    if done_before > 0 {
        eprintln!(
            "{done_before} runs of this shard already finished; {} to go",
            mine.len()
        );
    }
    let pb = progress_bar(true, mine.len() as u64, "sweep");
    crate::train::install_ctrlc();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs.unwrap_or_else(|| {
            std::thread::available_parallelism()
                .map(|p| p.get())
                .unwrap_or(1)
        }))
        .build()?;
    let failures = std::sync::atomic::AtomicUsize::new(0);
    pool.install(|| {
        mine.par_iter().try_for_each(|&k| -> Result<()> {
            if STOP.load(Ordering::Relaxed) {
                return Ok(());
            }
            let r = run_one(&plan, &runs[k], &cfgs[k], out);
            if STOP.load(Ordering::Relaxed) {
                // cut off by Ctrl-C: no result, so --resume does it again
                return Ok(());
            }
            let line = match &r.error {
                Some(e) => {
                    failures.fetch_add(1, Ordering::Relaxed);
                    format!("{}: error: {e}", r.id)
                }
                None => format!(
                    "{}: outcome {} · run {} · J̃_H {} · {:.1} s",
                    r.id,
                    r.outcome.map_or("?", |o| o.as_str()),
                    r.status,
                    r.j_tilde_h
                        .map(|j| format!("{j:.6}"))
                        .unwrap_or_else(|| "n/a".into()),
                    r.wall_seconds
                ),
            };
            run::write_atomic(
                &result_path(out, &r.id),
                serde_json::to_string_pretty(&r)?.as_bytes(),
            )?;
            // a line per finished run, above the bar (or alone, without a terminal)
            pb.suspend(|| eprintln!("{line}"));
            pb.inc(1);
            Ok(())
        })
    })?;
    pb.finish_and_clear();
    if STOP.load(Ordering::Relaxed) {
        return Err(crate::error::Interrupted(format!("`{again}` finishes the sweep")).into());
    }
    let failed = failures.load(Ordering::Relaxed);
    if failed > 0 {
        eprintln!("{failed} runs could not be trained or analysed (their errors are in sweep.csv)");
    }
    let missing = runs
        .iter()
        .filter(|r| !result_path(out, &r.id).exists())
        .count();
    if missing == 0 {
        let results = merge_runs(out, &plan, &runs)?;
        println!(
            "{}: {} runs; sweep.csv, sweep.json, stats.md",
            out.display(),
            runs.len()
        );
        Ok(Some(results))
    } else {
        println!(
            "{}: shard {i}/{n} done; {missing} runs of other shards to go (the last one merges)",
            out.display()
        );
        Ok(None)
    }
}

/// Trains and analyses one run into `out/runs/ID`; its errors become the result's.
fn run_one(plan: &Plan, spec: &RunSpec, cfg: &agents::Config, out: &Path) -> RunResult {
    let t = std::time::Instant::now();
    let dir = out.join("runs").join(&spec.id);
    let mut r = RunResult {
        id: spec.id.clone(),
        config: spec.config.clone(),
        levels: spec.levels.clone(),
        seed: spec.seed,
        status: "error".into(),
        outcome: None,
        j_tilde_h: None,
        episodes: None,
        steps: None,
        diverged_at_step: None,
        landscapes: Vec::new(),
        skipped: Vec::new(),
        views: None,
        rollout: None,
        critic_norm: None,
        error: None,
        wall_seconds: 0.0,
    };
    let result = (|| -> Result<()> {
        if dir.exists() {
            // a run cut off before its result was written
            std::fs::remove_dir_all(&dir)
                .with_context(|| format!("{}: cannot clear", dir.display()))?;
        }
        let run_dir = dir.join("run");
        let s = train_and_report(cfg, &run_dir, plan.figures, false)?;
        r.status = s.status.clone();
        r.outcome = Some(s.outcome);
        r.j_tilde_h = Some(s.j_tilde_h);
        r.episodes = Some(s.episodes);
        r.steps = Some(s.steps);
        r.diverged_at_step = s.diverged_at_step;
        r.rollout = Some(RolloutRow {
            steps: s.rollout_steps,
            return_: s.rollout_return,
            final_error_deg: s.final_error_deg,
            final_rate: s.final_rate,
        });
        let run = run::Run::open(&run_dir)?;
        if run.critic.rows > 0 {
            let norms: Vec<f64> = (0..run.critic.rows)
                .map(|k| run.critic.row(k).iter().map(|v| v * v).sum::<f64>().sqrt())
                .collect();
            let success = s.outcome.is_success();
            let mut c = critic_norm(&norms, s.status == "diverged", success);
            c.steps = run.step.clone();
            r.critic_norm = Some(c);
        }
        // a mid-learning landscape: the same run trained again (same seed, same bits) with the
        // batch of the episode by which half the weight change was done
        let mut mid: Option<(u64, PathBuf)> = None;
        if plan
            .landscapes
            .iter()
            .any(|l| l.mid_learning() && l.applies(&spec.config, spec.seed))
        {
            mid = mid_learning_run(cfg, &run, &dir)?;
        }
        for l in plan
            .landscapes
            .iter()
            .filter(|l| l.applies(&spec.config, spec.seed))
        {
            let (source, opts) = match (&mid, l.mid_learning()) {
                (Some((e, d)), true) => (d.clone(), l.options(Some(*e))),
                (None, true) => {
                    // the weights never moved: no learning phase to look inside
                    r.skipped.push(l.name());
                    continue;
                }
                _ => (run_dir.clone(), l.options(None)),
            };
            let diverged = run.manifest.status == run::Status::Diverged;
            if !l.mid_learning()
                && diverged
                && !run.manifest.references.iter().any(|x| x == l.reference())
            {
                // stopped by its divergence before the batch (the final one too, when it came
                // in the first episode): nothing to look at there; a batch the config never
                // records stays an error
                r.skipped.push(l.name());
                continue;
            }
            let land =
                build_landscape(&source, &opts, l.net().expect("the plan checked it"), false)
                    .with_context(|| format!("landscape {}", l.name()))?;
            let ldir = dir.join(format!("landscape-{}", l.name()));
            if plan.figures {
                write_landscape(&land, &ldir)?;
            } else {
                land.write(&ldir)
                    .map_err(|e| anyhow::anyhow!("{}: {}", ldir.display(), e.0))?;
            }
            r.landscapes.push(LandscapeRow {
                name: l.name(),
                reference_episode: land.json.reference_episode,
                indices: land.json.indices.clone(),
                indices_grid_relative: land.json.indices_grid_relative.clone(),
                nonfinite_fraction: land.json.nonfinite_fraction,
                explained_variance: land.json.explained_variance.clone(),
            });
        }
        if plan.views {
            let vdir = dir.join("views");
            let v = if plan.figures {
                outputs::views::views(&run_dir, &vdir, 500, 0.98)
            } else {
                // views.json without its figures
                outputs::views::compute(&run_dir, 500, 0.98)
                    .and_then(|(v, _)| outputs::views::write_json(&v, &vdir).map(|_| v))
            }
            .map_err(crate::outputs_error)
            .context("views")?;
            r.views = Some(ViewsRow {
                td_mean_abs: v.td.mean_abs,
                td_std: v.td_std,
                td_max_abs: v.td.max_abs,
                cost_divisor: cfg.analysis().signal_divisor,
                final_episode_saturation: v.saturation.final_episode,
                td_last_episode_mean_abs: v.td.last_episode_mean_abs,
                actor_pc1_share: v.time_td_actor.as_ref().map(|t| t.pc1_explained_variance),
            });
        }
        Ok(())
    })();
    if let Err(e) = result {
        r.status = "error".into();
        r.error = Some(format!("{e:#}").replace('\n', " "));
    }
    r.wall_seconds = t.elapsed().as_secs_f64();
    r
}

/// The command the Slurm scripts run: `$RLSCAPE_EXE` when it is set, else this process's own
/// executable. The Python package's `rlscape` console script (python/rlscape/cli.py) sets
/// `RLSCAPE_EXE` to itself, since the process's executable is then the Python interpreter, which
/// the scripts cannot run as `rlscape`; a user may set it too, to name the command the cluster's
/// nodes run. It must name an existing file, made absolute here, as the array's tasks start
/// elsewhere.
fn slurm_exe() -> Result<PathBuf> {
    match std::env::var_os("RLSCAPE_EXE") {
        Some(p) if !p.is_empty() => std::fs::canonicalize(&p)
            .ok()
            .filter(|p| p.is_file())
            .ok_or_else(|| {
                usage(format!(
                    "RLSCAPE_EXE={}: not a file; name the rlscape command the Slurm scripts run, or unset it",
                    Path::new(&p).display()
                ))
            }),
        _ => std::env::current_exe().context("the rlscape binary's path"),
    }
}

/// `rlscape sweep PLAN --out DIR --slurm [--submit]`: DIR/sweep.sbatch, an array of `tasks`
/// shards of `cpus` cores each, and DIR/merge.sbatch, to run after it; submitted (the merge
/// with `--dependency=afterok` on the array) with `submit`.
pub fn slurm(
    plan_path: &Path,
    out: &Path,
    tasks: Option<usize>,
    cpus: Option<usize>,
    submit: bool,
) -> Result<()> {
    let p = prepare(plan_path)?;
    let plan_abs = std::fs::canonicalize(plan_path)
        .with_context(|| format!("{}: cannot resolve", plan_path.display()))?;
    slurm_prepared(
        p,
        Some(&plan_abs),
        out,
        tasks,
        cpus,
        submit,
        &["sweep", "merge"],
    )
}

/// The Slurm scripts of a prepared plan at `plan_abs` (`None`: the copy in `out`): the array
/// runs its shards into `out`, the merge job runs `rlscape MERGE… OUT` after it (a chapter's
/// merge also writes its tables).
pub(crate) fn slurm_prepared(
    p: Prepared,
    plan_abs: Option<&Path>,
    out: &Path,
    tasks: Option<usize>,
    cpus: Option<usize>,
    submit: bool,
    merge_cmd: &[&str],
) -> Result<()> {
    let tasks = tasks.unwrap_or(p.runs.len().min(16));
    if tasks == 0 || tasks > p.runs.len() {
        return Err(usage(format!(
            "--tasks {tasks}: use 1 to {} (the plan's runs)",
            p.runs.len()
        )));
    }
    let cpus = cpus.unwrap_or(1);
    if cpus == 0 {
        return Err(usage("--jobs 0: use at least 1 core per task"));
    }
    // a missing Slurm is a missing requirement, said before anything is written
    if submit {
        if let Err(e) = std::process::Command::new("sbatch")
            .arg("--version")
            .output()
        {
            return Err(usage(format!(
                "--submit: sbatch cannot run ({e}); install Slurm's client here, or leave out --submit to only write the scripts"
            )));
        }
    }
    let exe = slurm_exe()?;
    claim_out(out, &p, true)?;
    std::fs::create_dir_all(out.join("slurm"))
        .with_context(|| format!("{}: cannot create", out.display()))?;
    let out_abs =
        std::fs::canonicalize(out).with_context(|| format!("{}: cannot resolve", out.display()))?;
    let plan_abs = plan_abs.map_or_else(|| out_abs.join("plan.toml"), Path::to_path_buf);
    let q = |x: &Path| format!("'{}'", x.display().to_string().replace('\'', "'\\''"));
    let logs = out_abs.join("slurm");
    let array = format!(
        "#!/bin/bash\n#SBATCH --job-name=rlscape-sweep\n#SBATCH --array=0-{last}\n#SBATCH --cpus-per-task={cpus}\n#SBATCH --output={log}\n# one shard per array task: the shard comes from SLURM_ARRAY_TASK_ID and SLURM_ARRAY_TASK_COUNT\nexec {exe} sweep {plan} --out {out} --resume --jobs \"${{SLURM_CPUS_PER_TASK:-1}}\"\n",
        last = tasks - 1,
        log = q(&logs.join("task-%a.log")),
        exe = q(&exe),
        plan = q(&plan_abs),
        out = q(&out_abs),
    );
    let merge = format!(
        "#!/bin/bash\n#SBATCH --job-name=rlscape-merge\n#SBATCH --output={log}\nexec {exe} {cmd} {out}\n",
        log = q(&logs.join("merge.log")),
        exe = q(&exe),
        cmd = merge_cmd.join(" "),
        out = q(&out_abs),
    );
    let (sa, sm) = (out.join("sweep.sbatch"), out.join("merge.sbatch"));
    write_shared(&sa, array.as_bytes())?;
    write_shared(&sm, merge.as_bytes())?;
    if !submit {
        println!(
            "{}: sweep.sbatch ({tasks} tasks × {cpus} cores, {} runs) and merge.sbatch; submit with --submit, or `sbatch` them yourself (the merge after the array)",
            out.display(),
            p.runs.len()
        );
        return Ok(());
    }
    let sbatch = |args: &[&str]| -> Result<String> {
        let o = std::process::Command::new("sbatch")
            .arg("--parsable")
            .args(args)
            .output()
            .map_err(|e| {
                anyhow::anyhow!(
                    "sbatch: cannot run ({e}); is Slurm installed here? The scripts are in {}",
                    out.display()
                )
            })?;
        if !o.status.success() {
            return Err(anyhow::anyhow!(
                "sbatch {}: {}",
                args.join(" "),
                String::from_utf8_lossy(&o.stderr).trim().replace('\n', " ")
            ));
        }
        // `--parsable` prints `JOBID` or `JOBID;CLUSTER`
        let s = String::from_utf8_lossy(&o.stdout);
        Ok(s.trim().split(';').next().unwrap_or("").to_string())
    };
    let a = sbatch(&[sa.to_str().context("a UTF-8 path")?])?;
    let m = sbatch(&[
        &format!("--dependency=afterok:{a}"),
        sm.to_str().context("a UTF-8 path")?,
    ])?;
    println!(
        "{}: submitted the array as job {a} ({tasks} tasks) and the merge as job {m}; logs in {}",
        out.display(),
        logs.display()
    );
    Ok(())
}

/// `rlscape sweep merge DIR`.
pub fn merge(out: &Path) -> Result<()> {
    merge_dir(out).map(|_| ())
}

/// The results of the finished sweep in `out`, merged (sweep.csv, sweep.json, stats.md), in
/// plan order.
pub(crate) fn merge_dir(out: &Path) -> Result<Vec<RunResult>> {
    let (plan, runs) = finished_plan(out)?;
    let results = merge_runs(out, &plan, &runs)?;
    println!(
        "{}: {} runs; sweep.csv, sweep.json, stats.md",
        out.display(),
        runs.len()
    );
    Ok(results)
}

/// The plan of the finished sweep in `out` and its results in plan order, read (nothing is
/// written: a report reads a sweep without merging it again).
pub(crate) fn finished(out: &Path) -> Result<(Plan, Vec<RunResult>)> {
    let (plan, runs) = finished_plan(out)?;
    let results = crate::table::read_results(out, &runs)?;
    Ok((plan, results))
}

/// The plan stored in `out` and its runs, each of which must have its result.
fn finished_plan(out: &Path) -> Result<(Plan, Vec<RunSpec>)> {
    let plan_copy = out.join("plan.toml");
    let text = std::fs::read_to_string(&plan_copy).map_err(|e| {
        usage(format!(
            "{}: cannot read ({e}); is {} a sweep directory?",
            plan_copy.display(),
            out.display()
        ))
    })?;
    let plan = Plan::parse(&plan_copy, &text)?;
    let runs = plan.runs();
    let missing: Vec<&str> = runs
        .iter()
        .filter(|r| !result_path(out, &r.id).exists())
        .map(|r| r.id.as_str())
        .collect();
    if !missing.is_empty() {
        return Err(usage(format!(
            "{}: {} of {} runs have no result yet (first: {}); finish them with `rlscape sweep PLAN --out {} --resume`",
            out.display(),
            missing.len(),
            runs.len(),
            missing[0],
            out.display()
        )));
    }
    Ok((plan, runs))
}

#[cfg(test)]
mod tests {
    use super::critic_norm;

    /// §3.4.3's two divergent cases, by the rule written on `critic_norm`.
    #[test]
    fn critic_norm_cases_follow_the_rule() {
        // keeps rising and ends ≥ 1.5× mid-run: diverges, whatever the control did
        let rising = [1.0, 2.0, 3.0, 4.0, 6.0, 9.0];
        let c = critic_norm(&rising, false, true);
        assert_eq!(c.case, "critic parameters diverge");
        assert_eq!(
            (c.first, c.mid, c.last, c.rising_share),
            (1.0, 4.0, 9.0, 1.0)
        );
        // rising but by less than 1.5× over the second half: converged
        let slowing = [1.0, 2.0, 3.0, 4.0, 4.5, 5.9];
        assert_eq!(
            critic_norm(&slowing, false, false).case,
            "critic converges but control fails"
        );
        assert_eq!(
            critic_norm(&slowing, false, true).case,
            "converges and controls"
        );
        // ≥ 1.5× but falling across one of the second half's two pairs: 50 % < 80 %
        let bumpy = [1.0, 2.0, 3.0, 4.0, 3.5, 9.0];
        let c = critic_norm(&bumpy, false, false);
        assert_eq!(c.rising_share, 0.5);
        assert_eq!(c.case, "critic converges but control fails");
        // a run marked diverged diverges, even with a flat norm (the blow-up came between
        // snapshots); one snapshot alone is its own first, middle and last
        assert_eq!(
            critic_norm(&[2.0], true, false).case,
            "critic parameters diverge"
        );
        assert_eq!(critic_norm(&[2.0], false, false).rising_share, 0.0);
    }
}
