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

use crate::abstraction::InputId;
use crate::abstraction::shift_register::{Shape, ShiftRegister};
use crate::abstraction::system::TransitionSystem;
use crate::abstraction::time_delay::{Nodes, TimeDelayModel};
use crate::bits::{Bits, NodeSet};
use crate::error::{Error, Result};
use crate::space::grid::CellId;
use crate::synthesis::controller::{Games, StoreGames, Values};

/// The stage an interrupted game names.
const STAGE: &str = "synthesis";

/// A bit per state, each block's cells padded to whole words.
struct BlockBits {
    words: Vec<u64>,
    words_per_block: usize,
}

impl BlockBits {
    fn new(shape: &Shape) -> Self {
        BlockBits {
            words: vec![0; shape.n_blocks * shape.words_per_block],
            words_per_block: shape.words_per_block,
        }
    }

    #[inline]
    fn block(&self, block: usize) -> &[u64] {
        &self.words[block * self.words_per_block..(block + 1) * self.words_per_block]
    }

    #[inline]
    fn contains(&self, block: usize, cell: usize) -> bool {
        self.words[block * self.words_per_block + cell / 64] >> (cell % 64) & 1 == 1
    }
}

/// The states of one level, block by block: `(block, the block's words)`, blocks ascending and
/// each with a member.
type Frontier = Vec<(usize, Vec<u64>)>;

/// A set of states (ids `block · n_cells + cell`) as a frontier.
fn frontier_of(shape: &Shape, members: impl Iterator<Item = usize>) -> Frontier {
    let mut frontier: Frontier = Vec::new();
    for s in members {
        let (block, cell) = (s / shape.n_cells, s % shape.n_cells);
        if frontier.last().is_none_or(|(b, _)| *b != block) {
            frontier.push((block, vec![0; shape.words_per_block]));
        }
        if let Some((_, words)) = frontier.last_mut() {
            words[cell / 64] |= 1 << (cell % 64);
        }
    }
    frontier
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
            if relation.is_admissible(CellId(c as u32), InputId(a as u32)) {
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

/// Scratch bitsets of one worker: the union of the frontier's pre masks for one leading input
/// (a block's words), per run of frontier blocks the union of their cells, and per leading input
/// `a` the states of the predecessor block found at this level.
struct Scratch {
    union: Vec<u64>,
    merged: Vec<u64>,
    found: Vec<u64>,
    words_per_block: usize,
}

impl Scratch {
    fn new(shape: &Shape) -> Self {
        Scratch {
            union: vec![0; shape.words_per_block],
            merged: vec![0; shape.n_inputs * shape.words_per_block],
            found: vec![0; shape.n_inputs * shape.words_per_block],
            words_per_block: shape.words_per_block,
        }
    }
}

/// What a level's test of a candidate predecessor is.
trait CandidateTest: Sync {
    /// Whether the state `(block, cell)`, reached from the frontier block `next_block` through
    /// `window`, joins the level.
    fn joins(&self, block: usize, cell: usize, window: usize, next_block: usize) -> bool;
}

/// One level of a game: the frontier's states grouped by the prefix `b' div m` they share
/// (their predecessor blocks `(a, prefix)` belong to that group alone), each group in parallel.
/// In a group, for every frontier block `b'` and leading input `a`, the candidates are the
/// cells `c` of the predecessor block with a frontier cell in `P(c, α)`, minus `settled` (the
/// states to skip), the cells where `α` is inadmissible and
/// those found already; `test` decides. Returns the states found, block by block.
fn level(
    model: &ShiftRegister,
    frontier: &Frontier,
    admissible: &[u64],
    settled: &BlockBits,
    test: &impl CandidateTest,
) -> Frontier {
    let shape = model.shape();
    let m = shape.n_inputs;
    let mut groups: Vec<&[(usize, Vec<u64>)]> = Vec::new();
    let mut rest = &frontier[..];
    while let Some((first, _)) = rest.first() {
        let n = rest.iter().take_while(|(b, _)| b / m == first / m).count();
        groups.push(&rest[..n]);
        rest = &rest[n..];
    }
    let found: Vec<Frontier> = groups
        .par_iter()
        .map_init(
            || Scratch::new(shape),
            |scratch, group| level_group(model, scratch, group, admissible, settled, test),
        )
        .collect();
    let mut found: Frontier = found.into_iter().flatten().collect();
    found.sort_unstable_by_key(|(block, _)| *block);
    found
}

/// [`level`] for the frontier blocks of one prefix.
///
/// The blocks `(prefix, u)` whose states apply the same window from a predecessor (all of them
/// unless the window reaches the chosen input, `k = 1` and `w = 2`) form a run, and a run's
/// frontier cells are merged before the pre masks are read: `Pre_α(∪_u F_u) = ∪_u Pre_α(F_u)`,
/// so each frontier cell's masks are read once per leading input instead of once per block it
/// is in. A candidate is then tested against each block of the run. The states found are those
/// of the unmerged level: a block whose frontier misses `P(c, α)` cannot pass the test, since
/// `c` would then have been found at the level that won the last of `P(c, α)` there.
fn level_group(
    model: &ShiftRegister,
    scratch: &mut Scratch,
    group: &[(usize, Vec<u64>)],
    admissible: &[u64],
    settled: &BlockBits,
    test: &impl CandidateTest,
) -> Frontier {
    let shape = model.shape();
    let wpb = scratch.words_per_block;
    let runs = merge_runs(shape, group, &mut scratch.merged);
    let first = group[0].0;
    for a in 0..shape.n_inputs {
        let block = shape.predecessor(first, a).0;
        for (r, run) in runs.iter().enumerate() {
            let window = shape.predecessor(run[0].0, a).1;
            let merged = &scratch.merged[r * wpb..(r + 1) * wpb];
            let Some((lo, hi)) = union_of_pre_masks(model, merged, window, &mut scratch.union) else {
                continue;
            };
            let union = &mut scratch.union;
            let skip = settled.block(block);
            let found = &mut scratch.found[a * wpb..(a + 1) * wpb];
            for w in lo..=hi {
                let candidates = union[w] & !skip[w] & !found[w] & admissible[window * wpb + w];
                union[w] = 0;
                for bit in Bits(candidates) {
                    if run.iter().any(|(next_block, _)| test.joins(block, w * 64 + bit, window, *next_block))
                    {
                        found[w] |= 1 << bit;
                    }
                }
            }
        }
    }
    let mut out = Vec::new();
    for a in 0..shape.n_inputs {
        let found = &mut scratch.found[a * wpb..(a + 1) * wpb];
        if found.iter().any(|w| *w != 0) {
            out.push((shape.predecessor(first, a).0, found.to_vec()));
            found.fill(0);
        }
    }
    out
}

/// The group's frontier blocks in runs that apply the same window from a predecessor (the
/// window grows with the block, so a run is contiguous), and each run's cells merged into
/// `merged` (a block's words per run).
fn merge_runs<'g>(
    shape: &Shape,
    group: &'g [(usize, Vec<u64>)],
    merged: &mut [u64],
) -> Vec<&'g [(usize, Vec<u64>)]> {
    let wpb = shape.words_per_block;
    let mut runs = Vec::new();
    let mut rest = group;
    while let Some((first, _)) = rest.first() {
        let n =
            rest.iter().take_while(|(b, _)| b / shape.window_divisor == first / shape.window_divisor).count();
        let cells = &mut merged[runs.len() * wpb..(runs.len() + 1) * wpb];
        cells.fill(0);
        for (_, words) in &rest[..n] {
            cells.iter_mut().zip(words).for_each(|(c, w)| *c |= w);
        }
        runs.push(&rest[..n]);
        rest = &rest[n..];
    }
    runs
}

