//! Closed intervals of `f64` with outward rounding, for the validated integration mode
//! (`abstraction.integration = "validated"`). Rust has no directed rounding, so every operation
//! rounds to nearest and then moves each end one representable number outward: a
//! round-to-nearest result is within half an ulp of the exact value, so the widened interval
//! contains it. `sin` and `cos` are the platform's, whose error is below one ulp on the libms this
//! runs on; their ends move two representable numbers outward. Extremes inside an interval are
//! found with a margin, so that an interval within rounding of a peak counts it.

use std::f64::consts::{FRAC_PI_2, PI};
use std::ops::{Add, Mul, Neg, Sub};

/// The closed interval `[lo, hi]`, `lo <= hi`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval {
    /// Lower end.
    pub lo: f64,
    /// Upper end.
    pub hi: f64,
}

impl Add for Interval {
    type Output = Interval;
    /// `self + other`, rounded outward.
    fn add(self, other: Interval) -> Interval {
        outward(self.lo + other.lo, self.hi + other.hi)
    }
}

impl Sub for Interval {
    type Output = Interval;
    /// `self - other`, rounded outward.
    fn sub(self, other: Interval) -> Interval {
        outward(self.lo - other.hi, self.hi - other.lo)
    }
}

impl Neg for Interval {
    type Output = Interval;
    /// `-self` (exact).
    fn neg(self) -> Interval {
        Interval::new(-self.hi, -self.lo)
    }
}

impl Mul for Interval {
    type Output = Interval;
    /// `self · other`, rounded outward.
    fn mul(self, other: Interval) -> Interval {
        let p = [self.lo * other.lo, self.lo * other.hi, self.hi * other.lo, self.hi * other.hi];
        let lo = p.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = p.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        outward(lo, hi)
    }
}

/// `[lo, hi]` moved one representable number outward on each side.
fn outward(lo: f64, hi: f64) -> Interval {
    Interval { lo: lo.next_down(), hi: hi.next_up() }
}

impl Interval {
    /// The interval of one number (exact: no widening).
    pub fn point(x: f64) -> Self {
        Interval { lo: x, hi: x }
    }

    /// `[lo, hi]` as given (the caller guarantees `lo <= hi`).
    pub fn new(lo: f64, hi: f64) -> Self {
        Interval { lo, hi }
    }

    /// `[mid - rad, mid + rad]`, rounded outward.
    pub fn around(mid: f64, rad: f64) -> Self {
        outward(mid - rad, mid + rad)
    }

    /// The midpoint (rounded to nearest; inside the interval).
    pub fn mid(self) -> f64 {
        0.5 * self.lo + 0.5 * self.hi
    }

    /// An upper bound of the half-width, measured from [`Interval::mid`]: the interval lies in
    /// `mid ± rad`.
    pub fn rad(self) -> f64 {
        let m = self.mid();
        (m - self.lo).max(self.hi - m).next_up()
    }

    /// Whether both ends are finite.
    pub fn is_finite(self) -> bool {
        self.lo.is_finite() && self.hi.is_finite()
    }

    /// Each end moved out by `fraction` of the width plus `relative · (1 + |self|)`: the slack
    /// an iteration gives a box so that nearby boxes also lie inside (not a rounding bound).
    pub fn inflated(self, fraction: f64, relative: f64) -> Interval {
        let grow = fraction * (self.hi - self.lo) + relative * (1.0 + self.lo.abs().max(self.hi.abs()));
        Interval::new(self.lo - grow, self.hi + grow)
    }

    /// Whether `other` lies inside `self`.
    pub fn contains(self, other: Interval) -> bool {
        self.lo <= other.lo && other.hi <= self.hi
    }

    /// `c · self` for a number `c`.
    pub fn scale(self, c: f64) -> Interval {
        self.mul(Interval::point(c))
    }

