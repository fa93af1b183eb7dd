//! What the controller makes of the partition: the waypoint targets (one colour and one label per
//! distinct waypoint), the cells winning in no mode, and the current mode's winning domain shaded
//! by worst-case steps to go, redrawn at every mode change. Like the cells, none of it is drawn
//! when the partition is too large.

use rerun::{Color, Points2D, RecordingStream};

use super::draw::{boxes, hairline, log_raster, set_instant};
use super::{Logged, RecordingInput};
use crate::space::grid::Cell;
use crate::synthesis::controller::{Controller, Stage, Values};

const WAYPOINT_COLOURS: [(u8, u8, u8); 6] =
    [(255, 99, 71), (65, 105, 225), (255, 215, 0), (186, 85, 211), (0, 206, 209), (255, 140, 0)];

/// A colour from green (0 steps) through yellow to blue (the largest value).
fn value_colour(v: u32, max: u32, alpha: u8) -> Color {
    let t = if max == 0 { 0.0 } else { f64::from(v) / f64::from(max) };
    let (r, g, b) = if t < 0.5 {
        let s = t / 0.5;
        (40.0 + 200.0 * s, 200.0, 80.0 - 40.0 * s)
    } else {
        let s = (t - 0.5) / 0.5;
        (240.0 - 190.0 * s, 200.0 - 90.0 * s, 40.0 + 190.0 * s)
    };
    Color::from_unmultiplied_rgba(r as u8, g as u8, b as u8, alpha)
}

/// Draws the waypoint targets and the cells with no controller statically, and the mode domains
/// at the sampling instants where the mode changes.
pub(super) fn log(rec: &RecordingStream, input: &RecordingInput<'_>) -> Logged {
    if !input.draws_cells() {
        return Ok(());
    }
    let partition = input.over.partition();
    let cells: Vec<Cell> = partition.cell_ids().map(|id| partition.cell(id)).collect();
    let thin = hairline(partition);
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
    log_waypoints(rec, input.controller, &targets, &cells, thin)?;
    log_no_controller(rec, &values, &cells, thin)?;
    log_mode_domains(rec, input, &values)
}

/// Waypoint targets (per stage, per cell), one colour per distinct waypoint (a safety
/// controller has none).
fn log_waypoints(
    rec: &RecordingStream,
    controller: &Controller,
    targets: &[Vec<bool>],
    cells: &[Cell],
    thin: f32,
) -> Logged {
    let mut labels_seen: Vec<&str> = Vec::new();
    for (stage, target) in controller.stages.iter().zip(targets) {
        if controller.safety || labels_seen.contains(&stage.label.as_str()) {
            continue;
        }
        let colour = WAYPOINT_COLOURS[labels_seen.len() % WAYPOINT_COLOURS.len()];
        labels_seen.push(&stage.label);
        log_waypoint(rec, stage, target, Color::from_rgb(colour.0, colour.1, colour.2), cells, thin)?;
    }
    Ok(())
}

/// One waypoint's target cells, under `state_space/plane/waypoints/<label>`, and its label.
fn log_waypoint(
    rec: &RecordingStream,
    stage: &Stage,
    target_cells: &[bool],
    colour: Color,
    cells: &[Cell],
    thin: f32,
) -> Logged {
    let target: Vec<&Cell> = cells.iter().filter(|c| target_cells[c.id.index()]).collect();
    let slug: String =
        stage.label.chars().map(|ch| if ch.is_ascii_alphanumeric() { ch } else { '_' }).collect();
    rec.log_static(
        format!("state_space/plane/waypoints/{slug}"),
        &boxes(target.iter().map(|c| c.bounds()))
            .with_colors([colour])
            .with_radii([thin * 1.5])
            .with_draw_order(3.0),
    )?;
    rec.log_static(
        format!("state_space/plane/waypoints/{slug}/label"),
        &Points2D::new([label_position(&target)])
            .with_colors([colour])
            .with_radii([thin])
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

/// Cells with no controller in any mode (per stage, per cell values).
fn log_no_controller(
    rec: &RecordingStream,
    values: &[Vec<Option<u32>>],
    cells: &[Cell],
    thin: f32,
) -> Logged {
    let losing = cells.iter().filter(|c| values.iter().all(|v| v[c.id.index()].is_none()));
    rec.log_static(
        "state_space/plane/no_controller",
        &boxes(losing.map(|c| c.bounds()))
            .with_colors([Color::from_unmultiplied_rgba(220, 50, 50, 160)])
            .with_radii([thin])
            .with_draw_order(1.5),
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
            &|c| value[c.index()].map(|v| value_colour(v, max, 110)),
            false,
        )?;
        last_mode = Some(step.mode);
    }
    Ok(())
}
