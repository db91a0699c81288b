//! The non-landscape views of a run (thesis §4.2.2, Table 4.1; SPEC §5, §7): the time–TD–actor
//! trajectory, the state–TD map, TD by episode, actor saturation and TD statistics.
//!
//! Each is a pure function of a [`Run`] returning plain data that serialises to JSON (for a
//! file the CLI writes and the figures read). The `*_rows` functions compute the same from
//! already-read the step log rows, so a caller that wants several views reads the log once.
//! |TD| statistics skip non-finite values (a diverging run logs NaN) and are NaN when nothing
//! finite is left; NaN serialises as JSON `null`.

use crate::DynamicsError;
use landscape::directions;
use landscape::linalg::dot;
use run::{Matrix, Run, StepRow, Trace};
use serde::Serialize;

/// The time–TD–actor trajectory (Table 4.1, third index): per trace row k, the step, the
/// actor weights' PC1 coordinate and the mean |TD| of the `window` steps ending there.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TimeTdActor {
    /// the step of each trace row
    pub step: Vec<u64>,
    /// (w_k − w̄)·δ₁: the centred PC1 coordinate of the trace's actor weights (eq. 2.4–2.7),
    /// oriented so the first row's coordinate ≤ the last's
    pub actor_pc1: Vec<f64>,
    /// mean |TD| over the the step log rows with step in (step_k − window, step_k]; for a row
    /// before any step (the initial actor at step 0), over (step_k, step_k + window]
    pub mean_abs_td: Vec<f64>,
    /// the episode each row's step falls in (that of the step log's last row at or before it;
    /// the first episode for a row before any step)
    pub episode: Vec<u64>,
    /// mean |TD| over every step of that episode ([`td_by_episode`]'s value). A window of a
    /// fixed number of steps reads the phase of the episodes it falls on: chapter 4's
    /// stabilisers' episodes of ~850 steps meet a mean |TD| of 0.13 over their first 50 steps,
    /// 0.02–0.08 after, and their failing last step's TD carries the penalty (|TD| ≈ 17), so
    /// one 500-step window read ten times the next; an episode's mean does not
    pub episode_mean_abs_td: Vec<f64>,
    pub window: usize,
    /// PC1's explained-variance share
    pub pc1_explained_variance: f64,
}

/// The state–TD map (Table 4.1, fourth index): the trace's sampled states projected on their
/// first two principal components, with each state's |TD| and step.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StateTd {
    pub step: Vec<u64>,
    /// centred PC1 / PC2 coordinates (x_k − x̄)·v₁, (x_k − x̄)·v₂
    pub pc1: Vec<f64>,
    pub pc2: Vec<f64>,
    /// |TD| at each sampled state
    pub abs_td: Vec<f64>,
    /// explained-variance shares of PC1, PC2
    pub explained_variance: [f64; 2],
    /// the points: `peaks` (each bin's largest |TD|) or `samples` (every few steps)
    pub points: &'static str,
}

/// Per episode, the fraction of steps whose action has any component at the bound.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Saturation {
    /// a step counts when some |u_i − mid_i| ≥ fraction · half_i, the action space [low, high]
    /// having midpoint mid and half-width half
    pub fraction: f64,
    /// the action space's bounds, as the run's analysis section gives them
    pub low: Vec<f64>,
    pub high: Vec<f64>,
    /// episode numbers, ascending, as in the step log
    pub episodes: Vec<u64>,
    /// saturated share of each episode's steps
    pub per_episode: Vec<f64>,
    /// the last episode's share (NaN when the step log is empty)
    pub final_episode: f64,
}

/// |TD| over the whole of the step log.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct TdStats {
    pub mean_abs: f64,
    /// mean |TD| of the last episode in the step log
    pub last_episode_mean_abs: f64,
    pub max_abs: f64,
    /// TD values left out for being non-finite
    pub nonfinite: usize,
}

fn need_trace(run: &Run, what: &str) -> Result<Trace, DynamicsError> {
    run.trace()?.ok_or_else(|| {
        DynamicsError(format!(
            "{}: no trace.safetensors, so no {what}; re-train with trace recording on \
             (actor weights and states sampled every k steps)",
            run.dir.display()
        ))
    })
}

/// Centred coordinates of each row of `m` along `d`.
fn centred_coords(m: &Matrix, d: &[f64]) -> Vec<f64> {
    let mut mean = vec![0.0; m.cols];
    for i in 0..m.rows {
        for (a, v) in mean.iter_mut().zip(m.row(i)) {
            *a += v;
        }
    }
    mean.iter_mut().for_each(|a| *a /= m.rows as f64);
    let mut c = vec![0.0; m.cols];
    (0..m.rows)
        .map(|i| {
            for ((ci, v), mu) in c.iter_mut().zip(m.row(i)).zip(&mean) {
                *ci = v - mu;
            }
            dot(&c, d)
        })
        .collect()
}

