//! What a return surface on a Gymnasium environment needs from Rust (issue 33, part 1): the
//! actor landscape's plane, so the surface's grid is the landscape's point for point, and the
//! run's deterministic policy at many weight vectors at once, one per environment of a vector
//! environment, so each step of K episodes is one call.

use numpy::{PyArray2, PyArrayMethods, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rayon::prelude::*;
use std::path::PathBuf;

fn err(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// The plane of `landscape(run_dir, net="actor", ...)` with the same options: its centre,
/// directions, axes and the snapshots' projections.
#[pyfunction]
#[pyo3(signature = (run_dir, directions="pca", grid=31, reference="final", seed=0, half_width=None))]
pub fn actor_plane<'py>(
    py: Python<'py>,
    run_dir: PathBuf,
    directions: &str,
    grid: usize,
    reference: &str,
    seed: u64,
    half_width: Option<f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let directions = landscape::DirectionKind::parse(directions).ok_or_else(|| {
        err(format!(
            "directions = {directions:?}: use one of {}",
            landscape::DirectionKind::NAMES.join(", ")
        ))
    })?;
    let opts = landscape::Options {
        directions,
        reference: landscape::Reference::parse(reference)
            .map_err(|e| err(e.0.replace("--reference", "reference =")))?,
        grid,
        seed,
        half_width,
        ..Default::default()
    };
    let plane = py
        .detach(|| {
            let run = run::Run::open(&run_dir).map_err(|e| e.to_string())?;
            landscape::actor_plane(&run, &opts).map_err(|e| e.0.replace("--grid", "grid ="))
        })
        .map_err(err)?;
    let d = PyDict::new(py);
    d.set_item("center", numpy::PyArray1::from_vec(py, plane.center))?;
    d.set_item("delta", numpy::PyArray1::from_vec(py, plane.dirs.delta))?;
    d.set_item("eta", numpy::PyArray1::from_vec(py, plane.dirs.eta))?;
    d.set_item("alpha", numpy::PyArray1::from_vec(py, plane.alpha))?;
    d.set_item("beta", numpy::PyArray1::from_vec(py, plane.beta))?;
    let k = plane.trajectory.len();
    let flat: Vec<f64> = plane.trajectory.iter().flatten().copied().collect();
    d.set_item(
        "trajectory",
        numpy::PyArray1::from_vec(py, flat).reshape([k, 2])?,
    )?;
    d.set_item("residual", numpy::PyArray1::from_vec(py, plane.residual))?;
    d.set_item("reference_snapshot", plane.reference_snapshot)?;
    d.set_item("directions", plane.dirs.kind.as_str())?;
    d.set_item(
        "explained_variance",
        numpy::PyArray1::from_vec(py, plane.dirs.explained_variance),
    )?;
    Ok(d)
}

/// The run's deterministic policy (as its analysis section describes it: the actor's output,
/// a Gaussian's mean, tanh of a squashed Gaussian's mean, an argmax) at K weight vectors, in
/// the environment's units (offset + scale ⊙ a, clipped to the action bounds as SB3's
/// `predict` clips), in the precision the run's networks computed in.
#[pyclass(module = "rlscape._rlscape")]
pub struct Policies {
    actor: run::Net,
    action: run::ActionSpace,
    f32: bool,
    /// [K, P] row-major, in f64 and (when evaluated in f32) in f32
    weights: Vec<f64>,
    weights32: Vec<f32>,
    rows: usize,
}

#[pymethods]
impl Policies {
    #[new]
    #[pyo3(signature = (run_dir, precision="run"))]
    fn new(run_dir: PathBuf, precision: &str) -> PyResult<Self> {
        let f64 = match precision {
            "run" => false,
            "f64" => true,
            _ => {
                return Err(err(format!(
                    "precision = {precision:?}: use \"run\" (the networks' own) or \"f64\""
                )))
            }
        };
        let m = run::read_manifest(&run_dir).map_err(err)?;
        let a = m.analysis;
        Ok(Policies {
            f32: a.dtype == run::Dtype::F32 && !f64,
            actor: a.networks.actor,
            action: a.action,
            weights: vec![],
            weights32: vec![],
            rows: 0,
        })
    }

    /// Parameters of one actor weight vector.
    #[getter]
    fn n_params(&self) -> usize {
        self.actor.n_params()
    }

    /// The K weight vectors, [K, n_params].
    fn set_weights(&mut self, w: PyReadonlyArray2<'_, f64>) -> PyResult<()> {
        let p = self.actor.n_params();
        let shape = w.shape();
        if shape[1] != p {
            return Err(err(format!(
                "weights of {} parameters; the run's actor has {p}",
                shape[1]
            )));
        }
        self.weights = w.as_array().iter().copied().collect();
        if let Some(i) = self.weights.iter().position(|v| !v.is_finite()) {
            return Err(err(format!(
                "weight row {} holds a non-finite value; give finite weights",
                i / p
            )));
        }
        self.rows = shape[0];
        self.weights32 = if self.f32 {
            self.weights.iter().map(|&v| v as f32).collect()
        } else {
            vec![]
        };
        Ok(())
    }

    /// Replace weight row `k`.
    fn set_row(&mut self, k: usize, w: numpy::PyReadonlyArray1<'_, f64>) -> PyResult<()> {
        let w = w.as_slice()?;
        let p = self.actor.n_params();
        if k >= self.rows || w.len() != p {
            return Err(err(format!(
                "row {k} of {} with {} values: give a row below {} of {p} values",
                self.rows,
                w.len(),
                self.rows
            )));
        }
        if w.iter().any(|v| !v.is_finite()) {
            return Err(err(format!("row {k} holds a non-finite value")));
        }
        if self.f32 {
            for (o, v) in self.weights32[k * p..(k + 1) * p].iter_mut().zip(w) {
                *o = *v as f32;
            }
        }
        self.weights[k * p..(k + 1) * p].copy_from_slice(w);
        Ok(())
    }

    /// The K actions at the K observations [K, n]: row k by weight row k. Rows in parallel,
    /// each by the same sequential code, so the actions do not depend on the thread count.
    fn act<'py>(
        &self,
        py: Python<'py>,
        obs: PyReadonlyArray2<'_, f64>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let (k, n) = (obs.shape()[0], obs.shape()[1]);
        let (p, m) = (self.actor.n_params(), self.action.dim());
        if k != self.rows || n != self.actor.mlp.n_inputs() {
            return Err(err(format!(
                "observations [{k}, {n}]: give [{}, {}], a row per weight vector",
                self.rows,
                self.actor.mlp.n_inputs()
            )));
        }
        let x: Vec<f64> = obs.as_array().iter().copied().collect();
        let policy = eval::perf::Policy {
            actor: &self.actor,
            action: &self.action,
        };
        let (lo, hi) = (&self.action.low, &self.action.high);
        let out: Vec<f64> = py.detach(|| {
            let rows: Vec<Vec<f64>> = (0..k)
                .into_par_iter()
                .map(|r| {
                    let xr = &x[r * n..(r + 1) * n];
                    let a = if self.f32 {
                        let x32: Vec<f32> = xr.iter().map(|&v| v as f32).collect();
                        policy.act_in(
                            &self.weights32[r * p..(r + 1) * p],
                            &x32,
                            &mut nn::Workspace::default(),
                        )
                    } else {
                        policy.act_in(
                            &self.weights[r * p..(r + 1) * p],
                            xr,
                            &mut nn::Workspace::default(),
                        )
                    };
                    a.iter()
                        .enumerate()
                        .map(|(i, v)| v.clamp(lo[i], hi[i]))
                        .collect()
                })
                .collect();
            rows.concat()
        });
        numpy::PyArray1::from_vec(py, out).reshape([k, m])
    }
}

