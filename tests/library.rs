//! Library-level integration tests: determinism across thread counts and sampled soundness on
//! random cells and inputs.

mod common;

use proptest::prelude::*;
use symbench::abstraction::{Abstraction, InputId, Overapproximation};
use symbench::check::{CheckParams, check, related_cells};
use symbench::math::{BoxN, Rk4, SplitMix64};
use symbench::plant::OdePlant;
use symbench::sim::{self, EventKind, Loop, SimParams, Tracking};
use symbench::space::grid::{CellId, GridCell, ZoomRefinement};
use symbench::synthesis::controller::Controller;
use symbench::synthesis::games;
use symbench::world::World;

fn load(name: &str) -> World {
    World::load(&common::world(name)).expect("shipped world loads")
}

fn build_with_threads(world: &World, threads: usize) -> Abstraction {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("pool");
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
fn pre_is_the_inverse_of_post() {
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
    // A box store's index gives each pre set bucket by bucket, not ascending.
    from_post.sort_unstable();
    from_pre.sort_unstable();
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
                prop_assert!(listed.contains(s), "x = {:?} -> {:?} in unlisted cell {:?}", x, y, s);
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(12))]
    /// Zoom refinement keeps the abstraction sound (THEORY.md 10.11: each sub-cell uses the growth
    /// bound with its own deviation): the sampling checker finds no violation on the paper's grid
    /// with random grid cells refined by random Lambda delta.
    #[test]
    fn zoom_refined_abstractions_pass_the_checker(
        parents in proptest::collection::btree_set(0u32..25, 1..5),
        steps in proptest::collection::vec(0.05f64..0.6, 5),
    ) {
        let world = &*PAPER;
        let requests: Vec<ZoomRefinement> = parents
            .iter()
            .zip(&steps)
            .map(|(g, ld)| ZoomRefinement { parent: GridCell(*g), lambda_delta: *ld, m_max: None })
            .collect();
        let partition = world.partition.clone().refine(&requests).expect("refined");
        let over = Overapproximation::new(&partition, world.system.dynamics(), &world.inputs, &world.abstraction)
            .expect("valid");
        let abstraction = Abstraction::build(&over).expect("builds");
        let params = CheckParams { random_per_cell: 4, ..world.check.clone() };
        let report = check(&over, &abstraction, &params).expect("checks");
        prop_assert_eq!(report.violations, 0, "{:?}", report.counterexamples.first());
        prop_assert!(report.pairs_checked > 0);
    }
}

/// The checker finds related cells with the same range lookup as the abstraction, so the lookup
/// itself is checked here against brute force over every cell, on the shipped partition with the
/// most zoom refinements: random boxes, degenerate boxes (points) and points on cell faces and
/// corners, where several closed cells meet.
#[test]
fn range_lookup_on_a_refined_world_equals_brute_force() {
    let world = load("arm-log-zoom.toml");
    let p = &world.partition;
    let cells: Vec<_> = p.cell_ids().map(|id| p.cell(id).bounds()).collect();
    let brute = |b: &BoxN| -> Vec<u32> {
        cells.iter().enumerate().filter(|(_, c)| c.meets(b)).map(|(i, _)| i as u32).collect()
    };
    let lookup = |b: &BoxN| -> Vec<u32> {
        let mut ids = Vec::new();
        if let Some(range) = p.cells_meeting(b) {
            p.for_each_in_range(&range, |id| ids.push(id.0));
        }
        ids
    };
    let d = p.domain();
    let mut rng = SplitMix64::new(11);
    let mut queries = Vec::new();
    for _ in 0..3000 {
        let (a, b) = (rng.uniform(d.lo[0] - 0.1, d.hi[0] + 0.1), rng.uniform(d.lo[0] - 0.1, d.hi[0] + 0.1));
        let (c, e) = (rng.uniform(d.lo[1] - 0.1, d.hi[1] + 0.1), rng.uniform(d.lo[1] - 0.1, d.hi[1] + 0.1));
        let small = rng.uniform(0.0, 0.05);
        queries.push(BoxN::new(vec![a.min(b), c.min(e)], vec![a.max(b), c.max(e)]));
        queries.push(BoxN::new(vec![a, c], vec![a + small, c + small]));
        queries.push(BoxN::new(vec![a, c], vec![a, c]));
    }
    // Corners and edge midpoints of every cell, as points.
    for c in cells.iter().step_by(7) {
        for x in [c.lo[0], 0.5 * (c.lo[0] + c.hi[0]), c.hi[0]] {
            for y in [c.lo[1], c.hi[1]] {
                queries.push(BoxN::new(vec![x, y], vec![x, y]));
            }
        }
    }
    for q in &queries {
        assert_eq!(lookup(q), brute(q), "{q:?}");
    }
}

