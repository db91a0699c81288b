//! The Hessians of a run's losses at a snapshot (the critic match loss, the actor loss), the
//! curvature summaries `geometry` and `--directions hessian` take from them, and the `hessian`
//! request: its options, its bounds on memory and work, and its report.

use super::*;

// which loss's Hessian (`NetKind`): the critic match loss (eq. 2.9 / 4.3, the analysis section's critics
// side by side) or the actor loss (eq. 4.4, TD3's −Q₁ or SAC's soft loss, in the actor's
// weights with the critics frozen at the same snapshot)
use run::NetKind;

fn finite_row(run: &run::Run, role: run::Role, k: usize) -> Result<&[f64], LandscapeError> {
    let s = run
        .snapshots(role)
        .ok_or_else(|| LandscapeError(format!("the run has no {} snapshots", role.as_str())))?;
    if k >= s.rows {
        return Err(LandscapeError(format!(
            "--snapshot {k}: the run has {} snapshots (0..={})",
            s.rows,
            s.rows.saturating_sub(1)
        )));
    }
    let row = s.row(k);
    if let Some(i) = row.iter().position(|v| !v.is_finite()) {
        return Err(LandscapeError(format!(
            "snapshot {k} of {} holds a non-finite weight (entry {i}, {}): its Hessian is undefined; pick a finite snapshot with --snapshot",
            role.as_str(),
            row[i]
        )));
    }
    Ok(row)
}

/// Calls `f` with the Hessian of `target`'s loss at snapshot `k`, on reference batch `label`
/// (its frozen targets for the critic; its probe states for the actor, as `landscape --net
/// actor` takes them).
pub fn with_hessian<R>(
    run: &run::Run,
    target: NetKind,
    label: &str,
    k: usize,
    f: impl FnOnce(&dyn Hessian) -> R,
) -> Result<R, LandscapeError> {
    let a = run.analysis();
    match target {
        NetKind::Critic => {
            let b = run.reference(label)?;
            let data = crate::critic::match_data(a, &b, label)?;
            let net = &a.networks.critic;
            let ws = a
                .critic_loss
                .critics
                .iter()
                .map(|&r| finite_row(run, r, k))
                .collect::<Result<Vec<_>, _>>()?;
            let h = MatchHessian::with_penalty(
                &net.mlp,
                ws,
                &data.inputs,
                &data.targets,
                a.critic_loss.coefficient,
                &frozen_biases(&net.mlp, net.bias),
                &data.penalty,
            );
            Ok(f(&h))
        }
        NetKind::Actor => {
            let w = finite_row(run, run::Role::Actor, k)?;
            let frozen = frozen_biases(&a.networks.actor.mlp, a.networks.actor.bias);
            match &a.actor_loss {
                run::ActorLoss::None => Err(LandscapeError(
                    "the run's policy has no loss of its own (analysis.actor_loss.kind = \"none\", DQN's greedy policy), so it has no Hessian; take the critic's".into(),
                )),
                run::ActorLoss::ClippedSurrogate { .. } | run::ActorLoss::PolicyGradient { .. } => {
                    // the reference policy of the KL is not read: any snapshot serves
                    let pl = crate::policy::PolicyLoss::of_run(run, label, k, true)?;
                    let h = crate::policy::PolicyHessian { loss: &pl, w, frozen };
                    Ok(f(&h))
                }
                run::ActorLoss::Soft { critics } => {
                    for &c in critics {
                        finite_row(run, c, k)?;
                    }
                    let (sl, _) = crate::actor::soft_actor_loss(run, label, k, critics)?;
                    let h = SoftActorHessian::new(&sl, w, frozen);
                    Ok(f(&h))
                }
                run::ActorLoss::CriticValue {
                    critic,
                    sign,
                    probe,
                } => {
                    let p = crate::actor::probe_states(run, label, *probe)?;
                    let al = crate::actor::ActorLoss::new(
                        &a.networks.actor.mlp,
                        &a.networks.critic.mlp,
                        finite_row(run, *critic, k)?,
                        p.states,
                        *sign,
                    )?;
                    let h = ActorValueHessian::new(&al, w, frozen);
                    Ok(f(&h))
                }
            }
        }
    }
}

