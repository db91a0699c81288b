//! Shared machinery: atomic PNG + SVG output, ranges, colours, number labels
//! and the colour bar used by the landscape figures.

use crate::text::{self, Glyphs};
use crate::FigureError;
use plotters::coord::Shift;
use plotters::element::ComposedElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::error::Error;
use std::ffi::OsString;
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

pub(crate) type DrawResult = Result<(), Box<dyn Error>>;

/// A figure that can be drawn on any plotters backend.
pub(crate) trait Figure {
    fn size(&self) -> (u32, u32);
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static;

    /// The SVG version; the same drawing unless a figure thins its vector output.
    fn draw_svg<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        self.draw(root)
    }
}

/// `STEM.ext`, keeping any dots already in the stem.
fn with_ext(stem: &Path, ext: &str) -> PathBuf {
    let mut s = OsString::from(stem.as_os_str());
    s.push(".");
    s.push(ext);
    PathBuf::from(s)
}

/// A unique temporary sibling of `target` that keeps its extension (the PNG encoder needs it).
fn temp_for(target: &Path, ext: &str) -> PathBuf {
    static COUNTER: AtomicUsize = AtomicUsize::new(0);
    let name = target.file_name().map(|n| n.to_string_lossy().into_owned());
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    target.with_file_name(format!(
        ".{}.{}-{n}.tmp.{ext}",
        name.unwrap_or_default(),
        std::process::id()
    ))
}

/// Draws `fig` into `STEM.png` and `STEM.svg`, each via a temporary file renamed into place.
pub(crate) fn save(stem: &Path, fig: &impl Figure) -> Result<(), FigureError> {
    text::register();
    let size = fig.size();
    let png = with_ext(stem, "png");
    let svg = with_ext(stem, "svg");
    let fail = |path: &Path, e: &dyn std::fmt::Display| FigureError::Write {
        path: path.display().to_string(),
        message: e.to_string(),
    };
    if let Some(dir) = png.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| fail(&png, &e))?;
    }

    let tmp = temp_for(&png, "png");
    let drawn = (|| -> DrawResult {
        let mut rgb = vec![0u8; 3 * size.0 as usize * size.1 as usize];
        {
            let root = Glyphs(BitMapBackend::with_buffer(&mut rgb, size)).into_drawing_area();
            root.fill(&WHITE)?;
            fig.draw(&root)?;
            root.present()?;
        }
        write_png(&tmp, size, &rgb)?;
        Ok(())
    })()
    .and_then(|()| Ok(std::fs::rename(&tmp, &png)?));
    if let Err(e) = drawn {
        let _ = std::fs::remove_file(&tmp);
        return Err(fail(&png, &e));
    }

    let mut text = String::new();
    (|| -> DrawResult {
        let root = SVGBackend::with_string(&mut text, size).into_drawing_area();
        root.fill(&WHITE)?;
        crate::stroke::vector(|| fig.draw_svg(&root))?;
        root.present()?;
        Ok(())
    })()
    .map_err(|e| fail(&svg, &e))?;
    // subscripts as tspans (plotters writes a text's content as given)
    let text = text::typeset_svg(&text);
    let tmp = temp_for(&svg, "svg");
    std::fs::write(&tmp, text)
        .and_then(|()| std::fs::rename(&tmp, &svg))
        .map_err(|e| {
            let _ = std::fs::remove_file(&tmp);
            fail(&svg, &e)
        })
}

/// `rgb` (8-bit RGB rows, `size` pixels) as a PNG at `path`. The pixels are the backend's own;
/// the encoding is the `png` crate's default deflate with adaptive filters, which took
/// `reproduce chapter2`'s figures from 108 MB (the image crate's defaults) to 57 MB, the same
/// as its best deflate in 8 s less (docs/decisions.md).
fn write_png(path: &Path, size: (u32, u32), rgb: &[u8]) -> DrawResult {
    let f = std::io::BufWriter::new(std::fs::File::create(path)?);
    let mut enc = png::Encoder::new(f, size.0, size.1);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    enc.set_compression(png::Compression::Default);
    enc.set_filter(png::FilterType::Paeth);
    enc.set_adaptive_filter(png::AdaptiveFilterType::Adaptive);
    let mut w = enc.write_header()?;
    w.write_image_data(rgb)?;
    w.finish()?;
    Ok(())
}

