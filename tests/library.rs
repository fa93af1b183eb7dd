//! Library-level integration tests: determinism across thread counts and sampled soundness on
//! random cells and inputs.

mod common;

use proptest::prelude::*;
use symbench::abstraction::{Abstraction, InputId, Overapproximation};
use symbench::check::related_cells;
use symbench::grid::CellId;
use symbench::math::{Rk4, SplitMix64};
use symbench::world::World;

fn load(name: &str) -> World {
    World::load(&common::world(name)).expect("shipped world loads")
}

fn build_with_threads(world: &World, threads: usize) -> Abstraction {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("pool");
    pool.install(|| {
        let over = Overapproximation::new(
            &world.partition,
            world.system.dynamics(),
            &world.inputs,
            &world.abstraction,
        )
        .expect("valid");
        Abstraction::build(&over).expect("builds")
    })
}

#[test]
fn abstraction_is_identical_for_one_and_many_threads() {
    for name in ["paper-delay-free.toml", "arm-log-fine.toml"] {
        let world = load(name);
        let one = build_with_threads(&world, 1);
        let many = build_with_threads(&world, 4);
        assert_eq!(one.stats().threads, 1);
        assert_eq!(many.stats().threads, 4);
        assert!(one.same_relation(&many), "{name}");
    }
}

#[test]
fn pre_lists_are_the_inverse_of_post_lists() {
    let world = load("paper-delay-free.toml");
    let a = build_with_threads(&world, 2);
    let mut from_post = Vec::new();
    for cell in world.partition.cell_ids() {
        for input in world.inputs.input_ids() {
            for s in a.post(cell, input) {
                from_post.push((s.0, cell.0, input.0));
            }
        }
    }
    let mut from_pre = Vec::new();
    for s in world.partition.cell_ids() {
        for (cell, input) in a.pre(s) {
            from_pre.push((s.0, cell.0, input.0));
        }
    }
    from_post.sort_unstable();
    assert_eq!(from_post, from_pre);
    assert_eq!(from_pre.len(), a.n_transitions());
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    /// Sampled concrete successors of random cells and inputs of the arm lie in listed successor
    /// cells under the sound default (Theorem 1 as a property).
    #[test]
    fn sampled_successors_are_listed(cell in 0u32..3721, input in 0u32..25, seed in any::<u64>()) {
        let world = &*FINE;
        let over = Overapproximation::new(&world.partition, world.system.dynamics(), &world.inputs, &world.abstraction).expect("valid");
        let abstraction = &*FINE_ABSTRACTION;
        let (cell, input) = (CellId(cell), InputId(input));
        let listed = abstraction.post(cell, input);
        prop_assume!(!listed.is_empty());
        let c = world.partition.cell(cell);
        let mut rng = SplitMix64::new(seed);
        let mut rk4 = Rk4::new(2);
        let u = world.inputs.input(input).to_vec();
        for _ in 0..20 {
            let x: Vec<f64> = (0..2).map(|i| rng.uniform(c.lo[i], c.hi[i])).collect();
            let mut y = x.clone();
            rk4.integrate(|x, dx| over.dynamics().rhs(x, &u, dx), &mut y, world.abstraction.tau_secs, 400);
            let related = related_cells(&world.partition, &y);
            prop_assert!(!related.is_empty(), "x = {:?} left the domain to {:?}", x, y);
            for s in related {
                prop_assert!(listed.contains(&s), "x = {:?} -> {:?} in unlisted cell {:?}", x, y, s);
            }
        }
    }
}

static FINE: std::sync::LazyLock<World> = std::sync::LazyLock::new(|| load("arm-log-fine.toml"));
static FINE_ABSTRACTION: std::sync::LazyLock<Abstraction> =
    std::sync::LazyLock::new(|| build_with_threads(&FINE, 2));