/// The curvature of the critic match loss at one snapshot.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Curvature {
    pub top: f64,
    pub bottom: f64,
    /// λmin / λmax
    pub ratio: f64,
    /// Hutchinson's estimate
    pub trace: f64,
}

/// Hutchinson samples a snapshot gets over training.
pub const TRACE_SAMPLES: usize = 10;

/// The curvature of `run`'s critic match loss (its critics side by side: a block-diagonal
/// Hessian) at snapshot `k`, on reference batch `label`'s frozen targets.
pub fn match_curvature(run: &run::Run, label: &str, k: usize) -> Result<Curvature, LandscapeError> {
    with_hessian(run, NetKind::Critic, label, k, |h| {
        let s = lanczos(h, &LanczosOptions::new(1))?;
        let (t, b) = (s.top[0], s.bottom[0]);
        Ok(Curvature {
            top: t,
            bottom: b,
            ratio: if t != 0.0 { b / t } else { f64::NAN },
            trace: hutchinson_trace(h, TRACE_SAMPLES, 1),
        })
    })?
}

/// The unit eigenvectors of the two largest eigenvalues of `target`'s loss at one snapshot,
/// and the two eigenvalues: `--directions hessian`'s plane.
pub struct TopPair {
    pub eigenvalues: [f64; 2],
    pub delta: Vec<f64>,
    pub eta: Vec<f64>,
}

/// [`TopPair`] at snapshot `k`, by Lanczos from a start seeded with `seed`.
pub fn top_pair(
    run: &run::Run,
    target: NetKind,
    label: &str,
    k: usize,
    seed: u64,
) -> Result<TopPair, LandscapeError> {
    with_hessian(run, target, label, k, |h| {
        let o = LanczosOptions {
            top: 2,
            bottom: 0,
            vectors: 2,
            seed,
            ..LanczosOptions::new(2)
        };
        let mut s = lanczos(h, &o)?;
        let eta = s.vectors.pop().expect("two vectors");
        let delta = s.vectors.pop().expect("two vectors");
        Ok(TopPair {
            eigenvalues: [s.top[0], s.top[1]],
            delta,
            eta,
        })
    })?
}

/// `rlscape hessian`'s choices.
#[derive(Clone, Debug)]
pub struct Options {
    pub target: NetKind,
    pub reference: crate::Reference,
    /// the snapshot (default: the reference's)
    pub snapshot: Option<usize>,
    pub top: usize,
    pub bottom: usize,
    /// the whole Hessian (`Some(true)`), Lanczos (`Some(false)`), or the whole Hessian up to
    /// [`EXACT_AUTO`] free parameters (`None`)
    pub exact: Option<bool>,
    /// Lanczos's step limit (default 10k + 100 for k = max(top, bottom))
    pub max_steps: Option<usize>,
    pub trace_samples: usize,
    pub density_vectors: usize,
    pub density_steps: usize,
    pub seed: u64,
    /// bytes the Lanczos basis may hold (the CLI gives half the available memory)
    pub memory: u64,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            target: NetKind::Critic,
            reference: crate::Reference::Final,
            snapshot: None,
            top: 20,
            bottom: 5,
            exact: None,
            max_steps: None,
            trace_samples: 50,
            density_vectors: 4,
            density_steps: 80,
            seed: 0,
            memory: u64::MAX,
        }
    }
}

