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
use super::label::{self, Clearance, Pixel, PixelBox};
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

/// A chart of the state plane over `view` with an optional caption, both axes described and a
/// frame around the view.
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
    // The frame on all four sides: what is drawn inside it stays inside it.
    draw_box(&mut chart, view, BLACK.stroke_width(1))?;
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

/// The mapping from the chart's data coordinates to its pixels (linear on both axes).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Pixels {
    /// The view's lower corner, and its pixel.
    lo: ((f64, f64), Pixel),
    /// The view's upper corner, and its pixel.
    hi: ((f64, f64), Pixel),
}

impl Pixels {
    /// The mapping of `view` onto the pixel box whose corners `lo` and `hi` are its corners'
    /// pixels (y downwards, so `lo`'s pixel is the bottom-left one).
    pub fn new(view: &BoxN, lo: Pixel, hi: Pixel) -> Self {
        Pixels { lo: ((view.lo[0], view.lo[1]), lo), hi: ((view.hi[0], view.hi[1]), hi) }
    }

    /// The chart's mapping, from the pixels plotters gives its view's corners.
    pub fn of<DB: Backend>(chart: &Plane<'_, DB>) -> Self {
        let view = view_of(chart);
        let pixel = |x: f64, y: f64| {
            let (px, py) = chart.backend_coord(&(x, y));
            (f64::from(px), f64::from(py))
        };
        Pixels::new(&view, pixel(view.lo[0], view.lo[1]), pixel(view.hi[0], view.hi[1]))
    }

    /// A data point's pixel.
    pub fn pixel(&self, (x, y): (f64, f64)) -> Pixel {
        let (((x0, y0), (px0, py0)), ((x1, y1), (px1, py1))) = (self.lo, self.hi);
        (px0 + (x - x0) / (x1 - x0) * (px1 - px0), py0 + (y - y0) / (y1 - y0) * (py1 - py0))
    }

    /// A pixel's data point.
    pub fn data(&self, (px, py): Pixel) -> (f64, f64) {
        let (((x0, y0), (px0, py0)), ((x1, y1), (px1, py1))) = (self.lo, self.hi);
        (x0 + (px - px0) / (px1 - px0) * (x1 - x0), y0 + (py - py0) / (py1 - py0) * (y1 - y0))
    }

    /// The view's pixel box: the plotting frame.
    pub fn frame(&self) -> PixelBox {
        let ((_, (px0, py0)), (_, (px1, py1))) = (self.lo, self.hi);
        PixelBox { left: px0.min(px1), top: py0.min(py1), right: px0.max(px1), bottom: py0.max(py1) }
    }

    /// Pixels per data unit along x.
    pub fn per_unit_x(&self) -> f64 {
        let (((x0, _), (px0, _)), ((x1, _), (px1, _))) = (self.lo, self.hi);
        (px1 - px0) / (x1 - x0)
    }

    /// A polyline's pixels.
    pub fn polyline(&self, points: &[(f64, f64)]) -> Vec<Pixel> {
        points.iter().map(|p| self.pixel(*p)).collect()
    }
}

/// A state's name to be drawn beside the dot at its q.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct StateLabel {
    /// The state.
    pub id: CellId,
    /// Its name as the paper numbers states.
    pub text: String,
    /// The font size.
    pub font_size: f64,
    /// The text's width and height in pixels.
    pub size_px: (f64, f64),
}

/// The states of a model laid out in pixels: each label's box, and the arrows cut where they
/// would cross a label.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct StateLayout {
    /// Each label, the pixel of its state's q and its box (the text plus [`LABEL_MARGIN`]).
    pub labels: Vec<(StateLabel, Pixel, PixelBox)>,
    /// The arrows' curves, cut around the labels.
    pub curves: Vec<Vec<Pixel>>,
    /// The arrowheads, whole.
    pub heads: Vec<Vec<Pixel>>,
}

/// Pixels a label's box keeps around its text (the bitmap's glyphs overshoot the layout box by
/// a pixel or two, and lines are up to two pixels wide).
pub(super) const LABEL_MARGIN: f64 = 3.0;
/// Radius of the dot at a state's q, pixels.
const DOT_PX: u32 = 4;

