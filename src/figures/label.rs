//! Where labels go, in pixels: a label takes the first of its candidate boxes (around the point
//! or the box it names) that lies inside the plotting frame, overlaps no label placed before it
//! and crosses the fewest drawn lines, so that no arrow or trajectory runs through its text. Lines
//! that may give way (the arrows of a model) are then cut where they would cross a label
//! ([`cut`]); lines that are data (a trajectory) are only avoided. Pixels, not data units, because
//! a label's size is fixed in pixels whatever the chart's scale.

/// A point in pixels, x to the right and y downwards.
pub(super) type Pixel = (f64, f64);

/// An axis-aligned box in pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct PixelBox {
    /// The left edge.
    pub left: f64,
    /// The top edge.
    pub top: f64,
    /// The right edge.
    pub right: f64,
    /// The bottom edge.
    pub bottom: f64,
}

impl PixelBox {
    /// The box of `size` (width, height) whose top-left corner is `corner`.
    pub fn at(corner: Pixel, (width, height): (f64, f64)) -> Self {
        PixelBox { left: corner.0, top: corner.1, right: corner.0 + width, bottom: corner.1 + height }
    }

    /// The box grown by `margin` on every side.
    pub fn grown(self, margin: f64) -> Self {
        PixelBox {
            left: self.left - margin,
            top: self.top - margin,
            right: self.right + margin,
            bottom: self.bottom + margin,
        }
    }

    /// Whether the point lies strictly inside the box.
    pub fn contains(&self, p: Pixel) -> bool {
        self.left < p.0 && p.0 < self.right && self.top < p.1 && p.1 < self.bottom
    }

    /// Whether the two boxes share interior points.
    pub fn overlaps(&self, other: &PixelBox) -> bool {
        self.left < other.right
            && other.left < self.right
            && self.top < other.bottom
            && other.top < self.bottom
    }

    /// Whether `other` lies inside this box.
    pub fn holds(&self, other: &PixelBox) -> bool {
        self.left <= other.left
            && other.right <= self.right
            && self.top <= other.top
            && other.bottom <= self.bottom
    }

    /// The parameters `t0 < t1` of the part of the segment `a + t (b - a)`, `t` in [0, 1], that
    /// lies strictly inside the box (Liang–Barsky), or `None` if it misses the interior.
    pub fn segment_inside(&self, a: Pixel, b: Pixel) -> Option<(f64, f64)> {
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let (mut t0, mut t1) = (0.0f64, 1.0f64);
        let sides =
            [(-dx, a.0 - self.left), (dx, self.right - a.0), (-dy, a.1 - self.top), (dy, self.bottom - a.1)];
        for (p, q) in sides {
            if p == 0.0 {
                if q <= 0.0 {
                    return None;
                }
            } else if p < 0.0 {
                t0 = t0.max(q / p);
            } else {
                t1 = t1.min(q / p);
            }
        }
        (t0 < t1).then_some((t0, t1))
    }

    /// Whether any segment of the polyline passes through the box's interior.
    pub fn crosses(&self, polyline: &[Pixel]) -> bool {
        polyline.windows(2).any(|s| self.segment_inside(s[0], s[1]).is_some())
    }
}

/// Candidate boxes of `size` for the label of a point: beside it at `gap` pixels, up-right
/// first (where the figures have always put it), then the other diagonals, the sides, above and
/// below, and the same again twice as far.
pub(super) fn around_point(point: Pixel, size: (f64, f64), gap: f64) -> Vec<PixelBox> {
    let (w, h) = size;
    let mut boxes = Vec::new();
    for g in [gap, 2.0 * gap] {
        let corners = [
            (point.0 + g, point.1 - g - h),
            (point.0 - g - w, point.1 - g - h),
            (point.0 + g, point.1 + g),
            (point.0 - g - w, point.1 + g),
            (point.0 + g, point.1 - h / 2.0),
            (point.0 - g - w, point.1 - h / 2.0),
            (point.0 - w / 2.0, point.1 - g - h),
            (point.0 - w / 2.0, point.1 + g),
        ];
        boxes.extend(corners.into_iter().map(|c| PixelBox::at(c, size)));
    }
    boxes
}

/// Candidate boxes of `size` for the label of a region `region`: above it (centred, then at its
/// left and right ends), below it, inside along its top and bottom edges, and beside it.
pub(super) fn around_box(region: &PixelBox, size: (f64, f64), gap: f64) -> Vec<PixelBox> {
    let (w, h) = size;
    let centre = (region.left + region.right - w) / 2.0;
    let (left, right) = (region.left, region.right - w);
    let (above, below) = (region.top - gap - h, region.bottom + gap);
    let (inside_top, inside_bottom) = (region.top + gap, region.bottom - gap - h);
    let middle = (region.top + region.bottom - h) / 2.0;
    let corners = [
        (centre, above),
        (left, above),
        (right, above),
        (centre, below),
        (left, below),
        (right, below),
        (centre, inside_top),
        (centre, inside_bottom),
        (region.left - gap - w, middle),
        (region.right + gap, middle),
        (region.left - gap - w, above),
        (region.right + gap, above),
    ];
    corners.into_iter().map(|c| PixelBox::at(c, size)).collect()
}

