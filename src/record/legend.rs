//! The legend: a Markdown document saying what controller ran, what guarantee it carries on the
//! plant that ran, what every colour in the state-space view means, how cells are numbered, and
//! the notes of layers that could not be drawn in full.

use rerun::{RecordingStream, TextDocument};

use super::{Logged, RecordingInput};
use crate::synthesis::controller::SynthesisKind;

/// Logs the legend, statically, with the notes gathered so far.
pub(super) fn log(rec: &RecordingStream, input: &RecordingInput<'_>, notes: &[String]) -> Logged {
    rec.log_static("legend", &TextDocument::from_markdown(markdown(input, notes)))?;
    Ok(())
}

/// The legend's Markdown; each note becomes a paragraph at the end.
fn markdown(input: &RecordingInput<'_>, notes: &[String]) -> String {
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
    let mut md = format!(
        "# {} on the {} plant\n\nController: {kind}. Guarantee on this plant: {}. Outcome: **{}**.\n\n\
         * grey outlines: the cells (hover for id and q); dots: the quantized measurements q, with the cell id\n\
         * white outline: the state set X; cyan: the domain (union of cells)\n\
         * shading: the current mode's winning domain, green = few worst-case steps to the waypoint, blue = many\n\
         * coloured outlines: the waypoint targets (`state_space/waypoints`); red: cells winning in no mode\n\
         * yellow: the current cell; orange: its reach box x(tau, q, u) ± radius for the chosen input; magenta: the successors the abstraction lists\n\
         * white line and dots: the trajectory and the sampled states; red dot: the state at physics resolution\n",
        input.world_name,
        input.trace.plant,
        input.guarantee_on_plant,
        input.trace.outcome.name()
    );
    if let Some(model) = input.time_delay {
        let steps = model.steps();
        md.push_str(&format!(
            "* time-delay model: the controller's state is the current cell, the range of x2 on each of the {} older history segments and the {} pending inputs; \
             cyan bands: the older knots' x2 ranges it keeps (`state_space/plane/knots/bands`); cyan dots and line: the sampled states at the knots and their spline (eq. (16)); \
             `signals/controller/pending/*`: the inputs sent but not yet applied; `signals/input/delayed_term`: alpha x2(t - Theta); the shading is the best over histories for each cell\n",
            steps.n_segments, steps.n_pending
        ));
    }
    let partition = input.over.partition();
    if partition.refined().is_empty() {
        md.push_str("* numbering: the paper's state k is cell id k - 1 (x1 slowest)\n");
    } else {
        let parents: Vec<String> = partition
            .refined()
            .iter()
            .map(|r| {
                format!("grid cell {} (Lambda delta = {}, {} cells)", r.parent.0, r.lambda_delta, r.n_cells())
            })
            .collect();
        md.push_str(&format!(
            "* dark green outlines, green dots: zoom cells (eq. (13)), q = k Lambda delta; bright green: the refined logarithmic cells, {}\n\
             * numbering: grid cells x1 slowest (the paper's state k is grid cell k - 1); a refined grid cell's zoom cells take its place, so later ids shift\n",
            parents.join(", ")
        ));
    }
    for note in notes {
        md.push_str(&format!("\n**Note:** {note}\n"));
    }
    md
}
