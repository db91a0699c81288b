//! The two directions (δ, η) spanning a landscape plane (eq. 2.1 / 2.8), and projection of
//! snapshots onto it.

use crate::linalg::{dot, norm, solve, symmetric_eigen, tridiagonal_eigen};
use nn::MlpSpec;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;
use run::Matrix;
use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DirectionKind {
    /// first two principal components of the snapshot trajectory (eq. 2.4–2.7)
    Pca,
    /// Gaussian pair, Gram–Schmidt orthonormalised (thesis §2.4.4)
    Random,
    /// filter-normalised random pair (Li et al. 2018), not orthogonalised
    Filter,
    /// the unit eigenvectors of the loss's two largest Hessian eigenvalues at the reference
    /// (issue 13): the plane of steepest curvature
    Hessian,
}

impl DirectionKind {
    pub const NAMES: [&'static str; 4] = ["pca", "random", "filter", "hessian"];

    pub fn as_str(self) -> &'static str {
        match self {
            DirectionKind::Pca => "pca",
            DirectionKind::Random => "random",
            DirectionKind::Filter => "filter",
            DirectionKind::Hessian => "hessian",
        }
    }

    /// The kind `name` names (one of [`DirectionKind::NAMES`]).
    pub fn parse(name: &str) -> Option<Self> {
        [
            DirectionKind::Pca,
            DirectionKind::Random,
            DirectionKind::Filter,
            DirectionKind::Hessian,
        ]
        .into_iter()
        .find(|k| k.as_str() == name)
    }
}

#[derive(Clone, Debug)]
pub struct Directions {
    pub kind: DirectionKind,
    pub delta: Vec<f64>,
    pub eta: Vec<f64>,
    /// PCA: explained-variance ratios of PC1, PC2 (empty otherwise)
    pub explained_variance: Vec<f64>,
    /// cos∠(δ, η) (0 for the orthonormal kinds)
    pub cosine: f64,
    /// Hessian: the eigenvalues of δ and η (empty otherwise)
    pub eigenvalues: Vec<f64>,
}

/// Multiply–adds of the snapshots' Gram matrix from which [`pca`] treats a run as large: the
/// Gram matrix as a packed matrix product, its eigenvectors by tridiagonal QR instead of
/// Jacobi. No thesis experiment is large (their results keep their bits); a shape always takes
/// the same path, so it always rounds the same way.
pub const GRAM_GEMM: usize = 1 << 29;

