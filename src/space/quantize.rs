//! One-axis quantizers: uniform (Pola et al., SCOTS), logarithmic (Definition 5, eq. (2), and its
//! re-parametrisation eq. (20)) and zoom (eq. (7)). Each turns a range `[lo, hi]` of one state or
//! input coordinate into an [`Axis`]: contiguous closed cells with their quantized measurement `q`.
//!
//! Runtime quantization uses the half-open intervals of eq. (2) (log: boundaries belong to the
//! cell nearer to zero) and of eq. (6)–(7) (uniform and zoom: a boundary belongs to the upper
//! cell), so that ties are deterministic; intersection tests use the closed cells (THEORY.md 7.1).
//! Knows nothing about the product partition, systems or abstractions.

use crate::error::{Error, Result};

/// Which cells of a quantizer make up an axis over the range `[lo, hi]` (THEORY.md 7.2).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CellSet {
    /// The cells whose level `q` lies in `[lo, hi]`, unclipped (eq. (8): `[X]_eta` requires
    /// `q ∈ X`). The paper's 25 states; the domain may be smaller than X.
    LevelsInX,
    /// The cells that meet the interior of `[lo, hi]`, clipped to it, so that the axis covers the
    /// whole range (eq. (9) with the boundary pieces). 49 states for the paper's X.
    CoverX,
    /// SCOTS v0.2's uniform grid, unclipped, with the cell range computed exactly as its
    /// `UniformGrid` does (`llround(|b|/eta ± (1/2 - eta/1e10))` per end), floating-point
    /// rounding included, so that counts match SCOTS's. It means "the cells meeting the interior
    /// of `[lo, hi]`" except where the rounding drops an end cell whose centre is the bound (the
    /// DC-DC benchmark's 800 × 799 cells, not 801 × 801). Uniform quantizers only.
    Scots,
}

/// Which neighbour owns a boundary point at runtime.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Tie {
    /// The cell nearer to zero (eq. (2): `(b_{k-1}, b_k]` on the positive side).
    TowardZero,
    /// The upper cell (`[(k - 1/2) eta, (k + 1/2) eta)`, eq. (6)).
    Upper,
}

/// Rounds `x` to the nearest multiple of 1e-12 when that moves it by at most a few ulps, so that
/// `-12 * 0.2` is stored and printed as `-2.4`, not `-2.4000000000000004`. Levels and boundaries
/// are the quantizer's definition, so this changes no soundness argument; adjacent cells share the
/// same boundary value because both are computed by the same expression.
fn tidy(x: f64) -> f64 {
    let t = (x * 1e12).round() / 1e12;
    if (t - x).abs() <= 8.0 * f64::EPSILON * x.abs().max(1e-300) { t } else { x }
}

/// Logarithmic quantizer of Definition 5 / eq. (2), parameters `eta ∈ (0, 1)` and the first level
/// `d > 0`, with ratio `rho = (1 - eta)/(1 + eta)` and levels `z_i = rho^(1-i) d`. Eq. (20) gives
/// the same quantizer by its dead-zone half-width `a = d/(1 + eta)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Logarithmic {
    eta: f64,
    /// Dead-zone half-width `a = z_min = d/(1 + eta)`, stored as given so that `Q(a) = 0` exactly.
    a: f64,
    d: f64,
}

impl Logarithmic {
    fn validate(eta: f64, name: &str, value: f64) -> Result<()> {
        if !(eta > 0.0 && eta < 1.0) {
            return Err(Error::invalid("eta", format!("must lie in (0, 1), got {eta}")));
        }
        if !(value > 0.0 && value.is_finite()) {
            return Err(Error::invalid(name, format!("must be positive and finite, got {value}")));
        }
        Ok(())
    }

    /// The quantizer of eq. (2) with parameters `eta` and first level `d`.
    pub fn from_eta_d(eta: f64, d: f64) -> Result<Self> {
        Self::validate(eta, "d", d)?;
        Ok(Logarithmic { eta, a: d / (1.0 + eta), d })
    }

    /// The quantizer of eq. (20) with parameters `eta` and dead zone `[0, a]`, i.e. `d = (1 + eta) a`.
    pub fn from_eta_a(eta: f64, a: f64) -> Result<Self> {
        Self::validate(eta, "a", a)?;
        Ok(Logarithmic { eta, a, d: (1.0 + eta) * a })
    }

    /// `eta`.
    pub fn eta(&self) -> f64 {
        self.eta
    }

    /// The first level `d`.
    pub fn d(&self) -> f64 {
        self.d
    }

    /// The dead-zone half-width `a = z_min`.
    pub fn dead_zone(&self) -> f64 {
        self.a
    }

    /// `theta1 = eta/(1 - eta)`, the relative error bound with respect to the level (eq. (10)).
    pub fn theta1(&self) -> f64 {
        self.eta / (1.0 - self.eta)
    }

    /// Level `z_k = d ((1 + eta)/(1 - eta))^(k-1)`, `k >= 1`.
    pub fn level(&self, k: u32) -> f64 {
        let ratio = (1.0 + self.eta) / (1.0 - self.eta);
        tidy(self.d * ratio.powi(k as i32 - 1))
    }

    /// Upper boundary `b_k` of the region of level `k` (`b_0 = a`, `b_k = z_k/(1 - eta)`); the
    /// regions are contiguous because `z_{k+1}/(1 + eta) = z_k/(1 - eta)`.
    pub fn boundary(&self, k: u32) -> f64 {
        if k == 0 {
            self.a
        } else {
            tidy(self.d * ((1.0 + self.eta) / (1.0 - self.eta)).powi(k as i32 - 1) / (1.0 - self.eta))
        }
    }

    /// `Q1(z)` by eq. (2): `z_i` if `z_i/(1+eta) < z <= z_i/(1-eta)`, `0` on `[0, d/(1+eta)]`,
    /// odd symmetric. Computed from the formula (logarithms), independently of [`Axis`].
    pub fn quantize_eq2(&self, z: f64) -> f64 {
        if z < 0.0 {
            return -self.quantize_eq2(-z);
        }
        if z <= self.a {
            return 0.0;
        }
        // z_i/(1+eta) < z  <=>  i < 1 + ln(z (1+eta)/d)/ln(1/rho); start from the logarithm and
        // settle on the region whose (shared, contiguous) boundaries b_{i-1} < z <= b_i hold.
        let inv_rho = (1.0 + self.eta) / (1.0 - self.eta);
        let x = 1.0 + (z * (1.0 + self.eta) / self.d).ln() / inv_rho.ln();
        let mut i = (x.ceil() - 1.0).clamp(1.0, f64::from(u32::MAX)) as u32;
        while z > self.boundary(i) {
            i += 1;
        }
        while i > 1 && z <= self.boundary(i - 1) {
            i -= 1;
        }
        self.level(i)
    }

