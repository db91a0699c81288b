//! `rlscape._rlscape`, the extension module of the `rlscape` Python package (python/). Every
//! computation is the Rust crates': runs are read and written by `run`, landscapes and views
//! built and drawn by `landscape` and `outputs`. This module only converts: numpy arrays in and
//! out, JSON for manifests, headers and results, and errors into Python exceptions — input the
//! caller must fix raises `ValueError`, a file that cannot be read or written `OSError`. No Rust
//! panic is meant to reach Python: every input is checked before it is used.

mod policies;

use numpy::{
    Element, IxDyn, PyArrayDyn, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods,
};
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use run::{RunError, Stored};
use std::path::{Path, PathBuf};

fn run_err(e: RunError) -> PyErr {
    match e {
        RunError::File { .. } => PyValueError::new_err(e.to_string()),
        RunError::Io { .. } => PyOSError::new_err(e.to_string()),
    }
}

fn out_err(e: outputs::Error) -> PyErr {
    match e {
        outputs::Error::Input(m) => PyValueError::new_err(m),
        outputs::Error::Output(m) => PyOSError::new_err(m),
    }
}

/// A numpy array of `shape` filled from little-endian `data`, `size` bytes per value.
fn array<'py, T: Element + Copy>(
    py: Python<'py>,
    shape: &[usize],
    data: &[u8],
    size: usize,
    from: impl Fn(&[u8]) -> T,
) -> Bound<'py, PyArrayDyn<T>> {
    let a = PyArrayDyn::<T>::zeros(py, IxDyn(shape), false);
    // a new array is contiguous and nobody else holds it
    let dst = unsafe { a.as_slice_mut() }.expect("a new array is contiguous");
    for (d, c) in dst.iter_mut().zip(data.chunks_exact(size)) {
        *d = from(c);
    }
    a
}

/// Every tensor `read` visits (those of the file at `path`, or a run's appended snapshots) as
/// numpy arrays of their stored type, each cut to its first `rows` rows when given (a snapshot
/// file may be a checkpoint ahead of the manifest).
fn tensors<'py>(
    py: Python<'py>,
    path: &Path,
    rows: Option<usize>,
    read: impl FnOnce(&mut run::Visit) -> Result<(), RunError>,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let mut failed = None;
    read(&mut |name, stored, shape, data| {
        let mut shape = shape.to_vec();
        let size = stored.size();
        let mut data = data;
        if let Some(n) = rows {
            if shape.first().is_none_or(|&r| r < n) {
                return Err(RunError::File {
                    path: path.display().to_string(),
                    message: format!(
                        "tensor `{name}` has shape {shape:?}; run.json says {n} snapshots"
                    ),
                });
            }
            shape[0] = n;
            let width: usize = shape[1..].iter().product();
            data = &data[..n * width * size];
        }
        let a = match stored {
            Stored::F32 => array(py, &shape, data, 4, |c| {
                f32::from_le_bytes(c.try_into().unwrap())
            })
            .into_any(),
            Stored::F64 => array(py, &shape, data, 8, |c| {
                f64::from_le_bytes(c.try_into().unwrap())
            })
            .into_any(),
            Stored::I64 => array(py, &shape, data, 8, |c| {
                i64::from_le_bytes(c.try_into().unwrap())
            })
            .into_any(),
        };
        if let Err(e) = d.set_item(name, a) {
            failed.get_or_insert(e);
        }
        Ok(())
    })
    .map_err(run_err)?;
    match failed {
        Some(e) => Err(e),
        None => Ok(d),
    }
}

/// A named column of CSV rows.
type Column<R, T> = (&'static str, fn(&R) -> T);

/// Columns of CSV rows: name → float64 array (step and episode int64).
fn columns<'py, R>(
    py: Python<'py>,
    rows: &[R],
    cols: &[Column<R, f64>],
    ints: &[Column<R, i64>],
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (name, f) in ints {
        let v: Vec<i64> = rows.iter().map(f).collect();
        d.set_item(*name, numpy::PyArray1::from_vec(py, v))?;
    }
    for (name, f) in cols {
        let v: Vec<f64> = rows.iter().map(f).collect();
        d.set_item(*name, numpy::PyArray1::from_vec(py, v))?;
    }
    Ok(d)
}

