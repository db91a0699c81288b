//! The chapter-4 switches of ADHDP (SPEC §3.1 ch.4) checked against their equations written out
//! by hand: the policy bootstrap with a target critic (eq. 4.11), cost scaling (eq. 4.8), the
//! Huber critic loss (eq. 4.9), Polyak averaging (eq. 4.7), target-policy smoothing's clipping
//! (eq. 4.10), the actor's freeze and delay, and gradient-norm clipping.

use agents::adhdp::Learner;
use agents::Config;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const BASE: &str = r#"
algorithm = "adhdp"
[plant]
preset = "spacecraft-quat-ch4"
[adhdp]
gamma = 0.9
form = "semi-gradient"
bootstrap = "policy"
critic_hidden = [3]
actor_hidden = [2]
hidden_activation = "bipolar"
init = "uniform"
init_bound = 0.7
critic_lr = 0.05
actor_lr = 0.02
"#;

fn config(sets: &[&str]) -> Config {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    Config::from_toml(BASE, &sets).unwrap()
}

fn bip(q: f64) -> f64 {
    (1.0 - (-q).exp()) / (1.0 + (-q).exp())
}

/// Critic [10, 3, 1]: J and ∂J/∂w in the flat layout (W1 [3, 10], b1 [3], W2 [1, 3], b2),
/// eq. A.1–A.3 and A.9/A.11 with the bias.
fn critic(w: &[f64], x: &[f64]) -> (f64, Vec<f64>) {
    let (n, h) = (x.len(), 3);
    let p: Vec<f64> = (0..h)
        .map(|i| bip((0..n).map(|j| w[i * n + j] * x[j]).sum::<f64>() + w[h * n + i]))
        .collect();
    let off = h * n + h;
    let j = (0..h).map(|i| w[off + i] * p[i]).sum::<f64>() + w[off + h];
    let mut g = vec![0.0; w.len()];
    for i in 0..h {
        let back = w[off + i] * 0.5 * (1.0 - p[i] * p[i]);
        for k in 0..n {
            g[i * n + k] = back * x[k];
        }
        g[h * n + i] = back;
        g[off + i] = p[i];
    }
    g[off + h] = 1.0;
    (j, g)
}

/// Actor [7, 2, 3]: u = 0.5·tanh(W2 bip(W1 x + b1) + b2) (eq. A.4–A.7, output scaled to u_max).
fn actor(w: &[f64], x: &[f64]) -> Vec<f64> {
    let (n, h, m) = (7, 2, 3);
    let g: Vec<f64> = (0..h)
        .map(|i| bip((0..n).map(|j| w[i * n + j] * x[j]).sum::<f64>() + w[h * n + i]))
        .collect();
    let off = h * n + h;
    (0..m)
        .map(|o| {
            0.5 * ((0..h).map(|i| w[off + o * h + i] * g[i]).sum::<f64>() + w[off + h * m + o])
                .tanh()
        })
        .collect()
}

fn state(rng: &mut ChaCha8Rng) -> Vec<f64> {
    let mut q: Vec<f64> = (0..4).map(|_| rng.gen_range(-1.0..1.0)).collect();
    let nq = q.iter().map(|v| v * v).sum::<f64>().sqrt();
    q.iter_mut().for_each(|v| *v /= nq);
    q.extend((0..3).map(|_| rng.gen_range(-0.5..0.5)));
    q
}

