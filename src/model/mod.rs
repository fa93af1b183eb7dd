//! Systems `x' = f(x, u)` with what a sound abstraction needs from them: the vector field and a
//! growth-bound matrix. Built in: the robotic arm of the paper's Section 6 (eq. (18)–(19)), and
//! the vehicle and DC-DC converter of the SCOTS benchmarks (`BENCHMARKS.md`). A user
//! of the library implements [`Dynamics`] for their own system. Knows nothing about cells.

pub mod delays;
pub mod expression;
pub mod validated;

use nalgebra::DMatrix;

use crate::math::interval::Interval;
use crate::math::{BoxN, Rk4, SplitMix64, rk4_fixed, rk4_fixed_lanes};
use validated::{Rounded, Scalar, Series};

/// The states [`Dynamics::flow_lanes`] integrates at once.
pub const LANES: usize = 4;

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

    /// The flow `x(duration)` of `x' = f(x, u)` from `x` under the constant input `u`, by
    /// `substeps` equal RK4 steps, in place. A system may override it with a specialised
    /// integrator (fixed dimension, terms that depend only on `u` computed once) that performs
    /// the same operations in the same order, so that the result is the same bit for bit.
    fn flow(&self, x: &mut [f64], u: &[f64], duration_secs: f64, substeps: usize, rk4: &mut Rk4) {
        rk4.integrate(|x, dx| self.rhs(x, u, dx), x, duration_secs, substeps);
    }

    /// [`Dynamics::flow`] of [`LANES`] states at once, lane `k` in `x[k * n..(k + 1) * n]`, each
    /// lane's result the same bit for bit as `flow`'s. One by one by default; a system with a
    /// cheap vector field overrides it with [`rk4_fixed_lanes`], whose independent lanes the
    /// processor overlaps.
    fn flow_lanes(&self, x: &mut [f64], u: &[f64], duration_secs: f64, substeps: usize, rk4: &mut Rk4) {
        debug_assert_eq!(x.len(), LANES * self.state_dim());
        for lane in x.chunks_exact_mut(self.state_dim().max(1)) {
            self.flow(lane, u, duration_secs, substeps, rk4);
        }
    }

    /// The state coordinates that `f` does not depend on, and whose growth matrix does not either
    /// (the vehicle's position): a translation along them moves every solution alike. None by
    /// default; a world may then declare them (`abstraction.invariant_coordinates`).
    fn invariant_coordinates(&self) -> Vec<usize> {
        Vec::new()
    }

    /// A Metzler matrix `L(u)` with `L_ii >= ∂f_i/∂x_i` and `L_ij >= |∂f_i/∂x_j|` (i ≠ j) on a
    /// convex set containing every solution over one sampling period that starts in the domain
    /// (Reissig, Weber & Rungger 2017, Thm. VIII.5). The growth bound is then
    /// `r(tau) = e^{L tau} r0 + ∫_0^tau e^{L s} w ds`.
    fn growth_matrix(&self, u: &[f64]) -> DMatrix<f64>;

    /// A bound `B` with `|f_i(x, u)| <= B_i` for every `x` in `region`, by interval evaluation
    /// (not sampling), or `None` if the system provides none. The time-delay model needs it to
    /// bound the motion between RK4 substeps of its reach tube (THEORY.md 9.4, 9.10 (b)).
    fn derivative_bound(&self, region: &BoxN, u: &[f64]) -> Option<Vec<f64>> {
        let _ = (region, u);
        None
    }

    /// `f(x, u)` as Taylor series with interval coefficients ([`Series`]), the same operations as
    /// [`Dynamics::rhs`]; `false` if the system provides none. With
    /// [`Dynamics::field_rounded`] it lets `abstraction.integration = "validated"` bound the
    /// build's RK4 error ([`validated`]).
    fn field_series(&self, x: &[Series], u: &[f64], dx: &mut [Series]) -> bool {
        let _ = (x, u, dx);
        false
    }

    /// `f(x, u)` as a running error analysis of [`Dynamics::rhs`]'s `f64` operations
    /// ([`Rounded`]), which must be the same operations in the same order; `false` if the
    /// system provides none.
    fn field_rounded(&self, x: &[Rounded], u: &[f64], dx: &mut [Rounded]) -> bool {
        let _ = (x, u, dx);
        false
    }

    /// Whether [`Dynamics::growth_matrix`] dominates the Jacobian (as its doc requires) on the
    /// box `region`, which the validated bound's a priori enclosures reach. True by default:
    /// the built-in systems' matrices hold on the whole state space; a system whose matrix is
    /// derived over a region checks it.
    fn growth_matrix_holds(&self, region: &[Interval], u: &[f64]) -> bool {
        let _ = (region, u);
        true
    }

    /// The system's parameters, by name, for exports and reports.
    fn parameters(&self) -> Vec<(String, f64)>;

    /// The state components' names, for recordings and reports: `x1`, `x2`, ... by default.
    fn state_names(&self) -> Vec<String> {
        (1..=self.state_dim()).map(|i| format!("x{i}")).collect()
    }

    /// The input components' names: `u` for one input, `u1`, `u2`, ... for more, by default.
    fn input_names(&self) -> Vec<String> {
        match self.input_dim() {
            1 => vec!["u".into()],
            m => (1..=m).map(|i| format!("u{i}")).collect(),
        }
    }

    /// f as written in the world file, one expression per state component, for a system
    /// written as expressions (exports carry it, so that an independent checker can integrate
    /// it); `None` for the hand-coded systems, which their name and parameters identify.
    fn expressions(&self) -> Option<Vec<String>> {
        None
    }
}

