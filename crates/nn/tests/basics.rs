//! Layout, initialisation, losses, clipping, optimiser steps and workspace reuse against values
//! worked out by hand from their definitions.

use nn::{clip_grad_norm, huber, mse, Activation, Adam, LayerRange, MlpSpec, Sgd, Workspace};
use rand::distributions::{Distribution, Uniform};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn spec_10_64_64_1() -> MlpSpec {
    MlpSpec {
        layers: vec![10, 64, 64, 1],
        hidden_activation: Activation::Tanh,
        output_activation: Activation::Identity,
        output_scale: 1.0,
    }
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-15 * b.abs().max(1.0)
}

#[test]
fn layout() {
    let s = spec_10_64_64_1();
    assert_eq!((s.n_inputs(), s.n_outputs()), (10, 1));
    // (10+1)·64 + (64+1)·64 + (64+1)·1
    assert_eq!(s.n_params(), 4929);
    let lr = |n_in, n_out, w: (usize, usize), b: (usize, usize)| LayerRange {
        n_in,
        n_out,
        weight: w.0..w.1,
        bias: b.0..b.1,
    };
    assert_eq!(
        s.layer_ranges(),
        vec![
            lr(10, 64, (0, 640), (640, 704)),
            lr(64, 64, (704, 4800), (4800, 4864)),
            lr(64, 1, (4864, 4928), (4928, 4929)),
        ]
    );
}

#[test]
fn init_pytorch_bounds_and_draw_order() {
    let s = spec_10_64_64_1();
    let p: Vec<f64> = s.init_pytorch(&mut ChaCha8Rng::seed_from_u64(9));
    assert_eq!(p.len(), 4929);
    for r in s.layer_ranges() {
        let bound = 1.0 / (r.n_in as f64).sqrt();
        for range in [r.weight, r.bias] {
            let vals = &p[range];
            assert!(vals.iter().all(|v| v.abs() < bound), "out of ±{bound}");
            // Filling the interval, not a narrower one: max |v| near the bound (for ranges
            // large enough that this is all but certain).
            let max = vals.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            assert!(
                vals.len() < 64 || max > 0.8 * bound,
                "max |v| {max} for bound {bound}"
            );
        }
    }
    // Documented order: flat layout order, each value one Uniform(−b, b) f64 sample.
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let first = Uniform::new(-1.0 / 10f64.sqrt(), 1.0 / 10f64.sqrt());
    let layer0: Vec<f64> = (0..704).map(|_| first.sample(&mut rng)).collect();
    assert_eq!(&p[..704], &layer0[..]);
    let second = Uniform::new(-0.125, 0.125);
    assert_eq!(p[704], second.sample(&mut rng));
}

#[test]
fn init_uniform_bounds() {
    let s = spec_10_64_64_1();
    let p: Vec<f32> = s.init_uniform(&mut ChaCha8Rng::seed_from_u64(1), 0.03);
    assert_eq!(p.len(), 4929);
    assert!(p.iter().all(|v| v.abs() < 0.03));
    assert!(p.iter().any(|&v| v > 0.028) && p.iter().any(|&v| v < -0.028));
}

#[test]
fn mse_by_hand() {
    let mut g = [0.0; 3];
    // d = (1, 0, 3): Σd² = 10, n = 3
    let l = mse(&[1.0, 2.0, 4.0], &[0.0, 2.0, 1.0], &mut g);
    assert!(close(l, 10.0 / 3.0));
    assert!(close(g[0], 2.0 / 3.0) && g[1] == 0.0 && close(g[2], 2.0));
}

#[test]
fn huber_by_hand() {
    let (pred, target) = ([1.0, 2.0, 4.0, -3.0], [0.0, 2.0, 1.0, 0.0]);
    let mut g = [0.0; 4];
    // delta 1, d = (1, 0, 3, −3): 0.5, 0, 1·(3 − 0.5), 2.5 → mean 5.5/4
    let l = huber(&pred, &target, 1.0, &mut g);
    assert!(close(l, 5.5 / 4.0));
    assert_eq!(g, [0.25, 0.0, 0.25, -0.25]);
    // delta 2: 0.5, 0, 2·(3 − 1) = 4, 4 → mean 8.5/4
    let l = huber(&pred, &target, 2.0, &mut g);
    assert!(close(l, 8.5 / 4.0));
    assert_eq!(g, [0.25, 0.0, 0.5, -0.5]);
}

