//! Large batched layers as packed matrix products: our AVX-512 kernels ([`crate::packed`])
//! when the CPU has avx512f, else the `gemm` crate (the matrix kernels faer is built on:
//! packed, cache-blocked, AVX2 on stable Rust, optionally multithreaded), or our kernels
//! compiled for AVX2 when [`GEMM_VAR`] says `packed`.
//!
//! The register-tiled kernels in `kernels` win for the batch-1 RL hot loop and tiny networks;
//! a batch of hundreds through 256-wide layers (SAC, loss-landscape grids) is a true matrix
//! product, where a packed GEMM is several times faster. Which path a layer takes depends on
//! its shape only ([`use_gemm`]), so a given shape always rounds the same way.
//!
//! Threads: both backends split the output into tiles and keep every element's sum over the
//! depth in one fixed order, so the thread count does not change a bit. Called from inside a rayon
//! worker (a landscape grid already running one point per thread) it stays single-threaded.

use crate::Scalar;
use gemm::Parallelism;
use std::any::TypeId;

/// Multiply–adds below which the blocked kernels are used instead: packing costs more than
/// it saves for the chapter-2 and chapter-4 networks at any batch.
const MIN_WORK: usize = 1 << 18;
/// Multiply–adds from which a product is worth splitting across threads. Measured here: a
/// SAC step (256³-sized products) took 13.2 ms with products split over 2 threads and 7.5 ms
/// single-threaded (each split pays rayon's wake-ups and repeats the packing), so only
/// products far above SAC's are split; SAC uses its two cores one twin critic each instead.
const PAR_WORK: usize = 1 << 28;

pub(crate) fn use_gemm(batch: usize, n_in: usize, n_out: usize) -> bool {
    batch >= 16 && batch * n_in * n_out >= MIN_WORK
}

/// How many rayon tasks a product of `work` multiply–adds is split into.
fn parts(work: usize) -> usize {
    if work >= PAR_WORK && rayon::current_thread_index().is_none() {
        rayon::current_num_threads()
    } else {
        1
    }
}

/// dst[m×n] (= dst if `acc`) + lhs[m×k]·rhs[k×n], each given as (slice, row stride, column
/// stride) in elements.
#[allow(clippy::too_many_arguments)]
fn product<T: Scalar>(
    shape: (usize, usize, usize),
    dst: &mut [T],
    dst_s: (usize, usize),
    acc: bool,
    lhs: &[T],
    lhs_s: (usize, usize),
    rhs: &[T],
    rhs_s: (usize, usize),
) {
    let (m, n, k) = shape;
    let parts = parts(m * n * k);
    let packed = chosen_kernels().is_some_and(|k| {
        packed_product(
            k, shape, dst, dst_s, acc, None, lhs, lhs_s, rhs, rhs_s, parts,
        )
    });
    if !packed {
        gemm_product(shape, dst, dst_s, acc, lhs, lhs_s, rhs, rhs_s, parts > 1);
    }
}

/// C (+)= A·B on the packed matrix kernels for row-major matrices, each operand read as it
/// is stored or transposed: A is `a_dims` = (rows, cols) as stored, used as Aᵀ when `t_a`;
/// likewise B. C is [op(A) rows × op(B) cols], overwritten, or added to when `acc`. The same
/// bits for any thread count, as every product here.
#[allow(clippy::too_many_arguments)]
pub fn matmul<T: Scalar>(
    c: &mut [T],
    acc: bool,
    a: &[T],
    a_dims: (usize, usize),
    t_a: bool,
    b: &[T],
    b_dims: (usize, usize),
    t_b: bool,
) {
    let op = |(r, c): (usize, usize), t: bool| {
        if t {
            ((c, r), (1, c))
        } else {
            ((r, c), (c, 1))
        }
    };
    let ((m, k), a_s) = op(a_dims, t_a);
    let ((k2, n), b_s) = op(b_dims, t_b);
    assert_eq!(k, k2, "matmul: inner dimensions differ");
    assert!(c.len() >= m * n, "matmul: c too short");
    if m == 0 || n == 0 {
        return;
    }
    if k == 0 {
        if !acc {
            c[..m * n].iter_mut().for_each(|x| *x = T::zero());
        }
        return;
    }
    product((m, n, k), c, (n, 1), acc, a, a_s, b, b_s);
}

/// The Gram matrix G = X·Xᵀ [rows × rows] of the row-major `x` [rows × cols], on the packed
/// matrix kernels (threaded when large, bit-identical for any thread count). Each G[i][j] is
/// one fixed-order sum over the columns, so G is exactly symmetric.
pub fn gram<T: Scalar>(x: &[T], rows: usize, cols: usize) -> Vec<T> {
    assert_eq!(x.len(), rows * cols, "gram: x is rows × cols");
    let mut g = vec![T::zero(); rows * rows];
    product(
        (rows, rows, cols),
        &mut g,
        (rows, 1),
        false,
        x,
        (cols, 1),
        x,
        (1, cols),
    );
    g
}