/// A reference to a system is the system.
impl<D: Dynamics + ?Sized> Dynamics for &D {
    fn name(&self) -> &str {
        (**self).name()
    }

    fn state_dim(&self) -> usize {
        (**self).state_dim()
    }

    fn input_dim(&self) -> usize {
        (**self).input_dim()
    }

    fn rhs(&self, x: &[f64], u: &[f64], dx: &mut [f64]) {
        (**self).rhs(x, u, dx)
    }

    fn flow(&self, x: &mut [f64], u: &[f64], duration_secs: f64, substeps: usize, rk4: &mut Rk4) {
        (**self).flow(x, u, duration_secs, substeps, rk4)
    }

    fn invariant_coordinates(&self) -> Vec<usize> {
        (**self).invariant_coordinates()
    }

    fn growth_matrix(&self, u: &[f64]) -> DMatrix<f64> {
        (**self).growth_matrix(u)
    }

    fn derivative_bound(&self, region: &BoxN, u: &[f64]) -> Option<Vec<f64>> {
        (**self).derivative_bound(region, u)
    }

    fn field_series(&self, x: &[Series], u: &[f64], dx: &mut [Series]) -> bool {
        (**self).field_series(x, u, dx)
    }

    fn field_rounded(&self, x: &[Rounded], u: &[f64], dx: &mut [Rounded]) -> bool {
        (**self).field_rounded(x, u, dx)
    }

    fn growth_matrix_holds(&self, region: &[Interval], u: &[f64]) -> bool {
        (**self).growth_matrix_holds(region, u)
    }

    fn parameters(&self) -> Vec<(String, f64)> {
        (**self).parameters()
    }

    fn state_names(&self) -> Vec<String> {
        (**self).state_names()
    }

    fn input_names(&self) -> Vec<String> {
        (**self).input_names()
    }

    fn expressions(&self) -> Option<Vec<String>> {
        (**self).expressions()
    }
}

