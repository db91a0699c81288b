//! Low-level file helpers: atomic writes, timestamps, safetensors encode/decode.

use crate::RunError;
use rayon::prelude::*;
use safetensors::tensor::{Dtype, TensorView};
use std::collections::HashMap;
use std::io::Write;
use std::path::Path;

/// Write `bytes` to `path` through a temporary sibling and a rename, so readers see either the
/// old file or the whole new one.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), RunError> {
    let tmp = path.with_extension(format!(
        "{}.tmp",
        path.extension().and_then(|e| e.to_str()).unwrap_or("")
    ));
    let mut f = std::fs::File::create(&tmp).map_err(|e| RunError::io(&tmp, e))?;
    // a full disk or a failed rename leaves no temporary file behind
    let gone = |e: RunError| {
        let _ = std::fs::remove_file(&tmp);
        e
    };
    f.write_all(bytes)
        .map_err(|e| gone(RunError::io(&tmp, e)))?;
    // No fsync: rename is atomic against a killed process, which is what a run must survive;
    // fsync per checkpoint would dominate short episodes.
    drop(f);
    std::fs::rename(&tmp, path).map_err(|e| gone(RunError::io(path, e)))
}

/// UTC now as `YYYY-MM-DDTHH:MM:SSZ`.
pub fn iso8601_now() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs() as i64)
        .unwrap_or(0);
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    // Civil date from days since 1970-01-01 (H. Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        (rem / 60) % 60,
        rem % 60
    )
}

/// A tensor to write: name, shape, values.
pub struct Tensor<'a> {
    pub name: &'a str,
    pub shape: Vec<usize>,
    pub data: TensorData<'a>,
}

pub enum TensorData<'a> {
    F64(&'a [f64]),
    /// f64 values stored as F32: each must be an f32 value exactly (the caller checks)
    F32(&'a [f64]),
    I64(Vec<i64>),
}

impl<'a> Tensor<'a> {
    pub fn f64(name: &'a str, shape: Vec<usize>, data: &'a [f64]) -> Self {
        Tensor {
            name,
            shape,
            data: TensorData::F64(data),
        }
    }
    /// Stored as F32 when `f32` (the values are f32 ones widened), else as F64.
    pub fn real(name: &'a str, shape: Vec<usize>, data: &'a [f64], f32: bool) -> Self {
        Tensor {
            name,
            shape,
            data: if f32 {
                TensorData::F32(data)
            } else {
                TensorData::F64(data)
            },
        }
    }
    pub fn i64(name: &'a str, shape: Vec<usize>, data: Vec<i64>) -> Self {
        Tensor {
            name,
            shape,
            data: TensorData::I64(data),
        }
    }
}

pub fn encode(tensors: &[Tensor]) -> Vec<u8> {
    let bytes: Vec<(String, Dtype, Vec<usize>, Vec<u8>)> = tensors
        .iter()
        .map(|t| {
            let (dtype, raw) = match &t.data {
                TensorData::F64(v) => {
                    (Dtype::F64, v.iter().flat_map(|x| x.to_le_bytes()).collect())
                }
                TensorData::F32(v) => (
                    Dtype::F32,
                    v.iter().flat_map(|&x| (x as f32).to_le_bytes()).collect(),
                ),
                TensorData::I64(v) => {
                    (Dtype::I64, v.iter().flat_map(|x| x.to_le_bytes()).collect())
                }
            };
            (t.name.to_string(), dtype, t.shape.clone(), raw)
        })
        .collect();
    let views: Vec<(String, TensorView)> = bytes
        .iter()
        .map(|(n, d, s, b)| {
            (
                n.clone(),
                TensorView::new(*d, s.clone(), b).expect("shape matches data length"),
            )
        })
        .collect();
    safetensors::serialize(views, &None::<HashMap<String, String>>)
        .expect("serialising in-memory tensors cannot fail")
}

/// Decoded tensors of one safetensors file: name → (shape, values as f64).
pub struct Decoded {
    pub path: std::path::PathBuf,
    pub tensors: HashMap<String, (Vec<usize>, Vec<f64>)>,
}

/// How a tensor's values are stored in a run file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stored {
    F32,
    F64,
    I64,
}

/// Visit every tensor of the safetensors file at `path` with its name, stored type, shape and
/// little-endian bytes, after checking the file is whole. Errors name the file.
pub fn read_tensors(
    path: &Path,
    mut visit: impl FnMut(&str, Stored, &[usize], &[u8]) -> Result<(), RunError>,
) -> Result<(), RunError> {
    let bytes = read_parallel(path).map_err(|e| match e.kind() {
        std::io::ErrorKind::NotFound => RunError::file(
            path,
            "missing; is this a run directory written by `rlscape train` or an rlscape recorder?",
        ),
        _ => RunError::io(path, e),
    })?;
    let st = safetensors::SafeTensors::deserialize(&bytes).map_err(|e| {
        RunError::file(
            path,
            format!(
                "truncated or corrupt safetensors file ({e}); re-run training to regenerate it"
            ),
        )
    })?;
    for (name, view) in st.tensors() {
        let stored = match view.dtype() {
            Dtype::F64 => Stored::F64,
            Dtype::F32 => Stored::F32,
            Dtype::I64 => Stored::I64,
            other => {
                return Err(RunError::file(
                    path,
                    format!("tensor `{name}` has dtype {other:?}; expected F64, F32 or I64"),
                ))
            }
        };
        visit(&name, stored, view.shape(), view.data())?;
    }
    Ok(())
}

