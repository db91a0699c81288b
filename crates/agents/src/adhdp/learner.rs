//! The ADHDP learner: its two networks in f64 or f32, their optimisers, one episode's
//! transitions, and the per-step update of eq. 2.3 and A.12–A.15.

use super::config::{
    AdhdpConfig, Bootstrap, CriticLoss, Dtype, FailureUpdate, Init, Optimizer, TdForm,
};
use nn::{MlpSpec, Scalar, Sgd, Workspace};
use plants::Plant;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use run::ReferenceBatch;
use std::borrow::Cow;

/// A floating-point type the learner's networks run in. f64 is the reference arithmetic
/// (every chapter-2 result depends on its bits); f32 sums the clipping norm in vectorised lanes,
/// since no earlier result pins its order.
trait Real: Scalar {
    /// Adam reads subnormal moments as zero ([`nn::Adam::flush_subnormal`]): f32 only, where a
    /// saturated actor otherwise spends its steps in microcode assists.
    const FLUSH_SUBNORMAL: bool;
    fn clip(grad: &mut [Self], max_norm: f64);
    /// The values as the run files hold them: borrowed in f64, widened (exactly) from f32.
    fn widen(w: &[Self]) -> Cow<'_, [f64]>;
}

impl Real for f64 {
    const FLUSH_SUBNORMAL: bool = false;
    fn clip(grad: &mut [f64], max_norm: f64) {
        nn::clip_grad_norm(grad, max_norm);
    }
    fn widen(w: &[f64]) -> Cow<'_, [f64]> {
        Cow::Borrowed(w)
    }
}

impl Real for f32 {
    const FLUSH_SUBNORMAL: bool = true;
    fn clip(grad: &mut [f32], max_norm: f64) {
        nn::clip_grad_norm_lanes(grad, max_norm as f32);
    }
    fn widen(w: &[f32]) -> Cow<'_, [f64]> {
        Cow::Owned(w.iter().map(|&v| v as f64).collect())
    }
}

/// f64 → the network type (the identity for f64).
#[inline(always)]
fn c<T: Scalar>(v: f64) -> T {
    <T as Scalar>::from_f64(v)
}

fn to_t<T: Scalar>(dst: &mut [T], src: &[f64]) {
    for (d, &s) in dst.iter_mut().zip(src) {
        *d = c(s);
    }
}

fn to_f64<T: Scalar>(dst: &mut [f64], src: &[T]) {
    for (d, &s) in dst.iter_mut().zip(src) {
        *d = s.to_f64();
    }
}

enum Opt<T> {
    Sgd,
    Adam(nn::Adam<T>),
}

impl<T: Real> Opt<T> {
    fn new(kind: Optimizer, n_params: usize) -> Self {
        match kind {
            Optimizer::Sgd => Opt::Sgd,
            Optimizer::Adam => {
                let mut adam = nn::Adam::new(n_params, T::zero());
                adam.flush_subnormal = T::FLUSH_SUBNORMAL;
                Opt::Adam(adam)
            }
        }
    }
}

/// What one step's updates report for the log.
#[derive(Clone, Copy, Debug)]
pub struct StepLog {
    /// e_c of the first critic pass
    pub td_error: f64,
    /// the critic's loss at that pass (½e² or eq. 4.9)
    pub critic_loss: f64,
    /// ∂J/∂u at the first actor pass (its norm for several actions)
    pub actor_signal: f64,
}

/// One network with its scratch space.
struct Net<T> {
    spec: MlpSpec,
    w: Vec<T>,
    ws: Workspace<T>,
    grad: Vec<T>,
    /// bias ranges held at zero (`biases = false`)
    frozen: Vec<std::ops::Range<usize>>,
}

