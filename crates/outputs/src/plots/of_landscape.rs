//! A landscape's figures: its surface, contour and (an on-policy policy's) trust-region maps,
//! and the landscape movie as a GIF.

use crate::Result;
use figures::{PathPoint, Surface};
use std::path::Path;

/// " (= final: …)" when a temporal reference lies after the weights stopped changing, so the
/// landscape is the final one again; else empty.
pub(crate) fn same_as_final(j: &landscape::LandscapeJson) -> String {
    match j.weights_settled_at_episode {
        Some(e) if j.reference != "final" && j.reference_episode >= e => {
            format!(" (= final: weights unchanged from episode {e})")
        }
        _ => String::new(),
    }
}

/// A share of the snapshots' variance below this is rounding noise: its direction carries no
/// motion (a cart-pole run that failed in its first episode: 5e-17).
const NO_MOTION: f64 = 1e-9;

/// A PCA plane's name: each direction's share of the snapshots' variance, to one decimal, and a
/// share too small for it to two significant digits. A direction of no share is any unit
/// vector orthogonal to the ones before it, so the title says it is arbitrary (a plane titled
/// "PC1 100.0 %, PC2 0.0 %" read as a second direction that meant something).
pub(crate) fn pca_name(explained: &[f64]) -> String {
    let share = |k: usize| explained.get(k).copied().unwrap_or(0.0);
    let pc = |k: usize| {
        let v = 100.0 * share(k);
        if share(k) >= NO_MOTION && v < 0.05 {
            let decimals = (1 - v.log10().floor() as i32).max(1) as usize;
            format!("PC{} {v:.decimals$} %", k + 1)
        } else {
            format!("PC{} {v:.1} %", k + 1)
        }
    };
    let why = match (share(0) < NO_MOTION, share(1) < NO_MOTION) {
        (true, _) => ": the weights never moved, both directions arbitrary",
        (false, true) => ": the second direction carries no motion, arbitrary",
        _ => "",
    };
    format!("PCA ({}, {}{why})", pc(0), pc(1))
}

/// What a landscape's figures draw: its title, its loss as rows over its axes (every k-th node
/// of a grid finer than [`FIGURE_NODES`] an axis, so a 5000² grid draws as fast and as small as
/// a 200² one; the files keep every node), its path.
pub(crate) struct Drawn {
    pub(crate) title: String,
    pub(crate) alpha: Vec<f64>,
    pub(crate) beta: Vec<f64>,
    pub(crate) rows: Vec<Vec<f64>>,
    pub(crate) path: Vec<PathPoint>,
    pub(crate) far: String,
}

/// The most nodes a figure draws along an axis.
const FIGURE_NODES: usize = 201;

impl Drawn {
    pub(crate) fn of(l: &landscape::Landscape) -> Drawn {
        let j = &l.json;
        let proj = match j.directions {
            landscape::DirectionKind::Pca => pca_name(&j.explained_variance),
            landscape::DirectionKind::Random => "random orthonormal directions".into(),
            landscape::DirectionKind::Filter => format!(
                "filter-normalised directions (cos {:.3})",
                j.direction_cosine
            ),
            landscape::DirectionKind::Hessian => format!(
                "Hessian eigenvectors (λ1 {:.4e}, λ2 {:.4e})",
                j.hessian_eigenvalues.first().copied().unwrap_or(f64::NAN),
                j.hessian_eigenvalues.get(1).copied().unwrap_or(f64::NAN)
            ),
        };
        // the loss by what the run's analysis section says it is
        let field = |k: &str| j.loss.get(k).and_then(|v| v.as_str()).unwrap_or("");
        let what = match (j.net, field("kind"), field("of")) {
            (run::NetKind::Actor, "clipped-surrogate", _) => "PPO's clipped surrogate",
            (run::NetKind::Actor, "policy-gradient", _) => "A2C's policy loss",
            (run::NetKind::Actor, "soft", _) => "SAC's actor loss",
            (run::NetKind::Actor, _, _) => "Actor loss (eq. 4.4)",
            (_, _, "v") => "Value loss",
            (_, _, "q-discrete") => "DQN's TD loss",
            _ => "Critic match loss",
        };
        let same = same_as_final(j);
        let (ka, kb) = (
            j.alpha.len().div_ceil(FIGURE_NODES).max(1),
            j.beta.len().div_ceil(FIGURE_NODES).max(1),
        );
        let thinned = if ka > 1 || kb > 1 {
            format!(" (drawn from 1 node in {})", ka.max(kb))
        } else {
            String::new()
        };
        Drawn {
            title: format!("{what}, {proj}, reference {}{same}{thinned}", j.reference),
            alpha: j.alpha.iter().step_by(ka).copied().collect(),
            beta: j.beta.iter().step_by(kb).copied().collect(),
            rows: l
                .loss
                .chunks(j.beta.len())
                .step_by(ka)
                .map(|r| r.iter().step_by(kb).copied().collect())
                .collect(),
            path: j
                .trajectory
                .iter()
                .zip(&j.trajectory_off_plane)
                .map(|(p, &off)| PathPoint {
                    alpha: p[0],
                    beta: p[1],
                    off_plane: off,
                })
                .collect(),
            far: format!(
                "far from plane (off-plane share > {})",
                j.off_plane_threshold
            ),
        }
    }

