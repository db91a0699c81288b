//! Soft Actor-Critic losses and their gradients (thesis ch. 3, SPEC §3.2), with
//! Stable-Baselines3 semantics: the squashed Gaussian actor, the soft TD target (eq. 3.4/3.5),
//! the twin-critic loss, the actor loss and the temperature loss, each over a batch and on flat
//! parameter slices (PyTorch `nn.Linear` order) so a trainer and a loss landscape share them.
//!
//! Every network is an [`nn::MlpSpec`]; all buffers live in reusable workspaces, so a repeated
//! batch size does not allocate.

use nn::squashed::{concat_rows, relu_mlp};
pub use nn::squashed::{Actor, ActorWorkspace, HIDDEN, LOG_STD_MAX, LOG_STD_MIN};
use nn::{mse, Activation, MlpSpec, Scalar, Workspace};

fn c<T: Scalar>(v: f64) -> T {
    <T as Scalar>::from_f64(v)
}

/// Index of the smaller of two values, NaN winning (as torch.min propagates NaN) and ties
/// going to the first.
fn argmin2<T: Scalar>(q1: T, q2: T) -> usize {
    usize::from(!(q1 <= q2 || q1.is_nan()))
}

/// The networks of one SAC agent: the actor and the shape shared by both critics and their
/// targets, MLP (n_obs + m) → 256 → 256 → 1 with ReLU on concat(obs, action).
#[derive(Clone, Debug, PartialEq)]
pub struct Sac {
    pub actor: Actor,
    pub critic: MlpSpec,
}

/// Parameters a loss reads. α = exp(log_alpha) is never differentiated here.
#[derive(Clone, Copy, Debug)]
pub struct Params<'a, T> {
    pub actor: &'a [T],
    pub critics: [&'a [T]; 2],
    pub targets: [&'a [T]; 2],
    pub log_alpha: T,
}

/// A batch of transitions, row-major: obs and next_obs [B, n_obs], actions and next_noise (the
/// ε drawn for a′ at s′) [B, m], rewards and dones [B].
#[derive(Clone, Copy, Debug)]
pub struct Transitions<'a, T> {
    pub obs: &'a [T],
    pub actions: &'a [T],
    pub rewards: &'a [T],
    pub next_obs: &'a [T],
    pub dones: &'a [T],
    pub next_noise: &'a [T],
}

/// Buffers of the SAC losses. `pi` holds the policy sample on s for the actor and temperature
/// losses, `next` the one on s′ for the target.
#[derive(Clone, Debug, Default)]
pub struct SacWorkspace<T> {
    pi: ActorWorkspace<T>,
    next: ActorWorkspace<T>,
    q: [Workspace<T>; 2],
    obs_act: Vec<T>,
    y: Vec<T>,
    g_q: [Vec<T>; 3],
    /// The rows each critic back-propagates the actor loss through (where it is the smaller
    /// one), the part of the larger set the other core takes, and the forward of each
    rows: [Vec<usize>; 2],
    tail: Vec<usize>,
    q_rows: [Workspace<T>; 3],
    g_obs_act: [Vec<T>; 3],
    g_act: Vec<T>,
    g_log_prob: Vec<T>,
    /// mean |y − Q1(s, a)| of the last [`Sac::critic_loss`]
    td_abs: T,
}

impl<T: Copy> SacWorkspace<T> {
    /// The TD target of the last [`Sac::td_target`] or [`Sac::critic_loss`].
    pub fn td_target(&self) -> &[T] {
        &self.y
    }

    /// Mean |y − Q1(s, a)| over the batch of the last [`Sac::critic_loss`].
    pub fn td_abs_mean(&self) -> T {
        self.td_abs
    }

    /// The policy sample on s of the last [`Sac::sample_policy`].
    pub fn policy_log_prob(&self) -> &[T] {
        self.pi.log_prob()
    }
}

impl Sac {
    pub fn new(n_obs: usize, n_act: usize) -> Self {
        Self::with_hidden(n_obs, n_act, HIDDEN)
    }

    pub fn with_hidden(n_obs: usize, n_act: usize, hidden: usize) -> Self {
        Self {
            actor: Actor::with_hidden(n_obs, n_act, hidden),
            critic: relu_mlp(&[n_obs + n_act, hidden, hidden, 1], Activation::Identity),
        }
    }

    /// SB3's automatic target entropy −dim(A).
    pub fn target_entropy(&self) -> f64 {
        -(self.actor.n_act() as f64)
    }

