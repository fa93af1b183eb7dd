//! `symbench compare`: several worlds and sweeps of world keys, one row per variant, as an
//! aligned table, JSON or CSV.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use serde_json::json;

use symbench::job::compare::{CompareParams, CompareRow, compare, variants};
use symbench::job::run::{DEFAULT_WORLD, DEFAULT_WORLD_PATH};
use symbench::world::parse_sweep;

use crate::cli::{Failure, Outcome, PlantChoice, print_json};

/// What `compare` was asked.
pub struct Args {
    /// The world files (none: the built-in default world).
    pub worlds: Vec<PathBuf>,
    /// `key=v1,v2,...` sweeps.
    pub sets: Vec<String>,
    /// The plant.
    pub plant: PlantChoice,
    /// Whether to run `check` too.
    pub check: bool,
    /// Print JSON.
    pub json: bool,
    /// Print CSV.
    pub csv: bool,
    /// One recording per variant in this folder.
    pub record: Option<PathBuf>,
    /// Variants in progress at once.
    pub parallel: usize,
}

/// Runs the command.
pub fn run(args: Args) -> Outcome {
    let worlds: Vec<(PathBuf, String)> = if args.worlds.is_empty() {
        vec![(PathBuf::from(DEFAULT_WORLD_PATH), DEFAULT_WORLD.to_string())]
    } else {
        args.worlds.iter().map(|p| read(p)).collect::<Result<_, Failure>>()?
    };
    let sweeps = args.sets.iter().map(|s| parse_sweep(s)).collect::<Result<Vec<_>, _>>()?;
    let params = CompareParams {
        plant: args.plant.kind(),
        check: args.check,
        record_dir: args.record,
        parallel: args.parallel,
    };
    let variants = variants(&worlds, &sweeps);
    let rows = compare(&variants, &params)?;
    let interrupted = symbench::interrupt::requested();
    if args.json {
        let mut value = json!({ "plant": params.plant.name(), "rows": rows });
        if interrupted {
            value["interrupted"] = json!(true);
            value["variants"] = json!(variants.len());
        }
        print_json(&value)?;
    } else if args.csv {
        print_csv(&rows);
    } else {
        print_table(&rows, args.check);
    }
    if interrupted {
        // On stderr, so that the CSV and the JSON stay what they are.
        eprintln!(
            "interrupted by {}: {} of {} variants have a row",
            crate::cli::signals::name(),
            rows.len(),
            variants.len()
        );
    }
    Ok(ExitCode::SUCCESS)
}

fn read(path: &Path) -> Result<(PathBuf, String), Failure> {
    let text = std::fs::read_to_string(path)
        .map_err(|source| symbench::Error::ReadWorld { file: path.to_path_buf(), source })?;
    Ok((path.to_path_buf(), text))
}

/// The cells of one row, in the table's column order.
fn cells(r: &CompareRow, with_check: bool) -> Vec<String> {
    let mut v = vec![
        r.variant.clone(),
        r.quantizer.clone(),
        r.cells.to_string(),
        r.states.to_string(),
        r.inputs.to_string(),
        r.transitions.to_string(),
        format!("{:.2}", r.mean_successors),
        r.self_loops.to_string(),
        format!("{:.3}", r.build_secs),
        format!("{:.3}", r.synth_secs),
        format!("{} ({:.0}%)", r.winning, 100.0 * r.winning_share),
        if r.initial_winning { "yes" } else { "no" }.to_string(),
        if r.spec_met { "met".to_string() } else { r.outcome.to_string() },
        r.completion_secs.map_or("-".into(), |t| format!("{t:.1}")),
        r.cells_visited.to_string(),
        r.guarantee_on_plant.to_string(),
    ];
    if with_check {
        v.push(r.check_violations.map_or("-".into(), |n| n.to_string()));
    }
    v
}

const HEADER: [&str; 17] = [
    "variant",
    "quantizer",
    "cells",
    "states",
    "inputs",
    "transitions",
    "succ/pair",
    "self-loops",
    "build s",
    "synth s",
    "winning (of X)",
    "init",
    "S",
    "completion s",
    "visited",
    "guarantee",
    "violations",
];

fn print_table(rows: &[CompareRow], with_check: bool) {
    let n = if with_check { HEADER.len() } else { HEADER.len() - 1 };
    let table: Vec<Vec<String>> = std::iter::once(HEADER[..n].iter().map(|h| h.to_string()).collect())
        .chain(rows.iter().map(|r| cells(r, with_check)))
        .collect();
    let widths: Vec<usize> =
        (0..n).map(|c| table.iter().map(|row| row[c].chars().count()).max().unwrap_or(0)).collect();
    for row in &table {
        let line: Vec<String> = row
            .iter()
            .zip(&widths)
            .enumerate()
            .map(|(c, (cell, w))| if c < 2 { format!("{cell:<w$}") } else { format!("{cell:>w$}") })
            .collect();
        println!("{}", line.join("  ").trim_end());
    }
}

/// A CSV field, quoted when it holds a comma, a quote or a newline.
fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) { format!("\"{}\"", s.replace('"', "\"\"")) } else { s.to_string() }
}

fn print_csv(rows: &[CompareRow]) {
    println!(
        "variant,model,quantizer,cells,states,inputs,transitions,mean_successors,self_loops,build_secs,synth_secs,winning,winning_share,initial_winning,spec_met,outcome,completion_secs,cells_visited,guarantee_on_plant,check_violations"
    );
    for r in rows {
        let fields = [
            csv_field(&r.variant),
            r.model.to_string(),
            csv_field(&r.quantizer),
            r.cells.to_string(),
            r.states.to_string(),
            r.inputs.to_string(),
            r.transitions.to_string(),
            r.mean_successors.to_string(),
            r.self_loops.to_string(),
            r.build_secs.to_string(),
            r.synth_secs.to_string(),
            r.winning.to_string(),
            r.winning_share.to_string(),
            r.initial_winning.to_string(),
            r.spec_met.to_string(),
            r.outcome.to_string(),
            r.completion_secs.map_or(String::new(), |t| t.to_string()),
            r.cells_visited.to_string(),
            r.guarantee_on_plant.to_string(),
            r.check_violations.map_or(String::new(), |n| n.to_string()),
        ];
        println!("{}", fields.join(","));
    }
}
