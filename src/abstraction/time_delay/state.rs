//! Abstract states of the time-delay model and their packed keys. A state is
//! `(newest cell, older entries, pending inputs)`: the newest entry is the cell of `x(t)`; the
//! older entries, oldest first, are the levels of the history segments (sound rule) or the cells
//! of the older knots (the paper's rule); the pending inputs, oldest first, are the inputs sent
//! but not yet applied (THEORY.md 9.2-9.3). A key packs the three into one `u128`, so that states
//! can be hash-consed cheaply.

use crate::abstraction::inputs::InputId;
use crate::error::{Error, Result};
use crate::space::grid::CellId;

/// An abstract state of the time-delay model: an index into its state table.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize)]
pub struct StateId(pub u32);

impl StateId {
    /// The id as an index.
    pub fn index(self) -> usize {
        self.0 as usize
    }

    /// The node of the transition store that stands for this state.
    pub fn node(self) -> CellId {
        CellId(self.0)
    }

    /// The state a node of the transition store stands for.
    pub fn of_node(node: CellId) -> Self {
        StateId(node.0)
    }
}

/// A state, unpacked.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StateView {
    /// The cell of the newest knot `x(t)`.
    pub newest: CellId,
    /// Older entries, oldest first: level ids (sound rule) or knot cells (paper rule).
    pub older: Vec<u32>,
    /// Pending inputs, oldest first (the first is applied over the next period).
    pub pending: Vec<InputId>,
}

impl StateView {
    /// The state after one period under the chosen `input`, landing in `cell`, with `new_entry`
    /// appended to the older entries: every list shifts by one (THEORY.md 9.6, 9.9).
    pub fn shifted(&self, cell: CellId, new_entry: Option<u32>, input: InputId) -> StateView {
        let mut older = self.older.clone();
        if let Some(entry) = new_entry {
            older.remove(0);
            older.push(entry);
        }
        let mut pending = self.pending.clone();
        if !pending.is_empty() {
            pending.remove(0);
            pending.push(input);
        }
        StateView { newest: cell, older, pending }
    }

    /// The input applied over the next period if `input` is chosen now: the oldest pending one,
    /// or `input` itself without an input delay.
    pub fn applied(&self, input: InputId) -> InputId {
        self.pending.first().copied().unwrap_or(input)
    }
}

/// Bit widths of the fields of a packed key.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StateCodec {
    n_older: usize,
    n_pending: usize,
    cell_bits: u32,
    entry_bits: u32,
    input_bits: u32,
}

fn bits_for(count: u64) -> u32 {
    (64 - count.saturating_sub(1).leading_zeros()).max(1)
}

impl StateCodec {
    /// A codec for `n_older` entries below `entry_limit` and `n_pending` inputs, over
    /// `n_cells` cells and `n_inputs` inputs; fails if a key needs more than 128 bits.
    pub fn new(
        n_cells: usize,
        n_older: usize,
        entry_limit: u64,
        n_pending: usize,
        n_inputs: usize,
    ) -> Result<Self> {
        let codec = StateCodec {
            n_older,
            n_pending,
            cell_bits: bits_for(n_cells as u64),
            entry_bits: bits_for(entry_limit),
            input_bits: bits_for(n_inputs as u64),
        };
        let total = codec.cell_bits as usize
            + n_older * codec.entry_bits as usize
            + n_pending * codec.input_bits as usize;
        if total > 128 {
            return Err(Error::TooLarge {
                what: "the bits of an abstract state (cell, history entries, pending inputs)".into(),
                count: total as u128,
                limit: 128,
            });
        }
        Ok(codec)
    }

    /// The largest entry value plus one.
    pub fn entry_limit(&self) -> u64 {
        1u64 << self.entry_bits.min(63)
    }

    /// Packs a state (entries below [`entry_limit`](Self::entry_limit)).
    pub fn pack(&self, state: &StateView) -> u128 {
        self.pack_parts(state.newest, &state.older, &state.pending)
    }

    /// Packs the state `(newest, older, pending)` given by its parts.
    pub fn pack_parts(&self, newest: CellId, older: &[u32], pending: &[InputId]) -> u128 {
        let mut key = u128::from(newest.0);
        let mut shift = self.cell_bits;
        for e in older {
            key |= u128::from(*e) << shift;
            shift += self.entry_bits;
        }
        for u in pending {
            key |= u128::from(u.0) << shift;
            shift += self.input_bits;
        }
        key
    }

