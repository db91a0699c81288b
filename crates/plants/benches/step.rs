//! One RK4 `Plant::step` (dynamics + cost + failure test) of `spacecraft-euler` and
//! `spacecraft-quat-ch4`, plus the cart-poles. Run:
//! `cargo bench -p plants -- --warm-up-time 1 --measurement-time 3`.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use plants::Plant;

fn bench_step(c: &mut Criterion) {
    for (name, x0, u) in [
        (
            "spacecraft-euler",
            vec![0.1, -0.1, 0.1, 0.01, 0.02, -0.01],
            vec![0.1, -0.2, 0.05],
        ),
        (
            "spacecraft-quat-ch4",
            vec![0.98, 0.15, -0.08, 0.03, 0.01, 0.02, -0.01],
            vec![0.1, -0.2, 0.05],
        ),
        ("cartpole-discrete", vec![0.01, 0.0, 0.0, 0.0], vec![0.3]),
        ("cartpole-continuous", vec![0.01, 0.0, 0.0, 0.0], vec![0.3]),
    ] {
        let plant = Plant::preset(name).unwrap();
        let mut x = x0.clone();
        c.bench_function(&format!("step/{name}"), |b| {
            b.iter(|| {
                // restart from x0 now and then so the state stays in range
                x.copy_from_slice(&x0);
                black_box(plant.step(black_box(&mut x), black_box(&u)))
            })
        });
    }
}

criterion_group!(benches, bench_step);
criterion_main!(benches);
