//! Elementary functions written once over [`Lane`], from IEEE-exact operations only,
//! so a value is the same bits in every lane width, on every instruction set and on
//! every machine, whatever its libm.
//!
//! The algorithms are the classic ones of Sun's fdlibm (also musl's and FreeBSD's):
//! Cody–Waite argument reduction against a constant split into exact pieces, then a
//! minimax polynomial, with the coefficients as published there. Each is within
//! 1 ulp of the true value, so within 1 ulp of a correctly rounding libm (glibc's
//! `sin`, `cos`, `exp` and `log` are); the tests measure the worst case against std.
//! Branches of the originals become [`Lane::select`]s: both sides are computed and
//! each lane keeps its own.

#![allow(clippy::excessive_precision)]

use crate::lane::{Lane, Mask};

/// `1.5 · 2⁵²`: `(x + S) − S` rounds `|x| < 2⁵¹` to the nearest integer, ties to even.
const INTEGER_SHIFT: f64 = 6_755_399_441_055_744.0;

/// `x` rounded to the nearest integer, ties to even (`|x| < 2⁵¹`; larger values are
/// integers already and are returned as they are).
#[inline(always)]
pub fn round<L: Lane>(x: L) -> L {
    let shift = L::splat(INTEGER_SHIFT);
    let rounded = (x + shift) - shift;
    L::select(x.abs().lt(L::splat(4_503_599_627_370_496.0)), rounded, x)
}

/// The largest integer `≤ x`.
#[inline(always)]
pub fn floor<L: Lane>(x: L) -> L {
    let r = round(x);
    L::select(r.gt(x), r - L::splat(1.0), r)
}

/// `x` rounded toward zero.
#[inline(always)]
pub fn trunc<L: Lane>(x: L) -> L {
    let magnitude = floor(x.abs());
    L::select(x.lt(L::splat(0.0)), -magnitude, magnitude)
}

/// `(sin x, cos x)`, within 1 ulp for `|x| < 2²⁰·π/2` (beyond, the three-piece
/// reduction loses digits; NaN and ±∞ give NaN).
#[inline(always)]
pub fn sin_cos<L: Lane>(x: L) -> (L, L) {
    // π/2 in pieces of 33 bits (`PIO2_1`, `PIO2_2`, `PIO2_3`) and the tail after
    // them (`PIO2_3T`): `n · PIO2_k` is exact for `|n| < 2²⁰`.
    const INV_PIO2: f64 = std::f64::consts::FRAC_2_PI;
    const PIO2_1: f64 = 1.57079632673412561417e+00;
    const PIO2_2: f64 = 6.07710050630396597660e-11;
    const PIO2_3: f64 = 2.02226624871116645580e-21;
    const PIO2_3T: f64 = 8.47842766036889956997e-32;

    let n = round(x * L::splat(INV_PIO2));
    let zero = L::splat(0.0);
    if n.eq(zero).all() {
        // Every lane within π/4: the reduction below would give (x, 0) exactly.
        let (s, c) = (kernel_sin(x, zero), kernel_cos(x, zero));
        return (L::select(x.eq(zero), x, s), c);
    }
    // r = x − n·π/2 as the pair (y0, y1): the first product cancels exactly, the
    // others are subtracted with their rounding errors kept (two-sums).
    let r = x - n * L::splat(PIO2_1);
    let (r, e2) = two_sum(r, -(n * L::splat(PIO2_2)));
    let (r, e3) = two_sum(r, -(n * L::splat(PIO2_3)));
    let tail = (e2 + e3) - n * L::splat(PIO2_3T);
    let y0 = r + tail;
    let y1 = tail - (y0 - r);

    let s = kernel_sin(y0, y1);
    let c = kernel_cos(y0, y1);
    // The quadrant n mod 4 picks and signs the two kernels.
    let quarter = n * L::splat(0.25);
    let quadrant = n - L::splat(4.0) * floor(quarter);
    let odd = quadrant.eq(L::splat(1.0)) | quadrant.eq(L::splat(3.0));
    let upper = quadrant.ge(L::splat(2.0));
    let sin = L::select(odd, c, s);
    let cos = L::select(odd, s, c);
    let sin = L::select(upper, -sin, sin);
    let cos = L::select((odd & !upper) | (!odd & upper), -cos, cos);
    // sin(±0) = ±0: the reduction's sums would lose the sign of zero.
    let sin = L::select(x.eq(zero), x, sin);
    (sin, cos)
}

