//! Layout, initialisation, batched forward pass and vector–Jacobian products of [`MlpSpec`].

use crate::kernels::{
    accumulate_param_grad, activate, backprop_input, bias_activate, linear_forward, param_grad1,
    BLOCK,
};
use crate::{blas, cst, Activation, LayerRange, MlpSpec, Scalar, Workspace};
use rand::distributions::{Distribution, Uniform};

/// Multiply–adds per product from which a layer's two backward products run in parallel
/// (256 × 256 at batch 64 and up: SAC's actor); below, waking a second thread costs more.
const JOIN_WORK: usize = 1 << 22;
/// The same on a pool thread, where a join is a deque push and the other core steals it if
/// idle: from here SAC's actor head (256 × 6 at batch 256) splits its pair too.
const JOIN_WORK_IN_POOL: usize = 1 << 18;

impl Activation {
    /// delta ← delta ⊙ f'(z), with f' written in terms of the activated value `a = f(z)`.
    fn backprop<T: Scalar>(self, a: &[T], delta: &mut [T]) {
        let one = T::one();
        match self {
            Activation::Tanh => delta
                .iter_mut()
                .zip(a)
                .for_each(|(d, &a)| *d *= one - a * a),
            // z ≤ 0 gets zero gradient, as PyTorch's threshold_backward does. A select with an
            // unconditional store, so it vectorises: a conditional store compiled to a branch per
            // element, mispredicted on half of them (1.5 ms of a SAC step).
            Activation::Relu => delta
                .iter_mut()
                .zip(a)
                .for_each(|(d, &a)| *d = if a <= T::zero() { T::zero() } else { *d }),
            Activation::Identity => {}
            Activation::Bipolar => {
                let half = cst::<T>(0.5);
                delta
                    .iter_mut()
                    .zip(a)
                    .for_each(|(d, &a)| *d *= half * (one - a * a))
            }
        }
    }
}

impl MlpSpec {
    pub fn n_inputs(&self) -> usize {
        self.layers[0]
    }

    pub fn n_outputs(&self) -> usize {
        self.layers[self.layers.len() - 1]
    }

    pub fn n_params(&self) -> usize {
        self.layers.windows(2).map(|w| (w[0] + 1) * w[1]).sum()
    }

    pub fn layer_ranges(&self) -> Vec<LayerRange> {
        let mut off = 0;
        self.layers
            .windows(2)
            .map(|w| {
                let (n_in, n_out) = (w[0], w[1]);
                let weight = off..off + n_in * n_out;
                let bias = weight.end..weight.end + n_out;
                off = bias.end;
                LayerRange {
                    n_in,
                    n_out,
                    weight,
                    bias,
                }
            })
            .collect()
    }

    /// PyTorch `nn.Linear` default: weight and bias ~ U(−1/√fan_in, 1/√fan_in).
    ///
    /// Draw order is the flat layout order: layer by layer, the weight row-major and then the
    /// bias, each value one f64 sample of `Uniform::new(-b, b)` cast to `T`. (PyTorch's own
    /// generator differs, so values match it in distribution only.)
    pub fn init_pytorch<T: Scalar, R: rand::Rng + ?Sized>(&self, rng: &mut R) -> Vec<T> {
        let mut p = Vec::with_capacity(self.n_params());
        for w in self.layers.windows(2) {
            let bound = 1.0 / (w[0] as f64).sqrt();
            let dist = Uniform::new(-bound, bound);
            p.extend((0..(w[0] + 1) * w[1]).map(|_| cst::<T>(dist.sample(rng))));
        }
        p
    }

    /// Every parameter ~ U(−bound, bound), drawn in flat layout order as in
    /// [`Self::init_pytorch`].
    pub fn init_uniform<T: Scalar, R: rand::Rng + ?Sized>(
        &self,
        rng: &mut R,
        bound: f64,
    ) -> Vec<T> {
        assert!(bound > 0.0, "init_uniform needs bound > 0, got {bound}");
        let dist = Uniform::new(-bound, bound);
        (0..self.n_params())
            .map(|_| cst::<T>(dist.sample(rng)))
            .collect()
    }

    fn activation(&self, layer: usize) -> Activation {
        if layer + 2 == self.layers.len() {
            self.output_activation
        } else {
            self.hidden_activation
        }
    }

