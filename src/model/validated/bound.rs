//! The validated error bound of the build's RK4 (`abstraction.integration = "validated"`): a
//! vector `E` with `|x(tau, s) - RK4(s)| <= E` componentwise for every start state `s` of a box,
//! where `x` is the exact solution and `RK4(s)` the `f64` result the build computes.
//!
//! With `x_k` the exact solution and `y_k` the computed one after `k` steps of length `h`,
//! `Φ_h` the exact flow and `Ψ_h` RK4's step in exact arithmetic:
//!
//! `|x_{k+1} - y_{k+1}| <= |Φ_h(x_k) - Φ_h(y_k)| + |Φ_h(y_k) - Ψ_h(y_k)| + |Ψ_h(y_k) - fl(Ψ_h(y_k))|`
//! `                    <= e^{L h} |x_k - y_k| + LTE_k + ROUND_k`,
//!
//! 1. the growth bound with the system's Metzler matrix `L` on a box holding both solutions
//!    (Reissig, Weber & Rungger 2017, Thm. VIII.5);
//! 2. RK4's local error: `g(s) = Φ_s(y) - Ψ_s(y)` has `g(0) = ... = g''''(0) = 0` (RK4 is of
//!    order 4), so `g(h) = h^5 g^(5)(ξ)/5!` (Taylor with Lagrange's remainder, per component),
//!    and `g^(5)(ξ)/5!` is the fifth Taylor coefficient of the flow at the point `Φ_ξ(y)` of
//!    the step's a priori box minus that of `s ↦ Ψ_s(y)` at `ξ ∈ [0, h]`, both enclosed by
//!    interval Taylor arithmetic ([`Series`]) over the box of `y`;
//! 3. the rounding of one `f64` RK4 step over the box of `y`, by running error analysis of the
//!    same operations ([`Rounded`]).
//!
//! The boxes: `B_0` is the start box, `A_k` an a priori enclosure of every solution from
//! `B_k + δ` over a step ([`apriori_box`], over pieces of the step where one enclosure does not
//! settle), and `B_{k+1}` is `A_k` intersected with the growth bound's box around an enclosure
//! of the start box's centre's solution (which keeps the boxes from growing by interval
//! wrapping); `δ` is chosen so that the bound
//! itself stays below it, which puts every `y_k` in `B_k + δ`. The bound is computed once per
//! input and shared by every cell: the build's flows stay plain RK4, and the validation costs
//! no time per cell. Finally `N h` (the steps' total in `f64`) may differ from `tau` by a
//! rounding, which adds `|tau - N h| sup |f|`.

use nalgebra::DMatrix;

use super::apriori::apriori_box;
use super::rounded::Rounded;
use super::scalar::{Scalar, mag};
use super::series::{ORDER, Series};
use crate::math::LinearGrowth;
use crate::math::interval::Interval;
use crate::model::Dynamics;

/// Why no bound was found.
#[derive(Debug, Clone, PartialEq)]
pub enum BoundFailure {
    /// The system gives no Taylor and rounding arithmetic of its vector field.
    Unsupported,
    /// `f` is undefined or not smooth somewhere on the box of the step starting at this time,
    /// s (a division by an interval holding 0, `abs` at its kink, ...).
    Undefined(f64),
    /// No a priori enclosure over the step starting at this time, s (the step is too long
    /// for the vector field there, or the solutions escape).
    NoApriori(f64),
    /// The growth matrix does not dominate the Jacobian on the step's box starting at this
    /// time, s.
    GrowthMatrix(f64),
    /// The bound did not stay below the widening of the boxes it assumed.
    NotSettled,
}

/// The bound over a duration: at its end, and the largest over its steps' ends.
#[derive(Debug, Clone, PartialEq)]
pub struct Rk4ErrorBound {
    /// `E` at the end of the duration.
    pub end: Vec<f64>,
    /// The largest `E_k` over the steps (for reach tubes sampled at the substeps), at least
    /// `end`.
    pub sup: Vec<f64>,
    /// A box holding every exact and computed solution's end state.
    pub reach: Vec<Interval>,
    /// A box holding every exact solution over the whole duration.
    pub path: Vec<Interval>,
}

/// The vector field under one input, with an optional constant added to one component (the
/// time-delay model's nominal delayed term, any value in the interval).
pub struct Field<'a> {
    /// The system.
    pub dynamics: &'a dyn Dynamics,
    /// The input.
    pub u: &'a [f64],
    /// `(j, C)`: `x_j' = f_j(x, u) + c` for a `c` in `C` (computed in `f64` as `dx[j] += c`).
    pub extra: Option<(usize, Interval)>,
}

