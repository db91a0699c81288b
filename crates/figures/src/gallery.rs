//! One sample of every figure kind, drawn into `dir`: for looking at (`cargo run -p figures
//! --release --example gallery -- DIR`), and for the figure lint, which the tests run over it.

use crate::{Panel, PathPoint, Series, Surface};
use std::path::Path;

/// Draws the gallery into `dir`.
pub fn gallery(dir: &Path) -> Result<(), crate::FigureError> {
    let steps: Vec<f64> = (0..3000).map(f64::from).collect();
    let noise = |t: f64| (t * 12.9898).sin() * 43758.5453 % 1.0;
    let curve = |f: &dyn Fn(f64) -> f64| steps.iter().map(|&t| (t, f(t))).collect::<Vec<_>>();
    let series = |name: &str, points| Series {
        name: name.into(),
        points,
    };
    let mut critic = curve(&|t| 2.0 * (-t / 600.0).exp() * (1.0 + 0.5 * noise(t)) + 1e-3);
    critic[1200].1 = f64::NAN;
    let panels = [
        Panel {
            title: "critic loss".into(),
            y_label: "loss".into(),
            series: vec![
                series("critic", critic),
                series("target", curve(&|t| 1.5 * (-t / 700.0).exp() + 2e-3)),
            ],
            log_y: true,
        },
        Panel {
            title: "∂J/∂u".into(),
            y_label: "∂J/∂u".into(),
            series: vec![series(
                "gradient",
                curve(&|t| (t / 90.0).sin() * (-t / 1500.0).exp()),
            )],
            log_y: false,
        },
        Panel {
            title: "reward".into(),
            y_label: "reward".into(),
            series: vec![
                series(
                    "step reward",
                    curve(&|t| -1.0 + t / 3000.0 + 0.2 * noise(t)),
                ),
                series("running mean", curve(&|t| -1.0 + t / 3000.0)),
            ],
            log_y: false,
        },
    ];
    crate::panels(
        &dir.join("panels"),
        "Training curves (cart-pole, ADHDP)",
        "step",
        &panels,
    )?;

    let grid: Vec<f64> = (0..41).map(|i| -1.0 + i as f64 / 20.0).collect();
    let bowl = |a: f64, b: f64| a * a + 3.0 * b * b + 0.3 * (4.0 * a).sin() * b + 0.5;
    let mut loss: Vec<Vec<f64>> = grid
        .iter()
        .map(|&a| grid.iter().map(|&b| bowl(a, b)).collect())
        .collect();
    loss[3][35] = f64::NAN;
    let surface = Surface {
        alpha: &grid,
        beta: &grid,
        loss: &loss,
    };
    crate::surface_3d(&dir.join("surface"), "Critic loss landscape", &surface)?;

    let path: Vec<PathPoint> = (0..60)
        .map(|k| {
            let r = 0.9 * (-(k as f64) / 20.0).exp();
            let phi = k as f64 / 6.0;
            PathPoint {
                alpha: r * phi.cos(),
                beta: 0.6 * r * phi.sin(),
                off_plane: k % 11 == 5,
            }
        })
        .collect();
    crate::contour_2d(
        &dir.join("contour"),
        "Critic loss around θ*",
        &surface,
        &path,
    )?;

    let steep: Vec<Vec<f64>> = grid
        .iter()
        .map(|&a| {
            grid.iter()
                .map(|&b| (6.0 * (a * a + b * b)).exp() * 1e-3)
                .collect()
        })
        .collect();
    let steep = Surface {
        alpha: &grid,
        beta: &grid,
        loss: &steep,
    };
    crate::contour_2d(
        &dir.join("contour_decades"),
        "Loss spanning decades",
        &steep,
        &path[..20],
    )?;

    let balanced: Vec<f64> = (0..300)
        .map(|e| {
            (20.0
                + 480.0 / (1.0 + (-(e as f64 - 150.0) / 25.0).exp())
                    * (0.6 + 0.4 * noise(e as f64)))
            .round()
        })
        .collect();
    crate::per_episode_bars(
        &dir.join("bars"),
        "Steps balanced per episode",
        "steps",
        &balanced,
    )?;
    // a run's trace: windowed mean |TD| falling while the actor's PC1 settles
    let trace: Vec<[f64; 3]> = (0..2000)
        .map(|k| {
            let t = k as f64 * 1.5;
            let td = 0.8 * (-t / 700.0).exp() * (1.0 + 0.15 * (t / 40.0).sin()) + 0.02;
            let pc1 =
                1.6 * (1.0 - (-t / 500.0).exp()) + 0.25 * (t / 150.0).sin() * (-t / 1200.0).exp();
            [t, td, pc1]
        })
        .collect();
    crate::line_3d(
        &dir.join("line_3d"),
        "Actor PC1 and TD error over time",
        ["step", "windowed mean |TD|", "actor PC1"],
        &trace,
    )?;

    // states as they are visited: PC1 against |TD| (log axis), coloured by time
    let visits: Vec<[f64; 3]> = (0..15_000)
        .map(|k| {
            let t = k as f64;
            let settle = (-t / 4000.0).exp();
            let pc1 = (t / 37.0).sin() * (0.3 + 1.7 * settle) + 0.2 * noise(t);
            let td = (1e-3 + 0.5 * settle * pc1.abs()) * (1.0 + 3.0 * noise(t + 0.5).abs());
            [pc1, td, t]
        })
        .collect();
    crate::scatter_2d(
        &dir.join("scatter_2d"),
        "State PC1 against TD error",
        "state PC1",
        "|TD|",
        "step",
        &visits,
        true,
    )?;

    // states in their first three principal components: ten episodes spiralling in to the
    // balanced state, coloured by |TD|, which shrinks as the critic learns
    let states: Vec<[f64; 4]> = (0..5000)
        .map(|k| {
            let (episode, t) = ((k / 500) as f64, (k % 500) as f64);
            let r = (1.0 + 0.3 * noise(episode)) * (-t / 120.0).exp();
            let a = t / 15.0 + episode;
            let (x, y) = (r * a.cos(), 0.6 * r * a.sin());
            let z = 0.8 * r * (t / 40.0).cos() + 0.03 * noise(k as f64);
            let td = r * r * (-episode / 3.0).exp() + 1e-3;
            [x, y, z, td]
        })
        .collect();
    crate::scatter_3d(
        &dir.join("scatter_3d"),
        "States in PC space",
        ["PC1", "PC2", "PC3"],
        "|TD|",
        &states,
    )?;
    // an index against J̃_H by setting and outcome, over five decades
    let group = |name: &str, colour: usize, hollow: bool, k: f64| crate::Group {
        name: name.into(),
        points: (0..8)
            .map(|i| {
                (
                    10f64.powf(i as f64 * 0.7 + k),
                    0.1 * k + 0.05 * noise(i as f64),
                )
            })
            .collect(),
        colour,
        hollow,
    };
    crate::scatter_groups(
        &dir.join("scatter_groups"),
        "basin_area_total at critic-final-pca against the run's J̃_H (24 runs)",
        "basin_area_total",
        "J̃_H",
        &[
            group("cart-pole: succeeded (8)", 0, false, 0.0),
            group("cart-pole: failed (8)", 0, true, 1.0),
            group("spacecraft: failed (8)", 1, true, 2.0),
        ],
    )?;
    Ok(())
}