    /// The current policy's actions and log-probabilities at `obs` for the noise `eps`, kept in
    /// `ws` for [`Self::actor_loss`] (SB3 draws them once at the start of a gradient step).
    pub fn sample_policy<'w, T: Scalar>(
        &self,
        actor: &[T],
        obs: &[T],
        eps: &[T],
        ws: &'w mut SacWorkspace<T>,
    ) -> (&'w [T], &'w [T]) {
        self.actor.sample(actor, obs, eps, &mut ws.pi)
    }

    /// [`Self::sample_policy`] at s and the target's sample a′ at s′ (what [`Self::td_target`]
    /// draws), together: both use the actor before this step's update, so they are
    /// independent, and each runs on its own core where one is free.
    fn sample_both<T: Scalar>(
        &self,
        actor: &[T],
        batch: &Transitions<T>,
        eps: &[T],
        ws: &mut SacWorkspace<T>,
    ) {
        let (pi, next) = (&mut ws.pi, &mut ws.next);
        // a `profile` build times each core's share too: the phase less its share is idle
        let share = "    π(s), a′(s′): each core's share";
        rayon::join(
            || {
                let _s = nn::profile::phase(share);
                self.actor.sample(actor, batch.obs, eps, pi)
            },
            || {
                let _s = nn::profile::phase(share);
                self.actor
                    .sample(actor, batch.next_obs, batch.next_noise, next)
            },
        );
    }

    /// Soft TD target (eq. 3.4/3.5) y = r + (1 − done)·γ·(min(Q̄1, Q̄2)(s′, a′) − α·log π(a′|s′)),
    /// a′ the current actor's sample at s′ for `next_noise`; no gradient flows through y.
    pub fn td_target<'w, T: Scalar>(
        &self,
        p: &Params<T>,
        batch: &Transitions<T>,
        gamma: T,
        ws: &'w mut SacWorkspace<T>,
    ) -> &'w [T] {
        self.actor
            .sample(p.actor, batch.next_obs, batch.next_noise, &mut ws.next);
        self.td_target_sampled(p, batch, gamma, ws)
    }

    /// [`Self::td_target`] with a′ already sampled into `ws` (by [`Self::sample_both`]).
    fn td_target_sampled<'w, T: Scalar>(
        &self,
        p: &Params<T>,
        batch: &Transitions<T>,
        gamma: T,
        ws: &'w mut SacWorkspace<T>,
    ) -> &'w [T] {
        let n = batch.rewards.len();
        let alpha = p.log_alpha.exp();
        let (log_prob, obs_act, [w1, w2]) = (ws.next.log_prob(), ws.next.obs_act(), &mut ws.q);
        // the twin critics are independent: one per core (each sums in its own fixed order)
        let share = "    TD target: each core's share";
        let (q1, q2) = rayon::join(
            move || {
                let _s = nn::profile::phase(share);
                self.critic.forward(p.targets[0], obs_act, n, w1)
            },
            move || {
                let _s = nn::profile::phase(share);
                self.critic.forward(p.targets[1], obs_act, n, w2)
            },
        );
        ws.y.clear();
        ws.y.extend((0..n).map(|i| {
            let q_min = [q1[i], q2[i]][argmin2(q1[i], q2[i])];
            batch.rewards[i] + (T::one() - batch.dones[i]) * gamma * (q_min - alpha * log_prob[i])
        }));
        &ws.y
    }

    /// Critic loss ½(MSE(Q1(s, a), y) + MSE(Q2(s, a), y)) with y from [`Self::td_target`];
    /// writes (overwrites) its gradients w.r.t. the two critics' parameters.
    pub fn critic_loss<T: Scalar>(
        &self,
        p: &Params<T>,
        batch: &Transitions<T>,
        gamma: T,
        ws: &mut SacWorkspace<T>,
        grads: [&mut [T]; 2],
    ) -> T {
        self.td_target(p, batch, gamma, ws);
        self.critic_loss_on_target(p, batch, ws, grads)
    }

    /// [`Self::critic_loss`] on the targets already in `ws`.
    fn critic_loss_on_target<T: Scalar>(
        &self,
        p: &Params<T>,
        batch: &Transitions<T>,
        ws: &mut SacWorkspace<T>,
        grads: [&mut [T]; 2],
    ) -> T {
        let n = batch.rewards.len();
        concat_rows(batch.obs, batch.actions, n, &mut ws.obs_act);
        let (y, x) = (&ws.y, &ws.obs_act);
        let ([w1, w2], [g1, g2, _], [d1, d2]) = (&mut ws.q, &mut ws.g_q, grads);
        // the twin critics are independent: one per core
        let ((l1, td), (l2, _)) = rayon::join(
            || self.critic_half(p.critics[0], x, y, w1, g1, d1),
            || self.critic_half(p.critics[1], x, y, w2, g2, d2),
        );
        ws.td_abs = td;
        c::<T>(0.5) * (l1 + l2)
    }

    /// One critic's share of the critic loss at inputs `x` [n, n_obs + m] and targets `y`:
    /// its MSE, its gradient through the ½ written (overwritten) into `grad`, and mean |y − Q|.
    fn critic_half<T: Scalar>(
        &self,
        w: &[T],
        x: &[T],
        y: &[T],
        q_ws: &mut Workspace<T>,
        g: &mut Vec<T>,
        grad: &mut [T],
    ) -> (T, T) {
        let n = y.len();
        let q = self.critic.forward(w, x, n, q_ws);
        g.resize(n, T::zero());
        let loss = mse(q, y, g);
        let td = q.iter().zip(y).map(|(&q, &y)| (y - q).abs()).sum::<T>() / c::<T>(n as f64);
        g.iter_mut().for_each(|g| *g *= c::<T>(0.5));
        self.critic.vjp(w, q_ws, g, Some(grad), None);
        (loss, td)
    }

    /// Actor loss mean(α·log π(a_π|s) − min(Q1, Q2)(s, a_π)) on the sample of the last
    /// [`Self::sample_policy`] (same actor parameters); writes (overwrites) its gradient w.r.t.
    /// the actor parameters. Per sample the min routes the gradient to the smaller critic.
    pub fn actor_loss<T: Scalar>(
        &self,
        p: &Params<T>,
        ws: &mut SacWorkspace<T>,
        grad_actor: &mut [T],
    ) -> T {
        let n = ws.pi.log_prob().len();
        let ([w1, w2], obs_act) = (&mut ws.q, ws.pi.obs_act());
        rayon::join(
            move || self.critic.forward(p.critics[0], obs_act, n, w1),
            move || self.critic.forward(p.critics[1], obs_act, n, w2),
        );
        self.actor_loss_on_q(p, ws, grad_actor)
    }

    /// [`Self::actor_loss`] with each critic's Q(s, a_π) already the last forward of its
    /// workspace in `ws`.
    fn actor_loss_on_q<T: Scalar>(
        &self,
        p: &Params<T>,
        ws: &mut SacWorkspace<T>,
        grad_actor: &mut [T],
    ) -> T {
        let n = ws.pi.log_prob().len();
        let (m, n_obs) = (self.actor.n_act(), self.actor.n_obs());
        let inv_n = T::one() / c::<T>(n as f64);
        let alpha = p.log_alpha.exp();
        let (q1, q2) = (ws.q[0].output(), ws.q[1].output());
        let mut loss = T::zero();
        ws.rows.iter_mut().for_each(Vec::clear);
        for i in 0..n {
            let k = argmin2(q1[i], q2[i]);
            loss += alpha * ws.pi.log_prob()[i] - [q1[i], q2[i]][k];
            ws.rows[k].push(i);
        }
        // ∂/∂a of the min: −1/n through the critic chosen at each row, 0 through the other.
        // Each critic back-propagates only its own rows, about half the batch: a row's input
        // gradient has the same bits alone as in any batch (nn's tests), and the other rows
        // would only add ±0 to ∂/∂a, which changes nothing — unless a weight is infinite or
        // NaN, where 0·∞ in them made NaN: that critic then runs the whole batch, as before
        // (docs/decisions.md).
        ws.g_act.clear();
        ws.g_act.resize(n * m, T::zero());
        // without a short cut, so that it vectorises
        let finite = |k: usize| p.critics[k].iter().fold(true, |ok, w| ok & w.is_finite());
        // A critic chosen at many more rows than the other (the cart-pole's, at up to 255 of
        // 256) would keep one core busy while the other waits: past half the batch, its rows go
        // to the other core after that one's own. That moves no bit either, for the reason
        // above; a critic that runs the whole batch is not split. Only from an eighth of the
        // batch over half, since the second back-propagation has a cost of its own.
        let heavy = usize::from(ws.rows[1].len() > ws.rows[0].len());
        ws.tail.clear();
        if ws.rows[heavy].len() >= n / 2 + n / 8 && n >= 16 && finite(heavy) {
            ws.tail.extend_from_slice(&ws.rows[heavy][n / 2..]);
            ws.rows[heavy].truncate(n / 2);
        }
        let (q, q_rows, rows, tail, g_q, g_x) = (
            &ws.q,
            &mut ws.q_rows,
            &mut ws.rows,
            &ws.tail,
            &mut ws.g_q,
            &mut ws.g_obs_act,
        );
        // critic k back-propagated through `rows` with gradient g
        let run = |k: usize, rows: &[usize], g: &[T], sub: &mut Workspace<T>, gx: &mut Vec<T>| {
            if !rows.is_empty() {
                q[k].select_rows(rows, sub);
                gx.resize(rows.len() * (n_obs + m), T::zero());
                self.critic.vjp(p.critics[k], sub, g, None, Some(gx));
            }
        };
        let back = |k: usize,
                    rows: &mut Vec<usize>,
                    sub: &mut Workspace<T>,
                    g: &mut Vec<T>,
                    gx: &mut Vec<T>| {
            g.clear();
            if finite(k) {
                g.resize(rows.len(), -inv_n);
            } else {
                g.resize(n, T::zero());
                rows.iter().for_each(|&i| g[i] = -inv_n);
                rows.clear();
                rows.extend(0..n);
            }
            run(k, rows, g, sub, gx);
        };
        let ([r1, r2], [s1, s2, s3], [g1, g2, g3], [x1, x2, x3]) = (rows, q_rows, g_q, g_x);
        let (mut hv, mut lt) = ((r1, s1, g1, x1), (r2, s2, g2, x2));
        if heavy == 1 {
            std::mem::swap(&mut hv, &mut lt);
        }
        let t = nn::profile::phase("  actor: ∂Q/∂a through both critics");
        rayon::join(
            || {
                let _s = nn::profile::phase("    ∂Q/∂a: each core's share");
                back(heavy, hv.0, hv.1, hv.2, hv.3)
            },
            || {
                let _s = nn::profile::phase("    ∂Q/∂a: each core's share");
                back(1 - heavy, lt.0, lt.1, lt.2, lt.3);
                g3.clear();
                g3.resize(tail.len(), -inv_n);
                run(heavy, tail, g3, s3, x3);
            },
        );
        drop(t);
        let _t = nn::profile::phase("  actor: its gradient");
        // ∂/∂a summed critic 1 then critic 2, each into its own rows (critic `heavy`'s in two
        // parts, which hold distinct rows)
        let [x1, x2, x3] = &ws.g_obs_act;
        let parts: [(&[usize], &[T]); 3] = if heavy == 0 {
            [(&ws.rows[0], x1), (&ws.tail, x3), (&ws.rows[1], x2)]
        } else {
            [(&ws.rows[0], x1), (&ws.rows[1], x2), (&ws.tail, x3)]
        };
        for (rows, g) in parts {
            for (&i, row) in rows.iter().zip(g.chunks_exact(n_obs + m)) {
                let ga = &mut ws.g_act[i * m..(i + 1) * m];
                ga.iter_mut().zip(&row[n_obs..]).for_each(|(a, &r)| *a += r);
            }
        }
        ws.g_log_prob.clear();
        ws.g_log_prob.resize(n, alpha * inv_n);
        self.actor
            .sample_vjp(p.actor, &mut ws.pi, &ws.g_act, &ws.g_log_prob, grad_actor);
        loss * inv_n
    }
}

