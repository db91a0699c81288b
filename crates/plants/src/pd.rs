//! Fig. 2.5 PD baseline on `spacecraft-euler`: `u = −Kp·∂ − Kd·ω` with scalar gains
//! (Kp = kp·I, Kd = kd·I), clipped to ±u_max, plus the plant's constant disturbance torque,
//! integrated with the plant's integrator (RK4 in the preset).
//!
//! The closed loop's equilibrium is ω = 0 and `−kp·∂* + d = 0`, i.e. `∂* = +Kp⁻¹·d` (the
//! controller must hold a steady offset to cancel the disturbance; there is no integral term).

use crate::{PdResult, SpacecraftEuler};

pub(crate) fn run(plant: &SpacecraftEuler, kp: f64, kd: f64, duration: f64) -> PdResult {
    let steps = if duration > 0.0 && plant.dt > 0.0 {
        (duration / plant.dt).round() as usize
    } else {
        0
    };
    let mut x = plant.initial_state;
    let mut t = Vec::with_capacity(steps + 1);
    let mut states = Vec::with_capacity(steps + 1);
    let mut torques = Vec::with_capacity(steps);
    t.push(0.0);
    states.push(x.to_vec());
    let mut max_abs_torque = 0.0f64;
    for k in 0..steps {
        let u = [
            -kp * x[0] - kd * x[3],
            -kp * x[1] - kd * x[4],
            -kp * x[2] - kd * x[5],
        ];
        let applied = crate::clip3(&u, plant.u_max);
        for v in applied {
            max_abs_torque = max_abs_torque.max(v.abs());
        }
        torques.push(applied);
        let total = plant.applied_torque(&u);
        plant.integrate(&mut x, &total);
        t.push((k + 1) as f64 * plant.dt);
        states.push(x.to_vec());
    }
    let settled_at = settling_time(&t, &states);
    PdResult {
        t,
        states,
        torques,
        settled_at,
        max_abs_torque,
    }
}

/// 2 % settling time as documented on [`PdResult::settled_at`]; None when the trajectory is
/// empty or not finite.
fn settling_time(t: &[f64], states: &[Vec<f64>]) -> Option<f64> {
    let last = states.last()?;
    let first = states.first()?;
    if states.iter().flatten().any(|v| !v.is_finite()) {
        return None;
    }
    let span = first
        .iter()
        .zip(last)
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    let band = 0.02 * span;
    let outside = |s: &Vec<f64>| s.iter().zip(last).any(|(v, f)| (v - f).abs() > band);
    match states.iter().rposition(outside) {
        None => Some(t[0]),
        Some(k) => t.get(k + 1).copied(),
    }
}
