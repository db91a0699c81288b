//! The PPO trainer against SB3's semantics and the recording contract (docs/run-format.md, the
//! rollout batch): SB3's orthogonal init; a short spacecraft run read back — a snapshot before
//! and after every update at the same step, the rollout batches rebuilt from the file by hand
//! (V and log π of the before-update snapshot, SB3's GAE recurrence with its time-limit
//! bootstrap, returns = advantages + values, the one-step targets), the step log's TD residual;
//! the same bits with 1 or 2 threads; a diverging run marked, not panicked; the config's errors.

use agents::ppo::{orthogonal, Ppo, PpoConfig};
use agents::Config;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::sync::atomic::AtomicBool;

const SPACECRAFT: &str = include_str!("../../../configs/ch3-ppo-spacecraft.toml");
const CARTPOLE: &str = include_str!("../../../configs/ch3-ppo-cartpole.toml");

fn run_config(text: &str, sets: &[&str]) -> Config {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    Config::from_toml(text, &sets).unwrap()
}

fn config_error(text: &str, sets: &[&str]) -> String {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    Config::from_toml(text, &sets).unwrap_err().0
}

fn train_to(cfg: &Config, dir: &std::path::Path) -> agents::Outcome {
    let w = run::RunWriter::create(dir, cfg.header()).unwrap();
    agents::train(cfg, w, &AtomicBool::new(false), &mut |_| {}).unwrap()
}

/// W·Wᵀ (wide or square) or Wᵀ·W (tall) = gain²·I: torch's `orthogonal_` result.
fn assert_orthogonal(w: &[f64], out: usize, inp: usize, gain: f64) {
    let k = out.min(inp);
    for i in 0..k {
        for j in 0..k {
            let dot: f64 = if out <= inp {
                (0..inp).map(|c| w[i * inp + c] * w[j * inp + c]).sum()
            } else {
                (0..out).map(|r| w[r * inp + i] * w[r * inp + j]).sum()
            };
            let want = if i == j { gain * gain } else { 0.0 };
            assert!(
                (dot - want).abs() < 1e-12,
                "[{out}×{inp}] gain {gain}: ({i},{j}) = {dot}"
            );
        }
    }
}

#[test]
fn init_is_sb3s_orthogonal_with_its_gains_and_zero_biases() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for (out, inp) in [(64, 7), (3, 64), (64, 64), (1, 64)] {
        assert_orthogonal(&orthogonal(out, inp, 1.7, &mut rng), out, inp, 1.7);
    }
    let ppo = Ppo::new(7, 3, &[64, 64], &[64, 64]);
    let th = ppo.init(-0.5, &mut rng);
    let (pi, log_std, vf) = ppo.split(&th);
    assert_eq!(log_std, &[-0.5; 3]);
    let s2 = 2f64.sqrt();
    for (spec, w, gains) in [(&ppo.pi, pi, [s2, s2, 0.01]), (&ppo.vf, vf, [s2, s2, 1.0])] {
        for (l, r) in spec.layer_ranges().iter().enumerate() {
            assert_orthogonal(&w[r.weight.clone()], r.n_out, r.n_in, gains[l]);
            assert!(w[r.bias.clone()].iter().all(|&b| b == 0.0));
        }
    }
}

/// A tiny MLP forward (tanh hidden, linear out) on a snapshot row, written here so the
/// rebuilt values do not come from the trainer's code.
fn mlp(layers: &[usize], w: &[f64], x: &[f64]) -> Vec<f64> {
    let mut h = x.to_vec();
    let mut off = 0;
    for (l, win) in layers.windows(2).enumerate() {
        let (i, o) = (win[0], win[1]);
        let (wt, b) = (&w[off..off + i * o], &w[off + i * o..off + i * o + o]);
        off += i * o + o;
        h = (0..o)
            .map(|r| {
                let z = b[r] + (0..i).map(|c| wt[r * i + c] * h[c]).sum::<f64>();
                if l + 2 < layers.len() {
                    z.tanh()
                } else {
                    z
                }
            })
            .collect();
    }
    h
}

