//! One sampling period of the time-delay system eq. (21), over-approximated. The sound rule
//! (THEORY.md 9.5, 9.10 (b)) sees the newest knot's cell, the applied input and the level of the
//! oldest history segment, which bounds the delayed term `alpha x_j(s - Theta)` over the whole
//! period; it returns the successor cells and the level of the new history segment (the range of
//! `x_j` over the reach tube). The paper's rule (eq. (17) as printed, UNSOUND, THEORY.md 7.11)
//! sees every knot cell and the chosen input.

use std::collections::HashMap;
use std::sync::{Arc, PoisonError, RwLock};

use nalgebra::DMatrix;

use crate::abstraction::inputs::InputId;
use crate::abstraction::overapprox::{Overapproximation, Successors};
use crate::abstraction::time_delay::levels::{Level, LevelLattice};
use crate::abstraction::time_delay::params::DelaySteps;
use crate::abstraction::time_delay::spline::Hats;
use crate::abstraction::time_delay::validation::Validation;
use crate::error::{Error, Result};
use crate::math::interval::Interval;
use crate::math::{BoxN, LinearGrowth, Rk4};
use crate::model::Dynamics;
use crate::model::validated::{Rounded, Scalar, Series};
use crate::space::grid::CellId;

/// What one period does from a cell (and, for the sound rule, an applied input and a level).
#[derive(Debug, Clone, PartialEq)]
pub struct StepResult {
    /// The successor cells, or inadmissible.
    pub successors: Successors,
    /// The over-approximation of the state at the period's end.
    pub reach: BoxN,
    /// The new history segment's level (sound rule with Theta > 0).
    pub new_level: Option<Level>,
    /// The range of the delayed component over the reach tube, before rounding onto the level.
    pub tube: Option<(f64, f64)>,
}

/// The delayed system's instantaneous part: `f(x, u)` plus, when Theta = 0, the term
/// `alpha x_j(t)` (which then is no delay at all: it changes the damping, and the growth matrix
/// gains `alpha` on its diagonal, signed as Thm. VIII.5 requires). With Theta > 0 it is `f`.
#[derive(Debug, Clone, PartialEq)]
pub struct DelayedDynamics<D> {
    inner: D,
    instant_gain: f64,
    component: usize,
}

impl<D: Dynamics> DelayedDynamics<D> {
    /// The instantaneous dynamics of eq. (21) with the delays `steps`.
    pub fn new(inner: D, steps: &DelaySteps) -> Self {
        let instant_gain = if steps.n_segments == 0 { steps.gain } else { 0.0 };
        DelayedDynamics { inner, instant_gain, component: steps.component }
    }
}

impl<D> DelayedDynamics<D> {
    /// [`Dynamics::rhs`]'s `dx[j] += gain x_j` in any arithmetic; `true`.
    fn add_instant<S: Scalar>(&self, x: &[S], dx: &mut [S]) -> bool {
        if self.instant_gain != 0.0 {
            let j = self.component;
            dx[j] = dx[j] + S::num(self.instant_gain) * x[j];
        }
        true
    }
}

impl<D: Dynamics> Dynamics for DelayedDynamics<D> {
    fn name(&self) -> &str {
        self.inner.name()
    }

    fn state_dim(&self) -> usize {
        self.inner.state_dim()
    }

    fn input_dim(&self) -> usize {
        self.inner.input_dim()
    }

    fn rhs(&self, x: &[f64], u: &[f64], dx: &mut [f64]) {
        self.inner.rhs(x, u, dx);
        if self.instant_gain != 0.0 {
            dx[self.component] += self.instant_gain * x[self.component];
        }
    }

    fn growth_matrix(&self, u: &[f64]) -> DMatrix<f64> {
        let mut l = self.inner.growth_matrix(u);
        if self.instant_gain != 0.0 && self.component < l.nrows() {
            l[(self.component, self.component)] += self.instant_gain;
        }
        l
    }

