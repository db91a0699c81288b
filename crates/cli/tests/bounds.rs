//! Every size a user gives has a bound from memory or the work budget (issue 30), checked
//! before any work: with the budget made small (RLSCAPE_WORK_BUDGET, RLSCAPE_MEMORY_BUDGET),
//! a size past it is refused in one line, exit 2, naming the field and the largest value that
//! fits, with nothing written; that largest value then runs, and the one after it is refused.
//! (No timing is asserted: a request that slipped past its bound would run for hours here, and
//! the suite would not finish.)

#[allow(dead_code)] // the Slurm helpers serve other test files
mod common;

use common::{ok, rlscape_env};
use std::path::Path;

fn config(name: &str) -> String {
    format!("{}/../../configs/{name}", env!("CARGO_MANIFEST_DIR"))
}

/// A physical inertia for the chapter-2 spacecraft (its own is no rigid body's).
const BODY: &str = "plant.inertia=[[1.0, 0.1, 0.1], [0.1, 0.8, 0.1], [0.1, 0.1, 0.9]]";

fn train(dir: &Path, cfg: &str, sets: &[&str]) {
    let c = config(cfg);
    let mut a = vec!["train", &c, "--out", dir.to_str().unwrap(), "--no-figures"];
    for s in sets {
        a.extend(["--set", s]);
    }
    ok(&a);
}

/// `args` with its `i`-th argument replaced by the placeholder `{}`.
fn placed<'a>(args: &[&'a str], i: usize) -> Vec<&'a str> {
    let mut a = args.to_vec();
    a[i] = "{}";
    a
}

/// `args` with `{}` replaced by `v`.
fn with(args: &[&str], v: u64) -> Vec<String> {
    args.iter()
        .map(|a| a.replace("{}", &v.to_string()))
        .collect()
}

/// The bound on `field`: `args` (with `{}` for its value, output into `out`) refused at
/// `start`, naming the largest value K; K runs, K + 1 is refused. Returns K.
fn bound(args: &[&str], field: &str, start: u64, env: &[(&str, &str)], out: &Path) -> u64 {
    let refused = |v: u64| -> String {
        let a = with(args, v);
        let a: Vec<&str> = a.iter().map(String::as_str).collect();
        let p = rlscape_env(&a, env);
        let err = String::from_utf8_lossy(&p.stderr).trim().to_string();
        assert_eq!(p.status.code(), Some(2), "{a:?}: {err}");
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(!out.exists(), "{a:?} left {}", out.display());
        err
    };
    let err = refused(start);
    let tail = format!("use at most {field} ");
    let at = err.find(&tail).unwrap_or_else(|| panic!("{err}")) + tail.len();
    let k: u64 = err[at..]
        .chars()
        .take_while(char::is_ascii_digit)
        .collect::<String>()
        .parse()
        .unwrap_or_else(|_| panic!("{err}"));
    assert!(k >= 1 && k < start, "{err}");
    let _ = refused(k + 1);
    let a = with(args, k);
    let a: Vec<&str> = a.iter().map(String::as_str).collect();
    let p = rlscape_env(&a, env);
    assert!(
        p.status.success(),
        "{a:?} (the largest accepted): {}",
        String::from_utf8_lossy(&p.stderr)
    );
    std::fs::remove_dir_all(out).unwrap();
    k
}

