//! Plants (simulators) for rlscape — no learning code here.
//!
//! Each plant integrates with fixed-step RK4 (or Euler), exposes its state, action bound, stage
//! cost, failure test and a normalised stage cost in [0, 1] for the performance index J̃_H
//! (eq. 2.14–2.16). Learners only ever see states, actions and costs: the inertia stays here.
//!
//! Action convention: [`Plant::step`] takes the *actor output* `u` (in units where the bound is
//! [`Plant::action_bound`]) and maps it to the physical input itself: the sign of `u` → ±F for
//! `cartpole-discrete`, `a·F_max` for `cartpole-continuous`, the torque clipped to ±u_max for the
//! spacecraft.
//!
//! Modules: `cartpole` (eq. 2.17–2.18, B.8–B.9), `spacecraft_euler` (eq. 2.19–2.21),
//! `spacecraft_quat` (eq. A.3–A.4, 3.11, 4.12–4.14), `integrate` (RK4, Euler), [`math`]
//! (3-vectors, 3×3, quaternions), `cost` (normalised cost and its `c_boundary` constants),
//! `presets`, `validate`, `pd` (Fig. 2.5 baseline), `describe` (what the rest of rlscape asks of a
//! plant: figure panels, the action's unit, the goal, the linearisation chart, the inertia).
//!
//! Settled here (the thesis is silent or inconsistent):
//! - the input is held constant over a step; RK4 (or Euler) is fixed-step, the quaternion is
//!   renormalised after each whole step;
//! - `cartpole-discrete`: `u ≥ 0` → +F, `u < 0` → −F; Coulomb friction uses `sgn(0) = 0`;
//! - a non-finite state always counts as failed, and a NaN actor output is propagated (it
//!   makes the state NaN, so the step fails) rather than silently replaced;
//! - the step's cost is evaluated at the *new* state with the applied (clipped) action;
//! - `pd-baseline` integrates at dt = 0.01 s: at spacecraft-euler's 0.05 s the Kd = 10 loop is
//!   outside RK4's stability region (see `presets`).

use serde::{Deserialize, Serialize};

pub use describe::{Chart, Goal, StateGroup};

mod cartpole;
mod cost;
mod describe;
mod integrate;
pub mod math;
mod pd;
mod presets;
mod spacecraft_euler;
mod spacecraft_quat;
mod validate;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Integrator {
    Rk4,
    Euler,
}

/// What a cart-pole charges per step during training.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CartpoleCost {
    /// 0 while balanced; only the failure penalty counts (Si & Wang 2001).
    FailureOnly,
    /// eq. 3.12–3.13.
    Quadratic,
}

/// eq. 2.17–2.18 (friction) / B.8–B.9 (μ = 0). Angles in rad.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Cartpole {
    pub dt: f64,
    pub integrator: Integrator,
    /// F (discrete: ±F) or F_max (continuous), N
    pub force: f64,
    pub cart_mass: f64,
    pub pole_mass: f64,
    /// half length l, m
    pub half_length: f64,
    /// +9.8: upright unstable (SPEC §2)
    pub gravity: f64,
    pub mu_cart: f64,
    pub mu_pole: f64,
    /// failure |ψ| > psi_max (rad)
    pub psi_max: f64,
    /// failure |h| > h_max (m)
    pub h_max: f64,
    pub max_steps: usize,
    pub cost: CartpoleCost,
    /// eq. 3.13 weights [w_ψ, w_ψ̇, w_h, w_ḣ, w_u]
    pub cost_weights: [f64; 5],
    /// added to the stage cost at failure (discrete: 1; continuous: 50, eq. 3.15)
    pub failure_penalty: f64,
    /// [ψ, ψ̇, h, ḣ]
    pub initial_state: [f64; 4],
}

