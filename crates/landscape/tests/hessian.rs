//! Hessians of the landscapes' losses (issue 13, part 1): each loss's exact Hessian–vector
//! products against central differences of an independent exact gradient (the critic match
//! loss's own backward pass, checked against differences of the loss; the actor losses'
//! `gradient`, which the PyTorch fixtures pin), Lanczos against nalgebra's decomposition of the
//! whole Hessian, stochastic Lanczos quadrature against the moments of a known spectrum, and
//! the bits over thread counts.

use landscape::actor::{ActorLoss, SoftActorLoss};
use landscape::hessian::{exact, hutchinson_trace, lanczos, slq, LanczosOptions};
use landscape::hvp::{ActorValueHessian, Hessian, MatchHessian, SoftActorHessian};
use nn::{Activation, MlpSpec, Workspace};
use rand::{Rng, SeedableRng};
use std::ops::Range;

fn draw(rng: &mut impl Rng, n: usize, s: f64) -> Vec<f64> {
    (0..n).map(|_| rng.gen_range(-s..s)).collect()
}

fn mlp(layers: Vec<usize>, hidden: Activation, out: Activation, scale: f64) -> MlpSpec {
    MlpSpec {
        layers,
        hidden_activation: hidden,
        output_activation: out,
        output_scale: scale,
    }
}

/// A direction with no symmetry.
fn direction(p: usize) -> Vec<f64> {
    let mut v: Vec<f64> = (0..p).map(|i| ((i * 7 % 13) as f64 - 6.0) / 6.0).collect();
    v[p / 2] = 0.9;
    v
}

/// Hv against central differences of the gradient along v, Richardson-extrapolated
/// ((4 D(h/2) − D(h)) / 3 with D(h) = (∇L(w + hv) − ∇L(w − hv)) / 2h, error O(h⁴)), entry by
/// entry.
fn check_hvp(what: &str, hv: &[f64], grad: &dyn Fn(&[f64]) -> Vec<f64>, w: &[f64], v: &[f64]) {
    let h = 1e-3;
    let shift = |s: f64| -> Vec<f64> { w.iter().zip(v).map(|(a, b)| a + s * b).collect() };
    let diff = |h: f64| -> Vec<f64> {
        let (gp, gm) = (grad(&shift(h)), grad(&shift(-h)));
        gp.iter()
            .zip(&gm)
            .map(|(a, b)| (a - b) / (2.0 * h))
            .collect()
    };
    let (d1, d2) = (diff(h), diff(h / 2.0));
    let scale = hv.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    assert!(scale > 1e-3, "{what}: a Hessian that is not trivially zero");
    for i in 0..w.len() {
        let fd = (4.0 * d2[i] - d1[i]) / 3.0;
        assert!(
            (hv[i] - fd).abs() <= 1e-7 * scale.max(1.0) + 1e-6 * fd.abs(),
            "{what} (Hv)[{i}]: {} vs {fd}",
            hv[i]
        );
    }
}

#[test]
fn match_loss_gradient_and_products_against_the_network_and_differences() {
    for (act, out) in [
        (Activation::Tanh, Activation::Identity),
        (Activation::Bipolar, Activation::Tanh),
        (Activation::Relu, Activation::Identity),
    ] {
        let spec = mlp(vec![4, 6, 5, 1], act, out, 1.7);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let (w, x, y) = (
            draw(&mut rng, spec.n_params(), 1.0),
            draw(&mut rng, 36, 1.0),
            draw(&mut rng, 9, 1.0),
        );
        // the loss by the networks' own forward pass
        let loss = |w: &[f64]| {
            let q = spec.forward(w, &x, 9, &mut Workspace::default()).to_vec();
            0.5 * q
                .iter()
                .zip(&y)
                .map(|(a, b)| (a - b) * (a - b))
                .sum::<f64>()
                / 9.0
        };
        let grad = |w: &[f64]| MatchHessian::new(&spec, vec![w], &x, &y, 0.5, &[]).gradient();
        let g = grad(&w);
        let h = 1e-6;
        for i in 0..w.len() {
            let (mut up, mut dn) = (w.clone(), w.clone());
            up[i] += h;
            dn[i] -= h;
            let fd = (loss(&up) - loss(&dn)) / (2.0 * h);
            assert!(
                (g[i] - fd).abs() <= 1e-8 + 1e-6 * fd.abs(),
                "{act:?} ∂L/∂w[{i}]: {} vs {fd}",
                g[i]
            );
        }
        let v = direction(w.len());
        let hv = MatchHessian::new(&spec, vec![&w], &x, &y, 0.5, &[]).apply(&v);
        check_hvp(&format!("match {act:?}"), &hv, &grad, &w, &v);
    }
}