/// Scores flown by the Python package, one row [mean return, termination rate, mean steps] per
/// weight vector, as a plant's: J̃_H has no plant here (NaN), and a "failure" is an episode
/// that ended `terminated`.
fn scores(a: &PyReadonlyArray2<'_, f64>) -> PyResult<Vec<eval::surface::Score>> {
    if a.shape()[1] != 3 {
        return Err(err(
            "scores: give [mean return, termination rate, mean steps] rows",
        ));
    }
    Ok(a.as_array()
        .rows()
        .into_iter()
        .map(|r| eval::surface::Score {
            mean_return: r[0],
            j_tilde_h: f64::NAN,
            failure_rate: r[1],
            mean_steps: r[2],
        })
        .collect())
}

fn rows(a: &PyReadonlyArray2<'_, f64>) -> Vec<Vec<f64>> {
    a.as_array()
        .rows()
        .into_iter()
        .map(|r| r.to_vec())
        .collect()
}

/// The points of the run's gradient scan (`rlscape surface --scan gradient`'s, at `reference`):
/// its step sizes, each snapshot's gradient norm, and the weight vectors [K·S, P] row-major
/// (snapshot k's step j at row k·S + j), for the Python package to fly.
#[pyfunction]
#[pyo3(signature = (run_dir, grid=31, max_step=1.0, reference="final"))]
pub fn scan_points<'py>(
    py: Python<'py>,
    run_dir: PathBuf,
    grid: usize,
    max_step: f64,
    reference: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let reference = crate::analyses::reference_of(reference)?;
    let plan = py
        .detach(|| {
            let run = run::Run::open(&run_dir).map_err(|e| e.to_string())?;
            eval::scan::ScanPlan::of(&run, &reference, grid, max_step).map_err(|e| e.0)
        })
        .map_err(|e| err(crate::analyses::param_msg(&e, &["grid", "max_step"])))?;
    let (k, s) = (plan.rows.len(), plan.steps.len());
    let p = plan.rows.first().map_or(0, |r| r.w.len());
    let mut points = vec![0.0; k * s * p];
    for (i, x) in points.chunks_mut(p.max(1)).enumerate().take(k * s) {
        plan.point(i / s, i % s, x);
    }
    let d = PyDict::new(py);
    d.set_item("steps", numpy::PyArray1::from_vec(py, plan.steps))?;
    d.set_item(
        "gradient_norm",
        numpy::PyArray1::from_vec(py, plan.rows.iter().map(|r| r.gradient_norm).collect()),
    )?;
    d.set_item(
        "points",
        numpy::PyArray1::from_vec(py, points).reshape([k * s, p])?,
    )?;
    d.set_item("probe", plan.probe)?;
    Ok(d)
}

