//! The actor losses of a run's analysis section, and their probe sets.
//!
//! Critic value (eq. 4.4): L_actor(w̃_a) = sign · (1/|D|) Σ_{x ∈ D} Q(x, π(x; w̃_a); w_c^r): the
//! critic frozen at the reference snapshot serves as the surrogate, π is the deterministic actor
//! (its output tanh and scale as the analysis section describes it) and D a fixed set of probe
//! states — the trace's sampled states, or the reference batch's. sign = +1 for a cost critic
//! (ADHDP's J), −1 for a reward critic (TD3's −Q₁). The critic's input is concat(x, u), as in
//! the match loss. Soft: SB3's SAC actor loss, [`SoftActorLoss`].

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
    /// +1: minimise a cost-to-go; −1: maximise a return
    pub sign: f64,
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
        sign: f64,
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
            sign,
        })
    }
}

impl ActorLoss<'_> {
    /// ∂L/∂w̃_a at `w`: eq. 4.4 differentiated through the frozen critic into the actor,
    /// (sign / |D|) Σ_x (∂Q/∂u)(x, π(x)) · ∂π/∂w̃_a — the direction the run's own actor update
    /// descends (exact, by the networks' vector–Jacobian products).
    pub fn gradient(&self, w: &[f64]) -> Vec<f64> {
        let (n, m) = (self.actor.n_inputs(), self.actor.n_outputs());
        let k = self.len();
        let (mut wa, mut wc) = (Workspace::default(), Workspace::default());
        let u = self.actor.forward(w, &self.states, k, &mut wa).to_vec();
        let mut input = Vec::with_capacity(k * (n + m));
        for (x, ui) in self.states.chunks_exact(n).zip(u.chunks_exact(m)) {
            input.extend_from_slice(x);
            input.extend_from_slice(ui);
        }
        self.critic.forward(self.critic_w, &input, k, &mut wc);
        let mut gx = vec![0.0; k * (n + m)];
        let gout = vec![self.sign / k as f64; k];
        self.critic
            .vjp(self.critic_w, &mut wc, &gout, None, Some(&mut gx));
        let gu: Vec<f64> = gx
            .chunks_exact(n + m)
            .flat_map(|r| r[n..].to_vec())
            .collect();
        let mut gw = vec![0.0; w.len()];
        self.actor.vjp(w, &mut wa, &gu, Some(&mut gw), None);
        gw
    }
}

impl ParamLoss for ActorLoss<'_> {
    type Scratch = ActorScratch;

    fn work(&self) -> f64 {
        (self.len() * (self.actor.n_params() + self.critic.n_params())) as f64
    }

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
        self.sign * (sum / k as f64)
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

/// The probe set D of eq. 4.4: with [`run::Probe::Trace`] the trace's states when the run has a
/// trace with states, else (and with [`run::Probe::States`]) the states of the reference batch
/// `label`. Rows with a non-finite component are left out (a diverging run may have sampled
/// some); an empty set is an error.
pub fn probe_states(run: &Run, label: &str, kind: run::Probe) -> Result<Probe, LandscapeError> {
    let n = run.state_dim();
    let trace = match kind {
        run::Probe::Trace => run.trace()?,
        run::Probe::States => None,
    };
    let (states, source) = match trace {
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

/// SB3's SAC actor loss (SPEC §5): L(w̃_a) = mean over the probe set of α·log π(a|x) −
/// min_i Q_i(x, a) with a = tanh(μ + σε) for frozen draws ε, the critics and α frozen at the
/// reference snapshot.
pub struct SoftActorLoss<'a> {
    pub actor: nn::squashed::Actor,
    pub critic: &'a MlpSpec,
    /// the frozen critics the minimum is over (SAC: Q₁, Q₂)
    pub critics: Vec<&'a [f64]>,
    pub alpha: f64,
    /// probe states [K, n] and their noise draws [K, m]
    pub states: Vec<f64>,
    pub noise: Vec<f64>,
}

/// Scratch of [`SoftActorLoss`]: the actor's sample and one critic's values at a time.
#[derive(Default)]
pub struct SoftActorScratch {
    actor: nn::squashed::ActorWorkspace<f64>,
    ws: Workspace<f64>,
    q_min: Vec<f64>,
}

impl SoftActorLoss<'_> {
    /// ∂L/∂w̃_a at `w`: through the minimum critic of each probe state into the actions, and
    /// through the reparameterised sample (its mean, clamped log-std and tanh correction) into
    /// the actor (exact, by the networks' vector–Jacobian products). Where the critics tie, the
    /// one `eval`'s minimum keeps (the first) takes the gradient, as torch.min does.
    pub fn gradient(&self, w: &[f64]) -> Vec<f64> {
        let (k, n, m) = (self.len(), self.actor.n_obs(), self.actor.n_act());
        let mut aw = nn::squashed::ActorWorkspace::default();
        self.actor.sample(w, &self.states, &self.noise, &mut aw);
        let mut wss: Vec<Workspace<f64>> =
            self.critics.iter().map(|_| Workspace::default()).collect();
        let mut qs = vec![];
        for (wc, ws) in self.critics.iter().zip(wss.iter_mut()) {
            qs.push(self.critic.forward(wc, aw.obs_act(), k, ws).to_vec());
        }
        // which critic the minimum takes at each state, in eval's order
        let mut pick = vec![0usize; k];
        for b in 0..k {
            let mut q = qs[0][b];
            for (i, qi) in qs.iter().enumerate().skip(1) {
                if !(q <= qi[b] || q.is_nan()) {
                    q = qi[b];
                    pick[b] = i;
                }
            }
        }
        let mut grad_a = vec![0.0; k * m];
        for (i, (wc, ws)) in self.critics.iter().zip(wss.iter_mut()).enumerate() {
            let gout: Vec<f64> = (0..k)
                .map(|b| if pick[b] == i { -1.0 / k as f64 } else { 0.0 })
                .collect();
            let mut gx = vec![0.0; k * (n + m)];
            self.critic.vjp(wc, ws, &gout, None, Some(&mut gx));
            for (ga, row) in grad_a.chunks_exact_mut(m).zip(gx.chunks_exact(n + m)) {
                for (g, v) in ga.iter_mut().zip(&row[n..]) {
                    *g += v;
                }
            }
        }
        let grad_lp = vec![self.alpha / k as f64; k];
        let mut gw = vec![0.0; w.len()];
        self.actor
            .sample_vjp(w, &mut aw, &grad_a, &grad_lp, &mut gw);
        gw
    }
}