    fn field_series(&self, x: &[Series], u: &[f64], dx: &mut [Series]) -> bool {
        self.inner.field_series(x, u, dx) && self.add_instant(x, dx)
    }

    fn field_rounded(&self, x: &[Rounded], u: &[f64], dx: &mut [Rounded]) -> bool {
        self.inner.field_rounded(x, u, dx) && self.add_instant(x, dx)
    }

    /// With the instantaneous gain on the diagonal of both the Jacobian and `L`.
    fn growth_matrix_holds(&self, region: &[Interval], u: &[f64]) -> bool {
        self.inner.growth_matrix_holds(region, u)
    }

    fn derivative_bound(&self, region: &BoxN, u: &[f64]) -> Option<Vec<f64>> {
        let mut b = self.inner.derivative_bound(region, u)?;
        let j = self.component;
        b[j] += self.instant_gain.abs() * region.lo[j].abs().max(region.hi[j].abs());
        Some(b)
    }

    fn parameters(&self) -> Vec<(String, f64)> {
        self.inner.parameters()
    }

    fn state_names(&self) -> Vec<String> {
        self.inner.state_names()
    }

    fn input_names(&self) -> Vec<String> {
        self.inner.input_names()
    }

    fn expressions(&self) -> Option<Vec<String>> {
        self.inner.expressions()
    }
}

/// The growth maps of one (applied input, delayed-term half-width): over the period and over one
/// RK4 substep (for the tube).
struct Growth {
    period: LinearGrowth,
    substep: LinearGrowth,
}

/// The sound rule of THEORY.md 9.5 with the reach tube of 9.10 (b).
pub struct SoundRule<'a> {
    over: &'a Overapproximation<'a>,
    steps: DelaySteps,
    lattice: LevelLattice,
    /// Per input, `L(u)`.
    growth_matrices: Vec<DMatrix<f64>>,
    /// The growth maps computed so far, by applied input and the bits of the delayed term's
    /// half-width: each costs two matrix exponentials, and a build asks for few distinct ones
    /// (one per input and level) many times. At most [`GROWTH_CACHE_ENTRIES`].
    growth_cache: RwLock<HashMap<GrowthKey, Arc<Growth>>>,
    /// With validated integration, what the pieces' error bounds share ([`Validation`]).
    validation: Option<Box<Validation>>,
}

/// A growth map's arguments: applied input, the bits of the delayed term's half-width and of
/// the piece's length in seconds, and the piece's RK4 substeps.
type GrowthKey = (u32, u64, u64, usize);

/// One piece of a period (THEORY.md 9.11 (c)): its length, the input the plant applies over it
/// and the level the delayed term's history lies in (`None` exactly when Theta = 0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Piece {
    /// Length, s.
    pub secs: f64,
    /// RK4 substeps of the nominal solution over it.
    pub substeps: usize,
    /// The applied input.
    pub applied: InputId,
    /// The level of the history segment the delayed term reads.
    pub delayed: Option<Level>,
}

/// The most growth maps a [`SoundRule`] keeps (about 1 KB each); beyond, they are recomputed.
const GROWTH_CACHE_ENTRIES: usize = 1 << 14;

/// The length in seconds and the RK4 substeps of the piece `[start, end)` of a period (as
/// fractions of it): the whole period gets `nominal_substeps`, a part its share, at least one.
pub(super) fn piece_shape(start: f64, end: f64, tau_secs: f64, nominal_substeps: usize) -> (f64, usize) {
    if start == 0.0 && end == 1.0 {
        (tau_secs, nominal_substeps)
    } else {
        ((end - start) * tau_secs, ((nominal_substeps as f64 * (end - start)).round() as usize).max(1))
    }
}

