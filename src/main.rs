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
use symbench::controller::{Controller, SynthesisKind};
use symbench::grid::{CellId, Partition};
use symbench::mismatch::{MismatchParams, MismatchReport, MismatchSetup, plant_check};
use symbench::plant::{Delays, PlantKind};
use symbench::record::RecordingInput;
use symbench::sim::{EventKind, Loop, SimParams};
use symbench::world::{World, WorldSpec};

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
    /// Synthesize a controller for the world's specification; exit 1 if none exists from the initial state.
    Synth {
        /// The world file (TOML).
        world: PathBuf,
        /// Print one JSON object on stdout instead of a summary.
        #[arg(long)]
        json: bool,
        /// Write the controller as JSON to this file.
        #[arg(long)]
        export: Option<PathBuf>,
    },
    /// The main job: abstraction, synthesis and a closed-loop run; exit 0 if the specification was met, 1 if not.
    Run {
        /// The world file (TOML); without it, the built-in default world (worlds/arm-log-fine.toml).
        world: Option<PathBuf>,
        /// The plant to run the controller on.
        #[arg(long, value_enum, default_value_t = PlantChoice::Rapier)]
        plant: PlantChoice,
        /// Print one JSON object on stdout instead of a summary.
        #[arg(long)]
        json: bool,
        /// Write the Rerun recording here (default: recordings/<world>-<plant>.rrd).
        #[arg(long, conflicts_with = "no_record")]
        record: Option<PathBuf>,
        /// Do not write a recording.
        #[arg(long)]
        no_record: bool,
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
    /// Run the SCOTS v0.2 benchmarks (vehicle reach-avoid, DC-DC safety) with SCOTS's conventions and with the sound default margin, and compare counts and times with SCOTS's.
    Bench {
        /// Print one JSON object on stdout instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Measure the Rapier arm against the ODE plant over one period and over 10 s; exit 1 if the world's disturbance bound does not cover the per-period mismatch.
    PlantCheck {
        /// The world file (TOML).
        world: PathBuf,
        /// At most this many start cells (evenly strided over the cell ids), each with every input.
        #[arg(long, default_value_t = MismatchParams::default().max_cells)]
        cells: usize,
        /// Print one JSON object on stdout instead of a summary.
        #[arg(long)]
        json: bool,
    },
}

/// The plants `run` can drive.
#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum PlantChoice {
    /// The arm as a Rapier physics simulation (a uniform rod on a revolute joint).
    Rapier,
    /// The arm's ODE (with delays: DDE, method of steps) integrated by RK4 at the world's physics step.
    Ode,
}

impl PlantChoice {
    fn kind(self) -> PlantKind {
        match self {
            PlantChoice::Rapier => PlantKind::Rapier,
            PlantChoice::Ode => PlantKind::Ode,
        }
    }
}