/// `sin x` (see [`sin_cos`]).
#[inline(always)]
pub fn sin<L: Lane>(x: L) -> L {
    sin_cos(x).0
}

/// `cos x` (see [`sin_cos`]).
#[inline(always)]
pub fn cos<L: Lane>(x: L) -> L {
    sin_cos(x).1
}

/// `(s, e)` with `s = a + b` rounded and `e` its exact rounding error (Knuth).
#[inline(always)]
fn two_sum<L: Lane>(a: L, b: L) -> (L, L) {
    let s = a + b;
    let a_part = s - b;
    let b_part = s - a_part;
    (s, (a - a_part) + (b - b_part))
}

/// sin(x + y) on `|x + y| ≤ π/4`, `y` the tail of the reduced argument.
#[inline(always)]
fn kernel_sin<L: Lane>(x: L, y: L) -> L {
    const S1: f64 = -1.66666666666666324348e-01;
    const S2: f64 = 8.33333333332248946124e-03;
    const S3: f64 = -1.98412698298579493134e-04;
    const S4: f64 = 2.75573137070700676789e-06;
    const S5: f64 = -2.50507602534068634195e-08;
    const S6: f64 = 1.58969099521155010221e-10;
    let z = x * x;
    let w = z * z;
    let r = L::splat(S2)
        + z * (L::splat(S3) + z * L::splat(S4))
        + z * w * (L::splat(S5) + z * L::splat(S6));
    let v = z * x;
    x - ((z * (L::splat(0.5) * y - v * r) - y) - v * L::splat(S1))
}

/// cos(x + y) on `|x + y| ≤ π/4`.
#[inline(always)]
fn kernel_cos<L: Lane>(x: L, y: L) -> L {
    const C1: f64 = 4.16666666666666019037e-02;
    const C2: f64 = -1.38888888888741095749e-03;
    const C3: f64 = 2.48015872894767294178e-05;
    const C4: f64 = -2.75573143513906633035e-07;
    const C5: f64 = 2.08757232129817482790e-09;
    const C6: f64 = -1.13596475577881948265e-11;
    let one = L::splat(1.0);
    let z = x * x;
    let w = z * z;
    let r = z * (L::splat(C1) + z * (L::splat(C2) + z * L::splat(C3)))
        + w * w * (L::splat(C4) + z * (L::splat(C5) + z * L::splat(C6)));
    let hz = L::splat(0.5) * z;
    let w = one - hz;
    w + (((one - w) - hz) + (z * r - x * y))
}

/// `eˣ`, within 1 ulp; `+∞` above 709.78, `0` below −745.13, NaN for NaN.
#[inline(always)]
pub fn exp<L: Lane>(x: L) -> L {
    const OVERFLOW: f64 = 7.09782712893383973096e+02;
    const UNDERFLOW: f64 = -7.45133219101941108420e+02;
    const LN2_HI: f64 = 6.93147180369123816490e-01;
    const LN2_LO: f64 = 1.90821492927058770002e-10;
    const INV_LN2: f64 = std::f64::consts::LOG2_E;
    const P1: f64 = 1.66666666666666019037e-01;
    const P2: f64 = -2.77777777770155933842e-03;
    const P3: f64 = 6.61375632143793436117e-05;
    const P4: f64 = -1.65339022054652515390e-06;
    const P5: f64 = 4.13813679705723846039e-08;

    // Computed on x clamped into range, so every lane's k is a valid exponent.
    let clamped = x.clamp(L::splat(UNDERFLOW), L::splat(OVERFLOW));
    let clamped = L::select(clamped.eq(clamped), clamped, L::splat(0.0));
    let k = round(clamped * L::splat(INV_LN2));
    let hi = clamped - k * L::splat(LN2_HI);
    let lo = k * L::splat(LN2_LO);
    let r = hi - lo;
    let t = r * r;
    let c = r - t
        * (L::splat(P1)
            + t * (L::splat(P2) + t * (L::splat(P3) + t * (L::splat(P4) + t * L::splat(P5)))));
    let two = L::splat(2.0);
    let y = L::splat(1.0) - ((lo - (r * c) / (two - c)) - hi);
    // 2ᵏ in two factors, each a normal number, so a subnormal result is rounded once.
    let k1 = floor(k * L::splat(0.5));
    let scaled = y * L::exp2_int(k1) * L::exp2_int(k - k1);

    let result = L::select(x.gt(L::splat(OVERFLOW)), L::splat(f64::INFINITY), scaled);
    let result = L::select(x.lt(L::splat(UNDERFLOW)), L::splat(0.0), result);
    L::select(x.eq(x), result, x)
}

