//! Running error analysis of `f64` code over a box: each value carries the range of its exact
//! (real) counterpart over the box and a bound on how far the `f64` result can be from it,
//! propagated through each operation by the mean-value theorem and increased by that
//! operation's own rounding (Higham, *Accuracy and Stability of Numerical Algorithms*, 2nd ed.,
//! §2.2 and §3.3). The facts it rests on:
//!
//! - `+ - * /` and `sqrt` are IEEE 754 round-to-nearest: relative error at most `u = 2^-53`,
//!   plus `2^-1074` absolute for a subnormal product or quotient; negation, `abs`, `min` and
//!   `max` are exact; Rust never contracts `a * b + c` into a fused multiply-add.
//! - `sin`, `cos`, `tan`, `atan`, `exp`, `ln` and `tanh` are the platform libm's, within
//!   [`LIBM_ULPS`] units in the last place (glibc documents at most 2 on x86-64).
//! - `powi(n)` (compiler-rt's `__powidf2`, binary powering) has relative error at most
//!   `(|n| + 1) u / (1 - (|n| + 1) u)`.

use std::ops::{Add, Div, Mul, Neg, Sub};

use super::scalar::{Scalar, mag, mig};
use crate::math::interval::Interval;

/// The unit roundoff of round-to-nearest doubles.
const U: f64 = f64::EPSILON / 2.0;
/// The smallest positive subnormal: the absolute error of an underflowing product or quotient.
const ETA: f64 = 5e-324;
/// The libm functions' error allowed, in units in the last place (as [`Interval`]'s).
pub const LIBM_ULPS: f64 = 4.0;

/// A computed `f64` and what is known of it over a box of arguments.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rounded {
    /// The range of the exact value over the box.
    pub range: Interval,
    /// A bound on `|computed - exact|`.
    pub err: f64,
    /// Whether every operation was defined on its arguments.
    pub defined: bool,
}

/// `x`, rounded up with room for the dozen roundings of an error formula: each has relative
/// error `u`, far below the `2^-40` allowed here.
fn up(x: f64) -> f64 {
    (x * (1.0 + 1.0 / (1u64 << 40) as f64)).next_up()
}

/// The interval widened by `e` on each side.
fn widen(i: Interval, e: f64) -> Interval {
    i + Interval::new(-e, e)
}

impl Rounded {
    /// An argument: the float given is the exact value of itself (error 0), anywhere in `range`.
    pub fn exact(range: Interval) -> Rounded {
        Rounded { range, err: 0.0, defined: range.is_finite() }
    }

    fn undefined() -> Rounded {
        Rounded { range: Interval::point(0.0), err: f64::INFINITY, defined: false }
    }

    /// The result of an operation whose exact value lies in `range`, whose computed operands
    /// move it by at most `propagated`, and which rounds with relative error `relative` (plus
    /// `absolute`).
    fn result(
        range: Option<Interval>,
        propagated: f64,
        relative: f64,
        absolute: f64,
        defined: bool,
    ) -> Rounded {
        match range {
            Some(range) if defined && range.is_finite() && propagated.is_finite() => {
                let computed = mag(widen(range, propagated));
                let err = up(propagated + relative * computed + absolute);
                Rounded { range, err, defined: err.is_finite() }
            }
            _ => Rounded::undefined(),
        }
    }

    /// The computed operand's range: the exact range widened by the error.
    fn computed(self) -> Interval {
        widen(self.range, self.err)
    }

    /// A libm function `g` with derivative bound `slope` over the computed operand's range.
    fn libm(self, value: Option<Interval>, slope: Option<f64>) -> Rounded {
        match slope {
            Some(s) => {
                Rounded::result(value, s * self.err, LIBM_ULPS * 2.0 * U, LIBM_ULPS * ETA, self.defined)
            }
            None => Rounded::undefined(),
        }
    }
}

impl Add for Rounded {
    type Output = Rounded;
    fn add(self, o: Rounded) -> Rounded {
        Rounded::result(Some(self.range + o.range), self.err + o.err, U, 0.0, self.defined && o.defined)
    }
}

impl Sub for Rounded {
    type Output = Rounded;
    fn sub(self, o: Rounded) -> Rounded {
        Rounded::result(Some(self.range - o.range), self.err + o.err, U, 0.0, self.defined && o.defined)
    }
}