/// eq. 2.19–2.21: 3-2-1 Euler angles and body rates; cost xᵀPx with P = p·I.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpacecraftEuler {
    pub dt: f64,
    pub integrator: Integrator,
    pub inertia: [[f64; 3]; 3],
    pub u_max: f64,
    pub cost_p: f64,
    /// episode ends when any |angle| > angle_limit (rad) ...
    pub angle_limit: f64,
    /// ... or any |ω_i| > rate_limit (rad/s)
    pub rate_limit: f64,
    pub max_steps: usize,
    pub failure_penalty: f64,
    /// constant body torque added to the control (PD baseline: 0.01 each axis)
    pub disturbance: [f64; 3],
    /// [∂1, ∂2, ∂3, ω1, ω2, ω3]
    pub initial_state: [f64; 6],
}

/// App. A / eq. 4.12–4.14: unit quaternion (scalar first) and body rates.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpacecraftQuat {
    pub dt: f64,
    pub integrator: Integrator,
    pub inertia: [[f64; 3]; 3],
    pub u_max: f64,
    /// cost weights k_att, k_rate, k_torque (eq. 3.11 / 4.14)
    pub k_att: f64,
    pub k_rate: f64,
    pub k_torque: f64,
    /// failure when 2·acos(|q0|) exceeds this (rad); None: no attitude failure
    pub attitude_limit: Option<f64>,
    /// failure when ‖ω‖ exceeds this (rad/s); None: no rate failure
    pub rate_limit: Option<f64>,
    pub failure_penalty: f64,
    pub max_steps: usize,
    pub initial_quaternion: [f64; 4],
    pub initial_rate: [f64; 3],
}

/// A plant with all its parameters resolved. Serialises (tag `kind`) into the run manifest.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum Plant {
    CartpoleDiscrete(Cartpole),
    CartpoleContinuous(Cartpole),
    SpacecraftEuler(SpacecraftEuler),
    SpacecraftQuat(SpacecraftQuat),
}

/// Result of one step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepOutcome {
    /// training stage cost at the new state with the applied action, plus the failure penalty
    /// when `failed`
    pub cost: f64,
    /// evaluation cost in [0, 1] (SPEC §6): min(1, c / c_boundary); 1 when failed
    pub normalised_cost: f64,
    pub failed: bool,
}

#[derive(Debug, thiserror::Error, PartialEq)]
#[error("{field}: {message}")]
pub struct PlantError {
    /// dotted path, e.g. `plant.dt`
    pub field: String,
    pub message: String,
}

impl Plant {
    /// Presets: `cartpole-discrete` (ch.2), `cartpole-continuous` (ch.3 / App. B),
    /// `spacecraft-euler` (ch.2), `spacecraft-quat-ch3`, `spacecraft-quat-ch4`
    /// (alias `spacecraft-quat`), `pd-baseline` (spacecraft-euler with the Fig. 2.5 disturbance
    /// and initial angles).
    pub fn preset(name: &str) -> Option<Plant> {
        presets::preset(name)
    }

