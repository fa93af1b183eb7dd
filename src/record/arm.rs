//! The arm view, in metres: the static base, frame and pivot, and at each physics step the link
//! at the measured angle with the applied torque as an arrow at its tip. It draws the ODE plant
//! and the Rapier arm alike, from the angle and the input alone.

use rerun::{Arrows2D, Color, LineStrips2D, Points2D, RecordingStream};

use super::Logged;
use super::physics::{PhysicsRow, sim_time};

/// Draws the arm of length `|length_m|` through the physics rows, hanging from the pivot at angle
/// 0, or standing up from it when `length_m` is negative (the inverted arm).
pub(super) fn log(rec: &RecordingStream, rows: &[PhysicsRow], length_m: f64) -> Logged {
    let l = length_m as f32;
    log_fixtures(rec, l.abs())?;
    log_motion(rec, rows, l)
}

/// The base, a frame that fixes the view's extent whatever the angle, and the pivot.
fn log_fixtures(rec: &RecordingStream, l: f32) -> Logged {
    rec.log_static(
        "arm/base",
        &LineStrips2D::new([[[-0.3 * l, 0.0], [0.3 * l, 0.0]]])
            .with_colors([Color::from_rgb(150, 150, 150)])
            .with_radii([0.02 * l]),
    )?;
    rec.log_static(
        "arm/frame",
        &LineStrips2D::new([[
            [-1.2 * l, -1.2 * l],
            [1.2 * l, -1.2 * l],
            [1.2 * l, 1.2 * l],
            [-1.2 * l, 1.2 * l],
            [-1.2 * l, -1.2 * l],
        ]])
        .with_colors([Color::from_rgb(50, 50, 50)])
        .with_radii([0.003 * l]),
    )?;
    rec.log_static(
        "arm/pivot",
        &Points2D::new([[0.0f32, 0.0]]).with_radii([0.04 * l]).with_colors([Color::WHITE]),
    )?;
    Ok(())
}

/// The link and the torque arrow as columns on `sim_time`, with their styling logged statically.
fn log_motion(rec: &RecordingStream, rows: &[PhysicsRow], l: f32) -> Logged {
    rec.log_static(
        "arm/link",
        &LineStrips2D::update_fields()
            .with_colors([Color::from_rgb(220, 220, 220)])
            .with_radii([0.02 * l.abs()]),
    )?;
    rec.log_static("arm/torque", &Arrows2D::update_fields().with_colors([Color::from_rgb(255, 60, 200)]))?;
    // y points down in the view, so the link hangs at (L sin theta, L cos theta); with l = -L it
    // stands at (-L sin theta, -L cos theta), and the arrow below turns with it.
    let tips: Vec<[f32; 2]> =
        rows.iter().map(|r| [l * (r.state(0).sin() as f32), l * (r.state(0).cos() as f32)]).collect();
    let links: Vec<Vec<[f32; 2]>> = tips.iter().map(|t| vec![[0.0, 0.0], *t]).collect();
    rec.send_columns("arm/link", sim_time(rows), LineStrips2D::new(links).columns_of_unit_batches()?)?;
    // The applied torque (per unit inertia) as an arrow at the tip, perpendicular to the link,
    // pointing where it accelerates theta.
    let torques: Vec<[f32; 2]> = rows
        .iter()
        .map(|r| {
            let u = r.u_applied.first().copied().unwrap_or(0.0) as f32;
            let (c, sn) = (r.state(0).cos() as f32, r.state(0).sin() as f32);
            [0.15 * l * u * c, -0.15 * l * u * sn]
        })
        .collect();
    rec.send_columns(
        "arm/torque",
        sim_time(rows),
        Arrows2D::from_vectors(torques).with_origins(tips).columns_of_unit_batches()?,
    )?;
    Ok(())
}
