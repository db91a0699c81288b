//! The critic match loss in the precision a run trained in: f32 evaluation agrees with f64 to
//! f32 rounding on a SAC-sized critic, and is really computed in f32.

use landscape::grid::{MatchLoss, ParamLoss};
use nn::{Activation, MlpSpec};
use rand::{Rng, SeedableRng};

#[test]
fn f32_match_loss_agrees_with_f64_to_f32_rounding() {
    let spec = MlpSpec {
        layers: vec![10, 256, 256, 1],
        hidden_activation: Activation::Relu,
        output_activation: Activation::Identity,
        output_scale: 1.0,
    };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
    let w: Vec<f64> = spec.init_pytorch(&mut rng);
    let inputs: Vec<f64> = (0..64 * 10).map(|_| rng.gen_range(-1.0..1.0)).collect();
    let targets: Vec<f64> = (0..64).map(|_| rng.gen_range(-1.0..1.0)).collect();
    let loss = |f32| {
        let ml = MatchLoss {
            spec: &spec,
            inputs: inputs.clone(),
            targets: targets.clone(),
            f32,
            critics: 1,
            coefficient: 1.0,
            penalty: Default::default(),
        };
        ml.eval(&w, &mut Default::default())
    };
    let (l64, l32) = (loss(false), loss(true));
    // 256-term f32 dot products: relative error a few 1e-7 per output, on a loss ~0.3
    assert!((l32 - l64).abs() <= 1e-5 * l64, "{l32} vs {l64}");
    assert_ne!(l32, l64, "the f32 path must actually run in f32");
}

/// The grid's row-at-a-time, critic-by-critic evaluation gives each point the bits of `eval`
/// at eq. 2.8's point w_r + αδ + βη, for twin critics in f32 and f64, on one thread and two.
#[test]
fn grid_rows_keep_the_bits_of_each_point() {
    use landscape::grid::{axis, eval_grid, plane_point};
    let spec = MlpSpec {
        layers: vec![4, 64, 64, 1], // 64·64·64 multiply-adds: the packed GEMM path
        hidden_activation: Activation::Relu,
        output_activation: Activation::Identity,
        output_scale: 1.0,
    };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
    let center: Vec<f64> = (0..2).flat_map(|_| spec.init_pytorch(&mut rng)).collect();
    let p = center.len();
    let mut dir = || -> Vec<f64> { (0..p).map(|_| rng.gen_range(-0.3..0.3)).collect() };
    let (delta, eta) = (dir(), dir());
    let inputs: Vec<f64> = (0..64 * 4).map(|_| rng.gen_range(-1.0..1.0)).collect();
    let targets: Vec<f64> = (0..64).map(|_| rng.gen_range(-1.0..1.0)).collect();
    let (alpha, beta) = (axis(1.0, 5), axis(0.5, 7));
    for f32 in [true, false] {
        let ml = MatchLoss {
            spec: &spec,
            inputs: inputs.clone(),
            targets: targets.clone(),
            f32,
            critics: 2,
            coefficient: 0.5,
            penalty: Default::default(),
        };
        let mut w = vec![0.0; p];
        let mut s = Default::default();
        let mut expected = Vec::new();
        for &a in &alpha {
            for &b in &beta {
                plane_point(&center, &delta, &eta, a, b, &mut w);
                expected.push(ml.eval(&w, &mut s).to_bits());
            }
        }
        for threads in [1, 2] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let ticks = std::sync::atomic::AtomicUsize::new(0);
            let tick = || {
                ticks.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            };
            let grid = pool.install(|| eval_grid(&ml, &center, &delta, &eta, &alpha, &beta, &tick));
            let got: Vec<u64> = grid.iter().map(|v| v.to_bits()).collect();
            assert_eq!(got, expected, "f32={f32} threads={threads}");
            assert_eq!(ticks.into_inner(), alpha.len() * beta.len());
        }
    }
}
