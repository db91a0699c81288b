//! TD3's settings (Stable-Baselines3's defaults), their validation, and what a TD3 run's
//! analysis section says of its networks and losses: the same as a run SB3's TD3 recorded
//! through `rlscape.sb3.RlscapeCallback`, so every analysis reads both alike.

use super::losses::Td3;
use crate::algorithm::Section;
use crate::replay::{Dtype, ReferenceSource};
use plants::Plant;
use serde::{Deserialize, Serialize};

/// SB3's `net_arch` default for TD3 (Fujimoto et al.'s 400–300), for the actor and each critic.
pub const NET_ARCH: [usize; 2] = [400, 300];

/// TD3 hyperparameters: SB3's defaults (docs/decisions.md, "Native TD3").
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Td3Config {
    /// env steps
    pub total_steps: u64,
    /// learning rate of the actor and both critics (SB3: 1e-3)
    pub lr: f64,
    /// replay capacity in transitions (SB3: 1e6)
    pub buffer_size: usize,
    /// minibatch size (SB3: 256)
    pub batch_size: usize,
    /// discount γ (SB3: 0.99)
    pub gamma: f64,
    /// Polyak coefficient τ of the target actor and critics (SB3: 0.005)
    pub tau: f64,
    /// env steps with uniform random actions before learning (SB3: 100)
    pub learning_starts: u64,
    /// env steps between training rounds (SB3: 1)
    pub train_freq: u64,
    /// gradient steps per training round (SB3: 1)
    pub gradient_steps: u32,
    /// the actor and the targets move on every this many gradient steps (SB3: 2)
    pub policy_delay: u64,
    /// σ of target policy smoothing, in the actor's units [−1, 1] (SB3: 0.2)
    pub target_policy_noise: f64,
    /// the smoothing noise is clipped to ±this (SB3: 0.5)
    pub target_noise_clip: f64,
    /// σ of the Gaussian exploration noise added to every action, as a fraction of the action
    /// bound, the noisy action clipped to the bound (SB3's `NormalActionNoise`); 0: none, SB3's
    /// default `action_noise=None`
    pub action_noise: f64,
    /// hidden-layer widths of the actor and of each critic (SB3: [400, 300])
    pub net_arch: Vec<usize>,
    /// network dtype (f32 as SB3 trains; f64 to compare with the fixtures)
    pub dtype: Dtype,
    /// snapshot every this many env steps (SPEC §4: 5000)
    pub snapshot_every: u64,
    /// reference batches at these steps (and always `final`)
    pub reference_steps: Vec<u64>,
    pub reference_source: ReferenceSource,
    /// transitions per reference batch (SPEC §4: 64)
    pub reference_size: usize,
    /// a network is marked diverged when any weight is non-finite or larger than this
    pub divergence_threshold: f64,
}

impl Default for Td3Config {
    fn default() -> Self {
        Self {
            total_steps: 200_000,
            lr: 1e-3,
            buffer_size: 1_000_000,
            batch_size: 256,
            gamma: 0.99,
            tau: 0.005,
            learning_starts: 100,
            train_freq: 1,
            gradient_steps: 1,
            policy_delay: 2,
            target_policy_noise: 0.2,
            target_noise_clip: 0.5,
            action_noise: 0.0,
            net_arch: NET_ARCH.to_vec(),
            dtype: Dtype::F32,
            snapshot_every: 5000,
            reference_steps: vec![20_000, 50_000, 100_000, 200_000],
            reference_source: ReferenceSource::Rollout,
            reference_size: 64,
            divergence_threshold: 1e12,
        }
    }
}

