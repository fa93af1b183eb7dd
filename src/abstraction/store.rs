//! The transition relation: posts per (cell, input) pair (for the controller and exports), held
//! as boxes of grid cells where the partition is a product grid ([`Post`]) and as lists
//! otherwise, built in parallel from the over-approximation; and the pre relation (for the
//! worklist fixed points): the pairs bucketed by the lowest cell of their box ([`BoxPreIndex`])
//! where the boxes are narrow, delta-varint pre lists per successor cell ([`PreLists`])
//! otherwise. Sees cells and inputs; knows nothing about specifications.

use std::time::Instant;

use rayon::prelude::*;

use crate::abstraction::inputs::InputId;
use crate::abstraction::invariance::ClassMotions;
use crate::abstraction::overapprox::{GridLookup, Overapproximation, Successors};
use crate::abstraction::post::{GridBox, MAX_BOX_DIM, Post};
use crate::abstraction::pre_index::{BlockBuckets, BoxPreIndex, BoxTally, MAX_INDEX_DIM, ShapeTally};
use crate::abstraction::pre_lists::{self, PairSink, PreLists, Transitions};
use crate::error::{Error, Result};
use crate::math::{BoxN, DivU32, Rk4};
use crate::model::LANES;
use crate::space::grid::{Cell, CellId, GridCell, Partition};
use crate::zeroed::ZeroedArray;

/// The largest number of (cell, input) pairs an abstraction may have: about 30 bytes of row
/// pointers and counters per pair, so 2^28 pairs stay within the memory of a 24 GB machine even
/// before any transition is stored. (SCOTS's vehicle benchmark has 4.5 million.)
pub const MAX_PAIRS: u128 = 1 << 28;

/// Fails if `n_cells × n_inputs` pairs exceed [`MAX_PAIRS`].
pub fn check_pairs(n_cells: usize, n_inputs: usize) -> Result<()> {
    let n_pairs = (n_cells as u128) * (n_inputs as u128);
    if n_pairs > MAX_PAIRS {
        return Err(Error::TooLarge {
            what: "the (cell, input) pairs".into(),
            count: n_pairs,
            limit: MAX_PAIRS,
        });
    }
    Ok(())
}

/// Bytes per (cell, input) pair at the build's peak, an upper bound for both stores: list rows
/// and the list store side by side (the row pointer and the nominal successor, twice); a box
/// store is written in place and needs less.
const BYTES_PER_PAIR: f64 = 24.0;
/// Bytes per transition at the peak: a varint pre entry (at most 5 bytes, 1-2 typically) with
/// box posts (an upper bound where the pre relation is an index: 8 bytes per admissible pair,
/// with 4 or more successors per pair typically); with lists also the rows' list and the post
/// list (4 bytes each).
const BYTES_PER_TRANSITION_BOXES: f64 = 3.0;
const BYTES_PER_TRANSITION_LISTS: f64 = 12.0;
/// Whether a build on the partition stores its posts as boxes: a product grid (no zoom cells) of
/// 1 to [`MAX_BOX_DIM`] axes.
fn stores_boxes(partition: &Partition) -> bool {
    partition.refined().is_empty() && (1..=MAX_BOX_DIM).contains(&partition.dim())
}

/// Evaluates `$call` with the constant `$d` set to `$dim`, from 1 to [`MAX_BOX_DIM`]: the box
/// store's loops over the axes unroll.
macro_rules! with_box_dim {
    ($dim:expr, $d:ident => $call:expr) => {
        with_box_dim!(@arms $dim, $d, $call, 1 2 3 4 5 6 7 8)
    };
    (@arms $dim:expr, $d:ident, $call:expr, $($n:literal)*) => {
        match $dim {
            $($n => {
                const $d: usize = $n;
                $call
            })*
            dim => unreachable!("a box store has 1 to {MAX_BOX_DIM} axes, not {dim}"),
        }
    };
}

const _: () = assert!(MAX_BOX_DIM == 8, "with_box_dim! lists the dimensions 1 to 8");

/// Cells whose successors are counted to estimate the mean before the build.
const ESTIMATE_CELLS: usize = 64;

/// Refuses a build whose estimated memory exceeds the budget: the mean successor count is
/// measured on up to 64 evenly spaced cells under every input, before anything is allocated.
fn check_budget(over: &Overapproximation<'_>) -> Result<()> {
    let partition = over.partition();
    let (n_cells, n_inputs) = (partition.n_cells(), over.inputs().n_inputs());
    let stride = n_cells.div_ceil(ESTIMATE_CELLS).max(1);
    let mut rk4 = Rk4::new(partition.dim());
    let (mut pairs, mut succs) = (0usize, 0usize);
    for c in (0..n_cells).step_by(stride) {
        let cell = partition.cell(CellId(c as u32));
        for input in over.inputs().input_ids() {
            pairs += 1;
            if let Successors::Cells(range) = over.successors(&over.reach_box(&cell, input, &mut rk4)?) {
                partition.for_each_in_range(&range, |_| succs += 1);
            }
        }
    }
    let mean = succs as f64 / pairs.max(1) as f64;
    let n_pairs = (n_cells * n_inputs) as f64;
    let per_transition =
        if stores_boxes(partition) { BYTES_PER_TRANSITION_BOXES } else { BYTES_PER_TRANSITION_LISTS };
    let bytes = n_pairs * (BYTES_PER_PAIR + mean * per_transition);
    let budget = crate::budget::bytes();
    if bytes > budget as f64 {
        return Err(Error::TooLarge {
            what: format!(
                "the abstraction's estimated memory ({n_cells} cells x {n_inputs} inputs x {mean:.1} successors; coarsen state.quantizer or input.quantizer, or raise --memory-budget; bytes)"
            ),
            count: bytes as u128,
            limit: u128::from(budget),
        });
    }
    Ok(())
}

/// The successor lists of a run of cells under every input, before storage: the posts of a
/// partition with zoom cells, or of boxes too wide for a byte.
struct ListRow {
    /// Successor count per input.
    counts: Vec<u32>,
    /// The successors, concatenated in input order, each list ascending.
    succs: Vec<CellId>,
    /// The nominal successor's cell per input, [`NO_CELL`] if none; empty unless `keep_nominal`.
    nominal: Vec<u32>,
    keep_nominal: bool,
    /// The row's transitions, admissible pairs and self-loops, counted as they are pushed.
    counts_so_far: RelationCounts,
}

/// The successor boxes of a run of cells under every input, written in place into the run's
/// part of the store's arrays (no copy, no allocation).
struct BoxRow<'a> {
    /// Per pair, the lowest cell of its successor box.
    firsts: &'a mut [u32],
    /// Per pair, the box's extent per axis; zeros for an inadmissible pair.
    extents: &'a mut [u8],
    /// Per pair, the nominal successor's cell, [`NO_CELL`] if none; empty unless `keep_nominal`.
    nominal: &'a mut [u32],
    keep_nominal: bool,
    /// Pairs written so far.
    pairs: usize,
    /// A box had more than 255 cells along an axis: the build is redone with lists.
    too_wide: bool,
    /// The row's transitions, admissible pairs and self-loops, counted as they are written.
    counts_so_far: RelationCounts,
    /// The shapes of its admissible boxes, for the pre index (boxes of at most
    /// [`MAX_INDEX_DIM`] axes).
    shapes: ShapeTally,
    /// The lowest and the highest first cell of its admissible boxes (`(u32::MAX, 0)`: none yet),
    /// for the pre index ([`BlockBuckets`]; boxes of at most [`MAX_INDEX_DIM`] axes).
    buckets: (u32, u32),
}

