//! The time-series views: the mode and the worst-case steps-to-go at each sampling instant (on
//! `step` and `sim_time`), and the angle, the velocity and the inputs at each physics step (on
//! `sim_time` only). All are sent as columns, with their series styling logged once, statically,
//! because columns need one value per row.

use rerun::{Color, RecordingStream, Scalars, SeriesLines, TimeColumn};

use super::Logged;
use super::physics::{PhysicsRow, sim_time};
use crate::sim::Trace;

/// Sends the step-rate and the physics-rate signals.
pub(super) fn log(rec: &RecordingStream, trace: &Trace, rows: &[PhysicsRow]) -> Logged {
    log_step_rate(rec, trace)?;
    log_physics_rate(rec, rows)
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

/// The state and the inputs at every physics step.
fn log_physics_rate(rec: &RecordingStream, rows: &[PhysicsRow]) -> Logged {
    let column = |f: fn(&PhysicsRow) -> f64| rows.iter().map(f).collect::<Vec<f64>>();
    let signals = [
        ("signals/state/theta", "theta (rad)", (255, 160, 0), column(|r| r.x1)),
        ("signals/state/omega", "theta' (rad/s)", (0, 180, 255), column(|r| r.x2)),
        ("signals/input/commanded", "commanded u", (255, 60, 200), column(|r| r.u_commanded)),
        (
            "signals/input/applied",
            "applied u (after the delay line)",
            (120, 255, 120),
            column(|r| r.u_applied),
        ),
        (
            "signals/input/delayed_term",
            "delayed term alpha x2(t - Theta)",
            (200, 200, 200),
            column(|r| r.delayed_term),
        ),
    ];
    for (entity, name, colour, values) in signals {
        rec.log_static(entity, &series(name, colour))?;
        rec.send_columns(entity, sim_time(rows), Scalars::new(values).columns_of_unit_batches()?)?;
    }
    Ok(())
}
