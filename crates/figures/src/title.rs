//! A figure's title that fits its canvas (issue 34: a robustness title ran off both edges).

use crate::common::font;
use plotters::coord::Shift;
use plotters::prelude::*;

type Area<DB> = DrawingArea<DB, Shift>;

/// `area` below `text` as its title at font `size`: on one line when it fits the width, else
/// broken in two at the space nearest the middle, each line as large as both can be (down to
/// 14) to fit.
pub(crate) fn titled<DB: DrawingBackend>(
    area: &Area<DB>,
    text: &str,
    size: u32,
) -> Result<Area<DB>, DrawingAreaErrorKind<DB::ErrorType>> {
    let room = f64::from(area.dim_in_pixel().0) - 30.0;
    let fits = |t: &str, s: u32| crate::text::text_width(t, f64::from(s)) <= room;
    if fits(text, size) {
        return area.titled(text, font(size));
    }
    let half = text.chars().count() / 2;
    let split = text
        .char_indices()
        .enumerate()
        .filter(|(_, (_, c))| *c == ' ')
        .min_by_key(|(k, _)| k.abs_diff(half))
        .map(|(_, (i, _))| i);
    let lines: Vec<&str> = match split {
        Some(i) => vec![text[..i].trim_end(), text[i..].trim_start()],
        None => vec![text],
    };
    let mut s = size;
    while s > 14 && !lines.iter().all(|l| fits(l, s)) {
        s -= 1;
    }
    let mut out = area.titled(lines[0], font(s))?;
    for l in &lines[1..] {
        out = out.titled(l, font(s))?;
    }
    Ok(out)
}