/// Draws every figure in `figs` (all of the first one's size) as one frame of a looping GIF at
/// `path`, `delay_ms` a frame, via a temporary file renamed into place.
pub(crate) fn save_gif<F: Figure>(
    path: &Path,
    figs: &[F],
    delay_ms: u32,
) -> Result<(), FigureError> {
    text::register();
    let fail = |e: &dyn std::fmt::Display| FigureError::Write {
        path: path.display().to_string(),
        message: e.to_string(),
    };
    let Some(size) = figs.first().map(Figure::size) else {
        return Err(fail(&"a movie needs at least one frame"));
    };
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| fail(&e))?;
    }
    let tmp = temp_for(path, "gif");
    let (w, h) = (size.0 as u16, size.1 as u16);
    let drawn = (|| -> DrawResult {
        let mut gif = gif::Encoder::new(std::fs::File::create(&tmp)?, w, h, &[])?;
        gif.set_repeat(gif::Repeat::Infinite)?;
        for f in figs {
            let mut rgb = vec![0u8; 3 * w as usize * h as usize];
            {
                let root = Glyphs(BitMapBackend::with_buffer(&mut rgb, size)).into_drawing_area();
                root.fill(&WHITE)?;
                f.draw(&root)?;
                root.present()?;
            }
            let (palette, pixels) = palette_of(&rgb);
            let mut frame = gif::Frame::from_palette_pixels(w, h, &pixels, &palette, None);
            frame.delay = (delay_ms / 10) as u16; // GIF counts hundredths of a second
            gif.write_frame(&frame)?;
        }
        Ok(())
    })()
    .and_then(|()| Ok(std::fs::rename(&tmp, path)?));
    drawn.map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        fail(&e)
    })
}

/// A GIF's 256-colour palette for an RGB image, and each pixel's index in it. A figure is mostly
/// flat colours (bands, background, lines), so the 256 most frequent colours are kept exactly
/// and each other one (the anti-aliased edges) takes its nearest; a general quantiser (NeuQuant)
/// shifts the flat colours themselves, so that a movie's bands no longer match its colour bar.
/// Ties keep the colour's value order, so the same image gives the same bytes.
fn palette_of(rgb: &[u8]) -> (Vec<u8>, Vec<u8>) {
    use std::collections::HashMap;
    let mut count: HashMap<[u8; 3], usize> = HashMap::new();
    for p in rgb.chunks_exact(3) {
        *count.entry([p[0], p[1], p[2]]).or_default() += 1;
    }
    let mut by_count: Vec<([u8; 3], usize)> = count.into_iter().collect();
    by_count.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
    let palette: Vec<[u8; 3]> = by_count.iter().take(256).map(|c| c.0).collect();
    let nearest = |c: [u8; 3]| {
        let d = |p: &[u8; 3]| {
            (0..3)
                .map(|i| (p[i] as i32 - c[i] as i32).pow(2))
                .sum::<i32>()
        };
        (0..palette.len())
            .min_by_key(|&k| (d(&palette[k]), k))
            .unwrap_or(0) as u8
    };
    let index: HashMap<[u8; 3], u8> = by_count.iter().map(|c| (c.0, nearest(c.0))).collect();
    let pixels = rgb
        .chunks_exact(3)
        .map(|p| index[&[p[0], p[1], p[2]]])
        .collect();
    (palette.concat(), pixels)
}

/// Tick labels: plotters draws a font of size n at 0.806·n px, so 18 gives 14.5 px, legible
/// at a paper column's width (13 gave 10.5 px, about 5 pt there).
pub(crate) const TICK: u32 = 18;
/// Axis names.
pub(crate) const AXIS: u32 = 20;

