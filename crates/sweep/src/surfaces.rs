//! `rlscape surface`'s work: the return surface of a run's policy on its actor landscape's
//! plane, or Sullivan et al.'s gradient scan, with its files and figures — for the binary and
//! for the Python package alike, so both write the same bytes.

use crate::{outputs_error, progress_bar, usage, writable_out};
use anyhow::Result;
use eval::scan::Scan;
use eval::surface::{Surface, SurfaceOptions};
use std::path::Path;

/// Refuse what no surface or scan can be made of, before the run is read and before anything
/// is written: `--grid`, `--episodes`, `--horizon`, and `--max-step` when `scan`.
pub fn check(opts: &SurfaceOptions, scan: Option<f64>) -> Result<()> {
    if opts.plane.grid < 3 {
        return Err(usage(format!(
            "--grid {}: use at least 3 points per axis (31 by default)",
            opts.plane.grid
        )));
    }
    if opts.episodes == 0 {
        return Err(usage(
            "--episodes 0: a point needs at least one evaluation episode (8 by default)",
        ));
    }
    if opts.horizon == Some(0) {
        return Err(usage("--horizon 0: give at least one step"));
    }
    if let Some(m) = scan {
        if !(m.is_finite() && m > 0.0) {
            return Err(usage(format!(
                "--max-step {m}: give a positive step (1 by default)"
            )));
        }
    }
    Ok(())
}

/// The return surface of the run in `run_dir` on its actor plane, written with its figures
/// (beside the critic's landscape on the same options) into `out` when given; with the line
/// the command prints. `progress` shows a bar on stderr.
pub fn surface(
    run_dir: &Path,
    out: Option<&Path>,
    opts: &SurfaceOptions,
    progress: bool,
) -> Result<(Surface, String)> {
    check(opts, None)?;
    if let Some(out) = out {
        writable_out(out)?;
    }
    let run = crate::open_run(run_dir)?;
    let g = opts.plane.grid;
    let pb = progress_bar(progress, (g * g) as u64, "surface");
    let t = std::time::Instant::now();
    let s = eval::surface::surface(&run, opts, &|| pb.inc(1)).map_err(|e| usage(e.0))?;
    let secs = t.elapsed().as_secs_f64();
    pb.finish_and_clear();
    if let Some(out) = out {
        // the critic's own landscape with the same options, for the side-by-side figure
        let critic = landscape::critic_landscape(&run, &opts.plane, &|| {}).ok();
        write_surface(&s, critic.as_ref(), out)?;
    }
    let j = &s.json;
    let rho = match j.actor_loss_rank_correlation {
        Some(c) => format!(
            "Spearman ρ(actor loss, return) {} over {} points ({} over the {} without failures)",
            c.all.map_or("undefined".into(), |r| format!("{r:.3}")),
            c.points,
            c.no_failure
                .map_or("undefined".into(), |r| format!("{r:.3}")),
            c.no_failure_points
        ),
        None => j.actor_loss_note.clone().unwrap_or_default(),
    };
    let line = format!(
        "{}: return at the reference {:.6} (J̃_H {:.6}, failure rate {:.3}), {} cliffs along α and {} along β through it; {rho}; {} plant steps in {secs:.1} s; wrote surface.json, surface.safetensors, surface, return, j_tilde_h, failure_rate and side_by_side .png/.svg",
        out.map_or("surface".into(), |o| o.display().to_string()),
        j.return_at_reference,
        j.j_tilde_h_at_reference,
        j.failure_rate_at_reference,
        j.cliffs_along_alpha.len(),
        j.cliffs_along_beta.len(),
        j.steps_simulated,
    );
    Ok((s, line))
}

/// Sullivan et al.'s scan of the run in `run_dir` along the policy-gradient direction at every
/// actor snapshot (`opts.plane.grid` step sizes from 0 to `max_step`), written with its figure
/// into `out` when given; with the line the command prints.
pub fn scan(
    run_dir: &Path,
    out: Option<&Path>,
    opts: &SurfaceOptions,
    max_step: f64,
    progress: bool,
) -> Result<(Scan, String)> {
    check(opts, Some(max_step))?;
    if let Some(out) = out {
        writable_out(out)?;
    }
    let run = crate::open_run(run_dir)?;
    let g = opts.plane.grid;
    let pb = progress_bar(progress, (run.actor.rows * g) as u64, "scan");
    let t = std::time::Instant::now();
    let s = eval::scan::gradient_scan(&run, opts, g, max_step, &|| pb.inc(1))
        .map_err(|e| usage(e.0))?;
    let secs = t.elapsed().as_secs_f64();
    pb.finish_and_clear();
    if let Some(out) = out {
        write_scan(&s, out)?;
    }
    let j = &s.json;
    let rows_with = {
        let mut r: Vec<usize> = j.cliffs.iter().map(|c| c[0]).collect();
        r.dedup();
        r.len()
    };
    let line = format!(
        "{}: {} snapshots × {} step sizes, {} cliffs in {} of the snapshots' rows; {} plant steps in {secs:.1} s; wrote scan.json, scan.safetensors, scan.png/.svg",
        out.map_or("scan".into(), |o| o.display().to_string()),
        j.snapshots.len(),
        j.steps.len(),
        j.cliffs.len(),
        rows_with,
        j.steps_simulated
    );
    Ok((s, line))
}

/// A scan's files and figure, all or nothing.
pub fn write_scan(s: &Scan, out: &Path) -> Result<()> {
    writable_out(out)?;
    crate::staged(out, |d| {
        s.write(d).map_err(|e| usage(e.0))?;
        outputs::plots::scan(s, d).map_err(outputs_error)
    })
}

/// A surface's files and figures, all or nothing, beside `critic` (the critic's landscape on
/// the same plane) when there is one.
pub fn write_surface(s: &Surface, critic: Option<&landscape::Landscape>, out: &Path) -> Result<()> {
    writable_out(out)?;
    crate::staged(out, |d| {
        s.write(d).map_err(|e| usage(e.0))?;
        outputs::plots::surface(s, critic, d).map_err(outputs_error)
    })
}
