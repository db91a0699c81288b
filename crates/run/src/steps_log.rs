//! `steps.zst`, the per-step log of format `rlscape-run/3`: binary, columnar, compressed
//! (`docs/run-format.md` is the contract). As CSV it was most of a run's bytes — a balancing
//! chapter-2 cart-pole logs 8.7 × 10⁵ steps, 82 MB of text — where its columns, stored as
//! little-endian words in chunks and compressed together, take 1.5 MB.
//!
//! The file is one zstd stream. Decompressed, it is:
//!
//! ```text
//! rlscape-steps/1\n                                      the magic line
//! step,episode,td_error,critic_loss,actor_signal,cost,u1,...,um\n     the column names
//! chunk*   u32 rows r (little-endian, 1 ≤ r ≤ 1024), then each column in turn, r values of
//!          8 bytes: step and episode as u64, every other column as f64
//! ```
//!
//! Every chunk but the last holds exactly 1024 rows, and the stream is flushed to whole zstd
//! blocks after each, so the file's bytes depend on the rows alone, never on when checkpoints
//! fell: the same seed writes the same file. The rows of the chunk still being filled are kept,
//! while the run is written, in `steps.tail`: at each checkpoint the rows since the last one are
//! appended to it raw (a u64 header, the index of its first row, then whole rows of 8-byte
//! values), and when the chunk completes the tail is replaced by an empty one. The manifest
//! counts the rows in flushed chunks and in the tail (`steps_logged`), so a killed run's two
//! files hold at least those rows, and whatever a kill tore after them is never read. A finished
//! writer writes the last, shorter chunk, ends the zstd frame and removes the tail.

use crate::RunError;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};

pub const MAGIC: &[u8] = b"rlscape-steps/1\n";
/// The file beside `steps.zst` holding the rows of the chunk not yet compressed.
pub const TAIL: &str = "steps.tail";
/// Rows a chunk holds: every chunk but a finished log's last. The writer's buffer and the tail
/// stay small however long an episode runs; of 256 to 65 536 rows, 1024 compressed the
/// balancing cart-pole's log best (1.5 MB; 4096: 3.8 MB, 65 536: 4.9 MB) and the spacecraft's
/// within 6 % of the best (docs/decisions.md).
pub const CHUNK_ROWS: usize = 1024;
/// The columns before the values: step and episode, stored as u64.
const INTEGER_COLUMNS: usize = 2;
/// zstd's level 3, its default (on a balancing cart-pole's log as CSV, the `zstd` tool's
/// level 19 saved a further third in 70 times the time).
const LEVEL: i32 = 3;

/// The writer's side: rows buffered by column, a chunk at a time.
pub(crate) struct StepsLog {
    path: PathBuf,
    tail: PathBuf,
    /// rows of the current chunk already appended to the tail
    in_tail: usize,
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
        // the two lines on disk at once: a run killed before its first chunk still has a log
        enc.flush().map_err(io)?;
        let tail = path.with_file_name(TAIL);
        new_tail(&tail, 0)?;
        Ok(StepsLog {
            path: path.to_path_buf(),
            tail,
            in_tail: 0,
            enc: Some(enc),
            cols: vec![Vec::new(); names.len()],
            rows: 0,
            durable: 0,
        })
    }

    /// One row: `ints` (step, episode), then `head` (TD error, critic loss, actor signal, cost) and the
    /// action, as many values in all as the column names (no allocation: a training step's).
    pub(crate) fn push(
        &mut self,
        ints: [u64; 2],
        head: [f64; 4],
        action: &[f64],
    ) -> Result<(), RunError> {
        debug_assert_eq!(INTEGER_COLUMNS + head.len() + action.len(), self.cols.len());
        for (c, v) in self.cols.iter_mut().zip(ints) {
            c.extend_from_slice(&v.to_le_bytes());
        }
        let vals = head.iter().chain(action);
        for (c, v) in self.cols[INTEGER_COLUMNS..].iter_mut().zip(vals) {
            c.extend_from_slice(&v.to_le_bytes());
        }
        self.rows += 1;
        if self.rows == CHUNK_ROWS {
            self.write_chunk()?;
        }
        Ok(())
    }

    /// The rows since the last checkpoint appended to the tail; then the rows on disk, in
    /// whole chunks and the tail: what this checkpoint's manifest may count.
    pub(crate) fn checkpoint(&mut self) -> Result<u64, RunError> {
        if self.in_tail < self.rows {
            let mut buf = Vec::with_capacity((self.rows - self.in_tail) * self.cols.len() * 8);
            for i in self.in_tail..self.rows {
                for c in &self.cols {
                    buf.extend_from_slice(&c[8 * i..8 * i + 8]);
                }
            }
            let mut f = std::fs::OpenOptions::new()
                .append(true)
                .open(&self.tail)
                .map_err(|e| RunError::io(&self.tail, e))?;
            f.write_all(&buf).map_err(|e| RunError::io(&self.tail, e))?;
            self.in_tail = self.rows;
        }
        Ok(self.durable + self.in_tail as u64)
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
        // the chunk's rows are in the stream now: a fresh tail starts after them (a kill
        // before this leaves the old tail, whose rows the reader skips by their index)
        new_tail(&self.tail, self.durable)?;
        self.in_tail = 0;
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
        let _ = std::fs::remove_file(&self.tail);
        Ok(())
    }
}

