//! The actor loss (eq. 4.4) and its probe set.
//!
//! L_actor(w̃_a) = (1/|D|) Σ_{x ∈ D} J(x, π(x; w̃_a); w_c^r): the critic frozen at the reference
//! snapshot serves as the cost surrogate, π is the actor (with its output tanh and scale, as
//! the run's manifest describes it) and D a fixed set of probe states collected during
//! training — the trace's sampled states when the run recorded a trace, else the reference
//! batch's states. The critic's input is concat(x, u), as in the match loss.

use crate::grid::ParamLoss;
use crate::LandscapeError;
use nn::{MlpSpec, Workspace};
use run::Run;

/// eq. 4.4 with the critic weights and the probe states fixed.
pub struct ActorLoss<'a> {
    pub actor: &'a MlpSpec,
    pub critic: &'a MlpSpec,
    /// w_c^r, the frozen critic
    pub critic_w: &'a [f64],
    /// D, [|D|, n] row-major
    pub states: Vec<f64>,
}

/// Scratch of [`ActorLoss`]: one workspace serves the actor then the critic; `input` holds
/// concat(x, π(x)) for the critic.
#[derive(Default)]
pub struct ActorScratch {
    ws: Workspace<f64>,
    input: Vec<f64>,
}

impl<'a> ActorLoss<'a> {
    /// Checks that the critic's input is concat(state, action) of this actor and that the
    /// states fit its input.
    pub fn new(
        actor: &'a MlpSpec,
        critic: &'a MlpSpec,
        critic_w: &'a [f64],
        states: Vec<f64>,
    ) -> Result<Self, LandscapeError> {
        let (n, m) = (actor.n_inputs(), actor.n_outputs());
        if critic.n_inputs() != n + m || critic.n_outputs() != 1 {
            return Err(LandscapeError(format!(
                "actor loss: the critic takes {} inputs and gives {} outputs; eq. 4.4 needs a \
                 scalar critic of concat(state, action) = {} inputs",
                critic.n_inputs(),
                critic.n_outputs(),
                n + m
            )));
        }
        if critic_w.len() != critic.n_params() || !whole_rows(states.len(), n) {
            return Err(LandscapeError(format!(
                "actor loss: {} critic weights for {} parameters, {} state values for state \
                 dimension {n}",
                critic_w.len(),
                critic.n_params(),
                states.len()
            )));
        }
        Ok(ActorLoss {
            actor,
            critic,
            critic_w,
            states,
        })
    }
}

impl ParamLoss for ActorLoss<'_> {
    type Scratch = ActorScratch;

    fn eval(&self, w: &[f64], s: &mut ActorScratch) -> f64 {
        let (n, m) = (self.actor.n_inputs(), self.actor.n_outputs());
        let k = self.len();
        // π(x; w̃_a) for every probe state, batched
        let u = self.actor.forward(w, &self.states, k, &mut s.ws);
        s.input.clear();
        for (x, ui) in self.states.chunks_exact(n).zip(u.chunks_exact(m)) {
            s.input.extend_from_slice(x);
            s.input.extend_from_slice(ui);
        }
        // J(x, π(x); w_c^r), averaged in index order (the same bits on any thread)
        let j = self.critic.forward(self.critic_w, &s.input, k, &mut s.ws);
        let mut sum = 0.0;
        for v in j {
            sum += v;
        }
        sum / k as f64
    }

    fn len(&self) -> usize {
        self.states.len() / self.actor.n_inputs()
    }
}

/// `len` values make whole rows of `n` (written without `%`/`is_multiple_of`, which clippy
/// and the workspace's rust-version 1.80 disagree on).
fn whole_rows(len: usize, n: usize) -> bool {
    n > 0 && len / n * n == len
}

/// Where the probe states came from.
#[derive(Clone, Debug, PartialEq)]
pub struct Probe {
    /// D, [|D|, n] row-major, finite rows only
    pub states: Vec<f64>,
    /// `trace` (the trace's sampled states) or `reference:LABEL` (a reference batch's states)
    pub source: String,
    /// rows left out because a component was not finite
    pub dropped: usize,
}

