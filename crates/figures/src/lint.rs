//! A figure lint (issue 34): what a reviewer finds by looking, found from a figure's SVG.
//!
//! - **outside**: a text's box crosses the canvas's edge (a cut title, a label off the image);
//! - **alike**: two labels of one axis or colour bar read the same (`223.3379`, `223.3379`);
//! - **legend-over-data**: a legend box is drawn over plotted marks (a line, a bar, a marker);
//! - **untitled-axis**: an axis with tick labels and no title beside it;
//! - **overlap**: a text printed over another (a corner tick twice, ticks over each other, a
//!   colour bar's labels over the next panel's title).
//!
//! It reads the SVG that plotters writes: `<text x y dy text-anchor font-size [transform]>`
//! elements and the marks (`polyline`, `rect`, `polygon`, `circle`) before a legend's white box
//! (`rect ... opacity="0.9" fill="#FFFFFF"`). Text widths come from the bundled font, the one the
//! PNGs are drawn with. What it cannot see it does not guess: 3-D axes (their labels lie on no row
//! or column) are checked for `outside` and `alike` only along rows and columns they happen to
//! form.

use std::path::{Path, PathBuf};

/// One finding: which rule, and what it saw.
#[derive(Clone, Debug, PartialEq)]
pub struct Finding {
    pub rule: &'static str,
    pub what: String,
}

impl std::fmt::Display for Finding {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.rule, self.what)
    }
}

/// A text's content and its box on the canvas (x0, y0, x1, y1), rotation applied.
#[derive(Clone, Debug)]
struct Label {
    text: String,
    x: f64,
    y: f64,
    size: f64,
    anchor: Anchor,
    rotated: bool,
    bbox: (f64, f64, f64, f64),
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Anchor {
    Start,
    Middle,
    End,
}

/// A plotted mark: its points (a rect's four corners), and whether it is a filled cell of a
/// field (a heatmap's or a filled contour's rect), which a legend may sit on.
struct Mark {
    points: Vec<(f64, f64)>,
    kind: &'static str,
    colour: String,
}

fn attr<'a>(tag: &'a str, name: &str) -> Option<&'a str> {
    let key = format!(" {name}=\"");
    let i = tag.find(&key)? + key.len();
    let j = tag[i..].find('"')? + i;
    Some(&tag[i..j])
}

pub(crate) fn num(tag: &str, name: &str) -> Option<f64> {
    attr(tag, name)?.trim().parse().ok()
}

pub(crate) fn unescape(s: &str) -> String {
    s.replace("&apos;", "'")
        .replace("&quot;", "\"")
        .replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&amp;", "&")
}

