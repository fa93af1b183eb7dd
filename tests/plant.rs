//! The plants of issue 4: the Rapier arm against an RK4 solution of the model, the input delay
//! line and the delayed state term of eq. (21) on both plants, `run` on the Rapier plant,
//! `plant-check`, and the errors and outcomes for bad physics and diverging runs.

mod common;

use common::{arg, json_of, symbench, variant, world, write_world};
use symbench::math::Rk4;
use symbench::model::{Arm, Dynamics};
use symbench::plant::rapier::{ArmPhysics, RapierArm, arm_plant};
use symbench::plant::{Delays, InitialHistory, Plant, PlantKind, PlantSample};

const DT_SECS: f64 = 0.001;
const TAU_SECS: f64 = 0.2;

/// A fixed, deterministic profile: piecewise-constant inputs switching every tau, spanning the
/// paper's input range [-2.4, 2.4] without driving the arm over the top.
fn profile(n_periods: usize) -> Vec<f64> {
    (0..n_periods)
        .map(|k| (2.4 * (0.9 * k as f64).sin() * (0.37 * k as f64).cos() * 10.0).round() / 10.0)
        .collect()
}

fn run_profile(plant: &mut dyn Plant, inputs: &[f64]) -> Vec<PlantSample> {
    let mut samples = Vec::new();
    for u in inputs {
        plant.advance(&[*u], TAU_SECS, &mut samples).expect("advances");
    }
    samples
}

/// Per component, the largest |a - b| over all samples.
fn max_deviation(a: &[PlantSample], b: &[PlantSample]) -> [f64; 2] {
    assert_eq!(a.len(), b.len());
    let mut worst = [0.0f64; 2];
    for (p, q) in a.iter().zip(b) {
        assert!((p.t_secs - q.t_secs).abs() < 1e-12);
        for (i, w) in worst.iter_mut().enumerate() {
            *w = w.max((p.x[i] - q.x[i]).abs());
        }
    }
    worst
}

/// Issue 4: without delays, the Rapier arm and an RK4 solution of eq. (18)-(19) agree over 10 s of
/// a fixed input profile. Measured at dt = 1 ms: 7.0e-5 rad and 1.7e-4 rad/s (README); the test
/// allows 5e-4 in each component.
#[test]
fn rapier_arm_follows_rk4_over_ten_seconds_without_delays() {
    let arm = Arm::PAPER;
    let x0 = [-0.48, 0.0];
    let inputs = profile(50);
    let mut rapier =
        RapierArm::new(&arm, &ArmPhysics::default(), &x0, DT_SECS, &Delays::none(1), None).expect("arm");
    let samples = run_profile(&mut rapier, &inputs);
    assert_eq!(samples.len(), 10_000);
    // An independent RK4 of the model, one step per physics step, the input held per period.
    let mut x = x0.to_vec();
    let mut rk4 = Rk4::new(2);
    let mut worst = [0.0f64; 2];
    for (k, s) in samples.iter().enumerate() {
        let u = [inputs[k / 200]];
        rk4.integrate(|x, dx| arm.rhs(x, &u, dx), &mut x, DT_SECS, 1);
        for (i, w) in worst.iter_mut().enumerate() {
            *w = w.max((s.x[i] - x[i]).abs());
        }
    }
    eprintln!("rapier vs rk4 over 10 s: {worst:?}");
    assert!(worst[0] < 5e-4 && worst[1] < 5e-4, "{worst:?}");
    // The profile exercises the arm: it swings both ways by more than 0.3 rad.
    let lo = samples.iter().map(|s| s.x[0]).fold(f64::INFINITY, f64::min);
    let hi = samples.iter().map(|s| s.x[0]).fold(f64::NEG_INFINITY, f64::max);
    assert!(lo < -0.3 && hi > 0.3, "range [{lo}, {hi}]");
}

