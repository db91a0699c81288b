//! PPO's settings (Stable-Baselines3's defaults for `PPO("MlpPolicy", ...)`), their validation,
//! and what a PPO run's analysis section says of its networks and losses: the value net V(s)
//! matched to the rollout's returns, the Gaussian policy with SB3's clipped surrogate.

use super::losses::Ppo;
use crate::algorithm::Section;
use crate::replay::Dtype;
use plants::Plant;
use serde::{Deserialize, Serialize};

/// SB3's `net_arch` default for `ActorCriticPolicy`: pi [64, 64] and vf [64, 64], separate.
pub const NET_ARCH: [usize; 2] = [64, 64];

/// PPO hyperparameters: SB3's defaults beside each (docs/decisions.md, "Native PPO").
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PpoConfig {
    /// env steps (SB3's `total_timesteps`: rollouts run until at least this many, so the last
    /// rollout may pass it, as SB3's `learn` does)
    pub total_steps: u64,
    /// env steps per rollout (SB3: 2048)
    pub n_steps: usize,
    /// minibatch size (SB3: 64)
    pub batch_size: usize,
    /// passes over each rollout (SB3: 10)
    pub n_epochs: usize,
    /// Adam's learning rate, constant (SB3: 3e-4)
    pub learning_rate: f64,
    /// discount γ (SB3: 0.99)
    pub gamma: f64,
    /// GAE's λ (SB3: 0.95)
    pub gae_lambda: f64,
    /// ε of the ratio's clip 1 ± ε (SB3: 0.2)
    pub clip_range: f64,
    /// the value prediction's clip around the rollout's old values (SB3: None, no clipping)
    pub clip_range_vf: Option<f64>,
    /// normalise each minibatch's advantages (SB3: true)
    pub normalize_advantage: bool,
    /// entropy coefficient (SB3: 0.0)
    pub ent_coef: f64,
    /// value-loss coefficient (SB3: 0.5)
    pub vf_coef: f64,
    /// the global gradient norm over policy and value parameters jointly (SB3: 0.5)
    pub max_grad_norm: f64,
    /// Adam's ε (SB3 sets 1e-5 for `ActorCriticPolicy`, not PyTorch's 1e-8)
    pub adam_eps: f64,
    /// initial log-std of the Gaussian (SB3: 0.0)
    pub log_std_init: f64,
    /// hidden widths of the policy MLP (SB3: [64, 64])
    pub pi_arch: Vec<usize>,
    /// hidden widths of the value MLP (SB3: [64, 64])
    pub vf_arch: Vec<usize>,
    /// network dtype (f32 as SB3 trains; f64 to compare with the fixtures)
    pub dtype: Dtype,
    /// reference batches (the rollout buffer) at the rollouts ending at or first after these
    /// steps (and always `final`)
    pub reference_steps: Vec<u64>,
    /// a network is marked diverged when any weight is non-finite or larger than this
    pub divergence_threshold: f64,
}

impl Default for PpoConfig {
    fn default() -> Self {
        Self {
            total_steps: 1_000_000,
            n_steps: 2048,
            batch_size: 64,
            n_epochs: 10,
            learning_rate: 3e-4,
            gamma: 0.99,
            gae_lambda: 0.95,
            clip_range: 0.2,
            clip_range_vf: None,
            normalize_advantage: true,
            ent_coef: 0.0,
            vf_coef: 0.5,
            max_grad_norm: 0.5,
            adam_eps: 1e-5,
            log_std_init: 0.0,
            pi_arch: NET_ARCH.to_vec(),
            vf_arch: NET_ARCH.to_vec(),
            dtype: Dtype::F32,
            reference_steps: vec![20_000, 50_000, 100_000, 200_000],
            divergence_threshold: 1e12,
        }
    }
}

