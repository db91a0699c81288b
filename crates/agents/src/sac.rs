//! Soft Actor-Critic losses and their gradients (thesis ch. 3, SPEC §3.2), with
//! Stable-Baselines3 semantics: the squashed Gaussian actor, the soft TD target (eq. 3.4/3.5),
//! the twin-critic loss, the actor loss and the temperature loss, each over a batch and on flat
//! parameter slices (PyTorch `nn.Linear` order) so a trainer and a loss landscape share them.
//!
//! Every network is an [`nn::MlpSpec`]; all buffers live in reusable workspaces, so a repeated
//! batch size does not allocate.

use nn::{mse, Activation, MlpSpec, Scalar, Workspace};

/// Width of both hidden layers of actor and critics (SB3's `net_arch` default [256, 256]).
pub const HIDDEN: usize = 256;
/// SB3's clamp of the log standard deviation.
pub const LOG_STD_MIN: f64 = -20.0;
pub const LOG_STD_MAX: f64 = 2.0;
/// SB3's ε in the tanh correction −Σ ln(1 − tanh² + ε).
const TANH_EPS: f64 = 1e-6;

fn c<T: Scalar>(v: f64) -> T {
    <T as Scalar>::from_f64(v)
}

fn relu_mlp(layers: &[usize], output: Activation) -> MlpSpec {
    MlpSpec {
        layers: layers.to_vec(),
        hidden_activation: Activation::Relu,
        output_activation: output,
        output_scale: 1.0,
    }
}

/// Rows of `a` [n, ·] and `b` [n, ·] side by side into `out` [n, · + ·].
fn concat_rows<T: Copy>(a: &[T], b: &[T], n: usize, out: &mut Vec<T>) {
    out.clear();
    for (ra, rb) in a.chunks_exact(a.len() / n).zip(b.chunks_exact(b.len() / n)) {
        out.extend_from_slice(ra);
        out.extend_from_slice(rb);
    }
}

/// Index of the smaller of two values, NaN winning (as torch.min propagates NaN) and ties
/// going to the first.
fn argmin2<T: Scalar>(q1: T, q2: T) -> usize {
    usize::from(!(q1 <= q2 || q1.is_nan()))
}

/// Shape of SB3's squashed diagonal Gaussian actor: a latent MLP obs → 256 → 256 with ReLU after
/// both layers, then the heads mean = Linear(256, m) and log_std = Linear(256, m). Flat
/// parameters: latent, then mean head, then log_std head.
#[derive(Clone, Debug, PartialEq)]
pub struct Actor {
    pub latent: MlpSpec,
    pub mean: MlpSpec,
    pub log_std: MlpSpec,
}

/// What [`Actor::sample`] keeps for [`Actor::sample_vjp`].
#[derive(Clone, Debug, Default)]
pub struct ActorWorkspace<T> {
    latent: Workspace<T>,
    mean: Workspace<T>,
    log_std: Workspace<T>,
    eps: Vec<T>,
    /// log_std head output before the clamp [B, m]
    log_std_raw: Vec<T>,
    actions: Vec<T>,
    log_prob: Vec<T>,
    /// concat(obs, actions) [B, n_obs + m], the critics' input
    obs_act: Vec<T>,
    g_mean: Vec<T>,
    g_log_std: Vec<T>,
    g_h: Vec<T>,
    g_h2: Vec<T>,
}

impl Actor {
    pub fn new(n_obs: usize, n_act: usize) -> Self {
        let head = relu_mlp(&[HIDDEN, n_act], Activation::Identity);
        Self {
            latent: relu_mlp(&[n_obs, HIDDEN, HIDDEN], Activation::Relu),
            mean: head.clone(),
            log_std: head,
        }
    }

    pub fn n_obs(&self) -> usize {
        self.latent.n_inputs()
    }

    pub fn n_act(&self) -> usize {
        self.mean.n_outputs()
    }

    pub fn n_params(&self) -> usize {
        self.latent.n_params() + self.mean.n_params() + self.log_std.n_params()
    }

