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
        };
        ml.eval(&w, &mut Default::default())
    };
    let (l64, l32) = (loss(false), loss(true));
    // 256-term f32 dot products: relative error a few 1e-7 per output, on a loss ~0.3
    assert!((l32 - l64).abs() <= 1e-5 * l64, "{l32} vs {l64}");
    assert_ne!(l32, l64, "the f32 path must actually run in f32");
}