impl Field<'_> {
    fn series(&self, x: &[Series], t_secs: f64) -> Result<Vec<Series>, BoundFailure> {
        let mut dx = vec![Series::num(0.0); x.len()];
        if !self.dynamics.field_series(x, self.u, &mut dx) {
            return Err(BoundFailure::Unsupported);
        }
        if let Some((j, c)) = self.extra {
            dx[j] = dx[j] + Series::constant(c);
        }
        dx.iter().all(|d| d.defined).then_some(dx).ok_or(BoundFailure::Undefined(t_secs))
    }

    fn rounded(&self, x: &[Rounded], t_secs: f64) -> Result<Vec<Rounded>, BoundFailure> {
        let mut dx = vec![Rounded::num(0.0); x.len()];
        if !self.dynamics.field_rounded(x, self.u, &mut dx) {
            return Err(BoundFailure::Unsupported);
        }
        if let Some((j, c)) = self.extra {
            dx[j] = dx[j] + Rounded::exact(c);
        }
        dx.iter().all(|d| d.defined).then_some(dx).ok_or(BoundFailure::Undefined(t_secs))
    }

    /// An interval extension of the field.
    pub fn enclose(&self, x: &[Interval], t_secs: f64) -> Result<Vec<Interval>, BoundFailure> {
        let x: Vec<Series> = x.iter().map(|i| Series::constant(*i)).collect();
        Ok(self.series(&x, t_secs)?.iter().map(|s| s.c[0]).collect())
    }

    /// [`apriori_box`] of this field.
    pub fn apriori(&self, x0: &[Interval], h: f64, t_secs: f64) -> Result<Vec<Interval>, BoundFailure> {
        apriori_box(x0, h, |e| self.enclose(e, t_secs))?.ok_or(BoundFailure::NoApriori(t_secs))
    }

    /// The fifth Taylor coefficient of every solution through the box `a` (the recurrence
    /// `x_{[k+1]} = f(x)_{[k]} / (k + 1)`).
    fn flow_coefficient(&self, a: &[Interval], t_secs: f64) -> Result<Vec<Interval>, BoundFailure> {
        let mut x: Vec<Series> = a.iter().map(|i| Series::constant(*i)).collect();
        for k in 0..ORDER {
            let f = self.series(&x, t_secs)?;
            for (xi, fi) in x.iter_mut().zip(&f) {
                xi.c[k + 1] = fi.c[k]
                    .checked_div(Interval::point((k + 1) as f64))
                    .ok_or(BoundFailure::Undefined(t_secs))?;
            }
        }
        Ok(x.iter().map(|s| s.c[ORDER]).collect())
    }
}

/// One RK4 step in any arithmetic, with the build's operations in the build's order
/// ([`crate::math::Rk4::integrate`]).
fn rk4_step<S: Scalar>(
    mut f: impl FnMut(&[S]) -> Result<Vec<S>, BoundFailure>,
    x: &[S],
    h: S,
) -> Result<Vec<S>, BoundFailure> {
    let half = S::num(0.5) * h;
    let stage = |k: &[S], a: S| -> Vec<S> { x.iter().zip(k).map(|(x, k)| *x + a * *k).collect() };
    let k1 = f(x)?;
    let k2 = f(&stage(&k1, half))?;
    let k3 = f(&stage(&k2, half))?;
    let k4 = f(&stage(&k3, h))?;
    let (two, sixth) = (S::num(2.0), h / S::num(6.0));
    Ok((0..x.len()).map(|i| x[i] + sixth * (k1[i] + two * k2[i] + two * k3[i] + k4[i])).collect())
}

/// `|e^{L h}|`, enlarged for the rounding of the matrix exponential (relative 1e-9, and 1e-15
/// of the largest entry for the entries that should be 0).
fn step_growth(l: &DMatrix<f64>, h: f64) -> DMatrix<f64> {
    let n = l.nrows();
    let m = LinearGrowth::new(l, &vec![0.0; n], h).transition;
    let largest = m.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    m.map(|v| (v.abs() * (1.0 + 1e-9) + 1e-15 * largest).next_up())
}