/// Where a run of cells' successors go: lists, or boxes in place.
enum Rows<'r, 'a> {
    Lists(&'r mut ListRow),
    Boxes(&'r mut BoxRow<'a>),
}

/// The counts of [`AbstractionStats`] that describe the relation: transitions, admissible pairs
/// and self-loops.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
struct RelationCounts {
    transitions: usize,
    admissible_pairs: usize,
    self_loops: usize,
}

impl RelationCounts {
    /// Counts one admissible pair with `successors` cells, `self_loop` if its own cell is one.
    fn add_pair(&mut self, successors: usize, self_loop: bool) {
        self.transitions += successors;
        self.admissible_pairs += 1;
        self.self_loops += usize::from(self_loop);
    }

    fn sum(self, other: RelationCounts) -> RelationCounts {
        RelationCounts {
            transitions: self.transitions + other.transitions,
            admissible_pairs: self.admissible_pairs + other.admissible_pairs,
            self_loops: self.self_loops + other.self_loops,
        }
    }
}

/// The nominal successor of an inadmissible pair.
const NO_CELL: u32 = u32::MAX;

/// Whether a build records each pair's nominal successor cell: only a plan's choice of input
/// reads it ([`Controller::choose`](crate::synthesis::controller::Controller::choose)), and it
/// costs a cell lookup and 4 bytes per pair.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NominalSuccessors {
    /// Recorded; [`Abstraction::nominal_successor`] answers.
    Keep,
    /// Not computed; [`Abstraction::nominal_successor`] is `None` for every pair.
    Skip,
}

impl ListRow {
    /// Room for `n_pairs` (cell, input) pairs.
    fn with_capacity(n_pairs: usize, nominal: NominalSuccessors) -> Self {
        let keep_nominal = nominal == NominalSuccessors::Keep;
        ListRow {
            counts: Vec::with_capacity(n_pairs),
            succs: Vec::new(),
            nominal: Vec::with_capacity(if keep_nominal { n_pairs } else { 0 }),
            keep_nominal,
            counts_so_far: RelationCounts::default(),
        }
    }

    fn push_inadmissible(&mut self) {
        self.counts.push(0);
        if self.keep_nominal {
            self.nominal.push(NO_CELL);
        }
    }

    /// Appends the successor list of one more input (in input order) of the cell `own`.
    fn push_list(&mut self, over: &Overapproximation<'_>, own: CellId, reach: &BoxN) {
        let partition = over.partition();
        let Successors::Cells(range) = over.successors(reach) else {
            return self.push_inadmissible();
        };
        let before = self.succs.len();
        partition.for_each_in_range(&range, |id| self.succs.push(id));
        let list = &self.succs[before..];
        self.counts_so_far.add_pair(list.len(), list.binary_search(&own).is_ok());
        self.counts.push(list.len() as u32);
        if self.keep_nominal {
            self.nominal.push(partition.cell_of(&reach.centre()).map_or(NO_CELL, |c| c.0));
        }
    }
}

impl<'a> BoxRow<'a> {
    /// A row writing the pairs of `firsts` from the first on: their boxes into `extents` and,
    /// unless `nominal` is empty, their nominal cells into `nominal`. `firsts` and `extents` come
    /// all zeros (fresh from [`ZeroedArray`]): zeros are an inadmissible pair's entries, so the
    /// row writes nothing there for such a pair.
    fn new(firsts: &'a mut [u32], extents: &'a mut [u8], nominal: &'a mut [u32]) -> Self {
        let keep_nominal = !nominal.is_empty();
        debug_assert!(!keep_nominal || nominal.len() == firsts.len());
        debug_assert!(firsts.iter().all(|f| *f == 0) && extents.iter().all(|e| *e == 0));
        let (pairs, too_wide, counts_so_far, shapes) =
            (0, false, RelationCounts::default(), ShapeTally::default());
        let buckets = (u32::MAX, 0);
        BoxRow { firsts, extents, nominal, keep_nominal, pairs, too_wide, counts_so_far, shapes, buckets }
    }

    /// Whether every pair of the row has been written.
    fn is_full(&self) -> bool {
        self.pairs == self.firsts.len()
    }

    /// An inadmissible pair: its box entries stay zero.
    fn push_inadmissible(&mut self) {
        let pair = self.pairs;
        if self.keep_nominal {
            self.nominal[pair] = NO_CELL;
        }
        self.pairs += 1;
    }

