//! The on-policy policy losses of a run's analysis section over a rollout batch, and the trust
//! region around the policy that collected it.
//!
//! PPO's clipped surrogate (Schulman et al. 2017, eq. 7, as SB3's `PPO.train` and CleanRL's
//! `ppo_continuous_action.py` compute it) and A2C's policy gradient, each with the entropy
//! bonus: with r_b(w) = exp(log π(a_b|s_b; w) − log π_old(a_b|s_b)) and A_b the rollout's
//! advantages (normalised over the whole batch when the run normalised them),
//!
//!   PPO: L(w) = −(1/B) Σ_b min(A_b r_b, A_b clip(r_b, 1 − ε, 1 + ε)) − c_H (1/B) Σ_b H_b(w)
//!   A2C: L(w) = −(1/B) Σ_b A_b log π(a_b|s_b; w)                    − c_H (1/B) Σ_b H_b(w)
//!
//! The policy is SB3's and CleanRL's diagonal Gaussian with a state-independent log-std (the
//! MLP gives the mean; the m log-stds follow the MLP's parameters in the snapshot row), with
//! SB3's optional tanh squashing, or a categorical over discrete actions (the MLP gives the
//! logits). Beyond the peers, [`PolicyLoss::point`] gives at the same w the trust region's two
//! measures: the mean KL divergence KL(π_ref(·|s) ‖ π_w(·|s)) over the batch's states, in
//! closed form, from the reference snapshot's policy, and the share of samples whose ratio
//! leaves [1 − ε, 1 + ε] (SB3's `clip_fraction`). At the reference both are 0.

use crate::grid::{self, plane_point, ParamLoss};
use crate::{Landscape, LandscapeError};
use nn::{MlpSpec, Workspace};
use rayon::prelude::*;
use run::{ActorLoss, Head, Run};
use serde::{Deserialize, Serialize};

/// ½ ln 2π, torch's `math.log(math.sqrt(2 * math.pi))`.
const HALF_LN_2PI: f64 = 0.918_938_533_204_672_8;

/// How the policy's outputs make a distribution.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Dist {
    /// N(μ(s), diag σ²), σ = exp(log_std) with log_std parameters of their own; `squash`: the
    /// action is tanh of the draw (SB3's squashed Gaussian, whose entropy it estimates as −log π)
    Gaussian { squash: bool },
    /// softmax(logits(s)) over k actions
    Categorical { k: usize },
}

/// Which policy loss.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Objective {
    /// PPO's clipped surrogate with clip range ε
    Surrogate { clip: f64 },
    /// A2C's −A · log π
    Gradient,
}

/// A policy loss over a rollout batch, every input frozen but the policy's parameters.
pub struct PolicyLoss<'a> {
    pub spec: &'a MlpSpec,
    pub dist: Dist,
    /// [B, n]
    pub states: Vec<f64>,
    /// [B, m] in the Gaussian's units before squashing (for a squashed Gaussian, atanh of the
    /// recorded action, clamped as SB3's `TanhBijector.inverse`), or [B] action indices
    pub actions: Vec<f64>,
    /// for a squashed Gaussian, Σ_j ln(1 − a_j² + 10⁻⁶) per sample (SB3's correction, constant
    /// in w); empty otherwise
    pub squash_correction: Vec<f64>,
    pub old_log_probs: Vec<f64>,
    /// as the loss reads them: normalised over the batch when the run normalised them
    pub advantages: Vec<f64>,
    pub objective: Objective,
    pub ent_coef: f64,
    /// evaluate the MLP in f32, the precision the run computed in
    pub f32: bool,
    /// the reference policy: its outputs [B, outputs] and its log-std (Gaussian), for the KL
    pub reference_out: Vec<f64>,
    pub reference_log_std: Vec<f64>,
}

/// A Gaussian's state-independent spread at one point (empty for a categorical).
struct Std<'w> {
    log: &'w [f64],
    var: Vec<f64>,
    reference_var: Vec<f64>,
}

/// The policy loss and the trust region's measures at one parameter vector.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Point {
    pub loss: f64,
    /// mean KL(π_ref(·|s) ‖ π_w(·|s)) over the batch's states
    pub kl: f64,
    /// share of samples with |r − 1| > ε (NaN for A2C, which has no clip range)
    pub clip_fraction: f64,
}

/// Buffers of [`PolicyLoss`].
#[derive(Default)]
pub struct PolicyScratch {
    ws: Workspace<f64>,
    ws32: Workspace<f32>,
    w32: Vec<f32>,
    x32: Vec<f32>,
    out: Vec<f64>,
}