    /// `Q1(z)` by eq. (20): `(1+eta)^{k+1} a/(1-eta)^k` if
    /// `(1+eta)^k a/(1-eta)^k < z <= (1+eta)^{k+1} a/(1-eta)^{k+1}`, `0` on `[0, a]`, odd symmetric.
    pub fn quantize_eq20(&self, z: f64) -> f64 {
        if z < 0.0 {
            return -self.quantize_eq20(-z);
        }
        if z <= self.a {
            return 0.0;
        }
        let ratio = (1.0 + self.eta) / (1.0 - self.eta);
        let mut k = 0i32;
        while z > self.a * ratio.powi(k + 1) {
            k += 1;
        }
        (1.0 + self.eta).powi(k + 1) * self.a / (1.0 - self.eta).powi(k)
    }
}

/// The quantizer of one axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Quantizer {
    /// Uniform: levels `k eta`, regions `[(k - 1/2) eta, (k + 1/2) eta)` (SCOTS, Pola et al.).
    Uniform {
        /// Step `eta > 0`.
        eta: f64,
    },
    /// Logarithmic (Definition 5).
    Logarithmic(Logarithmic),
    /// Zoom quantizer of eq. (7) with fixed `Lambda delta`: levels `k Lambda delta`,
    /// `k ∈ {-M, ..., M}`. The saturation regions `|z| > (M + 1/2) Lambda delta`, where the error
    /// bound fails, are outside the axis (overflow).
    Zoom {
        /// `Lambda delta > 0`.
        lambda_delta: f64,
        /// `M`, the largest level index.
        m_max: u32,
    },
}

/// Largest number of cells per axis (cell ids are `u32`).
/// The largest number of cells on one axis. Far below the `u32` id limit, so that an axis is
/// refused before it is allocated; the product of the axes is limited separately.
pub const MAX_AXIS_CELLS: u128 = 1 << 24;

fn too_many(count: f64) -> Error {
    Error::TooLarge {
        what: "cells on one axis".into(),
        count: if count.is_finite() && count >= 0.0 { count as u128 } else { u128::MAX },
        limit: MAX_AXIS_CELLS,
    }
}

impl Quantizer {
    /// A uniform quantizer with step `eta`.
    pub fn uniform(eta: f64) -> Result<Self> {
        if !(eta > 0.0 && eta.is_finite()) {
            return Err(Error::invalid("eta", format!("must be positive and finite, got {eta}")));
        }
        Ok(Quantizer::Uniform { eta })
    }

    /// A zoom quantizer `Q2(., delta)` of eq. (7) with `Lambda delta` and `M`.
    pub fn zoom(lambda_delta: f64, m_max: u32) -> Result<Self> {
        if !(lambda_delta > 0.0 && lambda_delta.is_finite()) {
            return Err(Error::invalid(
                "lambda_delta",
                format!("must be positive and finite, got {lambda_delta}"),
            ));
        }
        Ok(Quantizer::Zoom { lambda_delta, m_max })
    }

    /// Runtime quantization of one coordinate by the quantizer's own formula (eq. (2), (6), (7)),
    /// with no range: a log or uniform quantizer has infinitely many levels, a zoom quantizer
    /// saturates at `±M Lambda delta`.
    pub fn quantize(&self, z: f64) -> f64 {
        match *self {
            Quantizer::Uniform { eta } => eta * (z / eta + 0.5).floor(),
            Quantizer::Logarithmic(log) => log.quantize_eq2(z),
            Quantizer::Zoom { lambda_delta, m_max } => {
                let m = m_max as f64;
                lambda_delta * (z / lambda_delta + 0.5).floor().clamp(-m, m)
            }
        }
    }

    /// The runtime tie rule.
    pub fn tie(&self) -> Tie {
        match self {
            Quantizer::Logarithmic(_) => Tie::TowardZero,
            Quantizer::Uniform { .. } | Quantizer::Zoom { .. } => Tie::Upper,
        }
    }

    /// The quantizer's cells (level, closed lower bound, closed upper bound), ascending, among
    /// which `cell_set` selects those of `[lo, hi]`.
    fn candidate_cells(&self, lo: f64, hi: f64) -> Result<Vec<(f64, f64, f64)>> {
        // Slack for "touches only an end point" and "level on the boundary" (SCOTS uses 1e-10 eta).
        match *self {
            Quantizer::Uniform { eta } => {
                let tol = 1e-10;
                let k_min = (lo / eta - 0.5 + tol).floor() + 1.0;
                let k_max = (hi / eta + 0.5 - tol).ceil() - 1.0;
                let count = k_max - k_min + 1.0;
                if !(count.is_finite()) || count > MAX_AXIS_CELLS as f64 {
                    return Err(too_many(count));
                }
                let (k_min, k_max) = (k_min as i64, k_max as i64);
                Ok((k_min..=k_max)
                    .map(|k| {
                        let k = k as f64;
                        (tidy(k * eta), tidy((k - 0.5) * eta), tidy((k + 0.5) * eta))
                    })
                    .collect())
            }
            Quantizer::Zoom { lambda_delta, m_max } => {
                let count = 2.0 * f64::from(m_max) + 1.0;
                if count > MAX_AXIS_CELLS as f64 {
                    return Err(too_many(count));
                }
                let m = i64::from(m_max);
                Ok((-m..=m)
                    .map(|k| {
                        let k = k as f64;
                        (
                            tidy(k * lambda_delta),
                            tidy((k - 0.5) * lambda_delta),
                            tidy((k + 0.5) * lambda_delta),
                        )
                    })
                    .collect())
            }
            Quantizer::Logarithmic(log) => {
                let reach = lo.abs().max(hi.abs());
                // Levels per side: about ln(reach/a)/ln((1+eta)/(1-eta)); refuse before looping.
                let per_side =
                    (reach / log.dead_zone()).ln().max(0.0) / ((1.0 + log.eta()) / (1.0 - log.eta())).ln();
                let count = 2.0 * (per_side + 2.0) + 1.0;
                if !count.is_finite() || count > MAX_AXIS_CELLS as f64 {
                    return Err(too_many(count));
                }
                let mut positive = Vec::new();
                let mut k = 1u32;
                // Levels grow geometrically, so this loop is short (about ln(reach/a)/ln(1/rho)).
                while log.boundary(k - 1) < reach {
                    positive.push((log.level(k), log.boundary(k - 1), log.boundary(k)));
                    k += 1;
                }
                let mut cells: Vec<(f64, f64, f64)> =
                    positive.iter().rev().map(|&(q, l, h)| (-q, -h, -l)).collect();
                cells.push((0.0, -log.dead_zone(), log.dead_zone()));
                cells.extend(positive);
                Ok(cells)
            }
        }
    }

