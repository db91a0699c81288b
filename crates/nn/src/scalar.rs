//! The floating-point types the networks run in (f32, f64).

/// Floating-point type the networks run in.
pub trait Scalar:
    num_traits::Float
    + num_traits::FromPrimitive
    + std::iter::Sum
    + std::ops::AddAssign
    + std::ops::SubAssign
    + std::ops::MulAssign
    + std::fmt::Debug
    + Default
    + Send
    + Sync
    + 'static
{
    fn from_f64(v: f64) -> Self;
    fn to_f64(self) -> f64;
    /// The activations' tanh in this precision (vectorisable, a few ulp).
    fn tanh_fast(self) -> Self;
    /// [`Scalar::tanh_fast`] on a block, element for element the same bits.
    fn tanh_fast_block(x: &mut [Self; TANH_BLOCK]);
}

/// Values per [`Scalar::tanh_fast_block`] call.
pub(crate) const TANH_BLOCK: usize = 32;

impl Scalar for f64 {
    fn from_f64(v: f64) -> Self {
        v
    }
    fn to_f64(self) -> f64 {
        self
    }
    #[inline(always)]
    fn tanh_fast(self) -> Self {
        crate::tanh::tanh(self)
    }
    #[inline(always)]
    fn tanh_fast_block(x: &mut [Self; TANH_BLOCK]) {
        x.iter_mut().for_each(|v| *v = crate::tanh::tanh(*v));
    }
}

impl Scalar for f32 {
    fn from_f64(v: f64) -> Self {
        v as f32
    }
    fn to_f64(self) -> f64 {
        self as f64
    }
    #[inline(always)]
    fn tanh_fast(self) -> Self {
        crate::tanh::tanh_f32(self)
    }
    #[inline(always)]
    fn tanh_fast_block(x: &mut [Self; TANH_BLOCK]) {
        crate::tanh::tanh_f32_block(x);
    }
}

/// `Scalar::from_f64` without the ambiguity against `FromPrimitive::from_f64`.
#[inline(always)]
pub(crate) fn cst<T: Scalar>(v: f64) -> T {
    <T as Scalar>::from_f64(v)
}
