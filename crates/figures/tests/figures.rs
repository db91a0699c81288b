//! Every figure kind writes a well-formed PNG of the announced size and an SVG whose text and
//! shapes say what was drawn; bad input (NaN, inf, empty) draws a figure instead of panicking.

mod common;

use common::{bowl_grid, count, frame, outputs, spiral, stem};
use figures::{FigureError, Panel, PathPoint, Series, Surface};
use std::path::Path;

fn series(name: &str, points: Vec<(f64, f64)>) -> Series {
    Series {
        name: name.into(),
        points,
    }
}

fn curve(f: impl Fn(f64) -> f64) -> Vec<(f64, f64)> {
    (0..200).map(|i| (i as f64, f(i as f64))).collect()
}

#[test]
fn panels_draw_every_panel_series_and_label() {
    let dir = tempfile::tempdir().unwrap();
    let panels = [
        Panel {
            title: "critic loss".into(),
            y_label: "squared TD error".into(),
            series: vec![series("critic", curve(|t| (-t / 50.0).exp() + 1e-4))],
            log_y: true,
        },
        Panel {
            title: "dJ/du".into(),
            y_label: "gradient".into(),
            series: vec![
                series("left", curve(f64::sin)),
                series("right", curve(f64::cos)),
            ],
            log_y: false,
        },
        Panel {
            title: "reward".into(),
            y_label: "r".into(),
            series: vec![series("reward", curve(|t| t / 200.0))],
            log_y: false,
        },
    ];
    let s = stem(&dir, "training");
    figures::panels(&s, "Training curves", "step", &panels).unwrap();
    let (size, svg) = outputs(&s, "Training curves");
    assert_eq!(size, (1000, 820));
    for text in [
        "critic loss",
        "squared TD error",
        "dJ/du",
        "gradient",
        "reward",
        "step",
    ] {
        assert!(svg.contains(text), "missing {text:?}");
    }
    // a legend only where a panel has more than one series
    assert!(svg.contains("left") && svg.contains("right"));
    assert!(
        !svg.contains(">\ncritic\n<"),
        "single-series panel has no legend"
    );
    assert!(!svg.contains("no finite data"));
    // one polyline per series plus their legend samples, among the grid lines
    assert!(count(&svg, "<polyline") >= 4 + 2);
}

#[test]
fn panels_survive_non_finite_empty_and_constant_input() {
    let dir = tempfile::tempdir().unwrap();
    let (nan, inf) = (f64::NAN, f64::INFINITY);
    let panels = [
        Panel {
            title: "nothing".into(),
            y_label: "y".into(),
            series: vec![],
            log_y: false,
        },
        Panel {
            title: "holes".into(),
            y_label: "y".into(),
            series: vec![
                series(
                    "const",
                    vec![(0.0, 2.0), (1.0, 2.0), (2.0, nan), (3.0, 2.0), (inf, 1.0)],
                ),
                series("empty", vec![]),
            ],
            log_y: false,
        },
        Panel {
            title: "log of non-positive".into(),
            y_label: "y".into(),
            series: vec![series("neg", vec![(0.0, -1.0), (1.0, 0.0), (2.0, -inf)])],
            log_y: true,
        },
    ];
    let s = stem(&dir, "edge");
    figures::panels(&s, "Edge panels", "x", &panels).unwrap();
    let (size, svg) = outputs(&s, "Edge panels");
    assert_eq!(size, (1000, 820));
    assert_eq!(
        count(&svg, "no finite data"),
        2,
        "the empty and the all-non-positive log panel"
    );

    let s = stem(&dir, "none");
    figures::panels(&s, "No panels", "x", &[]).unwrap();
    assert!(outputs(&s, "No panels").1.contains("no finite data"));
}

#[test]
fn surface_draws_one_quad_per_finite_cell() {
    let dir = tempfile::tempdir().unwrap();
    let (g, mut loss) = bowl_grid(11);
    let s = stem(&dir, "surface");
    figures::surface_3d(
        &s,
        "Loss surface",
        &Surface {
            alpha: &g,
            beta: &g,
            loss: &loss,
        },
    )
    .unwrap();
    let (size, full) = outputs(&s, "Loss surface");
    assert_eq!(size, (1000, 750));
    for axis in ["α", "β", "loss"] {
        assert!(full.contains(&format!(">\n{axis}\n<")), "axis name {axis}");
    }

    // a non-finite interior node removes exactly the four cells around it
    loss[5][5] = f64::NAN;
    loss[0][0] = f64::INFINITY; // and a corner node its one cell
    let s = stem(&dir, "holes");
    figures::surface_3d(
        &s,
        "Holes",
        &Surface {
            alpha: &g,
            beta: &g,
            loss: &loss,
        },
    )
    .unwrap();
    let (_, holes) = outputs(&s, "Holes");
    assert_eq!(count(&full, "<polygon") - count(&holes, "<polygon"), 5);
    assert!(count(&full, "<polygon") >= 100);
}

