//! Loss geometry of a recorded run (thesis §2.2.3–2.2.5 and §4.2, SPEC §5–§6): the critic
//! match loss (eq. 2.9 / 4.3, [`critic_landscape`]) and the actor loss (eq. 4.4,
//! [`actor_landscape`]) over a plane of directions, their indices, and their curvature
//! ([`hessian`], [`hvp`]). What steps a plant is `eval`'s; the training views are `dynamics`'.
//!
//! Reads only the run format, never the trainer. Three separate steps, as in Li et al.'s
//! loss-landscape tool: directions ([`directions`]), the loss over the plane ([`grid`]), and the
//! indices ([`indices`]); figures are drawn elsewhere from what [`Landscape::write`] saves. Both
//! landscapes run through one core: a [`grid::ParamLoss`] (the loss of a parameter vector with
//! a reusable scratch) evaluated over the plane of one network's snapshots.

pub mod actor;
pub mod critic;
pub mod directions;
pub mod grid;
pub mod hessian;
pub mod hvp;
pub mod indices;
pub mod linalg;
pub mod policy;

pub use directions::{DirectionKind, Directions};
pub use indices::{IndexParams, Indices};
pub use policy::TrustRegion;

use actor::ActorLoss;
use grid::{axis, eval_grid, plane_point, MatchLoss, ParamLoss};
use rayon::prelude::*;
use run::{ActorLoss as ActorLossDef, Matrix, Role, Run, Tensor};
use serde::{Deserialize, Serialize};
use std::borrow::Cow;
use std::path::Path;

#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct LandscapeError(pub String);

impl From<run::RunError> for LandscapeError {
    fn from(e: run::RunError) -> Self {
        LandscapeError(e.to_string())
    }
}

/// Which snapshot and reference batch the plane is centred on.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Reference {
    /// the last snapshot with the `final` batch
    Final,
    /// the snapshot at the end of episode N with the `episode-N` batch: a temporal snapshot on
    /// the global plane (thesis §2.4.5)
    Episode(u64),
    /// the snapshot at training step N with the `step-N` batch (SAC runs, thesis §3.4.3)
    Step(u64),
}

impl Reference {
    pub fn parse(s: &str) -> Result<Reference, LandscapeError> {
        if s == "final" {
            return Ok(Reference::Final);
        }
        let num = |p: &str| s.strip_prefix(p).and_then(|n| n.parse().ok());
        num("episode-")
            .map(Reference::Episode)
            .or_else(|| num("step-").map(Reference::Step))
            .ok_or_else(|| {
                LandscapeError(format!(
                    "--reference {s}: expected `final`, `episode-N` (e.g. episode-50) or `step-N` (e.g. step-20000)"
                ))
            })
    }
    pub fn label(&self) -> String {
        match self {
            Reference::Final => "final".into(),
            Reference::Episode(n) => format!("episode-{n}"),
            Reference::Step(n) => format!("step-{n}"),
        }
    }
}

#[derive(Clone, Debug)]
pub struct Options {
    pub directions: DirectionKind,
    pub reference: Reference,
    /// points per axis (51)
    pub grid: usize,
    /// seed of the random directions
    pub seed: u64,
    /// grid half-width = margin × the trajectory's extent along the axis, at least `min_half`
    pub margin: f64,
    pub min_half: f64,
    /// both axes' half-width, in place of margin × extent: a plane zoomed on its centre (a
    /// PPO update's trust region is far smaller than the training's path)
    pub half_width: Option<f64>,
    pub index: IndexParams,
    /// a snapshot whose off-plane share of its distance from the reference exceeds this is
    /// marked far from the plane
    pub off_plane: f64,
    /// evaluate the critic in f64 even when the run's networks computed in f32 (its analysis
    /// section's dtype, the default precision of the critic match loss)
    pub f64: bool,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            directions: DirectionKind::Pca,
            reference: Reference::Final,
            grid: 51,
            seed: 0,
            margin: 1.25,
            min_half: 1.0,
            half_width: None,
            index: IndexParams::default(),
            off_plane: 0.5,
            f64: false,
        }
    }
}