/// A Gymnasium gradient scan from the scores the Python package flew at [`scan_points`]'s points
/// (same arguments), as `rlscape surface --scan gradient` makes a plant's: the cliffs taken by
/// the documented rule, scan.json and scan.safetensors with the figure written into `out` when
/// given. Returns the scan as `engine::scan_dict`.
#[pyfunction]
#[pyo3(signature = (run_dir, out, grid, max_step, reference, seed, episodes, horizon, scores, starts))]
#[allow(clippy::too_many_arguments)]
pub fn gym_scan<'py>(
    py: Python<'py>,
    run_dir: PathBuf,
    out: Option<PathBuf>,
    grid: usize,
    max_step: f64,
    reference: &str,
    seed: u64,
    episodes: usize,
    horizon: usize,
    scores: PyReadonlyArray2<'_, f64>,
    starts: PyReadonlyArray2<'_, f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let opts = crate::engine::surface_options(
        "pca",
        reference,
        grid,
        seed,
        None,
        episodes,
        0.0,
        Some(horizon),
    )?;
    let sc = self::scores(&scores)?;
    let starts = rows(&starts);
    let s = py
        .detach(|| -> Result<eval::scan::Scan, String> {
            let run = run::Run::open(&run_dir).map_err(|e| e.to_string())?;
            let plan = eval::scan::ScanPlan::of(&run, &opts.plane.reference, grid, max_step)
                .map_err(|e| e.0)?;
            if sc.len() != plan.rows.len() * plan.steps.len() {
                return Err(format!(
                    "scores: {} rows for {} snapshots × {} steps",
                    sc.len(),
                    plan.rows.len(),
                    plan.steps.len()
                ));
            }
            let s = eval::scan::assemble(&run, &opts, &plan, &sc, horizon, starts);
            if let Some(out) = &out {
                sweep::surfaces::write_scan(&s, out).map_err(|e| format!("{e:#}"))?;
            }
            Ok(s)
        })
        .map_err(err)?;
    crate::engine::scan_dict(py, s)
}

/// Write a Gymnasium return surface as `rlscape surface` writes a plant's: surface.json,
/// surface.safetensors and the figures, from the scores the Python package flew. Grid scores
/// are row-major [Nα·Nβ], snapshot scores one per actor snapshot; J̃_H has no plant here (NaN),
/// and a "failure" is an episode that ended `terminated`. Returns surface.json's text.
#[pyfunction]
#[pyo3(signature = (run_dir, out, directions, grid, reference, seed, half_width, episodes, horizon, grid_scores, snapshot_scores, starts))]
#[allow(clippy::too_many_arguments)]
pub fn write_gym_surface(
    py: Python<'_>,
    run_dir: PathBuf,
    out: PathBuf,
    directions: &str,
    grid: usize,
    reference: &str,
    seed: u64,
    half_width: Option<f64>,
    episodes: usize,
    horizon: usize,
    grid_scores: PyReadonlyArray2<'_, f64>,
    snapshot_scores: PyReadonlyArray2<'_, f64>,
    starts: PyReadonlyArray2<'_, f64>,
) -> PyResult<String> {
    let directions = landscape::DirectionKind::parse(directions)
        .ok_or_else(|| err(format!("directions = {directions:?}")))?;
    let opts = eval::surface::SurfaceOptions {
        plane: landscape::Options {
            directions,
            reference: landscape::Reference::parse(reference).map_err(|e| err(e.0))?,
            grid,
            seed,
            half_width,
            ..Default::default()
        },
        episodes,
        spread: 0.0,
        horizon: Some(horizon),
    };
    let (g, along) = (scores(&grid_scores)?, scores(&snapshot_scores)?);
    let starts = rows(&starts);
    py.detach(|| -> Result<String, String> {
        let run = run::Run::open(&run_dir).map_err(|e| e.to_string())?;
        let plane = landscape::actor_plane(&run, &opts.plane).map_err(|e| e.0)?;
        let (na, nb) = (plane.alpha.len(), plane.beta.len());
        if g.len() != na * nb || along.len() != run.actor.rows {
            return Err(format!(
                "scores: {} grid rows for {na}×{nb} points, {} snapshot rows for {} snapshots",
                g.len(),
                along.len(),
                run.actor.rows
            ));
        }
        let s = eval::surface::assemble(&run, &opts, plane, &g, &along, horizon, starts);
        let critic = landscape::critic_landscape(&run, &opts.plane, &|| {}).ok();
        sweep::surfaces::write_surface(&s, critic.as_ref(), &out).map_err(|e| format!("{e:#}"))?;
        Ok(serde_json::to_string(&s.json).expect("surface serialises"))
    })
    .map_err(err)
}
