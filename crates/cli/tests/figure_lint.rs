//! The figure lint's acceptance (issue 34): every SVG that chapter 4, the analyses of one of its
//! runs and a seed sweep of the chapter-2 cart-pole write passes the lint, with no excuse. The
//! settings are small (chapter 4's five seeds, an 11² return surface of two episodes a point,
//! 32 plants a size, 16 of the plan's 128 seeds); the figures are the kinds the full ones draw.

use std::path::Path;

#[allow(dead_code)] // the Slurm helpers serve other test files
mod common;
use common::ok;

fn path(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn chapter_4_its_analyses_and_a_seed_sweep_pass_the_figure_lint() {
    let t = tempfile::tempdir().unwrap();
    let ch4 = t.path().join("ch4");
    ok(&["reproduce", "chapter4", "--out", path(&ch4)]);
    let run = ch4.join("runs/ch4-adhdp-stabilizers.seed0/run");
    let an = t.path().join("analyses");
    for what in ["hessian", "stability", "geometry"] {
        ok(&[what, path(&run), "--out", path(&an.join(what))]);
    }
    let surface = an.join("surface");
    ok(&[
        "surface",
        path(&run),
        "--grid",
        "11",
        "--episodes",
        "2",
        "--out",
        path(&surface),
    ]);
    let robustness = an.join("robustness");
    ok(&[
        "robustness",
        path(&run),
        "--plants",
        "32",
        "--out",
        path(&robustness),
    ]);
    // plans/cartpole-seeds.toml with 16 seeds, its config by absolute path (the plan is read
    // from the temporary directory)
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let plan = std::fs::read_to_string(root.join("plans/cartpole-seeds.toml")).unwrap();
    let config = root
        .join("configs/ch2-adhdp-cartpole.toml")
        .canonicalize()
        .unwrap();
    let cut = plan
        .replace(
            "\"../configs/ch2-adhdp-cartpole.toml\"",
            &format!("{:?}", path(&config)),
        )
        .replace("end = 128", "end = 16");
    assert!(
        cut.contains(path(&config)) && cut.contains("end = 16"),
        "{cut}"
    );
    let plan = t.path().join("cartpole-seeds.toml");
    std::fs::write(&plan, cut).unwrap();
    let sweep = t.path().join("sweep");
    ok(&["sweep", path(&plan), "--out", path(&sweep)]);

    // every kind drawn: a contour, a return surface's row, the views, the sweep's scatters
    for f in [
        "runs/ch4-adhdp-stabilizers.seed0/landscape-critic-final-pca/contour.svg",
        "runs/ch4-adhdp-stabilizers.seed0/views/time_td_actor.svg",
    ] {
        assert!(ch4.join(f).exists(), "{f}");
    }
    assert!(surface.join("side_by_side.svg").exists());
    assert!(sweep
        .join("figures/basin_area_total-vs-jh-critic-final-pca.svg")
        .exists());
    let mut found = vec![];
    let mut files = 0;
    for dir in [&ch4, &an, &sweep] {
        files += count_svgs(dir);
        for (p, f) in figures::lint::lint_dir(dir).unwrap() {
            found.extend(f.into_iter().map(|x| format!("{}: {x}", p.display())));
        }
    }
    assert!(files > 100, "{files} figures");
    assert!(found.is_empty(), "{}", found.join("\n"));
}

fn count_svgs(dir: &Path) -> usize {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .map(|p| match p.is_dir() {
            true => count_svgs(&p),
            false => usize::from(p.extension().is_some_and(|x| x == "svg")),
        })
        .sum()
}
