//! Fig. 2.5 PD baseline (SPEC §2): Kp = I, Kd = 10·I on `spacecraft-euler` with a 0.01 N·m
//! disturbance per axis from angles (0.1, −0.1, 0.1) rad: settles within 100 s, ‖u‖∞ < 1 N·m,
//! and goes to the closed-loop equilibrium.
//!
//! Equilibrium, by hand: ω = 0 makes eq. 2.19 give ∂̇ = 0 and eq. 2.20 give
//! J ω̇ = u + d = −Kp·∂* + d = 0, so ∂* = +Kp⁻¹·d = (0.01, 0.01, 0.01) rad.

#![allow(clippy::needless_range_loop)] // index loops mirror the equations

use plants::{pd_baseline, Plant};

fn pd_plant() -> plants::SpacecraftEuler {
    match Plant::preset("pd-baseline") {
        Some(Plant::SpacecraftEuler(s)) => s,
        other => panic!("pd-baseline preset: {other:?}"),
    }
}

#[test]
fn pd_baseline_settles_within_100_s_with_bounded_torque() {
    let plant = pd_plant();
    assert_eq!(plant.disturbance, [0.01; 3]);
    assert_eq!(plant.initial_state, [0.1, -0.1, 0.1, 0.0, 0.0, 0.0]);
    let (kp, kd) = (1.0, 10.0);
    // run well past 100 s so that "settled" is judged against the true final value
    let r = pd_baseline(&plant, kp, kd, 300.0);
    let n = (300.0 / plant.dt).round() as usize;
    assert_eq!(r.t.len(), n + 1);
    assert_eq!(r.states.len(), n + 1);
    assert_eq!(r.torques.len(), n);
    assert!((r.t[n] - 300.0).abs() < 1e-9);
    let settled = r.settled_at.expect("PD baseline did not settle");
    assert!(settled < 100.0, "settled at {settled} s");
    assert!(r.max_abs_torque < 1.0, "max |u| = {}", r.max_abs_torque);
    // the largest torque is at t = 0: Kp·|∂(0)| = 0.1 N·m (ω(0) = 0)
    assert!(
        (r.max_abs_torque - 0.1).abs() < 1e-3,
        "max |u| = {}",
        r.max_abs_torque
    );
    let equilibrium = [0.01 / kp; 3];
    let last = r.states.last().unwrap();
    for i in 0..3 {
        assert!(
            (last[i] - equilibrium[i]).abs() < 1e-6,
            "angle {i} ends at {} not {}",
            last[i],
            equilibrium[i]
        );
        assert!(last[3 + i].abs() < 1e-7, "rate {i} ends at {}", last[3 + i]);
    }
    // at 100 s (the thesis's window) every state is within the 2 % band of the equilibrium
    let k100 = (100.0 / plant.dt).round() as usize;
    let band = 0.02 * 0.11; // 0.02 · max_i |x_i(0) − x_i*|
    for i in 0..6 {
        let target = if i < 3 { equilibrium[i] } else { 0.0 };
        let e = (r.states[k100][i] - target).abs();
        assert!(e < band, "state {i} at 100 s is {e} from equilibrium");
    }
    // the torques recorded are the controller's, not including the disturbance
    let x0 = &r.states[0];
    for i in 0..3 {
        assert!((r.torques[0][i] - (-kp * x0[i] - kd * x0[3 + i])).abs() < 1e-15);
    }
    println!(
        "pd baseline: settled at {settled:.2} s, max |u| = {:.4}, final angles {:?}",
        r.max_abs_torque,
        &last[..3]
    );
}

/// With the opposite disturbance the offset flips sign (guards against a sign slip in the
/// disturbance or the controller).
#[test]
fn pd_offset_follows_disturbance_sign_and_gain() {
    let mut plant = pd_plant();
    plant.disturbance = [-0.02, 0.01, 0.03];
    let kp = 2.0;
    let r = pd_baseline(&plant, kp, 10.0, 400.0);
    let last = r.states.last().unwrap();
    for i in 0..3 {
        let want = plant.disturbance[i] / kp;
        assert!(
            (last[i] - want).abs() < 1e-6,
            "angle {i}: {} vs {want}",
            last[i]
        );
    }
}

/// Without control the disturbance spins the body up: the PD result is not trivially at rest.
#[test]
fn pd_zero_gains_do_not_settle_to_the_offset() {
    let plant = pd_plant();
    let r = pd_baseline(&plant, 0.0, 0.0, 20.0);
    let last = r.states.last().unwrap();
    assert!(
        last[3..].iter().any(|w| w.abs() > 0.05),
        "no motion: {last:?}"
    );
    assert_eq!(r.max_abs_torque, 0.0);
}

/// Why the preset's dt is 0.01 s: at spacecraft-euler's 0.05 s the Kd = 10 loop's fast pole
/// (≈ −126 rad/s) lies outside RK4's stability interval and the run blows up.
#[test]
fn pd_at_the_training_step_is_numerically_unstable() {
    let mut plant = pd_plant();
    plant.dt = 0.05;
    let r = pd_baseline(&plant, 1.0, 10.0, 100.0);
    let last = r.states.last().unwrap();
    assert!(
        last[3..].iter().any(|w| w.is_nan() || w.abs() >= 1.0),
        "expected numerical blow-up at dt = 0.05, got {last:?}"
    );
}