/// The standard deviation torch's `Tensor.std()` gives (Bessel's correction).
fn unbiased_std(v: &[f64], mean: f64) -> f64 {
    let ss: f64 = v.iter().map(|x| (x - mean) * (x - mean)).sum();
    (ss / (v.len() as f64 - 1.0)).sqrt()
}

/// SB3's advantage normalisation, over the whole batch: (A − mean) / (std + 10⁻⁸), skipped
/// for a single sample (`len(advantages) > 1`).
pub fn normalised(adv: &[f64]) -> Vec<f64> {
    if adv.len() < 2 {
        return adv.to_vec();
    }
    let mean = adv.iter().sum::<f64>() / adv.len() as f64;
    let std = unbiased_std(adv, mean);
    adv.iter().map(|a| (a - mean) / (std + 1e-8)).collect()
}

impl<'a> PolicyLoss<'a> {
    /// The policy loss of `run`'s analysis section over its rollout batch `label`, the
    /// reference policy the snapshot `r_idx`'s actor. `f64`: evaluate the MLP in f64 even for
    /// a run that computed in f32.
    pub fn of_run(
        run: &'a Run,
        label: &str,
        r_idx: usize,
        f64: bool,
    ) -> Result<Self, LandscapeError> {
        let a = run.analysis();
        let (objective, normalize, ent_coef) = match a.actor_loss {
            ActorLoss::ClippedSurrogate {
                clip_range,
                normalize_advantage,
                ent_coef,
            } => (
                Objective::Surrogate { clip: clip_range },
                normalize_advantage,
                ent_coef,
            ),
            ActorLoss::PolicyGradient {
                normalize_advantage,
                ent_coef,
            } => (Objective::Gradient, normalize_advantage, ent_coef),
            _ => {
                return Err(LandscapeError(
                    "the run's actor loss is not an on-policy one (clipped-surrogate or policy-gradient)".into(),
                ))
            }
        };
        let net = &a.networks.actor;
        let dist = match net.head {
            Head::Gaussian { squash } => Dist::Gaussian { squash },
            Head::Categorical => Dist::Categorical {
                k: net.mlp.n_outputs(),
            },
            _ => {
                return Err(LandscapeError(
                    "an on-policy loss needs a gaussian or categorical actor head".into(),
                ))
            }
        };
        let b = run.reference(label)?;
        let rollout = b.rollout.as_ref().ok_or_else(|| {
            LandscapeError(format!(
                "reference batch `{label}` is not a rollout buffer (it has no old log-probabilities and advantages); the policy loss reads one"
            ))
        })?;
        if b.is_empty() {
            return Err(LandscapeError(format!(
                "reference batch `{label}` is empty"
            )));
        }
        let f32 = a.dtype == run::Dtype::F32 && !f64;
        let (mut actions, mut squash_correction) = (b.actions.clone(), vec![]);
        if let Dist::Gaussian { squash: true } = dist {
            // TanhBijector.inverse: atanh of the action clamped to ±(1 − eps) of its dtype
            let eps = if a.dtype == run::Dtype::F32 {
                f32::EPSILON as f64
            } else {
                f64::EPSILON
            };
            squash_correction = b
                .actions
                .chunks_exact(b.action_dim)
                .map(|u| u.iter().map(|x| (1.0 - x * x + 1e-6).ln()).sum())
                .collect();
            actions = b
                .actions
                .iter()
                .map(|x| x.clamp(-1.0 + eps, 1.0 - eps).atanh())
                .collect();
        }
        if let Dist::Categorical { k } = dist {
            if let Some((i, u)) = actions
                .iter()
                .enumerate()
                .find(|(_, u)| !(**u >= 0.0 && u.fract() == 0.0 && (**u as usize) < k))
            {
                return Err(LandscapeError(format!(
                    "reference batch `{label}`: action {u} of sample {i} is not an index 0..{k} of the discrete action space"
                )));
            }
        }
        let advantages = if normalize {
            normalised(&rollout.advantages)
        } else {
            rollout.advantages.clone()
        };
        let w_ref = run.actor.row(r_idx);
        let mut loss = PolicyLoss {
            spec: &net.mlp,
            dist,
            states: b.states.clone(),
            actions,
            squash_correction,
            old_log_probs: rollout.old_log_probs.clone(),
            advantages,
            objective,
            ent_coef,
            f32,
            reference_out: vec![],
            reference_log_std: w_ref[net.mlp.n_params()..].to_vec(),
        };
        let mut s = PolicyScratch::default();
        loss.reference_out = loss.outputs(w_ref, &mut s).to_vec();
        Ok(loss)
    }

