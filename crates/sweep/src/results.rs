//! A finished run's result: `results/ID.json` (written last and atomically, so a run is
//! finished exactly when it exists), the rows it holds, and the files several shards share.

use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// A finished run's row: `results/ID.json`, and one line of `sweep.csv`.
#[derive(Clone, Serialize, Deserialize)]
pub(crate) struct RunResult {
    pub(crate) id: String,
    pub(crate) config: String,
    pub(crate) levels: Vec<String>,
    pub(crate) seed: u64,
    /// the run's status (complete, diverged), or `error`
    pub(crate) status: String,
    pub(crate) outcome: Option<eval::perf::Outcome>,
    pub(crate) j_tilde_h: Option<f64>,
    pub(crate) episodes: Option<u64>,
    pub(crate) steps: Option<u64>,
    pub(crate) diverged_at_step: Option<u64>,
    pub(crate) landscapes: Vec<LandscapeRow>,
    /// the plan's landscapes this run has no snapshot for (it stopped before them)
    #[serde(default)]
    pub(crate) skipped: Vec<String>,
    /// the views' statistics, when the plan asks for views
    #[serde(default)]
    pub(crate) views: Option<ViewsRow>,
    /// the evaluation rollout's return and length, and (spacecraft) its final attitude error
    /// and rate
    #[serde(default)]
    pub(crate) rollout: Option<RolloutRow>,
    /// the critic's weight norm over its snapshots, and the thesis's case it puts the run in
    #[serde(default)]
    pub(crate) critic_norm: Option<CriticNorm>,
    /// what went wrong, for a run that could not be trained or analysed
    pub(crate) error: Option<String>,
    pub(crate) wall_seconds: f64,
}

/// The views' numbers chapter 4's claims are decided by.
#[derive(Clone, Serialize, Deserialize)]
pub(crate) struct ViewsRow {
    pub(crate) td_mean_abs: f64,
    pub(crate) td_std: f64,
    pub(crate) td_max_abs: f64,
    /// the run's cost divisor (eq. 4.8): × it puts TD values back in cost units
    pub(crate) cost_divisor: f64,
    pub(crate) final_episode_saturation: f64,
    /// mean |TD| of the last episode
    #[serde(default)]
    pub(crate) td_last_episode_mean_abs: f64,
    /// the actor trace's PC1 share (time–TD–actor view; none without a trace)
    #[serde(default)]
    pub(crate) actor_pc1_share: Option<f64>,
}

#[derive(Clone, Serialize, Deserialize)]
pub(crate) struct RolloutRow {
    pub(crate) steps: u64,
    /// Σ −cost over the rollout
    #[serde(rename = "return")]
    pub(crate) return_: f64,
    pub(crate) final_error_deg: Option<f64>,
    pub(crate) final_rate: Option<f64>,
}

/// The critic's weight norm ‖w‖ at its first, middle and last snapshot, the share of the
/// second half's consecutive snapshots at which it grows, and the case of §3.4.3 that makes.
#[derive(Clone, Serialize, Deserialize)]
pub(crate) struct CriticNorm {
    pub(crate) first: f64,
    pub(crate) mid: f64,
    pub(crate) last: f64,
    pub(crate) rising_share: f64,
    pub(crate) case: String,
    /// the norm at every snapshot, and the env step of each
    #[serde(default)]
    pub(crate) norms: Vec<f64>,
    #[serde(default)]
    pub(crate) steps: Vec<u64>,
}

/// The thesis's two divergent cases (§3.4.3), decided from the critic's weight norm over its
/// snapshots: it "keeps growing" when the run was marked diverged, or when the norm at the end
/// is at least 1.5× the mid-run norm and rises between at least 80 % of the consecutive
/// snapshots of the second half. Otherwise the critic converged, and the control outcome (the
/// evaluation's: balanced or stabilised) says the rest.
pub(crate) fn critic_norm(norms: &[f64], diverged: bool, success: bool) -> CriticNorm {
    let n = norms.len();
    let (first, mid, last) = (norms[0], norms[n / 2], norms[n - 1]);
    let half = &norms[n / 2..];
    let pairs = half.len().saturating_sub(1).max(1);
    let rising_share = half.windows(2).filter(|w| w[1] > w[0]).count() as f64 / pairs as f64;
    let growing = diverged || (last >= 1.5 * mid && rising_share >= 0.8);
    let case = if growing {
        "critic parameters diverge"
    } else if !success {
        "critic converges but control fails"
    } else {
        "converges and controls"
    };
    CriticNorm {
        first,
        mid,
        last,
        rising_share,
        case: case.into(),
        norms: norms.to_vec(),
        steps: Vec::new(),
    }
}

#[derive(Clone, Serialize, Deserialize)]
pub(crate) struct LandscapeRow {
    pub(crate) name: String,
    /// the episode of its reference snapshot (a mid-learning one's is found per run)
    #[serde(default)]
    pub(crate) reference_episode: u64,
    pub(crate) indices: landscape::Indices,
    pub(crate) indices_grid_relative: landscape::Indices,
    pub(crate) nonfinite_fraction: f64,
    pub(crate) explained_variance: Vec<f64>,
}

/// The index columns of one landscape, in one unit.
pub(crate) const INDEX_COLUMNS: [&str; 4] = [
    "sharpness",
    "basin_area_total",
    "basin_area_component",
    "log_kappa",
];

/// An index set's values in the order of [`INDEX_COLUMNS`].
pub(crate) fn index_values(ix: &landscape::Indices) -> [Option<f64>; 4] {
    [
        ix.sharpness,
        ix.basin_area_total,
        ix.basin_area_component,
        ix.log_kappa,
    ]
}

pub(crate) fn result_path(out: &Path, id: &str) -> PathBuf {
    out.join("results").join(format!("{id}.json"))
}

/// A file several shards may write at once, with the same bytes: each through its own
/// temporary name, so every rename is of a whole file.
pub(crate) fn write_shared(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = path.with_extension(format!("tmp.{}", std::process::id()));
    std::fs::write(&tmp, bytes).with_context(|| format!("{}: cannot write", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("{}: cannot write", path.display()))?;
    Ok(())
}
