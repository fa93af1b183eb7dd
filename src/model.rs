//! Systems `x' = f(x, u)` with what a sound abstraction needs from them: the vector field and a
//! growth-bound matrix. Built in: the robotic arm of the paper's Section 6 (eq. (18)–(19)), and
//! the vehicle and DC-DC converter of the SCOTS benchmarks (`BENCHMARKS.md`). A user
//! of the library implements [`Dynamics`] for their own system. Knows nothing about cells.

use nalgebra::DMatrix;

use crate::math::{BoxN, SplitMix64};

/// A continuous-time control system `x' = f(x, u)`, `x ∈ R^n`, `u ∈ R^m`.
pub trait Dynamics: Send + Sync {
    /// A short name, used in exports and reports.
    fn name(&self) -> &str;

    /// State dimension n.
    fn state_dim(&self) -> usize;

    /// Input dimension m.
    fn input_dim(&self) -> usize;

    /// Writes `f(x, u)` into `dx`.
    fn rhs(&self, x: &[f64], u: &[f64], dx: &mut [f64]);

    /// A Metzler matrix `L(u)` with `L_ii >= ∂f_i/∂x_i` and `L_ij >= |∂f_i/∂x_j|` (i ≠ j) on a
    /// convex set containing every solution over one sampling period that starts in the domain
    /// (Reissig, Weber & Rungger 2017, Thm. VIII.5). The growth bound is then
    /// `r(tau) = e^{L tau} r0 + ∫_0^tau e^{L s} w ds`.
    fn growth_matrix(&self, u: &[f64]) -> DMatrix<f64>;

    /// The system's parameters, by name, for exports and reports.
    fn parameters(&self) -> Vec<(String, f64)>;
}

/// The robotic arm (pendulum) of Section 6: `x1' = x2`, `x2' = -m sin x1 - l x2 + u`, with `x1`
/// the joint angle in rad (0 hanging down), `x2` the angular velocity in rad/s, `u` the input
/// torque divided by the inertia about the pivot (rad/s^2), `m` the gravity coefficient
/// (1/s^2) and `l` the viscous damping coefficient (1/s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Arm {
    /// Gravity coefficient `m = m_link g L_c / I_pivot`, 1/s^2.
    pub m: f64,
    /// Damping coefficient `l = b / I_pivot`, 1/s.
    pub l: f64,
}

impl Arm {
    /// The paper's arm, `m = 1.96`, `l = 1.5`.
    pub const PAPER: Arm = Arm { m: 1.96, l: 1.5 };
}

impl Dynamics for Arm {
    fn name(&self) -> &str {
        "arm"
    }

    fn state_dim(&self) -> usize {
        2
    }

    fn input_dim(&self) -> usize {
        1
    }

    fn rhs(&self, x: &[f64], u: &[f64], dx: &mut [f64]) {
        dx[0] = x[1];
        dx[1] = -self.m * x[0].sin() - self.l * x[1] + u[0];
    }

    /// `L_M = [[0, 1], [m, -l]]`: `|∂f2/∂x1| = m |cos x1| <= m` holds globally, so no a priori
    /// enclosure is needed (THEORY.md 7.7).
    fn growth_matrix(&self, _u: &[f64]) -> DMatrix<f64> {
        DMatrix::from_row_slice(2, 2, &[0.0, 1.0, self.m.abs(), -self.l])
    }

    fn parameters(&self) -> Vec<(String, f64)> {
        vec![("m".into(), self.m), ("l".into(), self.l)]
    }
}

/// The vehicle of SCOTS's path-planning benchmark (BENCHMARKS.md): state `(x, y, theta)` (m, m,
/// rad), input `(v, phi)` (speed m/s, steering angle rad), with `alpha = atan(tan(phi)/2)`:
/// `x' = v cos(alpha + theta)/cos(alpha)`, `y' = v sin(alpha + theta)/cos(alpha)`,
/// `theta' = v tan(phi)`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Vehicle;

impl Dynamics for Vehicle {
    fn name(&self) -> &str {
        "vehicle"
    }

    fn state_dim(&self) -> usize {
        3
    }

    fn input_dim(&self) -> usize {
        2
    }

    /// With `tan(alpha) = tan(phi)/2`: `cos(alpha + theta)/cos(alpha) = cos(theta) - tan(alpha)
    /// sin(theta)` and `sin(alpha + theta)/cos(alpha) = sin(theta) + tan(alpha) cos(theta)`, which
    /// needs two transcendental calls instead of six (the build's hot path).
    fn rhs(&self, x: &[f64], u: &[f64], dx: &mut [f64]) {
        let tan_phi = u[1].tan();
        let tan_alpha = tan_phi / 2.0;
        let (sin_theta, cos_theta) = x[2].sin_cos();
        dx[0] = u[0] * (cos_theta - tan_alpha * sin_theta);
        dx[1] = u[0] * (sin_theta + tan_alpha * cos_theta);
        dx[2] = u[0] * tan_phi;
    }

