//! The implicit time-delay model (THEORY.md 9.11 (a)): when the box of a period depends only on
//! the newest cell and the inputs the period applies, the product of cells and pending inputs
//! is a shift register over one delay-free relation, and nothing of the product needs storing.
//!
//! **Relation.** `P(c, α)` is the delay-free post of cell `c` under the *window* `α`: the
//! `w` inputs (1, or 2 when the input delay is not a whole number of periods and the applied
//! input switches inside the period, THEORY.md 9.11 (c)) that the plant applies over the next
//! period, oldest first, as the base-`m` number `α ∈ [0, m^w)`. `P` is an [`Abstraction`] whose
//! inputs are the windows.
//!
//! **States.** `(c; p_1, ..., p_k)`: the cell of `x(t)` and the `k` inputs sent and not yet
//! applied in full, oldest first. The pending inputs form the *block* `b`, a base-`m` number
//! with `p_1` most significant, and the state's id is `b · n_cells + c` (block-major, so that a
//! block's cells are contiguous for the games).
//!
//! **Transitions.** Under the chosen input `u` the period applies the window of the first `w`
//! entries of `(p_1, ..., p_k, u)`, `α = (b m + u) div m^(k+1-w)`, and
//! `Post((c; b), u) = {(c'; b') : c' ∈ P(c, α)}` with `b' = (b mod m^(k-1)) m + u`
//! (the oldest input leaves, `u` joins). The predecessors of `(c'; b')` are the states
//! `(c; a, b' div m)` for every leading input `a` and every `c` with `c' ∈ P(c, α)`, `α` the
//! window of `(a, b')`, under the input `b' mod m`.
//!
//! With `k = 0` (no input delay) the states are the cells and the model is `P` itself.

use rayon::prelude::*;

use crate::abstraction::inputs::InputId;
use crate::abstraction::store::Abstraction;
use crate::abstraction::system::TransitionSystem;
use crate::bits::NodeSet;
use crate::error::{Error, Result};
use crate::space::grid::CellId;

/// Per (cell, window), a set of cells as the words of a cell bitset it touches: word index and
/// the bits set in it, in CSR form. A post of 10 cells of a 2-D grid touches 3 or 4 words.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct MaskLists {
    ptr: Vec<u32>,
    words: Vec<u32>,
    masks: Vec<u64>,
}

impl MaskLists {
    /// The lists from per-list ascending cell ids.
    fn from_lists<'a>(lists: impl Iterator<Item = &'a [u32]>) -> Result<Self> {
        let mut out = MaskLists { ptr: vec![0], ..MaskLists::default() };
        for cells in lists {
            let start = out.words.len();
            for c in cells {
                let (word, bit) = (c / 64, 1u64 << (c % 64));
                match (out.words.len() > start).then(|| out.words.len() - 1) {
                    Some(last) if out.words[last] == word => out.masks[last] |= bit,
                    _ => {
                        out.words.push(word);
                        out.masks.push(bit);
                    }
                }
            }
            let end = u32::try_from(out.words.len()).map_err(|_| Error::TooLarge {
                what: "words of the shift register's cell masks".into(),
                count: out.words.len() as u128,
                limit: u128::from(u32::MAX),
            })?;
            out.ptr.push(end);
        }
        Ok(out)
    }

    /// List `i`: its words and masks.
    #[inline]
    pub fn list(&self, i: usize) -> (&[u32], &[u64]) {
        let (start, end) = (self.ptr[i] as usize, self.ptr[i + 1] as usize);
        (&self.words[start..end], &self.masks[start..end])
    }

    /// Bytes held.
    pub fn bytes(&self) -> usize {
        self.ptr.len() * 4 + self.words.len() * 4 + self.masks.len() * 8
    }
}

