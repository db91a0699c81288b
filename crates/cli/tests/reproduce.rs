//! `rlscape reproduce` as a user runs it: a chapter is a sweep of its built-in plan, so its
//! directory resumes, runs again by `rlscape sweep DIR/plan.toml`, is re-analysed with
//! `--analyse-only`, and runs as Slurm shards with the same tables as here. Chapter 2 stands
//! for all three (chapter 3's runs are tens of minutes; the code path is the same).

use std::path::Path;

mod common;
use common::{ok, rlscape};

fn read(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// The run ids of DIR/sweep.csv, in its order.
fn sweep_csv_ids(dir: &Path) -> Vec<String> {
    let csv = String::from_utf8(read(&dir.join("sweep.csv"))).unwrap();
    csv.lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().to_string())
        .collect()
}

/// The runs a report page embeds (`const runs = …;`).
fn runs_of(page: &Path) -> serde_json::Value {
    let html = String::from_utf8(read(page)).unwrap();
    let data = html
        .split("const runs = ")
        .nth(1)
        .and_then(|s| s.split(";\n").next())
        .unwrap()
        .replace("<\\/", "</");
    serde_json::from_str(&data).unwrap()
}

fn json(p: &Path) -> serde_json::Value {
    serde_json::from_slice(&read(p)).unwrap()
}

