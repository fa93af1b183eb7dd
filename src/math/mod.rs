//! Mathematical primitives: closed boxes, fixed-step RK4, the matrix exponential used by growth
//! bounds, intervals with outward rounding ([`interval`]), and a small deterministic random
//! number generator. Knows nothing about quantizers, cells or systems.

pub mod interval;

use nalgebra::DMatrix;

/// A closed axis-aligned box `[[lo, hi]]` in R^n (componentwise `lo <= hi`).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct BoxN {
    /// Lower corner.
    pub lo: Vec<f64>,
    /// Upper corner.
    pub hi: Vec<f64>,
}

impl BoxN {
    /// The box as one interval per axis.
    pub fn intervals(&self) -> Vec<interval::Interval> {
        self.lo.iter().zip(&self.hi).map(|(&lo, &hi)| interval::Interval::new(lo, hi)).collect()
    }

    /// The box `[[lo, hi]]`.
    pub fn new(lo: Vec<f64>, hi: Vec<f64>) -> Self {
        debug_assert_eq!(lo.len(), hi.len());
        BoxN { lo, hi }
    }

    /// The box `centre ± radius`.
    pub fn around(centre: &[f64], radius: &[f64]) -> Self {
        BoxN {
            lo: centre.iter().zip(radius).map(|(c, r)| c - r).collect(),
            hi: centre.iter().zip(radius).map(|(c, r)| c + r).collect(),
        }
    }

    /// Dimension n.
    pub fn dim(&self) -> usize {
        self.lo.len()
    }

    /// Whether the closed box contains the point.
    pub fn contains(&self, x: &[f64]) -> bool {
        x.iter().zip(self.lo.iter().zip(&self.hi)).all(|(v, (l, h))| *l <= *v && *v <= *h)
    }

    /// Whether `other` lies inside this closed box.
    pub fn contains_box(&self, other: &BoxN) -> bool {
        self.contains_bounds(&other.lo, &other.hi)
    }

    /// Whether the closed box `[lo, hi]` lies inside this one (a cell's bounds, without forming
    /// a box).
    pub fn contains_bounds(&self, lo: &[f64], hi: &[f64]) -> bool {
        (0..self.dim()).all(|i| self.lo[i] <= lo[i] && hi[i] <= self.hi[i])
    }

    /// Whether the two closed boxes intersect (touching counts).
    pub fn meets(&self, other: &BoxN) -> bool {
        (0..self.dim()).all(|i| self.lo[i] <= other.hi[i] && other.lo[i] <= self.hi[i])
    }

    /// The intersection of two closed boxes, if it is not empty.
    pub fn intersection(&self, other: &BoxN) -> Option<BoxN> {
        let lo: Vec<f64> = (0..self.dim()).map(|i| self.lo[i].max(other.lo[i])).collect();
        let hi: Vec<f64> = (0..self.dim()).map(|i| self.hi[i].min(other.hi[i])).collect();
        lo.iter().zip(&hi).all(|(l, h)| l <= h).then(|| BoxN::new(lo, hi))
    }

    /// The volume `prod_i (hi_i - lo_i)`.
    pub fn volume(&self) -> f64 {
        self.lo.iter().zip(&self.hi).map(|(l, h)| h - l).product()
    }

    /// The centre point.
    pub fn centre(&self) -> Vec<f64> {
        self.lo.iter().zip(&self.hi).map(|(l, h)| 0.5 * (l + h)).collect()
    }
}

/// Fixed-step classical Runge–Kutta integrator with reusable scratch buffers, so that a worker
/// integrating many trajectories allocates once.
#[derive(Debug, Clone)]
pub struct Rk4 {
    k1: Vec<f64>,
    k2: Vec<f64>,
    k3: Vec<f64>,
    k4: Vec<f64>,
    tmp: Vec<f64>,
}

