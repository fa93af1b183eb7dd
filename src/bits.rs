//! Fixed-size sets of node ids as bits, 64 to a word: the games' target and winning sets over
//! the nodes of a model (cells, or the states of a time-delay model, which run to 10^8). A
//! `Vec<bool>` spends a byte per node; these spend a bit.

/// A set of ids `0..len` as bits.
#[derive(Clone, PartialEq, Eq, Default)]
pub struct NodeSet {
    words: Vec<u64>,
    len: usize,
}

impl std::fmt::Debug for NodeSet {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "NodeSet {{ len: {}, members: {} }}", self.len, self.count())
    }
}

impl NodeSet {
    /// The empty set over `len` ids.
    pub fn new(len: usize) -> Self {
        NodeSet { words: vec![0; len.div_ceil(64)], len }
    }

    /// The set of every id `0..len`.
    pub fn full(len: usize) -> Self {
        let mut set = NodeSet { words: vec![u64::MAX; len.div_ceil(64)], len };
        set.clear_tail();
        set
    }

    /// The ids where `member(id)` holds.
    pub fn from_fn(len: usize, mut member: impl FnMut(usize) -> bool) -> Self {
        let mut set = NodeSet::new(len);
        for (w, word) in set.words.iter_mut().enumerate() {
            let base = w * 64;
            for bit in 0..64.min(len - base) {
                *word |= u64::from(member(base + bit)) << bit;
            }
        }
        set
    }

    /// The members of a membership vector.
    pub fn from_mask(mask: &[bool]) -> Self {
        NodeSet::from_fn(mask.len(), |i| mask[i])
    }

    /// The number of ids the set ranges over.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether it ranges over no ids.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Whether `id` is a member (false past the end).
    #[inline]
    pub fn contains(&self, id: usize) -> bool {
        self.words.get(id / 64).is_some_and(|w| w >> (id % 64) & 1 == 1)
    }

    /// Adds `id` (< len).
    #[inline]
    pub fn insert(&mut self, id: usize) {
        self.words[id / 64] |= 1 << (id % 64);
    }

    /// Removes `id` (< len).
    #[inline]
    pub fn remove(&mut self, id: usize) {
        self.words[id / 64] &= !(1 << (id % 64));
    }

    /// Number of members.
    pub fn count(&self) -> usize {
        self.words.iter().map(|w| w.count_ones() as usize).sum()
    }

    /// The members, ascending.
    pub fn iter(&self) -> impl Iterator<Item = usize> + '_ {
        self.words.iter().enumerate().flat_map(|(w, word)| Bits(*word).map(move |b| w * 64 + b))
    }

    /// The intersection with `other` (the same length).
    pub fn and(&self, other: &NodeSet) -> NodeSet {
        debug_assert_eq!(self.len, other.len);
        NodeSet { words: self.words.iter().zip(&other.words).map(|(a, b)| a & b).collect(), len: self.len }
    }

    /// As a membership vector.
    pub fn to_mask(&self) -> Vec<bool> {
        (0..self.len).map(|i| self.contains(i)).collect()
    }

    /// The words, 64 ids each, the last one's bits past `len` zero.
    pub fn words(&self) -> &[u64] {
        &self.words
    }

    fn clear_tail(&mut self) {
        if !self.len.is_multiple_of(64)
            && let Some(last) = self.words.last_mut()
        {
            *last &= (1u64 << (self.len % 64)) - 1;
        }
    }
}

/// The set bits of a word, ascending.
#[derive(Debug, Clone, Copy)]
pub struct Bits(pub u64);

impl Iterator for Bits {
    type Item = usize;

    #[inline]
    fn next(&mut self) -> Option<usize> {
        if self.0 == 0 {
            return None;
        }
        let bit = self.0.trailing_zeros() as usize;
        self.0 &= self.0 - 1;
        Some(bit)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn members_round_trip_through_masks_and_words() {
        let mask: Vec<bool> = (0..130).map(|i| i % 3 == 0 || i == 129).collect();
        let set = NodeSet::from_mask(&mask);
        assert_eq!(set.len(), 130);
        assert_eq!(set.to_mask(), mask);
        assert_eq!(set.count(), mask.iter().filter(|m| **m).count());
        assert_eq!(set.iter().collect::<Vec<_>>(), (0..130).filter(|i| mask[*i]).collect::<Vec<_>>());
        assert!(!set.contains(130) && !set.contains(10_000));
        let full = NodeSet::full(130);
        assert_eq!((full.count(), full.words()[2]), (130, 0b11));
        assert_eq!(full.and(&set), set);
        let mut grown = NodeSet::new(130);
        grown.insert(64);
        assert_eq!(grown.iter().collect::<Vec<_>>(), vec![64]);
        assert_eq!(Bits(0b1010_0001).collect::<Vec<_>>(), vec![0, 5, 7]);
    }
}
