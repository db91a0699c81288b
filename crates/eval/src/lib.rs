//! Evaluation: everything that steps a plant under a policy read from a run. Rollouts, the
//! performance index J̃_H (eq. 2.14) and the outcome of an episode ([`perf`]); the closed loop
//! linearised at the plant's target and its stability ([`stability`]); the outcome over
//! sampled inertias ([`robustness`]); return surfaces over the actor's landscape plane and
//! Sullivan et al.'s cliff scans ([`surface`], [`scan`]).
//!
//! Loss geometry (directions, planes, grids, losses, indices, curvature) is `landscape`'s; this
//! crate borrows its planes and its grid evaluator, and never a trainer.

pub mod perf;
pub mod robustness;
pub mod scan;
pub mod stability;
pub mod surface;

#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct EvalError(pub String);

impl From<run::RunError> for EvalError {
    fn from(e: run::RunError) -> Self {
        EvalError(e.to_string())
    }
}

impl From<landscape::LandscapeError> for EvalError {
    fn from(e: landscape::LandscapeError) -> Self {
        EvalError(e.0)
    }
}
