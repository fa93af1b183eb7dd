//! Figs. 3–4 and 6–7: closed-loop runs on the ODE plant from the worlds' initial states, as the
//! trajectory in the state plane (Figs. 3 and 6) and the applied input u(t) (Figs. 4 and 7).
//! Figs. 3–4 put the paper's way of control (an existential plan on the 25 cells) beside a sound
//! controller on a grid that wins the same specification; Figs. 6–7 show the plan on the refined
//! 33-state model. The trajectory is drawn at 10 ms (every tenth physics step), the input exactly
//! (it is piecewise constant).

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::Written;
use super::canvas::{self, Backend, Drawn, Figure, font, titled};
use super::plane::{self, CELL, TRAJECTORY, WAYPOINT, draw_box, draw_cells};
use super::runs::{RunData, Runs};
use crate::error::Result;
use crate::sim::EventKind;
use crate::synthesis::controller::SynthesisKind;

/// Writes Figs. 3–4 and 6–7.
pub(super) fn write(out: &Path, runs: &Runs, files: &mut Vec<Written>) -> Result<()> {
    let paper = PaperRuns { plan: &runs.paper_plan, sound: &runs.log_fine, paper_sound: &runs.paper_sound };
    canvas::write(out, &paper, files)?;
    canvas::write(out, &ZoomRun { plan: &runs.zoom_plan, sound: &runs.zoom_sound }, files)
}

/// Figs. 3–4: the plan on `paper-delay-free-plan` beside the sound controller on `arm-log-fine`.
struct PaperRuns<'a> {
    plan: &'a RunData,
    sound: &'a RunData,
    /// The sound games on the plan's 25 cells, for the words.
    paper_sound: &'a RunData,
}

impl Figure for PaperRuns<'_> {
    fn figure(&self) -> &'static str {
        "Figs. 3-4"
    }

    fn stem(&self) -> &'static str {
        "fig3-4-trajectory-input"
    }

    fn size(&self) -> (u32, u32) {
        (1600, 1440)
    }

    /// Figs. 3 and 4 of the paper: the trajectory from (-0.48, 0) and the input, for the paper's
    /// specification S = S1, S1, S2, S1, S1 with phi = 0.48.
    fn draw<DB: Backend>(&self, root: &DrawingArea<DB, Shift>) -> Drawn {
        let title = "Figs. 3–4 — trajectory and input from (−0.48, 0) for S = S1, S1, S2, S1, S1 (φ = 0.48), ODE plant";
        let left = "left: the paper's way, an existential plan on its 25 states (no guarantee); the paper reports S met in 11.8 s, which the tool cannot reproduce (THEORY.md 7.13)";
        let right = format!(
            "right: a sound controller on a finer logarithmic grid, which wins S; the sound games on the paper's 25 states: {}",
            self.paper_sound.outcome_words()
        );
        let mut lines = vec![left];
        lines.extend(self.plan.stall.as_deref());
        lines.push(&right);
        let area = titled(root, title, &lines)?;
        let (top, bottom) = area.split_vertically(840);
        let planes = top.split_evenly((1, 2));
        let inputs = bottom.split_evenly((1, 2));
        for (i, run) in [self.plan, self.sound].into_iter().enumerate() {
            state_panel(&planes[i], run)?;
            input_panel(&inputs[i], run)?;
        }
        Ok(())
    }
}

/// Figs. 6–7: the plan on the refined model `paper-zoom-plan`.
struct ZoomRun<'a> {
    plan: &'a RunData,
    /// The sound games on the same 33 cells, for the words.
    sound: &'a RunData,
}

impl Figure for ZoomRun<'_> {
    fn figure(&self) -> &'static str {
        "Figs. 6-7"
    }

    fn stem(&self) -> &'static str {
        "fig6-7-zoom-trajectory-input"
    }

    fn size(&self) -> (u32, u32) {
        (1700, 880)
    }

    /// Figs. 6 and 7 of the paper (whose captions are swapped, THEORY.md 7.13): the trajectory and
    /// the input on T_{0.2,0.2,0.3}(Σ) for the alternation S1, S2 with phi = 0.3.
    fn draw<DB: Backend>(&self, root: &DrawingArea<DB, Shift>) -> Drawn {
        let run = self.plan;
        let x0 = run.initial_state.iter().map(|v| format!("{v}")).collect::<Vec<_>>().join(", ");
        let title = format!(
            "Figs. 6–7 — trajectory and input on the refined model T_{{0.2,0.2,0.3}}(Σ) from ({x0}), S1 then S2 (φ = 0.3), ODE plant"
        );
        let line = format!(
            "the paper's way, an existential plan on the 33 states (no guarantee); the sound games on them: {}",
            self.sound.outcome_words()
        );
        let lines = [line.as_str()];
        let area = titled(root, &title, &lines)?;
        let panels = area.split_evenly((1, 2));
        state_panel(&panels[0], run)?;
        input_panel(&panels[1], run)?;
        Ok(())
    }
}

/// What drove the run, in words.
fn controller_words(run: &RunData) -> &'static str {
    match run.kind {
        SynthesisKind::Plan => "plan",
        SynthesisKind::Sound => "sound controller",
    }
}

