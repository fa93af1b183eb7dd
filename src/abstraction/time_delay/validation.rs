//! Validated integration on the time-delay model (`abstraction.integration = "validated"`,
//! [`crate::model::validated`]): the proven error bounds of the nominal RK4 solutions of a
//! period's pieces (THEORY.md 9.11 (c)), and how they compose over a period. A period of one whole
//! piece without a delayed term is the delay-free reach box and needs none of this.

use nalgebra::DMatrix;
use rayon::prelude::*;

use crate::abstraction::overapprox::{Overapproximation, bound_error};
use crate::abstraction::time_delay::levels::LevelLattice;
use crate::abstraction::time_delay::params::DelaySteps;
use crate::abstraction::time_delay::rule::{Piece, piece_shape, scaled_interval};
use crate::error::{Error, Result, number};
use crate::math::LinearGrowth;
use crate::math::interval::Interval;
use crate::model::validated::{Field, mag, rk4_error_bound};

/// The validated bounds of the pieces' nominal RK4 solutions, for every piece of a period and
/// every applied input, computed when the rule is made. The first piece starts in the domain;
/// piece `p > 0` anywhere in the hull, over the inputs, of the boxes that hold piece `p - 1`'s
/// end states (which the bounds give, tight by the growth bound), widened by an allowance for
/// the computed start's own error. Every delayed term's midpoint lies in `delayed`.
pub(super) struct Validation {
    steps: DelaySteps,
    lattice: LevelLattice,
    /// The period's pieces' (length in seconds, substeps), in order.
    shapes: Vec<(f64, usize)>,
    /// The bounds by `piece index · inputs + applied input`.
    bounds: Vec<PieceBound>,
    n_inputs: usize,
    /// Per piece, how far a computed start may be from the exact one.
    allowance: Vec<Vec<f64>>,
    /// The interval every nominal delayed term `alpha · mid(level)` lies in (checked per period).
    delayed: Interval,
}

/// The validated error of one piece's nominal, and how an error carried into the piece grows
/// over it and over its substeps.
struct PieceBound {
    end: Vec<f64>,
    sup: Vec<f64>,
    /// `|e^{L s}|` over the piece, enlarged for rounding.
    carry_end: DMatrix<f64>,
    /// `e^{|L| s}` over the piece: at least `|e^{L t}|` for every `t` in it.
    carry_sup: DMatrix<f64>,
}

/// Every piece's bounds, with the box every solution of the period stays in.
struct AllBounds {
    bounds: Vec<PieceBound>,
    allowance: Vec<Vec<f64>>,
    path: Vec<Interval>,
}

/// Rounds of widening the delayed term's interval before it counts as not settled.
const DELAYED_ROUNDS: usize = 8;

impl Validation {
    /// The bounds and the delayed term's interval, found together: the delayed term is `alpha`
    /// times a level, which holds a range of `x_j` over a reach tube (inside the box the
    /// period's solutions stay in, rounded outward onto the lattice), and that box depends on
    /// the delayed terms. Starts from the domain's range of `x_j` and widens until the box's
    /// range lies inside.
    pub(super) fn new(
        over: &Overapproximation<'_>,
        steps: DelaySteps,
        lattice: LevelLattice,
        growth_matrices: &[DMatrix<f64>],
    ) -> Result<Validation> {
        let params = over.params();
        let shapes: Vec<(f64, usize)> = steps
            .pieces()
            .into_iter()
            .map(|(start, end, _, _)| piece_shape(start, end, params.tau_secs, params.nominal_substeps))
            .collect();
        let (j, gain) = (steps.component, steps.gain);
        let domain = over.partition().domain().intervals();
        // The levels of a range: the range widened by two lattice steps, times alpha.
        let levels = |range: Interval| -> Interval {
            let step = 2.0 * lattice.step();
            Interval::point(gain) * (range + Interval::new(-step, step))
        };
        let delayed_term = steps.n_segments > 0;
        let mut delayed = if delayed_term { levels(domain[j]) } else { Interval::point(0.0) };
        for _ in 0..DELAYED_ROUNDS {
            let extra = delayed_term.then_some((j, delayed));
            let all = all_bounds(over, growth_matrices, &shapes, &domain, extra)?;
            let needed = levels(all.path[j]);
            if !delayed_term || delayed.contains(needed) {
                let n_inputs = over.inputs().n_inputs();
                let AllBounds { bounds, allowance, .. } = all;
                return Ok(Validation { steps, lattice, shapes, bounds, n_inputs, allowance, delayed });
            }
            let grow = 0.1 * (needed.hi - needed.lo);
            delayed = delayed.hull(needed + Interval::new(-grow, grow));
        }
        Err(Error::invalid(
            "integration",
            "validated integration: the delayed term's interval did not settle (each widening moved the solutions, and with them the levels, farther); use integration = \"rk4\"",
        ))
    }

