//! The analyses of a run, as the commands compute and write them: `landscape`, `views`,
//! `hessian`, `geometry`, `stability`, `robustness`.

use crate::{out_err, run_err};
use numpy::PyArrayMethods;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::{Path, PathBuf};

/// A landscape of the run in `run_dir` (see `rlscape.landscape`): landscape.json's text and
/// the loss grid and plane vectors as arrays; written with its figures into `out` when given.
#[pyfunction]
#[pyo3(name = "landscape", signature = (run_dir, out=None, net="critic", directions="pca", grid=51, reference="final", seed=0, margin=1.25, min_half=1.0, epsilon=0.1, rho=0.25, fit_cells=3.0, precision="run", half_width=None))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn build_landscape<'py>(
    py: Python<'py>,
    run_dir: PathBuf,
    out: Option<PathBuf>,
    net: &str,
    directions: &str,
    grid: usize,
    reference: &str,
    seed: u64,
    margin: f64,
    min_half: f64,
    epsilon: f64,
    rho: f64,
    fit_cells: f64,
    precision: &str,
    half_width: Option<f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let f64 = match precision {
        "run" => false,
        "f64" => true,
        _ => {
            return Err(PyValueError::new_err(format!(
                "precision = {precision:?}: use \"run\" (the networks' own) or \"f64\""
            )))
        }
    };
    let net = run::NetKind::parse(net).ok_or_else(|| {
        PyValueError::new_err(format!("net = {net:?}: use \"critic\" or \"actor\""))
    })?;
    let directions = landscape::DirectionKind::parse(directions).ok_or_else(|| {
        PyValueError::new_err(format!(
            "directions = {directions:?}: use one of {}",
            landscape::DirectionKind::NAMES.join(", ")
        ))
    })?;
    for (name, v) in [
        ("margin", margin),
        ("min_half", min_half),
        ("epsilon", epsilon),
        ("rho", rho),
        ("fit_cells", fit_cells),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(PyValueError::new_err(format!(
                "{name} = {v}: use a positive number"
            )));
        }
    }
    let opts = landscape::Options {
        directions,
        reference: landscape::Reference::parse(reference)
            .map_err(|e| PyValueError::new_err(e.0.replace("--reference", "reference =")))?,
        grid,
        seed,
        margin,
        min_half,
        half_width,
        index: landscape::IndexParams {
            epsilon,
            rho,
            fit_cells,
        },
        f64,
        ..Default::default()
    };
    let l = py
        .detach(|| {
            let l = outputs::landscape(&run_dir, &opts, net, &|| {})?;
            Ok(l)
        })
        .map_err(out_err)?;
    if let Some(out) = &out {
        py.detach(|| staged(out, |d| outputs::write_landscape(&l, d)))?;
    }
    let d = PyDict::new(py);
    let json = serde_json::to_string(&l.json).expect("landscape serialises");
    d.set_item("json", json)?;
    d.set_item(
        "seconds",
        serde_json::to_string(&l.seconds).expect("seconds serialise"),
    )?;
    let (na, nb) = (l.json.alpha.len(), l.json.beta.len());
    d.set_item(
        "loss",
        numpy::PyArray1::from_vec(py, l.loss).reshape([na, nb])?,
    )?;
    d.set_item("center", numpy::PyArray1::from_vec(py, l.center))?;
    d.set_item("delta", numpy::PyArray1::from_vec(py, l.delta))?;
    d.set_item("eta", numpy::PyArray1::from_vec(py, l.eta))?;
    Ok(d)
}

/// The views of the run in `run_dir` as views.json's text; written with their figures into
/// `out` when given.
#[pyfunction]
#[pyo3(signature = (run_dir, out=None, window=500, saturation=0.98))]
pub(crate) fn views(
    py: Python<'_>,
    run_dir: PathBuf,
    out: Option<PathBuf>,
    window: usize,
    saturation: f64,
) -> PyResult<String> {
    py.detach(|| {
        let (v, dt) = outputs::views::compute(&run_dir, window, saturation).map_err(out_err)?;
        if let Some(out) = &out {
            staged(out, |d| outputs::views::write(&v, d, dt))?;
        }
        Ok(serde_json::to_string(&v).expect("views serialise"))
    })
}

/// A library message as Python's: the command's flags among `params` (`--tau 2: ...`,
/// `--hessian-every`) named as the function's parameters (`tau = 2: ...`, `hessian_every`);
/// other flags (`--set ...` in a hint) stay as they are.
pub(crate) fn param_msg(m: &str, params: &[&str]) -> String {
    let mut out = String::with_capacity(m.len());
    let mut rest = m;
    while let Some(k) = rest.find("--") {
        out.push_str(&rest[..k]);
        let after = &rest[k + 2..];
        let n = after
            .find(|c: char| !(c.is_ascii_lowercase() || c.is_ascii_digit() || c == '-'))
            .unwrap_or(after.len());
        let name = after[..n].replace('-', "_");
        if !params.contains(&name.as_str()) {
            out.push_str("--");
            rest = after;
            continue;
        }
        out.push_str(&name);
        rest = &after[n..];
        if let Some(r) = rest.strip_prefix(' ') {
            out.push_str(" = ");
            rest = r;
        }
    }
    out.push_str(rest);
    out
}