/// SB3's temperature loss −mean(log α·(log π + target_entropy)) with log π detached, and its
/// derivative w.r.t. log α.
pub fn temperature_loss<T: Scalar>(log_alpha: T, log_prob: &[T], target_entropy: T) -> (T, T) {
    let n = c::<T>(log_prob.len() as f64);
    let grad = -log_prob.iter().map(|&lp| lp + target_entropy).sum::<T>() / n;
    (log_alpha * grad, grad)
}

// ---------------------------------------------------------------------------------------------
// The trainer (SPEC §3.2): SB3's `SAC.learn` with one environment, read top to bottom.
// ---------------------------------------------------------------------------------------------

use crate::config::Config;
use crate::{Outcome, Progress};
use nn::Adam;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use run::{ReferenceBatch, RunError, RunWriter};
use serde::{Deserialize, Serialize};
use std::sync::atomic::{AtomicBool, Ordering};

/// Floating-point type of the networks and the replay buffer (the plant always runs in f64).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Dtype {
    F32,
    F64,
}

/// Where reference batches come from (SPEC §4).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ReferenceSource {
    /// a deterministic rollout of the policy at that point (thesis §3.4.1)
    Rollout,
    /// the replay buffer at that point (thesis §3.2.3)
    Replay,
}

/// SAC hyperparameters: SB3's defaults, the thesis's settings in the presets.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SacConfig {
    /// env steps (ch.3 spacecraft: 2 × 10⁵)
    pub total_steps: u64,
    /// learning rate of the actor, both critics and log α (SB3: 3e-4)
    pub lr: f64,
    /// replay capacity in transitions (SB3: 1e6)
    pub buffer_size: usize,
    /// minibatch size (SB3: 256)
    pub batch_size: usize,
    /// discount γ (SB3: 0.99)
    pub gamma: f64,
    /// Polyak coefficient τ of the target critics (SB3: 0.005)
    pub tau: f64,
    /// env steps with uniform random actions before learning (SB3: 100)
    pub learning_starts: u64,
    /// gradient steps per env step (SB3: 1)
    pub gradient_steps: u32,
    /// fixed temperature α; absent = automatic (SB3 `ent_coef="auto"`, log α₀ = 0)
    pub alpha: Option<f64>,
    /// automatic temperature's target entropy; absent = −dim(A)
    pub target_entropy: Option<f64>,
    /// width of both hidden layers of actor and critics (SB3: 256)
    pub hidden: usize,
    /// network dtype (f32 as SB3 trains; f64 to compare with the fixtures)
    pub dtype: Dtype,
    /// snapshot every this many env steps (SPEC §4: 5000)
    pub snapshot_every: u64,
    /// reference batches at these steps (and always `final`)
    pub reference_steps: Vec<u64>,
    pub reference_source: ReferenceSource,
    /// transitions per reference batch (SPEC §4: 64)
    pub reference_size: usize,
    /// a network is marked diverged when any weight is non-finite or larger than this
    pub divergence_threshold: f64,
}

