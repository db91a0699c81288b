//! What the outputs read of a SAC run, whose actor acts in [−1, 1] (its `output_scale` is 1)
//! while the plant takes u = u_max·a: the saturation view (issue 15's suspected bug, refuted:
//! its bound is the run's action space, the plant's u_max, so its fraction is the one counted
//! here by hand from the step log) and the evaluation rollout's deterministic action.

#[allow(dead_code)] // the Slurm helpers serve other test files
mod common;
use common::ok;

/// A short SAC run on the chapter-3 spacecraft, in `t`.
fn sac_run(t: &tempfile::TempDir) -> std::path::PathBuf {
    let dir = t.path().join("sac");
    let cfg = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../configs/ch3-sac-spacecraft.toml"
    );
    ok(&[
        "train",
        cfg,
        "--out",
        dir.to_str().unwrap(),
        "--set",
        "sac.total_steps=1500",
        "--set",
        "sac.hidden=16",
        "--set",
        "sac.snapshot_every=500",
        "--set",
        "sac.reference_steps=[]",
        "--no-figures",
    ]);
    dir
}

#[test]
fn saturation_of_a_sac_run_is_counted_against_the_plants_bound() {
    let t = tempfile::tempdir().unwrap();
    let dir = sac_run(&t);
    let run = run::Run::open(&dir).unwrap();
    let plant = run.manifest.plant.as_ref().unwrap();
    let u_max = plant.action_bound();
    assert!(
        u_max != 1.0,
        "a plant whose bound differs from the actor's output scale"
    );
    assert_eq!(run.analysis().networks.actor.mlp.output_scale, 1.0);
    // by hand: the step log's last columns are u1..um, in the plant's units
    let (head, rows) = common::step_rows(&dir);
    let (ep_col, u_cols): (usize, Vec<usize>) = (
        head.iter().position(|h| h == "episode").unwrap(),
        (0..head.len())
            .filter(|&k| head[k].starts_with('u'))
            .collect(),
    );
    assert_eq!(u_cols.len(), 3);
    let mut per: Vec<(u64, usize, usize)> = vec![];
    let mut any_near = 0;
    for f in &rows {
        let ep = f[ep_col] as u64;
        let u: Vec<f64> = u_cols.iter().map(|&k| f[k]).collect();
        assert!(
            u.iter().all(|v| v.abs() <= u_max),
            "applied torques within the plant's bound"
        );
        let hit = u.iter().any(|v| v.abs() >= 0.98 * u_max);
        any_near += usize::from(u.iter().any(|v| v.abs() >= 0.98 && v.abs() < 0.98 * u_max));
        match per.last_mut() {
            Some((e, n, h)) if *e == ep => {
                *n += 1;
                *h += usize::from(hit);
            }
            _ => per.push((ep, 1, usize::from(hit))),
        }
    }
    // the run tells the two bounds apart: some steps sit between 0.98 and 0.98·u_max
    assert!(
        any_near > 0,
        "a bound of 1 would count steps that this one does not"
    );
    let want: Vec<f64> = per.iter().map(|&(_, n, h)| h as f64 / n as f64).collect();
    let sat = dynamics::views::saturation(&run, 0.98).unwrap();
    assert_eq!(sat.episodes, per.iter().map(|p| p.0).collect::<Vec<_>>());
    assert_eq!(sat.per_episode, want);
    assert_eq!(sat.high, vec![u_max; 3]);
}

/// The evaluation rollout's first action: u_max·tanh(μ(x₀)), μ the first m outputs of the final
/// actor (a ReLU MLP written out here), at the plant's initial state.
#[test]
fn the_sac_rollout_acts_with_u_max_times_tanh_of_the_mean() {
    let t = tempfile::tempdir().unwrap();
    let run = run::Run::open(&sac_run(&t)).unwrap();
    let plant = run.manifest.plant.as_ref().unwrap();
    let a = run.analysis();
    let layers = &a.networks.actor.mlp.layers;
    let w = run.actor.row(run.actor.rows - 1);
    let x0 = plant.initial_state();
    let (mut h, mut at) = (x0.clone(), 0);
    for (l, pair) in layers.windows(2).enumerate() {
        let (i, o) = (pair[0], pair[1]);
        let b = at + o * i;
        h = (0..o)
            .map(|r| {
                let v = (0..i).map(|c| w[at + r * i + c] * h[c]).sum::<f64>() + w[b + r];
                if l + 2 < layers.len() {
                    v.max(0.0)
                } else {
                    v
                }
            })
            .collect();
        at = b + o;
    }
    let m = plant.action_dim();
    let want: Vec<f64> = h[..m]
        .iter()
        .map(|mu| plant.action_bound() * mu.tanh())
        .collect();
    let roll = eval::perf::rollout(plant, eval::perf::Policy::of(a), w, 1);
    for (g, w) in roll.actions[0].iter().zip(&want) {
        assert!((g - w).abs() < 1e-12, "{:?} vs {want:?}", roll.actions[0]);
    }
    assert!(want.iter().any(|v| v.abs() > 1e-3), "{want:?}");
}

