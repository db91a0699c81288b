//! Curvature of the critic match loss (issue 13, part 1, in part): exact Hessian–vector products
//! and the top of the spectrum by Lanczos.
//!
//! L(w) = c · (1/B) Σ_b (Q(x_b; w) − y_b)² (eq. 2.9 / 4.3 for one critic, its targets frozen).
//! Hv is Pearlmutter's R-operator (1994) on the network, in f64, sample by sample: a forward
//! pass and its directional derivative along v, then the backward pass and its directional
//! derivative. This is forward-over-reverse, exact up to rounding, with no step size. Entries
//! held at zero (a network without biases) are projected out: v is zeroed there, and so is Hv.
//! Lanczos runs on these products with full reorthogonalisation.

use nn::{Activation, MlpSpec};
use rand::{Rng, SeedableRng};

/// σ, σ′ and σ″ of an activation, in terms of the activated value a = σ(z) (and z for ReLU).
fn derivs(act: Activation, z: f64, a: f64) -> (f64, f64) {
    match act {
        Activation::Identity => (1.0, 0.0),
        Activation::Relu => (f64::from(u8::from(z > 0.0)), 0.0),
        Activation::Tanh => {
            let d = 1.0 - a * a;
            (d, -2.0 * a * d)
        }
        // tanh(z/2)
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

/// The match loss of one scalar critic on a fixed batch.
pub struct MatchCurvature<'a> {
    pub spec: &'a MlpSpec,
    /// inputs [B, n_in] row-major (concat(state, action))
    pub inputs: &'a [f64],
    /// frozen targets y [B]
    pub targets: &'a [f64],
    /// the loss's coefficient c
    pub coefficient: f64,
    /// parameter ranges held at zero (projected out)
    pub frozen: Vec<std::ops::Range<usize>>,
}

impl MatchCurvature<'_> {
    fn project(&self, v: &mut [f64]) {
        for r in &self.frozen {
            v[r.clone()].iter_mut().for_each(|x| *x = 0.0);
        }
    }

    /// (L(w), ∇L(w), and when `v` is given, H v).
    pub fn eval(&self, w: &[f64], v: Option<&[f64]>) -> (f64, Vec<f64>, Option<Vec<f64>>) {
        let spec = self.spec;
        assert_eq!(spec.n_outputs(), 1, "a scalar critic");
        let ranges = spec.layer_ranges();
        let nl = ranges.len();
        let n_in = spec.n_inputs();
        let b = self.targets.len();
        let v = v.map(|v| {
            let mut v = v.to_vec();
            self.project(&mut v);
            v
        });
        let (mut loss, mut grad) = (0.0, vec![0.0; w.len()]);
        let mut hv = v.as_ref().map(|_| vec![0.0; w.len()]);
        let act = |l: usize| {
            if l + 1 == nl {
                spec.output_activation
            } else {
                spec.hidden_activation
            }
        };
        let s = spec.output_scale;
        for k in 0..b {
            // forward, and its derivative along v
            let mut a: Vec<Vec<f64>> = vec![self.inputs[k * n_in..(k + 1) * n_in].to_vec()];
            let mut ra: Vec<Vec<f64>> = vec![vec![0.0; n_in]];
            let (mut zs, mut rzs) = (vec![], vec![]);
            for (l, r) in ranges.iter().enumerate() {
                let (wl, bl) = (&w[r.weight.clone()], &w[r.bias.clone()]);
                let prev = &a[l];
                let z: Vec<f64> = (0..r.n_out)
                    .map(|o| {
                        bl[o]
                            + (0..r.n_in)
                                .map(|i| wl[o * r.n_in + i] * prev[i])
                                .sum::<f64>()
                    })
                    .collect();
                let next: Vec<f64> = z.iter().map(|&zi| activate(act(l), zi)).collect();
                if let Some(v) = &v {
                    let (vl, cl) = (&v[r.weight.clone()], &v[r.bias.clone()]);
                    let rprev = &ra[l];
                    let rz: Vec<f64> = (0..r.n_out)
                        .map(|o| {
                            cl[o]
                                + (0..r.n_in)
                                    .map(|i| {
                                        vl[o * r.n_in + i] * prev[i] + wl[o * r.n_in + i] * rprev[i]
                                    })
                                    .sum::<f64>()
                        })
                        .collect();
                    let rnext = rz
                        .iter()
                        .zip(&z)
                        .zip(&next)
                        .map(|((rzi, &zi), &ai)| derivs(act(l), zi, ai).0 * rzi)
                        .collect();
                    ra.push(rnext);
                    rzs.push(rz);
                }
                zs.push(z);
                a.push(next);
            }
            let y = s * a[nl][0];
            let r = y - self.targets[k];
            loss += self.coefficient * r * r;
            // backward, and its derivative along v: ∂ℓ/∂y = 2c r / B, ∂²ℓ/∂y² = 2c / B
            let dy = 2.0 * self.coefficient * r / b as f64;
            let mut g = vec![s * dy];
            let mut rg = v
                .as_ref()
                .map(|_| vec![s * 2.0 * self.coefficient / b as f64 * s * ra[nl][0]]);
            for l in (0..nl).rev() {
                let rr = &ranges[l];
                let wl = &w[rr.weight.clone()];
                let (d1, d2): (Vec<f64>, Vec<f64>) = zs[l]
                    .iter()
                    .zip(&a[l + 1])
                    .map(|(&zi, &ai)| derivs(act(l), zi, ai))
                    .unzip();
                let delta: Vec<f64> = g.iter().zip(&d1).map(|(gi, di)| gi * di).collect();
                for o in 0..rr.n_out {
                    for i in 0..rr.n_in {
                        grad[rr.weight.start + o * rr.n_in + i] += delta[o] * a[l][i];
                    }
                    grad[rr.bias.start + o] += delta[o];
                }
                let gprev: Vec<f64> = (0..rr.n_in)
                    .map(|i| (0..rr.n_out).map(|o| wl[o * rr.n_in + i] * delta[o]).sum())
                    .collect();
                if let (Some(v), Some(rgv), Some(h)) = (&v, rg.as_mut(), hv.as_mut()) {
                    let vl = &v[rr.weight.clone()];
                    let rdelta: Vec<f64> = (0..rr.n_out)
                        .map(|o| d2[o] * rzs[l][o] * g[o] + d1[o] * rgv[o])
                        .collect();
                    for o in 0..rr.n_out {
                        for i in 0..rr.n_in {
                            h[rr.weight.start + o * rr.n_in + i] +=
                                rdelta[o] * a[l][i] + delta[o] * ra[l][i];
                        }
                        h[rr.bias.start + o] += rdelta[o];
                    }
                    *rgv = (0..rr.n_in)
                        .map(|i| {
                            (0..rr.n_out)
                                .map(|o| {
                                    vl[o * rr.n_in + i] * delta[o] + wl[o * rr.n_in + i] * rdelta[o]
                                })
                                .sum()
                        })
                        .collect();
                }
                g = gprev;
            }
        }
        self.project(&mut grad);
        if let Some(h) = hv.as_mut() {
            self.project(h);
        }
        (loss / b as f64, grad, hv)
    }

    /// H v at `w`.
    pub fn hvp(&self, w: &[f64], v: &[f64]) -> Vec<f64> {
        self.eval(w, Some(v)).2.expect("asked for")
    }
}