    /// The axis of this quantizer over `[lo, hi]` with the given cell set.
    pub fn axis(&self, lo: f64, hi: f64, cell_set: CellSet) -> Result<Axis> {
        if !(lo.is_finite() && hi.is_finite() && lo < hi) {
            return Err(Error::invalid(
                "range",
                format!("must be a non-empty interval lo < hi, got [{lo}, {hi}]"),
            ));
        }
        if cell_set == CellSet::Scots {
            return self.scots_axis(lo, hi);
        }
        let scale = lo.abs().max(hi.abs()).max(1.0);
        let tol = 1e-12 * scale;
        let candidates = self.candidate_cells(lo, hi)?;
        let selected: Vec<(f64, f64, f64)> = match cell_set {
            CellSet::LevelsInX => {
                candidates.into_iter().filter(|(q, _, _)| *q >= lo - tol && *q <= hi + tol).collect()
            }
            CellSet::CoverX => candidates
                .into_iter()
                .filter(|(_, l, h)| *l < hi - tol && *h > lo + tol)
                .map(|(q, l, h)| (q, l.max(lo), h.min(hi)))
                .collect(),
            CellSet::Scots => unreachable!("handled above"),
        };
        if selected.is_empty() {
            return Err(Error::invalid(
                "range",
                format!(
                    "no cell of the quantizer {} [{lo}, {hi}]; widen the interval, refine the quantizer or use cell_set = \"cover-x\"",
                    match cell_set {
                        CellSet::LevelsInX => "has its level in",
                        _ => "meets",
                    }
                ),
            ));
        }
        let mut boundaries = Vec::with_capacity(selected.len() + 1);
        boundaries.push(selected[0].1);
        boundaries.extend(selected.iter().map(|c| c.2));
        if cell_set == CellSet::CoverX {
            // A cell that reaches into [lo, hi] by less than the tolerance was left out; the end
            // cells absorb it, so that the axis covers [lo, hi] exactly (a zoom refinement relies
            // on this to tile its parent).
            boundaries[0] = lo;
            let last = boundaries.len() - 1;
            boundaries[last] = hi;
        }
        Ok(Axis::new(boundaries, selected.iter().map(|c| c.0).collect(), self.tie()))
    }
}

impl Quantizer {
    /// The axis of [`CellSet::Scots`]: SCOTS v0.2's `UniformGrid` range rule (BENCHMARKS.md).
    fn scots_axis(&self, lo: f64, hi: f64) -> Result<Axis> {
        let Quantizer::Uniform { eta } = *self else {
            return Err(Error::invalid(
                "cell_set",
                "\"scots\" is SCOTS's uniform grid: it needs a uniform quantizer",
            ));
        };
        // SCOTS's "rounding heuristic": the number of grid points from 0 to each bound.
        let delta = eta / 1e10;
        let sign = |b: f64| {
            if b > 0.0 {
                1.0
            } else if b < 0.0 {
                -1.0
            } else {
                0.0
            }
        };
        let (sign_l, sign_u) = (sign(lo), sign(hi));
        // llround: to the nearest integer, halves away from zero (f64::round).
        let no_l = (lo.abs() / eta + sign_l * (0.5 - delta)).round();
        let no_u = (hi.abs() / eta - sign_u * (0.5 - delta)).round();
        let (k_first, k_last) = (sign_l * no_l, sign_u * no_u);
        let count = k_last - k_first + 1.0;
        if !count.is_finite() || count > MAX_AXIS_CELLS as f64 {
            return Err(too_many(count));
        }
        if count < 1.0 {
            return Err(Error::invalid(
                "range",
                format!("SCOTS's grid rule leaves no cell of step {eta} in [{lo}, {hi}]"),
            ));
        }
        let (k_first, k_last) = (k_first as i64, k_last as i64);
        let levels: Vec<f64> = (k_first..=k_last).map(|k| tidy(k as f64 * eta)).collect();
        let mut boundaries = Vec::with_capacity(levels.len() + 1);
        boundaries.push(tidy((k_first as f64 - 0.5) * eta));
        boundaries.extend((k_first..=k_last).map(|k| tidy((k as f64 + 0.5) * eta)));
        Ok(Axis::new(boundaries, levels, Tie::Upper))
    }
}

/// `slice.partition_point(pred)` for a sorted `slice` and a predicate that holds on a prefix,
/// tried first at `guess` and its two neighbours (the answer is the one index `p` with `pred` on
/// `slice[p - 1]` and not on `slice[p]`), then by bisection: the same result, in constant time
/// when the guess is good (uniform axes, the build's hot path).
fn partition_point_from(slice: &[f64], guess: usize, pred: impl Fn(&f64) -> bool) -> usize {
    let len = slice.len();
    let is_answer = |p: usize| p <= len && (p == 0 || pred(&slice[p - 1])) && (p == len || !pred(&slice[p]));
    let g = guess.min(len);
    [g, g.saturating_sub(1), g + 1]
        .into_iter()
        .find(|p| is_answer(*p))
        .unwrap_or_else(|| slice.partition_point(pred))
}

/// The cells of one axis: closed intervals `[b_j, b_{j+1}]`, contiguous, with their quantized
/// measurement `q_j` (for log cells `q_j` is not the centre, which is `q/(1 - eta^2)`).
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    boundaries: Vec<f64>,
    levels: Vec<f64>,
    tie: Tie,
    /// Cells per unit length were the cells equally wide, `n / (b_n - b_0)`: the slope of
    /// [`Axis::guess`], kept so that a guess costs a multiplication rather than a division.
    cells_per_unit: f64,
    /// How far, in cells, a boundary's position lies from its index at most:
    /// `max_j |position(b_j) - j|` ([`AxisLookup::position`]). 0 or a few ulps on a uniform
    /// axis; 0.5 or more on a logarithmic one, where [`AxisLookup::settled_cell`] never settles.
    /// Kept for tests: the look-up reads `settle`, made from it.
    position_slack: f64,
    /// The constants of [`AxisLookup::settled_cell`], from the slack.
    settle: SettleTest,
}

/// Fractional bits of the fixed-point positions of [`AxisLookup::settled_cell`]: a position is
/// read to 2^-20 of a cell.
const SETTLE_BITS: u32 = 20;

/// `1.5 * 2^52`: this plus a float `x` of `[-2^51, 2^51)` is this plus `x` rounded to the nearest
/// integer `r` (the floats of `[2^52, 2^53)` are its integers), whose bits are this number's plus
/// `r`.
const ROUND_TO_INTEGER: f64 = 6_755_399_441_055_744.0;

