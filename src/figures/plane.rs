//! The state plane the figures share: a chart with x1 (rad) to the right and x2 (rad/s) upwards,
//! the partition's cells (grid lines, zoom cells in green), boxes, each cell's q labelled as the
//! paper numbers its states, and transitions as curved arrows from q to q (bent to the left of
//! their direction, so that q → q' and q' → q stay apart, and arrows along a row of cells do not
//! cover one another).

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::canvas::{Backend, Drawn, font};
use super::runs::paper_label;
use crate::math::BoxN;
use crate::space::grid::{CellId, Partition};

/// A chart of the state plane.
pub(super) type Plane<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Grid lines and cell outlines.
pub(super) const CELL: RGBColor = RGBColor(165, 165, 165);
/// Zoom cells.
pub(super) const ZOOM: RGBColor = RGBColor(30, 140, 60);
/// Transitions.
pub(super) const ARROW: RGBColor = RGBColor(35, 85, 200);
/// Trajectories and histories.
pub(super) const TRAJECTORY: RGBColor = RGBColor(210, 30, 30);
/// Waypoint regions.
pub(super) const WAYPOINT: RGBColor = RGBColor(245, 160, 40);

/// A chart of the state plane over `view` with an optional caption and both axes described.
pub(super) fn chart<'a, DB: Backend>(
    area: &'a DrawingArea<DB, Shift>,
    caption: Option<&str>,
    view: &BoxN,
) -> Drawn<Plane<'a, DB>> {
    let mut builder = ChartBuilder::on(area);
    builder.margin(14).margin_right(24).x_label_area_size(50).y_label_area_size(66);
    if let Some(text) = caption {
        builder.caption(text, font(17.0));
    }
    let mut chart = builder.build_cartesian_2d(view.lo[0]..view.hi[0], view.lo[1]..view.hi[1])?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("x1 (rad)")
        .y_desc("x2 (rad/s)")
        .label_style(font(14.0))
        .axis_desc_style(font(16.0))
        .x_labels(9)
        .y_labels(9)
        .x_label_formatter(&|v| format!("{v:.2}"))
        .y_label_formatter(&|v| format!("{v:.2}"))
        .draw()?;
    Ok(chart)
}

/// A box's outline as a closed path.
pub(super) fn outline(b: &BoxN) -> Vec<(f64, f64)> {
    let (x0, y0, x1, y1) = (b.lo[0], b.lo[1], b.hi[0], b.hi[1]);
    vec![(x0, y0), (x1, y0), (x1, y1), (x0, y1), (x0, y0)]
}

/// Draws a box, filled or outlined.
pub(super) fn draw_box<DB: Backend>(chart: &mut Plane<'_, DB>, b: &BoxN, style: ShapeStyle) -> Drawn {
    if style.filled {
        chart
            .draw_series(std::iter::once(Rectangle::new([(b.lo[0], b.lo[1]), (b.hi[0], b.hi[1])], style)))?;
    } else {
        chart.draw_series(std::iter::once(PathElement::new(outline(b), style)))?;
    }
    Ok(())
}

/// Draws the partition: the grid's cell boundaries across the domain (one line per boundary,
/// not one box per cell, so that thousands of cells stay light) and every zoom cell's edges,
/// `width` pixels wide with opacity `alpha`, clipped to the chart's view (plotters would
/// otherwise pull points outside it onto its border).
pub(super) fn draw_cells<DB: Backend>(
    chart: &mut Plane<'_, DB>,
    partition: &Partition,
    width: u32,
    alpha: f64,
) -> Drawn {
    let view = view_of(chart);
    let domain = partition.domain();
    let axes = partition.axes();
    let mut grid = Vec::new();
    grid.extend(axes[0].boundaries().iter().map(|b| ((*b, domain.lo[1]), (*b, domain.hi[1]))));
    grid.extend(axes[1].boundaries().iter().map(|b| ((domain.lo[0], *b), (domain.hi[0], *b))));
    let lines = grid.into_iter().filter_map(|(a, b)| clip(&view, a, b));
    chart.draw_series(lines.map(|l| PathElement::new(l, CELL.mix(alpha).stroke_width(width))))?;
    let zoom = partition.refined().iter().flat_map(|r| r.cell_ids()).map(|id| partition.cell(id).bounds());
    let edges: Vec<Vec<(f64, f64)>> = zoom
        .flat_map(|b| {
            let corners = outline(&b);
            (0..4).map(move |i| (corners[i], corners[i + 1])).collect::<Vec<_>>()
        })
        .filter_map(|(a, b)| clip(&view, a, b))
        .collect();
    chart.draw_series(edges.into_iter().map(|l| PathElement::new(l, ZOOM.mix(alpha).stroke_width(width))))?;
    Ok(())
}