/// A box `W` that every solution from a point within `delta` of an exact solution from `start`
/// stays in over a step, for the whole duration: the a priori box `E` of the duration's
/// solutions from `start`, widened by `4 delta`. While such a solution is in `W`, it stays
/// within `e^{|L| s} delta` of the exact one for `s <= h` (the growth bound, with `L` checked on
/// `W`; `e^{|L| s}` bounds `|e^{L s}|` and grows with `s`), which is below `4 delta` componentwise,
/// and the exact one is in `E`: so it never reaches `W`'s boundary. `None` where `E` is not
/// found, `L` does not hold on `W` or `e^{|L| h} delta` reaches `4 delta` (then the steps' own
/// boxes serve alone).
fn within(
    field: &Field<'_>,
    carry_sup: &DMatrix<f64>,
    start: &[Interval],
    duration_secs: f64,
    delta: &[f64],
) -> Option<Vec<Interval>> {
    let n = delta.len();
    let grows = (0..n).any(|i| (0..n).map(|j| carry_sup[(i, j)] * delta[j]).sum::<f64>() >= 4.0 * delta[i]);
    let period = pieces_box(field, start, duration_secs, 0.0).ok()?;
    let w: Vec<Interval> =
        period.iter().zip(delta).map(|(e, d)| *e + Interval::new(-4.0 * d, 4.0 * d)).collect();
    (!grows && field.dynamics.growth_matrix_holds(&w, field.u)).then_some(w)
}

/// The intersection of two intervals that both hold a value (the first if rounding made them
/// miss each other, which cannot happen in exact arithmetic).
fn intersect(a: Interval, b: Interval) -> Interval {
    let (lo, hi) = (a.lo.max(b.lo), a.hi.min(b.hi));
    if lo <= hi { Interval::new(lo, hi) } else { a }
}

/// The solutions from a start box at the steps' ends, by the growth bound around its centre's:
/// `x(t, s) ∈ Z(t) ± |e^{L t}| r` with `Z` an enclosure of the centre's solution (interval RK4
/// plus the local error bound, step by step) and `r` the start box's half-widths. Tight where
/// the field contracts, unlike a chain of a priori boxes.
struct Spread {
    centre: Vec<Interval>,
    radius: Vec<f64>,
    growth: DMatrix<f64>,
}

impl Spread {
    fn new(start: &[Interval]) -> Spread {
        let n = start.len();
        Spread {
            centre: start.iter().map(|i| Interval::point(i.mid())).collect(),
            radius: start.iter().map(|i| i.rad()).collect(),
            growth: DMatrix::identity(n, n),
        }
    }

    /// One step of `h` with the local error bound `local`: the box of every solution after it.
    fn step(
        &mut self,
        field: &Field<'_>,
        carry: &DMatrix<f64>,
        h: f64,
        local: &[f64],
        t_secs: f64,
    ) -> Result<Vec<Interval>, BoundFailure> {
        let z: Vec<Series> = self.centre.iter().map(|i| Series::constant(*i)).collect();
        let stepped = rk4_step(|x| field.series(x, t_secs), &z, Series::num(h))?;
        self.centre = stepped.iter().zip(local).map(|(s, l)| s.c[0] + Interval::new(-l, *l)).collect();
        self.growth = carry * &self.growth;
        let n = self.radius.len();
        Ok((0..n)
            .map(|i| {
                let spread: f64 = (0..n).map(|j| self.growth[(i, j)] * self.radius[j]).sum();
                let spread = (spread * (1.0 + 1e-12)).next_up();
                self.centre[i] + Interval::new(-spread, spread)
            })
            .collect())
    }
}

/// The most pieces [`step_box`] cuts a step into.
const MAX_PIECES: usize = 64;

/// A box holding every solution from `y` over a step of `h`: one a priori enclosure, or the
/// hull of enclosures over 2, 4, ... pieces of the step, each starting from the previous one's
/// (a stiff field's enclosure over a whole step may not settle).
fn pieces_box(field: &Field<'_>, y: &[Interval], h: f64, t_secs: f64) -> Result<Vec<Interval>, BoundFailure> {
    let mut pieces = 1;
    loop {
        let piece = h / pieces as f64;
        let enclosed = (0..pieces).try_fold((y.to_vec(), y.to_vec()), |(start, hull), k| {
            let e = field.apriori(&start, piece, t_secs + k as f64 * piece)?;
            let hull: Vec<Interval> = hull.iter().zip(&e).map(|(a, b)| a.hull(*b)).collect();
            Ok::<_, BoundFailure>((e, hull))
        });
        match enclosed {
            Ok((_, hull)) => return Ok(hull),
            Err(BoundFailure::NoApriori(_)) if pieces < MAX_PIECES => pieces *= 2,
            Err(e) => return Err(e),
        }
    }
}

/// Rounds of widening `δ` before the bound counts as not settled.
const DELTA_ROUNDS: usize = 6;

