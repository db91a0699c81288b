//! Sullivan et al.'s gradient scan (ICML 2022, "Cliff Diving"): at every actor snapshot, the
//! return along the direction the run's own actor objective descends — a training-time ×
//! step-size map in which a cliff is a step that loses most of the return.
//!
//! Split in two so the episodes can be flown anywhere: [`ScanPlan`] is the directions and the
//! points (the run alone), [`assemble`] turns the points' scores into the scan and its cliffs.
//! [`gradient_scan`] flies them on the run's plant; the Python package flies them on a
//! Gymnasium environment.

use crate::surface::{check_budget, cliffs_in, plant_of, range, write_pair, Episodes, Score};
use crate::surface::{Scored, SurfaceOptions};
use crate::EvalError;
use nn::Workspace;
use rayon::prelude::*;

/// `scan.json`: Sullivan et al.'s scan along the policy-gradient direction at every actor
/// snapshot — a training-time × step-size map of the return.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct ScanJson {
    pub run_status: String,
    /// the snapshots scanned (rows), and their episodes
    pub snapshots: Vec<usize>,
    pub snapshot_episodes: Vec<u64>,
    /// the step sizes (columns), in units of the filter-normalised direction
    pub steps: Vec<f64>,
    /// ‖∂L/∂w̃_a‖ of the actor loss at each scanned snapshot
    pub gradient_norm: Vec<f64>,
    /// [row, column] of every cliff (Sullivan et al.'s rule along each row, against the whole
    /// scan's range)
    pub cliffs: Vec<[usize; 2]>,
    pub episodes: usize,
    pub spread: f64,
    pub seed: u64,
    pub horizon: usize,
    pub gamma: f64,
    pub starts: Vec<Vec<f64>>,
    pub probe: String,
    pub steps_simulated: u64,
}

/// A gradient scan: its JSON and the score grids [snapshot][step].
pub struct Scan {
    pub json: ScanJson,
    pub mean_return: Vec<f64>,
    pub j_tilde_h: Vec<f64>,
    pub failure_rate: Vec<f64>,
}

/// What a scan scores, before any episode: at each actor snapshot k its weights w_k, the
/// descent direction d_k and the gradient's norm; the step sizes s_j, the same for every row.
pub struct ScanPlan {
    pub steps: Vec<f64>,
    pub rows: Vec<ScanRow>,
    /// where the actor objective's states came from
    pub probe: String,
}

pub struct ScanRow {
    pub gradient_norm: f64,
    pub w: Vec<f64>,
    pub d: Vec<f64>,
}

impl ScanPlan {
    /// The plan of `run`'s scan over `steps` step sizes from 0 to `max_step`: at each actor
    /// snapshot k, its own actor objective (eq. 4.4 with the critic of snapshot k on the actor
    /// landscape's probe states; SAC's soft objective; a policy-gradient surrogate on the
    /// rollout) at the reference `reference` gives the gradient g_k, and the direction is −g_k
    /// filter-normalised on w_k (Li et al., as the plane's filter directions are: a step of 1
    /// moves each neuron's weights by their own norm, biases held). Rows in parallel, each by
    /// the same sequential code: the same bits for any thread count.
    pub fn of(
        run: &run::Run,
        reference: &landscape::Reference,
        steps: usize,
        max_step: f64,
    ) -> Result<ScanPlan, EvalError> {
        if steps < 3 || !(max_step.is_finite() && max_step > 0.0) {
            return Err(EvalError(format!(
                "a scan needs at least 3 steps (--grid {steps}) and a positive --max-step ({max_step})"
            )));
        }
        let a = run.analysis();
        let label = reference.label();
        // the run's own actor objective at snapshot k, differentiated
        type Objective<'o> = Box<dyn Fn(usize) -> Result<Vec<f64>, EvalError> + Sync + 'o>;
        let (objective, probe): (Objective, String) = match &a.actor_loss {
            run::ActorLoss::CriticValue {
                critic,
                sign,
                probe,
            } => {
                let p = landscape::actor::probe_states(run, &label, *probe)?;
                let critics = run.snapshots(*critic).ok_or_else(|| {
                    EvalError(format!("the run has no {} snapshots", critic.as_str()))
                })?;
                let (sign, source) = (*sign, p.source.clone());
                let f: Objective = Box::new(move |k| {
                    let loss = landscape::actor::ActorLoss::new(
                        &a.networks.actor.mlp,
                        &a.networks.critic.mlp,
                        critics.row(k),
                        p.states.clone(),
                        sign,
                    )?;
                    Ok(loss.gradient(run.actor.row(k)))
                });
                (f, source)
            }
            run::ActorLoss::Soft { critics } => {
                // fail early, naming what is missing, rather than at every row
                landscape::actor::soft_actor_loss(run, &label, 0, critics)?;
                let source = format!("reference:{label} next states and their draws ε′");
                let label = label.clone();
                let f: Objective = Box::new(move |k| {
                    let (loss, _) = landscape::actor::soft_actor_loss(run, &label, k, critics)?;
                    Ok(loss.gradient(run.actor.row(k)))
                });
                (f, source)
            }
            run::ActorLoss::ClippedSurrogate { .. } | run::ActorLoss::PolicyGradient { .. } => {
                landscape::policy::PolicyLoss::of_run(run, &label, 0, true)?;
                let source = format!("rollout:{label}");
                let label = label.clone();
                let f: Objective = Box::new(move |k| {
                    let loss = landscape::policy::PolicyLoss::of_run(run, &label, k, true)?;
                    Ok(loss.gradient(run.actor.row(k)))
                });
                (f, source)
            }
            run::ActorLoss::None => {
                return Err(EvalError(
                    "the run's policy has no loss of its own (analysis.actor_loss.kind = \"none\", DQN's greedy policy): there is no gradient to scan along".into(),
                ))
            }
        };
        let actor = &a.networks.actor;
        let rows = (0..run.actor.rows)
            .into_par_iter()
            .map(|k| -> Result<ScanRow, EvalError> {
                let w = run.actor.row(k);
                let g = objective(k)?;
                let gradient_norm = g.iter().map(|v| v * v).sum::<f64>().sqrt();
                let mut d: Vec<f64> = g.iter().map(|v| -v).collect();
                let whole = std::iter::once(0..w.len()).collect::<Vec<_>>();
                landscape::directions::filter_normalize(&actor.mlp, &whole, w, &mut d);
                Ok(ScanRow {
                    gradient_norm,
                    w: w.to_vec(),
                    d,
                })
            })
            .collect::<Result<_, _>>()?;
        Ok(ScanPlan {
            steps: (0..steps)
                .map(|j| max_step * j as f64 / (steps - 1) as f64)
                .collect(),
            rows,
            probe,
        })
    }

