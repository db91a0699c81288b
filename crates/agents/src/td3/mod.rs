//! Native TD3 (Fujimoto et al. 2018, "Addressing Function Approximation Error in Actor-Critic
//! Methods") with Stable-Baselines3's semantics and defaults: twin critics with the clipped
//! double-Q target, target policy smoothing, delayed actor and target updates, a deterministic
//! tanh actor. Split by concern: the settings and the run's analysis section ([`config`]), the
//! losses and their gradients on flat parameters ([`losses`]), the agent and its gradient step in
//! SB3's `TD3.train` order ([`agent`]), and the training loop that writes the run ([`train`]).
//! The replay buffer is the crate's ([`crate::replay`]).

pub mod agent;
pub mod config;
pub mod losses;
mod train;

pub use crate::replay::{Dtype, ReferenceSource, ReplayBuffer};
pub use agent::{Agent, GradLog};
pub use config::{Td3Config, NET_ARCH};
pub use losses::{Params, Smoothing, Td3, Td3Workspace, Transitions};
