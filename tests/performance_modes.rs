//! The build's shortcuts change no result: invariant coordinates give the same relation as
//! integrating every cell, and skipping the avoided cells gives the same controller.

use std::path::Path;

use symbench::abstraction::{Abstraction, NominalSuccessors, Overapproximation};
use symbench::job::synthesize::{nominal_successors, synthesize};
use symbench::space::grid::CellId;
use symbench::world::World;

/// A small vehicle world (SCOTS's dynamics and grid rule, 21 x 21 x 35 cells, 49 inputs).
fn vehicle(extra: &str) -> World {
    vehicle_with_margin(4e-11, extra)
}

fn vehicle_with_margin(margin: f64, extra: &str) -> World {
    let text = format!(
        r#"
[system]
kind = "vehicle"
[state]
lo = [0.0, 0.0, -3.5]
hi = [4.0, 4.0, 3.5]
cell_set = "scots"
quantizer = {{ kind = "uniform", eta = 0.2 }}
[input]
lo = [-1.0, -1.0]
hi = [1.0, 1.0]
cell_set = "scots"
quantizer = {{ kind = "uniform", eta = 0.3 }}
[abstraction]
tau_secs = 0.3
nominal_substeps = 10
nominal_start = "centre"
integration_margin = {margin:e}
{extra}
[spec]
kind = "reach"
initial_state = [0.6, 0.6, 0.0]
safe = {{ lo = [-0.1, -0.1, -3.5], hi = [4.1, 4.1, 3.5] }}
target = {{ lo = [3.0, 3.0, -3.5], hi = [3.6, 3.6, 3.5], label = "target" }}
obstacles = [{{ lo = [1.4, 0.0, -3.5], hi = [1.6, 3.0, 3.5] }}]
"#
    );
    World::parse(&text, Path::new("small-vehicle.toml")).expect("valid world")
}

fn build(world: &World) -> Abstraction {
    let over =
        Overapproximation::new(&world.partition, world.system.dynamics(), &world.inputs, &world.abstraction)
            .expect("valid");
    Abstraction::build(&over).expect("builds")
}

#[test]
fn invariant_coordinates_give_the_relation_of_a_per_cell_build() {
    for margin in [4e-11, 1e-6] {
        let per_cell = build(&vehicle_with_margin(margin, ""));
        let classes = build(&vehicle_with_margin(margin, "invariant_coordinates = [0, 1]"));
        assert!(per_cell.n_transitions() > 1_000_000, "{}", per_cell.n_transitions());
        assert!(per_cell.same_relation(&classes), "margin {margin:?}");
    }
}

/// On a 3-D box store (several rows of boxes per pair; the pre relation is the index of the
/// boxes), the pre sets hold exactly the transitions of the posts, each once, on one thread and
/// on two.
#[test]
fn pre_of_a_box_store_inverts_its_posts() {
    let world = vehicle("");
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("pool");
        let a = pool.install(|| build(&world));
        let mut from_post = Vec::new();
        for cell in world.partition.cell_ids() {
            for input in world.inputs.input_ids() {
                from_post.extend(a.post(cell, input).iter().map(|s| (s.0, cell.0, input.0)));
            }
        }
        from_post.sort_unstable();
        let mut from_pre: Vec<(u32, u32, u32)> = world
            .partition
            .cell_ids()
            .flat_map(|s| a.pre(s).into_iter().map(move |(cell, input)| (s.0, cell.0, input.0)))
            .collect();
        from_pre.sort_unstable();
        assert_eq!(from_pre.len(), a.n_transitions(), "{threads} threads");
        assert!(from_post == from_pre, "{threads} threads: the pre sets differ from the posts");
    }
}

#[test]
fn skipping_the_avoided_cells_keeps_the_controller() {
    let full_world = vehicle("");
    let skip_world = vehicle("skip_avoided_cells = true");
    let (full, skip) = (synthesize(&full_world).expect("synth"), synthesize(&skip_world).expect("synth"));
    let avoid = &full_world.spec.as_ref().expect("spec").rounded.avoid;
    assert!(avoid.iter().filter(|a| **a).count() > 1_000);
    let (a_full, a_skip) =
        (full.built.delay_free().expect("delay-free"), skip.built.delay_free().expect("delay-free"));
    assert!(a_skip.n_transitions() < a_full.n_transitions());
    for c in full_world.partition.cell_ids() {
        for u in full_world.inputs.input_ids() {
            let expected: Vec<CellId> =
                if avoid[c.index()] { Vec::new() } else { a_full.post(c, u).to_vec() };
            assert_eq!(a_skip.post(c, u).to_vec(), expected, "cell {c:?} input {u:?}");
        }
        assert_eq!(full.controller.value(0, c), skip.controller.value(0, c), "cell {c:?}");
    }
    assert_eq!(full.controller.stats().winning_cells, skip.controller.stats().winning_cells);
}

/// A sound controller does not read the nominal successors, so its builds skip them: the same
/// relation, no nominal cell, a smaller store; a plan (the paper's literal variant) keeps them.
#[test]
fn skipping_the_nominal_successors_keeps_the_relation() {
    let world = vehicle("");
    assert_eq!(nominal_successors(&world), NominalSuccessors::Skip);
    let over =
        Overapproximation::new(&world.partition, world.system.dynamics(), &world.inputs, &world.abstraction)
            .expect("valid");
    let kept = Abstraction::build_except(&over, &[], NominalSuccessors::Keep).expect("builds");
    let skipped = Abstraction::build_except(&over, &[], NominalSuccessors::Skip).expect("builds");
    let pairs = || world.partition.cell_ids().flat_map(|c| world.inputs.input_ids().map(move |u| (c, u)));
    assert!(pairs().all(|(c, u)| kept.post(c, u).to_vec() == skipped.post(c, u).to_vec()));
    assert!(world.partition.cell_ids().all(|s| kept.pre(s) == skipped.pre(s)));
    assert!(pairs().any(|(c, u)| kept.nominal_successor(c, u).is_some()));
    assert!(pairs().all(|(c, u)| skipped.nominal_successor(c, u).is_none()));
    let n_pairs = world.partition.n_cells() * world.inputs.n_inputs();
    assert_eq!(kept.stats().store_bytes - skipped.stats().store_bytes, 4 * n_pairs);
    let sound = synthesize(&world).expect("synth");
    assert!(pairs().all(|(c, u)| sound.system().nominal_successor(c, u).is_none()));

    let plan_file = Path::new(env!("CARGO_MANIFEST_DIR")).join("worlds/paper-delay-free-plan.toml");
    let plan_world = World::load(&plan_file).expect("shipped world");
    assert_eq!(nominal_successors(&plan_world), NominalSuccessors::Keep);
    let plan = synthesize(&plan_world).expect("synth");
    let plan_pairs =
        plan_world.partition.cell_ids().flat_map(|c| plan_world.inputs.input_ids().map(move |u| (c, u)));
    assert!(plan_pairs.filter(|(c, u)| plan.system().nominal_successor(*c, *u).is_some()).count() > 0);
}

#[test]
fn invariant_coordinates_are_refused_where_the_dynamics_depend_on_them() {
    let err = World::parse(
        &std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/worlds/arm-log-fine.toml"))
            .expect("shipped")
            .replace("[abstraction]", "[abstraction]\ninvariant_coordinates = [0]"),
        Path::new("arm.toml"),
    )
    .expect_err("the arm depends on its angle");
    let text = err.to_string();
    assert!(text.contains("abstraction.invariant_coordinates") && text.contains("allowed: []"), "{text}");
    assert!(text.contains("arm.toml"), "{text}");
}
