//! The TD3 trainer against SB3's semantics and the recording contract (SPEC §4): the actor and
//! every target move on the delayed steps only; a short run is written, reads back and its
//! reference targets recompute by hand from the snapshot; the analysis section gives the
//! landscapes SB3's TD3 losses; the loop (exploration noise, train_freq, gradient_steps) is the
//! agent's steps on one stream; a diverging run is marked, not panicked.

use agents::td3::{Agent, ReplayBuffer, Td3, Td3Config, Td3Workspace};
use agents::Config;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use std::sync::atomic::AtomicBool;

const N_OBS: usize = 7;
const N_ACT: usize = 3;
const SPACECRAFT: &str = include_str!("../../../configs/ch3-td3-spacecraft.toml");

fn run_config(sets: &[&str]) -> Config {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    Config::from_toml(SPACECRAFT, &sets).unwrap()
}

fn train_to(cfg: &Config, dir: &std::path::Path) -> agents::Outcome {
    let w = run::RunWriter::create(dir, cfg.header()).unwrap();
    agents::train(cfg, w, &AtomicBool::new(false), &mut |_| {}).unwrap()
}

fn filled_buffer(len: usize, seed: u64) -> ReplayBuffer<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut buf = ReplayBuffer::new(1000, N_OBS, N_ACT);
    for i in 0..len {
        let s: Vec<f64> = (0..N_OBS).map(|_| rng.gen_range(-1.0..1.0)).collect();
        let a: Vec<f64> = (0..N_ACT).map(|_| rng.gen_range(-1.0..1.0)).collect();
        let s2: Vec<f64> = (0..N_OBS).map(|_| rng.gen_range(-1.0..1.0)).collect();
        buf.push(&s, &a, rng.gen_range(-2.0..0.0), &s2, i % 7 == 0);
    }
    buf
}

/// policy_delay = 3: over nine gradient steps the critics move every step, the actor, its
/// target and the critics' targets on steps 3, 6 and 9 only (SB3's `_n_updates %
/// policy_delay == 0`), and only those steps report an actor loss.
#[test]
fn the_actor_and_the_targets_move_only_on_delayed_steps() {
    let cfg = Td3Config {
        net_arch: vec![16, 16],
        batch_size: 8,
        policy_delay: 3,
        ..Td3Config::default()
    };
    let buf = filled_buffer(50, 1);
    let mut agent = Agent::<f64>::new(&cfg, N_OBS, N_ACT, &mut ChaCha8Rng::seed_from_u64(2));
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for k in 1..=9u64 {
        let before = (
            agent.critics.clone(),
            agent.actor.clone(),
            agent.actor_target.clone(),
            agent.targets.clone(),
        );
        let log = agent.gradient_step(&buf, &cfg, &mut rng);
        let delayed = k % 3 == 0;
        assert_eq!(log.actor_loss.is_some(), delayed, "step {k}");
        assert_ne!(agent.critics[0], before.0[0], "step {k}: critic 1 still");
        assert_ne!(agent.critics[1], before.0[1], "step {k}: critic 2 still");
        assert_eq!(agent.actor != before.1, delayed, "step {k}: actor");
        assert_eq!(
            agent.actor_target != before.2,
            delayed,
            "step {k}: actor target"
        );
        assert_eq!(
            agent.targets != before.3,
            delayed,
            "step {k}: critic targets"
        );
    }
    assert_eq!((agent.updates, agent.actor_updates), (9, 3));
}

/// A ReLU MLP written out (the run format's layout: per layer W [out, in] row-major, then b),
/// identity or tanh output: independent of the nn crate.
fn mlp_by_hand(w: &[f64], layers: &[usize], x: &[f64], tanh: bool) -> Vec<f64> {
    let (mut h, mut at) = (x.to_vec(), 0);
    for (l, pair) in layers.windows(2).enumerate() {
        let (n_in, n_out) = (pair[0], pair[1]);
        let b = at + n_out * n_in;
        let mut y: Vec<f64> = (0..n_out)
            .map(|o| (0..n_in).map(|i| w[at + o * n_in + i] * h[i]).sum::<f64>() + w[b + o])
            .collect();
        if l + 2 < layers.len() {
            y.iter_mut().for_each(|v| *v = v.max(0.0));
        } else if tanh {
            y.iter_mut().for_each(|v| *v = v.tanh());
        }
        at = b + n_out;
        h = y;
    }
    assert_eq!(at, w.len());
    h
}

