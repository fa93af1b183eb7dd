//! The `symbench` command line: parse the arguments, set the worker threads, watch for SIGINT
//! and SIGTERM, dispatch to one command of [`cli`], and map its result to an exit code that
//! carries meaning: 0 success, 1 ran but failed (violations, specification not met), 2 error,
//! 130 (SIGINT) or 143 (SIGTERM) interrupted. All computation lives in the library.

mod cli;

use std::process::ExitCode;

use clap::Parser;

use cli::{Cli, Command, Failure};
use symbench::job::run::Recording;

fn main() -> ExitCode {
    let cli = Cli::parse();
    cli::signals::install();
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
    if let Some(mb) = cli.memory_budget {
        symbench::budget::set_bytes(mb.saturating_mul(1 << 20));
    }
    cli::progress::install(cli.command.machine_output());
    let result = dispatch(cli.command);
    if symbench::interrupt::requested() {
        return interrupted(result);
    }
    match result {
        Ok(code) => code,
        Err(Failure(e)) => {
            // The crate's errors already include their causes; `{e}` prints each once.
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}

/// The exit code of a command that a signal asked to stop, whatever it returned: the command
/// has printed what it did; a stage stopped before it had a result is named here.
fn interrupted(result: cli::Outcome) -> ExitCode {
    let signal = cli::signals::name();
    match result {
        Err(Failure(e)) => match e.downcast_ref::<symbench::Error>() {
            Some(symbench::Error::Interrupted { stage }) => {
                eprintln!(
                    "interrupted by {signal} during {stage}: stopped before it had a result; nothing partial was written"
                )
            }
            _ => eprintln!("error (after {signal}): {e}"),
        },
        Ok(_) => eprintln!("interrupted by {signal}: stopped early; the output above is what was done"),
    }
    cli::signals::exit_code()
}

fn dispatch(command: Command) -> cli::Outcome {
    match command {
        Command::Abstract { world, json, export } => cli::abstraction::run(&world, json, export.as_deref()),
        Command::Check { world, samples, json } => cli::check::run(&world, samples, json),
        Command::Synth { world, json, export } => cli::synth::run(&world, json, export.as_deref()),
        Command::Run { world, plant, json, record, no_record, controller } => {
            let recording = match (no_record, record) {
                (true, _) => Recording::Off,
                (false, Some(path)) => Recording::To(path),
                (false, None) => Recording::Default,
            };
            cli::run::run(world.as_deref(), plant, json, recording, controller.as_deref())
        }
        Command::PlantCheck { world, cells, json } => cli::plant_check::run(&world, cells, json),
        Command::Bench { json, repeat } => cli::bench::run(json, usize::from(repeat)),
        Command::Compare(args) if !args.merge.is_empty() => cli::compare::merge::run(&args.merge),
        Command::Compare(args) => cli::compare::run(args),
        Command::Figures { out, json } => cli::figures::run(&out, json),
        Command::Verify { files, json } => cli::verify::run(&files, json),
    }
}