#[test]
fn actor_value_loss_products_against_differences_of_its_gradient() {
    let actor = mlp(vec![3, 5, 2], Activation::Tanh, Activation::Tanh, 2.0);
    for hidden in [Activation::Tanh, Activation::Relu] {
        let critic = mlp(vec![5, 7, 1], hidden, Activation::Identity, 1.0);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let wc = draw(&mut rng, critic.n_params(), 1.0);
        let w = draw(&mut rng, actor.n_params(), 1.0);
        let loss = ActorLoss::new(&actor, &critic, &wc, draw(&mut rng, 8 * 3, 1.0), -1.0).unwrap();
        let h = ActorValueHessian::new(&loss, &w, vec![]);
        let g = h.gradient();
        let g_ref = loss.gradient(&w);
        for (a, b) in g.iter().zip(&g_ref) {
            assert!((a - b).abs() <= 1e-13 * (1.0 + b.abs()), "{a} vs {b}");
        }
        let v = direction(w.len());
        check_hvp(
            &format!("actor value, {hidden:?} critic"),
            &h.apply(&v),
            &|w| loss.gradient(w),
            &w,
            &v,
        );
    }
}

#[test]
fn soft_actor_loss_products_against_differences_of_its_gradient() {
    let (n, m) = (3, 2);
    let net = mlp(
        vec![n, 6, 2 * m],
        Activation::Relu,
        Activation::Identity,
        1.0,
    );
    let critic = mlp(
        vec![n + m, 8, 1],
        Activation::Relu,
        Activation::Identity,
        1.0,
    );
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let (c1, c2) = (
        draw(&mut rng, critic.n_params(), 1.0),
        draw(&mut rng, critic.n_params(), 1.0),
    );
    let mut w = draw(&mut rng, net.n_params(), 0.8);
    // one log-std head pushed above its clamp: that branch passes no gradient
    let last = net.layer_ranges()[1].clone();
    w[last.bias.start + m] = 4.0;
    let k = 10;
    let loss = SoftActorLoss {
        actor: nn::squashed::Actor {
            net: net.clone(),
            log_std_min: -20.0,
            log_std_max: 2.0,
        },
        critic: &critic,
        critics: vec![&c1, &c2],
        alpha: 0.3,
        states: draw(&mut rng, k * n, 1.0),
        noise: draw(&mut rng, k * m, 1.5),
    };
    let h = SoftActorHessian::new(&loss, &w, vec![]);
    let (g, g_ref) = (h.gradient(), loss.gradient(&w));
    for (a, b) in g.iter().zip(&g_ref) {
        assert!((a - b).abs() <= 1e-12 * (1.0 + b.abs()), "{a} vs {b}");
    }
    let v = direction(w.len());
    check_hvp("soft actor", &h.apply(&v), &|w| loss.gradient(w), &w, &v);
}

/// The network, its weights, inputs, targets and held ranges of a match loss.
type Case = (MlpSpec, Vec<f64>, Vec<f64>, Vec<f64>, Vec<Range<usize>>);

/// A match loss with the first layer's biases held (as a network without biases holds all).
fn small_match() -> Case {
    let spec = mlp(
        vec![4, 6, 5, 1],
        Activation::Tanh,
        Activation::Identity,
        1.7,
    );
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let frozen = vec![spec.layer_ranges()[0].bias.clone()];
    (
        spec.clone(),
        draw(&mut rng, spec.n_params(), 1.0),
        draw(&mut rng, 36, 1.0),
        draw(&mut rng, 9, 1.0),
        frozen,
    )
}

