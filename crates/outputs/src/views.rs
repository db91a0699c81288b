//! The views of a run (`rlscape views`, Python `rlscape.views`): the chapter-4 views of any run (thesis Table 4.1 rows 3–4 and §4.3): the
//! time–TD–actor trajectory, the state–TD map, TD by episode, torque saturation and TD
//! statistics, and the last actor's J̃_H from a fresh rollout when the run has a plant, as
//! `views.json` and figures.

use crate::{Error, Result};
use dynamics::views;
use serde::Serialize;
use std::path::Path;

#[derive(Serialize)]
pub struct Views {
    pub td: views::TdStats,
    /// standard deviation of the per-step TD error (finite steps), the "TD fluctuation"
    pub td_std: f64,
    pub td_by_episode: Vec<f64>,
    pub saturation: views::Saturation,
    /// null when the run recorded no trace
    pub time_td_actor: Option<views::TimeTdActor>,
    pub state_td: Option<views::StateTd>,
    /// the last actor snapshot's evaluation rollout: J̃_H and the outcome (null without a plant)
    pub performance: Option<eval::perf::Evaluation>,
    /// the views left out, each with why (a run without a plant has no fresh rollout)
    pub skipped: Vec<String>,
}

/// Compute every view the run supports, write `views.json` and the figures into `out`.
pub fn views(run_dir: &Path, out: &Path, window: usize, saturation_fraction: f64) -> Result<Views> {
    let (v, dt) = compute(run_dir, window, saturation_fraction)?;
    write(&v, out, dt)?;
    Ok(v)
}

/// Every view the run in `run_dir` supports, and its seconds per step (for the figures' time
/// axes), without writing anything.
pub fn compute(
    run_dir: &Path,
    window: usize,
    saturation_fraction: f64,
) -> Result<(Views, Option<f64>)> {
    // the views read the actor snapshots only
    let run = run::Run::open_with(run_dir, |_| false).map_err(Error::input)?;
    let steps = run.steps().map_err(Error::input)?;
    let v = compute_of(&run, &steps, window, saturation_fraction)?;
    Ok((v, run.analysis().dt))
}

/// [`compute`] of an open run whose the step log rows are read already (a report also draws them).
pub fn compute_of(
    run: &run::Run,
    steps: &[run::StepRow],
    window: usize,
    saturation_fraction: f64,
) -> Result<Views> {
    let trace = run.trace().map_err(Error::input)?;
    // the step log logs the applied action, in the plant's units (a SAC actor's output is not it)
    let sat = views::saturation_rows(steps, &run.analysis().action, saturation_fraction)
        .map_err(Error::input)?;
    let tds: Vec<f64> = steps
        .iter()
        .map(|s| s.td_error)
        .filter(|v| v.is_finite())
        .collect();
    let mean = tds.iter().sum::<f64>() / tds.len().max(1) as f64;
    let td_std =
        (tds.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / tds.len().max(1) as f64).sqrt();
    let pa = run.analysis().networks.actor.n_params();
    // actor weights every k steps: the trace's, else the snapshots' (a SAC run snapshots every
    // `snapshot_every` steps, which is that already)
    let actor_rows = match &trace {
        Some(t) if t.actor_step.len() >= 3 => Some(t.clone()),
        _ if run.actor.rows >= 3 => Some(run::Trace {
            actor_step: run.step.clone(),
            actor: run.actor.data.clone(),
            ..Default::default()
        }),
        _ => None,
    };
    let tta = match &actor_rows {
        Some(t) => Some(views::time_td_actor_rows(t, pa, steps, window).map_err(Error::input)?),
        None => None,
    };
    let (tta, std_map) = match &trace {
        Some(t) => {
            let map = if t.state_step.len() >= 3 {
                Some(views::state_td_trace(t, run.state_dim()).map_err(Error::input)?)
            } else {
                None
            };
            (tta, map)
        }
        None => (None, None),
    };
    let mut skipped = vec![];
    let performance = match run.manifest.plant_for("J̃_H") {
        Ok(plant) => {
            let policy = eval::perf::Policy::of(run.analysis());
            let w = run.actor.row(run.actor.rows - 1);
            Some(eval::perf::evaluate(plant, policy, w, run.analysis().gamma).1)
        }
        Err(why) => {
            skipped.push(why);
            None
        }
    };
    let v = Views {
        td: views::td_stats_rows(steps),
        td_std,
        td_by_episode: views::td_by_episode_rows(steps),
        saturation: sat,
        time_td_actor: tta,
        state_td: std_map,
        performance,
        skipped,
    };
    Ok(v)
}

