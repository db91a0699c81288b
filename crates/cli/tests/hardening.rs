//! What a hostile or careless request gets (issue 17): a request that cannot fit is refused
//! before any work, naming the option and the largest value that fits; an output that cannot
//! be written is refused before any work; every refusal is one line, exit 2, nothing created;
//! a run stopped by Ctrl-C or SIGTERM is marked `interrupted` and the command exits 130.

#[allow(dead_code)] // the Slurm helpers serve other test files
mod common;
use std::path::Path;
use std::process::{Command, Output};

fn rlscape(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rlscape"))
        .args(args)
        .output()
        .expect("rlscape runs")
}

fn config(name: &str) -> String {
    format!("{}/../../configs/{name}", env!("CARGO_MANIFEST_DIR"))
}

/// Exit 2, one line on stderr holding every one of `names`.
fn refused(args: &[&str], names: &[&str]) -> String {
    let o = rlscape(args);
    let err = String::from_utf8_lossy(&o.stderr).trim().to_string();
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    assert_eq!(err.lines().count(), 1, "{args:?}: {err}");
    for n in names {
        assert!(err.contains(n), "{args:?}: `{err}` does not name {n}");
    }
    err
}

fn a_run(dir: &Path) {
    let o = rlscape(&[
        "train",
        &config("ch2-adhdp-spacecraft.toml"),
        "--out",
        dir.to_str().unwrap(),
        "--set",
        "adhdp.episodes=3",
        "--set",
        "record.reference_episodes=[]",
        "--no-figures",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn requests_that_cannot_fit_are_refused_naming_the_largest_that_does() {
    let t = tempfile::tempdir().unwrap();
    let run = t.path().join("run");
    a_run(&run);
    let (r, out) = (run.to_str().unwrap(), t.path().join("out"));
    let o = out.to_str().unwrap();
    // 10⁵ per axis would be 80 GB of losses
    let e = refused(
        &["landscape", r, "--out", o, "--grid", "100000"],
        &["--grid 100000", "use at most --grid"],
    );
    let max: usize = e.rsplit(' ').next().unwrap().parse().unwrap();
    assert!((1000..100_000).contains(&max), "{max}");
    // 10¹² simulated seconds would be 800 TB
    let e = refused(
        &[
            "simulate",
            "--preset",
            "pd-baseline",
            "--out",
            o,
            "--duration",
            "1e12",
        ],
        &["--duration", "use at most --duration"],
    );
    let max: f64 = e.rsplit(' ').next().unwrap().parse().unwrap();
    assert!(max >= 100.0, "the default 100 s fits: {max}");
    // 10⁵ threads took 51 s to start
    refused(
        &["--threads", "100000", "views", r, "--out", o],
        &["--threads 100000", "use 1 to"],
    );
    refused(
        &["views", r, "--out", o, "--saturation", "2"],
        &["--saturation 2", "(0, 1]"],
    );
    assert!(!out.exists(), "nothing created");
    // a grid too fine for the figures' old per-cell drawing is drawn from every k-th node
    let o2 = t.path().join("fine");
    let ok = rlscape(&[
        "landscape",
        r,
        "--out",
        o2.to_str().unwrap(),
        "--grid",
        "1201",
    ]);
    assert!(
        ok.status.success(),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );
    let svg = std::fs::read_to_string(o2.join("surface.svg")).unwrap();
    assert!(svg.contains("drawn from 1 node in 6"), "the title says so");
    assert!(svg.len() < 20_000_000, "{} bytes", svg.len());
}

#[test]
fn an_output_that_cannot_be_written_is_refused_before_any_work() {
    let t = tempfile::tempdir().unwrap();
    let run = t.path().join("run");
    a_run(&run);
    let r = run.to_str().unwrap();
    let file = t.path().join("a-file");
    std::fs::write(&file, "x").unwrap();
    let f = file.to_str().unwrap();
    let under = file.join("sub");
    let u = under.to_str().unwrap();
    refused(&["landscape", r, "--out", f], &["--out", f, "is a file"]);
    refused(&["landscape", r, "--out", u], &["--out", u, "is a file"]);
    refused(&["views", r, "--out", f], &["--out", f]);
    refused(
        &["simulate", "--preset", "pd-baseline", "--out", f],
        &["--out", f],
    );
    refused(
        &["train", &config("ch2-adhdp-cartpole.toml"), "--out", f],
        &["--out", f, "is a file"],
    );
    // a directory holding other files and no run: refused, not written beside them
    let busy = t.path().join("busy");
    std::fs::create_dir(&busy).unwrap();
    std::fs::write(busy.join("notes.txt"), "mine").unwrap();
    let b = busy.to_str().unwrap();
    refused(
        &["train", &config("ch2-adhdp-cartpole.toml"), "--out", b],
        &["--out", b, "no run"],
    );
    assert_eq!(std::fs::read_dir(&busy).unwrap().count(), 1);
    // a directory that cannot be written (skipped as root, who writes anywhere)
    let ro = t.path().join("ro");
    std::fs::create_dir(&ro).unwrap();
    let mut perm = std::fs::metadata(&ro).unwrap().permissions();
    std::os::unix::fs::PermissionsExt::set_mode(&mut perm, 0o555);
    std::fs::set_permissions(&ro, perm).unwrap();
    if std::fs::write(ro.join("probe"), "x").is_err() {
        let inside = ro.join("land");
        refused(
            &["landscape", r, "--out", inside.to_str().unwrap()],
            &["--out", "cannot write"],
        );
    }
}

/// A cart-pole training too long to finish (seed 2 balances: episodes of 10⁴ steps, 10⁵ of
/// them), returned once `snapshots` episodes are checkpointed (bounded at 60 s).
fn long_training(dir: &Path, snapshots: u64) -> std::process::Child {
    let child = Command::new(env!("CARGO_BIN_EXE_rlscape"))
        .args([
            "train",
            &config("ch2-adhdp-cartpole.toml"),
            "--out",
            dir.to_str().unwrap(),
            "--seed",
            "2",
            "--set",
            "adhdp.episodes=100000",
            "--no-figures",
        ])
        .stderr(std::process::Stdio::null())
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    for _ in 0..6000 {
        let snaps = std::fs::read_to_string(dir.join("run.json"))
            .ok()
            .and_then(|s| serde_json::from_str::<serde_json::Value>(&s).ok())
            .and_then(|j| j["snapshots"].as_u64())
            .unwrap_or(0);
        if snaps >= snapshots {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    child
}

/// Ctrl-C (SIGINT) and SIGTERM: the run stops at the next episode boundary, says
/// `interrupted`, stays analysable, and the command exits 130 so a script can tell.
#[test]
fn a_stopped_run_is_marked_interrupted_and_exits_130() {
    for signal in ["-INT", "-TERM"] {
        let t = tempfile::tempdir().unwrap();
        let dir = t.path().join("run");
        let mut child = long_training(&dir, 3);
        let k = Command::new("kill")
            .args([signal, &child.id().to_string()])
            .status()
            .unwrap();
        assert!(k.success());
        let status = child.wait().unwrap();
        assert_eq!(status.code(), Some(130), "{signal}");
        let r = run::Run::open(&dir).unwrap();
        assert_eq!(r.manifest.status, run::Status::Interrupted, "{signal}");
        assert!(
            r.manifest.finished.is_some(),
            "{signal}: the writer finished the run"
        );
        assert!(r.steps().is_ok() && r.episodes().is_ok());
    }
}

/// kill -9: no handler runs, the manifest still says `running`, and readers call the run
/// `interrupted` (its writer is gone); it stays analysable up to its last checkpoint.
#[test]
fn a_killed_run_says_interrupted_and_stays_analysable() {
    let t = tempfile::tempdir().unwrap();
    let run = t.path().join("run");
    let mut child = long_training(&run, 5);
    let _ = child.kill();
    let _ = child.wait();
    let r = run::Run::open(&run).unwrap();
    assert!(
        r.manifest.finished.is_none(),
        "the kill came after training finished"
    );
    assert!(
        r.manifest.snapshots >= 5,
        "killed mid-training, after a few checkpoints"
    );
    assert_eq!(r.manifest.status, run::Status::Interrupted);
    // the rows appended since the last checkpoint are not read: what `views` reads (the
    // episodes) and what `landscape` reads (the snapshots) are the same checkpoint's — the
    // initialisation and one snapshot per episode end (they were 311 episodes and 226
    // snapshots when the snapshot file was rewritten at most once a second)
    assert!(r.manifest.appending);
    let episodes = r.episodes().unwrap();
    assert!(r.steps().is_ok());
    assert_eq!(r.manifest.snapshots, episodes.len() as u64 + 1);
    assert_eq!(*r.episode.last().unwrap(), episodes.last().unwrap().episode);
    let out = t.path().join("land");
    let o = rlscape(&[
        "landscape",
        run.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--grid",
        "11",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let l: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("landscape.json")).unwrap()).unwrap();
    assert_eq!(l["run_status"], "interrupted");
}

/// A run that diverged before its first reference batch is not damaged: the landscape says
/// so. A run whose critic snapshots hold a NaN (a recorder that did not stop at the last finite
/// one) is refused naming the rows, not as "snapshots that do not move", and its Hessian at
/// that snapshot is refused too.
#[test]
fn landscape_refusals_say_what_the_run_is() {
    let t = tempfile::tempdir().unwrap();
    let d0 = t.path().join("d0");
    let o = rlscape(&[
        "train",
        &config("ch2-adhdp-spacecraft.toml"),
        "--out",
        d0.to_str().unwrap(),
        "--set",
        "adhdp.critic_lr=1000.0",
        "--set",
        "adhdp.divergence_threshold=2.0",
        "--set",
        "record.reference_episodes=[]",
        "--no-figures",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = t.path().join("l0");
    refused(
        &[
            "landscape",
            d0.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        &["diverged at step", "before any reference batch"],
    );
    // a NaN in the last critic snapshot
    let run = t.path().join("run");
    a_run(&run);
    let p = run.join("snapshots.safetensors");
    let mut d = run::decode(&p).unwrap();
    let (cs, mut critic) = d.tensors.remove("critic").unwrap();
    let (as_, actor) = d.tensors.remove("actor").unwrap();
    let (ss, step) = d.tensors.remove("step").unwrap();
    let (es, episode) = d.tensors.remove("episode").unwrap();
    *critic.last_mut().unwrap() = f64::NAN;
    let ints = |v: &[f64]| v.iter().map(|&x| x as i64).collect::<Vec<i64>>();
    let tensors = [
        run::Tensor::f64("critic", cs, &critic),
        run::Tensor::f64("actor", as_, &actor),
        run::Tensor::i64("step", ss, ints(&step)),
        run::Tensor::i64("episode", es, ints(&episode)),
    ];
    std::fs::write(&p, run::encode(&tensors)).unwrap();
    let rows = run::Run::open(&run).unwrap().critic.rows;
    refused(
        &[
            "landscape",
            run.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        &[
            "1 of the",
            "critic snapshots hold non-finite values",
            &format!("rows {}..={}", rows - 1, rows - 1),
        ],
    );
    assert!(!out.exists());
    // its Hessian there is undefined; the finite snapshot before it has one
    refused(
        &[
            "hessian",
            run.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--snapshot",
            &(rows - 1).to_string(),
        ],
        &[
            &format!("snapshot {} of critic holds a non-finite weight", rows - 1),
            "--snapshot",
        ],
    );
    assert!(!out.exists());
    let o = rlscape(&[
        "hessian",
        run.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--snapshot",
        &(rows - 2).to_string(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// `simulate` streams its trajectory to disk (issue 17): memory stays flat however long the run
/// (it held ~400 bytes a step, 200 MB for this one), the CSV has every step, each number reads
/// back, and the summary's settling time is the one the CSV itself shows.
#[cfg(target_os = "linux")]
#[test]
fn a_long_simulation_streams_to_disk_in_flat_memory() {
    let t = tempfile::tempdir().unwrap();
    let out = t.path().join("pd");
    let mut child = Command::new(env!("CARGO_BIN_EXE_rlscape"))
        .args(["simulate", "--preset", "pd-baseline", "--duration", "5000"])
        .args(["--out", out.to_str().unwrap()])
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    // the high-water mark, read until the process ends (a poll can only under-read it)
    let status = format!("/proc/{}/status", child.id());
    let mut peak_kb = 0u64;
    while child.try_wait().unwrap().is_none() {
        if let Ok(s) = std::fs::read_to_string(&status) {
            if let Some(kb) = s
                .lines()
                .find_map(|l| l.strip_prefix("VmHWM:"))
                .and_then(|v| v.trim().trim_end_matches(" kB").trim().parse().ok())
            {
                peak_kb = peak_kb.max(kb);
            }
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    assert!(child.wait().unwrap().success());
    assert!(peak_kb < 100_000, "peak RSS {peak_kb} kB");
    let csv = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    let rows: Vec<Vec<f64>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|f| f.parse().unwrap()).collect())
        .collect();
    // dt = 0.01 s: 5·10⁵ steps and the initial state
    assert_eq!(rows.len(), 500_001);
    assert!(rows.iter().all(|r| r.len() == 10));
    assert!(rows.last().unwrap()[7..].iter().all(|u| u.is_nan()));
    assert!(rows[..500_000]
        .iter()
        .all(|r| r[7..].iter().all(|u| u.is_finite())));
    // the row at step k holds t = k·dt (printed either plainly or with an exponent)
    assert_eq!(rows[123_456][0], 123_456.0 * 0.01);
    let settled = common::settled_from(&rows);
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["settled_at"].as_f64().unwrap(), settled);
    assert!(out.join("pd_baseline.png").is_file());
    assert!(!out.join("trajectory.csv.tmp").exists());
}

/// An unknown RLSCAPE_GEMM is refused before any work, naming the variable and its values.
#[test]
fn an_unknown_gemm_choice_is_refused() {
    let t = tempfile::tempdir().unwrap();
    let out = t.path().join("run");
    let o = Command::new(env!("CARGO_BIN_EXE_rlscape"))
        .args(["train", &config("ch2-adhdp-spacecraft.toml"), "--out"])
        .arg(&out)
        .env("RLSCAPE_GEMM", "fast")
        .output()
        .expect("rlscape runs");
    let err = String::from_utf8_lossy(&o.stderr).trim().to_string();
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.contains("RLSCAPE_GEMM=fast") && err.contains("packed") && err.contains("auto"),
        "{err}"
    );
    assert!(!out.exists(), "nothing is written");
}

/// A sweep stopped by Ctrl-C says so and exits 130, as `train` does; `--resume` finishes it.
#[test]
fn a_stopped_sweep_exits_130_saying_how_to_resume() {
    let t = tempfile::tempdir().unwrap();
    let plan = t.path().join("plan.toml");
    // seed 2 balances: its episodes run to the 10 000-step cap, for minutes at 10⁵ episodes
    std::fs::write(
        &plan,
        format!(
            "configs = [\"{}\"]\nseeds = [2]\nsets = [\"adhdp.episodes=100000\"]\nfigures = false\n",
            config("ch2-adhdp-cartpole.toml")
        ),
    )
    .unwrap();
    let out = t.path().join("sweep");
    let child = Command::new(env!("CARGO_BIN_EXE_rlscape"))
        .args([
            "sweep",
            plan.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .env_remove("SLURM_ARRAY_TASK_ID")
        .env_remove("SLURM_ARRAY_TASK_COUNT")
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // until the run has its first snapshots
    let run = out.join("runs/ch2-adhdp-cartpole.seed2/run/run.json");
    for _ in 0..6000 {
        let snaps = std::fs::read_to_string(&run)
            .ok()
            .and_then(|s| serde_json::from_str::<serde_json::Value>(&s).ok())
            .and_then(|j| j["snapshots"].as_u64())
            .unwrap_or(0);
        if snaps >= 3 {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    assert!(Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap()
        .success());
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(130), "{err}");
    let last = err.trim().lines().last().unwrap_or("");
    assert!(
        last.starts_with("interrupted; `") && last.contains("--resume` finishes the sweep"),
        "{err}"
    );
}

/// A chapter-2 spacecraft run of `episodes` episodes, its final batch only, without figures.
fn spacecraft_run(dir: &Path, episodes: u32) {
    common::ok(&[
        "train",
        &config("ch2-adhdp-spacecraft.toml"),
        "--out",
        dir.to_str().unwrap(),
        "--set",
        &format!("adhdp.episodes={episodes}"),
        "--set",
        "record.reference_episodes=[]",
        "--no-figures",
    ]);
}

/// A write that fails part-way (the file-size limit stands in for a full disk: the same
/// failed write, without root to mount a small filesystem) leaves no half of an analysis.
#[cfg(target_os = "linux")]
#[test]
fn an_analysis_that_cannot_be_written_whole_leaves_nothing() {
    let t = tempfile::tempdir().unwrap();
    let run = t.path().join("run");
    spacecraft_run(&run, 3);
    let out = t.path().join("land");
    // 200 KB a file: landscape.json fits, the surface's figures do not
    let o = Command::new("sh")
        .args([
            "-c",
            "trap '' XFSZ; ulimit -f 400; exec \"$0\" landscape \"$1\" --out \"$2\"",
            env!("CARGO_BIN_EXE_rlscape"),
            run.to_str().unwrap(),
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(
        err.contains(out.to_str().unwrap()) && !err.contains(".partial"),
        "{err}"
    );
    let left: Vec<_> = std::fs::read_dir(t.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(left, ["run"], "left behind: {left:?}");
    // without the limit the same command writes it all
    common::ok(&[
        "landscape",
        run.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(out.join("surface.svg").is_file() && out.join("landscape.json").is_file());
}

/// A reference batch whose every target is NaN is refused naming it; a NaN in snapshot 50 of
/// 101 is reported with the finite run before it, not the finite snapshot after it.
#[test]
fn non_finite_records_are_refused_with_advice_that_fits() {
    let t = tempfile::tempdir().unwrap();
    let run = t.path().join("run");
    spacecraft_run(&run, 100);
    let out = t.path().join("land");
    let o = out.to_str().unwrap();
    let rewrite = |file: &str, name: &str, f: &dyn Fn(&mut [f64], &[usize])| {
        let p = run.join(file);
        let d = run::decode(&p).unwrap();
        let mut owned: Vec<(String, Vec<usize>, Vec<f64>)> =
            d.tensors.into_iter().map(|(k, (s, v))| (k, s, v)).collect();
        for (k, s, v) in owned.iter_mut() {
            if k == name {
                f(v, s);
            }
        }
        let ts: Vec<run::Tensor> = owned
            .iter()
            .map(|(k, s, v)| match k.as_str() {
                "step" | "episode" => {
                    run::Tensor::i64(k, s.clone(), v.iter().map(|&x| x as i64).collect())
                }
                _ => run::Tensor::f64(k, s.clone(), v),
            })
            .collect();
        std::fs::write(&p, run::encode(&ts)).unwrap();
    };
    let final_ = std::fs::read(run.join("reference/final.safetensors")).unwrap();
    rewrite("reference/final.safetensors", "td_targets", &|v, _| {
        v.fill(f64::NAN)
    });
    let p = common::rlscape(&["landscape", run.to_str().unwrap(), "--out", o]);
    let err = String::from_utf8_lossy(&p.stderr);
    assert_eq!(p.status.code(), Some(2), "{err}");
    assert!(
        err.contains("reference batch `final`") && err.contains("non-finite"),
        "{err}"
    );
    assert!(!out.exists());
    std::fs::write(run.join("reference/final.safetensors"), final_).unwrap();
    // snapshot 50 of 101 (0 is the initialisation) made NaN
    rewrite("snapshots.safetensors", "critic", &|v, s| {
        let p = s[1];
        v[50 * p..51 * p].fill(f64::NAN)
    });
    let p = common::rlscape(&["landscape", run.to_str().unwrap(), "--out", o]);
    let err = String::from_utf8_lossy(&p.stderr);
    assert_eq!(p.status.code(), Some(2), "{err}");
    assert!(
        err.contains("1 of the 101 critic snapshots") && err.contains("finite up to snapshot 49"),
        "{err}"
    );
    assert!(!out.exists());
}
