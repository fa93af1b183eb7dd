//! The partition of the state set X into cells: the product of one [`Axis`] per state coordinate
//! (eq. (8)–(9)). Cells are numbered with the first coordinate slowest (`id = i1 n2 + i2` in two
//! dimensions, so the paper's state k is `CellId(k - 1)`, THEORY.md 10.13). Knows nothing about
//! dynamics or transitions.

use crate::error::{Error, Result};
use crate::math::BoxN;
use crate::quantize::Axis;

/// A cell of the partition (index into the product of axes, first axis slowest).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize)]
pub struct CellId(pub u32);

impl CellId {
    /// The id as an index.
    pub fn index(self) -> usize {
        self.0 as usize
    }
}

/// One cell: its closed box and its quantized measurement `q` (the point eq. (10) starts from).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Cell {
    /// The id.
    pub id: CellId,
    /// Lower corner of the closed cell.
    pub lo: Vec<f64>,
    /// Upper corner of the closed cell.
    pub hi: Vec<f64>,
    /// Quantized measurement `q` (not the centre for logarithmic cells).
    pub q: Vec<f64>,
}

impl Cell {
    /// The closed box of the cell.
    pub fn bounds(&self) -> BoxN {
        BoxN::new(self.lo.clone(), self.hi.clone())
    }

    /// The centre of the cell.
    pub fn centre(&self) -> Vec<f64> {
        self.lo.iter().zip(&self.hi).map(|(l, h)| 0.5 * (l + h)).collect()
    }
}

/// Cells meeting a box: an inclusive index range per axis.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CellRange {
    /// First and last index per axis.
    pub per_axis: Vec<(usize, usize)>,
}

/// The product partition of X.
#[derive(Debug, Clone, PartialEq)]
pub struct Partition {
    axes: Vec<Axis>,
    /// `strides[i]` is the id step of axis `i` (the last axis has stride 1).
    strides: Vec<usize>,
    n_cells: usize,
}

impl Partition {
    /// The product of the given axes. Fails if the number of cells does not fit `u32` ids.
    pub fn new(axes: Vec<Axis>) -> Result<Self> {
        if axes.is_empty() {
            return Err(Error::invalid("partition", "needs at least one axis"));
        }
        let mut count: u128 = 1;
        for axis in &axes {
            count = count.saturating_mul(axis.n_cells() as u128);
        }
        // One id is kept free so that counts and `n_cells` itself fit u32 as well.
        let limit = u32::MAX as u128;
        if count > limit {
            return Err(Error::TooLarge {
                what: "the partition's cells (cell ids are u32)".into(),
                count,
                limit,
            });
        }
        let mut strides = vec![1usize; axes.len()];
        for i in (0..axes.len() - 1).rev() {
            strides[i] = strides[i + 1] * axes[i + 1].n_cells();
        }
        Ok(Partition { axes, strides, n_cells: count as usize })
    }

    /// State dimension n.
    pub fn dim(&self) -> usize {
        self.axes.len()
    }

    /// Number of cells.
    pub fn n_cells(&self) -> usize {
        self.n_cells
    }

    /// The axes.
    pub fn axes(&self) -> &[Axis] {
        &self.axes
    }

    /// All cell ids in order.
    pub fn cell_ids(&self) -> impl Iterator<Item = CellId> + use<> {
        (0..self.n_cells as u32).map(CellId)
    }

    /// The per-axis indices of a cell.
    pub fn multi_index(&self, id: CellId) -> Vec<usize> {
        let mut rest = id.index();
        self.strides
            .iter()
            .zip(&self.axes)
            .map(|(s, a)| {
                let i = rest / s;
                rest %= s;
                debug_assert!(i < a.n_cells());
                i
            })
            .collect()
    }

    /// The id of per-axis indices.
    pub fn id_of(&self, multi: &[usize]) -> CellId {
        let id: usize = multi.iter().zip(&self.strides).map(|(i, s)| i * s).sum();
        CellId(id as u32)
    }

    /// The cell with its bounds and `q`.
    pub fn cell(&self, id: CellId) -> Cell {
        let multi = self.multi_index(id);
        let mut lo = Vec::with_capacity(self.dim());
        let mut hi = Vec::with_capacity(self.dim());
        let mut q = Vec::with_capacity(self.dim());
        for (axis, j) in self.axes.iter().zip(multi) {
            let (l, h) = axis.cell_bounds(j);
            lo.push(l);
            hi.push(h);
            q.push(axis.levels()[j]);
        }
        Cell { id, lo, hi, q }
    }

