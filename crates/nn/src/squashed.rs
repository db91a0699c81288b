//! SB3's squashed diagonal Gaussian policy as one flat-parameter MLP (thesis ch. 3, SPEC
//! §3.2): the reparameterised sample a = tanh(μ + σε), its log-density with the tanh
//! correction, the deterministic action tanh(μ), and the vector–Jacobian product of a sample.
//! Here rather than in the SAC trainer so the trainer and the loss-landscape tools (which read
//! runs, never trainers) share one implementation.

use crate::{cst, Activation, MlpSpec, Scalar, Workspace};

/// Width of both hidden layers of actor and critics (SB3's `net_arch` default [256, 256]).
pub const HIDDEN: usize = 256;
/// SB3's clamp of the log standard deviation.
pub const LOG_STD_MIN: f64 = -20.0;
pub const LOG_STD_MAX: f64 = 2.0;
/// SB3's ε in the tanh correction −Σ ln(1 − tanh² + ε).
const TANH_EPS: f64 = 1e-6;

pub fn relu_mlp(layers: &[usize], output: Activation) -> MlpSpec {
    MlpSpec {
        layers: layers.to_vec(),
        hidden_activation: Activation::Relu,
        output_activation: output,
        output_scale: 1.0,
    }
}

/// Rows of `a` [n, ·] and `b` [n, ·] side by side into `out` [n, · + ·].
pub fn concat_rows<T: Copy>(a: &[T], b: &[T], n: usize, out: &mut Vec<T>) {
    out.clear();
    for (ra, rb) in a.chunks_exact(a.len() / n).zip(b.chunks_exact(b.len() / n)) {
        out.extend_from_slice(ra);
        out.extend_from_slice(rb);
    }
}

/// Shape of SB3's squashed diagonal Gaussian actor: a latent obs → 256 → 256 with ReLU after
/// both layers, then the heads mean = Linear(256, m) and log_std = Linear(256, m).
///
/// The two heads are stored as one Linear(256, 2m) whose first m outputs are the mean and last
/// m the log_std, so the whole actor is one [`MlpSpec`] `[n_obs, 256, 256, 2m]` with identity
/// output: the run format's NET object describes it, and its flat parameters are plain
/// `nn.Linear` order (latent layers, then the head weight [2m, 256] with the mean rows first,
/// then the head bias [2m]). [`Actor::from_sb3`] / [`Actor::to_sb3`] convert from and to SB3's
/// order (latent, mean weight, mean bias, log_std weight, log_std bias).
#[derive(Clone, Debug, PartialEq)]
pub struct Actor {
    pub net: MlpSpec,
    /// the clamp of the log standard deviation (SB3: [`LOG_STD_MIN`], [`LOG_STD_MAX`])
    pub log_std_min: f64,
    pub log_std_max: f64,
}

/// What [`Actor::sample`] keeps for [`Actor::sample_vjp`].
#[derive(Clone, Debug, Default)]
pub struct ActorWorkspace<T> {
    net: Workspace<T>,
    eps: Vec<T>,
    /// head output [B, 2m]: mean, then log_std before the clamp
    head: Vec<T>,
    actions: Vec<T>,
    log_prob: Vec<T>,
    /// concat(obs, actions) [B, n_obs + m], the critics' input
    obs_act: Vec<T>,
    g_head: Vec<T>,
}

impl<T> ActorWorkspace<T> {
    /// Actions of the last [`Actor::sample`] [B, m].
    pub fn actions(&self) -> &[T] {
        &self.actions
    }

    /// log π of the last [`Actor::sample`] [B].
    pub fn log_prob(&self) -> &[T] {
        &self.log_prob
    }

    /// concat(obs, actions) of the last [`Actor::sample`] [B, n_obs + m]: the critics' input.
    pub fn obs_act(&self) -> &[T] {
        &self.obs_act
    }
}

impl Actor {
    pub fn new(n_obs: usize, n_act: usize) -> Self {
        Self::with_hidden(n_obs, n_act, HIDDEN)
    }

    pub fn with_hidden(n_obs: usize, n_act: usize, hidden: usize) -> Self {
        Self::of(relu_mlp(
            &[n_obs, hidden, hidden, 2 * n_act],
            Activation::Identity,
        ))
    }

    /// The actor with network `net` ([n_obs, ..., 2m]) and SB3's log-std clamp.
    pub fn of(net: MlpSpec) -> Self {
        Self {
            net,
            log_std_min: LOG_STD_MIN,
            log_std_max: LOG_STD_MAX,
        }
    }

    pub fn n_obs(&self) -> usize {
        self.net.n_inputs()
    }

    pub fn n_act(&self) -> usize {
        self.net.n_outputs() / 2
    }

    pub fn n_params(&self) -> usize {
        self.net.n_params()
    }

    /// Start of the head weight and of the head bias in the flat vector.
    fn head_ranges(&self) -> (usize, usize) {
        let last = self.net.layer_ranges().pop().expect("actor has layers");
        (last.weight.start, last.bias.start)
    }