impl Default for SacConfig {
    fn default() -> Self {
        Self {
            total_steps: 200_000,
            lr: 3e-4,
            buffer_size: 1_000_000,
            batch_size: 256,
            gamma: 0.99,
            tau: 0.005,
            learning_starts: 100,
            gradient_steps: 1,
            alpha: None,
            target_entropy: None,
            hidden: HIDDEN,
            dtype: Dtype::F32,
            snapshot_every: 5000,
            reference_steps: vec![20_000, 50_000, 100_000, 200_000],
            reference_source: ReferenceSource::Rollout,
            reference_size: 64,
            divergence_threshold: 1e12,
        }
    }
}

impl SacConfig {
    /// Every field in range; the error names the field (without the `sac.` prefix).
    pub fn validate(&self) -> Result<(), String> {
        let pos = |v: f64, name: &str| {
            if v > 0.0 {
                Ok(())
            } else {
                Err(format!("{name} = {v} must be > 0"))
            }
        };
        pos(self.lr, "lr")?;
        pos(self.divergence_threshold, "divergence_threshold")?;
        if !(0.0..=1.0).contains(&self.gamma) {
            return Err(format!("gamma = {} must be in [0, 1]", self.gamma));
        }
        if !(self.tau > 0.0 && self.tau <= 1.0) {
            return Err(format!("tau = {} must be in (0, 1]", self.tau));
        }
        if let Some(a) = self.alpha {
            pos(a, "alpha")?;
        }
        for (v, name) in [
            (self.total_steps as usize, "total_steps"),
            (self.buffer_size, "buffer_size"),
            (self.batch_size, "batch_size"),
            (self.gradient_steps as usize, "gradient_steps"),
            (self.hidden, "hidden"),
            (self.snapshot_every as usize, "snapshot_every"),
            (self.reference_size, "reference_size"),
        ] {
            if v == 0 {
                return Err(format!("{name} must be at least 1"));
            }
        }
        if let Some(&s) = self
            .reference_steps
            .iter()
            .find(|&&s| s == 0 || s > self.total_steps)
        {
            return Err(format!(
                "reference_steps: step {s} is outside 1..={}; pick steps that will run",
                self.total_steps
            ));
        }
        Ok(())
    }

    /// The networks as the run's analysis section describes them.
    pub fn networks(&self, plant: &plants::Plant) -> run::Networks {
        let sac = Sac::with_hidden(plant.state_dim(), plant.action_dim(), self.hidden);
        run::Networks {
            critic: run::Net {
                mlp: sac.critic,
                bias: true,
                head: run::Head::Linear,
            },
            actor: run::Net {
                mlp: sac.actor.net,
                bias: true,
                head: run::Head::SquashedGaussian {
                    log_std_min: LOG_STD_MIN,
                    log_std_max: LOG_STD_MAX,
                },
            },
        }
    }

    /// The analysis section of a SAC run: the thesis's match loss of the primary critic alone
    /// (§3.3.2: "the visualization focuses on the primary critic"), and SB3's actor loss
    /// α·log π − min(Q₁, Q₂) with the reference batch's draws ε′.
    pub fn analysis(&self, plant: &plants::Plant) -> run::Analysis {
        use run::Role;
        let (m, bound) = (plant.action_dim(), plant.action_bound());
        run::Analysis {
            networks: self.networks(plant),
            snapshots: Role::named(&[
                Role::Critic,
                Role::Critic2,
                Role::CriticTarget,
                Role::Critic2Target,
                Role::Actor,
                Role::LogAlpha,
            ]),
            gamma: self.gamma,
            state_dim: plant.state_dim(),
            // the squashed action a ∈ [−1, 1] drives the plant as u = bound · a
            action: run::ActionSpace::symmetric(m, bound, bound),
            signal: run::Signal::Reward,
            signal_divisor: 1.0,
            dtype: match self.dtype {
                Dtype::F32 => run::Dtype::F32,
                Dtype::F64 => run::Dtype::F64,
            },
            dt: Some(plant.dt()),
            learning_starts: self.learning_starts,
            critic_loss: run::CriticLoss {
                critics: vec![Role::Critic],
                coefficient: 1.0,
                targets: run::Targets::TdTargets,
            },
            actor_loss: run::ActorLoss::Soft {
                critics: vec![Role::Critic, Role::Critic2],
            },
            labels: run::Labels {
                td_error: "mean |y − Q₁|".into(),
                critic_loss: "critic loss ½(MSE₁ + MSE₂)".into(),
                actor_signal: "actor loss mean(α log π − min Q)".into(),
            },
        }
    }
}

/// Circular replay buffer of (s, a, r, s′, done) in the network dtype; `done` is termination
/// only, a time-limit truncation stores done = 0 (SB3's `handle_timeout_termination`).
pub struct ReplayBuffer<T> {
    n_obs: usize,
    n_act: usize,
    cap: usize,
    len: usize,
    pos: usize,
    obs: Vec<T>,
    actions: Vec<T>,
    rewards: Vec<T>,
    next_obs: Vec<T>,
    dones: Vec<T>,
}

