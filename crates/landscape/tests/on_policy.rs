//! The on-policy losses' derivatives (issue 32): the critic match loss with each sample's output
//! read and penalised (DQN's Huber of its action's value, PPO's clipped value in SB3's and
//! CleanRL's forms) and the policy losses (PPO's clipped surrogate, A2C's policy gradient, with
//! entropy, Gaussian, squashed and categorical). Each exact gradient against central differences
//! of the loss the landscape draws, each Hessian–vector product against differences of that
//! gradient (the match loss) or second differences of the loss (the policy's), and the trust
//! region's zero at the reference. Their values against SB3 and PyTorch are checked from Python
//! (python/tests/test_sb3_on_policy.py), where the peers are.

use landscape::critic::Penalty;
use landscape::grid::{MatchLoss, ParamLoss};
use landscape::hvp::{Hessian, MatchHessian};
use landscape::policy::{Dist, Objective, PolicyHessian, PolicyLoss, PolicyScratch};
use nn::{Activation, MlpSpec};
use rand::{Rng, SeedableRng};
use run::{Form, ValueClip};

fn draw(rng: &mut impl Rng, n: usize, s: f64) -> Vec<f64> {
    (0..n).map(|_| rng.gen_range(-s..s)).collect()
}

fn mlp(layers: Vec<usize>) -> MlpSpec {
    MlpSpec {
        layers,
        hidden_activation: Activation::Tanh,
        output_activation: Activation::Identity,
        output_scale: 1.0,
    }
}

/// Central differences of `f` at w along each coordinate, Richardson-extrapolated.
fn fd_gradient(f: &dyn Fn(&[f64]) -> f64, w: &[f64]) -> Vec<f64> {
    let d = |i: usize, h: f64| {
        let (mut p, mut m) = (w.to_vec(), w.to_vec());
        p[i] += h;
        m[i] -= h;
        (f(&p) - f(&m)) / (2.0 * h)
    };
    (0..w.len())
        .map(|i| (4.0 * d(i, 5e-5) - d(i, 1e-4)) / 3.0)
        .collect()
}

fn close(what: &str, got: &[f64], want: &[f64], rel: f64) {
    let scale = want.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    assert!(scale > 1e-6, "{what}: not trivially zero");
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert!(
            (g - w).abs() <= rel * scale,
            "{what}[{i}]: {g} vs {w} (scale {scale})"
        );
    }
}

/// The match loss of a Q(s, ·) network read at each sample's action under Huber, and of a
/// value network clipped against old values (SB3's and CleanRL's forms): the Hessian's gradient
/// against differences of the grid's loss, its products against differences of the gradient.
#[test]
fn penalised_match_loss_gradient_and_hessian_against_differences() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(32);
    let b = 24;
    let q = mlp(vec![3, 7, 4]);
    let v = mlp(vec![3, 7, 1]);
    let x = draw(&mut rng, 3 * b, 1.5);
    // targets spread so that Huber's residuals fall on both sides of 1
    let y = draw(&mut rng, b, 3.0);
    let old = draw(&mut rng, b, 1.0);
    let cases = [
        (
            "dqn huber",
            &q,
            Penalty {
                form: Form::Huber,
                select: Some((4, (0..b).map(|i| (i * 5) % 4).collect())),
                clip: None,
            },
        ),
        (
            "sb3 value clip",
            &v,
            Penalty {
                form: Form::Squared,
                select: None,
                clip: Some((
                    ValueClip {
                        range: 0.3,
                        pessimistic: false,
                    },
                    old.clone(),
                )),
            },
        ),
        (
            "cleanrl value clip",
            &v,
            Penalty {
                form: Form::Squared,
                select: None,
                clip: Some((
                    ValueClip {
                        range: 0.3,
                        pessimistic: true,
                    },
                    old.clone(),
                )),
            },
        ),
    ];
    for (what, spec, penalty) in cases {
        let w = draw(&mut rng, spec.n_params(), 0.8);
        let ml = MatchLoss {
            spec,
            inputs: x.clone(),
            targets: y.clone(),
            f32: false,
            critics: 1,
            coefficient: 0.7,
            penalty: penalty.clone(),
        };
        let loss = |w: &[f64]| ml.eval(w, &mut Default::default());
        let h = MatchHessian::with_penalty(spec, vec![&w], &x, &y, 0.7, &[], &penalty);
        close(
            &format!("{what} gradient"),
            &h.gradient(),
            &fd_gradient(&loss, &w),
            1e-6,
        );
        // the products against differences of the gradient along a direction
        let dir = draw(&mut rng, w.len(), 1.0);
        let grad = |s: f64| {
            let ws: Vec<f64> = w.iter().zip(&dir).map(|(a, d)| a + s * d).collect();
            MatchHessian::with_penalty(spec, vec![&ws], &x, &y, 0.7, &[], &penalty).gradient()
        };
        let fd: Vec<f64> = grad(1e-6)
            .iter()
            .zip(grad(-1e-6))
            .map(|(p, m)| (p - m) / 2e-6)
            .collect();
        close(&format!("{what} Hv"), &h.apply(&dir), &fd, 1e-5);
    }
}

/// A policy loss over `b` random samples of a [4, 6, width] MLP, with old log-probabilities
/// set so that the ratios at w spread over [0.5, 1.6]: some inside the clip range, some beyond
/// it on either side.
type Case = (MlpSpec, Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>);