/// The delay line is FIFO: a step commanded at t0 reaches both plants at the physics step
/// starting at t0 + r, for r a multiple of dt and for one that is not (then the next step start).
#[test]
fn step_input_appears_r_later_on_both_plants() {
    let arm = Arm::PAPER;
    for (r, first_step) in [(0.05, 250), (0.0505, 251), (0.2, 400), (0.0, 200)] {
        let delays = Delays { input_delay_secs: r, initial_input: vec![-0.5], ..Delays::none(1) };
        for kind in [PlantKind::Rapier, PlantKind::Ode] {
            let mut plant =
                arm_plant(kind, &arm, &ArmPhysics::default(), &[0.0, 0.0], DT_SECS, &delays, None)
                    .expect("plant");
            let samples = run_profile(plant.as_mut(), &[0.0, 1.0, 1.0]);
            let applied: Vec<f64> = samples.iter().map(|s| s.u_applied[0]).collect();
            let commanded: Vec<f64> = samples.iter().map(|s| s.u_commanded[0]).collect();
            let first = applied.iter().position(|u| *u == 1.0).expect("the step arrives");
            assert_eq!(first, first_step, "{kind:?}, r = {r}");
            // Before the step: the initial input until r, then the command of t = 0 (u = 0).
            let initial_steps = ((r / DT_SECS) - 1e-9).ceil() as usize;
            assert!(applied[..initial_steps].iter().all(|u| *u == -0.5), "{kind:?}, r = {r}");
            assert!(applied[initial_steps.min(200)..first].iter().all(|u| *u == 0.0), "{kind:?}, r = {r}");
            assert!(applied[first..].iter().all(|u| *u == 1.0), "{kind:?}, r = {r}");
            assert!(commanded[200..].iter().all(|u| *u == 1.0) && commanded[..200].iter().all(|u| *u == 0.0));
        }
    }
}

/// With alpha != 0 the delayed term changes the trajectory, and it changes it the same way on
/// both plants: the Rapier arm with delays follows the ODE with the same delays (measured
/// 1.1e-4 rad, 2.4e-4 rad/s over 10 s; allowed 5e-4) while the delays move the ODE's trajectory
/// by 0.090 rad, 0.18 rad/s (required: more than 0.05 rad).
#[test]
fn delayed_term_changes_both_plants_alike() {
    let arm = Arm::PAPER;
    let x0 = [-0.48, 0.0];
    let inputs = profile(50);
    let delays = Delays {
        input_delay_secs: 0.05,
        delayed_gain: 0.2,
        state_delay_secs: 0.4,
        initial_input: vec![0.0],
        initial_history: InitialHistory::Table {
            times_secs: vec![-0.4, -0.2, 0.0],
            states: vec![vec![-0.3, -0.5], vec![-0.4, -0.4], x0.to_vec()],
        },
        delayed_component: None,
    };
    let physics = ArmPhysics::default();
    let mut runs = Vec::new();
    for (kind, d) in
        [(PlantKind::Rapier, &delays), (PlantKind::Ode, &delays), (PlantKind::Ode, &Delays::none(1))]
    {
        let mut plant = arm_plant(kind, &arm, &physics, &x0, DT_SECS, d, None).expect("plant");
        runs.push(run_profile(plant.as_mut(), &inputs));
    }
    let same = max_deviation(&runs[0], &runs[1]);
    let effect = max_deviation(&runs[1], &runs[2]);
    eprintln!("delayed: rapier vs ode {same:?}; delayed vs delay-free ode {effect:?}");
    assert!(same[0] < 5e-4 && same[1] < 5e-4, "{same:?}");
    assert!(effect[0] > 0.05, "{effect:?}");
    // The first Theta reads the initial table: x2(-0.4) = -0.5 gives alpha x2 = -0.1.
    assert!((runs[0][0].delayed_term + 0.1).abs() < 1e-12 && (runs[1][0].delayed_term + 0.1).abs() < 1e-12);
    // After Theta it reads the plant's own past: at t = 1 s, alpha x2(0.6) of the same run.
    for run in &runs[..2] {
        let at_1s = &run[1000];
        let past = &run[599];
        assert!((past.t_secs - 0.6).abs() < 1e-9);
        assert!((at_1s.delayed_term - 0.2 * past.x[1]).abs() < 1e-12);
    }
}