    fn split<'p, T>(&self, p: &'p [T]) -> (&'p [T], &'p [T], &'p [T]) {
        assert_eq!(p.len(), self.n_params(), "actor params length");
        let (latent, heads) = p.split_at(self.latent.n_params());
        let (mean, log_std) = heads.split_at(self.mean.n_params());
        (latent, mean, log_std)
    }

    /// Reparameterised squashed sample for the noise `eps` [B, m] at `obs` [B, n_obs]:
    /// a = tanh(mean + exp(log_std)·eps) [B, m] and its log-density [B]
    /// log π = Σ_j [−½eps_j² − log_std_j − ½ln 2π] − Σ_j ln(1 − a_j² + 1e-6), log_std clamped to
    /// [−20, 2]. (SB3 evaluates the Gaussian term from (pre − mean)/std, which is eps.)
    pub fn sample<'w, T: Scalar>(
        &self,
        params: &[T],
        obs: &[T],
        eps: &[T],
        ws: &'w mut ActorWorkspace<T>,
    ) -> (&'w [T], &'w [T]) {
        let m = self.n_act();
        let batch = eps.len() / m;
        assert_eq!(eps.len(), batch * m, "eps length");
        let (pl, pm, ps) = self.split(params);
        let h = self.latent.forward(pl, obs, batch, &mut ws.latent);
        let mean = self.mean.forward(pm, h, batch, &mut ws.mean);
        let log_std = self.log_std.forward(ps, h, batch, &mut ws.log_std);
        ws.eps.clear();
        ws.eps.extend_from_slice(eps);
        ws.log_std_raw.clear();
        ws.log_std_raw.extend_from_slice(log_std);
        ws.actions.resize(batch * m, T::zero());
        ws.log_prob.resize(batch, T::zero());
        let (half, one) = (c::<T>(0.5), T::one());
        let (lo, hi) = (c::<T>(LOG_STD_MIN), c::<T>(LOG_STD_MAX));
        let half_ln_2pi = c::<T>(0.5 * std::f64::consts::TAU.ln());
        for (b, lp) in ws.log_prob.iter_mut().enumerate() {
            let (mut gauss, mut squash) = (T::zero(), T::zero());
            for i in b * m..(b + 1) * m {
                let ls = log_std[i];
                let ls = if ls < lo {
                    lo
                } else if ls > hi {
                    hi
                } else {
                    ls
                };
                let a = (mean[i] + ls.exp() * eps[i]).tanh();
                ws.actions[i] = a;
                gauss += -half * eps[i] * eps[i] - ls - half_ln_2pi;
                squash += (one - a * a + c(TANH_EPS)).ln();
            }
            *lp = gauss - squash;
        }
        concat_rows(obs, &ws.actions, batch, &mut ws.obs_act);
        (&ws.actions, &ws.log_prob)
    }

    /// Vector–Jacobian product of the last [`Self::sample`] in `ws`: writes (overwrites) into
    /// `grad_params` the gradient of Σ grad_actions·a + Σ grad_log_prob·log π through the mean,
    /// the clamped log_std (zero where clamped, as torch.clamp), the reparameterisation and
    /// the tanh correction. The Gaussian term depends on log_std only: through eps it is constant.
    pub fn sample_vjp<T: Scalar>(
        &self,
        params: &[T],
        ws: &mut ActorWorkspace<T>,
        grad_actions: &[T],
        grad_log_prob: &[T],
        grad_params: &mut [T],
    ) {
        let m = self.n_act();
        let batch = ws.log_prob.len();
        assert_eq!(grad_actions.len(), batch * m, "grad_actions length");
        assert_eq!(grad_log_prob.len(), batch, "grad_log_prob length");
        let (pl, pm, ps) = self.split(params);
        let (lo, hi) = (c::<T>(LOG_STD_MIN), c::<T>(LOG_STD_MAX));
        let (one, two) = (T::one(), c::<T>(2.0));
        ws.g_mean.resize(batch * m, T::zero());
        ws.g_log_std.resize(batch * m, T::zero());
        for i in 0..batch * m {
            let (a, ls, glp) = (ws.actions[i], ws.log_std_raw[i], grad_log_prob[i / m]);
            // ∂/∂a of −ln(1 − a² + ε) is 2a/(1 − a² + ε); tanh' = 1 − a².
            let g_pre =
                (grad_actions[i] + glp * two * a / (one - a * a + c(TANH_EPS))) * (one - a * a);
            ws.g_mean[i] = g_pre;
            ws.g_log_std[i] = if lo <= ls && ls <= hi {
                g_pre * ws.eps[i] * ls.exp() - glp
            } else {
                T::zero()
            };
        }
        let (gl, heads) = grad_params.split_at_mut(self.latent.n_params());
        let (gm, gs) = heads.split_at_mut(self.mean.n_params());
        ws.g_h.resize(batch * HIDDEN, T::zero());
        ws.g_h2.resize(batch * HIDDEN, T::zero());
        self.mean
            .vjp(pm, &mut ws.mean, &ws.g_mean, Some(gm), Some(&mut ws.g_h));
        self.log_std.vjp(
            ps,
            &mut ws.log_std,
            &ws.g_log_std,
            Some(gs),
            Some(&mut ws.g_h2),
        );
        ws.g_h
            .iter_mut()
            .zip(&ws.g_h2)
            .for_each(|(g, &g2)| *g += g2);
        self.latent.vjp(pl, &mut ws.latent, &ws.g_h, Some(gl), None);
    }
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
    g_q: [Vec<T>; 2],
    g_obs_act: Vec<T>,
    g_act: Vec<T>,
    g_log_prob: Vec<T>,
}

