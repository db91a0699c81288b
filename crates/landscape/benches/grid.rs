//! 51×51 critic-match-loss grids: the chapter-2 spacecraft critic on one 100 s episode, and the
//! SAC-sized critic (10-256-256-1 ReLU, 64 samples) that the architecture's PyTorch peer
//! figures refer to, SB3's twin critics on Pendulum-v1 (benches/peers/py_landscape.py), and SB3
//! PPO's default value network over its 2048-step rollout (benches/peers/value_landscape_vmap.py).

use criterion::{criterion_group, criterion_main, Criterion};
use landscape::grid::{axis, eval_grid, MatchLoss};
use nn::{Activation, MlpSpec};
use rand::{Rng, SeedableRng};

fn grid(c: &mut Criterion, name: &str, spec: MlpSpec, batch: usize, f32: bool, critics: usize) {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    let p = spec.n_params() * critics;
    let center: Vec<f64> = (0..critics)
        .flat_map(|_| spec.init_pytorch(&mut rng))
        .collect();
    let delta: Vec<f64> = (0..p).map(|_| rng.gen_range(-0.01..0.01)).collect();
    let eta: Vec<f64> = (0..p).map(|_| rng.gen_range(-0.01..0.01)).collect();
    let inputs: Vec<f64> = (0..batch * spec.n_inputs())
        .map(|_| rng.gen_range(-1.0..1.0))
        .collect();
    let targets: Vec<f64> = (0..batch).map(|_| rng.gen_range(-1.0..1.0)).collect();
    let ml = MatchLoss {
        spec: &spec,
        inputs,
        targets,
        f32,
        critics,
        coefficient: if critics == 1 { 1.0 } else { 0.5 },
        penalty: Default::default(),
    };
    let (a, b) = (axis(1.0, 51), axis(1.0, 51));
    c.bench_function(name, |bch| {
        bch.iter(|| std::hint::black_box(eval_grid(&ml, &center, &delta, &eta, &a, &b, &|| {})))
    });
}

fn bench(c: &mut Criterion) {
    let tanh = |layers| MlpSpec {
        layers,
        hidden_activation: Activation::Tanh,
        output_activation: Activation::Identity,
        output_scale: 1.0,
    };
    grid(
        c,
        "grid_51x51_ch2_spacecraft_critic_9_10_1_batch_2000",
        tanh(vec![9, 10, 1]),
        2000,
        false,
        1,
    );
    let relu = MlpSpec {
        layers: vec![10, 256, 256, 1],
        hidden_activation: Activation::Relu,
        output_activation: Activation::Identity,
        output_scale: 1.0,
    };
    grid(
        c,
        "grid_51x51_sac_critic_10_256_256_1_batch_64",
        relu.clone(),
        64,
        false,
        1,
    );
    grid(
        c,
        "grid_51x51_sac_critic_10_256_256_1_batch_64_f32",
        relu,
        64,
        true,
        1,
    );
    // SB3's SAC on Pendulum-v1: twin 4-256-256-1 critics, SB3's loss ½·Σ MSE, f32
    grid(
        c,
        "grid_51x51_sb3_twin_critics_4_256_256_1_batch_64_f32",
        MlpSpec {
            layers: vec![4, 256, 256, 1],
            hidden_activation: Activation::Relu,
            output_activation: Activation::Identity,
            output_scale: 1.0,
        },
        64,
        true,
        2,
    );
}

/// SB3 PPO's value function on Pendulum-v1: 3-64-64-1 tanh, f32, V(s) against the rollout's
/// returns (issue 32's ≤ 1 s and ≥ 3× `torch.func.vmap`).
fn ppo_value(c: &mut Criterion) {
    let tanh = MlpSpec {
        layers: vec![3, 64, 64, 1],
        hidden_activation: Activation::Tanh,
        output_activation: Activation::Identity,
        output_scale: 1.0,
    };
    grid(
        c,
        "grid_51x51_sb3_ppo_value_3_64_64_1_batch_2048_f32",
        tanh,
        2048,
        true,
        1,
    );
}

criterion_group! { name = benches; config = Criterion::default().sample_size(10); targets = bench, ppo_value }
criterion_main!(benches);
