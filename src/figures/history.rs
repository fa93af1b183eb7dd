//! Fig. 8: the zoom quantizer on the time-delay model's functional state (Section 5.1, Fig. 1):
//! the paper's state 1, the cell [-0.9, -0.6]² of the 25-state model, refined with
//! Lambda delta = 0.1 into 16 zoom cells (the lattice 0.1·Z meets [-0.9, -0.6] in 4 points per
//! axis; the paper says 25, THEORY.md 7.9), and an initial history ξ0 on [-Theta, 0] with the zoom
//! cells that cover it highlighted. The partition is built here with `Partition::refine`; the
//! history is an `InitialHistory::Table` whose knots are the arm's solution under a constant
//! input, so that x1' = x2 holds along it.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::Written;
use super::canvas::{self, Backend, Drawn, Figure, font, titled};
use super::label::{self, Clearance, Pixel, PixelBox};
use super::plane::{
    self, LABEL_MARGIN, Pixels, Plane, TRAJECTORY, ZOOM, draw_box, draw_cells, draw_states, state_labels,
};
use super::runs::PAPER_DELAY_FREE;
use crate::error::Result;
use crate::math::{BoxN, Rk4};
use crate::model::Dynamics;
use crate::plant::InitialHistory;
use crate::space::grid::{CellId, GridCell, Partition, ZoomRefinement};

/// Theta, s: the state delay of the shipped delayed worlds (`arm-log-fine-time-delay`).
const THETA_SECS: f64 = 0.2;
/// The history's oldest state ξ0(-Theta).
const START: [f64; 2] = [-0.62, -0.66];
/// The constant input the history's knots are integrated with, rad/s².
const INPUT: f64 = -2.2;
/// The knots' spacing, s.
const KNOT_SECS: f64 = 0.02;
/// Lambda delta of the refinement.
const LAMBDA_DELTA: f64 = 0.1;

/// Writes Fig. 8.
pub(super) fn write(out: &Path, files: &mut Vec<Written>) -> Result<()> {
    canvas::write(out, &HistoryData::compute()?, files)
}

/// The refined state 1 and the history over it.
struct HistoryData {
    /// The paper's 25 cells.
    base: Partition,
    /// The same with state 1 refined.
    refined: Partition,
    /// State 1's cell.
    parent: BoxN,
    /// The history ξ0 on [-Theta, 0].
    history: InitialHistory,
    /// Its knots (t, x).
    knots: Vec<(f64, [f64; 2])>,
    /// The zoom cells that ξ0 meets (sampled every millisecond).
    covering: Vec<CellId>,
}

impl HistoryData {
    /// Refines state 1 of `paper-delay-free` and samples the history over it.
    fn compute() -> Result<Self> {
        let world = PAPER_DELAY_FREE.world()?;
        let arm = world.arm()?;
        let base = world.partition.clone();
        let request = ZoomRefinement { parent: GridCell(0), lambda_delta: LAMBDA_DELTA, m_max: None };
        let refined = base.clone().refine(&[request])?;
        let parent = base.grid_cell_bounds(GridCell(0));
        let n = (THETA_SECS / KNOT_SECS).round() as usize;
        let (mut x, mut rk4) = (START.to_vec(), Rk4::new(2));
        let mut knots = vec![(-THETA_SECS, START)];
        for k in 1..=n {
            rk4.integrate(|x, dx| arm.rhs(x, &[INPUT], dx), &mut x, KNOT_SECS, 20);
            knots.push((-THETA_SECS + k as f64 * KNOT_SECS, [x[0], x[1]]));
        }
        let history = InitialHistory::Table {
            times_secs: knots.iter().map(|(t, _)| *t).collect(),
            states: knots.iter().map(|(_, x)| x.to_vec()).collect(),
        };
        let mut covering = Vec::new();
        let samples = (THETA_SECS * 1000.0).round() as usize;
        for k in 0..=samples {
            let t = -THETA_SECS * (1.0 - k as f64 / samples as f64);
            let p = [history.component_at(&x, t, 0), history.component_at(&x, t, 1)];
            covering.extend(refined.cell_of(&p));
        }
        covering.sort_unstable();
        covering.dedup();
        Ok(HistoryData { base, refined, parent, history, knots, covering })
    }

