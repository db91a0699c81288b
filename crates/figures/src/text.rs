//! The bundled font: registered with plotters as "sans-serif" (used for text layout and by the
//! SVG backend, which writes `<text>` elements), and a bitmap backend wrapper that rasterises
//! text itself. plotters 0.3.7's ab_glyph renderer drops each glyph's left side bearing, which
//! makes letters collide ("Tr") or drift apart; [`Glyphs`] places glyph outlines where the font
//! says, with the same layout box plotters computed (so anchors and rotations still line up).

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

/// The width in pixels of `text` drawn by [`Glyphs`] in a plotters font of `size` (the sum of
/// the glyphs' advances and kerning at that scale): the PNG's width, about 7 % wider than the
/// SVG's, whose `font-size` is `size / 1.24` (DejaVu Sans's em is its height / 1.164). Layout
/// sizes label areas by it, so text fits in both.
pub fn text_width(text: &str, size: f64) -> f64 {
    let scaled = font().as_scaled(size as f32);
    let mut caret = 0.0f32;
    let mut prev = None;
    for c in text.chars() {
        let id = scaled.glyph_id(c);
        if let Some(p) = prev {
            caret += scaled.kern(p, id);
        }
        prev = Some(id);
        caret += scaled.h_advance(id);
    }
    f64::from(caret)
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
        let (w, h) = (x1 - x0, y1 - y0);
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
            let min = outline.px_bounds().min;
            let mut pixels = vec![];
            outline.draw(|x, y, cover| pixels.push((x, y, cover)));
            for (x, y, cover) in pixels {
                let local = (
                    min.x as i32 + x as i32 + dx - x0,
                    min.y as i32 + y as i32 + dy - y0,
                );
                let (tx, ty) = trans.transform(local.0, local.1);
                let ink = BackendColor {
                    alpha: color.alpha * f64::from(cover.min(1.0)),
                    rgb: color.rgb,
                };
                self.0.draw_pixel((pos.0 + tx, pos.1 + ty), ink)?;
            }
        }
        Ok(())
    }
}
