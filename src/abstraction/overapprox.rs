//! The one-step over-approximation of eq. (10), made sound: the nominal successor by RK4, the
//! deviation at time 0 around the start point, and its growth over one period (THEORY.md 7.5-7.7);
//! the successor cells of a reach box under the overflow semantics.

use nalgebra::DMatrix;

use crate::abstraction::inputs::{InputId, InputSet};
use crate::abstraction::params::{AbstractionParams, GrowthBound, Integration, NominalStart, Overflow};
use crate::error::{Error, Result, number};
use crate::math::{BoxN, LinearGrowth, Rk4};
use crate::model::validated::{BoundFailure, Field, rk4_error_bound};
use crate::model::{Dynamics, LANES, metzler_bound_violation};
use crate::space::grid::{Cell, CellId, CellRange, Partition};
use crate::space::quantize::AxisLookup;

/// The successors of one (cell, input) pair before storage.
#[derive(Debug, Clone, PartialEq)]
pub enum Successors {
    /// The box leaves the domain (with [`Overflow::Inadmissible`]) or misses it entirely.
    Inadmissible,
    /// The cells meeting the box.
    Cells(CellRange),
}

/// The most state dimensions the build's allocation-free path handles.
pub const FAST_DIM: usize = 8;

/// The one-step over-approximation of eq. (10), made sound: precomputed growth data per input,
/// usable for building the whole abstraction and for showing single reach boxes.
pub struct Overapproximation<'a> {
    partition: &'a Partition,
    dynamics: &'a dyn Dynamics,
    inputs: &'a InputSet,
    params: &'a AbstractionParams,
    /// Per input, for [`GrowthBound::Metzler`].
    metzler: Vec<LinearGrowth>,
    /// Per input and component (`input · n + i`), the validated bound of the nominal RK4's error
    /// over one period from any start in the domain ([`rk4_error_bound`]) plus the margin;
    /// empty with RK4.
    validated: Vec<f64>,
    domain: BoxN,
    /// Each axis as the build's box look-up reads it, made once ([`GridLookup`]).
    axis_lookups: Vec<AxisLookup<'a>>,
    /// Every axis's positions may settle cells ([`AxisLookup::settles_cells`]).
    settles_cells: bool,
}

/// The partition, the system and the inputs must agree on the dimensions.
fn check_dimensions(partition: &Partition, dynamics: &dyn Dynamics, inputs: &InputSet) -> Result<()> {
    let n = partition.dim();
    if dynamics.state_dim() != n {
        return Err(Error::invalid(
            "state",
            format!(
                "the partition has {n} axes but the system `{}` has {} states",
                dynamics.name(),
                dynamics.state_dim()
            ),
        ));
    }
    if dynamics.input_dim() != inputs.dim() {
        return Err(Error::invalid(
            "input",
            format!(
                "the input set has {} axes but the system `{}` has {} inputs",
                inputs.dim(),
                dynamics.name(),
                dynamics.input_dim()
            ),
        ));
    }
    Ok(())
}

/// The library's own validation of the parameters (worlds map these errors onto their keys).
fn check_params(partition: &Partition, params: &AbstractionParams) -> Result<()> {
    let n = partition.dim();
    if !(params.tau_secs > 0.0 && params.tau_secs.is_finite()) {
        return Err(Error::invalid("tau_secs", format!("must be positive, got {}", params.tau_secs)));
    }
    if params.nominal_substeps == 0 {
        return Err(Error::invalid("nominal_substeps", "must be at least 1"));
    }
    if params.disturbance.len() != n || params.disturbance.iter().any(|w| !(*w >= 0.0 && w.is_finite())) {
        return Err(Error::invalid(
            "disturbance",
            format!("must be {n} non-negative numbers, got {:?}", params.disturbance),
        ));
    }
    if !(params.integration_margin >= 0.0 && params.integration_margin.is_finite()) {
        return Err(Error::invalid("integration_margin", "must be non-negative"));
    }
    match &params.growth_bound {
        GrowthBound::Metzler => Ok(()),
        GrowthBound::Scalar { lipschitz } => check_lipschitz(*lipschitz),
        GrowthBound::PaperLiteral { lipschitz, theta1 } => {
            check_lipschitz(*lipschitz)?;
            check_paper_literal(partition, params, theta1)
        }
    }
}

fn check_lipschitz(lipschitz: f64) -> Result<()> {
    if !(lipschitz >= 0.0 && lipschitz.is_finite()) {
        return Err(Error::invalid("lipschitz", format!("must be non-negative, got {lipschitz}")));
    }
    Ok(())
}

/// Eq. (10) needs one theta1 per axis, no zoom cells and the nominal start at q.
fn check_paper_literal(partition: &Partition, params: &AbstractionParams, theta1: &[f64]) -> Result<()> {
    if theta1.len() != partition.dim() {
        return Err(Error::invalid("growth_bound", "paper: one theta1 per state axis"));
    }
    if !partition.refined().is_empty() {
        return Err(Error::invalid(
            "growth_bound",
            "paper: eq. (10) has no rule for zoom sub-cells (the paper gives none for its refined model, THEORY.md 10.11); use metzler or scalar",
        ));
    }
    if params.nominal_start != NominalStart::Q {
        return Err(Error::invalid(
            "nominal_start",
            "eq. (10) starts the nominal trajectory at q: use `q` with growth_bound = \"paper\"",
        ));
    }
    Ok(())
}

