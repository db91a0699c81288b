//! TD3's losses and their gradients (Fujimoto et al. 2018) with Stable-Baselines3's semantics,
//! over a batch and on flat parameter slices (PyTorch `nn.Linear` order):
//!
//! - target policy smoothing a′ = clip(π̄(s′) + clip(σ·ε′, ±c), ±1) and the clipped double-Q
//!   target y = r + (1 − done)·γ·min(Q̄₁, Q̄₂)(s′, a′), with no gradient through y;
//! - the critic loss Σᵢ MSE(Qᵢ(s, a), y) (SB3 sums the two critics' MSEs, no ½);
//! - the actor loss −mean Q₁(s, π(s)), through the first critic only.
//!
//! The deterministic actor is SB3's `Actor.mu`: a ReLU MLP with a tanh output in [−1, 1] (the
//! action space scales it to the plant's bound).

pub use crate::replay::Transitions;
use nn::squashed::{concat_rows, relu_mlp};
use nn::{mse, Activation, MlpSpec, Scalar, Workspace};

fn c<T: Scalar>(v: f64) -> T {
    <T as Scalar>::from_f64(v)
}

/// x clipped to [lo, hi], NaN passing through (as torch.clamp).
fn clamp<T: Scalar>(x: T, lo: T, hi: T) -> T {
    if x < lo {
        lo
    } else if x > hi {
        hi
    } else {
        x
    }
}

/// The smaller of two values, NaN winning (as torch.min propagates NaN), ties to the first.
fn min2<T: Scalar>(q1: T, q2: T) -> T {
    if q1 <= q2 || q1.is_nan() {
        q1
    } else {
        q2
    }
}

/// The networks of one TD3 agent: the actor MLP n_obs → net_arch → m with ReLU and a tanh
/// output, and the shape shared by both critics and their targets, (n_obs + m) → net_arch → 1
/// on concat(obs, action).
#[derive(Clone, Debug, PartialEq)]
pub struct Td3 {
    pub actor: MlpSpec,
    pub critic: MlpSpec,
}