/// The run in `dir`: its manifest (JSON text, with the analysis section of a /1 run derived)
/// and every tensor and log column as numpy arrays, in their stored types.
#[pyfunction]
fn load_run<'py>(py: Python<'py>, dir: PathBuf) -> PyResult<Bound<'py, PyDict>> {
    let manifest = run::read_manifest(&dir).map_err(run_err)?;
    let n = manifest.snapshots as usize;
    if n == 0 {
        return Err(PyValueError::new_err(format!(
            "{}: the run recorded no snapshot yet",
            dir.join("snapshots.safetensors").display()
        )));
    }
    let out = PyDict::new(py);
    let snaps = tensors(py, &dir.join("snapshots.safetensors"), Some(n), |v| {
        run::visit_snapshots(&dir, &manifest, |_| true, v)
    })?;
    for name in manifest.analysis.snapshots.keys() {
        if !snaps.contains(name)? {
            return Err(PyValueError::new_err(format!(
                "{}: has no tensor `{name}`, which run.json's analysis names",
                dir.join("snapshots.safetensors").display()
            )));
        }
    }
    out.set_item("snapshots", snaps)?;
    let refs = PyDict::new(py);
    for label in &manifest.references {
        let p = dir.join("reference").join(format!("{label}.safetensors"));
        // earlier writers named `final` before writing it: a kill in between left it missing
        if p.exists() {
            refs.set_item(label, tensors(py, &p, None, |v| run::read_tensors(&p, v))?)?;
        }
    }
    out.set_item("references", refs)?;
    let mut found = false;
    let trace = tensors(py, &dir.join("trace.safetensors"), None, |v| {
        found = run::visit_trace(&dir, &manifest, v)?;
        Ok(())
    })?;
    if found {
        out.set_item("trace", trace)?;
    } else {
        out.set_item("trace", py.None())?;
    }
    let steps = run::read_steps(&dir, &manifest).map_err(run_err)?;
    let m = manifest.analysis.action.dim();
    let sd = columns(
        py,
        &steps,
        &[
            ("td_error", |r| r.td_error),
            ("critic_loss", |r| r.critic_loss),
            ("actor_signal", |r| r.actor_signal),
            ("cost", |r| r.cost),
        ],
        &[
            ("step", |r| r.step as i64),
            ("episode", |r| r.episode as i64),
        ],
    )?;
    let mut u = Vec::with_capacity(steps.len() * m);
    for r in &steps {
        u.extend_from_slice(&r.action);
    }
    sd.set_item(
        "action",
        numpy::PyArray1::from_vec(py, u).reshape([steps.len(), m])?,
    )?;
    out.set_item("steps", sd)?;
    let eps = run::read_episodes(&dir, &manifest).map_err(run_err)?;
    out.set_item(
        "episodes",
        columns(
            py,
            &eps,
            &[
                ("return", |r| r.ret),
                ("failed", |r| f64::from(u8::from(r.failed))),
                ("critic_lr", |r| r.critic_lr),
            ],
            &[
                ("episode", |r| r.episode as i64),
                ("steps", |r| r.steps as i64),
            ],
        )?,
    )?;
    out.set_item(
        "manifest",
        serde_json::to_string(&manifest).expect("manifest serialises"),
    )?;
    Ok(out)
}

/// A landscape of the run in `run_dir` (see `rlscape.landscape`): landscape.json's text and
/// the loss grid and plane vectors as arrays; written with its figures into `out` when given.
#[pyfunction]
#[pyo3(name = "landscape", signature = (run_dir, out=None, net="critic", directions="pca", grid=51, reference="final", seed=0, margin=1.25, min_half=1.0, epsilon=0.1, rho=0.25, fit_cells=3.0, precision="run", half_width=None))]
#[allow(clippy::too_many_arguments)]
fn build_landscape<'py>(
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
            if let Some(out) = &out {
                outputs::write_landscape(&l, out)?;
            }
            Ok(l)
        })
        .map_err(out_err)?;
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
fn views(
    py: Python<'_>,
    run_dir: PathBuf,
    out: Option<PathBuf>,
    window: usize,
    saturation: f64,
) -> PyResult<String> {
    py.detach(|| {
        let (v, dt) = outputs::views::compute(&run_dir, window, saturation)?;
        if let Some(out) = &out {
            outputs::views::write(&v, out, dt)?;
        }
        Ok(serde_json::to_string(&v).expect("views serialise"))
    })
    .map_err(out_err)
}

