//! Presets, `validate` and serde: presets validate, round-trip through TOML and JSON, unknown
//! fields are rejected, and every bad field is named in the error.

#![allow(clippy::needless_range_loop)] // index loops mirror the equations

use plants::{Plant, PlantError};

fn all_presets() -> Vec<(&'static str, Plant)> {
    Plant::preset_names()
        .iter()
        .map(|n| {
            (
                *n,
                Plant::preset(n).unwrap_or_else(|| panic!("preset {n} missing")),
            )
        })
        .collect()
}

#[test]
fn every_preset_exists_and_validates() {
    let names = Plant::preset_names();
    for n in [
        "cartpole-discrete",
        "cartpole-continuous",
        "spacecraft-euler",
        "pd-baseline",
        "spacecraft-quat-ch3",
        "spacecraft-quat-ch4",
        "spacecraft-quat",
    ] {
        assert!(names.contains(&n), "{n} not listed");
    }
    assert!(Plant::preset("no-such-plant").is_none());
    for (n, p) in all_presets() {
        p.validate().unwrap_or_else(|e| panic!("{n}: {e}"));
        assert_eq!(p.initial_state().len(), p.state_dim(), "{n}");
        assert_eq!(p.state_names().len(), p.state_dim(), "{n}");
        assert!(!p.failed(&p.initial_state()), "{n}");
    }
    assert_eq!(
        Plant::preset("spacecraft-quat"),
        Plant::preset("spacecraft-quat-ch4")
    );
}

#[test]
fn presets_carry_the_thesis_settings() {
    let Some(Plant::CartpoleDiscrete(c)) = Plant::preset("cartpole-discrete") else {
        panic!()
    };
    assert_eq!(
        (c.dt, c.force, c.cart_mass, c.pole_mass, c.half_length),
        (0.02, 10.0, 1.0, 0.1, 0.5)
    );
    assert_eq!((c.gravity, c.mu_cart, c.mu_pole), (9.8, 5e-4, 2e-6));
    assert!((c.psi_max - 12.0 * std::f64::consts::PI / 180.0).abs() < 1e-15);
    assert_eq!(
        (c.h_max, c.max_steps, c.failure_penalty),
        (2.4, 10_000, 1.0)
    );
    assert_eq!(c.cost_weights, [5.0, 0.1, 1.0, 0.1, 0.01]);
    let Some(Plant::CartpoleContinuous(c)) = Plant::preset("cartpole-continuous") else {
        panic!()
    };
    assert_eq!(
        (c.mu_cart, c.mu_pole, c.max_steps, c.failure_penalty),
        (0.0, 0.0, 500, 50.0)
    );
    let Some(Plant::SpacecraftEuler(s)) = Plant::preset("spacecraft-euler") else {
        panic!()
    };
    assert_eq!(
        s.inertia,
        [[1.0, 0.1, 0.1], [0.1, 0.1, 0.1], [0.1, 0.1, 0.9]]
    );
    assert_eq!(
        (s.dt, s.u_max, s.cost_p, s.angle_limit, s.rate_limit),
        (0.05, 1.0, 0.01, 1.5, 5.0)
    );
    assert_eq!((s.max_steps as f64) * s.dt, 100.0);
    assert_eq!((s.disturbance, s.initial_state), ([0.0; 3], [0.0; 6]));
    let Some(Plant::SpacecraftQuat(q)) = Plant::preset("spacecraft-quat-ch4") else {
        panic!()
    };
    assert_eq!(
        (q.dt, q.u_max, q.max_steps, q.failure_penalty),
        (0.01, 0.5, 5000, 300.0)
    );
    assert_eq!((q.k_att, q.k_rate, q.k_torque), (20.0, 2.0, 0.1));
    assert_eq!((q.attitude_limit, q.rate_limit), (Some(2.8), Some(8.0)));
    // 20° about [1, −0.5, 0.2]/‖·‖: q0 = cos 10°, q_v ∥ axis with ‖q_v‖ = sin 10°
    let n = (1.0f64 + 0.25 + 0.04).sqrt();
    let (s10, c10) = 10f64.to_radians().sin_cos();
    let want = [c10, s10 / n, -0.5 * s10 / n, 0.2 * s10 / n];
    for i in 0..4 {
        assert!((q.initial_quaternion[i] - want[i]).abs() < 1e-15);
    }
    let Some(Plant::SpacecraftQuat(q)) = Plant::preset("spacecraft-quat-ch3") else {
        panic!()
    };
    assert_eq!(
        q.inertia,
        [[3.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 1.0]]
    );
    assert_eq!((q.dt, q.u_max, q.max_steps), (0.02, 5.0, 500));
    assert_eq!(
        (q.attitude_limit, q.rate_limit, q.initial_rate),
        (None, None, [0.1, 0.2, -0.1])
    );
    // 3-2-1 Euler (0.2, 0.2, 0.2), closed form for q_yaw ⊗ q_pitch ⊗ q_roll
    let (s, c) = 0.1f64.sin_cos();
    let want = [
        c * c * c + s * s * s,
        s * c * c - c * s * s,
        c * s * c + s * c * s,
        c * c * s - s * s * c,
    ];
    for i in 0..4 {
        assert!(
            (q.initial_quaternion[i] - want[i]).abs() < 1e-15,
            "{:?}",
            q.initial_quaternion
        );
    }
}

