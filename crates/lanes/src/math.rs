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
    let zero = L::splat(0.0);
    let n = quadrant(x);
    if n.eq(zero).all() {
        // Every lane within π/4: the reduction would give (x, 0) exactly.
        let (s, c) = (kernel_sin(x, zero), kernel_cos(x, zero));
        return (L::select(x.eq(zero), x, s), c);
    }
    let (y0, y1) = reduce_half_pi(x, n);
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

/// The multiple of π/2 nearest `x`.
#[inline(always)]
fn quadrant<L: Lane>(x: L) -> L {
    round(x * L::splat(std::f64::consts::FRAC_2_PI))
}

/// `x − n·π/2` as a pair `(y0, y1)` exact to about 2⁻¹⁰⁶, for `n` from [`quadrant`].
#[inline(always)]
fn reduce_half_pi<L: Lane>(x: L, n: L) -> (L, L) {
    // π/2 in pieces of 33 bits (`PIO2_1`, `PIO2_2`, `PIO2_3`) and the tail after
    // them (`PIO2_3T`): `n · PIO2_k` is exact for `|n| < 2²⁰`.
    const PIO2_1: f64 = 1.57079632673412561417e+00;
    const PIO2_2: f64 = 6.07710050630396597660e-11;
    const PIO2_3: f64 = 2.02226624871116645580e-21;
    const PIO2_3T: f64 = 8.47842766036889956997e-32;

    // The first product cancels exactly, the others are subtracted with their
    // rounding errors kept (two-sums).
    let r = x - n * L::splat(PIO2_1);
    let (r, e2) = two_sum(r, -(n * L::splat(PIO2_2)));
    let (r, e3) = two_sum(r, -(n * L::splat(PIO2_3)));
    let tail = (e2 + e3) - n * L::splat(PIO2_3T);
    let y0 = r + tail;
    let y1 = tail - (y0 - r);
    (y0, y1)
}

/// `tan x`, within 1 ulp for `|x| < 2²⁰·π/2` (NaN and ±∞ give NaN): fdlibm's
/// `__kernel_tan` on the reduced argument, `−1/tan` in odd quadrants.
#[inline(always)]
pub fn tan<L: Lane>(x: L) -> L {
    let zero = L::splat(0.0);
    let n = quadrant(x);
    let (y0, y1) = reduce_half_pi(x, n);
    // n = 0: the reduction gives (x, 0) exactly; keep x's own sign of zero.
    let (y0, y1) = (
        L::select(n.eq(zero), x, y0),
        L::select(n.eq(zero), zero, y1),
    );
    let odd = (n - L::splat(2.0) * floor(n * L::splat(0.5))).eq(L::splat(1.0));
    kernel_tan(y0, y1, odd)
}

