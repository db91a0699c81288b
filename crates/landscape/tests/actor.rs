//! Actor loss landscapes (eq. 4.4) of synthetic runs whose answer is known: a construction
//! where the loss is a closed-form function of the plane coordinates, and a general nonlinear
//! one checked point by point against a forward pass written out here (independent of `nn`).

mod common;

use common::mlp;
use landscape::{actor_landscape, critic_landscape, DirectionKind, Options, Reference};
use nn::{Activation, MlpSpec};
use rand::{Rng, SeedableRng};
use run::{ReferenceBatch, RunWriter};
use std::sync::atomic::{AtomicUsize, Ordering};

fn spec(layers: Vec<usize>, out: Activation, scale: f64) -> MlpSpec {
    MlpSpec {
        layers,
        hidden_activation: Activation::Tanh,
        output_activation: out,
        output_scale: scale,
    }
}

fn batch(states: &[Vec<f64>], m: usize) -> ReferenceBatch {
    let k = states.len();
    ReferenceBatch {
        rollout: None,
        state_dim: states[0].len(),
        action_dim: m,
        states: states.concat(),
        actions: vec![0.1; k * m],
        costs: vec![0.0; k],
        next_states: states.concat(),
        next_actions: vec![0.1; k * m],
        dones: vec![0.0; k],
        td_targets: vec![0.0; k],
        episode: None,
        ..Default::default()
    }
}

/// A planted 2-D trajectory ending at (0, 0) (the reference).
fn coords() -> Vec<(f64, f64)> {
    (0..25)
        .map(|k| {
            let s = k as f64 / 24.0;
            (
                1.5 * (1.0 - s) - 0.2 * (5.0 * s).sin(),
                -0.8 * (1.0 - s) + 0.4 * (3.0 * s).cos() - 0.4,
            )
        })
        .chain([(0.0, 0.0)])
        .collect()
}

// ---- closed form -------------------------------------------------------------------------
//
// Actor [2, 3, 2], tanh hidden, tanh output × 0.5, output weights 0 and output bias c: the
// action is u = 0.5·tanh(c + s) whatever the state, s the output-bias perturbation. Critic
// [4, 1] linear: J = p·x + q·u + b₀. Hence eq. 4.4 is
//     L(s) = p·x̄ + b₀ + 0.5·(q₁ tanh(c₁ + s₁) + q₂ tanh(c₂ + s₂)),   x̄ = mean of D.
// The actor snapshots move only the output bias: w_k = w_r + a_k e_{b1} + b_k e_{b2}.

const P: [f64; 2] = [0.7, -0.4];
const Q: [f64; 2] = [1.3, -0.8];
const B0: f64 = 0.25;
const C: [f64; 2] = [0.3, -0.2];
const BIAS: [usize; 2] = [15, 16]; // [2, 3, 2]: 6 + 3 hidden, 6 output weights, then the bias

struct ClosedForm {
    _dir: tempfile::TempDir,
    run: run::Run,
    trace_mean: [f64; 2],
    batch_mean: [f64; 2],
    coords: Vec<(f64, f64)>,
}

fn closed_form_run(with_trace: bool) -> ClosedForm {
    let t = tempfile::tempdir().unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let actor = spec(vec![2, 3, 2], Activation::Tanh, 0.5);
    let critic = spec(vec![4, 1], Activation::Identity, 1.0);
    assert_eq!(actor.n_params(), 17);
    let mut wr: Vec<f64> = actor.init_uniform(&mut rng, 0.8);
    wr[9..15].iter_mut().for_each(|v| *v = 0.0);
    wr[BIAS[0]] = C[0];
    wr[BIAS[1]] = C[1];
    let wc = [P[0], P[1], Q[0], Q[1], B0];
    let dir = t.path().join("run");
    let mut w =
        RunWriter::create(&dir, common::cost_critic(critic.clone(), actor.clone())).unwrap();
    let cs = coords();
    let n = cs.len();
    for (k, (a, b)) in cs.iter().enumerate() {
        let mut wk = wr.clone();
        wk[BIAS[0]] += a;
        wk[BIAS[1]] += b;
        // earlier critics differ: only the reference (last) one may be used
        let ck: Vec<f64> = wc.iter().map(|v| v + 0.1 * (n - 1 - k) as f64).collect();
        w.snapshot(k as u64, k as u64, &[("critic", &ck), ("actor", &wk)])
            .unwrap();
    }
    let trace: Vec<Vec<f64>> = (0..30)
        .map(|_| vec![rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0)])
        .collect();
    let refs: Vec<Vec<f64>> = (0..12)
        .map(|_| vec![rng.gen_range(2.0..4.0), rng.gen_range(-4.0..-2.0)])
        .collect();
    if with_trace {
        for (s, x) in trace.iter().enumerate() {
            w.trace_state(s as u64 * 10, x, 0.5).unwrap();
        }
    }
    w.reference("final", &batch(&refs, 2)).unwrap();
    w.finish(false).unwrap();
    let mean = |v: &[Vec<f64>]| {
        let k = v.len() as f64;
        [
            v.iter().map(|x| x[0]).sum::<f64>() / k,
            v.iter().map(|x| x[1]).sum::<f64>() / k,
        ]
    };
    ClosedForm {
        _dir: t,
        run: run::Run::open(&dir).unwrap(),
        trace_mean: mean(&trace),
        batch_mean: mean(&refs),
        coords: cs,
    }
}

