//! The losses a run's analysis section defines, evaluated by the landscape exactly as written:
//! SB3's twin-critic match loss ½·Σ MSE (the critics' parameters side by side on one plane),
//! TD3's actor loss −Q₁(x, π(x)) on the reference states, and networks without biases, whose
//! bias slots no direction moves. Every value is checked against a forward pass written out
//! in `common::mlp`, independent of `nn`.

mod common;

use common::mlp;
use landscape::{actor_landscape, critic_landscape, DirectionKind, Options};
use nn::{Activation, MlpSpec};
use rand::{Rng, SeedableRng};
use run::{ReferenceBatch, Role, RunWriter};

fn tanh_net(layers: Vec<usize>, out: Activation, scale: f64) -> MlpSpec {
    MlpSpec {
        layers,
        hidden_activation: Activation::Tanh,
        output_activation: out,
        output_scale: scale,
    }
}

/// State 3, action 2; critic [5, 6, 1], actor [3, 4, 2] (tanh × 1.5 or squashed [3, 4, 4]).
const CL: [usize; 3] = [5, 6, 1];

fn batch(rng: &mut rand_chacha::ChaCha8Rng, k: usize, noise: bool) -> ReferenceBatch {
    let mut v = |n: usize, lo: f64, hi: f64| (0..n).map(|_| rng.gen_range(lo..hi)).collect();
    ReferenceBatch {
        rollout: None,
        state_dim: 3,
        action_dim: 2,
        states: v(3 * k, -1.5, 1.5),
        actions: v(2 * k, -1.0, 1.0),
        costs: v(k, -1.0, 0.0),
        next_states: v(3 * k, -1.5, 1.5),
        next_actions: v(2 * k, -1.0, 1.0),
        dones: vec![0.0; k],
        td_targets: v(k, -2.0, 2.0),
        step: Some(500),
        next_noise: if noise { v(2 * k, -2.0, 2.0) } else { vec![] },
        ..Default::default()
    }
}

fn rows(b: &ReferenceBatch) -> Vec<(Vec<f64>, Vec<f64>)> {
    (0..b.len())
        .map(|i| {
            (
                b.states[3 * i..3 * i + 3].to_vec(),
                b.actions[2 * i..2 * i + 2].to_vec(),
            )
        })
        .collect()
}

/// A run of six snapshots (steps 0, 100, …, 500) with the given header; `extra` names the
/// snapshot tensors beside critic and actor, each a fresh random vector of its width.
fn write(header: run::Header, b: &ReferenceBatch, seed: u64) -> (tempfile::TempDir, run::Run) {
    let t = tempfile::tempdir().unwrap();
    let dir = t.path().join("run");
    let a = header.analysis.clone();
    let mut w = RunWriter::create(&dir, header).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    for k in 0..6u64 {
        let vals: Vec<(String, Vec<f64>)> = a
            .snapshots
            .iter()
            .map(|(name, role)| {
                let width = role.network().map_or(1, |n| a.net(n).n_params());
                let v = (0..width).map(|_| rng.gen_range(-0.6..0.6)).collect();
                (name.clone(), v)
            })
            .collect();
        let row: Vec<(&str, &[f64])> = vals.iter().map(|(n, v)| (n.as_str(), &v[..])).collect();
        w.snapshot(k * 100, 0, &row).unwrap();
    }
    w.reference("final", b).unwrap();
    w.finish(false).unwrap();
    let run = run::Run::open(&dir).unwrap();
    (t, run)
}

#[test]
fn sb3s_twin_critic_loss_is_half_the_summed_mses_over_both_critics_parameters() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(21);
    let b = batch(&mut rng, 24, true);
    let critic = tanh_net(CL.to_vec(), Activation::Identity, 1.0);
    let actor = tanh_net(vec![3, 4, 4], Activation::Identity, 1.0);
    let pc = critic.n_params();
    let header = common::soft(critic, actor, &[Role::Critic, Role::Critic2], 0.5);
    let (_t, run) = write(header, &b, 5);
    let l = critic_landscape(
        &run,
        &Options {
            grid: 7,
            ..Default::default()
        },
        &|| {},
    )
    .unwrap();
    assert_eq!(l.json.perturbed, vec![Role::Critic, Role::Critic2]);
    assert_eq!(l.json.loss["coefficient"], 0.5);
    assert_eq!(l.center.len(), 2 * pc, "both critics lie on the plane");
    let (c1, c2) = (
        run.critic.row(5),
        run.snapshots(Role::Critic2).unwrap().row(5),
    );
    assert_eq!(&l.center[..pc], c1);
    assert_eq!(&l.center[pc..], c2);
    // ½ (MSE(Q₁, y) + MSE(Q₂, y)) by hand at every grid point
    let data = rows(&b);
    let mse = |w: &[f64]| {
        data.iter()
            .zip(&b.td_targets)
            .map(|((x, u), y)| {
                (mlp(&CL, false, 1.0, w, &[x.clone(), u.clone()].concat())[0] - y).powi(2)
            })
            .sum::<f64>()
            / data.len() as f64
    };
    let (na, nb) = (l.json.alpha.len(), l.json.beta.len());
    for i in 0..na {
        for j in 0..nb {
            let w: Vec<f64> = (0..2 * pc)
                .map(|q| l.center[q] + l.json.alpha[i] * l.delta[q] + l.json.beta[j] * l.eta[q])
                .collect();
            let want = 0.5 * (mse(&w[..pc]) + mse(&w[pc..]));
            let got = l.loss[i * nb + j];
            assert!(
                (got - want).abs() <= 1e-12 * want,
                "({i}, {j}): {got} vs {want}"
            );
        }
    }
    assert!((l.json.loss_at_reference - 0.5 * (mse(c1) + mse(c2))).abs() < 1e-12);
    // the path: each snapshot's true loss over both critics
    for k in 0..6 {
        let c2k = run.snapshots(Role::Critic2).unwrap().row(k);
        let want = 0.5 * (mse(run.critic.row(k)) + mse(c2k));
        assert!((l.json.trajectory_loss[k] - want).abs() < 1e-12 * want);
    }
}

