//! The `symbench` command line: parse arguments, call the library, print, and exit with a code
//! that carries meaning (0 success, 1 ran but failed: violations or specification not met,
//! 2 error). All computation lives in the library.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use serde_json::json;

use symbench::abstraction::{Abstraction, Overapproximation, export_json};
use symbench::check::{CheckReport, check};
use symbench::world::World;

#[derive(Parser)]
#[command(
    name = "symbench",
    version,
    about = "Simulation-in-the-loop testbench for symbolic controllers (feedback refinement relations, logarithmic and zoom quantizers)"
)]
struct Cli {
    /// Worker threads for the parallel build (default: all cores).
    #[arg(long, global = true)]
    threads: Option<usize>,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Build the delay-free abstraction of a world and report its size.
    Abstract {
        /// The world file (TOML).
        world: PathBuf,
        /// Print one JSON object on stdout instead of a summary.
        #[arg(long)]
        json: bool,
        /// Write the abstraction as JSON to this file.
        #[arg(long)]
        export: Option<PathBuf>,
    },
    /// Check the feedback refinement relation by sampling concrete trajectories; exit 1 on any violation.
    Check {
        /// The world file (TOML).
        world: PathBuf,
        /// Random points per cell, in addition to the grid of corners (default from the world, else 16).
        #[arg(long)]
        samples: Option<usize>,
        /// Print one JSON object on stdout instead of a summary.
        #[arg(long)]
        json: bool,
    },
}

/// An error already reported, or to be reported, with exit code 2.
struct Failure(anyhow::Error);

