//! What the rest of rlscape asks of a plant, answered here so that no crate outside `plants`
//! matches on one: how its states group into figure panels and what the actor's output is in,
//! what counts as success, the chart its closed loop is linearised in at the target, how a
//! perturbed initial state is put back on the state's manifold, and its inertia and how a
//! spacecraft is flown with another.
//!
//! A new plant adds a variant to [`Plant`], its module, its presets and an arm in each method
//! here and in `lib.rs`; the compiler names every arm it still lacks (nothing below ends in a
//! `_ =>` that could swallow it). `docs/decisions.md` ("A new plant") has the recipe.

use crate::{math, Plant, PlantError};
use std::ops::Range;

/// A figure panel of a state history: the states of one unit (angles apart from rates,
/// positions apart from velocities), as the thesis plots them.
#[derive(Clone, Debug, PartialEq)]
pub struct StateGroup {
    pub title: &'static str,
    pub unit: &'static str,
    /// the states' indices
    pub states: Range<usize>,
}

/// What a controller of the plant is judged on (SPEC §6).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Goal {
    /// no failure over the horizon (the cart-poles: balanced)
    Balance,
    /// no failure, and the tail of the horizon near the target (the spacecraft: stabilised,
    /// else not settled)
    Settle,
}

/// The coordinates a plant's closed loop is linearised in at its target state x* (the
/// origin): the state itself, or, for the unit quaternion, its vector part and the rates (q₀
/// follows from ‖q‖ = 1 and is flat at the target).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Chart {
    kind: ChartKind,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum ChartKind {
    Plain(usize),
    /// 7 states (q₀..q₃, ω), 6 coordinates (q₁..q₃, ω)
    Quat,
}

impl Chart {
    /// Coordinates of the chart.
    pub fn dim(self) -> usize {
        match self.kind {
            ChartKind::Plain(n) => n,
            ChartKind::Quat => 6,
        }
    }

    /// The state at coordinates `e` (`e` = 0: the target).
    pub fn state(self, e: &[f64]) -> Vec<f64> {
        match self.kind {
            ChartKind::Plain(_) => e.to_vec(),
            ChartKind::Quat => {
                let q0 = (1.0 - e[..3].iter().map(|v| v * v).sum::<f64>())
                    .max(0.0)
                    .sqrt();
                let mut x = vec![q0];
                x.extend_from_slice(e);
                x
            }
        }
    }

    /// The coordinates of state `x`.
    pub fn coords(self, x: &[f64]) -> Vec<f64> {
        match self.kind {
            ChartKind::Plain(_) => x.to_vec(),
            ChartKind::Quat => {
                // q and −q are one attitude: the hemisphere q₀ ≥ 0
                let s = if x[0] < 0.0 { -1.0 } else { 1.0 };
                let n = x[..4].iter().map(|v| v * v).sum::<f64>().sqrt();
                let mut e: Vec<f64> = x[1..4].iter().map(|v| s * v / n).collect();
                e.extend_from_slice(&x[4..7]);
                e
            }
        }
    }

    /// The state component coordinate `j` moves at the target (∂x/∂e is a selection there).
    pub fn state_index(self, j: usize) -> usize {
        match self.kind {
            ChartKind::Plain(_) => j,
            ChartKind::Quat => j + 1,
        }
    }

    /// The coordinates' names.
    pub fn names(self, plant: &Plant) -> Vec<String> {
        match self.kind {
            ChartKind::Plain(_) => plant.state_names().iter().map(|s| s.to_string()).collect(),
            ChartKind::Quat => ["q1", "q2", "q3", "w1", "w2", "w3"]
                .map(String::from)
                .to_vec(),
        }
    }
}

impl Plant {
    /// The state history's figure panels.
    pub fn state_groups(&self) -> Vec<StateGroup> {
        let g = |title, unit, states| StateGroup {
            title,
            unit,
            states,
        };
        match self {
            Plant::CartpoleDiscrete(_) | Plant::CartpoleContinuous(_) => vec![
                g("Pole angle", "rad", 0..1),
                g("Pole rate", "rad/s", 1..2),
                g("Cart position", "m", 2..3),
                g("Cart velocity", "m/s", 3..4),
            ],
            Plant::SpacecraftEuler(_) => vec![
                g("Attitude angles", "rad", 0..3),
                g("Angular rate", "rad/s", 3..6),
            ],
            Plant::SpacecraftQuat(_) => vec![
                // a unit quaternion has no unit; "1" read as a tick label on its axis
                g("Attitude quaternion", "q (unitless)", 0..4),
                g("Angular rate", "rad/s", 4..7),
            ],
        }
    }

