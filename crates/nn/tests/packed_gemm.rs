//! Our packed GEMM behind the large layers, both compilations (AVX-512, and AVX2 behind
//! `RLSCAPE_GEMM=packed`): accuracy against an f64-accumulated reference over edge shapes and
//! the three stride layouts the layers use, bit-identical results whatever the thread count or
//! the output split, and every element the one FMA chain in increasing depth, so the two
//! compilations give the same bits. Each test runs the compilations this CPU has and says
//! which it skipped (an AVX2-only CPU skips AVX-512).

use nn::testing::{kernels_available, packed_product, Kernels};
use nn::{Activation, MlpSpec, Scalar, Workspace};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const SIZES: [usize; 11] = [1, 3, 15, 16, 17, 31, 33, 64, 255, 256, 257];

type Strides = (usize, usize);

/// The stride layouts of blas.rs (dst is always row-major [m, n]):
/// z = x·wᵀ, gw += δᵀ·x, dx = δ·w; plus a column-major dst to exercise the scratch path.
#[derive(Clone, Copy, Debug)]
enum Layout {
    Forward,
    ParamGrad,
    Backprop,
    ColMajorDst,
}

impl Layout {
    /// (dst, lhs, rhs) strides and storage lengths for an (m, n, k) product.
    fn strides(self, m: usize, n: usize, k: usize) -> (Strides, Strides, Strides) {
        match self {
            Layout::Forward => ((n, 1), (k, 1), (1, k)),
            Layout::ParamGrad => ((n, 1), (1, m), (n, 1)),
            Layout::Backprop => ((n, 1), (k, 1), (n, 1)),
            Layout::ColMajorDst => ((1, m), (k, 1), (n, 1)),
        }
    }
}

struct Case<T> {
    kernels: Kernels,
    shape: (usize, usize, usize),
    s: (Strides, Strides, Strides),
    dst0: Vec<T>,
    lhs: Vec<T>,
    rhs: Vec<T>,
}

fn case<T: Scalar>(
    kernels: Kernels,
    rng: &mut ChaCha8Rng,
    (m, n, k): (usize, usize, usize),
    layout: Layout,
) -> Case<T> {
    let mut v = |len: usize| -> Vec<T> {
        (0..len)
            .map(|_| <T as Scalar>::from_f64(rng.gen_range(-1.0..1.0)))
            .collect()
    };
    Case {
        kernels,
        shape: (m, n, k),
        s: layout.strides(m, n, k),
        dst0: v(m * n),
        lhs: v(m * k),
        rhs: v(k * n),
    }
}

impl<T: Scalar> Case<T> {
    fn run(&self, acc: bool, parts: usize) -> Vec<T> {
        let mut dst = self.dst0.clone();
        let (ds, ls, rs) = self.s;
        let ran = packed_product(
            self.kernels,
            self.shape,
            &mut dst,
            ds,
            acc,
            &self.lhs,
            ls,
            &self.rhs,
            rs,
            parts,
        );
        assert!(ran);
        dst
    }

    /// Checks `got` against the f64 reference. A chain of k FMAs (plus the initial dst) in
    /// precision u = ε/2 is off by at most γ_{k+1}·(|c₀| + Σ|aₚbₚ|) ≈ (k+1)·u·(…); we allow
    /// 2(k+1)·ε·(…), well under any indexing or packing error (those are O(|a||b|)).
    fn check(&self, acc: bool, got: &[T], eps: f64, what: &str) {
        let (m, n, k) = self.shape;
        let ((drs, dcs), (lrs, lcs), (rrs, rcs)) = self.s;
        for i in 0..m {
            for j in 0..n {
                let c0 = if acc {
                    f(self.dst0[i * drs + j * dcs])
                } else {
                    0.0
                };
                let (mut sum, mut abs) = (c0, c0.abs());
                for p in 0..k {
                    let t = f(self.lhs[i * lrs + p * lcs]) * f(self.rhs[p * rrs + j * rcs]);
                    sum += t;
                    abs += t.abs();
                }
                let g = f(got[i * drs + j * dcs]);
                let tol = 2.0 * (k as f64 + 1.0) * eps * abs;
                assert!(
                    (g - sum).abs() <= tol,
                    "{what} ({m},{n},{k}) acc={acc} [{i},{j}]: {g} vs {sum} (tol {tol:e})"
                );
            }
        }
    }
}

