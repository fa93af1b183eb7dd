//! The pre lists of a transition relation: for each successor cell, the pairs `cell * n_inputs +
//! input` that lead to it, ascending, delta-encoded as LEB128 varints (the first pair as its
//! delta from 0). Predecessors of a cell are its neighbours, so most deltas fit one or two bytes,
//! against four for a plain `u32` list; the worklist fixed points read each list once, front to
//! back.

use std::ops::Range;

use rayon::prelude::*;

/// Delta-varint pre lists, one per successor cell.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct PreLists {
    /// Byte offset of each cell's list, and the end.
    ptr: Vec<usize>,
    bytes: Vec<u8>,
}

/// Bytes of `v` as a LEB128 varint.
fn varint_len(v: u32) -> usize {
    match v {
        0..0x80 => 1,
        0x80..0x4000 => 2,
        0x4000..0x20_0000 => 3,
        0x20_0000..0x1000_0000 => 4,
        _ => 5,
    }
}

/// Writes `v` as a LEB128 varint at the front of `out` and returns its length: one and two
/// bytes (most deltas) inline, longer ones out of line.
#[inline(always)]
fn write_varint(out: &mut [u8], v: u32) -> usize {
    if v < 0x80 {
        out[0] = v as u8;
        1
    } else if v < 0x4000 {
        out[..2].copy_from_slice(&[(v as u8) | 0x80, (v >> 7) as u8]);
        2
    } else {
        write_long_varint(out, v)
    }
}

#[inline(never)]
fn write_long_varint(out: &mut [u8], mut v: u32) -> usize {
    let mut i = 0;
    while v >= 0x80 {
        out[i] = (v as u8) | 0x80;
        v >>= 7;
        i += 1;
    }
    out[i] = v as u8;
    i + 1
}

/// Receives the transitions of a [`Transitions::visit`], one `(pair, successor)` at a time. Its
/// implementations mark `push` `#[inline(always)]`, so that the visiting loops take their body in
/// place of a call per transition.
pub trait PairSink {
    /// One transition: `pair` leads to `successor`.
    fn push(&mut self, pair: u32, successor: usize);
}

/// Visits every transition whose successor lies in a range, pairs ascending. Implemented by the
/// store for its posts.
pub trait Transitions: Sync {
    /// Pushes the transitions into `successors` to `sink`.
    fn visit(&self, successors: Range<usize>, sink: &mut impl PairSink);
}

/// The first pass: the byte length of each list of a slab. The first pair of a list is its delta
/// from 0, so the encoding needs no first-pair test.
struct Sizer {
    first: usize,
    /// Per cell of the slab: bytes so far and the last pair. A list has at most one entry per
    /// pair, at most [`MAX_PAIRS`](crate::abstraction::store::MAX_PAIRS) = 2^28 of them, of at
    /// most 5 bytes each: its length fits a `u32`.
    lists: Vec<(u32, u32)>,
}

impl PairSink for Sizer {
    #[inline(always)]
    fn push(&mut self, pair: u32, successor: usize) {
        let (size, last) = &mut self.lists[successor - self.first];
        *size += varint_len(pair - *last) as u32;
        *last = pair;
    }
}

/// The second pass: writes each list of a slab into the slab's bytes.
struct Writer<'a> {
    first: usize,
    bytes: &'a mut [u8],
    /// Per cell of the slab: where its next varint goes and the last pair.
    lists: Vec<(usize, u32)>,
}

impl PairSink for Writer<'_> {
    #[inline(always)]
    fn push(&mut self, pair: u32, successor: usize) {
        let (fill, last) = &mut self.lists[successor - self.first];
        *fill += write_varint(&mut self.bytes[*fill..], pair - *last);
        *last = pair;
    }
}

