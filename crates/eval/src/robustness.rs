//! Robustness of a learned policy over inertias and initial attitudes (issue 13, part 3). The
//! inertia after capture is what the learner never sees; here the final policy, without
//! exploration, flies N sampled spacecraft at each perturbation size:
//!
//! - the nominal inertia's principal moments scaled by independent factors 1 + (x/100)·u,
//!   u ~ U(−1, 1), and its principal axes turned by a rotation about a uniformly random axis
//!   through an angle drawn from U(0, (x/100)·90°);
//! - when asked, the initial attitude turned about a random axis through an angle drawn from
//!   U(0, attitude).
//!
//! A drawn inertia that is not positive definite, or whose principal moments break the triangle
//! inequality (no rigid body has them), is rejected and redrawn, never simulated; the rejections
//! are counted, and a plant whose draws are rejected [`MAX_REJECTIONS`] times in a row ends the
//! request with an error naming `--sizes`. A nominal inertia that is itself no rigid body's (the
//! thesis's chapter-2 J, principal moments 0.079, 0.839, 1.081: 1.081 > 0.079 + 0.839) is
//! refused before any flight: its perturbations would be judged by a test the nominal fails. Each plant's draw comes from its own ChaCha8 stream, numbered by size and plant,
//! so the result is the same for any thread count.

use crate::perf::{evaluate, Policy};
use crate::EvalError;
use plants::Plant;
use rand::{Rng, SeedableRng};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// What to sample.
#[derive(Clone, Debug)]
pub struct RobustnessOptions {
    /// N: plants at each size
    pub plants: usize,
    /// perturbation sizes x, in per cent of each principal moment, each below 100
    pub sizes: Vec<f64>,
    /// the largest initial-attitude rotation, in degrees (0: the plant's own attitude)
    pub attitude_deg: f64,
    pub seed: u64,
    /// steps per episode; the plant's own when None
    pub horizon: Option<usize>,
}

/// One size's result over its N plants.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SizeResult {
    pub size_percent: f64,
    pub j_tilde_h_mean: f64,
    pub j_tilde_h_median: f64,
    /// the 10 % and 90 % quantiles (linear interpolation, numpy's default)
    pub j_tilde_h_q10: f64,
    pub j_tilde_h_q90: f64,
    /// the share of plants the policy stabilised (the evaluation's outcome, SPEC §6)
    pub success_rate: f64,
    /// the share of plants that hit a failure limit
    pub failure_rate: f64,
    /// draws rejected (not positive definite, or no rigid body's moments) and redrawn
    pub rejected: usize,
}

/// `robustness.json`.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RobustnessJson {
    pub run_status: String,
    /// the snapshot whose actor flies (the last)
    pub snapshot: usize,
    pub plants: usize,
    pub attitude_deg: f64,
    pub seed: u64,
    pub horizon: usize,
    pub nominal_inertia: [[f64; 3]; 3],
    pub nominal_j_tilde_h: f64,
    pub sizes: Vec<SizeResult>,
}

/// The result and, per size and plant, the inertia flown, J̃_H and whether it succeeded.
pub struct Robustness {
    pub json: RobustnessJson,
    /// [S, N, 3, 3]
    pub inertia: Vec<f64>,
    /// [S, N]
    pub j_tilde_h: Vec<f64>,
    pub success: Vec<f64>,
}

fn mat_mul(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    std::array::from_fn(|i| std::array::from_fn(|j| (0..3).map(|k| a[i][k] * b[k][j]).sum()))
}

fn transpose(a: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    std::array::from_fn(|i| std::array::from_fn(|j| a[j][i]))
}

/// Rodrigues: the rotation by `angle` about the unit `axis`.
fn rotation(axis: [f64; 3], angle: f64) -> [[f64; 3]; 3] {
    let (s, c) = angle.sin_cos();
    let [x, y, z] = axis;
    let t = 1.0 - c;
    [
        [c + x * x * t, x * y * t - z * s, x * z * t + y * s],
        [y * x * t + z * s, c + y * y * t, y * z * t - x * s],
        [z * x * t - y * s, z * y * t + x * s, c + z * z * t],
    ]
}

/// A uniformly random unit vector (a normalised Gaussian triple).
fn random_axis(rng: &mut impl Rng) -> [f64; 3] {
    loop {
        let v: [f64; 3] = std::array::from_fn(|_| rng.sample::<f64, _>(rand_distr::StandardNormal));
        let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        if n > 1e-9 {
            return [v[0] / n, v[1] / n, v[2] / n];
        }
    }
}