#[test]
fn lanczos_finds_the_extremes_of_the_exact_spectrum_and_their_vectors() {
    let (spec, w, x, y, frozen) = small_match();
    let h = MatchHessian::new(&spec, vec![&w, &w], &x, &y, 1.0, &frozen);
    let free = exact(&h).unwrap();
    let f = free.len();
    assert_eq!(
        f,
        2 * (spec.n_params() - 6),
        "frozen entries are not parameters"
    );
    let o = LanczosOptions {
        vectors: 3,
        ..LanczosOptions::new(3)
    };
    let s = lanczos(&h, &o).unwrap();
    assert!(s.converged && s.steps < f, "{} steps of {f}", s.steps);
    let scale = free[0].abs();
    // two identical critics: every eigenvalue twice
    assert!((free[0] - free[1]).abs() <= 1e-10 * scale);
    for k in 0..3 {
        assert!(
            (s.top[k] - free[k]).abs() <= 1e-8 * scale,
            "top {k}: {} vs {}",
            s.top[k],
            free[k]
        );
        let b = free[f - 1 - k];
        assert!(
            (s.bottom[k] - b).abs() <= 1e-8 * scale,
            "bottom {k}: {} vs {b}",
            s.bottom[k]
        );
    }
    // the Ritz vectors: unit, orthogonal, eigenvectors, and off the frozen entries
    for (i, y) in s.vectors.iter().enumerate() {
        let hy = h.apply(y);
        let r: f64 = hy
            .iter()
            .zip(y)
            .map(|(a, b)| (a - s.top[i] * b).powi(2))
            .sum::<f64>()
            .sqrt();
        assert!(r <= 1e-6 * scale, "‖Hy − θy‖ = {r}");
        for (j, z) in s.vectors.iter().enumerate() {
            let d: f64 = y.iter().zip(z).map(|(a, b)| a * b).sum();
            let want = if i == j { 1.0 } else { 0.0 };
            // a semi-orthogonal basis (partial reorthogonalisation keeps it within √ε)
            assert!((d - want).abs() < 1.5e-8, "⟨y{i}, y{j}⟩ = {d}");
        }
        assert!(frozen.iter().all(|r| r.clone().all(|k| y[k] == 0.0)));
    }
}

#[test]
fn more_eigenvalues_than_parameters_is_an_error() {
    let (spec, w, x, y, frozen) = small_match();
    let h = MatchHessian::new(&spec, vec![&w], &x, &y, 1.0, &frozen);
    let free = spec.n_params() - 6;
    let err = lanczos(&h, &LanczosOptions::new(free + 1)).unwrap_err();
    assert!(
        err.0.contains(&format!("{} free parameters", free)),
        "{}",
        err.0
    );
    assert!(lanczos(&h, &LanczosOptions::new(free)).is_ok());
}

/// diag(d) on R^p, the last two entries held.
struct Diagonal(Vec<f64>, Vec<Range<usize>>);

impl Hessian for Diagonal {
    fn dim(&self) -> usize {
        self.0.len()
    }
    fn frozen(&self) -> &[Range<usize>] {
        &self.1
    }
    fn apply(&self, v: &[f64]) -> Vec<f64> {
        let mut out: Vec<f64> = v.iter().zip(&self.0).map(|(a, b)| a * b).collect();
        for r in &self.1 {
            out[r.clone()].iter_mut().for_each(|x| *x = 0.0);
        }
        out
    }
}

#[test]
fn slq_is_the_gauss_quadrature_of_the_spectrum() {
    // for a Rademacher start z on diag(d), zᵀ f(D) z / ‖z‖² = mean_i f(d_i): an m-step
    // quadrature holds every moment below 2m exactly
    let p = 60;
    let d: Vec<f64> = (0..p)
        .map(|i| (i as f64 * 0.37).sin() * 3.0 + 0.1 * i as f64)
        .collect();
    let held: Vec<Range<usize>> = std::iter::once(p - 2..p).collect();
    let h = Diagonal(d.clone(), held);
    let m = 6;
    let dens = slq(&h, 3, m, 4, 400);
    for (nodes, weights) in dens.nodes.iter().zip(&dens.weights) {
        assert_eq!(nodes.len(), m);
        for j in 0..2 * m {
            let q: f64 = nodes
                .iter()
                .zip(weights)
                .map(|(t, w)| w * t.powi(j as i32))
                .sum();
            let exact = d[..p - 2].iter().map(|v| v.powi(j as i32)).sum::<f64>() / (p - 2) as f64;
            assert!(
                (q - exact).abs() <= 1e-9 * exact.abs().max(1.0),
                "moment {j}: {q} vs {exact}"
            );
        }
    }
    // and the broadened density integrates to 1 (trapezoid rule on its grid)
    let dl = dens.lambda[1] - dens.lambda[0];
    let area: f64 = dens
        .density
        .windows(2)
        .map(|w| 0.5 * (w[0] + w[1]) * dl)
        .sum();
    assert!((area - 1.0).abs() < 1e-3, "∫ density = {area}");
    // Hutchinson on a diagonal is exact for every sample
    let t = hutchinson_trace(&h, 3, 0);
    assert!((t - d[..p - 2].iter().sum::<f64>()).abs() < 1e-10);
}