/// The SVG's canvas, texts and marks (each mark with its position among the elements).
#[allow(clippy::type_complexity)]
fn parse(
    svg: &str,
) -> (
    (f64, f64),
    Vec<Label>,
    Vec<(usize, Mark)>,
    Vec<(usize, [f64; 4])>,
    Vec<Axis>,
) {
    let head = svg.find("<svg").map(|i| &svg[i..]).unwrap_or("");
    let end = head.find('>').unwrap_or(head.len());
    let root = &head[..end];
    let canvas = (
        num(root, "width").unwrap_or(0.0),
        num(root, "height").unwrap_or(0.0),
    );
    let (mut labels, mut marks, mut legends, mut axes) = (vec![], vec![], vec![], vec![]);
    let mut rest = svg;
    let mut k = 0usize;
    while let Some(i) = rest.find('<') {
        rest = &rest[i..];
        let Some(close) = rest.find('>') else { break };
        let tag = &rest[..=close];
        k += 1;
        if let Some(t) = tag.strip_prefix("<text") {
            let body_end = rest.find("</text>").unwrap_or(close + 1);
            // a subscript's tspans read back as the `_X` the text was written with, so its
            // width is measured as the PNG draws it
            let text = unescape(&crate::text::from_svg(rest[close + 1..body_end].trim()));
            if let Some(l) = label(t, text) {
                labels.push(l);
            }
            rest = &rest[body_end..];
            continue;
        }
        if tag.starts_with("<rect") {
            let r = [
                num(tag, "x").unwrap_or(0.0),
                num(tag, "y").unwrap_or(0.0),
                num(tag, "width").unwrap_or(0.0),
                num(tag, "height").unwrap_or(0.0),
            ];
            let fill = attr(tag, "fill").unwrap_or("");
            let opacity = num(tag, "opacity").unwrap_or(1.0);
            if fill == "#FFFFFF" && (opacity - 0.9).abs() < 1e-9 {
                legends.push((k, r));
            } else if fill != "none" && fill != "#FFFFFF" && r[2] > 0.0 && r[3] > 0.0 {
                let corners = vec![
                    (r[0], r[1]),
                    (r[0] + r[2], r[1]),
                    (r[0], r[1] + r[3]),
                    (r[0] + r[2], r[1] + r[3]),
                ];
                marks.push((
                    k,
                    Mark {
                        points: corners,
                        kind: "rect",
                        colour: fill.to_string(),
                    },
                ));
            }
        } else if tag.starts_with("<polyline") || tag.starts_with("<polygon") {
            let opacity = num(tag, "opacity").unwrap_or(1.0);
            let pts: Vec<(f64, f64)> = attr(tag, "points")
                .unwrap_or("")
                .split_whitespace()
                .filter_map(|p| {
                    let (a, b) = p.split_once(',')?;
                    Some((a.parse().ok()?, b.parse().ok()?))
                })
                .collect();
            let stroke = attr(tag, "stroke").unwrap_or("");
            // a contour's isolines: thin black lines everywhere on the field, which a legend
            // has to sit on somewhere (its coloured lines, the basin's edge, stay data)
            let isoline = stroke == "#000000"
                && num(tag, "stroke-width").unwrap_or(1.0) <= 1.0
                && pts.len() > 2;
            // an axis is opaque: a contour's isoline, a faint black segment, runs straight
            // across a cell of a coarse grid too (a legend over it crossed no axis)
            let axis_like = pts.len() == 2
                && stroke == "#000000"
                && opacity >= 0.5
                && (pts[0].0 == pts[1].0 || pts[0].1 == pts[1].1);
            if axis_like {
                let ((x0, y0), (x1, y1)) = (pts[0], pts[1]);
                // an axis line, not a tick mark (5 px)
                if (x1 - x0).abs().max((y1 - y0).abs()) > 30.0 {
                    axes.push(Axis {
                        vertical: x0 == x1,
                        at: if x0 == x1 { x0 } else { y0 },
                        from: if x0 == x1 { y0.min(y1) } else { x0.min(x1) },
                        to: if x0 == x1 { y0.max(y1) } else { x0.max(x1) },
                    });
                }
            }
            // the mesh (faint) and the axes and ticks (black, straight) are the frame, not data
            if opacity >= 0.5 && !axis_like && !isoline && !pts.is_empty() {
                let kind = if tag.starts_with("<polygon") {
                    "marker"
                } else {
                    "line"
                };
                let colour = if kind == "marker" {
                    attr(tag, "fill").unwrap_or("")
                } else {
                    stroke
                };
                marks.push((
                    k,
                    Mark {
                        points: pts,
                        kind,
                        colour: colour.to_string(),
                    },
                ));
            }
        } else if tag.starts_with("<circle") {
            if let (Some(cx), Some(cy)) = (num(tag, "cx"), num(tag, "cy")) {
                marks.push((
                    k,
                    Mark {
                        points: vec![(cx, cy)],
                        kind: "marker",
                        colour: attr(tag, "fill").unwrap_or("").to_string(),
                    },
                ));
            }
        }
        rest = &rest[close + 1..];
    }
    (canvas, labels, marks, legends, axes)
}

/// An axis line: vertical at x = `at` (or horizontal at y = `at`) from `from` to `to`.
#[derive(Clone, Copy, Debug)]
struct Axis {
    vertical: bool,
    at: f64,
    from: f64,
    to: f64,
}

/// The axis line a tick label belongs to: the one it sits beside (within 30 px, across from
/// its anchor) and along.
fn axis_of(l: &Label, axes: &[Axis]) -> Option<usize> {
    let (x0, y0, x1, y1) = l.bbox;
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    axes.iter().position(|a| {
        if a.vertical {
            // beside the line on either side, whichever way the text is anchored (plotters
            // right-aligns some of a colour bar's labels and left-aligns others)
            let near = l.anchor != Anchor::Middle
                && (a.at >= x1 - 1.0 && a.at - x1 < 30.0 || a.at <= x0 + 1.0 && x0 - a.at < 30.0);
            near && cy >= a.from - 2.0 && cy <= a.to + 2.0
        } else {
            l.anchor == Anchor::Middle
                && a.at <= y0 + 1.0
                && y0 - a.at < 30.0
                && cx >= a.from - 2.0
                && cx <= a.to + 2.0
        }
    })
}