/// `ln x`, within 1 ulp; `−∞` at 0, NaN below 0 and for NaN, `+∞` at `+∞`.
#[inline(always)]
pub fn ln<L: Lane>(x: L) -> L {
    const LN2_HI: f64 = 6.93147180369123816490e-01;
    const LN2_LO: f64 = 1.90821492927058770002e-10;
    const LG1: f64 = 6.666666666666735130e-01;
    const LG2: f64 = 3.999999999940941908e-01;
    const LG3: f64 = 2.857142874366239149e-01;
    const LG4: f64 = 2.222219843214978396e-01;
    const LG5: f64 = 1.818357216161805012e-01;
    const LG6: f64 = 1.531383769920937332e-01;
    const LG7: f64 = 1.479819860511658591e-01;
    const SMALLEST_NORMAL: f64 = f64::MIN_POSITIVE;
    const TWO_POW_54: f64 = 18_014_398_509_481_984.0;

    let one = L::splat(1.0);
    // Subnormals are scaled into the normal range first.
    let subnormal = x.lt(L::splat(SMALLEST_NORMAL));
    let scaled = L::select(subnormal, x * L::splat(TWO_POW_54), x);
    let (m, e) = scaled.split_exponent();
    let e = L::select(subnormal, e - L::splat(54.0), e);
    // m in [√2/2, √2): 1 + f with |f| small.
    let high = m.gt(L::splat(std::f64::consts::SQRT_2));
    let m = L::select(high, m * L::splat(0.5), m);
    let k = L::select(high, e + one, e);
    let f = m - one;

    let s = f / (L::splat(2.0) + f);
    let z = s * s;
    let w = z * z;
    let t1 = w * (L::splat(LG2) + w * (L::splat(LG4) + w * L::splat(LG6)));
    let t2 = z * (L::splat(LG1) + w * (L::splat(LG3) + w * (L::splat(LG5) + w * L::splat(LG7))));
    let r = t2 + t1;
    let hfsq = L::splat(0.5) * f * f;
    let value = k * L::splat(LN2_HI) - ((hfsq - (s * (hfsq + r) + k * L::splat(LN2_LO))) - f);

    let zero = L::splat(0.0);
    let value = L::select(x.eq(zero), L::splat(f64::NEG_INFINITY), value);
    let value = L::select(x.lt(zero), L::splat(f64::NAN), value);
    let value = L::select(x.eq(L::splat(f64::INFINITY)), x, value);
    L::select(x.eq(x), value, x)
}

/// `eˣ − 1`, accurate near 0 too (Kahan's `(u − 1)·x / ln u` with `u = eˣ`), within
/// a few ulps.
#[inline(always)]
pub fn exp_m1<L: Lane>(x: L) -> L {
    let one = L::splat(1.0);
    let u = exp(x);
    let um1 = u - one;
    let corrected = um1 * x / ln(u);
    let value = L::select(u.eq(one), x, corrected);
    let value = L::select(um1.eq(-one), -one, value);
    L::select(u.eq(L::splat(f64::INFINITY)), u, value)
}

/// `tanh x = (e²ˣ − 1)/(e²ˣ + 1)` from [`exp_m1`], within a few ulps; ±1 beyond ±22.
#[inline(always)]
pub fn tanh<L: Lane>(x: L) -> L {
    let limit = L::splat(22.0);
    let magnitude = x.abs();
    let e = exp_m1(L::splat(2.0) * magnitude.clamp(L::splat(0.0), limit));
    let t = e / (e + L::splat(2.0));
    let t = L::select(magnitude.gt(limit), L::splat(1.0), t);
    let signed = L::select(x.lt(L::splat(0.0)), -t, t);
    L::select(x.eq(x), signed, x)
}