/// The chart's view as a box.
pub(super) fn view_of<DB: Backend>(chart: &Plane<'_, DB>) -> BoxN {
    let (x, y) = (chart.x_range(), chart.y_range());
    BoxN::new(vec![x.start, y.start], vec![x.end, y.end])
}

/// An axis-aligned segment from `a` to `b` clipped to `view`, or `None` if it misses it.
fn clip(view: &BoxN, a: (f64, f64), b: (f64, f64)) -> Option<Vec<(f64, f64)>> {
    let lo = (a.0.min(b.0).max(view.lo[0]), a.1.min(b.1).max(view.lo[1]));
    let hi = (a.0.max(b.0).min(view.hi[0]), a.1.max(b.1).min(view.hi[1]));
    (lo.0 <= hi.0 && lo.1 <= hi.1).then(|| vec![lo, hi])
}

/// Marks each listed cell's q with a dot and its name as the paper numbers states.
pub(super) fn draw_labels<DB: Backend>(
    chart: &mut Plane<'_, DB>,
    partition: &Partition,
    ids: impl Iterator<Item = CellId>,
    size: f64,
) -> Drawn {
    let style = font(size).pos(Pos::new(HPos::Left, VPos::Bottom));
    chart.draw_series(ids.map(|id| {
        let q = partition.cell(id).q;
        EmptyElement::at((q[0], q[1]))
            + Circle::new((0, 0), 4, BLACK.filled())
            + Text::new(paper_label(partition, id), (5, -3), style.clone())
    }))?;
    Ok(())
}

/// Draws transitions between cells as curved arrows from q to q.
pub(super) fn draw_arrows<DB: Backend>(
    chart: &mut Plane<'_, DB>,
    partition: &Partition,
    edges: &[(CellId, CellId)],
    style: ShapeStyle,
    head: f64,
) -> Drawn {
    let q = |id: CellId| {
        let q = partition.cell(id).q;
        (q[0], q[1])
    };
    let arrows: Vec<Arrow> = edges.iter().map(|(a, b)| Arrow::between(q(*a), q(*b), 0.12, head)).collect();
    chart.draw_series(arrows.iter().map(|a| PathElement::new(a.curve.clone(), style)))?;
    chart.draw_series(arrows.iter().map(|a| Polygon::new(a.head.clone(), style.color.filled())))?;
    Ok(())
}

/// A curved arrow's geometry in data coordinates.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Arrow {
    /// The curve, from near the start to the base of the head.
    pub curve: Vec<(f64, f64)>,
    /// The head, a triangle whose tip lies near the end.
    pub head: Vec<(f64, f64)>,
}

impl Arrow {
    /// A quadratic Bézier from `p` to `q` whose control point lies `bend` times the distance to
    /// the left of the chord's midpoint, trimmed by `head` at both ends (so that the dots stay
    /// visible), with a head of length `head` along the curve's final direction.
    pub fn between(p: (f64, f64), q: (f64, f64), bend: f64, head: f64) -> Arrow {
        let (dx, dy) = (q.0 - p.0, q.1 - p.1);
        let c = (0.5 * (p.0 + q.0) - bend * dy, 0.5 * (p.1 + q.1) + bend * dx);
        let at = |t: f64| {
            let s = 1.0 - t;
            (s * s * p.0 + 2.0 * s * t * c.0 + t * t * q.0, s * s * p.1 + 2.0 * s * t * c.1 + t * t * q.1)
        };
        let length = dx.hypot(dy).max(1e-12);
        // Parameter steps are close to arc-length fractions for a gentle bend.
        let (t0, t1) = ((head / length).min(0.3), 1.0 - (head / length).min(0.3));
        let tip = at(t1);
        let (tx, ty) = (tip.0 - c.0, tip.1 - c.1);
        let norm = tx.hypot(ty).max(1e-12);
        let (ux, uy) = (tx / norm, ty / norm);
        let base = (tip.0 - head * ux, tip.1 - head * uy);
        let half = 0.4 * head;
        let head_points =
            vec![tip, (base.0 - half * uy, base.1 + half * ux), (base.0 + half * uy, base.1 - half * ux)];
        let n = 16;
        let t_base = t1 - (head / length).min(0.3);
        let curve = (0..=n).map(|i| at(t0 + (t_base - t0) * i as f64 / n as f64)).collect();
        Arrow { curve, head: head_points }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_arrow_ends_near_its_target_and_bends_to_the_left() {
        let a = Arrow::between((0.0, 0.0), (1.0, 0.0), 0.12, 0.05);
        let tip = a.head[0];
        assert!((tip.0 - 0.95).abs() < 0.02 && tip.1.abs() < 0.02, "{tip:?}");
        // Left of the direction +x is +y.
        assert!(a.curve.iter().all(|p| p.1 >= 0.0));
        assert!(a.curve[8].1 > 0.04);
        let back = Arrow::between((1.0, 0.0), (0.0, 0.0), 0.12, 0.05);
        assert!(back.curve[8].1 < -0.04);
    }
}
