//! Turning runs, rollouts and landscapes into figures (the figures crate draws; this maps data).
//! Every function writes PNG and SVG files; a failure to write is an [`Error::Output`].

use crate::Result;
use figures::{Panel, Series};
use plants::Plant;
use std::path::Path;

mod of_analyses;
mod of_landscape;
mod of_simulate;
pub use of_analyses::{robustness, scan, surface, write_geometry, write_hessian, write_stability};
pub use of_landscape::{landscape, movie_gif};
pub(crate) use of_landscape::{same_as_final, Drawn};
pub use of_simulate::pd_baseline;

/// At most ~`n` points: means over equal windows (keeps the trend of 10⁶-step logs drawable).
fn downsample(xs: &[f64], ys: &[f64], n: usize) -> Vec<(f64, f64)> {
    let w = xs.len().div_ceil(n.max(1)).max(1);
    xs.chunks(w)
        .zip(ys.chunks(w))
        .map(|(x, y)| {
            let fin: Vec<f64> = y.iter().copied().filter(|v| v.is_finite()).collect();
            let m = if fin.is_empty() {
                f64::NAN
            } else {
                fin.iter().sum::<f64>() / fin.len() as f64
            };
            (x[0], m)
        })
        .collect()
}

/// At most ~`n` points over a log x axis (positive `xs`, ascending): means over windows equal in
/// log x, so the first steps keep their detail (on a 10⁶-step log axis the first 1 % is two
/// thirds of the width, where even windows put 30 points).
fn downsample_log(xs: &[f64], ys: &[f64], n: usize) -> Vec<(f64, f64)> {
    let (Some(&x0), Some(&x1)) = (xs.iter().find(|&&x| x > 0.0), xs.last()) else {
        return vec![];
    };
    let span = (x1 / x0).ln().max(f64::MIN_POSITIVE);
    let bin = |x: f64| ((n as f64 * (x / x0).ln() / span).floor() as i64).min(n as i64);
    let mut out: Vec<(f64, f64)> = vec![];
    let mut at: Option<(i64, f64, f64, usize)> = None; // bin, first x, sum, count
    let flush = |a: Option<(i64, f64, f64, usize)>, out: &mut Vec<(f64, f64)>| {
        if let Some((_, x, sum, k)) = a {
            out.push((x, if k > 0 { sum / k as f64 } else { f64::NAN }));
        }
    };
    for (&x, &y) in xs.iter().zip(ys).filter(|(x, _)| **x > 0.0) {
        let b = bin(x);
        if at.is_some_and(|a| a.0 != b) {
            flush(at.take(), &mut out);
        }
        let a = at.get_or_insert((b, x, 0.0, 0));
        if y.is_finite() {
            a.2 += y;
            a.3 += 1;
        }
    }
    flush(at, &mut out);
    out
}

/// Whether a run learnt in its first few percent: its episodes failed until one did not, and
/// those failures took under 5 % of its steps (a cart-pole that balances from episode 13 of
/// 100, 8 700 of 870 000 steps). Its training curves then take a log step axis, on which the
/// learning is two thirds of the width instead of 1 %.
fn learnt_early(eps: &[run::EpisodeRow]) -> bool {
    let Some(first_ok) = eps.iter().position(|e| !e.failed) else {
        return false;
    };
    let before: u64 = eps[..first_ok].iter().map(|e| e.steps).sum();
    let all: u64 = eps.iter().map(|e| e.steps).sum();
    before > 0 && (before as f64) < 0.05 * all as f64
}

fn series(name: &str, points: Vec<(f64, f64)>) -> Series {
    Series {
        name: name.into(),
        points,
    }
}

fn panel(title: &str, y_label: &str, series: Vec<Series>, log_y: bool) -> Panel {
    Panel {
        title: title.into(),
        y_label: y_label.into(),
        series,
        log_y,
    }
}

/// Panels of a state/action history, grouped the way the thesis plots them.
fn history_panels(
    plant: &Plant,
    t: &[f64],
    states: &[Vec<f64>],
    actions: &[Vec<f64>],
) -> Vec<Panel> {
    let names: Vec<&str> = plant.state_names().into_iter().map(greek).collect();
    let groups = plant.state_groups();
    let actuator = plant.action_label();
    let mut out: Vec<Panel> = groups
        .into_iter()
        .map(|g| {
            let s = g
                .states
                .map(|i| {
                    series(
                        names[i],
                        t.iter().zip(states).map(|(t, x)| (*t, x[i])).collect(),
                    )
                })
                .collect();
            panel(g.title, g.unit, s, false)
        })
        .collect();
    let m = actions.first().map(|a| a.len()).unwrap_or(0);
    let acts = (0..m)
        .map(|i| {
            series(
                &format!("u{}", ["₁", "₂", "₃"].get(i).copied().unwrap_or("")),
                t.iter().zip(actions).map(|(t, a)| (*t, a[i])).collect(),
            )
        })
        .collect();
    out.push(panel(
        &format!("Actor output u ({actuator})"),
        "u",
        acts,
        false,
    ));
    out
}

