//! The run reader on a run still appending its snapshots (a killed run's layout: raw
//! `snapshots/NAME.f64|i64` files vouched for by run.json's counts): one file replaced by the
//! input (after its first byte, which picks the file), then the run read. Ok or Err, never a
//! panic.
#![no_main]

use libfuzzer_sys::fuzz_target;
use rlscape_fuzz::{file_entries, seeds, with_replaced, write_corpus, LIVE_FILES};

fuzz_target!(|data: &[u8]| {
    let s = seeds();
    write_corpus(|| file_entries(&LIVE_FILES, &s.live));
    with_replaced(&s.live_dir, &LIVE_FILES, &s.live, data, |k, bytes| {
        if k == 0 {
            let _ = run::Manifest::from_json(&String::from_utf8_lossy(bytes));
        }
        if let Ok(r) = run::Run::open(&s.live_dir) {
            let _ = r.steps();
            let _ = r.episodes();
            let _ = r.trace();
        }
    });
});
