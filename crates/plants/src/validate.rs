//! [`Plant::validate`]: every field checked before a run starts, each error naming the field by
//! its dotted path (`plant.dt`) and saying in one line what to change.

use crate::math::{det3, M3};
use crate::{Cartpole, Plant, PlantError, SpacecraftEuler, SpacecraftQuat};

type R = Result<(), PlantError>;

fn err(field: &str, message: String) -> PlantError {
    PlantError {
        field: format!("plant.{field}"),
        message,
    }
}

fn finite(field: &str, v: f64) -> R {
    if v.is_finite() {
        Ok(())
    } else {
        Err(err(field, format!("must be a finite number (got {v})")))
    }
}

/// finite and > 0; `what` completes "must be a positive …".
fn positive(field: &str, v: f64, what: &str) -> R {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(err(field, format!("must be a positive {what} (got {v})")))
    }
}

fn non_negative(field: &str, v: f64, what: &str) -> R {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(err(field, format!("must be a finite {what} ≥ 0 (got {v})")))
    }
}

fn all_finite(field: &str, v: &[f64]) -> R {
    match v.iter().position(|x| !x.is_finite()) {
        None => Ok(()),
        Some(i) => Err(err(
            field,
            format!(
                "every entry must be a finite number (got {} at [{i}])",
                v[i]
            ),
        )),
    }
}

fn max_steps(v: usize) -> R {
    if v > 0 {
        Ok(())
    } else {
        Err(err("max_steps", "must be at least 1 step (got 0)".into()))
    }
}

/// finite, symmetric, positive definite (Sylvester's criterion on the leading minors).
fn inertia(j: &M3) -> R {
    for (r, row) in j.iter().enumerate() {
        for (c, v) in row.iter().enumerate() {
            if !v.is_finite() {
                return Err(err(
                    "inertia",
                    format!("every entry must be a finite number in kg·m² (got {v} at [{r}][{c}])"),
                ));
            }
        }
    }
    let scale = j.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
    for (r, c) in [(0, 1), (0, 2), (1, 2)] {
        if (j[r][c] - j[c][r]).abs() > 1e-12 * scale {
            return Err(err(
                "inertia",
                format!(
                    "must be symmetric: [{r}][{c}] = {} but [{c}][{r}] = {}; enter the same \
                     product of inertia in both places",
                    j[r][c], j[c][r]
                ),
            ));
        }
    }
    let m1 = j[0][0];
    let m2 = j[0][0] * j[1][1] - j[0][1] * j[1][0];
    let m3 = det3(j);
    for (k, m) in [(1, m1), (2, m2), (3, m3)] {
        if m.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
            return Err(err(
                "inertia",
                format!(
                    "must be positive definite (leading {k}×{k} minor = {m} ≤ 0); use positive \
                     principal moments larger than the products of inertia"
                ),
            ));
        }
    }
    Ok(())
}

fn integrator_dt(dt: f64) -> R {
    positive("dt", dt, "number of seconds")
}

/// dt against the plant's fastest time scale `t` (named by `what`): a step longer than it is
/// one the integrator cannot resolve (RK4's error grows as (dt/t)⁵ and it is unstable past
/// dt/t ≈ 2.8), so the run would learn from numerical noise. Checked after the fields `t` is
/// made of.
fn resolved_dt(dt: f64, t: f64, what: &str) -> R {
    if dt <= t {
        return Ok(());
    }
    // 1e300 in words, not three hundred digits
    let given = if dt < 1e6 {
        format!("{dt}")
    } else {
        format!("{dt:e}")
    };
    Err(err(
        "dt",
        format!(
            "{given} s is longer than the plant's fastest time scale, {t:.4} s ({what}), so the \
             integrator cannot resolve a step; use at most {t:.4} s"
        ),
    ))
}

/// The spacecraft's fastest time scales: a rate-limit spin turning a radian, 1/ω_max, and
/// the full torque turning the axis of least inertia a radian from rest, √(J_min/u_max) (the
/// smallest diagonal moment, which bounds the least principal one from above).
fn spacecraft_time_scale(j: &M3, u_max: f64, rate_limit: Option<f64>) -> (f64, &'static str) {
    let jmin = j[0][0].min(j[1][1]).min(j[2][2]);
    let torque = (jmin / u_max).sqrt();
    match rate_limit {
        Some(w) if 1.0 / w < torque => (1.0 / w, "1/rate_limit, a radian at the rate limit"),
        _ => (torque, "√(J_min/u_max), a radian under full torque"),
    }
}

