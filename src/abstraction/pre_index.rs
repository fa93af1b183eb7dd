//! The pre relation of a box store without a list per successor: the admissible pairs bucketed by
//! the lowest cell of their successor box, by a counting sort over the pairs. A box of extents
//! `e` that starts at grid index `f` holds the cell `c` exactly when `0 <= c_i - f_i < e_i` on
//! every axis, so the pairs leading to `c` are those of the buckets `c - o` for the offsets
//! `o < e`.
//!
//! Each common box shape (at least one pair per 4 cells) has buckets of its own: every pair of
//! its buckets `c - o`, `o < e`, holds `c`, and along the last axis (stride 1) those buckets lie
//! side by side, so a query reads `e_0 * ... * e_{d-2}` runs of pairs and tests none. The rare
//! shapes share one set of buckets, found through a bitmap of the occupied ones; a query reads
//! their rows below the largest extents and tests each pair's extents. DC-DC: one class (the
//! 2 x 2 boxes, 96 % of the pairs), the other 6 shapes mixed; the vehicle: all 8 shapes are
//! classes. Building it visits each pair twice (once more for the shapes, and on several threads
//! once more for the buckets of blocks of pairs, without the build's [`BoxTally`]) where the
//! [`PreLists`](crate::abstraction::pre_lists::PreLists) visit each transition twice (DC-DC:
//! 932,918 admissible pairs against 3,782,927 transitions).

use std::ops::Range;

use rayon::prelude::*;

use crate::math::DivU32;
use crate::zeroed::ZeroedArray;

/// The most axes an index serves: a pair's extents are packed into one `u32` beside it.
pub const MAX_INDEX_DIM: usize = 4;

/// The largest number of buckets a query may read: above it (wide boxes), the store keeps lists.
/// It also bounds every extent by 64, below the 128 that the packed comparison needs, and the
/// number of distinct shapes by 64.
pub const MAX_BUCKETS_PER_QUERY: usize = 64;

/// A shape has buckets of its own when it has at least one pair per this many cells: its bucket
/// pointers (4 bytes a cell) then cost at most 16 bytes per pair of the shape, and a query finds
/// on average at least one of its pairs per 4 buckets it reads.
const CELLS_PER_CLASS_PAIR: usize = 4;

/// Packs up to [`MAX_INDEX_DIM`] bytes into a `u32`, byte `i` at bits `8i..8i + 8`.
#[inline(always)]
fn pack(bytes: impl Iterator<Item = u8>) -> u32 {
    bytes.enumerate().fold(0, |packed, (i, b)| packed | (u32::from(b) << (8 * i)))
}

/// Whether every packed extent exceeds its packed offset, given the offsets plus one (bytes past
/// the axes: extents 0, offsets plus one 0). With every extent below 128 no byte borrows from the
/// next: `(e | 0x80) - (o + 1)` keeps its high bit exactly when `e >= o + 1`.
#[inline(always)]
fn holds(extents: u32, offsets_plus_one: u32) -> bool {
    const HIGH: u32 = 0x8080_8080;
    ((extents | HIGH) - offsets_plus_one) & HIGH == HIGH
}

/// The admissible pairs of a box store, bucketed by the lowest cell of their box: one set of
/// buckets per common shape, one for the rest.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BoxPreIndex {
    classes: Vec<ShapeClass>,
    /// `None` when every shape is a class.
    mixed: Option<MixedShapes>,
    dim: usize,
    strides: [u32; MAX_INDEX_DIM],
    /// Division by each stride.
    by_strides: [DivU32; MAX_INDEX_DIM],
}

/// The pairs whose boxes have one shape, by the lowest cell of their box.
#[derive(Debug, Clone, PartialEq, Eq)]
struct ShapeClass {
    /// The shape; 1 past the axes.
    extents: [u8; MAX_INDEX_DIM],
    /// Per cell, where its bucket starts in `pairs`, and the end (at most 2^32 - 1 pairs: `u32`).
    ptr: ZeroedArray<u32>,
    /// The pairs, by bucket, ascending within each.
    pairs: ZeroedArray<u32>,
}

/// The pairs of the shapes without a class, by the lowest cell of their box, each with that cell
/// and its extents packed: a query reads the buckets of a row in one stream and finds each
/// pair's offset on the last axis from its cell. Few buckets hold any, so they are found through
/// a bitmap of the occupied ones (80 KB on DC-DC, which stays in cache) rather than a pointer per
/// cell.
#[derive(Debug, Clone, PartialEq, Eq)]
struct MixedShapes {
    /// The largest extent of these boxes per axis; 1 past the axes.
    max_extents: [u8; MAX_INDEX_DIM],
    /// One bit per cell (and one past the last): whether its bucket holds a pair.
    occupied: Vec<u64>,
    /// Per word of `occupied`, the number of occupied buckets in the words before it.
    occupied_before: Vec<u32>,
    /// Per occupied bucket in cell order, where its pairs start; then the end.
    starts: Vec<u32>,
    pairs: Vec<MixedPair>,
}

/// A pair of [`MixedShapes`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
struct MixedPair {
    pair: u32,
    /// The lowest cell of its box (its bucket).
    first: u32,
    /// Its extents, packed.
    extents: u32,
}

impl MixedShapes {
    /// The buckets of `entries`, in pair order.
    fn new(n_cells: usize, max_extents: [u8; MAX_INDEX_DIM], entries: &[MixedPair]) -> Self {
        let mut occupied = vec![0u64; n_cells / 64 + 1];
        for entry in entries {
            occupied[entry.first as usize / 64] |= 1 << (entry.first % 64);
        }
        let mut occupied_before = Vec::with_capacity(occupied.len());
        let mut n_occupied = 0;
        for word in &occupied {
            occupied_before.push(n_occupied);
            n_occupied += word.count_ones();
        }
        let starts = vec![0; n_occupied as usize + 1];
        let mut mixed = MixedShapes { max_extents, occupied, occupied_before, starts, pairs: vec![] };
        for entry in entries {
            let rank = mixed.rank(entry.first);
            mixed.starts[rank + 1] += 1;
        }
        mixed.pairs = vec![MixedPair::default(); sizes_to_starts(&mut mixed.starts)];
        for entry in entries {
            let rank = mixed.rank(entry.first);
            let at = &mut mixed.starts[rank + 1];
            mixed.pairs[*at as usize] = *entry;
            *at += 1;
        }
        mixed
    }

