//! One function per command: the typed arguments checked, the library called, what was written
//! said in one line. Nothing here computes a result.

use crate::args::*;
use anyhow::Result;
use clap::ValueEnum;
use sweep::{
    build_landscape, fmt_opt, open_run, outputs_error, progress_bar, staged, usage, writable_out,
    write_landscape,
};

pub fn train(a: TrainArgs) -> Result<()> {
    let TrainArgs {
        config,
        out,
        seed,
        sets,
        no_figures,
    } = a;
    let text = std::fs::read_to_string(&config)
        .map_err(|e| usage(format!("{}: cannot read config ({e})", config.display())))?;
    let cfg = sweep::train::load_config(&text, seed, &sets)
        .map_err(|e| usage(format!("{}: {e}", config.display())))?;
    if out.is_dir()
        && !out.join("run.json").exists()
        && std::fs::read_dir(&out).is_ok_and(|mut d| d.next().is_some())
    {
        return Err(usage(format!(
            "--out {}: holds other files and no run; give a new or empty directory",
            out.display()
        )));
    }
    if !out.join("run.json").exists() {
        writable_out(&out)?;
    }
    let s = sweep::train::train_and_report(&cfg, &out, !no_figures, true)?;
    println!(
            "{}: outcome: {} · run: {} ({} episodes, {} steps, {:.0} steps/s), J̃_H = {:.6}; wrote run.json, snapshots.safetensors, steps.zst, episodes.csv, rollout.csv, summary.json{}",
            out.display(),
            s.outcome,
            s.status,
            s.episodes,
            s.steps,
            s.env_steps_per_second,
            s.j_tilde_h,
            if no_figures { "" } else { ", figures/" }
        );
    // a build with `--features profile`: where the steps' time went
    if let Some(r) = nn::profile::report() {
        eprint!("{r}");
    }
    Ok(())
}

pub fn simulate(a: SimulateArgs) -> Result<()> {
    let SimulateArgs {
        preset,
        out,
        duration,
    } = a;
    sweep::simulate::simulate(&preset, &out, duration)
}

pub fn hessian(a: HessianArgs) -> Result<()> {
    let HessianArgs {
        run,
        out,
        net,
        reference,
        snapshot,
        top,
        bottom,
        method,
        max_steps,
        trace_samples,
        density_vectors,
        density_steps,
        seed,
    } = a;
    let o = landscape::hessian::Options {
        target: net,
        reference,
        snapshot,
        top,
        bottom,
        exact: method.exact(),
        max_steps,
        trace_samples,
        density_vectors,
        density_steps,
        seed,
        memory: run::limits::memory_budget(),
    };
    writable_out(&out)?;
    let r = open_run(&run)?;
    let pb = progress_bar(true, 0, "products");
    let h = landscape::hessian::analyse_with(&r, &o, &|n| {
        if n > 0 {
            pb.set_length(n)
        } else {
            pb.inc(1)
        }
    })
    .map_err(|e| usage(e.0))?;
    pb.finish_and_clear();
    staged(&out, |d| {
        outputs::plots::write_hessian(&h, d).map_err(outputs_error)
    })?;
    let [te, tt, td] = h.seconds;
    println!(
            "{}: {} loss at snapshot {} (step {}), {} free parameters; λmax {:.6e}, λmin {:.6e} ({}{}, {te:.2} s); trace {:.4e} ({} samples, {tt:.2} s); density from {}×{} SLQ steps ({td:.2} s); wrote hessian.json, hessian_density.png/.svg, hessian_top.png/.svg",
            out.display(),
            h.net.as_str(),
            h.snapshot,
            h.step,
            h.free_parameters,
            h.top[0],
            h.bottom.first().copied().unwrap_or(f64::NAN),
            h.method,
            if h.method == "lanczos" {
                format!(
                    ", {} steps{}",
                    h.lanczos_steps,
                    if h.converged { "" } else { ", NOT converged: see residual_top" }
                )
            } else {
                String::new()
            },
            h.trace,
            h.trace_samples,
            o.density_vectors,
            o.density_steps
        );
    Ok(())
}

