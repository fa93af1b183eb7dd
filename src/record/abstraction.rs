//! The abstraction at work: the static transition graph (an arrow from q to the q of every
//! successor the abstraction lists, when it is small enough to read) and, at each sampling
//! instant, the current cell, the reach box of the chosen input and the successors listed for it.

use rerun::{Arrows2D, Color, RecordingStream};

use super::draw::{boxes, p2, set_instant};
use super::{Logged, MAX_TRANSITIONS_DRAWN, RecordingInput};
use crate::abstraction::InputId;
use crate::abstraction::time_delay::state::StateId;
use crate::math::Rk4;
use crate::sim::Step;
use crate::space::grid::CellId;

/// Draws the transition graph (or notes why not), then the abstraction at every sampling
/// instant; returns the transitions drawn.
pub(super) fn log(
    rec: &RecordingStream,
    input: &RecordingInput<'_>,
    notes: &mut Vec<String>,
) -> Logged<usize> {
    let transitions_drawn = log_graph(rec, input, notes)?;
    let mut rk4 = Rk4::new(input.over.partition().dim());
    for step in &input.trace.steps {
        set_instant(rec, step.k, step.t_secs);
        log_step(rec, input, step, &mut rk4)?;
    }
    Ok(transitions_drawn)
}

/// The whole transition graph, without self-loops, as one static batch of arrows.
fn log_graph(rec: &RecordingStream, input: &RecordingInput<'_>, notes: &mut Vec<String>) -> Logged<usize> {
    let (partition, system) = (input.over.partition(), input.system);
    if input.time_delay.is_some() {
        notes.push("the transition graph of a time-delay model relates states (cells with history levels and pending inputs), not cells; the successors of the current state are shown at every step".into());
        return Ok(0);
    }
    let n_transitions = input.transitions;
    if !input.draws_cells() || n_transitions > MAX_TRANSITIONS_DRAWN {
        notes.push(format!(
            "the static transition graph is drawn only up to {MAX_TRANSITIONS_DRAWN} transitions (this abstraction has {n_transitions}); the successors of the current cell are shown at every step"
        ));
        return Ok(0);
    }
    let (mut origins, mut vectors) = (Vec::new(), Vec::new());
    for cell in partition.cell_ids() {
        let from = p2(&partition.cell(cell).q);
        // One arrow per successor, whichever inputs list it.
        let mut succs: Vec<CellId> =
            (0..system.n_inputs() as u32).flat_map(|u| system.successors(cell, InputId(u))).collect();
        succs.sort_unstable();
        succs.dedup();
        for s in succs.into_iter().filter(|s| *s != cell) {
            let to = p2(&partition.cell(s).q);
            origins.push(from);
            vectors.push([to[0] - from[0], to[1] - from[1]]);
        }
    }
    let transitions_drawn = origins.len();
    rec.log_static(
        "state_space/plane/transition_graph",
        &Arrows2D::from_vectors(vectors)
            .with_origins(origins)
            .with_colors([Color::from_unmultiplied_rgba(150, 150, 255, 60)])
            .with_radii([0.002]),
    )?;
    Ok(transitions_drawn)
}

/// The current cell, its reach box and its successors at one instant; what does not exist at
/// this instant (no cell, or no input chosen) is cleared, so that the last one does not linger.
fn log_step(rec: &RecordingStream, input: &RecordingInput<'_>, step: &Step, rk4: &mut Rk4) -> Logged {
    let Some(cell) = step.cell else {
        for e in
            ["state_space/plane/current_cell", "state_space/plane/reach_box", "state_space/plane/successors"]
        {
            rec.log(e, &rerun::Clear::flat())?;
        }
        return Ok(());
    };
    let partition = input.over.partition();
    let c = partition.cell(cell);
    rec.log(
        "state_space/plane/current_cell",
        &boxes([c.bounds()])
            .with_colors([Color::from_rgb(255, 230, 0)])
            .with_radii([0.006])
            .with_labels([cell.0.to_string()])
            .with_draw_order(15.0),
    )?;
    let Some(input_id) = step.input else {
        rec.log("state_space/plane/reach_box", &rerun::Clear::flat())?;
        rec.log("state_space/plane/successors", &rerun::Clear::flat())?;
        return Ok(());
    };
    let reach = match (input.time_delay, step.state) {
        (Some(model), Some(state)) => match model.step(StateId(state), input_id) {
            Some(cached) => cached.reach.clone(),
            None => return Ok(()),
        },
        _ => input.over.reach_box(&c, input_id, rk4)?,
    };
    rec.log(
        "state_space/plane/reach_box",
        &boxes([reach]).with_colors([Color::from_rgb(255, 140, 0)]).with_radii([0.005]).with_draw_order(16.0),
    )?;
    let node = step.state.map_or(cell, CellId);
    let succ = input.successor_cells(node, input_id);
    rec.log(
        "state_space/plane/successors",
        &boxes(succ.iter().map(|s| partition.cell(*s).bounds()))
            .with_colors([Color::from_rgb(255, 0, 255)])
            .with_radii([0.003])
            .with_draw_order(14.0),
    )?;
    Ok(())
}
