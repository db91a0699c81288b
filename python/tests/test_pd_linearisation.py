"""The PD baseline's closed loop linearised at the target (`rlscape simulate`'s summary, issue
13 part 2) against numpy: eq. 2.19–2.20 written here from the thesis (3-2-1 Euler angles,
J ω̇ = M − ω × Jω, the torque clipped and the constant disturbance added, held over an RK4
step), differentiated by central differences, its eigenvalues by numpy's LAPACK."""

import json
import subprocess

import numpy as np

from test_runs import rlscape_bin


def deriv(x, m, J, Jinv):
    p1, p2 = x[0], x[1]
    w = x[3:]
    s1, c1, s2, c2 = np.sin(p1), np.cos(p1), np.sin(p2), np.cos(p2)
    E = np.array([[c2, s1 * s2, c1 * s2], [0, c1 * c2, -s1 * c2], [0, s1, c1]]) / c2  # eq. 2.19
    return np.concatenate([E @ w, Jinv @ (m - np.cross(w, J @ w))])  # eq. 2.20


def step(x, u, p):
    J = np.array(p["inertia"])
    Jinv = np.linalg.inv(J)
    m = np.clip(u, -p["u_max"], p["u_max"]) + np.array(p["disturbance"])
    h = p["dt"]
    k1 = deriv(x, m, J, Jinv)
    k2 = deriv(x + h / 2 * k1, m, J, Jinv)
    k3 = deriv(x + h / 2 * k2, m, J, Jinv)
    k4 = deriv(x + h * k3, m, J, Jinv)
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def test_pd_closed_loop_eigenvalues_against_numpy(tmp_path):
    out = tmp_path / "pd"
    subprocess.run([rlscape_bin(), "simulate", "--preset", "pd-baseline", "--out", str(out),
                    "--duration", "1"], check=True, capture_output=True)
    s = json.loads((out / "summary.json").read_text())
    p, cl = s["plant"], s["closed_loop"]
    assert p["integrator"] == "rk4"
    kp, kd = s["kp"], s["kd"]
    F = lambda x: step(x, -kp * x[:3] - kd * x[3:], p)
    h = 1e-6
    Jnp = np.column_stack([(F(h * e) - F(-h * e)) / (2 * h) for e in np.eye(6)])
    ours = np.array(cl["jacobian"]).reshape(6, 6)
    np.testing.assert_allclose(ours, Jnp, atol=1e-8)
    z = np.linalg.eigvals(Jnp)
    mods = np.sort(np.abs(z))[::-1]
    got = np.array([np.hypot(*e) for e in cl["eigenvalues"]])
    np.testing.assert_allclose(got, mods, atol=1e-6)
    assert abs(cl["spectral_radius"] - mods[0]) < 1e-6
    # the PD baseline is locally stabilising, as Fig. 2.5's settling says
    assert cl["spectral_radius"] < 1.0