/// The shape of a shift register: the powers of `m` its arithmetic needs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shape {
    /// Cells.
    pub n_cells: usize,
    /// Inputs `m`.
    pub n_inputs: usize,
    /// Pending inputs `k`.
    pub n_pending: usize,
    /// Inputs per window `w` (1 or 2, at most `k + 1`).
    pub window: usize,
    /// Blocks `m^k`.
    pub n_blocks: usize,
    /// `m^(k-1)` (1 for `k = 0`): `b mod tail` keeps the newest `k - 1` pending inputs.
    pub tail: usize,
    /// `m^(k+1-w)`: the window of `(b, u)` is `(b m + u) div window_divisor`.
    pub window_divisor: usize,
    /// `m^(w-1)`: the weight of a window's leading input.
    pub window_lead: usize,
    /// Words of one block's cell bitset.
    pub words_per_block: usize,
}

impl Shape {
    /// The shape for `n_cells`, `m` inputs, `k` pending inputs and windows of `w` inputs; fails
    /// if the states' ids do not fit 32 bits.
    pub fn new(n_cells: usize, n_inputs: usize, n_pending: usize, window: usize) -> Result<Self> {
        if !(1..=2).contains(&window) || window > n_pending + 1 || n_inputs == 0 {
            return Err(Error::invalid(
                "delays",
                format!(
                    "a shift register needs 1 or 2 inputs per window and at most k + 1 = {} (got {window}) and an input",
                    n_pending + 1
                ),
            ));
        }
        let power = |e: usize| (n_inputs as u128).checked_pow(e as u32);
        let too_large = |count: u128| Error::TooLarge {
            what: "the time-delay model's states |cells| x |inputs|^pending".into(),
            count,
            limit: u128::from(u32::MAX),
        };
        let n_blocks = power(n_pending).ok_or_else(|| too_large(u128::MAX))?;
        let n_states = n_blocks.saturating_mul(n_cells as u128);
        if n_states >= u128::from(u32::MAX) {
            return Err(too_large(n_states));
        }
        Ok(Shape {
            n_cells,
            n_inputs,
            n_pending,
            window,
            n_blocks: n_blocks as usize,
            tail: power(n_pending.saturating_sub(1)).unwrap_or(1) as usize,
            window_divisor: power(n_pending + 1 - window).unwrap_or(1) as usize,
            window_lead: power(window - 1).unwrap_or(1) as usize,
            words_per_block: n_cells.div_ceil(64),
        })
    }

    /// Number of states `m^k · |cells|`.
    pub fn n_states(&self) -> usize {
        self.n_blocks * self.n_cells
    }

    /// Number of windows `m^w`.
    pub fn n_windows(&self) -> usize {
        self.window_lead * self.n_inputs
    }

    /// The window the period applies from block `b` under the chosen input `u`.
    #[inline]
    pub fn window_of(&self, block: usize, input: usize) -> usize {
        (block * self.n_inputs + input) / self.window_divisor
    }

    /// The block after `b` under the chosen input `u`.
    #[inline]
    pub fn next_block(&self, block: usize, input: usize) -> usize {
        if self.n_pending == 0 { 0 } else { (block % self.tail) * self.n_inputs + input }
    }

    /// The predecessor block of `b'` with leading input `a` (`k >= 1`), and the window its
    /// states apply under the input `b' mod m` that leads into `b'`.
    #[inline]
    pub fn predecessor(&self, next_block: usize, lead: usize) -> (usize, usize) {
        let block = lead * self.tail + next_block / self.n_inputs;
        let window = lead * self.window_lead + next_block / self.window_divisor;
        debug_assert_eq!(window, self.window_of(block, next_block % self.n_inputs));
        (block, window)
    }

    /// The pending inputs of a block, oldest first.
    pub fn pending(&self, block: usize) -> Vec<InputId> {
        let mut pending = vec![InputId(0); self.n_pending];
        let mut rest = block;
        for slot in pending.iter_mut().rev() {
            *slot = InputId((rest % self.n_inputs) as u32);
            rest /= self.n_inputs;
        }
        pending
    }

    /// The block of pending inputs, oldest first.
    pub fn block_of(&self, pending: &[InputId]) -> usize {
        pending.iter().fold(0, |acc, u| acc * self.n_inputs + u.index())
    }

    /// The inputs of a window, oldest first.
    pub fn window_inputs(&self, window: usize) -> Vec<InputId> {
        let mut inputs = vec![InputId(0); self.window];
        let mut rest = window;
        for slot in inputs.iter_mut().rev() {
            *slot = InputId((rest % self.n_inputs) as u32);
            rest /= self.n_inputs;
        }
        inputs
    }
}

