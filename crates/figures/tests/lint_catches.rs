//! The lint finds the defects issue 34 removed when they are put back: each test draws, with
//! plotters as the figures used to, a figure with one old defect (a legend in the upper left
//! over the data, a title wider than the canvas, an axis without its title, a colour bar whose
//! 15-digit labels read alike) and asserts the lint names it; the library's own figure of the
//! same data passes.

use figures::lint::lint_svg;
use plotters::prelude::*;

const SIZE: (u32, u32) = (800, 600);

fn font(size: u32) -> TextStyle<'static> {
    // the bundled font, registered with plotters by the library's first measure
    figures::text_width("", 14.0);
    ("sans-serif", size).into_font().color(&BLACK)
}

fn rules(svg: &str) -> Vec<&'static str> {
    let mut r: Vec<&'static str> = lint_svg(svg).into_iter().map(|f| f.rule).collect();
    r.dedup();
    r
}

/// A line falling from the upper-left corner to the lower right, on titled axes.
fn falling() -> Vec<(f64, f64)> {
    (0..=100)
        .map(|i| (i as f64 / 100.0, 1.0 - i as f64 / 100.0))
        .collect()
}

/// The old panels' chart: `title` as a plotters caption (never broken), the line, the axes
/// titled when `titled`, the legend at `legend` when given.
fn old_chart(title: &str, titled: bool, legend: Option<SeriesLabelPosition>) -> String {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
        root.fill(&WHITE).unwrap();
        let mut chart = ChartBuilder::on(&root)
            .caption(title, font(26))
            .margin(15)
            .x_label_area_size(50)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..1.0, 0.0..1.0)
            .unwrap();
        let mut mesh = chart.configure_mesh();
        mesh.label_style(font(14)).axis_desc_style(font(16));
        if titled {
            mesh.x_desc("step").y_desc("return");
        }
        mesh.draw().unwrap();
        chart
            .draw_series(LineSeries::new(falling(), BLUE.stroke_width(2)))
            .unwrap()
            .label("return")
            .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLUE.stroke_width(3)));
        chart
            .draw_series(LineSeries::new(
                falling().into_iter().map(|(x, y)| (x, 0.9 * y)),
                RED.stroke_width(2),
            ))
            .unwrap()
            .label("its running mean")
            .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], RED.stroke_width(3)));
        if let Some(p) = legend {
            chart
                .configure_series_labels()
                .position(p)
                .label_font(font(14))
                .background_style(WHITE.mix(0.9))
                .border_style(BLACK.mix(0.5))
                .draw()
                .unwrap();
        }
        root.present().unwrap();
    }
    svg
}

/// The library's panel of the same two lines.
fn new_panels(title: &str) -> String {
    let d = tempfile::tempdir().unwrap();
    let panel = figures::Panel {
        title: "return".into(),
        y_label: "return".into(),
        series: vec![
            figures::Series {
                name: "return".into(),
                points: falling(),
            },
            figures::Series {
                name: "its running mean".into(),
                points: falling().into_iter().map(|(x, y)| (x, 0.9 * y)).collect(),
            },
        ],
        log_y: false,
    };
    figures::panels(&d.path().join("p"), title, "step", &[panel]).unwrap();
    std::fs::read_to_string(d.path().join("p.svg")).unwrap()
}

#[test]
fn a_legend_put_back_in_the_upper_left_over_the_line_is_over_data() {
    let svg = old_chart("Return", true, Some(SeriesLabelPosition::UpperLeft));
    assert_eq!(rules(&svg), ["legend-over-data"]);
    // the same chart with the legend in the empty lower left: nothing
    let svg = old_chart("Return", true, Some(SeriesLabelPosition::LowerLeft));
    assert_eq!(lint_svg(&svg), vec![]);
    assert_eq!(lint_svg(&new_panels("Return")), vec![]);
}

#[test]
fn a_title_put_back_on_one_line_wider_than_the_canvas_is_outside() {
    let title = "Robustness of the final policy: 256 plants a size (principal moments ±x %, \
                 axes turned up to x % of 90°), initial attitudes turned up to 30°";
    let svg = old_chart(title, true, None);
    let found = lint_svg(&svg);
    assert_eq!(rules(&svg), ["outside"], "{found:?}");
    assert!(
        found[0].what.contains("Robustness of the final policy"),
        "{found:?}"
    );
    assert_eq!(lint_svg(&new_panels(title)), vec![]);
}

#[test]
fn axes_put_back_without_their_titles_are_untitled() {
    let svg = old_chart("Return", false, None);
    let found = lint_svg(&svg);
    assert_eq!(rules(&svg), ["untitled-axis"], "{found:?}");
    // the x axis's row and the y axis's column, each named by its first ticks
    assert_eq!(found.len(), 2, "{found:?}");
    assert!(found.iter().any(|f| f.what.contains("row")), "{found:?}");
    assert!(found.iter().any(|f| f.what.contains("column")), "{found:?}");
    assert_eq!(rules(&old_chart("Return", true, None)), Vec::<&str>::new());
}

/// Bounds of a chapter-4 actor contour (`ch4-adhdp-basic.seed0`, final PCA plane): a loss flat
/// at 223.337922204535 up to rounding noise, then rising (a few of its twelve).
const BASIC: [f64; 5] = [
    223.337922204535,
    223.337922204535,
    223.337922204539,
    223.614943450648,
    415.098257769867,
];

/// A colour bar as the old contours drew it: one band per level interval, each bound labelled
/// with 15 significant digits beside the bar, the value's name above it.
fn old_bar(labels: &[String]) -> String {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
        root.fill(&WHITE).unwrap();
        let (top, band) = (80, 40);
        root.draw(&Text::new("actor loss", (600, 40), font(16)))
            .unwrap();
        for k in 0..labels.len() - 1 {
            let y = top + band * k as i32;
            let shade = (20 * k) as u8;
            root.draw(&Rectangle::new(
                [(600, y), (630, y + band)],
                RGBColor(shade, 100, 200 - shade).filled(),
            ))
            .unwrap();
        }
        let style = font(14).pos(plotters::style::text_anchor::Pos::new(
            plotters::style::text_anchor::HPos::Left,
            plotters::style::text_anchor::VPos::Center,
        ));
        for (k, l) in labels.iter().enumerate() {
            let y = top + band * k as i32;
            root.draw(&Text::new(l.as_str(), (635, y), style.clone()))
                .unwrap();
        }
        root.present().unwrap();
    }
    svg
}

#[test]
fn a_colour_bar_put_back_with_15_digit_labels_reads_alike() {
    let old: Vec<String> = BASIC.iter().map(|v| format!("{v:.12}")).collect();
    assert_eq!(old[0], old[1]);
    let svg = old_bar(&old);
    let found = lint_svg(&svg);
    assert_eq!(rules(&svg), ["alike"], "{found:?}");
    assert!(found[0].what.contains("223.337922204535"), "{found:?}");
    // distinct labels on the same bar: nothing
    let distinct: Vec<String> = (0..BASIC.len()).map(|k| format!("{}", 10 * k)).collect();
    assert_eq!(lint_svg(&old_bar(&distinct)), vec![]);
}
