//! The TD3 agent: its parameters, optimisers and workspaces, one gradient step in SB3's
//! `TD3.train` order, and the snapshots and reference batches of a run.

use super::config::Td3Config;
use super::losses::{Params, Smoothing, Td3, Td3Workspace};
use crate::replay::{reference_rows, Batch, ReplayBuffer};
use nn::{Adam, Scalar, Workspace};
use rand::{Rng, SeedableRng};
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

/// Losses of one gradient step.
#[derive(Clone, Copy, Debug, Default)]
pub struct GradLog {
    pub critic_loss: f64,
    /// the actor loss of this step, when it was a delayed one
    pub actor_loss: Option<f64>,
    pub td_abs: f64,
}

/// The agent's state: parameters, optimisers (SB3: one Adam for both critics, which acts
/// element by element exactly as one Adam per critic), workspaces.
pub struct Agent<T: Scalar> {
    pub td3: Td3,
    pub actor: Vec<T>,
    pub actor_target: Vec<T>,
    pub critics: [Vec<T>; 2],
    pub targets: [Vec<T>; 2],
    /// gradient steps taken (SB3's `_n_updates`): the actor and the targets move on every
    /// `policy_delay`-th
    pub updates: u64,
    /// of those, the delayed ones (actor step and Polyak updates)
    pub actor_updates: u64,
    opt_actor: Adam<T>,
    opt_critics: [Adam<T>; 2],
    ws: Td3Workspace<T>,
    act_ws: Workspace<T>,
    g_actor: Vec<T>,
    g_critics: [Vec<T>; 2],
    batch: Batch<T>,
    idx: Vec<usize>,
}

/// Actor, actor target, critics and their targets, as kept for the last snapshot.
pub(super) type Saved<T> = (Vec<T>, Vec<T>, [Vec<T>; 2], [Vec<T>; 2]);

impl<T: Scalar> Agent<T> {
    /// PyTorch-default initialisation in the order actor, critic 1, critic 2 (the targets start
    /// as copies, as SB3 loads the state dicts into them).
    pub fn new(cfg: &Td3Config, n_obs: usize, n_act: usize, rng: &mut ChaCha8Rng) -> Self {
        let td3 = Td3::new(n_obs, n_act, &cfg.net_arch);
        let actor: Vec<T> = cast(&td3.actor.init_pytorch::<f64, _>(rng));
        let critics: [Vec<T>; 2] =
            std::array::from_fn(|_| cast(&td3.critic.init_pytorch::<f64, _>(rng)));
        let (pa, pc) = (actor.len(), critics[0].len());
        let lr = c::<T>(cfg.lr);
        // dead ReLUs give exactly-zero gradients, whose moments decay into subnormals: read
        // them as zero, as SAC's Adams do
        let adam = |n: usize| Adam {
            flush_subnormal: true,
            ..Adam::new(n, lr)
        };
        Self {
            actor_target: actor.clone(),
            targets: critics.clone(),
            updates: 0,
            actor_updates: 0,
            opt_actor: adam(pa),
            opt_critics: [adam(pc), adam(pc)],
            g_actor: vec![T::zero(); pa],
            g_critics: [vec![T::zero(); pc], vec![T::zero(); pc]],
            ws: Td3Workspace::default(),
            act_ws: Workspace::default(),
            batch: Batch::default(),
            idx: vec![],
            td3,
            actor,
            critics,
        }
    }

    /// The deterministic action π(obs) ∈ [−1, 1] (SB3's `predict`, before any exploration
    /// noise).
    pub fn act_deterministic(&mut self, obs: &[f64], out: &mut [f64]) {
        let a = self.td3.act(&self.actor, &cast::<T>(obs), &mut self.act_ws);
        out.iter_mut()
            .zip(a)
            .for_each(|(o, &a)| *o = Scalar::to_f64(a));
    }

    /// One gradient step in SB3's `TD3.train` order: a minibatch drawn with replacement (SB3's
    /// randint), then the smoothing noise ε′ of a′ [batch, m].
    pub fn gradient_step(
        &mut self,
        buf: &ReplayBuffer<T>,
        cfg: &Td3Config,
        rng: &mut ChaCha8Rng,
    ) -> GradLog {
        let (bsz, m) = (cfg.batch_size, self.td3.n_act());
        self.idx.clear();
        self.idx
            .extend((0..bsz).map(|_| rng.gen_range(0..buf.len())));
        buf.gather(&self.idx, &mut self.batch);
        self.batch.next_noise.clear();
        self.batch
            .next_noise
            .extend((0..bsz * m).map(|_| c::<T>(rng.sample::<f64, _>(StandardNormal))));
        // on a pool thread, where each of the step's joins is a deque push
        rayon::scope(|_| self.step_on_batch(cfg))
    }

    /// [`Self::gradient_step`] on a given minibatch: the buffer's transitions `idx` and the
    /// standard-normal draws `next_noise` of the target smoothing, [batch, m] row-major, as
    /// drawn elsewhere (an outside implementation's draws, to check the step against it).
    pub fn gradient_step_with(
        &mut self,
        buf: &ReplayBuffer<T>,
        cfg: &Td3Config,
        idx: &[usize],
        next_noise: &[f64],
    ) -> GradLog {
        self.idx.clear();
        self.idx.extend_from_slice(idx);
        buf.gather(&self.idx, &mut self.batch);
        self.batch.next_noise = cast(next_noise);
        rayon::scope(|_| self.step_on_batch(cfg))
    }

