//! The pre relation of a box store without a list per successor: the admissible pairs bucketed by
//! the lowest cell of their successor box, by one counting sort over the pairs. A box of extents
//! `e` that starts at grid index `f` holds the cell `c` exactly when `0 <= c_i - f_i < e_i` on
//! every axis, so the pairs leading to `c` are those of the buckets `c - o`, for every offset `o`
//! below the largest extent of each axis, whose own extents exceed `o`. Building it visits each
//! pair once where the [`PreLists`](crate::abstraction::pre_lists::PreLists) visit each
//! transition twice (DC-DC: 932,918 admissible pairs against 3,782,927 transitions); a query reads
//! the pairs of up to `prod(max extents)` buckets, more than its list holds.

use crate::math::DivU32;

/// The most axes an index serves: a pair's extents are packed into one `u32` beside it.
pub const MAX_INDEX_DIM: usize = 4;

/// The largest number of buckets a query may read: above it (wide boxes), the store keeps lists.
/// It also bounds every extent by 64, below the 128 that the packed comparison needs.
pub const MAX_BUCKETS_PER_QUERY: usize = 64;

/// Packs up to [`MAX_INDEX_DIM`] bytes into a `u32`, byte `i` at bits `8i..8i + 8`.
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

/// The admissible pairs of a box store, bucketed by the lowest cell of their box.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BoxPreIndex {
    /// Per cell, where its bucket starts in `pairs`, and the end (at most 2^28 pairs: `u32`).
    ptr: Vec<u32>,
    /// The admissible pairs with their packed extents, by bucket, ascending within each: a query
    /// reads them in one stream rather than the store's extents at random.
    pairs: Vec<(u32, u32)>,
    dim: usize,
    /// The largest extent of any box per axis.
    max_extents: [u8; MAX_INDEX_DIM],
    strides: [u32; MAX_INDEX_DIM],
    /// Division by each stride.
    by_strides: [DivU32; MAX_INDEX_DIM],
}

impl BoxPreIndex {
    /// The index of the boxes `firsts[p]` (lowest cell) and `extents[p * dim..(p + 1) * dim]` of
    /// every pair `p` (extent 0: inadmissible) on a grid of the given strides and shape, or
    /// `None` above [`MAX_INDEX_DIM`] axes, on strides that are not row-major (a query finds a
    /// cell's grid index by one division per axis), or if a query would read more than
    /// [`MAX_BUCKETS_PER_QUERY`] buckets.
    pub fn build(firsts: &[u32], extents: &[u8], strides: &[u32], shape: &[u32]) -> Option<BoxPreIndex> {
        let dim = strides.len();
        let row_major = (0..dim).all(|i| strides[i] == shape[i + 1..].iter().product::<u32>());
        if dim > MAX_INDEX_DIM || !row_major {
            return None;
        }
        let n_cells = shape.iter().map(|n| *n as usize).product::<usize>();
        let mut max_extents = [0u8; MAX_INDEX_DIM];
        let mut ptr = vec![0u32; n_cells + 1];
        for (first, extents) in firsts.iter().zip(extents.chunks_exact(dim)) {
            if extents[0] != 0 {
                ptr[*first as usize + 1] += 1;
                max_extents.iter_mut().zip(extents).for_each(|(m, e)| *m = (*m).max(*e));
            }
        }
        let buckets: usize = max_extents[..dim].iter().map(|e| usize::from(*e).max(1)).product();
        if buckets > MAX_BUCKETS_PER_QUERY {
            return None;
        }
        for c in 0..n_cells {
            ptr[c + 1] += ptr[c];
        }
        let mut fill = ptr[..n_cells].to_vec();
        let mut pairs = vec![(0u32, 0u32); ptr[n_cells] as usize];
        for (pair, (first, extents)) in firsts.iter().zip(extents.chunks_exact(dim)).enumerate() {
            if extents[0] != 0 {
                let at = &mut fill[*first as usize];
                pairs[*at as usize] = (pair as u32, pack(extents.iter().copied()));
                *at += 1;
            }
        }
        let mut index = BoxPreIndex {
            ptr,
            pairs,
            dim,
            max_extents,
            strides: [1; MAX_INDEX_DIM],
            by_strides: [DivU32::new(1); MAX_INDEX_DIM],
        };
        index.strides[..dim].copy_from_slice(strides);
        for (by, stride) in index.by_strides.iter_mut().zip(strides) {
            *by = DivU32::new(*stride);
        }
        Some(index)
    }

