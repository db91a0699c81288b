//! Our packed GEMM for f32 and f64: dst[m×n] (+)= lhs[m×k]·rhs[k×n], any strides, compiled
//! twice: for AVX-512 (module [`z`], zmm registers) and for AVX2 + FMA (module [`y`], ymm).
//!
//! Why our own: the `gemm` crate only enables its AVX-512 kernels behind a nightly feature,
//! so on stable it runs AVX2 (8-wide f32) and reaches about half of what the hardware does
//! on the 256-wide SAC and landscape layers. On an AVX2 machine the `gemm` crate stays the
//! default (its sums are in another order, and results recorded there must not change); `y`
//! is the opt-in `RLSCAPE_GEMM=packed` (see `blas`).
//!
//! Design (the usual Goto/BLIS one):
//! - rhs is packed, per (NC columns × KC depth) block, into column panels NR = two vectors
//!   wide (32 f32 / 16 f64 with zmm, half that with ymm), row p of a panel contiguous; lhs,
//!   per (MC × KC) block, into row panels of MR rows, column p of a panel contiguous. Panels
//!   are zero-padded past the matrix edges, so the microkernel never branches on the shape.
//!   An lhs whose rows are contiguous in depth (a layer's weight, in the transposed product
//!   below) is not packed: the microkernel broadcasts from its MR rows in place, and only a
//!   partial last panel is packed.
//! - The MR×NR microkernel keeps the whole output tile in 2·MR vector accumulators and, per
//!   depth step, loads two rhs vectors and broadcasts MR lhs values into FMAs (MR = 12 of 32
//!   zmm registers' worth, 6 of 16 ymm).
//! - KC = 256 keeps a kc×NR rhs micro-panel (32 KiB with zmm) in the 48 KiB L1 while the
//!   MC×KC lhs block (≤ 120 KiB) streams from L2.
//! - Tiles that stick out of dst, or a dst whose columns are not contiguous, go through a
//!   small scratch tile (copy in, compute, copy the valid part back).
//!
//! Determinism: each dst element is one FMA chain, dst (if `acc`; or the start row's element
//! for its column, a layer's bias) + a₀b₀ + a₁b₁ + … in increasing k, carried across KC
//! blocks through dst itself. Block boundaries along k depend only on k, and threads split the
//! output only (whole tiles), so neither the thread count nor the split changes a bit. Nor
//! does the vector width: `y` and `z` give the same bits.

use rayon::prelude::*;
use std::arch::x86_64::*;
use std::cell::RefCell;

/// One SIMD element type: the handful of operations the microkernel needs.
trait Simd {
    type E: Copy + Default + Send + Sync + 'static;
    type V: Copy;
    /// Elements per vector register.
    const LANES: usize;
    /// Depth of one packed block.
    const KC: usize;
    /// Rows of one packed lhs block (a multiple of every MR used).
    const MC: usize;
    /// Columns of one packed rhs block (a multiple of NR).
    const NC: usize;
    unsafe fn zero() -> Self::V;
    unsafe fn loadu(p: *const Self::E) -> Self::V;
    unsafe fn storeu(p: *mut Self::E, v: Self::V);
    unsafe fn splat(x: Self::E) -> Self::V;
    /// a·b + c, rounded once.
    unsafe fn fma(a: Self::V, b: Self::V, c: Self::V) -> Self::V;
    /// Copies a whole column-major MR×NR dst tile (row stride 1, column stride `cs`) into the
    /// row-major scratch `t` (row stride NR), or back when `out`; false if this type has no
    /// faster way than element by element.
    #[inline]
    unsafe fn copy_tile_t(c: *mut Self::E, cs: usize, t: *mut Self::E, out: bool) -> bool {
        let _ = (c, cs, t, out);
        false
    }
    /// Writes the LANES×LANES block of a column-major rhs at `src` (column j, depth p at
    /// src[j·cs + p]) into a packed panel at `dst` (depth p, column j at dst[p·nr + j]) by a
    /// register transpose.
    unsafe fn transpose_block(src: *const Self::E, cs: usize, dst: *mut Self::E, nr: usize);
}

struct F32;
struct F64;

