use super::*;
use crate::math::SplitMix64;

/// A random relation over `n_cells` cells and `n_windows` windows: one pair in five
/// inadmissible, the others 1 to 4 random successors (self-loops included).
pub(crate) fn random_relation(rng: &mut SplitMix64, n_cells: usize, n_windows: usize) -> Abstraction {
    let mut transitions = Vec::new();
    for c in 0..n_cells as u32 {
        for a in 0..n_windows as u32 {
            if !rng.next_u64().is_multiple_of(5) {
                let succs = (0..1 + rng.next_u64() % 4).map(|_| (rng.next_u64() % n_cells as u64) as u32);
                transitions.push((c, a, succs.collect()));
            }
        }
    }
    Abstraction::from_transitions(n_cells, n_windows, &transitions).expect("valid")
}

/// Two cells, two inputs, one pending input: the successors and the predecessor arithmetic
/// by hand. P(0, 0) = {1}, P(0, 1) = {0, 1}, P(1, 0) = {}, P(1, 1) = {1}.
#[test]
fn one_pending_input_by_hand() {
    let p = Abstraction::from_transitions(2, 2, &[(0, 0, vec![1]), (0, 1, vec![0, 1]), (1, 1, vec![1])])
        .expect("valid");
    let model = ShiftRegister::new(p, 2, 1, 1).expect("model");
    // States: block (pending input) major: (c; p) = p * 2 + c.
    assert_eq!(model.node(CellId(1), &[InputId(1)]), CellId(3));
    // (0; 1) applies 1 whatever is chosen: successors (0; u), (1; u).
    assert_eq!(
        (&model as &dyn TransitionSystem).successors(CellId(2), InputId(0)),
        vec![CellId(0), CellId(1)]
    );
    assert_eq!(
        (&model as &dyn TransitionSystem).successors(CellId(2), InputId(1)),
        vec![CellId(2), CellId(3)]
    );
    // (1; 0) applies 0: inadmissible under both choices.
    assert!(!model.is_admissible(CellId(1), InputId(0)) && !model.is_admissible(CellId(1), InputId(1)));
    assert_eq!(model.successor(CellId(0), InputId(1), CellId(1)), Some(CellId(3)));
    assert_eq!(model.successor(CellId(0), InputId(1), CellId(0)), None, "0 is not in P(0, 0)");
    // Predecessors of block 1 with leading input a: block a, window a.
    assert_eq!(model.shape().predecessor(1, 0), (0, 0));
    assert_eq!(model.shape().predecessor(1, 1), (1, 1));
    // Self-loops: (0; 1) under 1 stays in (0; 1); (1; 1) under 1 too.
    assert_eq!(model.counts(), (2 * 4, 2 * 3, 2));
}

/// The arithmetic of blocks and windows: a window is the first w of (p_1..p_k, u), the next
/// block drops p_1 and appends u, and the predecessor formula inverts both.
#[test]
fn windows_and_blocks_shift_like_a_fifo() {
    for (k, w) in [(1, 1), (1, 2), (2, 1), (2, 2), (3, 1), (3, 2)] {
        let shape = Shape::new(5, 3, k, w).expect("shape");
        for block in 0..shape.n_blocks {
            let pending = shape.pending(block);
            assert_eq!(shape.block_of(&pending), block);
            for u in 0..3 {
                let mut sequence = pending.clone();
                sequence.push(InputId(u as u32));
                assert_eq!(
                    shape.window_inputs(shape.window_of(block, u)),
                    sequence[..w].to_vec(),
                    "k {k} w {w}"
                );
                let next = shape.next_block(block, u);
                assert_eq!(shape.pending(next), sequence[1..].to_vec());
                let lead = pending[0].index();
                assert_eq!(shape.predecessor(next, lead), (block, shape.window_of(block, u)));
            }
        }
    }
    assert!(Shape::new(5, 3, 0, 2).is_err(), "a window of 2 needs a pending input");
    assert!(Shape::new(1 << 20, 25, 6, 1).is_err(), "too many states for 32-bit ids");
}

/// The implicit successors, nominal successors and counts equal those of the expanded store,
/// on random relations of 1 to 130 cells (several words per block).
#[test]
fn implicit_relation_equals_its_expansion() {
    let mut rng = SplitMix64::new(30);
    for round in 0..60 {
        let n_cells = 1 + (rng.next_u64() % 130) as usize;
        let m = 1 + (rng.next_u64() % 3) as usize;
        let k = (rng.next_u64() % 4) as usize;
        let w = if k > 0 && rng.next_u64().is_multiple_of(2) { 2 } else { 1 };
        let p = random_relation(&mut rng, n_cells, m.pow(w as u32));
        let model = ShiftRegister::new(p, m, k, w).expect("model");
        let explicit = model.expand();
        let (transitions, pairs, loops) = model.counts();
        let stats = explicit.stats();
        assert_eq!(
            (transitions, pairs, loops),
            (stats.transitions, stats.admissible_pairs, stats.self_loops),
            "round {round}"
        );
        let system: &dyn TransitionSystem = &model;
        for s in (0..model.n_nodes() as u32).step_by(7) {
            for u in 0..m as u32 {
                let (node, input) = (CellId(s), InputId(u));
                assert_eq!(
                    system.successors(node, input),
                    explicit.post(node, input).to_vec(),
                    "round {round}"
                );
                assert_eq!(system.is_admissible(node, input), explicit.is_admissible(node, input));
            }
        }
    }
}
