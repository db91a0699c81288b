//! One chapter-2 spacecraft ADHDP step: the plant's RK4 step plus the critic's and actor's 30
//! epochs each (SPEC §3.1), as `rlscape train` runs it.

use criterion::{criterion_group, criterion_main, Criterion};
use rand::SeedableRng;

fn bench(c: &mut Criterion) {
    let cfg = agents::Config::from_toml(
        include_str!("../../../configs/ch2-adhdp-spacecraft.toml"),
        &[],
    )
    .unwrap();
    let plant = cfg.plant.clone();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    let mut learner = agents::adhdp::Learner::new(cfg.adhdp().unwrap(), &plant, &mut rng);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    // a state inside the limits, so the step is a regular (non-failure) one
    let x0 = vec![0.1, -0.05, 0.08, 0.01, 0.02, -0.01];
    let mut u0 = vec![0.0; 3];
    learner.act(&x0, &mut u0);
    c.bench_function("adhdp_ch2_spacecraft_step_30_epochs", |b| {
        b.iter(|| {
            let mut x = x0.clone();
            let o = plant.step(&mut x, &u0);
            let mut u = vec![0.0; 3];
            learner.act(&x, &mut u);
            std::hint::black_box(
                learner.update(&x0, &u0, o.cost, &x, &mut u, false, 1e-2, 1e-3, 1, &mut rng),
            )
        })
    });
}

/// One chapter-4 basic-variant step (2×64 hidden, Adam, clipping, one critic and one actor
/// update), the unit of the architecture's ≥ 100 000 steps/s target, with the networks in
/// `dtype`.
fn ch4_step(c: &mut Criterion, name: &str, dtype: &str) {
    let cfg = agents::Config::from_toml(
        include_str!("../../../configs/ch4-adhdp-basic.toml"),
        &[format!("adhdp.dtype=\"{dtype}\"")],
    )
    .unwrap();
    let plant = cfg.plant.clone();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    let mut learner = agents::adhdp::Learner::new(cfg.adhdp().unwrap(), &plant, &mut rng);
    let x0 = plant.initial_state();
    let mut u0 = vec![0.0; 3];
    learner.act(&x0, &mut u0);
    let mut step = 0;
    c.bench_function(name, |b| {
        b.iter(|| {
            step += 1;
            let mut x = x0.clone();
            let o = plant.step(&mut x, &u0);
            let mut u = vec![0.0; 3];
            learner.act(&x, &mut u);
            std::hint::black_box(learner.update(
                &x0, &u0, o.cost, &x, &mut u, false, 1e-3, 1e-4, step, &mut rng,
            ))
        })
    });
}

fn bench_ch4(c: &mut Criterion) {
    ch4_step(c, "adhdp_ch4_basic_step", "f64");
}

fn bench_ch4_f32(c: &mut Criterion) {
    ch4_step(c, "adhdp_ch4_basic_step_f32", "f32");
}

criterion_group!(benches, bench, bench_ch4, bench_ch4_f32);
criterion_main!(benches);
