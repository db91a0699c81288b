//! The command line, defined once: every command's arguments and their help. `--help` and
//! `docs/reference.md` are generated from here.

use clap::builder::{PossibleValuesParser, TypedValueParser};
use clap::{Args, Parser, Subcommand, ValueEnum};
use std::path::PathBuf;

/// A choice among a library type's names (`DirectionKind::NAMES`, `NetKind::NAMES`), parsed into
/// that type: the names and their parser stay the library's, and `--help` lists them.
fn choice<T: Clone + Send + Sync + 'static>(
    names: &'static [&'static str],
    parse: fn(&str) -> Option<T>,
) -> impl TypedValueParser<Value = T> {
    PossibleValuesParser::new(names).map(move |s| parse(&s).expect("one of the listed names"))
}

/// `--reference final | episode-N | step-N`.
fn reference(s: &str) -> Result<landscape::Reference, String> {
    // clap names the flag and the value already
    landscape::Reference::parse(s).map_err(|e| {
        let own = format!("--reference {s}: ");
        e.0.strip_prefix(&own).map_or(e.0.clone(), str::to_string)
    })
}

/// The precision a critic landscape is evaluated in.
#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Precision {
    /// the precision the run's networks computed in
    Run,
    /// f64
    F64,
}

/// `surface --scan`: a scan instead of the plane.
#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Scan {
    /// Sullivan et al.'s scan along the policy-gradient direction at every actor snapshot
    Gradient,
}

/// How `hessian` finds the spectrum's ends.
#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Method {
    /// the whole Hessian up to 2000 free parameters, else Lanczos
    Auto,
    /// the whole Hessian, a column per product
    Exact,
    /// Lanczos on exact Hessian–vector products
    Lanczos,
}

impl Method {
    /// `hessian::Options::exact`: forced whole, forced Lanczos, or by size.
    pub fn exact(self) -> Option<bool> {
        match self {
            Method::Auto => None,
            Method::Exact => Some(true),
            Method::Lanczos => Some(false),
        }
    }
}

/// A thesis chapter `reproduce` regenerates.
#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Chapter {
    Chapter2,
    Chapter3,
    Chapter4,
}

#[derive(Parser)]
#[command(
    name = "rlscape",
    version,
    about = "Interpretable actor-critic RL for control: train, record, and explain with loss landscapes"
)]
pub struct Cli {
    /// worker threads for grid evaluation (default: all cores); results do not depend on it
    #[arg(long, global = true)]
    pub threads: Option<usize>,
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand)]
pub enum Command {
    /// Train a controller from a TOML config and record the run
    Train(TrainArgs),
    /// Simulate a plant under a fixed controller
    Simulate(SimulateArgs),
    /// Build a critic match loss landscape of a run
    Landscape(LandscapeArgs),
    /// The return surface of a run's policy (Sullivan et al. 2022) on its actor landscape's plane:
    /// at each point, K evaluation episodes of the plant without exploration
    Surface(SurfaceArgs),
    /// Plasticity and representation metrics of the critic and the actor at every snapshot:
    /// the τ-dormant ratio, the srank of the penultimate features, layer norms and the drift
    /// from initialisation, on a reference batch
    Geometry(GeometryArgs),
    /// The Hessian spectrum of the critic match loss or the actor loss at one snapshot: the
    /// top and bottom eigenvalues (the whole spectrum for small networks, else Lanczos on exact
    /// Hessian–vector products), Hutchinson's trace, and the density by stochastic Lanczos
    /// quadrature
    Hessian(HessianArgs),
    /// The closed loop of every actor snapshot linearised at the target state: its eigenvalues,
    /// spectral radius and the damping of its slowest mode, beside the snapshot's J̃_H
    Stability(StabilityArgs),
    /// How the final policy fares on N sampled spacecraft at each inertia perturbation size
    /// (principal moments scaled by up to ±x %, axes turned), and over initial attitudes
    Robustness(RobustnessArgs),
    /// One offline HTML page of runs side by side: critic and actor surfaces, contours with
    /// the path, the landscape movie, indices, training curves and the chapter-4 views; of a
    /// sweep directory, the sweep's page, a click from any point to that run's own page
    /// (plotly.min.js: $RLSCAPE_PLOTLY, else fetched once from npm into ~/.cache/rlscape/plotly)
    Report(ReportArgs),
    /// The chapter-4 views of a run: time–TD–actor, state–TD, TD by episode, saturation
    Views(ViewsArgs),
    /// Run a plan's configs × factor levels × seeds, each trained and analysed, in parallel or
    /// as one shard of a cluster array; `rlscape sweep merge DIR` gathers the results
    Sweep(SweepArgs),
    /// Regenerate a thesis chapter's results
    Reproduce(ReproduceArgs),
}