/// ORs the pre masks under `window` of the cells in `cells` into `union` (zero on entry, and
/// zero again outside the returned range of words it touched). The range is kept in registers:
/// a bit per touched word in memory made every mask a read-modify-write of one word.
#[inline]
fn union_of_pre_masks(
    model: &ShiftRegister,
    cells: &[u64],
    window: usize,
    union: &mut [u64],
) -> Option<(usize, usize)> {
    let (mut lo, mut hi) = (usize::MAX, 0);
    for (w, word) in cells.iter().enumerate() {
        for c in Bits(*word).map(|b| w * 64 + b) {
            let (words, masks) = model.pre_masks(c, window);
            for (w, m) in words.iter().zip(masks) {
                let w = *w as usize;
                union[w] |= m;
                lo = lo.min(w);
                hi = hi.max(w);
            }
        }
    }
    (lo <= hi).then_some((lo, hi))
}

/// The reach game's pair rules.
struct ReachTest<'a> {
    model: &'a ShiftRegister,
    won: &'a BlockBits,
    /// Worst case (sound): every successor won; otherwise (the existential plan) some.
    worst_case: bool,
}

impl CandidateTest for ReachTest<'_> {
    #[inline]
    fn joins(&self, _: usize, cell: usize, window: usize, next_block: usize) -> bool {
        // A candidate has a successor in the frontier, which the plan's best case needs.
        !self.worst_case || {
            let (words, masks) = self.model.post_masks(cell, window);
            all_in(words, masks, self.won.block(next_block))
        }
    }
}