impl<T> SacWorkspace<T> {
    /// The TD target of the last [`Sac::td_target`] or [`Sac::critic_loss`].
    pub fn td_target(&self) -> &[T] {
        &self.y
    }
}

impl Sac {
    pub fn new(n_obs: usize, n_act: usize) -> Self {
        Self {
            actor: Actor::new(n_obs, n_act),
            critic: relu_mlp(&[n_obs + n_act, HIDDEN, HIDDEN, 1], Activation::Identity),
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

    /// Soft TD target (eq. 3.4/3.5) y = r + (1 − done)·γ·(min(Q̄1, Q̄2)(s′, a′) − α·log π(a′|s′)),
    /// a′ the current actor's sample at s′ for `next_noise`; no gradient flows through y.
    pub fn td_target<'w, T: Scalar>(
        &self,
        p: &Params<T>,
        batch: &Transitions<T>,
        gamma: T,
        ws: &'w mut SacWorkspace<T>,
    ) -> &'w [T] {
        let n = batch.rewards.len();
        let alpha = p.log_alpha.exp();
        self.actor
            .sample(p.actor, batch.next_obs, batch.next_noise, &mut ws.next);
        let (log_prob, [w1, w2]) = (&ws.next.log_prob, &mut ws.q);
        let q1 = self.critic.forward(p.targets[0], &ws.next.obs_act, n, w1);
        let q2 = self.critic.forward(p.targets[1], &ws.next.obs_act, n, w2);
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
        let n = batch.rewards.len();
        self.td_target(p, batch, gamma, ws);
        concat_rows(batch.obs, batch.actions, n, &mut ws.obs_act);
        let half = c::<T>(0.5);
        let mut losses = [T::zero(); 2];
        for (k, grad) in grads.into_iter().enumerate() {
            let q = self
                .critic
                .forward(p.critics[k], &ws.obs_act, n, &mut ws.q[k]);
            let g = &mut ws.g_q[k];
            g.resize(n, T::zero());
            losses[k] = mse(q, &ws.y, g);
            g.iter_mut().for_each(|g| *g *= half);
            self.critic
                .vjp(p.critics[k], &mut ws.q[k], g, Some(grad), None);
        }
        half * (losses[0] + losses[1])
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
        let n = ws.pi.log_prob.len();
        let (m, n_obs) = (self.actor.n_act(), self.actor.n_obs());
        let inv_n = T::one() / c::<T>(n as f64);
        let alpha = p.log_alpha.exp();
        let [w1, w2] = &mut ws.q;
        let q1 = self.critic.forward(p.critics[0], &ws.pi.obs_act, n, w1);
        let q2 = self.critic.forward(p.critics[1], &ws.pi.obs_act, n, w2);
        let mut loss = T::zero();
        for g in &mut ws.g_q {
            g.clear();
            g.resize(n, T::zero());
        }
        for i in 0..n {
            let k = argmin2(q1[i], q2[i]);
            loss += alpha * ws.pi.log_prob[i] - [q1[i], q2[i]][k];
            ws.g_q[k][i] = -inv_n;
        }
        ws.g_act.clear();
        ws.g_act.resize(n * m, T::zero());
        ws.g_obs_act.resize(n * (n_obs + m), T::zero());
        for k in 0..2 {
            let g = &mut ws.g_obs_act;
            self.critic
                .vjp(p.critics[k], &mut ws.q[k], &ws.g_q[k], None, Some(g));
            for (ga, row) in ws.g_act.chunks_exact_mut(m).zip(g.chunks_exact(n_obs + m)) {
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
