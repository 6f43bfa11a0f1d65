//! The standard normal quantile function Φ⁻¹, by Wichura's algorithm AS 241
//! (PPND16: "The percentage points of the normal distribution", Applied
//! Statistics 37(3), 477–484, 1988), accurate to about 1 part in 10¹⁶.
//!
//! Scenarios turn one uniform draw into one normal draw through this function, so
//! every normal costs exactly one number of the stream. That fixed consumption is
//! what lets any process jump straight to step `t` of scenario `i`; rejection
//! samplers (ziggurat, polar Box–Muller) consume a variable amount and would not.
//! In the central region (85% of draws) it is a single rational function. The tail's
//! logarithm is [`pegasus_lanes::math::ln`], not libm's, so every machine draws the
//! same normals.

use pegasus_lanes::{Lane, Mask, math};

/// Φ⁻¹(p) for `p` in the open interval (0, 1). Returns ±∞ at the end points.
pub fn standard_normal_quantile(p: f64) -> f64 {
    quantile(p)
}

/// [`standard_normal_quantile`] lane by lane: the same bits in every lane as the scalar
/// function. The tail (15% of draws) is computed only when some lane needs it, its far
/// part (`p` below about 10⁻¹¹) only when some lane reaches it, and every lane's ratio
/// of polynomials is one division: the numerators and denominators are selected first.
#[inline(always)]
pub fn quantile<L: Lane>(p: L) -> L {
    const SPLIT_CENTRAL: f64 = 0.425;
    const SPLIT_TAIL: f64 = 5.0;
    let q = p - L::splat(0.5);
    let central = q.abs().le(L::splat(SPLIT_CENTRAL));
    let r = L::splat(0.180625) - q * q;
    let (central_numerator, central_denominator) = (q * horner(&A, r), horner(&B, r));
    if central.all() {
        return central_numerator / central_denominator;
    }
    let negative = q.lt(L::splat(0.0));
    let tail = L::select(negative, p, L::splat(1.0) - p);
    let r = (-math::ln(tail)).sqrt();
    let near = r.le(L::splat(SPLIT_TAIL));
    let r_near = r - L::splat(1.6);
    let (mut numerator, mut denominator) = (horner(&C, r_near), horner(&D, r_near));
    if !(near | central).all() {
        let r_far = r - L::splat(SPLIT_TAIL);
        numerator = L::select(near, numerator, horner(&E, r_far));
        denominator = L::select(near, denominator, horner(&F, r_far));
    }
    let ratio = L::select(central, central_numerator, numerator)
        / L::select(central, central_denominator, denominator);
    let magnitude = L::select(tail.le(L::splat(0.0)), L::splat(f64::INFINITY), ratio);
    let tail_value = L::select(negative, -magnitude, magnitude);
    L::select(central, ratio, tail_value)
}

/// Evaluates `c[0] + c[1] x + … + c[7] x⁷` by Horner's rule, highest power first.
#[inline(always)]
fn horner<L: Lane>(c: &[f64; 8], x: L) -> L {
    let mut value = L::splat(c[7]);
    for &coefficient in c[..7].iter().rev() {
        value = value * x + L::splat(coefficient);
    }
    value
}

// AS 241 coefficients, lowest power first, with the digits as published.
#[allow(clippy::excessive_precision)]
const A: [f64; 8] = [
    3.387_132_872_796_366_608_0,
    1.331_416_678_917_843_774_5e2,
    1.971_590_950_306_551_442_7e3,
    1.373_169_376_550_946_112_5e4,
    4.592_195_393_154_987_145_7e4,
    6.726_577_092_700_870_085_3e4,
    3.343_057_558_358_812_810_5e4,
    2.509_080_928_730_122_672_7e3,
];
#[allow(clippy::excessive_precision)]
const B: [f64; 8] = [
    1.0,
    4.231_333_070_160_091_125_2e1,
    6.871_870_074_920_579_083_0e2,
    5.394_196_021_424_751_107_7e3,
    2.121_379_430_158_659_586_7e4,
    3.930_789_580_009_271_061_0e4,
    2.872_908_573_572_194_267_4e4,
    5.226_495_278_852_854_561_0e3,
];
#[allow(clippy::excessive_precision)]
const C: [f64; 8] = [
    1.423_437_110_749_683_577_34,
    4.630_337_846_156_545_295_90,
    5.769_497_221_460_691_405_50,
    3.647_848_324_763_204_605_04,
    1.270_458_252_452_368_382_58,
    2.417_807_251_774_506_117_70e-1,
    2.272_384_498_926_918_458_33e-2,
    7.745_450_142_783_414_076_40e-4,
];
#[allow(clippy::excessive_precision)]
const D: [f64; 8] = [
    1.0,
    2.053_191_626_637_758_821_87,
    1.676_384_830_183_803_849_40,
    6.897_673_349_851_000_045_50e-1,
    1.481_039_764_274_800_745_90e-1,
    1.519_866_656_361_645_719_66e-2,
    5.475_938_084_995_344_946_00e-4,
    1.050_750_071_644_416_843_24e-9,
];
#[allow(clippy::excessive_precision)]
const E: [f64; 8] = [
    6.657_904_643_501_103_777_20,
    5.463_784_911_164_114_369_90,
    1.784_826_539_917_291_335_80,
    2.965_605_718_285_048_912_30e-1,
    2.653_218_952_657_612_309_30e-2,
    1.242_660_947_388_078_438_60e-3,
    2.711_555_568_743_487_578_15e-5,
    2.010_334_399_292_288_132_65e-7,
];
#[allow(clippy::excessive_precision)]
const F: [f64; 8] = [
    1.0,
    5.998_322_065_558_879_376_90e-1,
    1.369_298_809_227_358_053_10e-1,
    1.487_536_129_085_061_485_25e-2,
    7.868_691_311_456_132_591_00e-4,
    1.846_318_317_510_054_681_80e-5,
    1.421_511_758_316_445_888_70e-7,
    2.044_263_103_389_939_785_64e-15,
];

#[cfg(test)]
mod tests {
    use super::standard_normal_quantile as quantile;

    /// Reference values from Python's `statistics.NormalDist().inv_cdf` (CPython 3.11),
    /// an independent implementation, in all three regions of the algorithm.
    #[test]
    fn matches_an_independent_implementation() {
        let cases: [(f64, f64); 9] = [
            (0.5, 0.0),
            (0.975, 1.9599639845400536),
            (0.025, -1.9599639845400538),
            (0.8413447460685429, 1.0),
            (0.07, -1.4757910281791702),
            (1e-5, -4.2648907939228256),
            (1e-12, -7.034483825301132),
            (1.0 - 1e-9, 5.997807019601638),
            (1e-300, -37.0470962993612),
        ];
        for (p, expected) in cases {
            let got = quantile(p);
            let tolerance = 2e-15 * expected.abs().max(1.0);
            assert!(
                (got - expected).abs() <= tolerance,
                "Φ⁻¹({p}) = {got}, expected {expected}"
            );
        }
    }

    #[test]
    fn is_odd_and_infinite_at_the_ends() {
        // Powers of two, so that 1 − p is exact.
        for p in [0.25, 0.125, 2f64.powi(-20), 2f64.powi(-40)] {
            assert_eq!(quantile(p), -quantile(1.0 - p));
        }
        assert_eq!(quantile(0.0), f64::NEG_INFINITY);
        assert_eq!(quantile(1.0), f64::INFINITY);
    }
}
