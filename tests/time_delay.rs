//! The time-delay model (THEORY.md 9) from the library: its reduction to the delay-free model,
//! its sampled soundness against the delay equation, the paper's eq. (17) refuted, determinism
//! across thread counts, and a closed loop on the delayed ODE that follows the model's states.

mod common;

use symbench::abstraction::time_delay::params::{
    DelayController, DelayRule, DelaySteps, SegmentRanges, TimeDelayParams,
};
use symbench::abstraction::time_delay::rule::DelayedDynamics;
use symbench::abstraction::time_delay::state::StateId;
use symbench::abstraction::time_delay::{InitialCondition, Nodes, TimeDelayModel};
use symbench::abstraction::{Abstraction, InputId, Overapproximation, TransitionSystem};
use symbench::check::CheckParams;
use symbench::check::time_delay::check_time_delay;
use symbench::plant::{Delays, OdePlant};
use symbench::sim::{self, Outcome, SimParams, Tracking};
use symbench::space::grid::CellId;
use symbench::synthesis::controller::{Controller, SynthesisKind};
use symbench::synthesis::shift_games::time_delay_games;
use symbench::world::World;

fn load(name: &str) -> World {
    World::load(&common::world(name)).expect("shipped world loads")
}

fn delays(theta: f64, r: f64, alpha: f64) -> Delays {
    Delays { state_delay_secs: theta, input_delay_secs: r, delayed_gain: alpha, ..Delays::none(1) }
}

/// The time-delay model of a shipped world with the given delays and rule.
fn model_of(
    world: &World,
    delays: &Delays,
    rule: DelayRule,
    segments: SegmentRanges,
) -> (DelaySteps, TimeDelayModel) {
    let steps = DelaySteps::new(delays, world.abstraction.tau_secs, 2).expect("valid delays");
    let dynamics = DelayedDynamics::new(world.system.dynamics(), &steps);
    let over =
        Overapproximation::new(&world.partition, &dynamics, &world.inputs, &world.abstraction).expect("over");
    let params = TimeDelayParams {
        rule,
        steps,
        segments,
        level_step: 0.1,
        controller: DelayController::Exact,
        max_bytes: symbench::budget::bytes(),
    };
    let x0 = world.spec.as_ref().map_or_else(|| vec![-0.48, 0.0], |s| s.initial_state.clone());
    let initial = InitialCondition { x0: &x0, history: &delays.initial_history, initial_input: &[0.0] };
    (steps, TimeDelayModel::build(&over, &params, &initial).expect("model"))
}

fn delay_free(world: &World) -> Abstraction {
    let over =
        Overapproximation::new(&world.partition, world.system.dynamics(), &world.inputs, &world.abstraction)
            .expect("over");
    Abstraction::build(&over).expect("abstraction")
}

/// THEORY.md 9.9: with alpha = 0 and r = 0 every state's successor cells are the delay-free
/// abstraction's, whatever the state delay and the segment ranges.
#[test]
fn zero_gain_and_no_input_delay_reduce_to_the_delay_free_model() {
    let world = load("paper-delay-free.toml");
    let free = delay_free(&world);
    for (theta, segments) in [
        (0.0, SegmentRanges::PerState),
        (0.2, SegmentRanges::PerState),
        (0.4, SegmentRanges::PerState),
        (0.2, SegmentRanges::PerCell),
    ] {
        let (_, model) = model_of(&world, &delays(theta, 0.0, 0.0), DelayRule::Sound, segments);
        assert!(model.n_states() >= 1);
        for s in 0..model.n_states() as u32 {
            let state = StateId(s);
            let cell = model.newest(state);
            for u in 0..world.inputs.n_inputs() as u32 {
                let mut cells: Vec<CellId> = successors(&model, state.node(), InputId(u))
                    .into_iter()
                    .map(|n| model.newest(StateId::of_node(n)))
                    .collect();
                cells.sort_unstable();
                cells.dedup();
                assert_eq!(
                    cells,
                    free.post(cell, InputId(u)).to_vec(),
                    "Theta = {theta}, state {s}, input {u}"
                );
            }
        }
    }
}