/// `landscape.json` (ARCHITECTURE.md), plus provenance fields.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct LandscapeJson {
    pub net: run::NetKind,
    /// the snapshot roles whose parameters, side by side in this order, the plane perturbs
    /// (`center`, `delta` and `eta` of landscape.safetensors are laid out so)
    #[serde(default)]
    pub perturbed: Vec<Role>,
    /// the loss as the run's analysis section defines it (its `critic_loss` or `actor_loss`)
    #[serde(default)]
    pub loss: serde_json::Value,
    pub directions: DirectionKind,
    pub explained_variance: Vec<f64>,
    pub reference: String,
    pub alpha: Vec<f64>,
    pub beta: Vec<f64>,
    /// (α, β) of every snapshot, in recording order
    pub trajectory: Vec<[f64; 2]>,
    pub indices: Indices,
    pub indices_grid_relative: Indices,
    pub nonfinite_fraction: f64,
    /// ‖w_k − w_r − (α_k δ + β_k η)‖ / ‖w_k − w_r‖
    pub trajectory_residual: Vec<f64>,
    /// the true loss (critic match loss, or actor loss) of each snapshot
    pub trajectory_loss: Vec<f64>,
    /// the loss at each snapshot's projection onto the plane
    pub plane_loss_at_trajectory: Vec<f64>,
    pub trajectory_off_plane: Vec<bool>,
    pub off_plane_threshold: f64,
    pub loss_at_reference: f64,
    pub reference_snapshot: usize,
    pub reference_episode: u64,
    pub snapshot_episodes: Vec<u64>,
    /// the episode from whose snapshot on the weights no longer change (every later snapshot
    /// the same bits); absent when the last two snapshots differ. A temporal reference at or
    /// after it is the final landscape again.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub weights_settled_at_episode: Option<u64>,
    pub direction_cosine: f64,
    /// `--directions hessian`: the Hessian eigenvalues of δ and η at the reference
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub hessian_eigenvalues: Vec<f64>,
    pub seed: u64,
    /// samples the loss averages over: the reference batch (critic) or the probe set D (actor)
    pub batch_size: usize,
    /// actor landscape: where the probe states D of eq. 4.4 came from, `trace` (the trace's
    /// sampled states) or `reference:LABEL` (that reference batch's states); absent for the
    /// critic
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub probe: Option<String>,
    /// actor landscape: probe states left out for a non-finite component
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub probe_dropped: Option<usize>,
    pub run_status: String,
    /// an on-policy actor landscape: where the policy stays near the one that collected the
    /// rollout ([`policy`])
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub trust_region: Option<TrustRegion>,
}

/// The first snapshot from which every later one has the same bits; `None` when the last two
/// differ (or there is one snapshot).
fn settled(snaps: &Matrix) -> Option<usize> {
    let last = snaps.rows.checked_sub(1)?;
    let same = |k: usize| snaps.row(k) == snaps.row(last);
    if last == 0 || !same(last - 1) {
        return None;
    }
    let mut k = last - 1;
    while k > 0 && same(k - 1) {
        k -= 1;
    }
    Some(k)
}

pub struct Landscape {
    pub json: LandscapeJson,
    /// [Nα, Nβ] row-major
    pub loss: Vec<f64>,
    pub center: Vec<f64>,
    pub delta: Vec<f64>,
    pub eta: Vec<f64>,
    /// where the time went (not written to landscape.json, which stays the same bits on every
    /// run)
    pub seconds: Seconds,
}

/// Wall-clock seconds of a landscape's steps.
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct Seconds {
    /// the plane's directions (PCA of the snapshots, or the random pair)
    pub directions: f64,
    /// the snapshots projected on the plane, their true and plane losses
    pub trajectory: f64,
    /// the loss over the grid
    pub grid: f64,
    /// the indices
    pub indices: f64,
}