    /// Writes the successor box of the reach box `[lo, hi]` of the next pair (in input order) of
    /// the cell whose grid index per axis is `own`.
    #[inline(always)]
    fn push_grid_box<const D: usize>(
        &mut self,
        over: &Overapproximation<'_>,
        (lookup, strides): (&GridLookup<'_, D>, &[usize; D]),
        own: &[usize; D],
        lo: &[f64; D],
        hi: &[f64; D],
    ) {
        let Some(range) = lookup.successor_grid_box(lo, hi) else {
            return self.push_inadmissible();
        };
        let (mut first, mut successors, mut self_loop) = (0, 1, true);
        let mut extents = [0u8; D];
        for i in 0..D {
            let (lo, hi) = range[i];
            let extent = hi - lo + 1;
            first += lo * strides[i];
            successors *= extent;
            self_loop &= (lo <= own[i]) & (own[i] <= hi);
            self.too_wide |= extent > usize::from(u8::MAX);
            extents[i] = extent.min(usize::from(u8::MAX)) as u8;
        }
        let pair = self.pairs;
        self.firsts[pair] = first as u32;
        self.extents[pair * D..(pair + 1) * D].copy_from_slice(&extents);
        self.counts_so_far.add_pair(successors, self_loop);
        if D <= MAX_INDEX_DIM {
            self.shapes.add(&extents);
            self.buckets = (self.buckets.0.min(first as u32), self.buckets.1.max(first as u32));
        }
        if self.keep_nominal {
            let centre: [f64; D] = std::array::from_fn(|i| 0.5 * (lo[i] + hi[i]));
            self.nominal[pair] = over.partition().cell_of(&centre).map_or(NO_CELL, |c| c.0);
        }
        self.pairs += 1;
    }

    /// [`BoxRow::push_grid_box`] for a box of `lo.len()` axes.
    fn push_grid_box_of(&mut self, over: &Overapproximation<'_>, own: &[usize], lo: &[f64], hi: &[f64]) {
        with_box_dim!(lo.len(), D => {
            let grid = (&over.grid_lookup::<D>(), as_array(&over.partition().strides()[..D]));
            self.push_grid_box::<D>(over, grid, as_array(own), as_array(lo), as_array(hi))
        });
    }
}

impl Rows<'_, '_> {
    fn push_inadmissible(&mut self) {
        match self {
            Rows::Lists(row) => row.push_inadmissible(),
            Rows::Boxes(row) => row.push_inadmissible(),
        }
    }
}

/// The first `D` elements of `slice` as an array.
#[inline(always)]
fn as_array<T, const D: usize>(slice: &[T]) -> &[T; D] {
    slice[..D].try_into().expect("at least D elements")
}

/// Appends the successors of one cell under every input to `row`: each reach box from the
/// cell's own integration, or from its class's motion when coordinates are invariant.
fn build_row(
    over: &Overapproximation<'_>,
    classes: Option<&ClassMotions>,
    cell: &Cell,
    rk4: &mut Rk4,
    rows: &mut Rows<'_, '_>,
) -> Result<()> {
    let dim = over.partition().dim();
    let translated = classes.map(|classes| (classes, classes.class_of(cell.id), over.nominal_start(cell)));
    let (mut lo, mut hi) = ([0.0f64; MAX_BOX_DIM], [0.0f64; MAX_BOX_DIM]);
    let own = match rows {
        Rows::Boxes(_) => grid_index(over.partition(), cell.id),
        Rows::Lists(_) => [0; MAX_BOX_DIM],
    };
    let own = &own[..dim];
    for input in over.inputs().input_ids() {
        match (&translated, &mut *rows) {
            (Some((classes, class, start)), Rows::Boxes(row)) => {
                let (displacement, radius) = classes.motion(*class, input);
                for i in 0..dim {
                    let centre = start[i] + displacement[i];
                    (lo[i], hi[i]) = (centre - radius[i], centre + radius[i]);
                }
                row.push_grid_box_of(over, own, &lo[..dim], &hi[..dim]);
            }
            (Some((classes, class, start)), Rows::Lists(row)) => {
                let (displacement, radius) = classes.motion(*class, input);
                let centre: Vec<f64> = start.iter().zip(displacement).map(|(s, d)| s + d).collect();
                row.push_list(over, cell.id, &BoxN::around(&centre, radius));
            }
            (None, Rows::Boxes(row)) => {
                over.reach_bounds(cell, input, rk4, &mut lo[..dim], &mut hi[..dim])?;
                row.push_grid_box_of(over, own, &lo[..dim], &hi[..dim]);
            }
            (None, Rows::Lists(row)) => row.push_list(over, cell.id, &over.reach_box(cell, input, rk4)?),
        }
    }
    Ok(())
}

/// The grid index per axis of a cell of a product grid (whose cell ids are its grid cells).
fn grid_index(partition: &Partition, id: CellId) -> [usize; MAX_BOX_DIM] {
    let mut own = [0usize; MAX_BOX_DIM];
    own.iter_mut().zip(partition.grid_indices(GridCell(id.0))).for_each(|(j, i)| *j = i);
    own
}

/// A worker's scratch: an RK4, a group of [`LANES`] cells, and their reach boxes under every
/// input (`[input][lane][axis]`).
struct Scratch {
    rk4: Rk4,
    cells: [Cell; LANES],
    lo: Vec<f64>,
    hi: Vec<f64>,
}

impl Scratch {
    fn new(partition: &Partition, n_inputs: usize) -> Self {
        let dim = partition.dim();
        Scratch {
            rk4: Rk4::new(dim),
            cells: std::array::from_fn(|_| partition.cell(CellId(0))),
            lo: vec![0.0; n_inputs * LANES * dim],
            hi: vec![0.0; n_inputs * LANES * dim],
        }
    }
}

/// [`build_row`] of the first `group` cells of the scratch, in order: box rows of a full group
/// integrated together ([`Overapproximation::reach_bounds_lanes`]), the same bits as one by one.
fn build_group(
    over: &Overapproximation<'_>,
    classes: Option<&ClassMotions>,
    scratch: &mut Scratch,
    group: usize,
    rows: &mut Rows<'_, '_>,
) -> Result<()> {
    let Scratch { rk4, cells, lo, hi } = scratch;
    let cells = &cells[..group];
    let (None, Rows::Boxes(row)) = (classes, &mut *rows) else {
        return cells.iter().try_for_each(|cell| build_row(over, classes, cell, rk4, rows));
    };
    let (dim, n_inputs) = (over.partition().dim(), over.inputs().n_inputs());
    let block = LANES * dim;
    for (input, (lo, hi)) in
        over.inputs().input_ids().zip(lo.chunks_exact_mut(block).zip(hi.chunks_exact_mut(block)))
    {
        over.reach_bounds_lanes(cells, input, rk4, lo, hi)?;
    }
    with_box_dim!(dim, D => push_group::<D>(over, cells, n_inputs, (lo, hi), row));
    Ok(())
}

/// The boxes of a group of cells of `D` axes, from their reach boxes `[input][lane][axis]`.
fn push_group<const D: usize>(
    over: &Overapproximation<'_>,
    cells: &[Cell],
    n_inputs: usize,
    (lo, hi): (&[f64], &[f64]),
    row: &mut BoxRow<'_>,
) {
    let (lo, hi) = (lo.as_chunks::<D>().0, hi.as_chunks::<D>().0);
    let axes = over.partition().axes();
    let (lookup, strides) = (over.grid_lookup::<D>(), *as_array(over.partition().strides()));
    let n_cells: [usize; D] = std::array::from_fn(|i| axes[i].n_cells());
    let mut own = [0; D];
    for (lane, cell) in cells.iter().enumerate() {
        // A group's cells mostly follow one another: the next grid index without a division.
        if lane > 0 && cell.id.0 == cells[lane - 1].id.0 + 1 {
            next_grid_index(&mut own, &n_cells);
        } else {
            own = *as_array(&grid_index(over.partition(), cell.id));
        }
        for input in 0..n_inputs {
            let at = input * LANES + lane;
            row.push_grid_box::<D>(over, (&lookup, &strides), &own, &lo[at], &hi[at]);
        }
    }
}

/// Advances a grid index of a row-major grid to the next cell: the last axis first, carrying.
#[inline(always)]
fn next_grid_index<const D: usize>(own: &mut [usize; D], n_cells: &[usize; D]) {
    for i in (0..D).rev() {
        own[i] += 1;
        if own[i] < n_cells[i] {
            return;
        }
        own[i] = 0;
    }
}

/// Figures of one abstraction build.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct AbstractionStats {
    /// Number of cells.
    pub cells: usize,
    /// Number of inputs.
    pub inputs: usize,
    /// Number of transitions (cell, input, successor).
    pub transitions: usize,
    /// Pairs (cell, input) with at least one successor.
    pub admissible_pairs: usize,
    /// Admissible pairs whose successors include the cell itself.
    pub self_loops: usize,
    /// Wall-clock seconds of the build.
    pub build_secs: f64,
    /// The part of `build_secs` that builds the pre relation ([`BoxPreIndex::build`] or
    /// [`PreLists::encode`]); the rest integrates and stores the posts.
    pub pre_secs: f64,
    /// Worker threads used.
    pub threads: usize,
    /// Pairs (cell, input) processed per second.
    pub pairs_per_sec: f64,
    /// Bytes held by the transition store (posts, the pre relation with its pointers, and each
    /// pair's nominal successor when it is kept).
    pub store_bytes: usize,
}

/// The post lists: explicit, or boxes of a product grid.
#[derive(Debug, Clone, PartialEq)]
enum Posts {
    /// Row pointers per pair `node * n_inputs + input` and the successors, ascending per row.
    Lists { ptr: Vec<usize>, cells: Vec<CellId> },
    /// Per pair the lowest cell of its box and `dim` extents (zeros: inadmissible).
    Boxes { firsts: ZeroedArray<u32>, extents: ZeroedArray<u8>, strides: Vec<u32>, shape: Vec<u32> },
}

/// The flags of one cell's inputs as bits, input `k` at bit `k`.
#[inline(always)]
fn input_bits(admissible: impl Iterator<Item = bool>) -> u64 {
    admissible.enumerate().fold(0, |bits, (k, on)| bits | (u64::from(on) << k))
}