/// A gathered minibatch, row-major.
#[derive(Default)]
struct Batch<T> {
    obs: Vec<T>,
    actions: Vec<T>,
    rewards: Vec<T>,
    next_obs: Vec<T>,
    dones: Vec<T>,
    eps: Vec<T>,
    next_noise: Vec<T>,
}

impl<T> Batch<T> {
    fn transitions(&self) -> Transitions<'_, T> {
        Transitions {
            obs: &self.obs,
            actions: &self.actions,
            rewards: &self.rewards,
            next_obs: &self.next_obs,
            dones: &self.dones,
            next_noise: &self.next_noise,
        }
    }
}

impl<T: Scalar> ReplayBuffer<T> {
    pub fn new(cap: usize, n_obs: usize, n_act: usize) -> Self {
        // grown as transitions arrive, so a 10⁶ buffer on a 10⁴-step run costs 10⁴ rows
        Self {
            n_obs,
            n_act,
            cap,
            len: 0,
            pos: 0,
            obs: vec![],
            actions: vec![],
            rewards: vec![],
            next_obs: vec![],
            dones: vec![],
        }
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    pub fn push(&mut self, s: &[f64], a: &[f64], r: f64, s2: &[f64], done: bool) {
        let (n, m, i) = (self.n_obs, self.n_act, self.pos);
        let put = |v: &mut Vec<T>, w: usize, x: &[f64]| {
            if v.len() < (i + 1) * w {
                v.resize((i + 1) * w, T::zero());
            }
            for (d, &x) in v[i * w..(i + 1) * w].iter_mut().zip(x) {
                *d = c(x);
            }
        };
        put(&mut self.obs, n, s);
        put(&mut self.actions, m, a);
        put(&mut self.rewards, 1, &[r]);
        put(&mut self.next_obs, n, s2);
        put(&mut self.dones, 1, &[if done { 1.0 } else { 0.0 }]);
        self.pos = (self.pos + 1) % self.cap;
        self.len = (self.len + 1).min(self.cap);
    }

    /// Transition `i`'s parts (in storage order, i < len).
    pub fn obs(&self, i: usize) -> &[T] {
        &self.obs[i * self.n_obs..(i + 1) * self.n_obs]
    }
    pub fn action(&self, i: usize) -> &[T] {
        &self.actions[i * self.n_act..(i + 1) * self.n_act]
    }
    pub fn reward(&self, i: usize) -> T {
        self.rewards[i]
    }
    pub fn next_obs(&self, i: usize) -> &[T] {
        &self.next_obs[i * self.n_obs..(i + 1) * self.n_obs]
    }
    pub fn done(&self, i: usize) -> T {
        self.dones[i]
    }

    /// Rows `idx` into `b`.
    fn gather(&self, idx: &[usize], b: &mut Batch<T>) {
        let (n, m) = (self.n_obs, self.n_act);
        let rows = |src: &[T], w: usize, out: &mut Vec<T>| {
            out.clear();
            for &i in idx {
                out.extend_from_slice(&src[i * w..(i + 1) * w]);
            }
        };
        rows(&self.obs, n, &mut b.obs);
        rows(&self.actions, m, &mut b.actions);
        rows(&self.rewards, 1, &mut b.rewards);
        rows(&self.next_obs, n, &mut b.next_obs);
        rows(&self.dones, 1, &mut b.dones);
    }
}

/// Losses of one gradient step.
#[derive(Clone, Copy, Debug, Default)]
pub struct GradLog {
    pub critic_loss: f64,
    pub actor_loss: f64,
    pub td_abs: f64,
    pub alpha: f64,
}

/// The agent's state: parameters, optimisers (SB3: one Adam for both critics, which acts
/// element by element exactly as one Adam per critic), workspaces.
pub struct Agent<T: Scalar> {
    pub sac: Sac,
    pub actor: Vec<T>,
    pub critics: [Vec<T>; 2],
    pub targets: [Vec<T>; 2],
    pub log_alpha: T,
    auto_alpha: bool,
    target_entropy: T,
    opt_actor: Adam<T>,
    opt_critics: [Adam<T>; 2],
    opt_alpha: Adam<T>,
    ws: SacWorkspace<T>,
    act_ws: ActorWorkspace<T>,
    g_actor: Vec<T>,
    g_critics: [Vec<T>; 2],
    batch: Batch<T>,
    idx: Vec<usize>,
}

/// Actor, critics, targets and log α, as kept for the last snapshot.
type Saved<T> = (Vec<T>, [Vec<T>; 2], [Vec<T>; 2], T);

fn cast<T: Scalar>(v: &[f64]) -> Vec<T> {
    v.iter().map(|&x| c(x)).collect()
}

fn to_f64<T: Scalar>(v: &[T]) -> Vec<f64> {
    v.iter().map(|&x| Scalar::to_f64(x)).collect()
}

impl<T: Scalar> Agent<T> {
    /// PyTorch-default initialisation in the order actor, critic 1, critic 2 (targets start as
    /// copies, as SB3 loads the critic's state dict into them).
    pub fn new(cfg: &SacConfig, n_obs: usize, n_act: usize, rng: &mut ChaCha8Rng) -> Self {
        let sac = Sac::with_hidden(n_obs, n_act, cfg.hidden);
        let actor: Vec<T> = cast(&sac.actor.net.init_pytorch::<f64, _>(rng));
        let critics: [Vec<T>; 2] =
            std::array::from_fn(|_| cast(&sac.critic.init_pytorch::<f64, _>(rng)));
        let (pa, pc) = (actor.len(), critics[0].len());
        let lr = c::<T>(cfg.lr);
        // Dead ReLUs give exactly-zero gradients, whose moments decay into subnormals: read
        // them as zero (the divergent configuration spent 55 % of its time in Adam on them)
        let adam = |n: usize| Adam {
            flush_subnormal: true,
            ..Adam::new(n, lr)
        };
        Self {
            targets: critics.clone(),
            log_alpha: c(cfg.alpha.map_or(0.0, f64::ln)),
            auto_alpha: cfg.alpha.is_none(),
            target_entropy: c(cfg.target_entropy.unwrap_or(sac.target_entropy())),
            opt_actor: adam(pa),
            opt_critics: [adam(pc), adam(pc)],
            opt_alpha: adam(1),
            g_actor: vec![T::zero(); pa],
            g_critics: [vec![T::zero(); pc], vec![T::zero(); pc]],
            ws: SacWorkspace::default(),
            act_ws: ActorWorkspace::default(),
            batch: Batch::default(),
            idx: vec![],
            sac,
            actor,
            critics,
        }
    }

