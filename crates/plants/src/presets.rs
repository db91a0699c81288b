//! The thesis's plant settings (SPEC §2), by preset name.

use crate::math::{quat_from_axis_angle, quat_from_euler_321};
use crate::{Cartpole, CartpoleCost, Integrator, Plant, SpacecraftEuler, SpacecraftQuat};

pub(crate) const NAMES: &[&str] = &[
    "cartpole-discrete",
    "cartpole-continuous",
    "spacecraft-euler",
    "pd-baseline",
    "spacecraft-quat-ch3",
    "spacecraft-quat-ch4",
    "spacecraft-quat",
];

/// eq. 2.17–2.18, ch.2 (Si & Wang 2001 settings).
fn cartpole_discrete() -> Cartpole {
    Cartpole {
        dt: 0.02,
        integrator: Integrator::Rk4,
        force: 10.0,
        cart_mass: 1.0,
        pole_mass: 0.1,
        half_length: 0.5,
        gravity: 9.8,
        mu_cart: 5e-4,
        mu_pole: 2e-6,
        psi_max: 12f64.to_radians(),
        h_max: 2.4,
        max_steps: 10_000,
        cost: CartpoleCost::FailureOnly,
        cost_weights: [5.0, 0.1, 1.0, 0.1, 0.01], // eq. 3.13 (used for evaluation)
        failure_penalty: 1.0,
        initial_state: [0.0; 4],
    }
}

/// eq. B.8–B.9 (no friction), cost eq. 3.12–3.13, failure reward −50 (eq. 3.15).
fn cartpole_continuous() -> Cartpole {
    Cartpole {
        mu_cart: 0.0,
        mu_pole: 0.0,
        max_steps: 500,
        cost: CartpoleCost::Quadratic,
        failure_penalty: 50.0,
        ..cartpole_discrete()
    }
}

/// eq. 2.19–2.21, ch.2.
fn spacecraft_euler() -> SpacecraftEuler {
    SpacecraftEuler {
        dt: 0.05,
        integrator: Integrator::Rk4,
        inertia: [[1.0, 0.1, 0.1], [0.1, 0.1, 0.1], [0.1, 0.1, 0.9]],
        u_max: 1.0,
        cost_p: 0.01,
        angle_limit: 1.5,
        rate_limit: 5.0,
        max_steps: 2000, // 100 s
        failure_penalty: 0.0,
        disturbance: [0.0; 3],
        initial_state: [0.0; 6],
    }
}

/// Fig. 2.5: disturbance 0.01 N·m per axis, initial angles (0.1, −0.1, 0.1) rad.
///
/// dt = 0.01 s, not spacecraft-euler's 0.05 s: with Kd = 10·I the closed loop has a fast pole
/// at −Kd/λ_min(J) ≈ −126 rad/s (λ_min(J) = 0.0793), and RK4 is only stable for
/// |pole·dt| < 2.785, i.e. dt < 0.022 s; at 0.05 s the PD run diverges numerically.
pub(crate) fn pd_baseline() -> SpacecraftEuler {
    SpacecraftEuler {
        dt: 0.01,
        max_steps: 10_000, // 100 s
        disturbance: [0.01; 3],
        initial_state: [0.1, -0.1, 0.1, 0.0, 0.0, 0.0],
        ..spacecraft_euler()
    }
}

/// §3.3: J = diag(3, 2, 1), reward eq. 3.11.
fn spacecraft_quat_ch3() -> SpacecraftQuat {
    SpacecraftQuat {
        dt: 0.02,
        integrator: Integrator::Rk4,
        inertia: [[3.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 1.0]],
        u_max: 5.0,
        k_att: 10.0,
        k_rate: 1.0,
        k_torque: 0.1,
        attitude_limit: None,
        rate_limit: None,
        failure_penalty: 0.0,
        max_steps: 500,
        initial_quaternion: quat_from_euler_321(0.2, 0.2, 0.2),
        initial_rate: [0.1, 0.2, -0.1],
    }
}

/// §4.3.2: cost eq. 4.14, termination penalty 300.
fn spacecraft_quat_ch4() -> SpacecraftQuat {
    SpacecraftQuat {
        dt: 0.01,
        integrator: Integrator::Rk4,
        inertia: [[1.0, 0.02, 0.02], [0.02, 0.8, 0.03], [0.02, 0.03, 0.9]],
        u_max: 0.5,
        k_att: 20.0,
        k_rate: 2.0,
        k_torque: 0.1,
        attitude_limit: Some(2.8),
        rate_limit: Some(8.0),
        failure_penalty: 300.0,
        max_steps: 5000,
        initial_quaternion: quat_from_axis_angle(&[1.0, -0.5, 0.2], 20f64.to_radians()),
        initial_rate: [0.0; 3],
    }
}

pub(crate) fn preset(name: &str) -> Option<Plant> {
    Some(match name {
        "cartpole-discrete" => Plant::CartpoleDiscrete(cartpole_discrete()),
        "cartpole-continuous" => Plant::CartpoleContinuous(cartpole_continuous()),
        "spacecraft-euler" => Plant::SpacecraftEuler(spacecraft_euler()),
        "pd-baseline" => Plant::SpacecraftEuler(pd_baseline()),
        "spacecraft-quat-ch3" => Plant::SpacecraftQuat(spacecraft_quat_ch3()),
        "spacecraft-quat-ch4" | "spacecraft-quat" => Plant::SpacecraftQuat(spacecraft_quat_ch4()),
        _ => return None,
    })
}
