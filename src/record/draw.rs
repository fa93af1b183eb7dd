//! The drawing helpers the layers share: state-space coordinates as Rerun's 2-D points, boxes,
//! outlines and the outline width, the rasterised map of a colour per cell, and the sampling
//! instant on both timelines. It knows the partition's geometry but no layer's colours or entity
//! paths.

use rerun::{Boxes2D, Color, RecordingStream};

use crate::math::BoxN;
use crate::space::grid::{CellId, Partition};

/// Pixels along the longer side of the rasterised controller domains.
const RASTER_PIXELS: usize = 256;

/// The (x1, x2) projection of a state, as Rerun's 2-D position (x2 = 0 for a 1-D state space).
pub(super) fn p2(x: &[f64]) -> [f32; 2] {
    [x[0] as f32, x.get(1).copied().unwrap_or(0.0) as f32]
}

/// A box as the lower corner and size that [`rerun::Boxes2D`] takes.
fn box_min_size(b: &BoxN) -> ([f32; 2], [f32; 2]) {
    let lo = p2(&b.lo);
    let hi = p2(&b.hi);
    (lo, [hi[0] - lo[0], hi[1] - lo[1]])
}

/// Boxes as one [`rerun::Boxes2D`] batch, in the given order.
pub(super) fn boxes(bs: impl IntoIterator<Item = BoxN>) -> Boxes2D {
    let (mins, sizes): (Vec<[f32; 2]>, Vec<[f32; 2]>) = bs.into_iter().map(|b| box_min_size(&b)).unzip();
    Boxes2D::from_mins_and_sizes(mins, sizes)
}

/// The width of cell outlines: a fixed share of the domain's widest side, so that outlines stay
/// thin but visible whatever the units of the state space.
pub(super) fn hairline(partition: &Partition) -> f32 {
    let domain = partition.domain();
    (0.002 * domain.hi.iter().zip(&domain.lo).map(|(h, l)| h - l).fold(0.0, f64::max)) as f32
}

/// Places what is logged next at sampling instant `k`, on both timelines.
pub(super) fn set_instant(rec: &RecordingStream, k: usize, t_secs: f64) {
    rec.set_time_sequence("step", k as i64);
    rec.set_duration_secs("sim_time", t_secs);
}

/// A box as a closed line strip.
pub(super) fn outline(b: &BoxN) -> Vec<[f32; 2]> {
    let (lo, hi) = (p2(&b.lo), p2(&b.hi));
    vec![lo, [hi[0], lo[1]], hi, [lo[0], hi[1]], lo]
}

/// A rasterised map of cell colours over the domain, placed in state-space coordinates.
pub(super) fn log_raster(
    rec: &RecordingStream,
    entity: &str,
    partition: &Partition,
    colour_of: &dyn Fn(CellId) -> Option<Color>,
    static_: bool,
) -> std::result::Result<(), rerun::RecordingStreamError> {
    let domain = partition.domain();
    let (w1, w2) = (domain.hi[0] - domain.lo[0], domain.hi[1] - domain.lo[1]);
    let (nx, ny) = if w1 >= w2 {
        (RASTER_PIXELS, ((RASTER_PIXELS as f64 * w2 / w1).round() as usize).max(1))
    } else {
        (((RASTER_PIXELS as f64 * w1 / w2).round() as usize).max(1), RASTER_PIXELS)
    };
    let (d1, d2) = (w1 / nx as f64, w2 / ny as f64);
    let mut rgba = Vec::with_capacity(nx * ny * 4);
    let mut x = domain.centre();
    for row in 0..ny {
        for col in 0..nx {
            x[0] = domain.lo[0] + (col as f64 + 0.5) * d1;
            x[1] = domain.lo[1] + (row as f64 + 0.5) * d2;
            let c = partition.cell_of(&x).and_then(colour_of).map_or([0, 0, 0, 0], |c| c.to_array());
            rgba.extend_from_slice(&c);
        }
    }
    let transform = rerun::Transform3D::from_translation_scale(
        [domain.lo[0] as f32, domain.lo[1] as f32, 0.0],
        [d1 as f32, d2 as f32, 1.0],
    );
    let image = rerun::Image::from_rgba32(rgba, [nx as u32, ny as u32]).with_draw_order(-10.0);
    if static_ {
        rec.log_static(entity, &transform)?;
        rec.log_static(entity, &image)
    } else {
        rec.log(entity, &transform)?;
        rec.log(entity, &image)
    }
}
