//! The partition of the state set X into cells: the product of one [`Axis`] per state coordinate
//! (eq. (8)–(9), the *grid*), in which some grid cells may be refined by the zoom quantizer of
//! eq. (7) (Section 4.3, eq. (13)–(14): the partition X-bar that mixes logarithmic and zoom cells).
//!
//! Numbering: grid cells are numbered with the first coordinate slowest (`i1 n2 + i2` in two
//! dimensions, so the paper's state k is grid cell `k - 1`, THEORY.md 10.13). Cell ids follow the
//! grid order, with a refined grid cell replaced in place by its sub-cells (first coordinate
//! slowest inside it). Without refinements a cell id is the grid index. Ids of cells that meet a
//! box are therefore visited in increasing order, and each refined parent's sub-cells are
//! contiguous. Knows nothing about dynamics or transitions.

use crate::error::{Error, Result, number};
use crate::math::BoxN;
use crate::space::quantize::{Axis, CellSet, MAX_AXIS_CELLS, Quantizer};

/// A cell of the partition: an index into the cells of the mixed partition, `0..n_cells`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize)]
pub struct CellId(pub u32);

impl CellId {
    /// The id as an index.
    pub fn index(self) -> usize {
        self.0 as usize
    }
}

/// A cell of the product grid, before zoom refinement (the paper's `q~ ∈ X^`, eq. (8)); its
/// index, first axis slowest.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize)]
pub struct GridCell(pub u32);

impl GridCell {
    /// The grid cell as an index.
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
    /// Quantized measurement `q` (not the centre for logarithmic cells; `k Lambda delta` for a
    /// zoom sub-cell).
    pub q: Vec<f64>,
    /// For a zoom sub-cell, the grid cell it refines; `None` for an unrefined grid cell.
    pub zoom_parent: Option<GridCell>,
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

/// A request to refine one grid cell by the zoom quantizer `Q2(., delta)` of eq. (7), as
/// eq. (13) does for the paper's state 13 (`Lambda delta = 0.3`, THEORY.md 7.9).
#[derive(Debug, Clone, PartialEq)]
pub struct ZoomRefinement {
    /// The grid cell to refine.
    pub parent: GridCell,
    /// `Lambda delta`, the lattice step (`Lambda = 1`, THEORY.md 7.9).
    pub lambda_delta: f64,
    /// `M`, the largest level index of eq. (7); `None` takes the smallest `M` whose range
    /// `(M + 1/2) Lambda delta` covers the parent, so that nothing saturates inside it.
    pub m_max: Option<u32>,
}

/// A refined grid cell as built: the zoom axes restricted to the parent, and where its sub-cells
/// sit among the cell ids.
#[derive(Debug, Clone, PartialEq)]
pub struct Refined {
    /// The refined grid cell.
    pub parent: GridCell,
    /// `Lambda delta`.
    pub lambda_delta: f64,
    /// `M` as used.
    pub m_max: u32,
    /// Per axis, the zoom cells `[(k - 1/2) Lambda delta, (k + 1/2) Lambda delta] ∩ parent` with
    /// a non-empty interior, levels `k Lambda delta`.
    axes: Vec<Axis>,
    /// Id step of each sub-axis (the last has stride 1).
    strides: Vec<usize>,
    /// The id of the first sub-cell.
    first: u32,
    /// Number of sub-cells.
    count: u32,
    /// The sum of `count - 1` over this refinement and every earlier one: the id shift of the grid
    /// cells after this parent.
    shift_after: u32,
}

impl Refined {
    /// Number of sub-cells.
    pub fn n_cells(&self) -> usize {
        self.count as usize
    }

    /// The ids of the sub-cells (contiguous).
    pub fn cell_ids(&self) -> impl Iterator<Item = CellId> + use<> {
        (self.first..self.first + self.count).map(CellId)
    }