fn label(tag: &str, text: String) -> Option<Label> {
    let (x, y) = (num(tag, "x")?, num(tag, "y")?);
    let size = num(tag, "font-size").unwrap_or(12.0);
    let anchor = match attr(tag, "text-anchor").unwrap_or("start") {
        "middle" => Anchor::Middle,
        "end" => Anchor::End,
        _ => Anchor::Start,
    };
    // the PNG's extent, the wider of the two renderings (plotters writes font-size = size / 1.24)
    let w = crate::text::text_width(&text, size * 1.24);
    // plotters' vertical anchors: top (dy 0.76em), centre (0.5ex), bottom (-0.5ex), baseline
    let (top, bottom) = match attr(tag, "dy").unwrap_or("") {
        "0.76em" => (y, y + size),
        "0.5ex" => (y - 0.5 * size, y + 0.5 * size),
        "-0.5ex" => (y - size, y),
        _ => (y - 0.8 * size, y + 0.2 * size),
    };
    let (left, right) = match anchor {
        Anchor::Start => (x, x + w),
        Anchor::Middle => (x - w / 2.0, x + w / 2.0),
        Anchor::End => (x - w, x),
    };
    let mut bbox = (left, top, right, bottom);
    let mut rotated = false;
    if let Some(t) = attr(tag, "transform") {
        // rotate(deg, cx, cy): turn the box's corners about the centre
        let args: Vec<f64> = t
            .trim_start_matches("rotate(")
            .trim_end_matches(')')
            .split(',')
            .filter_map(|v| v.trim().parse().ok())
            .collect();
        if let [deg, cx, cy] = args[..] {
            let (s, c) = deg.to_radians().sin_cos();
            let turn = |(px, py): (f64, f64)| {
                let (dx, dy) = (px - cx, py - cy);
                (cx + c * dx - s * dy, cy + s * dx + c * dy)
            };
            let corners = [(left, top), (right, top), (left, bottom), (right, bottom)].map(turn);
            let xs = corners.map(|p| p.0);
            let ys = corners.map(|p| p.1);
            let min = |v: [f64; 4]| v.into_iter().fold(f64::INFINITY, f64::min);
            let max = |v: [f64; 4]| v.into_iter().fold(f64::NEG_INFINITY, f64::max);
            bbox = (min(xs), min(ys), max(xs), max(ys));
            rotated = deg.rem_euclid(180.0) > 1.0;
        }
    }
    Some(Label {
        text,
        x,
        y,
        size,
        anchor,
        rotated,
        bbox,
    })
}

/// A tick label's look: a number, maybe signed, with an exponent, a unit suffix or a power of ten.
fn numeric(s: &str) -> bool {
    let s = s.trim();
    !s.is_empty()
        && s.chars()
            .any(|c| c.is_ascii_digit() || "⁰¹²³⁴⁵⁶⁷⁸⁹".contains(c))
        && s.chars()
            .all(|c| c.is_ascii_digit() || "⁰¹²³⁴⁵⁶⁷⁸⁹⁻−-+.,e×%kMG ".contains(c))
}

