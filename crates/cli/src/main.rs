//! `rlscape`: train actor–critic controllers, record them, and explain them with loss landscapes.

mod surface;

use anyhow::Result;
use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;
use sweep::{
    build_landscape, fmt_opt, open_run, outputs_error, progress_bar, staged, usage, writable_out,
    write_landscape, Interrupted, UsageError,
};

#[derive(Parser)]
#[command(
    name = "rlscape",
    version,
    about = "Interpretable actor-critic RL for control: train, record, and explain with loss landscapes"
)]
struct Cli {
    /// worker threads for grid evaluation (default: all cores); results do not depend on it
    #[arg(long, global = true)]
    threads: Option<usize>,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Train a controller from a TOML config and record the run
    Train {
        /// config file (see configs/)
        config: PathBuf,
        /// run directory to create
        #[arg(long)]
        out: PathBuf,
        /// seed (overrides the config's)
        #[arg(long)]
        seed: Option<u64>,
        /// override a config key, e.g. --set adhdp.episodes=20 (repeatable)
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
        /// skip the figures
        #[arg(long)]
        no_figures: bool,
    },
    /// Simulate a plant under a fixed controller
    Simulate {
        /// pd-baseline: the PD controller of thesis Fig. 2.5
        #[arg(long)]
        preset: String,
        /// output directory: trajectory.csv, summary.json, the figure
        #[arg(long)]
        out: PathBuf,
        /// simulated seconds
        #[arg(long, default_value_t = 100.0)]
        duration: f64,
    },
    /// Build a critic match loss landscape of a run
    Landscape {
        /// run directory
        run: PathBuf,
        /// output directory: landscape.json, landscape.safetensors, the figures
        #[arg(long)]
        out: PathBuf,
        #[arg(long, default_value = "pca", value_parser = landscape::DirectionKind::NAMES)]
        directions: String,
        /// final | episode-N | step-N (the run's reference batches)
        #[arg(long, default_value = "final")]
        reference: String,
        /// points per axis
        #[arg(long, default_value_t = 51)]
        grid: usize,
        /// seed of random directions
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// critic: the critic match loss (eq. 2.9); actor: the actor loss with the critics frozen
        /// (eq. 4.4, TD3's −Q₁, or SAC's α·log π − min Q, as the run's analysis section says)
        #[arg(long, default_value = "critic", value_parser = ["critic", "actor"])]
        net: String,
        /// run: evaluate the critic in the precision the run's networks computed in; f64: in f64
        #[arg(long, default_value = "run", value_parser = ["run", "f64"])]
        precision: String,
        /// also landscape.vts (the surface) and path.vtp (the path), VTK files ParaView opens
        #[arg(long)]
        vtk: bool,
    },
    /// The return surface of a run's policy (Sullivan et al. 2022) on its actor landscape's plane:
    /// at each point, K evaluation episodes of the plant without exploration
    Surface {
        /// run directory
        run: PathBuf,
        /// output directory: surface.json, surface.safetensors, the figures
        #[arg(long)]
        out: PathBuf,
        #[arg(long, default_value = "pca", value_parser = landscape::DirectionKind::NAMES)]
        directions: String,
        /// final | episode-N | step-N: the plane's centre, as for `landscape --net actor`
        #[arg(long, default_value = "final")]
        reference: String,
        /// points per axis
        #[arg(long, default_value_t = 31)]
        grid: usize,
        /// K: evaluation episodes at each point, the same K initial states at every point
        #[arg(long, default_value_t = 8)]
        episodes: usize,
        /// steps per episode (default: the plant's episode length)
        #[arg(long)]
        horizon: Option<usize>,
        /// episodes 1..K start at the plant's initial state moved by uniform draws in ±spread
        #[arg(long, default_value_t = 0.05)]
        spread: f64,
        /// seed of the initial states (and of random directions)
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// gradient: Sullivan et al.'s scan along the policy-gradient direction at every actor
        /// snapshot instead of the plane (--grid step sizes from 0 to --max-step)
        #[arg(long, value_parser = ["gradient"])]
        scan: Option<String>,
        /// the scan's largest step, in units of the filter-normalised direction
        #[arg(long, default_value_t = 1.0)]
        max_step: f64,
    },
    /// Plasticity and representation metrics of the critic and the actor at every snapshot:
    /// the τ-dormant ratio, the srank of the penultimate features, layer norms and the drift
    /// from initialisation, on a reference batch
    Geometry {
        /// run directory
        run: PathBuf,
        /// output directory: geometry.csv, geometry.json, the figure
        #[arg(long)]
        out: PathBuf,
        /// the reference batch the networks are evaluated on
        #[arg(long, default_value = "final")]
        reference: String,
        /// a neuron is dormant when its mean |activation| is at most τ of its layer's mean
        #[arg(long, default_value_t = 0.025)]
        tau: f64,
        /// srank keeps the singular values holding 1 − δ of their sum
        #[arg(long, default_value_t = 0.01)]
        delta: f64,
        /// the critic match loss's curvature at every this many snapshots (0: none; default:
        /// every one for a critic of ≤ 20 000 parameters, else 10 across the run)
        #[arg(long)]
        hessian_every: Option<usize>,
    },
    /// The Hessian spectrum of the critic match loss or the actor loss at one snapshot: the
    /// top and bottom eigenvalues (the whole spectrum for small networks, else Lanczos on exact
    /// Hessian–vector products), Hutchinson's trace, and the density by stochastic Lanczos
    /// quadrature
    Hessian {
        /// run directory
        run: PathBuf,
        /// output directory: hessian.json, hessian_density.png/.svg, hessian_top.png/.svg
        #[arg(long)]
        out: PathBuf,
        /// critic: the critic match loss (eq. 2.9); actor: the actor loss, its critics frozen
        #[arg(long, default_value = "critic", value_parser = ["critic", "actor"])]
        net: String,
        /// final | episode-N | step-N: the reference batch (targets, probe states)
        #[arg(long, default_value = "final")]
        reference: String,
        /// the snapshot (default: the reference batch's)
        #[arg(long)]
        snapshot: Option<usize>,
        /// largest eigenvalues wanted
        #[arg(long, default_value_t = 20)]
        top: usize,
        /// smallest eigenvalues wanted
        #[arg(long, default_value_t = 5)]
        bottom: usize,
        /// auto: the whole Hessian up to 2000 free parameters, else Lanczos
        #[arg(long, default_value = "auto", value_parser = ["auto", "exact", "lanczos"])]
        method: String,
        /// Lanczos's step limit (default 10k + 100, k the larger of --top and --bottom)
        #[arg(long)]
        max_steps: Option<usize>,
        /// Hutchinson's Rademacher samples for the trace
        #[arg(long, default_value_t = 50)]
        trace_samples: usize,
        /// SLQ: start vectors, and Lanczos steps for each
        #[arg(long, default_value_t = 4)]
        density_vectors: usize,
        #[arg(long, default_value_t = 80)]
        density_steps: usize,
        /// seed of the Lanczos start, the trace's and the density's draws
        #[arg(long, default_value_t = 0)]
        seed: u64,
    },
    /// The closed loop of every actor snapshot linearised at the target state: its eigenvalues,
    /// spectral radius and the damping of its slowest mode, beside the snapshot's J̃_H
    Stability {
        /// run directory
        run: PathBuf,
        /// output directory: stability.json, stability.csv, the figure
        #[arg(long)]
        out: PathBuf,
        /// landscape directories of the run (`landscape --reference ...`): their indices are
        /// drawn at their reference snapshots beside the spectral radius
        #[arg(long)]
        landscape: Vec<PathBuf>,
    },
    /// How the final policy fares on N sampled spacecraft at each inertia perturbation size
    /// (principal moments scaled by up to ±x %, axes turned), and over initial attitudes
    Robustness {
        /// run directory (a spacecraft run)
        run: PathBuf,
        /// output directory: robustness.json, robustness.safetensors, the figure
        #[arg(long)]
        out: PathBuf,
        /// N: plants at each size
        #[arg(long, default_value_t = 256)]
        plants: usize,
        /// perturbation sizes in per cent, each below 100
        #[arg(long, value_delimiter = ',', default_values_t = [0.0, 5.0, 10.0, 20.0, 40.0])]
        sizes: Vec<f64>,
        /// the largest initial-attitude turn, in degrees (0: the plant's own attitude)
        #[arg(long, default_value_t = 0.0)]
        attitude: f64,
        /// steps per episode (default: the plant's episode length)
        #[arg(long)]
        horizon: Option<usize>,
        #[arg(long, default_value_t = 0)]
        seed: u64,
    },
    /// One offline HTML page of runs side by side: critic and actor surfaces, contours with
    /// the path, the landscape movie, indices, training curves and the chapter-4 views
    /// (plotly.min.js: $RLSCAPE_PLOTLY, else fetched once from npm into ~/.cache/rlscape/plotly)
    Report {
        /// run directories
        #[arg(required = true)]
        runs: Vec<PathBuf>,
        /// output directory: report.html and plotly.min.js
        #[arg(long)]
        out: PathBuf,
        /// points per axis of every landscape
        #[arg(long, default_value_t = 51)]
        grid: usize,
        /// also each run's landscape movie as an animated GIF, movie-K.gif (K from 1)
        #[arg(long)]
        gif: bool,
    },
    /// The chapter-4 views of a run: time–TD–actor, state–TD, TD by episode, saturation
    Views {
        /// run directory
        run: PathBuf,
        /// output directory: views.json and the figures
        #[arg(long)]
        out: PathBuf,
        /// steps in the TD window of the time–TD–actor trajectory
        #[arg(long, default_value_t = 500)]
        window: usize,
        /// a step is saturated when any |u_i| reaches this fraction of u_max
        #[arg(long, default_value_t = 0.98)]
        saturation: f64,
    },
    /// Run a plan's configs × factor levels × seeds, each trained and analysed, in parallel or
    /// as one shard of a cluster array; `rlscape sweep merge DIR` gathers the results
    Sweep {
        /// the plan (TOML; see plans/), or `merge` followed by a sweep directory
        plan: PathBuf,
        /// with `merge`: the sweep directory
        dir: Option<PathBuf>,
        /// sweep directory to create (or, with --resume or --shard, the same plan's)
        #[arg(long)]
        out: Option<PathBuf>,
        /// runs at a time (default: one per core)
        #[arg(long)]
        jobs: Option<usize>,
        /// i/n: run only the plan's runs k with k mod n = i (default from
        /// SLURM_ARRAY_TASK_ID and SLURM_ARRAY_TASK_COUNT, else 0/1)
        #[arg(long)]
        shard: Option<String>,
        /// keep the finished runs already in --out and do the rest
        #[arg(long)]
        resume: bool,
        /// write DIR/sweep.sbatch (an array of --tasks shards, --jobs cores each) and
        /// DIR/merge.sbatch instead of running
        #[arg(long)]
        slurm: bool,
        /// with --slurm: submit both, the merge after the array
        #[arg(long, requires = "slurm")]
        submit: bool,
        /// with --slurm: array tasks (default: the runs, at most 16)
        #[arg(long, requires = "slurm")]
        tasks: Option<usize>,
    },
    /// Regenerate a thesis chapter's results
    Reproduce {
        /// chapter2 | chapter3 | chapter4
        #[arg(value_parser = ["chapter2", "chapter3", "chapter4"])]
        chapter: String,
        /// output directory: new or empty (with --resume or --analyse-only: the chapter's own)
        #[arg(long)]
        out: PathBuf,
        /// seeds 0..N: chapter2 per plant (default 10); chapter3 of convergent and of
        /// divergent SAC (default 5); chapter4 per variant (default 5)
        #[arg(long)]
        seeds: Option<u64>,
        /// chapter3: a tenth of every run, for a first look (not the thesis's settings)
        #[arg(long)]
        quick: bool,
        /// keep the finished runs already in --out and train only the rest
        #[arg(long)]
        resume: bool,
        /// train nothing; write the chapter's tables from the finished runs in --out
        #[arg(long)]
        analyse_only: bool,
        /// replace an earlier output of this chapter in --out (only the files it writes)
        #[arg(long, conflicts_with_all = ["resume", "analyse_only"])]
        force: bool,
        /// runs at a time (default: one per core); with --slurm, cores per array task
        #[arg(long)]
        jobs: Option<usize>,
        /// write DIR/sweep.sbatch (the runs as an array of shards) and DIR/merge.sbatch (the
        /// merge and the chapter's tables) instead of running
        #[arg(long, conflicts_with_all = ["resume", "analyse_only"])]
        slurm: bool,
        /// with --slurm: submit both, the merge after the array
        #[arg(long, requires = "slurm")]
        submit: bool,
        /// with --slurm: array tasks (default: the runs, at most 16)
        #[arg(long, requires = "slurm")]
        tasks: Option<usize>,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    if let Some(t) = cli.threads {
        // more threads than a few per core only cost: 5000 took 51 s to start
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        let max = 4 * cores;
        if t == 0 || t > max {
            eprintln!(
                "error: --threads {t}: use 1 to {max} (4 per core on this machine's {cores})"
            );
            return ExitCode::from(2);
        }
        let _ = rayon::ThreadPoolBuilder::new()
            .num_threads(t)
            .build_global();
    }
    // the products' kernels are chosen once, on first use: a bad choice is refused up front
    if let Err(e) = nn::gemm_packed_from_env() {
        eprintln!("error: {e}");
        return ExitCode::from(2);
    }
    match run(cli.command) {
        // Ctrl-C or SIGTERM: the run is marked interrupted and analysable; the exit says it
        // did not finish, as shells expect
        Ok(()) if sweep::train::STOP.load(std::sync::atomic::Ordering::Relaxed) => {
            eprintln!("interrupted: the run is marked `interrupted` and stays analysable");
            ExitCode::from(130)
        }
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if e.downcast_ref::<Interrupted>().is_some() => {
            eprintln!("{e}");
            ExitCode::from(130)
        }
        Err(e) => {
            let line = format!("{e:#}").replace('\n', " ");
            eprintln!("error: {line}");
            if e.downcast_ref::<UsageError>().is_some() {
                ExitCode::from(2)
            } else {
                ExitCode::from(1)
            }
        }
    }
}

fn run(cmd: Command) -> Result<()> {
    match cmd {
        Command::Train {
            config,
            out,
            seed,
            sets,
            no_figures,
        } => {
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
        Command::Simulate {
            preset,
            out,
            duration,
        } => sweep::simulate::simulate(&preset, &out, duration),
        Command::Hessian {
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
        } => {
            let o = landscape::hessian::Options {
                target: if net == "actor" {
                    landscape::hessian::Target::Actor
                } else {
                    landscape::hessian::Target::Critic
                },
                reference: landscape::Reference::parse(&reference).map_err(|e| usage(e.0))?,
                snapshot,
                top,
                bottom,
                exact: match method.as_str() {
                    "exact" => Some(true),
                    "lanczos" => Some(false),
                    _ => None,
                },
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
        Command::Geometry {
            run,
            out,
            reference,
            tau,
            delta,
            hessian_every,
        } => {
            let label = landscape::Reference::parse(&reference)
                .map_err(|e| usage(e.0))?
                .label();
            writable_out(&out)?;
            let r = open_run(&run)?;
            let pb = progress_bar(true, 2 * r.critic.rows as u64, "snapshots");
            let g = dynamics::plasticity::plasticity_with(
                &r,
                &label,
                tau,
                delta,
                hessian_every,
                &|| pb.inc(1),
            )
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
        Command::Stability {
            run,
            out,
            landscape: dirs,
        } => {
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
        Command::Robustness {
            run,
            out,
            plants,
            sizes,
            attitude,
            horizon,
            seed,
        } => {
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
            let rb =
                eval::robustness::robustness(&r, &opts, &|| pb.inc(1)).map_err(|e| usage(e.0))?;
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
        Command::Surface {
            run,
            out,
            directions,
            reference,
            grid,
            episodes,
            horizon,
            spread,
            seed,
            scan,
            max_step,
        } => surface::run(surface::Args {
            run,
            out,
            directions,
            reference,
            grid,
            episodes,
            horizon,
            spread,
            seed,
            scan: scan.is_some(),
            max_step,
        }),
        Command::Landscape {
            run,
            out,
            directions,
            reference,
            grid,
            seed,
            net,
            precision,
            vtk,
        } => {
            let opts = landscape::Options {
                directions: direction_kind(&directions),
                reference: landscape::Reference::parse(&reference).map_err(|e| usage(e.0))?,
                grid,
                seed,
                f64: precision == "f64",
                ..Default::default()
            };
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
            let l = build_landscape(&run, &opts, net == "actor", true)?;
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
                "{}: sharpness {}, basin {} (component {}), log κ {}, non-finite {:.1} %; wrote landscape.json, landscape.safetensors, surface and contour .png/.svg{}",
                out.display(),
                fmt_opt(ix.sharpness),
                fmt_opt(ix.basin_area_total),
                fmt_opt(ix.basin_area_component),
                fmt_opt(ix.log_kappa),
                100.0 * l.json.nonfinite_fraction,
                if vtk { ", landscape.vts, path.vtp" } else { "" }
            );
            Ok(())
        }
        Command::Report {
            runs,
            out,
            grid,
            gif,
        } => {
            let runs: Vec<outputs::report::Entry> = runs
                .into_iter()
                .map(|r| outputs::report::Entry {
                    name: r.display().to_string(),
                    run: r,
                    built: None,
                })
                .collect();
            // the runs and the grid before plotly is fetched or anything written
            outputs::report::check(&runs, grid).map_err(outputs_error)?;
            writable_out(&out)?;
            let plotly = outputs::report::plotly().map_err(outputs_error)?;
            let n = runs.len();
            let progress = |k: usize, name: &str| eprintln!("report: {name} ({} of {n})", k + 1);
            let movies = outputs::report::write(&runs, &out, grid, &plotly, gif, &progress)
                .map_err(outputs_error)?;
            for m in movies {
                println!("{}", m.display());
            }
            println!("{}", out.join("report.html").display());
            Ok(())
        }
        Command::Views {
            run,
            out,
            window,
            saturation,
        } => {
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
        Command::Sweep {
            plan,
            dir,
            out,
            jobs,
            shard,
            resume,
            slurm,
            submit,
            tasks,
        } => {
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
        Command::Reproduce {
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
        } => {
            let mode = sweep::Mode {
                resume,
                analyse_only,
                force,
                jobs,
                slurm: slurm.then_some((tasks, submit)),
            };
            match chapter.as_str() {
                "chapter3" => sweep::chapter3(&out, seeds, quick, &mode),
                _ if quick => Err(usage(format!(
                    "--quick is for chapter3; {chapter} runs in minutes already"
                ))),
                "chapter4" => sweep::chapter4(&out, seeds, &mode),
                _ => sweep::chapter2(&out, seeds, &mode),
            }
        }
    }
}

/// `--directions` (clap has checked it is one of [`landscape::DirectionKind::NAMES`]).
fn direction_kind(name: &str) -> landscape::DirectionKind {
    landscape::DirectionKind::parse(name).expect("clap checked the name")
}
