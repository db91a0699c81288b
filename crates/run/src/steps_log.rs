//! `steps.zst`, the per-step log of format `rlscape-run/3`: binary, columnar, compressed
//! (`docs/run-format.md` is the contract). As CSV it was most of a run's bytes — a balancing
//! chapter-2 cart-pole logs 8.7 × 10⁵ steps, 82 MB of text — where its columns, stored as
//! little-endian words and compressed together, take 1.4 MB.
//!
//! The file is one zstd stream. Decompressed, it is:
//!
//! ```text
//! rlscape-steps/1\n                                      the magic line
//! step,episode,td_error,critic_loss,actor_signal,cost,u1,...,um\n     the column names
//! chunk*   u32 rows r (little-endian, 1 ≤ r ≤ 4096), then each column in turn, r values of
//!          8 bytes: step and episode as u64, every other column as f64
//! ```
//!
//! Every chunk but the last holds exactly 4096 rows, and the stream is flushed to whole zstd
//! blocks after each, so the file's bytes depend on the rows alone, never on when checkpoints
//! fell: the same seed writes the same file. The manifest counts only rows in flushed chunks
//! (`steps_logged`), so a killed run's file decodes to at least those rows and whatever a kill
//! tore after them is never read; a killed (not a stopped: Ctrl-C and SIGTERM finish the run)
//! run so loses at most the 4095 steps since its last whole chunk from its log. A finished
//! writer writes the last, shorter chunk and ends the zstd frame.

use crate::RunError;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};

pub const MAGIC: &[u8] = b"rlscape-steps/1\n";
/// Rows a chunk holds: every chunk but a finished log's last. Small enough that a kill loses
/// little of the log, and the writer's buffer stays small however long an episode runs; large
/// enough that a chunk's columns compress as columns.
pub const CHUNK_ROWS: usize = 4096;
/// The columns before the values: step and episode, stored as u64.
const INTEGER_COLUMNS: usize = 2;
/// zstd's level 3, its default: 0.1 s a balancing cart-pole; level 19 saves a further third
/// in 70 times the time.
const LEVEL: i32 = 3;

/// The writer's side: rows buffered by column, a chunk at a time.
pub(crate) struct StepsLog {
    path: PathBuf,
    enc: Option<zstd::stream::write::Encoder<'static, std::fs::File>>,
    /// per column, the buffered chunk's values as little-endian bytes
    cols: Vec<Vec<u8>>,
    rows: usize,
    /// rows in chunks flushed to disk
    durable: u64,
}

impl StepsLog {
    /// Create `path` with the magic line and the column names.
    pub(crate) fn create(path: &Path, names: &[String]) -> Result<Self, RunError> {
        let io = |e| RunError::io(path, e);
        let f = std::fs::File::create(path).map_err(io)?;
        let mut enc = zstd::stream::write::Encoder::new(f, LEVEL).map_err(io)?;
        enc.write_all(MAGIC).map_err(io)?;
        enc.write_all(format!("{}\n", names.join(",")).as_bytes())
            .map_err(io)?;
        Ok(StepsLog {
            path: path.to_path_buf(),
            enc: Some(enc),
            cols: vec![Vec::new(); names.len()],
            rows: 0,
            durable: 0,
        })
    }

    /// One row: `ints` (step, episode) then the values, as many as the column names.
    pub(crate) fn push(&mut self, ints: [u64; 2], vals: &[f64]) -> Result<(), RunError> {
        debug_assert_eq!(INTEGER_COLUMNS + vals.len(), self.cols.len());
        for (c, v) in self.cols.iter_mut().zip(ints) {
            c.extend_from_slice(&v.to_le_bytes());
        }
        for (c, v) in self.cols[INTEGER_COLUMNS..].iter_mut().zip(vals) {
            c.extend_from_slice(&v.to_le_bytes());
        }
        self.rows += 1;
        if self.rows == CHUNK_ROWS {
            self.write_chunk()?;
        }
        Ok(())
    }

    /// Rows on disk in whole chunks: what a checkpoint's manifest may count.
    pub(crate) fn durable_rows(&self) -> u64 {
        self.durable
    }

