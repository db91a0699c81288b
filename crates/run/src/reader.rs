//! Reading a run for analysis: every file checked, errors naming the file.

use crate::io::decode;
use crate::{Manifest, ReferenceBatch, RunError, Status, Trace, FORMAT};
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
    pub critic: Matrix,
    pub actor: Matrix,
    pub step: Vec<u64>,
    pub episode: Vec<u64>,
    /// SAC runs: "critic2", "critic_target", "critic2_target" snapshot matrices
    pub sac_critics: Vec<(String, Matrix)>,
    /// SAC runs: log α at each snapshot
    pub log_alpha: Vec<f64>,
}

/// The snapshot tensors only SAC runs have.
pub const SAC_CRITICS: [&str; 3] = ["critic2", "critic_target", "critic2_target"];

impl Run {
    pub fn open(dir: &Path) -> Result<Run, RunError> {
        let mpath = dir.join("run.json");
        let text = std::fs::read_to_string(&mpath).map_err(|e| match e.kind() {
            std::io::ErrorKind::NotFound => RunError::file(
                &mpath,
                "missing; point at a run directory written by `rlscape train`",
            ),
            _ => RunError::io(&mpath, e),
        })?;
        let mut manifest: Manifest = serde_json::from_str(&text).map_err(|e| {
            RunError::file(&mpath, format!("not a valid rlscape-run/1 manifest ({e})"))
        })?;
        if manifest.format != FORMAT {
            return Err(RunError::file(
                &mpath,
                format!(
                    "format is `{}`; this rlscape reads `{FORMAT}`",
                    manifest.format
                ),
            ));
        }
        if manifest.status == Status::Running && !writer_alive(&manifest) {
            // The writer is gone without finishing: killed mid-way.
            manifest.status = Status::Interrupted;
        }
        let spath = dir.join("snapshots.safetensors");
        if manifest.snapshots == 0 {
            return Err(RunError::file(
                &spath,
                "the run recorded no snapshot yet; train for at least one episode",
            ));
        }
        let mut d = decode(&spath)?;
        let n = manifest.snapshots as usize;
        // A kill between the snapshot file's rename and the manifest's leaves the file a
        // checkpoint ahead: the manifest's count is the one that holds.
        let mut rows = |name: &str| -> Result<(Vec<usize>, Vec<f64>), RunError> {
            let (shape, mut v) = d.take(
                name,
                if ["step", "episode", "log_alpha"].contains(&name) {
                    1
                } else {
                    2
                },
                None,
            )?;
            if shape[0] < n {
                return Err(RunError::file(
                    &spath,
                    format!("tensor `{name}` has {} rows; run.json says {n}", shape[0]),
                ));
            }
            let width: usize = shape[1..].iter().product();
            v.truncate(n * width);
            Ok((shape, v))
        };
        let (cs, critic) = rows("critic")?;
        let (as_, actor) = rows("actor")?;
        let (_, step) = rows("step")?;
        let (_, episode) = rows("episode")?;
        let sac = manifest.algorithm == "sac";
        let mut sac_critics = vec![];
        let mut log_alpha = vec![];
        if sac {
            for name in SAC_CRITICS {
                let (shape, v) = rows(name)?;
                sac_critics.push((
                    name.to_string(),
                    Matrix {
                        rows: n,
                        cols: shape[1],
                        data: v,
                    },
                ));
            }
            log_alpha = rows("log_alpha")?.1;
        }
        let (pc, pa) = (
            manifest.networks.critic.n_params(),
            manifest.networks.actor.n_params(),
        );
        if cs[1] != pc || as_[1] != pa || sac_critics.iter().any(|(_, m)| m.cols != pc) {
            return Err(RunError::file(
                &spath,
                format!("snapshot widths {}/{} do not match the manifest's networks ({pc}/{pa} parameters)", cs[1], as_[1]),
            ));
        }
        Ok(Run {
            dir: dir.to_path_buf(),
            manifest,
            critic: Matrix {
                rows: n,
                cols: pc,
                data: critic,
            },
            actor: Matrix {
                rows: n,
                cols: pa,
                data: actor,
            },
            step: step.into_iter().map(|s| s as u64).collect(),
            episode: episode.into_iter().map(|s| s as u64).collect(),
            sac_critics,
            log_alpha,
        })
    }

