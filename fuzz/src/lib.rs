//! Seed material shared by the cargo-fuzz targets (see `fuzz/README.md`).
//!
//! The seeds are made the way `crates/cli/examples/fuzz_readers.rs` makes its own: at first use
//! (a [`OnceLock`]), rlscape's own library trains a 3-episode ADHDP run of
//! `configs/ch2-adhdp-spacecraft.toml` (`adhdp.episodes=3`, `record.reference_episodes=[2]`, and
//! here also `record.trace_every=100`, `record.state_every=20`, so the run has a
//! `trace.safetensors`) into a per-process temporary directory, and builds a 9 × 9 critic
//! landscape of it. Nothing is read from the repository at run time; the seed takes a few
//! seconds once a process.
//!
//! Each case replaces one file of a working copy of the seed (the first input byte picks which,
//! modulo the number of files) and restores it after. With `RLSCAPE_FUZZ_CORPUS=DIR` set, the
//! first case also writes the seed inputs (`seed-K-NAME`: byte K, then the file) into DIR; that
//! is how `fuzz/corpus/*/seed-*` were made.

use std::alloc::{GlobalAlloc, Layout, System};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// The largest single allocation a case may ask for, in MB. libFuzzer's own
/// `-malloc_limit_mb=64` needs a sanitizer's malloc hooks; the targets run without one
/// (`-s none`, for speed), so this allocator enforces the same bound itself: a larger request
/// prints `rlscape-fuzz: malloc limit` and aborts, which libFuzzer reports as a crash and saves
/// the input under `artifacts/`. With ASan (`-s address`) both bounds hold.
pub const MALLOC_LIMIT_MB: usize = 64;

struct Bounded;

fn over(size: usize) {
    if size > MALLOC_LIMIT_MB << 20 {
        use std::io::Write;
        // no allocation here: a fixed message, written straight to stderr
        let _ = std::io::stderr()
            .write_all(b"rlscape-fuzz: malloc limit: one allocation over MALLOC_LIMIT_MB (64 MB)\n");
        std::process::abort();
    }
}

unsafe impl GlobalAlloc for Bounded {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        over(l.size());
        System.alloc(l)
    }
    unsafe fn alloc_zeroed(&self, l: Layout) -> *mut u8 {
        over(l.size());
        System.alloc_zeroed(l)
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        System.dealloc(p, l)
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        over(n);
        System.realloc(p, l, n)
    }
}

#[global_allocator]
static ALLOC: Bounded = Bounded;

/// The config the seed run is trained from, and the one `config_set` overrides.
pub const CONFIG: &str = include_str!("../../configs/ch2-adhdp-spacecraft.toml");

/// The files of the seed run a case may replace, picked by the first input byte.
pub const RUN_FILES: [&str; 7] = [
    "run.json",
    "snapshots.safetensors",
    "reference/final.safetensors",
    "reference/episode-2.safetensors",
    "steps.zst",
    "episodes.csv",
    "trace.safetensors",
];
/// The files of the live seed run (the same snapshots, still appending: a killed run's layout)
/// a case of `live_run_reader` may replace.
pub const LIVE_FILES: [&str; 6] = [
    "run.json",
    "snapshots/critic.f64",
    "snapshots/actor.f64",
    "snapshots/step.i64",
    "snapshots/episode.i64",
    "episodes.csv",
];
/// The files of the seed landscape.
pub const LAND_FILES: [&str; 2] = ["landscape.json", "landscape.safetensors"];

/// A working copy of the seed run and landscape, and the seed files' bytes.
pub struct Seeds {
    pub run_dir: PathBuf,
    pub land_dir: PathBuf,
    pub live_dir: PathBuf,
    pub run: Vec<Vec<u8>>,
    pub land: Vec<Vec<u8>>,
    pub live: Vec<Vec<u8>>,
}

const PREFIX: &str = "rlscape-cargo-fuzz-";

/// Removes the temporary directories of fuzz processes that have ended (libFuzzer leaves by
/// `exit`, so a process cannot clean up after itself).
fn remove_stale(tmp: &Path) {
    let Ok(entries) = std::fs::read_dir(tmp) else {
        return;
    };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if let Some(pid) = name.strip_prefix(PREFIX) {
            if pid.parse::<u32>().is_ok() && !Path::new("/proc").join(pid).exists() {
                let _ = std::fs::remove_dir_all(e.path());
            }
        }
    }
}

