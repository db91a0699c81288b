//! Training dynamics: what a run's learner did over its training, read from its step log,
//! traces and snapshots. The time–TD–actor, state–TD, TD-by-episode and saturation views of
//! thesis §4.2.2 ([`views`]), and the plasticity of the networks over the snapshots: weight
//! norms, feature rank, and the critic's curvature at each snapshot ([`plasticity`]).
//!
//! Neither steps a plant (that is `eval`'s) nor builds a landscape (that is `landscape`'s); both
//! borrow `landscape`'s PCA, linear algebra and Hessian.

pub mod plasticity;
pub mod views;

#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct DynamicsError(pub String);

impl From<run::RunError> for DynamicsError {
    fn from(e: run::RunError) -> Self {
        DynamicsError(e.to_string())
    }
}

impl From<landscape::LandscapeError> for DynamicsError {
    fn from(e: landscape::LandscapeError) -> Self {
        DynamicsError(e.0)
    }
}
