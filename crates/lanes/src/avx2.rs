//! [`F64x4`]: four f64 lanes in one 256-bit AVX register, and [`M64x4`], its mask.
//!
//! Each operation is one or two AVX/AVX2 instructions, written with `std::arch`, so
//! the kernels reach LLVM as vector code: nothing for the optimizer to discover, and
//! a kernel compiles in seconds rather than the minutes that loops over arrays took.
//!
//! # Safety
//! The intrinsics need AVX2. A value of these types exists only inside a kernel that
//! [`crate::dispatch`] runs after checking that the CPU has AVX2: the types are
//! private to this crate, so no other code can make one.

use std::arch::x86_64::*;
use std::ops::{Add, BitAnd, BitOr, Div, Mul, Neg, Not, Sub};

use crate::lane::{EXPONENT_BIAS_SHIFT, Lane, Mask, SIGN_BIT};

/// Four f64 lanes.
#[derive(Clone, Copy)]
#[repr(transparent)]
pub(crate) struct F64x4(__m256d);

/// Four truth values, each lane all ones or all zeros, as `vcmppd` gives them.
#[derive(Clone, Copy)]
#[repr(transparent)]
pub(crate) struct M64x4(__m256d);

/// Runs an AVX2 intrinsic.
macro_rules! avx2 {
    ($e:expr) => {
        // SAFETY: values of this module's types exist only where the CPU has AVX2
        // (module docs).
        unsafe { $e }
    };
}

impl F64x4 {
    #[inline(always)]
    fn bits(self) -> __m256i {
        avx2!(_mm256_castpd_si256(self.0))
    }

    #[inline(always)]
    fn from_bits(bits: __m256i) -> F64x4 {
        F64x4(avx2!(_mm256_castsi256_pd(bits)))
    }

    #[inline(always)]
    fn to_array(self) -> [f64; 4] {
        // SAFETY: both are 32 bytes of plain f64s.
        unsafe { std::mem::transmute::<__m256d, [f64; 4]>(self.0) }
    }

    #[inline(always)]
    fn from_array(values: [f64; 4]) -> F64x4 {
        // SAFETY: as above.
        F64x4(unsafe { std::mem::transmute::<[f64; 4], __m256d>(values) })
    }

    #[inline(always)]
    fn splat_bits(bits: u64) -> __m256i {
        avx2!(_mm256_set1_epi64x(bits as i64))
    }
}

macro_rules! arithmetic {
    ($trait:ident, $method:ident, $intrinsic:ident) => {
        impl $trait for F64x4 {
            type Output = F64x4;
            #[inline(always)]
            fn $method(self, rhs: F64x4) -> F64x4 {
                F64x4(avx2!($intrinsic(self.0, rhs.0)))
            }
        }
        impl $trait<f64> for F64x4 {
            type Output = F64x4;
            #[inline(always)]
            fn $method(self, rhs: f64) -> F64x4 {
                self.$method(F64x4::splat(rhs))
            }
        }
    };
}
arithmetic!(Add, add, _mm256_add_pd);
arithmetic!(Sub, sub, _mm256_sub_pd);
arithmetic!(Mul, mul, _mm256_mul_pd);
arithmetic!(Div, div, _mm256_div_pd);

impl Neg for F64x4 {
    type Output = F64x4;
    #[inline(always)]
    fn neg(self) -> F64x4 {
        F64x4::from_bits(avx2!(_mm256_xor_si256(
            self.bits(),
            F64x4::splat_bits(SIGN_BIT)
        )))
    }
}

macro_rules! compare {
    ($method:ident, $predicate:ident) => {
        #[inline(always)]
        fn $method(self, other: F64x4) -> M64x4 {
            M64x4(avx2!(_mm256_cmp_pd::<$predicate>(self.0, other.0)))
        }
    };
}

impl Lane for F64x4 {
    const WIDTH: usize = 4;
    type Mask = M64x4;

