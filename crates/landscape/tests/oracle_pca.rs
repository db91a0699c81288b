//! The PCA directions (eq. 2.4–2.7) on the Gram path, N = 40 snapshots of P = 2000 parameters,
//! against numpy's SVD (`scripts/pca-fixtures.py` wrote `tests/fixtures/oracles/pca.safetensors`
//! without any of rlscape's code), and the projection onto a non-orthogonal pair recovering
//! planted coordinates.

use landscape::directions::{pca, project, Directions};
use landscape::DirectionKind;

fn fixture() -> run::Decoded {
    run::decode(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../tests/fixtures/oracles/pca.safetensors"
    )))
    .unwrap()
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn cos(a: &[f64], b: &[f64]) -> f64 {
    dot(a, b) / (dot(a, a) * dot(b, b)).sqrt()
}

#[test]
fn pca_on_the_gram_path_gives_numpys_singular_vectors() {
    let mut f = fixture();
    let (shape, data) = f.take("snapshots", 2, None).unwrap();
    let (n, p) = (shape[0], shape[1]);
    assert!(n < p, "the Gram path: fewer snapshots than parameters");
    let (_, v) = f.take("v", 2, Some(2)).unwrap();
    let (_, explained) = f.take("explained", 1, None).unwrap();
    let d = pca(&run::Matrix {
        rows: n,
        cols: p,
        data,
    })
    .unwrap();
    // the same directions, with the same signs (first snapshot's coordinate ≤ the last's)
    for (k, dir) in [&d.delta, &d.eta].into_iter().enumerate() {
        let c = cos(dir, &v[k * p..(k + 1) * p]);
        assert!(c > 1.0 - 1e-10, "PC{}: cos {c} with numpy's", k + 1);
        assert!((dot(dir, dir) - 1.0).abs() < 1e-12, "unit length");
    }
    assert!(dot(&d.delta, &d.eta).abs() < 1e-12, "orthogonal");
    for (k, (&got, &want)) in d.explained_variance.iter().zip(&explained).enumerate() {
        assert!(
            (got - want).abs() <= 1e-12 * want,
            "PC{} explains {got}, numpy {want}",
            k + 1
        );
    }
}

#[test]
fn project_recovers_planted_coordinates_on_a_non_orthogonal_pair() {
    let mut f = fixture();
    let (_, basis) = f.take("planted", 2, Some(2)).unwrap();
    let (shape, coords) = f.take("coords", 2, None).unwrap();
    let p = basis.len() / 2;
    let (e1, e2) = (&basis[..p], &basis[p..]);
    // a filter-like pair: δ leans 60° towards η, and their lengths differ
    let delta: Vec<f64> = e1
        .iter()
        .zip(e2)
        .map(|(a, b)| 0.5 * a + 0.866 * b)
        .collect();
    let eta: Vec<f64> = e2.iter().map(|b| 2.0 * b).collect();
    assert!(cos(&delta, &eta) > 0.8);
    let dirs = Directions {
        kind: DirectionKind::Filter,
        delta: delta.clone(),
        eta: eta.clone(),
        explained_variance: vec![],
        cosine: cos(&delta, &eta),
        eigenvalues: vec![],
    };
    let centre: Vec<f64> = (0..p)
        .map(|j| ((j * 37) % 101) as f64 / 50.0 - 1.0)
        .collect();
    for k in 0..shape[0] {
        let (a, b) = (coords[2 * k], coords[2 * k + 1]);
        let w: Vec<f64> = (0..p)
            .map(|j| centre[j] + a * delta[j] + b * eta[j])
            .collect();
        let (ga, gb, resid) = project(&dirs, &centre, &w);
        let scale = a.abs().max(b.abs()).max(1.0);
        assert!(
            (ga - a).abs() <= 1e-12 * scale && (gb - b).abs() <= 1e-12 * scale,
            "snapshot {k}: ({ga}, {gb}) for ({a}, {b})"
        );
        assert!(resid < 1e-12, "{resid}");
    }
}
