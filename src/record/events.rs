//! The event log: the run's events at their instants, in words, with a level that marks what
//! went wrong; then the notes of the layers that could not be drawn in full, as warnings at t = 0.

use rerun::{RecordingStream, TextLog, TextLogLevel};

use super::draw::set_instant;
use super::{Logged, RecordingInput};
use crate::sim::EventKind;
use crate::synthesis::controller::Controller;

/// Logs every event of the run, then every note.
pub(super) fn log(rec: &RecordingStream, input: &RecordingInput<'_>, notes: &[String]) -> Logged {
    for event in &input.trace.events {
        set_instant(rec, event.step, event.t_secs);
        let (level, text) = describe(event.t_secs, &event.kind, input.controller);
        rec.log("events", &TextLog::new(format!("t = {:.2} s: {text}", event.t_secs)).with_level(level))?;
    }
    for note in notes {
        set_instant(rec, 0, 0.0);
        rec.log("events", &TextLog::new(format!("note: {note}")).with_level(TextLogLevel::WARN))?;
    }
    Ok(())
}

/// An event's level (one of [`TextLogLevel`]'s constants) and text; `t_secs` is its time.
fn describe(t_secs: f64, kind: &EventKind, controller: &Controller) -> (&'static str, String) {
    match kind {
        EventKind::WaypointReached { mode, waypoint } => {
            (TextLogLevel::INFO, format!("waypoint {} reached (mode {mode})", waypoint))
        }
        EventKind::ModeChange { from, to } => {
            let label = controller.stages.get(*to).map_or("-", |s| s.label.as_str());
            (TextLogLevel::DEBUG, format!("mode {from} -> {to}: next waypoint {label}"))
        }
        EventKind::SpecMet => (TextLogLevel::INFO, "specification met".to_string()),
        EventKind::LeftWinningDomain => {
            (TextLogLevel::ERROR, "left the controller's winning domain".to_string())
        }
        EventKind::LeftStateSet => (TextLogLevel::ERROR, "left the state set X".to_string()),
        EventKind::LeftAbstraction => (
            TextLogLevel::ERROR,
            "the measured cell is not a listed successor: the plant left the time-delay model's relation"
                .to_string(),
        ),
        EventKind::NoCommonInput { reason } => (TextLogLevel::ERROR, format!("predictor: {reason}")),
        EventKind::Diverged { x, u, cell } => {
            (TextLogLevel::ERROR, EventKind::divergence_message(t_secs, x, u, *cell))
        }
        EventKind::Stopped { outcome } => (TextLogLevel::INFO, format!("run stopped: {}", outcome.name())),
    }
}
