//! PPO's networks, initialisation, Gaussian policy, GAE and losses with their gradients, on
//! flat parameters, as Stable-Baselines3 defines them (`ActorCriticPolicy`, `DiagGaussian
//! Distribution`, `RolloutBuffer.compute_returns_and_advantage`, `PPO.train`):
//!
//! - the policy MLP μ(s) (tanh hidden layers, linear output: SB3's `mlp_extractor.policy_net`
//!   followed by `action_net`) and a state-independent log-std ℓ, so π(·|s) = N(μ(s), diag e^{2ℓ});
//! - the value MLP V(s) (SB3's `mlp_extractor.value_net` followed by `value_net`), separate;
//! - the loss L = L_clip + ent_coef · L_ent + vf_coef · L_V over a minibatch, with
//!   L_clip = −mean min(Â·ρ, Â·clip(ρ, 1 ± ε)), ρ = exp(log π(a|s) − log π_old(a|s)),
//!   L_ent = −mean H(π(·|s)), L_V = mean (R − V̂)², V̂ = V(s) or v_old + clip(V(s) − v_old, ±ε_V).
//!
//! The parameters of one agent are one flat vector θ = [policy MLP | ℓ | value MLP]: the policy
//! MLP and ℓ are a snapshot's `actor` row (the run format's `gaussian` head), the value MLP its
//! `critic` row; SB3's one Adam and its `clip_grad_norm_` act on all of θ together.

use nn::{Activation, MlpSpec, Scalar, Workspace};
use rand::Rng;
use rand_distr::StandardNormal;

fn c<T: Scalar>(v: f64) -> T {
    <T as Scalar>::from_f64(v)
}

/// ln √(2π), the Gaussian's normalising constant per dimension (torch's `Normal.log_prob`).
const LN_SQRT_2PI: f64 = 0.918_938_533_204_672_7;

/// The two networks of one PPO agent.
#[derive(Clone, Debug, PartialEq)]
pub struct Ppo {
    /// n_obs → pi_arch → m, tanh hidden, identity output: the Gaussian's mean
    pub pi: MlpSpec,
    /// n_obs → vf_arch → 1, tanh hidden, identity output: V(s)
    pub vf: MlpSpec,
}

/// The coefficients of a loss evaluation: which parts and how much of each enter the gradient.
#[derive(Clone, Copy, Debug)]
pub struct Coefs {
    pub clip_range: f64,
    pub clip_range_vf: Option<f64>,
    pub normalize_advantage: bool,
    /// weights of L_clip, L_ent and L_V in the loss whose gradient is written (training: 1,
    /// ent_coef, vf_coef; a test of one part alone: 1 for it and 0 for the others)
    pub weights: [f64; 3],
}

/// A minibatch of the rollout, row-major: obs [B, n], actions [B, m] (the unclipped samples),
/// the rest [B].
#[derive(Clone, Copy, Debug)]
pub struct Minibatch<'a, T> {
    pub obs: &'a [T],
    pub actions: &'a [T],
    pub old_values: &'a [T],
    pub old_log_probs: &'a [T],
    pub advantages: &'a [T],
    pub returns: &'a [T],
}

/// The parts of the loss on one minibatch (each unweighted) and the weighted total.
#[derive(Clone, Copy, Debug, Default)]
pub struct LossParts {
    pub policy_loss: f64,
    pub value_loss: f64,
    pub entropy_loss: f64,
    /// weights[0]·policy_loss + weights[1]·entropy_loss + weights[2]·value_loss
    pub loss: f64,
    /// the fraction of rows with |ρ − 1| > ε (SB3's `clip_fraction`)
    pub clip_fraction: f64,
}

/// Buffers of the loss, reused so a repeated minibatch size does not allocate.
#[derive(Clone, Debug, Default)]
pub struct PpoWorkspace<T> {
    pi: Workspace<T>,
    vf: Workspace<T>,
    adv: Vec<T>,
    log_prob: Vec<T>,
    ratio: Vec<T>,
    values: Vec<T>,
    g_mu: Vec<T>,
    g_v: Vec<T>,
}

impl<T: Copy> PpoWorkspace<T> {
    /// log π(a|s) of the last loss's rows.
    pub fn log_prob(&self) -> &[T] {
        &self.log_prob
    }
    /// ρ of the last loss's rows.
    pub fn ratio(&self) -> &[T] {
        &self.ratio
    }
    /// V(s) of the last loss's rows.
    pub fn values(&self) -> &[T] {
        &self.values
    }
}