/// The delayed term's interval `alpha · [lo, hi]` as its midpoint and half-width; validated, a
/// half-width rounded up so that `mid ± half` holds the real interval.
pub(super) fn scaled_interval(gain: f64, (lo, hi): (f64, f64), validated: bool) -> (f64, f64) {
    if validated {
        let i = Interval::point(gain) * Interval::new(lo, hi);
        return (i.mid(), i.rad());
    }
    let (a, b) = (gain * lo, gain * hi);
    (0.5 * (a + b), 0.5 * (a - b).abs())
}

impl<'a> SoundRule<'a> {
    /// The rule on the over-approximation of the instantaneous dynamics ([`DelayedDynamics`]).
    /// Needs the Metzler growth bound and a derivative bound of the system.
    pub fn new(over: &'a Overapproximation<'a>, steps: DelaySteps, lattice: LevelLattice) -> Result<Self> {
        let dynamics = over.dynamics();
        let probe = over.partition().domain();
        let u0 = over.inputs().input(InputId(0));
        if steps.n_segments > 0 && dynamics.derivative_bound(&probe, u0).is_none() {
            return Err(Error::invalid(
                "delay_model",
                format!(
                    "the system `{}` gives no derivative bound, which the reach tube needs",
                    dynamics.name()
                ),
            ));
        }
        let growth_matrices: Vec<DMatrix<f64>> =
            over.inputs().input_ids().map(|u| dynamics.growth_matrix(over.inputs().input(u))).collect();
        // Only a period of several pieces, or one with a delayed term, integrates its own
        // nominal; one whole delay-free piece is the over-approximation's reach box.
        let own_nominal = steps.n_segments > 0 || steps.pieces().len() > 1;
        let validation = if over.is_validated() && own_nominal {
            Some(Box::new(Validation::new(over, steps, lattice, &growth_matrices)?))
        } else {
            None
        };
        Ok(SoundRule { over, steps, lattice, growth_matrices, growth_cache: RwLock::default(), validation })
    }