fn policy_case(dist: Dist, seed: u64) -> Case {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let b = 32;
    let width = match dist {
        Dist::Gaussian { .. } => 2,
        Dist::Categorical { k } => k,
    };
    let spec = mlp(vec![4, 6, width]);
    let extra = if matches!(dist, Dist::Gaussian { .. }) {
        width
    } else {
        0
    };
    let w = draw(&mut rng, spec.n_params() + extra, 0.7);
    let states = draw(&mut rng, 4 * b, 1.0);
    let actions: Vec<f64> = match dist {
        Dist::Gaussian { .. } => draw(&mut rng, b * width, 0.9),
        Dist::Categorical { k } => (0..b).map(|i| ((i * 3) % k) as f64).collect(),
    };
    let adv = draw(&mut rng, b, 2.0);
    (spec, w, states, actions, adv)
}

#[allow(clippy::too_many_arguments)]
fn build<'a>(
    spec: &'a MlpSpec,
    dist: Dist,
    objective: Objective,
    ent_coef: f64,
    w: &[f64],
    states: Vec<f64>,
    actions: Vec<f64>,
    adv: Vec<f64>,
) -> PolicyLoss<'a> {
    let b = adv.len();
    let squash = matches!(dist, Dist::Gaussian { squash: true });
    let squash_correction = if squash {
        (0..b).map(|i| -0.1 * (i % 3) as f64).collect()
    } else {
        vec![]
    };
    let mut pl = PolicyLoss {
        spec,
        dist,
        states,
        actions,
        squash_correction,
        old_log_probs: vec![0.0; b],
        advantages: adv,
        objective,
        ent_coef,
        f32: false,
        reference_out: vec![],
        reference_log_std: w[spec.n_params()..].to_vec(),
    };
    pl.reference_out = spec
        .forward(
            &w[..spec.n_params()],
            &pl.states,
            b,
            &mut Default::default(),
        )
        .to_vec();
    // old log-probs for the ratio each sample should have at w: log π(w) − ln r_b
    pl.old_log_probs = pl
        .log_probs(w)
        .iter()
        .enumerate()
        .map(|(i, l)| l - ratio(i, b).ln())
        .collect();
    pl
}

/// The ratio sample i of b has at w: spread over [0.5, 1.6].
fn ratio(i: usize, b: usize) -> f64 {
    0.5 + 1.1 * (i as f64 / b as f64)
}

#[test]
fn policy_loss_gradients_and_hessians_against_differences() {
    let cases = [
        (
            "ppo gaussian",
            Dist::Gaussian { squash: false },
            Objective::Surrogate { clip: 0.2 },
            0.01,
        ),
        (
            "ppo squashed",
            Dist::Gaussian { squash: true },
            Objective::Surrogate { clip: 0.2 },
            0.05,
        ),
        (
            "ppo categorical",
            Dist::Categorical { k: 3 },
            Objective::Surrogate { clip: 0.2 },
            0.02,
        ),
        (
            "a2c gaussian",
            Dist::Gaussian { squash: false },
            Objective::Gradient,
            0.0,
        ),
        (
            "a2c categorical",
            Dist::Categorical { k: 4 },
            Objective::Gradient,
            0.03,
        ),
    ];
    for (i, (what, dist, objective, ent)) in cases.into_iter().enumerate() {
        let (spec, w, states, actions, adv) = policy_case(dist, 40 + i as u64);
        let pl = build(&spec, dist, objective, ent, &w, states, actions, adv);
        let loss = |w: &[f64]| pl.eval(w, &mut PolicyScratch::default());
        close(
            &format!("{what} gradient"),
            &pl.gradient(&w),
            &fd_gradient(&loss, &w),
            1e-6,
        );
        // vᵀHv against the loss's second difference along v
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7 + i as u64);
        let v = draw(&mut rng, w.len(), 1.0);
        let h = PolicyHessian {
            loss: &pl,
            w: &w,
            frozen: vec![],
        };
        let vhv: f64 = h.apply(&v).iter().zip(&v).map(|(a, b)| a * b).sum();
        let at = |s: f64| -> Vec<f64> { w.iter().zip(&v).map(|(a, b)| a + s * b).collect() };
        let e = 1e-3;
        let second = (loss(&at(e)) - 2.0 * loss(&w) + loss(&at(-e))) / (e * e);
        assert!(
            (vhv - second).abs() <= 1e-4 * second.abs().max(1e-2),
            "{what}: vᵀHv {vhv} vs the loss's second difference {second}"
        );
    }
}

/// At the policy that collected the rollout the KL is 0 and no ratio is clipped; away from it
/// the KL is positive.
#[test]
fn trust_region_is_zero_at_the_reference() {
    for (i, dist) in [Dist::Gaussian { squash: false }, Dist::Categorical { k: 3 }]
        .into_iter()
        .enumerate()
    {
        let objective = Objective::Surrogate { clip: 0.2 };
        let (spec, w, states, actions, adv) = policy_case(dist, 60 + i as u64);
        let mut pl = build(&spec, dist, objective, 0.0, &w, states, actions, adv);
        let mut s = PolicyScratch::default();
        // old log-probs of the reference itself: every ratio 1
        pl.old_log_probs = pl.log_probs(&w);
        let p = pl.point(&w, &mut s);
        assert_eq!(p.kl, 0.0, "{dist:?}: KL at the reference");
        assert_eq!(
            p.clip_fraction, 0.0,
            "{dist:?}: clip fraction at the reference"
        );
        let moved: Vec<f64> = w.iter().map(|x| x * 1.3 + 0.05).collect();
        let q = pl.point(&moved, &mut s);
        assert!(q.kl > 1e-3, "{dist:?}: KL {} away from the reference", q.kl);
    }
}
