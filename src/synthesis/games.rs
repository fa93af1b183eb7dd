//! Controller synthesis on the abstraction, by worklist fixed points over the pre sets (SCOTS's
//! Algorithms 1 and 2, each transition touched once), and the existential plan search that mirrors
//! the paper's strategy. Sees only cell and input ids. Each worklist pop polls the stop request
//! ([`crate::interrupt`]): an interrupted game returns [`Error::Interrupted`](crate::Error::Interrupted), never a partial
//! value.

use std::collections::VecDeque;

use crate::abstraction::{Abstraction, InputId};
use crate::error::Result;
use crate::space::grid::CellId;
use crate::synthesis::spec::CellMask;

/// The stage an interrupted game names.
const STAGE: &str = "synthesis";

/// The maximal fixed point of `G(Y) = Z ∩ pre(Y)` (SCOTS manual, Algorithm 1): the cells from which
/// some admissible input keeps every successor in the set forever. `safe` is Z.
///
/// Each cell keeps its candidate inputs (admissible, not yet leading outside); a cell whose last
/// candidate goes is losing and waits on a stack, and each pair of its pre set loses its input.
/// The fixed point does not depend on the order in which losing cells are processed. Up to 64
/// inputs the candidates are the bits of one integer per cell, the narrowest that holds them
/// (DC-DC's 2 inputs: one byte per cell); above, a flag per pair and a count per cell.
pub fn safety(abstraction: &Abstraction, safe: &[bool]) -> Result<CellMask> {
    safety_where(abstraction, |cell| safe[cell])
}

/// [`safety`] with Z the cells outside `avoid` (a specification's), without forming Z: a mask
/// of the cells costs a fresh page per 4,096 cells.
pub fn safety_outside(abstraction: &Abstraction, avoid: &[bool]) -> Result<CellMask> {
    safety_where(abstraction, |cell| !avoid[cell])
}

/// [`safety`] with Z the cells where `is_safe` holds.
fn safety_where(abstraction: &Abstraction, is_safe: impl Fn(usize) -> bool) -> Result<CellMask> {
    match abstraction.n_inputs() {
        0..=8 => safety_by_bits::<u8>(abstraction, is_safe),
        9..=16 => safety_by_bits::<u16>(abstraction, is_safe),
        17..=32 => safety_by_bits::<u32>(abstraction, is_safe),
        33..=64 => safety_by_bits::<u64>(abstraction, is_safe),
        _ => safety_by_counts(abstraction, is_safe),
    }
}

/// The inputs of one cell as the bits of an unsigned integer, input `k` at bit `k`.
trait InputBits: Copy + Eq + Default {
    /// The low bits of `bits` (the inputs past the width are zero).
    fn from_low_bits(bits: u64) -> Self;
    fn without(self, input: usize) -> Self;
    fn has(self, input: usize) -> bool;
}

macro_rules! input_bits {
    ($($t:ty),*) => {$(
        impl InputBits for $t {
            #[inline(always)]
            fn from_low_bits(bits: u64) -> Self {
                bits as $t
            }
            #[inline(always)]
            fn without(self, input: usize) -> Self {
                self & !(1 << input)
            }
            #[inline(always)]
            fn has(self, input: usize) -> bool {
                self & (1 << input) != 0
            }
        }
    )*};
}
input_bits!(u8, u16, u32, u64);

/// [`safety`] with the candidate inputs of a cell as bits of `B` (at most its width of inputs).
fn safety_by_bits<B: InputBits>(
    abstraction: &Abstraction,
    is_safe: impl Fn(usize) -> bool,
) -> Result<CellMask> {
    let none = B::default();
    let mut candidates = vec![none; abstraction.n_cells()];
    // One linear pass over the store, cell by cell and without a branch: the candidates start as
    // the admissible inputs of the safe cells. Then the cells without any are losing.
    let mut cell = 0;
    abstraction.for_each_cell_admissible_bits(|admissible| {
        let safe = 0u64.wrapping_sub(u64::from(is_safe(cell)));
        candidates[cell] = B::from_low_bits(admissible & safe);
        cell += 1;
    });
    let losing =
        (candidates.iter().enumerate()).filter(|(_, bits)| **bits == none).map(|(c, _)| CellId(c as u32));
    let losing = losing.collect();
    propagate_losing(abstraction, losing, |cell, input| {
        let bits = &mut candidates[cell.index()];
        let had = bits.has(input.index());
        *bits = bits.without(input.index());
        had && *bits == none
    })?;
    // In place: the candidates' allocation becomes the result's where the widths match.
    Ok(candidates.into_iter().map(|bits| bits != none).collect())
}

