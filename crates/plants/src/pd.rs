//! Fig. 2.5 PD baseline on `spacecraft-euler`: `u = −Kp·∂ − Kd·ω` with scalar gains
//! (Kp = kp·I, Kd = kd·I), clipped to ±u_max, plus the plant's constant disturbance torque,
//! integrated with the plant's integrator (RK4 in the preset).
//!
//! The closed loop's equilibrium is ω = 0 and `−kp·∂* + d = 0`, i.e. `∂* = +Kp⁻¹·d` (the
//! controller must hold a steady offset to cancel the disturbance; there is no integral term).

use crate::{PdResult, SpacecraftEuler};

pub(crate) fn run(plant: &SpacecraftEuler, kp: f64, kd: f64, duration: f64) -> PdResult {
    let (mut t, mut states, mut torques) = (vec![], vec![], vec![]);
    let s = stream(plant, kp, kd, duration, |tk, x, u| {
        t.push(tk);
        states.push(x.to_vec());
        if let Some(u) = u {
            torques.push(u);
        }
    });
    PdResult {
        t,
        states,
        torques,
        settled_at: s.settled_at,
        max_abs_torque: s.max_abs_torque,
    }
}

/// The steps of a `duration`-second run at the plant's dt.
pub fn steps(plant: &SpacecraftEuler, duration: f64) -> u64 {
    if duration > 0.0 && plant.dt > 0.0 {
        (duration / plant.dt).round() as u64
    } else {
        0
    }
}

/// One pass of the closed loop from the initial state: `visit(t, x, u)` at each sample, with the
/// torque applied from x (None at the last state).
fn walk(
    plant: &SpacecraftEuler,
    kp: f64,
    kd: f64,
    steps: u64,
    mut visit: impl FnMut(f64, &[f64; 6], Option<[f64; 3]>),
) {
    let mut x = plant.initial_state;
    for k in 0..steps {
        let u = [
            -kp * x[0] - kd * x[3],
            -kp * x[1] - kd * x[4],
            -kp * x[2] - kd * x[5],
        ];
        visit(k as f64 * plant.dt, &x, Some(crate::clip3(&u, plant.u_max)));
        let total = plant.applied_torque(&u);
        plant.integrate(&mut x, &total);
    }
    visit(steps as f64 * plant.dt, &x, None);
}

/// The run of [`crate::pd_baseline`] in constant memory: `visit` sees every sample, in order,
/// and the settling time and the largest torque come back. The settling band needs the final
/// state before any sample can be judged, so the loop runs twice (it is deterministic, and
/// cheaper to repeat than to hold: 10⁸ steps of states are 5 GB).
pub fn stream(
    plant: &SpacecraftEuler,
    kp: f64,
    kd: f64,
    duration: f64,
    mut visit: impl FnMut(f64, &[f64; 6], Option<[f64; 3]>),
) -> PdSummary {
    let n = steps(plant, duration);
    let (mut first, mut last, mut finite) = (None, [0.0; 6], true);
    walk(plant, kp, kd, n, |_, x, _| {
        first.get_or_insert(*x);
        last = *x;
        finite &= x.iter().all(|v| v.is_finite());
    });
    let first = first.expect("walk visits the initial state");
    let band = 0.02
        * first
            .iter()
            .zip(&last)
            .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    // the first sample after the last one outside the band
    let (mut settled, mut max_abs_torque) = (0.0, 0.0f64);
    let mut k = 0u64;
    walk(plant, kp, kd, n, |t, x, u| {
        if x.iter().zip(&last).any(|(v, f)| (v - f).abs() > band) {
            settled = (k + 1) as f64 * plant.dt;
        }
        if let Some(u) = u {
            max_abs_torque = u.iter().fold(max_abs_torque, |m, v| m.max(v.abs()));
        }
        visit(t, x, u);
        k += 1;
    });
    PdSummary {
        settled_at: finite.then_some(settled),
        max_abs_torque,
    }
}

/// What [`stream`] measures.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PdSummary {
    /// as [`PdResult::settled_at`]
    pub settled_at: Option<f64>,
    pub max_abs_torque: f64,
}