fn close(what: &str, got: f64, want: f64, tol: f64) {
    assert!(
        (got - want).abs() <= tol * want.abs().max(1.0),
        "{what}: {got} vs {want}"
    );
}

/// 5 rollouts of 256 on the spacecraft, in f64; the spacecraft's 500-step episodes end by the
/// time limit inside rollouts 2 and 4, so the SB3 bootstrap is exercised.
#[test]
fn a_short_run_records_sb3s_rollouts_and_a_snapshot_either_side_of_each_update() {
    let cfg = run_config(
        SPACECRAFT,
        &[
            "ppo.total_steps=1280",
            "ppo.n_steps=256",
            "ppo.n_epochs=2",
            "ppo.dtype=\"f64\"",
            "ppo.reference_steps=[300, 1000]",
        ],
    );
    let dir = tempfile::tempdir().unwrap();
    let out = train_to(&cfg, dir.path());
    assert_eq!(out.total_steps, 1280);
    let run = run::Run::open(dir.path()).unwrap();
    assert_eq!(run.manifest.status, run::Status::Complete);
    // snapshot 0, then before/after pairs at every rollout's end
    let want: Vec<u64> = std::iter::once(0)
        .chain((1..=5).flat_map(|k| [256 * k, 256 * k]))
        .collect();
    assert_eq!(run.step, want);
    for k in 0..5 {
        let (b, a) = (1 + 2 * k, 2 + 2 * k);
        assert_ne!(
            run.actor.row(b),
            run.actor.row(a),
            "update {k} moved the policy"
        );
        assert_ne!(
            run.critic.row(b),
            run.critic.row(a),
            "update {k} moved the value net"
        );
        if k > 0 {
            assert_eq!(
                run.actor.row(b),
                run.actor.row(a - 2),
                "no update inside a rollout"
            );
        }
    }
    let mut refs = run.manifest.references.clone();
    refs.sort();
    assert_eq!(refs, ["final", "step-1024", "step-512"]);
    let (n, m, gamma, lambda) = (7, 3, 0.99, 0.95);
    let pi_layers = [7, 64, 64, 3];
    let vf_layers = [7, 64, 64, 1];
    let steps = run.steps().unwrap();
    for label in ["step-512", "step-1024", "final"] {
        let b = run.reference(label).unwrap();
        let step = b.step.unwrap();
        assert_eq!(
            step,
            if label == "final" {
                1280
            } else {
                label[5..].parse().unwrap()
            }
        );
        let k = run.snapshot_of_step(step).unwrap();
        assert_eq!(k % 2, 1, "{label} names the before-update snapshot");
        let (actor, critic) = (run.actor.row(k), run.critic.row(k));
        let ro = b.rollout.as_ref().unwrap();
        assert_eq!(b.len(), 256);
        let log_std = &actor[actor.len() - m..];
        let v = |x: &[f64]| mlp(&vf_layers, critic, x)[0];
        for i in 0..256 {
            let s = &b.states[i * n..(i + 1) * n];
            let s2 = &b.next_states[i * n..(i + 1) * n];
            let a = &b.actions[i * m..(i + 1) * m];
            close("old value", ro.old_values[i], v(s), 1e-10);
            let mu = mlp(&pi_layers, &actor[..actor.len() - m], s);
            let lp: f64 = (0..m)
                .map(|j| {
                    let z = (a[j] - mu[j]) / log_std[j].exp();
                    -0.5 * z * z - log_std[j] - 0.5 * (2.0 * std::f64::consts::PI).ln()
                })
                .sum();
            close("old log π", ro.old_log_probs[i], lp, 1e-10);
            close(
                "return",
                ro.returns[i],
                ro.advantages[i] + ro.old_values[i],
                1e-12,
            );
            assert_eq!(b.dones[i], 0.0, "the spacecraft does not fail here");
            close(
                "td target",
                b.td_targets[i],
                b.costs[i] + gamma * v(s2),
                1e-10,
            );
            // the step log's δ = r + γ(1 − d)V(s′) − V(s) of the same value net
            let row = &steps[(step as usize - 256) + i];
            assert_eq!(row.step, step - 255 + i as u64);
            close(
                "logged δ",
                row.td_error,
                b.td_targets[i] - ro.old_values[i],
                1e-10,
            );
            close("logged cost", row.cost, -b.costs[i], 1e-12);
            // SB3's GAE, one row from the next: a truncation (the next row starts an episode,
            // this one is not terminal) bootstraps γ·V(s′) into the reward and cuts the trace
            if i + 1 < 256 {
                let cut = ro.episode_starts[i + 1];
                let r = b.costs[i] + if cut == 1.0 { gamma * v(s2) } else { 0.0 };
                let delta = r + gamma * ro.old_values[i + 1] * (1.0 - cut) - ro.old_values[i];
                let a = delta + gamma * lambda * (1.0 - cut) * ro.advantages[i + 1];
                close("GAE", ro.advantages[i], a, 1e-9);
            }
        }
        // rollout 1 of `step-512` holds the first time-limit end (step 500 = row 243)
        if label == "step-512" {
            assert_eq!(ro.episode_starts[244], 1.0);
            assert_eq!(ro.episode_starts.iter().sum::<f64>(), 1.0);
        }
    }
    // the first rollout's rows carry no update (NaN losses), the later ones the update's means
    assert!(steps[..256].iter().all(|r| r.critic_loss.is_nan()));
    assert!(steps[256..]
        .iter()
        .all(|r| r.critic_loss.is_finite() && r.actor_signal.is_finite()));
    assert!(run.manifest.analysis.validate().is_ok());
}