/// tan(x + y) on `|x + y| ≤ π/4`, or `−1/tan(x + y)` in the lanes of `reciprocal`.
#[inline(always)]
fn kernel_tan<L: Lane>(x: L, y: L, reciprocal: L::Mask) -> L {
    const T: [f64; 13] = [
        3.33333333333334091986e-01,
        1.33333333333201242699e-01,
        5.39682539762260521377e-02,
        2.18694882948595424599e-02,
        8.86323982359930005737e-03,
        3.59207910759131235356e-03,
        1.45620945432529025516e-03,
        5.88041240820264096874e-04,
        2.46463134818469906812e-04,
        7.81794442939557092300e-05,
        7.14072491382608190305e-05,
        -1.85586374855275456654e-05,
        2.59073051863633712884e-05,
    ];
    const PIO4: f64 = std::f64::consts::FRAC_PI_4;
    const PIO4_LO: f64 = 3.06161699786838301793e-17;
    /// 0.6744, as fdlibm's high word 0x3FE59428 puts it.
    const FAR: f64 = f64::from_bits(0x3FE5_9428_0000_0000);
    const HIGH_WORD: u64 = 0xFFFF_FFFF_0000_0000;
    const TINY: f64 = 3.725290298461914e-9; // 2⁻²⁸
    let c = |i: usize| T[i];
    let one = L::splat(1.0);

    // Beyond 0.6744, tan(x) = tan(π/4 − (π/4 − |x|)), from the smaller argument.
    let negative = x.is_sign_negative();
    let far = x.abs().ge(L::splat(FAR));
    let (ax, ay) = (L::select(negative, -x, x), L::select(negative, -y, y));
    let folded = (L::splat(PIO4) - ax) + (L::splat(PIO4_LO) - ay);
    let x = L::select(far, folded, x);
    let y = L::select(far, L::splat(0.0), y);

    let z = x * x;
    let w = z * z;
    let r = horner(w, [c(1), c(3), c(5), c(7), c(9), c(11)]);
    let v = z * horner(w, [c(2), c(4), c(6), c(8), c(10), c(12)]);
    let s = z * x;
    let r = y + z * (s * (r + v) + y);
    let r = r + s * c(0);
    let w = x + r;

    let iy = L::select(reciprocal, -one, one);
    let sign = L::select(negative, -one, one);
    let from_far = sign * (iy - L::splat(2.0) * (x - (w * w / (w + iy) - r)));
    // −1/(x + r), with the error of w = x + r and of the division corrected.
    let z = w.and_bits(HIGH_WORD);
    let v = r - (z - x);
    let a = -one / w;
    let t = a.and_bits(HIGH_WORD);
    let s = one + t * z;
    let minus_reciprocal = t + a * (s + t * v);
    let near = L::select(reciprocal, minus_reciprocal, w);
    // Below 2⁻²⁸, tan x rounds to x (and keeps the sign of a zero).
    let tiny = x.abs().lt(L::splat(TINY)) & !reciprocal;
    L::select(far, from_far, L::select(tiny, x, near))
}

/// `c[0] + x·(c[1] + x·(c[2] + …))`, innermost first: the bits of the nested form.
#[inline(always)]
fn horner<L: Lane, const N: usize>(x: L, c: [f64; N]) -> L {
    let mut value = L::splat(c[N - 1]);
    for &coefficient in c[..N - 1].iter().rev() {
        value = value * x + coefficient;
    }
    value
}

/// `−v` in the lanes of `negative`, else `v`.
#[inline(always)]
fn signed<L: Lane>(negative: L::Mask, v: f64) -> L {
    L::select(negative, L::splat(-v), L::splat(v))
}

/// `values[k]` for the first interval `k` whose mask holds, else `values[3]`.
#[inline(always)]
fn pick_interval<L: Lane>(first: L::Mask, second: L::Mask, third: L::Mask, values: [L; 4]) -> L {
    let rest = L::select(third, values[2], values[3]);
    L::select(first, values[0], L::select(second, values[1], rest))
}

