//! Exact Hessian–vector products of the losses a landscape draws (issue 13, part 1): the critic
//! match loss (eq. 2.9 / 4.3), the critic-value actor loss (eq. 4.4) and SB3's soft actor loss.
//!
//! Hv is Pearlmutter's R-operator (1994), forward-over-reverse: the forward pass and its
//! directional derivative along v, then the backward pass and its directional derivative, each
//! layer a handful of packed f64 matrix products over the whole batch. It is exact up to
//! rounding, with no step size. The point w is fixed while a spectrum is computed, so the pass
//! that does not depend on v (activations, their derivatives, the back-propagated gradients) is
//! taken once, in [`Tape`] and [`Back`], and each product reruns only the tangent passes.
//! Entries held at zero (a network without biases) are projected out: v is zeroed there, and
//! so is Hv. The R-operator's passes over one network are [`rop`]'s; this module composes them
//! into the three losses' Hessians.

pub mod rop;

use rop::{backward, forward, tangent_backward, tangent_forward, Back, Tape};

use crate::critic::Penalty;
use nn::MlpSpec;
use rayon::prelude::*;
use std::ops::Range;

/// A loss's Hessian at a fixed point, as an operator on R^dim.
pub trait Hessian: Sync {
    fn dim(&self) -> usize;
    /// parameter ranges held at zero, which no eigenvector moves
    fn frozen(&self) -> &[Range<usize>];
    /// H v (v's frozen entries ignored, Hv's zero there)
    fn apply(&self, v: &[f64]) -> Vec<f64>;
    /// Multiply-adds of one [`Hessian::apply`], about: a forward tangent and a backward pass
    /// over the batch, four forward passes' worth; what a request's work budget counts (0: not
    /// known, and only memory bounds the request).
    fn work(&self) -> f64 {
        0.0
    }
}

fn zero_ranges(v: &mut [f64], frozen: &[Range<usize>]) {
    for r in frozen {
        v[r.clone()].iter_mut().for_each(|x| *x = 0.0);
    }
}

/// The bias ranges of `spec` when the network has none (they are held at zero).
pub fn frozen_biases(spec: &MlpSpec, bias: bool) -> Vec<Range<usize>> {
    if bias {
        return vec![];
    }
    spec.layer_ranges().iter().map(|l| l.bias.clone()).collect()
}

/// The critic match loss of one or more critics side by side (eq. 2.9 / 4.3 with the targets
/// frozen): L = c · Σ_i (1/B) Σ_b ρ_b(Q_i(x_b)), a block-diagonal Hessian; ρ_b the sample's
/// [`Penalty`] (by default (y − t_b)²), the Gauss–Newton part weighted by its ρ″ and the
/// network's curvature by its ρ′.
pub struct MatchHessian<'a> {
    spec: &'a MlpSpec,
    ws: Vec<&'a [f64]>,
    coefficient: f64,
    /// per critic: the tape, its backward pass, each sample's ρ″
    tapes: Vec<(Tape, Back, Vec<f64>)>,
    /// where each sample's output sits in the [B, outputs] output
    at: Vec<usize>,
    frozen: Vec<Range<usize>>,
    rows: usize,
}

impl<'a> MatchHessian<'a> {
    /// At the critics `ws` on inputs [B, n_in] and targets [B], each output squared against its
    /// target; `frozen_one` the ranges of one critic held at zero.
    pub fn new(
        spec: &'a MlpSpec,
        ws: Vec<&'a [f64]>,
        inputs: &[f64],
        targets: &[f64],
        coefficient: f64,
        frozen_one: &[Range<usize>],
    ) -> Self {
        Self::with_penalty(
            spec,
            ws,
            inputs,
            targets,
            coefficient,
            frozen_one,
            &Penalty::default(),
        )
    }