    /// The number of occupied buckets before the bucket of `cell` (at most the number of cells).
    #[inline(always)]
    fn rank(&self, cell: u32) -> usize {
        let (word, bit) = (cell as usize / 64, cell % 64);
        let below = self.occupied[word] & ((1u64 << bit) - 1);
        (self.occupied_before[word] + below.count_ones()) as usize
    }

    /// The pairs of the buckets of the cells `first..=last` (fewer than 64), which lie side by
    /// side. Most such runs are empty: one look at the bitmap settles them without a rank.
    #[inline(always)]
    fn buckets(&self, first: u32, last: u32) -> &[MixedPair] {
        let (first_word, last_word) = (first as usize / 64, last as usize / 64);
        let (from_first, to_last) = (!0u64 << (first % 64), !0u64 >> (63 - last % 64));
        let occupied = if first_word == last_word {
            self.occupied[first_word] & from_first & to_last
        } else {
            self.occupied[first_word] & from_first | self.occupied[last_word] & to_last
        };
        if occupied == 0 {
            return &[];
        }
        &self.pairs[self.starts[self.rank(first)] as usize..self.starts[self.rank(last + 1)] as usize]
    }

    fn bytes(&self) -> usize {
        self.occupied.len() * size_of::<u64>()
            + (self.occupied_before.len() + self.starts.len()) * size_of::<u32>()
            + self.pairs.len() * size_of::<MixedPair>()
    }
}

/// Where a pair goes: a class, or the mixed buckets.
const MIXED: u8 = u8::MAX;

impl BoxPreIndex {
    /// The index of the boxes `firsts[p]` (lowest cell) and `extents[p * dim..(p + 1) * dim]` of
    /// every pair `p` (extent 0: inadmissible) on a grid of the given strides and shape, or
    /// `None` above [`MAX_INDEX_DIM`] axes, on strides that are not row-major (a query finds a
    /// cell's grid index by one division per axis, and a run of buckets needs stride 1 last), or
    /// if a query would read more than [`MAX_BUCKETS_PER_QUERY`] buckets.
    pub fn build(firsts: &[u32], extents: &[u8], strides: &[u32], shape: &[u32]) -> Option<BoxPreIndex> {
        BoxPreIndex::build_with_tally(firsts, extents, strides, shape, None)
    }

    /// [`BoxPreIndex::build`] from what the build counted of the boxes while writing them
    /// (`None`: counted here, in more passes over the pairs).
    pub fn build_with_tally(
        firsts: &[u32],
        extents: &[u8],
        strides: &[u32],
        shape: &[u32],
        tally: Option<BoxTally>,
    ) -> Option<BoxPreIndex> {
        let n_cells = shape.iter().map(|n| *n as usize).product::<usize>();
        let min_class_pairs = n_cells.div_ceil(CELLS_PER_CLASS_PAIR);
        BoxPreIndex::build_with(firsts, extents, strides, shape, min_class_pairs, tally)
    }

    /// [`BoxPreIndex::build_with_tally`] with a class for every shape of at least
    /// `min_class_pairs` pairs.
    fn build_with(
        firsts: &[u32],
        extents: &[u8],
        strides: &[u32],
        shape: &[u32],
        min_class_pairs: usize,
        tally: Option<BoxTally>,
    ) -> Option<BoxPreIndex> {
        let dim = strides.len();
        let row_major = (0..dim).all(|i| strides[i] == shape[i + 1..].iter().product::<u32>());
        if !row_major {
            return None;
        }
        let n_cells = shape.iter().map(|n| *n as usize).product::<usize>();
        let (classes, mixed) = match dim {
            1 => buckets::<1>(firsts, extents, n_cells, min_class_pairs, tally)?,
            2 => buckets::<2>(firsts, extents, n_cells, min_class_pairs, tally)?,
            3 => buckets::<3>(firsts, extents, n_cells, min_class_pairs, tally)?,
            4 => buckets::<4>(firsts, extents, n_cells, min_class_pairs, tally)?,
            _ => return None,
        };
        let mut index = BoxPreIndex {
            classes,
            mixed,
            dim,
            strides: [1; MAX_INDEX_DIM],
            by_strides: [DivU32::new(1); MAX_INDEX_DIM],
        };
        index.strides[..dim].copy_from_slice(strides);
        for (by, stride) in index.by_strides.iter_mut().zip(strides) {
            *by = DivU32::new(*stride);
        }
        Some(index)
    }

    /// Calls `f(pair)` for every pair whose box holds `cell`, each once: the runs of each class,
    /// then the mixed buckets.
    #[inline]
    pub fn for_each_pair(&self, cell: u32, mut f: impl FnMut(u32)) {
        let mut coords = [0u32; MAX_INDEX_DIM];
        let mut rest = cell;
        for (coord, by) in coords.iter_mut().zip(&self.by_strides).take(self.dim) {
            // Row-major strides, the last 1: the grid index on each axis by one division.
            (*coord, rest) = by.div_rem(rest);
        }
        let last = self.dim - 1;
        for class in &self.classes {
            let limits = offset_limits(&class.extents, &coords);
            self.for_each_row(cell, &limits, |row, _| {
                let first = (row - limits[last]) as usize;
                class.pairs[class.ptr[first] as usize..class.ptr[row as usize + 1] as usize]
                    .iter()
                    .for_each(|pair| f(*pair));
            });
        }
        if let Some(mixed) = &self.mixed {
            let limits = offset_limits(&mixed.max_extents, &coords);
            self.for_each_row(cell, &limits, |row, offsets_plus_one| {
                for entry in mixed.buckets(row - limits[last], row) {
                    // The offset on the last axis, plus one, beside the row's.
                    let offsets_plus_one = offsets_plus_one + ((row - entry.first + 1) << (8 * last));
                    if holds(entry.extents, offsets_plus_one) {
                        f(entry.pair);
                    }
                }
            });
        }
    }

