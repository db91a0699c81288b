//! Cart-pole dynamics: eq. 2.17–2.18 (with Coulomb cart friction μc·sgn(ḣ) and viscous pivot
//! friction μp·ψ̇, Barto et al. 1983 form) and eq. B.8–B.9 (the same with μc = μp = 0).
//!
//! State `[ψ, ψ̇, h, ḣ]`, ψ in rad from the upright, positive force pushes the cart to +h.
//! The gravity constant is taken as `+9.8` (SPEC §2): with it the upright is unstable; the
//! printed `g = −9.8` is a sign-convention slip.
//!
//! `sgn(0) = 0` in the friction term (a cart at rest feels no Coulomb friction in this model;
//! stiction is not modelled).

use crate::{integrate, Cartpole, CartpoleCost, StepOutcome};

#[inline(always)]
fn sgn(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

impl Cartpole {
    /// Time derivative of `[ψ, ψ̇, h, ḣ]` under the physical force `force` (N).
    #[inline]
    pub fn derivative(&self, x: &[f64; 4], force: f64) -> [f64; 4] {
        let [psi, dpsi, _h, dh] = *x;
        let m = self.pole_mass;
        let l = self.half_length;
        let total = self.cart_mass + m;
        let (s, c) = psi.sin_cos();
        let fric = self.mu_cart * sgn(dh);
        // eq. 2.17 (printed as δ̈; it is ψ̈) / eq. B.8 when μ = 0
        let temp = (-force - m * l * dpsi * dpsi * s + fric) / total;
        let ddpsi = (self.gravity * s + c * temp - self.mu_pole * dpsi / (m * l))
            / (l * (4.0 / 3.0 - m * c * c / total));
        // eq. 2.18 / eq. B.9
        let ddh = (force + m * l * (dpsi * dpsi * s - ddpsi * c) - fric) / total;
        [dpsi, ddpsi, dh, ddh]
    }

    /// Advance `x` by one `dt` under the constant physical force `force` (N), with the
    /// configured integrator. No cost, no failure test.
    #[inline]
    pub fn step_force(&self, x: &mut [f64; 4], force: f64) {
        *x = integrate::step(self.integrator, x, self.dt, |s| self.derivative(s, force));
    }

    /// Failure: |ψ| > ψ_max or |h| > h_max (or a non-finite state).
    #[inline]
    pub fn failed(&self, x: &[f64]) -> bool {
        let (psi, h) = (x[0], x[2]);
        !(psi.abs() <= self.psi_max && h.abs() <= self.h_max) || x.iter().any(|v| !v.is_finite())
    }

    /// eq. 3.12 with the weights `cost_weights` (eq. 3.13): ψ, ψ̇ in rad, h scaled by h_max,
    /// `a` the normalised action in [−1, 1].
    #[inline]
    pub fn quadratic_cost(&self, x: &[f64], a: f64) -> f64 {
        let w = &self.cost_weights;
        let hn = x[2] / self.h_max;
        w[0] * x[0] * x[0] + w[1] * x[1] * x[1] + w[2] * hn * hn + w[3] * x[3] * x[3] + w[4] * a * a
    }

    /// Actor output → physical force. `discrete`: sign of `u` → ±F, with `u = 0` → +F;
    /// otherwise `clamp(u, −1, 1)·F_max` (eq. B.7). A NaN output gives a NaN force (the state
    /// turns NaN and the step reports failure), so a diverged actor is never hidden.
    #[inline]
    pub fn force_from_action(&self, u: f64, discrete: bool) -> f64 {
        if discrete {
            if u < 0.0 {
                -self.force
            } else if u >= 0.0 {
                self.force
            } else {
                f64::NAN
            }
        } else {
            crate::clamp_unit(u) * self.force
        }
    }

    pub(crate) fn step_action(
        &self,
        x: &mut [f64],
        u: f64,
        discrete: bool,
        c_boundary: f64,
    ) -> StepOutcome {
        let s: &mut [f64; 4] = (&mut x[..4])
            .try_into()
            .expect("cart-pole state must have 4 components [psi, dpsi, h, dh]");
        let f = self.force_from_action(u, discrete);
        self.step_force(s, f);
        let a = crate::clamp_unit(u);
        let failed = self.failed(s);
        // evaluation cost: eq. 3.12 for both cart-poles (SPEC §6)
        let c_eval = self.quadratic_cost(s, a);
        let stage = match self.cost {
            CartpoleCost::FailureOnly => 0.0,
            CartpoleCost::Quadratic => c_eval,
        };
        crate::cost::outcome(stage, c_eval, c_boundary, failed, self.failure_penalty)
    }
}
