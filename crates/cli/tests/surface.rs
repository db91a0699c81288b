//! `rlscape surface` (issue 14): a return surface on the actor landscape's plane, scored as the
//! training's own evaluation scores the policy, the same bits for any thread count, and bad
//! input refused before anything is written.

#[allow(dead_code)] // the Slurm helpers serve other test files
mod common;

use common::{ok, rlscape};

fn json(p: &std::path::Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(p).unwrap()).unwrap()
}

fn trained(dir: &std::path::Path) {
    let cfg = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../configs/ch2-adhdp-spacecraft.toml"
    );
    ok(&[
        "train",
        cfg,
        "--out",
        dir.to_str().unwrap(),
        "--set",
        "adhdp.episodes=4",
        "--set",
        "record.reference_episodes=[2]",
        "--no-figures",
    ]);
}

#[test]
fn a_surface_aligns_with_the_actor_landscape_and_scores_as_training_evaluates() {
    let t = tempfile::tempdir().unwrap();
    let run = t.path().join("run");
    trained(&run);
    let r = run.to_str().unwrap();
    let (s1, land) = (t.path().join("s1"), t.path().join("land"));
    // one episode from the plant's own initial state over its episode length: the evaluation
    // rollout that train's summary reports
    ok(&[
        "surface",
        r,
        "--out",
        s1.to_str().unwrap(),
        "--grid",
        "5",
        "--episodes",
        "1",
    ]);
    ok(&[
        "landscape",
        r,
        "--net",
        "actor",
        "--grid",
        "5",
        "--out",
        land.to_str().unwrap(),
    ]);
    let (s, l, summary) = (
        json(&s1.join("surface.json")),
        json(&land.join("landscape.json")),
        json(&run.join("summary.json")),
    );
    assert_eq!(s["alpha"], l["alpha"]);
    assert_eq!(s["beta"], l["beta"]);
    assert_eq!(s["trajectory"], l["trajectory"]);
    assert_eq!(s["j_tilde_h_at_reference"], summary["j_tilde_h"]);
    let last = s["trajectory_j_tilde_h"]
        .as_array()
        .unwrap()
        .last()
        .unwrap()
        .clone();
    assert_eq!(last, summary["j_tilde_h"]);
    for f in [
        "surface.safetensors",
        "return.png",
        "j_tilde_h.svg",
        "failure_rate.png",
    ] {
        assert!(s1.join(f).is_file(), "{f}");
    }
    // the plane of the actor loss's two leading Hessian eigenvectors is shared the same way
    let (sh, lh) = (t.path().join("sh"), t.path().join("lh"));
    for (cmd, out) in [("surface", &sh), ("landscape", &lh)] {
        let mut args = vec![cmd, r, "--out", out.to_str().unwrap(), "--grid", "5"];
        args.extend(["--directions", "hessian"]);
        if cmd == "surface" {
            args.extend(["--episodes", "1"]);
        } else {
            args.extend(["--net", "actor"]);
        }
        ok(&args);
    }
    let (s, l) = (
        json(&sh.join("surface.json")),
        json(&lh.join("landscape.json")),
    );
    assert_eq!(l["directions"], "hessian");
    assert_eq!(l["hessian_eigenvalues"].as_array().unwrap().len(), 2);
    assert_eq!(s["alpha"], l["alpha"]);
    assert_eq!(s["trajectory"], l["trajectory"]);

    // K seeded episodes: the first from the initial state, the rest moved within ±spread;
    // one thread or two, the same bits
    let surf = |threads: &str, out: &std::path::Path| {
        ok(&[
            "--threads",
            threads,
            "surface",
            r,
            "--out",
            out.to_str().unwrap(),
            "--grid",
            "5",
            "--episodes",
            "3",
            "--horizon",
            "200",
        ]);
        std::fs::read(out.join("surface.safetensors")).unwrap()
    };
    let (a, b) = (t.path().join("a"), t.path().join("b"));
    assert_eq!(surf("1", &a), surf("2", &b));
    let j = json(&a.join("surface.json"));
    let starts = j["starts"].as_array().unwrap();
    let x0 = json(&run.join("run.json"))["plant"]["initial_state"].clone();
    assert_eq!(starts.len(), 3);
    assert_eq!(starts[0], x0);
    for s in &starts[1..] {
        let moved = s.as_array().unwrap().iter().zip(x0.as_array().unwrap());
        assert!(moved.clone().any(|(a, b)| a != b));
        assert!(moved
            .into_iter()
            .all(|(a, b)| (a.as_f64().unwrap() - b.as_f64().unwrap()).abs() <= 0.05));
    }
}