pub(crate) fn font(size: u32) -> TextStyle<'static> {
    ("sans-serif", size).into_font().color(&BLACK)
}

/// Writes `text` centred in `area` (pixel coordinates), e.g. the "no finite data" note.
pub(crate) fn note<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, text: &str) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let (w, h) = area.dim_in_pixel();
    let style = font(18)
        .color(&RGBColor(110, 110, 110))
        .pos(Pos::new(HPos::Center, VPos::Center));
    area.draw(&Text::new(
        text.to_string(),
        (w as i32 / 2, h as i32 / 2),
        style,
    ))?;
    Ok(())
}

pub(crate) const NO_DATA: &str = "no finite data";

/// Whether a data value is drawn: finite and at most 1e300 in magnitude (so that spans and
/// paddings of axis ranges stay finite); everything else is skipped like NaN.
pub(crate) fn finite(v: f64) -> bool {
    v.abs() <= 1e300
}

/// The min..max of the [`finite`] values, padded so that the range is never empty.
pub(crate) fn padded_range(values: impl IntoIterator<Item = f64>, frac: f64) -> Option<Range<f64>> {
    let (lo, hi) = values
        .into_iter()
        .filter(|&v| finite(v))
        .fold(None, |acc: Option<(f64, f64)>, v| {
            Some(acc.map_or((v, v), |(lo, hi)| (lo.min(v), hi.max(v))))
        })?;
    let span = hi - lo;
    let pad = if span > f64::EPSILON * hi.abs().max(lo.abs()) {
        span * frac
    } else if lo != 0.0 {
        lo.abs() * 0.1
    } else {
        1.0
    };
    Some(lo - pad..hi + pad)
}

/// Categorical line colours (the "tab10" palette).
pub(crate) fn palette(i: usize) -> RGBColor {
    const C: [(u8, u8, u8); 10] = [
        (31, 119, 180),
        (255, 127, 14),
        (44, 160, 44),
        (214, 39, 40),
        (148, 103, 189),
        (140, 86, 75),
        (227, 119, 194),
        (127, 127, 127),
        (188, 189, 34),
        (23, 190, 207),
    ];
    let (r, g, b) = C[i % C.len()];
    RGBColor(r, g, b)
}

/// A viridis-like colour map on t in [0, 1] (piecewise linear through nine viridis samples).
pub(crate) fn viridis(t: f64) -> RGBColor {
    const K: [(f64, f64, f64); 9] = [
        (68., 1., 84.),
        (72., 40., 120.),
        (62., 73., 137.),
        (49., 104., 142.),
        (38., 130., 142.),
        (31., 158., 137.),
        (53., 183., 121.),
        (110., 206., 88.),
        (253., 231., 37.),
    ];
    let x = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    } * 8.0;
    let i = (x.floor() as usize).min(7);
    let f = x - i as f64;
    let (a, b) = (K[i], K[i + 1]);
    let mix = |p: f64, q: f64| (p + (q - p) * f).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// Tick label on an axis spanning `span`: five significant digits, more where the span is small
/// beside the values (so that ticks of 12345.67..12345.69 stay apart), and "0" for what is zero
/// up to the floating-point noise of plotters' tick positions (`span` 0, as for log axes, snaps
/// nothing and adds no digits).
pub(crate) fn tick(v: f64, span: f64) -> String {
    if v.abs() <= 1e-9 * span {
        return "0".into();
    }
    // digits down to a tenth of the span (about a tick step)
    let needed = v.abs().log10().floor() - (span / 10.0).log10().floor() + 1.0;
    let sig = if span > 0.0 && needed.is_finite() {
        needed.clamp(5.0, 12.0) as usize
    } else {
        5
    };
    fmt_sig(v, sig)
}

