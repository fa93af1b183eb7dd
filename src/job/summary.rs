//! The JSON objects of the commands' `--json` output, built from the library's results so that
//! the command line only prints them. Keys are documented in the README; tests pin them.

use serde_json::{Value, json};

use crate::abstraction::AbstractionStats;
use crate::abstraction::time_delay::TimeDelayModel;
use crate::abstraction::time_delay::params::DelayController;
use crate::check::CheckReport;
use crate::check::time_delay::DelayCheckReport;
use crate::error::Result;
use crate::job::synthesize::{Built, Synthesized};
use crate::model::Dynamics;
use crate::plant::mismatch::MismatchReport;
use crate::space::grid::Partition;
use crate::world::World;

/// `abstract --json`, and the `abstraction` object of the other commands: the store's figures
/// (over cells, or over the time-delay model's states), and for a time-delay model its own
/// figures under `time_delay`.
pub fn abstraction(world: &World, built: &Built<'_>) -> Value {
    let mut value = store(world, &built.stats());
    value["sound"] = json!(world.is_sound());
    value["integration"] = json!(world.abstraction.integration.name());
    value["model"] = json!(if built.time_delay().is_some() { "time-delay" } else { "delay-free" });
    // Whether the abstraction models the world's delays: a delay-free one on a delayed plant
    // carries no guarantee there (`delay_model = "none"`, asked for by name).
    value["delays_modelled"] = json!(world.delays.is_delay_free() || built.time_delay().is_some());
    if let Some(model) = built.time_delay() {
        let s = model.stats();
        value["pairs_per_sec"] = json!((s.states * s.inputs) as f64 / s.build_secs.max(1e-12));
        value["build_secs"] = json!(s.build_secs);
        value["time_delay"] = time_delay(world, model);
    }
    value
}

/// The time-delay model's parameters and figures.
fn time_delay(world: &World, model: &TimeDelayModel) -> Value {
    let s = model.stats();
    let steps = model.steps();
    let segments = world.time_delay.as_ref().map(|t| t.params.segments.name());
    json!({
        "rule": model.rule().name(),
        "representation": model.representation(),
        "segments": segments,
        "level_step": model.lattice().step(),
        "history_segments": steps.n_segments,
        "pending_inputs": steps.n_pending,
        "delayed_gain": steps.gain,
        "states": s.states,
        "state_bound_knots": s.state_bound_knots,
        "levels": s.levels,
        "steps_computed": s.steps_computed,
        "initial_state": model.initial().0,
        "states_per_sec": s.states_per_sec,
        "bytes_per_state": s.bytes_per_state,
        "estimated_peak_bytes": s.estimated_peak_bytes,
    })
}

/// The figures of a transition store.
fn store(world: &World, s: &AbstractionStats) -> Value {
    let p = &world.abstraction;
    json!({
        "world": world.name,
        "cells": s.cells,
        "grid_cells": world.partition.n_grid_cells(),
        "zoom": zoom(&world.partition),
        "inputs": s.inputs,
        "transitions": s.transitions,
        "admissible_pairs": s.admissible_pairs,
        "self_loops": s.self_loops,
        "build_secs": s.build_secs,
        "pre_secs": s.pre_secs,
        "threads": s.threads,
        "pairs_per_sec": s.pairs_per_sec,
        "store_bytes": s.store_bytes,
        "growth_bound": p.growth_bound.name(),
        "overflow": p.overflow.name(),
        "nominal_start": p.nominal_start,
        "sound": p.is_sound(),
    })
}

/// The zoom-refined grid cells: parent, Lambda delta, M and the number of sub-cells.
pub fn zoom(partition: &Partition) -> Value {
    partition
        .refined()
        .iter()
        .map(|r| {
            json!({
                "grid_cell": r.parent.0,
                "lambda_delta": r.lambda_delta,
                "m_max": r.m_max,
                "cells": r.n_cells(),
            })
        })
        .collect()
}