/// [`Rk4::integrate`] for a state of fixed dimension `N`, on the stack: the same operations in
/// the same order, so the same result bit for bit, but the vector field can be inlined (the
/// abstraction build's hot path, [`crate::model::Dynamics::flow`]).
pub fn rk4_fixed<const N: usize>(
    rhs: impl Fn(&[f64; N], &mut [f64; N]),
    x: &mut [f64; N],
    duration_secs: f64,
    substeps: usize,
) {
    let steps = substeps.max(1);
    let h = duration_secs / steps as f64;
    let (mut k1, mut k2, mut k3, mut k4) = ([0.0; N], [0.0; N], [0.0; N], [0.0; N]);
    let mut tmp = [0.0; N];
    for _ in 0..steps {
        rhs(x, &mut k1);
        for i in 0..N {
            tmp[i] = x[i] + 0.5 * h * k1[i];
        }
        rhs(&tmp, &mut k2);
        for i in 0..N {
            tmp[i] = x[i] + 0.5 * h * k2[i];
        }
        rhs(&tmp, &mut k3);
        for i in 0..N {
            tmp[i] = x[i] + h * k3[i];
        }
        rhs(&tmp, &mut k4);
        for i in 0..N {
            x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
    }
}

/// [`rk4_fixed`] on `L` independent states at once, stored component by component (`x[i][k]`
/// is component `i` of lane `k`): each lane undergoes [`rk4_fixed`]'s operations in the same
/// order, so its result is the same bit for bit. A single RK4 is a chain of dependent additions
/// and multiplications; `L` independent chains keep the processor's arithmetic units busy and
/// let the compiler use vector instructions (the build's hot path for cheap vector fields,
/// [`crate::model::Dynamics::flow_lanes`]). Always inlined: as a call, the lanes' arrays go
/// through memory at every step.
#[inline(always)]
pub fn rk4_fixed_lanes<const N: usize, const L: usize>(
    rhs: impl Fn(&[[f64; L]; N], &mut [[f64; L]; N]),
    x: &mut [[f64; L]; N],
    duration_secs: f64,
    substeps: usize,
) {
    let steps = substeps.max(1);
    let h = duration_secs / steps as f64;
    let zero = [[0.0; L]; N];
    let (mut k1, mut k2, mut k3, mut k4, mut tmp) = (zero, zero, zero, zero, zero);
    let axpy = |tmp: &mut [[f64; L]; N], x: &[[f64; L]; N], a: f64, k: &[[f64; L]; N]| {
        for i in 0..N {
            for lane in 0..L {
                tmp[i][lane] = x[i][lane] + a * k[i][lane];
            }
        }
    };
    for _ in 0..steps {
        rhs(x, &mut k1);
        axpy(&mut tmp, x, 0.5 * h, &k1);
        rhs(&tmp, &mut k2);
        axpy(&mut tmp, x, 0.5 * h, &k2);
        rhs(&tmp, &mut k3);
        axpy(&mut tmp, x, h, &k3);
        rhs(&tmp, &mut k4);
        for i in 0..N {
            for lane in 0..L {
                x[i][lane] += h / 6.0 * (k1[i][lane] + 2.0 * k2[i][lane] + 2.0 * k3[i][lane] + k4[i][lane]);
            }
        }
    }
}

impl Rk4 {
    /// Scratch space for an `n`-dimensional state.
    pub fn new(n: usize) -> Self {
        Rk4 { k1: vec![0.0; n], k2: vec![0.0; n], k3: vec![0.0; n], k4: vec![0.0; n], tmp: vec![0.0; n] }
    }

    /// Integrates `x' = rhs(x)` over `duration_secs` in `substeps` equal RK4 steps, in place.
    /// `rhs(x, dx)` writes the derivative at `x` into `dx`.
    // Five arrays advance in lockstep; an index reads more plainly than zipped iterators.
    #[allow(clippy::needless_range_loop)]
    pub fn integrate<F>(&mut self, rhs: F, x: &mut [f64], duration_secs: f64, substeps: usize)
    where
        F: Fn(&[f64], &mut [f64]),
    {
        let n = x.len();
        let steps = substeps.max(1);
        let h = duration_secs / steps as f64;
        for _ in 0..steps {
            rhs(x, &mut self.k1);
            for i in 0..n {
                self.tmp[i] = x[i] + 0.5 * h * self.k1[i];
            }
            rhs(&self.tmp, &mut self.k2);
            for i in 0..n {
                self.tmp[i] = x[i] + 0.5 * h * self.k2[i];
            }
            rhs(&self.tmp, &mut self.k3);
            for i in 0..n {
                self.tmp[i] = x[i] + h * self.k3[i];
            }
            rhs(&self.tmp, &mut self.k4);
            for i in 0..n {
                x[i] += h / 6.0 * (self.k1[i] + 2.0 * self.k2[i] + 2.0 * self.k3[i] + self.k4[i]);
            }
        }
    }

    /// One RK4 step of the non-autonomous `x' = rhs(t, x)` from time `t_secs` over `h_secs`, in
    /// place. The stages are evaluated at `t`, `t + h/2`, `t + h/2` and `t + h`, which is what a
    /// method-of-steps integration of a delay equation needs to read its history at.
    // Five arrays advance in lockstep; an index reads more plainly than zipped iterators.
    #[allow(clippy::needless_range_loop)]
    pub fn step_timed<F>(&mut self, rhs: F, t_secs: f64, x: &mut [f64], h_secs: f64)
    where
        F: Fn(f64, &[f64], &mut [f64]),
    {
        let n = x.len();
        let h = h_secs;
        rhs(t_secs, x, &mut self.k1);
        for i in 0..n {
            self.tmp[i] = x[i] + 0.5 * h * self.k1[i];
        }
        rhs(t_secs + 0.5 * h, &self.tmp, &mut self.k2);
        for i in 0..n {
            self.tmp[i] = x[i] + 0.5 * h * self.k2[i];
        }
        rhs(t_secs + 0.5 * h, &self.tmp, &mut self.k3);
        for i in 0..n {
            self.tmp[i] = x[i] + h * self.k3[i];
        }
        rhs(t_secs + h, &self.tmp, &mut self.k4);
        for i in 0..n {
            x[i] += h / 6.0 * (self.k1[i] + 2.0 * self.k2[i] + 2.0 * self.k3[i] + self.k4[i]);
        }
    }
}

/// The growth-bound map of the linear comparison system `r' = L r + w` over `[0, tau]`
/// (Reissig, Weber & Rungger 2017, Thm. VIII.5): `r(tau) = e^{L tau} r0 + ∫_0^tau e^{L s} w ds`.
///
/// Both terms come from one exponential of the augmented matrix `[[L, w], [0, 0]]·tau`, whose
/// upper-right column is the integral.
#[derive(Debug, Clone, PartialEq)]
pub struct LinearGrowth {
    /// `e^{L tau}`, n×n.
    pub transition: DMatrix<f64>,
    /// `∫_0^tau e^{L s} w ds`.
    pub disturbance_term: Vec<f64>,
}

impl LinearGrowth {
    /// Computes the map for the matrix `l`, the disturbance bound `w` and the duration `tau_secs`.
    pub fn new(l: &DMatrix<f64>, w: &[f64], tau_secs: f64) -> Self {
        let n = l.nrows();
        let mut augmented = DMatrix::<f64>::zeros(n + 1, n + 1);
        augmented.view_mut((0, 0), (n, n)).copy_from(l);
        for (i, wi) in w.iter().enumerate() {
            augmented[(i, n)] = *wi;
        }
        let exp = (augmented * tau_secs).exp();
        LinearGrowth {
            transition: exp.view((0, 0), (n, n)).into_owned(),
            disturbance_term: (0..n).map(|i| exp[(i, n)]).collect(),
        }
    }

    /// `e^{L tau} r0 + ∫_0^tau e^{L s} w ds`.
    pub fn apply(&self, r0: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; r0.len()];
        self.apply_into(r0, &mut out);
        out
    }

    /// [`LinearGrowth::apply`] into `out`.
    pub fn apply_into(&self, r0: &[f64], out: &mut [f64]) {
        for (i, o) in out.iter_mut().enumerate() {
            let mut acc = self.disturbance_term[i];
            for (j, r) in r0.iter().enumerate() {
                acc += self.transition[(i, j)] * r;
            }
            *o = acc;
        }
    }
}