/// The implicit model: the relation `P` over (cell, window), its posts and pres as cell masks
/// for the games, and the shift-register arithmetic of the module documentation.
#[derive(Debug, Clone)]
pub struct ShiftRegister {
    shape: Shape,
    relation: Abstraction,
    post_masks: MaskLists,
    pre_masks: MaskLists,
}

impl ShiftRegister {
    /// The model over `relation` (cells × windows), with `n_pending` pending inputs of
    /// `n_inputs` and windows of `window` inputs.
    pub fn new(relation: Abstraction, n_inputs: usize, n_pending: usize, window: usize) -> Result<Self> {
        let shape = Shape::new(relation.n_cells(), n_inputs, n_pending, window)?;
        if relation.n_inputs() != shape.n_windows() {
            return Err(Error::invalid(
                "delays",
                format!("the relation has {} windows, the shape {}", relation.n_inputs(), shape.n_windows()),
            ));
        }
        // Window-major: the games test the candidates of one window in ascending cells, so
        // their posts are read in order.
        let n_pairs = shape.n_cells * shape.n_windows();
        let posts: Vec<Vec<u32>> = (0..n_pairs)
            .into_par_iter()
            .map(|p| {
                let (a, c) = (p / shape.n_cells, p % shape.n_cells);
                relation.post(CellId(c as u32), InputId(a as u32)).iter().map(|s| s.0).collect()
            })
            .collect();
        let post_masks = MaskLists::from_lists(posts.iter().map(Vec::as_slice))?;
        drop(posts);
        // Per (window, successor cell), its pre cells ascending: window-major too, since the
        // games read the lists of one window's frontier cells in ascending order.
        let mut pres: Vec<Vec<u32>> = vec![Vec::new(); n_pairs];
        for succ in 0..shape.n_cells {
            relation
                .for_each_pre(CellId(succ as u32), |c, a| pres[a.index() * shape.n_cells + succ].push(c.0));
        }
        pres.par_iter_mut().for_each(|cells| cells.sort_unstable());
        let pre_masks = MaskLists::from_lists(pres.iter().map(Vec::as_slice))?;
        Ok(ShiftRegister { shape, relation, post_masks, pre_masks })
    }

    /// The shape.
    pub fn shape(&self) -> &Shape {
        &self.shape
    }

    /// The delay-free relation `P` over (cell, window).
    pub fn relation(&self) -> &Abstraction {
        &self.relation
    }

    /// `P(c, α)` as cell masks.
    #[inline]
    pub fn post_masks(&self, cell: usize, window: usize) -> (&[u32], &[u64]) {
        self.post_masks.list(window * self.shape.n_cells + cell)
    }

    /// The cells `c` with `succ ∈ P(c, α)`, as cell masks.
    #[inline]
    pub fn pre_masks(&self, succ: usize, window: usize) -> (&[u32], &[u64]) {
        self.pre_masks.list(window * self.shape.n_cells + succ)
    }

    /// Bytes held: the relation's store and the masks.
    pub fn bytes(&self) -> usize {
        self.relation.stats().store_bytes + self.post_masks.bytes() + self.pre_masks.bytes()
    }

    /// The state `(cell; pending)`.
    pub fn node(&self, cell: CellId, pending: &[InputId]) -> CellId {
        CellId((self.shape.block_of(pending) * self.shape.n_cells + cell.index()) as u32)
    }

    /// A state's cell and block.
    #[inline]
    pub fn split(&self, node: CellId) -> (usize, usize) {
        (node.index() % self.shape.n_cells, node.index() / self.shape.n_cells)
    }

    /// A state's pending inputs, oldest first.
    pub fn pending(&self, node: CellId) -> Vec<InputId> {
        self.shape.pending(self.split(node).1)
    }

