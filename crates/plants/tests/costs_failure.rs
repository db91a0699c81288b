//! Failure tests and stage / normalised costs at hand-computed points.

use plants::{Integrator, Plant};

const DEG: f64 = std::f64::consts::PI / 180.0;

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

#[test]
fn cartpole_failure_limits() {
    for name in ["cartpole-discrete", "cartpole-continuous"] {
        let p = Plant::preset(name).unwrap();
        assert!(!p.failed(&[11.9 * DEG, 0.0, 0.0, 0.0]), "{name}");
        assert!(p.failed(&[12.1 * DEG, 0.0, 0.0, 0.0]), "{name}");
        assert!(p.failed(&[-12.1 * DEG, 0.0, 0.0, 0.0]), "{name}");
        assert!(
            !p.failed(&[0.0, 50.0, 2.39, -50.0]),
            "{name}: rates never fail"
        );
        assert!(p.failed(&[0.0, 0.0, 2.41, 0.0]), "{name}");
        assert!(p.failed(&[0.0, 0.0, -2.41, 0.0]), "{name}");
        assert!(
            p.failed(&[0.0, f64::NAN, 0.0, 0.0]),
            "{name}: NaN state fails"
        );
    }
}

#[test]
fn cartpole_dynamics_at_rest_by_hand() {
    // ψ = 0, at rest, f = +10 N: temp = −f/(m_c + m) = −9.0909;
    // ψ̈ = temp / (l (4/3 − m/(m_c + m))) = −9.0909 / 0.62121 = −14.6341;
    // ḧ = (f − m l ψ̈)/(m_c + m) = (10 + 0.05·14.6341)/1.1 = 9.7561
    let Some(Plant::CartpoleDiscrete(mut c)) = Plant::preset("cartpole-discrete") else {
        panic!()
    };
    let d = c.derivative(&[0.0; 4], 10.0);
    assert!(
        close(d[1], -14.634146, 1e-5) && close(d[3], 9.756098, 1e-5),
        "{d:?}"
    );
    // g = +9.8: a tilted pole falls further (upright unstable); ψ = 0.1, no force, no rates:
    // ψ̈ = 9.8 sin 0.1 / (0.5 (4/3 − 0.1 cos²0.1 / 1.1)) = 0.97837 / 0.62170 = 1.57370
    let d = c.derivative(&[0.1, 0.0, 0.0, 0.0], 0.0);
    assert!(close(d[1], 1.57370, 1e-4), "{d:?}");
    // explicit Euler: one step is x + dt f(x)
    c.integrator = Integrator::Euler;
    let mut x = [0.0; 4];
    c.step_force(&mut x, 10.0);
    assert!(close(x[1], -0.02 * 14.634146, 1e-7) && close(x[3], 0.02 * 9.756098, 1e-7));
    assert_eq!((x[0], x[2]), (0.0, 0.0));
}

#[test]
fn cartpole_discrete_action_sign() {
    let p = Plant::preset("cartpole-discrete").unwrap();
    for (u, dir) in [
        (0.0, 1.0),
        (1e-9, 1.0),
        (0.7, 1.0),
        (-1e-9, -1.0),
        (-3.0, -1.0),
    ] {
        let mut x = p.initial_state();
        let out = p.step(&mut x, &[u]);
        assert!(x[3] * dir > 0.0, "u = {u}: ḣ = {}", x[3]);
        // ±F regardless of |u|: ḣ(dt) ≈ 0.02·9.756
        assert!(close(x[3].abs(), 0.195, 2e-3), "u = {u}: ḣ = {}", x[3]);
        assert_eq!(
            (out.cost, out.failed),
            (0.0, false),
            "FailureOnly costs 0 while balanced"
        );
    }
}

#[test]
fn cartpole_continuous_force_is_clamped() {
    let p = Plant::preset("cartpole-continuous").unwrap();
    let mut a = p.initial_state();
    let mut b = p.initial_state();
    p.step(&mut a, &[1.0]);
    p.step(&mut b, &[5.0]);
    assert_eq!(a, b, "a is clamped to 1");
    let mut c = p.initial_state();
    p.step(&mut c, &[0.5]);
    // from rest at ψ = 0 (μ = 0) the response is linear in f to O(dt²): half the velocity
    assert!(close(c[3], 0.5 * a[3], 1e-6), "{} vs {}", c[3], a[3]);
}

