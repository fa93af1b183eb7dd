//! A validated enclosure of one solution over one period (`abstraction.integration =
//! "validated"`, issue 13 item 8): a box that provably contains `x(tau)` from a start point,
//! computed in interval arithmetic with outward rounding ([`crate::math::interval`]) instead of
//! estimated by RK4.
//!
//! Each of the `N` steps of length `h` carries the enclosure as a centre `c` and a radius `r`:
//!
//! 1. an a priori enclosure `E` of `x(t)`, `t ∈ [0, h]`, from `c`: the Picard–Lindelöf test
//!    `c + [0, h] F(E) ⊆ E` (with `F` an interval extension of `f`), inflating `E` until it holds;
//! 2. the solution from `c` at `h` lies in `c + h f(c) + (h²/2) G(E)` (Taylor's theorem with the
//!    Lagrange remainder, `G ⊇ {J_f(x) f(x) : x ∈ E}` the interval extension of `x''`);
//! 3. the solutions from the rest of `c ± r` stay within `e^{L h} r` of it, by the growth bound
//!    with the system's Metzler matrix `L` (Reissig, Weber & Rungger 2017, Thm. VIII.5);
//!
//! and the next step starts from the midpoint of the result. The width added per step is
//! `O(h³)`, so the enclosure's radius is `O(tau h²)`.
//!
//! What is not rounded outward: the matrix exponential `e^{L h}` (nalgebra's Padé in floating
//! point, relative error near 1e-15), whose product with `r` is enlarged by the factor
//! `1 + 1e-9` to cover it.

use std::ops::{Add, Mul};

use nalgebra::DMatrix;

use crate::math::interval::Interval;
use crate::model::Dynamics;

/// Why a solution could not be enclosed.
#[derive(Debug, Clone, PartialEq)]
pub enum EnclosureFailure {
    /// The system provides no interval extension of `f` or of `x''`.
    Unsupported,
    /// No a priori enclosure was found over the step starting at this time, s (the step is too
    /// long for the vector field there, or the solution escapes).
    NoAprioriEnclosure(f64),
    /// A bound became non-finite at this time, s.
    NonFinite(f64),
}

/// The enclosure of `x(duration)` from `start` under `u`: a centre and a radius, so that the
/// exact solution lies in `centre ± radius` componentwise. `step_growth` is `e^{L(u) h}` for the
/// step `h = duration / steps`.
pub fn enclose_flow(
    dynamics: &dyn Dynamics,
    start: &[f64],
    u: &[f64],
    duration_secs: f64,
    steps: usize,
    step_growth: &DMatrix<f64>,
) -> Result<(Vec<f64>, Vec<f64>), EnclosureFailure> {
    let n = start.len();
    let steps = steps.max(1);
    let h = duration_secs / steps as f64;
    let (mut centre, mut radius) = (start.to_vec(), vec![0.0; n]);
    for k in 0..steps {
        let t_secs = k as f64 * h;
        let point: Vec<Interval> = centre.iter().map(|c| Interval::point(*c)).collect();
        let f = dynamics.vector_field_enclosure(&point, u).ok_or(EnclosureFailure::Unsupported)?;
        let apriori =
            apriori_enclosure(dynamics, &point, u, h).ok_or(EnclosureFailure::NoAprioriEnclosure(t_secs))?;
        let g = dynamics.second_derivative_enclosure(&apriori, u).ok_or(EnclosureFailure::Unsupported)?;
        let half_h2 = Interval::point(h).mul(Interval::point(h)).scale(0.5);
        let spread = spread(step_growth, &radius);
        for i in 0..n {
            let taylor = point[i].add(f[i].scale(h)).add(g[i].mul(half_h2));
            let next = taylor.add(Interval::new(-spread[i], spread[i]));
            if !next.is_finite() {
                return Err(EnclosureFailure::NonFinite(t_secs + h));
            }
            centre[i] = next.mid();
            radius[i] = next.rad();
        }
    }
    Ok((centre, radius))
}

/// `e^{L h} r`, enlarged to cover the rounding of the product and of the exponential.
fn spread(step_growth: &DMatrix<f64>, radius: &[f64]) -> Vec<f64> {
    (0..radius.len())
        .map(|i| {
            let sum: f64 = (0..radius.len()).map(|j| step_growth[(i, j)].abs() * radius[j]).sum();
            (sum * (1.0 + 1e-9)).next_up()
        })
        .collect()
}

/// A box `E` with `x0 + [0, h] F(E) ⊆ E`: then every solution from `x0` stays in `E` over
/// `[0, h]` (Picard–Lindelöf), and so also in that image, which is returned (it is the tighter
/// of the two). Picard iteration from the Euler guess, each iterate widened by a tenth of its
/// width (and a little more) before the test: with `h` small enough for `F` to contract, a few
/// iterations suffice.
fn apriori_enclosure(dynamics: &dyn Dynamics, x0: &[Interval], u: &[f64], h: f64) -> Option<Vec<Interval>> {
    apriori_box(x0, h, |e| dynamics.vector_field_enclosure(e, u).ok_or(())).ok().flatten()
}

