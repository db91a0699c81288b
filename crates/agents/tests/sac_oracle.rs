//! Five SAC gradient steps against PyTorch (`scripts/sac-steps-fixtures.py` wrote
//! `tests/fixtures/oracles/sac_steps.safetensors` from SB3's `SAC.train` order in plain
//! PyTorch): Adam states carried over, the temperature's own step, Polyak targets, a replay
//! buffer that has wrapped, minibatches and noise given by the fixture; then the final actor's
//! deterministic action.

use agents::sac::{Agent, ReplayBuffer, SacConfig};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

const N: usize = 7;
const M: usize = 3;
const CAP: usize = 40;
const STEPS: usize = 5;

fn fixture() -> run::Decoded {
    run::decode(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../tests/fixtures/oracles/sac_steps.safetensors"
    )))
    .unwrap()
}

fn close(what: &str, got: &[f64], want: &[f64]) {
    assert_eq!(got.len(), want.len(), "{what}");
    let err = got
        .iter()
        .zip(want)
        .map(|(a, b)| (a - b).abs() / b.abs().max(1.0))
        .fold(0.0f64, f64::max);
    assert!(err < 1e-12, "{what}: {err:e} from PyTorch");
}

#[test]
fn five_gradient_steps_agree_with_pytorch() {
    let mut f = fixture();
    let mut t = |name: &str| f.take(name, f.tensors[name].0.len(), None).unwrap().1;
    let cfg = SacConfig {
        hidden: 16,
        batch_size: 8,
        lr: 3e-3,
        gamma: 0.99,
        tau: 0.05,
        buffer_size: CAP,
        ..SacConfig::default()
    };
    let mut agent = Agent::<f64>::new(&cfg, N, M, &mut ChaCha8Rng::seed_from_u64(0));
    agent.actor = t("init_actor");
    agent.critics = [t("init_critic1"), t("init_critic2")];
    agent.targets = agent.critics.clone();
    agent.log_alpha = 0.0;
    // 55 transitions into a ring of 40: the last 15 overwrite the first
    let (obs, acts, rews, obs2, dones) = (
        t("pushed_obs"),
        t("pushed_actions"),
        t("pushed_rewards"),
        t("pushed_next_obs"),
        t("pushed_dones"),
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
    for s in 0..STEPS {
        let idx: Vec<usize> = t(&format!("step{s}_idx"))
            .iter()
            .map(|&i| i as usize)
            .collect();
        let (eps, eps2) = (t(&format!("step{s}_eps")), t(&format!("step{s}_eps_next")));
        agent.gradient_step_with(&buf, &cfg, &idx, &eps, &eps2);
        close(
            &format!("step {s}: log α"),
            &[agent.log_alpha],
            &t(&format!("step{s}_log_alpha")),
        );
        close(
            &format!("step {s}: actor"),
            &agent.actor,
            &t(&format!("step{s}_actor")),
        );
        for k in 0..2 {
            let what = format!("step {s}: critic {}", k + 1);
            close(
                &what,
                &agent.critics[k],
                &t(&format!("step{s}_critic{}", k + 1)),
            );
            let what = format!("step {s}: target {}", k + 1);
            close(
                &what,
                &agent.targets[k],
                &t(&format!("step{s}_target{}", k + 1)),
            );
        }
    }
    // the deterministic action tanh(μ(s)) of the final actor
    let (states, want) = (t("deterministic_obs"), t("deterministic_actions"));
    for (k, s) in states.chunks(N).enumerate() {
        let mut a = [0.0; M];
        agent.act_deterministic(s, &mut a);
        close(
            &format!("deterministic action {k}"),
            &a,
            &want[k * M..(k + 1) * M],
        );
    }
}