/// The rows (labels centred on one y: an x axis) and columns (labels whose boxes share a
/// vertical band: a y axis or a colour bar, whichever side they are anchored on) of ≥ 3 numeric
/// labels of one size; a row or column broken by a gap much wider than its usual spacing is two
/// (the axes of stacked or side-by-side panels).
fn groups<'a>(labels: &'a [Label], axes: &[Axis]) -> Vec<(bool, Vec<&'a Label>, Option<Axis>)> {
    let all: Vec<&Label> = labels
        .iter()
        .filter(|l| !l.rotated && numeric(&l.text))
        .collect();
    let mut out: Vec<(bool, Vec<&Label>, Option<Axis>)> = vec![];
    // the labels of each axis line (a panel's own axis)
    let mut on_axis: std::collections::BTreeMap<usize, Vec<&Label>> = Default::default();
    let mut ticks = vec![];
    for l in all {
        match axis_of(l, axes) {
            Some(a) => on_axis.entry(a).or_default().push(l),
            None => ticks.push(l),
        }
    }
    for (a, g) in on_axis {
        if g.len() >= 3 {
            out.push((axes[a].vertical, g, Some(axes[a])));
        }
    }
    // the rest (a colour bar, whose ticks have no axis line) by where they lie
    let same = |a: f64, b: f64| (a - b).abs() < 0.5;
    for column in [false, true] {
        let linked = |a: &Label, b: &Label| {
            if !same(a.size, b.size) {
                return false;
            }
            if column {
                let overlap = a.bbox.2.min(b.bbox.2) - a.bbox.0.max(b.bbox.0);
                let narrow = (a.bbox.2 - a.bbox.0).min(b.bbox.2 - b.bbox.0);
                a.anchor != Anchor::Middle && b.anchor != Anchor::Middle && overlap >= 0.5 * narrow
            } else {
                a.anchor == Anchor::Middle && b.anchor == Anchor::Middle && same(a.y, b.y)
            }
        };
        // connected components of `linked`
        let mut comp: Vec<usize> = (0..ticks.len()).collect();
        fn root(c: &mut [usize], i: usize) -> usize {
            let mut r = i;
            while c[r] != r {
                r = c[r];
            }
            c[i] = r;
            r
        }
        for i in 0..ticks.len() {
            for j in i + 1..ticks.len() {
                if linked(ticks[i], ticks[j]) {
                    let (a, b) = (root(&mut comp, i), root(&mut comp, j));
                    comp[a] = b;
                }
            }
        }
        let mut sets: std::collections::BTreeMap<usize, Vec<&Label>> = Default::default();
        for (i, &t) in ticks.iter().enumerate() {
            let r = root(&mut comp, i);
            sets.entry(r).or_default().push(t);
        }
        for (_, mut g) in sets {
            let at = |l: &Label| if column { l.y } else { l.x };
            g.sort_by(|a, b| at(a).total_cmp(&at(b)));
            let mut gaps: Vec<f64> = g.windows(2).map(|w| at(w[1]) - at(w[0])).collect();
            gaps.sort_by(f64::total_cmp);
            let usual = gaps.get(gaps.len() / 2).copied().unwrap_or(0.0);
            let mut part: Vec<&Label> = vec![];
            for l in g {
                if let Some(prev) = part.last() {
                    if at(l) - at(prev) > 1.8 * usual + 1.0 {
                        if part.len() >= 3 {
                            out.push((column, std::mem::take(&mut part), None));
                        }
                        part.clear();
                    }
                }
                part.push(l);
            }
            if part.len() >= 3 {
                out.push((column, part, None));
            }
        }
    }
    out
}

fn inside(p: (f64, f64), r: &[f64; 4]) -> bool {
    p.0 > r[0] + 1.0 && p.0 < r[0] + r[2] - 1.0 && p.1 > r[1] + 1.0 && p.1 < r[1] + r[3] - 1.0
}

/// Whether the segment a–b passes through the rectangle's interior (sampled: marks are pixels).
fn crosses(a: (f64, f64), b: (f64, f64), r: &[f64; 4]) -> bool {
    let n = ((b.0 - a.0).abs().max((b.1 - a.1).abs()) / 2.0)
        .ceil()
        .max(1.0) as usize;
    (0..=n).any(|k| {
        let t = k as f64 / n as f64;
        inside((a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1)), r)
    })
}