    /// The zoom axes restricted to the parent.
    pub fn axes(&self) -> &[Axis] {
        &self.axes
    }
}

/// Cells meeting a box: the grid cells as an inclusive index range per axis, and the box itself
/// (to select the sub-cells of refined grid cells).
#[derive(Debug, Clone, PartialEq)]
pub struct CellRange {
    /// First and last grid index per axis.
    pub per_axis: Vec<(usize, usize)>,
    /// The query box, kept only when the partition has refined cells (the hot path of an
    /// unrefined build then allocates nothing for it).
    query: Option<BoxN>,
}

/// The partition of X: a product grid with optional zoom-refined cells.
#[derive(Debug, Clone, PartialEq)]
pub struct Partition {
    axes: Vec<Axis>,
    /// `strides[i]` is the grid index step of axis `i` (the last axis has stride 1).
    strides: Vec<usize>,
    n_grid: usize,
    /// Refined grid cells, by parent ascending.
    refined: Vec<Refined>,
    n_cells: usize,
}

/// Ids are `u32`; one value is kept free so that counts and `n_cells` itself fit as well.
const ID_LIMIT: u128 = u32::MAX as u128;

fn strides_of(axes: &[Axis]) -> Vec<usize> {
    let mut strides = vec![1usize; axes.len()];
    for i in (0..axes.len().saturating_sub(1)).rev() {
        strides[i] = strides[i + 1] * axes[i + 1].n_cells();
    }
    strides
}

fn multi_index(strides: &[usize], index: usize) -> impl Iterator<Item = usize> + '_ {
    let mut rest = index;
    strides.iter().map(move |s| {
        let i = rest / s;
        rest %= s;
        i
    })
}

/// Visits the product of inclusive index ranges in increasing order of `sum(i_k strides_k)`.
fn for_each_in_product(per_axis: &[(usize, usize)], strides: &[usize], mut visit: impl FnMut(usize)) {
    let n = per_axis.len();
    let mut multi: Vec<usize> = per_axis.iter().map(|r| r.0).collect();
    loop {
        visit(multi.iter().zip(strides).map(|(i, s)| i * s).sum());
        let mut axis = n;
        loop {
            if axis == 0 {
                return;
            }
            axis -= 1;
            if multi[axis] < per_axis[axis].1 {
                multi[axis] += 1;
                break;
            }
            multi[axis] = per_axis[axis].0;
        }
    }
}

/// Where a cell id lives: an unrefined grid cell, or sub-cell `local` of refinement `r`.
enum Place {
    Grid(usize),
    Sub { r: usize, local: usize },
}

impl Partition {
    /// The product grid of the given axes. Fails if the number of cells does not fit `u32` ids.
    pub fn new(axes: Vec<Axis>) -> Result<Self> {
        if axes.is_empty() {
            return Err(Error::invalid("partition", "needs at least one axis"));
        }
        let mut count: u128 = 1;
        for axis in &axes {
            count = count.saturating_mul(axis.n_cells() as u128);
        }
        if count > ID_LIMIT {
            return Err(Error::TooLarge {
                what: "the partition's cells (cell ids are u32)".into(),
                count,
                limit: ID_LIMIT,
            });
        }
        let strides = strides_of(&axes);
        Ok(Partition { axes, strides, n_grid: count as usize, refined: Vec::new(), n_cells: count as usize })
    }

    /// Refines grid cells by the zoom quantizer (eq. (13)–(14)): each requested grid cell is
    /// replaced by the cells `Q2`'s regions `[(k - 1/2) Lambda delta, (k + 1/2) Lambda delta]`
    /// (`k ∈ Z^n`) cut out of it, with `q = k Lambda delta` (THEORY.md 7.9: the lattice is anchored
    /// at the origin and intersected with the parent, not with X).
    ///
    /// Every region that meets the parent's interior becomes a cell, so the sub-cells always tile
    /// the parent. Eq. (13) keeps only the lattice points inside the parent; the two differ when a
    /// region meets the parent but its point `k Lambda delta` lies outside it (then eq. (13) leaves
    /// that piece of the parent without a cell, and the relation fails there). In the paper's two
    /// examples they agree: 9 sub-cells of the dead-zone cell with `Lambda delta = 0.3`, 16 of
    /// `[-0.9, -0.6]^2` with `0.1` (the paper says 25, THEORY.md 7.9).
    ///
    /// Errors name the request as `refine[i].<field>`: those of [`Partition::check_refinement`],
    /// a parent refined twice, and too many cells in all. Refining an already refined partition is
    /// an error.
    pub fn refine(mut self, requests: &[ZoomRefinement]) -> Result<Self> {
        if !self.refined.is_empty() {
            return Err(Error::invalid("refine", "the partition is already refined"));
        }
        let mut order: Vec<usize> = (0..requests.len()).collect();
        order.sort_by_key(|&i| requests[i].parent);
        for w in order.windows(2) {
            if requests[w[0]].parent == requests[w[1]].parent {
                let (a, b) = (w[0].min(w[1]), w[0].max(w[1]));
                return Err(Error::invalid(
                    format!("refine[{b}]"),
                    format!(
                        "refines grid cell {} again (refine[{a}] already does); a grid cell is refined once",
                        requests[b].parent.0
                    ),
                ));
            }
        }
        let mut refined = Vec::with_capacity(requests.len());
        let mut total = self.n_grid as u128;
        for &i in &order {
            let request = &requests[i];
            let (axes, m_max) = self.zoom_axes(request).map_err(|e| match e {
                Error::InvalidParameter { what, message } => {
                    Error::invalid(format!("refine[{i}].{what}"), message)
                }
                other => other,
            })?;
            let count: u128 = axes.iter().map(|a| a.n_cells() as u128).product();
            total = total - 1 + count;
            if total > ID_LIMIT {
                return Err(Error::invalid(
                    format!("refine[{i}].lambda_delta"),
                    format!(
                        "the zoom cells bring the partition to {total} cells, more than the {ID_LIMIT} cell ids (u32); use a larger Lambda delta"
                    ),
                ));
            }
            let strides = strides_of(&axes);
            refined.push(Refined {
                parent: request.parent,
                lambda_delta: request.lambda_delta,
                m_max,
                axes,
                strides,
                first: 0,
                count: count as u32,
                shift_after: 0,
            });
        }
        let mut shift = 0u32;
        for r in &mut refined {
            r.first = r.parent.0 + shift;
            shift += r.count - 1;
            r.shift_after = shift;
        }
        self.n_cells = total as usize;
        self.refined = refined;
        Ok(self)
    }