impl<T: Real> Net<T> {
    fn new(spec: MlpSpec, mut w: Vec<T>, biases: bool) -> Self {
        let n = spec.n_params();
        let frozen: Vec<_> = if biases {
            vec![]
        } else {
            spec.layer_ranges().into_iter().map(|l| l.bias).collect()
        };
        for r in &frozen {
            w[r.clone()].iter_mut().for_each(|v| *v = T::zero());
        }
        Net {
            spec,
            w,
            ws: Workspace::default(),
            grad: vec![T::zero(); n],
            frozen,
        }
    }
    /// One update of the trainable parameters from the gradient in `self.grad`: L2 (β·w added,
    /// PyTorch `weight_decay`), then gradient-norm clipping, then the optimiser.
    fn apply(&mut self, opt: &mut Opt<T>, lr: f64, clip: Option<f64>, l2: f64) {
        if l2 > 0.0 {
            let l2 = c::<T>(l2);
            for (g, &w) in self.grad.iter_mut().zip(&self.w) {
                *g += l2 * w;
            }
        }
        for r in &self.frozen {
            self.grad[r.clone()].iter_mut().for_each(|g| *g = T::zero());
        }
        if let Some(max_norm) = clip {
            T::clip(&mut self.grad, max_norm);
        }
        match opt {
            Opt::Sgd => Sgd { lr: c::<T>(lr) }.step(&mut self.w, &self.grad),
            Opt::Adam(adam) => {
                adam.lr = c(lr);
                adam.step(&mut self.w, &self.grad);
            }
        }
    }
    fn eval(&mut self, x: &[T], out: &mut [T]) {
        let y = self.spec.forward(&self.w, x, 1, &mut self.ws);
        out.copy_from_slice(y);
    }
    fn finite_below(&self, limit: f64) -> bool {
        self.w
            .iter()
            .all(|&v| v.is_finite() && v.to_f64().abs() <= limit)
    }
}

/// One transition of the current episode (for the reference batch).
#[derive(Default)]
pub(super) struct Episode {
    pub(super) states: Vec<f64>,
    pub(super) actions: Vec<f64>,
    pub(super) costs: Vec<f64>,
    pub(super) next_states: Vec<f64>,
    pub(super) next_actions: Vec<f64>,
    pub(super) dones: Vec<f64>,
}

impl Episode {
    pub(super) fn clear(&mut self) {
        for v in [
            &mut self.states,
            &mut self.actions,
            &mut self.costs,
            &mut self.next_states,
            &mut self.next_actions,
            &mut self.dones,
        ] {
            v.clear();
        }
    }

    /// The reference batch with TD targets y = r + γ(1 − done)·J(x′, u′; w_r) from the
    /// snapshot critic — the frozen targets of the critic match loss (eq. 2.9).
    fn reference(
        &self,
        spec: &MlpSpec,
        critic: &[f64],
        ws: &mut Workspace<f64>,
        gamma: f64,
        n: usize,
        m: usize,
    ) -> ReferenceBatch {
        let len = self.costs.len();
        let mut input = vec![0.0; len * (n + m)];
        for i in 0..len {
            input[i * (n + m)..i * (n + m) + n]
                .copy_from_slice(&self.next_states[i * n..(i + 1) * n]);
            input[i * (n + m) + n..(i + 1) * (n + m)]
                .copy_from_slice(&self.next_actions[i * m..(i + 1) * m]);
        }
        let j_next = spec.forward(critic, &input, len, ws).to_vec();
        let td_targets = (0..len)
            .map(|i| self.costs[i] + gamma * (1.0 - self.dones[i]) * j_next[i])
            .collect();
        ReferenceBatch {
            rollout: None,
            state_dim: n,
            action_dim: m,
            states: self.states.clone(),
            actions: self.actions.clone(),
            costs: self.costs.clone(),
            next_states: self.next_states.clone(),
            next_actions: self.next_actions.clone(),
            dones: self.dones.clone(),
            td_targets,
            ..Default::default()
        }
    }
}

/// The networks, optimiser states and scratch space of one ADHDP learner in precision `T`.
struct Core<'a, T> {
    a: &'a AdhdpConfig,
    n: usize,
    critic: Net<T>,
    actor: Net<T>,
    /// target critic w̄_c (eq. 4.7) when `target_tau` is set
    target: Option<Vec<T>>,
    critic_opt: Opt<T>,
    actor_opt: Opt<T>,
    /// the action the last target bootstrapped on (ũ_{t+1}, or u(t) itself)
    boot_u: Vec<f64>,
    boot_in: Vec<T>,
    critic_cycles: usize,
    actor_cycles: usize,
    /// x(t), and the critic's inputs (x(t), u) and (x(t−1), u(t−1)), in `T`
    xin: Vec<T>,
    cin: Vec<T>,
    cin_prev: Vec<T>,
    /// π(x(t)) of the actor as the step found it, and the actor's output in its passes
    pi: Vec<T>,
    uout: Vec<T>,
    j: [T; 1],
    dj_du: Vec<T>,
    grad_in: Vec<T>,
    actor_grad_out: Vec<T>,
}

/// The learner in one of its precisions (`adhdp.dtype`).
enum Cores<'a> {
    F64(Core<'a, f64>),
    F32(Core<'a, f32>),
}

/// The networks and scratch space of one ADHDP learner. Its interface is f64 whatever the
/// networks' `dtype`: states, actions, costs and weights are converted at the boundary.
pub struct Learner<'a> {
    core: Cores<'a>,
    /// scratch of the reference batches' f64 forward pass
    ref_ws: Workspace<f64>,
}

