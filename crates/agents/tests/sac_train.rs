//! The SAC trainer against SB3's semantics (SPEC §3.2) and the recording contract (SPEC §4):
//! the order inside a gradient step, Polyak targets, truncation against termination, reference
//! batches whose targets recompute exactly from the snapshot, fixed temperature, divergence
//! marking, and bit-identical runs whatever the thread count.

use agents::sac::{temperature_loss, Agent, Params, ReplayBuffer, Sac, SacConfig, Transitions};
use agents::Config;
use nn::Adam;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use std::sync::atomic::AtomicBool;

const N_OBS: usize = 7;
const N_ACT: usize = 3;

fn small_cfg() -> SacConfig {
    SacConfig {
        hidden: 16,
        batch_size: 8,
        ..SacConfig::default()
    }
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

/// One gradient step rebuilt from the (fixture-checked) losses in the order SPEC §3.2 gives:
/// temperature step with α taken before it, targets with that α, critic step, actor loss with
/// the updated critics and the log-probs from the start, actor step, Polyak.
#[test]
fn gradient_step_follows_sb3_order() {
    let cfg = small_cfg();
    let buf = filled_buffer(50, 1);
    let sac = Sac::with_hidden(N_OBS, N_ACT, cfg.hidden);
    let mut agent = Agent::<f64>::new(&cfg, N_OBS, N_ACT, &mut ChaCha8Rng::seed_from_u64(2));
    let init: State = (
        agent.actor.clone(),
        agent.critics.clone(),
        agent.targets.clone(),
        agent.log_alpha,
    );
    let rng = ChaCha8Rng::seed_from_u64(3);
    agent.gradient_step(&buf, &cfg, &mut rng.clone());
    let want = by_hand(&sac, &cfg, &buf, init, rng);
    assert_eq!(agent.log_alpha, want.3, "log alpha");
    assert_eq!(agent.critics, want.1, "critics");
    assert_eq!(agent.actor, want.0, "actor");
    assert_eq!(agent.targets, want.2, "targets");
}

/// SAC's Adam: PyTorch's, reading subnormal moments as zero.
fn adam(n: usize, lr: f64) -> Adam<f64> {
    Adam {
        flush_subnormal: true,
        ..Adam::new(n, lr)
    }
}

type State = (Vec<f64>, [Vec<f64>; 2], [Vec<f64>; 2], f64);

/// SB3's first gradient step from `s`, with fresh Adam states, drawing from `rng` in the
/// trainer's order (batch indices, then ε on s, then ε′ on s′).
fn by_hand(
    sac: &Sac,
    cfg: &SacConfig,
    buf: &ReplayBuffer<f64>,
    s: State,
    mut rng: ChaCha8Rng,
) -> State {
    let (mut actor, mut critics, mut targets, mut log_alpha) = s;
    let b = cfg.batch_size;
    let idx: Vec<usize> = (0..b).map(|_| rng.gen_range(0..buf.len())).collect();
    let mut normal = || -> Vec<f64> {
        (0..b * N_ACT)
            .map(|_| rng.sample::<f64, _>(StandardNormal))
            .collect()
    };
    let (eps, eps_next) = (normal(), normal());
    let rows = |f: &dyn Fn(usize) -> Vec<f64>| idx.iter().flat_map(|&i| f(i)).collect::<Vec<_>>();
    let (obs, acts, rews, obs2, dones) = (
        rows(&|i| buf.obs(i).to_vec()),
        rows(&|i| buf.action(i).to_vec()),
        rows(&|i| vec![buf.reward(i)]),
        rows(&|i| buf.next_obs(i).to_vec()),
        rows(&|i| vec![buf.done(i)]),
    );
    let batch = Transitions {
        obs: &obs,
        actions: &acts,
        rewards: &rews,
        next_obs: &obs2,
        dones: &dones,
        next_noise: &eps_next,
    };
    let mut ws = Default::default();
    sac.sample_policy(&actor, &obs, &eps, &mut ws);
    // α of this step: before the temperature step
    let alpha_log = log_alpha;
    let (_, g) = temperature_loss(log_alpha, ws.policy_log_prob(), -(N_ACT as f64));
    let mut la = [log_alpha];
    adam(1, cfg.lr).step(&mut la, &[g]);
    log_alpha = la[0];
    let n_q = sac.critic.n_params();
    let (mut g1, mut g2) = (vec![0.0; n_q], vec![0.0; n_q]);
    let p = Params {
        actor: &actor,
        critics: [&critics[0], &critics[1]],
        targets: [&targets[0], &targets[1]],
        log_alpha: alpha_log,
    };
    sac.critic_loss(&p, &batch, cfg.gamma, &mut ws, [&mut g1, &mut g2]);
    adam(n_q, cfg.lr).step(&mut critics[0], &g1);
    adam(n_q, cfg.lr).step(&mut critics[1], &g2);
    // the actor loss sees the updated critics
    let p = Params {
        actor: &actor,
        critics: [&critics[0], &critics[1]],
        targets: [&targets[0], &targets[1]],
        log_alpha: alpha_log,
    };
    let mut ga = vec![0.0; actor.len()];
    sac.actor_loss(&p, &mut ws, &mut ga);
    adam(actor.len(), cfg.lr).step(&mut actor, &ga);
    for k in 0..2 {
        for (t, &w) in targets[k].iter_mut().zip(&critics[k]) {
            *t = *t * (1.0 - cfg.tau) + cfg.tau * w;
        }
    }
    (actor, critics, targets, log_alpha)
}

/// The variant orders SB3 does *not* use give other parameters, so the test above can fail.
#[test]
fn the_order_matters() {
    let cfg = small_cfg();
    let buf = filled_buffer(50, 1);
    let sac = Sac::with_hidden(N_OBS, N_ACT, cfg.hidden);
    let fresh = Agent::<f64>::new(&cfg, N_OBS, N_ACT, &mut ChaCha8Rng::seed_from_u64(2));
    let init: State = (
        fresh.actor.clone(),
        fresh.critics.clone(),
        fresh.targets.clone(),
        fresh.log_alpha,
    );
    let rng = ChaCha8Rng::seed_from_u64(3);
    let want = by_hand(&sac, &cfg, &buf, init.clone(), rng.clone());
    // actor loss with the critics from before their step
    let mut rng2 = rng.clone();
    let b = cfg.batch_size;
    let idx: Vec<usize> = (0..b).map(|_| rng2.gen_range(0..buf.len())).collect();
    let eps: Vec<f64> = (0..b * N_ACT)
        .map(|_| rng2.sample::<f64, _>(StandardNormal))
        .collect();
    let obs: Vec<f64> = idx.iter().flat_map(|&i| buf.obs(i).to_vec()).collect();
    let mut ws = Default::default();
    sac.sample_policy(&init.0, &obs, &eps, &mut ws);
    let p = Params {
        actor: &init.0,
        critics: [&init.1[0], &init.1[1]],
        targets: [&init.2[0], &init.2[1]],
        log_alpha: init.3,
    };
    let mut ga = vec![0.0; init.0.len()];
    sac.actor_loss(&p, &mut ws, &mut ga);
    let mut stale = init.0.clone();
    adam(stale.len(), cfg.lr).step(&mut stale, &ga);
    assert_ne!(stale, want.0, "stale critics give the same actor step");
}

fn run_config(text: &str, sets: &[&str]) -> Config {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    Config::from_toml(text, &sets).unwrap()
}

fn train_to(cfg: &Config, dir: &std::path::Path) -> agents::Outcome {
    let w = run::RunWriter::create(dir, cfg.header()).unwrap();
    agents::train(cfg, w, &AtomicBool::new(false), &mut |_| {}).unwrap()
}

const SPACECRAFT: &str = include_str!("../../../configs/ch3-sac-spacecraft.toml");
const CARTPOLE: &str = include_str!("../../../configs/ch3-sac-cartpole.toml");

/// A ReLU MLP written out (the run format's layout: per layer W [out, in] row-major, then b),
/// identity output: independent of the nn crate.
fn relu_mlp_by_hand(w: &[f64], layers: &[usize], x: &[f64]) -> Vec<f64> {
    let (mut h, mut at) = (x.to_vec(), 0);
    for (l, pair) in layers.windows(2).enumerate() {
        let (n_in, n_out) = (pair[0], pair[1]);
        let b = at + n_out * n_in;
        let mut y: Vec<f64> = (0..n_out)
            .map(|o| (0..n_in).map(|i| w[at + o * n_in + i] * h[i]).sum::<f64>() + w[b + o])
            .collect();
        if l + 2 < layers.len() {
            y.iter_mut().for_each(|v| *v = v.max(0.0));
        }
        at = b + n_out;
        h = y;
    }
    assert_eq!(at, w.len());
    h
}

/// SB3's soft target of one transition, by hand: a′ = tanh(μ + σε′) from the actor's stacked
/// mean and log-std heads (log σ clamped to [−20, 2]), log π(a′|s′) = Σ[−½ε′² − log σ − ½ln 2π]
/// − Σ ln(1 − a′² + 10⁻⁶), y = r + γ(1 − d)(min(Q̄₁, Q̄₂)(s′, a′) − α log π). Returns (y, a′).
#[allow(clippy::too_many_arguments)]
fn soft_target_by_hand(
    actor: &[f64],
    targets: [&[f64]; 2],
    alpha: f64,
    hidden: usize,
    s2: &[f64],
    eps: &[f64],
    r: f64,
    done: f64,
    gamma: f64,
) -> (f64, Vec<f64>) {
    let (n, m) = (s2.len(), eps.len());
    let out = relu_mlp_by_hand(actor, &[n, hidden, hidden, 2 * m], s2);
    let mut logp = 0.0;
    let mut a2 = vec![0.0; m];
    for j in 0..m {
        let log_std = out[m + j].clamp(-20.0, 2.0);
        let a = (out[j] + log_std.exp() * eps[j]).tanh();
        logp += -0.5 * eps[j] * eps[j] - log_std - 0.5 * (2.0 * std::f64::consts::PI).ln();
        logp -= (1.0 - a * a + 1e-6).ln();
        a2[j] = a;
    }
    let input: Vec<f64> = s2.iter().chain(&a2).copied().collect();
    let q = |w: &[f64]| relu_mlp_by_hand(w, &[n + m, hidden, hidden, 1], &input)[0];
    let min_q = q(targets[0]).min(q(targets[1]));
    (r + gamma * (1.0 - done) * (min_q - alpha * logp), a2)
}

/// Reference batches: the stored soft targets recompute from the snapshot at the batch's step
/// (its actor, target critics and α) with the stored ε′, by hand, and a′ = tanh(μ + σε′)
/// likewise.
#[test]
fn reference_targets_recompute_from_the_snapshot() {
    for dtype in ["f64", "f32"] {
        let cfg = run_config(
            SPACECRAFT,
            &[
                "sac.total_steps=300",
                "sac.hidden=32",
                "sac.batch_size=32",
                "sac.snapshot_every=100",
                "sac.reference_steps=[200]",
                &format!("sac.dtype=\"{dtype}\""),
            ],
        );
        let dir = tempfile::tempdir().unwrap();
        train_to(&cfg, dir.path());
        let run = run::Run::open(dir.path()).unwrap();
        assert_eq!(run.step, vec![0, 100, 200, 300]);
        for (label, want_step) in [("step-200", 200), ("final", 300)] {
            let b = run.reference(label).unwrap();
            assert_eq!(b.step, Some(want_step), "{label}");
            assert_eq!(b.len(), 64, "{label}: reference_size transitions");
            let k = run.snapshot_of_step(want_step).unwrap();
            let (t1, t2) = (
                run.snapshots(run::Role::CriticTarget).unwrap(),
                run.snapshots(run::Role::Critic2Target).unwrap(),
            );
            let alpha = run.log_alpha().unwrap()[k].exp();
            let gamma = cfg.sac().unwrap().gamma;
            // f64 runs to rounding; f32 runs compute in float32, the hand in f64
            let tol = if dtype == "f64" { 1e-12 } else { 1e-5 };
            let scale = b.td_targets.iter().fold(1.0f64, |m, v| m.max(v.abs()));
            for i in 0..b.len() {
                let (y, a2) = soft_target_by_hand(
                    run.actor.row(k),
                    [t1.row(k), t2.row(k)],
                    alpha,
                    32,
                    &b.next_states[i * N_OBS..(i + 1) * N_OBS],
                    &b.next_noise[i * N_ACT..(i + 1) * N_ACT],
                    b.costs[i],
                    b.dones[i],
                    gamma,
                );
                let w = b.td_targets[i];
                assert!(
                    (y - w).abs() <= tol * scale,
                    "{dtype} {label} #{i}: hand {y} vs {w}"
                );
                for (j, a) in a2.iter().enumerate() {
                    let stored = b.next_actions[i * N_ACT + j];
                    assert!(
                        (a - stored).abs() <= tol,
                        "{dtype} {label} a′: {a} vs {stored}"
                    );
                }
            }
            // rewards are −cost of the rollout's transitions; no termination on this plant
            assert!(b.costs.iter().all(|&r| r < 0.0), "{label}: rewards");
            assert!(b.dones.iter().all(|&d| d == 0.0), "{label}: dones");
        }
    }
}

/// The time limit truncates without `done`; a failure terminates with it (SB3's
/// handle_timeout_termination): every done = 1 transition of a replay-sourced batch ends
/// outside the cart-pole's limits, every other one inside.
#[test]
fn truncation_is_not_termination() {
    let cfg = run_config(
        CARTPOLE,
        &[
            "sac.total_steps=400",
            "sac.hidden=16",
            "sac.batch_size=16",
            "sac.learning_starts=400",
            "sac.reference_steps=[]",
            "sac.reference_source=\"replay\"",
            "sac.reference_size=400",
            "plant.max_steps=20",
        ],
    );
    let dir = tempfile::tempdir().unwrap();
    train_to(&cfg, dir.path());
    let run = run::Run::open(dir.path()).unwrap();
    let b = run.reference("final").unwrap();
    assert_eq!(b.len(), 400, "the whole buffer");
    let episodes = run.episodes().unwrap();
    let (fails, caps) = (
        episodes.iter().filter(|e| e.failed).count(),
        episodes
            .iter()
            .filter(|e| !e.failed && e.steps == 20)
            .count(),
    );
    assert!(
        fails > 0 && caps > 0,
        "need both endings: {fails} failures, {caps} at the cap"
    );
    let plants::Plant::CartpoleContinuous(cp) = &cfg.plant else {
        panic!("cart-pole")
    };
    let mut dones = 0;
    for i in 0..b.len() {
        let s2 = &b.next_states[i * 4..(i + 1) * 4];
        let outside = cp.failed(s2);
        assert_eq!(
            b.dones[i] == 1.0,
            outside,
            "transition {i}: next state {s2:?}"
        );
        dones += (b.dones[i] == 1.0) as usize;
    }
    assert_eq!(dones, fails, "one terminal transition per failed episode");
}

/// A fixed α stays fixed; the automatic one moves.
#[test]
fn fixed_temperature_is_fixed() {
    for (alpha, moves) in [(Some(0.05), false), (None, true)] {
        let mut sets = vec![
            "sac.total_steps=200".to_string(),
            "sac.hidden=16".into(),
            "sac.batch_size=16".into(),
            "sac.snapshot_every=100".into(),
            "sac.reference_steps=[]".into(),
        ];
        if let Some(a) = alpha {
            sets.push(format!("sac.alpha={a}"));
        }
        let sets: Vec<&str> = sets.iter().map(|s| s.as_str()).collect();
        let cfg = run_config(SPACECRAFT, &sets);
        let dir = tempfile::tempdir().unwrap();
        train_to(&cfg, dir.path());
        let run = run::Run::open(dir.path()).unwrap();
        let la = run.log_alpha().unwrap();
        let start = alpha.map_or(0.0, |a: f64| a.ln() as f32 as f64);
        assert_eq!(la[0], start);
        assert_eq!(la.iter().any(|&v| v != start), moves, "{alpha:?}: {la:?}");
    }
}

/// Weights past the threshold mark the run diverged at that step; every snapshot is finite and
/// below it, and `final` is a finite batch from the last snapshot.
#[test]
fn divergence_is_recorded_not_panicked() {
    let cfg = run_config(
        include_str!("../../../configs/ch3-sac-divergent.toml"),
        &[
            "sac.total_steps=2000",
            "sac.hidden=16",
            "sac.snapshot_every=50",
            "sac.reference_steps=[]",
            "sac.divergence_threshold=20.0",
        ],
    );
    let dir = tempfile::tempdir().unwrap();
    let out = train_to(&cfg, dir.path());
    let run = run::Run::open(dir.path()).unwrap();
    assert_eq!(
        run.manifest.status,
        run::Status::Diverged,
        "lr 0.2 must blow past 20"
    );
    let at = run.manifest.diverged_at_step.unwrap();
    assert!(out.total_steps == at && at < 2000);
    for m in [&run.critic, &run.actor] {
        assert!(m.data.iter().all(|v| v.is_finite() && v.abs() <= 20.0));
    }
    let b = run.reference("final").unwrap();
    assert_eq!(b.step, Some(*run.step.last().unwrap()));
    assert!(b.td_targets.iter().all(|v| v.is_finite()));
}

/// Same seed, same bits — with 1 or 2 threads in the batch-256 GEMMs.
#[test]
fn threads_do_not_change_bits() {
    let cfg = run_config(
        SPACECRAFT,
        &[
            "sac.total_steps=160",
            "sac.learning_starts=100",
            "sac.snapshot_every=80",
            "sac.reference_steps=[]",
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

/// The SAC actor landscape at its reference point is SB3's actor loss (mean α·log π − min Q)
/// computed by the trainer's own losses from the snapshot, the batch's next states and ε′.
#[test]
fn sac_actor_landscape_at_the_reference_is_the_sb3_actor_loss() {
    let cfg = run_config(
        SPACECRAFT,
        &[
            "sac.total_steps=300",
            "sac.hidden=32",
            "sac.batch_size=32",
            "sac.snapshot_every=100",
            "sac.reference_steps=[200]",
        ],
    );
    let dir = tempfile::tempdir().unwrap();
    train_to(&cfg, dir.path());
    let run = run::Run::open(dir.path()).unwrap();
    let opts = landscape::Options {
        grid: 5,
        reference: landscape::Reference::Step(200),
        ..Default::default()
    };
    let l = landscape::actor_landscape(&run, &opts, &|| {}).unwrap();
    let k = run.snapshot_of_step(200).unwrap();
    assert_eq!(l.json.reference_snapshot, k);
    let b = run.reference("step-200").unwrap();
    let sac = Sac::with_hidden(N_OBS, N_ACT, 32);
    let p = Params {
        actor: run.actor.row(k),
        critics: [
            run.critic.row(k),
            run.snapshots(run::Role::Critic2).unwrap().row(k),
        ],
        targets: [run.critic.row(k), run.critic.row(k)],
        log_alpha: run.log_alpha().unwrap()[k],
    };
    let mut ws = Default::default();
    sac.sample_policy(p.actor, &b.next_states, &b.next_noise, &mut ws);
    let mut g = vec![0.0; sac.actor.n_params()];
    let want = sac.actor_loss(&p, &mut ws, &mut g);
    let got = l.json.loss_at_reference;
    assert!((got - want).abs() <= 1e-12 * want.abs(), "{got} vs {want}");
    // a′ of the batch is that sample, too
    for (a, w) in ws_actions(&sac, &p, &b).iter().zip(&b.next_actions) {
        assert!((a - w).abs() <= 1e-6, "{a} vs {w}");
    }
}

fn ws_actions(sac: &Sac, p: &Params<f64>, b: &run::ReferenceBatch) -> Vec<f64> {
    let mut ws = Default::default();
    sac.sample_policy(p.actor, &b.next_states, &b.next_noise, &mut ws)
        .0
        .to_vec()
}

/// `gradient_steps > 1`: the trainer takes that many gradient steps (each checked against
/// PyTorch in tests/sac_oracle.rs) after every environment step once learning starts, on the
/// one stream of exploration, minibatch and noise draws. The trainer's loop written out here
/// with the agent gives the run's weights bit for bit, and one step per env step does not.
#[test]
fn gradient_steps_are_that_many_agent_steps_per_env_step() {
    let run_with = |g: u32| {
        let cfg = run_config(
            SPACECRAFT,
            &[
                "sac.total_steps=130",
                "sac.hidden=16",
                "sac.batch_size=8",
                "sac.learning_starts=100",
                &format!("sac.gradient_steps={g}"),
                "sac.snapshot_every=130",
                "sac.reference_steps=[]",
                "sac.dtype=\"f64\"",
            ],
        );
        let dir = tempfile::tempdir().unwrap();
        train_to(&cfg, dir.path());
        (cfg, run::Run::open(dir.path()).unwrap())
    };
    let (cfg, run) = run_with(3);
    let s = cfg.sac().unwrap();
    let plant = &cfg.plant;
    let (n, m, bound) = (plant.state_dim(), plant.action_dim(), plant.action_bound());
    let mut agent = Agent::<f64>::new(s, n, m, &mut ChaCha8Rng::seed_from_u64(cfg.seed));
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    rng.set_stream(1);
    let mut buf = ReplayBuffer::<f64>::new(s.buffer_size, n, m);
    let mut x = plant.initial_state();
    let mut a = vec![0.0; m];
    for step in 1..=130u64 {
        if step <= s.learning_starts {
            a.iter_mut().for_each(|v| *v = rng.gen_range(-1.0..=1.0));
        } else {
            agent.act(&x, &mut rng, &mut a);
        }
        let u: Vec<f64> = a.iter().map(|v| v * bound).collect();
        let x_prev = x.clone();
        let o = plant.step(&mut x, &u);
        assert!(!o.failed, "no episode ends in these 130 steps");
        buf.push(&x_prev, &a, -o.cost, &x, o.failed);
        if step > s.learning_starts {
            for _ in 0..3 {
                agent.gradient_step(&buf, s, &mut rng);
            }
        }
    }
    let last = run.actor.rows - 1;
    assert_eq!(run.step[last], 130);
    assert_eq!(agent.actor, run.actor.row(last), "actor");
    assert_eq!(agent.critics[0], run.critic.row(last), "critic 1");
    let (_, once) = run_with(1);
    assert_ne!(once.actor.row(once.actor.rows - 1), run.actor.row(last));
}