fn closed_form_loss(xbar: [f64; 2], s: [f64; 2]) -> f64 {
    P[0] * xbar[0]
        + P[1] * xbar[1]
        + B0
        + 0.5 * (Q[0] * (C[0] + s[0]).tanh() + Q[1] * (C[1] + s[1]).tanh())
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * b.abs().max(1.0)
}

#[test]
fn actor_loss_on_an_output_bias_plane_is_the_closed_form_eq_4_4() {
    let p = closed_form_run(true);
    let l = actor_landscape(
        &p.run,
        &Options {
            grid: 21,
            ..Default::default()
        },
        &|| {},
    )
    .unwrap();
    let js = &l.json;
    assert_eq!(js.net, run::NetKind::Actor);
    assert_eq!(js.probe.as_deref(), Some("trace"));
    assert_eq!(js.probe_dropped, Some(0));
    assert_eq!(js.batch_size, 30);
    assert_eq!(
        l.center.len(),
        17,
        "the plane lives in the actor's parameters"
    );
    // the snapshots span exactly the two output-bias axes
    assert!((js.explained_variance[0] + js.explained_variance[1] - 1.0).abs() < 1e-12);
    for (i, (d, e)) in l.delta.iter().zip(&l.eta).enumerate() {
        if !BIAS.contains(&i) {
            assert!(d.abs() < 1e-12 && e.abs() < 1e-12, "{i}: {d} {e}");
        }
    }
    // the projection gives back the planted displacement of each snapshot
    for (k, &(a, b)) in p.coords.iter().enumerate() {
        let [al, be] = js.trajectory[k];
        for (c, want) in [a, b].iter().enumerate() {
            let got = al * l.delta[BIAS[c]] + be * l.eta[BIAS[c]];
            assert!((got - want).abs() < 1e-10, "snapshot {k}: {got} vs {want}");
        }
        assert!(js.trajectory_residual[k] < 1e-8);
        let want = closed_form_loss(p.trace_mean, [a, b]);
        assert!(close(js.trajectory_loss[k], want, 1e-12), "{k}");
        assert!(close(js.plane_loss_at_trajectory[k], want, 1e-10), "{k}");
    }
    assert!(close(
        js.loss_at_reference,
        closed_form_loss(p.trace_mean, [0.0, 0.0]),
        1e-12
    ));
    // every grid value
    let nb = js.beta.len();
    for (i, a) in js.alpha.iter().enumerate() {
        for (j, b) in js.beta.iter().enumerate() {
            let s = [
                a * l.delta[BIAS[0]] + b * l.eta[BIAS[0]],
                a * l.delta[BIAS[1]] + b * l.eta[BIAS[1]],
            ];
            let want = closed_form_loss(p.trace_mean, s);
            assert!(close(l.loss[i * nb + j], want, 1e-12), "({i}, {j})");
        }
    }
    // same grid rule as the critic: ±1.25 × the trajectory's extent (at least 1)
    let ext = js.trajectory.iter().map(|t| t[0].abs()).fold(0.0, f64::max);
    assert!((js.alpha[20] - (1.25 * ext).max(1.0)).abs() < 1e-12);
    assert_eq!(js.alpha[10], 0.0);
    // the critic landscape of the same run is unaffected and says it is the critic's
    let c = critic_landscape(&p.run, &Options::default(), &|| {}).unwrap();
    assert_eq!(c.json.net, run::NetKind::Critic);
    assert_eq!(c.json.probe, None);
    let text = serde_json::to_string(&c.json).unwrap();
    assert!(
        !text.contains("\"probe\""),
        "critic JSON has no probe field"
    );
}

