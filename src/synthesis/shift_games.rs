//! The games of [`crate::synthesis::games`] on the implicit time-delay model
//! ([`ShiftRegister`], THEORY.md 9.11 (a)), which never stores the product's transitions: one
//! value per state, and the predecessors and successors computed from the delay-free relation
//! `P` over (cell, window).
//!
//! **Level by level.** The reach game (SCOTS's Algorithm 2) is solved one value at a time: the
//! states of value `v` (the frontier) are grouped by their block `b'` of pending inputs; a state
//! `(c; a, b' div m)` is a candidate predecessor through each frontier cell `c'` of `b'` with
//! `c' ∈ P(c, α)`, and it takes the value `v + 1` when all of `P(c, α)` has a value `<= v` in
//! `b'`. All of that runs on bitsets of one block's cells: the candidates of a leading input are
//! the union of the frontier cells' pre masks minus the cells already won (or avoided, or
//! inadmissible), word by word, and the test is a few masked words. Blocks are independent
//! within a level, so they run in parallel; the states of a level are the same whatever the
//! order, so the values do not depend on the thread count. This is the worst-case value of
//! Algorithm 2 exactly: a state is won at the first level at which some input has every
//! successor won before it, and the level at which its last successor was won is the one that
//! makes it a candidate.
//!
//! The existential plan takes every candidate (some successor won); the safety game (Algorithm
//! 1) removes, level by level, the states none of whose inputs avoids the states removed so far.

use rayon::prelude::*;

use crate::abstraction::shift_register::{Shape, ShiftRegister};
use crate::abstraction::system::TransitionSystem;
use crate::abstraction::time_delay::{Nodes, TimeDelayModel};
use crate::bits::{Bits, NodeSet};
use crate::error::{Error, Result};
use crate::synthesis::controller::{Games, StoreGames, Values};

/// The stage an interrupted game names.
const STAGE: &str = "synthesis";

/// A bit per state, each block's cells padded to whole words.
struct BlockBits {
    words: Vec<u64>,
    words_per_block: usize,
    n_cells: usize,
}

impl BlockBits {
    fn new(shape: &Shape) -> Self {
        BlockBits {
            words: vec![0; shape.n_blocks * shape.words_per_block],
            words_per_block: shape.words_per_block,
            n_cells: shape.n_cells,
        }
    }

    #[inline]
    fn block(&self, block: usize) -> &[u64] {
        &self.words[block * self.words_per_block..(block + 1) * self.words_per_block]
    }

    #[inline]
    fn index(&self, state: u32) -> (usize, u64) {
        let (block, cell) = (state as usize / self.n_cells, state as usize % self.n_cells);
        (block * self.words_per_block + cell / 64, 1 << (cell % 64))
    }

    #[inline]
    fn contains(&self, state: u32) -> bool {
        let (w, bit) = self.index(state);
        self.words[w] & bit != 0
    }

    #[inline]
    fn insert(&mut self, state: u32) -> bool {
        let (w, bit) = self.index(state);
        let new = self.words[w] & bit == 0;
        self.words[w] |= bit;
        new
    }
}

/// A cell set as the words of one block.
fn cell_words(shape: &Shape, member: impl Fn(usize) -> bool) -> Vec<u64> {
    let mut words = vec![0u64; shape.words_per_block];
    for c in (0..shape.n_cells).filter(|c| member(*c)) {
        words[c / 64] |= 1 << (c % 64);
    }
    words
}

/// Per window, the cells where it is admissible, as block words.
fn admissible_words(model: &ShiftRegister) -> Vec<u64> {
    let shape = model.shape();
    let relation = model.relation();
    let mut words = vec![0u64; shape.n_windows() * shape.words_per_block];
    for c in 0..shape.n_cells {
        for a in 0..shape.n_windows() {
            if relation
                .is_admissible(crate::space::grid::CellId(c as u32), crate::abstraction::InputId(a as u32))
            {
                words[a * shape.words_per_block + c / 64] |= 1 << (c % 64);
            }
        }
    }
    words
}

/// Whether the cells of the masks are all in the block's words.
#[inline]
fn all_in(words: &[u32], masks: &[u64], block: &[u64]) -> bool {
    words.iter().zip(masks).all(|(w, m)| block[*w as usize] & m == *m)
}

/// Whether some cell of the masks is in the block's words.
#[inline]
fn any_in(words: &[u32], masks: &[u64], block: &[u64]) -> bool {
    words.iter().zip(masks).any(|(w, m)| block[*w as usize] & m != 0)
}

/// The frontier's states grouped by block: `(block, cells)`, blocks ascending.
fn groups(shape: &Shape, frontier: &[u32]) -> Vec<(usize, Vec<u32>)> {
    let mut out: Vec<(usize, Vec<u32>)> = Vec::new();
    for s in frontier {
        let (block, cell) = (*s as usize / shape.n_cells, *s % shape.n_cells as u32);
        match out.last_mut() {
            Some((b, cells)) if *b == block => cells.push(cell),
            _ => out.push((block, vec![cell])),
        }
    }
    out
}

