//! The closed loop: at each sampling instant k·tau, measure the plant's state, quantize it to its
//! cell, let the controller (with its mode) choose an input, hold it for tau while the plant steps
//! its physics. The result is a [`Trace`]; recording and reporting read it afterwards, so the loop
//! stays testable without them.

use crate::abstraction::{Abstraction, InputId, InputSet};
use crate::controller::Controller;
use crate::error::{Error, Result};
use crate::grid::{CellId, Partition};
use crate::math::BoxN;
use crate::plant::{Plant, PlantSample};

/// One sampling instant.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Step {
    /// Index k.
    pub k: usize,
    /// Time k·tau, s.
    pub t_secs: f64,
    /// Measured state.
    pub x: Vec<f64>,
    /// Its cell (runtime quantization), if inside the domain.
    pub cell: Option<CellId>,
    /// Controller mode after the waypoint updates of this instant.
    pub mode: usize,
    /// Chosen input symbol, if the controller had one.
    pub input: Option<InputId>,
    /// Commanded input value (empty if none).
    pub u: Vec<f64>,
    /// Steps-to-go of the cell in the mode (worst case for sound controllers).
    pub steps_to_go: Option<u32>,
}

/// What happened during a run.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum EventKind {
    /// The waypoint of a mode was reached.
    WaypointReached {
        /// The mode completed.
        mode: usize,
        /// Its label.
        waypoint: String,
    },
    /// The mode changed.
    ModeChange {
        /// Old mode.
        from: usize,
        /// New mode.
        to: usize,
    },
    /// The specification was met.
    SpecMet,
    /// The state's cell is outside the controller's domain (or outside the partition).
    LeftWinningDomain,
    /// The state left the state set X.
    LeftStateSet,
    /// The simulation produced non-finite values.
    Diverged,
    /// The run stopped.
    Stopped {
        /// Why.
        outcome: Outcome,
    },
}

/// A timestamped event.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Event {
    /// Time, s.
    pub t_secs: f64,
    /// Sampling instant.
    pub step: usize,
    /// What happened.
    pub kind: EventKind,
}

/// Why a run stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// The specification was met (last waypoint reached; for safety and repeating sequences: the
    /// horizon was reached without leaving the controller's domain).
    Met,
    /// The cell left the controller's domain.
    LeftWinningDomain,
    /// The state left X.
    LeftStateSet,
    /// The horizon passed before the last waypoint.
    Horizon,
    /// The plant diverged (non-finite state).
    Diverged,
}

impl Outcome {
    /// The name in reports.
    pub fn name(self) -> &'static str {
        match self {
            Outcome::Met => "met",
            Outcome::LeftWinningDomain => "left_winning_domain",
            Outcome::LeftStateSet => "left_state_set",
            Outcome::Horizon => "horizon",
            Outcome::Diverged => "diverged",
        }
    }
}

/// A finished run.
#[derive(Debug, Clone, PartialEq)]
pub struct Trace {
    /// The plant's name.
    pub plant: &'static str,
    /// Sampling period, s.
    pub tau_secs: f64,
    /// One entry per sampling instant.
    pub steps: Vec<Step>,
    /// One entry per physics step.
    pub samples: Vec<PlantSample>,
    /// Events in time order.
    pub events: Vec<Event>,
    /// Why the run stopped.
    pub outcome: Outcome,
    /// When the last waypoint was reached, s.
    pub completion_secs: Option<f64>,
    /// Completed cycles of a repeating sequence.
    pub cycles: usize,
}

impl Trace {
    /// Whether the specification was met.
    pub fn spec_met(&self) -> bool {
        self.outcome == Outcome::Met
    }

    /// Distinct cells visited at sampling instants.
    pub fn cells_visited(&self) -> usize {
        let mut cells: Vec<CellId> = self.steps.iter().filter_map(|s| s.cell).collect();
        cells.sort_unstable();
        cells.dedup();
        cells.len()
    }
}

/// Parameters of a closed-loop run.
#[derive(Debug, Clone, PartialEq)]
pub struct SimParams {
    /// Sampling period tau, s.
    pub tau_secs: f64,
    /// Stop after this time, s.
    pub horizon_secs: f64,
}

/// What the loop needs from the synthesis side.
pub struct Loop<'a> {
    /// The partition (for runtime quantization).
    pub partition: &'a Partition,
    /// The state set X.
    pub state_set: &'a BoxN,
    /// The abstraction.
    pub abstraction: &'a Abstraction,
    /// The input alphabet.
    pub inputs: &'a InputSet,
    /// The controller.
    pub controller: &'a Controller,
}