/// Per input, the growth map of the system's Metzler matrix with the disturbance bound, after
/// [`check_growth_matrix`].
fn metzler_maps(
    dynamics: &dyn Dynamics,
    inputs: &InputSet,
    params: &AbstractionParams,
    domain: &BoxN,
) -> Result<Vec<LinearGrowth>> {
    inputs
        .input_ids()
        .map(|id| {
            let u = inputs.input(id);
            let l = dynamics.growth_matrix(u);
            check_growth_matrix(dynamics, &l, domain, u)?;
            let map = LinearGrowth::new(&l, &params.disturbance, params.tau_secs);
            if map.transition.iter().chain(&map.disturbance_term).any(|v| !v.is_finite()) {
                return Err(growth_error(u, "gives a non-finite growth bound e^{L tau} over one period (shorten abstraction.tau_secs or check the system's parameters)".into()));
            }
            Ok(map)
        })
        .collect()
}

/// Per input, the validated bound of the nominal RK4's error over one period from every start
/// in the domain (which needs the Metzler growth bound); empty with RK4.
fn validated_bounds(
    dynamics: &dyn Dynamics,
    inputs: &InputSet,
    params: &AbstractionParams,
    domain: &BoxN,
) -> Result<Vec<Vec<f64>>> {
    use rayon::prelude::*;
    if params.integration == Integration::Rk4 {
        return Ok(Vec::new());
    }
    if !matches!(params.growth_bound, GrowthBound::Metzler) {
        return Err(Error::invalid("integration", "validated integration needs the Metzler growth bound"));
    }
    let start = domain.intervals();
    let ids: Vec<InputId> = inputs.input_ids().collect();
    ids.par_iter()
        .map(|id| {
            let u = inputs.input(*id);
            let field = Field { dynamics, u, extra: None };
            let growth = dynamics.growth_matrix(u);
            rk4_error_bound(&field, &growth, &start, params.tau_secs, params.nominal_substeps)
                .map(|b| b.end)
                .map_err(|f| bound_error(dynamics, u, "the domain", &f))
        })
        .collect()
}

/// The error for a validated bound that could not be found, naming the key to change.
pub(crate) fn bound_error(dynamics: &dyn Dynamics, u: &[f64], region: &str, failure: &BoundFailure) -> Error {
    let what = format!("validated integration of `{}` under u = {u:?} from {region}", dynamics.name());
    let rk4 =
        "or use abstraction.integration = \"rk4\" (RK4 plus integration_margin, which `check` estimates)";
    match failure {
        BoundFailure::Unsupported => Error::invalid(
            "integration",
            format!("{what}: the system gives no Taylor and rounding arithmetic of its vector field; {rk4}"),
        ),
        BoundFailure::Undefined(t) => Error::invalid(
            "integration",
            format!(
                "{what}: f is undefined, not smooth (abs, min or max at a kink, a division by an interval holding 0, sqrt or log at or below 0, tan at a pole) or not finite on the box the solutions may reach at t = {} s into the period; shrink the state set, {rk4}",
                number(*t)
            ),
        ),
        BoundFailure::NoApriori(t) => Error::invalid(
            "nominal_substeps",
            format!(
                "{what}: no a priori enclosure of the solutions over the substep at t = {} s into the period: raise abstraction.nominal_substeps, {rk4}",
                number(*t)
            ),
        ),
        BoundFailure::GrowthMatrix(t) => Error::invalid(
            "integration",
            format!(
                "{what}: the growth matrix L(u) does not dominate the Jacobian on the box the solutions may reach at t = {} s into the period; {rk4}",
                number(*t)
            ),
        ),
        BoundFailure::NotSettled => Error::invalid(
            "integration",
            format!(
                "{what}: the error bound grows faster than the boxes it assumes; raise abstraction.nominal_substeps, {rk4}"
            ),
        ),
    }
}

/// How many random states of the domain (besides its centre) the Jacobian is sampled at, per
/// input, to refuse a growth matrix below it.
const JACOBIAN_SAMPLES: usize = 32;

/// A growth matrix must be a finite n×n Metzler matrix (off-diagonal entries at least 0) and, at
/// the sampled states of the domain, dominate the finite-difference Jacobian (Reissig, Weber &
/// Rungger 2017, Thm. VIII.5's hypothesis). The sampling refuses a wrong matrix; it does not
/// prove a right one (that is the system's own proof, `Dynamics::growth_matrix`).
fn check_growth_matrix(dynamics: &dyn Dynamics, l: &DMatrix<f64>, domain: &BoxN, u: &[f64]) -> Result<()> {
    let n = domain.lo.len();
    if l.nrows() != n || l.ncols() != n || l.iter().any(|v| !v.is_finite()) {
        return Err(growth_error(u, format!("must be a finite {n}x{n} matrix")));
    }
    if let Some((i, j)) =
        (0..n).flat_map(|i| (0..n).map(move |j| (i, j))).find(|&(i, j)| i != j && l[(i, j)] < 0.0)
    {
        return Err(growth_error(
            u,
            format!("is not Metzler: L[{i}][{j}] = {} < 0 off the diagonal", number(l[(i, j)])),
        ));
    }
    let seed = u.iter().fold(0x5eed, |h: u64, v| h.rotate_left(7) ^ v.to_bits());
    if let Some(v) = metzler_bound_violation(dynamics, l, domain, u, JACOBIAN_SAMPLES, seed) {
        let (i, j) = v.entry;
        let what = if i == j { format!("df{i}/dx{j}") } else { format!("|df{i}/dx{j}|") };
        return Err(growth_error(
            u,
            format!(
                "is below the Jacobian: {what} = {} at x = {:?} exceeds L[{i}][{j}] = {} (sampled by finite differences)",
                number(v.required),
                v.x,
                number(v.declared)
            ),
        ));
    }
    Ok(())
}