/// [`safety`] for any number of inputs: a candidate flag per pair and a candidate count per cell.
fn safety_by_counts(abstraction: &Abstraction, is_safe: impl Fn(usize) -> bool) -> Result<CellMask> {
    let (n_cells, n_inputs) = (abstraction.n_cells(), abstraction.n_inputs());
    let mut alive = Vec::with_capacity(n_cells * n_inputs);
    abstraction.for_each_admissibility(|admissible| alive.push(admissible));
    let mut live = vec![0u32; n_cells];
    let mut winning = vec![false; n_cells];
    let mut losing = Vec::new();
    for (c, pairs) in alive.chunks_exact_mut(n_inputs.max(1)).enumerate() {
        if is_safe(c) {
            live[c] = pairs.iter().map(|a| u32::from(*a)).sum();
        } else {
            pairs.fill(false);
        }
        if live[c] > 0 {
            winning[c] = true;
        } else {
            losing.push(CellId(c as u32));
        }
    }
    propagate_losing(abstraction, losing, |cell, input| {
        let pair = cell.index() * n_inputs + input.index();
        if !alive[pair] {
            return false;
        }
        alive[pair] = false;
        live[cell.index()] -= 1;
        let lost = live[cell.index()] == 0 && winning[cell.index()];
        winning[cell.index()] &= !lost;
        lost
    })?;
    Ok(winning)
}

/// The worklist of the safety game: pops losing cells until none is left and calls
/// `lose(cell, input)` for each pair of their pre sets (that input of that cell now leads to a
/// losing cell), pushing the cell when `lose` says it has just lost its last candidate. Polls the
/// stop request every 1024 cells.
fn propagate_losing(
    abstraction: &Abstraction,
    mut losing: Vec<CellId>,
    mut lose: impl FnMut(CellId, InputId) -> bool,
) -> Result<()> {
    let mut popped = 0usize;
    while let Some(bad) = losing.pop() {
        popped += 1;
        if popped.is_multiple_of(1024) {
            crate::interrupt::check(STAGE)?;
        }
        abstraction.for_each_pre(bad, |cell, input| {
            if lose(cell, input) {
                losing.push(cell);
            }
        });
    }
    crate::interrupt::check(STAGE)
}

/// The inputs at `cell` whose successors all lie in `winning` (the maximally permissive safety
/// controller of Algorithm 1), ascending.
pub fn safe_inputs(abstraction: &Abstraction, winning: &[bool], cell: CellId) -> Vec<InputId> {
    safe_inputs_where(abstraction, cell, |s| winning[s.index()]).collect()
}

/// [`safe_inputs`] for a winning set given as a predicate (a controller reads it off its values).
pub fn safe_inputs_where<'a>(
    abstraction: &'a Abstraction,
    cell: CellId,
    winning: impl Fn(CellId) -> bool + 'a,
) -> impl Iterator<Item = InputId> + 'a {
    abstraction.admissible_inputs(cell).filter(move |u| abstraction.post(cell, *u).iter().all(&winning))
}

/// The cells a worklist game no longer updates (avoided, or with a value), one bit each: the test
/// made for every transition reads 128 KB per million cells, which stays in cache, rather than the
/// values (8 bytes per cell) and the avoid set.
struct Settled(Vec<u64>);

impl Settled {
    fn new(avoid: &[bool], value: &[Option<u32>]) -> Self {
        let mut bits = vec![0u64; avoid.len().div_ceil(64)];
        for (c, (a, v)) in avoid.iter().zip(value).enumerate() {
            bits[c / 64] |= u64::from(*a || v.is_some()) << (c % 64);
        }
        Settled(bits)
    }

