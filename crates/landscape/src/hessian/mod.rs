//! Spectra of a loss's Hessian (issue 13, part 1), on the exact products of [`crate::hvp`]:
//! - small networks: the whole Hessian, a column per product, and its eigenvalues by nalgebra;
//! - any network: Lanczos kept semi-orthogonal by partial reorthogonalisation, for the top-k
//!   and bottom-k eigenvalues (and their Ritz vectors), stopped once every wanted eigenvalue's
//!   error bound is below a tolerance; Hutchinson's trace; the spectral density by stochastic
//!   Lanczos quadrature (Ubaru, Chen & Saad 2017; PyHessian's method).
//!
//! Everything is seeded and sequential per product, and the long dot products are summed over
//! fixed chunks in chunk order, so the thread count never changes a bit. This file holds the
//! methods, on any [`Hessian`]; [`of_run`] the Hessians of a run's losses and the `hessian`
//! request (its options, bounds and report).

use crate::hvp::{frozen_biases, ActorValueHessian, Hessian, MatchHessian, SoftActorHessian};
use crate::LandscapeError;
use rand::{Rng, SeedableRng};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::ops::Range;

mod of_run;
pub use of_run::*;

/// Entries per chunk of the basis's dot products (a chunk of each vector stays in cache).
const CHUNK: usize = 8192;

/// Σ a_i b_i in a fixed order: four interleaved partial sums, then their sum.
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut s = [0.0; 4];
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for l in 0..4 {
            s[l] += x[l] * y[l];
        }
    }
    let mut t = (s[0] + s[1]) + (s[2] + s[3]);
    for (x, y) in ra.iter().zip(rb) {
        t += x * y;
    }
    t
}

/// ⟨a, b⟩ over long vectors: chunk partial sums in parallel, added in chunk order.
fn long_dot(a: &[f64], b: &[f64]) -> f64 {
    let parts: Vec<f64> = a
        .par_chunks(CHUNK)
        .zip(b.par_chunks(CHUNK))
        .map(|(x, y)| dot(x, y))
        .collect();
    parts.iter().sum()
}

fn zero(v: &mut [f64], frozen: &[Range<usize>]) {
    for r in frozen {
        v[r.clone()].iter_mut().for_each(|x| *x = 0.0);
    }
}

fn free_count(h: &dyn Hessian) -> usize {
    h.dim() - h.frozen().iter().map(|r| r.len()).sum::<usize>()
}

/// w −= Σ_i ⟨q_i, w⟩ q_i over the rows `rows` of `basis` ([·, p] row-major): the
/// coefficients from chunk partial sums added in chunk order, the update chunk by chunk.
fn project_out(basis: &[f64], rows: &[usize], p: usize, w: &mut [f64]) {
    let parts: Vec<Vec<f64>> = w
        .par_chunks(CHUNK)
        .enumerate()
        .map(|(c, wc)| {
            rows.iter()
                .map(|&i| dot(&basis[i * p + c * CHUNK..][..wc.len()], wc))
                .collect()
        })
        .collect();
    let coef: Vec<f64> = (0..rows.len())
        .map(|r| parts.iter().map(|pc| pc[r]).sum())
        .collect();
    w.par_chunks_mut(CHUNK).enumerate().for_each(|(c, wc)| {
        for (&i, ci) in rows.iter().zip(&coef) {
            let q = &basis[i * p + c * CHUNK..][..wc.len()];
            for (x, y) in wc.iter_mut().zip(q) {
                *x -= ci * y;
            }
        }
    });
}

/// A Lanczos tridiagonalisation T = Qᵀ H Q.
struct Krylov {
    alpha: Vec<f64>,
    /// β_j couples q_j and q_{j+1}; the last one is the residual's norm after the last step
    beta: Vec<f64>,
    /// the (semi-)orthonormal basis, [steps, p] row-major
    basis: Vec<f64>,
    /// steps whose vector was orthogonalised against the whole basis
    reorthogonalised: usize,
}

impl Krylov {
    /// T's eigenvalues (descending) and components `comps` of its unit eigenvectors:
    /// `rows[r][i]` is component `comps[r]` of eigenvector i.
    fn ritz(&self, comps: &[usize]) -> (Vec<f64>, Vec<Vec<f64>>) {
        crate::linalg::tridiagonal_values(&self.alpha, &self.beta, comps)
    }
}

