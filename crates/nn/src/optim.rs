//! Optimisers over flat parameter vectors, following PyTorch's update rules step for step.

use crate::{cst, Scalar};

/// Plain SGD: p ← p − lr·g.
#[derive(Clone, Debug)]
pub struct Sgd<T> {
    pub lr: T,
}

impl<T: Scalar> Sgd<T> {
    pub fn step(&self, params: &mut [T], grad: &[T]) {
        assert_eq!(params.len(), grad.len(), "sgd: length mismatch");
        for (p, &g) in params.iter_mut().zip(grad) {
            *p -= self.lr * g;
        }
    }
}

/// Parameters from which an Adam step is split over two cores (SAC's networks have ~70 000).
const ADAM_SPLIT: usize = 1 << 15;

/// Adam with PyTorch semantics (no weight decay, no amsgrad).
#[derive(Clone, Debug)]
pub struct Adam<T> {
    pub lr: T,
    pub beta1: T,
    pub beta2: T,
    pub eps: T,
    pub m: Vec<T>,
    pub v: Vec<T>,
    pub t: u64,
    /// Read subnormal moments as zero (off by default, as in PyTorch). A parameter whose
    /// gradient stays exactly 0 — behind a saturated tanh — keeps m at a few subnormal ulps
    /// for ever (β₁·m rounds back to m there), and every operation on a subnormal costs the
    /// CPU a microcode assist: in f32 that made a saturated actor's step several times slower.
    /// The moments decay to 0 instead; a parameter's own update is unchanged unless it is
    /// itself below ~1e-30 (step·m/ε with m < 2⁻¹²⁶ is far under its last bit).
    pub flush_subnormal: bool,
}

impl<T: Scalar> Adam<T> {
    /// PyTorch defaults betas (0.9, 0.999), eps 1e-8.
    pub fn new(n_params: usize, lr: T) -> Self {
        Adam {
            lr,
            beta1: cst(0.9),
            beta2: cst(0.999),
            eps: cst(1e-8),
            m: vec![T::zero(); n_params],
            v: vec![T::zero(); n_params],
            t: 0,
            flush_subnormal: false,
        }
    }

    /// One step: m ← β₁m + (1−β₁)g, v ← β₂v + (1−β₂)g², then
    /// p ← p − (lr/(1−β₁ᵗ))·m / (√v/√(1−β₂ᵗ) + eps), the order PyTorch evaluates it in.
    /// Once √(1−β₂ᵗ) rounds to 1 (t ≳ 17 000 in f32, 37 000 in f64) the division by it is
    /// skipped, which is exact.
    pub fn step(&mut self, params: &mut [T], grad: &[T]) {
        assert!(
            params.len() == grad.len() && params.len() == self.m.len(),
            "adam: length mismatch"
        );
        self.t += 1;
        // Bias corrections in f64, as PyTorch computes them from Python floats.
        let t = self.t as f64;
        let bias1 = 1.0 - self.beta1.to_f64().powf(t);
        let bias2 = 1.0 - self.beta2.to_f64().powf(t);
        let step_size = cst::<T>(self.lr.to_f64() / bias1);
        let bias2_sqrt = cst::<T>(bias2.sqrt());
        let c = [self.beta1, self.beta2, step_size, bias2_sqrt, self.eps];
        let flush = self.flush_subnormal;
        let (m, v) = (&mut self.m[..], &mut self.v[..]);
        // Each parameter's update is its own, so halves on two cores give the same bits. Only
        // on a pool thread (SAC's step), where the join is a deque push, and for a network
        // large enough to pay for it (SAC's, not chapter 4's).
        if params.len() >= ADAM_SPLIT && rayon::current_thread_index().is_some() {
            let h = params.len() / 2;
            let (p0, p1) = params.split_at_mut(h);
            let (g0, g1) = grad.split_at(h);
            let (m0, m1) = m.split_at_mut(h);
            let (v0, v1) = v.split_at_mut(h);
            rayon::join(
                || crate::kernels::adam_update(p0, g0, m0, v0, c, flush),
                || crate::kernels::adam_update(p1, g1, m1, v1, c, flush),
            );
        } else {
            crate::kernels::adam_update(params, grad, m, v, c, flush);
        }
    }
}
