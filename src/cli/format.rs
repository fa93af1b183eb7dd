//! Formatting shared by the commands' human output.

use symbench::model::Dynamics;
use symbench::space::grid::Partition;
use symbench::world::World;

/// A vector of small figures, such as deviations, in scientific notation.
pub fn sci(v: &[f64]) -> String {
    let parts: Vec<String> = v.iter().map(|x| format!("{x:.2e}")).collect();
    format!("[{}]", parts.join(", "))
}

/// A vector of states, inputs or times: three decimals, or scientific notation when that would
/// hide the value (a diverging run).
pub fn fixed(v: &[f64]) -> String {
    let parts: Vec<String> =
        v.iter().map(|x| if x.abs() < 1e4 { format!("{x:.3}") } else { format!("{x:.2e}") }).collect();
    format!("[{}]", parts.join(", "))
}

/// "33 (24 grid cells + 9 zoom cells in 1 refined grid cell)", or just the count without zoom.
pub fn cells_line(partition: &Partition) -> String {
    let refined = partition.refined();
    if refined.is_empty() {
        return partition.n_cells().to_string();
    }
    let zoom: usize = refined.iter().map(|r| r.n_cells()).sum();
    format!(
        "{} ({} grid cells + {zoom} zoom cells in {} refined grid cell{})",
        partition.n_cells(),
        partition.n_grid_cells() - refined.len(),
        refined.len(),
        if refined.len() == 1 { "" } else { "s" }
    )
}

/// The world's delays of eq. (21) in words, the delayed term on the state it acts on.
pub fn delays_label(world: &World) -> String {
    let delays = &world.delays;
    if delays.is_delay_free() {
        return "none (eq. (18)-(19))".to_string();
    }
    let names = world.system.state_names();
    let state = delays.delayed_state(&names).unwrap_or("x");
    format!(
        "eq. (21): input delay r = {} s, delayed term {} {state}(t - {} s)",
        delays.input_delay_secs, delays.delayed_gain, delays.state_delay_secs
    )
}

/// The plant in words: the rod and its physics for Rapier, the integrator for the ODE.
pub fn plant_label(world: &World, plant: &str) -> String {
    match (plant, world.rod()) {
        ("rapier", Ok(rod)) => format!(
            "rapier (uniform rod L = {:.3} m, {} kg, I_pivot = {:.3} kg m^2, damping motor b = {:.3} N m s, {} solver iterations, dt = {} s)",
            rod.length_m,
            rod.mass_kg,
            rod.inertia_pivot_kg_m2,
            rod.damping_n_m_s,
            world.physics.solver_iterations,
            world.simulation.dt_secs
        ),
        _ => format!("{plant} (RK4, dt = {} s)", world.simulation.dt_secs),
    }
}
