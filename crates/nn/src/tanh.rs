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