    #[inline(always)]
    fn contains(&self, cell: usize) -> bool {
        self.0[cell / 64] >> (cell % 64) & 1 == 1
    }

    #[inline(always)]
    fn insert(&mut self, cell: usize) {
        self.0[cell / 64] |= 1 << (cell % 64);
    }
}

/// Value 0 on the targets outside `avoid`, and the worklist holding them.
fn seed(target: &[bool], avoid: &[bool]) -> (Vec<Option<u32>>, VecDeque<CellId>) {
    let mut value = vec![None; target.len()];
    let mut queue = VecDeque::new();
    for (c, (t, a)) in target.iter().zip(avoid).enumerate() {
        if *t && !*a {
            value[c] = Some(0);
            queue.push_back(CellId(c as u32));
        }
    }
    (value, queue)
}

/// The minimal fixed point of `G(Y) = T ∪ pre(Y)` outside `avoid`, with the worst-case number of
/// steps to reach T (SCOTS manual, Algorithm 2; Gallo et al.'s hypergraph shortest paths): `None`
/// where no controller exists. A pair fires only when all its successors have a value, so a pair
/// with a self-loop never makes progress; each transition is touched once.
pub fn reach(abstraction: &Abstraction, target: &[bool], avoid: &[bool]) -> Result<Vec<Option<u32>>> {
    let n_cells = abstraction.n_cells();
    let n_inputs = abstraction.n_inputs();
    let (mut value, mut queue) = seed(target, avoid);
    let mut settled = Settled::new(avoid, &value);
    let mut remaining: Vec<u32> = Vec::with_capacity(n_cells * n_inputs);
    for c in 0..n_cells as u32 {
        for u in 0..n_inputs as u32 {
            remaining.push(abstraction.n_post(CellId(c), InputId(u)) as u32);
        }
    }
    // FIFO order pops values in non-decreasing order, so the first pair to fire sets the minimum,
    // and the successor whose pop fires a pair has the largest value among its successors: the
    // pair's worst case is `v`, with no per-pair maximum to keep.
    while let Some(succ) = queue.pop_front() {
        crate::interrupt::check(STAGE)?;
        let v = value[succ.index()].unwrap_or(0);
        abstraction.for_each_pre(succ, |cell, input| {
            let c = cell.index();
            if settled.contains(c) {
                return;
            }
            let pair = c * n_inputs + input.index();
            remaining[pair] -= 1;
            if remaining[pair] == 0 {
                value[c] = Some(v + 1);
                settled.insert(c);
                queue.push_back(cell);
            }
        });
    }
    Ok(value)
}

/// The existential distance to T outside `avoid`: the length of a shortest path in the abstraction
/// graph (some input, some successor). This is the paper's kind of strategy (THEORY.md 7.13): a
/// plan on a nondeterministic abstraction, NOT a guarantee.
pub fn plan_distance(abstraction: &Abstraction, target: &[bool], avoid: &[bool]) -> Result<Vec<Option<u32>>> {
    let (mut value, mut queue) = seed(target, avoid);
    let mut settled = Settled::new(avoid, &value);
    while let Some(succ) = queue.pop_front() {
        crate::interrupt::check(STAGE)?;
        let v = value[succ.index()].unwrap_or(0);
        abstraction.for_each_pre(succ, |cell, _| {
            let c = cell.index();
            if !settled.contains(c) {
                value[c] = Some(v + 1);
                settled.insert(c);
                queue.push_back(cell);
            }
        });
    }
    Ok(value)
}

/// The worst-case value of a pair: the largest successor value, or `None` if a successor has none.
/// `value(cell)` is a cell's value.
pub fn worst_case(
    abstraction: &Abstraction,
    value: impl Fn(usize) -> Option<u32>,
    cell: CellId,
    input: InputId,
) -> Option<u32> {
    let post = abstraction.post(cell, input);
    if post.is_empty() {
        return None;
    }
    post.iter().try_fold(0u32, |m, s| value(s.index()).map(|v| m.max(v)))
}

