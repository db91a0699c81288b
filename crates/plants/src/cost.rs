//! Normalised stage cost for the performance index J̃_H (eq. 2.14–2.16, SPEC §6).
//!
//! `normalised = min(1, c_eval / c_boundary)`, and exactly 1 on a failed step. `c_eval` is the
//! stage cost *without* the failure penalty; for `cartpole-discrete`, whose training cost is
//! binary, it is eq. 3.12's quadratic cost without the effort term (its force is always ±F,
//! so w_u·a² would be a constant floor); `cartpole-continuous` uses `a = clamp(u, −1, 1)`.
//!
//! `c_boundary` is the smallest stage cost a state on the failure boundary can have with zero
//! action — "as bad as being about to fail" — so a controller that hovers at the limits scores
//! ≈ 1 and one that sits at the target scores 0. All constants live in [`Plant::cost_boundary`]:
//!
//! | plant | c_boundary | preset value |
//! |---|---|---|
//! | cart-poles | `min(w_ψ·ψ_max², w_h·1)` (the two position limits; the rates are 0 there) | min(5·(12°)², 1) = 0.2193 |
//! | spacecraft-euler | `cost_p·angle_limit²` (one angle at its limit; the rate limit costs more) | 0.01·1.5² = 0.0225 |
//! | spacecraft-quat | `min(k_att·sin²(min(att_limit, π)/2), k_rate·rate_limit²)`; a missing limit drops its term, and with no limits `k_att` (the largest attitude cost, error angle π) | ch.4: 20·sin²(1.4) = 19.42; ch.3: 10 |
//!
//! The spacecraft-euler boundary ignores the rate limit because `cost_p·rate_limit²` (0.25)
//! exceeds `cost_p·angle_limit²`; the formula takes the minimum of both anyway.

use crate::{Plant, StepOutcome};

impl Plant {
    /// The normalisation constant `c_boundary` of the evaluation cost (see the module doc).
    pub fn cost_boundary(&self) -> f64 {
        match self {
            Plant::CartpoleDiscrete(c) | Plant::CartpoleContinuous(c) => {
                let w = &c.cost_weights;
                (w[0] * c.psi_max * c.psi_max).min(w[2])
            }
            Plant::SpacecraftEuler(s) => {
                let a = s.cost_p * s.angle_limit * s.angle_limit;
                let r = s.cost_p * s.rate_limit * s.rate_limit;
                a.min(r)
            }
            // k_att·sin²(min(L, π)/2) = k_att·(1 − cos²(L/2)); cos(L/2) → 0 for L ≥ π
            Plant::SpacecraftQuat(s) => s.cost_boundary_from(s.attitude_cos().max(0.0)),
        }
    }

    /// The evaluation cost `c_eval` (no failure penalty) of state `x` with actor output `u`,
    /// as [`Plant::step`] computes it for the new state. For the spacecraft `u` is the actor
    /// output before clipping (it is clipped here as in `step`).
    pub fn eval_cost(&self, x: &[f64], u: &[f64]) -> f64 {
        match self {
            // Bang-bang: |force| is always F, so eq. 3.12's effort term would be a constant floor
            // that says nothing of the control; it is left out (a = 0).
            Plant::CartpoleDiscrete(c) => c.quadratic_cost(x, 0.0),
            Plant::CartpoleContinuous(c) => c.quadratic_cost(x, crate::clamp_unit(u[0])),
            Plant::SpacecraftEuler(s) => s.stage_cost(x),
            Plant::SpacecraftQuat(s) => {
                let m = crate::clip3(u, s.u_max);
                s.stage_cost(x, &m)
            }
        }
    }

    /// `min(1, c_eval / c_boundary)`, 1 when `x` has failed.
    pub fn normalised_cost(&self, x: &[f64], u: &[f64]) -> f64 {
        if self.failed(x) {
            1.0
        } else {
            normalise(self.eval_cost(x, u), self.cost_boundary())
        }
    }
}

#[inline(always)]
pub(crate) fn normalise(c_eval: f64, c_boundary: f64) -> f64 {
    let r = c_eval / c_boundary;
    if r < 1.0 {
        r
    } else {
        1.0
    }
}

/// Assemble a step's outcome: training cost (`stage` + penalty on failure), normalised cost.
#[inline(always)]
pub(crate) fn outcome(
    stage: f64,
    c_eval: f64,
    c_boundary: f64,
    failed: bool,
    penalty: f64,
) -> StepOutcome {
    if failed {
        StepOutcome {
            cost: stage + penalty,
            normalised_cost: 1.0,
            failed: true,
        }
    } else {
        StepOutcome {
            cost: stage,
            normalised_cost: normalise(c_eval, c_boundary),
            failed: false,
        }
    }
}
