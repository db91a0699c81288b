//! `rlscape report RUN... --out DIR`: one HTML page (`report.html`, its template
//! `report.html` beside this file) that works offline, plotly.js written beside it (no CDN).
//! Runs stand side by side, one column each and up to four a row (four fit a 1400 px screen),
//! every view on one colour scale across the runs of one plant and one loss:
//! rotatable critic and actor surfaces (log-z toggle) with the path on them; the contour with
//! the optimisation path (hovering a snapshot shows its episode, the plane's loss beside the
//! true loss and the off-plane residual); the landscape movie, whose slider and play button move
//! the temporal landscapes together with each snapshot's reference batch (its states and TD
//! targets) and critic weights; the indices with their definitions; the training curves; the
//! chapter-4 views. With `gif`, each run's movie is also `movie-K.gif`.

use crate::{Error, Result};
use run::NetKind;
use serde::Serialize;
use std::path::{Path, PathBuf};

mod compact;
mod plotly;
use compact::{round_numbers, shared_final_frame, thin_frames};
pub use plotly::plotly;

/// A run on the page.
pub struct Entry {
    /// its name on the page
    pub name: String,
    pub run: PathBuf,
    /// a directory holding landscapes of this run already built, laid out as a sweep lays
    /// them out (`landscape-critic-final-pca/`, `landscape-actor-final-pca/`, …): those the
    /// page draws are read instead of built again when they have its grid, every other one is
    /// drawn as well, and an actor surface is drawn only when one is there
    pub built: Option<PathBuf>,
}

/// The landscapes of one entry: read from its `built` directory when there, else built.
struct Source<'a> {
    entry: &'a Entry,
    opts: &'a landscape::Options,
    /// points an axis of a temporal landscape (a movie frame) the page builds itself: the
    /// page's grid, or on a compact page the lines it keeps of one (built so, never thinned)
    temporal_grid: usize,
}

impl Source<'_> {
    /// The directory a sweep gives the PCA landscape of `net` at reference `label`.
    fn dir(&self, net: &str, label: &str) -> Option<PathBuf> {
        let d = self
            .entry
            .built
            .as_ref()?
            .join(format!("landscape-{net}-{label}-pca"));
        d.join("landscape.json").exists().then_some(d)
    }

    fn get(&self, net: NetKind, reference: landscape::Reference) -> Result<landscape::Landscape> {
        if let Some(d) = self.dir(net.as_str(), &reference.label()) {
            let l = landscape::Landscape::read(&d).map_err(Error::input)?;
            if l.json.alpha.len() == self.opts.grid {
                return Ok(l);
            }
        } else if net == NetKind::Actor && self.entry.built.is_some() {
            // a chapter without actor landscapes (chapter 2's thesis has none) is drawn as it
            // is; the command builds them
            return Err(Error::Input(format!(
                "none was built for this run; `rlscape report {}` builds it",
                self.entry.run.display()
            )));
        }
        let grid = match reference {
            landscape::Reference::Final => self.opts.grid,
            _ => self.temporal_grid,
        };
        let o = landscape::Options {
            reference,
            grid,
            ..self.opts.clone()
        };
        crate::landscape(&self.entry.run, &o, net, &|| {})
    }

    /// Every landscape in `built` but those the page draws already (`used`, directory names),
    /// in name order.
    fn others(&self, used: &[String]) -> Result<Vec<Frame>> {
        let Some(b) = &self.entry.built else {
            return Ok(vec![]);
        };
        let mut names: Vec<String> = std::fs::read_dir(b)
            .map_err(|e| Error::input(format!("{}: {e}", b.display())))?
            .filter_map(|d| d.ok()?.file_name().into_string().ok())
            .filter(|n| n.starts_with("landscape-") && !used.contains(n))
            .filter(|n| b.join(n).join("landscape.json").exists())
            .collect();
        names.sort();
        names
            .iter()
            .map(|n| {
                let l = landscape::Landscape::read(&b.join(n)).map_err(Error::input)?;
                let mut f = frame(&l);
                f.title = format!("{} ({})", n.trim_start_matches("landscape-"), f.title);
                Ok(f)
            })
            .collect()
    }
}

