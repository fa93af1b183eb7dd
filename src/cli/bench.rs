//! `symbench bench`: the SCOTS v0.2 benchmarks as a table (or JSON).

use std::process::ExitCode;

use serde_json::json;

use symbench::job::bench::{BenchRow, SOUND_MARGIN, bench};

use crate::cli::{Outcome, print_json};

/// Runs the command.
pub fn run(as_json: bool, repeat: usize) -> Outcome {
    let rows = bench(repeat)?;
    let interrupted = symbench::interrupt::requested();
    if as_json {
        let mut value = json!({ "benchmarks": rows, "sound_margin": SOUND_MARGIN });
        if interrupted {
            value["interrupted"] = json!(true);
        }
        print_json(&value)?;
        return Ok(ExitCode::SUCCESS);
    }
    println!(
        "{:<14} {:<15} {:>8} {:>6} {:>11} {:>8} {:>8} {:>8} {:>7} {:>12} {:>8} {:>8} {:>8} {:>11} {:>5} {:>8}",
        "benchmark",
        "variant",
        "cells",
        "inputs",
        "transitions",
        "winning",
        "build s",
        "synth s",
        "threads",
        "1 thread s",
        "floor s",
        "pre s",
        "overhead",
        "speed-up",
        "B/tr",
        "peak MB"
    );
    for r in &rows {
        print_row(r);
    }
    println!(
        "variant: scots = RK4 with the world's integration_margin, SCOTS's 2 z (it does not cover RK4's own error); scots-invariant = the same, integrated once per class of cells that differ only in the system's invariant coordinates; rk4 = RK4 with {SOUND_MARGIN:e}, the default margin (an estimate, which check tests); validated = RK4 with its proven error bound and no margin (the default of world files), validated-invariant with the invariant coordinates. The vehicle's variants skip the obstacle cells, as SCOTS's example does."
    );
    println!(
        "winning: outside the target, as SCOTS's get_size() counts (a reach game's target cells are winning too); 1 thread s: build + synthesis on one thread; floor s: the nominal integrations and growth bounds alone; pre s: the part of build s that builds the pre relation (the rest integrates and stores the posts); overhead: build / floor; speed-up: build on one thread / build on all, and the same for the floor (what the cores gave at the time: a busy core gives less than one); B/tr: store bytes per transition"
    );
    println!(
        "SCOTS v0.2 rows are reference figures from BENCHMARKS.md, not measured here: ../shared/tools/scots-side-by-side.sh measures both in one sitting"
    );
    if repeat > 1 {
        println!(
            "each time (build, synthesis, floor, pre, on one thread and on all) is the fastest of {repeat} runs; counts and peak MB are the first run's"
        );
    }
    if interrupted {
        println!("interrupted by {}: {} rows done", crate::cli::signals::name(), rows.len());
    }
    Ok(ExitCode::SUCCESS)
}

fn print_row(r: &BenchRow) {
    let one = r.one_thread.map_or("-".to_string(), |t| format!("{:.3}", t.build_secs + t.synth_secs));
    let peak = r.peak_resident_bytes.map_or("-".to_string(), |b| format!("{:.0}", b as f64 / 1e6));
    let speedup = r.speedup.map_or("-".to_string(), |s| format!("{:.2}/{:.2}", s.build, s.floor));
    println!(
        "{:<14} {:<15} {:>8} {:>6} {:>11} {:>8} {:>8.3} {:>8.4} {:>7} {:>12} {:>8.3} {:>8.3} {:>8.2} {:>11} {:>5.2} {:>8}",
        r.benchmark,
        r.variant,
        r.cells,
        r.inputs,
        r.transitions,
        r.winning_cells_outside_target,
        r.build_secs,
        r.synth_secs,
        r.threads,
        one,
        r.floor_secs,
        r.pre_secs,
        r.overhead,
        speedup,
        r.store_bytes_per_transition,
        peak,
    );
    if r.variant != "scots" {
        return;
    }
    let sc = &r.scots;
    let differ = r.equal_to_scots.differing();
    println!(
        "{:<14} {:<15} {:>8} {:>6} {:>11} {:>8} {:>8.3} {:>8.4} {:>7}  {}",
        "  SCOTS v0.2",
        "(reference)",
        sc.cells,
        sc.inputs,
        sc.transitions,
        sc.winning_cells,
        sc.abstraction_secs,
        sc.synthesis_secs,
        1,
        if differ.is_empty() {
            "all counts equal".to_string()
        } else {
            format!("differ: {}", differ.join(", "))
        }
    );
}