#[derive(Args)]
pub struct TrainArgs {
    /// config file (see configs/)
    pub config: PathBuf,
    /// run directory to create
    #[arg(long)]
    pub out: PathBuf,
    /// seed (overrides the config's)
    #[arg(long)]
    pub seed: Option<u64>,
    /// override a config key, e.g. --set adhdp.episodes=20 (repeatable)
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    /// skip the figures
    #[arg(long)]
    pub no_figures: bool,
}

#[derive(Args)]
pub struct SimulateArgs {
    /// pd-baseline: the PD controller of thesis Fig. 2.5
    #[arg(long)]
    pub preset: String,
    /// output directory: trajectory.csv, summary.json, the figure
    #[arg(long)]
    pub out: PathBuf,
    /// simulated seconds
    #[arg(long, default_value_t = 100.0)]
    pub duration: f64,
}

#[derive(Args)]
pub struct LandscapeArgs {
    /// run directory
    pub run: PathBuf,
    /// output directory: landscape.json, landscape.safetensors, the figures
    #[arg(long)]
    pub out: PathBuf,
    /// the plane's directions: the PCA of the snapshots, random or filter-normalised random
    /// directions, or the top Hessian eigenvectors
    #[arg(long, default_value = "pca", value_parser = choice(&landscape::DirectionKind::NAMES, landscape::DirectionKind::parse))]
    pub directions: landscape::DirectionKind,
    /// final | episode-N | step-N (the run's reference batches)
    #[arg(long, default_value = "final", value_parser = reference)]
    pub reference: landscape::Reference,
    /// points per axis
    #[arg(long, default_value_t = 51)]
    pub grid: usize,
    /// seed of random directions
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// critic: the critic match loss (eq. 2.9; an on-policy run's value loss, DQN's TD loss);
    /// actor: the actor loss with the critics frozen (eq. 4.4, TD3's −Q₁, SAC's α·log π − min Q,
    /// PPO's clipped surrogate with its trust region, as the run's analysis section says)
    #[arg(long, default_value = "critic", value_parser = choice(&run::NetKind::NAMES, run::NetKind::parse))]
    pub net: run::NetKind,
    /// run: evaluate the critic in the precision the run's networks computed in; f64: in f64
    #[arg(long, value_enum, default_value_t = Precision::Run)]
    pub precision: Precision,
    /// both axes' half-width in plane units (default: 1.25 × the path's extent, at least 1): a
    /// plane zoomed on its centre, e.g. on a PPO update's trust region
    #[arg(long)]
    pub half_width: Option<f64>,
    /// also landscape.vts (the surface) and path.vtp (the path), VTK files ParaView opens
    #[arg(long)]
    pub vtk: bool,
}

#[derive(Args)]
pub struct SurfaceArgs {
    /// run directory
    pub run: PathBuf,
    /// output directory: surface.json, surface.safetensors, the figures
    #[arg(long)]
    pub out: PathBuf,
    /// the plane's directions: the PCA of the snapshots, random or filter-normalised random
    /// directions, or the top Hessian eigenvectors
    #[arg(long, default_value = "pca", value_parser = choice(&landscape::DirectionKind::NAMES, landscape::DirectionKind::parse))]
    pub directions: landscape::DirectionKind,
    /// final | episode-N | step-N: the plane's centre, as for `landscape --net actor`
    #[arg(long, default_value = "final", value_parser = reference)]
    pub reference: landscape::Reference,
    /// points per axis
    #[arg(long, default_value_t = 31)]
    pub grid: usize,
    /// K: evaluation episodes at each point, the same K initial states at every point
    #[arg(long, default_value_t = 8)]
    pub episodes: usize,
    /// steps per episode (default: the plant's episode length)
    #[arg(long)]
    pub horizon: Option<usize>,
    /// episodes 1..K start at the plant's initial state moved by uniform draws in ±spread
    #[arg(long, default_value_t = 0.05)]
    pub spread: f64,
    /// seed of the initial states (and of random directions)
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// gradient: Sullivan et al.'s scan along the policy-gradient direction at every actor
    /// snapshot instead of the plane (--grid step sizes from 0 to --max-step)
    #[arg(long, value_enum)]
    pub scan: Option<Scan>,
    /// the scan's largest step, in units of the filter-normalised direction
    #[arg(long, default_value_t = 1.0)]
    pub max_step: f64,
}