    /// A stochastic action at `obs` (the rollout's `predict(deterministic=False)`), in [−1, 1].
    pub fn act(&mut self, obs: &[f64], rng: &mut ChaCha8Rng, out: &mut [f64]) {
        let m = self.sac.actor.n_act();
        let eps: Vec<T> = (0..m)
            .map(|_| c(rng.sample::<f64, _>(StandardNormal)))
            .collect();
        let (a, _) = self
            .sac
            .actor
            .sample(&self.actor, &cast::<T>(obs), &eps, &mut self.act_ws);
        out.iter_mut()
            .zip(a)
            .for_each(|(o, &a)| *o = Scalar::to_f64(a));
    }

    /// The deterministic action tanh(μ(obs)), in [−1, 1].
    pub fn act_deterministic(&mut self, obs: &[f64], out: &mut [f64]) {
        let mut a = vec![T::zero(); out.len()];
        self.sac
            .actor
            .deterministic(&self.actor, &cast::<T>(obs), &mut self.act_ws, &mut a);
        out.iter_mut()
            .zip(a)
            .for_each(|(o, a)| *o = Scalar::to_f64(a));
    }

    /// One gradient step in SB3's `SAC.train` order (SPEC §3.2).
    pub fn gradient_step(
        &mut self,
        buf: &ReplayBuffer<T>,
        cfg: &SacConfig,
        rng: &mut ChaCha8Rng,
    ) -> GradLog {
        // on a pool thread, where each of the step's joins costs a deque push rather than a
        // wake-up of the pool from outside (8.1 against 8.4 ms a step here)
        let _t = nn::profile::phase("gradient step");
        rayon::scope(|_| self.gradient_step_here(buf, cfg, rng))
    }

    fn gradient_step_here(
        &mut self,
        buf: &ReplayBuffer<T>,
        cfg: &SacConfig,
        rng: &mut ChaCha8Rng,
    ) -> GradLog {
        let (bsz, m) = (cfg.batch_size, self.sac.actor.n_act());
        // sample the batch (with replacement, as SB3's randint) ...
        let t = nn::profile::phase("  batch: sample and gather");
        self.idx.clear();
        self.idx
            .extend((0..bsz).map(|_| rng.gen_range(0..buf.len())));
        buf.gather(&self.idx, &mut self.batch);
        drop(t);
        let _t = nn::profile::phase("  batch: noise");
        // ... and the noise of the actor's sample on s, then on s′, in SB3's order
        let mut normal = |v: &mut Vec<T>| {
            v.clear();
            v.extend((0..bsz * m).map(|_| c::<T>(rng.sample::<f64, _>(StandardNormal))));
        };
        normal(&mut self.batch.eps);
        normal(&mut self.batch.next_noise);
        drop(_t);
        self.step_on_batch(cfg)
    }

    /// [`Self::gradient_step`] on a given minibatch: the buffer's transitions `idx` and the
    /// noise `eps` (π on s) and `next_noise` (a′ on s′), [batch, m] row-major, as drawn
    /// elsewhere (an outside implementation's draws, to check the step against it).
    pub fn gradient_step_with(
        &mut self,
        buf: &ReplayBuffer<T>,
        cfg: &SacConfig,
        idx: &[usize],
        eps: &[f64],
        next_noise: &[f64],
    ) -> GradLog {
        self.idx.clear();
        self.idx.extend_from_slice(idx);
        buf.gather(&self.idx, &mut self.batch);
        self.batch.eps = cast(eps);
        self.batch.next_noise = cast(next_noise);
        rayon::scope(|_| self.step_on_batch(cfg))
    }