    /// The pairs whose box holds `cell`, collected (for tests and inspection).
    pub fn pairs(&self, cell: u32) -> Vec<u32> {
        let mut pairs = Vec::new();
        self.for_each_pair(cell, |pair| pairs.push(pair));
        pairs
    }

    /// Calls `f(row, offsets plus one)` for every row `cell - sum_i o_i s_i` over the offsets
    /// `o_i <= limits[i]` of the axes before the last, the one before it fastest, with those
    /// offsets plus one packed for [`holds`] (0 on the last axis).
    #[inline(always)]
    fn for_each_row(&self, cell: u32, limits: &[u32; MAX_INDEX_DIM], mut f: impl FnMut(u32, u32)) {
        let rows = self.dim - 1;
        let (mut offsets, mut row) = ([0u32; MAX_INDEX_DIM], cell);
        let mut offsets_plus_one = pack((0..rows).map(|_| 1));
        'rows: loop {
            f(row, offsets_plus_one);
            // The odometer: the first axis from the back below its limit goes one further, the
            // axes after it back to offset 0.
            for i in (0..rows).rev() {
                if offsets[i] < limits[i] {
                    offsets[i] += 1;
                    row -= self.strides[i];
                    offsets_plus_one += 1 << (8 * i);
                    continue 'rows;
                }
                row += offsets[i] * self.strides[i];
                offsets_plus_one -= offsets[i] << (8 * i);
                offsets[i] = 0;
            }
            return;
        }
    }

    /// The number of box shapes with buckets of their own.
    pub fn n_classes(&self) -> usize {
        self.classes.len()
    }

    /// Bytes held.
    pub fn bytes(&self) -> usize {
        let classes: usize =
            self.classes.iter().map(|c| (c.ptr.len() + c.pairs.len()) * size_of::<u32>()).sum();
        let mixed = self.mixed.as_ref().map_or(0, MixedShapes::bytes);
        classes + mixed
    }
}

/// Turns the size of each bucket `c`, held at `ptr[c + 1]`, into its start, at the same place,
/// and returns the number of pairs. The filling pass advances `ptr[c + 1]` through bucket `c`,
/// after which bucket `c` is `ptr[c]..ptr[c + 1]`, with no second array of cursors.
fn sizes_to_starts(ptr: &mut [u32]) -> usize {
    sizes_to_starts_from(&mut ptr[1..], 0) as usize
}

/// Turns consecutive bucket sizes into their starts, the first at `start`, and returns the end
/// of the last.
fn sizes_to_starts_from(sizes: &mut [u32], mut start: u32) -> u32 {
    for size in sizes {
        (*size, start) = (start, start + *size);
    }
    start
}

/// The classes and the mixed buckets of the boxes of `D` axes, by a counting sort: one pass
/// counts the shapes (unless `tally` has them), one the buckets' sizes, one places the pairs. The
/// last two run in parallel over ranges of buckets (cells), each task reading the pairs that may
/// reach its range ([`pair_spans`], evened out by [`bucket_ranges`]) and keeping those that do,
/// and turning its part of the sizes into starts, so the index does not depend on the number of
/// threads. The mixed buckets are sorted beside the placing pass, on a thread that a range with
/// fewer pairs leaves free.
fn buckets<const D: usize>(
    firsts: &[u32],
    extents: &[u8],
    n_cells: usize,
    min_class_pairs: usize,
    tally: Option<BoxTally>,
) -> Option<(Vec<ShapeClass>, Option<MixedShapes>)> {
    let (extents, _) = extents.as_chunks::<D>();
    let n_ranges = rayon::current_num_threads().min(n_cells).max(1);
    let (tally, given) = match tally {
        Some(BoxTally { shapes, buckets }) => (shapes, buckets),
        None => (ShapeCounts::tally(extents), BlockBuckets::default()),
    };
    // One range needs no blocks.
    let blocks = match n_ranges > 1 && given.block_pairs == 0 {
        true => BlockBuckets::of(firsts, extents, SPAN_BLOCK),
        false => given,
    };
    debug_assert!(
        n_ranges <= 1 || blocks == BlockBuckets::of(firsts, extents, blocks.block_pairs),
        "the blocks given are not the boxes'"
    );
    // Past MAX_BUCKETS_PER_QUERY shapes the counts depend on how the pairs were split; both
    // sides are then None.
    debug_assert_eq!(
        ShapeCounts::<D>::of(tally.clone()).map(|counts| counts.shapes),
        ShapeCounts::<D>::of(ShapeCounts::tally(extents)).map(|counts| counts.shapes),
        "the tally given is not the boxes'"
    );
    let shapes = ShapeCounts::of(tally)?;
    let (mut classes, max_extents, class_of) = classes_of(&shapes, n_cells, min_class_pairs);
    let ranges = bucket_ranges(&blocks, n_cells, n_ranges);
    let spans = pair_spans(&blocks, firsts.len(), &ranges);
    let first_class = classes.first().map_or([u8::MAX; D], |c| std::array::from_fn(|i| c.extents[i]));
    let scan = PairScan { firsts, extents, shapes: &shapes, class_of, first_class, ranges, spans };
    let (mixed, range_pairs) = size_buckets(&mut classes, &scan);
    let ((), mixed) = rayon::join(
        || fill_buckets(&mut classes, &scan, &range_pairs),
        || (!mixed.is_empty()).then(|| MixedShapes::new(n_cells, max_extents, &mixed)),
    );
    Some((classes, mixed))
}