#[test]
fn one_critic_step_is_eq_4_8_to_4_11_and_the_target_follows_eq_4_7() {
    let cfg = config(&[
        "adhdp.target_tau=0.3",
        "adhdp.cost_divisor=10.0",
        "adhdp.critic_loss=\"huber\"",
        "adhdp.huber_kappa=1.0",
        "adhdp.actor_freeze_steps=5",
    ]);
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let mut l = Learner::new(cfg.adhdp().unwrap(), &cfg.plant, &mut rng);
    let (wc0, wa0) = (l.critic_weights().to_vec(), l.actor_weights().to_vec());
    assert_eq!(
        l.target_weights().unwrap(),
        &wc0[..],
        "the target starts at the critic"
    );
    let (x_prev, x) = (state(&mut rng), state(&mut rng));
    let u_prev = vec![0.3, -0.1, 0.45];
    let r = 70.0; // large: the Huber branch clips the error
    let mut u = vec![0.0; 3];
    l.act(&x, &mut u);
    {
        let lr = 0.05;
        let log = l.update(
            &x_prev, &u_prev, r, &x, &mut u, false, lr, 0.02, 1, &mut rng,
        );
        // eq. 4.11: y = c′ + γ·J̄(x′, π(x′)), c′ = c/10 (eq. 4.8), J̄ = the target critic (= w0)
        let ub = actor(&wa0, &x);
        let cat = |x: &[f64], u: &[f64]| x.iter().chain(u).copied().collect::<Vec<f64>>();
        let y = r / 10.0 + 0.9 * critic(&wc0, &cat(&x, &ub)).0;
        let (jp, grad) = critic(&wc0, &cat(&x_prev, &u_prev));
        let e = y - jp;
        assert!((log.td_error - e).abs() < 1e-12, "{} vs {e}", log.td_error);
        assert!(e.abs() > 1.0, "the test wants the clipped branch, e = {e}");
        assert!(
            (log.critic_loss - (e.abs() - 0.5)).abs() < 1e-12,
            "eq. 4.9 with κ = 1"
        );
        // Huber's gradient is clip(e, ±κ): w ← w + lr·clip(e)·∂J/∂w
        let g = e.clamp(-1.0, 1.0);
        for (k, (w1, (w0, d))) in l
            .critic_weights()
            .iter()
            .zip(wc0.iter().zip(&grad))
            .enumerate()
        {
            assert!((w1 - (w0 + lr * g * d)).abs() < 1e-13, "critic param {k}");
        }
        // eq. 4.7 after the gradient step
        for ((t, w0), w1) in l
            .target_weights()
            .unwrap()
            .iter()
            .zip(&wc0)
            .zip(l.critic_weights())
        {
            assert!((t - (0.7 * w0 + 0.3 * w1)).abs() < 1e-15);
        }
        for (a, b) in l.bootstrap_action().iter().zip(&ub) {
            assert!((a - b).abs() < 1e-14, "ũ = π(x′) without TPS");
        }
    }
    assert_eq!(
        l.actor_weights(),
        &wa0[..],
        "the actor is frozen for the first steps"
    );
}

#[test]
fn the_actor_waits_out_its_freeze_then_moves_every_k_steps() {
    let cfg = config(&["adhdp.actor_freeze_steps=2", "adhdp.actor_every=3"]);
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let mut l = Learner::new(cfg.adhdp().unwrap(), &cfg.plant, &mut rng);
    let mut moved = vec![];
    for step in 1..=9u64 {
        let (xp, x) = (state(&mut rng), state(&mut rng));
        let before = l.actor_weights().to_vec();
        let mut u = vec![0.0; 3];
        l.act(&x, &mut u);
        l.update(
            &xp,
            &[0.1, 0.2, -0.3],
            5.0,
            &x,
            &mut u,
            false,
            0.05,
            0.02,
            step,
            &mut rng,
        );
        if l.actor_weights() != before {
            moved.push(step);
        }
    }
    assert_eq!(moved, vec![3, 6, 9]);
}

#[test]
fn target_policy_smoothing_is_clipped_to_the_torque_bound() {
    let cfg = config(&["adhdp.tps_sigma=100.0"]);
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut l = Learner::new(cfg.adhdp().unwrap(), &cfg.plant, &mut rng);
    let (xp, x) = (state(&mut rng), state(&mut rng));
    let mut u = vec![0.0; 3];
    l.act(&x, &mut u);
    l.update(
        &xp, &[0.0; 3], 1.0, &x, &mut u, false, 0.05, 0.02, 1, &mut rng,
    );
    // σ = 100 · u_max: every component lands beyond the bound and is clipped to exactly ±0.5
    assert!(
        l.bootstrap_action().iter().all(|v| v.abs() == 0.5),
        "{:?}",
        l.bootstrap_action()
    );
}

