//! TD3 against PyTorch (`scripts/td3-steps-fixtures.py` wrote
//! `tests/fixtures/oracles/td3_steps.safetensors` from SB3's `TD3.train` order in plain
//! PyTorch, float64): the smoothed bootstrap actions, the targets, the critic loss Σᵢ MSEᵢ and
//! the actor loss −mean Q₁(s, π(s)) with their gradients; five gradient steps with Adam states
//! carried over, two of them delayed (actor step and Polyak targets), on a replay buffer that
//! has wrapped; the final actor's actions. Then central finite differences of both gradients.

use agents::td3::{Agent, Params, ReplayBuffer, Smoothing, Td3, Td3Config, Transitions};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

const N: usize = 7;
const M: usize = 3;
const CAP: usize = 40;
const B: usize = 8;
const STEPS: usize = 5;
const ARCH: [usize; 2] = [16, 12];
const GAMMA: f64 = 0.99;
const SMOOTHING: Smoothing = Smoothing {
    sigma: 0.4,
    clip: 0.5,
};

struct Fixture(run::Decoded);

impl Fixture {
    fn load() -> Self {
        Fixture(
            run::decode(std::path::Path::new(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../../tests/fixtures/oracles/td3_steps.safetensors"
            )))
            .unwrap(),
        )
    }

    fn t(&mut self, name: &str) -> Vec<f64> {
        let len = self.0.tensors[name].0.len();
        self.0.take(name, len, None).unwrap().1
    }

    fn has(&self, name: &str) -> bool {
        self.0.tensors.contains_key(name)
    }

    fn idx(&mut self, s: usize) -> Vec<usize> {
        let v = self.t(&format!("step{s}_idx"));
        v.iter().map(|&i| i as usize).collect()
    }
}

/// max |got − want| / max(|want|, 1) within `tol`.
fn close(what: &str, got: &[f64], want: &[f64], tol: f64) {
    assert_eq!(got.len(), want.len(), "{what}: length");
    let err = got
        .iter()
        .zip(want)
        .map(|(a, b)| (a - b).abs() / b.abs().max(1.0))
        .fold(0.0f64, f64::max);
    assert!(err <= tol, "{what}: {err:e} from PyTorch");
}

fn cfg() -> Td3Config {
    Td3Config {
        net_arch: ARCH.to_vec(),
        batch_size: B,
        lr: 3e-3,
        gamma: GAMMA,
        tau: 0.05,
        buffer_size: CAP,
        policy_delay: 2,
        target_policy_noise: SMOOTHING.sigma,
        target_noise_clip: SMOOTHING.clip,
        ..Td3Config::default()
    }
}

/// 55 transitions pushed into a ring of 40: the last 15 overwrite the first.
fn buffer(f: &mut Fixture) -> ReplayBuffer<f64> {
    let (obs, acts, rews, obs2, dones) = (
        f.t("pushed_obs"),
        f.t("pushed_actions"),
        f.t("pushed_rewards"),
        f.t("pushed_next_obs"),
        f.t("pushed_dones"),
    );
    let mut buf = ReplayBuffer::<f64>::new(CAP, N, M);
    for i in 0..rews.len() {
        buf.push(
            &obs[i * N..(i + 1) * N],
            &acts[i * M..(i + 1) * M],
            rews[i],
            &obs2[i * N..(i + 1) * N],
            dones[i] == 1.0,
        );
    }
    assert_eq!((rews.len(), buf.len()), (55, CAP));
    assert_eq!(
        buf.obs(3),
        &obs[43 * N..44 * N],
        "position 3 holds transition 43"
    );
    buf
}

/// Step 0's minibatch, gathered row by row from the buffer.
struct Rows {
    obs: Vec<f64>,
    actions: Vec<f64>,
    rewards: Vec<f64>,
    next_obs: Vec<f64>,
    dones: Vec<f64>,
    next_noise: Vec<f64>,
}

