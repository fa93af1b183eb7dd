//! Plants: what the closed loop drives. A plant holds a concrete state, receives the commanded
//! input at each sampling instant, and advances in physics steps, reporting every step. This file
//! owns the plant interface, the delays of eq. (21) that every plant shares (the input delay line
//! and the history buffer of the delayed state term) and the ODE plant, which integrates the model
//! the abstraction was built from by the method of steps; the Rapier arm (`arm.rs`) is the physics
//! simulation. Knows nothing about cells, abstractions or controllers.

use std::collections::VecDeque;

use crate::error::{Error, Result};
use crate::math::{BoxN, Rk4};
use crate::model::Dynamics;

/// Two times closer than this are equal: a command issued at `t0` reaches the plant at the
/// physics step starting at `t0 + r` even when both are sums of rounded step lengths.
pub const TIME_TOLERANCE_SECS: f64 = 1e-9;

/// One physics step of a plant, as recorded.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PlantSample {
    /// Time at the end of the step, s.
    pub t_secs: f64,
    /// State at `t_secs`.
    pub x: Vec<f64>,
    /// Input commanded by the controller during the step.
    pub u_commanded: Vec<f64>,
    /// Input actually applied during the step (after the input delay line).
    pub u_applied: Vec<f64>,
    /// The delayed-state term `alpha x2(t - Theta)` of eq. (21) at the start of the step, in the
    /// units of x2' (0 without delays).
    pub delayed_term: f64,
}

/// A simulated plant.
pub trait Plant {
    /// `"ode"` or `"rapier"`.
    fn name(&self) -> &'static str;

    /// Current time, s.
    fn time_secs(&self) -> f64;

    /// Current state.
    fn state(&self) -> Vec<f64>;

    /// Commands `u_commanded` now and holds it for `duration_secs`, stepping the physics; appends
    /// one sample per physics step. The input reaches the plant through the delay line. Fails with
    /// [`Error::Diverged`] if the state becomes non-finite or leaves the divergence box.
    fn advance(
        &mut self,
        u_commanded: &[f64],
        duration_secs: f64,
        samples: &mut Vec<PlantSample>,
    ) -> Result<()>;
}

/// The plants a run can drive.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlantKind {
    /// The Rapier physics simulation (`arm.rs`).
    Rapier,
    /// The model's ODE (with delays: DDE) integrated by RK4 ([`OdePlant`]).
    Ode,
}

impl PlantKind {
    /// The name in reports, equal to [`Plant::name`].
    pub fn name(self) -> &'static str {
        match self {
            PlantKind::Rapier => "rapier",
            PlantKind::Ode => "ode",
        }
    }
}

/// The number of physics steps of length about `dt_secs` in `duration_secs` (at least one).
pub fn steps_in(duration_secs: f64, dt_secs: f64) -> usize {
    ((duration_secs / dt_secs).round() as usize).max(1)
}

/// Checks the arguments of [`Plant::advance`]: an input of the plant's dimension and a positive,
/// finite duration.
pub fn check_advance(u_commanded: &[f64], input_dim: usize, duration_secs: f64) -> Result<()> {
    if u_commanded.len() != input_dim || u_commanded.iter().any(|v| !v.is_finite()) {
        return Err(Error::invalid(
            "u_commanded",
            format!("needs {input_dim} finite components, got {u_commanded:?}"),
        ));
    }
    if !(duration_secs > 0.0 && duration_secs.is_finite()) {
        return Err(Error::invalid("duration_secs", format!("must be positive, got {duration_secs}")));
    }
    Ok(())
}

/// The initial history ξ0 of eq. (21) on `[-Theta, 0]`.
#[derive(Debug, Clone, PartialEq)]
pub enum InitialHistory {
    /// The initial state held: ξ0(s) = x(0) for s <= 0.
    Constant,
    /// A piecewise-linear curve through `(times_secs[k], states[k])`, with strictly increasing
    /// times from at most `-Theta` to 0 and the last state equal to x(0).
    Table {
        /// Knot times, s (<= 0).
        times_secs: Vec<f64>,
        /// The state at each knot.
        states: Vec<Vec<f64>>,
    },
}

