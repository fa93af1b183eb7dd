//! What a closed-loop run leaves behind: one [`Step`] per sampling instant, the plant's samples
//! per physics step, the events and the outcome. Recording and reporting read it afterwards.

use crate::abstraction::InputId;
use crate::plant::PlantSample;
use crate::space::grid::CellId;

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
    /// The controller's abstract state: the cell for the delay-free model, the time-delay
    /// model's state id otherwise; `None` if there is none.
    pub state: Option<u32>,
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
    /// The measured cell is not a successor the time-delay model lists for the previous state
    /// and input: the plant left the refinement relation (model mismatch).
    LeftAbstraction,
    /// The predictor (THEORY.md 9.11 (b)) found no input the delay-free controller allows at
    /// every (cell, mode) pair the plant may be in when it applies, or a pending input that may
    /// leave the domain.
    NoCommonInput {
        /// Why, in words.
        reason: String,
    },
    /// The plant's state became non-finite or left its divergence box (far outside X): where it
    /// happened (the event's time), from which cell, under which input.
    Diverged {
        /// The state there.
        x: Vec<f64>,
        /// The input applied over the period (empty if none was).
        u: Vec<f64>,
        /// The cell the period started in, if the state was in the partition.
        cell: Option<CellId>,
    },
    /// The run stopped.
    Stopped {
        /// Why.
        outcome: Outcome,
    },
}

impl EventKind {
    /// A divergence's message: the time, the cell, the input and the state.
    pub fn divergence_message(t_secs: f64, x: &[f64], u: &[f64], cell: Option<CellId>) -> String {
        let from = cell.map(|c| format!(" from cell {}", c.0)).unwrap_or_default();
        format!(
            "the plant diverged at t = {t_secs} s{from} under u = {u:?}: x = {x:?} is non-finite or far outside X"
        )
    }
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
    /// The plant left the time-delay model's relation.
    LeftAbstraction,
    /// The predictor met a predicted set with no common input (an uncertified predictor's own
    /// outcome, never a silent stop).
    NoCommonInput,
    /// The horizon passed before the last waypoint.
    Horizon,
    /// The plant diverged (non-finite state).
    Diverged,
    /// A stop was requested ([`crate::interrupt`]) before the run ended; the trace holds the
    /// instants simulated until then.
    Interrupted,
}

impl Outcome {
    /// The name in reports.
    pub fn name(self) -> &'static str {
        match self {
            Outcome::Met => "met",
            Outcome::LeftWinningDomain => "left_winning_domain",
            Outcome::LeftStateSet => "left_state_set",
            Outcome::LeftAbstraction => "left_abstraction",
            Outcome::NoCommonInput => "no_common_input",
            Outcome::Horizon => "horizon",
            Outcome::Diverged => "diverged",
            Outcome::Interrupted => "interrupted",
        }
    }
}

/// A finished run. Its lists are bounded whatever the horizon: beyond [`Limits`] the sampling
/// instants and the physics steps are thinned to every 2nd, 4th, ... entry (the first and the
/// last are always kept), and events beyond their cap are counted, not kept; the counts and
/// statistics below stay exact.
#[derive(Debug, Clone, PartialEq)]
pub struct Trace {
    /// The plant's name.
    pub plant: &'static str,
    /// Sampling period, s.
    pub tau_secs: f64,
    /// Sampling instants, in order; every `step_stride`-th one once thinned.
    pub steps: Vec<Step>,
    /// Physics steps, in order; every `sample_stride`-th one once thinned.
    pub samples: Vec<PlantSample>,
    /// Events in time order (the first ones, up to the cap, and the last).
    pub events: Vec<Event>,
    /// Sampling instants in the run.
    pub n_steps: usize,
    /// Physics steps in the run.
    pub n_samples: usize,
    /// Every `step_stride`-th instant is kept (1: all).
    pub step_stride: usize,
    /// Every `sample_stride`-th physics step is kept (1: all).
    pub sample_stride: usize,
    /// Events not kept because of the cap.
    pub events_dropped: usize,
    /// Waypoints reached (all of them, kept or not).
    pub waypoints_reached: usize,
    /// The largest |u_applied - u_commanded| over every physics step.
    pub max_input_difference: f64,
    /// Distinct cells visited at sampling instants.
    pub visited: std::collections::BTreeSet<CellId>,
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
        self.visited.len()
    }

    /// A trace with nothing in it yet.
    pub fn empty(plant: &'static str, tau_secs: f64) -> Trace {
        Trace {
            plant,
            tau_secs,
            steps: Vec::new(),
            samples: Vec::new(),
            events: Vec::new(),
            n_steps: 0,
            n_samples: 0,
            step_stride: 1,
            sample_stride: 1,
            events_dropped: 0,
            waypoints_reached: 0,
            max_input_difference: 0.0,
            visited: std::collections::BTreeSet::new(),
            outcome: Outcome::Horizon,
            completion_secs: None,
            cycles: 0,
        }
    }
}