/// Same seed, same bits — with 1 or 2 threads.
#[test]
fn threads_do_not_change_bits() {
    let cfg = run_config(
        SPACECRAFT,
        &[
            "ppo.total_steps=512",
            "ppo.n_steps=256",
            "ppo.reference_steps=[]",
        ],
    );
    let snaps: Vec<Vec<u8>> = [1, 2]
        .into_iter()
        .map(|threads| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let dir = tempfile::tempdir().unwrap();
            pool.install(|| train_to(&cfg, dir.path()));
            std::fs::read(dir.path().join("snapshots.safetensors")).unwrap()
        })
        .collect();
    assert_eq!(snaps[0], snaps[1]);
}

/// A learning rate far too large drives the weights past the divergence threshold: the run is
/// marked diverged at a rollout's end, its snapshots stay finite and end at the last finite
/// (before-update) one, and `final` is that rollout.
#[test]
fn a_diverging_run_is_marked_and_stays_analysable() {
    let cfg = run_config(
        CARTPOLE,
        &[
            "ppo.total_steps=4096",
            "ppo.n_steps=512",
            "ppo.learning_rate=5.0",
            "ppo.divergence_threshold=20",
            "ppo.reference_steps=[]",
        ],
    );
    let dir = tempfile::tempdir().unwrap();
    train_to(&cfg, dir.path());
    let run = run::Run::open(dir.path()).unwrap();
    assert_eq!(run.manifest.status, run::Status::Diverged);
    let at = run.manifest.diverged_at_step.unwrap();
    assert_eq!(*run.step.last().unwrap(), at);
    assert!(run.actor.data.iter().all(|v| v.is_finite()));
    let b = run.reference("final").unwrap();
    assert_eq!(b.step, Some(at));
    assert!(b.rollout.is_some());
}

#[test]
fn config_errors_name_the_field() {
    for (set, want) in [
        ("ppo.clip_range=-0.1", "ppo.clip_range = -0.1 must be > 0"),
        ("ppo.gae_lambda=1.5", "ppo.gae_lambda = 1.5 must be in [0, 1]"),
        ("ppo.n_epochs=0", "ppo.n_epochs must be at least 1"),
        (
            "ppo.batch_size=4096",
            "ppo.batch_size = 4096 is larger than n_steps = 2048; a minibatch is part of one rollout",
        ),
        ("ppo.clip_range_vf=0", "ppo.clip_range_vf = 0 must be > 0"),
    ] {
        assert_eq!(config_error(SPACECRAFT, &[set]), want);
    }
    assert!(config_error(SPACECRAFT, &["ppo.lr=1"]).starts_with("ppo"));
    assert_eq!(
        config_error(CARTPOLE, &["plant.preset=\"cartpole-discrete\""]),
        "plant.preset: PPO needs a continuous action; use cartpole-continuous or a spacecraft"
    );
}