#[test]
fn every_size_is_bounded_and_its_largest_value_runs() {
    let t = tempfile::tempdir().unwrap();
    let cp = t.path().join("cp");
    train(
        &cp,
        "ch2-adhdp-cartpole.toml",
        &["adhdp.episodes=2", "record.reference_episodes=[]"],
    );
    let sc = t.path().join("sc");
    train(
        &sc,
        "ch2-adhdp-spacecraft.toml",
        &["adhdp.episodes=2", "record.reference_episodes=[]", BODY],
    );
    let out = t.path().join("out");
    let o = out.to_str().unwrap();
    let (cp, sc) = (cp.to_str().unwrap(), sc.to_str().unwrap());
    let work = |b: &'static str| [("RLSCAPE_WORK_BUDGET", b)];
    // a landscape's grid, by memory (32 bytes a point) and by work
    let k = bound(
        &[
            "landscape",
            cp,
            "--out",
            o,
            "--directions",
            "random",
            "--grid",
            "{}",
        ],
        "--grid",
        100_000,
        &[("RLSCAPE_MEMORY_BUDGET", "12800")],
        &out,
    );
    assert_eq!(k, 20, "√(12800 / 32)");
    bound(
        &[
            "landscape",
            cp,
            "--out",
            o,
            "--directions",
            "random",
            "--grid",
            "{}",
        ],
        "--grid",
        5_000,
        &work("1e6"),
        &out,
    );
    // the report's grid: every landscape of the page at once
    bound(
        &["report", cp, "--out", o, "--grid", "{}"],
        "--grid",
        100_000,
        &[("RLSCAPE_MEMORY_BUDGET", "300000")],
        &out,
    );
    // a return surface's horizon, episodes and grid
    let surface = [
        "surface",
        sc,
        "--out",
        o,
        "--grid",
        "3",
        "--episodes",
        "1",
        "--horizon",
        "50",
    ];
    let at = |i: usize| placed(&surface, i);
    bound(&at(9), "--horizon", 1_000_000, &work("1e6"), &out);
    bound(&at(7), "--episodes", 1_000_000, &work("1e6"), &out);
    bound(&at(5), "--grid", 1 << 20, &work("1e6"), &out);
    // robustness: plants and horizon
    let rb = [
        "robustness",
        sc,
        "--out",
        o,
        "--sizes",
        "0,10",
        "--plants",
        "2",
        "--horizon",
        "50",
    ];
    let at = |i: usize| placed(&rb, i);
    bound(&at(7), "--plants", 1_000_000, &work("1e6"), &out);
    bound(&at(9), "--horizon", 1_000_000, &work("1e6"), &out);
    // Hutchinson's samples
    bound(
        &["hessian", cp, "--out", o, "--trace-samples", "{}"],
        "--trace-samples",
        1 << 40,
        &work("1e7"),
        &out,
    );
    // SLQ's start vectors, with the trace's samples beside them
    bound(
        &["hessian", cp, "--out", o, "--density-vectors", "{}"],
        "--density-vectors",
        1 << 40,
        &work("1e7"),
        &out,
    );
    // a config's episode (its evaluation rollout), through train
    bound(
        &[
            "train",
            &config("ch2-adhdp-spacecraft.toml"),
            "--out",
            o,
            "--no-figures",
            "--set",
            "adhdp.episodes=1",
            "--set",
            "record.reference_episodes=[]",
            "--set",
            "plant.max_steps={}",
        ],
        "plant.max_steps",
        10_000_000,
        &work("1e6"),
        &out,
    );
}

