//! Spacecraft attitude with 3-2-1 Euler angles (ch.2): kinematics eq. 2.19, Euler's equation
//! eq. 2.20 (`J ω̇ = M − ω × Jω`), stage cost eq. 2.21 `r = xᵀPx` with `P = cost_p·I`, `Q = 0`.
//!
//! State `[∂1, ∂2, ∂3, ω1, ω2, ω3]`: ∂1 roll, ∂2 pitch, ∂3 yaw (the 3-2-1 sequence rotates
//! N → B by yaw about 3, pitch about 2, roll about 1), ω body rates. The angles are not wrapped.
//! The applied torque is the actor output clipped component-wise to ±u_max plus the constant
//! `disturbance` (PD baseline: 0.01 N·m each axis).

use crate::math::{inv3, omega_dot, M3, V3};
use crate::{integrate, SpacecraftEuler};

/// Derivative of the 6-state under the total body torque `m`, with `J⁻¹` precomputed.
#[inline(always)]
pub(crate) fn derivative(j: &M3, j_inv: &M3, x: &[f64; 6], m: &V3) -> [f64; 6] {
    let (s1, c1) = x[0].sin_cos();
    let (s2, c2) = x[1].sin_cos();
    let w = [x[3], x[4], x[5]];
    // eq. 2.19: (1/cos∂2)·[[cos∂2, sin∂1 sin∂2, cos∂1 sin∂2], [0, cos∂1 cos∂2, −sin∂1 cos∂2],
    //                      [0, sin∂1, cos∂1]]·ω
    let a = s1 * w[1] + c1 * w[2];
    let inv_c2 = 1.0 / c2;
    let d1 = w[0] + s2 * a * inv_c2;
    let d2 = c1 * w[1] - s1 * w[2];
    let d3 = a * inv_c2;
    // eq. 2.20
    let wd = omega_dot(j, j_inv, &w, m);
    [d1, d2, d3, wd[0], wd[1], wd[2]]
}

impl SpacecraftEuler {
    /// Time derivative of the state under the total body torque `torque` (N·m), no clipping,
    /// no disturbance added.
    pub fn derivative(&self, x: &[f64; 6], torque: &[f64; 3]) -> [f64; 6] {
        derivative(&self.inertia, &inv3(&self.inertia), x, torque)
    }

    /// Advance `x` by one `dt` under the constant total body torque `torque` (N·m) as given
    /// (no clipping, no disturbance), with the configured integrator.
    #[inline]
    pub fn integrate(&self, x: &mut [f64; 6], torque: &[f64; 3]) {
        let j = &self.inertia;
        let j_inv = inv3(j);
        *x = integrate::step(self.integrator, x, self.dt, |s| {
            derivative(j, &j_inv, s, torque)
        });
    }

    /// The torque `step` applies for actor output `u`: clip to ±u_max, then add the
    /// disturbance.
    #[inline]
    pub fn applied_torque(&self, u: &[f64]) -> [f64; 3] {
        let c = crate::clip3(u, self.u_max);
        [
            c[0] + self.disturbance[0],
            c[1] + self.disturbance[1],
            c[2] + self.disturbance[2],
        ]
    }

    /// eq. 2.21 with P = cost_p·I over all six states, Q = 0.
    #[inline]
    pub fn stage_cost(&self, x: &[f64]) -> f64 {
        self.cost_p * x[..6].iter().map(|v| v * v).sum::<f64>()
    }

    /// Failure: any |angle| > angle_limit or any |ω_i| > rate_limit (or a non-finite state).
    #[inline]
    pub fn failed(&self, x: &[f64]) -> bool {
        let ok_angles = x[..3].iter().all(|a| a.abs() <= self.angle_limit);
        let ok_rates = x[3..6].iter().all(|w| w.abs() <= self.rate_limit);
        !(ok_angles && ok_rates)
    }
}
