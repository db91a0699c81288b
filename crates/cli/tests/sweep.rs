//! `rlscape sweep` as a user runs it: every row equals the same run trained and analysed by
//! hand, the table is the same bytes however the sweep is split or resumed, a run that fails is
//! recorded and the sweep goes on, and bad plans are refused before anything is written; and
//! `rlscape report SWEEP_DIR`, the sweep's page.

use std::path::{Path, PathBuf};

mod common;
use common::{ok, rlscape};

fn config() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/ch2-adhdp-cartpole.toml")
}

/// Two seeds × two critic learning rates of a 12-episode cart-pole, landscapes at episode 5
/// and at the end.
fn plan(dir: &Path, extra: &str) -> PathBuf {
    let p = dir.join("plan.toml");
    std::fs::write(
        &p,
        format!(
            r#"configs = [{config:?}]
seeds = {{ start = 3, end = 5 }}
sets = ["adhdp.episodes=12", "record.reference_episodes=[5]"]
[[factors]]
name = "clr"
levels = ["adhdp.critic_lr=0.3", ["adhdp.critic_lr=0.2", "adhdp.actor_lr=0.05"]]
[[landscapes]]
reference = "episode-5"
grid = 7
[[landscapes]]
grid = 7
directions = "random"
{extra}"#,
            config = config().to_str().unwrap()
        ),
    )
    .unwrap();
    p
}

fn csv(dir: &Path) -> Vec<Vec<String>> {
    std::fs::read_to_string(dir.join("sweep.csv"))
        .unwrap()
        .lines()
        .map(|l| l.split(',').map(String::from).collect())
        .collect()
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

fn col(rows: &[Vec<String>], name: &str) -> usize {
    rows[0]
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name}"))
}