/// Up to `max_steps` Lanczos steps on `h` from the unit vector `q`, kept semi-orthogonal by
/// partial reorthogonalisation (Simon 1984): the recurrence ω_{j+1,k} estimates q_{j+1}ᵀq_k
/// from T alone, and only when some |ω| exceeds √ε is the new vector orthogonalised, against
/// the q_k whose |ω| exceeds ε^¾ and their neighbours (a second pass when the first removed
/// most of it: Kahan's "twice is enough"), and the next one against the same set.
/// Semi-orthogonality keeps T's eigenvalues those of H's projection to rounding, with no ghost
/// copies, at a fraction of full reorthogonalisation's memory traffic, which dominates the cost
/// when products are cheap. (The basis stays in f64: an f32 copy
/// would leave components of 10⁻⁸/√p of the vector after each reorthogonalisation, and the ω
/// estimates, reset to ε, would no longer bound the loss.) `stop(krylov)` is asked every 10
/// steps whether to end early.
fn tridiagonalise(
    h: &dyn Hessian,
    mut q: Vec<f64>,
    max_steps: usize,
    stop: &mut dyn FnMut(&Krylov) -> bool,
) -> Krylov {
    let p = h.dim();
    let frozen = h.frozen();
    let eps = f64::EPSILON;
    let mut k = Krylov {
        alpha: vec![],
        beta: vec![],
        basis: Vec::with_capacity(max_steps.min(64) * p),
        reorthogonalised: 0,
    };
    // ω_{j−1,·} and ω_{j,·} (ω_{j,j} = 1); ‖T‖ as the largest row sum so far
    let (mut om_prev, mut om): (Vec<f64>, Vec<f64>) = (vec![], vec![1.0]);
    let mut norm_t = 0.0f64;
    let mut forced = false;
    let mut rows: Vec<usize> = vec![];
    let mut q_prev: Vec<f64> = vec![];
    for j in 0..max_steps {
        let mut w = h.apply(&q);
        let mut a = long_dot(&w, &q);
        // the three-term recurrence, w = Hq_j − α_j q_j − β_{j−1} q_{j−1}
        let prev = (j > 0).then(|| (&q_prev[..], k.beta[j - 1]));
        let sub = |w: &mut [f64], a: f64, prev: Option<(&[f64], f64)>| {
            w.par_chunks_mut(CHUNK).enumerate().for_each(|(c, wc)| {
                let at = c * CHUNK;
                for (i, x) in wc.iter_mut().enumerate() {
                    *x -= a * q[at + i];
                }
                if let Some((qp, b)) = prev {
                    for (i, x) in wc.iter_mut().enumerate() {
                        *x -= b * qp[at + i];
                    }
                }
            });
        };
        sub(&mut w, a, prev);
        // local reorthogonalisation against q_j, which rounding in α_j leaves behind
        let da = long_dot(&w, &q);
        sub(&mut w, da, None);
        a += da;
        let prev_beta = prev.map_or(0.0, |(_, pb)| pb);
        k.alpha.push(a);
        k.basis.extend_from_slice(&q);
        let mut b = long_dot(&w, &w).sqrt();
        norm_t = norm_t.max(a.abs() + b + prev_beta);
        // ω_{j+1,k}: β_j ω_{j+1,k} = β_k ω_{j,k+1} + (α_k − α_j) ω_{j,k} + β_{k−1} ω_{j,k−1}
        // − β_{j−1} ω_{j−1,k}, plus the rounding each step adds, with its worst-case sign and
        // local magnitudes ε(β_k + β_j + |α_k − α_j|), not ε‖T‖ (docs/decisions.md)
        let mut om_next = vec![0.0; j + 2];
        for kk in 0..j {
            let mut t =
                k.beta[kk] * om[kk + 1] + (k.alpha[kk] - a) * om[kk] - k.beta[j - 1] * om_prev[kk];
            if kk > 0 {
                t += k.beta[kk - 1] * om[kk - 1];
            }
            om_next[kk] = (t + (eps * (k.beta[kk] + b + (k.alpha[kk] - a).abs())).copysign(t))
                / b.max(1e-300);
        }
        om_next[j] = eps * norm_t / b.max(1e-300);
        om_next[j + 1] = 1.0;
        let lost = om_next[..j].iter().any(|x| x.abs() > eps.sqrt());
        if lost && !forced {
            // against every q_k whose estimate exceeds ε^¾, widened to the runs of neighbours
            // they sit in (Simon's intervals); the next vector is done against the same set
            let near: Vec<bool> = om_next[..=j]
                .iter()
                .map(|x| x.abs() > eps.powf(0.75))
                .collect();
            rows = (0..=j)
                .filter(|&i| near[i] || near.get(i + 1) == Some(&true) || i > 0 && near[i - 1])
                .collect();
        }
        if lost || forced {
            if forced {
                rows.push(j);
            }
            let before = b;
            project_out(&k.basis, &rows, p, &mut w);
            b = long_dot(&w, &w).sqrt();
            if b < std::f64::consts::FRAC_1_SQRT_2 * before {
                project_out(&k.basis, &rows, p, &mut w);
            }
            for &i in &rows {
                om_next[i] = eps;
            }
            k.reorthogonalised += 1;
            // the vector after a reorthogonalised one inherits its neighbours' loss: do it too
            forced = !forced;
        }
        zero(&mut w, frozen);
        b = long_dot(&w, &w).sqrt();
        k.beta.push(b);
        om_prev = std::mem::replace(&mut om, om_next);
        let scale = k
            .alpha
            .iter()
            .fold(0.0f64, |s, v| s.max(v.abs()))
            .max(1e-300);
        // an invariant subspace: T holds its eigenvalues exactly
        if b <= 1e-13 * scale {
            break;
        }
        if (j + 1) % 10 == 0 && j + 1 < max_steps && stop(&k) {
            break;
        }
        q_prev = std::mem::replace(&mut q, w.iter().map(|x| x / b).collect());
    }
    k
}

