//! The run format: what is written is read back exactly; killed and damaged runs are reported,
//! not misread.

use run::{Head, ReferenceBatch, Role, Run, RunWriter, Status};
use std::path::Path;

mod common;
use common::{header, nets, write_run};

#[test]
fn written_values_read_back_bit_for_bit() {
    let t = tempfile::tempdir().unwrap();
    let mut w = write_run(t.path(), 4);
    let b = ReferenceBatch {
        rollout: None,
        state_dim: 4,
        action_dim: 1,
        states: (0..8).map(|i| i as f64 * 0.1).collect(),
        actions: vec![0.5, -0.5],
        costs: vec![0.0, 1.0],
        next_states: (0..8).map(|i| i as f64 * 0.2).collect(),
        next_actions: vec![-0.25, 0.75],
        dones: vec![0.0, 1.0],
        td_targets: vec![0.1 + 1e-17, 1.0],
        episode: None,
        ..Default::default()
    };
    w.reference("final", &b).unwrap();
    let m = w.finish(false).unwrap();
    assert_eq!(m.status, Status::Complete);
    let r = Run::open(t.path()).unwrap();
    assert_eq!(r.manifest.status, Status::Complete);
    assert_eq!(r.critic.rows, 4);
    assert_eq!(r.critic.row(2)[1], 1.0 + 3.0);
    assert_eq!(r.actor.row(3)[2], -1.0 - 4.0);
    assert_eq!(r.episode, vec![1, 2, 3, 4]);
    assert_eq!(r.step, vec![3, 6, 9, 12]);
    assert_eq!(r.reference("final").unwrap(), b);
    let steps = r.steps().unwrap();
    assert_eq!(steps.len(), 12);
    assert_eq!(steps[4].td_error, 0.1 * 5.0);
    assert_eq!(steps[4].action, vec![1.0 / 3.0]);
    assert_eq!(r.episodes().unwrap().len(), 4);
    // manifest published fields as the contract spells them
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(t.path().join("run.json")).unwrap()).unwrap();
    assert_eq!(j["format"], "rlscape-run/3");
    let nets = &j["analysis"]["networks"];
    assert_eq!(nets["critic"]["layers"], serde_json::json!([5, 3, 1]));
    assert_eq!(nets["actor"]["output_activation"], "tanh");
    assert_eq!(nets["actor"]["head"]["kind"], "tanh");
    assert_eq!(j["analysis"]["snapshots"]["critic"], "critic");
    assert_eq!(j["plant"]["kind"], "cartpole-discrete");
}

/// Linux only: elsewhere the reader cannot tell a dead writer from a live one (no /proc), and
/// a run reads as its manifest says.
#[cfg(target_os = "linux")]
#[test]
fn a_killed_run_reads_as_interrupted_up_to_its_last_checkpoint() {
    let t = tempfile::tempdir().unwrap();
    let mut w = write_run(t.path(), 3);
    // rows logged after the last checkpoint, then the process "dies" mid-line
    w.log_step(100, 4, 1.0, 1.0, 1.0, 1.0, &[0.0]).unwrap();
    drop(w);
    use std::io::Write;
    // the torn half of a row after the tail's whole ones
    std::fs::OpenOptions::new()
        .append(true)
        .open(t.path().join("steps.tail"))
        .unwrap()
        .write_all(&101u64.to_le_bytes()[..5])
        .unwrap();
    // the writer was another process that no longer exists
    let p = t.path().join("run.json");
    let mut j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
    j["writer"]["pid"] = serde_json::json!(u32::MAX - 1);
    std::fs::write(&p, serde_json::to_vec(&j).unwrap()).unwrap();

    let r = Run::open(t.path()).unwrap();
    assert_eq!(r.manifest.status, Status::Interrupted);
    assert_eq!(r.critic.rows, 3);
    let steps = r.steps().unwrap();
    assert_eq!(steps.len(), 9, "only checkpointed rows are read");
    assert_eq!(steps.last().unwrap().step, 9);
}

