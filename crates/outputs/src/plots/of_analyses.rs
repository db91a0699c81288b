//! The analyses' figures and tables: return surfaces and gradient scans, robustness, Hessian
//! spectra, plasticity (geometry) and closed-loop stability.

use super::{panel, series, Drawn};
use crate::Result;
use figures::{PathPoint, Surface};
use std::path::Path;

/// A return surface's figures: contours of the mean return, J̃_H and the failure rate over the
/// plane (`return`, `j_tilde_h`, `failure_rate`), the actor snapshots' path over each; and
/// `side_by_side`: the critic match loss on its own plane (when given), the actor loss and the
/// return on the actor's, one figure.
pub fn surface(
    s: &eval::surface::Surface,
    critic: Option<&landscape::Landscape>,
    out: &Path,
) -> Result<()> {
    let j = &s.json;
    let nb = j.beta.len();
    let rows = |v: &[f64]| -> Vec<Vec<f64>> { v.chunks(nb).map(|r| r.to_vec()).collect() };
    let path: Vec<PathPoint> = j
        .trajectory
        .iter()
        .zip(&j.trajectory_off_plane)
        .map(|(p, &off_plane)| PathPoint {
            alpha: p[0],
            beta: p[1],
            off_plane,
        })
        .collect();
    let what = format!(
        "{} episodes of {} steps a point, {} plane at {}",
        j.episodes,
        j.horizon,
        j.directions.as_str(),
        j.reference
    );
    let marks = |value| figures::ContourMarks {
        value,
        off_plane: "far from plane",
        basin: None,
        epsilon: None,
        levels: None,
        points: None,
        axes: None,
    };
    let grids: Vec<(&str, &str, Vec<Vec<f64>>)> = vec![
        ("return", "return", rows(&s.mean_return)),
        ("j_tilde_h", "J̃_H", rows(&s.j_tilde_h)),
        ("failure_rate", "failure rate", rows(&s.failure_rate)),
    ];
    for (stem, name, g) in &grids {
        let surface = Surface {
            alpha: &j.alpha,
            beta: &j.beta,
            loss: g,
        };
        figures::contour_2d_with(
            &out.join(stem),
            &format!("Return surface: mean {name} ({what})"),
            &surface,
            &path,
            &marks(name),
        )?;
    }
    // the return as a surface over the plane, each snapshot's own return on the path
    let on_surface: Vec<(f64, f64, f64)> = j
        .trajectory
        .iter()
        .zip(&j.trajectory_return)
        .map(|(p, &r)| (p[0], p[1], r))
        .collect();
    figures::surface_3d_of(
        &out.join("surface"),
        &format!("Return surface ({what})"),
        &Surface {
            alpha: &j.alpha,
            beta: &j.beta,
            loss: &grids[0].2,
        },
        &on_surface,
        "return",
    )?;
    let drawn = critic.map(Drawn::of);
    let actor_rows = s.actor_loss.as_deref().map(rows);
    let mut frames = vec![];
    if let (Some(d), Some(l)) = (&drawn, critic) {
        frames.push(figures::ContourFrame {
            title: format!(
                "Critic match loss (the critic's {} plane)",
                l.json.directions.as_str()
            ),
            surface: d.surface(),
            path: d.path.clone(),
            marks: d.marks(&l.json, None),
        });
    }
    let rho = j
        .actor_loss_rank_correlation
        .and_then(|c| c.all)
        .map(|r| format!(", Spearman ρ with the return {r:.3}"))
        .unwrap_or_default();
    if let Some(a) = &actor_rows {
        frames.push(figures::ContourFrame {
            title: format!("Actor loss (eq. 4.4){rho}"),
            surface: Surface {
                alpha: &j.alpha,
                beta: &j.beta,
                loss: a,
            },
            path: path.clone(),
            marks: marks("loss"),
        });
    }
    frames.push(figures::ContourFrame {
        title: format!("Mean return ({} episodes a point)", j.episodes),
        surface: Surface {
            alpha: &j.alpha,
            beta: &j.beta,
            loss: &grids[0].2,
        },
        path: path.clone(),
        marks: marks("return"),
    });
    figures::contour_row(
        &out.join("side_by_side"),
        &format!("What the critic, the actor loss and the closed loop say of the same policies ({} plane at {})", j.directions.as_str(), j.reference),
        &frames,
    )?;
    Ok(())
}