/// `$body` with `$c` bound to the learner's core, whichever its precision.
macro_rules! with_core {
    ($self:expr, $c:ident => $body:expr) => {
        match $self {
            Cores::F64($c) => $body,
            Cores::F32($c) => $body,
        }
    };
}

impl<'a, T: Real> Core<'a, T> {
    fn new(a: &'a AdhdpConfig, plant: &Plant, rng: &mut ChaCha8Rng) -> Self {
        let (n, m) = (plant.state_dim(), plant.action_dim());
        let nets = a.networks(plant);
        let (critic, actor) = (nets.critic.mlp, nets.actor.mlp);
        // drawn in f64 and rounded, so both precisions start from the same weights
        let init = |spec: &MlpSpec, rng: &mut ChaCha8Rng| match a.init {
            Init::Pytorch => spec.init_pytorch::<T, _>(rng),
            Init::Uniform => spec.init_uniform::<T, _>(rng, a.init_bound),
        };
        let wc = init(&critic, rng);
        let wa = init(&actor, rng);
        let critic = Net::new(critic, wc, a.biases);
        let actor = Net::new(actor, wa, a.biases);
        Core {
            a,
            n,
            target: a.target_tau.map(|_| critic.w.clone()),
            critic_opt: Opt::new(a.optimizer, critic.w.len()),
            actor_opt: Opt::new(a.optimizer, actor.w.len()),
            boot_u: vec![0.0; m],
            boot_in: vec![T::zero(); n + m],
            critic,
            actor,
            critic_cycles: a.critic_cycles.unwrap_or(a.epochs),
            actor_cycles: a.actor_cycles.unwrap_or(a.epochs),
            xin: vec![T::zero(); n],
            cin: vec![T::zero(); n + m],
            cin_prev: vec![T::zero(); n + m],
            pi: vec![T::zero(); m],
            uout: vec![T::zero(); m],
            j: [T::zero()],
            dj_du: vec![T::zero(); m],
            grad_in: vec![T::zero(); n + m],
            actor_grad_out: vec![T::zero(); m],
        }
    }

    fn act(&mut self, x: &[f64], u: &mut [f64]) {
        to_t(&mut self.xin, x);
        self.actor.eval(&self.xin, &mut self.uout);
        to_f64(u, &self.uout);
    }

