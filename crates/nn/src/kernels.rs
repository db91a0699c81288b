//! Dense-layer kernels on row-major slices, written so the compiler vectorises them.
//!
//! Forward: each output is a dot product of a contiguous weight row (the `[out, in]` layout
//! makes a row one output's fan-in) with an input row. Samples go in blocks of [`BLOCK`],
//! interleaved so one pass over a weight row serves four samples from one SIMD vector; that
//! keeps large batches from streaming the weight matrix once per sample. Float sums are not
//! reassociated by the compiler, so the dot products carry [`LANES`] explicit accumulators to
//! give it independent chains. Backward: both products are small matrix products, run on 4 × 8
//! register tiles. Single samples and blocks sum in the same order everywhere, so a sample's
//! output and input gradient do not depend on the batch they are in, bit for bit.
//!
//! On x86-64 CPUs with AVX2 and FMA (detected at run time, since the workspace builds for the
//! baseline target) the same code is compiled a second time with those features and fused
//! multiply–adds. Results then differ from the baseline build in the last bits only.

use crate::{Activation, Scalar};

/// Samples per block.
pub(crate) const BLOCK: usize = 4;
/// Accumulator lanes per sample: 4 × 8 f64 accumulators fill eight AVX registers, enough to
/// cover the FMA latency.
const LANES: usize = 8;