/// The delays of eq. (21), `x1' = x2`, `x2' = -m sin x1 - l x2 + alpha x2(t - Theta) + u(t - r)`:
/// an input delay `r` and a delayed state term `alpha x2(t - Theta)`. For a general system the
/// delayed term reads the last state component and is added to its derivative (x2 for the arm).
#[derive(Debug, Clone, PartialEq)]
pub struct Delays {
    /// r, s: the input applied at time t is the one commanded at t - r.
    pub input_delay_secs: f64,
    /// alpha, 1/s: the gain of the delayed state term.
    pub delayed_gain: f64,
    /// Theta, s: the state delay (0, or at least one physics step: the method of steps).
    pub state_delay_secs: f64,
    /// The input applied before time r.
    pub initial_input: Vec<f64>,
    /// ξ0 on `[-Theta, 0]`.
    pub initial_history: InitialHistory,
}

impl Delays {
    /// No delays: r = 0, alpha = 0, Theta = 0 (eq. (18)-(19)).
    pub fn none(input_dim: usize) -> Self {
        Delays {
            input_delay_secs: 0.0,
            delayed_gain: 0.0,
            state_delay_secs: 0.0,
            initial_input: vec![0.0; input_dim],
            initial_history: InitialHistory::Constant,
        }
    }

    /// Whether the plant is the delay-free system (r = 0 and alpha = 0).
    pub fn is_delay_free(&self) -> bool {
        self.input_delay_secs == 0.0 && self.delayed_gain == 0.0
    }

    /// The same delays with the initial history replaced by the initial state held (for runs that
    /// start from states other than the world's initial state).
    pub fn with_constant_history(&self) -> Self {
        Delays { initial_history: InitialHistory::Constant, ..self.clone() }
    }

    /// Checks the delays for a plant starting at `x0` with inputs of dimension `input_dim` and
    /// physics step `dt_secs`. Errors name the world key (`delays.state_delay_secs`, ...).
    pub fn validate(&self, x0: &[f64], input_dim: usize, dt_secs: f64) -> Result<()> {
        let r = self.input_delay_secs;
        if !(r.is_finite() && r >= 0.0) {
            return Err(Error::invalid(
                "delays.input_delay_secs",
                format!("must be non-negative and finite, got {r}"),
            ));
        }
        if !self.delayed_gain.is_finite() {
            return Err(Error::invalid(
                "delays.delayed_gain",
                format!("must be finite, got {}", self.delayed_gain),
            ));
        }
        let theta = self.state_delay_secs;
        if !(theta.is_finite() && theta >= 0.0) {
            return Err(Error::invalid(
                "delays.state_delay_secs",
                format!("must be non-negative and finite, got {theta}"),
            ));
        }
        if theta > 0.0 && theta < dt_secs * (1.0 - 1e-9) {
            return Err(Error::invalid(
                "delays.state_delay_secs",
                format!(
                    "must be 0 or at least the physics step simulation.dt_secs = {dt_secs} (the method of steps reads the delayed state from steps already taken), got {theta}"
                ),
            ));
        }
        if self.initial_input.len() != input_dim {
            return Err(Error::invalid(
                "delays.initial_input",
                format!("needs {input_dim} components (one per input), got {}", self.initial_input.len()),
            ));
        }
        if let Some(v) = self.initial_input.iter().find(|v| !v.is_finite()) {
            return Err(Error::invalid("delays.initial_input", format!("must be finite, got {v}")));
        }
        if let InitialHistory::Table { times_secs, states } = &self.initial_history {
            validate_table(times_secs, states, x0, theta)?;
        }
        Ok(())
    }
}

fn validate_table(times_secs: &[f64], states: &[Vec<f64>], x0: &[f64], theta: f64) -> Result<()> {
    let key = "delays.initial_history";
    let n = x0.len();
    if times_secs.is_empty() || times_secs.len() != states.len() {
        return Err(Error::invalid(
            key,
            format!(
                "`times_secs` and `states` need the same, non-zero number of entries, got {} and {}",
                times_secs.len(),
                states.len()
            ),
        ));
    }
    if let Some(t) = times_secs.iter().find(|t| !t.is_finite()) {
        return Err(Error::invalid(format!("{key}.times_secs"), format!("must be finite, got {t}")));
    }
    if times_secs.windows(2).any(|w| w[0] >= w[1]) {
        return Err(Error::invalid(format!("{key}.times_secs"), "must be strictly increasing"));
    }
    if let Some((k, s)) = states.iter().enumerate().find(|(_, s)| s.len() != n) {
        return Err(Error::invalid(
            format!("{key}.states[{k}]"),
            format!("needs {n} components (one per state), got {}", s.len()),
        ));
    }
    if states.iter().flatten().any(|v| !v.is_finite()) {
        return Err(Error::invalid(format!("{key}.states"), "must be finite"));
    }
    let first = times_secs[0];
    let last = times_secs[times_secs.len() - 1];
    if first > -theta + TIME_TOLERANCE_SECS || last.abs() > TIME_TOLERANCE_SECS {
        return Err(Error::invalid(
            format!("{key}.times_secs"),
            format!(
                "must cover [-Theta, 0] = [{}, 0] (delays.state_delay_secs = {theta}) and end at 0, got [{first}, {last}]",
                -theta
            ),
        ));
    }
    let end = &states[states.len() - 1];
    let gap = end.iter().zip(x0).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    if gap > 1e-9 {
        return Err(Error::invalid(
            format!("{key}.states"),
            format!("must end at the initial state spec.initial_state = {x0:?} at time 0, got {end:?}"),
        ));
    }
    Ok(())
}