/// A seeded start: uniform entries, the frozen ones zero, unit length.
fn start(h: &dyn Hessian, seed: u64) -> Vec<f64> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut q: Vec<f64> = (0..h.dim()).map(|_| rng.gen_range(-1.0..1.0)).collect();
    zero(&mut q, h.frozen());
    let n = long_dot(&q, &q).sqrt();
    q.iter_mut().for_each(|x| *x /= n);
    q
}

#[derive(Clone, Debug)]
pub struct LanczosOptions {
    /// top eigenvalues wanted
    pub top: usize,
    /// bottom eigenvalues wanted
    pub bottom: usize,
    /// Ritz vectors of the top eigenvalues wanted (≤ top)
    pub vectors: usize,
    /// at most this many steps (capped at the free parameter count)
    pub max_steps: usize,
    /// stop once every wanted eigenvalue is within tol · max|θ| of its Ritz value, by the
    /// bound min(r, r²/gap) on the residual r = ‖H y − θ y‖
    pub tol: f64,
    pub seed: u64,
}

impl LanczosOptions {
    /// The top `k` and bottom `k`, at most 10k + 100 steps, each eigenvalue to 10⁻¹⁰ of the
    /// spectral norm. (The SAC critic's top 50 sit in a dense bulk and take 480 steps.)
    pub fn new(k: usize) -> Self {
        LanczosOptions {
            top: k,
            bottom: k,
            vectors: 0,
            max_steps: 10 * k + 100,
            tol: 1e-10,
            seed: 0,
        }
    }
}

/// The extremes of a spectrum by Lanczos.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Spectrum {
    /// descending
    pub top: Vec<f64>,
    /// ascending
    pub bottom: Vec<f64>,
    /// each eigenvalue's residual bound ‖H y − θ y‖ = β_m |s_m|
    pub residual_top: Vec<f64>,
    pub residual_bottom: Vec<f64>,
    pub steps: usize,
    /// of which this many were orthogonalised against the whole basis
    pub reorthogonalised: usize,
    /// every wanted pair met the tolerance (or the Krylov space became invariant)
    pub converged: bool,
    /// unit Ritz vectors of the first `vectors` top eigenvalues, each sign-fixed so that its
    /// largest entry is positive
    #[serde(skip)]
    pub vectors: Vec<Vec<f64>>,
}

