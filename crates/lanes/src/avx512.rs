//! [`F64x8`]: eight f64 lanes in one 512-bit AVX-512 register, and [`M8`], its mask
//! in a mask register (bit `i` for lane `i`).
//!
//! Each operation is one or two AVX-512F instructions, written with `std::arch`, as
//! [`crate::avx2`] does for four lanes.
//!
//! # Safety
//! The intrinsics need AVX-512F. A value of these types exists only inside a kernel
//! that [`crate::dispatch`] runs after checking that the CPU has AVX-512F: the types
//! are private to this crate, so no other code can make one.

use std::arch::x86_64::*;
use std::ops::{Add, BitAnd, BitOr, Div, Mul, Neg, Not, Sub};

use crate::lane::{EXPONENT_BIAS_SHIFT, Lane, Mask, SIGN_BIT};

/// Eight f64 lanes.
#[derive(Clone, Copy)]
#[repr(transparent)]
pub(crate) struct F64x8(__m512d);

/// Eight truth values, lane `i` in bit `i`.
#[derive(Clone, Copy, PartialEq, Eq)]
#[repr(transparent)]
pub(crate) struct M8(__mmask8);

/// Runs an AVX-512F intrinsic.
macro_rules! avx512 {
    ($e:expr) => {
        // SAFETY: values of this module's types exist only where the CPU has
        // AVX-512F (module docs).
        unsafe { $e }
    };
}

impl F64x8 {
    #[inline(always)]
    fn bits(self) -> __m512i {
        avx512!(_mm512_castpd_si512(self.0))
    }

    #[inline(always)]
    fn from_bits(bits: __m512i) -> F64x8 {
        F64x8(avx512!(_mm512_castsi512_pd(bits)))
    }

    #[inline(always)]
    fn to_array(self) -> [f64; 8] {
        // SAFETY: both are 64 bytes of plain f64s.
        unsafe { std::mem::transmute::<__m512d, [f64; 8]>(self.0) }
    }

    #[inline(always)]
    fn from_array(values: [f64; 8]) -> F64x8 {
        // SAFETY: as above.
        F64x8(unsafe { std::mem::transmute::<[f64; 8], __m512d>(values) })
    }

    #[inline(always)]
    fn splat_bits(bits: u64) -> __m512i {
        avx512!(_mm512_set1_epi64(bits as i64))
    }
}

macro_rules! arithmetic {
    ($trait:ident, $method:ident, $intrinsic:ident) => {
        impl $trait for F64x8 {
            type Output = F64x8;
            #[inline(always)]
            fn $method(self, rhs: F64x8) -> F64x8 {
                F64x8(avx512!($intrinsic(self.0, rhs.0)))
            }
        }
        impl $trait<f64> for F64x8 {
            type Output = F64x8;
            #[inline(always)]
            fn $method(self, rhs: f64) -> F64x8 {
                self.$method(F64x8::splat(rhs))
            }
        }
    };
}
arithmetic!(Add, add, _mm512_add_pd);
arithmetic!(Sub, sub, _mm512_sub_pd);
arithmetic!(Mul, mul, _mm512_mul_pd);
arithmetic!(Div, div, _mm512_div_pd);

impl Neg for F64x8 {
    type Output = F64x8;
    #[inline(always)]
    fn neg(self) -> F64x8 {
        F64x8::from_bits(avx512!(_mm512_xor_si512(
            self.bits(),
            F64x8::splat_bits(SIGN_BIT)
        )))
    }
}

macro_rules! compare {
    ($method:ident, $predicate:ident) => {
        #[inline(always)]
        fn $method(self, other: F64x8) -> M8 {
            M8(avx512!(_mm512_cmp_pd_mask::<$predicate>(self.0, other.0)))
        }
    };
}

impl Lane for F64x8 {
    const WIDTH: usize = 8;
    type Mask = M8;

