//! What a compact page (a sweep's run page) keeps of the run page's data: every other grid line
//! of its surfaces, numbers to the hover's digits, the movie's final frame once.

use super::RunPage;

/// Significant digits a compact page keeps of each number: the hover's own (`.4g`).
const COMPACT_DIGITS: usize = 4;
/// Grid lines a compact page's surfaces keep of every so many (a 51-point grid keeps 27).
const COMPACT_EVERY: usize = 2;

/// A compact page's surfaces of `grid` points an axis: every [`COMPACT_EVERY`]-th grid line,
/// and always both ends and the reference's (the centre), so the plane's origin is drawn where
/// its loss is L*; plotly draws a grid of uneven spacing as it is. A surface built at
/// [`kept`] points already (a movie frame the page built) stays as it is.
pub(super) fn thin_frames(p: &mut RunPage, grid: usize) {
    let frames = p
        .critic
        .iter_mut()
        .chain(p.actor.iter_mut())
        .chain(p.movie.frames.iter_mut().map(|f| &mut f.landscape))
        .chain(p.others.iter_mut());
    for f in frames {
        f.path_hover = f.path_hover.iter().map(|h| round_text(h)).collect();
        if f.alpha.len() != grid {
            continue;
        }
        let (ka, kb) = (compact_lines(f.alpha.len()), compact_lines(f.beta.len()));
        f.z = lines(&f.z, &ka, &kb);
        f.kl = f.kl.as_deref().map(|g| lines(g, &ka, &kb));
        f.clip_fraction = f.clip_fraction.as_deref().map(|g| lines(g, &ka, &kb));
        f.alpha = ka.iter().map(|&a| f.alpha[a]).collect();
        f.beta = kb.iter().map(|&b| f.beta[b]).collect();
    }
}

/// How many lines of a `grid`-point axis a compact page keeps.
pub(super) fn kept(grid: usize) -> usize {
    compact_lines(grid).len()
}

/// The grid lines of `n` a compact page keeps: every [`COMPACT_EVERY`]-th, the centre and
/// the last.
fn compact_lines(n: usize) -> Vec<usize> {
    (0..n)
        .filter(|&i| i % COMPACT_EVERY == 0 || i == n / 2 || i + 1 == n)
        .collect()
}

/// The lines `kb` (β, the rows) and `ka` (α) of a [β][α] grid.
fn lines(g: &[Vec<Option<f64>>], ka: &[usize], kb: &[usize]) -> Vec<Vec<Option<f64>>> {
    kb.iter()
        .filter_map(|&b| g.get(b))
        .map(|row| ka.iter().filter_map(|&a| row.get(a).copied()).collect())
        .collect()
}

/// `x` to [`COMPACT_DIGITS`] significant digits.
fn round_sig(x: f64) -> f64 {
    format!("{x:.*e}", COMPACT_DIGITS - 1).parse().unwrap_or(x)
}

/// A hover text's decimals ("plane loss 86366.621088") to [`COMPACT_DIGITS`] significant
/// digits ("plane loss 86370").
fn round_text(text: &str) -> String {
    let word = |w: &str| match w.parse::<f64>() {
        Ok(x) if w.contains('.') => round_sig(x).to_string(),
        _ => w.to_string(),
    };
    text.split("<br>")
        .map(|line| line.split(' ').map(word).collect::<Vec<_>>().join(" "))
        .collect::<Vec<_>>()
        .join("<br>")
}

/// A movie frame whose landscape is the run's critic surface (its final one) as `null`: the
/// compact page's script takes it from the surface, so it is embedded once.
pub(super) fn shared_final_frame(pages: &mut serde_json::Value) {
    for p in pages.as_array_mut().into_iter().flatten() {
        let critic = p["critic"].clone();
        if critic.is_null() {
            continue;
        }
        let frames = p["movie"]["frames"].as_array_mut().into_iter().flatten();
        for f in frames.filter(|f| f["landscape"] == critic) {
            f["landscape"] = serde_json::Value::Null;
        }
    }
}

/// Every non-integer number of a page to [`COMPACT_DIGITS`] significant digits.
pub(super) fn round_numbers(v: &mut serde_json::Value) {
    match v {
        serde_json::Value::Number(n) if n.is_f64() => {
            let x = n.as_f64().unwrap_or(0.0);
            if let Some(m) = serde_json::Number::from_f64(round_sig(x)) {
                *n = m;
            }
        }
        serde_json::Value::Array(a) => a.iter_mut().for_each(round_numbers),
        serde_json::Value::Object(o) => o.values_mut().for_each(round_numbers),
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_compact_grid_keeps_its_ends_and_the_reference() {
        let k = compact_lines(51);
        assert_eq!(k.len(), 27);
        assert_eq!((k[0], k[26]), (0, 50));
        assert!(k.contains(&25), "the reference's line");
        // an even grid keeps its last line too
        assert_eq!(compact_lines(6), [0, 2, 3, 4, 5]);
    }

    #[test]
    fn a_compact_hover_keeps_four_digits_and_its_words() {
        assert_eq!(
            round_text(
                "snapshot 3, episode 12<br>plane loss 86366.621088<br>off-plane residual 0.111"
            ),
            "snapshot 3, episode 12<br>plane loss 86370<br>off-plane residual 0.111"
        );
        let mut v = serde_json::json!({"z": [[0.123456789, null]], "episode": 12});
        round_numbers(&mut v);
        assert_eq!(v, serde_json::json!({"z": [[0.1235, null]], "episode": 12}));
    }
}
