//! Legends hide no data (issue 34), judged by the figure lint on the SVG: bars that fill the
//! upper left, where the legend used to go, and panels whose lines pass through every corner.

use figures::lint::lint_svg;
use figures::{Panel, Series};

fn svg_of(dir: &tempfile::TempDir, name: &str) -> String {
    std::fs::read_to_string(dir.path().join(format!("{name}.svg"))).unwrap()
}

fn legend_findings(svg: &str) -> Vec<String> {
    lint_svg(svg)
        .into_iter()
        .filter(|f| f.rule == "legend-over-data")
        .map(|f| f.to_string())
        .collect()
}

#[test]
fn a_bar_charts_legend_covers_no_bar() {
    let d = tempfile::tempdir().unwrap();
    // returns near their maximum from the first episode on: the bars fill the whole width up
    // to the top, so no corner of the plot is free until room is made above them
    let values: Vec<f64> = (0..80).map(|i| 95.0 + (i % 5) as f64).collect();
    figures::per_episode_bars(&d.path().join("r"), "Return per episode", "return", &values)
        .unwrap();
    let svg = svg_of(&d, "r");
    assert!(svg.contains("running mean"), "the legend is drawn");
    assert_eq!(legend_findings(&svg), Vec::<String>::new());
    // a fraction per episode: the same
    let f: Vec<f64> = (0..60).map(|i| 0.9 + 0.02 * (i % 5) as f64).collect();
    figures::fraction_per_episode_bars(&d.path().join("f"), "Saturation", "share", &f).unwrap();
    assert_eq!(legend_findings(&svg_of(&d, "f")), Vec::<String>::new());
}

#[test]
fn a_panels_legend_covers_no_line() {
    let d = tempfile::tempdir().unwrap();
    // two series that sweep the whole panel, corners included (a damped oscillation and its
    // mirror): no spot of the plot is free
    let n = 400;
    let wave = |s: f64| -> Vec<(f64, f64)> {
        (0..n)
            .map(|i| {
                let t = i as f64 / n as f64;
                (t, s * (t * 40.0).cos())
            })
            .collect()
    };
    let panel = Panel {
        title: "q".into(),
        y_label: "q".into(),
        series: vec![
            Series {
                name: "q₀".into(),
                points: wave(1.0),
            },
            Series {
                name: "q₁".into(),
                points: wave(-1.0),
            },
        ],
        log_y: false,
    };
    figures::panels(&d.path().join("p"), "Attitude", "t [s]", &[panel]).unwrap();
    let svg = svg_of(&d, "p");
    assert!(
        svg.contains("q₀") && svg.contains("q₁"),
        "the legend is drawn"
    );
    assert_eq!(legend_findings(&svg), Vec::<String>::new());
}