    /// `sin` over the interval: the ends' values, and ±1 where a peak `π/2 + 2kπ` (or trough)
    /// lies inside (with a margin of 1e-9 rad for the rounding of the peak's position).
    pub fn sin(self) -> Interval {
        if !self.is_finite() || self.hi - self.lo >= 2.0 * PI {
            return Interval::new(-1.0, 1.0);
        }
        let (a, b) = (self.lo.sin(), self.hi.sin());
        let mut lo = a.min(b).next_down().next_down();
        let mut hi = a.max(b).next_up().next_up();
        let contains = |phase: f64| {
            // The first point phase + 2kπ at or above lo - margin.
            let k = ((self.lo - 1e-9 - phase) / (2.0 * PI)).ceil();
            phase + 2.0 * PI * k <= self.hi + 1e-9
        };
        if contains(FRAC_PI_2) {
            hi = 1.0;
        }
        if contains(-FRAC_PI_2) {
            lo = -1.0;
        }
        Interval::new(lo.max(-1.0), hi.min(1.0))
    }

    /// `cos` over the interval: `sin(x + π/2)`, with the shift rounded outward.
    pub fn cos(self) -> Interval {
        self.add(Interval::new(FRAC_PI_2.next_down(), FRAC_PI_2.next_up())).sin()
    }
}

/// Representable numbers each end of a libm result moves outward: glibc's documented errors
/// for `exp`, `ln`, `atan`, `tan` and `tanh` on x86-64 are at most 2 ulps (3 for `tan` in some
/// releases), so four covers them with room.
const LIBM_ULPS: usize = 4;

/// `x` moved `n` representable numbers down.
fn down(mut x: f64, n: usize) -> f64 {
    for _ in 0..n {
        x = x.next_down();
    }
    x
}

/// `x` moved `n` representable numbers up.
fn up(mut x: f64, n: usize) -> f64 {
    for _ in 0..n {
        x = x.next_up();
    }
    x
}

/// The image of a nondecreasing libm function `g` over `[lo, hi]`, widened by [`LIBM_ULPS`].
fn monotone(i: Interval, g: fn(f64) -> f64) -> Interval {
    Interval::new(down(g(i.lo), LIBM_ULPS), up(g(i.hi), LIBM_ULPS))
}

/// The functions of expression systems (`system.kind = "expression"`). Each returns `None`
/// where the function is undefined somewhere on the interval (a division by an interval that
/// holds 0, the logarithm or the square root of one reaching below 0, `tan` across a pole),
/// so that the caller refuses instead of guessing.
impl Interval {
    /// The smallest interval holding both.
    pub fn hull(self, other: Interval) -> Interval {
        Interval::new(self.lo.min(other.lo), self.hi.max(other.hi))
    }

    /// Whether the interval holds `x`.
    pub fn holds(self, x: f64) -> bool {
        self.lo <= x && x <= self.hi
    }

    /// `self / other`, rounded outward; `None` if `other` holds 0.
    pub fn checked_div(self, other: Interval) -> Option<Interval> {
        if other.holds(0.0) || !other.is_finite() {
            return None;
        }
        let q = [self.lo / other.lo, self.lo / other.hi, self.hi / other.lo, self.hi / other.hi];
        let lo = q.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = q.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        Some(outward(lo, hi))
    }

    /// `self²`: `[0, max²]` when the interval holds 0 (the product `self · self` would not know
    /// both factors are the same number).
    pub fn square(self) -> Interval {
        if self.holds(0.0) {
            let m = self.lo.abs().max(self.hi.abs());
            Interval::new(0.0, (m * m).next_up())
        } else {
            let (a, b) = (self.lo * self.lo, self.hi * self.hi);
            Interval::new(a.min(b).next_down().max(0.0), a.max(b).next_up())
        }
    }

