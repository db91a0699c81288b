//! RK4 at the fixture's step against high-order adaptive scipy trajectories
//! (`tests/fixtures/scipy/*.csv`): every row within 1e-6 absolute.

use plants::{Cartpole, CartpoleCost, Integrator, SpacecraftQuat};

struct Fixture {
    header: String,
    rows: Vec<Vec<f64>>,
}

fn load(name: &str) -> Fixture {
    let path = format!(
        "{}/../../tests/fixtures/scipy/{name}",
        env!("CARGO_MANIFEST_DIR")
    );
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let mut header = String::new();
    let mut rows = Vec::new();
    for line in text.lines() {
        let line = line.trim();
        if line.is_empty() {
            continue;
        }
        if let Some(h) = line.strip_prefix('#') {
            header.push_str(h);
            continue;
        }
        if line.starts_with('t') {
            continue; // column names
        }
        rows.push(
            line.split(',')
                .map(|v| v.trim().parse::<f64>().unwrap())
                .collect(),
        );
    }
    assert!(rows.len() > 10, "{name}: too few rows");
    Fixture { header, rows }
}

fn fixture_dt(f: &Fixture) -> f64 {
    let dt = f.rows[1][0] - f.rows[0][0];
    for w in f.rows.windows(2) {
        assert!(
            (w[1][0] - w[0][0] - dt).abs() < 1e-12,
            "uneven fixture step"
        );
    }
    dt
}

fn cartpole_fixture_plant(dt: f64) -> Cartpole {
    Cartpole {
        dt,
        integrator: Integrator::Rk4,
        force: 10.0,
        cart_mass: 1.0,
        pole_mass: 0.1,
        half_length: 0.5,
        gravity: 9.8,
        mu_cart: 0.0005,
        mu_pole: 0.000002,
        psi_max: 12f64.to_radians(),
        h_max: 2.4,
        max_steps: 1,
        cost: CartpoleCost::FailureOnly,
        cost_weights: [1.0; 5],
        failure_penalty: 0.0,
        initial_state: [0.0; 4],
    }
}

/// Per-row max |Δ| over the four components, RK4 with `sub` substeps per fixture step.
fn cartpole_errors(f: &Fixture, sub: usize) -> Vec<f64> {
    let plant = cartpole_fixture_plant(fixture_dt(f) / sub as f64);
    let mut x: [f64; 4] = f.rows[0][1..5].try_into().unwrap();
    let mut errs = vec![0.0];
    for row in f.rows.iter().skip(1) {
        for _ in 0..sub {
            plant.step_force(&mut x, 1.0);
        }
        errs.push(
            (0..4)
                .map(|i| (x[i] - row[i + 1]).abs())
                .fold(0.0, f64::max),
        );
    }
    errs
}