/// Mean of |v| over the finite values; NaN when there are none.
fn mean_abs<'a>(v: impl IntoIterator<Item = &'a f64>) -> f64 {
    let (mut s, mut n) = (0.0, 0usize);
    for x in v {
        if x.is_finite() {
            s += x.abs();
            n += 1;
        }
    }
    if n == 0 {
        f64::NAN
    } else {
        s / n as f64
    }
}

/// The time–TD–actor trajectory of `run`: PCA of the trace's actor weights, and for each trace
/// row the mean |TD| of the `window` steps ending at its step.
pub fn time_td_actor(run: &Run, window: usize) -> Result<TimeTdActor, DynamicsError> {
    let t = need_trace(run, "time–TD–actor trajectory")?;
    time_td_actor_rows(
        &t,
        run.analysis().networks.actor.n_params(),
        &run.steps()?,
        window,
    )
}

/// [`time_td_actor`] from a trace (actor rows of `n_params` weights) and the step log rows.
pub fn time_td_actor_rows(
    t: &Trace,
    n_params: usize,
    steps: &[StepRow],
    window: usize,
) -> Result<TimeTdActor, DynamicsError> {
    if window == 0 {
        return Err(DynamicsError(
            "--window 0: the TD window needs at least 1 step".into(),
        ));
    }
    if t.actor.len() != t.actor_step.len() * n_params {
        return Err(DynamicsError(format!(
            "trace: {} actor values for {} rows of {n_params} weights; the trace does not \
             match the run's actor",
            t.actor.len(),
            t.actor_step.len()
        )));
    }
    let m = Matrix {
        rows: t.actor_step.len(),
        cols: n_params,
        data: t.actor.clone(),
    };
    let dirs = directions::pca(&m).map_err(|e| {
        DynamicsError(format!(
            "time–TD–actor: {e} (the trace's actor rows are the snapshots here; record the \
             trace more often)"
        ))
    })?;
    let actor_pc1 = centred_coords(&m, &dirs.delta);
    // the step log sorted by step (it is, as written), so each window is a contiguous range
    let mut log: Vec<&StepRow> = steps.iter().collect();
    log.sort_by_key(|r| r.step);
    let td = |rows: &[&StepRow]| mean_abs(rows.iter().map(|r| &r.td_error));
    let mean_abs_td = t
        .actor_step
        .iter()
        .map(|&s| {
            let lo = log.partition_point(|r| r.step + window as u64 <= s);
            let hi = log.partition_point(|r| r.step <= s);
            if lo < hi {
                td(&log[lo..hi])
            } else {
                // before any step (the initial actor, step 0): the TD it met, over the first
                // window after it
                let end = log.partition_point(|r| r.step <= s + window as u64);
                td(&log[hi..end])
            }
        })
        .collect();
    let episode: Vec<u64> = t
        .actor_step
        .iter()
        .map(|&s| {
            let k = log.partition_point(|r| r.step <= s);
            log.get(k.saturating_sub(1)).map_or(0, |r| r.episode)
        })
        .collect();
    let means: std::collections::HashMap<u64, f64> = by_episode(steps)
        .into_iter()
        .map(|(e, rows)| (e, td(&rows)))
        .collect();
    Ok(TimeTdActor {
        step: t.actor_step.clone(),
        actor_pc1,
        mean_abs_td,
        episode_mean_abs_td: episode
            .iter()
            .map(|e| means.get(e).copied().unwrap_or(f64::NAN))
            .collect(),
        episode,
        window,
        pc1_explained_variance: dirs.explained_variance[0],
    })
}

/// The state–TD map of `run`: PCA of the trace's per-bin peak states (its sampled states for a
/// run that kept no peaks), centred, their PC1 and PC2 coordinates with |TD| and step.
pub fn state_td(run: &Run) -> Result<StateTd, DynamicsError> {
    let t = need_trace(run, "state–TD map")?;
    state_td_trace(&t, run.state_dim())
}

/// [`state_td`] from a trace whose states have `n` components.
pub fn state_td_trace(t: &Trace, n: usize) -> Result<StateTd, DynamicsError> {
    // the per-bin peaks when the run kept them (a sample every few steps misses the large TD
    // errors the map is read for), else the regular samples
    let points = if t.peak_step.len() >= 3 {
        "peaks"
    } else {
        "samples"
    };
    let t = &if t.peak_step.len() >= 3 {
        Trace {
            state_step: t.peak_step.clone(),
            states: t.peak_states.clone(),
            state_td: t.peak_td.clone(),
            ..Default::default()
        }
    } else {
        t.clone()
    };
    if t.states.len() != t.state_step.len() * n || t.state_td.len() != t.state_step.len() {
        return Err(DynamicsError(format!(
            "trace: {} state values and {} TD values for {} rows of {n}-dimensional states; \
             the trace does not match the run's state dimension",
            t.states.len(),
            t.state_td.len(),
            t.state_step.len()
        )));
    }
    let m = Matrix {
        rows: t.state_step.len(),
        cols: n,
        data: t.states.clone(),
    };
    let dirs = directions::pca(&m).map_err(|e| {
        DynamicsError(format!(
            "state–TD: {e} (the trace's sampled states are the rows here; record states more \
             often)"
        ))
    })?;
    let pc1 = centred_coords(&m, &dirs.delta);
    // a 1-D state has no second component
    let pc2 = if n >= 2 {
        centred_coords(&m, &dirs.eta)
    } else {
        vec![0.0; m.rows]
    };
    Ok(StateTd {
        step: t.state_step.clone(),
        pc1,
        pc2,
        abs_td: t.state_td.iter().map(|v| v.abs()).collect(),
        explained_variance: [dirs.explained_variance[0], dirs.explained_variance[1]],
        points,
    })
}