#[test]
fn cartpole_costs_by_hand() {
    // eq. 3.12 at x = [0.05, 0.1, 0.24, 0.2], a = clamp(2) = 1:
    // 5·0.0025 + 0.1·0.01 + 1·(0.24/2.4)² + 0.1·0.04 + 0.01·1 = 0.0375; the discrete cart-pole
    // leaves out the effort term (0.01): 0.0275
    // c_boundary = min(5·(12°)², 1) = 5·0.0438649 = 0.2193245
    for (name, c) in [
        ("cartpole-discrete", 0.0275),
        ("cartpole-continuous", 0.0375),
    ] {
        let p = Plant::preset(name).unwrap();
        let x = [0.05, 0.1, 0.24, 0.2];
        assert!(close(p.eval_cost(&x, &[2.0]), c, 1e-12), "{name}");
        assert!(close(p.cost_boundary(), 0.21932454, 1e-8), "{name}");
        assert!(
            close(p.normalised_cost(&x, &[2.0]), c / 0.21932454, 1e-7),
            "{name}"
        );
        // at the failure boundary the normalised cost is 1
        assert_eq!(p.normalised_cost(&[12.1 * DEG, 0.0, 0.0, 0.0], &[0.0]), 1.0);
        // just inside the angle limit with zero action it is ≈ 1 (the boundary's cost)
        let n = p.normalised_cost(&[11.99 * DEG, 0.0, 0.0, 0.0], &[0.0]);
        assert!(close(n, (11.99f64 / 12.0).powi(2), 1e-9), "{name}: {n}");
    }
}

#[test]
fn cartpole_failure_step_costs() {
    // start beyond 12°: the step fails whatever the action
    let x0 = [0.25, 0.0, 0.0, 0.0];
    let p = Plant::preset("cartpole-discrete").unwrap();
    let mut x = x0.to_vec();
    let out = p.step(&mut x, &[1.0]);
    assert!(out.failed);
    assert_eq!(
        (out.cost, out.normalised_cost),
        (1.0, 1.0),
        "discrete: 0 + penalty 1"
    );

    let p = Plant::preset("cartpole-continuous").unwrap();
    let mut x = x0.to_vec();
    let out = p.step(&mut x, &[0.3]);
    assert!(out.failed);
    let w = [5.0, 0.1, 1.0, 0.1, 0.01];
    let hn = x[2] / 2.4;
    let c =
        w[0] * x[0] * x[0] + w[1] * x[1] * x[1] + w[2] * hn * hn + w[3] * x[3] * x[3] + w[4] * 0.09;
    assert!(
        close(out.cost, c + 50.0, 1e-12),
        "{} vs {}",
        out.cost,
        c + 50.0
    );
    assert_eq!(out.normalised_cost, 1.0);
    // not failed: stage cost only
    let mut x = vec![0.01, 0.0, 0.0, 0.0];
    let out = p.step(&mut x, &[0.3]);
    assert!(!out.failed);
    let hn = x[2] / 2.4;
    let c =
        w[0] * x[0] * x[0] + w[1] * x[1] * x[1] + w[2] * hn * hn + w[3] * x[3] * x[3] + w[4] * 0.09;
    assert!(close(out.cost, c, 1e-15));
    assert!(close(out.normalised_cost, c / 0.21932454, 1e-7));
}

#[test]
fn spacecraft_euler_failure_and_costs() {
    let p = Plant::preset("spacecraft-euler").unwrap();
    assert!(!p.failed(&[1.49, -1.49, 1.49, 4.9, -4.9, 4.9]));
    assert!(p.failed(&[0.0, 1.51, 0.0, 0.0, 0.0, 0.0]));
    assert!(p.failed(&[0.0, 0.0, -1.51, 0.0, 0.0, 0.0]));
    assert!(p.failed(&[0.0, 0.0, 0.0, 0.0, -5.01, 0.0]));
    assert!(
        !p.failed(&[0.0, 0.0, 0.0, 4.0, 4.0, 0.0]),
        "per-axis rate limit, not ‖ω‖"
    );
    // xᵀPx = 0.01·(0.01 + 0.04 + 0.09 + 0.25 + 0 + 1) = 0.0139; boundary 0.01·1.5² = 0.0225
    let x = [0.1, 0.2, -0.3, 0.5, 0.0, -1.0];
    assert!(
        close(p.eval_cost(&x, &[0.3, 0.3, 0.3]), 0.0139, 1e-15),
        "Q = 0: no action cost"
    );
    assert!(close(p.cost_boundary(), 0.0225, 1e-15));
    assert!(close(
        p.normalised_cost(&x, &[0.0; 3]),
        0.0139 / 0.0225,
        1e-12
    ));
    // a step that leaves the limits: penalty 0, normalised 1
    let mut x = vec![1.49, 0.0, 0.0, 1.0, 0.0, 0.0];
    let out = p.step(&mut x, &[0.0; 3]);
    assert!(out.failed && x[0] > 1.5);
    let c: f64 = 0.01 * x.iter().map(|v| v * v).sum::<f64>();
    assert!(close(out.cost, c, 1e-15));
    assert_eq!(out.normalised_cost, 1.0);
    // the torque is clipped to ±1 N·m: u = 5 and u = 1 act the same
    let mut a = vec![0.0; 6];
    let mut b = vec![0.0; 6];
    p.step(&mut a, &[1.0, -1.0, 1.0]);
    p.step(&mut b, &[5.0, -7.0, 1.0]);
    assert_eq!(a, b);
}

