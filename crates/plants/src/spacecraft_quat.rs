//! Spacecraft attitude with a unit quaternion (ch.3/4, App. A): kinematics
//! `q̇ = ½ q ⊗ [0, ω]` (eq. A.3 / 4.12, scalar-first Hamilton product), Euler's equation
//! `J ω̇ = M − ω × Jω` (eq. A.4 / 4.13), cost eq. 3.11 / 4.14
//! `c = k_att(1 − q0²) + k_rate‖ω‖² + k_torque‖M‖²`.
//!
//! State `[q0, q1, q2, q3, ω1, ω2, ω3]`. `q` is renormalised after every step (after the whole
//! RK4 step, not inside the stages). `M` is the actor output clipped component-wise to ±u_max
//! (no disturbance in this plant). Failure: error angle `2·acos(|q0|)` above `attitude_limit`
//! or `‖ω‖` above `rate_limit` (each optional), or a non-finite state.

use crate::math::{dot, inv3, omega_dot, quat_normalised, M3, V3};
use crate::{integrate, SpacecraftQuat};

#[inline(always)]
pub(crate) fn derivative(j: &M3, j_inv: &M3, x: &[f64; 7], m: &V3) -> [f64; 7] {
    let (q0, q1, q2, q3) = (x[0], x[1], x[2], x[3]);
    let w = [x[4], x[5], x[6]];
    // eq. A.3 / 4.12: ½ q ⊗ [0, ω] = ½ [−q_v·ω, q0 ω + q_v × ω]
    let dq0 = -0.5 * (q1 * w[0] + q2 * w[1] + q3 * w[2]);
    let dq1 = 0.5 * (q0 * w[0] + q2 * w[2] - q3 * w[1]);
    let dq2 = 0.5 * (q0 * w[1] + q3 * w[0] - q1 * w[2]);
    let dq3 = 0.5 * (q0 * w[2] + q1 * w[1] - q2 * w[0]);
    // eq. A.4 / 4.13
    let wd = omega_dot(j, j_inv, &w, m);
    [dq0, dq1, dq2, dq3, wd[0], wd[1], wd[2]]
}

impl SpacecraftQuat {
    /// Time derivative of the state under the body torque `torque` (N·m), no clipping.
    pub fn derivative(&self, x: &[f64; 7], torque: &[f64; 3]) -> [f64; 7] {
        derivative(&self.inertia, &inv3(&self.inertia), x, torque)
    }

    /// Advance `x` by one `dt` under the constant body torque `torque` (N·m) as given (no
    /// clipping), with the configured integrator; `renormalise` rescales q to unit norm after
    /// the step (what [`crate::Plant::step`] does).
    #[inline]
    pub fn integrate(&self, x: &mut [f64; 7], torque: &[f64; 3], renormalise: bool) {
        let j = &self.inertia;
        let j_inv = inv3(j);
        let mut y = integrate::step(self.integrator, x, self.dt, |s| {
            derivative(j, &j_inv, s, torque)
        });
        if renormalise {
            let q = quat_normalised(&[y[0], y[1], y[2], y[3]]);
            y[..4].copy_from_slice(&q);
        }
        *x = y;
    }

    /// eq. 3.11 / 4.14 at state `x` with applied torque `m`.
    #[inline]
    pub fn stage_cost(&self, x: &[f64], m: &[f64; 3]) -> f64 {
        let w = [x[4], x[5], x[6]];
        self.k_att * (1.0 - x[0] * x[0]) + self.k_rate * dot(&w, &w) + self.k_torque * dot(m, m)
    }

    /// Failure test (see the module doc); `x`'s quaternion need not be normalised.
    #[inline]
    pub fn failed(&self, x: &[f64]) -> bool {
        let q = quat_normalised(&[x[0], x[1], x[2], x[3]]);
        self.failed_unit(&q, x, self.attitude_cos())
    }

    /// `cos(attitude_limit/2)` for limits below π (2·acos|q0| > L ⟺ |q0| < cos(L/2)); −1 (never
    /// fails) without a limit or for L ≥ π.
    #[inline]
    pub(crate) fn attitude_cos(&self) -> f64 {
        match self.attitude_limit {
            Some(lim) if lim < std::f64::consts::PI => (0.5 * lim).cos(),
            Some(lim) if lim.is_nan() => f64::NAN,
            _ => -1.0,
        }
    }

    /// Failure test with a unit `q` and `attitude_cos` precomputed (the `step` hot path).
    #[inline(always)]
    pub(crate) fn failed_unit(&self, q: &[f64; 4], x: &[f64], attitude_cos: f64) -> bool {
        if x[..7].iter().any(|v| !v.is_finite()) {
            return true;
        }
        // 2·acos(|q0|) > attitude_limit; NaN limit: fails (validate rejects it anyway)
        if attitude_cos.is_nan() || q[0].abs() < attitude_cos {
            return true;
        }
        if let Some(lim) = self.rate_limit {
            let w = [x[4], x[5], x[6]];
            if lim.is_nan() || dot(&w, &w) > lim * lim {
                return true;
            }
        }
        false
    }

    /// `c_boundary` from `attitude_cos` (see [`crate::Plant::cost_boundary`]).
    #[inline(always)]
    pub(crate) fn cost_boundary_from(&self, attitude_cos: f64) -> f64 {
        let att = if self.attitude_limit.is_some() {
            self.k_att * (1.0 - attitude_cos * attitude_cos).max(0.0)
        } else {
            self.k_att
        };
        match self.rate_limit {
            Some(lim) => att.min(self.k_rate * lim * lim),
            None => att,
        }
    }
}