/// A state's name as the thesis writes it.
pub(crate) fn greek(name: &str) -> &str {
    match name {
        "phi" => "φ",
        "theta" => "θ",
        "psi" => "ψ",
        "dpsi" => "dψ/dt",
        "dh" => "dh/dt",
        "w1" => "ω₁",
        "w2" => "ω₂",
        "w3" => "ω₃",
        "q0" => "q₀",
        "q1" => "q₁",
        "q2" => "q₂",
        "q3" => "q₃",
        other => other,
    }
}

/// steps shown in the zoomed history of a long episode
const ZOOM_STEPS: usize = 250;
/// steps shown in the zoomed evaluation rollout: a balanced cart-pole switches every 2–3 steps,
/// so 100 steps draw some 20 periods apart (250 still read as a band)
const ROLLOUT_ZOOM: usize = 100;

/// The training figures of `run` (with the plant it ran on) and its evaluation rollout `roll`:
/// the losses and the stage signal, episode lengths and returns, weight norms, the final
/// training episode (when its `final` reference batch is one), and the rollout.
pub fn training(
    run: &run::Run,
    plant: &Plant,
    roll: &eval::perf::Rollout,
    dir: &Path,
) -> Result<()> {
    let a = run.analysis();
    let mut steps = run.steps()?;
    // no update happens before learning starts (the log holds placeholders there)
    steps.retain(|s| s.step > a.learning_starts);
    let x: Vec<f64> = steps.iter().map(|s| s.step as f64).collect();
    let col = |f: fn(&run::StepRow) -> f64| -> Vec<f64> { steps.iter().map(f).collect() };
    let capital = |s: &str| {
        let mut c = s.chars();
        c.next()
            .map(|f| f.to_uppercase().chain(c).collect::<String>())
            .unwrap_or_default()
    };
    // a reward run maximises r = −c (the step log logs c); a cost run minimises c
    let (stage, sign) = match a.signal {
        run::Signal::Reward => ("Reward", -1.0),
        run::Signal::Cost => ("Stage cost", 1.0),
    };
    let eps = run.episodes()?;
    let log = learnt_early(&eps);
    let thin = |ys: &[f64]| match log {
        true => downsample_log(&x, ys, 3000),
        false => downsample(&x, ys, 3000),
    };
    figures::panels_with(
        &dir.join("training"),
        // the outcome, not only the run's status: "complete" read as success on a failed run
        &format!(
            "Training, {}: run {}, evaluation {}",
            plant.kind(),
            run.manifest.status.as_str(),
            eval::perf::outcome(plant, roll).as_str()
        ),
        &match (log, x.len().div_ceil(3000)) {
            (_, 1) => "step".to_string(),
            (true, _) => "step (log; each point the mean of a window of equal log width)".into(),
            (false, w) => format!("step (each point the mean of {w} steps)"),
        },
        &[
            panel(
                &capital(&a.labels.critic_loss),
                "loss",
                vec![series(&a.labels.critic_loss, thin(&col(|s| s.critic_loss)))],
                true,
            ),
            panel(
                &capital(&a.labels.actor_signal),
                &a.labels.actor_signal,
                vec![series(
                    &a.labels.actor_signal,
                    thin(&col(|s| s.actor_signal)),
                )],
                false,
            ),
            panel(
                stage,
                &stage.to_lowercase(),
                vec![series(
                    &stage.to_lowercase(),
                    thin(&steps.iter().map(|s| sign * s.cost).collect::<Vec<_>>()),
                )],
                false,
            ),
        ],
        figures::XAxis {
            log,
            per_panel: false,
        },
    )?;
    figures::per_episode_bars(
        &dir.join("episode_return"),
        &format!(
            "Episode return Σ {} (training, with exploration)",
            if a.signal == run::Signal::Reward {
                "r"
            } else {
                "c"
            }
        ),
        "return",
        &eps.iter().map(|e| e.ret).collect::<Vec<_>>(),
    )?;
    figures::per_episode_bars(
        &dir.join("steps_per_episode"),
        "Actions taken per episode before failure or the step cap",
        "steps",
        &eps.iter().map(|e| e.steps as f64).collect::<Vec<_>>(),
    )?;
    // weight norms per snapshot, against the episode when every episode end is a snapshot
    // (ADHDP), else against the step
    let by_episode = run.episode.iter().enumerate().all(|(k, &e)| e == k as u64);
    let norms = |m: &run::Matrix| -> Vec<(f64, f64)> {
        (0..m.rows)
            .map(|k| {
                let t = if by_episode {
                    run.episode[k]
                } else {
                    run.step[k]
                };
                (t as f64, m.row(k).iter().map(|v| v * v).sum::<f64>().sqrt())
            })
            .collect()
    };
    let mut norm_series = vec![series("critic", norms(&run.critic))];
    if let Some(c2) = run.snapshots(run::Role::Critic2) {
        norm_series.push(series("critic 2", norms(c2)));
    }
    norm_series.push(series("actor", norms(&run.actor)));
    figures::panels(
        &dir.join("weight_norms"),
        if by_episode {
            "Weight norms at episode ends"
        } else {
            "Weight norms at snapshots"
        },
        if by_episode { "episode" } else { "step" },
        &[panel("‖w‖", "norm", norm_series, false)],
    )?;
    // a `final` batch of one episode's transitions has a history to draw; a sample of
    // transitions (SAC's) has none
    if let Some(b) = run
        .reference("final")
        .ok()
        .filter(|b| b.episode.is_some() && b.step.is_none())
    {
        let (n, m) = (b.state_dim, b.action_dim);
        let dt = plant.dt();
        let t: Vec<f64> = (0..b.len()).map(|k| k as f64 * dt).collect();
        let states: Vec<Vec<f64>> = b.states.chunks(n).map(|c| c.to_vec()).collect();
        let actions: Vec<Vec<f64>> = b.actions.chunks(m).map(|c| c.to_vec()).collect();
        figures::panels(
            &dir.join("final_episode"),
            &format!("Final training episode ({} steps)", b.len()),
            "t [s]",
            &history_panels(plant, &t, &states, &actions),
        )?;
        // A long bang-bang episode draws as a solid band: its first steps show the switching.
        if b.len() > 2 * ZOOM_STEPS {
            let k = ZOOM_STEPS;
            figures::panels(
                &dir.join("final_episode_start"),
                &format!("Final training episode, first {k} steps"),
                "t [s]",
                &history_panels(plant, &t[..k], &states[..k], &actions[..k]),
            )?;
        }
    }
    rollout_figure(plant, roll, dir)
}

