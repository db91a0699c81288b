//! Writing a run while it trains. The snapshots, the trace and the two CSV logs are appended,
//! and their complete-row counts checkpointed in `run.json` ([`crate::append`]); reference
//! batches and the manifest are whole files written atomically.

use crate::append::{Appender, Column};
use crate::io::{encode, write_atomic, Stored, Tensor};
use crate::steps_log::StepsLog;
use crate::{
    iso8601_now, Analysis, Manifest, ReferenceBatch, RunError, Status, TraceRows, Writer, FORMAT,
    STEPS_LOG,
};
use std::io::Write as _;
use std::path::{Path, PathBuf};

/// What a run is, as its manifest records it: provenance and the analysis section.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Header {
    /// who trains, in words ("adhdp", "sac", "sb3:TD3", ...)
    pub algorithm: String,
    #[serde(default)]
    pub plant: Option<plants::Plant>,
    /// the environment in words, for a run without a plant
    #[serde(default)]
    pub environment: Option<String>,
    #[serde(default)]
    pub config: serde_json::Value,
    #[serde(default)]
    pub seed: Option<u64>,
    pub analysis: Analysis,
}

/// Where each group of the trace starts among its columns: a step column, then its values.
const TRACE_ACTOR_STEP: usize = 0;
const TRACE_STATE_STEP: usize = 2;
const TRACE_PEAK_STEP: usize = 5;

pub struct RunWriter {
    dir: PathBuf,
    manifest: Manifest,
    action_dim: usize,
    /// the analysis's snapshot tensors, in its (sorted) order, then "step" and "episode"
    snapshots: Appender,
    /// the trace's tensors, in the order of the `TRACE_*` indices
    trace: Appender,
    pending_final: Option<ReferenceBatch>,
    /// when `final` was last written: it is rewritten at most once a second (every episode
    /// of a run of one-step episodes made it most of the recording's cost), and at the end
    last_final: Option<std::time::Instant>,
    /// when the manifest was last written, for [`Self::checkpoint_soon`]
    last_checkpoint: std::time::Instant,
    steps: StepsLog,
    episodes: std::io::BufWriter<std::fs::File>,
    pending_episodes: u64,
}