fn growth_error(u: &[f64], message: String) -> Error {
    Error::invalid("growth_matrix", format!("the system's growth matrix L(u) at u = {u:?} {message}"))
}

impl<'a> Overapproximation<'a> {
    /// Validates dimensions and parameters and precomputes the growth bounds.
    pub fn new(
        partition: &'a Partition,
        dynamics: &'a dyn Dynamics,
        inputs: &'a InputSet,
        params: &'a AbstractionParams,
    ) -> Result<Self> {
        check_dimensions(partition, dynamics, inputs)?;
        check_params(partition, params)?;
        let metzler = match params.growth_bound {
            GrowthBound::Metzler => metzler_maps(dynamics, inputs, params, &partition.domain())?,
            _ => Vec::new(),
        };
        let validated = validated_bounds(dynamics, inputs, params, &partition.domain())?
            .into_iter()
            .flat_map(|e| e.into_iter().map(|v| v + params.integration_margin))
            .collect();
        let axis_lookups: Vec<AxisLookup<'a>> = partition.axes().iter().map(|axis| axis.lookup()).collect();
        Ok(Overapproximation {
            partition,
            dynamics,
            inputs,
            params,
            metzler,
            validated,
            domain: partition.domain(),
            settles_cells: axis_lookups.iter().all(AxisLookup::settles_cells),
            axis_lookups,
        })
    }

    /// The partition.
    pub fn partition(&self) -> &Partition {
        self.partition
    }

    /// The inputs.
    pub fn inputs(&self) -> &InputSet {
        self.inputs
    }

    /// The parameters.
    pub fn params(&self) -> &AbstractionParams {
        self.params
    }

    /// The dynamics.
    pub fn dynamics(&self) -> &dyn Dynamics {
        self.dynamics
    }

    /// The start point of the nominal trajectory of a cell.
    pub fn nominal_start(&self, cell: &Cell) -> Vec<f64> {
        match self.params.nominal_start {
            NominalStart::Q => cell.q.clone(),
            NominalStart::Centre => cell.centre(),
        }
    }

    /// The deviation vector at time 0: `max(s_i - lo_i, hi_i - s_i)` around the start point `s`.
    /// For log cells started at `q` it equals `theta1 |q_i|` off the dead zone and the dead-zone
    /// half-width on it (THEORY.md 7.5).
    /// With validated integration it is rounded up, so that the cell lies in `start ± r0`.
    pub fn initial_radius(&self, cell: &Cell, start: &[f64]) -> Vec<f64> {
        let validated = self.is_validated();
        (0..start.len())
            .map(|i| {
                let r = (start[i] - cell.lo[i]).max(cell.hi[i] - start[i]).max(0.0);
                if validated { r.next_up() } else { r }
            })
            .collect()
    }

    /// Whether the nominal solutions' errors are bounded by proof (`integration = "validated"`).
    pub fn is_validated(&self) -> bool {
        self.params.integration == Integration::Validated
    }

    /// The validated bound of the nominal RK4's error over one period under `input`, from any
    /// start in the domain; `None` with RK4.
    pub fn validated_error(&self, input: InputId) -> Option<Vec<f64>> {
        let n = self.partition.dim();
        let margin = self.params.integration_margin;
        let at = input.index() * n;
        self.validated.get(at..at + n).map(|e| e.iter().map(|v| v - margin).collect())
    }

    /// The radius `r` of a validated reach box `[x - r, x + r]` around a nominal `x` with
    /// `|x| <= magnitude`: the grown radius enlarged by `1 + 1e-9` (the matrix exponential's
    /// rounding), the validated error and the margin, plus `8 eps magnitude`, all enlarged by
    /// `1 + 8 eps` (and the smallest normal number). That covers the roundings of this sum and of
    /// the box's ends computed in `f64` (each within `u (|x| + r)`), without a branch.
    #[inline]
    pub fn validated_radius(&self, input: InputId, grown: f64, component: usize, magnitude: f64) -> f64 {
        let n = self.partition.dim();
        let extra = self.validated.get(input.index() * n + component).copied().unwrap_or(f64::INFINITY);
        (grown * (1.0 + 1e-9) + extra + 8.0 * f64::EPSILON * magnitude) * (1.0 + 8.0 * f64::EPSILON)
            + f64::MIN_POSITIVE
    }

    /// The grown radius at time tau (without the integration margin).
    pub fn grown_radius(&self, cell: &Cell, input: InputId, r0: &[f64]) -> Vec<f64> {
        let tau = self.params.tau_secs;
        let w_max = self.params.disturbance.iter().copied().fold(0.0, f64::max);
        // ∫_0^tau e^{L s} ds = (e^{L tau} - 1)/L, and tau for L = 0.
        let integral = |l: f64| {
            if l > 0.0 { ((l * tau).exp() - 1.0) / l } else { tau }
        };
        match &self.params.growth_bound {
            GrowthBound::Metzler => self.metzler[input.index()].apply(r0),
            GrowthBound::Scalar { lipschitz } => {
                let r_max = r0.iter().copied().fold(0.0, f64::max);
                let r = (lipschitz * tau).exp() * r_max + w_max * integral(*lipschitz);
                vec![r; r0.len()]
            }
            GrowthBound::PaperLiteral { lipschitz, theta1 } => cell
                .q
                .iter()
                .zip(theta1)
                .map(|(q, t)| {
                    let qbar = q.abs() + if *q == 0.0 { 1.0 } else { 0.0 };
                    t * (lipschitz * tau).exp() * qbar + w_max * integral(*lipschitz)
                })
                .collect(),
        }
    }