#[test]
fn hutchinsons_trace_is_near_the_exact_trace_of_a_network() {
    let (spec, w, x, y, _) = small_match();
    let h = MatchHessian::new(&spec, vec![&w], &x, &y, 1.0, &[]);
    let exact: f64 = exact(&h).unwrap().iter().sum();
    let est = hutchinson_trace(&h, 4000, 3);
    // 4000 samples: within 5 % here (the estimator's variance is 2 Σ_{i≠j} H_ij² per sample)
    assert!(
        (est - exact).abs() <= 0.05 * exact.abs(),
        "{est} vs {exact}"
    );
}

#[test]
fn a_spectrum_has_the_same_bits_on_one_thread_and_on_two() {
    // wide enough that the basis's dot products span several chunks
    let spec = mlp(
        vec![6, 40, 300, 1],
        Activation::Relu,
        Activation::Identity,
        1.0,
    );
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
    let (c1, c2) = (
        draw(&mut rng, spec.n_params(), 0.3),
        draw(&mut rng, spec.n_params(), 0.3),
    );
    let (x, y) = (draw(&mut rng, 32 * 6, 1.0), draw(&mut rng, 32, 1.0));
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                let h = MatchHessian::new(&spec, vec![&c1, &c2], &x, &y, 0.5, &[]);
                let o = LanczosOptions {
                    vectors: 1,
                    ..LanczosOptions::new(4)
                };
                let s = lanczos(&h, &o).unwrap();
                let d = slq(&h, 2, 20, 1, 50);
                (s.top, s.bottom, s.vectors, d.density)
            })
    };
    let (a, b) = (run(1), run(2));
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&a.0), bits(&b.0));
    assert_eq!(bits(&a.1), bits(&b.1));
    assert_eq!(bits(&a.2[0]), bits(&b.2[0]));
    assert_eq!(bits(&a.3), bits(&b.3));
}

#[test]
fn partial_reorthogonalisation_keeps_twenty_extremes_of_a_larger_spectrum() {
    // a ReLU critic of 1171 parameters on 48 samples: an outlier far above a dense bulk, the
    // spectrum on which Lanczos loses orthogonality fastest
    let spec = mlp(
        vec![6, 30, 30, 1],
        Activation::Relu,
        Activation::Identity,
        1.0,
    );
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
    let w = draw(&mut rng, spec.n_params(), 0.5);
    let (x, y) = (draw(&mut rng, 48 * 6, 2.0), draw(&mut rng, 48, 1.0));
    let h = MatchHessian::new(&spec, vec![&w], &x, &y, 1.0, &[]);
    let free = exact(&h).unwrap();
    let f = free.len();
    let s = lanczos(
        &h,
        &LanczosOptions {
            bottom: 5,
            ..LanczosOptions::new(20)
        },
    )
    .unwrap();
    assert!(s.converged && s.reorthogonalised < s.steps, "{s:?}");
    let scale = free[0].abs();
    assert!(
        free[0] > 10.0 * free[20],
        "an outlier above the bulk: {:?}",
        &free[..21]
    );
    for (k, (t, e)) in s.top.iter().zip(&free).enumerate() {
        assert!((t - e).abs() <= 1e-8 * scale, "top {k}: {t} vs {e}");
    }
    for k in 0..5 {
        assert!(
            (s.bottom[k] - free[f - 1 - k]).abs() <= 1e-8 * scale,
            "bottom {k}"
        );
    }
}