/// A library message as Python's: the command's flags among `params` (`--tau 2: ...`,
/// `--hessian-every`) named as the function's parameters (`tau = 2: ...`, `hessian_every`);
/// other flags (`--set ...` in a hint) stay as they are.
fn param_msg(m: &str, params: &[&str]) -> String {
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
fn input_err(m: &str, params: &[&str]) -> PyErr {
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

/// The run in `dir`, opened as the commands open it.
fn open_run(dir: &Path) -> PyResult<run::Run> {
    run::Run::open(dir).map_err(run_err)
}

/// `out`, when given, must be a directory or not exist yet.
fn check_out(out: &Option<PathBuf>) -> PyResult<()> {
    match out {
        Some(o) if o.exists() && !o.is_dir() => Err(PyValueError::new_err(format!(
            "out = {}: is a file; give a directory",
            o.display()
        ))),
        _ => Ok(()),
    }
}

/// The reference label `s` (final, step-N, episode-N), checked.
fn reference_of(s: &str) -> PyResult<landscape::Reference> {
    landscape::Reference::parse(s).map_err(|e| input_err(&e.0, &["reference"]))
}

/// `rlscape.hessian`: the spectrum of a run's critic match loss or actor loss at one snapshot,
/// as `rlscape hessian` computes it: hessian.json's text and the seconds of its three steps;
/// hessian.json and the figures written into `out` when given.
#[pyfunction]
#[pyo3(signature = (run_dir, out=None, net="critic", reference="final", snapshot=None, top=20, bottom=5, method="auto", max_steps=None, trace_samples=50, density_vectors=4, density_steps=80, seed=0))]
#[allow(clippy::too_many_arguments)]
fn hessian<'py>(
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
            outputs::plots::write_hessian(&h, out).map_err(out_err)?;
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
fn geometry(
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
            outputs::plots::write_geometry(&g, out).map_err(out_err)?;
        }
        Ok(serde_json::to_string(&g).expect("geometry serialises"))
    })
}

