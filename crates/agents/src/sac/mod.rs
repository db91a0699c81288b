//! Soft Actor-Critic (thesis ch. 3, SPEC §3.2) with Stable-Baselines3 semantics, split by
//! concern: the settings and the run's analysis section ([`config`]), the losses and their
//! gradients on flat parameters ([`losses`], shared with the loss landscapes' tests), the agent
//! and its gradient step in SB3's `SAC.train` order ([`agent`]), and the training loop that
//! writes the run ([`train`]). The replay buffer is the crate's ([`crate::replay`]).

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
pub(crate) use train::train;
