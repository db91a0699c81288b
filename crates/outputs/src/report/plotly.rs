//! plotly.js for the pages: pinned, from npm once into a cache, or from `$RLSCAPE_PLOTLY`.

use crate::{Error, Result};
use std::path::{Path, PathBuf};

/// The npm package the page draws with, pinned.
const PLOTLY: &str = "plotly.js-dist-min@4.3.1";

/// Where plotly.min.js is: `$RLSCAPE_PLOTLY` when set; else the cache
/// (`$RLSCAPE_PLOTLY_DIR`, default `~/.cache/rlscape/plotly`), fetched into it from the npm
/// registry on first use (`npm pack`, which checks the package's integrity).
pub fn plotly() -> Result<PathBuf> {
    if let Some(p) = std::env::var_os("RLSCAPE_PLOTLY") {
        let p = PathBuf::from(p);
        return match p.is_file() {
            true => Ok(p),
            false => Err(Error::Input(format!(
                "RLSCAPE_PLOTLY={}: no such file; point it at a plotly.min.js ({PLOTLY}), or unset it to fetch one from npm",
                p.display()
            ))),
        };
    }
    let dir = match (
        std::env::var_os("RLSCAPE_PLOTLY_DIR"),
        std::env::var_os("HOME"),
    ) {
        (Some(d), _) => PathBuf::from(d),
        (None, Some(h)) => PathBuf::from(h).join(".cache/rlscape/plotly"),
        (None, None) => {
            return Err(Error::Input(
                "no HOME for plotly's cache: set RLSCAPE_PLOTLY_DIR (or RLSCAPE_PLOTLY)".into(),
            ))
        }
    };
    let js = dir.join("package/plotly.min.js");
    if js.exists() {
        return Ok(js);
    }
    // said once, on the one run that fetches it: every later page takes the cached copy
    eprintln!(
        "report: fetching plotly.js ({PLOTLY}, from npm) into {} (once)",
        home_relative(&dir)
    );
    // unpacked in a fresh directory and renamed into place, so a failed or concurrent fetch
    // never leaves a half-written package behind
    let tmp = dir.join(format!(".fetch-{}", std::process::id()));
    let fail = |what: String| {
        let _ = std::fs::remove_dir_all(&tmp);
        Error::Input(format!(
            "{what}; install npm, or set RLSCAPE_PLOTLY to a plotly.min.js ({PLOTLY})"
        ))
    };
    std::fs::create_dir_all(&tmp).map_err(|e| fail(format!("{}: {e}", tmp.display())))?;
    let run = |cmd: &str, args: &[&str]| -> Result<()> {
        let out = std::process::Command::new(cmd)
            .args(args)
            .current_dir(&tmp)
            .output()
            .map_err(|e| fail(format!("cannot run {cmd} ({e})")))?;
        if !out.status.success() {
            let err = String::from_utf8_lossy(&out.stderr);
            let last = err.lines().last().unwrap_or("").to_string();
            return Err(fail(format!("{cmd} {} failed: {last}", args.join(" "))));
        }
        Ok(())
    };
    run("npm", &["pack", PLOTLY, "--silent"])?;
    let tgz = format!("{}.tgz", PLOTLY.replace('@', "-"));
    run("tar", &["xzf", &tgz])?;
    match std::fs::rename(tmp.join("package"), dir.join("package")) {
        Ok(()) => {}
        // another process got there first: its copy serves
        Err(_) if js.exists() => {}
        Err(e) => return Err(fail(format!("{}: {e}", dir.display()))),
    }
    let _ = std::fs::remove_dir_all(&tmp);
    Ok(js)
}

/// `dir` with `$HOME` written as `~`, as a reader types it.
fn home_relative(dir: &Path) -> String {
    match std::env::var_os("HOME").map(PathBuf::from) {
        Some(h) if !h.as_os_str().is_empty() && dir.starts_with(&h) && dir != h => {
            format!("~/{}", dir.strip_prefix(&h).unwrap_or(dir).display())
        }
        _ => dir.display().to_string(),
    }
}
