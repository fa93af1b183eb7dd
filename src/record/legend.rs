//! The legend: a Markdown document saying, first, the world, the outcome and what guarantee the
//! controller carries on the plant that ran; then what every colour in the state-space view
//! means (in the palette's words, `palette.rs`), how cells are numbered, and the notes of layers
//! that could not be drawn in full.

use rerun::{RecordingStream, TextDocument};

use super::{Logged, RecordingInput, palette};
use crate::abstraction::time_delay::TimeDelayModel;
use crate::space::grid::Partition;
use crate::synthesis::controller::SynthesisKind;

/// Logs the legend, statically, with the notes gathered so far.
pub(super) fn log(rec: &RecordingStream, input: &RecordingInput<'_>, notes: &[String]) -> Logged {
    rec.log_static("legend", &TextDocument::from_markdown(markdown(input, notes)))?;
    Ok(())
}

/// The legend's Markdown: the headline (world, plant, outcome, guarantee, controller), the
/// colours, the time-delay model's layers and the numbering; each note becomes a paragraph at
/// the end.
fn markdown(input: &RecordingInput<'_>, notes: &[String]) -> String {
    let mut md = headline(input);
    md.push_str(&colours(input));
    if let Some(model) = input.time_delay {
        let component = input.state_names.get(model.steps().component).map_or("x", String::as_str);
        md.push_str(&time_delay_line(model, component));
    }
    md.push_str(&numbering(input.over.partition()));
    for note in notes {
        md.push_str(&format!("\n**Note:** {note}\n"));
    }
    md
}

/// What the time-delay model's layers show; `component` names the delayed state component.
fn time_delay_line(model: &TimeDelayModel, component: &str) -> String {
    let steps = model.steps();
    format!(
        "* time-delay model: the controller's state is the current cell, the range of {component} on each of the {} older history segments and the {} pending inputs; \
         {knots} bars (`state_space/plane/knots/older`): the {component} range it keeps for each older knot, at the x1 of the knot's sampled state, labelled t - j tau; \
         {knots} dots and line: the sampled states at the knots and their spline (eq. (16)); \
         the view \"Pending inputs\" (`signals/pending/*`): the inputs sent but not yet applied; the shading is the best over histories for each cell\n",
        steps.n_segments,
        steps.n_pending,
        knots = palette::KNOTS.name,
    )
}

/// How cells are numbered, and the zoom cells' colours if the partition is refined.
fn numbering(partition: &Partition) -> String {
    if partition.refined().is_empty() {
        return "* numbering: the paper's state k is cell id k - 1 (x1 slowest)\n".into();
    }
    let parents: Vec<String> = partition
        .refined()
        .iter()
        .map(|r| {
            format!("grid cell {} (Lambda delta = {}, {} cells)", r.parent.0, r.lambda_delta, r.n_cells())
        })
        .collect();
    format!(
        "* {} outlines and {} dots: zoom cells (eq. (13)), q = k Lambda delta; {} outline: the refined logarithmic cells, {}\n\
         * numbering: grid cells x1 slowest (the paper's state k is grid cell k - 1); a refined grid cell's zoom cells take its place, so later ids shift\n",
        palette::ZOOM_CELL.name,
        palette::ZOOM_PARENT.name,
        palette::ZOOM_PARENT.name,
        parents.join(", ")
    )
}

/// What a reviewer reads first: the world and the plant, the outcome, the guarantee on this
/// plant, and the kind of controller.
fn headline(input: &RecordingInput<'_>) -> String {
    let kind = match (input.controller.kind, input.sound_abstraction, input.time_delay.is_some()) {
        (SynthesisKind::Sound, true, false) => {
            "a **sound controller**, guaranteed by the feedback refinement relation for the ODE model"
        }
        (SynthesisKind::Sound, true, true) => {
            "a **delay-aware sound controller**, guaranteed by the feedback refinement relation for the delay equation (21)"
        }
        (SynthesisKind::Sound, false, _) => "a controller on an **UNSOUND abstraction** (no guarantee)",
        (SynthesisKind::Plan, _, _) => "a paper-like existential **plan**, NOT a guarantee",
    };
    // The reasons read "<level>: <why>"; the level is what a reviewer looks for.
    let (level, why) = input.guarantee_on_plant.split_once(": ").unwrap_or((input.guarantee_on_plant, ""));
    format!(
        "### {} on the {} plant\n\n**Outcome: {}** · **Guarantee on this plant: {level}**{}{why}\n\nController: {kind}.\n\nAbstraction: {}.\n\n",
        input.world_name,
        input.trace.plant,
        input.trace.outcome.name(),
        if why.is_empty() { "" } else { ": " },
        input.soundness,
    )
}

/// The state-space view's colours, in the palette's words (`palette.rs`).
fn colours(input: &RecordingInput<'_>) -> String {
    use palette::*;
    let graph = if input.time_delay.is_none() {
        format!("; {} arrows: the transition graph (small abstractions)", TRANSITIONS.name)
    } else {
        String::new()
    };
    format!(
        "* shading: the current mode's winning domain, {SHADING_NAME}; {}: cells winning in no mode\n\
         * {} outlines: the waypoint targets, each labelled; {} outlines: the cells (hover for id and q), {} dots: their quantized measurements q\n\
         * {} (thick, labelled \"cell N\" below it): the current cell; {}: the reach box x(tau, q, u) ± radius of the chosen input; {}: the successors the abstraction lists for it \
           (at the last instant, which chooses no input, the previous step's, where the state landed){graph}\n\
         * {} line and dots: the trajectory and the sampled states; {} dot: the state at physics resolution; {} outline: the state set X; {}: the domain (union of cells)\n",
        NO_CONTROLLER.name,
        TARGET.name,
        GRID.name,
        Q.name,
        CURRENT_CELL.name,
        REACH_BOX.name,
        SUCCESSORS.name,
        TRAJECTORY.name,
        STATE.name,
        STATE_SET.name,
        DOMAIN.name,
    )
}
