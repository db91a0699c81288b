//! Native TD3 (Fujimoto et al. 2018, "Addressing Function Approximation Error in Actor-Critic
//! Methods") with Stable-Baselines3's semantics and defaults: twin critics with the clipped
//! double-Q target, target policy smoothing, delayed actor and target updates, a deterministic
//! tanh actor. Split by concern: the settings and the run's analysis section ([`config`]), the
//! losses and their gradients on flat parameters ([`losses`]), the agent and its gradient step in
//! SB3's `TD3.train` order ([`agent`]), and the training loop that writes the run ([`train`]).
//! The replay buffer is the crate's ([`crate::replay`]).

use crate::algorithm::{AlgorithmSpec, Config, Outcome, Progress, SizedNets};
use crate::section::{err, ConfigError, RecordConfig};
use plants::Plant;
use run::{RunError, RunWriter};
use std::sync::atomic::AtomicBool;

pub mod agent;
pub mod config;
pub mod losses;
mod train;

pub use crate::replay::{Dtype, ReferenceSource, ReplayBuffer};
pub use agent::{Agent, GradLog};
pub use config::{Td3Config, NET_ARCH};
pub use losses::{Params, Smoothing, Td3, Td3Workspace, Transitions};

// what a resolved config asks of the algorithm, here where its parts meet (its settings do
// not know its trainer)
impl AlgorithmSpec for Td3Config {
    fn gamma(&self) -> f64 {
        self.gamma
    }

    fn networks(&self, plant: &Plant) -> run::Networks {
        Td3Config::networks(self, plant)
    }

    fn analysis(&self, plant: &Plant) -> run::Analysis {
        Td3Config::analysis(self, plant)
    }

    fn sized_nets(&self, plant: &Plant) -> Vec<SizedNets> {
        let n = Td3Config::networks(self, plant);
        // the twin critics and the actor (the targets are in the bytes per parameter)
        let c = n.critic.mlp.layers.clone();
        vec![(
            "td3.net_arch",
            vec![c.clone(), c, n.actor.mlp.layers.clone()],
        )]
    }

    fn check_with(&self, plant: &Plant, record: &RecordConfig) -> Result<(), ConfigError> {
        if !plant.continuous_action() {
            return Err(err(
                "plant.preset: TD3 needs a continuous action; use cartpole-continuous or a spacecraft",
            ));
        }
        if !record.reference_episodes.is_empty() {
            return Err(err(
                "record.reference_episodes: TD3 records its reference batches at td3.reference_steps; remove it",
            ));
        }
        Ok(())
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
