//! `symbench plant-check`: the Rapier arm against the ODE plant, and whether the world's
//! disturbance bound covers the measured mismatch.

use std::path::Path;

use symbench::job::summary;
use symbench::plant::mismatch::{MismatchParams, MismatchSetup, plant_check};
use symbench::world::World;

use crate::cli::format::{delays_label, fixed, plant_label, sci};
use crate::cli::{Outcome, exit_code, print_json};

/// Runs the command.
pub fn run(path: &Path, cells: usize, as_json: bool) -> Outcome {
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
        print_json(&summary::mismatch(&world, &report)?)?;
    } else {
        let p = &report.period;
        let h = &report.horizon;
        println!("world        {}", world.name);
        println!("plants       {} against ode (RK4)", plant_label(&world, "rapier"));
        println!("delays       {}", delays_label(&world));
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
    Ok(exit_code(report.covered()))
}