/// The successors of a state under an input, whatever holds the model.
fn successors(model: &TimeDelayModel, node: CellId, input: InputId) -> Vec<CellId> {
    (model as &dyn TransitionSystem).successors(node, input)
}

/// The store a model's transitions come from: its explicit store, or its shift register's
/// delay-free relation.
fn relation(model: &TimeDelayModel) -> &Abstraction {
    match model.nodes() {
        Nodes::Explicit { store, .. } => store,
        Nodes::Implicit(register) => register.relation(),
    }
}

/// With Theta = 0 and r = 0 the model is the delay-free abstraction of the arm with damping
/// l - alpha, state for cell.
#[test]
fn zero_delays_are_a_damping_change() {
    let world = load("paper-delay-free.toml");
    let (_, model) = model_of(&world, &delays(0.0, 0.0, 0.5), DelayRule::Sound, SegmentRanges::PerState);
    let mut damped = world.clone();
    damped.system = symbench::world::System::Arm(symbench::model::Arm { m: 1.96, l: 1.0 });
    let free = delay_free(&damped);
    for s in 0..model.n_states() as u32 {
        let cell = model.newest(StateId(s));
        for u in 0..world.inputs.n_inputs() as u32 {
            let cells: Vec<CellId> = successors(&model, StateId(s).node(), InputId(u))
                .into_iter()
                .map(|n| model.newest(StateId::of_node(n)))
                .collect();
            let mut sorted = cells.clone();
            sorted.sort_unstable();
            assert_eq!(sorted, free.post(cell, InputId(u)).to_vec(), "state {s}, input {u}");
        }
    }
}

/// The input delay makes the state carry the pending inputs: the applied one is the oldest,
/// and choosing u appends it (the buffer is FIFO).
#[test]
fn pending_inputs_are_a_fifo() {
    let world = load("paper-delay-free.toml");
    let (_, model) = model_of(&world, &delays(0.0, 0.4, 0.0), DelayRule::Sound, SegmentRanges::PerState);
    let initial = model.state(model.initial());
    let zero = world.inputs.nearest(&[0.0]).expect("u = 0");
    assert_eq!(initial.pending, vec![zero, zero]);
    for u in [InputId(3), InputId(20)] {
        for n in successors(&model, model.initial().node(), u) {
            let next = model.state(StateId::of_node(n));
            assert_eq!(next.pending, vec![zero, u]);
        }
    }
}

/// The sound rule survives sampled histories on the paper's grid, for an input delay, a state
/// delay of one and of two periods, per state and per cell, and for delays that are not whole
/// periods (THEORY.md 9.11 (c)): r = 1.5 tau and Theta = 1.5 tau, r = 0.25 tau with Theta = 0,
/// r = 2.5 tau with Theta = 1.25 tau, and Theta = 2 tau per cell (lags 0 and 1).
#[test]
fn checker_finds_no_violation_in_the_sound_model() {
    let world = load("paper-delay-free.toml");
    // Windows of two inputs make 625 periods per cell with the 25 inputs: 5 inputs keep them 25.
    let mut coarse = world.clone();
    let axis = symbench::space::quantize::Quantizer::uniform(1.0)
        .and_then(|q| q.axis(-2.5, 2.5, symbench::space::quantize::CellSet::LevelsInX))
        .expect("axis");
    coarse.inputs = symbench::abstraction::InputSet::product(&[axis]).expect("inputs");
    assert_eq!(coarse.inputs.n_inputs(), 5);
    let params = CheckParams { random_per_cell: 4, ..world.check.clone() };
    for (world, d, segments) in [
        (&world, delays(0.2, 0.2, 0.5), SegmentRanges::PerState),
        (&world, delays(0.4, 0.0, 0.5), SegmentRanges::PerState),
        (&world, delays(0.2, 0.2, 0.5), SegmentRanges::PerCell),
        (&world, delays(0.0, 0.2, -0.5), SegmentRanges::PerState),
        (&world, delays(0.4, 0.2, 0.5), SegmentRanges::PerCell),
        (&coarse, delays(0.3, 0.3, 0.5), SegmentRanges::PerCell),
        (&coarse, delays(0.0, 0.05, 0.5), SegmentRanges::PerCell),
        (&coarse, delays(0.25, 0.5, 0.5), SegmentRanges::PerCell),
        (&coarse, delays(0.3, 0.1, 0.5), SegmentRanges::Global),
    ] {
        let steps = DelaySteps::new(&d, world.abstraction.tau_secs, 2).expect("steps");
        let dynamics = DelayedDynamics::new(world.system.dynamics(), &steps);
        let over = Overapproximation::new(&world.partition, &dynamics, &world.inputs, &world.abstraction)
            .expect("over");
        let (_, model) = model_of(world, &d, DelayRule::Sound, segments);
        let report = check_time_delay(&over, &model, &params).expect("check");
        assert!(report.steps_checked > 0);
        assert_eq!(report.violations, 0, "{d:?} {segments:?}: {:?}", report.counterexamples.first());
    }
}

