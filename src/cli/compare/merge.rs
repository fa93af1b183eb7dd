//! `compare --merge FILE...`: reads the JSON or CSV outputs of the slices of one sweep
//! (`compare --shard I/N`), lets the library check that they are every slice of one sweep, and
//! prints the unsharded sweep's output in the slices' format: the same rows in the same order,
//! its shard `1/1`. Rows are copied as the slices wrote them, byte for byte (`json_spans.rs`
//! finds them in the JSON text): parsing and printing again could change a float's last digit.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use serde_json::Value;
use symbench::job::compare::shard::{ShardOutput, merge};
use symbench::job::compare::{Shard, Sweep};

use super::csv;
use super::json_spans::{array_elements, member};
use crate::cli::{Failure, Outcome};

/// A slice's output, read back.
enum Read {
    Json { plant: String, output: ShardOutput<String> },
    Csv(ShardOutput<String>),
}

/// Runs `compare --merge`.
pub fn run(files: &[PathBuf]) -> Outcome {
    let mut json_parts = Vec::new();
    let mut csv_parts = Vec::new();
    let mut plant = String::from("null");
    for file in files {
        match read(file)? {
            Read::Json { plant: p, output } => {
                plant = p;
                json_parts.push(output);
            }
            Read::Csv(output) => csv_parts.push(output),
        }
    }
    if !json_parts.is_empty() && !csv_parts.is_empty() {
        return Err(failure("--merge: the files mix JSON and CSV outputs; merge the slices of one format"));
    }
    if csv_parts.is_empty() {
        let merged = merge(json_parts)?;
        // The keys in the order `compare --json` prints them (serde_json's sorted map).
        let sweep = serde_json::to_string(&merged.sweep)?;
        println!("{{\"plant\":{plant},\"rows\":[{}],\"sweep\":{sweep}}}", merged.rows.join(","));
    } else {
        let merged = merge(csv_parts)?;
        println!("{}", csv::HEADER);
        for line in merged.rows {
            println!("{line}");
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn failure(message: impl Into<String>) -> Failure {
    Failure(anyhow::anyhow!(message.into()))
}

fn read(file: &Path) -> Result<Read, Failure> {
    let text = std::fs::read_to_string(file)
        .map_err(|e| failure(format!("--merge: cannot read {}: {e}", file.display())))?;
    if text.trim_start().starts_with('{') { read_json(file, &text) } else { read_csv(file, &text) }
}

/// Why a file is not a slice's output.
fn not_a_slice(file: &Path, why: &str, what: &str) -> Failure {
    failure(format!(
        "--merge: {}: {why}; expected the output of `compare {what} --shard I/N`",
        file.display()
    ))
}

fn read_json(file: &Path, text: &str) -> Result<Read, Failure> {
    let value: Value =
        serde_json::from_str(text).map_err(|e| not_a_slice(file, &format!("not JSON ({e})"), "--json"))?;
    let bad = |why: &str| not_a_slice(file, why, "--json");
    let sweep = &value["sweep"];
    let (Some(id), Some(variants), Some(shard)) =
        (sweep["id"].as_str(), sweep["variants"].as_u64(), sweep["shard"].as_str())
    else {
        return Err(bad("no \"sweep\" with \"id\", \"variants\" and \"shard\""));
    };
    let shard = Shard::parse(shard).map_err(|e| bad(&e.to_string()))?;
    let rows = member(text, "rows").and_then(array_elements).ok_or_else(|| bad("no \"rows\" array"))?;
    let (Some(parsed), Some(plant)) = (value["rows"].as_array(), member(text, "plant")) else {
        return Err(bad("no \"rows\" array or no \"plant\""));
    };
    let rows = rows
        .iter()
        .zip(parsed)
        .map(|(raw, row)| {
            row["index"]
                .as_u64()
                .map(|i| (i as usize, raw.to_string()))
                .ok_or_else(|| bad("a row without \"index\""))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let sweep = Sweep { id: id.to_string(), variants: variants as usize, shard };
    let interrupted = value["interrupted"].as_bool().unwrap_or(false);
    let output = ShardOutput { file: file.to_path_buf(), sweep, interrupted, rows };
    Ok(Read::Json { plant: plant.to_string(), output })
}

fn read_csv(file: &Path, text: &str) -> Result<Read, Failure> {
    let bad = |why: String| not_a_slice(file, &why, "--csv");
    let mut lines = text.lines();
    if lines.next() != Some(csv::HEADER) {
        return Err(bad("not JSON, and its first line is not the header of `compare --csv`".into()));
    }
    let mut sweep: Option<Sweep> = None;
    let mut rows = Vec::new();
    for (n, line) in lines.enumerate().filter(|(_, l)| !l.is_empty()) {
        let place = csv::place(line).ok_or_else(|| bad(format!("line {} has too few fields", n + 2)))?;
        let number =
            |s: &str| s.parse::<usize>().map_err(|_| bad(format!("line {}: {s:?} is not a count", n + 2)));
        let (index, variants) = (number(place.index)?, number(place.variants)?);
        let shard = Shard::parse(place.shard).map_err(|e| bad(format!("line {}: {e}", n + 2)))?;
        let this = Sweep { id: place.sweep.to_string(), variants, shard };
        if sweep.get_or_insert_with(|| this.clone()) != &this {
            return Err(bad(format!("line {} is of another sweep or shard than line 2", n + 2)));
        }
        rows.push((index, format!("{},{index},{},{variants},{}", place.fields, place.sweep, Shard::WHOLE)));
    }
    let sweep = sweep.ok_or_else(|| bad("no rows".into()))?;
    Ok(Read::Csv(ShardOutput { file: file.to_path_buf(), sweep, interrupted: false, rows }))
}
