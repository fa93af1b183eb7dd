//! The delays of eq. (21), `x1' = x2`, `x2' = -m sin x1 - l x2 + alpha x2(t - Theta) + u(t - r)`,
//! as a description: the input delay r, the gain alpha and delay Theta of the delayed state term,
//! the initial input and the initial history ξ0. The plants realise it (`plant::delays`); the
//! time-delay model abstracts it (`abstraction::time_delay`).

use crate::error::{Error, Result};

/// Two times closer than this are equal: a command issued at `t0` reaches the plant at the
/// physics step starting at `t0 + r` even when both are sums of rounded step lengths.
pub const TIME_TOLERANCE_SECS: f64 = 1e-9;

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

impl InitialHistory {
    /// Component `i` of ξ0 at `t_secs <= 0`, for a run starting at `x0`.
    pub fn component_at(&self, x0: &[f64], t_secs: f64, i: usize) -> f64 {
        match self {
            InitialHistory::Constant => x0[i],
            InitialHistory::Table { times_secs, states } => interpolate_table(times_secs, states, t_secs, i),
        }
    }

    /// The range `(min, max)` of component `i` of ξ0 over `[t0_secs, t1_secs]`, exact for the
    /// piecewise-linear table: its extremes lie at the interval's ends or at table knots inside.
    pub fn component_range(&self, x0: &[f64], t0_secs: f64, t1_secs: f64, i: usize) -> (f64, f64) {
        let mut values = vec![self.component_at(x0, t0_secs, i), self.component_at(x0, t1_secs, i)];
        if let InitialHistory::Table { times_secs, states } = self {
            for (t, x) in times_secs.iter().zip(states) {
                if *t > t0_secs && *t < t1_secs {
                    values.push(x[i]);
                }
            }
        }
        let min = values.iter().copied().fold(f64::INFINITY, f64::min);
        let max = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        (min, max)
    }
}

/// The delays of eq. (21), `x1' = x2`, `x2' = -m sin x1 - l x2 + alpha x2(t - Theta) + u(t - r)`:
/// an input delay `r` and a delayed state term `alpha x2(t - Theta)`. For a general system the
/// delayed term reads one state component `x_j` and is added to its derivative,
/// `x_j' = f_j(x, u) + alpha x_j(t - Theta)`: the world's `delays.delayed_state`, else the last
/// component (x2 for the arm).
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
    /// The component j of the delayed term, 0-based (`None`: the last).
    pub delayed_component: Option<usize>,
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
            delayed_component: None,
        }
    }

    /// The component j of the delayed term `alpha x_j(t - Theta)` for a system with `state_dim`
    /// components: the one the world names, else the last.
    pub fn component(&self, state_dim: usize) -> usize {
        self.delayed_component.unwrap_or(state_dim.saturating_sub(1))
    }

    /// The name of that component among the system's `state_names`.
    pub fn delayed_state<'a>(&self, state_names: &'a [String]) -> Option<&'a str> {
        state_names.get(self.component(state_names.len())).map(String::as_str)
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
        if self.delayed_component.is_some_and(|j| j >= x0.len()) {
            return Err(Error::invalid(
                "delays.delayed_state",
                format!("names no state component of the {} the system has", x0.len()),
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

pub(crate) fn interpolate_table(times_secs: &[f64], states: &[Vec<f64>], t_secs: f64, i: usize) -> f64 {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn history_ranges_include_table_knots() {
        let table = InitialHistory::Table {
            times_secs: vec![-0.4, -0.2, 0.0],
            states: vec![vec![0.0, 0.0], vec![0.0, 1.0], vec![0.0, 0.5]],
        };
        let x0 = [0.0, 0.5];
        assert_eq!(table.component_range(&x0, -0.4, 0.0, 1), (0.0, 1.0));
        assert_eq!(table.component_range(&x0, -0.1, 0.0, 1), (0.5, 0.75));
        assert_eq!(InitialHistory::Constant.component_range(&x0, -0.4, 0.0, 1), (0.5, 0.5));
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
}