fn tanh_mlp(layers: Vec<usize>) -> MlpSpec {
    MlpSpec {
        layers,
        hidden_activation: Activation::Tanh,
        output_activation: Activation::Identity,
        output_scale: 1.0,
    }
}

/// `a` [rows, cols] (row-major, rows ≥ cols) with orthonormal columns, by modified
/// Gram–Schmidt: the Q of a QR whose R has a positive diagonal, which is what torch's
/// `orthogonal_` makes of its QR (`q *= sign(diag(r))`).
fn orthonormal_columns(a: &mut [f64], rows: usize, cols: usize) {
    for j in 0..cols {
        for i in 0..j {
            let dot: f64 = (0..rows).map(|r| a[r * cols + i] * a[r * cols + j]).sum();
            for r in 0..rows {
                a[r * cols + j] -= dot * a[r * cols + i];
            }
        }
        let norm = (0..rows)
            .map(|r| a[r * cols + j].powi(2))
            .sum::<f64>()
            .sqrt();
        for r in 0..rows {
            a[r * cols + j] /= norm;
        }
    }
}

/// torch's `nn.init.orthogonal_(w, gain)` for a weight [out, in]: a standard-normal matrix,
/// transposed when it is wide, orthonormalised, transposed back, times `gain`. Equal to torch's
/// in distribution (Haar-uniform), not in values: the generators differ.
pub fn orthogonal<R: Rng + ?Sized>(out: usize, inp: usize, gain: f64, rng: &mut R) -> Vec<f64> {
    let mut w: Vec<f64> = (0..out * inp).map(|_| rng.sample(StandardNormal)).collect();
    if out >= inp {
        orthonormal_columns(&mut w, out, inp);
    } else {
        // wide: orthonormalise the columns of wᵀ [inp, out], then transpose back
        let mut t: Vec<f64> = (0..inp * out)
            .map(|k| w[(k % out) * inp + k / out])
            .collect();
        orthonormal_columns(&mut t, inp, out);
        for r in 0..out {
            for col in 0..inp {
                w[r * inp + col] = t[col * out + r];
            }
        }
    }
    w.iter().map(|v| v * gain).collect()
}

impl Ppo {
    pub fn new(n_obs: usize, n_act: usize, pi_arch: &[usize], vf_arch: &[usize]) -> Self {
        let layers = |arch: &[usize], last: usize| -> Vec<usize> {
            std::iter::once(n_obs)
                .chain(arch.iter().copied())
                .chain(std::iter::once(last))
                .collect()
        };
        Self {
            pi: tanh_mlp(layers(pi_arch, n_act)),
            vf: tanh_mlp(layers(vf_arch, 1)),
        }
    }

    pub fn n_obs(&self) -> usize {
        self.pi.n_inputs()
    }

    pub fn n_act(&self) -> usize {
        self.pi.n_outputs()
    }

    /// Parameters of the actor row: the policy MLP's, then the m log-stds.
    pub fn n_actor(&self) -> usize {
        self.pi.n_params() + self.n_act()
    }

    /// Length of θ = [policy MLP | ℓ | value MLP].
    pub fn n_params(&self) -> usize {
        self.n_actor() + self.vf.n_params()
    }

    /// SB3's `ActorCriticPolicy` init with `ortho_init`: orthogonal weights with gain √2 in the
    /// hidden layers (its `mlp_extractor`), 0.01 in the action head, 1 in the value head, zero
    /// biases, ℓ = `log_std_init`. Draws: the policy MLP's layers, then the value MLP's.
    pub fn init<R: Rng + ?Sized>(&self, log_std_init: f64, rng: &mut R) -> Vec<f64> {
        let mut theta = Vec::with_capacity(self.n_params());
        let mut net = |spec: &MlpSpec, head_gain: f64, theta: &mut Vec<f64>| {
            let n_layers = spec.layers.len() - 1;
            for (l, w) in spec.layers.windows(2).enumerate() {
                let gain = if l + 1 == n_layers {
                    head_gain
                } else {
                    2f64.sqrt()
                };
                theta.extend(orthogonal(w[1], w[0], gain, rng));
                theta.extend(std::iter::repeat_n(0.0, w[1]));
            }
        };
        net(&self.pi, 0.01, &mut theta);
        theta.extend(std::iter::repeat_n(log_std_init, self.n_act()));
        net(&self.vf, 1.0, &mut theta);
        theta
    }