    /// Every name [`Plant::preset`] accepts, the alias `spacecraft-quat` last.
    pub fn preset_names() -> &'static [&'static str] {
        presets::NAMES
    }

    /// Every field checked: finite, dt > 0, masses/lengths > 0, inertia symmetric positive
    /// definite, limits > 0, max_steps > 0, ‖q0‖ > 0. Errors name the field (`plant.dt`).
    ///
    /// Also: cost weights ≥ 0 with the ones that set `c_boundary` > 0, friction ≥ 0, failure
    /// penalty ≥ 0, `angle_limit` < π/2 (eq. 2.19 is singular at pitch ±π/2), and the initial
    /// state inside the failure limits.
    pub fn validate(&self) -> Result<(), PlantError> {
        self.validate_impl()
    }

    /// The serde tag: `cartpole-discrete`, `cartpole-continuous`, `spacecraft-euler`,
    /// `spacecraft-quat`.
    pub fn kind(&self) -> &'static str {
        match self {
            Plant::CartpoleDiscrete(_) => "cartpole-discrete",
            Plant::CartpoleContinuous(_) => "cartpole-continuous",
            Plant::SpacecraftEuler(_) => "spacecraft-euler",
            Plant::SpacecraftQuat(_) => "spacecraft-quat",
        }
    }

    pub fn state_dim(&self) -> usize {
        match self {
            Plant::CartpoleDiscrete(_) | Plant::CartpoleContinuous(_) => 4,
            Plant::SpacecraftEuler(_) => 6,
            Plant::SpacecraftQuat(_) => 7,
        }
    }

    pub fn action_dim(&self) -> usize {
        match self {
            Plant::CartpoleDiscrete(_) | Plant::CartpoleContinuous(_) => 1,
            Plant::SpacecraftEuler(_) | Plant::SpacecraftQuat(_) => 3,
        }
    }

    /// bound of the actor output (1 for cart-poles and spacecraft-euler... u_max for quat)
    ///
    /// Precisely: 1 for the cart-poles, `u_max` for both spacecraft (1 N·m in the
    /// `spacecraft-euler` preset, whose actor is a tanh output in N·m).
    pub fn action_bound(&self) -> f64 {
        match self {
            Plant::CartpoleDiscrete(_) | Plant::CartpoleContinuous(_) => 1.0,
            Plant::SpacecraftEuler(s) => s.u_max,
            Plant::SpacecraftQuat(s) => s.u_max,
        }
    }

    pub fn dt(&self) -> f64 {
        match self {
            Plant::CartpoleDiscrete(c) | Plant::CartpoleContinuous(c) => c.dt,
            Plant::SpacecraftEuler(s) => s.dt,
            Plant::SpacecraftQuat(s) => s.dt,
        }
    }

    pub fn max_steps(&self) -> usize {
        match self {
            Plant::CartpoleDiscrete(c) | Plant::CartpoleContinuous(c) => c.max_steps,
            Plant::SpacecraftEuler(s) => s.max_steps,
            Plant::SpacecraftQuat(s) => s.max_steps,
        }
    }

    /// The configured initial state; for the quaternion plant `[q0/‖q0‖, ω0]`.
    pub fn initial_state(&self) -> Vec<f64> {
        match self {
            Plant::CartpoleDiscrete(c) | Plant::CartpoleContinuous(c) => c.initial_state.to_vec(),
            Plant::SpacecraftEuler(s) => s.initial_state.to_vec(),
            Plant::SpacecraftQuat(s) => quat_initial_state(s).to_vec(),
        }
    }

    /// `psi, dpsi, h, dh` / `phi, theta, psi, w1, w2, w3` (∂1 roll, ∂2 pitch, ∂3 yaw) /
    /// `q0, q1, q2, q3, w1, w2, w3`.
    pub fn state_names(&self) -> Vec<&'static str> {
        match self {
            Plant::CartpoleDiscrete(_) | Plant::CartpoleContinuous(_) => {
                vec!["psi", "dpsi", "h", "dh"]
            }
            Plant::SpacecraftEuler(_) => vec!["phi", "theta", "psi", "w1", "w2", "w3"],
            Plant::SpacecraftQuat(_) => vec!["q0", "q1", "q2", "q3", "w1", "w2", "w3"],
        }
    }

    /// A spacecraft state's attitude error angle (rad, the rotation to the target, 2·acos|q0|)
    /// and its rate ‖ω‖ (rad/s); `None` for the cart-pole.
    pub fn attitude_error(&self, x: &[f64]) -> Option<(f64, f64)> {
        let norm = |w: &[f64]| w.iter().map(|v| v * v).sum::<f64>().sqrt();
        match self {
            Plant::CartpoleDiscrete(_) | Plant::CartpoleContinuous(_) => None,
            Plant::SpacecraftEuler(_) => Some((
                math::quat_error_angle(&math::quat_from_euler_321(x[0], x[1], x[2])),
                norm(&x[3..6]),
            )),
            Plant::SpacecraftQuat(_) => Some((
                math::quat_error_angle(&[x[0], x[1], x[2], x[3]]),
                norm(&x[4..7]),
            )),
        }
    }

    /// One step of dt from `x` (overwritten) under actor output `u`.
    ///
    /// Panics when `x` or `u` is shorter than [`Plant::state_dim`] / [`Plant::action_dim`].
    /// Allocation-free.
    #[inline]
    pub fn step(&self, x: &mut [f64], u: &[f64]) -> StepOutcome {
        match self {
            Plant::CartpoleDiscrete(c) => c.step_action(x, u[0], true, self.cost_boundary()),
            Plant::CartpoleContinuous(c) => c.step_action(x, u[0], false, self.cost_boundary()),
            Plant::SpacecraftEuler(s) => {
                let st: &mut [f64; 6] = (&mut x[..6])
                    .try_into()
                    .expect("spacecraft-euler state has 6 components");
                let m = s.applied_torque(u);
                s.integrate(st, &m);
                let failed = s.failed(st);
                let c = s.stage_cost(st); // eq. 2.21
                cost::outcome(c, c, self.cost_boundary(), failed, s.failure_penalty)
            }
            Plant::SpacecraftQuat(s) => {
                let st: &mut [f64; 7] = (&mut x[..7])
                    .try_into()
                    .expect("spacecraft-quat state has 7 components");
                let m = clip3(u, s.u_max);
                s.integrate(st, &m, true);
                let ac = s.attitude_cos(); // one cos per step serves both uses
                let failed = s.failed_unit(&[st[0], st[1], st[2], st[3]], st, ac);
                let c = s.stage_cost(st, &m); // eq. 3.11 / 4.14
                let b = s.cost_boundary_from(ac.max(0.0));
                cost::outcome(c, c, b, failed, s.failure_penalty)
            }
        }
    }

    /// The plant's failure test at `x` (a non-finite state always fails).
    pub fn failed(&self, x: &[f64]) -> bool {
        match self {
            Plant::CartpoleDiscrete(c) | Plant::CartpoleContinuous(c) => c.failed(x),
            Plant::SpacecraftEuler(s) => s.failed(x),
            Plant::SpacecraftQuat(s) => s.failed(x),
        }
    }
}