impl RunWriter {
    /// Create `dir` (which must not hold a run already) and write the manifest with status
    /// `running`. The analysis section is validated first, so a bad one writes nothing.
    pub fn create(dir: &Path, h: Header) -> Result<Self, RunError> {
        let mpath = dir.join("run.json");
        h.analysis
            .validate()
            .map_err(|m| RunError::file(&mpath, m))?;
        if let Some(p) = &h.plant {
            let a = &h.analysis;
            if (p.state_dim(), p.action_dim()) != (a.state_dim, a.action.dim()) {
                return Err(RunError::file(
                    &mpath,
                    format!(
                        "analysis.state_dim / action: {} states and {} actions, but plant `{}` has {} and {}",
                        a.state_dim,
                        a.action.dim(),
                        p.kind(),
                        p.state_dim(),
                        p.action_dim()
                    ),
                ));
            }
        }
        if mpath.exists() {
            return Err(RunError::file(
                dir,
                "already holds a run (run.json exists); choose another --out or delete it",
            ));
        }
        std::fs::create_dir_all(dir.join("reference")).map_err(|e| RunError::io(dir, e))?;
        let a = &h.analysis;
        let action_dim = a.action.dim();
        // network weights as F32 when the networks computed in f32 (their values are f32 ones,
        // held exactly in half the bytes); log-alpha as F64
        let real = if a.dtype == crate::Dtype::F32 {
            Stored::F32
        } else {
            Stored::F64
        };
        let mut columns: Vec<Column> = a
            .snapshots
            .iter()
            .map(|(name, role)| match role.network() {
                Some(k) => Column::new(name, a.net(k).n_params(), false, real),
                None => Column::new(name, 1, true, Stored::F64),
            })
            .collect();
        columns.push(Column::new("step", 1, true, Stored::I64));
        columns.push(Column::new("episode", 1, true, Stored::I64));
        let actor = &a.networks.actor.mlp;
        let pa = actor.n_params();
        // in the order of the TRACE_* indices
        let trace = vec![
            Column::new("actor_step", 1, true, Stored::I64),
            Column::new("actor", pa, false, real),
            Column::new("state_step", 1, true, Stored::I64),
            Column::new("states", a.state_dim, false, Stored::F64),
            Column::new("state_td", 1, true, Stored::F64),
            Column::new("peak_step", 1, true, Stored::I64),
            Column::new("peak_states", a.state_dim, false, Stored::F64),
            Column::new("peak_td", 1, true, Stored::F64),
        ];
        let manifest = Manifest {
            format: FORMAT.into(),
            status: Status::Running,
            diverged_at_step: None,
            algorithm: h.algorithm,
            plant: h.plant,
            environment: h.environment,
            config: h.config,
            seed: h.seed,
            analysis: h.analysis,
            rlscape_version: env!("CARGO_PKG_VERSION").into(),
            started: iso8601_now(),
            finished: None,
            divergence_reason: None,
            steps_logged: 0,
            episodes_logged: 0,
            snapshots: 0,
            appending: true,
            trace_rows: None,
            references: vec![],
            writer: Some(Writer {
                pid: std::process::id(),
                host: crate::reader::this_host(),
            }),
        };
        let open =
            |name: &str, header: String| -> Result<std::io::BufWriter<std::fs::File>, RunError> {
                let p = dir.join(name);
                let mut f = std::io::BufWriter::new(
                    std::fs::File::create(&p).map_err(|e| RunError::io(&p, e))?,
                );
                f.write_all(header.as_bytes())
                    .map_err(|e| RunError::io(&p, e))?;
                Ok(f)
            };
        let names: Vec<String> = [
            "step",
            "episode",
            "td_error",
            "critic_loss",
            "actor_signal",
            "cost",
        ]
        .into_iter()
        .map(String::from)
        .chain((1..=action_dim).map(|i| format!("u{i}")))
        .collect();
        let steps = StepsLog::create(&dir.join(STEPS_LOG), &names)?;
        let episodes = open(
            "episodes.csv",
            "episode,steps,return,failed,critic_lr\n".into(),
        )?;
        let w = RunWriter {
            dir: dir.to_path_buf(),
            manifest,
            action_dim,
            snapshots: Appender::new("snapshots", columns),
            trace: Appender::new("trace", trace),
            pending_final: None,
            last_final: None,
            last_checkpoint: std::time::Instant::now(),
            steps,
            episodes,
            pending_episodes: 0,
        };
        w.write_manifest()?;
        Ok(w)
    }

    pub fn dir(&self) -> &Path {
        &self.dir
    }

    pub fn manifest(&self) -> &Manifest {
        &self.manifest
    }

    /// One row of the per-step log (`steps.zst`), every value kept to the bit.
    #[allow(clippy::too_many_arguments)]
    pub fn log_step(
        &mut self,
        step: u64,
        episode: u64,
        td_error: f64,
        critic_loss: f64,
        actor_signal: f64,
        cost: f64,
        action: &[f64],
    ) -> Result<(), RunError> {
        if action.len() != self.action_dim {
            return Err(RunError::file(
                &self.dir.join(STEPS_LOG),
                format!(
                    "step {step}: {} action components logged; the action space has {}",
                    action.len(),
                    self.action_dim
                ),
            ));
        }
        self.steps.push(
            [step, episode],
            [td_error, critic_loss, actor_signal, cost],
            action,
        )?;
        Ok(())
    }

    pub fn log_episode(
        &mut self,
        episode: u64,
        steps: u64,
        ret: f64,
        failed: bool,
        critic_lr: f64,
    ) -> Result<(), RunError> {
        let line = format!("{episode},{steps},{ret},{},{critic_lr}\n", u8::from(failed));
        self.episodes
            .write_all(line.as_bytes())
            .map_err(|e| RunError::io(&self.dir.join("episodes.csv"), e))?;
        self.pending_episodes += 1;
        Ok(())
    }