    /// The step on the minibatch and noise in `self.batch`.
    fn step_on_batch(&mut self, cfg: &SacConfig) -> GradLog {
        // actions and log-probabilities of the current actor on s, kept for the actor loss,
        // and its sample a′ on s′ for the target (both before any update this step)
        let sac = &self.sac;
        let batch = self.batch.transitions();
        let t = nn::profile::phase("  π(s), a′(s′): two actor forwards");
        sac.sample_both(&self.actor, &batch, &self.batch.eps, &mut self.ws);
        drop(t);
        // α of this step is taken before the temperature step
        let log_alpha = self.log_alpha;
        if self.auto_alpha {
            let (_, g) = temperature_loss(
                self.log_alpha,
                self.ws.policy_log_prob(),
                self.target_entropy,
            );
            let mut la = [self.log_alpha];
            self.opt_alpha.step(&mut la, &[g]);
            self.log_alpha = la[0];
        }
        let gamma = c::<T>(cfg.gamma);
        // targets from s′ with that α (eq. 3.4/3.5), critic loss ½(MSE₁ + MSE₂) and its step
        let p = Params {
            actor: &self.actor,
            critics: [&self.critics[0], &self.critics[1]],
            targets: [&self.targets[0], &self.targets[1]],
            log_alpha,
        };
        let t = nn::profile::phase("  TD target: two target-critic forwards");
        sac.td_target_sampled(&p, &batch, gamma, &mut self.ws);
        drop(t);
        concat_rows(
            batch.obs,
            batch.actions,
            batch.rewards.len(),
            &mut self.ws.obs_act,
        );
        // Each critic's whole share of the step on its own core, one hand-off for all of it:
        // its loss and gradient, its Adam step, the Polyak update of its target
        // θ̄ ← θ̄·(1 − τ) + τ·θ (SB3's mul_ then add_; SB3 runs it after the actor's step,
        // which touches neither), and its Q(s, a_π) with the updated weights for the actor
        // loss. Each part is the computation it was when they were joined one by one.
        let (tau, keep) = (c::<T>(cfg.tau), c::<T>(1.0 - cfg.tau));
        let ws = &mut self.ws;
        let (x, y, pi_x) = (&ws.obs_act, &ws.y, ws.pi.obs_act());
        let critic_step = |w: &mut Vec<T>,
                           opt: &mut Adam<T>,
                           grad: &mut Vec<T>,
                           target: &mut Vec<T>,
                           q_ws: &mut Workspace<T>,
                           g: &mut Vec<T>| {
            let _s = nn::profile::phase("    critics: each core's share");
            let part = sac.critic_half(w, x, y, q_ws, g, grad);
            opt.step(w, grad);
            for (t, &w) in target.iter_mut().zip(w.iter()) {
                *t = *t * keep + tau * w;
            }
            sac.critic.forward(w, pi_x, y.len(), q_ws);
            part
        };
        let ([w1, w2], [o1, o2], [d1, d2]) = (
            &mut self.critics,
            &mut self.opt_critics,
            &mut self.g_critics,
        );
        let ([t1, t2], [q1, q2], [g1, g2, _]) = (&mut self.targets, &mut ws.q, &mut ws.g_q);
        let t = nn::profile::phase("  critics: loss, gradient, Adam, Polyak, Q(s, a_π)");
        let ((l1, td_abs), (l2, _)) = rayon::join(
            || critic_step(w1, o1, d1, t1, q1, g1),
            || critic_step(w2, o2, d2, t2, q2, g2),
        );
        drop(t);
        let critic_loss = c::<T>(0.5) * (l1 + l2);
        ws.td_abs = td_abs;
        // actor loss with the just-updated critics and the log-probs from the start; its step
        let p = Params {
            actor: &self.actor,
            critics: [&self.critics[0], &self.critics[1]],
            targets: [&self.targets[0], &self.targets[1]],
            log_alpha,
        };
        let actor_loss = sac.actor_loss_on_q(&p, ws, &mut self.g_actor);
        let _t = nn::profile::phase("  actor: Adam");
        self.opt_actor.step(&mut self.actor, &self.g_actor);
        GradLog {
            critic_loss: Scalar::to_f64(critic_loss),
            actor_loss: Scalar::to_f64(actor_loss),
            td_abs: Scalar::to_f64(td_abs),
            alpha: Scalar::to_f64(log_alpha).exp(),
        }
    }

    /// Copies of the parameters (actor, critics, targets, log α).
    fn params(&self) -> Saved<T> {
        (
            self.actor.clone(),
            self.critics.clone(),
            self.targets.clone(),
            self.log_alpha,
        )
    }

    fn restore(&mut self, p: &Saved<T>) {
        self.actor.clone_from(&p.0);
        self.critics.clone_from(&p.1);
        self.targets.clone_from(&p.2);
        self.log_alpha = p.3;
    }

    /// All weights finite and within `limit` in magnitude.
    fn finite_below(&self, limit: f64) -> Option<&'static str> {
        let ok = |w: &[T]| {
            w.iter()
                .all(|&v| v.is_finite() && Scalar::to_f64(v).abs() <= limit)
        };
        if !ok(&self.critics[0]) || !ok(&self.critics[1]) {
            Some("critic weights are non-finite or exploded")
        } else if !ok(&self.actor) {
            Some("actor weights are non-finite or exploded")
        } else if !self.log_alpha.is_finite() {
            Some("log alpha is not finite")
        } else {
            None
        }
    }

    fn snapshot(&self, writer: &mut RunWriter, step: u64, episode: u64) -> Result<(), RunError> {
        writer.snapshot(
            step,
            episode,
            &[
                ("critic", &to_f64(&self.critics[0])),
                ("critic2", &to_f64(&self.critics[1])),
                ("critic_target", &to_f64(&self.targets[0])),
                ("critic2_target", &to_f64(&self.targets[1])),
                ("actor", &to_f64(&self.actor)),
                ("log_alpha", &[Scalar::to_f64(self.log_alpha)]),
            ],
        )
    }

    /// A reference batch at `step` (SPEC §4): `size` transitions drawn with a fixed seed from a
    /// deterministic rollout of the current policy (or from the replay buffer), fresh noise ε′
    /// for a′, and the soft targets computed from the current actor, target critics and α.
    fn reference(
        &mut self,
        cfg: &SacConfig,
        plant: &plants::Plant,
        buf: &ReplayBuffer<T>,
        seed: u64,
        step: u64,
    ) -> ReferenceBatch {
        let (n, m) = (plant.state_dim(), plant.action_dim());
        let mut pick = ChaCha8Rng::seed_from_u64(seed);
        pick.set_stream(7);
        let mut b = Batch::<T>::default();
        let count = match cfg.reference_source {
            ReferenceSource::Replay => {
                let k = cfg.reference_size.min(buf.len());
                let idx = rand::seq::index::sample(&mut pick, buf.len(), k).into_vec();
                buf.gather(&idx, &mut b);
                k
            }
            ReferenceSource::Rollout => {
                let mut roll = ReplayBuffer::<T>::new(plant.max_steps(), n, m);
                let (mut x, mut a) = (plant.initial_state(), vec![0.0; m]);
                let bound = plant.action_bound();
                for _ in 0..plant.max_steps() {
                    self.act_deterministic(&x, &mut a);
                    let s = x.clone();
                    let u: Vec<f64> = a.iter().map(|v| v * bound).collect();
                    let o = plant.step(&mut x, &u);
                    roll.push(&s, &a, -o.cost, &x, o.failed);
                    if o.failed || !x.iter().all(|v| v.is_finite()) {
                        break;
                    }
                }
                let k = cfg.reference_size.min(roll.len());
                let mut idx = rand::seq::index::sample(&mut pick, roll.len(), k).into_vec();
                idx.sort_unstable();
                roll.gather(&idx, &mut b);
                k
            }
        };
        b.next_noise = (0..count * m)
            .map(|_| c::<T>(pick.sample::<f64, _>(StandardNormal)))
            .collect();
        let p = Params {
            actor: &self.actor,
            critics: [&self.critics[0], &self.critics[1]],
            targets: [&self.targets[0], &self.targets[1]],
            log_alpha: self.log_alpha,
        };
        let mut ws = SacWorkspace::default();
        let y = to_f64(
            self.sac
                .td_target(&p, &b.transitions(), c(cfg.gamma), &mut ws),
        );
        ReferenceBatch {
            state_dim: n,
            action_dim: m,
            states: to_f64(&b.obs),
            actions: to_f64(&b.actions),
            costs: to_f64(&b.rewards),
            next_states: to_f64(&b.next_obs),
            next_actions: to_f64(ws.next.actions()),
            dones: to_f64(&b.dones),
            td_targets: y,
            episode: None,
            step: Some(step),
            next_noise: to_f64(&b.next_noise),
        }
    }
}

