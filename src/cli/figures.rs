//! `symbench figures --out DIR`: the paper's figures as SVG and PNG files, and the list of what
//! was written (or JSON).

use std::path::Path;
use std::process::ExitCode;

use symbench::figures::{json, write_all};

use crate::cli::{Outcome, print_json};

/// Runs the command.
pub fn run(out: &Path, as_json: bool) -> Outcome {
    let report = write_all(out)?;
    if as_json {
        print_json(&json(&report))?;
        return Ok(ExitCode::SUCCESS);
    }
    println!("{:<10} {:>10} {:>11}  file", "figure", "bytes", "pixels");
    for f in &report.files {
        let pixels = format!("{}x{}", f.width, f.height);
        println!("{:<10} {:>10} {:>11}  {}", f.figure, f.bytes, pixels, f.path.display());
    }
    let total: u64 = report.files.iter().map(|f| f.bytes).sum();
    println!("{} files, {total} bytes, in {:.2} s", report.files.len(), report.secs);
    Ok(ExitCode::SUCCESS)
}