impl Posts {
    fn bytes(&self) -> usize {
        match self {
            Posts::Lists { ptr, cells } => ptr.len() * size_of::<usize>() + cells.len() * size_of::<CellId>(),
            Posts::Boxes { firsts, extents, .. } => firsts.len() * size_of::<u32>() + extents.len(),
        }
    }

    /// Whether the pair has successors, without forming its post.
    #[inline]
    fn is_admissible(&self, pair: usize) -> bool {
        match self {
            Posts::Lists { ptr, .. } => ptr[pair + 1] > ptr[pair],
            Posts::Boxes { extents, strides, .. } => extents[pair * strides.len()] != 0,
        }
    }

    /// The relation's counts by one pass over the pairs.
    fn count(&self, n_inputs: usize) -> RelationCounts {
        let n_pairs = self.n_pairs();
        (0..n_pairs)
            .into_par_iter()
            .map(|pair| {
                let post = self.post(pair);
                let mut counts = RelationCounts::default();
                if !post.is_empty() {
                    counts.add_pair(post.len(), post.contains(CellId((pair / n_inputs) as u32)));
                }
                counts
            })
            .reduce(RelationCounts::default, RelationCounts::sum)
    }

    /// The number of pairs.
    fn n_pairs(&self) -> usize {
        match self {
            Posts::Lists { ptr, .. } => ptr.len() - 1,
            Posts::Boxes { firsts, .. } => firsts.len(),
        }
    }

    fn post(&self, pair: usize) -> Post<'_> {
        match self {
            Posts::Lists { ptr, cells } => Post::List(&cells[ptr[pair]..ptr[pair + 1]]),
            Posts::Boxes { firsts, extents, strides, shape } => {
                let dim = strides.len();
                let extents = &extents[pair * dim..(pair + 1) * dim];
                if extents[0] == 0 {
                    return Post::EMPTY;
                }
                Post::Box(GridBox { first: firsts[pair], extents, strides, shape })
            }
        }
    }

    /// Slabs of successor cells for encoding the pre lists: whole slices of the first axis for
    /// boxes (one pass over the boxes each), one slab for lists.
    fn slabs(&self, n_cells: usize) -> Vec<std::ops::Range<usize>> {
        match self {
            Posts::Lists { .. } => pre_lists::slabs(n_cells, n_cells.max(1), 1),
            Posts::Boxes { strides, .. } => {
                pre_lists::slabs(n_cells, strides[0] as usize, 4 * rayon::current_num_threads())
            }
        }
    }
}

/// The posts with, per slab of successors, the range of pairs whose box can reach it (boxes lie
/// near their cell, so each slab scans a few of the pairs rather than all).
struct SlabbedPosts<'a> {
    posts: &'a Posts,
    /// Per slab: its first successor and the range of pairs to scan.
    pair_ranges: Vec<(usize, std::ops::Range<usize>)>,
}

impl<'a> SlabbedPosts<'a> {
    fn new(posts: &'a Posts, slabs: &[std::ops::Range<usize>]) -> Self {
        let (firsts, extents, strides) = match posts {
            Posts::Lists { ptr, .. } => {
                let pair_ranges = slabs.iter().map(|s| (s.start, 0..ptr.len() - 1)).collect();
                return SlabbedPosts { posts, pair_ranges };
            }
            Posts::Boxes { firsts, extents, strides, .. } => (firsts, extents, strides),
        };
        let (dim, stride0) = (strides.len(), strides[0] as usize);
        let by_stride0 = DivU32::new(strides[0]);
        let empty = || vec![(usize::MAX, 0usize); slabs.len()];
        let widen = |mut a: Vec<(usize, usize)>, b: Vec<(usize, usize)>| {
            a.iter_mut().zip(b).for_each(|(a, b)| *a = (a.0.min(b.0), a.1.max(b.1)));
            a
        };
        // Per slab the lowest and one past the highest pair reaching it, over blocks of pairs in
        // parallel (min and max do not depend on the order of the blocks).
        let ranges = firsts
            .par_chunks(PAIR_BLOCK)
            .enumerate()
            .fold(empty, |mut ranges, (block, firsts)| {
                for (offset, first) in firsts.iter().enumerate() {
                    let pair = block * PAIR_BLOCK + offset;
                    let ext0 = usize::from(extents[pair * dim]);
                    if ext0 == 0 {
                        continue;
                    }
                    let lo = *first as usize;
                    let hi = (by_stride0.div_rem(*first).0 as usize + ext0) * stride0;
                    let from = slabs.partition_point(|s| s.end <= lo);
                    for s in (from..slabs.len()).take_while(|s| slabs[*s].start < hi) {
                        ranges[s] = (ranges[s].0.min(pair), ranges[s].1.max(pair + 1));
                    }
                }
                ranges
            })
            .reduce(empty, widen);
        let pair_ranges = slabs.iter().zip(ranges).map(|(s, (a, b))| (s.start, a.min(b)..b)).collect();
        SlabbedPosts { posts, pair_ranges }
    }
}

impl Transitions for SlabbedPosts<'_> {
    #[inline(always)]
    fn visit(&self, successors: std::ops::Range<usize>, sink: &mut impl PairSink) {
        let at = self.pair_ranges.partition_point(|(start, _)| *start < successors.start);
        let pairs = self.pair_ranges.get(at).map_or(0..0, |(_, r)| r.clone());
        self.posts.visit(successors, pairs, sink);
    }
}

impl Posts {
    /// Pushes the transitions of `pairs` into `successors` to `sink`, ascending.
    #[inline(always)]
    fn visit(
        &self,
        successors: std::ops::Range<usize>,
        pairs: std::ops::Range<usize>,
        sink: &mut impl PairSink,
    ) {
        match self {
            Posts::Lists { ptr, cells } => {
                for pair in pairs {
                    for s in &cells[ptr[pair]..ptr[pair + 1]] {
                        if successors.contains(&s.index()) {
                            sink.push(pair as u32, s.index());
                        }
                    }
                }
            }
            Posts::Boxes { firsts, extents, strides, .. } => {
                let (dim, stride0) = (strides.len(), strides[0] as usize);
                let by_stride0 = DivU32::new(strides[0]);
                let (slab_lo, slab_hi) = (successors.start / stride0, successors.end.div_ceil(stride0));
                for pair in pairs {
                    let first = &firsts[pair];
                    let ext = &extents[pair * dim..(pair + 1) * dim];
                    if ext[0] == 0 {
                        continue;
                    }
                    let lo0 = by_stride0.div_rem(*first).0 as usize;
                    let (from, to) = (lo0.max(slab_lo), (lo0 + usize::from(ext[0])).min(slab_hi));
                    if from >= to {
                        continue;
                    }
                    let mut clipped = [0u8; MAX_BOX_DIM];
                    clipped[..dim].copy_from_slice(ext);
                    clipped[0] = (to - from) as u8;
                    let start = *first as usize + (from - lo0) * stride0;
                    for_each_in_box(start, &clipped[..dim], strides, |s| sink.push(pair as u32, s));
                }
            }
        }
    }
}

/// Visits the grid indices of a box in ascending order: the last axis (stride 1) in a plain
/// loop, the others as an odometer that carries the base index along.
#[inline(always)]
fn for_each_in_box(first: usize, extents: &[u8], strides: &[u32], mut f: impl FnMut(usize)) {
    let last = extents.len() - 1;
    let run = usize::from(extents[last]);
    let mut offsets = [0u8; MAX_BOX_DIM];
    let mut base = first;
    loop {
        for s in base..base + run {
            f(s);
        }
        let mut axis = last;
        loop {
            if axis == 0 {
                return;
            }
            axis -= 1;
            base += strides[axis] as usize;
            offsets[axis] += 1;
            if offsets[axis] < extents[axis] {
                break;
            }
            base -= usize::from(extents[axis]) * strides[axis] as usize;
            offsets[axis] = 0;
        }
    }
}