/// The constants of [`AxisLookup::settled_cell`] on one axis.
#[derive(Debug, Clone, Copy, PartialEq)]
struct SettleTest {
    /// Cells per unit length times `2^SETTLE_BITS` (exact: a power of two).
    fixed_per_unit: f64,
    /// `n * 2^SETTLE_BITS`: a rounded fixed-point position below it is in cell `< n`; 0 where
    /// the test cannot pass.
    fixed_end: u64,
    /// `A = floor(s * 2^SETTLE_BITS) + 2` for the slack `s`: the fraction must be at least this
    /// and at most `2^SETTLE_BITS - 1 - A`.
    margin: u64,
    /// `2^SETTLE_BITS - 1 - 2A`: the width of that range, for one unsigned comparison.
    window: u64,
    /// The test may pass: `2A + 1 < 2^SETTLE_BITS` and `n <= 2^31` (so that `n * 2^SETTLE_BITS
    /// <= 2^51`).
    settles: bool,
}

impl SettleTest {
    fn new(cells_per_unit: f64, n_cells: usize, position_slack: f64) -> SettleTest {
        let one = 1u64 << SETTLE_BITS;
        let scaled_slack = position_slack * one as f64;
        let settles = scaled_slack.is_finite() && scaled_slack < (one / 2 - 3) as f64 && n_cells <= 1 << 31;
        let margin = if settles { scaled_slack.floor() as u64 + 2 } else { one };
        SettleTest {
            fixed_per_unit: cells_per_unit * one as f64,
            fixed_end: if settles { (n_cells as u64) << SETTLE_BITS } else { 0 },
            margin,
            window: (one - 1).saturating_sub(2 * margin),
            settles,
        }
    }
}

impl Axis {
    fn new(boundaries: Vec<f64>, levels: Vec<f64>, tie: Tie) -> Axis {
        let width = boundaries[boundaries.len() - 1] - boundaries[0];
        let cells_per_unit = levels.len() as f64 / width;
        // Never settles until the slack is known.
        let settle = SettleTest::new(cells_per_unit, levels.len(), f64::INFINITY);
        let mut axis = Axis { boundaries, levels, tie, cells_per_unit, position_slack: 0.0, settle };
        // Below 0.5 every difference is exact (Sterbenz: position(b_j) lies in [j/2, 2j]); at
        // 0.5 or above the rounding keeps it at least 0.5.
        let lookup = axis.lookup();
        axis.position_slack = (axis.boundaries.iter().enumerate())
            .map(|(j, b)| (lookup.position(*b) - j as f64).abs())
            .fold(0.0, f64::max);
        axis.settle = SettleTest::new(cells_per_unit, axis.levels.len(), axis.position_slack);
        axis
    }

    /// Number of cells.
    pub fn n_cells(&self) -> usize {
        self.levels.len()
    }

    /// The cell boundaries `b_0 < b_1 < ... < b_n`.
    pub fn boundaries(&self) -> &[f64] {
        &self.boundaries
    }

    /// The levels `q_j`, ascending.
    pub fn levels(&self) -> &[f64] {
        &self.levels
    }

    /// Closed bounds of cell `j`.
    pub fn cell_bounds(&self, j: usize) -> (f64, f64) {
        (self.boundaries[j], self.boundaries[j + 1])
    }

    /// The union of the cells, `[b_0, b_n]`.
    pub fn range(&self) -> (f64, f64) {
        (self.boundaries[0], self.boundaries[self.boundaries.len() - 1])
    }

    /// The runtime cell of `z` (half-open rule of the quantizer, closed at the two ends of the
    /// axis), or `None` outside `[b_0, b_n]` or for NaN.
    pub fn index_of(&self, z: f64) -> Option<usize> {
        let (lo, hi) = self.range();
        if !(z >= lo && z <= hi) {
            return None;
        }
        let interior = &self.boundaries[1..self.boundaries.len() - 1];
        let guess = self.guess(z);
        let index = match self.tie {
            Tie::Upper => partition_point_from(interior, guess, |b| *b <= z),
            Tie::TowardZero if z >= 0.0 => partition_point_from(interior, guess, |b| *b < z),
            Tie::TowardZero => partition_point_from(interior, guess, |b| *b <= z),
        };
        Some(index)
    }

    /// The index of the cell holding `z` if the cells were equally wide ([`AxisLookup::guess`]).
    fn guess(&self, z: f64) -> usize {
        self.lookup().guess(z)
    }

    /// The cells whose closed interval meets the closed interval `[lo, hi]`, as an inclusive index
    /// range, or `None` if there is none ([`AxisLookup::cells_meeting`]).
    #[inline(always)]
    pub fn cells_meeting(&self, lo: f64, hi: f64) -> Option<(usize, usize)> {
        self.lookup().cells_meeting(lo, hi)
    }

    /// The axis as a look-up reads it, its numbers by value: the build's hot loop keeps them in
    /// registers rather than reloading them through the axis after every store.
    #[inline(always)]
    pub fn lookup(&self) -> AxisLookup<'_> {
        AxisLookup {
            boundaries: &self.boundaries,
            origin: self.boundaries[0],
            end: self.boundaries[self.boundaries.len() - 1],
            cells_per_unit: self.cells_per_unit,
            n_cells: self.levels.len() as i64,
            settle: self.settle,
        }
    }
}

/// The boundaries `[b_j, b_{j+1}]` of cell `j`.
#[inline(always)]
fn cell_bounds(boundaries: &[f64], j: usize) -> [f64; 2] {
    let pair: &[f64; 2] = boundaries[j..j + 2].try_into().expect("two boundaries");
    *pair
}

/// An [`Axis`] for its look-ups ([`Axis::lookup`]).
#[derive(Debug, Clone, Copy)]
pub struct AxisLookup<'a> {
    boundaries: &'a [f64],
    /// `b_0`.
    origin: f64,
    /// `b_n`.
    end: f64,
    cells_per_unit: f64,
    n_cells: i64,
    settle: SettleTest,
}

