//! The bundled font: registered with plotters as "sans-serif" (used for text layout and by the
//! SVG backend, which writes `<text>` elements), and a bitmap backend wrapper that rasterises
//! text itself. plotters 0.3.7's ab_glyph renderer drops each glyph's left side bearing, which
//! makes letters collide ("Tr") or drift apart; [`Glyphs`] places glyph outlines where the font
//! says, with the same layout box plotters computed (so anchors and rotations still line up).
//!
//! Two pieces of notation are typeset (issue 34: "J̃_H" drew as a J fused with its tilde and a
//! literal "_H"): a **subscript**, written `_X` (one letter or digit after a letter, ending the
//! word: `J̃_H`, `e_c²`, never `basin_area`), drawn at [`SUB`] of the size below the baseline
//! and, in the SVG, as a `<tspan>` ([`svg_markup`]); and a **combining mark** (U+0300–U+036F),
//! centred over the glyph before it and raised clear of a capital (the font's own marks sit at
//! lowercase height, and ab_glyph applies no mark positioning). [`text_width`] measures the
//! text as drawn, so layout and the lint agree with the PNG.

use ab_glyph::{point, Font, FontRef, ScaleFont};
use plotters::style::FontStyle;
use plotters_backend::text_anchor::{HPos, VPos};
use plotters_backend::{
    BackendColor, BackendCoord, BackendStyle, BackendTextStyle, DrawingBackend, DrawingErrorKind,
};
use std::sync::OnceLock;

static FONT_BYTES: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

/// The parsed bundled font; also registers it with plotters on first use.
fn font() -> &'static FontRef<'static> {
    static FONT: OnceLock<FontRef<'static>> = OnceLock::new();
    FONT.get_or_init(|| {
        // both parse the same known-good TrueType bytes, so neither can fail at run time
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT_BYTES);
        FontRef::try_from_slice(FONT_BYTES).expect("bundled DejaVuSans.ttf parses")
    })
}

/// Makes the bundled font available to plotters; call before drawing anything.
pub(crate) fn register() {
    font();
}

/// A subscript's size beside the text's.
pub(crate) const SUB: f32 = 0.7;
/// How far a subscript's baseline sits below the text's, in the text's size.
const SUB_DROP: f32 = 0.18;

/// `text` as drawn: each character and whether it is a subscript (the `_` of `_X` dropped).
pub(crate) fn pieces(text: &str) -> Vec<(char, bool)> {
    let c: Vec<char> = text.chars().collect();
    let mut out = Vec::with_capacity(c.len());
    let mut i = 0;
    while i < c.len() {
        // the base before the underscore: a letter, perhaps under combining marks
        let base = c[..i].iter().rev().find(|&&x| !combining(x));
        let sub = c[i] == '_'
            && base.is_some_and(|b| b.is_alphabetic())
            && c.get(i + 1).is_some_and(|x| x.is_ascii_alphanumeric())
            && !c
                .get(i + 2)
                .is_some_and(|x| x.is_ascii_alphanumeric() || *x == '_');
        if sub {
            out.push((c[i + 1], true));
            i += 2;
        } else {
            out.push((c[i], false));
            i += 1;
        }
    }
    out
}

/// A combining diacritical mark (drawn over the character before it).
fn combining(c: char) -> bool {
    ('\u{300}'..='\u{36f}').contains(&c)
}

/// Whether `text` holds notation that [`Glyphs`] typesets (else it draws as plain glyphs).
pub(crate) fn typeset(text: &str) -> bool {
    text.chars().any(combining) || pieces(text).iter().any(|p| p.1)
}

/// The width in pixels of `text` drawn by [`Glyphs`] in a plotters font of `size` (the sum of
/// the glyphs' advances and kerning at that scale, subscripts at theirs): the PNG's width, about
/// 7 % wider than the SVG's, whose `font-size` is `size / 1.24` (DejaVu Sans's em is its height
/// / 1.164). Layout sizes label areas by it, so text fits in both.
pub fn text_width(text: &str, size: f64) -> f64 {
    // the font first, even for an empty text: measuring is what registers it with plotters
    let font = font();
    let mut caret = 0.0f32;
    let mut prev = None;
    for (c, sub) in pieces(text) {
        let scaled = font.as_scaled(size as f32 * if sub { SUB } else { 1.0 });
        let id = scaled.glyph_id(c);
        if let Some((p, was)) = prev {
            if was == sub {
                caret += scaled.kern(p, id);
            }
        }
        prev = Some((id, sub));
        caret += scaled.h_advance(id);
    }
    f64::from(caret)
}

