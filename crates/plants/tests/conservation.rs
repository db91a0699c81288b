//! Torque-free rigid body: inertial angular momentum R·Jω and kinetic energy ½ωᵀJω are
//! constants of motion; ‖q‖ = 1. Checked for both attitude forms over 10 s at dt = 0.01 from a
//! tumbling (non-principal-axis) rate. Rotation matrices are written out here from textbook
//! formulas, independently of the crate.

use plants::Plant;

type M3 = [[f64; 3]; 3];

fn mv(m: &M3, v: &[f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|r| m[r][0] * v[0] + m[r][1] * v[1] + m[r][2] * v[2])
}

fn mm(a: &M3, b: &M3) -> M3 {
    let mut c = [[0.0; 3]; 3];
    for (i, row) in c.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    c
}

fn transpose(a: &M3) -> M3 {
    [0, 1, 2].map(|i| [a[0][i], a[1][i], a[2][i]])
}

fn norm(v: &[f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// Body → inertial rotation of the unit quaternion (scalar first, v_N = q v_B q*).
fn r_of_q(q: &[f64]) -> M3 {
    let (a, b, c, d) = (q[0], q[1], q[2], q[3]);
    [
        [
            1.0 - 2.0 * (c * c + d * d),
            2.0 * (b * c - a * d),
            2.0 * (b * d + a * c),
        ],
        [
            2.0 * (b * c + a * d),
            1.0 - 2.0 * (b * b + d * d),
            2.0 * (c * d - a * b),
        ],
        [
            2.0 * (b * d - a * c),
            2.0 * (c * d + a * b),
            1.0 - 2.0 * (b * b + c * c),
        ],
    ]
}

/// Body → inertial rotation of 3-2-1 Euler angles: C_BN = R1(φ)R2(θ)R3(ψ), return C_BNᵀ.
fn r_of_euler(phi: f64, theta: f64, psi: f64) -> M3 {
    let (s1, c1) = phi.sin_cos();
    let (s2, c2) = theta.sin_cos();
    let (s3, c3) = psi.sin_cos();
    let r1 = [[1.0, 0.0, 0.0], [0.0, c1, s1], [0.0, -s1, c1]];
    let r2 = [[c2, 0.0, -s2], [0.0, 1.0, 0.0], [s2, 0.0, c2]];
    let r3 = [[c3, s3, 0.0], [-s3, c3, 0.0], [0.0, 0.0, 1.0]];
    transpose(&mm(&mm(&r1, &r2), &r3))
}

fn momentum_energy(r: &M3, j: &M3, w: &[f64; 3]) -> ([f64; 3], f64) {
    let jw = mv(j, w);
    let e = 0.5 * (w[0] * jw[0] + w[1] * jw[1] + w[2] * jw[2]);
    (mv(r, &jw), e)
}

fn check(label: &str, h0: [f64; 3], e0: f64, h: [f64; 3], e: f64, worst: &mut (f64, f64)) {
    let dh = norm(&[h[0] - h0[0], h[1] - h0[1], h[2] - h0[2]]) / norm(&h0);
    let de = (e - e0).abs() / e0;
    worst.0 = worst.0.max(dh);
    worst.1 = worst.1.max(de);
    assert!(dh <= 1e-9, "{label}: angular momentum drift {dh:.3e}");
    assert!(de <= 1e-9, "{label}: energy drift {de:.3e}");
}

#[test]
fn quaternion_form_conserves_momentum_energy_and_norm() {
    for (name, w0) in [
        ("spacecraft-quat-ch4", [0.6, -0.4, 0.3]),
        ("spacecraft-quat-ch3", [0.3, 0.5, -0.4]),
    ] {
        let Some(Plant::SpacecraftQuat(mut s)) = Plant::preset(name) else {
            panic!("{name}")
        };
        s.dt = 0.01;
        s.initial_rate = w0;
        s.attitude_limit = None;
        s.rate_limit = None;
        let j = s.inertia;
        let plant = Plant::SpacecraftQuat(s);
        let mut x = plant.initial_state();
        let w = |x: &[f64]| [x[4], x[5], x[6]];
        let (h0, e0) = momentum_energy(&r_of_q(&x), &j, &w(&x));
        let mut worst = (0.0, 0.0);
        let mut max_angle = 0.0f64;
        for _ in 0..1000 {
            let out = plant.step(&mut x, &[0.0; 3]);
            assert!(!out.failed);
            let qn = (x[..4].iter().map(|v| v * v).sum::<f64>()).sqrt();
            assert!((qn - 1.0).abs() <= 1e-12, "{name}: ‖q‖ = {qn}");
            let (h, e) = momentum_energy(&r_of_q(&x), &j, &w(&x));
            check(name, h0, e0, h, e, &mut worst);
            max_angle = max_angle.max(2.0 * x[0].abs().min(1.0).acos());
        }
        // it really tumbled: the body rotated far and ω changed direction in the body
        assert!(max_angle > 2.0, "{name}: only rotated {max_angle} rad");
        println!(
            "{name}: max rel drift |ΔH| {:.2e}, ΔE {:.2e}",
            worst.0, worst.1
        );
    }
}

#[test]
fn euler_form_conserves_momentum_and_energy() {
    for (name, j) in [
        (
            "ch.2 inertia",
            [[1.0, 0.1, 0.1], [0.1, 0.1, 0.1], [0.1, 0.1, 0.9]],
        ),
        (
            "ch.4 inertia",
            [[1.0, 0.02, 0.02], [0.02, 0.8, 0.03], [0.02, 0.03, 0.9]],
        ),
    ] {
        let Some(Plant::SpacecraftEuler(mut s)) = Plant::preset("spacecraft-euler") else {
            panic!()
        };
        s.dt = 0.01;
        s.inertia = j;
        s.angle_limit = 1.5;
        s.initial_state = [0.1, -0.2, 0.3, 0.05, 0.08, -0.06];
        let plant = Plant::SpacecraftEuler(s);
        let mut x = plant.initial_state();
        let w = |x: &[f64]| [x[3], x[4], x[5]];
        let (h0, e0) = momentum_energy(&r_of_euler(x[0], x[1], x[2]), &j, &w(&x));
        let mut worst = (0.0, 0.0);
        for _ in 0..1000 {
            plant.step(&mut x, &[0.0; 3]);
            assert!(
                x[1].abs() < 1.3,
                "{name}: pitch near the singularity, pick another ω0"
            );
            let (h, e) = momentum_energy(&r_of_euler(x[0], x[1], x[2]), &j, &w(&x));
            check(name, h0, e0, h, e, &mut worst);
        }
        println!(
            "euler form, {name}: max rel drift |ΔH| {:.2e}, ΔE {:.2e}",
            worst.0, worst.1
        );
    }
}

/// Both attitude forms describe the same motion: integrate the Euler-angle plant and the
/// quaternion plant from the same attitude and rate and compare the rotations they reach.
#[test]
fn euler_and_quaternion_forms_agree() {
    let j = [[1.0, 0.02, 0.02], [0.02, 0.8, 0.03], [0.02, 0.03, 0.9]];
    let (phi, theta, psi) = (0.2, -0.1, 0.3);
    let w0 = [0.1, -0.15, 0.2];
    let torque = [0.02, 0.01, -0.03];
    let Some(Plant::SpacecraftEuler(mut e)) = Plant::preset("spacecraft-euler") else {
        panic!()
    };
    e.dt = 0.01;
    e.inertia = j;
    e.initial_state = [phi, theta, psi, w0[0], w0[1], w0[2]];
    let Some(Plant::SpacecraftQuat(mut q)) = Plant::preset("spacecraft-quat-ch4") else {
        panic!()
    };
    q.dt = 0.01;
    q.inertia = j;
    // q = q_yaw ⊗ q_pitch ⊗ q_roll, closed form
    let (c1, s1) = ((phi / 2.0f64).cos(), (phi / 2.0f64).sin());
    let (c2, s2) = ((theta / 2.0f64).cos(), (theta / 2.0f64).sin());
    let (c3, s3) = ((psi / 2.0f64).cos(), (psi / 2.0f64).sin());
    q.initial_quaternion = [
        c1 * c2 * c3 + s1 * s2 * s3,
        s1 * c2 * c3 - c1 * s2 * s3,
        c1 * s2 * c3 + s1 * c2 * s3,
        c1 * c2 * s3 - s1 * s2 * c3,
    ];
    q.initial_rate = w0;
    let (pe, pq) = (Plant::SpacecraftEuler(e), Plant::SpacecraftQuat(q));
    let (mut xe, mut xq) = (pe.initial_state(), pq.initial_state());
    let r0e = r_of_euler(xe[0], xe[1], xe[2]);
    let r0q = r_of_q(&xq);
    for r in 0..3 {
        for c in 0..3 {
            assert!(
                (r0e[r][c] - r0q[r][c]).abs() < 1e-14,
                "initial attitudes differ"
            );
        }
    }
    for _ in 0..500 {
        pe.step(&mut xe, &torque);
        pq.step(&mut xq, &torque);
    }
    let re = r_of_euler(xe[0], xe[1], xe[2]);
    let rq = r_of_q(&xq);
    for r in 0..3 {
        for c in 0..3 {
            assert!(
                (re[r][c] - rq[r][c]).abs() < 1e-9,
                "rotations differ at [{r}][{c}]"
            );
        }
        assert!((xe[3 + r] - xq[4 + r]).abs() < 1e-10, "rates differ");
    }
    assert!((xe[3] - w0[0]).abs() > 0.01, "torque had no effect");
}