/// Whether `j` is positive definite (its principal moments all positive) and they satisfy the
/// triangle inequality (each at most the sum of the other two), as a rigid body's do.
pub fn physical(j: &[[f64; 3]; 3]) -> bool {
    let flat: Vec<f64> = j.iter().flatten().copied().collect();
    let (l, _) = landscape::linalg::symmetric_eigen(&flat, 3);
    // positive definite: every principal moment positive (the eigenvalues already at hand)
    let pd = l.iter().all(|&m| m > 0.0);
    pd && (0..3).all(|i| l[i] <= l[(i + 1) % 3] + l[(i + 2) % 3])
}

/// Draws rejected in a row before a plant's sampling gives up. At the largest size (99 %) a
/// rigid body's nominal has its draws rejected about half the time, so 10 000 in a row has a
/// chance below 2⁻¹⁰⁰⁰⁰ of ending a sampling that could succeed.
pub const MAX_REJECTIONS: usize = 10_000;

/// Bytes a sampled plant holds in the result (inertia, J̃_H, success, the flight's record).
const BYTES_PER_PLANT: f64 = 200.0;

/// One draw at size `x` (per cent) from the nominal principal moments `lambda` and axes `v`
/// (columns): (inertia, draws rejected before it).
fn draw_inertia(
    lambda: &[f64],
    v: &[[f64; 3]; 3],
    x: f64,
    rng: &mut impl Rng,
) -> Result<([[f64; 3]; 3], usize), EvalError> {
    for rejected in 0..MAX_REJECTIONS {
        let d: [f64; 3] =
            std::array::from_fn(|i| lambda[i] * (1.0 + x / 100.0 * rng.gen_range(-1.0..=1.0)));
        let axis = random_axis(rng);
        let angle = x / 100.0 * std::f64::consts::FRAC_PI_2 * rng.gen_range(0.0..=1.0);
        let r = mat_mul(&rotation(axis, angle), v);
        let diag = [[d[0], 0.0, 0.0], [0.0, d[1], 0.0], [0.0, 0.0, d[2]]];
        let rj = mat_mul(&mat_mul(&r, &diag), &transpose(&r));
        // exactly symmetric
        let j: [[f64; 3]; 3] =
            std::array::from_fn(|a| std::array::from_fn(|b| 0.5 * (rj[a][b] + rj[b][a])));
        if physical(&j) {
            return Ok((j, rejected));
        }
    }
    Err(EvalError(format!(
        "--sizes {x}: {MAX_REJECTIONS} draws in a row at ±{x} % were no rigid body's inertia; use smaller sizes"
    )))
}

/// One sampled plant's flight.
struct Flight {
    inertia: [[f64; 3]; 3],
    rejected: usize,
    j_tilde_h: f64,
    success: bool,
    failed: bool,
}

