//! The trainer (SPEC §3.2): SB3's `SAC.learn` with one environment, read top to bottom.

use super::agent::{to_f64, Agent, GradLog};
use super::config::SacConfig;
use crate::config::Config;
use crate::replay::{Dtype, ReplayBuffer};
use crate::{Outcome, Progress};
use nn::Scalar;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use run::{RunError, RunWriter};
use std::sync::atomic::{AtomicBool, Ordering};

/// Train SAC with the settings `s` of `cfg`, writing the run. Stops early (status
/// `interrupted`) when `stop` is set, and at the first non-finite or exploded weight or loss
/// (status `diverged`, the snapshots ending at the last finite one).
pub(crate) fn train(
    cfg: &Config,
    s: &SacConfig,
    writer: RunWriter,
    stop: &AtomicBool,
    progress: &mut dyn FnMut(Progress),
) -> Result<Outcome, RunError> {
    match s.dtype {
        Dtype::F32 => train_in::<f32>(cfg, s, writer, stop, progress),
        Dtype::F64 => train_in::<f64>(cfg, s, writer, stop, progress),
    }
}

fn train_in<T: Scalar>(
    cfg: &Config,
    s: &SacConfig,
    mut writer: RunWriter,
    stop: &AtomicBool,
    progress: &mut dyn FnMut(Progress),
) -> Result<Outcome, RunError> {
    let started = std::time::Instant::now();
    let plant = &cfg.plant;
    let (n, m) = (plant.state_dim(), plant.action_dim());
    let bound = plant.action_bound();
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    let mut agent = Agent::<T>::new(s, n, m, &mut rng);
    // exploration, minibatches and noise on their own stream, so they never shift the inits
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    rng.set_stream(1);
    let mut buf = ReplayBuffer::<T>::new(s.buffer_size, n, m);

    let mut x = plant.initial_state();
    let (mut a, mut u) = (vec![0.0; m], vec![0.0; m]);
    let (mut episode, mut t, mut ep_return) = (1u64, 0u64, 0.0);
    let mut last = GradLog::default();
    let mut last_return = f64::NAN;
    let mut step = 0;
    let mut diverged = false;
    // the parameters of the last snapshot: a diverged run's result and `final` batch
    let mut saved = agent.params();
    let mut saved_step = 0;
    agent.snapshot(&mut writer, 0, 0)?;
    writer.checkpoint()?;
    while step < s.total_steps {
        if stop.load(Ordering::Relaxed) {
            break;
        }
        step += 1;
        t += 1;
        // uniform random actions until learning starts, then the stochastic policy
        if step <= s.learning_starts {
            a.iter_mut().for_each(|v| *v = rng.gen_range(-1.0..=1.0));
        } else {
            agent.act(&x, &mut rng, &mut a);
        }
        u.iter_mut().zip(&a).for_each(|(u, &a)| *u = a * bound);
        let x_prev = x.clone();
        let o = plant.step(&mut x, &u);
        let r = -o.cost;
        ep_return += r;
        // termination is done; the time limit truncates without done (SB3)
        buf.push(&x_prev, &a, r, &x, o.failed);
        if step > s.learning_starts {
            for _ in 0..s.gradient_steps {
                last = agent.gradient_step(&buf, s, &mut rng);
            }
        }
        writer.log_step(
            step,
            episode,
            last.td_abs,
            last.critic_loss,
            last.actor_loss,
            o.cost,
            &u,
        )?;
        let rec = &cfg.record;
        if rec.state_every > 0 && step.is_multiple_of(rec.state_every) {
            writer.trace_state(step, &x_prev, last.td_abs)?;
        }
        let is_ref = s.reference_steps.contains(&step);
        let snap_now = step.is_multiple_of(s.snapshot_every) || is_ref || step == s.total_steps;
        // losses every step; the weights every 64 steps and before every snapshot, so
        // snapshots stay finite
        let losses_ok = last.critic_loss.is_finite() && last.actor_loss.is_finite();
        let bad = if !losses_ok {
            Some("critic or actor loss is not finite")
        } else if step.is_multiple_of(64) || snap_now {
            agent.finite_below(s.divergence_threshold)
        } else {
            None
        };
        if let Some(reason) = bad {
            writer.mark_diverged(step, reason);
            diverged = true;
            break;
        }
        if o.failed || t == plant.max_steps() as u64 || !x.iter().all(|v| v.is_finite()) {
            writer.log_episode(episode, t, ep_return, o.failed, s.lr)?;
            last_return = ep_return;
            episode += 1;
            t = 0;
            ep_return = 0.0;
            x = plant.initial_state();
        }
        if snap_now {
            agent.snapshot(&mut writer, step, episode)?;
            (saved, saved_step) = (agent.params(), step);
            if is_ref {
                let b = agent.reference(s, plant, &buf, cfg.seed, step);
                writer.reference(&format!("step-{step}"), &b)?;
            }
            writer.checkpoint()?;
        }
        if step.is_multiple_of(1000) {
            progress(Progress {
                done: step,
                total: s.total_steps,
                unit: "steps",
                message: format!("{} episodes, last return {last_return:.1}", episode - 1),
            });
        }
    }
    // `final` sits at the last snapshot: an interrupted run gets one where it stopped; a
    // diverged run goes back to its last finite one, so no batch comes from broken weights
    if diverged {
        agent.restore(&saved);
    } else if saved_step != step {
        agent.snapshot(&mut writer, step, episode)?;
        saved_step = step;
    }
    let b = agent.reference(s, plant, &buf, cfg.seed, saved_step);
    writer.set_final(b);
    let interrupted = !diverged && step < s.total_steps;
    let manifest = writer.finish(interrupted)?;
    Ok(Outcome {
        manifest,
        critic: to_f64(&agent.critics[0]),
        actor: to_f64(&agent.actor),
        total_steps: step,
        episodes_run: episode - 1,
        wall_seconds: started.elapsed().as_secs_f64(),
    })
}