impl Neg for Rounded {
    type Output = Rounded;
    fn neg(self) -> Rounded {
        Rounded { range: -self.range, ..self }
    }
}

impl Mul for Rounded {
    type Output = Rounded;
    /// `|a'b' - ab| <= |a| e_b + |b| e_a + e_a e_b`.
    fn mul(self, o: Rounded) -> Rounded {
        let propagated = mag(self.range) * o.err + mag(o.range) * self.err + self.err * o.err;
        Rounded::result(Some(self.range * o.range), propagated, U, ETA, self.defined && o.defined)
    }
}

impl Div for Rounded {
    type Output = Rounded;
    /// `|a'/b' - a/b| <= e_a / |b'| + |a| e_b / (|b| |b'|)`, with `b'` and `b` away from 0.
    fn div(self, o: Rounded) -> Rounded {
        let (b, b_computed) = (mig(o.range), mig(o.computed()));
        if b_computed == 0.0 {
            return Rounded::undefined();
        }
        let propagated = self.err / b_computed + mag(self.range) * o.err / (b * b_computed);
        Rounded::result(self.range.checked_div(o.range), propagated, U, ETA, self.defined && o.defined)
    }
}

impl Scalar for Rounded {
    fn num(v: f64) -> Self {
        Rounded::exact(Interval::point(v))
    }

    /// The double's distance from the real number it stands for.
    fn folded(v: f64, exact: Interval) -> Self {
        let err = up(mag(exact - Interval::point(v)));
        Rounded { range: exact, err, defined: exact.is_finite() && v.is_finite() }
    }

    fn sin(self) -> Self {
        self.libm(Some(self.range.sin()), Some(1.0))
    }

    fn cos(self) -> Self {
        self.libm(Some(self.range.cos()), Some(1.0))
    }

    /// `tan' = 1 + tan²`.
    fn tan(self) -> Self {
        let slope = self.computed().tan().map(|t| mag(Interval::point(1.0) + t.square()));
        self.libm(self.range.tan(), slope)
    }

    fn atan(self) -> Self {
        self.libm(Some(self.range.atan()), Some(1.0))
    }

    fn exp(self) -> Self {
        self.libm(Some(self.range.exp()), Some(mag(self.computed().exp())))
    }

    /// `ln' = 1/x`.
    fn ln(self) -> Self {
        let low = mig(self.computed());
        let slope = (self.computed().lo > 0.0).then(|| 1.0 / low);
        self.libm(self.range.ln(), slope)
    }

    /// `sqrt' = 1/(2 sqrt)`; correctly rounded.
    fn sqrt(self) -> Self {
        let computed = self.computed();
        if computed.lo.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
            return Rounded::undefined();
        }
        let slope = 0.5 / computed.lo.sqrt().next_down();
        Rounded::result(self.range.sqrt(), slope * self.err, U, 0.0, self.defined)
    }

    fn tanh(self) -> Self {
        self.libm(Some(self.range.tanh()), Some(1.0))
    }

    fn abs(self) -> Self {
        Rounded { range: self.range.abs(), ..self }
    }

    fn min(self, o: Self) -> Self {
        let defined = self.defined && o.defined;
        Rounded { range: self.range.min(o.range), err: self.err.max(o.err), defined }
    }

    fn max(self, o: Self) -> Self {
        let defined = self.defined && o.defined;
        Rounded { range: self.range.max(o.range), err: self.err.max(o.err), defined }
    }

    /// `|a'^n - a^n| <= |n| sup|a|^{n-1} e_a`, then the powering's own error.
    fn powi(self, n: i32) -> Self {
        if n == 0 {
            return Rounded { range: Interval::point(1.0), err: 0.0, defined: self.defined };
        }
        let computed = self.computed();
        let slope = computed.powi(n - 1).map(|p| mag(p) * f64::from(n).abs());
        let steps = f64::from(n).abs() + 1.0;
        let relative = steps * U / (1.0 - steps * U);
        match slope {
            Some(s) => Rounded::result(self.range.powi(n), s * self.err, relative, ETA, self.defined),
            None => Rounded::undefined(),
        }
    }
}