/// A gradient scan's figure (`scan`): the mean return over training (the snapshot's episode)
/// × step size along the filter-normalised policy-gradient direction, every cliff a cross.
pub fn scan(s: &eval::scan::Scan, out: &Path) -> Result<()> {
    let j = &s.json;
    let ns = j.steps.len();
    let rows: Vec<Vec<f64>> = s.mean_return.chunks(ns).map(|r| r.to_vec()).collect();
    let episodes: Vec<f64> = j
        .snapshots
        .iter()
        .map(|&k| j.snapshot_episodes[k] as f64)
        .collect();
    let cliffs: Vec<(f64, f64)> = j
        .cliffs
        .iter()
        .map(|&[k, c]| (episodes[k], j.steps[c]))
        .collect();
    let name = format!(
        "{} cliffs (≤ 50 % of the previous step's return, a drop > 25 % of the scan's range)",
        cliffs.len()
    );
    let marks = figures::ContourMarks {
        value: "return",
        off_plane: "",
        basin: None,
        epsilon: None,
        levels: None,
        points: Some((&name, &cliffs)),
        axes: Some((
            "training: the snapshot's episode",
            "step along −∇ of the actor loss (filter-normalised)",
        )),
    };
    figures::contour_2d_with(
        &out.join("scan"),
        &format!(
            "Return along the policy-gradient direction ({} episodes of {} steps a point)",
            j.episodes, j.horizon
        ),
        &Surface {
            alpha: &episodes,
            beta: &j.steps,
            loss: &rows,
        },
        &[],
        &marks,
    )?;
    Ok(())
}

/// The robustness figure (`robustness`): J̃_H against the inertia perturbation size (median,
/// mean and the 10–90 % band's edges over the sampled plants), and the share stabilised.
pub fn robustness(j: &eval::robustness::RobustnessJson, out: &Path) -> Result<()> {
    let at = |f: fn(&eval::robustness::SizeResult) -> f64| -> Vec<(f64, f64)> {
        j.sizes.iter().map(|s| (s.size_percent, f(s))).collect()
    };
    let title = format!(
        "Robustness of the final policy: {} plants a size (principal moments ±x %, axes turned up to x % of 90°){}",
        j.plants,
        if j.attitude_deg > 0.0 {
            format!(", initial attitudes turned up to {}°", j.attitude_deg)
        } else {
            String::new()
        }
    );
    figures::panels(
        &out.join("robustness"),
        &title,
        "inertia perturbation size x [%]",
        &[
            panel(
                "J̃_H over the sampled plants (eq. 2.16; lower is better)",
                "J̃_H",
                vec![
                    series("median", at(|s| s.j_tilde_h_median)),
                    series("mean", at(|s| s.j_tilde_h_mean)),
                    series("10 % quantile", at(|s| s.j_tilde_h_q10)),
                    series("90 % quantile", at(|s| s.j_tilde_h_q90)),
                ],
                false,
            ),
            panel(
                "Share of the plants",
                "fraction",
                vec![
                    series("stabilised", at(|s| s.success_rate)),
                    series("failed", at(|s| s.failure_rate)),
                ],
                false,
            ),
        ],
    )?;
    Ok(())
}

