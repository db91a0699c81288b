//! The paths a command is given: the run it reads (bad input when it is not one) and the
//! `--out` it writes, checked before any work and written all at once or not at all.

use crate::error::{usage, UsageError};
use anyhow::{Context, Result};
use std::path::Path;

/// The run a user named, read: whatever is wrong with it (not a run, a truncated or
/// wrong-shaped file, a future format) is bad input, exit 2, as for `landscape`.
pub fn open_run(dir: &Path) -> Result<run::Run> {
    run::Run::open(dir).map_err(|e| usage(e.to_string()))
}

/// Writes a command's outputs with `write` into a fresh hidden sibling of `out`, then moves
/// them into `out` (created, or an existing directory) file by file: a failure on the way (a
/// full disk, a figure that cannot be drawn) removes what was written and leaves `out` as it
/// was, so an error never leaves half an output behind.
pub fn staged(out: &Path, write: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
    let name = out
        .file_name()
        .map_or_else(|| "out".into(), |n| n.to_string_lossy().into_owned());
    let parent = out.parent().filter(|p| !p.as_os_str().is_empty());
    let stage = parent
        .unwrap_or(Path::new("."))
        .join(format!(".{name}.partial-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&stage);
    let moved = (|| -> Result<()> {
        std::fs::create_dir_all(&stage)
            .map_err(|e| usage(format!("--out {}: cannot write ({e})", out.display())))?;
        write(&stage)?;
        std::fs::create_dir_all(out)
            .map_err(|e| usage(format!("--out {}: cannot create ({e})", out.display())))?;
        for entry in std::fs::read_dir(&stage)? {
            let entry = entry?;
            let to = out.join(entry.file_name());
            if to.is_dir() {
                std::fs::remove_dir_all(&to)?;
            }
            std::fs::rename(entry.path(), &to)
                .with_context(|| format!("moving into {}", out.display()))?;
        }
        Ok(())
    })();
    let _ = std::fs::remove_dir_all(&stage);
    // an error names `out`, not the hidden directory it never became
    moved.map_err(|e| {
        let line =
            format!("{e:#}").replace(&stage.display().to_string(), &out.display().to_string());
        if e.downcast_ref::<UsageError>().is_some() {
            usage(line)
        } else {
            anyhow::anyhow!(line)
        }
    })
}

/// `--out DIR` checked before any work, creating nothing: refused (one line, exit 2, naming
/// it) when it or an ancestor is a file, when it is a symlink that resolves to nothing (dangling,
/// or a loop), or when the directory that would hold it cannot be written, so nothing is
/// computed for an output that cannot be kept.
pub fn writable_out(out: &Path) -> Result<()> {
    if std::fs::symlink_metadata(out).is_ok_and(|m| m.file_type().is_symlink())
        && std::fs::metadata(out).is_err()
    {
        return Err(usage(format!(
            "--out {}: is a symlink that resolves to nothing (dangling, or a loop); give a directory",
            out.display()
        )));
    }
    if out.is_file() {
        return Err(usage(format!(
            "--out {}: is a file; give a directory",
            out.display()
        )));
    }
    // the nearest part of the path that exists must be a directory we can write in
    let mut dir = out;
    while !dir.exists() {
        dir = match dir.parent() {
            Some(p) if !p.as_os_str().is_empty() => p,
            _ => Path::new("."),
        };
    }
    if !dir.is_dir() {
        return Err(usage(format!(
            "--out {}: {} is a file, not a directory",
            out.display(),
            dir.display()
        )));
    }
    let probe = dir.join(format!(".rlscape-probe-{}", std::process::id()));
    std::fs::write(&probe, b"").map_err(|e| {
        usage(format!(
            "--out {}: cannot write in {} ({e})",
            out.display(),
            dir.display()
        ))
    })?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}
