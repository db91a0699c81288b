//! The mid-learning landscape's run: the episode by which half the critic's weight change is
//! done, and the run trained again (to the same bits) with that episode's reference batch, in
//! `run-mid/`, sharing with `run/` every file the two hold alike.

use crate::train::train_and_report;
use anyhow::{Context, Result};
use std::path::{Path, PathBuf};

/// The episode by which half of the critic's weight change is done: the first snapshot at which
/// the path length Σ‖w_k − w_{k−1}‖ reaches half its total. `None` when the weights never move.
fn mid_learning_episode(run: &run::Run) -> Option<u64> {
    let c = &run.critic;
    let steps: Vec<f64> = (1..c.rows)
        .map(|k| {
            let (a, b) = (c.row(k - 1), c.row(k));
            a.iter()
                .zip(b)
                .map(|(x, y)| (y - x) * (y - x))
                .sum::<f64>()
                .sqrt()
        })
        .collect();
    let total: f64 = steps.iter().sum();
    if !(total > 0.0 && total.is_finite()) {
        return None;
    }
    let mut done = 0.0;
    for (k, d) in steps.iter().enumerate() {
        done += d;
        if done >= 0.5 * total {
            return Some(run.episode[k + 1]);
        }
    }
    None
}

/// The run trained again into `dir/run-mid` with the mid-learning episode's reference batch;
/// (episode, directory). The run is deterministic, so its snapshots must be the first run's.
pub(super) fn mid_learning_run(
    cfg: &agents::Config,
    run: &run::Run,
    dir: &Path,
) -> Result<Option<(u64, PathBuf)>> {
    if !cfg.episodic_references() {
        return Err(anyhow::anyhow!(
            "reference \"mid-learning\" is for ADHDP runs (episode snapshots); give a SAC run `step-N`"
        ));
    }
    let Some(e) = mid_learning_episode(run) else {
        return Ok(None);
    };
    let mut again = cfg.clone();
    again.record.reference_episodes = vec![e];
    let mid_dir = dir.join("run-mid");
    train_and_report(&again, &mid_dir, false, false)?;
    let second = run::Run::open(&mid_dir)?;
    if second.critic.data != run.critic.data || second.actor.data != run.actor.data {
        return Err(anyhow::anyhow!(
            "{}: trained again for its mid-learning batch, the run's snapshots differ from the first training's",
            mid_dir.display()
        ));
    }
    share_identical(&run.dir, &mid_dir, &second.manifest)?;
    Ok(Some((e, mid_dir)))
}

/// The retrained run's files that hold the same bytes as the first run's (its snapshots, logs,
/// rollout and final batch: only its mid-learning batch and summary differ) become hard links
/// to them, so `run-mid/` costs disk only for what is its own. A file whose bytes differ, or a filesystem without hard
/// links, keeps its copy.
fn share_identical(first: &Path, mid: &Path, m: &run::Manifest) -> Result<()> {
    for name in [
        "snapshots.safetensors",
        m.steps_file(),
        "episodes.csv",
        "rollout.csv",
        "reference/final.safetensors",
    ] {
        let (a, b) = (first.join(name), mid.join(name));
        let same = match (std::fs::read(&a), std::fs::read(&b)) {
            (Ok(x), Ok(y)) => x == y,
            _ => false,
        };
        if !same {
            continue;
        }
        let tmp = mid.join(format!(".{}.link", name.replace('/', "-")));
        let _ = std::fs::remove_file(&tmp);
        if std::fs::hard_link(&a, &tmp).is_ok() {
            std::fs::rename(&tmp, &b)
                .with_context(|| format!("{}: cannot replace with a link", b.display()))?;
        }
    }
    Ok(())
}