/// PCA of the snapshot rows (eq. 2.4–2.7): centre with the mean, eigenvectors of
/// C = XᵀX/(N−1). Solved on the smaller of XᵀX and XXᵀ (the Gram trick when N < P); the
/// eigenvalue ratios are the same. Each direction's sign is chosen so the trajectory runs from
/// negative to positive coordinates (first snapshot's coordinate ≤ last's).
pub fn pca(snaps: &Matrix) -> Result<Directions, String> {
    let (n, p) = (snaps.rows, snaps.cols);
    if n < 3 {
        return Err(format!("PCA needs at least 3 snapshots; this run has {n} (train longer or use --directions random)"));
    }
    // centred in parallel over fixed column blocks and rows: each mean is still summed over
    // the snapshots in order, so the bits do not depend on the thread count
    let mut mean = vec![0.0; p];
    mean.par_chunks_mut(4096)
        .enumerate()
        .for_each(|(b, block)| {
            let j0 = b * 4096;
            for i in 0..n {
                let r = &snaps.row(i)[j0..j0 + block.len()];
                block.iter_mut().zip(r).for_each(|(m, v)| *m += v);
            }
            block.iter_mut().for_each(|m| *m /= n as f64);
        });
    let mut x = vec![0.0; n * p];
    x.par_chunks_mut(p).enumerate().for_each(|(i, xi)| {
        for ((x, v), m) in xi.iter_mut().zip(snaps.row(i)).zip(&mean) {
            *x = v - m;
        }
    });
    let row = |i: usize| &x[i * p..(i + 1) * p];
    let (values, dirs): (Vec<f64>, [Vec<f64>; 2]) = if p <= n {
        let mut c = vec![0.0; p * p];
        for i in 0..n {
            let r = row(i);
            for a in 0..p {
                for b in a..p {
                    c[a * p + b] += r[a] * r[b];
                }
            }
        }
        for a in 0..p {
            for b in 0..a {
                c[a * p + b] = c[b * p + a];
            }
        }
        let (vals, vecs) = symmetric_eigen(&c, p);
        let col = |k: usize| (0..p).map(|a| vecs[a * p + k]).collect::<Vec<f64>>();
        (vals, [col(0), col(1.min(p - 1))])
    } else {
        // XXᵀ: dot by dot and Jacobi while small (the results of every thesis experiment are
        // pinned to these bits); from GRAM_GEMM multiply–adds on, the packed matrix kernels and
        // tridiagonal QR (201 SAC-sized snapshots of 134 658 parameters: 3.3 s dot by dot, 0.14
        // s so; Jacobi 0.25 s on the 201 × 201 matrix)
        let large = n * n * p >= GRAM_GEMM;
        let g = if large {
            nn::gram(&x, n, p)
        } else {
            let mut g = vec![0.0; n * n];
            for i in 0..n {
                for j in i..n {
                    let d = dot(row(i), row(j));
                    g[i * n + j] = d;
                    g[j * n + i] = d;
                }
            }
            g
        };
        let (vals, vecs) = if large {
            tridiagonal_eigen(&g, n)
        } else {
            symmetric_eigen(&g, n)
        };
        // v_k = Xᵀ u_k / ‖Xᵀ u_k‖, both in one pass over X, in parallel over fixed column
        // blocks: each v_k[j] is still summed over the snapshots in order
        let mut v = [vec![0.0; p], vec![0.0; p]];
        let [v0, v1] = &mut v;
        v0.par_chunks_mut(4096)
            .zip(v1.par_chunks_mut(4096))
            .enumerate()
            .for_each(|(b, (b0, b1))| {
                for i in 0..n {
                    let (u0, u1) = (vecs[i * n], vecs[i * n + 1]);
                    let xs = &row(i)[b * 4096..b * 4096 + b0.len()];
                    for ((a0, a1), xj) in b0.iter_mut().zip(b1.iter_mut()).zip(xs) {
                        *a0 += u0 * xj;
                        *a1 += u1 * xj;
                    }
                }
            });
        for vk in &mut v {
            let nv = norm(vk);
            vk.iter_mut().for_each(|a| *a /= nv.max(f64::MIN_POSITIVE));
        }
        (vals, v)
    };
    let total: f64 = values.iter().map(|v| v.max(0.0)).sum();
    if total.is_nan() || total <= 0.0 {
        return Err("the snapshots do not move (zero variance); PCA directions are undefined — use --directions random".into());
    }
    let [mut delta, mut eta] = dirs;
    for d in [&mut delta, &mut eta] {
        let first = dot(row(0), d);
        let last = dot(row(n - 1), d);
        if first > last {
            d.iter_mut().for_each(|a| *a = -*a);
        }
    }
    Ok(Directions {
        kind: DirectionKind::Pca,
        explained_variance: vec![
            values[0].max(0.0) / total,
            values.get(1).copied().unwrap_or(0.0).max(0.0) / total,
        ],
        cosine: dot(&delta, &eta),
        delta,
        eta,
        eigenvalues: vec![],
    })
}

fn gaussian(p: usize, rng: &mut ChaCha8Rng) -> Vec<f64> {
    (0..p).map(|_| StandardNormal.sample(rng)).collect()
}

/// cos∠(a, b).
pub fn cosine(a: &[f64], b: &[f64]) -> f64 {
    dot(a, b) / (norm(a) * norm(b)).max(f64::MIN_POSITIVE)
}

/// A random orthonormal pair: two Gaussian vectors, Gram–Schmidt. Entries in `frozen` (the
/// bias slots of a network without biases, which are not parameters of it) are 0 in both.
pub fn random(p: usize, seed: u64, frozen: &[std::ops::Range<usize>]) -> Directions {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut delta = gaussian(p, &mut rng);
    let mut eta = gaussian(p, &mut rng);
    for r in frozen {
        delta[r.clone()].fill(0.0);
        eta[r.clone()].fill(0.0);
    }
    let nd = norm(&delta);
    delta.iter_mut().for_each(|a| *a /= nd);
    let c = dot(&eta, &delta);
    eta.iter_mut().zip(&delta).for_each(|(e, d)| *e -= c * d);
    let ne = norm(&eta);
    eta.iter_mut().for_each(|a| *a /= ne);
    Directions {
        kind: DirectionKind::Random,
        cosine: dot(&delta, &eta),
        delta,
        eta,
        explained_variance: vec![],
        eigenvalues: vec![],
    }
}

