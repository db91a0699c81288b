//! Helpers of the figure tests: the PNG/SVG pair a figure writes, checked and read back; the
//! planted surfaces and paths they draw.
#![allow(dead_code)] // each test file uses some

use figures::{PathPoint, Surface};
use std::path::{Path, PathBuf};

/// (width, height) of a PNG after checking its signature, IHDR and that its chunks run to IEND.
pub fn png_size(path: &Path) -> (u32, u32) {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "PNG signature");
    assert_eq!(&bytes[12..16], b"IHDR");
    let be = |i: usize| u32::from_be_bytes(bytes[i..i + 4].try_into().unwrap());
    let mut at = 8;
    let mut kinds = vec![];
    while at + 8 <= bytes.len() {
        kinds.push(bytes[at + 4..at + 8].to_vec());
        at += 12 + be(at) as usize; // length, type, data, crc
    }
    assert_eq!(at, bytes.len(), "chunks fill the file exactly");
    assert_eq!(
        kinds.last().map(Vec::as_slice),
        Some(&b"IEND"[..]),
        "PNG ends with IEND"
    );
    assert!(kinds.iter().any(|k| k == b"IDAT"), "PNG has image data");
    (be(16), be(20))
}

/// Checks the pair `STEM.png` / `STEM.svg` (and that no temporary file was left) and returns
/// the PNG size and the SVG text.
pub fn outputs(stem: &Path, title: &str) -> ((u32, u32), String) {
    let dir = stem.parent().unwrap();
    let name = stem.file_name().unwrap().to_str().unwrap();
    let mut files: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .filter(|f| f.contains(name))
        .collect();
    files.sort();
    assert_eq!(files, [format!("{name}.png"), format!("{name}.svg")]);
    let svg = std::fs::read_to_string(dir.join(format!("{name}.svg"))).unwrap();
    assert!(
        svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"),
        "complete SVG"
    );
    assert!(svg.contains(title), "SVG has the title as text");
    (png_size(&dir.join(format!("{name}.png"))), svg)
}

pub fn count(svg: &str, needle: &str) -> usize {
    svg.matches(needle).count()
}

pub fn bowl_grid(n: usize) -> (Vec<f64>, Vec<Vec<f64>>) {
    let g: Vec<f64> = (0..n)
        .map(|i| -1.0 + 2.0 * i as f64 / (n - 1) as f64)
        .collect();
    let loss = g
        .iter()
        .map(|a| g.iter().map(|b| a * a + b * b).collect())
        .collect();
    (g, loss)
}

pub fn stem(dir: &tempfile::TempDir, name: &str) -> PathBuf {
    dir.path().join(name)
}

pub fn spiral(n: usize) -> Vec<PathPoint> {
    (0..n)
        .map(|k| {
            let (r, phi) = (0.8 * (1.0 - k as f64 / n as f64), k as f64 / 5.0);
            PathPoint {
                alpha: r * phi.cos(),
                beta: r * phi.sin(),
                off_plane: k == 7,
            }
        })
        .collect()
}

pub fn frame<'a>(
    title: &str,
    g: &'a [f64],
    loss: &'a [Vec<f64>],
    levels: Option<&'a [f64]>,
) -> figures::ContourFrame<'a> {
    figures::ContourFrame {
        title: title.into(),
        surface: Surface {
            alpha: g,
            beta: g,
            loss,
        },
        path: spiral(10),
        marks: figures::ContourMarks {
            value: "loss",
            off_plane: "far",
            basin: None,
            epsilon: None,
            levels,
            points: None,
            axes: None,
        },
    }
}