/// The classes (each shape of at least `min_class_pairs` pairs, its bucket pointers and pairs
/// zeroed), the largest extents of the other shapes, and each shape's class or [`MIXED`] by the
/// mixed-radix number of its extents.
fn classes_of<const D: usize>(
    shapes: &ShapeCounts<D>,
    n_cells: usize,
    min_class_pairs: usize,
) -> (Vec<ShapeClass>, [u8; MAX_INDEX_DIM], Vec<u8>) {
    let (mut classes, mut max_extents) = (Vec::new(), [1u8; MAX_INDEX_DIM]);
    let group: Vec<u8> = (shapes.shapes.iter())
        .map(|(e, n)| {
            if *n < min_class_pairs {
                max_extents.iter_mut().zip(e).for_each(|(m, e)| *m = (*m).max(*e));
                return MIXED;
            }
            let mut extents = [1; MAX_INDEX_DIM];
            extents[..D].copy_from_slice(e);
            classes.push(ShapeClass {
                extents,
                ptr: ZeroedArray::new(n_cells + 1),
                pairs: ZeroedArray::new(*n),
            });
            (classes.len() - 1) as u8
        })
        .collect();
    let class_of = shapes.id_of.iter().map(|id| group.get(usize::from(*id)).map_or(MIXED, |g| *g)).collect();
    (classes, max_extents, class_of)
}

/// The pairs as the sizing and filling passes read them: range of buckets by range, each
/// admissible pair with its class.
struct PairScan<'a, const D: usize> {
    firsts: &'a [u32],
    extents: &'a [[u8; D]],
    shapes: &'a ShapeCounts<D>,
    /// Each shape's class or [`MIXED`], by the mixed-radix number of its extents: one look-up a
    /// pair.
    class_of: Vec<u8>,
    /// The extents of class 0 (the first shape met of those with a class; DC-DC's only one),
    /// compared before the look-up in `class_of`; wider than any indexed box if there are no
    /// classes.
    first_class: [u8; D],
    /// The ranges of buckets, consecutive from bucket 0 ([`bucket_ranges`]).
    ranges: Vec<Range<usize>>,
    /// Per range, the pairs that may have their bucket in it ([`pair_spans`]).
    spans: Vec<Range<usize>>,
}

impl<const D: usize> PairScan<'_, D> {
    /// Calls `f(pair, offset of its bucket in range t, extents, class)` for every admissible pair
    /// whose bucket is in range `t`, in pair order.
    #[inline(always)]
    fn for_each(&self, t: usize, mut f: impl FnMut(u32, usize, &[u8; D], u8)) {
        let (pairs, lo, len) = (self.spans[t].clone(), self.ranges[t].start, self.ranges[t].len());
        let scanned = self.firsts[pairs.clone()].iter().zip(&self.extents[pairs.clone()]);
        for (pair, (first, e)) in (pairs.start..).zip(scanned) {
            let offset = (*first as usize).wrapping_sub(lo);
            if offset >= len {
                continue;
            }
            if *e == self.first_class {
                f(pair as u32, offset, e, 0);
            } else if e[0] != 0 {
                f(pair as u32, offset, e, self.class_of[self.shapes.radix(e)]);
            }
        }
    }
}

/// The sizing pass, range by range in parallel: each class bucket's size at `ptr[c + 1]`, the
/// pairs of the mixed shapes, in pair order within each bucket, and per range each class's
/// number of pairs.
fn size_buckets<const D: usize>(
    classes: &mut [ShapeClass],
    scan: &PairScan<'_, D>,
) -> (Vec<MixedPair>, Vec<Vec<u32>>) {
    let sizes = by_range(
        scan.spans.len(),
        classes.iter_mut().map(|class| split_into(&mut class.ptr[1..], &scan.ranges).into_iter()),
    );
    let ranges: Vec<(Vec<MixedPair>, Vec<u32>)> = (sizes.into_par_iter().enumerate())
        .map(|(t, mut sizes): (usize, Vec<&mut [u32]>)| {
            let (lo, mut mixed) = (scan.ranges[t].start, Vec::new());
            // The first class apart, its slice out of the loop's look-ups (DC-DC's only class).
            let (sizes0, rest): (&mut [u32], &mut [&mut [u32]]) = match sizes.split_first_mut() {
                Some((first, rest)) => (first, rest),
                None => (&mut [], &mut []),
            };
            scan.for_each(t, |pair, offset, e, class| match class {
                MIXED => mixed.push(MixedPair {
                    pair,
                    first: (lo + offset) as u32,
                    extents: pack(e.iter().copied()),
                }),
                0 => sizes0[offset] += 1,
                class => rest[usize::from(class) - 1][offset] += 1,
            });
            (mixed, sizes.iter().map(|sizes| sizes.iter().sum()).collect())
        })
        .collect();
    let (mixed, range_pairs): (Vec<_>, Vec<_>) = ranges.into_iter().unzip();
    // Each bucket lies in one range: the concatenation keeps each bucket in pair order.
    (mixed.concat(), range_pairs)
}

/// The filling pass, range by range in parallel, given each range's number of pairs per class:
/// the range's bucket sizes into starts ([`sizes_to_starts`] in parts), then every pair of a
/// class into its bucket, at the cursor left at `ptr[c + 1]`.
fn fill_buckets<const D: usize>(
    classes: &mut [ShapeClass],
    scan: &PairScan<'_, D>,
    range_pairs: &[Vec<u32>],
) {
    let fills = by_range(
        scan.spans.len(),
        (classes.iter_mut().enumerate())
            .map(|(k, class)| class.ranges(&scan.ranges, range_pairs.iter().map(|r| r[k])).into_iter()),
    );
    (fills.into_par_iter().enumerate()).for_each(|(t, mut fills)| {
        for (cursors, _, base) in &mut fills {
            sizes_to_starts_from(cursors, *base);
        }
        // The first class apart, as in the sizing pass.
        let mut no_class = (&mut [][..], &mut [][..], 0);
        let (fill0, rest) = match fills.split_first_mut() {
            Some((first, rest)) => (first, rest),
            None => (&mut no_class, &mut [][..]),
        };
        scan.for_each(t, |pair, offset, _, class| {
            let (cursors, pairs, base) = match class {
                MIXED => return,
                0 => &mut *fill0,
                class => &mut rest[usize::from(class) - 1],
            };
            let at = &mut cursors[offset];
            pairs[(*at - *base) as usize] = pair;
            *at += 1;
        });
    });
}

/// Pairs per block when the index finds the blocks' buckets itself ([`BlockBuckets::of`], without
/// the build's tally); 4 in unit tests, so that their few pairs make several.
const SPAN_BLOCK: usize = if cfg!(test) { 4 } else { 1 << 12 };

