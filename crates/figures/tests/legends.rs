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

#[test]
fn a_scatter_of_settings_and_outcomes_names_each_in_a_key_beside_it() {
    let d = tempfile::tempdir().unwrap();
    // an index over six decades (a basin's area), two settings, each with runs that failed
    let pts = |k: f64| -> Vec<(f64, f64)> {
        (0..6)
            .map(|i| (10f64.powi(i) * k, 0.1 * i as f64 + k))
            .collect()
    };
    let groups = [
        figures::Group {
            name: "ch2-adhdp-cartpole: succeeded (6)".into(),
            points: pts(1.0),
            colour: 0,
            hollow: false,
        },
        figures::Group {
            name: "ch2-adhdp-cartpole: failed (6)".into(),
            points: pts(2.0),
            colour: 0,
            hollow: true,
        },
        figures::Group {
            name: "ch2-adhdp-spacecraft: failed (6)".into(),
            points: pts(3.0),
            colour: 1,
            hollow: true,
        },
    ];
    figures::scatter_groups(
        &d.path().join("s"),
        "basin_area_total against J",
        "basin_area_total",
        "J",
        &groups,
    )
    .unwrap();
    let svg = svg_of(&d, "s");
    assert_eq!(
        lint_svg(&svg),
        vec![],
        "nothing off the canvas, over the data or untitled"
    );
    for g in &groups {
        assert!(svg.contains(&g.name), "{} in the key", g.name);
    }
    // six decades on a log axis: its ticks step by powers of ten, all in one notation (plain:
    // every label fits six characters; the old axis mixed "1000" and "1e5")
    assert!(
        svg.contains(">\n1000\n<") && svg.contains(">\n100000\n<") && !svg.contains(">\n1e5\n<"),
        "log ticks"
    );
    // rings for the failed, discs for the succeeded, in the plot and in the key
    let circles: Vec<&str> = svg.split("<circle").skip(1).collect();
    let rings = circles
        .iter()
        .filter(|c| c.contains("fill=\"none\""))
        .count();
    assert_eq!((circles.len() - rings, rings), (6 + 1, 12 + 2));
}

fn texts(svg: &str) -> Vec<String> {
    svg.split("<text")
        .skip(1)
        .filter_map(|t| {
            Some(
                t.split_once('>')?
                    .1
                    .split_once("</text>")?
                    .0
                    .trim()
                    .to_string(),
            )
        })
        .collect()
}

fn panel(title: &str, log_y: bool, series: Vec<(&str, Vec<(f64, f64)>)>) -> Panel {
    Panel {
        title: title.into(),
        y_label: "y".into(),
        series: series
            .into_iter()
            .map(|(n, p)| Series {
                name: n.into(),
                points: p,
            })
            .collect(),
        log_y,
    }
}

#[test]
fn a_saturated_signals_ticks_are_short_and_a_log_axis_within_a_decade_is_linear() {
    let d = tempfile::tempdir().unwrap();
    // a saturated actor: 0.5 with 1e-12 noise (its ticks read 0.499999999994, … before)
    let flat: Vec<(f64, f64)> = (0..200)
        .map(|i| (i as f64, 0.5 - 1e-12 * (i % 7) as f64))
        .collect();
    // a norm from 8 to 30: less than a decade (a log axis showed the single label "10")
    let norm: Vec<(f64, f64)> = (0..200)
        .map(|i| (i as f64, 8.0 + 22.0 * i as f64 / 199.0))
        .collect();
    figures::panels(
        &d.path().join("p"),
        "Saturated",
        "t",
        &[
            panel("u", false, vec![("u", flat)]),
            panel("‖w‖", true, vec![("‖w‖", norm)]),
        ],
    )
    .unwrap();
    let svg = svg_of(&d, "p");
    assert_eq!(lint_svg(&svg), vec![]);
    let ticks: Vec<String> = texts(&svg)
        .into_iter()
        .filter(|t| t.parse::<f64>().is_ok())
        .collect();
    assert!(ticks.iter().all(|t| t.len() <= 7), "{ticks:?}");
    for v in ["10", "15", "20", "25", "30"] {
        assert!(ticks.iter().any(|t| t == v), "{v} in {ticks:?}");
    }
}