/// Defines `pub(crate) fn $name<T>` calling `imp::$name` compiled either for AVX2+FMA (when the
/// CPU has them) or for the baseline target.
macro_rules! dispatch {
    ($(#[$doc:meta])* $name:ident($($arg:ident: $ty:ty),*)) => {
        $(#[$doc])*
        pub(crate) fn $name<T: Scalar>($($arg: $ty),*) {
            #[cfg(target_arch = "x86_64")]
            if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
                #[target_feature(enable = "avx2,fma")]
                unsafe fn fast<T: Scalar>($($arg: $ty),*) {
                    imp::$name::<T, true>($($arg),*)
                }
                // SAFETY: `fast` only needs the CPU features just detected.
                return unsafe { fast($($arg),*) };
            }
            imp::$name::<T, false>($($arg),*)
        }
    };
}

dispatch!(
    /// z ← act(z) elementwise.
    activate(act: Activation, z: &mut [T])
);
dispatch!(
    /// z[s, o] ← act(z[s, o] + b[o]) row by row (each row added to while it is in L1, then
    /// activated): a product's bias added after it, in the one rounding that adding the sum
    /// to a destination holding b takes.
    bias_activate(act: Activation, b: &[T], z: &mut [T])
);
dispatch!(
    /// z[s, o] = b[o] + Σ_i w[o, i] x[s, i]; `pack` is scratch of at least BLOCK · n_in, and
    /// of n_in · n_out when n_in < 8.
    linear_forward(
        w: &[T], b: &[T], x: &[T], n_in: usize, batch: usize, z: &mut [T], pack: &mut [T]
    )
);
dispatch!(
    /// gw[o, :] += Σ_s delta[s, o] x[s, :] and gb[o] += Σ_s delta[s, o]: the layer's parameter
    /// gradient as a sum of per-sample outer products.
    accumulate_param_grad(
        x: &[T], delta: &[T], n_in: usize, batch: usize, gw: &mut [T], gb: &mut [T]
    )
);
dispatch!(
    /// gw[o, :] = delta[o] x[:] and gb = delta for one sample, overwriting: the same bits as
    /// [`accumulate_param_grad`] onto zeros, without the pass that zeroes them first.
    param_grad1(x: &[T], delta: &[T], n_in: usize, gw: &mut [T], gb: &mut [T])
);
dispatch!(
    /// dx[s, :] = Σ_o delta[s, o] w[o, :] (overwrites `dx[..batch · n_in]`).
    backprop_input(
        w: &[T], delta: &[T], n_in: usize, n_out: usize, batch: usize, dx: &mut [T]
    )
);

dispatch!(
    /// One Adam step in PyTorch's order of operations: m ← β1 m + (1 − β1) g,
    /// v ← β2 v + (1 − β2) g², p ← p − step · m / (√v / √bias2 + ε). No FMA, so each operation
    /// rounds as PyTorch's does; compiled for AVX2 where the CPU has it (the step is bound by
    /// the square root and the two divisions; AVX-512 measured no faster on this machine's
    /// Xeon, whose divider is 256 bits wide). `flush`: subnormal m and v are read as zero.
    adam_update(
        p: &mut [T], g: &[T], m: &mut [T], v: &mut [T], c: [T; 5], flush: bool
    )
);

dispatch!(
    /// out = Σ x², summed in 64 interleaved lanes (enough independent chains to keep both FMA
    /// ports busy in f32) then pairwise.
    sum_squares(x: &[T], out: &mut T)
);

/// The kernel bodies. `FMA` selects fused multiply–add, which is only fast (rather than a
/// library call) where the FMA feature is enabled; everything is `inline(always)` so it is
/// compiled with the features of the dispatching function.
mod imp {
    use super::{BLOCK, LANES};
    use crate::scalar::TANH_BLOCK;
    use crate::{cst, Activation, Scalar};

    /// `c` = [β1, β2, step size, √bias2, ε]; one pass, vectorised over the four slices. The
    /// four variants (flush or not, √bias2 = 1 or not) are separate loops.
    #[inline(always)]
    pub(super) fn adam_update<T: Scalar, const FMA: bool>(
        p: &mut [T],
        g: &[T],
        m: &mut [T],
        v: &mut [T],
        c: [T; 5],
        flush: bool,
    ) {
        // x / 1 = x exactly, so the division by √bias2 can go once it has rounded to 1.
        match (flush, c[3] == T::one()) {
            (false, false) => adam_loop::<T, false, false>(p, g, m, v, c),
            (false, true) => adam_loop::<T, false, true>(p, g, m, v, c),
            (true, false) => adam_loop::<T, true, false>(p, g, m, v, c),
            (true, true) => adam_loop::<T, true, true>(p, g, m, v, c),
        }
    }

    #[inline(always)]
    fn adam_loop<T: Scalar, const FLUSH: bool, const UNBIASED: bool>(
        p: &mut [T],
        g: &[T],
        m: &mut [T],
        v: &mut [T],
        c: [T; 5],
    ) {
        let [b1, b2, step, b2s, eps] = c;
        let (ob1, ob2) = (T::one() - b1, T::one() - b2);
        let tiny = T::min_positive_value();
        // a select rather than a branch, so the loop stays vectorised
        let read = |x: T| {
            if FLUSH && x.abs() < tiny {
                T::zero()
            } else {
                x
            }
        };
        let n = p.len();
        let (g, m, v) = (&g[..n], &mut m[..n], &mut v[..n]);
        for i in 0..n {
            let gi = g[i];
            let mi = b1 * read(m[i]) + ob1 * gi;
            let vi = b2 * read(v[i]) + ob2 * gi * gi;
            m[i] = mi;
            v[i] = vi;
            let s = if UNBIASED { vi.sqrt() } else { vi.sqrt() / b2s };
            p[i] -= step * mi / (s + eps);
        }
    }

    #[inline(always)]
    pub(super) fn sum_squares<T: Scalar, const FMA: bool>(x: &[T], out: &mut T) {
        const W: usize = 64;
        let mut acc = [T::zero(); W];
        let chunks = x.chunks_exact(W);
        let mut tail = T::zero();
        for &v in chunks.remainder() {
            tail = madd::<T, FMA>(v, v, tail);
        }
        for ch in chunks {
            let ch: &[T; W] = ch.try_into().unwrap();
            for k in 0..W {
                acc[k] = madd::<T, FMA>(ch[k], ch[k], acc[k]);
            }
        }
        let mut w = W;
        while w > 1 {
            w /= 2;
            for k in 0..w {
                acc[k] += acc[k + w];
            }
        }
        *out = acc[0] + tail;
    }

    /// The match sits outside the loops so each arm is a plain vectorisable loop. tanh runs in
    /// `T`'s own precision ([`Scalar::tanh_fast`]): eight f32 lanes to a vector, not four.
    #[inline(always)]
    pub(super) fn activate<T: Scalar, const FMA: bool>(act: Activation, z: &mut [T]) {
        match act {
            Activation::Tanh => tanh_all(z, None),
            // Written so NaN passes through (as in PyTorch); `max` would turn it into 0.
            Activation::Relu => {
                #[cfg(target_arch = "x86_64")]
                if FMA {
                    if let Some(z) = super::x86::as_f32_mut(z) {
                        // SAFETY: FMA is only set in the AVX2+FMA build.
                        unsafe { super::x86::relu_f32(z) };
                        return;
                    }
                }
                z.iter_mut()
                    .for_each(|v| *v = if *v < T::zero() { T::zero() } else { *v })
            }
            Activation::Identity => {}
            // tanh(q/2) rather than the quotient of exponentials: same function, no overflow
            // of e^{−q} for large negative q.
            Activation::Bipolar => tanh_all(z, Some(cst(0.5))),
        }
    }

    #[inline(always)]
    pub(super) fn bias_activate<T: Scalar, const FMA: bool>(act: Activation, b: &[T], z: &mut [T]) {
        for row in z.chunks_exact_mut(b.len()) {
            row.iter_mut().zip(b).for_each(|(v, &bv)| *v += bv);
            activate::<T, FMA>(act, row);
        }
    }

    /// tanh(scale·z) over `z`, [`TANH_BLOCK`] values at a time through
    /// [`Scalar::tanh_fast_block`] (several vectors in flight), the rest one by one: the
    /// same bits either way.
    #[inline(always)]
    fn tanh_all<T: Scalar>(z: &mut [T], scale: Option<T>) {
        let mut chunks = z.chunks_exact_mut(TANH_BLOCK);
        for ch in &mut chunks {
            let ch: &mut [T; TANH_BLOCK] = ch.try_into().unwrap();
            if let Some(c) = scale {
                ch.iter_mut().for_each(|v| *v *= c);
            }
            T::tanh_fast_block(ch);
        }
        for v in chunks.into_remainder() {
            *v = scale.map_or(*v, |c| *v * c).tanh_fast();
        }
    }

    /// a·b + c
    #[inline(always)]
    fn madd<T: Scalar, const FMA: bool>(a: T, b: T, c: T) -> T {
        if FMA {
            a.mul_add(b, c)
        } else {
            a * b + c
        }
    }

    #[inline(always)]
    fn reduce<T: Scalar>(acc: &[T; LANES]) -> T {
        ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]))
    }

    /// acc[k] += a[k]·b[k] over one chunk of `LANES`.
    #[inline(always)]
    fn lanes_madd<T: Scalar, const FMA: bool>(acc: &mut [T; LANES], a: &[T], b: &[T]) {
        let (a, b): (&[T; LANES], &[T; LANES]) = (a.try_into().unwrap(), b.try_into().unwrap());
        for k in 0..LANES {
            acc[k] = madd::<T, FMA>(a[k], b[k], acc[k]);
        }
    }

    #[inline(always)]
    pub(super) fn dot<T: Scalar, const FMA: bool>(a: &[T], b: &[T]) -> T {
        let mut acc = [T::zero(); LANES];
        let (ca, cb) = (a.chunks_exact(LANES), b.chunks_exact(LANES));
        let mut tail = T::zero();
        for (&x, &y) in ca.remainder().iter().zip(cb.remainder()) {
            tail = madd::<T, FMA>(x, y, tail);
        }
        for (x, y) in ca.zip(cb) {
            lanes_madd::<T, FMA>(&mut acc, x, y);
        }
        tail + reduce(&acc)
    }

    /// One weight row against four samples packed as `xp[i · BLOCK + s] = x_s[i]`, each sample
    /// summed exactly as [`dot`] would. The interleaved layout makes the four samples one SIMD
    /// vector, so the compiler vectorises across samples with plain loads (with four separate
    /// rows it shuffles them together element by element instead).
    #[inline(always)]
    fn dot4<T: Scalar, const FMA: bool>(w: &[T], xp: &[T]) -> [T; BLOCK] {
        let mut acc = [[T::zero(); BLOCK]; LANES];
        let mut tail = [T::zero(); BLOCK];
        let (cw, cx) = (w.chunks_exact(LANES), xp.chunks_exact(LANES * BLOCK));
        for (&wj, xj) in cw
            .remainder()
            .iter()
            .zip(cx.remainder().chunks_exact(BLOCK))
        {
            for s in 0..BLOCK {
                tail[s] = madd::<T, FMA>(wj, xj[s], tail[s]);
            }
        }
        for (wc, xc) in cw.zip(cx) {
            for k in 0..LANES {
                for s in 0..BLOCK {
                    acc[k][s] = madd::<T, FMA>(wc[k], xc[k * BLOCK + s], acc[k][s]);
                }
            }
        }
        std::array::from_fn(|s| tail[s] + reduce(&std::array::from_fn(|k| acc[k][s])))
    }

    /// [`dot`] of one weight row with four samples at once, each summed exactly as `dot`
    /// sums it (the same lanes, tail and reduction), in four independent chains.
    #[inline(always)]
    fn dot_x4<T: Scalar, const FMA: bool>(w: &[T], xs: [&[T]; BLOCK]) -> [T; BLOCK] {
        let mut acc = [[T::zero(); LANES]; BLOCK];
        let mut tail = [T::zero(); BLOCK];
        let cw = w.chunks_exact(LANES);
        let full = w.len() - cw.remainder().len();
        for (j, &wj) in cw.remainder().iter().enumerate() {
            for s in 0..BLOCK {
                tail[s] = madd::<T, FMA>(wj, xs[s][full + j], tail[s]);
            }
        }
        for (c, wc) in cw.enumerate() {
            for s in 0..BLOCK {
                lanes_madd::<T, FMA>(&mut acc[s], wc, &xs[s][c * LANES..(c + 1) * LANES]);
            }
        }
        std::array::from_fn(|s| tail[s] + reduce(&acc[s]))
    }

    /// z[s, o] = b[o] + (Σ_i wt[i, o] x[s, i] + 0) for N < LANES inputs, `wt` the weight
    /// transposed [N, n_out]: what `dot` computes for so few inputs (its tail chain from zero
    /// plus the empty lanes' zero). Outputs in blocks of OB whose N weight vectors stay in
    /// registers over the whole batch, where a pass over all outputs per input stored and
    /// reloaded each partial sum.
    #[inline(always)]
    fn thin<T: Scalar, const FMA: bool, const N: usize>(
        wt: &[T],
        b: &[T],
        x: &[T],
        batch: usize,
        z: &mut [T],
    ) {
        const OB: usize = 16;
        let n_out = b.len();
        let mut o = 0;
        while o < n_out {
            let ob = OB.min(n_out - o);
            if ob == OB {
                let wb: [[T; OB]; N] =
                    std::array::from_fn(|i| wt[i * n_out + o..][..OB].try_into().unwrap());
                let bb: &[T; OB] = b[o..o + OB].try_into().unwrap();
                for (xs, zs) in x.chunks_exact(N).zip(z.chunks_exact_mut(n_out)).take(batch) {
                    let mut acc = [T::zero(); OB];
                    for (wi, &xi) in wb.iter().zip(xs) {
                        for (a, &wio) in acc.iter_mut().zip(wi) {
                            *a = madd::<T, FMA>(wio, xi, *a);
                        }
                    }
                    for ((zo, a), &bo) in zs[o..o + OB].iter_mut().zip(acc).zip(bb) {
                        *zo = bo + (a + T::zero());
                    }
                }
            } else {
                for (xs, zs) in x.chunks_exact(N).zip(z.chunks_exact_mut(n_out)).take(batch) {
                    for (j, zo) in zs[o..o + ob].iter_mut().enumerate() {
                        let mut a = T::zero();
                        for (i, &xi) in xs.iter().enumerate() {
                            a = madd::<T, FMA>(wt[i * n_out + o + j], xi, a);
                        }
                        *zo = b[o + j] + (a + T::zero());
                    }
                }
            }
            o += ob;
        }
    }

    /// The four consecutive `width`-long rows of `m` starting at row `s`.
    #[inline(always)]
    fn rows4<T>(m: &[T], s: usize, width: usize) -> [&[T]; BLOCK] {
        std::array::from_fn(|k| &m[(s + k) * width..(s + k + 1) * width])
    }

    #[inline(always)]
    pub(super) fn linear_forward<T: Scalar, const FMA: bool>(
        w: &[T],
        b: &[T],
        x: &[T],
        n_in: usize,
        batch: usize,
        z: &mut [T],
        pack: &mut [T],
    ) {
        let n_out = b.len();
        #[cfg(target_arch = "x86_64")]
        if FMA && batch == 1 {
            if let (Some(w), Some(b), Some(x), Some(z)) = (
                super::x86::as_f32(w),
                super::x86::as_f32(b),
                super::x86::as_f32(x),
                super::x86::as_f32_mut(z),
            ) {
                // SAFETY: FMA is only set in the AVX2+FMA build, which runs on CPUs with both.
                let done = unsafe { super::x86::linear1_f32(w, b, &x[..n_in], n_in, z) };
                for o in done..n_out {
                    z[o] = b[o] + dot::<f32, FMA>(&w[o * n_in..(o + 1) * n_in], &x[..n_in]);
                }
                return;
            }
        }
        if n_in < LANES && batch >= 2 * BLOCK {
            // Fewer inputs than lanes: `dot` and `dot4` reduce to their remainder, one madd
            // chain over the inputs from zero, plus the +0 of the empty lanes. The same
            // arithmetic over all outputs at once, with w transposed (a critic's 4-input first
            // layer was a sixth of a landscape grid, one dot4 of four products per output); from
            // a few samples on, where the transpose pays
            let wt = &mut pack[..n_in * n_out];
            for (o, wo) in w.chunks_exact(n_in).enumerate() {
                for (i, &v) in wo.iter().enumerate() {
                    wt[i * n_out + o] = v;
                }
            }
            match n_in {
                1 => thin::<T, FMA, 1>(wt, b, x, batch, z),
                2 => thin::<T, FMA, 2>(wt, b, x, batch, z),
                3 => thin::<T, FMA, 3>(wt, b, x, batch, z),
                4 => thin::<T, FMA, 4>(wt, b, x, batch, z),
                5 => thin::<T, FMA, 5>(wt, b, x, batch, z),
                6 => thin::<T, FMA, 6>(wt, b, x, batch, z),
                _ => thin::<T, FMA, 7>(wt, b, x, batch, z),
            }
            return;
        }
        // Packing four samples costs as much as a row's dot products with them, so with
        // fewer outputs than that (a critic's value head) the samples take `dot_x4` unpacked:
        // four independent chains where one sample at a time waited on its own.
        let full = batch / BLOCK * BLOCK;
        let pack = &mut pack[..BLOCK * n_in];
        for s in (0..full).step_by(BLOCK) {
            let xs = rows4(x, s, n_in);
            if n_out >= BLOCK {
                for (k, xk) in xs.into_iter().enumerate() {
                    for (i, &v) in xk.iter().enumerate() {
                        pack[i * BLOCK + k] = v;
                    }
                }
            }
            for (o, (wr, &bo)) in w.chunks_exact(n_in).zip(b).enumerate() {
                let d = if n_out < BLOCK {
                    dot_x4::<T, FMA>(wr, xs)
                } else {
                    dot4::<T, FMA>(wr, pack)
                };
                for k in 0..BLOCK {
                    z[(s + k) * n_out + o] = bo + d[k];
                }
            }
        }
        for s in full..batch {
            let xs = &x[s * n_in..(s + 1) * n_in];
            let zs = &mut z[s * n_out..(s + 1) * n_out];
            for ((zo, wr), &bo) in zs.iter_mut().zip(w.chunks_exact(n_in)).zip(b) {
                *zo = bo + dot::<T, FMA>(wr, xs);
            }
        }
    }

    /// Tile of [`gemm`]: 4 × 8 accumulators (eight AVX registers in f64) ...
    const MR: usize = 4;
    const NR: usize = 8;
    /// ... over slices of the depth small enough for the operands' tiles to stay in cache.
    const KC: usize = 128;

    /// A read-only matrix view: element (k, r) at `data[k · ld_k + r · ld_r]`.
    #[derive(Clone, Copy)]
    struct View<'a, T> {
        data: &'a [T],
        ld_k: usize,
        ld_r: usize,
    }

    /// c[r · ldc + j] += Σ_k a(k, r) · b(k, j) for r < rows, j < cols, k < depth, with `b`
    /// contiguous along j. Whole groups of MR rows run in register tiles, leftover rows as row
    /// updates; both add the k terms one by one onto c's value, so which path an element takes
    /// (and hence the batch size) does not change its bits.
    #[inline(always)]
    fn gemm<T: Scalar, const FMA: bool>(
        a: View<T>,
        b: View<T>,
        c: &mut [T],
        ldc: usize,
        depth: usize,
        rows: usize,
        cols: usize,
    ) {
        debug_assert_eq!(b.ld_r, 1, "gemm needs b contiguous along j");
        // Below MR terms a register tile costs more to load and store than it saves.
        let full_r = if depth >= MR { rows / MR * MR } else { 0 };
        if full_r > 0 {
            gemm_tiles::<T, FMA>(a, b, c, ldc, depth, full_r, cols);
        }
        for r in full_r..rows {
            let c_row = &mut c[r * ldc..r * ldc + cols];
            for k in 0..depth {
                let ak = a.data[k * a.ld_k + r * a.ld_r];
                for (cj, &bj) in c_row.iter_mut().zip(&b.data[k * b.ld_k..][..cols]) {
                    *cj = madd::<T, FMA>(ak, bj, *cj);
                }
            }
        }
    }

    /// The register-tiled part of [`gemm`], `rows` a multiple of MR.
    #[inline(always)]
    fn gemm_tiles<T: Scalar, const FMA: bool>(
        a: View<T>,
        b: View<T>,
        c: &mut [T],
        ldc: usize,
        depth: usize,
        rows: usize,
        cols: usize,
    ) {
        let mut panel = [[T::zero(); MR]; KC];
        for k0 in (0..depth).step_by(KC) {
            let ks = k0..depth.min(k0 + KC);
            for r0 in (0..rows).step_by(MR) {
                // a's MR rows of this depth slice, copied once for all column tiles so the
                // inner loop reads them contiguously and without index checks.
                for (p, k) in panel.iter_mut().zip(ks.clone()) {
                    *p = std::array::from_fn(|r| a.data[k * a.ld_k + (r0 + r) * a.ld_r]);
                }
                let panel = &panel[..ks.len()];
                for j0 in (0..cols).step_by(NR) {
                    let width = NR.min(cols - j0);
                    let mut acc = [[T::zero(); NR]; MR];
                    for (r, acc_r) in acc.iter_mut().enumerate() {
                        acc_r[..width].copy_from_slice(&c[(r0 + r) * ldc + j0..][..width]);
                    }
                    let b_rows = b.data[k0 * b.ld_k + j0..].chunks(b.ld_k);
                    if width == NR {
                        for (ak, b_row) in panel.iter().zip(b_rows) {
                            let bk: &[T; NR] = b_row[..NR].try_into().unwrap();
                            for (acc_r, &akr) in acc.iter_mut().zip(ak) {
                                for j in 0..NR {
                                    acc_r[j] = madd::<T, FMA>(akr, bk[j], acc_r[j]);
                                }
                            }
                        }
                    } else {
                        for (ak, b_row) in panel.iter().zip(b_rows) {
                            for (acc_r, &akr) in acc.iter_mut().zip(ak) {
                                for (x, &bj) in acc_r.iter_mut().zip(&b_row[..width]) {
                                    *x = madd::<T, FMA>(akr, bj, *x);
                                }
                            }
                        }
                    }
                    for (r, acc_r) in acc.iter().enumerate() {
                        c[(r0 + r) * ldc + j0..][..width].copy_from_slice(&acc_r[..width]);
                    }
                }
            }
        }
    }

    #[inline(always)]
    pub(super) fn accumulate_param_grad<T: Scalar, const FMA: bool>(
        x: &[T],
        delta: &[T],
        n_in: usize,
        batch: usize,
        gw: &mut [T],
        gb: &mut [T],
    ) {
        let n_out = gb.len();
        // gw[o, i] += Σ_s delta(s, o) · x(s, i): depth runs over the samples.
        let a = View {
            data: delta,
            ld_k: n_out,
            ld_r: 1,
        };
        let b = View {
            data: x,
            ld_k: n_in,
            ld_r: 1,
        };
        gemm::<T, FMA>(a, b, gw, n_in, batch, n_out, n_in);
        for d in delta[..batch * n_out].chunks_exact(n_out) {
            for (g, &dv) in gb.iter_mut().zip(d) {
                *g += dv;
            }
        }
    }

    #[inline(always)]
    pub(super) fn param_grad1<T: Scalar, const FMA: bool>(
        x: &[T],
        delta: &[T],
        n_in: usize,
        gw: &mut [T],
        gb: &mut [T],
    ) {
        let n_out = gb.len();
        // madd onto +0 and +0 + d, exactly what accumulating onto a zeroed gradient computes
        for (gw_o, &d) in gw.chunks_exact_mut(n_in).zip(&delta[..n_out]) {
            for (g, &xi) in gw_o.iter_mut().zip(&x[..n_in]) {
                *g = madd::<T, FMA>(d, xi, T::zero());
            }
        }
        for (g, &d) in gb.iter_mut().zip(&delta[..n_out]) {
            *g = T::zero() + d;
        }
    }

    #[inline(always)]
    pub(super) fn backprop_input<T: Scalar, const FMA: bool>(
        w: &[T],
        delta: &[T],
        n_in: usize,
        n_out: usize,
        batch: usize,
        dx: &mut [T],
    ) {
        if batch == 1 {
            // 32 inputs at a time held in registers over all outputs, summed from 0 over o in
            // order, as the tiles below sum them
            const W: usize = 32;
            for i0 in (0..n_in).step_by(W) {
                let width = W.min(n_in - i0);
                let mut acc = [T::zero(); W];
                if width == W {
                    for (o, &d) in delta[..n_out].iter().enumerate() {
                        let wr: &[T; W] = w[o * n_in + i0..][..W].try_into().unwrap();
                        for j in 0..W {
                            acc[j] = madd::<T, FMA>(d, wr[j], acc[j]);
                        }
                    }
                } else {
                    for (o, &d) in delta[..n_out].iter().enumerate() {
                        let wr = &w[o * n_in + i0..][..width];
                        for (a, &wj) in acc.iter_mut().zip(wr) {
                            *a = madd::<T, FMA>(d, wj, *a);
                        }
                    }
                }
                dx[i0..i0 + width].copy_from_slice(&acc[..width]);
            }
            return;
        }
        dx[..batch * n_in].fill(T::zero());
        // dx[s, i] = Σ_o delta(s, o) · w(o, i): depth runs over the layer's outputs.
        let a = View {
            data: delta,
            ld_k: 1,
            ld_r: n_out,
        };
        let b = View {
            data: w,
            ld_k: n_in,
            ld_r: 1,
        };
        gemm::<T, FMA>(a, b, dx, n_in, n_out, batch, n_in);
    }
}