/// Runs the closed loop until the specification is met, the state leaves the controller's domain
/// or X, the plant diverges, or the horizon passes.
pub fn run(parts: &Loop<'_>, plant: &mut dyn Plant, params: &SimParams) -> Result<Trace> {
    if !(params.tau_secs > 0.0 && params.horizon_secs >= 0.0) {
        return Err(Error::invalid("simulation", "tau_secs must be positive and horizon_secs non-negative"));
    }
    let controller = parts.controller;
    let mut trace = Trace {
        plant: plant.name(),
        tau_secs: params.tau_secs,
        steps: Vec::new(),
        samples: Vec::new(),
        events: Vec::new(),
        outcome: Outcome::Horizon,
        completion_secs: None,
        cycles: 0,
    };
    let mut mode = 0usize;
    let max_steps = (params.horizon_secs / params.tau_secs).round() as usize;
    let mut k = 0usize;
    let outcome = loop {
        // k·tau rounded to the nanosecond, so that 63 · 0.2 reads 12.6 rather than 12.600000000000001.
        let t_secs = (k as f64 * params.tau_secs * 1e9).round() / 1e9;
        let x = plant.state();
        let event = |kind| Event { t_secs, step: k, kind };
        if x.iter().any(|v| !v.is_finite()) {
            trace.events.push(event(EventKind::Diverged));
            break Outcome::Diverged;
        }
        let cell = parts.partition.cell_of(&x);
        let mut step =
            Step { k, t_secs, x: x.clone(), cell, mode, input: None, u: Vec::new(), steps_to_go: None };
        if !parts.state_set.contains(&x) {
            trace.steps.push(step);
            trace.events.push(event(EventKind::LeftStateSet));
            break Outcome::LeftStateSet;
        }
        // Waypoint updates; at most one pass over the modes per instant.
        let mut finished = false;
        if let Some(c) = cell {
            for _ in 0..controller.n_modes() {
                if controller.safety || !controller.completes(mode, c) {
                    break;
                }
                trace.events.push(event(EventKind::WaypointReached {
                    mode,
                    waypoint: controller.stages[mode].label.clone(),
                }));
                let next = mode + 1;
                if next == controller.n_modes() {
                    trace.completion_secs = Some(t_secs);
                    if controller.repeat {
                        // A new cycle starts; its first waypoint counts only from the next
                        // instant on (a visit takes at least one step).
                        trace.cycles += 1;
                        trace.events.push(event(EventKind::ModeChange { from: mode, to: 0 }));
                        mode = 0;
                        break;
                    } else {
                        finished = true;
                        break;
                    }
                } else {
                    trace.events.push(event(EventKind::ModeChange { from: mode, to: next }));
                    mode = next;
                }
            }
        }
        step.mode = mode;
        if finished {
            trace.steps.push(step);
            trace.events.push(event(EventKind::SpecMet));
            break Outcome::Met;
        }
        let choice = cell.and_then(|c| controller.choose(parts.abstraction, parts.inputs, mode, c));
        let Some((input, _)) = choice else {
            step.steps_to_go = cell.and_then(|c| controller.value(mode, c));
            trace.steps.push(step);
            trace.events.push(event(EventKind::LeftWinningDomain));
            break Outcome::LeftWinningDomain;
        };
        step.input = Some(input);
        step.u = parts.inputs.input(input).to_vec();
        step.steps_to_go = cell.and_then(|c| controller.value(mode, c));
        if k >= max_steps {
            // The horizon: record the instant without applying its input.
            step.input = None;
            step.u = Vec::new();
            trace.steps.push(step);
            let safe_forever = controller.safety || (controller.repeat && trace.cycles > 0);
            if safe_forever {
                trace.events.push(event(EventKind::SpecMet));
                break Outcome::Met;
            }
            break Outcome::Horizon;
        }
        let u = step.u.clone();
        trace.steps.push(step);
        if let Err(e) = plant.advance(&u, params.tau_secs, &mut trace.samples) {
            match e {
                Error::NonFinite { .. } | Error::Diverged { .. } => {
                    trace.events.push(Event {
                        t_secs: plant.time_secs(),
                        step: k + 1,
                        kind: EventKind::Diverged,
                    });
                    break Outcome::Diverged;
                }
                other => return Err(other),
            }
        }
        k += 1;
    };
    let t_end = trace.steps.last().map_or(0.0, |s| s.t_secs);
    trace.events.push(Event { t_secs: t_end, step: k, kind: EventKind::Stopped { outcome } });
    trace.outcome = outcome;
    Ok(trace)
}
