//! The critic match loss's curvature (issue 13, part 1, in part): the loss against the
//! networks' own forward pass, the gradient against central differences of the loss, the exact
//! Hessian–vector products against central differences of the gradient, and Lanczos against
//! the full spectrum of a small network.

use landscape::hessian::{lanczos, MatchCurvature};
use nn::{Activation, MlpSpec, Workspace};
use rand::{Rng, SeedableRng};

fn case(act: Activation, out: Activation) -> (MlpSpec, Vec<f64>, Vec<f64>, Vec<f64>) {
    let spec = MlpSpec {
        layers: vec![4, 6, 5, 1],
        hidden_activation: act,
        output_activation: out,
        output_scale: 1.7,
    };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let mut draw = |n: usize| -> Vec<f64> { (0..n).map(|_| rng.gen_range(-1.0..1.0)).collect() };
    (spec.clone(), draw(spec.n_params()), draw(9 * 4), draw(9))
}

#[test]
fn loss_gradient_and_hessian_vector_products_against_the_network_and_differences() {
    for (act, out) in [
        (Activation::Tanh, Activation::Identity),
        (Activation::Bipolar, Activation::Tanh),
        (Activation::Relu, Activation::Identity),
    ] {
        let (spec, w, x, y) = case(act, out);
        let c = MatchCurvature {
            spec: &spec,
            inputs: &x,
            targets: &y,
            coefficient: 0.5,
            frozen: vec![],
        };
        let (l, g, _) = c.eval(&w, None);
        // the loss by the networks' own forward pass
        let q = spec.forward(&w, &x, 9, &mut Workspace::default()).to_vec();
        let direct = 0.5
            * q.iter()
                .zip(&y)
                .map(|(a, b)| (a - b) * (a - b))
                .sum::<f64>()
            / 9.0;
        assert!(
            (l - direct).abs() <= 1e-14 * direct.max(1.0),
            "{act:?}: {l} vs {direct}"
        );
        let h = 1e-6;
        let mut v: Vec<f64> = (0..w.len())
            .map(|i| ((i * 7 % 13) as f64 - 6.0) / 6.0)
            .collect();
        v[3] = 0.9;
        for i in 0..w.len() {
            let (mut up, mut dn) = (w.clone(), w.clone());
            up[i] += h;
            dn[i] -= h;
            let fd = (c.eval(&up, None).0 - c.eval(&dn, None).0) / (2.0 * h);
            assert!(
                (g[i] - fd).abs() <= 1e-8 + 1e-6 * fd.abs(),
                "{act:?} ∂L/∂w[{i}]: {} vs {fd}",
                g[i]
            );
        }
        let hv = c.hvp(&w, &v);
        let shift = |s: f64| -> Vec<f64> { w.iter().zip(&v).map(|(a, b)| a + s * b).collect() };
        let (gp, gm) = (c.eval(&shift(h), None).1, c.eval(&shift(-h), None).1);
        for i in 0..w.len() {
            let fd = (gp[i] - gm[i]) / (2.0 * h);
            assert!(
                (hv[i] - fd).abs() <= 1e-7 + 1e-6 * fd.abs(),
                "{act:?} (Hv)[{i}]: {} vs {fd}",
                hv[i]
            );
        }
    }
}

#[test]
fn lanczos_finds_the_extremes_of_the_exact_spectrum() {
    let (spec, w, x, y) = case(Activation::Tanh, Activation::Identity);
    // no biases in the first layer, as a network without biases: those entries are held
    let frozen = vec![spec.layer_ranges()[0].bias.clone()];
    let c = MatchCurvature {
        spec: &spec,
        inputs: &x,
        targets: &y,
        coefficient: 1.0,
        frozen: frozen.clone(),
    };
    let p = w.len();
    // the exact Hessian, a column per product; it is symmetric to rounding
    let cols: Vec<Vec<f64>> = (0..p)
        .map(|j| {
            let mut e = vec![0.0; p];
            e[j] = 1.0;
            c.hvp(&w, &e)
        })
        .collect();
    let mut hm = vec![0.0; p * p];
    for i in 0..p {
        for j in 0..p {
            assert!(
                (cols[j][i] - cols[i][j]).abs() <= 1e-12 * (1.0 + cols[j][i].abs()),
                "H[{i}][{j}]"
            );
            hm[i * p + j] = 0.5 * (cols[j][i] + cols[i][j]);
        }
    }
    for r in &frozen {
        assert!(
            r.clone().all(|i| cols[i].iter().all(|&v| v == 0.0)),
            "frozen entries projected out"
        );
    }
    // the free spectrum: H without the frozen rows and columns
    let keep: Vec<usize> = (0..p)
        .filter(|i| !frozen.iter().any(|r| r.contains(i)))
        .collect();
    let f = keep.len();
    let sub: Vec<f64> = (0..f * f)
        .map(|k| hm[keep[k / f] * p + keep[k % f]])
        .collect();
    let (free, _) = landscape::linalg::symmetric_eigen(&sub, f);
    let (top, bottom) = lanczos(&|v| c.hvp(&w, v), p, &frozen, 3, 45, 7);
    assert!(45 < f, "fewer Lanczos steps than free parameters");
    let scale = free[0].abs();
    for k in 0..3 {
        assert!(
            (top[k] - free[k]).abs() <= 1e-8 * scale,
            "top {k}: {} vs {}",
            top[k],
            free[k]
        );
        let b = free[f - 1 - k];
        assert!(
            (bottom[k] - b).abs() <= 1e-8 * scale,
            "bottom {k}: {} vs {b}",
            bottom[k]
        );
    }
}

#[test]
fn hutchinsons_trace_is_unbiased_and_exact_on_a_diagonal() {
    // on a diagonal operator every Rademacher sample gives the trace exactly
    let d: Vec<f64> = (0..20).map(|i| i as f64 - 4.5).collect();
    let hvp = |v: &[f64]| v.iter().zip(&d).map(|(a, b)| a * b).collect::<Vec<f64>>();
    let t = landscape::hessian::hutchinson_trace(&hvp, 20, &[], 3, 0);
    assert!((t - d.iter().sum::<f64>()).abs() < 1e-12);
    // on the network's Hessian, 4000 samples land near the exact trace
    let (spec, w, x, y) = case(Activation::Tanh, Activation::Identity);
    let c = MatchCurvature {
        spec: &spec,
        inputs: &x,
        targets: &y,
        coefficient: 1.0,
        frozen: vec![],
    };
    let p = w.len();
    let exact: f64 = (0..p)
        .map(|j| {
            let mut e = vec![0.0; p];
            e[j] = 1.0;
            c.hvp(&w, &e)[j]
        })
        .sum();
    let est = landscape::hessian::hutchinson_trace(&|v| c.hvp(&w, v), p, &[], 4000, 3);
    // 4000 samples: within 5 % here (the estimator's variance is 2 Σ_{i≠j} H_ij² per sample)
    assert!(
        (est - exact).abs() <= 0.05 * exact.abs(),
        "{est} vs {exact}"
    );
}