    /// See [`Learner::update`]. Network values are `T`; the scalars of the TD error, the
    /// losses and the target are f64 (exact for f64 networks).
    #[allow(clippy::too_many_arguments)]
    fn update(
        &mut self,
        x_prev: &[f64],
        u_prev: &[f64],
        r: f64,
        x: &[f64],
        u: &mut [f64],
        failed: bool,
        lc: f64,
        la: f64,
        step: u64,
        rng: &mut ChaCha8Rng,
    ) -> StepLog {
        let a = self.a;
        let n = self.n;
        let m = u.len();
        let r = r / a.cost_divisor; // eq. 4.8: c′ = c / α_cost
        to_t(&mut self.xin, x);
        to_t(&mut self.cin_prev[..n], x_prev);
        to_t(&mut self.cin_prev[n..], u_prev);
        self.cin[..n].copy_from_slice(&self.xin);
        to_t(&mut self.cin[n..], u);
        // J(t−1) with the weights as step t−1 left them (nothing changes them in between): the
        // thesis form holds it fixed as the target.
        let j_prev_fixed = if a.form == TdForm::Thesis {
            self.critic.eval(&self.cin_prev, &mut self.j);
            self.j[0].to_f64()
        } else {
            f64::NAN
        };

        // Semi-gradient target, once per step: y = c′ + γ·J̄(x(t), ũ) (eq. 4.11), J̄ the target
        // critic when on, else the online critic held fixed; ũ the action taken (ch.2) or the
        // actor's, smoothed and clipped under TPS (eq. 4.10). Terminal: y = c′ (with penalty).
        self.boot_u.copy_from_slice(u);
        // π(x(t)) is computed here for the policy bootstrap; nothing changes the actor before
        // its first pass, which then reuses it (and the forward pass left in its workspace).
        let mut pi_fresh = false;
        if a.bootstrap == Bootstrap::Policy {
            self.actor.eval(&self.xin, &mut self.pi);
            to_f64(&mut self.boot_u, &self.pi);
            pi_fresh = true;
            if a.tps_sigma > 0.0 {
                let bound = self.actor.spec.output_scale;
                for b in self.boot_u.iter_mut() {
                    let xi: f64 = StandardNormal.sample(rng);
                    *b = (*b + a.tps_sigma * bound * xi).clamp(-bound, bound);
                }
            }
        }
        let y = if a.form == TdForm::Thesis || failed {
            r
        } else {
            self.boot_in[..n].copy_from_slice(&self.xin);
            to_t(&mut self.boot_in[n..], &self.boot_u);
            let w = self.target.as_deref().unwrap_or(&self.critic.w);
            r + a.gamma
                * self
                    .critic
                    .spec
                    .forward(w, &self.boot_in, 1, &mut self.critic.ws)[0]
                    .to_f64()
        };

        // ---- critic: eq. A.8–A.11 (thesis) or the semi-gradient form --------------------
        let (mut td_first, mut loss_first) = (f64::NAN, f64::NAN);
        for cycle in 0..self.critic_cycles {
            let (e, grad_scale) = match (a.form, failed) {
                (TdForm::Thesis, false) => {
                    self.critic.eval(&self.cin, &mut self.j);
                    let e = r + a.gamma * self.j[0].to_f64() - j_prev_fixed; // eq. 2.3
                    (e, a.gamma * e) // ∂E_c/∂w = γ e_c ∂J(t)/∂w (eq. A.9, A.11)
                }
                (TdForm::Thesis, true) => match a.failure_update {
                    FailureUpdate::None => (r - j_prev_fixed, 0.0),
                    FailureUpdate::Td => {
                        self.critic.eval(&self.cin, &mut self.j);
                        let e = r + a.gamma * self.j[0].to_f64() - j_prev_fixed;
                        (e, a.gamma * e)
                    }
                    FailureUpdate::Cost => {
                        self.critic.eval(&self.cin, &mut self.j);
                        let e = r - self.j[0].to_f64();
                        (e, -e)
                    }
                },
                (TdForm::SemiGradient, _) => {
                    self.critic.eval(&self.cin_prev, &mut self.j);
                    let e = y - self.j[0].to_f64();
                    // ∂L/∂J(t−1): −e for ½e², −clip(e, ±κ) for Huber (eq. 4.9)
                    let g = match a.critic_loss {
                        CriticLoss::Squared => -e,
                        CriticLoss::Huber => -e.clamp(-a.huber_kappa, a.huber_kappa),
                    };
                    (e, g)
                }
            };
            if cycle == 0 {
                td_first = e;
                loss_first = match a.critic_loss {
                    CriticLoss::Huber if e.abs() > a.huber_kappa => {
                        a.huber_kappa * (e.abs() - 0.5 * a.huber_kappa)
                    }
                    _ => 0.5 * e * e,
                };
            }
            if grad_scale == 0.0 || (a.critic_threshold > 0.0 && 0.5 * e * e < a.critic_threshold) {
                break;
            }
            // the last eval left the forward pass of the J we differentiate in the workspace
            self.critic.spec.vjp(
                &self.critic.w,
                &mut self.critic.ws,
                &[c::<T>(grad_scale)],
                Some(&mut self.critic.grad),
                None,
            );
            self.critic
                .apply(&mut self.critic_opt, lc, a.grad_clip, 0.0);
            if let (Some(tau), Some(wt)) = (a.target_tau, self.target.as_mut()) {
                // eq. 4.7: w̄ ← (1 − τ) w̄ + τ w after each gradient step
                let (keep, take) = (c::<T>(1.0 - tau), c::<T>(tau));
                for (t, &w) in wt.iter_mut().zip(&self.critic.w) {
                    *t = keep * *t + take * w;
                }
            }
        }

        // ---- actor: drive J(t) toward 0 through ∂J/∂u (eq. A.12–A.15) ------------------
        // frozen for the first `actor_freeze_steps`, then updated every `actor_every` steps
        let actor_on = !failed && step > a.actor_freeze_steps && step.is_multiple_of(a.actor_every);
        let mut signal = f64::NAN;
        for cycle in 0..self.actor_cycles {
            if cycle == 0 && pi_fresh {
                self.uout.copy_from_slice(&self.pi);
            } else {
                self.actor.eval(&self.xin, &mut self.uout);
            }
            to_f64(u, &self.uout);
            self.cin[n..].copy_from_slice(&self.uout);
            self.critic.eval(&self.cin, &mut self.j);
            self.critic.spec.vjp(
                &self.critic.w,
                &mut self.critic.ws,
                &[T::one()],
                None,
                Some(&mut self.grad_in),
            );
            self.dj_du.copy_from_slice(&self.grad_in[n..]);
            if cycle == 0 {
                signal = if m == 1 {
                    self.dj_du[0].to_f64()
                } else {
                    self.dj_du
                        .iter()
                        .map(|&g| g.to_f64() * g.to_f64())
                        .sum::<f64>()
                        .sqrt()
                };
            }
            let j = self.j[0].to_f64();
            let ea = 0.5 * j * j;
            if !actor_on || (a.actor_threshold > 0.0 && ea < a.actor_threshold) {
                break;
            }
            // ∂E_a/∂w_a = J · ∂J/∂u · ∂u/∂w_a
            for (g, &d) in self.actor_grad_out.iter_mut().zip(&self.dj_du) {
                *g = self.j[0] * d;
            }
            self.actor.spec.vjp(
                &self.actor.w,
                &mut self.actor.ws,
                &self.actor_grad_out,
                Some(&mut self.actor.grad),
                None,
            );
            self.actor
                .apply(&mut self.actor_opt, la, a.grad_clip, a.actor_l2);
        }
        StepLog {
            td_error: td_first,
            critic_loss: loss_first,
            actor_signal: signal,
        }
    }
}