    /// θ's parts: (policy MLP, ℓ, value MLP).
    pub fn split<'a, T>(&self, theta: &'a [T]) -> (&'a [T], &'a [T], &'a [T]) {
        let (a, v) = theta.split_at(self.n_actor());
        let (p, l) = a.split_at(self.pi.n_params());
        (p, l, v)
    }

    /// V(obs), [B].
    pub fn value<'w, T: Scalar>(
        &self,
        theta: &[T],
        obs: &[T],
        ws: &'w mut Workspace<T>,
    ) -> &'w [T] {
        let (_, _, v) = self.split(theta);
        self.vf.forward(v, obs, obs.len() / self.n_obs(), ws)
    }

    /// μ(obs), [B, m].
    pub fn mean<'w, T: Scalar>(&self, theta: &[T], obs: &[T], ws: &'w mut Workspace<T>) -> &'w [T] {
        let (p, _, _) = self.split(theta);
        self.pi.forward(p, obs, obs.len() / self.n_obs(), ws)
    }

    /// The loss on a minibatch (SB3's `PPO.train` body) and, when `grad` is given, its
    /// gradient w.r.t. θ written (overwritten) there.
    pub fn loss<T: Scalar>(
        &self,
        theta: &[T],
        mb: &Minibatch<T>,
        k: &Coefs,
        ws: &mut PpoWorkspace<T>,
        grad: Option<&mut [T]>,
    ) -> LossParts {
        let (m, b) = (self.n_act(), mb.returns.len());
        let (pi_w, log_std, vf_w) = self.split(theta);
        let bn = c::<T>(b as f64);
        let one = T::one();
        // Â: normalised per minibatch, torch's unbiased std, skipped for one sample (SB3's
        // `len(advantages) > 1`, GH issue #325)
        ws.adv.clear();
        ws.adv.extend_from_slice(mb.advantages);
        if k.normalize_advantage && b > 1 {
            let mean = ws.adv.iter().copied().sum::<T>() / bn;
            let var =
                ws.adv.iter().map(|&a| (a - mean) * (a - mean)).sum::<T>() / c(b as f64 - 1.0);
            let den = var.sqrt() + c(1e-8);
            ws.adv.iter_mut().for_each(|a| *a = (*a - mean) / den);
        }
        // log π(a|s) = Σⱼ −(aⱼ − μⱼ)²/(2σⱼ²) − ℓⱼ − ln √(2π) (torch's Normal.log_prob, summed
        // over the action as SB3's `sum_independent_dims`)
        let mu = self.pi.forward(pi_w, mb.obs, b, &mut ws.pi);
        let inv_var: Vec<T> = log_std.iter().map(|&l| (-(l + l)).exp()).collect();
        ws.log_prob.clear();
        for i in 0..b {
            let mut lp = T::zero();
            for j in 0..m {
                let d = mb.actions[i * m + j] - mu[i * m + j];
                lp = lp - d * d * inv_var[j] * c(0.5) - log_std[j] - c(LN_SQRT_2PI);
            }
            ws.log_prob.push(lp);
        }
        // the clipped surrogate
        let (lo, hi) = (c::<T>(1.0 - k.clip_range), c::<T>(1.0 + k.clip_range));
        ws.ratio.clear();
        ws.ratio.extend(
            ws.log_prob
                .iter()
                .zip(mb.old_log_probs)
                .map(|(&lp, &old)| (lp - old).exp()),
        );
        // ∂L/∂log π per row, from ∂min(Â·ρ, Â·clip(ρ))/∂ρ · ρ: torch.min sends the gradient to
        // the smaller argument, half to each on a tie; torch.clamp passes it where lo ≤ ρ ≤ hi
        let w_pg = c::<T>(k.weights[0]);
        let (mut pg, mut clipped) = (T::zero(), 0usize);
        ws.g_mu.clear();
        let mut g_lp = Vec::with_capacity(b);
        for i in 0..b {
            let (a, r) = (ws.adv[i], ws.ratio[i]);
            let rc = if r < lo {
                lo
            } else if r > hi {
                hi
            } else {
                r
            };
            let (l1, l2) = (a * r, a * rc);
            let inside = if r >= lo && r <= hi { one } else { T::zero() };
            let dmin = if l1 < l2 {
                a
            } else if l1 > l2 {
                a * inside
            } else {
                (a + a * inside) * c(0.5)
            };
            pg += if l1 < l2 { l1 } else { l2 };
            if (r - one).abs() > c(k.clip_range) {
                clipped += 1;
            }
            g_lp.push(-w_pg * dmin * r / bn);
        }
        let policy_loss = -(pg / bn);
        // the value loss against the returns, its prediction clipped around the old values when
        // clip_range_vf is set (SB3's `values_pred`)
        let v = self.vf.forward(vf_w, mb.obs, b, &mut ws.vf);
        ws.values.clear();
        ws.values.extend_from_slice(v);
        let w_vf = c::<T>(k.weights[2]);
        let mut vl = T::zero();
        ws.g_v.clear();
        for i in 0..b {
            let (v, old, ret) = (ws.values[i], mb.old_values[i], mb.returns[i]);
            let (pred, pass) = match k.clip_range_vf {
                None => (v, one),
                Some(cv) => {
                    let (cv, d) = (c::<T>(cv), v - old);
                    let dc = if d < -cv {
                        -cv
                    } else if d > cv {
                        cv
                    } else {
                        d
                    };
                    (old + dc, if d >= -cv && d <= cv { one } else { T::zero() })
                }
            };
            vl += (ret - pred) * (ret - pred);
            ws.g_v.push(w_vf * c::<T>(2.0) * (pred - ret) / bn * pass);
        }
        let value_loss = vl / bn;
        // −mean H: H = Σⱼ ½ + ln √(2π) + ℓⱼ is the same in every row
        let entropy_loss = -log_std
            .iter()
            .map(|&l| c::<T>(0.5 + LN_SQRT_2PI) + l)
            .sum::<T>();
        let parts = LossParts {
            policy_loss: policy_loss.to_f64(),
            value_loss: value_loss.to_f64(),
            entropy_loss: entropy_loss.to_f64(),
            loss: (policy_loss * w_pg + entropy_loss * c::<T>(k.weights[1]) + value_loss * w_vf)
                .to_f64(),
            clip_fraction: clipped as f64 / b as f64,
        };
        let Some(grad) = grad else {
            return parts;
        };
        let (g_pi, rest) = grad.split_at_mut(self.pi.n_params());
        let (g_ls, g_vf) = rest.split_at_mut(m);
        // ∂log π/∂μⱼ = (aⱼ − μⱼ)/σⱼ², ∂log π/∂ℓⱼ = (aⱼ − μⱼ)²/σⱼ² − 1; ∂L_ent/∂ℓⱼ = −1
        g_ls.iter_mut().for_each(|g| *g = -c::<T>(k.weights[1]));
        let mu = ws.pi.output();
        for i in 0..b {
            for j in 0..m {
                let d = mb.actions[i * m + j] - mu[i * m + j];
                ws.g_mu.push(g_lp[i] * d * inv_var[j]);
                g_ls[j] += g_lp[i] * (d * d * inv_var[j] - one);
            }
        }
        self.pi.vjp(pi_w, &mut ws.pi, &ws.g_mu, Some(g_pi), None);
        self.vf.vjp(vf_w, &mut ws.vf, &ws.g_v, Some(g_vf), None);
        parts
    }
}