#[test]
fn a_live_run_reads_as_running() {
    let t = tempfile::tempdir().unwrap();
    let _w = write_run(t.path(), 2);
    assert_eq!(
        Run::open(t.path()).unwrap().manifest.status,
        Status::Running
    );
}

#[test]
fn a_diverged_run_keeps_its_step_and_stays_readable() {
    let t = tempfile::tempdir().unwrap();
    let mut w = write_run(t.path(), 2);
    w.mark_diverged(8, "critic loss is NaN");
    w.finish(false).unwrap();
    let r = Run::open(t.path()).unwrap();
    assert_eq!(r.manifest.status, Status::Diverged);
    assert_eq!(r.manifest.diverged_at_step, Some(8));
    assert_eq!(r.critic.rows, 2);
}

#[test]
fn damaged_files_give_errors_naming_the_file() {
    let t = tempfile::tempdir().unwrap();
    write_run(t.path(), 2).finish(false).unwrap();
    let snap = t.path().join("snapshots.safetensors");
    let bytes = std::fs::read(&snap).unwrap();
    std::fs::write(&snap, &bytes[..bytes.len() / 2]).unwrap();
    let e = Run::open(t.path()).err().unwrap().to_string();
    assert!(
        e.contains("snapshots.safetensors") && e.contains("truncated"),
        "{e}"
    );
    assert!(!e.contains('\n'));

    std::fs::remove_file(&snap).unwrap();
    let e = Run::open(t.path()).err().unwrap().to_string();
    assert!(
        e.contains("snapshots.safetensors") && e.contains("missing"),
        "{e}"
    );

    let e = Run::open(&t.path().join("nope")).err().unwrap().to_string();
    assert!(e.contains("run.json") && e.contains("missing"), "{e}");

    // a step log shorter than the manifest says
    let t2 = tempfile::tempdir().unwrap();
    write_run(t2.path(), 2).finish(false).unwrap();
    let s = std::fs::read(t2.path().join("steps.zst")).unwrap();
    std::fs::write(t2.path().join("steps.zst"), &s[..s.len() / 2]).unwrap();
    let e = Run::open(t2.path())
        .unwrap()
        .steps()
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("steps.zst") && e.contains("truncated"), "{e}");
}

#[test]
fn creating_over_an_existing_run_is_refused() {
    let t = tempfile::tempdir().unwrap();
    write_run(t.path(), 1).finish(false).unwrap();
    let e = RunWriter::create(t.path(), header()).err().unwrap();
    assert!(e.to_string().contains("already holds a run"));
}

#[test]
fn the_trace_reads_back_and_is_absent_when_not_recorded() {
    let t = tempfile::tempdir().unwrap();
    let mut w = write_run(t.path(), 1);
    assert!(Run::open(t.path()).unwrap().trace().unwrap().is_none());
    let pa = nets().actor.n_params();
    for s in [10u64, 20, 30] {
        w.trace_actor(s, &vec![s as f64 * 0.5; pa]).unwrap();
    }
    w.trace_state(5, &[0.1, 0.2, 0.3, 0.4], -0.25).unwrap();
    w.trace_state(15, &[1.0, 2.0, 3.0, 4.0], 0.75).unwrap();
    w.finish(false).unwrap();
    let tr = Run::open(t.path()).unwrap().trace().unwrap().unwrap();
    assert_eq!(tr.actor_step, vec![10, 20, 30]);
    assert_eq!(tr.actor.len(), 3 * pa);
    assert_eq!(tr.actor[2 * pa], 15.0);
    assert_eq!(tr.state_step, vec![5, 15]);
    assert_eq!(tr.states[4..], [1.0, 2.0, 3.0, 4.0]);
    assert_eq!(tr.state_td, vec![-0.25, 0.75]);
}

