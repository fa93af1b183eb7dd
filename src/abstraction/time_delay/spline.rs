//! The spline hat functions of Section 4.3 (the interpolation behind eq. (16)-(17)), with the
//! paper's typos corrected (THEORY.md 7.10): on `[a, b]` with knot spacing `h`,
//! `s_j(t) = max(0, 1 - |t - (a + j h)| / h)`, `j = 0..=N+1`. They form a partition of unity and
//! their combination `Σ_j q_j s_j` is the piecewise-linear curve through the knots `(a + j h, q_j)`,
//! which reproduces affine functions exactly.

/// Hat functions on `[a, a + (n_knots - 1) h]` with `n_knots` knots.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hats {
    /// The first knot `a`, s.
    pub start_secs: f64,
    /// The knot spacing `h`, s (> 0).
    pub spacing_secs: f64,
    /// Number of knots `N + 2` (at least 1).
    pub n_knots: usize,
}

impl Hats {
    /// `s_j(t)`.
    pub fn hat(&self, j: usize, t_secs: f64) -> f64 {
        let knot = self.start_secs + j as f64 * self.spacing_secs;
        (1.0 - (t_secs - knot).abs() / self.spacing_secs).max(0.0)
    }

    /// `Σ_j values[j] s_j(t)`, the piecewise-linear interpolant of the knot values (constant
    /// beyond the end knots, so that it is defined on all of `[a, b]` even with one knot).
    pub fn interpolate(&self, values: &[f64], t_secs: f64) -> f64 {
        if self.n_knots == 1 {
            return values[0];
        }
        let end = self.start_secs + (self.n_knots - 1) as f64 * self.spacing_secs;
        let t = t_secs.clamp(self.start_secs, end);
        (0..self.n_knots).map(|j| values[j] * self.hat(j, t)).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const HATS: Hats = Hats { start_secs: -0.4, spacing_secs: 0.2, n_knots: 3 };

    #[test]
    fn hats_are_a_partition_of_unity_and_cardinal() {
        for k in 0..=40 {
            let t = -0.4 + 0.01 * k as f64;
            let sum: f64 = (0..3).map(|j| HATS.hat(j, t)).sum();
            assert!((sum - 1.0).abs() < 1e-12, "t = {t}: {sum}");
        }
        for j in 0..3 {
            for k in 0..3 {
                let v = HATS.hat(j, -0.4 + 0.2 * k as f64);
                assert!((v - if j == k { 1.0 } else { 0.0 }).abs() < 1e-12);
            }
        }
        // The corrected end hat s_{N+1}(t) = 1 + (t - b)/h: 0.5 halfway into the last interval.
        assert!((HATS.hat(2, -0.1) - 0.5).abs() < 1e-12);
    }

    #[test]
    fn interpolant_reproduces_affine_functions() {
        let affine = |t: f64| 3.0 * t - 0.7;
        let values: Vec<f64> = (0..3).map(|j| affine(-0.4 + 0.2 * j as f64)).collect();
        for k in 0..=40 {
            let t = -0.4 + 0.01 * k as f64;
            assert!((HATS.interpolate(&values, t) - affine(t)).abs() < 1e-12);
        }
        let single = Hats { n_knots: 1, ..HATS };
        assert_eq!(single.interpolate(&[2.5], -0.3), 2.5);
    }
}
