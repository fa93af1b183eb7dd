//! The time-delay model as JSON (`"format": "symbench-delay-abstraction"`, sealed), so that
//! an independent checker can replay the relation: the cells, the inputs, every state with its
//! knots as boxes (oldest first), the ranges of the delayed component on its history segments and
//! its pending inputs, and one `[state, input, [succ, ...]]` row per admissible pair.

use std::io::Write;

use crate::abstraction::export::{system_json, write_cells_and_inputs};
use crate::abstraction::overapprox::Overapproximation;
use crate::abstraction::system::TransitionSystem;
use crate::abstraction::time_delay::TimeDelayModel;
use crate::abstraction::time_delay::params::DelayRule;
use crate::abstraction::time_delay::state::StateId;
use crate::error::{Error, Result};
use crate::model::delays::Delays;

/// Exports above this many transitions are refused: at about 20 bytes a transition the file
/// would pass 200 MB, past what an independent checker reads comfortably.
pub const MAX_EXPORT_TRANSITIONS: usize = 10_000_000;

/// Fails if the model is too large to export.
pub fn check_exportable(model: &TimeDelayModel) -> Result<()> {
    let n = model.stats().transitions;
    if n > MAX_EXPORT_TRANSITIONS {
        return Err(Error::TooLarge {
            what: "the transitions of the time-delay model to export".into(),
            count: n as u128,
            limit: MAX_EXPORT_TRANSITIONS as u128,
        });
    }
    Ok(())
}

fn json<T: serde::Serialize + ?Sized>(value: &T) -> String {
    serde_json::to_string(value).unwrap_or_else(|_| "null".into())
}

/// The export's format name.
pub const FORMAT: &str = "symbench-delay-abstraction";

/// Writes the model (see the module documentation), sealed with a checksum as its last member
/// ([`crate::output::seal`]). `sound` says whether the delay-free parameters it was built with
/// are sound; the export is `"sound": true` only if the rule is too.
pub fn export_json(
    out: &mut dyn Write,
    over: &Overapproximation<'_>,
    model: &TimeDelayModel,
    delays: &Delays,
    sound: bool,
) -> std::io::Result<()> {
    crate::output::seal(out, |out| write_document(out, over, model, delays, sound))
}

fn write_document(
    out: &mut dyn Write,
    over: &Overapproximation<'_>,
    model: &TimeDelayModel,
    delays: &Delays,
    sound: bool,
) -> std::io::Result<()> {
    // The pieces of a period (THEORY.md 9.11 (c)), so that a checker can replay the switches:
    // each [start, end] as fractions of tau, the index of the applied input in the state's
    // pending inputs (oldest first, the chosen input after them) and of the segment read.
    let steps = model.steps();
    let pieces: Vec<serde_json::Value> = steps
        .pieces()
        .into_iter()
        .map(|(start, end, input, segment)| serde_json::json!({"from": start, "to": end, "input": input, "segment": segment}))
        .collect();
    let delays_json = serde_json::json!({
        "input_delay_secs": delays.input_delay_secs,
        "delayed_gain": delays.delayed_gain,
        "state_delay_secs": delays.state_delay_secs,
        "pieces": pieces,
    });
    writeln!(out, "{{")?;
    writeln!(out, "  \"format\": \"{FORMAT}\",")?;
    writeln!(out, "  \"version\": {},", crate::output::export_version(FORMAT))?;
    writeln!(out, "  \"tau_secs\": {},", json(&over.params().tau_secs))?;
    writeln!(out, "  \"system\": {},", system_json(over.dynamics()))?;
    writeln!(out, "  \"delays\": {delays_json},")?;
    writeln!(
        out,
        "  \"rule\": {}, \"sound\": {}, \"delayed_component\": {}, \"level_step\": {},",
        json(model.rule().name()),
        sound && model.is_sound(),
        model.steps().component,
        json(&model.lattice().step())
    )?;
    write_cells_and_inputs(out, over)?;
    write_states(out, over, model)?;
    writeln!(out, "  \"initial_state\": {},", model.initial().0)?;
    write_transitions(out, over, model)?;
    writeln!(out, "}}")
}

fn write_states(
    out: &mut dyn Write,
    over: &Overapproximation<'_>,
    model: &TimeDelayModel,
) -> std::io::Result<()> {
    writeln!(out, "  \"states\": [")?;
    for s in 0..model.n_states() {
        let id = StateId(s as u32);
        let view = model.state(id);
        let knots: Vec<serde_json::Value> = model
            .knot_boxes(id, over.partition())
            .iter()
            .map(|b| serde_json::json!({"lo": b.lo, "hi": b.hi}))
            .collect();
        let segments: Vec<[f64; 2]> = match model.rule() {
            DelayRule::Sound => view
                .older
                .iter()
                .map(|l| {
                    let (lo, hi) = model.level_interval(*l);
                    [lo, hi]
                })
                .collect(),
            DelayRule::PaperLiteral { .. } => Vec::new(),
        };
        let pending: Vec<u32> = view.pending.iter().map(|u| u.0).collect();
        let sep = if s + 1 < model.n_states() { "," } else { "" };
        writeln!(
            out,
            "    {{\"id\": {s}, \"cell\": {}, \"knots\": {}, \"segments\": {}, \"pending\": {}}}{sep}",
            view.newest.0,
            json(&knots),
            json(&segments),
            json(&pending)
        )?;
    }
    writeln!(out, "  ],")
}

fn write_transitions(
    out: &mut dyn Write,
    over: &Overapproximation<'_>,
    model: &TimeDelayModel,
) -> std::io::Result<()> {
    writeln!(out, "  \"transitions\": [")?;
    let mut first = true;
    for s in 0..model.n_states() {
        let node = StateId(s as u32).node();
        for input in over.inputs().input_ids() {
            let mut ids: Vec<u32> = Vec::new();
            model.for_each_successor(node, input, &mut |c| ids.push(c.0));
            if ids.is_empty() {
                continue;
            }
            if !first {
                writeln!(out, ",")?;
            }
            first = false;
            write!(out, "    [{s}, {}, {}]", input.0, json(&ids))?;
        }
    }
    writeln!(out, "\n  ]")
}
