//! Shared helpers for the nn integration tests: fixture loading and error norms.
#![allow(dead_code)] // each test binary uses a different subset

use nn::{Activation, MlpSpec};
use std::collections::HashMap;

/// All tensors of a PyTorch fixture (f64, little-endian) by name, flattened row-major.
pub fn fixture(name: &str) -> HashMap<String, Vec<f64>> {
    let path = format!(
        "{}/../../tests/fixtures/torch/{name}.safetensors",
        env!("CARGO_MANIFEST_DIR")
    );
    let bytes = std::fs::read(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let st = safetensors::SafeTensors::deserialize(&bytes).expect("parse safetensors");
    st.tensors()
        .into_iter()
        .map(|(k, v)| {
            assert_eq!(v.dtype(), safetensors::Dtype::F64, "{k}");
            let vals = v
                .data()
                .chunks_exact(8)
                .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
                .collect();
            (k, vals)
        })
        .collect()
}

pub fn spec(layers: &[usize], hidden: Activation, output: Activation) -> MlpSpec {
    MlpSpec {
        layers: layers.to_vec(),
        hidden_activation: hidden,
        output_activation: output,
        output_scale: 1.0,
    }
}

/// Asserts `got` matches `want` to `rel` relative to the tensor's largest magnitude, and
/// element by element to `rel`·|want| + `abs_floor`.
pub fn assert_close(what: &str, got: &[f64], want: &[f64], rel: f64, abs_floor: f64) {
    assert_eq!(got.len(), want.len(), "{what}: length");
    let scale = want.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(scale > 0.0, "{what}: reference is all zeros");
    let max_err = got
        .iter()
        .zip(want)
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    assert!(
        max_err <= rel * scale,
        "{what}: max|err| {max_err:e} > {rel:e} · max|ref| {scale:e}"
    );
    for (i, (a, b)) in got.iter().zip(want).enumerate() {
        assert!(
            (a - b).abs() <= rel * b.abs() + abs_floor,
            "{what}[{i}]: {a:e} vs {b:e}"
        );
    }
}
