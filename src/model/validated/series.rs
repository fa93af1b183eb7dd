//! Truncated Taylor series with interval coefficients: automatic differentiation of order
//! [`ORDER`] (Moore 1966; the recurrences of Griewank & Walther, *Evaluating Derivatives*,
//! 2nd ed., Table 13.2). A series `c_0 + c_1 t + ... + c_5 t^5` whose `c_0` is a box encloses,
//! for every point of the box, the Taylor coefficients of the function composed along any curve
//! with those coefficients. Functions that are not smooth on the box (`abs` and `min`/`max` at
//! their kinks, `sqrt` and `log` at or below 0, `tan` at a pole, a division by an interval that
//! holds 0) make the series *undefined*, which every later operation keeps.

use std::ops::{Add, Div, Mul, Neg, Sub};

use super::scalar::Scalar;
use crate::math::interval::Interval;

/// The highest Taylor order kept: RK4's local error is the fifth-order term.
pub const ORDER: usize = 5;
const K: usize = ORDER + 1;
const ZERO: Interval = Interval { lo: 0.0, hi: 0.0 };

/// `c_0 + c_1 t + ... + c_ORDER t^ORDER`, or undefined.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Series {
    /// The coefficients, lowest order first.
    pub c: [Interval; K],
    /// Whether every operation that made it was defined and smooth on its arguments.
    pub defined: bool,
}

impl Series {
    /// The constant `value`.
    pub fn constant(value: Interval) -> Series {
        let mut c = [ZERO; K];
        c[0] = value;
        Series { c, defined: value.is_finite() }
    }

    /// The independent variable `t` around the base points `at`: `at + 1 · (t - at)`.
    pub fn variable(at: Interval) -> Series {
        let mut s = Series::constant(at);
        s.c[1] = Interval::point(1.0);
        s
    }

    fn undefined() -> Series {
        Series { c: [ZERO; K], defined: false }
    }

    fn with(c: [Interval; K], defined: bool) -> Series {
        Series { c, defined: defined && c.iter().all(|i| i.is_finite()) }
    }

    fn map(self, f: impl Fn(Interval) -> Interval) -> Series {
        let mut c = self.c;
        c.iter_mut().for_each(|x| *x = f(*x));
        Series::with(c, self.defined)
    }

    /// The product's coefficient `k` from the factors' coefficients.
    fn cauchy(a: &[Interval; K], b: &[Interval; K], k: usize) -> Interval {
        (0..=k).fold(ZERO, |sum, i| sum + a[i] * b[k - i])
    }

    /// `Σ_{j=1}^{k} j a_j w_{k-j}`, divided by `k`: the recurrence of every `g(a)` with
    /// `g' = w(a)` (the coefficient `k` of `∫ w da`).
    fn chain(a: &[Interval; K], w: &[Interval; K], k: usize) -> Option<Interval> {
        let sum = (1..=k).fold(ZERO, |sum, j| sum + a[j].scale(j as f64) * w[k - j]);
        sum.checked_div(Interval::point(k as f64))
    }

    /// `s = g(a)` with `s' = w(s) a'`, for `w(s) = 1 + sign s²` (`tan`: `+1`, `tanh`: `-1`).
    fn tangent(self, base: Option<Interval>, sign: f64) -> Series {
        let Some(t0) = base.filter(|_| self.defined) else { return Series::undefined() };
        let (mut t, mut w) = ([ZERO; K], [ZERO; K]);
        t[0] = t0;
        for k in 1..K {
            let m = k - 1;
            // `t_0²` as a square (the product `t_0 t_0` would not know the factors are equal).
            let square = if m == 0 { t[0].square() } else { Series::cauchy(&t, &t, m) }.scale(sign);
            w[m] = if m == 0 { Interval::point(1.0) + square } else { square };
            match Series::chain(&self.c, &w, k) {
                Some(v) => t[k] = v,
                None => return Series::undefined(),
            }
        }
        Series::with(t, true)
    }

    /// `sin(a)` and `cos(a)` together.
    fn sin_cos(self) -> (Series, Series) {
        if !self.defined {
            return (Series::undefined(), Series::undefined());
        }
        let (mut s, mut c) = ([ZERO; K], [ZERO; K]);
        s[0] = self.c[0].sin();
        c[0] = self.c[0].cos();
        for k in 1..K {
            match (Series::chain(&self.c, &c, k), Series::chain(&self.c, &s, k)) {
                (Some(sk), Some(ck)) => (s[k], c[k]) = (sk, -ck),
                _ => return (Series::undefined(), Series::undefined()),
            }
        }
        (Series::with(s, true), Series::with(c, true))
    }

    /// `1 / self`.
    fn recip(self) -> Series {
        Series::constant(Interval::point(1.0)) / self
    }
}

impl Add for Series {
    type Output = Series;
    fn add(self, o: Series) -> Series {
        let mut c = self.c;
        c.iter_mut().zip(o.c).for_each(|(a, b)| *a = *a + b);
        Series::with(c, self.defined && o.defined)
    }
}

impl Sub for Series {
    type Output = Series;
    fn sub(self, o: Series) -> Series {
        let mut c = self.c;
        c.iter_mut().zip(o.c).for_each(|(a, b)| *a = *a - b);
        Series::with(c, self.defined && o.defined)
    }
}

impl Neg for Series {
    type Output = Series;
    fn neg(self) -> Series {
        self.map(Interval::neg)
    }
}

impl Mul for Series {
    type Output = Series;
    fn mul(self, o: Series) -> Series {
        let mut c = [ZERO; K];
        for (k, ck) in c.iter_mut().enumerate() {
            *ck = Series::cauchy(&self.c, &o.c, k);
        }
        Series::with(c, self.defined && o.defined)
    }
}