impl AxisLookup<'_> {
    /// The index of the cell holding `z` if the cells were equally wide: exact on uniform axes up
    /// to rounding, a first guess on others. At most the number of cells, so that a query far
    /// outside the axis (an obstacle to 1e308, say) cannot overflow the index arithmetic.
    /// The offset is truncated to a signed integer (NaN: 0) and clamped there: a float clamp and
    /// an unsigned conversion were a third of the build's box look-up.
    #[inline(always)]
    fn guess(&self, z: f64) -> usize {
        let offset = self.position(z) as i64;
        offset.clamp(0, self.n_cells) as usize
    }

    /// `(z - b_0) * n / (b_n - b_0)`, rounded as written: the position of `z` in cells were they
    /// equally wide. Non-decreasing in `z` (each rounding is).
    #[inline(always)]
    fn position(&self, z: f64) -> f64 {
        (z - self.origin) * self.cells_per_unit
    }

    /// The cell `j` whose open interval `(b_j, b_{j+1})` holds `z`, found without reading a
    /// boundary, and whether it is settled: `z`'s position `t` (`(z - b_0) * n / (b_n - b_0)`) lies
    /// in `(j + s, j + 1 - s)` for the slack `s`, with `0 <= j < n`. Then `position(b_j) <= j + s
    /// < t < j + 1 - s <= position(b_{j+1})`, and as the position does not decrease, `b_j < z <
    /// b_{j+1}`. The test reads `t` in fixed point, without a conversion or a branch (the build
    /// tests every end of a box at once):
    /// - `F = (z - b_0) * (n / (b_n - b_0) * 2^k)` is `t * 2^k` exactly (`k = 20` fractional
    ///   bits: scaling by a power of two commutes with rounding);
    /// - `r`, the bits of `F + 1.5 * 2^52` less those of `1.5 * 2^52` (wrapping, unsigned), is
    ///   `F` rounded to an integer (`|r - F| <= 1/2`) for `0 <= F < 2^51`; for every other `F`,
    ///   NaN and the infinities included, it is at least `2^51 >= n * 2^k`;
    /// - `r < n * 2^k` gives `j = r >> k < n`, and the fraction `q = r mod 2^k` within
    ///   `A <= q <= 2^k - 1 - A`, for `A = floor(s * 2^k) + 2`, gives `(j + s) 2^k < F <
    ///   (j + 1 - s) 2^k` (as `A - 1/2 > s 2^k`), which is the settled condition.
    ///
    /// Ends within `A / 2^k` of a cell's position (some 2^-19 of a cell on a uniform axis) are
    /// not settled; where the slack is near half a cell or more, none is.
    #[inline(always)]
    pub fn settled_cell(&self, z: f64) -> (usize, bool) {
        let SettleTest { fixed_per_unit, fixed_end, margin, window, settles: _ } = self.settle;
        let rounded = (z - self.origin) * fixed_per_unit + ROUND_TO_INTEGER;
        let r = rounded.to_bits().wrapping_sub(ROUND_TO_INTEGER.to_bits());
        let fraction = r & ((1 << SETTLE_BITS) - 1);
        let settled = (r < fixed_end) & (fraction.wrapping_sub(margin) <= window);
        ((r >> SETTLE_BITS) as usize, settled)
    }

    /// Whether `[lo, hi]` lies within the axis's range `[b_0, b_n]` (false for NaN).
    #[inline(always)]
    pub fn covers(&self, lo: f64, hi: f64) -> bool {
        (self.origin <= lo) & (hi <= self.end)
    }

    /// Whether positions may settle cells on this axis ([`AxisLookup::settled_cell`]): the slack
    /// is below half a cell (less `3 / 2^20`), as on uniform axes, and the axis has at most
    /// `2^31` cells.
    pub fn settles_cells(&self) -> bool {
        self.settle.settles
    }

    /// The cells whose closed interval meets the closed interval `[lo, hi]`, as an inclusive index
    /// range, or `None` if there is none. The first cell is the lowest `j` with `b_{j+1} >= lo`,
    /// the last the highest with `b_j <= hi`. The build's hot path, once per axis of a box:
    /// - on a uniform axis both ends mostly lie inside a cell, which their positions settle
    ///   ([`AxisLookup::settled_cell`]);
    /// - otherwise the guess of equally wide cells is each of them unless an end lies on a
    ///   boundary (or the axis is not uniform), so the two guesses are checked against their
    ///   boundaries (without a branch between them) and only a failed check searches.
    #[inline(always)]
    pub fn cells_meeting(&self, lo: f64, hi: f64) -> Option<(usize, usize)> {
        if self.settles_cells()
            && let ((first, true), (last, true)) = (self.settled_cell(lo), self.settled_cell(hi))
            && lo <= hi
        {
            return Some((first, last));
        }
        self.cells_meeting_by_boundaries(lo, hi)
    }

    /// [`AxisLookup::cells_meeting`] from the boundaries alone, for ends that positions do not
    /// settle.
    #[inline(always)]
    pub fn cells_meeting_by_boundaries(&self, lo: f64, hi: f64) -> Option<(usize, usize)> {
        let b = self.boundaries;
        let n = self.n_cells as usize;
        if !(lo <= self.end && hi >= self.origin && lo <= hi) {
            return None;
        }
        let (first, last) = (self.guess(lo).min(n - 1), self.guess(hi).min(n - 1));
        // Each cell's two boundaries by one bounds check.
        let ([f0, f1], [l0, l1]) = (cell_bounds(b, first), cell_bounds(b, last));
        let first_holds = (f1 >= lo) & ((first == 0) | (f0 < lo));
        let last_holds = (l0 <= hi) & ((last + 1 == n) | (l1 > hi));
        if first_holds & last_holds {
            return Some((first, last));
        }
        Some(self.cells_meeting_searched(lo, hi))
    }

    /// [`AxisLookup::cells_meeting`] of an interval that meets the axis, by searching from the
    /// guesses.
    #[cold]
    #[inline(never)]
    fn cells_meeting_searched(&self, lo: f64, hi: f64) -> (usize, usize) {
        let upper = &self.boundaries[1..];
        let first = partition_point_from(upper, self.guess(lo), |x| *x < lo);
        let lower = &self.boundaries[..self.boundaries.len() - 1];
        let last = partition_point_from(lower, self.guess(hi) + 1, |x| *x <= hi) - 1;
        (first, last)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper_log() -> Logarithmic {
        Logarithmic::from_eta_a(0.2, 0.4).expect("valid")
    }

    #[test]
    fn hand_checked_values_of_the_paper_quantizer() {
        // THEORY.md 7.1: eta = 0.2, a = 0.4, d = 0.48.
        let q = paper_log();
        assert!((q.d() - 0.48).abs() < 1e-15);
        assert_eq!(q.quantize_eq2(0.4), 0.0);
        assert!((q.quantize_eq2(0.4 + 1e-12) - 0.48).abs() < 1e-12);
        assert!((q.quantize_eq2(0.6) - 0.48).abs() < 1e-12);
        assert!((q.quantize_eq2(0.6 + 1e-12) - 0.72).abs() < 1e-12);
        assert!((q.quantize_eq2(0.9) - 0.72).abs() < 1e-12);
        assert!((q.quantize_eq2(-0.5) + 0.48).abs() < 1e-12);
        assert!((q.theta1() - 0.25).abs() < 1e-15);
        for (k, level) in [(1, 0.48), (2, 0.72), (3, 1.08), (4, 1.62), (5, 2.43)] {
            assert!((q.level(k) - level).abs() < 1e-12, "level {k}");
        }
        for (k, b) in [(0, 0.4), (1, 0.6), (2, 0.9), (3, 1.35), (4, 2.025), (5, 3.0375)] {
            assert!((q.boundary(k) - b).abs() < 1e-12, "boundary {k}");
        }
    }

    #[test]
    fn eq2_and_eq20_agree_on_a_hundred_thousand_points() {
        let q = paper_log();
        let axis = Quantizer::Logarithmic(q).axis(-40.0, 40.0, CellSet::LevelsInX).expect("axis");
        let mut rng = crate::math::SplitMix64::new(2020);
        for _ in 0..100_000 {
            let z = rng.uniform(-30.0, 30.0);
            let (q2, q20) = (q.quantize_eq2(z), q.quantize_eq20(z));
            assert!((q2 - q20).abs() <= 1e-9 * q2.abs().max(1.0), "z = {z}: {q2} vs {q20}");
            let j = axis.index_of(z).expect("inside");
            assert!((axis.levels()[j] - q2).abs() <= 1e-9 * q2.abs().max(1.0), "z = {z}");
        }
    }

    #[test]
    fn eta_d_and_eta_a_forms_agree() {
        let by_d = Logarithmic::from_eta_d(0.2, 0.48).expect("valid");
        let by_a = paper_log();
        assert!((by_d.dead_zone() - by_a.dead_zone()).abs() < 1e-15);
        assert!(Logarithmic::from_eta_d(1.0, 0.48).is_err());
        assert!(Logarithmic::from_eta_d(0.0, 0.48).is_err());
        assert!(Logarithmic::from_eta_a(0.2, -1.0).is_err());
    }

    #[test]
    fn paper_axis_levels_in_x_has_five_cells() {
        let axis = Quantizer::Logarithmic(paper_log()).axis(-1.0, 1.0, CellSet::LevelsInX).expect("axis");
        let levels = [-0.72, -0.48, 0.0, 0.48, 0.72];
        assert_eq!(axis.n_cells(), 5);
        for (l, e) in axis.levels().iter().zip(levels) {
            assert!((l - e).abs() < 1e-12);
        }
        let bounds = [-0.9, -0.6, -0.4, 0.4, 0.6, 0.9];
        for (b, e) in axis.boundaries().iter().zip(bounds) {
            assert!((b - e).abs() < 1e-12);
        }
    }

    #[test]
    fn paper_axis_cover_x_has_seven_clipped_cells() {
        let axis = Quantizer::Logarithmic(paper_log()).axis(-1.0, 1.0, CellSet::CoverX).expect("axis");
        assert_eq!(axis.n_cells(), 7);
        assert_eq!(axis.range(), (-1.0, 1.0));
        assert!((axis.levels()[6] - 1.08).abs() < 1e-12);
    }

    #[test]
    fn runtime_ties_follow_eq2() {
        let axis = Quantizer::Logarithmic(paper_log()).axis(-1.0, 1.0, CellSet::LevelsInX).expect("axis");
        let b = axis.boundaries().to_vec();
        assert_eq!(axis.index_of(b[3]), Some(2)); // 0.4 -> dead zone
        assert_eq!(axis.index_of(b[2]), Some(2)); // -0.4 -> dead zone
        assert_eq!(axis.index_of(b[4]), Some(3)); // 0.6 -> 0.48
        assert_eq!(axis.index_of(b[1]), Some(1)); // -0.6 -> -0.48
        assert_eq!(axis.index_of(b[5]), Some(4)); // 0.9, the closed outer end
        assert_eq!(axis.index_of(b[0]), Some(0));
        assert_eq!(axis.index_of(0.95), None);
        assert_eq!(axis.index_of(f64::NAN), None);
    }

    #[test]
    fn uniform_axis_follows_scots_counts() {
        // BENCHMARKS.md: lb = 0, ub = 10, eta = 0.2 gives 51 centres; [-3.5, 3.5] gives 35.
        let q = Quantizer::uniform(0.2).expect("valid");
        let a = q.axis(0.0, 10.0, CellSet::CoverX).expect("axis");
        assert_eq!(a.n_cells(), 51);
        let b = q.axis(-3.5, 3.5, CellSet::CoverX).expect("axis");
        assert_eq!(b.n_cells(), 35);
        assert!((b.levels()[0] + 3.4).abs() < 1e-12);
        let u = Quantizer::uniform(0.3).expect("valid").axis(-1.0, 1.0, CellSet::LevelsInX);
        assert_eq!(u.expect("axis").n_cells(), 7);
        // The paper's input set [U]_0.2 = 0.2Z ∩ [-2.5, 2.5]: 25 inputs.
        let inputs = q.axis(-2.5, 2.5, CellSet::LevelsInX).expect("axis");
        assert_eq!(inputs.n_cells(), 25);
        assert!((inputs.levels()[0] + 2.4).abs() < 1e-12);
    }

    #[test]
    fn scots_grid_rule_reproduces_the_benchmark_counts() {
        // BENCHMARKS.md: vehicle 51 x 51 x 35, inputs 7 x 7; DC-DC 800 x 799 (floating-point
        // rounding drops the cell centred on each lower bound and on 5.85), inputs {1, 2}.
        let count = |lo: f64, hi: f64, eta: f64| {
            Quantizer::uniform(eta).expect("valid").axis(lo, hi, CellSet::Scots).expect("axis")
        };
        let x = count(0.0, 10.0, 0.2);
        assert_eq!((x.n_cells(), x.levels()[0], x.range()), (51, 0.0, (-0.1, 10.1)));
        assert_eq!(count(-3.5, 3.5, 0.2).n_cells(), 35);
        assert_eq!(count(-1.0, 1.0, 0.3).n_cells(), 7);
        let i_l = count(1.15, 1.55, 2.0 / 4000.0);
        assert_eq!((i_l.n_cells(), i_l.levels()[0], i_l.levels()[799]), (800, 1.1505, 1.55));
        let v_c = count(5.45, 5.85, 2.0 / 4000.0);
        assert_eq!((v_c.n_cells(), v_c.levels()[0], v_c.levels()[798]), (799, 5.4505, 5.8495));
        assert_eq!(count(1.0, 2.0, 1.0).levels(), &[1.0, 2.0]);
        let log = Quantizer::Logarithmic(paper_log());
        assert!(log.axis(-1.0, 1.0, CellSet::Scots).is_err());
    }

    #[test]
    fn uniform_ties_go_up() {
        let a = Quantizer::uniform(1.0).expect("valid").axis(-2.0, 2.0, CellSet::LevelsInX);
        let a = a.expect("axis");
        assert_eq!(a.n_cells(), 5);
        assert_eq!(a.index_of(0.5), Some(3));
        assert_eq!(a.index_of(-0.5), Some(2));
        assert_eq!(a.index_of(2.5), Some(4)); // closed outer end
    }

    #[test]
    fn zoom_axis_of_the_dead_zone_gives_three_levels() {
        // THEORY.md 7.9: Lambda delta = 0.3 inside [-0.4, 0.4] gives levels {-0.3, 0, 0.3}.
        let z = Quantizer::zoom(0.3, 1).expect("valid");
        let a = z.axis(-0.4, 0.4, CellSet::CoverX).expect("axis");
        assert_eq!(a.n_cells(), 3);
        assert_eq!(a.range(), (-0.4, 0.4));
        assert_eq!(z.quantize(5.0), 0.3);
        assert_eq!(z.quantize(0.15), 0.3);
        assert_eq!(z.quantize(0.1499), 0.0);
    }

    #[test]
    fn cells_meeting_is_closed() {
        let axis = Quantizer::Logarithmic(paper_log()).axis(-1.0, 1.0, CellSet::LevelsInX).expect("axis");
        let b = axis.boundaries().to_vec();
        assert_eq!(axis.cells_meeting(b[3], b[3]), Some((2, 3)));
        assert_eq!(axis.cells_meeting(-0.1, 0.1), Some((2, 2)));
        assert_eq!(axis.cells_meeting(-5.0, 5.0), Some((0, 4)));
        assert_eq!(axis.cells_meeting(0.91, 5.0), None);
    }

    #[test]
    fn positions_settle_uniform_cells_and_never_logarithmic_ones() {
        // SCOTS's DC-DC axis (800 cells) and the vehicle's (eta 0.2 on [0, 10]).
        for (eta, lo, hi) in [(0.0005, 1.15, 1.55), (0.2, 0.0, 10.0)] {
            let axis = Quantizer::uniform(eta).expect("valid").axis(lo, hi, CellSet::Scots).expect("axis");
            assert!(axis.position_slack < 1e-9, "slack {}", axis.position_slack);
            let b = axis.boundaries();
            let middle = 0.5 * (b[7] + b[8]);
            assert_eq!(axis.lookup().settled_cell(middle), (7, true));
            // On a boundary the boundaries decide: the closed cells on both sides meet it.
            assert!(!axis.lookup().settled_cell(b[8]).1);
            assert_eq!(axis.cells_meeting(b[8], b[8]), Some((7, 8)));
            // Far off, infinite or NaN: never settled (the fixed-point position wraps or
            // saturates above the axis's end).
            let outside =
                [b[0] - 1e-9, b[b.len() - 1] + eta, -1e308, 1e308, f64::INFINITY, f64::NEG_INFINITY];
            for z in outside.into_iter().chain([f64::NAN, -f64::NAN]) {
                assert!(!axis.lookup().settled_cell(z).1, "{z}");
            }
            // Ends within 2^-19 of a cell of a boundary go to the boundaries; a little farther in,
            // positions settle them.
            let width = b[9] - b[8];
            assert!(!axis.lookup().settled_cell(b[8] + 1e-7 * width).1);
            assert_eq!(axis.lookup().settled_cell(b[8] + 1e-5 * width), (8, true));
            assert_eq!(axis.lookup().settled_cell(b[9] - 1e-5 * width), (8, true));
        }
        let log = Quantizer::Logarithmic(paper_log()).axis(-1.0, 1.0, CellSet::LevelsInX).expect("axis");
        assert!(log.position_slack >= 0.5, "slack {}", log.position_slack);
        let b = log.boundaries();
        assert!((0..b.len() - 1).all(|j| !log.lookup().settled_cell(0.5 * (b[j] + b[j + 1])).1));
    }

    #[test]
    fn queries_far_outside_the_axis_do_not_overflow() {
        // Found by tests/hostile_worlds.rs: an obstacle reaching to 1e308 on the vehicle world.
        let axis = Quantizer::uniform(0.2).expect("valid").axis(0.0, 10.0, CellSet::Scots).expect("axis");
        let last = axis.n_cells() - 1;
        let first = axis.cells_meeting(4.6, 5.0).expect("inside").0;
        assert_eq!(axis.cells_meeting(4.6, 1e308), Some((first, last)));
        assert_eq!(axis.cells_meeting(-1e308, 1e308), Some((0, last)));
        assert_eq!(axis.cells_meeting(-f64::MAX, 0.05), Some((0, 0)));
        assert_eq!(axis.index_of(1e308), None);
        assert_eq!(axis.cells_meeting(f64::NEG_INFINITY, f64::INFINITY), Some((0, last)));
    }

    #[test]
    fn huge_uniform_axis_is_an_error_not_an_allocation() {
        let q = Quantizer::uniform(1e-12).expect("valid");
        assert!(matches!(q.axis(-1e3, 1e3, CellSet::LevelsInX), Err(Error::TooLarge { .. })));
        // The same for the quantizers whose cell count is not a division: log and zoom.
        let log = Quantizer::Logarithmic(Logarithmic::from_eta_a(1e-9, 1e-6).expect("valid"));
        assert!(matches!(log.axis(-1.0, 1.0, CellSet::LevelsInX), Err(Error::TooLarge { .. })));
        let zoom = Quantizer::zoom(1e-9, 4_000_000_000).expect("valid");
        assert!(matches!(zoom.axis(-1.0, 1.0, CellSet::CoverX), Err(Error::TooLarge { .. })));
    }
}