    /// Point j of row k: w_k + s_j·d_k.
    pub fn point(&self, k: usize, j: usize, x: &mut [f64]) {
        let (r, s) = (&self.rows[k], self.steps[j]);
        for ((xi, wi), di) in x.iter_mut().zip(&r.w).zip(&r.d) {
            *xi = wi + s * di;
        }
    }
}

/// The scan of `run` on its plant: [`ScanPlan::of`] at `opts.plane.reference`, each point
/// scored by `opts`'s episodes. `tick` is called once per point.
pub fn gradient_scan(
    run: &run::Run,
    opts: &SurfaceOptions,
    steps: usize,
    max_step: f64,
    tick: &(dyn Fn() + Sync),
) -> Result<Scan, EvalError> {
    let plant = plant_of(run, "a gradient scan")?;
    if steps < 3 || opts.episodes == 0 || !(max_step.is_finite() && max_step > 0.0) {
        return Err(EvalError(format!(
            "a scan needs at least 3 steps (--grid {steps}), an episode a point (--episodes {}) and a positive --max-step ({max_step})",
            opts.episodes
        )));
    }
    check_budget(run, plant, opts, steps, false)?;
    let plan = ScanPlan::of(run, &opts.plane.reference, steps, max_step)?;
    let eps = Episodes::of(run, plant, opts);
    let scores: Vec<Vec<Score>> = (0..plan.rows.len())
        .into_par_iter()
        .map(|k| {
            let (mut ws, mut x) = (Workspace::default(), vec![0.0; plan.rows[k].w.len()]);
            (0..plan.steps.len())
                .map(|j| {
                    plan.point(k, j, &mut x);
                    let sc = eps.score(&x, &mut ws);
                    tick();
                    sc
                })
                .collect()
        })
        .collect();
    let (horizon, starts) = (eps.horizon, eps.starts.clone());
    Ok(assemble(
        run,
        opts,
        &plan,
        &scores.concat(),
        horizon,
        starts,
    ))
}

/// A scan from its points' scores (row-major [snapshot][step]), each of `opts.episodes`
/// episodes of at most `horizon` steps from `starts`: each row's cliffs are taken against the
/// whole scan's range, as Sullivan et al. measure them.
pub fn assemble(
    run: &run::Run,
    opts: &SurfaceOptions,
    plan: &ScanPlan,
    scores: &[Score],
    horizon: usize,
    starts: Vec<Vec<f64>>,
) -> Scan {
    let ns = plan.steps.len();
    let global = range(scores.iter().map(|s| s.mean_return));
    let mut cliffs = vec![];
    for (k, row) in scores.chunks(ns).enumerate() {
        let ret: Vec<f64> = row.iter().map(|s| s.mean_return).collect();
        cliffs.extend(cliffs_in(&ret, global).into_iter().map(|j| [k, j]));
    }
    let flat = |f: fn(&Score) -> f64| -> Vec<f64> { scores.iter().map(f).collect() };
    let json = ScanJson {
        run_status: run.manifest.status.as_str().into(),
        snapshots: (0..run.actor.rows).collect(),
        snapshot_episodes: run.episode.clone(),
        steps: plan.steps.clone(),
        gradient_norm: plan.rows.iter().map(|r| r.gradient_norm).collect(),
        cliffs,
        episodes: opts.episodes,
        spread: opts.spread,
        seed: opts.plane.seed,
        horizon,
        gamma: run.analysis().gamma,
        starts,
        probe: plan.probe.clone(),
        steps_simulated: scores
            .iter()
            .map(|s| (s.mean_steps * opts.episodes as f64).round() as u64)
            .sum(),
    };
    Scan {
        json,
        mean_return: flat(|s| s.mean_return),
        j_tilde_h: flat(|s| s.j_tilde_h),
        failure_rate: flat(|s| s.failure_rate),
    }
}

impl Scan {
    /// Write `scan.json` and `scan.safetensors` into `dir` (atomically each).
    pub fn write(&self, dir: &std::path::Path) -> Result<(), EvalError> {
        use run::Tensor;
        let (nk, ns) = (self.json.snapshots.len(), self.json.steps.len());
        let tensors = [
            Tensor::f64("mean_return", vec![nk, ns], &self.mean_return),
            Tensor::f64("j_tilde_h", vec![nk, ns], &self.j_tilde_h),
            Tensor::f64("failure_rate", vec![nk, ns], &self.failure_rate),
        ];
        write_pair(dir, "scan", &tensors, &self.json)
    }
}
