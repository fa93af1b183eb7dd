//! Closed intervals of `f64` with outward rounding, for the validated integration mode
//! (`abstraction.integration = "validated"`). Rust has no directed rounding, so every operation
//! rounds to nearest and then moves each end one representable number outward: a
//! round-to-nearest result is within half an ulp of the exact value, so the widened interval
//! contains it. `sin` and `cos` are the platform's, whose error is below one ulp on the libms this
//! runs on; their ends move two representable numbers outward. Extremes inside an interval are
//! found with a margin, so that an interval within rounding of a peak counts it.

use std::f64::consts::{FRAC_PI_2, PI};
use std::ops::{Add, Mul, Sub};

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
}
