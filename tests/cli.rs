//! End-to-end tests of the `symbench` binary: golden counts, the refinement checker on every
//! shipped world, exports, exit codes and error messages.

mod common;

use common::*;

/// Golden figures of the paper's 25-cell world under each radius and overflow variant; they equal
/// the independent prototype's figures in THEORY.md 8.2. Regenerate after an intended change
/// with `cargo run --release -- abstract WORLD --json` on the worlds named here.
#[test]
fn paper_world_golden_counts_for_every_variant() {
    let sound = world("paper-delay-free.toml");
    let literal = world("paper-delay-free-literal.toml");
    let literal_inadmissible = write_world(
        "literal-inadmissible.toml",
        &variant("paper-delay-free-literal.toml", "overflow = \"clip\"", "overflow = \"inadmissible\""),
    );
    let scalar = write_world(
        "scalar.toml",
        &variant(
            "paper-delay-free.toml",
            "growth_bound = \"metzler\"",
            "growth_bound = \"scalar\"\nlipschitz = 3.46",
        ),
    );
    // (world, admissible pairs of 625, transitions, pairs with a self-loop, sound)
    let golden = [
        (&literal_inadmissible, 61, 671, 55, false),
        (&scalar, 117, 1053, 87, true),
        (&sound, 371, 1831, 247, true),
        (&literal, 625, 6727, 575, false),
    ];
    for (path, admissible, transitions, self_loops, is_sound) in golden {
        let out = symbench(&["abstract", arg(path), "--json"]);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let j = json_of(&out);
        assert_eq!(j["cells"], 25, "{path:?}");
        assert_eq!(j["inputs"], 25, "{path:?}");
        assert_eq!(j["admissible_pairs"], admissible, "{path:?}");
        assert_eq!(j["transitions"], transitions, "{path:?}");
        assert_eq!(j["self_loops"], self_loops, "{path:?}");
        assert_eq!(j["sound"], is_sound, "{path:?}");
        for key in ["build_secs", "pre_secs", "threads", "pairs_per_sec"] {
            assert!(j[key].is_number(), "missing {key}");
        }
    }
}

/// Golden sizes of the fine shipped worlds. Regenerate with
/// `cargo run --release -- abstract worlds/arm-log-fine.toml --json` (and the uniform one).
#[test]
fn fine_worlds_golden_counts() {
    for (name, cells, transitions) in [
        ("arm-log-fine.toml", 3721, GOLDEN_LOG_FINE_TRANSITIONS),
        ("arm-uniform-fine.toml", 1681, GOLDEN_UNIFORM_FINE_TRANSITIONS),
        ("arm-log-zoom.toml", 1505, GOLDEN_LOG_ZOOM_TRANSITIONS),
    ] {
        let out = symbench(&["abstract", arg(&world(name)), "--json"]);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let j = json_of(&out);
        assert_eq!(j["cells"], cells, "{name}");
        assert_eq!(j["transitions"], transitions, "{name}");
    }
}

/// The paper's refined model T_{0.2,0.2,0.3} (Section 6, Figure 5; THEORY.md 7.9): state 13 split
/// by the zoom quantizer with Lambda delta = 0.3 into 9 cells, 24 + 9 = 33 states. The paper gives
/// no transition counts for it; these are ours, pinned. Regenerate with
/// `cargo run --release -- abstract worlds/paper-zoom.toml --json`.
#[test]
fn zoom_world_has_the_papers_33_states() {
    let dir = temp_dir("zoom-export");
    let export = dir.join("paper-zoom.json");
    let out = symbench(&["abstract", arg(&world("paper-zoom.toml")), "--json", "--export", arg(&export)]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let j = json_of(&out);
    assert_eq!(j["cells"], 33);
    assert_eq!(j["grid_cells"], 25);
    assert_eq!(
        j["zoom"],
        serde_json::json!([{"grid_cell": 12, "lambda_delta": 0.3, "m_max": 1, "cells": 9}])
    );
    assert_eq!(j["admissible_pairs"], 571);
    assert_eq!(j["transitions"], 3203);
    assert_eq!(j["self_loops"], 379);
    assert_eq!(j["sound"], true);
    // The export marks exactly the nine zoom cells, ids 12..=20, with their parent.
    let e: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&export).expect("export written")).expect("JSON");
    let zoom: Vec<u64> = e["cells"]
        .as_array()
        .expect("cells")
        .iter()
        .filter(|c| c["zoom_parent"] == 12)
        .map(|c| c["id"].as_u64().unwrap_or(u64::MAX))
        .collect();
    assert_eq!(zoom, (12..=20).collect::<Vec<u64>>());
    assert_eq!(e["cells"][16]["q"], serde_json::json!([0.0, 0.0]));
    assert_eq!(e["cells"][12]["lo"], serde_json::json!([-0.4, -0.4]));
    assert_eq!(e["cells"][12]["hi"], serde_json::json!([-0.15, -0.15]));
    let human =
        String::from_utf8_lossy(&symbench(&["abstract", arg(&world("paper-zoom.toml"))]).stdout).to_string();
    assert!(human.contains("33 (24 grid cells + 9 zoom cells in 1 refined grid cell)"), "{human}");
}

/// On the refined model the sound games still have no controller from (-0.3, 0); the paper's way,
/// an existential plan, completes the alternation S1, S2 in closed loop, and says it is a plan.
#[test]
fn zoom_world_sound_and_plan() {
    let out = symbench(&["synth", arg(&world("paper-zoom.toml")), "--json"]);
    assert_eq!(out.status.code(), Some(1));
    assert_eq!(json_of(&out)["initial_winning"], false);
    let out = symbench(&["run", arg(&world("paper-zoom-plan.toml")), "--plant", "ode", "--json"]);
    let j = json_of(&out);
    assert_eq!(j["synthesis"]["kind"], "plan");
    assert_eq!(j["synthesis"]["guaranteed"], false);
    assert_eq!(j["simulation"]["spec_met"], true, "{j}");
    assert_eq!(j["simulation"]["steps"], 36, "{j}");
    assert_eq!(out.status.code(), Some(0));
}