impl PreLists {
    /// Encodes the pre lists of `n_cells` cells from the transitions, in parallel over `slabs`
    /// (contiguous, ascending ranges of successor cells that cover `0..n_cells`): one pass to size
    /// each list, one to write it.
    pub fn encode(n_cells: usize, transitions: &impl Transitions, slabs: &[Range<usize>]) -> PreLists {
        let sizes: Vec<Sizer> = slabs
            .par_iter()
            .map(|slab| {
                let mut sizer = Sizer { first: slab.start, lists: vec![(0, 0); slab.len()] };
                transitions.visit(slab.clone(), &mut sizer);
                sizer
            })
            .collect();
        let mut ptr = Vec::with_capacity(n_cells + 1);
        ptr.push(0usize);
        for (size, _) in sizes.iter().flat_map(|s| &s.lists) {
            ptr.push(ptr[ptr.len() - 1] + *size as usize);
        }
        drop(sizes);
        let mut bytes = vec![0u8; ptr[n_cells]];
        let mut chunks = Vec::with_capacity(slabs.len());
        let mut rest = bytes.as_mut_slice();
        for slab in slabs {
            let (chunk, tail) = rest.split_at_mut(ptr[slab.end] - ptr[slab.start]);
            chunks.push(chunk);
            rest = tail;
        }
        chunks.into_par_iter().zip(slabs.par_iter()).for_each(|(chunk, slab)| {
            let base = ptr[slab.start];
            let lists = ptr[slab.start..slab.end].iter().map(|p| (p - base, 0)).collect();
            transitions.visit(slab.clone(), &mut Writer { first: slab.start, bytes: chunk, lists });
        });
        PreLists { ptr, bytes }
    }

    /// The pairs leading to `cell`, ascending.
    pub fn pairs(&self, cell: usize) -> PairIter<'_> {
        PairIter { bytes: &self.bytes[self.ptr[cell]..self.ptr[cell + 1]], last: None }
    }

    /// Bytes held.
    pub fn bytes(&self) -> usize {
        self.bytes.len() + self.ptr.len() * size_of::<usize>()
    }
}

/// Ascending pairs of one pre list.
#[derive(Debug, Clone)]
pub struct PairIter<'a> {
    bytes: &'a [u8],
    last: Option<u32>,
}

impl Iterator for PairIter<'_> {
    type Item = u32;

    fn next(&mut self) -> Option<u32> {
        let (mut v, mut shift, mut i) = (0u32, 0u32, 0usize);
        loop {
            let b = *self.bytes.get(i)?;
            v |= u32::from(b & 0x7f) << shift;
            i += 1;
            if b < 0x80 {
                break;
            }
            shift += 7;
        }
        self.bytes = &self.bytes[i..];
        let pair = self.last.map_or(v, |last| last + v);
        self.last = Some(pair);
        Some(pair)
    }
}

/// Splits `0..n` into about `parts` contiguous ranges whose bounds are multiples of `step`.
pub fn slabs(n: usize, step: usize, parts: usize) -> Vec<Range<usize>> {
    let units = n.div_ceil(step.max(1)).max(1);
    let per = units.div_ceil(parts.max(1));
    (0..units)
        .step_by(per)
        .map(|u| (u * step).min(n)..((u + per) * step).min(n))
        .filter(|r| !r.is_empty())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Lists(Vec<(u32, usize)>);

    impl Transitions for Lists {
        fn visit(&self, successors: Range<usize>, sink: &mut impl PairSink) {
            for (pair, s) in &self.0 {
                if successors.contains(s) {
                    sink.push(*pair, *s);
                }
            }
        }
    }

    #[test]
    fn varints_round_trip_at_every_length() {
        let values =
            [0u32, 1, 127, 128, 16_383, 16_384, 2_097_151, 2_097_152, 268_435_455, 268_435_456, u32::MAX];
        for v in values {
            let mut out = [0u8; 5];
            let n = write_varint(&mut out, v);
            assert_eq!(n, varint_len(v), "{v}");
            let mut it = PairIter { bytes: &out[..n], last: None };
            assert_eq!((it.next(), it.next()), (Some(v), None), "{v}");
        }
    }

    #[test]
    fn pre_lists_invert_the_transitions_for_any_slabs() {
        // Pairs ascending, successors in any order, with large gaps.
        let t: Vec<(u32, usize)> =
            vec![(0, 2), (0, 3), (5, 2), (200, 0), (200, 2), (70_000, 2), (70_001, 4), (u32::MAX - 1, 0)];
        for parts in 1..=5 {
            let pre = PreLists::encode(5, &Lists(t.clone()), &slabs(5, 1, parts));
            for s in 0..5 {
                let expected: Vec<u32> = t.iter().filter(|(_, x)| *x == s).map(|(p, _)| *p).collect();
                assert_eq!(pre.pairs(s).collect::<Vec<_>>(), expected, "cell {s}, {parts} slabs");
            }
        }
    }

    #[test]
    fn slabs_cover_in_steps() {
        assert_eq!(slabs(10, 3, 2), vec![0..6, 6..10]);
        assert_eq!(slabs(10, 1, 20).len(), 10);
        assert_eq!(slabs(0, 1, 4), Vec::<Range<usize>>::new());
    }
}
