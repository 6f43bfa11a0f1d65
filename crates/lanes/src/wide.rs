//! [`F64s<N>`]: `N` f64 lanes as a plain array. Every operation is a loop over the
//! lanes that the compiler turns into vector instructions of whatever width the
//! calling function was compiled for (see [`crate::dispatch`]).

// Index loops over the lanes are the form the compiler vectorizes.
#![allow(clippy::needless_range_loop)]

use std::ops::{Add, BitAnd, BitOr, Div, Mul, Neg, Not, Sub};

use crate::lane::{Lane, Mask};

/// `N` f64 lanes.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(64))]
pub struct F64s<const N: usize>(pub [f64; N]);

/// `N` truth values, each all ones or all zeros, as vector comparisons give them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(C, align(64))]
pub struct M64s<const N: usize>(pub [u64; N]);

/// `f(a[i])` for every lane.
#[inline(always)]
fn map<const N: usize>(a: [f64; N], f: impl Fn(f64) -> f64) -> F64s<N> {
    let mut out = [0.0; N];
    for i in 0..N {
        out[i] = f(a[i]);
    }
    F64s(out)
}

/// `f(a[i], b[i])` for every lane.
#[inline(always)]
fn zip<const N: usize>(a: [f64; N], b: [f64; N], f: impl Fn(f64, f64) -> f64) -> F64s<N> {
    let mut out = [0.0; N];
    for i in 0..N {
        out[i] = f(a[i], b[i]);
    }
    F64s(out)
}

/// The mask of `f(a[i], b[i])`.
#[inline(always)]
fn compare<const N: usize>(a: [f64; N], b: [f64; N], f: impl Fn(f64, f64) -> bool) -> M64s<N> {
    let mut out = [0u64; N];
    for i in 0..N {
        out[i] = if f(a[i], b[i]) { u64::MAX } else { 0 };
    }
    M64s(out)
}

macro_rules! binary {
    ($trait:ident, $method:ident, $op:tt) => {
        impl<const N: usize> $trait for F64s<N> {
            type Output = F64s<N>;
            #[inline(always)]
            fn $method(self, rhs: F64s<N>) -> F64s<N> {
                zip(self.0, rhs.0, |a, b| a $op b)
            }
        }
    };
}
binary!(Add, add, +);

macro_rules! with_scalar {
    ($trait:ident, $method:ident, $op:tt) => {
        impl<const N: usize> $trait<f64> for F64s<N> {
            type Output = F64s<N>;
            #[inline(always)]
            fn $method(self, rhs: f64) -> F64s<N> {
                map(self.0, |a| a $op rhs)
            }
        }
    };
}
with_scalar!(Add, add, +);
with_scalar!(Sub, sub, -);
with_scalar!(Mul, mul, *);
with_scalar!(Div, div, /);
binary!(Sub, sub, -);
binary!(Mul, mul, *);
binary!(Div, div, /);

impl<const N: usize> Neg for F64s<N> {
    type Output = F64s<N>;
    #[inline(always)]
    fn neg(self) -> F64s<N> {
        map(self.0, |a| -a)
    }
}

/// `1.5 · 2⁵²`: adding it to an integer-valued `k` with `|k| < 2⁵¹` puts `k` in the
/// low mantissa bits.
const INTEGER_SHIFT: f64 = 6_755_399_441_055_744.0;

/// `2^k` from its bits: `k + 1023` in the exponent field.
#[inline(always)]
pub(crate) fn exp2_int_bits(k: f64) -> f64 {
    f64::from_bits((k + (INTEGER_SHIFT + 1023.0)).to_bits() << 52)
}

/// `(m, e)` with `x = m · 2^e` and `m` in `[1, 2)`, from the bits of a positive normal x.
#[inline(always)]
pub(crate) fn split_exponent_bits(x: f64) -> (f64, f64) {
    const MANTISSA: u64 = (1 << 52) - 1;
    const ONE: u64 = 0x3FF0_0000_0000_0000;
    const TWO_POW_52: u64 = 0x4330_0000_0000_0000;
    let bits = x.to_bits();
    let m = f64::from_bits((bits & MANTISSA) | ONE);
    let biased = f64::from_bits(TWO_POW_52 | ((bits >> 52) & 0x7FF)) - 4_503_599_627_370_496.0;
    (m, biased - 1023.0)
}

impl<const N: usize> Lane for F64s<N> {
    const WIDTH: usize = N;
    type Mask = M64s<N>;

