//! Runs already on disk in the earlier format `rlscape-run/1` (tests/fixtures/runs-v1, written by
//! the last commit that wrote it) are analysed by today's binary to exactly what that code
//! computed: every loss grid bit for bit, every index and trajectory, every view.

use std::path::{Path, PathBuf};
use std::process::Command;

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/fixtures/runs-v1")
}

fn rlscape(args: &[&str]) {
    let o = Command::new(env!("CARGO_BIN_EXE_rlscape"))
        .args(args)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

fn json(p: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(p).unwrap()).unwrap()
}

/// Every key of `old` is in `new` with the same value (`new` may add keys).
fn contains(new: &serde_json::Value, old: &serde_json::Value, path: &str) {
    match (new, old) {
        (serde_json::Value::Object(n), serde_json::Value::Object(o)) => {
            for (k, v) in o {
                let n = n.get(k).unwrap_or_else(|| panic!("{path}.{k} is gone"));
                contains(n, v, &format!("{path}.{k}"));
            }
        }
        _ => assert_eq!(new, old, "{path}"),
    }
}

#[test]
fn format_1_runs_give_the_landscapes_the_format_1_code_computed() {
    let t = tempfile::tempdir().unwrap();
    let cases: &[(&str, &str, &[&str])] = &[
        ("adhdp-ch2", "critic", &[]),
        ("adhdp-ch2", "actor", &["--net", "actor"]),
        ("adhdp-ch2", "critic-filter", &["--directions", "filter"]),
        ("adhdp-ch4", "critic", &[]),
        ("adhdp-ch4", "actor", &["--net", "actor"]),
        ("adhdp-ch4", "critic-filter", &["--directions", "filter"]),
        (
            "adhdp-ch4",
            "critic-episode-3",
            &["--reference", "episode-3"],
        ),
        ("sac-ch3", "critic", &[]),
        ("sac-ch3", "actor", &["--net", "actor"]),
        ("sac-ch3", "critic-filter", &["--directions", "filter"]),
        ("sac-ch3", "critic-step-300", &["--reference", "step-300"]),
    ];
    for (run, what, extra) in cases {
        let out = t.path().join(format!("{run}-{what}"));
        let run_dir = fixtures().join(run);
        let mut a: Vec<&str> = vec![
            "landscape",
            run_dir.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--grid",
            "11",
        ];
        a.extend_from_slice(extra);
        rlscape(&a);
        let want = fixtures().join("expected").join(format!("{run}-{what}"));
        let (new, old) = (
            std::fs::read(out.join("landscape.safetensors")).unwrap(),
            std::fs::read(want.join("landscape.safetensors")).unwrap(),
        );
        assert!(new == old, "{run} {what}: landscape.safetensors differs");
        let lj = json(&out.join("landscape.json"));
        contains(
            &lj,
            &json(&want.join("landscape.json")),
            &format!("{run}-{what}"),
        );
    }
}

#[test]
fn format_1_runs_give_the_views_the_format_1_code_computed() {
    let t = tempfile::tempdir().unwrap();
    for (run, bound) in [("adhdp-ch2", 1.0), ("adhdp-ch4", 0.5), ("sac-ch3", 5.0)] {
        let out = t.path().join(run);
        let run_dir = fixtures().join(run);
        rlscape(&[
            "views",
            run_dir.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--window",
            "50",
        ]);
        let mut old = json(
            &fixtures()
                .join("expected")
                .join(format!("{run}-views/views.json")),
        );
        let new = json(&out.join("views.json"));
        // /1 gave the saturation bound as one number; /2 gives the action space's bounds
        let b = old["saturation"]
            .as_object_mut()
            .unwrap()
            .remove("bound")
            .unwrap();
        assert_eq!(b, serde_json::json!(bound), "{run}");
        let m = new["saturation"]["high"].as_array().unwrap().len();
        assert_eq!(new["saturation"]["high"], serde_json::json!(vec![bound; m]));
        assert_eq!(new["saturation"]["low"], serde_json::json!(vec![-bound; m]));
        // a trace row before any step (a SAC run's initial snapshot) had no TD window (null);
        // it now gets the mean |TD| of the first window after it, checked here from steps.csv
        let (nt, ot) = (&new["time_td_actor"], &mut old["time_td_actor"]);
        if ot["step"][0] == 0 && ot["mean_abs_td"][0].is_null() {
            let steps = std::fs::read_to_string(run_dir.join("steps.csv")).unwrap();
            let head: Vec<&str> = steps.lines().next().unwrap().split(',').collect();
            let (si, ti) = (
                head.iter().position(|h| *h == "step").unwrap(),
                head.iter().position(|h| *h == "td_error").unwrap(),
            );
            let first: Vec<f64> = steps
                .lines()
                .skip(1)
                .map(|l| l.split(',').collect::<Vec<_>>())
                .filter(|c| (1..=50).contains(&c[si].parse::<u64>().unwrap()))
                .map(|c| c[ti].parse::<f64>().unwrap().abs())
                .collect();
            let want = first.iter().sum::<f64>() / first.len() as f64;
            let got = nt["mean_abs_td"][0].as_f64().unwrap();
            assert!(
                (got - want).abs() <= 1e-12 * want.max(1.0),
                "{run}: {got} vs {want}"
            );
            ot["mean_abs_td"][0] = nt["mean_abs_td"][0].clone();
        }
        contains(&new, &old, run);
        // and the fresh rollout's J̃_H is the one `train` reported when it wrote the run
        let summary = json(&run_dir.join("summary.json"));
        assert_eq!(
            new["performance"]["j_tilde_h"], summary["j_tilde_h"],
            "{run}"
        );
        assert_eq!(new["performance"]["outcome"], summary["outcome"], "{run}");
    }
}