/// Build the critic match loss landscape of `run` (eq. 2.9 / 4.3) as its analysis section
/// defines it: the listed critics' parameters side by side, each matched to the reference
/// batch's frozen targets, their mean squared errors summed with the coefficient. `tick` is
/// called once per grid point.
pub fn critic_landscape(
    run: &Run,
    opts: &Options,
    tick: &(dyn Fn() + Sync),
) -> Result<Landscape, LandscapeError> {
    check_options(opts)?;
    let r_idx = reference_index(run, &opts.reference)?;
    let label = opts.reference.label();
    if run.manifest.references.is_empty() && run.manifest.status == run::Status::Diverged {
        // not damage: the run stopped before its first reference batch was written
        return Err(LandscapeError(format!(
            "{}: the run diverged at step {} before any reference batch was recorded (the first is written at the end of the first episode, or the first snapshot), so the critic has no targets to match",
            run.dir.display(),
            run.manifest.diverged_at_step.unwrap_or(0)
        )));
    }
    let batch = run.reference(&label)?;
    if batch.is_empty() {
        return Err(LandscapeError(format!(
            "reference batch `{label}` is empty"
        )));
    }
    let a = run.analysis();
    // eq. 2.9: inputs (x_t, u_t) (or x_t alone) and the targets frozen at recording from w_r
    let data = critic::match_data(a, &batch, &label)?;
    if data.targets.iter().all(|t| !t.is_finite()) {
        // the loss would be non-finite at every point: nothing to look at, said up front
        return Err(LandscapeError(format!(
            "reference batch `{label}`: every one of its {} targets is non-finite (NaN or inf), so the critic match loss is undefined everywhere; use another --reference, or record finite targets",
            data.targets.len()
        )));
    }
    let cl = &a.critic_loss;
    let ml = MatchLoss {
        spec: &a.networks.critic.mlp,
        inputs: data.inputs,
        targets: data.targets,
        f32: a.dtype == run::Dtype::F32 && !opts.f64,
        critics: cl.critics.len(),
        coefficient: cl.coefficient,
        penalty: data.penalty,
    };
    let net = Net::of(run, &cl.critics)?;
    let mut l = build(run, opts, &net, r_idx, &ml, None, tick)?;
    l.json.loss = serde_json::to_value(cl).expect("serialises");
    Ok(l)
}