/// log π(a|s) of one action under N(μ, diag e^{2ℓ}).
pub fn log_prob<T: Scalar>(mu: &[T], log_std: &[T], a: &[T]) -> T {
    mu.iter()
        .zip(log_std)
        .zip(a)
        .map(|((&mu, &l), &a)| {
            let d = a - mu;
            -(d * d * (-(l + l)).exp()) * c(0.5) - l - c(LN_SQRT_2PI)
        })
        .sum()
}

/// SB3's `RolloutBuffer.compute_returns_and_advantage`: GAE(λ) backwards over the rollout,
/// δₜ = rₜ + γ·V(sₜ₊₁)·(1 − startₜ₊₁) − V(sₜ), Aₜ = δₜ + γλ(1 − startₜ₊₁)Aₜ₊₁, with the last
/// step's successor value `last_value` masked by `last_done`; returns R = A + V. Rewards are
/// SB3's: a truncated step's already holds the bootstrap γ·V(terminal state).
#[allow(clippy::too_many_arguments)]
pub fn gae<T: Scalar>(
    rewards: &[T],
    values: &[T],
    episode_starts: &[T],
    last_value: T,
    last_done: bool,
    gamma: f64,
    lambda: f64,
    advantages: &mut Vec<T>,
    returns: &mut Vec<T>,
) {
    let n = rewards.len();
    let (gamma, gl, one) = (c::<T>(gamma), c::<T>(gamma * lambda), T::one());
    advantages.clear();
    advantages.resize(n, T::zero());
    let mut last = T::zero();
    for t in (0..n).rev() {
        let (next_non_terminal, next_value) = if t + 1 == n {
            (if last_done { T::zero() } else { one }, last_value)
        } else {
            (one - episode_starts[t + 1], values[t + 1])
        };
        let delta = rewards[t] + gamma * next_value * next_non_terminal - values[t];
        last = delta + gl * next_non_terminal * last;
        advantages[t] = last;
    }
    returns.clear();
    returns.extend(advantages.iter().zip(values).map(|(&a, &v)| a + v));
}