/// At most this many points a movie frame's data, targets or weights draws (every k-th beyond),
/// and bins the TD curve has.
const MAX_POINTS: usize = 2000;
/// The same on a compact page.
const COMPACT_POINTS: usize = 500;

/// One landscape as the page draws it.
#[derive(Serialize)]
struct Frame {
    label: String,
    alpha: Vec<f64>,
    beta: Vec<f64>,
    /// [β][α], the orientation plotly's `z` takes
    z: Vec<Vec<Option<f64>>>,
    path_alpha: Vec<f64>,
    path_beta: Vec<f64>,
    /// the plane's loss under each snapshot (where the path lies on the surface)
    path_loss: Vec<Option<f64>>,
    path_hover: Vec<String>,
    /// the loss at the reference, the plane's origin
    reference_loss: Option<f64>,
    title: String,
    /// an on-policy actor landscape's trust region, [β][α] as `z`: the mean KL from the
    /// rollout's policy and the share of clipped ratios (PPO's)
    #[serde(skip_serializing_if = "Option::is_none")]
    kl: Option<Vec<Vec<Option<f64>>>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    clip_fraction: Option<Vec<Vec<Option<f64>>>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    clip_range: Option<f64>,
    /// the loss the landscape evaluates, in words (its definition in landscape.json): the page
    /// shares a colour scale only across runs of one plant and one loss
    loss: String,
}

/// [α][β] → [β][α], plotly's orientation.
fn transposed(g: &[Vec<Option<f64>>]) -> Vec<Vec<Option<f64>>> {
    let nb = g.first().map_or(0, Vec::len);
    (0..nb)
        .map(|b| g.iter().map(|row| row[b]).collect())
        .collect()
}

/// A movie frame: the landscape, and what it is made of, the reference batch the loss matches
/// (its states, the data, and its TD targets) and the critic's weights at the snapshot.
#[derive(Serialize)]
struct MovieFrame {
    landscape: Frame,
    /// the batch's states in the movie's two state components
    data_x: Vec<f64>,
    data_y: Vec<f64>,
    targets: Vec<f64>,
    weights: Vec<f64>,
}

#[derive(Serialize)]
struct Movie {
    frames: Vec<MovieFrame>,
    /// the state components the data panel shows (the two of largest variance over all frames)
    data_names: [String; 2],
    /// every k-th sample / weight is drawn
    data_every: usize,
    weights_every: usize,
}

#[derive(Serialize)]
struct RunPage {
    name: String,
    status: String,
    /// the plant's kind (or the environment's name): with the loss, what the page shares a
    /// colour scale across
    plant: String,
    /// none when the final critic landscape cannot be built (said in `skipped`)
    critic: Option<Frame>,
    actor: Option<Frame>,
    movie: Movie,
    /// the other landscapes built for this run (a chapter's random and filter planes, its
    /// mid-learning one)
    others: Vec<Frame>,
    indices: Vec<(String, String, String)>,
    /// (first step, mean |TD|) of each bin of `td_bin` steps
    td: Vec<(f64, f64)>,
    td_bin: usize,
    /// (episode, return, steps)
    episodes: Vec<(u64, f64, u64)>,
    views: Option<crate::views::Views>,
    /// the time axis of the views: seconds per step, when the run has a fixed one
    dt: Option<f64>,
    /// what the page leaves out of this run, each with why
    skipped: Vec<String>,
}

fn finite(v: f64) -> Option<f64> {
    Some(v).filter(|v| v.is_finite())
}