/// The pre relation: lists per successor, or, for narrow boxes, the pairs bucketed by box.
#[derive(Debug, Clone, PartialEq)]
enum PreRelation {
    Lists(PreLists),
    Index(BoxPreIndex),
}

impl PreRelation {
    /// The pre relation of the posts: an index of the boxes where a query reads at most
    /// [`MAX_BUCKETS_PER_QUERY`](crate::abstraction::pre_index::MAX_BUCKETS_PER_QUERY) buckets,
    /// lists otherwise.
    /// `tally` is what the build counted of the boxes, if it did.
    fn of(posts: &Posts, n_cells: usize, tally: Option<BoxTally>) -> PreRelation {
        if let Posts::Boxes { firsts, extents, strides, shape } = posts
            && let Some(index) = BoxPreIndex::build_with_tally(firsts, extents, strides, shape, tally)
        {
            return PreRelation::Index(index);
        }
        let slabs = posts.slabs(n_cells);
        PreRelation::Lists(PreLists::encode(n_cells, &SlabbedPosts::new(posts, &slabs), &slabs))
    }

    fn bytes(&self) -> usize {
        match self {
            PreRelation::Lists(lists) => lists.bytes(),
            PreRelation::Index(index) => index.bytes(),
        }
    }
}

/// The transition relation: posts per pair (for the controller and exports) and the pre relation
/// (for the worklist fixed points).
#[derive(Debug, Clone, PartialEq)]
pub struct Abstraction {
    n_cells: usize,
    n_inputs: usize,
    posts: Posts,
    pre: PreRelation,
    /// Per pair, the cell of the nominal successor x(tau, s, u) (the reach box's centre);
    /// [`NO_CELL`] for inadmissible pairs and hand-built abstractions; empty when the build
    /// skipped them ([`NominalSuccessors::Skip`]).
    nominal: Vec<u32>,
    stats: AbstractionStats,
}

impl Abstraction {
    /// Builds the transition relation for every (cell, input) pair in parallel. The result does not
    /// depend on the number of threads. Records the nominal successors.
    pub fn build(over: &Overapproximation<'_>) -> Result<Self> {
        Abstraction::build_except(over, &[], NominalSuccessors::Keep)
    }

    /// [`Abstraction::build`], except that the cells with `skip[c]` get no transitions (SCOTS's
    /// `avoid`); an empty `skip` skips none. With invariant coordinates the nominal motions come
    /// from [`ClassMotions`], one integration per class and input. On a partition without zoom
    /// cells the posts are stored as boxes.
    pub fn build_except(
        over: &Overapproximation<'_>,
        skip: &[bool],
        nominal: NominalSuccessors,
    ) -> Result<Self> {
        let start = Instant::now();
        let partition = over.partition();
        let (n_cells, n_inputs) = (partition.n_cells(), over.inputs().n_inputs());
        check_pairs(n_cells, n_inputs)?;
        check_budget(over)?;
        let invariant = &over.params().invariant_coordinates;
        let classes = if invariant.is_empty() { None } else { Some(ClassMotions::new(over, invariant)?) };
        let store = if stores_boxes(partition) && n_cells > 0 {
            Some(build_box_store(over, classes.as_ref(), skip, nominal)?).filter(|s| !s.too_wide)
        } else {
            None
        };
        let mut abstraction = match store {
            Some(store) => Abstraction::from_box_store(partition, n_inputs, store),
            None => {
                let rows = build_list_rows(over, classes.as_ref(), skip, nominal)?;
                Abstraction::from_rows(n_cells, n_inputs, rows)
            }
        };
        let build_secs = start.elapsed().as_secs_f64();
        abstraction.stats.build_secs = build_secs;
        abstraction.stats.pairs_per_sec = (n_cells * n_inputs) as f64 / build_secs.max(1e-12);
        Ok(abstraction)
    }

    /// An abstraction from explicit transitions `(cell, input, successors)`, for hand-built examples
    /// and tests. Pairs not listed are inadmissible; successor lists are sorted and deduplicated.
    /// Fails if an id is out of range.
    pub fn from_transitions(
        n_cells: usize,
        n_inputs: usize,
        transitions: &[(u32, u32, Vec<u32>)],
    ) -> Result<Self> {
        let mut per_pair: Vec<Vec<CellId>> = vec![Vec::new(); n_cells * n_inputs];
        for (cell, input, succs) in transitions {
            let (c, u) = (*cell as usize, *input as usize);
            if c >= n_cells || u >= n_inputs || succs.iter().any(|s| *s as usize >= n_cells) {
                return Err(Error::invalid(
                    "transitions",
                    format!("({cell}, {input}, {succs:?}) has an id out of range"),
                ));
            }
            let row = &mut per_pair[c * n_inputs + u];
            row.extend(succs.iter().map(|s| CellId(*s)));
            row.sort_unstable();
            row.dedup();
        }
        let mut ptr = Vec::with_capacity(n_cells * n_inputs + 1);
        ptr.push(0);
        for row in &per_pair {
            ptr.push(ptr[ptr.len() - 1] + row.len());
        }
        let post = per_pair.concat();
        Ok(Abstraction::from_post_lists(n_cells, n_inputs, ptr, post, vec![None; n_cells * n_inputs]))
    }

    /// The store from per-cell list rows.
    fn from_rows(n_cells: usize, n_inputs: usize, rows: Vec<ListRow>) -> Self {
        let n_transitions: usize = rows.iter().map(|r| r.succs.len()).sum();
        let counts = rows.iter().fold(RelationCounts::default(), |a, r| a.sum(r.counts_so_far));
        let mut ptr = Vec::with_capacity(n_cells * n_inputs + 1);
        let mut cells = Vec::with_capacity(n_transitions);
        let mut nominal = Vec::with_capacity(n_cells * n_inputs);
        ptr.push(0);
        for row in rows {
            let mut offset = 0usize;
            for count in row.counts {
                offset += count as usize;
                ptr.push(cells.len() + offset);
            }
            cells.extend(row.succs);
            nominal.extend(row.nominal);
        }
        Abstraction::from_posts(n_cells, n_inputs, Posts::Lists { ptr, cells }, nominal, Some(counts), None)
    }

    /// The store from a box store built in place.
    fn from_box_store(partition: &Partition, n_inputs: usize, store: BoxStore) -> Self {
        let BoxStore { firsts, extents, nominal, counts, tally, .. } = store;
        let strides = partition.strides().iter().map(|s| *s as u32).collect();
        let shape = partition.axes().iter().map(|a| a.n_cells() as u32).collect();
        Abstraction::from_posts(
            partition.n_cells(),
            n_inputs,
            Posts::Boxes { firsts, extents, strides, shape },
            nominal,
            Some(counts),
            Some(tally),
        )
    }

    /// The compressed store from its post lists: `post_ptr` has one entry per pair
    /// `node * n_inputs + input` plus one, each list in `post` ascending. The nodes are cells for
    /// the delay-free model and abstract states for the time-delay model (whose store names state
    /// k `CellId(k)`).
    pub(crate) fn from_post_lists(
        n_cells: usize,
        n_inputs: usize,
        post_ptr: Vec<usize>,
        post: Vec<CellId>,
        nominal: Vec<Option<CellId>>,
    ) -> Self {
        let nominal = nominal.into_iter().map(|c| c.map_or(NO_CELL, |c| c.0)).collect();
        let posts = Posts::Lists { ptr: post_ptr, cells: post };
        Abstraction::from_posts(n_cells, n_inputs, posts, nominal, None, None)
    }