impl Trace {
    /// Keeps at most `max_steps` sampling instants and `max_samples` physics steps (at least 2
    /// each), thinned evenly as beyond [`Limits`] (the first and the last are kept; the strides
    /// grow accordingly); the counts and statistics stay exact.
    pub fn thin(&mut self, max_steps: usize, max_samples: usize) {
        self.step_stride *= halve_until(&mut self.steps, max_steps);
        self.sample_stride *= halve_until(&mut self.samples, max_samples);
    }
}

/// Keeps every `f`-th item and the last, for the least power of two `f` that leaves at most
/// `cap` (at least 2), in one pass; returns `f`, the factor by which the spacing grew.
fn halve_until<T>(kept: &mut Vec<T>, cap: usize) -> usize {
    let (cap, n) = (cap.max(2), kept.len());
    if n <= cap {
        return 1;
    }
    // Every f-th of n items is ceil(n / f) of them; the last, if not among them, is one more.
    let kept_with = |f: usize| n.div_ceil(f) + usize::from(!(n - 1).is_multiple_of(f));
    let mut factor = 2;
    while kept_with(factor) > cap {
        factor *= 2;
    }
    let mut i = 0usize;
    kept.retain(|_| {
        i += 1;
        (i - 1).is_multiple_of(factor) || i == n
    });
    factor
}

/// How much of a run a [`Trace`] keeps.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Limits {
    /// Sampling instants kept before thinning (about 110 bytes each).
    pub steps: usize,
    /// Physics steps kept before thinning (about 130 bytes each).
    pub samples: usize,
    /// Events kept.
    pub events: usize,
}

impl Default for Limits {
    /// About 40 MB of steps, 130 MB of samples: ample for every shipped world's 60 s horizon
    /// (300 instants, 60,000 physics steps), bounded for any other.
    fn default() -> Self {
        Limits { steps: 400_000, samples: 1_000_000, events: 100_000 }
    }
}

/// Keeps every `stride`-th of the items pushed, doubling the stride (and dropping every other
/// kept item) whenever `cap` items are kept, so that what is kept stays evenly spread and below
/// `cap`. Returns the new stride.
pub(crate) fn push_thinned<T>(kept: &mut Vec<T>, item: T, index: usize, stride: usize, cap: usize) -> usize {
    if !index.is_multiple_of(stride) {
        return stride;
    }
    kept.push(item);
    if kept.len() < cap.max(2) {
        return stride;
    }
    let mut i = 0usize;
    kept.retain(|_| {
        i += 1;
        (i - 1).is_multiple_of(2)
    });
    stride * 2
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thinning_keeps_an_even_spread_below_the_cap() {
        let (mut kept, mut stride) = (Vec::new(), 1);
        for i in 0..1000 {
            stride = push_thinned(&mut kept, i, i, stride, 16);
        }
        // The stride doubles each time 16 items are kept: at i = 15, 30, 60, 120, 240, 480, 960.
        assert_eq!(stride, 128);
        assert_eq!(kept, (0..1000).step_by(128).collect::<Vec<_>>());
        let (mut all, mut stride) = (Vec::new(), 1);
        for i in 0..10 {
            stride = push_thinned(&mut all, i, i, stride, 16);
        }
        assert_eq!(all, (0..10).collect::<Vec<_>>(), "below the cap nothing is dropped");
    }

    #[test]
    fn thin_halves_until_below_the_cap_and_keeps_the_last() {
        let sample = |t: f64| crate::plant::PlantSample {
            t_secs: t,
            x: vec![t],
            u_commanded: Vec::new(),
            u_applied: Vec::new(),
            delayed_term: 0.0,
        };
        let mut trace = Trace::empty("ode", 0.2);
        trace.samples = (0..10).map(|i| sample(i as f64)).collect();
        trace.thin(4, 4);
        let kept: Vec<f64> = trace.samples.iter().map(|s| s.t_secs).collect();
        // Every 2nd and the last would be 6 items: every 4th (0, 4, 8) and the last.
        assert_eq!(kept, [0.0, 4.0, 8.0, 9.0]);
        assert_eq!(trace.sample_stride, 4);
        assert_eq!(trace.step_stride, 1, "no instants, nothing thinned");
    }
}