/// The main job runs the delayed arm (r = Theta = 0.2 s, alpha = 0.2) on Rapier with a
/// delay-aware controller: the applied input lags the commanded one, and the guarantee is
/// conditional on the disturbance bound covering the measured mismatch.
#[test]
fn default_run_is_on_the_rapier_arm_and_meets_the_specification() {
    let out = symbench(&["run", "--json"]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let j = json_of(&out);
    let sim = &j["simulation"];
    assert_eq!(sim["plant"], "rapier");
    assert_eq!(sim["outcome"], "met");
    assert_eq!(sim["waypoints_reached"], 12);
    assert_eq!(sim["guarantee_on_plant"], "conditional");
    assert!(sim["max_input_difference"].as_f64().unwrap_or(0.0) > 0.0, "the input delay shows");
    assert_eq!(sim["delays"]["input_delay_secs"], 0.2);
    assert_eq!(sim["delays"]["delayed_gain"], 0.2);
    assert_eq!(sim["delays"]["state_delay_secs"], 0.2);
    let out = symbench(&["plant-check", arg(&world("arm-log-fine-time-delay.toml")), "--cells", "50"]);
    assert_eq!(out.status.code(), Some(0), "w covers the Rapier arm's mismatch with these delays");
    let text = String::from_utf8_lossy(&symbench(&["run"]).stdout).to_string();
    assert!(text.contains("plant        rapier (uniform rod L = 7.508 m"), "{text}");
}

/// A delay-free controller on a delayed plant is an experiment: the run reports its outcome and
/// the exit code follows it. Golden on both plants (regenerate with
/// `cargo run --release -- run worlds/arm-log-fine-delayed.toml --plant rapier --json`): met,
/// 63 steps, 56 cells.
#[test]
fn delayed_world_is_an_experiment_with_an_outcome() {
    for plant in ["rapier", "ode"] {
        let out = symbench(&["run", arg(&world("arm-log-fine-delayed.toml")), "--plant", plant, "--json"]);
        let j = json_of(&out);
        let sim = &j["simulation"];
        assert_eq!(sim["plant"], plant);
        let met = sim["spec_met"] == true;
        assert_eq!(out.status.code(), Some(if met { 0 } else { 1 }), "{plant}");
        assert_eq!(sim["delays"]["input_delay_secs"], 0.05);
        assert_eq!(sim["delays"]["delayed_gain"], 0.2);
        assert_eq!(sim["delays"]["state_delay_secs"], 0.4);
        // The applied input lags the commanded one.
        assert!(sim["max_input_difference"].as_f64().unwrap_or(0.0) > 0.1, "{plant}: {sim}");
        assert_eq!(sim["outcome"], "met", "{plant}");
        assert_eq!(sim["steps"], 63, "{plant}");
        assert_eq!(sim["cells_visited"], 56, "{plant}");
    }
}

/// A delayed term strong enough to make the arm unstable (alpha = 50 with Theta = one step): the
/// state leaves X's divergence box within the first period, on both plants, and the summary
/// says when, from which cell and under which input.
#[test]
fn diverging_plant_stops_with_the_diverged_outcome() {
    // The delay-free abstraction by name: the delays are the plant's experiment.
    let text = format!(
        "{}\n[delays]\ndelayed_gain = 50.0\nstate_delay_secs = 0.001\n",
        std::fs::read_to_string(world("arm-uniform-fine.toml"))
            .expect("world")
            .replace("[abstraction]\n", "[abstraction]\ndelay_model = \"none\"\n")
    );
    let path = write_world("diverging.toml", &text);
    for plant in ["rapier", "ode"] {
        let out = symbench(&["run", arg(&path), "--plant", plant, "--json"]);
        assert_eq!(out.status.code(), Some(1), "{plant}: {}", String::from_utf8_lossy(&out.stderr));
        let j = json_of(&out);
        assert_eq!(j["simulation"]["outcome"], "diverged", "{plant}");
        let text =
            String::from_utf8_lossy(&symbench(&["run", arg(&path), "--plant", plant]).stdout).to_string();
        assert!(text.contains("outcome      diverged"), "{plant}: {text}");
        // Where it happened: the time, the cell the period started in, the input and the state.
        let line = text.lines().find(|l| l.starts_with("diverged ")).unwrap_or_default();
        for part in ["the plant diverged at t = ", " from cell ", " under u = [", "]: x = ["] {
            assert!(line.contains(part), "{plant}: {part:?} in {line:?}");
        }
    }
}

/// Bad physical parameters and delays: exit 2, the file and the key named, no panic.
#[test]
fn bad_physics_and_delays_get_clear_errors() {
    let base = "arm-uniform-fine.toml";
    let with =
        |section: &str| format!("{}\n{section}\n", std::fs::read_to_string(world(base)).expect("world"));
    let cases: Vec<(&str, String, &str)> = vec![
        ("zero link mass", with("[plant]\nlink_mass_kg = 0.0"), "plant.link_mass_kg"),
        ("negative gravity", with("[plant]\ngravity_m_per_s2 = -9.81"), "plant.gravity_m_per_s2"),
        ("no solver iterations", with("[plant]\nsolver_iterations = 0"), "plant.solver_iterations"),
        ("unknown plant key", with("[plant]\nlink_length_m = 7.5"), "link_length_m"),
        ("zero dt", with("[simulation]\ndt_secs = 0.0"), "simulation.dt_secs"),
        ("negative input delay", with("[delays]\ninput_delay_secs = -0.05"), "delays.input_delay_secs"),
        ("negative state delay", with("[delays]\nstate_delay_secs = -0.4"), "delays.state_delay_secs"),
        ("state delay below dt", with("[delays]\nstate_delay_secs = 0.0004"), "delays.state_delay_secs"),
        ("initial input size", with("[delays]\ninitial_input = [0.0, 1.0]"), "delays.initial_input"),
        (
            "history too short",
            with(
                "[delays]\nstate_delay_secs = 0.4\ninitial_history = { times_secs = [-0.3, 0.0], states = [[-0.48, 0.0], [-0.48, 0.0]] }",
            ),
            "delays.initial_history.times_secs",
        ),
        (
            "history not ending at the initial state",
            with(
                "[delays]\nstate_delay_secs = 0.4\ninitial_history = { times_secs = [-0.4, 0.0], states = [[0.0, 0.0], [0.0, 0.0]] }",
            ),
            "delays.initial_history.states",
        ),
        (
            "history not ending at 0",
            with(
                "[delays]\nstate_delay_secs = 0.4\ninitial_history = { times_secs = [-0.4, -0.1], states = [[-0.48, 0.0], [-0.48, 0.0]] }",
            ),
            "delays.initial_history.times_secs",
        ),
        ("unknown history form", with("[delays]\ninitial_history = \"linear\""), "delays.initial_history"),
        (
            "history table without states",
            with("[delays]\ninitial_history = { times_secs = [-0.4, 0.0] }"),
            "delays.initial_history",
        ),
    ];
    for (what, text, key) in cases {
        let path = write_world("badplant.toml", &text);
        for command in ["run", "plant-check"] {
            let out = symbench(&[command, arg(&path)]);
            let err = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(2), "{what} ({command}): {err}");
            assert!(err.contains("badplant.toml"), "{what}: message does not name the file: {err}");
            assert!(err.contains(key), "{what}: message does not name {key}: {err}");
            assert!(!err.contains("panicked"), "{what}: {err}");
        }
    }
    // m = 0 is a valid model, but not a rod: the Rapier plant refuses it, the ODE plant runs.
    let path = write_world("nogravity.toml", &variant(base, "m = 1.96", "m = 0.0"));
    let out = symbench(&["run", arg(&path)]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("nogravity.toml") && err.contains("system.m"), "{err}");
    let out = symbench(&["plant-check", arg(&path)]);
    assert_eq!(out.status.code(), Some(2));
    let out = symbench(&["run", arg(&path), "--plant", "ode"]);
    assert_ne!(out.status.code(), Some(2), "{}", String::from_utf8_lossy(&out.stderr));
}

