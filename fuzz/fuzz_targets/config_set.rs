//! The config parser with a `--set` override, as `examples/fuzz_readers.rs` calls it: the input
//! up to its first 0 byte is config TOML text (parsed with no override), the rest one
//! `--set key=value` (applied to `configs/ch2-adhdp-spacecraft.toml`); an input without a 0 byte
//! is config text only. Both are decoded as UTF-8, lossily. Each must answer Ok or Err.
#![no_main]

use libfuzzer_sys::fuzz_target;
use rlscape_fuzz::{write_corpus, CONFIG};

fuzz_target!(|data: &[u8]| {
    write_corpus(|| {
        let sets = [
            ("spacecraft", CONFIG, "adhdp.critic_lr=0.05"),
            ("cartpole", include_str!("../../configs/ch2-adhdp-cartpole.toml"), "seed=3"),
            ("sac", include_str!("../../configs/ch3-sac-spacecraft.toml"), "record.reference_episodes=[2]"),
            ("ch4", include_str!("../../configs/ch4-adhdp-stabilizers.toml"), "plant.preset=\"cartpole\""),
            // issue 30's bounds: a network too wide to fit, an episode too long, a dt too coarse
            ("wide", CONFIG, "adhdp.critic_hidden=[1000000000]"),
            ("long", CONFIG, "plant.max_steps=100000000000000"),
            ("coarse", CONFIG, "plant.dt=1e300"),
        ];
        sets.iter()
            .map(|(name, text, set)| {
                let mut input = text.as_bytes().to_vec();
                input.push(0);
                input.extend_from_slice(set.as_bytes());
                (name.to_string(), input)
            })
            .collect()
    });
    let (text, set) = match data.iter().position(|&b| b == 0) {
        Some(at) => (&data[..at], Some(&data[at + 1..])),
        None => (data, None),
    };
    let _ = agents::Config::from_toml(&String::from_utf8_lossy(text), &[]);
    if let Some(set) = set {
        let _ = agents::Config::from_toml(CONFIG, &[String::from_utf8_lossy(set).into_owned()]);
    }
});
