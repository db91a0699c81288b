//! `rlscape simulate`: the Fig. 2.5 PD baseline, streamed to disk. Nothing grows with
//! `--duration` but the CSV: its rows go straight to a temporary file renamed at the end, the
//! settling time is measured in a second pass of the (deterministic) loop, and the figure is
//! drawn from a min–max envelope of at most `FIGURE_SAMPLES` samples. So the only bound is the
//! disk, which is checked before the first step.

use crate::error::{outputs_error, usage};
use crate::paths::writable_out;
use crate::say::progress_bar;
use anyhow::{Context, Result};
use std::io::Write;
use std::path::Path;

/// The figure's samples: up to this many the trajectory is drawn as it is; beyond, as the
/// per-bucket minimum and maximum of every series (so no peak is lost to the thinning).
const FIGURE_SAMPLES: u64 = 20_000;

/// The longest a trajectory.csv row can be: ten [`Field`]s (≤ 25 characters each) and their
/// separators.
const ROW_BYTES: u64 = 10 * 26;

/// A CSV number in the shortest form that reads back exactly: plain where that is short, with an
/// exponent where plain would be long (Rust prints 1e-300 plain with 300 zeros, and the
/// angular rate decays that far on a long run), so a row's length is bounded.
struct Field(f64);

impl std::fmt::Display for Field {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let a = self.0.abs();
        if a == 0.0 || !a.is_finite() || (1e-5..1e16).contains(&a) {
            write!(f, "{}", self.0)
        } else {
            write!(f, "{:e}", self.0)
        }
    }
}

pub fn simulate(preset: &str, out: &Path, duration: f64) -> Result<()> {
    if preset != "pd-baseline" {
        return Err(usage(format!(
            "--preset {preset}: unknown; the available preset is pd-baseline"
        )));
    }
    if !(duration.is_finite() && duration > 0.0) {
        return Err(usage(format!(
            "--duration {duration}: give a positive number of seconds"
        )));
    }
    let p = plants::pd_preset();
    let steps = plants::pd_steps(&p, duration);
    writable_out(out)?;
    if let Some((free, on)) = free_bytes(out) {
        let need = (steps + 2).saturating_mul(ROW_BYTES);
        if need > free {
            let fits = (free / ROW_BYTES).saturating_sub(2) as f64 * p.dt;
            return Err(usage(format!(
                "--duration {duration}: {:.3e} steps of {} s make a trajectory.csv of up to {}, more than the {} free on {}; use at most --duration {:.0}",
                steps as f64,
                p.dt,
                bytes(need),
                bytes(free),
                on.display(),
                fits.floor()
            )));
        }
    }
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let path = out.join("trajectory.csv");
    let tmp = out.join("trajectory.csv.tmp");
    // Fig. 2.5: Kp = I, Kd = 10·I
    let written = write_trajectory(&p, duration, steps, &tmp);
    let (summary, figure) = match written {
        Ok(w) => w,
        Err(e) => {
            let _ = std::fs::remove_file(&tmp);
            return Err(e);
        }
    };
    std::fs::rename(&tmp, &path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        anyhow::Error::new(e).context(format!("writing {}", path.display()))
    })?;
    // the PD loop linearised at the target (issue 13, part 2): what a learned policy's
    // `rlscape stability` is measured against
    let plant = plants::Plant::SpacecraftEuler(p.clone());
    let pd = |x: &[f64]| {
        (0..3)
            .map(|j| -x[j] - 10.0 * x[j + 3])
            .collect::<Vec<f64>>()
    };
    let lin = eval::stability::linearise(&plant, &pd, None).map_err(|e| usage(e.0))?;
    let summary = serde_json::json!({
        "preset": "pd-baseline", "kp": 1.0, "kd": 10.0, "duration": duration,
        "settled_at": summary.settled_at, "max_abs_torque": summary.max_abs_torque,
        "meets_spec": summary.settled_at.is_some_and(|t| t <= 100.0) && summary.max_abs_torque < 1.0,
        "plant": plant,
        "closed_loop": lin,
    });
    run::write_atomic(
        &out.join("summary.json"),
        serde_json::to_string_pretty(&summary)?.as_bytes(),
    )?;
    outputs::plots::pd_baseline(&figure, out).map_err(outputs_error)?;
    println!(
        "{}: settled at {} s, max |u| = {:.4} N·m; wrote trajectory.csv, summary.json, pd_baseline.png/.svg",
        out.display(),
        figure
            .settled_at
            .map(|t| format!("{t:.2}"))
            .unwrap_or_else(|| "never".into()),
        figure.max_abs_torque
    );
    Ok(())
}

