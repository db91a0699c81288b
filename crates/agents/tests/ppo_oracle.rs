//! PPO against Stable-Baselines3 itself (`scripts/ppo-fixtures.py` wrote
//! `tests/fixtures/oracles/ppo_{losses,update}.safetensors` with SB3's `ActorCriticPolicy`,
//! `RolloutBuffer.compute_returns_and_advantage` and `PPO.train()`, in float64): GAE with episode
//! starts inside the rollout and a bootstrapped last value; log π, ρ and V of the batch; the
//! clipped surrogate, the value loss without and with clip_range_vf, the entropy loss and the
//! total loss, each with its gradient w.r.t. every parameter (policy MLP, log-std, value MLP);
//! a one-sample minibatch (not normalised); and one full update, 3 epochs × minibatches of
//! 8, 8, 8, 1 in SB3's permutations, Adam ε 1e-5, joint grad-norm clipping 0.5, with and
//! without value clipping; the update again in f32.
//!
//! Tolerances. f64: the same formulas in a different order of operations (torch sums the
//! action dimensions and the minibatch in its own order, its `clip_grad_norm_` takes the norm of
//! the per-tensor norms) differ in the last few bits: 1e-11 relative to max(|x|, 1) for values
//! and gradients, 1e-9 after the 12 Adam steps of the update (Adam divides by √v, which carries
//! early rounding into the step). f32: the same update in f32 against the f64 oracle, 2e-4 —
//! f32's 6e-8 unit roundoff through two tanh layers and 12 steps, well under the update's own
//! size (the weights move by ~1e-2). A wrong sign, a missing ½ on a tie or a clip on the wrong
//! side moves some value by far more than these.

use agents::ppo::{gae, Agent, Coefs, Minibatch, Ppo, PpoConfig, PpoWorkspace, RolloutBuffer};
use nn::Scalar;

const N: usize = 7;
const M: usize = 3;
const R: usize = 25;
const PI: [usize; 2] = [16, 12];
const VF: [usize; 2] = [10, 8];
const GAMMA: f64 = 0.99;
const LAMBDA: f64 = 0.95;
const CLIP: f64 = 0.2;
const CLIP_VF: f64 = 0.1;
const ENT: f64 = 0.01;
const VFC: f64 = 0.5;

struct Fixture(run::Decoded);

impl Fixture {
    fn load(name: &str) -> Self {
        let path = format!(
            "{}/../../tests/fixtures/oracles/{name}.safetensors",
            env!("CARGO_MANIFEST_DIR")
        );
        Fixture(run::decode(std::path::Path::new(&path)).unwrap())
    }

    fn t(&mut self, name: &str) -> Vec<f64> {
        let len = self.0.tensors[name].0.len();
        self.0.take(name, len, None).unwrap().1
    }

    fn s(&mut self, name: &str) -> f64 {
        self.t(name)[0]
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
    assert!(err <= tol, "{what}: {err:e} from SB3");
}

fn ppo() -> Ppo {
    Ppo::new(N, M, &PI, &VF)
}

/// θ = [policy MLP | log-std | value MLP] of the fixture's weights.
fn theta(f: &mut Fixture) -> Vec<f64> {
    let mut th = f.t("actor");
    th.extend(f.t("log_std"));
    th.extend(f.t("critic"));
    assert_eq!(th.len(), ppo().n_params());
    th
}

struct Batch {
    obs: Vec<f64>,
    actions: Vec<f64>,
    values: Vec<f64>,
    old_log_probs: Vec<f64>,
    advantages: Vec<f64>,
    returns: Vec<f64>,
}

impl Batch {
    fn load(f: &mut Fixture) -> Self {
        Batch {
            obs: f.t("obs"),
            actions: f.t("actions"),
            values: f.t("values"),
            old_log_probs: f.t("old_log_probs"),
            advantages: f.t("advantages"),
            returns: f.t("returns"),
        }
    }

