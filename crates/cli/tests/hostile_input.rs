//! Hostile bytes at every reader (issue 17, part 4, bounded to run inside `cargo test`): the
//! run manifest, a run's safetensors files, a landscape's files and the config parser with
//! `--set` overrides get valid inputs mutated at random (bytes flipped, inserted, cut) and
//! arbitrary ones. Each must answer with a value or an error, never a panic. The same
//! mutations run 10⁶ times a reader in `cargo run --release --example fuzz_readers`.

use proptest::prelude::*;

#[allow(dead_code)] // the Slurm helpers serve other test files
mod common;

const CONFIG: &str = include_str!("../../../configs/ch4-adhdp-basic.toml");

/// The files mutated: a finished run's, a landscape's, and a run still appending its snapshots.
const FILES: [&str; 12] = [
    "run/run.json",
    "run/snapshots.safetensors",
    "run/reference/final.safetensors",
    "run/steps.zst",
    "run/episodes.csv",
    "land/landscape.json",
    "land/landscape.safetensors",
    "live/run.json",
    "live/snapshots/critic.f64",
    "live/snapshots/actor.f64",
    "live/snapshots/step.i64",
    "live/snapshots/episode.i64",
];

/// The seed files, by name, and the directory that keeps them.
type Seeds = (tempfile::TempDir, Vec<(String, Vec<u8>)>);

/// A small finished run and a landscape of it, made once, as the seeds to mutate.
fn seeds() -> &'static Seeds {
    static SEEDS: std::sync::OnceLock<Seeds> = std::sync::OnceLock::new();
    SEEDS.get_or_init(|| {
        let t = tempfile::tempdir().unwrap();
        let run = t.path().join("run");
        let cfg = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../configs/ch2-adhdp-spacecraft.toml"
        );
        let (r, l) = (run.to_str().unwrap(), t.path().join("land"));
        common::ok(&[
            "train",
            cfg,
            "--out",
            r,
            "--set",
            "adhdp.episodes=3",
            "--set",
            "record.reference_episodes=[2]",
            "--no-figures",
        ]);
        common::ok(&["landscape", r, "--out", l.to_str().unwrap(), "--grid", "9"]);
        // the same snapshots as a run still appending them (a killed one's layout)
        let done = run::Run::open(&run).unwrap();
        let m = &done.manifest;
        let h = run::Header {
            algorithm: m.algorithm.clone(),
            plant: m.plant.clone(),
            environment: m.environment.clone(),
            config: m.config.clone(),
            seed: m.seed,
            analysis: m.analysis.clone(),
        };
        let mut w = run::RunWriter::create(&t.path().join("live"), h).unwrap();
        for i in 0..done.critic.rows {
            let row = [("critic", done.critic.row(i)), ("actor", done.actor.row(i))];
            w.snapshot(done.step[i], done.episode[i], &row).unwrap();
        }
        w.checkpoint().unwrap();
        drop(w);
        let files = FILES
            .iter()
            .map(|f| (f.to_string(), std::fs::read(t.path().join(f)).unwrap()))
            .collect();
        (t, files)
    })
}

/// `bytes` with each (position, byte) written over it, an insertion, and a cut.
fn mutate(bytes: &[u8], edits: &[(usize, u8)], insert: (usize, u8), cut: usize) -> Vec<u8> {
    let mut b = bytes.to_vec();
    for &(at, v) in edits {
        if !b.is_empty() {
            let n = b.len();
            b[at % n] = v;
        }
    }
    let at = insert.0 % (b.len() + 1);
    b.insert(at, insert.1);
    b.truncate(b.len() - cut % (b.len().max(1)).min(b.len()));
    b
}

/// A copy of the seed run and landscape with `file` replaced by `bytes`, read back by every
/// reader that touches it.
fn read_all_with(file: &str, bytes: &[u8]) {
    let (_, files) = seeds();
    let d = tempfile::tempdir().unwrap();
    for (f, b) in files {
        let p = d.path().join(f);
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(&p, if f == file { bytes } else { b }).unwrap();
    }
    let run_dir = d.path().join("run");
    for dir in [&run_dir, &d.path().join("live")] {
        if let Ok(r) = run::Run::open(dir) {
            let _ = r.steps();
            let _ = r.episodes();
            let _ = r.reference("final");
            let _ = r.trace();
        }
        let _ = run::read_manifest(dir);
    }
    let _ = run::decode(&run_dir.join("snapshots.safetensors"));
    let _ = landscape::Landscape::read(&d.path().join("land"));
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn mutated_run_and_landscape_files_are_errors_not_panics(
        which in 0usize..FILES.len(),
        edits in proptest::collection::vec((any::<usize>(), any::<u8>()), 0..8),
        insert in (any::<usize>(), any::<u8>()),
        cut in any::<usize>(),
    ) {
        let (_, files) = seeds();
        let (name, bytes) = &files[which];
        read_all_with(name, &mutate(bytes, &edits, insert, cut));
    }

    #[test]
    fn arbitrary_bytes_are_errors_not_panics(which in 0usize..FILES.len(), bytes in proptest::collection::vec(any::<u8>(), 0..512)) {
        let (_, files) = seeds();
        read_all_with(&files[which].0, &bytes);
    }

    #[test]
    fn any_set_override_is_a_config_or_an_error(key in "[a-z_.]{0,24}", value in ".{0,24}") {
        let _ = agents::Config::from_toml(CONFIG, &[format!("{key}={value}")]);
        let _ = agents::Config::from_toml(CONFIG, &[format!("adhdp.{key}={value}")]);
        let _ = agents::Config::from_toml(CONFIG, std::slice::from_ref(&value));
    }

    #[test]
    fn a_mutated_config_is_a_config_or_an_error(
        edits in proptest::collection::vec((any::<usize>(), any::<u8>()), 0..6),
        insert in (any::<usize>(), any::<u8>()),
        cut in any::<usize>(),
    ) {
        let text = String::from_utf8_lossy(&mutate(CONFIG.as_bytes(), &edits, insert, cut)).into_owned();
        let _ = agents::Config::from_toml(&text, &[]);
    }
}