/// The SVG text content of `text` (XML-escaped), its subscripts as `<tspan>`s at 70 % and
/// [`SUB_DROP`] below the baseline (`dy`, which every viewer honours, in the units of the
/// element's `font_size`), the baseline restored after; `None` when it has no subscript.
pub(crate) fn svg_markup(text: &str, font_size: f64) -> Option<String> {
    let p = pieces(text);
    if !p.iter().any(|x| x.1) {
        return None;
    }
    // the SVG's em is its font-size; the PNG's `size` is the font's height, 1.164 em
    let drop = f64::from(SUB_DROP) * 1.164 * font_size;
    let esc = |c: char| match c {
        '&' => "&amp;".to_string(),
        '<' => "&lt;".to_string(),
        '>' => "&gt;".to_string(),
        '\'' => "&apos;".to_string(),
        '"' => "&quot;".to_string(),
        c => c.to_string(),
    };
    let mut out = String::new();
    let mut lowered = false;
    let mut k = 0;
    while k < p.len() {
        let sub = p[k].1;
        let mut run = String::new();
        while k < p.len() && p[k].1 == sub {
            run.push_str(&esc(p[k].0));
            k += 1;
        }
        match (sub, lowered) {
            (true, _) => {
                let _ = std::fmt::Write::write_fmt(
                    &mut out,
                    format_args!("<tspan font-size=\"70%\" dy=\"{drop:.2}\">{run}</tspan>"),
                );
                lowered = true;
            }
            (false, true) => {
                let _ = std::fmt::Write::write_fmt(
                    &mut out,
                    format_args!("<tspan dy=\"-{drop:.2}\">{run}</tspan>"),
                );
                lowered = false;
            }
            (false, false) => out.push_str(&run),
        }
    }
    Some(out)
}

/// The text whose SVG content is `body` ([`svg_markup`]'s tspans read back as `_X`).
pub(crate) fn from_svg(body: &str) -> String {
    let mut out = String::new();
    let mut rest = body;
    while let Some(i) = rest.find('<') {
        out.push_str(&rest[..i]);
        let Some(j) = rest[i..].find('>') else { break };
        let tag = &rest[i..i + j + 1];
        if tag.starts_with("<tspan") && tag.contains("font-size=\"70%\"") {
            out.push('_');
        }
        rest = &rest[i + j + 1..];
    }
    out.push_str(rest);
    out
}

/// Rewrites the `<text>` elements of a plotters SVG whose content has a subscript (the SVG
/// backend writes it as given), leaving every other byte as it was.
pub(crate) fn typeset_svg(svg: &str) -> String {
    let mut out = String::with_capacity(svg.len());
    let mut rest = svg;
    while let Some(i) = rest.find("<text") {
        let Some(open_end) = rest[i..].find('>').map(|j| i + j + 1) else {
            break;
        };
        let Some(close) = rest[open_end..].find("</text>").map(|j| open_end + j) else {
            break;
        };
        out.push_str(&rest[..open_end]);
        let tag = &rest[i..open_end];
        let body = &rest[open_end..close];
        let size = crate::lint::num(tag, "font-size").unwrap_or(12.0);
        let text = crate::lint::unescape(body.trim());
        match svg_markup(&text, size) {
            Some(m) => {
                let lead = &body[..body.len() - body.trim_start().len()];
                let tail = &body[body.trim_end().len()..];
                out.push_str(lead);
                out.push_str(&m);
                out.push_str(tail);
            }
            None => out.push_str(body),
        }
        rest = &rest[close..];
    }
    out.push_str(rest);
    out
}

/// A drawing backend that forwards everything to `DB` except text, which it rasterises.
pub(crate) struct Glyphs<DB>(pub DB);

type Res<E> = Result<(), DrawingErrorKind<E>>;

impl<DB: DrawingBackend> DrawingBackend for Glyphs<DB> {
    type ErrorType = DB::ErrorType;