    /// The MLP's outputs (means or logits) [B, outputs] at w, in the run's precision.
    fn outputs<'s>(&self, w: &[f64], s: &'s mut PolicyScratch) -> &'s [f64] {
        let (p, k) = (self.spec.n_params(), self.len());
        if self.f32 {
            if s.x32.len() != self.states.len() {
                s.x32 = self.states.iter().map(|&v| v as f32).collect();
            }
            s.w32.clear();
            s.w32.extend(w[..p].iter().map(|&v| v as f32));
            let y = self.spec.forward(&s.w32, &s.x32, k, &mut s.ws32);
            s.out.clear();
            s.out.extend(y.iter().map(|&v| v as f64));
        } else {
            let y = self.spec.forward(&w[..p], &self.states, k, &mut s.ws);
            s.out.clear();
            s.out.extend_from_slice(y);
        }
        &s.out
    }

    /// Sample b's log π(a_b|s_b), entropy H(π(·|s_b)) and KL(π_ref(·|s_b) ‖ π(·|s_b)), from the
    /// policy's outputs `o` and the reference's `r` for that sample.
    fn sample(&self, b: usize, o: &[f64], r: &[f64], std: &Std) -> (f64, f64, f64) {
        let width = o.len();
        match self.dist {
            Dist::Gaussian { squash } => {
                let a = &self.actions[b * width..(b + 1) * width];
                let (mut lp, mut h, mut d) = (0.0, 0.0, 0.0);
                for j in 0..width {
                    // torch's Normal: −(a − μ)²/(2σ²) − ln σ − ½ ln 2π; H = ½ + ½ ln 2π + ln σ
                    let (ls, lr, var) = (std.log[j], self.reference_log_std[j], std.var[j]);
                    let z = a[j] - o[j];
                    lp += -(z * z) / (2.0 * var) - ls - HALF_LN_2PI;
                    h += 0.5 + HALF_LN_2PI + ls;
                    // KL(N(μ_r, σ_r) ‖ N(μ, σ)), which tanh (a bijection) leaves as it is
                    let dm = r[j] - o[j];
                    d += ls - lr + (std.reference_var[j] + dm * dm) / (2.0 * var) - 0.5;
                }
                if squash {
                    lp -= self.squash_correction[b];
                    // SB3: a squashed Gaussian has no closed-form entropy; −log π stands in
                    h = -lp;
                }
                (lp, h, d)
            }
            Dist::Categorical { .. } => {
                let (lse, lse_r) = (log_sum_exp(o), log_sum_exp(r));
                let (mut h, mut d) = (0.0, 0.0);
                for (oi, ri) in o.iter().zip(r) {
                    let (lq, lr) = (oi - lse, ri - lse_r);
                    h -= lq.exp() * lq;
                    d += lr.exp() * (lr - lq);
                }
                (o[self.actions[b] as usize] - lse, h, d)
            }
        }
    }

    /// A Gaussian's log-stds at w, their variances and the reference's: the same for every
    /// sample, so taken once a point.
    fn std<'w>(&self, w: &'w [f64]) -> Std<'w> {
        let log = &w[self.spec.n_params()..];
        let var = |l: &[f64]| l.iter().map(|l| (2.0 * l).exp()).collect();
        Std {
            log,
            var: var(log),
            reference_var: var(&self.reference_log_std),
        }
    }

    /// log π(a_b|s_b; w) of every sample.
    pub fn log_probs(&self, w: &[f64]) -> Vec<f64> {
        let mut s = PolicyScratch::default();
        let width = self.spec.n_outputs();
        let std = self.std(w);
        let out = self.outputs(w, &mut s).to_vec();
        (0..self.len())
            .map(|b| {
                let o = &out[b * width..(b + 1) * width];
                let r = &self.reference_out[b * width..(b + 1) * width];
                self.sample(b, o, r, &std).0
            })
            .collect()
    }

    /// The loss, the mean KL from the reference policy and the clip fraction at w.
    pub fn point(&self, w: &[f64], s: &mut PolicyScratch) -> Point {
        let k = self.len();
        let std = self.std(w);
        let out = self.outputs(w, s);
        let width = self.spec.n_outputs();
        let (mut policy, mut entropy, mut kl, mut clipped) = (0.0, 0.0, 0.0, 0usize);
        for b in 0..k {
            let o = &out[b * width..(b + 1) * width];
            let r = &self.reference_out[b * width..(b + 1) * width];
            let (lp, h, d) = self.sample(b, o, r, &std);
            let adv = self.advantages[b];
            policy += match self.objective {
                Objective::Surrogate { clip } => {
                    let ratio = (lp - self.old_log_probs[b]).exp();
                    if (ratio - 1.0).abs() > clip {
                        clipped += 1;
                    }
                    (adv * ratio).min(adv * ratio.clamp(1.0 - clip, 1.0 + clip))
                }
                Objective::Gradient => adv * lp,
            };
            entropy += h;
            kl += d;
        }
        let n = k as f64;
        Point {
            // policy_loss + ent_coef · entropy_loss, entropy_loss = −mean H (SB3's)
            loss: -(policy / n) + self.ent_coef * -(entropy / n),
            kl: kl / n,
            clip_fraction: match self.objective {
                Objective::Surrogate { .. } => clipped as f64 / n,
                Objective::Gradient => f64::NAN,
            },
        }
    }
}