    fn write_chunk(&mut self) -> Result<(), RunError> {
        if self.rows == 0 {
            return Ok(());
        }
        let io = |e| RunError::io(&self.path, e);
        let enc = self.enc.as_mut().ok_or_else(|| {
            RunError::file(&self.path, "the log was closed; no row can follow its end")
        })?;
        enc.write_all(&(self.rows as u32).to_le_bytes())
            .map_err(io)?;
        for c in &mut self.cols {
            enc.write_all(c).map_err(io)?;
            c.clear();
        }
        enc.flush().map_err(io)?;
        self.durable += self.rows as u64;
        self.rows = 0;
        Ok(())
    }

    /// The buffered rows as the last chunk, then the zstd frame ended: the writer's last act
    /// on the log.
    pub(crate) fn finish(&mut self) -> Result<(), RunError> {
        self.write_chunk()?;
        if let Some(enc) = self.enc.take() {
            let mut f = enc.finish().map_err(|e| RunError::io(&self.path, e))?;
            f.flush().map_err(|e| RunError::io(&self.path, e))?;
        }
        Ok(())
    }
}

/// The first `n` rows of the log at `path`, each given to `f` as its `width` values (step and
/// episode as f64, as the CSV reader gives them). Fewer rows than `n`, a wrong magic line or
/// column count, and a chunk of a size no writer writes are errors naming the file.
pub(crate) fn read<T>(
    path: &Path,
    n: u64,
    width: usize,
    f: impl Fn(&[f64]) -> T,
) -> Result<Vec<T>, RunError> {
    let corrupt = |m: String| RunError::file(path, format!("{m}; the file is corrupt"));
    let file = std::fs::File::open(path).map_err(|e| RunError::io(path, e))?;
    let mut dec = zstd::stream::read::Decoder::new(file).map_err(|e| RunError::io(path, e))?;
    let mut magic = vec![0u8; MAGIC.len()];
    dec.read_exact(&mut magic)
        .ok()
        .filter(|_| magic == MAGIC)
        .ok_or_else(|| corrupt("not an rlscape steps log (no `rlscape-steps/1` line)".into()))?;
    // the column names: one line, bounded
    let mut names = Vec::new();
    (&mut dec)
        .take(4096)
        .bytes()
        .map_while(Result::ok)
        .take_while(|&b| b != b'\n')
        .for_each(|b| names.push(b));
    let cols = names.split(|&b| b == b',').count();
    if cols != width {
        return Err(corrupt(format!(
            "{cols} columns named, the run's action space makes {width}"
        )));
    }
    let mut out = Vec::with_capacity(n.min(CHUNK_ROWS as u64) as usize);
    let mut buf = Vec::new();
    let mut row = vec![0.0; width];
    while (out.len() as u64) < n {
        let mut r = [0u8; 4];
        if dec.read_exact(&mut r).is_err() {
            break;
        }
        let rows = u32::from_le_bytes(r) as usize;
        if rows == 0 || rows > CHUNK_ROWS {
            return Err(corrupt(format!(
                "a chunk of {rows} rows (a writer writes 1 to {CHUNK_ROWS})"
            )));
        }
        let bytes = (rows * width * 8) as u64;
        buf.clear();
        // read as it arrives: a lying header costs what the file holds, not what it claims
        (&mut dec)
            .take(bytes)
            .read_to_end(&mut buf)
            .map_err(|e| RunError::io(path, e))?;
        if buf.len() as u64 != bytes {
            break;
        }
        let word = |c: usize, i: usize| {
            let at = (c * rows + i) * 8;
            <[u8; 8]>::try_from(&buf[at..at + 8]).expect("8 bytes")
        };
        for i in 0..rows.min((n - out.len() as u64) as usize) {
            for (c, v) in row.iter_mut().enumerate() {
                *v = if c < INTEGER_COLUMNS {
                    u64::from_le_bytes(word(c, i)) as f64
                } else {
                    f64::from_le_bytes(word(c, i))
                };
            }
            out.push(f(&row));
        }
    }
    if (out.len() as u64) < n {
        return Err(RunError::file(
            path,
            format!(
                "truncated: has {} complete rows, run.json says {n}",
                out.len()
            ),
        ));
    }
    Ok(out)
}