#[test]
fn spacecraft_quat_failure_and_costs() {
    let p = Plant::preset("spacecraft-quat-ch4").unwrap();
    // 90° about z, ω = [0.1, 0.2, 0.2], u = [1, −0.7, 0.1] → M = [0.5, −0.5, 0.1]:
    // 20·(1 − 0.5) + 2·0.09 + 0.1·0.51 = 10.231; boundary 20 sin²(1.4) = 19.42222
    let h = std::f64::consts::FRAC_1_SQRT_2;
    let x = [h, 0.0, 0.0, h, 0.1, 0.2, 0.2];
    assert!(close(p.eval_cost(&x, &[1.0, -0.7, 0.1]), 10.231, 1e-12));
    let b = 20.0 * 1.4f64.sin().powi(2);
    assert!(close(p.cost_boundary(), b, 1e-12) && close(b, 19.42222, 1e-5));
    assert!(close(
        p.normalised_cost(&x, &[1.0, -0.7, 0.1]),
        10.231 / b,
        1e-12
    ));
    // error angle 2 acos|q0|: 2.79 rad fine, 2.81 fails, either sign of q
    let q = |ang: f64, s: f64| {
        let (sn, cs) = (ang / 2.0).sin_cos();
        [s * cs, 0.0, s * sn, 0.0, 0.0, 0.0, 0.0]
    };
    assert!(!p.failed(&q(2.79, 1.0)) && !p.failed(&q(2.79, -1.0)));
    assert!(p.failed(&q(2.81, 1.0)) && p.failed(&q(2.81, -1.0)));
    // ‖ω‖ limit 8: (4.7, 4.7, 4.7) has ‖ω‖ = 8.14 though every |ω_i| < 8
    assert!(p.failed(&[1.0, 0.0, 0.0, 0.0, 4.7, 4.7, 4.7]));
    assert!(!p.failed(&[1.0, 0.0, 0.0, 0.0, 4.6, 4.6, 4.6]));
    // failing step: stage + 300, normalised 1
    let mut x = vec![1.0, 0.0, 0.0, 0.0, 8.5, 0.0, 0.0];
    let out = p.step(&mut x, &[0.0; 3]);
    assert!(out.failed);
    let w2 = x[4] * x[4] + x[5] * x[5] + x[6] * x[6];
    let c = 20.0 * (1.0 - x[0] * x[0]) + 2.0 * w2;
    assert!(
        close(out.cost, c + 300.0, 1e-9),
        "{} vs {}",
        out.cost,
        c + 300.0
    );
    assert_eq!(out.normalised_cost, 1.0);
}

