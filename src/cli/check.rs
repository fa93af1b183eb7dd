//! `symbench check`: verify the refinement relation on sampled concrete trajectories (of the
//! delay equation, for a time-delay model).

use std::path::Path;

use serde_json::json;

use symbench::check::time_delay::{DelayCheckReport, HISTORIES_PER_POINT, check_time_delay};
use symbench::check::{CheckParams, CheckReport, check};
use symbench::job::summary;
use symbench::job::synthesize::{SymbolicModel, build, soundness_label};
use symbench::world::World;

use crate::cli::{Outcome, exit_code, print_json};

/// Runs the command.
pub fn run(path: &Path, samples: Option<usize>, as_json: bool) -> Outcome {
    let world = World::load(path)?;
    let mut params = world.check.clone();
    if let Some(n) = samples {
        params.random_per_cell = n;
    }
    let built = build(&world)?;
    let (value, violations) = match &built.model {
        SymbolicModel::DelayFree(a) => {
            let report = check(&built.over, a, &params)?;
            (summary::check(&report), Report::DelayFree(report))
        }
        SymbolicModel::TimeDelay(m) => {
            let report = check_time_delay(&built.over, m, &params)?;
            (summary::delay_check(&report), Report::TimeDelay(report))
        }
    };
    let ok = violations.violations() == 0;
    if as_json {
        let mut value = value;
        value["world"] = json!(world.name);
        value["sound"] = json!(world.is_sound());
        value["abstraction"] = summary::abstraction(&world, &built);
        print_json(&value)?;
        return Ok(exit_code(ok));
    }
    let store = built.stats();
    println!("world        {} ({})", world.name, soundness_label(&world));
    println!(
        "abstraction  {} {}, {} inputs, {} transitions",
        store.cells,
        if built.time_delay().is_some() { "states" } else { "cells" },
        store.inputs,
        store.transitions
    );
    print_sampling(&world, &params, built.time_delay().is_some());
    match &violations {
        Report::DelayFree(r) => print_report(r),
        Report::TimeDelay(r) => print_delay_report(r),
    }
    Ok(exit_code(ok))
}

enum Report {
    DelayFree(CheckReport),
    TimeDelay(DelayCheckReport),
}

impl Report {
    fn violations(&self) -> usize {
        match self {
            Report::DelayFree(r) => r.violations,
            Report::TimeDelay(r) => r.violations,
        }
    }
}

fn print_sampling(world: &World, params: &CheckParams, time_delay: bool) {
    let per_cell = params.grid_per_axis.pow(world.partition.dim() as u32) + params.random_per_cell;
    let histories =
        if time_delay { format!(", each with {HISTORIES_PER_POINT} histories") } else { String::new() };
    println!(
        "sampled      {per_cell} points per cell ({}^{} grid with corners + {} random, seed {}){histories}, RK4 with {} substeps",
        params.grid_per_axis,
        world.partition.dim(),
        params.random_per_cell,
        params.seed,
        params.substeps
    );
}

fn print_report(report: &CheckReport) {
    if report.interrupted {
        println!(
            "interrupted  by {}: {} of {} cells checked; the figures below are theirs",
            crate::cli::signals::name(),
            report.cells_checked,
            report.cells
        );
    }
    println!(
        "checked      {} admissible pairs, {} simulations in {:.3} s",
        report.pairs_checked, report.points_checked, report.check_secs
    );
    if let Some(bound) = report.validated_error.filter(|_| report.validated) {
        println!(
            "integration  validated: nominal RK4 error proven at most {bound:.2e} (the checker's estimate: {:.2e})",
            report.max_nominal_error
        );
    } else {
        println!(
            "integration  nominal RK4 error at most {:.2e} against the checker's, margin {:.2e}{}",
            report.max_nominal_error,
            report.integration_margin,
            if report.margin_covers_integration() { "" } else { " (WARNING: the margin does not cover it)" }
        );
    }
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

fn print_delay_report(report: &DelayCheckReport) {
    if report.interrupted {
        println!(
            "interrupted  by {}: {} of {} computed periods looked at; the figures below are theirs",
            crate::cli::signals::name(),
            report.periods_done,
            report.periods
        );
    }
    // Each period stands for every state that takes it, so the states are covered by sampling
    // the periods, not visited one by one.
    println!(
        "checked      {} admissible periods (step keys, standing for every state that takes one), {} simulations of the delay equation in {:.3} s",
        report.steps_checked, report.simulations, report.check_secs
    );
    println!(
        "violations   {} ({} successor cells not listed, {} new segments outside their level; in {} periods)",
        report.violations, report.cell_violations, report.level_violations, report.violating_steps
    );
    for c in &report.counterexamples {
        let listed: Vec<u32> = c.listed.iter().map(|s| s.0).collect();
        println!(
            "  cell {} {:?} input {} (u = {:?}): x = {:?}, history {:?} -> {:?}, x2 range {:?} (level {:?}); missing {:?}{}; listed {:?}",
            c.cell.0,
            c.older,
            c.input.0,
            c.u,
            c.x,
            c.history,
            c.successor,
            c.segment,
            c.level,
            c.missing.iter().map(|s| s.0).collect::<Vec<_>>(),
            if c.left_domain { " (left the domain)" } else { "" },
            listed
        );
    }
    if report.violations > report.counterexamples.len() {
        println!("  ... {} more", report.violations - report.counterexamples.len());
    }
}
