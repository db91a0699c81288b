//! Closed-loop stability at the target state (issue 13, part 2): the plant's discrete step
//! under a policy, x' = F(x) = step(x, u(x)), linearised at the target x* (the attitude and
//! rates zero, the cart-pole upright and at rest). J = ∂F/∂x = A + B·K with A = ∂step/∂x and
//! B = ∂step/∂u at (x*, u(x*)), K = ∂u/∂x.
//!
//! K of an actor is exact: the network's vector–Jacobian products, one per action, through its
//! head (tanh of a squashed Gaussian's mean) and the action space's scale. A and B are central
//! differences of the plant's own integrator step (h = 10⁻⁶: the step is smooth away from the
//! torque limit, and its truncation error is far below the digits reported). The quaternion
//! plant is linearised in the error coordinates (q₁, q₂, q₃, ω), the scalar part following
//! from the unit norm, so J has no eigenvalue that only measures the constraint. The
//! eigenvalues of J come from nalgebra's real Schur decomposition.
//!
//! A discrete eigenvalue z maps to the continuous s = ln z / dt: the slowest mode (largest
//! |z|) is reported by its damping ratio ζ = −Re s / |s| and time constant −1 / Re s.

use crate::EvalError;
use plants::Plant;
use serde::{Deserialize, Serialize};

/// The linearised closed loop of one policy.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Linear {
    /// the coordinates J acts on
    pub coordinates: Vec<String>,
    /// J, row-major
    pub jacobian: Vec<f64>,
    /// eigenvalues of J, [re, im], by decreasing modulus
    pub eigenvalues: Vec<[f64; 2]>,
    pub spectral_radius: f64,
    /// the slowest mode's damping ratio and time constant (s; infinite when it does not decay)
    pub slowest_damping: f64,
    pub slowest_time_constant: f64,
    /// the action at the target state, in the plant's units
    pub action_at_target: Vec<f64>,
}

const H: f64 = 1e-6;

/// A map of the plant state: the action u(x), or its gain ∂u/∂x [m × state_dim] row-major.
pub type OfState<'a> = &'a dyn Fn(&[f64]) -> Vec<f64>;

/// The closed loop of `plant` under the action `u(x)` (plant units, of the plant state `x`),
/// linearised at the target. `gain(x)`, when given, is ∂u/∂x [m × state_dim] row-major, exact;
/// else K is a central difference too.
pub fn linearise(plant: &Plant, u: OfState, gain: Option<OfState>) -> Result<Linear, EvalError> {
    let chart = plant.chart().map_err(|e| EvalError(e.message))?;
    let n = chart.dim();
    let e0 = vec![0.0; n];
    let x0 = chart.state(&e0);
    let u0 = u(&x0);
    let m = u0.len();
    let step = |e: &[f64], a: &[f64]| -> Vec<f64> {
        let mut x = chart.state(e);
        plant.step(&mut x, a);
        chart.coords(&x)
    };
    let central = |f: &dyn Fn(f64) -> Vec<f64>| -> Vec<f64> {
        let (p, q) = (f(H), f(-H));
        p.iter().zip(&q).map(|(a, b)| (a - b) / (2.0 * H)).collect()
    };
    // columns of A and B
    let mut a = vec![0.0; n * n];
    for j in 0..n {
        let col = central(&|h| {
            let mut e = e0.clone();
            e[j] += h;
            step(&e, &u0)
        });
        (0..n).for_each(|i| a[i * n + j] = col[i]);
    }
    let mut b = vec![0.0; n * m];
    for j in 0..m {
        let col = central(&|h| {
            let mut v = u0.clone();
            v[j] += h;
            step(&e0, &v)
        });
        (0..n).for_each(|i| b[i * m + j] = col[i]);
    }
    // K = ∂u/∂e: through the chart's embedding at the target (∂x/∂e: q₀ is flat there)
    let mut k = vec![0.0; m * n];
    match gain {
        Some(g) => {
            let gx = g(&x0);
            let sd = x0.len();
            for r in 0..m {
                for j in 0..n {
                    k[r * n + j] = gx[r * sd + chart.state_index(j)];
                }
            }
        }
        None => {
            for j in 0..n {
                let col = central(&|h| {
                    let mut e = e0.clone();
                    e[j] += h;
                    u(&chart.state(&e))
                });
                (0..m).for_each(|r| k[r * n + j] = col[r]);
            }
        }
    }
    let mut jm = a.clone();
    for i in 0..n {
        for j in 0..n {
            jm[i * n + j] += (0..m).map(|r| b[i * m + r] * k[r * n + j]).sum::<f64>();
        }
    }
    if jm.iter().any(|v| !v.is_finite()) {
        return Err(EvalError(
            "the linearised closed loop is not finite (a non-finite policy or plant at the target)"
                .into(),
        ));
    }
    let mat = nalgebra::DMatrix::from_row_slice(n, n, &jm);
    let schur = nalgebra::linalg::Schur::try_new(mat, f64::EPSILON, 10_000)
        .ok_or_else(|| EvalError("the closed loop's eigenvalues did not converge".into()))?;
    let mut eig: Vec<[f64; 2]> = schur
        .complex_eigenvalues()
        .iter()
        .map(|z| [z.re, z.im])
        .collect();
    let modulus = |z: &[f64; 2]| z[0].hypot(z[1]);
    eig.sort_by(|p, q| {
        modulus(q)
            .total_cmp(&modulus(p))
            .then(q[1].total_cmp(&p[1]))
    });
    let rho = eig.first().map_or(0.0, modulus);
    let dt = plant.dt();
    let (zeta, tau) = eig.first().map_or((f64::NAN, f64::NAN), |z| {
        let (re, im) = (modulus(z).ln() / dt, z[1].atan2(z[0]) / dt);
        let mag = re.hypot(im);
        (
            if mag > 0.0 { -re / mag } else { f64::NAN },
            if re < 0.0 { -1.0 / re } else { f64::INFINITY },
        )
    });
    Ok(Linear {
        coordinates: chart.names(plant),
        jacobian: jm,
        eigenvalues: eig,
        spectral_radius: rho,
        slowest_damping: zeta,
        slowest_time_constant: tau,
        action_at_target: u0,
    })
}