impl Simd for F32 {
    type E = f32;
    type V = __m512;
    const LANES: usize = 16;
    const KC: usize = 256;
    const MC: usize = 120;
    const NC: usize = 512;
    #[inline]
    #[target_feature(enable = "avx512f")]
    unsafe fn zero() -> __m512 {
        _mm512_setzero_ps()
    }
    #[inline]
    #[target_feature(enable = "avx512f")]
    unsafe fn loadu(p: *const f32) -> __m512 {
        _mm512_loadu_ps(p)
    }
    #[inline]
    #[target_feature(enable = "avx512f")]
    unsafe fn storeu(p: *mut f32, v: __m512) {
        _mm512_storeu_ps(p, v)
    }
    #[inline]
    #[target_feature(enable = "avx512f")]
    unsafe fn splat(x: f32) -> __m512 {
        _mm512_set1_ps(x)
    }
    #[inline]
    #[target_feature(enable = "avx512f")]
    unsafe fn fma(a: __m512, b: __m512, c: __m512) -> __m512 {
        _mm512_fmadd_ps(a, b, c)
    }
    /// Two 16×16 register transposes per half tile, with the MR = 12 rows of each dst column
    /// moved by one masked load or store (the element-by-element copy was a quarter of the
    /// tile's time in a thin batch's turned-around product).
    #[inline]
    #[target_feature(enable = "avx512f")]
    unsafe fn copy_tile_t(c: *mut f32, cs: usize, t: *mut f32, out: bool) -> bool {
        const ROWS: __mmask16 = (1 << z::MR) - 1;
        for h in 0..2 {
            if out {
                let rows: [__m512; 16] = std::array::from_fn(|i| {
                    if i < z::MR {
                        _mm512_loadu_ps(t.add(i * 32 + h * 16))
                    } else {
                        _mm512_setzero_ps()
                    }
                });
                for (j, v) in transpose16(rows).into_iter().enumerate() {
                    _mm512_mask_storeu_ps(c.add((h * 16 + j) * cs), ROWS, v);
                }
            } else {
                let cols: [__m512; 16] =
                    std::array::from_fn(|j| _mm512_maskz_loadu_ps(ROWS, c.add((h * 16 + j) * cs)));
                for (i, v) in transpose16(cols).into_iter().take(z::MR).enumerate() {
                    _mm512_storeu_ps(t.add(i * 32 + h * 16), v);
                }
            }
        }
        true
    }
    #[inline]
    #[target_feature(enable = "avx512f")]
    unsafe fn transpose_block(src: *const f32, cs: usize, dst: *mut f32, nr: usize) {
        let rows: [__m512; 16] = std::array::from_fn(|j| _mm512_loadu_ps(src.add(j * cs)));
        for (p, v) in transpose16(rows).into_iter().enumerate() {
            _mm512_storeu_ps(dst.add(p * nr), v);
        }
    }
}

/// The 16×16 transpose of the rows `r`: element (i, j) of the result is r[j][i].
#[inline]
#[target_feature(enable = "avx512f")]
unsafe fn transpose16(r: [__m512; 16]) -> [__m512; 16] {
    // Within each 128-bit lane L: pairs of rows interleaved, then pairs of pairs, leave
    // t[4g + c] = column 4L + c of rows 4g..4g+3.
    let lo: [__m512; 8] = std::array::from_fn(|i| _mm512_unpacklo_ps(r[2 * i], r[2 * i + 1]));
    let hi: [__m512; 8] = std::array::from_fn(|i| _mm512_unpackhi_ps(r[2 * i], r[2 * i + 1]));
    let pd = _mm512_castps_pd;
    let mut t = [_mm512_setzero_ps(); 16];
    for g in 0..4 {
        let (a, b, c, d) = (lo[2 * g], lo[2 * g + 1], hi[2 * g], hi[2 * g + 1]);
        t[4 * g] = _mm512_castpd_ps(_mm512_unpacklo_pd(pd(a), pd(b)));
        t[4 * g + 1] = _mm512_castpd_ps(_mm512_unpackhi_pd(pd(a), pd(b)));
        t[4 * g + 2] = _mm512_castpd_ps(_mm512_unpacklo_pd(pd(c), pd(d)));
        t[4 * g + 3] = _mm512_castpd_ps(_mm512_unpackhi_pd(pd(c), pd(d)));
    }
    // Then the 4×4 transpose of 128-bit lanes across the groups: column 4L + c is
    // [t[c] lane L, t[4 + c] lane L, t[8 + c] lane L, t[12 + c] lane L].
    let mut out = [_mm512_setzero_ps(); 16];
    for c in 0..4 {
        let u0 = _mm512_shuffle_f32x4::<0x44>(t[c], t[4 + c]);
        let u1 = _mm512_shuffle_f32x4::<0xEE>(t[c], t[4 + c]);
        let u2 = _mm512_shuffle_f32x4::<0x44>(t[8 + c], t[12 + c]);
        let u3 = _mm512_shuffle_f32x4::<0xEE>(t[8 + c], t[12 + c]);
        out[c] = _mm512_shuffle_f32x4::<0x88>(u0, u2);
        out[4 + c] = _mm512_shuffle_f32x4::<0xDD>(u0, u2);
        out[8 + c] = _mm512_shuffle_f32x4::<0x88>(u1, u3);
        out[12 + c] = _mm512_shuffle_f32x4::<0xDD>(u1, u3);
    }
    out
}