/// The wanted extremes of `h` by Lanczos ([`LanczosOptions`]). Errors when more eigenvalues are
/// asked for than `h` has free parameters.
pub fn lanczos(h: &dyn Hessian, o: &LanczosOptions) -> Result<Spectrum, LandscapeError> {
    let free = free_count(h);
    let want = o.top.max(o.bottom).max(o.vectors);
    if want > free || o.top + o.bottom == 0 && o.vectors == 0 {
        return Err(LandscapeError(format!(
            "{want} eigenvalues asked for, but the loss has {free} free parameters: ask for between 1 and {free}"
        )));
    }
    let max_steps = o.max_steps.max(want + 1).min(free);
    // each Ritz pair's residual bound β_m |s_m,i| from the last components of T's eigenvectors
    let judge = |k: &Krylov, ev: &[f64], last_row: &[f64]| -> (Vec<f64>, bool) {
        let n = ev.len();
        let last = *k.beta.last().expect("a step");
        let res: Vec<f64> = last_row.iter().map(|s| last * s.abs()).collect();
        let scale = ev.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        // an eigenvalue lies within min(r, r²/gap) of its Ritz value (Kato–Temple; the gap to
        // the nearest other Ritz value standing in for the gap of the spectrum)
        let bound = |i: usize| {
            let gap = [i.checked_sub(1), (i + 1 < n).then_some(i + 1)]
                .into_iter()
                .flatten()
                .map(|j| (ev[i] - ev[j]).abs())
                .fold(f64::INFINITY, f64::min);
            res[i].min(res[i] * res[i] / gap)
        };
        let ok = (0..o.top.min(n))
            .chain((0..o.bottom.min(n)).map(|i| n - 1 - i))
            .all(|i| bound(i) <= o.tol * scale);
        (res, ok)
    };
    let mut stop = |k: &Krylov| {
        k.alpha.len() > want && {
            let (ev, rows) = k.ritz(&[k.alpha.len() - 1]);
            judge(k, &ev, &rows[0]).1
        }
    };
    let kr = tridiagonalise(h, start(h, o.seed), max_steps, &mut stop);
    let n = kr.alpha.len();
    // every component when Ritz vectors are wanted, else the last only
    let comps: Vec<usize> = if o.vectors > 0 {
        (0..n).collect()
    } else {
        vec![n - 1]
    };
    let (ev, rows) = kr.ritz(&comps);
    let (res, ok) = judge(&kr, &ev, rows.last().expect("a component"));
    let last = *kr.beta.last().expect("a step");
    let scale = ev.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(1e-300);
    let p = h.dim();
    let vectors = (0..o.vectors.min(n))
        .map(|i| {
            let mut y = vec![0.0; p];
            for (j, row) in rows.iter().enumerate() {
                let c = row[i];
                for (yv, qv) in y.iter_mut().zip(&kr.basis[j * p..(j + 1) * p]) {
                    *yv += c * qv;
                }
            }
            let norm = long_dot(&y, &y).sqrt();
            let big = y
                .iter()
                .copied()
                .fold(0.0f64, |m, v| if v.abs() > m.abs() { v } else { m });
            let sign = if big < 0.0 { -1.0 } else { 1.0 };
            y.iter_mut().for_each(|v| *v *= sign / norm);
            y
        })
        .collect();
    Ok(Spectrum {
        top: ev.iter().take(o.top).copied().collect(),
        bottom: ev.iter().rev().take(o.bottom).copied().collect(),
        residual_top: res.iter().take(o.top).copied().collect(),
        residual_bottom: res.iter().rev().take(o.bottom).copied().collect(),
        steps: n,
        reorthogonalised: kr.reorthogonalised,
        converged: ok || last <= 1e-13 * scale,
        vectors,
    })
}

/// Free parameters up to which `--method auto` forms and decomposes the whole Hessian (the
/// chapter-2 networks are far below it). Above it Lanczos gives the extremes to rounding in a
/// fraction of the time: the chapter-4 critic's (4929) whole spectrum takes two minutes here,
/// its top and bottom 10 by Lanczos 0.04 s, the same to 10⁻¹⁴.
pub const EXACT_AUTO: usize = 2000;
/// Free parameters up to which `--method exact` forms the whole Hessian (p² f64 and an O(p³)
/// decomposition).
pub const EXACT_MAX: usize = 6000;