    /// The nominal successor `x(tau, s, u)` by RK4 from the start point `s`.
    pub fn nominal_post(&self, start: &[f64], input: InputId, rk4: &mut Rk4) -> Result<Vec<f64>> {
        self.nominal_post_of(None, start, input, rk4)
    }

    /// [`Overapproximation::nominal_post`], with the cell it starts in named in the error.
    fn nominal_post_of(
        &self,
        cell: Option<CellId>,
        start: &[f64],
        input: InputId,
        rk4: &mut Rk4,
    ) -> Result<Vec<f64>> {
        let u = self.inputs.input(input);
        let mut x = start.to_vec();
        self.dynamics.flow(&mut x, u, self.params.tau_secs, self.params.nominal_substeps, rk4);
        if x.iter().any(|v| !v.is_finite()) {
            return Err(self.non_finite(cell, start, input, rk4));
        }
        Ok(x)
    }

    /// The error for a nominal solution that became non-finite: integrates again, one substep at
    /// a time, to name the time into the period where the first non-finite value appeared (only
    /// on this failure path, so the build's hot loop is unchanged).
    pub(crate) fn non_finite(
        &self,
        cell: Option<CellId>,
        start: &[f64],
        input: InputId,
        rk4: &mut Rk4,
    ) -> Error {
        let u = self.inputs.input(input);
        let substeps = self.params.nominal_substeps;
        let h = self.params.tau_secs / substeps as f64;
        let mut x = start.to_vec();
        let first_bad = (1..=substeps).find(|_| {
            self.dynamics.flow(&mut x, u, h, 1, rk4);
            x.iter().any(|v| !v.is_finite())
        });
        Error::NonFinite {
            file: None,
            cell: cell.map(|c| u64::from(c.0)),
            x: start.to_vec(),
            u: u.to_vec(),
            t_secs: first_bad.unwrap_or(substeps) as f64 * h,
        }
    }

    /// The closed box over-approximating every state reachable in one period from the cell under
    /// the input: nominal ± (grown radius + integration margin), or with validated integration
    /// the enclosure of the nominal ± (grown radius + margin), rounded outward.
    pub fn reach_box(&self, cell: &Cell, input: InputId, rk4: &mut Rk4) -> Result<BoxN> {
        let start = self.nominal_start(cell);
        let r0 = self.initial_radius(cell, &start);
        if self.is_validated() {
            return self.validated_reach_box(cell, &start, &r0, input, rk4);
        }
        let nominal = self.nominal_post_of(Some(cell.id), &start, input, rk4)?;
        let radius: Vec<f64> = self
            .grown_radius(cell, input, &r0)
            .into_iter()
            .map(|r| r + self.params.integration_margin)
            .collect();
        Ok(BoxN::around(&nominal, &radius))
    }

    /// The validated reach box: the nominal RK4 successor `x` ± [`Overapproximation::validated_radius`].
    fn validated_reach_box(
        &self,
        cell: &Cell,
        start: &[f64],
        r0: &[f64],
        input: InputId,
        rk4: &mut Rk4,
    ) -> Result<BoxN> {
        let x = self.nominal_post_of(Some(cell.id), start, input, rk4)?;
        let grown = self.grown_radius(cell, input, r0);
        let (mut lo, mut hi) = (x.clone(), x);
        for i in 0..lo.len() {
            let r = self.validated_radius(input, grown[i], i, lo[i].abs());
            (lo[i], hi[i]) = (lo[i] - r, hi[i] + r);
        }
        Ok(BoxN::new(lo, hi))
    }

    /// Whether [`Overapproximation::reach_bounds`] takes its allocation-free path: the Metzler
    /// bound, at most [`FAST_DIM`] dimensions.
    fn fast_path(&self) -> bool {
        self.partition.dim() <= FAST_DIM && matches!(self.params.growth_bound, GrowthBound::Metzler)
    }

    /// The nominal start point of the cell and the deviation `r0` around it, into `start` and `r0`
    /// (as [`Overapproximation::nominal_start`] and [`Overapproximation::initial_radius`]).
    fn start_and_deviation(&self, cell: &Cell, start: &mut [f64], r0: &mut [f64]) {
        for i in 0..start.len() {
            start[i] = match self.params.nominal_start {
                NominalStart::Q => cell.q[i],
                NominalStart::Centre => 0.5 * (cell.lo[i] + cell.hi[i]),
            };
            r0[i] = (start[i] - cell.lo[i]).max(cell.hi[i] - start[i]).max(0.0);
            if self.is_validated() {
                r0[i] = r0[i].next_up();
            }
        }
    }

