//! `adhdp.dtype`: f32 networks train the same structure as f64 ones, a run in f32 repeats bit
//! for bit, and a bad value is a one-line error naming the field.

use agents::adhdp::{Dtype, Learner};
use agents::Config;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::sync::atomic::AtomicBool;

const CH4: &str = include_str!("../../../configs/ch4-adhdp-basic.toml");

fn config(text: &str, sets: &[&str]) -> Config {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    Config::from_toml(text, &sets).unwrap()
}

/// ‖a − b‖ / ‖b‖
fn rel(a: &[f64], b: &[f64]) -> f64 {
    let d: f64 = a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum();
    let n: f64 = b.iter().map(|y| y * y).sum();
    (d / n).sqrt()
}

#[test]
fn f32_and_f64_learners_agree_on_the_first_updates() {
    let c64 = config(CH4, &["adhdp.dtype=\"f64\""]);
    let c32 = config(CH4, &["adhdp.dtype=\"f32\""]);
    assert_eq!(
        (c64.adhdp().unwrap().dtype, c32.adhdp().unwrap().dtype),
        (Dtype::F64, Dtype::F32)
    );
    let plant = &c64.plant;
    let mut l64 = Learner::new(
        c64.adhdp().unwrap(),
        plant,
        &mut ChaCha8Rng::seed_from_u64(7),
    );
    let mut l32 = Learner::new(
        c32.adhdp().unwrap(),
        plant,
        &mut ChaCha8Rng::seed_from_u64(7),
    );
    // the same draws, rounded to f32
    let (c0, a0) = (l64.critic_weights(), l64.actor_weights());
    assert!(rel(&l32.critic_weights(), &c0) < 1e-7);
    assert!(rel(&l32.actor_weights(), &a0) < 1e-7);

    let mut x = plant.initial_state();
    let mut u = vec![0.0; 3];
    l64.act(&x, &mut u);
    let mut u32 = vec![0.0; 3];
    l32.act(&x, &mut u32);
    assert!(rel(&u32, &u) < 1e-6, "{u32:?} vs {u:?}");
    let (mut r1, mut r2) = (ChaCha8Rng::seed_from_u64(1), ChaCha8Rng::seed_from_u64(1));
    for step in 1..=3 {
        let (x_prev, u_prev) = (x.clone(), u.clone());
        let o = plant.step(&mut x, &u_prev);
        let (mut ua, mut ub) = (u.clone(), u.clone());
        let la = l64.update(
            &x_prev, &u_prev, o.cost, &x, &mut ua, false, 1e-3, 1e-4, step, &mut r1,
        );
        let lb = l32.update(
            &x_prev, &u_prev, o.cost, &x, &mut ub, false, 1e-3, 1e-4, step, &mut r2,
        );
        for (what, a, b) in [
            ("td_error", la.td_error, lb.td_error),
            ("critic_loss", la.critic_loss, lb.critic_loss),
            ("actor_signal", la.actor_signal, lb.actor_signal),
        ] {
            assert!(
                (a - b).abs() <= 1e-5 * a.abs(),
                "step {step} {what}: {b} vs {a}"
            );
        }
        assert!(rel(&ub, &ua) < 1e-5, "step {step} π(x): {ub:?} vs {ua:?}");
        u = ua;
    }
    // what the three updates moved, not the weights themselves (those agree trivially)
    let moved =
        |w: Vec<f64>, w0: &[f64]| -> Vec<f64> { w.iter().zip(w0).map(|(a, b)| a - b).collect() };
    let (dc64, dc32) = (
        moved(l64.critic_weights(), &c0),
        moved(l32.critic_weights(), &c0),
    );
    let (da64, da32) = (
        moved(l64.actor_weights(), &a0),
        moved(l32.actor_weights(), &a0),
    );
    assert!(dc64.iter().any(|d| *d != 0.0) && da64.iter().any(|d| *d != 0.0));
    assert!(
        rel(&dc32, &dc64) < 1e-4,
        "critic steps: {}",
        rel(&dc32, &dc64)
    );
    assert!(
        rel(&da32, &da64) < 1e-4,
        "actor steps: {}",
        rel(&da32, &da64)
    );
}

fn train(cfg: &Config) -> (tempfile::TempDir, agents::Outcome) {
    let t = tempfile::tempdir().unwrap();
    let w = run::RunWriter::create(&t.path().join("run"), cfg.header()).unwrap();
    let o = agents::train(cfg, w, &AtomicBool::new(false), &mut |_| {}).unwrap();
    (t, o)
}

#[test]
fn an_f32_run_repeats_bit_for_bit() {
    let cfg = config(
        CH4,
        &[
            "adhdp.dtype=\"f32\"",
            "adhdp.episodes=3",
            "record.reference_episodes=[2]",
            "seed=5",
        ],
    );
    let (ta, a) = train(&cfg);
    let (tb, b) = train(&cfg);
    assert!(a.total_steps > 200, "{} steps", a.total_steps);
    assert_eq!(a.total_steps, b.total_steps);
    assert_eq!(a.critic, b.critic);
    assert_eq!(a.actor, b.actor);
    for f in [
        "snapshots.safetensors",
        "steps.zst",
        "episodes.csv",
        "reference/final.safetensors",
        "reference/episode-2.safetensors",
        "trace.safetensors",
    ] {
        let read = |t: &tempfile::TempDir| std::fs::read(t.path().join("run").join(f)).unwrap();
        assert!(read(&ta) == read(&tb), "{f} differs between two runs");
    }
    // the run files hold f64 values that are f32 ones widened
    assert!(a.critic.iter().all(|&w| (w as f32) as f64 == w));
}

#[test]
fn a_bad_dtype_names_the_field() {
    let e = Config::from_toml(CH4, &["adhdp.dtype=\"f16\"".to_string()]).unwrap_err();
    let msg = e.to_string();
    assert!(!msg.contains('\n'), "{msg}");
    assert!(
        msg.contains("dtype") && msg.contains("f32") && msg.contains("f64"),
        "{msg}"
    );
    // the chapter-2 presets stay in f64 (their results are pinned bit for bit)
    let ch2 = config(
        include_str!("../../../configs/ch2-adhdp-spacecraft.toml"),
        &[],
    );
    assert_eq!(ch2.adhdp().unwrap().dtype, Dtype::F64);
}