#[test]
fn a_snapshot_file_ahead_of_the_manifest_is_read_to_the_manifest() {
    // a kill between the snapshot file's rename and the manifest's: the file has one row more
    let t = tempfile::tempdir().unwrap();
    write_run(t.path(), 4).finish(false).unwrap();
    let p = t.path().join("run.json");
    let mut j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
    j["snapshots"] = serde_json::json!(3);
    std::fs::write(&p, serde_json::to_vec(&j).unwrap()).unwrap();
    let r = Run::open(t.path()).unwrap();
    assert_eq!((r.critic.rows, r.actor.rows), (3, 3));
    assert_eq!(r.episode, vec![1, 2, 3]);
    assert_eq!(r.critic.data.len(), 3 * r.critic.cols);
    // fewer rows than the manifest claims is damage, not a kill
    j["snapshots"] = serde_json::json!(9);
    std::fs::write(&p, serde_json::to_vec(&j).unwrap()).unwrap();
    let e = Run::open(t.path()).err().unwrap().to_string();
    assert!(
        e.contains("snapshots.safetensors") && e.contains("run.json says 9"),
        "{e}"
    );
}

// ---- the analysis section (rlscape-run/2) ---------------------------------------------------

/// Bad analysis sections: one line naming the field, and nothing written.
#[test]
fn a_bad_analysis_section_is_refused_naming_the_field_and_nothing_is_written() {
    type Edit = fn(&mut run::Header);
    let cases: &[(&str, Edit)] = &[
        ("analysis.networks.critic.layers", |h| {
            h.analysis.networks.critic.mlp.layers[0] = 6
        }),
        ("analysis.networks.actor.output_activation", |h| {
            h.analysis.networks.actor.head = Head::SquashedGaussian {
                log_std_min: -20.0,
                log_std_max: 2.0,
            }
        }),
        ("analysis.networks.critic.head", |h| {
            h.analysis.networks.critic.head = Head::Tanh
        }),
        ("analysis.critic_loss.critics", |h| {
            h.analysis.critic_loss.critics = vec![Role::Critic2]
        }),
        ("analysis.critic_loss.critics", |h| {
            h.analysis.critic_loss.critics = vec![Role::Actor]
        }),
        ("analysis.critic_loss.coefficient", |h| {
            h.analysis.critic_loss.coefficient = 0.0
        }),
        ("analysis.actor_loss.sign", |h| {
            h.analysis.actor_loss = run::ActorLoss::CriticValue {
                critic: Role::Critic,
                sign: 2.0,
                probe: run::Probe::States,
            }
        }),
        ("analysis.actor_loss.kind", |h| {
            h.analysis.actor_loss = run::ActorLoss::Soft {
                critics: vec![Role::Critic],
            }
        }),
        ("analysis.action.high", |h| {
            h.analysis.action.high = vec![1.0, 1.0]
        }),
        ("analysis.action.low", |h| {
            h.analysis.action.low = vec![f64::NAN]
        }),
        ("analysis.action.scale", |h| {
            h.analysis.action.scale = vec![0.0]
        }),
        ("analysis.gamma", |h| h.analysis.gamma = 1.5),
        ("analysis.signal_divisor", |h| {
            h.analysis.signal_divisor = -1.0
        }),
        ("analysis.snapshots", |h| {
            h.analysis.snapshots.remove("actor");
        }),
        ("analysis.snapshots.second", |h| {
            h.analysis.snapshots.insert("second".into(), Role::Critic);
        }),
        ("plant `spacecraft-euler`", |h| {
            h.plant = plants::Plant::preset("spacecraft-euler")
        }),
    ];
    for (field, edit) in cases {
        let t = tempfile::tempdir().unwrap();
        let dir = t.path().join("run");
        let mut h = header();
        edit(&mut h);
        let e = RunWriter::create(&dir, h).err().expect(field).to_string();
        assert!(e.contains(field), "`{field}` not named in: {e}");
        assert!(!e.contains('\n'), "{e}");
        assert!(!dir.exists(), "{field}: {} was written", dir.display());
    }
}

