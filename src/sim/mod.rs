//! The closed loop: at each sampling instant k·tau, measure the plant's state, quantize it to its
//! cell, let the controller (with its mode) choose an input, hold it for tau while the plant steps
//! its physics. The result is a [`Trace`]; recording and reporting read it afterwards, so the loop
//! stays testable without them. A stop request ends the loop at the next instant with the trace
//! so far, so that an interrupted run still leaves a complete recording of what it simulated.

pub mod trace;

pub use trace::{Event, EventKind, Limits, Outcome, Step, Trace};

use crate::abstraction::time_delay::TimeDelayModel;
use crate::abstraction::time_delay::state::StateId;
use std::collections::VecDeque;

use crate::abstraction::shift_register::ShiftRegister;
use crate::abstraction::{InputId, InputSet, TransitionSystem};
use crate::error::{Error, Result};
use crate::math::BoxN;
use crate::plant::{Plant, PlantSample};
use crate::space::grid::{CellId, Partition};
use crate::synthesis::controller::Controller;
use crate::synthesis::predictor;

/// Parameters of a closed-loop run.
#[derive(Debug, Clone, PartialEq)]
pub struct SimParams {
    /// Sampling period tau, s.
    pub tau_secs: f64,
    /// Stop after this time, s.
    pub horizon_secs: f64,
    /// How much of the run the trace keeps (its memory does not grow with the horizon).
    pub limits: Limits,
}

impl SimParams {
    /// A run of `horizon_secs` at period `tau_secs`, with the default limits.
    pub fn new(tau_secs: f64, horizon_secs: f64) -> Self {
        SimParams { tau_secs, horizon_secs, limits: Limits::default() }
    }
}

/// How the controller's abstract state follows the plant.
#[derive(Clone, Copy)]
pub enum Tracking<'a> {
    /// The delay-free model: the abstract state is the measured cell.
    Cells,
    /// The time-delay model: the state moves to the listed successor of (previous state, chosen
    /// input) whose newest cell was measured; the controller knows the rest (the levels it
    /// computed and the inputs it sent).
    TimeDelay(&'a TimeDelayModel),
    /// The predictor ([`crate::synthesis::predictor`]): the measured cell must be a successor of
    /// the previous one under the input applied then; the loop keeps the inputs it sent, the node
    /// is the inner model's state (the cell with the next inputs it solves exactly), and the input
    /// it sends is the predictor's.
    Predictor {
        /// The inner model (its relation is that of (cell, applied input)).
        register: &'a ShiftRegister,
        /// The pending inputs at time 0, oldest first.
        initial_pending: &'a [InputId],
    },
}

impl Tracking<'_> {
    /// The abstract state (a node of the transition store) at an instant, from the measured cell
    /// and the previous instant's state and input; `None` if the measurement is not a listed
    /// successor (the plant left the relation).
    fn node(&self, cell: Option<CellId>, previous: Option<(CellId, InputId)>) -> Option<CellId> {
        let model = match self {
            Tracking::Cells => return cell,
            // `previous` holds the previous cell and the input applied over the last period; the
            // runner makes the node (`Runner::predictor_node`).
            Tracking::Predictor { register, .. } => {
                let cell = cell?;
                return match previous {
                    None => Some(cell),
                    Some((prev, applied)) => {
                        register.relation().post(prev, applied).contains(cell).then_some(cell)
                    }
                };
            }
            Tracking::TimeDelay(model) => model,
        };
        let cell = cell?;
        match previous {
            None => (model.newest(model.initial()) == cell).then(|| model.initial().node()),
            Some((node, input)) => model.successor(StateId::of_node(node), input, cell).map(StateId::node),
        }
    }
}

/// What the loop needs from the synthesis side.
pub struct Loop<'a> {
    /// The partition (for runtime quantization).
    pub partition: &'a Partition,
    /// The state set X.
    pub state_set: &'a BoxN,
    /// The transition system the controller was synthesized on (cells, or time-delay states).
    pub system: &'a dyn TransitionSystem,
    /// The input alphabet.
    pub inputs: &'a InputSet,
    /// The controller.
    pub controller: &'a Controller,
    /// How the abstract state follows the plant.
    pub tracking: Tracking<'a>,
}

/// What the controller does at one sampling instant.
enum Decision {
    /// Hold this input for a period.
    Apply(Vec<f64>),
    /// The run ends.
    Stop(Outcome),
}

/// The loop's state between instants.
struct Runner<'a, 'p> {
    parts: &'p Loop<'a>,
    trace: Trace,
    mode: usize,
    previous: Option<(CellId, InputId)>,
    max_steps: usize,
    limits: Limits,
    /// The newest instant and physics step, kept even when thinning drops them.
    last_step: Option<Step>,
    last_sample: Option<PlantSample>,
    /// The inputs sent and not yet applied, oldest first (the predictor's).
    pending: VecDeque<InputId>,
}