    /// The over-approximation it refines.
    pub fn over(&self) -> &Overapproximation<'a> {
        self.over
    }

    /// The delays in periods.
    pub fn steps(&self) -> &DelaySteps {
        &self.steps
    }

    /// The delayed component j.
    pub fn component(&self) -> usize {
        self.steps.component
    }

    /// The growth maps of `(applied, half_width)` over a piece of `secs` in `substeps`, from the
    /// cache when computed before (the same function of the same arguments, so bit for bit what
    /// [`SoundRule::compute_growth`] returns).
    fn growth(&self, applied: InputId, half_width: f64, secs: f64, substeps: usize) -> Arc<Growth> {
        let key = (applied.0, half_width.to_bits(), secs.to_bits(), substeps);
        let cached = self.growth_cache.read().unwrap_or_else(PoisonError::into_inner).get(&key).cloned();
        if let Some(growth) = cached {
            return growth;
        }
        let growth = Arc::new(self.compute_growth(applied, half_width, secs, substeps));
        let mut cache = self.growth_cache.write().unwrap_or_else(PoisonError::into_inner);
        if cache.len() < GROWTH_CACHE_ENTRIES {
            cache.insert(key, Arc::clone(&growth));
        }
        growth
    }

    fn compute_growth(&self, applied: InputId, half_width: f64, secs: f64, substeps: usize) -> Growth {
        let params = self.over.params();
        let mut w = params.disturbance.clone();
        w[self.steps.component] += half_width;
        let l = &self.growth_matrices[applied.index()];
        Growth {
            period: LinearGrowth::new(l, &w, secs),
            substep: LinearGrowth::new(l, &w, secs / substeps as f64),
        }
    }

    /// One period from `cell` under the applied input, with the oldest segment's level (`None`
    /// exactly when Theta = 0). With Theta = 0 this is the delay-free reach box of the
    /// instantaneous dynamics.
    pub fn step(
        &self,
        cell: CellId,
        applied: InputId,
        level: Option<Level>,
        rk4: &mut Rk4,
    ) -> Result<StepResult> {
        let params = self.over.params();
        let whole =
            Piece { secs: params.tau_secs, substeps: params.nominal_substeps, applied, delayed: level };
        self.step_pieces(cell, &[whole], rk4)
    }

    /// The pieces of one period (THEORY.md 9.11 (c)): `window` holds the inputs the plant
    /// applies (oldest first), `lags` the levels of the history segments the delayed term reads
    /// (oldest first), as [`DelaySteps::pieces`] splits the period. Every piece gets a share of
    /// `nominal_substeps` in proportion to its length, at least one.
    pub fn pieces(&self, window: &[InputId], lags: &[Level]) -> Vec<Piece> {
        let params = self.over.params();
        let (tau, n) = (params.tau_secs, params.nominal_substeps);
        self.steps
            .pieces()
            .into_iter()
            .map(|(start, end, input, lag)| {
                let (secs, substeps) = piece_shape(start, end, tau, n);
                Piece {
                    secs,
                    substeps,
                    applied: window[input.min(window.len() - 1)],
                    delayed: lags.get(lag).copied(),
                }
            })
            .collect()
    }

    /// One period from `cell` in `pieces`: the nominal solution and the growth bound compose
    /// piece by piece (each with its applied input's growth matrix and its delayed term's
    /// interval as a disturbance), and the reach tube's range of `x_j` is taken over all of
    /// them. One piece without a level is the delay-free reach box, bit for bit.
    pub fn step_pieces(&self, cell: CellId, pieces: &[Piece], rk4: &mut Rk4) -> Result<StepResult> {
        let cell = self.over.partition().cell(cell);
        if let [Piece { applied, delayed: None, .. }] = pieces {
            let reach = self.over.reach_box(&cell, *applied, rk4)?;
            let successors = self.over.successors(&reach);
            return Ok(StepResult { successors, reach, new_level: None, tube: None });
        }
        let params = self.over.params();
        let start = self.over.nominal_start(&cell);
        let r0 = self.over.initial_radius(&cell, &start);
        let mut path = Vec::new();
        let mut growths = Vec::with_capacity(pieces.len());
        let mut radius = r0.clone();
        let mut x = start.clone();
        for piece in pieces {
            let interval = piece.delayed.map(|l| self.lattice.interval(l));
            let (delayed_mid, delayed_half) = interval
                .map_or((0.0, 0.0), |i| scaled_interval(self.steps.gain, i, self.validation.is_some()));
            let growth = self.growth(piece.applied, delayed_half, piece.secs, piece.substeps);
            self.nominal_path(cell.id, &mut x, piece, delayed_mid, rk4, &mut path)?;
            radius = growth.period.apply(&radius);
            growths.push((growth, interval.unwrap_or((0.0, 0.0))));
        }
        let margin = params.integration_margin;
        let end = &path[path.len() - start.len()..];
        let (reach, tube_margin) = match &self.validation {
            None => {
                let radius: Vec<f64> = radius.into_iter().map(|r| r + margin).collect();
                (BoxN::around(end, &radius), vec![margin; start.len()])
            }
            Some(validation) => {
                let (error, tube) = validation.errors(self.over, pieces)?;
                let (mut lo, mut hi) = (end.to_vec(), end.to_vec());
                for i in 0..lo.len() {
                    let rounding = 2.0 * f64::EPSILON * end[i].abs();
                    let r = (radius[i] * (1.0 + 1e-9) + error[i] + margin + rounding).next_up();
                    (lo[i], hi[i]) = ((end[i] - r).next_down(), (end[i] + r).next_up());
                }
                (BoxN::new(lo, hi), tube.iter().map(|e| (e + margin).next_up()).collect())
            }
        };
        let successors = self.over.successors(&reach);
        // With Theta = 0 no history is kept, so there is no new segment to bound.
        if pieces.iter().all(|p| p.delayed.is_none()) {
            return Ok(StepResult { successors, reach, new_level: None, tube: None });
        }
        let tube = self.tube_range(&path, &r0, pieces, &growths, &tube_margin)?;
        let new_level = Some(self.lattice.round_outward(tube.0, tube.1)?);
        Ok(StepResult { successors, reach, new_level, tube: Some(tube) })
    }

    /// Appends to `path` the nominal solution of `x' = f(x, u) + m e_j` over one piece at every
    /// substep end, from `x` (left at the piece's end), as consecutive points of `x.len()`
    /// coordinates; the first piece's start comes first. With `m = 0` the end point equals the
    /// delay-free nominal.
    fn nominal_path(
        &self,
        cell: CellId,
        x: &mut [f64],
        piece: &Piece,
        delayed_mid: f64,
        rk4: &mut Rk4,
        path: &mut Vec<f64>,
    ) -> Result<()> {
        let dynamics = self.over.dynamics();
        let u = self.over.inputs().input(piece.applied);
        let j = self.steps.component;
        let n = piece.substeps;
        let h = piece.secs / n as f64;
        if path.is_empty() {
            path.extend_from_slice(x);
        }
        for k in 1..=n {
            rk4.integrate(
                |x, dx| {
                    dynamics.rhs(x, u, dx);
                    if delayed_mid != 0.0 {
                        dx[j] += delayed_mid;
                    }
                },
                x,
                h,
                1,
            );
            if x.iter().any(|v| !v.is_finite()) {
                let (x, u, t_secs) = (path[..x.len()].to_vec(), u.to_vec(), k as f64 * h);
                return Err(Error::NonFinite { file: None, cell: Some(u64::from(cell.0)), x, u, t_secs });
            }
            path.extend_from_slice(x);
        }
        Ok(())
    }

    /// The range of `x_j` over the reach tube: the hull of the substep boxes `path[i] ± (r(s_i) + margin)`
    /// (the radius grown piece by piece with each piece's substep map), widened by `h B_j / 2`
    /// for the motion between substeps, where `h` is the longest substep and `B` bounds `|x'|`,
    /// under every piece's input and delayed term, on a box `H + δ` that provably contains the
    /// tube (first-exit argument: `h B(H + δ) < δ`).
    fn tube_range(
        &self,
        path: &[f64],
        r0: &[f64],
        pieces: &[Piece],
        growths: &[(Arc<Growth>, (f64, f64))],
        margin: &[f64],
    ) -> Result<(f64, f64)> {
        let params = self.over.params();
        let n = r0.len();
        let j = self.steps.component;
        let mut hull = BoxN::new(vec![f64::INFINITY; n], vec![f64::NEG_INFINITY; n]);
        let (mut r, mut next) = (r0.to_vec(), vec![0.0; n]);
        let mut points = path.chunks_exact(n);
        let mut include = |x: &[f64], r: &[f64]| {
            for k in 0..n {
                hull.lo[k] = hull.lo[k].min(x[k] - r[k] - margin[k]);
                hull.hi[k] = hull.hi[k].max(x[k] + r[k] + margin[k]);
            }
        };
        if let Some(first) = points.next() {
            include(first, &r);
        }
        for (piece, (growth, _)) in pieces.iter().zip(growths) {
            for x in points.by_ref().take(piece.substeps) {
                growth.substep.apply_into(&r, &mut next);
                std::mem::swap(&mut r, &mut next);
                include(x, &r);
            }
        }
        let h = pieces.iter().map(|p| p.secs / p.substeps as f64).fold(0.0, f64::max);
        let bound = |b: &BoxN| -> Option<Vec<f64>> {
            let mut worst = vec![0.0; n];
            for (piece, (_, interval)) in pieces.iter().zip(growths) {
                let u = self.over.inputs().input(piece.applied);
                let v = self.over.dynamics().derivative_bound(b, u)?;
                let delayed_max = self.steps.gain.abs() * interval.0.abs().max(interval.1.abs());
                for (k, vk) in v.iter().enumerate() {
                    let total = vk + params.disturbance[k] + if k == j { delayed_max } else { 0.0 };
                    worst[k] = f64::max(worst[k], total);
                }
            }
            Some(worst)
        };
        let no_enclosure = || {
            Error::invalid(
                "nominal_substeps",
                "the reach tube between RK4 substeps could not be enclosed; use more substeps",
            )
        };
        // Iterate delta <- 2 h B(H + delta) until h B(H + delta) < delta: the components are
        // coupled (x1' = x2), so delta grows to a fixed point in a few rounds for small h.
        let mut delta = vec![0.0; n];
        let mut widened = hull.clone();
        for _ in 0..32 {
            for (k, d) in delta.iter().enumerate() {
                widened.lo[k] = hull.lo[k] - d;
                widened.hi[k] = hull.hi[k] + d;
            }
            let b = bound(&widened).ok_or_else(no_enclosure)?;
            if b.iter().zip(&delta).all(|(b, d)| h * b < *d || *b == 0.0) {
                let spread = 0.5 * h * b[j];
                return Ok((hull.lo[j] - spread, hull.hi[j] + spread));
            }
            for (d, b) in delta.iter_mut().zip(&b) {
                *d = 2.0 * h * b;
            }
        }
        Err(no_enclosure())
    }
}