/// A short f64 run (2000 steps): written and read back with its six snapshot roles and a
/// valid analysis section; the step log holds every step; the reference batches' targets and
/// a′ recompute by hand from the snapshot at their step (target actor, target critics, the
/// stored ε′ with SB3's σ = 0.2 clipped at 0.5); the landscapes at the reference are SB3's TD3
/// critic loss Σᵢ MSEᵢ and actor loss −mean Q₁(s, π(s)) from the trainer's own losses.
#[test]
fn a_short_run_is_written_reads_back_and_recomputes() {
    let arch = [32, 24];
    let cfg = run_config(&[
        "td3.total_steps=2000",
        "td3.net_arch=[32, 24]",
        "td3.batch_size=32",
        "td3.snapshot_every=500",
        "td3.reference_steps=[1000]",
        "td3.dtype=\"f64\"",
    ]);
    let dir = tempfile::tempdir().unwrap();
    let out = train_to(&cfg, dir.path());
    assert_eq!(out.total_steps, 2000);
    let run = run::Run::open(dir.path()).unwrap();
    assert_eq!(run.manifest.status, run::Status::Complete);
    run.analysis().validate().unwrap();
    assert_eq!(run.analysis(), &cfg.analysis());
    assert_eq!(run.step, vec![0, 500, 1000, 1500, 2000]);
    for role in run::Role::ALL {
        let want = role != run::Role::LogAlpha;
        assert_eq!(run.snapshots(role).is_some(), want, "{}", role.as_str());
    }
    let steps = run.steps().unwrap();
    assert_eq!(steps.len(), 2000);
    // the first delayed step is the 2nd gradient step, at env step learning_starts + 2
    assert_eq!(
        steps[100].actor_signal, 0.0,
        "step 101 has no actor loss yet"
    );
    assert!(steps[101].actor_signal != 0.0 && steps[101].critic_loss > 0.0);

    let (n, m) = (N_OBS, N_ACT);
    let actor_layers = [n, arch[0], arch[1], m];
    let critic_layers = [n + m, arch[0], arch[1], 1];
    for (label, step) in [("step-1000", 1000), ("final", 2000)] {
        let b = run.reference(label).unwrap();
        assert_eq!(b.step, Some(step));
        let k = run.snapshot_of_step(step).unwrap();
        let row = |r: run::Role| run.snapshots(r).unwrap().row(k).to_vec();
        let (pt, t1, t2) = (
            row(run::Role::ActorTarget),
            row(run::Role::CriticTarget),
            row(run::Role::Critic2Target),
        );
        assert_eq!(b.next_noise.len(), b.len() * m);
        for i in 0..b.len() {
            let s2 = &b.next_states[i * n..(i + 1) * n];
            let mu = mlp_by_hand(&pt, &actor_layers, s2, true);
            let a2: Vec<f64> = (0..m)
                .map(|j| {
                    (mu[j] + (0.2 * b.next_noise[i * m + j]).clamp(-0.5, 0.5)).clamp(-1.0, 1.0)
                })
                .collect();
            let x: Vec<f64> = s2.iter().chain(&a2).copied().collect();
            let q = mlp_by_hand(&t1, &critic_layers, &x, false)[0]
                .min(mlp_by_hand(&t2, &critic_layers, &x, false)[0]);
            let y = b.costs[i] + 0.99 * (1.0 - b.dones[i]) * q;
            assert!(
                (y - b.td_targets[i]).abs() <= 1e-12 * y.abs().max(1.0),
                "{label} y[{i}]"
            );
            for (a, w) in a2.iter().zip(&b.next_actions[i * m..(i + 1) * m]) {
                assert!((a - w).abs() <= 1e-12, "{label} a′[{i}]");
            }
        }
    }

    // the landscapes at the reference snapshot: the trainer's own losses on the batch
    let b = run.reference("step-1000").unwrap();
    let k = run.snapshot_of_step(1000).unwrap();
    let td3 = Td3::new(n, m, &arch);
    let opts = landscape::Options {
        grid: 5,
        reference: landscape::Reference::Step(1000),
        ..Default::default()
    };
    let (c1, c2) = (
        run.critic.row(k),
        run.snapshots(run::Role::Critic2).unwrap().row(k),
    );
    let mse = |w: &[f64]| {
        (0..b.len())
            .map(|i| {
                let x: Vec<f64> = b.states[i * n..(i + 1) * n]
                    .iter()
                    .chain(&b.actions[i * m..(i + 1) * m])
                    .copied()
                    .collect();
                (mlp_by_hand(w, &critic_layers, &x, false)[0] - b.td_targets[i]).powi(2)
            })
            .sum::<f64>()
            / b.len() as f64
    };
    let want = mse(c1) + mse(c2);
    let got = landscape::critic_landscape(&run, &opts, &|| {})
        .unwrap()
        .json
        .loss_at_reference;
    assert!(
        (got - want).abs() <= 1e-12 * want.abs(),
        "critic: {got} vs {want}"
    );
    let mut ws = Td3Workspace::default();
    let mut g = vec![0.0; td3.actor.n_params()];
    let want = td3.actor_loss(run.actor.row(k), c1, &b.states, &mut ws, &mut g);
    let got = landscape::actor_landscape(&run, &opts, &|| {})
        .unwrap()
        .json
        .loss_at_reference;
    assert!(
        (got - want).abs() <= 1e-12 * want.abs(),
        "actor: {got} vs {want}"
    );
}