/// Places every label beside its q, clear of the dots, the other labels, the arrowheads and the
/// `avoid` lines, and crossing as few arrows as it can; then cuts the arrows around the labels.
pub(super) fn layout_states(
    pixels: &Pixels,
    partition: &Partition,
    labels: &[StateLabel],
    (edges, head_px): (&[(CellId, CellId)], f64),
    avoid: &[Vec<Pixel>],
) -> StateLayout {
    let q_data = |id: CellId| (partition.cell(id).q[0], partition.cell(id).q[1]);
    let q = |id: CellId| pixels.pixel(q_data(id));
    let dot = f64::from(DOT_PX) + 1.0;
    let dot_box = |id: CellId| PixelBox::at((q(id).0 - dot, q(id).1 - dot), (2.0 * dot, 2.0 * dot));
    let bezier =
        |(a, b): &(CellId, CellId)| Bezier::bent(q_data(*a), q_data(*b), 0.12).mapped(|p| pixels.pixel(p));
    let whole: Vec<Vec<Pixel>> =
        edges.iter().map(|e| (0..=32).map(|i| bezier(e).at(f64::from(i) / 32.0)).collect()).collect();
    let mut taken: Vec<PixelBox> = labels.iter().map(|l| dot_box(l.id)).collect();
    let mut placed = Vec::new();
    for label in labels {
        let point = q(label.id);
        let size = (label.size_px.0 + 2.0 * LABEL_MARGIN, label.size_px.1 + 2.0 * LABEL_MARGIN);
        let candidates = label::around_point(point, size, 2.0);
        let clear = Clearance { frame: pixels.frame(), taken: &taken, hard: avoid, soft: &whole };
        // Every candidate blocked (a crowded corner): the first, as before this placement.
        let at = label::choose(&candidates, &clear).unwrap_or(candidates[0]);
        taken.push(at);
        placed.push((label.clone(), point, at));
    }
    // A state's dot and label are one node: its arrows start and end at the node's edge.
    let node = |id: CellId| {
        let label = placed.iter().find(|(l, _, _)| l.id == id).map(|(_, _, b)| b.grown(2.0));
        let (point, r) = (q(id), dot + 4.0);
        move |p: Pixel| (p.0 - point.0).hypot(p.1 - point.1) < r || label.is_some_and(|b| b.contains(p))
    };
    let arrows: Vec<Arrow> =
        edges.iter().map(|e| Arrow::clear_of(&bezier(e), head_px, node(e.0), node(e.1))).collect();
    let boxes: Vec<PixelBox> = placed.iter().map(|(_, _, b)| *b).collect();
    let curves = arrows.iter().flat_map(|a| label::cut(&a.curve, &boxes)).collect();
    let heads = arrows.into_iter().map(|a| closed(a.head)).collect();
    StateLayout { labels: placed, curves, heads }
}

/// A polygon's outline closed back to its first point.
fn closed(mut points: Vec<Pixel>) -> Vec<Pixel> {
    points.extend(points.first().copied());
    points
}

/// The labels of `ids`, measured in `font_size` on the chart's backend.
pub(super) fn state_labels<DB: Backend>(
    chart: &Plane<'_, DB>,
    partition: &Partition,
    ids: impl Iterator<Item = CellId>,
    font_size: f64,
) -> Drawn<Vec<StateLabel>> {
    let area = chart.plotting_area();
    ids.map(|id| {
        let text = paper_label(partition, id);
        let (w, h) = area.estimate_text_size(&text, &font(font_size))?;
        Ok(StateLabel { id, text, font_size, size_px: (f64::from(w), f64::from(h)) })
    })
    .collect()
}