/// The configs hold SB3's PPO defaults, and the analysis section they give says SB3's losses.
#[test]
fn the_configs_are_sb3s_defaults() {
    let d = PpoConfig::default();
    for text in [SPACECRAFT, CARTPOLE] {
        let cfg = run_config(text, &[]);
        let s: &PpoConfig = cfg.algorithm.settings().unwrap();
        let same = PpoConfig {
            total_steps: d.total_steps,
            reference_steps: d.reference_steps.clone(),
            ..s.clone()
        };
        assert_eq!(same, d);
    }
    assert_eq!(
        (
            d.n_steps,
            d.batch_size,
            d.n_epochs,
            d.learning_rate,
            d.gamma,
            d.gae_lambda
        ),
        (2048, 64, 10, 3e-4, 0.99, 0.95)
    );
    assert_eq!(
        (
            d.clip_range,
            d.clip_range_vf,
            d.normalize_advantage,
            d.ent_coef,
            d.vf_coef
        ),
        (0.2, None, true, 0.0, 0.5)
    );
    assert_eq!(
        (d.max_grad_norm, d.adam_eps, d.log_std_init),
        (0.5, 1e-5, 0.0)
    );
    assert_eq!(
        (d.pi_arch.clone(), d.vf_arch.clone()),
        (vec![64, 64], vec![64, 64])
    );
    let a = run_config(SPACECRAFT, &["ppo.clip_range_vf=0.3"]).analysis();
    assert_eq!(
        a.critic_loss.value_clip,
        Some(run::ValueClip {
            range: 0.3,
            pessimistic: false
        })
    );
    assert_eq!(
        a.networks.actor.n_params(),
        a.networks.actor.mlp.n_params() + 3
    );
}

/// Stopped at step 1000 (set from the progress report): inside the fourth rollout of 256 the
/// run is `interrupted` and `final` is the third, complete rollout at step 768; inside the
/// first rollout of 2048 it is that partial rollout, collected by snapshot 0.
#[test]
fn an_interrupted_run_keeps_its_last_rollout_as_final() {
    for (n_steps, want_step, want_rows) in [(256, 768, 256), (2048, 0, 1000)] {
        let cfg = run_config(
            SPACECRAFT,
            &[
                "ppo.total_steps=4096",
                &format!("ppo.n_steps={n_steps}"),
                "ppo.n_epochs=1",
                "ppo.reference_steps=[]",
            ],
        );
        let dir = tempfile::tempdir().unwrap();
        let stop = AtomicBool::new(false);
        let w = run::RunWriter::create(dir.path(), cfg.header()).unwrap();
        let out = agents::train(&cfg, w, &stop, &mut |p| {
            if p.done == 1000 {
                stop.store(true, std::sync::atomic::Ordering::Relaxed)
            }
        })
        .unwrap();
        assert_eq!(out.total_steps, 1000);
        let run = run::Run::open(dir.path()).unwrap();
        assert_eq!(run.manifest.status, run::Status::Interrupted);
        let b = run.reference("final").unwrap();
        assert_eq!((b.step, b.len()), (Some(want_step), want_rows));
        let k = run.snapshot_of_step(want_step).unwrap();
        let v0 = b.rollout.unwrap().old_values[0];
        // the batch's values are its snapshot's (f32 weights, the value computed in f32)
        let (layers, critic) = ([7, 64, 64, 1], run.critic.row(k));
        close(
            "old value",
            v0,
            mlp(&layers, critic, &b.states[..7])[0],
            1e-5,
        );
    }
}
