//! Return surfaces of the policy (Sullivan et al., ICML 2022, "Cliff Diving: Exploring Reward
//! Surfaces in Reinforcement Learning Environments"): what the closed loop returns when the
//! actor's weights move on a plane, where a landscape shows what a loss says of them.
//!
//! A point w of the plane is scored by K evaluation episodes of the plant under the
//! deterministic policy π(·; w), without exploration, each from its own seeded initial state.
//! Every point uses the same K initial states, so the surface is smooth in the weights and not
//! in the noise, and every point is computed by the same sequential code whatever the thread
//! count (as [`landscape::grid`]'s losses are), so the surface is bit-identical for 1 or N threads.

use crate::perf::{performance_index, Policy};
use nn::Workspace;
use plants::Plant;
use rand::{Rng, SeedableRng};
use rayon::prelude::*;

/// What K evaluation episodes of one weight vector give.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Score {
    /// mean over the episodes of the undiscounted return, −Σ_t c_t (the plant's stage costs,
    /// its failure penalty included), over at most the horizon
    pub mean_return: f64,
    /// mean of J̃_H (eq. 2.14–2.16) over the episodes
    pub j_tilde_h: f64,
    /// the fraction of the episodes in which the plant failed
    pub failure_rate: f64,
    /// the mean episode length in steps (an episode stops at a failure)
    pub mean_steps: f64,
}

/// A closed loop that scores a weight vector: a run's plant and policy ([`Episodes`]), or a
/// planted case whose answer is known.
pub trait Scored: Sync {
    fn score(&self, w: &[f64], ws: &mut Workspace<f64>) -> Score;
}

/// K seeded evaluation episodes of a plant under a run's deterministic policy.
pub struct Episodes<'a> {
    pub plant: &'a Plant,
    pub policy: Policy<'a>,
    /// the K initial states
    pub starts: Vec<Vec<f64>>,
    /// steps per episode (an episode stops earlier at a failure)
    pub horizon: usize,
    /// J̃_H's discount
    pub gamma: f64,
}

impl<'a> Episodes<'a> {
    /// The K episodes `opts` asks for, of `plant` under `run`'s deterministic policy.
    pub fn of(run: &'a run::Run, plant: &'a Plant, opts: &SurfaceOptions) -> Self {
        let a = run.analysis();
        Episodes {
            plant,
            policy: Policy::of(a),
            starts: starts(plant, opts.episodes, opts.spread, opts.plane.seed),
            horizon: opts.horizon.unwrap_or(plant.max_steps()),
            gamma: a.gamma,
        }
    }
}

/// The sizes of a return surface or scan against the budgets (`run::limits`), before any
/// episode: the horizon first (one episode), then the episodes (one point of them), then the
/// points, `--grid n`'s: n² of them on a plane (`square`), else n at each of the `rows` actor
/// snapshots, so the refusal names the size that cannot fit and the largest that does.
pub(crate) fn check_budget(
    run: &run::Run,
    plant: &Plant,
    opts: &SurfaceOptions,
    n: usize,
    square: bool,
) -> Result<(), crate::EvalError> {
    use run::limits::check_memory;
    let e = crate::EvalError;
    let horizon = opts.horizon.unwrap_or(plant.max_steps()) as u64;
    let step = run.analysis().networks.actor.mlp.n_params() as f64 + run::limits::PLANT_STEP_COST;
    check_memory(
        "--horizon",
        horizon,
        crate::perf::ROLLOUT_BYTES_PER_STEP * rayon::current_num_threads() as f64,
        "the rollouts flown at once",
    )
    .map_err(e)?;
    // the initial states, one vector each
    check_memory(
        "--episodes",
        opts.episodes as u64,
        64.0 + 8.0 * plant.state_dim() as f64,
        "the initial states",
    )
    .map_err(e)?;
    // a plane's n² points, or n step sizes at each snapshot
    let per = if square {
        step
    } else {
        step * run.actor.rows.max(1) as f64
    };
    run::limits::check_product(
        &[
            ("--horizon", horizon, false),
            ("--episodes", opts.episodes as u64, false),
            ("--grid", n as u64, square),
        ],
        per,
        "the points' episodes' steps",
    )
    .map_err(e)
}

