//! A mutation fuzzer for rlscape's readers (issue 17, part 4), run outside `cargo test`:
//!
//!     cargo run --release -p rlscape --example fuzz_readers -- [CASES]   (default 10⁶ a target)
//!
//! Seeds: a small finished ADHDP run and a landscape of it, and a config. Each case mutates one
//! seed (1–8 bytes overwritten, one inserted, a tail cut, from a ChaCha stream, so a failure
//! replays from its case number) and hands it to a reader: the manifest parser, the run reader
//! (every file of a run, the per-step log `steps.zst` among them), the landscape reader, the
//! config parser with a `--set` override, and the sweep plan parser. The config and plan seeds
//! include a request at each of issue 30's bounds (a network too wide to fit, an episode too
//! long, a dt too coarse, a seed range of 2⁶³), which must be refused, never allocated.
//! It counts panics (caught), and the largest single allocation any case asked for, by a
//! counting allocator; a reader must answer with a value or an error.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;
static LARGEST: AtomicUsize = AtomicUsize::new(0);
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        LARGEST.fetch_max(l.size(), Ordering::Relaxed);
        System.alloc(l)
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        System.dealloc(p, l)
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        LARGEST.fetch_max(n, Ordering::Relaxed);
        System.realloc(p, l, n)
    }
}
#[global_allocator]
static A: Counting = Counting;

const CONFIG: &str = include_str!("../../../configs/ch2-adhdp-spacecraft.toml");
const RUN_FILES: [&str; 6] = [
    "run.json",
    "snapshots.safetensors",
    "reference/final.safetensors",
    "reference/episode-2.safetensors",
    "steps.zst",
    "episodes.csv",
];
/// `--set` seeds: an ordinary one, and one at each bound of the config.
const SETS: [&str; 4] = [
    "adhdp.critic_lr=0.05",
    "adhdp.critic_hidden=[1000000000]",
    "plant.max_steps=100000000000000",
    "plant.dt=1e300",
];
/// Plan seeds: the chapter-2 plan, one with a seed range of 2⁶³, one whose factors make
/// 2²⁰ runs of each seed, one with a landscape grid of 10⁵.
const PLANS: [&str; 4] = [
    include_str!("../../../plans/ch2-spacecraft-regime.toml"),
    "configs = [\"a.toml\"]\nseeds = { start = 0, end = 9223372036854775807 }\n",
    "configs = [\"a.toml\"]\nseeds = [0, 1]\n[[factors]]\nname = \"a\"\nlevels = [\"x.a=1\", \"x.a=2\", \"x.a=3\", \"x.a=4\"]\n[[factors]]\nname = \"b\"\nlevels = [\"x.b=1\", \"x.b=2\", \"x.b=3\", \"x.b=4\"]\n[[factors]]\nname = \"c\"\nlevels = [\"x.c=1\", \"x.c=2\", \"x.c=3\", \"x.c=4\"]\n[[factors]]\nname = \"d\"\nlevels = [\"x.d=1\", \"x.d=2\", \"x.d=3\", \"x.d=4\"]\n[[factors]]\nname = \"e\"\nlevels = [\"x.e=1\", \"x.e=2\", \"x.e=3\", \"x.e=4\"]\n[[factors]]\nname = \"f\"\nlevels = [\"x.f=1\", \"x.f=2\", \"x.f=3\", \"x.f=4\"]\n[[factors]]\nname = \"g\"\nlevels = [\"x.g=1\", \"x.g=2\", \"x.g=3\", \"x.g=4\"]\n[[factors]]\nname = \"h\"\nlevels = [\"x.h=1\", \"x.h=2\", \"x.h=3\", \"x.h=4\"]\n[[factors]]\nname = \"i\"\nlevels = [\"x.i=1\", \"x.i=2\", \"x.i=3\", \"x.i=4\"]\n[[factors]]\nname = \"j\"\nlevels = [\"x.j=1\", \"x.j=2\", \"x.j=3\", \"x.j=4\"]\n",
    "configs = [\"a.toml\"]\nseeds = [0]\n[[landscapes]]\ngrid = 100000\n",
];

/// The sweep plan parser, compiled here from the engine's own source (it needs only this
/// function of the engine besides).
#[allow(dead_code)]
#[path = "../../sweep/src/plan.rs"]
mod plan;

pub fn usage(msg: impl Into<String>) -> anyhow::Error {
    anyhow::anyhow!(msg.into())
}
const LAND_FILES: [&str; 2] = ["landscape.json", "landscape.safetensors"];

fn mutate(seed: &[u8], rng: &mut ChaCha8Rng) -> Vec<u8> {
    let mut b = seed.to_vec();
    for _ in 0..rng.gen_range(1..=8) {
        if !b.is_empty() {
            let at = rng.gen_range(0..b.len());
            b[at] = rng.gen();
        }
    }
    let at = rng.gen_range(0..=b.len());
    b.insert(at, rng.gen());
    if rng.gen_bool(0.2) {
        let keep = rng.gen_range(0..=b.len());
        b.truncate(keep);
    }
    b
}