/// Filter-normalised random pair (Li et al. 2018): each output neuron's weight row of a Gaussian
/// direction rescaled to the norm of the same row of `center`; bias entries 0 (their default
/// `ignore=biasbn`); the two directions are not orthogonalised. `center` holds one network of
/// shape `spec` per range of `parts` (several critics side by side), each normalised on its own.
pub fn filter_normalized(
    spec: &MlpSpec,
    parts: &[std::ops::Range<usize>],
    center: &[f64],
    seed: u64,
) -> Directions {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut make = || {
        let mut d = gaussian(center.len(), &mut rng);
        filter_normalize(spec, parts, center, &mut d);
        d
    };
    let delta = make();
    let eta = make();
    let cosine = cosine(&delta, &eta);
    Directions {
        kind: DirectionKind::Filter,
        delta,
        eta,
        explained_variance: vec![],
        cosine,
        eigenvalues: vec![],
    }
}

/// Li et al.'s filter normalisation of a direction `d` in place: each output neuron's weight row
/// rescaled to the norm of the same row of `center`, bias entries 0; each network of `parts`
/// on its own. Entries of a part beyond its MLP's (a Gaussian head's log-stds) are 0 too, as Li
/// et al. leave biases and batch-norm parameters unperturbed.
pub fn filter_normalize(
    spec: &MlpSpec,
    parts: &[std::ops::Range<usize>],
    center: &[f64],
    d: &mut [f64],
) {
    let layers = spec.layer_ranges();
    for part in parts {
        let (c, d) = (&center[part.clone()], &mut d[part.clone()]);
        for l in &layers {
            for o in 0..l.n_out {
                let r = l.weight.start + o * l.n_in..l.weight.start + (o + 1) * l.n_in;
                let scale = norm(&c[r.clone()]) / norm(&d[r.clone()]).max(f64::MIN_POSITIVE);
                d[r].iter_mut().for_each(|a| *a *= scale);
            }
            d[l.bias.clone()].iter_mut().for_each(|a| *a = 0.0);
        }
        d[spec.n_params()..].iter_mut().for_each(|a| *a = 0.0);
    }
}

/// Coordinates of `w − center` in the plane (least squares, so it holds for non-orthogonal
/// pairs too) and the relative residual ‖d − (αδ + βη)‖ / ‖d‖ (0 at the centre itself).
pub fn project(dirs: &Directions, center: &[f64], w: &[f64]) -> (f64, f64, f64) {
    project_with(dirs, &gram(dirs), center, w)
}

/// [δ·δ, δ·η, η·η], the plane's Gram matrix that every projection onto it solves with.
pub fn gram(dirs: &Directions) -> [f64; 3] {
    [
        dot(&dirs.delta, &dirs.delta),
        dot(&dirs.delta, &dirs.eta),
        dot(&dirs.eta, &dirs.eta),
    ]
}

