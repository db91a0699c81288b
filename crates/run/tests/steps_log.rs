//! The per-step log of format /3 (`steps.zst` and, while a run is written, `steps.tail`):
//! every bit kept, bytes independent of checkpoints, a killed or torn log read to the rows its
//! manifest vouches for, and a /2 run's text log still read.

use run::RunWriter;

mod common;
use common::header;

/// Row `i` of a log with values no text round trip would keep as they are: ±0, subnormals,
/// NaN payloads, infinities, and ordinary numbers.
fn odd_row(i: u64) -> (u64, u64, [f64; 4], f64) {
    let special = [
        -0.0,
        f64::MIN_POSITIVE / 3.0,
        f64::from_bits(0x7ff8_0000_dead_beef),
        f64::NEG_INFINITY,
    ];
    let x = (i as f64 * 0.618_033_988_75).sin() * 1e3;
    let v = [x, x * x, special[(i % 4) as usize], 1.0 / (i as f64 + 1.0)];
    (i + 1, i / 1000 + 1, v, (i % 3) as f64 - 1.0)
}

fn log_rows(w: &mut RunWriter, rows: std::ops::Range<u64>, checkpoint_every: u64) {
    for i in rows {
        let (step, ep, v, u) = odd_row(i);
        w.log_step(step, ep, v[0], v[1], v[2], v[3], &[u]).unwrap();
        if checkpoint_every > 0 && (i + 1) % checkpoint_every == 0 {
            w.checkpoint().unwrap();
        }
    }
}

fn same_bits(a: f64, b: f64) -> bool {
    a.to_bits() == b.to_bits()
}

fn check_rows(steps: &[run::StepRow], n: u64) {
    assert_eq!(steps.len() as u64, n);
    for (i, r) in steps.iter().enumerate() {
        let (step, ep, v, u) = odd_row(i as u64);
        assert_eq!((r.step, r.episode), (step, ep), "row {i}");
        let got = [r.td_error, r.critic_loss, r.actor_signal, r.cost];
        assert!(
            got.iter().zip(v).all(|(a, b)| same_bits(*a, b)),
            "row {i}: {got:?} {v:?}"
        );
        assert!(same_bits(r.action[0], u), "row {i}");
    }
}

#[test]
fn the_step_log_keeps_every_bit_and_its_bytes_do_not_depend_on_the_checkpoints() {
    // two whole chunks and a last one of half as many rows
    const C: u64 = run::steps_log::CHUNK_ROWS as u64;
    let n = 2 * C + C / 2;
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    for (t, every) in [(&a, 0), (&b, 7777)] {
        let mut w = RunWriter::create(t.path(), header()).unwrap();
        log_rows(&mut w, 0..n, every);
        w.finish(false).unwrap();
        assert!(
            !t.path().join("steps.tail").exists(),
            "a finished log has no tail"
        );
        let m = run::read_manifest(t.path()).unwrap();
        check_rows(&run::read_steps(t.path(), &m).unwrap(), n);
    }
    let read = |t: &tempfile::TempDir| std::fs::read(t.path().join("steps.zst")).unwrap();
    assert!(read(&a) == read(&b), "checkpoints changed the file's bytes");
    // the `zstd` tool (when here) decodes it as a whole stream, with the documented lines
    if let Ok(o) = std::process::Command::new("zstd")
        .args(["-dc", a.path().join("steps.zst").to_str().unwrap()])
        .output()
    {
        if o.status.success() {
            assert!(o.stdout.starts_with(
                b"rlscape-steps/1\nstep,episode,td_error,critic_loss,actor_signal,cost,u1\n"
            ));
            // two lines, then 3 chunks of a u32 and 7 columns of 8 bytes a row
            let head =
                "rlscape-steps/1\nstep,episode,td_error,critic_loss,actor_signal,cost,u1\n".len();
            assert_eq!(o.stdout.len() as u64, head as u64 + 3 * 4 + n * 7 * 8);
        }
    }
}