    pub(crate) fn surface(&self) -> Surface<'_> {
        Surface {
            alpha: &self.alpha,
            beta: &self.beta,
            loss: &self.rows,
        }
    }

    /// The indices' sets in the loss's own units: L̃ = (L − L*) / IQR (eq. 2.12).
    pub(crate) fn marks<'a>(
        &'a self,
        j: &landscape::LandscapeJson,
        levels: Option<&'a [f64]>,
    ) -> figures::ContourMarks<'a> {
        let ix = &j.indices;
        figures::ContourMarks {
            value: "loss",
            off_plane: &self.far,
            basin: (ix.iqr.is_finite() && ix.iqr > 0.0)
                .then_some((j.loss_at_reference + ix.rho * ix.iqr, ix.rho)),
            epsilon: Some(ix.epsilon),
            levels,
            points: None,
            axes: None,
        }
    }
}

pub fn landscape(l: &landscape::Landscape, out: &Path) -> Result<()> {
    let j = &l.json;
    let d = Drawn::of(l);
    let surface = d.surface();
    // the path at the plane's loss under each snapshot, ending at the reference
    let on_surface: Vec<(f64, f64, f64)> = j
        .trajectory
        .iter()
        .zip(&j.plane_loss_at_trajectory)
        .map(|(p, &l)| (p[0], p[1], l))
        .collect();
    figures::surface_3d_with(&out.join("surface"), &d.title, &surface, &on_surface, false)?;
    // a landscape spanning decades: the same surface in log₁₀ loss beside it
    let finite = l.loss.iter().copied().filter(|v| v.is_finite());
    let (lo, hi) = finite.fold((f64::INFINITY, 0.0f64), |(a, b), v| (a.min(v), b.max(v)));
    if lo > 0.0 && hi > 10.0 * lo {
        let log_title = format!("{} (log₁₀)", d.title);
        figures::surface_3d_with(
            &out.join("surface_log"),
            &log_title,
            &surface,
            &on_surface,
            true,
        )?;
    }
    figures::contour_2d_with(
        &out.join("contour"),
        &d.title,
        &surface,
        &d.path,
        &d.marks(j, None),
    )?;
    // an on-policy policy's trust region on the same plane, each measure its own map
    if let Some(t) = &j.trust_region {
        let mut maps = vec![(
            "trust_kl",
            "mean KL(π_ref ‖ π) over the rollout's states",
            "KL",
            &t.kl,
        )];
        if let Some(c) = &t.clip_fraction {
            maps.push((
                "trust_clip_fraction",
                "share of samples whose ratio leaves 1 ± ε",
                "clip fraction",
                c,
            ));
        }
        for (stem, what, value, grid) in maps {
            let (ka, kb) = (
                j.alpha.len().div_ceil(FIGURE_NODES).max(1),
                j.beta.len().div_ceil(FIGURE_NODES).max(1),
            );
            let rows: Vec<Vec<f64>> = grid
                .iter()
                .step_by(ka)
                .map(|r| {
                    r.iter()
                        .step_by(kb)
                        .map(|v| v.unwrap_or(f64::NAN))
                        .collect()
                })
                .collect();
            let map = Surface {
                alpha: &d.alpha,
                beta: &d.beta,
                loss: &rows,
            };
            let marks = figures::ContourMarks {
                value,
                off_plane: &d.far,
                basin: None,
                epsilon: None,
                levels: None,
                points: None,
                axes: None,
            };
            let clip = t
                .clip_range
                .map(|c| format!(", ε = {c}"))
                .unwrap_or_default();
            let title = format!("Trust region: {what}{clip}, reference {}", j.reference);
            figures::contour_2d_with(&out.join(stem), &title, &map, &d.path, &marks)?;
        }
    }
    Ok(())
}

/// The landscape movie as an animated GIF at `path`: one contour per landscape, in the order
/// given, all on one colour scale (the levels of every frame's losses), `delay_ms` a frame.
pub fn movie_gif(frames: &[&landscape::Landscape], path: &Path, delay_ms: u32) -> Result<()> {
    let drawn: Vec<Drawn> = frames.iter().map(|l| Drawn::of(l)).collect();
    let levels = figures::contour_levels(frames.iter().flat_map(|l| l.loss.iter().copied()));
    let n = frames.len();
    let frames: Vec<figures::ContourFrame> = frames
        .iter()
        .zip(&drawn)
        .enumerate()
        .map(|(k, (l, d))| figures::ContourFrame {
            title: format!("{} · frame {} of {n}", d.title, k + 1),
            surface: d.surface(),
            path: d.path.clone(),
            marks: d.marks(&l.json, Some(&levels)),
        })
        .collect();
    figures::contour_gif(path, &frames, delay_ms)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::pca_name;

    #[test]
    fn a_pca_plane_without_a_second_motion_says_its_direction_is_arbitrary() {
        // a cart-pole run that failed in its first episode: PC2's share is rounding noise
        assert_eq!(
            pca_name(&[1.0, 5.4e-17]),
            "PCA (PC1 100.0 %, PC2 0.0 %: the second direction carries no motion, arbitrary)"
        );
        assert_eq!(
            pca_name(&[0.0, 0.0]),
            "PCA (PC1 0.0 %, PC2 0.0 %: the weights never moved, both directions arbitrary)"
        );
        // a small share that is motion: its digits, no warning
        assert_eq!(
            pca_name(&[0.9998, 1.2e-4]),
            "PCA (PC1 100.0 %, PC2 0.012 %)"
        );
        assert_eq!(pca_name(&[0.663, 0.202]), "PCA (PC1 66.3 %, PC2 20.2 %)");
    }
}