impl Div for Series {
    type Output = Series;
    /// `q = a / b`: `q_k = (a_k - Σ_{i=1}^{k} b_i q_{k-i}) / b_0`.
    fn div(self, b: Series) -> Series {
        if !(self.defined && b.defined) {
            return Series::undefined();
        }
        let mut q = [ZERO; K];
        for k in 0..K {
            let sum = (1..=k).fold(ZERO, |sum, i| sum + b.c[i] * q[k - i]);
            match (self.c[k] - sum).checked_div(b.c[0]) {
                Some(v) => q[k] = v,
                None => return Series::undefined(),
            }
        }
        Series::with(q, true)
    }
}

impl Scalar for Series {
    fn num(v: f64) -> Self {
        Series::constant(Interval::point(v))
    }

    fn folded(_: f64, exact: Interval) -> Self {
        Series::constant(exact)
    }

    fn sin(self) -> Self {
        self.sin_cos().0
    }

    fn cos(self) -> Self {
        self.sin_cos().1
    }

    fn tan(self) -> Self {
        self.tangent(self.c[0].tan(), 1.0)
    }

    fn tanh(self) -> Self {
        self.tangent(Some(self.c[0].tanh()), -1.0)
    }

    /// `t' = a' / (1 + a²)`: `k t_k d_0 = k a_k - Σ_{j=1}^{k-1} j t_j d_{k-j}`, `d = 1 + a²`.
    fn atan(self) -> Self {
        if !self.defined {
            return Series::undefined();
        }
        let mut d = Series::num(1.0) + self * self;
        d.c[0] = Interval::point(1.0) + self.c[0].square();
        let mut t = [ZERO; K];
        t[0] = self.c[0].atan();
        for k in 1..K {
            let sum = (1..k).fold(ZERO, |sum, j| sum + t[j].scale(j as f64) * d.c[k - j]);
            match (self.c[k].scale(k as f64) - sum).checked_div(d.c[0].scale(k as f64)) {
                Some(v) => t[k] = v,
                None => return Series::undefined(),
            }
        }
        Series::with(t, d.defined)
    }

    /// `e' = e a'`: `e_k = (1/k) Σ_{j=1}^{k} j a_j e_{k-j}`.
    fn exp(self) -> Self {
        if !self.defined {
            return Series::undefined();
        }
        let mut e = [ZERO; K];
        e[0] = self.c[0].exp();
        for k in 1..K {
            match Series::chain(&self.c, &e, k) {
                Some(v) => e[k] = v,
                None => return Series::undefined(),
            }
        }
        Series::with(e, true)
    }

    /// `l' = a' / a`: `l_k = (a_k - (1/k) Σ_{j=1}^{k-1} j l_j a_{k-j}) / a_0`.
    fn ln(self) -> Self {
        let Some(l0) = self.c[0].ln().filter(|_| self.defined) else { return Series::undefined() };
        let mut l = [ZERO; K];
        l[0] = l0;
        for k in 1..K {
            let sum = (1..k).fold(ZERO, |sum, j| sum + l[j].scale(j as f64) * self.c[k - j]);
            let next = sum
                .checked_div(Interval::point(k as f64))
                .and_then(|s| (self.c[k] - s).checked_div(self.c[0]));
            match next {
                Some(v) => l[k] = v,
                None => return Series::undefined(),
            }
        }
        Series::with(l, true)
    }

    /// `r² = a`: `r_k = (a_k - Σ_{j=1}^{k-1} r_j r_{k-j}) / (2 r_0)`, with `r_0 > 0`.
    fn sqrt(self) -> Self {
        let Some(r0) = self.c[0].sqrt().filter(|r| self.defined && r.lo > 0.0) else {
            return Series::undefined();
        };
        let mut r = [ZERO; K];
        r[0] = r0;
        for k in 1..K {
            let sum = (1..k).fold(ZERO, |sum, j| sum + r[j] * r[k - j]);
            match (self.c[k] - sum).checked_div(r0.scale(2.0)) {
                Some(v) => r[k] = v,
                None => return Series::undefined(),
            }
        }
        Series::with(r, true)
    }

    /// `±a` where the sign of `a_0` is fixed; undefined at the kink.
    fn abs(self) -> Self {
        if self.c[0].lo > 0.0 {
            self
        } else if self.c[0].hi < 0.0 {
            -self
        } else {
            Series::undefined()
        }
    }

    fn min(self, other: Self) -> Self {
        if self.c[0].hi < other.c[0].lo {
            Series::with(self.c, self.defined && other.defined)
        } else if other.c[0].hi < self.c[0].lo {
            Series::with(other.c, self.defined && other.defined)
        } else {
            Series::undefined()
        }
    }

    fn max(self, other: Self) -> Self {
        -((-self).min(-other))
    }

    /// By squaring (the real power is the product, however `f64` rounds it).
    fn powi(self, n: i32) -> Self {
        if n < 0 {
            return match n.checked_neg() {
                Some(m) => self.powi(m).recip(),
                None => Series::undefined(),
            };
        }
        let (mut result, mut base, mut e) = (Series::num(1.0), self, n as u32);
        while e > 0 {
            if e & 1 == 1 {
                result = result * base;
            }
            e >>= 1;
            if e > 0 {
                base = base * base;
            }
        }
        // The constant term as the interval power (even powers are never negative), which the
        // products' enclosure holds too: both are sound, and this one is tight.
        if let Some(power) = self.c[0].powi(n) {
            result.c[0] = Interval::new(result.c[0].lo.max(power.lo), result.c[0].hi.min(power.hi));
        }
        result
    }
}