/// The best-case value of a pair: the smallest successor value, if any successor has one.
pub fn best_case(
    abstraction: &Abstraction,
    value: impl Fn(usize) -> Option<u32>,
    cell: CellId,
    input: InputId,
) -> Option<u32> {
    abstraction.post(cell, input).iter().filter_map(|s| value(s.index())).min()
}

/// Hand-built games shared by the tests of the solvers and the controller.
#[cfg(test)]
pub(crate) mod fixtures {
    use crate::abstraction::Abstraction;

    /// A six-cell, two-input game solved by hand. Target {0}.
    /// cell 0: u0 -> {0}; cell 1: u0 -> {0}; cell 2: u0 -> {0, 1}, u1 -> {0, 2} (self-loop);
    /// cell 3: u0 -> {3} (trap), u1 -> {0, 3} (self-loop); cell 4: u0 -> {2, 5}, u1 -> {1};
    /// cell 5: no admissible input.
    pub(crate) fn game() -> Abstraction {
        Abstraction::from_transitions(
            6,
            2,
            &[
                (0, 0, vec![0]),
                (1, 0, vec![0]),
                (2, 0, vec![0, 1]),
                (2, 1, vec![0, 2]),
                (3, 0, vec![3]),
                (3, 1, vec![0, 3]),
                (4, 0, vec![2, 5]),
                (4, 1, vec![1]),
            ],
        )
        .expect("valid game")
    }
}

#[cfg(test)]
mod tests {
    use super::fixtures::game;
    use super::*;

    fn mask(n: usize, members: &[usize]) -> Vec<bool> {
        (0..n).map(|i| members.contains(&i)).collect()
    }

    #[test]
    fn reach_values_by_hand_and_self_loops_are_no_progress() {
        let g = game();
        let v = reach(&g, &mask(6, &[0]), &mask(6, &[])).expect("not interrupted");
        assert_eq!(v, vec![Some(0), Some(1), Some(2), None, Some(2), None]);
        // Cell 3's input 1 reaches the target or stays: a plan takes it, a sound controller cannot.
        let d = plan_distance(&g, &mask(6, &[0]), &mask(6, &[])).expect("not interrupted");
        assert_eq!(d, vec![Some(0), Some(1), Some(1), Some(1), Some(2), None]);
    }

    #[test]
    fn avoid_set_blocks_values() {
        let g = game();
        let v = reach(&g, &mask(6, &[0]), &mask(6, &[1])).expect("not interrupted");
        // Without cell 1, cell 2 keeps no progress input (u0 meets 1) and cell 4 none at all.
        assert_eq!(v, vec![Some(0), None, None, None, None, None]);
    }

    #[test]
    fn safety_by_hand() {
        let g = game();
        let w = safety(&g, &mask(6, &[0, 1, 2, 3, 4])).expect("not interrupted");
        assert_eq!(w, mask(6, &[0, 1, 2, 3, 4]));
        assert_eq!(safe_inputs(&g, &w, CellId(4)), vec![InputId(1)]);
        let w = safety(&g, &mask(6, &[0, 2, 3, 4])).expect("not interrupted");
        assert_eq!(w, mask(6, &[0, 2, 3]));
        assert_eq!(safe_inputs(&g, &w, CellId(2)), vec![InputId(1)]);
    }

    /// A random game: one pair in `inadmissible_one_in` has no successor, the others 1 to 3
    /// random ones (self-loops included).
    fn random_game(
        rng: &mut crate::math::SplitMix64,
        n_cells: usize,
        n_inputs: usize,
        inadmissible_one_in: u64,
    ) -> Abstraction {
        let mut transitions = Vec::new();
        for c in 0..n_cells as u32 {
            for u in 0..n_inputs as u32 {
                if !rng.next_u64().is_multiple_of(inadmissible_one_in) {
                    let succs = (0..1 + rng.next_u64() % 3).map(|_| (rng.next_u64() % n_cells as u64) as u32);
                    transitions.push((c, u, succs.collect()));
                }
            }
        }
        Abstraction::from_transitions(n_cells, n_inputs, &transitions).expect("valid")
    }