/// The reach game's values with [`ReachTest`]'s rule; `None` where no controller exists.
fn reach_levels(model: &ShiftRegister, target: &NodeSet, avoid: &[bool], worst_case: bool) -> Result<Values> {
    let shape = *model.shape();
    let (n, wpb) = (shape.n_cells, shape.words_per_block);
    let admissible = admissible_words(model);
    let mut won = BlockBits::new(&shape);
    // The states a level skips: the won ones and, when there are any, the avoided ones (which
    // are never won, so a pair with an avoided successor never fires).
    let avoid_words = cell_words(&shape, |c| avoid[c]);
    let mut skip = avoid_words.iter().any(|w| *w != 0).then(|| BlockBits {
        words: avoid_words.iter().copied().cycle().take(shape.n_blocks * wpb).collect(),
        words_per_block: wpb,
    });
    let mut value = vec![u16::MAX; shape.n_states()];
    let mut frontier = frontier_of(&shape, target.iter().filter(|s| !avoid[s % n]));
    let task = crate::progress::Task::new("synthesis: time-delay states won", shape.n_states() as u64);
    let mut level_value: u16 = 0;
    while !frontier.is_empty() {
        crate::interrupt::check(STAGE)?;
        let mut added = 0u64;
        for (block, words) in &frontier {
            let range = block * wpb..(block + 1) * wpb;
            won.words[range.clone()].iter_mut().zip(words).for_each(|(w, f)| *w |= f);
            if let Some(skip) = skip.as_mut() {
                skip.words[range].iter_mut().zip(words).for_each(|(w, f)| *w |= f);
            }
            for (w, word) in words.iter().enumerate() {
                for c in Bits(*word).map(|b| w * 64 + b) {
                    value[block * n + c] = level_value;
                    added += 1;
                }
            }
        }
        task.advance(added);
        if level_value == u16::MAX - 1 {
            return Err(Error::TooLarge {
                what: "steps-to-go of the time-delay game".into(),
                count: u128::from(level_value) + 1,
                limit: u128::from(u16::MAX - 1),
            });
        }
        let test = ReachTest { model, won: &won, worst_case };
        let skipped = skip.as_ref().unwrap_or(&won);
        frontier = level(model, &frontier, &admissible, skipped, &test);
        level_value += 1;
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
    reach_levels(model, target, avoid, true)
}

/// The existential distance (the paper-like plan, NOT a guarantee) on the implicit model.
pub fn plan_distance(model: &ShiftRegister, target: &NodeSet, avoid: &[bool]) -> Result<Values> {
    if model.shape().n_pending == 0 {
        let values = crate::synthesis::games::plan_distance(model.relation(), &target.to_mask(), avoid)?;
        return Ok(Values::from(values));
    }
    reach_levels(model, target, avoid, false)
}

/// The safety game's rule: a candidate is lost when no input keeps it out of the lost states.
struct SafetyTest<'a> {
    model: &'a ShiftRegister,
    lost: &'a BlockBits,
}

impl CandidateTest for SafetyTest<'_> {
    fn joins(&self, block: usize, cell: usize, _: usize, _: usize) -> bool {
        let shape = self.model.shape();
        let relation = self.model.relation();
        (0..shape.n_inputs).all(|u| {
            let window = shape.window_of(block, u);
            if !relation.is_admissible(CellId(cell as u32), InputId(window as u32)) {
                return true;
            }
            let (words, masks) = self.model.post_masks(cell, window);
            any_in(words, masks, self.lost.block(shape.next_block(block, u)))
        })
    }
}

/// SCOTS's Algorithm 1 on the implicit model: the states from which some input keeps every
/// successor, forever, in states whose cell is not in `avoid`.
pub fn safety(model: &ShiftRegister, avoid: &[bool]) -> Result<NodeSet> {
    let shape = *model.shape();
    if shape.n_pending == 0 {
        let winning = crate::synthesis::games::safety_outside(model.relation(), avoid)?;
        return Ok(NodeSet::from_mask(&winning));
    }
    let (n, wpb) = (shape.n_cells, shape.words_per_block);
    let admissible = admissible_words(model);
    let no_input = |block: usize, c: usize| {
        (0..shape.n_inputs).all(|u| admissible[shape.window_of(block, u) * wpb + c / 64] >> (c % 64) & 1 == 0)
    };
    let initially_lost = (0..shape.n_states()).filter(|s| avoid[s % n] || no_input(s / n, s % n));
    let mut frontier = frontier_of(&shape, initially_lost);
    let mut lost = BlockBits::new(&shape);
    let all = vec![u64::MAX; shape.n_windows() * wpb];
    while !frontier.is_empty() {
        for (block, words) in &frontier {
            lost.words[block * wpb..(block + 1) * wpb].iter_mut().zip(words).for_each(|(w, f)| *w |= f);
        }
        crate::interrupt::check(STAGE)?;
        let test = SafetyTest { model, lost: &lost };
        // Candidates need only a successor among the newly lost: the pair is admissible there.
        frontier = level(model, &frontier, &all, &lost, &test);
    }
    crate::interrupt::check(STAGE)?;
    Ok(NodeSet::from_fn(shape.n_states(), |s| !lost.contains(s / n, s % n)))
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
