//! The SAC agent: its parameters, optimisers and workspaces, and one gradient step in SB3's
//! `SAC.train` order (SPEC §3.2), with the snapshots and reference batches of a run.

use super::config::SacConfig;
use super::losses::{temperature_loss, Params, Sac, SacWorkspace};
use crate::replay::{reference_rows, Batch, ReplayBuffer};
use nn::squashed::{concat_rows, ActorWorkspace};
use nn::{Adam, Scalar, Workspace};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use run::{ReferenceBatch, RunError, RunWriter};

fn c<T: Scalar>(v: f64) -> T {
    <T as Scalar>::from_f64(v)
}

/// Losses of one gradient step.
#[derive(Clone, Copy, Debug, Default)]
pub struct GradLog {
    pub critic_loss: f64,
    pub actor_loss: f64,
    pub td_abs: f64,
    pub alpha: f64,
}

/// The agent's state: parameters, optimisers (SB3: one Adam for both critics, which acts
/// element by element exactly as one Adam per critic), workspaces.
pub struct Agent<T: Scalar> {
    pub sac: Sac,
    pub actor: Vec<T>,
    pub critics: [Vec<T>; 2],
    pub targets: [Vec<T>; 2],
    pub log_alpha: T,
    auto_alpha: bool,
    target_entropy: T,
    opt_actor: Adam<T>,
    opt_critics: [Adam<T>; 2],
    opt_alpha: Adam<T>,
    ws: SacWorkspace<T>,
    act_ws: ActorWorkspace<T>,
    g_actor: Vec<T>,
    g_critics: [Vec<T>; 2],
    batch: Batch<T>,
    idx: Vec<usize>,
}

/// Actor, critics, targets and log α, as kept for the last snapshot.
type Saved<T> = (Vec<T>, [Vec<T>; 2], [Vec<T>; 2], T);

fn cast<T: Scalar>(v: &[f64]) -> Vec<T> {
    v.iter().map(|&x| c(x)).collect()
}

pub(super) fn to_f64<T: Scalar>(v: &[T]) -> Vec<f64> {
    v.iter().map(|&x| Scalar::to_f64(x)).collect()
}

impl<T: Scalar> Agent<T> {
    /// PyTorch-default initialisation in the order actor, critic 1, critic 2 (targets start as
    /// copies, as SB3 loads the critic's state dict into them).
    pub fn new(cfg: &SacConfig, n_obs: usize, n_act: usize, rng: &mut ChaCha8Rng) -> Self {
        let sac = Sac::with_hidden(n_obs, n_act, cfg.hidden);
        let actor: Vec<T> = cast(&sac.actor.net.init_pytorch::<f64, _>(rng));
        let critics: [Vec<T>; 2] =
            std::array::from_fn(|_| cast(&sac.critic.init_pytorch::<f64, _>(rng)));
        let (pa, pc) = (actor.len(), critics[0].len());
        let lr = c::<T>(cfg.lr);
        // Dead ReLUs give exactly-zero gradients, whose moments decay into subnormals: read
        // them as zero (the divergent configuration spent 55 % of its time in Adam on them)
        let adam = |n: usize| Adam {
            flush_subnormal: true,
            ..Adam::new(n, lr)
        };
        Self {
            targets: critics.clone(),
            log_alpha: c(cfg.alpha.map_or(0.0, f64::ln)),
            auto_alpha: cfg.alpha.is_none(),
            target_entropy: c(cfg.target_entropy.unwrap_or(sac.target_entropy())),
            opt_actor: adam(pa),
            opt_critics: [adam(pc), adam(pc)],
            opt_alpha: adam(1),
            g_actor: vec![T::zero(); pa],
            g_critics: [vec![T::zero(); pc], vec![T::zero(); pc]],
            ws: SacWorkspace::default(),
            act_ws: ActorWorkspace::default(),
            batch: Batch::default(),
            idx: vec![],
            sac,
            actor,
            critics,
        }
    }

    /// A stochastic action at `obs` (the rollout's `predict(deterministic=False)`), in [−1, 1].
    pub fn act(&mut self, obs: &[f64], rng: &mut ChaCha8Rng, out: &mut [f64]) {
        let m = self.sac.actor.n_act();
        let eps: Vec<T> = (0..m)
            .map(|_| c(rng.sample::<f64, _>(StandardNormal)))
            .collect();
        let (a, _) = self
            .sac
            .actor
            .sample(&self.actor, &cast::<T>(obs), &eps, &mut self.act_ws);
        out.iter_mut()
            .zip(a)
            .for_each(|(o, &a)| *o = Scalar::to_f64(a));
    }

