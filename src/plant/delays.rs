//! The delays of eq. (21) as every plant realises them: the input delay line (commands applied `r`
//! after they are issued), the state history read by the delayed term `alpha x2(t - Theta)`, and
//! the divergence box that ends a run far outside X.

use std::collections::VecDeque;

use crate::error::{Error, Result};
use crate::math::BoxN;
use crate::model::delays::TIME_TOLERANCE_SECS;
use crate::model::delays::{Delays, InitialHistory, interpolate_table};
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

/// What every plant carries for eq. (21): the input delay line, the state history and the
/// divergence box. [`OdePlant`](crate::plant::OdePlant) and the Rapier arm step through it the same way: at the start of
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
            component: delays.component(x0.len()),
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

#[cfg(test)]
mod tests {
    use super::*;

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
}
