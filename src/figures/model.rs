//! Figs. 2 and 5: a symbolic model drawn as the paper draws it, each state at the q of its cell,
//! numbered as the paper numbers states, with an arrow q → q' for every pair of distinct states
//! that some input joins (the self-loops are counted in the title, not drawn). The relation is the
//! tool's sound one (Metzler growth bound, SCOTS overflow), not the paper's literal eq. (10).

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::Written;
use super::canvas::{self, Backend, Drawn, Figure, titled};
use super::plane::{self, ARROW, ZOOM, draw_box, draw_cells, draw_states, state_labels};
use super::runs::{ModelData, Runs};
use crate::error::Result;
use crate::math::BoxN;
use crate::space::grid::CellId;

/// Writes Fig. 2.
pub(super) fn write_paper(out: &Path, runs: &Runs, files: &mut Vec<Written>) -> Result<()> {
    canvas::write(out, &PaperModel(&runs.paper_model), files)
}

/// Writes Fig. 5.
pub(super) fn write_zoom(out: &Path, runs: &Runs, files: &mut Vec<Written>) -> Result<()> {
    canvas::write(out, &ZoomModel(&runs.zoom_model), files)
}

/// Fig. 2: the 25-state model T_{0.2,0.2}(Σ) of `paper-delay-free` (tau = 0.2 s, eta = 0.2).
struct PaperModel<'a>(&'a ModelData);

impl Figure for PaperModel<'_> {
    fn figure(&self) -> &'static str {
        "Fig. 2"
    }

    fn stem(&self) -> &'static str {
        "fig2-model"
    }

    fn size(&self) -> (u32, u32) {
        (1100, 1180)
    }

    /// Fig. 2 of the paper: the states of T_{0.2,0.2}(Σ) and its transitions.
    fn draw<DB: Backend>(&self, root: &DrawingArea<DB, Shift>) -> Drawn {
        let m = self.0;
        let title = format!(
            "Fig. 2 — the symbolic model T(Σ) for τ = 0.2 s, η = 0.2: {} states and their transitions",
            m.partition.n_cells()
        );
        let counts = format!(
            "{} (sound): {} transitions over {} admissible (state, input) pairs; {} arrows q → q′, one per pair of distinct states some input joins",
            m.world,
            m.transitions,
            m.admissible_pairs,
            m.edges.len()
        );
        let legend = format!(
            "{} pairs with a self-loop, not drawn · dot: q of a state, numbered as in the paper (state k = cell id k − 1, x1 slowest) · frame: X = [−1, 1]²",
            m.self_loop_pairs
        );
        let area = titled(root, &title, &[&counts, &legend])?;
        let mut chart = plane::chart(&area, None, &m.state_set)?;
        draw_box(&mut chart, &m.state_set, BLACK.stroke_width(1))?;
        draw_cells(&mut chart, &m.partition, 1, 1.0)?;
        let labels = state_labels(&chart, &m.partition, m.partition.cell_ids(), 16.0)?;
        draw_states(
            &mut chart,
            &m.partition,
            &labels,
            (&m.edges, ARROW.mix(0.4).stroke_width(1), 0.03),
            &[],
        )?;
        Ok(())
    }
}

/// Fig. 5: the refined model T_{0.2,0.2,0.3}(Σ) of `paper-zoom`, state 13 split into 9 zoom cells.
struct ZoomModel<'a>(&'a ModelData);

impl ZoomModel<'_> {
    /// The zoom cells, and the refined grid cell's box.
    fn zoom(&self) -> (Vec<CellId>, BoxN) {
        let p = &self.0.partition;
        let ids: Vec<CellId> = p.refined().iter().flat_map(|r| r.cell_ids()).collect();
        let parent = p.refined().first().map_or_else(|| p.domain(), |r| p.grid_cell_bounds(r.parent));
        (ids, parent)
    }
}

impl Figure for ZoomModel<'_> {
    fn figure(&self) -> &'static str {
        "Fig. 5"
    }

    fn stem(&self) -> &'static str {
        "fig5-zoom-model"
    }

    fn size(&self) -> (u32, u32) {
        (1600, 880)
    }

    /// Fig. 5 of the paper: state 13 partitioned by the zoom quantizer with Lambda delta = 0.3, and
    /// the transitions among its 9 cells; beside it the whole refined model.
    fn draw<DB: Backend>(&self, root: &DrawingArea<DB, Shift>) -> Drawn {
        let m = self.0;
        let (zoom, parent) = self.zoom();
        let inner: Vec<(CellId, CellId)> =
            m.edges.iter().copied().filter(|(a, b)| zoom.contains(a) && zoom.contains(b)).collect();
        let title = format!(
            "Fig. 5 — state 13 refined by the zoom quantizer: the model T(Σ) for τ = 0.2 s, η = 0.2, Λδ = 0.3 has {} + {} = {} states",
            m.partition.n_cells() - zoom.len(),
            zoom.len(),
            m.partition.n_cells()
        );
        let counts = format!(
            "{} (sound): {} transitions over {} admissible pairs, {} of them with a self-loop (not drawn); zoom cells 13.1–13.9 numbered x1 slowest (cell ids {}–{})",
            m.world,
            m.transitions,
            m.admissible_pairs,
            m.self_loop_pairs,
            zoom.first().map_or(0, |c| c.0),
            zoom.last().map_or(0, |c| c.0)
        );
        let area = titled(root, &title, &[&counts])?;
        let panels = area.split_evenly((1, 2));
        let whole = format!("the refined model: {} arrows between distinct states", m.edges.len());
        let mut left = plane::chart(&panels[0], Some(&whole), &m.state_set)?;
        for id in &zoom {
            draw_box(&mut left, &m.partition.cell(*id).bounds(), ZOOM.mix(0.12).filled())?;
        }
        draw_cells(&mut left, &m.partition, 1, 1.0)?;
        // Opaque and light: 270 arrows blended would make the PNG large without reading better.
        draw_box(&mut left, &parent, ZOOM.stroke_width(2))?;
        let grid_ids = m.partition.cell_ids().filter(|c| !zoom.contains(c));
        let mut labels = state_labels(&left, &m.partition, grid_ids, 15.0)?;
        labels.extend(state_labels(&left, &m.partition, zoom.iter().copied(), 12.0)?);
        let light = RGBColor(165, 185, 232).stroke_width(1);
        draw_states(&mut left, &m.partition, &labels, (&m.edges, light, 0.03), &[])?;

        let caption = format!(
            "state 13 = [{:.1}, {:.1}]²: its {} zoom cells and the {} arrows among them",
            parent.lo[0],
            parent.hi[0],
            zoom.len(),
            inner.len()
        );
        let view = BoxN::new(
            parent.lo.iter().map(|v| v - 0.05).collect(),
            parent.hi.iter().map(|v| v + 0.05).collect(),
        );
        let mut right = plane::chart(&panels[1], Some(&caption), &view)?;
        draw_cells(&mut right, &m.partition, 2, 1.0)?;
        let labels = state_labels(&right, &m.partition, zoom.iter().copied(), 16.0)?;
        draw_states(&mut right, &m.partition, &labels, (&inner, ARROW.stroke_width(2), 0.018), &[])?;
        Ok(())
    }
}