/// `sup |sin x|` over `[lo, hi]`: 1 if the interval contains an odd multiple of pi/2, else the
/// larger end value.
pub fn sup_abs_sin(lo: f64, hi: f64) -> f64 {
    let half_pi = std::f64::consts::FRAC_PI_2;
    // The first odd multiple of pi/2 at or above lo.
    let k = ((lo / half_pi - 1.0) / 2.0).ceil();
    let peak = (2.0 * k + 1.0) * half_pi;
    // The margin keeps the bound sound when the computed peak rounds above a true peak <= hi.
    if peak <= hi + 1e-12 || !(lo.is_finite() && hi.is_finite()) {
        1.0
    } else {
        lo.sin().abs().max(hi.sin().abs())
    }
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

    /// `f` in any arithmetic: [`Dynamics::rhs`]'s operations.
    fn field<S: Scalar>(&self, x: &[S], u: &[f64], dx: &mut [S]) {
        dx[0] = x[1];
        dx[1] = S::num(-self.m) * x[0].sin() - S::num(self.l) * x[1] + S::num(u[0]);
    }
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
        self.field(x, u, dx);
    }

    fn field_series(&self, x: &[Series], u: &[f64], dx: &mut [Series]) -> bool {
        self.field(x, u, dx);
        true
    }

    fn field_rounded(&self, x: &[Rounded], u: &[f64], dx: &mut [Rounded]) -> bool {
        self.field(x, u, dx);
        true
    }

    fn flow(&self, x: &mut [f64], u: &[f64], duration_secs: f64, substeps: usize, _: &mut Rk4) {
        let (m, l, u) = (self.m, self.l, u[0]);
        let mut s = [x[0], x[1]];
        rk4_fixed(
            |x, dx| {
                dx[0] = x[1];
                dx[1] = -m * x[0].sin() - l * x[1] + u;
            },
            &mut s,
            duration_secs,
            substeps,
        );
        x.copy_from_slice(&s);
    }

    /// `L_M = [[0, 1], [m, -l]]`: `|∂f2/∂x1| = m |cos x1| <= m` holds globally, so no a priori
    /// enclosure is needed (THEORY.md 7.7).
    fn growth_matrix(&self, _u: &[f64]) -> DMatrix<f64> {
        DMatrix::from_row_slice(2, 2, &[0.0, 1.0, self.m.abs(), -self.l])
    }

    /// `|x2| <= max(|lo2|, |hi2|)` and `|f2| <= |m| sup|sin x1| + |l| sup|x2| + |u|`.
    fn derivative_bound(&self, region: &BoxN, u: &[f64]) -> Option<Vec<f64>> {
        let x2 = region.lo[1].abs().max(region.hi[1].abs());
        let sin = sup_abs_sin(region.lo[0], region.hi[0]);
        Some(vec![x2, self.m.abs() * sin + self.l.abs() * x2 + u[0].abs()])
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
        vehicle_field(x, u, dx);
    }

    fn field_series(&self, x: &[Series], u: &[f64], dx: &mut [Series]) -> bool {
        vehicle_field(x, u, dx);
        true
    }

    fn field_rounded(&self, x: &[Rounded], u: &[f64], dx: &mut [Rounded]) -> bool {
        vehicle_field(x, u, dx);
        true
    }

    /// `x` and `y` enter neither `f` nor the growth matrix.
    fn invariant_coordinates(&self) -> Vec<usize> {
        vec![0, 1]
    }

    /// RK4 of [`Vehicle::rhs`] with the generic RK4's operations in the same order (the same
    /// bits) but fewer transcendental calls: `tan(phi)` once per period, and a stage whose
    /// heading has the previous stage's bits reuses its `sin_cos` (stages 2 and 3 always).
    fn flow(&self, x: &mut [f64], u: &[f64], duration_secs: f64, substeps: usize, _: &mut Rk4) {
        VehiclePeriod::new(u, duration_secs, substeps).flow(x);
    }

    /// [`Vehicle::flow`] on [`LANES`] states, `tan(phi)` computed once for all of them.
    fn flow_lanes(&self, x: &mut [f64], u: &[f64], duration_secs: f64, substeps: usize, _: &mut Rk4) {
        let period = VehiclePeriod::new(u, duration_secs, substeps);
        x.chunks_exact_mut(3).for_each(|state| period.flow(state));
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

/// The vehicle's `f` in any arithmetic (`f64`'s `sin_cos` is `sin` and `cos`).
fn vehicle_field<S: Scalar>(x: &[S], u: &[f64], dx: &mut [S]) {
    let (v, tan_phi) = (S::num(u[0]), S::num(u[1]).tan());
    let tan_alpha = tan_phi / S::num(2.0);
    let (sin_theta, cos_theta) = (x[2].sin(), x[2].cos());
    dx[0] = v * (cos_theta - tan_alpha * sin_theta);
    dx[1] = v * (sin_theta + tan_alpha * cos_theta);
    dx[2] = v * tan_phi;
}

/// The vehicle's RK4 over one period under one input, with what depends only on the input
/// computed once: `tan(phi)`, `tan(alpha) = tan(phi)/2` and `theta' = v tan(phi)`.
struct VehiclePeriod {
    v: f64,
    tan_alpha: f64,
    theta_rate: f64,
    h: f64,
    steps: usize,
    /// The heading's RK4 increment per step, `h/6 (theta' + 2 theta' + 2 theta' + theta')`.
    theta_increment: f64,
}

impl VehiclePeriod {
    fn new(u: &[f64], duration_secs: f64, substeps: usize) -> Self {
        let (v, tan_phi) = (u[0], u[1].tan());
        let theta_rate = v * tan_phi;
        let steps = substeps.max(1);
        let h = duration_secs / steps as f64;
        let theta_increment = h / 6.0 * (theta_rate + 2.0 * theta_rate + 2.0 * theta_rate + theta_rate);
        VehiclePeriod { v, tan_alpha: tan_phi / 2.0, theta_rate, h, steps, theta_increment }
    }

    /// `(x', y')` at heading `theta`.
    #[inline(always)]
    fn planar(&self, theta: f64) -> [f64; 2] {
        let (sin_theta, cos_theta) = theta.sin_cos();
        let (v, tan_alpha) = (self.v, self.tan_alpha);
        [v * (cos_theta - tan_alpha * sin_theta), v * (sin_theta + tan_alpha * cos_theta)]
    }

    /// The generic RK4 of [`Vehicle::rhs`] on `x = (x, y, theta)`, in place, with its operations
    /// in the same order. Only the heading enters `(x', y')`, and a stage whose heading has the
    /// same bits as the previous stage's reuses its `sin_cos`: stages 2 and 3 always (`theta'`
    /// is the same in every stage, so both start at `theta + h/2 theta'`), the next step's stage
    /// 1 when its heading rounds to stage 4's, and every stage when `theta'` is too small to
    /// move the heading (`v = 0` or `phi = 0`: one `sin_cos` for the whole period).
    #[inline(always)]
    fn flow(&self, x: &mut [f64]) {
        let (h, rate) = (self.h, self.theta_rate);
        let mut last: Option<(u64, [f64; 2])> = None;
        let mut planar = |theta: f64| match last {
            Some((bits, k)) if bits == theta.to_bits() => k,
            _ => {
                let k = self.planar(theta);
                last = Some((theta.to_bits(), k));
                k
            }
        };
        let [mut px, mut py, mut theta] = [x[0], x[1], x[2]];
        for _ in 0..self.steps {
            let k1 = planar(theta);
            let k2 = planar(theta + 0.5 * h * rate);
            let k4 = planar(theta + h * rate);
            px += h / 6.0 * (k1[0] + 2.0 * k2[0] + 2.0 * k2[0] + k4[0]);
            py += h / 6.0 * (k1[1] + 2.0 * k2[1] + 2.0 * k2[1] + k4[1]);
            theta += self.theta_increment;
        }
        x.copy_from_slice(&[px, py, theta]);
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
        self.affine_in(u)
    }

    /// [`DcDc::affine`] in any arithmetic, the same operations.
    fn affine_in<S: Scalar>(&self, u: &[f64]) -> ([[S; 2]; 2], [S; 2]) {
        let [xc, xl, rc, rl, ro, vs] = [self.xc, self.xl, self.rc, self.rl, self.ro, self.vs].map(S::num);
        let (zero, one, five) = (S::num(0.0), S::num(1.0), S::num(5.0));
        if u[0] < 1.5 {
            ([[-rl / xl, zero], [zero, -one / (xc * (ro + rc))]], [vs / xl, zero])
        } else {
            (
                [
                    [-(rl + ro * rc / (ro + rc)) / xl, -(ro / (five * (ro + rc))) / xl],
                    [(five * ro / (ro + rc)) / xc, -(one / (ro + rc)) / xc],
                ],
                [vs / xl, zero],
            )
        }
    }

    /// `f` in any arithmetic: [`Dynamics::rhs`]'s operations.
    fn field<S: Scalar>(&self, x: &[S], u: &[f64], dx: &mut [S]) {
        let (a, b) = self.affine_in::<S>(u);
        dx[0] = a[0][0] * x[0] + a[0][1] * x[1] + b[0];
        dx[1] = a[1][0] * x[0] + a[1][1] * x[1] + b[1];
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
        self.field(x, u, dx);
    }

    fn field_series(&self, x: &[Series], u: &[f64], dx: &mut [Series]) -> bool {
        self.field(x, u, dx);
        true
    }

    fn field_rounded(&self, x: &[Rounded], u: &[f64], dx: &mut [Rounded]) -> bool {
        self.field(x, u, dx);
        true
    }

    /// [`DcDc::rhs`] with the mode's matrix computed once per period.
    fn flow(&self, x: &mut [f64], u: &[f64], duration_secs: f64, substeps: usize, _: &mut Rk4) {
        let (a, b) = self.affine(u);
        let mut s = [x[0], x[1]];
        rk4_fixed(
            |x, dx| {
                dx[0] = a[0][0] * x[0] + a[0][1] * x[1] + b[0];
                dx[1] = a[1][0] * x[0] + a[1][1] * x[1] + b[1];
            },
            &mut s,
            duration_secs,
            substeps,
        );
        x.copy_from_slice(&s);
    }

    /// [`DcDc::flow`] on [`LANES`] states at once ([`rk4_fixed_lanes`]): the same bits per lane.
    fn flow_lanes(&self, x: &mut [f64], u: &[f64], duration_secs: f64, substeps: usize, _: &mut Rk4) {
        debug_assert_eq!(x.len(), 2 * LANES);
        let (a, b) = self.affine(u);
        let mut s = [[0.0; LANES]; 2];
        for (lane, state) in x.chunks_exact(2).enumerate() {
            (s[0][lane], s[1][lane]) = (state[0], state[1]);
        }
        rk4_fixed_lanes(
            |x, dx| {
                for lane in 0..LANES {
                    dx[0][lane] = a[0][0] * x[0][lane] + a[0][1] * x[1][lane] + b[0];
                    dx[1][lane] = a[1][0] * x[0][lane] + a[1][1] * x[1][lane] + b[1];
                }
            },
            &mut s,
            duration_secs,
            substeps,
        );
        for (lane, state) in x.chunks_exact_mut(2).enumerate() {
            (state[0], state[1]) = (s[0][lane], s[1][lane]);
        }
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
    let mut rng = SplitMix64::new(seed);
    let mut worst = f64::NEG_INFINITY;
    for u in inputs {
        let bound = dynamics.growth_matrix(u);
        for _ in 0..samples {
            let x = random_point(region, &mut rng);
            for_each_jacobian_requirement(dynamics, &x, u, |i, j, required, _| {
                worst = worst.max(required - bound[(i, j)]);
            });
        }
    }
    worst
}

/// A sampled point where the Jacobian needs more than the declared growth matrix allows.
#[derive(Debug, Clone, PartialEq)]
pub struct BoundViolation {
    /// Row i and column j of the entry.
    pub entry: (usize, usize),
    /// The sampled state.
    pub x: Vec<f64>,
    /// What the Jacobian needs there: `∂f_i/∂x_i`, or `|∂f_i/∂x_j|` off the diagonal.
    pub required: f64,
    /// The declared `L_ij`.
    pub declared: f64,
}

/// The first of `samples` seeded random points of `region` (after its centre) where the
/// finite-difference Jacobian under `u` exceeds the growth matrix `bound` by more than the
/// differencing error (`1e-5 (1 + |L_ij|)` for truncation, plus the rounding of `f` divided by
/// the step, which dominates where `|f|` is large), or `None`. A sampled refusal of a wrong
/// bound (issue 13 item 5), not a proof of a right one.
pub fn metzler_bound_violation(
    dynamics: &dyn Dynamics,
    bound: &DMatrix<f64>,
    region: &BoxN,
    u: &[f64],
    samples: usize,
    seed: u64,
) -> Option<BoundViolation> {
    let mut rng = SplitMix64::new(seed);
    let centre: Vec<f64> = region.lo.iter().zip(&region.hi).map(|(a, b)| 0.5 * (a + b)).collect();
    let points = std::iter::once(centre).chain((0..samples).map(|_| random_point(region, &mut rng)));
    for x in points {
        let mut found = None;
        for_each_jacobian_requirement(dynamics, &x, u, |i, j, required, noise| {
            let declared = bound[(i, j)];
            if found.is_none() && required > declared + 1e-5 * (1.0 + declared.abs()) + noise {
                found = Some(BoundViolation { entry: (i, j), x: x.clone(), required, declared });
            }
        });
        if found.is_some() {
            return found;
        }
    }
    None
}

fn random_point(region: &BoxN, rng: &mut SplitMix64) -> Vec<f64> {
    region.lo.iter().zip(&region.hi).map(|(lo, hi)| rng.uniform(*lo, *hi)).collect()
}

/// Calls `visit(i, j, required, noise)` for every Jacobian entry at `x` by central differences:
/// `∂f_i/∂x_i` on the diagonal, `|∂f_i/∂x_j|` off it (what a Metzler bound must dominate), and
/// the rounding error of the difference quotient, `8 ε (|f_i(x + h)| + |f_i(x - h)|) / 2h`.
fn for_each_jacobian_requirement(
    dynamics: &dyn Dynamics,
    x: &[f64],
    u: &[f64],
    mut visit: impl FnMut(usize, usize, f64, f64),
) {
    let n = x.len();
    let (mut f_plus, mut f_minus) = (vec![0.0; n], vec![0.0; n]);
    for j in 0..n {
        let h = 1e-6 * x[j].abs().max(1.0);
        let (mut xp, mut xm) = (x.to_vec(), x.to_vec());
        xp[j] += h;
        xm[j] -= h;
        dynamics.rhs(&xp, u, &mut f_plus);
        dynamics.rhs(&xm, u, &mut f_minus);
        for i in 0..n {
            let derivative = (f_plus[i] - f_minus[i]) / (2.0 * h);
            let noise = 8.0 * f64::EPSILON * (f_plus[i].abs() + f_minus[i].abs()) / (2.0 * h);
            visit(i, j, if i == j { derivative } else { derivative.abs() }, noise);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The specialised flows perform the generic RK4's operations in the same order: the same
    /// bits, on random states and inputs (so that no count moves when the build uses them).
    #[test]
    fn specialised_flows_equal_the_generic_rk4_bit_for_bit() {
        struct Generic<'a>(&'a dyn Dynamics);
        impl Dynamics for Generic<'_> {
            fn name(&self) -> &str {
                "generic"
            }
            fn state_dim(&self) -> usize {
                self.0.state_dim()
            }
            fn input_dim(&self) -> usize {
                self.0.input_dim()
            }
            fn rhs(&self, x: &[f64], u: &[f64], dx: &mut [f64]) {
                self.0.rhs(x, u, dx)
            }
            fn growth_matrix(&self, u: &[f64]) -> DMatrix<f64> {
                self.0.growth_matrix(u)
            }
            fn parameters(&self) -> Vec<(String, f64)> {
                Vec::new()
            }
        }
        let arm = Arm { m: -1.3, l: 0.4 };
        let systems: [(&dyn Dynamics, [f64; 2]); 4] = [
            (&Arm::PAPER, [-2.0, 2.0]),
            (&arm, [-2.0, 2.0]),
            (&Vehicle, [-1.0, 1.0]),
            (&DcDc::BENCHMARK, [1.0, 2.0]),
        ];
        let mut rng = SplitMix64::new(7);
        for (system, [lo, hi]) in systems {
            let n = system.state_dim();
            let mut rk4 = Rk4::new(n);
            for trial in 0..200 {
                let x: Vec<f64> = (0..n).map(|_| rng.uniform(-3.0, 3.0)).collect();
                let mut u: Vec<f64> = (0..system.input_dim()).map(|_| rng.uniform(lo, hi)).collect();
                // The first trials put the first or last input at 0 or near it (the vehicle's
                // heading then stands still, and its flow reuses one sin_cos for the period).
                match trial {
                    0 => u.fill(0.0),
                    1 => u[0] = 0.0,
                    2 => u[system.input_dim() - 1] = 0.0,
                    3 => u[system.input_dim() - 1] = 1e-17,
                    4 => u[system.input_dim() - 1] = -0.0,
                    _ => {}
                }
                let (mut fast, mut generic) = (x.clone(), x.clone());
                system.flow(&mut fast, &u, 0.3, 10, &mut rk4);
                Generic(system).flow(&mut generic, &u, 0.3, 10, &mut rk4);
                let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&fast), bits(&generic), "{} from {x:?} under {u:?}", system.name());
                // LANES states at once, each the generic RK4's bits; 1 and 7 substeps too.
                let lanes: Vec<f64> = (0..n * LANES).map(|_| rng.uniform(-3.0, 3.0)).collect();
                for substeps in [1, 7, 10] {
                    let mut together = lanes.clone();
                    system.flow_lanes(&mut together, &u, 0.3, substeps, &mut rk4);
                    let mut one_by_one = lanes.clone();
                    for state in one_by_one.chunks_exact_mut(n) {
                        Generic(system).flow(state, &u, 0.3, substeps, &mut rk4);
                    }
                    assert_eq!(bits(&together), bits(&one_by_one), "{} lanes under {u:?}", system.name());
                }
            }
        }
    }

    #[test]
    fn sup_abs_sin_by_hand() {
        let pi = std::f64::consts::PI;
        assert_eq!(sup_abs_sin(-0.5, 0.5), 0.5f64.sin());
        assert_eq!(sup_abs_sin(1.0, 2.0), 1.0);
        assert_eq!(sup_abs_sin(-2.0, -1.0), 1.0);
        assert!((sup_abs_sin(2.0, 3.0) - 2.0f64.sin()).abs() < 1e-15);
        assert!((sup_abs_sin(pi - 0.1, pi + 0.1) - 0.1f64.sin()).abs() < 1e-12);
        assert_eq!(sup_abs_sin(4.0, 5.0), 1.0, "3 pi / 2 lies in [4, 5]");
    }

    /// The interval bound is never below a sampled |f|.
    #[test]
    fn arm_derivative_bound_covers_samples() {
        let region = BoxN::new(vec![-1.2, -0.7], vec![0.4, 0.9]);
        let b = Arm::PAPER.derivative_bound(&region, &[-2.0]).expect("bound");
        let mut rng = SplitMix64::new(3);
        let mut dx = [0.0; 2];
        for _ in 0..2000 {
            let x = [rng.uniform(-1.2, 0.4), rng.uniform(-0.7, 0.9)];
            Arm::PAPER.rhs(&x, &[-2.0], &mut dx);
            assert!(dx[0].abs() <= b[0] && dx[1].abs() <= b[1], "{x:?} {dx:?} {b:?}");
        }
    }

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