/// Eq. (17) as printed (THEORY.md 7.11): UNSOUND, for comparison only.
pub struct PaperRule<'a> {
    over: &'a Overapproximation<'a>,
    steps: DelaySteps,
    lipschitz: f64,
}

impl<'a> PaperRule<'a> {
    /// The rule with the paper's `L2`.
    pub fn new(over: &'a Overapproximation<'a>, steps: DelaySteps, lipschitz: f64) -> Result<Self> {
        if !(lipschitz >= 0.0 && lipschitz.is_finite()) {
            return Err(Error::invalid(
                "lipschitz",
                format!("must be non-negative and finite, got {lipschitz}"),
            ));
        }
        Ok(PaperRule { over, steps, lipschitz })
    }

    /// The over-approximation whose partition, inputs and overflow it uses.
    pub fn over(&self) -> &Overapproximation<'a> {
        self.over
    }

    /// `theta2`: the largest zoom step `Lambda delta` of the knot cells, 0 for unrefined cells.
    fn theta2(&self, knots: &[CellId]) -> f64 {
        let partition = self.over.partition();
        knots
            .iter()
            .filter_map(|c| partition.cell(*c).zoom_parent)
            .filter_map(|g| partition.refined().iter().find(|r| r.parent == g))
            .map(|r| r.lambda_delta)
            .fold(0.0, f64::max)
    }

    /// One period from the knot cells (oldest first, the newest last) under the chosen input:
    /// the DDE from the spline of the knots' q, radius `2 theta2 e^{L2 tau}` in every component.
    pub fn step(&self, knots: &[CellId], input: InputId, rk4: &mut Rk4) -> Result<StepResult> {
        let params = self.over.params();
        let partition = self.over.partition();
        let qs: Vec<Vec<f64>> = knots.iter().map(|c| partition.cell(*c).q).collect();
        let j = self.steps.component;
        let tau = params.tau_secs;
        let theta = self.steps.n_segments as f64 * tau;
        let hats = Hats { start_secs: -theta, spacing_secs: tau, n_knots: qs.len() };
        let history: Vec<f64> = qs.iter().map(|q| q[j]).collect();
        let u = self.over.inputs().input(input);
        let dynamics = self.over.dynamics();
        let gain = self.steps.gain;
        let start = qs.last().cloned().unwrap_or_default();
        let mut x = start.clone();
        let n = params.nominal_substeps;
        let h = tau / n as f64;
        for k in 0..n {
            rk4.step_timed(
                |t, x, dx| {
                    dynamics.rhs(x, u, dx);
                    // With Theta = 0 the instantaneous dynamics already hold alpha x_j(t).
                    if self.steps.n_segments > 0 {
                        dx[j] += gain * hats.interpolate(&history, t - theta);
                    }
                },
                k as f64 * h,
                &mut x,
                h,
            );
            if x.iter().any(|v| !v.is_finite()) {
                let cell = knots.last().map(|c| u64::from(c.0));
                let t_secs = (k + 1) as f64 * h;
                return Err(Error::NonFinite { file: None, cell, x: start, u: u.to_vec(), t_secs });
            }
        }
        let radius = 2.0 * self.theta2(knots) * (self.lipschitz * tau).exp() + params.integration_margin;
        let reach = BoxN::around(&x, &vec![radius; x.len()]);
        let successors = self.over.successors(&reach);
        Ok(StepResult { successors, reach, new_level: None, tube: None })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::abstraction::{AbstractionParams, GrowthBound, InputSet, Integration, NominalStart, Overflow};
    use crate::model::Arm;
    use crate::space::grid::Partition;
    use crate::space::quantize::{CellSet, Logarithmic, Quantizer};

    fn paper_world() -> (Partition, InputSet, AbstractionParams) {
        let q = Quantizer::Logarithmic(Logarithmic::from_eta_a(0.2, 0.4).expect("valid"));
        let axis = q.axis(-1.0, 1.0, CellSet::LevelsInX).expect("axis");
        let partition = Partition::new(vec![axis.clone(), axis]).expect("partition");
        let u = Quantizer::uniform(0.2).expect("valid").axis(-2.5, 2.5, CellSet::LevelsInX).expect("axis");
        let params = AbstractionParams {
            tau_secs: 0.2,
            nominal_substeps: 20,
            nominal_start: NominalStart::Centre,
            growth_bound: GrowthBound::Metzler,
            overflow: Overflow::Inadmissible,
            disturbance: vec![0.0, 0.0],
            integration_margin: 1e-6,
            invariant_coordinates: Vec::new(),
            skip_avoided_cells: false,
            integration: Integration::Rk4,
        };
        (partition, InputSet::product(&[u]).expect("inputs"), params)
    }

    fn steps(n_segments: usize, gain: f64) -> DelaySteps {
        DelaySteps { n_segments, n_pending: 0, gain, component: 1, input_fraction: 0.0, state_fraction: 0.0 }
    }

    /// With alpha = 0 the sound rule's box is the delay-free reach box, bit for bit.
    #[test]
    fn zero_gain_gives_the_delay_free_box() {
        let (p, inputs, params) = paper_world();
        let over = Overapproximation::new(&p, &Arm::PAPER, &inputs, &params).expect("over");
        let lattice = LevelLattice::new(0.1).expect("lattice");
        let rule = SoundRule::new(&over, steps(1, 0.0), lattice).expect("rule");
        let mut rk4 = Rk4::new(2);
        for c in [0u32, 12, 17] {
            for u in [0u32, 12, 24] {
                let level = lattice.round_outward(-0.3, 0.5).expect("level");
                let got = rule.step(CellId(c), InputId(u), Some(level), &mut rk4).expect("step");
                let expected = over.reach_box(&p.cell(CellId(c)), InputId(u), &mut rk4).expect("box");
                assert_eq!(got.reach, expected, "cell {c} input {u}");
            }
        }
    }

    /// The tube contains the period's start and end ranges of x2 and widens with the delayed
    /// term's interval.
    #[test]
    fn tube_contains_the_reach_box_and_grows_with_the_delayed_interval() {
        let (p, inputs, params) = paper_world();
        let over = Overapproximation::new(&p, &Arm::PAPER, &inputs, &params).expect("over");
        let lattice = LevelLattice::new(0.1).expect("lattice");
        let rule = SoundRule::new(&over, steps(1, 0.5), lattice).expect("rule");
        let mut rk4 = Rk4::new(2);
        let cell = p.cell(CellId(12));
        let narrow = lattice.round_outward(0.0, 0.1).expect("level");
        let wide = lattice.round_outward(-0.9, 0.9).expect("level");
        let a = rule.step(CellId(12), InputId(12), Some(narrow), &mut rk4).expect("step");
        let b = rule.step(CellId(12), InputId(12), Some(wide), &mut rk4).expect("step");
        let (lo, hi) = a.tube.expect("tube");
        assert!(lo <= cell.lo[1] && hi >= cell.hi[1], "start range in the tube: {lo} {hi}");
        assert!(lo <= a.reach.lo[1] && hi >= a.reach.hi[1], "end range in the tube");
        let (lo_b, hi_b) = b.tube.expect("tube");
        assert!(lo_b < lo || hi_b > hi);
        assert!(b.reach.hi[1] - b.reach.lo[1] > a.reach.hi[1] - a.reach.lo[1]);
    }

    /// A period computed with the growth maps from the cache equals one computed by a rule
    /// whose cache is empty, whatever was cached before (other inputs, other levels).
    #[test]
    fn cached_growth_maps_give_the_periods_of_fresh_ones() {
        let (p, inputs, params) = paper_world();
        let over = Overapproximation::new(&p, &Arm::PAPER, &inputs, &params).expect("over");
        let lattice = LevelLattice::new(0.1).expect("lattice");
        let warm = SoundRule::new(&over, steps(1, 0.5), lattice).expect("rule");
        let mut rk4 = Rk4::new(2);
        let levels = [(0.0, 0.1), (-0.9, 0.9), (-0.3, 0.5), (0.2, 0.3)]
            .map(|(lo, hi)| lattice.round_outward(lo, hi).expect("level"));
        for (c, u, level) in
            [(12u32, 0u32, 0usize), (12, 24, 0), (17, 24, 1), (12, 0, 1), (0, 12, 2), (17, 0, 3)]
        {
            let fresh = SoundRule::new(&over, steps(1, 0.5), lattice).expect("rule");
            let (cell, input, level) = (CellId(c), InputId(u), Some(levels[level]));
            let expected = fresh.step(cell, input, level, &mut rk4).expect("step");
            for _ in 0..2 {
                assert_eq!(warm.step(cell, input, level, &mut rk4).expect("step"), expected, "{c} {u}");
            }
        }
        assert_eq!(warm.growth_cache.read().expect("not poisoned").len(), 6);
    }

    /// Theta = 0: alpha x2(t) lowers the damping to l - alpha, exactly.
    #[test]
    fn instantaneous_term_is_a_damping_change() {
        let dynamics = DelayedDynamics::new(Arm::PAPER, &steps(0, 0.5));
        let mut a = [0.0; 2];
        let mut b = [0.0; 2];
        dynamics.rhs(&[0.3, 0.7], &[1.0], &mut a);
        Arm { m: 1.96, l: 1.0 }.rhs(&[0.3, 0.7], &[1.0], &mut b);
        assert!((a[1] - b[1]).abs() < 1e-15 && a[0] == b[0]);
        assert_eq!(dynamics.growth_matrix(&[0.0])[(1, 1)], -1.0);
    }

    /// Eq. (17) with unrefined knot cells has theta2 = 0: a point, whatever the cells' size.
    #[test]
    fn paper_rule_degenerates_to_a_point_on_unrefined_cells() {
        let (p, inputs, params) = paper_world();
        let over = Overapproximation::new(&p, &Arm::PAPER, &inputs, &params).expect("over");
        let rule = PaperRule::new(&over, steps(1, 0.2), 6.0).expect("rule");
        let got = rule.step(&[CellId(12), CellId(12)], InputId(12), &mut Rk4::new(2)).expect("step");
        let width = got.reach.hi[0] - got.reach.lo[0];
        assert!(width < 1e-5, "{width}");
    }
}
