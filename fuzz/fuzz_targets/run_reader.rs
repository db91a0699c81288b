//! The run reader: one file of the seed run replaced by the input (after its first byte, which
//! picks the file), then the run read with every reader `examples/fuzz_readers.rs` uses — the
//! manifest parser (`Manifest::from_json` on the input itself when it replaced `run.json`, and
//! `read_manifest` inside `Run::open`), `Run::open`, both reference batches, steps and episodes
//! — and the trace. Each must answer Ok or Err; a panic is a crash.
#![no_main]

use libfuzzer_sys::fuzz_target;
use rlscape_fuzz::{file_entries, seeds, with_replaced, write_corpus, RUN_FILES};

fuzz_target!(|data: &[u8]| {
    let s = seeds();
    write_corpus(|| file_entries(&RUN_FILES, &s.run));
    with_replaced(&s.run_dir, &RUN_FILES, &s.run, data, |k, bytes| {
        if k == 0 {
            let _ = run::Manifest::from_json(&String::from_utf8_lossy(bytes));
        }
        if let Ok(r) = run::Run::open(&s.run_dir) {
            let _ = r.steps();
            let _ = r.episodes();
            let _ = r.reference("final");
            let _ = r.reference("episode-2");
            let _ = r.trace();
        }
    });
});