    /// The pair of `P` a state and a chosen input read, and the successor block.
    #[inline]
    fn step(&self, node: CellId, input: InputId) -> (CellId, InputId, usize) {
        let (cell, block) = self.split(node);
        let window = self.shape.window_of(block, input.index());
        (CellId(cell as u32), InputId(window as u32), self.shape.next_block(block, input.index()))
    }

    /// The window a state applies under the chosen input.
    pub fn window(&self, node: CellId, input: InputId) -> InputId {
        self.step(node, input).1
    }

    /// The successor of `(node, input)` whose cell is `cell`, if listed.
    pub fn successor(&self, node: CellId, input: InputId, cell: CellId) -> Option<CellId> {
        let (c, window, next) = self.step(node, input);
        self.relation
            .post(c, window)
            .contains(cell)
            .then(|| CellId((next * self.shape.n_cells + cell.index()) as u32))
    }

    /// The transitions, admissible (state, input) pairs and self-loops of the product, counted
    /// from `P` (module documentation: each window is read by `m^(k+1-w)` (state, input) pairs
    /// per cell, and a state loops only when its pending inputs and `u` are all equal).
    pub fn counts(&self) -> (usize, usize, usize) {
        let s = &self.shape;
        let reads = s.n_blocks * s.n_inputs / s.n_windows();
        let stats = self.relation.stats();
        let self_loops = (0..s.n_cells)
            .flat_map(|c| (0..s.n_inputs).map(move |u| (c, u)))
            .filter(|(c, u)| {
                let constant = (0..s.window).fold(0, |acc, _| acc * s.n_inputs + u);
                self.relation.post(CellId(*c as u32), InputId(constant as u32)).contains(CellId(*c as u32))
            })
            .count();
        (stats.transitions * reads, stats.admissible_pairs * reads, self_loops)
    }

    /// The product as an explicit store (for tests, exports and comparisons on small models;
    /// `m^k` times the transitions of `P`).
    pub fn expand(&self) -> Abstraction {
        let (n_states, m) = (self.shape.n_states(), self.shape.n_inputs);
        let mut ptr = Vec::with_capacity(n_states * m + 1);
        let mut post = Vec::new();
        let mut nominal = Vec::with_capacity(n_states * m);
        ptr.push(0);
        for s in 0..n_states as u32 {
            for u in 0..m as u32 {
                let (node, input) = (CellId(s), InputId(u));
                self.for_each_successor(node, input, &mut |c| post.push(c));
                ptr.push(post.len());
                nominal.push(self.nominal_successor(node, input));
            }
        }
        Abstraction::from_post_lists(n_states, m, ptr, post, nominal)
    }
}

impl TransitionSystem for ShiftRegister {
    fn n_nodes(&self) -> usize {
        self.shape.n_states()
    }

    fn n_inputs(&self) -> usize {
        self.shape.n_inputs
    }

    fn cell_of(&self, node: CellId) -> CellId {
        CellId(self.split(node).0 as u32)
    }

    fn is_admissible(&self, node: CellId, input: InputId) -> bool {
        let (cell, window, _) = self.step(node, input);
        self.relation.is_admissible(cell, window)
    }

    fn for_each_successor(&self, node: CellId, input: InputId, f: &mut dyn FnMut(CellId)) {
        let (cell, window, next) = self.step(node, input);
        let base = (next * self.shape.n_cells) as u32;
        self.relation.post(cell, window).iter().for_each(|c| f(CellId(base + c.0)));
    }

    fn nominal_successor(&self, node: CellId, input: InputId) -> Option<CellId> {
        let (cell, window, next) = self.step(node, input);
        let nominal = self.relation.nominal_successor(cell, window)?;
        Some(CellId((next * self.shape.n_cells) as u32 + nominal.0))
    }

    fn lift(&self, cells: &[bool]) -> NodeSet {
        // Member by member: a specification's cell sets are small next to |cells| m^k.
        let n = self.shape.n_cells;
        let members: Vec<usize> = (0..n).filter(|c| cells[*c]).collect();
        let mut set = NodeSet::new(self.shape.n_states());
        for block in 0..self.shape.n_blocks {
            members.iter().for_each(|c| set.insert(block * n + c));
        }
        set
    }
}

#[cfg(test)]
pub(crate) mod tests;
