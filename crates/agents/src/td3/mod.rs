//! Native TD3 (Fujimoto et al. 2018, "Addressing Function Approximation Error in Actor-Critic
//! Methods") with Stable-Baselines3's semantics and defaults: twin critics with the clipped
//! double-Q target, target policy smoothing, delayed actor and target updates, a deterministic
//! tanh actor. Split by concern: the settings and the run's analysis section ([`config`]), the
//! losses and their gradients on flat parameters ([`losses`]), the agent and its gradient step in
//! SB3's `TD3.train` order ([`agent`]), and the training loop that writes the run ([`train`]).
//! The replay buffer is the crate's ([`crate::replay`]).

use crate::algorithm::{
    check_step_based, twin_critics_and_actor, AlgorithmSpec, Config, Outcome, Progress, SizedNets,
};
use crate::section::{ConfigError, RecordConfig};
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
        twin_critics_and_actor("td3.net_arch", &Td3Config::networks(self, plant))
    }

    fn check_with(&self, plant: &Plant, record: &RecordConfig) -> Result<(), ConfigError> {
        check_step_based("TD3", "td3", plant, record)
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