    /// The key of `state.shifted(cell, new_entry, input)` ([`StateView::shifted`]), packed
    /// without building the shifted state (the build packs one per transition).
    pub fn pack_shifted(
        &self,
        state: &StateView,
        cell: CellId,
        new_entry: Option<u32>,
        input: InputId,
    ) -> u128 {
        let mut key = u128::from(cell.0);
        let mut shift = self.cell_bits;
        let kept_older = &state.older[usize::from(new_entry.is_some()).min(state.older.len())..];
        for e in kept_older.iter().chain(new_entry.as_ref()) {
            key |= u128::from(*e) << shift;
            shift += self.entry_bits;
        }
        if let Some((_, kept_pending)) = state.pending.split_first() {
            for u in kept_pending.iter().chain(std::iter::once(&input)) {
                key |= u128::from(u.0) << shift;
                shift += self.input_bits;
            }
        }
        key
    }

    /// Unpacks a key.
    pub fn unpack(&self, key: u128) -> StateView {
        let field = |shift: u32, bits: u32| ((key >> shift) & ((1u128 << bits) - 1)) as u32;
        let newest = CellId(field(0, self.cell_bits));
        let mut shift = self.cell_bits;
        let mut older = Vec::with_capacity(self.n_older);
        for _ in 0..self.n_older {
            older.push(field(shift, self.entry_bits));
            shift += self.entry_bits;
        }
        let mut pending = Vec::with_capacity(self.n_pending);
        for _ in 0..self.n_pending {
            pending.push(InputId(field(shift, self.input_bits)));
            shift += self.input_bits;
        }
        StateView { newest, older, pending }
    }
}

/// A fast hasher for packed keys (a multiply-xorshift mix; the keys are not adversarial).
#[derive(Debug, Clone, Copy, Default)]
pub struct KeyHasher(u64);

impl std::hash::Hasher for KeyHasher {
    fn finish(&self) -> u64 {
        self.0
    }

    fn write(&mut self, bytes: &[u8]) {
        for b in bytes {
            self.0 = (self.0 ^ u64::from(*b)).wrapping_mul(0x100_0000_01b3);
        }
    }

    fn write_u128(&mut self, v: u128) {
        let mixed = (v as u64) ^ ((v >> 64) as u64).rotate_left(29);
        let mut z = mixed.wrapping_add(0x9e37_79b9_7f4a_7c15);
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        self.0 = z ^ (z >> 31);
    }
}

/// A hash map keyed by packed states.
pub type KeyMap<V> = std::collections::HashMap<u128, V, std::hash::BuildHasherDefault<KeyHasher>>;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_round_trip() {
        let codec = StateCodec::new(3721, 2, 1 << 16, 1, 25).expect("fits");
        let state = StateView { newest: CellId(3720), older: vec![7, 65535], pending: vec![InputId(24)] };
        assert_eq!(codec.unpack(codec.pack(&state)), state);
        assert!(StateCodec::new(1 << 30, 8, 1 << 16, 8, 1 << 10).is_err());
    }

    /// THEORY.md 9.9: knot j + 1 becomes knot j, and the input buffer is FIFO.
    #[test]
    fn shifting_moves_every_entry_one_place_and_pending_is_fifo() {
        let s = StateView { newest: CellId(4), older: vec![1, 2, 3], pending: vec![InputId(7), InputId(8)] };
        assert_eq!(s.applied(InputId(9)), InputId(7));
        let t = s.shifted(CellId(5), Some(6), InputId(9));
        assert_eq!(
            t,
            StateView { newest: CellId(5), older: vec![2, 3, 6], pending: vec![InputId(8), InputId(9)] }
        );
        assert_eq!(t.applied(InputId(0)), InputId(8));
        let free = StateView { newest: CellId(1), older: vec![], pending: vec![] };
        assert_eq!(free.applied(InputId(3)), InputId(3));
        assert_eq!(free.shifted(CellId(2), None, InputId(3)).older, Vec::<u32>::new());
    }

    /// Packing a shifted state directly gives the key of the shifted state, with and without an
    /// appended entry, pending inputs and older entries.
    #[test]
    fn packing_a_shift_equals_packing_the_shifted_state() {
        let codec = StateCodec::new(100, 3, 64, 2, 10).expect("fits");
        let with_both =
            StateView { newest: CellId(4), older: vec![1, 2, 3], pending: vec![InputId(7), InputId(8)] };
        let (c, u) = (CellId(99), InputId(9));
        for entry in [None, Some(0), Some(63)] {
            let expected = codec.pack(&with_both.shifted(c, entry, u));
            assert_eq!(codec.pack_shifted(&with_both, c, entry, u), expected, "{entry:?}");
        }
        let free_codec = StateCodec::new(100, 0, 1, 0, 10).expect("fits");
        let free = StateView { newest: CellId(4), older: vec![], pending: vec![] };
        assert_eq!(free_codec.pack_shifted(&free, c, None, u), free_codec.pack(&free.shifted(c, None, u)));
    }
}