/// The trainer's loop written out with the agent gives the run's weights bit for bit:
/// uniform actions until learning_starts, then π(s), Gaussian exploration noise σ = 0.3 of
/// the bound added to both and clipped (SB3's `_sample_action`), training after every
/// `train_freq` = 2 env steps with `gradient_steps` = 3, all on one stream of draws. Without the
/// noise the weights differ.
#[test]
fn the_loop_is_the_agents_steps_on_one_stream() {
    let run_with = |noise: f64| {
        let cfg = run_config(&[
            "td3.total_steps=140",
            "td3.net_arch=[16, 16]",
            "td3.batch_size=8",
            "td3.learning_starts=100",
            "td3.train_freq=2",
            "td3.gradient_steps=3",
            &format!("td3.action_noise={noise:?}"),
            "td3.snapshot_every=140",
            "td3.reference_steps=[]",
            "td3.dtype=\"f64\"",
        ]);
        let dir = tempfile::tempdir().unwrap();
        train_to(&cfg, dir.path());
        (cfg, run::Run::open(dir.path()).unwrap())
    };
    let (cfg, run) = run_with(0.3);
    let s = cfg.algorithm.settings::<Td3Config>().unwrap();
    let plant = &cfg.plant;
    let (n, m, bound) = (plant.state_dim(), plant.action_dim(), plant.action_bound());
    let mut agent = Agent::<f64>::new(s, n, m, &mut ChaCha8Rng::seed_from_u64(cfg.seed));
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    rng.set_stream(1);
    let mut buf = ReplayBuffer::<f64>::new(s.buffer_size, n, m);
    let mut x = plant.initial_state();
    let mut a = vec![0.0; m];
    for step in 1..=140u64 {
        if step <= 100 {
            a.iter_mut().for_each(|v| *v = rng.gen_range(-1.0..=1.0));
        } else {
            agent.act_deterministic(&x, &mut a);
        }
        for v in a.iter_mut() {
            *v = (*v + 0.3 * rng.sample::<f64, _>(StandardNormal)).clamp(-1.0, 1.0);
        }
        let u: Vec<f64> = a.iter().map(|v| v * bound).collect();
        let x_prev = x.clone();
        let o = plant.step(&mut x, &u);
        assert!(!o.failed, "no episode ends in these 140 steps");
        buf.push(&x_prev, &a, -o.cost, &x, o.failed);
        if step > 100 && step % 2 == 0 {
            for _ in 0..3 {
                agent.gradient_step(&buf, s, &mut rng);
            }
        }
    }
    // 20 training rounds of 3: 60 gradient steps, 30 of them delayed
    assert_eq!((agent.updates, agent.actor_updates), (60, 30));
    let last = run.actor.rows - 1;
    assert_eq!(run.step[last], 140);
    assert_eq!(agent.actor, run.actor.row(last), "actor");
    assert_eq!(agent.critics[0], run.critic.row(last), "critic 1");
    let t = run.snapshots(run::Role::ActorTarget).unwrap();
    assert_eq!(agent.actor_target, t.row(last), "actor target");
    let (_, quiet) = run_with(0.0);
    assert_ne!(quiet.actor.row(quiet.actor.rows - 1), run.actor.row(last));
}

/// A learning rate far too large drives the weights past the threshold: the run is marked
/// diverged at that step, every snapshot is finite and below it, `final` is a finite batch
/// from the last snapshot.
#[test]
fn divergence_is_recorded_not_panicked() {
    let cfg = run_config(&[
        "td3.total_steps=3000",
        "td3.net_arch=[16, 16]",
        "td3.lr=0.5",
        "td3.snapshot_every=50",
        "td3.reference_steps=[]",
        "td3.divergence_threshold=20.0",
    ]);
    let dir = tempfile::tempdir().unwrap();
    let out = train_to(&cfg, dir.path());
    let run = run::Run::open(dir.path()).unwrap();
    assert_eq!(
        run.manifest.status,
        run::Status::Diverged,
        "lr 0.5 must blow past 20"
    );
    let at = run.manifest.diverged_at_step.unwrap();
    assert!(out.total_steps == at && at < 3000);
    for m in [&run.critic, &run.actor] {
        assert!(m.data.iter().all(|v| v.is_finite() && v.abs() <= 20.0));
    }
    let b = run.reference("final").unwrap();
    assert_eq!(b.step, Some(*run.step.last().unwrap()));
    assert!(b.td_targets.iter().all(|v| v.is_finite()));
}