impl Rows {
    fn of(buf: &ReplayBuffer<f64>, idx: &[usize], next_noise: Vec<f64>) -> Self {
        let cat = |f: &dyn Fn(usize) -> Vec<f64>| idx.iter().flat_map(|&i| f(i)).collect();
        Rows {
            obs: cat(&|i| buf.obs(i).to_vec()),
            actions: cat(&|i| buf.action(i).to_vec()),
            rewards: cat(&|i| vec![buf.reward(i)]),
            next_obs: cat(&|i| buf.next_obs(i).to_vec()),
            dones: cat(&|i| vec![buf.done(i)]),
            next_noise,
        }
    }

    fn transitions(&self) -> Transitions<'_, f64> {
        Transitions {
            obs: &self.obs,
            actions: &self.actions,
            rewards: &self.rewards,
            next_obs: &self.next_obs,
            dones: &self.dones,
            next_noise: &self.next_noise,
        }
    }
}

struct Init {
    actor: Vec<f64>,
    critics: [Vec<f64>; 2],
}

impl Init {
    fn params(&self) -> Params<'_, f64> {
        Params {
            actor: &self.actor,
            actor_target: &self.actor,
            critics: [&self.critics[0], &self.critics[1]],
            targets: [&self.critics[0], &self.critics[1]],
        }
    }
}

fn init(f: &mut Fixture) -> Init {
    Init {
        actor: f.t("init_actor"),
        critics: [f.t("init_critic1"), f.t("init_critic2")],
    }
}

#[test]
fn losses_and_gradients_agree_with_pytorch() {
    let mut f = Fixture::load();
    let buf = buffer(&mut f);
    let w = init(&mut f);
    let idx = f.idx(0);
    let rows = Rows::of(&buf, &idx, f.t("step0_eps_next"));
    let td3 = Td3::new(N, M, &ARCH);
    let p = w.params();
    let mut ws = Default::default();
    let [mut g1, mut g2] = [
        vec![0.0; td3.critic.n_params()],
        vec![0.0; td3.critic.n_params()],
    ];
    let loss = td3.critic_loss(
        &p,
        &rows.transitions(),
        GAMMA,
        SMOOTHING,
        &mut ws,
        [&mut g1, &mut g2],
    );
    let a2 = ws.next_actions().to_vec();
    // the fixture's point: both clips bind somewhere in this batch
    assert!(a2.iter().any(|a| a.abs() == 1.0), "a′ never clamped");
    close("a′", &a2, &f.t("once_next_actions"), 1e-12);
    close("y", ws.td_target(), &f.t("once_td_targets"), 1e-12);
    close("critic loss", &[loss], &f.t("once_critic_loss"), 1e-12);
    close("∂/∂critic 1", &g1, &f.t("once_grad_critic1"), 1e-12);
    close("∂/∂critic 2", &g2, &f.t("once_grad_critic2"), 1e-12);
    let mut ga = vec![0.0; td3.actor.n_params()];
    let loss = td3.actor_loss(&w.actor, &w.critics[0], &rows.obs, &mut ws, &mut ga);
    close("actor loss", &[loss], &f.t("once_actor_loss"), 1e-12);
    close("∂/∂actor", &ga, &f.t("once_grad_actor"), 1e-12);
}