/// Train SAC with the settings `s` of `cfg`, writing the run. Stops early (status
/// `interrupted`) when `stop` is set, and at the first non-finite or exploded weight or loss
/// (status `diverged`, the snapshots ending at the last finite one).
pub(crate) fn train(
    cfg: &Config,
    s: &SacConfig,
    writer: RunWriter,
    stop: &AtomicBool,
    progress: &mut dyn FnMut(Progress),
) -> Result<Outcome, RunError> {
    match s.dtype {
        Dtype::F32 => train_in::<f32>(cfg, s, writer, stop, progress),
        Dtype::F64 => train_in::<f64>(cfg, s, writer, stop, progress),
    }
}

fn train_in<T: Scalar>(
    cfg: &Config,
    s: &SacConfig,
    mut writer: RunWriter,
    stop: &AtomicBool,
    progress: &mut dyn FnMut(Progress),
) -> Result<Outcome, RunError> {
    let started = std::time::Instant::now();
    let plant = &cfg.plant;
    let (n, m) = (plant.state_dim(), plant.action_dim());
    let bound = plant.action_bound();
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    let mut agent = Agent::<T>::new(s, n, m, &mut rng);
    // exploration, minibatches and noise on their own stream, so they never shift the inits
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    rng.set_stream(1);
    let mut buf = ReplayBuffer::<T>::new(s.buffer_size, n, m);

    let mut x = plant.initial_state();
    let (mut a, mut u) = (vec![0.0; m], vec![0.0; m]);
    let (mut episode, mut t, mut ep_return) = (1u64, 0u64, 0.0);
    let mut last = GradLog::default();
    let mut last_return = f64::NAN;
    let mut step = 0;
    let mut diverged = false;
    // the parameters of the last snapshot: a diverged run's result and `final` batch
    let mut saved = agent.params();
    let mut saved_step = 0;
    agent.snapshot(&mut writer, 0, 0)?;
    writer.checkpoint()?;
    while step < s.total_steps {
        if stop.load(Ordering::Relaxed) {
            break;
        }
        step += 1;
        t += 1;
        // uniform random actions until learning starts, then the stochastic policy
        if step <= s.learning_starts {
            a.iter_mut().for_each(|v| *v = rng.gen_range(-1.0..=1.0));
        } else {
            agent.act(&x, &mut rng, &mut a);
        }
        u.iter_mut().zip(&a).for_each(|(u, &a)| *u = a * bound);
        let x_prev = x.clone();
        let o = plant.step(&mut x, &u);
        let r = -o.cost;
        ep_return += r;
        // termination is done; the time limit truncates without done (SB3)
        buf.push(&x_prev, &a, r, &x, o.failed);
        if step > s.learning_starts {
            for _ in 0..s.gradient_steps {
                last = agent.gradient_step(&buf, s, &mut rng);
            }
        }
        writer.log_step(
            step,
            episode,
            last.td_abs,
            last.critic_loss,
            last.actor_loss,
            o.cost,
            &u,
        )?;
        let rec = &cfg.record;
        if rec.state_every > 0 && step.is_multiple_of(rec.state_every) {
            writer.trace_state(step, &x_prev, last.td_abs)?;
        }
        let is_ref = s.reference_steps.contains(&step);
        let snap_now = step.is_multiple_of(s.snapshot_every) || is_ref || step == s.total_steps;
        // losses every step; the weights every 64 steps and before every snapshot, so
        // snapshots stay finite
        let losses_ok = last.critic_loss.is_finite() && last.actor_loss.is_finite();
        let bad = if !losses_ok {
            Some("critic or actor loss is not finite")
        } else if step.is_multiple_of(64) || snap_now {
            agent.finite_below(s.divergence_threshold)
        } else {
            None
        };
        if let Some(reason) = bad {
            writer.mark_diverged(step, reason);
            diverged = true;
            break;
        }
        if o.failed || t == plant.max_steps() as u64 || !x.iter().all(|v| v.is_finite()) {
            writer.log_episode(episode, t, ep_return, o.failed, s.lr)?;
            last_return = ep_return;
            episode += 1;
            t = 0;
            ep_return = 0.0;
            x = plant.initial_state();
        }
        if snap_now {
            agent.snapshot(&mut writer, step, episode)?;
            (saved, saved_step) = (agent.params(), step);
            if is_ref {
                let b = agent.reference(s, plant, &buf, cfg.seed, step);
                writer.reference(&format!("step-{step}"), &b)?;
            }
            writer.checkpoint()?;
        }
        if step.is_multiple_of(1000) {
            progress(Progress {
                done: step,
                total: s.total_steps,
                unit: "steps",
                message: format!("{} episodes, last return {last_return:.1}", episode - 1),
            });
        }
    }
    // `final` sits at the last snapshot: an interrupted run gets one where it stopped; a
    // diverged run goes back to its last finite one, so no batch comes from broken weights
    if diverged {
        agent.restore(&saved);
    } else if saved_step != step {
        agent.snapshot(&mut writer, step, episode)?;
        saved_step = step;
    }
    let b = agent.reference(s, plant, &buf, cfg.seed, saved_step);
    writer.set_final(b);
    let interrupted = !diverged && step < s.total_steps;
    let manifest = writer.finish(interrupted)?;
    Ok(Outcome {
        manifest,
        critic: to_f64(&agent.critics[0]),
        actor: to_f64(&agent.actor),
        total_steps: step,
        episodes_run: episode - 1,
        wall_seconds: started.elapsed().as_secs_f64(),
    })
}
