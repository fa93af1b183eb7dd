//! The checker for the time-delay model: Theorem 2 tested rather than assumed. Every computed
//! period (step key) stands for all states sharing it, so each is checked once: concrete states
//! are sampled in the newest cell (the grid with corners plus seeded points), each with several
//! histories of the delayed component on the oldest segment (constant at either end of its level,
//! ramps both ways and a seeded piecewise-linear curve; the paper's rule instead samples every
//! knot in its cell and joins them linearly, its spline). The delay equation is integrated over
//! one period by the method of steps with the checker's fine RK4, and the successor must lie in
//! listed cells and, for the sound rule, the new segment's range of `x_j` in the new level.
//! Sampling can refute soundness, never prove it.

use std::time::Instant;

use rayon::prelude::*;

use crate::abstraction::inputs::InputId;
use crate::abstraction::overapprox::{Overapproximation, Successors};
use crate::abstraction::time_delay::params::DelayRule;
use crate::abstraction::time_delay::spline::Hats;
use crate::abstraction::time_delay::state::StateView;
use crate::abstraction::time_delay::{CachedStep, TimeDelayModel};
use crate::check::{CheckParams, related_cells, sample_points};
use crate::error::{Error, Result};
use crate::math::{Rk4, SplitMix64};
use crate::space::grid::CellId;

/// Histories sampled per start point: constant low, constant high, rising, falling, seeded.
pub const HISTORIES_PER_POINT: usize = 5;

/// A concrete refutation of the time-delay model.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct DelayCounterexample {
    /// The newest cell of the step key.
    pub cell: CellId,
    /// The rest of the step key: the oldest segment's level id (sound) or the older knot cells.
    pub older: Vec<u32>,
    /// The input applied over the period (sound rule) or chosen (paper rule).
    pub input: InputId,
    /// Its value.
    pub u: Vec<f64>,
    /// The concrete start state.
    pub x: Vec<f64>,
    /// The delayed component on the oldest segment at its start, middle and end.
    pub history: [f64; 3],
    /// The concrete state one period later.
    pub successor: Vec<f64>,
    /// Cells containing it that are not listed.
    pub missing: Vec<CellId>,
    /// Whether it left the domain.
    pub left_domain: bool,
    /// The range of `x_j` over the period.
    pub segment: (f64, f64),
    /// The successor's range it left (sound rule), if it left one.
    pub level: Option<(f64, f64)>,
    /// The listed successor cells.
    pub listed: Vec<CellId>,
}

/// The time-delay checker's figures.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct DelayCheckReport {
    /// Admissible periods (step keys) checked.
    pub steps_checked: usize,
    /// Concrete (start, history) simulations.
    pub simulations: usize,
    /// Simulations whose successor was not covered (cell or level).
    pub violations: usize,
    /// Of those, the successor's cell was not listed (or it left the domain).
    pub cell_violations: usize,
    /// Of those, the new segment's range left its level.
    pub level_violations: usize,
    /// Step keys with at least one violation.
    pub violating_steps: usize,
    /// The first counterexamples, in step-key order.
    pub counterexamples: Vec<DelayCounterexample>,
    /// RK4 substeps of the concrete integration.
    pub substeps: usize,
    /// Wall-clock seconds.
    pub check_secs: f64,
    /// Computed periods (step keys) looked at, admissible or not (all of them unless interrupted).
    pub periods_done: usize,
    /// Computed periods of the model.
    pub periods: usize,
    /// Whether a stop request ([`crate::interrupt`]) ended the check early: the counts are those
    /// of the periods looked at until then.
    pub interrupted: bool,
}

#[derive(Default)]
struct StepOutcome {
    simulations: usize,
    cell_violations: usize,
    level_violations: usize,
    bad: bool,
    examples: Vec<DelayCounterexample>,
}

/// A concrete history of the delayed component on the oldest segment, as a function of the
/// period's fraction `s / tau`: the values at the fractions 0, 1/4, ..., 1, joined linearly.
#[derive(Debug, Clone, Copy)]
struct History {
    values: [f64; 5],
}

impl History {
    fn at(&self, fraction: f64) -> f64 {
        let hats = Hats { start_secs: 0.0, spacing_secs: 0.25, n_knots: 5 };
        hats.interpolate(&self.values, fraction)
    }