#[test]
fn five_gradient_steps_agree_with_pytorch() {
    let mut f = Fixture::load();
    let buf = buffer(&mut f);
    let cfg = cfg();
    let w = init(&mut f);
    let mut agent = Agent::<f64>::new(&cfg, N, M, &mut ChaCha8Rng::seed_from_u64(0));
    agent.actor = w.actor.clone();
    agent.actor_target = w.actor.clone();
    agent.critics = w.critics.clone();
    agent.targets = w.critics.clone();
    for s in 0..STEPS {
        let (idx, eps2) = (f.idx(s), f.t(&format!("step{s}_eps_next")));
        let before = (
            agent.actor.clone(),
            agent.actor_target.clone(),
            agent.targets.clone(),
        );
        let log = agent.gradient_step_with(&buf, &cfg, &idx, &eps2);
        let delayed = (s + 1) % 2 == 0;
        assert_eq!(f.has(&format!("step{s}_actor_loss")), delayed, "step {s}");
        assert_eq!(log.actor_loss.is_some(), delayed, "step {s}: an actor loss");
        if let Some(l) = log.actor_loss {
            close(
                &format!("step {s}: actor loss"),
                &[l],
                &f.t(&format!("step{s}_actor_loss")),
                1e-12,
            );
        } else {
            // off the delayed steps the actor and every target stay bit for bit
            assert_eq!(agent.actor, before.0, "step {s}: actor moved");
            assert_eq!(agent.actor_target, before.1, "step {s}: actor target moved");
            assert_eq!(agent.targets, before.2, "step {s}: critic targets moved");
        }
        close(
            &format!("step {s}: critic loss"),
            &[log.critic_loss],
            &f.t(&format!("step{s}_critic_loss")),
            1e-12,
        );
        close(
            &format!("step {s}: actor"),
            &agent.actor,
            &f.t(&format!("step{s}_actor")),
            1e-12,
        );
        close(
            &format!("step {s}: actor target"),
            &agent.actor_target,
            &f.t(&format!("step{s}_actor_target")),
            1e-12,
        );
        for k in 0..2 {
            let c = f.t(&format!("step{s}_critic{}", k + 1));
            close(
                &format!("step {s}: critic {}", k + 1),
                &agent.critics[k],
                &c,
                1e-12,
            );
            let t = f.t(&format!("step{s}_target{}", k + 1));
            close(
                &format!("step {s}: target {}", k + 1),
                &agent.targets[k],
                &t,
                1e-12,
            );
        }
    }
    assert_eq!((agent.updates, agent.actor_updates), (5, 2));
    // the final actor's actions π(s)
    let (states, want) = (f.t("deterministic_obs"), f.t("deterministic_actions"));
    for (k, s) in states.chunks(N).enumerate() {
        let mut a = [0.0; M];
        agent.act_deterministic(s, &mut a);
        close(&format!("π(s) {k}"), &a, &want[k * M..(k + 1) * M], 1e-12);
    }
}

/// Central differences of both losses along a few coordinates of each network (the targets y
/// are frozen: they do not depend on the online critics, and the actor loss not on the targets).
#[test]
fn gradients_match_finite_differences() {
    let mut f = Fixture::load();
    let buf = buffer(&mut f);
    let w = init(&mut f);
    let idx = f.idx(0);
    let rows = Rows::of(&buf, &idx, f.t("step0_eps_next"));
    let td3 = Td3::new(N, M, &ARCH);
    let mut ws = Default::default();
    let nc = td3.critic.n_params();
    let critic_loss = |c1: &[f64], ws: &mut _, g: &mut [f64]| {
        let p = Params {
            critics: [c1, &w.critics[1]],
            ..w.params()
        };
        let mut g2 = vec![0.0; nc];
        td3.critic_loss(&p, &rows.transitions(), GAMMA, SMOOTHING, ws, [g, &mut g2])
    };
    let mut g = vec![0.0; nc];
    critic_loss(&w.critics[0], &mut ws, &mut g);
    let h = 1e-6;
    for k in (0..nc).step_by(nc / 23) {
        let mut c = w.critics[0].clone();
        c[k] += h;
        let up = critic_loss(&c, &mut ws, &mut vec![0.0; nc]);
        c[k] -= 2.0 * h;
        let down = critic_loss(&c, &mut ws, &mut vec![0.0; nc]);
        let fd = (up - down) / (2.0 * h);
        assert!(
            (fd - g[k]).abs() <= 1e-7 * g[k].abs().max(1.0),
            "critic 1 [{k}]: {fd} vs {}",
            g[k]
        );
    }
    let na = td3.actor.n_params();
    let mut g = vec![0.0; na];
    td3.actor_loss(&w.actor, &w.critics[0], &rows.obs, &mut ws, &mut g);
    for k in (0..na).step_by(na / 23) {
        let mut a = w.actor.clone();
        a[k] += h;
        let up = td3.actor_loss(&a, &w.critics[0], &rows.obs, &mut ws, &mut vec![0.0; na]);
        a[k] -= 2.0 * h;
        let down = td3.actor_loss(&a, &w.critics[0], &rows.obs, &mut ws, &mut vec![0.0; na]);
        let fd = (up - down) / (2.0 * h);
        assert!(
            (fd - g[k]).abs() <= 1e-7 * g[k].abs().max(1.0),
            "actor [{k}]: {fd} vs {}",
            g[k]
        );
    }
}
