//! `rlscape train`: validate the config, train, and write the run with its evaluation rollout,
//! summary and figures.

use crate::error::{outputs_error, usage};
use crate::say::progress_bar;
use anyhow::Result;
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};

/// Set by Ctrl-C: training stops at the next episode boundary and the run says `interrupted`.
pub static STOP: AtomicBool = AtomicBool::new(false);

/// Set by a host process that keeps its own signal handlers (the Python package: Ctrl-C must
/// stay Python's KeyboardInterrupt in a notebook); the host then sets [`STOP`] itself.
pub static HOST_SIGNALS: AtomicBool = AtomicBool::new(false);

pub fn install_ctrlc() {
    if HOST_SIGNALS.load(Ordering::Relaxed) {
        return;
    }
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let _ = ctrlc::set_handler(|| STOP.store(true, Ordering::Relaxed));
    });
}

pub fn load_config(
    text: &str,
    seed: Option<u64>,
    sets: &[String],
) -> Result<agents::Config, agents::ConfigError> {
    let mut cfg = agents::Config::from_toml(text, sets)?;
    if let Some(s) = seed {
        cfg.seed = s;
    }
    Ok(cfg)
}

/// `RUN/summary.json`.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Summary {
    pub plant: String,
    pub seed: u64,
    pub status: String,
    pub diverged_at_step: Option<u64>,
    /// the evaluation rollout's outcome (balanced / stabilised / not-settled / failed)
    pub outcome: eval::perf::Outcome,
    pub j_tilde_h: f64,
    pub horizon: usize,
    pub gamma: f64,
    pub episodes: u64,
    pub steps: u64,
    pub final_episode_steps: u64,
    /// how many of the last episodes in a row reached the step cap without failing
    pub final_episodes_at_cap: u64,
    pub wall_seconds: f64,
    pub env_steps_per_second: f64,
    /// the evaluation rollout: steps, return Σ −cost, and (spacecraft) the attitude error
    /// (degrees) and rate ‖ω‖ at its end
    #[serde(default)]
    pub rollout_steps: u64,
    #[serde(default)]
    pub rollout_return: f64,
    #[serde(default)]
    pub final_error_deg: Option<f64>,
    #[serde(default)]
    pub final_rate: Option<f64>,
}

pub fn train_and_report(
    cfg: &agents::Config,
    out: &Path,
    figures: bool,
    bar: bool,
) -> Result<Summary> {
    if out.join("run.json").exists() {
        return Err(usage(format!(
            "{}: already holds a run; choose another --out or delete it",
            out.display()
        )));
    }
    install_ctrlc();
    let header = cfg.header();
    let analysis = header.analysis.clone();
    let writer = run::RunWriter::create(out, header)?;
    let pb = progress_bar(bar, 0, &format!("train {}", cfg.algorithm.name()));
    let mut on_progress = |p: agents::Progress| {
        pb.set_length(p.total);
        pb.set_position(p.done);
        pb.set_message(format!("{} {}", p.unit, p.message));
    };
    let t = agents::train(cfg, writer, &STOP, &mut on_progress)?;
    pb.finish_and_clear();

    let policy = eval::perf::Policy::of(&analysis);
    let (roll, eval) = eval::perf::evaluate(&cfg.plant, policy, &t.actor, analysis.gamma);
    write_rollout(&cfg.plant, &roll, &out.join("rollout.csv"))?;

    // the episodes from the log alone: the snapshots are read only for the figures
    let manifest = run::read_manifest(out)?;
    let episodes = run::read_episodes(out, &manifest)?;
    let cap = eval.horizon as u64;
    let at_cap = episodes
        .iter()
        .rev()
        .take_while(|e| !e.failed && e.steps == cap)
        .count() as u64;
    let attitude = roll.states.last().and_then(|x| cfg.plant.attitude_error(x));
    let summary = Summary {
        plant: cfg.plant.kind().into(),
        seed: cfg.seed,
        status: t.manifest.status.as_str().into(),
        diverged_at_step: t.manifest.diverged_at_step,
        outcome: eval.outcome,
        j_tilde_h: eval.j_tilde_h,
        horizon: eval.horizon,
        gamma: eval.gamma,
        episodes: t.episodes_run,
        steps: t.total_steps,
        final_episode_steps: episodes.last().map(|e| e.steps).unwrap_or(0),
        final_episodes_at_cap: at_cap,
        wall_seconds: t.wall_seconds,
        env_steps_per_second: t.total_steps as f64 / t.wall_seconds.max(1e-9),
        rollout_steps: roll.actions.len() as u64,
        rollout_return: -roll.costs.iter().sum::<f64>(),
        final_error_deg: attitude.map(|a| a.0.to_degrees()),
        final_rate: attitude.map(|a| a.1),
    };
    run::write_atomic(
        &out.join("summary.json"),
        serde_json::to_string_pretty(&summary)?.as_bytes(),
    )?;
    if figures {
        let run = run::Run::open(out)?;
        outputs::plots::training(&run, &cfg.plant, &roll, &out.join("figures"))
            .map_err(outputs_error)?;
    }
    Ok(summary)
}

/// `RUN/rollout.csv`: t, the states, the actions, the cost and the normalised cost; the last
/// row is the state the rollout ends in, its action and cost cells empty.
fn write_rollout(plant: &plants::Plant, r: &eval::perf::Rollout, path: &Path) -> Result<()> {
    let m = plant.action_dim();
    let mut s = String::from("t");
    for n in plant.state_names() {
        s.push(',');
        s.push_str(n);
    }
    for i in 1..=m {
        s.push_str(&format!(",u{i}"));
    }
    s.push_str(",cost,normalised_cost\n");
    for k in 0..r.actions.len() {
        s.push_str(&format!("{}", k as f64 * r.dt));
        for v in &r.states[k] {
            s.push_str(&format!(",{v}"));
        }
        for v in &r.actions[k] {
            s.push_str(&format!(",{v}"));
        }
        s.push_str(&format!(",{},{}\n", r.costs[k], r.normalised_costs[k]));
    }
    // the state it ends in (after the last action, or at the failure), with no action or cost
    let n = r.actions.len();
    if let Some(x) = r.states.get(n) {
        s.push_str(&format!("{}", n as f64 * r.dt));
        for v in x {
            s.push_str(&format!(",{v}"));
        }
        s.push_str(&",".repeat(m + 2));
        s.push('\n');
    }
    run::write_atomic(path, s.as_bytes())?;
    Ok(())
}
