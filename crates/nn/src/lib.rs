//! Flat-parameter multilayer perceptrons.
//!
//! A network is an [`MlpSpec`] (its shape) plus one flat parameter slice laid out as PyTorch's
//! `nn.Linear` stack: for each layer the weight `[out, in]` row-major, then the bias `[out]`.
//! That flat vector is exactly what a loss landscape perturbs (w_r + αδ + βη, eq. 2.8), and it
//! loads into PyTorch/numpy unchanged. Everything is generic over [`Scalar`] (f32, f64).

use serde::{Deserialize, Serialize};

mod blas;
mod kernels;
mod loss;
mod mlp;
mod optim;
#[cfg(target_arch = "x86_64")]
mod packed;
pub mod profile;
mod scalar;
pub mod squashed;
mod tanh;

pub use blas::{gemm_packed_from_env, gram, matmul, GEMM_VAR};
pub use loss::{clip_grad_norm, clip_grad_norm_lanes, huber, mse};
pub use optim::{Adam, Sgd};
pub(crate) use scalar::cst;
pub use scalar::Scalar;

/// Activation of a layer. `Bipolar` is the bipolar sigmoid (1 − e^{−q})/(1 + e^{−q}) = tanh(q/2)
/// of eq. A.2.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Activation {
    Tanh,
    Relu,
    Identity,
    Bipolar,
}

/// Shape of an MLP. Serialises as the run format's NET object.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MlpSpec {
    /// [in, h1, ..., out]
    pub layers: Vec<usize>,
    pub hidden_activation: Activation,
    pub output_activation: Activation,
    /// y = output_scale · output_activation(z)
    pub output_scale: f64,
}

/// Where one layer's parameters sit in the flat vector.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LayerRange {
    pub n_in: usize,
    pub n_out: usize,
    /// weight [n_out, n_in] row-major
    pub weight: std::ops::Range<usize>,
    pub bias: std::ops::Range<usize>,
}

/// Activations kept by [`MlpSpec::forward`] for the vector–Jacobian products. Reused across calls
/// so the hot path does not allocate.
///
/// Buffer capacities only ever grow, so a repeated batch size, or a smaller one, costs no
/// allocation. One workspace may serve several networks in turn; it holds the state
/// of the last `forward` only.
#[derive(Clone, Debug, Default)]
pub struct Workspace<T> {
    /// `acts[0]` is a copy of the input, `acts[l + 1]` the activated output of layer `l`
    /// (the last one before `output_scale`), each [batch, width] row-major. The derivatives of
    /// all four activations are functions of the activated value, so pre-activations are not kept.
    acts: Vec<Vec<T>>,
    /// y = output_scale · acts[L], what `forward` returns.
    out: Vec<T>,
    /// Back-propagated ∂/∂z of the current layer and of the one below, swapped per layer.
    delta: Vec<T>,
    delta_prev: Vec<T>,
    /// Four input rows interleaved for the forward kernel.
    pack: Vec<T>,
    /// Batch size of the last `forward`, so `vjp` can check its arguments.
    batch: usize,
}

impl<T> Workspace<T> {
    /// The activated output of hidden or output layer `l` (0-based) of the last forward,
    /// [batch, width] row-major: what a layer's neurons emitted, for representation metrics.
    pub fn layer(&self, l: usize) -> &[T] {
        &self.acts[l + 1]
    }

    /// What the last forward returned.
    pub fn output(&self) -> &[T] {
        &self.out
    }
}

impl<T: Scalar> Workspace<T> {
    /// The last forward's rows `rows` (in that order, repeats allowed) copied into `into`, which
    /// then holds a forward of just those rows, for [`MlpSpec::vjp`] to back-propagate through
    /// them alone. A forward's rows are independent, so these are the values a forward of the
    /// rows would have left.
    pub fn select_rows(&self, rows: &[usize], into: &mut Workspace<T>) {
        assert!(
            rows.iter().all(|&r| r < self.batch),
            "select_rows: a row beyond the batch"
        );
        let width = |v: &[T]| v.len() / self.batch.max(1);
        let pick = |src: &[T], dst: &mut Vec<T>| {
            let w = width(src);
            dst.clear();
            for &r in rows {
                dst.extend_from_slice(&src[r * w..(r + 1) * w]);
            }
        };
        into.acts.resize_with(self.acts.len(), Vec::new);
        for (src, dst) in self.acts.iter().zip(&mut into.acts) {
            pick(src, dst);
        }
        pick(&self.out, &mut into.out);
        // the back-propagation buffers, as a forward of the rows sizes them
        let widest = self.acts.iter().map(|a| width(a)).max().unwrap_or(0);
        into.delta.resize(rows.len() * widest, T::zero());
        into.delta_prev.resize(rows.len() * widest, T::zero());
        into.batch = rows.len();
    }
}

/// Hooks for the integration tests of the matrix-product backends; not a stable API.
#[doc(hidden)]
pub mod testing {
    pub use crate::blas::{kernels_available, Kernels};
    use crate::Scalar;

    /// The packed kernels this process's large products run on (None: the `gemm` crate).
    pub fn kernels_in_use() -> Option<Kernels> {
        crate::blas::chosen_kernels()
    }

    /// Runs test `name` of the current test binary again, alone, in a child process with
    /// `RLSCAPE_GEMM=packed` (the kernels are chosen once per process), and panics unless it
    /// passed there. False, with nothing run, when this CPU has no AVX2 with FMA or this
    /// process already is such a child.
    pub fn rerun_on_packed_kernels(name: &str) -> bool {
        if std::env::var_os(crate::GEMM_VAR).is_some() {
            return false;
        }
        if !kernels_available(Kernels::Avx2) {
            eprintln!("{name}: no AVX2 with FMA on this CPU, the packed-kernel rerun skipped");
            return false;
        }
        let exe = std::env::current_exe().expect("the test binary's path");
        let out = std::process::Command::new(exe)
            .args([name, "--exact", "--test-threads", "1"])
            .env(crate::GEMM_VAR, "packed")
            .output()
            .expect("the test binary runs again");
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success() && stdout.contains("1 passed"),
            "{name} with {}=packed:\n{stdout}\n{}",
            crate::GEMM_VAR,
            String::from_utf8_lossy(&out.stderr)
        );
        true
    }

    /// In a child of [`rerun_on_packed_kernels`]: the packed kernels are the ones running.
    pub fn assert_packed_kernels_when_asked() {
        if std::env::var(crate::GEMM_VAR).as_deref() == Ok("packed") {
            assert!(
                kernels_in_use().is_some(),
                "RLSCAPE_GEMM=packed, yet the gemm crate runs"
            );
        }
    }

    /// dst[m×n] (= dst if `acc`) + lhs[m×k]·rhs[k×n] on our packed kernels `k`, split over
    /// `parts` rayon tasks of the current pool; each matrix is (slice, (row, column) stride).
    /// Returns false (dst untouched) when the CPU cannot run them.
    #[allow(clippy::too_many_arguments)]
    pub fn packed_product<T: Scalar>(
        k: Kernels,
        shape: (usize, usize, usize),
        dst: &mut [T],
        dst_s: (usize, usize),
        acc: bool,
        lhs: &[T],
        lhs_s: (usize, usize),
        rhs: &[T],
        rhs_s: (usize, usize),
        parts: usize,
    ) -> bool {
        crate::blas::packed_product(
            k, shape, dst, dst_s, acc, None, lhs, lhs_s, rhs, rhs_s, parts,
        )
    }
}