    /// Builds the pre relation and computes the figures; `counts` are the relation's counts and
    /// `tally` what the rows counted of their boxes if they counted it as they were built, else
    /// they are counted here.
    fn from_posts(
        n_cells: usize,
        n_inputs: usize,
        posts: Posts,
        nominal: Vec<u32>,
        counts: Option<RelationCounts>,
        tally: Option<BoxTally>,
    ) -> Self {
        let encoding = Instant::now();
        let pre = PreRelation::of(&posts, n_cells, tally);
        let pre_secs = encoding.elapsed().as_secs_f64();
        let RelationCounts { transitions, admissible_pairs, self_loops } =
            counts.unwrap_or_else(|| posts.count(n_inputs));
        let store_bytes = posts.bytes() + pre.bytes() + nominal.len() * size_of::<u32>();
        let stats = AbstractionStats {
            cells: n_cells,
            inputs: n_inputs,
            transitions,
            admissible_pairs,
            self_loops,
            build_secs: 0.0,
            pre_secs,
            threads: rayon::current_num_threads(),
            pairs_per_sec: 0.0,
            store_bytes,
        };
        Abstraction { n_cells, n_inputs, posts, pre, nominal, stats }
    }

    /// Number of cells.
    pub fn n_cells(&self) -> usize {
        self.n_cells
    }

    /// Number of inputs.
    pub fn n_inputs(&self) -> usize {
        self.n_inputs
    }

    /// Number of transitions.
    pub fn n_transitions(&self) -> usize {
        self.stats.transitions
    }

    /// The build's figures.
    pub fn stats(&self) -> &AbstractionStats {
        &self.stats
    }

    fn pair(&self, cell: CellId, input: InputId) -> usize {
        cell.index() * self.n_inputs + input.index()
    }

    /// The successors `Delta2(cell, input)`, ascending; empty if the input is inadmissible.
    pub fn post(&self, cell: CellId, input: InputId) -> Post<'_> {
        self.posts.post(self.pair(cell, input))
    }

    /// Whether the input is admissible at the cell (has successors).
    pub fn is_admissible(&self, cell: CellId, input: InputId) -> bool {
        self.posts.is_admissible(self.pair(cell, input))
    }

    /// Calls `f(admissible)` for every pair `cell * n_inputs + input` in that order: one linear
    /// pass over the store that allocates nothing (the start of the safety game).
    pub fn for_each_admissibility(&self, mut f: impl FnMut(bool)) {
        match &self.posts {
            Posts::Lists { ptr, .. } => ptr.windows(2).for_each(|w| f(w[1] > w[0])),
            Posts::Boxes { extents, strides, .. } => {
                extents.iter().step_by(strides.len()).for_each(|e| f(*e != 0))
            }
        }
    }

    /// Calls `f(bits)` for every cell in order, input `k` admissible at bit `k` of `bits`: the
    /// same pass with each cell's inputs gathered in a register (at most 64 inputs).
    pub fn for_each_cell_admissible_bits(&self, mut f: impl FnMut(u64)) {
        assert!(self.n_inputs <= 64, "{} inputs do not fit 64 bits", self.n_inputs);
        match (&self.posts, self.n_inputs) {
            (_, 0) => (0..self.n_cells).for_each(|_| f(0)),
            (Posts::Lists { ptr, .. }, n) => ptr
                .windows(n + 1)
                .step_by(n)
                .for_each(|rows| f(input_bits(rows.windows(2).map(|w| w[1] > w[0])))),
            (Posts::Boxes { extents, strides, .. }, n) => extents
                .chunks_exact(strides.len() * n)
                .for_each(|cell| f(input_bits(cell.iter().step_by(strides.len()).map(|e| *e != 0)))),
        }
    }

    /// The admissible inputs of a cell, ascending.
    pub fn admissible_inputs(&self, cell: CellId) -> impl Iterator<Item = InputId> + '_ {
        (0..self.n_inputs as u32).map(InputId).filter(move |u| self.is_admissible(cell, *u))
    }

    /// Calls `f(cell, input)` for every pair whose successors contain `succ`, each once:
    /// ascending by pair from lists, bucket by bucket from an index (the fixed points do not
    /// depend on the order). By a callback, so that an index's runs are read in tight loops.
    #[inline]
    pub fn for_each_pre(&self, succ: CellId, mut f: impl FnMut(CellId, InputId)) {
        let by_inputs = DivU32::new(self.n_inputs.max(1) as u32);
        let pair = |p| {
            let (cell, input) = by_inputs.div_rem(p);
            f(CellId(cell), InputId(input));
        };
        match &self.pre {
            PreRelation::Index(index) => index.for_each_pair(succ.0, pair),
            PreRelation::Lists(lists) => lists.pairs(succ.index()).for_each(pair),
        }
    }

    /// The pairs (cell, input) whose successors contain `succ`, in the order of
    /// [`Abstraction::for_each_pre`], collected (for tests and inspection; the games use that).
    pub fn pre(&self, succ: CellId) -> Vec<(CellId, InputId)> {
        let mut pre = Vec::new();
        self.for_each_pre(succ, |cell, input| pre.push((cell, input)));
        pre
    }

    /// The cell of the nominal successor of a pair (the centre of its reach box), if known.
    pub fn nominal_successor(&self, cell: CellId, input: InputId) -> Option<CellId> {
        let c = *self.nominal.get(self.pair(cell, input))?;
        (c != NO_CELL).then_some(CellId(c))
    }

    /// The number of successors of a pair (the counter of SCOTS's Algorithm 2).
    pub fn n_post(&self, cell: CellId, input: InputId) -> usize {
        self.post(cell, input).len()
    }

    /// The same relation in the same representation, ignoring timing figures (for determinism
    /// comparisons).
    pub fn same_relation(&self, other: &Abstraction) -> bool {
        self.n_cells == other.n_cells
            && self.n_inputs == other.n_inputs
            && self.posts == other.posts
            && self.pre == other.pre
            && self.nominal == other.nominal
    }
}

/// The successor lists of every cell, in parallel: one [`ListRow`] per chunk of [`ROW_CELLS`]
/// cells.
fn build_list_rows(
    over: &Overapproximation<'_>,
    classes: Option<&ClassMotions>,
    skip: &[bool],
    nominal: NominalSuccessors,
) -> Result<Vec<ListRow>> {
    let partition = over.partition();
    let (n_cells, n_inputs) = (partition.n_cells(), over.inputs().n_inputs());
    let task = crate::progress::Task::new("abstraction: cells", n_cells as u64);
    (0..n_cells.div_ceil(ROW_CELLS))
        .into_par_iter()
        .map_init(
            || Scratch::new(partition, n_inputs),
            |scratch, chunk| -> Result<ListRow> {
                let mut row = ListRow::with_capacity(ROW_CELLS * n_inputs, nominal);
                let built = build_chunk(over, classes, skip, scratch, chunk, &mut Rows::Lists(&mut row))?;
                task.advance(built as u64);
                Ok(row)
            },
        )
        .collect()
}