#[test]
fn a_damaged_analysis_section_on_disk_is_reported_naming_the_field() {
    let t = tempfile::tempdir().unwrap();
    write_run(t.path(), 2).finish(false).unwrap();
    let p = t.path().join("run.json");
    let good: serde_json::Value = serde_json::from_slice(&std::fs::read(&p).unwrap()).unwrap();
    let mut bad = good.clone();
    bad["analysis"]["critic_loss"]["critics"] = serde_json::json!(["critic2-target"]);
    std::fs::write(&p, bad.to_string()).unwrap();
    let e = Run::open(t.path()).err().unwrap().to_string();
    assert!(
        e.contains("run.json") && e.contains("analysis.critic_loss.critics"),
        "{e}"
    );
    let mut bad = good.clone();
    bad["format"] = serde_json::json!("rlscape-run/9");
    std::fs::write(&p, bad.to_string()).unwrap();
    let e = Run::open(t.path()).err().unwrap().to_string();
    assert!(
        e.contains("rlscape-run/9") && e.contains("rlscape-run/2"),
        "{e}"
    );
    let mut bad = good;
    bad["analysis"]
        .as_object_mut()
        .unwrap()
        .remove("actor_loss");
    std::fs::write(&p, bad.to_string()).unwrap();
    let e = Run::open(t.path()).err().unwrap().to_string();
    assert!(e.contains("actor_loss"), "{e}");
}

#[test]
fn a_bad_snapshot_row_is_refused_whole_naming_the_tensor() {
    let t = tempfile::tempdir().unwrap();
    let mut w = write_run(t.path(), 2);
    let n = nets();
    let (c, a) = (
        vec![0.5; n.critic.n_params()],
        vec![0.25; n.actor.n_params()],
    );
    let mut nan = a.clone();
    nan[3] = f64::NAN;
    let short = &c[1..];
    type Row<'a> = Vec<(&'a str, &'a [f64])>;
    let cases: Vec<(Row, &str)> = vec![
        (vec![("critic", &c)], "lacks tensor `actor`"),
        (
            vec![("critic", &c), ("actor", &a), ("critic2", &c)],
            "`critic2` is not in analysis.snapshots",
        ),
        (
            vec![("critic", short), ("actor", &a)],
            "`critic` has 21 values",
        ),
        (
            vec![("critic", &c), ("actor", &nan)],
            "`actor` has a non-finite value at index 3",
        ),
        (
            vec![("critic", &c), ("critic", &c)],
            "`critic` is given twice",
        ),
    ];
    for (row, msg) in &cases {
        let e = w.snapshot(100, 3, row).err().unwrap().to_string();
        assert!(
            e.contains(msg) && e.contains("snapshots.safetensors"),
            "{msg}: {e}"
        );
        assert_eq!(w.n_snapshots(), 2, "{msg}: a refused row was appended");
    }
    w.snapshot(9, 3, &[("actor", &a), ("critic", &c)]).unwrap();
    w.finish(false).unwrap();
    let r = Run::open(t.path()).unwrap();
    assert_eq!((r.critic.rows, r.step.clone()), (3, vec![3, 6, 9]));
    assert_eq!((r.critic.row(2), r.actor.row(2)), (&c[..], &a[..]));
}