/// The environment variable that chooses the large products' kernels where the CPU lacks
/// AVX-512: unset (or `auto`) keeps the `gemm` crate, `packed` runs our packed kernels on
/// AVX2 + FMA. With AVX-512 our kernels always run.
pub const GEMM_VAR: &str = "RLSCAPE_GEMM";

/// What [`GEMM_VAR`] asks for: `Ok(true)` for our packed kernels on AVX2, `Ok(false)` for
/// the default, `Err` (one line, naming the variable and what to change) for a value it does
/// not know or `packed` on a CPU without AVX2 and FMA. Front ends check it before any work;
/// the products themselves read it once and treat a bad value as the default.
pub fn gemm_packed_from_env() -> Result<bool, String> {
    match std::env::var(GEMM_VAR).as_deref() {
        Err(_) | Ok("") | Ok("auto") => Ok(false),
        Ok("packed") => {
            if kernels_available(Kernels::Avx2) {
                Ok(true)
            } else {
                Err(format!(
                    "{GEMM_VAR}=packed: this CPU has no AVX2 with FMA; unset {GEMM_VAR}"
                ))
            }
        }
        Ok(v) => Err(format!(
            "{GEMM_VAR}={v}: use `packed` (our kernels on AVX2, the AVX-512 machines' bits) or `auto` (the default)"
        )),
    }
}

/// One compilation of our packed kernels.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kernels {
    Avx512,
    Avx2,
}

/// Whether `k` runs on this CPU.
pub fn kernels_available(k: Kernels) -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        match k {
            Kernels::Avx512 => crate::packed::z::available(),
            Kernels::Avx2 => crate::packed::y::available(),
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        let _ = k;
        false
    }
}

/// The packed kernels large products use here: AVX-512 where the CPU has it, AVX2 where it
/// has that and [`GEMM_VAR`] asks for them, else none (the `gemm` crate). Decided once.
pub(crate) fn chosen_kernels() -> Option<Kernels> {
    static CHOICE: std::sync::OnceLock<Option<Kernels>> = std::sync::OnceLock::new();
    *CHOICE.get_or_init(|| {
        if kernels_available(Kernels::Avx512) {
            Some(Kernels::Avx512)
        } else if gemm_packed_from_env() == Ok(true) {
            Some(Kernels::Avx2)
        } else {
            None
        }
    })
}

/// [`product`] on our packed kernels `k`, split over `parts` rayon tasks, with each chain of
/// column j started from `row[j]` when given (dst unread); false (nothing done) when the CPU
/// cannot run them.
#[allow(clippy::too_many_arguments)]
pub(crate) fn packed_product<T: Scalar>(
    k: Kernels,
    shape: (usize, usize, usize),
    dst: &mut [T],
    dst_s: (usize, usize),
    acc: bool,
    row: Option<&[T]>,
    lhs: &[T],
    lhs_s: (usize, usize),
    rhs: &[T],
    rhs_s: (usize, usize),
    parts: usize,
) -> bool {
    #[cfg(target_arch = "x86_64")]
    if kernels_available(k) {
        use crate::packed::{y, z};
        // Scalar is only f32 and f64; the TypeId test picks the monomorphic kernel.
        if TypeId::of::<T>() == TypeId::of::<f32>() {
            // SAFETY: T is f32, so the slices are reinterpreted as their own type.
            let (dst, row, lhs, rhs) = unsafe {
                (
                    &mut *(dst as *mut [T] as *mut [f32]),
                    row.map(|r| &*(r as *const [T] as *const [f32])),
                    &*(lhs as *const [T] as *const [f32]),
                    &*(rhs as *const [T] as *const [f32]),
                )
            };
            let f = match k {
                Kernels::Avx512 => z::gemm_f32,
                Kernels::Avx2 => y::gemm_f32,
            };
            f(shape, dst, dst_s, acc, row, lhs, lhs_s, rhs, rhs_s, parts);
            return true;
        }
        if TypeId::of::<T>() == TypeId::of::<f64>() {
            // SAFETY: as above, T is f64.
            let (dst, row, lhs, rhs) = unsafe {
                (
                    &mut *(dst as *mut [T] as *mut [f64]),
                    row.map(|r| &*(r as *const [T] as *const [f64])),
                    &*(lhs as *const [T] as *const [f64]),
                    &*(rhs as *const [T] as *const [f64]),
                )
            };
            let f = match k {
                Kernels::Avx512 => z::gemm_f64,
                Kernels::Avx2 => y::gemm_f64,
            };
            f(shape, dst, dst_s, acc, row, lhs, lhs_s, rhs, rhs_s, parts);
            return true;
        }
    }
    let _ = (
        k, shape, dst, dst_s, acc, row, lhs, lhs_s, rhs, rhs_s, parts,
    );
    false
}