#[test]
fn chapter2_is_a_sweep_that_resumes_reanalyses_and_picks_the_first_balancing_seed() {
    let t = tempfile::tempdir().unwrap();
    let out = t.path().join("ch2");
    let o = out.to_str().unwrap();
    ok(&["reproduce", "chapter2", "--seeds", "3", "--out", o]);
    for f in [
        "plan.toml",
        "configs/ch2-adhdp-cartpole.toml",
        "sweep.csv",
        "stats.md",
        "table_2_1.md",
        "table_2_1.json",
        "seeds.md",
        "pd-baseline",
        "runs/ch2-adhdp-spacecraft.seed0/landscape-critic-mid-learning-pca",
        "runs/ch2-adhdp-spacecraft.seed0/run-mid",
        "runs/ch2-adhdp-spacecraft.seed2/landscape-critic-final-filter",
    ] {
        assert!(out.join(f).exists(), "{f}");
    }
    // the figure lint (issue 34) over every figure the chapter writes: nothing off the canvas
    // or printed over other text, no two labels of an axis or bar alike, no legend over data,
    // every axis titled (a contour with no free spot has its legend beside the plot)
    let found: Vec<String> = figures::lint::lint_dir(&out)
        .unwrap()
        .into_iter()
        .flat_map(|(p, f)| f.into_iter().map(move |x| format!("{}: {x}", p.display())))
        .collect();
    assert!(found.is_empty(), "{}", found.join("\n"));
    // seed 0's cart-pole run failed in its first episode: its weights moved along one line, so
    // its PCA plane's second direction is arbitrary, and the title (in two lines) says so
    let svg = String::from_utf8(read(
        &out.join("runs/ch2-adhdp-cartpole.seed0/landscape-critic-final-pca/contour.svg"),
    ))
    .unwrap();
    let texts: Vec<&str> = svg
        .split("<text")
        .skip(1)
        .filter_map(|t| Some(t.split_once('>')?.1.split_once("</text>")?.0.trim()))
        .collect();
    assert!(
        texts[..2]
            .join(" ")
            .contains("PC2 0.0 %: the second direction carries no motion, arbitrary"),
        "{texts:?}"
    );
    // a strip over training: the PCA landscapes at mid-learning and at the end
    assert!(out.join("figures/over-training-sharpness.svg").exists());
    assert!(out
        .join("figures/basin_area_total-vs-jh-critic-final-pca.svg")
        .exists());
    // the mid-learning landscape: at the episode by which half the critic's path length is
    // done, computed here from the run's own weight norms' snapshots in the result
    let res = json(&out.join("results/ch2-adhdp-spacecraft.seed0.json"));
    let mid = res["landscapes"]
        .as_array()
        .unwrap()
        .iter()
        .find(|l| l["name"] == "critic-mid-learning-pca")
        .unwrap()["reference_episode"]
        .as_u64()
        .unwrap();
    let r = run::Run::open(&out.join("runs/ch2-adhdp-spacecraft.seed0/run")).unwrap();
    let c = &r.critic;
    let d: Vec<f64> = (1..c.rows)
        .map(|k| {
            let (a, b) = (c.row(k - 1), c.row(k));
            a.iter()
                .zip(b)
                .map(|(x, y)| (y - x).powi(2))
                .sum::<f64>()
                .sqrt()
        })
        .collect();
    let total: f64 = d.iter().sum();
    let k = (0..d.len())
        .find(|&k| d[..=k].iter().sum::<f64>() >= total / 2.0)
        .unwrap();
    assert_eq!(mid, r.episode[k + 1]);
    assert!(mid > 0 && mid < 300, "inside the run: {mid}");
    // Table 2.1's cart-pole: the first seed whose run balanced, by the sweep's own table
    let csv = String::from_utf8(read(&out.join("sweep.csv"))).unwrap();
    let rows: Vec<Vec<&str>> = csv.lines().map(|l| l.split(',').collect()).collect();
    let c = |n: &str| rows[0].iter().position(|h| *h == n).unwrap();
    let (outcome, sharp) = (c("outcome"), c("critic-final-pca.sharpness"));
    let cart: Vec<&Vec<&str>> = rows[1..]
        .iter()
        .filter(|r| r[0].starts_with("ch2-adhdp-cartpole."))
        .collect();
    assert_eq!(cart.len(), 3);
    let pick = cart
        .iter()
        .position(|r| r[outcome] == "balanced")
        .unwrap_or(0);
    let table = json(&out.join("table_2_1.json"));
    assert_eq!(table["cartpole"]["summary"]["seed"], pick as u64);
    assert_eq!(
        table["cartpole"]["unsuccessful_seeds"],
        serde_json::json!((0..pick as u64).collect::<Vec<_>>())
    );
    let got = table["cartpole"]["indices"]["sharpness"].as_f64().unwrap();
    assert_eq!(got, cart[pick][sharp].parse::<f64>().unwrap());
    assert_eq!(table["spacecraft"]["summary"]["seed"], 0);

    // the chapter's report: Table 2.1's two runs, drawn from the landscapes the chapter built
    // (the page's critic surface is landscape-critic-final-pca's loss, bit for bit), with the
    // run's other landscapes beside them, and each run's movie as a GIF
    let page = runs_of(&out.join("report/report.html"));
    let cart_id = format!("ch2-adhdp-cartpole.seed{pick}");
    assert_eq!(page[0]["name"], cart_id.as_str());
    assert_eq!(page[1]["name"], "ch2-adhdp-spacecraft.seed0");
    let built = landscape::Landscape::read(
        &out.join("runs")
            .join(&cart_id)
            .join("landscape-critic-final-pca"),
    )
    .unwrap();
    let nb = built.json.beta.len();
    let z = page[0]["critic"]["z"].as_array().unwrap();
    assert_eq!(z.len(), nb);
    for (b, row) in z.iter().enumerate() {
        for (a, v) in row.as_array().unwrap().iter().enumerate() {
            let want = built.loss[a * nb + b];
            match v.as_f64() {
                Some(got) => assert_eq!(got.to_bits(), want.to_bits(), "({a}, {b})"),
                None => assert!(!want.is_finite(), "({a}, {b})"),
            }
        }
    }
    let others: Vec<&str> = page[0]["others"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["title"].as_str().unwrap().split(' ').next().unwrap())
        .collect();
    assert_eq!(
        others,
        [
            "critic-final-filter",
            "critic-final-random",
            "critic-mid-learning-pca"
        ]
    );
    // chapter 2 builds no actor landscape, and its report builds none either, saying so
    assert!(page[0]["actor"].is_null());
    assert!(page[0]["skipped"][0]
        .as_str()
        .unwrap()
        .starts_with("actor surface: none was built"));
    for k in [1, 2] {
        assert!(out.join(format!("report/movie-{k}.gif")).exists());
    }
    // beside it the page of the whole sweep, every run's own page a click away, and a link
    // to the chapter's page
    let sweep = String::from_utf8(read(&out.join("report/sweep.html"))).unwrap();
    assert!(sweep.contains(r#""report.html""#));
    for r in sweep_csv_ids(&out) {
        assert!(out.join(format!("report/runs/{r}.html")).exists(), "{r}");
    }
    // a run page is compact: the 27 of the grid's 51 lines the sweep's landscapes keep
    // (uneven by the centre's), and the movie frames the page builds itself (the chapter
    // builds none of episode N) built at 27 evenly spaced (to the page's 4 digits; thinned, the
    // steps beside the centre would be half the others)
    let runs = runs_of(&out.join("report/runs/ch2-adhdp-spacecraft.seed0.html"));
    let even = |a: &serde_json::Value| {
        let a: Vec<f64> = a
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        let d = a[1] - a[0];
        a.len() == 27
            && a.windows(2)
                .all(|w| ((w[1] - w[0]) - d).abs() < 0.05 * d.abs())
    };
    let critic = &runs[0]["critic"]["alpha"];
    assert_eq!(critic.as_array().unwrap().len(), 27);
    assert!(
        !even(critic),
        "the critic surface is the sweep's 51, thinned"
    );
    let frames = runs[0]["movie"]["frames"].as_array().unwrap();
    let built: Vec<&serde_json::Value> = frames
        .iter()
        .filter(|f| !f["landscape"].is_null())
        .collect();
    assert!(built.len() >= 2, "{} frames", frames.len());
    for f in built {
        assert!(
            even(&f["landscape"]["alpha"]),
            "{}",
            f["landscape"]["label"]
        );
    }

    // the same directory again: refused, naming --resume; resumed: nothing to redo
    let again = rlscape(&["reproduce", "chapter2", "--seeds", "3", "--out", o]);
    assert_eq!(again.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&again.stderr).contains("--resume"));
    let before = (
        read(&out.join("sweep.csv")),
        read(&out.join("table_2_1.md")),
    );
    let r = ok(&[
        "reproduce",
        "chapter2",
        "--seeds",
        "3",
        "--resume",
        "--out",
        o,
    ]);
    assert!(
        String::from_utf8_lossy(&r.stderr).contains("already finished; 0 to go"),
        "{}",
        String::from_utf8_lossy(&r.stderr)
    );
    // the stored plan runs by itself, as a Slurm array task runs it
    let plan = out.join("plan.toml");
    ok(&["sweep", plan.to_str().unwrap(), "--out", o, "--resume"]);
    assert_eq!(read(&out.join("sweep.csv")), before.0);
    // --analyse-only writes the chapter's tables again from the runs, to the same bytes
    std::fs::remove_file(out.join("table_2_1.md")).unwrap();
    ok(&["reproduce", "chapter2", "--analyse-only", "--out", o]);
    assert_eq!(read(&out.join("table_2_1.md")), before.1);
    // another chapter's analysis of this directory is refused
    let other = rlscape(&["reproduce", "chapter4", "--analyse-only", "--out", o]);
    assert_eq!(other.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&other.stderr).contains("another plan"));
}