    /// [`Self::new`] with each sample's output read and penalised as `penalty` says.
    pub fn with_penalty(
        spec: &'a MlpSpec,
        ws: Vec<&'a [f64]>,
        inputs: &[f64],
        targets: &[f64],
        coefficient: f64,
        frozen_one: &[Range<usize>],
        penalty: &Penalty,
    ) -> Self {
        assert_eq!(spec.n_outputs(), penalty.outputs(), "the critic's outputs");
        let b = targets.len();
        let at: Vec<usize> = (0..b).map(|i| penalty.at(i)).collect();
        let tapes = ws
            .par_iter()
            .map(|w| {
                let tape = forward(spec, w, inputs, b);
                // ∂L/∂y_b = c ρ′_b(y_b) / B at the sample's output (2c (y_b − t_b) / B squared)
                let y = tape.output(spec);
                let mut g = vec![0.0; y.len()];
                let mut curvature = Vec::with_capacity(b);
                for (i, t) in targets.iter().enumerate() {
                    let (d1, d2) = penalty.derivatives(i, y[at[i]], *t);
                    g[at[i]] = coefficient * d1 / b as f64;
                    curvature.push(d2);
                }
                let back = backward(spec, w, &tape, &g);
                (tape, back, curvature)
            })
            .collect();
        let p1 = spec.n_params();
        let frozen = (0..ws.len())
            .flat_map(|i| {
                frozen_one
                    .iter()
                    .map(move |r| r.start + i * p1..r.end + i * p1)
            })
            .collect();
        MatchHessian {
            spec,
            ws,
            coefficient,
            tapes,
            at,
            frozen,
            rows: b,
        }
    }

    /// ∂L/∂w, the critics side by side.
    pub fn gradient(&self) -> Vec<f64> {
        let mut g: Vec<f64> = self
            .tapes
            .iter()
            .flat_map(|(t, b, _)| b.gradient(self.spec, t))
            .collect();
        zero_ranges(&mut g, &self.frozen);
        g
    }
}

impl Hessian for MatchHessian<'_> {
    fn dim(&self) -> usize {
        self.spec.n_params() * self.ws.len()
    }
    fn work(&self) -> f64 {
        4.0 * (self.rows * self.dim()) as f64
    }
    fn frozen(&self) -> &[Range<usize>] {
        &self.frozen
    }
    fn apply(&self, v: &[f64]) -> Vec<f64> {
        let mut v = v.to_vec();
        zero_ranges(&mut v, &self.frozen);
        let p1 = self.spec.n_params();
        // one block per critic, in parallel; each block the same sequential code
        let blocks: Vec<Vec<f64>> = (0..self.ws.len())
            .into_par_iter()
            .map(|i| {
                let (tape, back, curvature) = &self.tapes[i];
                let vi = &v[i * p1..(i + 1) * p1];
                let t = tangent_forward(self.spec, self.ws[i], tape, Some(vi), None);
                // R{∂L/∂y_b} = c ρ″_b R{y_b} / B at the sample's output (2c R{y} / B squared)
                let b = tape.batch as f64;
                let ry = t.output(self.spec);
                let mut rg = vec![0.0; ry.len()];
                for (&at, d2) in self.at.iter().zip(curvature) {
                    rg[at] = self.coefficient * d2 * ry[at] / b;
                }
                tangent_backward(
                    self.spec,
                    self.ws[i],
                    Some(vi),
                    tape,
                    back,
                    &t,
                    &rg,
                    true,
                    false,
                )
                .0
                .expect("asked for")
            })
            .collect();
        let mut hv: Vec<f64> = blocks.concat();
        zero_ranges(&mut hv, &self.frozen);
        hv
    }
}

/// The critic's input [x_b, u_b] from `rows` rows of x and of u (`nn`'s row interleave).
pub(crate) fn joined(x: &[f64], u: &[f64], rows: usize) -> Vec<f64> {
    let mut out = Vec::with_capacity(x.len() + u.len());
    nn::squashed::concat_rows(x, u, rows, &mut out);
    out
}

/// The action columns of [B, n + m] rows.
fn action_part(g: &[f64], n: usize, m: usize) -> Vec<f64> {
    g.chunks_exact(n + m)
        .flat_map(|r| r[n..].to_vec())
        .collect()
}