fn frame(l: &landscape::Landscape) -> Frame {
    let j = &l.json;
    let nb = j.beta.len();
    let z = (0..nb)
        .map(|b| {
            (0..j.alpha.len())
                .map(|a| finite(l.loss[a * nb + b]))
                .collect()
        })
        .collect();
    let path_hover = (0..j.trajectory.len())
        .map(|k| {
            format!(
                "snapshot {k}, episode {}<br>plane loss {:.6}<br>true loss {:.6}<br>off-plane residual {:.3}",
                j.snapshot_episodes.get(k).copied().unwrap_or(0),
                j.plane_loss_at_trajectory.get(k).copied().unwrap_or(f64::NAN),
                j.trajectory_loss.get(k).copied().unwrap_or(f64::NAN),
                j.trajectory_residual.get(k).copied().unwrap_or(f64::NAN)
            )
        })
        .collect();
    let same = crate::plots::same_as_final(j);
    Frame {
        label: j.reference.clone(),
        alpha: j.alpha.clone(),
        beta: j.beta.clone(),
        z,
        path_alpha: j.trajectory.iter().map(|p| p[0]).collect(),
        path_beta: j.trajectory.iter().map(|p| p[1]).collect(),
        path_loss: j
            .plane_loss_at_trajectory
            .iter()
            .map(|&v| finite(v))
            .collect(),
        path_hover,
        reference_loss: finite(j.loss_at_reference),
        title: format!(
            "reference {}, episode {}{same}",
            j.reference, j.reference_episode
        ),
        kl: j.trust_region.as_ref().map(|t| transposed(&t.kl)),
        clip_fraction: j
            .trust_region
            .as_ref()
            .and_then(|t| t.clip_fraction.as_deref().map(transposed)),
        clip_range: j.trust_region.as_ref().and_then(|t| t.clip_range),
        loss: format!("{} {}", j.net.as_str(), j.loss),
    }
}

/// The indices with what each one is.
fn indices(l: &landscape::Landscape) -> Vec<(String, String, String)> {
    let ix = &l.json.indices;
    let f = |v: Option<f64>| {
        v.map(|x| format!("{x:.6}"))
            .unwrap_or_else(|| "undefined".into())
    };
    vec![
        (
            "sharpness".into(),
            f(ix.sharpness),
            format!("eq. 2.11: the largest normalised loss (L − L*)/IQR on the circle of radius ε = {} around the reference", ix.epsilon),
        ),
        (
            "basin area".into(),
            f(ix.basin_area_total),
            format!("eq. 2.12: the area of the plane where (L − L*)/IQR ≤ ρ = {}", ix.rho),
        ),
        (
            "log κ".into(),
            f(ix.log_kappa),
            "eq. 2.13: ln(λmax/λmin) of the Hessian of a quadratic fitted around the reference".into(),
        ),
    ]
}

/// Mean |TD| over bins of consecutive steps (at most `max` bins): (first step, mean) of each,
/// and the bin's length.
fn td_bins(steps: &[run::StepRow], max: usize) -> (Vec<(f64, f64)>, usize) {
    let w = every(steps.len(), max);
    let bins = steps
        .chunks(w)
        .map(|c| {
            let fin: Vec<f64> = c
                .iter()
                .map(|s| s.td_error.abs())
                .filter(|v| v.is_finite())
                .collect();
            (
                c[0].step as f64,
                fin.iter().sum::<f64>() / fin.len().max(1) as f64,
            )
        })
        .collect();
    (bins, w)
}

/// Every `every`-th value (see [`every`]).
fn thin(v: &[f64], every: usize) -> Vec<f64> {
    v.iter().step_by(every).copied().collect()
}

/// The least step that keeps at most `max` of `n` values.
fn every(n: usize, max: usize) -> usize {
    n.div_ceil(max).max(1)
}

/// The two state components of largest variance over the batches (fixed for the whole movie,
/// so its data panel's axes stay the same); one state component pairs with the first action.
fn data_axes(batches: &[run::ReferenceBatch]) -> (usize, usize) {
    let n = batches.first().map_or(0, |b| b.state_dim);
    let var = |c: usize| {
        let xs: Vec<f64> = batches
            .iter()
            .flat_map(|b| b.states.iter().skip(c).step_by(n).copied())
            .filter(|v| v.is_finite())
            .collect();
        let m = xs.iter().sum::<f64>() / xs.len().max(1) as f64;
        xs.iter().map(|x| (x - m).powi(2)).sum::<f64>()
    };
    let mut order: Vec<usize> = (0..n).collect();
    // largest first; ties keep the state's own order
    order.sort_by(|&a, &b| var(b).total_cmp(&var(a)).then(a.cmp(&b)));
    let (a, b) = (order.first().copied().unwrap_or(0), order.get(1).copied());
    match b {
        Some(b) => (a.min(b), a.max(b)),
        None => (a, usize::MAX),
    }
}