/// Draws a model's states and transitions: a dot at each labelled q and its name beside it,
/// where no `avoid` line (data points) crosses it, and arrows from node to node (`head` long, in
/// x's data units), cut where they pass a label. Returns the labels' boxes, for labels drawn after.
pub(super) fn draw_states<DB: Backend>(
    chart: &mut Plane<'_, DB>,
    partition: &Partition,
    labels: &[StateLabel],
    (edges, style, head): (&[(CellId, CellId)], ShapeStyle, f64),
    avoid: &[Vec<(f64, f64)>],
) -> Drawn<Vec<PixelBox>> {
    let pixels = Pixels::of(chart);
    let q = |id: CellId| (partition.cell(id).q[0], partition.cell(id).q[1]);
    let avoid: Vec<Vec<Pixel>> = avoid.iter().map(|l| pixels.polyline(l)).collect();
    let head_px = head * pixels.per_unit_x();
    let layout = layout_states(&pixels, partition, labels, (edges, head_px), &avoid);
    let data = |line: &Vec<Pixel>| line.iter().map(|p| pixels.data(*p)).collect::<Vec<_>>();
    chart.draw_series(layout.curves.iter().map(|c| PathElement::new(data(c), style)))?;
    chart.draw_series(layout.heads.iter().map(|h| Polygon::new(data(h), style.color.filled())))?;
    let marks: Vec<_> = layout
        .labels
        .iter()
        .map(|(label, _, at)| {
            // Offsets from the pixel plotters gives q, which may differ from ours by rounding.
            let (x, y) = chart.backend_coord(&q(label.id));
            let offset =
                ((at.left + LABEL_MARGIN).round() as i32 - x, (at.top + LABEL_MARGIN).round() as i32 - y);
            let style = font(label.font_size).pos(Pos::new(HPos::Left, VPos::Top));
            EmptyElement::at(q(label.id))
                + Circle::new((0, 0), DOT_PX, BLACK.filled())
                + Text::new(label.text.clone(), offset, style)
        })
        .collect();
    chart.draw_series(marks)?;
    Ok(layout.labels.iter().map(|(_, _, at)| *at).collect())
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
    /// An arrow along `curve` that starts where the curve leaves the region `in_start` and has
    /// its tip where it enters `in_end` (the two ends' dots and labels), with a head of length
    /// `head`.
    pub fn clear_of(
        curve: &Bezier,
        head: f64,
        in_start: impl Fn((f64, f64)) -> bool,
        in_end: impl Fn((f64, f64)) -> bool,
    ) -> Arrow {
        let n = 400;
        let t = |i: usize| i as f64 / n as f64;
        let t0 = (0..=n).map(t).find(|t| !in_start(curve.at(*t))).unwrap_or(0.0);
        let t1 = (0..=n).rev().map(t).find(|t| !in_end(curve.at(*t))).unwrap_or(1.0);
        curve.arrow(t0, t1, head)
    }
}

/// A quadratic Bézier curve from `p` through the pull of `c` to `q`; an affine map of its three
/// points maps the curve (so it can be bent in data units and drawn in pixels).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Bezier {
    /// The start.
    pub p: (f64, f64),
    /// The control point.
    pub c: (f64, f64),
    /// The end.
    pub q: (f64, f64),
}

impl Bezier {
    /// From `p` to `q`, the control point `bend` times the distance to the left of the chord's
    /// midpoint (so that q → q' and q' → q stay apart).
    pub fn bent(p: (f64, f64), q: (f64, f64), bend: f64) -> Self {
        let (dx, dy) = (q.0 - p.0, q.1 - p.1);
        Bezier { p, c: (0.5 * (p.0 + q.0) - bend * dy, 0.5 * (p.1 + q.1) + bend * dx), q }
    }

    /// The curve with each point mapped by `f`.
    pub fn mapped(&self, f: impl Fn((f64, f64)) -> (f64, f64)) -> Self {
        Bezier { p: f(self.p), c: f(self.c), q: f(self.q) }
    }

    /// The point at parameter `t` in [0, 1].
    pub fn at(&self, t: f64) -> (f64, f64) {
        let (s, (p, c, q)) = (1.0 - t, (self.p, self.c, self.q));
        (s * s * p.0 + 2.0 * s * t * c.0 + t * t * q.0, s * s * p.1 + 2.0 * s * t * c.1 + t * t * q.1)
    }