/// Component-wise clip of the first three entries of `u` to ±`u_max` (NaN stays NaN).
#[inline(always)]
pub(crate) fn clip3(u: &[f64], u_max: f64) -> [f64; 3] {
    [
        u[0].clamp(-u_max, u_max),
        u[1].clamp(-u_max, u_max),
        u[2].clamp(-u_max, u_max),
    ]
}

/// clamp to [−1, 1] (NaN stays NaN).
#[inline(always)]
pub(crate) fn clamp_unit(u: f64) -> f64 {
    u.clamp(-1.0, 1.0)
}

pub(crate) fn quat_initial_state(s: &SpacecraftQuat) -> [f64; 7] {
    let q = math::quat_normalised(&s.initial_quaternion);
    let w = s.initial_rate;
    [q[0], q[1], q[2], q[3], w[0], w[1], w[2]]
}

/// Fig. 2.5 PD baseline on `spacecraft-euler`.
#[derive(Clone, Debug)]
pub struct PdResult {
    pub t: Vec<f64>,
    /// `[steps + 1][6]`
    pub states: Vec<Vec<f64>>,
    /// `[steps][3]` applied torques (before the disturbance)
    pub torques: Vec<[f64; 3]>,
    /// 2 % settling time: first t after which every state component stays within
    /// 0.02 · max_i |x_i(0) − x_i(T)| of its final value x_i(T) (PD leaves a steady offset
    /// Kp⁻¹·disturbance, so settling is to that offset, not to zero)
    pub settled_at: Option<f64>,
    pub max_abs_torque: f64,
}

/// The `pd-baseline` preset's spacecraft (Fig. 2.5: the disturbance and initial angles).
pub fn pd_preset() -> SpacecraftEuler {
    presets::pd_baseline()
}

/// u = −Kp·angles − Kd·ω on the given plant (use `Plant::preset("pd-baseline")`), for `duration` s.
pub fn pd_baseline(plant: &SpacecraftEuler, kp: f64, kd: f64, duration: f64) -> PdResult {
    pd::run(plant, kp, kd, duration)
}

pub use pd::{steps as pd_steps, stream as pd_stream, PdSummary};