/// The built-in default world of `run`, identical to `worlds/arm-log-fine.toml`.
const DEFAULT_WORLD: &str = include_str!("../worlds/arm-log-fine.toml");
const DEFAULT_WORLD_PATH: &str = "worlds/arm-log-fine.toml";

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
        if let Err(e) = rayon::ThreadPoolBuilder::new().num_threads(threads).build_global() {
            eprintln!("error: cannot start {threads} threads: {e}");
            return ExitCode::from(2);
        }
    }
    match run(cli.command) {
        Ok(code) => code,
        Err(Failure(e)) => {
            // The crate's errors already include their causes; `{e}` prints each once.
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}

fn run(command: Command) -> Result<ExitCode, Failure> {
    match command {
        Command::Abstract { world, json, export } => cmd_abstract(&world, json, export.as_deref()),
        Command::Check { world, samples, json } => cmd_check(&world, samples, json),
        Command::Synth { world, json, export } => cmd_synth(&world, json, export.as_deref()),
        Command::Run { world, plant, json, record, no_record } => {
            let recording = match (no_record, record) {
                (true, _) => Recording::Off,
                (false, Some(path)) => Recording::To(path),
                (false, None) => Recording::Default,
            };
            cmd_run(world.as_deref(), plant, json, recording)
        }
        Command::PlantCheck { world, cells, json } => cmd_plant_check(&world, cells, json),
        Command::Bench { json } => cmd_bench(json),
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
        "grid_cells": world.partition.n_grid_cells(),
        "zoom": zoom_json(&world.partition),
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

/// The zoom-refined grid cells: parent, Lambda delta, M and the number of sub-cells.
fn zoom_json(partition: &Partition) -> serde_json::Value {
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

/// "33 (24 grid cells + 9 zoom cells in 1 refined grid cell)", or just the count without zoom.
fn cells_line(partition: &Partition) -> String {
    let refined = partition.refined();
    if refined.is_empty() {
        return partition.n_cells().to_string();
    }
    let zoom: usize = refined.iter().map(|r| r.n_cells()).sum();
    format!(
        "{} ({} grid cells + {zoom} zoom cells in {} refined grid cell{})",
        partition.n_cells(),
        partition.n_grid_cells() - refined.len(),
        refined.len(),
        if refined.len() == 1 { "" } else { "s" }
    )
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
    let over = Overapproximation::new(&world.partition, dynamics, &world.inputs, &world.abstraction)?;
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
        println!("cells        {}", cells_line(&world.partition));
        println!("inputs       {}", s.inputs);
        println!("transitions  {} ({} bytes stored)", s.transitions, s.store_bytes);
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
        "max_nominal_error": report.max_nominal_error,
        "integration_margin": report.integration_margin,
        "margin_covers_integration": report.margin_covers_integration(),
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
    let over = Overapproximation::new(&world.partition, dynamics, &world.inputs, &world.abstraction)?;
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
            "integration  nominal RK4 error at most {:.2e} against the checker's, margin {:.2e}{}",
            report.max_nominal_error,
            report.integration_margin,
            if report.margin_covers_integration() { "" } else { " (WARNING: the margin does not cover it)" }
        );
        println!("violations   {} (in {} pairs)", report.violations, report.violating_pairs);
        for c in &report.counterexamples {
            let listed: Vec<u32> = c.listed.iter().map(|s| s.0).collect();
            let reason = if c.left_domain {
                "left the domain".to_string()
            } else {
                format!("lies in unlisted cells {:?}", c.missing.iter().map(|s| s.0).collect::<Vec<_>>())
            };
            println!(
                "  cell {} input {} (u = {:?}): x = {:?} -> {:?} {}; listed {:?}",
                c.cell.0, c.input.0, c.u, c.x, c.successor, reason, listed
            );
        }
        if report.violations > report.counterexamples.len() {
            println!("  ... {} more", report.violations - report.counterexamples.len());
        }
    }
    Ok(if report.violations == 0 { ExitCode::SUCCESS } else { ExitCode::from(1) })
}

/// Abstraction and synthesis for a world with a specification.
struct Synthesized<'w> {
    over: Overapproximation<'w>,
    abstraction: Abstraction,
    controller: Controller,
    initial_cell: Option<CellId>,
    initial_winning: bool,
}

fn world_spec(world: &World) -> Result<&WorldSpec, Failure> {
    world.spec.as_ref().ok_or_else(|| {
        anyhow::anyhow!(
            "{}: the world has no [spec] section; `synth` and `run` need one",
            world.file.display()
        )
        .into()
    })
}

fn synthesize(world: &World) -> Result<Synthesized<'_>, Failure> {
    let spec = world_spec(world)?;
    let over =
        Overapproximation::new(&world.partition, world.system.dynamics(), &world.inputs, &world.abstraction)?;
    let abstraction = Abstraction::build(&over)?;
    let controller = Controller::synthesize(&abstraction, &spec.rounded, spec.synthesis);
    let initial_cell = world.partition.cell_of(&spec.initial_state);
    let initial_winning = initial_cell.is_some_and(|c| controller.value(0, c).is_some());
    Ok(Synthesized { over, abstraction, controller, initial_cell, initial_winning })
}

fn synthesis_json(world: &World, s: &Synthesized<'_>) -> serde_json::Value {
    let stats = s.controller.stats();
    json!({
        "kind": stats.kind,
        "guaranteed": stats.guaranteed && world.abstraction.is_sound(),
        "winning_cells": stats.winning_cells,
        "initial_cell": s.initial_cell.map(|c| c.0),
        "initial_winning": s.initial_winning,
        "initial_steps_to_go": s.initial_cell.and_then(|c| s.controller.value(0, c)),
        "modes": stats.modes,
        "winning_per_mode": stats.winning_per_mode,
        "target_cells_per_mode": stats.target_cells_per_mode,
        "iterations": stats.iterations,
        "synth_secs": stats.synth_secs,
    })
}

