//! Throughput of the shapes that matter: a batch-1 actor/critic step (RL hot loop), a
//! batch-256 forward of the large critic (loss-landscape grids), a batch-256 forward+vjp
//! (a SAC update), and a bare 256×256×256 f32 matrix product through the public API, also two
//! at once (one per core) and on operands out of cache, alone and two at once, which test the
//! premise of SAC's two-core floor; the machine's f32 FMA peak, which the products' floors are
//! measured against; and the Gram matrix of 201 SAC-sized snapshots (a landscape's PCA).

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use nn::{Activation, MlpSpec, Workspace};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn spec(layers: &[usize], act: Activation) -> MlpSpec {
    MlpSpec {
        layers: layers.to_vec(),
        hidden_activation: act,
        output_activation: Activation::Identity,
        output_scale: 1.0,
    }
}

fn bench(c: &mut Criterion) {
    let mut rng = ChaCha8Rng::seed_from_u64(0);

    let small = spec(&[10, 64, 64, 1], Activation::Tanh);
    let p: Vec<f64> = small.init_pytorch(&mut rng);
    let x = [0.1; 10];
    let mut ws = Workspace::default();
    let mut gp = vec![0.0; p.len()];
    let mut gx = [0.0; 10];
    c.bench_function("tanh 10-64-64-1 b1 forward+vjp f64", |b| {
        b.iter(|| {
            small.forward(black_box(&p), black_box(&x), 1, &mut ws);
            small.vjp(&p, &mut ws, &[1.0], Some(&mut gp), Some(&mut gx));
        })
    });
    let p32: Vec<f32> = p.iter().map(|&v| v as f32).collect();
    let x32 = [0.1f32; 10];
    let mut ws32 = Workspace::default();
    let mut gp32 = vec![0.0f32; p.len()];
    c.bench_function("tanh 10-64-64-1 b1 forward+vjp f32", |b| {
        b.iter(|| {
            small.forward(black_box(&p32), black_box(&x32), 1, &mut ws32);
            small.vjp(&p32, &mut ws32, &[1.0], Some(&mut gp32), None);
        })
    });

    let big = spec(&[10, 256, 256, 1], Activation::Relu);
    let p: Vec<f64> = big.init_pytorch(&mut rng);
    let x: Vec<f64> = (0..256 * 10).map(|i| (i as f64 * 0.01).sin()).collect();
    c.bench_function("relu 10-256-256-1 b256 forward f64", |b| {
        b.iter(|| {
            black_box(big.forward(black_box(&p), &x, 256, &mut ws));
        })
    });
    let p32: Vec<f32> = p.iter().map(|&v| v as f32).collect();
    let x32: Vec<f32> = x.iter().map(|&v| v as f32).collect();
    c.bench_function("relu 10-256-256-1 b256 forward f32", |b| {
        b.iter(|| {
            black_box(big.forward(black_box(&p32), &x32, 256, &mut ws32));
        })
    });
    // One SAC-sized update of one critic: forward, then all three products of the backward.
    let mut gp32 = vec![0.0f32; p32.len()];
    let mut gx32 = vec![0.0f32; x32.len()];
    let ones = vec![1.0f32; 256];
    c.bench_function("relu 10-256-256-1 b256 forward+vjp f32", |b| {
        b.iter(|| {
            big.forward(black_box(&p32), &x32, 256, &mut ws32);
            big.vjp(&p32, &mut ws32, &ones, Some(&mut gp32), Some(&mut gx32));
        })
    });

    // A single 256×256 layer with identity output at batch 256 is (bias copy aside) one
    // 256×256×256 matrix product: 2·256³ = 33.6 MFLOP, comparable to a bare torch.matmul.
    let square = spec(&[256, 256], Activation::Identity);
    let p32: Vec<f32> = square.init_pytorch(&mut rng);
    let x32: Vec<f32> = (0..256 * 256).map(|i| (i as f32 * 0.01).sin()).collect();
    let mut wsq = Workspace::default();
    c.bench_function("identity 256-256 b256 forward f32 (256^3 product)", |b| {
        b.iter(|| {
            black_box(square.forward(black_box(&p32), &x32, 256, &mut wsq));
        })
    });
    // The floor's premise, measured: two such products at once, one per core, each on its
    // own operands (as the twin critics run in a SAC step). Per call, two products' work.
    let p32b: Vec<f32> = square.init_pytorch(&mut rng);
    let x32b: Vec<f32> = x32.iter().map(|v| v * 0.5).collect();
    let mut wsq2 = Workspace::default();
    // Timed from a pool thread, as a SAC step runs (a join there is a deque push).
    c.bench_function("two 256^3 products at once, one per core", |b| {
        rayon::scope(|_| {
            b.iter(|| {
                rayon::join(
                    || black_box(square.forward(black_box(&p32), &x32, 256, &mut wsq)).len(),
                    || black_box(square.forward(black_box(&p32b), &x32b, 256, &mut wsq2)).len(),
                )
            })
        })
    });
    // And with a step's working set: eight operand sets (weights, inputs, outputs: 6 MiB in
    // all, beyond the L2) taken in turn, so each product finds its operands out of cache.
    let mut cold: Vec<(Vec<f32>, Vec<f32>, Workspace<f32>)> = (0..8)
        .map(|i| {
            let x: Vec<f32> = x32.iter().map(|v| v * (1.0 + i as f32)).collect();
            (square.init_pytorch(&mut rng), x, Workspace::default())
        })
        .collect();
    let mut turn = 0;
    c.bench_function("256^3 product, 8 operand sets in turn (6 MiB)", |b| {
        b.iter(|| {
            let (p, x, ws) = &mut cold[turn % 8];
            turn += 1;
            black_box(square.forward(black_box(p), x, 256, ws)).len()
        })
    });
    // Both at once: each core takes its own four sets in turn, so the two share the L3 and
    // the memory bus as the twin critics do in a step. Per call, two products' work.
    let (left, right) = cold.split_at_mut(4);
    c.bench_function("two 256^3 products at once, 8 operand sets in turn", |b| {
        rayon::scope(|_| {
            b.iter(|| {
                let i = turn % 4;
                turn += 1;
                let one = |(p, x, ws): &mut (Vec<f32>, Vec<f32>, Workspace<f32>)| {
                    black_box(square.forward(black_box(p), x, 256, ws)).len()
                };
                rayon::join(|| one(&mut left[i]), || one(&mut right[i]))
            })
        })
    });
    // The same inside a one-thread pool: the product stays single-threaded there, as it
    // does on a landscape-grid rayon worker.
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    c.bench_function("identity 256-256 b256 forward f32 1 thread", |b| {
        one.install(|| {
            b.iter(|| {
                black_box(square.forward(black_box(&p32), &x32, 256, &mut wsq));
            })
        })
    });
}