    /// The zoom axes of one request restricted to its parent, and the `M` used.
    /// Checks one refinement request against this grid and returns the `M` it will use. Errors
    /// name the field (`parent`, `lambda_delta`, `m_max`) and say what is allowed: a parent
    /// outside the grid, a `Lambda delta` that is not positive, an `M` so small that `Q2`
    /// saturates inside the parent (beyond `(M + 1/2) Lambda delta` its error exceeds the
    /// in-range bound `Lambda delta / 2` without limit), or more sub-cells than ids allow.
    pub fn check_refinement(&self, request: &ZoomRefinement) -> Result<u32> {
        if request.parent.index() >= self.n_grid {
            return Err(Error::invalid(
                "parent",
                format!("grid cell {} does not exist (the grid has {} cells)", request.parent.0, self.n_grid),
            ));
        }
        let ld = request.lambda_delta;
        if !(ld > 0.0 && ld.is_finite()) {
            return Err(Error::invalid(
                "lambda_delta",
                format!("must be positive and finite, got {}", number(ld)),
            ));
        }
        let parent = self.grid_cell_bounds(request.parent);
        let reach = parent.lo.iter().chain(&parent.hi).fold(0.0f64, |m, v| m.max(v.abs()));
        // The smallest M with (M + 1/2) Lambda delta >= reach (a hair of slack for rounding).
        let needed = (reach / ld - 0.5 - 1e-9).ceil().max(0.0);
        let m_max = match request.m_max {
            Some(m) if f64::from(m) < needed => {
                return Err(Error::invalid(
                    "m_max",
                    format!(
                        "M = {m} saturates inside grid cell {} ([{:?}, {:?}]): beyond (M + 1/2) Lambda delta = {} the zoom quantizer maps everything to M Lambda delta, so its error exceeds the in-range bound Lambda delta / 2 and grows without bound (eq. (4)-(7)); need M >= {needed}, or leave m_max out",
                        request.parent.0,
                        parent.lo,
                        parent.hi,
                        number((f64::from(m) + 0.5) * ld)
                    ),
                ));
            }
            Some(m) => m,
            None if needed > f64::from(u32::MAX) => {
                return Err(Error::invalid(
                    "lambda_delta",
                    format!(
                        "{} needs more than 2^32 zoom levels to reach grid cell {}",
                        number(ld),
                        request.parent.0
                    ),
                ));
            }
            None => needed as u32,
        };
        // Refuse before allocating: about width/Lambda delta + 2 cells per axis.
        let per_axis: Vec<f64> =
            (0..self.dim()).map(|d| ((parent.hi[d] - parent.lo[d]) / ld).ceil() + 2.0).collect();
        let estimate = per_axis.iter().product::<f64>();
        if estimate > ID_LIMIT as f64 || per_axis.iter().any(|n| *n > MAX_AXIS_CELLS as f64) {
            return Err(Error::invalid(
                "lambda_delta",
                format!(
                    "{} splits grid cell {} into about {estimate:.3e} zoom cells, more than the limits allow ({MAX_AXIS_CELLS} per axis, {ID_LIMIT} in all); use a larger Lambda delta",
                    number(ld),
                    request.parent.0
                ),
            ));
        }
        Ok(m_max)
    }