    /// `self^n` by squaring, each step rounded outward; `None` for `n < 0` when the interval
    /// holds 0.
    pub fn powi(self, n: i32) -> Option<Interval> {
        if n < 0 {
            return Interval::point(1.0).checked_div(self.powi(n.checked_neg()?)?);
        }
        let (mut result, mut base, mut e) = (Interval::point(1.0), self, n as u32);
        while e > 0 {
            if e & 1 == 1 {
                result = result.mul(base);
            }
            e >>= 1;
            if e > 0 {
                base = base.square();
            }
        }
        // An even power is never negative, whatever the rounding of the products.
        Some(if n % 2 == 0 { Interval::new(result.lo.max(0.0), result.hi) } else { result })
    }

    /// `sqrt`, correctly rounded by IEEE 754 and moved one number outward; `None` below 0.
    pub fn sqrt(self) -> Option<Interval> {
        (self.lo >= 0.0).then(|| Interval::new(self.lo.sqrt().next_down().max(0.0), self.hi.sqrt().next_up()))
    }

    /// `exp`.
    pub fn exp(self) -> Interval {
        let e = monotone(self, f64::exp);
        Interval::new(e.lo.max(0.0), e.hi)
    }

    /// The natural logarithm; `None` unless the interval lies above 0.
    pub fn ln(self) -> Option<Interval> {
        (self.lo > 0.0).then(|| monotone(self, f64::ln))
    }

    /// `atan`, within `[-π/2, π/2]` rounded outward.
    pub fn atan(self) -> Interval {
        let a = monotone(self, f64::atan);
        Interval::new(a.lo.max(-FRAC_PI_2.next_up()), a.hi.min(FRAC_PI_2.next_up()))
    }

    /// `tanh`, within `[-1, 1]`.
    pub fn tanh(self) -> Interval {
        let t = monotone(self, f64::tanh);
        Interval::new(t.lo.max(-1.0), t.hi.min(1.0))
    }

    /// `tan`; `None` if the interval reaches a pole `π/2 + kπ` (with a margin of 1e-9 rad for
    /// the rounding of the pole's position) or is not finite.
    pub fn tan(self) -> Option<Interval> {
        if !self.is_finite() || self.hi - self.lo >= PI {
            return None;
        }
        let k = ((self.lo - 1e-9 - FRAC_PI_2) / PI).ceil();
        let pole_inside = FRAC_PI_2 + PI * k <= self.hi + 1e-9;
        (!pole_inside).then(|| monotone(self, f64::tan))
    }

    /// `|self|` (exact).
    pub fn abs(self) -> Interval {
        if self.lo >= 0.0 {
            self
        } else if self.hi <= 0.0 {
            self.neg()
        } else {
            Interval::new(0.0, (-self.lo).max(self.hi))
        }
    }

    /// `min(self, other)` (exact).
    pub fn min(self, other: Interval) -> Interval {
        Interval::new(self.lo.min(other.lo), self.hi.min(other.hi))
    }