/// The linearised closed loop of `run`'s deterministic actor with weights `w`: u(x) =
/// offset + scale ⊙ head(π(x; w)), its gain exact through the network.
pub fn of_actor(run: &run::Run, plant: &Plant, w: &[f64]) -> Result<Linear, EvalError> {
    let a = run.analysis();
    let (net, space) = (&a.networks.actor, &a.action);
    let m = space.dim();
    if space.discrete.is_some() {
        return Err(EvalError(
            "a discrete policy (an argmax over actions) has no gain to linearise; stability reads continuous actors".into(),
        ));
    }
    let squashed = matches!(
        net.head,
        run::Head::SquashedGaussian { .. } | run::Head::Gaussian { squash: true }
    );
    let act = |x: &[f64]| -> Vec<f64> {
        let mut ws = nn::Workspace::default();
        crate::perf::Policy::of(a).act(w, x, &mut ws)
    };
    let gain = |x: &[f64]| -> Vec<f64> {
        let mut ws = nn::Workspace::default();
        let y = net.mlp.forward(net.mlp_params(w), x, 1, &mut ws).to_vec();
        let (sd, outs) = (x.len(), y.len());
        let mut g = vec![0.0; m * sd];
        for r in 0..m {
            let mut e = vec![0.0; outs];
            // d u_r = scale_r · (1 − tanh² μ_r for a squashed Gaussian) · d y_r
            let through = if squashed {
                1.0 - y[r].tanh().powi(2)
            } else {
                1.0
            };
            e[r] = space.scale[r] * through;
            let mut gx = vec![0.0; sd];
            net.mlp
                .vjp(net.mlp_params(w), &mut ws, &e, None, Some(&mut gx));
            g[r * sd..(r + 1) * sd].copy_from_slice(&gx);
        }
        g
    };
    linearise(plant, &act, Some(&gain))
}

/// The stability of every actor snapshot of `run`, beside its J̃_H (the evaluation rollout of
/// that snapshot's policy, eq. 2.16).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Stability {
    pub snapshot_episodes: Vec<u64>,
    pub snapshot_steps: Vec<u64>,
    pub j_tilde_h: Vec<f64>,
    pub snapshots: Vec<Linear>,
}

pub fn stability(run: &run::Run) -> Result<Stability, EvalError> {
    let plant = crate::surface::plant_of(run, "closed-loop stability")?;
    plant.chart().map_err(|e| EvalError(e.message))?;
    use rayon::prelude::*;
    let a = run.analysis();
    let rows = (0..run.actor.rows)
        .into_par_iter()
        .map(|k| {
            let w = run.actor.row(k);
            let j = crate::perf::evaluate(plant, crate::perf::Policy::of(a), w, a.gamma).1;
            Ok((j.j_tilde_h, of_actor(run, plant, w)?))
        })
        .collect::<Result<Vec<_>, EvalError>>()?;
    let (j_tilde_h, snapshots) = rows.into_iter().unzip();
    Ok(Stability {
        snapshot_episodes: run.episode.clone(),
        snapshot_steps: run.step.clone(),
        j_tilde_h,
        snapshots,
    })
}
