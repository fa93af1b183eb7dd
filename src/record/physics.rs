//! The run at physics resolution, as the physics-rate layers (the signals, the state dot in the
//! plane, the arm) draw it: one row per physics step, preceded by the initial state, and the
//! `sim_time` column they are all sent on.

use rerun::TimeColumn;

use crate::plant::PlantSample;
use crate::sim::Trace;

/// One physics step as the recording draws it: the state and the inputs (every component), and
/// the delayed term.
pub(super) struct PhysicsRow {
    pub(super) t_secs: f64,
    pub(super) x: Vec<f64>,
    pub(super) u_commanded: Vec<f64>,
    pub(super) u_applied: Vec<f64>,
    pub(super) delayed_term: f64,
}

impl PhysicsRow {
    /// The initial state, then one row per physics step.
    pub(super) fn of_trace(trace: &Trace) -> Vec<PhysicsRow> {
        trace
            .steps
            .first()
            .map(|s| PhysicsRow::initial(&s.x, trace.samples.first()))
            .into_iter()
            .chain(trace.samples.iter().map(PhysicsRow::of))
            .collect()
    }

    fn of(s: &PlantSample) -> Self {
        PhysicsRow {
            t_secs: s.t_secs,
            x: s.x.clone(),
            u_commanded: s.u_commanded.clone(),
            u_applied: s.u_applied.clone(),
            delayed_term: s.delayed_term,
        }
    }

    /// The initial state at time 0, with the inputs of the first step.
    fn initial(x: &[f64], first: Option<&PlantSample>) -> Self {
        let mut row = first.map_or(
            PhysicsRow {
                t_secs: 0.0,
                x: Vec::new(),
                u_commanded: Vec::new(),
                u_applied: Vec::new(),
                delayed_term: 0.0,
            },
            PhysicsRow::of,
        );
        row.t_secs = 0.0;
        row.x = x.to_vec();
        row
    }

    /// State component `i` (0 if the state has fewer).
    pub(super) fn state(&self, i: usize) -> f64 {
        self.x.get(i).copied().unwrap_or(0.0)
    }

    /// The plane's point: (x1, x2), x2 = 0 for a one-dimensional state.
    pub(super) fn plane(&self) -> [f32; 2] {
        [self.state(0) as f32, self.state(1) as f32]
    }
}

/// The rows' times as the only time column: physics-rate data is not on the `step` timeline,
/// which counts sampling instants.
pub(super) fn sim_time(rows: &[PhysicsRow]) -> [TimeColumn; 1] {
    [TimeColumn::new_duration_secs("sim_time", rows.iter().map(|r| r.t_secs).collect::<Vec<f64>>())]
}
