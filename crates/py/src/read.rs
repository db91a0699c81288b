//! Reading a run into numpy: `load_run`'s manifest, tensors and log columns.

use crate::run_err;
use numpy::{Element, IxDyn, PyArrayDyn, PyArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use run::{RunError, Stored};
use std::path::{Path, PathBuf};

/// A numpy array of `shape` filled from little-endian `data`, `size` bytes per value.
pub(crate) fn array<'py, T: Element + Copy>(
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
pub(crate) fn tensors<'py>(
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
pub(crate) fn columns<'py, R>(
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
pub(crate) fn load_run<'py>(py: Python<'py>, dir: PathBuf) -> PyResult<Bound<'py, PyDict>> {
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