/// Run the loop into `tmp` as CSV; the summary, and the samples the figure draws (every one,
/// or the envelope of a long run) with the summary's numbers.
fn write_trajectory(
    p: &plants::SpacecraftEuler,
    duration: f64,
    steps: u64,
    tmp: &Path,
) -> Result<(plants::PdSummary, plants::PdResult)> {
    let f = std::fs::File::create(tmp).with_context(|| format!("writing {}", tmp.display()))?;
    let mut w = std::io::BufWriter::with_capacity(1 << 20, f);
    w.write_all(b"t,phi,theta,psi,w1,w2,w3,u1,u2,u3\n")?;
    let long = steps >= 1_000_000;
    let pb = long.then(|| progress_bar(true, steps + 1, "simulate"));
    let mut env = Envelope::new(steps + 1);
    let mut err = None;
    let mut k = 0u64;
    let s = plants::pd_stream(p, 1.0, 10.0, duration, |t, x, u| {
        env.push(t, x, u);
        let v = u.unwrap_or([f64::NAN; 3]);
        if err.is_none() {
            let row = std::iter::once(t).chain(x.iter().copied()).chain(v);
            let r = row.enumerate().try_for_each(|(i, a)| {
                let sep = if i == 9 { "\n" } else { "," };
                write!(w, "{}{sep}", Field(a))
            });
            if let Err(e) = r {
                err = Some(e);
            }
        }
        k += 1;
        if let Some(pb) = &pb {
            if k.is_multiple_of(1 << 16) {
                pb.set_position(k);
            }
        }
    });
    if let Some(pb) = pb {
        pb.finish_and_clear();
    }
    if let Some(e) = err {
        return Err(anyhow::Error::new(e).context(format!("writing {}", tmp.display())));
    }
    w.flush()
        .with_context(|| format!("writing {}", tmp.display()))?;
    let mut figure = env.finish();
    figure.settled_at = s.settled_at;
    figure.max_abs_torque = s.max_abs_torque;
    Ok((s, figure))
}

/// The samples a figure of `n` samples draws: all of them up to `FIGURE_SAMPLES`, else per
/// bucket of consecutive samples its first time with every series' minimum and its last time
/// with every series' maximum.
struct Envelope {
    bucket: u64,
    seen: u64,
    out: plants::PdResult,
    /// the open bucket: first and last time, per-series minima and maxima (6 states, 3 torques)
    lo: [f64; 9],
    hi: [f64; 9],
    t0: f64,
    t1: f64,
    torque: bool,
}

impl Envelope {
    fn new(n: u64) -> Self {
        let bucket = if n <= FIGURE_SAMPLES {
            1
        } else {
            n.div_ceil(FIGURE_SAMPLES / 2)
        };
        Envelope {
            bucket,
            seen: 0,
            out: plants::PdResult {
                t: vec![],
                states: vec![],
                torques: vec![],
                settled_at: None,
                max_abs_torque: 0.0,
            },
            lo: [f64::INFINITY; 9],
            hi: [f64::NEG_INFINITY; 9],
            t0: 0.0,
            t1: 0.0,
            torque: false,
        }
    }

    fn push(&mut self, t: f64, x: &[f64; 6], u: Option<[f64; 3]>) {
        if self.bucket == 1 {
            self.out.t.push(t);
            self.out.states.push(x.to_vec());
            self.out.torques.extend(u);
            return;
        }
        if self.seen.is_multiple_of(self.bucket) {
            self.t0 = t;
        }
        self.t1 = t;
        let v = u.map(|u| [x[0], x[1], x[2], x[3], x[4], x[5], u[0], u[1], u[2]]);
        let v = v.unwrap_or([
            x[0],
            x[1],
            x[2],
            x[3],
            x[4],
            x[5],
            f64::NAN,
            f64::NAN,
            f64::NAN,
        ]);
        for (i, &a) in v.iter().enumerate() {
            // NaN (no torque at the last state) leaves min and max as they are
            self.lo[i] = self.lo[i].min(a);
            self.hi[i] = self.hi[i].max(a);
        }
        self.torque |= u.is_some();
        self.seen += 1;
        if self.seen.is_multiple_of(self.bucket) {
            self.close();
        }
    }