    /// The reach box `x ± (e^{L tau} r0 + margin)` around the nominal successor `x` into `lo` and
    /// `hi`, or the error naming the cell if `x` is not finite.
    fn finish_bounds(
        &self,
        cell: &Cell,
        input: InputId,
        (start, r0, x): (&[f64], &[f64], &[f64]),
        rk4: &mut Rk4,
        lo: &mut [f64],
        hi: &mut [f64],
    ) -> Result<()> {
        if x.iter().any(|v| !v.is_finite()) {
            return Err(self.non_finite(Some(cell.id), start, input, rk4));
        }
        let mut radius = [0.0f64; FAST_DIM];
        let radius = &mut radius[..x.len()];
        self.metzler[input.index()].apply_into(r0, radius);
        if self.is_validated() {
            for i in 0..x.len() {
                let r = self.validated_radius(input, radius[i], i, x[i].abs());
                (lo[i], hi[i]) = (x[i] - r, x[i] + r);
            }
            return Ok(());
        }
        for i in 0..x.len() {
            let r = radius[i] + self.params.integration_margin;
            (lo[i], hi[i]) = (x[i] - r, x[i] + r);
        }
        Ok(())
    }

    /// [`Overapproximation::reach_box`] into `lo` and `hi`, with the same operations in the same
    /// order (so the same bits) and, for the Metzler bound in at most [`FAST_DIM`] dimensions,
    /// no allocation (the build's hot path).
    pub fn reach_bounds(
        &self,
        cell: &Cell,
        input: InputId,
        rk4: &mut Rk4,
        lo: &mut [f64],
        hi: &mut [f64],
    ) -> Result<()> {
        if !self.fast_path() {
            let reach = self.reach_box(cell, input, rk4)?;
            lo.copy_from_slice(&reach.lo);
            hi.copy_from_slice(&reach.hi);
            return Ok(());
        }
        let n = cell.lo.len();
        let (mut start, mut r0) = ([0.0f64; FAST_DIM], [0.0f64; FAST_DIM]);
        self.start_and_deviation(cell, &mut start[..n], &mut r0[..n]);
        let mut x = start;
        let u = self.inputs.input(input);
        self.dynamics.flow(&mut x[..n], u, self.params.tau_secs, self.params.nominal_substeps, rk4);
        self.finish_bounds(cell, input, (&start[..n], &r0[..n], &x[..n]), rk4, lo, hi)
    }

    /// [`Overapproximation::reach_bounds`] of up to [`LANES`] cells under one input: a full group
    /// has its nominal flows integrated together ([`Dynamics::flow_lanes`]), the same bits as one
    /// by one, a shorter group goes one by one. Cell `k`'s box goes to `lo[k * n..(k + 1) * n]`
    /// and `hi[...]`.
    pub fn reach_bounds_lanes(
        &self,
        cells: &[Cell],
        input: InputId,
        rk4: &mut Rk4,
        lo: &mut [f64],
        hi: &mut [f64],
    ) -> Result<()> {
        debug_assert!(cells.len() <= LANES);
        let n = self.partition.dim();
        let (lo, hi) = (lo.chunks_exact_mut(n), hi.chunks_exact_mut(n));
        if cells.len() < LANES || !self.fast_path() {
            for ((cell, lo), hi) in cells.iter().zip(lo).zip(hi) {
                self.reach_bounds(cell, input, rk4, lo, hi)?;
            }
            return Ok(());
        }
        let (mut starts, mut r0s) = ([0.0f64; FAST_DIM * LANES], [0.0f64; FAST_DIM * LANES]);
        let (starts, r0s) = (&mut starts[..n * LANES], &mut r0s[..n * LANES]);
        for ((cell, start), r0) in cells.iter().zip(starts.chunks_exact_mut(n)).zip(r0s.chunks_exact_mut(n)) {
            self.start_and_deviation(cell, start, r0);
        }
        let mut xs = [0.0f64; FAST_DIM * LANES];
        let xs = &mut xs[..n * LANES];
        xs.copy_from_slice(starts);
        let u = self.inputs.input(input);
        self.dynamics.flow_lanes(xs, u, self.params.tau_secs, self.params.nominal_substeps, rk4);
        let lanes = starts.chunks_exact(n).zip(r0s.chunks_exact(n)).zip(xs.chunks_exact(n));
        for ((cell, ((start, r0), x)), (lo, hi)) in cells.iter().zip(lanes).zip(lo.zip(hi)) {
            self.finish_bounds(cell, input, (start, r0, x), rk4, lo, hi)?;
        }
        Ok(())
    }

    /// The look-up of successor boxes of `D` axes on a partition without zoom cells
    /// ([`GridLookup::successor_grid_box`]), `D` at most the partition's dimension.
    #[inline(always)]
    pub fn grid_lookup<const D: usize>(&self) -> GridLookup<'_, D> {
        GridLookup {
            axes: self.axis_lookups[..D].try_into().expect("D axes"),
            inadmissible_outside: self.params.overflow == Overflow::Inadmissible,
            settles_cells: self.settles_cells,
        }
    }

    /// The successor cells of a reach box under the overflow semantics.
    pub fn successors(&self, reach: &BoxN) -> Successors {
        match self.params.overflow {
            Overflow::Inadmissible if !self.domain.contains_box(reach) => Successors::Inadmissible,
            _ => match self.partition.cells_meeting(reach) {
                Some(range) => Successors::Cells(range),
                None => Successors::Inadmissible,
            },
        }
    }
}

/// What the build's look-up of successor boxes reads ([`Overapproximation::grid_lookup`]): the
/// axes' look-ups, made once with the over-approximation, by reference (the domain is the union
/// of the cells, `[b_0, b_n]` on each axis, which they know). The build takes one per group of
/// cells; a copy of the axes' numbers per group cost some 90 instructions a group (0.7 % of
/// DC-DC's build).
#[derive(Debug, Clone, Copy)]
pub struct GridLookup<'a, const D: usize> {
    axes: &'a [AxisLookup<'a>; D],
    /// The overflow semantics is [`Overflow::Inadmissible`].
    inadmissible_outside: bool,
    /// Every axis's positions may settle cells ([`AxisLookup::settles_cells`]).
    settles_cells: bool,
}