    #[inline(always)]
    fn splat(x: f64) -> F64x4 {
        F64x4(avx2!(_mm256_set1_pd(x)))
    }
    #[inline(always)]
    fn from_fn(mut f: impl FnMut(usize) -> f64) -> F64x4 {
        F64x4::from_array([f(0), f(1), f(2), f(3)])
    }
    #[inline(always)]
    fn get(self, i: usize) -> f64 {
        self.to_array()[i]
    }
    #[inline(always)]
    fn set(&mut self, i: usize, x: f64) {
        // Written in place: a whole-register copy around one lane would stall on
        // store forwarding, and gathering the noise sets every lane of every step.
        // SAFETY: the register is 4 plain f64s.
        let lanes = unsafe { &mut *(self as *mut F64x4 as *mut [f64; 4]) };
        lanes[i] = x;
    }
    #[inline(always)]
    fn sqrt(self) -> F64x4 {
        F64x4(avx2!(_mm256_sqrt_pd(self.0)))
    }
    #[inline(always)]
    fn abs(self) -> F64x4 {
        F64x4::from_bits(avx2!(_mm256_and_si256(
            self.bits(),
            F64x4::splat_bits(!SIGN_BIT)
        )))
    }
    #[inline(always)]
    fn round_to_f32(self) -> F64x4 {
        F64x4(avx2!(_mm256_cvtps_pd(_mm256_cvtpd_ps(self.0))))
    }
    #[inline(always)]
    fn and_bits(self, mask: u64) -> F64x4 {
        F64x4::from_bits(avx2!(_mm256_and_si256(
            self.bits(),
            F64x4::splat_bits(mask)
        )))
    }
    #[inline(always)]
    fn is_sign_negative(self) -> M64x4 {
        // 0 > bits as signed integers: the sign bit.
        let negative = avx2!(_mm256_cmpgt_epi64(_mm256_setzero_si256(), self.bits()));
        M64x4(avx2!(_mm256_castsi256_pd(negative)))
    }
    compare!(lt, _CMP_LT_OQ);
    compare!(le, _CMP_LE_OQ);
    compare!(gt, _CMP_GT_OQ);
    compare!(ge, _CMP_GE_OQ);
    compare!(eq, _CMP_EQ_OQ);
    #[inline(always)]
    fn select(mask: M64x4, if_true: F64x4, if_false: F64x4) -> F64x4 {
        F64x4(avx2!(_mm256_blendv_pd(if_false.0, if_true.0, mask.0)))
    }
    #[inline(always)]
    fn exp2_int(k: F64x4) -> F64x4 {
        let shifted = k + EXPONENT_BIAS_SHIFT;
        F64x4::from_bits(avx2!(_mm256_slli_epi64::<52>(shifted.bits())))
    }
    #[inline(always)]
    fn split_exponent(self) -> (F64x4, F64x4) {
        let bits = self.bits();
        let mantissa = avx2!(_mm256_or_si256(
            _mm256_and_si256(bits, F64x4::splat_bits(crate::lane::MANTISSA)),
            F64x4::splat_bits(crate::lane::ONE_BITS)
        ));
        let exponent = avx2!(_mm256_or_si256(
            _mm256_and_si256(_mm256_srli_epi64::<52>(bits), F64x4::splat_bits(0x7FF)),
            F64x4::splat_bits(crate::lane::TWO_POW_52_BITS)
        ));
        let biased = F64x4::from_bits(exponent) - crate::lane::TWO_POW_52;
        (F64x4::from_bits(mantissa), biased - 1023.0)
    }
}

impl M64x4 {
    /// Lane `i`'s truth in bit `i`.
    #[inline(always)]
    fn bits(self) -> i32 {
        avx2!(_mm256_movemask_pd(self.0))
    }
}

impl BitAnd for M64x4 {
    type Output = M64x4;
    #[inline(always)]
    fn bitand(self, rhs: M64x4) -> M64x4 {
        M64x4(avx2!(_mm256_and_pd(self.0, rhs.0)))
    }
}

impl BitOr for M64x4 {
    type Output = M64x4;
    #[inline(always)]
    fn bitor(self, rhs: M64x4) -> M64x4 {
        M64x4(avx2!(_mm256_or_pd(self.0, rhs.0)))
    }
}

impl Not for M64x4 {
    type Output = M64x4;
    #[inline(always)]
    fn not(self) -> M64x4 {
        M64x4(avx2!(_mm256_xor_pd(self.0, M64x4::splat(true).0)))
    }
}

impl Mask for M64x4 {
    const WIDTH: usize = 4;
    #[inline(always)]
    fn splat(b: bool) -> M64x4 {
        let bits = if b { u64::MAX } else { 0 };
        M64x4(avx2!(_mm256_castsi256_pd(F64x4::splat_bits(bits))))
    }
    #[inline(always)]
    fn from_fn(mut f: impl FnMut(usize) -> bool) -> M64x4 {
        let lane = |b: bool| if b { -1i64 } else { 0 };
        let (a, b, c, d) = (lane(f(0)), lane(f(1)), lane(f(2)), lane(f(3)));
        M64x4(avx2!(_mm256_castsi256_pd(_mm256_set_epi64x(d, c, b, a))))
    }
    #[inline(always)]
    fn get(self, i: usize) -> bool {
        self.bits() & (1 << i) != 0
    }
    #[inline(always)]
    fn any(self) -> bool {
        self.bits() != 0
    }
    #[inline(always)]
    fn all(self) -> bool {
        self.bits() == 0b1111
    }
}