    /// What the actor's output u is, in its unit (see [`Plant::step`]'s action convention):
    /// both spacecraft take the torque itself in N·m, bounded by u_max.
    pub fn action_label(&self) -> &'static str {
        match self {
            Plant::CartpoleDiscrete(_) => "its sign pushes with ±F",
            Plant::CartpoleContinuous(_) => "force / F_max",
            Plant::SpacecraftEuler(_) | Plant::SpacecraftQuat(_) => "torque, N·m",
        }
    }

    /// What a controller is judged on.
    pub fn goal(&self) -> Goal {
        match self {
            Plant::CartpoleDiscrete(_) | Plant::CartpoleContinuous(_) => Goal::Balance,
            Plant::SpacecraftEuler(_) | Plant::SpacecraftQuat(_) => Goal::Settle,
        }
    }

    /// Whether the actor's output is used as a continuous input (the discrete cart-pole takes
    /// only its sign: a policy-gradient learner has nothing to differentiate through).
    pub fn continuous_action(&self) -> bool {
        !matches!(self, Plant::CartpoleDiscrete(_))
    }

    /// The chart the closed loop is linearised in at the target; an error for a plant whose
    /// step is not differentiable in the action.
    pub fn chart(&self) -> Result<Chart, PlantError> {
        let kind = match self {
            Plant::SpacecraftQuat(_) => ChartKind::Quat,
            Plant::SpacecraftEuler(_) | Plant::CartpoleContinuous(_) => {
                ChartKind::Plain(self.state_dim())
            }
            Plant::CartpoleDiscrete(_) => {
                return Err(PlantError {
                    field: "plant".into(),
                    message: "the discrete cart-pole's force is bang-bang (±F by the action's sign): it has no linearisation; use a continuous plant".into(),
                })
            }
        };
        Ok(Chart { kind })
    }

    /// `x`, a state moved off the plant's state manifold (an initial state perturbed component
    /// by component), put back on it: the quaternion renormalised; other states as they are.
    pub fn project(&self, x: &mut [f64]) {
        match self {
            Plant::SpacecraftQuat(_) => {
                let n = x[..4].iter().map(|q| q * q).sum::<f64>().sqrt();
                x[..4].iter_mut().for_each(|q| *q /= n);
            }
            Plant::CartpoleDiscrete(_)
            | Plant::CartpoleContinuous(_)
            | Plant::SpacecraftEuler(_) => {}
        }
    }

    /// The spacecraft's inertia (kg·m²); `None` for a cart-pole.
    pub fn inertia(&self) -> Option<[[f64; 3]; 3]> {
        match self {
            Plant::SpacecraftQuat(s) => Some(s.inertia),
            Plant::SpacecraftEuler(s) => Some(s.inertia),
            Plant::CartpoleDiscrete(_) | Plant::CartpoleContinuous(_) => None,
        }
    }

    /// The same spacecraft with inertia `j`, episodes of `horizon` steps, and its initial
    /// attitude turned by `angle` (rad) about the unit `axis` when given (the Euler plant's
    /// angles moved along the axis: small turns); `None` for a cart-pole.
    pub fn with_inertia(
        &self,
        j: [[f64; 3]; 3],
        turn: Option<([f64; 3], f64)>,
        horizon: usize,
    ) -> Option<Plant> {
        let mut p = self.clone();
        match &mut p {
            Plant::SpacecraftQuat(s) => {
                s.inertia = j;
                s.max_steps = horizon;
                if let Some((axis, angle)) = turn {
                    let dq = math::quat_from_axis_angle(&axis, angle);
                    let q0 = math::quat_normalised(&s.initial_quaternion);
                    s.initial_quaternion = math::quat_mul(&dq, &q0);
                }
            }
            Plant::SpacecraftEuler(s) => {
                s.inertia = j;
                s.max_steps = horizon;
                if let Some((axis, angle)) = turn {
                    for (k, a) in axis.iter().enumerate() {
                        s.initial_state[k] += a * angle;
                    }
                }
            }
            Plant::CartpoleDiscrete(_) | Plant::CartpoleContinuous(_) => return None,
        }
        Some(p)
    }
}