pub fn geometry(a: GeometryArgs) -> Result<()> {
    let GeometryArgs {
        run,
        out,
        reference,
        tau,
        delta,
        hessian_every,
    } = a;
    let label = reference.label();
    writable_out(&out)?;
    let r = open_run(&run)?;
    let pb = progress_bar(true, 2 * r.critic.rows as u64, "snapshots");
    let g =
        dynamics::plasticity::plasticity_with(&r, &label, tau, delta, hessian_every, &|| pb.inc(1))
            .map_err(|e| usage(e.0))?;
    pb.finish_and_clear();
    staged(&out, |d| {
        outputs::plots::write_geometry(&g, d).map_err(outputs_error)
    })?;
    let (c, a) = (g.critic.last().unwrap(), g.actor.last().unwrap());
    println!(
            "{}: {} snapshots on {} transitions of `{label}`; at the last, critic dormant {:.1} %, srank {}, drift {:.3}; actor dormant {:.1} %, srank {}, drift {:.3}; wrote geometry.csv, geometry.json, geometry.png/.svg",
            out.display(),
            g.critic.len(),
            g.batch_size,
            100.0 * c.dormant_ratio,
            c.srank,
            c.drift,
            100.0 * a.dormant_ratio,
            a.srank,
            a.drift
        );
    Ok(())
}

pub fn stability(a: StabilityArgs) -> Result<()> {
    let StabilityArgs {
        run,
        out,
        landscape: dirs,
    } = a;
    writable_out(&out)?;
    let r = open_run(&run)?;
    let lands = dirs
        .iter()
        .map(|d| landscape::Landscape::read(d).map_err(|e| usage(e.0)))
        .collect::<Result<Vec<_>>>()?;
    let s = eval::stability::stability(&r).map_err(|e| usage(e.0))?;
    staged(&out, |d| {
        outputs::plots::write_stability(&s, &lands, d).map_err(outputs_error)
    })?;
    let first = s.snapshots.iter().position(|l| l.spectral_radius < 1.0);
    let last = s.snapshots.last().expect("a run has snapshots");
    println!(
            "{}: {} snapshots; spectral radius at the last {:.6} (slowest mode ζ {:.3}, τ {:.3} s); {}; wrote stability.json, stability.csv, stability.png/.svg",
            out.display(),
            s.snapshots.len(),
            last.spectral_radius,
            last.slowest_damping,
            last.slowest_time_constant,
            match first {
                Some(k) => format!("locally stabilising first at snapshot {k} (episode {})", s.snapshot_episodes[k]),
                None => "never locally stabilising".into(),
            }
        );
    Ok(())
}

pub fn robustness(a: RobustnessArgs) -> Result<()> {
    let RobustnessArgs {
        run,
        out,
        plants,
        sizes,
        attitude,
        horizon,
        seed,
    } = a;
    if horizon == Some(0) {
        return Err(usage("--horizon 0: give at least one step"));
    }
    let opts = eval::robustness::RobustnessOptions {
        plants,
        sizes,
        attitude_deg: attitude,
        seed,
        horizon,
    };
    writable_out(&out)?;
    let r = open_run(&run)?;
    let pb = progress_bar(true, (plants * opts.sizes.len()) as u64, "plants");
    let t = std::time::Instant::now();
    let rb = eval::robustness::robustness(&r, &opts, &|| pb.inc(1)).map_err(|e| usage(e.0))?;
    let secs = t.elapsed().as_secs_f64();
    pb.finish_and_clear();
    staged(&out, |d| {
        rb.write(d).map_err(|e| usage(e.0))?;
        outputs::plots::robustness(&rb.json, d).map_err(outputs_error)
    })?;
    let per: Vec<String> = rb
        .json
        .sizes
        .iter()
        .map(|s| {
            format!(
                "±{} %: J̃_H median {:.4}, {:.0} % stabilised",
                s.size_percent,
                s.j_tilde_h_median,
                100.0 * s.success_rate
            )
        })
        .collect();
    println!(
            "{}: {} plants a size in {secs:.1} s; {}; wrote robustness.json, robustness.safetensors, robustness.png/.svg",
            out.display(),
            plants,
            per.join("; ")
        );
    Ok(())
}