/// The movie of the run's temporal landscapes in training order (episode-N / step-N by N, the
/// final one last), `fin` being the final one; returns the landscapes too (for the GIF). A
/// frame that cannot be built (a run that diverged before its batch) is left out and said in
/// `skipped`.
fn movie(
    src: &Source,
    max_points: usize,
    run: &run::Run,
    fin: Option<landscape::Landscape>,
    skipped: &mut Vec<String>,
) -> Result<(Movie, Vec<landscape::Landscape>)> {
    let mut labels = run.manifest.references.clone();
    labels.sort_by_key(|l| match landscape::Reference::parse(l) {
        Ok(landscape::Reference::Episode(n) | landscape::Reference::Step(n)) => (0, n),
        _ => (1, 0),
    });
    let mut fin = fin;
    let mut ls = Vec::new();
    let mut batches = Vec::new();
    for label in &labels {
        let reference = landscape::Reference::parse(label).map_err(|e| Error::Input(e.0))?;
        let l = match (&reference, fin.take()) {
            // the final landscape is built already, or could not be (said once, already)
            (landscape::Reference::Final, Some(f)) => Ok(f),
            (landscape::Reference::Final, None) => continue,
            (_, f) => {
                fin = f;
                src.get(NetKind::Critic, reference)
            }
        };
        match l.and_then(|l| Ok((l, run.reference(label)?))) {
            Ok((l, b)) => {
                ls.push(l);
                batches.push(b);
            }
            Err(e) => skipped.push(format!("movie frame {label}: {e}")),
        }
    }
    let (cx, cy) = data_axes(&batches);
    let names = run
        .manifest
        .plant
        .as_ref()
        .map(|p| p.state_names())
        .unwrap_or_default();
    let name = |c: usize| match names.get(c) {
        Some(n) => crate::plots::greek(n).to_string(),
        None => format!("x{}", c + 1),
    };
    let m = batches.iter().map(|b| b.len()).max().unwrap_or(0);
    let (data_every, weights_every) = (
        every(m, max_points),
        every(ls.first().map_or(0, |l| l.center.len()), max_points),
    );
    let frames = ls
        .iter()
        .zip(&batches)
        .map(|(l, b)| {
            let n = b.state_dim;
            let comp = |c: usize| -> Vec<f64> {
                match c {
                    usize::MAX => b
                        .actions
                        .iter()
                        .step_by(b.action_dim.max(1))
                        .copied()
                        .collect(),
                    c => b.states.iter().skip(c).step_by(n).copied().collect(),
                }
            };
            MovieFrame {
                landscape: frame(l),
                data_x: thin(&comp(cx), data_every),
                data_y: thin(&comp(cy), data_every),
                targets: thin(&b.td_targets, data_every),
                // the reference snapshot's critic weights: the plane's centre w_r
                weights: thin(&l.center, weights_every),
            }
        })
        .collect();
    let y_name = if cy == usize::MAX {
        "u₁".into()
    } else {
        name(cy)
    };
    Ok((
        Movie {
            frames,
            data_names: [name(cx), y_name],
            data_every,
            weights_every,
        },
        ls,
    ))
}

/// Bytes a report holds for each point of each of its landscapes: the landscape's own while it
/// is built ([`landscape::BYTES_PER_POINT`]), its grid kept for the page, and the page's text
/// of it (a number of up to 20 characters).
const REPORT_BYTES_PER_POINT: f64 = landscape::BYTES_PER_POINT + 8.0 + 24.0;

/// `--grid` against the memory the whole page will hold (every run's critic, actor and
/// temporal landscapes at once), from the runs' manifests alone: refused before any work.
pub fn check(runs: &[Entry], grid: usize) -> Result<()> {
    // a page of 2×2 (or empty) landscapes draws nothing a reader can use
    if grid < 3 {
        return Err(Error::Input(format!(
            "--grid {grid}: use at least 3 points per axis (51 by default)"
        )));
    }
    let mut landscapes = 0usize;
    for e in runs {
        let m = run::read_manifest(&e.run)?;
        landscapes += m.references.len() + 2;
    }
    landscape::check_grid(
        grid,
        REPORT_BYTES_PER_POINT * landscapes.max(1) as f64,
        0.0,
        &format!("points of each of the page's {landscapes} landscapes"),
    )
    .map_err(Error::input)
}