impl Td3Config {
    /// Every field in range; the error names the field (without the `td3.` prefix).
    pub fn validate(&self) -> Result<(), String> {
        let pos = |v: f64, name: &str| {
            if v > 0.0 {
                Ok(())
            } else {
                Err(format!("{name} = {v} must be > 0"))
            }
        };
        let nonneg = |v: f64, name: &str| {
            if v >= 0.0 {
                Ok(())
            } else {
                Err(format!("{name} = {v} must be ≥ 0"))
            }
        };
        pos(self.lr, "lr")?;
        pos(self.divergence_threshold, "divergence_threshold")?;
        if !(0.0..=1.0).contains(&self.gamma) {
            return Err(format!("gamma = {} must be in [0, 1]", self.gamma));
        }
        if !(self.tau > 0.0 && self.tau <= 1.0) {
            return Err(format!("tau = {} must be in (0, 1]", self.tau));
        }
        nonneg(self.target_policy_noise, "target_policy_noise")?;
        nonneg(self.target_noise_clip, "target_noise_clip")?;
        nonneg(self.action_noise, "action_noise")?;
        for (v, name) in [
            (self.total_steps as usize, "total_steps"),
            (self.buffer_size, "buffer_size"),
            (self.batch_size, "batch_size"),
            (self.train_freq as usize, "train_freq"),
            (self.gradient_steps as usize, "gradient_steps"),
            (self.policy_delay as usize, "policy_delay"),
            (self.snapshot_every as usize, "snapshot_every"),
            (self.reference_size, "reference_size"),
        ] {
            if v == 0 {
                return Err(format!("{name} must be at least 1"));
            }
        }
        if self.net_arch.contains(&0) {
            return Err(format!(
                "net_arch = {:?}: every hidden width must be at least 1, e.g. [400, 300]",
                self.net_arch
            ));
        }
        if let Some(&s) = self
            .reference_steps
            .iter()
            .find(|&&s| s == 0 || s > self.total_steps)
        {
            return Err(format!(
                "reference_steps: step {s} is outside 1..={}; pick steps that will run",
                self.total_steps
            ));
        }
        Ok(())
    }

    /// The networks as the run's analysis section describes them: SB3's `Actor.mu` (tanh
    /// output in [−1, 1], scaled to the bound by the action space) and one critic.
    pub fn networks(&self, plant: &Plant) -> run::Networks {
        let td3 = Td3::new(plant.state_dim(), plant.action_dim(), &self.net_arch);
        run::Networks {
            critic: run::Net {
                mlp: td3.critic,
                bias: true,
                head: run::Head::Linear,
            },
            actor: run::Net {
                mlp: td3.actor,
                bias: true,
                head: run::Head::Tanh,
            },
        }
    }

    /// The analysis section of a TD3 run, as `RlscapeCallback` writes SB3's: the critic loss
    /// Σᵢ MSE(Qᵢ(s, a), y) over both critics (coefficient 1, no ½), and the actor loss
    /// −mean Q₁(s, π(s)) of a reward critic on the reference batch's states.
    pub fn analysis(&self, plant: &Plant) -> run::Analysis {
        use run::Role;
        let (m, bound) = (plant.action_dim(), plant.action_bound());
        run::Analysis {
            networks: self.networks(plant),
            snapshots: Role::named(&[
                Role::Critic,
                Role::Critic2,
                Role::CriticTarget,
                Role::Critic2Target,
                Role::Actor,
                Role::ActorTarget,
            ]),
            gamma: self.gamma,
            state_dim: plant.state_dim(),
            // the tanh action a ∈ [−1, 1] drives the plant as u = bound · a
            action: run::ActionSpace::symmetric(m, bound, bound),
            signal: run::Signal::Reward,
            signal_divisor: 1.0,
            dtype: match self.dtype {
                Dtype::F32 => run::Dtype::F32,
                Dtype::F64 => run::Dtype::F64,
            },
            dt: Some(plant.dt()),
            learning_starts: self.learning_starts,
            critic_loss: run::CriticLoss::td(vec![Role::Critic, Role::Critic2], 1.0),
            actor_loss: run::ActorLoss::CriticValue {
                critic: Role::Critic,
                sign: -1.0,
                probe: run::Probe::States,
            },
            labels: run::Labels {
                td_error: "mean |y − Q₁|".into(),
                critic_loss: "critic loss MSE₁ + MSE₂".into(),
                actor_signal: "actor loss −mean Q₁(s, π(s))".into(),
            },
        }
    }
}

impl Section for Td3Config {
    const NAME: &'static str = "td3";
    fn check(&self) -> Result<(), String> {
        self.validate()
    }
}