/// `v` with at most `sig` (≥ 1) significant digits, trailing zeros dropped; exponent form
/// for tiny or huge values.
pub(crate) fn fmt_sig(v: f64, sig: usize) -> String {
    let a = v.abs();
    if a == 0.0 {
        return "0".into();
    }
    let trim = |s: String| {
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        }
    };
    if (1e-3..1e5).contains(&a) {
        let decimals = (sig as f64 - 1.0 - a.log10().floor()).max(0.0) as usize;
        trim(format!("{v:.decimals$}"))
    } else {
        let s = format!("{:.*e}", sig.min(3) - 1, v);
        let (mantissa, exp) = s.split_once('e').unwrap_or((&s, "0"));
        format!("{}e{exp}", trim(mantissa.to_string()))
    }
}

/// The legend of a chart's labelled series, in the one style every figure uses.
pub(crate) fn legend<'a, DB: DrawingBackend + 'a, CT: plotters::coord::CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    position: SeriesLabelPosition,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    chart
        .configure_series_labels()
        .position(position)
        .label_font(font(14))
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK.mix(0.5))
        .draw()?;
    Ok(())
}

/// Where a legend hides the fewest of these points (given normalised to [0, 1]²).
pub(crate) fn quiet_corner(points: impl Iterator<Item = (f64, f64)>) -> SeriesLabelPosition {
    let mut counts = [0usize; 4]; // upper right, upper left, lower right, lower left
    for (x, y) in points {
        let (right, left, up, low) = (x > 0.6, x < 0.4, y > 0.6, y < 0.4);
        for (i, hit) in [right && up, left && up, right && low, left && low]
            .into_iter()
            .enumerate()
        {
            counts[i] += usize::from(hit);
        }
    }
    match (0..4).min_by_key(|&i| counts[i]) {
        Some(1) => SeriesLabelPosition::UpperLeft,
        Some(2) => SeriesLabelPosition::LowerRight,
        Some(3) => SeriesLabelPosition::LowerLeft,
        _ => SeriesLabelPosition::UpperRight,
    }
}

/// A vertical colour bar: `cells` (from, to, colour) on the scale `y`, labelled at `ticks`
/// (position on `y`, text), named `title`. Its width is measured from its texts
/// ([`ColorBar::width`]): a figure gives it that much of its right side, so no label crosses
/// the canvas or a neighbouring panel.
pub(crate) struct ColorBar {
    /// the labels' scale (its base, if the labels are offsets)
    pub scale: Option<crate::labels::Scale>,
    pub y: Range<f64>,
    pub cells: Vec<(f64, f64, RGBColor)>,
    pub ticks: Vec<(f64, String)>,
    pub title: String,
}

/// The colour bar's layout in pixels: the bar's left edge and width, the gap to the labels, the
/// margin right of the longest label, the least width, and the bar's top and bottom margins.
const BAR_LEFT: i32 = 15;
const BAR_WIDTH: i32 = 20;
const BAR_GAP: i32 = 8;
const BAR_RIGHT: i32 = 10;
pub(crate) const BAR_MIN_WIDTH: u32 = 130;
const BAR_TOP: i32 = 50;
const BAR_BOTTOM: i32 = 55;
/// A title line's height in the bar's title.
const TITLE_LINE: i32 = 24;

impl ColorBar {
    /// The continuous bar of a linear scale `lo..hi`: viridis, labelled at `n` plotters key
    /// points in one format ([`crate::labels::ticks`]); the title carries the base when the
    /// labels are offsets from one. A constant scale (`lo == hi`) is one flat band, one label.
    pub(crate) fn gradient(lo: f64, hi: f64, n: usize, name: &str) -> ColorBar {
        if lo == hi || !(hi - lo).is_finite() {
            let scale = crate::labels::levels(&[lo]);
            return ColorBar {
                scale: None,
                y: 0.0..1.0,
                cells: vec![(0.0, 1.0, viridis(0.5))],
                ticks: vec![(0.5, scale.labels[0].clone())],
                title: name.to_string(),
            };
        }
        let keys = key_points(lo, hi, n);
        let scale = crate::labels::ticks(&keys);
        ColorBar {
            y: lo..hi,
            cells: gradient_cells(lo, hi),
            ticks: keys.into_iter().zip(scale.labels.iter().cloned()).collect(),
            title: scale.title(name),
            scale: Some(scale),
        }
    }

