//! What the controller makes of the partition: the waypoint targets (the outline of each distinct
//! waypoint's cells, with its label), the cells winning in no mode, and the current mode's
//! winning domain shaded by worst-case steps to go, redrawn at every mode change. Like the cells,
//! none of it is drawn when the partition is too large. Its colours are the palette's
//! (`palette.rs`), which the legend states.

use rerun::{Points2D, RecordingStream};

use super::draw::{log_raster, set_instant, ui, union_outline};
use super::{Logged, RecordingInput, palette};
use crate::space::grid::{Cell, CellId};
use crate::synthesis::controller::{Controller, Stage, Values};

/// Draws the waypoint targets and the cells with no controller statically, and the mode domains
/// at the sampling instants where the mode changes.
pub(super) fn log(rec: &RecordingStream, input: &RecordingInput<'_>) -> Logged {
    if !input.draws_cells() {
        return Ok(());
    }
    let partition = input.over.partition();
    let cells: Vec<Cell> = partition.cell_ids().map(|id| partition.cell(id)).collect();
    let values: Vec<Vec<Option<u32>>> =
        input.controller.stages.iter().map(|s| input.cell_values(&s.value)).collect();
    let targets: Vec<Vec<bool>> = input
        .controller
        .stages
        .iter()
        // A mask as values (members 0), so that it projects onto cells like a value does.
        .map(|s| {
            input.cell_values(&Values::WinningSet(s.target.clone())).iter().map(Option::is_some).collect()
        })
        .collect();
    log_waypoints(rec, input, &targets, &cells)?;
    log_no_controller(rec, input, &values)?;
    log_mode_domains(rec, input, &values)
}

/// Waypoint targets (per stage, per cell), once per distinct waypoint (a safety controller has
/// none), all in the palette's target colour: the labels tell them apart, and one colour keeps
/// every other hue free for the current cell, the reach box and the successors (issue 28).
fn log_waypoints(
    rec: &RecordingStream,
    input: &RecordingInput<'_>,
    targets: &[Vec<bool>],
    cells: &[Cell],
) -> Logged {
    let controller: &Controller = input.controller;
    let mut labels_seen: Vec<&str> = Vec::new();
    for (stage, target) in controller.stages.iter().zip(targets) {
        if controller.safety || labels_seen.contains(&stage.label.as_str()) {
            continue;
        }
        labels_seen.push(&stage.label);
        log_waypoint(rec, input, stage, target, cells)?;
    }
    Ok(())
}

/// One waypoint's target, under `state_space/plane/waypoints/<label>`, as the outline of the
/// union of its cells (a dense target's cell outlines would fill in as a block), and its label.
fn log_waypoint(
    rec: &RecordingStream,
    input: &RecordingInput<'_>,
    stage: &Stage,
    target_cells: &[bool],
    cells: &[Cell],
) -> Logged {
    let target: Vec<&Cell> = cells.iter().filter(|c| target_cells[c.id.index()]).collect();
    let ids: Vec<CellId> = target.iter().map(|c| c.id).collect();
    let slug: String =
        stage.label.chars().map(|ch| if ch.is_ascii_alphanumeric() { ch } else { '_' }).collect();
    let colour = palette::TARGET.color();
    rec.log_static(
        format!("state_space/plane/waypoints/{slug}"),
        &union_outline(input.over.partition(), &ids)
            .with_colors([colour])
            .with_radii([ui(2.0)])
            .with_draw_order(3.0),
    )?;
    rec.log_static(
        format!("state_space/plane/waypoints/{slug}/label"),
        &Points2D::new([label_position(&target)])
            .with_colors([colour])
            .with_radii([ui(1.0)])
            .with_labels([stage.label.clone()])
            .with_show_labels(true)
            .with_draw_order(30.0),
    )?;
    Ok(())
}

/// One label per waypoint, centred in x1 over its target cells and three quarters up in x2,
/// clear of the cell-id labels at q (a batch label on the boxes would sit beside one of them).
fn label_position(target: &[&Cell]) -> [f32; 2] {
    let n_target = target.len().max(1) as f64;
    let x1 = target.iter().map(|c| c.centre()[0]).sum::<f64>() / n_target;
    let x2 = |v: &[f64]| v.get(1).copied().unwrap_or(0.0);
    let bottom = target.iter().map(|c| x2(&c.lo)).fold(f64::INFINITY, f64::min);
    let top = target.iter().map(|c| x2(&c.hi)).fold(f64::NEG_INFINITY, f64::max);
    let x2 = if top >= bottom { bottom + 0.75 * (top - bottom) } else { 0.0 };
    [x1 as f32, x2 as f32]
}

/// Cells with no controller in any mode (per stage, per cell values), as a static raster fill
/// under the shading: dense outlines would hide the cells' own grid.
fn log_no_controller(
    rec: &RecordingStream,
    input: &RecordingInput<'_>,
    values: &[Vec<Option<u32>>],
) -> Logged {
    let losing = |c: CellId| values.iter().all(|v| v[c.index()].is_none());
    let colour = palette::NO_CONTROLLER.color();
    log_raster(
        rec,
        "state_space/plane/no_controller",
        input.over.partition(),
        &|c| losing(c).then_some(colour),
        true,
        -11.0,
    )?;
    Ok(())
}

/// The current mode's winning domain as a raster, logged only where the mode changes, since a
/// raster per sampling instant would dominate the recording's size.
fn log_mode_domains(
    rec: &RecordingStream,
    input: &RecordingInput<'_>,
    values: &[Vec<Option<u32>>],
) -> Logged {
    let (controller, partition) = (input.controller, input.over.partition());
    let max_value: Vec<u32> = values.iter().map(|v| v.iter().flatten().copied().max().unwrap_or(0)).collect();
    let mut last_mode = None;
    for step in &input.trace.steps {
        if last_mode == Some(step.mode) || step.mode >= controller.n_modes() {
            continue;
        }
        set_instant(rec, step.k, step.t_secs);
        let value = &values[step.mode];
        let max = max_value[step.mode];
        log_raster(
            rec,
            "state_space/plane/controller",
            partition,
            &|c| value[c.index()].map(|v| palette::shading(v, max)),
            false,
            -10.0,
        )?;
        last_mode = Some(step.mode);
    }
    Ok(())
}
