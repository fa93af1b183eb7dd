//! The time-delay model at work: at each sampling instant, the knots the controller's state
//! stands for (the newest knot's cell, and for each older knot the band of the delayed component
//! its history levels allow), the sampled states at those knots, and the pending inputs (sent,
//! not yet applied) as signals. Nothing is drawn for a delay-free controller.

use rerun::{Color, LineStrips2D, Points2D, RecordingStream, Scalars};

use super::draw::{boxes, p2, set_instant};
use super::signals::series;
use super::{Logged, RecordingInput};
use crate::abstraction::time_delay::spline::Hats;
use crate::abstraction::time_delay::state::StateId;

const KNOTS: &str = "state_space/plane/knots";

/// Logs the knots and the pending inputs of every sampling instant.
pub(super) fn log(rec: &RecordingStream, input: &RecordingInput<'_>) -> Logged {
    let Some(model) = input.time_delay else { return Ok(()) };
    let n_pending = model.steps().n_pending;
    for j in 1..=n_pending {
        rec.log_static(
            format!("signals/controller/pending/{j}"),
            &series(&format!("pending input {j} (oldest first)"), (255, 120, 60)),
        )?;
    }
    let steps = &input.trace.steps;
    let n_segments = model.steps().n_segments;
    for step in steps {
        set_instant(rec, step.k, step.t_secs);
        let Some(state) = step.state.map(StateId) else {
            rec.log(format!("{KNOTS}/bands"), &rerun::Clear::flat())?;
            rec.log(format!("{KNOTS}/samples"), &rerun::Clear::flat())?;
            continue;
        };
        let knots = model.knot_boxes(state, input.over.partition());
        let older = &knots[..knots.len() - 1];
        rec.log(
            format!("{KNOTS}/bands"),
            &boxes(older.iter().cloned())
                .with_colors([Color::from_unmultiplied_rgba(0, 200, 255, 90)])
                .with_radii([0.003])
                .with_labels((0..older.len()).map(|j| format!("knot t - {} tau", n_segments - j)))
                .with_draw_order(12.0),
        )?;
        // The sampled states at the knot times t - Theta + j tau that the run has reached.
        // Looked up by instant, since a long run's trace keeps only every few instants.
        let knot_states: Vec<&[f64]> = (0..=n_segments)
            .filter_map(|j| step.k.checked_sub(n_segments - j))
            .filter_map(|k| steps.binary_search_by_key(&k, |s| s.k).ok())
            .map(|i| steps[i].x.as_slice())
            .collect();
        rec.log(
            format!("{KNOTS}/samples"),
            &Points2D::new(knot_states.iter().map(|x| p2(x)))
                .with_colors([Color::from_rgb(0, 200, 255)])
                .with_radii([0.012])
                .with_draw_order(22.0),
        )?;
        rec.log(format!("{KNOTS}/spline"), &spline(&knot_states))?;
        for (j, u) in model.state(state).pending.iter().enumerate() {
            let value = input.over.inputs().input(*u).first().copied().unwrap_or(0.0);
            rec.log(format!("signals/controller/pending/{}", j + 1), &Scalars::single(value))?;
        }
    }
    Ok(())
}

/// The paper's spline through the sampled knots (eq. (16), the hat functions of THEORY.md 7.10):
/// `Σ_j x(t_j) s_j`, drawn at ten points per segment.
fn spline(knots: &[&[f64]]) -> LineStrips2D {
    let hats = Hats { start_secs: 0.0, spacing_secs: 1.0, n_knots: knots.len().max(1) };
    let component =
        |i: usize| -> Vec<f64> { knots.iter().map(|x| x.get(i).copied().unwrap_or(0.0)).collect() };
    let (x1, x2) = (component(0), component(1));
    let n = 10 * knots.len().saturating_sub(1);
    let points: Vec<[f32; 2]> = (0..=n)
        .filter(|_| !knots.is_empty())
        .map(|k| {
            let t = k as f64 / 10.0;
            [hats.interpolate(&x1, t) as f32, hats.interpolate(&x2, t) as f32]
        })
        .collect();
    LineStrips2D::new([points])
        .with_colors([Color::from_unmultiplied_rgba(0, 200, 255, 160)])
        .with_radii([0.003])
}
