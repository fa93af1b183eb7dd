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
use crate::abstraction::time_delay::cell_hull::windows;
use crate::abstraction::time_delay::rule::StepResult;
use crate::abstraction::time_delay::state::{StateId, StateView};
use crate::error::{Error, Result};
use crate::math::Rk4;
use crate::space::grid::CellId;

/// Builds the implicit model with `n_pending` pending inputs (the delay's, or for the predictor
/// the periods it solves exactly); returns it with the initial state's id (the initial cell with
/// the first `n_pending` initial pending inputs).
pub(super) fn build_dense(
    b: &mut Builder<'_>,
    initial: &StateView,
    n_pending: usize,
) -> Result<(ShiftRegister, StateId)> {
    let n_cells = b.over.partition().n_cells();
    let n_inputs = b.over.inputs().n_inputs();
    let shape = Shape::new(n_cells, n_inputs, n_pending, b.params.steps.window())?;
    check_budget(b, &shape)?;
    let relation = compute_relation(b)?;
    let register = ShiftRegister::new(relation, n_inputs, shape.n_pending, shape.window)?;
    let initial_state = register.node(initial.newest, &initial.pending[..n_pending]);
    Ok((register, StateId::of_node(initial_state)))
}

/// The step key of (cell, window): the levels the cell's period reads, and the inputs applied.
fn step_view(b: &Builder<'_>, cell: CellId, window: &[InputId]) -> StateView {
    let older = b.cell_reads.as_ref().map_or_else(Vec::new, |reads| reads[cell.index()].clone());
    StateView { newest: cell, older, pending: window.to_vec() }
}

/// Every (cell, window)'s period, in parallel, cached under its step key; returns the delay-free
/// relation of (cell, applied inputs).
fn compute_relation(b: &mut Builder<'_>) -> Result<Abstraction> {
    let partition = b.over.partition();
    let windows = windows(b.over.inputs().n_inputs(), b.params.steps.window());
    let this = &*b;
    let keys: Vec<StateView> =
        partition.cell_ids().flat_map(|c| windows.iter().map(move |w| step_view(this, c, w))).collect();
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
    Ok(Abstraction::from_post_lists(partition.n_cells(), windows.len(), ptr, post, nominal))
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
                "the time-delay model's memory ({n_states} states, cells x inputs^pending; coarsen state.quantizer or input.quantizer, shorten delays.input_delay_secs, predict periods with abstraction.delay_controller = \"predictor\", or raise --memory-budget; bytes)"
            ),
            count: u128::from(bytes),
            limit: u128::from(b.params.max_bytes),
        });
    }
    Ok(())
}