    /// The validated error of a period's nominal at its end and at its substeps (for the tube),
    /// piece by piece: an error carried into a piece grows by `|e^{L s}|` over it (the growth
    /// bound), and the piece adds its own ([`rk4_error_bound`]). A later piece's bound holds
    /// from `region` widened by `allowance`, which the carried error must not exceed.
    pub(super) fn errors(
        &self,
        over: &Overapproximation<'_>,
        pieces: &[Piece],
    ) -> Result<(Vec<f64>, Vec<f64>)> {
        let n = over.partition().dim();
        let (mut error, mut tube) = (vec![0.0; n], vec![0.0f64; n]);
        for (index, piece) in pieces.iter().enumerate() {
            self.check_delayed(piece)?;
            if error.iter().zip(&self.allowance[index.min(self.allowance.len() - 1)]).any(|(e, a)| e > a) {
                return Err(Error::invalid(
                    "integration",
                    "validated integration: a piece's carried error exceeds the allowance of its start region (raise abstraction.nominal_substeps, or use integration = \"rk4\")",
                ));
            }
            let bound = self.piece_bound(piece, index)?;
            let carry = |m: &DMatrix<f64>, e: &[f64]| -> Vec<f64> {
                (0..n).map(|i| (0..n).map(|k| m[(i, k)] * e[k]).sum::<f64>()).collect()
            };
            let within = carry(&bound.carry_sup, &error);
            for i in 0..n {
                tube[i] = tube[i].max(((within[i] + bound.sup[i]) * (1.0 + 1e-12)).next_up());
            }
            let carried = carry(&bound.carry_end, &error);
            error = (0..n).map(|i| ((carried[i] + bound.end[i]) * (1.0 + 1e-12)).next_up()).collect();
        }
        for i in 0..n {
            tube[i] = tube[i].max(error[i]);
        }
        Ok((error, tube))
    }

    /// A piece's nominal delayed term must lie in the interval its bound was computed for.
    fn check_delayed(&self, piece: &Piece) -> Result<()> {
        let Some(level) = piece.delayed else { return Ok(()) };
        let (mid, _) = scaled_interval(self.steps.gain, self.lattice.interval(level), true);
        if self.delayed.holds(mid) {
            return Ok(());
        }
        Err(Error::invalid(
            "integration",
            format!(
                "validated integration: the delayed term {} lies outside [{}, {}], the interval the validated bounds of the pieces were computed for (raise abstraction.delay_level_step, or use integration = \"rk4\")",
                number(mid),
                number(self.delayed.lo),
                number(self.delayed.hi)
            ),
        ))
    }

    /// The bound of the piece at `index` of a period under its applied input.
    fn piece_bound(&self, piece: &Piece, index: usize) -> Result<&PieceBound> {
        let shape = self.shapes.get(index).copied();
        if shape.map(|(secs, substeps)| (secs.to_bits(), substeps))
            != Some((piece.secs.to_bits(), piece.substeps))
        {
            return Err(Error::invalid(
                "integration",
                format!(
                    "validated integration: piece {index} of {} s in {} substeps is not one of the period's pieces the bounds were computed for",
                    number(piece.secs),
                    piece.substeps
                ),
            ));
        }
        Ok(&self.bounds[index * self.n_inputs + piece.applied.index()])
    }
}

/// The bounds of every piece under every input ([`Validation`]'s doc), in parallel over the
/// inputs.
fn all_bounds(
    over: &Overapproximation<'_>,
    growth_matrices: &[DMatrix<f64>],
    shapes: &[(f64, usize)],
    domain: &[Interval],
    extra: Option<(usize, Interval)>,
) -> Result<AllBounds> {
    let dynamics = over.dynamics();
    let ids: Vec<_> = over.inputs().input_ids().collect();
    let (mut start, mut path) = (domain.to_vec(), domain.to_vec());
    let (mut bounds, mut allowance) = (Vec::new(), Vec::new());
    for (index, &(secs, substeps)) in shapes.iter().enumerate() {
        let widen: Vec<f64> = if index == 0 {
            vec![0.0; start.len()]
        } else {
            start.iter().map(|i| 1e-6 * (1.0 + mag(*i))).collect()
        };
        let from: Vec<Interval> = start.iter().zip(&widen).map(|(i, a)| *i + Interval::new(-a, *a)).collect();
        let region = if index == 0 {
            "the domain"
        } else {
            "the box the period's earlier pieces reach from the domain"
        };
        let piece: Vec<_> = ids
            .par_iter()
            .map(|id| {
                let u = over.inputs().input(*id);
                let l = &growth_matrices[id.index()];
                rk4_error_bound(&Field { dynamics, u, extra }, l, &from, secs, substeps)
                    .map(|b| (b, piece_bound_of(l, secs)))
                    .map_err(|f| bound_error(dynamics, u, region, &f))
            })
            .collect::<Result<_>>()?;
        let mut next: Option<Vec<Interval>> = None;
        for (b, (carry_end, carry_sup)) in piece {
            next = Some(next.map_or(b.reach.clone(), |n| hull(&n, &b.reach)));
            path = hull(&path, &b.path);
            bounds.push(PieceBound { end: b.end, sup: b.sup, carry_end, carry_sup });
        }
        allowance.push(widen);
        start = next.unwrap_or(start);
    }
    Ok(AllBounds { bounds, allowance, path })
}

/// `|e^{L s}|` and `e^{|L| s}` over a piece of `secs`, enlarged for rounding.
fn piece_bound_of(l: &DMatrix<f64>, secs: f64) -> (DMatrix<f64>, DMatrix<f64>) {
    let zero = vec![0.0; l.nrows()];
    let enlarge = |m: DMatrix<f64>| m.map(|v| (v.abs() * (1.0 + 1e-9)).next_up());
    (
        enlarge(LinearGrowth::new(l, &zero, secs).transition),
        enlarge(LinearGrowth::new(&l.map(f64::abs), &zero, secs).transition),
    )
}

fn hull(a: &[Interval], b: &[Interval]) -> Vec<Interval> {
    a.iter().zip(b).map(|(a, b)| a.hull(*b)).collect()
}