/// The plant of `run`, or an error saying that `what` needs one.
pub fn plant_of<'a>(run: &'a run::Run, what: &str) -> Result<&'a Plant, crate::EvalError> {
    run.manifest.plant.as_ref().ok_or_else(|| {
        crate::EvalError(format!(
            "{what} needs a plant that rlscape can step; this run has none ({})",
            run.manifest
                .environment
                .as_deref()
                .unwrap_or("no environment named")
        ))
    })
}

/// `dir/STEM.safetensors` and `dir/STEM.json`, each written atomically.
pub(crate) fn write_pair(
    dir: &std::path::Path,
    stem: &str,
    tensors: &[run::Tensor],
    json: &impl serde::Serialize,
) -> Result<(), crate::EvalError> {
    std::fs::create_dir_all(dir)
        .map_err(|e| crate::EvalError(format!("{}: cannot create ({e})", dir.display())))?;
    run::write_atomic(
        &dir.join(format!("{stem}.safetensors")),
        &run::encode(tensors),
    )?;
    let text = serde_json::to_vec_pretty(json).expect("serialises");
    run::write_atomic(&dir.join(format!("{stem}.json")), &text)?;
    Ok(())
}

impl Scored for Episodes<'_> {
    fn score(&self, w: &[f64], ws: &mut Workspace<f64>) -> Score {
        let mut s = Score::default();
        for x0 in &self.starts {
            let r = crate::perf::rollout_from(self.plant, self.policy, w, x0, self.horizon, ws);
            s.mean_return -= r.costs.iter().sum::<f64>();
            s.j_tilde_h += performance_index(&r, self.gamma, self.horizon);
            s.failure_rate += f64::from(u8::from(r.failed_at.is_some()));
            s.mean_steps += r.costs.len() as f64;
        }
        let k = self.starts.len() as f64;
        Score {
            mean_return: s.mean_return / k,
            j_tilde_h: s.j_tilde_h / k,
            failure_rate: s.failure_rate / k,
            mean_steps: s.mean_steps / k,
        }
    }
}

/// The K initial states of a surface: episode 0 starts at the plant's own initial state, and
/// episode k > 0 at that state with each component moved by a uniform draw from
/// [−spread, spread] (Gymnasium's CartPole resets with 0.05; a quaternion is renormalised), from
/// a ChaCha8 stream of `seed`.
pub fn starts(plant: &Plant, k: usize, spread: f64, seed: u64) -> Vec<Vec<f64>> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let x0 = plant.initial_state();
    (0..k)
        .map(|i| {
            if i == 0 {
                return x0.clone();
            }
            let mut x: Vec<f64> = x0
                .iter()
                .map(|v| v + rng.gen_range(-spread..=spread))
                .collect();
            plant.project(&mut x);
            x
        })
        .collect()
}

/// The score at every point center + α_i δ + β_j η, row-major [i][j], in parallel over the
/// rows, each point by the same sequential code. `tick` is called once per point.
pub fn grid<S: Scored + ?Sized>(
    scored: &S,
    center: &[f64],
    delta: &[f64],
    eta: &[f64],
    alpha: &[f64],
    beta: &[f64],
    tick: &(dyn Fn() + Sync),
) -> Vec<Score> {
    landscape::grid::eval_plane(center, delta, alpha, Workspace::default, |line, w, ws| {
        beta.iter()
            .map(|&b| {
                landscape::grid::line_point(line, eta, b, w);
                let s = scored.score(w, ws);
                tick();
                s
            })
            .collect()
    })
}

/// Sullivan et al.'s cliffs along a 1-D profile of returns: point i is one when its return
/// drops to at most half of point i − 1's *and* the drop exceeds a quarter of the profile's
/// range (max − min). "Half" is taken of the return above the profile's minimum, so the rule is
/// defined for costs (negative returns) too; for a profile whose minimum is 0 it is theirs
/// exactly. Non-finite points are never cliffs, nor compared against.
pub fn cliffs(profile: &[f64]) -> Vec<usize> {
    cliffs_in(profile, range(profile.iter().copied()))
}