    /// The arrow along the curve from parameter `t0` with its tip at `t1` and a head of length
    /// `head` along the curve's direction there (no shaft if the head fills the span).
    fn arrow(&self, t0: f64, t1: f64, head: f64) -> Arrow {
        let tip = self.at(t1);
        let c = self.c;
        let (tx, ty) = (tip.0 - c.0, tip.1 - c.1);
        let norm = tx.hypot(ty).max(1e-12);
        let (ux, uy) = (tx / norm, ty / norm);
        let base = (tip.0 - head * ux, tip.1 - head * uy);
        let half = 0.4 * head;
        let head_points =
            vec![tip, (base.0 - half * uy, base.1 + half * ux), (base.0 + half * uy, base.1 - half * ux)];
        let length = (self.q.0 - self.p.0).hypot(self.q.1 - self.p.1).max(1e-12);
        let t_base = t1 - (head / length).min(0.3);
        let n = 16;
        let curve = if t_base > t0 {
            (0..=n).map(|i| self.at(t0 + (t_base - t0) * i as f64 / n as f64)).collect()
        } else {
            Vec::new()
        };
        Arrow { curve, head: head_points }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_arrow_ends_where_its_target_begins_and_bends_to_the_left() {
        let curve = Bezier::bent((0.0, 0.0), (1.0, 0.0), 0.12);
        let near = |q: (f64, f64)| move |p: (f64, f64)| (p.0 - q.0).hypot(p.1 - q.1) < 0.05;
        let a = Arrow::clear_of(&curve, 0.05, near((0.0, 0.0)), near((1.0, 0.0)));
        let tip = a.head[0];
        assert!((tip.0 - 0.95).abs() < 0.02 && tip.1.abs() < 0.02, "{tip:?}");
        assert!(a.curve.iter().all(|p| p.0.hypot(p.1) >= 0.05 - 1e-9), "starts outside the source");
        // Left of the direction +x is +y.
        assert!(a.curve.iter().all(|p| p.1 >= 0.0));
        assert!(a.curve[8].1 > 0.04);
        let back = Bezier::bent((1.0, 0.0), (0.0, 0.0), 0.12);
        assert!(back.at(0.5).1 < -0.04);
    }

    /// Fig. 5's close-up: the 9 zoom cells and the 54 arrows among them, on a 700-pixel square,
    /// each label as wide as DejaVu Sans's digits (0.64 em).
    fn zoom_close_up() -> (Pixels, StateLayout) {
        let m = super::super::runs::ModelData::compute(super::super::runs::PAPER_ZOOM).expect("the model");
        let zoom: Vec<CellId> = m.partition.refined().iter().flat_map(|r| r.cell_ids()).collect();
        let inner: Vec<(CellId, CellId)> =
            m.edges.iter().copied().filter(|(a, b)| zoom.contains(a) && zoom.contains(b)).collect();
        let view = BoxN::new(vec![-0.45, -0.45], vec![0.45, 0.45]);
        let pixels = Pixels::new(&view, (50.0, 750.0), (750.0, 50.0));
        let labels: Vec<StateLabel> = zoom
            .iter()
            .map(|id| {
                let text = paper_label(&m.partition, *id);
                let size_px = (0.64 * 16.0 * text.chars().count() as f64, 16.0 / 1.24);
                StateLabel { id: *id, text, font_size: 16.0, size_px }
            })
            .collect();
        let layout = layout_states(&pixels, &m.partition, &labels, (&inner, 0.018 * 700.0 / 0.9), &[]);
        (pixels, layout)
    }

    #[test]
    fn no_arrow_crosses_a_state_label_and_every_label_sits_by_its_dot_inside_the_frame() {
        let (pixels, layout) = zoom_close_up();
        assert_eq!(layout.labels.len(), 9);
        assert_eq!(layout.heads.len(), 54);
        for (i, (label, q, at)) in layout.labels.iter().enumerate() {
            assert!(pixels.frame().holds(at), "{} leaves the frame", label.text);
            let crossing = layout.curves.iter().chain(&layout.heads).filter(|l| at.crosses(l)).count();
            assert_eq!(crossing, 0, "{} is crossed by {crossing} arrows", label.text);
            let (cx, cy) = ((at.left + at.right) / 2.0, (at.top + at.bottom) / 2.0);
            assert!((cx - q.0).hypot(cy - q.1) < 40.0, "{} strays from its dot", label.text);
            for (other, _, b) in &layout.labels[i + 1..] {
                assert!(!at.overlaps(b), "{} overlaps {}", label.text, other.text);
            }
        }
    }
}