    /// The deterministic action tanh(μ(obs)), in [−1, 1].
    pub fn act_deterministic(&mut self, obs: &[f64], out: &mut [f64]) {
        let mut a = vec![T::zero(); out.len()];
        self.sac
            .actor
            .deterministic(&self.actor, &cast::<T>(obs), &mut self.act_ws, &mut a);
        out.iter_mut()
            .zip(a)
            .for_each(|(o, a)| *o = Scalar::to_f64(a));
    }

    /// One gradient step in SB3's `SAC.train` order (SPEC §3.2).
    pub fn gradient_step(
        &mut self,
        buf: &ReplayBuffer<T>,
        cfg: &SacConfig,
        rng: &mut ChaCha8Rng,
    ) -> GradLog {
        // on a pool thread, where each of the step's joins costs a deque push rather than a
        // wake-up of the pool from outside (8.1 against 8.4 ms a step here)
        let _t = nn::profile::phase("gradient step");
        rayon::scope(|_| self.gradient_step_here(buf, cfg, rng))
    }

    fn gradient_step_here(
        &mut self,
        buf: &ReplayBuffer<T>,
        cfg: &SacConfig,
        rng: &mut ChaCha8Rng,
    ) -> GradLog {
        let (bsz, m) = (cfg.batch_size, self.sac.actor.n_act());
        // sample the batch (with replacement, as SB3's randint) ...
        let t = nn::profile::phase("  batch: sample and gather");
        self.idx.clear();
        self.idx
            .extend((0..bsz).map(|_| rng.gen_range(0..buf.len())));
        buf.gather(&self.idx, &mut self.batch);
        drop(t);
        let _t = nn::profile::phase("  batch: noise");
        // ... and the noise of the actor's sample on s, then on s′, in SB3's order
        let mut normal = |v: &mut Vec<T>| {
            v.clear();
            v.extend((0..bsz * m).map(|_| c::<T>(rng.sample::<f64, _>(StandardNormal))));
        };
        normal(&mut self.batch.eps);
        normal(&mut self.batch.next_noise);
        drop(_t);
        self.step_on_batch(cfg)
    }

    /// [`Self::gradient_step`] on a given minibatch: the buffer's transitions `idx` and the
    /// noise `eps` (π on s) and `next_noise` (a′ on s′), [batch, m] row-major, as drawn
    /// elsewhere (an outside implementation's draws, to check the step against it).
    pub fn gradient_step_with(
        &mut self,
        buf: &ReplayBuffer<T>,
        cfg: &SacConfig,
        idx: &[usize],
        eps: &[f64],
        next_noise: &[f64],
    ) -> GradLog {
        self.idx.clear();
        self.idx.extend_from_slice(idx);
        buf.gather(&self.idx, &mut self.batch);
        self.batch.eps = cast(eps);
        self.batch.next_noise = cast(next_noise);
        rayon::scope(|_| self.step_on_batch(cfg))
    }