    /// The pairs whose box holds `cell`, bucket by bucket.
    pub fn pairs(&self, cell: u32) -> BoxPre<'_> {
        let (mut limits, mut rest) = ([0u8; MAX_INDEX_DIM], cell);
        for ((limit, by), max_extent) in
            limits.iter_mut().zip(&self.by_strides).zip(&self.max_extents).take(self.dim)
        {
            // Row-major strides, the last 1: the grid index on each axis by one division.
            let (own, r) = by.div_rem(rest);
            rest = r;
            *limit = u32::from(*max_extent).saturating_sub(1).min(own) as u8;
        }
        let mut pre = BoxPre {
            index: self,
            limits,
            offsets: [0; MAX_INDEX_DIM],
            offsets_plus_one: pack((0..self.dim).map(|_| 1)),
            bucket_cell: cell,
            bucket: &[],
            done: false,
        };
        pre.bucket = pre.bucket();
        pre
    }

    /// Bytes held.
    pub fn bytes(&self) -> usize {
        self.ptr.len() * size_of::<u32>() + self.pairs.len() * size_of::<(u32, u32)>()
    }
}

/// The pairs leading to one cell: an odometer over the offsets, the bucket they point to, and the
/// rest of that bucket.
#[derive(Debug, Clone)]
pub struct BoxPre<'a> {
    index: &'a BoxPreIndex,
    /// Per axis the largest offset read: one below the largest extent, and no further than the
    /// grid's edge.
    limits: [u8; MAX_INDEX_DIM],
    offsets: [u8; MAX_INDEX_DIM],
    /// The offsets plus one, packed for [`holds`].
    offsets_plus_one: u32,
    /// The cell `cell - offsets`, whose bucket is read.
    bucket_cell: u32,
    bucket: &'a [(u32, u32)],
    done: bool,
}

impl<'a> BoxPre<'a> {
    /// The pairs of the bucket of `bucket_cell`.
    fn bucket(&self) -> &'a [(u32, u32)] {
        let (ptr, b) = (&self.index.ptr, self.bucket_cell as usize);
        &self.index.pairs[ptr[b] as usize..ptr[b + 1] as usize]
    }

    /// Advances the odometer (the last axis fastest) with the bucket cell and the packed offsets;
    /// `false` past the last offsets.
    fn next_offsets(&mut self) -> bool {
        let index = self.index;
        for i in (0..index.dim).rev() {
            let (offset, stride) = (u32::from(self.offsets[i]), index.strides[i]);
            if self.offsets[i] < self.limits[i] {
                self.offsets[i] += 1;
                self.bucket_cell -= stride;
                self.offsets_plus_one += 1 << (8 * i);
                return true;
            }
            self.offsets[i] = 0;
            self.bucket_cell += offset * stride;
            self.offsets_plus_one -= offset << (8 * i);
        }
        false
    }
}

impl Iterator for BoxPre<'_> {
    type Item = u32;

    #[inline]
    fn next(&mut self) -> Option<u32> {
        loop {
            while let Some((&(pair, extents), rest)) = self.bucket.split_first() {
                self.bucket = rest;
                if holds(extents, self.offsets_plus_one) {
                    return Some(pair);
                }
            }
            if self.done || !self.next_offsets() {
                self.done = true;
                return None;
            }
            self.bucket = self.bucket();
        }
    }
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

    #[test]
    fn hand_checked_pre_on_a_line_and_a_square() {
        // A line of 6 cells; pair 0: cells 1-2, pair 1: inadmissible, pair 2: cell 2, pair 3: 2-4.
        let index = BoxPreIndex::build(&[1, 0, 2, 2], &[2, 0, 1, 3], &[1], &[6]).expect("narrow");
        let pre = |c| index.pairs(c).collect::<Vec<_>>();
        assert_eq!(
            (pre(0), pre(1), pre(2), pre(3), pre(5)),
            (vec![], vec![0], vec![2, 3, 0], vec![3], vec![])
        );
        // A 3 x 3 grid (strides 3, 1); pair 0: the 2 x 2 box at (1, 1), pair 1: the 1 x 2 box at (0, 0).
        let index = BoxPreIndex::build(&[4, 0], &[2, 2, 1, 2], &[3, 1], &[3, 3]).expect("narrow");
        let pre = |c| index.pairs(c).collect::<Vec<_>>();
        assert_eq!((pre(0), pre(1), pre(4), pre(8), pre(3)), (vec![1], vec![1], vec![0], vec![0], vec![]));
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

    proptest::proptest! {
        /// On random grids of 1 to 3 axes and random boxes inside them, the index's pre of every
        /// cell is the set of pairs whose box holds it, each pair once.
        #[test]
        fn pre_is_the_pairs_whose_box_holds_the_cell(
            shape in proptest::collection::vec(1u32..6, 1..4),
            boxes in proptest::collection::vec((0u32..1000, proptest::collection::vec(0u8..4, 3)), 0..40),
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
            let index = BoxPreIndex::build(&firsts, &extents, &strides, &shape).expect("extents below 4");
            let n_cells: u32 = shape.iter().product();
            for cell in 0..n_cells {
                let mut got: Vec<u32> = index.pairs(cell).collect();
                got.sort_unstable();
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
