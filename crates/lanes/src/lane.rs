//! The [`Lane`] and [`Mask`] traits, and the lane of width 1: `f64` and `bool`.

use std::ops::{Add, BitAnd, BitOr, Div, Mul, Neg, Not, Sub};

/// The sign bit of an f64.
pub(crate) const SIGN_BIT: u64 = 1 << 63;
/// The mantissa bits of an f64.
pub(crate) const MANTISSA: u64 = (1 << 52) - 1;
/// The bits of 1.0.
pub(crate) const ONE_BITS: u64 = 0x3FF0_0000_0000_0000;
/// `2⁵²`, and its bits: an integer `e < 2⁵²` or-ed into its mantissa gives `2⁵² + e`.
pub(crate) const TWO_POW_52: f64 = 4_503_599_627_370_496.0;
pub(crate) const TWO_POW_52_BITS: u64 = 0x4330_0000_0000_0000;
/// `1.5 · 2⁵² + 1023`: added to an integer-valued `k` with `|k| < 2⁵¹`, it leaves
/// `k + 1023` in the low mantissa bits, which shifted up by 52 is the exponent of `2^k`.
pub(crate) const EXPONENT_BIAS_SHIFT: f64 = 6_755_399_441_055_744.0 + 1023.0;

/// `WIDTH` f64 values that every operation treats one by one, each exactly as the
/// scalar operation would.
///
/// Kernels are generic over `Lane` and written with its operators (also with an f64
/// on the right: `x * 2.0`) and [`crate::math`] only; comparisons give a [`Mask`], and [`Lane::select`] replaces a branch.
pub trait Lane:
    Copy
    + Send
    + Sync
    + 'static
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + Add<f64, Output = Self>
    + Sub<f64, Output = Self>
    + Mul<f64, Output = Self>
    + Div<f64, Output = Self>
{
    /// Values held.
    const WIDTH: usize;
    /// One truth value per lane.
    type Mask: Mask;

    /// Every lane `x`.
    fn splat(x: f64) -> Self;
    /// Lane `i` is `f(i)`.
    fn from_fn(f: impl FnMut(usize) -> f64) -> Self;
    /// Lane `i`'s value.
    fn get(self, i: usize) -> f64;
    /// Lane `i` set to `x`.
    fn set(&mut self, i: usize, x: f64);

    /// The correctly rounded square root (IEEE: the same on every instruction set).
    fn sqrt(self) -> Self;
    /// `|x|` (clears the sign bit).
    fn abs(self) -> Self;
    /// Rounded to the nearest f32 and back: what float32 arithmetic stores.
    fn round_to_f32(self) -> Self;
    /// The bits of `self` and-ed with `mask` (fdlibm's `SET_LOW_WORD(x, 0)` is
    /// `and_bits(0xFFFF_FFFF_0000_0000)`).
    fn and_bits(self, mask: u64) -> Self;
    /// Whether the sign bit is set: true for −0.0 too, unlike `lt(0)`.
    fn is_sign_negative(self) -> Self::Mask;

    /// `self < other`, lane by lane (false where either is NaN).
    fn lt(self, other: Self) -> Self::Mask;
    /// `self ≤ other`.
    fn le(self, other: Self) -> Self::Mask;
    /// `self > other`.
    fn gt(self, other: Self) -> Self::Mask;
    /// `self ≥ other`.
    fn ge(self, other: Self) -> Self::Mask;
    /// `self == other`.
    fn eq(self, other: Self) -> Self::Mask;
    /// `if_true` where `mask` holds, else `if_false`.
    fn select(mask: Self::Mask, if_true: Self, if_false: Self) -> Self;

    /// `2^k` for integer-valued `k` in `[−1022, 1023]` (built from its bits).
    fn exp2_int(k: Self) -> Self;
    /// `(m, e)` with `x = m · 2^e`, `m` in `[1, 2)`, for positive normal `x`.
    fn split_exponent(self) -> (Self, Self);

    /// `x` limited to `[low, high]` as `f64::clamp` does: `low` if `x < low`, then
    /// `high` if above; NaN stays NaN.
    #[inline(always)]
    fn clamp(self, low: Self, high: Self) -> Self {
        let x = Self::select(self.lt(low), low, self);
        Self::select(x.gt(high), high, x)
    }
}

/// One truth value per lane.
pub trait Mask: Copy + BitAnd<Output = Self> + BitOr<Output = Self> + Not<Output = Self> {
    /// Truth values held: the width of the lanes it masks.
    const WIDTH: usize;
    /// Every lane `b`.
    fn splat(b: bool) -> Self;
    /// Lane `i` is `f(i)`.
    fn from_fn(f: impl FnMut(usize) -> bool) -> Self;
    /// Lane `i`'s value.
    fn get(self, i: usize) -> bool;
    /// Whether any lane holds.
    fn any(self) -> bool;
    /// Whether every lane holds.
    fn all(self) -> bool;
}

impl Lane for f64 {
    const WIDTH: usize = 1;
    type Mask = bool;

    #[inline(always)]
    fn splat(x: f64) -> f64 {
        x
    }
    #[inline(always)]
    fn from_fn(mut f: impl FnMut(usize) -> f64) -> f64 {
        f(0)
    }
    #[inline(always)]
    fn get(self, _: usize) -> f64 {
        self
    }
    #[inline(always)]
    fn set(&mut self, _: usize, x: f64) {
        *self = x;
    }
    #[inline(always)]
    fn sqrt(self) -> f64 {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn abs(self) -> f64 {
        f64::abs(self)
    }
    #[inline(always)]
    fn round_to_f32(self) -> f64 {
        f64::from(self as f32)
    }
    #[inline(always)]
    fn and_bits(self, mask: u64) -> f64 {
        f64::from_bits(self.to_bits() & mask)
    }
    #[inline(always)]
    fn is_sign_negative(self) -> bool {
        f64::is_sign_negative(self)
    }
    #[inline(always)]
    fn lt(self, other: f64) -> bool {
        self < other
    }
    #[inline(always)]
    fn le(self, other: f64) -> bool {
        self <= other
    }
    #[inline(always)]
    fn gt(self, other: f64) -> bool {
        self > other
    }
    #[inline(always)]
    fn ge(self, other: f64) -> bool {
        self >= other
    }
    #[inline(always)]
    fn eq(self, other: f64) -> bool {
        self == other
    }
    #[inline(always)]
    fn select(mask: bool, if_true: f64, if_false: f64) -> f64 {
        if mask { if_true } else { if_false }
    }
    #[inline(always)]
    fn exp2_int(k: f64) -> f64 {
        f64::from_bits((k + EXPONENT_BIAS_SHIFT).to_bits() << 52)
    }
    #[inline(always)]
    fn split_exponent(self) -> (f64, f64) {
        let bits = self.to_bits();
        let m = f64::from_bits((bits & MANTISSA) | ONE_BITS);
        let biased = f64::from_bits(TWO_POW_52_BITS | ((bits >> 52) & 0x7FF)) - TWO_POW_52;
        (m, biased - 1023.0)
    }
}

impl Mask for bool {
    const WIDTH: usize = 1;
    #[inline(always)]
    fn splat(b: bool) -> bool {
        b
    }
    #[inline(always)]
    fn from_fn(mut f: impl FnMut(usize) -> bool) -> bool {
        f(0)
    }
    #[inline(always)]
    fn get(self, _: usize) -> bool {
        self
    }
    #[inline(always)]
    fn any(self) -> bool {
        self
    }
    #[inline(always)]
    fn all(self) -> bool {
        self
    }
}