/// The Hessian of the critic-value actor loss (eq. 4.4): L(w̃_a) = sign · (1/K) Σ_x
/// Q(x, π(x; w̃_a)) with the critic frozen. The tangent runs through the actor, into the
/// critic's action inputs, back out of the critic and back through the actor.
pub struct ActorValueHessian<'a> {
    loss: &'a crate::actor::ActorLoss<'a>,
    w: &'a [f64],
    actor_tape: Tape,
    actor_back: Back,
    critic_tape: Tape,
    critic_back: Back,
    frozen: Vec<Range<usize>>,
}

impl<'a> ActorValueHessian<'a> {
    pub fn new(
        loss: &'a crate::actor::ActorLoss<'a>,
        w: &'a [f64],
        frozen: Vec<Range<usize>>,
    ) -> Self {
        let (n, m) = (loss.actor.n_inputs(), loss.actor.n_outputs());
        let k = loss.states.len() / n;
        let actor_tape = forward(loss.actor, w, &loss.states, k);
        let input = joined(&loss.states, &actor_tape.output(loss.actor), k);
        let critic_tape = forward(loss.critic, loss.critic_w, &input, k);
        let critic_back = backward(
            loss.critic,
            loss.critic_w,
            &critic_tape,
            &vec![loss.sign / k as f64; k],
        );
        let gu = action_part(
            &critic_back.input_gradient(loss.critic, loss.critic_w),
            n,
            m,
        );
        let actor_back = backward(loss.actor, w, &actor_tape, &gu);
        ActorValueHessian {
            loss,
            w,
            actor_tape,
            actor_back,
            critic_tape,
            critic_back,
            frozen,
        }
    }

    pub fn gradient(&self) -> Vec<f64> {
        self.actor_back.gradient(self.loss.actor, &self.actor_tape)
    }
}

impl Hessian for ActorValueHessian<'_> {
    fn dim(&self) -> usize {
        self.w.len()
    }
    fn work(&self) -> f64 {
        4.0 * crate::grid::ParamLoss::work(self.loss)
    }
    fn frozen(&self) -> &[Range<usize>] {
        &self.frozen
    }
    fn apply(&self, v: &[f64]) -> Vec<f64> {
        let (actor, critic, wc) = (self.loss.actor, self.loss.critic, self.loss.critic_w);
        let (n, m) = (actor.n_inputs(), actor.n_outputs());
        let mut v = v.to_vec();
        zero_ranges(&mut v, &self.frozen);
        let ta = tangent_forward(actor, self.w, &self.actor_tape, Some(&v), None);
        let ru = ta.output(actor);
        let rin = joined(&vec![0.0; ru.len() / m * n], &ru, ru.len() / m);
        let tc = tangent_forward(critic, wc, &self.critic_tape, None, Some(&rin));
        // the loss is linear in Q: R{∂L/∂Q} = 0
        let zero = vec![0.0; self.critic_tape.batch];
        let (_, rgx) = tangent_backward(
            critic,
            wc,
            None,
            &self.critic_tape,
            &self.critic_back,
            &tc,
            &zero,
            false,
            true,
        );
        let rgu = action_part(&rgx.expect("asked for"), n, m);
        let (hv, _) = tangent_backward(
            actor,
            self.w,
            Some(&v),
            &self.actor_tape,
            &self.actor_back,
            &ta,
            &rgu,
            true,
            false,
        );
        let mut hv = hv.expect("asked for");
        zero_ranges(&mut hv, &self.frozen);
        hv
    }
}

