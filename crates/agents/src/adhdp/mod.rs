//! Online ADHDP (thesis §2.2.2, App. A; Si & Wang 2001).
//!
//! Critic J(x, u; w_c), actor u = π(x; w_a). At every simulation step t the plant moves from
//! x(t−1) under u(t−1) to x(t) and charges r(t); the critic is trained on the TD error
//! e_c(t) = r(t) + γJ(t) − J(t−1) (eq. 2.3) and the actor drives J(t) towards 0 through ∂J/∂u
//! (eq. A.12–A.15). One sample per step, no minibatch, no replay.
//!
//! Split by concern: the settings and the run's analysis section ([`config`]), the learner and
//! its per-step update ([`learner`]), and the episode loop that writes the run ([`train`]).

use crate::algorithm::{Config, Outcome, Progress};

use plants::Plant;
use run::{RunError, RunWriter};
use std::sync::atomic::AtomicBool;

pub mod config;
pub mod learner;
mod train;

pub use config::{
    AdhdpConfig, Bootstrap, CriticLoss, Dtype, FailureUpdate, Init, LrDecay, Optimizer, TdForm,
};
pub use learner::{Learner, StepLog};

// what a resolved config asks of the algorithm, here where its parts meet (its settings do
// not know its trainer)
impl crate::algorithm::AlgorithmSpec for AdhdpConfig {
    fn gamma(&self) -> f64 {
        self.gamma
    }

    fn networks(&self, plant: &Plant) -> run::Networks {
        AdhdpConfig::networks(self, plant)
    }

    fn analysis(&self, plant: &Plant) -> run::Analysis {
        AdhdpConfig::analysis(self, plant)
    }

    fn sized_nets(&self, plant: &Plant) -> Vec<crate::algorithm::SizedNets> {
        let n = AdhdpConfig::networks(self, plant);
        vec![
            ("adhdp.critic_hidden", vec![n.critic.mlp.layers.clone()]),
            ("adhdp.actor_hidden", vec![n.actor.mlp.layers.clone()]),
        ]
    }

    fn check_with(
        &self,
        _plant: &Plant,
        record: &crate::section::RecordConfig,
    ) -> Result<(), crate::section::ConfigError> {
        if let Some(&e) = record
            .reference_episodes
            .iter()
            .find(|&&e| e == 0 || e > self.episodes)
        {
            return Err(crate::section::err(format!(
                "record.reference_episodes: episode {e} is outside 1..={}; pick episodes that will run",
                self.episodes
            )));
        }
        Ok(())
    }

    fn episodic_references(&self) -> bool {
        true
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
    /// The ADHDP settings, when the algorithm is ADHDP.
    pub fn adhdp(&self) -> Option<&AdhdpConfig> {
        self.algorithm.settings()
    }
}