/// Parameters a loss reads.
#[derive(Clone, Copy, Debug)]
pub struct Params<'a, T> {
    pub actor: &'a [T],
    pub actor_target: &'a [T],
    pub critics: [&'a [T]; 2],
    pub targets: [&'a [T]; 2],
}

/// Target policy smoothing: the noise σ·ε′ clipped to ±`clip`, in the actor's units.
#[derive(Clone, Copy, Debug)]
pub struct Smoothing {
    pub sigma: f64,
    pub clip: f64,
}

/// Buffers of the TD3 losses, reused so a repeated batch size does not allocate.
#[derive(Clone, Debug, Default)]
pub struct Td3Workspace<T> {
    actor: Workspace<T>,
    q: [Workspace<T>; 2],
    next_actions: Vec<T>,
    next_obs_act: Vec<T>,
    obs_act: Vec<T>,
    pi_obs_act: Vec<T>,
    y: Vec<T>,
    g_q: [Vec<T>; 2],
    g_obs_act: Vec<T>,
    g_act: Vec<T>,
    /// mean |y − Q1(s, a)| of the last [`Td3::critic_loss`]
    td_abs: T,
}

impl<T: Copy> Td3Workspace<T> {
    /// The TD target of the last [`Td3::td_target`] or [`Td3::critic_loss`].
    pub fn td_target(&self) -> &[T] {
        &self.y
    }

    /// The smoothed bootstrap actions a′ of the last [`Td3::td_target`], [B, m].
    pub fn next_actions(&self) -> &[T] {
        &self.next_actions
    }

    /// Mean |y − Q1(s, a)| over the batch of the last [`Td3::critic_loss`].
    pub fn td_abs_mean(&self) -> T {
        self.td_abs
    }
}

impl Td3 {
    pub fn new(n_obs: usize, n_act: usize, net_arch: &[usize]) -> Self {
        let layers = |first: usize, last: usize| -> Vec<usize> {
            std::iter::once(first)
                .chain(net_arch.iter().copied())
                .chain(std::iter::once(last))
                .collect()
        };
        Self {
            actor: relu_mlp(&layers(n_obs, n_act), Activation::Tanh),
            critic: relu_mlp(&layers(n_obs + n_act, 1), Activation::Identity),
        }
    }

    pub fn n_obs(&self) -> usize {
        self.actor.n_inputs()
    }

    pub fn n_act(&self) -> usize {
        self.actor.n_outputs()
    }

    /// The deterministic actions π(obs) ∈ [−1, 1], [B, m].
    pub fn act<'w, T: Scalar>(&self, actor: &[T], obs: &[T], ws: &'w mut Workspace<T>) -> &'w [T] {
        let n = obs.len() / self.n_obs();
        self.actor.forward(actor, obs, n, ws)
    }

    /// Clipped double-Q target with target policy smoothing (Fujimoto et al. eq. 14–15, SB3's
    /// `TD3.train`): a′ = clip(π̄(s′) + clip(σ·ε′, ±c), ±1) with ε′ = `batch.next_noise`, then
    /// y = r + (1 − done)·γ·min(Q̄₁, Q̄₂)(s′, a′). No gradient flows through y.
    pub fn td_target<'w, T: Scalar>(
        &self,
        p: &Params<T>,
        batch: &Transitions<T>,
        gamma: T,
        smoothing: Smoothing,
        ws: &'w mut Td3Workspace<T>,
    ) -> &'w [T] {
        let n = batch.rewards.len();
        let (sigma, clip, one) = (c::<T>(smoothing.sigma), c::<T>(smoothing.clip), T::one());
        let a = self
            .actor
            .forward(p.actor_target, batch.next_obs, n, &mut ws.actor);
        ws.next_actions.clear();
        ws.next_actions.extend(
            a.iter()
                .zip(batch.next_noise)
                .map(|(&a, &e)| clamp(a + clamp(sigma * e, -clip, clip), -one, one)),
        );
        concat_rows(batch.next_obs, &ws.next_actions, n, &mut ws.next_obs_act);
        let (x, [w1, w2]) = (&ws.next_obs_act, &mut ws.q);
        // the twin target critics are independent: one per core
        let (q1, q2) = rayon::join(
            || self.critic.forward(p.targets[0], x, n, w1),
            || self.critic.forward(p.targets[1], x, n, w2),
        );
        ws.y.clear();
        ws.y.extend(
            (0..n).map(|i| batch.rewards[i] + (one - batch.dones[i]) * gamma * min2(q1[i], q2[i])),
        );
        &ws.y
    }

    /// Critic loss MSE(Q₁(s, a), y) + MSE(Q₂(s, a), y) with y from [`Self::td_target`];
    /// writes (overwrites) its gradients w.r.t. the two critics' parameters.
    pub fn critic_loss<T: Scalar>(
        &self,
        p: &Params<T>,
        batch: &Transitions<T>,
        gamma: T,
        smoothing: Smoothing,
        ws: &mut Td3Workspace<T>,
        grads: [&mut [T]; 2],
    ) -> T {
        self.td_target(p, batch, gamma, smoothing, ws);
        self.critic_loss_on_target(p.critics, batch, ws, grads)
    }

    /// [`Self::critic_loss`] on the targets already in `ws`.
    pub(super) fn critic_loss_on_target<T: Scalar>(
        &self,
        critics: [&[T]; 2],
        batch: &Transitions<T>,
        ws: &mut Td3Workspace<T>,
        grads: [&mut [T]; 2],
    ) -> T {
        let n = batch.rewards.len();
        concat_rows(batch.obs, batch.actions, n, &mut ws.obs_act);
        let (y, x) = (&ws.y, &ws.obs_act);
        let ([w1, w2], [g1, g2], [d1, d2]) = (&mut ws.q, &mut ws.g_q, grads);
        // the twin critics are independent: one per core
        let ((l1, td), (l2, _)) = rayon::join(
            || self.critic_part(critics[0], x, y, w1, g1, d1),
            || self.critic_part(critics[1], x, y, w2, g2, d2),
        );
        ws.td_abs = td;
        l1 + l2
    }

    /// One critic's term of the critic loss at inputs `x` [n, n_obs + m] and targets `y`: its
    /// MSE, its gradient written (overwritten) into `grad`, and mean |y − Q|.
    fn critic_part<T: Scalar>(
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
        self.critic.vjp(w, q_ws, g, Some(grad), None);
        (loss, td)
    }

    /// Actor loss −mean Q₁(s, π(s)) (the deterministic policy gradient through the first
    /// critic, SB3's `q1_forward`); writes (overwrites) its gradient w.r.t. the actor.
    pub fn actor_loss<T: Scalar>(
        &self,
        actor: &[T],
        critic1: &[T],
        obs: &[T],
        ws: &mut Td3Workspace<T>,
        grad_actor: &mut [T],
    ) -> T {
        let (n_obs, m) = (self.n_obs(), self.n_act());
        let n = obs.len() / n_obs;
        let a = self.actor.forward(actor, obs, n, &mut ws.actor);
        concat_rows(obs, a, n, &mut ws.pi_obs_act);
        let q = self
            .critic
            .forward(critic1, &ws.pi_obs_act, n, &mut ws.q[0]);
        let loss = -(q.iter().copied().sum::<T>() / c::<T>(n as f64));
        // ∂L/∂Q₁ = −1/n per row, back through the critic to its action input ...
        let g = &mut ws.g_q[0];
        g.clear();
        g.resize(n, -(T::one() / c::<T>(n as f64)));
        ws.g_obs_act.resize(n * (n_obs + m), T::zero());
        self.critic
            .vjp(critic1, &mut ws.q[0], g, None, Some(&mut ws.g_obs_act));
        ws.g_act.clear();
        for row in ws.g_obs_act.chunks_exact(n_obs + m) {
            ws.g_act.extend_from_slice(&row[n_obs..]);
        }
        // ... and through the actor
        self.actor
            .vjp(actor, &mut ws.actor, &ws.g_act, Some(grad_actor), None);
        loss
    }
}
