//! The run at physics resolution, as the physics-rate layers (the signals, the state dot in the
//! plane, the arm) draw it: one row per physics step, preceded by the initial state, and the
//! `sim_time` column they are all sent on.

use rerun::TimeColumn;

use crate::plant::PlantSample;
use crate::sim::Trace;

/// One physics step as the recording draws it.
pub(super) struct PhysicsRow {
    pub(super) t_secs: f64,
    pub(super) x1: f64,
    pub(super) x2: f64,
    pub(super) u_commanded: f64,
    pub(super) u_applied: f64,
    pub(super) delayed_term: f64,
}

impl PhysicsRow {
    /// The rows of a run: the initial state at t = 0, then every physics step. The row at t = 0
    /// takes the inputs of the first physics step, the inputs acting from t = 0.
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
            x1: s.x[0],
            x2: s.x.get(1).copied().unwrap_or(0.0),
            u_commanded: s.u_commanded.first().copied().unwrap_or(0.0),
            u_applied: s.u_applied.first().copied().unwrap_or(0.0),
            delayed_term: s.delayed_term,
        }
    }

    fn initial(x: &[f64], first: Option<&PlantSample>) -> Self {
        let mut row = first.map_or(
            PhysicsRow { t_secs: 0.0, x1: 0.0, x2: 0.0, u_commanded: 0.0, u_applied: 0.0, delayed_term: 0.0 },
            PhysicsRow::of,
        );
        row.t_secs = 0.0;
        row.x1 = x[0];
        row.x2 = x.get(1).copied().unwrap_or(0.0);
        row
    }
}

/// The rows' times as the only time column: physics-rate data is not on the `step` timeline,
/// which counts sampling instants.
pub(super) fn sim_time(rows: &[PhysicsRow]) -> [TimeColumn; 1] {
    [TimeColumn::new_duration_secs("sim_time", rows.iter().map(|r| r.t_secs).collect::<Vec<f64>>())]
}
