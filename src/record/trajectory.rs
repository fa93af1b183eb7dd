//! The run in the state plane: the sampled states as dots and the concrete path between them as
//! a line, growing at each sampling instant, and the state at every physics step as a red dot on
//! `sim_time`.

use rerun::{LineStrips2D, Points2D, RecordingStream};

use super::draw::{p2, set_instant};
use super::physics::{PhysicsRow, sim_time};
use super::{Logged, MAX_TRAJECTORY_UPDATES, palette};
use crate::sim::Trace;

/// Points per sampling period of the drawn concrete path.
const PATH_POINTS_PER_PERIOD: usize = 10;

/// The drawn path and the drawn sampled states have at most this many points each.
const MAX_PATH_POINTS: usize = 5_000;

/// Draws the trajectory and the sampled states at the sampling instants, then the state at
/// every physics row.
pub(super) fn log(rec: &RecordingStream, trace: &Trace, rows: &[PhysicsRow]) -> Logged {
    log_instants(rec, trace)?;
    log_state(rec, rows)
}

/// The trajectory and the sampled states, re-sent at the sampling instants.
fn log_instants(rec: &RecordingStream, trace: &Trace) -> Logged {
    let mut path_points: Vec<[f32; 2]> = Vec::new();
    let trajectory_stride = trace.steps.len().div_ceil(MAX_TRAJECTORY_UPDATES).max(1);
    // The concrete path at physics resolution, thinned to about PATH_POINTS_PER_PERIOD points per
    // sampling period, so the line shows how the state moves between sampling instants, and to
    // at most MAX_PATH_POINTS in all, so that a long run's line stays small.
    let per_period = (trace.samples.len() / trace.steps.len().max(1)).max(1);
    let thin_every =
        (per_period / PATH_POINTS_PER_PERIOD).max(trace.samples.len().div_ceil(MAX_PATH_POINTS)).max(1);
    let sample_every = trace.steps.len().div_ceil(MAX_PATH_POINTS).max(1);
    let mut fine_path: Vec<[f32; 2]> = Vec::new();
    let mut fine_cursor = 0usize;
    for (i, step) in trace.steps.iter().enumerate() {
        let last = i + 1 == trace.steps.len();
        if i % sample_every == 0 || last {
            path_points.push(p2(&step.x));
        }
        while fine_cursor < trace.samples.len() && trace.samples[fine_cursor].t_secs <= step.t_secs + 1e-9 {
            if fine_cursor % thin_every == thin_every - 1 {
                fine_path.push(p2(&trace.samples[fine_cursor].x));
            }
            fine_cursor += 1;
        }
        if fine_path.is_empty() {
            fine_path.push(p2(&step.x));
        }
        // The growing line is re-sent whole, so long runs send it at most MAX_TRAJECTORY_UPDATES
        // times (and always at the last instant) to keep the recording linear in the run.
        if i % trajectory_stride == 0 || last {
            set_instant(rec, step.k, step.t_secs);
            let mut line = fine_path.clone();
            line.push(p2(&step.x));
            log_path(rec, line, &path_points)?;
        }
    }
    Ok(())
}

/// The path so far and the sampled states so far.
fn log_path(rec: &RecordingStream, line: Vec<[f32; 2]>, samples: &[[f32; 2]]) -> Logged {
    rec.log(
        "state_space/plane/trajectory",
        &LineStrips2D::new([line])
            .with_colors([palette::TRAJECTORY.color()])
            .with_radii([0.004])
            .with_draw_order(20.0),
    )?;
    rec.log(
        "state_space/plane/samples",
        &Points2D::new(samples.to_vec())
            .with_colors([palette::TRAJECTORY.color()])
            .with_radii([0.008])
            .with_draw_order(21.0),
    )?;
    Ok(())
}

/// The state at physics resolution. Columns need one value per row, so the constant styling is
/// logged once, statically.
fn log_state(rec: &RecordingStream, rows: &[PhysicsRow]) -> Logged {
    rec.log_static(
        "state_space/plane/state",
        &Points2D::update_fields().with_colors([palette::STATE.color()]).with_radii([0.012]),
    )?;
    let state_points: Vec<[f32; 2]> = rows.iter().map(PhysicsRow::plane).collect();
    rec.send_columns(
        "state_space/plane/state",
        sim_time(rows),
        Points2D::new(state_points).columns_of_unit_batches()?,
    )?;
    Ok(())
}
