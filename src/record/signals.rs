//! The time-series views: the mode and the worst-case steps-to-go at each sampling instant (on
//! `step` and `sim_time`), and the angle, the velocity and the inputs at each physics step (on
//! `sim_time` only): the applied input and the delayed term only for a world that has an input
//! delay or a delayed state term, since without them they are a copy of the commanded input and
//! zeros (issue 28). All are sent as columns, with their series styling logged once, statically,
//! because columns need one value per row.

use rerun::{Color, RecordingStream, Scalars, SeriesLines, TimeColumn};

use super::physics::{PhysicsRow, sim_time};
use super::{Logged, RecordingInput};
use crate::sim::Trace;

/// Sends the step-rate and the physics-rate signals.
pub(super) fn log(rec: &RecordingStream, input: &RecordingInput<'_>, rows: &[PhysicsRow]) -> Logged {
    log_step_rate(rec, input.trace)?;
    log_physics_rate(rec, input, rows)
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

/// A series colour.
type Rgb = (u8, u8, u8);

/// A physics-rate signal: its entity, its series' name and colour, and its value in a row.
struct Signal {
    entity: String,
    name: String,
    colour: Rgb,
    value: Box<dyn Fn(&PhysicsRow) -> f64>,
}

impl Signal {
    fn new(entity: String, name: String, colour: Rgb, value: impl Fn(&PhysicsRow) -> f64 + 'static) -> Self {
        Signal { entity, name, colour, value: Box::new(value) }
    }
}

/// The state components' colours, in order (the arm's angle orange, its velocity blue).
const STATE_COLOURS: [Rgb; 6] =
    [(255, 160, 0), (0, 180, 255), (255, 225, 80), (190, 140, 255), (120, 230, 140), (255, 110, 180)];

/// Each input component's colours, commanded and applied, in order (the arm's u magenta, its
/// applied u green).
const INPUT_COLOURS: [(Rgb, Rgb); 3] =
    [((255, 60, 200), (120, 255, 120)), ((80, 220, 255), (255, 200, 60)), ((255, 120, 80), (180, 255, 200))];

/// The state signals: the arm's angle and velocity, or each component of another system by its
/// name (`signals/state/<name>`).
fn state_signals(input: &RecordingInput<'_>) -> Vec<Signal> {
    if input.arm_length_m.is_some() {
        return vec![
            Signal::new("signals/state/theta".into(), "theta (rad)".into(), STATE_COLOURS[0], |r| r.state(0)),
            Signal::new("signals/state/omega".into(), "theta' (rad/s)".into(), STATE_COLOURS[1], |r| {
                r.state(1)
            }),
        ];
    }
    let colours = STATE_COLOURS.iter().cycle();
    input
        .state_names
        .iter()
        .zip(colours)
        .enumerate()
        .map(|(i, (name, colour))| {
            Signal::new(format!("signals/state/{name}"), name.clone(), *colour, move |r| r.state(i))
        })
        .collect()
}

/// The signals a world has: the state, the commanded input, and the applied input and the
/// delayed term only where its delays make them differ from the commanded input and from 0.
/// The arm's inputs are in rad/s²; another system's are named, in its own units. With several
/// inputs each has its entity below `signals/input/commanded` (and `applied`).
fn signals_of(input: &RecordingInput<'_>) -> Vec<Signal> {
    let delays = input.delays;
    let has_input_delay = delays.input_delay_secs > 0.0;
    let has_delayed_term = delays.delayed_gain != 0.0 && delays.state_delay_secs > 0.0;
    let mut signals = state_signals(input);
    let unit = if input.arm_length_m.is_some() { " (rad/s²)" } else { "" };
    let several = input.input_names.len() > 1;
    for (k, name) in input.input_names.iter().enumerate() {
        let entity = |what: &str| {
            if several { format!("signals/input/{what}/{name}") } else { format!("signals/input/{what}") }
        };
        let commanded =
            if has_input_delay { format!("commanded {name}{unit}") } else { format!("{name}{unit}") };
        let at = move |u: &[f64]| u.get(k).copied().unwrap_or(0.0);
        let (commanded_colour, applied_colour) = INPUT_COLOURS[k % INPUT_COLOURS.len()];
        signals
            .push(Signal::new(entity("commanded"), commanded, commanded_colour, move |r| at(&r.u_commanded)));
        if has_input_delay {
            let applied = match unit {
                "" => format!("applied {name} (after the input delay r)"),
                _ => format!("applied {name} (rad/s², after the input delay r)"),
            };
            signals.push(Signal::new(entity("applied"), applied, applied_colour, move |r| at(&r.u_applied)));
        }
    }
    if has_delayed_term {
        let state = delays.delayed_state(&input.state_names).unwrap_or("x");
        let name = format!("delayed term alpha {state}(t - Theta){unit}");
        signals.push(Signal::new("signals/input/delayed_term".into(), name, (200, 200, 200), |r| {
            r.delayed_term
        }));
    }
    signals
}

/// Sends every physics-rate signal as one column on `sim_time`.
fn log_physics_rate(rec: &RecordingStream, input: &RecordingInput<'_>, rows: &[PhysicsRow]) -> Logged {
    for signal in signals_of(input) {
        let values: Vec<f64> = rows.iter().map(|r| (signal.value)(r)).collect();
        rec.log_static(signal.entity.as_str(), &series(&signal.name, signal.colour))?;
        rec.send_columns(
            signal.entity.as_str(),
            sim_time(rows),
            Scalars::new(values).columns_of_unit_batches()?,
        )?;
    }
    Ok(())
}