    /// Batched forward: `x` is [batch, n_inputs] row-major; returns [batch, n_outputs]
    /// (a slice into `ws`). Keeps what [`Self::vjp`] needs in `ws`.
    pub fn forward<'w, T: Scalar>(
        &self,
        params: &[T],
        x: &[T],
        batch: usize,
        ws: &'w mut Workspace<T>,
    ) -> &'w [T] {
        let n_layers = self.layers.len() - 1;
        assert_eq!(params.len(), self.n_params(), "params length");
        assert_eq!(x.len(), batch * self.n_inputs(), "x length");
        let widest = self.layers.iter().copied().max().unwrap_or(0);
        ws.batch = batch;
        ws.acts.resize_with(n_layers + 1, Vec::new);
        for (a, &width) in ws.acts.iter_mut().zip(&self.layers) {
            a.resize(batch * width, T::zero());
        }
        ws.delta.resize(batch * widest, T::zero());
        ws.delta_prev.resize(batch * widest, T::zero());
        // the thin-input layer path transposes w (n_in < 8 inputs) into it
        ws.pack.resize(2 * BLOCK * widest, T::zero());
        ws.acts[0][..x.len()].copy_from_slice(x);

        let mut off = 0;
        for l in 0..n_layers {
            let (n_in, n_out) = (self.layers[l], self.layers[l + 1]);
            let (w, rest) = params[off..].split_at(n_in * n_out);
            off += (n_in + 1) * n_out;
            let (below, above) = ws.acts.split_at_mut(l + 1);
            let (input, z) = (&below[l][..batch * n_in], &mut above[0][..batch * n_out]);
            let (b, act) = (&rest[..n_out], self.activation(l));
            if !blas::use_gemm(batch, n_in, n_out) {
                linear_forward(w, b, input, n_in, batch, z, &mut ws.pack);
                activate(act, z);
            } else if blas::linear_forward(w, b, input, n_in, batch, z) {
                activate(act, z);
            } else {
                // the product left b out: it joins each row in the pass that activates it
                bias_activate(act, b, z);
            }
        }

        let n_y = batch * self.n_outputs();
        let scale = cst::<T>(self.output_scale);
        ws.out.resize(n_y, T::zero());
        for (y, &a) in ws.out.iter_mut().zip(&ws.acts[n_layers][..n_y]) {
            *y = scale * a;
        }
        &ws.out[..n_y]
    }

    /// Vector–Jacobian product of the last `forward` held in `ws` with `grad_out`
    /// ([batch, n_outputs]): writes (overwrites) ∂/∂params into `grad_params` (len n_params)
    /// and ∂/∂x into `grad_x` ([batch, n_inputs]) when given.
    pub fn vjp<T: Scalar>(
        &self,
        params: &[T],
        ws: &mut Workspace<T>,
        grad_out: &[T],
        mut grad_params: Option<&mut [T]>,
        mut grad_x: Option<&mut [T]>,
    ) {
        let n_layers = self.layers.len() - 1;
        let batch = ws.batch;
        assert_eq!(params.len(), self.n_params(), "params length");
        assert!(
            ws.acts.len() == n_layers + 1
                && ws
                    .acts
                    .iter()
                    .zip(&self.layers)
                    .all(|(a, &w)| a.len() == batch * w),
            "workspace does not hold a forward of this net"
        );
        assert_eq!(grad_out.len(), batch * self.n_outputs(), "grad_out length");
        if let Some(g) = grad_params.as_deref_mut() {
            assert_eq!(g.len(), params.len(), "grad_params length");
            // every layer's gradient is written below; a single sample's overwrites
            if batch != 1 {
                g.fill(T::zero());
            }
        }
        if let Some(g) = grad_x.as_deref() {
            assert_eq!(g.len(), batch * self.n_inputs(), "grad_x length");
        }
        let Workspace {
            acts,
            delta,
            delta_prev,
            ..
        } = ws;

        // ∂/∂z of the output layer: through the scale, then the output activation.
        let scale = cst::<T>(self.output_scale);
        let d = &mut delta[..grad_out.len()];
        for (d, &g) in d.iter_mut().zip(grad_out) {
            *d = scale * g;
        }
        self.output_activation
            .backprop(&acts[n_layers][..grad_out.len()], d);

        let mut end = params.len();
        for l in (0..n_layers).rev() {
            let (n_in, n_out) = (self.layers[l], self.layers[l + 1]);
            let w_start = end - (n_in + 1) * n_out;
            let w = &params[w_start..w_start + n_in * n_out];
            let input = &acts[l][..batch * n_in];
            let d = &delta[..batch * n_out];
            let big = blas::use_gemm(batch, n_in, n_out);
            let grads = grad_params
                .as_deref_mut()
                .map(|g| g[w_start..end].split_at_mut(n_in * n_out));
            let params_part = |grads: Option<(&mut [T], &mut [T])>| {
                if let Some((gw, gb)) = grads {
                    if big {
                        blas::accumulate_param_grad(input, d, n_in, batch, gw, gb);
                    } else if batch == 1 {
                        param_grad1(input, d, n_in, gw, gb);
                    } else {
                        accumulate_param_grad(input, d, n_in, batch, gw, gb);
                    }
                }
            };
            // into the layer below's delta, or (first layer) the input gradient if asked for
            let dst = if l > 0 {
                Some(&mut delta_prev[..])
            } else {
                grad_x.as_deref_mut()
            };
            let input_part = |dst: Option<&mut [T]>| {
                if let Some(dx) = dst {
                    if big {
                        blas::backprop_input(w, d, n_in, n_out, batch, dx);
                    } else {
                        backprop_input(w, d, n_in, n_out, batch, dx);
                    }
                }
            };
            // The two products are independent: a large pair is offered to a second core
            // (rayon runs both here when the other is busy). Each keeps its own sums, so the
            // bits do not change.
            let work = batch * n_in * n_out;
            let join = work >= JOIN_WORK
                || (work >= JOIN_WORK_IN_POOL && rayon::current_thread_index().is_some());
            if grads.is_some() && dst.is_some() && join {
                rayon::join(|| params_part(grads), || input_part(dst));
            } else {
                params_part(grads);
                input_part(dst);
            }
            end = w_start;
            if l > 0 {
                self.hidden_activation
                    .backprop(input, &mut delta_prev[..batch * n_in]);
                std::mem::swap(delta, delta_prev);
            }
        }
    }
}