#[test]
fn clip_grad_norm_by_hand() {
    // ‖(3, 4, 0)‖ = 5
    let mut g = [3.0, 4.0, 0.0];
    assert_eq!(clip_grad_norm(&mut g, 10.0), 5.0);
    assert_eq!(g, [3.0, 4.0, 0.0], "coef 10/5.000001 > 1 leaves it alone");

    let mut g = [3.0, 4.0, 0.0];
    assert_eq!(clip_grad_norm(&mut g, 1.0), 5.0);
    let c = 1.0 / (5.0 + 1e-6);
    assert!(close(g[0], 3.0 * c) && close(g[1], 4.0 * c) && g[2] == 0.0);

    // max_norm equal to the norm still clips, by 5/5.000001, as PyTorch's eps makes it.
    let mut g = [-3.0f32, 4.0];
    assert_eq!(clip_grad_norm(&mut g, 5.0), 5.0);
    assert!(g[1] < 4.0 && (g[1] - 4.0 * 5.0 / 5.000001).abs() < 1e-6);
}

#[test]
fn sgd_by_hand() {
    let mut p = [1.0, -2.0];
    Sgd { lr: 0.5 }.step(&mut p, &[0.2, -4.0]);
    assert_eq!(p, [0.9, 0.0]);
}

#[test]
fn adam_by_hand() {
    // Step 1: m = 0.1g, v = 0.001g², bias1 = 0.1, bias2 = 0.001
    //   → p −= lr · g / (|g| + eps).
    let mut opt = Adam::new(2, 0.01);
    let mut p = [1.0, 1.0];
    opt.step(&mut p, &[0.5, -2.0]);
    assert!(close(p[0], 1.0 - 0.01 * 0.5 / (0.5 + 1e-8)));
    assert!(close(p[1], 1.0 + 0.01 * 2.0 / (2.0 + 1e-8)));
    // Step 2 with g = 0 on the first: m = 0.09·0.5, v = 0.999·0.001·0.25,
    //   bias1 = 0.19, bias2 = 1 − 0.999²
    let before = p[0];
    opt.step(&mut p, &[0.0, -2.0]);
    let (m, v) = (0.09 * 0.5, 0.999 * 0.001 * 0.25);
    let want = before - (0.01 / 0.19) * m / (f64::sqrt(v) / f64::sqrt(1.0 - 0.998001) + 1e-8);
    assert!(close(p[0], want), "{} vs {want}", p[0]);
}

/// On a pool thread a large Adam step runs in two halves, one per core: the same bits as the
/// one pass outside a pool (an odd length, so the halves differ in size).
#[test]
fn adam_split_over_cores_keeps_bits() {
    let n = 40_001;
    let g: Vec<f32> = (0..n).map(|i| (i as f32 * 0.91).cos() * 1e-2).collect();
    let run = |opt: &mut Adam<f32>, p: &mut Vec<f32>| {
        for s in 0..3 {
            let gs: Vec<f32> = g.iter().map(|x| x * (1 + s) as f32).collect();
            opt.step(p, &gs);
        }
    };
    let p0: Vec<f32> = (0..n).map(|i| (i as f32 * 0.37).sin()).collect();
    let (mut one, mut p_one) = (Adam::new(n, 3e-4), p0.clone());
    run(&mut one, &mut p_one);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let (mut two, mut p_two) = (Adam::new(n, 3e-4), p0.clone());
    pool.install(|| run(&mut two, &mut p_two));
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_ne!(bits(&p_one), bits(&p0));
    assert_eq!(bits(&p_one), bits(&p_two));
    assert_eq!(bits(&one.m), bits(&two.m));
    assert_eq!(bits(&one.v), bits(&two.v));
}

#[test]
fn workspace_reuse_does_not_reallocate() {
    let s = spec_10_64_64_1();
    let p: Vec<f64> = s.init_pytorch(&mut ChaCha8Rng::seed_from_u64(3));
    let x: Vec<f64> = (0..80).map(|i| (i as f64 * 0.37).sin()).collect();
    let mut ws = Workspace::default();
    let y8 = s.forward(&p, &x, 8, &mut ws).to_vec();
    let ptr = s.forward(&p, &x, 8, &mut ws).as_ptr();
    let y2 = s.forward(&p, &x[..20], 2, &mut ws).to_vec();
    let again = s.forward(&p, &x, 8, &mut ws);
    assert_eq!(again.as_ptr(), ptr);
    assert_eq!(again, &y8[..]);
    assert_eq!(&y2[..], &y8[..2]);
}