fn cartpole(c: &Cartpole) -> R {
    integrator_dt(c.dt)?;
    positive("force", c.force, "force in N")?;
    positive("cart_mass", c.cart_mass, "mass in kg")?;
    positive("pole_mass", c.pole_mass, "mass in kg")?;
    positive(
        "half_length",
        c.half_length,
        "length in m (half the pole length)",
    )?;
    finite("gravity", c.gravity)?;
    non_negative("mu_cart", c.mu_cart, "friction coefficient")?;
    non_negative("mu_pole", c.mu_pole, "friction coefficient")?;
    positive("psi_max", c.psi_max, "angle in rad")?;
    positive("h_max", c.h_max, "distance in m")?;
    // the pole's fall, √(l/|g|), and the full force moving the cart across the track from
    // rest, √(2·h_max·(M + m)/F)
    let fall = (c.half_length / c.gravity.abs()).sqrt();
    let track = (2.0 * c.h_max * (c.cart_mass + c.pole_mass) / c.force).sqrt();
    if fall < track {
        resolved_dt(c.dt, fall, "√(half_length/|gravity|), the pole's fall")?;
    } else {
        resolved_dt(
            c.dt,
            track,
            "√(2·h_max·(M+m)/force), the cart crossing the track",
        )?;
    }
    max_steps(c.max_steps)?;
    for (i, w) in c.cost_weights.iter().enumerate() {
        if !(w.is_finite() && *w >= 0.0) {
            return Err(err(
                "cost_weights",
                format!("every weight must be a finite number ≥ 0 (got {w} at [{i}])"),
            ));
        }
    }
    if c.cost_weights[0] <= 0.0 || c.cost_weights[2] <= 0.0 {
        return Err(err(
            "cost_weights",
            format!(
                "w_ψ ([0], got {}) and w_h ([2], got {}) must be > 0: they set the scale of the \
                 normalised evaluation cost",
                c.cost_weights[0], c.cost_weights[2]
            ),
        ));
    }
    non_negative("failure_penalty", c.failure_penalty, "cost")?;
    all_finite("initial_state", &c.initial_state)?;
    if c.failed(&c.initial_state) {
        return Err(err(
            "initial_state",
            format!(
                "starts outside the failure limits (|ψ| ≤ psi_max = {}, |h| ≤ h_max = {}); \
                 choose a state inside them",
                c.psi_max, c.h_max
            ),
        ));
    }
    Ok(())
}

fn spacecraft_euler(s: &SpacecraftEuler) -> R {
    integrator_dt(s.dt)?;
    inertia(&s.inertia)?;
    positive("u_max", s.u_max, "torque in N·m")?;
    positive("cost_p", s.cost_p, "weight")?;
    positive("angle_limit", s.angle_limit, "angle in rad")?;
    if s.angle_limit >= std::f64::consts::FRAC_PI_2 {
        return Err(err(
            "angle_limit",
            format!(
                "must be below π/2 = 1.5708 rad, where the 3-2-1 kinematics (eq. 2.19) are \
                 singular (got {})",
                s.angle_limit
            ),
        ));
    }
    positive("rate_limit", s.rate_limit, "angular rate in rad/s")?;
    let (t, what) = spacecraft_time_scale(&s.inertia, s.u_max, Some(s.rate_limit));
    resolved_dt(s.dt, t, what)?;
    max_steps(s.max_steps)?;
    non_negative("failure_penalty", s.failure_penalty, "cost")?;
    all_finite("disturbance", &s.disturbance)?;
    all_finite("initial_state", &s.initial_state)?;
    if s.failed(&s.initial_state) {
        return Err(err(
            "initial_state",
            format!(
                "starts outside the failure limits (|angle| ≤ {}, |ω_i| ≤ {}); choose a state \
                 inside them",
                s.angle_limit, s.rate_limit
            ),
        ));
    }
    Ok(())
}

fn spacecraft_quat(s: &SpacecraftQuat) -> R {
    integrator_dt(s.dt)?;
    inertia(&s.inertia)?;
    positive("u_max", s.u_max, "torque in N·m")?;
    positive("k_att", s.k_att, "weight")?;
    non_negative("k_rate", s.k_rate, "weight")?;
    non_negative("k_torque", s.k_torque, "weight")?;
    if let Some(v) = s.attitude_limit {
        positive(
            "attitude_limit",
            v,
            "angle in rad (or leave it out for no limit)",
        )?;
    }
    if let Some(v) = s.rate_limit {
        positive(
            "rate_limit",
            v,
            "angular rate in rad/s (or leave it out for no limit)",
        )?;
        if s.k_rate <= 0.0 {
            return Err(err(
                "k_rate",
                "must be > 0 when rate_limit is set: it sets the scale of the normalised \
                 evaluation cost"
                    .into(),
            ));
        }
    }
    let (t, what) = spacecraft_time_scale(&s.inertia, s.u_max, s.rate_limit);
    resolved_dt(s.dt, t, what)?;
    non_negative("failure_penalty", s.failure_penalty, "cost")?;
    max_steps(s.max_steps)?;
    all_finite("initial_quaternion", &s.initial_quaternion)?;
    let n2: f64 = s.initial_quaternion.iter().map(|v| v * v).sum();
    if !(n2 > 0.0 && n2.is_finite()) {
        return Err(err(
            "initial_quaternion",
            format!(
                "must have a nonzero norm (got {:?}); give any nonzero [q0, q1, q2, q3], it is \
                 normalised",
                s.initial_quaternion
            ),
        ));
    }
    all_finite("initial_rate", &s.initial_rate)?;
    let x = crate::quat_initial_state(s);
    if s.failed(&x) {
        return Err(err(
            "initial_quaternion",
            "the initial state is already outside the failure limits (attitude_limit / \
             rate_limit); choose one inside them"
                .into(),
        ));
    }
    Ok(())
}

impl Plant {
    /// See the declaration in the crate root.
    pub(crate) fn validate_impl(&self) -> R {
        match self {
            Plant::CartpoleDiscrete(c) | Plant::CartpoleContinuous(c) => cartpole(c),
            Plant::SpacecraftEuler(s) => spacecraft_euler(s),
            Plant::SpacecraftQuat(s) => spacecraft_quat(s),
        }
    }
}
