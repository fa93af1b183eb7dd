//! `symbench synth`: abstraction and synthesis; optionally export the controller.

use std::path::Path;

use serde_json::json;

use symbench::job::summary;
use symbench::job::synthesize::{
    controller_label, fingerprint, no_controller_message, soundness_label, synthesize,
};
use symbench::synthesis::controller::ExportLabels;
use symbench::world::World;

use crate::cli::{Outcome, exit_code, print_json};

/// Runs the command.
pub fn run(path: &Path, as_json: bool, export: Option<&Path>) -> Outcome {
    let world = World::load(path)?;
    if let Some(file) = export {
        symbench::output::check_writable(file)?;
    }
    let s = synthesize(&world)?;
    if let Some(file) = export {
        symbench::output::write_atomically(file, |out| {
            let nodes = if s.built.time_delay().is_some() { "time-delay states" } else { "cells" };
            let fingerprint = fingerprint(&world);
            let labels =
                ExportLabels { nodes, fingerprint: &fingerprint, sound_abstraction: world.is_sound() };
            s.controller.export_json(out, s.system(), &world.inputs, &labels)
        })?;
    }
    if as_json {
        let mut value = summary::synth(&world, &s);
        if let Some(file) = export {
            value["export"] = json!(file);
        }
        print_json(&value)?;
        return Ok(exit_code(s.initial_winning));
    }
    let stats = s.controller.stats();
    let a = s.built.stats();
    println!("world        {} ({})", world.name, soundness_label(&world));
    println!("abstraction  {} cells, {} inputs, {} transitions", a.cells, a.inputs, a.transitions);
    println!("synthesis    {}", controller_label(&world, &s.controller, s.certificate.as_ref()));
    println!("modes        {} (winning cells per mode {:?})", stats.modes, stats.winning_per_mode);
    println!(
        "time         {:.4} s ({} games; stages with equal targets share one)",
        stats.synth_secs, stats.games
    );
    if s.initial_winning && s.controller.safety {
        println!("initial      winning: the controller keeps the state in the safe set forever");
    } else if s.initial_winning {
        println!(
            "initial      winning, {} steps to the first waypoint",
            s.initial_steps_to_go().unwrap_or(0)
        );
    } else {
        println!("initial      {}", no_controller_message(&world, &s));
    }
    Ok(exit_code(s.initial_winning))
}
