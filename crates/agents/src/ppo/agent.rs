//! The PPO agent: θ = [policy MLP | log-std | value MLP] with its one Adam, the rollout buffer,
//! one full update in SB3's `PPO.train` order, and the snapshots and reference batches of a run.

use super::config::PpoConfig;
use super::losses::{gae, log_prob, Coefs, LossParts, Minibatch, Ppo, PpoWorkspace};
use nn::{clip_grad_norm, Adam, Scalar, Workspace};
use rand::seq::SliceRandom;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use run::{ReferenceBatch, RunError, RunWriter};

fn c<T: Scalar>(v: f64) -> T {
    <T as Scalar>::from_f64(v)
}

pub(super) fn cast<T: Scalar>(v: &[f64]) -> Vec<T> {
    v.iter().map(|&x| c(x)).collect()
}

pub(super) fn to_f64<T: Scalar>(v: &[T]) -> Vec<f64> {
    v.iter().map(|&x| Scalar::to_f64(x)).collect()
}

/// SB3's `RolloutBuffer` for one environment, plus what a reference batch needs beside it: the
/// plant's own rewards, the states after each step and whether they were terminal.
#[derive(Clone, Debug, Default)]
pub struct RolloutBuffer<T> {
    pub n_obs: usize,
    pub n_act: usize,
    /// sₜ [len, n]
    pub obs: Vec<T>,
    /// the unclipped sample aₜ [len, m]
    pub actions: Vec<T>,
    /// SB3's rewards: the plant's, plus γ·V(sₜ₊₁) where the time limit truncated the episode
    pub rewards: Vec<T>,
    /// 1 where sₜ is the first state of an episode
    pub episode_starts: Vec<T>,
    /// V(sₜ) and log π(aₜ|sₜ) of the collecting policy
    pub values: Vec<T>,
    pub log_probs: Vec<T>,
    pub advantages: Vec<T>,
    pub returns: Vec<T>,
    /// the plant's reward −cost of each step
    pub plant_rewards: Vec<f64>,
    /// the state after each step (the terminal one where an episode ended) [len, n]
    pub next_obs: Vec<f64>,
    /// 1 where that state is terminal (a failure; a truncation is not)
    pub dones: Vec<f64>,
}

impl<T: Scalar> RolloutBuffer<T> {
    pub fn new(n_obs: usize, n_act: usize) -> Self {
        Self {
            n_obs,
            n_act,
            ..Self::default()
        }
    }

    pub fn len(&self) -> usize {
        self.values.len()
    }

    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }

    pub fn clear(&mut self) {
        let (n, m) = (self.n_obs, self.n_act);
        *self = Self::new(n, m);
    }

    /// SB3's `compute_returns_and_advantage(last_values, dones)`.
    pub fn compute_returns_and_advantage(
        &mut self,
        last_value: T,
        last_done: bool,
        gamma: f64,
        lambda: f64,
    ) {
        gae(
            &self.rewards,
            &self.values,
            &self.episode_starts,
            last_value,
            last_done,
            gamma,
            lambda,
            &mut self.advantages,
            &mut self.returns,
        );
    }
}

/// Losses of one full update, means over its minibatches as SB3 logs them.
#[derive(Clone, Copy, Debug, Default)]
pub struct UpdateLog {
    pub policy_loss: f64,
    pub value_loss: f64,
    pub entropy_loss: f64,
    pub clip_fraction: f64,
    /// the last minibatch's total loss (SB3's `train/loss`)
    pub loss: f64,
    /// whether every minibatch's losses were finite
    pub finite: bool,
}

/// The agent's state: θ, its Adam (SB3: one `Adam(policy.parameters(), eps=1e-5)`), workspaces.
pub struct Agent<T: Scalar> {
    pub ppo: Ppo,
    /// [policy MLP | log-std | value MLP]
    pub theta: Vec<T>,
    opt: Adam<T>,
    ws: PpoWorkspace<T>,
    act_ws: Workspace<T>,
    grad: Vec<T>,
    mb: [Vec<T>; 6],
}