/// The Hessian of SB3's soft actor loss, L = (1/K) Σ_x [α log π(a|x) − min_i Q_i(x, a)] with
/// a = tanh(μ + σε), log σ clamped, ε, the critics and α frozen ([`crate::actor::SoftActorLoss`]).
/// Per action component, with u = μ + σε and D = 1 − a² + 10⁻⁶:
/// ∂L/∂a = (α/K)·2a/D − (1/K)∂Q/∂a, ∂L/∂u = (1 − a²)∂L/∂a, ∂L/∂μ = ∂L/∂u,
/// ∂L/∂ℓ = 1[lo ≤ ℓ ≤ hi]·(σε ∂L/∂u − α/K); their R-derivatives follow by the product rule.
/// Where the critics tie, the first one's branch is taken, as in the gradient.
pub struct SoftActorHessian<'a> {
    loss: &'a crate::actor::SoftActorLoss<'a>,
    w: &'a [f64],
    tape: Tape,
    back: Back,
    critic_tapes: Vec<(Tape, Back)>,
    /// per sample and component: a, σ, the clamp's pass-through, ∂L/∂a
    a: Vec<f64>,
    sigma: Vec<f64>,
    pass: Vec<f64>,
    ga: Vec<f64>,
    frozen: Vec<Range<usize>>,
}

const TANH_EPS: f64 = 1e-6;

impl<'a> SoftActorHessian<'a> {
    pub fn new(
        loss: &'a crate::actor::SoftActorLoss<'a>,
        w: &'a [f64],
        frozen: Vec<Range<usize>>,
    ) -> Self {
        let spec = &loss.actor.net;
        let (n, m) = (loss.actor.n_obs(), loss.actor.n_act());
        let k = loss.states.len() / n;
        let kf = k as f64;
        let tape = forward(spec, w, &loss.states, k);
        let head = tape.output(spec);
        let (mut a, mut sigma, mut pass) = (vec![0.0; k * m], vec![0.0; k * m], vec![0.0; k * m]);
        for b in 0..k {
            for j in 0..m {
                let (mu, ls) = (head[b * 2 * m + j], head[b * 2 * m + m + j]);
                let (lo, hi) = (loss.actor.log_std_min, loss.actor.log_std_max);
                pass[b * m + j] = f64::from(u8::from(lo <= ls && ls <= hi));
                let s = ls.clamp(lo, hi).exp();
                sigma[b * m + j] = s;
                a[b * m + j] = (mu + s * loss.noise[b * m + j]).tanh();
            }
        }
        let input = joined(&loss.states, &a, k);
        let critic_tapes: Vec<Tape> = loss
            .critics
            .iter()
            .map(|wc| forward(loss.critic, wc, &input, k))
            .collect();
        // the minimum's branch per sample, first on ties (as the gradient)
        let qs: Vec<Vec<f64>> = critic_tapes.iter().map(|t| t.output(loss.critic)).collect();
        let pick: Vec<usize> = (0..k)
            .map(|b| {
                let mut best = 0;
                for i in 1..qs.len() {
                    let q = qs[best][b];
                    if !(q <= qs[i][b] || q.is_nan()) {
                        best = i;
                    }
                }
                best
            })
            .collect();
        let mut ga = vec![0.0; k * m];
        let critic_tapes: Vec<(Tape, Back)> = critic_tapes
            .into_iter()
            .enumerate()
            .map(|(i, t)| {
                let g: Vec<f64> = (0..k)
                    .map(|b| if pick[b] == i { -1.0 / kf } else { 0.0 })
                    .collect();
                let back = backward(loss.critic, loss.critics[i], &t, &g);
                let gx = action_part(&back.input_gradient(loss.critic, loss.critics[i]), n, m);
                for (s, v) in ga.iter_mut().zip(&gx) {
                    *s += v;
                }
                (t, back)
            })
            .collect();
        for (g, &ai) in ga.iter_mut().zip(&a) {
            *g += loss.alpha / kf * 2.0 * ai / (1.0 - ai * ai + TANH_EPS);
        }
        let g_head = Self::head_gradient(loss, &a, &sigma, &pass, &ga, m);
        let back = backward(spec, w, &tape, &g_head);
        SoftActorHessian {
            loss,
            w,
            tape,
            back,
            critic_tapes,
            a,
            sigma,
            pass,
            ga,
            frozen,
        }
    }