/// `hessian.json`.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Report {
    pub net: NetKind,
    /// the loss as the run's analysis section defines it
    pub loss: serde_json::Value,
    pub reference: String,
    pub snapshot: usize,
    pub step: u64,
    pub parameters: usize,
    pub free_parameters: usize,
    /// "exact" (every eigenvalue of the formed Hessian) or "lanczos"
    pub method: String,
    /// descending
    pub top: Vec<f64>,
    /// ascending
    pub bottom: Vec<f64>,
    /// Lanczos's residual bounds (zero for the exact method)
    pub residual_top: Vec<f64>,
    pub residual_bottom: Vec<f64>,
    pub lanczos_steps: usize,
    /// of which this many were orthogonalised against the whole basis
    pub lanczos_reorthogonalised: usize,
    pub converged: bool,
    /// every eigenvalue, descending (exact method only)
    pub spectrum: Option<Vec<f64>>,
    /// Hutchinson's estimate, and the exact trace when the spectrum is known
    pub trace: f64,
    pub trace_samples: usize,
    pub trace_exact: Option<f64>,
    pub density: Density,
    /// wall-clock seconds: the extremes, the trace, the density (not written, so the file is
    /// the same bits on every run)
    #[serde(skip)]
    pub seconds: [f64; 3],
}

/// The spectrum of `o.target`'s loss at one snapshot: its extremes (exactly, or by Lanczos),
/// Hutchinson's trace and the SLQ density.
pub fn analyse(run: &run::Run, o: &Options) -> Result<Report, LandscapeError> {
    analyse_with(run, o, &|_| {})
}

/// A Hessian whose products are counted, for a progress bar.
struct Counted<'a> {
    h: &'a dyn Hessian,
    tick: &'a (dyn Fn() + Sync),
}

impl Hessian for Counted<'_> {
    fn dim(&self) -> usize {
        self.h.dim()
    }
    fn frozen(&self) -> &[std::ops::Range<usize>] {
        self.h.frozen()
    }
    fn apply(&self, v: &[f64]) -> Vec<f64> {
        let hv = self.h.apply(v);
        (self.tick)();
        hv
    }
    fn work(&self) -> f64 {
        self.h.work()
    }
}

