//! Return surfaces (issue 14): a planted case whose surface is known in closed form, and the
//! same bits for any thread count.

use eval::surface::{grid, Score, Scored};
use nn::Workspace;

/// x' = A x + B u with u = −K x, the gain's four entries being the weights; stage cost
/// xᵀQx + uᵀRu. The return over H steps from x0 is −x0ᵀ P_H x0.
struct Lqr {
    a: [[f64; 2]; 2],
    b: [[f64; 2]; 2],
    q: [f64; 2],
    r: [f64; 2],
    x0: [f64; 2],
    horizon: usize,
}

impl Lqr {
    fn closed_loop(&self, k: &[f64]) -> [[f64; 2]; 2] {
        let mut m = self.a;
        for (i, row) in m.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v -= (0..2).map(|l| self.b[i][l] * k[l * 2 + j]).sum::<f64>();
            }
        }
        m
    }

    /// −x0ᵀ P x0 with P = Q̃ + Φᵀ P Φ (the discrete Lyapunov equation, Q̃ = Q + KᵀRK), solved as
    /// the 4×4 system (I − Φᵀ ⊗ Φᵀ) vec P = vec Q̃ by Gaussian elimination: the infinite-horizon
    /// return, which a long stable rollout reaches.
    #[allow(clippy::needless_range_loop)] // the equations' indices, as written
    fn closed_form(&self, k: &[f64]) -> f64 {
        let phi = self.closed_loop(k);
        let mut qt = [[0.0; 2]; 2];
        for i in 0..2 {
            for j in 0..2 {
                let krk: f64 = (0..2)
                    .map(|l| k[l * 2 + i] * self.r[l] * k[l * 2 + j])
                    .sum();
                qt[i][j] = krk + if i == j { self.q[i] } else { 0.0 };
            }
        }
        // row (i, j) of P_ij − Σ_{k,l} Φ_ki Φ_lj P_kl = Q̃_ij
        let mut m = [[0.0; 5]; 4];
        for i in 0..2 {
            for j in 0..2 {
                let row = i * 2 + j;
                for kk in 0..2 {
                    for l in 0..2 {
                        m[row][kk * 2 + l] -= phi[kk][i] * phi[l][j];
                    }
                }
                m[row][row] += 1.0;
                m[row][4] = qt[i][j];
            }
        }
        for c in 0..4 {
            let p = (c..4)
                .max_by(|&x, &y| m[x][c].abs().total_cmp(&m[y][c].abs()))
                .unwrap();
            m.swap(c, p);
            for r in 0..4 {
                if r != c {
                    let f = m[r][c] / m[c][c];
                    for cc in c..5 {
                        m[r][cc] -= f * m[c][cc];
                    }
                }
            }
        }
        let p: Vec<f64> = (0..4).map(|i| m[i][4] / m[i][i]).collect();
        let x = self.x0;
        -(x[0] * (p[0] * x[0] + p[1] * x[1]) + x[1] * (p[2] * x[0] + p[3] * x[1]))
    }

    fn spectral_radius(&self, k: &[f64]) -> f64 {
        let m = self.closed_loop(k);
        let (tr, det) = (m[0][0] + m[1][1], m[0][0] * m[1][1] - m[0][1] * m[1][0]);
        let disc = tr * tr / 4.0 - det;
        if disc >= 0.0 {
            (tr / 2.0 + disc.sqrt())
                .abs()
                .max((tr / 2.0 - disc.sqrt()).abs())
        } else {
            det.sqrt()
        }
    }
}

impl Scored for Lqr {
    /// The rollout itself, as the plant's would be: the stage costs summed over H steps.
    fn score(&self, k: &[f64], _: &mut Workspace<f64>) -> Score {
        let mut x = self.x0;
        let mut cost = 0.0;
        for _ in 0..self.horizon {
            let u = [-(k[0] * x[0] + k[1] * x[1]), -(k[2] * x[0] + k[3] * x[1])];
            cost += self.q[0] * x[0] * x[0]
                + self.q[1] * x[1] * x[1]
                + self.r[0] * u[0] * u[0]
                + self.r[1] * u[1] * u[1];
            x = [
                self.a[0][0] * x[0]
                    + self.a[0][1] * x[1]
                    + self.b[0][0] * u[0]
                    + self.b[0][1] * u[1],
                self.a[1][0] * x[0]
                    + self.a[1][1] * x[1]
                    + self.b[1][0] * u[0]
                    + self.b[1][1] * u[1],
            ];
        }
        Score {
            mean_return: -cost,
            j_tilde_h: 0.0,
            failure_rate: 0.0,
            mean_steps: self.horizon as f64,
        }
    }
}

fn planted() -> (Lqr, Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>) {
    // an unstable open loop (a double-integrator-like pair) under a stabilising gain
    let lqr = Lqr {
        a: [[1.0, 0.1], [0.0, 1.05]],
        b: [[0.0, 0.0], [0.1, 0.05]],
        q: [1.0, 0.5],
        r: [0.2, 0.1],
        x0: [1.0, -0.5],
        horizon: 4000,
    };
    let center = vec![2.0, 3.0, 1.0, 1.5];
    let delta = vec![4.0, 0.0, 2.0, 0.0];
    let eta = vec![0.0, 6.0, 0.0, -3.0];
    let axis: Vec<f64> = (0..9).map(|i| -2.0 + 0.5 * i as f64).collect();
    (lqr, center, delta, eta, axis)
}