    /// The zoom axes of one request restricted to its parent, and the `M` used.
    fn zoom_axes(&self, request: &ZoomRefinement) -> Result<(Vec<Axis>, u32)> {
        let m_max = self.check_refinement(request)?;
        let parent = self.grid_cell_bounds(request.parent);
        // Without saturation inside the parent, Q2 is the uniform quantizer of step Lambda delta
        // (eq. (7) with k unbounded); its cells clipped to the parent are the sub-cells.
        let step = Quantizer::uniform(request.lambda_delta)?;
        let axes = (0..self.dim())
            .map(|d| step.axis(parent.lo[d], parent.hi[d], CellSet::CoverX))
            .collect::<Result<Vec<_>>>()?;
        Ok((axes, m_max))
    }

    /// The grid cells whose box overlaps the closed box `b` with positive length on every axis
    /// (cells that only touch `b` are left out), in increasing order.
    pub fn grid_cells_overlapping(&self, b: &BoxN) -> Vec<GridCell> {
        let per_axis = self.overlapping_ranges(b);
        let mut cells = Vec::new();
        if per_axis.len() < self.dim() {
            return cells;
        }
        for_each_in_product(&per_axis, &self.strides, |g| cells.push(GridCell(g as u32)));
        cells
    }

    /// How many grid cells [`Partition::grid_cells_overlapping`] would list (saturating), without
    /// listing them: a caller can refuse a box that selects too many first.
    pub fn n_grid_cells_overlapping(&self, b: &BoxN) -> usize {
        let per_axis = self.overlapping_ranges(b);
        if per_axis.len() < self.dim() {
            return 0;
        }
        per_axis.iter().fold(1usize, |n, (first, last)| n.saturating_mul(last - first + 1))
    }

    /// The range of grid-cell indices per axis overlapping `b`; shorter than `dim()` (empty) when
    /// none overlaps.
    fn overlapping_ranges(&self, b: &BoxN) -> Vec<(usize, usize)> {
        let mut per_axis = Vec::with_capacity(self.dim());
        for (i, axis) in self.axes.iter().enumerate() {
            let Some((mut first, mut last)) = axis.cells_meeting(b.lo[i], b.hi[i]) else {
                return Vec::new();
            };
            if axis.cell_bounds(first).1 <= b.lo[i] {
                first += 1;
            }
            if axis.cell_bounds(last).0 >= b.hi[i] {
                if last == 0 {
                    return Vec::new();
                }
                last -= 1;
            }
            if first > last || b.lo[i] >= b.hi[i] {
                return Vec::new();
            }
            per_axis.push((first, last));
        }
        per_axis
    }

    /// The grid index step of each axis (the last axis has stride 1).
    pub fn strides(&self) -> &[usize] {
        &self.strides
    }

    /// State dimension n.
    pub fn dim(&self) -> usize {
        self.axes.len()
    }

    /// Number of cells (grid cells that are not refined plus all sub-cells).
    pub fn n_cells(&self) -> usize {
        self.n_cells
    }

    /// Number of cells of the product grid.
    pub fn n_grid_cells(&self) -> usize {
        self.n_grid
    }

    /// The grid's axes.
    pub fn axes(&self) -> &[Axis] {
        &self.axes
    }

    /// The refined grid cells, by parent ascending.
    pub fn refined(&self) -> &[Refined] {
        &self.refined
    }

    /// All cell ids in order.
    pub fn cell_ids(&self) -> impl Iterator<Item = CellId> + use<> {
        (0..self.n_cells as u32).map(CellId)
    }