/// The robustness of `run`'s final policy.
pub fn robustness(
    run: &run::Run,
    opts: &RobustnessOptions,
    tick: &(dyn Fn() + Sync),
) -> Result<Robustness, EvalError> {
    let plant = run.manifest.plant.as_ref().ok_or_else(|| {
        EvalError(format!(
            "robustness needs a plant that rlscape can step; this run has none ({})",
            run.manifest
                .environment
                .as_deref()
                .unwrap_or("no environment named")
        ))
    })?;
    let nominal = plant.inertia().ok_or_else(|| {
        EvalError(format!(
            "robustness over inertias needs a spacecraft plant; this run's is `{}`",
            plant.kind()
        ))
    })?;
    if opts.plants == 0 {
        return Err(EvalError(
            "--plants 0: sample at least one plant (256 by default)".into(),
        ));
    }
    if let Some(x) = opts
        .sizes
        .iter()
        .find(|x| !(x.is_finite() && (0.0..100.0).contains(*x)))
    {
        return Err(EvalError(format!(
            "--sizes {x}: a perturbation size is a per cent in [0, 100) (at 100 % a principal moment can vanish)"
        )));
    }
    if !(opts.attitude_deg.is_finite() && (0.0..=180.0).contains(&opts.attitude_deg)) {
        return Err(EvalError(format!(
            "--attitude {}: give the largest initial-attitude turn in degrees, 0 to 180",
            opts.attitude_deg
        )));
    }
    if !physical(&nominal) {
        let flat: Vec<f64> = nominal.iter().flatten().copied().collect();
        let (mut l, _) = landscape::linalg::symmetric_eigen(&flat, 3);
        l.sort_by(f64::total_cmp);
        return Err(EvalError(format!(
            "robustness: the run's nominal inertia has principal moments {:.3}, {:.3}, {:.3} ({:.3} > {:.3} + {:.3} breaks the triangle inequality), so it is no rigid body's and no perturbation of it can be judged physical; train on a physical inertia (e.g. --set plant.inertia=[[1,0,0],[0,0.8,0],[0,0,0.9]]) to ask how robust the policy is",
            l[0], l[1], l[2], l[2], l[0], l[1]
        )));
    }
    let horizon = opts.horizon.unwrap_or(plant.max_steps());
    let a = run.analysis();
    // the bounds, before any flight: one plant a size must fit the horizon, then the plants
    let sizes = opts.sizes.len() as f64;
    let step = a.networks.actor.mlp.n_params() as f64 + run::limits::PLANT_STEP_COST;
    run::limits::check_memory(
        "--horizon",
        horizon as u64,
        crate::perf::ROLLOUT_BYTES_PER_STEP * rayon::current_num_threads() as f64,
        "the rollouts flown at once",
    )
    .map_err(EvalError)?;
    run::limits::check_memory(
        "--plants",
        opts.plants as u64,
        BYTES_PER_PLANT * sizes,
        "the plants' results",
    )
    .map_err(EvalError)?;
    // the sampled plants' flights (the nominal's one more)
    run::limits::check_product(
        &[
            ("--horizon", horizon as u64, false),
            ("--plants", opts.plants as u64, false),
        ],
        step * sizes,
        "the plants' steps at every size",
    )
    .map_err(EvalError)?;
    let flat: Vec<f64> = nominal.iter().flatten().copied().collect();
    let (lambda, vecs) = landscape::linalg::symmetric_eigen(&flat, 3);
    let v: [[f64; 3]; 3] = std::array::from_fn(|i| std::array::from_fn(|j| vecs[i * 3 + j]));
    let policy = Policy::of(a);
    let w = run.actor.row(run.actor.rows - 1);
    let fly = |p: &Plant| evaluate(p, policy, w, a.gamma).1;
    let nominal_j = fly(&plant
        .with_inertia(nominal, None, horizon)
        .expect("a spacecraft"))
    .j_tilde_h;
    let n = opts.plants;
    let mut sizes = vec![];
    let (mut inertia, mut jh, mut success) = (vec![], vec![], vec![]);
    for (si, &x) in opts.sizes.iter().enumerate() {
        let flown: Vec<Flight> = (0..n)
            .into_par_iter()
            .map(|i| -> Result<Flight, EvalError> {
                let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(opts.seed);
                rng.set_stream(((si as u64) << 32) | i as u64);
                let (j, rejected) = if x == 0.0 {
                    (nominal, 0)
                } else {
                    draw_inertia(&lambda, &v, x, &mut rng)?
                };
                let turn = (opts.attitude_deg > 0.0).then(|| {
                    let axis = random_axis(&mut rng);
                    (
                        axis,
                        opts.attitude_deg.to_radians() * rng.gen_range(0.0..=1.0),
                    )
                });
                let e = fly(&plant.with_inertia(j, turn, horizon).expect("a spacecraft"));
                tick();
                Ok(Flight {
                    inertia: j,
                    rejected,
                    j_tilde_h: e.j_tilde_h,
                    success: e.outcome.is_success(),
                    failed: e.failed_at.is_some(),
                })
            })
            .collect::<Result<_, _>>()?;
        let mut js: Vec<f64> = flown.iter().map(|f| f.j_tilde_h).collect();
        let k = n as f64;
        let mean = js.iter().sum::<f64>() / k;
        for f in &flown {
            inertia.extend(f.inertia.iter().flatten());
            jh.push(f.j_tilde_h);
            success.push(f64::from(u8::from(f.success)));
        }
        js.sort_by(f64::total_cmp);
        let q = |p: f64| {
            let h = p * (n - 1) as f64;
            let (lo, hi) = (h.floor() as usize, h.ceil() as usize);
            js[lo] + (h - lo as f64) * (js[hi] - js[lo])
        };
        sizes.push(SizeResult {
            size_percent: x,
            j_tilde_h_mean: mean,
            j_tilde_h_median: q(0.5),
            j_tilde_h_q10: q(0.1),
            j_tilde_h_q90: q(0.9),
            success_rate: flown.iter().filter(|f| f.success).count() as f64 / k,
            failure_rate: flown.iter().filter(|f| f.failed).count() as f64 / k,
            rejected: flown.iter().map(|f| f.rejected).sum(),
        });
    }
    Ok(Robustness {
        json: RobustnessJson {
            run_status: run.manifest.status.as_str().into(),
            snapshot: run.actor.rows - 1,
            plants: n,
            attitude_deg: opts.attitude_deg,
            seed: opts.seed,
            horizon,
            nominal_inertia: nominal,
            nominal_j_tilde_h: nominal_j,
            sizes,
        },
        inertia,
        j_tilde_h: jh,
        success,
    })
}