/// Everything the lint finds in one SVG document.
pub fn lint_svg(svg: &str) -> Vec<Finding> {
    let ((w, h), labels, marks, legends, axes) = parse(svg);
    let mut found = vec![];
    let tol = 1.0;
    for l in &labels {
        let (x0, y0, x1, y1) = l.bbox;
        if x0 < -tol || y0 < -tol || x1 > w + tol || y1 > h + tol {
            found.push(Finding {
                rule: "outside",
                what: format!(
                    "\"{}\" spans x {x0:.0}..{x1:.0}, y {y0:.0}..{y1:.0} on a {w}×{h} canvas",
                    l.text
                ),
            });
        }
    }
    // text over text: two labels whose boxes share more than a third of the smaller one
    for (i, a) in labels.iter().enumerate() {
        for b in &labels[i + 1..] {
            let ix = a.bbox.2.min(b.bbox.2) - a.bbox.0.max(b.bbox.0);
            let iy = a.bbox.3.min(b.bbox.3) - a.bbox.1.max(b.bbox.1);
            let area = |l: &Label| (l.bbox.2 - l.bbox.0) * (l.bbox.3 - l.bbox.1);
            if ix > 0.0 && iy > 0.0 && ix * iy > area(a).min(area(b)) / 3.0 {
                found.push(Finding {
                    rule: "overlap",
                    what: format!("\"{}\" is printed over \"{}\"", a.text, b.text),
                });
            }
        }
    }
    // a text across an axis line (a colour bar's label over the bar's edge)
    for l in &labels {
        let (x0, y0, x1, y1) = l.bbox;
        if let Some(a) = axes.iter().find(|a| {
            let (lo, hi, c0, c1) = if a.vertical {
                (x0, x1, y0, y1)
            } else {
                (y0, y1, x0, x1)
            };
            a.at > lo + 1.0 && a.at < hi - 1.0 && c1 > a.from + 1.0 && c0 < a.to - 1.0
        }) {
            found.push(Finding {
                rule: "overlap",
                what: format!(
                    "\"{}\" crosses the {} axis line at {:.0}",
                    l.text,
                    if a.vertical { "vertical" } else { "horizontal" },
                    a.at
                ),
            });
        }
    }
    for (column, g, axis) in groups(&labels, &axes) {
        let mut texts: Vec<&str> = g.iter().map(|l| l.text.trim()).collect();
        texts.sort_unstable();
        for pair in texts.windows(2) {
            if pair[0] == pair[1] {
                found.push(Finding {
                    rule: "alike",
                    what: format!(
                        "two labels of one {} read \"{}\"",
                        if column {
                            "column (a y axis or colour bar)"
                        } else {
                            "row (an x axis)"
                        },
                        pair[0]
                    ),
                });
            }
        }
        // a title beside the axis: below a row; beside a column (rotated) or above it (a bar's)
        let (lo, hi) = g
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), l| {
                if column {
                    (a.min(l.bbox.1), b.max(l.bbox.3))
                } else {
                    (a.min(l.bbox.0), b.max(l.bbox.2))
                }
            });
        let titled = labels.iter().any(|t| {
            if numeric(&t.text) {
                return false;
            }
            let (x0, y0, x1, y1) = t.bbox;
            if column {
                let (left, right) = g
                    .iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), l| {
                        (a.min(l.bbox.0), b.max(l.bbox.2))
                    });
                // a y axis's title (rotated, or a 3-D z axis's word) at its side
                let beside = y1 > lo
                    && y0 < hi
                    && (x1 <= left + 2.0 && left - x1 < 120.0
                        || x0 >= right - 2.0 && x0 - right < 120.0);
                // a colour bar's name on top, above its first label or its axis line (a bar's
                // first label may sit well below its top, where no tick falls)
                let top = axis.map_or(lo, |a| a.from.min(lo));
                let above =
                    y1 <= lo + 2.0 && top - y1 < 200.0 && x1 > left - 60.0 && x0 < right + 60.0;
                beside || above
            } else {
                let base = g.iter().map(|l| l.bbox.3).fold(f64::NEG_INFINITY, f64::max);
                y0 >= base - 2.0 && y0 - base < 80.0 && x1 > lo && x0 < hi
            }
        });
        if !titled {
            found.push(Finding {
                rule: "untitled-axis",
                what: format!(
                    "the {} of ticks {}… has no title beside it",
                    if column { "column" } else { "row" },
                    g.iter()
                        .take(3)
                        .map(|l| l.text.trim())
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            });
        }
    }
    // a legend over data: a mark drawn before the legend's box that reaches inside it. A field's
    // filled cells (hundreds of rects) are the ground a legend has to sit on somewhere
    let cells = marks.iter().filter(|(_, m)| m.kind == "rect").count();
    // a field's cells tile the plot: 25 or more rects of one size (bars differ in height)
    let size_of = |m: &Mark| {
        let (x0, y0) = m.points[0];
        let (x1, y1) = m.points[3];
        (
            ((x1 - x0) * 2.0).round() as i64,
            ((y1 - y0) * 2.0).round() as i64,
        )
    };
    let mut sizes: std::collections::HashMap<(i64, i64), usize> = Default::default();
    for (_, m) in marks.iter().filter(|(_, m)| m.kind == "rect") {
        *sizes.entry(size_of(m)).or_default() += 1;
    }
    let tiled = |m: &Mark| sizes.get(&size_of(m)).is_some_and(|&n| n >= 25);
    for (at, r) in &legends {
        let hit = marks
            .iter()
            .filter(|(k, _)| k < at)
            .find(|(_, m)| match m.kind {
                "rect" if cells > 300 || tiled(m) => false,
                "rect" => {
                    let (x0, y0) = m.points[0];
                    let (x1, y1) = m.points[3];
                    // a band of a field (a constant one is a single rect over the plot) is
                    // ground a legend sits on, not a bar it hides
                    let field = (x1 - x0) * (y1 - y0) > 4.0 * r[2] * r[3];
                    !field
                        && x0 < r[0] + r[2] - 1.0
                        && x1 > r[0] + 1.0
                        && y0 < r[1] + r[3] - 1.0
                        && y1 > r[1] + 1.0
                }
                "marker" => m.points.iter().any(|&p| inside(p, r)),
                _ => m.points.windows(2).any(|s| crosses(s[0], s[1], r)),
            });
        if let Some((_, m)) = hit {
            found.push(Finding {
                rule: "legend-over-data",
                what: format!(
                    "the legend at x {:.0}..{:.0}, y {:.0}..{:.0} covers a {} ({})",
                    r[0],
                    r[0] + r[2],
                    r[1],
                    r[1] + r[3],
                    m.kind,
                    m.colour
                ),
            });
        }
    }
    found
}

