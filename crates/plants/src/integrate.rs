//! Fixed-step integrators on stack arrays: classic 4th-order Runge–Kutta and explicit Euler.
//!
//! The input (force / torque) is held constant over the step (zero-order hold), which is how
//! every plant in this crate applies the actor output.

use crate::Integrator;

#[inline(always)]
fn axpy<const N: usize>(x: &[f64; N], k: &[f64; N], h: f64) -> [f64; N] {
    let mut y = [0.0; N];
    for i in 0..N {
        y[i] = x[i] + h * k[i];
    }
    y
}

/// Classic RK4: `x + dt/6 (k1 + 2k2 + 2k3 + k4)`.
#[inline(always)]
pub fn rk4<const N: usize, F: Fn(&[f64; N]) -> [f64; N]>(x: &[f64; N], dt: f64, f: F) -> [f64; N] {
    let k1 = f(x);
    let k2 = f(&axpy(x, &k1, 0.5 * dt));
    let k3 = f(&axpy(x, &k2, 0.5 * dt));
    let k4 = f(&axpy(x, &k3, dt));
    let mut y = [0.0; N];
    let h6 = dt / 6.0;
    for i in 0..N {
        y[i] = x[i] + h6 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
    y
}

/// Explicit (forward) Euler: `x + dt f(x)`.
#[inline(always)]
pub fn euler<const N: usize, F: Fn(&[f64; N]) -> [f64; N]>(
    x: &[f64; N],
    dt: f64,
    f: F,
) -> [f64; N] {
    axpy(x, &f(x), dt)
}

/// One step with the chosen integrator.
#[inline(always)]
pub fn step<const N: usize, F: Fn(&[f64; N]) -> [f64; N]>(
    integrator: Integrator,
    x: &[f64; N],
    dt: f64,
    f: F,
) -> [f64; N] {
    match integrator {
        Integrator::Rk4 => rk4(x, dt, f),
        Integrator::Euler => euler(x, dt, f),
    }
}