/// An input delay that is not a whole number of periods: the state carries the whole periods
/// plus one pending input, the period applies two of them (switching at the fraction), and the
/// boxes differ from those of the whole periods on either side whenever the two inputs differ.
#[test]
fn fractional_input_delay_switches_the_input_inside_the_period() {
    let world = load("paper-delay-free.toml");
    let (steps, model) = model_of(&world, &delays(0.2, 0.3, 0.2), DelayRule::Sound, SegmentRanges::PerCell);
    assert_eq!((steps.n_pending, steps.window()), (2, 2));
    let zero = world.inputs.nearest(&[0.0]).expect("u = 0");
    assert_eq!(model.state(model.initial()).pending, vec![zero, zero]);
    let (_, whole) = model_of(&world, &delays(0.2, 0.2, 0.2), DelayRule::Sound, SegmentRanges::PerCell);
    let n_inputs = world.inputs.n_inputs();
    let pick = |m: &TimeDelayModel, cell: u32, pending: &[InputId]| {
        let state = (0..m.n_states() as u32)
            .map(StateId)
            .find(|s| m.newest(*s) == CellId(cell) && m.state(*s).pending == pending)
            .expect("state");
        m.step(state, InputId(0)).expect("computed").reach.clone()
    };
    let (lo, hi) = (InputId(0), InputId(n_inputs as u32 - 1));
    // (p1, p2) = (lo, hi): lo on the first half, hi on the second.
    let mixed = pick(&model, 12, &[lo, hi]);
    assert_eq!(model.applied_window(StateId(0), InputId(0)).len(), 2);
    let all_lo = pick(&whole, 12, &[lo]);
    let all_hi = pick(&whole, 12, &[hi]);
    let centre = |b: &symbench::math::BoxN| b.centre()[1];
    assert!(centre(&all_lo) < centre(&mixed) && centre(&mixed) < centre(&all_hi), "{mixed:?}");
}

/// Eq. (17) as printed: theta2 = 0 on unrefined knot cells makes each box a point, and the
/// checker finds concrete successors outside it (THEORY.md 7.11).
#[test]
fn checker_refutes_the_papers_eq_17() {
    let world = load("paper-delay-free.toml");
    let d = delays(0.2, 0.0, 0.2);
    let steps = DelaySteps::new(&d, world.abstraction.tau_secs, 2).expect("steps");
    let dynamics = DelayedDynamics::new(world.system.dynamics(), &steps);
    let over =
        Overapproximation::new(&world.partition, &dynamics, &world.inputs, &world.abstraction).expect("over");
    let (_, model) =
        model_of(&world, &d, DelayRule::PaperLiteral { lipschitz: 3.66 }, SegmentRanges::PerState);
    assert!(!model.is_sound());
    let report = check_time_delay(&over, &model, &world.check).expect("check");
    assert!(report.violations > 0, "{report:?}");
}

/// The model, its store and its numbering do not depend on the thread count, whether built
/// breadth-first (per state) or densely (per cell).
#[test]
fn model_is_the_same_on_one_and_two_threads() {
    let world = load("paper-delay-free.toml");
    let d = delays(0.2, 0.2, 0.3);
    for segments in [SegmentRanges::PerState, SegmentRanges::PerCell] {
        let build = |threads| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("pool");
            pool.install(|| model_of(&world, &d, DelayRule::Sound, segments).1)
        };
        let (a, b) = (build(1), build(2));
        assert!(relation(&a).same_relation(relation(&b)), "{segments:?}");
        assert_eq!((a.n_states(), a.initial()), (b.n_states(), b.initial()));
        for s in 0..a.n_states() as u32 {
            assert_eq!(a.state(StateId(s)), b.state(StateId(s)));
        }
    }
}