/// Bad input: a ValueError with the library's message in the function's parameters.
pub(crate) fn input_err(m: &str, params: &[&str]) -> PyErr {
    PyValueError::new_err(param_msg(m, params))
}

const HESSIAN: &[&str] = &[
    "net",
    "reference",
    "snapshot",
    "top",
    "bottom",
    "method",
    "max_steps",
    "trace_samples",
    "density_vectors",
    "density_steps",
    "seed",
];
const GEOMETRY: &[&str] = &["reference", "tau", "delta", "hessian_every"];
const STABILITY: &[&str] = &["landscape"];
const ROBUSTNESS: &[&str] = &["plants", "sizes", "attitude", "horizon", "seed"];

/// Writes `out` as the commands do (`sweep::staged`): into a hidden sibling first, then moved
/// in, so a failure on the way leaves `out` as it was.
pub(crate) fn staged(
    out: &Path,
    write: impl FnOnce(&Path) -> Result<(), outputs::Error>,
) -> PyResult<()> {
    sweep::staged(out, |d| {
        write(d).map_err(|e| match e {
            outputs::Error::Input(m) => sweep::usage(m),
            // a file that cannot be written stays an OSError
            outputs::Error::Output(m) => anyhow::anyhow!(m),
        })
    })
    .map_err(|e| crate::engine::engine_err(e, &["out"]))
}

/// The run in `dir`, opened as the commands open it.
pub(crate) fn open_run(dir: &Path) -> PyResult<run::Run> {
    run::Run::open(dir).map_err(run_err)
}

/// `out`, when given, must be a directory or not exist yet.
pub(crate) fn check_out(out: &Option<PathBuf>) -> PyResult<()> {
    match out {
        Some(o) if o.exists() && !o.is_dir() => Err(PyValueError::new_err(format!(
            "out = {}: is a file; give a directory",
            o.display()
        ))),
        _ => Ok(()),
    }
}

/// The reference label `s` (final, step-N, episode-N), checked.
pub(crate) fn reference_of(s: &str) -> PyResult<landscape::Reference> {
    landscape::Reference::parse(s).map_err(|e| input_err(&e.0, &["reference"]))
}

/// `rlscape.hessian`: the spectrum of a run's critic match loss or actor loss at one snapshot,
/// as `rlscape hessian` computes it: hessian.json's text and the seconds of its three steps;
/// hessian.json and the figures written into `out` when given.
#[pyfunction]
#[pyo3(signature = (run_dir, out=None, net="critic", reference="final", snapshot=None, top=20, bottom=5, method="auto", max_steps=None, trace_samples=50, density_vectors=4, density_steps=80, seed=0))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn hessian<'py>(
    py: Python<'py>,
    run_dir: PathBuf,
    out: Option<PathBuf>,
    net: &str,
    reference: &str,
    snapshot: Option<usize>,
    top: usize,
    bottom: usize,
    method: &str,
    max_steps: Option<usize>,
    trace_samples: usize,
    density_vectors: usize,
    density_steps: usize,
    seed: u64,
) -> PyResult<Bound<'py, PyDict>> {
    let target = run::NetKind::parse(net).ok_or_else(|| {
        PyValueError::new_err(format!("net = {net:?}: use \"critic\" or \"actor\""))
    })?;
    let exact = match method {
        "auto" => None,
        "exact" => Some(true),
        "lanczos" => Some(false),
        _ => {
            return Err(PyValueError::new_err(format!(
                "method = {method:?}: use \"auto\", \"exact\" or \"lanczos\""
            )))
        }
    };
    let o = landscape::hessian::Options {
        target,
        reference: reference_of(reference)?,
        snapshot,
        top,
        bottom,
        exact,
        max_steps,
        trace_samples,
        density_vectors,
        density_steps,
        seed,
        memory: run::limits::memory_budget(),
    };
    check_out(&out)?;
    let h = py.detach(|| -> PyResult<_> {
        let r = open_run(&run_dir)?;
        let h = landscape::hessian::analyse(&r, &o).map_err(|e| input_err(&e.0, HESSIAN))?;
        if let Some(out) = &out {
            staged(out, |d| outputs::plots::write_hessian(&h, d))?;
        }
        Ok(h)
    })?;
    let d = PyDict::new(py);
    d.set_item(
        "json",
        serde_json::to_string(&h).expect("hessian serialises"),
    )?;
    let [extremes, trace, density] = h.seconds;
    let s = PyDict::new(py);
    s.set_item("extremes", extremes)?;
    s.set_item("trace", trace)?;
    s.set_item("density", density)?;
    d.set_item("seconds", s)?;
    Ok(d)
}

