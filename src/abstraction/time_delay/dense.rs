//! The time-delay model without levels of its own (Theta = 0, or per-cell or global ranges):
//! every state `(c; p_1, ..., p_d)`, held implicitly as a shift register over the delay-free
//! relation of (cell, applied input) ([`ShiftRegister`], THEORY.md 9.10-9.11 (a)): one box per
//! (cell, input), computed in parallel, and the product's successors and predecessors computed
//! from it, never stored. The memory estimate is checked before the periods are computed.

use rayon::prelude::*;

use crate::abstraction::inputs::InputId;
use crate::abstraction::overapprox::Successors;
use crate::abstraction::shift_register::{Shape, ShiftRegister};
use crate::abstraction::store::Abstraction;
use crate::abstraction::time_delay::build::{BYTES_PER_IMPLICIT_STATE, BYTES_PER_STEP, Builder};
use crate::abstraction::time_delay::rule::StepResult;
use crate::abstraction::time_delay::state::{StateId, StateView};
use crate::error::{Error, Result};
use crate::math::Rk4;
use crate::space::grid::CellId;

/// Builds the implicit model; returns it with the initial state's id.
pub(super) fn build_dense(b: &mut Builder<'_>, initial: &StateView) -> Result<(ShiftRegister, StateId)> {
    let n_cells = b.over.partition().n_cells();
    let n_inputs = b.over.inputs().n_inputs();
    let shape = Shape::new(n_cells, n_inputs, b.params.steps.n_pending, 1)?;
    check_budget(b, &shape)?;
    let relation = compute_relation(b)?;
    let register = ShiftRegister::new(relation, n_inputs, shape.n_pending, shape.window)?;
    let initial_state = register.node(initial.newest, &initial.pending);
    Ok((register, StateId::of_node(initial_state)))
}

/// The step key of (cell, applied input): the cell's level when the states carry one.
fn step_view(b: &Builder<'_>, cell: CellId, applied: InputId) -> StateView {
    let older = b.cell_levels.as_ref().map(|levels| levels[cell.index()]).into_iter().collect();
    StateView { newest: cell, older, pending: vec![applied] }
}

/// Every (cell, input)'s period, in parallel, cached under its step key; returns the delay-free
/// relation of (cell, applied input).
fn compute_relation(b: &mut Builder<'_>) -> Result<Abstraction> {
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
    let mut ptr = Vec::with_capacity(keys.len() + 1);
    let mut post = Vec::new();
    let mut nominal = Vec::with_capacity(keys.len());
    ptr.push(0);
    for (key, result) in keys.iter().zip(results) {
        let start = post.len();
        if let Successors::Cells(range) = &result.successors {
            partition.for_each_in_range(range, |c| post.push(c));
        }
        let admissible = post.len() > start;
        nominal.push(partition.cell_of(&result.reach.centre()).filter(|_| admissible));
        ptr.push(post.len());
        b.insert_step(b.step_codec.pack(key), result)?;
    }
    Ok(Abstraction::from_post_lists(partition.n_cells(), b.over.inputs().n_inputs(), ptr, post, nominal))
}

/// Refuses a model whose games would not fit the budget: a few bytes per state (the values of
/// the game being solved and of the games kept, the frontier) and the periods.
fn check_budget(b: &Builder<'_>, shape: &Shape) -> Result<()> {
    let n_states = shape.n_states() as u64;
    let n_steps = (shape.n_cells * shape.n_windows()) as u64;
    let bytes = n_states * BYTES_PER_IMPLICIT_STATE + n_steps * BYTES_PER_STEP;
    if bytes > b.params.max_bytes {
        return Err(Error::TooLarge {
            what: format!(
                "the time-delay model's memory ({n_states} states; coarsen the grid or the inputs, shorten the input delay, or raise --memory-budget; bytes)"
            ),
            count: u128::from(bytes),
            limit: u128::from(b.params.max_bytes),
        });
    }
    Ok(())
}
