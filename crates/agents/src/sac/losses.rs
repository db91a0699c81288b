//! Soft Actor-Critic losses and their gradients (thesis ch. 3, SPEC §3.2), with
//! Stable-Baselines3 semantics: the squashed Gaussian actor, the soft TD target (eq. 3.4/3.5),
//! the twin-critic loss, the actor loss and the temperature loss, each over a batch and on flat
//! parameter slices (PyTorch `nn.Linear` order) so a trainer and a loss landscape share them.
//!
//! Every network is an [`nn::MlpSpec`]; all buffers live in reusable workspaces, so a repeated
//! batch size does not allocate.

pub use crate::replay::Transitions;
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

/// Buffers of the SAC losses. `pi` holds the policy sample on s for the actor and temperature
/// losses, `next` the one on s′ for the target.
#[derive(Clone, Debug, Default)]
pub struct SacWorkspace<T> {
    pub(super) pi: ActorWorkspace<T>,
    pub(super) next: ActorWorkspace<T>,
    pub(super) q: [Workspace<T>; 2],
    pub(super) obs_act: Vec<T>,
    pub(super) y: Vec<T>,
    pub(super) g_q: [Vec<T>; 3],
    /// The rows each critic back-propagates the actor loss through (where it is the smaller
    /// one), the part of the larger set the other core takes, and the forward of each
    rows: [Vec<usize>; 2],
    tail: Vec<usize>,
    q_rows: [Workspace<T>; 3],
    g_obs_act: [Vec<T>; 3],
    g_act: Vec<T>,
    g_log_prob: Vec<T>,
    /// mean |y − Q1(s, a)| of the last [`Sac::critic_loss`]
    pub(super) td_abs: T,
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
    pub(super) fn sample_both<T: Scalar>(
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
    pub(super) fn td_target_sampled<'w, T: Scalar>(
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
    pub(super) fn critic_half<T: Scalar>(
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
    pub(super) fn actor_loss_on_q<T: Scalar>(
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
