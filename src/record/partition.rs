//! The state plane's static frame and cells: the mirror that points x2 up, the state set X and
//! the domain, the grid cells, the zoom cells and their refined parents, and each cell's q with
//! its id. It draws the partition alone; what the controller and the abstraction make of a cell
//! is drawn by their layers, on top.

use rerun::{LineStrips2D, Points2D, RecordingStream};

use super::draw::{boxes, outline, p2, ui};
use super::palette;
use super::{Logged, MAX_CELLS_LABELLED, PLANE, RecordingInput};
use crate::math::BoxN;
use crate::space::grid::{Cell, Partition};

/// Draws the frame and, if the partition is small enough, every cell; returns the cells drawn.
/// What cannot be shown becomes a note.
pub(super) fn log(
    rec: &RecordingStream,
    input: &RecordingInput<'_>,
    notes: &mut Vec<String>,
) -> Logged<usize> {
    let partition = input.over.partition();
    let n_cells = partition.n_cells();
    if partition.dim() != 2 {
        let name = |i: usize| input.state_names.get(i).map_or_else(|| format!("x{}", i + 1), String::clone);
        notes.push(format!(
            "the state space has {} dimensions; the view shows ({}, {}), the cells projected onto it",
            partition.dim(),
            name(0),
            name(1)
        ));
    }
    log_frame(rec, input.state_set, partition)?;
    if !input.draws_cells() {
        notes.push(format!(
            "the partition has {n_cells} cells, more than {}: cells, targets and domains are not drawn box by box; only outlines, the trajectory and the abstraction at the current cell are shown",
            input.max_cells_drawn
        ));
        return Ok(0);
    }
    let cells: Vec<Cell> = partition.cell_ids().map(|id| partition.cell(id)).collect();
    log_grid_cells(rec, &cells)?;
    if !partition.refined().is_empty() {
        log_zoom(rec, partition, &cells)?;
    }
    log_q(rec, &cells)?;
    Ok(n_cells)
}

/// The mirror, the state set X and the domain, drawn whatever the partition's size.
fn log_frame(rec: &RecordingStream, state_set: &BoxN, partition: &Partition) -> Logged {
    // The plane under the view's origin is mirrored so that x2 points up (a transform at the
    // origin itself would define the view's frame and have no effect).
    rec.log_static(PLANE, &rerun::Transform3D::from_scale([1.0, -1.0, 1.0]))?;
    rec.log_static(
        "state_space/plane/state_set",
        &LineStrips2D::new([outline(state_set)])
            .with_colors([palette::STATE_SET.color()])
            .with_radii([ui(1.5)]),
    )?;
    rec.log_static(
        "state_space/plane/domain",
        &LineStrips2D::new([outline(&partition.domain())])
            .with_colors([palette::DOMAIN.color()])
            .with_radii([ui(1.0)]),
    )?;
    Ok(())
}

/// A cell's hover text: its id and q, and the grid cell it refines if it is a zoom cell.
fn cell_label(c: &Cell) -> String {
    let q: Vec<String> = c.q.iter().map(|v| format!("{v}")).collect();
    match c.zoom_parent {
        None => format!("{}: q = ({})", c.id.0, q.join(", ")),
        Some(g) => format!("{}: q = ({}), zoom cell of grid cell {}", c.id.0, q.join(", "), g.0),
    }
}

/// The logarithmic (grid) cells that are not refined, faint grey, their labels shown on hover
/// only (a box's visible label would sit at its mirror image, `draw::label_points`).
fn log_grid_cells(rec: &RecordingStream, cells: &[Cell]) -> Logged {
    let grid_cells: Vec<&Cell> = cells.iter().filter(|c| c.zoom_parent.is_none()).collect();
    rec.log_static(
        "state_space/plane/partition",
        &boxes(grid_cells.iter().map(|c| c.bounds()))
            .with_colors([palette::GRID.color()])
            .with_labels(grid_cells.iter().map(|c| cell_label(c)))
            .with_show_labels(false)
            .with_radii([ui(0.5)])
            .with_draw_order(1.0),
    )?;
    Ok(())
}

/// Zoom sub-cells (eq. (13)) in their own faint colour, so that their dense outlines do not cover
/// the shading (issue 28), and each refined parent's outline, thicker and opaque, so that a
/// refined cell is never mistaken for a logarithmic one.
fn log_zoom(rec: &RecordingStream, partition: &Partition, cells: &[Cell]) -> Logged {
    let zoom_cells: Vec<&Cell> = cells.iter().filter(|c| c.zoom_parent.is_some()).collect();
    rec.log_static(
        "state_space/plane/zoom/cells",
        &boxes(zoom_cells.iter().map(|c| c.bounds()))
            .with_colors([palette::ZOOM_CELL.color()])
            .with_labels(zoom_cells.iter().map(|c| cell_label(c)))
            .with_show_labels(false)
            .with_radii([ui(0.5)])
            .with_draw_order(1.2),
    )?;
    let parents = partition.refined();
    rec.log_static(
        "state_space/plane/zoom/parents",
        &boxes(parents.iter().map(|r| partition.grid_cell_bounds(r.parent)))
            .with_colors([palette::ZOOM_PARENT.color()])
            .with_labels(parents.iter().map(|r| {
                format!(
                    "grid cell {}: zoom, Lambda delta = {}, M = {}, {} cells",
                    r.parent.0,
                    r.lambda_delta,
                    r.m_max,
                    r.n_cells()
                )
            }))
            .with_show_labels(false)
            .with_radii([ui(0.9)])
            .with_draw_order(1.3),
    )?;
    Ok(())
}

/// Small partitions show each cell's id at its q (not the centre for log cells); the boxes
/// carry "id: q = (...)" for hovering.
fn log_q(rec: &RecordingStream, cells: &[Cell]) -> Logged {
    let labelled = cells.len() <= MAX_CELLS_LABELLED;
    rec.log_static(
        "state_space/plane/q",
        &Points2D::new(cells.iter().map(|c| p2(&c.q)))
            .with_colors(cells.iter().map(|c| {
                if c.zoom_parent.is_some() { palette::ZOOM_PARENT.color() } else { palette::Q.color() }
            }))
            .with_radii([ui(if labelled { 2.0 } else { 0.8 })])
            .with_labels(cells.iter().map(|c| c.id.0.to_string()))
            .with_show_labels(labelled)
            .with_draw_order(2.0),
    )?;
    Ok(())
}