/// The input delay line: FIFO of commands, each applied from `r` after it was issued. Before
/// the first command is due, the initial input is applied.
#[derive(Debug, Clone)]
pub struct DelayLine {
    delay_secs: f64,
    current: Vec<f64>,
    pending: VecDeque<(f64, Vec<f64>)>,
}

impl DelayLine {
    /// A line with delay `delay_secs` (r >= 0) that applies `initial` until the first command is due.
    pub fn new(delay_secs: f64, initial: &[f64]) -> Self {
        DelayLine { delay_secs, current: initial.to_vec(), pending: VecDeque::new() }
    }

    /// Issues `u` at time `t_secs` (times must not decrease).
    pub fn command(&mut self, t_secs: f64, u: &[f64]) {
        self.pending.push_back((t_secs, u.to_vec()));
    }

    /// The input applied at `t_secs`: the latest command issued at or before `t_secs - r` (within
    /// [`TIME_TOLERANCE_SECS`]). Query times must not decrease; commands that are superseded are
    /// dropped.
    pub fn applied_at(&mut self, t_secs: f64) -> &[f64] {
        while let Some((issued, _)) = self.pending.front() {
            if issued + self.delay_secs > t_secs + TIME_TOLERANCE_SECS {
                break;
            }
            if let Some((_, u)) = self.pending.pop_front() {
                self.current = u;
            }
        }
        &self.current
    }
}

/// The state's past at physics-step resolution: the initial history for t <= 0, then the state
/// at the end of every physics step, read with linear interpolation. Only the last `keep_secs`
/// are kept.
#[derive(Debug, Clone)]
pub struct StateHistory {
    initial: InitialHistory,
    x0: Vec<f64>,
    recorded: VecDeque<(f64, Vec<f64>)>,
    keep_secs: f64,
    pruned: bool,
}

impl StateHistory {
    /// A history starting at `(0, x0)` with the initial history before, keeping the last
    /// `keep_secs` of recorded states.
    pub fn new(initial: &InitialHistory, x0: &[f64], keep_secs: f64) -> Self {
        let mut recorded = VecDeque::new();
        recorded.push_back((0.0, x0.to_vec()));
        StateHistory { initial: initial.clone(), x0: x0.to_vec(), recorded, keep_secs, pruned: false }
    }

    /// Records the state `x` at time `t_secs` (after every recorded time).
    pub fn push(&mut self, t_secs: f64, x: &[f64]) {
        self.recorded.push_back((t_secs, x.to_vec()));
        // Keep one entry at or before the window's start so that interpolation there has two ends.
        while self.recorded.len() > 2 && self.recorded[1].0 <= t_secs - self.keep_secs {
            self.recorded.pop_front();
            self.pruned = true;
        }
    }

    /// Component `i` of the state at `t_secs`: the initial history for t <= 0, linear
    /// interpolation between recorded steps, the newest state after the newest step.
    pub fn component_at(&self, t_secs: f64, i: usize) -> f64 {
        let Some((t_first, x_first)) = self.recorded.front() else { return self.x0[i] };
        if t_secs <= *t_first {
            if self.pruned {
                return x_first[i];
            }
            return match &self.initial {
                InitialHistory::Constant => self.x0[i],
                InitialHistory::Table { times_secs, states } => {
                    interpolate_table(times_secs, states, t_secs, i)
                }
            };
        }
        let after = self.recorded.partition_point(|(t, _)| *t < t_secs);
        if after >= self.recorded.len() {
            return self.recorded.back().map_or(self.x0[i], |(_, x)| x[i]);
        }
        let (t1, x1) = &self.recorded[after];
        let (t0, x0) = &self.recorded[after - 1];
        let s = (t_secs - t0) / (t1 - t0);
        x0[i] + s * (x1[i] - x0[i])
    }
}