/// The validated bound of `substeps` RK4 steps over `duration_secs` from every state of
/// `start`, with `growth` the system's Metzler matrix `L(u)`.
pub fn rk4_error_bound(
    field: &Field<'_>,
    growth: &DMatrix<f64>,
    start: &[Interval],
    duration_secs: f64,
    substeps: usize,
) -> Result<Rk4ErrorBound, BoundFailure> {
    let steps = substeps.max(1);
    let h = duration_secs / steps as f64;
    let carry = step_growth(growth, h);
    let carry_sup = step_growth(&growth.map(f64::abs), h);
    let mut delta: Vec<f64> = start.iter().map(|i| 1e-9 * (1.0 + mag(*i))).collect();
    for _ in 0..DELTA_ROUNDS {
        let bound = chain(field, (&carry, &carry_sup), start, (h, steps, duration_secs), &delta)?;
        if bound.sup.iter().zip(&delta).all(|(e, d)| e <= d) {
            return Ok(bound);
        }
        delta = bound.sup.iter().zip(&delta).map(|(e, d)| (4.0 * e).max(*d)).collect();
    }
    Err(BoundFailure::NotSettled)
}

/// The recursion of the module's doc over the steps, for one widening `delta`.
fn chain(
    field: &Field<'_>,
    (carry, carry_sup): (&DMatrix<f64>, &DMatrix<f64>),
    start: &[Interval],
    (h, steps, duration_secs): (f64, usize, f64),
    delta: &[f64],
) -> Result<Rk4ErrorBound, BoundFailure> {
    let n = start.len();
    let h5 = Interval::point(h).powi(ORDER as i32).map_or(f64::INFINITY, |p| p.hi);
    let (mut b, mut last, mut path) = (start.to_vec(), start.to_vec(), start.to_vec());
    let (mut e, mut sup) = (vec![0.0; n], vec![0.0; n]);
    let mut spread = Spread::new(start);
    let within = within(field, carry_sup, start, duration_secs, delta);
    for k in 0..steps {
        let t_secs = k as f64 * h;
        let y: Vec<Interval> = b.iter().zip(delta).map(|(i, d)| *i + Interval::new(-d, *d)).collect();
        let mut a = pieces_box(field, &y, h, t_secs)?;
        if let Some(w) = &within {
            a = a.iter().zip(w).map(|(a, w)| intersect(*a, *w)).collect();
        }
        if !field.dynamics.growth_matrix_holds(&a, field.u) {
            return Err(BoundFailure::GrowthMatrix(t_secs));
        }
        path = path.iter().zip(&a).map(|(p, a)| p.hull(*a)).collect();
        let flow = field.flow_coefficient(&a, t_secs)?;
        let ys: Vec<Series> = y.iter().map(|i| Series::constant(*i)).collect();
        let rk4 = rk4_step(|x| field.series(x, t_secs), &ys, Series::variable(Interval::new(0.0, h)))?;
        let yr: Vec<Rounded> = y.iter().map(|i| Rounded::exact(*i)).collect();
        let rounded = rk4_step(|x| field.rounded(x, t_secs), &yr, Rounded::num(h))?;
        if rounded.iter().any(|r| !r.defined) || rk4.iter().any(|s| !s.defined) {
            return Err(BoundFailure::Undefined(t_secs));
        }
        let local: Vec<f64> = (0..n).map(|i| (mag(flow[i] - rk4[i].c[ORDER]) * h5).next_up()).collect();
        e = (0..n)
            .map(|i| {
                let carried: f64 = (0..n).map(|j| carry[(i, j)] * e[j]).sum();
                ((carried + local[i] + rounded[i].err) * (1.0 + 1e-12)).next_up()
            })
            .collect();
        sup.iter_mut().zip(&e).for_each(|(s, v)| *s = s.max(*v));
        let tight = spread.step(field, carry, h, &local, t_secs)?;
        last = a.clone();
        // Both hold every solution at the step's end; the a priori box alone would grow by
        // interval wrapping at every step (a contracting term over a box around 0).
        b = a.iter().zip(&tight).map(|(a, t)| intersect(*a, *t)).collect();
    }
    let total = Interval::point(h) * Interval::point(steps as f64);
    let defect = mag(total - Interval::point(duration_secs));
    if defect > 0.0 {
        let tail = field.apriori(&b, defect, duration_secs)?;
        let around: Vec<Interval> = last.iter().zip(&tail).map(|(a, t)| a.hull(*t)).collect();
        let speed = field.enclose(&around, duration_secs)?;
        e.iter_mut()
            .zip(&speed)
            .for_each(|(ei, f)| *ei = ((*ei + defect * mag(*f)) * (1.0 + 1e-12)).next_up());
        b = b.iter().zip(&tail).map(|(a, t)| a.hull(*t)).collect();
        path = path.iter().zip(&tail).map(|(p, t)| p.hull(*t)).collect();
    }
    sup.iter_mut().zip(&e).for_each(|(s, v)| *s = s.max(*v));
    Ok(Rk4ErrorBound { end: e, sup, reach: b, path })
}