    fn get_size(&self) -> (u32, u32) {
        self.0.get_size()
    }
    fn ensure_prepared(&mut self) -> Res<DB::ErrorType> {
        self.0.ensure_prepared()
    }
    fn present(&mut self) -> Res<DB::ErrorType> {
        self.0.present()
    }
    fn draw_pixel(&mut self, p: BackendCoord, c: BackendColor) -> Res<DB::ErrorType> {
        self.0.draw_pixel(p, c)
    }
    fn draw_line<S: BackendStyle>(
        &mut self,
        from: BackendCoord,
        to: BackendCoord,
        s: &S,
    ) -> Res<DB::ErrorType> {
        self.0.draw_line(from, to, s)
    }
    fn draw_rect<S: BackendStyle>(
        &mut self,
        a: BackendCoord,
        b: BackendCoord,
        s: &S,
        fill: bool,
    ) -> Res<DB::ErrorType> {
        self.0.draw_rect(a, b, s, fill)
    }
    fn draw_path<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        path: I,
        s: &S,
    ) -> Res<DB::ErrorType> {
        self.0.draw_path(path, s)
    }
    fn draw_circle<S: BackendStyle>(
        &mut self,
        c: BackendCoord,
        r: u32,
        s: &S,
        fill: bool,
    ) -> Res<DB::ErrorType> {
        self.0.draw_circle(c, r, s, fill)
    }
    fn fill_polygon<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        vert: I,
        s: &S,
    ) -> Res<DB::ErrorType> {
        self.0.fill_polygon(vert, s)
    }
    fn blit_bitmap(&mut self, p: BackendCoord, size: (u32, u32), src: &[u8]) -> Res<DB::ErrorType> {
        self.0.blit_bitmap(p, size, src)
    }

    fn draw_text<S: BackendTextStyle>(
        &mut self,
        text: &str,
        style: &S,
        pos: BackendCoord,
    ) -> Res<DB::ErrorType> {
        let color = style.color();
        if color.alpha == 0.0 {
            return Ok(());
        }
        let ((x0, y0), (x1, y1)) = style
            .layout_box(text)
            .map_err(|e| DrawingErrorKind::FontError(Box::new(e)))?;
        let marked = typeset(text);
        // typeset text is narrower than plotters measured it (no "_", a smaller subscript):
        // anchored by its drawn width
        let w = match marked {
            true => text_width(text, style.size()).round() as i32,
            false => x1 - x0,
        };
        let h = y1 - y0;
        let dx = match style.anchor().h_pos {
            HPos::Left => 0,
            HPos::Center => -w / 2,
            HPos::Right => -w,
        };
        let dy = match style.anchor().v_pos {
            VPos::Top => 0,
            VPos::Center => -h / 2,
            VPos::Bottom => -h,
        };
        let size = style.size() as f32;
        let scaled = font().as_scaled(size);
        // baseline chosen so that capitals sit centred in plotters' layout box (height size/1.24)
        let baseline = 0.70 * size;
        let trans = style.transform();
        if marked {
            let origin = (dx - x0, dy - y0);
            return self.typeset(text, size, baseline, origin, pos, &trans, color);
        }
        let mut caret = 0.0f32;
        let mut prev = None;
        for c in text.chars() {
            let id = scaled.glyph_id(c);
            if let Some(p) = prev {
                caret += scaled.kern(p, id);
            }
            prev = Some(id);
            let glyph = id.with_scale_and_position(size, point(caret, baseline));
            caret += scaled.h_advance(id);
            let Some(outline) = font().outline_glyph(glyph) else {
                continue;
            };
            self.ink(&outline, (dx - x0, dy - y0), pos, &trans, color)?;
        }
        Ok(())
    }
}

impl<DB: DrawingBackend> Glyphs<DB> {
    /// Draws `text` with its subscripts and combining marks placed ([`pieces`]), its layout
    /// box's top-left at `origin` (before `trans`) from `pos`.
    #[allow(clippy::too_many_arguments)]
    fn typeset(
        &mut self,
        text: &str,
        size: f32,
        baseline: f32,
        origin: (i32, i32),
        pos: BackendCoord,
        trans: &plotters_backend::FontTransform,
        color: BackendColor,
    ) -> Res<DB::ErrorType> {
        let mut caret = 0.0f32;
        let mut prev: Option<(ab_glyph::GlyphId, bool)> = None;
        // the last base glyph's ink box, over which a combining mark is centred
        let mut base: Option<ab_glyph::Rect> = None;
        for (c, sub) in pieces(text) {
            let px = size * if sub { SUB } else { 1.0 };
            let scaled = font().as_scaled(px);
            let id = scaled.glyph_id(c);
            if let Some((p, was)) = prev {
                if was == sub {
                    caret += scaled.kern(p, id);
                }
            }
            prev = Some((id, sub));
            let line = baseline + if sub { SUB_DROP * size } else { 0.0 };
            let mut glyph = id.with_scale_and_position(px, point(caret, line));
            caret += scaled.h_advance(id);
            if combining(c) {
                if let (Some(b), Some(o)) = (base, font().outline_glyph(glyph.clone())) {
                    let m = o.px_bounds();
                    // centred over the base, its foot 6 % of the size above the base's top
                    let shift_x = (b.min.x + b.max.x - m.min.x - m.max.x) / 2.0;
                    let shift_y = (b.min.y - 0.06 * size - m.max.y).min(0.0);
                    glyph.position = point(glyph.position.x + shift_x, glyph.position.y + shift_y);
                }
            }
            let Some(outline) = font().outline_glyph(glyph) else {
                continue;
            };
            let bounds = outline.px_bounds();
            if !combining(c) {
                base = Some(bounds);
            }
            self.ink(&outline, origin, pos, trans, color)?;
        }
        Ok(())
    }

