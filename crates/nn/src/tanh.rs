//! A branch-free f64 tanh that the compiler can vectorise (libm's is a scalar call, and took
//! close to half of a forward pass through tanh nets). Accurate to a few ulp, which the tests
//! check against libm.
//!
//! Cephes' two regimes, both evaluated and one selected so the loop has no branches:
//! |x| < 0.625: x + x·s·P(s)/Q(s), s = x²; otherwise (e − 1)/(e + 1) with e = e^{2|x|} from
//! Cephes' exp (2ⁿ times a Padé form on the reduced argument). |x| is capped at 20, where
//! tanh is 1 to double precision, so 2ⁿ ≤ 2⁵⁸; the cap is a comparison, which NaN passes.

// Cephes' coefficients verbatim, so they can be checked against the source; the digits past
// f64 precision round away.
#![allow(clippy::excessive_precision)]

/// Adding then subtracting 1.5·2⁵² rounds to an integer and leaves it in the low mantissa bits.
const ROUND: f64 = 6755399441055744.0;

#[inline(always)]
pub(crate) fn tanh(x: f64) -> f64 {
    const TP: [f64; 3] = [
        -9.64399179425052238628e-1,
        -9.92877231001918586564e1,
        -1.61468768441708447952e3,
    ];
    const TQ: [f64; 3] = [
        1.12811678491632931402e2,
        2.23548839060100448583e3,
        4.84406305325125486048e3,
    ];
    const EP: [f64; 3] = [
        1.26177193074810590878e-4,
        3.02994407707441961300e-2,
        9.99999999999999999910e-1,
    ];
    const EQ: [f64; 4] = [
        3.00198505138664455042e-6,
        2.52448340349684104192e-3,
        2.27265548208155028766e-1,
        2.00000000000000000009e0,
    ];
    // ln 2 split so n·LN2_HI is exact.
    const LN2_HI: f64 = 6.93145751953125e-1;
    const LN2_LO: f64 = 1.42860682030941723212e-6;

    let ax = x.abs();
    let s = x * x;
    let tp = ((TP[0] * s + TP[1]) * s + TP[2]) * s;
    let tq = ((s + TQ[0]) * s + TQ[1]) * s + TQ[2];

    let y = 2.0 * if ax > 20.0 { 20.0 } else { ax };
    let t = y * std::f64::consts::LOG2_E + ROUND;
    let n = t - ROUND;
    let r = y - n * LN2_HI - n * LN2_LO;
    let rr = r * r;
    let p = r * ((EP[0] * rr + EP[1]) * rr + EP[2]);
    let q = ((EQ[0] * rr + EQ[1]) * rr + EQ[2]) * rr + EQ[3];
    // e = 2ⁿ (q + p)/(q − p); 2ⁿ built from n's bits in t.
    let a = f64::from_bits(t.to_bits().wrapping_add(1023) << 52) * (q + p);
    let b = q - p;
    let big = if x < 0.0 { b - a } else { a - b } / (a + b);

    if ax < 0.625 {
        x + x * (tp / tq)
    } else {
        big
    }
}

/// tanh in f32 for f32 networks, eight lanes to a vector where the f64 version has four:
/// Cephes' tanhf, both regimes evaluated and one selected. |x| < 0.625: x + x·s·P(s), s = x²;
/// otherwise 1 − 2/(e + 1) with e = e^{2|x|} from Cephes' expf (2ⁿ times a degree-5
/// polynomial on the reduced argument), |x| capped at 10, where tanh is 1 in f32. One value
/// is a block of one, so the two cannot round differently.
#[inline(always)]
pub(crate) fn tanh_f32(x: f32) -> f32 {
    let mut v = [x];
    tanh_f32_block(&mut v);
    v[0]
}

/// [`tanh_f32`] on `N` values at once, stage by stage: each stage is a loop over all `N`, which
/// the compiler turns into `N / 8` independent vector operations. One value's chain of ~30 dependent
/// operations otherwise leaves the CPU waiting on latency.
#[inline(always)]
pub(crate) fn tanh_f32_block<const N: usize>(x: &mut [f32; N]) {
    const TP: [f32; 5] = [
        -5.704_988_7e-3,
        2.063_908_9e-2,
        -5.373_971_6e-2,
        1.333_144_2e-1,
        -3.333_328_2e-1,
    ];
    const EP: [f32; 6] = [
        1.987_569_1e-4,
        1.398_199_9e-3,
        8.333_452e-3,
        4.166_579_6e-2,
        1.666_666_5e-1,
        5.000_000_1e-1,
    ];
    // ln 2 split so n·LN2_HI is exact
    const LN2_HI: f32 = 0.693_359_4;
    const LN2_LO: f32 = -2.121_944_4e-4;
    // adding then subtracting 1.5·2²³ rounds to an integer, left in the low mantissa bits
    const ROUND: f32 = 12_582_912.0;
    #[inline(always)]
    fn stage<const N: usize>(f: impl Fn(usize) -> f32) -> [f32; N] {
        std::array::from_fn(f)
    }

    let ax = stage::<N>(|i| x[i].abs());
    let s = stage::<N>(|i| x[i] * x[i]);
    let mut small = stage::<N>(|i| TP[0] * s[i] + TP[1]);
    for c in &TP[2..] {
        small = stage::<N>(|i| small[i] * s[i] + c);
    }
    let small = stage::<N>(|i| small[i] * s[i] * x[i] + x[i]);

    let y = stage::<N>(|i| 2.0 * if ax[i] > 10.0 { 10.0 } else { ax[i] });
    let t = stage::<N>(|i| y[i] * std::f32::consts::LOG2_E + ROUND);
    let r = stage::<N>(|i| {
        let n = t[i] - ROUND;
        y[i] - n * LN2_HI - n * LN2_LO
    });
    let mut p = stage::<N>(|i| EP[0] * r[i] + EP[1]);
    for c in &EP[2..] {
        p = stage::<N>(|i| p[i] * r[i] + c);
    }
    let p = stage::<N>(|i| p[i] * r[i] * r[i] + r[i] + 1.0);
    // e = 2ⁿ·p, 2ⁿ built from n's bits in t (n ≤ 29)
    let e = stage::<N>(|i| {
        f32::from_bits(
            t[i].to_bits()
                .wrapping_sub(ROUND.to_bits())
                .wrapping_add(127)
                << 23,
        ) * p[i]
    });
    let big = stage::<N>(|i| 1.0 - 2.0 / (e[i] + 1.0));
    for i in 0..N {
        let b = if x[i] < 0.0 { -big[i] } else { big[i] };
        x[i] = if ax[i] < 0.625 { small[i] } else { b };
    }
}
