//! The commands whose work is the engine's (`sweep` crate): `surface` and its gradient scan on
//! rlscape's plants, `report` and `sweep` — called as the binary calls them, so a Python call
//! with `out=` writes the command's files byte for byte, staged as the command stages them.

use crate::analyses::input_err;
use pyo3::exceptions::{PyKeyboardInterrupt, PyOSError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::PathBuf;
use std::sync::atomic::Ordering;

/// An engine error as Python's: bad input (the command would exit 2) a ValueError with the
/// command's line in the function's parameters, an interruption KeyboardInterrupt, anything
/// else (a file that cannot be written) OSError.
pub(crate) fn engine_err(e: anyhow::Error, params: &[&str]) -> PyErr {
    let line = format!("{e:#}").replace('\n', " ");
    if e.downcast_ref::<sweep::UsageError>().is_some() {
        input_err(&line, params)
    } else if e.downcast_ref::<sweep::Interrupted>().is_some() {
        PyKeyboardInterrupt::new_err(line)
    } else {
        PyOSError::new_err(line)
    }
}

const SURFACE: &[&str] = &[
    "grid",
    "episodes",
    "horizon",
    "spread",
    "seed",
    "max_step",
    "reference",
    "directions",
    "out",
];

/// `SurfaceOptions` from the Python arguments, named as `rlscape surface`'s flags are.
#[allow(clippy::too_many_arguments)]
pub(crate) fn surface_options(
    directions: &str,
    reference: &str,
    grid: usize,
    seed: u64,
    half_width: Option<f64>,
    episodes: usize,
    spread: f64,
    horizon: Option<usize>,
) -> PyResult<eval::surface::SurfaceOptions> {
    let directions = landscape::DirectionKind::parse(directions).ok_or_else(|| {
        input_err(
            &format!(
                "directions = {directions:?}: use one of {}",
                landscape::DirectionKind::NAMES.join(", ")
            ),
            SURFACE,
        )
    })?;
    Ok(eval::surface::SurfaceOptions {
        plane: landscape::Options {
            directions,
            reference: crate::analyses::reference_of(reference)?,
            grid,
            seed,
            half_width,
            ..Default::default()
        },
        episodes,
        spread,
        horizon,
    })
}

/// Runs `f` (the engine's work) with the GIL released, while this thread watches for Ctrl-C:
/// a KeyboardInterrupt asks the engine to stop at its next boundary ([`sweep::train::STOP`],
/// the flag its own handler would set), and once it has, it is raised here.
fn interruptible<T: Send>(
    py: Python<'_>,
    f: impl FnOnce() -> anyhow::Result<T> + Send,
) -> PyResult<anyhow::Result<T>> {
    let stop = &sweep::train::STOP;
    stop.store(false, Ordering::Relaxed);
    let mut interrupt = None;
    let r = std::thread::scope(|s| {
        let h = s.spawn(f);
        while !h.is_finished() {
            py.detach(|| std::thread::sleep(std::time::Duration::from_millis(50)));
            if interrupt.is_none() {
                if let Err(e) = py.check_signals() {
                    stop.store(true, Ordering::Relaxed);
                    interrupt = Some(e);
                }
            }
        }
        h.join()
            .unwrap_or_else(|_| Err(anyhow::anyhow!("the engine's work panicked")))
    });
    stop.store(false, Ordering::Relaxed);
    match (interrupt, r) {
        // the engine's own word on what was cut off and how to finish it
        (Some(_), Err(e)) if e.downcast_ref::<sweep::Interrupted>().is_some() => {
            Err(PyKeyboardInterrupt::new_err(e.to_string()))
        }
        (Some(e), _) => Err(e),
        (None, r) => Ok(r),
    }
}

/// `rlscape.surface` on a run with one of rlscape's plants, as `rlscape surface` computes it:
/// surface.json's text and the grids; written with its figures into `out` when given.
#[pyfunction]
#[pyo3(signature = (run_dir, out=None, directions="pca", reference="final", grid=31, episodes=8, horizon=None, spread=0.05, seed=0, half_width=None))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn plant_surface<'py>(
    py: Python<'py>,
    run_dir: PathBuf,
    out: Option<PathBuf>,
    directions: &str,
    reference: &str,
    grid: usize,
    episodes: usize,
    horizon: Option<usize>,
    spread: f64,
    seed: u64,
    half_width: Option<f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let opts = surface_options(
        directions, reference, grid, seed, half_width, episodes, spread, horizon,
    )?;
    let (s, line) = interruptible(py, || {
        sweep::surfaces::surface(&run_dir, out.as_deref(), &opts, false)
    })?
    .map_err(|e| engine_err(e, SURFACE))?;
    let (na, nb) = (s.json.alpha.len(), s.json.beta.len());
    let d = PyDict::new(py);
    d.set_item(
        "json",
        serde_json::to_string(&s.json).expect("surface serialises"),
    )?;
    d.set_item("line", line)?;
    let grid = |v: Vec<f64>| numpy::PyArray1::from_vec(py, v).reshape([na, nb]);
    use numpy::PyArrayMethods;
    d.set_item("mean_return", grid(s.mean_return)?)?;
    d.set_item("j_tilde_h", grid(s.j_tilde_h)?)?;
    d.set_item("failure_rate", grid(s.failure_rate)?)?;
    if let Some(l) = s.actor_loss {
        d.set_item("actor_loss", grid(l)?)?;
    }
    d.set_item("center", numpy::PyArray1::from_vec(py, s.center))?;
    d.set_item("delta", numpy::PyArray1::from_vec(py, s.delta))?;
    d.set_item("eta", numpy::PyArray1::from_vec(py, s.eta))?;
    Ok(d)
}

