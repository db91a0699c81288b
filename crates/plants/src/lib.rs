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

use serde::{Deserialize, Serialize};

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
    pub fn preset(name: &str) -> Option<Plant>;
    pub fn preset_names() -> &'static [&'static str];
    /// Every field checked: finite, dt > 0, masses/lengths > 0, inertia symmetric positive
    /// definite, limits > 0, max_steps > 0, ‖q0‖ > 0. Errors name the field (`plant.dt`).
    pub fn validate(&self) -> Result<(), PlantError>;
    pub fn kind(&self) -> &'static str;
    pub fn state_dim(&self) -> usize;
    pub fn action_dim(&self) -> usize;
    /// bound of the actor output (1 for cart-poles and spacecraft-euler... u_max for quat)
    pub fn action_bound(&self) -> f64;
    pub fn dt(&self) -> f64;
    pub fn max_steps(&self) -> usize;
    pub fn initial_state(&self) -> Vec<f64>;
    pub fn state_names(&self) -> Vec<&'static str>;
    /// One step of dt from `x` (overwritten) under actor output `u`.
    pub fn step(&self, x: &mut [f64], u: &[f64]) -> StepOutcome;
    pub fn failed(&self, x: &[f64]) -> bool;
}

/// Fig. 2.5 PD baseline on `spacecraft-euler`.
#[derive(Clone, Debug)]
pub struct PdResult {
    pub t: Vec<f64>,
    /// [steps + 1][6]
    pub states: Vec<Vec<f64>>,
    /// [steps][3] applied torques (before the disturbance)
    pub torques: Vec<[f64; 3]>,
    /// 2 % settling time: first t after which every state component stays within
    /// 0.02 · max_i |x_i(0) − x_i(T)| of its final value x_i(T) (PD leaves a steady offset
    /// Kp⁻¹·disturbance, so settling is to that offset, not to zero)
    pub settled_at: Option<f64>,
    pub max_abs_torque: f64,
}

/// u = −Kp·angles − Kd·ω on the given plant (use `Plant::preset("pd-baseline")`), for `duration` s.
pub fn pd_baseline(plant: &SpacecraftEuler, kp: f64, kd: f64, duration: f64) -> PdResult;