#[test]
fn bad_requests_are_refused_and_nothing_is_written() {
    let t = tempfile::tempdir().unwrap();
    let run = t.path().join("run");
    trained(&run);
    let out = t.path().join("out");
    let (r, o) = (run.to_str().unwrap(), out.to_str().unwrap());
    for (args, says) in [
        (vec!["--episodes", "0"], "--episodes 0"),
        (vec!["--grid", "2"], "--grid 2"),
        (vec!["--horizon", "0"], "--horizon 0"),
        (vec!["--spread=-1"], "--spread -1"),
    ] {
        let mut a = vec!["surface", r, "--out", o];
        a.extend(args);
        let p = rlscape(&a);
        let err = String::from_utf8_lossy(&p.stderr);
        assert_eq!(p.status.code(), Some(2), "{a:?}: {err}");
        assert!(
            err.contains(says) && err.trim().lines().count() == 1,
            "{err}"
        );
        assert!(!out.exists(), "{a:?} wrote {out:?}");
    }
    // a run whose analysis names no actor
    let m = run.join("run.json");
    let good = std::fs::read(&m).unwrap();
    let mut j = json(&m);
    j["analysis"]["snapshots"]
        .as_object_mut()
        .unwrap()
        .remove("actor");
    std::fs::write(&m, serde_json::to_vec(&j).unwrap()).unwrap();
    let p = rlscape(&["surface", r, "--out", o]);
    let err = String::from_utf8_lossy(&p.stderr);
    assert!(!p.status.success() && err.contains("role actor"), "{err}");
    assert!(!out.exists());
    std::fs::write(&m, good).unwrap();
    // a run recorded from an environment rlscape cannot step
    let mut j = json(&m);
    j["plant"] = serde_json::Value::Null;
    j["environment"] = "gymnasium:Pendulum-v1".into();
    std::fs::write(&m, serde_json::to_vec(&j).unwrap()).unwrap();
    let p = rlscape(&["surface", r, "--out", o]);
    let err = String::from_utf8_lossy(&p.stderr);
    assert_eq!(p.status.code(), Some(2), "{err}");
    assert!(
        err.contains("needs a plant that rlscape can step") && err.contains("Pendulum"),
        "{err}"
    );
    assert!(!out.exists());
}

#[test]
fn a_gradient_scan_starts_at_each_snapshots_own_return_and_keeps_its_bits() {
    let t = tempfile::tempdir().unwrap();
    let run = t.path().join("run");
    trained(&run);
    let r = run.to_str().unwrap();
    let (surf, s1, s2) = (
        t.path().join("surf"),
        t.path().join("s1"),
        t.path().join("s2"),
    );
    let common = ["--episodes", "2", "--horizon", "120", "--grid", "5"];
    let go = |threads: &str, out: &std::path::Path, scan: bool| {
        let mut a = vec![
            "--threads",
            threads,
            "surface",
            r,
            "--out",
            out.to_str().unwrap(),
        ];
        a.extend(common);
        if scan {
            a.extend(["--scan", "gradient", "--max-step", "0.5"]);
        }
        ok(&a);
    };
    go("2", &surf, false);
    go("1", &s1, true);
    go("2", &s2, true);
    let read = |d: &std::path::Path| std::fs::read(d.join("scan.safetensors")).unwrap();
    assert_eq!(read(&s1), read(&s2), "one thread and two");
    let (scan, plane) = (
        json(&s1.join("scan.json")),
        json(&surf.join("surface.json")),
    );
    let snaps = scan["snapshots"].as_array().unwrap().len();
    assert_eq!(snaps, plane["trajectory_return"].as_array().unwrap().len());
    assert_eq!(
        scan["steps"],
        serde_json::json!([0.0, 0.125, 0.25, 0.375, 0.5])
    );
    // step 0 is the snapshot itself: its return is the one the plane's surface gives it
    let d = run::decode(&s1.join("scan.safetensors")).unwrap();
    let (shape, v) = &d.tensors["mean_return"];
    assert_eq!(shape, &[snaps, 5]);
    for k in 0..snaps {
        assert_eq!(
            v[k * 5],
            plane["trajectory_return"][k].as_f64().unwrap(),
            "snapshot {k}"
        );
    }
    assert!(s1.join("scan.png").is_file());
}