#[test]
fn spacecraft_quat_applies_the_clipped_torque() {
    let Some(Plant::SpacecraftQuat(s)) = Plant::preset("spacecraft-quat-ch4") else {
        panic!()
    };
    let j = s.inertia;
    let p = Plant::SpacecraftQuat(s);
    let mut x = vec![1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    let out = p.step(&mut x, &[3.0, -3.0, 0.2]);
    let m = [0.5, -0.5, 0.2];
    // from rest, J ω(dt) ≈ M dt (the gyroscopic term is O(dt²))
    for r in 0..3 {
        let jw = j[r][0] * x[4] + j[r][1] * x[5] + j[r][2] * x[6];
        assert!(
            close(jw / 0.01, m[r], 1e-5),
            "axis {r}: {} vs {}",
            jw / 0.01,
            m[r]
        );
    }
    let w2 = x[4] * x[4] + x[5] * x[5] + x[6] * x[6];
    let c = 20.0 * (1.0 - x[0] * x[0]) + 2.0 * w2 + 0.1 * (0.25 + 0.25 + 0.04);
    assert!(close(out.cost, c, 1e-14) && !out.failed);
}

#[test]
fn spacecraft_quat_ch3_has_no_limits() {
    let p = Plant::preset("spacecraft-quat-ch3").unwrap();
    assert_eq!(p.cost_boundary(), 10.0, "no limits: k_att");
    assert!(!p.failed(&[0.0, 1.0, 0.0, 0.0, 50.0, 50.0, 50.0]));
    assert!(p.failed(&[f64::NAN, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0]));
    // upside down at rest: 1 − q0² = 1 → cost k_att → normalised 1
    assert_eq!(
        p.normalised_cost(&[0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0], &[0.0; 3]),
        1.0
    );
}

#[test]
fn nan_action_fails_the_step() {
    for name in [
        "cartpole-discrete",
        "cartpole-continuous",
        "spacecraft-euler",
        "spacecraft-quat",
    ] {
        let p = Plant::preset(name).unwrap();
        let mut x = p.initial_state();
        let u = vec![f64::NAN; p.action_dim()];
        let out = p.step(&mut x, &u);
        assert!(out.failed, "{name}");
        assert_eq!(out.normalised_cost, 1.0, "{name}");
    }
}

#[test]
fn normalised_cost_stays_in_unit_interval_along_rollouts() {
    for name in Plant::preset_names() {
        let p = Plant::preset(name).unwrap();
        let mut x = p.initial_state();
        for k in 0..p.max_steps().min(3000) {
            // a bounded, deterministic, non-trivial actor output
            let u: Vec<f64> = (0..p.action_dim())
                .map(|i| p.action_bound() * ((k as f64) * 0.05 + i as f64).sin())
                .collect();
            let out = p.step(&mut x, &u);
            assert!(
                (0.0..=1.0).contains(&out.normalised_cost),
                "{name} step {k}: {out:?}"
            );
            assert!(
                out.cost.is_finite() && out.cost >= 0.0,
                "{name} step {k}: {out:?}"
            );
            assert_eq!(out.failed, p.failed(&x), "{name} step {k}");
            if out.failed {
                break;
            }
        }
    }
}

/// The attitude error of a state: the angle of the one rotation that takes the body to the
/// target, whether the state holds Euler angles or a quaternion; and ‖ω‖.
#[test]
fn attitude_error_is_the_rotation_angle_in_either_state() {
    let euler = Plant::preset("spacecraft-euler").unwrap();
    let quat = Plant::preset("spacecraft-quat-ch3").unwrap();
    // a single roll of 0.3 rad, and rates (0.1, -0.2, 0.2): ‖ω‖ = 0.3
    let (a, w) = euler
        .attitude_error(&[0.3, 0.0, 0.0, 0.1, -0.2, 0.2])
        .unwrap();
    assert!(close(a, 0.3, 1e-12) && close(w, 0.3, 1e-12), "{a} {w}");
    // roll and pitch of 0.2 rad each: Rx·Ry has trace cos θ + cos φ + cos φ cos θ = 1 + 2 cos α
    let (a, _) = euler
        .attitude_error(&[0.2, 0.2, 0.0, 0.0, 0.0, 0.0])
        .unwrap();
    let c = 0.2f64.cos();
    assert!(
        close(a, ((2.0 * c + c * c - 1.0) / 2.0).acos(), 1e-12),
        "{a}"
    );
    // a quaternion of 2.5 rad about an oblique axis, and its negative (the same attitude)
    let (h, n) = (1.25f64, 3f64.sqrt());
    let q = [h.cos(), h.sin() / n, h.sin() / n, -h.sin() / n];
    for s in [1.0, -1.0] {
        let (a, w) = quat
            .attitude_error(&[s * q[0], s * q[1], s * q[2], s * q[3], 0.0, 0.0, 2.0])
            .unwrap();
        assert!(close(a, 2.5, 1e-12) && close(w, 2.0, 1e-12), "{a} {w}");
    }
    let cart = Plant::preset("cartpole-discrete").unwrap();
    assert!(cart.attitude_error(&[0.0; 4]).is_none());
}
