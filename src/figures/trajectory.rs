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
use super::label::{self, Clearance, PixelBox};
use super::plane::{self, CELL, LABEL_MARGIN, Pixels, Plane, TRAJECTORY, WAYPOINT, draw_box, draw_cells};
use super::runs::{RunData, Runs};
use crate::error::Result;
use crate::math::BoxN;
use crate::sim::EventKind;
use crate::synthesis::controller::SynthesisKind;

/// Writes Figs. 3–4.
pub(super) fn write_paper(out: &Path, runs: &Runs, files: &mut Vec<Written>) -> Result<()> {
    let paper = PaperRuns { plan: &runs.paper_plan, sound: &runs.log_fine, paper_sound: &runs.paper_sound };
    canvas::write(out, &paper, files)
}

/// Writes Figs. 6–7.
pub(super) fn write_zoom(out: &Path, runs: &Runs, files: &mut Vec<Written>) -> Result<()> {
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
            "Figs. 6–7 — trajectory and input on the refined model (τ = 0.2 s, η = 0.2, Λδ = 0.3) from ({x0}), S1 then S2 (φ = 0.3), ODE plant"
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
/// states at k tau (Figs. 3 and 6); the labels where the trajectory does not cross them.
fn state_panel<DB: Backend>(area: &DrawingArea<DB, Shift>, run: &RunData) -> Drawn {
    let caption = format!(
        "{} on {} ({} cells): {}",
        controller_words(run),
        run.world,
        run.partition.n_cells(),
        run.outcome_words()
    );
    let mut chart = plane::chart(area, Some(&caption), &run.state_set)?;
    // Fills first, so that no waypoint's fill covers another's outline.
    for w in &run.waypoints {
        let boxes = if w.fills_hull { std::slice::from_ref(&w.hull) } else { &w.cells[..] };
        for b in boxes {
            draw_box(&mut chart, b, WAYPOINT.mix(0.35).filled())?;
        }
    }
    for w in run.waypoints.iter().filter(|w| w.fills_hull) {
        draw_box(&mut chart, &w.hull, WAYPOINT.stroke_width(2))?;
    }
    // Thousands of cells: lighter lines, so that the trajectory stays readable.
    let alpha = if run.partition.n_grid_cells() > 400 { 0.35 } else { 1.0 };
    draw_cells(&mut chart, &run.partition, 1, alpha)?;
    let path = trajectory(run);
    chart.draw_series(std::iter::once(PathElement::new(path.clone(), TRAJECTORY.stroke_width(2))))?;
    let sampled = run.trace.steps.iter().map(|s| Circle::new((s.x[0], s.x[1]), 2, BLACK.mix(0.6).filled()));
    chart.draw_series(sampled)?;
    draw_run_labels(&mut chart, run, &path)
}

/// The trajectory drawn: the first sampled state, then every tenth physics step, and the last.
fn trajectory(run: &RunData) -> Vec<(f64, f64)> {
    let mut path: Vec<(f64, f64)> =
        run.trace.steps.first().map(|s| vec![(s.x[0], s.x[1])]).unwrap_or_default();
    path.extend(run.trace.samples.iter().step_by(10).map(|s| (s.x[0], s.x[1])));
    path.extend(run.trace.samples.last().map(|s| (s.x[0], s.x[1])));
    path
}

/// The font size of the state panel's labels.
const LABEL_FONT: f64 = 15.0;

/// Draws the initial state's dot and `x(0)`, and each waypoint's label beside its region, every
/// label where the trajectory does not cross it ([`place_run_labels`]).
fn draw_run_labels<DB: Backend>(chart: &mut Plane<'_, DB>, run: &RunData, path: &[(f64, f64)]) -> Drawn {
    let pixels = Pixels::of(chart);
    let measure = |text: &str| -> Drawn<(f64, f64)> {
        let (w, h) = chart.plotting_area().estimate_text_size(text, &font(LABEL_FONT))?;
        Ok((f64::from(w), f64::from(h)))
    };
    let start = match run.initial_state[..] {
        [x1, x2, ..] => Some(((x1, x2), measure("x(0)")?)),
        _ => None,
    };
    let regions = run
        .waypoints
        .iter()
        .map(|w| Ok((w.label.clone(), w.hull.clone(), measure(&w.label)?)))
        .collect::<Drawn<Vec<_>>>()?;
    let placed = place_run_labels(&pixels, start, &regions, path);
    if let Some((x, _)) = start {
        chart.draw_series(std::iter::once(Circle::new(x, START_DOT_PX, BLACK.filled())))?;
    }
    let style = font(LABEL_FONT).pos(Pos::new(HPos::Left, VPos::Top));
    let texts = placed.into_iter().map(|(text, at)| {
        let corner = pixels.data((at.left + LABEL_MARGIN, at.top + LABEL_MARGIN));
        Text::new(text, corner, style.clone())
    });
    chart.draw_series(texts)?;
    Ok(())
}

/// Radius of the initial state's dot, pixels.
const START_DOT_PX: u32 = 5;

/// The labels of a state panel in pixels: `x(0)` beside the initial state `start` (with its
/// text's size), then each waypoint's label (with its region and its text's size) beside its
/// region, each inside the frame, off the dot, the labels before it and the other waypoints'
/// regions, and crossed by the
/// trajectory `path` (data points) as little as the candidates allow (none in the shipped
/// figures). Each box includes [`LABEL_MARGIN`].
fn place_run_labels(
    pixels: &Pixels,
    start: Option<((f64, f64), (f64, f64))>,
    regions: &[(String, BoxN, (f64, f64))],
    path: &[(f64, f64)],
) -> Vec<(String, PixelBox)> {
    let hard = [pixels.polyline(path)];
    let padded = |(w, h): (f64, f64)| (w + 2.0 * LABEL_MARGIN, h + 2.0 * LABEL_MARGIN);
    let mut taken = Vec::new();
    let mut placed = Vec::new();
    // The best candidate, or the first if none fits (then a reviewer sees it).
    let mut put = |text: &str, candidates: Vec<PixelBox>, taken: &[PixelBox]| {
        let clear = Clearance { frame: pixels.frame(), taken, hard: &hard, soft: &[] };
        let at = label::choose(&candidates, &clear).or(candidates.first().copied());
        placed.extend(at.map(|at| (text.to_string(), at)));
        at
    };
    if let Some((x, size)) = start {
        let dot = pixels.pixel(x);
        let r = f64::from(START_DOT_PX) + 1.0;
        taken.push(PixelBox::at((dot.0 - r, dot.1 - r), (2.0 * r, 2.0 * r)));
        // Below and to the left first, where the figures have always put it.
        let mut candidates = label::around_point(dot, padded(size), 3.0);
        candidates.swap(0, 3);
        let at = put("x(0)", candidates, &taken);
        taken.extend(at);
    }
    let boxes: Vec<PixelBox> = regions
        .iter()
        .map(|(_, region, _)| {
            let corners =
                [pixels.pixel((region.lo[0], region.hi[1])), pixels.pixel((region.hi[0], region.lo[1]))];
            PixelBox { left: corners[0].0, top: corners[0].1, right: corners[1].0, bottom: corners[1].1 }
        })
        .collect();
    for (i, ((text, _, size), own)) in regions.iter().zip(&boxes).enumerate() {
        // A label inside another waypoint's region would name the wrong one.
        let mut taken_here = taken.clone();
        taken_here.extend(boxes.iter().enumerate().filter(|(j, _)| *j != i).map(|(_, b)| b.grown(-1.0)));
        let at = put(text, label::around_box(own, padded(*size), 1.0), &taken_here);
        taken.extend(at);
    }
    placed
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
    let frame = [(0.0, -2.8), (t_end, -2.8), (t_end, 2.8), (0.0, 2.8), (0.0, -2.8)];
    chart.draw_series(std::iter::once(PathElement::new(frame, BLACK.stroke_width(1))))?;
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
    match &run.constant_input {
        Some(words) => draw_note(&chart, words),
        None => Ok(()),
    }
}

/// Draws `words`, wrapped, on a white plate with a grey border at the top of the chart's
/// plotting area, centred: the reason a panel looks as it does.
fn draw_note<DB: Backend, CT: CoordTranslate>(chart: &ChartContext<'_, DB, CT>, words: &str) -> Drawn {
    let area = chart.plotting_area().strip_coord_spec();
    let style = font(15.0);
    let lines = wrap(words, 84);
    let mut widths = Vec::new();
    for line in &lines {
        widths.push(area.estimate_text_size(line, &style)?.0 as i32);
    }
    let (width, line_px) = (widths.iter().copied().max().unwrap_or(0), 20);
    let (area_width, _) = area.dim_in_pixel();
    let (left, top) = ((area_width as i32 - width) / 2 - 10, 16);
    let bottom = top + 12 + line_px * lines.len() as i32;
    area.draw(&Rectangle::new([(left, top), (left + width + 20, bottom)], WHITE.filled()))?;
    area.draw(&Rectangle::new([(left, top), (left + width + 20, bottom)], CELL.stroke_width(1)))?;
    for (i, line) in lines.iter().enumerate() {
        area.draw_text(line, &style, (left + 10, top + 8 + line_px * i as i32))?;
    }
    Ok(())
}

/// `words` broken at spaces into lines of at most `width` characters (a longer word stands
/// alone).
fn wrap(words: &str, width: usize) -> Vec<String> {
    let mut lines: Vec<String> = Vec::new();
    for word in words.split(' ') {
        match lines.last_mut() {
            Some(line) if line.chars().count() + 1 + word.chars().count() <= width => {
                line.push(' ');
                line.push_str(word);
            }
            _ => lines.push(word.to_string()),
        }
    }
    lines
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::figures::runs::PAPER_ZOOM_PLAN;

    #[test]
    fn the_trajectory_crosses_no_waypoint_label_and_no_label_names_a_neighbour() {
        let run = RunData::compute(PAPER_ZOOM_PLAN).expect("the run");
        let path = trajectory(&run);
        // Fig. 6's panel as drawn (its frame in the SVG), the labels measured in its font.
        let pixels = Pixels::new(&run.state_set, (80.0, 815.0), (825.0, 111.0));
        canvas::register_fonts().expect("the fonts");
        let size = |text: &str| {
            let (w, h) = font(LABEL_FONT).font.box_size(text).expect("a text size");
            (f64::from(w), f64::from(h))
        };
        let start = Some(((run.initial_state[0], run.initial_state[1]), size("x(0)")));
        let regions: Vec<(String, BoxN, (f64, f64))> =
            run.waypoints.iter().map(|w| (w.label.clone(), w.hull.clone(), size(&w.label))).collect();
        let placed = place_run_labels(&pixels, start, &regions, &path);
        assert_eq!(placed.len(), 1 + regions.len());
        let line = pixels.polyline(&path);
        for (i, (text, at)) in placed.iter().enumerate() {
            assert!(!at.crosses(&line), "the trajectory crosses {text}");
            assert!(pixels.frame().holds(at), "{text} leaves the frame");
            assert!(placed[i + 1..].iter().all(|(_, b)| !at.overlaps(b)), "{text} overlaps a label");
        }
        for (text, at) in &placed[1..] {
            let inside = |b: &BoxN| {
                let (lo, hi) = (pixels.pixel((b.lo[0], b.hi[1])), pixels.pixel((b.hi[0], b.lo[1])));
                PixelBox { left: lo.0, top: lo.1, right: hi.0, bottom: hi.1 }.grown(-1.0).overlaps(at)
            };
            let others = regions.iter().filter(|(t, _, _)| t != text);
            assert!(others.clone().all(|(_, b, _)| !inside(b)), "{text} lies in another waypoint");
        }
    }
}