#[test]
fn a_network_that_cannot_fit_is_refused_naming_its_width_and_the_widest_that_fits() {
    let t = tempfile::tempdir().unwrap();
    let out = t.path().join("run");
    let o = out.to_str().unwrap();
    let cfg = config("ch2-adhdp-cartpole.toml");
    let base = [
        "train",
        &cfg,
        "--out",
        o,
        "--no-figures",
        "--set",
        "adhdp.episodes=1",
    ];
    let mem = [("RLSCAPE_MEMORY_BUDGET", "20000000")];
    let go = |width: &str| {
        let mut a = base.to_vec();
        a.extend(["--set", width, "--set", "record.reference_episodes=[]"]);
        rlscape_env(&a, &mem)
    };
    let p = go("adhdp.critic_hidden=[1000000000]");
    let err = String::from_utf8_lossy(&p.stderr).trim().to_string();
    assert_eq!(p.status.code(), Some(2), "{err}");
    assert!(
        err.contains("adhdp.critic_hidden") && err.lines().count() == 1,
        "{err}"
    );
    assert!(!out.exists());
    let w: u64 = err
        .split("use hidden layers at most ")
        .nth(1)
        .and_then(|r| r.split(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("{err}"));
    // the critic [5, w, 1] and the actor [4, 4, 1]: (6w + w + 1 + 25) parameters at 192 bytes
    // each within 20 MB
    assert!(
        (7 * w + 26) * 192 <= 20_000_000 && (7 * (w + 1) + 26) * 192 > 20_000_000,
        "{w}"
    );
    let p = go(&format!("adhdp.critic_hidden=[{w}]"));
    assert!(p.status.success(), "{}", String::from_utf8_lossy(&p.stderr));
    std::fs::remove_dir_all(&out).unwrap();
    let p = go(&format!("adhdp.critic_hidden=[{}]", w + 1));
    assert_eq!(p.status.code(), Some(2));
    assert!(!out.exists());
}

#[test]
fn a_plan_runs_at_most_100_000_runs() {
    let t = tempfile::tempdir().unwrap();
    let plan = t.path().join("plan.toml");
    let out = t.path().join("sweep");
    let cfg = config("ch2-adhdp-cartpole.toml");
    let write = |end: u64| {
        std::fs::write(
            &plan,
            format!("configs = [\"{cfg}\"]\nseeds = {{ start = 5, end = {end} }}\n"),
        )
        .unwrap()
    };
    let args = [
        "sweep",
        plan.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--slurm",
        "--tasks",
        "2",
    ];
    for end in [9_223_372_036_854_775_807u64, 100_006] {
        write(end);
        let p = rlscape_env(&args, &[]);
        let err = String::from_utf8_lossy(&p.stderr).trim().to_string();
        assert_eq!(p.status.code(), Some(2), "{err}");
        assert!(
            err.contains("seeds") && err.contains("at most 100000"),
            "{err}"
        );
        assert!(!out.exists());
    }
    // exactly 100 000 seeds: the scripts are written (nothing trains without --submit)
    write(100_005);
    let p = rlscape_env(&args, &[]);
    assert!(p.status.success(), "{}", String::from_utf8_lossy(&p.stderr));
    assert!(out.join("sweep.sbatch").is_file());
}

/// The hostile requests of issue 30, at this machine's own budgets: each refused in one line,
/// exit 2, with nothing written, before any work.
#[test]
fn the_hostile_requests_are_refused_up_front() {
    let t = tempfile::tempdir().unwrap();
    let sc = t.path().join("sc");
    train(
        &sc,
        "ch2-adhdp-spacecraft.toml",
        &["adhdp.episodes=2", "record.reference_episodes=[]", BODY],
    );
    let sc = sc.to_str().unwrap();
    let out = t.path().join("out");
    let o = out.to_str().unwrap();
    let cp = config("ch2-adhdp-cartpole.toml");
    let not_a_run = t.path().to_str().unwrap();
    let future = t.path().join("future");
    std::fs::create_dir_all(&future).unwrap();
    let m = std::fs::read_to_string(Path::new(sc).join("run.json")).unwrap();
    std::fs::write(
        future.join("run.json"),
        m.replace("\"rlscape-run/3\"", "\"rlscape-run/9\""),
    )
    .unwrap();
    let future = future.to_str().unwrap();
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (
            vec![
                "train",
                &cp,
                "--out",
                o,
                "--set",
                "adhdp.critic_hidden=[1000000000]",
            ],
            "adhdp.critic_hidden",
        ),
        (
            vec![
                "train",
                &cp,
                "--out",
                o,
                "--set",
                "plant.max_steps=100000000000000",
                "--set",
                "adhdp.episodes=1",
                "--set",
                "record.reference_episodes=[]",
            ],
            "plant.max_steps",
        ),
        (
            vec!["train", &cp, "--out", o, "--set", "plant.dt=1e300"],
            "plant.dt",
        ),
        (
            vec![
                "hessian",
                sc,
                "--out",
                o,
                "--trace-samples",
                "1000000000000",
            ],
            "--trace-samples",
        ),
        (
            vec!["robustness", sc, "--out", o, "--plants", "100000000"],
            "--plants",
        ),
        (
            vec![
                "surface",
                sc,
                "--out",
                o,
                "--episodes",
                "1000000",
                "--grid",
                "1001",
            ],
            "--grid",
        ),
        (
            vec![
                "surface",
                sc,
                "--out",
                o,
                "--grid",
                "3",
                "--episodes",
                "1",
                "--horizon",
                "100000000000",
            ],
            "--horizon",
        ),
        (vec!["report", sc, "--out", o, "--grid", "100000"], "--grid"),
        // a page of empty landscapes
        (
            vec!["report", sc, "--out", o, "--grid", "2"],
            "--grid 2: use at least 3",
        ),
        (
            vec![
                "landscape",
                sc,
                "--out",
                o,
                "--grid",
                "18446744073709551615",
            ],
            "e",
        ),
        // bad input is 2 for every analysis
        (vec!["hessian", not_a_run, "--out", o], "run.json"),
        (vec!["geometry", not_a_run, "--out", o], "run.json"),
        (vec!["stability", future, "--out", o], "rlscape-run/9"),
        (vec!["robustness", future, "--out", o], "rlscape-run/9"),
        (vec!["surface", not_a_run, "--out", o], "run.json"),
    ];
    for (args, says) in cases {
        let p = rlscape_env(&args, &[]);
        let err = String::from_utf8_lossy(&p.stderr).trim().to_string();
        assert_eq!(p.status.code(), Some(2), "{args:?}: {err}");
        assert!(
            err.contains(says) && err.lines().count() == 1,
            "{args:?}: {err}"
        );
        assert!(!err.contains("about 0 GB"), "{err}");
        assert!(!out.exists(), "{args:?} wrote {o}");
    }
    // a missing Slurm is a missing requirement: exit 2, before the scripts are written
    let plan = t.path().join("plan.toml");
    std::fs::write(&plan, format!("configs = [\"{cp}\"]\nseeds = [0]\n")).unwrap();
    let p = rlscape_env(
        &[
            "sweep",
            plan.to_str().unwrap(),
            "--out",
            o,
            "--slurm",
            "--submit",
        ],
        &[("PATH", "")],
    );
    let err = String::from_utf8_lossy(&p.stderr);
    assert_eq!(p.status.code(), Some(2), "{err}");
    assert!(err.contains("--submit: sbatch cannot run"), "{err}");
    assert!(!out.exists());
}
