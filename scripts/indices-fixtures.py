"""Oracle values for the landscape indices (eq. 2.10–2.13) from numpy and scipy
(tests/fixtures/oracles/indices.json), computed without any of rlscape's code.

Run once, in any virtualenv with numpy and scipy (not a dependency of rlscape):

    python scripts/indices-fixtures.py tests/fixtures/oracles/indices.json

Each case is a loss grid over (alpha, beta) with the reference at (0, 0), in two units: the
plane's own and grid-relative (each axis over its half-width, areas as fractions of the grid,
the sharpness radius 5 % of the half-width), as rlscape reports both. For each:
- the IQR of ΔL = L − L* over the finite cells: np.percentile (linear), 75 − 25;
- sharpness (eq. 2.11): the largest L̃ = ΔL/IQR on 360 points of the ε-ellipse, by scipy's
  RegularGridInterpolator (linear; a point outside the grid, or in a cell with a non-finite
  corner, makes it undefined);
- basin areas (eq. 2.12): the cells with L̃ ≤ ρ, in total and the 4-connected component of the
  reference by scipy.ndimage.label, with whether that component touches the grid's edge; the
  component only when the reference node is a local minimum of its 3×3 neighbourhood;
- the quadratic fit (eq. 2.13): np.linalg.lstsq of L̃ ≈ c + g·x + ½xᵀHx over the finite
  nodes within `fit_cells` grid cells of the reference node, H's eigenvalues by eigvalsh and
  log κ = ln(λmax/λmin) when both are positive.
"""

import json
import math
import sys

import numpy as np
from scipy import ndimage
from scipy.interpolate import RegularGridInterpolator

RHO, FIT_CELLS = 0.25, 3.0


def indices(alpha, beta, loss, l_star, eps, cell_area):
    alpha, beta = np.asarray(alpha), np.asarray(beta)
    dl = loss - l_star
    finite = np.isfinite(dl)
    out = {"iqr": None, "sharpness": None, "basin_area_total": None, "basin_area_component": None,
           "basin_closed": None, "reference_is_local_min": False, "log_kappa": None,
           "hessian_eigenvalues": []}
    ic, jc = int(np.argmin(np.abs(alpha))), int(np.argmin(np.abs(beta)))
    na, nb = len(alpha), len(beta)
    centre = loss[ic, jc]
    if np.isfinite(centre):
        out["reference_is_local_min"] = bool(all(
            not np.isfinite(loss[i, j]) or centre <= loss[i, j]
            for i in range(max(ic - 1, 0), min(ic + 2, na))
            for j in range(max(jc - 1, 0), min(jc + 2, nb))))
    if finite.sum() < 2:
        return out
    q25, q75 = np.percentile(dl[finite], [25, 75])
    iqr = float(q75 - q25)
    out["iqr"] = iqr
    if not iqr > 0:
        return out
    lt = dl / iqr
    # eq. 2.11
    interp = RegularGridInterpolator((alpha, beta), np.where(np.isfinite(lt), lt, np.nan),
                                     method="linear", bounds_error=False, fill_value=np.nan)
    th = np.radians(np.arange(360))
    ring = interp(np.stack([eps[0] * np.cos(th), eps[1] * np.sin(th)], axis=1))
    if np.all(np.isfinite(ring)):
        out["sharpness"] = float(ring.max())
    # eq. 2.12
    low = np.isfinite(lt) & (lt <= RHO)
    out["basin_area_total"] = float(low.sum() * cell_area)
    if out["reference_is_local_min"] and low[ic, jc]:
        labels, _ = ndimage.label(low, structure=[[0, 1, 0], [1, 1, 1], [0, 1, 0]])
        comp = labels == labels[ic, jc]
        out["basin_area_component"] = float(comp.sum() * cell_area)
        edge = comp[0, :].any() or comp[-1, :].any() or comp[:, 0].any() or comp[:, -1].any()
        out["basin_closed"] = bool(not edge)
    # eq. 2.13
    rows, rhs = [], []
    for i in range(na):
        for j in range(nb):
            if (i - ic) ** 2 + (j - jc) ** 2 > FIT_CELLS ** 2 or not np.isfinite(lt[i, j]):
                continue
            a, b = alpha[i] - alpha[ic], beta[j] - beta[jc]
            rows.append([1.0, a, b, 0.5 * a * a, a * b, 0.5 * b * b])
            rhs.append(lt[i, j])
    if len(rows) >= 6:
        c = np.linalg.lstsq(np.array(rows), np.array(rhs), rcond=None)[0]
        vals = np.linalg.eigvalsh(np.array([[c[3], c[4]], [c[4], c[5]]]))[::-1]
        out["hessian_eigenvalues"] = [float(v) for v in vals]
        if vals[1] > 0:
            out["log_kappa"] = float(math.log(vals[0] / vals[1]))
    return out