/// k·tau rounded to the nanosecond, so that 63 · 0.2 reads 12.6 rather than 12.600000000000001.
fn instant_secs(k: usize, tau_secs: f64) -> f64 {
    (k as f64 * tau_secs * 1e9).round() / 1e9
}

impl Runner<'_, '_> {
    /// Records an event: counted always, kept up to the cap (the final `Stopped` always).
    fn event(&mut self, t_secs: f64, step: usize, kind: EventKind) {
        if matches!(kind, EventKind::WaypointReached { .. }) {
            self.trace.waypoints_reached += 1;
        }
        if self.trace.events.len() < self.limits.events || matches!(kind, EventKind::Stopped { .. }) {
            self.trace.events.push(Event { t_secs, step, kind });
        } else {
            self.trace.events_dropped += 1;
        }
    }

    /// Records a sampling instant, thinned beyond the cap.
    fn push_step(&mut self, step: Step) {
        if let Some(c) = step.cell {
            self.trace.visited.insert(c);
        }
        let index = self.trace.n_steps;
        self.trace.n_steps += 1;
        self.last_step = Some(step.clone());
        let t = &mut self.trace;
        t.step_stride = trace::push_thinned(&mut t.steps, step, index, t.step_stride, self.limits.steps);
    }

    /// Records the physics steps of one period, thinned beyond the cap.
    fn push_samples(&mut self, samples: Vec<PlantSample>) {
        // Only the period's last sample can be the run's last: clone that one alone.
        self.last_sample = samples.last().cloned().or(self.last_sample.take());
        for sample in samples {
            let difference = sample
                .u_applied
                .iter()
                .zip(&sample.u_commanded)
                .map(|(a, c)| (a - c).abs())
                .fold(0.0, f64::max);
            let t = &mut self.trace;
            t.max_input_difference = t.max_input_difference.max(difference);
            let index = t.n_samples;
            t.n_samples += 1;
            t.sample_stride =
                trace::push_thinned(&mut t.samples, sample, index, t.sample_stride, self.limits.samples);
        }
    }

    /// The trace, with the newest instant and physics step kept if thinning dropped them.
    fn finish(mut self) -> Trace {
        if let Some(last) = self.last_step.take()
            && self.trace.steps.last().is_none_or(|s| s.k != last.k)
        {
            self.trace.steps.push(last);
        }
        if let Some(last) = self.last_sample.take()
            && self.trace.samples.last().is_none_or(|s| s.t_secs != last.t_secs)
        {
            self.trace.samples.push(last);
        }
        self.trace
    }

    /// Advances the modes past every waypoint the node completes (at most one pass); returns
    /// whether the last waypoint of a non-repeating sequence was reached.
    fn update_modes(&mut self, k: usize, t_secs: f64, node: CellId) -> bool {
        let controller = self.parts.controller;
        for _ in 0..controller.n_modes() {
            if controller.safety || !controller.completes(self.mode, node) {
                return false;
            }
            let waypoint = controller.stages[self.mode].label.clone();
            self.event(t_secs, k, EventKind::WaypointReached { mode: self.mode, waypoint });
            let next = self.mode + 1;
            if next < controller.n_modes() {
                self.event(t_secs, k, EventKind::ModeChange { from: self.mode, to: next });
                self.mode = next;
                continue;
            }
            self.trace.completion_secs = Some(t_secs);
            if !controller.repeat {
                return true;
            }
            // A new cycle starts; its first waypoint counts only from the next instant on (a
            // visit takes at least one step).
            self.trace.cycles += 1;
            self.event(t_secs, k, EventKind::ModeChange { from: self.mode, to: 0 });
            self.mode = 0;
            return false;
        }
        false
    }