    /// The index along each axis of a grid cell, first axis first.
    pub fn grid_indices(&self, g: GridCell) -> impl Iterator<Item = usize> + '_ {
        multi_index(&self.strides, g.index())
    }

    /// The closed box of a grid cell (refined or not).
    pub fn grid_cell_bounds(&self, g: GridCell) -> BoxN {
        let (lo, hi) = self.grid_indices(g).zip(&self.axes).map(|(j, axis)| axis.cell_bounds(j)).unzip();
        BoxN::new(lo, hi)
    }

    /// The grid cell of a concrete state (the quantizer's half-open rule per axis), or `None`
    /// outside the domain.
    pub fn grid_cell_of(&self, x: &[f64]) -> Option<GridCell> {
        if x.len() != self.dim() {
            return None;
        }
        let mut index = 0usize;
        for ((axis, stride), xi) in self.axes.iter().zip(&self.strides).zip(x) {
            index += axis.index_of(*xi)? * stride;
        }
        Some(GridCell(index as u32))
    }

    /// The position of the first refinement whose parent is not below grid cell `g`, and the id
    /// shift of `g` if it is not refined.
    fn locate_grid(&self, g: usize) -> (usize, usize) {
        let r = self.refined.partition_point(|r| r.parent.index() < g);
        let shift = if r == 0 { 0 } else { self.refined[r - 1].shift_after as usize };
        (r, shift)
    }

    fn place(&self, id: CellId) -> Place {
        let r = self.refined.partition_point(|r| r.first <= id.0);
        if r > 0 {
            let refined = &self.refined[r - 1];
            if id.0 < refined.first + refined.count {
                return Place::Sub { r: r - 1, local: (id.0 - refined.first) as usize };
            }
            return Place::Grid(id.index() - refined.shift_after as usize);
        }
        Place::Grid(id.index())
    }

    /// The cell with its bounds and `q`.
    pub fn cell(&self, id: CellId) -> Cell {
        let n = self.dim();
        let mut cell = Cell {
            id,
            lo: Vec::with_capacity(n),
            hi: Vec::with_capacity(n),
            q: Vec::with_capacity(n),
            zoom_parent: None,
        };
        self.cell_into(id, &mut cell);
        cell
    }

    /// [`Partition::cell`] into an existing cell, reusing its vectors (the build's hot path).
    pub fn cell_into(&self, id: CellId, cell: &mut Cell) {
        let (axes, strides, index, zoom_parent) = match self.place(id) {
            Place::Grid(g) => (&self.axes, &self.strides, g, None),
            Place::Sub { r, local } => {
                let refined = &self.refined[r];
                (&refined.axes, &refined.strides, local, Some(refined.parent))
            }
        };
        (cell.id, cell.zoom_parent) = (id, zoom_parent);
        cell.lo.clear();
        cell.hi.clear();
        cell.q.clear();
        for (axis, j) in axes.iter().zip(multi_index(strides, index)) {
            let (l, h) = axis.cell_bounds(j);
            cell.lo.push(l);
            cell.hi.push(h);
            cell.q.push(axis.levels()[j]);
        }
    }

    /// The domain: the union of all cells, a box because every axis is contiguous and sub-cells
    /// tile their parent.
    pub fn domain(&self) -> BoxN {
        let (lo, hi) = self.axes.iter().map(Axis::range).unzip();
        BoxN::new(lo, hi)
    }

    /// The runtime cell of a concrete state, or `None` outside the domain: the grid cell by the
    /// quantizer's half-open rule per axis, then, in a refined grid cell, the zoom quantizer's
    /// rule (a boundary point belongs to the upper sub-cell, eq. (7)).
    pub fn cell_of(&self, x: &[f64]) -> Option<CellId> {
        let g = self.grid_cell_of(x)?.index();
        if self.refined.is_empty() {
            return Some(CellId(g as u32));
        }
        let (r, shift) = self.locate_grid(g);
        match self.refined.get(r) {
            Some(refined) if refined.parent.index() == g => {
                let mut local = 0usize;
                for ((axis, stride), xi) in refined.axes.iter().zip(&refined.strides).zip(x) {
                    local += axis.index_of(*xi)? * stride;
                }
                Some(CellId(refined.first + local as u32))
            }
            _ => Some(CellId((g + shift) as u32)),
        }
    }

    /// The cells whose closed box meets the closed box `b`, or `None` if there is none.
    pub fn cells_meeting(&self, b: &BoxN) -> Option<CellRange> {
        let per_axis = self
            .axes
            .iter()
            .enumerate()
            .map(|(i, axis)| axis.cells_meeting(b.lo[i], b.hi[i]))
            .collect::<Option<Vec<_>>>()?;
        let query = (!self.refined.is_empty()).then(|| b.clone());
        Some(CellRange { per_axis, query })
    }

    /// Visits the ids of a cell range in increasing order.
    pub fn for_each_in_range(&self, range: &CellRange, mut visit: impl FnMut(CellId)) {
        let Some(query) = range.query.as_ref().filter(|_| !self.refined.is_empty()) else {
            for_each_in_product(&range.per_axis, &self.strides, |g| visit(CellId(g as u32)));
            return;
        };
        let first_grid = range.per_axis.iter().zip(&self.strides).map(|((a, _), s)| a * s).sum();
        let (mut r, mut shift) = self.locate_grid(first_grid);
        for_each_in_product(&range.per_axis, &self.strides, |g| {
            while r < self.refined.len() && self.refined[r].parent.index() < g {
                shift = self.refined[r].shift_after as usize;
                r += 1;
            }
            match self.refined.get(r) {
                Some(refined) if refined.parent.index() == g => {
                    // The query meets the closed parent, hence the sub-cells that tile it.
                    let sub = refined
                        .axes
                        .iter()
                        .enumerate()
                        .map(|(i, axis)| axis.cells_meeting(query.lo[i], query.hi[i]))
                        .collect::<Option<Vec<_>>>();
                    if let Some(sub) = sub {
                        for_each_in_product(&sub, &refined.strides, |local| {
                            visit(CellId(refined.first + local as u32))
                        });
                    }
                }
                _ => visit(CellId((g + shift) as u32)),
            }
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::space::quantize::Logarithmic;

    fn paper(cell_set: CellSet) -> Partition {
        let q = Quantizer::Logarithmic(Logarithmic::from_eta_a(0.2, 0.4).expect("valid"));
        let axis = q.axis(-1.0, 1.0, cell_set).expect("axis");
        Partition::new(vec![axis.clone(), axis]).expect("partition")
    }

    fn zoom(parent: u32, lambda_delta: f64, m_max: Option<u32>) -> ZoomRefinement {
        ZoomRefinement { parent: GridCell(parent), lambda_delta, m_max }
    }

    /// Every id's cell, by brute force: the cells whose closed box meets `b`.
    fn brute_meeting(p: &Partition, b: &BoxN) -> Vec<u32> {
        p.cell_ids().filter(|id| p.cell(*id).bounds().meets(b)).map(|id| id.0).collect()
    }

    fn visited(p: &Partition, b: &BoxN) -> Vec<u32> {
        let mut ids = Vec::new();
        if let Some(r) = p.cells_meeting(b) {
            p.for_each_in_range(&r, |id| ids.push(id.0));
        }
        ids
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
            assert_eq!(c.zoom_parent, None);
        }
        assert_eq!(p.cell_of(&[0.95, 0.0]), None);
        assert_eq!(p.cell_of(&[0.0]), None);
    }

    #[test]
    fn range_iteration_visits_the_product() {
        let p = paper(CellSet::LevelsInX);
        let b = BoxN::new(vec![-0.1, 0.45], vec![0.5, 0.7]);
        // x1 in cells 2..=3, x2 in cells 3..=4.
        assert_eq!(visited(&p, &b), vec![13, 14, 18, 19]);
    }

    #[test]
    fn zoom_on_state_13_gives_the_papers_33_states() {
        // THEORY.md 7.9 and Section 6: Lambda delta = 0.3 splits the dead-zone cell
        // [-0.4, 0.4]^2 into 3 x 3 cells with levels {-0.3, 0, 0.3}; 24 + 9 = 33 states.
        let p = paper(CellSet::LevelsInX).refine(&[zoom(12, 0.3, Some(1))]).expect("refined");
        assert_eq!(p.n_cells(), 33);
        assert_eq!(p.n_grid_cells(), 25);
        assert_eq!(p.refined()[0].m_max, 1);
        // Grid cells 0..=11 keep their ids; the sub-cells are 12..=20; grid cell 13 is id 21.
        assert_eq!(p.cell(CellId(11)).q, paper(CellSet::LevelsInX).cell(CellId(11)).q);
        let subs: Vec<Cell> = (12..21).map(|i| p.cell(CellId(i))).collect();
        let expected_bounds = [(-0.4, -0.15), (-0.15, 0.15), (0.15, 0.4)];
        let expected_q = [-0.3, 0.0, 0.3];
        for (k, c) in subs.iter().enumerate() {
            let (i1, i2) = (k / 3, k % 3);
            assert_eq!(c.zoom_parent, Some(GridCell(12)));
            assert_eq!((c.lo[0], c.hi[0]), expected_bounds[i1], "sub-cell {k}");
            assert_eq!((c.lo[1], c.hi[1]), expected_bounds[i2], "sub-cell {k}");
            assert_eq!(c.q, vec![expected_q[i1], expected_q[i2]]);
        }
        let after = p.cell(CellId(21));
        assert_eq!(after.zoom_parent, None);
        assert!((after.q[0] - 0.0).abs() < 1e-15 && (after.q[1] - 0.48).abs() < 1e-12);
        assert_eq!(p.cell(CellId(32)).q, paper(CellSet::LevelsInX).cell(CellId(24)).q);
        // Runtime lookup: q of each sub-cell and the zoom tie rule (a boundary goes up).
        for c in &subs {
            assert_eq!(p.cell_of(&c.q), Some(c.id));
        }
        assert_eq!(p.cell_of(&[0.15, -0.15]), Some(CellId(12 + 2 * 3 + 1)));
        // The parent's own boundary still follows the log rule (0.4 belongs to the dead zone).
        assert_eq!(p.cell_of(&[0.4, 0.4]), Some(CellId(20)));
        assert_eq!(p.domain(), paper(CellSet::LevelsInX).domain());
    }

    #[test]
    fn zoom_on_state_1_gives_16_not_the_papers_25() {
        // THEORY.md 7.9: 0.1Z meets [-0.9, -0.6] in four points, so 4 x 4 sub-cells.
        let p = paper(CellSet::LevelsInX).refine(&[zoom(0, 0.1, None)]).expect("refined");
        assert_eq!(p.refined()[0].n_cells(), 16);
        assert_eq!(p.n_cells(), 24 + 16);
        assert_eq!(p.refined()[0].m_max, 9);
        let first = p.cell(CellId(0));
        assert_eq!((first.lo[0], first.hi[0], first.q[0]), (-0.9, -0.85, -0.9));
        let last = p.cell(CellId(15));
        assert_eq!((last.lo[1], last.hi[1], last.q[1]), (-0.65, -0.6, -0.6));
        assert_eq!(p.cell(CellId(16)).zoom_parent, None);
    }

    #[test]
    fn refinement_errors_name_the_request() {
        let grid = paper(CellSet::LevelsInX);
        let message = |requests: &[ZoomRefinement]| match grid.clone().refine(requests) {
            Err(Error::InvalidParameter { what, message }) => format!("{what}: {message}"),
            other => panic!("expected an error, got {other:?}"),
        };
        let m = message(&[zoom(12, 0.1, Some(2))]);
        assert!(m.starts_with("refine[0].m_max") && m.contains("need M >= 4"), "{m}");
        let m = message(&[zoom(3, 0.3, None), zoom(12, 0.3, None), zoom(3, 0.1, None)]);
        assert!(m.starts_with("refine[2]") && m.contains("refine[0]"), "{m}");
        assert!(message(&[zoom(25, 0.3, None)]).starts_with("refine[0].parent"));
        assert!(message(&[zoom(1, 0.0, None)]).starts_with("refine[0].lambda_delta"));
        assert!(message(&[zoom(1, f64::NAN, None)]).starts_with("refine[0].lambda_delta"));
        let twice = grid.clone().refine(&[zoom(1, 0.3, None)]).expect("refined");
        assert!(twice.refine(&[zoom(2, 0.3, None)]).is_err());
        let m = message(&[zoom(12, 1e-7, None)]);
        assert!(m.starts_with("refine[0].lambda_delta") && m.contains("limits allow"), "{m}");
    }

    #[test]
    fn a_sliver_of_a_zoom_region_merges_into_its_neighbour() {
        // Lambda delta = 0.8 - 1e-12: the regions of +-0.8 reach into [-0.4, 0.4] by 5e-13, less
        // than the axis tolerance; the zoom cell of 0 must still span the whole parent.
        let p = paper(CellSet::LevelsInX).refine(&[zoom(12, 0.799999999999, None)]).expect("refined");
        let sub = &p.refined()[0];
        assert_eq!(sub.n_cells(), 1);
        assert_eq!(sub.axes()[0].range(), (-0.4, 0.4));
        assert_eq!(p.cell_of(&[0.39999999999999, 0.0]), Some(CellId(12)));
    }

    #[test]
    fn grid_cells_overlapping_leave_out_cells_that_only_touch() {
        let p = paper(CellSet::LevelsInX);
        // x1 in [-0.6, 0.4] overlaps grid columns 1 and 2 and touches 0 and 3; x2 in [-0.4, 0.4] is row 2.
        let b = BoxN::new(vec![-0.6, -0.4], vec![0.4, 0.4]);
        assert_eq!(p.grid_cells_overlapping(&b), vec![GridCell(7), GridCell(12)]);
        assert_eq!(p.grid_cells_overlapping(&p.domain()).len(), 25);
        assert!(p.grid_cells_overlapping(&BoxN::new(vec![0.0, 0.0], vec![0.0, 0.5])).is_empty());
        assert!(p.grid_cells_overlapping(&BoxN::new(vec![0.95, 0.0], vec![2.0, 0.5])).is_empty());
        // Boxes that only touch the domain's lower or upper face select nothing.
        assert!(p.grid_cells_overlapping(&BoxN::new(vec![-2.0, -0.3], vec![-0.9, 0.3])).is_empty());
        assert!(p.grid_cells_overlapping(&BoxN::new(vec![0.9, -0.3], vec![2.0, 0.3])).is_empty());
    }

    #[test]
    fn a_region_whose_level_lies_outside_the_parent_still_gets_a_cell() {
        // Grid cell 3 is x1 in [-0.9, -0.6], x2 in [0.4, 0.6]. With Lambda delta = 0.3 the x2
        // regions meeting [0.4, 0.6] are those of 0.3 ([0.15, 0.45]) and 0.6 ([0.45, 0.75]); the
        // level 0.3 lies outside the parent, which eq. (13) would leave uncovered on [0.4, 0.45].
        let p = paper(CellSet::LevelsInX).refine(&[zoom(3, 0.3, None)]).expect("refined");
        let sub = &p.refined()[0];
        assert_eq!(sub.axes()[1].boundaries(), &[0.4, 0.45, 0.6]);
        assert_eq!(sub.axes()[1].levels(), &[0.3, 0.6]);
        let c = p.cell_of(&[-0.7, 0.42]).expect("covered");
        assert_eq!(p.cell(c).zoom_parent, Some(GridCell(3)));
    }

    #[test]
    fn range_iteration_through_refined_cells_is_ascending_and_exact() {
        let p = paper(CellSet::LevelsInX)
            .refine(&[zoom(12, 0.3, None), zoom(0, 0.1, None), zoom(18, 0.05, None)])
            .expect("refined");
        // [0.4, 0.6] meets the 0.05-regions of 0.4, 0.45, ..., 0.6: 5 x 5 sub-cells.
        assert_eq!(p.n_cells(), 25 - 3 + 9 + 16 + 25);
        let mut rng = crate::math::SplitMix64::new(7);
        for _ in 0..2000 {
            let (a, b) = (rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0));
            let (c, d) = (rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0));
            let query = BoxN::new(vec![a.min(b), c.min(d)], vec![a.max(b), c.max(d)]);
            assert_eq!(visited(&p, &query), brute_meeting(&p, &query), "{query:?}");
        }
        // Points on shared boundaries meet every cell that touches them.
        let corner = BoxN::new(vec![-0.15, 0.15], vec![-0.15, 0.15]);
        assert_eq!(visited(&p, &corner), brute_meeting(&p, &corner));
        assert_eq!(visited(&p, &corner).len(), 4);
    }
}