/// Runs `case` `n` times, each on a fresh stream numbered by the case; returns (panics, seconds).
fn target(name: &str, n: u64, mut case: impl FnMut(&mut ChaCha8Rng)) {
    let t = std::time::Instant::now();
    LARGEST.store(0, Ordering::Relaxed);
    let mut panics = 0u64;
    for k in 0..n {
        let mut rng = ChaCha8Rng::seed_from_u64(k);
        if std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| case(&mut rng))).is_err() {
            panics += 1;
            eprintln!("{name}: case {k} panicked");
        }
    }
    println!(
        "{name}: {n} cases in {:.1} s, {panics} panics, largest single allocation {} KB",
        t.elapsed().as_secs_f64(),
        LARGEST.load(Ordering::Relaxed) / 1024
    );
}

fn main() {
    let n: u64 = std::env::args()
        .nth(1)
        .map(|s| s.parse().expect("CASES: a number"))
        .unwrap_or(1_000_000);
    std::panic::set_hook(Box::new(|_| {}));
    // the seeds
    let tmp = std::env::temp_dir().join(format!("rlscape-fuzz-{}", std::process::id()));
    let (run_dir, land_dir) = (tmp.join("seed/run"), tmp.join("seed/land"));
    let cfg = agents::Config::from_toml(
        CONFIG,
        &[
            "adhdp.episodes=3".into(),
            "record.reference_episodes=[2]".into(),
        ],
    )
    .unwrap();
    let w = run::RunWriter::create(&run_dir, cfg.header()).unwrap();
    agents::train(
        &cfg,
        w,
        &std::sync::atomic::AtomicBool::new(false),
        &mut |_| {},
    )
    .unwrap();
    let r = run::Run::open(&run_dir).unwrap();
    let opts = landscape::Options {
        grid: 9,
        ..Default::default()
    };
    landscape::critic_landscape(&r, &opts, &|| {})
        .unwrap()
        .write(&land_dir)
        .unwrap();
    let read = |d: &std::path::Path, f: &str| std::fs::read(d.join(f)).unwrap();
    let run_seeds: Vec<Vec<u8>> = RUN_FILES.iter().map(|f| read(&run_dir, f)).collect();
    let land_seeds: Vec<Vec<u8>> = LAND_FILES.iter().map(|f| read(&land_dir, f)).collect();
    // working copies, one file replaced per case
    let (work_run, work_land) = (tmp.join("work/run"), tmp.join("work/land"));
    std::fs::create_dir_all(work_run.join("reference")).unwrap();
    std::fs::create_dir_all(&work_land).unwrap();
    let restore = |dir: &std::path::Path, files: &[&str], seeds: &[Vec<u8>]| {
        for (f, b) in files.iter().zip(seeds) {
            std::fs::write(dir.join(f), b).unwrap();
        }
    };
    restore(&work_run, &RUN_FILES, &run_seeds);
    restore(&work_land, &LAND_FILES, &land_seeds);

    let manifest = String::from_utf8(run_seeds[0].clone()).unwrap();
    target("manifest", n, |rng| {
        let text = String::from_utf8_lossy(&mutate(manifest.as_bytes(), rng)).into_owned();
        let _ = run::Manifest::from_json(&text);
    });
    target("run reader", n, |rng| {
        let k = rng.gen_range(0..RUN_FILES.len());
        std::fs::write(work_run.join(RUN_FILES[k]), mutate(&run_seeds[k], rng)).unwrap();
        if let Ok(r) = run::Run::open(&work_run) {
            let _ = r.steps();
            let _ = r.episodes();
            let _ = r.reference("final");
            let _ = r.reference("episode-2");
        }
        std::fs::write(work_run.join(RUN_FILES[k]), &run_seeds[k]).unwrap();
    });
    target("landscape reader", n, |rng| {
        let k = rng.gen_range(0..LAND_FILES.len());
        std::fs::write(work_land.join(LAND_FILES[k]), mutate(&land_seeds[k], rng)).unwrap();
        let _ = landscape::Landscape::read(&work_land);
        std::fs::write(work_land.join(LAND_FILES[k]), &land_seeds[k]).unwrap();
    });
    target("config and --set", n, |rng| {
        let text = String::from_utf8_lossy(&mutate(CONFIG.as_bytes(), rng)).into_owned();
        let seed = SETS[rng.gen_range(0..SETS.len())];
        let set = String::from_utf8_lossy(&mutate(seed.as_bytes(), rng)).into_owned();
        let _ = agents::Config::from_toml(&text, &[]);
        let _ = agents::Config::from_toml(CONFIG, &[set]);
    });
    let plan_path = std::path::Path::new("plans/plan.toml");
    target("sweep plan", n, |rng| {
        let seed = PLANS[rng.gen_range(0..PLANS.len())];
        let text = String::from_utf8_lossy(&mutate(seed.as_bytes(), rng)).into_owned();
        if let Ok(p) = plan::Plan::parse(plan_path, &text) {
            let _ = p.runs();
        }
    });
    let _ = std::fs::remove_dir_all(&tmp);
}