    /// The step on the minibatch and noise in `self.batch`.
    fn step_on_batch(&mut self, cfg: &SacConfig) -> GradLog {
        // actions and log-probabilities of the current actor on s, kept for the actor loss,
        // and its sample a′ on s′ for the target (both before any update this step)
        let sac = &self.sac;
        let batch = self.batch.transitions();
        let t = nn::profile::phase("  π(s), a′(s′): two actor forwards");
        sac.sample_both(&self.actor, &batch, &self.batch.eps, &mut self.ws);
        drop(t);
        // α of this step is taken before the temperature step
        let log_alpha = self.log_alpha;
        if self.auto_alpha {
            let (_, g) = temperature_loss(
                self.log_alpha,
                self.ws.policy_log_prob(),
                self.target_entropy,
            );
            let mut la = [self.log_alpha];
            self.opt_alpha.step(&mut la, &[g]);
            self.log_alpha = la[0];
        }
        let gamma = c::<T>(cfg.gamma);
        // targets from s′ with that α (eq. 3.4/3.5), critic loss ½(MSE₁ + MSE₂) and its step
        let p = Params {
            actor: &self.actor,
            critics: [&self.critics[0], &self.critics[1]],
            targets: [&self.targets[0], &self.targets[1]],
            log_alpha,
        };
        let t = nn::profile::phase("  TD target: two target-critic forwards");
        sac.td_target_sampled(&p, &batch, gamma, &mut self.ws);
        drop(t);
        concat_rows(
            batch.obs,
            batch.actions,
            batch.rewards.len(),
            &mut self.ws.obs_act,
        );
        // Each critic's whole share of the step on its own core, one hand-off for all of it:
        // its loss and gradient, its Adam step, the Polyak update of its target
        // θ̄ ← θ̄·(1 − τ) + τ·θ (SB3's mul_ then add_; SB3 runs it after the actor's step,
        // which touches neither), and its Q(s, a_π) with the updated weights for the actor
        // loss. Each part is the computation it was when they were joined one by one.
        let (tau, keep) = (c::<T>(cfg.tau), c::<T>(1.0 - cfg.tau));
        let ws = &mut self.ws;
        let (x, y, pi_x) = (&ws.obs_act, &ws.y, ws.pi.obs_act());
        let critic_step = |w: &mut Vec<T>,
                           opt: &mut Adam<T>,
                           grad: &mut Vec<T>,
                           target: &mut Vec<T>,
                           q_ws: &mut Workspace<T>,
                           g: &mut Vec<T>| {
            let _s = nn::profile::phase("    critics: each core's share");
            let part = sac.critic_half(w, x, y, q_ws, g, grad);
            opt.step(w, grad);
            for (t, &w) in target.iter_mut().zip(w.iter()) {
                *t = *t * keep + tau * w;
            }
            sac.critic.forward(w, pi_x, y.len(), q_ws);
            part
        };
        let ([w1, w2], [o1, o2], [d1, d2]) = (
            &mut self.critics,
            &mut self.opt_critics,
            &mut self.g_critics,
        );
        let ([t1, t2], [q1, q2], [g1, g2, _]) = (&mut self.targets, &mut ws.q, &mut ws.g_q);
        let t = nn::profile::phase("  critics: loss, gradient, Adam, Polyak, Q(s, a_π)");
        let ((l1, td_abs), (l2, _)) = rayon::join(
            || critic_step(w1, o1, d1, t1, q1, g1),
            || critic_step(w2, o2, d2, t2, q2, g2),
        );
        drop(t);
        let critic_loss = c::<T>(0.5) * (l1 + l2);
        ws.td_abs = td_abs;
        // actor loss with the just-updated critics and the log-probs from the start; its step
        let p = Params {
            actor: &self.actor,
            critics: [&self.critics[0], &self.critics[1]],
            targets: [&self.targets[0], &self.targets[1]],
            log_alpha,
        };
        let actor_loss = sac.actor_loss_on_q(&p, ws, &mut self.g_actor);
        let _t = nn::profile::phase("  actor: Adam");
        self.opt_actor.step(&mut self.actor, &self.g_actor);
        GradLog {
            critic_loss: Scalar::to_f64(critic_loss),
            actor_loss: Scalar::to_f64(actor_loss),
            td_abs: Scalar::to_f64(td_abs),
            alpha: Scalar::to_f64(log_alpha).exp(),
        }
    }

    /// Copies of the parameters (actor, critics, targets, log α).
    pub(super) fn params(&self) -> Saved<T> {
        (
            self.actor.clone(),
            self.critics.clone(),
            self.targets.clone(),
            self.log_alpha,
        )
    }

    pub(super) fn restore(&mut self, p: &Saved<T>) {
        self.actor.clone_from(&p.0);
        self.critics.clone_from(&p.1);
        self.targets.clone_from(&p.2);
        self.log_alpha = p.3;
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
        } else if !self.log_alpha.is_finite() {
            Some("log alpha is not finite")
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
                ("log_alpha", &[Scalar::to_f64(self.log_alpha)]),
            ],
        )
    }

    /// A reference batch at `step` (SPEC §4): `size` transitions drawn with a fixed seed from a
    /// deterministic rollout of the current policy (or from the replay buffer), fresh noise ε′
    /// for a′, and the soft targets computed from the current actor, target critics and α.
    pub(super) fn reference(
        &mut self,
        cfg: &SacConfig,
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
            critics: [&self.critics[0], &self.critics[1]],
            targets: [&self.targets[0], &self.targets[1]],
            log_alpha: self.log_alpha,
        };
        let mut ws = SacWorkspace::default();
        let y = to_f64(
            self.sac
                .td_target(&p, &b.transitions(), c(cfg.gamma), &mut ws),
        );
        ReferenceBatch {
            rollout: None,
            state_dim: n,
            action_dim: m,
            states: to_f64(&b.obs),
            actions: to_f64(&b.actions),
            costs: to_f64(&b.rewards),
            next_states: to_f64(&b.next_obs),
            next_actions: to_f64(ws.next.actions()),
            dones: to_f64(&b.dones),
            td_targets: y,
            episode: None,
            step: Some(step),
            next_noise: to_f64(&b.next_noise),
        }
    }
}