    /// Append one snapshot row (kept in memory until the next [`Self::checkpoint`]): every
    /// tensor the analysis section names, each once, `(name, values)`, finite and of its
    /// network's parameter count (1 for log-alpha). A row that is not is refused whole, with an
    /// error naming the tensor, and nothing is appended.
    pub fn snapshot(
        &mut self,
        step: u64,
        episode: u64,
        tensors: &[(&str, &[f64])],
    ) -> Result<(), RunError> {
        let path = self.dir.join("snapshots.safetensors");
        let bad = |m: String| Err(RunError::file(&path, m));
        let roles = self.roles();
        for (i, (name, v)) in tensors.iter().enumerate() {
            let Some(c) = roles.iter().find(|c| c.name == *name) else {
                let names: Vec<&str> = roles.iter().map(|c| c.name.as_str()).collect();
                return bad(format!(
                    "snapshot tensor `{name}` is not in analysis.snapshots ({})",
                    names.join(", ")
                ));
            };
            if tensors[..i].iter().any(|(n, _)| n == name) {
                return bad(format!("snapshot tensor `{name}` is given twice"));
            }
            if v.len() != c.width {
                return bad(format!(
                    "snapshot tensor `{name}` has {} values; its network has {} parameters",
                    v.len(),
                    c.width
                ));
            }
            if let Some(k) = v.iter().position(|x| !x.is_finite()) {
                return bad(format!(
                    "snapshot tensor `{name}` has a non-finite value at index {k} ({}); a diverged run's snapshots end at its last finite one",
                    v[k]
                ));
            }
            if let Some(k) = self.f32_mismatch(v) {
                return bad(format!(
                    "snapshot tensor `{name}`: value {} at index {k} is not an f32, but analysis.dtype is f32; pass the network's own f32 values",
                    v[k]
                ));
            }
        }
        if let Some(c) = roles
            .iter()
            .find(|c| !tensors.iter().any(|(n, _)| *n == c.name))
        {
            return bad(format!(
                "snapshot at step {step} lacks tensor `{}`; every snapshot holds every tensor of analysis.snapshots",
                c.name
            ));
        }
        let k = roles.len();
        let order: Vec<usize> = (0..k)
            .map(|i| {
                let name = &self.snapshots.cols[i].name;
                tensors
                    .iter()
                    .position(|(n, _)| n == name)
                    .expect("checked")
            })
            .collect();
        for (i, j) in order.into_iter().enumerate() {
            self.snapshots.push(&self.dir, i, tensors[j].1)?;
        }
        self.snapshots.push(&self.dir, k, &[step as f64])?;
        self.snapshots.push(&self.dir, k + 1, &[episode as f64])?;
        Ok(())
    }

    /// The snapshot columns of the analysis's roles (the last two are "step" and "episode").
    fn roles(&self) -> &[Column] {
        &self.snapshots.cols[..self.snapshots.cols.len() - 2]
    }

    /// The index of the first value of `v` that is not an f32 when the networks are f32 (their
    /// snapshots are stored so; see [`Self::f32`]).
    fn f32_mismatch(&self, v: &[f64]) -> Option<usize> {
        self.f32()
            .then(|| v.iter().position(|&x| x as f32 as f64 != x))
            .flatten()
    }

    /// Whether network weights are stored as F32: the networks computed in f32, so their
    /// values are f32 ones and F32 holds them exactly in half the bytes.
    fn f32(&self) -> bool {
        self.manifest.analysis.dtype == crate::Dtype::F32
    }

    /// Record the actor's weights at `step` in `trace.safetensors` (the time–TD–actor view).
    pub fn trace_actor(&mut self, step: u64, actor: &[f64]) -> Result<(), RunError> {
        let pa = self.manifest.analysis.networks.actor.n_params();
        let path = self.dir.join("trace.safetensors");
        if actor.len() != pa {
            return Err(RunError::file(
                &path,
                format!(
                    "actor trace at step {step}: {} values for {pa} parameters",
                    actor.len()
                ),
            ));
        }
        if let Some(k) = self.f32_mismatch(actor) {
            return Err(RunError::file(
                &path,
                format!("actor trace at step {step}: value {} at index {k} is not an f32, but analysis.dtype is f32", actor[k]),
            ));
        }
        self.trace
            .push(&self.dir, TRACE_ACTOR_STEP, &[step as f64])?;
        self.trace.push(&self.dir, TRACE_ACTOR_STEP + 1, actor)
    }

    /// Record a state with its TD error at `step` in `trace.safetensors` (the state–TD map and
    /// the actor landscape's probe states).
    pub fn trace_state(&mut self, step: u64, state: &[f64], td_error: f64) -> Result<(), RunError> {
        self.trace_row(TRACE_STATE_STEP, step, state, td_error)
    }