    /// One glyph's coverage as pixels of `color`, its layout box's top-left at `origin` (before
    /// `trans`) from `pos`.
    fn ink(
        &mut self,
        outline: &ab_glyph::OutlinedGlyph,
        origin: (i32, i32),
        pos: BackendCoord,
        trans: &plotters_backend::FontTransform,
        color: BackendColor,
    ) -> Res<DB::ErrorType> {
        let min = outline.px_bounds().min;
        let mut pixels = vec![];
        outline.draw(|x, y, cover| pixels.push((x, y, cover)));
        for (x, y, cover) in pixels {
            let local = (
                min.x as i32 + x as i32 + origin.0,
                min.y as i32 + y as i32 + origin.1,
            );
            let (tx, ty) = trans.transform(local.0, local.1);
            let ink = BackendColor {
                alpha: color.alpha * f64::from(cover.min(1.0)),
                rgb: color.rgb,
            };
            self.0.draw_pixel((pos.0 + tx, pos.1 + ty), ink)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use plotters::prelude::*;

    #[test]
    fn subscripts_are_an_underscore_and_one_character_ending_a_word() {
        let subs = |t: &str| -> String { pieces(t).iter().filter(|p| p.1).map(|p| p.0).collect() };
        assert_eq!(subs("J̃_H"), "H");
        assert_eq!(subs("the run's J̃_H (16 runs)"), "H");
        assert_eq!(subs("½e_c²"), "c");
        assert_eq!(subs("basin_area_total"), "");
        assert_eq!(subs("log_kappa"), "");
        assert_eq!(subs("x_"), "");
        assert_eq!(subs("_H"), "");
        assert!(!typeset("critic-episode-2-pca"));
    }

    #[test]
    fn the_svg_markup_reads_back_as_the_text() {
        let m = svg_markup("the run's J̃_H (16 runs)", 16.0).unwrap();
        assert!(
            m.contains("&apos;") && m.contains("<tspan font-size=\"70%\""),
            "{m}"
        );
        assert_eq!(
            crate::lint::unescape(&from_svg(&m)),
            "the run's J̃_H (16 runs)"
        );
        assert_eq!(svg_markup("basin_area_total", 16.0), None);
        let svg = "<svg>\n<text x=\"1\" y=\"2\" font-size=\"16\">\nJ̃_H\n</text>\n</svg>";
        let out = typeset_svg(svg);
        assert!(
            out.contains(">\nJ̃<tspan font-size=\"70%\" dy=\"3.35\">H</tspan>\n</text>"),
            "{out}"
        );
    }

    /// The rows (top to bottom) of a 60 × 60 image of `text` that have ink.
    fn inked_rows(text: &str) -> Vec<bool> {
        register();
        let mut rgb = vec![255u8; 3 * 60 * 60];
        {
            let root = Glyphs(BitMapBackend::with_buffer(&mut rgb, (60, 60))).into_drawing_area();
            let style = ("sans-serif", 40).into_font().color(&BLACK);
            root.draw(&Text::new(text.to_string(), (10, 5), style))
                .unwrap();
        }
        rgb.chunks(3 * 60)
            .map(|row| row.iter().any(|&v| v < 200))
            .collect()
    }

    #[test]
    fn a_tilde_over_a_capital_stands_clear_of_it() {
        // the font's combining tilde sits at lowercase height: over J it ran into the letter's
        // top ("a fused glyph"). Typeset, a blank row parts the tilde from the J
        let j = inked_rows("J");
        let top = j.iter().position(|&r| r).unwrap();
        let jt = inked_rows("J\u{303}");
        let first = jt.iter().position(|&r| r).unwrap();
        assert!(first < top, "the tilde is above the J");
        assert!(
            jt[first..top].iter().any(|&r| !r),
            "no blank row between tilde and J: {:?}",
            &jt[first..=top]
        );
    }
}