/// What a controller is, in words that never overstate it.
fn controller_label(world: &World, controller: &Controller) -> String {
    match (controller.kind, world.abstraction.is_sound()) {
        (SynthesisKind::Sound, true) => format!(
            "sound controller (guaranteed by the feedback refinement relation for the {}'s ODE model)",
            world.system.dynamics().name()
        ),
        (SynthesisKind::Sound, false) => "controller on an UNSOUND abstraction (no guarantee)".into(),
        (SynthesisKind::Plan, _) => {
            "paper-like existential PLAN (not a guarantee; validated only by simulation)".into()
        }
    }
}

/// Whether the controller's guarantee carries over to the plant that ran: `holds` on the model
/// it was built from (the delay-free ODE), `conditional` on the Rapier arm when the world's
/// disturbance bound w is meant to cover the mismatch (which `plant-check` measures), `none`
/// otherwise (a plan, an unsound abstraction, delays the abstraction ignores, or w = 0 on Rapier).
fn guarantee_on_plant(
    world: &World,
    controller: &Controller,
    plant: PlantChoice,
) -> (&'static str, &'static str) {
    let guaranteed = controller.kind == SynthesisKind::Sound && world.abstraction.is_sound();
    let covered_by_w = world.abstraction.disturbance.iter().any(|w| *w > 0.0);
    match (guaranteed, world.delays.is_delay_free(), plant) {
        (false, _, _) => ("none", "none: the controller is not a guarantee"),
        (true, false, _) => (
            "none",
            "none: the plant has delays that the delay-free abstraction does not model (an experiment)",
        ),
        (true, true, PlantChoice::Ode) => {
            ("holds", "holds: this plant is the model the abstraction was built from")
        }
        (true, true, PlantChoice::Rapier) if covered_by_w => (
            "conditional",
            "conditional: holds if abstraction.disturbance covers the Rapier arm's mismatch (measure it with plant-check)",
        ),
        (true, true, PlantChoice::Rapier) => (
            "none",
            "none on the Rapier arm: it differs from the ODE by O(dt) and abstraction.disturbance is 0 (see plant-check)",
        ),
    }
}

fn no_controller_message(world: &World, s: &Synthesized<'_>) -> String {
    let spec = world.spec.as_ref().map(|w| w.initial_state.clone()).unwrap_or_default();
    match s.initial_cell {
        None => format!("the initial state {spec:?} lies outside the partition's domain: no controller"),
        Some(c) => format!(
            "no controller exists from the initial state {spec:?} (cell {}, q = {:?}) for the first waypoint {}",
            c.0,
            world.partition.cell(c).q,
            s.controller.stages.first().map_or("-", |st| st.label.as_str())
        ),
    }
}

fn cmd_synth(path: &Path, as_json: bool, export: Option<&Path>) -> Result<ExitCode, Failure> {
    let world = World::load(path)?;
    if let Some(file) = export {
        symbench::output::check_writable(file)?;
    }
    let s = synthesize(&world)?;
    if let Some(file) = export {
        symbench::output::write_atomically(file, |out| {
            s.controller.export_json(out, &s.abstraction, &world.inputs, world.abstraction.is_sound())
        })?;
    }
    if as_json {
        let synthesis = synthesis_json(&world, &s);
        let mut value = json!({
            "world": world.name,
            "abstraction": abstraction_json(&world, &s.abstraction),
        });
        for key in ["winning_cells", "initial_winning", "modes", "synth_secs"] {
            value[key] = synthesis[key].clone();
        }
        value["synthesis"] = synthesis;
        if let Some(file) = export {
            value["export"] = json!(file);
        }
        print_json(&value)?;
    } else {
        let stats = s.controller.stats();
        println!("world        {} ({})", world.name, soundness_label(&world));
        println!(
            "abstraction  {} cells, {} inputs, {} transitions",
            s.abstraction.n_cells(),
            s.abstraction.n_inputs(),
            s.abstraction.n_transitions()
        );
        println!("synthesis    {}", controller_label(&world, &s.controller));
        println!("modes        {} (winning cells per mode {:?})", stats.modes, stats.winning_per_mode);
        println!("time         {:.4} s", stats.synth_secs);
        if s.initial_winning && s.controller.safety {
            println!("initial      winning: the controller keeps the state in the safe set forever");
        } else if s.initial_winning {
            let v = s.initial_cell.and_then(|c| s.controller.value(0, c)).unwrap_or(0);
            println!("initial      winning, {v} steps to the first waypoint");
        } else {
            println!("initial      {}", no_controller_message(&world, &s));
        }
    }
    Ok(if s.initial_winning { ExitCode::SUCCESS } else { ExitCode::from(1) })
}