/// The trajectory in the state plane over the partition, the waypoint regions and the sampled
/// states at k tau (Figs. 3 and 6).
fn state_panel<DB: Backend>(area: &DrawingArea<DB, Shift>, run: &RunData) -> Drawn {
    let caption = format!(
        "{} on {} ({} cells): {}",
        controller_words(run),
        run.world,
        run.partition.n_cells(),
        run.outcome_words()
    );
    let mut chart = plane::chart(area, Some(&caption), &run.state_set)?;
    let label = font(15.0).pos(Pos::new(HPos::Center, VPos::Bottom));
    // Fills first, so that no waypoint's fill covers another's label.
    for w in &run.waypoints {
        let boxes = if w.fills_hull { std::slice::from_ref(&w.hull) } else { &w.cells[..] };
        for b in boxes {
            draw_box(&mut chart, b, WAYPOINT.mix(0.35).filled())?;
        }
    }
    for w in &run.waypoints {
        if w.fills_hull {
            draw_box(&mut chart, &w.hull, WAYPOINT.stroke_width(2))?;
        }
        let top = ((w.hull.lo[0] + w.hull.hi[0]) / 2.0, w.hull.hi[1]);
        chart.draw_series(std::iter::once(Text::new(w.label.clone(), top, label.clone())))?;
    }
    // Thousands of cells: lighter lines, so that the trajectory stays readable.
    let alpha = if run.partition.n_grid_cells() > 400 { 0.35 } else { 1.0 };
    draw_cells(&mut chart, &run.partition, 1, alpha)?;
    let mut path: Vec<(f64, f64)> =
        run.trace.steps.first().map(|s| vec![(s.x[0], s.x[1])]).unwrap_or_default();
    path.extend(run.trace.samples.iter().step_by(10).map(|s| (s.x[0], s.x[1])));
    path.extend(run.trace.samples.last().map(|s| (s.x[0], s.x[1])));
    chart.draw_series(std::iter::once(PathElement::new(path, TRAJECTORY.stroke_width(2))))?;
    let sampled = run.trace.steps.iter().map(|s| Circle::new((s.x[0], s.x[1]), 2, BLACK.mix(0.6).filled()));
    chart.draw_series(sampled)?;
    if let [x1, x2, ..] = run.initial_state[..] {
        let start = EmptyElement::at((x1, x2))
            + Circle::new((0, 0), 5, BLACK.filled())
            + Text::new("x(0)", (-8, 8), font(15.0).pos(Pos::new(HPos::Right, VPos::Top)));
        chart.draw_series(std::iter::once(start))?;
    }
    Ok(())
}

/// The applied input as a step function of time, with the instants the waypoints were reached
/// (Figs. 4 and 7).
fn input_panel<DB: Backend>(area: &DrawingArea<DB, Shift>, run: &RunData) -> Drawn {
    let points = input_steps(run);
    let t_end = run.trace.samples.last().map_or(1.0, |s| s.t_secs).max(1.0);
    let caption = format!(
        "u(t) applied by the {}; dotted: waypoints reached, dashed: U = [−2.5, 2.5]",
        controller_words(run)
    );
    let mut chart = ChartBuilder::on(area)
        .caption(caption, font(17.0))
        .margin(14)
        .margin_right(24)
        .x_label_area_size(50)
        .y_label_area_size(66)
        .build_cartesian_2d(0.0..t_end, -2.8..2.8)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .light_line_style(RGBColor(235, 235, 235))
        .x_desc("t (s)")
        .y_desc("u (rad/s²)")
        .label_style(font(14.0))
        .axis_desc_style(font(16.0))
        .draw()?;
    for bound in [-2.5, 2.5] {
        chart.draw_series(DashedLineSeries::new(
            [(0.0, bound), (t_end, bound)],
            6,
            4,
            CELL.stroke_width(1),
        ))?;
    }
    let reached = run.trace.events.iter().filter(|e| matches!(e.kind, EventKind::WaypointReached { .. }));
    for e in reached {
        let line = [(e.t_secs, -2.8), (e.t_secs, 2.8)];
        chart.draw_series(DashedLineSeries::new(line, 2, 4, RGBColor(90, 90, 90).stroke_width(1)))?;
    }
    chart.draw_series(std::iter::once(PathElement::new(points, plane::ARROW.stroke_width(2))))?;
    Ok(())
}

/// The applied input's first component as the corners of a step function: a point where the
/// run starts, two where the input changes, one where it ends.
fn input_steps(run: &RunData) -> Vec<(f64, f64)> {
    let mut points: Vec<(f64, f64)> = Vec::new();
    let mut start = 0.0;
    for s in &run.trace.samples {
        let u = s.u_applied.first().copied().unwrap_or(0.0);
        match points.last() {
            None => points.push((start, u)),
            Some(&(_, last)) if last != u => points.extend([(start, last), (start, u)]),
            Some(_) => {}
        }
        start = s.t_secs;
    }
    if let Some(&(_, last)) = points.last() {
        points.push((start, last));
    }
    points
}