static PAPER: std::sync::LazyLock<World> = std::sync::LazyLock::new(|| load("paper-delay-free.toml"));
static FINE: std::sync::LazyLock<World> = std::sync::LazyLock::new(|| load("arm-log-fine.toml"));
static FINE_ABSTRACTION: std::sync::LazyLock<Abstraction> =
    std::sync::LazyLock::new(|| build_with_threads(&FINE, 2));

fn synthesized(name: &str) -> (World, Abstraction, Controller) {
    let world = load(name);
    let abstraction = build_with_threads(&world, 2);
    let spec = world.spec.as_ref().expect("spec");
    let controller =
        Controller::synthesize(&abstraction, &spec.rounded, spec.synthesis).expect("synthesis runs");
    (world, abstraction, controller)
}

/// Every cell the safety game declares winning has an input whose successors are all winning
/// (the winning set is a fixed point of the safety operator), on the arm's real abstractions.
#[test]
fn safety_winning_sets_are_closed() {
    // The 25-cell abstraction is too coarse to keep any cell invariant, even with all of X safe:
    // from every cell some reach box leaves the domain [-0.9, 0.9]^2 or meets a losing cell.
    let paper = load("paper-delay-free.toml");
    let paper_abstraction = build_with_threads(&paper, 2);
    let all_safe = vec![true; paper.partition.n_cells()];
    assert_eq!(
        symbench::synthesis::spec::count(
            &games::safety(&paper_abstraction, &all_safe).expect("synthesis runs")
        ),
        GOLDEN_PAPER_SAFETY_WINNING
    );
    for name in ["arm-uniform-fine.toml", "arm-log-fine.toml"] {
        let world = load(name);
        let abstraction = build_with_threads(&world, 2);
        // X without the cells right of x1 = 0.6, where the arm is pushed against gravity.
        let safe: Vec<bool> =
            world.partition.cell_ids().map(|c| world.partition.cell(c).hi[0] <= 0.6).collect();
        let winning = games::safety(&abstraction, &safe).expect("synthesis runs");
        assert!(winning.iter().any(|w| *w), "{name}");
        for cell in world.partition.cell_ids() {
            if winning[cell.index()] {
                assert!(safe[cell.index()]);
                assert!(
                    !games::safe_inputs(&abstraction, &winning, cell).is_empty(),
                    "{name}: cell {cell:?}"
                );
            } else if safe[cell.index()] {
                // Maximality: a losing safe cell has no input keeping it inside the winning set.
                assert!(games::safe_inputs(&abstraction, &winning, cell).is_empty(), "{name}: cell {cell:?}");
            }
        }
    }
}

const GOLDEN_PAPER_SAFETY_WINNING: usize = 0;

/// Along the controller's moves the worst-case steps-to-go strictly decrease until the target, in
/// every mode and from every winning cell.
#[test]
fn controller_moves_strictly_decrease_the_worst_case_value() {
    let (world, abstraction, controller) = synthesized("arm-log-fine.toml");
    assert_eq!(controller.n_modes(), 12);
    for (mode, stage) in controller.stages.iter().enumerate() {
        for cell in world.partition.cell_ids() {
            let Some(v) = stage.value.get(cell.index()) else { continue };
            if v == 0 {
                assert!(stage.target.contains(cell.index()));
                continue;
            }
            let (input, next) = controller
                .choose(&abstraction, &world.inputs, mode, cell)
                .expect("winning cell has an input");
            assert_eq!(next, v, "the chosen input realises the value");
            for succ in abstraction.post(cell, input) {
                let w = stage.value.get(succ.index()).expect("successor winning");
                assert!(w < v, "mode {mode}: {cell:?} (v = {v}) -> {succ:?} (v = {w})");
            }
        }
    }
}

