//! Soft Actor-Critic (thesis ch. 3, SPEC §3.2) with Stable-Baselines3 semantics, split by
//! concern: the settings and the run's analysis section ([`config`]), the losses and their
//! gradients on flat parameters ([`losses`], shared with the loss landscapes' tests), the agent
//! and its gradient step in SB3's `SAC.train` order ([`agent`]), and the training loop that
//! writes the run ([`train`]). The replay buffer is the crate's ([`crate::replay`]).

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
pub use config::SacConfig;
pub use losses::{
    temperature_loss, Actor, ActorWorkspace, Params, Sac, SacWorkspace, Transitions, HIDDEN,
    LOG_STD_MAX, LOG_STD_MIN,
};

// what a resolved config asks of the algorithm, here where its parts meet (its settings do
// not know its trainer)
impl AlgorithmSpec for SacConfig {
    fn gamma(&self) -> f64 {
        self.gamma
    }

    fn networks(&self, plant: &Plant) -> run::Networks {
        SacConfig::networks(self, plant)
    }

    fn analysis(&self, plant: &Plant) -> run::Analysis {
        SacConfig::analysis(self, plant)
    }

    fn sized_nets(&self, plant: &Plant) -> Vec<SizedNets> {
        twin_critics_and_actor("sac.hidden", &SacConfig::networks(self, plant))
    }

    fn check_with(&self, plant: &Plant, record: &RecordConfig) -> Result<(), ConfigError> {
        check_step_based("SAC", "sac", plant, record)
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

impl crate::Config {
    /// The SAC settings, when the algorithm is SAC.
    pub fn sac(&self) -> Option<&SacConfig> {
        self.algorithm.settings()
    }
}