def grid(na, nb, ha=1.0, hb=1.0):
    return np.linspace(-ha, ha, na), np.linspace(-hb, hb, nb)


def case(name, alpha, beta, f, eps=0.1, l_star=None, edit=None):
    A, B = np.meshgrid(alpha, beta, indexing="ij")
    loss = f(A, B)
    if edit is not None:
        edit(loss)
    ic, jc = int(np.argmin(np.abs(alpha))), int(np.argmin(np.abs(beta)))
    l_star = float(loss[ic, jc]) if l_star is None else l_star
    da, db = alpha[1] - alpha[0], beta[1] - beta[0]
    ha, hb = np.abs(alpha).max(), np.abs(beta).max()
    ra, rb = alpha / ha, beta / hb
    enc = lambda v: [[None if not np.isfinite(x) else float(x) for x in row] for row in v]
    return {
        "name": name,
        "alpha": [float(x) for x in alpha],
        "beta": [float(x) for x in beta],
        "loss": enc(loss),
        # the non-finite cells: +inf, -inf or nan, by position (JSON has no such numbers)
        "nonfinite": [[int(i), int(j), str(loss[i, j])] for i, j in zip(*np.where(~np.isfinite(loss)))],
        "l_star": l_star,
        "rho": RHO,
        "fit_cells": FIT_CELLS,
        "plane": {"eps": [eps, eps], "cell_area": float(da * db),
                  "expected": indices(alpha, beta, loss, l_star, (eps, eps), da * db)},
        "relative": {"alpha": [float(x) for x in ra], "beta": [float(x) for x in rb],
                     "eps": [0.05, 0.05], "cell_area": 1.0 / (len(alpha) * len(beta)),
                     "expected": indices(ra, rb, loss, l_star, (0.05, 0.05), 1.0 / (len(alpha) * len(beta)))},
    }


def main(path):
    rng = np.random.default_rng(20261217)
    cases = []
    a, b = grid(101, 101)
    cases.append(case("bowl-101", a, b, lambda A, B: 0.5 * (8 * A * A + 2 * B * B)))
    a, b = grid(41, 41)
    # the reference's basin and a second, deeper one that does not touch it
    cases.append(case("two-basins", a, b, lambda A, B: np.minimum(
        A * A + B * B, (A - 0.65) ** 2 + (B - 0.65) ** 2 - 0.02)))
    # a valley along alpha: the reference's component runs to the grid's edge
    cases.append(case("open-basin", a, b, lambda A, B: 3 * B * B + 0.01 * A * A))
    # the sharpness circle is larger than the grid
    cases.append(case("circle-leaves-the-grid", a, b, lambda A, B: A * A + B * B, eps=1.2))

    def holes(loss):
        loss[0, 0] = np.nan
        loss[5, 30] = np.inf
        # within the fit radius of the reference node (20, 20), outside the cells the ε = 0.07
        # ellipse crosses
        loss[23, 20] = np.nan
        loss[40, 7] = -np.inf

    cases.append(case("non-finite-cells", a, b, lambda A, B: np.cosh(2 * A) + 0.5 * B * B, eps=0.07,
                      edit=holes))

    def ring_hole(loss):
        loss[22, 20] = np.nan  # next to the ε circle's points: sharpness undefined

    cases.append(case("nan-on-the-circle", a, b, lambda A, B: A * A + B * B, eps=0.1, edit=ring_hole))
    # an even grid (no node at 0), unequal spans and sizes
    a, b = grid(20, 15, 1.0, 0.5)
    cases.append(case("even-grid", a, b, lambda A, B: 2 * A * A + 0.3 * A * B + 5 * B * B + 0.2 * A,
                      l_star=0.0))
    a, b = grid(31, 31)
    cases.append(case("saddle", a, b, lambda A, B: A * A - 0.5 * B * B))
    # a rough landscape: a tilted, anisotropic bowl with noise
    noise = rng.normal(0, 0.05, (61, 61))
    a, b = grid(61, 61, 2.0, 1.0)
    cases.append(case("rough", a, b, lambda A, B: 0.4 * A * A + 0.9 * A * B + 3 * B * B + noise))
    cases.append(case("flat", a, b, lambda A, B: 0 * A + 1.0))
    with open(path, "w") as f:
        json.dump({"generator": "scripts/indices-fixtures.py", "numpy": np.__version__,
                   "scipy": __import__("scipy").__version__, "cases": cases}, f)


if __name__ == "__main__":
    main(sys.argv[1])