/// Zoom refinements with bad values name `state.refine[i].<key>` and what is allowed.
#[test]
fn bad_refinements_get_clear_errors() {
    let base = "paper-zoom.toml";
    let refine = "cell_at = [0.0, 0.0]\nlambda_delta = 0.3\nm_max = 1\n";
    let cases: Vec<(&str, String, &str)> = vec![
        (
            "M saturates inside the parent",
            variant(base, refine, "cell_at = [0.0, 0.0]\nlambda_delta = 0.1\nm_max = 1\n"),
            "state.refine[0].m_max",
        ),
        (
            "cell outside",
            variant(base, "cell_at = [0.0, 0.0]", "cell_at = [0.95, 0.0]"),
            "state.refine[0].cell_at",
        ),
        (
            "wrong dimension",
            variant(base, "cell_at = [0.0, 0.0]", "cell_at = [0.0]"),
            "state.refine[0].cell_at",
        ),
        (
            "zero step",
            variant(base, "lambda_delta = 0.3\nm_max", "lambda_delta = 0.0\nm_max"),
            "state.refine[0].lambda_delta",
        ),
        (
            "misspelled key",
            variant(base, "lambda_delta = 0.3\nm_max", "lambda_delt = 0.3\nm_max"),
            "lambda_delt",
        ),
        (
            "refined twice",
            variant(
                base,
                refine,
                &format!("{refine}\n[[state.refine]]\ncell_at = [0.1, 0.1]\nlambda_delta = 0.1\n"),
            ),
            "state.refine[1]",
        ),
        (
            "paper radius on zoom cells",
            variant(base, "growth_bound = \"metzler\"", "growth_bound = \"paper\"\nlipschitz = 6.0"),
            "abstraction.growth_bound",
        ),
        (
            "input refined",
            variant(
                base,
                "quantizer = { kind = \"uniform\", eta = 0.2 }",
                "quantizer = { kind = \"uniform\", eta = 0.2 }\n[[input.refine]]\ncell_at = [0.0]\nlambda_delta = 0.1",
            ),
            "input.refine",
        ),
        (
            "both cell_at and region",
            variant(
                base,
                "cell_at = [0.0, 0.0]",
                "cell_at = [0.0, 0.0]\nregion = { lo = [-1.0, -1.0], hi = [1.0, 1.0] }",
            ),
            "exactly one of `cell_at`",
        ),
        (
            "min_width without region",
            variant(base, "cell_at = [0.0, 0.0]", "cell_at = [0.0, 0.0]\nmin_width = 0.1"),
            "state.refine[0].min_width",
        ),
        (
            "region selecting nothing",
            variant(
                base,
                "cell_at = [0.0, 0.0]",
                "region = { lo = [-1.0, -1.0], hi = [1.0, 1.0] }\nmin_width = 5.0",
            ),
            "selects no grid cell",
        ),
        (
            "region of the wrong dimension",
            variant(base, "cell_at = [0.0, 0.0]", "region = { lo = [-1.0], hi = [1.0] }"),
            "state.refine[0].region",
        ),
        (
            "region overlapping an earlier refinement",
            variant(
                base,
                refine,
                &format!(
                    "{refine}\n[[state.refine]]\nregion = {{ lo = [-0.5, -0.5], hi = [0.5, 0.5] }}\nlambda_delta = 0.1\n"
                ),
            ),
            "already refined by state.refine[0]",
        ),
        (
            "too many zoom cells in all, named by table",
            variant(
                base,
                refine,
                &format!(
                    "{refine}\n[[state.refine]]\nregion = {{ lo = [-0.9, -0.9], hi = [-0.6, 0.9] }}\nlambda_delta = 1e-5\n"
                ),
            ),
            "state.refine[1].lambda_delta",
        ),
        (
            "too many zoom cells",
            variant(base, "lambda_delta = 0.3\nm_max = 1", "lambda_delta = 1e-7"),
            "state.refine[0].lambda_delta",
        ),
    ];
    assert_world_errors(&cases);
}

