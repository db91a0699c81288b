//! Axis ticks and typeset text (issue 34): one number format per axis, log axes with enough
//! labelled ticks, no legend entry for a series with nothing drawn, per-panel and log x axes, a
//! categorical strip, and J̃_H drawn as J, tilde and subscript H in PNG and SVG alike.

mod common;

use common::{outputs, stem};
use figures::{Panel, Series, StripGroup, XAxis};

fn series(name: &str, points: Vec<(f64, f64)>) -> Series {
    Series {
        name: name.into(),
        points,
    }
}

/// The SVG's texts, tags inside them (a subscript's tspans) dropped.
fn texts(svg: &str) -> Vec<String> {
    svg.split("<text")
        .skip(1)
        .filter_map(|t| {
            let body = t.split_once('>')?.1.split_once("</text>")?.0.trim();
            let mut out = String::new();
            let mut inside = false;
            for c in body.chars() {
                match c {
                    '<' => inside = true,
                    '>' => inside = false,
                    c if !inside => out.push(c),
                    _ => {}
                }
            }
            Some(out)
        })
        .collect()
}

fn panel(title: &str, series: Vec<Series>, log_y: bool) -> Panel {
    Panel {
        title: title.into(),
        y_label: "value".into(),
        series,
        log_y,
    }
}

#[test]
fn a_log_axis_of_a_decade_and_more_labels_three_ticks() {
    let dir = tempfile::tempdir().unwrap();
    let s = stem(&dir, "norm");
    // chapter 4's critic norms, 6 to 80: the old axis labelled "10" alone
    let pts: Vec<(f64, f64)> = (0..100)
        // x in 0..1, so that no x tick reads "10" or "20"
        .map(|i| (i as f64 / 99.0, 6.0 + 74.0 * i as f64 / 99.0))
        .collect();
    figures::panels(
        &s,
        "norms",
        "step",
        &[panel("p", vec![series("a", pts)], true)],
    )
    .unwrap();
    let (_, svg) = outputs(&s, "norms");
    let t = texts(&svg);
    for want in ["10", "20", "50"] {
        assert!(t.iter().any(|x| x == want), "{want}: {t:?}");
    }
    assert!(
        figures::lint::lint_svg(&svg).is_empty(),
        "{:?}",
        figures::lint::lint_svg(&svg)
    );
}

#[test]
fn every_tick_of_an_axis_has_one_number_format() {
    let dir = tempfile::tempdir().unwrap();
    let s = stem(&dir, "steps");
    // 85 000 … 115 000 steps: the old axis read "90000, 1e5, 1.1e5"
    let pts: Vec<(f64, f64)> = (0..100)
        .map(|i| (85_000.0 + 300.0 * i as f64, i as f64))
        .collect();
    figures::panels(
        &s,
        "steps",
        "step",
        &[panel("p", vec![series("a", pts)], false)],
    )
    .unwrap();
    let (_, svg) = outputs(&s, "steps");
    let t = texts(&svg);
    let x: Vec<&String> = t
        .iter()
        .filter(|l| l.contains('e'))
        .filter(|l| l.chars().next().is_some_and(|c| c.is_ascii_digit()))
        .collect();
    assert!(x.len() >= 5, "{t:?}");
    assert!(
        x.iter()
            .all(|l| l.ends_with("e5") && l.len() == "0.90e5".len()),
        "{x:?}"
    );
    assert!(!t.iter().any(|l| l == "90000" || l == "1e5"), "{t:?}");
}

#[test]
fn a_series_with_no_point_is_not_named_in_the_legend() {
    let dir = tempfile::tempdir().unwrap();
    let s = stem(&dir, "empty");
    let line: Vec<(f64, f64)> = (0..50).map(|i| (i as f64, (i as f64).sin())).collect();
    let series = vec![
        series("succeeded: median", line.clone()),
        series("failed: median", vec![]),
        series("failed: quartile", vec![(1.0, f64::NAN)]),
        series("other", line.iter().map(|p| (p.0, p.1 + 3.0)).collect()),
    ];
    figures::panels(&s, "legend", "x", &[panel("p", series, false)]).unwrap();
    let (_, svg) = outputs(&s, "legend");
    let t = texts(&svg);
    assert!(t.iter().any(|x| x == "succeeded: median"), "{t:?}");
    assert!(!t.iter().any(|x| x.starts_with("failed")), "{t:?}");
}

