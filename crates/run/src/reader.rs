//! Reading a run for analysis: every file checked, errors naming the file.

use crate::io::{decode, Visit};
use crate::{Analysis, Manifest, ReferenceBatch, Role, RunError, Status, Trace};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A dense row-major matrix of snapshot rows.
#[derive(Clone, Debug, PartialEq)]
pub struct Matrix {
    pub rows: usize,
    pub cols: usize,
    pub data: Vec<f64>,
}

impl Matrix {
    pub fn row(&self, i: usize) -> &[f64] {
        &self.data[i * self.cols..(i + 1) * self.cols]
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct StepRow {
    pub step: u64,
    pub episode: u64,
    pub td_error: f64,
    pub critic_loss: f64,
    pub actor_signal: f64,
    pub cost: f64,
    pub action: Vec<f64>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct EpisodeRow {
    pub episode: u64,
    pub steps: u64,
    pub ret: f64,
    pub failed: bool,
    pub critic_lr: f64,
}

/// An opened run: manifest and snapshots in memory, logs and reference batches on demand.
pub struct Run {
    pub dir: PathBuf,
    pub manifest: Manifest,
    /// the snapshots of the roles `critic` and `actor`
    pub critic: Matrix,
    pub actor: Matrix,
    pub step: Vec<u64>,
    pub episode: Vec<u64>,
    /// the snapshots of the other network roles (second critic, targets, ...)
    others: BTreeMap<Role, Matrix>,
    /// log α at each snapshot, when the run has a log-alpha tensor
    log_alpha: Option<Vec<f64>>,
}

/// `dir/run.json`, in either format, validated; a `running` run whose writer is gone reads as
/// `interrupted`.
pub fn read_manifest(dir: &Path) -> Result<Manifest, RunError> {
    let mpath = dir.join("run.json");
    let text = std::fs::read_to_string(&mpath).map_err(|e| match e.kind() {
        std::io::ErrorKind::NotFound => RunError::file(
            &mpath,
            "missing; point at a run directory written by `rlscape train` or an rlscape recorder",
        ),
        _ => RunError::io(&mpath, e),
    })?;
    let mut manifest = Manifest::from_json(&text).map_err(|m| RunError::file(&mpath, m))?;
    if manifest.status == Status::Running && !writer_alive(&manifest) {
        // The writer is gone without finishing: killed mid-way.
        manifest.status = Status::Interrupted;
    }
    Ok(manifest)
}

impl Run {
    pub fn open(dir: &Path) -> Result<Run, RunError> {
        Self::open_with(dir, |_| true)
    }

    /// [`Self::open`], reading the snapshots of only the roles `keep` accepts besides the
    /// critic and the actor (an analysis that needs no target network leaves them on disk).
    pub fn open_with(dir: &Path, keep: impl Fn(Role) -> bool) -> Result<Run, RunError> {
        let manifest = read_manifest(dir)?;
        let spath = dir.join("snapshots.safetensors");
        if manifest.snapshots == 0 {
            return Err(RunError::file(
                &spath,
                "the run recorded no snapshot yet; train for at least one episode",
            ));
        }
        let wanted = |r: Role| keep(r) || r == Role::Critic || r == Role::Actor;
        let roles = &manifest.analysis.snapshots;
        let keep_name = |name: &str| roles.get(name).is_none_or(|&r| wanted(r));
        let mut d = crate::io::decode_from(&spath, |visit| {
            visit_snapshots(dir, &manifest, keep_name, visit)
        })?;
        let n = manifest.snapshots as usize;
        // A kill between the snapshot file's rename and the manifest's leaves the file a
        // checkpoint ahead: the manifest's count is the one that holds.
        let mut rows = |name: &str, width: Option<usize>| -> Result<Vec<f64>, RunError> {
            let (shape, mut v) = d.take(name, if width.is_none() { 1 } else { 2 }, None)?;
            if shape[0] < n {
                return Err(RunError::file(
                    &spath,
                    format!("tensor `{name}` has {} rows; run.json says {n}", shape[0]),
                ));
            }
            if let Some(w) = width {
                if shape[1] != w {
                    return Err(RunError::file(
                        &spath,
                        format!(
                            "tensor `{name}` has rows of {}; its network in run.json's analysis has {w} parameters",
                            shape[1]
                        ),
                    ));
                }
            }
            v.truncate(n * width.unwrap_or(1));
            Ok(v)
        };
        let a = &manifest.analysis;
        let mut nets = BTreeMap::new();
        let mut log_alpha = None;
        for (name, &role) in a.snapshots.iter().filter(|(_, &r)| wanted(r)) {
            match role.network() {
                Some(k) => {
                    let cols = a.net(k).n_params();
                    let data = rows(name, Some(cols))?;
                    nets.insert(
                        role,
                        Matrix {
                            rows: n,
                            cols,
                            data,
                        },
                    );
                }
                None => log_alpha = Some(rows(name, None)?),
            }
        }
        let step = rows("step", None)?;
        let episode = rows("episode", None)?;
        let critic = nets
            .remove(&Role::Critic)
            .expect("validated: a critic role");
        let actor = nets.remove(&Role::Actor).expect("validated: an actor role");
        Ok(Run {
            dir: dir.to_path_buf(),
            manifest,
            critic,
            actor,
            step: step.into_iter().map(|s| s as u64).collect(),
            episode: episode.into_iter().map(|s| s as u64).collect(),
            others: nets,
            log_alpha,
        })
    }

    pub fn analysis(&self) -> &Analysis {
        &self.manifest.analysis
    }

    pub fn state_dim(&self) -> usize {
        self.analysis().state_dim
    }

    pub fn action_dim(&self) -> usize {
        self.analysis().action.dim()
    }

    /// The snapshot matrix of `role`, if the run recorded one (log-alpha has none: see
    /// [`Self::log_alpha`]).
    pub fn snapshots(&self, role: Role) -> Option<&Matrix> {
        match role {
            Role::Critic => Some(&self.critic),
            Role::Actor => Some(&self.actor),
            _ => self.others.get(&role),
        }
    }

    /// log α at each snapshot, when the run has a log-alpha tensor.
    pub fn log_alpha(&self) -> Option<&[f64]> {
        self.log_alpha.as_deref()
    }

    /// Index of the snapshot taken at training step `step`.
    pub fn snapshot_of_step(&self, step: u64) -> Option<usize> {
        self.step.iter().position(|&s| s == step)
    }

    /// Index of the snapshot taken at the end of `episode`.
    pub fn snapshot_of_episode(&self, episode: u64) -> Option<usize> {
        self.episode.iter().position(|&e| e == episode)
    }

    pub fn reference(&self, label: &str) -> Result<ReferenceBatch, RunError> {
        let path = self
            .dir
            .join("reference")
            .join(format!("{label}.safetensors"));
        if !path.exists() {
            return Err(RunError::file(
                &path,
                format!(
                    "missing; this run has reference batches {:?}",
                    self.manifest.references
                ),
            ));
        }
        let mut d = decode(&path)?;
        let (ss, states) = d.take("states", 2, None)?;
        let m = ss[0];
        let (asz, actions) = d.take("actions", 2, Some(m))?;
        let (_, costs) = d.take(self.analysis().signal.tensor_name(), 1, Some(m))?;
        let (_, next_states) = d.take("next_states", 2, Some(m))?;
        let (_, next_actions) = d.take("next_actions", 2, Some(m))?;
        let (_, dones) = d.take("dones", 1, Some(m))?;
        let (_, td_targets) = d.take("td_targets", 1, Some(m))?;
        let mut scalar = |name: &str| {
            d.tensors
                .remove(name)
                .and_then(|(_, v)| v.first().map(|e| *e as u64))
        };
        let episode = scalar("episode");
        let step = scalar("step");
        let next_noise = match d.tensors.contains_key("next_noise") {
            true => d.take("next_noise", 2, Some(m))?.1,
            false => vec![],
        };
        // a rollout buffer's columns come together, or not at all
        let rollout = if d.has("advantages") {
            let mut col = |name: &str| d.take(name, 1, Some(m)).map(|(_, v)| v);
            Some(crate::Rollout {
                old_values: col("old_values")?,
                old_log_probs: col("old_log_probs")?,
                advantages: col("advantages")?,
                returns: col("returns")?,
                episode_starts: col("episode_starts")?,
            })
        } else {
            None
        };
        Ok(ReferenceBatch {
            rollout,
            state_dim: ss[1],
            action_dim: asz[1],
            states,
            actions,
            costs,
            next_states,
            next_actions,
            dones,
            td_targets,
            episode,
            step,
            next_noise,
        })
    }

    /// `trace.safetensors` (or the trace's appended rows), when the run recorded one.
    pub fn trace(&self) -> Result<Option<Trace>, RunError> {
        let path = self.dir.join("trace.safetensors");
        let mut found = false;
        let mut d = crate::io::decode_from(&path, |visit| {
            found = visit_trace(&self.dir, &self.manifest, visit)?;
            Ok(())
        })?;
        if !found {
            return Ok(None);
        }
        let (_, actor_step) = d.take("actor_step", 1, None)?;
        let (_, actor) = d.take("actor", 2, Some(actor_step.len()))?;
        let (_, state_step) = d.take("state_step", 1, None)?;
        let (_, states) = d.take("states", 2, Some(state_step.len()))?;
        let (_, state_td) = d.take("state_td", 1, Some(state_step.len()))?;
        // the per-bin peaks are optional (runs before 2026-12-16, and recorders that keep none)
        let (peak_step, peak_states, peak_td) = if d.has("peak_step") {
            let (_, ps) = d.take("peak_step", 1, None)?;
            let (_, pst) = d.take("peak_states", 2, Some(ps.len()))?;
            let (_, ptd) = d.take("peak_td", 1, Some(ps.len()))?;
            (ps, pst, ptd)
        } else {
            (vec![], vec![], vec![])
        };
        let steps = |v: Vec<f64>| v.into_iter().map(|s| s as u64).collect();
        Ok(Some(Trace {
            actor_step: steps(actor_step),
            actor,
            state_step: steps(state_step),
            states,
            state_td,
            peak_step: steps(peak_step),
            peak_states,
            peak_td,
        }))
    }

    /// The complete rows of the step log (as many as the manifest says were checkpointed).
    pub fn steps(&self) -> Result<Vec<StepRow>, RunError> {
        read_steps(&self.dir, &self.manifest)
    }

    pub fn episodes(&self) -> Result<Vec<EpisodeRow>, RunError> {
        read_episodes(&self.dir, &self.manifest)
    }
}

/// Hand `visit` the snapshot tensors whose names `keep` accepts: those of snapshots.safetensors
/// (whole, as stored: the manifest's row count is the caller's to apply), or, while the run
/// appends, the manifest's rows of each appended file.
pub fn visit_snapshots(
    dir: &Path,
    manifest: &Manifest,
    keep: impl Fn(&str) -> bool,
    visit: &mut Visit,
) -> Result<(), RunError> {
    if !manifest.appending {
        let path = dir.join("snapshots.safetensors");
        return crate::io::read_tensors(&path, |name, stored, shape, data| {
            if keep(name) {
                visit(name, stored, shape, data)
            } else {
                Ok(())
            }
        });
    }
    let a = &manifest.analysis;
    let roles = a
        .snapshots
        .iter()
        .map(|(name, role)| (name.as_str(), role.network().map(|k| a.net(k).n_params())));
    for (name, width) in roles.chain([("step", None), ("episode", None)]) {
        if keep(name) {
            let (stored, shape, bytes) = crate::append::read_appended(
                dir,
                "snapshots",
                name,
                manifest.snapshots,
                width.unwrap_or(1),
                width.is_none(),
            )?;
            visit(name, stored, &shape, &bytes)?;
        }
    }
    Ok(())
}

/// Hand `visit` the trace's tensors, from trace.safetensors or the appended files; false when
/// the run recorded no trace.
pub fn visit_trace(dir: &Path, manifest: &Manifest, visit: &mut Visit) -> Result<bool, RunError> {
    if !manifest.appending {
        let path = dir.join("trace.safetensors");
        if !path.exists() {
            return Ok(false);
        }
        crate::io::read_tensors(&path, visit)?;
        return Ok(true);
    }
    let Some(rows) = manifest.trace_rows else {
        return Ok(false);
    };
    let pa = manifest.analysis.networks.actor.n_params();
    let n = manifest.analysis.state_dim;
    let mut groups = vec![
        (rows.actor, vec![("actor_step", None), ("actor", Some(pa))]),
        (
            rows.states,
            vec![
                ("state_step", None),
                ("states", Some(n)),
                ("state_td", None),
            ],
        ),
    ];
    // as the joined file: the peaks only when there are some
    if rows.peaks > 0 {
        groups.push((
            rows.peaks,
            vec![
                ("peak_step", None),
                ("peak_states", Some(n)),
                ("peak_td", None),
            ],
        ));
    }
    let f32 = manifest.analysis.dtype == crate::Dtype::F32;
    for (rows, tensors) in groups {
        for (name, width) in tensors {
            let (stored, shape, bytes) = if rows == 0 {
                // a group with no row yet has no file yet; stored as the writer would join it
                use crate::io::Stored;
                let stored = match name {
                    _ if name.ends_with("_step") => Stored::I64,
                    "actor" if f32 => Stored::F32,
                    _ => Stored::F64,
                };
                let shape = width.map_or(vec![0], |w| vec![0, w]);
                (stored, shape, vec![])
            } else {
                crate::append::read_appended(
                    dir,
                    "trace",
                    name,
                    rows,
                    width.unwrap_or(1),
                    width.is_none(),
                )?
            };
            visit(name, stored, &shape, &bytes)?;
        }
    }
    Ok(true)
}

/// The complete rows of the per-step log (as many as `manifest` says were checkpointed):
/// `steps.zst` in format /3, `the step log` in the earlier formats.
pub fn read_steps(dir: &Path, manifest: &Manifest) -> Result<Vec<StepRow>, RunError> {
    let m = manifest.analysis.action.dim();
    let path = dir.join(manifest.steps_file());
    let row = |v: &[f64]| StepRow {
        step: v[0] as u64,
        episode: v[1] as u64,
        td_error: v[2],
        critic_loss: v[3],
        actor_signal: v[4],
        cost: v[5],
        action: v[6..].to_vec(),
    };
    if manifest.format == crate::FORMAT {
        crate::steps_log::read(&path, manifest.steps_logged, 6 + m, row)
    } else {
        read_rows(&path, manifest.steps_logged, 6 + m, row)
    }
}

/// The complete rows of `dir/episodes.csv`.
pub fn read_episodes(dir: &Path, manifest: &Manifest) -> Result<Vec<EpisodeRow>, RunError> {
    read_rows(
        &dir.join("episodes.csv"),
        manifest.episodes_logged,
        5,
        |v| EpisodeRow {
            episode: v[0] as u64,
            steps: v[1] as u64,
            ret: v[2],
            failed: v[3] != 0.0,
            critic_lr: v[4],
        },
    )
}

fn read_rows<T>(
    path: &Path,
    n: u64,
    width: usize,
    f: impl Fn(&[f64]) -> T,
) -> Result<Vec<T>, RunError> {
    let text = std::fs::read_to_string(path).map_err(|e| RunError::io(path, e))?;
    let mut out = Vec::with_capacity(n.min(1 << 16) as usize);
    let mut vals = Vec::with_capacity(width);
    for (i, line) in text.lines().skip(1).take(n as usize).enumerate() {
        vals.clear();
        for field in line.split(',') {
            vals.push(field.parse::<f64>().map_err(|_| {
                RunError::file(
                    path,
                    format!(
                        "line {}: `{field}` is not a number; the file is corrupt",
                        i + 2
                    ),
                )
            })?);
        }
        if vals.len() != width {
            return Err(RunError::file(
                path,
                format!("line {} has {} fields, expected {width}", i + 2, vals.len()),
            ));
        }
        out.push(f(&vals));
    }
    crate::io::complete(path, out, n)
}

/// A `running` manifest is live only if its writer process still exists on this host.
fn writer_alive(m: &Manifest) -> bool {
    let Some(w) = &m.writer else { return false };
    w.host == this_host() && process_exists(w.pid)
}

/// This machine's name as a run's `writer.host` records it: /etc/hostname, trimmed (empty
/// where there is none, on the writer's side and the reader's alike).
pub(crate) fn this_host() -> String {
    std::fs::read_to_string("/etc/hostname")
        .unwrap_or_default()
        .trim()
        .to_string()
}

/// Whether process `pid` exists: /proc on Linux. Elsewhere nothing portable tells, so a run
/// reads as its manifest says (`running`) rather than being called interrupted on a guess.
fn process_exists(pid: u32) -> bool {
    if cfg!(target_os = "linux") {
        Path::new(&format!("/proc/{pid}")).exists()
    } else {
        true
    }
}