impl<'a> Learner<'a> {
    /// Networks initialised from `rng` (critic first, then actor), in `a.dtype`.
    pub fn new(a: &'a AdhdpConfig, plant: &Plant, rng: &mut ChaCha8Rng) -> Self {
        let core = match a.dtype {
            Dtype::F64 => Cores::F64(Core::new(a, plant, rng)),
            Dtype::F32 => Cores::F32(Core::new(a, plant, rng)),
        };
        Learner {
            core,
            ref_ws: Workspace::default(),
        }
    }

    /// u = π(x), noise-free.
    pub fn act(&mut self, x: &[f64], u: &mut [f64]) {
        with_core!(&mut self.core, c => c.act(x, u))
    }

    /// The updates of one step t: the plant went from `x_prev` under `u_prev` to `x` and charged
    /// `r`; `u` holds the action at `x` on entry (the one to be applied) and π(x) after the
    /// actor's passes. `step` is the global step (actor freeze and delay); `rng` draws the
    /// target-policy smoothing noise.
    #[allow(clippy::too_many_arguments)]
    pub fn update(
        &mut self,
        x_prev: &[f64],
        u_prev: &[f64],
        r: f64,
        x: &[f64],
        u: &mut [f64],
        failed: bool,
        lc: f64,
        la: f64,
        step: u64,
        rng: &mut ChaCha8Rng,
    ) -> StepLog {
        with_core!(&mut self.core, c => c.update(x_prev, u_prev, r, x, u, failed, lc, la, step, rng))
    }

    /// The action the last update's target bootstrapped on.
    pub fn bootstrap_action(&self) -> &[f64] {
        with_core!(&self.core, c => &c.boot_u)
    }

    /// The critic's weights in f64 (a copy; widened exactly from f32 networks).
    pub fn critic_weights(&self) -> Vec<f64> {
        self.critic_f64().into_owned()
    }

    /// The actor's weights in f64 (a copy; widened exactly from f32 networks).
    pub fn actor_weights(&self) -> Vec<f64> {
        self.actor_f64().into_owned()
    }

    /// w̄_c, when a target critic is on
    pub fn target_weights(&self) -> Option<Vec<f64>> {
        with_core!(&self.core, c => c.target.as_deref().map(|w| Real::widen(w).into_owned()))
    }

    fn critic_f64(&self) -> Cow<'_, [f64]> {
        with_core!(&self.core, c => Real::widen(&c.critic.w))
    }

    pub(super) fn actor_f64(&self) -> Cow<'_, [f64]> {
        with_core!(&self.core, c => Real::widen(&c.actor.w))
    }

    /// Which of (critic, actor) has all weights finite and within `limit`.
    pub(super) fn finite_below(&self, limit: f64) -> (bool, bool) {
        with_core!(&self.core, c => (c.critic.finite_below(limit), c.actor.finite_below(limit)))
    }

    /// The episode's reference batch, its targets from the critic's weights in f64.
    pub(super) fn reference(
        &mut self,
        episode: &Episode,
        gamma: f64,
        n: usize,
        m: usize,
    ) -> ReferenceBatch {
        let w = with_core!(&self.core, c => Real::widen(&c.critic.w));
        let spec = with_core!(&self.core, c => &c.critic.spec);
        episode.reference(spec, &w, &mut self.ref_ws, gamma, n, m)
    }
}
