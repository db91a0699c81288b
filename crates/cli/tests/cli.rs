//! The `rlscape` binary as a user runs it: bad input, determinism across thread counts, killed
//! runs, and the chapter-2 pieces end to end on short runs.

#[allow(dead_code)] // the Slurm helpers serve other test files
mod common;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_rlscape"))
}

fn configs() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs")
}

fn rlscape(args: &[&str]) -> Output {
    bin().args(args).output().expect("rlscape runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

/// `rlscape landscape RUN --out OUT --grid N [extra]`, which must succeed; its landscape.json.
fn landscape(run: &Path, out: &Path, grid: &str, extra: &[&str]) -> serde_json::Value {
    let mut args = vec![
        "landscape",
        run.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--grid",
        grid,
    ];
    args.extend_from_slice(extra);
    let o = rlscape(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    json(&out.join("landscape.json"))
}

/// Bad input: exit 2, one line naming the field, nothing written.
fn assert_rejected(args: &[&str], out: &Path, names: &str) {
    let o = rlscape(args);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
    assert!(err.contains(names), "`{names}` not named in: {err}");
    assert!(!out.exists(), "{} was written", out.display());
}

#[test]
fn bad_config_input_is_one_line_exit_2_and_writes_nothing() {
    let t = tempfile::tempdir().unwrap();
    let out = t.path().join("run");
    let o = out.to_str().unwrap();
    let cp = configs().join("ch2-adhdp-cartpole.toml");
    let sc = configs().join("ch2-adhdp-spacecraft.toml");
    let (cp, sc) = (cp.to_str().unwrap(), sc.to_str().unwrap());
    // an unknown / mistyped key
    assert_rejected(
        &["train", cp, "--out", o, "--set", "adhdp.criic_lr=0.1"],
        &out,
        "criic_lr",
    );
    assert_rejected(
        &["train", cp, "--out", o, "--set", "plant.dtt=0.1"],
        &out,
        "plant.dtt",
    );
    assert_rejected(
        &["train", cp, "--out", o, "--set", "adhdpp.episodes=3"],
        &out,
        "adhdpp",
    );
    let bad = t.path().join("bad.toml");
    std::fs::write(
        &bad,
        std::fs::read_to_string(cp)
            .unwrap()
            .replace("gamma = 0.95", "gama = 0.95"),
    )
    .unwrap();
    assert_rejected(&["train", bad.to_str().unwrap(), "--out", o], &out, "gama");
    // a wrongly typed value
    assert_rejected(
        &["train", cp, "--out", o, "--set", "adhdp.episodes=\"many\""],
        &out,
        "adhdp",
    );
    // negative or zero dt
    assert_rejected(
        &["train", cp, "--out", o, "--set", "plant.dt=-0.01"],
        &out,
        "plant.dt",
    );
    assert_rejected(
        &["train", cp, "--out", o, "--set", "plant.dt=0"],
        &out,
        "plant.dt",
    );
    // a non-positive-definite inertia
    assert_rejected(
        &[
            "train",
            sc,
            "--out",
            o,
            "--set",
            "plant.inertia=[[1.0,0.0,0.0],[0.0,-0.5,0.0],[0.0,0.0,1.0]]",
        ],
        &out,
        "plant.inertia",
    );
    // NaN anywhere in a config
    assert_rejected(
        &["train", cp, "--out", o, "--set", "adhdp.gamma=nan"],
        &out,
        "adhdp.gamma",
    );
    assert_rejected(
        &["train", sc, "--out", o, "--set", "plant.u_max=nan"],
        &out,
        "plant.u_max",
    );
    // a missing config file
    assert_rejected(
        &["train", "/nonexistent.toml", "--out", o],
        &out,
        "nonexistent.toml",
    );
}

fn train(dir: &Path, extra: &[&str]) {
    let cp = configs().join("ch2-adhdp-cartpole.toml");
    let mut args = vec![
        "train",
        cp.to_str().unwrap(),
        "--out",
        dir.to_str().unwrap(),
        "--seed",
        "2",
        "--set",
        "adhdp.episodes=12",
        "--set",
        "record.reference_episodes=[5]",
    ];
    args.extend_from_slice(extra);
    let o = rlscape(&args);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn bad_run_input_for_landscape_is_one_line_exit_2_and_writes_nothing() {
    let t = tempfile::tempdir().unwrap();
    let run = t.path().join("run");
    train(&run, &["--no-figures"]);
    let out = t.path().join("land");
    let (r, o) = (run.to_str().unwrap(), out.to_str().unwrap());
    assert_rejected(
        &["landscape", "/nonexistent-run", "--out", o],
        &out,
        "run.json",
    );
    assert_rejected(
        &["landscape", r, "--out", o, "--reference", "episode-500"],
        &out,
        "episode-500",
    );
    assert_rejected(
        &["landscape", r, "--out", o, "--reference", "middle"],
        &out,
        "--reference",
    );
    let snap = run.join("snapshots.safetensors");
    let bytes = std::fs::read(&snap).unwrap();
    std::fs::write(&snap, &bytes[..bytes.len() - 100]).unwrap();
    assert_rejected(&["landscape", r, "--out", o], &out, "snapshots.safetensors");
    std::fs::write(&snap, &bytes).unwrap();
    std::fs::remove_file(run.join("reference/final.safetensors")).unwrap();
    assert_rejected(&["landscape", r, "--out", o], &out, "final.safetensors");
}

fn files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out = vec![];
    for sub in ["", "reference"] {
        let d = dir.join(sub);
        let mut names: Vec<_> = std::fs::read_dir(&d)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.is_file())
            .collect();
        names.sort();
        for p in names {
            let name = p.strip_prefix(dir).unwrap().display().to_string();
            // the manifest's timestamps and pid differ by design; summary.json holds wall time
            if name == "run.json" || name == "summary.json" {
                continue;
            }
            out.push((name, std::fs::read(&p).unwrap()));
        }
    }
    out
}

#[test]
fn same_seed_gives_identical_bytes_with_one_and_two_threads() {
    let t = tempfile::tempdir().unwrap();
    let (a, b) = (t.path().join("a"), t.path().join("b"));
    train(&a, &["--threads", "1", "--no-figures"]);
    train(&b, &["--threads", "2", "--no-figures"]);
    let (fa, fb) = (files(&a), files(&b));
    assert!(
        fa.len() >= 6,
        "{:?}",
        fa.iter().map(|f| &f.0).collect::<Vec<_>>()
    );
    for ((na, da), (nb, db)) in fa.iter().zip(&fb) {
        assert_eq!(na, nb);
        assert!(da == db, "{na} differs between 1 and 2 threads");
    }
    let ma: serde_json::Value = json(&a.join("run.json"));
    let mb: serde_json::Value = json(&b.join("run.json"));
    for k in [
        "config",
        "plant",
        "analysis",
        "seed",
        "status",
        "snapshots",
        "steps_logged",
    ] {
        assert_eq!(ma[k], mb[k], "run.json {k}");
    }
    for (threads, run, out) in [("1", &a, "la"), ("2", &b, "lb")] {
        for dirs in ["pca", "filter", "hessian"] {
            let dir = t.path().join(format!("{out}-{dirs}"));
            landscape(
                run,
                &dir,
                "21",
                &["--directions", dirs, "--threads", threads],
            );
        }
    }
    for dirs in ["pca", "filter", "hessian"] {
        for f in ["landscape.safetensors", "landscape.json"] {
            let x = std::fs::read(t.path().join(format!("la-{dirs}")).join(f)).unwrap();
            let y = std::fs::read(t.path().join(format!("lb-{dirs}")).join(f)).unwrap();
            assert!(x == y, "{dirs}/{f} differs between 1 and 2 threads");
        }
    }
}

#[test]
fn train_then_landscape_writes_the_documented_files() {
    let t = tempfile::tempdir().unwrap();
    let run = t.path().join("run");
    train(&run, &[]);
    for f in [
        "run.json",
        "snapshots.safetensors",
        "steps.zst",
        "episodes.csv",
        "rollout.csv",
        "summary.json",
        "reference/final.safetensors",
    ] {
        assert!(run.join(f).is_file(), "{f}");
    }
    for f in [
        "training",
        "steps_per_episode",
        "final_episode",
        "rollout",
        "weight_norms",
    ] {
        assert!(
            run.join("figures").join(format!("{f}.png")).is_file(),
            "{f}.png"
        );
        assert!(
            run.join("figures").join(format!("{f}.svg")).is_file(),
            "{f}.svg"
        );
    }
    let roll = std::fs::read_to_string(run.join("rollout.csv")).unwrap();
    assert!(
        roll.starts_with("t,psi,dpsi,h,dh,u1,cost,normalised_cost\n"),
        "{}",
        &roll[..60]
    );
    let s: serde_json::Value = json(&run.join("summary.json"));
    for k in [
        "outcome",
        "j_tilde_h",
        "steps",
        "wall_seconds",
        "env_steps_per_second",
    ] {
        assert!(!s[k].is_null(), "summary.json {k}");
    }
    // J̃_H (eq. 2.14–2.16) again from what rollout.csv holds: Σ γᵗ c_t / Σ γᵗ over the horizon,
    // c the normalised cost, 1 from a failure on
    let m = json(&run.join("run.json"));
    let (gamma, horizon) = (
        m["analysis"]["gamma"].as_f64().unwrap(),
        m["plant"]["max_steps"].as_u64().unwrap() as usize,
    );
    let mut c: Vec<f64> = roll
        .lines()
        .skip(1)
        .filter_map(|l| l.rsplit(',').next().unwrap().parse().ok())
        .collect();
    if s["outcome"] == "failed" {
        *c.last_mut().unwrap() = 1.0;
    }
    let (mut num, mut den, mut g) = (0.0, 0.0, 1.0);
    for t in 0..horizon {
        num += g * c.get(t).copied().unwrap_or(1.0);
        den += g;
        g *= gamma;
    }
    let j = s["j_tilde_h"].as_f64().unwrap();
    assert!(
        (j - num / den).abs() <= 1e-12,
        "{j} vs {} from rollout.csv",
        num / den
    );

    let out = t.path().join("land");
    let l = landscape(&run, &out, "15", &[]);
    for f in [
        "landscape.json",
        "landscape.safetensors",
        "surface.png",
        "surface.svg",
        "contour.png",
        "contour.svg",
    ] {
        assert!(out.join(f).is_file(), "{f}");
    }
    for k in [
        "net",
        "directions",
        "explained_variance",
        "reference",
        "alpha",
        "beta",
        "trajectory",
        "indices",
        "indices_grid_relative",
        "nonfinite_fraction",
        "trajectory_residual",
        "trajectory_loss",
        "plane_loss_at_trajectory",
    ] {
        assert!(!l[k].is_null(), "landscape.json {k}");
    }
    for k in [
        "sharpness",
        "epsilon",
        "basin_area_total",
        "basin_area_component",
        "basin_closed",
        "reference_is_local_min",
        "rho",
        "log_kappa",
        "hessian_eigenvalues",
        "fit_radius",
    ] {
        assert!(l["indices"].get(k).is_some(), "indices.{k}");
    }
    assert_eq!(l["alpha"].as_array().unwrap().len(), 15);
    // 13 snapshots: the initialisation and 12 episode ends
    assert_eq!(l["trajectory"].as_array().unwrap().len(), 13);
}

#[test]
fn pd_baseline_simulation_meets_the_spec() {
    let t = tempfile::tempdir().unwrap();
    let out = t.path().join("pd");
    let o = rlscape(&[
        "simulate",
        "--preset",
        "pd-baseline",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let csv = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    assert!(csv.starts_with("t,phi,theta,psi,w1,w2,w3,u1,u2,u3\n"));
    let s: serde_json::Value = json(&out.join("summary.json"));
    assert_eq!(s["meets_spec"], true, "{s}");
    // the spec checked from the trajectory itself: settled by 100 s (the 2 % band of the
    // largest state excursion around the final state, entered for good) with |u| < 1 N·m
    let rows: Vec<Vec<f64>> = csv
        .lines()
        .skip(1)
        .map(|l| {
            l.split(',')
                .map(|f| f.parse().unwrap_or(f64::NAN))
                .collect()
        })
        .collect();
    let settled = common::settled_from(&rows);
    assert!(settled <= 100.0, "settles at {settled} s");
    let max_u = rows
        .iter()
        .flat_map(|r| r[7..].iter().filter(|v| v.is_finite()))
        .fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(max_u < 1.0, "max |u| {max_u}");
    assert_eq!(s["settled_at"].as_f64().unwrap(), settled);
    assert!(out.join("pd_baseline.png").is_file() && out.join("pd_baseline.svg").is_file());
    let o = rlscape(&[
        "simulate",
        "--preset",
        "nope",
        "--out",
        t.path().join("x").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn chapter_4_variant_trains_and_all_four_views_are_written() {
    let t = tempfile::tempdir().unwrap();
    let run = t.path().join("run");
    let cfg = configs().join("ch4-adhdp-stabilizers-tps.toml");
    let o = rlscape(&[
        "train",
        cfg.to_str().unwrap(),
        "--out",
        run.to_str().unwrap(),
        "--no-figures",
        "--set",
        "adhdp.episodes=4",
        // the preset freezes the actor for 10 000 steps, longer than these four episodes: let
        // it move, so its snapshots span a plane (rounding noise of identical f64 rows did)
        "--set",
        "adhdp.actor_freeze_steps=100",
        "--set",
        "record.reference_episodes=[2]",
        "--set",
        "record.trace_every=20",
        "--set",
        "record.state_every=5",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(run.join("trace.safetensors").is_file());
    let actor = landscape(&run, &t.path().join("actor"), "11", &["--net", "actor"]);
    assert_eq!(actor["net"], "actor");
    assert_eq!(actor["probe"], "trace");
    let critic = landscape(&run, &t.path().join("critic"), "11", &[]);
    assert_eq!(critic["net"], "critic");
    let out = t.path().join("views");
    let o = rlscape(&[
        "views",
        run.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--window",
        "50",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v = json(&out.join("views.json"));
    for k in [
        "td",
        "td_std",
        "td_by_episode",
        "saturation",
        "time_td_actor",
        "state_td",
    ] {
        assert!(!v[k].is_null(), "views.json {k}");
    }
    assert_eq!(v["td_by_episode"].as_array().unwrap().len(), 4);
    // the last episode's saturation counted by hand from the step log against the plant's bound
    let u_max = json(&run.join("run.json"))["plant"]["u_max"]
        .as_f64()
        .unwrap();
    let (_, rows) = common::step_rows(&run);
    let last_ep = rows.last().unwrap()[1];
    let last: Vec<&Vec<f64>> = rows.iter().filter(|r| r[1] == last_ep).collect();
    let hit = last
        .iter()
        .filter(|r| r[6..].iter().any(|u| u.abs() >= 0.98 * u_max))
        .count();
    let sat = v["saturation"]["final_episode"].as_f64().unwrap();
    assert_eq!(sat, hit as f64 / last.len() as f64);
    for f in [
        "time_td_actor",
        "state_td",
        "state_td_3d",
        "td_by_episode",
        "saturation",
    ] {
        assert!(
            out.join(format!("{f}.png")).is_file() && out.join(format!("{f}.svg")).is_file(),
            "{f}"
        );
    }
}

#[test]
fn bad_sac_config_is_one_line_exit_2_and_writes_nothing() {
    let t = tempfile::tempdir().unwrap();
    let out = t.path().join("run");
    let o = out.to_str().unwrap();
    let sac = configs().join("ch3-sac-spacecraft.toml");
    let sac = sac.to_str().unwrap();
    for (set, names) in [
        ("sac.lr=-1", "sac.lr"),
        ("sac.tau=0", "sac.tau"),
        ("sac.batch_size=0", "sac.batch_size"),
        ("sac.reference_steps=[300000]", "sac.reference_steps"),
        ("sac.dtype=\"f16\"", "sac"),
        ("sac.gama=0.9", "gama"),
        ("adhdp.episodes=3", "[adhdp]"),
        ("plant.preset=\"cartpole-discrete\"", "plant.preset"),
    ] {
        assert_rejected(&["train", sac, "--out", o, "--set", set], &out, names);
    }
    assert_rejected(
        &["reproduce", "chapter2", "--quick", "--out", o],
        &out,
        "--quick",
    );
    assert_rejected(
        &["reproduce", "chapter4", "--analyse-only", "--out", o],
        &out,
        "--analyse-only",
    );
    assert_rejected(
        &["reproduce", "chapter3", "--seeds", "0", "--out", o],
        &out,
        "--seeds",
    );
    assert_rejected(
        &[
            "reproduce",
            "chapter2",
            "--slurm",
            "--tasks",
            "41",
            "--out",
            o,
        ],
        &out,
        "--tasks",
    );
}

/// A short SAC run end to end: the SAC snapshot tensors, step-N reference batches, a temporal
/// landscape on the global plane at that step, the training figures, and the views.
#[test]
fn sac_run_trains_and_its_temporal_landscape_and_views_are_written() {
    let t = tempfile::tempdir().unwrap();
    let run = t.path().join("run");
    let cfg = configs().join("ch3-sac-spacecraft.toml");
    let o = rlscape(&[
        "train",
        cfg.to_str().unwrap(),
        "--out",
        run.to_str().unwrap(),
        "--set",
        "sac.total_steps=400",
        "--set",
        "sac.hidden=32",
        "--set",
        "sac.batch_size=32",
        "--set",
        "sac.snapshot_every=100",
        "--set",
        "sac.reference_steps=[200]",
        "--set",
        "record.state_every=10",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let m = json(&run.join("run.json"));
    assert_eq!(m["algorithm"], "sac");
    assert_eq!(m["references"], serde_json::json!(["step-200", "final"]));
    assert!(m["config"].get("adhdp").is_none(), "only the sac section");
    for f in ["training", "episode_return", "weight_norms", "rollout"] {
        assert!(
            run.join("figures").join(format!("{f}.png")).is_file(),
            "{f}"
        );
    }
    let fin = landscape(&run, &t.path().join("final"), "11", &[]);
    let mid = landscape(
        &run,
        &t.path().join("mid"),
        "11",
        &["--reference", "step-200"],
    );
    // both on the one global PCA plane of the run, centred at snapshots 4 (step 400) and 2
    assert_eq!(fin["explained_variance"], mid["explained_variance"]);
    assert_eq!(fin["reference_snapshot"], 4);
    assert_eq!(mid["reference_snapshot"], 2);
    assert_eq!(mid["trajectory"][2], serde_json::json!([0.0, 0.0]));
    let actor = landscape(&run, &t.path().join("actor"), "11", &["--net", "actor"]);
    assert_eq!(actor["net"], "actor");
    assert!(actor["probe"]
        .as_str()
        .unwrap()
        .starts_with("reference:final"));
    let out = t.path().join("views");
    let o = rlscape(&[
        "views",
        run.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--window",
        "50",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v = json(&out.join("views.json"));
    for k in ["state_td", "td_by_episode", "time_td_actor", "saturation"] {
        assert!(!v[k].is_null(), "views.json {k}");
    }
    // the SAC actor saturates at the plant's bound (u = 5·a), not at its unit output
    let sat = v["saturation"]["final_episode"].as_f64().unwrap();
    assert!(sat < 0.5, "saturation {sat}");
}

/// A run with no plant rlscape can step (as an SB3 callback on a Gymnasium environment writes
/// one): landscapes and views work, and what needs a fresh rollout is skipped in one line.
#[test]
fn a_run_without_a_plant_is_analysed_and_says_what_it_skips() {
    let t = tempfile::tempdir().unwrap();
    let src = t.path().join("src");
    let cp = configs().join("ch4-adhdp-basic.toml");
    let o = rlscape(&[
        "train",
        cp.to_str().unwrap(),
        "--out",
        src.to_str().unwrap(),
        "--set",
        "adhdp.episodes=4",
        "--set",
        "plant.max_steps=100",
        "--set",
        "adhdp.critic_hidden=[8]",
        "--set",
        "adhdp.actor_hidden=[8]",
        "--set",
        "record.state_every=10",
        "--set",
        "record.reference_episodes=[]",
        "--no-figures",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    // the same run with its plant taken away
    let run = t.path().join("run");
    std::fs::create_dir_all(run.join("reference")).unwrap();
    for f in [
        "snapshots.safetensors",
        "steps.zst",
        "episodes.csv",
        "trace.safetensors",
        "reference/final.safetensors",
    ] {
        std::fs::copy(src.join(f), run.join(f)).unwrap();
    }
    let mut m = json(&src.join("run.json"));
    m["plant"] = serde_json::Value::Null;
    m["environment"] = serde_json::json!("gymnasium:Pendulum-v1");
    std::fs::write(run.join("run.json"), m.to_string()).unwrap();

    let with = landscape(&src, &t.path().join("l1"), "9", &["--net", "actor"]);
    let without = landscape(&run, &t.path().join("l2"), "9", &["--net", "actor"]);
    assert_eq!(with["indices"], without["indices"]);
    let view = |r: &Path, out: &str| {
        let out = t.path().join(out);
        let o = rlscape(&[
            "views",
            r.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--window",
            "20",
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        (stderr(&o), json(&out.join("views.json")))
    };
    let (err, v) = view(&run, "v2");
    let line = "J̃_H skipped: the run has no plant rlscape can step (gymnasium:Pendulum-v1)";
    assert_eq!(err.trim_end(), format!("note: {line}"));
    assert_eq!(v["skipped"], serde_json::json!([line]));
    assert!(v["performance"].is_null());
    let (err, w) = view(&src, "v1");
    assert!(err.is_empty(), "{err}");
    // with the plant: the fresh rollout gives what `train` reported
    let s = json(&src.join("summary.json"));
    assert_eq!(w["performance"]["j_tilde_h"], s["j_tilde_h"]);
    for k in [
        "td",
        "td_by_episode",
        "saturation",
        "state_td",
        "time_td_actor",
    ] {
        assert_eq!(v[k], w[k], "views.json {k}");
    }
}