/// The finite values' (min, max).
pub(crate) fn range(v: impl Iterator<Item = f64>) -> (f64, f64) {
    v.filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| {
            (l.min(v), h.max(v))
        })
}

/// [`cliffs`] measured against the range (min, max) of a whole map (a gradient scan's rows
/// against the scan's global range, as Sullivan et al. measure it).
pub fn cliffs_in(profile: &[f64], (lo, hi): (f64, f64)) -> Vec<usize> {
    if !hi.is_finite() || hi <= lo {
        return vec![];
    }
    (1..profile.len())
        .filter(|&i| {
            let (prev, cur) = (profile[i - 1], profile[i]);
            prev.is_finite()
                && cur.is_finite()
                && cur - lo <= 0.5 * (prev - lo)
                && prev - cur > 0.25 * (hi - lo)
        })
        .collect()
}

/// How a return surface is made (`rlscape surface`): the plane's options are the actor
/// landscape's, so the two grids align.
#[derive(Clone, Debug)]
pub struct SurfaceOptions {
    pub plane: landscape::Options,
    /// K: evaluation episodes at each point
    pub episodes: usize,
    /// the half-width of the uniform draw that moves episodes 1..K's initial states
    pub spread: f64,
    /// steps per episode; the plant's own episode length when None
    pub horizon: Option<usize>,
}

/// `surface.json`.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct SurfaceJson {
    pub directions: landscape::directions::DirectionKind,
    pub reference: String,
    pub reference_snapshot: usize,
    pub reference_episode: u64,
    pub run_status: String,
    pub alpha: Vec<f64>,
    pub beta: Vec<f64>,
    /// the actor snapshots' projections on the plane
    pub trajectory: Vec<[f64; 2]>,
    pub trajectory_residual: Vec<f64>,
    /// residual above the landscape's off-plane threshold
    pub trajectory_off_plane: Vec<bool>,
    pub snapshot_episodes: Vec<u64>,
    /// the score of each actor snapshot itself (the learning curve in return)
    pub trajectory_return: Vec<f64>,
    pub trajectory_j_tilde_h: Vec<f64>,
    pub trajectory_failure_rate: Vec<f64>,
    pub episodes: usize,
    pub spread: f64,
    pub seed: u64,
    pub horizon: usize,
    pub gamma: f64,
    /// the K initial states
    pub starts: Vec<Vec<f64>>,
    pub return_at_reference: f64,
    pub j_tilde_h_at_reference: f64,
    pub failure_rate_at_reference: f64,
    /// Sullivan et al.'s cliffs along the grid's row and column through the reference (grid
    /// indices along β and along α)
    pub cliffs_along_beta: Vec<usize>,
    pub cliffs_along_alpha: Vec<usize>,
    pub nonfinite_fraction: f64,
    /// plant steps simulated over the grid
    pub steps_simulated: u64,
    /// how faithfully the actor loss (`landscape --net actor` on this plane) orders the
    /// policies by their return: Spearman's ρ between the two over the grid (−1: exactly as
    /// the return does, lower loss being better for both signs of critic)
    pub actor_loss_rank_correlation: Option<RankCorrelation>,
    /// why there is no correlation, when there is none
    pub actor_loss_note: Option<String>,
}

/// Spearman's ρ between the actor loss and the mean return over the grid points where both
/// are finite, and over those where no episode failed (the region a controller must stay in).
#[derive(Clone, Copy, Debug, serde::Serialize, serde::Deserialize)]
pub struct RankCorrelation {
    pub all: Option<f64>,
    pub points: usize,
    pub no_failure: Option<f64>,
    pub no_failure_points: usize,
}

/// A return surface: its JSON and its three grids [α][β], with the plane's vectors.
pub struct Surface {
    pub json: SurfaceJson,
    pub mean_return: Vec<f64>,
    pub j_tilde_h: Vec<f64>,
    pub failure_rate: Vec<f64>,
    /// the actor loss on the same grid, when the run's actor landscape could be built
    pub actor_loss: Option<Vec<f64>>,
    pub center: Vec<f64>,
    pub delta: Vec<f64>,
    pub eta: Vec<f64>,
}