fn interpolate_table(times_secs: &[f64], states: &[Vec<f64>], t_secs: f64, i: usize) -> f64 {
    let after = times_secs.partition_point(|t| *t < t_secs);
    if after == 0 {
        return states[0][i];
    }
    if after >= times_secs.len() {
        return states[states.len() - 1][i];
    }
    let (t0, t1) = (times_secs[after - 1], times_secs[after]);
    let s = (t_secs - t0) / (t1 - t0);
    states[after - 1][i] + s * (states[after][i] - states[after - 1][i])
}

/// What every plant carries for eq. (21): the input delay line, the state history and the
/// divergence box. [`OdePlant`] and the Rapier arm step through it the same way: at the start of
/// each physics step, [`applied_input`](Self::applied_input) and
/// [`delayed_term`](Self::delayed_term); at its end, [`record`](Self::record).
#[derive(Debug, Clone)]
pub struct DelayState {
    line: DelayLine,
    history: StateHistory,
    gain: f64,
    state_delay_secs: f64,
    component: usize,
    divergence_box: Option<BoxN>,
}

impl DelayState {
    /// Validates `delays` for a plant at `x0` and sets up its buffers. A state outside
    /// `divergence_box` (if any) counts as diverged.
    pub fn new(
        delays: &Delays,
        x0: &[f64],
        input_dim: usize,
        dt_secs: f64,
        divergence_box: Option<BoxN>,
    ) -> Result<Self> {
        if !(dt_secs > 0.0 && dt_secs.is_finite()) {
            return Err(Error::invalid("simulation.dt_secs", format!("must be positive, got {dt_secs}")));
        }
        if x0.is_empty() || x0.iter().any(|v| !v.is_finite()) {
            return Err(Error::invalid("initial_state", format!("must be finite and non-empty, got {x0:?}")));
        }
        delays.validate(x0, input_dim, dt_secs)?;
        // Two steps beyond Theta: RK4 stages and rounded step lengths read slightly further back.
        let keep_secs = delays.state_delay_secs + 2.0 * dt_secs;
        Ok(DelayState {
            line: DelayLine::new(delays.input_delay_secs, &delays.initial_input),
            history: StateHistory::new(&delays.initial_history, x0, keep_secs),
            gain: delays.delayed_gain,
            state_delay_secs: delays.state_delay_secs,
            component: x0.len() - 1,
            divergence_box,
        })
    }

    /// Issues a command at `t_secs`.
    pub fn command(&mut self, t_secs: f64, u: &[f64]) {
        self.line.command(t_secs, u);
    }

    /// The input applied during the physics step starting at `t_secs`.
    pub fn applied_input(&mut self, t_secs: f64) -> Vec<f64> {
        self.line.applied_at(t_secs).to_vec()
    }

    /// The delayed term `alpha x2(t - Theta)` of eq. (21) at `t_secs`, with `x_now` the state at
    /// `t_secs` (used when Theta = 0). Valid for `t_secs` up to one step past the newest record.
    pub fn delayed_term(&self, t_secs: f64, x_now: &[f64]) -> f64 {
        if self.gain == 0.0 {
            return 0.0;
        }
        if self.state_delay_secs == 0.0 {
            return self.gain * x_now[self.component];
        }
        self.gain * self.history.component_at(t_secs - self.state_delay_secs, self.component)
    }

    /// The component the delayed term reads and drives (the last, x2 for the arm).
    pub fn component(&self) -> usize {
        self.component
    }

    /// Records the state at the end of a physics step; fails if it is non-finite or outside the
    /// divergence box.
    pub fn record(&mut self, t_secs: f64, x: &[f64]) -> Result<()> {
        let outside = self.divergence_box.as_ref().is_some_and(|b| !b.contains(x));
        if outside || x.iter().any(|v| !v.is_finite()) {
            return Err(Error::Diverged { t_secs, x: x.to_vec() });
        }
        self.history.push(t_secs, x);
        Ok(())
    }
}