/// `plant-check` measures the mismatch, warns when w does not cover it (exit 1), and is satisfied
/// by the w it suggests (exit 0).
#[test]
fn plant_check_warns_unless_the_disturbance_covers_the_mismatch() {
    let out = symbench(&["plant-check", arg(&world("arm-uniform-fine.toml")), "--cells", "6", "--json"]);
    assert_eq!(out.status.code(), Some(1), "{}", String::from_utf8_lossy(&out.stderr));
    let j = json_of(&out);
    assert_eq!(j["covered"], false);
    assert_eq!(j["period"]["n_cells"], 6);
    assert_eq!(j["period"]["n_runs"], 6 * 25);
    let dev: Vec<f64> =
        j["period"]["max_deviation"].as_array().expect("array").iter().filter_map(|v| v.as_f64()).collect();
    assert_eq!(dev.len(), 2);
    assert!(dev.iter().all(|d| *d > 0.0 && *d < 1e-3), "{dev:?}");
    let long: Vec<f64> =
        j["horizon"]["max_deviation"].as_array().expect("array").iter().filter_map(|v| v.as_f64()).collect();
    assert!(long.iter().all(|d| *d > 0.0 && *d < 1e-3), "{long:?}");
    assert_eq!(j["horizon"]["horizon_secs"], 10.0);
    assert!((j["rod"]["length_m"].as_f64().unwrap_or(0.0) - 7.5077).abs() < 1e-3);
    let text = String::from_utf8_lossy(
        &symbench(&["plant-check", arg(&world("arm-uniform-fine.toml")), "--cells", "6"]).stdout,
    )
    .to_string();
    assert!(text.contains("WARNING"), "{text}");

    let w: Vec<f64> = j["period"]["suggested_disturbance"]
        .as_array()
        .expect("array")
        .iter()
        .filter_map(|v| v.as_f64())
        .collect();
    let covered = write_world(
        "covered.toml",
        &variant(
            "arm-uniform-fine.toml",
            "overflow = \"inadmissible\"",
            &format!("overflow = \"inadmissible\"\ndisturbance = [{:e}, {:e}]", w[0], w[1]),
        ),
    );
    let out = symbench(&["plant-check", arg(&covered), "--cells", "6", "--json"]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let j = json_of(&out);
    assert_eq!(j["covered"], true);
    let text = String::from_utf8_lossy(&symbench(&["plant-check", arg(&covered), "--cells", "6"]).stdout)
        .to_string();
    assert!(!text.contains("WARNING") && text.contains("covered      yes"), "{text}");
}

/// The shipped world whose w covers the Rapier arm's mismatch: plant-check is satisfied and the
/// specification is met on the Rapier plant. Golden: 523,257 transitions (regenerate with
/// `cargo run --release -- run worlds/arm-log-fine-rapier.toml --json`).
#[test]
fn covering_world_passes_plant_check_and_meets_the_specification() {
    let path = world("arm-log-fine-rapier.toml");
    let out = symbench(&["plant-check", arg(&path), "--cells", "10", "--json"]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(json_of(&out)["covered"], true);
    let out = symbench(&["run", arg(&path), "--json"]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let j = json_of(&out);
    assert_eq!(j["abstraction"]["transitions"], 523_257);
    assert_eq!(j["simulation"]["plant"], "rapier");
    assert_eq!(j["simulation"]["outcome"], "met");
}
