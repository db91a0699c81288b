//! SAC's settings (SB3's defaults), their validation, and what a SAC run's analysis section
//! says of its networks and losses.

use super::losses::{Sac, LOG_STD_MAX, LOG_STD_MIN};
use crate::algorithm::Section;
use crate::replay::{Dtype, ReferenceSource};
use nn::squashed::HIDDEN;
use serde::{Deserialize, Serialize};

/// SAC hyperparameters: SB3's defaults, the thesis's settings in the presets.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SacConfig {
    /// env steps (ch.3 spacecraft: 2 × 10⁵)
    pub total_steps: u64,
    /// learning rate of the actor, both critics and log α (SB3: 3e-4)
    pub lr: f64,
    /// replay capacity in transitions (SB3: 1e6)
    pub buffer_size: usize,
    /// minibatch size (SB3: 256)
    pub batch_size: usize,
    /// discount γ (SB3: 0.99)
    pub gamma: f64,
    /// Polyak coefficient τ of the target critics (SB3: 0.005)
    pub tau: f64,
    /// env steps with uniform random actions before learning (SB3: 100)
    pub learning_starts: u64,
    /// gradient steps per env step (SB3: 1)
    pub gradient_steps: u32,
    /// fixed temperature α; absent = automatic (SB3 `ent_coef="auto"`, log α₀ = 0)
    pub alpha: Option<f64>,
    /// automatic temperature's target entropy; absent = −dim(A)
    pub target_entropy: Option<f64>,
    /// width of both hidden layers of actor and critics (SB3: 256)
    pub hidden: usize,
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

impl Default for SacConfig {
    fn default() -> Self {
        Self {
            total_steps: 200_000,
            lr: 3e-4,
            buffer_size: 1_000_000,
            batch_size: 256,
            gamma: 0.99,
            tau: 0.005,
            learning_starts: 100,
            gradient_steps: 1,
            alpha: None,
            target_entropy: None,
            hidden: HIDDEN,
            dtype: Dtype::F32,
            snapshot_every: 5000,
            reference_steps: vec![20_000, 50_000, 100_000, 200_000],
            reference_source: ReferenceSource::Rollout,
            reference_size: 64,
            divergence_threshold: 1e12,
        }
    }
}

impl SacConfig {
    /// Every field in range; the error names the field (without the `sac.` prefix).
    pub fn validate(&self) -> Result<(), String> {
        let pos = |v: f64, name: &str| {
            if v > 0.0 {
                Ok(())
            } else {
                Err(format!("{name} = {v} must be > 0"))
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
        if let Some(a) = self.alpha {
            pos(a, "alpha")?;
        }
        for (v, name) in [
            (self.total_steps as usize, "total_steps"),
            (self.buffer_size, "buffer_size"),
            (self.batch_size, "batch_size"),
            (self.gradient_steps as usize, "gradient_steps"),
            (self.hidden, "hidden"),
            (self.snapshot_every as usize, "snapshot_every"),
            (self.reference_size, "reference_size"),
        ] {
            if v == 0 {
                return Err(format!("{name} must be at least 1"));
            }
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

    /// The networks as the run's analysis section describes them.
    pub fn networks(&self, plant: &plants::Plant) -> run::Networks {
        let sac = Sac::with_hidden(plant.state_dim(), plant.action_dim(), self.hidden);
        run::Networks {
            critic: run::Net {
                mlp: sac.critic,
                bias: true,
                head: run::Head::Linear,
            },
            actor: run::Net {
                mlp: sac.actor.net,
                bias: true,
                head: run::Head::SquashedGaussian {
                    log_std_min: LOG_STD_MIN,
                    log_std_max: LOG_STD_MAX,
                },
            },
        }
    }

    /// The analysis section of a SAC run: the thesis's match loss of the primary critic alone
    /// (§3.3.2: "the visualization focuses on the primary critic"), and SB3's actor loss
    /// α·log π − min(Q₁, Q₂) with the reference batch's draws ε′.
    pub fn analysis(&self, plant: &plants::Plant) -> run::Analysis {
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
                Role::LogAlpha,
            ]),
            gamma: self.gamma,
            state_dim: plant.state_dim(),
            // the squashed action a ∈ [−1, 1] drives the plant as u = bound · a
            action: run::ActionSpace::symmetric(m, bound, bound),
            signal: run::Signal::Reward,
            signal_divisor: 1.0,
            dtype: match self.dtype {
                Dtype::F32 => run::Dtype::F32,
                Dtype::F64 => run::Dtype::F64,
            },
            dt: Some(plant.dt()),
            learning_starts: self.learning_starts,
            critic_loss: run::CriticLoss::td(vec![Role::Critic], 1.0),
            actor_loss: run::ActorLoss::Soft {
                critics: vec![Role::Critic, Role::Critic2],
            },
            labels: run::Labels {
                td_error: "mean |y − Q₁|".into(),
                critic_loss: "critic loss ½(MSE₁ + MSE₂)".into(),
                actor_signal: "actor loss mean(α log π − min Q)".into(),
            },
        }
    }
}

impl Section for SacConfig {
    const NAME: &'static str = "sac";
    fn check(&self) -> Result<(), String> {
        self.validate()
    }
}