/// The return surface of `run`'s actor on its actor landscape's plane. `tick` is called once
/// per grid point.
pub fn surface(
    run: &run::Run,
    opts: &SurfaceOptions,
    tick: &(dyn Fn() + Sync),
) -> Result<Surface, crate::EvalError> {
    use crate::EvalError;
    let plant = plant_of(run, "a return surface")?;
    if opts.episodes == 0 {
        return Err(EvalError(
            "--episodes 0: a point needs at least one evaluation episode (8 by default)".into(),
        ));
    }
    if !(opts.spread.is_finite() && opts.spread >= 0.0) {
        return Err(EvalError(format!(
            "--spread {}: give a half-width ≥ 0 for the initial states' draw",
            opts.spread
        )));
    }
    check_budget(run, plant, opts, opts.plane.grid, true)?;
    let plane = landscape::actor_plane(run, &opts.plane)?;
    let eps = Episodes::of(run, plant, opts);
    let horizon = eps.horizon;
    let (center, dirs) = (&plane.center, &plane.dirs);
    let g = grid(
        &eps,
        center,
        &dirs.delta,
        &dirs.eta,
        &plane.alpha,
        &plane.beta,
        tick,
    );
    let along: Vec<Score> = (0..run.actor.rows)
        .into_par_iter()
        .map_init(Workspace::default, |ws, k| eps.score(run.actor.row(k), ws))
        .collect();
    Ok(assemble(
        run,
        opts,
        plane,
        &g,
        &along,
        horizon,
        eps.starts.clone(),
    ))
}

/// A surface from its scores: `g` at every grid point of `plane` (row-major [i][j]) and
/// `along` at every actor snapshot, each of `opts.episodes` episodes of at most `horizon` steps
/// from `starts` — flown by [`Episodes`] on a plant, or by the Python package on a Gymnasium
/// environment. The cliffs, the actor loss on the same plane and its rank correlation with the
/// return are taken here for both.
pub fn assemble(
    run: &run::Run,
    opts: &SurfaceOptions,
    plane: landscape::Plane,
    g: &[Score],
    along: &[Score],
    horizon: usize,
    starts: Vec<Vec<f64>>,
) -> Surface {
    let a = run.analysis();
    let dirs = &plane.dirs;
    let r = plane.reference_snapshot;
    let (na, nb) = (plane.alpha.len(), plane.beta.len());
    let ret: Vec<f64> = g.iter().map(|s| s.mean_return).collect();
    // the grid's row and column nearest the reference (the plane's origin)
    let nearest = |axis: &[f64]| {
        (0..axis.len())
            .min_by(|&i, &j| axis[i].abs().total_cmp(&axis[j].abs()))
            .unwrap_or(0)
    };
    let (i0, j0) = (nearest(&plane.alpha), nearest(&plane.beta));
    // the actor loss on the same plane (the same options make the same plane)
    let (actor_loss, note) = match landscape::actor_landscape(run, &opts.plane, &|| {}) {
        Ok(l) => (Some(l.loss), None),
        Err(e) => (None, Some(format!("no actor landscape: {}", e.0))),
    };
    let correlation = actor_loss.as_ref().map(|l| {
        let pairs = |keep: &dyn Fn(usize) -> bool| -> (Vec<f64>, Vec<f64>) {
            (0..ret.len())
                .filter(|&k| l[k].is_finite() && ret[k].is_finite() && keep(k))
                .map(|k| (l[k], ret[k]))
                .unzip()
        };
        let (la, ra) = pairs(&|_| true);
        let (ls, rs) = pairs(&|k| g[k].failure_rate == 0.0);
        RankCorrelation {
            all: stats::spearman(&la, &ra),
            points: la.len(),
            no_failure: stats::spearman(&ls, &rs),
            no_failure_points: ls.len(),
        }
    });
    let row: Vec<f64> = ret[i0 * nb..(i0 + 1) * nb].to_vec();
    let col: Vec<f64> = (0..na).map(|i| ret[i * nb + j0]).collect();
    let json = SurfaceJson {
        directions: dirs.kind,
        reference: opts.plane.reference.label(),
        reference_snapshot: r,
        reference_episode: run.episode[r],
        run_status: run.manifest.status.as_str().into(),
        alpha: plane.alpha.clone(),
        beta: plane.beta.clone(),
        trajectory: plane.trajectory.clone(),
        trajectory_residual: plane.residual.clone(),
        trajectory_off_plane: plane
            .residual
            .iter()
            .map(|r| *r > opts.plane.off_plane)
            .collect(),
        snapshot_episodes: run.episode.clone(),
        trajectory_return: along.iter().map(|s| s.mean_return).collect(),
        trajectory_j_tilde_h: along.iter().map(|s| s.j_tilde_h).collect(),
        trajectory_failure_rate: along.iter().map(|s| s.failure_rate).collect(),
        episodes: opts.episodes,
        spread: opts.spread,
        seed: opts.plane.seed,
        horizon,
        gamma: a.gamma,
        starts,
        return_at_reference: along[r].mean_return,
        j_tilde_h_at_reference: along[r].j_tilde_h,
        failure_rate_at_reference: along[r].failure_rate,
        cliffs_along_beta: cliffs(&row),
        cliffs_along_alpha: cliffs(&col),
        nonfinite_fraction: ret.iter().filter(|v| !v.is_finite()).count() as f64 / ret.len() as f64,
        steps_simulated: g
            .iter()
            .map(|s| (s.mean_steps * opts.episodes as f64).round() as u64)
            .sum(),
        actor_loss_rank_correlation: correlation,
        actor_loss_note: note,
    };
    Surface {
        json,
        mean_return: ret,
        j_tilde_h: g.iter().map(|s| s.j_tilde_h).collect(),
        failure_rate: g.iter().map(|s| s.failure_rate).collect(),
        actor_loss,
        center: plane.center,
        delta: plane.dirs.delta,
        eta: plane.dirs.eta,
    }
}

