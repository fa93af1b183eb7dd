//! The time-delay model without levels of its own (Theta = 0, or one segment with per-cell or
//! global ranges): every state `(c; p_1, ..., p_d)`, numbered densely as `c · |U|^d + ctx` with
//! the pending inputs `ctx` in base `|U|`, oldest most significant. The successors of a state
//! under the chosen `u` are `(c'; p_2, ..., p_d, u)` for `c'` in the post list of
//! `(c, applied input)`, so the whole model is the delay-free post lists of the instantaneous
//! dynamics, re-indexed (THEORY.md 9.10): one box per (cell, input), ids by arithmetic, no
//! hashing, and each post list already ascending. The memory estimate is checked before the
//! transitions are allocated.

use rayon::prelude::*;

use crate::abstraction::inputs::InputId;
use crate::abstraction::overapprox::Successors;
use crate::abstraction::time_delay::build::{
    BYTES_PER_PAIR, BYTES_PER_STATE, BYTES_PER_STEP, BYTES_PER_TRANSITION, Builder,
};
use crate::abstraction::time_delay::rule::StepResult;
use crate::abstraction::time_delay::state::{StateId, StateView};
use crate::error::{Error, Result};
use crate::math::Rk4;
use crate::space::grid::CellId;

/// One (cell, applied input)'s successor cells, ascending, and its nominal successor's cell.
struct Posts {
    cells: Vec<CellId>,
    nominal: Option<CellId>,
}

/// Builds every state and transition into the builder; returns the initial state's id.
pub(super) fn build_dense(b: &mut Builder<'_>, initial: &StateView) -> Result<StateId> {
    let n_cells = b.over.partition().n_cells();
    let n_inputs = b.over.inputs().n_inputs();
    let d = b.params.steps.n_pending;
    let n_contexts = contexts(n_inputs, d)?;
    let n_states = (n_cells as u128) * (n_contexts as u128);
    if n_states >= u128::from(u32::MAX) {
        return Err(Error::TooLarge {
            what: "abstract states".into(),
            count: n_states,
            limit: u128::from(u32::MAX),
        });
    }
    let posts = compute_posts(b)?;
    let per_context: u64 = posts.iter().map(|p| p.cells.len() as u64).sum();
    // Each (state, u) lists the posts of (c, applied): over all contexts and u, every (c, a)'s
    // list appears |U|^d times.
    let transitions = per_context * n_contexts as u64;
    check_budget(b, n_states as u64, transitions)?;
    fill_states(b, n_cells, n_contexts);
    fill_transitions(b, &posts, n_contexts, transitions as usize)?;
    let ctx = initial.pending.iter().fold(0usize, |acc, u| acc * n_inputs + u.index());
    Ok(StateId((initial.newest.index() * n_contexts + ctx) as u32))
}

/// `|U|^d`, refused above the id range.
fn contexts(n_inputs: usize, d: usize) -> Result<usize> {
    (0..d).try_fold(1usize, |acc, _| acc.checked_mul(n_inputs)).filter(|n| *n < u32::MAX as usize).ok_or_else(
        || Error::TooLarge {
            what: "pending-input combinations |inputs|^d".into(),
            count: (n_inputs as u128).saturating_pow(d as u32),
            limit: u128::from(u32::MAX),
        },
    )
}

/// The step key of (cell, applied input): the cell's level when the states carry one.
fn step_view(b: &Builder<'_>, cell: CellId, applied: InputId) -> StateView {
    let older = b.cell_levels.as_ref().map(|levels| levels[cell.index()]).into_iter().collect();
    StateView { newest: cell, older, pending: vec![applied] }
}