/// The value as f64 (`Scalar::to_f64`, not num-traits' fallible one).
fn f<T: Scalar>(x: T) -> f64 {
    Scalar::to_f64(x)
}

/// The compilations this CPU runs; the others are named as skipped.
fn kernel_sets() -> Vec<Kernels> {
    [Kernels::Avx512, Kernels::Avx2]
        .into_iter()
        .filter(|&k| {
            let here = kernels_available(k);
            if !here {
                let why =
                    format!("the {k:?} kernels' part of the packed-kernel tests: not on this CPU");
                eprintln!("{why}, skipped");
                // scripts/test.sh gathers these into its closing summary
                if let Some(log) = std::env::var_os("RLSCAPE_SKIP_LOG") {
                    use std::io::Write;
                    if let Ok(mut f) = std::fs::OpenOptions::new()
                        .append(true)
                        .create(true)
                        .open(log)
                    {
                        let _ = writeln!(f, "{why}");
                    }
                }
            }
            here
        })
        .collect()
}

fn accuracy<T: Scalar>(kernels: Kernels, eps: f64, name: &str) {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let layouts = [
        Layout::Forward,
        Layout::ParamGrad,
        Layout::Backprop,
        Layout::ColMajorDst,
    ];
    // Every size in each role, with the other two drawn from the edge sizes; the full cube
    // (1331 shapes × 4 layouts) would take minutes for no extra coverage of the code paths.
    let mut shapes = Vec::new();
    for &a in &SIZES {
        for _ in 0..3 {
            let b = SIZES[rng.gen_range(0..SIZES.len())];
            let c = SIZES[rng.gen_range(0..SIZES.len())];
            shapes.extend([(a, b, c), (b, a, c), (b, c, a)]);
        }
    }
    // Deeper than one KC block, wider than one NC block, taller than one MC block.
    shapes.extend([(130, 600, 520), (257, 33, 1000), (7, 1030, 17)]);
    for &(m, n, k) in &shapes {
        for &layout in &layouts {
            let c = case::<T>(kernels, &mut rng, (m, n, k), layout);
            for acc in [false, true] {
                let got = c.run(acc, 1);
                c.check(acc, &got, eps, &format!("{kernels:?} {name} {layout:?}"));
            }
        }
    }
}

#[test]
fn f32_matches_f64_reference() {
    for k in kernel_sets() {
        accuracy::<f32>(k, f32::EPSILON as f64, "f32");
    }
}

#[test]
fn f64_matches_reference() {
    for k in kernel_sets() {
        accuracy::<f64>(k, f64::EPSILON, "f64");
    }
}

/// k = 0 overwrites with zeros, or leaves dst as it was when accumulating.
#[test]
fn empty_depth() {
    for k in kernel_sets() {
        let mut dst = vec![3.0f32; 12];
        let run = |acc: bool, dst: &mut [f32]| {
            packed_product(k, (3, 4, 0), dst, (4, 1), acc, &[], (0, 1), &[], (4, 1), 1)
        };
        assert!(run(true, &mut dst));
        assert!(dst.iter().all(|&v| v == 3.0), "{k:?}");
        assert!(run(false, &mut dst));
        assert!(dst.iter().all(|&v| v == 0.0), "{k:?}");
    }
}

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
}

fn same_bits<T: Scalar>(a: &[T], b: &[T]) -> bool {
    a.len() == b.len()
        && a.iter()
            .zip(b)
            .all(|(x, y)| f(*x).to_bits() == f(*y).to_bits())
}

/// Splitting the output over 1, 2, 3 or 5 tasks, in pools of 1 and 2 threads, gives the
/// same bits: every element's sum runs over k in the same order whichever task owns it.
#[test]
fn thread_count_and_split_do_not_change_bits() {
    for k in kernel_sets() {
        thread_count_and_split(k);
    }
}