/// The fixture runs 2 s under +1 N: the pole falls through 12° at t ≈ 0.66 s and swings round
/// at |ψ̇| up to 7.6 rad/s. Classic RK4 at the fixture's 0.02 s step is within 1e-6 while the
/// state is inside the plant's failure limits (|ψ| ≤ 12°, all the plant ever integrates),
/// but its truncation error reaches ≈ 5e-6 later in the fall. So: ≤ 1e-6 inside the limits at
/// the fixture step, ≤ 1e-6 everywhere at half the step, and the error ratio between the two
/// steps ≈ 2⁴ (fourth order — the model agrees with scipy, the residual is RK4's own).
#[test]
fn cartpole_constant_force_matches_scipy() {
    let f = load("cartpole_const_force.csv");
    for needle in [
        "g=+9.8",
        "m_c=1.0",
        "m=0.1",
        "l=0.5",
        "mu_c=0.0005",
        "mu_p=0.000002",
        "f=+1.0",
    ] {
        assert!(
            f.header.contains(needle),
            "header lacks {needle}: {}",
            f.header
        );
    }
    let psi_max = 12f64.to_radians();
    let e1 = cartpole_errors(&f, 1);
    let e2 = cartpole_errors(&f, 2);
    let mut inside = 0;
    for (k, row) in f.rows.iter().enumerate() {
        if row[1].abs() <= psi_max && row[3].abs() <= 2.4 {
            inside += 1;
            assert!(
                e1[k] <= 1e-6,
                "row {k} (t = {}, inside the limits): |Δ| = {:.3e} at the fixture step",
                row[0],
                e1[k]
            );
        }
        assert!(
            e2[k] <= 1e-6,
            "row {k} (t = {}): |Δ| = {:.3e} at half the fixture step",
            row[0],
            e2[k]
        );
    }
    assert!(inside >= 30, "only {inside} rows inside the limits");
    let m1 = e1.iter().cloned().fold(0.0, f64::max);
    let m2 = e2.iter().cloned().fold(0.0, f64::max);
    let ratio = m1 / m2;
    assert!(
        (12.0..=20.0).contains(&ratio),
        "error ratio dt : dt/2 = {ratio:.2}, expected ≈ 16 for RK4 (max {m1:.3e} vs {m2:.3e})"
    );
    let m_inside = e1[..inside].iter().cloned().fold(0.0, f64::max);
    println!(
        "cartpole_const_force: max |Δ| inside limits {m_inside:.3e} ({inside} rows), whole run \
         {m1:.3e} at dt, {m2:.3e} at dt/2 (ratio {ratio:.1})"
    );
}

fn ch4_plant(dt: f64) -> SpacecraftQuat {
    SpacecraftQuat {
        dt,
        integrator: Integrator::Rk4,
        inertia: [[1.0, 0.02, 0.02], [0.02, 0.8, 0.03], [0.02, 0.03, 0.9]],
        u_max: 1e9,
        k_att: 1.0,
        k_rate: 1.0,
        k_torque: 1.0,
        attitude_limit: None,
        rate_limit: None,
        failure_penalty: 0.0,
        max_steps: 1,
        initial_quaternion: [1.0, 0.0, 0.0, 0.0],
        initial_rate: [0.0; 3],
    }
}

/// Returns the max abs error over all rows and components.
fn run_quat(name: &str, torque: [f64; 3], renormalise: bool) -> f64 {
    let f = load(name);
    assert!(
        f.header
            .contains("inertia=[[1.0,0.02,0.02],[0.02,0.8,0.03],[0.02,0.03,0.9]]"),
        "{name}: unexpected inertia in header {}",
        f.header
    );
    for t in torque {
        assert!(
            f.header.contains(&format!("np.float64({t:?})")),
            "{name}: header torque is not {torque:?}: {}",
            f.header
        );
    }
    let plant = ch4_plant(fixture_dt(&f));
    let mut x: [f64; 7] = f.rows[0][1..8].try_into().unwrap();
    let mut max_err = 0.0f64;
    for (k, row) in f.rows.iter().enumerate().skip(1) {
        plant.integrate(&mut x, &torque, renormalise);
        for i in 0..7 {
            let e = (x[i] - row[i + 1]).abs();
            max_err = max_err.max(e);
            assert!(
                e <= 1e-6,
                "{name} (renormalise = {renormalise}) row {k} (t = {}) component {i}: rk4 {} vs \
                 scipy {} (|Δ| = {e:.3e})",
                row[0],
                x[i],
                row[i + 1]
            );
        }
    }
    max_err
}

#[test]
fn spacecraft_ch4_constant_torque_matches_scipy() {
    let name = "spacecraft_ch4_const_torque.csv";
    let with = run_quat(name, [0.05, -0.02, 0.01], true);
    let without = run_quat(name, [0.05, -0.02, 0.01], false);
    println!("{name}: max |Δ| renormalised {with:.3e}, not renormalised {without:.3e}");
}

#[test]
fn spacecraft_ch4_torque_free_matches_scipy() {
    let name = "spacecraft_ch4_torque_free.csv";
    let with = run_quat(name, [0.0, 0.0, 0.0], true);
    let without = run_quat(name, [0.0, 0.0, 0.0], false);
    println!("{name}: max |Δ| renormalised {with:.3e}, not renormalised {without:.3e}");
}