impl PolicyLoss<'_> {
    /// ∂L/∂w at w (the MLP's parameters, then the log-stds), in f64: each sample's derivative
    /// in its outputs and log-std by the chain rule through log π and H, then back through the
    /// MLP by its vector–Jacobian product. The surrogate's min and clip are differentiated as
    /// autograd does (a binding clip passes nothing; ties pass the whole A·r).
    pub fn gradient(&self, w: &[f64]) -> Vec<f64> {
        let (k, p, width) = (self.len(), self.spec.n_params(), self.spec.n_outputs());
        let mut ws = Workspace::default();
        let out = self
            .spec
            .forward(&w[..p], &self.states, k, &mut ws)
            .to_vec();
        let log_std = &w[p..];
        let n = k as f64;
        let (mut g_out, mut g_ls) = (vec![0.0; out.len()], vec![0.0; log_std.len()]);
        for b in 0..k {
            let o = &out[b * width..(b + 1) * width];
            let g = &mut g_out[b * width..(b + 1) * width];
            let adv = self.advantages[b];
            // ∂f/∂log π of the sample's policy term f
            let df = |lp: f64| match self.objective {
                Objective::Surrogate { clip } => {
                    let ratio = (lp - self.old_log_probs[b]).exp();
                    if adv * ratio.clamp(1.0 - clip, 1.0 + clip) < adv * ratio {
                        0.0
                    } else {
                        adv * ratio
                    }
                }
                Objective::Gradient => adv,
            };
            match self.dist {
                Dist::Gaussian { squash } => {
                    let a = &self.actions[b * width..(b + 1) * width];
                    let mut lp = 0.0;
                    for j in 0..width {
                        let var = (2.0 * log_std[j]).exp();
                        let z = a[j] - o[j];
                        lp += -(z * z) / (2.0 * var) - log_std[j] - HALF_LN_2PI;
                    }
                    if squash {
                        lp -= self.squash_correction[b];
                    }
                    // L's share: −(f(lp) + c_H H)/B; H = Σ (½ + ½ ln 2π + ln σ), or −lp squashed
                    let dlp = -(df(lp) - if squash { self.ent_coef } else { 0.0 }) / n;
                    for j in 0..width {
                        let var = (2.0 * log_std[j]).exp();
                        let z = a[j] - o[j];
                        g[j] = dlp * z / var;
                        g_ls[j] += dlp * (z * z / var - 1.0);
                        if !squash {
                            g_ls[j] -= self.ent_coef / n;
                        }
                    }
                }
                Dist::Categorical { .. } => {
                    let lse = log_sum_exp(o);
                    let act = self.actions[b] as usize;
                    let lp = o[act] - lse;
                    let h: f64 = o.iter().map(|oi| -(oi - lse).exp() * (oi - lse)).sum();
                    let f1 = df(lp);
                    for (i, (gi, oi)) in g.iter_mut().zip(o).enumerate() {
                        let (lq, q) = (oi - lse, (oi - lse).exp());
                        let dlp = if i == act { 1.0 } else { 0.0 } - q;
                        let dh = -q * (lq + h);
                        *gi = -(f1 * dlp + self.ent_coef * dh) / n;
                    }
                }
            }
        }
        let mut grad = vec![0.0; w.len()];
        self.spec
            .vjp(&w[..p], &mut ws, &g_out, Some(&mut grad[..p]), None);
        grad[p..].copy_from_slice(&g_ls);
        grad
    }
}

/// The policy loss's Hessian at w, as central differences of its exact gradient along v:
/// Hv ≈ (∇L(w + hv) − ∇L(w − hv)) / 2h with h·‖v‖_∞ = 10⁻⁵·max(1, ‖w‖_∞). The surrogate is
/// piecewise smooth (its clip), so an exact second-order pass would be exact only within a
/// piece; a difference is as good there, and across a kink (a sample's ratio within h of
/// 1 ± ε) it shows the kink. Evaluated in f64.
pub struct PolicyHessian<'a> {
    pub loss: &'a PolicyLoss<'a>,
    pub w: &'a [f64],
    pub frozen: Vec<std::ops::Range<usize>>,
}

