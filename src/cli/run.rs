//! `symbench run`: the main job, and its human summary.

use std::path::Path;

use symbench::job::run::{
    DEFAULT_WORLD, DEFAULT_WORLD_PATH, Recording, RunOptions, RunReport, json, run_with,
};
use symbench::job::synthesize::{controller_label, no_controller_message, soundness_label};
use symbench::sim::{EventKind, Outcome as RunOutcome};
use symbench::world::World;

use crate::cli::format::{delays_label, plant_label};
use crate::cli::{Outcome, PlantChoice, exit_code, print_json};

/// Runs the command on `path`, or on the built-in default world; with `controller`, runs that
/// exported controller instead of synthesizing one.
pub fn run(
    path: Option<&Path>,
    plant: Option<PlantChoice>,
    as_json: bool,
    recording: Recording,
    controller: Option<&Path>,
) -> Outcome {
    let world = match path {
        Some(p) => World::load(p)?,
        None => World::parse(DEFAULT_WORLD, Path::new(DEFAULT_WORLD_PATH))?,
    };
    let plant = plant.map_or_else(|| world.default_plant(), PlantChoice::kind);
    let options = RunOptions { plant, recording, recording_id: None, controller };
    let report = run_with(&world, &options)?;
    if as_json {
        print_json(&json(&world, &report))?;
    } else {
        print_summary(&world, &report);
    }
    Ok(exit_code(report.trace.spec_met()))
}

fn print_summary(world: &World, report: &RunReport<'_>) {
    let s = &report.synthesized;
    let trace = &report.trace;
    let a = s.built.stats();
    println!("world        {} ({})", world.name, soundness_label(world));
    match s.built.time_delay() {
        None => println!(
            "abstraction  {} cells, {} inputs, {} transitions, built in {:.3} s",
            a.cells, a.inputs, a.transitions, a.build_secs
        ),
        Some(m) => println!(
            "abstraction  time-delay model: {} states over {} cells, {} inputs, {} transitions, built in {:.3} s",
            m.n_states(),
            world.partition.n_cells(),
            a.inputs,
            a.transitions,
            m.stats().build_secs
        ),
    }
    match report.controller_file.as_ref() {
        Some(file) => println!(
            "synthesis    {}, {} modes, read from {} (not re-synthesized)",
            controller_label(world, &s.controller, s.certificate.as_ref()),
            s.controller.n_modes(),
            file.display()
        ),
        None => println!(
            "synthesis    {}, {} modes ({} games), {:.4} s",
            controller_label(world, &s.controller, s.certificate.as_ref()),
            s.controller.n_modes(),
            s.controller.games,
            s.controller.synth_secs
        ),
    }
    if !s.initial_winning {
        println!("initial      {}", no_controller_message(world, s));
    }
    println!("plant        {}", plant_label(world, trace.plant));
    println!("delays       {}", delays_label(world));
    println!("guarantee    {}", report.guarantee.reason);
    if !world.delays.is_delay_free() {
        println!(
            "input        the applied input lags the commanded one by r; largest difference {}",
            report.max_input_difference
        );
    }
    print_waypoints(world, report);
    println!("cells        {} distinct cells visited", trace.cells_visited());
    print_end(report);
}

/// The outcome, an interruption, and the recording.
fn print_end(report: &RunReport<'_>) {
    let trace = &report.trace;
    println!("outcome      {} after {} steps", trace.outcome.name(), trace.n_steps.saturating_sub(1));
    for event in &trace.events {
        match &event.kind {
            EventKind::Diverged { x, u, cell } => {
                println!("diverged     {}", EventKind::divergence_message(event.t_secs, x, u, *cell));
            }
            EventKind::NoCommonInput { reason } => {
                println!("predictor    at t = {} s: {reason}", event.t_secs)
            }
            _ => {}
        }
    }
    if trace.outcome == RunOutcome::Interrupted {
        let t = trace.steps.last().map_or(0.0, |s| s.t_secs);
        println!(
            "interrupted  by {} at t = {t:.1} s: this summary and the recording cover the {} sampling instants simulated",
            crate::cli::signals::name(),
            trace.n_steps
        );
    }
    if let Some(path) = &report.recording_removed {
        println!(
            "recording    abandoned by {} while being written: {} not written, its temporary file removed",
            crate::cli::signals::name(),
            path.display()
        );
        return;
    }
    match &report.recorded {
        Some(r) => println!(
            "recording    {} ({} bytes, written in {:.3} s; open with `rerun {}`)",
            r.path.display(),
            r.bytes,
            r.write_secs,
            r.path.display()
        ),
        None => println!("recording    off"),
    }
}

fn print_waypoints(world: &World, report: &RunReport<'_>) {
    let controller = &report.synthesized.controller;
    let trace = &report.trace;
    if controller.repeat {
        println!(
            "waypoints    {} visits, {} full cycles of {} waypoints",
            report.waypoints_reached,
            trace.cycles,
            controller.n_modes()
        );
        if let Some(t) = trace.completion_secs {
            println!("last cycle   completed at {t:.1} s");
        }
        return;
    }
    println!("waypoints    {} of {} reached", report.waypoints_reached, controller.n_modes());
    if let (Some(t), true) = (trace.completion_secs, trace.spec_met()) {
        println!("completed    in {t:.1} s ({} sampling periods)", (t / world.abstraction.tau_secs).round());
    }
}
