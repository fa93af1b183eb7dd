//! `symbench compare`: several worlds and sweeps of world keys, one row per variant, as an
//! aligned table (`table.rs`), JSON or CSV (`csv.rs`); `--shard I/N` runs a slice of the sweep
//! and `--merge` (`merge.rs`) joins the slices' outputs.

mod csv;
mod json_spans;
pub mod merge;
mod table;

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use serde_json::json;

use symbench::job::compare::{CompareParams, Compared, Shard, compare, default_plant, variants};
use symbench::job::run::{DEFAULT_WORLD, DEFAULT_WORLD_PATH};
use symbench::world::parse_sweep;

use crate::cli::{Failure, Outcome, PlantChoice, print_json};

/// What `compare` was asked: the command's arguments.
#[derive(clap::Args)]
pub struct Args {
    /// World files (TOML); without any, the built-in default world.
    #[arg(conflicts_with = "merge")]
    pub worlds: Vec<PathBuf>,
    /// Sweep a world key: `--set state.quantizer.eta=0.03,0.05` (repeatable; several give their product).
    #[arg(long = "set", value_name = "KEY=V1,V2,...", conflicts_with = "merge")]
    pub sets: Vec<String>,
    /// The plant every variant runs on (default: rapier when every world is the arm, else ode).
    #[arg(long, value_enum)]
    pub plant: Option<PlantChoice>,
    /// Also run `check` on every variant (its violations become a column).
    #[arg(long)]
    pub check: bool,
    /// Print one JSON object with the rows (every field).
    #[arg(long, conflicts_with_all = ["csv", "merge"])]
    pub json: bool,
    /// Print the rows as CSV (every field).
    #[arg(long, conflicts_with = "merge")]
    pub csv: bool,
    /// The table's columns, by their JSON names (default: variant,states,transitions,build_secs,synth_secs,winning_share,outcome,guarantee_on_plant).
    #[arg(long, value_delimiter = ',', conflicts_with_all = ["json", "csv", "merge"])]
    pub columns: Vec<String>,
    /// Write one recording per variant into this folder (one application id, recording ids named after the variants).
    #[arg(long, conflicts_with = "merge")]
    pub record: Option<PathBuf>,
    /// Variants in progress at once (the worker threads are shared out among them).
    #[arg(long, default_value_t = 2)]
    pub parallel: usize,
    /// Run only the I-th of N disjoint slices of the variants (every N-th from the I-th), for other machines; `compare --merge` joins them.
    #[arg(long, value_name = "I/N", conflicts_with = "merge")]
    pub shard: Option<String>,
    /// Join the JSON (or CSV) outputs of every `--shard I/N` of one sweep into the unsharded sweep's output, in its format.
    #[arg(long, value_name = "FILE", num_args = 1.., conflicts_with_all = ["plant", "check", "parallel"])]
    pub merge: Vec<PathBuf>,
}

/// Runs the command.
pub fn run(args: Args) -> Outcome {
    let shard = args.shard.as_deref().map(Shard::parse).transpose()?.unwrap_or(Shard::WHOLE);
    table::validate(&args.columns)?;
    let worlds: Vec<(PathBuf, String)> = if args.worlds.is_empty() {
        vec![(PathBuf::from(DEFAULT_WORLD_PATH), DEFAULT_WORLD.to_string())]
    } else {
        args.worlds.iter().map(|p| read(p)).collect::<Result<_, Failure>>()?
    };
    let sweeps = args.sets.iter().map(|s| parse_sweep(s)).collect::<Result<Vec<_>, _>>()?;
    let params = CompareParams {
        plant: args.plant.map_or_else(|| default_plant(&worlds), PlantChoice::kind),
        check: args.check,
        record_dir: args.record,
        parallel: args.parallel,
        shard,
    };
    let variants = variants(&worlds, &sweeps);
    let compared = compare(&variants, &params)?;
    let interrupted = symbench::interrupt::requested();
    let asked = params.shard.positions(variants.len()).count();
    if args.json {
        print_json(&json_of(&compared, params.plant.name(), interrupted.then_some(asked)))?;
    } else if args.csv {
        println!("{}", csv::HEADER);
        for r in &compared.rows {
            println!("{}", csv::line(r, &compared.sweep));
        }
    } else {
        let keys: Vec<String> = sweeps.iter().map(|(k, _)| k.clone()).collect();
        table::print(&compared, params.plant.name(), &args.columns, args.check, &keys);
        if shard != Shard::WHOLE {
            println!("shard {shard} of sweep {} ({} variants)", compared.sweep.id, compared.sweep.variants);
        }
    }
    if interrupted {
        // On stderr, so that the CSV and the JSON stay what they are.
        eprintln!(
            "interrupted by {}: {} of {} variants have a row",
            crate::cli::signals::name(),
            compared.rows.len(),
            asked
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// The JSON object: the plant, the sweep and slice, the rows; `interrupted` and how many
/// variants the slice asked for when a signal stopped it.
fn json_of(compared: &Compared, plant: &str, interrupted_of: Option<usize>) -> serde_json::Value {
    let mut value = json!({ "plant": plant, "sweep": compared.sweep, "rows": compared.rows });
    if let Some(asked) = interrupted_of {
        value["interrupted"] = json!(true);
        value["variants"] = json!(asked);
    }
    value
}

fn read(path: &Path) -> Result<(PathBuf, String), Failure> {
    let text = std::fs::read_to_string(path)
        .map_err(|source| symbench::Error::ReadWorld { file: path.to_path_buf(), source })?;
    Ok((path.to_path_buf(), text))
}
