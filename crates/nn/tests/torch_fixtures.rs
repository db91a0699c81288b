//! The MLP, losses and Adam against values PyTorch computed in float64
//! (tests/fixtures/torch, described by its INDEX.json).

mod common;

use common::{assert_close, fixture, spec};
use nn::{huber, mse, Activation, Adam, MlpSpec, Workspace};

const REL: f64 = 1e-10;
const FLOOR: f64 = 1e-14;

/// Forward, MSE, and both VJPs of one fixture net against PyTorch's autograd.
fn check_mlp(name: &str, spec: MlpSpec) {
    let f = fixture(name);
    let (params, x, target) = (&f["params"], &f["x"], &f["target"]);
    let batch = x.len() / spec.n_inputs();
    assert_eq!(params.len(), spec.n_params());
    let mut ws = Workspace::default();
    let y = spec.forward(params, x, batch, &mut ws).to_vec();
    assert_close(&format!("{name} y"), &y, &f["y"], REL, FLOOR);

    let mut grad_y = vec![0.0; y.len()];
    let loss = mse(&y, target, &mut grad_y);
    assert_close(&format!("{name} loss"), &[loss], &f["loss"], REL, 0.0);

    let mut gp = vec![f64::NAN; params.len()];
    let mut gx = vec![f64::NAN; x.len()];
    spec.vjp(params, &mut ws, &grad_y, Some(&mut gp), Some(&mut gx));
    assert_close(
        &format!("{name} grad_params"),
        &gp,
        &f["grad_params"],
        REL,
        FLOOR,
    );
    assert_close(&format!("{name} grad_x"), &gx, &f["grad_x"], REL, FLOOR);

    // Only one of the two outputs requested: the other path must not be needed for it.
    let mut gp2 = vec![0.0; params.len()];
    spec.vjp(params, &mut ws, &grad_y, Some(&mut gp2), None);
    assert_close(
        &format!("{name} grad_params only"),
        &gp2,
        &f["grad_params"],
        REL,
        FLOOR,
    );
    let mut gx2 = vec![0.0; x.len()];
    spec.vjp(params, &mut ws, &grad_y, None, Some(&mut gx2));
    assert_close(
        &format!("{name} grad_x only"),
        &gx2,
        &f["grad_x"],
        REL,
        FLOOR,
    );

    // Batch sizes that are not a multiple of the kernels' sample block, through a workspace
    // that already holds a larger batch.
    for b in [1, 3, 7] {
        let n_in = spec.n_inputs();
        let n_out = spec.n_outputs();
        let yb = spec.forward(params, &x[..b * n_in], b, &mut ws);
        assert_close(
            &format!("{name} y[..{b}]"),
            yb,
            &f["y"][..b * n_out],
            REL,
            FLOOR,
        );
    }
}

#[test]
fn tanh_10_64_64_1() {
    check_mlp(
        "mlp_tanh_10_64_64_1",
        spec(&[10, 64, 64, 1], Activation::Tanh, Activation::Identity),
    );
}

#[test]
fn relu_10_256_256_1() {
    nn::testing::assert_packed_kernels_when_asked();
    check_mlp(
        "mlp_relu_10_256_256_1",
        spec(&[10, 256, 256, 1], Activation::Relu, Activation::Identity),
    );
}

/// The SAC-sized net is the one whose products are large enough for the packed kernels: the
/// same check on our AVX2 compilation (`RLSCAPE_GEMM=packed`).
#[test]
fn relu_10_256_256_1_on_packed_kernels() {
    nn::testing::rerun_on_packed_kernels("relu_10_256_256_1");
}

#[test]
fn tanh_7_64_64_3_tanh_output() {
    check_mlp(
        "mlp_tanh_7_64_64_3_tanhout",
        spec(&[7, 64, 64, 3], Activation::Tanh, Activation::Tanh),
    );
}

#[test]
fn huber_critic() {
    let f = fixture("huber_critic");
    let spec = spec(&[10, 64, 64, 1], Activation::Tanh, Activation::Identity);
    let (params, x) = (&f["params"], &f["x"]);
    let mut ws = Workspace::default();
    let y = spec.forward(params, x, x.len() / 10, &mut ws).to_vec();
    let mut grad_y = vec![0.0; y.len()];
    let loss = huber(&y, &f["target"], 1.0, &mut grad_y);
    assert_close("huber loss", &[loss], &f["loss"], REL, 0.0);
    // The fixture must exercise both branches, or the test could not tell them apart.
    let d: Vec<f64> = y
        .iter()
        .zip(&f["target"])
        .map(|(a, b)| (a - b).abs())
        .collect();
    assert!(
        d.iter().any(|&d| d < 1.0) && d.iter().any(|&d| d > 1.0),
        "{d:?}"
    );
    let mut gp = vec![0.0; params.len()];
    spec.vjp(params, &mut ws, &grad_y, Some(&mut gp), None);
    assert_close("huber grad_params", &gp, &f["grad_params"], REL, FLOOR);
}

#[test]
fn adam_5_steps() {
    let f = fixture("adam_5_steps");
    let spec = spec(&[10, 64, 64, 1], Activation::Tanh, Activation::Identity);
    let (x, target) = (&f["x"], &f["target"]);
    let mut params = f["params_before"].clone();
    let mut opt = Adam::new(params.len(), 3e-4);
    let mut ws = Workspace::default();
    let mut grad_y = vec![0.0; target.len()];
    let mut gp = vec![0.0; params.len()];
    let mut losses = Vec::new();
    for _ in 0..5 {
        let y = spec.forward(&params, x, x.len() / 10, &mut ws);
        losses.push(mse(y, target, &mut grad_y));
        spec.vjp(&params, &mut ws, &grad_y, Some(&mut gp), None);
        opt.step(&mut params, &gp);
    }
    assert_eq!(opt.t, 5);
    assert_close("adam losses", &losses, &f["losses"], REL, 0.0);
    assert_close(
        "adam params_after_5",
        &params,
        &f["params_after_5"],
        REL,
        FLOOR,
    );
}

/// f32 is what a fast run would use: it must still reproduce PyTorch's float64 outputs to
/// single-precision accuracy.
#[test]
fn f32_forward_matches_f64_reference() {
    let f = fixture("mlp_tanh_7_64_64_3_tanhout");
    let spec = spec(&[7, 64, 64, 3], Activation::Tanh, Activation::Tanh);
    let p32: Vec<f32> = f["params"].iter().map(|&v| v as f32).collect();
    let x32: Vec<f32> = f["x"].iter().map(|&v| v as f32).collect();
    let mut ws = Workspace::default();
    let y32: Vec<f64> = spec
        .forward(&p32, &x32, x32.len() / 7, &mut ws)
        .iter()
        .map(|&v| v as f64)
        .collect();
    assert_close("f32 y", &y32, &f["y"], 1e-5, 1e-6);
}