    /// `max(self, other)` (exact).
    pub fn max(self, other: Interval) -> Interval {
        Interval::new(self.lo.max(other.lo), self.hi.max(other.hi))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::SplitMix64;

    #[test]
    fn arithmetic_contains_every_exact_result_and_rounds_outward() {
        let a = Interval::new(1.0, 2.0);
        let b = Interval::new(-3.0, 0.5);
        assert!(a.add(b).contains(Interval::new(-2.0, 2.5)));
        assert!(a.add(b).lo < -2.0 && a.add(b).hi > 2.5, "rounded outward");
        assert!(a.sub(b).contains(Interval::new(0.5, 5.0)));
        assert!(a.mul(b).contains(Interval::new(-6.0, 1.0)));
        // 0.1 + 0.2 is not 0.3 in binary: the interval holds the exact sum of the two doubles.
        let s = Interval::point(0.1).add(Interval::point(0.2));
        assert!(s.lo < 0.1 + 0.2 && 0.1 + 0.2 < s.hi);
        let r = Interval::new(-1.0, 3.0);
        assert!(r.mid() - r.rad() <= -1.0 && r.mid() + r.rad() >= 3.0);
    }

    #[test]
    fn sin_and_cos_find_the_peaks_inside() {
        let s = Interval::new(1.0, 2.0).sin(); // holds pi/2
        assert_eq!(s.hi, 1.0);
        assert!(s.lo <= 1.0f64.sin() && s.lo > 0.8);
        let s = Interval::new(-2.0, -1.0).sin(); // holds -pi/2
        assert_eq!(s.lo, -1.0);
        let c = Interval::new(-0.5, 0.5).cos(); // holds 0
        assert_eq!(c.hi, 1.0);
        assert!(c.lo <= 0.5f64.cos());
        let c = Interval::new(3.0, 3.5).cos(); // holds pi
        assert_eq!(c.lo, -1.0);
        assert_eq!(Interval::new(0.0, 7.0).sin(), Interval::new(-1.0, 1.0));
    }

    /// Random intervals, random points inside: every function's value at the point lies in the
    /// function's interval.
    #[test]
    fn enclosures_hold_at_random_points() {
        let mut rng = SplitMix64::new(5);
        for _ in 0..20_000 {
            let (c, w) = (rng.uniform(-10.0, 10.0), rng.uniform(0.0, 3.0));
            let x = Interval::new(c - w, c + w);
            let y = Interval::new(c * 0.3 - w, c * 0.3 + 2.0 * w);
            let (p, q) = (rng.uniform(x.lo, x.hi), rng.uniform(y.lo, y.hi));
            let inside = |i: Interval, v: f64| i.lo <= v && v <= i.hi;
            assert!(inside(x.sin(), p.sin()), "sin {x:?} at {p}");
            assert!(inside(x.cos(), p.cos()), "cos {x:?} at {p}");
            assert!(inside(x.mul(y), p * q) && inside(x.add(y), p + q) && inside(x.sub(y), p - q));
        }
    }

    /// The functions of expression systems: at random points inside random intervals, the
    /// value lies in the interval's image; the undefined cases are refused.
    #[test]
    fn expression_functions_hold_at_random_points_and_refuse_where_undefined() {
        let mut rng = SplitMix64::new(11);
        let inside = |i: Option<Interval>, v: f64| i.is_none_or(|i| i.holds(v));
        for _ in 0..20_000 {
            let (c, w) = (rng.uniform(-4.0, 4.0), rng.uniform(0.0, 1.5));
            let x = Interval::new(c - w, c + w);
            let y = Interval::new(0.5 * c - 0.3 * w, 0.5 * c + w);
            let (p, q) = (rng.uniform(x.lo, x.hi), rng.uniform(y.lo, y.hi));
            assert!(inside(x.checked_div(y), p / q), "{x:?} / {y:?} at {p} / {q}");
            for n in -3..=5 {
                assert!(inside(x.powi(n), p.powi(n)), "{x:?}^{n} at {p}");
            }
            assert!(x.square().holds(p * p) && x.exp().holds(p.exp()) && x.atan().holds(p.atan()));
            assert!(x.tanh().holds(p.tanh()) && x.abs().holds(p.abs()) && x.neg().holds(-p));
            assert!(x.min(y).holds(p.min(q)) && x.max(y).holds(p.max(q)));
            assert!(inside(x.sqrt(), p.sqrt()) && inside(x.ln(), p.ln()) && inside(x.tan(), p.tan()));
        }
        assert_eq!(Interval::new(-1.0, 1.0).checked_div(Interval::new(-0.1, 0.2)), None);
        assert_eq!(Interval::new(-0.1, 1.0).sqrt(), None);
        assert_eq!(Interval::new(0.0, 1.0).ln(), None);
        assert_eq!(Interval::new(1.0, 2.0).tan(), None, "holds pi/2");
        assert!(Interval::new(-1.0, 1.0).tan().is_some());
        assert_eq!(Interval::new(-2.0, 1.0).square().lo, 0.0);
        assert_eq!(Interval::new(-2.0, 1.0).powi(2).map(|i| i.lo), Some(0.0));
        assert_eq!(Interval::new(-2.0, 1.0).powi(-1), None);
    }
}
