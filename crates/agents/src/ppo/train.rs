//! The trainer: SB3's `OnPolicyAlgorithm.learn` (`collect_rollouts`, then `PPO.train`) with one
//! environment, read top to bottom.

use super::agent::{to_f64, Agent, RolloutBuffer, UpdateLog};
use super::config::PpoConfig;
use crate::config::Config;
use crate::replay::Dtype;
use crate::{Outcome, Progress};
use nn::Scalar;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use run::{ReferenceBatch, RunError, RunWriter};
use std::sync::atomic::{AtomicBool, Ordering};

/// Train PPO with the settings `s` of `cfg`, writing the run. Stops early (status
/// `interrupted`) when `stop` is set, and at the first non-finite loss or non-finite or exploded
/// weight (status `diverged`, the snapshots ending at the last finite one).
pub(crate) fn train(
    cfg: &Config,
    s: &PpoConfig,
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
    s: &PpoConfig,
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
    // the actions' draws and the minibatch permutations on their own stream, so they never
    // shift the init
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    rng.set_stream(1);
    let mut buf = RolloutBuffer::<T>::new(n, m);

    let mut x = plant.initial_state();
    let mut v_x = agent.value(&x);
    // SB3's `_last_episode_starts` starts as ones
    let mut episode_start = true;
    let (mut a, mut u) = (vec![T::zero(); m], vec![0.0; m]);
    let (mut episode, mut t, mut ep_return) = (1u64, 0u64, 0.0);
    // the step log's losses: the last update's (means over its minibatches, as SB3 logs
    // them); NaN through the first rollout, which has none
    let mut last = UpdateLog {
        policy_loss: f64::NAN,
        value_loss: f64::NAN,
        ..UpdateLog::default()
    };
    let mut last_return = f64::NAN;
    let mut step = 0u64;
    let mut diverged = false;
    // the last complete rollout as a reference batch: `final`
    let mut last_batch: Option<ReferenceBatch> = None;
    let mut before = agent.theta.clone();
    // whether the last step ended its episode (SB3's `dones` at the rollout's end)
    let mut last_done = false;
    agent.snapshot(&mut writer, 0, 0)?;
    writer.checkpoint()?;
    'learn: while step < s.total_steps {
        // collect_rollouts: n_steps env steps with the current policy
        buf.clear();
        for _ in 0..s.n_steps {
            if stop.load(Ordering::Relaxed) {
                break 'learn;
            }
            step += 1;
            t += 1;
            let (lp, v) = agent.sample(&x, &mut rng, &mut a);
            // the sample clipped to the action space before the plant steps; the buffer
            // keeps the unclipped one (SB3's `clipped_actions`)
            for (u, &a) in u.iter_mut().zip(&a) {
                *u = Scalar::to_f64(a).clamp(-bound, bound);
            }
            let x_prev = x.clone();
            let o = plant.step(&mut x, &u);
            let r = -o.cost;
            ep_return += r;
            let failed = o.failed || !x.iter().all(|v| v.is_finite());
            // Gymnasium's truncation: the time limit, when the step did not also terminate
            let truncated = !failed && t == plant.max_steps() as u64;
            let v_next = if failed { T::zero() } else { agent.value(&x) };
            // SB3 bootstraps a truncated episode into its last reward: r + γ·V(terminal state)
            let r_buf = c::<T>(r)
                + if truncated {
                    c::<T>(s.gamma) * v_next
                } else {
                    T::zero()
                };
            buf.obs.extend(x_prev.iter().map(|&v| c::<T>(v)));
            buf.actions.extend_from_slice(&a);
            buf.rewards.push(r_buf);
            buf.episode_starts
                .push(if episode_start { T::one() } else { T::zero() });
            buf.values.push(v);
            buf.log_probs.push(lp);
            buf.plant_rewards.push(r);
            buf.next_obs.extend_from_slice(&x);
            buf.dones.push(if failed { 1.0 } else { 0.0 });
            // the one-step TD residual δ = r + γ(1 − d)V(s′) − V(s) of the current value net
            let td = r + if failed {
                0.0
            } else {
                s.gamma * Scalar::to_f64(v_next)
            } - Scalar::to_f64(v);
            writer.log_step(
                step,
                episode,
                td,
                last.value_loss,
                last.policy_loss,
                o.cost,
                &u,
            )?;
            let rec = &cfg.record;
            if rec.state_every > 0 && step.is_multiple_of(rec.state_every) {
                writer.trace_state(step, &x_prev, td)?;
            }
            last_done = failed || truncated;
            if last_done {
                writer.log_episode(episode, t, ep_return, failed, s.learning_rate)?;
                last_return = ep_return;
                episode += 1;
                t = 0;
                ep_return = 0.0;
                x = plant.initial_state();
                v_x = agent.value(&x);
            } else {
                v_x = v_next;
            }
            episode_start = last_done;
            if step.is_multiple_of(1000) {
                progress(Progress {
                    done: step,
                    total: s.total_steps,
                    unit: "steps",
                    message: format!("{} episodes, last return {last_return:.1}", episode - 1),
                });
            }
        }
        // V of the state the next rollout starts from (the reset state after a done), masked
        // by the last done: SB3's `compute_returns_and_advantage(last_values, dones)`
        buf.compute_returns_and_advantage(v_x, last_done, s.gamma, s.gae_lambda);
        // the rollout's snapshot first, then the update, then its result at the same step
        agent.snapshot(&mut writer, step, episode)?;
        before.clone_from(&agent.theta);
        let batch = agent.reference(&buf, s.gamma, step);
        let prev = step - s.n_steps as u64;
        if s.reference_steps.iter().any(|&r| r > prev && r <= step) {
            writer.reference(&format!("step-{step}"), &batch)?;
        }
        last_batch = Some(batch);
        let log = agent.update(&buf, s, &mut rng);
        let bad = if !log.finite {
            Some("value or policy loss is not finite")
        } else {
            agent.finite_below(s.divergence_threshold)
        };
        if let Some(reason) = bad {
            writer.mark_diverged(step, reason);
            diverged = true;
            break;
        }
        last = log;
        agent.snapshot(&mut writer, step, episode)?;
        writer.checkpoint()?;
    }
    // `final`: the last complete rollout, read against its own (before-update) snapshot; a
    // run stopped inside its first rollout gives that partial rollout, collected by snapshot 0
    if diverged {
        agent.theta.clone_from(&before);
    }
    let b = match last_batch {
        Some(b) => b,
        None => {
            buf.compute_returns_and_advantage(v_x, last_done, s.gamma, s.gae_lambda);
            agent.reference(&buf, s.gamma, 0)
        }
    };
    writer.set_final(b);
    let interrupted = !diverged && step < s.total_steps;
    let manifest = writer.finish(interrupted)?;
    Ok(Outcome {
        manifest,
        critic: to_f64(agent.critic()),
        actor: to_f64(agent.actor()),
        total_steps: step,
        episodes_run: episode - 1,
        wall_seconds: started.elapsed().as_secs_f64(),
    })
}

fn c<T: Scalar>(v: f64) -> T {
    <T as Scalar>::from_f64(v)
}
