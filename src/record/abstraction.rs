//! The abstraction at work: the static transition graph (an arrow from q to the q of every
//! successor the abstraction lists, when it is small enough to read) and, at each sampling
//! instant, the current cell with its id, the reach box of the chosen input and the successors
//! listed for it.

use rerun::{Arrows2D, RecordingStream};

use super::draw::{boxes, label_points, lower_edge, p2, set_instant, ui};
use super::{Logged, MAX_TRANSITIONS_DRAWN, RecordingInput, palette};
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
            .with_colors([palette::TRANSITIONS.color()])
            .with_radii([0.002]),
    )?;
    Ok(transitions_drawn)
}

const CURRENT_CELL: &str = "state_space/plane/current_cell";

/// The current cell, its reach box and its successors at one instant. Without a cell (the state
/// left the domain) the current cell is cleared. Only a run's last instant chooses no input
/// (every stop does), and there the previous instant's reach box and successors stay: they show
/// where the abstraction said the state would land, in the view that opens at the end (issue 28).
fn log_step(rec: &RecordingStream, input: &RecordingInput<'_>, step: &Step, rk4: &mut Rk4) -> Logged {
    let Some(cell) = step.cell else {
        rec.log(CURRENT_CELL, &rerun::Clear::recursive())?;
        return Ok(());
    };
    let partition = input.over.partition();
    let c = partition.cell(cell);
    log_current_cell(rec, &c.bounds(), cell)?;
    let Some(input_id) = step.input else { return Ok(()) };
    let reach = match (input.time_delay, step.state) {
        (Some(model), Some(state)) => match model.step(StateId(state), input_id) {
            Some(cached) => cached.reach.clone(),
            None => return Ok(()),
        },
        _ => input.over.reach_box(&c, input_id, rk4)?,
    };
    rec.log(
        "state_space/plane/reach_box",
        &boxes([reach]).with_colors([palette::REACH_BOX.color()]).with_radii([ui(2.0)]).with_draw_order(16.0),
    )?;
    let node = step.state.map_or(cell, CellId);
    let succ = input.successor_cells(node, input_id);
    rec.log(
        "state_space/plane/successors",
        &boxes(succ.iter().map(|s| partition.cell(*s).bounds()))
            .with_colors([palette::SUCCESSORS.color()])
            .with_radii([ui(1.2)])
            .with_draw_order(14.0),
    )?;
    Ok(())
}

/// The current cell's outline, with "current cell N" on hover, and "cell N" shown below it by a
/// point on its lower edge (`label_points`: a box's own label would be drawn at its mirror
/// image).
fn log_current_cell(rec: &RecordingStream, bounds: &crate::math::BoxN, cell: CellId) -> Logged {
    let colour = palette::CURRENT_CELL.color();
    rec.log(
        CURRENT_CELL,
        &boxes([bounds.clone()])
            .with_colors([colour])
            .with_radii([ui(3.0)])
            .with_labels([format!("current cell {}", cell.0)])
            .with_show_labels(false)
            .with_draw_order(15.0),
    )?;
    rec.log(
        format!("{CURRENT_CELL}/label"),
        &label_points(vec![lower_edge(bounds)], [format!("cell {}", cell.0)], colour, ui(1.0))
            .with_draw_order(31.0),
    )?;
    Ok(())
}