pub fn landscape(a: LandscapeArgs) -> Result<()> {
    let LandscapeArgs {
        run,
        out,
        directions,
        reference,
        grid,
        seed,
        net,
        precision,
        half_width,
        vtk,
    } = a;
    let opts = landscape::Options {
        directions,
        reference,
        grid,
        seed,
        half_width,
        f64: precision == Precision::F64,
        ..Default::default()
    };
    landscape::check_options(&opts).map_err(|e| usage(e.0))?;
    // refused before the run is read when it cannot fit whatever the run (the memory
    // bound); the work bound needs the run's networks and is checked once they are read
    landscape::check_grid(grid, landscape::BYTES_PER_POINT, 0.0, "points")
        .map_err(|e| usage(e.0))?;
    if out.join("landscape.json").exists() {
        return Err(usage(format!(
                "--out {}: holds a landscape already; give another directory, or delete it to build this one there",
                out.display()
            )));
    }
    writable_out(&out)?;
    let l = build_landscape(&run, &opts, net, true)?;
    let ix = &l.json.indices;
    staged(&out, |d| {
        write_landscape(&l, d)?;
        if vtk {
            outputs::vtk::write(&l, d).map_err(outputs_error)?;
        }
        Ok(())
    })?;
    // said once everything is written, so a summary never precedes a failure
    println!(
            "{}: sharpness {}, basin {} (component {}), log κ {}, non-finite {:.1} %; wrote landscape.json, landscape.safetensors, surface and contour{} .png/.svg{}",
            out.display(),
            fmt_opt(ix.sharpness),
            fmt_opt(ix.basin_area_total),
            fmt_opt(ix.basin_area_component),
            fmt_opt(ix.log_kappa),
            100.0 * l.json.nonfinite_fraction,
            match &l.json.trust_region {
                Some(t) if t.clip_fraction.is_some() => ", trust_kl and trust_clip_fraction",
                Some(_) => ", trust_kl",
                None => "",
            },
            if vtk { ", landscape.vts, path.vtp" } else { "" }
        );
    Ok(())
}

pub fn report(a: ReportArgs) -> Result<()> {
    let progress = |line: &str| eprintln!("report: {line}");
    let (movies, page) = sweep::report(&a.runs, a.out.as_deref(), a.grid, a.gif, &progress)?;
    for m in movies {
        println!("{}", m.display());
    }
    println!("{}", page.display());
    Ok(())
}

pub fn views(a: ViewsArgs) -> Result<()> {
    let ViewsArgs {
        run,
        out,
        window,
        saturation,
    } = a;
    if !(saturation > 0.0 && saturation <= 1.0) {
        return Err(usage(format!(
            "--saturation {saturation}: a fraction of the bound in (0, 1] (0.98 by default)"
        )));
    }
    writable_out(&out)?;
    let v = outputs::views::views(&run, &out, window, saturation).map_err(outputs_error)?;
    for why in &v.skipped {
        eprintln!("note: {why}");
    }
    println!(
            "{}: mean |TD| {:.4} (last episode {:.4}, max {:.4}), final-episode saturation {:.1} %; wrote views.json and the views' .png/.svg",
            out.display(),
            v.td.mean_abs,
            v.td.last_episode_mean_abs,
            v.td.max_abs,
            100.0 * v.saturation.final_episode
        );
    Ok(())
}

pub fn sweep(a: SweepArgs) -> Result<()> {
    let SweepArgs {
        plan,
        dir,
        out,
        jobs,
        shard,
        resume,
        slurm,
        submit,
        tasks,
    } = a;
    if plan.as_os_str() == "merge" {
        let dir = dir.ok_or_else(|| usage("sweep merge: name the sweep directory"))?;
        return sweep::merge(&dir);
    }
    if let Some(d) = dir {
        return Err(usage(format!(
            "sweep: unexpected argument {}; the directory goes after --out",
            d.display()
        )));
    }
    let out = out.ok_or_else(|| usage("sweep: --out DIR is required"))?;
    if slurm {
        if shard.is_some() || resume {
            return Err(usage(
                "sweep --slurm: --shard and --resume are the array tasks' own; leave them out",
            ));
        }
        return sweep::slurm(&plan, &out, tasks, jobs, submit);
    }
    sweep::sweep(&plan, &out, jobs, shard.as_deref(), resume)
}

pub fn reproduce(a: ReproduceArgs) -> Result<()> {
    let ReproduceArgs {
        chapter,
        out,
        seeds,
        quick,
        resume,
        analyse_only,
        force,
        jobs,
        slurm,
        submit,
        tasks,
    } = a;
    let mode = sweep::Mode {
        resume,
        analyse_only,
        force,
        jobs,
        slurm: slurm.then_some((tasks, submit)),
    };
    match chapter {
        Chapter::Chapter3 => sweep::chapter3(&out, seeds, quick, &mode),
        _ if quick => Err(usage(format!(
            "--quick is for chapter3; {} runs in minutes already",
            chapter.to_possible_value().expect("not skipped").get_name()
        ))),
        Chapter::Chapter4 => sweep::chapter4(&out, seeds, &mode),
        Chapter::Chapter2 => sweep::chapter2(&out, seeds, &mode),
    }
}