/// Scratch bitsets of one worker: per leading input, the union of pre masks and its words.
struct Scratch {
    union: Vec<Vec<u64>>,
    touched: Vec<Vec<u32>>,
}

impl Scratch {
    fn new(shape: &Shape) -> Self {
        Scratch {
            union: vec![vec![0; shape.words_per_block]; shape.n_inputs],
            touched: vec![Vec::new(); shape.n_inputs],
        }
    }
}

/// The candidates of one frontier block `b'`: for every leading input `a`, the cells `c` of
/// the predecessor block with some frontier cell in `P(c, α)`, minus `excluded` (the block's
/// words of the cells to skip) and the cells where `α` is inadmissible, passed with the block,
/// the window and `c` to `visit`.
fn for_each_candidate(
    model: &ShiftRegister,
    scratch: &mut Scratch,
    next_block: usize,
    cells: &[u32],
    admissible: &[u64],
    excluded: impl Fn(usize, usize) -> u64,
    mut visit: impl FnMut(usize, usize, usize),
) {
    let shape = model.shape();
    let wpb = shape.words_per_block;
    let leads: Vec<(usize, usize)> = (0..shape.n_inputs).map(|a| shape.predecessor(next_block, a)).collect();
    for c in cells {
        for (a, (_, window)) in leads.iter().enumerate() {
            let (words, masks) = model.pre_masks(*c as usize, *window);
            let (union, touched) = (&mut scratch.union[a], &mut scratch.touched[a]);
            for (w, m) in words.iter().zip(masks) {
                let slot = &mut union[*w as usize];
                if *slot == 0 {
                    touched.push(*w);
                }
                *slot |= m;
            }
        }
    }
    for (a, (block, window)) in leads.iter().enumerate() {
        let (union, touched) = (&mut scratch.union[a], &mut scratch.touched[a]);
        for w in touched.drain(..) {
            let w = w as usize;
            let candidates = union[w] & !excluded(*block, w) & admissible[window * wpb + w];
            union[w] = 0;
            for bit in Bits(candidates) {
                visit(*block, *window, w * 64 + bit);
            }
        }
    }
}

/// Which fixed point a level-by-level game computes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    /// Worst case (sound): every successor won.
    Sound,
    /// Best case (the existential plan): some successor won.
    Plan,
}

/// The reach game's values with [`Kind`]'s pair rule; `None` where no controller exists.
fn reach_levels(model: &ShiftRegister, target: &NodeSet, avoid: &[bool], kind: Kind) -> Result<Values> {
    let shape = *model.shape();
    let n_states = shape.n_states();
    let avoid_words = cell_words(&shape, |c| avoid[c]);
    let admissible = admissible_words(model);
    let mut won = BlockBits::new(&shape);
    let mut value = vec![u16::MAX; n_states];
    let mut frontier: Vec<u32> =
        target.iter().filter(|s| !avoid[s % shape.n_cells]).map(|s| s as u32).collect();
    for s in &frontier {
        won.insert(*s);
        value[*s as usize] = 0;
    }
    let task = crate::progress::Task::new("synthesis: time-delay states won", n_states as u64);
    let mut level: u16 = 0;
    while !frontier.is_empty() {
        crate::interrupt::check(STAGE)?;
        task.advance(frontier.len() as u64);
        if level == u16::MAX - 1 {
            return Err(Error::TooLarge {
                what: "steps-to-go of the time-delay game".into(),
                count: u128::from(level) + 1,
                limit: u128::from(u16::MAX - 1),
            });
        }
        let won_ref = &won;
        let emitted: Vec<Vec<u32>> = groups(&shape, &frontier)
            .par_iter()
            .map_init(
                || Scratch::new(&shape),
                |scratch, (next_block, cells)| {
                    let mut out = Vec::new();
                    let excluded = |block: usize, w: usize| won_ref.block(block)[w] | avoid_words[w];
                    let successors = won_ref.block(*next_block);
                    for_each_candidate(
                        model,
                        scratch,
                        *next_block,
                        cells,
                        &admissible,
                        excluded,
                        |block, window, c| {
                            let (words, masks) = model.post_masks(c, window);
                            if kind == Kind::Plan || all_in(words, masks, successors) {
                                out.push((block * shape.n_cells + c) as u32);
                            }
                        },
                    );
                    out
                },
            )
            .collect();
        level += 1;
        let mut next = Vec::new();
        for s in emitted.into_iter().flatten() {
            if won.insert(s) {
                value[s as usize] = level;
                next.push(s);
            }
        }
        next.par_sort_unstable();
        frontier = next;
    }
    crate::interrupt::check(STAGE)?;
    Ok(Values::narrowest(value))
}