    #[inline(always)]
    fn splat(x: f64) -> F64x8 {
        F64x8(avx512!(_mm512_set1_pd(x)))
    }
    #[inline(always)]
    fn from_fn(mut f: impl FnMut(usize) -> f64) -> F64x8 {
        F64x8::from_array([f(0), f(1), f(2), f(3), f(4), f(5), f(6), f(7)])
    }
    #[inline(always)]
    fn get(self, i: usize) -> f64 {
        self.to_array()[i]
    }
    #[inline(always)]
    fn set(&mut self, i: usize, x: f64) {
        // Written in place: a whole-register copy around one lane would stall on
        // store forwarding, and gathering the noise sets every lane of every step.
        // SAFETY: the register is 8 plain f64s.
        let lanes = unsafe { &mut *(self as *mut F64x8 as *mut [f64; 8]) };
        lanes[i] = x;
    }
    #[inline(always)]
    fn sqrt(self) -> F64x8 {
        F64x8(avx512!(_mm512_sqrt_pd(self.0)))
    }
    #[inline(always)]
    fn abs(self) -> F64x8 {
        F64x8::from_bits(avx512!(_mm512_and_si512(
            self.bits(),
            F64x8::splat_bits(!SIGN_BIT)
        )))
    }
    #[inline(always)]
    fn round_to_f32(self) -> F64x8 {
        F64x8(avx512!(_mm512_cvtps_pd(_mm512_cvtpd_ps(self.0))))
    }
    #[inline(always)]
    fn and_bits(self, mask: u64) -> F64x8 {
        F64x8::from_bits(avx512!(_mm512_and_si512(
            self.bits(),
            F64x8::splat_bits(mask)
        )))
    }
    #[inline(always)]
    fn is_sign_negative(self) -> M8 {
        // bits < 0 as signed integers: the sign bit.
        M8(avx512!(_mm512_cmplt_epi64_mask(
            self.bits(),
            _mm512_setzero_si512()
        )))
    }
    compare!(lt, _CMP_LT_OQ);
    compare!(le, _CMP_LE_OQ);
    compare!(gt, _CMP_GT_OQ);
    compare!(ge, _CMP_GE_OQ);
    compare!(eq, _CMP_EQ_OQ);
    #[inline(always)]
    fn select(mask: M8, if_true: F64x8, if_false: F64x8) -> F64x8 {
        // Lane i is the second operand's where bit i is set.
        F64x8(avx512!(_mm512_mask_blend_pd(mask.0, if_false.0, if_true.0)))
    }
    #[inline(always)]
    fn exp2_int(k: F64x8) -> F64x8 {
        let shifted = k + EXPONENT_BIAS_SHIFT;
        F64x8::from_bits(avx512!(_mm512_slli_epi64::<52>(shifted.bits())))
    }
    #[inline(always)]
    fn split_exponent(self) -> (F64x8, F64x8) {
        let bits = self.bits();
        let mantissa = avx512!(_mm512_or_si512(
            _mm512_and_si512(bits, F64x8::splat_bits(crate::lane::MANTISSA)),
            F64x8::splat_bits(crate::lane::ONE_BITS)
        ));
        let exponent = avx512!(_mm512_or_si512(
            _mm512_and_si512(_mm512_srli_epi64::<52>(bits), F64x8::splat_bits(0x7FF)),
            F64x8::splat_bits(crate::lane::TWO_POW_52_BITS)
        ));
        let biased = F64x8::from_bits(exponent) - crate::lane::TWO_POW_52;
        (F64x8::from_bits(mantissa), biased - 1023.0)
    }
}

impl BitAnd for M8 {
    type Output = M8;
    #[inline(always)]
    fn bitand(self, rhs: M8) -> M8 {
        M8(self.0 & rhs.0)
    }
}

impl BitOr for M8 {
    type Output = M8;
    #[inline(always)]
    fn bitor(self, rhs: M8) -> M8 {
        M8(self.0 | rhs.0)
    }
}

impl Not for M8 {
    type Output = M8;
    #[inline(always)]
    fn not(self) -> M8 {
        M8(!self.0)
    }
}

impl Mask for M8 {
    const WIDTH: usize = 8;
    #[inline(always)]
    fn splat(b: bool) -> M8 {
        M8(if b { u8::MAX } else { 0 })
    }
    #[inline(always)]
    fn from_fn(mut f: impl FnMut(usize) -> bool) -> M8 {
        // Written out: a loop here would be one more for the optimizer to unroll.
        let bit = |b: bool, i: u32| u8::from(b) << i;
        let low = bit(f(0), 0) | bit(f(1), 1) | bit(f(2), 2) | bit(f(3), 3);
        let high = bit(f(4), 4) | bit(f(5), 5) | bit(f(6), 6) | bit(f(7), 7);
        M8(low | high)
    }
    #[inline(always)]
    fn get(self, i: usize) -> bool {
        self.0 & (1 << i) != 0
    }
    #[inline(always)]
    fn any(self) -> bool {
        self.0 != 0
    }
    #[inline(always)]
    fn all(self) -> bool {
        self.0 == u8::MAX
    }
}