/// `atan x`, within 1 ulp; ±π/2 at ±∞, NaN for NaN (fdlibm's `atan`).
#[inline(always)]
pub fn atan<L: Lane>(x: L) -> L {
    const ATAN_HI: [f64; 4] = [
        4.63647609000806093515e-01,
        std::f64::consts::FRAC_PI_4,
        9.82793723247329054082e-01,
        std::f64::consts::FRAC_PI_2,
    ];
    const ATAN_LO: [f64; 4] = [
        2.26987774529616870924e-17,
        3.06161699786838301793e-17,
        1.39033110312309984516e-17,
        6.12323399573676603587e-17,
    ];
    const AT: [f64; 11] = [
        3.33333333333329318027e-01,
        -1.99999999998764832476e-01,
        1.42857142725034663711e-01,
        -1.11111104054623557880e-01,
        9.09088713343650656196e-02,
        -7.69187620504482999495e-02,
        6.66107313738753120669e-02,
        -5.83357013379057348645e-02,
        4.97687799461593236017e-02,
        -3.65315727442169155270e-02,
        1.62858201153657823623e-02,
    ];
    let c = |i: usize| AT[i];
    let one = L::splat(1.0);
    let ax = x.abs();
    // The interval of |x|, split at 7/16, 11/16, 19/16 and 39/16: in each, atan is
    // atan(c) plus the atan of a small reduced argument.
    let small = ax.lt(L::splat(0.4375));
    let first = ax.lt(L::splat(0.6875));
    let second = ax.lt(L::splat(1.1875));
    let third = ax.lt(L::splat(2.4375));
    let reduced = pick_interval(
        first,
        second,
        third,
        [
            (L::splat(2.0) * ax - one) / (L::splat(2.0) + ax),
            (ax - one) / (ax + one),
            (ax - L::splat(1.5)) / (one + L::splat(1.5) * ax),
            -one / ax,
        ],
    );
    let t = L::select(small, x, reduced);
    let z = t * t;
    let w = z * z;
    let s1 = z * horner(w, [c(0), c(2), c(4), c(6), c(8), c(10)]);
    let s2 = w * horner(w, [c(1), c(3), c(5), c(7), c(9)]);
    let near = t - t * (s1 + s2);
    let hi = pick_interval(first, second, third, ATAN_HI.map(L::splat));
    let lo = pick_interval(first, second, third, ATAN_LO.map(L::splat));
    let far = hi - ((t * (s1 + s2) - lo) - t);
    let far = L::select(x.is_sign_negative(), -far, far);
    // From 2⁶⁶ on, atan x rounds to ±π/2 (and ±∞ gives it too).
    let huge = ax.ge(L::splat(7.378697629483820646e19));
    let half_pi = L::splat(ATAN_HI[3] + ATAN_LO[3]);
    let far = L::select(
        huge,
        L::select(x.is_sign_negative(), -half_pi, half_pi),
        far,
    );
    let value = L::select(small, near, far);
    L::select(x.eq(x), value, x)
}

/// `asin x`, within 1 ulp on `[−1, 1]`; NaN beyond (fdlibm's `asin`).
#[inline(always)]
pub fn asin<L: Lane>(x: L) -> L {
    const PIO2_HI: f64 = std::f64::consts::FRAC_PI_2;
    const PIO2_LO: f64 = 6.12323399573676603587e-17;
    const PIO4_HI: f64 = std::f64::consts::FRAC_PI_4;
    /// 0.975, as fdlibm's high word 0x3FEF3333 puts it.
    const STEEP: f64 = f64::from_bits(0x3FEF_3333_0000_0000);
    let one = L::splat(1.0);
    let two = L::splat(2.0);
    // asin(x) = x + x·R(x²) with R = P/Q, on |x| < 1/2 directly and beyond it on
    // t = (1 − |x|)/2 through asin(x) = π/2 − 2·asin(√t).
    let ax = x.abs();
    let near = x + x * asin_ratio(x * x);

    let t = (one - ax) * 0.5;
    let r = asin_ratio(t);
    let s = t.sqrt();
    let steep = L::splat(PIO2_HI) - (two * (s + s * r) - L::splat(PIO2_LO));
    let w = s.and_bits(0xFFFF_FFFF_0000_0000);
    let c = (t - w * w) / (s + w);
    let p = two * s * r - (L::splat(PIO2_LO) - two * c);
    let q = L::splat(PIO4_HI) - two * w;
    let middle = L::splat(PIO4_HI) - (p - q);
    let far = L::select(ax.ge(L::splat(STEEP)), steep, middle);
    let far = L::select(x.is_sign_negative(), -far, far);

    let value = L::select(ax.lt(L::splat(0.5)), near, far);
    let at_one = x * PIO2_HI + x * PIO2_LO;
    let value = L::select(ax.eq(one), at_one, value);
    L::select(ax.gt(one), L::splat(f64::NAN), value)
}

/// fdlibm's rational `R(t) = P(t)/Q(t)` for asin, with asin(x) = x + x·R(x²).
#[inline(always)]
fn asin_ratio<L: Lane>(t: L) -> L {
    const PS: [f64; 6] = [
        1.66666666666666657415e-01,
        -3.25565818622400915405e-01,
        2.01212532134862925881e-01,
        -4.00555345006794114027e-02,
        7.91534994289814532176e-04,
        3.47933107596021167570e-05,
    ];
    const QS: [f64; 4] = [
        -2.40339491173441421878e+00,
        2.02094576023350569471e+00,
        -6.88283971605453293030e-01,
        7.70381505559019352791e-02,
    ];
    let p = t * horner(t, PS);
    let q = t * horner(t, QS) + 1.0;
    p / q
}