/// SCOTS's Algorithm 2 on the implicit model: the worst-case steps-to-go to `target` (a set of
/// states) outside the states whose cell is in `avoid`; `None` where no controller exists.
pub fn reach(model: &ShiftRegister, target: &NodeSet, avoid: &[bool]) -> Result<Values> {
    if model.shape().n_pending == 0 {
        let values = crate::synthesis::games::reach(model.relation(), &target.to_mask(), avoid)?;
        return Ok(Values::from(values));
    }
    reach_levels(model, target, avoid, Kind::Sound)
}

/// The existential distance (the paper-like plan, NOT a guarantee) on the implicit model.
pub fn plan_distance(model: &ShiftRegister, target: &NodeSet, avoid: &[bool]) -> Result<Values> {
    if model.shape().n_pending == 0 {
        let values = crate::synthesis::games::plan_distance(model.relation(), &target.to_mask(), avoid)?;
        return Ok(Values::from(values));
    }
    reach_levels(model, target, avoid, Kind::Plan)
}

/// SCOTS's Algorithm 1 on the implicit model: the states from which some input keeps every
/// successor, forever, in states whose cell is not in `avoid`.
pub fn safety(model: &ShiftRegister, avoid: &[bool]) -> Result<NodeSet> {
    let shape = *model.shape();
    if shape.n_pending == 0 {
        let winning = crate::synthesis::games::safety_outside(model.relation(), avoid)?;
        return Ok(NodeSet::from_mask(&winning));
    }
    let relation = model.relation();
    let admissible = admissible_words(model);
    let n_states = shape.n_states();
    let mut lost = BlockBits::new(&shape);
    // A state that no input keeps in `survives` (the states not lost so far) is lost.
    let keeps_none = |lost: &BlockBits, block: usize, c: usize| {
        (0..shape.n_inputs).all(|u| {
            let window = shape.window_of(block, u);
            let node = crate::space::grid::CellId(c as u32);
            if !relation.is_admissible(node, crate::abstraction::InputId(window as u32)) {
                return true;
            }
            let (words, masks) = model.post_masks(c, window);
            any_in(words, masks, lost.block(shape.next_block(block, u)))
        })
    };
    let mut frontier: Vec<u32> = Vec::new();
    for block in 0..shape.n_blocks {
        for c in 0..shape.n_cells {
            let no_input = (0..shape.n_inputs).all(|u| {
                let window = shape.window_of(block, u);
                admissible[window * shape.words_per_block + c / 64] >> (c % 64) & 1 == 0
            });
            if avoid[c] || no_input {
                frontier.push((block * shape.n_cells + c) as u32);
            }
        }
    }
    for s in &frontier {
        lost.insert(*s);
    }
    while !frontier.is_empty() {
        crate::interrupt::check(STAGE)?;
        let lost_ref = &lost;
        let emitted: Vec<Vec<u32>> = groups(&shape, &frontier)
            .par_iter()
            .map_init(
                || Scratch::new(&shape),
                |scratch, (next_block, cells)| {
                    let mut out = Vec::new();
                    let excluded = |block: usize, w: usize| lost_ref.block(block)[w];
                    for_each_candidate(
                        model,
                        scratch,
                        *next_block,
                        cells,
                        &admissible,
                        excluded,
                        |block, _, c| {
                            if keeps_none(lost_ref, block, c) {
                                out.push((block * shape.n_cells + c) as u32);
                            }
                        },
                    );
                    out
                },
            )
            .collect();
        let mut next = Vec::new();
        for s in emitted.into_iter().flatten() {
            if lost.insert(s) {
                next.push(s);
            }
        }
        next.par_sort_unstable();
        frontier = next;
    }
    crate::interrupt::check(STAGE)?;
    Ok(NodeSet::from_fn(n_states, |s| !lost.contains(s as u32)))
}

/// The games of a time-delay model: the worklist games on its explicit store, or the
/// level-by-level games of its shift register.
pub fn time_delay_games(model: &TimeDelayModel) -> Box<dyn Games + '_> {
    match model.nodes() {
        Nodes::Explicit { store, .. } => Box::new(StoreGames::of(store, model)),
        Nodes::Implicit(register) => Box::new(ShiftGames(register)),
    }
}

/// The games of the implicit model, for [`crate::synthesis::controller::Controller::synthesize_with`].
pub struct ShiftGames<'a>(pub &'a ShiftRegister);

impl Games for ShiftGames<'_> {
    fn system(&self) -> &dyn TransitionSystem {
        self.0
    }

    fn reach(&self, target: &NodeSet, avoid: &[bool]) -> Result<Values> {
        reach(self.0, target, avoid)
    }

    fn plan(&self, target: &NodeSet, avoid: &[bool]) -> Result<Values> {
        plan_distance(self.0, target, avoid)
    }

    fn safety(&self, avoid: &[bool]) -> Result<Values> {
        safety(self.0, avoid).map(Values::WinningSet)
    }
}

#[cfg(test)]
mod tests;
