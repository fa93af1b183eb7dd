//! Systems written in the world file (`system.kind = "expression"`): the arm written as
//! expressions gives the hand-coded arm's abstraction, its derived growth bound is the
//! hand-written one within rounding, the checker finds no violation (RK4 with a margin and the
//! validated mode), and `run` drives the system's ODE, with its delays on the state it names.

mod common;

use common::*;
use symbench::model::{Arm, Dynamics};
use symbench::world::World;

/// `paper-delay-free` with the arm written as expressions, and `extra` appended to
/// `[abstraction]`.
fn expression_paper_world(name: &str, extra: &str) -> std::path::PathBuf {
    let text = std::fs::read_to_string(world("paper-delay-free.toml")).expect("shipped");
    let text = text.replace(
        "kind = \"arm\"\nm = 1.96   # gravity coefficient, 1/s^2\nl = 1.5    # damping coefficient, 1/s\n",
        "kind = \"expression\"\nstates = [\"x1\", \"x2\"]\ninputs = [\"u\"]\nparameters = { m = 1.96, l = 1.5 }\nf = [\"x2\", \"-m * sin(x1) - l * x2 + u\"]\n",
    );
    assert!(text.contains("kind = \"expression\""), "the system block was replaced");
    let text =
        text.replace("overflow = \"inadmissible\"\n", &format!("overflow = \"inadmissible\"\n{extra}\n"));
    write_world(name, &text)
}

fn abstract_json(world: &std::path::Path) -> serde_json::Value {
    let out = symbench(&["abstract", arg(world), "--json"]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    json_of(&out)
}

#[test]
fn the_arm_as_expressions_is_the_arm_abstraction_and_controller() {
    let expression = expression_paper_world("paper-expression.toml", "");
    let (a, b) = (abstract_json(&world("paper-delay-free.toml")), abstract_json(&expression));
    for key in ["cells", "admissible_pairs", "transitions", "self_loops", "sound"] {
        assert_eq!(a[key], b[key], "{key}");
    }
    assert_eq!(b["transitions"], 1831);
    // The export carries f as written, with the names and the parameters it reads.
    let export = temp_dir("expression-export").join("model.json");
    let out = symbench(&["abstract", arg(&expression), "--export", arg(&export)]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let e: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&export).expect("written")).expect("json");
    let system = &e["system"];
    assert_eq!(system["f"], serde_json::json!(["x2", "-m * sin(x1) - l * x2 + u"]));
    assert_eq!(
        (system["states"].clone(), system["inputs"].clone()),
        (serde_json::json!(["x1", "x2"]), serde_json::json!(["u"]))
    );
    assert_eq!(system["parameters"], serde_json::json!({"l": 1.5, "m": 1.96}));
    assert_eq!(symbench(&["verify", arg(&export)]).status.code(), Some(0));
    let synth = |w: &std::path::Path| json_of(&symbench(&["synth", arg(w), "--json"]));
    let (a, b) = (synth(&world("paper-delay-free.toml")), synth(&expression));
    assert_eq!(a["winning_cells"], b["winning_cells"]);
    assert_eq!(a["initial_winning"], b["initial_winning"]);
}

/// The derived `L(u)`: `[[0, 1], [sup |m cos x1|, -l]]` over one period's reach from the domain,
/// which holds x1 = 0, so the hand-written `[[0, 1], [|m|, -l]]` up to outward rounding, and
/// never below it.
#[test]
fn the_derived_growth_bound_is_the_hand_written_one_within_rounding() {
    let world = World::load(&expression_paper_world("paper-growth.toml", "")).expect("valid");
    let arm = Arm { m: 1.96, l: 1.5 };
    for id in world.inputs.input_ids() {
        let u = world.inputs.input(id);
        let (derived, written) = (world.system.growth_matrix(u), arm.growth_matrix(u));
        for (d, w) in derived.iter().zip(written.iter()) {
            assert!(*d >= *w && *d - *w <= 1e-12 * (1.0 + w.abs()), "u = {u:?}: {derived} against {written}");
        }
    }
}