/// `dir/STEM.csv` and `dir/STEM.json`, each written atomically (the directory made first).
fn write_table(out: &Path, stem: &str, csv: &str, json: &impl serde::Serialize) -> Result<()> {
    std::fs::create_dir_all(out)
        .map_err(|e| crate::Error::Output(format!("{}: {e}", out.display())))?;
    let io = |e: run::RunError| crate::Error::Output(e.to_string());
    run::write_atomic(&out.join(format!("{stem}.csv")), csv.as_bytes()).map_err(io)?;
    let text = serde_json::to_vec_pretty(json).expect("serialises");
    run::write_atomic(&out.join(format!("{stem}.json")), &text).map_err(io)
}

/// `hessian.json` and two figures: the SLQ spectral density (log scale, as PyHessian draws
/// it) and the top eigenvalues by rank.
pub fn write_hessian(h: &landscape::hessian::Report, out: &Path) -> Result<()> {
    std::fs::create_dir_all(out)
        .map_err(|e| crate::Error::Output(format!("{}: {e}", out.display())))?;
    let d = &h.density;
    let what = match h.net {
        run::NetKind::Critic => "critic match loss",
        run::NetKind::Actor => "actor loss",
    };
    // PyHessian draws density + 10⁻⁷ on its log axis; relative to the peak here, so the
    // Gaussian tails (down to 10⁻³⁰⁰) do not stretch the axis over hundreds of decades
    let floor = 1e-7 * d.density.iter().copied().fold(0.0, f64::max);
    figures::panels(
        &out.join("hessian_density"),
        &format!(
            "Hessian spectral density of the {what}, snapshot {} (step {}), by SLQ",
            h.snapshot, h.step
        ),
        "eigenvalue λ",
        &[panel(
            &format!(
                "{} start vectors × {} Lanczos steps, Gaussian broadening σ = {:.3e}; drawn + 10⁻⁷ of the peak",
                d.nodes.len(),
                d.nodes.first().map_or(0, Vec::len),
                d.sigma
            ),
            "density",
            vec![series(
                "density",
                d.lambda
                    .iter()
                    .copied()
                    .zip(d.density.iter().map(|&y| y + floor))
                    .collect(),
            )],
            true,
        )],
    )?;
    let ranks = |v: &[f64]| -> Vec<(f64, f64)> {
        v.iter()
            .enumerate()
            .map(|(i, &e)| ((i + 1) as f64, e))
            .collect()
    };
    figures::panels(
        &out.join("hessian_top"),
        &format!(
            "The {} largest eigenvalues of the {what}'s Hessian ({}), snapshot {}",
            h.top.len(),
            h.method,
            h.snapshot
        ),
        "rank",
        // the top of a spectrum spans decades (ranks 8–20 lay flat on zero on a linear axis):
        // log when every one is positive (a log axis within one decade is drawn linear)
        &[panel(
            "eigenvalue",
            "λ",
            vec![series("λ_k", ranks(&h.top))],
            h.top.iter().all(|&l| l > 0.0),
        )],
    )?;
    let text = serde_json::to_vec_pretty(h).expect("serialises");
    run::write_atomic(&out.join("hessian.json"), &text)
        .map_err(|e| crate::Error::Output(e.to_string()))
}