/// The closed loop of a delay-free world's controller, tracking cells.
fn cells_loop<'a>(world: &'a World, abstraction: &'a Abstraction, controller: &'a Controller) -> Loop<'a> {
    Loop {
        partition: &world.partition,
        state_set: &world.state_set,
        system: abstraction,
        inputs: &world.inputs,
        controller,
        tracking: Tracking::Cells,
    }
}

/// The closed loop on the ODE plant keeps every sampled state in X and meets the specification.
#[test]
fn closed_loop_stays_in_the_state_set() {
    for name in ["arm-log-fine.toml", "arm-uniform-fine.toml"] {
        let (world, abstraction, controller) = synthesized(name);
        let spec = world.spec.as_ref().expect("spec");
        let mut plant = OdePlant::new(world.system.dynamics(), &spec.initial_state, world.simulation.dt_secs)
            .expect("plant");
        let parts = cells_loop(&world, &abstraction, &controller);
        let params = SimParams::new(world.abstraction.tau_secs, world.simulation.horizon_secs);
        let trace = sim::run(&parts, &mut plant, &params).expect("runs");
        assert!(trace.spec_met(), "{name}: {:?}", trace.outcome);
        assert!(trace.steps.iter().all(|s| world.state_set.contains(&s.x)), "{name}");
        assert_eq!(
            trace.samples.len(),
            (trace.steps.len() - 1) * 200,
            "{name}: 200 physics steps per period"
        );
        let reached =
            trace.events.iter().filter(|e| matches!(e.kind, EventKind::WaypointReached { .. })).count();
        assert_eq!(reached, 12, "{name}");
        // Deterministic across thread counts: the same controller from a one-thread build.
        let one = build_with_threads(&world, 1);
        let c1 = Controller::synthesize(&one, &spec.rounded, spec.synthesis).expect("synthesis runs");
        assert_eq!(c1.stages, controller.stages, "{name}");
    }
}

/// Beyond its limits a trace thins its instants and physics steps evenly and caps its events,
/// while the counts stay exact: the same run with tiny limits has the same outcome, steps,
/// waypoints and cells visited, and keeps the first and the last instant.
#[test]
fn thinned_trace_keeps_exact_counts() {
    let (world, abstraction, controller) = synthesized("arm-uniform-fine.toml");
    let spec = world.spec.as_ref().expect("spec");
    let run = |limits| {
        let mut plant = OdePlant::new(world.system.dynamics(), &spec.initial_state, world.simulation.dt_secs)
            .expect("plant");
        let parts = cells_loop(&world, &abstraction, &controller);
        let params =
            SimParams { limits, ..SimParams::new(world.abstraction.tau_secs, world.simulation.horizon_secs) };
        sim::run(&parts, &mut plant, &params).expect("runs")
    };
    let full = run(sim::Limits::default());
    let thin = run(sim::Limits { steps: 8, samples: 300, events: 4 });
    assert_eq!(full.step_stride, 1);
    assert_eq!(full.steps.len(), full.n_steps);
    assert!(
        thin.steps.len() <= 9 && thin.samples.len() <= 301,
        "{} {}",
        thin.steps.len(),
        thin.samples.len()
    );
    assert!(thin.step_stride > 1 && thin.sample_stride > 1);
    assert_eq!(thin.steps.first().map(|s| s.k), Some(0));
    assert_eq!(thin.steps.last().map(|s| s.k), full.steps.last().map(|s| s.k), "the last instant is kept");
    assert_eq!(thin.samples.last(), full.samples.last());
    assert_eq!((thin.n_steps, thin.n_samples), (full.n_steps, full.n_samples));
    assert_eq!((thin.outcome, thin.completion_secs), (full.outcome, full.completion_secs));
    assert_eq!(thin.waypoints_reached, 12);
    assert_eq!(thin.cells_visited(), full.cells_visited());
    assert_eq!(thin.max_input_difference, full.max_input_difference);
    assert_eq!(thin.events.len(), 5, "four events and the stop");
    assert!(thin.events_dropped > 0);
    assert!(matches!(thin.events.last().map(|e| &e.kind), Some(EventKind::Stopped { .. })));
}