/// The `k` largest and `k` smallest eigenvalues of the symmetric operator `hvp` on R^p (the
/// projected-out entries `frozen` excluded), by `iters` Lanczos steps with full
/// reorthogonalisation from a seeded start. Returns (top, bottom), each ordered from the
/// extreme inwards.
pub fn lanczos(
    hvp: &dyn Fn(&[f64]) -> Vec<f64>,
    p: usize,
    frozen: &[std::ops::Range<usize>],
    k: usize,
    iters: usize,
    seed: u64,
) -> (Vec<f64>, Vec<f64>) {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let free = p - frozen.iter().map(|r| r.len()).sum::<usize>();
    let m = iters.min(free).max(1);
    let zero = |v: &mut [f64]| {
        for r in frozen {
            v[r.clone()].iter_mut().for_each(|x| *x = 0.0);
        }
    };
    let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
    let mut q: Vec<f64> = (0..p).map(|_| rng.gen_range(-1.0..1.0)).collect();
    zero(&mut q);
    let n0 = norm(&q);
    q.iter_mut().for_each(|x| *x /= n0);
    let mut basis: Vec<Vec<f64>> = vec![];
    let (mut alpha, mut beta) = (vec![], vec![]);
    for j in 0..m {
        let mut wv = hvp(&q);
        let a: f64 = wv.iter().zip(&q).map(|(x, y)| x * y).sum();
        alpha.push(a);
        for (x, y) in wv.iter_mut().zip(&q) {
            *x -= a * y;
        }
        if let (Some(prev), Some(&b)) = (basis.last(), beta.last()) {
            let prev: &Vec<f64> = prev;
            for (x, y) in wv.iter_mut().zip(prev) {
                *x -= b * y;
            }
        }
        basis.push(q.clone());
        // full reorthogonalisation, twice (classical Gram–Schmidt is lossy once)
        for _ in 0..2 {
            for u in &basis {
                let c: f64 = wv.iter().zip(u).map(|(x, y)| x * y).sum();
                for (x, y) in wv.iter_mut().zip(u) {
                    *x -= c * y;
                }
            }
        }
        zero(&mut wv);
        let b = norm(&wv);
        if j + 1 == m || b < 1e-12 * alpha.iter().fold(0.0f64, |s, v| s.max(v.abs())).max(1e-300) {
            break;
        }
        beta.push(b);
        q = wv.iter().map(|x| x / b).collect();
    }
    let n = alpha.len();
    let mut t = vec![0.0; n * n];
    for i in 0..n {
        t[i * n + i] = alpha[i];
        if i + 1 < n {
            t[i * n + i + 1] = beta[i];
            t[(i + 1) * n + i] = beta[i];
        }
    }
    let (ev, _) = crate::linalg::symmetric_eigen(&t, n);
    let top: Vec<f64> = ev.iter().take(k).copied().collect();
    let bottom: Vec<f64> = ev.iter().rev().take(k).copied().collect();
    (top, bottom)
}

