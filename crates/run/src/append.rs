//! Tensors that grow over a run (the snapshots, the trace), appended row by row while it trains
//! and joined into one safetensors file when it finishes.
//!
//! While a run is written, each tensor `NAME` of `SUB` (`snapshots`, `trace`) is a raw
//! little-endian file `SUB/NAME.f32|f64|i64`: rows are appended as they come, and `run.json`
//! says at each checkpoint how many were complete, exactly as for the CSV logs. So a checkpoint
//! writes only what is new and the writer holds no rows: O(N) bytes and flat memory over N
//! snapshots (rewriting one whole file per checkpoint was O(N²)). A kill leaves the files at
//! most a few rows ahead of the manifest, and readers take the manifest's count. `finish` joins
//! them into `SUB.safetensors`, the layout a finished run has always had.

use crate::io::Stored;
use crate::RunError;
use std::io::{Read, Seek, Write};
use std::path::{Path, PathBuf};

impl Stored {
    /// Bytes per value.
    pub fn size(self) -> usize {
        match self {
            Stored::F32 => 4,
            Stored::F64 | Stored::I64 => 8,
        }
    }
    fn ext(self) -> &'static str {
        match self {
            Stored::F32 => "f32",
            Stored::F64 => "f64",
            Stored::I64 => "i64",
        }
    }
    fn safetensors_dtype(self) -> &'static str {
        match self {
            Stored::F32 => "F32",
            Stored::F64 => "F64",
            Stored::I64 => "I64",
        }
    }
}

/// The appended file of tensor `name` under `dir/sub`, if there is one (its extension says how
/// it is stored).
pub(crate) fn appended_file(dir: &Path, sub: &str, name: &str) -> Option<(PathBuf, Stored)> {
    [Stored::F32, Stored::F64, Stored::I64]
        .into_iter()
        .map(|s| (dir.join(sub).join(format!("{name}.{}", s.ext())), s))
        .find(|(p, _)| p.is_file())
}

/// The first `rows` rows of `width` values of the appended tensor `name` (a run being written
/// or killed): its stored type, its shape ([rows] when `scalar`) and its bytes. The file may
/// hold more rows than the manifest vouches for, never fewer.
pub(crate) fn read_appended(
    dir: &Path,
    sub: &str,
    name: &str,
    rows: u64,
    width: usize,
    scalar: bool,
) -> Result<(Stored, Vec<usize>, Vec<u8>), RunError> {
    let Some((path, stored)) = appended_file(dir, sub, name) else {
        return Err(RunError::file(
            &dir.join(sub).join(format!("{name}.*")),
            "missing; run.json says the run is still appending its rows here",
        ));
    };
    let mut f = std::fs::File::open(&path).map_err(|e| RunError::io(&path, e))?;
    let have = f.metadata().map_err(|e| RunError::io(&path, e))?.len();
    let row = (width * stored.size()) as u64;
    // checked: a damaged manifest may claim any count
    let want = rows.checked_mul(row).filter(|&w| w <= have);
    let Some(want) = want else {
        return Err(RunError::file(
            &path,
            format!(
                "holds {} complete rows of {width}; run.json says {rows}",
                have / row.max(1)
            ),
        ));
    };
    let mut bytes = vec![0u8; want as usize];
    f.read_exact(&mut bytes)
        .map_err(|e| RunError::io(&path, e))?;
    let shape = if scalar {
        vec![rows as usize]
    } else {
        vec![rows as usize, width]
    };
    Ok((stored, shape, bytes))
}

fn column_path(dir: &Path, sub: &str, c: &Column) -> PathBuf {
    dir.join(sub).join(format!("{}.{}", c.name, c.stored.ext()))
}

/// One appended tensor: its name, values per row, whether it is stored as [N] (one value a
/// row), how it is stored, its rows so far, and its file once the first row came.
pub(crate) struct Column {
    pub name: String,
    pub width: usize,
    pub scalar: bool,
    pub stored: Stored,
    pub rows: u64,
    file: Option<std::io::BufWriter<std::fs::File>>,
}

impl Column {
    pub fn new(name: &str, width: usize, scalar: bool, stored: Stored) -> Self {
        Column {
            name: name.into(),
            width,
            scalar,
            stored,
            rows: 0,
            file: None,
        }
    }
}

/// The appended tensors of one file-to-be (`sub`.safetensors).
pub(crate) struct Appender {
    pub sub: &'static str,
    pub cols: Vec<Column>,
    /// one row's bytes, reused
    bytes: Vec<u8>,
}

impl Appender {
    pub fn new(sub: &'static str, cols: Vec<Column>) -> Self {
        Appender {
            sub,
            cols,
            bytes: vec![],
        }
    }

    fn path(&self, dir: &Path, c: &Column) -> PathBuf {
        column_path(dir, self.sub, c)
    }

