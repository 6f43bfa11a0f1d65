//! [`Counted`]: the lane of width 1 that counts the operations a kernel performs, for
//! the roofline of `cargo bench --bench roofline`: a kernel's step run once on it
//! gives the step's operations from the code itself, class by class.

use std::cell::Cell;
use std::ops::{Add, BitAnd, BitOr, Div, Mul, Neg, Not, Sub};

use crate::{Lane, Mask};

/// What one lane operation costs on a vector unit, by class.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Operations {
    /// Additions, subtractions, multiplications and negations: the flops.
    pub arithmetic: u64,
    /// Divisions and square roots: the divider's, much slower than the rest.
    pub divisions: u64,
    /// Comparisons, selects, mask logic, rounding to f32 and bit moves: no flops,
    /// but each is an instruction on the same ports.
    pub other: u64,
}

impl Operations {
    /// Every operation.
    pub fn total(self) -> u64 {
        self.arithmetic + self.divisions + self.other
    }
}

thread_local! {
    static COUNT: Cell<Operations> = const { Cell::new(Operations { arithmetic: 0, divisions: 0, other: 0 }) };
}

/// The operations `f` performs on [`Counted`] lanes (on this thread).
pub fn count(f: impl FnOnce()) -> Operations {
    let before = COUNT.with(Cell::get);
    f();
    let after = COUNT.with(Cell::get);
    Operations {
        arithmetic: after.arithmetic - before.arithmetic,
        divisions: after.divisions - before.divisions,
        other: after.other - before.other,
    }
}

fn tally(class: fn(&mut Operations) -> &mut u64) {
    COUNT.with(|count| {
        let mut now = count.get();
        *class(&mut now) += 1;
        count.set(now);
    });
}

fn arithmetic() {
    tally(|o| &mut o.arithmetic);
}
fn division() {
    tally(|o| &mut o.divisions);
}
fn other() {
    tally(|o| &mut o.other);
}

/// An f64 whose every operation is counted; it computes what `f64` computes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Counted(pub f64);

/// A truth value whose every operation is counted.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CountedMask(pub bool);

macro_rules! counted_operators {
    ($($trait:ident $method:ident $class:ident),*) => {$(
        impl $trait for Counted {
            type Output = Counted;
            fn $method(self, other: Counted) -> Counted {
                $class();
                Counted(self.0.$method(other.0))
            }
        }
        impl $trait<f64> for Counted {
            type Output = Counted;
            fn $method(self, other: f64) -> Counted {
                $class();
                Counted(self.0.$method(other))
            }
        }
    )*};
}

counted_operators!(Add add arithmetic, Sub sub arithmetic, Mul mul arithmetic, Div div division);

impl Neg for Counted {
    type Output = Counted;
    fn neg(self) -> Counted {
        arithmetic();
        Counted(-self.0)
    }
}

impl Lane for Counted {
    const WIDTH: usize = 1;
    type Mask = CountedMask;

    fn splat(x: f64) -> Counted {
        Counted(x)
    }
    fn from_fn(mut f: impl FnMut(usize) -> f64) -> Counted {
        Counted(f(0))
    }
    fn get(self, _: usize) -> f64 {
        self.0
    }
    fn set(&mut self, _: usize, x: f64) {
        self.0 = x;
    }
    fn sqrt(self) -> Counted {
        division();
        Counted(self.0.sqrt())
    }
    fn abs(self) -> Counted {
        other();
        Counted(self.0.abs())
    }
    fn round_to_f32(self) -> Counted {
        // Two conversions: to f32 and back.
        other();
        other();
        Counted(self.0.round_to_f32())
    }
    fn and_bits(self, mask: u64) -> Counted {
        other();
        Counted(self.0.and_bits(mask))
    }
    fn is_sign_negative(self) -> CountedMask {
        other();
        CountedMask(self.0.is_sign_negative())
    }
    fn lt(self, o: Counted) -> CountedMask {
        other();
        CountedMask(self.0 < o.0)
    }
    fn le(self, o: Counted) -> CountedMask {
        other();
        CountedMask(self.0 <= o.0)
    }
    fn gt(self, o: Counted) -> CountedMask {
        other();
        CountedMask(self.0 > o.0)
    }
    fn ge(self, o: Counted) -> CountedMask {
        other();
        CountedMask(self.0 >= o.0)
    }
    fn eq(self, o: Counted) -> CountedMask {
        other();
        CountedMask(self.0 == o.0)
    }
    fn select(mask: CountedMask, if_true: Counted, if_false: Counted) -> Counted {
        other();
        if mask.0 { if_true } else { if_false }
    }
    fn exp2_int(k: Counted) -> Counted {
        // An add and a shift.
        arithmetic();
        other();
        Counted(f64::exp2_int(k.0))
    }
    fn split_exponent(self) -> (Counted, Counted) {
        // The mantissa's and and or, the exponent's shift, and and or, then two
        // subtractions that make it a number.
        for _ in 0..5 {
            other();
        }
        arithmetic();
        arithmetic();
        let (m, e) = self.0.split_exponent();
        (Counted(m), Counted(e))
    }
}

impl BitAnd for CountedMask {
    type Output = CountedMask;
    fn bitand(self, o: CountedMask) -> CountedMask {
        other();
        CountedMask(self.0 & o.0)
    }
}

impl BitOr for CountedMask {
    type Output = CountedMask;
    fn bitor(self, o: CountedMask) -> CountedMask {
        other();
        CountedMask(self.0 | o.0)
    }
}

impl Not for CountedMask {
    type Output = CountedMask;
    fn not(self) -> CountedMask {
        other();
        CountedMask(!self.0)
    }
}

impl Mask for CountedMask {
    const WIDTH: usize = 1;
    fn splat(b: bool) -> CountedMask {
        CountedMask(b)
    }
    fn from_fn(mut f: impl FnMut(usize) -> bool) -> CountedMask {
        CountedMask(f(0))
    }
    fn get(self, _: usize) -> bool {
        self.0
    }
    fn any(self) -> bool {
        other();
        self.0
    }
    fn all(self) -> bool {
        other();
        self.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math;

    #[test]
    fn each_operation_is_counted_in_its_class() {
        let ops = count(|| {
            let x = Counted(1.5) + Counted(2.0) * 3.0;
            let y = -(x / Counted(2.0)).sqrt();
            let m = x.lt(y) | !y.ge(x);
            let _ = Counted::select(m, x, y).round_to_f32();
        });
        assert_eq!(
            ops,
            Operations {
                arithmetic: 3,
                divisions: 2,
                // Two comparisons, a not, an or, a select, and the rounding's two.
                other: 7,
            }
        );
        assert_eq!(ops.total(), 12);
    }

    /// A kernel on counted lanes computes what it computes on f64: the count changes
    /// nothing.
    #[test]
    fn counted_lanes_give_the_f64_bits() {
        for x in [0.3, -2.5, 7.0, 1e-8, 40.0] {
            let mut counted = (Counted(0.0), Counted(0.0));
            let ops = count(|| counted = math::sin_cos(Counted(x)));
            let (s, c) = math::sin_cos(x);
            assert_eq!(counted.0.0.to_bits(), s.to_bits());
            assert_eq!(counted.1.0.to_bits(), c.to_bits());
            assert!(ops.arithmetic > 10, "{x}: {ops:?}");
        }
    }
}
