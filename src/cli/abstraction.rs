//! `symbench abstract`: build the world's symbolic model, print its size, optionally export it.

use std::path::Path;
use std::process::ExitCode;

use serde_json::json;

use symbench::abstraction::export_json;
use symbench::abstraction::time_delay::TimeDelayModel;
use symbench::abstraction::time_delay::export::{check_exportable, export_json as export_delay_json};
use symbench::job::summary;
use symbench::job::synthesize::{Built, SymbolicModel, build, soundness_label};
use symbench::world::World;

use crate::cli::format::cells_line;
use crate::cli::{Outcome, print_json};

/// Runs the command.
pub fn run(path: &Path, as_json: bool, export: Option<&Path>) -> Outcome {
    let world = World::load(path)?;
    if let Some(file) = export {
        symbench::output::check_writable(file)?;
    }
    let built = build(&world)?;
    if let Some(file) = export {
        write_export(&world, &built, file)?;
    }
    if as_json {
        let mut value = summary::abstraction(&world, &built);
        if let Some(file) = export {
            value["export"] = json!(file);
        }
        print_json(&value)?;
        return Ok(ExitCode::SUCCESS);
    }
    let s = built.stats();
    println!("world        {} ({})", world.name, soundness_label(&world));
    println!("cells        {}", cells_line(&world.partition));
    println!("inputs       {}", s.inputs);
    match built.time_delay() {
        None => {
            println!("transitions  {} ({} bytes stored)", s.transitions, s.store_bytes);
            println!(
                "admissible   {} of {} pairs, {} with a self-loop",
                s.admissible_pairs,
                s.cells * s.inputs,
                s.self_loops
            );
            println!(
                "build        {:.3} s on {} threads ({:.0} pairs/s; {:.3} s of it builds the pre relation)",
                s.build_secs, s.threads, s.pairs_per_sec, s.pre_secs
            );
        }
        Some(model) => print_time_delay(&world, model),
    }
    if let Some(file) = export {
        println!("exported     {}", file.display());
    }
    Ok(ExitCode::SUCCESS)
}

fn write_export(world: &World, built: &Built<'_>, file: &Path) -> Result<(), crate::cli::Failure> {
    match &built.model {
        SymbolicModel::DelayFree(a) => {
            symbench::output::write_atomically(file, |out| export_json(out, &built.over, a))?;
        }
        SymbolicModel::TimeDelay(m) => {
            check_exportable(m)?;
            symbench::output::write_atomically(file, |out| {
                export_delay_json(out, &built.over, m, &world.delays, world.abstraction.is_sound())
            })?;
        }
    }
    Ok(())
}

/// The time-delay model's figures.
pub fn print_time_delay(world: &World, model: &TimeDelayModel) {
    let s = model.stats();
    let steps = model.steps();
    let segments = world.time_delay.as_ref().map_or("-", |t| t.params.segments.name());
    println!(
        "model        time-delay ({} rule, {} segment ranges on a lattice of {}; Theta = {} periods, r = {} periods, alpha = {})",
        model.rule().name(),
        segments,
        model.lattice().step(),
        steps.n_segments,
        steps.n_pending,
        steps.gain
    );
    println!(
        "states       {} reachable from the initial state ({} levels; the knot tuples of THEORY.md 9.8 would be up to {:.3e})",
        s.states, s.levels, s.state_bound_knots
    );
    println!(
        "transitions  {} ({} bytes stored, {:.0} bytes per state)",
        s.transitions, s.store_bytes, s.bytes_per_state
    );
    println!(
        "admissible   {} of {} pairs, {} with a self-loop; {} one-period boxes computed",
        s.admissible_pairs,
        s.states * s.inputs,
        s.self_loops,
        s.steps_computed
    );
    println!(
        "build        {:.3} s on {} threads ({:.0} states/s)",
        s.build_secs, s.threads, s.states_per_sec
    );
}