#[test]
fn a_name_across_panels_keeps_its_colour_and_each_panel_names_its_lines() {
    let d = tempfile::tempdir().unwrap();
    let line = |a: f64| -> Vec<(f64, f64)> { (0..50).map(|i| (i as f64, a + i as f64)).collect() };
    figures::panels(
        &d.path().join("p"),
        "Norms by case",
        "step",
        &[
            panel(
                "case 1",
                false,
                vec![
                    ("basic", line(0.0)),
                    ("basic", line(5.0)),
                    ("target", line(9.0)),
                ],
            ),
            panel("case 2", false, vec![("target", line(1.0))]),
        ],
    )
    .unwrap();
    let svg = svg_of(&d, "p");
    assert_eq!(lint_svg(&svg), vec![]);
    // one legend entry per name and panel: basic, target above; target below
    let t = texts(&svg);
    assert_eq!(t.iter().filter(|x| *x == "basic").count(), 1, "{t:?}");
    assert_eq!(t.iter().filter(|x| *x == "target").count(), 2, "{t:?}");
    // "target" is the second colour in both panels (#FF7F0E), "basic" the first
    let wide: Vec<&str> = svg
        .split("<polyline")
        .skip(1)
        .filter(|p| p.contains("stroke-width=\"2\""))
        .map(|p| {
            p.split("stroke=\"")
                .nth(1)
                .unwrap()
                .split('"')
                .next()
                .unwrap()
        })
        .collect();
    assert_eq!(
        wide,
        ["#1F77B4", "#1F77B4", "#FF7F0E", "#FF7F0E"],
        "{wide:?}"
    );
}

#[test]
fn a_title_too_long_for_one_line_is_broken_in_two_and_fits() {
    let d = tempfile::tempdir().unwrap();
    let title = "Robustness of the final policy: 256 plants a size (principal moments ±x %, axes turned up to x % of 90°)";
    let line: Vec<(f64, f64)> = (0..20).map(|i| (i as f64, i as f64)).collect();
    figures::panels(
        &d.path().join("p"),
        title,
        "x",
        &[panel("J", false, vec![("J", line)])],
    )
    .unwrap();
    let svg = svg_of(&d, "p");
    assert_eq!(lint_svg(&svg), vec![], "nothing off the canvas");
    let t = texts(&svg);
    assert!(
        t.contains(&"Robustness of the final policy: 256 plants a size".to_string()),
        "{t:?}"
    );
    assert!(
        t.contains(&"(principal moments ±x %, axes turned up to x % of 90°)".to_string()),
        "{t:?}"
    );
}

#[test]
fn a_contours_legend_covers_neither_the_basin_edge_nor_the_path() {
    let d = tempfile::tempdir().unwrap();
    // a bowl around (0.6, 0.6): its basin edge a small ring in the upper right, where no path
    // point is (the legend went there, judged by the path alone); the path in the lower left
    let g: Vec<f64> = (0..41).map(|i| -1.0 + i as f64 / 20.0).collect();
    let loss: Vec<Vec<f64>> = g
        .iter()
        .map(|a| {
            g.iter()
                .map(|b| (a - 0.6).powi(2) + (b - 0.6).powi(2))
                .collect()
        })
        .collect();
    let surface = figures::Surface {
        alpha: &g,
        beta: &g,
        loss: &loss,
    };
    let path: Vec<figures::PathPoint> = (0..12)
        .map(|k| figures::PathPoint {
            alpha: -0.9 + 0.03 * k as f64,
            beta: -0.9 + 0.02 * k as f64,
            off_plane: false,
        })
        .collect();
    let marks = figures::ContourMarks {
        value: "loss",
        off_plane: "far from plane",
        basin: Some((0.09, 0.25)),
        epsilon: None,
        levels: None,
        points: None,
        axes: None,
    };
    figures::contour_2d_with(&d.path().join("c"), "Bowl", &surface, &path, &marks).unwrap();
    let svg = svg_of(&d, "c");
    assert!(svg.contains("basin edge"), "the edge is drawn and named");
    assert_eq!(legend_findings(&svg), Vec::<String>::new());
}

#[test]
fn the_gallery_of_every_kind_passes_the_lint() {
    let d = tempfile::tempdir().unwrap();
    figures::gallery::gallery(d.path()).unwrap();
    let kinds = std::fs::read_dir(d.path())
        .unwrap()
        .filter(|e| {
            e.as_ref()
                .unwrap()
                .path()
                .extension()
                .is_some_and(|x| x == "svg")
        })
        .count();
    assert!(kinds >= 9, "one of each kind: {kinds}");
    let found: Vec<String> = figures::lint::lint_dir(d.path())
        .unwrap()
        .into_iter()
        .flat_map(|(p, f)| f.into_iter().map(move |x| format!("{}: {x}", p.display())))
        .collect();
    assert!(found.is_empty(), "{}", found.join("\n"));
}

/// A bowl on ±1 and a path that sweeps the plane row by row, 0.1 apart (about 30 px), its
/// fourth row off the plane: no spot of the plot holds the legend's seven entries clear of it
/// (it was drawn over the path).
fn swept() -> (Vec<f64>, Vec<Vec<f64>>, Vec<figures::PathPoint>) {
    let g: Vec<f64> = (0..21).map(|i| -1.0 + i as f64 / 10.0).collect();
    let loss: Vec<Vec<f64>> = g
        .iter()
        .map(|a| g.iter().map(|b| a * a + b * b).collect())
        .collect();
    let path: Vec<figures::PathPoint> = (0..21)
        .flat_map(|row| {
            let b = -1.0 + row as f64 / 10.0;
            let ends = if row % 2 == 0 {
                [-1.0, 1.0]
            } else {
                [1.0, -1.0]
            };
            ends.map(|a| figures::PathPoint {
                alpha: a,
                beta: b,
                off_plane: row == 3,
            })
        })
        .collect();
    (g, loss, path)
}