/// The whole file, read in fixed 8 MiB blocks by the thread pool: one thread copying a
/// 259 MB SAC run's snapshots out of the page cache took 0.15 s, two take 0.08 s.
#[cfg(unix)]
fn read_parallel(path: &Path) -> std::io::Result<Vec<u8>> {
    use std::os::unix::fs::FileExt;
    const BLOCK: usize = 8 << 20;
    let f = std::fs::File::open(path)?;
    let mut bytes = vec![0u8; f.metadata()?.len() as usize];
    bytes
        .par_chunks_mut(BLOCK)
        .enumerate()
        .try_for_each(|(i, b)| f.read_exact_at(b, (i * BLOCK) as u64))?;
    Ok(bytes)
}

#[cfg(not(unix))]
fn read_parallel(path: &Path) -> std::io::Result<Vec<u8>> {
    std::fs::read(path)
}

/// Every tensor of the file at `path`, its values widened (exactly) to f64.
pub fn decode(path: &Path) -> Result<Decoded, RunError> {
    decode_where(path, |_| true)
}

/// The tensors of the file at `path` whose names `keep` accepts, widened to f64 (the file is
/// still checked whole).
pub fn decode_where(path: &Path, keep: impl Fn(&str) -> bool) -> Result<Decoded, RunError> {
    decode_from(path, |visit| {
        read_tensors(path, |name, stored, shape, data| {
            if keep(name) {
                visit(name, stored, shape, data)
            } else {
                Ok(())
            }
        })
    })
}

/// A tensor visitor: name, stored type, shape, little-endian bytes.
pub type Visit<'a> = dyn FnMut(&str, Stored, &[usize], &[u8]) -> Result<(), RunError> + 'a;

/// The tensors `read` hands its visitor, widened (exactly) to f64; `path` names them in errors.
pub(crate) fn decode_from(
    path: &Path,
    read: impl FnOnce(&mut Visit) -> Result<(), RunError>,
) -> Result<Decoded, RunError> {
    let mut tensors = HashMap::new();
    read(&mut |name, stored, shape, data| {
        let width = stored.size();
        let widen = |c: &[u8]| match stored {
            Stored::F64 => f64::from_le_bytes(c.try_into().unwrap()),
            Stored::F32 => f32::from_le_bytes(c.try_into().unwrap()) as f64,
            Stored::I64 => i64::from_le_bytes(c.try_into().unwrap()) as f64,
        };
        // exact conversions, so in parallel over fixed blocks (a SAC run's snapshots are
        // 10⁸ values)
        let mut values = vec![0.0; data.len() / width];
        values
            .par_chunks_mut(1 << 16)
            .zip(data.par_chunks(width << 16))
            .for_each(|(out, bytes)| {
                for (v, c) in out.iter_mut().zip(bytes.chunks_exact(width)) {
                    *v = widen(c);
                }
            });
        tensors.insert(name.to_string(), (shape.to_vec(), values));
        Ok(())
    })?;
    Ok(Decoded {
        path: path.to_path_buf(),
        tensors,
    })
}

impl Decoded {
    /// A required tensor with its shape checked against `rank` (and `rows` when given).
    /// Whether the file holds tensor `name` (an optional one).
    pub fn has(&self, name: &str) -> bool {
        self.tensors.contains_key(name)
    }

    pub fn take(
        &mut self,
        name: &str,
        rank: usize,
        rows: Option<usize>,
    ) -> Result<(Vec<usize>, Vec<f64>), RunError> {
        let (shape, v) = self.tensors.remove(name).ok_or_else(|| {
            RunError::file(
                &self.path,
                format!("has no tensor `{name}`; the file is not a complete rlscape run file"),
            )
        })?;
        if shape.len() != rank || rows.is_some_and(|r| shape[0] != r) {
            return Err(RunError::file(
                &self.path,
                format!(
                    "tensor `{name}` has shape {shape:?}; expected rank {rank}{}",
                    rows.map(|r| format!(" with {r} rows")).unwrap_or_default()
                ),
            ));
        }
        Ok((shape, v))
    }
}

/// `out`, the rows read of a log at `path`, when they are the `n` the manifest vouches for.
pub(crate) fn complete<T>(path: &Path, out: Vec<T>, n: u64) -> Result<Vec<T>, RunError> {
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