impl Robustness {
    /// Write `robustness.json` and `robustness.safetensors` into `dir` (atomically each).
    pub fn write(&self, dir: &std::path::Path) -> Result<(), EvalError> {
        use run::Tensor;
        let (s, n) = (self.json.sizes.len(), self.json.plants);
        let tensors = [
            Tensor::f64("inertia", vec![s, n, 3, 3], &self.inertia),
            Tensor::f64("j_tilde_h", vec![s, n], &self.j_tilde_h),
            Tensor::f64("success", vec![s, n], &self.success),
        ];
        crate::surface::write_pair(dir, "robustness", &tensors, &self.json)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_rigid_bodies_inertias_are_physical() {
        let diag = |a, b, c| [[a, 0.0, 0.0], [0.0, b, 0.0], [0.0, 0.0, c]];
        assert!(physical(&diag(1.0, 2.0, 3.0)), "3 ≤ 1 + 2: a thin plate");
        assert!(!physical(&diag(1.0, 1.0, 3.0)), "3 > 1 + 1");
        assert!(!physical(&diag(1.0, -0.5, 1.0)), "not positive definite");
        // a rotated valid inertia stays valid; a large product of inertia breaks definiteness
        let r = rotation([0.0, 0.6, 0.8], 0.7);
        let j = mat_mul(&mat_mul(&r, &diag(1.0, 0.8, 0.9)), &transpose(&r));
        assert!(physical(&j));
        assert!(!physical(&[
            [1.0, 1.2, 0.0],
            [1.2, 1.0, 0.0],
            [0.0, 0.0, 1.5]
        ]));
    }

    #[test]
    fn draws_keep_the_moments_within_the_size_and_reject_what_is_not_a_body() {
        // the chapter-4 inertia
        let j0 = [[1.0, 0.02, 0.02], [0.02, 0.8, 0.03], [0.02, 0.03, 0.9]];
        let flat: Vec<f64> = j0.iter().flatten().copied().collect();
        let (lambda, vecs) = landscape::linalg::symmetric_eigen(&flat, 3);
        let v: [[f64; 3]; 3] = std::array::from_fn(|i| std::array::from_fn(|j| vecs[i * 3 + j]));
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let mut rejected = 0;
        for x in [10.0, 90.0] {
            for _ in 0..200 {
                let (j, r) = draw_inertia(&lambda, &v, x, &mut rng).unwrap();
                rejected += r;
                assert!(physical(&j));
                assert!((0..3).all(|a| (0..3).all(|b| j[a][b] == j[b][a])));
                // the trace is the sum of the scaled moments: within ±x % of the nominal's
                let (t, t0) = (j[0][0] + j[1][1] + j[2][2], lambda.iter().sum::<f64>());
                assert!(
                    (t - t0).abs() <= x / 100.0 * t0 + 1e-12,
                    "x {x}: trace {t} vs {t0}"
                );
                let (l, _) = landscape::linalg::symmetric_eigen(
                    &j.iter().flatten().copied().collect::<Vec<_>>(),
                    3,
                );
                for li in l {
                    assert!(
                        lambda
                            .iter()
                            .any(|&m| (li - m).abs() <= x / 100.0 * m + 1e-9),
                        "x {x}: {li}"
                    );
                }
            }
        }
        // at ±90 % some draws (e.g. one moment 1.9 times, another 0.1 times) are no body's
        assert!(rejected > 0);
    }

    #[test]
    fn a_sampling_that_cannot_succeed_ends_with_an_error() {
        // the thesis's chapter-2 J: at ±5 % no draw satisfies 1.081·(1 − 0.05) ≤ 0.918·1.05
        let j0 = [[1.0, 0.1, 0.1], [0.1, 0.1, 0.1], [0.1, 0.1, 0.9]];
        assert!(!physical(&j0));
        let flat: Vec<f64> = j0.iter().flatten().copied().collect();
        let (lambda, vecs) = landscape::linalg::symmetric_eigen(&flat, 3);
        let v: [[f64; 3]; 3] = std::array::from_fn(|i| std::array::from_fn(|j| vecs[i * 3 + j]));
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        let e = draw_inertia(&lambda, &v, 5.0, &mut rng).unwrap_err();
        assert!(e.0.starts_with("--sizes 5: 10000 draws"), "{}", e.0);
        // at ±40 % some draws are a body's: the bound does not stop a sampling that succeeds
        assert!(draw_inertia(&lambda, &v, 40.0, &mut rng).is_ok());
    }
}