/// [`apriori_enclosure`] for any interval extension `field` of the vector field: `Ok(None)` if
/// the iteration finds no enclosure, `Err` as soon as `field` fails (the expression systems say
/// where f is undefined).
pub(crate) fn apriori_box<E>(
    x0: &[Interval],
    h: f64,
    field: impl Fn(&[Interval]) -> std::result::Result<Vec<Interval>, E>,
) -> std::result::Result<Option<Vec<Interval>>, E> {
    let time = Interval::new(0.0, h);
    let picard = |e: &[Interval]| -> std::result::Result<Vec<Interval>, E> {
        let f = field(e)?;
        Ok(x0.iter().zip(&f).map(|(x, fi)| *x + *fi * time).collect())
    };
    let mut e = picard(x0)?;
    for _ in 0..APRIORI_ITERATIONS {
        let inflated: Vec<Interval> = e
            .iter()
            .map(|i| {
                let grow = 0.1 * (i.hi - i.lo) + 1e-12 * (1.0 + i.lo.abs().max(i.hi.abs()));
                Interval::new(i.lo - grow, i.hi + grow)
            })
            .collect();
        let image = picard(&inflated)?;
        if image.iter().any(|i| !i.is_finite()) {
            return Ok(None);
        }
        if inflated.iter().zip(&image).all(|(outer, inner)| outer.contains(*inner)) {
            return Ok(Some(image));
        }
        e = image;
    }
    Ok(None)
}

/// Picard iterations before a step counts as too long for an a priori enclosure.
const APRIORI_ITERATIONS: usize = 30;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::{LinearGrowth, Rk4};
    use crate::model::{Arm, DcDc, Vehicle};

    fn step_growth(dynamics: &dyn Dynamics, u: &[f64], h: f64) -> DMatrix<f64> {
        let n = dynamics.state_dim();
        LinearGrowth::new(&dynamics.growth_matrix(u), &vec![0.0; n], h).transition
    }

    /// `x' = -x` has the solution `e^{-t}`: the enclosure holds it and is tight.
    #[test]
    fn the_enclosure_of_a_linear_flow_holds_the_exact_solution() {
        let dcdc = DcDc::BENCHMARK;
        // Mode 1: x1' = -rl/xl x1 + vs/xl, x2' = -x2/(xc (ro + rc)), solved exactly.
        let (x0, tau) = ([1.2, 5.1], 0.5);
        let (a1, b1) = (-dcdc.rl / dcdc.xl, dcdc.vs / dcdc.xl);
        let a2 = -1.0 / (dcdc.xc * (dcdc.ro + dcdc.rc));
        let exact = [(x0[0] + b1 / a1) * (a1 * tau).exp() - b1 / a1, x0[1] * (a2 * tau).exp()];
        let u = [1.0];
        let (c, r) =
            enclose_flow(&dcdc, &x0, &u, tau, 50, &step_growth(&dcdc, &u, tau / 50.0)).expect("encloses");
        for i in 0..2 {
            assert!((c[i] - exact[i]).abs() <= r[i], "{i}: {} ± {} vs {}", c[i], r[i], exact[i]);
            assert!(r[i] < 1e-8, "{r:?}");
        }
    }

    /// The arm and the vehicle: the enclosure holds an RK4 solution with 10,000 substeps (its
    /// truncation error is near 1e-18; its rounding, summed over the steps, stays below the
    /// 1e-11 allowed here), and the radius shrinks like h² as the steps grow.
    #[test]
    fn the_enclosures_of_the_arm_and_the_vehicle_hold_a_fine_solution() {
        let cases: [(&dyn Dynamics, Vec<f64>, Vec<f64>); 3] = [
            (&Arm::PAPER, vec![0.7, -0.4], vec![1.2]),
            (&Arm { m: -9.0, l: -0.3 }, vec![0.2, 0.5], vec![-1.0]),
            (&Vehicle, vec![3.0, 4.0, 1.1], vec![0.9, -0.6]),
        ];
        let tau = 0.3;
        for (dynamics, x0, u) in cases {
            let mut fine = x0.clone();
            Rk4::new(x0.len()).integrate(|x, dx| dynamics.rhs(x, &u, dx), &mut fine, tau, 10_000);
            let mut widths = Vec::new();
            for steps in [100, 200] {
                let growth = step_growth(dynamics, &u, tau / steps as f64);
                let (c, r) = enclose_flow(dynamics, &x0, &u, tau, steps, &growth).expect("encloses");
                for i in 0..x0.len() {
                    let (name, gap) = (dynamics.name(), (c[i] - fine[i]).abs());
                    assert!(gap <= r[i] + 1e-11, "{name}: {i}: {} ± {} vs {}", c[i], r[i], fine[i]);
                }
                widths.push(r.iter().copied().fold(0.0, f64::max));
            }
            assert!(widths[0] < 1e-4, "{}: {widths:?}", dynamics.name());
            assert!(widths[1] < 0.4 * widths[0], "{}: O(h²): {widths:?}", dynamics.name());
        }
    }

    #[test]
    fn a_system_without_interval_extensions_is_unsupported() {
        struct Plain;
        impl Dynamics for Plain {
            fn name(&self) -> &str {
                "plain"
            }
            fn state_dim(&self) -> usize {
                1
            }
            fn input_dim(&self) -> usize {
                1
            }
            fn rhs(&self, x: &[f64], _: &[f64], dx: &mut [f64]) {
                dx[0] = -x[0];
            }
            fn growth_matrix(&self, _: &[f64]) -> DMatrix<f64> {
                DMatrix::from_element(1, 1, -1.0)
            }
            fn parameters(&self) -> Vec<(String, f64)> {
                Vec::new()
            }
        }
        let growth = DMatrix::from_element(1, 1, 1.0);
        assert_eq!(
            enclose_flow(&Plain, &[1.0], &[0.0], 0.1, 10, &growth),
            Err(EnclosureFailure::Unsupported)
        );
    }
}