impl<E: Into<anyhow::Error>> From<E> for Failure {
    fn from(e: E) -> Self {
        Failure(e.into())
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    if let Some(threads) = cli.threads {
        if threads == 0 {
            eprintln!("error: --threads must be at least 1");
            return ExitCode::from(2);
        }
        if let Err(e) = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build_global()
        {
            eprintln!("error: cannot start {threads} threads: {e}");
            return ExitCode::from(2);
        }
    }
    match run(cli.command) {
        Ok(code) => code,
        Err(Failure(e)) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}

fn run(command: Command) -> Result<ExitCode, Failure> {
    match command {
        Command::Abstract {
            world,
            json,
            export,
        } => cmd_abstract(&world, json, export.as_deref()),
        Command::Check {
            world,
            samples,
            json,
        } => cmd_check(&world, samples, json),
    }
}

fn print_json(value: &serde_json::Value) -> Result<(), Failure> {
    let mut out = std::io::stdout().lock();
    serde_json::to_writer(&mut out, value)?;
    writeln!(out)?;
    Ok(())
}

fn abstraction_json(world: &World, abstraction: &Abstraction) -> serde_json::Value {
    let s = abstraction.stats();
    let p = &world.abstraction;
    json!({
        "world": world.name,
        "cells": s.cells,
        "inputs": s.inputs,
        "transitions": s.transitions,
        "admissible_pairs": s.admissible_pairs,
        "self_loops": s.self_loops,
        "build_secs": s.build_secs,
        "threads": s.threads,
        "pairs_per_sec": s.pairs_per_sec,
        "store_bytes": s.store_bytes,
        "growth_bound": p.growth_bound.name(),
        "overflow": p.overflow.name(),
        "nominal_start": p.nominal_start,
        "sound": p.is_sound(),
    })
}

fn soundness_label(world: &World) -> &'static str {
    if world.abstraction.is_sound() {
        "sound configuration"
    } else {
        "UNSOUND configuration (paper-literal variant, for comparison only)"
    }
}

fn cmd_abstract(path: &Path, as_json: bool, export: Option<&Path>) -> Result<ExitCode, Failure> {
    let world = World::load(path)?;
    if let Some(file) = export {
        symbench::output::check_writable(file)?;
    }
    let dynamics = world.system.dynamics();
    let over = Overapproximation::new(
        &world.partition,
        dynamics,
        &world.inputs,
        &world.abstraction,
    )?;
    let abstraction = Abstraction::build(&over)?;
    if let Some(file) = export {
        symbench::output::write_atomically(file, |out| export_json(out, &over, &abstraction))?;
    }
    if as_json {
        let mut value = abstraction_json(&world, &abstraction);
        if let Some(file) = export {
            value["export"] = json!(file);
        }
        print_json(&value)?;
    } else {
        let s = abstraction.stats();
        println!("world        {} ({})", world.name, soundness_label(&world));
        println!("cells        {}", s.cells);
        println!("inputs       {}", s.inputs);
        println!(
            "transitions  {} ({} bytes stored)",
            s.transitions, s.store_bytes
        );
        println!(
            "admissible   {} of {} pairs, {} with a self-loop",
            s.admissible_pairs,
            s.cells * s.inputs,
            s.self_loops
        );
        println!(
            "build        {:.3} s on {} threads ({:.0} pairs/s)",
            s.build_secs, s.threads, s.pairs_per_sec
        );
        if let Some(file) = export {
            println!("exported     {}", file.display());
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn check_json(report: &CheckReport) -> serde_json::Value {
    json!({
        "pairs_checked": report.pairs_checked,
        "points_checked": report.points_checked,
        "violations": report.violations,
        "violating_pairs": report.violating_pairs,
        "substeps": report.substeps,
        "check_secs": report.check_secs,
        "counterexamples": report.counterexamples,
    })
}

fn cmd_check(path: &Path, samples: Option<usize>, as_json: bool) -> Result<ExitCode, Failure> {
    let world = World::load(path)?;
    let mut params = world.check.clone();
    if let Some(n) = samples {
        params.random_per_cell = n;
    }
    let dynamics = world.system.dynamics();
    let over = Overapproximation::new(
        &world.partition,
        dynamics,
        &world.inputs,
        &world.abstraction,
    )?;
    let abstraction = Abstraction::build(&over)?;
    let report = check(&over, &abstraction, &params)?;
    if as_json {
        let mut value = check_json(&report);
        value["world"] = json!(world.name);
        value["sound"] = json!(world.abstraction.is_sound());
        value["abstraction"] = abstraction_json(&world, &abstraction);
        print_json(&value)?;
    } else {
        println!("world        {} ({})", world.name, soundness_label(&world));
        println!(
            "abstraction  {} cells, {} inputs, {} transitions",
            abstraction.n_cells(),
            abstraction.n_inputs(),
            abstraction.n_transitions()
        );
        println!(
            "sampled      {} points per cell ({}^{} grid with corners + {} random, seed {}), RK4 with {} substeps",
            params.grid_per_axis.pow(world.partition.dim() as u32) + params.random_per_cell,
            params.grid_per_axis,
            world.partition.dim(),
            params.random_per_cell,
            params.seed,
            params.substeps
        );
        println!(
            "checked      {} admissible pairs, {} simulations in {:.3} s",
            report.pairs_checked, report.points_checked, report.check_secs
        );
        println!(
            "violations   {} (in {} pairs)",
            report.violations, report.violating_pairs
        );
        for c in &report.counterexamples {
            let listed: Vec<u32> = c.listed.iter().map(|s| s.0).collect();
            let reason = if c.left_domain {
                "left the domain".to_string()
            } else {
                format!(
                    "lies in unlisted cells {:?}",
                    c.missing.iter().map(|s| s.0).collect::<Vec<_>>()
                )
            };
            println!(
                "  cell {} input {} (u = {:?}): x = {:?} -> {:?} {}; listed {:?}",
                c.cell.0, c.input.0, c.u, c.x, c.successor, reason, listed
            );
        }
        if report.violations > report.counterexamples.len() {
            println!(
                "  ... {} more",
                report.violations - report.counterexamples.len()
            );
        }
    }
    Ok(if report.violations == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}