/// `rlscape.stability`: every snapshot's closed loop linearised at the target, as `rlscape
/// stability` computes it, stability.json's text; written with stability.csv and the figure
/// (the indices of the landscapes in `landscape` beside it) into `out` when given.
#[pyfunction]
#[pyo3(signature = (run_dir, out=None, landscape=vec![]))]
fn stability(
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
            outputs::plots::write_stability(&s, &lands, out).map_err(out_err)?;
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
fn robustness<'py>(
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
            rb.write(out).map_err(|e| PyOSError::new_err(e.0))?;
            outputs::plots::robustness(&rb.json, out).map_err(out_err)?;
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

/// A float32 or float64 array as f64 values (float32 widened exactly), its shape checked:
/// `width` Some(w) wants [rows, w] (or [rows] when w = 1), None a 1-D array. Returns the
/// values and the row count. Errors name the tensor and say what to pass.
fn shaped(name: &str, a: &Bound<'_, PyAny>, width: Option<usize>) -> PyResult<(Vec<f64>, usize)> {
    let (vals, shape): (Vec<f64>, Vec<usize>) =
        if let Ok(x) = a.extract::<PyReadonlyArrayDyn<f64>>() {
            (x.as_array().iter().copied().collect(), x.shape().to_vec())
        } else if let Ok(x) = a.extract::<PyReadonlyArrayDyn<f32>>() {
            (
                x.as_array().iter().map(|&v| v as f64).collect(),
                x.shape().to_vec(),
            )
        } else {
            let what = match a.getattr("dtype") {
                Ok(d) => format!("an array of dtype {d}"),
                Err(_) => format!(
                    "a {}",
                    a.get_type().name().map_or("?".into(), |n| n.to_string())
                ),
            };
            return Err(PyValueError::new_err(format!(
                "`{name}` is {what}; pass a float32 or float64 numpy array"
            )));
        };
    let ok = match (width, shape.as_slice()) {
        (None, [_]) => true,
        (Some(1), [_]) => true,
        (Some(w), [_, c]) => *c == w,
        _ => false,
    };
    if !ok {
        let want = match width {
            None => "a 1-D array".to_string(),
            Some(1) => "(M,) or (M, 1)".to_string(),
            Some(w) => format!("(M, {w})"),
        };
        return Err(PyValueError::new_err(format!(
            "`{name}` has shape {shape:?}; expected {want}"
        )));
    }
    Ok((vals, shape.first().copied().unwrap_or(0)))
}

/// A 1-D float array's values.
fn values(name: &str, a: &Bound<'_, PyAny>) -> PyResult<Vec<f64>> {
    Ok(shaped(name, a, None)?.0)
}

/// The run writer behind `rlscape.Recorder`: `run::RunWriter`, with every array checked.
#[pyclass(module = "rlscape._rlscape")]
struct Writer {
    inner: Option<run::RunWriter>,
    dir: PathBuf,
}

impl Writer {
    fn writer(&mut self) -> PyResult<&mut run::RunWriter> {
        self.inner.as_mut().ok_or_else(|| {
            PyValueError::new_err(format!(
                "{}: the recorder is closed; open a new one for another run",
                self.dir.display()
            ))
        })
    }
}

#[pymethods]
impl Writer {
    /// Create the run directory `out` with the manifest `header` (JSON of `run::Header`).
    #[new]
    fn new(out: PathBuf, header: &str) -> PyResult<Self> {
        let h: run::Header = serde_json::from_str(header)
            .map_err(|e| PyValueError::new_err(format!("run header: {e}")))?;
        if out.exists() && !out.is_dir() {
            return Err(PyValueError::new_err(format!(
                "{}: is a file; `out` must be a directory for the run",
                out.display()
            )));
        }
        let w = run::RunWriter::create(&out, h).map_err(run_err)?;
        Ok(Writer {
            inner: Some(w),
            dir: out,
        })
    }

    /// One snapshot row {tensor name: 1-D array}, then a checkpoint (so a killed process
    /// leaves it readable).
    fn snapshot(&mut self, step: u64, episode: u64, tensors: &Bound<'_, PyDict>) -> PyResult<()> {
        let mut rows = vec![];
        for (k, v) in tensors.iter() {
            let name: String = k.extract()?;
            let vals = values(&name, &v)?;
            rows.push((name, vals));
        }
        let row: Vec<(&str, &[f64])> = rows.iter().map(|(n, v)| (n.as_str(), &v[..])).collect();
        let w = self.writer()?;
        w.snapshot(step, episode, &row).map_err(run_err)?;
        w.checkpoint().map_err(run_err)
    }

    /// A reference batch `label` (final, step-N or episode-N) from {tensor: array}: states
    /// [M, n], actions [M, m], rewards or costs [M], next_states [M, n], next_actions [M, m],
    /// dones [M], td_targets [M], optional next_noise [M, m], and a rollout buffer's old_values,
    /// old_log_probs, advantages, returns, episode_starts [M] (all five or none); every value
    /// finite.
    #[pyo3(signature = (label, batch, step=None, episode=None))]
    fn reference(
        &mut self,
        label: &str,
        batch: &Bound<'_, PyDict>,
        step: Option<u64>,
        episode: Option<u64>,
    ) -> PyResult<()> {
        if landscape::Reference::parse(label).is_err() {
            return Err(PyValueError::new_err(format!(
                "reference label {label:?}: use \"final\", \"step-N\" or \"episode-N\""
            )));
        }
        let w = self.writer()?;
        let a = &w.manifest().analysis;
        let signal = a.signal.tensor_name();
        let (n, m) = (a.state_dim, a.action.dim());
        let mut rows = None;
        let mut get = |name: &str, width: usize| -> PyResult<Vec<f64>> {
            let v = batch.get_item(name)?.ok_or_else(|| {
                PyValueError::new_err(format!(
                    "reference `{label}`: no tensor `{name}` (the batch needs states, actions, {signal}, next_states, next_actions, dones, td_targets)"
                ))
            })?;
            let (v, r) = shaped(name, &v, Some(width))?;
            if *rows.get_or_insert(r) != r {
                return Err(PyValueError::new_err(format!(
                    "reference `{label}`: tensor `{name}` has {r} rows; `states` has {}",
                    rows.unwrap_or(0)
                )));
            }
            if let Some(k) = v.iter().position(|x| !x.is_finite()) {
                return Err(PyValueError::new_err(format!(
                    "reference `{label}`: tensor `{name}` has a non-finite value ({}) at index {k}; a reference batch must be finite",
                    v[k]
                )));
            }
            Ok(v)
        };
        let given = run::Rollout::TENSORS
            .iter()
            .filter(|t| batch.contains(**t).unwrap_or(false))
            .count();
        if given != 0 && given != run::Rollout::TENSORS.len() {
            return Err(PyValueError::new_err(format!(
                "reference `{label}`: a rollout batch gives all of {} (this one gives {given} of them)",
                run::Rollout::TENSORS.join(", ")
            )));
        }
        let rollout = if given == 0 {
            None
        } else {
            Some(run::Rollout {
                old_values: get("old_values", 1)?,
                old_log_probs: get("old_log_probs", 1)?,
                advantages: get("advantages", 1)?,
                returns: get("returns", 1)?,
                episode_starts: get("episode_starts", 1)?,
            })
        };
        let b = run::ReferenceBatch {
            rollout,
            state_dim: n,
            action_dim: m,
            states: get("states", n)?,
            actions: get("actions", m)?,
            costs: get(signal, 1)?,
            next_states: get("next_states", n)?,
            next_actions: get("next_actions", m)?,
            dones: get("dones", 1)?,
            td_targets: get("td_targets", 1)?,
            episode,
            step,
            next_noise: match batch.get_item("next_noise")? {
                Some(_) => get("next_noise", m)?,
                None => vec![],
            },
        };
        w.reference(label, &b).map_err(run_err)
    }

    /// One row of the step log.
    #[allow(clippy::too_many_arguments)]
    fn log_step(
        &mut self,
        step: u64,
        episode: u64,
        td_error: f64,
        critic_loss: f64,
        actor_signal: f64,
        cost: f64,
        action: Vec<f64>,
    ) -> PyResult<()> {
        self.writer()?
            .log_step(
                step,
                episode,
                td_error,
                critic_loss,
                actor_signal,
                cost,
                &action,
            )
            .map_err(run_err)
    }

    /// One row of episodes.csv.
    fn log_episode(
        &mut self,
        episode: u64,
        steps: u64,
        ret: f64,
        failed: bool,
        critic_lr: f64,
    ) -> PyResult<()> {
        self.writer()?
            .log_episode(episode, steps, ret, failed, critic_lr)
            .map_err(run_err)
    }

    /// A state with its TD error for the state–TD map.
    fn trace_state(&mut self, step: u64, state: Vec<f64>, td_error: f64) -> PyResult<()> {
        self.writer()?
            .trace_state(step, &state, td_error)
            .map_err(run_err)
    }

    /// The actor's weights at `step` for the time–TD–actor view.
    fn trace_actor(&mut self, step: u64, weights: &Bound<'_, PyAny>) -> PyResult<()> {
        let v = values("weights", weights)?;
        self.writer()?.trace_actor(step, &v).map_err(run_err)
    }

    /// Mark the run diverged at `step`: its snapshots end at the last finite one.
    fn mark_diverged(&mut self, step: u64, reason: &str) -> PyResult<()> {
        self.writer()?.mark_diverged(step, reason);
        Ok(())
    }

    /// Flush the logs and write the manifest saying how far the run got.
    fn checkpoint(&mut self) -> PyResult<()> {
        self.writer()?.checkpoint().map_err(run_err)
    }

    /// Snapshot rows so far.
    fn n_snapshots(&mut self) -> PyResult<usize> {
        Ok(self.writer()?.n_snapshots())
    }

    /// Finish the run: `complete` (or `diverged` when marked), `interrupted` when
    /// `interrupted`. Returns the status.
    fn close(&mut self, interrupted: bool) -> PyResult<String> {
        let w = self.inner.take().ok_or_else(|| {
            PyValueError::new_err(format!(
                "{}: the recorder is closed already",
                self.dir.display()
            ))
        })?;
        let m = w.finish(interrupted).map_err(run_err)?;
        Ok(m.status.as_str().into())
    }
}

#[pymodule]
fn _rlscape(m: &Bound<'_, PyModule>) -> PyResult<()> {
    // the products' kernels are chosen once per process: a bad RLSCAPE_GEMM fails the import
    nn::gemm_packed_from_env().map_err(PyValueError::new_err)?;
    m.add_function(wrap_pyfunction!(load_run, m)?)?;
    m.add_function(wrap_pyfunction!(build_landscape, m)?)?;
    m.add_function(wrap_pyfunction!(views, m)?)?;
    m.add_function(wrap_pyfunction!(hessian, m)?)?;
    m.add_function(wrap_pyfunction!(geometry, m)?)?;
    m.add_function(wrap_pyfunction!(stability, m)?)?;
    m.add_function(wrap_pyfunction!(robustness, m)?)?;
    m.add_class::<Writer>()?;
    m.add_function(wrap_pyfunction!(policies::actor_plane, m)?)?;
    m.add_class::<policies::Policies>()?;
    m.add_function(wrap_pyfunction!(policies::write_gym_surface, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("FORMAT", run::FORMAT)?;
    Ok(())
}