    #[inline(always)]
    fn splat(x: f64) -> F64s<N> {
        F64s([x; N])
    }
    #[inline(always)]
    fn from_fn(mut f: impl FnMut(usize) -> f64) -> F64s<N> {
        let mut out = [0.0; N];
        for (i, v) in out.iter_mut().enumerate() {
            *v = f(i);
        }
        F64s(out)
    }
    #[inline(always)]
    fn get(self, i: usize) -> f64 {
        self.0[i]
    }
    #[inline(always)]
    fn set(&mut self, i: usize, x: f64) {
        self.0[i] = x;
    }
    #[inline(always)]
    fn sqrt(self) -> F64s<N> {
        map(self.0, f64::sqrt)
    }
    #[inline(always)]
    fn abs(self) -> F64s<N> {
        map(self.0, f64::abs)
    }
    #[inline(always)]
    fn round_to_f32(self) -> F64s<N> {
        map(self.0, |a| f64::from(a as f32))
    }
    #[inline(always)]
    fn lt(self, other: F64s<N>) -> M64s<N> {
        compare(self.0, other.0, |a, b| a < b)
    }
    #[inline(always)]
    fn le(self, other: F64s<N>) -> M64s<N> {
        compare(self.0, other.0, |a, b| a <= b)
    }
    #[inline(always)]
    fn gt(self, other: F64s<N>) -> M64s<N> {
        compare(self.0, other.0, |a, b| a > b)
    }
    #[inline(always)]
    fn ge(self, other: F64s<N>) -> M64s<N> {
        compare(self.0, other.0, |a, b| a >= b)
    }
    #[inline(always)]
    fn eq(self, other: F64s<N>) -> M64s<N> {
        compare(self.0, other.0, |a, b| a == b)
    }
    #[inline(always)]
    fn select(mask: M64s<N>, if_true: F64s<N>, if_false: F64s<N>) -> F64s<N> {
        let mut out = [0.0; N];
        for i in 0..N {
            let bits =
                (if_true.0[i].to_bits() & mask.0[i]) | (if_false.0[i].to_bits() & !mask.0[i]);
            out[i] = f64::from_bits(bits);
        }
        F64s(out)
    }
    #[inline(always)]
    fn exp2_int(k: F64s<N>) -> F64s<N> {
        map(k.0, exp2_int_bits)
    }
    #[inline(always)]
    fn split_exponent(self) -> (F64s<N>, F64s<N>) {
        let (mut m, mut e) = ([0.0; N], [0.0; N]);
        for i in 0..N {
            (m[i], e[i]) = split_exponent_bits(self.0[i]);
        }
        (F64s(m), F64s(e))
    }
}

macro_rules! bitwise {
    ($trait:ident, $method:ident, $op:tt) => {
        impl<const N: usize> $trait for M64s<N> {
            type Output = M64s<N>;
            #[inline(always)]
            fn $method(self, rhs: M64s<N>) -> M64s<N> {
                let mut out = [0u64; N];
                for i in 0..N {
                    out[i] = self.0[i] $op rhs.0[i];
                }
                M64s(out)
            }
        }
    };
}
bitwise!(BitAnd, bitand, &);
bitwise!(BitOr, bitor, |);

impl<const N: usize> Not for M64s<N> {
    type Output = M64s<N>;
    #[inline(always)]
    fn not(self) -> M64s<N> {
        let mut out = [0u64; N];
        for i in 0..N {
            out[i] = !self.0[i];
        }
        M64s(out)
    }
}

impl<const N: usize> Mask for M64s<N> {
    #[inline(always)]
    fn splat(b: bool) -> M64s<N> {
        M64s([if b { u64::MAX } else { 0 }; N])
    }
    #[inline(always)]
    fn from_fn(mut f: impl FnMut(usize) -> bool) -> M64s<N> {
        let mut out = [0u64; N];
        for (i, v) in out.iter_mut().enumerate() {
            *v = if f(i) { u64::MAX } else { 0 };
        }
        M64s(out)
    }
    #[inline(always)]
    fn get(self, i: usize) -> bool {
        self.0[i] != 0
    }
    #[inline(always)]
    fn any(self) -> bool {
        self.0.iter().fold(0, |acc, &m| acc | m) != 0
    }
    #[inline(always)]
    fn all(self) -> bool {
        self.0.iter().fold(u64::MAX, |acc, &m| acc & m) != 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exponent_bits_build_and_split_powers_of_two() {
        for k in [-1022, -537, -1, 0, 1, 52, 1023] {
            let expected = 2f64.powi(k);
            assert_eq!(exp2_int_bits(f64::from(k)), expected, "2^{k}");
            assert_eq!(split_exponent_bits(expected), (1.0, f64::from(k)));
        }
        assert_eq!(split_exponent_bits(3.0), (1.5, 1.0));
        assert_eq!(split_exponent_bits(0.75), (1.5, -1.0));
    }

    #[test]
    fn selects_compares_and_masks_work_lane_by_lane() {
        let a = F64s([1.0, 2.0, f64::NAN, -0.0]);
        let b = F64s([2.0, 2.0, 0.0, 0.0]);
        assert_eq!(a.lt(b), M64s([u64::MAX, 0, 0, 0]));
        assert_eq!(a.le(b), M64s([u64::MAX, u64::MAX, 0, u64::MAX]));
        let chosen = F64s::select(a.lt(b), a, b);
        assert_eq!(chosen.0, [1.0, 2.0, 0.0, 0.0]);
        assert!(a.lt(b).any() && !a.lt(b).all() && !(a.gt(b)).any());
        assert!((!a.lt(b) | a.lt(b)).all());
        let clamped = F64s([-3.0, 0.5, 3.0, f64::NAN]).clamp(F64s::splat(-1.0), F64s::splat(1.0));
        assert_eq!(&clamped.0[..3], &[-1.0, 0.5, 1.0]);
        assert!(
            clamped.0[3].is_nan(),
            "NaN stays NaN, as f64::clamp keeps it"
        );
    }
}
