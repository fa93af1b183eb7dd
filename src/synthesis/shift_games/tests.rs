use super::*;
use crate::abstraction::shift_register::tests::random_relation;
use crate::math::SplitMix64;
use crate::synthesis::games;

/// Random shift registers (1 to 150 cells, 1 to 3 inputs, 0 to 3 pending inputs, windows of 1
/// or 2), random targets and avoided cells: the level-by-level games give the values of the
/// worklist games on the expanded product, state for state, and the same safety winning set.
#[test]
fn level_games_equal_the_worklist_games_on_the_expansion() {
    let mut rng = SplitMix64::new(9);
    for round in 0..80 {
        let n_cells = 1 + (rng.next_u64() % 150) as usize;
        let m = 1 + (rng.next_u64() % 3) as usize;
        let k = (rng.next_u64() % 4) as usize;
        let w = if k > 0 && rng.next_u64().is_multiple_of(2) { 2 } else { 1 };
        let model =
            ShiftRegister::new(random_relation(&mut rng, n_cells, m.pow(w as u32)), m, k, w).expect("model");
        let explicit = model.expand();
        let n = model.shape().n_states();
        let target = NodeSet::from_fn(n, |_| rng.next_u64().is_multiple_of(9));
        let avoid: Vec<bool> = (0..n_cells).map(|_| rng.next_u64().is_multiple_of(11)).collect();
        let lifted: Vec<bool> = (0..n).map(|s| avoid[s % n_cells]).collect();
        let sound = reach(&model, &target, &avoid).expect("not interrupted");
        let expected = games::reach(&explicit, &target.to_mask(), &lifted).expect("not interrupted");
        assert_eq!(sound.to_vec(), expected, "round {round}: k {k} w {w} m {m}");
        let plan = plan_distance(&model, &target, &avoid).expect("not interrupted");
        let expected = games::plan_distance(&explicit, &target.to_mask(), &lifted).expect("not interrupted");
        assert_eq!(plan.to_vec(), expected, "round {round}");
        let safe = safety(&model, &avoid).expect("not interrupted");
        let expected = games::safety_outside(&explicit, &lifted).expect("not interrupted");
        assert_eq!(safe.to_mask(), expected, "round {round}");
    }
}

/// The values do not depend on the thread count.
#[test]
fn values_are_the_same_on_one_thread_and_several() {
    let mut rng = SplitMix64::new(4);
    let model = ShiftRegister::new(random_relation(&mut rng, 200, 3), 3, 3, 1).expect("model");
    let target = NodeSet::from_fn(model.shape().n_states(), |s| s % 17 == 0);
    let avoid = vec![false; 200];
    let on = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("pool");
        pool.install(|| reach(&model, &target, &avoid).expect("not interrupted").to_vec())
    };
    assert_eq!(on(1), on(3));
}
