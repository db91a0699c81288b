//! Closed-loop linearisation (issue 13, part 2) against the analytic result: at the target the
//! spacecraft is the double integrator ∂̇ = ω (or q̇ᵥ = ω/2), J ω̇ = u, and the plant's RK4 step
//! with the torque held over the step is x' = Φx + Γu with Φ = Σ_{k≤4} (A dt)ᵏ/k! and
//! Γ = dt·Σ_{k≤3} (A dt)ᵏ/(k+1)! · B. Under u = −Kx the closed loop is Φ − ΓK exactly.

use eval::stability::linearise;
use plants::Plant;

fn mat(n: usize, f: impl Fn(usize, usize) -> f64) -> Vec<f64> {
    (0..n * n).map(|k| f(k / n, k % n)).collect()
}

fn mul(a: &[f64], b: &[f64], n: usize) -> Vec<f64> {
    mat(n, |i, j| (0..n).map(|k| a[i * n + k] * b[k * n + j]).sum())
}

/// Φ − ΓK for the 6-state double integrator with kinematic factor `c` (1: Euler angles,
/// 1/2: quaternion vector part), inertia diag(`i`), PD gains kp, kd and step dt.
fn analytic(c: f64, i: [f64; 3], kp: f64, kd: f64, dt: f64) -> Vec<f64> {
    let n = 6;
    let a = mat(n, |r, s| if r < 3 && s == r + 3 { c } else { 0.0 });
    let ad = a.iter().map(|v| v * dt).collect::<Vec<_>>();
    let id = mat(n, |r, s| f64::from(u8::from(r == s)));
    let (a2, a3) = (mul(&ad, &ad, n), mul(&mul(&ad, &ad, n), &ad, n));
    let a4 = mul(&a3, &ad, n);
    let phi: Vec<f64> = (0..n * n)
        .map(|k| id[k] + ad[k] + a2[k] / 2.0 + a3[k] / 6.0 + a4[k] / 24.0)
        .collect();
    let psi: Vec<f64> = (0..n * n)
        .map(|k| dt * (id[k] + ad[k] / 2.0 + a2[k] / 6.0 + a3[k] / 24.0))
        .collect();
    // B: torque j enters ω_j / i_j; K: u_j = −kp x_j − kd x_{j+3}
    let bk = mat(n, |r, s| {
        if r >= 3 {
            let j = r - 3;
            -(if s == j {
                kp
            } else if s == j + 3 {
                kd
            } else {
                0.0
            }) / i[j]
        } else {
            0.0
        }
    });
    let gk = mul(&psi, &bk, n);
    (0..n * n).map(|k| phi[k] + gk[k]).collect()
}

fn close(got: &[f64], want: &[f64], tol: f64) {
    for (k, (g, w)) in got.iter().zip(want).enumerate() {
        assert!((g - w).abs() <= tol, "J[{}][{}]: {g} vs {w}", k / 6, k % 6);
    }
}

#[test]
fn the_pd_loop_on_the_euler_plant_is_the_double_integrators_rk4_map() {
    let Some(Plant::SpacecraftEuler(mut p)) = Plant::preset("pd-baseline") else {
        panic!()
    };
    p.inertia = [[1.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 3.0]];
    // the analytic case is the undisturbed one: a constant torque moves the state within the
    // step, and the Euler kinematics then couple the axes at second order (1.7·10⁻⁷ here)
    p.disturbance = [0.0; 3];
    let dt = p.dt;
    let plant = Plant::SpacecraftEuler(p);
    let (kp, kd) = (1.0, 10.0);
    let pd = |x: &[f64]| {
        (0..3)
            .map(|j| -kp * x[j] - kd * x[j + 3])
            .collect::<Vec<f64>>()
    };
    let l = linearise(&plant, &pd, None).unwrap();
    close(
        &l.jacobian,
        &analytic(1.0, [1.0, 2.0, 3.0], kp, kd, dt),
        1e-8,
    );
    // each axis is a 2×2 block [[1 − kp·g, dt − kd·g …]]: its eigenvalues from trace and det
    let want = |i: usize| {
        let a = analytic(1.0, [1.0, 2.0, 3.0], kp, kd, dt);
        let (p, q, r, s) = (
            a[i * 6 + i],
            a[i * 6 + i + 3],
            a[(i + 3) * 6 + i],
            a[(i + 3) * 6 + i + 3],
        );
        let (tr, det) = (p + s, p * s - q * r);
        let disc = tr * tr / 4.0 - det;
        if disc >= 0.0 {
            vec![[tr / 2.0 + disc.sqrt(), 0.0], [tr / 2.0 - disc.sqrt(), 0.0]]
        } else {
            vec![[tr / 2.0, (-disc).sqrt()], [tr / 2.0, -(-disc).sqrt()]]
        }
    };
    let mut all: Vec<[f64; 2]> = (0..3).flat_map(want).collect();
    let m = |z: &[f64; 2]| z[0].hypot(z[1]);
    all.sort_by(|p, q| m(q).total_cmp(&m(p)));
    assert_eq!(l.eigenvalues.len(), 6);
    for (g, w) in l.eigenvalues.iter().zip(&all) {
        assert!((m(g) - m(w)).abs() < 1e-8, "{g:?} vs {w:?}");
    }
    assert!((l.spectral_radius - m(&all[0])).abs() < 1e-8);
    // Kd = 10 on unit-order inertias is overdamped: the slowest mode is real and decays
    assert!(
        l.spectral_radius < 1.0 && l.slowest_damping > 0.999,
        "{l:?}"
    );
}

#[test]
fn the_quaternion_plant_is_linearised_in_its_error_coordinates() {
    let Some(Plant::SpacecraftQuat(mut p)) = Plant::preset("spacecraft-quat-ch4") else {
        panic!()
    };
    p.inertia = [[1.0, 0.0, 0.0], [0.0, 0.8, 0.0], [0.0, 0.0, 0.9]];
    let dt = p.dt;
    let plant = Plant::SpacecraftQuat(p);
    let (kp, kd) = (0.3, 0.8);
    // u = −kp qᵥ − kd ω of the 7-state (q₀, qᵥ, ω)
    let pd = |x: &[f64]| {
        (0..3)
            .map(|j| -kp * x[j + 1] - kd * x[j + 4])
            .collect::<Vec<f64>>()
    };
    let l = linearise(&plant, &pd, None).unwrap();
    assert_eq!(l.coordinates, ["q1", "q2", "q3", "w1", "w2", "w3"]);
    close(
        &l.jacobian,
        &analytic(0.5, [1.0, 0.8, 0.9], kp, kd, dt),
        1e-8,
    );
    // an exact gain gives the same J
    let gain = |_: &[f64]| {
        let mut g = vec![0.0; 3 * 7];
        for j in 0..3 {
            g[j * 7 + j + 1] = -kp;
            g[j * 7 + j + 4] = -kd;
        }
        g
    };
    let exact = linearise(&plant, &pd, Some(&gain)).unwrap();
    close(&exact.jacobian, &l.jacobian, 1e-8);
}

#[test]
fn a_bang_bang_cartpole_has_no_linearisation() {
    let plant = Plant::preset("cartpole-discrete").unwrap();
    let e = linearise(&plant, &|_| vec![0.0], None).err().unwrap();
    assert!(e.0.contains("bang-bang"), "{}", e.0);
}