#[test]
fn a_run_without_a_plant_is_written_and_read_and_says_what_needs_one() {
    let t = tempfile::tempdir().unwrap();
    let mut h = header();
    h.plant = None;
    h.environment = Some("gymnasium:Pendulum-v1".into());
    h.seed = None;
    h.analysis.signal = run::Signal::Reward;
    let n = nets();
    let mut w = RunWriter::create(t.path(), h).unwrap();
    let (c, a) = (
        vec![0.5; n.critic.n_params()],
        vec![0.25; n.actor.n_params()],
    );
    w.snapshot(0, 0, &[("critic", &c), ("actor", &a)]).unwrap();
    let b = ReferenceBatch {
        rollout: None,
        state_dim: 4,
        action_dim: 1,
        states: vec![0.0; 4],
        actions: vec![0.5],
        costs: vec![-1.5],
        next_states: vec![0.1; 4],
        next_actions: vec![0.0],
        dones: vec![0.0],
        td_targets: vec![-1.25],
        step: Some(0),
        ..Default::default()
    };
    w.reference("final", &b).unwrap();
    w.finish(false).unwrap();
    let r = Run::open(t.path()).unwrap();
    assert!(r.manifest.plant.is_none());
    assert_eq!(r.manifest.seed, None);
    // a reward run's batches hold "rewards"
    let d = run::decode(&t.path().join("reference/final.safetensors")).unwrap();
    assert!(d.tensors.contains_key("rewards") && !d.tensors.contains_key("costs"));
    assert_eq!(r.reference("final").unwrap(), b);
    let e = r.manifest.plant_for("J̃_H").err().unwrap();
    assert_eq!(
        e,
        "J̃_H skipped: the run has no plant rlscape can step (gymnasium:Pendulum-v1)"
    );
}

#[test]
fn an_f32_run_stores_its_weights_as_f32_exactly_and_refuses_values_that_are_not() {
    let t = tempfile::tempdir().unwrap();
    let mut h = header();
    h.analysis.dtype = run::Dtype::F32;
    let n = nets();
    let mut w = RunWriter::create(t.path(), h).unwrap();
    let c: Vec<f64> = (0..n.critic.n_params())
        .map(|i| (0.1f32 * i as f32) as f64)
        .collect();
    let a: Vec<f64> = (0..n.actor.n_params())
        .map(|i| (-0.3f32 + i as f32 * 1e-3) as f64)
        .collect();
    w.snapshot(0, 0, &[("critic", &c), ("actor", &a)]).unwrap();
    // 0.1 in f64 is no f32: it would be rounded, so it is refused
    let mut bad = a.clone();
    bad[2] = 0.1;
    let e = w.snapshot(1, 1, &[("critic", &c), ("actor", &bad)]);
    assert!(e
        .err()
        .unwrap()
        .to_string()
        .contains("`actor`: value 0.1 at index 2 is not an f32"));
    w.finish(false).unwrap();
    let bytes = std::fs::read(t.path().join("snapshots.safetensors")).unwrap();
    let st = safetensors::SafeTensors::deserialize(&bytes).unwrap();
    for (name, dtype) in [("critic", "F32"), ("actor", "F32"), ("step", "I64")] {
        assert_eq!(
            format!("{:?}", st.tensor(name).unwrap().dtype()),
            dtype,
            "{name}"
        );
    }
    let r = Run::open(t.path()).unwrap();
    assert_eq!((r.critic.row(0), r.actor.row(0)), (&c[..], &a[..]));
}

/// A write that fails after its temporary file was made (here the rename: the target is a
/// directory with a file in it) leaves neither a half file nor the temporary one.
#[test]
fn a_failed_atomic_write_leaves_no_temporary_file() {
    let t = tempfile::tempdir().unwrap();
    let target = t.path().join("snapshots.safetensors");
    std::fs::create_dir(&target).unwrap();
    std::fs::write(target.join("x"), "busy").unwrap();
    let e = run::write_atomic(&target, b"bytes")
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("snapshots.safetensors"), "{e}");
    let names: Vec<String> = std::fs::read_dir(t.path())
        .unwrap()
        .map(|d| d.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, ["snapshots.safetensors"], "no .tmp left");
}

// ---- appended rows (a run being written, or killed) ------------------------------------------