/// An empty tail whose first row will be row `first`, written whole and renamed into place.
fn new_tail(path: &Path, first: u64) -> Result<(), RunError> {
    crate::io::write_atomic(path, &first.to_le_bytes())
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
    if n == 0 {
        // nothing vouched for (a run killed before its first chunk): nothing to decode
        return Ok(Vec::new());
    }
    let mut dec = std::io::BufReader::new(
        zstd::stream::read::Decoder::new(file).map_err(|e| RunError::io(path, e))?,
    );
    let mut magic = vec![0u8; MAGIC.len()];
    dec.read_exact(&mut magic)
        .ok()
        .filter(|_| magic == MAGIC)
        .ok_or_else(|| corrupt("not an rlscape steps log (no `rlscape-steps/1` line)".into()))?;
    // the column names: one line, bounded
    let mut names = Vec::new();
    std::io::BufRead::read_until(&mut (&mut dec).take(4096), b'\n', &mut names)
        .map_err(|e| RunError::io(path, e))?;
    if names.pop() != Some(b'\n') {
        return Err(corrupt("no line of column names".into()));
    }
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
        // read as it arrives: a lying header costs what the file holds, not what it claims;
        // a stream torn by a kill ends here, and the tail has the rows after it
        let read = (&mut dec).take(bytes).read_to_end(&mut buf);
        if read.is_err() || buf.len() as u64 != bytes {
            break;
        }
        let word = |c: usize, i: usize| {
            let at = (c * rows + i) * 8;
            <[u8; 8]>::try_from(&buf[at..at + 8]).expect("8 bytes")
        };
        for i in 0..rows.min((n - out.len() as u64) as usize) {
            for (c, v) in row.iter_mut().enumerate() {
                *v = value(c, word(c, i));
            }
            out.push(f(&row));
        }
    }
    if (out.len() as u64) < n {
        read_tail(&path.with_file_name(TAIL), n, width, &f, &mut out)?;
    }
    crate::io::complete(path, out, n)
}

/// Column `c`'s 8 bytes as the value a reader gets: step and episode are u64s, read as f64
/// as the CSV reader gives them; the rest are f64s.
fn value(c: usize, b: [u8; 8]) -> f64 {
    if c < INTEGER_COLUMNS {
        u64::from_le_bytes(b) as f64
    } else {
        f64::from_le_bytes(b)
    }
}

/// The rows of a live or killed writer's tail that follow the `out.len()` rows read from the
/// stream, up to `n` in all (whole rows only; a missing tail adds none).
fn read_tail<T>(
    path: &Path,
    n: u64,
    width: usize,
    f: &impl Fn(&[f64]) -> T,
    out: &mut Vec<T>,
) -> Result<(), RunError> {
    let Ok(mut file) = std::fs::File::open(path) else {
        return Ok(());
    };
    let mut head = [0u8; 8];
    if file.read_exact(&mut head).is_err() {
        return Ok(());
    }
    let first = u64::from_le_bytes(head);
    let have = out.len() as u64;
    if first > have {
        return Err(RunError::file(
            path,
            format!(
                "starts at row {first}, but the stream ends at row {have}; the file is corrupt"
            ),
        ));
    }
    let row = 8 * width as u64;
    let want = n - have;
    // whole rows from row `have` on: skip those the stream already gave
    let skip = (have - first).saturating_mul(row);
    std::io::copy(&mut (&mut file).take(skip), &mut std::io::sink())
        .map_err(|e| RunError::io(path, e))?;
    let mut buf = Vec::new();
    (&mut file)
        .take(want.saturating_mul(row))
        .read_to_end(&mut buf)
        .map_err(|e| RunError::io(path, e))?;
    let mut vals = vec![0.0; width];
    for r in buf.chunks_exact(row as usize) {
        for (c, v) in vals.iter_mut().enumerate() {
            *v = value(c, r[8 * c..8 * c + 8].try_into().expect("8 bytes"));
        }
        out.push(f(&vals));
    }
    Ok(())
}
