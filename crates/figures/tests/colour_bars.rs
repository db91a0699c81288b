//! Colour bars and the numbers on them (issue 34): one format a bar, labels that differ and fit
//! their panel, offsets from a stated base for a nearly flat loss, a 3-D surface's axes.

mod common;

use common::{bowl_grid, count, outputs, spiral, stem};
use figures::Surface;

/// A landscape whose loss spans 223.000–223.008: its colour bar labels every level bound with
/// a different number (three significant digits printed "223" at each of them).
#[test]
fn colour_bar_labels_of_a_narrow_range_are_distinct() {
    let dir = tempfile::tempdir().unwrap();
    let (g, bowl) = bowl_grid(21);
    let loss: Vec<Vec<f64>> = bowl
        .iter()
        .map(|r| r.iter().map(|v| 223.0 + 0.004 * v).collect())
        .collect();
    let surface = Surface {
        alpha: &g,
        beta: &g,
        loss: &loss,
    };
    let s = stem(&dir, "narrow");
    figures::contour_2d(&s, "Narrow", &surface, &[]).unwrap();
    let (_, svg) = outputs(&s, "Narrow");
    let labels: Vec<&str> = svg
        .split(">\n")
        .filter_map(|t| t.split_once("\n<").map(|p| p.0))
        .filter(|t| t.starts_with("223"))
        .collect();
    assert!(labels.len() >= 10, "{labels:?}");
    let mut unique = labels.clone();
    unique.sort();
    unique.dedup();
    assert_eq!(unique.len(), labels.len(), "repeated labels: {labels:?}");
    for l in &labels {
        let v: f64 = l.parse().unwrap();
        assert!((223.0..=223.0081).contains(&v), "{l}");
    }
}

/// A `<text>` element of an SVG as plotters writes it: position, size, anchor and content.
struct SvgText {
    x: f64,
    y: f64,
    size: f64,
    anchor: String,
    text: String,
}

impl SvgText {
    /// Left and right edges, the width estimated with the bundled font at the PNG's scale
    /// (plotters' SVG font-size is its font size / 1.24; the PNG glyphs are a little wider).
    fn span(&self) -> (f64, f64) {
        let w = figures::text_width(&self.text, self.size * 1.24);
        match self.anchor.as_str() {
            "middle" => (self.x - w / 2.0, self.x + w / 2.0),
            "end" => (self.x - w, self.x),
            _ => (self.x, self.x + w),
        }
    }
}

/// The unrotated `<text>` elements of `svg`.
fn svg_texts(svg: &str) -> Vec<SvgText> {
    let attr = |tag: &str, name: &str| -> Option<String> {
        let at = tag.find(&format!(" {name}=\""))? + name.len() + 3;
        Some(tag[at..].split('"').next()?.to_string())
    };
    svg.split("<text")
        .skip(1)
        .filter_map(|t| {
            let (tag, rest) = t.split_once('>')?;
            if tag.contains("transform") {
                return None;
            }
            Some(SvgText {
                x: attr(tag, "x")?.parse().ok()?,
                y: attr(tag, "y")?.parse().ok()?,
                size: attr(tag, "font-size")?.parse().ok()?,
                anchor: attr(tag, "text-anchor").unwrap_or_default(),
                text: rest.split("</text>").next()?.trim().to_string(),
            })
        })
        .collect()
}

/// An actor loss as chapter 4 draws it: flat at 223.337922204535 (up to 1e-12 of rounding
/// noise) over half the plane, rising over decades on the other half.
fn flat_actor_loss(n: usize) -> (Vec<f64>, Vec<Vec<f64>>) {
    let g: Vec<f64> = (0..n)
        .map(|i| -1.0 + 2.0 * i as f64 / (n - 1) as f64)
        .collect();
    let loss = g
        .iter()
        .enumerate()
        .map(|(i, a)| {
            g.iter()
                .enumerate()
                .map(|(j, b)| {
                    let noise = 1e-12 * (((i * 31 + j * 17) % 7) as f64 - 3.0);
                    let rise = if *a > 0.0 {
                        10f64.powf(12.0 * a - 9.0)
                    } else {
                        0.0
                    };
                    223.337922204535 + noise + rise * (1.0 + 0.1 * b)
                })
                .collect()
        })
        .collect();
    (g, loss)
}