    /// Append a (step, state, TD) row to the trace group starting at column `i`.
    fn trace_row(&mut self, i: usize, step: u64, state: &[f64], td: f64) -> Result<(), RunError> {
        let n = self.manifest.analysis.state_dim;
        if state.len() != n {
            return Err(RunError::file(
                &self.dir.join("trace.safetensors"),
                format!(
                    "trace at step {step}: a state of {} components; the analysis has {n}",
                    state.len()
                ),
            ));
        }
        self.trace.push(&self.dir, i, &[step as f64])?;
        self.trace.push(&self.dir, i + 1, state)?;
        self.trace.push(&self.dir, i + 2, &[td])
    }

    /// Record the peak of a bin of steps: the state whose TD error had the largest magnitude
    /// in it (the state–TD map's points; `trace_state` keeps the regular samples).
    pub fn trace_peak(&mut self, step: u64, state: &[f64], td_error: f64) -> Result<(), RunError> {
        self.trace_row(TRACE_PEAK_STEP, step, state, td_error)
    }

    /// The `final` reference batch: written right after the manifest at the next checkpoint (at
    /// most once a second, and always at the end), so it never refers to a snapshot the
    /// manifest does not vouch for.
    pub fn set_final(&mut self, b: ReferenceBatch) {
        self.pending_final = Some(b);
    }

    pub fn n_snapshots(&self) -> usize {
        self.snapshots.cols[0].rows as usize
    }

    /// Write `reference/LABEL.safetensors`. The batch must fit the analysis section: states of
    /// its state dimension, actions of its action dimension, every tensor with the batch's rows;
    /// the error names the tensor.
    pub fn reference(&mut self, label: &str, b: &ReferenceBatch) -> Result<(), RunError> {
        let m = b.len();
        let path = self
            .dir
            .join("reference")
            .join(format!("{label}.safetensors"));
        let (n, a) = (self.manifest.analysis.state_dim, self.action_dim);
        if (b.state_dim, b.action_dim) != (n, a) {
            return Err(RunError::file(
                &path,
                format!(
                    "states of {} and actions of {} components; the analysis section has {n} and {a}",
                    b.state_dim, b.action_dim
                ),
            ));
        }
        let signal = self.manifest.analysis.signal.tensor_name();
        let widths = [
            ("states", b.states.len(), n),
            ("actions", b.actions.len(), a),
            (signal, b.costs.len(), 1),
            ("next_states", b.next_states.len(), n),
            ("next_actions", b.next_actions.len(), a),
            ("dones", b.dones.len(), 1),
            ("td_targets", b.td_targets.len(), 1),
        ];
        for (name, len, w) in widths {
            if len != m * w {
                return Err(RunError::file(
                    &path,
                    format!(
                        "tensor `{name}` holds {len} values; {m} rows of {w} need {}",
                        m * w
                    ),
                ));
            }
        }
        if !b.next_noise.is_empty() && b.next_noise.len() != m * a {
            return Err(RunError::file(
                &path,
                format!(
                    "tensor `next_noise` holds {} values; {m} rows of {a} need {}",
                    b.next_noise.len(),
                    m * a
                ),
            ));
        }
        let episode: Vec<i64> = b.episode.map(|e| vec![e as i64]).unwrap_or_default();
        let step: Vec<i64> = b.step.map(|e| vec![e as i64]).unwrap_or_default();
        let mut tensors = vec![
            Tensor::f64("states", vec![m, n], &b.states),
            Tensor::f64("actions", vec![m, a], &b.actions),
            Tensor::f64(signal, vec![m], &b.costs),
            Tensor::f64("next_states", vec![m, n], &b.next_states),
            Tensor::f64("next_actions", vec![m, a], &b.next_actions),
            Tensor::f64("dones", vec![m], &b.dones),
            Tensor::f64("td_targets", vec![m], &b.td_targets),
            Tensor::i64("episode", vec![episode.len()], episode),
            Tensor::i64("step", vec![step.len()], step),
        ];
        if !b.next_noise.is_empty() {
            tensors.push(Tensor::f64("next_noise", vec![m, a], &b.next_noise));
        }
        if let Some(r) = &b.rollout {
            for (name, col) in crate::Rollout::TENSORS.into_iter().zip(r.columns()) {
                if col.len() != m {
                    return Err(RunError::file(
                        &path,
                        format!(
                            "tensor `{name}` holds {} values; the batch has {m} rows",
                            col.len()
                        ),
                    ));
                }
                tensors.push(Tensor::f64(name, vec![m], col));
            }
        }
        let bytes = encode(&tensors);
        write_atomic(&path, &bytes)?;
        if !self.manifest.references.iter().any(|l| l == label) {
            self.manifest.references.push(label.to_string());
        }
        Ok(())
    }