/// A SCOTS v0.2 benchmark and the figures `BENCHMARKS.md` gives for SCOTS on a machine of this
/// project (sparse store, g++ -O3, one thread).
struct Benchmark {
    /// The shipped world file, and its text built in.
    path: &'static str,
    text: &'static str,
    cells: usize,
    inputs: usize,
    /// Transitions from cells outside the obstacles (SCOTS gives obstacle cells none).
    transitions: usize,
    winning: usize,
    abstraction_secs: f64,
    synthesis_secs: f64,
}

const BENCHMARKS: [Benchmark; 2] = [
    Benchmark {
        path: "worlds/scots-dcdc.toml",
        text: include_str!("../worlds/scots-dcdc.toml"),
        cells: 639_200,
        inputs: 2,
        transitions: 3_782_927,
        winning: 593_089,
        abstraction_secs: 0.27,
        synthesis_secs: 0.006,
    },
    Benchmark {
        path: "worlds/scots-vehicle.toml",
        text: include_str!("../worlds/scots-vehicle.toml"),
        cells: 91_035,
        inputs: 49,
        transitions: 35_772_302,
        winning: 48_018,
        abstraction_secs: 2.62,
        synthesis_secs: 0.23,
    },
];

/// The integration margin of the bench's sound variant: the default of world files.
const SOUND_MARGIN: f64 = symbench::world::DEFAULT_INTEGRATION_MARGIN;

fn cmd_bench(as_json: bool) -> Result<ExitCode, Failure> {
    let mut rows = Vec::new();
    for b in &BENCHMARKS {
        let shipped = World::parse(b.text, Path::new(b.path))?;
        let mut sound = shipped.clone();
        sound.abstraction.integration_margin = SOUND_MARGIN;
        for (variant, world) in [("scots", &shipped), ("sound", &sound)] {
            let s = synthesize(world)?;
            // SCOTS stores no transitions for obstacle cells; count the others.
            let spec = &world_spec(world)?.spec;
            let mut obstacle = vec![false; world.partition.n_cells()];
            for o in &spec.obstacles {
                for (a, m) in obstacle.iter_mut().zip(symbench::spec::cells_meeting(&world.partition, o)) {
                    *a |= m;
                }
            }
            let transitions: usize = world
                .partition
                .cell_ids()
                .filter(|c| !obstacle[c.index()])
                .map(|c| world.inputs.input_ids().map(|u| s.abstraction.post(c, u).len()).sum::<usize>())
                .sum();
            let a = s.abstraction.stats();
            let synthesis = s.controller.stats();
            rows.push(json!({
                "benchmark": world.name,
                "variant": variant,
                "integration_margin": world.abstraction.integration_margin,
                "cells": a.cells,
                "inputs": a.inputs,
                "transitions": transitions,
                "transitions_with_obstacle_cells": a.transitions,
                "winning_cells": synthesis.winning_cells,
                "build_secs": a.build_secs,
                "synth_secs": synthesis.synth_secs,
                "threads": a.threads,
                "store_bytes_per_transition": a.store_bytes as f64 / a.transitions.max(1) as f64,
                "equal_to_scots": {
                    "cells": a.cells == b.cells,
                    "inputs": a.inputs == b.inputs,
                    "transitions": transitions == b.transitions,
                    "winning_cells": synthesis.winning_cells == b.winning,
                },
                "scots": {
                    "cells": b.cells,
                    "inputs": b.inputs,
                    "transitions": b.transitions,
                    "winning_cells": b.winning,
                    "abstraction_secs": b.abstraction_secs,
                    "synthesis_secs": b.synthesis_secs,
                },
            }));
        }
    }
    if as_json {
        print_json(&json!({ "benchmarks": rows, "sound_margin": SOUND_MARGIN }))?;
        return Ok(ExitCode::SUCCESS);
    }
    let int = |v: &serde_json::Value| v.as_u64().unwrap_or(0);
    let num = |v: &serde_json::Value| v.as_f64().unwrap_or(f64::NAN);
    println!(
        "{:<14} {:<6} {:>8} {:>6} {:>11} {:>8} {:>8} {:>8} {:>7} {:>6}",
        "benchmark",
        "margin",
        "cells",
        "inputs",
        "transitions",
        "winning",
        "build s",
        "synth s",
        "threads",
        "B/tr"
    );
    for r in &rows {
        println!(
            "{:<14} {:<6} {:>8} {:>6} {:>11} {:>8} {:>8.3} {:>8.4} {:>7} {:>6.1}",
            r["benchmark"].as_str().unwrap_or(""),
            r["variant"].as_str().unwrap_or(""),
            int(&r["cells"]),
            int(&r["inputs"]),
            int(&r["transitions"]),
            int(&r["winning_cells"]),
            num(&r["build_secs"]),
            num(&r["synth_secs"]),
            int(&r["threads"]),
            num(&r["store_bytes_per_transition"]),
        );
        if r["variant"] == "scots" {
            let sc = &r["scots"];
            let differ: Vec<&str> = ["cells", "inputs", "transitions", "winning_cells"]
                .into_iter()
                .filter(|k| r["equal_to_scots"][*k] != true)
                .collect();
            println!(
                "{:<14} {:<6} {:>8} {:>6} {:>11} {:>8} {:>8.3} {:>8.4} {:>7}  {}",
                "  SCOTS v0.2",
                "",
                int(&sc["cells"]),
                int(&sc["inputs"]),
                int(&sc["transitions"]),
                int(&sc["winning_cells"]),
                num(&sc["abstraction_secs"]),
                num(&sc["synthesis_secs"]),
                1,
                if differ.is_empty() {
                    "all counts equal".to_string()
                } else {
                    format!("differ: {}", differ.join(", "))
                }
            );
        }
    }
    println!(
        "margin: scots = the world's integration_margin, SCOTS's 2 z (it does not cover RK4's own error); sound = {SOUND_MARGIN:e}, the default"
    );
    println!(
        "transitions: from cells outside the obstacles (SCOTS stores none for obstacle cells); B/tr: store bytes per transition"
    );
    Ok(ExitCode::SUCCESS)
}

