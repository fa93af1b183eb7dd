//! `symbench verify`: the seal, format and version of export files, before another tool (or
//! `run --controller`) relies on them.

use std::path::PathBuf;

use serde_json::json;
use symbench::output::verify_export_file;

use crate::cli::{Outcome, print_json};

/// Runs the command: one line per file (or one JSON object); exit 0 if every file verifies, 2 if
/// any does not.
pub fn run(files: &[PathBuf], as_json: bool) -> Outcome {
    let results: Vec<_> = files.iter().map(|f| (f, verify_export_file(f))).collect();
    if as_json {
        let rows: Vec<_> = results
            .iter()
            .map(|(file, r)| match r {
                Ok((h, bytes)) => json!({"file": file, "ok": true, "format": h.format, "version": h.version, "bytes": bytes}),
                Err(e) => json!({"file": file, "ok": false, "error": e.to_string()}),
            })
            .collect();
        print_json(&json!({ "files": rows }))?;
    } else {
        for (file, r) in &results {
            match r {
                Ok((h, bytes)) => {
                    println!(
                        "{}  {} version {}, {bytes} bytes, checksum ok",
                        file.display(),
                        h.format,
                        h.version
                    )
                }
                Err(e) => eprintln!("error: {e}"),
            }
        }
    }
    let all_ok = results.iter().all(|(_, r)| r.is_ok());
    Ok(if all_ok { std::process::ExitCode::SUCCESS } else { std::process::ExitCode::from(2) })
}