/// What a build counted of its boxes while writing them, which saves the index its passes over
/// the pairs to count them: the shapes, and the buckets of each block of pairs.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct BoxTally {
    /// The shapes of the admissible boxes, in pair order.
    pub shapes: ShapeTally,
    /// The buckets each block of pairs reaches.
    pub buckets: BlockBuckets,
}

/// Per block of `block_pairs` consecutive pairs (the last block may be shorter), the lowest and
/// the highest bucket (lowest cell of a box) of its admissible pairs; `(u32::MAX, 0)` if it has
/// none.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct BlockBuckets {
    /// Pairs per block (0: no blocks).
    pub block_pairs: usize,
    /// Per block, its lowest and highest bucket.
    pub bounds: Vec<(u32, u32)>,
}

impl BlockBuckets {
    /// The buckets of the blocks of `block_pairs` pairs, in parallel.
    fn of<const D: usize>(firsts: &[u32], extents: &[[u8; D]], block_pairs: usize) -> Self {
        let bounds = (firsts.par_chunks(block_pairs).zip(extents.par_chunks(block_pairs)))
            .map(|(firsts, extents)| {
                (firsts.iter().zip(extents).filter(|(_, e)| e[0] != 0))
                    .fold((u32::MAX, 0), |(lo, hi), (first, _)| (lo.min(*first), hi.max(*first)))
            })
            .collect();
        BlockBuckets { block_pairs, bounds }
    }
}

/// `slice` cut into consecutive parts of the lengths of `ranges`.
fn split_into<'a>(mut slice: &'a mut [u32], ranges: &[Range<usize>]) -> Vec<&'a mut [u32]> {
    (ranges.iter())
        .map(|range| {
            let (part, rest) = std::mem::take(&mut slice).split_at_mut(range.len());
            slice = rest;
            part
        })
        .collect()
}

/// `n_ranges` consecutive ranges of the `n_cells` buckets whose spans ([`pair_spans`]) are about
/// even: the least largest span, in blocks, for which ranges grown greedily from bucket 0 reach
/// the last bucket, by a search over that span. A range `a..b` spans at most the blocks from the
/// first whose highest bucket (or an earlier block's) is at least `a` to the last whose lowest
/// (or a later block's) is below `b`, and that bound is what is evened out. Where boxes lie near
/// their cells the ranges are about equal (the vehicle's two span 0.53 of the pairs each, equal
/// halves 0.54 and 0.52); DC-DC's two modes move boxes far apart, and equal halves span 0.60 and
/// 0.89 of the pairs, the evened ranges 0.74 each. Without blocks or with one range: equal
/// ranges.
fn bucket_ranges(blocks: &BlockBuckets, n_cells: usize, n_ranges: usize) -> Vec<Range<usize>> {
    let equal = || {
        let len = n_cells.div_ceil(n_ranges.max(1)).max(1);
        (0..n_ranges).map(|t| (t * len).min(n_cells)..((t + 1) * len).min(n_cells)).collect()
    };
    let bounds = &blocks.bounds;
    if n_ranges <= 1 || bounds.is_empty() {
        return equal();
    }
    // Per block, the highest bucket of it and the blocks before; the lowest of it and after.
    let highest_to: Vec<usize> = (bounds.iter())
        .scan(0, |m, (_, hi)| {
            *m = (*m).max(*hi as usize);
            Some(*m)
        })
        .collect();
    let mut lowest_from: Vec<usize> = (bounds.iter().rev())
        .scan(usize::MAX, |m, (lo, _)| {
            *m = (*m).min(*lo as usize);
            Some(*m)
        })
        .collect();
    lowest_from.reverse();
    // The blocks a range a..b may span: from the first with highest_to >= a to the last with
    // lowest_from < b (both arrays ascend).
    let span = |a: usize, b: usize| {
        let (first, last) = (highest_to.partition_point(|h| *h < a), lowest_from.partition_point(|l| *l < b));
        last.saturating_sub(first)
    };
    // Ranges grown from bucket 0, each as far as its span stays within `most`; None if they do
    // not reach the last bucket.
    let grown = |most: usize| -> Option<Vec<Range<usize>>> {
        let mut ranges = Vec::with_capacity(n_ranges);
        let mut a = 0;
        for _ in 0..n_ranges {
            // The furthest end b > a whose span is within `most` (span grows with b), at least a + 1.
            let (mut lo, mut hi) = ((a + 1).min(n_cells), n_cells);
            while lo < hi {
                let mid = lo + (hi - lo).div_ceil(2);
                if span(a, mid) <= most { lo = mid } else { hi = mid - 1 }
            }
            ranges.push(a..lo);
            a = lo;
        }
        (a == n_cells).then_some(ranges)
    };
    let (mut lo, mut hi) = (0, bounds.len());
    while lo < hi {
        let mid = lo + (hi - lo) / 2;
        if grown(mid).is_some() { hi = mid } else { lo = mid + 1 }
    }
    grown(lo).unwrap_or_else(equal)
}

/// Per range of buckets, the pairs that may have their bucket in it: from the first to the last
/// block whose buckets meet the range. Boxes lie near their cell, so each range's task scans
/// about its share of the pairs rather than all of them. One range: all pairs, without looking
/// at the blocks.
fn pair_spans(blocks: &BlockBuckets, n_pairs: usize, ranges: &[Range<usize>]) -> Vec<Range<usize>> {
    if ranges.len() <= 1 {
        return vec![0..n_pairs; ranges.len()];
    }
    let (bounds, block_pairs) = (&blocks.bounds, blocks.block_pairs);
    debug_assert_eq!(bounds.len(), n_pairs.div_ceil(block_pairs.max(1)), "a bound per block");
    (ranges.iter())
        .map(|buckets| {
            let meets = |(lo, hi): &(u32, u32)| (*lo as usize) < buckets.end && *hi as usize >= buckets.start;
            match (bounds.iter().position(meets), bounds.iter().rposition(meets)) {
                (Some(a), Some(b)) => a * block_pairs..((b + 1) * block_pairs).min(n_pairs),
                _ => 0..0,
            }
        })
        .collect()
}