impl Surface {
    /// Write `surface.json` and `surface.safetensors` into `dir` (atomically each).
    pub fn write(&self, dir: &std::path::Path) -> Result<(), crate::EvalError> {
        use run::Tensor;
        let (na, nb) = (self.json.alpha.len(), self.json.beta.len());
        let p = self.center.len();
        let mut tensors = vec![
            Tensor::f64("mean_return", vec![na, nb], &self.mean_return),
            Tensor::f64("j_tilde_h", vec![na, nb], &self.j_tilde_h),
            Tensor::f64("failure_rate", vec![na, nb], &self.failure_rate),
            Tensor::f64("center", vec![p], &self.center),
            Tensor::f64("delta", vec![p], &self.delta),
            Tensor::f64("eta", vec![p], &self.eta),
        ];
        if let Some(l) = &self.actor_loss {
            tensors.push(Tensor::f64("actor_loss", vec![na, nb], l));
        }
        write_pair(dir, "surface", &tensors, &self.json)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cliffs_are_where_the_rule_places_them_by_hand() {
        // range 0..10: a drop 10 → 4 halves it and exceeds 2.5 (cliff at 2); 8 → 5 exceeds
        // 2.5 but not half (no cliff); 6 → 2 does both (cliff at 7); 2 → 0.9 halves it
        // but drops only 1.1 (no cliff)
        let p = [9.0, 10.0, 4.0, 8.0, 5.0, 5.5, 6.0, 2.0, 0.9, 0.0];
        assert_eq!(cliffs(&p), [2, 7]);
        // the same profile as costs (shifted below zero): the same cliffs
        let c: Vec<f64> = p.iter().map(|v| v - 100.0).collect();
        assert_eq!(cliffs(&c), [2, 7]);
        // a flat profile, and NaNs, have none
        assert!(cliffs(&[3.0; 5]).is_empty());
        assert_eq!(cliffs(&[10.0, f64::NAN, 0.0, 10.0, 0.0]), [4]);
        // against a wider (global) range, the 10 → 4 drop (6) is under a quarter of 40 and the
        // 6 → 2 drop too; against [0, 20] only the first exceeds 5
        assert!(cliffs_in(&p, (0.0, 40.0)).is_empty());
        assert_eq!(cliffs_in(&p, (0.0, 20.0)), [2]);
    }
}