/// The whole Hessian on the free parameters, a column per product, symmetrised, and its
/// eigenvalues (descending) by nalgebra.
pub fn exact(h: &dyn Hessian) -> Result<Vec<f64>, LandscapeError> {
    let p = h.dim();
    let keep: Vec<usize> = (0..p)
        .filter(|i| !h.frozen().iter().any(|r| r.contains(i)))
        .collect();
    let f = keep.len();
    if f > EXACT_MAX {
        return Err(LandscapeError(format!(
            "--method exact: the whole Hessian is formed for at most {EXACT_MAX} free parameters; this loss has {f}: use --method lanczos"
        )));
    }
    let cols: Vec<Vec<f64>> = keep
        .par_iter()
        .map(|&j| {
            let mut e = vec![0.0; p];
            e[j] = 1.0;
            let c = h.apply(&e);
            keep.iter().map(|&i| c[i]).collect()
        })
        .collect();
    let m = nalgebra::DMatrix::from_fn(f, f, |i, j| 0.5 * (cols[j][i] + cols[i][j]));
    let mut ev: Vec<f64> = m.symmetric_eigenvalues().iter().copied().collect();
    ev.sort_by(|a, b| b.total_cmp(a));
    Ok(ev)
}

/// Hutchinson's estimate of tr H: the mean of zᵀHz over `samples` Rademacher vectors z (the
/// frozen entries 0), from a seeded stream.
pub fn hutchinson_trace(h: &dyn Hessian, samples: usize, seed: u64) -> f64 {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut sum = 0.0;
    for _ in 0..samples {
        let mut z: Vec<f64> = (0..h.dim())
            .map(|_| if rng.gen::<bool>() { 1.0 } else { -1.0 })
            .collect();
        zero(&mut z, h.frozen());
        sum += long_dot(&h.apply(&z), &z);
    }
    sum / samples.max(1) as f64
}

/// The spectral density by stochastic Lanczos quadrature.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Density {
    /// per start vector, the Gauss quadrature's nodes θ_i (T's eigenvalues) and weights τ_i
    /// (the squared first components of T's eigenvectors, summing to 1)
    pub nodes: Vec<Vec<f64>>,
    pub weights: Vec<Vec<f64>>,
    /// the Gaussian broadening's standard deviation: 1 % of the nodes' range
    pub sigma: f64,
    /// the density, on an even grid, integrating to 1
    pub lambda: Vec<f64>,
    pub density: Vec<f64>,
}

/// SLQ with `vectors` Rademacher starts of `steps` Lanczos steps each, the density on `bins`
/// points. For each start v, Σ_i τ_i f(θ_i) is the m-point Gauss quadrature of vᵀ f(H) v / ‖v‖²
/// (exact for polynomials of degree < 2m).
pub fn slq(h: &dyn Hessian, vectors: usize, steps: usize, seed: u64, bins: usize) -> Density {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let steps = steps.min(free_count(h)).max(1);
    let (mut nodes, mut weights) = (vec![], vec![]);
    for _ in 0..vectors {
        let mut z: Vec<f64> = (0..h.dim())
            .map(|_| if rng.gen::<bool>() { 1.0 } else { -1.0 })
            .collect();
        zero(&mut z, h.frozen());
        let n = long_dot(&z, &z).sqrt();
        z.iter_mut().for_each(|x| *x /= n);
        let kr = tridiagonalise(h, z, steps, &mut |_| false);
        let (ev, rows) = kr.ritz(&[0]);
        weights.push(rows[0].iter().map(|s| s * s).collect());
        nodes.push(ev);
    }
    let all = nodes.iter().flatten();
    let (lo, hi) = all.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
        (a.min(v), b.max(v))
    });
    let sigma = if hi > lo {
        0.01 * (hi - lo)
    } else {
        1e-3 * hi.abs().max(1e-12)
    };
    let bins = bins.max(2);
    let (a, b) = (lo - 5.0 * sigma, hi + 5.0 * sigma);
    let lambda: Vec<f64> = (0..bins)
        .map(|i| a + (b - a) * i as f64 / (bins - 1) as f64)
        .collect();
    let norm = 1.0 / (nodes.len().max(1) as f64 * sigma * (2.0 * std::f64::consts::PI).sqrt());
    let density = lambda
        .iter()
        .map(|&l| {
            let mut d = 0.0;
            for (th, tau) in nodes.iter().zip(&weights) {
                for (t, w) in th.iter().zip(tau) {
                    let u = (l - t) / sigma;
                    d += w * (-0.5 * u * u).exp();
                }
            }
            d * norm
        })
        .collect();
    Density {
        nodes,
        weights,
        sigma,
        lambda,
        density,
    }
}
