//! Online ADHDP (thesis §2.2.2, App. A; Si & Wang 2001).
//!
//! Critic J(x, u; w_c), actor u = π(x; w_a). At every simulation step t the plant moves from
//! x(t−1) under u(t−1) to x(t) and charges r(t); the critic is trained on the TD error
//! e_c(t) = r(t) + γJ(t) − J(t−1) (eq. 2.3) and the actor drives J(t) towards 0 through ∂J/∂u
//! (eq. A.12–A.15). One sample per step, no minibatch, no replay.
//!
//! Split by concern: the settings and the run's analysis section ([`config`]), the learner and
//! its per-step update ([`learner`]), and the episode loop that writes the run ([`train`]).

pub mod config;
pub mod learner;
mod train;

pub use config::{
    AdhdpConfig, Bootstrap, CriticLoss, Dtype, FailureUpdate, Init, LrDecay, Optimizer, TdForm,
};
pub use learner::{Learner, StepLog};
pub(crate) use train::train;