    fn close(&mut self) {
        for (t, v) in [(self.t0, self.lo), (self.t1, self.hi)] {
            self.out.t.push(t);
            self.out.states.push(v[..6].to_vec());
            if self.torque {
                self.out.torques.push([v[6], v[7], v[8]]);
            }
        }
        self.lo = [f64::INFINITY; 9];
        self.hi = [f64::NEG_INFINITY; 9];
        self.torque = false;
    }

    fn finish(mut self) -> plants::PdResult {
        if self.bucket > 1 && !self.seen.is_multiple_of(self.bucket) {
            self.close();
        }
        self.out
    }
}

/// Bytes free for an unprivileged writer on the file system that would hold `out` (its nearest
/// existing ancestor), and that ancestor; None where it cannot be told.
fn free_bytes(out: &Path) -> Option<(u64, std::path::PathBuf)> {
    let mut dir = out;
    while !dir.exists() {
        dir = match dir.parent() {
            Some(p) if !p.as_os_str().is_empty() => p,
            _ => Path::new("."),
        };
    }
    #[cfg(unix)]
    {
        let s = rustix::fs::statvfs(dir).ok()?;
        Some((s.f_bavail.saturating_mul(s.f_frsize), dir.to_path_buf()))
    }
    #[cfg(not(unix))]
    {
        None
    }
}

fn bytes(b: u64) -> String {
    match b {
        b if b >= 1 << 40 => format!("{:.1} TB", b as f64 / (1u64 << 40) as f64),
        b if b >= 1 << 30 => format!("{:.1} GB", b as f64 / (1u64 << 30) as f64),
        b => format!("{:.1} MB", b as f64 / (1u64 << 20) as f64),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_short_run_is_drawn_whole_and_a_long_one_keeps_every_peak() {
        let feed = |n: u64, spike: u64| {
            let mut e = Envelope::new(n);
            for k in 0..n {
                let v = if k == spike { 7.0 } else { (k % 3) as f64 };
                let u = (k + 1 < n).then_some([-v, 0.0, 0.0]);
                e.push(k as f64, &[v, 0.0, 0.0, 0.0, 0.0, 0.0], u);
            }
            e.finish()
        };
        let short = feed(FIGURE_SAMPLES, 5);
        assert_eq!(short.t.len() as u64, FIGURE_SAMPLES);
        assert_eq!(short.torques.len() as u64, FIGURE_SAMPLES - 1);
        assert_eq!(short.states[5][0], 7.0);
        // 50 005 samples in buckets of ⌈50 005 / 10⁴⌉ = 6: 8 335 buckets, the last holding one
        let long = feed(50_005, 12_347);
        assert_eq!(long.t.len(), 2 * 8_335);
        // bucket 2 057 (samples 12 342..12 348) keeps the spike as its maximum, at its last time
        assert_eq!(
            (long.t[2 * 2_057 + 1], long.states[2 * 2_057 + 1][0]),
            (12_347.0, 7.0)
        );
        assert_eq!(long.torques[2 * 2_057][0], -7.0);
        let top = long.states.iter().map(|s| s[0]).fold(f64::MIN, f64::max);
        assert_eq!(top, 7.0);
        // every other bucket spans 0..2, as its samples do
        assert_eq!((long.states[0][0], long.states[1][0]), (0.0, 2.0));
        // the last bucket is the final state alone, without a torque
        assert_eq!(long.t[long.t.len() - 2..], [50_004.0, 50_004.0]);
        assert_eq!(long.torques.len(), long.t.len() - 2);
    }

    #[test]
    fn csv_numbers_are_short_and_read_back_exactly() {
        for x in [
            0.0,
            -0.0,
            0.01,
            123_456.78,
            1e-5,
            9.99e15,
            1e16,
            1e-300,
            -5e-324,
            f64::MAX,
        ] {
            let s = Field(x).to_string();
            assert!(s.len() <= 25, "{s}");
            assert_eq!(s.parse::<f64>().unwrap().to_bits(), x.to_bits(), "{s}");
        }
        assert_eq!(Field(0.01).to_string(), "0.01");
        assert_eq!(Field(1e-300).to_string(), "1e-300");
        assert_eq!(Field(f64::NAN).to_string(), "NaN");
    }
}