#[test]
fn sweep_rows_equal_runs_by_hand_and_any_split_or_resume_gives_the_same_table() {
    let t = tempfile::tempdir().unwrap();
    let p = plan(t.path(), "");
    let (p, a, b) = (p.to_str().unwrap(), t.path().join("a"), t.path().join("b"));
    ok(&["sweep", p, "--out", a.to_str().unwrap(), "--jobs", "2"]);
    let rows = csv(&a);
    assert_eq!(rows.len(), 1 + 4, "a header and 2 seeds × 2 levels");
    let ids: Vec<&str> = rows[1..].iter().map(|r| r[0].as_str()).collect();
    assert_eq!(
        ids,
        [
            "ch2-adhdp-cartpole.clr0.seed3",
            "ch2-adhdp-cartpole.clr0.seed4",
            "ch2-adhdp-cartpole.clr1.seed3",
            "ch2-adhdp-cartpole.clr1.seed4"
        ],
        "plan order: config, factor levels, seed"
    );

    // the oracle: the same run by hand, with the same overrides, through train and landscape
    let hand = t.path().join("hand");
    let run = hand.join("run");
    ok(&[
        "train",
        config().to_str().unwrap(),
        "--out",
        run.to_str().unwrap(),
        "--seed",
        "4",
        "--set",
        "adhdp.episodes=12",
        "--set",
        "record.reference_episodes=[5]",
        "--set",
        "adhdp.critic_lr=0.2",
        "--set",
        "adhdp.actor_lr=0.05",
        "--no-figures",
    ]);
    let summary = json(&run.join("summary.json"));
    let l5 = hand.join("l5");
    ok(&[
        "landscape",
        run.to_str().unwrap(),
        "--out",
        l5.to_str().unwrap(),
        "--grid",
        "7",
        "--reference",
        "episode-5",
    ]);
    let lr = hand.join("lr");
    ok(&[
        "landscape",
        run.to_str().unwrap(),
        "--out",
        lr.to_str().unwrap(),
        "--grid",
        "7",
        "--directions",
        "random",
    ]);
    let row = &rows[4];
    let f = |c: &str| row[col(&rows, c)].parse::<f64>().unwrap();
    assert_eq!(
        row[col(&rows, "outcome")],
        summary["outcome"].as_str().unwrap()
    );
    assert_eq!(f("j_tilde_h"), summary["j_tilde_h"].as_f64().unwrap());
    assert_eq!(f("steps"), summary["steps"].as_f64().unwrap());
    assert_eq!(
        row[col(&rows, "clr")],
        "adhdp.critic_lr=0.2 adhdp.actor_lr=0.05"
    );
    for (name, dir) in [("critic-episode-5-pca", &l5), ("critic-final-random", &lr)] {
        let l = json(&dir.join("landscape.json"));
        for (unit, key) in [("", "indices"), ("grid.", "indices_grid_relative")] {
            for ix in ["sharpness", "basin_area_total", "log_kappa"] {
                let cell = &row[col(&rows, &format!("{name}.{unit}{ix}"))];
                match l[key][ix].as_f64() {
                    Some(v) => assert_eq!(cell.parse::<f64>().unwrap(), v, "{name}.{unit}{ix}"),
                    None => assert_eq!(cell, "", "{name}.{unit}{ix} is null by hand"),
                }
            }
        }
    }

    // three shards, the second last, one of them twice (the merge waits for all)
    for s in ["0/3", "2/3"] {
        ok(&["sweep", p, "--out", b.to_str().unwrap(), "--shard", s]);
    }
    assert!(
        !b.join("sweep.csv").exists(),
        "merged before every shard was done"
    );
    let early = rlscape(&["sweep", "merge", b.to_str().unwrap()]);
    assert_eq!(
        early.status.code(),
        Some(2),
        "a merge with runs missing is refused"
    );
    ok(&["sweep", p, "--out", b.to_str().unwrap(), "--shard", "1/3"]);
    let table = std::fs::read(a.join("sweep.csv")).unwrap();
    assert_eq!(
        std::fs::read(b.join("sweep.csv")).unwrap(),
        table,
        "sharded ≠ local"
    );

    // a killed sweep: one result gone and its run half there; --resume redoes only that one
    let id = "ch2-adhdp-cartpole.clr0.seed4";
    std::fs::remove_file(a.join("results").join(format!("{id}.json"))).unwrap();
    std::fs::remove_file(a.join("runs").join(id).join("run/summary.json")).unwrap();
    let again = rlscape(&["sweep", p, "--out", a.to_str().unwrap()]);
    assert_eq!(
        again.status.code(),
        Some(2),
        "reusing a sweep's --out needs --resume"
    );
    let o = ok(&["sweep", p, "--out", a.to_str().unwrap(), "--resume"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("3 runs of this shard already finished; 1 to go"),
        "{err}"
    );
    assert_eq!(
        std::fs::read(a.join("sweep.csv")).unwrap(),
        table,
        "resumed ≠ first"
    );
    ok(&["sweep", "merge", a.to_str().unwrap()]);
    assert_eq!(std::fs::read(a.join("sweep.csv")).unwrap(), table);
}

/// stats.md's per-setting table against sweep.csv: the runs of each setting, its successes,
/// and its median J̃_H (the middle of the sorted values, by hand).
#[test]
fn stats_md_counts_and_medians_match_the_table() {
    let t = tempfile::tempdir().unwrap();
    let p = plan(t.path(), "");
    let out = t.path().join("s");
    ok(&["sweep", p.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    let rows = csv(&out);
    let md = std::fs::read_to_string(out.join("stats.md")).unwrap();
    let (clr, outcome, j) = (
        col(&rows, "clr"),
        col(&rows, "outcome"),
        col(&rows, "j_tilde_h"),
    );
    for level in [
        "adhdp.critic_lr=0.3",
        "adhdp.critic_lr=0.2 adhdp.actor_lr=0.05",
    ] {
        let mine: Vec<&Vec<String>> = rows[1..].iter().filter(|r| r[clr] == level).collect();
        let wins = mine.iter().filter(|r| r[outcome] == "balanced").count();
        let mut js: Vec<f64> = mine.iter().map(|r| r[j].parse().unwrap()).collect();
        js.sort_by(f64::total_cmp);
        let med = 0.5 * (js[js.len() / 2 - 1] + js[js.len() / 2]);
        let line = md
            .lines()
            .find(|l| l.starts_with(&format!("| ch2-adhdp-cartpole · {level} | ")))
            .unwrap_or_else(|| panic!("no row for {level}:\n{md}"));
        let cells: Vec<&str> = line.split(" | ").collect();
        assert_eq!(cells[1], mine.len().to_string(), "{line}");
        assert_eq!(cells[2], wins.to_string(), "{line}");
        assert!(
            cells[6].starts_with(&format!("{med:.4} [")),
            "{line}: median {med}"
        );
    }
    assert!(
        md.contains("## Between settings"),
        "two settings are compared"
    );
    for ext in ["png", "svg"] {
        let f = format!("figures/sharpness-vs-jh-critic-episode-5-pca.{ext}");
        assert!(out.join(&f).exists(), "{f}");
    }
    // the plan's two landscapes are not one kind at two times (episode 5 on the PCA plane, the
    // end on random directions): no strip "over training" joins them
    assert!(!out.join("figures/over-training-log_kappa.png").exists());
}

#[test]
fn a_run_that_fails_is_recorded_and_the_sweep_goes_on() {
    let t = tempfile::tempdir().unwrap();
    // level 1 records no batch at episode 5, so its episode-5 landscape cannot be built
    let p = plan(
        t.path(),
        "[[factors]]\nname = \"rec\"\nlevels = [\"record.reference_episodes=[5]\", \"record.reference_episodes=[]\"]\n",
    );
    let out = t.path().join("s");
    ok(&["sweep", p.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    let rows = csv(&out);
    assert_eq!(rows.len(), 1 + 8);
    let (st, er) = (col(&rows, "status"), col(&rows, "error"));
    for r in &rows[1..] {
        if r[0].contains(".rec1.") {
            assert_eq!(r[st], "error", "{r:?}");
            assert!(
                r[er..].join(",").contains("episode-5"),
                "the message names it: {r:?}"
            );
        } else {
            assert_eq!(r[st], "complete", "{r:?}");
            assert!(r[er].is_empty());
        }
    }
}

#[test]
fn bad_plans_are_one_line_exit_2_and_write_nothing() {
    let t = tempfile::tempdir().unwrap();
    let cfg = config();
    let cases: [(&str, &str); 9] = [
        ("seeds = [0]\nconfigs = [\"C\"]\nsed = 3\n", "sed"),
        ("configs = [\"C\"]\nseeds = { start = 5, end = 2 }\n", "backwards"),
        (
            "configs = [\"C\"]\nseeds = [0]\n[[factors]]\nname = \"lr\"\nlevels = []\n",
            "factors.lr.levels",
        ),
        (
            "configs = [\"C\"]\nseeds = [0]\ncombine = \"zip\"\n[[factors]]\nname = \"a\"\nlevels = [\"adhdp.gamma=0.9\"]\n[[factors]]\nname = \"b\"\nlevels = [\"adhdp.critic_lr=0.1\", \"adhdp.critic_lr=0.2\"]\n",
            "factors.b.levels",
        ),
        (
            "configs = [\"C\"]\nseeds = [0]\nsets = [\"adhdp.gamma=2.0\"]\n",
            "adhdp.gamma",
        ),
        (
            "configs = [\"C\"]\nseeds = [0]\n[[landscapes]]\ngrid = 2\n",
            "landscapes[0].grid",
        ),
        ("configs = [\"C\"]\nseeds = []\n", "seeds"),
        (
            "configs = [{ path = \"C\", seed = [1] }]\nseeds = [0]\n",
            "configs[0]",
        ),
        (
            "configs = [\"C\"]\nseeds = [0]\n[[landscapes]]\nonly_configs = [\"ch2-adhdp-cartpol\"]\n",
            "landscapes[0].only_configs",
        ),
    ];
    for (k, (text, names)) in cases.iter().enumerate() {
        let p = t.path().join(format!("bad{k}.toml"));
        std::fs::write(&p, text.replace('C', cfg.to_str().unwrap())).unwrap();
        let out = t.path().join(format!("out{k}"));
        let o = rlscape(&["sweep", p.to_str().unwrap(), "--out", out.to_str().unwrap()]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{text}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
        assert!(err.contains(names), "`{names}` not named in: {err}");
        assert!(!out.exists(), "{} was written", out.display());
    }
    let p = plan(t.path(), "");
    let out = t.path().join("shard");
    let o = rlscape(&[
        "sweep",
        p.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--shard",
        "3/3",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--shard 3/3"));
    assert!(!out.exists());
}

/// The plan as a 4-task array on a real Slurm, the merge job after it: the same table, byte for
/// byte, as the plan run here. Needs a Slurm the client commands reach (`scripts/slurm-local.sh
/// up` brings one up on this machine); without one the test says so and passes, unless
/// RLSCAPE_REQUIRE_SLURM=1 (CI sets it after bringing Slurm up).
#[test]
fn a_slurm_array_gives_the_local_table() {
    if !common::slurm_or_skip() {
        return;
    }
    let t = tempfile::tempdir().unwrap();
    let p = plan(t.path(), "");
    let (local, array) = (t.path().join("local"), t.path().join("array"));
    ok(&[
        "sweep",
        p.to_str().unwrap(),
        "--out",
        local.to_str().unwrap(),
    ]);
    let o = ok(&[
        "sweep",
        p.to_str().unwrap(),
        "--out",
        array.to_str().unwrap(),
        "--slurm",
        "--submit",
        "--tasks",
        "4",
    ]);
    let said = String::from_utf8_lossy(&o.stdout).into_owned();
    let script = std::fs::read_to_string(array.join("sweep.sbatch")).unwrap();
    assert!(script.contains("#SBATCH --array=0-3"), "{script}");
    common::wait_for_jobs(&said);
    let merged = std::fs::read_to_string(array.join("slurm/merge.log")).unwrap();
    assert!(
        merged.contains("4 runs; sweep.csv"),
        "the merge job ran: {merged}"
    );
    for k in 0..4 {
        assert!(
            array.join(format!("slurm/task-{k}.log")).exists(),
            "task {k} ran"
        );
    }
    assert_eq!(
        std::fs::read(array.join("sweep.csv")).unwrap(),
        std::fs::read(local.join("sweep.csv")).unwrap(),
        "the array's table differs from the local one"
    );
}

/// A resumed sweep refuses a config that changed since the sweep began (its runs would mix two
/// versions), naming it, and goes on once the config is as it was.
#[test]
fn resume_refuses_a_changed_config() {
    let t = tempfile::tempdir().unwrap();
    let cfg = t.path().join("cp.toml");
    let original = std::fs::read_to_string(config()).unwrap();
    std::fs::write(&cfg, &original).unwrap();
    let p = t.path().join("plan.toml");
    std::fs::write(
        &p,
        "configs = [\"cp.toml\"]\nseeds = [1, 2]\nsets = [\"adhdp.episodes=3\", \"record.reference_episodes=[]\"]\n",
    )
    .unwrap();
    let out = t.path().join("s");
    let (p, o) = (p.to_str().unwrap(), out.to_str().unwrap());
    ok(&["sweep", p, "--out", o]);
    std::fs::remove_file(out.join("results/cp.seed2.json")).unwrap();
    std::fs::write(&cfg, original.replace("gamma = 0.95", "gamma = 0.9")).unwrap();
    let r = rlscape(&["sweep", p, "--out", o, "--resume"]);
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(2), "{err}");
    assert!(err.contains("config `cp` has changed"), "{err}");
    assert!(!out.join("results/cp.seed2.json").exists(), "nothing run");
    std::fs::write(&cfg, &original).unwrap();
    ok(&["sweep", p, "--out", o, "--resume"]);
    assert!(out.join("results/cp.seed2.json").exists());
}

/// A config given as a table takes its own seeds and overrides; a landscape limited to some
/// configs or seeds is built for exactly those runs; a run that diverges before a snapshot
/// skips that landscape (and is put in the "critic parameters diverge" case) instead of
/// failing; the rollout columns are those of the run's own rollout.csv, whose last row is the
/// state it ends in.
#[test]
fn configs_take_their_own_seeds_and_sets_and_landscapes_their_runs() {
    let t = tempfile::tempdir().unwrap();
    let cfgs = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs");
    let (cp, sc) = (
        cfgs.join("ch2-adhdp-cartpole.toml"),
        cfgs.join("ch2-adhdp-spacecraft.toml"),
    );
    let p = t.path().join("plan.toml");
    std::fs::write(
        &p,
        format!(
            r#"configs = [
  {{ path = {cp:?}, sets = ["adhdp.critic_lr=1e9", "adhdp.epochs=5", "adhdp.divergence_threshold=1e3"] }},
  {{ path = {sc:?}, seeds = [7], sets = ["adhdp.episodes=4"] }},
]
seeds = [1, 2]
sets = ["adhdp.episodes=6", "record.reference_episodes=[3]"]
[[landscapes]]
grid = 5
[[landscapes]]
grid = 5
reference = "episode-3"
only_configs = ["ch2-adhdp-cartpole"]
[[landscapes]]
grid = 5
directions = "random"
only_seeds = [7]
"#
        ),
    )
    .unwrap();
    let out = t.path().join("s");
    ok(&["sweep", p.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    let rows = csv(&out);
    let ids: Vec<&str> = rows[1..].iter().map(|r| r[0].as_str()).collect();
    assert_eq!(
        ids,
        [
            "ch2-adhdp-cartpole.seed1",
            "ch2-adhdp-cartpole.seed2",
            "ch2-adhdp-spacecraft.seed7"
        ]
    );
    let c = |n: &str| col(&rows, n);
    let (status, eps, case) = (c("status"), c("episodes"), c("critic_case"));
    let (fin, mid, rnd) = (
        c("critic-final-pca.sharpness"),
        c("critic-episode-3-pca.sharpness"),
        c("critic-final-random.sharpness"),
    );
    let mut skips = 0;
    for r in &rows[1..3] {
        // the cart-pole's own sets: the critic blows up within its first episodes
        assert_eq!(r[status], "diverged", "{r:?}");
        assert_eq!(r[case], "critic parameters diverge", "{r:?}");
        assert!(r[rnd].is_empty(), "{r:?}");
        let res = json(&out.join(format!("results/{}.json", r[0])));
        let skipped: Vec<&str> = res["skipped"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_str().unwrap())
            .collect();
        let manifest = json(&out.join(format!("runs/{}/run/run.json", r[0])));
        let recorded = |label: &str| {
            manifest["references"]
                .as_array()
                .unwrap()
                .iter()
                .any(|v| v == label)
        };
        // a landscape is there exactly when its batch was recorded before the divergence
        for (name, label, k) in [
            ("critic-final-pca", "final", fin),
            ("critic-episode-3-pca", "episode-3", mid),
        ] {
            assert_eq!(r[k].is_empty(), !recorded(label), "{name}: {r:?}");
            assert_eq!(skipped.contains(&name), !recorded(label), "{name}: {r:?}");
        }
        skips += skipped.len();
    }
    assert!(
        skips > 0,
        "the divergence came after every batch: no skip was tested"
    );
    let s = &rows[3];
    assert_eq!(s[eps], "4", "its own episodes=4 comes after the plan's 6");
    assert!(
        s[mid].is_empty() && !s[rnd].is_empty() && !s[fin].is_empty(),
        "{:?}",
        rows.iter().map(|r| r.join(",")).collect::<Vec<_>>()
    );
    // the attitude error and rate: from the last state of the run's own rollout
    let roll = std::fs::read_to_string(out.join("runs/ch2-adhdp-spacecraft.seed7/run/rollout.csv"))
        .unwrap();
    let last: Vec<f64> = roll
        .lines()
        .last()
        .unwrap()
        .split(',')
        .filter(|v| !v.is_empty())
        .map(|v| v.parse().unwrap())
        .collect();
    assert_eq!(last.len(), 7, "the last row is the final state alone");
    let (phi, theta, psi) = (last[1], last[2], last[3]);
    // the rotation angle of R = Rz(ψ)·Ry(θ)·Rx(φ), from its trace: 1 + 2 cos α
    let trace = theta.cos() * psi.cos()
        + (phi.sin() * theta.sin() * psi.sin() + phi.cos() * psi.cos())
        + phi.cos() * theta.cos();
    let angle = ((trace - 1.0) / 2.0).clamp(-1.0, 1.0).acos().to_degrees();
    let rate = (last[4] * last[4] + last[5] * last[5] + last[6] * last[6]).sqrt();
    let got = |n: &str| s[c(n)].parse::<f64>().unwrap();
    assert!((got("rollout.final_error_deg") - angle).abs() < 1e-6 * angle.max(1.0));
    assert!((got("rollout.final_rate") - rate).abs() < 1e-9 * rate.max(1.0));
    let steps = roll.lines().count() - 2;
    assert_eq!(s[c("rollout.steps")], steps.to_string());
}

/// `rlscape report` with plotly.js taken from a stub file (the page's text is what is tested
/// here; the browser tests draw it with the real one).
fn report(args: &[&str], stub: &Path) -> std::process::Output {
    std::fs::write(stub, "/* plotly stub */").unwrap();
    std::process::Command::new(env!("CARGO_BIN_EXE_rlscape"))
        .arg("report")
        .args(args)
        .env("RLSCAPE_PLOTLY", stub)
        .output()
        .expect("rlscape runs")
}

/// The JSON a page embeds after `const NAME = `.
fn page_data(html: &str, name: &str) -> serde_json::Value {
    let data = html
        .split(&format!("const {name} = "))
        .nth(1)
        .and_then(|s| s.split(";\n").next())
        .unwrap()
        .replace("<\\/", "</");
    serde_json::from_str(&data).unwrap()
}

/// `rlscape report SWEEP_DIR`: sweep.html in SWEEP_DIR/report with one plotly.js beside it and
/// every run's own page under runs/, each point's link a file that is there; the page's
/// outcome counts per setting are sweep.csv's; a run directory without --out, or a sweep
/// beside a run, is refused in one line; an output that cannot be written leaves nothing.
#[test]
fn a_sweep_report_links_every_run_to_its_own_page() {
    let t = tempfile::tempdir().unwrap();
    let p = plan(t.path(), "");
    let out = t.path().join("s");
    ok(&["sweep", p.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    let stub = t.path().join("plotly.min.js");
    let o = report(&[out.to_str().unwrap()], &stub);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("report: run 4 of 4, "), "{err}");
    let dir = out.join("report");
    let html = std::fs::read_to_string(dir.join("sweep.html")).unwrap();
    assert!(
        !html.contains("http://") && !html.contains("https://"),
        "offline"
    );
    assert_eq!(
        std::fs::read_to_string(dir.join("plotly.min.js")).unwrap(),
        "/* plotly stub */"
    );
    let page = page_data(&html, "S");
    let rows = page["rows"].as_array().unwrap();
    let table = csv(&out);
    assert_eq!(rows.len(), table.len() - 1);
    for r in rows {
        let link = r["link"].as_str().unwrap();
        assert!(dir.join(link).is_file(), "{link}");
        let run = std::fs::read_to_string(dir.join(link)).unwrap();
        // one plotly.js for every page, and a way back
        assert!(run.contains(r#"<script src="../plotly.min.js">"#));
        assert!(run.contains(r#"<a href="../sweep.html">"#));
        assert!(!dir.join("runs").join("plotly.min.js").exists());
    }
    // per setting (config and level), each outcome as often as sweep.csv has it
    let (clr, outcome) = (col(&table, "clr"), col(&table, "outcome"));
    for (k, level) in [
        "adhdp.critic_lr=0.3",
        "adhdp.critic_lr=0.2 adhdp.actor_lr=0.05",
    ]
    .iter()
    .enumerate()
    {
        let setting = format!("ch2-adhdp-cartpole · {level}");
        assert_eq!(page["settings"][k], setting.as_str());
        for (word, csv_word) in [("succeeded", "balanced"), ("failed", "failed")] {
            let want = table[1..]
                .iter()
                .filter(|r| r[clr] == *level && r[outcome] == csv_word)
                .count();
            let got = rows
                .iter()
                .filter(|r| r["setting"] == setting.as_str() && r["outcome"] == word)
                .count();
            assert_eq!(got, want, "{setting}: {word}");
        }
    }
    // stats.md's tables, as the page's blocks
    assert!(page["tables"]
        .as_array()
        .unwrap()
        .iter()
        .any(|b| b["kind"] == "heading" && b["text"] == "Between settings"));

    let run = out.join("runs").join(&table[1][0]).join("run");
    let (run, sweep) = (run.to_str().unwrap(), out.to_str().unwrap());
    for (args, says) in [
        (vec![run], "--out: give the directory"),
        (vec![sweep, run], "is a sweep directory; give it alone"),
        (vec![sweep, "--grid", "2"], "--grid 2: use at least 3"),
    ] {
        let o = report(&args, &stub);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{err}");
        assert!(err.contains(says), "{err}");
    }
    // an --out that is a file: refused before any page is built, nothing written beside it
    let file = t.path().join("file");
    std::fs::write(&file, "").unwrap();
    let o = report(&[sweep, "--out", file.to_str().unwrap()], &stub);
    assert_eq!(o.status.code(), Some(2));
    let left: Vec<_> = std::fs::read_dir(t.path())
        .unwrap()
        .filter_map(|e| e.ok()?.file_name().into_string().ok())
        .filter(|n| n.contains("partial"))
        .collect();
    assert!(left.is_empty(), "{left:?}");
}