/// One Adam step over the chapter-4 basic variant's 9 796 f32 parameters (critic 10-64-64-1
/// and actor 7-64-64-3), past bias correction: the floor of that variant's step, a square root
/// and a division per parameter.
fn adam(c: &mut Criterion) {
    let n = 4929 + 4867;
    let mut opt = nn::Adam::<f32>::new(n, 1e-3);
    opt.flush_subnormal = true;
    let mut p: Vec<f32> = (0..n).map(|i| (i as f32 * 0.37).sin()).collect();
    let g: Vec<f32> = (0..n).map(|i| (i as f32 * 0.91).cos() * 1e-2).collect();
    for _ in 0..20_000 {
        opt.step(&mut p, &g);
    }
    c.bench_function("adam f32 9796 params (ch4 basic critic + actor)", |b| {
        b.iter(|| opt.step(black_box(&mut p), black_box(&g)))
    });
}

/// 10⁶ rounds of 24 independent zmm FMA chains (16 f32 lanes each): 768 MFLOP a call, so the
/// machine's f32 peak per core is 0.768 / (seconds a call) GFLOP/s. Skipped without avx512f.
/// On AVX2 the same with 12 ymm chains (8 lanes, enough to cover the FMA latency on two
/// pipes): 192 MFLOP a call.
fn fma_peak(c: &mut Criterion) {
    #[cfg(target_arch = "x86_64")]
    if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
        #[target_feature(enable = "avx2,fma")]
        unsafe fn rounds(n: usize, a: f32) -> f32 {
            use std::arch::x86_64::*;
            let (x, y) = (_mm256_set1_ps(a), _mm256_set1_ps(1.0 - a));
            let mut acc = [_mm256_setzero_ps(); 12];
            for _ in 0..n {
                for r in acc.iter_mut() {
                    *r = _mm256_fmadd_ps(x, *r, y);
                }
            }
            let mut lanes = [0.0f32; 8];
            let sum = acc
                .iter()
                .fold(_mm256_setzero_ps(), |s, &r| _mm256_add_ps(s, r));
            _mm256_storeu_ps(lanes.as_mut_ptr(), sum);
            lanes.iter().sum()
        }
        c.bench_function(
            "f32 fma peak: 1e6 rounds of 12 ymm chains (192 MFLOP)",
            |b| {
                // SAFETY: avx2 and fma were detected above.
                b.iter(|| unsafe { rounds(black_box(1_000_000), black_box(0.999_999)) })
            },
        );
    }
    #[cfg(target_arch = "x86_64")]
    if is_x86_feature_detected!("avx512f") {
        #[target_feature(enable = "avx512f")]
        unsafe fn rounds(n: usize, a: f32) -> f32 {
            use std::arch::x86_64::*;
            let (x, y) = (_mm512_set1_ps(a), _mm512_set1_ps(1.0 - a));
            let mut acc = [_mm512_setzero_ps(); 24];
            for _ in 0..n {
                for r in acc.iter_mut() {
                    *r = _mm512_fmadd_ps(x, *r, y);
                }
            }
            acc.iter().map(|&r| _mm512_reduce_add_ps(r)).sum()
        }
        c.bench_function(
            "f32 fma peak: 1e6 rounds of 24 zmm chains (768 MFLOP)",
            |b| {
                // SAFETY: avx512f was detected above.
                b.iter(|| unsafe { rounds(black_box(1_000_000), black_box(0.999_999)) })
            },
        );
    }
}

/// X·Xᵀ of 201 snapshots of SB3's twin critics (2 × 67 329 f64 parameters), 2 threads.
fn gram(c: &mut Criterion) {
    let (rows, cols) = (201, 2 * 67_329);
    let x: Vec<f64> = (0..rows * cols).map(|i| (i as f64 * 0.37).sin()).collect();
    let mut g = c.benchmark_group("gram");
    g.sample_size(10);
    g.bench_function("gram f64 201 x 134658 (SB3 SAC PCA)", |b| {
        b.iter(|| nn::gram(black_box(&x), rows, cols))
    });
    g.finish();
}

criterion_group!(benches, bench, adam, fma_peak, gram);
criterion_main!(benches);
