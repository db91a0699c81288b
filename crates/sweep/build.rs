//! The chapters' built-in plans with the configs they name, embedded in the binary so that
//! `reproduce` runs from anywhere: the configs are read off each plan's own `configs` list, so
//! a chapter's configs are listed once, in its plan.

use std::fmt::Write as _;
use std::path::Path;

/// (the constant's stem, the plan's file in plans/)
const PLANS: [(&str, &str); 4] = [
    ("CHAPTER2", "chapter2.toml"),
    ("CHAPTER3", "chapter3.toml"),
    ("CHAPTER3_QUICK", "chapter3-quick.toml"),
    ("CHAPTER4", "chapter4.toml"),
];

fn main() {
    let plans = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../plans");
    let plans = plans.canonicalize().expect("plans/ beside the crates");
    let mut out = String::new();
    for (stem, file) in PLANS {
        let path = plans.join(file);
        println!("cargo:rerun-if-changed={}", path.display());
        let text = std::fs::read_to_string(&path).expect("a chapter's plan");
        let table: toml::Table = text.parse().expect("a chapter's plan is TOML");
        let configs = table["configs"]
            .as_array()
            .expect("a plan lists its configs");
        writeln!(
            out,
            "pub(crate) const {stem}_PLAN: &str = include_str!({:?});",
            path.display().to_string()
        )
        .unwrap();
        writeln!(out, "pub(crate) const {stem}_CONFIGS: &[(&str, &str)] = &[").unwrap();
        for c in configs {
            let rel = match c {
                toml::Value::String(s) => s.as_str(),
                t => t["path"].as_str().expect("a config entry's path"),
            };
            let cfg = plans.join(rel).canonicalize().expect("a chapter's config");
            println!("cargo:rerun-if-changed={}", cfg.display());
            let name = cfg.file_name().unwrap().to_string_lossy().into_owned();
            writeln!(
                out,
                "    ({name:?}, include_str!({:?})),",
                cfg.display().to_string()
            )
            .unwrap();
        }
        writeln!(out, "];").unwrap();
    }
    let dest = Path::new(&std::env::var("OUT_DIR").unwrap()).join("builtin.rs");
    std::fs::write(dest, out).unwrap();
}