/// `geometry.csv` (one row a snapshot), `geometry.json` (all of it) and the figure
/// `geometry`: the dormant ratio, the srank and the drift of both networks over training.
pub fn write_geometry(g: &dynamics::plasticity::Plasticity, out: &Path) -> Result<()> {
    use std::fmt::Write as _;
    let layers =
        |m: &[dynamics::plasticity::NetMetrics]| m.first().map_or(0, |r| r.layer_norms.len());
    let (lc, la) = (layers(&g.critic), layers(&g.actor));
    let mut csv = String::from("snapshot,episode,step,critic_dormant,critic_srank,critic_drift");
    (1..=lc).for_each(|l| write!(csv, ",critic_norm_{l}").unwrap());
    csv.push_str(",actor_dormant,actor_srank,actor_drift");
    (1..=la).for_each(|l| write!(csv, ",actor_norm_{l}").unwrap());
    csv.push_str(",hessian_top,hessian_bottom,hessian_ratio,hessian_trace\n");
    for (k, (c, a)) in g.critic.iter().zip(&g.actor).enumerate() {
        write!(
            csv,
            "{k},{},{}",
            g.snapshot_episodes[k], g.snapshot_steps[k]
        )
        .unwrap();
        for m in [c, a] {
            write!(csv, ",{},{},{}", m.dormant_ratio, m.srank, m.drift).unwrap();
            m.layer_norms
                .iter()
                .for_each(|v| write!(csv, ",{v}").unwrap());
        }
        match &g.critic_curvature[k] {
            Some(h) => write!(csv, ",{},{},{},{}", h.top, h.bottom, h.ratio, h.trace).unwrap(),
            None => csv.push_str(",,,,"),
        }
        csv.push('\n');
    }
    write_table(out, "geometry", &csv, g)?;
    let x: Vec<f64> = g.snapshot_steps.iter().map(|&s| s as f64).collect();
    let line = |name: &str,
                f: &dyn Fn(&dynamics::plasticity::NetMetrics) -> f64,
                m: &[dynamics::plasticity::NetMetrics]| {
        series(name, x.iter().zip(m).map(|(&t, r)| (t, f(r))).collect())
    };
    let pair = |f: &dyn Fn(&dynamics::plasticity::NetMetrics) -> f64| {
        vec![line("critic", f, &g.critic), line("actor", f, &g.actor)]
    };
    figures::panels(
        &out.join("geometry"),
        &format!(
            "Plasticity over training (reference batch `{}`, {} transitions)",
            g.reference, g.batch_size
        ),
        "training step",
        &[
            panel(
                &format!("τ-dormant neurons (τ = {}, Sokar et al. 2023)", g.tau),
                "share of hidden neurons",
                pair(&|m| m.dormant_ratio),
                false,
            ),
            panel(
                &format!(
                    "srank of the penultimate features (δ = {}, Kumar et al. 2021)",
                    g.delta
                ),
                "srank",
                pair(&|m| m.srank as f64),
                false,
            ),
            panel(
                "drift from the first snapshot, ‖w − w₀‖ / ‖w₀‖",
                "relative drift",
                pair(&|m| m.drift),
                false,
            ),
        ]
        .into_iter()
        .chain(
            g.critic_curvature
                .iter()
                .any(Option::is_some)
                .then(|| {
                    let at = |f: fn(&landscape::hessian::Curvature) -> f64| -> Vec<(f64, f64)> {
                        x.iter()
                            .zip(&g.critic_curvature)
                            .filter_map(|(&t, c)| c.as_ref().map(|c| (t, f(c))))
                            .collect()
                    };
                    // λmax on a log scale; the ratio and the trace linear, since both may be
                    // negative (an indefinite Hessian; a Hutchinson estimate of few samples)
                    [
                        panel(
                            "critic match loss: largest Hessian eigenvalue (Lanczos)",
                            "λmax",
                            vec![series("λmax", at(|c| c.top))],
                            true,
                        ),
                        panel(
                            "critic match loss: λmin / λmax (negative: a saddle)",
                            "λmin / λmax",
                            vec![series("λmin / λmax", at(|c| c.ratio))],
                            false,
                        ),
                        panel(
                            &format!(
                                "critic match loss: Hessian trace (Hutchinson, {} samples)",
                                landscape::hessian::TRACE_SAMPLES
                            ),
                            "tr H",
                            vec![series("trace", at(|c| c.trace))],
                            false,
                        ),
                    ]
                })
                .into_iter()
                .flatten(),
        )
        .collect::<Vec<_>>(),
    )?;
    Ok(())
}

