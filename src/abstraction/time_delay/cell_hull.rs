//! The per-cell segment ranges of [`SegmentRanges::PerCell`]: for every cell `c` and lag
//! `k = 0, 1, ...`, a level `W_k(c)` that bounds `x_j` on the period that ended `k` periods
//! before the plant was in `c` (lag 0: the period ending in `c`), the least map with
//!
//! - `W_0(c) ⊇` the cell's own range of `x_j` (the period ends at `x(t) ∈ c`);
//! - `W_0(c') ⊇ tube(c, α)` for every cell `c`, window `α` and cell `c'` meeting the
//!   period's box (when admissible), the period's delayed term bounded by the lags of `c` it
//!   reads ([`DelaySteps::lags_read`]);
//! - `W_k(c') ⊇ W_{k-1}(c)` for the same `c`, `α` and `c'` (a period `k` back from `c'` is
//!   `k - 1` back from its predecessor);
//! - `W_k(c_0) ⊇` the initial history's range on `[-(k+1) tau, -k tau]` for the initial cell.
//!
//! The relation "x(t) ∈ c and `x_j` on the period `k` back in `W_k(c)` for every lag" is then
//! preserved by every transition, so states need no level of their own (THEORY.md 9.10, 9.11
//! (c)); with Theta = tau only `W_0` is read. `W` grows monotonically on a finite lattice, so
//! the worklist iteration ends; each round recomputes, in parallel, only the cells some lag of
//! which grew. The result does not depend on the order of updates (a least fixed point) nor on
//! the thread count.
//!
//! [`SegmentRanges::PerCell`]: crate::abstraction::time_delay::params::SegmentRanges::PerCell
//! [`DelaySteps::lags_read`]: crate::abstraction::time_delay::params::DelaySteps::lags_read

use rayon::prelude::*;

use crate::abstraction::inputs::InputId;
use crate::abstraction::overapprox::Successors;
use crate::abstraction::time_delay::levels::{Level, LevelLattice};
use crate::abstraction::time_delay::rule::SoundRule;
use crate::error::Result;
use crate::math::Rk4;
use crate::space::grid::CellId;

/// The smallest level containing both.
pub fn hull(a: Level, b: Level) -> Level {
    Level { lo_steps: a.lo_steps.min(b.lo_steps), hi_steps: a.hi_steps.max(b.hi_steps) }
}

/// Every window of `window_len` inputs out of `n_inputs`, oldest input first (the base-`m`
/// digits of the window's index).
pub fn windows(n_inputs: usize, window_len: usize) -> Vec<Vec<InputId>> {
    let count = n_inputs.pow(window_len as u32);
    (0..count)
        .map(|index| {
            let mut inputs = vec![InputId(0); window_len];
            let mut rest = index;
            for slot in inputs.iter_mut().rev() {
                *slot = InputId((rest % n_inputs) as u32);
                rest /= n_inputs;
            }
            inputs
        })
        .collect()
}

/// A cell's levels, lag 0 first.
type Lags = Vec<Level>;

/// The levels a period from a cell reads ([`DelaySteps::lags_read`], oldest first).
///
/// [`DelaySteps::lags_read`]: crate::abstraction::time_delay::params::DelaySteps::lags_read
fn read(rule: &SoundRule<'_>, lags: &[Level]) -> Vec<Level> {
    rule.steps().lags_read().iter().map(|k| lags[*k]).collect()
}

/// What one cell's periods under every window add to the lags of their successor cells
/// ([`crate::interrupt::check`] first: the hulls take several rounds over every cell).
fn contributions(
    rule: &SoundRule<'_>,
    windows: &[Vec<InputId>],
    cell: CellId,
    lags: &[Level],
    rk4: &mut Rk4,
) -> Result<Vec<(CellId, Lags)>> {
    crate::interrupt::check(super::build::STAGE)?;
    let over = rule.over();
    let reads = read(rule, lags);
    let mut out = Vec::new();
    for window in windows {
        let step = rule.step_pieces(cell, &rule.pieces(window, &reads), rk4)?;
        let (Successors::Cells(range), Some(tube)) = (&step.successors, step.new_level) else { continue };
        // Lag 0 is the new period's tube; lag k the predecessor's lag k - 1.
        let shifted: Lags = std::iter::once(tube).chain(lags[..lags.len() - 1].iter().copied()).collect();
        over.partition().for_each_in_range(range, |c| out.push((c, shifted.clone())));
    }
    Ok(out)
}