/// `check --json` without the world and abstraction keys.
pub fn check(report: &CheckReport) -> Value {
    json!({
        "pairs_checked": report.pairs_checked,
        "points_checked": report.points_checked,
        "violations": report.violations,
        "violating_pairs": report.violating_pairs,
        "substeps": report.substeps,
        "max_nominal_error": report.max_nominal_error,
        "integration_margin": report.integration_margin,
        "margin_covers_integration": report.margin_covers_integration(),
        "validated_error": report.validated_error,
        "check_secs": report.check_secs,
        "counterexamples": report.counterexamples,
        "cells_checked": report.cells_checked,
        "cells": report.cells,
        "interrupted": report.interrupted,
    })
}

/// `check --json` of a time-delay model, without the world and abstraction keys.
pub fn delay_check(report: &DelayCheckReport) -> Value {
    json!({
        "steps_checked": report.steps_checked,
        "simulations": report.simulations,
        "violations": report.violations,
        "cell_violations": report.cell_violations,
        "level_violations": report.level_violations,
        "violating_steps": report.violating_steps,
        "substeps": report.substeps,
        "check_secs": report.check_secs,
        "counterexamples": report.counterexamples,
        "periods_done": report.periods_done,
        "periods": report.periods,
        "interrupted": report.interrupted,
    })
}

/// The `synthesis` object of `synth` and `run`.
pub fn synthesis(world: &World, s: &Synthesized<'_>) -> Value {
    let stats = s.controller.stats();
    json!({
        "kind": stats.kind,
        "guaranteed": stats.guaranteed && world.is_sound() && s.certificate.as_ref().is_none_or(|c| c.holds),
        "delay_controller": world.time_delay.as_ref().map(|t| t.params.controller.name()),
        "delay_exact_periods": world.time_delay.as_ref().and_then(|t| match t.params.controller {
            DelayController::Predictor { exact_periods } => Some(exact_periods),
            DelayController::Exact => None,
        }),
        "certificate": s.certificate,
        "winning_cells": stats.winning_cells,
        "initial_cell": s.initial_cell.map(|c| c.0),
        "initial_node": s.initial_node.map(|c| c.0),
        "initial_winning": s.initial_winning,
        "initial_steps_to_go": s.initial_steps_to_go(),
        "modes": stats.modes,
        "winning_per_mode": stats.winning_per_mode,
        "target_cells_per_mode": stats.target_cells_per_mode,
        "iterations": stats.iterations,
        "games": stats.games,
        "synth_secs": stats.synth_secs,
    })
}

/// `synth --json`: the world, the abstraction, the synthesis, and its main figures at the top.
pub fn synth(world: &World, s: &Synthesized<'_>) -> Value {
    let synthesis = synthesis(world, s);
    let mut value = json!({
        "world": world.name,
        "abstraction": abstraction(world, &s.built),
    });
    for key in ["winning_cells", "initial_winning", "modes", "synth_secs"] {
        value[key] = synthesis[key].clone();
    }
    value["synthesis"] = synthesis;
    value
}

/// The delays of eq. (21), with the state component the delayed term acts on.
pub fn delays(world: &World) -> Value {
    let delays = &world.delays;
    let names = world.system.state_names();
    json!({
        "input_delay_secs": delays.input_delay_secs,
        "delayed_gain": delays.delayed_gain,
        "state_delay_secs": delays.state_delay_secs,
        "delayed_state": delays.delayed_state(&names),
    })
}

/// `plant-check --json`.
pub fn mismatch(world: &World, report: &MismatchReport) -> Result<Value> {
    let mut value = json!({
        "world": world.name,
        "plants": ["rapier", "ode"],
        "dt_secs": world.simulation.dt_secs,
        "tau_secs": world.abstraction.tau_secs,
        "delays": delays(world),
        "disturbance": world.abstraction.disturbance,
        "period": serde_json::to_value(&report.period)?,
        "horizon": serde_json::to_value(&report.horizon)?,
        "covered": report.covered(),
        "check_secs": report.check_secs,
    });
    if let Ok(rod) = world.rod() {
        value["rod"] = json!({
            "length_m": rod.length_m,
            "mass_kg": rod.mass_kg,
            "inertia_pivot_kg_m2": rod.inertia_pivot_kg_m2,
            "damping_n_m_s": rod.damping_n_m_s,
            "gravity_m_per_s2": rod.gravity_m_per_s2,
            "solver_iterations": world.physics.solver_iterations,
        });
    }
    Ok(value)
}