/// Rows grouped by episode number, ascending (the step log is written in episode order; this
/// does not rely on it).
fn by_episode(steps: &[StepRow]) -> Vec<(u64, Vec<&StepRow>)> {
    let mut groups: std::collections::BTreeMap<u64, Vec<&StepRow>> = Default::default();
    for r in steps {
        groups.entry(r.episode).or_default().push(r);
    }
    groups.into_iter().collect()
}

/// Mean |TD| per episode from the step log: one value per episode present in the step log, in
/// ascending episode order (ADHDP episodes are 1, 2, …); non-finite TD values are skipped, NaN
/// when an episode has none.
pub fn td_by_episode(run: &Run) -> Result<Vec<f64>, DynamicsError> {
    Ok(td_by_episode_rows(&run.steps()?))
}

/// [`td_by_episode`] from the step log rows.
pub fn td_by_episode_rows(steps: &[StepRow]) -> Vec<f64> {
    by_episode(steps)
        .iter()
        .map(|(_, rows)| mean_abs(rows.iter().map(|r| &r.td_error)))
        .collect()
}

/// Per episode, the fraction of steps where any applied action component reaches `fraction` of
/// the way from the middle of the action space to its bound (the step log logs the applied
/// action); the thesis-style default fraction is 0.98.
pub fn saturation(run: &Run, fraction: f64) -> Result<Saturation, DynamicsError> {
    saturation_rows(&run.steps()?, &run.analysis().action, fraction)
}

/// [`saturation`] from the step log rows and the action space.
pub fn saturation_rows(
    steps: &[StepRow],
    action: &run::ActionSpace,
    fraction: f64,
) -> Result<Saturation, DynamicsError> {
    if !(fraction.is_finite() && fraction > 0.0) {
        return Err(DynamicsError(format!(
            "saturation fraction {fraction}: use a positive share of the bound (0.98 by default)"
        )));
    }
    // per component: the midpoint and the level |u − mid| must reach
    let (mid, level): (Vec<f64>, Vec<f64>) = action
        .low
        .iter()
        .zip(&action.high)
        .map(|(&lo, &hi)| {
            // a symmetric space keeps mid = 0 exactly, so |u − 0| = |u| bit for bit
            let mid = if lo == -hi { 0.0 } else { 0.5 * (lo + hi) };
            (mid, fraction * (hi - mid))
        })
        .unzip();
    let groups = by_episode(steps);
    let per_episode: Vec<f64> = groups
        .iter()
        .map(|(_, rows)| {
            let hit = rows
                .iter()
                .filter(|r| {
                    r.action
                        .iter()
                        .zip(mid.iter().zip(&level))
                        .any(|(u, (m, l))| (u - m).abs() >= *l)
                })
                .count();
            hit as f64 / rows.len() as f64
        })
        .collect();
    Ok(Saturation {
        fraction,
        low: action.low.clone(),
        high: action.high.clone(),
        episodes: groups.iter().map(|(e, _)| *e).collect(),
        final_episode: per_episode.last().copied().unwrap_or(f64::NAN),
        per_episode,
    })
}

/// |TD| statistics over the step log: mean, the last episode's mean, the maximum (finite values
/// only).
pub fn td_stats(run: &Run) -> Result<TdStats, DynamicsError> {
    Ok(td_stats_rows(&run.steps()?))
}

/// [`td_stats`] from the step log rows.
pub fn td_stats_rows(steps: &[StepRow]) -> TdStats {
    let last = steps.iter().map(|r| r.episode).max();
    let finite = steps.iter().filter(|r| r.td_error.is_finite());
    TdStats {
        mean_abs: mean_abs(steps.iter().map(|r| &r.td_error)),
        last_episode_mean_abs: mean_abs(
            steps
                .iter()
                .filter(|r| Some(r.episode) == last)
                .map(|r| &r.td_error),
        ),
        max_abs: finite
            .map(|r| r.td_error.abs())
            .fold(None, |m: Option<f64>, v| Some(m.map_or(v, |m| m.max(v))))
            .unwrap_or(f64::NAN),
        nonfinite: steps.iter().filter(|r| !r.td_error.is_finite()).count(),
    }
}
