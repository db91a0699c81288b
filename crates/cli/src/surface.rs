//! `rlscape surface`: the return surface of a run's policy on its actor landscape's plane.

use crate::args::{Scan, SurfaceArgs};
use anyhow::Result;
use sweep::{outputs_error, progress_bar, usage, writable_out};

pub fn run(a: SurfaceArgs) -> Result<()> {
    // refused before the run is read, and before anything is written
    if a.grid < 3 {
        return Err(usage(format!(
            "--grid {}: use at least 3 points per axis (31 by default)",
            a.grid
        )));
    }
    if a.episodes == 0 {
        return Err(usage(
            "--episodes 0: a point needs at least one evaluation episode (8 by default)",
        ));
    }
    if a.horizon == Some(0) {
        return Err(usage("--horizon 0: give at least one step"));
    }
    let opts = eval::surface::SurfaceOptions {
        plane: landscape::Options {
            directions: a.directions,
            reference: a.reference.clone(),
            grid: a.grid,
            seed: a.seed,
            ..Default::default()
        },
        episodes: a.episodes,
        spread: a.spread,
        horizon: a.horizon,
    };
    if a.scan.is_some() && !(a.max_step.is_finite() && a.max_step > 0.0) {
        return Err(usage(format!(
            "--max-step {}: give a positive step (1 by default)",
            a.max_step
        )));
    }
    writable_out(&a.out)?;
    let run = sweep::open_run(&a.run)?;
    match a.scan {
        Some(Scan::Gradient) => scan(&a, &run, &opts),
        None => plane(&a, &run, &opts),
    }
}

/// Sullivan et al.'s scan along the policy-gradient direction at every actor snapshot.
fn scan(a: &SurfaceArgs, run: &run::Run, opts: &eval::surface::SurfaceOptions) -> Result<()> {
    let pb = progress_bar(true, (run.actor.rows * a.grid) as u64, "scan");
    let t = std::time::Instant::now();
    let s = eval::surface::gradient_scan(run, opts, a.grid, a.max_step, &|| pb.inc(1))
        .map_err(|e| usage(e.0))?;
    let secs = t.elapsed().as_secs_f64();
    pb.finish_and_clear();
    sweep::staged(&a.out, |d| {
        s.write(d).map_err(|e| usage(e.0))?;
        outputs::plots::scan(&s, d).map_err(outputs_error)
    })?;
    let j = &s.json;
    let rows_with = {
        let mut r: Vec<usize> = j.cliffs.iter().map(|c| c[0]).collect();
        r.dedup();
        r.len()
    };
    println!(
        "{}: {} snapshots × {} step sizes, {} cliffs in {} of the snapshots' rows; {} plant steps in {secs:.1} s; wrote scan.json, scan.safetensors, scan.png/.svg",
        a.out.display(),
        j.snapshots.len(),
        j.steps.len(),
        j.cliffs.len(),
        rows_with,
        j.steps_simulated
    );
    Ok(())
}

/// The return surface over the actor landscape's plane, beside the critic's landscape.
fn plane(a: &SurfaceArgs, run: &run::Run, opts: &eval::surface::SurfaceOptions) -> Result<()> {
    let pb = progress_bar(true, (a.grid * a.grid) as u64, "surface");
    let t = std::time::Instant::now();
    let s = eval::surface::surface(run, opts, &|| pb.inc(1)).map_err(|e| usage(e.0))?;
    let secs = t.elapsed().as_secs_f64();
    pb.finish_and_clear();
    // the critic's own landscape with the same options, for the side-by-side figure
    let critic = landscape::critic_landscape(run, &opts.plane, &|| {}).ok();
    sweep::staged(&a.out, |d| {
        s.write(d).map_err(|e| usage(e.0))?;
        outputs::plots::surface(&s, critic.as_ref(), d).map_err(outputs_error)
    })?;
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
    println!(
        "{}: return at the reference {:.6} (J̃_H {:.6}, failure rate {:.3}), {} cliffs along α and {} along β through it; {rho}; {} plant steps in {secs:.1} s; wrote surface.json, surface.safetensors, surface, return, j_tilde_h, failure_rate and side_by_side .png/.svg",
        a.out.display(),
        j.return_at_reference,
        j.j_tilde_h_at_reference,
        j.failure_rate_at_reference,
        j.cliffs_along_alpha.len(),
        j.cliffs_along_beta.len(),
        j.steps_simulated,
    );
    Ok(())
}