    /// Only `theta` enters the vector field, with `|∂x'/∂theta|, |∂y'/∂theta| <= |v|/cos(alpha)
    /// = |v| sqrt(tan(phi)^2/4 + 1) = c`, globally: `L = [[0, 0, c], [0, 0, c], [0, 0, 0]]`, and
    /// `e^{L tau} r = (r_x + c tau r_theta, r_y + c tau r_theta, r_theta)`, SCOTS's closed form.
    fn growth_matrix(&self, u: &[f64]) -> DMatrix<f64> {
        let c = u[0].abs() * ((u[1].tan().powi(2) / 4.0) + 1.0).sqrt();
        DMatrix::from_row_slice(3, 3, &[0.0, 0.0, c, 0.0, 0.0, c, 0.0, 0.0, 0.0])
    }

    fn parameters(&self) -> Vec<(String, f64)> {
        Vec::new()
    }
}

/// The DC-DC boost converter of SCOTS's safety benchmark (BENCHMARKS.md): state `(i_l, v_c)`,
/// a switched affine system whose input is the mode, 1 or 2 (the input `u < 1.5` selects mode 1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DcDc {
    /// Capacitance `xc`.
    pub xc: f64,
    /// Inductance `xl`.
    pub xl: f64,
    /// Capacitor resistance `rc`.
    pub rc: f64,
    /// Inductor resistance `rl`.
    pub rl: f64,
    /// Load resistance `ro`.
    pub ro: f64,
    /// Source voltage `vs`.
    pub vs: f64,
}

impl DcDc {
    /// The benchmark's parameters: `xc = 70, xl = 3, rc = 0.005, rl = 0.05, ro = 1, vs = 1`.
    pub const BENCHMARK: DcDc = DcDc { xc: 70.0, xl: 3.0, rc: 0.005, rl: 0.05, ro: 1.0, vs: 1.0 };

    /// The system matrix `A` and offset `b` of a mode (`x' = A x + b`).
    fn affine(&self, u: &[f64]) -> ([[f64; 2]; 2], [f64; 2]) {
        let DcDc { xc, xl, rc, rl, ro, vs } = *self;
        if u[0] < 1.5 {
            ([[-rl / xl, 0.0], [0.0, -1.0 / (xc * (ro + rc))]], [vs / xl, 0.0])
        } else {
            (
                [
                    [-(rl + ro * rc / (ro + rc)) / xl, -(ro / (5.0 * (ro + rc))) / xl],
                    [(5.0 * ro / (ro + rc)) / xc, -(1.0 / (ro + rc)) / xc],
                ],
                [vs / xl, 0.0],
            )
        }
    }
}

impl Dynamics for DcDc {
    fn name(&self) -> &str {
        "dcdc"
    }

    fn state_dim(&self) -> usize {
        2
    }

    fn input_dim(&self) -> usize {
        1
    }

    fn rhs(&self, x: &[f64], u: &[f64], dx: &mut [f64]) {
        let (a, b) = self.affine(u);
        dx[0] = a[0][0] * x[0] + a[0][1] * x[1] + b[0];
        dx[1] = a[1][0] * x[0] + a[1][1] * x[1] + b[1];
    }

    /// The mode's system matrix with its off-diagonal entries replaced by their absolute values
    /// (exact for a linear system).
    fn growth_matrix(&self, u: &[f64]) -> DMatrix<f64> {
        let (a, _) = self.affine(u);
        DMatrix::from_row_slice(2, 2, &[a[0][0], a[0][1].abs(), a[1][0].abs(), a[1][1]])
    }

    fn parameters(&self) -> Vec<(String, f64)> {
        let DcDc { xc, xl, rc, rl, ro, vs } = *self;
        [("xc", xc), ("xl", xl), ("rc", rc), ("rl", rl), ("ro", ro), ("vs", vs)]
            .into_iter()
            .map(|(k, v)| (k.to_string(), v))
            .collect()
    }
}

