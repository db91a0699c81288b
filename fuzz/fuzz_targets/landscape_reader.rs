//! The landscape reader: `landscape.json` or `landscape.safetensors` of the seed landscape
//! replaced by the input (after its first byte, which picks the file), then
//! `landscape::Landscape::read`. It must answer Ok or Err; a panic is a crash.
#![no_main]

use libfuzzer_sys::fuzz_target;
use rlscape_fuzz::{file_entries, seeds, with_replaced, write_corpus, LAND_FILES};

fuzz_target!(|data: &[u8]| {
    let s = seeds();
    write_corpus(|| file_entries(&LAND_FILES, &s.land));
    with_replaced(&s.land_dir, &LAND_FILES, &s.land, data, |_, _| {
        let _ = landscape::Landscape::read(&s.land_dir);
    });
});