impl<T: Scalar> Agent<T> {
    /// SB3's init (orthogonal, see [`Ppo::init`]) from `rng`.
    pub fn new(cfg: &PpoConfig, n_obs: usize, n_act: usize, rng: &mut ChaCha8Rng) -> Self {
        let ppo = Ppo::new(n_obs, n_act, &cfg.pi_arch, &cfg.vf_arch);
        let theta = ppo.init(cfg.log_std_init, rng);
        Self::with_params(cfg, ppo, cast(&theta))
    }

    /// An agent at given parameters θ (an outside implementation's, to check against it).
    pub fn with_params(cfg: &PpoConfig, ppo: Ppo, theta: Vec<T>) -> Self {
        assert_eq!(theta.len(), ppo.n_params(), "θ length");
        let mut opt = Adam::new(theta.len(), c::<T>(cfg.learning_rate));
        opt.eps = c(cfg.adam_eps);
        Self {
            grad: vec![T::zero(); theta.len()],
            opt,
            ws: PpoWorkspace::default(),
            act_ws: Workspace::default(),
            mb: Default::default(),
            ppo,
            theta,
        }
    }

    pub fn actor(&self) -> &[T] {
        &self.theta[..self.ppo.n_actor()]
    }

    pub fn critic(&self) -> &[T] {
        &self.theta[self.ppo.n_actor()..]
    }

    /// V(x) of one state.
    pub fn value(&mut self, x: &[f64]) -> T {
        self.ppo.value(&self.theta, &cast::<T>(x), &mut self.act_ws)[0]
    }

    /// SB3's `policy(obs)` in a rollout: a ~ N(μ(x), σ²) with ε drawn from `rng` (m standard
    /// normals), its log π(a|x), and V(x). `a` is written in T's precision.
    pub fn sample(&mut self, x: &[f64], rng: &mut ChaCha8Rng, a: &mut [T]) -> (T, T) {
        let obs = cast::<T>(x);
        let mu = self.ppo.mean(&self.theta, &obs, &mut self.act_ws).to_vec();
        let (_, log_std, _) = self.ppo.split(&self.theta);
        for ((a, &mu), &l) in a.iter_mut().zip(&mu).zip(log_std) {
            *a = mu + l.exp() * c::<T>(rng.sample::<f64, _>(StandardNormal));
        }
        let lp = log_prob(&mu, log_std, a);
        let v = self.ppo.value(&self.theta, &obs, &mut self.act_ws)[0];
        (lp, v)
    }

    fn coefs(cfg: &PpoConfig) -> Coefs {
        Coefs {
            clip_range: cfg.clip_range,
            clip_range_vf: cfg.clip_range_vf,
            normalize_advantage: cfg.normalize_advantage,
            weights: [1.0, cfg.ent_coef, cfg.vf_coef],
        }
    }

    /// One full update (SB3's `PPO.train`): `n_epochs` passes, each over a fresh permutation
    /// of the buffer drawn from `rng`, cut into minibatches of `batch_size` (the last one
    /// shorter when batch_size does not divide the rollout, as SB3's `RolloutBuffer.get`).
    pub fn update(
        &mut self,
        buf: &RolloutBuffer<T>,
        cfg: &PpoConfig,
        rng: &mut ChaCha8Rng,
    ) -> UpdateLog {
        let perms: Vec<Vec<usize>> = (0..cfg.n_epochs)
            .map(|_| {
                let mut p: Vec<usize> = (0..buf.len()).collect();
                p.shuffle(rng);
                p
            })
            .collect();
        self.update_with(buf, cfg, &perms)
    }

    /// [`Self::update`] with each epoch's permutation given (an outside implementation's).
    pub fn update_with(
        &mut self,
        buf: &RolloutBuffer<T>,
        cfg: &PpoConfig,
        perms: &[Vec<usize>],
    ) -> UpdateLog {
        let k = Self::coefs(cfg);
        let mut sums = [0.0; 4];
        let (mut count, mut last, mut finite) = (0usize, 0.0, true);
        for perm in perms {
            for rows in perm.chunks(cfg.batch_size) {
                let p = self.minibatch_step(buf, rows, &k, cfg.max_grad_norm);
                for (s, v) in sums.iter_mut().zip([
                    p.policy_loss,
                    p.value_loss,
                    p.entropy_loss,
                    p.clip_fraction,
                ]) {
                    *s += v;
                }
                finite &= p.loss.is_finite();
                count += 1;
                last = p.loss;
            }
        }
        let mean = |s: f64| s / count.max(1) as f64;
        UpdateLog {
            policy_loss: mean(sums[0]),
            value_loss: mean(sums[1]),
            entropy_loss: mean(sums[2]),
            clip_fraction: mean(sums[3]),
            loss: last,
            finite,
        }
    }

