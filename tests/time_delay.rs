//! The time-delay model (THEORY.md 9) from the library: its reduction to the delay-free model,
//! its sampled soundness against the delay equation, the paper's eq. (17) refuted, determinism
//! across thread counts, and a closed loop on the delayed ODE that follows the model's states.

mod common;

use symbench::abstraction::time_delay::params::{DelayRule, DelaySteps, SegmentRanges, TimeDelayParams};
use symbench::abstraction::time_delay::rule::DelayedDynamics;
use symbench::abstraction::time_delay::state::StateId;
use symbench::abstraction::time_delay::{InitialCondition, TimeDelayModel};
use symbench::abstraction::{Abstraction, InputId, Overapproximation};
use symbench::check::CheckParams;
use symbench::check::time_delay::check_time_delay;
use symbench::plant::{Delays, OdePlant};
use symbench::sim::{self, Outcome, SimParams, Tracking};
use symbench::space::grid::CellId;
use symbench::synthesis::controller::{Controller, SynthesisKind};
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
    let steps = DelaySteps::new(delays, world.abstraction.tau_secs, 2).expect("whole periods");
    let dynamics = DelayedDynamics::new(world.system.dynamics(), &steps);
    let over =
        Overapproximation::new(&world.partition, &dynamics, &world.inputs, &world.abstraction).expect("over");
    let params =
        TimeDelayParams { rule, steps, segments, level_step: 0.1, max_bytes: symbench::budget::bytes() };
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
                let mut cells: Vec<CellId> = model
                    .store()
                    .post(state.node(), InputId(u))
                    .iter()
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
            let cells: Vec<CellId> = model
                .store()
                .post(StateId(s).node(), InputId(u))
                .iter()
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
        for n in model.store().post(model.initial().node(), u) {
            let next = model.state(StateId::of_node(n));
            assert_eq!(next.pending, vec![zero, u]);
        }
    }
}

/// The sound rule survives sampled histories on the paper's grid, for an input delay, a state
/// delay of one and of two periods, per state and per cell.
#[test]
fn checker_finds_no_violation_in_the_sound_model() {
    let world = load("paper-delay-free.toml");
    let params = CheckParams { random_per_cell: 4, ..world.check.clone() };
    for (d, segments) in [
        (delays(0.2, 0.2, 0.5), SegmentRanges::PerState),
        (delays(0.4, 0.0, 0.5), SegmentRanges::PerState),
        (delays(0.2, 0.2, 0.5), SegmentRanges::PerCell),
        (delays(0.0, 0.2, -0.5), SegmentRanges::PerState),
    ] {
        let steps = DelaySteps::new(&d, world.abstraction.tau_secs, 2).expect("steps");
        let dynamics = DelayedDynamics::new(world.system.dynamics(), &steps);
        let over = Overapproximation::new(&world.partition, &dynamics, &world.inputs, &world.abstraction)
            .expect("over");
        let (_, model) = model_of(&world, &d, DelayRule::Sound, segments);
        let report = check_time_delay(&over, &model, &params).expect("check");
        assert!(report.steps_checked > 0);
        assert_eq!(report.violations, 0, "{d:?} {segments:?}: {:?}", report.counterexamples.first());
    }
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
        assert!(a.store().same_relation(b.store()), "{segments:?}");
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
    let lifted = spec.rounded.lifted(|mask| model.lift(mask));
    let controller =
        Controller::synthesize(model.store(), &lifted, SynthesisKind::Sound).expect("synthesis runs");
    assert!(controller.value(0, model.initial().node()).is_some(), "the initial state wins");
    let mut plant =
        OdePlant::with_delays(world.system.dynamics(), &spec.initial_state, 0.001, &d, None).expect("plant");
    let parts = sim::Loop {
        partition: &world.partition,
        state_set: &world.state_set,
        abstraction: model.store(),
        inputs: &world.inputs,
        controller: &controller,
        tracking: Tracking::TimeDelay(&model),
    };
    let trace = sim::run(&parts, &mut plant, &SimParams::new(0.2, 60.0)).expect("run");
    assert_eq!(trace.outcome, Outcome::Met, "{:?}", trace.events.last());
    assert!(trace.steps.iter().all(|s| s.state.is_some()));
}