#[test]
fn dimensions_names_and_bounds() {
    let p = Plant::preset("cartpole-discrete").unwrap();
    assert_eq!(
        (p.kind(), p.state_dim(), p.action_dim(), p.action_bound()),
        ("cartpole-discrete", 4, 1, 1.0)
    );
    assert_eq!(p.state_names(), ["psi", "dpsi", "h", "dh"]);
    let p = Plant::preset("cartpole-continuous").unwrap();
    assert_eq!(
        (p.kind(), p.dt(), p.max_steps()),
        ("cartpole-continuous", 0.02, 500)
    );
    let p = Plant::preset("pd-baseline").unwrap();
    assert_eq!(
        (p.kind(), p.state_dim(), p.action_dim(), p.action_bound()),
        ("spacecraft-euler", 6, 3, 1.0)
    );
    assert_eq!(p.state_names(), ["phi", "theta", "psi", "w1", "w2", "w3"]);
    let p = Plant::preset("spacecraft-quat").unwrap();
    assert_eq!(
        (p.kind(), p.state_dim(), p.action_dim(), p.action_bound()),
        ("spacecraft-quat", 7, 3, 0.5)
    );
    assert_eq!(p.state_names(), ["q0", "q1", "q2", "q3", "w1", "w2", "w3"]);
    assert_eq!((p.dt(), p.max_steps()), (0.01, 5000));
}

#[test]
fn presets_round_trip_through_toml_and_json() {
    for (n, p) in all_presets() {
        let j = serde_json::to_string(&p).unwrap();
        let back: Plant = serde_json::from_str(&j).unwrap_or_else(|e| panic!("{n} json: {e}\n{j}"));
        assert_eq!(back, p, "{n} json");
        let kind_tag = format!("\"kind\":\"{}\"", p.kind());
        assert!(j.contains(&kind_tag), "{n}: {j}");
        let t = toml::to_string(&p).unwrap_or_else(|e| panic!("{n} toml ser: {e}"));
        let back: Plant = toml::from_str(&t).unwrap_or_else(|e| panic!("{n} toml: {e}\n{t}"));
        assert_eq!(back, p, "{n} toml");
    }
}