#[test]
fn a_killed_step_log_reads_its_checkpointed_rows_from_the_stream_and_the_tail() {
    // a whole chunk and 3/4 of one checkpointed (the chunk in the stream, the rows in the
    // tail), 1/8 more logged but not, then the process dies with half a row torn onto the tail
    const C: u64 = run::steps_log::CHUNK_ROWS as u64;
    let n = C + 3 * C / 4;
    let t = tempfile::tempdir().unwrap();
    let mut w = RunWriter::create(t.path(), header()).unwrap();
    log_rows(&mut w, 0..n, C / 3);
    w.checkpoint().unwrap();
    log_rows(&mut w, n..n + C / 8, 0);
    drop(w);
    use std::io::Write;
    std::fs::OpenOptions::new()
        .append(true)
        .open(t.path().join("steps.tail"))
        .unwrap()
        .write_all(&[1, 2, 3])
        .unwrap();
    let m = run::read_manifest(t.path()).unwrap();
    assert_eq!(m.steps_logged, n);
    check_rows(&run::read_steps(t.path(), &m).unwrap(), n);
    // a tail that starts past the stream's end is damage, said as such
    std::fs::write(t.path().join("steps.tail"), (3 * C).to_le_bytes()).unwrap();
    let e = run::read_steps(t.path(), &m).unwrap_err().to_string();
    assert!(e.contains("steps.tail") && e.contains("corrupt"), "{e}");
    // killed while its second chunk's block was being written (the stream torn after the
    // first chunk), the tail still the one the last checkpoint appended to
    let t = tempfile::tempdir().unwrap();
    let mut w = RunWriter::create(t.path(), header()).unwrap();
    let n = C + C / 2;
    log_rows(&mut w, 0..n, 0);
    w.checkpoint().unwrap();
    let tail = std::fs::read(t.path().join("steps.tail")).unwrap();
    let stream = std::fs::metadata(t.path().join("steps.zst")).unwrap().len();
    log_rows(&mut w, n..2 * C, 0);
    drop(w);
    let zst = std::fs::read(t.path().join("steps.zst")).unwrap();
    assert!(zst.len() as u64 > stream + 8);
    std::fs::write(t.path().join("steps.zst"), &zst[..stream as usize + 8]).unwrap();
    std::fs::write(t.path().join("steps.tail"), tail).unwrap();
    let m = run::read_manifest(t.path()).unwrap();
    assert_eq!(m.steps_logged, n);
    check_rows(&run::read_steps(t.path(), &m).unwrap(), n);
    // killed before any checkpoint: nothing vouched for, nothing read, no error
    let t = tempfile::tempdir().unwrap();
    let mut w = RunWriter::create(t.path(), header()).unwrap();
    log_rows(&mut w, 0..10, 0);
    drop(w);
    let m = run::read_manifest(t.path()).unwrap();
    assert_eq!(run::read_steps(t.path(), &m).unwrap().len(), 0);
}

#[test]
fn a_format_2_run_reads_its_text_log() {
    // the same rows as a /2 run: steps.csv in Rust's shortest round-trip form
    let t = tempfile::tempdir().unwrap();
    let mut w = RunWriter::create(t.path(), header()).unwrap();
    log_rows(&mut w, 0..50, 0);
    w.finish(false).unwrap();
    let mut csv = String::from("step,episode,td_error,critic_loss,actor_signal,cost,u1\n");
    for i in 0..50 {
        let (step, ep, v, u) = odd_row(i);
        csv.push_str(&format!(
            "{step},{ep},{},{},{},{},{u}\n",
            v[0], v[1], v[2], v[3]
        ));
    }
    std::fs::write(t.path().join("steps.csv"), csv).unwrap();
    std::fs::remove_file(t.path().join("steps.zst")).unwrap();
    let p = t.path().join("run.json");
    let j = std::fs::read_to_string(&p).unwrap();
    std::fs::write(&p, j.replace("rlscape-run/3", "rlscape-run/2")).unwrap();
    let m = run::read_manifest(t.path()).unwrap();
    assert_eq!(m.steps_file(), "steps.csv");
    let steps = run::read_steps(t.path(), &m).unwrap();
    assert_eq!(steps.len(), 50);
    for (i, r) in steps.iter().enumerate() {
        let (_, _, v, _) = odd_row(i as u64);
        // text keeps the value, not a NaN's payload
        assert!(
            r.td_error == v[0] && (r.actor_signal == v[2] || v[2].is_nan()),
            "row {i}"
        );
    }
}