#[test]
fn the_return_surface_of_a_linear_gain_is_its_lqr_cost() {
    let (lqr, center, delta, eta, axis) = planted();
    let g = grid(&lqr, &center, &delta, &eta, &axis, &axis, &|| {});
    let (mut stable, mut unstable) = (0, 0);
    for (i, a) in axis.iter().enumerate() {
        for (j, b) in axis.iter().enumerate() {
            let k: Vec<f64> = (0..4)
                .map(|n| center[n] + a * delta[n] + b * eta[n])
                .collect();
            let got = g[i * axis.len() + j].mean_return;
            let rho = lqr.spectral_radius(&k);
            if rho < 0.99 {
                // 4000 steps at ρ < 0.99 leave under 10⁻³⁴ of the infinite sum
                let want = lqr.closed_form(&k);
                assert!(
                    (got - want).abs() <= 1e-9 * want.abs(),
                    "α {a}, β {b} (ρ {rho}): {got} vs {want}"
                );
                stable += 1;
            } else if rho > 1.01 {
                // an unstable gain's cost grows without bound: it is the cliff's floor
                assert!(
                    got.is_nan() || got <= -1e12,
                    "α {a}, β {b} (ρ {rho}): {got}"
                );
                unstable += 1;
            }
        }
    }
    // the plane crosses the stability boundary, so both kinds are checked
    assert!(
        stable >= 20 && unstable >= 5,
        "{stable} stable, {unstable} unstable"
    );
}

#[test]
fn a_surface_has_the_same_bits_for_one_thread_and_two() {
    let (lqr, center, delta, eta, axis) = planted();
    let on = |n: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .unwrap()
            .install(|| grid(&lqr, &center, &delta, &eta, &axis, &axis, &|| {}))
    };
    let bits = |g: Vec<Score>| -> Vec<u64> { g.iter().map(|s| s.mean_return.to_bits()).collect() };
    assert_eq!(bits(on(1)), bits(on(2)));
}

/// The scan's direction: the actor loss's exact gradient (through the frozen critic into the
/// actor, by vector–Jacobian products) against central finite differences of the loss itself.
#[test]
fn the_actor_loss_gradient_matches_central_differences() {
    use landscape::grid::ParamLoss;
    use nn::{Activation, MlpSpec};
    use rand::{Rng, SeedableRng};
    let spec = |layers: Vec<usize>, out| MlpSpec {
        layers,
        hidden_activation: Activation::Tanh,
        output_activation: out,
        output_scale: 1.5,
    };
    let (actor, critic) = (
        spec(vec![3, 5, 2], Activation::Tanh),
        spec(vec![5, 6, 1], Activation::Identity),
    );
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let mut draw = |n: usize| -> Vec<f64> { (0..n).map(|_| rng.gen_range(-1.0..1.0)).collect() };
    let wc = draw(critic.n_params());
    let states = draw(7 * 3);
    let w = draw(actor.n_params());
    for sign in [1.0, -1.0] {
        let l =
            landscape::actor::ActorLoss::new(&actor, &critic, &wc, states.clone(), sign).unwrap();
        let g = l.gradient(&w);
        let mut s = Default::default();
        let h = 1e-6;
        for i in 0..w.len() {
            let (mut up, mut down) = (w.clone(), w.clone());
            up[i] += h;
            down[i] -= h;
            let fd = (l.eval(&up, &mut s) - l.eval(&down, &mut s)) / (2.0 * h);
            assert!(
                (g[i] - fd).abs() <= 1e-8 + 1e-6 * fd.abs(),
                "sign {sign}, w[{i}]: {} vs {fd}",
                g[i]
            );
        }
    }
}

/// SAC's soft actor loss, differentiated through the minimum critic and the reparameterised
/// squashed-Gaussian sample, against central finite differences of the loss.
#[test]
fn the_soft_actor_loss_gradient_matches_central_differences() {
    use landscape::grid::ParamLoss;
    use nn::{Activation, MlpSpec};
    use rand::{Rng, SeedableRng};
    let spec = |layers: Vec<usize>| MlpSpec {
        layers,
        hidden_activation: Activation::Relu,
        output_activation: Activation::Identity,
        output_scale: 1.0,
    };
    let (n, m, k) = (3, 2, 9);
    let critic = spec(vec![n + m, 7, 1]);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let mut draw =
        |len: usize, s: f64| -> Vec<f64> { (0..len).map(|_| rng.gen_range(-s..s)).collect() };
    let (q1, q2) = (draw(critic.n_params(), 1.0), draw(critic.n_params(), 1.0));
    let actor = nn::squashed::Actor {
        net: spec(vec![n, 6, 2 * m]),
        log_std_min: -20.0,
        log_std_max: 2.0,
    };
    let w = draw(actor.n_params(), 0.5);
    let loss = landscape::actor::SoftActorLoss {
        actor,
        critic: &critic,
        critics: vec![&q1, &q2],
        alpha: 0.3,
        states: draw(k * n, 1.0),
        noise: draw(k * m, 1.5),
    };
    let g = loss.gradient(&w);
    let mut s = Default::default();
    let h = 1e-6;
    for i in 0..w.len() {
        let (mut up, mut down) = (w.clone(), w.clone());
        up[i] += h;
        down[i] -= h;
        let fd = (loss.eval(&up, &mut s) - loss.eval(&down, &mut s)) / (2.0 * h);
        assert!(
            (g[i] - fd).abs() <= 1e-7 + 1e-5 * fd.abs(),
            "w[{i}]: {} vs {fd}",
            g[i]
        );
    }
}