/// Every text of a row of three actor contours lies inside the canvas and inside its own panel
/// (the 15-digit labels ran off the image and over the next panel's axis title), and no two
/// labels of one colour bar read alike (223.337922204535 printed twice).
#[test]
fn colour_bar_labels_fit_their_panel_and_differ() {
    let dir = tempfile::tempdir().unwrap();
    let (g, loss) = flat_actor_loss(41);
    let (_, failure) = bowl_grid(41);
    let constant: Vec<Vec<f64>> = failure.iter().map(|r| vec![1.0; r.len()]).collect();
    let marks = |value| figures::ContourMarks {
        value,
        off_plane: "far from plane",
        basin: None,
        epsilon: None,
        levels: None,
        points: None,
        axes: None,
    };
    let frame = |title: &str, loss, value| figures::ContourFrame {
        title: title.into(),
        surface: Surface {
            alpha: &g,
            beta: &g,
            loss,
        },
        path: spiral(40),
        marks: marks(value),
    };
    let frames = [
        frame("Actor loss", &loss, "actor loss"),
        frame("Failures", &constant, "failure rate"),
        frame("Bowl", &failure, "return"),
    ];
    let s = stem(&dir, "row");
    figures::contour_row(&s, "Side by side", &frames).unwrap();
    let ((w, h), svg) = outputs(&s, "Side by side");
    assert_eq!((w, h), (3000, 800));
    let texts = svg_texts(&svg);
    assert!(texts.len() > 40, "{} texts", texts.len());
    // the colour bars' labels: left-aligned tick-size text in each panel's right part
    for panel in 0..3 {
        let left = 1000.0 * panel as f64;
        let labels: Vec<&str> = texts
            .iter()
            .filter(|t| t.anchor != "middle" && (t.size - 18.0 / 1.24).abs() < 1e-6)
            .filter(|t| t.x >= left + 780.0 && t.x < left + 1000.0)
            .map(|t| t.text.as_str())
            .collect();
        let mut unique = labels.clone();
        unique.sort();
        unique.dedup();
        assert_eq!(unique.len(), labels.len(), "panel {panel}: {labels:?}");
        match panel {
            // the constant field: one label, no range
            1 => assert_eq!(labels, ["1"]),
            _ => assert!(labels.len() >= 5, "panel {panel}: {labels:?}"),
        }
        assert!(
            labels.iter().all(|l| !l.contains("NaN") && l.len() <= 10),
            "{labels:?}"
        );
    }
    for t in texts.iter().filter(|t| t.text != "Side by side") {
        let (l, r) = t.span();
        assert!(l >= 0.0 && r <= w as f64, "{:?} at {l}..{r}", t.text);
        assert!((0.0..=h as f64).contains(&t.y), "{:?} at y {}", t.text, t.y);
        let panel = (t.x / 1000.0).floor();
        assert!(
            l >= panel * 1000.0 && r <= (panel + 1.0) * 1000.0,
            "{:?} at {l}..{r} crosses a panel edge",
            t.text
        );
    }
    // the actor loss is labelled as offsets from its stated minimum
    assert!(
        texts.iter().any(|t| t.text.starts_with("− 223.3379")),
        "no base in the title"
    );
}

/// The notation of a number label: its exponent (if any) and its decimals.
fn notation(label: &str) -> (Option<String>, usize) {
    let (m, e) = match label.split_once('e') {
        Some((m, e)) => (m, Some(e.to_string())),
        None => (label, None),
    };
    (e, m.split_once('.').map_or(0, |(_, d)| d.len()))
}

/// A 3-D surface of returns from 1000 to 1.5e5 over α, β in ±1, as `surface_3d_of` draws it:
/// the SVG's size and texts.
fn returns_surface(dir: &tempfile::TempDir) -> ((u32, u32), Vec<SvgText>) {
    let (g, bowl) = bowl_grid(21);
    let loss: Vec<Vec<f64>> = bowl
        .iter()
        .map(|r| r.iter().map(|v| 1000.0 + 75000.0 * v).collect())
        .collect();
    let surface = Surface {
        alpha: &g,
        beta: &g,
        loss: &loss,
    };
    let s = stem(dir, "returns");
    figures::surface_3d_of(&s, "Returns", &surface, &[], "return").unwrap();
    let (size, svg) = outputs(&s, "Returns");
    (size, svg_texts(&svg))
}

/// A surface's vertical axis and colour bar label in one format ("…60000, 80000, 1e5, 1.2e5"
/// mixed two).
#[test]
fn surface_numbers_share_one_format() {
    let dir = tempfile::tempdir().unwrap();
    let (_, texts) = returns_surface(&dir);
    // the numbers of the vertical axis and the bar: every value beyond the plane's ±1
    let big: Vec<&str> = texts
        .iter()
        .map(|t| t.text.as_str())
        .filter(|t| {
            t.parse::<f64>()
                .is_ok_and(|v| v.abs() > 1.0 || t.contains('e'))
        })
        .collect();
    assert!(big.len() >= 6, "{big:?}");
    let formats: std::collections::HashSet<_> = big.iter().map(|t| notation(t)).collect();
    assert_eq!(formats.len(), 1, "{big:?}");
}

/// Every text of a surface lies inside the figure (the axis name "return" lost its first
/// letters at the left edge).
#[test]
fn surface_texts_stay_inside() {
    let dir = tempfile::tempdir().unwrap();
    let ((w, h), texts) = returns_surface(&dir);
    for t in &texts {
        let (l, r) = t.span();
        assert!(l >= 0.0 && r <= w as f64, "{:?} at {l}..{r}", t.text);
        assert!((0.0..=h as f64).contains(&t.y), "{:?} at y {}", t.text, t.y);
    }
}

/// The front corner's tick is printed once (α's and β's "1" were drawn one over the other).
#[test]
fn surface_prints_the_corner_tick_once() {
    let dir = tempfile::tempdir().unwrap();
    let (_, texts) = returns_surface(&dir);
    for (i, a) in texts.iter().enumerate() {
        for b in &texts[i + 1..] {
            let close = (a.x - b.x).abs() < 8.0 && (a.y - b.y).abs() < 8.0;
            assert!(
                !(close && a.text == b.text),
                "{:?} twice at {}, {}",
                a.text,
                a.x,
                a.y
            );
        }
    }
}

/// A log surface names its vertical axis in full ("log₁₀" alone said log of what).
#[test]
fn log_surface_names_its_axis() {
    let dir = tempfile::tempdir().unwrap();
    let (g, bowl) = bowl_grid(21);
    let loss: Vec<Vec<f64>> = bowl
        .iter()
        .map(|r| r.iter().map(|v| 1e-3 + v).collect())
        .collect();
    let surface = Surface {
        alpha: &g,
        beta: &g,
        loss: &loss,
    };
    let s = stem(&dir, "log");
    figures::surface_3d_with(&s, "Log", &surface, &[], true).unwrap();
    let (_, svg) = outputs(&s, "Log");
    assert_eq!(count(&svg, ">\nlog₁₀ loss\n<"), 2, "the bar and the axis");
}
