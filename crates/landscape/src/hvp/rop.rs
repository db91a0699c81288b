//! Pearlmutter's R-operator (1994) on one MLP of flat parameters, forward-over-reverse: the
//! pass that does not depend on v, taken once at the fixed point ([`forward`] into a [`Tape`],
//! [`backward`] into a [`Back`]), and the tangent passes each product reruns
//! ([`tangent_forward`], [`tangent_backward`]), each layer a few packed f64 matrix products over
//! the whole batch. The losses' Hessians in the parent module compose them.

use nn::{matmul, Activation, MlpSpec};

/// σ′ and σ″ of an activation in terms of its value a = σ(z): the four activations' derivatives
/// are functions of a (ReLU: z > 0 exactly when a > 0).
fn derivs(act: Activation, a: f64) -> (f64, f64) {
    match act {
        Activation::Identity => (1.0, 0.0),
        Activation::Relu => (f64::from(u8::from(a > 0.0)), 0.0),
        Activation::Tanh => {
            let d = 1.0 - a * a;
            (d, -2.0 * a * d)
        }
        // tanh(z/2): σ′ = ½(1 − a²), σ″ = −a σ′
        Activation::Bipolar => {
            let d = 0.5 * (1.0 - a * a);
            (d, -a * d)
        }
    }
}

fn activate(act: Activation, z: f64) -> f64 {
    match act {
        Activation::Identity => z,
        Activation::Relu => z.max(0.0),
        Activation::Tanh => z.tanh(),
        Activation::Bipolar => (0.5 * z).tanh(),
    }
}

fn act_of(spec: &MlpSpec, l: usize) -> Activation {
    if l + 2 == spec.layers.len() {
        spec.output_activation
    } else {
        spec.hidden_activation
    }
}

/// The forward pass of a network at w on a batch, in f64, with what the R-operator reuses.
pub struct Tape {
    pub batch: usize,
    /// acts[0] the input, acts[l + 1] layer l's activated output, each [batch, width]
    pub acts: Vec<Vec<f64>>,
    /// σ′ and σ″ of layer l at its pre-activation, [batch, width]
    d1: Vec<Vec<f64>>,
    d2: Vec<Vec<f64>>,
}

impl Tape {
    /// y = output_scale · acts[L], [batch, n_out]
    pub fn output(&self, spec: &MlpSpec) -> Vec<f64> {
        let s = spec.output_scale;
        self.acts
            .last()
            .expect("layers")
            .iter()
            .map(|a| s * a)
            .collect()
    }
}

pub fn forward(spec: &MlpSpec, w: &[f64], x: &[f64], batch: usize) -> Tape {
    let ranges = spec.layer_ranges();
    let mut tape = Tape {
        batch,
        acts: vec![x.to_vec()],
        d1: vec![],
        d2: vec![],
    };
    for (l, r) in ranges.iter().enumerate() {
        let mut z = vec![0.0; batch * r.n_out];
        for row in z.chunks_exact_mut(r.n_out) {
            row.copy_from_slice(&w[r.bias.clone()]);
        }
        // z = b + a Wᵀ
        matmul(
            &mut z,
            true,
            &tape.acts[l],
            (batch, r.n_in),
            false,
            &w[r.weight.clone()],
            (r.n_out, r.n_in),
            true,
        );
        let act = act_of(spec, l);
        let a: Vec<f64> = z.iter().map(|&zi| activate(act, zi)).collect();
        let (d1, d2) = a.iter().map(|&ai| derivs(act, ai)).unzip();
        tape.d1.push(d1);
        tape.d2.push(d2);
        tape.acts.push(a);
    }
    tape
}

/// The backward pass from ∂L/∂y: g[l] = ∂L/∂acts[l + 1] and δ[l] = g[l] ⊙ σ′ for every layer.
pub struct Back {
    g: Vec<Vec<f64>>,
    delta: Vec<Vec<f64>>,
}

pub fn backward(spec: &MlpSpec, w: &[f64], tape: &Tape, g_y: &[f64]) -> Back {
    let ranges = spec.layer_ranges();
    let nl = ranges.len();
    let b = tape.batch;
    let s = spec.output_scale;
    let mut g = vec![vec![]; nl];
    let mut delta = vec![vec![]; nl];
    g[nl - 1] = g_y.iter().map(|v| s * v).collect();
    for l in (0..nl).rev() {
        delta[l] = g[l].iter().zip(&tape.d1[l]).map(|(a, d)| a * d).collect();
        if l > 0 {
            let r = &ranges[l];
            let mut gp = vec![0.0; b * r.n_in];
            matmul(
                &mut gp,
                false,
                &delta[l],
                (b, r.n_out),
                false,
                &w[r.weight.clone()],
                (r.n_out, r.n_in),
                false,
            );
            g[l - 1] = gp;
        }
    }
    Back { g, delta }
}

impl Back {
    /// ∂L/∂w: Σ_b δᵀ a for the weights, Σ_b δ for the biases.
    pub fn gradient(&self, spec: &MlpSpec, tape: &Tape) -> Vec<f64> {
        let mut grad = vec![0.0; spec.n_params()];
        for (l, r) in spec.layer_ranges().iter().enumerate() {
            weight_products(
                &mut grad[r.weight.clone()],
                &self.delta[l],
                &tape.acts[l],
                None,
                (tape.batch, r.n_in, r.n_out),
            );
            column_sums(&mut grad[r.bias.clone()], &self.delta[l], r.n_out);
        }
        grad
    }