impl<const D: usize> GridLookup<'_, D> {
    /// [`Overapproximation::successors`] of the box `[lo, hi]` of `D` axes on a partition without
    /// zoom cells, without allocating: the grid index range of each axis, or `None` if the input
    /// is inadmissible. The axes are a constant so that the build's hot loop unrolls. A box
    /// whose ends are all settled by their positions lies strictly inside the grid's cells, so
    /// inside the domain (their union): the domain is tested only for the others.
    #[inline(always)]
    pub fn successor_grid_box(&self, lo: &[f64; D], hi: &[f64; D]) -> Option<[(usize, usize); D]> {
        let mut range = [(0, 0); D];
        // Both ends on every axis settled by their positions, tested together: one branch a box.
        if self.settles_cells {
            let mut settled = true;
            for i in 0..D {
                let (first, first_settled) = self.axes[i].settled_cell(lo[i]);
                let (last, last_settled) = self.axes[i].settled_cell(hi[i]);
                settled &= first_settled & last_settled & (lo[i] <= hi[i]);
                range[i] = (first, last);
            }
            if settled {
                return Some(range);
            }
        }
        if self.inadmissible_outside && !(0..D).all(|i| self.axes[i].covers(lo[i], hi[i])) {
            return None;
        }
        for i in 0..D {
            range[i] = self.axes[i].cells_meeting_by_boundaries(lo[i], hi[i])?;
        }
        Some(range)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::abstraction::params::{GrowthBound, Integration};
    use crate::model::Arm;
    use crate::space::grid::CellId;
    use crate::space::quantize::{CellSet, Logarithmic, Quantizer};

    fn paper_partition() -> Partition {
        let q = Quantizer::Logarithmic(Logarithmic::from_eta_a(0.2, 0.4).expect("valid"));
        let axis = q.axis(-1.0, 1.0, CellSet::LevelsInX).expect("axis");
        Partition::new(vec![axis.clone(), axis]).expect("partition")
    }

    fn paper_inputs() -> InputSet {
        let axis = Quantizer::uniform(0.2).expect("valid").axis(-2.5, 2.5, CellSet::LevelsInX);
        InputSet::product(&[axis.expect("axis")]).expect("inputs")
    }

    fn params(growth_bound: GrowthBound) -> AbstractionParams {
        AbstractionParams {
            tau_secs: 0.2,
            nominal_substeps: 20,
            nominal_start: NominalStart::Q,
            growth_bound,
            overflow: Overflow::Inadmissible,
            disturbance: vec![0.0, 0.0],
            integration_margin: 0.0,
            invariant_coordinates: Vec::new(),
            skip_avoided_cells: false,
            integration: Integration::Rk4,
        }
    }

    /// THEORY.md 7.5: the deviation around q is theta1 |q_i| off the dead zone (0.18 for 0.72) and the
    /// dead-zone half-width on it (0.4, not eq. (10)'s theta1 · 1 = 0.25).
    #[test]
    fn initial_radius_is_the_true_deviation_around_q() {
        let (p, inputs) = (paper_partition(), paper_inputs());
        let params = params(GrowthBound::Metzler);
        let over = Overapproximation::new(&p, &Arm::PAPER, &inputs, &params).expect("valid");
        let cell = p.cell(CellId(22)); // q = (0.72, 0)
        let r0 = over.initial_radius(&cell, &cell.q);
        assert!((r0[0] - 0.18).abs() < 1e-12 && (r0[1] - 0.4).abs() < 1e-12, "{r0:?}");
        let centre = cell.centre();
        let r_centre = over.initial_radius(&cell, &centre);
        assert!((r_centre[0] - 0.15).abs() < 1e-12, "{r_centre:?}");
    }

    /// THEORY.md 8.2: eq. (10) with L1 = 6 gives 0.5976 for |q| = 0.72, 0.3984 for 0.48 and 0.8300 for 0.
    #[test]
    fn paper_radius_matches_the_printed_formula() {
        let (p, inputs) = (paper_partition(), paper_inputs());
        let params = params(GrowthBound::PaperLiteral { lipschitz: 6.0, theta1: vec![0.25, 0.25] });
        let over = Overapproximation::new(&p, &Arm::PAPER, &inputs, &params).expect("valid");
        let cell = p.cell(CellId(19)); // q = (0.48, 0.72)
        let r = over.grown_radius(&cell, InputId(0), &[0.0, 0.0]);
        assert!((r[0] - 0.3984).abs() < 1e-4 && (r[1] - 0.5976).abs() < 1e-4, "{r:?}");
        let centre = p.cell(CellId(12));
        let r = over.grown_radius(&centre, InputId(0), &[0.0, 0.0]);
        assert!((r[0] - 0.8300).abs() < 1e-4, "{r:?}");
    }

    /// The build's allocation-free reach box is [`Overapproximation::reach_box`], bit for bit, for
    /// every cell and input, from either start point.
    #[test]
    fn reach_bounds_equal_the_reach_box() {
        let (p, inputs) = (paper_partition(), paper_inputs());
        for nominal_start in [NominalStart::Q, NominalStart::Centre] {
            let params =
                AbstractionParams { nominal_start, integration_margin: 1e-6, ..params(GrowthBound::Metzler) };
            let over = Overapproximation::new(&p, &Arm::PAPER, &inputs, &params).expect("valid");
            let mut rk4 = Rk4::new(2);
            let (mut lo, mut hi) = ([0.0; 2], [0.0; 2]);
            for c in p.cell_ids() {
                let cell = p.cell(c);
                for u in inputs.input_ids() {
                    let reach = over.reach_box(&cell, u, &mut rk4).expect("finite");
                    over.reach_bounds(&cell, u, &mut rk4, &mut lo, &mut hi).expect("finite");
                    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                    assert_eq!((bits(&lo), bits(&hi)), (bits(&reach.lo), bits(&reach.hi)), "{c:?} {u:?}");
                }
            }
        }
    }

    /// A 1-D test system: `x' = rate` below `wall`, NaN from there on, with a declared growth
    /// matrix `[[declared]]` (the Jacobian is 0 below the wall).
    struct Wall {
        rate: f64,
        wall: f64,
        declared: f64,
        jacobian: f64,
    }

    impl Dynamics for Wall {
        fn name(&self) -> &str {
            "wall"
        }
        fn state_dim(&self) -> usize {
            1
        }
        fn input_dim(&self) -> usize {
            1
        }
        fn rhs(&self, x: &[f64], _: &[f64], dx: &mut [f64]) {
            dx[0] = if x[0] < self.wall { self.rate + self.jacobian * x[0] } else { f64::NAN };
        }
        fn growth_matrix(&self, _: &[f64]) -> DMatrix<f64> {
            DMatrix::from_element(1, 1, self.declared)
        }
        fn parameters(&self) -> Vec<(String, f64)> {
            Vec::new()
        }
    }

    fn line(lo: f64, hi: f64, eta: f64) -> Partition {
        Partition::new(vec![
            Quantizer::uniform(eta).expect("valid").axis(lo, hi, CellSet::LevelsInX).expect("axis"),
        ])
        .expect("partition")
    }

    fn one_input() -> InputSet {
        let axis = Quantizer::uniform(1.0).expect("valid").axis(-0.5, 0.5, CellSet::LevelsInX);
        InputSet::product(&[axis.expect("axis")]).expect("inputs")
    }

    /// Issue 13 item 5: a NaN from the dynamics names the cell, the input and the time into the
    /// period where it appeared. From the cell [3.5, 4.5] (centre 4) at rate 1 the wall at 5.03
    /// is reached 1.03 s in: with 20 substeps of 0.1 s, the 11th substep's second stage
    /// evaluates `f` at 5.05, so the first NaN is at the end of that substep, t = 1.1 s.
    #[test]
    fn a_nan_of_the_dynamics_names_the_cell_the_input_and_the_time() {
        let (p, inputs) = (line(0.0, 10.0, 1.0), one_input());
        let params = AbstractionParams {
            tau_secs: 2.0,
            nominal_start: NominalStart::Centre,
            disturbance: vec![0.0],
            ..params(GrowthBound::Metzler)
        };
        let wall = Wall { rate: 1.0, wall: 5.03, declared: 0.0, jacobian: 0.0 };
        let over = Overapproximation::new(&p, &wall, &inputs, &params).expect("valid");
        let cell = p.cell(p.cell_of(&[4.0]).expect("inside"));
        let mut rk4 = Rk4::new(1);
        let (mut lo, mut hi) = ([0.0], [0.0]);
        for result in [
            over.reach_box(&cell, InputId(0), &mut rk4).map(|_| ()),
            over.reach_bounds(&cell, InputId(0), &mut rk4, &mut lo, &mut hi),
        ] {
            match result {
                Err(Error::NonFinite { cell: Some(c), x, u, t_secs, .. }) => {
                    assert_eq!(c, u64::from(cell.id.0));
                    assert_eq!((x, u), (vec![4.0], vec![0.0]));
                    assert!((t_secs - 1.1).abs() < 1e-12, "{t_secs}");
                }
                other => panic!("{other:?}"),
            }
        }
        let message = over.reach_box(&cell, InputId(0), &mut rk4).expect_err("nan").to_string();
        assert!(message.contains("1.1 s into the period") && message.contains("cell 4 "), "{message}");
    }

    /// Issue 13 item 5: a growth matrix below the sampled Jacobian is refused, with the entry,
    /// the state and both values; so is one with a negative off-diagonal entry.
    #[test]
    fn growth_matrices_below_the_jacobian_or_not_metzler_are_refused() {
        let (p, inputs) = (line(0.0, 10.0, 1.0), one_input());
        let params = AbstractionParams { disturbance: vec![0.0], ..params(GrowthBound::Metzler) };
        let low = Wall { rate: 0.0, wall: f64::INFINITY, declared: 1.0, jacobian: 2.0 };
        let message = Overapproximation::new(&p, &low, &inputs, &params).err().expect("refused").to_string();
        assert!(message.contains("df0/dx0 = 1.99") && message.contains("exceeds L[0][0] = 1"), "{message}");
        let exact = Wall { declared: 2.0, ..low };
        assert!(Overapproximation::new(&p, &exact, &inputs, &params).is_ok());

        let plane = paper_partition();
        let params2 = AbstractionParams { disturbance: vec![0.0, 0.0], ..params.clone() };
        struct Twisted;
        impl Dynamics for Twisted {
            fn name(&self) -> &str {
                "twisted"
            }
            fn state_dim(&self) -> usize {
                2
            }
            fn input_dim(&self) -> usize {
                1
            }
            fn rhs(&self, x: &[f64], _: &[f64], dx: &mut [f64]) {
                dx.copy_from_slice(&[-x[1], x[0]]);
            }
            fn growth_matrix(&self, _: &[f64]) -> DMatrix<f64> {
                DMatrix::from_row_slice(2, 2, &[0.0, -1.0, 1.0, 0.0])
            }
            fn parameters(&self) -> Vec<(String, f64)> {
                Vec::new()
            }
        }
        let message = Overapproximation::new(&plane, &Twisted, &paper_inputs(), &params2)
            .err()
            .expect("refused")
            .to_string();
        assert!(message.contains("is not Metzler: L[0][1] = -1"), "{message}");
    }

    /// A growth bound that overflows over one period is an error, not an infinite radius that
    /// would make every input silently inadmissible.
    #[test]
    fn an_infinite_growth_bound_is_refused() {
        let (p, inputs) = (line(0.0, 10.0, 1.0), one_input());
        let params =
            AbstractionParams { disturbance: vec![0.0], tau_secs: 1.0, ..params(GrowthBound::Metzler) };
        let steep = Wall { rate: 0.0, wall: f64::INFINITY, declared: 1e6, jacobian: 1e6 };
        let message =
            Overapproximation::new(&p, &steep, &inputs, &params).err().expect("refused").to_string();
        assert!(message.contains("non-finite growth bound"), "{message}");
    }

    #[test]
    fn metzler_radius_is_the_matrix_exponential() {
        let (p, inputs) = (paper_partition(), paper_inputs());
        let params = params(GrowthBound::Metzler);
        let over = Overapproximation::new(&p, &Arm::PAPER, &inputs, &params).expect("valid");
        let cell = p.cell(CellId(12));
        let r = over.grown_radius(&cell, InputId(12), &[0.4, 0.4]);
        // e^{0.2 L_M} (0.4, 0.4) with THEORY.md 8.2's matrix.
        assert!((r[0] - 0.4 * (1.03579 + 0.17505)).abs() < 1e-4, "{r:?}");
        assert!((r[1] - 0.4 * (0.34310 + 0.77321)).abs() < 1e-4, "{r:?}");
    }

    #[test]
    fn boxes_leaving_the_domain_are_inadmissible_or_clipped() {
        let (p, inputs) = (paper_partition(), paper_inputs());
        let sound = params(GrowthBound::Metzler);
        let over = Overapproximation::new(&p, &Arm::PAPER, &inputs, &sound).expect("valid");
        let outside = BoxN::new(vec![0.8, 0.0], vec![1.0, 0.1]);
        assert_eq!(over.successors(&outside), Successors::Inadmissible);
        let clip = AbstractionParams { overflow: Overflow::Clip, ..sound.clone() };
        let over = Overapproximation::new(&p, &Arm::PAPER, &inputs, &clip).expect("valid");
        assert!(matches!(over.successors(&outside), Successors::Cells(_)));
        let far = BoxN::new(vec![2.0, 2.0], vec![3.0, 3.0]);
        assert_eq!(over.successors(&far), Successors::Inadmissible);
    }

    proptest::proptest! {
        /// The build's grid look-up is [`Overapproximation::successors`], under both overflow
        /// semantics, on a uniform and a logarithmic grid, for boxes inside, across and outside
        /// the domain, with ends on, next to and between boundaries.
        #[test]
        fn the_grid_lookup_is_the_general_one(
            logarithmic in proptest::bool::ANY,
            clip in proptest::bool::ANY,
            corners in proptest::array::uniform4(-1.3f64..1.3),
            snap in proptest::array::uniform4((proptest::bool::ANY, -2i32..=2)),
        ) {
            let q = if logarithmic {
                Quantizer::Logarithmic(Logarithmic::from_eta_a(0.2, 0.4).expect("valid"))
            } else {
                Quantizer::uniform(0.1).expect("valid")
            };
            let axis = q.axis(-1.0, 1.0, CellSet::LevelsInX).expect("axis");
            let p = Partition::new(vec![axis.clone(), axis.clone()]).expect("partition");
            let b = axis.boundaries();
            // An end snapped to its nearest boundary, moved by a few ulps.
            let end = |k: usize| {
                let (on, ulps) = snap[k];
                if !on {
                    return corners[k];
                }
                let near = b.iter().copied().min_by(|x, y| (x - corners[k]).abs().total_cmp(&(y - corners[k]).abs()));
                crate::space::quantize::properties::nudged(near.unwrap_or(corners[k]), ulps)
            };
            let (lo, hi) = ([end(0).min(end(1)), end(2).min(end(3))], [end(0).max(end(1)), end(2).max(end(3))]);
            let overflow = if clip { Overflow::Clip } else { Overflow::Inadmissible };
            let params = AbstractionParams { overflow, ..params(GrowthBound::Metzler) };
            let inputs = paper_inputs();
            let over = Overapproximation::new(&p, &Arm::PAPER, &inputs, &params).expect("valid");
            let general = match over.successors(&BoxN::new(lo.to_vec(), hi.to_vec())) {
                Successors::Cells(range) => Some(range.per_axis),
                Successors::Inadmissible => None,
            };
            let grid = over.grid_lookup::<2>().successor_grid_box(&lo, &hi).map(|r| r.to_vec());
            proptest::prop_assert_eq!(grid, general, "[{:?}, {:?}]", lo, hi);
        }
    }
}