/// Hand-vectorised single-sample kernels for f32 with AVX2 and FMA, where the compiler's own
/// vectorisation of [`imp`]'s dot products falls short (one row at a time, lanes shuffled apart).
/// Each output is summed exactly as `imp::dot` sums it — the same fused multiply–adds into the
/// same eight lanes, the same reduction tree, the tail first — so results do not change, bit
/// for bit, and a sample's output still does not depend on its batch.
#[cfg(target_arch = "x86_64")]
mod x86 {
    use std::any::TypeId;
    use std::arch::x86_64::*;

    pub(super) fn as_f32<T: 'static>(s: &[T]) -> Option<&[f32]> {
        // SAFETY: T is f32, checked by its type id.
        (TypeId::of::<T>() == TypeId::of::<f32>())
            .then(|| unsafe { std::slice::from_raw_parts(s.as_ptr().cast::<f32>(), s.len()) })
    }

    pub(super) fn as_f32_mut<T: 'static>(s: &mut [T]) -> Option<&mut [f32]> {
        // SAFETY: as in `as_f32`.
        (TypeId::of::<T>() == TypeId::of::<f32>()).then(|| unsafe {
            std::slice::from_raw_parts_mut(s.as_mut_ptr().cast::<f32>(), s.len())
        })
    }

    /// z ← (z < 0 ? 0 : z) in place, as `imp::activate` computes it (NaN and −0 kept):
    /// `max_ps(0, z)` returns its second operand when either is NaN or both are zero, which is
    /// exactly that select. Written out because the compiler turned the select on a value
    /// stored back into masked stores, which AMD Zen runs at a fraction of the speed.
    ///
    /// # Safety
    /// The CPU must have AVX2.
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn relu_f32(z: &mut [f32]) {
        let zero = _mm256_setzero_ps();
        let mut chunks = z.chunks_exact_mut(8);
        for c in &mut chunks {
            let v = _mm256_loadu_ps(c.as_ptr());
            _mm256_storeu_ps(c.as_mut_ptr(), _mm256_max_ps(zero, v));
        }
        for v in chunks.into_remainder() {
            *v = if *v < 0.0 { 0.0 } else { *v };
        }
    }

    /// z[o] = b[o] + w[o, :]·x for the outputs in blocks of eight rows (one AVX vector of eight
    /// lanes per row, eight rows in flight); returns how many outputs it wrote (the rest are
    /// the caller's).
    ///
    /// # Safety
    /// The CPU must have AVX2 and FMA.
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn linear1_f32(
        w: &[f32],
        b: &[f32],
        x: &[f32],
        n_in: usize,
        z: &mut [f32],
    ) -> usize {
        let n_out = b.len().min(z.len());
        assert!(w.len() >= n_out * n_in && x.len() >= n_in);
        let chunks = n_in / 8;
        let rem = chunks * 8;
        let blocks = n_out / 8;
        // row r of the block sits at lane ORDER[r] of the reduction's result
        let order = _mm256_setr_epi32(0, 4, 1, 5, 2, 6, 3, 7);
        for blk in 0..blocks {
            let o = blk * 8;
            let row = |r: usize| w.as_ptr().add((o + r) * n_in);
            let mut acc = [_mm256_setzero_ps(); 8];
            for c in 0..chunks {
                let xv = _mm256_loadu_ps(x.as_ptr().add(c * 8));
                for (r, a) in acc.iter_mut().enumerate() {
                    *a = _mm256_fmadd_ps(_mm256_loadu_ps(row(r).add(c * 8)), xv, *a);
                }
            }
            // plain index loops: an iterator chain here was left as out-of-line calls per element
            let mut tail = [0.0f32; 8];
            for (r, t) in tail.iter_mut().enumerate() {
                let wr = row(r);
                for i in rem..n_in {
                    *t = (*wr.add(i)).mul_add(*x.get_unchecked(i), *t);
                }
            }
            // per row: s_k = a_k + a_{k+4}, then (s0 + s1) + (s2 + s3), as `imp::reduce`
            let half = |a: __m256, b: __m256| {
                _mm256_add_ps(
                    _mm256_permute2f128_ps::<0x20>(a, b),
                    _mm256_permute2f128_ps::<0x31>(a, b),
                )
            };
            let s01 = half(acc[0], acc[1]);
            let s23 = half(acc[2], acc[3]);
            let s45 = half(acc[4], acc[5]);
            let s67 = half(acc[6], acc[7]);
            let red = _mm256_hadd_ps(_mm256_hadd_ps(s01, s23), _mm256_hadd_ps(s45, s67));
            let red = _mm256_permutevar8x32_ps(red, order);
            let tail = _mm256_loadu_ps(tail.as_ptr());
            let bias = _mm256_loadu_ps(b.as_ptr().add(o));
            let out = _mm256_add_ps(bias, _mm256_add_ps(tail, red));
            _mm256_storeu_ps(z.as_mut_ptr().add(o), out);
        }
        blocks * 8
    }
}