#[cfg(test)]
pub(crate) mod properties {
    use super::*;
    use proptest::prelude::*;

    fn any_quantizer() -> impl Strategy<Value = Quantizer> {
        prop_oneof![
            (0.01f64..2.0).prop_map(|eta| Quantizer::Uniform { eta }),
            (0.01f64..0.9, 0.01f64..1.0)
                .prop_map(|(eta, a)| Quantizer::Logarithmic(Logarithmic::from_eta_a(eta, a).expect("valid"))),
            (0.01f64..1.0, 0u32..20)
                .prop_map(|(lambda_delta, m_max)| Quantizer::Zoom { lambda_delta, m_max }),
        ]
    }

    fn any_cell_set() -> impl Strategy<Value = CellSet> {
        prop_oneof![Just(CellSet::LevelsInX), Just(CellSet::CoverX), Just(CellSet::Scots)]
    }

    /// `z` moved by `ulps` representable numbers (down if negative).
    pub(crate) fn nudged(z: f64, ulps: i32) -> f64 {
        (0..ulps.unsigned_abs()).fold(z, |z, _| if ulps > 0 { z.next_up() } else { z.next_down() })
    }

    proptest! {
        /// Cells cover their range without overlap: boundaries strictly increase, and every level
        /// of a levels-in-x axis lies in its own cell.
        #[test]
        fn cells_tile_their_range(q in any_quantizer(), lo in -5.0f64..0.0, width in 0.1f64..10.0, set in any_cell_set()) {
            if let Ok(axis) = q.axis(lo, lo + width, set) {
                let b = axis.boundaries();
                prop_assert_eq!(b.len(), axis.n_cells() + 1);
                prop_assert!(b.windows(2).all(|w| w[0] < w[1]), "boundaries {:?}", b);
                if set == CellSet::CoverX {
                    prop_assert_eq!(axis.range(), (lo, lo + width));
                }
                for j in 0..axis.n_cells() {
                    let (l, h) = axis.cell_bounds(j);
                    if set == CellSet::LevelsInX {
                        prop_assert!(l <= axis.levels()[j] && axis.levels()[j] <= h);
                    }
                }
            }
        }

        /// The guessed partition point is the bisection's, whatever the guess and the value
        /// (boundaries included).
        #[test]
        fn guessed_partition_point_is_the_bisection(
            mut slice in proptest::collection::vec(-10.0f64..10.0, 0..40),
            guess in 0usize..50,
            pick in 0usize..45,
            off in -1.0f64..1.0,
        ) {
            slice.sort_by(f64::total_cmp);
            let z = slice.get(pick).copied().unwrap_or(off * 10.0);
            prop_assert_eq!(partition_point_from(&slice, guess, |x| *x < z), slice.partition_point(|x| *x < z));
            prop_assert_eq!(partition_point_from(&slice, guess, |x| *x <= z), slice.partition_point(|x| *x <= z));
        }

        /// The cells meeting a closed interval are those a scan of every cell finds, also when
        /// the interval's ends lie exactly on boundaries (the successor boxes of every build).
        #[test]
        fn cells_meeting_is_a_scan_of_the_cells(
            q in any_quantizer(),
            set in any_cell_set(),
            (t, w) in (-0.2f64..1.2, 0.0f64..0.6),
            on_boundary in any::<bool>(),
            (ulps_lo, ulps_hi) in (-3i32..=3, -3i32..=3),
        ) {
            if let Ok(axis) = q.axis(-1.0, 2.0, set) {
                let b = axis.boundaries();
                let (a, width) = (b[0], b[b.len() - 1] - b[0]);
                let (mut lo, mut hi) = (a + t * width, a + (t + w) * width);
                if on_boundary {
                    // Endpoints on boundaries or a few ulps off, where the shortcut of
                    // positions must give way to the boundaries.
                    lo = nudged(b[((t.clamp(0.0, 1.0)) * (b.len() - 1) as f64) as usize], ulps_lo);
                    hi = nudged(b[((t + w).clamp(0.0, 1.0) * (b.len() - 1) as f64) as usize], ulps_hi).max(lo);
                }
                let meets: Vec<usize> = (0..axis.n_cells()).filter(|j| b[*j] <= hi && lo <= b[j + 1]).collect();
                let expected = meets.first().map(|f| (*f, meets[meets.len() - 1]));
                prop_assert_eq!(axis.cells_meeting(lo, hi), expected, "[{}, {}]", lo, hi);
            }
        }

        /// A cell that positions alone settle holds the value strictly inside, on every kind of
        /// axis, for values on and next to the boundaries as well as between them.
        #[test]
        fn a_settled_cell_holds_the_value_strictly(
            q in any_quantizer(),
            set in any_cell_set(),
            t in -0.1f64..1.1,
            (on_boundary, ulps) in (any::<bool>(), -4i32..=4),
        ) {
            if let Ok(axis) = q.axis(-1.0, 2.0, set) {
                let b = axis.boundaries();
                let z = if on_boundary {
                    nudged(b[(t.clamp(0.0, 1.0) * (b.len() - 1) as f64) as usize], ulps)
                } else {
                    b[0] + t * (b[b.len() - 1] - b[0])
                };
                if let (j, true) = axis.lookup().settled_cell(z) {
                    prop_assert!(b[j] < z && z < b[j + 1], "{} in cell {} = [{}, {}]", z, j, b[j], b[j + 1]);
                }
            }
        }

        /// On an axis of equal cells (a uniform quantizer's, unclipped: `CoverX` clips the end
        /// cells), positions settle every value more than a thousandth of a cell from the
        /// boundaries, in its own cell: the build's fast path is taken.
        #[test]
        fn positions_settle_values_inside_uniform_cells(
            eta in 0.001f64..2.0,
            lo in -50.0f64..50.0,
            n in 1usize..5000,
            (t, f) in (0.0f64..1.0, 0.001f64..0.999),
            set in prop_oneof![Just(CellSet::LevelsInX), Just(CellSet::Scots)],
        ) {
            let axis = Quantizer::Uniform { eta }.axis(lo, lo + n as f64 * eta, set).expect("axis");
            let b = axis.boundaries();
            let j = ((t * axis.n_cells() as f64) as usize).min(axis.n_cells() - 1);
            let z = b[j] + f * (b[j + 1] - b[j]);
            prop_assert!(axis.lookup().settles_cells());
            prop_assert_eq!(axis.lookup().settled_cell(z), (j, true), "{} in [{}, {}]", z, b[j], b[j + 1]);
        }

        /// Lookup is consistent with the closed cell bounds and with the quantizer's own formula.
        #[test]
        fn lookup_agrees_with_bounds_and_formula(q in any_quantizer(), t in 0.0f64..1.0, set in any_cell_set()) {
            let axis = match q.axis(-3.0, 3.0, set) { Ok(a) => a, Err(_) => return Ok(()) };
            let (a, b) = axis.range();
            let z = a + t * (b - a);
            let j = axis.index_of(z);
            prop_assert!(j.is_some());
            let j = j.unwrap_or_default();
            let (l, h) = axis.cell_bounds(j);
            prop_assert!(l <= z && z <= h, "z = {} not in cell {} = [{}, {}]", z, j, l, h);
            let interior = z > a && z < b;
            if interior && set == CellSet::LevelsInX {
                prop_assert!((q.quantize(z) - axis.levels()[j]).abs() <= 1e-9 * z.abs().max(1.0),
                    "formula {} vs axis level {}", q.quantize(z), axis.levels()[j]);
            }
        }

        /// Eq. (2) and eq. (20) are the same quantizer (THEORY.md 7.1).
        #[test]
        fn eq2_and_eq20_agree(eta in 0.01f64..0.9, a in 0.01f64..1.0, z in -50.0f64..50.0) {
            let log = Logarithmic::from_eta_a(eta, a).expect("valid");
            let (q2, q20) = (log.quantize_eq2(z), log.quantize_eq20(z));
            prop_assert!((q2 - q20).abs() <= 1e-9 * q2.abs().max(1.0), "z = {}: eq2 {} eq20 {}", z, q2, q20);
            // The sector bound relative to the level, off the dead zone (Fu & Xie; THEORY.md 6.1).
            if q2 != 0.0 {
                prop_assert!((z - q2).abs() <= log.theta1() * q2.abs() * (1.0 + 1e-12));
            } else {
                prop_assert!(z.abs() <= log.dead_zone());
            }
        }
    }
}