#[test]
fn surface_without_finite_cells_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let g = [0.0, 1.0];
    let loss = vec![vec![f64::NAN; 2]; 2];
    for (name, surface) in [
        (
            "nan",
            Surface {
                alpha: &g,
                beta: &g,
                loss: &loss,
            },
        ),
        (
            "empty",
            Surface {
                alpha: &[],
                beta: &[],
                loss: &[],
            },
        ),
        (
            "ragged",
            Surface {
                alpha: &g,
                beta: &[0.0, 1.0, 2.0],
                loss: &[vec![1.0], vec![]],
            },
        ),
    ] {
        let s = stem(&dir, name);
        figures::surface_3d(&s, name, &surface).unwrap();
        assert!(outputs(&s, name).1.contains("no finite data"), "{name}");
    }
}

#[test]
fn contour_of_a_bowl_has_isolines_path_and_legend() {
    let dir = tempfile::tempdir().unwrap();
    let (g, loss) = bowl_grid(21);
    let surface = Surface {
        alpha: &g,
        beta: &g,
        loss: &loss,
    };
    let s = stem(&dir, "contour");
    figures::contour_2d(&s, "Bowl contour", &surface, &spiral(30)).unwrap();
    let (size, svg) = outputs(&s, "Bowl contour");
    assert_eq!(size, (1000, 750));
    for text in [
        "α (δ",
        "β (η",
        "path",
        "start",
        "middle",
        "end",
        "far from plane",
        "loss",
    ] {
        assert!(svg.contains(text), "missing {text:?}");
    }
    // isolines are the translucent black 1-px polylines: 15 closed rings of many segments
    let isolines = count(
        &svg,
        r##"opacity="0.45" stroke="#000000" stroke-width="1""##,
    );
    assert!(isolines >= 15 * 12, "{isolines} isoline segments");
    // filled: many band rectangles, and the colour bar labels 17 bounds from 0 to 2, all with
    // the same decimals
    assert!(count(&svg, "<rect") > 500);
    assert!(svg.contains(">\n0.00\n<") && svg.contains(">\n2.00\n<"));

    let on_plane: Vec<PathPoint> = spiral(30)
        .into_iter()
        .map(|p| PathPoint {
            off_plane: false,
            ..p
        })
        .collect();
    let s = stem(&dir, "on_plane");
    figures::contour_2d(&s, "On plane", &surface, &on_plane).unwrap();
    assert!(!outputs(&s, "On plane").1.contains("far from plane"));
}

#[test]
fn contour_survives_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let (nan, inf) = (f64::NAN, f64::INFINITY);
    let g = [0.0, 1.0, 2.0];
    let nans = vec![vec![nan; 3]; 3];
    let mixed = vec![
        vec![1.0, nan, 3.0],
        vec![inf, 2.0, -inf],
        vec![0.5, 1.5, nan],
    ];
    let flat = vec![vec![4.0; 3]; 3];
    let bad_path = [nan, 0.5, inf].map(|a| PathPoint {
        alpha: a,
        beta: 1.0,
        off_plane: a.is_nan(),
    });
    let cases = [
        (
            "all_nan",
            Surface {
                alpha: &g,
                beta: &g,
                loss: &nans,
            },
            &bad_path[..],
            true,
        ),
        (
            "mixed",
            Surface {
                alpha: &g,
                beta: &g,
                loss: &mixed,
            },
            &bad_path[..],
            false,
        ),
        (
            "flat",
            Surface {
                alpha: &g,
                beta: &g,
                loss: &flat,
            },
            &[][..],
            false,
        ),
        (
            "empty",
            Surface {
                alpha: &[],
                beta: &[],
                loss: &[],
            },
            &[][..],
            true,
        ),
        (
            "row",
            Surface {
                alpha: &[1.0],
                beta: &g,
                loss: &flat[..1],
            },
            &[][..],
            false,
        ),
    ];
    for (name, surface, path, note) in cases {
        let s = stem(&dir, name);
        figures::contour_2d(&s, name, &surface, path).unwrap();
        assert_eq!(
            outputs(&s, name).1.contains("no finite data"),
            note,
            "{name}"
        );
    }
}

