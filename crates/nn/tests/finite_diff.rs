//! Both vector–Jacobian products against central finite differences of the forward pass, for
//! every activation and an output scale ≠ 1.

use nn::{Activation, MlpSpec, Workspace};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const H: f64 = 1e-6;
/// Central differences at h = 1e-6 are good to ~1e-10 here; a wrong derivative is off by O(0.1).
const TOL: f64 = 1e-7;

/// J(p, x) = Σ grad_out · forward(p, x).
fn objective(spec: &MlpSpec, p: &[f64], x: &[f64], batch: usize, g: &[f64]) -> f64 {
    let mut ws = Workspace::default();
    spec.forward(p, x, batch, &mut ws)
        .iter()
        .zip(g)
        .map(|(y, g)| y * g)
        .sum()
}

fn central_diff(f: impl Fn(&[f64]) -> f64, at: &[f64]) -> Vec<f64> {
    let mut v = at.to_vec();
    (0..at.len())
        .map(|i| {
            v[i] = at[i] + H;
            let up = f(&v);
            v[i] = at[i] - H;
            let down = f(&v);
            v[i] = at[i];
            (up - down) / (2.0 * H)
        })
        .collect()
}

fn check(hidden: Activation, output: Activation, output_scale: f64, seed: u64) {
    let spec = MlpSpec {
        layers: vec![3, 11, 9, 2],
        hidden_activation: hidden,
        output_activation: output,
        output_scale,
    };
    // Batch 6 and widths 11, 9: the kernels' 4-sample blocks and 4 × 8 tiles, each with
    // leftovers.
    let batch = 6;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let p: Vec<f64> = spec.init_uniform(&mut rng, 0.9);
    let x: Vec<f64> = (0..batch * 3).map(|_| rng.gen_range(-1.5..1.5)).collect();
    let g: Vec<f64> = (0..batch * 2).map(|_| rng.gen_range(-1.0..1.0)).collect();

    let mut ws = Workspace::default();
    spec.forward(&p, &x, batch, &mut ws);
    let mut gp = vec![f64::NAN; p.len()];
    let mut gx = vec![f64::NAN; x.len()];
    spec.vjp(&p, &mut ws, &g, Some(&mut gp), Some(&mut gx));

    let fd_p = central_diff(|p| objective(&spec, p, &x, batch, &g), &p);
    let fd_x = central_diff(|x| objective(&spec, &p, x, batch, &g), &x);
    let what = format!("{hidden:?}/{output:?} scale {output_scale}");
    for (name, an, fd) in [("params", &gp, &fd_p), ("x", &gx, &fd_x)] {
        assert!(
            fd.iter().any(|v| v.abs() > 1e-3),
            "{what} {name}: degenerate test"
        );
        for (i, (a, f)) in an.iter().zip(fd).enumerate() {
            assert!(
                (a - f).abs() <= TOL * (1.0 + f.abs()),
                "{what} d/d{name}[{i}]: {a} vs fd {f}"
            );
        }
    }
}

#[test]
fn tanh() {
    check(Activation::Tanh, Activation::Tanh, 1.0, 1);
    check(Activation::Tanh, Activation::Identity, 2.5, 2);
}

#[test]
fn relu() {
    check(Activation::Relu, Activation::Relu, 1.0, 3);
    check(Activation::Relu, Activation::Identity, 0.3, 4);
}

#[test]
fn identity() {
    check(Activation::Identity, Activation::Identity, -1.7, 5);
}

#[test]
fn bipolar() {
    check(Activation::Bipolar, Activation::Bipolar, 1.0, 6);
    check(Activation::Bipolar, Activation::Bipolar, 3.0, 7);
    check(Activation::Tanh, Activation::Bipolar, 0.5, 8);
}
