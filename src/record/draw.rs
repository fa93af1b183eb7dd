//! The drawing helpers the layers share: state-space coordinates as Rerun's 2-D points, boxes,
//! labels for boxes, outlines (of a box, and of a union of cells) and widths in the viewer's points, the
//! rasterised map of a colour per cell, and the sampling instant on both timelines. It knows the
//! partition's geometry but no layer's colours or entity paths.

use rerun::{Boxes2D, Color, LineStrips2D, Points2D, RecordingStream};

use crate::math::BoxN;
use crate::space::grid::{CellId, Partition};

/// Pixels along the longer side of the rasterised controller domains.
const RASTER_PIXELS: usize = 256;

/// The (x1, x2) projection of a state, as Rerun's 2-D position (x2 = 0 for a 1-D state space).
pub(super) fn p2(x: &[f64]) -> [f32; 2] {
    [x[0] as f32, x.get(1).copied().unwrap_or(0.0) as f32]
}

/// Half the height of the band a one-dimensional state space is drawn on, around x2 = 0 (its
/// points sit at x2 = 0, [`p2`]), in state units.
const LINE_BAND: f64 = 0.1;

/// A box as the plane draws it: its (x1, x2) corners, a one-dimensional box as its interval
/// times the band `[-LINE_BAND, LINE_BAND]`.
pub(super) fn plane_corners(b: &BoxN) -> ([f32; 2], [f32; 2]) {
    if b.dim() >= 2 {
        return (p2(&b.lo), p2(&b.hi));
    }
    let band = LINE_BAND as f32;
    ([b.lo[0] as f32, -band], [b.hi[0] as f32, band])
}

/// A box as the lower corner and size that [`rerun::Boxes2D`] takes.
fn box_min_size(b: &BoxN) -> ([f32; 2], [f32; 2]) {
    let (lo, hi) = plane_corners(b);
    (lo, [hi[0] - lo[0], hi[1] - lo[1]])
}

/// Boxes as one [`rerun::Boxes2D`] batch, in the given order.
pub(super) fn boxes(bs: impl IntoIterator<Item = BoxN>) -> Boxes2D {
    let (mins, sizes): (Vec<[f32; 2]>, Vec<[f32; 2]>) = bs.into_iter().map(|b| box_min_size(&b)).unzip();
    Boxes2D::from_mins_and_sizes(mins, sizes)
}

/// Visible labels for what a layer draws, carried by points (placed by the caller on what each
/// label names, for example at [`lower_edge`]). Rerun 0.36.3 draws a `Boxes2D` label without
/// the plane's (1, -1, 1) mirror, at the mirror image of its box about x2 = 0, while a point's
/// label follows the transform (issue 28); so boxes keep their labels for hovering only
/// (`with_show_labels(false)`) and these points show them. The points are `radius` wide, in the
/// colour of what they name; the viewer draws each label just below its point.
pub(super) fn label_points(
    at: Vec<[f32; 2]>,
    labels: impl IntoIterator<Item = String>,
    colour: Color,
    radius: rerun::components::Radius,
) -> Points2D {
    Points2D::new(at).with_labels(labels).with_show_labels(true).with_colors([colour]).with_radii([radius])
}

/// The midpoint of a box's lower edge in the view: a label drawn below it stays clear of the
/// box's inside, where the cell-id labels at q and the waypoint labels stand.
pub(super) fn lower_edge(b: &BoxN) -> [f32; 2] {
    let centre = p2(&b.centre());
    [centre[0], plane_corners(b).0[1]]
}

/// The midpoint of a box's upper edge in the view: a label drawn below it stands inside the box,
/// at its top, clear of a label on the lower edge of the same box.
pub(super) fn upper_edge(b: &BoxN) -> [f32; 2] {
    let centre = p2(&b.centre());
    [centre[0], plane_corners(b).1[1]]
}