    /// Our layout from SB3's (latent, mean W, mean b, log_std W, log_std b).
    pub fn from_sb3<T: Copy>(&self, sb3: &[T]) -> Vec<T> {
        assert_eq!(sb3.len(), self.n_params(), "actor params length");
        let (w0, b0) = self.head_ranges();
        let (m, wm) = (self.n_act(), (b0 - w0) / 2);
        let head = &sb3[w0..];
        let mut out = sb3[..w0].to_vec();
        out.extend_from_slice(&head[..wm]);
        out.extend_from_slice(&head[wm + m..2 * wm + m]);
        out.extend_from_slice(&head[wm..wm + m]);
        out.extend_from_slice(&head[2 * wm + m..]);
        out
    }

    /// SB3's layout from ours (the inverse of [`Self::from_sb3`]).
    pub fn to_sb3<T: Copy>(&self, ours: &[T]) -> Vec<T> {
        assert_eq!(ours.len(), self.n_params(), "actor params length");
        let (w0, b0) = self.head_ranges();
        let (m, wm) = (self.n_act(), (b0 - w0) / 2);
        let head = &ours[w0..];
        let mut out = ours[..w0].to_vec();
        out.extend_from_slice(&head[..wm]);
        out.extend_from_slice(&head[2 * wm..2 * wm + m]);
        out.extend_from_slice(&head[wm..2 * wm]);
        out.extend_from_slice(&head[2 * wm + m..]);
        out
    }

    /// The deterministic action tanh(mean) at `obs` [B, n_obs] into `out` [B, m] (SB3's
    /// `predict(deterministic=True)`).
    pub fn deterministic<T: Scalar>(
        &self,
        params: &[T],
        obs: &[T],
        ws: &mut ActorWorkspace<T>,
        out: &mut [T],
    ) {
        let m = self.n_act();
        let batch = obs.len() / self.n_obs();
        let head = self.net.forward(params, obs, batch, &mut ws.net);
        for (o, row) in out.chunks_exact_mut(m).zip(head.chunks_exact(2 * m)) {
            o.iter_mut()
                .zip(&row[..m])
                .for_each(|(o, &mu)| *o = mu.tanh());
        }
    }

    /// Reparameterised squashed sample for the noise `eps` [B, m] at `obs` [B, n_obs]:
    /// a = tanh(mean + exp(log_std)·eps) [B, m] and its log-density [B]
    /// log π = Σ_j [−½eps_j² − log_std_j − ½ln 2π] − Σ_j ln(1 − a_j² + 1e-6), log_std clamped to
    /// [log_std_min, log_std_max] (SB3: [−20, 2]). (SB3 evaluates the Gaussian term from (pre − mean)/std, which is eps.)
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
        let head = self.net.forward(params, obs, batch, &mut ws.net);
        ws.head.clear();
        ws.head.extend_from_slice(head);
        ws.eps.clear();
        ws.eps.extend_from_slice(eps);
        ws.actions.resize(batch * m, T::zero());
        ws.log_prob.resize(batch, T::zero());
        let (half, one) = (cst::<T>(0.5), T::one());
        let (lo, hi) = (cst::<T>(self.log_std_min), cst::<T>(self.log_std_max));
        let half_ln_2pi = cst::<T>(0.5 * std::f64::consts::TAU.ln());
        for (b, lp) in ws.log_prob.iter_mut().enumerate() {
            let (mean, log_std) = ws.head[b * 2 * m..(b + 1) * 2 * m].split_at(m);
            let (mut gauss, mut squash) = (T::zero(), T::zero());
            for j in 0..m {
                let i = b * m + j;
                // NaN passes through, as torch.clamp: a diverging run must stay visible
                let ls = if log_std[j] < lo {
                    lo
                } else if log_std[j] > hi {
                    hi
                } else {
                    log_std[j]
                };
                let a = (mean[j] + ls.exp() * eps[i]).tanh();
                ws.actions[i] = a;
                gauss += -half * eps[i] * eps[i] - ls - half_ln_2pi;
                squash += (one - a * a + cst(TANH_EPS)).ln();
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
        let (lo, hi) = (cst::<T>(self.log_std_min), cst::<T>(self.log_std_max));
        let (one, two) = (T::one(), cst::<T>(2.0));
        ws.g_head.resize(batch * 2 * m, T::zero());
        for (b, &glp) in grad_log_prob.iter().enumerate() {
            for j in 0..m {
                let i = b * m + j;
                let (a, ls) = (ws.actions[i], ws.head[b * 2 * m + m + j]);
                // ∂/∂a of −ln(1 − a² + ε) is 2a/(1 − a² + ε); tanh' = 1 − a².
                let g_pre = (grad_actions[i] + glp * two * a / (one - a * a + cst(TANH_EPS)))
                    * (one - a * a);
                ws.g_head[b * 2 * m + j] = g_pre;
                // clamp() passes the gradient where lo ≤ ls ≤ hi, as torch.clamp
                ws.g_head[b * 2 * m + m + j] = if lo <= ls && ls <= hi {
                    g_pre * ws.eps[i] * ls.exp() - glp
                } else {
                    T::zero()
                };
            }
        }
        self.net
            .vjp(params, &mut ws.net, &ws.g_head, Some(grad_params), None);
    }
}