    /// Append one row (`width` values, the caller has checked) to column `i`.
    pub fn push(&mut self, dir: &Path, i: usize, row: &[f64]) -> Result<(), RunError> {
        let c = &mut self.cols[i];
        if c.file.is_none() {
            let path = column_path(dir, self.sub, c);
            std::fs::create_dir_all(dir.join(self.sub)).map_err(|e| RunError::io(dir, e))?;
            let f = std::fs::File::create(&path).map_err(|e| RunError::io(&path, e))?;
            c.file = Some(std::io::BufWriter::with_capacity(1 << 16, f));
        }
        self.bytes.clear();
        for &x in row {
            match c.stored {
                // exact: the writer checks f32 values are f32 ones
                Stored::F32 => self.bytes.extend_from_slice(&(x as f32).to_le_bytes()),
                Stored::F64 => self.bytes.extend_from_slice(&x.to_le_bytes()),
                Stored::I64 => self.bytes.extend_from_slice(&(x as i64).to_le_bytes()),
            }
        }
        let f = c.file.as_mut().expect("opened above");
        if let Err(e) = f.write_all(&self.bytes) {
            return Err(RunError::io(&column_path(dir, self.sub, c), e));
        }
        c.rows += 1;
        Ok(())
    }

    /// Push every appended row to the files (before the manifest vouches for them).
    pub fn flush(&mut self, dir: &Path) -> Result<(), RunError> {
        for i in 0..self.cols.len() {
            let path = self.path(dir, &self.cols[i]);
            if let Some(f) = self.cols[i].file.as_mut() {
                f.flush().map_err(|e| RunError::io(&path, e))?;
            }
        }
        Ok(())
    }

    /// Join the appended files into `dir/SUB.safetensors` (written to a temporary name and
    /// renamed, as every whole file is), streaming, so memory stays flat. Columns with no rows
    /// that `optional` accepts are left out; nothing is written when no column has a row.
    /// Returns whether the file was written.
    pub fn join(&mut self, dir: &Path, optional: impl Fn(&str) -> bool) -> Result<bool, RunError> {
        self.flush(dir)?;
        if self.cols.iter().all(|c| c.rows == 0) {
            return Ok(false);
        }
        let kept: Vec<&Column> = self
            .cols
            .iter()
            .filter(|c| c.rows > 0 || !optional(&c.name))
            .collect();
        // the safetensors header: name → dtype, shape, byte range, in column order
        let mut header = serde_json::Map::new();
        let mut at = 0usize;
        for c in &kept {
            let len = c.rows as usize * c.width * c.stored.size();
            let shape: Vec<usize> = if c.scalar {
                vec![c.rows as usize]
            } else {
                vec![c.rows as usize, c.width]
            };
            header.insert(
                c.name.clone(),
                serde_json::json!({"dtype": c.stored.safetensors_dtype(), "shape": shape, "data_offsets": [at, at + len]}),
            );
            at += len;
        }
        let mut json = serde_json::to_vec(&header).expect("header serialises");
        // the data starts 8-aligned, as safetensors writes it
        json.resize(json.len().next_multiple_of(8), b' ');
        let out = dir.join(format!("{}.safetensors", self.sub));
        let tmp = out.with_extension("safetensors.tmp");
        let gone = |e: RunError| {
            let _ = std::fs::remove_file(&tmp);
            e
        };
        let mut w = std::io::BufWriter::with_capacity(
            1 << 20,
            std::fs::File::create(&tmp).map_err(|e| RunError::io(&tmp, e))?,
        );
        let werr = |e| gone(RunError::io(&tmp, e));
        w.write_all(&(json.len() as u64).to_le_bytes())
            .map_err(werr)?;
        w.write_all(&json).map_err(werr)?;
        for c in &kept {
            let len = (c.rows as usize * c.width * c.stored.size()) as u64;
            if len == 0 {
                continue;
            }
            let src = self.path(dir, c);
            let mut f = std::fs::File::open(&src).map_err(|e| gone(RunError::io(&src, e)))?;
            f.rewind().map_err(|e| gone(RunError::io(&src, e)))?;
            let copied = std::io::copy(&mut f.take(len), &mut w).map_err(werr)?;
            if copied != len {
                return Err(gone(RunError::file(
                    &src,
                    format!("holds {copied} bytes; {} rows need {len}", c.rows),
                )));
            }
        }
        w.flush().map_err(werr)?;
        drop(w);
        std::fs::rename(&tmp, &out).map_err(|e| gone(RunError::io(&out, e)))?;
        Ok(true)
    }

    /// Remove the appended files (after the manifest stopped pointing at them).
    pub fn remove(&mut self, dir: &Path) {
        for c in &mut self.cols {
            c.file = None;
        }
        let _ = std::fs::remove_dir_all(dir.join(self.sub));
    }
}