impl PpoConfig {
    /// Every field in range; the error names the field (without the `ppo.` prefix).
    pub fn validate(&self) -> Result<(), String> {
        let pos = |v: f64, name: &str| {
            if v > 0.0 {
                Ok(())
            } else {
                Err(format!("{name} = {v} must be > 0"))
            }
        };
        pos(self.learning_rate, "learning_rate")?;
        pos(self.clip_range, "clip_range")?;
        pos(self.max_grad_norm, "max_grad_norm")?;
        // the analysis section's critic loss is vf_coef · MSE, and a coefficient there is > 0
        pos(self.vf_coef, "vf_coef")?;
        pos(self.adam_eps, "adam_eps")?;
        pos(self.divergence_threshold, "divergence_threshold")?;
        if let Some(c) = self.clip_range_vf {
            pos(c, "clip_range_vf")?;
        }
        for (v, name) in [(self.gamma, "gamma"), (self.gae_lambda, "gae_lambda")] {
            if !(0.0..=1.0).contains(&v) {
                return Err(format!("{name} = {v} must be in [0, 1]"));
            }
        }
        if self.ent_coef < 0.0 {
            return Err(format!("ent_coef = {} must be ≥ 0", self.ent_coef));
        }
        for (v, name) in [
            (self.total_steps as usize, "total_steps"),
            (self.n_steps, "n_steps"),
            (self.batch_size, "batch_size"),
            (self.n_epochs, "n_epochs"),
        ] {
            if v == 0 {
                return Err(format!("{name} must be at least 1"));
            }
        }
        if self.batch_size > self.n_steps {
            return Err(format!(
                "batch_size = {} is larger than n_steps = {}; a minibatch is part of one rollout",
                self.batch_size, self.n_steps
            ));
        }
        for (arch, name) in [(&self.pi_arch, "pi_arch"), (&self.vf_arch, "vf_arch")] {
            if arch.contains(&0) {
                return Err(format!(
                    "{name} = {arch:?}: every hidden width must be at least 1, e.g. [64, 64]"
                ));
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

    /// The networks as the run's analysis section describes them: the value MLP V(s) and the
    /// policy MLP μ(s) with its state-independent log-std after it (head `gaussian`).
    pub fn networks(&self, plant: &Plant) -> run::Networks {
        let ppo = Ppo::new(
            plant.state_dim(),
            plant.action_dim(),
            &self.pi_arch,
            &self.vf_arch,
        );
        run::Networks {
            critic: run::Net {
                mlp: ppo.vf,
                bias: true,
                head: run::Head::Linear,
            },
            actor: run::Net {
                mlp: ppo.pi,
                bias: true,
                head: run::Head::Gaussian { squash: false },
            },
        }
    }

    /// The analysis section of a PPO run: the critic loss vf_coef · MSE(R, V(s)) on the
    /// rollout's returns (clipped as SB3's when `clip_range_vf` is set), the actor loss SB3's
    /// clipped surrogate with its entropy term. The signal is a reward (−the plant's cost), as
    /// SAC's and TD3's runs on the same plants.
    pub fn analysis(&self, plant: &Plant) -> run::Analysis {
        use run::Role;
        let (m, bound) = (plant.action_dim(), plant.action_bound());
        run::Analysis {
            networks: self.networks(plant),
            snapshots: Role::named(&[Role::Critic, Role::Actor]),
            gamma: self.gamma,
            state_dim: plant.state_dim(),
            // the Gaussian acts in the plant's units (SB3 on a Box(−bound, bound) space); the
            // sample is clipped to the bound before the plant steps
            action: run::ActionSpace::symmetric(m, bound, 1.0),
            signal: run::Signal::Reward,
            signal_divisor: 1.0,
            dtype: match self.dtype {
                Dtype::F32 => run::Dtype::F32,
                Dtype::F64 => run::Dtype::F64,
            },
            dt: Some(plant.dt()),
            // the first rollout's rows carry no update
            learning_starts: self.n_steps as u64,
            critic_loss: run::CriticLoss {
                critics: vec![Role::Critic],
                coefficient: self.vf_coef,
                targets: run::Targets::Returns,
                of: run::CriticOf::V,
                form: run::Form::Squared,
                value_clip: self.clip_range_vf.map(|range| run::ValueClip {
                    range,
                    pessimistic: false,
                }),
            },
            actor_loss: run::ActorLoss::ClippedSurrogate {
                clip_range: self.clip_range,
                normalize_advantage: self.normalize_advantage,
                ent_coef: self.ent_coef,
            },
            labels: run::Labels {
                td_error: "TD residual r + γ(1 − d)V(s′) − V(s)".into(),
                critic_loss: "value loss MSE(R, V), mean over the last update".into(),
                actor_signal: "clipped surrogate loss, mean over the last update".into(),
            },
        }
    }
}

impl Section for PpoConfig {
    const NAME: &'static str = "ppo";
    fn check(&self) -> Result<(), String> {
        self.validate()
    }
}