/// Division of 32-bit numbers by a fixed divisor `d` with one multiplication (Lemire, Kaser &
/// Kurz 2019, "Faster remainder by direct computation", Thm. 1 with F = 64, N = 32):
/// `M = ceil(2^64 / d)` and `n / d = floor(M n / 2^64)` for every `n < 2^32`. The games turn
/// every pre-list pair into its cell this way, instead of by a hardware division.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DivU32 {
    divisor: u32,
    /// `ceil(2^64 / d)`; unused for `d = 1`, where it would be `2^64`.
    multiplier: u64,
}

impl DivU32 {
    /// Division by `divisor`, which must be at least 1.
    pub fn new(divisor: u32) -> Self {
        assert!(divisor > 0, "division by zero");
        DivU32 { divisor, multiplier: (u64::MAX / u64::from(divisor)).wrapping_add(1) }
    }

    /// `(n / d, n % d)`.
    #[inline(always)]
    pub fn div_rem(self, n: u32) -> (u32, u32) {
        if self.divisor == 1 {
            return (n, 0);
        }
        let quotient = ((u128::from(self.multiplier) * u128::from(n)) >> 64) as u32;
        (quotient, n - quotient * self.divisor)
    }
}

/// SplitMix64 (Steele, Lea & Flood 2014): a tiny deterministic generator for reproducible sampling.
/// Not for cryptography.
#[derive(Debug, Clone)]
pub struct SplitMix64 {
    state: u64,
}

