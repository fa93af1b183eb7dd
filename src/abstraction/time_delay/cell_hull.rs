//! The per-cell segment ranges of [`SegmentRanges::PerCell`]: the least map `W` from cells to
//! levels with
//!
//! - `W(c) ⊇` the cell's own range of `x_j` (the segment ends at `x(t) ∈ c`), and the initial
//!   history's range for the initial cell;
//! - `W(c') ⊇ tube(c, a, W(c))` for every cell `c`, input `a` and cell `c'` meeting the
//!   period's box, when the box is admissible.
//!
//! The relation "x(t) ∈ c and `x_j` on the last segment in `W(c)`" is then preserved by every
//! transition, so states need no level of their own (THEORY.md 9.10: "older knots enter the
//! state only through their level"; here the level is the newest cell's). `W` grows
//! monotonically on a finite lattice, so the worklist iteration ends; each round recomputes, in
//! parallel, only the cells whose range grew. The result does not depend on the order of
//! updates (a least fixed point) nor on the thread count.
//!
//! [`SegmentRanges::PerCell`]: crate::abstraction::time_delay::params::SegmentRanges::PerCell

use rayon::prelude::*;

use crate::abstraction::overapprox::Successors;
use crate::abstraction::time_delay::levels::{Level, LevelLattice};
use crate::abstraction::time_delay::rule::SoundRule;
use crate::error::Result;
use crate::math::Rk4;
use crate::space::grid::CellId;

/// The smallest level containing both.
fn hull(a: Level, b: Level) -> Level {
    Level { lo_steps: a.lo_steps.min(b.lo_steps), hi_steps: a.hi_steps.max(b.hi_steps) }
}

/// What one cell's periods under every input add to the ranges of their successor cells
/// ([`crate::interrupt::check`] first: the hulls take several rounds over every cell).
fn contributions(
    rule: &SoundRule<'_>,
    cell: CellId,
    level: Level,
    rk4: &mut Rk4,
) -> Result<Vec<(CellId, Level)>> {
    crate::interrupt::check(super::build::STAGE)?;
    let over = rule.over();
    let mut out = Vec::new();
    for a in over.inputs().input_ids() {
        let step = rule.step(cell, a, Some(level), rk4)?;
        let (Successors::Cells(range), Some(tube)) = (&step.successors, step.new_level) else { continue };
        over.partition().for_each_in_range(range, |c| out.push((c, tube)));
    }
    Ok(out)
}

/// The least fixed point `W` of the module documentation, seeded with the initial cell's
/// history level.
pub fn cell_hulls(
    rule: &SoundRule<'_>,
    lattice: LevelLattice,
    initial: (CellId, Level),
) -> Result<Vec<Level>> {
    let over = rule.over();
    let partition = over.partition();
    let j = rule.component();
    let mut ranges: Vec<Level> = partition
        .cell_ids()
        .map(|c| {
            let cell = partition.cell(c);
            lattice.round_outward(cell.lo[j], cell.hi[j])
        })
        .collect::<Result<_>>()?;
    ranges[initial.0.index()] = hull(ranges[initial.0.index()], initial.1);
    let mut dirty: Vec<CellId> = partition.cell_ids().collect();
    let dim = partition.dim();
    // Rounds shrink as the hulls settle; the task counts the cells recomputed.
    let task = crate::progress::Task::new("time-delay model: per-cell hulls (cells recomputed)", 0);
    while !dirty.is_empty() {
        task.advance(dirty.len() as u64);
        let updates: Vec<Vec<(CellId, Level)>> = dirty
            .par_iter()
            .map_init(|| Rk4::new(dim), |rk4, c| contributions(rule, *c, ranges[c.index()], rk4))
            .collect::<Result<_>>()?;
        let mut grown = vec![false; ranges.len()];
        for (c, level) in updates.into_iter().flatten() {
            let merged = hull(ranges[c.index()], level);
            if merged != ranges[c.index()] {
                ranges[c.index()] = merged;
                grown[c.index()] = true;
            }
        }
        dirty = (0..ranges.len()).filter(|c| grown[*c]).map(|c| CellId(c as u32)).collect();
    }
    Ok(ranges)
}

/// The robust baseline of [`SegmentRanges::Global`]: one range `W` for every cell, the least
/// containing the domain's range of `x_j`, the initial history's and every admissible period's
/// tube under it.
///
/// [`SegmentRanges::Global`]: crate::abstraction::time_delay::params::SegmentRanges::Global
pub fn global_hull(rule: &SoundRule<'_>, lattice: LevelLattice, initial: Level) -> Result<Level> {
    let over = rule.over();
    let partition = over.partition();
    let j = rule.component();
    let domain = partition.domain();
    let mut range = hull(lattice.round_outward(domain.lo[j], domain.hi[j])?, initial);
    let cells: Vec<CellId> = partition.cell_ids().collect();
    let dim = partition.dim();
    loop {
        let updates: Vec<Vec<(CellId, Level)>> = cells
            .par_iter()
            .map_init(|| Rk4::new(dim), |rk4, c| contributions(rule, *c, range, rk4))
            .collect::<Result<_>>()?;
        let merged = updates.into_iter().flatten().fold(range, |acc, (_, level)| hull(acc, level));
        if merged == range {
            return Ok(range);
        }
        range = merged;
    }
}