    /// One minibatch: the loss and its gradient, `clip_grad_norm_` over all of θ, the Adam step.
    fn minibatch_step(
        &mut self,
        buf: &RolloutBuffer<T>,
        rows: &[usize],
        k: &Coefs,
        max_grad_norm: f64,
    ) -> LossParts {
        let (n, m) = (buf.n_obs, buf.n_act);
        let [obs, act, old_v, old_lp, adv, ret] = &mut self.mb;
        for v in [
            &mut *obs,
            &mut *act,
            &mut *old_v,
            &mut *old_lp,
            &mut *adv,
            &mut *ret,
        ] {
            v.clear();
        }
        for &r in rows {
            obs.extend_from_slice(&buf.obs[r * n..(r + 1) * n]);
            act.extend_from_slice(&buf.actions[r * m..(r + 1) * m]);
            old_v.push(buf.values[r]);
            old_lp.push(buf.log_probs[r]);
            adv.push(buf.advantages[r]);
            ret.push(buf.returns[r]);
        }
        let mb = Minibatch {
            obs,
            actions: act,
            old_values: old_v,
            old_log_probs: old_lp,
            advantages: adv,
            returns: ret,
        };
        let parts = self
            .ppo
            .loss(&self.theta, &mb, k, &mut self.ws, Some(&mut self.grad));
        clip_grad_norm(&mut self.grad, c(max_grad_norm));
        self.opt.step(&mut self.theta, &self.grad);
        parts
    }

    /// All weights finite and within `limit` in magnitude.
    pub(super) fn finite_below(&self, limit: f64) -> Option<&'static str> {
        let ok = |w: &[T]| {
            w.iter()
                .all(|&v| v.is_finite() && Scalar::to_f64(v).abs() <= limit)
        };
        if !ok(self.critic()) {
            Some("value-net weights are non-finite or exploded")
        } else if !ok(self.actor()) {
            Some("policy weights are non-finite or exploded")
        } else {
            None
        }
    }

    pub(super) fn snapshot(
        &self,
        writer: &mut RunWriter,
        step: u64,
        episode: u64,
    ) -> Result<(), RunError> {
        writer.snapshot(
            step,
            episode,
            &[
                ("critic", &to_f64(self.critic())),
                ("actor", &to_f64(self.actor())),
            ],
        )
    }

    /// The rollout buffer as a reference batch (the run format's rollout batch), its
    /// `td_targets` r + γ(1 − d)·V(s′) from the current value net, which must be the one
    /// that collected the rollout (call before the update).
    pub fn reference(&mut self, buf: &RolloutBuffer<T>, gamma: f64, step: u64) -> ReferenceBatch {
        let td_targets = if buf.is_empty() {
            vec![]
        } else {
            let v2 = to_f64(self.ppo.value(
                &self.theta,
                &cast::<T>(&buf.next_obs),
                &mut self.act_ws,
            ));
            (0..buf.len())
                .map(|i| {
                    let r = buf.plant_rewards[i];
                    // a terminal successor's value is not read (it may not even be finite)
                    if buf.dones[i] == 1.0 {
                        r
                    } else {
                        r + gamma * v2[i]
                    }
                })
                .collect()
        };
        let actions = to_f64(&buf.actions);
        ReferenceBatch {
            state_dim: buf.n_obs,
            action_dim: buf.n_act,
            states: to_f64(&buf.obs),
            next_actions: actions.clone(),
            actions,
            costs: buf.plant_rewards.clone(),
            next_states: buf.next_obs.clone(),
            dones: buf.dones.clone(),
            td_targets,
            episode: None,
            step: Some(step),
            next_noise: vec![],
            rollout: Some(run::Rollout {
                old_values: to_f64(&buf.values),
                old_log_probs: to_f64(&buf.log_probs),
                advantages: to_f64(&buf.advantages),
                returns: to_f64(&buf.returns),
                episode_starts: to_f64(&buf.episode_starts),
            }),
        }
    }
}