    /// The zoom cells of state 1.
    fn zoom(&self) -> Vec<CellId> {
        self.refined.refined().iter().flat_map(|r| r.cell_ids()).collect()
    }
}

impl Figure for HistoryData {
    fn figure(&self) -> &'static str {
        "Fig. 8"
    }

    fn stem(&self) -> &'static str {
        "fig8-zoom-history"
    }

    fn size(&self) -> (u32, u32) {
        (1700, 930)
    }

    /// Fig. 8 of the paper: state 1 partitioned by the zoom quantizer with Lambda delta = 0.1 and
    /// the zoom cells that cover a time-delay initial history.
    fn draw<DB: Backend>(&self, root: &DrawingArea<DB, Shift>) -> Drawn {
        let zoom = self.zoom();
        let title = format!(
            "Fig. 8 — state 1 refined by the zoom quantizer (Λδ = {LAMBDA_DELTA}) and an initial history ξ0 on [−Θ, 0], covered by {} of its {} zoom cells",
            self.covering.len(),
            zoom.len()
        );
        let lines = [
            format!(
                "state 1 = [{:.1}, {:.1}]² of the 25-state model splits into {} zoom cells: 0.1·Z meets [−0.9, −0.6] in 4 points per axis (the paper says 25, THEORY.md 7.9)",
                self.parent.lo[0],
                self.parent.hi[0],
                zoom.len()
            ),
            format!(
                "ξ0 (red): the arm's solution under u = {INPUT} rad/s² from ({}, {}) over Θ = {THETA_SECS} s, a table of {} knots (dots); cyan: the zoom cells it meets",
                START[0],
                START[1],
                self.knots.len()
            ),
        ];
        let area = titled(root, &title, &[&lines[0], &lines[1]])?;
        let panels = area.split_evenly((1, 2));
        self.overview(&panels[0])?;
        self.close_up(&panels[1], &zoom)
    }
}

impl HistoryData {
    /// The 25 states with state 1's zoom cells and the history.
    fn overview<DB: Backend>(&self, area: &DrawingArea<DB, Shift>) -> Drawn {
        let state_set = BoxN::new(vec![-1.0, -1.0], vec![1.0, 1.0]);
        let mut chart = plane::chart(area, Some("the paper's 25 states; state 1 refined"), &state_set)?;
        draw_box(&mut chart, &self.parent, ZOOM.mix(0.15).filled())?;
        draw_cells(&mut chart, &self.refined, 1, 1.0)?;
        let curve = self.curve();
        chart.draw_series(LineSeries::new(curve.clone(), TRAJECTORY.stroke_width(3)))?;
        let labels = state_labels(&chart, &self.base, self.base.cell_ids(), 16.0)?;
        draw_states(&mut chart, &self.base, &labels, (&[], BLACK.into(), 0.0), &[curve])?;
        Ok(())
    }