/// `write_run` plus a trace with peaks, then one snapshot past the last checkpoint.
fn write_traced(dir: &Path, episodes: u64) -> RunWriter {
    let mut w = write_run(dir, episodes);
    let pa = nets().actor.n_params();
    for s in 1..=4u64 {
        w.trace_actor(s * 10, &vec![s as f64 * 0.25; pa]).unwrap();
        w.trace_state(s * 5, &[0.1 * s as f64, 0.2, 0.3, 0.4], -0.25 * s as f64)
            .unwrap();
    }
    w.trace_peak(7, &[1.0, 2.0, 3.0, 4.0], 9.5).unwrap();
    w.checkpoint().unwrap();
    w
}

fn kill(dir: &Path, w: RunWriter) {
    drop(w);
    let p = dir.join("run.json");
    let mut j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
    j["writer"]["pid"] = serde_json::json!(u32::MAX - 1);
    std::fs::write(&p, serde_json::to_vec(&j).unwrap()).unwrap();
}

#[test]
fn a_killed_runs_appended_rows_read_as_the_finished_run_reads_them() {
    let (killed, finished) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let mut w = write_traced(killed.path(), 5);
    // a snapshot past the last checkpoint, and half a row torn by the kill: neither is read
    let n = nets();
    let c = vec![99.0; n.critic.n_params()];
    let a = vec![99.0; n.actor.n_params()];
    w.snapshot(99, 6, &[("critic", &c), ("actor", &a)]).unwrap();
    kill(killed.path(), w);
    use std::io::Write;
    std::fs::OpenOptions::new()
        .append(true)
        .open(killed.path().join("snapshots/critic.f64"))
        .unwrap()
        .write_all(&[7; 12])
        .unwrap();
    write_traced(finished.path(), 5).finish(false).unwrap();

    let (k, f) = (
        Run::open(killed.path()).unwrap(),
        Run::open(finished.path()).unwrap(),
    );
    assert_eq!(k.manifest.status, Status::Interrupted);
    assert!(k.manifest.appending && !f.manifest.appending);
    assert_eq!(k.critic.rows, 5);
    // the rows write_run wrote, by their formula
    assert_eq!(k.critic.row(4)[2], 2.0 + 5.0);
    assert_eq!(k.actor.row(1)[3], -1.5 - 2.0);
    assert_eq!((&k.critic, &k.actor), (&f.critic, &f.actor));
    assert_eq!((&k.step, &k.episode), (&f.step, &f.episode));
    let (kt, ft) = (k.trace().unwrap().unwrap(), f.trace().unwrap().unwrap());
    assert_eq!(kt, ft);
    assert_eq!(kt.actor_step, [10, 20, 30, 40]);
    assert_eq!(kt.state_td, [-0.25, -0.5, -0.75, -1.0]);
    assert_eq!((kt.peak_step, kt.peak_td), (vec![7], vec![9.5]));
}

#[test]
fn a_finished_run_holds_one_file_per_tensor_set_and_no_appended_rows() {
    let t = tempfile::tempdir().unwrap();
    write_traced(t.path(), 3).finish(false).unwrap();
    assert!(t.path().join("snapshots.safetensors").is_file());
    assert!(t.path().join("trace.safetensors").is_file());
    assert!(!t.path().join("snapshots").exists() && !t.path().join("trace").exists());
    let text = std::fs::read_to_string(t.path().join("run.json")).unwrap();
    assert!(
        !text.contains("appending") && !text.contains("trace_rows"),
        "{text}"
    );
    // the joined file is a safetensors file any reader takes: the crate's own parser
    let bytes = std::fs::read(t.path().join("snapshots.safetensors")).unwrap();
    let st = safetensors::SafeTensors::deserialize(&bytes).unwrap();
    assert_eq!(
        st.tensor("critic").unwrap().shape(),
        [3, nets().critic.n_params()]
    );
    assert_eq!(st.tensor("step").unwrap().dtype(), safetensors::Dtype::I64);
}