    /// ∂L/∂(μ, ℓ), [K, 2m], from ∂L/∂a.
    fn head_gradient(
        loss: &crate::actor::SoftActorLoss,
        a: &[f64],
        sigma: &[f64],
        pass: &[f64],
        ga: &[f64],
        m: usize,
    ) -> Vec<f64> {
        let kf = (a.len() / m) as f64;
        let mut g = vec![0.0; a.len() * 2];
        for i in 0..a.len() {
            let (b, j) = (i / m, i % m);
            let gu = (1.0 - a[i] * a[i]) * ga[i];
            g[b * 2 * m + j] = gu;
            g[b * 2 * m + m + j] = pass[i] * (sigma[i] * loss.noise[i] * gu - loss.alpha / kf);
        }
        g
    }

    pub fn gradient(&self) -> Vec<f64> {
        self.back.gradient(&self.loss.actor.net, &self.tape)
    }
}

impl Hessian for SoftActorHessian<'_> {
    fn dim(&self) -> usize {
        self.w.len()
    }
    fn work(&self) -> f64 {
        4.0 * crate::grid::ParamLoss::work(self.loss)
    }
    fn frozen(&self) -> &[Range<usize>] {
        &self.frozen
    }
    fn apply(&self, v: &[f64]) -> Vec<f64> {
        let loss = self.loss;
        let spec = &loss.actor.net;
        let (n, m) = (loss.actor.n_obs(), loss.actor.n_act());
        let kf = (self.a.len() / m) as f64;
        let mut v = v.to_vec();
        zero_ranges(&mut v, &self.frozen);
        let t = tangent_forward(spec, self.w, &self.tape, Some(&v), None);
        let rhead = t.output(spec);
        // R{a} = (1 − a²)(R{μ} + ε σ R{ℓ_clamped})
        let (mut ru, mut ra) = (vec![0.0; self.a.len()], vec![0.0; self.a.len()]);
        let mut rl = vec![0.0; self.a.len()];
        for i in 0..self.a.len() {
            let (b, j) = (i / m, i % m);
            rl[i] = self.pass[i] * rhead[b * 2 * m + m + j];
            ru[i] = rhead[b * 2 * m + j] + loss.noise[i] * self.sigma[i] * rl[i];
            ra[i] = (1.0 - self.a[i] * self.a[i]) * ru[i];
        }
        let rin = joined(&vec![0.0; ra.len() / m * n], &ra, ra.len() / m);
        // R{∂L/∂a}: through each critic (its branch's samples), and the tanh correction
        let mut rga = vec![0.0; ra.len()];
        for (i, (tape, back)) in self.critic_tapes.iter().enumerate() {
            let wc = loss.critics[i];
            let tc = tangent_forward(loss.critic, wc, tape, None, Some(&rin));
            let zero = vec![0.0; tape.batch];
            let (_, rgx) =
                tangent_backward(loss.critic, wc, None, tape, back, &tc, &zero, false, true);
            for (s, v) in rga
                .iter_mut()
                .zip(action_part(&rgx.expect("asked for"), n, m))
            {
                *s += v;
            }
        }
        let mut rg_head = vec![0.0; rhead.len()];
        for i in 0..self.a.len() {
            let (b, j) = (i / m, i % m);
            let (ai, ga) = (self.a[i], self.ga[i]);
            let d = 1.0 - ai * ai + TANH_EPS;
            // d/da [2a / D] = (2D + 4a²) / D²
            let rga_i = rga[i] + loss.alpha / kf * (2.0 * d + 4.0 * ai * ai) / (d * d) * ra[i];
            let gu = (1.0 - ai * ai) * ga;
            let rgu = (1.0 - ai * ai) * rga_i - 2.0 * ai * ra[i] * ga;
            rg_head[b * 2 * m + j] = rgu;
            // ∂L/∂ℓ = pass·(σ ε g_u − α/K): R{σ} = σ R{ℓ}
            rg_head[b * 2 * m + m + j] =
                self.pass[i] * loss.noise[i] * (self.sigma[i] * rl[i] * gu + self.sigma[i] * rgu);
        }
        let (hv, _) = tangent_backward(
            spec,
            self.w,
            Some(&v),
            &self.tape,
            &self.back,
            &t,
            &rg_head,
            true,
            false,
        );
        let mut hv = hv.expect("asked for");
        zero_ranges(&mut hv, &self.frozen);
        hv
    }
}