#[test]
fn bars_draw_one_rectangle_per_finite_episode() {
    let dir = tempfile::tempdir().unwrap();
    let values: Vec<f64> = (0..300).map(|e| (e % 37) as f64 * 10.0).collect();
    let s = stem(&dir, "bars");
    figures::per_episode_bars(&s, "Steps per episode", "steps balanced", &values).unwrap();
    let (size, full) = outputs(&s, "Steps per episode");
    assert_eq!(size, (1000, 600));
    assert!(full.contains("episode") && full.contains("steps balanced"));
    assert!(full.contains("running mean"));

    let mut holes = values.clone();
    holes[3] = f64::NAN;
    holes[100] = f64::NEG_INFINITY;
    let s = stem(&dir, "holes");
    figures::per_episode_bars(&s, "Holes", "steps", &holes).unwrap();
    let (_, svg) = outputs(&s, "Holes");
    assert_eq!(count(&full, "<rect") - count(&svg, "<rect"), 2);
    assert!(count(&full, "<rect") > 300);

    for (name, values) in [("none", vec![]), ("nan", vec![f64::NAN, f64::INFINITY])] {
        let s = stem(&dir, name);
        figures::per_episode_bars(&s, name, "steps", &values).unwrap();
        assert!(outputs(&s, name).1.contains("no finite data"), "{name}");
    }
}

#[test]
fn extreme_finite_values_do_not_overflow_the_axes() {
    let dir = tempfile::tempdir().unwrap();
    // up to 1e300 is drawn, larger magnitudes are skipped like infinities
    let (big, tiny) = (1e300, 1e-100);
    let wide = vec![(0.0, big), (1.0, -big), (big, 0.0), (2.0, f64::MAX)];
    let panels = [
        Panel {
            title: "wide".into(),
            y_label: "y".into(),
            series: vec![series("w", wide)],
            log_y: false,
        },
        Panel {
            title: "log wide".into(),
            y_label: "y".into(),
            series: vec![series("l", vec![(0.0, 1e100), (1.0, tiny), (2.0, big)])],
            log_y: true,
        },
        Panel {
            title: "log constant".into(),
            y_label: "y".into(),
            series: vec![series("c", vec![(0.0, big), (1.0, big)])],
            log_y: true,
        },
    ];
    figures::panels(&stem(&dir, "panels"), "Extremes", "x", &panels).unwrap();
    let (_, svg) = outputs(&stem(&dir, "panels"), "Extremes");
    let labels: Vec<&str> = svg
        .split("<text")
        .skip(1)
        .filter_map(|t| t.lines().nth(1))
        .collect();
    // (in the axis's one format: every label with the shared exponent)
    assert!(
        labels.contains(&"1.0e300") && labels.contains(&"-1.0e300"),
        "{labels:?}"
    );
    // the log axis spans 200 decades with exponent labels, none of them collapsed to "0"
    let exps = labels
        .iter()
        .filter(|l| l.starts_with("1e") && l[2..].parse::<i32>().is_ok());
    assert!(exps.count() >= 3, "{labels:?}");
    assert_eq!(
        count(&svg, "no finite data"),
        1,
        "1e300 is beyond the log axis limit"
    );
    figures::per_episode_bars(&stem(&dir, "bars"), "Extremes", "y", &[big, -big]).unwrap();
    let g = [-big, big];
    let loss = vec![vec![big, -big], vec![0.0, big]];
    let surface = Surface {
        alpha: &g,
        beta: &g,
        loss: &loss,
    };
    let path = [PathPoint {
        alpha: big,
        beta: -big,
        off_plane: true,
    }];
    figures::contour_2d(&stem(&dir, "contour"), "Extremes", &surface, &path).unwrap();
    figures::surface_3d(&stem(&dir, "surface"), "Extremes", &surface).unwrap();
}

#[test]
fn write_failure_names_the_path_and_leaves_nothing_behind() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("blocker"), "a file, not a directory").unwrap();
    let s = dir.path().join("blocker").join("fig");
    match figures::per_episode_bars(&s, "t", "y", &[1.0]) {
        Err(FigureError::Write { path, message }) => {
            assert!(path.ends_with("fig.png"), "{path}");
            assert!(!message.is_empty());
        }
        Ok(()) => panic!("writing below a file succeeded"),
    }
    let left: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
    assert_eq!(left.len(), 1, "only the blocker file");
}

#[test]
fn stems_keep_their_dots_and_missing_directories_are_created() {
    let dir = tempfile::tempdir().unwrap();
    let s = dir.path().join("nested/run.v1");
    figures::per_episode_bars(&s, "Dots", "y", &[1.0, 2.0]).unwrap();
    outputs(&s, "Dots");
    // rewriting replaces the files
    figures::per_episode_bars(&s, "Again", "y", &[1.0]).unwrap();
    outputs(&s, "Again");
}