#[test]
fn unknown_fields_are_rejected() {
    for (n, p) in all_presets() {
        // JSON: an extra key inside the tagged object
        let mut v: serde_json::Value = serde_json::to_value(&p).unwrap();
        v.as_object_mut()
            .unwrap()
            .insert("dtt".into(), serde_json::json!(0.1));
        let e = serde_json::from_value::<Plant>(v).expect_err(&format!("{n}: accepted `dtt`"));
        assert!(e.to_string().contains("dtt"), "{n}: {e}");
        // TOML: the same
        let t = toml::to_string(&p).unwrap();
        let t = format!("dtt = 0.1\n{t}");
        let e = toml::from_str::<Plant>(&t).expect_err(&format!("{n}: toml accepted `dtt`"));
        assert!(e.to_string().contains("dtt"), "{n}: {e}");
    }
    // a misspelt kind is rejected too
    let e = serde_json::from_str::<Plant>(r#"{"kind":"cartpole","dt":0.02}"#).unwrap_err();
    assert!(e.to_string().contains("cartpole"), "{e}");
}

#[test]
fn missing_optional_limits_deserialise_as_none() {
    let Some(Plant::SpacecraftQuat(mut q)) = Plant::preset("spacecraft-quat-ch4") else {
        panic!()
    };
    q.attitude_limit = None;
    let t = toml::to_string(&Plant::SpacecraftQuat(q.clone())).unwrap();
    assert!(!t.contains("attitude_limit"), "{t}");
    let back: Plant = toml::from_str(&t).unwrap();
    assert_eq!(back, Plant::SpacecraftQuat(q));
}

fn expect_err(p: &Plant, field: &str) -> PlantError {
    let e = p.validate().expect_err(&format!("no error for {field}"));
    assert_eq!(e.field, field, "{e}");
    let line = e.to_string();
    assert!(!line.contains('\n'), "{line}");
    assert!(line.starts_with(field), "{line}");
    e
}

fn euler() -> plants::SpacecraftEuler {
    match Plant::preset("spacecraft-euler") {
        Some(Plant::SpacecraftEuler(s)) => s,
        _ => panic!(),
    }
}
fn quat() -> plants::SpacecraftQuat {
    match Plant::preset("spacecraft-quat-ch4") {
        Some(Plant::SpacecraftQuat(s)) => s,
        _ => panic!(),
    }
}
fn cart() -> plants::Cartpole {
    match Plant::preset("cartpole-discrete") {
        Some(Plant::CartpoleDiscrete(c)) => c,
        _ => panic!(),
    }
}

#[test]
fn bad_dt_is_named() {
    for dt in [-0.01, 0.0, f64::NAN, f64::INFINITY] {
        let mut c = cart();
        c.dt = dt;
        let e = expect_err(&Plant::CartpoleDiscrete(c), "plant.dt");
        assert!(e.message.contains("positive number of seconds"), "{e}");
        let mut s = euler();
        s.dt = dt;
        expect_err(&Plant::SpacecraftEuler(s), "plant.dt");
        let mut q = quat();
        q.dt = dt;
        expect_err(&Plant::SpacecraftQuat(q), "plant.dt");
    }
    let mut c = cart();
    c.dt = -0.01;
    assert_eq!(
        Plant::CartpoleContinuous(c)
            .validate()
            .unwrap_err()
            .to_string(),
        "plant.dt: must be a positive number of seconds (got -0.01)"
    );
}

#[test]
fn bad_inertia_is_named() {
    // not positive definite: eigenvalues of [[1, 2], [2, 1]] are 3 and −1
    let bad_pd = [[1.0, 2.0, 0.0], [2.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    // positive diagonal and positive 2×2 minor, but det < 0
    let bad_det = [[1.0, 0.0, 0.9], [0.0, 1.0, 0.9], [0.9, 0.9, 1.0]];
    let asym = [[1.0, 0.1, 0.0], [0.2, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let zero = [[0.0; 3]; 3];
    let mut nan = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    nan[1][2] = f64::NAN;
    for (label, j) in [
        ("pd", bad_pd),
        ("det", bad_det),
        ("asym", asym),
        ("zero", zero),
        ("nan", nan),
    ] {
        let mut s = euler();
        s.inertia = j;
        let e = expect_err(&Plant::SpacecraftEuler(s), "plant.inertia");
        let mut q = quat();
        q.inertia = j;
        expect_err(&Plant::SpacecraftQuat(q), "plant.inertia");
        let want = match label {
            "asym" => "symmetric",
            "nan" => "finite",
            _ => "positive definite",
        };
        assert!(e.message.contains(want), "{label}: {e}");
    }
}

#[test]
fn nan_anywhere_is_named() {
    type CartSet = fn(&mut plants::Cartpole);
    let cart_cases: Vec<(&str, CartSet)> = vec![
        ("plant.force", |c| c.force = f64::NAN),
        ("plant.cart_mass", |c| c.cart_mass = f64::NAN),
        ("plant.pole_mass", |c| c.pole_mass = f64::NAN),
        ("plant.half_length", |c| c.half_length = f64::NAN),
        ("plant.gravity", |c| c.gravity = f64::NAN),
        ("plant.mu_cart", |c| c.mu_cart = f64::NAN),
        ("plant.mu_pole", |c| c.mu_pole = f64::NAN),
        ("plant.psi_max", |c| c.psi_max = f64::NAN),
        ("plant.h_max", |c| c.h_max = f64::NAN),
        ("plant.cost_weights", |c| c.cost_weights[3] = f64::NAN),
        ("plant.failure_penalty", |c| c.failure_penalty = f64::NAN),
        ("plant.initial_state", |c| c.initial_state[1] = f64::NAN),
    ];
    for (field, set) in cart_cases {
        let mut c = cart();
        set(&mut c);
        expect_err(&Plant::CartpoleDiscrete(c), field);
    }
    type EulerSet = fn(&mut plants::SpacecraftEuler);
    let euler_cases: Vec<(&str, EulerSet)> = vec![
        ("plant.u_max", |s| s.u_max = f64::NAN),
        ("plant.cost_p", |s| s.cost_p = f64::NAN),
        ("plant.angle_limit", |s| s.angle_limit = f64::NAN),
        ("plant.rate_limit", |s| s.rate_limit = f64::NAN),
        ("plant.failure_penalty", |s| s.failure_penalty = f64::NAN),
        ("plant.disturbance", |s| s.disturbance[2] = f64::NAN),
        ("plant.initial_state", |s| s.initial_state[4] = f64::NAN),
    ];
    for (field, set) in euler_cases {
        let mut s = euler();
        set(&mut s);
        expect_err(&Plant::SpacecraftEuler(s), field);
    }
    type QuatSet = fn(&mut plants::SpacecraftQuat);
    let quat_cases: Vec<(&str, QuatSet)> = vec![
        ("plant.u_max", |q| q.u_max = f64::NAN),
        ("plant.k_att", |q| q.k_att = f64::NAN),
        ("plant.k_rate", |q| q.k_rate = f64::NAN),
        ("plant.k_torque", |q| q.k_torque = f64::NAN),
        ("plant.attitude_limit", |q| {
            q.attitude_limit = Some(f64::NAN)
        }),
        ("plant.rate_limit", |q| q.rate_limit = Some(f64::NAN)),
        ("plant.failure_penalty", |q| q.failure_penalty = f64::NAN),
        ("plant.initial_quaternion", |q| {
            q.initial_quaternion[0] = f64::NAN
        }),
        ("plant.initial_rate", |q| q.initial_rate[0] = f64::NAN),
    ];
    for (field, set) in quat_cases {
        let mut q = quat();
        set(&mut q);
        expect_err(&Plant::SpacecraftQuat(q), field);
    }
}

#[test]
fn other_bad_values_are_named() {
    let mut c = cart();
    c.cart_mass = 0.0;
    expect_err(&Plant::CartpoleDiscrete(c), "plant.cart_mass");
    let mut c = cart();
    c.half_length = -0.5;
    expect_err(&Plant::CartpoleDiscrete(c), "plant.half_length");
    let mut c = cart();
    c.max_steps = 0;
    expect_err(&Plant::CartpoleDiscrete(c), "plant.max_steps");
    let mut c = cart();
    c.psi_max = 0.0;
    expect_err(&Plant::CartpoleDiscrete(c), "plant.psi_max");
    let mut c = cart();
    c.initial_state = [0.3, 0.0, 0.0, 0.0]; // 17° > 12°
    expect_err(&Plant::CartpoleDiscrete(c), "plant.initial_state");
    let mut s = euler();
    s.u_max = 0.0;
    expect_err(&Plant::SpacecraftEuler(s), "plant.u_max");
    let mut s = euler();
    s.angle_limit = 1.6; // beyond the eq. 2.19 singularity at π/2
    expect_err(&Plant::SpacecraftEuler(s), "plant.angle_limit");
    let mut s = euler();
    s.rate_limit = -1.0;
    expect_err(&Plant::SpacecraftEuler(s), "plant.rate_limit");
    let mut q = quat();
    q.initial_quaternion = [0.0; 4];
    expect_err(&Plant::SpacecraftQuat(q), "plant.initial_quaternion");
    let mut q = quat();
    q.rate_limit = Some(0.0);
    expect_err(&Plant::SpacecraftQuat(q), "plant.rate_limit");
    let mut q = quat();
    q.max_steps = 0;
    expect_err(&Plant::SpacecraftQuat(q), "plant.max_steps");
    // an unnormalised q0 is fine and is normalised at initial_state
    let mut q = quat();
    q.initial_quaternion = [2.0, 0.0, 0.0, 0.0];
    let p = Plant::SpacecraftQuat(q);
    p.validate().unwrap();
    assert_eq!(&p.initial_state()[..4], &[1.0, 0.0, 0.0, 0.0]);
}

#[test]
fn a_dt_the_integrator_cannot_resolve_is_named() {
    // the cart-pole's pole falls in √(l/g) = √(0.5/9.8) = 0.2259 s: up to it a step is
    // accepted, past it refused
    let fall = (0.5f64 / 9.8).sqrt();
    let mut c = cart();
    c.dt = fall;
    assert!(Plant::CartpoleDiscrete(c.clone()).validate().is_ok());
    for dt in [fall * 1.001, 1e300] {
        c.dt = dt;
        let e = expect_err(&Plant::CartpoleDiscrete(c.clone()), "plant.dt");
        assert!(e.message.contains("0.2259 s"), "{e}");
    }
    // chapter 2's spacecraft: 1/rate_limit = 0.2 s is faster than √(0.1/1) = 0.316 s
    let mut s = euler();
    s.dt = 0.2;
    assert!(Plant::SpacecraftEuler(s.clone()).validate().is_ok());
    s.dt = 0.2001;
    let e = expect_err(&Plant::SpacecraftEuler(s), "plant.dt");
    assert!(e.message.contains("rate limit"), "{e}");
    // chapter 3's has no rate limit: the torque's √(J_min/u_max) = √(1/5)
    let Some(Plant::SpacecraftQuat(mut q)) = Plant::preset("spacecraft-quat-ch3") else {
        panic!()
    };
    q.dt = (1.0f64 / 5.0).sqrt() * 0.999;
    assert!(Plant::SpacecraftQuat(q.clone()).validate().is_ok());
    q.dt = (1.0f64 / 5.0).sqrt() * 1.001;
    let e = expect_err(&Plant::SpacecraftQuat(q), "plant.dt");
    assert!(e.message.contains("full torque"), "{e}");
}