/// The outline of a union of 2-D cells, as one two-point strip per side of a member whose
/// outer neighbour (looked up just past the side's midpoint) is not a member, or lies outside
/// the domain. A dense target drawn cell by cell fills in as a solid block (issue 28); the
/// boundary of the union does not. A side that borders several smaller cells counts as one, by
/// the neighbour at its midpoint. Outside two dimensions, where the view is a projection, every
/// member's outline is drawn.
pub(super) fn union_outline(partition: &Partition, members: &[CellId]) -> LineStrips2D {
    let member = |c: CellId| members.binary_search(&c).is_ok();
    let mut strips: Vec<Vec<[f32; 2]>> = Vec::new();
    for &id in members {
        let b = partition.cell(id).bounds();
        if partition.dim() != 2 {
            strips.push(outline(&b));
            continue;
        }
        for (axis, side) in [(0, false), (0, true), (1, false), (1, true)] {
            let mut outside = b.centre();
            let step = 1e-6 * (b.hi[axis] - b.lo[axis]).max(f64::MIN_POSITIVE);
            outside[axis] = if side { b.hi[axis] + step } else { b.lo[axis] - step };
            if partition.cell_of(&outside).is_some_and(member) {
                continue;
            }
            strips.push(side_of(&b, axis, side));
        }
    }
    LineStrips2D::new(strips)
}

/// The side of a 2-D box at its lower (`upper` false) or upper bound along `axis`, as two points.
fn side_of(b: &BoxN, axis: usize, upper: bool) -> Vec<[f32; 2]> {
    let at = if upper { b.hi[axis] } else { b.lo[axis] } as f32;
    let other = 1 - axis;
    let (from, to) = (b.lo[other] as f32, b.hi[other] as f32);
    if axis == 0 { vec![[at, from], [at, to]] } else { vec![[from, at], [to, at]] }
}

/// A line's or a point's radius in the viewer's points, whatever the zoom: highlights stay
/// visible on the smallest cell when the view opens on the whole domain, and a fine grid's
/// outlines stay hairlines instead of covering the shading (issue 28).
pub(super) fn ui(points: f32) -> rerun::components::Radius {
    rerun::components::Radius::new_ui_points(points)
}

/// Places what is logged next at sampling instant `k`, on both timelines.
pub(super) fn set_instant(rec: &RecordingStream, k: usize, t_secs: f64) {
    rec.set_time_sequence("step", k as i64);
    rec.set_duration_secs("sim_time", t_secs);
}

/// A box as a closed line strip.
pub(super) fn outline(b: &BoxN) -> Vec<[f32; 2]> {
    let (lo, hi) = plane_corners(b);
    vec![lo, [hi[0], lo[1]], hi, [lo[0], hi[1]], lo]
}

/// A rasterised map of cell colours over the domain, placed in state-space coordinates and drawn
/// at `draw_order` (below every outline).
pub(super) fn log_raster(
    rec: &RecordingStream,
    entity: &str,
    partition: &Partition,
    colour_of: &dyn Fn(CellId) -> Option<Color>,
    static_: bool,
    draw_order: f32,
) -> std::result::Result<(), rerun::RecordingStreamError> {
    let domain = partition.domain();
    let (lo, hi) = plane_corners(&domain);
    let (w1, w2) = (f64::from(hi[0] - lo[0]), f64::from(hi[1] - lo[1]));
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
            if let Some(x2) = x.get_mut(1) {
                *x2 = domain.lo[1] + (row as f64 + 0.5) * d2;
            }
            let c = partition.cell_of(&x).and_then(colour_of).map_or([0, 0, 0, 0], |c| c.to_array());
            rgba.extend_from_slice(&c);
        }
    }
    let transform =
        rerun::Transform3D::from_translation_scale([lo[0], lo[1], 0.0], [d1 as f32, d2 as f32, 1.0]);
    let image = rerun::Image::from_rgba32(rgba, [nx as u32, ny as u32]).with_draw_order(draw_order);
    if static_ {
        rec.log_static(entity, &transform)?;
        rec.log_static(entity, &image)
    } else {
        rec.log(entity, &transform)?;
        rec.log(entity, &image)
    }
}