impl Simd for F64 {
    type E = f64;
    type V = __m512d;
    const LANES: usize = 8;
    const KC: usize = 256;
    const MC: usize = 120;
    const NC: usize = 512;
    #[inline]
    #[target_feature(enable = "avx512f")]
    unsafe fn zero() -> __m512d {
        _mm512_setzero_pd()
    }
    #[inline]
    #[target_feature(enable = "avx512f")]
    unsafe fn loadu(p: *const f64) -> __m512d {
        _mm512_loadu_pd(p)
    }
    #[inline]
    #[target_feature(enable = "avx512f")]
    unsafe fn storeu(p: *mut f64, v: __m512d) {
        _mm512_storeu_pd(p, v)
    }
    #[inline]
    #[target_feature(enable = "avx512f")]
    unsafe fn splat(x: f64) -> __m512d {
        _mm512_set1_pd(x)
    }
    #[inline]
    #[target_feature(enable = "avx512f")]
    unsafe fn fma(a: __m512d, b: __m512d, c: __m512d) -> __m512d {
        _mm512_fmadd_pd(a, b, c)
    }
    #[inline]
    #[target_feature(enable = "avx512f")]
    unsafe fn transpose_block(src: *const f64, cs: usize, dst: *mut f64, nr: usize) {
        let rows: [__m512d; 8] = std::array::from_fn(|j| _mm512_loadu_pd(src.add(j * cs)));
        for (p, v) in transpose8(rows).into_iter().enumerate() {
            _mm512_storeu_pd(dst.add(p * nr), v);
        }
    }
}

/// The 8×8 transpose of the rows `r` (f64): element (i, j) of the result is r[j][i].
#[inline]
#[target_feature(enable = "avx512f")]
unsafe fn transpose8(r: [__m512d; 8]) -> [__m512d; 8] {
    // Within each 128-bit lane L, pairs of rows interleaved: t[2g + h] = column 2L + h of
    // rows 2g, 2g + 1.
    let mut t = [_mm512_setzero_pd(); 8];
    for g in 0..4 {
        t[2 * g] = _mm512_unpacklo_pd(r[2 * g], r[2 * g + 1]);
        t[2 * g + 1] = _mm512_unpackhi_pd(r[2 * g], r[2 * g + 1]);
    }
    // Then the 4×4 transpose of 128-bit lanes: column 2L + h is
    // [t[h] lane L, t[2 + h] lane L, t[4 + h] lane L, t[6 + h] lane L].
    let mut out = [_mm512_setzero_pd(); 8];
    for h in 0..2 {
        let u0 = _mm512_shuffle_f64x2::<0x44>(t[h], t[2 + h]);
        let u1 = _mm512_shuffle_f64x2::<0xEE>(t[h], t[2 + h]);
        let u2 = _mm512_shuffle_f64x2::<0x44>(t[4 + h], t[6 + h]);
        let u3 = _mm512_shuffle_f64x2::<0xEE>(t[4 + h], t[6 + h]);
        out[h] = _mm512_shuffle_f64x2::<0x88>(u0, u2);
        out[2 + h] = _mm512_shuffle_f64x2::<0xDD>(u0, u2);
        out[4 + h] = _mm512_shuffle_f64x2::<0x88>(u1, u3);
        out[6 + h] = _mm512_shuffle_f64x2::<0xDD>(u1, u3);
    }
    out
}

struct F32y;
struct F64y;

/// The AVX2 types: 8 f32 or 4 f64 a ymm register.
macro_rules! ymm_simd {
    ($t:ident, $e:ty, $v:ty, $lanes:expr, $zero:ident, $load:ident, $store:ident, $set1:ident, $fma:ident, $transpose:ident) => {
        impl Simd for $t {
            type E = $e;
            type V = $v;
            const LANES: usize = $lanes;
            const KC: usize = 256;
            const MC: usize = 120;
            const NC: usize = 512;
            #[inline]
            #[target_feature(enable = "avx2,fma")]
            unsafe fn zero() -> $v {
                $zero()
            }
            #[inline]
            #[target_feature(enable = "avx2,fma")]
            unsafe fn loadu(p: *const $e) -> $v {
                $load(p)
            }
            #[inline]
            #[target_feature(enable = "avx2,fma")]
            unsafe fn storeu(p: *mut $e, v: $v) {
                $store(p, v)
            }
            #[inline]
            #[target_feature(enable = "avx2,fma")]
            unsafe fn splat(x: $e) -> $v {
                $set1(x)
            }
            #[inline]
            #[target_feature(enable = "avx2,fma")]
            unsafe fn fma(a: $v, b: $v, c: $v) -> $v {
                $fma(a, b, c)
            }
            #[inline]
            #[target_feature(enable = "avx2,fma")]
            unsafe fn transpose_block(src: *const $e, cs: usize, dst: *mut $e, nr: usize) {
                let rows: [$v; $lanes] = std::array::from_fn(|j| $load(src.add(j * cs)));
                for (p, v) in $transpose(rows).into_iter().enumerate() {
                    $store(dst.add(p * nr), v);
                }
            }
        }
    };
}