/// The divergence box of a run on the state set X: X's centre ± 100 half-widths. A state outside
/// it is "far outside X"; the closed loop stops with the outcome `diverged`.
pub fn divergence_box(state_set: &BoxN) -> BoxN {
    const HALF_WIDTHS: f64 = 100.0;
    let centre = state_set.centre();
    let radius: Vec<f64> =
        state_set.lo.iter().zip(&state_set.hi).map(|(l, h)| HALF_WIDTHS * 0.5 * (h - l)).collect();
    BoxN::around(&centre, &radius)
}

/// The model `x' = f(x, u)` with the delays of eq. (21), integrated by RK4 at a fixed physics
/// step, independent of the abstraction's step count. The delayed term is read from the history
/// at every RK4 stage time; for Theta >= one step those times lie in the past (the method of
/// steps), so each step is an ODE with a known forcing. The applied input is the delay line's
/// value at the step's start.
pub struct OdePlant<'a> {
    dynamics: &'a dyn Dynamics,
    dt_secs: f64,
    t_secs: f64,
    x: Vec<f64>,
    rk4: Rk4,
    delays: DelayState,
}

impl<'a> OdePlant<'a> {
    /// A delay-free plant (eq. (18)-(19)) at state `x0`, time 0, with physics step `dt_secs`.
    pub fn new(dynamics: &'a dyn Dynamics, x0: &[f64], dt_secs: f64) -> Result<Self> {
        OdePlant::with_delays(dynamics, x0, dt_secs, &Delays::none(dynamics.input_dim()), None)
    }

    /// A plant with the delays of eq. (21) and an optional divergence box.
    pub fn with_delays(
        dynamics: &'a dyn Dynamics,
        x0: &[f64],
        dt_secs: f64,
        delays: &Delays,
        divergence_box: Option<BoxN>,
    ) -> Result<Self> {
        if x0.len() != dynamics.state_dim() {
            return Err(Error::invalid(
                "initial_state",
                format!("needs {} components", dynamics.state_dim()),
            ));
        }
        let delays = DelayState::new(delays, x0, dynamics.input_dim(), dt_secs, divergence_box)?;
        Ok(OdePlant { dynamics, dt_secs, t_secs: 0.0, x: x0.to_vec(), rk4: Rk4::new(x0.len()), delays })
    }
}