/// `atan2(y, x)`, the angle of the point `(x, y)` in `[−π, π]`, within 1 ulp, with
/// C99's values for zeros and infinities (fdlibm's `atan2`).
#[inline(always)]
pub fn atan2<L: Lane>(y: L, x: L) -> L {
    const PI: f64 = std::f64::consts::PI;
    const PI_LO: f64 = 1.2246467991473531772e-16;
    const PI_O_2: f64 = std::f64::consts::FRAC_PI_2;
    const PI_O_4: f64 = std::f64::consts::FRAC_PI_4;
    let pi_lo = L::splat(PI_LO);
    let (negative_y, negative_x) = (y.is_sign_negative(), x.is_sign_negative());
    let z = atan((y / x).abs());
    // The quadrant, from the signs of x and y.
    let right = L::select(negative_y, -z, z);
    let left = L::select(
        negative_y,
        (z - pi_lo) - L::splat(PI),
        L::splat(PI) - (z - pi_lo),
    );
    let value = L::select(negative_x, left, right);

    let infinity = L::splat(f64::INFINITY);
    let (x_inf, y_inf) = (x.abs().eq(infinity), y.abs().eq(infinity));
    let both_inf = L::select(
        negative_x,
        signed(negative_y, 3.0 * PI_O_4),
        signed(negative_y, PI_O_4),
    );
    let value = L::select(x_inf & y_inf, both_inf, value);
    let value = L::select(y_inf & !x_inf, signed(negative_y, PI_O_2), value);
    let zero = L::splat(0.0);
    let value = L::select(x.eq(zero), signed(negative_y, PI_O_2), value);
    let on_axis = L::select(negative_x, signed(negative_y, PI), y);
    let value = L::select(y.eq(zero), on_axis, value);
    // A NaN argument comes back quieted, x's when both are: `x + y` would leave the
    // choice to the compiler's operand order.
    let value = L::select(y.eq(y), value, y + y);
    L::select(x.eq(x), value, x + x)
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
    let t = L::select(t.lt(zero), t + ly, t);
    // ±∞ gives NaN and NaN stays itself, whichever operand order the compiler chose
    // for the sums above (it decides which NaN, of which sign, comes out).
    let t = L::select(x.abs().lt(L::splat(f64::INFINITY)), t, L::splat(f64::NAN));
    L::select(x.eq(x), t, x)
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
                -f64::NAN,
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
                -f64::NAN,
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
                -f64::NAN,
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
    fn tan_is_within_one_ulp_of_std() {
        let xs = inputs(
            6,
            &[
                (-0.8, 0.8),
                (-1.6, 1.6),
                (-100.0, 100.0),
                (-1e5, 1e5),
                (-1e-9, 1e-9),
            ],
            &[
                0.0,
                -0.0,
                0.6744,
                -0.6745,
                std::f64::consts::FRAC_PI_4,
                std::f64::consts::FRAC_PI_2,
                1.5707963267948963,
                f64::NAN,
                -f64::NAN,
                f64::INFINITY,
            ],
        );
        let worst = worst_ulps(&xs, lanes_of!(tan), f64::tan);
        assert!(worst <= 1, "tan {worst} ulps");
        assert_eq!(tan(-0.0f64).to_bits(), (-0.0f64).to_bits());
    }

    #[test]
    fn atan_and_asin_are_within_one_ulp_of_std() {
        let xs = inputs(
            7,
            &[
                (-1.0, 1.0),
                (-3.0, 3.0),
                (-100.0, 100.0),
                (-1e20, 1e20),
                (-1e-9, 1e-9),
            ],
            &[
                0.0,
                -0.0,
                0.4375,
                0.6875,
                -1.1875,
                2.4375,
                7.378697629483820646e19,
                1e300,
                5e-324,
                f64::NAN,
                -f64::NAN,
                f64::INFINITY,
                f64::NEG_INFINITY,
            ],
        );
        let atan_worst = worst_ulps(&xs, lanes_of!(atan), f64::atan);
        let ps = inputs(
            8,
            &[
                (-1.0, 1.0),
                (-0.5, 0.5),
                (0.97, 1.0),
                (-1.0, -0.97),
                (-1e-9, 1e-9),
            ],
            &[
                0.0,
                -0.0,
                0.5,
                -0.5,
                0.975,
                f64::from_bits(0x3FEF_3333_0000_0000),
                1.0,
                -1.0,
                1.5,
                f64::NAN,
                -f64::NAN,
            ],
        );
        let asin_worst = worst_ulps(&ps, lanes_of!(asin), f64::asin);
        assert!(
            atan_worst <= 1 && asin_worst <= 1,
            "atan {atan_worst}, asin {asin_worst} ulps"
        );
    }

    /// atan2 on every instruction set, each `(y, x)` of `points`.
    struct Atan2<'a>(&'a [(f64, f64)]);

    impl LaneKernel for Atan2<'_> {
        type Output = Vec<f64>;
        #[inline(always)]
        fn run<L: Lane>(self) -> Vec<f64> {
            let mut out = Vec::with_capacity(self.0.len());
            for chunk in self.0.chunks_exact(L::WIDTH) {
                let y = L::from_fn(|i| chunk[i].0);
                let x = L::from_fn(|i| chunk[i].1);
                let angle = atan2(y, x);
                out.extend((0..L::WIDTH).map(|i| angle.get(i)));
            }
            out
        }
    }

    #[test]
    fn atan2_is_within_one_ulp_of_std_and_exact_on_the_axes() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let specials = [
            0.0,
            -0.0,
            1.0,
            -1.0,
            3.5,
            -1e-300,
            1e300,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            -f64::NAN,
        ];
        let mut points: Vec<(f64, f64)> = Vec::new();
        for &y in &specials {
            for &x in &specials {
                points.push((y, x));
            }
        }
        for (low, high) in [(-1.0, 1.0), (-100.0, 100.0), (-1e-5, 1e-5), (-1e10, 1e10)] {
            for _ in 0..40_000 {
                points.push((uniform(&mut rng, low, high), uniform(&mut rng, low, high)));
            }
        }
        for _ in 0..20_000 {
            let y = uniform(&mut rng, -1.0, 1.0);
            points.push((y, uniform(&mut rng, -1.0, 1.0) * 1e-30));
            points.push((y * 1e-30, uniform(&mut rng, -1.0, 1.0)));
        }
        points.resize(points.len().next_multiple_of(8), (0.5, 0.5));
        let scalar = dispatch(Isa::Scalar, Atan2(&points));
        for isa in Isa::available() {
            let wide = dispatch(isa, Atan2(&points));
            for ((p, a), b) in points.iter().zip(&scalar).zip(&wide) {
                assert_eq!(a.to_bits(), b.to_bits(), "{isa} at {p:?}");
            }
        }
        let mut worst = 0;
        for (&(y, x), &ours) in points.iter().zip(&scalar) {
            let std = y.atan2(x);
            if !x.is_finite() || !y.is_finite() || x == 0.0 || y == 0.0 {
                assert!(
                    ours.to_bits() == std.to_bits() || (ours.is_nan() && std.is_nan()),
                    "atan2({y:e}, {x:e}): ours {ours:e}, std {std:e}"
                );
            }
            worst = worst.max(ulps(ours, std));
        }
        assert!(worst <= 1, "atan2 {worst} ulps");
    }

    #[test]
    fn rem_euclid_is_std_s_exactly() {
        let two_pi = 2.0 * std::f64::consts::PI;
        let xs = inputs(
            5,
            &[(-10.0, 10.0), (-1e3, 1e3), (-1e7, 1e7)],
            &[
                0.0,
                two_pi,
                -two_pi,
                -1e-20,
                1e-20,
                3.0 * two_pi,
                f64::NAN,
                -f64::NAN,
                f64::INFINITY,
                f64::NEG_INFINITY,
            ],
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
