//! [`Pair`]: two lanes stepped as one of twice the width.
//!
//! A step of an environment is a long chain of dependent operations (a sine, then
//! divisions that wait for it), so one vector register per operation leaves most of
//! the core idle while each result waits for the one before. A pair issues every
//! operation twice, on two independent registers, side by side in the instruction
//! stream: the core overlaps the two chains, and each lane still computes exactly
//! what it would alone.

use std::ops::{Add, BitAnd, BitOr, Div, Mul, Neg, Not, Sub};

use crate::{Lane, Mask};

/// Lanes `0..W` in the first half, `W..2W` in the second (`W` the half's width).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Pair<L>(L, L);

impl<L: Lane> Pair<L> {
    /// Each half of `self` and `other` through `f`.
    #[inline(always)]
    fn zip(self, other: Pair<L>, f: impl Fn(L, L) -> L) -> Pair<L> {
        Pair(f(self.0, other.0), f(self.1, other.1))
    }

    /// Each half of `self` through `f`.
    #[inline(always)]
    fn map(self, f: impl Fn(L) -> L) -> Pair<L> {
        Pair(f(self.0), f(self.1))
    }

    /// Each half of `self` compared with `other`'s by `f`.
    #[inline(always)]
    fn compare(self, other: Pair<L>, f: impl Fn(L, L) -> L::Mask) -> Pair<L::Mask> {
        Pair(f(self.0, other.0), f(self.1, other.1))
    }
}

macro_rules! binary_operators {
    ($($trait:ident $method:ident),*) => {$(
        impl<L: Lane> $trait for Pair<L> {
            type Output = Pair<L>;
            #[inline(always)]
            fn $method(self, other: Pair<L>) -> Pair<L> {
                self.zip(other, L::$method)
            }
        }
        impl<L: Lane> $trait<f64> for Pair<L> {
            type Output = Pair<L>;
            #[inline(always)]
            fn $method(self, other: f64) -> Pair<L> {
                self.map(|half| half.$method(other))
            }
        }
    )*};
}

binary_operators!(Add add, Sub sub, Mul mul, Div div);

impl<L: Lane> Neg for Pair<L> {
    type Output = Pair<L>;
    #[inline(always)]
    fn neg(self) -> Pair<L> {
        self.map(L::neg)
    }
}

impl<L: Lane> Lane for Pair<L> {
    const WIDTH: usize = 2 * L::WIDTH;
    type Mask = Pair<L::Mask>;

    #[inline(always)]
    fn splat(x: f64) -> Pair<L> {
        Pair(L::splat(x), L::splat(x))
    }
    #[inline(always)]
    fn from_fn(mut f: impl FnMut(usize) -> f64) -> Pair<L> {
        let low = L::from_fn(&mut f);
        Pair(low, L::from_fn(|i| f(L::WIDTH + i)))
    }
    #[inline(always)]
    fn get(self, i: usize) -> f64 {
        if i < L::WIDTH {
            self.0.get(i)
        } else {
            self.1.get(i - L::WIDTH)
        }
    }
    #[inline(always)]
    fn set(&mut self, i: usize, x: f64) {
        if i < L::WIDTH {
            self.0.set(i, x);
        } else {
            self.1.set(i - L::WIDTH, x);
        }
    }
    #[inline(always)]
    fn sqrt(self) -> Pair<L> {
        self.map(L::sqrt)
    }
    #[inline(always)]
    fn abs(self) -> Pair<L> {
        self.map(L::abs)
    }
    #[inline(always)]
    fn round_to_f32(self) -> Pair<L> {
        self.map(L::round_to_f32)
    }
    #[inline(always)]
    fn and_bits(self, mask: u64) -> Pair<L> {
        self.map(|half| half.and_bits(mask))
    }
    #[inline(always)]
    fn is_sign_negative(self) -> Pair<L::Mask> {
        Pair(self.0.is_sign_negative(), self.1.is_sign_negative())
    }
    #[inline(always)]
    fn lt(self, other: Pair<L>) -> Pair<L::Mask> {
        self.compare(other, L::lt)
    }
    #[inline(always)]
    fn le(self, other: Pair<L>) -> Pair<L::Mask> {
        self.compare(other, L::le)
    }
    #[inline(always)]
    fn gt(self, other: Pair<L>) -> Pair<L::Mask> {
        self.compare(other, L::gt)
    }
    #[inline(always)]
    fn ge(self, other: Pair<L>) -> Pair<L::Mask> {
        self.compare(other, L::ge)
    }
    #[inline(always)]
    fn eq(self, other: Pair<L>) -> Pair<L::Mask> {
        self.compare(other, L::eq)
    }
    #[inline(always)]
    fn select(mask: Pair<L::Mask>, if_true: Pair<L>, if_false: Pair<L>) -> Pair<L> {
        Pair(
            L::select(mask.0, if_true.0, if_false.0),
            L::select(mask.1, if_true.1, if_false.1),
        )
    }
    #[inline(always)]
    fn exp2_int(k: Pair<L>) -> Pair<L> {
        k.map(L::exp2_int)
    }
    #[inline(always)]
    fn split_exponent(self) -> (Pair<L>, Pair<L>) {
        let ((m0, e0), (m1, e1)) = (self.0.split_exponent(), self.1.split_exponent());
        (Pair(m0, m1), Pair(e0, e1))
    }
}

impl<M: Mask> BitAnd for Pair<M> {
    type Output = Pair<M>;
    #[inline(always)]
    fn bitand(self, other: Pair<M>) -> Pair<M> {
        Pair(self.0 & other.0, self.1 & other.1)
    }
}

impl<M: Mask> BitOr for Pair<M> {
    type Output = Pair<M>;
    #[inline(always)]
    fn bitor(self, other: Pair<M>) -> Pair<M> {
        Pair(self.0 | other.0, self.1 | other.1)
    }
}

impl<M: Mask> Not for Pair<M> {
    type Output = Pair<M>;
    #[inline(always)]
    fn not(self) -> Pair<M> {
        Pair(!self.0, !self.1)
    }
}

impl<M: Mask> Mask for Pair<M> {
    const WIDTH: usize = 2 * M::WIDTH;
    #[inline(always)]
    fn splat(b: bool) -> Pair<M> {
        Pair(M::splat(b), M::splat(b))
    }
    #[inline(always)]
    fn from_fn(mut f: impl FnMut(usize) -> bool) -> Pair<M> {
        let low = M::from_fn(&mut f);
        Pair(low, M::from_fn(|i| f(M::WIDTH + i)))
    }
    #[inline(always)]
    fn get(self, i: usize) -> bool {
        if i < M::WIDTH {
            self.0.get(i)
        } else {
            self.1.get(i - M::WIDTH)
        }
    }
    #[inline(always)]
    fn any(self) -> bool {
        (self.0 | self.1).any()
    }
    #[inline(always)]
    fn all(self) -> bool {
        (self.0 & self.1).all()
    }
}
