//! The run writer behind `rlscape.Recorder`, every array it is handed checked.

use crate::run_err;
use numpy::{PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::PathBuf;

/// A float32 or float64 array as f64 values (float32 widened exactly), its shape checked:
/// `width` Some(w) wants [rows, w] (or [rows] when w = 1), None a 1-D array. Returns the
/// values and the row count. Errors name the tensor and say what to pass.
pub(crate) fn shaped(
    name: &str,
    a: &Bound<'_, PyAny>,
    width: Option<usize>,
) -> PyResult<(Vec<f64>, usize)> {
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
pub(crate) fn values(name: &str, a: &Bound<'_, PyAny>) -> PyResult<Vec<f64>> {
    Ok(shaped(name, a, None)?.0)
}

/// The run writer behind `rlscape.Recorder`: `run::RunWriter`, with every array checked.
#[pyclass(module = "rlscape._rlscape")]
pub(crate) struct Writer {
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