    /// The title in lines: broken before " − base" when one line is wider than the bar's least
    /// width.
    fn title_lines(&self) -> Vec<String> {
        let fits = text::text_width(&self.title, AXIS as f64) + 10.0 <= BAR_MIN_WIDTH as f64;
        match (fits, self.title.split_once(" − ")) {
            (false, Some((name, base))) => vec![name.to_string(), format!("− {base}")],
            _ => vec![self.title.clone()],
        }
    }

    /// The width the bar needs: its longest label and its title measured in the bundled font.
    pub(crate) fn width(&self) -> u32 {
        let label = self
            .ticks
            .iter()
            .map(|(_, t)| text::text_width(t, TICK as f64))
            .fold(0.0, f64::max);
        let title = self
            .title_lines()
            .iter()
            .map(|t| text::text_width(t, AXIS as f64))
            .fold(0.0, f64::max);
        let need = (BAR_LEFT + BAR_WIDTH + BAR_GAP + BAR_RIGHT) as f64 + label;
        (need.max(title + 10.0).ceil() as u32).max(BAR_MIN_WIDTH)
    }

    pub(crate) fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        let (w, h) = area.dim_in_pixel();
        let lines = self.title_lines();
        for (k, line) in lines.iter().enumerate() {
            area.draw(&Text::new(
                line.clone(),
                (w as i32 / 2, 12 + k as i32 * TITLE_LINE),
                font(AXIS).pos(Pos::new(HPos::Center, VPos::Top)),
            ))?;
        }
        let top = BAR_TOP + (lines.len() as i32 - 1) * TITLE_LINE;
        let bottom = (h as i32 - BAR_BOTTOM).max(top + 1);
        let (y0, y1) = (self.y.start, self.y.end);
        let at = |v: f64| {
            let f = if y1 > y0 { (y1 - v) / (y1 - y0) } else { 0.5 };
            top + (f.clamp(0.0, 1.0) * (bottom - top) as f64).round() as i32
        };
        for &(a, b, c) in &self.cells {
            area.draw(&Rectangle::new(
                [(BAR_LEFT, at(b)), (BAR_LEFT + BAR_WIDTH, at(a))],
                c.filled(),
            ))?;
        }
        let style = font(TICK).pos(Pos::new(HPos::Left, VPos::Center));
        for (v, t) in &self.ticks {
            let p = (BAR_LEFT + BAR_WIDTH + BAR_GAP, at(*v));
            area.draw(&Text::new(t.clone(), p, style.clone()))?;
        }
        Ok(())
    }
}

/// plotters' key points (its tick positions) of a linear axis over `lo..hi`, at most `n`.
pub(crate) fn key_points(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    use plotters::coord::ranged1d::Ranged;
    let r: plotters::coord::types::RangedCoordf64 = (lo..hi).into();
    r.key_points(n)
}

#[derive(Clone, Copy)]
pub(crate) enum Mark {
    Dot,
    OffPlane,
    Start,
    Middle,
    End,
}

pub(crate) type Marker<C, DB> =
    ComposedElement<C, DB, Polygon<(i32, i32)>, PathElement<(i32, i32)>>;