fn make() -> Seeds {
    // one thread: the readers decode with rayon; a fuzz process keeps to one core
    let _ = rayon::ThreadPoolBuilder::new().num_threads(1).build_global();
    let tmp = std::env::temp_dir();
    remove_stale(&tmp);
    let base = tmp.join(format!("{PREFIX}{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&base);
    let (seed_run, seed_land) = (base.join("seed/run"), base.join("seed/land"));
    let cfg = agents::Config::from_toml(
        CONFIG,
        &[
            "adhdp.episodes=3".into(),
            "record.reference_episodes=[2]".into(),
            "record.trace_every=100".into(),
            "record.state_every=20".into(),
        ],
    )
    .expect("seed config");
    let w = run::RunWriter::create(&seed_run, cfg.header()).expect("seed run writer");
    agents::train(
        &cfg,
        w,
        &std::sync::atomic::AtomicBool::new(false),
        &mut |_| {},
    )
    .expect("seed run trains");
    let r = run::Run::open(&seed_run).expect("seed run opens");
    let opts = landscape::Options {
        grid: 9,
        ..Default::default()
    };
    landscape::critic_landscape(&r, &opts, &|| {})
        .expect("seed landscape")
        .write(&seed_land)
        .expect("seed landscape written");
    // the same snapshots as a run still appending them: a writer checkpointed, then dropped
    let seed_live = base.join("seed/live");
    let m = &r.manifest;
    let h = run::Header {
        algorithm: m.algorithm.clone(),
        plant: m.plant.clone(),
        environment: m.environment.clone(),
        config: m.config.clone(),
        seed: m.seed,
        analysis: m.analysis.clone(),
    };
    let mut w = run::RunWriter::create(&seed_live, h).expect("live seed writer");
    for (k, e) in r.episodes().expect("seed episodes").iter().enumerate() {
        w.log_episode(e.episode, e.steps, e.ret, e.failed, e.critic_lr).unwrap();
        let row = [("critic", r.critic.row(k)), ("actor", r.actor.row(k))];
        w.snapshot(r.step[k], r.episode[k], &row).unwrap();
    }
    w.checkpoint().unwrap();
    drop(w);
    let read = |d: &Path, f: &str| {
        std::fs::read(d.join(f)).unwrap_or_else(|e| panic!("seed file {f}: {e}"))
    };
    let run: Vec<Vec<u8>> = RUN_FILES.iter().map(|f| read(&seed_run, f)).collect();
    let land: Vec<Vec<u8>> = LAND_FILES.iter().map(|f| read(&seed_land, f)).collect();
    let live: Vec<Vec<u8>> = LIVE_FILES.iter().map(|f| read(&seed_live, f)).collect();
    let (run_dir, land_dir) = (base.join("work/run"), base.join("work/land"));
    let live_dir = base.join("work/live");
    std::fs::create_dir_all(live_dir.join("snapshots")).unwrap();
    for (f, b) in LIVE_FILES.iter().zip(&live) {
        std::fs::write(live_dir.join(f), b).unwrap();
    }
    // the live run's step log holds its two lines only, and an empty tail
    for f in ["steps.zst", "steps.tail"] {
        std::fs::copy(seed_live.join(f), live_dir.join(f)).unwrap();
    }
    std::fs::create_dir_all(run_dir.join("reference")).unwrap();
    std::fs::create_dir_all(&land_dir).unwrap();
    for (f, b) in RUN_FILES.iter().zip(&run) {
        std::fs::write(run_dir.join(f), b).unwrap();
    }
    for (f, b) in LAND_FILES.iter().zip(&land) {
        std::fs::write(land_dir.join(f), b).unwrap();
    }
    Seeds {
        run_dir,
        land_dir,
        live_dir,
        run,
        land,
        live,
    }
}

/// The seeds, made at first use.
pub fn seeds() -> &'static Seeds {
    static SEEDS: OnceLock<Seeds> = OnceLock::new();
    SEEDS.get_or_init(make)
}

/// With `RLSCAPE_FUZZ_CORPUS=DIR`, writes each `(name, input)` as `DIR/seed-NAME`, once a process.
pub fn write_corpus(entries: impl FnOnce() -> Vec<(String, Vec<u8>)>) {
    static DONE: OnceLock<()> = OnceLock::new();
    DONE.get_or_init(|| {
        if let Some(dir) = std::env::var_os("RLSCAPE_FUZZ_CORPUS") {
            let dir = PathBuf::from(dir);
            std::fs::create_dir_all(&dir).unwrap();
            for (name, input) in entries() {
                std::fs::write(dir.join(format!("seed-{name}")), input).unwrap();
            }
        }
    });
}

/// The corpus entries of one file set: byte K, then file K, named `K-FILE` (`/` as `_`).
pub fn file_entries(files: &[&str], seeds: &[Vec<u8>]) -> Vec<(String, Vec<u8>)> {
    files
        .iter()
        .zip(seeds)
        .enumerate()
        .map(|(k, (f, b))| {
            let mut input = vec![k as u8];
            input.extend_from_slice(b);
            (format!("{k}-{}", f.replace('/', "_")), input)
        })
        .collect()
}

/// Replaces the file `data[0] % files.len()` of `dir` with `data[1..]`, runs `read`, and puts the
/// seed file back.
pub fn with_replaced(
    dir: &Path,
    files: &[&str],
    seeds: &[Vec<u8>],
    data: &[u8],
    read: impl FnOnce(usize, &[u8]),
) {
    let Some((&first, rest)) = data.split_first() else {
        return;
    };
    let k = first as usize % files.len();
    let path = dir.join(files[k]);
    std::fs::write(&path, rest).unwrap();
    read(k, rest);
    std::fs::write(&path, &seeds[k]).unwrap();
}