ymm_simd!(
    F32y,
    f32,
    __m256,
    8,
    _mm256_setzero_ps,
    _mm256_loadu_ps,
    _mm256_storeu_ps,
    _mm256_set1_ps,
    _mm256_fmadd_ps,
    transpose8_ps
);
ymm_simd!(
    F64y,
    f64,
    __m256d,
    4,
    _mm256_setzero_pd,
    _mm256_loadu_pd,
    _mm256_storeu_pd,
    _mm256_set1_pd,
    _mm256_fmadd_pd,
    transpose4_pd
);

/// The 8×8 transpose of the f32 rows `r`: element (i, j) of the result is r[j][i] (the
/// packing of a transposed rhs, as [`transpose16`] for zmm).
#[inline]
#[target_feature(enable = "avx2,fma")]
unsafe fn transpose8_ps(r: [__m256; 8]) -> [__m256; 8] {
    // within each 128-bit half: pairs of rows interleaved, then pairs of pairs
    let lo: [__m256; 4] = std::array::from_fn(|i| _mm256_unpacklo_ps(r[2 * i], r[2 * i + 1]));
    let hi: [__m256; 4] = std::array::from_fn(|i| _mm256_unpackhi_ps(r[2 * i], r[2 * i + 1]));
    // u[g][c]: in the lower half column c, in the upper column 4 + c, of rows 4g..4g+3
    let u: [[__m256; 4]; 2] = std::array::from_fn(|g| {
        let (l0, l1, h0, h1) = (lo[2 * g], lo[2 * g + 1], hi[2 * g], hi[2 * g + 1]);
        [
            _mm256_shuffle_ps::<0x44>(l0, l1),
            _mm256_shuffle_ps::<0xEE>(l0, l1),
            _mm256_shuffle_ps::<0x44>(h0, h1),
            _mm256_shuffle_ps::<0xEE>(h0, h1),
        ]
    });
    // then the halves across the two row groups
    std::array::from_fn(|c| {
        if c < 4 {
            _mm256_permute2f128_ps::<0x20>(u[0][c], u[1][c])
        } else {
            _mm256_permute2f128_ps::<0x31>(u[0][c - 4], u[1][c - 4])
        }
    })
}

/// The 4×4 transpose of the f64 rows `r`: element (i, j) of the result is r[j][i].
#[inline]
#[target_feature(enable = "avx2,fma")]
unsafe fn transpose4_pd(r: [__m256d; 4]) -> [__m256d; 4] {
    let (a, b) = (
        _mm256_unpacklo_pd(r[0], r[1]),
        _mm256_unpackhi_pd(r[0], r[1]),
    );
    let (c, d) = (
        _mm256_unpacklo_pd(r[2], r[3]),
        _mm256_unpackhi_pd(r[2], r[3]),
    );
    [
        _mm256_permute2f128_pd::<0x20>(a, c),
        _mm256_permute2f128_pd::<0x20>(b, d),
        _mm256_permute2f128_pd::<0x31>(a, c),
        _mm256_permute2f128_pd::<0x31>(b, d),
    ]
}

/// Largest lhs row stride, in bytes, read in place: MR rows 1 KiB apart fall in 4 of the L1's
/// 64 sets, 3 lines each beside the rhs panel's 8 in 12 ways; 2 KiB apart they would need 14.
const IN_PLACE_STRIDE: usize = 1024;

/// 64-byte unit of the packing buffers, so every packed rhs row starts on a cache line.
#[derive(Clone, Copy)]
#[repr(C, align(64))]
struct Line([u8; 64]);

thread_local! {
    /// Packed lhs and rhs blocks, reused across calls: a fresh 0.5 MiB allocation per product
    /// would be an mmap plus page faults each time.
    static PACK: RefCell<(Vec<Line>, Vec<Line>)> = const { RefCell::new((Vec::new(), Vec::new())) };
}

fn lines<E>(buf: &mut Vec<Line>, elems: usize) -> *mut E {
    let n = (elems * std::mem::size_of::<E>()).div_ceil(64);
    if buf.len() < n {
        buf.resize(n, Line([0; 64]));
    }
    buf.as_mut_ptr().cast()
}

/// Raw pointers of one product, shareable across the output-splitting threads.
#[derive(Clone, Copy)]
struct Ptrs<E> {
    dst: *mut E,
    lhs: *const E,
    rhs: *const E,
    /// The start row (null: none), element j for column j.
    row: *const E,
}
// SAFETY: the threads write disjoint dst tiles (non-overlapping dst layout is asserted) and
// only read lhs, rhs and the start row.
unsafe impl<E> Send for Ptrs<E> {}
unsafe impl<E> Sync for Ptrs<E> {}

/// Strides (row, column) in elements.
type Strides = (usize, usize);

fn span(rows: usize, cols: usize, (rs, cs): Strides) -> usize {
    (rows.max(1) - 1) * rs + (cols.max(1) - 1) * cs + 1
}

/// What a tile's FMA chains start from in its first depth block.
#[derive(Clone, Copy)]
enum Start<E> {
    /// +0: dst is overwritten.
    Zero,
    /// dst's own value: the product is added to it (and every later depth block carries on
    /// from dst).
    Dst,
    /// Element j of the row for every element of the tile's column j (a layer's bias, which
    /// dst then need not be filled with first).
    Row(*const E),
}

