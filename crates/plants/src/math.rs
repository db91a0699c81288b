//! Small fixed-size linear algebra on stack arrays: 3-vectors, 3×3 matrices and scalar-first
//! Hamilton quaternions. No allocation, everything `#[inline]`: these sit on the `step` hot path.
//!
//! Quaternion convention (used by every plant in this crate): `q = [q0, q1, q2, q3]`, scalar
//! first, Hamilton product, and `q` maps body vectors to inertial ones, `v_N = q ⊗ [0, v_B] ⊗ q*`,
//! which is what the kinematics `q̇ = ½ q ⊗ [0, ω]` (eq. A.3 / 4.12, ω in the body frame) implies.

/// 3-vector.
pub type V3 = [f64; 3];
/// 3×3 matrix, row-major (`m[row][col]`).
pub type M3 = [[f64; 3]; 3];
/// Quaternion, scalar first.
pub type Quat = [f64; 4];

#[inline(always)]
pub fn dot(a: &V3, b: &V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[inline(always)]
pub fn cross(a: &V3, b: &V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

#[inline(always)]
pub fn mat_vec(m: &M3, v: &V3) -> V3 {
    [dot(&m[0], v), dot(&m[1], v), dot(&m[2], v)]
}

#[inline(always)]
pub fn det3(m: &M3) -> f64 {
    m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
        - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
}

/// Inverse by the adjugate. The caller guarantees `m` is invertible (validated inertia).
#[inline]
pub fn inv3(m: &M3) -> M3 {
    let c00 = m[1][1] * m[2][2] - m[1][2] * m[2][1];
    let c01 = m[1][2] * m[2][0] - m[1][0] * m[2][2];
    let c02 = m[1][0] * m[2][1] - m[1][1] * m[2][0];
    let det = m[0][0] * c00 + m[0][1] * c01 + m[0][2] * c02;
    let r = 1.0 / det;
    [
        [
            c00 * r,
            (m[0][2] * m[2][1] - m[0][1] * m[2][2]) * r,
            (m[0][1] * m[1][2] - m[0][2] * m[1][1]) * r,
        ],
        [
            c01 * r,
            (m[0][0] * m[2][2] - m[0][2] * m[2][0]) * r,
            (m[0][2] * m[1][0] - m[0][0] * m[1][2]) * r,
        ],
        [
            c02 * r,
            (m[0][1] * m[2][0] - m[0][0] * m[2][1]) * r,
            (m[0][0] * m[1][1] - m[0][1] * m[1][0]) * r,
        ],
    ]
}

/// Rigid-body Euler equation solved for ω̇: `J ω̇ = M − ω × Jω` (eq. 2.20 / A.4 / 4.13).
#[inline(always)]
pub fn omega_dot(j: &M3, j_inv: &M3, w: &V3, torque: &V3) -> V3 {
    let h = mat_vec(j, w);
    let g = cross(w, &h);
    mat_vec(
        j_inv,
        &[torque[0] - g[0], torque[1] - g[1], torque[2] - g[2]],
    )
}

/// Hamilton product `p ⊗ r`, scalar first.
#[inline(always)]
pub fn quat_mul(p: &Quat, r: &Quat) -> Quat {
    [
        p[0] * r[0] - p[1] * r[1] - p[2] * r[2] - p[3] * r[3],
        p[0] * r[1] + p[1] * r[0] + p[2] * r[3] - p[3] * r[2],
        p[0] * r[2] - p[1] * r[3] + p[2] * r[0] + p[3] * r[1],
        p[0] * r[3] + p[1] * r[2] - p[2] * r[1] + p[3] * r[0],
    ]
}

#[inline(always)]
pub fn quat_norm(q: &Quat) -> f64 {
    (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt()
}

/// `q / ‖q‖`; returns `q` unchanged when its norm is zero or not finite.
#[inline(always)]
pub fn quat_normalised(q: &Quat) -> Quat {
    let n = quat_norm(q);
    if n > 0.0 && n.is_finite() {
        let r = 1.0 / n;
        [q[0] * r, q[1] * r, q[2] * r, q[3] * r]
    } else {
        *q
    }
}

/// Rotation by `angle` (rad) about `axis` (normalised here; must be nonzero).
pub fn quat_from_axis_angle(axis: &V3, angle: f64) -> Quat {
    let n = dot(axis, axis).sqrt();
    let (s, c) = (0.5 * angle).sin_cos();
    [c, s * axis[0] / n, s * axis[1] / n, s * axis[2] / n]
}

/// 3-2-1 (yaw ψ about 3, then pitch θ about 2, then roll φ about 1) Euler angles to the
/// quaternion `q = q_yaw(ψ) ⊗ q_pitch(θ) ⊗ q_roll(φ)`, scalar first. Argument order follows the
/// state order of `spacecraft-euler`: (∂1, ∂2, ∂3) = (φ roll, θ pitch, ψ yaw).
pub fn quat_from_euler_321(roll: f64, pitch: f64, yaw: f64) -> Quat {
    let qz = quat_from_axis_angle(&[0.0, 0.0, 1.0], yaw);
    let qy = quat_from_axis_angle(&[0.0, 1.0, 0.0], pitch);
    let qx = quat_from_axis_angle(&[1.0, 0.0, 0.0], roll);
    quat_mul(&quat_mul(&qz, &qy), &qx)
}

/// Attitude error angle 2·acos(|q0|) in [0, π] of a unit quaternion.
#[inline]
pub fn quat_error_angle(q: &Quat) -> f64 {
    2.0 * q[0].abs().min(1.0).acos()
}