/// Every (cell, input)'s period, in parallel, cached under its step key; returns the post lists
/// in (cell, input) order.
fn compute_posts(b: &mut Builder<'_>) -> Result<Vec<Posts>> {
    let partition = b.over.partition();
    let keys: Vec<StateView> = partition
        .cell_ids()
        .flat_map(|c| b.over.inputs().input_ids().map(move |a| (c, a)))
        .map(|(c, a)| step_view(b, c, a))
        .collect();
    let dim = partition.dim();
    let this = &*b;
    let task = crate::progress::Task::new("time-delay model: (cell, input) periods", keys.len() as u64);
    let results: Vec<StepResult> = keys
        .par_iter()
        .map_init(
            || Rk4::new(dim),
            |rk4, key| {
                crate::interrupt::check(super::build::STAGE)?;
                let result = this.run_step(key, rk4);
                task.advance(1);
                result
            },
        )
        .collect::<Result<_>>()?;
    let mut posts = Vec::with_capacity(results.len());
    for (key, result) in keys.iter().zip(results) {
        let mut cells = Vec::new();
        let mut nominal = None;
        if let Successors::Cells(range) = &result.successors {
            partition.for_each_in_range(range, |c| cells.push(c));
            nominal = partition.cell_of(&result.reach.centre());
        }
        posts.push(Posts { cells, nominal });
        b.insert_step(b.step_codec.pack(key), result)?;
    }
    Ok(posts)
}

fn check_budget(b: &Builder<'_>, n_states: u64, transitions: u64) -> Result<()> {
    let n_inputs = b.over.inputs().n_inputs() as u64;
    let bytes = n_states * BYTES_PER_STATE
        + b.steps.len() as u64 * BYTES_PER_STEP
        + n_states * n_inputs * BYTES_PER_PAIR
        + transitions * BYTES_PER_TRANSITION;
    if bytes > b.params.max_bytes {
        return Err(Error::TooLarge {
            what: format!(
                "the time-delay model's memory ({n_states} states and {transitions} transitions; coarsen the grid or the inputs, shorten the input delay, or raise --memory-budget; bytes)"
            ),
            count: u128::from(bytes),
            limit: u128::from(b.params.max_bytes),
        });
    }
    Ok(())
}

/// The packed key and index entry of every state, in id order.
fn fill_states(b: &mut Builder<'_>, n_cells: usize, n_contexts: usize) {
    let n_inputs = b.over.inputs().n_inputs();
    let d = b.params.steps.n_pending;
    b.keys.reserve(n_cells * n_contexts);
    for c in 0..n_cells {
        let older: Vec<u32> = b.cell_levels.as_ref().map(|levels| levels[c]).into_iter().collect();
        for ctx in 0..n_contexts {
            let mut pending = vec![InputId(0); d];
            let mut rest = ctx;
            for slot in pending.iter_mut().rev() {
                *slot = InputId((rest % n_inputs) as u32);
                rest /= n_inputs;
            }
            let key = b.codec.pack(&StateView { newest: CellId(c as u32), older: older.clone(), pending });
            b.index.insert(key, b.keys.len() as u32);
            b.keys.push(key);
        }
    }
}

/// The post lists of every (state, input): the posts of (c, applied) with each successor cell's
/// id in the shifted context. Polls the stop request per cell (tens of millions of transitions
/// are written here), into arrays allocated once at their final size.
fn fill_transitions(
    b: &mut Builder<'_>,
    posts: &[Posts],
    n_contexts: usize,
    transitions: usize,
) -> Result<()> {
    let n_inputs = b.over.inputs().n_inputs();
    let d = b.params.steps.n_pending;
    let oldest_weight = n_contexts / n_inputs.max(1);
    let n_cells = b.over.partition().n_cells();
    let n_pairs = n_cells * n_contexts * n_inputs;
    b.post.reserve_exact(transitions);
    b.post_ptr.reserve_exact(n_pairs);
    b.nominal.reserve_exact(n_pairs);
    for c in 0..n_cells {
        crate::interrupt::check(super::build::STAGE)?;
        for ctx in 0..n_contexts {
            for u in 0..n_inputs {
                let applied = if d == 0 { u } else { ctx / oldest_weight };
                let next_ctx = if d == 0 { 0 } else { (ctx % oldest_weight) * n_inputs + u };
                let p = &posts[c * n_inputs + applied];
                let id = |cell: CellId| CellId((cell.index() * n_contexts + next_ctx) as u32);
                b.post.extend(p.cells.iter().map(|s| id(*s)));
                b.post_ptr.push(b.post.len());
                b.nominal.push(p.nominal.filter(|_| !p.cells.is_empty()).map(id));
            }
        }
    }
    Ok(())
}
