//! The state plane's static frame and cells: the mirror that points x2 up, the state set X and
//! the domain, the grid cells, the zoom cells and their refined parents, and each cell's q with
//! its id. It draws the partition alone; what the controller and the abstraction make of a cell
//! is drawn by their layers, on top.

use rerun::{Color, LineStrips2D, Points2D, RecordingStream};

use super::draw::{boxes, hairline, outline, p2};
use super::{Logged, MAX_CELLS_LABELLED, PLANE, RecordingInput};
use crate::math::BoxN;
use crate::space::grid::{Cell, Partition};

/// The colour of refined grid cells' outlines and of zoom cells' q (the zoom cells themselves are
/// drawn darker).
fn zoom_colour() -> Color {
    Color::from_rgb(150, 230, 70)
}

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
        notes.push(format!("the state space has {} dimensions; the view shows (x1, x2)", partition.dim()));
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
    let thin = hairline(partition);
    log_grid_cells(rec, &cells, thin)?;
    if !partition.refined().is_empty() {
        log_zoom(rec, partition, &cells, thin)?;
    }
    log_q(rec, &cells, thin)?;
    Ok(n_cells)
}

/// The mirror, the state set X and the domain, drawn whatever the partition's size.
fn log_frame(rec: &RecordingStream, state_set: &BoxN, partition: &Partition) -> Logged {
    // The plane under the view's origin is mirrored so that x2 points up (a transform at the
    // origin itself would define the view's frame and have no effect).
    rec.log_static(PLANE, &rerun::Transform3D::from_scale([1.0, -1.0, 1.0]))?;
    rec.log_static(
        "state_space/plane/state_set",
        &LineStrips2D::new([outline(state_set)]).with_colors([Color::WHITE]).with_radii([0.006]),
    )?;
    rec.log_static(
        "state_space/plane/domain",
        &LineStrips2D::new([outline(&partition.domain())])
            .with_colors([Color::from_rgb(0, 200, 220)])
            .with_radii([0.004]),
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

/// The logarithmic (grid) cells that are not refined, grey.
fn log_grid_cells(rec: &RecordingStream, cells: &[Cell], thin: f32) -> Logged {
    let grid_cells: Vec<&Cell> = cells.iter().filter(|c| c.zoom_parent.is_none()).collect();
    rec.log_static(
        "state_space/plane/partition",
        &boxes(grid_cells.iter().map(|c| c.bounds()))
            .with_colors([Color::from_rgb(110, 110, 130)])
            .with_labels(grid_cells.iter().map(|c| cell_label(c)))
            .with_show_labels(false)
            .with_radii([thin])
            .with_draw_order(1.0),
    )?;
    Ok(())
}

/// Zoom sub-cells (eq. (13)) in their own colour, and each refined parent's outline, thicker,
/// so that a refined cell is never mistaken for a logarithmic one.
fn log_zoom(rec: &RecordingStream, partition: &Partition, cells: &[Cell], thin: f32) -> Logged {
    let zoom_cells: Vec<&Cell> = cells.iter().filter(|c| c.zoom_parent.is_some()).collect();
    rec.log_static(
        "state_space/plane/zoom/cells",
        &boxes(zoom_cells.iter().map(|c| c.bounds()))
            .with_colors([Color::from_rgb(80, 150, 55)])
            .with_labels(zoom_cells.iter().map(|c| cell_label(c)))
            .with_show_labels(false)
            .with_radii([thin * 0.75])
            .with_draw_order(1.2),
    )?;
    let parents = partition.refined();
    rec.log_static(
        "state_space/plane/zoom/parents",
        &boxes(parents.iter().map(|r| partition.grid_cell_bounds(r.parent)))
            .with_colors([zoom_colour()])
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
            .with_radii([thin * 1.5])
            .with_draw_order(1.3),
    )?;
    Ok(())
}

/// Small partitions show each cell's id at its q (not the centre for log cells); the boxes
/// carry "id: q = (...)" for hovering.
fn log_q(rec: &RecordingStream, cells: &[Cell], thin: f32) -> Logged {
    rec.log_static(
        "state_space/plane/q",
        &Points2D::new(cells.iter().map(|c| p2(&c.q)))
            .with_colors(cells.iter().map(|c| {
                if c.zoom_parent.is_some() { zoom_colour() } else { Color::from_rgb(170, 170, 190) }
            }))
            .with_radii([thin * 1.5])
            .with_labels(cells.iter().map(|c| c.id.0.to_string()))
            .with_show_labels(cells.len() <= MAX_CELLS_LABELLED)
            .with_draw_order(2.0),
    )?;
    Ok(())
}
