//! Activation values through the public forward pass against their defining formulas in libm:
//! a [1, 1] net with weight 1 and bias 0 is y = output_scale · f(x).

use nn::{Activation, MlpSpec, Workspace};

fn through_net(act: Activation, scale: f64, x: &[f64]) -> Vec<f64> {
    let spec = MlpSpec {
        layers: vec![1, 1],
        hidden_activation: Activation::Identity,
        output_activation: act,
        output_scale: scale,
    };
    let mut ws = Workspace::default();
    spec.forward(&[1.0, 0.0], x, x.len(), &mut ws).to_vec()
}

/// Inputs across both regimes of the tanh approximation, its switch at |x| = 0.625, the
/// saturation cap at 20, tiny values and the non-finite ones.
fn grid() -> Vec<f64> {
    let mut x: Vec<f64> = (-300_000..=300_000).map(|i| i as f64 * 1e-4).collect();
    x.extend([
        0.625,
        -0.625,
        f64::from_bits(0.625f64.to_bits() - 1),
        19.99,
        20.01,
        40.0,
        -800.0,
        1e-300,
        -1e-12,
    ]);
    x.extend([1e-7, 3e-5, 0.01, f64::INFINITY, f64::NEG_INFINITY]);
    x
}

fn assert_ulps(what: &str, got: &[f64], want: impl Fn(f64) -> f64, x: &[f64], max_ulps: u64) {
    for (&xi, &g) in x.iter().zip(got) {
        let w = want(xi);
        let ulps = (g.to_bits() as i64 - w.to_bits() as i64).unsigned_abs();
        assert!(
            ulps <= max_ulps || g == w,
            "{what}({xi}) = {g:e}, libm {w:e} ({ulps} ulp)"
        );
    }
}

#[test]
fn tanh_matches_libm() {
    let x = grid();
    assert_ulps(
        "tanh",
        &through_net(Activation::Tanh, 1.0, &x),
        f64::tanh,
        &x,
        4,
    );
    assert!(
        through_net(Activation::Tanh, 1.0, &[f64::NAN])[0].is_nan(),
        "NaN must propagate"
    );
}

#[test]
fn bipolar_matches_definition() {
    let x = grid();
    // (1 − e^{−q})/(1 + e^{−q}) itself overflows for q ≪ 0; use its odd symmetry there.
    let bipolar = |q: f64| {
        let e = (-q.abs()).exp();
        q.signum() * (1.0 - e) / (1.0 + e)
    };
    let got = through_net(Activation::Bipolar, 2.0, &x);
    for (&q, &g) in x.iter().zip(&got) {
        // The formula's own rounding (cancellation in 1 − e^{−q} near 0) sets the floor.
        let want = 2.0 * bipolar(q);
        assert!(
            (g - want).abs() <= 2e-15 * want.abs() + 1e-16,
            "bipolar({q}) = {g}, want {want}"
        );
    }
}

#[test]
fn relu_and_identity() {
    let x = [-2.0, -0.0, 0.0, 1e-300, 3.5];
    assert_eq!(
        through_net(Activation::Relu, 1.0, &x),
        [0.0, 0.0, 0.0, 1e-300, 3.5]
    );
    assert_eq!(
        through_net(Activation::Identity, -2.0, &x),
        [4.0, 0.0, -0.0, -2e-300, -7.0]
    );
}

/// The f32 networks' tanh against libm's f64 tanh rounded to f32: a few f32 ulp across both
/// regimes, its switch at |x| = 0.625, the cap at 10, and NaN passing through.
#[test]
fn f32_tanh_matches_libm() {
    let spec = MlpSpec {
        layers: vec![1, 1],
        hidden_activation: Activation::Identity,
        output_activation: Activation::Tanh,
        output_scale: 1.0,
    };
    let mut x: Vec<f32> = (-200_000..=200_000).map(|i| i as f32 * 1e-4).collect();
    x.extend([
        0.625,
        -0.625,
        f32::from_bits(0.625f32.to_bits() - 1),
        9.99,
        10.01,
        60.0,
        -1e4,
    ]);
    x.extend([1e-7, -3e-5, 1e-30, f32::INFINITY, f32::NEG_INFINITY]);
    let mut ws = Workspace::default();
    let y = spec.forward(&[1.0f32, 0.0], &x, x.len(), &mut ws).to_vec();
    let mut worst = 0;
    for (&xi, &g) in x.iter().zip(&y) {
        let w = (xi as f64).tanh() as f32;
        let ulps = (g.to_bits() as i64 - w.to_bits() as i64).unsigned_abs();
        worst = worst.max(ulps);
        assert!(ulps <= 3, "tanh({xi}) = {g:e}, libm {w:e} ({ulps} ulp)");
    }
    println!("worst {worst} ulp");
    // the batch went through 32-wide blocks (`tanh_all`); alone, a value is the remainder
    for (i, (&xi, &g)) in x.iter().zip(&y).enumerate().step_by(97) {
        let alone = spec.forward(&[1.0f32, 0.0], &[xi], 1, &mut ws)[0];
        assert_eq!(
            alone.to_bits(),
            g.to_bits(),
            "tanh({xi}) at {i}: block and scalar differ"
        );
    }
    let nan = spec.forward(&[1.0f32, 0.0], &[f32::NAN], 1, &mut ws)[0];
    assert!(nan.is_nan(), "NaN must propagate");
}

/// f32 ReLU (hand-vectorised on AVX2 CPUs, eight at a time, the rest one by one): negatives to
/// +0, NaN kept, the same bits in a vector as alone.
#[test]
fn f32_relu() {
    let spec = MlpSpec {
        layers: vec![1, 1],
        hidden_activation: Activation::Identity,
        output_activation: Activation::Relu,
        output_scale: 1.0,
    };
    let x: [f32; 11] = [
        -2.0,
        -1e-40,
        0.0,
        1e-40,
        3.5,
        f32::NAN,
        f32::NEG_INFINITY,
        f32::INFINITY,
        1e30,
        -7.0,
        0.25,
    ];
    let want: [f32; 11] = [
        0.0,
        0.0,
        0.0,
        1e-40,
        3.5,
        f32::NAN,
        0.0,
        f32::INFINITY,
        1e30,
        0.0,
        0.25,
    ];
    let mut ws = Workspace::default();
    let y = spec.forward(&[1.0f32, 0.0], &x, x.len(), &mut ws).to_vec();
    for (i, (&g, &w)) in y.iter().zip(&want).enumerate() {
        if w.is_nan() {
            assert!(g.is_nan(), "relu({}) = {g}, want NaN", x[i]);
        } else {
            assert_eq!(
                g.to_bits(),
                w.to_bits(),
                "relu({}) = {g:e}, want {w:e}",
                x[i]
            );
        }
        let alone = spec.forward(&[1.0f32, 0.0], &x[i..i + 1], 1, &mut ws)[0];
        assert_eq!(alone.to_bits(), g.to_bits(), "relu({}) alone", x[i]);
    }
}