/// What a label must keep clear of.
pub(super) struct Clearance<'a> {
    /// The plotting frame: a label lies inside it.
    pub frame: PixelBox,
    /// Boxes a label must not overlap (labels placed before, markers).
    pub taken: &'a [PixelBox],
    /// Lines a label must not cross (arrowheads, trajectories): each crossing outweighs any
    /// number of `soft` ones.
    pub hard: &'a [Vec<Pixel>],
    /// Lines a label should cross as few of as it can (arrows that will be cut around it).
    pub soft: &'a [Vec<Pixel>],
}

/// The first candidate inside the frame that overlaps nothing taken and crosses the fewest hard
/// lines, then the fewest soft ones; `None` if no candidate fits the frame and the taken boxes.
pub(super) fn choose(candidates: &[PixelBox], clear: &Clearance<'_>) -> Option<PixelBox> {
    let crossings = |b: &PixelBox, lines: &[Vec<Pixel>]| lines.iter().filter(|l| b.crosses(l)).count();
    candidates
        .iter()
        .filter(|b| clear.frame.holds(b) && !clear.taken.iter().any(|t| t.overlaps(b)))
        .min_by_key(|b| (crossings(b, clear.hard), crossings(b, clear.soft)))
        .copied()
}

/// The polyline with every part inside one of `boxes` removed: the pieces that remain, in order.
pub(super) fn cut(polyline: &[Pixel], boxes: &[PixelBox]) -> Vec<Vec<Pixel>> {
    let mut pieces: Vec<Vec<Pixel>> = Vec::new();
    let mut current: Vec<Pixel> = polyline.first().map(|p| vec![*p]).unwrap_or_default();
    for s in polyline.windows(2) {
        let (a, b) = (s[0], s[1]);
        let at = |t: f64| (a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1));
        let mut inside: Vec<(f64, f64)> = boxes.iter().filter_map(|x| x.segment_inside(a, b)).collect();
        inside.sort_by(|x, y| x.0.total_cmp(&y.0));
        let mut t = 0.0;
        for (t0, t1) in inside {
            if t0 > t {
                current.push(at(t0));
            }
            if t1 > t {
                if current.len() > 1 {
                    pieces.push(std::mem::take(&mut current));
                }
                current = vec![at(t1)];
                t = t1;
            }
        }
        if t < 1.0 {
            current.push(b);
        }
    }
    if current.len() > 1 {
        pieces.push(current);
    }
    pieces
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit() -> PixelBox {
        PixelBox { left: 0.0, top: 0.0, right: 10.0, bottom: 10.0 }
    }

    #[test]
    fn a_segment_through_a_box_is_found_and_one_beside_it_is_not() {
        let b = unit();
        assert_eq!(b.segment_inside((-10.0, 5.0), (20.0, 5.0)), Some((1.0 / 3.0, 2.0 / 3.0)));
        assert_eq!(b.segment_inside((-10.0, 15.0), (20.0, 15.0)), None);
        // Along an edge is not inside.
        assert_eq!(b.segment_inside((0.0, -5.0), (0.0, 15.0)), None);
        assert!(b.crosses(&[(-5.0, -5.0), (5.0, 5.0)]));
        assert!(!b.crosses(&[(-5.0, -5.0), (-1.0, 20.0)]));
    }

    #[test]
    fn cutting_leaves_nothing_inside_the_boxes_and_everything_outside() {
        let line = [(-10.0, 5.0), (20.0, 5.0), (20.0, 30.0)];
        let pieces = cut(&line, &[unit()]);
        assert_eq!(
            pieces,
            vec![vec![(-10.0, 5.0), (0.0, 5.0)], vec![(10.0, 5.0), (20.0, 5.0), (20.0, 30.0)]]
        );
        assert!(pieces.iter().all(|p| !unit().crosses(p)));
        let missed = [(-10.0, 50.0), (20.0, 50.0)];
        assert_eq!(cut(&missed, &[unit()]), vec![missed.to_vec()]);
        // A polyline ending inside a box loses its end.
        assert_eq!(cut(&[(-10.0, 5.0), (5.0, 5.0)], &[unit()]), vec![vec![(-10.0, 5.0), (0.0, 5.0)]]);
    }

    #[test]
    fn a_label_moves_off_a_line_and_stays_in_the_frame() {
        let frame = PixelBox { left: 0.0, top: 0.0, right: 100.0, bottom: 100.0 };
        // A line running up and to the right from the point crosses the first candidate.
        let line = vec![(50.0, 50.0), (90.0, 10.0)];
        let candidates = around_point((50.0, 50.0), (20.0, 10.0), 4.0);
        assert!(candidates[0].crosses(&line));
        let hard = [line];
        let clear = Clearance { frame, taken: &[], hard: &hard, soft: &[] };
        let chosen = choose(&candidates, &clear).expect("a place");
        assert!(!chosen.crosses(&hard[0]) && frame.holds(&chosen));
        assert_eq!(chosen, candidates[1], "the next candidate, up-left");
        // Near the frame's right edge the right-hand candidates do not fit.
        let edge = around_point((98.0, 50.0), (20.0, 10.0), 4.0);
        let chosen = choose(&edge, &Clearance { frame, taken: &[], hard: &[], soft: &[] }).expect("a place");
        assert!(chosen.right <= 98.0);
    }
}