/// `x.rem_euclid(y)` for a positive finite `y`: `x − n·y` with `n = ⌊x/y⌋`, computed
/// exactly (as `fmod` is) for `|x/y| < 2²⁶`, then lifted into `[0, y]` by one
/// rounded addition as std does.
#[inline(always)]
pub fn rem_euclid<L: Lane>(x: L, y: f64) -> L {
    // y = y_hi + y_lo with 26 and 27 significant bits: n·y_hi and n·y_lo are exact.
    let y_hi = f64::from_bits(y.to_bits() & !((1u64 << 27) - 1));
    let y_lo = y - y_hi;
    let n = trunc(x / L::splat(y));
    let t = (x - n * L::splat(y_hi)) - n * L::splat(y_lo);
    // The quotient may have rounded across an integer: bring t to fmod's range,
    // (−y, 0] for negative x and [0, y) otherwise.
    let zero = L::splat(0.0);
    let ly = L::splat(y);
    let negative = x.lt(zero);
    let t = L::select(!negative & t.lt(zero), t + ly, t);
    let t = L::select(!negative & t.ge(ly), t - ly, t);
    let t = L::select(negative & t.gt(zero), t - ly, t);
    let t = L::select(negative & t.le(-ly), t + ly, t);
    L::select(t.lt(zero), t + ly, t)
}

#[cfg(test)]
mod tests {
    use rand_chacha::ChaCha8Rng;
    use rand_core::{Rng, SeedableRng};

    use super::*;
    use crate::{Isa, LaneKernel, dispatch};

    /// Ulps between two finite f64s of one sign (or both zero).
    fn ulps(a: f64, b: f64) -> u64 {
        if a == b || (a.is_nan() && b.is_nan()) {
            return 0;
        }
        let key = |x: f64| {
            let bits = x.to_bits() as i64;
            if bits < 0 { i64::MIN - bits } else { bits }
        };
        key(a).abs_diff(key(b))
    }