/// A closed loop on the delayed ODE, driven by a controller synthesized on the model, follows
/// listed successors at every instant (it never leaves the relation) and meets a reach target.
#[test]
fn delay_aware_controller_follows_the_model_on_the_delayed_ode() {
    let world = load("arm-uniform-fine.toml");
    let d = delays(0.2, 0.2, 0.2);
    let (_, model) = model_of(&world, &d, DelayRule::Sound, SegmentRanges::PerCell);
    let spec = world.spec.as_ref().expect("spec");
    let games = time_delay_games(&model);
    let controller = Controller::synthesize_with(games.as_ref(), &spec.rounded, SynthesisKind::Sound)
        .expect("synthesis runs");
    assert!(controller.value(0, model.initial().node()).is_some(), "the initial state wins");
    let mut plant =
        OdePlant::with_delays(world.system.dynamics(), &spec.initial_state, 0.001, &d, None).expect("plant");
    let parts = sim::Loop {
        partition: &world.partition,
        state_set: &world.state_set,
        system: &model,
        inputs: &world.inputs,
        controller: &controller,
        tracking: Tracking::TimeDelay(&model),
    };
    let trace = sim::run(&parts, &mut plant, &SimParams::new(0.2, 60.0)).expect("run");
    assert_eq!(trace.outcome, Outcome::Met, "{:?}", trace.events.last());
    assert!(trace.steps.iter().all(|s| s.state.is_some()));
}

/// The implicit model (the shift register the games solve level by level, nothing of the
/// product stored) and its expansion into an explicit store (what the per-cell model built
/// before, renumbered block-major) give the same controller on `world`: the same targets and
/// steps-to-go in every mode, and the same chosen input at every state of every mode.
fn implicit_and_explicit_controllers_agree(world_file: &str, every_nth_state: usize) {
    let world = load(world_file);
    let implicit = symbench::job::synthesize::synthesize(&world).expect("synthesis");
    let model = implicit.built.time_delay().expect("a time-delay model");
    let Nodes::Implicit(register) = model.nodes() else {
        panic!("{world_file}: the per-cell model is implicit")
    };
    let store = register.expand();
    assert_eq!(
        store.n_transitions(),
        model.stats().transitions,
        "{world_file}: the counts are the product's"
    );
    let spec = world.spec.as_ref().expect("spec");
    let games = symbench::synthesis::controller::StoreGames::of(&store, model);
    let explicit = Controller::synthesize_with(&games, &spec.rounded, spec.synthesis).expect("synthesis");
    let (a, b) = (&implicit.controller, &explicit);
    assert_eq!((a.n_modes(), a.games, a.iterations), (b.n_modes(), b.games, b.iterations), "{world_file}");
    assert_eq!(a.stages, b.stages, "{world_file}: targets and steps-to-go per mode");
    assert!(a.stats().winning_cells > 0, "{world_file}: a controller exists");
    for mode in 0..a.n_modes() {
        for s in (0..model.n_states() as u32).step_by(every_nth_state) {
            let node = CellId(s);
            assert_eq!(
                a.choose(model, &world.inputs, mode, node),
                b.choose(&store, &world.inputs, mode, node),
                "{world_file}: mode {mode}, state {s}"
            );
        }
    }
}

/// The default world (r = Theta = tau, 25 inputs: 93,025 states, 25 million transitions).
#[test]
fn implicit_model_gives_the_explicit_controller_on_the_default_world() {
    implicit_and_explicit_controllers_agree("arm-log-fine-time-delay.toml", 3);
}

/// Two pending inputs (628,849 states, 87 million transitions: about 1 GB explicit).
#[test]
#[ignore = "heavy: the explicit store of 87 million transitions (cargo test --release -- --ignored)"]
fn implicit_model_gives_the_explicit_controller_with_two_pending_inputs() {
    implicit_and_explicit_controllers_agree("arm-log-fine-input-delay.toml", 1);
}