/// The least fixed point `W` of the module documentation over `n_lags` lags and every window
/// of `window_len` inputs, seeded with the initial cell's history levels (`initial.1[k]` for lag
/// `k`). Returns per cell its lags, lag 0 first.
pub fn cell_hulls(
    rule: &SoundRule<'_>,
    lattice: LevelLattice,
    n_lags: usize,
    window_len: usize,
    initial: (CellId, &[Level]),
) -> Result<Vec<Lags>> {
    let over = rule.over();
    let partition = over.partition();
    let j = rule.component();
    let windows = windows(over.inputs().n_inputs(), window_len);
    let mut ranges: Vec<Lags> = partition
        .cell_ids()
        .map(|c| {
            let cell = partition.cell(c);
            lattice.round_outward(cell.lo[j], cell.hi[j]).map(|own| vec![own; n_lags])
        })
        .collect::<Result<_>>()?;
    for (k, level) in initial.1.iter().enumerate().take(n_lags) {
        let slot = &mut ranges[initial.0.index()][k];
        *slot = hull(*slot, *level);
    }
    let mut dirty: Vec<CellId> = partition.cell_ids().collect();
    let dim = partition.dim();
    // Rounds shrink as the hulls settle; the task counts the cells recomputed.
    let task = crate::progress::Task::new("time-delay model: per-cell hulls (cells recomputed)", 0);
    while !dirty.is_empty() {
        let updates: Vec<Vec<(CellId, Lags)>> = dirty
            .par_iter()
            .map_init(
                || Rk4::new(dim),
                |rk4, c| {
                    task.advance(1);
                    contributions(rule, &windows, *c, &ranges[c.index()], rk4)
                },
            )
            .collect::<Result<_>>()?;
        let mut grown = vec![false; ranges.len()];
        for (c, lags) in updates.into_iter().flatten() {
            for (slot, level) in ranges[c.index()].iter_mut().zip(lags) {
                let merged = hull(*slot, level);
                if merged != *slot {
                    *slot = merged;
                    grown[c.index()] = true;
                }
            }
        }
        dirty = (0..ranges.len()).filter(|c| grown[*c]).map(|c| CellId(c as u32)).collect();
    }
    Ok(ranges)
}

/// The robust baseline of [`SegmentRanges::Global`]: one range `W` for every cell and lag, the
/// least containing the domain's range of `x_j`, the initial history's and every admissible
/// period's tube under it.
///
/// [`SegmentRanges::Global`]: crate::abstraction::time_delay::params::SegmentRanges::Global
pub fn global_hull(
    rule: &SoundRule<'_>,
    lattice: LevelLattice,
    n_lags: usize,
    window_len: usize,
    initial: &[Level],
) -> Result<Level> {
    let over = rule.over();
    let partition = over.partition();
    let j = rule.component();
    let domain = partition.domain();
    let mut range =
        initial.iter().fold(lattice.round_outward(domain.lo[j], domain.hi[j])?, |a, b| hull(a, *b));
    let cells: Vec<CellId> = partition.cell_ids().collect();
    let windows = windows(over.inputs().n_inputs(), window_len);
    let dim = partition.dim();
    loop {
        let lags = vec![range; n_lags];
        let updates: Vec<Vec<(CellId, Lags)>> = cells
            .par_iter()
            .map_init(|| Rk4::new(dim), |rk4, c| contributions(rule, &windows, *c, &lags, rk4))
            .collect::<Result<_>>()?;
        let merged = updates.into_iter().flatten().fold(range, |acc, (_, lags)| hull(acc, lags[0]));
        if merged == range {
            return Ok(range);
        }
        range = merged;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn windows_list_every_input_sequence_oldest_first() {
        let w = windows(3, 2);
        assert_eq!(w.len(), 9);
        assert_eq!(w[5], vec![InputId(1), InputId(2)], "index 5 = 1 * 3 + 2");
        assert_eq!(windows(4, 1), (0..4).map(|u| vec![InputId(u)]).collect::<Vec<_>>());
    }
}