/// The probe set D of eq. 4.4: the trace's states when the run has a trace with states, else
/// the states of the reference batch `label`. Rows with a non-finite component are left out
/// (a diverging run may have sampled some); an empty set is an error.
pub fn probe_states(run: &Run, label: &str) -> Result<Probe, LandscapeError> {
    let n = run.state_dim();
    let (states, source) = match run.trace()? {
        Some(t) if !t.state_step.is_empty() => (t.states, "trace".to_string()),
        _ => {
            let b = run.reference(label)?;
            if b.state_dim != n {
                return Err(LandscapeError(format!(
                    "reference batch `{label}` has {}-dimensional states; the actor takes {n}",
                    b.state_dim
                )));
            }
            (b.states, format!("reference:{label}"))
        }
    };
    if !whole_rows(states.len(), n) {
        return Err(LandscapeError(format!(
            "actor landscape: the probe states ({source}) hold {} values, not rows of the \
             actor's {n} inputs",
            states.len()
        )));
    }
    let rows = states.len() / n;
    let kept: Vec<f64> = states
        .chunks_exact(n)
        .filter(|x| x.iter().all(|v| v.is_finite()))
        .flatten()
        .copied()
        .collect();
    let dropped = rows - kept.len() / n;
    if kept.is_empty() {
        return Err(LandscapeError(format!(
            "actor landscape: the probe states ({source}) hold no finite state; record a trace \
             or a reference batch with finite states"
        )));
    }
    Ok(Probe {
        states: kept,
        source,
        dropped,
    })
}

/// The SAC actor loss (SPEC §5, SB3's actor loss): L(w̃_a) = mean over the probe set of
/// α·log π(a|x) − min(Q₁, Q₂)(x, a) with a = tanh(μ + σε) for frozen draws ε, the twin critics
/// and α frozen at the reference snapshot.
pub struct SacActorLoss<'a> {
    pub actor: nn::squashed::Actor,
    pub critic: &'a MlpSpec,
    pub critics: [&'a [f64]; 2],
    pub alpha: f64,
    /// probe states [K, n] and their noise draws [K, m]
    pub states: Vec<f64>,
    pub noise: Vec<f64>,
}

/// Scratch of [`SacActorLoss`].
#[derive(Default)]
pub struct SacActorScratch {
    actor: nn::squashed::ActorWorkspace<f64>,
    ws: Workspace<f64>,
}

impl ParamLoss for SacActorLoss<'_> {
    type Scratch = SacActorScratch;

    fn eval(&self, w: &[f64], s: &mut SacActorScratch) -> f64 {
        let k = self.len();
        self.actor
            .sample(w, &self.states, &self.noise, &mut s.actor);
        let q1 = self
            .critic
            .forward(self.critics[0], s.actor.obs_act(), k, &mut s.ws)
            .to_vec();
        let q2 = self
            .critic
            .forward(self.critics[1], s.actor.obs_act(), k, &mut s.ws);
        // summed in index order: the same bits on any thread; NaN propagates as torch.min
        let mut sum = 0.0;
        for ((a, b), lp) in q1.iter().zip(q2).zip(s.actor.log_prob()) {
            let q = if a <= b || a.is_nan() { *a } else { *b };
            sum += self.alpha * lp - q;
        }
        sum / k as f64
    }

    fn len(&self) -> usize {
        self.states.len() / self.actor.n_obs()
    }
}

/// The SAC actor loss of `run` at snapshot `r_idx`: the probe set is the reference batch
/// `label`'s next states with their recorded draws ε′ (the batch's only noise draws), rows with
/// a non-finite component left out.
pub fn sac_actor_loss<'a>(
    run: &'a Run,
    label: &str,
    r_idx: usize,
) -> Result<(SacActorLoss<'a>, Probe), LandscapeError> {
    let b = run.reference(label)?;
    let (n, m) = (b.state_dim, b.action_dim);
    if b.next_noise.len() != b.len() * m {
        return Err(LandscapeError(format!(
            "reference batch `{label}` has no noise draws (next_noise); the SAC actor loss needs \
             them frozen"
        )));
    }
    let c2 = run.snapshots("critic2").ok_or_else(|| {
        LandscapeError("a SAC run's snapshots need `critic2` for the actor loss".into())
    })?;
    let (mut states, mut noise) = (vec![], vec![]);
    let mut dropped = 0;
    for i in 0..b.len() {
        let (x, e) = (
            &b.next_states[i * n..(i + 1) * n],
            &b.next_noise[i * m..(i + 1) * m],
        );
        if x.iter().chain(e).all(|v| v.is_finite()) {
            states.extend_from_slice(x);
            noise.extend_from_slice(e);
        } else {
            dropped += 1;
        }
    }
    if states.is_empty() {
        return Err(LandscapeError(format!(
            "actor landscape: reference batch `{label}` holds no finite next state"
        )));
    }
    let spec = &run.manifest.networks.actor;
    let loss = SacActorLoss {
        actor: nn::squashed::Actor { net: spec.clone() },
        critic: &run.manifest.networks.critic,
        critics: [run.critic.row(r_idx), c2.row(r_idx)],
        alpha: run.log_alpha[r_idx].exp(),
        states,
        noise,
    };
    let probe = Probe {
        states: vec![],
        source: format!("reference:{label} next states and their draws ε′"),
        dropped,
    };
    Ok((loss, probe))
}
