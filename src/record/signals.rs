//! The time-series views: the mode and the worst-case steps-to-go at each sampling instant (on
//! `step` and `sim_time`), and the angle, the velocity and the inputs at each physics step (on
//! `sim_time` only): the applied input and the delayed term only for a world that has an input
//! delay or a delayed state term, since without them they are a copy of the commanded input and
//! zeros (issue 28). All are sent as columns, with their series styling logged once, statically,
//! because columns need one value per row.

use rerun::{Color, RecordingStream, Scalars, SeriesLines, TimeColumn};

use super::physics::{PhysicsRow, sim_time};
use super::{Logged, RecordingInput};
use crate::model::delays::Delays;
use crate::sim::Trace;

/// Sends the step-rate and the physics-rate signals.
pub(super) fn log(rec: &RecordingStream, input: &RecordingInput<'_>, rows: &[PhysicsRow]) -> Logged {
    log_step_rate(rec, input.trace)?;
    log_physics_rate(rec, rows, input.delays)
}

/// A named line of a fixed colour, as every signal is drawn.
pub(super) fn series(name: &str, colour: (u8, u8, u8)) -> SeriesLines {
    SeriesLines::new()
        .with_colors([Color::from_rgb(colour.0, colour.1, colour.2)])
        .with_names([name.to_string()])
        .with_widths([2.0])
}

/// The mode at every sampling instant, and the worst-case steps-to-go at the instants that have
/// one.
fn log_step_rate(rec: &RecordingStream, trace: &Trace) -> Logged {
    rec.log_static("signals/controller/mode", &series("mode", (200, 200, 255)))?;
    rec.log_static("signals/controller/steps_to_go", &series("worst-case steps-to-go", (120, 220, 120)))?;
    let steps_k: Vec<i64> = trace.steps.iter().map(|s| s.k as i64).collect();
    let steps_t: Vec<f64> = trace.steps.iter().map(|s| s.t_secs).collect();
    let modes: Vec<f64> = trace.steps.iter().map(|s| s.mode as f64).collect();
    rec.send_columns(
        "signals/controller/mode",
        [TimeColumn::new_sequence("step", steps_k), TimeColumn::new_duration_secs("sim_time", steps_t)],
        Scalars::new(modes).columns_of_unit_batches()?,
    )?;
    let valued: Vec<(i64, f64, f64)> = trace
        .steps
        .iter()
        .filter_map(|s| s.steps_to_go.map(|v| (s.k as i64, s.t_secs, f64::from(v))))
        .collect();
    rec.send_columns(
        "signals/controller/steps_to_go",
        [
            TimeColumn::new_sequence("step", valued.iter().map(|v| v.0).collect::<Vec<_>>()),
            TimeColumn::new_duration_secs("sim_time", valued.iter().map(|v| v.1).collect::<Vec<_>>()),
        ],
        Scalars::new(valued.iter().map(|v| v.2).collect::<Vec<_>>()).columns_of_unit_batches()?,
    )?;
    Ok(())
}

/// A physics-rate signal: its entity, its series' name and colour, and its value in a row.
type Signal = (&'static str, &'static str, (u8, u8, u8), fn(&PhysicsRow) -> f64);

/// The signals a world has: the state, the commanded input, and the applied input and the
/// delayed term only where its delays make them differ from the commanded input and from 0.
fn signals_of(delays: &Delays) -> Vec<Signal> {
    let has_input_delay = delays.input_delay_secs > 0.0;
    let has_delayed_term = delays.delayed_gain != 0.0 && delays.state_delay_secs > 0.0;
    let mut signals: Vec<Signal> = vec![
        ("signals/state/theta", "theta (rad)", (255, 160, 0), |r| r.x1),
        ("signals/state/omega", "theta' (rad/s)", (0, 180, 255), |r| r.x2),
    ];
    let commanded = if has_input_delay { "commanded u (rad/s²)" } else { "u (rad/s²)" };
    signals.push(("signals/input/commanded", commanded, (255, 60, 200), |r| r.u_commanded));
    if has_input_delay {
        let name = "applied u (rad/s², after the input delay r)";
        signals.push(("signals/input/applied", name, (120, 255, 120), |r| r.u_applied));
    }
    if has_delayed_term {
        let name = "delayed term alpha x2(t - Theta) (rad/s²)";
        signals.push(("signals/input/delayed_term", name, (200, 200, 200), |r| r.delayed_term));
    }
    signals
}

/// The state and the inputs at every physics step.
fn log_physics_rate(rec: &RecordingStream, rows: &[PhysicsRow], delays: &Delays) -> Logged {
    for (entity, name, colour, value) in signals_of(delays) {
        let values: Vec<f64> = rows.iter().map(value).collect();
        rec.log_static(entity, &series(name, colour))?;
        rec.send_columns(entity, sim_time(rows), Scalars::new(values).columns_of_unit_batches()?)?;
    }
    Ok(())
}