/// Per range of buckets, one part of each class: `per_class` yields, per class, its parts range
/// by range, `n_ranges` of them (a range gets a task even without classes: its mixed pairs).
fn by_range<P>(n_ranges: usize, per_class: impl Iterator<Item = impl Iterator<Item = P>>) -> Vec<Vec<P>> {
    let mut by_range: Vec<Vec<P>> = (0..n_ranges).map(|_| Vec::new()).collect();
    for parts in per_class {
        by_range.iter_mut().zip(parts).for_each(|(range, part)| range.push(part));
    }
    by_range
}

impl ShapeClass {
    /// Per range of buckets, given its number of pairs: the sizes of its buckets (which the
    /// filling pass turns into cursors), its part of `pairs`, and where that part starts.
    fn ranges(
        &mut self,
        ranges: &[Range<usize>],
        range_pairs: impl Iterator<Item = u32>,
    ) -> Vec<(&mut [u32], &mut [u32], u32)> {
        let (mut rest, mut start): (&mut [u32], u32) = (&mut self.pairs, 0);
        (split_into(&mut self.ptr[1..], ranges).into_iter().zip(range_pairs))
            .map(|(sizes, n)| {
                let (part, after) = std::mem::take(&mut rest).split_at_mut(n as usize);
                rest = after;
                start += n;
                (sizes, part, start - n)
            })
            .collect()
    }
}

/// The shapes of admissible boxes and their counts, in the order first met, tallied as the boxes
/// come: neighbouring pairs mostly share a shape, so a run of one shape is counted in a register
/// and added when the shape changes. The build tallies its boxes as it writes them, which saves
/// the index a pass over the pairs ([`BoxPreIndex::build_with_tally`]).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ShapeTally {
    /// Each shape (its extents packed by [`pack`]) and its number of pairs, in the order first
    /// met, without the current run.
    shapes: Vec<(u32, usize)>,
    /// The current run's shape and length (0: none).
    run_shape: u32,
    run: usize,
    /// A shape after the [`MAX_BUCKETS_PER_QUERY`]-th came: no index (the counts kept then
    /// depend on how the pairs were split into tallies).
    too_many: bool,
}

impl ShapeTally {
    /// Counts one admissible box of at most [`MAX_INDEX_DIM`] axes (every extent at least 1).
    #[inline(always)]
    pub fn add(&mut self, extents: &[u8]) {
        debug_assert!(extents.len() <= MAX_INDEX_DIM && extents.iter().all(|e| *e > 0));
        let shape = pack(extents.iter().copied());
        if shape == self.run_shape {
            self.run += 1;
        } else {
            self.end_run();
            (self.run_shape, self.run) = (shape, 1);
        }
    }

    /// The tally of these pairs followed by `next`'s.
    pub fn then(mut self, mut next: ShapeTally) -> ShapeTally {
        self.end_run();
        next.end_run();
        for (shape, n) in next.shapes {
            self.count(shape, n);
        }
        self.too_many |= next.too_many;
        self
    }

    /// The tally of the admissible boxes among `extents`, in order.
    fn of<const D: usize>(extents: &[[u8; D]]) -> ShapeTally {
        let mut tally = ShapeTally::default();
        extents.iter().filter(|e| e[0] != 0).for_each(|e| tally.add(e));
        tally
    }

    /// Adds the current run to the shapes.
    fn end_run(&mut self) {
        if self.run > 0 {
            self.count(self.run_shape, self.run);
            (self.run_shape, self.run) = (0, 0);
        }
    }

    fn count(&mut self, shape: u32, n: usize) {
        if let Some(k) = self.shapes.iter().position(|(s, _)| *s == shape) {
            self.shapes[k].1 += n;
        } else if self.shapes.len() == MAX_BUCKETS_PER_QUERY {
            self.too_many = true;
        } else {
            self.shapes.push((shape, n));
        }
    }
}

/// The distinct box shapes of `D` axes of the admissible pairs and their counts.
struct ShapeCounts<const D: usize> {
    /// Each shape and its number of pairs, in the order first met.
    shapes: Vec<([u8; D], usize)>,
    /// The largest extent per axis, and each shape's position in `shapes` by the mixed-radix
    /// number of its extents over them: `id_of[radix]`.
    max_extents: [u8; D],
    id_of: Vec<u8>,
}

impl<const D: usize> ShapeCounts<D> {
    /// The tally of the admissible boxes (extents 0: inadmissible), in parallel over chunks of
    /// pairs merged in order.
    fn tally(extents: &[[u8; D]]) -> ShapeTally {
        let chunk = extents.len().div_ceil(rayon::current_num_threads()).max(1);
        (extents.par_chunks(chunk).map(ShapeTally::of)).reduce(ShapeTally::default, ShapeTally::then)
    }

    /// The shapes of a tally, or `None` if a query would read more than
    /// [`MAX_BUCKETS_PER_QUERY`] buckets (which also bounds the number of shapes).
    fn of(tally: ShapeTally) -> Option<Self> {
        let tally = tally.then(ShapeTally::default());
        if tally.too_many {
            return None;
        }
        let unpack = |shape: u32| -> [u8; D] { std::array::from_fn(|i| (shape >> (8 * i)) as u8) };
        let shapes: Vec<([u8; D], usize)> = tally.shapes.iter().map(|(s, n)| (unpack(*s), *n)).collect();
        let mut max_extents = [1u8; D];
        for (s, _) in &shapes {
            max_extents.iter_mut().zip(s).for_each(|(m, e)| *m = (*m).max(*e));
        }
        let buckets: usize = max_extents.iter().map(|e| usize::from(*e)).product();
        if buckets > MAX_BUCKETS_PER_QUERY {
            return None;
        }
        let mut counts = ShapeCounts { shapes, max_extents, id_of: vec![MIXED; buckets] };
        for k in 0..counts.shapes.len() {
            let radix = counts.radix(&counts.shapes[k].0);
            counts.id_of[radix] = k as u8;
        }
        Some(counts)
    }

    /// The mixed-radix number of a shape, below [`MAX_BUCKETS_PER_QUERY`].
    #[inline(always)]
    fn radix(&self, extents: &[u8; D]) -> usize {
        (extents.iter().zip(&self.max_extents)).fold(0, |r, (e, m)| r * usize::from(*m) + usize::from(*e) - 1)
    }
}