    /// The step on the minibatch and noise in `self.batch`, in SB3's order: the target from the
    /// target actor and critics, the critics' loss and Adam step; then, on every
    /// `policy_delay`-th step only, the actor's loss with the updated critic 1, its Adam step,
    /// and the Polyak updates θ̄ ← θ̄·(1 − τ) + τ·θ of the critics' targets, then the actor's.
    fn step_on_batch(&mut self, cfg: &Td3Config) -> GradLog {
        self.updates += 1;
        let td3 = &self.td3;
        let batch = self.batch.transitions();
        let p = Params {
            actor: &self.actor,
            actor_target: &self.actor_target,
            critics: [&self.critics[0], &self.critics[1]],
            targets: [&self.targets[0], &self.targets[1]],
        };
        let smoothing = Smoothing {
            sigma: cfg.target_policy_noise,
            clip: cfg.target_noise_clip,
        };
        td3.td_target(&p, &batch, c(cfg.gamma), smoothing, &mut self.ws);
        let [g1, g2] = &mut self.g_critics;
        let critic_loss =
            td3.critic_loss_on_target(p.critics, &batch, &mut self.ws, [&mut g1[..], &mut g2[..]]);
        for k in 0..2 {
            self.opt_critics[k].step(&mut self.critics[k], &self.g_critics[k]);
        }
        let mut log = GradLog {
            critic_loss: Scalar::to_f64(critic_loss),
            actor_loss: None,
            td_abs: Scalar::to_f64(self.ws.td_abs_mean()),
        };
        if self.updates.is_multiple_of(cfg.policy_delay) {
            self.actor_updates += 1;
            let loss = td3.actor_loss(
                &self.actor,
                &self.critics[0],
                batch.obs,
                &mut self.ws,
                &mut self.g_actor,
            );
            self.opt_actor.step(&mut self.actor, &self.g_actor);
            let (tau, keep) = (c::<T>(cfg.tau), c::<T>(1.0 - cfg.tau));
            let polyak = |target: &mut [T], w: &[T]| {
                for (t, &w) in target.iter_mut().zip(w) {
                    *t = *t * keep + tau * w;
                }
            };
            for k in 0..2 {
                polyak(&mut self.targets[k], &self.critics[k]);
            }
            polyak(&mut self.actor_target, &self.actor);
            log.actor_loss = Some(Scalar::to_f64(loss));
        }
        log
    }

    /// Copies of the parameters.
    pub(super) fn params(&self) -> Saved<T> {
        (
            self.actor.clone(),
            self.actor_target.clone(),
            self.critics.clone(),
            self.targets.clone(),
        )
    }

    pub(super) fn restore(&mut self, p: &Saved<T>) {
        self.actor.clone_from(&p.0);
        self.actor_target.clone_from(&p.1);
        self.critics.clone_from(&p.2);
        self.targets.clone_from(&p.3);
    }

    /// All weights finite and within `limit` in magnitude.
    pub(super) fn finite_below(&self, limit: f64) -> Option<&'static str> {
        let ok = |w: &[T]| {
            w.iter()
                .all(|&v| v.is_finite() && Scalar::to_f64(v).abs() <= limit)
        };
        if !ok(&self.critics[0]) || !ok(&self.critics[1]) {
            Some("critic weights are non-finite or exploded")
        } else if !ok(&self.actor) {
            Some("actor weights are non-finite or exploded")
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
                ("critic", &to_f64(&self.critics[0])),
                ("critic2", &to_f64(&self.critics[1])),
                ("critic_target", &to_f64(&self.targets[0])),
                ("critic2_target", &to_f64(&self.targets[1])),
                ("actor", &to_f64(&self.actor)),
                ("actor_target", &to_f64(&self.actor_target)),
            ],
        )
    }

    /// A reference batch at `step` (SPEC §4): `size` transitions drawn with a fixed seed from a
    /// deterministic rollout of the current policy (or from the replay buffer), fresh draws ε′
    /// for the smoothing of a′, and the targets from the current target actor and critics, as
    /// `RlscapeCallback` computes SB3's.
    pub(super) fn reference(
        &mut self,
        cfg: &Td3Config,
        plant: &plants::Plant,
        buf: &ReplayBuffer<T>,
        seed: u64,
        step: u64,
    ) -> ReferenceBatch {
        let (n, m) = (plant.state_dim(), plant.action_dim());
        let mut pick = ChaCha8Rng::seed_from_u64(seed);
        pick.set_stream(7);
        let mut b = Batch::<T>::default();
        let count = reference_rows(
            cfg.reference_source,
            cfg.reference_size,
            plant,
            buf,
            &mut pick,
            |x, a| self.act_deterministic(x, a),
            &mut b,
        );
        b.next_noise = (0..count * m)
            .map(|_| c::<T>(pick.sample::<f64, _>(StandardNormal)))
            .collect();
        let p = Params {
            actor: &self.actor,
            actor_target: &self.actor_target,
            critics: [&self.critics[0], &self.critics[1]],
            targets: [&self.targets[0], &self.targets[1]],
        };
        let smoothing = Smoothing {
            sigma: cfg.target_policy_noise,
            clip: cfg.target_noise_clip,
        };
        let mut ws = Td3Workspace::default();
        let y = to_f64(
            self.td3
                .td_target(&p, &b.transitions(), c(cfg.gamma), smoothing, &mut ws),
        );
        ReferenceBatch {
            rollout: None,
            state_dim: n,
            action_dim: m,
            states: to_f64(&b.obs),
            actions: to_f64(&b.actions),
            costs: to_f64(&b.rewards),
            next_states: to_f64(&b.next_obs),
            next_actions: to_f64(ws.next_actions()),
            dones: to_f64(&b.dones),
            td_targets: y,
            episode: None,
            step: Some(step),
            next_noise: to_f64(&b.next_noise),
        }
    }
}