#[derive(Args)]
pub struct GeometryArgs {
    /// run directory
    pub run: PathBuf,
    /// output directory: geometry.csv, geometry.json, the figure
    #[arg(long)]
    pub out: PathBuf,
    /// the reference batch the networks are evaluated on
    #[arg(long, default_value = "final", value_parser = reference)]
    pub reference: landscape::Reference,
    /// a neuron is dormant when its mean |activation| is at most τ of its layer's mean
    #[arg(long, default_value_t = 0.025)]
    pub tau: f64,
    /// srank keeps the singular values holding 1 − δ of their sum
    #[arg(long, default_value_t = 0.01)]
    pub delta: f64,
    /// the critic match loss's curvature at every this many snapshots (0: none; default:
    /// every one for a critic of ≤ 20 000 parameters, else 10 across the run)
    #[arg(long)]
    pub hessian_every: Option<usize>,
}

#[derive(Args)]
pub struct HessianArgs {
    /// run directory
    pub run: PathBuf,
    /// output directory: hessian.json, hessian_density.png/.svg, hessian_top.png/.svg
    #[arg(long)]
    pub out: PathBuf,
    /// critic: the critic match loss (eq. 2.9); actor: the actor loss, its critics frozen
    #[arg(long, default_value = "critic", value_parser = choice(&run::NetKind::NAMES, run::NetKind::parse))]
    pub net: run::NetKind,
    /// final | episode-N | step-N: the reference batch (targets, probe states)
    #[arg(long, default_value = "final", value_parser = reference)]
    pub reference: landscape::Reference,
    /// the snapshot (default: the reference batch's)
    #[arg(long)]
    pub snapshot: Option<usize>,
    /// largest eigenvalues wanted
    #[arg(long, default_value_t = 20)]
    pub top: usize,
    /// smallest eigenvalues wanted
    #[arg(long, default_value_t = 5)]
    pub bottom: usize,
    /// auto: the whole Hessian up to 2000 free parameters, else Lanczos
    #[arg(long, value_enum, default_value_t = Method::Auto)]
    pub method: Method,
    /// Lanczos's step limit (default 10k + 100, k the larger of --top and --bottom)
    #[arg(long)]
    pub max_steps: Option<usize>,
    /// Hutchinson's Rademacher samples for the trace
    #[arg(long, default_value_t = 50)]
    pub trace_samples: usize,
    /// SLQ: start vectors of the density
    #[arg(long, default_value_t = 4)]
    pub density_vectors: usize,
    /// SLQ: Lanczos steps for each start vector
    #[arg(long, default_value_t = 80)]
    pub density_steps: usize,
    /// seed of the Lanczos start, the trace's and the density's draws
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

#[derive(Args)]
pub struct StabilityArgs {
    /// run directory
    pub run: PathBuf,
    /// output directory: stability.json, stability.csv, the figure
    #[arg(long)]
    pub out: PathBuf,
    /// landscape directories of the run (`landscape --reference ...`): their indices are
    /// drawn at their reference snapshots beside the spectral radius
    #[arg(long)]
    pub landscape: Vec<PathBuf>,
}

#[derive(Args)]
pub struct RobustnessArgs {
    /// run directory (a spacecraft run)
    pub run: PathBuf,
    /// output directory: robustness.json, robustness.safetensors, the figure
    #[arg(long)]
    pub out: PathBuf,
    /// N: plants at each size
    #[arg(long, default_value_t = 256)]
    pub plants: usize,
    /// perturbation sizes in per cent, each below 100
    #[arg(long, value_delimiter = ',', default_values_t = [0.0, 5.0, 10.0, 20.0, 40.0])]
    pub sizes: Vec<f64>,
    /// the largest initial-attitude turn, in degrees (0: the plant's own attitude)
    #[arg(long, default_value_t = 0.0)]
    pub attitude: f64,
    /// steps per episode (default: the plant's episode length)
    #[arg(long)]
    pub horizon: Option<usize>,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

#[derive(Args)]
pub struct ReportArgs {
    /// run directories, or one sweep directory (its page: sweep.html and runs/ID.html)
    #[arg(required = true)]
    pub runs: Vec<PathBuf>,
    /// output directory: report.html and plotly.min.js (for a sweep: sweep.html, runs/ID.html
    /// and plotly.min.js, by default in SWEEP_DIR/report)
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// points per axis of every landscape the page builds [default: 51; for a sweep, its
    /// final critic landscape's]
    #[arg(long)]
    pub grid: Option<usize>,
    /// also each run's landscape movie as an animated GIF, movie-K.gif (K from 1)
    #[arg(long)]
    pub gif: bool,
}

#[derive(Args)]
pub struct ViewsArgs {
    /// run directory
    pub run: PathBuf,
    /// output directory: views.json and the figures
    #[arg(long)]
    pub out: PathBuf,
    /// steps in the TD window of the time–TD–actor trajectory
    #[arg(long, default_value_t = 500)]
    pub window: usize,
    /// a step is saturated when any |u_i| reaches this fraction of u_max
    #[arg(long, default_value_t = 0.98)]
    pub saturation: f64,
}

#[derive(Args)]
pub struct SweepArgs {
    /// the plan (TOML; see plans/), or `merge` followed by a sweep directory
    pub plan: PathBuf,
    /// with `merge`: the sweep directory
    pub dir: Option<PathBuf>,
    /// sweep directory to create (or, with --resume or --shard, the same plan's)
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// runs at a time (default: one per core)
    #[arg(long)]
    pub jobs: Option<usize>,
    /// i/n: run only the plan's runs k with k mod n = i (default from
    /// SLURM_ARRAY_TASK_ID and SLURM_ARRAY_TASK_COUNT, else 0/1)
    #[arg(long)]
    pub shard: Option<String>,
    /// keep the finished runs already in --out and do the rest
    #[arg(long)]
    pub resume: bool,
    /// write DIR/sweep.sbatch (an array of --tasks shards, --jobs cores each) and
    /// DIR/merge.sbatch instead of running
    #[arg(long)]
    pub slurm: bool,
    /// with --slurm: submit both, the merge after the array
    #[arg(long, requires = "slurm")]
    pub submit: bool,
    /// with --slurm: array tasks (default: the runs, at most 16)
    #[arg(long, requires = "slurm")]
    pub tasks: Option<usize>,
}

#[derive(Args)]
pub struct ReproduceArgs {
    /// chapter2 | chapter3 | chapter4
    #[arg(value_enum)]
    pub chapter: Chapter,
    /// output directory: new or empty (with --resume or --analyse-only: the chapter's own)
    #[arg(long)]
    pub out: PathBuf,
    /// seeds 0..N: chapter2 per plant (default 10); chapter3 of convergent and of
    /// divergent SAC (default 5); chapter4 per variant (default 5)
    #[arg(long)]
    pub seeds: Option<u64>,
    /// chapter3: a tenth of every run, for a first look (not the thesis's settings)
    #[arg(long)]
    pub quick: bool,
    /// keep the finished runs already in --out and train only the rest
    #[arg(long)]
    pub resume: bool,
    /// train nothing; write the chapter's tables from the finished runs in --out
    #[arg(long)]
    pub analyse_only: bool,
    /// replace an earlier output of this chapter in --out (only the files it writes)
    #[arg(long, conflicts_with_all = ["resume", "analyse_only"])]
    pub force: bool,
    /// runs at a time (default: one per core); with --slurm, cores per array task
    #[arg(long)]
    pub jobs: Option<usize>,
    /// write DIR/sweep.sbatch (the runs as an array of shards) and DIR/merge.sbatch (the
    /// merge and the chapter's tables) instead of running
    #[arg(long, conflicts_with_all = ["resume", "analyse_only"])]
    pub slurm: bool,
    /// with --slurm: submit both, the merge after the array
    #[arg(long, requires = "slurm")]
    pub submit: bool,
    /// with --slurm: array tasks (default: the runs, at most 16)
    #[arg(long, requires = "slurm")]
    pub tasks: Option<usize>,
}
