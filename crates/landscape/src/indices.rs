//! Landscape indices (eq. 2.10–2.13): sharpness, basin area, local anisotropy.
//!
//! ΔL = L − L* with L* the loss at the reference point; L̃ = ΔL / IQR(ΔL over the grid). The
//! same code computes them in plane units (the thesis's) and in grid-relative units, where each
//! axis is divided by the grid's half-width and areas are fractions of the grid, so indices of
//! different runs compare.

use crate::linalg::{solve, symmetric_eigen};
use serde::{Deserialize, Serialize};

/// Parameters of the indices.
#[derive(Clone, Copy, Debug)]
pub struct IndexParams {
    /// Sharp_ε radius, plane units (grid-relative: 5 % of the half-width)
    pub epsilon: f64,
    /// A_ρ threshold on L̃
    pub rho: f64,
    /// quadratic-fit radius, grid cells
    pub fit_cells: f64,
}

impl Default for IndexParams {
    fn default() -> Self {
        IndexParams {
            epsilon: 0.1,
            rho: 0.25,
            fit_cells: 3.0,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Indices {
    /// eq. 2.11; null when L̃ is undefined (IQR 0) or the circle leaves the grid
    pub sharpness: Option<f64>,
    pub epsilon: f64,
    /// eq. 2.12, every grid cell with L̃ ≤ ρ
    pub basin_area_total: Option<f64>,
    /// the 4-connected component of {L̃ ≤ ρ} holding the reference; null: "no basin"
    /// (the reference is not a local minimum of the grid)
    pub basin_area_component: Option<f64>,
    /// the component does not touch the grid's edge
    pub basin_closed: Option<bool>,
    pub reference_is_local_min: bool,
    pub rho: f64,
    /// eq. 2.13, ln(λmax/λmin) of the fitted Hessian; null unless both eigenvalues are > 0
    pub log_kappa: Option<f64>,
    /// eigenvalues of the fitted Hessian of L̃, descending (signs tell a saddle)
    pub hessian_eigenvalues: Vec<f64>,
    /// fit radius in grid cells
    pub fit_radius: f64,
    /// IQR of ΔL over the grid, the normaliser of L̃
    pub iqr: f64,
}

/// A grid of losses with its axes (in the units the indices are wanted in).
pub struct GridView<'a> {
    pub alpha: &'a [f64],
    pub beta: &'a [f64],
    /// row-major [i][j] over alpha × beta
    pub loss: &'a [f64],
    /// area of one grid point's cell in these units
    pub cell_area: f64,
}

/// q-quantile with linear interpolation (numpy's default) of sorted `v`.
fn quantile(v: &[f64], q: f64) -> f64 {
    let pos = q * (v.len() - 1) as f64;
    let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
    v[lo] + (v[hi] - v[lo]) * (pos - lo as f64)
}

fn nearest(axis: &[f64], v: f64) -> usize {
    (0..axis.len())
        .min_by(|&a, &b| (axis[a] - v).abs().total_cmp(&(axis[b] - v).abs()))
        .unwrap_or(0)
}

/// Bilinear interpolation of `f` at (a, b); None outside the grid or next to a non-finite value.
fn bilinear(g: &GridView, f: &[f64], a: f64, b: f64) -> Option<f64> {
    let (na, nb) = (g.alpha.len(), g.beta.len());
    let cell = |axis: &[f64], v: f64| -> Option<(usize, f64)> {
        if v < axis[0] || v > axis[axis.len() - 1] || axis.len() < 2 {
            return None;
        }
        let i = axis.partition_point(|&x| x <= v).clamp(1, axis.len() - 1) - 1;
        Some((i, (v - axis[i]) / (axis[i + 1] - axis[i])))
    };
    let (i, s) = cell(g.alpha, a)?;
    let (j, t) = cell(g.beta, b)?;
    let at = |i: usize, j: usize| f[i.min(na - 1) * nb + j.min(nb - 1)];
    let c = [at(i, j), at(i + 1, j), at(i, j + 1), at(i + 1, j + 1)];
    if c.iter().any(|v| !v.is_finite()) {
        return None;
    }
    Some(c[0] * (1.0 - s) * (1.0 - t) + c[1] * s * (1.0 - t) + c[2] * (1.0 - s) * t + c[3] * s * t)
}

/// All indices of `g` around the reference point (α, β) = (0, 0) whose loss is `l_star`.
/// `eps` is the sharpness radius along each axis (a circle in these units when equal).
pub fn compute(g: &GridView, l_star: f64, eps: (f64, f64), p: &IndexParams) -> Indices {
    let (na, nb) = (g.alpha.len(), g.beta.len());
    let dl: Vec<f64> = g.loss.iter().map(|l| l - l_star).collect();
    let mut finite: Vec<f64> = dl.iter().copied().filter(|v| v.is_finite()).collect();
    finite.sort_by(f64::total_cmp);
    let iqr = if finite.len() >= 2 {
        quantile(&finite, 0.75) - quantile(&finite, 0.25)
    } else {
        f64::NAN
    };
    let (ic, jc) = (nearest(g.alpha, 0.0), nearest(g.beta, 0.0));
    let at = |f: &[f64], i: usize, j: usize| f[i * nb + j];
    let centre = at(g.loss, ic, jc);
    let reference_is_local_min = centre.is_finite()
        && (-1i64..=1).all(|di| {
            (-1i64..=1).all(|dj| {
                let (i, j) = (ic as i64 + di, jc as i64 + dj);
                if i < 0 || j < 0 || i >= na as i64 || j >= nb as i64 {
                    return true;
                }
                let v = at(g.loss, i as usize, j as usize);
                !v.is_finite() || centre <= v
            })
        });
    let mut out = Indices {
        sharpness: None,
        epsilon: eps.0,
        basin_area_total: None,
        basin_area_component: None,
        basin_closed: None,
        reference_is_local_min,
        rho: p.rho,
        log_kappa: None,
        hessian_eigenvalues: vec![],
        fit_radius: p.fit_cells,
        iqr,
    };
    if !(iqr.is_finite() && iqr > 0.0) {
        return out;
    }
    let lt: Vec<f64> = dl.iter().map(|v| v / iqr).collect(); // L̃

    // eq. 2.11: max of L̃ on the circle of radius ε, 360 directions, bilinear interpolation
    let circle: Option<Vec<f64>> = (0..360)
        .map(|k| {
            let th = (k as f64).to_radians();
            bilinear(g, &lt, eps.0 * th.cos(), eps.1 * th.sin())
        })
        .collect();
    out.sharpness = circle.map(|c| c.into_iter().fold(f64::NEG_INFINITY, f64::max));

    // eq. 2.12: the low set {L̃ ≤ ρ}, in total and the component of the reference
    let low: Vec<bool> = lt.iter().map(|v| v.is_finite() && *v <= p.rho).collect();
    out.basin_area_total = Some(low.iter().filter(|b| **b).count() as f64 * g.cell_area);
    if reference_is_local_min && low[ic * nb + jc] {
        let mut seen = vec![false; na * nb];
        let mut stack = vec![(ic, jc)];
        seen[ic * nb + jc] = true;
        let (mut count, mut closed) = (0usize, true);
        while let Some((i, j)) = stack.pop() {
            count += 1;
            if i == 0 || j == 0 || i == na - 1 || j == nb - 1 {
                closed = false;
            }
            let nbrs = [
                (i.wrapping_sub(1), j),
                (i + 1, j),
                (i, j.wrapping_sub(1)),
                (i, j + 1),
            ];
            for (a, b) in nbrs {
                if a < na && b < nb && !seen[a * nb + b] && low[a * nb + b] {
                    seen[a * nb + b] = true;
                    stack.push((a, b));
                }
            }
        }
        out.basin_area_component = Some(count as f64 * g.cell_area);
        out.basin_closed = Some(closed);
    }

    // eq. 2.13: least-squares quadratic L̃ ≈ c + gᵀx + ½xᵀHx within fit_cells of the reference
    let mut ata = [0.0; 36];
    let mut atb = [0.0; 6];
    let r2 = p.fit_cells * p.fit_cells;
    let mut used = 0;
    for i in 0..na {
        for j in 0..nb {
            let (di, dj) = (i as f64 - ic as f64, j as f64 - jc as f64);
            let v = at(&lt, i, j);
            if di * di + dj * dj > r2 || !v.is_finite() {
                continue;
            }
            let (a, b) = (g.alpha[i] - g.alpha[ic], g.beta[j] - g.beta[jc]);
            let phi = [1.0, a, b, 0.5 * a * a, a * b, 0.5 * b * b];
            for r in 0..6 {
                for c in 0..6 {
                    ata[r * 6 + c] += phi[r] * phi[c];
                }
                atb[r] += phi[r] * v;
            }
            used += 1;
        }
    }
    if used >= 6 {
        if let Some(c) = solve(&ata, &atb, 6) {
            let (vals, _) = symmetric_eigen(&[c[3], c[4], c[4], c[5]], 2);
            if vals[1] > 0.0 {
                out.log_kappa = Some((vals[0] / vals[1]).ln());
            }
            out.hessian_eigenvalues = vals;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::axis;

    fn bowl(alpha: &[f64], beta: &[f64], ha: f64, hb: f64) -> Vec<f64> {
        alpha
            .iter()
            .flat_map(|&a| beta.iter().map(move |&b| 0.5 * (ha * a * a + hb * b * b)))
            .collect()
    }

    #[test]
    fn quadratic_bowl_gives_its_analytic_indices() {
        let (alpha, beta) = (axis(1.0, 101), axis(1.0, 101));
        let (ha, hb) = (8.0, 2.0);
        let loss = bowl(&alpha, &beta, ha, hb);
        let g = GridView {
            alpha: &alpha,
            beta: &beta,
            loss: &loss,
            cell_area: 0.02 * 0.02,
        };
        let ix = compute(&g, 0.0, (0.1, 0.1), &IndexParams::default());
        // the IQR of this grid's ΔL by numpy (np.percentile, linear), from the oracle's fixture
        // (scripts/indices-fixtures.py, case bowl-101), not from the code under test
        let oracle: serde_json::Value =
            serde_json::from_str(include_str!("../../../tests/fixtures/oracles/indices.json"))
                .unwrap();
        let iqr = oracle["cases"][0]["plane"]["expected"]["iqr"]
            .as_f64()
            .unwrap();
        assert_eq!(oracle["cases"][0]["name"], "bowl-101");
        assert!((ix.iqr - iqr).abs() < 1e-12, "{} vs numpy's {iqr}", ix.iqr);
        // L̃ = L / IQR, so the fitted Hessian is diag(ha, hb)/IQR exactly (the fit is exact on a
        // quadratic) and log κ = ln(ha/hb) whatever the IQR.
        assert!(
            (ix.log_kappa.unwrap() - (4.0f64).ln()).abs() < 1e-9,
            "{ix:?}"
        );
        assert!((ix.hessian_eigenvalues[0] - ha / iqr).abs() < 1e-9);
        // sharpness: max on the circle is along α, at a grid node here: ½·ha·ε²/IQR
        let expect = 0.5 * ha * 0.01 / iqr;
        assert!(
            (ix.sharpness.unwrap() - expect).abs() / expect < 0.01,
            "{} vs {expect}",
            ix.sharpness.unwrap()
        );
        assert!(ix.reference_is_local_min);
        assert_eq!(ix.basin_closed, Some(true));
        // basin: ellipse ½(ha a² + hb b²) ≤ ρ·IQR has area 2πρ·IQR/√(ha·hb)
        let area = 2.0 * std::f64::consts::PI * 0.25 * iqr / (ha * hb).sqrt();
        let got = ix.basin_area_component.unwrap();
        assert!((got - area).abs() / area < 0.05, "{got} vs {area}");
        assert_eq!(ix.basin_area_total, ix.basin_area_component);
    }

    #[test]
    fn a_slope_has_no_basin_and_a_saddle_no_condition_number() {
        let (alpha, beta) = (axis(1.0, 21), axis(1.0, 21));
        let slope: Vec<f64> = alpha
            .iter()
            .flat_map(|&a| beta.iter().map(move |&b| a + 0.3 * b))
            .collect();
        let g = GridView {
            alpha: &alpha,
            beta: &beta,
            loss: &slope,
            cell_area: 0.01,
        };
        let ix = compute(&g, 0.0, (0.1, 0.1), &IndexParams::default());
        assert!(!ix.reference_is_local_min);
        assert_eq!(ix.basin_area_component, None);
        let saddle: Vec<f64> = alpha
            .iter()
            .flat_map(|&a| beta.iter().map(move |&b| a * a - b * b))
            .collect();
        let g = GridView {
            alpha: &alpha,
            beta: &beta,
            loss: &saddle,
            cell_area: 0.01,
        };
        let ix = compute(&g, 0.0, (0.1, 0.1), &IndexParams::default());
        assert_eq!(ix.log_kappa, None);
        assert!(ix.hessian_eigenvalues[0] > 0.0 && ix.hessian_eigenvalues[1] < 0.0);
    }
}