impl ParamLoss for SoftActorLoss<'_> {
    type Scratch = SoftActorScratch;

    fn work(&self) -> f64 {
        let critics = self.critics.len() * self.critic.n_params();
        (self.len() * (self.actor.n_params() + critics)) as f64
    }

    fn eval(&self, w: &[f64], s: &mut SoftActorScratch) -> f64 {
        let k = self.len();
        self.actor
            .sample(w, &self.states, &self.noise, &mut s.actor);
        // min over the critics in their order; NaN propagates as torch.min
        for (i, wc) in self.critics.iter().enumerate() {
            let q = self.critic.forward(wc, s.actor.obs_act(), k, &mut s.ws);
            if i == 0 {
                s.q_min.clear();
                s.q_min.extend_from_slice(q);
            } else {
                for (a, &b) in s.q_min.iter_mut().zip(q) {
                    if !(*a <= b || a.is_nan()) {
                        *a = b;
                    }
                }
            }
        }
        // summed in index order: the same bits on any thread
        let mut sum = 0.0;
        for (q, lp) in s.q_min.iter().zip(s.actor.log_prob()) {
            sum += self.alpha * lp - q;
        }
        sum / k as f64
    }

    fn len(&self) -> usize {
        self.states.len() / self.actor.n_obs()
    }
}

/// The soft actor loss of `run` at snapshot `r_idx` over the critics `roles`: the probe set is
/// the reference batch `label`'s next states with their recorded draws ε′ (the batch's only
/// noise draws), rows with a non-finite component left out.
pub fn soft_actor_loss<'a>(
    run: &'a Run,
    label: &str,
    r_idx: usize,
    roles: &[run::Role],
) -> Result<(SoftActorLoss<'a>, Probe), LandscapeError> {
    let b = run.reference(label)?;
    let (n, m) = (b.state_dim, b.action_dim);
    if b.next_noise.len() != b.len() * m {
        return Err(LandscapeError(format!(
            "reference batch `{label}` has no noise draws (next_noise); the soft actor loss needs \
             them frozen"
        )));
    }
    let critics = roles
        .iter()
        .map(|&r| {
            run.snapshots(r).map(|c| c.row(r_idx)).ok_or_else(|| {
                LandscapeError(format!(
                    "the actor loss needs the {} snapshots, which this run lacks",
                    r.as_str()
                ))
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    let log_alpha = run.log_alpha().ok_or_else(|| {
        LandscapeError("the soft actor loss needs log α at each snapshot (log_alpha)".into())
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
    let a = run.analysis();
    let run::Head::SquashedGaussian {
        log_std_min,
        log_std_max,
    } = a.networks.actor.head
    else {
        return Err(LandscapeError(
            "the soft actor loss needs a squashed-gaussian actor head".into(),
        ));
    };
    let loss = SoftActorLoss {
        actor: nn::squashed::Actor {
            net: a.networks.actor.mlp.clone(),
            log_std_min,
            log_std_max,
        },
        critic: &a.networks.critic.mlp,
        critics,
        alpha: log_alpha[r_idx].exp(),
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