#[test]
fn the_checker_finds_nothing_with_rk4_and_with_validated_integration() {
    for (name, extra) in [("paper-rk4.toml", "integration = \"rk4\""), ("paper-validated.toml", "")] {
        let w = expression_paper_world(name, extra);
        let out = symbench(&["check", arg(&w), "--samples", "0", "--json"]);
        assert_eq!(out.status.code(), Some(0), "{name}: {}", String::from_utf8_lossy(&out.stderr));
        let j = json_of(&out);
        assert_eq!(j["violations"], 0, "{name}");
        assert!(j["pairs_checked"].as_u64().expect("pairs") >= 371, "{name}: every admissible pair");
    }
    // Validated is the default; its proven bound is far below RK4's default margin of 1e-6, so
    // the counts stay within a percent.
    let validated = abstract_json(&expression_paper_world("paper-validated-count.toml", ""));
    assert_eq!(validated["integration"], "validated");
    let rk4 = abstract_json(&expression_paper_world("paper-rk4-count.toml", "integration = \"rk4\""));
    assert_eq!(rk4["integration"], "rk4");
    let (v, r) = (validated["transitions"].as_u64().expect("n"), rk4["transitions"].as_u64().expect("n"));
    assert!(v.abs_diff(r) <= r / 100, "validated {v} against rk4 {r}");
}

/// The main job's world (`arm-log-fine-time-delay`: r = Theta = tau, alpha = 0.2) with the arm
/// written as expressions, x2 named as the delayed state: the time-delay model is built from the
/// expressions, and the controller meets S on the system's ODE plant (the default plant of a
/// system that is not the arm) with the guarantee; the Rapier plant is refused by name.
#[test]
fn an_expression_system_with_delays_runs_on_its_ode() {
    let text = variant(
        "arm-log-fine-time-delay.toml",
        "kind = \"arm\"\nm = 1.96\nl = 1.5\n",
        "kind = \"expression\"\nstates = [\"x1\", \"x2\"]\ninputs = [\"u\"]\nparameters = { m = 1.96, l = 1.5 }\nf = [\"x2\", \"-m * sin(x1) - l * x2 + u\"]\n",
    )
    .replace("[delays]\n", "[delays]\ndelayed_state = \"x2\"\n");
    let w = write_world("expression-time-delay.toml", &text);
    let out = symbench(&["run", arg(&w), "--json", "--no-record"]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let j = json_of(&out);
    let sim = &j["simulation"];
    assert_eq!((sim["plant"].as_str(), sim["outcome"].as_str()), (Some("ode"), Some("met")), "{sim}");
    assert_eq!(sim["guarantee_on_plant"], "holds");
    assert_eq!(j["abstraction"]["model"], "time-delay");
    assert_eq!(j["abstraction"]["time_delay"]["states"], 93_025);
    let out = symbench(&["run", arg(&w), "--plant", "rapier", "--no-record"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("system.kind") && err.contains("--plant ode"), "{err}");
}

/// The delayed term acts on the state the world names: with Theta = 0 it is `alpha x_j(t)`, so
/// `x1' = -x1 + alpha x1` decays as `e^{-(1 - alpha) t}` from x1 = 1 and x2 stays where it is.
#[test]
fn the_delayed_term_acts_on_the_named_state() {
    let text = r#"
[system]
kind = "expression"
states = ["x1", "x2"]
inputs = ["u"]
f = ["-x1 + u", "u"]

[state]
lo = [-2.0, -2.0]
hi = [2.0, 2.0]
quantizer = { kind = "uniform", eta = 0.5 }

[input]
lo = [-1.0]
hi = [1.0]
quantizer = { kind = "uniform", eta = 1.0 }

[abstraction]
tau_secs = 0.5
delay_model = "none"

[spec]
kind = "reach"
initial_state = [1.0, 0.5]
target = { lo = [-0.5, -0.5], hi = [0.5, 0.5] }

[delays]
delayed_gain = 0.25
delayed_state = "x1"
"#;
    let world = World::parse(text, std::path::Path::new("named-delay.toml")).expect("valid");
    let mut plant = world.plant(symbench::plant::PlantKind::Ode).expect("an ODE plant");
    plant.advance(&[0.0], 1.0, &mut Vec::new()).expect("advance");
    let x = plant.state();
    let exact = (-(1.0f64 - 0.25)).exp();
    assert!((x[0] - exact).abs() < 1e-9 && x[1] == 0.5, "{x:?} against x1 = {exact}");
}

/// `compare` runs worlds that are not all the arm on the ODE unless told otherwise (it refused
/// the whole sweep with the Rapier plant's error before); `--plant rapier` still refuses.
#[test]
fn compare_runs_expression_worlds_on_their_ode() {
    let w = expression_paper_world("paper-compare.toml", "");
    let sweep = ["--set", "input.quantizer.eta=0.2,0.25"];
    let out = symbench(&[&["compare", arg(&w), "--json"][..], &sweep].concat());
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let j = json_of(&out);
    assert_eq!(j["plant"], "ode");
    let rows = j["rows"].as_array().expect("rows");
    assert_eq!(rows.len(), 2);
    assert!(rows.iter().all(|r| r["outcome"].is_string()), "{rows:?}");
    let out = symbench(&[&["compare", arg(&w), "--plant", "rapier"][..], &sweep].concat());
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("system.kind"));
}