/// `rlscape.geometry`: plasticity over training (dormant neurons, srank, drift, layer norms,
/// the critic's curvature) as `rlscape geometry` computes it, geometry.json's text; written
/// with geometry.csv and the figure into `out` when given.
#[pyfunction]
#[pyo3(signature = (run_dir, out=None, reference="final", tau=0.025, delta=0.01, hessian_every=None))]
pub(crate) fn geometry(
    py: Python<'_>,
    run_dir: PathBuf,
    out: Option<PathBuf>,
    reference: &str,
    tau: f64,
    delta: f64,
    hessian_every: Option<usize>,
) -> PyResult<String> {
    let label = reference_of(reference)?.label();
    check_out(&out)?;
    py.detach(|| {
        let r = open_run(&run_dir)?;
        let g =
            dynamics::plasticity::plasticity_with(&r, &label, tau, delta, hessian_every, &|| {})
                .map_err(|e| input_err(&e.0, GEOMETRY))?;
        if let Some(out) = &out {
            staged(out, |d| outputs::plots::write_geometry(&g, d))?;
        }
        Ok(serde_json::to_string(&g).expect("geometry serialises"))
    })
}

/// `rlscape.stability`: every snapshot's closed loop linearised at the target, as `rlscape
/// stability` computes it, stability.json's text; written with stability.csv and the figure
/// (the indices of the landscapes in `landscape` beside it) into `out` when given.
#[pyfunction]
#[pyo3(signature = (run_dir, out=None, landscape=vec![]))]
pub(crate) fn stability(
    py: Python<'_>,
    run_dir: PathBuf,
    out: Option<PathBuf>,
    landscape: Vec<PathBuf>,
) -> PyResult<String> {
    check_out(&out)?;
    py.detach(|| {
        let r = open_run(&run_dir)?;
        let lands = landscape
            .iter()
            .map(|d| landscape::Landscape::read(d).map_err(|e| input_err(&e.0, STABILITY)))
            .collect::<PyResult<Vec<_>>>()?;
        let s = eval::stability::stability(&r).map_err(|e| input_err(&e.0, STABILITY))?;
        if let Some(out) = &out {
            staged(out, |d| outputs::plots::write_stability(&s, &lands, d))?;
        }
        Ok(serde_json::to_string(&s).expect("stability serialises"))
    })
}

/// `rlscape.robustness`: the final policy flown on `plants` perturbed spacecraft at each size,
/// as `rlscape robustness` computes it: robustness.json's text and, per size and plant, the
/// inertia [S, N, 3, 3], J̃_H and success [S, N]; written with robustness.safetensors and the
/// figure into `out` when given.
#[pyfunction]
#[pyo3(signature = (run_dir, out=None, plants=256, sizes=vec![0.0, 5.0, 10.0, 20.0, 40.0], attitude=0.0, horizon=None, seed=0))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn robustness<'py>(
    py: Python<'py>,
    run_dir: PathBuf,
    out: Option<PathBuf>,
    plants: usize,
    sizes: Vec<f64>,
    attitude: f64,
    horizon: Option<usize>,
    seed: u64,
) -> PyResult<Bound<'py, PyDict>> {
    if horizon == Some(0) {
        return Err(PyValueError::new_err("horizon = 0: give at least one step"));
    }
    let opts = eval::robustness::RobustnessOptions {
        plants,
        sizes,
        attitude_deg: attitude,
        seed,
        horizon,
    };
    check_out(&out)?;
    let rb = py.detach(|| -> PyResult<_> {
        let r = open_run(&run_dir)?;
        let rb = eval::robustness::robustness(&r, &opts, &|| {})
            .map_err(|e| input_err(&e.0, ROBUSTNESS))?;
        if let Some(out) = &out {
            staged(out, |d| {
                rb.write(d).map_err(|e| outputs::Error::Output(e.0))?;
                outputs::plots::robustness(&rb.json, d)
            })?;
        }
        Ok(rb)
    })?;
    let (s, n) = (rb.json.sizes.len(), rb.json.plants);
    let d = PyDict::new(py);
    d.set_item(
        "json",
        serde_json::to_string(&rb.json).expect("robustness serialises"),
    )?;
    d.set_item(
        "inertia",
        numpy::PyArray1::from_vec(py, rb.inertia).reshape([s, n, 3, 3])?,
    )?;
    d.set_item(
        "j_tilde_h",
        numpy::PyArray1::from_vec(py, rb.j_tilde_h).reshape([s, n])?,
    )?;
    d.set_item(
        "success",
        numpy::PyArray1::from_vec(py, rb.success).reshape([s, n])?,
    )?;
    Ok(d)
}