/// Writes `report.html` and `plotly.min.js` into `out` for the runs (each a name for the page
/// and its directory), each with its final critic and actor landscapes, the temporal ones of
/// its reference batches (`grid` points an axis) and its views, taking plotly from `plotly`
/// (see [`plotly`]); with `gif`, each run's movie also as `movie-K.gif` (K from 1). `progress`
/// is told each run as it starts. Returns the files written besides the page.
pub fn write(
    runs: &[Entry],
    out: &Path,
    grid: usize,
    plotly: &Path,
    gif: bool,
    progress: &dyn Fn(usize, &str),
) -> Result<Vec<PathBuf>> {
    check(runs, grid)?;
    let js = std::fs::read(plotly)
        .map_err(|e| Error::Input(format!("{}: cannot read ({e})", plotly.display())))?;
    let Page { html, movies } = page(runs, grid, gif, "plotly.min.js", false, progress)?;
    std::fs::create_dir_all(out).map_err(|e| Error::output(format!("{}: {e}", out.display())))?;
    // the GIFs side by side (each file its own; the bytes do not depend on the order)
    use rayon::prelude::*;
    let written = movies
        .par_iter()
        .enumerate()
        // a run whose movie has no frame has no GIF (its page says why)
        .filter(|(_, ls)| !ls.is_empty())
        .map(|(k, ls)| {
            let path = out.join(format!("movie-{}.gif", k + 1));
            let frames: Vec<&landscape::Landscape> = ls.iter().collect();
            crate::plots::movie_gif(&frames, &path, 800).map(|()| path)
        })
        .collect::<Result<Vec<PathBuf>>>()?;
    run::write_atomic(&out.join("plotly.min.js"), &js).map_err(Error::output)?;
    run::write_atomic(&out.join("report.html"), html.as_bytes()).map_err(Error::output)?;
    Ok(written)
}

/// A page's text, and with `gif` each run's movie landscapes (to draw its GIF from).
pub struct Page {
    pub html: String,
    pub movies: Vec<Vec<landscape::Landscape>>,
}