    /// Both representations of the candidates give the same fixed point, on random games with
    /// 1 to 70 inputs (so every width of bits and the counts), and so does Z given by its
    /// complement ([`safety_outside`]).
    #[test]
    fn safety_by_bits_equals_safety_by_counts() {
        let mut rng = crate::math::SplitMix64::new(5);
        for n_inputs in (1..=70).step_by(3).chain([8, 9, 16, 17, 32, 33, 64, 65]) {
            let n_cells = 40;
            let g = random_game(&mut rng, n_cells, n_inputs, 4);
            let safe: Vec<bool> = (0..n_cells).map(|_| !rng.next_u64().is_multiple_of(8)).collect();
            let counts = safety_by_counts(&g, |c| safe[c]).expect("not interrupted");
            let bits = safety(&g, &safe).expect("not interrupted");
            assert_eq!(bits, counts, "{n_inputs} inputs");
            let avoid: Vec<bool> = safe.iter().map(|s| !s).collect();
            assert_eq!(safety_outside(&g, &avoid).expect("not interrupted"), bits, "{n_inputs} inputs");
            // The fixed point: every winning cell keeps an input whose successors all win.
            for c in (0..n_cells as u32).map(CellId).filter(|c| bits[c.index()]) {
                assert!(
                    safe[c.index()] && !safe_inputs(&g, &bits, c).is_empty(),
                    "{n_inputs} inputs, cell {c:?}"
                );
            }
        }
    }

    /// A pair's value from the cells' values: its worst or its best successor's.
    type PairValue<'a> = dyn Fn(&[Option<u32>], CellId, InputId) -> Option<u32> + 'a;

    /// The worklist games equal value iteration from infinity (Bellman's equation of each game,
    /// applied until nothing changes) on random games of 1 to 150 cells (so the settled bits span
    /// several words), with self-loops, inadmissible pairs and random targets and avoid sets.
    #[test]
    fn worklist_games_equal_value_iteration() {
        let mut rng = crate::math::SplitMix64::new(12);
        for round in 0..200 {
            let (n_cells, n_inputs) =
                (1 + (rng.next_u64() % 150) as usize, 1 + (rng.next_u64() % 4) as usize);
            let g = random_game(&mut rng, n_cells, n_inputs, 5);
            let target: Vec<bool> = (0..n_cells).map(|_| rng.next_u64().is_multiple_of(6)).collect();
            let avoid: Vec<bool> = (0..n_cells).map(|_| rng.next_u64().is_multiple_of(7)).collect();
            let iterate = |pair_value: &PairValue<'_>| {
                let mut v: Vec<Option<u32>> =
                    (0..n_cells).map(|c| (target[c] && !avoid[c]).then_some(0)).collect();
                loop {
                    let next: Vec<Option<u32>> = (0..n_cells)
                        .map(|c| {
                            let cell = CellId(c as u32);
                            let best =
                                (0..n_inputs as u32).filter_map(|u| pair_value(&v, cell, InputId(u))).min();
                            if avoid[c] {
                                None
                            } else {
                                [v[c], best.map(|b| b + 1)].into_iter().flatten().min()
                            }
                        })
                        .collect();
                    if next == v {
                        return v;
                    }
                    v = next;
                }
            };
            let sound = iterate(&|v, c, u| worst_case(&g, |s| v[s], c, u));
            let plan = iterate(&|v, c, u| best_case(&g, |s| v[s], c, u));
            assert_eq!(reach(&g, &target, &avoid).expect("not interrupted"), sound, "round {round}");
            assert_eq!(plan_distance(&g, &target, &avoid).expect("not interrupted"), plan, "round {round}");
        }
    }

    #[test]
    fn worst_and_best_case() {
        let g = game();
        let v = reach(&g, &mask(6, &[0]), &mask(6, &[])).expect("not interrupted");
        assert_eq!(worst_case(&g, |c| v[c], CellId(2), InputId(0)), Some(1));
        assert_eq!(worst_case(&g, |c| v[c], CellId(4), InputId(0)), None);
        assert_eq!(best_case(&g, |c| v[c], CellId(4), InputId(0)), Some(2));
        assert_eq!(worst_case(&g, |c| v[c], CellId(5), InputId(0)), None);
    }
}
