//! A sweep's page (`sweep.html`, its template `sweep.html` beside this file): offline, drawn by
//! the plotly.js beside it, from generic rows (a run's id, setting, outcome, values by name and
//! the link to its own page) that the sweep fills from its results. It draws the outcomes per
//! setting, each value's distribution per setting and outcome, the ROC curves it is given,
//! and the markdown tables of the sweep's statistics as HTML, so the page and `stats.md`
//! show one set of numbers.

use serde::Serialize;
use std::collections::BTreeMap;

/// One run of the sweep.
#[derive(Serialize)]
pub struct Row {
    pub id: String,
    pub setting: String,
    /// one of [`SweepPage::outcomes`]
    pub outcome: String,
    /// the run's values by name (those it has; an undefined index is absent)
    pub values: BTreeMap<String, f64>,
    /// its own page, relative to the sweep page (none when it has none: `note` says why)
    pub link: Option<String>,
    pub note: String,
}

/// A panel of distributions: `value` (a key of [`Row::values`]) per setting and outcome.
#[derive(Serialize)]
pub struct Strip {
    pub title: String,
    pub value: String,
    /// its y axis's title
    pub axis: String,
    /// the panels of one group stand in one row of the page (a landscape's indices)
    pub group: String,
}

/// A curve of an ROC panel: (false-positive rate, true-positive rate) points.
#[derive(Serialize)]
pub struct Curve {
    pub name: String,
    pub points: Vec<(f64, f64)>,
}

/// An ROC panel, a curve each (none drawn: `note` says why).
#[derive(Serialize)]
pub struct Roc {
    pub title: String,
    pub curves: Vec<Curve>,
    pub note: String,
}

/// The page's data.
#[derive(Serialize)]
pub struct SweepPage {
    pub title: String,
    /// what the header says of the sweep (its runs, its directory)
    pub summary: String,
    pub plan: String,
    /// in the order the plan runs them
    pub settings: Vec<String>,
    /// in the order the bars stack and the legends read, each with its colour
    pub outcomes: Vec<(String, String)>,
    pub rows: Vec<Row>,
    pub strips: Vec<Strip>,
    pub rocs: Vec<Roc>,
    /// the statistics' markdown, in blocks the page draws as text (never as markup)
    pub tables: Vec<Block>,
    /// other pages of the sweep: (text, relative link)
    pub links: Vec<(String, String)>,
}

/// A block of markdown as the page draws it.
#[derive(Serialize, Debug, PartialEq)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum Block {
    Heading {
        level: usize,
        text: String,
    },
    Paragraph {
        text: String,
    },
    /// the header row first
    Table {
        rows: Vec<Vec<String>>,
    },
}

/// The blocks of the markdown a sweep writes (`#` headings, paragraphs, `|` tables with one
/// `|---|` separator line): enough for `stats.md`, which is all it is given.
pub fn blocks(md: &str) -> Vec<Block> {
    let mut out = Vec::new();
    let mut para: Vec<&str> = Vec::new();
    let flush = |para: &mut Vec<&str>, out: &mut Vec<Block>| {
        if !para.is_empty() {
            out.push(Block::Paragraph {
                text: para.join(" "),
            });
            para.clear();
        }
    };
    for line in md.lines().map(str::trim) {
        if line.is_empty() {
            flush(&mut para, &mut out);
        } else if let Some(rest) = line.strip_prefix('#') {
            flush(&mut para, &mut out);
            let hashes = 1 + rest.chars().take_while(|&c| c == '#').count();
            out.push(Block::Heading {
                level: hashes,
                text: line[hashes..].trim().to_string(),
            });
        } else if line.starts_with('|') {
            flush(&mut para, &mut out);
            // the separator line under the header
            if line.chars().all(|c| matches!(c, '|' | '-' | ':' | ' ')) {
                continue;
            }
            // cells split at " | ": a cell's own bars ("max |TD|") have no space on one side
            let inner = line.strip_prefix('|').unwrap_or(line);
            let inner = inner.strip_suffix('|').unwrap_or(inner);
            let cells: Vec<String> = format!(" {inner} ")
                .split(" | ")
                .map(|c| c.trim().to_string())
                .collect();
            match out.last_mut() {
                Some(Block::Table { rows }) => rows.push(cells),
                _ => out.push(Block::Table { rows: vec![cells] }),
            }
        } else {
            para.push(line);
        }
    }
    flush(&mut para, &mut out);
    out
}

/// The page's text, drawing plotly from `plotly.min.js` beside it.
pub fn html(page: &SweepPage) -> crate::Result<String> {
    // inside a <script>: a "</" in any string (a run id, the plan) must not close it
    let data = serde_json::to_string(page)
        .map_err(crate::Error::output)?
        .replace("</", "<\\/");
    Ok(PAGE.replace("__DATA__", &data))
}

const PAGE: &str = include_str!("sweep.html");

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn markdown_tables_become_rows_without_their_separator() {
        let md = "# Sweep statistics\n\n4 runs\nof two settings.\n\n## Per setting\n\n| setting | runs |\n|---|---|\n| a · x | 2 |\n| max |TD| (cost) |  |\n\n### `l`: median\n";
        assert_eq!(
            blocks(md),
            vec![
                Block::Heading {
                    level: 1,
                    text: "Sweep statistics".into()
                },
                Block::Paragraph {
                    text: "4 runs of two settings.".into()
                },
                Block::Heading {
                    level: 2,
                    text: "Per setting".into()
                },
                Block::Table {
                    rows: vec![
                        vec!["setting".into(), "runs".into()],
                        vec!["a · x".into(), "2".into()],
                        vec!["max |TD| (cost)".into(), "".into()],
                    ]
                },
                Block::Heading {
                    level: 3,
                    text: "`l`: median".into()
                },
            ]
        );
    }

    #[test]
    fn a_closing_script_tag_in_the_data_stays_text() {
        let page = SweepPage {
            title: "x</script><b>".into(),
            summary: String::new(),
            plan: String::new(),
            settings: vec![],
            outcomes: vec![],
            rows: vec![],
            strips: vec![],
            rocs: vec![],
            tables: vec![],
            links: vec![],
        };
        let h = html(&page).unwrap();
        assert!(!h.contains("x</script>"));
        assert!(h.contains("x<\\/script>"));
    }
}