/// The page of the runs as [`write`] writes it, with nothing written: its script tag loads
/// plotly.js from `plotly_src` (a sweep's run pages, one directory down, share one copy as
/// `../plotly.min.js`); `compact` thins what it embeds (see [`compact`]). `check` the runs
/// first.
pub fn page(
    runs: &[Entry],
    grid: usize,
    gif: bool,
    plotly_src: &str,
    compact: bool,
    progress: &dyn Fn(usize, &str),
) -> Result<Page> {
    let max_points = if compact { COMPACT_POINTS } else { MAX_POINTS };
    let mut pages = Vec::new();
    let mut movies = Vec::new();
    for (k, entry) in runs.iter().enumerate() {
        progress(k, &entry.name);
        // the page reads the actor's snapshots (views, J̃_H) and the logs; the landscapes open
        // what they need themselves, so a SAC run's targets and second critic stay on disk
        let run = run::Run::open_with(&entry.run, |_| false)?;
        let opts = landscape::Options {
            grid,
            ..Default::default()
        };
        // a compact page keeps 27 of a 51-point grid's lines: its movie frames, which the page
        // builds, are built at 27 (a quarter of the work), not built at 51 and thinned
        let temporal_grid = match compact {
            true => compact::kept(grid),
            false => grid,
        };
        let src = Source {
            entry,
            opts: &opts,
            temporal_grid,
        };
        // the landscapes (parallel inside) beside the views and curves, which read the step log
        let (lands, rest) = rayon::join(
            || -> Result<_> {
                let mut skipped = Vec::new();
                let fin = src
                    .get(NetKind::Critic, landscape::Reference::Final)
                    .map_err(|e| skipped.push(format!("critic surface: {e}")))
                    .ok();
                let actor = src.get(NetKind::Actor, landscape::Reference::Final);
                let ix = fin.as_ref().map(indices).unwrap_or_default();
                let critic = fin.as_ref().map(frame);
                let (movie, ls) = movie(&src, max_points, &run, fin, &mut skipped)?;
                // what the page draws already of a sweep's landscapes
                let mut used = vec!["landscape-actor-final-pca".to_string()];
                used.extend(
                    ls.iter()
                        .map(|l| format!("landscape-critic-{}-pca", l.json.reference)),
                );
                let others = src.others(&used)?;
                Ok((critic, ix, actor, movie, ls, others, skipped))
            },
            || -> Result<_> {
                let steps = run.steps()?;
                let views = crate::views::compute_of(&run, &steps, 500, 0.98);
                Ok((td_bins(&steps, max_points), run.episodes()?, views))
            },
        );
        let (critic, ix, actor, movie, ls, others, mut skipped) = lands?;
        let ((td, td_bin), episodes, views) = rest?;
        let actor = match actor {
            Ok(a) => Some(frame(&a)),
            Err(e) => {
                skipped.push(format!("actor surface: {e}"));
                None
            }
        };
        let views = match views {
            Ok(v) => {
                skipped.extend(v.skipped.iter().cloned());
                Some(v)
            }
            Err(e) => {
                skipped.push(format!("views: {e}"));
                None
            }
        };
        let episodes = episodes
            .iter()
            .map(|e| (e.episode, e.ret, e.steps))
            .collect();
        let status = match run.manifest.diverged_at_step {
            Some(s) => format!("{:?}, at step {s}", run.manifest.status).to_lowercase(),
            None => format!("{:?}", run.manifest.status).to_lowercase(),
        };
        let plant = match (&run.manifest.plant, &run.manifest.environment) {
            (Some(p), _) => p.kind().to_string(),
            (None, Some(e)) => e.clone(),
            (None, None) => String::new(),
        };
        pages.push(RunPage {
            name: entry.name.clone(),
            status,
            plant,
            critic,
            actor,
            movie,
            others,
            indices: ix,
            td,
            td_bin,
            episodes,
            views,
            dt: run.analysis().dt,
            skipped,
        });
        if gif {
            movies.push(ls);
        }
    }
    let data = match compact {
        false => serde_json::to_string(&pages),
        true => {
            for p in &mut pages {
                thin_frames(p, grid);
            }
            serde_json::to_value(&pages).and_then(|mut v| {
                round_numbers(&mut v);
                shared_final_frame(&mut v);
                serde_json::to_string(&v)
            })
        }
    };
    // inside a <script>: a "</" in any string (a run path) must not close it
    let data = data.map_err(Error::output)?.replace("</", "<\\/");
    // a compact page's movie takes its final frame from the critic surface (the same landscape)
    let page = match compact {
        false => PAGE.to_string(),
        true => PAGE.replacen(
            "const runs = __DATA__;",
            "const runs = __DATA__;\nfor (const r of runs) for (const f of r.movie.frames) if (f.landscape === null) f.landscape = r.critic;",
            1,
        ),
    };
    let html = page
        .replace(
            r#"<script src="plotly.min.js">"#,
            &format!(r#"<script src="{plotly_src}">"#),
        )
        .replace("__DATA__", &data);
    Ok(Page { html, movies })
}

/// The page of one run of a sweep, for `runs/ID.html` beside the sweep's `sweep.html`: the run
/// page without its movie GIF, compact (a sweep's report of 20 runs stays within 10 MB),
/// plotly.js read from the sweep page's copy one directory up, and a link back to the sweep
/// page.
pub fn sweep_run_page(entry: &Entry, grid: usize) -> Result<String> {
    let one = std::slice::from_ref(entry);
    let p = page(one, grid, false, "../plotly.min.js", true, &|_, _| {})?;
    Ok(p.html.replacen(
        "<h1>rlscape report</h1>",
        r#"<h1>rlscape report</h1>
<p><a href="../sweep.html">← the sweep</a></p>"#,
        1,
    ))
}

const PAGE: &str = include_str!("../report.html");