    /// Flush the logs, the snapshots and the trace, then write the manifest saying how far the
    /// run got. The manifest goes last, so it never vouches for rows that are not on disk.
    pub fn checkpoint(&mut self) -> Result<(), RunError> {
        self.save(false)
    }

    /// [`Self::checkpoint`], unless the last one was less than 0.1 s ago: a trainer's checkpoint
    /// at every episode end. A run of one-step episodes spent most of its recording rewriting
    /// the 4 KB manifest (420 MB of 550 MB written for 10⁵ snapshots); a kill now loses at most
    /// the last 0.1 s, and the manifest still vouches for the snapshots and logs together.
    pub fn checkpoint_soon(&mut self) -> Result<(), RunError> {
        // the first `final` is not held back: until one is on disk a killed run has no batch
        let first_final = self.pending_final.is_some() && self.last_final.is_none();
        if self.last_checkpoint.elapsed().as_secs_f64() < 0.1 && !first_final {
            return Ok(());
        }
        self.save(false)
    }

    fn save(&mut self, force: bool) -> Result<(), RunError> {
        let flush = |f: &mut std::io::BufWriter<std::fs::File>, p: PathBuf| {
            f.flush().map_err(|e| RunError::io(&p, e))
        };
        flush(&mut self.episodes, self.dir.join("episodes.csv"))?;
        self.snapshots.flush(&self.dir)?;
        self.trace.flush(&self.dir)?;
        let m = &mut self.manifest;
        // the step log's rows on disk, in its stream and its tail (`steps_log`)
        m.steps_logged = self.steps.checkpoint()?;
        m.episodes_logged += std::mem::take(&mut self.pending_episodes);
        m.snapshots = self.snapshots.cols[0].rows;
        let t = &self.trace.cols;
        m.trace_rows = Some(TraceRows {
            actor: t[TRACE_ACTOR_STEP].rows,
            states: t[TRACE_STATE_STEP].rows,
            peaks: t[TRACE_PEAK_STEP].rows,
        })
        .filter(|r| r.actor + r.states + r.peaks > 0);
        let write_final = self.pending_final.is_some()
            && (force
                || self
                    .last_final
                    .is_none_or(|t| t.elapsed().as_secs_f64() >= 1.0));
        self.write_manifest()?;
        self.last_checkpoint = std::time::Instant::now();
        // After the manifest, so `final` is never ahead of the snapshots it needs: a kill in
        // between leaves it behind. `reference` lists it, so the first one is named by the next
        // manifest, once it exists: a manifest never names a batch that is not on disk.
        if write_final {
            let b = self.pending_final.take().expect("checked");
            self.reference("final", &b)?;
            self.last_final = Some(std::time::Instant::now());
        }
        Ok(())
    }

    /// Mark the run diverged at `step` (the snapshots already hold only finite weights).
    pub fn mark_diverged(&mut self, step: u64, reason: &str) {
        self.manifest.status = Status::Diverged;
        self.manifest.diverged_at_step = Some(step);
        self.manifest.divergence_reason = Some(reason.to_string());
    }

    /// Final checkpoint; status becomes `complete` unless already `diverged`, or `interrupted`
    /// when `interrupted` is set.
    pub fn finish(mut self, interrupted: bool) -> Result<Manifest, RunError> {
        if interrupted {
            self.manifest.status = Status::Interrupted;
        } else if self.manifest.status == Status::Running {
            self.manifest.status = Status::Complete;
        }
        self.manifest.finished = Some(iso8601_now());
        self.manifest.writer = None;
        self.steps.finish()?;
        self.save(true)?;
        // Join the appended rows into the two whole files, then let the manifest point at them,
        // then remove the appended ones: a kill at any point leaves a manifest whose files exist.
        self.snapshots.join(&self.dir, |_| false)?;
        self.trace
            .join(&self.dir, |name| name.starts_with("peak_"))?;
        self.manifest.appending = false;
        self.manifest.trace_rows = None;
        self.write_manifest()?;
        self.snapshots.remove(&self.dir);
        self.trace.remove(&self.dir);
        Ok(self.manifest)
    }

    fn write_manifest(&self) -> Result<(), RunError> {
        let json = serde_json::to_vec_pretty(&self.manifest).expect("manifest serialises");
        write_atomic(&self.dir.join("run.json"), &json)
    }
}