/// Per axis the largest offset a query reads: one below the extent, and no further than the
/// grid's edge.
#[inline(always)]
fn offset_limits(extents: &[u8; MAX_INDEX_DIM], coords: &[u32; MAX_INDEX_DIM]) -> [u32; MAX_INDEX_DIM] {
    std::array::from_fn(|i| (u32::from(extents[i]) - 1).min(coords[i]))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The cells of a box, by brute force over the grid.
    fn box_holds(first: u32, extents: &[u8], strides: &[u32], shape: &[u32], cell: u32) -> bool {
        (0..strides.len()).all(|i| {
            let index = |g: u32| (g / strides[i]) % shape[i];
            let (at, lo) = (index(cell), index(first));
            at >= lo && at - lo < u32::from(extents[i])
        })
    }

    /// Every split of the shapes, as the least pairs of a class: all classes, the default
    /// (`None`), all mixed.
    const SPLITS: [Option<usize>; 3] = [Some(0), None, Some(usize::MAX)];

    fn build_split(
        firsts: &[u32],
        extents: &[u8],
        strides: &[u32],
        shape: &[u32],
        split: Option<usize>,
    ) -> BoxPreIndex {
        match split {
            None => BoxPreIndex::build(firsts, extents, strides, shape),
            Some(min_class_pairs) => {
                BoxPreIndex::build_with(firsts, extents, strides, shape, min_class_pairs, None)
            }
        }
        .expect("narrow")
    }

    fn sorted(mut pairs: Vec<u32>) -> Vec<u32> {
        pairs.sort_unstable();
        pairs
    }

    #[test]
    fn hand_checked_pre_on_a_line_and_a_square() {
        for split in SPLITS {
            // A line of 6 cells; pair 0: cells 1-2, pair 1: inadmissible, pair 2: cell 2, pair 3: 2-4.
            let index = build_split(&[1, 0, 2, 2], &[2, 0, 1, 3], &[1], &[6], split);
            let pre = |c| sorted(index.pairs(c));
            assert_eq!(
                (pre(0), pre(1), pre(2), pre(3), pre(5)),
                (vec![], vec![0], vec![0, 2, 3], vec![3], vec![]),
                "split {split:?}"
            );
            // A 3 x 3 grid (strides 3, 1); pair 0: the 2 x 2 box at (1, 1), pair 1: the 1 x 2 box
            // at (0, 0), pair 2: the 2 x 1 box at (0, 2).
            let index = build_split(&[4, 0, 2], &[2, 2, 1, 2, 2, 1], &[3, 1], &[3, 3], split);
            let pre = |c| sorted(index.pairs(c));
            assert_eq!(
                (pre(0), pre(1), pre(2), pre(4), pre(5), pre(8), pre(3)),
                (vec![1], vec![1], vec![2], vec![0], vec![0, 2], vec![0], vec![]),
                "split {split:?}"
            );
        }
    }

    #[test]
    fn common_shapes_get_classes_and_rare_ones_share_the_mixed_buckets() {
        // 8 cells on a line: three pairs of extent 2 (at least 8 / 4), one of extent 3.
        let index = BoxPreIndex::build(&[0, 2, 4, 1], &[2, 2, 2, 3], &[1], &[8]).expect("narrow");
        assert_eq!((index.n_classes(), index.mixed.is_some()), (1, true));
        assert_eq!(sorted(index.pairs(2)), vec![1, 3]);
        assert_eq!(sorted(index.pairs(3)), vec![1, 3]);
        assert_eq!(sorted(index.pairs(4)), vec![2]);
    }

    #[test]
    fn wide_boxes_five_axes_and_column_major_strides_are_refused() {
        assert!(BoxPreIndex::build(&[0], &[65], &[1], &[100]).is_none());
        assert!(BoxPreIndex::build(&[0], &[64], &[1], &[100]).is_some());
        assert!(BoxPreIndex::build(&[0], &[1; 5], &[1; 5], &[1; 5]).is_none());
        // Column-major strides of a 2 x 3 grid.
        assert!(BoxPreIndex::build(&[0], &[1, 1], &[1, 2], &[2, 3]).is_none());
        assert!(BoxPreIndex::build(&[0], &[1, 1], &[3, 1], &[2, 3]).is_some());
    }

    /// A hand-counted tally: runs of one shape, a shape met again after another, inadmissible
    /// pairs skipped, and the same pairs tallied in two parts and merged.
    #[test]
    fn tally_counts_shapes_in_the_order_first_met() {
        let extents: [[u8; 2]; 7] = [[2, 2], [2, 2], [0, 0], [1, 3], [2, 2], [0, 0], [1, 3]];
        let whole = ShapeTally::of(&extents).then(ShapeTally::default());
        assert_eq!(whole.shapes, vec![(0x0202, 3), (0x0301, 2)]);
        for split in 0..=extents.len() {
            let (a, b) = extents.split_at(split);
            assert_eq!(ShapeTally::of(a).then(ShapeTally::of(b)), whole, "split at {split}");
        }
        let counts = ShapeCounts::<2>::of(whole).expect("narrow");
        assert_eq!(counts.shapes, vec![([2, 2], 3), ([1, 3], 2)]);
        assert_eq!(counts.max_extents, [2, 3]);
        // One shape too many: no index.
        let many: Vec<[u8; 2]> = (1..=8).flat_map(|i| (1..=9).map(move |j| [i, j])).collect();
        assert_eq!(many.len(), MAX_BUCKETS_PER_QUERY + 8);
        assert!(ShapeTally::of(&many).too_many);
        assert!(
            ShapeTally::of(&many[..MAX_BUCKETS_PER_QUERY]).then(ShapeTally::default()).shapes.len() == 64
        );
    }

    /// The packed test against the plain one, for every extent and offset an index allows.
    #[test]
    fn packed_holds_is_the_plain_comparison() {
        for (e, o) in (0..=64u8).flat_map(|e| (0..64u8).map(move |o| (e, o))) {
            for axis in 0..MAX_INDEX_DIM {
                // The other axes hold (extent 64 over offset 0).
                let extents = pack((0..MAX_INDEX_DIM).map(|i| if i == axis { e } else { 64 }));
                let offsets = pack((0..MAX_INDEX_DIM).map(|i| if i == axis { o + 1 } else { 1 }));
                assert_eq!(holds(extents, offsets), o < e, "extent {e}, offset {o}, axis {axis}");
            }
        }
    }

    /// Boxes two cells above their pairs' cells: equal halves of 8 buckets would span 1 and 3
    /// of the 4 blocks of 2 pairs, the evened ranges 0..6 and 6..8 span 2 each.
    #[test]
    fn bucket_ranges_even_out_the_spans() {
        let blocks = BlockBuckets { block_pairs: 2, bounds: vec![(2, 3), (4, 5), (6, 7), (7, 7)] };
        assert_eq!(pair_spans(&blocks, 8, &[0..4, 4..8]), vec![0..2, 2..8]);
        let ranges = bucket_ranges(&blocks, 8, 2);
        assert_eq!(ranges, vec![0..6, 6..8]);
        assert_eq!(pair_spans(&blocks, 8, &ranges), vec![0..4, 4..8]);
        // One range, or no blocks: equal ranges.
        assert_eq!(bucket_ranges(&blocks, 8, 1), vec![0..8]);
        assert_eq!(bucket_ranges(&BlockBuckets::default(), 8, 3), vec![0..3, 3..6, 6..8]);
        // Blocks without pairs ((u32::MAX, 0)) reach no range.
        let blocks = BlockBuckets { block_pairs: 2, bounds: vec![(0, 1), (u32::MAX, 0), (6, 7)] };
        assert_eq!(bucket_ranges(&blocks, 8, 2), vec![0..6, 6..8]);
        assert_eq!(pair_spans(&blocks, 6, &[0..6, 6..8]), vec![0..2, 4..6]);
    }

    /// Thread pools of one and three threads: the index must not depend on the count.
    fn pools() -> &'static (rayon::ThreadPool, rayon::ThreadPool) {
        static POOLS: std::sync::OnceLock<(rayon::ThreadPool, rayon::ThreadPool)> =
            std::sync::OnceLock::new();
        POOLS.get_or_init(|| {
            let pool = |n| rayon::ThreadPoolBuilder::new().num_threads(n).build().expect("a pool");
            (pool(1), pool(3))
        })
    }

    proptest::proptest! {
        /// On random grids of 1 to 3 axes, random boxes inside them and random splits of the
        /// shapes into classes and mixed buckets, the index's pre of every cell is the set of
        /// pairs whose box holds it, each pair once, and the index is the same on the default
        /// pool as on 1 and 3 threads.
        #[test]
        fn pre_is_the_pairs_whose_box_holds_the_cell(
            shape in proptest::collection::vec(1u32..6, 1..4),
            boxes in proptest::collection::vec((0u32..1000, proptest::collection::vec(0u8..4, 3)), 0..40),
            min_class_pairs in 0usize..12,
        ) {
            let dim = shape.len();
            let mut strides = vec![1u32; dim];
            for i in (0..dim.saturating_sub(1)).rev() {
                strides[i] = strides[i + 1] * shape[i + 1];
            }
            let (mut firsts, mut extents) = (Vec::new(), Vec::new());
            for (seed, e) in &boxes {
                // A box inside the grid: its lowest index per axis from the seed, its extents cut
                // at the edge; any extent 0 makes the pair inadmissible.
                let mut first = 0;
                let admissible = e[..dim].iter().all(|x| *x > 0);
                for i in 0..dim {
                    let lo = (seed / (i as u32 + 1)) % shape[i];
                    first += lo * strides[i];
                    let ext = if admissible { u32::from(e[i]).min(shape[i] - lo) as u8 } else { 0 };
                    extents.push(ext);
                }
                firsts.push(first);
            }
            let build = || BoxPreIndex::build_with(&firsts, &extents, &strides, &shape, min_class_pairs, None);
            let index = build().expect("extents below 4");
            // The shapes tallied as a build would, in two runs of pairs merged, and the buckets of
            // blocks of 3 pairs give the same index, on 3 threads too.
            let tally = |pairs: std::ops::Range<usize>| {
                let mut tally = ShapeTally::default();
                pairs.map(|p| &extents[p * dim..(p + 1) * dim]).filter(|e| e[0] != 0).for_each(|e| tally.add(e));
                tally
            };
            let half = firsts.len() / 2;
            let bounds = (0..firsts.len().div_ceil(3))
                .map(|b| {
                    (3 * b..(3 * b + 3).min(firsts.len()))
                        .filter(|p| extents[p * dim] != 0)
                        .fold((u32::MAX, 0), |(lo, hi), p| (lo.min(firsts[p]), hi.max(firsts[p])))
                })
                .collect();
            let tallied = BoxTally {
                shapes: tally(0..half).then(tally(half..firsts.len())),
                buckets: BlockBuckets { block_pairs: 3, bounds },
            };
            let from_tally =
                || BoxPreIndex::build_with(&firsts, &extents, &strides, &shape, min_class_pairs, Some(tallied.clone()));
            let (one, three) = pools();
            proptest::prop_assert_eq!(from_tally(), Some(index.clone()), "from a tally");
            proptest::prop_assert_eq!(three.install(from_tally), Some(index.clone()), "from a tally on three threads");
            proptest::prop_assert_eq!(one.install(build), Some(index.clone()), "on one thread");
            proptest::prop_assert_eq!(three.install(build), Some(index.clone()), "on three threads");
            let n_cells: u32 = shape.iter().product();
            for cell in 0..n_cells {
                let got = sorted(index.pairs(cell));
                let expected: Vec<u32> = (0..firsts.len() as u32)
                    .filter(|p| {
                        let e = &extents[*p as usize * dim..(*p as usize + 1) * dim];
                        e[0] != 0 && box_holds(firsts[*p as usize], e, &strides, &shape, cell)
                    })
                    .collect();
                proptest::prop_assert_eq!(got, expected, "cell {}", cell);
            }
        }
    }
}
