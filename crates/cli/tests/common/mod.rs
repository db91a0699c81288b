//! What the sweep and reproduce tests share: running the binary, whether a Slurm answers, and
//! waiting for the jobs a `--slurm --submit` command said it submitted.

use std::process::{Command, Output};

/// The binary, outside any Slurm array task (a test run inside one must not take its shard).
pub fn rlscape(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rlscape"))
        .args(args)
        .env_remove("SLURM_ARRAY_TASK_ID")
        .env_remove("SLURM_ARRAY_TASK_COUNT")
        .output()
        .expect("rlscape runs")
}

/// [`rlscape`], which must succeed.
pub fn ok(args: &[&str]) -> Output {
    let o = rlscape(args);
    assert!(
        o.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

/// Whether the Slurm client commands reach a controller. Without one the caller skips its test
/// (and says so), unless RLSCAPE_REQUIRE_SLURM=1 (CI sets it after bringing Slurm up): then
/// this fails.
pub fn slurm_or_skip() -> bool {
    let reachable = Command::new("sinfo")
        .arg("-h")
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    if !reachable {
        assert_ne!(
            std::env::var("RLSCAPE_REQUIRE_SLURM").as_deref(),
            Ok("1"),
            "RLSCAPE_REQUIRE_SLURM=1 but no Slurm answers (sinfo)"
        );
        eprintln!("no Slurm reachable (scripts/slurm-local.sh up starts one): Slurm test skipped");
        // scripts/test.sh gathers these into its closing summary
        if let Some(log) = std::env::var_os("RLSCAPE_SKIP_LOG") {
            use std::io::Write;
            if let Ok(mut f) = std::fs::OpenOptions::new()
                .append(true)
                .create(true)
                .open(log)
            {
                // "test NAME": a whole test skipped, which scripts/test.sh counts as one
                let _ = writeln!(
                    f,
                    "test {}: no Slurm reachable (scripts/slurm-local.sh up starts one)",
                    std::thread::current().name().unwrap_or("a Slurm test")
                );
            }
        }
    }
    reachable
}

/// Waits (at most 5 min) until the array and merge jobs that `said` ("…submitted the array as
/// job A (…) and the merge as job M; …") names have left the queue.
pub fn wait_for_jobs(said: &str) {
    let job = |after: &str| -> String {
        let i = said.find(after).unwrap_or_else(|| panic!("{said}")) + after.len();
        said[i..]
            .chars()
            .take_while(|c| c.is_ascii_digit())
            .collect()
    };
    let (a, m) = (job("the array as job "), job("the merge as job "));
    let t0 = std::time::Instant::now();
    loop {
        let q = Command::new("squeue")
            .args(["-h", "-j", &format!("{a},{m}")])
            .output()
            .unwrap();
        if q.stdout.is_empty() {
            break;
        }
        assert!(
            t0.elapsed().as_secs() < 300,
            "jobs {a}, {m} still queued after 5 min"
        );
        std::thread::sleep(std::time::Duration::from_millis(500));
    }
}

/// The 2 % settling time of a trajectory.csv's rows (t, 6 states, 3 torques), as the PD
/// baseline's spec defines it: the first time after which every state stays within 2 % of the
/// largest excursion from the final state, around that final state.
#[allow(dead_code)] // two of the test files draw on it
pub fn settled_from(rows: &[Vec<f64>]) -> f64 {
    let fin = &rows.last().unwrap()[1..7];
    let span = rows[0][1..7]
        .iter()
        .zip(fin)
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    let outside = |r: &Vec<f64>| {
        r[1..7]
            .iter()
            .zip(fin)
            .any(|(v, f)| (v - f).abs() > 0.02 * span)
    };
    rows.iter()
        .rposition(outside)
        .map_or(0.0, |k| rows[k + 1][0])
}

#[allow(dead_code)]
/// [`rlscape`] with `env` set (e.g. a small RLSCAPE_WORK_BUDGET, so a bound is reached fast).
pub fn rlscape_env(args: &[&str], env: &[(&str, &str)]) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_rlscape"));
    c.args(args)
        .env_remove("SLURM_ARRAY_TASK_ID")
        .env_remove("SLURM_ARRAY_TASK_COUNT");
    for (k, v) in env {
        c.env(k, v);
    }
    c.output().expect("rlscape runs")
}

/// The per-step log of the finished run in `run`, decoded by hand from its documented layout
/// (docs/run-format.md: a zstd stream of a magic line, the column names, then chunks of
/// columns): the column names and the rows, step and episode as f64.
#[allow(dead_code)]
pub fn step_rows(run: &std::path::Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let f = std::fs::File::open(run.join("steps.zst")).expect("steps.zst");
    let raw = zstd::stream::decode_all(f).expect("a whole zstd stream");
    let mut lines = raw.splitn(3, |&b| b == b'\n');
    assert_eq!(lines.next(), Some(&b"rlscape-steps/1"[..]));
    let names: Vec<String> = String::from_utf8(lines.next().unwrap().to_vec())
        .unwrap()
        .split(',')
        .map(String::from)
        .collect();
    let mut body = lines.next().unwrap_or(&[]);
    let mut rows = vec![];
    while body.len() >= 4 {
        let r = u32::from_le_bytes(body[..4].try_into().unwrap()) as usize;
        let cols = &body[4..4 + 8 * r * names.len()];
        for i in 0..r {
            rows.push(
                (0..names.len())
                    .map(|c| {
                        let b: [u8; 8] = cols[8 * (c * r + i)..8 * (c * r + i + 1)]
                            .try_into()
                            .unwrap();
                        if c < 2 {
                            u64::from_le_bytes(b) as f64
                        } else {
                            f64::from_le_bytes(b)
                        }
                    })
                    .collect(),
            );
        }
        body = &body[4 + 8 * r * names.len()..];
    }
    (names, rows)
}