#[cfg(test)]
mod properties {
    use super::*;
    use crate::space::quantize::Logarithmic;
    use proptest::prelude::*;

    fn log_grid(eta: f64, a: f64) -> Partition {
        let q = Quantizer::Logarithmic(Logarithmic::from_eta_a(eta, a).expect("valid"));
        let axis = q.axis(-1.0, 1.0, CellSet::LevelsInX).expect("axis");
        Partition::new(vec![axis.clone(), axis]).expect("partition")
    }

    proptest! {
        /// With any zoom refinements the cells tile the domain: every point has a cell that
        /// contains it, the runtime cell is among the cells meeting the point, sub-cells tile
        /// their parent's area, and the ids of the cells meeting a box come in increasing order.
        #[test]
        fn refined_partitions_tile_the_domain(
            eta in 0.1f64..0.5,
            a in 0.05f64..0.4,
            parents in proptest::collection::btree_set(0u32..400, 0..6),
            steps in proptest::collection::vec(0.02f64..0.5, 6),
            seed in 0u64..1000,
        ) {
            let grid = log_grid(eta, a);
            let requests: Vec<ZoomRefinement> = parents
                .iter()
                .filter(|g| (**g as usize) < grid.n_grid_cells())
                .zip(&steps)
                .map(|(g, ld)| ZoomRefinement { parent: GridCell(*g), lambda_delta: *ld, m_max: None })
                .collect();
            let p = grid.refine(&requests).expect("refined");
            for r in p.refined() {
                let parent = p.grid_cell_bounds(r.parent);
                for (d, axis) in r.axes().iter().enumerate() {
                    prop_assert_eq!(axis.range(), (parent.lo[d], parent.hi[d]));
                }
                let area: f64 = r.cell_ids().map(|id| p.cell(id).bounds().volume()).sum();
                prop_assert!((area - parent.volume()).abs() <= 1e-12, "{} vs {}", area, parent.volume());
            }
            let d = p.domain();
            let mut rng = crate::math::SplitMix64::new(seed);
            for _ in 0..200 {
                let x = vec![rng.uniform(d.lo[0], d.hi[0]), rng.uniform(d.lo[1], d.hi[1])];
                let id = p.cell_of(&x);
                prop_assert!(id.is_some(), "no cell at {:?}", x);
                let id = id.unwrap_or(CellId(0));
                prop_assert!(p.cell(id).bounds().contains(&x), "{:?} not in its cell {:?}", x, p.cell(id));
                let point = BoxN::new(x.clone(), x.clone());
                let mut ids = Vec::new();
                if let Some(range) = p.cells_meeting(&point) {
                    p.for_each_in_range(&range, |c| ids.push(c));
                }
                prop_assert!(ids.contains(&id));
                prop_assert!(ids.windows(2).all(|w| w[0] < w[1]));
            }
        }
    }
}