/// The control result: the deterministic policy's evaluation rollout.
fn rollout_figure(plant: &Plant, roll: &eval::perf::Rollout, dir: &Path) -> Result<()> {
    let t: Vec<f64> = (0..roll.actions.len())
        .map(|k| k as f64 * roll.dt)
        .collect();
    let fail = roll
        .failed_at
        .map(|s| format!(", failed at step {s}"))
        .unwrap_or_default();
    let n = roll.actions.len();
    // a long bang-bang rollout (10 000 cart-pole steps) draws as a solid band: its first steps,
    // drawn apart, show the oscillation
    let zoom = n > 2 * ZOOM_STEPS;
    let k = ROLLOUT_ZOOM;
    figures::panels(
        &dir.join("rollout"),
        &format!(
            "Final policy, evaluation rollout without noise{fail}{}",
            if zoom {
                format!(" (first {k} steps: rollout_start)")
            } else {
                String::new()
            }
        ),
        "t [s]",
        &history_panels(plant, &t, &roll.states[..n], &roll.actions),
    )?;
    if zoom {
        figures::panels(
            &dir.join("rollout_start"),
            &format!("Final policy, evaluation rollout without noise: first {k} of {n} steps"),
            "t [s]",
            &history_panels(plant, &t[..k], &roll.states[..k], &roll.actions[..k]),
        )?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn episode(steps: u64, failed: bool) -> run::EpisodeRow {
        run::EpisodeRow {
            episode: 0,
            steps,
            ret: 0.0,
            failed,
            critic_lr: 0.0,
        }
    }

    #[test]
    fn a_run_that_learnt_in_its_first_percent_gets_a_log_step_axis() {
        // the chapter-2 cart-pole: 12 failing episodes (8 700 steps), then 86 of 10 000
        let mut eps: Vec<run::EpisodeRow> = (0..12).map(|_| episode(725, true)).collect();
        eps.extend((0..86).map(|_| episode(10_000, false)));
        assert!(learnt_early(&eps));
        // every episode failed (a chapter-4 run), or none did (a pendulum): linear
        assert!(!learnt_early(&[episode(250, true), episode(250, true)]));
        assert!(!learnt_early(&[episode(200, false), episode(200, false)]));
        // failures for half the run: linear
        assert!(!learnt_early(&[episode(5000, true), episode(5000, false)]));
    }

    #[test]
    fn log_windows_keep_the_first_steps_apart() {
        let xs: Vec<f64> = (1..=1_000_000).map(|s| s as f64).collect();
        let ys: Vec<f64> = xs.iter().map(|x| x.ln()).collect();
        let d = downsample_log(&xs, &ys, 300);
        assert!(d.len() <= 301 && d.len() > 200, "{}", d.len());
        // the first 1 % of the steps hold two thirds of the points (even windows: 1 %)
        let early = d.iter().filter(|p| p.0 <= 10_000.0).count();
        assert!(
            early as f64 > 0.6 * d.len() as f64,
            "{early} of {}",
            d.len()
        );
        assert!(d.windows(2).all(|w| w[0].0 < w[1].0));
        assert_eq!(d[0], (1.0, 0.0));
    }
}