/// Where a microkernel reads its MR×kc lhs panel.
#[derive(Clone, Copy)]
enum Lhs<E> {
    /// Packed by [`pack_lhs`]: depth p, row i at p·MR + i.
    Packed(*const E),
    /// The matrix itself: row i, depth p at i·rs + p.
    InPlace(*const E, usize),
}

/// The kernels for one instruction set: `$feature` enabled on every function that runs the
/// vector types `$f32` and `$f64`, `$available` the CPU check for it, MR rows per tile.
macro_rules! packed_kernels {
    ($name:ident, $feature:literal, $available:expr, $mr:expr, $f32:ty, $f64:ty) => {
        pub(crate) mod $name {
            use super::*;

            /// Rows per microkernel tile: 2·MR accumulators + 2 rhs vectors + 1 broadcast fit the
            /// register file (27 of 32 zmm, 15 of 16 ymm), and 2·MR FMAs per MR + 2 loads keep the
            /// two FMA ports the bottleneck.
            pub(crate) const MR: usize = $mr;

            /// Whether this CPU can run these kernels (checked once by std, then a cached load).
            pub(crate) fn available() -> bool {
                $available
            }

            /// Entry point for f32: dst (+)= lhs·rhs, added to dst when `acc`; with `row`, each
            /// element of column j starts its chain from row[j] instead (dst unread). `parts` > 1
            /// splits the output over that many rayon tasks.
            #[allow(clippy::too_many_arguments)]
            pub(crate) fn gemm_f32(
                shape: (usize, usize, usize),
                dst: &mut [f32],
                dst_s: Strides,
                acc: bool,
                row: Option<&[f32]>,
                lhs: &[f32],
                lhs_s: Strides,
                rhs: &[f32],
                rhs_s: Strides,
                parts: usize,
            ) {
                gemm::<$f32>(shape, dst, dst_s, acc, row, lhs, lhs_s, rhs, rhs_s, parts)
            }

            /// Entry point for f64; see [`gemm_f32`].
            #[allow(clippy::too_many_arguments)]
            pub(crate) fn gemm_f64(
                shape: (usize, usize, usize),
                dst: &mut [f64],
                dst_s: Strides,
                acc: bool,
                row: Option<&[f64]>,
                lhs: &[f64],
                lhs_s: Strides,
                rhs: &[f64],
                rhs_s: Strides,
                parts: usize,
            ) {
                gemm::<$f64>(shape, dst, dst_s, acc, row, lhs, lhs_s, rhs, rhs_s, parts)
            }

            #[allow(clippy::too_many_arguments)]
            fn gemm<S: Simd>(
                (m, n, k): (usize, usize, usize),
                dst: &mut [S::E],
                dst_s: Strides,
                acc: bool,
                row: Option<&[S::E]>,
                lhs: &[S::E],
                lhs_s: Strides,
                rhs: &[S::E],
                rhs_s: Strides,
                parts: usize,
            ) {
                assert!(available(), concat!($feature, " not available"));
                assert!(
                    row.is_none_or(|r| !acc && r.len() >= n),
                    "gemm: a start row is n long, and not added to dst"
                );
                if m == 0 || n == 0 {
                    return;
                }
                assert!(dst.len() >= span(m, n, dst_s), "gemm: dst too short");
                assert!(
                    lhs.len() >= span(m, k, lhs_s) || k == 0,
                    "gemm: lhs too short"
                );
                assert!(
                    rhs.len() >= span(k, n, rhs_s) || k == 0,
                    "gemm: rhs too short"
                );
                // Distinct (i, j) must be distinct dst elements, or parallel tiles would race.
                let (rs, cs) = dst_s;
                assert!(
                    (m == 1 || rs >= 1)
                        && (n == 1 || cs >= 1)
                        && (m == 1 || n == 1 || rs >= n * cs || cs >= m * rs),
                    "gemm: dst layout overlaps itself"
                );
                let nr = 2 * S::LANES;
                // A thin output (the 6- and 10-wide first/last SAC layers) would fill a 32-wide panel a
                // third: compute dstᵀ = rhsᵀ·lhsᵀ instead when that pads less. Each element is still the
                // same FMA chain over k in the same order (a·b = b·a exactly), so the bits do not change.
                let padded =
                    |rows: usize, cols: usize| rows.div_ceil(MR) * MR * cols.div_ceil(nr) * nr;
                if padded(n, m) < padded(m, n) {
                    // Turned around, the start row would run down the columns: dst takes it
                    // first, and the product is added to it, the same chains.
                    if let Some(r) = row {
                        for i in 0..m {
                            for j in 0..n {
                                dst[i * rs + j * cs] = r[j];
                            }
                        }
                    }
                    let t = |(r, c): Strides| (c, r);
                    return gemm::<S>(
                        (n, m, k),
                        dst,
                        t(dst_s),
                        acc || row.is_some(),
                        None,
                        rhs,
                        t(rhs_s),
                        lhs,
                        t(lhs_s),
                        parts,
                    );
                }
                let p = Ptrs {
                    dst: dst.as_mut_ptr(),
                    lhs: lhs.as_ptr(),
                    rhs: rhs.as_ptr(),
                    row: row.map_or(std::ptr::null(), <[S::E]>::as_ptr),
                };
                let (tm, tn) = (m.div_ceil(MR), n.div_ceil(nr));
                // Split along the dimension with more tiles, in whole tiles, one task per thread.
                let (tiles, by_cols) = if tn >= tm { (tn, true) } else { (tm, false) };
                let parts = parts.clamp(1, tiles);
                let run = move |part: usize| {
                    let p = p;
                    let (t0, t1) = (tiles * part / parts, tiles * (part + 1) / parts);
                    // SAFETY: bounds asserted above for the whole product; a sub-block of whole tiles
                    // addresses a subset of it, and the parts' dst tiles are disjoint.
                    unsafe {
                        if by_cols {
                            let (c0, c1) = (t0 * nr, (t1 * nr).min(n));
                            let sub = Ptrs {
                                dst: p.dst.add(c0 * cs),
                                lhs: p.lhs,
                                rhs: p.rhs.add(c0 * rhs_s.1),
                                row: if p.row.is_null() {
                                    p.row
                                } else {
                                    p.row.add(c0)
                                },
                            };
                            block::<S>((m, c1 - c0, k), sub, dst_s, acc, lhs_s, rhs_s)
                        } else {
                            let (r0, r1) = (t0 * MR, (t1 * MR).min(m));
                            let sub = Ptrs {
                                dst: p.dst.add(r0 * rs),
                                lhs: p.lhs.add(r0 * lhs_s.0),
                                rhs: p.rhs,
                                row: p.row,
                            };
                            block::<S>((r1 - r0, n, k), sub, dst_s, acc, lhs_s, rhs_s)
                        }
                    }
                };
                if parts == 1 {
                    run(0)
                } else {
                    (0..parts).into_par_iter().for_each(run)
                }
            }

            /// One thread's product on a sub-block.
            ///
            /// # Safety
            /// Every strided index of the three views is in bounds; dst does not overlap lhs/rhs or
            /// itself; the CPU has the module's features.
            #[target_feature(enable = $feature)]
            unsafe fn block<S: Simd>(
                (m, n, k): (usize, usize, usize),
                p: Ptrs<S::E>,
                (drs, dcs): Strides,
                acc: bool,
                (lrs, lcs): Strides,
                (rrs, rcs): Strides,
            ) {
                let zero = S::E::default();
                if k == 0 {
                    if !acc {
                        for i in 0..m {
                            for j in 0..n {
                                *p.dst.add(i * drs + j * dcs) =
                                    if p.row.is_null() { zero } else { *p.row.add(j) };
                            }
                        }
                    }
                    return;
                }
                let nr = 2 * S::LANES;
                PACK.with(|cell| {
                    let (abuf, bbuf) = &mut *cell.borrow_mut();
                    let ap = lines::<S::E>(abuf, S::MC.div_ceil(MR) * MR * S::KC);
                    let bp = lines::<S::E>(bbuf, S::NC * S::KC);
                    for jc in (0..n).step_by(S::NC) {
                        let nc = S::NC.min(n - jc);
                        for pc in (0..k).step_by(S::KC) {
                            let kc = S::KC.min(k - pc);
                            pack_rhs_fast::<S>(
                                kc,
                                nc,
                                nr,
                                p.rhs.add(pc * rrs + jc * rcs),
                                (rrs, rcs),
                                bp,
                            );
                            // The first depth block of an overwrite starts from zero or the start
                            // row, the rest from dst.
                            let start = |col: usize| {
                                if acc || pc > 0 {
                                    Start::Dst
                                } else if p.row.is_null() {
                                    Start::Zero
                                } else {
                                    Start::Row(p.row.add(col))
                                }
                            };
                            for ic in (0..m).step_by(S::MC) {
                                let mc = S::MC.min(m - ic);
                                let lhs = p.lhs.add(ic * lrs + pc * lcs);
                                // Rows contiguous in depth and close together (a weight matrix as lhs):
                                // whole MR-row panels are read in place, and only a partial last panel is
                                // packed. Packing a fresh 256×256 weight per product was 15 % of a
                                // landscape grid. Rows further apart than IN_PLACE_STRIDE share too few
                                // cache sets (a Gram matrix's 1 MiB rows all fall in one), so they are
                                // packed.
                                let close = lrs * std::mem::size_of::<S::E>() <= IN_PLACE_STRIDE;
                                let in_place = if lcs == 1 && close { mc / MR } else { 0 };
                                pack_lhs(
                                    mc - in_place * MR,
                                    kc,
                                    lhs.add(in_place * MR * lrs),
                                    (lrs, lcs),
                                    ap,
                                );
                                for jr in 0..nc.div_ceil(nr) {
                                    let cols = nr.min(nc - jr * nr);
                                    let b = bp.add(jr * nr * kc);
                                    for ir in 0..mc.div_ceil(MR) {
                                        let rows = MR.min(mc - ir * MR);
                                        let c =
                                            p.dst.add((ic + ir * MR) * drs + (jc + jr * nr) * dcs);
                                        let a = if ir < in_place {
                                            Lhs::InPlace(lhs.add(ir * MR * lrs), lrs)
                                        } else {
                                            Lhs::Packed(ap.add((ir - in_place) * MR * kc))
                                        };
                                        let start = start(jc + jr * nr);
                                        if rows == MR && cols == nr && dcs == 1 {
                                            lhs_kernel::<S>(a, kc, b, c, drs, start);
                                        } else {
                                            edge_tile::<S>(
                                                kc,
                                                a,
                                                b,
                                                c,
                                                (drs, dcs),
                                                rows,
                                                cols,
                                                start,
                                            );
                                        }
                                    }
                                }
                            }
                        }
                    }
                })
            }

            /// A partial (or non-unit-column-stride) tile through a zeroed MR×NR scratch tile.
            #[allow(clippy::too_many_arguments)]
            #[target_feature(enable = $feature)]
            unsafe fn edge_tile<S: Simd>(
                kc: usize,
                a: Lhs<S::E>,
                b: *const S::E,
                c: *mut S::E,
                (drs, dcs): Strides,
                rows: usize,
                cols: usize,
                start: Start<S::E>,
            ) {
                let nr = 2 * S::LANES;
                #[repr(C, align(64))]
                struct Tile([u8; 2048]);
                debug_assert!(MR * nr * std::mem::size_of::<S::E>() <= 2048);
                // Uninitialised unless the kernel loads it: from zero it only writes the tile.
                let mut tile = std::mem::MaybeUninit::<Tile>::uninit();
                let t: *mut S::E = tile.as_mut_ptr().cast();
                // A whole column-major tile (a turned-around product's dst) may have a faster copy.
                let whole_t = drs == 1 && rows == MR && cols == nr;
                let from = |i: usize, j: usize| match start {
                    Start::Row(r) => *r.add(j),
                    _ => *c.add(i * drs + j * dcs),
                };
                let load = !matches!(start, Start::Zero);
                if load
                    && !(matches!(start, Start::Dst) && whole_t && S::copy_tile_t(c, dcs, t, false))
                {
                    // the lanes past a partial tile's edge are computed and dropped: zeros, not garbage
                    std::ptr::write_bytes(t, 0, MR * nr);
                    for i in 0..rows {
                        for j in 0..cols {
                            *t.add(i * nr + j) = from(i, j);
                        }
                    }
                }
                let start = if load { Start::Dst } else { Start::Zero };
                lhs_kernel::<S>(a, kc, b, t, nr, start);
                if whole_t && S::copy_tile_t(c, dcs, t, true) {
                    return;
                }
                for i in 0..rows {
                    for j in 0..cols {
                        *c.add(i * drs + j * dcs) = *t.add(i * nr + j);
                    }
                }
            }

            /// Runs [`kernel`] on panel `a`.
            #[inline]
            #[target_feature(enable = $feature)]
            unsafe fn lhs_kernel<S: Simd>(
                a: Lhs<S::E>,
                kc: usize,
                b: *const S::E,
                c: *mut S::E,
                rs_c: usize,
                start: Start<S::E>,
            ) {
                match a {
                    Lhs::Packed(a) => kernel::<S, false>(kc, a, 0, b, c, rs_c, start),
                    Lhs::InPlace(a, rs) => kernel::<S, true>(kc, a, rs, b, c, rs_c, start),
                }
            }

            /// c[MR×NR] (row stride `rs_c`, unit column stride) = `start` + a-panel · b-panel, the
            /// a-panel packed or (IN_PLACE) rows of the matrix at stride `a_rs`. Both read the same
            /// elements in the same order, so the bits do not depend on which.
            #[inline]
            #[target_feature(enable = $feature)]
            unsafe fn kernel<S: Simd, const IN_PLACE: bool>(
                kc: usize,
                mut a: *const S::E,
                a_rs: usize,
                mut b: *const S::E,
                c: *mut S::E,
                rs_c: usize,
                start: Start<S::E>,
            ) {
                let l = S::LANES;
                let mut acc = [[S::zero(); 2]; MR];
                match start {
                    Start::Zero => {}
                    Start::Dst => {
                        for (i, row) in acc.iter_mut().enumerate() {
                            row[0] = S::loadu(c.add(i * rs_c));
                            row[1] = S::loadu(c.add(i * rs_c + l));
                        }
                    }
                    Start::Row(r) => {
                        let v = [S::loadu(r), S::loadu(r.add(l))];
                        acc = [v; MR];
                    }
                }
                for _ in 0..kc {
                    let b0 = S::loadu(b);
                    let b1 = S::loadu(b.add(l));
                    for (i, row) in acc.iter_mut().enumerate() {
                        let ai = S::splat(if IN_PLACE {
                            *a.add(i * a_rs)
                        } else {
                            *a.add(i)
                        });
                        row[0] = S::fma(ai, b0, row[0]);
                        row[1] = S::fma(ai, b1, row[1]);
                    }
                    a = a.add(if IN_PLACE { 1 } else { MR });
                    b = b.add(2 * l);
                }
                for (i, row) in acc.iter().enumerate() {
                    S::storeu(c.add(i * rs_c), row[0]);
                    S::storeu(c.add(i * rs_c + l), row[1]);
                }
            }

            /// Packs lhs[mc×kc] into MR-row panels: panel r, depth p, row i at r·MR·kc + p·MR + i.
            unsafe fn pack_lhs<E: Copy + Default>(
                mc: usize,
                kc: usize,
                a: *const E,
                (rs, cs): Strides,
                out: *mut E,
            ) {
                let zero = E::default();
                for r in 0..mc.div_ceil(MR) {
                    let panel = out.add(r * MR * kc);
                    let rows = MR.min(mc - r * MR);
                    let src = a.add(r * MR * rs);
                    if cs == 1 {
                        // Rows contiguous in depth: read each row straight, write with stride MR.
                        for i in 0..rows {
                            let row = src.add(i * rs);
                            for p in 0..kc {
                                *panel.add(p * MR + i) = *row.add(p);
                            }
                        }
                    } else {
                        for p in 0..kc {
                            let col = src.add(p * cs);
                            for i in 0..rows {
                                *panel.add(p * MR + i) = *col.add(i * rs);
                            }
                        }
                    }
                    for p in 0..kc {
                        for i in rows..MR {
                            *panel.add(p * MR + i) = zero;
                        }
                    }
                }
            }

            /// [`pack_rhs`], with an rhs whose columns are contiguous in depth (the activations'
            /// transpose in a product turned around for a thin batch, the snapshots' in a Gram matrix)
            /// moved by LANES×LANES register transposes: element by element that packing was a sixth of
            /// a SAC landscape grid, and as long as a large Gram matrix's products.
            #[target_feature(enable = $feature)]
            unsafe fn pack_rhs_fast<S: Simd>(
                kc: usize,
                nc: usize,
                nr: usize,
                b: *const S::E,
                s: Strides,
                out: *mut S::E,
            ) {
                let (rs, cs) = s;
                if rs != 1 || cs == 1 {
                    return pack_rhs(kc, nc, nr, b, s, out);
                }
                let l = S::LANES;
                for q in 0..nc.div_ceil(nr) {
                    let panel = out.add(q * nr * kc);
                    let cols = nr.min(nc - q * nr);
                    let src = b.add(q * nr * cs);
                    if cols < nr {
                        pack_rhs(kc, cols, nr, src, s, panel);
                        continue;
                    }
                    let deep = kc / l * l;
                    for j0 in (0..nr).step_by(l) {
                        for p0 in (0..deep).step_by(l) {
                            S::transpose_block(
                                src.add(j0 * cs + p0),
                                cs,
                                panel.add(p0 * nr + j0),
                                nr,
                            );
                        }
                    }
                    for p in deep..kc {
                        for j in 0..nr {
                            *panel.add(p * nr + j) = *src.add(j * cs + p);
                        }
                    }
                }
            }

            /// Packs rhs[kc×nc] into nr-column panels: panel q, depth p, column j at q·nr·kc + p·nr + j.
            unsafe fn pack_rhs<E: Copy + Default>(
                kc: usize,
                nc: usize,
                nr: usize,
                b: *const E,
                (rs, cs): Strides,
                out: *mut E,
            ) {
                let zero = E::default();
                for q in 0..nc.div_ceil(nr) {
                    let panel = out.add(q * nr * kc);
                    let cols = nr.min(nc - q * nr);
                    let src = b.add(q * nr * cs);
                    if cs == 1 {
                        for p in 0..kc {
                            std::ptr::copy_nonoverlapping(src.add(p * rs), panel.add(p * nr), cols);
                        }
                    } else {
                        // Columns contiguous in depth (a transposed weight): read each column straight.
                        for j in 0..cols {
                            let col = src.add(j * cs);
                            for p in 0..kc {
                                *panel.add(p * nr + j) = *col.add(p * rs);
                            }
                        }
                    }
                    if cols < nr {
                        for p in 0..kc {
                            for j in cols..nr {
                                *panel.add(p * nr + j) = zero;
                            }
                        }
                    }
                }
            }
        }
    };
}

packed_kernels!(
    z,
    "avx512f",
    is_x86_feature_detected!("avx512f"),
    12,
    F32,
    F64
);
packed_kernels!(
    y,
    "avx2,fma",
    is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma"),
    6,
    F32y,
    F64y
);