/// The stroke colours of the SVG's polylines of the given width, in drawing order.
fn strokes(svg: &str, width: u32) -> Vec<(u8, u8, u8)> {
    let width = format!(r#"stroke-width="{width}""#);
    svg.split("<polyline")
        .skip(1)
        .filter(|p| p.split("/>").next().unwrap().contains(&width))
        .map(|p| {
            let hex = &p[p.find(r##"stroke="#"##).unwrap() + 9..][..6];
            let byte = |i: usize| u8::from_str_radix(&hex[i..i + 2], 16).unwrap();
            (byte(0), byte(2), byte(4))
        })
        .collect()
}

fn has_text(svg: &str, text: &str) -> bool {
    svg.contains(&format!(">\n{text}\n<"))
}

fn helix(n: usize) -> Vec<[f64; 3]> {
    (0..n)
        .map(|k| {
            let t = k as f64 / 10.0;
            [t, t.cos(), t.sin() * (1.0 + t / 10.0)]
        })
        .collect()
}

#[test]
fn line_3d_runs_dark_to_yellow_with_start_and_end() {
    let dir = tempfile::tempdir().unwrap();
    let s = stem(&dir, "line");
    let labels = ["time", "windowed mean |TD|", "actor PC1"];
    figures::line_3d(&s, "Trajectory", labels, &helix(500)).unwrap();
    let (size, svg) = outputs(&s, "Trajectory");
    assert_eq!(size, (1000, 750));
    for text in labels.into_iter().chain(["start", "end"]) {
        assert!(has_text(&svg, text), "missing {text:?}");
    }
    assert!(!svg.contains("no finite data"));
    // the curve in many colour steps (plus its floor shadow, 1 px), viridis from start to end
    let curve = strokes(&svg, 2);
    assert!(curve.len() >= 50, "{} pieces", curve.len());
    let (first, last) = (curve[0], curve[curve.len() - 1]);
    assert!(
        first.2 > first.1 && first.0 < 100,
        "dark purple start {first:?}"
    );
    assert!(
        last.0 > 200 && last.1 > 200 && last.2 < 100,
        "yellow end {last:?}"
    );
    let mut distinct = curve.clone();
    distinct.dedup();
    assert_eq!(distinct.len(), curve.len(), "each piece its own colour");
    assert!(strokes(&svg, 1).len() >= curve.len(), "the shadow");
}

#[test]
fn line_3d_survives_gaps_and_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let (nan, inf) = (f64::NAN, f64::INFINITY);
    let mut holed = helix(200);
    holed[50][1] = nan;
    holed[120][2] = -inf;
    holed[0] = [nan; 3];
    let cases: [(&str, Vec<[f64; 3]>, bool); 5] = [
        ("holed", holed, false),
        ("empty", vec![], true),
        ("nan", vec![[nan, 0.0, 1.0], [inf; 3]], true),
        ("one", vec![[1.0, 2.0, 3.0]], false),
        ("flat", vec![[1.0, 2.0, 3.0]; 4], false),
    ];
    for (name, points, note) in cases {
        let s = stem(&dir, name);
        figures::line_3d(&s, name, ["x", "y", "z"], &points).unwrap();
        let (size, svg) = outputs(&s, name);
        assert_eq!(size, (1000, 750));
        assert_eq!(svg.contains("no finite data"), note, "{name}");
        if !note {
            assert!(has_text(&svg, "start"), "{name}");
            assert_eq!(has_text(&svg, "end"), name != "one", "{name}");
        }
    }
}

/// `n` points on a grid (distinct pixels), coloured by their index.
fn grid_points(n: usize, columns: usize) -> Vec<[f64; 3]> {
    (0..n)
        .map(|i| [(i % columns) as f64, (1 + i / columns) as f64, i as f64])
        .collect()
}

#[test]
fn scatter_2d_draws_one_disc_per_finite_point() {
    let dir = tempfile::tempdir().unwrap();
    let mut points = grid_points(600, 30);
    let (nan, inf) = (f64::NAN, f64::INFINITY);
    points[3][0] = nan;
    points[10][1] = inf;
    points[20][2] = -inf; // no colour: skipped too
    points[30][1] = 1e301;
    let s = stem(&dir, "scatter");
    figures::scatter_2d(
        &s,
        "State PC1 vs TD",
        "state PC1",
        "|TD|",
        "step",
        &points,
        false,
    )
    .unwrap();
    let (size, svg) = outputs(&s, "State PC1 vs TD");
    assert_eq!(size, (1000, 750));
    for text in ["state PC1", "|TD|", "step"] {
        assert!(has_text(&svg, text), "missing {text:?}");
    }
    assert_eq!(count(&svg, "<circle"), 600 - 4);
    assert!(!svg.contains("no finite data") && !svg.contains("SVG shows"));

    // a log y axis also drops what it cannot show
    points[40][1] = 0.0;
    points[41][1] = -2.0;
    points[42][1] = 1e-120;
    let s = stem(&dir, "log");
    figures::scatter_2d(&s, "Log", "x", "y", "c", &points, true).unwrap();
    let (_, svg) = outputs(&s, "Log");
    assert_eq!(count(&svg, "<circle"), 600 - 7);
    assert!(has_text(&svg, "10") || has_text(&svg, "1"), "decade labels");
}

#[test]
fn scatter_2d_thins_only_a_large_svg_and_drops_covered_discs() {
    let dir = tempfile::tempdir().unwrap();
    let points = grid_points(25_000, 250);
    let s = stem(&dir, "large");
    let started = std::time::Instant::now();
    figures::scatter_2d(&s, "Large", "x", "y", "c", &points, false).unwrap();
    let took = started.elapsed();
    let (size, svg) = outputs(&s, "Large");
    assert_eq!(size, (1000, 750));
    assert_eq!(count(&svg, "<circle"), 20_000);
    assert!(svg.contains("SVG shows 20000 of 25000 points"));
    assert!(svg.len() < 3_000_000, "{} bytes", svg.len());
    assert!(took.as_secs_f64() < 20.0, "{took:?}");

    // identical points in one colour are one disc; distinct colours stay
    let mut same = vec![[1.0, 1.0, 5.0]; 100];
    same.push([1.0, 1.0, 7.0]);
    let s = stem(&dir, "same");
    figures::scatter_2d(&s, "Same", "x", "y", "c", &same, false).unwrap();
    assert_eq!(count(&outputs(&s, "Same").1, "<circle"), 2);
}

#[test]
fn scatter_survives_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let (nan, inf) = (f64::NAN, f64::INFINITY);
    for (name, points, log_y, discs) in [
        ("empty", vec![], false, 0),
        ("nan", vec![[nan, 1.0, 1.0], [1.0, inf, 1.0]], false, 0),
        (
            "nonpositive_log",
            vec![[1.0, 0.0, 1.0], [2.0, -1.0, 1.0]],
            true,
            0,
        ),
        ("one", vec![[1.0, 2.0, 3.0]], true, 1),
        (
            "extreme",
            vec![[1e300, -1e300, 0.0], [-1e300, 1e300, 1e300]],
            false,
            2,
        ),
    ] {
        let s = stem(&dir, name);
        figures::scatter_2d(&s, name, "x", "y", "c", &points, log_y).unwrap();
        let (_, svg) = outputs(&s, name);
        assert_eq!(count(&svg, "<circle"), discs, "{name}");
        assert_eq!(svg.contains("no finite data"), discs == 0, "{name}");

        let s = stem(&dir, &format!("{name}_3d"));
        let in_3d: Vec<[f64; 4]> = points.iter().map(|p| [p[0], p[1], p[2], p[2]]).collect();
        figures::scatter_3d(&s, name, ["x", "y", "z"], "c", &in_3d).unwrap();
        let (_, svg) = outputs(&s, &format!(">\n{name}\n<"));
        let finite = in_3d
            .iter()
            .filter(|p| p.iter().all(|v| v.is_finite()))
            .count();
        assert_eq!(count(&svg, "<circle"), finite, "{name} 3d");
        assert_eq!(svg.contains("no finite data"), finite == 0, "{name} 3d");
    }
    let s = stem(&dir, "line_extreme");
    figures::line_3d(&s, "Extreme", ["x", "y", "z"], &[[1e300; 3], [-1e300; 3]]).unwrap();
}

#[test]
fn scatter_3d_draws_one_disc_per_finite_point() {
    let dir = tempfile::tempdir().unwrap();
    let mut points: Vec<[f64; 4]> = (0..400)
        .map(|i| {
            let (a, b, c) = ((i % 8) as f64, ((i / 8) % 8) as f64, (i / 64) as f64);
            [a, b, c, a + b + c]
        })
        .collect();
    points[5][3] = f64::NAN;
    points[6][2] = f64::INFINITY;
    let s = stem(&dir, "scatter3d");
    let labels = ["PC1", "PC2", "PC3"];
    figures::scatter_3d(&s, "States", labels, "|TD|", &points).unwrap();
    let (size, svg) = outputs(&s, "States");
    assert_eq!(size, (1000, 750));
    for text in labels.into_iter().chain(["|TD|"]) {
        assert!(has_text(&svg, text), "missing {text:?}");
    }
    assert_eq!(count(&svg, "<circle"), 400 - 2);
    assert!(!svg.contains("no finite data"));
}

/// Saturation is a fraction: its bars stand on a [0, 1] axis even when every value is small;
/// the same values as plain bars get an axis fitted to them.
#[test]
fn fraction_bars_span_zero_to_one() {
    let dir = tempfile::tempdir().unwrap();
    let values = [0.1, 0.3, 0.2, 0.25];
    // the y axis's tick labels: the right-aligned numbers
    let ticks = |svg: &str| -> Vec<f64> {
        svg.split("<text ")
            .filter(|t| t.contains(r#"text-anchor="end""#))
            .filter_map(|t| t.split_once(">\n").and_then(|p| p.1.split_once("\n<")))
            .filter_map(|p| p.0.parse::<f64>().ok())
            .collect()
    };
    let s = stem(&dir, "sat");
    figures::fraction_per_episode_bars(&s, "Saturation", "fraction of steps", &values).unwrap();
    let top = ticks(&outputs(&s, "Saturation").1)
        .into_iter()
        .fold(f64::MIN, f64::max);
    assert_eq!(top, 1.0);
    let s = stem(&dir, "plain");
    figures::per_episode_bars(&s, "Plain", "value", &values).unwrap();
    let top = ticks(&outputs(&s, "Plain").1)
        .into_iter()
        .fold(f64::MIN, f64::max);
    assert!((0.3..1.0).contains(&top), "{top}");
}

/// Every number on every axis and colour bar is at least 14 px (legible in a paper column):
/// panels, contour, surface, bars and scatter, read from their SVGs.
#[test]
fn tick_labels_are_at_least_14_px() {
    let dir = tempfile::tempdir().unwrap();
    let (g, loss) = bowl_grid(21);
    let surface = Surface {
        alpha: &g,
        beta: &g,
        loss: &loss,
    };
    let panel = Panel {
        title: "p".into(),
        y_label: "y".into(),
        series: vec![series("s", curve(f64::sin))],
        log_y: false,
    };
    let pts: Vec<[f64; 3]> = (0..30)
        .map(|k| [k as f64, (k as f64).sqrt(), (k % 2) as f64])
        .collect();
    let drawn: Vec<(&str, Result<(), FigureError>)> = vec![
        (
            "panels",
            figures::panels(&stem(&dir, "panels"), "P", "x", &[panel]),
        ),
        (
            "contour",
            figures::contour_2d(&stem(&dir, "contour"), "C", &surface, &spiral(30)),
        ),
        (
            "surface",
            figures::surface_3d(&stem(&dir, "surface"), "S", &surface),
        ),
        (
            "bars",
            figures::per_episode_bars(&stem(&dir, "bars"), "B", "v", &[1.0, 2.0, 3.0]),
        ),
        (
            "scatter",
            figures::scatter_2d(&stem(&dir, "scatter"), "D", "x", "y", "c", &pts, false),
        ),
    ];
    for (name, r) in drawn {
        r.unwrap();
        let svg = std::fs::read_to_string(dir.path().join(format!("{name}.svg"))).unwrap();
        let mut numbers = 0;
        for t in svg.split("<text ").skip(1) {
            let Some((attrs, rest)) = t.split_once(">\n") else {
                continue;
            };
            let content = rest.split_once("\n<").map(|p| p.0).unwrap_or("");
            if content.parse::<f64>().is_err() {
                continue;
            }
            numbers += 1;
            let size: f64 = attrs
                .split("font-size=\"")
                .nth(1)
                .and_then(|s| s.split('"').next())
                .and_then(|s| s.parse().ok())
                .unwrap_or_else(|| panic!("{name}: no font size in {attrs}"));
            assert!(size >= 14.0, "{name}: label {content:?} at {size} px");
        }
        assert!(numbers >= 5, "{name}: {numbers} numeric labels");
    }
}

/// The contour says what "far from the plane" means, and that its axes are not to scale.
#[test]
fn contour_states_the_off_plane_threshold_and_the_aspect() {
    let dir = tempfile::tempdir().unwrap();
    // α over [-1, 1], β over [-0.1, 0.1]: a unit of β is drawn many times a unit of α
    let (g, _) = bowl_grid(21);
    let b: Vec<f64> = g.iter().map(|v| 0.1 * v).collect();
    let loss: Vec<Vec<f64>> = g
        .iter()
        .map(|x| b.iter().map(|y| x * x + 100.0 * y * y).collect())
        .collect();
    let surface = Surface {
        alpha: &g,
        beta: &b,
        loss: &loss,
    };
    let path: Vec<PathPoint> = spiral(30)
        .into_iter()
        .map(|p| PathPoint {
            beta: 0.1 * p.beta,
            ..p
        })
        .collect();
    let s = stem(&dir, "c");
    figures::contour_2d_with(
        &s,
        "C",
        &surface,
        &path,
        &figures::ContourMarks {
            value: "loss",
            off_plane: "far from plane (share > 0.5)",
            basin: None,
            epsilon: None,
            levels: None,
            points: None,
            axes: None,
        },
    )
    .unwrap();
    let (_, svg) = outputs(&s, "C");
    assert!(
        svg.contains("far from plane (share &gt; 0.5)")
            || svg.contains("far from plane (share > 0.5)")
    );
    // the plot is about 770 × 600 px for 2 × 0.2 units: a unit of β is drawn ≈ 7.8× α's
    let desc = svg
        .split("a unit drawn ")
        .nth(1)
        .and_then(|t| t.split('×').next())
        .unwrap_or_else(|| panic!("no aspect statement"));
    let stretch: f64 = desc.parse().unwrap();
    assert!((6.0..10.0).contains(&stretch), "{stretch}");
}

/// The log surface draws log₁₀ of the loss: a bowl from 10⁻³ to 2 gets a vertical range of
/// about −3 to 0.3, its labels say so, and cells at or below zero are left out.
#[test]
fn log_surface_draws_log10_of_the_loss() {
    let dir = tempfile::tempdir().unwrap();
    let (g, bowl) = bowl_grid(21);
    let mut loss: Vec<Vec<f64>> = bowl
        .iter()
        .map(|r| r.iter().map(|v| v + 1e-3).collect())
        .collect();
    loss[0][0] = 0.0;
    let surface = Surface {
        alpha: &g,
        beta: &g,
        loss: &loss,
    };
    let s = stem(&dir, "log");
    figures::surface_3d_with(&s, "Log bowl", &surface, &[], true).unwrap();
    let (_, svg) = outputs(&s, "Log bowl");
    assert!(svg.contains("log₁₀ loss"));
    let numbers: Vec<f64> = svg
        .split(">\n")
        .filter_map(|t| t.split_once("\n<").and_then(|p| p.0.parse::<f64>().ok()))
        .collect();
    assert!(
        numbers.contains(&-3.0) || numbers.contains(&-2.5),
        "{numbers:?}"
    );
    assert!(numbers.iter().all(|v| *v > -3.5), "{numbers:?}");
    // one quad per cell with four finite corners, as the linear surface draws: the zero corner
    // takes its cell out
    let linear = stem(&dir, "lin");
    figures::surface_3d(&linear, "Lin bowl", &surface).unwrap();
    let quads = |svg: &str| svg.matches("<polygon").count();
    assert_eq!(quads(&svg) + 1, quads(&outputs(&linear, "Lin bowl").1));
}

/// The basin's edge is the isoline at the level asked for (the bowl's circle of that radius),
/// the ε ring is drawn around the reference, and a marker on another says so in the legend.
#[test]
fn contour_draws_the_basin_edge_and_the_ring_and_names_coinciding_markers() {
    let dir = tempfile::tempdir().unwrap();
    let (g, loss) = bowl_grid(41);
    let surface = Surface {
        alpha: &g,
        beta: &g,
        loss: &loss,
    };
    // a path that ends where its middle is
    let path: Vec<PathPoint> = [(-0.8, -0.6), (0.0, 0.0), (0.0, 0.0)]
        .iter()
        .map(|&(alpha, beta)| PathPoint {
            alpha,
            beta,
            off_plane: false,
        })
        .collect();
    let marks = figures::ContourMarks {
        value: "loss",
        off_plane: "far",
        basin: Some((0.36, 0.25)),
        epsilon: Some(0.1),
        levels: None,
        points: None,
        axes: None,
    };
    let s = stem(&dir, "b");
    figures::contour_2d_with(&s, "B", &surface, &path, &marks).unwrap();
    let (_, svg) = outputs(&s, "B");
    assert!(svg.contains("basin edge") && svg.contains("ρ = 0.25"));
    assert!(svg.contains("sharpness ring, ε = 0.1"));
    assert!(
        svg.contains("end (on the middle)"),
        "coinciding markers named"
    );
    // the edge: polylines in its colour (that isolines lie on their level is the marching
    // squares' own test, `isolines_of_a_bowl_lie_on_their_circle`)
    let edge = svg.matches(r##"stroke="#FF40A0""##).count();
    assert!(edge > 30, "{edge} basin-edge pieces");
}

/// The surface draws the path on it and marks the reference, named in its legend.
#[test]
fn surface_draws_the_path_and_the_reference() {
    let dir = tempfile::tempdir().unwrap();
    let (g, loss) = bowl_grid(21);
    let surface = Surface {
        alpha: &g,
        beta: &g,
        loss: &loss,
    };
    let path: Vec<(f64, f64, f64)> = spiral(30)
        .iter()
        .map(|p| (p.alpha, p.beta, p.alpha * p.alpha + p.beta * p.beta))
        .collect();
    let s = stem(&dir, "sp");
    figures::surface_3d_with(&s, "SP", &surface, &path, false).unwrap();
    let (_, svg) = outputs(&s, "SP");
    assert!(svg.contains("path, at the plane") && svg.contains("reference"));
    let plain = stem(&dir, "plain");
    figures::surface_3d(&plain, "Plain", &surface).unwrap();
    let (_, p) = outputs(&plain, "Plain");
    assert!(!p.contains("reference"));
    // the path: white polylines the plain surface does not have
    let white = |svg: &str| {
        svg.matches(r##"stroke="#FFFFFF" stroke-width="2""##)
            .count()
    };
    assert!(white(&svg) > white(&p), "{} vs {}", white(&svg), white(&p));
}

/// The movie as a GIF: one frame per contour, looping, read back by the `gif` crate's decoder.
/// Frames on one scale: a bowl and the same bowl raised by its own range draw the raised one in
/// the scale's upper colours, where on its own scale it would look the same as the first.
#[test]
fn a_contour_gif_has_one_frame_per_contour_on_one_scale() {
    let dir = tempfile::tempdir().unwrap();
    let (g, low) = bowl_grid(21);
    let high: Vec<Vec<f64>> = low
        .iter()
        .map(|r| r.iter().map(|v| v + 2.0).collect())
        .collect();
    let levels = figures::contour_levels(low.iter().chain(&high).flatten().copied());
    let decode = |path: &Path| -> Vec<Vec<u8>> {
        let mut opts = gif::DecodeOptions::new();
        opts.set_color_output(gif::ColorOutput::RGBA);
        let mut d = opts.read_info(std::fs::File::open(path).unwrap()).unwrap();
        assert_eq!((d.width(), d.height()), (1000, 750));
        let mut frames = vec![];
        while let Some(f) = d.read_next_frame().unwrap() {
            frames.push(f.buffer.to_vec());
        }
        frames
    };
    // the mean colour of the plot's interior (mostly fill), as a brightness
    let brightness = |rgba: &[u8]| {
        let mut sum = 0u64;
        let mut n = 0u64;
        for y in 200..550usize {
            for x in 300..600usize {
                let p = &rgba[(y * 1000 + x) * 4..][..3];
                sum += p.iter().map(|&c| c as u64).sum::<u64>();
                n += 3;
            }
        }
        sum as f64 / n as f64
    };
    let path = dir.path().join("movie/m.gif");
    let frames = [
        frame("low", &g, &low, Some(&levels)),
        frame("high", &g, &high, Some(&levels)),
    ];
    figures::contour_gif(&path, &frames, 400).unwrap();
    let shared = decode(&path);
    assert_eq!(shared.len(), 2);
    // viridis runs dark to bright: on the shared scale the raised bowl is brighter
    assert!(brightness(&shared[1]) > brightness(&shared[0]) + 20.0);
    // the GIF keeps the figure's colours: its first frame is the PNG of the same contour, but
    // for a few anti-aliased edge pixels
    let stem = dir.path().join("still");
    figures::contour_2d_with(
        &stem,
        "low",
        &frames[0].surface,
        &frames[0].path,
        &frames[0].marks,
    )
    .unwrap();
    let decoder = png::Decoder::new(std::fs::File::open(stem.with_extension("png")).unwrap());
    let mut reader = decoder.read_info().unwrap();
    let mut png_rgb = vec![0; reader.output_buffer_size()];
    reader.next_frame(&mut png_rgb).unwrap();
    let same = png_rgb
        .chunks_exact(3)
        .zip(shared[0].chunks_exact(4))
        .filter(|(p, g)| p[..] == g[..3])
        .count();
    assert!(
        same as f64 > 0.98 * (1000.0 * 750.0),
        "{same} of 750000 pixels as in the PNG"
    );
    let own = [frame("low", &g, &low, None), frame("low", &g, &high, None)];
    figures::contour_gif(&path, &own, 400).unwrap();
    let own = decode(&path);
    assert!(
        (brightness(&own[1]) - brightness(&own[0])).abs() < 2.0,
        "each on its own scale"
    );
    // nothing but the GIF is left in the directory
    let names: Vec<_> = std::fs::read_dir(dir.path().join("movie"))
        .unwrap()
        .collect();
    assert_eq!(names.len(), 1);
    assert!(figures::contour_gif(&dir.path().join("e.gif"), &[], 100).is_err());
}