#[test]
fn panels_can_each_take_their_own_x_range_or_a_log_x() {
    let dir = tempfile::tempdir().unwrap();
    let s = stem(&dir, "own");
    let short: Vec<(f64, f64)> = (0..50)
        .map(|i| (100.0 * i as f64, 1.0 + i as f64))
        .collect();
    let long: Vec<(f64, f64)> = (0..50).map(|i| (2e4 * i as f64, 1.0 + i as f64)).collect();
    let panels = [
        panel("short", vec![series("a", short)], false),
        panel("long", vec![series("a", long.clone())], false),
    ];
    let x = XAxis {
        log: false,
        per_panel: true,
    };
    figures::panels_with(&s, "own", "step", &panels, x).unwrap();
    let (_, svg) = outputs(&s, "own");
    let t = texts(&svg);
    assert!(t.iter().any(|l| l == "4000"), "{t:?}");
    assert_eq!(t.iter().filter(|l| *l == "step").count(), 2, "{t:?}");
    assert!(
        figures::lint::lint_svg(&svg).is_empty(),
        "{:?}",
        figures::lint::lint_svg(&svg)
    );

    let s = stem(&dir, "log");
    let pts: Vec<(f64, f64)> = (1..=1000).map(|i| ((i * i) as f64, i as f64)).collect();
    let x = XAxis {
        log: true,
        per_panel: false,
    };
    figures::panels_with(
        &s,
        "log",
        "step",
        &[panel("p", vec![series("a", pts)], false)],
        x,
    )
    .unwrap();
    let (_, svg) = outputs(&s, "log");
    let t = texts(&svg);
    for want in ["1e0", "1e2", "1e4", "1e6"] {
        assert!(t.iter().any(|l| l == want), "{want}: {t:?}");
    }
}

#[test]
fn a_strip_names_each_category_once_and_only_the_groups_it_draws() {
    let dir = tempfile::tempdir().unwrap();
    let s = stem(&dir, "strip");
    let cats: Vec<String> = ["episode 2", "episode 5", "final"]
        .map(String::from)
        .to_vec();
    let vals: Vec<Vec<f64>> = (0..3)
        .map(|k| (0..6).map(|i| (k * 6 + i) as f64).collect())
        .collect();
    let q = vals.iter().map(|v| Some([v[1], v[3], v[4]])).collect();
    let groups = [
        StripGroup {
            name: "succeeded (6 runs)".into(),
            colour: 0,
            hollow: false,
            values: vals,
            quartiles: q,
        },
        StripGroup {
            name: "failed (0 runs)".into(),
            colour: 3,
            hollow: true,
            values: vec![vec![], vec![], vec![]],
            quartiles: vec![None, None, None],
        },
    ];
    figures::strip(
        &s,
        "strip",
        "no failed run",
        ("landscape", "sharpness"),
        &cats,
        &groups,
        true,
    )
    .unwrap();
    let (_, svg) = outputs(&s, "strip");
    let t = texts(&svg);
    for c in &cats {
        assert_eq!(t.iter().filter(|l| *l == c).count(), 1, "{c}: {t:?}");
    }
    assert!(t.iter().any(|l| l == "succeeded (6 runs)"), "{t:?}");
    assert!(!t.iter().any(|l| l.starts_with("failed")), "{t:?}");
    assert!(t.iter().any(|l| l == "no failed run"), "{t:?}");
    assert!(
        figures::lint::lint_svg(&svg).is_empty(),
        "{:?}",
        figures::lint::lint_svg(&svg)
    );
}

#[test]
fn j_tilde_h_is_typeset_with_a_subscript_in_the_svg_and_measured_so() {
    let dir = tempfile::tempdir().unwrap();
    let s = stem(&dir, "jh");
    let pts: Vec<(f64, f64)> = (0..50).map(|i| (i as f64, i as f64 / 50.0)).collect();
    let p = Panel {
        title: "the run's J̃_H".into(),
        y_label: "J̃_H".into(),
        series: vec![
            series("basin_area_total", pts.clone()),
            series("log_kappa", pts.iter().map(|p| (p.0, p.1 + 1.0)).collect()),
        ],
        log_y: false,
    };
    figures::panels(&s, "J̃_H over training", "step", &[p]).unwrap();
    let dir_svg = std::fs::read_to_string(s.with_extension("svg")).unwrap();
    // the old SVG wrote the literal "J̃_H"
    assert!(!dir_svg.contains("J̃_H"), "literal _H left");
    assert!(
        dir_svg.contains("J̃<tspan font-size=\"70%\""),
        "no subscript tspan"
    );
    // an index name's underscores are not subscripts
    assert!(dir_svg.contains("basin_area_total"));
    assert!(figures::lint::lint_svg(&dir_svg).is_empty());
    // drawn narrower than its characters: no "_", a smaller H
    let plain = figures::text_width("J̃_", 20.0) + figures::text_width("H", 20.0);
    assert!(figures::text_width("J̃_H", 20.0) < plain - 5.0);
}

#[test]
fn a_scatter_of_groups_labels_its_axes_in_one_format() {
    let dir = tempfile::tempdir().unwrap();
    let s = stem(&dir, "groups");
    let points: Vec<(f64, f64)> = (0..40)
        .map(|i| (85_000.0 + 750.0 * i as f64, 0.01 * i as f64))
        .collect();
    let g = [figures::Group {
        name: "succeeded (40)".into(),
        points,
        colour: 0,
        hollow: false,
    }];
    figures::scatter_groups(&s, "groups", "steps", "J̃_H", &g).unwrap();
    let (_, svg) = outputs(&s, "groups");
    let t = texts(&svg);
    let x: Vec<&String> = t.iter().filter(|l| l.ends_with("e5")).collect();
    assert!(x.len() >= 4, "{t:?}");
    assert!(!t.iter().any(|l| l == "90000" || l == "1e5"), "{t:?}");
    assert!(
        figures::lint::lint_svg(&svg).is_empty(),
        "{:?}",
        figures::lint::lint_svg(&svg)
    );
}