/// Write `views.json` and the views' figures into `out`; `dt`: seconds per step, when the run
/// has a fixed one.
pub fn write(v: &Views, out: &Path, dt: Option<f64>) -> Result<()> {
    write_json(v, out)?;
    draw(v, out, dt)
}

/// `views.json` alone, without the figures (a sweep's runs).
pub fn write_json(v: &Views, out: &Path) -> Result<()> {
    std::fs::create_dir_all(out)?;
    let json = serde_json::to_string_pretty(v).expect("views serialise");
    run::write_atomic(&out.join("views.json"), json.as_bytes()).map_err(Error::output)
}

/// `dt`: seconds per step, when the run has a fixed one (time axes in seconds, else in steps).
fn draw(v: &Views, out: &Path, dt: Option<f64>) -> Result<()> {
    let (dt, time) = match dt {
        Some(dt) => (dt, "time [s]"),
        None => (1.0, "step"),
    };
    figures::per_episode_bars(
        &out.join("td_by_episode"),
        "Mean |TD| per episode",
        "mean |TD|",
        &v.td_by_episode,
    )?;
    figures::fraction_per_episode_bars(
        &out.join("saturation"),
        &format!(
            "Torque saturation: steps with any |u_i| ≥ {:.0} % of u_max (final episode {:.1} %)",
            100.0 * v.saturation.fraction,
            100.0 * v.saturation.final_episode
        ),
        "fraction of steps",
        &v.saturation.per_episode,
    )?;
    if let Some(t) = &v.time_td_actor {
        // the TD axis is the mean |TD| of the row's episode: the windows of a fixed number of
        // steps read the phase of the episodes they fell on (the start, a failing last step)
        // and the line zigzagged window by window; both drawn over time in 2-D beside it
        let time_of = |k: usize| t.step[k] as f64 * dt;
        let pts: Vec<[f64; 3]> = (0..t.step.len())
            .map(|k| [time_of(k), t.episode_mean_abs_td[k], t.actor_pc1[k]])
            .collect();
        figures::line_3d(
            &out.join("time_td_actor"),
            &format!(
                "Time–TD–actor trajectory (actor PC1 {:.1} % of variance; |TD| the mean of each \
                 actor row's episode)",
                100.0 * t.pc1_explained_variance
            ),
            [time, "episode's mean |TD|", "actor PC1"],
            &pts,
        )?;
        let over_time = |name: &str, ys: &[f64]| figures::Series {
            name: name.into(),
            points: (0..t.step.len()).map(|k| (time_of(k), ys[k])).collect(),
        };
        figures::panels(
            &out.join("time_td_actor_2d"),
            "Time–TD–actor trajectory in 2-D: each actor row's mean |TD| and its actor PC1",
            time,
            &[
                figures::Panel {
                    title: format!(
                        "mean |TD| of the row's episode, and over the {} steps before the row",
                        t.window
                    ),
                    y_label: "mean |TD|".into(),
                    series: vec![
                        over_time("the row's episode", &t.episode_mean_abs_td),
                        over_time(&format!("{} steps", t.window), &t.mean_abs_td),
                    ],
                    log_y: true,
                },
                figures::Panel {
                    title: format!(
                        "actor PC1 ({:.1} % of variance)",
                        100.0 * t.pc1_explained_variance
                    ),
                    y_label: "actor PC1".into(),
                    series: vec![over_time("actor PC1", &t.actor_pc1)],
                    log_y: false,
                },
            ],
        )?;
    }
    if let Some(s) = &v.state_td {
        let pts: Vec<[f64; 3]> = (0..s.step.len())
            .map(|k| [s.pc1[k], s.abs_td[k], s.step[k] as f64 * dt])
            .collect();
        let what = match s.points {
            "peaks" => "each bin's largest |TD|",
            _ => "sampled steps",
        };
        let title = format!(
            "State–TD map, {what} (state PC1 {:.1} % of variance)",
            100.0 * s.explained_variance[0]
        );
        figures::scatter_2d(
            &out.join("state_td"),
            &title,
            "state PC1",
            "|TD|",
            time,
            &pts,
            false,
        )?;
        let pts3: Vec<[f64; 4]> = (0..s.step.len())
            .map(|k| {
                [
                    s.step[k] as f64 * dt,
                    s.pc1[k],
                    s.abs_td[k],
                    s.step[k] as f64 * dt,
                ]
            })
            .collect();
        figures::scatter_3d(
            &out.join("state_td_3d"),
            &title,
            [time, "state PC1", "|TD|"],
            time,
            &pts3,
        )?;
    }
    Ok(())
}