#[test]
fn without_a_trace_the_probe_states_are_the_reference_batch() {
    let p = closed_form_run(false);
    let l = actor_landscape(
        &p.run,
        &Options {
            grid: 5,
            ..Default::default()
        },
        &|| {},
    )
    .unwrap();
    assert_eq!(l.json.probe.as_deref(), Some("reference:final"));
    assert_eq!(l.json.batch_size, 12);
    let want = closed_form_loss(p.batch_mean, [0.0, 0.0]);
    assert!(close(l.json.loss_at_reference, want, 1e-12));
    // and it differs from what the trace's states would give (the test can tell them apart)
    assert!((want - closed_form_loss(p.trace_mean, [0.0, 0.0])).abs() > 0.5);
    let text = serde_json::to_string(&l.json).unwrap();
    assert!(text.contains("\"net\":\"actor\"") && text.contains("\"probe\":\"reference:final\""));
}

// ---- general nonlinear nets --------------------------------------------------------------

const AL: [usize; 3] = [3, 4, 2];
const CL: [usize; 3] = [5, 6, 1];
const SCALE: f64 = 2.0;

struct General {
    _dir: tempfile::TempDir,
    run: run::Run,
    probe: Vec<Vec<f64>>,
}

/// Actor [3, 4, 2] (tanh, tanh × 2), critic [5, 6, 1] (tanh, linear); actor snapshots on a
/// plane through w_r with full-vector directions; critic snapshots all different; episodes
/// numbered k + 1 so `episode-N` picks snapshot N − 1. `soft`: the SAC form instead, a
/// squashed-Gaussian actor [3, 4, 4] with twin critics, their targets and log α.
fn general_run(soft: bool) -> General {
    let t = tempfile::tempdir().unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(17);
    let actor = if soft {
        spec(vec![3, 4, 4], Activation::Identity, 1.0)
    } else {
        spec(AL.to_vec(), Activation::Tanh, SCALE)
    };
    let critic = spec(CL.to_vec(), Activation::Identity, 1.0);
    let (pa, pc) = (actor.n_params(), critic.n_params());
    let wr: Vec<f64> = actor.init_uniform(&mut rng, 0.7);
    let d1: Vec<f64> = (0..pa).map(|_| rng.gen_range(-0.3..0.3)).collect();
    let d2: Vec<f64> = (0..pa).map(|_| rng.gen_range(-0.3..0.3)).collect();
    let header = if soft {
        common::soft(critic, actor, &[run::Role::Critic], 1.0)
    } else {
        common::cost_critic(critic, actor)
    };
    let dir = t.path().join("run");
    let mut w = RunWriter::create(&dir, header).unwrap();
    for (k, (a, b)) in coords().iter().enumerate() {
        let wk: Vec<f64> = (0..pa).map(|i| wr[i] + a * d1[i] + b * d2[i]).collect();
        let ck: Vec<f64> = (0..pc).map(|_| rng.gen_range(-0.9..0.9)).collect();
        let (step, episode) = (k as u64 * 100, k as u64 + 1);
        if soft {
            let nets = ["critic", "critic2", "critic_target", "critic2_target"]
                .map(|n| (n, ck.as_slice()));
            let row = [&nets[..], &[("actor", &wk), ("log_alpha", &[0.0])]].concat();
            w.snapshot(step, episode, &row).unwrap();
        } else {
            w.snapshot(step, episode, &[("critic", &ck), ("actor", &wk)])
                .unwrap();
        }
    }
    let probe: Vec<Vec<f64>> = (0..40)
        .map(|_| (0..3).map(|_| rng.gen_range(-1.5..1.5)).collect())
        .collect();
    for (s, x) in probe.iter().enumerate() {
        w.trace_state(s as u64, x, 0.0).unwrap();
    }
    w.reference("final", &batch(&probe, 2)).unwrap();
    w.finish(false).unwrap();
    General {
        _dir: t,
        run: run::Run::open(&dir).unwrap(),
        probe,
    }
}

fn actor_loss_by_hand(wa: &[f64], wc: &[f64], probe: &[Vec<f64>]) -> f64 {
    probe
        .iter()
        .map(|x| {
            let u = mlp(&AL, true, SCALE, wa, x);
            mlp(&CL, false, 1.0, wc, &[x.clone(), u].concat())[0]
        })
        .sum::<f64>()
        / probe.len() as f64
}