/// Build the actor loss landscape of `run` as its analysis section defines it, over the plane
/// of the actor snapshots. Critic value (eq. 4.4, TD3's −Q₁): the critic frozen at the
/// reference snapshot (`final`: the last one; `episode-N`: that episode's), the loss sign ·
/// mean of Q(x, π(x; w̃_a); w_c^r) over the probe states ([`actor::probe_states`]). Soft (SB3's
/// SAC): α·log π − min Q with the critics, α and the noise draws frozen at the reference
/// ([`actor::soft_actor_loss`]). `tick` is called once per grid point.
pub fn actor_landscape(
    run: &Run,
    opts: &Options,
    tick: &(dyn Fn() + Sync),
) -> Result<Landscape, LandscapeError> {
    check_options(opts)?;
    let r_idx = reference_index(run, &opts.reference)?;
    let a = run.analysis();
    let net = Net::of(run, &[Role::Actor])?;
    let label = opts.reference.label();
    let mut l = match &a.actor_loss {
        ActorLossDef::None => {
            return Err(LandscapeError(format!(
                "{}: the run's policy has no loss of its own (analysis.actor_loss.kind = \"none\": {} acts greedily in its Q-network), so there is no actor landscape; the critic's (its Q-network's TD loss) is the one to draw",
                run.dir.display(),
                run.manifest.algorithm
            )))
        }
        ActorLossDef::ClippedSurrogate { clip_range, .. } => {
            let pl = policy::PolicyLoss::of_run(run, &label, r_idx, opts.f64)?;
            let mut l = build(run, opts, &net, r_idx, &pl, Some(format!("rollout:{label}")), tick)?;
            l.json.trust_region = Some(policy::trust_region(&l, &pl, Some(*clip_range)));
            l
        }
        ActorLossDef::PolicyGradient { .. } => {
            let pl = policy::PolicyLoss::of_run(run, &label, r_idx, opts.f64)?;
            let mut l = build(run, opts, &net, r_idx, &pl, Some(format!("rollout:{label}")), tick)?;
            l.json.trust_region = Some(policy::trust_region(&l, &pl, None));
            l
        }
        ActorLossDef::Soft { critics } => {
            let (sl, probe) = actor::soft_actor_loss(run, &label, r_idx, critics)?;
            let mut l = build(run, opts, &net, r_idx, &sl, Some(probe.source), tick)?;
            l.json.probe_dropped = Some(probe.dropped);
            l
        }
        ActorLossDef::CriticValue {
            critic,
            sign,
            probe,
        } => {
            let p = actor::probe_states(run, &label, *probe)?;
            let wc = run.snapshots(*critic).ok_or_else(|| {
                LandscapeError(format!("the run has no {} snapshots", critic.as_str()))
            })?;
            let al = ActorLoss::new(
                &a.networks.actor.mlp,
                &a.networks.critic.mlp,
                wc.row(r_idx),
                p.states,
                *sign,
            )?;
            let mut l = build(run, opts, &net, r_idx, &al, Some(p.source), tick)?;
            l.json.probe_dropped = Some(p.dropped);
            l
        }
    };
    l.json.loss = serde_json::to_value(&a.actor_loss).expect("serialises");
    Ok(l)
}

/// Bytes a grid point holds while a landscape is built and written: its loss, the file's
/// copy and the figures' (the command line's bound since issue 17).
pub const BYTES_PER_POINT: f64 = 32.0;

/// The options' own bounds (the grid's size, a zoom's half-width), before any run is read.
pub fn check_options(opts: &Options) -> Result<(), LandscapeError> {
    if let Some(h) = opts.half_width {
        if !(h.is_finite() && h > 0.0) {
            return Err(LandscapeError(format!(
                "--half-width {h}: give a positive number (the axes' half-width in plane units)"
            )));
        }
    }
    if opts.grid < 3 {
        return Err(LandscapeError(format!(
            "--grid {}: use at least 3 points per axis (51 by default)",
            opts.grid
        )));
    }
    check_grid(opts.grid, BYTES_PER_POINT, 0.0, "points")
}

/// `--grid n` (n² points of `bytes` and `work` multiply-adds each) against the memory and work
/// budgets (`run::limits`), refused with the largest grid that fits. Shared by every grid a
/// user sizes: landscapes, return surfaces, the report's.
pub fn check_grid(n: usize, bytes: f64, work: f64, what: &str) -> Result<(), LandscapeError> {
    let points = (n as f64) * (n as f64);
    let largest = |budget: f64, per: f64| (budget / per).sqrt().floor() as u64;
    let memory = run::limits::memory_budget() as f64;
    if points * bytes > memory {
        return Err(LandscapeError(format!(
            "--grid {n}: {n}² {what} need about {}, more than half this machine's available memory ({}); use at most --grid {}",
            run::limits::bytes(points * bytes),
            run::limits::bytes(memory),
            largest(memory, bytes)
        )));
    }
    let budget = run::limits::work_budget();
    if work > 0.0 && points * work > budget {
        return Err(LandscapeError(format!(
            "--grid {n}: {n}² {what} come to about {:.1e} multiply-adds, beyond {}; use at most --grid {}",
            points * work,
            run::limits::work_budget_words(),
            largest(budget, work)
        )));
    }
    Ok(())
}