/// A sample's output and input gradient are the same bits whether it is evaluated alone or in
/// a batch, whatever kernel path (blocked, leftover, or the thin-input layer's) it falls on.
#[test]
fn batch_composition_does_not_change_bits() {
    for n_in in [4, 10] {
        let s = MlpSpec {
            layers: vec![n_in, 64, 64, 3],
            hidden_activation: Activation::Tanh,
            output_activation: Activation::Bipolar,
            output_scale: 2.0,
        };
        let p: Vec<f64> = s.init_pytorch(&mut ChaCha8Rng::seed_from_u64(4));
        let batch = 9;
        let x: Vec<f64> = (0..batch * n_in).map(|i| (i as f64 * 0.73).cos()).collect();
        let g: Vec<f64> = (0..batch * 3).map(|i| (i as f64 * 0.41).sin()).collect();
        let mut ws = Workspace::default();
        let y = s.forward(&p, &x, batch, &mut ws).to_vec();
        let mut gx = vec![0.0; x.len()];
        s.vjp(&p, &mut ws, &g, None, Some(&mut gx));
        for b in 0..batch {
            let y1 = s.forward(&p, &x[b * n_in..][..n_in], 1, &mut ws).to_vec();
            let mut gx1 = vec![0.0; n_in];
            s.vjp(&p, &mut ws, &g[b * 3..][..3], None, Some(&mut gx1));
            assert_eq!(&y1[..], &y[b * 3..][..3], "{n_in} inputs: y of sample {b}");
            assert_eq!(
                &gx1[..],
                &gx[b * n_in..][..n_in],
                "{n_in} inputs: grad_x of {b}"
            );
        }
    }
}

/// The same in f32, whose single-sample forward has its own hand-vectorised kernel on AVX2
/// CPUs; input widths below, at and past one eight-lane chunk, and output widths with and
/// without a partial block of eight rows.
#[test]
fn batch_composition_does_not_change_bits_f32() {
    for (n_in, n_out) in [(6, 3), (9, 1), (10, 3), (16, 12)] {
        let s = MlpSpec {
            layers: vec![n_in, 64, 40, n_out],
            hidden_activation: Activation::Tanh,
            output_activation: Activation::Tanh,
            output_scale: 0.5,
        };
        let p: Vec<f32> = s.init_pytorch(&mut ChaCha8Rng::seed_from_u64(5));
        let batch = 9;
        let x: Vec<f32> = (0..batch * n_in).map(|i| (i as f32 * 0.73).cos()).collect();
        let g: Vec<f32> = (0..batch * n_out)
            .map(|i| (i as f32 * 0.41).sin())
            .collect();
        let mut ws = Workspace::default();
        let y = s.forward(&p, &x, batch, &mut ws).to_vec();
        let mut gx = vec![0.0; x.len()];
        s.vjp(&p, &mut ws, &g, None, Some(&mut gx));
        for b in 0..batch {
            let y1 = s.forward(&p, &x[b * n_in..][..n_in], 1, &mut ws).to_vec();
            let mut gx1 = vec![0.0; n_in];
            s.vjp(&p, &mut ws, &g[b * n_out..][..n_out], None, Some(&mut gx1));
            assert_eq!(
                &y1[..],
                &y[b * n_out..][..n_out],
                "{n_in}→{n_out}: y of sample {b}"
            );
            assert_eq!(
                &gx1[..],
                &gx[b * n_in..][..n_in],
                "{n_in}→{n_out}: grad_x of {b}"
            );
        }
    }
}

/// A large layer's output is the product added to rows holding its bias, as the matrix
/// product computes it (`nn::matmul` accumulating onto b), then activated, bit for bit,
/// however the forward brings b in: filling z with it first, adding it after the product
/// (the `gemm` crate, blas.rs `bias_after`), or starting each chain from it (our packed
/// kernels). The depths straddle where adding it after keeps the bits (3..=512): 2 starts
/// its sums from the destination, 600 may sum in two depth blocks (it does with a 32 KiB
/// L1). Every layer here is on the large products (≥ 512 rows, ≥ 2¹⁸ multiply–adds): relu
/// and tanh hidden layers, identity and tanh outputs, a width of 200 (partial tiles), an
/// 8-wide output (the packed kernels turn that product around), and two 2²⁸-sized layers
/// split over threads (4096 rows, by rows; 2048 outputs, by columns).
fn bias_then_product<T: nn::Scalar>() {
    nn::testing::assert_packed_kernels_when_asked();
    for (n_in, batch, width) in [
        (2, 512, 256),
        (3, 512, 256),
        (10, 512, 256),
        (256, 512, 256),
        (512, 512, 256),
        (600, 512, 256),
        (256, 4096, 256),
        (256, 516, 2048),
    ] {
        for (hidden, output) in [
            (Activation::Relu, Activation::Identity),
            (Activation::Tanh, Activation::Tanh),
        ] {
            let s = MlpSpec {
                layers: vec![n_in, width, 200, 8],
                hidden_activation: hidden,
                output_activation: output,
                output_scale: 1.0,
            };
            let mut rng = ChaCha8Rng::seed_from_u64(n_in as u64);
            let mut p: Vec<T> = s.init_pytorch(&mut rng);
            // biases of the weights' size, so that rounding b + Σ once or twice differs
            let u = Uniform::new(-1.0, 1.0);
            for r in s.layer_ranges() {
                for b in &mut p[r.bias] {
                    *b = nn::Scalar::from_f64(u.sample(&mut rng));
                }
            }
            let x: Vec<T> = (0..batch * n_in)
                .map(|_| nn::Scalar::from_f64(u.sample(&mut rng)))
                .collect();
            let y = s.forward(&p, &x, batch, &mut Workspace::default()).to_vec();

            let mut a = x;
            let ranges = s.layer_ranges();
            for (l, r) in ranges.iter().enumerate() {
                let mut z: Vec<T> = (0..batch)
                    .flat_map(|_| p[r.bias.clone()].to_vec())
                    .collect();
                nn::matmul(
                    &mut z,
                    true,
                    &a,
                    (batch, r.n_in),
                    false,
                    &p[r.weight.clone()],
                    (r.n_out, r.n_in),
                    true,
                );
                let act = if l + 1 == ranges.len() {
                    output
                } else {
                    hidden
                };
                for v in &mut z {
                    *v = match act {
                        Activation::Relu if *v < T::zero() => T::zero(),
                        Activation::Tanh => nn::Scalar::tanh_fast(*v),
                        _ => *v,
                    };
                }
                a = z;
            }
            let differ = y
                .iter()
                .zip(&a)
                .filter(|(u, v)| {
                    nn::Scalar::to_f64(**u).to_bits() != nn::Scalar::to_f64(**v).to_bits()
                })
                .count();
            assert_eq!(
                differ,
                0,
                "{n_in} inputs, {hidden:?}/{output:?}: {differ} of {} outputs differ",
                y.len()
            );
        }
    }
}

