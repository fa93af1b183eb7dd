//! The arithmetic a vector field is written in. One generic function of a system gives its `f`
//! in `f64` (the flows), its Taylor coefficients over a box ([`Series`](super::Series)) and the
//! rounding errors of its `f64` evaluation over a box ([`Rounded`](super::Rounded)), operation
//! by operation the same: the proof is about the arithmetic the build really performs.

use std::ops::{Add, Div, Mul, Neg, Sub};

use crate::math::interval::Interval;

/// A number type for vector fields: `f64`, or an analysis of it.
pub trait Scalar:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Div<Output = Self> + Neg<Output = Self>
{
    /// The double `v` itself (a parameter, an input, a literal such as `2.0`).
    fn num(v: f64) -> Self;
    /// A constant folded at compile time: the double `v` that `f64` code computes with, and an
    /// enclosure of the real number it stands for (`1/3`).
    fn folded(v: f64, exact: Interval) -> Self;
    /// `sin`.
    fn sin(self) -> Self;
    /// `cos`.
    fn cos(self) -> Self;
    /// `tan`.
    fn tan(self) -> Self;
    /// `atan`.
    fn atan(self) -> Self;
    /// `exp`.
    fn exp(self) -> Self;
    /// The natural logarithm.
    fn ln(self) -> Self;
    /// `sqrt`.
    fn sqrt(self) -> Self;
    /// `tanh`.
    fn tanh(self) -> Self;
    /// `|self|`.
    fn abs(self) -> Self;
    /// `min(self, other)`.
    fn min(self, other: Self) -> Self;
    /// `max(self, other)`.
    fn max(self, other: Self) -> Self;
    /// `self^n` (Rust's `powi`).
    fn powi(self, n: i32) -> Self;
}

impl Scalar for f64 {
    fn num(v: f64) -> Self {
        v
    }
    fn folded(v: f64, _: Interval) -> Self {
        v
    }
    fn sin(self) -> Self {
        f64::sin(self)
    }
    fn cos(self) -> Self {
        f64::cos(self)
    }
    fn tan(self) -> Self {
        f64::tan(self)
    }
    fn atan(self) -> Self {
        f64::atan(self)
    }
    fn exp(self) -> Self {
        f64::exp(self)
    }
    fn ln(self) -> Self {
        f64::ln(self)
    }
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    fn tanh(self) -> Self {
        f64::tanh(self)
    }
    fn abs(self) -> Self {
        f64::abs(self)
    }
    fn min(self, other: Self) -> Self {
        f64::min(self, other)
    }
    fn max(self, other: Self) -> Self {
        f64::max(self, other)
    }
    fn powi(self, n: i32) -> Self {
        f64::powi(self, n)
    }
}

/// `max(|lo|, |hi|)`.
pub fn mag(i: Interval) -> f64 {
    i.lo.abs().max(i.hi.abs())
}

/// `min |x|` over the interval: 0 when it holds 0.
pub(crate) fn mig(i: Interval) -> f64 {
    if i.lo > 0.0 {
        i.lo
    } else if i.hi < 0.0 {
        -i.hi
    } else {
        0.0
    }
}
