//! `rlscape report RUN... --out DIR`: one HTML page that works offline (plotly.js written
//! beside it, no CDN) with, per run, the rotatable critic surface (log-z toggle), the contour
//! with the optimisation path (hovering a snapshot shows its episode, the plane's loss beside
//! the true loss and the off-plane residual), the indices with their definitions, the training
//! curves, and the landscape movie: the temporal landscapes as frames with a play button and a
//! slider. Runs share one colour scale. (Not yet: the actor surfaces, the chapter-4 views, the
//! movie's data and weights beside each frame, `--gif`, and a report from every `reproduce`.)

use crate::{Error, Result};
use serde::Serialize;
use std::path::Path;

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
    path_hover: Vec<String>,
}

#[derive(Serialize)]
struct RunPage {
    name: String,
    final_landscape: Frame,
    movie: Vec<Frame>,
    indices: Vec<(String, String, String)>,
    training: Vec<(f64, f64)>,
}

fn frame(l: &landscape::Landscape) -> Frame {
    let j = &l.json;
    let nb = j.beta.len();
    let z = (0..nb)
        .map(|b| {
            (0..j.alpha.len())
                .map(|a| Some(l.loss[a * nb + b]).filter(|v| v.is_finite()))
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
    Frame {
        label: j.reference.clone(),
        alpha: j.alpha.clone(),
        beta: j.beta.clone(),
        z,
        path_alpha: j.trajectory.iter().map(|p| p[0]).collect(),
        path_beta: j.trajectory.iter().map(|p| p[1]).collect(),
        path_hover,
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

/// Writes `report.html` and `plotly.min.js` into `out` for the runs in `runs`, each with its
/// final critic landscape and the temporal ones of its reference batches (`grid` points an
/// axis), taking plotly from `plotly` (a path to plotly.min.js).
pub fn write(runs: &[&Path], out: &Path, grid: usize, plotly: &Path) -> Result<()> {
    let js = std::fs::read(plotly).map_err(|e| {
        Error::Input(format!(
            "{}: cannot read plotly.min.js ({e}); run scripts/plotly.sh, or set RLSCAPE_PLOTLY",
            plotly.display()
        ))
    })?;
    let mut pages = Vec::new();
    for &run_dir in runs {
        let run = run::Run::open(run_dir)?;
        let opts = landscape::Options {
            grid,
            ..Default::default()
        };
        let fin = crate::landscape(run_dir, &opts, false, &|| {})?;
        // the frames in training order: episode-N / step-N by N, the final one last
        let mut labels = run.manifest.references.clone();
        labels.sort_by_key(|l| match landscape::Reference::parse(l) {
            Ok(landscape::Reference::Episode(n) | landscape::Reference::Step(n)) => (0, n),
            _ => (1, 0),
        });
        let mut movie = Vec::new();
        for label in &labels {
            let reference = landscape::Reference::parse(label).map_err(|e| Error::Input(e.0))?;
            if reference == landscape::Reference::Final {
                // the final landscape is built already
                movie.push(frame(&fin));
                continue;
            }
            let o = landscape::Options {
                reference,
                ..opts.clone()
            };
            movie.push(frame(&crate::landscape(run_dir, &o, false, &|| {})?));
        }
        let steps = run.steps()?;
        let w = steps.len().div_ceil(2000).max(1);
        let training = steps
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
        pages.push(RunPage {
            name: run_dir.display().to_string(),
            indices: indices(&fin),
            final_landscape: frame(&fin),
            movie,
            training,
        });
    }
    // inside a <script>: a "</" in any string (a run path) must not close it
    let data = serde_json::to_string(&pages)
        .map_err(Error::output)?
        .replace("</", "<\\/");
    let html = PAGE.replace("__DATA__", &data);
    std::fs::create_dir_all(out).map_err(|e| Error::output(format!("{}: {e}", out.display())))?;
    run::write_atomic(&out.join("plotly.min.js"), &js).map_err(Error::output)?;
    run::write_atomic(&out.join("report.html"), html.as_bytes()).map_err(Error::output)?;
    Ok(())
}

const PAGE: &str = r#"<!doctype html>
<html><head><meta charset="utf-8"><title>rlscape report</title>
<script src="plotly.min.js"></script>
<style>body{font-family:sans-serif;margin:2em} table{border-collapse:collapse} td,th{border:1px solid #ccc;padding:4px 8px}</style>
</head><body>
<h1>rlscape report</h1>
<div id="runs"></div>
<script>
const runs = __DATA__;
const errors = [];
window.addEventListener('error', e => errors.push(String(e.message)));
let lo = Infinity, hi = -Infinity;
for (const r of runs) for (const row of r.final_landscape.z) for (const v of row) if (v !== null) { lo = Math.min(lo, v); hi = Math.max(hi, v); }
const root = document.getElementById('runs');
runs.forEach((r, k) => {
  const sec = document.createElement('section');
  sec.innerHTML = `<h2></h2><div id="s${k}" class="plot" style="height:500px"></div>
    <div id="c${k}" class="plot" style="height:500px"></div><div id="m${k}" class="plot" style="height:500px"></div>
    <div id="t${k}" class="plot" style="height:300px"></div><table id="i${k}"><tr><th>index</th><th>value</th><th>what it is</th></tr></table>`;
  sec.querySelector('h2').textContent = r.name; // a path is text, whatever it holds
  root.appendChild(sec);
  const f = r.final_landscape;
  Plotly.newPlot(`s${k}`, [{type: 'surface', x: f.alpha, y: f.beta, z: f.z, cmin: lo, cmax: hi, colorscale: 'Viridis'}],
    {title: 'critic match loss (final)', updatemenus: [{buttons: [
      {label: 'linear z', method: 'relayout', args: ['scene.zaxis.type', 'linear']},
      {label: 'log z', method: 'relayout', args: ['scene.zaxis.type', 'log']}]}]});
  Plotly.newPlot(`c${k}`, [
    {type: 'contour', x: f.alpha, y: f.beta, z: f.z, zmin: lo, zmax: hi, colorscale: 'Viridis'},
    {type: 'scatter', mode: 'lines+markers', x: f.path_alpha, y: f.path_beta, text: f.path_hover, hoverinfo: 'text', line: {color: 'white'}}],
    {title: 'contour and path'});
  if (r.movie.length > 0) {
    const m = r.movie;
    Plotly.newPlot(`m${k}`, [{type: 'contour', x: m[0].alpha, y: m[0].beta, z: m[0].z, colorscale: 'Viridis'}],
      {title: 'landscape movie', sliders: [{steps: m.map(fr => ({label: fr.label, method: 'animate', args: [[fr.label], {mode: 'immediate'}]}))}],
       updatemenus: [{type: 'buttons', buttons: [{label: 'play', method: 'animate', args: [null]}]}]})
      .then(() => Plotly.addFrames(`m${k}`, m.map(fr => ({name: fr.label, data: [{z: fr.z, x: fr.alpha, y: fr.beta}]}))));
  }
  Plotly.newPlot(`t${k}`, [{type: 'scatter', x: r.training.map(p => p[0]), y: r.training.map(p => p[1])}],
    {title: 'mean |TD| (bin means)', xaxis: {title: 'step'}, yaxis: {type: 'log'}});
  const t = document.getElementById(`i${k}`);
  for (const [n, v, d] of r.indices) t.insertAdjacentHTML('beforeend', `<tr><td>${n}</td><td>${v}</td><td>${d}</td></tr>`);
});
// what a test (or a curious reader) can check in the DOM once everything is drawn; with
// #selftest the first movie also moves its slider to the last frame
const origError = console.error;
console.error = (...a) => { errors.push(a.map(String).join(' ')); origError(...a); };
window.addEventListener('load', () => setTimeout(() => {
  const plots = [...document.querySelectorAll('.plot')].filter(d => d.data);
  document.body.dataset.plots = plots.length;
  document.body.dataset.rendered = plots.filter(d => d.querySelector('.main-svg')).length;
  const movie = document.getElementById('m0');
  const finish = () => {
    document.body.dataset.errors = JSON.stringify(errors);
    document.body.dataset.done = '1';
  };
  if (location.hash === '#selftest' && movie && movie.data && runs[0].movie.length > 1) {
    // what the slider's last step does, as plotly's slider runs it
    const before = JSON.stringify(movie.data[0].z);
    const steps = movie.layout.sliders[0].steps, last = steps[steps.length - 1];
    Plotly.animate(movie, last.args[0], {mode: 'immediate', transition: {duration: 0}, frame: {duration: 0, redraw: true}})
      .catch(e => errors.push('animate: ' + e));
    setTimeout(() => {
      document.body.dataset.slider = JSON.stringify(movie.data[0].z) !== before ? 'changed' : 'unchanged';
      document.body.dataset.frames = (movie._transitionData && movie._transitionData._frames || []).length;
      finish();
    }, 1500);
  } else {
    finish();
  }
}, 500));
</script></body></html>
"#;