/// Index of the snapshot the plane is centred on: the one whose episode the reference batch
/// records (its targets came from it), else the last one (`final`) or episode N's.
pub(crate) fn reference_index(run: &Run, reference: &Reference) -> Result<usize, LandscapeError> {
    let label = reference.label();
    // the actor landscape may use trace probes and no batch: then there is nothing to match
    let batch = run.reference(&label).ok();
    if let Some(s) = batch.as_ref().and_then(|b| b.step) {
        return run.snapshot_of_step(s).ok_or_else(|| {
            LandscapeError(format!(
                "reference batch `{label}` is of step {s}, which has no snapshot (the run stopped before it was written); use --reference final"
            ))
        });
    }
    let recorded = batch.and_then(|b| b.episode);
    if let Some(e) = recorded {
        return run.snapshot_of_episode(e).ok_or_else(|| {
            LandscapeError(format!(
                "reference batch `{label}` is of episode {e}, which has no snapshot yet (a run stopped mid-checkpoint, or still training); use --reference episode-N with N ≤ {}",
                run.episode.last().copied().unwrap_or(0)
            ))
        });
    }
    match reference {
        Reference::Final => Ok(run.step.len() - 1),
        Reference::Step(n) => run.snapshot_of_step(*n).ok_or_else(|| {
            LandscapeError(format!(
                "--reference step-{n}: the run has no snapshot at step {n} (snapshots at steps {:?})",
                run.step
            ))
        }),
        Reference::Episode(n) => run.snapshot_of_episode(*n).ok_or_else(|| {
            LandscapeError(format!(
                "--reference episode-{n}: the run has no snapshot at the end of episode {n} (it ran episodes {}..={})",
                run.episode.first().copied().unwrap_or(0),
                run.episode.last().copied().unwrap_or(0)
            ))
        }),
    }
}

/// What a landscape perturbs: the snapshots of one or more roles of one network, side by side
/// (a copy only when there are several), and each part's network.
struct Net<'a> {
    kind: run::NetKind,
    roles: Vec<Role>,
    snaps: Cow<'a, Matrix>,
    part: &'a run::Net,
}