    /// ∂L/∂x, [batch, n_in]
    pub fn input_gradient(&self, spec: &MlpSpec, w: &[f64]) -> Vec<f64> {
        let r = &spec.layer_ranges()[0];
        let b = self.delta[0].len() / r.n_out;
        let mut gx = vec![0.0; b * r.n_in];
        matmul(
            &mut gx,
            false,
            &self.delta[0],
            (b, r.n_out),
            false,
            &w[r.weight.clone()],
            (r.n_out, r.n_in),
            false,
        );
        gx
    }
}

/// out = dᵀ a (+ d2ᵀ a2): [n_out, n_in] from [b, n_out] and [b, n_in].
fn weight_products(
    out: &mut [f64],
    d: &[f64],
    a: &[f64],
    second: Option<(&[f64], &[f64])>,
    (b, n_in, n_out): (usize, usize, usize),
) {
    matmul(out, false, d, (b, n_out), true, a, (b, n_in), false);
    if let Some((d2, a2)) = second {
        matmul(out, true, d2, (b, n_out), true, a2, (b, n_in), false);
    }
}

/// out[o] = Σ_b d[b, o], summed in batch order.
fn column_sums(out: &mut [f64], d: &[f64], n_out: usize) {
    out.iter_mut().for_each(|x| *x = 0.0);
    for row in d.chunks_exact(n_out) {
        for (o, v) in out.iter_mut().zip(row) {
            *o += v;
        }
    }
}

/// The forward tangent along a weight direction `v` and/or an input direction `rx`:
/// rz[l] = R{z_l}, ra[l] = R{acts[l]}.
pub struct Tangent {
    rz: Vec<Vec<f64>>,
    ra: Vec<Vec<f64>>,
}

impl Tangent {
    /// R{y}, [batch, n_out]
    pub fn output(&self, spec: &MlpSpec) -> Vec<f64> {
        let s = spec.output_scale;
        self.ra
            .last()
            .expect("layers")
            .iter()
            .map(|a| s * a)
            .collect()
    }
}

pub fn tangent_forward(
    spec: &MlpSpec,
    w: &[f64],
    tape: &Tape,
    v: Option<&[f64]>,
    rx: Option<&[f64]>,
) -> Tangent {
    let ranges = spec.layer_ranges();
    let b = tape.batch;
    let mut t = Tangent {
        rz: vec![],
        ra: vec![rx.map_or_else(|| vec![0.0; b * spec.n_inputs()], <[f64]>::to_vec)],
    };
    for (l, r) in ranges.iter().enumerate() {
        // R{z} = c + a Vᵀ + R{a} Wᵀ
        let mut rz = vec![0.0; b * r.n_out];
        if let Some(v) = v {
            for row in rz.chunks_exact_mut(r.n_out) {
                row.copy_from_slice(&v[r.bias.clone()]);
            }
            matmul(
                &mut rz,
                true,
                &tape.acts[l],
                (b, r.n_in),
                false,
                &v[r.weight.clone()],
                (r.n_out, r.n_in),
                true,
            );
        }
        if l > 0 || rx.is_some() {
            matmul(
                &mut rz,
                true,
                &t.ra[l],
                (b, r.n_in),
                false,
                &w[r.weight.clone()],
                (r.n_out, r.n_in),
                true,
            );
        }
        let ra = rz.iter().zip(&tape.d1[l]).map(|(z, d)| z * d).collect();
        t.rz.push(rz);
        t.ra.push(ra);
    }
    t
}

/// The backward tangent from R{∂L/∂y}: H v for the weights (when `weights`) and R{∂L/∂x}
/// (when `input`).
#[allow(clippy::too_many_arguments)]
pub fn tangent_backward(
    spec: &MlpSpec,
    w: &[f64],
    v: Option<&[f64]>,
    tape: &Tape,
    back: &Back,
    t: &Tangent,
    rg_y: &[f64],
    weights: bool,
    input: bool,
) -> (Option<Vec<f64>>, Option<Vec<f64>>) {
    let ranges = spec.layer_ranges();
    let nl = ranges.len();
    let b = tape.batch;
    let s = spec.output_scale;
    let mut hv = weights.then(|| vec![0.0; spec.n_params()]);
    let mut rg: Vec<f64> = rg_y.iter().map(|x| s * x).collect();
    for l in (0..nl).rev() {
        let r = &ranges[l];
        // R{δ} = R{g} ⊙ σ′ + g ⊙ σ″ ⊙ R{z}
        let rdelta: Vec<f64> = (0..rg.len())
            .map(|i| rg[i] * tape.d1[l][i] + back.g[l][i] * tape.d2[l][i] * t.rz[l][i])
            .collect();
        if let Some(h) = hv.as_mut() {
            // R{∂L/∂W} = R{δ}ᵀ a + δᵀ R{a}
            weight_products(
                &mut h[r.weight.clone()],
                &rdelta,
                &tape.acts[l],
                Some((&back.delta[l], &t.ra[l])),
                (b, r.n_in, r.n_out),
            );
            column_sums(&mut h[r.bias.clone()], &rdelta, r.n_out);
        }
        if l > 0 || input {
            // R{g_prev} = R{δ} W + δ V
            let mut rp = vec![0.0; b * r.n_in];
            matmul(
                &mut rp,
                false,
                &rdelta,
                (b, r.n_out),
                false,
                &w[r.weight.clone()],
                (r.n_out, r.n_in),
                false,
            );
            if let Some(v) = v {
                matmul(
                    &mut rp,
                    true,
                    &back.delta[l],
                    (b, r.n_out),
                    false,
                    &v[r.weight.clone()],
                    (r.n_out, r.n_in),
                    false,
                );
            }
            rg = rp;
        }
    }
    (hv, input.then_some(rg))
}