    /// The domain: the union of all cells, a box because every axis is contiguous.
    pub fn domain(&self) -> BoxN {
        let (lo, hi) = self.axes.iter().map(Axis::range).unzip();
        BoxN::new(lo, hi)
    }

    /// The runtime cell of a concrete state (the quantizer's half-open rule per axis), or `None`
    /// outside the domain.
    pub fn cell_of(&self, x: &[f64]) -> Option<CellId> {
        if x.len() != self.dim() {
            return None;
        }
        let mut id = 0usize;
        for ((axis, stride), xi) in self.axes.iter().zip(&self.strides).zip(x) {
            id += axis.index_of(*xi)? * stride;
        }
        Some(CellId(id as u32))
    }

    /// The cells whose closed box meets the closed box `b`, or `None` if there is none.
    pub fn cells_meeting(&self, b: &BoxN) -> Option<CellRange> {
        let per_axis = self
            .axes
            .iter()
            .enumerate()
            .map(|(i, axis)| axis.cells_meeting(b.lo[i], b.hi[i]))
            .collect::<Option<Vec<_>>>()?;
        Some(CellRange { per_axis })
    }

    /// Visits the ids of a cell range in increasing order.
    pub fn for_each_in_range(&self, range: &CellRange, mut visit: impl FnMut(CellId)) {
        let n = self.dim();
        let mut multi: Vec<usize> = range.per_axis.iter().map(|r| r.0).collect();
        loop {
            visit(self.id_of(&multi));
            let mut axis = n;
            loop {
                if axis == 0 {
                    return;
                }
                axis -= 1;
                if multi[axis] < range.per_axis[axis].1 {
                    multi[axis] += 1;
                    break;
                }
                multi[axis] = range.per_axis[axis].0;
            }
        }
    }

    /// The number of cells in a range.
    pub fn range_len(range: &CellRange) -> usize {
        range.per_axis.iter().map(|(a, b)| b - a + 1).product()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::quantize::{CellSet, Logarithmic, Quantizer};

    fn paper(cell_set: CellSet) -> Partition {
        let q = Quantizer::Logarithmic(Logarithmic::from_eta_a(0.2, 0.4).expect("valid"));
        let axis = q.axis(-1.0, 1.0, cell_set).expect("axis");
        Partition::new(vec![axis.clone(), axis]).expect("partition")
    }

    #[test]
    fn paper_partition_has_25_cells_numbered_x1_slow() {
        let p = paper(CellSet::LevelsInX);
        assert_eq!(p.n_cells(), 25);
        // Paper state 1 = (-0.72, -0.72), state 13 = (0, 0), state 21 = (0.72, -0.72).
        let s1 = p.cell(CellId(0));
        assert!((s1.q[0] + 0.72).abs() < 1e-12 && (s1.q[1] + 0.72).abs() < 1e-12);
        assert_eq!(p.cell(CellId(12)).q, vec![0.0, 0.0]);
        let s21 = p.cell(CellId(20));
        assert!((s21.q[0] - 0.72).abs() < 1e-12 && (s21.q[1] + 0.72).abs() < 1e-12);
        let d = p.domain();
        assert!((d.lo[0] + 0.9).abs() < 1e-12 && (d.hi[1] - 0.9).abs() < 1e-12);
    }

    #[test]
    fn cover_x_has_49_cells_and_covers_x() {
        let p = paper(CellSet::CoverX);
        assert_eq!(p.n_cells(), 49);
        assert_eq!(p.domain(), BoxN::new(vec![-1.0, -1.0], vec![1.0, 1.0]));
    }

    #[test]
    fn cell_of_agrees_with_cell_bounds() {
        let p = paper(CellSet::LevelsInX);
        for id in p.cell_ids() {
            let c = p.cell(id);
            assert_eq!(p.cell_of(&c.centre()), Some(id));
            assert_eq!(p.cell_of(&c.q), Some(id));
        }
        assert_eq!(p.cell_of(&[0.95, 0.0]), None);
        assert_eq!(p.cell_of(&[0.0]), None);
    }

    #[test]
    fn range_iteration_visits_the_product() {
        let p = paper(CellSet::LevelsInX);
        let b = BoxN::new(vec![-0.1, 0.45], vec![0.5, 0.7]);
        let r = p.cells_meeting(&b).expect("meets");
        let mut ids = Vec::new();
        p.for_each_in_range(&r, |id| ids.push(id.0));
        // x1 in cells 2..=3, x2 in cells 3..=4.
        assert_eq!(ids, vec![13, 14, 18, 19]);
        assert_eq!(Partition::range_len(&r), 4);
    }
}