/// `reproduce chapter2 --slurm --submit` on a real Slurm: the array runs the shards and the
/// merge job writes the chapter's tables, the same bytes as the chapter run here. Skipped (and
/// said) without a Slurm the client commands reach, unless RLSCAPE_REQUIRE_SLURM=1.
#[test]
fn chapter2_as_slurm_shards_gives_the_local_tables() {
    if !common::slurm_or_skip() {
        return;
    }
    let t = tempfile::tempdir().unwrap();
    let (local, array) = (t.path().join("local"), t.path().join("array"));
    ok(&[
        "reproduce",
        "chapter2",
        "--seeds",
        "2",
        "--out",
        local.to_str().unwrap(),
    ]);
    let o = ok(&[
        "reproduce",
        "chapter2",
        "--seeds",
        "2",
        "--out",
        array.to_str().unwrap(),
        "--slurm",
        "--submit",
        "--tasks",
        "3",
    ]);
    let said = String::from_utf8_lossy(&o.stdout).into_owned();
    let merge = std::fs::read_to_string(array.join("merge.sbatch")).unwrap();
    assert!(
        merge.contains("reproduce chapter2 --analyse-only --out"),
        "{merge}"
    );
    common::wait_for_jobs(&said);
    for k in 0..3 {
        assert!(
            array.join(format!("slurm/task-{k}.log")).exists(),
            "task {k} ran"
        );
    }
    for f in ["sweep.csv", "table_2_1.md", "seeds.md", "stats.md"] {
        assert_eq!(
            read(&array.join(f)),
            read(&local.join(f)),
            "{f}: the array's differs from the local one ({})",
            std::fs::read_to_string(array.join("slurm/merge.log")).unwrap_or_default()
        );
    }
}

/// The README's first command run twice: refused with the ways out named; `--force` replaces
/// the earlier output, removing only what a chapter writes, and refuses (removing nothing)
/// while the directory holds a file of someone else's.
#[test]
fn a_chapter_run_again_names_resume_and_force() {
    let t = tempfile::tempdir().unwrap();
    let out = t.path().join("ch2");
    let o = out.to_str().unwrap();
    ok(&["reproduce", "chapter2", "--seeds", "1", "--out", o]);
    let again = rlscape(&["reproduce", "chapter2", "--seeds", "1", "--out", o]);
    assert_eq!(again.status.code(), Some(2));
    let err = String::from_utf8_lossy(&again.stderr);
    assert!(err.contains("--resume") && err.contains("--force"), "{err}");
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    let before = read(&out.join("table_2_1.md"));
    let f = rlscape(&[
        "reproduce",
        "chapter2",
        "--seeds",
        "1",
        "--force",
        "--out",
        o,
    ]);
    assert_eq!(f.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&f.stderr).contains("notes.txt"));
    assert_eq!(read(&out.join("table_2_1.md")), before, "nothing removed");
    std::fs::remove_file(out.join("notes.txt")).unwrap();
    ok(&[
        "reproduce",
        "chapter2",
        "--seeds",
        "1",
        "--force",
        "--out",
        o,
    ]);
    // the same chapter again, the same bytes
    assert_eq!(read(&out.join("table_2_1.md")), before);
    // --force replaces only this chapter's output
    let other = rlscape(&["reproduce", "chapter4", "--force", "--out", o]);
    assert_eq!(other.status.code(), Some(2));
    assert!(out.join("table_2_1.md").exists());
}