/// [`project`] with the plane's [`gram`] computed once for many snapshots (201 SAC-sized
/// snapshots read δ and η three extra times each for the same three numbers).
pub fn project_with(
    dirs: &Directions,
    &[dd, de, ee]: &[f64; 3],
    center: &[f64],
    w: &[f64],
) -> (f64, f64, f64) {
    // d = w − center, never stored: its three sums (δ·d, η·d, d·d) in one pass, each the
    // in-order chain `dot` sums (from −0.0, as `Sum` starts), then the residual's
    let d = || w.iter().zip(center).map(|(a, b)| a - b);
    let (mut sd, mut se, mut ss) = (-0.0, -0.0, -0.0);
    for (x, (p, q)) in d().zip(dirs.delta.iter().zip(&dirs.eta)) {
        sd += p * x;
        se += q * x;
        ss += x * x;
    }
    let [a, b] = solve(&[dd, de, de, ee], &[sd, se], 2)
        .map(|v| [v[0], v[1]])
        .unwrap_or([0.0, 0.0]);
    let nd = ss.sqrt();
    let resid: f64 = d()
        .zip(dirs.delta.iter().zip(&dirs.eta))
        .map(|(x, (p, q))| (x - a * p - b * q).powi(2))
        .sum::<f64>()
        .sqrt();
    (a, b, if nd > 0.0 { resid / nd } else { 0.0 })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pca_recovers_the_dominant_directions_of_a_planted_trajectory() {
        // Snapshots move along e0 with variance 4× that along e1 and tiny noise elsewhere:
        // PC1 ∥ e0, PC2 ∥ e1, ratios ≈ 0.8 / 0.2 (analytic for this construction).
        let (n, p) = (41, 7);
        let mut data = vec![0.0; n * p];
        for i in 0..n {
            let t = i as f64 / (n - 1) as f64 * 2.0 - 1.0;
            data[i * p] = 2.0 * t;
            data[i * p + 1] = if i % 2 == 0 { 1.0 } else { -1.0 };
            data[i * p + 3] = 5.0; // constant offset: removed by centring
        }
        let m = Matrix {
            rows: n,
            cols: p,
            data,
        };
        let d = pca(&m).unwrap();
        assert!(d.delta[0] > 0.999, "{:?}", d.delta);
        assert!(d.eta[1].abs() > 0.999, "{:?}", d.eta);
        // var along e0: 4·E[t²] over the uniform grid; along e1: 1 (±1 alternating, mean 1/41)
        let var0: f64 = (0..n)
            .map(|i| {
                let t = i as f64 / 20.0 - 1.0;
                4.0 * t * t
            })
            .sum::<f64>();
        let mean1 = 1.0 / n as f64;
        let var1: f64 = (0..n)
            .map(|i| {
                let v = if i % 2 == 0 { 1.0 } else { -1.0 };
                (v - mean1) * (v - mean1)
            })
            .sum::<f64>();
        assert!((d.explained_variance[0] - var0 / (var0 + var1)).abs() < 1e-10);
        assert!(d.cosine.abs() < 1e-12);
    }

    #[test]
    fn the_large_path_gives_the_dot_by_dot_and_jacobi_directions() {
        // 40 snapshots of 400 000 parameters: 40² × 400 000 ≥ GRAM_GEMM multiply–adds
        let (n, p) = (40, 400_000);
        assert!(n * n * p >= GRAM_GEMM);
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let (u, v): (Vec<f64>, Vec<f64>) = (gaussian(p, &mut rng), gaussian(p, &mut rng));
        // u and v are near-orthogonal (random in 400 000 dimensions)
        let mut data = Vec::with_capacity(n * p);
        for i in 0..n {
            let t = i as f64 / (n - 1) as f64;
            let (a, b) = (3.0 * t, (6.0 * t).sin());
            let noise = gaussian(p, &mut rng);
            data.extend((0..p).map(|k| a * u[k] + b * v[k] + 1e-3 * noise[k]));
        }
        let m = Matrix {
            rows: n,
            cols: p,
            data,
        };
        let packed = pca(&m).unwrap();
        // the parallel centring, the packed product and QR: the same bits on one thread
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap()
            .install(|| pca(&m).unwrap());
        assert!(
            one.delta == packed.delta && one.eta == packed.eta,
            "1 thread differs"
        );
        assert_eq!(one.explained_variance, packed.explained_variance);
        // the same PCA with the Gram matrix dot by dot, written out here
        let x: Vec<f64> = {
            let mut mean = vec![0.0; p];
            for i in 0..n {
                for (a, b) in mean.iter_mut().zip(m.row(i)) {
                    *a += b / n as f64;
                }
            }
            (0..n)
                .flat_map(|i| {
                    m.row(i)
                        .iter()
                        .zip(&mean)
                        .map(|(a, b)| a - b)
                        .collect::<Vec<_>>()
                })
                .collect()
        };
        let mut g = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                g[i * n + j] = dot(&x[i * p..(i + 1) * p], &x[j * p..(j + 1) * p]);
            }
        }
        let gp = nn::gram(&x, n, p);
        for (a, b) in g.iter().zip(&gp) {
            assert!((a - b).abs() <= 1e-9 * a.abs().max(1.0), "{a} vs {b}");
        }
        let (vals, vecs) = symmetric_eigen(&g, n);
        let total: f64 = vals.iter().map(|v| v.max(0.0)).sum();
        assert!((packed.explained_variance[0] - vals[0] / total).abs() < 1e-10);
        assert!((packed.explained_variance[1] - vals[1] / total).abs() < 1e-10);
        // the directions: v_k = Xᵀ u_k / ‖Xᵀ u_k‖ from the dot-by-dot Gram matrix
        for (k, d) in [&packed.delta, &packed.eta].into_iter().enumerate() {
            let mut v = vec![0.0; p];
            for i in 0..n {
                for (a, b) in v.iter_mut().zip(&x[i * p..(i + 1) * p]) {
                    *a += vecs[i * n + k] * b;
                }
            }
            let c = dot(d, &v) / (norm(d) * norm(&v));
            assert!(c.abs() > 1.0 - 1e-10, "PC{}: cos {c}", k + 1);
        }
        // and they span the planted plane
        for d in [&packed.delta, &packed.eta] {
            let (cu, cv) = (dot(d, &u) / norm(&u), dot(d, &v) / norm(&v));
            assert!(cu * cu + cv * cv > 0.99, "{cu} {cv}");
        }
    }

    /// The fused projection keeps the bits of d = w − c stored and summed by `dot` and
    /// `norm`, for a non-orthogonal pair, and at the centre itself (all-zero sums: −0.0).
    #[test]
    fn projection_keeps_the_bits_of_the_stored_difference() {
        let dirs = filter_normalized(
            &MlpSpec {
                layers: vec![3, 16, 1],
                hidden_activation: nn::Activation::Tanh,
                output_activation: nn::Activation::Identity,
                output_scale: 1.0,
            },
            &[std::ops::Range { start: 0, end: 81 }],
            &(0..81).map(|i| (i as f64 * 0.7).sin()).collect::<Vec<_>>(),
            5,
        );
        let c: Vec<f64> = (0..81).map(|i| (i as f64 * 0.3).cos()).collect();
        let g = gram(&dirs);
        for w in [
            (0..81)
                .map(|i| (i as f64 * 1.1).sin())
                .collect::<Vec<f64>>(),
            c.clone(),
        ] {
            let d: Vec<f64> = w.iter().zip(&c).map(|(a, b)| a - b).collect();
            let rhs = [dot(&dirs.delta, &d), dot(&dirs.eta, &d)];
            let [a, b] = solve(&[g[0], g[1], g[1], g[2]], &rhs, 2)
                .map(|v| [v[0], v[1]])
                .unwrap_or([0.0, 0.0]);
            let nd = norm(&d);
            let resid: f64 = d
                .iter()
                .zip(dirs.delta.iter().zip(&dirs.eta))
                .map(|(x, (p, q))| (x - a * p - b * q).powi(2))
                .sum::<f64>()
                .sqrt();
            let want = (a, b, if nd > 0.0 { resid / nd } else { 0.0 });
            let got = project_with(&dirs, &g, &c, &w);
            let bits = |t: (f64, f64, f64)| [t.0.to_bits(), t.1.to_bits(), t.2.to_bits()];
            assert_eq!(bits(got), bits(want));
        }
    }

    #[test]
    fn random_pair_is_orthonormal_and_projection_is_exact_in_plane() {
        let d = random(50, 3, &[]);
        assert!((norm(&d.delta) - 1.0).abs() < 1e-12 && (norm(&d.eta) - 1.0).abs() < 1e-12);
        assert!(dot(&d.delta, &d.eta).abs() < 1e-12);
        let c: Vec<f64> = (0..50).map(|i| i as f64 * 0.1).collect();
        let w: Vec<f64> = c
            .iter()
            .zip(d.delta.iter().zip(&d.eta))
            .map(|(c, (a, b))| c + 0.3 * a - 1.7 * b)
            .collect();
        let (a, b, r) = project(&d, &c, &w);
        assert!((a - 0.3).abs() < 1e-12 && (b + 1.7).abs() < 1e-12 && r < 1e-10);
    }
}