/// [`product`] on the `gemm` crate.
#[allow(clippy::too_many_arguments)]
fn gemm_product<T: Scalar>(
    (m, n, k): (usize, usize, usize),
    dst: &mut [T],
    (dst_rs, dst_cs): (usize, usize),
    acc: bool,
    lhs: &[T],
    (lhs_rs, lhs_cs): (usize, usize),
    rhs: &[T],
    (rhs_rs, rhs_cs): (usize, usize),
    parallel: bool,
) {
    let last = |rows: usize, cols: usize, rs: usize, cs: usize| {
        (rows.max(1) - 1) * rs + (cols.max(1) - 1) * cs + 1
    };
    assert!(
        dst.len() >= last(m, n, dst_rs, dst_cs),
        "gemm: dst too short"
    );
    assert!(
        lhs.len() >= last(m, k, lhs_rs, lhs_cs),
        "gemm: lhs too short"
    );
    assert!(
        rhs.len() >= last(k, n, rhs_rs, rhs_cs),
        "gemm: rhs too short"
    );
    // SAFETY: the three asserts keep every strided access inside its slice; dst does not
    // alias the inputs (it is a distinct &mut).
    unsafe {
        gemm::gemm::<T>(
            m,
            n,
            k,
            dst.as_mut_ptr(),
            dst_cs as isize,
            dst_rs as isize,
            acc,
            lhs.as_ptr(),
            lhs_cs as isize,
            lhs_rs as isize,
            rhs.as_ptr(),
            rhs_cs as isize,
            rhs_rs as isize,
            T::one(),
            T::one(),
            false,
            false,
            false,
            if parallel {
                Parallelism::Rayon(0)
            } else {
                Parallelism::None
            },
        )
    }
}

/// z[s, o] = b[o] + Σ_i x[s, i] w[o, i], or (returning false) only the sum, for the caller
/// to add b where it reads z next ([`bias_after`]).
pub(crate) fn linear_forward<T: Scalar>(
    w: &[T],
    b: &[T],
    x: &[T],
    n_in: usize,
    batch: usize,
    z: &mut [T],
) -> bool {
    let n_out = b.len();
    let _t = crate::profile::span("forward product", [batch, n_out, n_in]);
    // rhs = wᵀ: element (i, o) at w[o · n_in + i]
    let (shape, z_s, x_s, w_s) = ((batch, n_out, n_in), (n_out, 1), (n_in, 1), (1, n_in));
    // Our packed kernels start each chain from b itself, as from a z filled with it.
    if let Some(k) = chosen_kernels() {
        let parts = parts(batch * n_out * n_in);
        if packed_product(k, shape, z, z_s, false, Some(b), x, x_s, w, w_s, parts) {
            return true;
        }
    }
    let later = bias_after(batch, n_in, n_out);
    if !later {
        for row in z[..batch * n_out].chunks_exact_mut(n_out) {
            row.copy_from_slice(b);
        }
    }
    product(shape, z, z_s, !later, x, x_s, w, w_s);
    !later
}

/// Whether b + Σ in [`linear_forward`] has the same bits when b is added after the product.
/// The `gemm` crate sums each element from zero over the whole depth when it is at most 512
/// (its depth block is at least min(k, 512) on any cache) and stores the sum, or adds it to
/// dst as fma(1, Σ, dst): one rounding of Σ + b either way. Its other paths start from dst
/// (depth ≤ 2), or are not the blocked one (one output column; at most 256 outputs in all,
/// which `use_gemm` already keeps out). Adding b later saves a pass that fills every row with
/// it.
fn bias_after(batch: usize, n_in: usize, n_out: usize) -> bool {
    (3..=512).contains(&n_in) && n_out >= 2 && batch * n_out > 256
}

/// gw[o, i] += Σ_s delta[s, o] x[s, i]; gb[o] += Σ_s delta[s, o].
pub(crate) fn accumulate_param_grad<T: Scalar>(
    x: &[T],
    delta: &[T],
    n_in: usize,
    batch: usize,
    gw: &mut [T],
    gb: &mut [T],
) {
    let n_out = gb.len();
    let _t = crate::profile::span("weight-gradient product", [n_out, n_in, batch]);
    // lhs = deltaᵀ: element (o, s) at delta[s · n_out + o]
    product(
        (n_out, n_in, batch),
        gw,
        (n_in, 1),
        true,
        delta,
        (1, n_out),
        x,
        (n_in, 1),
    );
    for d in delta[..batch * n_out].chunks_exact(n_out) {
        for (g, &dv) in gb.iter_mut().zip(d) {
            *g += dv;
        }
    }
}

/// dx[s, i] = Σ_o delta[s, o] w[o, i] (overwrites).
pub(crate) fn backprop_input<T: Scalar>(
    w: &[T],
    delta: &[T],
    n_in: usize,
    n_out: usize,
    batch: usize,
    dx: &mut [T],
) {
    let _t = crate::profile::span("input-gradient product", [batch, n_in, n_out]);
    product(
        (batch, n_in, n_out),
        dx,
        (n_in, 1),
        false,
        delta,
        (n_out, 1),
        w,
        (n_in, 1),
    );
}
