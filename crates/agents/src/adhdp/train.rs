//! The episode loop: train ADHDP on the plant, writing the run (SPEC §4).

use super::config::{AdhdpConfig, Bootstrap, TdForm};
use super::learner::{Episode, Learner};
use crate::config::Config;
use crate::{Outcome, Progress};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use run::{RunError, RunWriter};
use std::sync::atomic::{AtomicBool, Ordering};

/// Train ADHDP with the settings `a` of `cfg`, writing the run into `writer`. Stops early
/// (status `interrupted`) when `stop` is set; marks the run `diverged` on non-finite or
/// exploding weights and losses.
pub(crate) fn train(
    cfg: &Config,
    a: &AdhdpConfig,
    mut writer: RunWriter,
    stop: &AtomicBool,
    progress: &mut dyn FnMut(Progress),
) -> Result<Outcome, RunError> {
    let started = std::time::Instant::now();
    let plant = &cfg.plant;
    let (n, m) = (plant.state_dim(), plant.action_dim());
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    let mut learner = Learner::new(a, plant, &mut rng);
    // Exploration noise draws come from their own stream so they never shift the inits.
    let mut noise_rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    noise_rng.set_stream(1);
    let bound = plant.action_bound();

    let mut critic_lr0 = a.critic_lr;
    let critic_lr_max = a.critic_lr * a.critic_lr_cap;
    let mut step_total: u64 = 0;
    // the largest |TD| of the current bin of `state_every` steps: (|TD|, step, state, TD)
    let mut peak: Option<(f64, u64, Vec<f64>, f64)> = None;
    let mut episodes_run = 0;
    let mut episode = Episode::default();
    let mut diverged = false;
    let mut last_snapshot = (learner.critic_weights(), learner.actor_weights());
    // Snapshot 0 is the initialisation: the optimisation path starts where training did, and a
    // run that diverges in its first episode still has a finite snapshot to analyse.
    snapshot(&mut writer, 0, 0, &last_snapshot)?;
    // the actor trace starts at step 0 too, so the time–TD–actor view starts where training did
    if cfg.record.trace_every > 0 {
        writer.trace_actor(0, &learner.actor_f64())?;
    }
    writer.checkpoint()?;

    let mut x = vec![0.0; n];
    let mut x_prev = vec![0.0; n];
    let mut u = vec![0.0; m];
    let mut u_prev = vec![0.0; m];

    // u = clip(π(x) + σ·bound·ξ) — noise in normalised action units, before clipping (SPEC §3.1),
    // σ decaying linearly from noise_sigma to noise_sigma_final over noise_decay_steps
    let act =
        |learner: &mut Learner, x: &[f64], u: &mut [f64], noise_rng: &mut ChaCha8Rng, step: u64| {
            learner.act(x, u);
            let frac = (step as f64 / a.noise_decay_steps.max(1) as f64).min(1.0);
            let sigma = a.noise_sigma
                + (a.noise_sigma_final.unwrap_or(a.noise_sigma) - a.noise_sigma) * frac;
            if sigma > 0.0 {
                for ui in u.iter_mut() {
                    let xi: f64 = StandardNormal.sample(noise_rng);
                    *ui = (*ui + sigma * bound * xi).clamp(-bound, bound);
                }
            }
        };
    let rec = &cfg.record;

    'episodes: for ep in 1..=a.episodes {
        if stop.load(Ordering::Relaxed) {
            break;
        }
        episode.clear();
        x.copy_from_slice(&plant.initial_state());
        act(&mut learner, &x, &mut u, &mut noise_rng, step_total);
        let critic_lr_ep = critic_lr0;
        let mut ep_return = 0.0;
        let mut failed = false;
        let mut t: u64 = 0;
        while t < plant.max_steps() as u64 {
            t += 1;
            step_total += 1;
            let (lc, la) = match &a.lr_decay {
                None => (critic_lr_ep, a.actor_lr),
                Some(d) => {
                    let clock = if d.per_episode { t } else { step_total };
                    let k = ((clock - 1) / d.every) as f64 * d.decrement;
                    (
                        (critic_lr_ep - k).max(d.final_lr),
                        (a.actor_lr - k).max(d.final_lr),
                    )
                }
            };
            x_prev.copy_from_slice(&x);
            u_prev.copy_from_slice(&u);
            let outcome = plant.step(&mut x, &u_prev);
            let r = outcome.cost;
            failed = outcome.failed;
            ep_return += r;
            // u(t) = π(x(t)), the actor's action at the new state (also at a failed one); the
            // policy bootstrap evaluates it inside the update
            if a.form == TdForm::Thesis || a.bootstrap == Bootstrap::Taken {
                learner.act(&x, &mut u);
            }
            let log = learner.update(
                &x_prev,
                &u_prev,
                r,
                &x,
                &mut u,
                failed,
                lc,
                la,
                step_total,
                &mut noise_rng,
            );
            // the action actually applied next: the updated actor's, with its exploration noise
            if !failed {
                act(&mut learner, &x, &mut u, &mut noise_rng, step_total);
            }
            // the reference batch's bootstrap action: the one taken (ch.2) or ũ (ch.4)
            episode.next_actions.extend_from_slice(match a.bootstrap {
                Bootstrap::Taken => &u,
                Bootstrap::Policy => learner.bootstrap_action(),
            });

            writer.log_step(
                step_total,
                ep,
                log.td_error,
                log.critic_loss,
                log.actor_signal,
                r,
                &u_prev,
            )?;
            if rec.trace_every > 0 && step_total.is_multiple_of(rec.trace_every) {
                writer.trace_actor(step_total, &learner.actor_f64())?;
            }
            if rec.state_every > 0 {
                // the bin's peak: the finite TD of largest magnitude since the last bin ended
                let m = log.td_error.abs();
                if m.is_finite() && peak.as_ref().is_none_or(|p| m > p.0) {
                    peak = Some((m, step_total, x_prev.clone(), log.td_error));
                }
                if step_total.is_multiple_of(rec.state_every) {
                    writer.trace_state(step_total, &x_prev, log.td_error)?;
                    if let Some((_, s, x, td)) = peak.take() {
                        writer.trace_peak(s, &x, td)?;
                    }
                }
            }
            episode.states.extend_from_slice(&x_prev);
            episode.actions.extend_from_slice(&u_prev);
            // the cost the critic trained on (eq. 4.8), so the batch's targets are its targets
            episode.costs.push(r / a.cost_divisor);
            episode.next_states.extend_from_slice(&x);
            episode.dones.push(if failed { 1.0 } else { 0.0 });

            // The TD error every step; the weights (a full scan of both nets) every 64 steps and
            // before every episode-end snapshot, so snapshots stay finite.
            let scan = failed || t == plant.max_steps() as u64 || step_total.is_multiple_of(64);
            let (critic_ok, actor_ok) = if scan {
                learner.finite_below(a.divergence_threshold)
            } else {
                (true, true)
            };
            let bad = if !log.td_error.is_finite() {
                Some("TD error is not finite")
            } else if !critic_ok {
                Some("critic weights are non-finite or exploded")
            } else if !actor_ok {
                Some("actor weights are non-finite or exploded")
            } else {
                None
            };
            if let Some(reason) = bad {
                writer.mark_diverged(step_total, reason);
                diverged = true;
                break 'episodes;
            }
            if failed {
                break;
            }
        }
        episodes_run = ep;
        writer.log_episode(ep, t, ep_return, failed, critic_lr_ep)?;
        last_snapshot = (learner.critic_weights(), learner.actor_weights());
        snapshot(&mut writer, step_total, ep, &last_snapshot)?;
        let mut batch = learner.reference(&episode, a.gamma, n, m);
        batch.episode = Some(ep);
        if cfg.record.reference_episodes.contains(&ep) {
            writer.reference(&format!("episode-{ep}"), &batch)?;
        }
        // "final" is always the last completed episode, so a killed run stays analysable
        writer.set_final(batch);
        writer.checkpoint_soon()?;
        critic_lr0 = (critic_lr0 * a.critic_lr_growth).min(critic_lr_max);
        progress(Progress {
            done: ep,
            total: a.episodes,
            unit: "episodes",
            message: format!("{t} steps{}", if failed { ", failed" } else { "" }),
        });
    }
    let interrupted = !diverged && episodes_run < a.episodes;
    // the last, partial bin
    if let Some((_, s, x, td)) = peak.take() {
        writer.trace_peak(s, &x, td)?;
    }
    let manifest = writer.finish(interrupted)?;
    // a diverged run's result is its last finite snapshot
    let (critic_w, actor_w) = if diverged {
        last_snapshot
    } else {
        (learner.critic_weights(), learner.actor_weights())
    };
    Ok(Outcome {
        manifest,
        critic: critic_w,
        actor: actor_w,
        total_steps: step_total,
        episodes_run,
        wall_seconds: started.elapsed().as_secs_f64(),
    })
}

/// One snapshot row: (critic, actor) weights.
fn snapshot(
    writer: &mut RunWriter,
    step: u64,
    episode: u64,
    (critic, actor): &(Vec<f64>, Vec<f64>),
) -> Result<(), RunError> {
    writer.snapshot(step, episode, &[("critic", critic), ("actor", actor)])
}