/// `stability.json`, `stability.csv` (one row a snapshot) and the figure `stability`: the
/// closed loop's spectral radius at the target over training (1: the stability boundary), the
/// slowest mode's damping, J̃_H of each snapshot's policy, and the indices of the given
/// landscapes of the run at their reference snapshots (grid-relative sharpness and basin area).
pub fn write_stability(
    s: &eval::stability::Stability,
    lands: &[landscape::Landscape],
    out: &Path,
) -> Result<()> {
    use std::fmt::Write as _;
    let mut csv = String::from(
        "snapshot,episode,step,spectral_radius,slowest_damping,slowest_time_constant,j_tilde_h\n",
    );
    for (k, l) in s.snapshots.iter().enumerate() {
        writeln!(
            csv,
            "{k},{},{},{},{},{},{}",
            s.snapshot_episodes[k],
            s.snapshot_steps[k],
            l.spectral_radius,
            l.slowest_damping,
            l.slowest_time_constant,
            s.j_tilde_h[k]
        )
        .unwrap();
    }
    write_table(out, "stability", &csv, s)?;
    let x: Vec<f64> = s.snapshot_steps.iter().map(|&t| t as f64).collect();
    let line = |name: &str, y: &mut dyn Iterator<Item = f64>| {
        series(name, x.iter().copied().zip(y).collect())
    };
    figures::panels(
        &out.join("stability"),
        "Closed loop at the target state, every actor snapshot (linearised: J = A + BK)",
        "training step",
        &[
            panel(
                "spectral radius of J (< 1: locally stabilising)",
                "ρ(J)",
                vec![line(
                    "ρ(J)",
                    &mut s.snapshots.iter().map(|l| l.spectral_radius),
                )],
                false,
            ),
            // how far from 1, on a log axis, on which side: a radius of 1.000001 (never
            // stabilising) hid under a line at 1 on the linear axis
            panel(
                "|ρ(J) − 1|, on its side of 1",
                "|ρ(J) − 1|",
                vec![
                    line(
                        "ρ(J) > 1 (not stabilising)",
                        &mut s.snapshots.iter().map(|l| {
                            let d = l.spectral_radius - 1.0;
                            if d > 0.0 {
                                d
                            } else {
                                f64::NAN
                            }
                        }),
                    ),
                    line(
                        "ρ(J) < 1",
                        &mut s.snapshots.iter().map(|l| {
                            let d = 1.0 - l.spectral_radius;
                            if d > 0.0 {
                                d
                            } else {
                                f64::NAN
                            }
                        }),
                    ),
                ],
                true,
            ),
            panel(
                "damping ratio of the slowest mode",
                "ζ",
                vec![line(
                    "ζ",
                    &mut s.snapshots.iter().map(|l| l.slowest_damping),
                )],
                false,
            ),
            panel(
                "J̃_H of the snapshot's policy (eq. 2.16)",
                "J̃_H",
                vec![line("J̃_H", &mut s.j_tilde_h.iter().copied())],
                false,
            ),
        ]
        .into_iter()
        .chain((!lands.is_empty()).then(|| {
            // each landscape at its reference snapshot's step, in step order
            let mut at: Vec<(f64, &landscape::Landscape)> = lands
                .iter()
                .filter_map(|l| {
                    let k = l.json.reference_snapshot;
                    s.snapshot_steps.get(k).map(|&t| (t as f64, l))
                })
                .collect();
            at.sort_by(|a, b| a.0.total_cmp(&b.0));
            let index = |f: fn(&landscape::indices::Indices) -> Option<f64>| -> Vec<(f64, f64)> {
                at.iter()
                    .filter_map(|(t, l)| f(&l.json.indices_grid_relative).map(|v| (*t, v)))
                    .collect()
            };
            panel(
                "landscape indices at their reference snapshots (grid-relative)",
                "index",
                vec![
                    series("critic sharpness", index(|i| i.sharpness)),
                    series("basin area", index(|i| i.basin_area_total)),
                ],
                false,
            )
        }))
        .collect::<Vec<_>>(),
    )?;
    Ok(())
}