/// [`analyse`], with `progress` called once with the Hessian–vector products planned (at
/// most: Lanczos may converge sooner) and then once after each product, with 0.
pub fn analyse_with(
    run: &run::Run,
    o: &Options,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Report, LandscapeError> {
    for (v, what, hint) in [
        (o.top, "--top", "the count of largest eigenvalues"),
        (
            o.density_vectors,
            "--density-vectors",
            "SLQ's start vectors",
        ),
        (o.density_steps, "--density-steps", "SLQ's Lanczos steps"),
        (o.trace_samples, "--trace-samples", "Hutchinson's samples"),
    ] {
        if v == 0 {
            return Err(LandscapeError(format!(
                "{what} 0: give at least 1 ({hint})"
            )));
        }
    }
    let label = o.reference.label();
    let k = match o.snapshot {
        Some(k) => k,
        None => crate::reference_index(run, &o.reference)?,
    };
    let step = run.step.get(k).copied().unwrap_or(0);
    let a = run.analysis();
    let loss = match o.target {
        NetKind::Critic => serde_json::to_value(&a.critic_loss),
        NetKind::Actor => serde_json::to_value(&a.actor_loss),
    }
    .expect("serialises");
    with_hessian(run, o.target, &label, k, |h| {
        let free = free_count(h);
        for (v, what) in [(o.top, "--top"), (o.bottom, "--bottom")] {
            if v > free {
                return Err(LandscapeError(format!(
                    "{what} {v}: the {} loss has {free} free parameters, so at most {free} eigenvalues; ask for at most {free}",
                    o.target.as_str()
                )));
            }
        }
        let exact_wanted = o.exact.unwrap_or(free <= EXACT_AUTO);
        // the basis Lanczos may keep: steps × parameters in f64 (SLQ's is density_steps long)
        let want = o.top.max(o.bottom);
        let steps = if exact_wanted {
            0
        } else {
            o.max_steps
                .unwrap_or(LanczosOptions::new(want).max_steps)
                .max(want + 1)
                .min(free)
        };
        // the work: one product a Lanczos step (or the exact method's one a parameter), one a
        // trace sample, one an SLQ step; each count checked with the others as asked
        let hv = h.work();
        let extremes = if exact_wanted { free } else { steps } as f64;
        let density = (o.density_vectors * o.density_steps.min(free)) as f64;
        let trace = o.trace_samples as f64;
        // the field of the largest share is named, with its largest value beside the others
        let shares = [
            ("--trace-samples", o.trace_samples, 1.0, trace),
            (
                "--density-vectors",
                o.density_vectors,
                o.density_steps.min(free) as f64,
                density,
            ),
            ("--max-steps", steps, 1.0, extremes),
        ];
        let products = trace + density + extremes;
        let budget = run::limits::work_budget();
        if products * hv > budget {
            let (field, v, per, share) = shares
                .iter()
                .copied()
                .max_by(|a, b| a.3.total_cmp(&b.3))
                .expect("three shares");
            let room = budget / hv - (products - share);
            return Err(LandscapeError(format!(
                "{field} {v}: {products:.1e} Hessian-vector products of about {hv:.1e} multiply-adds each come to about {:.1e}, beyond {}; use at most {field} {:.0}",
                products * hv,
                run::limits::work_budget_words(),
                (room.max(0.0) / per).floor()
            )));
        }
        let bytes = steps.max(o.density_steps.min(free)) as u64 * h.dim() as u64 * 8;
        if bytes > o.memory {
            return Err(LandscapeError(format!(
                "--top {} --bottom {}: Lanczos may keep {steps} vectors of {} parameters ({:.1} GB), more than half this machine's available memory; ask for fewer eigenvalues (each needs a vector), or fewer steps with --max-steps and --density-steps",
                o.top,
                o.bottom,
                h.dim(),
                bytes as f64 / 1e9
            )));
        }
        progress((extremes + trace + density) as u64);
        let tick = || progress(0);
        let counted = Counted { h, tick: &tick };
        let h: &dyn Hessian = &counted;
        let t0 = std::time::Instant::now();
        let (top, bottom, rt, rb, (steps, reorth), converged, spectrum, method) = if exact_wanted {
            let ev = exact(h)?;
            let top: Vec<f64> = ev.iter().take(o.top).copied().collect();
            let bottom: Vec<f64> = ev.iter().rev().take(o.bottom).copied().collect();
            let (rt, rb) = (vec![0.0; top.len()], vec![0.0; bottom.len()]);
            (top, bottom, rt, rb, (0, 0), true, Some(ev), "exact")
        } else {
            let mut lo = LanczosOptions {
                top: o.top,
                bottom: o.bottom,
                seed: o.seed,
                ..LanczosOptions::new(o.top.max(o.bottom))
            };
            if let Some(m) = o.max_steps {
                lo.max_steps = m;
            }
            let s = lanczos(h, &lo)?;
            (
                s.top,
                s.bottom,
                s.residual_top,
                s.residual_bottom,
                (s.steps, s.reorthogonalised),
                s.converged,
                None,
                "lanczos",
            )
        };
        let t1 = std::time::Instant::now();
        let trace = hutchinson_trace(h, o.trace_samples, o.seed.wrapping_add(1));
        let t2 = std::time::Instant::now();
        let density = slq(
            h,
            o.density_vectors,
            o.density_steps,
            o.seed.wrapping_add(2),
            512,
        );
        let t3 = std::time::Instant::now();
        Ok(Report {
            net: o.target,
            loss,
            reference: label.clone(),
            snapshot: k,
            step,
            parameters: h.dim(),
            free_parameters: free,
            method: method.into(),
            top,
            bottom,
            residual_top: rt,
            residual_bottom: rb,
            lanczos_steps: steps,
            lanczos_reorthogonalised: reorth,
            converged,
            trace_exact: spectrum.as_ref().map(|e| e.iter().sum()),
            spectrum,
            trace,
            trace_samples: o.trace_samples,
            density,
            seconds: [
                (t1 - t0).as_secs_f64(),
                (t2 - t1).as_secs_f64(),
                (t3 - t2).as_secs_f64(),
            ],
        })
    })?
}