    /// The shapes of the module documentation within `[lo, hi]`.
    fn shapes(lo: f64, hi: f64, rng: &mut SplitMix64) -> [History; HISTORIES_PER_POINT] {
        let ramp = |a: f64, b: f64| History { values: std::array::from_fn(|k| a + (b - a) * k as f64 / 4.0) };
        let seeded = History { values: std::array::from_fn(|_| rng.uniform(lo, hi)) };
        [ramp(lo, lo), ramp(hi, hi), ramp(lo, hi), ramp(hi, lo), seeded]
    }
}

/// Checks every computed period of the model against sampled concrete histories. A stop
/// request ([`crate::interrupt`], polled per period) skips the periods not yet started; the
/// report then counts the periods done and says `interrupted`.
pub fn check_time_delay(
    over: &Overapproximation<'_>,
    model: &TimeDelayModel,
    params: &CheckParams,
) -> Result<DelayCheckReport> {
    if params.substeps == 0 {
        return Err(Error::invalid("substeps", "must be at least 1"));
    }
    let start = Instant::now();
    let entries = model.step_entries();
    let dim = over.partition().dim();
    let task = crate::progress::Task::new("check: periods of the time-delay model", entries.len() as u64);
    // The outer `None`: skipped after a stop request; the inner one: inadmissible.
    let outcomes: Vec<Option<Option<StepOutcome>>> = entries
        .par_iter()
        .enumerate()
        .map_init(
            || Rk4::new(dim),
            |rk4, (k, (key, step))| {
                if crate::interrupt::requested() {
                    return None;
                }
                let out = check_step(over, model, params, k as u64, key, step, rk4);
                task.advance(1);
                Some(out)
            },
        )
        .collect();
    let mut report = DelayCheckReport {
        steps_checked: 0,
        simulations: 0,
        violations: 0,
        cell_violations: 0,
        level_violations: 0,
        violating_steps: 0,
        counterexamples: Vec::new(),
        substeps: params.substeps,
        check_secs: 0.0,
        periods_done: outcomes.iter().flatten().count(),
        periods: entries.len(),
        interrupted: outcomes.iter().any(Option::is_none),
    };
    for out in outcomes.into_iter().flatten().flatten() {
        report.steps_checked += 1;
        report.simulations += out.simulations;
        report.cell_violations += out.cell_violations;
        report.level_violations += out.level_violations;
        report.violating_steps += usize::from(out.bad);
        let room = params.max_counterexamples.saturating_sub(report.counterexamples.len());
        report.counterexamples.extend(out.examples.into_iter().take(room));
    }
    report.violations = report.cell_violations + report.level_violations;
    report.check_secs = start.elapsed().as_secs_f64();
    Ok(report)
}

/// One step key: `None` if it is inadmissible (nothing to check).
fn check_step(
    over: &Overapproximation<'_>,
    model: &TimeDelayModel,
    params: &CheckParams,
    k: u64,
    key: &StateView,
    step: &CachedStep,
    rk4: &mut Rk4,
) -> Option<StepOutcome> {
    let partition = over.partition();
    let listed: Vec<CellId> = match over.successors(&step.reach) {
        Successors::Cells(range) if step.admissible => {
            let mut cells = Vec::new();
            partition.for_each_in_range(&range, |c| cells.push(c));
            cells
        }
        _ => return None,
    };
    let cell = partition.cell(key.newest);
    let points = sample_points(&cell.bounds(), key.newest, params);
    let mut rng = SplitMix64::new(params.seed ^ k.wrapping_mul(0x9E37_79B9_7F4A_7C15));
    let mut out = StepOutcome::default();
    for x in &points {
        for history in histories(over, model, key, x, &mut rng) {
            out.simulations += 1;
            let (y, segment) = integrate(over, model, key, x, &history, params.substeps, rk4);
            let history = &history[0];
            let related = related_cells(partition, &y);
            let missing: Vec<CellId> =
                related.iter().copied().filter(|s| listed.binary_search(s).is_err()).collect();
            let cell_bad = related.is_empty() || !missing.is_empty();
            // The successor state of every related cell must hold the new segment's range.
            let outside = |c: &CellId| {
                model.successor_segment(key, step, *c).filter(|(lo, hi)| segment.0 < *lo || segment.1 > *hi)
            };
            let level = related.iter().find_map(outside);
            let level_bad = level.is_some();
            out.cell_violations += usize::from(cell_bad);
            out.level_violations += usize::from(level_bad && !cell_bad);
            if (cell_bad || level_bad) && out.examples.len() < params.max_counterexamples {
                out.examples.push(DelayCounterexample {
                    cell: key.newest,
                    older: key.older.clone(),
                    input: key.pending[0],
                    u: over.inputs().input(key.pending[0]).to_vec(),
                    x: x.clone(),
                    history: [history.at(0.0), history.at(0.5), history.at(1.0)],
                    successor: y,
                    missing,
                    left_domain: related.is_empty(),
                    segment,
                    level,
                    listed: listed.clone(),
                });
            }
            out.bad |= cell_bad || level_bad;
        }
    }
    Some(out)
}