/// A path marker at `at` (chart coordinates on the plot, pixels in the legend): a filled outline.
pub(crate) fn mark<C, DB: DrawingBackend>(kind: Mark, at: C) -> Marker<C, DB> {
    let ring = |r: f64, n: usize, phase: f64| -> Vec<(i32, i32)> {
        let angle = |k: usize| phase + k as f64 * std::f64::consts::TAU / n as f64;
        (0..=n)
            .map(|k| {
                (
                    (r * angle(k).cos()).round() as i32,
                    (r * angle(k).sin()).round() as i32,
                )
            })
            .collect()
    };
    let up = -std::f64::consts::FRAC_PI_2;
    let (shape, fill, line) = match kind {
        Mark::Dot => (ring(3.0, 12, 0.0), WHITE.filled(), BLACK.stroke_width(1)),
        Mark::OffPlane => (
            ring(5.0, 16, 0.0),
            TRANSPARENT.filled(),
            RGBColor(90, 90, 90).stroke_width(2),
        ),
        Mark::Start => (
            ring(8.0, 20, 0.0),
            RGBColor(40, 170, 60).filled(),
            BLACK.stroke_width(1),
        ),
        Mark::Middle => (
            ring(9.0, 4, up / 2.0),
            RGBColor(255, 140, 0).filled(),
            BLACK.stroke_width(1),
        ),
        Mark::End => (ring(10.0, 3, up), RED.filled(), BLACK.stroke_width(1)),
    };
    EmptyElement::at(at) + Polygon::new(shape.clone(), fill) + PathElement::new(shape, line)
}

/// Colour bar bands for viridis over `lo..hi` (a continuous scale).
pub(crate) fn gradient_cells(lo: f64, hi: f64) -> Vec<(f64, f64, RGBColor)> {
    (0..64)
        .map(|k| {
            let (t0, t1) = (k as f64 / 64.0, (k + 1) as f64 / 64.0);
            (
                lo + t0 * (hi - lo),
                lo + t1 * (hi - lo),
                viridis((t0 + t1) / 2.0),
            )
        })
        .collect()
}

/// Whether `y` can go on a log axis (positive, within 1e-100..=1e100).
pub(crate) fn loggable(y: f64) -> bool {
    (1e-100..=1e100).contains(&y)
}

/// A log axis range for the (already [`loggable`]) `ys`, padded by 5 % of the decades and
/// widened to whole decades when no power of ten (no labelled tick) is inside; 1..10 if none.
pub(crate) fn log_range(ys: impl IntoIterator<Item = f64>) -> Range<f64> {
    padded_range(ys.into_iter().map(f64::log10), 0.05).map_or(1.0..10.0, |r| {
        let (lo, hi) = match r.start.ceil() > r.end {
            true => (r.start.floor(), r.end.ceil()),
            false => (r.start, r.end),
        };
        10f64.powf(lo)..10f64.powf(hi)
    })
}

/// Most markers an SVG gets; beyond this a scatter's SVG shows an even subset (the PNG all).
pub(crate) const SVG_MARKERS: usize = 20_000;

/// Of markers drawn in order, those still visible: of several of the same size at the same
/// pixel in the same colour the last one covers the others exactly, so only it is kept.
pub(crate) fn uncovered<T>(
    markers: Vec<((i32, i32), RGBColor, T)>,
) -> Vec<((i32, i32), RGBColor, T)> {
    let mut seen = std::collections::HashSet::new();
    let mut kept: Vec<_> = markers
        .into_iter()
        .rev()
        .filter(|(at, c, _)| seen.insert((*at, *c)))
        .collect();
    kept.reverse();
    kept
}

/// At most `max` of `items`, evenly spaced, in order.
pub(crate) fn thin<T>(items: Vec<T>, max: usize) -> Vec<T> {
    let n = items.len();
    if n <= max {
        return items;
    }
    let mut next = 0; // index of the next item to keep: ⌊k·n/max⌋ for k = 0, 1, …
    let mut k = 0;
    items
        .into_iter()
        .enumerate()
        .filter(|&(i, _)| {
            let keep = i == next;
            if keep {
                k += 1;
                next = k * n / max;
            }
            keep
        })
        .map(|(_, t)| t)
        .collect()
}

/// The note a thinned SVG carries, e.g. "SVG shows 20000 of 31000 points (the PNG all)".
pub(crate) fn thinned_note<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    shown: usize,
    of: usize,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let style = font(13).color(&RGBColor(110, 110, 110));
    let text = format!("SVG shows {shown} of {of} points (the PNG all)");
    area.draw(&Text::new(text, (8, 6), style))?;
    Ok(())
}