#[test]
fn an_appended_file_shorter_than_the_manifest_says_is_damage_named() {
    let t = tempfile::tempdir().unwrap();
    kill(t.path(), write_run(t.path(), 3));
    let p = t.path().join("snapshots/actor.f64");
    let len = std::fs::metadata(&p).unwrap().len();
    std::fs::OpenOptions::new()
        .write(true)
        .open(&p)
        .unwrap()
        .set_len(len - 8)
        .unwrap();
    let e = Run::open(t.path()).err().unwrap().to_string();
    assert!(
        e.contains("snapshots/actor.f64")
            && e.contains("2 complete rows")
            && e.contains("run.json says 3"),
        "{e}"
    );
    std::fs::remove_file(&p).unwrap();
    let e = Run::open(t.path()).err().unwrap().to_string();
    assert!(e.contains("snapshots/actor.*: missing"), "{e}");
}

/// Recording is O(N) in bytes (issue 17): every checkpoint writes the rows that are new, the
/// logs' new lines and the manifest — never the snapshots again. Counted by this thread's own
/// write(2) bytes (Linux's per-thread I/O accounting), so other tests cannot disturb it.
#[cfg(target_os = "linux")]
#[test]
fn recording_writes_bytes_linear_in_the_snapshots() {
    let wchar = || -> u64 {
        let io = std::fs::read_to_string("/proc/thread-self/io").unwrap();
        io.lines()
            .find_map(|l| l.strip_prefix("wchar: "))
            .unwrap()
            .parse()
            .unwrap()
    };
    let t = tempfile::tempdir().unwrap();
    let episodes = 4000;
    let before = wchar();
    write_run(t.path(), episodes).finish(false).unwrap();
    let written = wchar() - before;
    let size = |f: &str| std::fs::metadata(t.path().join(f)).unwrap().len();
    let (snaps, logs) = (
        size("snapshots.safetensors"),
        // the log's stream, and its tail's raw rows (7 values), each appended once
        size("steps.zst") + size("episodes.csv") + episodes * 3 * 7 * 8,
    );
    // once appended, once joined; a manifest per checkpoint (a live one names its writer and
    // says it appends: ≤ 128 bytes more than the finished one)
    let bound = 2 * snaps + logs + (episodes + 2) * (size("run.json") + 128);
    assert!(
        written <= bound,
        "{written} bytes written for {snaps} bytes of snapshots; at most {bound} expected"
    );
    // the old whole-file rewrite wrote the snapshots ~N/2 times over (quadratic)
    assert!(written > 2 * snaps, "{written} {snaps}");
}

/// A manifest never names a reference batch that is not on disk: the first `final` is written
/// after the manifest that vouches for its snapshot, so it is named by the next one (a kill in
/// between left a manifest naming a missing `final`, and `landscape` refused the run).
#[test]
fn a_manifest_names_only_reference_batches_on_disk() {
    let t = tempfile::tempdir().unwrap();
    let mut w = write_run(t.path(), 2);
    let b = ReferenceBatch {
        rollout: None,
        state_dim: 4,
        action_dim: 1,
        states: vec![0.1; 4],
        actions: vec![0.5],
        costs: vec![0.0],
        next_states: vec![0.2; 4],
        next_actions: vec![0.5],
        dones: vec![0.0],
        td_targets: vec![0.3],
        episode: Some(2),
        ..Default::default()
    };
    let final_path = t.path().join("reference/final.safetensors");
    assert!(!final_path.exists());
    w.set_final(b);
    w.checkpoint().unwrap();
    let names = |p: &Path| -> Vec<String> {
        let j: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(p.join("run.json")).unwrap()).unwrap();
        j["references"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_str().unwrap().to_string())
            .collect()
    };
    // the manifest on disk was written before the batch: it does not name it
    assert!(final_path.exists());
    assert!(!names(t.path()).contains(&"final".to_string()));
    w.checkpoint().unwrap();
    assert!(names(t.path()).contains(&"final".to_string()));
    w.finish(false).unwrap();
    let r = Run::open(t.path()).unwrap();
    assert_eq!(r.reference("final").unwrap().episode, Some(2));
}