/// The SCOTS v0.2 benchmarks with SCOTS's conventions (BENCHMARKS.md): cells, inputs,
/// transitions and winning domains equal SCOTS's on both. The vehicle's 48,158 winning cells are
/// SCOTS's 48,018 plus the 140 target cells, which SCOTS's `get_size()` leaves out. Integrating
/// once per class of the invariant coordinates gives the same counts. About a minute in the test
/// profile.
#[test]
fn scots_benchmarks_reproduce_scots_counts() {
    let out = symbench(&["--threads", "1", "bench", "--json"]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let j = json_of(&out);
    let row = |name: &str, variant: &str| {
        j["benchmarks"]
            .as_array()
            .expect("rows")
            .iter()
            .find(|r| r["benchmark"] == name && r["variant"] == variant)
            .cloned()
            .unwrap_or_else(|| panic!("no row {name}/{variant}: {j}"))
    };
    let dcdc = row("scots-dcdc", "scots");
    assert_eq!((dcdc["cells"].as_u64(), dcdc["inputs"].as_u64()), (Some(639_200), Some(2)));
    assert_eq!(dcdc["transitions"], 3_782_927);
    assert_eq!(dcdc["winning_cells"], 593_089);
    assert!(dcdc["equal_to_scots"].as_object().expect("flags").values().all(|v| v == true), "{dcdc}");
    let vehicle = row("scots-vehicle", "scots");
    assert_eq!((vehicle["cells"].as_u64(), vehicle["inputs"].as_u64()), (Some(91_035), Some(49)));
    assert_eq!(vehicle["transitions"], 35_772_302);
    assert_eq!(vehicle["winning_cells"], 48_158);
    assert_eq!(vehicle["winning_cells_outside_target"], 48_018);
    assert!(vehicle["equal_to_scots"].as_object().expect("flags").values().all(|v| v == true), "{vehicle}");
    // On one thread there is no second run to compare with.
    assert!(vehicle["one_thread"].is_null() && vehicle["speedup"].is_null(), "{vehicle}");
    // Without `--repeat`, one run behind each time.
    assert_eq!((dcdc["repeat"].as_u64(), vehicle["repeat"].as_u64()), (Some(1), Some(1)));
    // Encoding the pre lists is a part of the build, timed inside it.
    for r in [&dcdc, &vehicle] {
        let (pre, build) = (r["pre_secs"].as_f64().expect("pre"), r["build_secs"].as_f64().expect("build"));
        assert!(pre > 0.0 && pre < build, "{r}");
    }
    let invariant = row("scots-vehicle", "scots-invariant");
    for key in ["transitions", "winning_cells", "winning_cells_outside_target"] {
        assert_eq!(invariant[key], vehicle[key], "{key}");
    }
    assert!(dcdc["store_bytes_per_transition"].as_f64().expect("bytes") < 7.0, "{dcdc}");
    assert!(vehicle["store_bytes_per_transition"].as_f64().expect("bytes") < 3.55, "{vehicle}");
    // RK4 with the sound default margin (1e-6) adds transitions on the DC-DC grid (eta = 5e-4),
    // and loses one winning cell; on the vehicle (eta = 0.2) it changes nothing.
    let rk4 = row("scots-dcdc", "rk4");
    assert_eq!(
        (&rk4["integration"], &rk4["integration_margin"]),
        (&serde_json::json!("rk4"), &serde_json::json!(1e-6))
    );
    assert_eq!(rk4["transitions"], 3_798_086);
    assert_eq!(rk4["winning_cells"], 593_088);
    assert_eq!(row("scots-vehicle", "rk4")["transitions"], 35_772_302);
    // Validated integration with no margin: its proven bound is below what moves a box across a
    // grid line, so both benchmarks have SCOTS's counts exactly, as proofs.
    for (benchmark, variant) in [
        ("scots-dcdc", "validated"),
        ("scots-vehicle", "validated"),
        ("scots-vehicle", "validated-invariant"),
    ] {
        let validated = row(benchmark, variant);
        assert_eq!(validated["integration"], "validated", "{validated}");
        assert_eq!(validated["integration_margin"], 0.0, "{validated}");
        let scots = row(benchmark, "scots");
        for key in ["transitions", "winning_cells", "winning_cells_outside_target"] {
            assert_eq!(validated[key], scots[key], "{benchmark} {variant}: {key}");
        }
    }
}

/// `bench --repeat` takes 1 to 100 runs and names the option and the range otherwise.
#[test]
fn bench_repeat_out_of_range_is_refused() {
    for bad in ["0", "101", "two"] {
        let out = symbench(&["bench", "--repeat", bad]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{bad}: {stderr}");
        assert!(stderr.contains("--repeat"), "{bad}: {stderr}");
    }
    let stderr = String::from_utf8_lossy(&symbench(&["bench", "--repeat", "0"]).stderr).to_string();
    assert!(stderr.contains("1..=100"), "{stderr}");
}

/// Systems other than the arm have no Rapier plant (they run on their ODE); their parameters and
/// grids are checked like the arm's.
#[test]
fn benchmark_systems_get_clear_errors() {
    let cases: Vec<(&str, String, &str)> = vec![
        (
            "arm key on the vehicle",
            variant("scots-vehicle.toml", "kind = \"vehicle\"", "kind = \"vehicle\"\nm = 1.0"),
            "system.m",
        ),
        (
            "dcdc key on the arm",
            variant("paper-delay-free.toml", "l = 1.5", "l = 1.5\nxc = 70.0"),
            "system.xc",
        ),
        (
            "non-positive dcdc parameter",
            variant("scots-dcdc.toml", "kind = \"dcdc\"", "kind = \"dcdc\"\nxc = 0.0"),
            "system.xc",
        ),
        (
            "scots grid with a log quantizer",
            variant("paper-delay-free.toml", "cell_set = \"levels-in-x\"", "cell_set = \"scots\""),
            "state.cell_set",
        ),
        (
            "paper spec on the converter",
            variant("scots-dcdc.toml", "kind = \"safety\"", "kind = \"paper\""),
            "spec.kind",
        ),
    ];
    assert_world_errors(&cases);
    let dcdc = world("scots-dcdc.toml");
    for args in [vec!["run", arg(&dcdc), "--plant", "rapier", "--no-record"], vec!["plant-check", arg(&dcdc)]]
    {
        let out = symbench(&args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        assert!(String::from_utf8_lossy(&out.stderr).contains("system.kind"), "{args:?}");
    }
    // Without --plant a system other than the arm runs on its ODE.
    let out = symbench(&["run", arg(&dcdc), "--no-record", "--json"]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(json_of(&out)["simulation"]["plant"], "ode");
}

const GOLDEN_LOG_FINE_TRANSITIONS: u64 = 511_685;
const GOLDEN_UNIFORM_FINE_TRANSITIONS: u64 = 172_887;
/// 625 logarithmic grid cells, of which the 225 with a side longer than 0.12 are refined into
/// 1105 zoom cells: 400 + 1105 = 1505 cells.
const GOLDEN_LOG_ZOOM_TRANSITIONS: u64 = 175_683;

#[test]
fn checker_finds_no_violation_on_sound_worlds() {
    for (name, samples) in [
        ("paper-delay-free.toml", "16"),
        ("paper-zoom.toml", "16"),
        ("arm-log-fine.toml", "1"),
        ("arm-uniform-fine.toml", "1"),
        ("arm-log-zoom.toml", "1"),
    ] {
        let out = symbench(&["check", arg(&world(name)), "--samples", samples, "--json"]);
        let j = json_of(&out);
        assert_eq!(j["violations"], 0, "{name}: {j}");
        assert_eq!(j["margin_covers_integration"], true, "{name}: {j}");
        assert!(j["pairs_checked"].as_u64().unwrap_or(0) > 0);
        assert!(j["points_checked"].as_u64().unwrap_or(0) >= j["pairs_checked"].as_u64().unwrap_or(0) * 10);
        assert_eq!(out.status.code(), Some(0), "{name}");
    }
}

/// The checker estimates the nominal RK4's error and says when the margin does not cover it.
#[test]
fn checker_reports_an_integration_margin_that_is_too_small() {
    let text = variant(
        "paper-delay-free.toml",
        "tau_secs = 0.2",
        "tau_secs = 0.2\nnominal_substeps = 1\nintegration = \"rk4\"\nintegration_margin = 0.0",
    );
    let path = write_world("coarse-rk4.toml", &text);
    let j = json_of(&symbench(&["check", arg(&path), "--json"]));
    assert_eq!(j["margin_covers_integration"], false, "{j}");
    assert!(j["max_nominal_error"].as_f64().unwrap_or(0.0) > 1e-6, "{j}");
    assert!(j["validated_error"].is_null(), "{j}");
}

/// The same coarse RK4 (one step per period) with the default, validated integration: the
/// proven bound is above the error the checker measures, no margin is needed, and the checker
/// finds nothing. A world that does not say gets `"validated"` and margin 0; one with the paper's
/// growth bound gets `"rk4"` and the default margin.
#[test]
fn validated_integration_is_the_default_and_covers_a_coarse_rk4() {
    let text = variant("paper-delay-free.toml", "tau_secs = 0.2", "tau_secs = 0.2\nnominal_substeps = 1");
    let path = write_world("coarse-validated.toml", &text);
    let out = symbench(&["check", arg(&path), "--json"]);
    let j = json_of(&out);
    assert_eq!((out.status.code(), &j["violations"]), (Some(0), &serde_json::json!(0)), "{j}");
    assert_eq!(j["abstraction"]["integration"], "validated", "{j}");
    assert_eq!(j["integration_margin"], 0.0, "{j}");
    let (measured, proven) =
        (j["max_nominal_error"].as_f64().expect("f"), j["validated_error"].as_f64().expect("f"));
    assert!(
        measured > 1e-6 && measured <= proven && proven < 1e-2,
        "measured {measured:e}, proven {proven:e}"
    );
    let literal = json_of(&symbench(&["check", arg(&world("paper-delay-free-literal.toml")), "--json"]));
    let rk4 = (&literal["abstraction"]["integration"], &literal["integration_margin"]);
    assert_eq!(rk4, (&serde_json::json!("rk4"), &serde_json::json!(1e-6)), "{literal}");
}

#[test]
fn checker_refutes_the_literal_world() {
    let out = symbench(&["check", arg(&world("paper-delay-free-literal.toml")), "--json"]);
    assert_eq!(out.status.code(), Some(1));
    let j = json_of(&out);
    assert!(j["violations"].as_u64().unwrap_or(0) > 0, "{j}");
    assert_eq!(j["sound"], false);
    let first = &j["counterexamples"][0];
    for key in ["cell", "input", "u", "x", "successor", "listed"] {
        assert!(!first[key].is_null(), "counterexample lacks {key}: {first}");
    }
}

/// THEORY.md 7.5: eq. (10)'s dead-zone radius `theta1 · 1` is too small once the growth factor is
/// tight (`e^{mu tau}` with the log-norm bound mu = 1), even with SCOTS overflow semantics.
#[test]
fn checker_refutes_the_paper_radius_with_a_tight_factor() {
    let text = variant("paper-delay-free-literal.toml", "lipschitz = 6.0", "lipschitz = 1.0")
        .replace("overflow = \"clip\"", "overflow = \"inadmissible\"");
    let path = write_world("tight.toml", &text);
    let out = symbench(&["check", arg(&path), "--json"]);
    assert_eq!(out.status.code(), Some(1));
    let j = json_of(&out);
    assert!(j["violations"].as_u64().unwrap_or(0) > 0, "{j}");
    // Some counterexample starts in the dead-zone row or column (a component of q is 0).
    let text_out = symbench(&["check", arg(&path)]);
    assert!(String::from_utf8_lossy(&text_out.stdout).contains("violations"));
}

#[test]
fn human_check_output_prints_counterexamples() {
    let out = symbench(&["check", arg(&world("paper-delay-free-literal.toml"))]);
    assert_eq!(out.status.code(), Some(1));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("UNSOUND"), "{text}");
    assert!(text.contains("left the domain") || text.contains("unlisted"), "{text}");
}

#[test]
fn export_is_complete_and_consistent() {
    let dir = temp_dir("export");
    let file = dir.join("paper.json");
    let out = symbench(&["abstract", arg(&world("paper-delay-free.toml")), "--json", "--export", arg(&file)]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let summary = json_of(&out);
    let text = std::fs::read_to_string(&file).expect("export written");
    let e: serde_json::Value = serde_json::from_str(&text).expect("export is JSON");
    assert_eq!(e["format"], "symbench-abstraction");
    assert_eq!(e["version"], 2);
    assert!(e["checksum"].as_str().is_some_and(|c| c.starts_with("fnv1a64:")));
    assert_eq!(e["tau_secs"], 0.2);
    assert_eq!(e["system"]["name"], "arm");
    assert_eq!(e["system"]["parameters"]["m"], 1.96);
    let cells = e["cells"].as_array().expect("cells");
    assert_eq!(cells.len(), 25);
    assert_eq!(cells[12]["q"], serde_json::json!([0.0, 0.0]));
    assert_eq!(e["inputs"].as_array().expect("inputs").len(), 25);
    assert_eq!(e["inputs"][0], serde_json::json!([-2.4]));
    let rows = e["transitions"].as_array().expect("transitions");
    assert_eq!(rows.len() as u64, summary["admissible_pairs"].as_u64().expect("count"));
    let total: usize = rows.iter().map(|r| r[2].as_array().expect("succ").len()).sum();
    assert_eq!(total as u64, summary["transitions"].as_u64().expect("count"));
    // No temporary file is left beside the export.
    let leftovers: Vec<_> = std::fs::read_dir(&dir)
        .expect("dir")
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name() != "paper.json")
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}

#[test]
fn unwritable_export_is_an_error_before_work() {
    let out =
        symbench(&["abstract", arg(&world("paper-delay-free.toml")), "--export", "/nonexistent-dir/x.json"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("/nonexistent-dir/x.json"), "{err}");
}

/// Bad world files: each must fail with exit 2 and a message naming the file and the key.
#[test]
fn bad_worlds_get_clear_errors() {
    let base = "paper-delay-free.toml";
    let cases: Vec<(&str, String, &str)> = vec![
        ("misspelled key", variant(base, "eta = 0.2, a = 0.4", "etaa = 0.2, a = 0.4"), "etaa"),
        ("missing key", variant(base, "tau_secs = 0.2\n", ""), "tau_secs"),
        ("eta above 1", variant(base, "eta = 0.2, a = 0.4", "eta = 1.5, a = 0.4"), "state.quantizer.eta"),
        ("eta zero", variant(base, "eta = 0.2, a = 0.4", "eta = 0.0, a = 0.4"), "state.quantizer.eta"),
        ("inverted interval", variant(base, "lo = [-1.0, -1.0]", "lo = [1.0, -1.0]"), "state.hi"),
        ("empty interval", variant(base, "lo = [-2.5]", "lo = [2.5]"), "input.hi"),
        ("negative tau", variant(base, "tau_secs = 0.2", "tau_secs = -0.2"), "abstraction.tau_secs"),
        (
            "unknown quantizer",
            variant(base, "kind = \"logarithmic\"", "kind = \"logarithmc\""),
            "logarithmic",
        ),
        (
            "unknown growth bound",
            variant(base, "growth_bound = \"metzler\"", "growth_bound = \"metzlr\""),
            "metzler",
        ),
        ("unknown overflow", variant(base, "overflow = \"inadmissible\"", "overflow = \"drop\""), "clip"),
        (
            "too large for ids",
            variant(
                base,
                "quantizer = { kind = \"logarithmic\", eta = 0.2, a = 0.4 }",
                "quantizer = { kind = \"uniform\", eta = 1e-5 }",
            ),
            "u32",
        ),
        (
            "scalar without lipschitz",
            variant(base, "growth_bound = \"metzler\"", "growth_bound = \"scalar\""),
            "abstraction.lipschitz",
        ),
        (
            "paper radius from the centre",
            variant(base, "growth_bound = \"metzler\"", "growth_bound = \"paper\"\nlipschitz = 6.0")
                .replace("nominal_start = \"q\"", "nominal_start = \"centre\""),
            "abstraction.nominal_start",
        ),
        (
            "both a and d",
            variant(base, "eta = 0.2, a = 0.4", "eta = 0.2, a = 0.4, d = 0.48"),
            "state.quantizer.a",
        ),
        ("wrong dimension", variant(base, "lo = [-1.0, -1.0]", "lo = [-1.0]"), "state.lo"),
        ("not toml", "this is [not toml".to_string(), "TOML"),
        (
            "log axis too large",
            variant(base, "eta = 0.2, a = 0.4", "eta = 1e-9, a = 1e-6"),
            "cells on one axis",
        ),
        (
            "zoom axis too large",
            variant(
                base,
                "quantizer = { kind = \"logarithmic\", eta = 0.2, a = 0.4 }",
                "quantizer = { kind = \"zoom\", lambda_delta = 1e-9, m_max = 4000000000 }",
            ),
            "cells on one axis",
        ),
        (
            "too many pairs",
            variant(
                base,
                "quantizer = { kind = \"logarithmic\", eta = 0.2, a = 0.4 }",
                "quantizer = { kind = \"uniform\", eta = 0.0006 }",
            ),
            "pairs",
        ),
        ("tau too large", variant(base, "tau_secs = 0.2", "tau_secs = 1e300"), "abstraction.tau_secs"),
        (
            "too many substeps",
            variant(base, "tau_secs = 0.2", "tau_secs = 0.2\nnominal_substeps = 100000000000"),
            "abstraction.nominal_substeps",
        ),
        (
            "quantizer not a table",
            variant(
                base,
                "quantizer = { kind = \"logarithmic\", eta = 0.2, a = 0.4 }",
                "quantizer = \"log\"",
            ),
            "kind = \"logarithmic\"",
        ),
    ];
    assert_world_errors(&cases);
    let out = symbench(&["check", "/nonexistent/world.toml"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent/world.toml"));
}

/// The main job: the delayed arm (r = Theta = tau, alpha = 0.2) driven by a delay-aware sound
/// controller. Golden counts; regenerate with `cargo run --release -- run --plant ode --json`.
#[test]
fn run_without_a_world_meets_the_paper_specification() {
    let out = symbench(&["run", "--plant", "ode", "--json"]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let j = json_of(&out);
    assert_eq!(j["world"], "arm-log-fine-time-delay");
    assert_eq!(j["abstraction"]["model"], "time-delay");
    assert_eq!(j["abstraction"]["cells"], GOLDEN_TIME_DELAY_STATES, "the store's nodes are states");
    assert_eq!(j["abstraction"]["time_delay"]["states"], GOLDEN_TIME_DELAY_STATES);
    assert_eq!(j["abstraction"]["transitions"], GOLDEN_TIME_DELAY_TRANSITIONS);
    assert_eq!(j["abstraction"]["time_delay"]["pending_inputs"], 1);
    assert_eq!(j["abstraction"]["time_delay"]["history_segments"], 1);
    assert_eq!(j["simulation"]["guarantee_on_plant"], "holds");
    for key in ["cells", "inputs", "transitions", "build_secs"] {
        assert!(j["abstraction"][key].is_number(), "abstraction.{key}");
    }
    for key in ["winning_cells", "synth_secs"] {
        assert!(j["synthesis"][key].is_number(), "synthesis.{key}");
    }
    assert_eq!(j["synthesis"]["kind"], "sound");
    assert_eq!(j["synthesis"]["initial_winning"], true);
    assert_eq!(j["synthesis"]["guaranteed"], true);
    let sim = &j["simulation"];
    assert_eq!(sim["plant"], "ode");
    assert_eq!(sim["spec_met"], true);
    assert_eq!(sim["outcome"], "met");
    assert_eq!(sim["waypoints_reached"], 12);
    assert!(sim["completion_secs"].as_f64().unwrap_or(0.0) > 0.0);
    assert!(sim["steps"].as_u64().unwrap_or(0) > 0);
    assert!(sim["cells_visited"].as_u64().unwrap_or(0) > 1);
}

#[test]
fn built_in_world_equals_the_shipped_file() {
    let a = json_of(&symbench(&["run", "--json"]));
    let b = json_of(&symbench(&["run", arg(&world("arm-log-fine-time-delay.toml")), "--json"]));
    assert_eq!(a["simulation"]["plant"], "rapier");
    assert_eq!(a["simulation"]["guarantee_on_plant"], "conditional");
    assert_eq!(a["simulation"]["spec_met"], true);
    assert_eq!(a["abstraction"]["transitions"], b["abstraction"]["transitions"]);
    assert_eq!(a["simulation"]["completion_secs"], b["simulation"]["completion_secs"]);
    assert_eq!(a["simulation"]["cells_visited"], b["simulation"]["cells_visited"]);
}

/// Golden closed-loop results of the shipped sound worlds on the ODE plant. Regenerate with
/// `cargo run --release -- run WORLD --plant ode --json`.
#[test]
fn shipped_sound_worlds_meet_the_specification() {
    for (name, steps, cells_visited) in
        [("arm-log-fine.toml", 49, 42), ("arm-uniform-fine.toml", 50, 40), ("arm-log-zoom.toml", 58, 32)]
    {
        let out = symbench(&["run", arg(&world(name)), "--plant", "ode", "--json"]);
        assert_eq!(out.status.code(), Some(0), "{name}");
        let j = json_of(&out);
        assert_eq!(j["simulation"]["steps"], steps, "{name}");
        assert_eq!(j["simulation"]["cells_visited"], cells_visited, "{name}");
    }
}

#[test]
fn paper_world_has_no_sound_controller_and_says_so() {
    let out = symbench(&["synth", arg(&world("paper-delay-free.toml")), "--json"]);
    assert_eq!(out.status.code(), Some(1));
    let j = json_of(&out);
    assert_eq!(j["initial_winning"], false);
    assert_eq!(j["modes"], 12);
    assert!(j["winning_cells"].is_number() && j["synth_secs"].is_number());
    let out = symbench(&["run", arg(&world("paper-delay-free.toml"))]);
    assert_eq!(out.status.code(), Some(1));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("no controller exists from the initial state"), "{text}");
}

#[test]
fn paper_plan_is_reported_as_a_plan() {
    let out = symbench(&["run", arg(&world("paper-delay-free-plan.toml")), "--json"]);
    let j = json_of(&out);
    assert_eq!(j["synthesis"]["kind"], "plan");
    assert_eq!(j["synthesis"]["guaranteed"], false);
    assert_eq!(j["synthesis"]["initial_winning"], true);
    // Whatever the plan does in closed loop, the exit code follows the outcome.
    let met = j["simulation"]["spec_met"] == true;
    assert_eq!(out.status.code(), Some(if met { 0 } else { 1 }));
    let text = String::from_utf8_lossy(&symbench(&["run", arg(&world("paper-delay-free-plan.toml"))]).stdout)
        .to_string();
    assert!(text.contains("PLAN (not a guarantee"), "{text}");
}

#[test]
fn controller_export_lists_inputs_per_mode() {
    let dir = temp_dir("controller");
    let file = dir.join("controller.json");
    let out = symbench(&["synth", arg(&world("arm-uniform-fine.toml")), "--export", arg(&file)]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let c: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&file).expect("written")).expect("json");
    assert_eq!(c["format"], "symbench-controller");
    assert_eq!(c["guaranteed"], true);
    let modes = c["modes"].as_array().expect("modes");
    assert_eq!(modes.len(), 12);
    for mode in modes {
        for cell in mode["cells"].as_array().expect("cells") {
            let v = cell["steps_to_go"].as_u64().expect("value");
            if v > 0 {
                let inputs = cell["inputs"].as_array().expect("inputs");
                assert!(!inputs.is_empty(), "winning cell without inputs: {cell}");
                assert!(inputs.iter().all(|i| i["steps_to_go"].as_u64().unwrap_or(u64::MAX) <= v));
            }
        }
    }
}

#[test]
fn bad_specifications_get_clear_errors() {
    let base = "arm-uniform-fine.toml";
    let sequence = |targets: &str| {
        variant(
            base,
            "kind = \"paper\"\ninitial_state = [-0.48, 0.0]\nphi = 0.48",
            &format!("kind = \"sequence\"\ninitial_state = [-0.48, 0.0]\ntargets = {targets}"),
        )
    };
    let cases: Vec<(&str, String, &str)> = vec![
        ("waypoint outside X", sequence("[{ lo = [2.0, 2.0], hi = [3.0, 3.0] }]"), "spec.targets[0]"),
        (
            "empty target after rounding",
            sequence("[{ lo = [0.0, 0.0], hi = [0.01, 0.5], label = \"thin\" }]"),
            "thin",
        ),
        (
            "initial state outside X",
            variant(base, "initial_state = [-0.48, 0.0]", "initial_state = [-1.5, 0.0]"),
            "spec.initial_state",
        ),
        ("paper waypoint outside X", variant(base, "phi = 0.48", "phi = 1.5"), "spec.phi"),
        ("unknown spec kind", variant(base, "kind = \"paper\"", "kind = \"reachh\""), "sequence"),
        ("unknown synthesis", variant(base, "synthesis = \"sound\"", "synthesis = \"greedy\""), "plan"),
        ("unknown motion", variant(base, "phi = 0.48", "phi = 0.48\npattern = [\"S3\"]"), "spec.pattern"),
        (
            "safe set outside X",
            variant(base, "phi = 0.48", "phi = 0.48\nsafe = { lo = [5.0, 5.0], hi = [6.0, 6.0] }"),
            "spec.safe",
        ),
        ("a rod Rapier cannot represent", variant(base, "m = 1.96", "m = 1e-200"), "system.m"),
    ];
    for (what, text, key) in cases {
        let path = write_world("badspec.toml", &text);
        let out = symbench(&["run", arg(&path), "--plant", "rapier"]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{what}: {err}");
        assert!(err.contains("badspec.toml") && err.contains(key), "{what}: {err}");
    }
}

/// A repeating sequence is a game that must be won again and again: each new visit takes at least
/// one step (THEORY.md 2.4), and the closed loop keeps cycling until the horizon.
#[test]
fn repeating_sequence_cycles_in_closed_loop() {
    let text = variant(
        "arm-uniform-fine.toml",
        "kind = \"paper\"\ninitial_state = [-0.48, 0.0]\nphi = 0.48",
        "kind = \"sequence\"\ninitial_state = [-0.48, 0.0]\nrepeat = true\ntargets = [{ lo = [-0.1, -0.1], hi = [0.1, 0.1] }]",
    );
    let path = write_world("repeat.toml", &text);
    let out = symbench(&["run", arg(&path), "--plant", "ode", "--json"]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let j = json_of(&out);
    assert_eq!(j["simulation"]["outcome"], "met");
    assert!(j["simulation"]["cycles"].as_u64().unwrap_or(0) > 10, "{j}");
    assert_eq!(j["simulation"]["steps"], 300);
}

/// Nothing calls a controller a guarantee where it is not one.
#[test]
fn guarantees_are_never_overstated() {
    let expectations = [
        ("arm-log-fine.toml", "ode", "holds"),
        ("arm-log-fine.toml", "rapier", "none"),
        ("arm-log-fine-rapier.toml", "rapier", "conditional"),
        ("arm-log-fine-delayed.toml", "ode", "none"),
        ("paper-delay-free-plan.toml", "ode", "none"),
        // No controller from the initial state: nothing to guarantee, even on the model.
        ("paper-delay-free.toml", "ode", "none"),
    ];
    for (name, plant, expected) in expectations {
        let j = json_of(&symbench(&["run", arg(&world(name)), "--plant", plant, "--json"]));
        assert_eq!(j["simulation"]["guarantee_on_plant"], expected, "{name} on {plant}");
    }
    // A sound game on the UNSOUND literal abstraction is not exported as guaranteed.
    let text = std::fs::read_to_string(world("paper-delay-free-literal.toml")).expect("world")
        + "\n[spec]\nkind = \"reach\"\ninitial_state = [-0.48, 0.0]\ntarget = { lo = [-0.4, -0.4], hi = [0.4, 0.4] }\n";
    let path = write_world("literal-spec.toml", &text);
    let file = temp_dir("literal-export").join("c.json");
    let out = symbench(&["synth", arg(&path), "--json", "--export", arg(&file)]);
    assert_eq!(json_of(&out)["synthesis"]["guaranteed"], false);
    let c: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&file).expect("export")).expect("json");
    assert_eq!(c["guaranteed"], false);
}

#[test]
fn a_folder_is_not_an_output_file() {
    let dir = temp_dir("folder");
    let out = symbench(&["run", "--plant", "ode", "--record", arg(&dir)]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("is a folder"));
    let out = symbench(&["abstract", arg(&world("paper-delay-free.toml")), "--export", arg(&dir)]);
    assert_eq!(out.status.code(), Some(2));
    assert_eq!(std::fs::read_dir(&dir).expect("dir").count(), 0, "nothing left in the folder");
}

/// Each `(what, world text, key)` case makes `abstract` exit 2 with a message that names the file
/// and the key, without a panic.
fn assert_world_errors(cases: &[(&str, String, &str)]) {
    for (what, text, key) in cases {
        let path = write_world("bad.toml", text);
        let out = symbench(&["abstract", arg(&path)]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{what}: {err}");
        assert!(err.contains("bad.toml"), "{what}: message does not name the file: {err}");
        assert!(err.contains(key), "{what}: message does not name {key}: {err}");
        assert!(!err.contains("panicked"), "{what}: {err}");
    }
}

/// Golden size of the main job's time-delay model (3721 cells x 25 pending inputs). Regenerate
/// with `cargo run --release -- abstract worlds/arm-log-fine-time-delay.toml --json`.
const GOLDEN_TIME_DELAY_STATES: u64 = 93_025;
const GOLDEN_TIME_DELAY_TRANSITIONS: u64 = 25_036_425;

/// The paper's grid with THEORY.md 9's delays (Theta = 2 tau, r = tau): golden counts of the
/// sound per-state model, no violation in `check`, no controller for S, and the export is the
/// documented format. Regenerate with `cargo run --release -- abstract
/// worlds/paper-time-delay.toml --json`.
#[test]
fn paper_time_delay_world_is_sound_and_exported() {
    let dir = temp_dir("delay-export");
    let export = dir.join("model.json");
    let out =
        symbench(&["abstract", arg(&world("paper-time-delay.toml")), "--json", "--export", arg(&export)]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let j = json_of(&out);
    assert_eq!(j["model"], "time-delay");
    assert_eq!(j["sound"], true);
    assert_eq!(j["time_delay"]["states"], 9376);
    assert_eq!(j["transitions"], 768_150);
    assert_eq!(j["time_delay"]["history_segments"], 2);
    assert_eq!(j["time_delay"]["pending_inputs"], 1);
    let e: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&export).expect("export")).expect("json");
    assert_eq!(e["format"], "symbench-delay-abstraction");
    assert_eq!(e["version"], 2);
    assert!(e["checksum"].as_str().is_some_and(|c| c.starts_with("fnv1a64:")));
    assert_eq!(e["states"].as_array().map(Vec::len), Some(9376));
    let first = &e["states"][e["initial_state"].as_u64().unwrap_or(0) as usize];
    assert_eq!(first["knots"].as_array().map(Vec::len), Some(3), "K = Theta/tau + 1 knots");
    assert_eq!(first["pending"].as_array().map(Vec::len), Some(1));
    let rows = e["transitions"].as_array().expect("rows");
    assert_eq!(rows.iter().map(|r| r[2].as_array().map_or(0, Vec::len)).sum::<usize>(), 768_150);

    let out = symbench(&["check", arg(&world("paper-time-delay.toml")), "--samples", "2", "--json"]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stdout));
    let c = json_of(&out);
    assert_eq!(c["violations"], 0);
    assert!(c["simulations"].as_u64().unwrap_or(0) > 10_000);

    let out = symbench(&["synth", arg(&world("paper-time-delay.toml")), "--json"]);
    assert_eq!(out.status.code(), Some(1));
    assert_eq!(json_of(&out)["initial_winning"], false);
}

/// Eq. (17) as printed is refuted by the checker and never called a guarantee.
#[test]
fn paper_eq_17_is_refuted_and_labelled_unsound() {
    let out = symbench(&["check", arg(&world("paper-time-delay-literal.toml")), "--json"]);
    assert_eq!(out.status.code(), Some(1));
    let j = json_of(&out);
    assert_eq!(j["sound"], false);
    assert!(j["violations"].as_u64().unwrap_or(0) > 0, "{j}");
    let text =
        String::from_utf8_lossy(&symbench(&["check", arg(&world("paper-time-delay-literal.toml"))]).stdout)
            .into_owned();
    assert!(text.contains("UNSOUND"), "{text}");
}

/// Delays that are not whole periods, exported for an independent checker (the paper's 25
/// cells, 5 inputs, r = Theta = 1.5 tau, per cell by default): 25 x 5^2 states, each with two
/// pending inputs and the two lags its period reads; the pieces of a period say where the
/// input switches; every row shifts the pending inputs (the oldest leaves, the chosen one joins);
/// the file verifies and `check` finds nothing.
#[test]
fn fractional_delays_are_exported_for_an_independent_checker() {
    let text = std::fs::read_to_string(world("paper-delay-free.toml")).expect("world").replace(
        "quantizer = { kind = \"uniform\", eta = 0.2 }",
        "quantizer = { kind = \"uniform\", eta = 1.0 }",
    ) + "\n[delays]\ninput_delay_secs = 0.3\ndelayed_gain = 0.2\nstate_delay_secs = 0.3\n";
    let path = write_world("fractional.toml", &text);
    let export = temp_dir("fractional-export").join("model.json");
    let out = symbench(&["abstract", arg(&path), "--json", "--export", arg(&export)]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let j = json_of(&out);
    assert_eq!(
        (j["model"].as_str(), j["time_delay"]["segments"].as_str()),
        (Some("time-delay"), Some("per-cell"))
    );
    assert_eq!(
        (j["time_delay"]["states"].as_u64(), j["time_delay"]["pending_inputs"].as_u64()),
        (Some(625), Some(2))
    );
    let e: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&export).expect("export")).expect("json");
    let pieces = e["delays"]["pieces"].as_array().expect("pieces");
    assert_eq!(pieces.len(), 2, "{pieces:?}");
    assert_eq!((pieces[0]["input"].as_u64(), pieces[1]["input"].as_u64()), (Some(0), Some(1)));
    assert!((pieces[0]["to"].as_f64().unwrap_or(0.0) - 0.5).abs() < 1e-9);
    let states = e["states"].as_array().expect("states");
    assert!(states.iter().all(|s| s["segments"].as_array().map(Vec::len) == Some(2)));
    let pending = |id: &serde_json::Value| states[id.as_u64().unwrap_or(0) as usize]["pending"].clone();
    let rows = e["transitions"].as_array().expect("rows");
    let listed: usize = rows.iter().map(|r| r[2].as_array().map_or(0, Vec::len)).sum();
    assert_eq!(Some(listed as u64), j["transitions"].as_u64());
    for row in rows {
        let before = pending(&row[0]);
        let shifted = serde_json::json!([before[1], row[1]]);
        for succ in row[2].as_array().expect("successors") {
            assert_eq!(pending(succ), shifted, "{row}");
        }
    }
    let out = symbench(&["verify", arg(&export)]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stdout));
    let out = symbench(&["check", arg(&path), "--samples", "2", "--json"]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stdout));
    assert_eq!(json_of(&out)["violations"], 0);
}

/// The predictor's certificate explores up to `abstraction.delay_certificate_limit`
/// configurations: at a limit of 5 it stops, not certified, and the JSON says so.
#[test]
fn predictor_certificate_stops_at_its_limit() {
    let base = "arm-log-fine-input-delay.toml";
    let with_limit = |limit: &str| {
        variant(base, "delay_segments = \"per-cell\"", &format!("delay_controller = \"predictor\"\n{limit}"))
    };
    let certificate = |name: &str, text: String| {
        let out = symbench(&["synth", arg(&write_world(name, &text)), "--json"]);
        let j = json_of(&out);
        (j["synthesis"]["certificate"].clone(), j["synthesis"]["guaranteed"].clone())
    };
    let explored: Vec<u64> = [5, 500]
        .into_iter()
        .map(|limit| {
            let (c, guaranteed) =
                certificate("limit.toml", with_limit(&format!("delay_certificate_limit = {limit}\n")));
            assert_eq!((c["limit"].as_u64(), c["truncated"].as_bool()), (Some(limit), Some(true)), "{c}");
            assert_eq!((c["holds"].as_bool(), guaranteed.as_bool()), (Some(false), Some(false)));
            let explored = c["configurations"].as_u64().unwrap_or(0);
            assert!((1..=limit).contains(&explored), "{c}");
            explored
        })
        .collect();
    assert!(explored[0] < explored[1], "{explored:?}");
    let parsed = symbench::world::World::parse(&with_limit(""), std::path::Path::new("default.toml"));
    let limit = parsed.expect("world").time_delay.map(|t| t.certificate_limit);
    assert_eq!(limit, Some(symbench::synthesis::predictor::MAX_CONFIGURATIONS));
}

/// An input delay of two periods: the delay-free controller of the same grid and inputs leaves X
/// on the delayed ODE, the robust baseline has no controller, the delay-aware one meets S.
#[test]
fn delay_aware_controller_meets_what_the_delay_free_one_fails() {
    let name = "arm-log-fine-input-delay.toml";
    let free = write_world(
        "free.toml",
        &variant(name, "delay_model = \"sound\"\ndelay_segments = \"per-cell\"", "delay_model = \"none\""),
    );
    let out = symbench(&["run", arg(&free), "--plant", "ode", "--json"]);
    let j = json_of(&out);
    assert_eq!(out.status.code(), Some(1));
    assert_eq!(j["simulation"]["outcome"], "left_state_set");
    assert_eq!(j["simulation"]["guarantee_on_plant"], "none");
    assert_eq!(
        (j["abstraction"]["model"].as_str(), j["abstraction"]["delays_modelled"].as_bool()),
        (Some("delay-free"), Some(false))
    );
    // Without delay_model (or delay_segments) the delays select the sound time-delay model,
    // per cell: the same model and controller as the world's.
    let default = write_world(
        "default.toml",
        &variant(name, "delay_model = \"sound\"\ndelay_segments = \"per-cell\"", ""),
    );
    let out = symbench(&["abstract", arg(&default), "--json"]);
    let j = json_of(&out);
    assert_eq!(
        (j["model"].as_str(), j["delays_modelled"].as_bool()),
        (Some("time-delay"), Some(true)),
        "{j}"
    );
    assert_eq!(j["time_delay"]["segments"], "per-cell");
    assert_eq!(j["time_delay"]["states"], 628_849);
    let robust = write_world(
        "robust.toml",
        &variant(name, "delay_segments = \"per-cell\"", "delay_segments = \"global\""),
    );
    let out = symbench(&["synth", arg(&robust), "--json"]);
    assert_eq!(out.status.code(), Some(1));
    let out = symbench(&["run", arg(&world(name)), "--plant", "ode", "--json"]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let j = json_of(&out);
    assert_eq!(j["simulation"]["outcome"], "met");
    assert_eq!(j["simulation"]["guarantee_on_plant"], "holds");
    assert_eq!(j["abstraction"]["time_delay"]["states"], 628_849);
}

/// The time-delay keys: each bad value exits 2 naming the file and the key.
#[test]
fn bad_delay_parameters_get_clear_errors() {
    let base = "arm-log-fine-time-delay.toml";
    let cases: Vec<(&str, String, &str)> = vec![
        (
            "Theta below one period",
            variant(base, "state_delay_secs = 0.2", "state_delay_secs = 0.15"),
            "delays.state_delay_secs",
        ),
        (
            "r not a multiple, per state",
            variant(base, "input_delay_secs = 0.2", "input_delay_secs = 0.05")
                .replace("delay_segments = \"per-cell\"", "delay_segments = \"per-state\""),
            "delays.input_delay_secs",
        ),
        (
            "predictor with r not a multiple",
            variant(base, "input_delay_secs = 0.2", "input_delay_secs = 0.3").replace(
                "delay_segments = \"per-cell\"",
                "delay_segments = \"per-cell\"\ndelay_controller = \"predictor\"",
            ),
            "abstraction.delay_controller",
        ),
        (
            "r past the limit",
            variant(base, "input_delay_secs = 0.2", "input_delay_secs = 1.8"),
            "delays.input_delay_secs",
        ),
        (
            "negative r",
            variant(base, "input_delay_secs = 0.2", "input_delay_secs = -0.2"),
            "delays.input_delay_secs",
        ),
        (
            "Theta not a multiple, per state",
            variant(base, "state_delay_secs = 0.2", "state_delay_secs = 0.3")
                .replace("delay_segments = \"per-cell\"", "delay_segments = \"per-state\""),
            "delays.state_delay_secs",
        ),
        ("unknown rule", variant(base, "delay_model = \"sound\"", "delay_model = \"exact\""), "paper"),
        (
            "segments without a model",
            variant(base, "delay_model = \"sound\"\n", "delay_model = \"none\"\n"),
            "abstraction.delay_segments",
        ),
        (
            "scalar growth bound",
            variant(base, "growth_bound = \"metzler\"", "growth_bound = \"scalar\"\nlipschitz = 3.46"),
            "abstraction.growth_bound",
        ),
        (
            "paper rule without L2",
            variant(
                base,
                "delay_model = \"sound\"\ndelay_segments = \"per-cell\"",
                "delay_model = \"paper\"",
            ),
            "abstraction.lipschitz",
        ),
        (
            "zero level step",
            variant(
                base,
                "delay_segments = \"per-cell\"",
                "delay_segments = \"per-cell\"\ndelay_level_step = 0.0",
            ),
            "abstraction.delay_level_step",
        ),
        (
            "initial input off the alphabet",
            variant(
                base,
                "initial_history = \"constant\"",
                "initial_history = \"constant\"\ninitial_input = [0.1]",
            ),
            "delays.initial_input",
        ),
        (
            "history outside the domain",
            variant(
                base,
                "initial_history = \"constant\"",
                "initial_history = { times_secs = [-0.2, 0.0], states = [[-0.48, 3.0], [-0.48, 0.0]] }",
            ),
            "delays.initial_history",
        ),
    ];
    assert_world_errors(&cases);
}

/// A model over the memory budget is refused before it is allocated, with exit 2: 51 inputs
/// and two pending ones are 3721 x 51^2 = 9.7 million states, some 116 MB for the games.
#[test]
fn time_delay_model_over_the_budget_is_refused() {
    let text = variant(
        "arm-log-fine-input-delay.toml",
        "quantizer = { kind = \"uniform\", eta = 0.4 }",
        "quantizer = { kind = \"uniform\", eta = 0.1 }",
    );
    let path = write_world("huge.toml", &text);
    let out = symbench(&["abstract", arg(&path), "--memory-budget", "64"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("exceeds the limit")
            && err.contains("memory")
            && err.contains("state.quantizer")
            && err.contains("delays.input_delay_secs")
            && err.contains("--memory-budget"),
        "{err}"
    );
}

/// The delay-free abstraction's memory is estimated before it is built, and a world over the
/// budget is refused (exit 2) with the keys to change; within the budget it builds.
#[test]
fn abstraction_over_the_budget_is_refused_before_it_is_built() {
    let vehicle = world("scots-vehicle.toml");
    let out = symbench(&["abstract", arg(&vehicle), "--memory-budget", "100"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("estimated memory")
            && err.contains("state.quantizer")
            && err.contains("--memory-budget"),
        "{err}"
    );
    let out = symbench(&["abstract", arg(&world("arm-log-fine.toml")), "--memory-budget", "100"]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
}

/// `compare` runs every variant in the order asked; several `--set` give their product, and the
/// sweep reproduces the golden counts of each growth bound (THEORY.md 8.2).
#[test]
fn compare_sweeps_keys_and_keeps_the_order() {
    let paper = world("paper-delay-free.toml");
    let out = symbench(&[
        "compare",
        arg(&paper),
        "--set",
        "abstraction.growth_bound=metzler,scalar",
        "--set",
        "abstraction.lipschitz=3.46",
        "--plant",
        "ode",
        "--json",
    ]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let j = json_of(&out);
    let rows = j["rows"].as_array().expect("rows");
    assert_eq!(rows.len(), 2);
    assert_eq!(
        rows[0]["variant"],
        "paper-delay-free[abstraction.growth_bound=metzler,abstraction.lipschitz=3.46]"
    );
    assert_eq!(rows[0]["transitions"], 1831);
    assert_eq!(rows[1]["transitions"], 1053);
    assert_eq!(rows[0]["initial_winning"], false);
    let zoom = world("paper-zoom-plan.toml");
    let out = symbench(&["compare", arg(&zoom), arg(&paper), "--plant", "ode", "--csv", "--check"]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 3, "{text}");
    assert!(lines[0].starts_with("variant,model,quantizer,cells"));
    assert!(
        lines[1].starts_with("paper-zoom-plan,delay-free,") && lines[1].contains(",true,met,7.2,"),
        "{}",
        lines[1]
    );
    let header: Vec<&str> = lines[0].split(',').collect();
    let violations = header.iter().position(|h| *h == "check_violations").expect("a violations column");
    assert!(lines[2].starts_with("paper-delay-free,"), "{}", lines[2]);
    assert_eq!(lines[2].split(',').nth(violations), Some("0"), "{}", lines[2]);
}

/// `compare --record DIR` writes one recording per variant, named after it.
#[test]
fn compare_records_every_variant() {
    let dir = temp_dir("compare-record");
    let out = symbench(&[
        "compare",
        arg(&world("paper-delay-free-plan.toml")),
        "--set",
        "simulation.horizon_secs=2,4",
        "--plant",
        "ode",
        "--record",
        arg(&dir),
        "--json",
    ]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let rows = json_of(&out)["rows"].as_array().expect("rows").clone();
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .expect("dir")
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(
        names,
        [
            "paper-delay-free-plan_simulation.horizon_secs=2_.rrd",
            "paper-delay-free-plan_simulation.horizon_secs=4_.rrd"
        ]
    );
    for r in rows {
        let path = std::path::PathBuf::from(r["recording"].as_str().expect("path"));
        assert!(std::fs::metadata(&path).map(|m| m.len() > 1000).unwrap_or(false), "{path:?}");
    }
}

/// A bad `--set` key or value gets the error a world file with it would get; so does an
/// unknown world.
#[test]
fn compare_errors_name_the_key() {
    let paper = world("paper-delay-free.toml");
    for (set, key) in [
        ("state.quantizer.etaa=0.1", "etaa"),
        ("state.quantizer.eta=1.5", "state.quantizer.eta"),
        ("abstraction.delay_model=exact", "paper"),
        ("novalue", "--set"),
        ("state.axes[3].eta=1", "--set"),
    ] {
        let out = symbench(&["compare", arg(&paper), "--set", set]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{set}: {err}");
        assert!(err.contains(key), "{set}: {err}");
    }
    let out = symbench(&["compare", "worlds/no-such-world.toml"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no-such-world.toml"));
}

/// `run --controller` runs an exported controller without synthesizing, with the same run as a
/// fresh synthesis; a controller of another world, another version, a truncated or edited file
/// or another export is an error (exit 2) naming the file, and `verify` says the same.
#[test]
fn exported_controllers_run_again_and_mismatches_are_refused() {
    let dir = temp_dir("reuse");
    let file = dir.join("c.json");
    let zoom = world("paper-zoom-plan.toml");
    let out = symbench(&["synth", arg(&zoom), "--export", arg(&file)]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let fresh = json_of(&symbench(&["run", arg(&zoom), "--plant", "ode", "--json"]));
    let out = symbench(&["run", arg(&zoom), "--plant", "ode", "--json", "--controller", arg(&file)]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let reused = json_of(&out);
    assert_eq!(reused["controller_file"], serde_json::json!(file));
    for key in ["outcome", "completion_secs", "steps", "cells_visited"] {
        assert_eq!(reused["simulation"][key], fresh["simulation"][key], "{key}");
    }
    let text = std::fs::read_to_string(&file).expect("export");
    let abstraction_file = dir.join("a.json");
    let out = symbench(&["abstract", arg(&zoom), "--export", arg(&abstraction_file)]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let abstraction = std::fs::read_to_string(&abstraction_file).expect("export");
    let out = symbench(&["verify", arg(&file), arg(&abstraction_file)]);
    let listed = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{listed}");
    assert!(
        listed.contains("symbench-controller version 2") && listed.contains("symbench-abstraction version 2")
    );
    let broken = [
        ("another world", world("paper-delay-free-plan.toml"), text.clone(), "exported for another world"),
        ("another version", zoom.clone(), text.replacen("\"version\":2", "\"version\":3", 1), "version 3"),
        ("truncated", zoom.clone(), text[..text.len() / 3].to_string(), "truncated"),
        (
            "edited",
            zoom.clone(),
            text.replacen("\"steps_to_go\":1", "\"steps_to_go\":0", 1),
            "does not match its checksum",
        ),
        ("not an export", zoom.clone(), "{\"format\": \"x\"}".to_string(), "not one of symbench's exports"),
        ("not a controller", zoom.clone(), abstraction.clone(), "not a symbench-controller export"),
    ];
    for (what, w, content, message) in broken {
        let bad = dir.join("bad.json");
        std::fs::write(&bad, content).expect("write");
        let out = symbench(&["run", arg(&w), "--plant", "ode", "--controller", arg(&bad)]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{what}: {err}");
        assert!(err.contains(message) && err.contains("bad.json"), "{what}: {err}");
        if what != "another world" && what != "not a controller" {
            let out = symbench(&["verify", "--json", arg(&file), arg(&bad)]);
            assert_eq!(out.status.code(), Some(2), "{what}");
            let rows = json_of(&out);
            assert_eq!(
                (rows["files"][0]["ok"].as_bool(), rows["files"][1]["ok"].as_bool()),
                (Some(true), Some(false))
            );
            assert!(
                rows["files"][1]["error"].as_str().is_some_and(|e| e.contains(message)),
                "{what}: {rows}"
            );
        }
    }
}
