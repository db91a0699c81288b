//! Native PPO (Schulman et al. 2017, "Proximal Policy Optimization Algorithms") with
//! Stable-Baselines3's semantics and defaults: rollouts of `n_steps` with a diagonal Gaussian
//! policy (state-independent log-std), GAE(λ), then `n_epochs` passes of minibatch updates of
//! the clipped surrogate, the value loss and the entropy term through one Adam with global
//! gradient-norm clipping. Split by concern: the settings and the run's analysis section
//! ([`config`]), the networks, GAE and losses with their gradients on flat parameters
//! ([`losses`]), the agent, its rollout buffer and its update in SB3's `PPO.train` order
//! ([`agent`]), and the training loop that writes the run ([`train`]). Where SB3 and CleanRL
//! differ, docs/decisions.md ("Native PPO (issue 32)") says which this follows.

use crate::algorithm::{check_step_based, AlgorithmSpec, Config, Outcome, Progress, SizedNets};
use crate::section::{ConfigError, RecordConfig};
use plants::Plant;
use run::{RunError, RunWriter};
use std::sync::atomic::AtomicBool;

pub mod agent;
pub mod config;
pub mod losses;
mod train;

pub use crate::replay::Dtype;
pub use agent::{Agent, RolloutBuffer, UpdateLog};
pub use config::{PpoConfig, NET_ARCH};
pub use losses::{gae, log_prob, orthogonal, Coefs, LossParts, Minibatch, Ppo, PpoWorkspace};

// what a resolved config asks of the algorithm, here where its parts meet (its settings do
// not know its trainer)
impl AlgorithmSpec for PpoConfig {
    fn gamma(&self) -> f64 {
        self.gamma
    }

    fn networks(&self, plant: &Plant) -> run::Networks {
        PpoConfig::networks(self, plant)
    }

    fn analysis(&self, plant: &Plant) -> run::Analysis {
        PpoConfig::analysis(self, plant)
    }

    fn sized_nets(&self, plant: &Plant) -> Vec<SizedNets> {
        let n = PpoConfig::networks(self, plant);
        vec![
            ("ppo.pi_arch", vec![n.actor.mlp.layers]),
            ("ppo.vf_arch", vec![n.critic.mlp.layers]),
        ]
    }

    fn check_with(&self, plant: &Plant, record: &RecordConfig) -> Result<(), ConfigError> {
        check_step_based("PPO", "ppo", plant, record)
    }

    fn train(
        &self,
        cfg: &Config,
        writer: RunWriter,
        stop: &AtomicBool,
        progress: &mut dyn FnMut(Progress),
    ) -> Result<Outcome, RunError> {
        train::train(cfg, self, writer, stop, progress)
    }
}