/// The largest amount by which a sampled finite-difference Jacobian exceeds the declared Metzler
/// bound (diagonal signed, off-diagonal absolute), over `samples` random points of `region` and
/// the given inputs. Zero (up to finite-difference noise) means the bound held at every sample.
/// A test aid for user systems, not a proof.
pub fn metzler_bound_excess(
    dynamics: &dyn Dynamics,
    region: &BoxN,
    inputs: &[Vec<f64>],
    samples: usize,
    seed: u64,
) -> f64 {
    let n = dynamics.state_dim();
    let mut rng = SplitMix64::new(seed);
    let mut worst = f64::NEG_INFINITY;
    let (mut f_plus, mut f_minus) = (vec![0.0; n], vec![0.0; n]);
    for u in inputs {
        let bound = dynamics.growth_matrix(u);
        for _ in 0..samples {
            let x: Vec<f64> = (0..n).map(|i| rng.uniform(region.lo[i], region.hi[i])).collect();
            for j in 0..n {
                let h = 1e-6 * x[j].abs().max(1.0);
                let mut xp = x.clone();
                let mut xm = x.clone();
                xp[j] += h;
                xm[j] -= h;
                dynamics.rhs(&xp, u, &mut f_plus);
                dynamics.rhs(&xm, u, &mut f_minus);
                for i in 0..n {
                    let derivative = (f_plus[i] - f_minus[i]) / (2.0 * h);
                    let required = if i == j { derivative } else { derivative.abs() };
                    worst = worst.max(required - bound[(i, j)]);
                }
            }
        }
    }
    worst
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arm_metzler_bound_holds_on_a_wide_region() {
        let region = BoxN::new(vec![-4.0, -3.0], vec![4.0, 3.0]);
        let inputs = vec![vec![-2.4], vec![0.0], vec![2.4]];
        let excess = metzler_bound_excess(&Arm::PAPER, &region, &inputs, 500, 1);
        assert!(excess <= 1e-6, "excess {excess}");
        // The bound is tight: near x1 = 0, |∂f2/∂x1| = m.
        assert!(excess > -1e-3, "excess {excess}");
    }

    #[test]
    fn a_too_small_bound_is_detected() {
        struct Weak;
        impl Dynamics for Weak {
            fn name(&self) -> &str {
                "weak"
            }
            fn state_dim(&self) -> usize {
                2
            }
            fn input_dim(&self) -> usize {
                1
            }
            fn rhs(&self, x: &[f64], u: &[f64], dx: &mut [f64]) {
                Arm::PAPER.rhs(x, u, dx)
            }
            fn growth_matrix(&self, _u: &[f64]) -> DMatrix<f64> {
                DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 1.0, -1.5])
            }
            fn parameters(&self) -> Vec<(String, f64)> {
                Vec::new()
            }
        }
        let region = BoxN::new(vec![-1.0, -1.0], vec![1.0, 1.0]);
        assert!(metzler_bound_excess(&Weak, &region, &[vec![0.0]], 200, 2) > 0.5);
    }

    #[test]
    fn benchmark_growth_bounds_hold() {
        let region = BoxN::new(vec![0.0, 0.0, -3.5], vec![10.0, 10.0, 3.5]);
        let inputs: Vec<Vec<f64>> =
            [-0.9, 0.0, 0.6].iter().flat_map(|v| [-0.9, 0.3, 0.9].map(|phi| vec![*v, phi])).collect();
        let excess = metzler_bound_excess(&Vehicle, &region, &inputs, 300, 3);
        assert!(excess <= 1e-6, "vehicle excess {excess}");
        let region = BoxN::new(vec![1.15, 5.45], vec![1.55, 5.85]);
        let excess = metzler_bound_excess(&DcDc::BENCHMARK, &region, &[vec![1.0], vec![2.0]], 300, 4);
        assert!(excess <= 1e-6, "dcdc excess {excess}");
    }

    #[test]
    fn vehicle_vector_field_equals_the_textbook_form() {
        let mut rng = SplitMix64::new(5);
        let mut dx = [0.0; 3];
        for _ in 0..1000 {
            let x = [0.0, 0.0, rng.uniform(-3.5, 3.5)];
            let u = [rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0)];
            Vehicle.rhs(&x, &u, &mut dx);
            let alpha = (u[1].tan() / 2.0).atan();
            let expected = [
                u[0] * (alpha + x[2]).cos() / alpha.cos(),
                u[0] * (alpha + x[2]).sin() / alpha.cos(),
                u[0] * u[1].tan(),
            ];
            for i in 0..3 {
                assert!((dx[i] - expected[i]).abs() <= 1e-14, "{x:?} {u:?}: {dx:?} vs {expected:?}");
            }
        }
    }

    #[test]
    fn benchmark_vector_fields_by_hand() {
        let mut dx = [0.0; 3];
        // Straight ahead: alpha = 0, so (v cos theta, v sin theta, 0).
        Vehicle.rhs(&[1.0, 2.0, 0.0], &[0.5, 0.0], &mut dx);
        assert!((dx[0] - 0.5).abs() < 1e-15 && dx[1].abs() < 1e-15 && dx[2] == 0.0);
        let mut dx = [0.0; 2];
        let dcdc = DcDc::BENCHMARK;
        dcdc.rhs(&[1.0, 5.0], &[1.0], &mut dx);
        assert!((dx[0] - (-0.05 / 3.0 + 1.0 / 3.0)).abs() < 1e-15);
        assert!((dx[1] - (-5.0 / (70.0 * 1.005))).abs() < 1e-15);
        dcdc.rhs(&[1.0, 5.0], &[2.0], &mut dx);
        let i_l = -(0.05 + 0.005 / 1.005) / 3.0 - (1.0 / (5.0 * 1.005)) / 3.0 * 5.0 + 1.0 / 3.0;
        assert!((dx[0] - i_l).abs() < 1e-15);
    }

    #[test]
    fn arm_vector_field() {
        let mut dx = [0.0; 2];
        Arm::PAPER.rhs(&[0.0, 1.0], &[0.5], &mut dx);
        assert_eq!(dx, [1.0, -1.5 + 0.5]);
    }
}