/// A scan's dict: scan.json's text and its grids [snapshot, step].
pub(crate) fn scan_dict<'py>(py: Python<'py>, s: eval::scan::Scan) -> PyResult<Bound<'py, PyDict>> {
    use numpy::PyArrayMethods;
    let (nk, ns) = (s.json.snapshots.len(), s.json.steps.len());
    let d = PyDict::new(py);
    d.set_item(
        "json",
        serde_json::to_string(&s.json).expect("scan serialises"),
    )?;
    let grid = |v: Vec<f64>| numpy::PyArray1::from_vec(py, v).reshape([nk, ns]);
    d.set_item("mean_return", grid(s.mean_return)?)?;
    d.set_item("j_tilde_h", grid(s.j_tilde_h)?)?;
    d.set_item("failure_rate", grid(s.failure_rate)?)?;
    Ok(d)
}

/// `rlscape.scan` on a run with one of rlscape's plants, as `rlscape surface --scan gradient`
/// computes it; written with its figure into `out` when given.
#[pyfunction]
#[pyo3(signature = (run_dir, out=None, reference="final", grid=31, max_step=1.0, episodes=8, horizon=None, spread=0.05, seed=0))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn plant_scan<'py>(
    py: Python<'py>,
    run_dir: PathBuf,
    out: Option<PathBuf>,
    reference: &str,
    grid: usize,
    max_step: f64,
    episodes: usize,
    horizon: Option<usize>,
    spread: f64,
    seed: u64,
) -> PyResult<Bound<'py, PyDict>> {
    let opts = surface_options(
        "pca", reference, grid, seed, None, episodes, spread, horizon,
    )?;
    let (s, _) = interruptible(py, || {
        sweep::surfaces::scan(&run_dir, out.as_deref(), &opts, max_step, false)
    })?
    .map_err(|e| engine_err(e, SURFACE))?;
    scan_dict(py, s)
}

/// `rlscape.report`: the offline page of `runs` into `out`, or of one sweep directory (into
/// `out`, by default SWEEP_DIR/report), as `rlscape report` writes it; the movies' (a sweep's
/// run pages') paths, then the page's.
#[pyfunction]
#[pyo3(signature = (runs, out=None, grid=None, gif=false))]
pub(crate) fn report(
    py: Python<'_>,
    runs: Vec<PathBuf>,
    out: Option<PathBuf>,
    grid: Option<usize>,
    gif: bool,
) -> PyResult<(Vec<PathBuf>, PathBuf)> {
    if runs.is_empty() {
        return Err(input_err("runs: give at least one run directory", &[]));
    }
    interruptible(py, || {
        sweep::report(&runs, out.as_deref(), grid, gif, &|_| {})
    })?
    .map_err(|e| engine_err(e, &["grid", "out", "gif"]))
}

/// `rlscape.sweep`: the plan at `plan` run into `out` (every run trained and analysed, then
/// merged: sweep.csv, sweep.json, stats.md), as `rlscape sweep PLAN --out DIR` runs it.
#[pyfunction]
#[pyo3(name = "sweep", signature = (plan, out, jobs=None, shard=None, resume=false))]
pub(crate) fn run_sweep(
    py: Python<'_>,
    plan: PathBuf,
    out: PathBuf,
    jobs: Option<usize>,
    shard: Option<String>,
    resume: bool,
) -> PyResult<()> {
    interruptible(py, || {
        sweep::sweep(&plan, &out, jobs, shard.as_deref(), resume)
    })?
    .map_err(|e| engine_err(e, &["jobs", "shard", "resume", "out"]))
}
