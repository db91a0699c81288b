//! Throughput of the two shapes that matter: a batch-1 actor/critic step (RL hot loop) and a
//! batch-256 forward of the large critic (loss-landscape grids).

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
}

criterion_group!(benches, bench);
criterion_main!(benches);