    fn uniform(rng: &mut ChaCha8Rng, low: f64, high: f64) -> f64 {
        low + (high - low) * ((rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64)
    }

    /// A closure of one function over lanes, for every instruction set: `$f` applied
    /// to each input, a lane of `isa` at a time.
    macro_rules! lanes_of {
        ($f:path) => {{
            struct Apply<'a>(&'a [f64]);
            impl LaneKernel for Apply<'_> {
                type Output = Vec<f64>;
                #[inline(always)]
                fn run<L: Lane>(self) -> Vec<f64> {
                    let mut out = Vec::with_capacity(self.0.len());
                    for chunk in self.0.chunks_exact(L::WIDTH) {
                        let y = $f(L::from_fn(|i| chunk[i]));
                        out.extend((0..L::WIDTH).map(|i| y.get(i)));
                    }
                    out
                }
            }
            |isa: Isa, inputs: &[f64]| dispatch(isa, Apply(inputs))
        }};
    }

    /// The worst ulp distance of ours from `std` over `inputs` (a multiple of 8), and
    /// that ours is the same bits on every instruction set as in scalar.
    fn worst_ulps(
        inputs: &[f64],
        ours: impl Fn(Isa, &[f64]) -> Vec<f64>,
        std: impl Fn(f64) -> f64,
    ) -> u64 {
        let scalar = ours(Isa::Scalar, inputs);
        for isa in Isa::available() {
            let wide = ours(isa, inputs);
            for ((x, a), b) in inputs.iter().zip(&scalar).zip(&wide) {
                assert_eq!(a.to_bits(), b.to_bits(), "{isa} at {x:e}");
            }
        }
        let mut worst = 0;
        for (&x, &value) in inputs.iter().zip(&scalar) {
            let distance = ulps(value, std(x));
            assert!(distance <= 4, "{x:e}: ours {value:e}, std {:e}", std(x));
            worst = worst.max(distance);
        }
        worst
    }

    fn inputs(seed: u64, ranges: &[(f64, f64)], specials: &[f64]) -> Vec<f64> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut values: Vec<f64> = specials.to_vec();
        for &(low, high) in ranges {
            values.extend((0..40_000).map(|_| uniform(&mut rng, low, high)));
        }
        values.resize(values.len().next_multiple_of(8), 0.5);
        values
    }

    #[test]
    fn sin_and_cos_are_within_one_ulp_of_std() {
        let xs = inputs(
            1,
            &[
                (-0.8, 0.8),
                (-7.0, 7.0),
                (-100.0, 100.0),
                (-1e5, 1e5),
                (-1e-6, 1e-6),
            ],
            &[
                0.0,
                -0.0,
                1e-300,
                std::f64::consts::FRAC_PI_4,
                std::f64::consts::PI,
                1e6,
                f64::NAN,
                f64::INFINITY,
            ],
        );
        let sin_worst = worst_ulps(&xs, lanes_of!(sin), f64::sin);
        let cos_worst = worst_ulps(&xs, lanes_of!(cos), f64::cos);
        assert!(
            sin_worst <= 1 && cos_worst <= 1,
            "sin {sin_worst}, cos {cos_worst} ulps"
        );
        assert_eq!(sin(0.0f64).to_bits(), 0.0f64.to_bits());
        assert_eq!(sin(-0.0f64).to_bits(), (-0.0f64).to_bits());
    }

    #[test]
    fn exp_and_ln_are_within_one_ulp_of_std() {
        let xs = inputs(
            2,
            &[(-1.0, 1.0), (-20.0, 20.0), (-740.0, 709.0), (-1e-8, 1e-8)],
            &[
                0.0,
                709.78,
                709.8,
                -745.0,
                -746.0,
                -708.5,
                f64::NAN,
                f64::INFINITY,
                f64::NEG_INFINITY,
            ],
        );
        let exp_worst = worst_ulps(&xs, lanes_of!(exp), f64::exp);
        let ps = inputs(
            3,
            &[(0.0, 1.0), (0.5, 2.0), (0.0, 1e-300), (1.0, 1e300)],
            &[
                1.0,
                0.0,
                -1.0,
                5e-324,
                f64::MIN_POSITIVE,
                f64::INFINITY,
                f64::NAN,
                2f64.powi(-54),
            ],
        );
        let ln_worst = worst_ulps(&ps, lanes_of!(ln), f64::ln);
        assert!(
            exp_worst <= 1 && ln_worst <= 1,
            "exp {exp_worst}, ln {ln_worst} ulps"
        );
    }

    #[test]
    fn tanh_is_within_a_few_ulps_of_std() {
        let xs = inputs(
            4,
            &[(-1e-3, 1e-3), (-1.0, 1.0), (-25.0, 25.0)],
            &[0.0, 1e-300, 22.5, f64::NAN],
        );
        let worst = worst_ulps(&xs, lanes_of!(tanh), f64::tanh);
        assert!(worst <= 3, "tanh {worst} ulps");
    }

    #[test]
    fn rem_euclid_is_std_s_exactly() {
        let two_pi = 2.0 * std::f64::consts::PI;
        let xs = inputs(
            5,
            &[(-10.0, 10.0), (-1e3, 1e3), (-1e7, 1e7)],
            &[0.0, two_pi, -two_pi, -1e-20, 1e-20, 3.0 * two_pi],
        );
        fn rem_two_pi<L: Lane>(x: L) -> L {
            rem_euclid(x, 2.0 * std::f64::consts::PI)
        }
        // An exact multiple of y gives +0 where fmod keeps the sign: −0 (0 ulps apart).
        let worst = worst_ulps(&xs, lanes_of!(rem_two_pi), |x| x.rem_euclid(two_pi));
        assert_eq!(worst, 0, "rem_euclid is exact");
    }

    #[test]
    fn rounding_helpers_agree_with_std() {
        for x in [-2.5, -1.5, -0.5, 0.5, 1.5, 2.4999, -7.000001, 3e15, -1e300] {
            assert_eq!(floor(x), x.floor(), "floor {x}");
            assert_eq!(trunc(x), x.trunc(), "trunc {x}");
            assert_eq!(round(x), x.round_ties_even(), "round {x}");
        }
    }
}
