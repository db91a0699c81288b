//! One SAC env step of the architecture's benchmark: the stochastic action, the chapter-3
//! spacecraft's RK4 step, the buffer write and one gradient step (2×256 networks, batch 256,
//! f32), as `rlscape train configs/ch3-sac-spacecraft.toml` runs it after learning starts.

use agents::sac::{Agent, ReplayBuffer};
use criterion::{criterion_group, criterion_main, Criterion};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn bench(c: &mut Criterion) {
    let cfg = agents::Config::from_toml(
        include_str!("../../../configs/ch3-sac-spacecraft.toml"),
        &[],
    )
    .unwrap();
    let (s, plant) = (cfg.sac().unwrap(), &cfg.plant);
    let (n, m) = (plant.state_dim(), plant.action_dim());
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let mut agent = Agent::<f32>::new(s, n, m, &mut rng);
    let mut buf = ReplayBuffer::<f32>::new(s.buffer_size, n, m);
    // a buffer of 2000 transitions of the random policy, as after learning starts
    let mut x = plant.initial_state();
    let (mut a, mut u) = (vec![0.0; m], vec![0.0; m]);
    for t in 0..2000 {
        agent.act(&x, &mut rng, &mut a);
        u.iter_mut()
            .zip(&a)
            .for_each(|(u, a)| *u = a * plant.action_bound());
        let prev = x.clone();
        let o = plant.step(&mut x, &u);
        buf.push(&prev, &a, -o.cost, &x, o.failed);
        if (t + 1) % plant.max_steps() == 0 {
            x = plant.initial_state();
        }
    }
    c.bench_function("sac_env_step_2x256_batch256_f32", |b| {
        b.iter(|| {
            agent.act(&x, &mut rng, &mut a);
            u.iter_mut()
                .zip(&a)
                .for_each(|(u, a)| *u = a * plant.action_bound());
            let prev = x.clone();
            let o = plant.step(&mut x, &u);
            buf.push(&prev, &a, -o.cost, &x, o.failed);
            std::hint::black_box(agent.gradient_step(&buf, s, &mut rng))
        })
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = bench
}
criterion_main!(benches);