const SWEPT_MARKS: figures::ContourMarks<'static> = figures::ContourMarks {
    value: "loss",
    off_plane: "far from plane",
    basin: Some((0.5, 0.25)),
    epsilon: Some(0.1),
    levels: None,
    points: None,
    axes: None,
};

fn attr(tag: &str, name: &str) -> f64 {
    let key = format!(" {name}=\"");
    let i = tag.find(&key).unwrap() + key.len();
    tag[i..].split('"').next().unwrap().parse().unwrap()
}

/// The legends' boxes (x, width) of an SVG.
fn legend_boxes(svg: &str) -> Vec<(f64, f64)> {
    svg.split("<rect")
        .skip(1)
        .filter(|r| r.contains("opacity=\"0.9\" fill=\"#FFFFFF\""))
        .map(|r| (attr(r, "x"), attr(r, "width")))
        .collect()
}

#[test]
fn a_contour_with_no_free_spot_has_its_legend_beside_the_plot() {
    let d = tempfile::tempdir().unwrap();
    let (g, loss, path) = swept();
    let surface = figures::Surface {
        alpha: &g,
        beta: &g,
        loss: &loss,
    };
    figures::contour_2d_with(&d.path().join("c"), "Swept", &surface, &path, &SWEPT_MARKS).unwrap();
    let svg = svg_of(&d, "c");
    assert!(svg.contains("basin edge") && svg.contains("far from plane"));
    assert_eq!(lint_svg(&svg), vec![]);
    // the legend's box starts right of every cell of the field
    let rects: Vec<&str> = svg.split("<rect").skip(1).collect();
    let field_right = rects
        .iter()
        .filter(|r| r.contains("opacity=\"1\"") && !r.contains("fill=\"none\""))
        .map(|r| attr(r, "x") + attr(r, "width"))
        .filter(|&x| x < 800.0) // the colour bar's cells lie right of the legend
        .fold(0.0, f64::max);
    let boxes = legend_boxes(&svg);
    assert_eq!(boxes.len(), 1);
    assert!(
        boxes[0].0 >= field_right,
        "{boxes:?}, the field to {field_right}"
    );
}

#[test]
fn contours_side_by_side_keep_each_legend_in_its_own_panel() {
    let d = tempfile::tempdir().unwrap();
    let (g, loss, path) = swept();
    let frame = |title: &str, path: Vec<figures::PathPoint>| figures::ContourFrame {
        title: title.into(),
        surface: figures::Surface {
            alpha: &g,
            beta: &g,
            loss: &loss,
        },
        path,
        marks: SWEPT_MARKS,
    };
    // the swept path (its legend beside the plot, the widest of the row), then a short one
    let frames = [
        frame("Swept", path.clone()),
        frame("Short", path[..3].to_vec()),
        frame("Swept again", path),
    ];
    figures::contour_row(&d.path().join("row"), "Three planes", &frames).unwrap();
    let svg = svg_of(&d, "row");
    assert_eq!(lint_svg(&svg), vec![]);
    let boxes = legend_boxes(&svg);
    assert_eq!(boxes.len(), 3);
    for (k, (x, w)) in boxes.into_iter().enumerate() {
        let cell = 1000.0 * k as f64..1000.0 * (k + 1) as f64;
        assert!(
            cell.contains(&x) && cell.contains(&(x + w)),
            "panel {k}: {x} + {w}"
        );
    }
}

#[test]
fn a_return_surfaces_path_says_its_heights_are_the_snapshots_own_returns() {
    let d = tempfile::tempdir().unwrap();
    let (g, loss, _) = swept();
    let surface = figures::Surface {
        alpha: &g,
        beta: &g,
        loss: &loss,
    };
    let path = [(-0.5, -0.5, 1.5), (0.0, 0.0, 0.2)];
    figures::surface_3d_of(&d.path().join("r"), "Returns", &surface, &path, "return").unwrap();
    let t = texts(&svg_of(&d, "r"));
    assert!(
        t.contains(&"path, at each snapshot&apos;s own return".to_string()),
        "{t:?}"
    );
    assert!(!t.iter().any(|x| x.contains("plane&apos;s loss")), "{t:?}");
    // a loss surface's path lies on the plane's loss
    figures::surface_3d_with(&d.path().join("l"), "Loss", &surface, &path, false).unwrap();
    let t = texts(&svg_of(&d, "l"));
    assert!(
        t.contains(&"path, at the plane&apos;s loss".to_string()),
        "{t:?}"
    );
}