/// Hutchinson's estimate of tr H: the mean of zᵀHz over `samples` Rademacher vectors z (the
/// frozen entries 0), from a seeded stream.
pub fn hutchinson_trace(
    hvp: &dyn Fn(&[f64]) -> Vec<f64>,
    p: usize,
    frozen: &[std::ops::Range<usize>],
    samples: usize,
    seed: u64,
) -> f64 {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut sum = 0.0;
    for _ in 0..samples {
        let mut z: Vec<f64> = (0..p)
            .map(|_| if rng.gen::<bool>() { 1.0 } else { -1.0 })
            .collect();
        for r in frozen {
            z[r.clone()].iter_mut().for_each(|x| *x = 0.0);
        }
        sum += hvp(&z).iter().zip(&z).map(|(a, b)| a * b).sum::<f64>();
    }
    sum / samples.max(1) as f64
}

/// The curvature of the critic match loss at one snapshot.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Curvature {
    pub top: f64,
    pub bottom: f64,
    /// λmin / λmax
    pub ratio: f64,
    /// Hutchinson's estimate
    pub trace: f64,
}

/// Lanczos steps and Hutchinson samples a snapshot gets.
pub const LANCZOS_STEPS: usize = 30;
pub const TRACE_SAMPLES: usize = 10;

/// The curvature of `run`'s critic match loss (its critics side by side: a block-diagonal
/// Hessian) at snapshot `k`, on reference batch `label`'s frozen targets.
pub fn match_curvature(
    run: &run::Run,
    label: &str,
    k: usize,
) -> Result<Curvature, crate::LandscapeError> {
    let b = run.reference(label)?;
    let (n, m) = (b.state_dim, b.action_dim);
    let mut x = Vec::with_capacity(b.len() * (n + m));
    for i in 0..b.len() {
        x.extend_from_slice(&b.states[i * n..(i + 1) * n]);
        x.extend_from_slice(&b.actions[i * m..(i + 1) * m]);
    }
    let a = run.analysis();
    let net = &a.networks.critic;
    let frozen_one: Vec<std::ops::Range<usize>> = if net.bias {
        vec![]
    } else {
        net.mlp
            .layer_ranges()
            .iter()
            .map(|l| l.bias.clone())
            .collect()
    };
    let roles = &a.critic_loss.critics;
    let p1 = net.mlp.n_params();
    let ws: Vec<&[f64]> = roles
        .iter()
        .map(|&r| {
            run.snapshots(r).map(|s| s.row(k)).ok_or_else(|| {
                crate::LandscapeError(format!("the run has no {} snapshots", r.as_str()))
            })
        })
        .collect::<Result<_, _>>()?;
    let one = MatchCurvature {
        spec: &net.mlp,
        inputs: &x,
        targets: &b.td_targets,
        coefficient: a.critic_loss.coefficient,
        frozen: frozen_one.clone(),
    };
    let hvp = |v: &[f64]| -> Vec<f64> {
        let mut out = Vec::with_capacity(v.len());
        for (i, w) in ws.iter().enumerate() {
            out.extend(one.hvp(w, &v[i * p1..(i + 1) * p1]));
        }
        out
    };
    let p = p1 * ws.len();
    let frozen: Vec<std::ops::Range<usize>> = (0..ws.len())
        .flat_map(|i| {
            frozen_one
                .iter()
                .map(move |r| r.start + i * p1..r.end + i * p1)
        })
        .collect();
    let (top, bottom) = lanczos(&hvp, p, &frozen, 1, LANCZOS_STEPS, 0);
    let (t, s) = (top[0], bottom[0]);
    Ok(Curvature {
        top: t,
        bottom: s,
        ratio: if t != 0.0 { s / t } else { f64::NAN },
        trace: hutchinson_trace(&hvp, p, &frozen, TRACE_SAMPLES, 1),
    })
}