impl SplitMix64 {
    /// A generator seeded with `seed`.
    pub fn new(seed: u64) -> Self {
        SplitMix64 { state: seed }
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// A uniform sample of [0, 1).
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// A uniform sample of [lo, hi].
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next_f64()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The multiply-shift division equals `/` and `%` at the ends of the range, at powers of two
    /// and their neighbours, and on random pairs.
    #[test]
    fn division_by_multiplication_is_exact() {
        let mut rng = SplitMix64::new(3);
        let mut divisors = vec![1u32, 2, 3, 7, 25, 49, 1000, u32::MAX - 1, u32::MAX];
        divisors.extend((1..32).flat_map(|k| [(1u32 << k) - 1, 1 << k, (1 << k) + 1]));
        divisors.extend((0..200).map(|_| (rng.next_u64() >> (32 + rng.next_u64() % 32)) as u32 | 1));
        for d in divisors {
            let div = DivU32::new(d);
            let mut numbers = vec![0u32, 1, d - 1, d, d.wrapping_add(1), u32::MAX - 1, u32::MAX];
            numbers.extend((0..200).map(|_| rng.next_u64() as u32));
            numbers.extend((1..5).map(|k| d.wrapping_mul(k).wrapping_sub(1)));
            for n in numbers {
                assert_eq!(div.div_rem(n), (n / d, n % d), "{n} / {d}");
            }
        }
    }

    #[test]
    fn rk4_integrates_exponential_decay() {
        let mut rk4 = Rk4::new(1);
        let mut x = [1.0];
        rk4.integrate(|x, dx| dx[0] = -x[0], &mut x, 1.0, 20);
        assert!((x[0] - (-1.0f64).exp()).abs() < 1e-7);
    }

    #[test]
    fn rk4_is_exact_for_cubic_time_polynomials() {
        // x' = 3 t^2 encoded autonomously as (x, t)' = (3 t^2, 1): RK4 is exact for it.
        let mut rk4 = Rk4::new(2);
        let mut x = [0.0, 0.0];
        rk4.integrate(
            |x, dx| {
                dx[0] = 3.0 * x[1] * x[1];
                dx[1] = 1.0;
            },
            &mut x,
            2.0,
            1,
        );
        assert!((x[0] - 8.0).abs() < 1e-12);
    }

    #[test]
    fn timed_rk4_is_exact_for_cubic_forcing() {
        // x' = 3 t^2 from t = 1: RK4 is exact for cubic forcing, so x(3) = 27 - 1.
        let mut rk4 = Rk4::new(1);
        let mut x = [0.0];
        rk4.step_timed(|t, _x, dx| dx[0] = 3.0 * t * t, 1.0, &mut x, 2.0);
        assert!((x[0] - 26.0).abs() < 1e-12);
    }

    #[test]
    fn growth_matches_arm_metzler_exponential() {
        // THEORY.md 8.2: e^{0.2 L_M} = [[1.03579, 0.17505], [0.34310, 0.77321]].
        let l = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 1.96, -1.5]);
        let g = LinearGrowth::new(&l, &[0.0, 0.0], 0.2);
        let expected = [1.03579, 0.17505, 0.34310, 0.77321];
        for (k, e) in expected.iter().enumerate() {
            assert!((g.transition[(k / 2, k % 2)] - e).abs() < 1e-5, "{k}");
        }
        assert_eq!(g.disturbance_term, vec![0.0, 0.0]);
    }

    #[test]
    fn growth_disturbance_term_is_the_integral() {
        // Scalar r' = a r + w: the integral is w (e^{a tau} - 1)/a.
        let a = -1.5;
        let l = DMatrix::from_row_slice(1, 1, &[a]);
        let g = LinearGrowth::new(&l, &[0.3], 0.4);
        let expected = 0.3 * ((a * 0.4).exp() - 1.0) / a;
        assert!((g.disturbance_term[0] - expected).abs() < 1e-12);
        // Compare the exponential with a Taylor series.
        assert!((g.transition[(0, 0)] - (a * 0.4f64).exp()).abs() < 1e-12);
    }

    #[test]
    fn boxes_meet_when_touching() {
        let a = BoxN::new(vec![0.0, 0.0], vec![1.0, 1.0]);
        let b = BoxN::new(vec![1.0, 0.5], vec![2.0, 2.0]);
        assert!(a.meets(&b));
        assert_eq!(a.intersection(&b), Some(BoxN::new(vec![1.0, 0.5], vec![1.0, 1.0])));
        let c = BoxN::new(vec![1.0 + 1e-12, 0.0], vec![2.0, 1.0]);
        assert!(!a.meets(&c));
        assert!(a.contains_box(&BoxN::new(vec![0.2, 0.2], vec![1.0, 0.3])));
    }

    #[test]
    fn splitmix_is_deterministic_and_in_range() {
        let mut a = SplitMix64::new(7);
        let mut b = SplitMix64::new(7);
        for _ in 0..1000 {
            let x = a.next_f64();
            assert_eq!(x, b.next_f64());
            assert!((0.0..1.0).contains(&x));
        }
    }
}