/// Every SVG under `dir`, linted: each file with what was found in it (files without findings
/// left out), in path order.
pub fn lint_dir(dir: &Path) -> std::io::Result<Vec<(PathBuf, Vec<Finding>)>> {
    let mut files = vec![];
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d)? {
            let p = e?.path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x == "svg") {
                files.push(p);
            }
        }
    }
    files.sort();
    let mut out = vec![];
    for f in files {
        let found = lint_svg(&std::fs::read_to_string(&f)?);
        if !found.is_empty() {
            out.push((f, found));
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn svg(body: &str) -> String {
        format!("<svg width=\"400\" height=\"300\" viewBox=\"0 0 400 300\" xmlns=\"http://www.w3.org/2000/svg\">\n{body}\n</svg>")
    }

    fn text(x: f64, y: f64, anchor: &str, dy: &str, s: &str) -> String {
        format!("<text x=\"{x}\" y=\"{y}\" dy=\"{dy}\" text-anchor=\"{anchor}\" font-family=\"sans-serif\" font-size=\"14\" opacity=\"1\" fill=\"#000000\">\n{s}\n</text>")
    }

    /// A small chart: a y axis of ticks 0, 1, 2 with its rotated title, an x axis with its title.
    fn chart(extra: &str) -> String {
        let mut b = String::new();
        for (k, v) in ["0", "1", "2"].iter().enumerate() {
            b += &text(60.0, 250.0 - 100.0 * k as f64, "end", "0.5ex", v);
            b += &text(100.0 + 100.0 * k as f64, 262.0, "middle", "0.76em", v);
        }
        b += "<text x=\"15\" y=\"150\" dy=\"0.76em\" text-anchor=\"middle\" font-family=\"sans-serif\" font-size=\"14\" opacity=\"1\" fill=\"#000000\" transform=\"rotate(270, 15, 150)\">\nloss\n</text>";
        b += &text(200.0, 295.0, "middle", "-0.5ex", "step");
        b += extra;
        svg(&b)
    }

    #[test]
    fn a_clean_chart_has_nothing_to_say() {
        assert_eq!(lint_svg(&chart("")), vec![]);
    }

    #[test]
    fn a_title_past_the_edge_is_outside() {
        let long = "A very long title that the canvas cannot hold from one edge to the other";
        let f = lint_svg(&chart(&text(200.0, 5.0, "middle", "0.76em", long)));
        assert_eq!(f.len(), 1, "{f:?}");
        assert_eq!(f[0].rule, "outside");
        // the same title wrapped in two lines fits
        let two = text(
            200.0,
            5.0,
            "middle",
            "0.76em",
            "A very long title that the canvas",
        ) + &text(
            200.0,
            22.0,
            "middle",
            "0.76em",
            "cannot hold from edge to edge",
        );
        assert_eq!(lint_svg(&chart(&two)), vec![]);
    }

    #[test]
    fn two_equal_labels_of_one_bar_are_alike() {
        let bar: String = ["223.3379", "223.3379", "223.3380"]
            .iter()
            .enumerate()
            .map(|(k, v)| text(318.0, 250.0 - 80.0 * k as f64, "start", "0.5ex", v))
            .collect::<String>()
            + &text(350.0, 20.0, "middle", "0.76em", "actor loss");
        let f = lint_svg(&chart(&bar));
        assert_eq!(
            f.iter().map(|f| f.rule).collect::<Vec<_>>(),
            ["alike"],
            "{f:?}"
        );
        // offsets from a stated base tell them apart
        let bar: String = ["+0", "+1e-12", "+2e-12"]
            .iter()
            .enumerate()
            .map(|(k, v)| text(318.0, 250.0 - 80.0 * k as f64, "start", "0.5ex", v))
            .collect::<String>()
            + &text(330.0, 20.0, "middle", "0.76em", "loss − 223.3");
        assert_eq!(lint_svg(&chart(&bar)), vec![]);
    }

    #[test]
    fn an_axis_without_a_title_is_untitled() {
        let mut b = String::new();
        for (k, v) in ["0", "5", "10"].iter().enumerate() {
            b += &text(100.0 + 100.0 * k as f64, 262.0, "middle", "0.76em", v);
        }
        let f = lint_svg(&svg(&b));
        assert_eq!(
            f.iter().map(|f| f.rule).collect::<Vec<_>>(),
            ["untitled-axis"],
            "{f:?}"
        );
    }

    #[test]
    fn a_legend_over_a_line_is_over_data_and_one_beside_it_is_not() {
        let line = "<polyline fill=\"none\" opacity=\"1\" stroke=\"#1F77B4\" stroke-width=\"2\" points=\"80,60 150,70 220,200 300,240 \"/>";
        let legend = |x: f64, y: f64| {
            format!("<rect x=\"{x}\" y=\"{y}\" width=\"60\" height=\"30\" opacity=\"0.9\" fill=\"#FFFFFF\" stroke=\"none\"/>\n<rect x=\"{x}\" y=\"{y}\" width=\"60\" height=\"30\" opacity=\"0.5\" fill=\"none\" stroke=\"#000000\"/>\n<polyline fill=\"none\" opacity=\"1\" stroke=\"#1F77B4\" stroke-width=\"3\" points=\"{},{} {},{} \"/>", x + 5.0, y + 15.0, x + 20.0, y + 15.0)
        };
        let f = lint_svg(&chart(&format!("{line}\n{}", legend(120.0, 50.0))));
        assert_eq!(
            f.iter().map(|f| f.rule).collect::<Vec<_>>(),
            ["legend-over-data"],
            "{f:?}"
        );
        // the same legend in the empty corner; its own swatch, drawn after it, is not data
        assert_eq!(
            lint_svg(&chart(&format!("{line}\n{}", legend(300.0, 40.0)))),
            vec![]
        );
    }

    #[test]
    fn a_faint_straight_isoline_under_a_legend_is_no_axis_line() {
        // a coarse grid's isoline runs straight down a cell: faint, under the legend's text
        let entry = text(150.0, 100.0, "start", "0.5ex", "sharpness ring, ε = 0.1");
        let line = |opacity: &str| {
            format!("<polyline fill=\"none\" opacity=\"{opacity}\" stroke=\"#000000\" stroke-width=\"1\" points=\"178,40 178,160 \"/>")
        };
        assert_eq!(
            lint_svg(&chart(&format!("{}\n{entry}", line("0.45")))),
            vec![]
        );
        // an opaque one is an axis (a colour bar's edge), and a label across it is found
        let f = lint_svg(&chart(&format!("{}\n{entry}", line("1"))));
        assert_eq!(
            f.iter().map(|f| f.rule).collect::<Vec<_>>(),
            ["overlap"],
            "{f:?}"
        );
    }
}