    /// State 1 enlarged: its zoom cells, the covering ones shaded, and the history with its knots.
    fn close_up<DB: Backend>(&self, area: &DrawingArea<DB, Shift>, zoom: &[CellId]) -> Drawn {
        let view = BoxN::new(
            self.parent.lo.iter().map(|v| v - 0.02).collect(),
            self.parent.hi.iter().map(|v| v + 0.02).collect(),
        );
        let caption = format!(
            "state 1 = [{:.1}, {:.1}]²: {} zoom cells, q = k·Λδ",
            self.parent.lo[0],
            self.parent.hi[0],
            zoom.len()
        );
        let mut chart = plane::chart(area, Some(&caption), &view)?;
        for id in &self.covering {
            draw_box(&mut chart, &self.refined.cell(*id).bounds(), RGBColor(0, 200, 220).mix(0.45).filled())?;
        }
        draw_cells(&mut chart, &self.refined, 2, 1.0)?;
        let curve = self.curve();
        chart.draw_series(LineSeries::new(curve.clone(), TRAJECTORY.stroke_width(3)))?;
        chart
            .draw_series(self.knots.iter().map(|(_, x)| Circle::new((x[0], x[1]), 4, TRAJECTORY.filled())))?;
        let labels = state_labels(&chart, &self.refined, zoom.iter().copied(), 15.0)?;
        let taken = draw_states(
            &mut chart,
            &self.refined,
            &labels,
            (&[], BLACK.into(), 0.0),
            std::slice::from_ref(&curve),
        )?;
        self.name_ends(&mut chart, &curve, &taken)
    }

    /// The history ξ0 on [-Theta, 0], sampled at 200 instants.
    fn curve(&self) -> Vec<(f64, f64)> {
        let x0 = self.knots.last().map_or(START, |(_, x)| *x);
        let steps = 200;
        (0..=steps)
            .map(|k| {
                let t = -THETA_SECS * (1.0 - k as f64 / steps as f64);
                (self.history.component_at(&x0, t, 0), self.history.component_at(&x0, t, 1))
            })
            .collect()
    }

    /// Names the history's two ends beside them, off the curve, the cell lines and the `taken`
    /// labels, inside the frame.
    fn name_ends<DB: Backend>(
        &self,
        chart: &mut Plane<'_, DB>,
        curve: &[(f64, f64)],
        taken: &[PixelBox],
    ) -> Drawn {
        let pixels = Pixels::of(chart);
        let x0 = self.knots.last().map_or(START, |(_, x)| *x);
        let style = font(16.0).pos(Pos::new(HPos::Left, VPos::Top));
        let lines: Vec<Vec<Pixel>> =
            std::iter::once(pixels.polyline(curve)).chain(self.cell_lines(&pixels)).collect();
        let mut taken = taken.to_vec();
        for (x, text) in [(START, format!("ξ0(−{THETA_SECS} s)")), (x0, "ξ0(0) = x(0)".to_string())] {
            let (w, h) = chart.plotting_area().estimate_text_size(&text, &style)?;
            let size = (f64::from(w) + 2.0 * LABEL_MARGIN, f64::from(h) + 2.0 * LABEL_MARGIN);
            let candidates = label::around_point(pixels.pixel((x[0], x[1])), size, 4.0);
            let clear = Clearance { frame: pixels.frame(), taken: &taken, hard: &lines, soft: &[] };
            let Some(at) = label::choose(&candidates, &clear) else { continue };
            taken.push(at);
            let corner = pixels.data((at.left + LABEL_MARGIN, at.top + LABEL_MARGIN));
            chart.draw_series(std::iter::once(Text::new(text, corner, style.clone())))?;
        }
        Ok(())
    }

    /// The refined partition's cell edges in pixels (labels of the ends stay off them).
    fn cell_lines(&self, pixels: &Pixels) -> Vec<Vec<Pixel>> {
        self.refined
            .cell_ids()
            .map(|id| pixels.polyline(&plane::outline(&self.refined.cell(id).bounds())))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn state_1_splits_into_16_zoom_cells_and_three_cover_the_history() {
        let data = HistoryData::compute().expect("the history figure's data");
        assert_eq!(data.parent, BoxN::new(vec![-0.9, -0.9], vec![-0.6, -0.6]));
        assert_eq!(data.refined.n_cells(), 24 + 16);
        assert_eq!(data.covering.len(), 3, "{:?}", data.covering);
        assert!(data.knots.iter().all(|(_, x)| data.parent.contains(x)));
    }
}
