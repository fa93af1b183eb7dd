//! The command line: clap's argument types, one module per command (each parses nothing, calls
//! one job of the library and formats what it returns) and the formatting they share. The only
//! place that imports clap and the only place that prints.

pub mod abstraction;
pub mod bench;
pub mod check;
pub mod compare;
pub mod figures;
pub mod format;
pub mod plant_check;
pub mod progress;
pub mod run;
pub mod signals;
pub mod synth;
pub mod verify;

use std::io::Write;
use std::path::PathBuf;

use clap::{Parser, Subcommand};

use symbench::plant::PlantKind;
use symbench::plant::mismatch::MismatchParams;

#[derive(Parser)]
#[command(
    name = "symbench",
    version,
    about = "Simulation-in-the-loop testbench for symbolic controllers (feedback refinement relations, logarithmic and zoom quantizers)"
)]
pub struct Cli {
    /// Worker threads for the parallel build (default: all cores).
    #[arg(long, global = true)]
    pub threads: Option<usize>,
    /// Refuse models whose estimated memory exceeds this many MB (default: half of physical memory).
    #[arg(long, global = true, value_name = "MB")]
    pub memory_budget: Option<u64>,
    /// The command.
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand)]
pub enum Command {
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
        /// The world file (TOML); without it, the built-in default world (worlds/arm-log-fine-time-delay.toml).
        world: Option<PathBuf>,
        /// The plant to run the controller on (default: rapier for the arm, ode for other systems).
        #[arg(long, value_enum)]
        plant: Option<PlantChoice>,
        /// Print one JSON object on stdout instead of a summary.
        #[arg(long)]
        json: bool,
        /// Write the Rerun recording here (default: recordings/<world>-<plant>.rrd).
        #[arg(long, conflicts_with = "no_record")]
        record: Option<PathBuf>,
        /// Do not write a recording.
        #[arg(long)]
        no_record: bool,
        /// Run this exported controller (`synth --export`) instead of synthesizing one; it must have been exported for the same world.
        #[arg(long)]
        controller: Option<PathBuf>,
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
        /// Run every build, synthesis and cost floor this many times and report the fastest of each (1 to 100).
        #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u16).range(1..=100))]
        repeat: u16,
    },
    /// Compare worlds, and sweeps of world keys, through abstraction, synthesis and the closed loop: one row per variant.
    Compare(compare::Args),
    /// Regenerate the paper's figures (Figs. 2-8) and a comparison of quantizers from the tool's own runs, as SVG and PNG files in a folder.
    Figures {
        /// The folder to write into (created if missing).
        #[arg(long)]
        out: PathBuf,
        /// Print one JSON object on stdout instead of a list of files.
        #[arg(long)]
        json: bool,
    },
    /// Verify exported abstractions and controllers: format, version and checksum; exit 2 if any file fails.
    Verify {
        /// Export files (`abstract --export`, `synth --export`).
        #[arg(required = true)]
        files: Vec<PathBuf>,
        /// Print one JSON object on stdout instead of one line per file.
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
pub enum PlantChoice {
    /// The arm as a Rapier physics simulation (a uniform rod on a revolute joint).
    Rapier,
    /// The system's ODE (with delays: DDE, method of steps) integrated by RK4 at the world's physics step.
    Ode,
}

impl PlantChoice {
    /// The plant this choice names.
    pub fn kind(self) -> PlantKind {
        match self {
            PlantChoice::Rapier => PlantKind::Rapier,
            PlantChoice::Ode => PlantKind::Ode,
        }
    }
}

impl Command {
    /// Whether the command prints machine-readable output (JSON or CSV), which progress bars
    /// must not disturb.
    pub fn machine_output(&self) -> bool {
        match self {
            Command::Abstract { json, .. }
            | Command::Synth { json, .. }
            | Command::Run { json, .. }
            | Command::Check { json, .. }
            | Command::Bench { json, .. }
            | Command::PlantCheck { json, .. } => *json,
            Command::Compare(args) => args.json || args.csv,
            Command::Figures { json, .. } | Command::Verify { json, .. } => *json,
        }
    }
}

/// An error to be reported with exit code 2.
pub struct Failure(pub anyhow::Error);

impl<E: Into<anyhow::Error>> From<E> for Failure {
    fn from(e: E) -> Self {
        Failure(e.into())
    }
}

/// What a command returns: its exit code, or a failure (exit 2).
pub type Outcome = Result<std::process::ExitCode, Failure>;

/// Prints one JSON object on stdout.
pub fn print_json(value: &serde_json::Value) -> Result<(), Failure> {
    let mut out = std::io::stdout().lock();
    serde_json::to_writer(&mut out, value)?;
    writeln!(out)?;
    Ok(())
}

/// Exit 0 if `ok`, else 1 (the command ran but failed).
pub fn exit_code(ok: bool) -> std::process::ExitCode {
    if ok { std::process::ExitCode::SUCCESS } else { std::process::ExitCode::from(1) }
}