/// A box store built in place: each chunk of [`ROW_CELLS`] cells writes its pairs into its part
/// of the final arrays through a [`BoxRow`].
struct BoxStore {
    firsts: ZeroedArray<u32>,
    extents: ZeroedArray<u8>,
    nominal: Vec<u32>,
    counts: RelationCounts,
    /// The shapes of the admissible boxes in pair order (boxes of at most [`MAX_INDEX_DIM`]
    /// axes) and the buckets of each chunk's pairs.
    tally: BoxTally,
    /// A box had more than 255 cells along an axis: the build is redone with lists.
    too_wide: bool,
}

/// The posts of every cell as boxes, in parallel, written in place.
fn build_box_store(
    over: &Overapproximation<'_>,
    classes: Option<&ClassMotions>,
    skip: &[bool],
    nominal: NominalSuccessors,
) -> Result<BoxStore> {
    let partition = over.partition();
    let (n_cells, n_inputs, dim) = (partition.n_cells(), over.inputs().n_inputs(), partition.dim());
    let (n_pairs, row_pairs) = (n_cells * n_inputs, (ROW_CELLS * n_inputs).max(1));
    let (mut firsts, mut extents) = (ZeroedArray::new(n_pairs), ZeroedArray::new(n_pairs * dim));
    let keep = nominal == NominalSuccessors::Keep;
    let mut nominal_cells = if keep { vec![0u32; n_pairs] } else { Vec::new() };
    let n_chunks = n_cells.div_ceil(ROW_CELLS);
    let nominal_chunks: Vec<&mut [u32]> = if keep {
        nominal_cells.chunks_mut(row_pairs).collect()
    } else {
        (0..n_chunks).map(|_| Default::default()).collect()
    };
    let task = crate::progress::Task::new("abstraction: cells", n_cells as u64);
    let chunks: Vec<(RelationCounts, bool, ShapeTally, (u32, u32))> = firsts
        .par_chunks_mut(row_pairs)
        .zip(extents.par_chunks_mut(row_pairs * dim))
        .zip(nominal_chunks)
        .enumerate()
        .map_init(
            || Scratch::new(partition, n_inputs),
            |scratch, (chunk, ((firsts, extents), nominal))| {
                let mut row = BoxRow::new(firsts, extents, nominal);
                let built = build_chunk(over, classes, skip, scratch, chunk, &mut Rows::Boxes(&mut row))?;
                debug_assert!(row.is_full());
                task.advance(built as u64);
                Ok((row.counts_so_far, row.too_wide, row.shapes, row.buckets))
            },
        )
        .collect::<Result<_>>()?;
    let counts = chunks.iter().fold(RelationCounts::default(), |a, (c, ..)| a.sum(*c));
    let too_wide = chunks.iter().any(|(_, wide, ..)| *wide);
    let bounds = chunks.iter().map(|(.., buckets)| *buckets).collect();
    // The chunks in cell order: their tallies in pair order.
    let shapes = chunks.into_iter().fold(ShapeTally::default(), |a, (.., shapes, _)| a.then(shapes));
    let tally = BoxTally { shapes, buckets: BlockBuckets { block_pairs: row_pairs, bounds } };
    Ok(BoxStore { firsts, extents, nominal: nominal_cells, counts, tally, too_wide })
}

/// Appends the successors of the cells of `chunk` (the `chunk`-th run of [`ROW_CELLS`] cells) to
/// `rows` and returns the number of cells.
fn build_chunk(
    over: &Overapproximation<'_>,
    classes: Option<&ClassMotions>,
    skip: &[bool],
    scratch: &mut Scratch,
    chunk: usize,
    rows: &mut Rows<'_, '_>,
) -> Result<usize> {
    crate::interrupt::check("the abstraction")?;
    let partition = over.partition();
    let (n_cells, n_inputs) = (partition.n_cells(), over.inputs().n_inputs());
    let cells = chunk * ROW_CELLS..((chunk + 1) * ROW_CELLS).min(n_cells);
    // Cells wait in the scratch until a group of LANES is full or a skipped cell comes.
    let mut group = 0;
    for c in cells.clone() {
        if skip.get(c) == Some(&true) {
            build_group(over, classes, scratch, group, rows)?;
            group = 0;
            (0..n_inputs).for_each(|_| rows.push_inadmissible());
            continue;
        }
        partition.cell_into(CellId(c as u32), &mut scratch.cells[group]);
        group += 1;
        if group == LANES {
            build_group(over, classes, scratch, group, rows)?;
            group = 0;
        }
    }
    build_group(over, classes, scratch, group, rows)?;
    Ok(cells.len())
}

/// Pairs per block of the parallel scans over the store.
const PAIR_BLOCK: usize = 1 << 16;

/// Cells per row of the parallel build: enough to amortise a row's allocations.
const ROW_CELLS: usize = 256;

#[cfg(test)]
mod tests {
    use super::*;

    /// A shipped world of a box store (arm-log-fine: no zoom cells) and one of a list store
    /// (paper-zoom).
    const BOX_AND_LIST_WORLDS: [(&str, &str); 2] = [
        ("worlds/arm-log-fine.toml", include_str!("../../worlds/arm-log-fine.toml")),
        ("worlds/paper-zoom.toml", include_str!("../../worlds/paper-zoom.toml")),
    ];

    fn shipped_world(path: &str, text: &str) -> crate::world::World {
        crate::world::World::parse(text, std::path::Path::new(path)).expect("shipped world")
    }

    /// A shipped world's abstraction, built with its nominal successors.
    fn built(path: &str, text: &str) -> Abstraction {
        let world = shipped_world(path, text);
        Abstraction::build(&crate::job::synthesize::overapproximation(&world).expect("valid"))
            .expect("builds")
    }

    /// The counts the rows keep while they are built equal a count over the finished store, on
    /// a box store (arm-log-fine: no zoom cells) and a list store (paper-zoom), skipped cells
    /// (the vehicle's obstacles) included.
    #[test]
    fn counts_kept_by_the_rows_equal_a_count_of_the_store() {
        for (path, text) in BOX_AND_LIST_WORLDS {
            let world = shipped_world(path, text);
            let over = crate::job::synthesize::overapproximation(&world).expect("valid");
            let n_cells = world.partition.n_cells();
            let skip: Vec<bool> = (0..n_cells).map(|c| c % 7 == 3).collect();
            for skip in [&[][..], &skip[..]] {
                let a = Abstraction::build_except(&over, skip, NominalSuccessors::Keep).expect("builds");
                let counted = a.posts.count(a.n_inputs);
                let kept = RelationCounts {
                    transitions: a.stats.transitions,
                    admissible_pairs: a.stats.admissible_pairs,
                    self_loops: a.stats.self_loops,
                };
                assert_eq!(kept, counted, "{path}, {} skipped", skip.len());
                assert!(counted.self_loops > 0 && counted.transitions > counted.admissible_pairs, "{path}");
                assert_eq!(matches!(a.posts, Posts::Boxes { .. }), path.contains("arm"), "{path}");
            }
        }
    }