/// The histories to try from start point `x`, each one curve per history segment the period
/// reads (oldest first): the shapes within each segment's level, the i-th shape of every
/// segment together (sound rule); the line between sampled knots of the two oldest knot cells
/// (the paper's rule); or one dummy without segments.
fn histories(
    over: &Overapproximation<'_>,
    model: &TimeDelayModel,
    key: &StateView,
    x: &[f64],
    rng: &mut SplitMix64,
) -> Vec<Vec<History>> {
    let steps = model.steps();
    let j = steps.component;
    if steps.n_segments == 0 {
        return vec![vec![History { values: [0.0; 5] }]];
    }
    match model.rule() {
        DelayRule::Sound => {
            let per_segment: Vec<[History; HISTORIES_PER_POINT]> = key
                .older
                .iter()
                .map(|level| {
                    let (lo, hi) = model.level_interval(*level);
                    History::shapes(lo, hi, rng)
                })
                .collect();
            (0..HISTORIES_PER_POINT).map(|i| per_segment.iter().map(|shapes| shapes[i]).collect()).collect()
        }
        DelayRule::PaperLiteral { .. } => {
            // Knot values in their cells; the segment between knots 0 and 1 is the line joining
            // them (knot 1 is the newest, x itself, when there is one segment).
            let partition = over.partition();
            let mut knot = |c: u32| {
                let b = partition.cell(CellId(c)).bounds();
                rng.uniform(b.lo[j], b.hi[j])
            };
            (0..HISTORIES_PER_POINT)
                .map(|_| {
                    let a = knot(key.older[0]);
                    let b = if key.older.len() > 1 { knot(key.older[1]) } else { x[j] };
                    vec![History { values: std::array::from_fn(|k| a + (b - a) * k as f64 / 4.0) }]
                })
                .collect()
        }
    }
}

/// `x(tau)` from `x` with the given histories of the segments the period reads, by the method
/// of steps (the delayed term reads the histories, so the period is an ODE with a known
/// forcing), and the range of `x_j` over the period. The period is integrated piece by piece
/// ([`DelaySteps::pieces`]): the applied input switches where the input delay's fraction ends,
/// and the delayed term moves from the older segment (read from `1 - g` of its length on) to the
/// newer (read up to `1 - g`) where Theta's fraction `g` ends.
///
/// [`DelaySteps::pieces`]: crate::abstraction::time_delay::params::DelaySteps::pieces
fn integrate(
    over: &Overapproximation<'_>,
    model: &TimeDelayModel,
    key: &StateView,
    x: &[f64],
    history: &[History],
    substeps: usize,
    rk4: &mut Rk4,
) -> (Vec<f64>, (f64, f64)) {
    let steps = model.steps();
    let (j, g) = (steps.component, steps.state_fraction);
    let tau = over.params().tau_secs;
    let dynamics = over.dynamics();
    let mut y = x.to_vec();
    let mut range = (y[j], y[j]);
    for (start, end, input, lag) in steps.pieces() {
        let u = over.inputs().input(key.pending[input.min(key.pending.len() - 1)]);
        // The fraction of its segment the delayed term reads at period fraction `s`.
        let shift = if g > 0.0 && lag == 0 { 1.0 - g } else { -g };
        let curve = history.get(lag).or(history.first());
        let n = ((substeps as f64 * (end - start)).round() as usize).max(1);
        let h = (end - start) * tau / n as f64;
        for k in 0..n {
            rk4.step_timed(
                |t, x, dx| {
                    dynamics.rhs(x, u, dx);
                    if let (true, Some(curve)) = (steps.n_segments > 0, curve) {
                        dx[j] += steps.gain * curve.at(t / tau + shift);
                    }
                },
                start * tau + k as f64 * h,
                &mut y,
                h,
            );
            range = (range.0.min(y[j]), range.1.max(y[j]));
        }
    }
    (y, range)
}