#[test]
fn td3s_actor_loss_is_minus_q1_of_the_deterministic_action_on_the_reference_states() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(8);
    let b = batch(&mut rng, 20, false);
    let critic = tanh_net(CL.to_vec(), Activation::Identity, 1.0);
    let actor = tanh_net(vec![3, 4, 2], Activation::Tanh, 1.0);
    let mut h = common::cost_critic(critic, actor);
    let a = &mut h.analysis;
    a.signal = run::Signal::Reward;
    a.action = run::ActionSpace::symmetric(2, 2.0, 2.0);
    a.snapshots.insert("critic2".into(), Role::Critic2);
    a.snapshots.insert("actor_target".into(), Role::ActorTarget);
    a.critic_loss.critics = vec![Role::Critic, Role::Critic2];
    a.actor_loss = run::ActorLoss::CriticValue {
        critic: Role::Critic,
        sign: -1.0,
        probe: run::Probe::States,
    };
    let (_t, run) = write(h, &b, 9);
    let l = actor_landscape(
        &run,
        &Options {
            grid: 5,
            directions: DirectionKind::Random,
            ..Default::default()
        },
        &|| {},
    )
    .unwrap();
    assert_eq!(l.json.probe.as_deref(), Some("reference:final"));
    assert_eq!(l.json.loss["sign"], -1.0);
    let wc = run.critic.row(5);
    let states: Vec<Vec<f64>> = rows(&b).into_iter().map(|(x, _)| x).collect();
    let nb = l.json.beta.len();
    for (i, al) in l.json.alpha.iter().enumerate() {
        for (j, be) in l.json.beta.iter().enumerate() {
            let wa: Vec<f64> = (0..l.center.len())
                .map(|q| l.center[q] + al * l.delta[q] + be * l.eta[q])
                .collect();
            let want = -states
                .iter()
                .map(|x| {
                    let u = mlp(&[3, 4, 2], true, 1.0, &wa, x);
                    mlp(&CL, false, 1.0, wc, &[x.clone(), u].concat())[0]
                })
                .sum::<f64>()
                / states.len() as f64;
            let got = l.loss[i * nb + j];
            assert!(
                (got - want).abs() <= 1e-12 * want.abs().max(1.0),
                "{got} vs {want}"
            );
        }
    }
}

#[test]
fn no_direction_moves_the_bias_slots_of_a_network_without_biases() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
    let b = batch(&mut rng, 10, false);
    let critic = tanh_net(CL.to_vec(), Activation::Identity, 1.0);
    let actor = tanh_net(vec![3, 4, 2], Activation::Tanh, 1.0);
    let biases: Vec<std::ops::Range<usize>> =
        critic.layer_ranges().into_iter().map(|l| l.bias).collect();
    let mut h = common::cost_critic(critic, actor);
    h.analysis.networks.critic.bias = false;
    let (_t, run) = write(h, &b, 3);
    for directions in [DirectionKind::Random, DirectionKind::Filter] {
        let l = critic_landscape(
            &run,
            &Options {
                grid: 5,
                directions,
                ..Default::default()
            },
            &|| {},
        )
        .unwrap();
        for r in &biases {
            assert!(l.delta[r.clone()]
                .iter()
                .chain(&l.eta[r.clone()])
                .all(|v| *v == 0.0));
        }
        // the pair stays orthonormal with the slots left out
        if directions == DirectionKind::Random {
            let dot = |x: &[f64], y: &[f64]| x.iter().zip(y).map(|(a, b)| a * b).sum::<f64>();
            assert!((dot(&l.delta, &l.delta) - 1.0).abs() < 1e-12);
            assert!(dot(&l.delta, &l.eta).abs() < 1e-12);
            assert!(l.delta.iter().filter(|v| **v != 0.0).count() > 30);
        }
    }
}