impl Plant for OdePlant<'_> {
    fn name(&self) -> &'static str {
        "ode"
    }

    fn time_secs(&self) -> f64 {
        self.t_secs
    }

    fn state(&self) -> Vec<f64> {
        self.x.clone()
    }

    fn advance(
        &mut self,
        u_commanded: &[f64],
        duration_secs: f64,
        samples: &mut Vec<PlantSample>,
    ) -> Result<()> {
        check_advance(u_commanded, self.dynamics.input_dim(), duration_secs)?;
        let steps = steps_in(duration_secs, self.dt_secs);
        let h = duration_secs / steps as f64;
        let start = self.t_secs;
        self.delays.command(start, u_commanded);
        let j = self.delays.component();
        for k in 1..=steps {
            let t0 = self.t_secs;
            let u_applied = self.delays.applied_input(t0);
            let delayed_term = self.delays.delayed_term(t0, &self.x);
            let dynamics = self.dynamics;
            let delays = &self.delays;
            self.rk4.step_timed(
                |t, x, dx| {
                    dynamics.rhs(x, &u_applied, dx);
                    dx[j] += delays.delayed_term(t, x);
                },
                t0,
                &mut self.x,
                h,
            );
            self.t_secs = start + k as f64 * h;
            self.delays.record(self.t_secs, &self.x)?;
            samples.push(PlantSample {
                t_secs: self.t_secs,
                x: self.x.clone(),
                u_commanded: u_commanded.to_vec(),
                u_applied,
                delayed_term,
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Arm;

    #[test]
    fn ode_plant_matches_one_long_rk4() {
        let arm = Arm::PAPER;
        let mut plant = OdePlant::new(&arm, &[-0.48, 0.0], 0.001).expect("plant");
        let mut samples = Vec::new();
        plant.advance(&[1.4], 0.2, &mut samples).expect("advance");
        assert_eq!(samples.len(), 200);
        assert!((plant.time_secs() - 0.2).abs() < 1e-12);
        let mut x = vec![-0.48, 0.0];
        Rk4::new(2).integrate(|x, dx| arm.rhs(x, &[1.4], dx), &mut x, 0.2, 2000);
        let y = plant.state();
        assert!((x[0] - y[0]).abs() < 1e-10 && (x[1] - y[1]).abs() < 1e-10);
    }

    #[test]
    fn delay_line_is_fifo_with_the_initial_input_first() {
        let mut line = DelayLine::new(0.05, &[9.0]);
        line.command(0.0, &[1.0]);
        line.command(0.02, &[2.0]);
        line.command(0.04, &[3.0]);
        assert_eq!(line.applied_at(0.0), &[9.0]);
        assert_eq!(line.applied_at(0.049), &[9.0]);
        // Sums of rounded step lengths land within the tolerance of t0 + r.
        assert_eq!(line.applied_at(0.05 - 1e-12), &[1.0]);
        assert_eq!(line.applied_at(0.069), &[1.0]);
        assert_eq!(line.applied_at(0.07), &[2.0]);
        assert_eq!(line.applied_at(1.0), &[3.0]);
    }

    #[test]
    fn delay_line_without_delay_applies_the_command_at_once() {
        let mut line = DelayLine::new(0.0, &[0.0]);
        line.command(0.2, &[1.5]);
        assert_eq!(line.applied_at(0.2), &[1.5]);
    }

    #[test]
    fn history_interpolates_and_reads_the_initial_table() {
        let table = InitialHistory::Table {
            times_secs: vec![-0.4, 0.0],
            states: vec![vec![0.0, 2.0], vec![1.0, 0.0]],
        };
        let mut h = StateHistory::new(&table, &[1.0, 0.0], 0.5);
        assert!((h.component_at(-0.2, 1) - 1.0).abs() < 1e-12);
        assert!((h.component_at(-0.4, 0) - 0.0).abs() < 1e-12);
        h.push(0.1, &[1.0, 1.0]);
        h.push(0.2, &[1.0, 3.0]);
        assert!((h.component_at(0.05, 1) - 0.5).abs() < 1e-12);
        assert!((h.component_at(0.15, 1) - 2.0).abs() < 1e-12);
        assert!((h.component_at(0.25, 1) - 3.0).abs() < 1e-12, "newest state after the newest step");
        // Pruning keeps the window [t - keep, t] readable.
        for k in 3..=20 {
            h.push(0.1 * k as f64, &[0.0, k as f64]);
        }
        assert!((h.component_at(1.55, 1) - 15.5).abs() < 1e-9);
        assert!(h.recorded.len() <= 8, "{}", h.recorded.len());
    }

    #[test]
    fn bad_delays_name_their_keys() {
        let ok =
            Delays { input_delay_secs: 0.05, delayed_gain: 0.2, state_delay_secs: 0.4, ..Delays::none(1) };
        assert!(ok.validate(&[0.0, 0.0], 1, 0.001).is_ok());
        let key = |d: Delays| match d.validate(&[0.0, 0.0], 1, 0.001) {
            Err(Error::InvalidParameter { what, .. }) => what,
            other => panic!("expected an error, got {other:?}"),
        };
        assert_eq!(key(Delays { input_delay_secs: -0.1, ..ok.clone() }), "delays.input_delay_secs");
        assert_eq!(key(Delays { state_delay_secs: 0.0005, ..ok.clone() }), "delays.state_delay_secs");
        assert_eq!(key(Delays { delayed_gain: f64::NAN, ..ok.clone() }), "delays.delayed_gain");
        assert_eq!(key(Delays { initial_input: vec![], ..ok.clone() }), "delays.initial_input");
        let short = InitialHistory::Table { times_secs: vec![-0.3, 0.0], states: vec![vec![0.0; 2]; 2] };
        assert_eq!(key(Delays { initial_history: short, ..ok.clone() }), "delays.initial_history.times_secs");
        let elsewhere =
            InitialHistory::Table { times_secs: vec![-0.4, 0.0], states: vec![vec![0.0, 1.0]; 2] };
        assert_eq!(key(Delays { initial_history: elsewhere, ..ok }), "delays.initial_history.states");
    }

    /// eq. (21) on the ODE plant: a step commanded at t0 is applied from exactly t0 + r.
    #[test]
    fn ode_plant_applies_a_step_input_r_later() {
        let arm = Arm::PAPER;
        let delays = Delays { input_delay_secs: 0.05, ..Delays::none(1) };
        let mut plant = OdePlant::with_delays(&arm, &[0.0, 0.0], 0.001, &delays, None).expect("plant");
        let mut samples = Vec::new();
        plant.advance(&[0.0], 0.2, &mut samples).expect("advance");
        plant.advance(&[1.0], 0.2, &mut samples).expect("advance");
        let first = samples.iter().position(|s| s.u_applied == [1.0]).expect("applied");
        // Sample k covers [k dt, (k + 1) dt): the step starting at 0.25 s is index 250.
        assert_eq!(first, 250);
        assert!(samples[..first].iter().all(|s| s.u_applied == [0.0]));
        assert!(samples[first..].iter().all(|s| s.u_applied == [1.0] && s.u_commanded == [1.0]));
        assert_eq!(plant.state(), samples[399].x);
        // Nothing moves before the input arrives (the arm hangs at rest).
        assert!(samples[first - 1].x.iter().all(|v| v.abs() < 1e-15));
    }

    /// With Theta = 0 the delayed term is alpha x2(t): the ODE with damping l - alpha.
    #[test]
    fn zero_state_delay_is_a_damping_change() {
        let delays = Delays { delayed_gain: 0.5, ..Delays::none(1) };
        let arm = Arm::PAPER;
        let mut plant = OdePlant::with_delays(&arm, &[0.3, 0.0], 0.001, &delays, None).expect("plant");
        plant.advance(&[0.4], 1.0, &mut Vec::new()).expect("advance");
        let mut x = vec![0.3, 0.0];
        let less_damped = Arm { m: 1.96, l: 1.0 };
        Rk4::new(2).integrate(|x, dx| less_damped.rhs(x, &[0.4], dx), &mut x, 1.0, 1000);
        let y = plant.state();
        assert!((x[0] - y[0]).abs() < 1e-12 && (x[1] - y[1]).abs() < 1e-12, "{x:?} {y:?}");
    }

    /// The method of steps against an independent fine solution: with a constant history the
    /// delayed term over [0, Theta] is alpha x2(0), a known constant, so the first Theta of the
    /// DDE is an ODE with a constant extra input.
    #[test]
    fn first_delay_interval_is_an_ode_with_the_history_as_input() {
        let (alpha, theta) = (0.3, 0.1);
        let x0 = [0.2, 0.5];
        let delays = Delays { delayed_gain: alpha, state_delay_secs: theta, ..Delays::none(1) };
        let arm = Arm::PAPER;
        let mut plant = OdePlant::with_delays(&arm, &x0, 0.001, &delays, None).expect("plant");
        let mut samples = Vec::new();
        plant.advance(&[1.0], theta, &mut samples).expect("advance");
        let mut x = x0.to_vec();
        Rk4::new(2).integrate(|x, dx| arm.rhs(x, &[1.0 + alpha * x0[1]], dx), &mut x, theta, 1000);
        let y = plant.state();
        assert!((x[0] - y[0]).abs() < 1e-12 && (x[1] - y[1]).abs() < 1e-12, "{x:?} {y:?}");
        assert!(samples.iter().all(|s| (s.delayed_term - alpha * x0[1]).abs() < 1e-15));
    }

    #[test]
    fn bad_advance_arguments_are_errors_not_panics() {
        let arm = Arm::PAPER;
        let mut plant = OdePlant::new(&arm, &[0.0, 0.0], 0.001).expect("plant");
        for (u, duration) in [(vec![], 0.2), (vec![1.0, 2.0], 0.2), (vec![f64::NAN], 0.2), (vec![1.0], 0.0)] {
            let result = plant.advance(&u, duration, &mut Vec::new());
            assert!(matches!(result, Err(Error::InvalidParameter { .. })), "{u:?} {duration}: {result:?}");
        }
    }

    #[test]
    fn diverging_plant_reports_it() {
        // alpha = 1e3 with Theta = one step: x2 grows like e^{1000 t}.
        let delays = Delays { delayed_gain: 1e3, state_delay_secs: 0.001, ..Delays::none(1) };
        let arm = Arm::PAPER;
        let bound = divergence_box(&BoxN::new(vec![-1.0, -1.0], vec![1.0, 1.0]));
        let mut plant = OdePlant::with_delays(&arm, &[0.0, 0.1], 0.001, &delays, Some(bound)).expect("plant");
        let result = plant.advance(&[0.0], 0.2, &mut Vec::new());
        assert!(matches!(result, Err(Error::Diverged { .. })), "{result:?}");
    }
}
