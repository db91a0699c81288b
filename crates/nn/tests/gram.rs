//! The Gram matrix X·Xᵀ against dot products summed in f128-like compensated arithmetic,
//! exactly symmetric, and the same bits on 1 and 2 threads, on whichever kernels this CPU
//! runs by default; on our packed kernels (AVX-512, or AVX2 with `RLSCAPE_GEMM=packed`, rerun
//! below) also each entry the bits of one in-order FMA chain. The `gemm` crate that AVX2
//! machines run by default sums in blocks: accurate, but not that chain.

use rand::{Rng, SeedableRng};

/// Σ a_k b_k with Neumaier's compensated summation (an oracle far tighter than either sum).
fn dot_exactish(a: &[f64], b: &[f64]) -> f64 {
    let (mut s, mut c) = (0.0f64, 0.0f64);
    for (x, y) in a.iter().zip(b) {
        let p = x * y;
        let t = s + p;
        c += if s.abs() >= p.abs() {
            (s - t) + p
        } else {
            (p - t) + s
        };
        s = t;
    }
    s + c
}

#[test]
fn gram_is_x_xt_symmetric_and_thread_count_free() {
    nn::testing::assert_packed_kernels_when_asked();
    let packed = nn::testing::kernels_in_use().is_some();
    // 64² × 70 001 multiply–adds: above the size from which the product is split over threads
    let (rows, cols) = (64, 70_001);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let x: Vec<f64> = (0..rows * cols).map(|_| rng.gen_range(-1.0..1.0)).collect();
    let pool = |t| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(t)
            .build()
            .unwrap()
    };
    let g1 = pool(1).install(|| nn::gram(&x, rows, cols));
    let g2 = pool(2).install(|| nn::gram(&x, rows, cols));
    assert!(g1 == g2, "1 and 2 threads differ");
    for i in 0..rows {
        for j in 0..rows {
            assert_eq!(g1[i * rows + j], g1[j * rows + i], "({i}, {j})");
            let (a, b) = (&x[i * cols..(i + 1) * cols], &x[j * cols..(j + 1) * cols]);
            // the kernels' contract, to the bit: one FMA chain over the columns in order
            let chain = a.iter().zip(b).fold(0.0f64, |s, (x, y)| x.mul_add(*y, s));
            if packed {
                assert_eq!(
                    g1[i * rows + j].to_bits(),
                    chain.to_bits(),
                    "({i}, {j}) chain"
                );
            }
            let want = dot_exactish(a, b);
            // a blocked f64 sum of 70 001 products errs by ~√n·ε of Σ|a_k b_k| (≈ 3e-14 of it);
            // a wrong index or a dropped block errs by whole products
            let scale: f64 = a.iter().zip(b).map(|(x, y)| (x * y).abs()).sum();
            assert!(
                (g1[i * rows + j] - want).abs() < 1e-12 * scale,
                "({i}, {j}): {} vs {want}",
                g1[i * rows + j]
            );
        }
    }
}

/// The same on our packed AVX2 kernels, where the default is the `gemm` crate.
#[test]
fn gram_on_packed_kernels() {
    nn::testing::rerun_on_packed_kernels("gram_is_x_xt_symmetric_and_thread_count_free");
}