    /// Measures, updates the mode and chooses the input of instant k (recording the step).
    fn decide(&mut self, k: usize, x: Vec<f64>) -> Decision {
        let t_secs = instant_secs(k, self.trace.tau_secs);
        if x.iter().any(|v| !v.is_finite()) {
            let (u, cell) = self.last_step.as_ref().map_or((Vec::new(), None), |s| (s.u.clone(), s.cell));
            self.event(t_secs, k, EventKind::Diverged { x, u, cell });
            return Decision::Stop(Outcome::Diverged);
        }
        let cell = self.parts.partition.cell_of(&x);
        let node = self.parts.tracking.node(cell, self.previous).map(|n| match self.parts.tracking {
            Tracking::Predictor { register, .. } => {
                predictor::node(register, n, self.pending.make_contiguous())
            }
            _ => n,
        });
        let mut step = Step {
            k,
            t_secs,
            x,
            cell,
            state: node.map(|n| n.0),
            mode: self.mode,
            input: None,
            u: Vec::new(),
            steps_to_go: None,
        };
        let stop = |runner: &mut Self, step: Step, kind: EventKind, outcome: Outcome| {
            runner.push_step(step);
            runner.event(t_secs, k, kind);
            Decision::Stop(outcome)
        };
        if !self.parts.state_set.contains(&step.x) {
            return stop(self, step, EventKind::LeftStateSet, Outcome::LeftStateSet);
        }
        let Some(node) = node else {
            // Without a node but with a cell, the time-delay model lists no such successor.
            return match cell {
                Some(_) => stop(self, step, EventKind::LeftAbstraction, Outcome::LeftAbstraction),
                None => stop(self, step, EventKind::LeftWinningDomain, Outcome::LeftWinningDomain),
            };
        };
        let finished = self.update_modes(k, t_secs, node);
        step.mode = self.mode;
        if finished {
            return stop(self, step, EventKind::SpecMet, Outcome::Met);
        }
        let controller = self.parts.controller;
        step.steps_to_go = controller.value(self.mode, node);
        let input = match self.parts.tracking {
            Tracking::Predictor { register, .. } => {
                let pending: Vec<InputId> = self.pending.iter().copied().collect();
                let measured = register.cell_of(node);
                match predictor::choose(
                    register,
                    controller,
                    self.parts.inputs,
                    measured,
                    self.mode,
                    &pending,
                ) {
                    Ok((input, worst, _)) => {
                        step.steps_to_go = worst.map(|w| w + pending.len() as u32);
                        input
                    }
                    Err(why) => {
                        let reason = why.describe();
                        return stop(self, step, EventKind::NoCommonInput { reason }, Outcome::NoCommonInput);
                    }
                }
            }
            _ => match controller.choose(self.parts.system, self.parts.inputs, self.mode, node) {
                Some((input, _)) => input,
                None => return stop(self, step, EventKind::LeftWinningDomain, Outcome::LeftWinningDomain),
            },
        };
        if k >= self.max_steps {
            // The horizon: record the instant without applying its input.
            let safe_forever = controller.safety || (controller.repeat && self.trace.cycles > 0);
            return match safe_forever {
                true => stop(self, step, EventKind::SpecMet, Outcome::Met),
                false => {
                    self.push_step(step);
                    Decision::Stop(Outcome::Horizon)
                }
            };
        }
        step.input = Some(input);
        step.u = self.parts.inputs.input(input).to_vec();
        let u = step.u.clone();
        self.push_step(step);
        // The predictor's cell moves under the input applied now, the oldest pending one.
        self.previous = Some(match self.parts.tracking {
            Tracking::Predictor { register, .. } => {
                self.pending.push_back(input);
                (register.cell_of(node), self.pending.pop_front().unwrap_or(input))
            }
            _ => (node, input),
        });
        Decision::Apply(u)
    }
}

/// Runs the closed loop until the specification is met, the state leaves the controller's domain
/// or X, the plant diverges, the horizon passes, or a stop is requested ([`crate::interrupt`],
/// polled at every sampling instant: the run ends with [`Outcome::Interrupted`] and the trace of
/// the instants before it).
pub fn run(parts: &Loop<'_>, plant: &mut dyn Plant, params: &SimParams) -> Result<Trace> {
    if !(params.tau_secs > 0.0 && params.horizon_secs >= 0.0) {
        return Err(Error::invalid("simulation", "tau_secs must be positive and horizon_secs non-negative"));
    }
    let trace = Trace::empty(plant.name(), params.tau_secs);
    let max_steps = (params.horizon_secs / params.tau_secs).round() as usize;
    let mut runner = Runner {
        parts,
        trace,
        mode: 0,
        previous: None,
        max_steps,
        limits: params.limits,
        last_step: None,
        last_sample: None,
        pending: match parts.tracking {
            Tracking::Predictor { initial_pending, .. } => initial_pending.iter().copied().collect(),
            _ => VecDeque::new(),
        },
    };
    let mut k = 0usize;
    let outcome = loop {
        if crate::interrupt::requested() {
            break Outcome::Interrupted;
        }
        let u = match runner.decide(k, plant.state()) {
            Decision::Stop(outcome) => break outcome,
            Decision::Apply(u) => u,
        };
        let mut samples = Vec::new();
        let advanced = plant.advance(&u, params.tau_secs, &mut samples);
        runner.push_samples(samples);
        if let Err(e) = advanced {
            let (t_secs, x) = match e {
                Error::Diverged { t_secs, x } => (t_secs, x),
                Error::NonFinite { x, .. } => (plant.time_secs(), x),
                other => return Err(other),
            };
            let cell = runner.last_step.as_ref().and_then(|s| s.cell);
            runner.event(t_secs, k + 1, EventKind::Diverged { x, u, cell });
            break Outcome::Diverged;
        }
        k += 1;
    };
    let t_end = runner.last_step.as_ref().map_or(0.0, |s| s.t_secs);
    runner.event(t_end, k, EventKind::Stopped { outcome });
    let mut trace = runner.finish();
    trace.outcome = outcome;
    Ok(trace)
}