    /// Rows `rows` as a minibatch's columns.
    fn rows(&self, rows: &[usize]) -> [Vec<f64>; 6] {
        let pick = |v: &[f64], w: usize| -> Vec<f64> {
            rows.iter()
                .flat_map(|&r| v[r * w..(r + 1) * w].to_vec())
                .collect()
        };
        [
            pick(&self.obs, N),
            pick(&self.actions, M),
            pick(&self.values, 1),
            pick(&self.old_log_probs, 1),
            pick(&self.advantages, 1),
            pick(&self.returns, 1),
        ]
    }
}

fn coefs(clip_vf: Option<f64>, weights: [f64; 3]) -> Coefs {
    Coefs {
        clip_range: CLIP,
        clip_range_vf: clip_vf,
        normalize_advantage: true,
        weights,
    }
}

#[test]
fn gae_is_sb3s_compute_returns_and_advantage() {
    let mut f = Fixture::load("ppo_losses");
    let (rew, val, starts) = (f.t("rewards"), f.t("values"), f.t("episode_starts"));
    let (last_v, last_done) = (f.s("last_value"), f.s("last_done") == 1.0);
    let (mut adv, mut ret) = (vec![], vec![]);
    gae(
        &rew, &val, &starts, last_v, last_done, GAMMA, LAMBDA, &mut adv, &mut ret,
    );
    close("advantages", &adv, &f.t("advantages"), 1e-12);
    close("returns", &ret, &f.t("returns"), 1e-12);
}

/// Each part of the loss and its gradient, on the whole batch and on one sample.
#[test]
fn losses_and_gradients_are_sb3s() {
    let mut f = Fixture::load("ppo_losses");
    let th = theta(&mut f);
    let b = Batch::load(&mut f);
    let ppo = ppo();
    let np = ppo.n_params();
    let na = ppo.n_actor();
    let npi = ppo.pi.n_params();
    for (prefix, rows) in [("", (0..R).collect::<Vec<_>>()), ("one_", vec![11])] {
        let cols = b.rows(&rows);
        let mb = Minibatch {
            obs: &cols[0],
            actions: &cols[1],
            old_values: &cols[2],
            old_log_probs: &cols[3],
            advantages: &cols[4],
            returns: &cols[5],
        };
        let cases: [(&str, Option<f64>, [f64; 3]); 6] = [
            ("policy_loss", None, [1.0, 0.0, 0.0]),
            ("entropy_loss", None, [0.0, 1.0, 0.0]),
            ("value_loss", None, [0.0, 0.0, 1.0]),
            ("clipped_value_loss", Some(CLIP_VF), [0.0, 0.0, 1.0]),
            ("loss", None, [1.0, ENT, VFC]),
            ("clipped_loss", Some(CLIP_VF), [1.0, ENT, VFC]),
        ];
        for (key, clip_vf, w) in cases {
            let mut ws = PpoWorkspace::default();
            let mut g = vec![f64::NAN; np];
            let p = ppo.loss(&th, &mb, &coefs(clip_vf, w), &mut ws, Some(&mut g));
            let at = |what: &str| format!("{prefix}{key}: {what}");
            close(
                &at("value"),
                &[p.loss],
                &[f.s(&format!("{prefix}{key}"))],
                1e-11,
            );
            let want = |f: &mut Fixture, part: &str| f.t(&format!("{prefix}grad_{key}_{part}"));
            close(
                &at("∂/∂ policy MLP"),
                &g[..npi],
                &want(&mut f, "actor"),
                1e-11,
            );
            close(
                &at("∂/∂ log_std"),
                &g[npi..na],
                &want(&mut f, "log_std"),
                1e-11,
            );
            close(
                &at("∂/∂ value MLP"),
                &g[na..],
                &want(&mut f, "critic"),
                1e-11,
            );
            if key == "policy_loss" {
                close(
                    &at("log π"),
                    ws.log_prob(),
                    &f.t(&format!("{prefix}log_prob")),
                    1e-11,
                );
                close(&at("ρ"), ws.ratio(), &f.t(&format!("{prefix}ratio")), 1e-11);
                close(&at("V"), ws.values(), &f.t(&format!("{prefix}v")), 1e-11);
            }
        }
    }
}

fn cfg(clip_vf: Option<f64>) -> PpoConfig {
    PpoConfig {
        n_steps: R,
        batch_size: 8,
        n_epochs: 3,
        learning_rate: 3e-3,
        gamma: GAMMA,
        gae_lambda: LAMBDA,
        clip_range: CLIP,
        clip_range_vf: clip_vf,
        ent_coef: ENT,
        vf_coef: VFC,
        max_grad_norm: 0.5,
        pi_arch: PI.to_vec(),
        vf_arch: VF.to_vec(),
        ..PpoConfig::default()
    }
}

fn buffer<T: Scalar>(f: &mut Fixture) -> RolloutBuffer<T> {
    let cast = |v: Vec<f64>| -> Vec<T> { v.into_iter().map(<T as Scalar>::from_f64).collect() };
    let mut buf = RolloutBuffer::<T>::new(N, M);
    buf.obs = cast(f.t("obs"));
    buf.actions = cast(f.t("actions"));
    buf.rewards = cast(f.t("rewards"));
    buf.episode_starts = cast(f.t("episode_starts"));
    buf.values = cast(f.t("values"));
    buf.log_probs = cast(f.t("old_log_probs"));
    let (last_v, last_done) = (
        <T as Scalar>::from_f64(f.s("last_value")),
        f.s("last_done") == 1.0,
    );
    buf.compute_returns_and_advantage(last_v, last_done, GAMMA, LAMBDA);
    buf
}

fn update_in<T: Scalar>(tol: f64) {
    let mut f = Fixture::load("ppo_losses");
    let th = theta(&mut f);
    let buf = buffer::<T>(&mut f);
    let mut u = Fixture::load("ppo_update");
    let perms: Vec<Vec<usize>> = u
        .t("perms")
        .chunks(R)
        .map(|p| p.iter().map(|&i| i as usize).collect())
        .collect();
    assert_eq!(perms.len(), 3);
    for (tag, clip_vf) in [("", None), ("vf_", Some(CLIP_VF))] {
        let c = cfg(clip_vf);
        let th_t: Vec<T> = th.iter().map(|&v| <T as Scalar>::from_f64(v)).collect();
        let mut agent = Agent::<T>::with_params(&c, ppo(), th_t);
        let log = agent.update_with(&buf, &c, &perms);
        let got: Vec<f64> = agent.theta.iter().map(|&v| Scalar::to_f64(v)).collect();
        let (na, npi) = (agent.ppo.n_actor(), agent.ppo.pi.n_params());
        let at = |what: &str| format!("update {tag}(dtype {}): {what}", std::any::type_name::<T>());
        close(
            &at("policy MLP"),
            &got[..npi],
            &u.t(&format!("{tag}actor")),
            tol,
        );
        close(
            &at("log_std"),
            &got[npi..na],
            &u.t(&format!("{tag}log_std")),
            tol,
        );
        close(
            &at("value MLP"),
            &got[na..],
            &u.t(&format!("{tag}critic")),
            tol,
        );
        // SB3's logged means over the 12 minibatches, and the last one's total loss
        close(
            &at("mean value loss"),
            &[log.value_loss],
            &u.t(&format!("{tag}value_loss_mean")),
            tol,
        );
        close(
            &at("mean policy loss"),
            &[log.policy_loss],
            &u.t(&format!("{tag}policy_loss_mean")),
            tol,
        );
        close(
            &at("last loss"),
            &[log.loss],
            &u.t(&format!("{tag}last_loss")),
            tol,
        );
        // the update moved the weights by far more than the tolerance
        let moved = got
            .iter()
            .zip(&th)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(moved > 100.0 * tol, "{}: moved only {moved:e}", at("θ"));
    }
}

#[test]
fn one_full_update_is_sb3s_train_in_f64() {
    update_in::<f64>(1e-9);
}

#[test]
fn one_full_update_is_sb3s_train_in_f32() {
    update_in::<f32>(2e-4);
}