impl<'a> Net<'a> {
    fn of(run: &'a Run, roles: &[Role]) -> Result<Self, LandscapeError> {
        let mats = roles
            .iter()
            .map(|&r| {
                run.snapshots(r).ok_or_else(|| {
                    LandscapeError(format!("the run has no {} snapshots", r.as_str()))
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        let snaps = match mats.as_slice() {
            [one] => Cow::Borrowed(*one),
            _ => {
                // side by side, row by row in parallel (2 × 108 MB for SB3's SAC critics)
                let (rows, cols): (usize, usize) =
                    (mats[0].rows, mats.iter().map(|m| m.cols).sum());
                let mut data = vec![0.0; rows * cols];
                data.par_chunks_mut(cols.max(1))
                    .enumerate()
                    .for_each(|(k, out)| {
                        let mut at = 0;
                        for m in &mats {
                            out[at..at + m.cols].copy_from_slice(m.row(k));
                            at += m.cols;
                        }
                    });
                Cow::Owned(Matrix { rows, cols, data })
            }
        };
        let kind = roles[0].network().expect("a network role");
        Ok(Net {
            kind,
            roles: roles.to_vec(),
            snaps,
            part: run.analysis().net(kind),
        })
    }

    /// Each part's parameter ranges in the side-by-side vector.
    fn parts(&self) -> impl Iterator<Item = std::ops::Range<usize>> + '_ {
        let p = self.part.n_params();
        (0..self.roles.len()).map(move |i| i * p..(i + 1) * p)
    }

    /// The bias entries held at zero (networks without biases), which no direction moves.
    fn frozen(&self) -> Vec<std::ops::Range<usize>> {
        if self.part.bias {
            return vec![];
        }
        let layers = self.part.mlp.layer_ranges();
        self.parts()
            .flat_map(|r| {
                layers
                    .iter()
                    .map(move |l| r.start + l.bias.start..r.start + l.bias.end)
            })
            .collect()
    }
}

/// A landscape's plane (eq. 2.8 / 4.2): directions from a network's snapshots, centred on
/// snapshot `reference_snapshot`, each snapshot's projection on it and distance off it, and the
/// axes (each the trajectory's extent times the margin, at least `min_half`).
pub struct Plane {
    pub dirs: Directions,
    pub center: Vec<f64>,
    pub reference_snapshot: usize,
    pub trajectory: Vec<[f64; 2]>,
    pub residual: Vec<f64>,
    pub alpha: Vec<f64>,
    pub beta: Vec<f64>,
    /// the axes' half-widths
    pub half: (f64, f64),
}

/// The plane of `landscape --net actor` with the same options: a return surface is drawn on
/// it, so the two grids align point for point.
pub fn actor_plane(run: &Run, opts: &Options) -> Result<Plane, LandscapeError> {
    check_options(opts)?;
    let r_idx = reference_index(run, &opts.reference)?;
    let net = Net::of(run, &[Role::Actor])?;
    plane(run, opts, &net, r_idx)
}

fn plane(run: &Run, opts: &Options, net: &Net, r_idx: usize) -> Result<Plane, LandscapeError> {
    let snaps: &Matrix = &net.snaps;
    // non-finite snapshots make no plane (PCA through them is undefined, and any plane's
    // trajectory is): say which, before PCA reports them as "not moving". rlscape's trainers
    // stop at the last finite snapshot; a recorder may not.
    let bad: Vec<usize> = (0..snaps.rows)
        .filter(|&k| snaps.row(k).iter().any(|v| !v.is_finite()))
        .collect();
    if let (Some(&first), Some(&last)) = (bad.first(), bad.last()) {
        // the finite run is the one before the first bad snapshot: a finite one after it
        // (a recorder that went on) is past the divergence
        let offer = match first.checked_sub(1) {
            Some(k) => format!(
                "; the snapshots are finite up to snapshot {k} (step {}): record the run up to it",
                run.step.get(k).copied().unwrap_or(0)
            ),
            None => "; the first snapshot already is: record finite weights".into(),
        };
        return Err(LandscapeError(format!(
            "{} of the {} {} snapshots hold non-finite values (rows {first}..={last}), so no plane is defined{offer}",
            bad.len(),
            snaps.rows,
            net.kind.as_str()
        )));
    }
    let center = snaps.row(r_idx).to_vec();
    let dirs = match opts.directions {
        DirectionKind::Pca => directions::pca(snaps).map_err(LandscapeError)?,
        DirectionKind::Random => directions::random(center.len(), opts.seed, &net.frozen()),
        DirectionKind::Filter => directions::filter_normalized(
            &net.part.mlp,
            &net.parts().collect::<Vec<_>>(),
            &center,
            opts.seed,
        ),
        DirectionKind::Hessian => {
            let t = hessian::top_pair(run, net.kind, &opts.reference.label(), r_idx, opts.seed)?;
            Directions {
                kind: DirectionKind::Hessian,
                cosine: directions::cosine(&t.delta, &t.eta),
                delta: t.delta,
                eta: t.eta,
                explained_variance: vec![],
                eigenvalues: t.eigenvalues.to_vec(),
            }
        }
    };
    // each snapshot's projection: independent, so in parallel, each by the same sequential
    // code whatever the thread count
    let gram = directions::gram(&dirs);
    let projected: Vec<(f64, f64, f64)> = (0..snaps.rows)
        .into_par_iter()
        .map(|k| directions::project_with(&dirs, &gram, &center, snaps.row(k)))
        .collect();
    let trajectory: Vec<[f64; 2]> = projected.iter().map(|p| [p.0, p.1]).collect();
    let residual = projected.iter().map(|p| p.2).collect();
    let half = |c: usize| {
        let ext = trajectory.iter().map(|p| p[c].abs()).fold(0.0, f64::max);
        opts.half_width
            .unwrap_or((opts.margin * ext).max(opts.min_half))
    };
    let (ha, hb) = (half(0), half(1));
    Ok(Plane {
        dirs,
        center,
        reference_snapshot: r_idx,
        trajectory,
        residual,
        alpha: axis(ha, opts.grid),
        beta: axis(hb, opts.grid),
        half: (ha, hb),
    })
}

/// The core shared by every landscape: the plane ([`plane`]), the loss at every snapshot and
/// at its projection, the loss grid, the indices in plane and grid-relative units, and the
/// JSON.
fn build<L: ParamLoss>(
    run: &Run,
    opts: &Options,
    net: &Net,
    r_idx: usize,
    loss: &L,
    probe: Option<String>,
    tick: &(dyn Fn() + Sync),
) -> Result<Landscape, LandscapeError> {
    check_grid(opts.grid, BYTES_PER_POINT, loss.work(), "points")?;
    let snaps: &Matrix = &net.snaps;
    let lap = |t: &mut std::time::Instant| {
        let s = t.elapsed().as_secs_f64();
        *t = std::time::Instant::now();
        s
    };
    let mut t = std::time::Instant::now();
    let mut seconds = Seconds::default();
    let Plane {
        dirs,
        center,
        trajectory: traj,
        residual,
        alpha,
        beta,
        half: (ha, hb),
        ..
    } = plane(run, opts, net, r_idx)?;
    seconds.directions = lap(&mut t);

    // each snapshot's true loss and plane loss: independent, so in parallel
    let trajectory_loss: Vec<f64> = (0..snaps.rows)
        .into_par_iter()
        .map_init(L::Scratch::default, |scratch, k| {
            loss.eval(snaps.row(k), scratch)
        })
        .collect();
    let plane_loss_at_trajectory: Vec<f64> = traj
        .par_iter()
        .map_init(
            || (L::Scratch::default(), vec![0.0; center.len()]),
            |(scratch, w), &[a, b]| {
                plane_point(&center, &dirs.delta, &dirs.eta, a, b, w);
                loss.eval(w, scratch)
            },
        )
        .collect();
    // the reference is snapshot r_idx, whose loss is already there
    let l_star = trajectory_loss[r_idx];
    seconds.trajectory = lap(&mut t);

    let grid = eval_grid(loss, &center, &dirs.delta, &dirs.eta, &alpha, &beta, tick);
    seconds.grid = lap(&mut t);

    let da = alpha[1] - alpha[0];
    let db = beta[1] - beta[0];
    let plane = indices::GridView {
        alpha: &alpha,
        beta: &beta,
        loss: &grid,
        cell_area: da * db,
    };
    let ix = indices::compute(
        &plane,
        l_star,
        (opts.index.epsilon, opts.index.epsilon),
        &opts.index,
    );
    // grid-relative: each axis over its half-width, areas as fractions of the grid
    let (ra, rb): (Vec<f64>, Vec<f64>) = (
        alpha.iter().map(|a| a / ha).collect(),
        beta.iter().map(|b| b / hb).collect(),
    );
    let rel = indices::GridView {
        alpha: &ra,
        beta: &rb,
        loss: &grid,
        cell_area: 1.0 / (alpha.len() * beta.len()) as f64,
    };
    let ix_rel = indices::compute(&rel, l_star, (0.05, 0.05), &opts.index);

    let nonfinite = grid.iter().filter(|v| !v.is_finite()).count();
    let json = LandscapeJson {
        net: net.kind,
        perturbed: net.roles.clone(),
        loss: serde_json::Value::Null,
        directions: dirs.kind,
        explained_variance: dirs.explained_variance.clone(),
        reference: opts.reference.label(),
        alpha,
        beta,
        trajectory_off_plane: residual.iter().map(|r| *r > opts.off_plane).collect(),
        trajectory: traj,
        indices: ix,
        indices_grid_relative: ix_rel,
        nonfinite_fraction: nonfinite as f64 / grid.len() as f64,
        trajectory_residual: residual,
        trajectory_loss,
        plane_loss_at_trajectory,
        off_plane_threshold: opts.off_plane,
        loss_at_reference: l_star,
        reference_snapshot: r_idx,
        reference_episode: run.episode[r_idx],
        snapshot_episodes: run.episode.clone(),
        weights_settled_at_episode: settled(snaps).map(|k| run.episode[k]),
        direction_cosine: dirs.cosine,
        hessian_eigenvalues: dirs.eigenvalues.clone(),
        seed: opts.seed,
        batch_size: loss.len(),
        probe,
        probe_dropped: None,
        run_status: run.manifest.status.as_str().into(),
        trust_region: None,
    };
    seconds.indices = lap(&mut t);
    Ok(Landscape {
        seconds,
        json,
        loss: grid,
        center,
        delta: dirs.delta,
        eta: dirs.eta,
    })
}

impl Landscape {
    /// Write `landscape.json` and `landscape.safetensors` into `dir` (atomically each).
    pub fn write(&self, dir: &Path) -> Result<(), LandscapeError> {
        std::fs::create_dir_all(dir)
            .map_err(|e| LandscapeError(format!("{}: cannot create ({e})", dir.display())))?;
        let (na, nb) = (self.json.alpha.len(), self.json.beta.len());
        let p = self.center.len();
        let bytes = run::encode(&[
            Tensor::f64("loss", vec![na, nb], &self.loss),
            Tensor::f64("center", vec![p], &self.center),
            Tensor::f64("delta", vec![p], &self.delta),
            Tensor::f64("eta", vec![p], &self.eta),
        ]);
        run::write_atomic(&dir.join("landscape.safetensors"), &bytes)?;
        let json = serde_json::to_vec_pretty(&self.json).expect("landscape serialises");
        run::write_atomic(&dir.join("landscape.json"), &json)?;
        Ok(())
    }

    /// The landscape [`Landscape::write`] wrote into `dir` (its seconds are not stored: zero).
    pub fn read(dir: &Path) -> Result<Landscape, LandscapeError> {
        let jp = dir.join("landscape.json");
        let text = std::fs::read(&jp)
            .map_err(|e| LandscapeError(format!("{}: cannot read ({e})", jp.display())))?;
        let json: LandscapeJson = serde_json::from_slice(&text)
            .map_err(|e| LandscapeError(format!("{}: not a landscape.json ({e})", jp.display())))?;
        let mut t = run::decode(&dir.join("landscape.safetensors"))?;
        let (shape, loss) = t.take("loss", 2, Some(json.alpha.len()))?;
        if shape[1] != json.beta.len() {
            return Err(LandscapeError(format!(
                "{}: loss is {shape:?}, landscape.json's grid {} × {}",
                dir.display(),
                json.alpha.len(),
                json.beta.len()
            )));
        }
        let mut vector = |name: &str| t.take(name, 1, None).map(|(_, v)| v);
        let (center, delta, eta) = (vector("center")?, vector("delta")?, vector("eta")?);
        Ok(Landscape {
            json,
            loss,
            center,
            delta,
            eta,
            seconds: Seconds::default(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::{settled, Matrix};

    fn rows(r: &[[f64; 2]]) -> Matrix {
        Matrix {
            rows: r.len(),
            cols: 2,
            data: r.iter().flatten().copied().collect(),
        }
    }

    /// The first snapshot of the run of identical ones the trajectory ends in.
    #[test]
    fn settled_is_where_the_weights_stop_changing() {
        let m = rows(&[[0.0, 1.0], [0.5, 1.0], [0.7, 0.9], [0.7, 0.9], [0.7, 0.9]]);
        assert_eq!(settled(&m), Some(2));
        // still moving at the end (by one ulp)
        let m = rows(&[[0.0, 1.0], [0.7, 0.9], [0.7, 0.9f64.next_up()]]);
        assert_eq!(settled(&m), None);
        // never moved: settled from the first
        assert_eq!(settled(&rows(&[[1.0, 2.0]; 3])), Some(0));
        assert_eq!(settled(&rows(&[[1.0, 2.0]])), None);
    }
}
