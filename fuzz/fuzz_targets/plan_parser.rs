//! The sweep plan parser (`rlscape sweep PLAN`), compiled from the engine's own source: the input
//! is plan TOML text, decoded as UTF-8 lossily; a plan that parses also lists its runs. Each must
//! answer Ok or Err, and a plan past the 100 000-run bound (a seed range of 2⁶³, factors whose
//! levels multiply past it) or with a grid past memory is refused before its runs are listed.
#![no_main]

use libfuzzer_sys::fuzz_target;
use rlscape_fuzz::write_corpus;

#[allow(dead_code)]
#[path = "../../crates/sweep/src/plan.rs"]
mod plan;

/// The one function of the engine the parser uses.
pub fn usage(msg: impl Into<String>) -> anyhow::Error {
    anyhow::anyhow!(msg.into())
}

fuzz_target!(|data: &[u8]| {
    write_corpus(|| {
        let mut factors = String::new();
        for f in "abcdefghij".chars() {
            factors.push_str(&format!(
                "[[factors]]\nname = \"{f}\"\nlevels = [\"x.{f}=1\", \"x.{f}=2\", \"x.{f}=3\", \"x.{f}=4\"]\n"
            ));
        }
        [
            ("chapter2", include_str!("../../plans/chapter2.toml").to_string()),
            ("regime", include_str!("../../plans/ch2-spacecraft-regime.toml").to_string()),
            ("range", "configs = [\"a.toml\"]\nseeds = { start = 0, end = 9223372036854775807 }\n".into()),
            ("factors", format!("configs = [\"a.toml\"]\nseeds = [0, 1]\n{factors}")),
            ("grid", "configs = [\"a.toml\"]\nseeds = [0]\n[[landscapes]]\ngrid = 100000\n".into()),
        ]
        .into_iter()
        .map(|(n, t)| (n.to_string(), t.into_bytes()))
        .collect()
    });
    let text = String::from_utf8_lossy(data);
    if let Ok(p) = plan::Plan::parse(std::path::Path::new("plans/plan.toml"), &text) {
        let _ = p.runs();
    }
});