/// Where `run` writes its recording.
enum Recording {
    /// `recordings/<world>-<plant>.rrd` (the folder is created if missing).
    Default,
    /// A path the user chose.
    To(PathBuf),
    /// No recording.
    Off,
}

fn cmd_run(
    path: Option<&Path>,
    plant_choice: PlantChoice,
    as_json: bool,
    recording: Recording,
) -> Result<ExitCode, Failure> {
    let world = match path {
        Some(p) => World::load(p)?,
        None => World::parse(DEFAULT_WORLD, Path::new(DEFAULT_WORLD_PATH))?,
    };
    // A system without a plant, or bad physical parameters, fail before the abstraction is built.
    world.arm()?;
    if plant_choice == PlantChoice::Rapier {
        world.rod()?;
    }
    let record_path = match recording {
        Recording::Off => None,
        Recording::To(p) => Some(p),
        Recording::Default => {
            let p = symbench::record::default_path(&world.name, plant_choice.kind().name());
            if let Some(dir) = p.parent() {
                std::fs::create_dir_all(dir)
                    .map_err(|source| symbench::Error::Write { file: p.clone(), source })?;
            }
            Some(p)
        }
    };
    // An unwritable recording path fails before any computation and leaves nothing behind.
    if let Some(p) = &record_path {
        symbench::output::check_writable(p)?;
    }
    let s = synthesize(&world)?;
    let mut plant = world.plant(plant_choice.kind())?;
    let parts = Loop {
        partition: &world.partition,
        state_set: &world.state_set,
        abstraction: &s.abstraction,
        inputs: &world.inputs,
        controller: &s.controller,
    };
    let params =
        SimParams { tau_secs: world.abstraction.tau_secs, horizon_secs: world.simulation.horizon_secs };
    let trace = symbench::sim::run(&parts, plant.as_mut(), &params)?;
    let recorded = match &record_path {
        Some(p) => {
            let input = RecordingInput {
                world_name: &world.name,
                state_set: &world.state_set,
                over: &s.over,
                abstraction: &s.abstraction,
                controller: &s.controller,
                sound_abstraction: world.abstraction.is_sound(),
                trace: &trace,
                arm_length_m: world.rod().map_or(1.0, |rod| rod.length_m),
                max_cells_drawn: symbench::record::MAX_CELLS_DRAWN,
                guarantee_on_plant: guarantee_on_plant(&world, &s.controller, plant_choice).1,
            };
            Some(symbench::record::record(p, &input)?)
        }
        None => None,
    };
    let waypoints_reached =
        trace.events.iter().filter(|e| matches!(e.kind, EventKind::WaypointReached { .. })).count();
    let max_input_difference = trace
        .samples
        .iter()
        .flat_map(|s| s.u_applied.iter().zip(&s.u_commanded).map(|(a, c)| (a - c).abs()))
        .fold(0.0, f64::max);
    if as_json {
        let value = json!({
            "world": world.name,
            "sound_abstraction": world.abstraction.is_sound(),
            "abstraction": abstraction_json(&world, &s.abstraction),
            "synthesis": synthesis_json(&world, &s),
            "simulation": {
                "plant": trace.plant,
                "spec_met": trace.spec_met(),
                "completion_secs": trace.completion_secs,
                "steps": trace.steps.len().saturating_sub(1),
                "cells_visited": trace.cells_visited(),
                "waypoints_reached": waypoints_reached,
                "waypoints": s.controller.n_modes(),
                "cycles": trace.cycles,
                "outcome": trace.outcome.name(),
                "final_state": trace.steps.last().map(|st| st.x.clone()),
                "dt_secs": world.simulation.dt_secs,
                "delays": delays_json(&world.delays),
                "guarantee_on_plant": guarantee_on_plant(&world, &s.controller, plant_choice).0,
                "max_input_difference": max_input_difference,
            },
            "recording": recorded.as_ref().map(|r| r.path.clone()),
            "recording_bytes": recorded.as_ref().map(|r| r.bytes),
            "recording_secs": recorded.as_ref().map(|r| r.write_secs),
        });
        print_json(&value)?;
    } else {
        println!("world        {} ({})", world.name, soundness_label(&world));
        println!(
            "abstraction  {} cells, {} inputs, {} transitions, built in {:.3} s",
            s.abstraction.n_cells(),
            s.abstraction.n_inputs(),
            s.abstraction.n_transitions(),
            s.abstraction.stats().build_secs
        );
        println!(
            "synthesis    {}, {} modes, {:.4} s",
            controller_label(&world, &s.controller),
            s.controller.n_modes(),
            s.controller.synth_secs
        );
        if !s.initial_winning {
            println!("initial      {}", no_controller_message(&world, &s));
        }
        println!("plant        {}", plant_label(&world, trace.plant));
        println!("delays       {}", delays_label(&world.delays));
        println!("guarantee    {}", guarantee_on_plant(&world, &s.controller, plant_choice).1);
        if !world.delays.is_delay_free() {
            println!(
                "input        the applied input lags the commanded one by r; largest difference {max_input_difference}"
            );
        }
        if s.controller.repeat {
            println!(
                "waypoints    {} visits, {} full cycles of {} waypoints",
                waypoints_reached,
                trace.cycles,
                s.controller.n_modes()
            );
            if let Some(t) = trace.completion_secs {
                println!("last cycle   completed at {t:.1} s");
            }
        } else {
            println!("waypoints    {} of {} reached", waypoints_reached, s.controller.n_modes());
            match trace.completion_secs {
                Some(t) if trace.spec_met() => println!(
                    "completed    in {t:.1} s ({} sampling periods)",
                    (t / world.abstraction.tau_secs).round()
                ),
                _ => {}
            }
        }
        println!("cells        {} distinct cells visited", trace.cells_visited());
        println!("outcome      {} after {} steps", trace.outcome.name(), trace.steps.len().saturating_sub(1));
        match &recorded {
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
    Ok(if trace.spec_met() { ExitCode::SUCCESS } else { ExitCode::from(1) })
}

/// A vector of small figures, such as deviations, in scientific notation.
fn sci(v: &[f64]) -> String {
    let parts: Vec<String> = v.iter().map(|x| format!("{x:.2e}")).collect();
    format!("[{}]", parts.join(", "))
}

/// A vector of states, inputs or times: three decimals, or scientific notation when that would
/// hide the value (a diverging run).
fn fixed(v: &[f64]) -> String {
    let parts: Vec<String> =
        v.iter().map(|x| if x.abs() < 1e4 { format!("{x:.3}") } else { format!("{x:.2e}") }).collect();
    format!("[{}]", parts.join(", "))
}

fn delays_json(delays: &Delays) -> serde_json::Value {
    json!({
        "input_delay_secs": delays.input_delay_secs,
        "delayed_gain": delays.delayed_gain,
        "state_delay_secs": delays.state_delay_secs,
    })
}

fn delays_label(delays: &Delays) -> String {
    if delays.is_delay_free() {
        "none (eq. (18)-(19))".to_string()
    } else {
        format!(
            "eq. (21): input delay r = {} s, delayed term {} x2(t - {} s)",
            delays.input_delay_secs, delays.delayed_gain, delays.state_delay_secs
        )
    }
}

fn plant_label(world: &World, plant: &str) -> String {
    match (plant, world.rod()) {
        ("rapier", Ok(rod)) => format!(
            "rapier (uniform rod L = {:.3} m, {} kg, I_pivot = {:.3} kg m^2, damping motor b = {:.3} N m s, {} solver iterations, dt = {} s)",
            rod.length_m,
            rod.mass_kg,
            rod.inertia_pivot_kg_m2,
            rod.damping_n_m_s,
            world.physics.solver_iterations,
            world.simulation.dt_secs
        ),
        _ => format!("{plant} (RK4, dt = {} s)", world.simulation.dt_secs),
    }
}

fn mismatch_json(world: &World, report: &MismatchReport) -> Result<serde_json::Value, Failure> {
    let mut value = json!({
        "world": world.name,
        "plants": ["rapier", "ode"],
        "dt_secs": world.simulation.dt_secs,
        "tau_secs": world.abstraction.tau_secs,
        "delays": delays_json(&world.delays),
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

fn cmd_plant_check(path: &Path, cells: usize, as_json: bool) -> Result<ExitCode, Failure> {
    let world = World::load(path)?;
    world.rod()?;
    let arm = world.arm()?;
    let initial_state =
        world.spec.as_ref().map_or_else(|| world.state_set.centre(), |s| s.initial_state.clone());
    let setup = MismatchSetup {
        arm,
        physics: &world.physics,
        delays: &world.delays,
        partition: &world.partition,
        inputs: &world.inputs,
        dt_secs: world.simulation.dt_secs,
        tau_secs: world.abstraction.tau_secs,
        disturbance: &world.abstraction.disturbance,
        initial_state: &initial_state,
    };
    let params = MismatchParams { max_cells: cells, ..MismatchParams::default() };
    let report = plant_check(&setup, &params)?;
    if as_json {
        print_json(&mismatch_json(&world, &report)?)?;
    } else {
        let p = &report.period;
        let h = &report.horizon;
        println!("world        {}", world.name);
        println!("plants       {} against ode (RK4)", plant_label(&world, "rapier"));
        println!("delays       {}", delays_label(&world.delays));
        println!(
            "one period   {} cells x {} inputs = {} runs of tau = {} s from cell centres",
            p.n_cells, p.n_inputs, p.n_runs, world.abstraction.tau_secs
        );
        println!(
            "  deviation  {} (largest |x_rapier - x_ode| per component over the period; rad, rad/s)",
            sci(&p.max_deviation)
        );
        println!(
            "  w covers   {} (integral of e^(L_M s) w over [0, tau], w = {:?})",
            sci(&p.bound),
            world.abstraction.disturbance
        );
        for i in 0..p.max_deviation.len() {
            println!(
                "  worst x{}   from {} with u = {}",
                i + 1,
                fixed(&p.worst_start[i]),
                fixed(&p.worst_input[i])
            );
        }
        println!(
            "long run     {} s from {}, {} seeded inputs of the alphabet, each held for tau",
            h.horizon_secs,
            fixed(&h.initial_state),
            h.n_periods
        );
        println!(
            "  deviation  {} at t = {} s (largest |x| of the run {})",
            sci(&h.max_deviation),
            fixed(&h.at_secs),
            fixed(&h.max_abs_state)
        );
        println!("time         {:.2} s", report.check_secs);
        if report.covered() {
            println!("covered      yes: the disturbance bound covers the measured per-period mismatch");
        } else {
            println!(
                "WARNING: abstraction.disturbance = {:?} does not cover the measured per-period mismatch; abstraction.disturbance = {} would",
                world.abstraction.disturbance,
                sci(&p.suggested_disturbance)
            );
        }
    }
    Ok(if report.covered() { ExitCode::SUCCESS } else { ExitCode::from(1) })
}