    pub fn state_dim(&self) -> usize {
        self.manifest.networks.actor.n_inputs()
    }

    /// The actor's outputs; a SAC actor outputs a mean and a log-std per action.
    pub fn action_dim(&self) -> usize {
        let out = self.manifest.networks.actor.n_outputs();
        if self.manifest.algorithm == "sac" {
            out / 2
        } else {
            out
        }
    }

    /// Snapshot matrix of `net` ("critic", "actor", and for SAC runs "critic2",
    /// "critic_target", "critic2_target").
    pub fn snapshots(&self, net: &str) -> Option<&Matrix> {
        match net {
            "critic" => Some(&self.critic),
            "actor" => Some(&self.actor),
            _ => self
                .sac_critics
                .iter()
                .find(|(n, _)| n == net)
                .map(|(_, m)| m),
        }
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
        let costs_key = if d.tensors.contains_key("rewards") {
            "rewards"
        } else {
            "costs"
        };
        let (_, costs) = d.take(costs_key, 1, Some(m))?;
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
        Ok(ReferenceBatch {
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

    /// `trace.safetensors`, when the run recorded one.
    pub fn trace(&self) -> Result<Option<Trace>, RunError> {
        let path = self.dir.join("trace.safetensors");
        if !path.exists() {
            return Ok(None);
        }
        let mut d = decode(&path)?;
        let (_, actor_step) = d.take("actor_step", 1, None)?;
        let (_, actor) = d.take("actor", 2, Some(actor_step.len()))?;
        let (_, state_step) = d.take("state_step", 1, None)?;
        let (_, states) = d.take("states", 2, Some(state_step.len()))?;
        let (_, state_td) = d.take("state_td", 1, Some(state_step.len()))?;
        let steps = |v: Vec<f64>| v.into_iter().map(|s| s as u64).collect();
        Ok(Some(Trace {
            actor_step: steps(actor_step),
            actor,
            state_step: steps(state_step),
            states,
            state_td,
        }))
    }

    /// The complete rows of steps.csv (as many as the manifest says were checkpointed).
    pub fn steps(&self) -> Result<Vec<StepRow>, RunError> {
        let m = self.action_dim();
        read_rows(
            &self.dir.join("steps.csv"),
            self.manifest.steps_logged,
            6 + m,
            |v| StepRow {
                step: v[0] as u64,
                episode: v[1] as u64,
                td_error: v[2],
                critic_loss: v[3],
                actor_signal: v[4],
                cost: v[5],
                action: v[6..].to_vec(),
            },
        )
    }

    pub fn episodes(&self) -> Result<Vec<EpisodeRow>, RunError> {
        read_rows(
            &self.dir.join("episodes.csv"),
            self.manifest.episodes_logged,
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
}

fn read_rows<T>(
    path: &Path,
    n: u64,
    width: usize,
    f: impl Fn(&[f64]) -> T,
) -> Result<Vec<T>, RunError> {
    let text = std::fs::read_to_string(path).map_err(|e| RunError::io(path, e))?;
    let mut out = Vec::with_capacity(n as usize);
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
    if (out.len() as u64) < n {
        return Err(RunError::file(
            path,
            format!(
                "truncated: has {} complete rows, run.json says {n}",
                out.len()
            ),
        ));
    }
    Ok(out)
}

/// A `running` manifest is live only if its writer process still exists on this host.
fn writer_alive(m: &Manifest) -> bool {
    let Some(w) = &m.writer else { return false };
    let host = std::fs::read_to_string("/etc/hostname").unwrap_or_default();
    w.host == host.trim() && Path::new(&format!("/proc/{}", w.pid)).exists()
}