/// Eq. 4.10 below the clip: ũ = clip(π(x) + σ·u_max·ξ, ±u_max), ξ the next three standard
/// normals of the update's ChaCha stream (drawn here from a copy of it), π by hand.
#[test]
fn target_policy_smoothing_scales_its_noise_by_the_torque_bound() {
    let sigma = 0.3;
    let cfg = config(&[&format!("adhdp.tps_sigma={sigma}")]);
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let mut l = Learner::new(cfg.adhdp().unwrap(), &cfg.plant, &mut rng);
    let (xp, x) = (state(&mut rng), state(&mut rng));
    let mut u = vec![0.0; 3];
    l.act(&x, &mut u);
    let pi = actor(&l.actor_weights(), &x);
    let mut copy = rng.clone();
    let xi: Vec<f64> = (0..3)
        .map(|_| rand_distr::Distribution::sample(&rand_distr::StandardNormal, &mut copy))
        .collect();
    l.update(
        &xp, &[0.0; 3], 1.0, &x, &mut u, false, 0.05, 0.02, 1, &mut rng,
    );
    let u_max = 0.5;
    let got = l.bootstrap_action();
    let mut inside = 0;
    for k in 0..3 {
        let want = (pi[k] + sigma * u_max * xi[k]).clamp(-u_max, u_max);
        assert!(
            (got[k] - want).abs() < 1e-14,
            "ũ{k}: {} vs {want} (π {}, ξ {})",
            got[k],
            pi[k],
            xi[k]
        );
        inside += usize::from(want.abs() < u_max);
    }
    // the noise's scale is seen, not only the clip: some components stay inside the bound
    assert!(inside > 0, "{got:?}");
}

#[test]
fn gradient_norm_clipping_bounds_each_update() {
    let cfg = config(&["adhdp.grad_clip=0.001", "adhdp.actor_freeze_steps=5"]);
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let mut l = Learner::new(cfg.adhdp().unwrap(), &cfg.plant, &mut rng);
    let w0 = l.critic_weights().to_vec();
    let (xp, x) = (state(&mut rng), state(&mut rng));
    let mut u = vec![0.0; 3];
    l.act(&x, &mut u);
    l.update(
        &xp,
        &[0.2, 0.2, 0.2],
        300.0,
        &x,
        &mut u,
        false,
        1.0,
        0.02,
        1,
        &mut rng,
    );
    let step: f64 = l
        .critic_weights()
        .iter()
        .zip(&w0)
        .map(|(a, b)| (a - b).powi(2))
        .sum::<f64>()
        .sqrt();
    // SGD with lr 1 moves by the clipped gradient: norm 0.001 (PyTorch's coefficient
    // max_norm / (norm + 1e-6) leaves it a hair under)
    assert!(step <= 0.001 && step > 0.001 * (1.0 - 1e-5), "{step}");
}

#[test]
fn chapter_4_switches_need_the_semi_gradient_form() {
    let e = Config::from_toml(
        BASE,
        &[
            "adhdp.form=\"thesis\"".into(),
            "adhdp.target_tau=0.005".into(),
        ],
    )
    .unwrap_err();
    assert!(e.0.contains("semi-gradient"), "{e}");
    let e = Config::from_toml(
        BASE,
        &[
            "adhdp.bootstrap=\"taken\"".into(),
            "adhdp.tps_sigma=0.05".into(),
        ],
    )
    .unwrap_err();
    assert!(e.0.contains("bootstrap"), "{e}");
    for preset in ["basic", "target", "stabilizers-tps", "stabilizers"] {
        let path = format!(
            "{}/../../configs/ch4-adhdp-{preset}.toml",
            env!("CARGO_MANIFEST_DIR")
        );
        Config::from_toml(&std::fs::read_to_string(path).unwrap(), &[]).unwrap();
    }
}