impl crate::hvp::Hessian for PolicyHessian<'_> {
    fn dim(&self) -> usize {
        self.w.len()
    }
    fn frozen(&self) -> &[std::ops::Range<usize>] {
        &self.frozen
    }
    fn work(&self) -> f64 {
        // two gradients, each a forward and a backward pass
        4.0 * (self.loss.len() * self.loss.spec.n_params()) as f64
    }
    fn apply(&self, v: &[f64]) -> Vec<f64> {
        let mut v = v.to_vec();
        for r in &self.frozen {
            v[r.clone()].iter_mut().for_each(|x| *x = 0.0);
        }
        let vmax = v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        if vmax == 0.0 {
            return vec![0.0; v.len()];
        }
        let wmax = self.w.iter().fold(1.0f64, |m, x| m.max(x.abs()));
        let h = 1e-5 * wmax / vmax;
        let at = |s: f64| -> Vec<f64> { self.w.iter().zip(&v).map(|(a, b)| a + s * b).collect() };
        let (gp, gm) = (self.loss.gradient(&at(h)), self.loss.gradient(&at(-h)));
        let mut hv: Vec<f64> = gp
            .iter()
            .zip(&gm)
            .map(|(a, b)| (a - b) / (2.0 * h))
            .collect();
        for r in &self.frozen {
            hv[r.clone()].iter_mut().for_each(|x| *x = 0.0);
        }
        hv
    }
}

fn log_sum_exp(x: &[f64]) -> f64 {
    let m = x.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    m + x.iter().map(|v| (v - m).exp()).sum::<f64>().ln()
}

impl ParamLoss for PolicyLoss<'_> {
    type Scratch = PolicyScratch;

    fn work(&self) -> f64 {
        (self.len() * self.spec.n_params()) as f64
    }

    fn eval(&self, w: &[f64], s: &mut PolicyScratch) -> f64 {
        self.point(w, s).loss
    }

    fn len(&self) -> usize {
        self.old_log_probs.len()
    }
}

/// PPO's trust region on the policy's plane: at every grid point [i][j] (as `loss`), the mean
/// KL divergence KL(π_ref(·|s) ‖ π_w(·|s)) over the rollout's states from the reference
/// snapshot's policy, and the share of the rollout's samples whose probability ratio leaves
/// [1 − clip_range, 1 + clip_range]; null where not finite.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrustRegion {
    pub kl: Vec<Vec<Option<f64>>>,
    /// absent for A2C, which has no clip range
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub clip_fraction: Option<Vec<Vec<Option<f64>>>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub clip_range: Option<f64>,
    /// the KL at each snapshot's projection on the plane, in recording order
    pub kl_at_trajectory: Vec<Option<f64>>,
}

/// The trust region over `l`'s grid and at its trajectory's projections: each point's policy
/// evaluated once more for the KL and the clip fraction (in parallel over rows, each the same
/// sequential code: the same bits on any thread count).
pub(crate) fn trust_region(l: &Landscape, pl: &PolicyLoss, clip_range: Option<f64>) -> TrustRegion {
    let (center, delta, eta) = (&l.center, &l.delta, &l.eta);
    let beta = &l.json.beta;
    let points = grid::eval_plane(
        center,
        delta,
        &l.json.alpha,
        Default::default,
        |line, w, s| {
            beta.iter()
                .map(|&b| {
                    grid::line_point(line, eta, b, w);
                    pl.point(w, s)
                })
                .collect()
        },
    );
    let finite = |v: f64| v.is_finite().then_some(v);
    let nb = beta.len();
    let rows = |f: &dyn Fn(&Point) -> f64| -> Vec<Vec<Option<f64>>> {
        points
            .chunks(nb)
            .map(|r| r.iter().map(|p| finite(f(p))).collect())
            .collect()
    };
    let kl_at_trajectory = l
        .json
        .trajectory
        .par_iter()
        .map_init(
            || (PolicyScratch::default(), vec![0.0; center.len()]),
            |(s, w), &[a, b]| {
                plane_point(center, delta, eta, a, b, w);
                finite(pl.point(w, s).kl)
            },
        )
        .collect();
    TrustRegion {
        kl: rows(&|p| p.kl),
        clip_fraction: clip_range.map(|_| rows(&|p| p.clip_fraction)),
        clip_range,
        kl_at_trajectory,
    }
}