fn thread_count_and_split(kernels: Kernels) {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let (one, two) = (pool(1), pool(2));
    for &(m, n, k) in &[
        (256, 256, 256),
        (255, 257, 300),
        (64, 256, 10),
        (256, 10, 256),
        (33, 17, 600),
    ] {
        for layout in [Layout::Forward, Layout::ParamGrad, Layout::Backprop] {
            let c = case::<f32>(kernels, &mut rng, (m, n, k), layout);
            let c64 = case::<f64>(kernels, &mut rng, (m, n, k), layout);
            for acc in [false, true] {
                let base = one.install(|| c.run(acc, 1));
                let base64 = one.install(|| c64.run(acc, 1));
                for parts in [2, 3, 5] {
                    for p in [&one, &two] {
                        let got = p.install(|| c.run(acc, parts));
                        assert!(
                            same_bits(&base, &got),
                            "{kernels:?} f32 {layout:?} ({m},{n},{k}) parts={parts}"
                        );
                        let got = p.install(|| c64.run(acc, parts));
                        assert!(
                            same_bits(&base64, &got),
                            "{kernels:?} f64 {layout:?} ({m},{n},{k}) parts={parts}"
                        );
                    }
                }
            }
        }
    }
}

/// End to end through the public API: a SAC-sized forward+vjp from the main thread (where the
/// 256×256 layer's two backward products are joined across the global pool)
/// equals the one on a single-thread pool worker (where everything runs in turn) and on a
/// two-thread one, bit for bit.
#[test]
fn mlp_forward_vjp_same_bits_on_any_thread() {
    let spec = MlpSpec {
        layers: vec![10, 256, 256, 1],
        hidden_activation: Activation::Relu,
        output_activation: Activation::Identity,
        output_scale: 1.0,
    };
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let p: Vec<f32> = spec.init_pytorch(&mut rng);
    let x: Vec<f32> = (0..256 * 10).map(|_| rng.gen_range(-1.0..1.0)).collect();
    let g: Vec<f32> = (0..256).map(|_| rng.gen_range(-1.0..1.0)).collect();
    let run = || {
        let mut ws = Workspace::default();
        let y = spec.forward(&p, &x, 256, &mut ws).to_vec();
        let mut gp = vec![0.0f32; p.len()];
        let mut gx = vec![0.0f32; x.len()];
        spec.vjp(&p, &mut ws, &g, Some(&mut gp), Some(&mut gx));
        (y, gp, gx)
    };
    let main = run();
    for threads in [1, 2] {
        let worker = pool(threads).install(run);
        assert!(same_bits(&main.0, &worker.0), "forward, {threads} threads");
        assert!(
            same_bits(&main.1, &worker.1),
            "grad params, {threads} threads"
        );
        assert!(same_bits(&main.2, &worker.2), "grad x, {threads} threads");
    }
}

/// The determinism contract, exactly: every dst element is the one FMA chain
/// dst (if `acc`) + a₀b₀ + a₁b₁ + … in increasing depth, rounded after each term, whichever
/// way its tile read the lhs (packed, or in place for row-contiguous lhs) or was stored.
fn exact_chain<T: Scalar>(kernels: Kernels, name: &str) {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let shapes = [
        (64, 256, 256),
        (256, 64, 256),
        (13, 40, 300),
        (121, 33, 7),
        (24, 64, 520),
    ];
    for &(m, n, k) in &shapes {
        for layout in [
            Layout::Forward,
            Layout::ParamGrad,
            Layout::Backprop,
            Layout::ColMajorDst,
        ] {
            let c = case::<T>(kernels, &mut rng, (m, n, k), layout);
            let ((drs, dcs), (lrs, lcs), (rrs, rcs)) = c.s;
            for acc in [false, true] {
                let got = c.run(acc, 1);
                for i in 0..m {
                    for j in 0..n {
                        let mut s = if acc {
                            c.dst0[i * drs + j * dcs]
                        } else {
                            T::zero()
                        };
                        for p in 0..k {
                            s = c.lhs[i * lrs + p * lcs].mul_add(c.rhs[p * rrs + j * rcs], s);
                        }
                        let g = got[i * drs + j * dcs];
                        assert!(
                            f(g).to_bits() == f(s).to_bits(),
                            "{kernels:?} {name} {layout:?} ({m},{n},{k}) acc={acc} [{i},{j}]: {g:?} vs {s:?}"
                        );
                    }
                }
            }
        }
    }
}

#[test]
fn every_element_is_one_fma_chain() {
    for k in kernel_sets() {
        exact_chain::<f32>(k, "f32");
        exact_chain::<f64>(k, "f64");
    }
}
