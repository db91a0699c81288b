//! The landscape indices (eq. 2.10–2.13) against numpy and scipy (`scripts/indices-fixtures.py`
//! wrote `tests/fixtures/oracles/indices.json` with `np.percentile`, `RegularGridInterpolator`,
//! `ndimage.label`, `lstsq` and `eigvalsh`, none of rlscape's code): two basins, an open one,
//! a circle that leaves the grid, non-finite cells, an even grid, a saddle, a rough and a flat
//! landscape, each in plane and in grid-relative units. Values to 1e-12 (relative beyond 1),
//! cell counts exactly.

use landscape::indices::{compute, GridView};
use landscape::IndexParams;
use serde_json::Value;

fn fixture() -> Value {
    let p = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../tests/fixtures/oracles/indices.json"
    );
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

/// The grid's losses, row-major over α × β, with the non-finite cells put back.
fn loss(c: &Value) -> Vec<f64> {
    let rows = c["loss"].as_array().unwrap();
    let nb = rows[0].as_array().unwrap().len();
    let mut l: Vec<f64> = rows
        .iter()
        .flat_map(|r| r.as_array().unwrap().iter())
        .map(|x| x.as_f64().unwrap_or(f64::NAN))
        .collect();
    for n in c["nonfinite"].as_array().unwrap() {
        let (i, j) = (
            n[0].as_u64().unwrap() as usize,
            n[1].as_u64().unwrap() as usize,
        );
        l[i * nb + j] = match n[2].as_str().unwrap() {
            "inf" => f64::INFINITY,
            "-inf" => f64::NEG_INFINITY,
            _ => f64::NAN,
        };
    }
    l
}

fn close(what: &str, got: f64, want: f64) {
    assert!(
        (got - want).abs() <= 1e-12 * want.abs().max(1.0),
        "{what}: {got} against the oracle's {want} ({:e} apart)",
        (got - want).abs()
    );
}

fn opt(what: &str, got: Option<f64>, want: &Value) {
    match (got, want.as_f64()) {
        (Some(g), Some(w)) => close(what, g, w),
        (None, None) => {}
        (g, _) => panic!("{what}: {g:?} against the oracle's {want}"),
    }
}

#[test]
fn the_indices_agree_with_numpy_and_scipy_in_both_units() {
    let f = fixture();
    let cases = f["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 10);
    for c in cases {
        let name = c["name"].as_str().unwrap();
        let l = loss(c);
        let p = IndexParams {
            rho: c["rho"].as_f64().unwrap(),
            fit_cells: c["fit_cells"].as_f64().unwrap(),
            ..Default::default()
        };
        for units in ["plane", "relative"] {
            let u = &c[units];
            let (alpha, beta) = match units {
                "plane" => (floats(&c["alpha"]), floats(&c["beta"])),
                _ => (floats(&u["alpha"]), floats(&u["beta"])),
            };
            let cell_area = u["cell_area"].as_f64().unwrap();
            let g = GridView {
                alpha: &alpha,
                beta: &beta,
                loss: &l,
                cell_area,
            };
            let eps = floats(&u["eps"]);
            let p = IndexParams {
                epsilon: eps[0],
                ..p
            };
            let ix = compute(&g, c["l_star"].as_f64().unwrap(), (eps[0], eps[1]), &p);
            let e = &u["expected"];
            let at = |k: &str| format!("{name} ({units}): {k}");
            assert_eq!(
                ix.reference_is_local_min,
                e["reference_is_local_min"].as_bool().unwrap(),
                "{}",
                at("local minimum")
            );
            close(&at("IQR"), ix.iqr, e["iqr"].as_f64().unwrap());
            opt(&at("sharpness"), ix.sharpness, &e["sharpness"]);
            for (k, got) in [
                ("basin_area_total", ix.basin_area_total),
                ("basin_area_component", ix.basin_area_component),
            ] {
                opt(&at(k), got, &e[k]);
                // the same number of cells, exactly
                if let (Some(g), Some(w)) = (got, e[k].as_f64()) {
                    assert_eq!(
                        (g / cell_area).round(),
                        (w / cell_area).round(),
                        "{}",
                        at(k)
                    );
                }
            }
            assert_eq!(
                ix.basin_closed,
                e["basin_closed"].as_bool(),
                "{}",
                at("closed")
            );
            opt(&at("log κ"), ix.log_kappa, &e["log_kappa"]);
            let want = floats(&e["hessian_eigenvalues"]);
            assert_eq!(
                ix.hessian_eigenvalues.len(),
                want.len(),
                "{}",
                at("eigenvalues")
            );
            for (g, w) in ix.hessian_eigenvalues.iter().zip(&want) {
                close(&at("Hessian eigenvalue"), *g, *w);
            }
        }
    }
}