    /// Every stored box is the set of cells that the pair's reach box meets under the overflow
    /// semantics, as the general path finds them ([`Overapproximation::successors`]), on the
    /// 2-axis arm and a coarse 3-axis vehicle, with either overflow: the build's unrolled
    /// look-up of each dimension against the one for any partition.
    #[test]
    fn stored_boxes_are_the_cells_the_reach_boxes_meet() {
        let arm =
            ("worlds/arm-uniform-fine.toml", include_str!("../../worlds/arm-uniform-fine.toml").to_string());
        let vehicle = include_str!("../../worlds/scots-vehicle.toml");
        // Without its specification, whose target is smaller than a coarse cell.
        let vehicle =
            vehicle[..vehicle.find("[spec]").expect("a spec")].replace("eta = 0.2 }", "eta = 1.0 }");
        for (path, text) in [arm, ("worlds/scots-vehicle.toml (eta 1)", vehicle)] {
            for overflow in ["inadmissible", "clip"] {
                let text = text.replace("overflow = \"inadmissible\"", &format!("overflow = \"{overflow}\""));
                let world = shipped_world(path, &text);
                let over = crate::job::synthesize::overapproximation(&world).expect("valid");
                let a = Abstraction::build(&over).expect("builds");
                assert!(matches!(a.posts, Posts::Boxes { .. }), "{path}");
                let (partition, mut rk4) = (over.partition(), Rk4::new(world.partition.dim()));
                let mut admissible = 0;
                for cell in partition.cell_ids() {
                    for input in over.inputs().input_ids() {
                        let reach = over.reach_box(&partition.cell(cell), input, &mut rk4).expect("finite");
                        let mut expected = Vec::new();
                        if let Successors::Cells(range) = over.successors(&reach) {
                            partition.for_each_in_range(&range, |c| expected.push(c));
                        }
                        let stored: Vec<CellId> = a.post(cell, input).iter().collect();
                        assert_eq!(stored, expected, "{path}, {overflow}: cell {cell:?}, input {input:?}");
                        admissible += usize::from(!expected.is_empty());
                    }
                }
                assert!(admissible > 100, "{path}, {overflow}: {admissible} admissible pairs");
            }
        }
    }

    /// Both forms of the pre relation of a box store hold the same pairs for every cell: the
    /// index that the store keeps for arm-uniform-fine's boxes (at most 3 x 3 cells) and the
    /// lists it would fall back to. arm-log-fine's boxes near the dead zone span up to 14 x 13
    /// cells, so its store keeps the lists.
    #[test]
    fn index_and_lists_hold_the_same_pre_sets() {
        let (path, text) = BOX_AND_LIST_WORLDS[0];
        let log = built(path, text);
        assert!(matches!((&log.posts, &log.pre), (Posts::Boxes { .. }, PreRelation::Lists(_))));
        let a = built("worlds/arm-uniform-fine.toml", include_str!("../../worlds/arm-uniform-fine.toml"));
        let PreRelation::Index(index) = &a.pre else { panic!("arm-uniform-fine's boxes are narrow") };
        let slabs = a.posts.slabs(a.n_cells);
        let lists = PreLists::encode(a.n_cells, &SlabbedPosts::new(&a.posts, &slabs), &slabs);
        for cell in 0..a.n_cells {
            let mut from_index = index.pairs(cell as u32);
            from_index.sort_unstable();
            let from_lists: Vec<u32> = lists.pairs(cell).collect();
            assert_eq!(from_index, from_lists, "cell {cell}");
        }
        assert!(a.n_transitions() > 100_000);
        assert!(index.n_classes() >= 1, "a real world's common shapes have classes");
        // The index from the shapes the build tallied is the one the boxes give by themselves.
        let Posts::Boxes { firsts, extents, strides, shape } = &a.posts else { unreachable!() };
        assert_eq!(BoxPreIndex::build(firsts, extents, strides, shape).as_ref(), Some(index));
    }

    /// The linear pass over admissibility visits every pair once, in pair order, and agrees
    /// with the per-pair query, on a box store and a list store.
    #[test]
    fn admissibility_pass_equals_the_per_pair_query() {
        for (path, text) in BOX_AND_LIST_WORLDS {
            let a = built(path, text);
            let mut passed = Vec::new();
            a.for_each_admissibility(|admissible| passed.push(admissible));
            let queried: Vec<bool> = (0..a.n_cells() as u32)
                .flat_map(|c| (0..a.n_inputs() as u32).map(move |u| (c, u)))
                .map(|(c, u)| a.is_admissible(CellId(c), InputId(u)))
                .collect();
            assert_eq!(passed, queried, "{path}");
            assert!(passed.contains(&true) && passed.contains(&false), "{path}: both kinds of pair");
            let mut by_cells = Vec::new();
            a.for_each_cell_admissible_bits(|bits| {
                by_cells.extend((0..a.n_inputs()).map(|k| bits >> k & 1 == 1));
                assert_eq!(
                    bits.checked_shr(a.n_inputs() as u32).unwrap_or(0),
                    0,
                    "{path}: no bit past the inputs"
                );
            });
            assert_eq!(by_cells, queried, "{path}: by cells");
        }
    }

    /// The cells of a box by the odometer, against the product of its axis ranges.
    fn box_cells(first: usize, extents: &[u8], strides: &[u32]) -> Vec<usize> {
        let mut cells = Vec::new();
        for_each_in_box(first, extents, strides, |s| cells.push(s));
        cells
    }

    fn box_cells_by_product(first: usize, extents: &[u8], strides: &[u32]) -> Vec<usize> {
        let mut cells = vec![first];
        for (extent, stride) in extents.iter().zip(strides) {
            cells = cells
                .iter()
                .flat_map(|c| (0..usize::from(*extent)).map(move |k| c + k * *stride as usize))
                .collect();
        }
        cells.sort_unstable();
        cells
    }

    #[test]
    fn box_odometer_visits_a_hand_checked_box() {
        // A 2 x 3 x 2 box at grid index (1, 2, 3) of a 4 x 5 x 6 grid (strides 30, 6, 1).
        let first = 30 + 2 * 6 + 3;
        let expected = [45, 46, 51, 52, 57, 58, 75, 76, 81, 82, 87, 88];
        assert_eq!(box_cells(first, &[2, 3, 2], &[30, 6, 1]), expected);
        assert_eq!(box_cells(7, &[1], &[1]), [7]);
        assert_eq!(box_cells(7, &[3], &[1]), [7, 8, 9]);
    }

    proptest::proptest! {
        /// The odometer visits exactly the product of the axis ranges, ascending, in 1 to
        /// MAX_BOX_DIM axes, with extents up to 255 on the last axis.
        #[test]
        fn box_odometer_visits_the_product_ascending(
            extents in proptest::collection::vec(1u8..=5, 1..=MAX_BOX_DIM),
            last in proptest::prop_oneof![1u8..=5, 250u8..=255],
            first in 0usize..1000,
        ) {
            let mut extents = extents;
            let n = extents.len();
            extents[n - 1] = last;
            // Strides of a grid whose axes are one cell longer than the box's extents.
            let mut strides = vec![1u32; extents.len()];
            for i in (0..extents.len() - 1).rev() {
                strides[i] = strides[i + 1] * (u32::from(extents[i + 1]) + 1);
            }
            let cells = box_cells(first, &extents, &strides);
            proptest::prop_assert!(cells.windows(2).all(|w| w[0] < w[1]));
            proptest::prop_assert_eq!(cells, box_cells_by_product(first, &extents, &strides));
        }
    }

    #[test]
    fn from_transitions_rejects_bad_ids() {
        assert!(Abstraction::from_transitions(2, 1, &[(0, 0, vec![2])]).is_err());
        let a = Abstraction::from_transitions(2, 1, &[(0, 0, vec![1, 0, 1])]).expect("valid");
        assert_eq!(a.post(CellId(0), InputId(0)).to_vec(), [CellId(0), CellId(1)]);
        assert_eq!(a.stats().self_loops, 1);
    }
}