#[test]
fn large_layers_are_their_bias_plus_the_product() {
    bias_then_product::<f32>();
    bias_then_product::<f64>();
}

/// The same on our packed AVX2 kernels (`RLSCAPE_GEMM=packed`), which start each sum from b.
#[test]
fn large_layers_are_their_bias_plus_the_product_on_packed_kernels() {
    nn::testing::rerun_on_packed_kernels("large_layers_are_their_bias_plus_the_product");
}

/// The input gradient of a subset of a forward's rows, back-propagated alone
/// ([`Workspace::select_rows`]), is bit for bit those rows of the whole batch's, as
/// [`batch_composition_does_not_change_bits`] for one row: SAC's actor loss relies on it. For
/// SAC's critic on the spacecraft and on the cart-pole, in f32 and f64, every subset size,
/// whose layers fall on the large products or the blocked kernels by their row count.
fn row_subset_backprop<T: nn::Scalar>() {
    for n_in in [10, 5] {
        let s = nn::squashed::relu_mlp(&[n_in, 256, 256, 1], Activation::Identity);
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        let p: Vec<T> = s.init_pytorch(&mut rng);
        let batch = 256;
        let u = Uniform::new(-1.0, 1.0);
        let mut draw = |n: usize| -> Vec<T> {
            (0..n)
                .map(|_| nn::Scalar::from_f64(u.sample(&mut rng)))
                .collect()
        };
        let (x, g) = (draw(batch * n_in), draw(batch));
        let mut ws = Workspace::default();
        s.forward(&p, &x, batch, &mut ws);
        let mut gx = vec![T::zero(); x.len()];
        s.vjp(&p, &mut ws, &g, None, Some(&mut gx));
        let mut sub = Workspace::default();
        for r in 1..=batch {
            // r distinct rows in increasing order, as the actor loss picks them
            let mut rows: Vec<usize> = (0..batch).collect();
            rand::seq::SliceRandom::shuffle(&mut rows[..], &mut rng);
            rows.truncate(r);
            rows.sort_unstable();
            ws.select_rows(&rows, &mut sub);
            let g_sub: Vec<T> = rows.iter().map(|&i| g[i]).collect();
            let mut gx_sub = vec![T::zero(); r * n_in];
            s.vjp(&p, &mut sub, &g_sub, None, Some(&mut gx_sub));
            for (j, &i) in rows.iter().enumerate() {
                let (got, want) = (&gx_sub[j * n_in..][..n_in], &gx[i * n_in..][..n_in]);
                assert!(
                    got.iter()
                        .zip(want)
                        .all(|(&a, &b)| nn::Scalar::to_f64(a).to_bits()
                            == nn::Scalar::to_f64(b).to_bits()),
                    "{n_in} inputs, {r} rows: row {i} differs from the whole batch's"
                );
            }
        }
    }
}

#[test]
fn row_subset_backprop_keeps_bits() {
    row_subset_backprop::<f32>();
    row_subset_backprop::<f64>();
}

/// The same on our packed AVX2 kernels (`RLSCAPE_GEMM=packed`).
#[test]
fn row_subset_backprop_keeps_bits_on_packed_kernels() {
    nn::testing::rerun_on_packed_kernels("row_subset_backprop_keeps_bits");
}