/// The rollout's outcome (summary.json) from rollout.csv by the documented rule: failed when
/// a step failed (a failure ends the rollout, so only its last row can have: stepped again here
/// from that row's state and action), else stabilised when the last tenth of its normalised
/// costs all stay below 0.01, else not settled.
#[test]
fn the_sac_outcome_follows_from_its_rollout() {
    let t = tempfile::tempdir().unwrap();
    let dir = sac_run(&t);
    let run = run::Run::open(&dir).unwrap();
    let horizon = run.manifest.plant.as_ref().unwrap().max_steps();
    let roll = std::fs::read_to_string(dir.join("rollout.csv")).unwrap();
    let c: Vec<f64> = roll
        .lines()
        .skip(1)
        .filter_map(|l| l.rsplit(',').next().unwrap().parse().ok())
        .collect();
    let plant = run.manifest.plant.as_ref().unwrap();
    let (n, m) = (plant.state_dim(), plant.action_dim());
    let last: Vec<f64> = roll
        .lines()
        .nth(c.len())
        .unwrap()
        .split(',')
        .map(|f| f.parse().unwrap())
        .collect();
    let mut x = last[1..1 + n].to_vec();
    let failed = plant.step(&mut x, &last[1 + n..1 + n + m]).failed;
    let want = if failed || c.len() < horizon {
        "failed"
    } else if c[c.len() - c.len().div_ceil(10)..]
        .iter()
        .all(|&v| v < 0.01)
    {
        "stabilised"
    } else {
        "not-settled"
    };
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(
        s["outcome"],
        want,
        "{} costs over a horizon of {horizon}",
        c.len()
    );
    assert_eq!(s["rollout_steps"].as_u64().unwrap() as usize, c.len());
}

/// A SAC run's return surface scores its policy as training's evaluation does (the
/// squashed Gaussian's deterministic action), and its gradient scan (the soft actor loss,
/// differentiated) starts each row at that snapshot's own return.
#[test]
fn a_sac_runs_surface_and_gradient_scan() {
    let t = tempfile::tempdir().unwrap();
    let dir = sac_run(&t);
    let r = dir.to_str().unwrap();
    let (surf, scan) = (t.path().join("surf"), t.path().join("scan"));
    let args = ["--episodes", "1", "--grid", "5"];
    let mut a = vec!["surface", r, "--out", surf.to_str().unwrap()];
    a.extend(args);
    ok(&a);
    let mut a = vec![
        "surface",
        r,
        "--out",
        scan.to_str().unwrap(),
        "--scan",
        "gradient",
    ];
    a.extend(args);
    ok(&a);
    let json = |p: std::path::PathBuf| -> serde_json::Value {
        serde_json::from_slice(&std::fs::read(p).unwrap()).unwrap()
    };
    let (s, summary) = (
        json(surf.join("surface.json")),
        json(dir.join("summary.json")),
    );
    assert_eq!(s["j_tilde_h_at_reference"], summary["j_tilde_h"]);
    let d = run::decode(&scan.join("scan.safetensors")).unwrap();
    let (shape, v) = &d.tensors["mean_return"];
    let own = s["trajectory_return"].as_array().unwrap();
    assert_eq!(shape, &[own.len(), 5]);
    for (k, r) in own.iter().enumerate() {
        assert_eq!(v[k * 5], r.as_f64().unwrap(), "snapshot {k}");
    }
    let sj = json(scan.join("scan.json"));
    assert!(
        sj["probe"].as_str().unwrap().contains("draws"),
        "{}",
        sj["probe"]
    );
    let norms = sj["gradient_norm"].as_array().unwrap();
    assert!(norms.iter().all(|g| g.as_f64().unwrap() > 0.0), "{norms:?}");
}

/// A squashed-Gaussian actor's exact gain (through tanh of its mean) against central
/// differences of its deterministic action.
#[test]
fn a_sac_actors_exact_gain_matches_central_differences() {
    let t = tempfile::tempdir().unwrap();
    let dir = sac_run(&t);
    let r = run::Run::open(&dir).unwrap();
    let plant = r.manifest.plant.clone().unwrap();
    let a = r.analysis().clone();
    let w = r.actor.row(r.actor.rows - 1);
    let exact = eval::stability::of_actor(&r, &plant, w).unwrap();
    let act = |x: &[f64]| eval::perf::Policy::of(&a).act(w, x, &mut nn::Workspace::default());
    let fd = eval::stability::linearise(&plant, &act, None).unwrap();
    for (e, f) in exact.jacobian.iter().zip(&fd.jacobian) {
        assert!((e - f).abs() <= 1e-7, "{e} vs {f}");
    }
}