#[test]
fn nonlinear_actor_landscape_matches_a_hand_forward_with_the_reference_critic() {
    let g = general_run(false);
    // the temporal reference episode-8: actor and critic both from snapshot 7
    let l = actor_landscape(
        &g.run,
        &Options {
            grid: 11,
            reference: Reference::Episode(8),
            ..Default::default()
        },
        &|| {},
    )
    .unwrap();
    let js = &l.json;
    assert_eq!(js.reference_snapshot, 7);
    assert_eq!(js.reference_episode, 8);
    assert_eq!(l.center, g.run.actor.row(7));
    assert_eq!(js.trajectory[7], [0.0, 0.0]);
    let wc = g.run.critic.row(7);
    assert!(js.trajectory_residual.iter().all(|r| *r < 1e-8));
    for k in 0..g.run.actor.rows {
        let want = actor_loss_by_hand(g.run.actor.row(k), wc, &g.probe);
        assert!(close(js.trajectory_loss[k], want, 1e-12), "{k}");
        assert!(close(js.plane_loss_at_trajectory[k], want, 1e-9), "{k}");
    }
    let nb = js.beta.len();
    for (i, a) in js.alpha.iter().enumerate().step_by(3) {
        for (j, b) in js.beta.iter().enumerate().step_by(2) {
            let w: Vec<f64> = l
                .center
                .iter()
                .zip(l.delta.iter().zip(&l.eta))
                .map(|(c, (d, e))| c + a * d + b * e)
                .collect();
            let want = actor_loss_by_hand(&w, wc, &g.probe);
            assert!(close(l.loss[i * nb + j], want, 1e-12), "({i}, {j})");
        }
    }
    // the final reference uses the last critic
    let f = actor_landscape(
        &g.run,
        &Options {
            grid: 3,
            ..Default::default()
        },
        &|| {},
    )
    .unwrap();
    let last = g.run.actor.rows - 1;
    let want = actor_loss_by_hand(g.run.actor.row(last), g.run.critic.row(last), &g.probe);
    assert!(close(f.json.loss_at_reference, want, 1e-12));
}

#[test]
fn actor_grid_is_bit_identical_on_one_and_two_threads() {
    let g = general_run(false);
    let o = Options {
        grid: 41,
        ..Default::default()
    };
    let on = |n: usize| {
        let ticks = AtomicUsize::new(0);
        let l = rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .unwrap()
            .install(|| {
                actor_landscape(&g.run, &o, &|| {
                    ticks.fetch_add(1, Ordering::Relaxed);
                })
            })
            .unwrap();
        assert_eq!(ticks.load(Ordering::Relaxed), 41 * 41);
        l
    };
    let (a, b) = (on(1), on(2));
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<u64>>();
    assert_eq!(bits(&a.loss), bits(&b.loss));
    assert_eq!(bits(&a.json.trajectory_loss), bits(&b.json.trajectory_loss));
    assert!(a.loss.iter().all(|v| v.is_finite()));
}

#[test]
fn actor_directions_use_the_actor_spec_and_sac_runs_need_noise_draws() {
    let g = general_run(false);
    let f = actor_landscape(
        &g.run,
        &Options {
            directions: DirectionKind::Filter,
            grid: 5,
            seed: 2,
            ..Default::default()
        },
        &|| {},
    )
    .unwrap();
    for lr in g.run.analysis().networks.actor.mlp.layer_ranges() {
        for o in 0..lr.n_out {
            let r = lr.weight.start + o * lr.n_in..lr.weight.start + (o + 1) * lr.n_in;
            let nd: f64 = f.delta[r.clone()].iter().map(|v| v * v).sum::<f64>().sqrt();
            let nw: f64 = f.center[r].iter().map(|v| v * v).sum::<f64>().sqrt();
            assert!((nd - nw).abs() < 1e-12 * nw.max(1.0));
        }
        assert!(f.delta[lr.bias.clone()].iter().all(|v| *v == 0.0));
    }
    let r = actor_landscape(
        &g.run,
        &Options {
            directions: DirectionKind::Random,
            grid: 5,
            ..Default::default()
        },
        &|| {},
    )
    .unwrap();
    assert_eq!(r.delta.len(), g.run.actor.cols);
    assert!(r.json.direction_cosine.abs() < 1e-12);

    let s = general_run(true);
    let e = actor_landscape(&s.run, &Options::default(), &|| {})
        .err()
        .unwrap();
    // a SAC run's actor loss needs the frozen draws ε′ of its reference batch
    assert!(e.0.contains("next_noise"), "{}", e.0);
    let e = actor_landscape(
        &g.run,
        &Options {
            reference: Reference::Episode(99),
            ..Default::default()
        },
        &|| {},
    )
    .err()
    .unwrap();
    assert!(e.0.contains("episode 99"), "{}", e.0);
}
