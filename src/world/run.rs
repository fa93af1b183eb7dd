//! `[simulation]`, `[plant]` and `[delays]`: what the closed-loop run needs beyond the abstraction,
//! namely the horizon and physics step, the Rapier arm's physics, and the delays of eq. (21) that
//! both plants apply. The delays themselves are range-checked by [`Delays::validate`], which names
//! the world keys; this module supplies the point a history table must end at.

use super::SimulationConfig;
use super::context::Ctx;
use super::schema::{RawDelays, RawHistory, RawPlant, RawSimulation};
use crate::error::{Result, number};
use crate::math::BoxN;
use crate::plant::rapier::ArmPhysics;
use crate::plant::{Delays, InitialHistory};

/// Validates `[simulation]`; the physics step may not exceed the sampling period `tau_secs`.
pub(super) fn simulation(ctx: &Ctx<'_>, sim: &RawSimulation, tau_secs: f64) -> Result<SimulationConfig> {
    ctx.non_negative("simulation.horizon_secs", sim.horizon_secs)?;
    let dt_secs = ctx.positive("simulation.dt_secs", sim.dt_secs)?;
    if dt_secs > tau_secs {
        return Err(ctx.err(
            "simulation.dt_secs",
            format!("must not exceed abstraction.tau_secs = {}, got {}", number(tau_secs), number(dt_secs)),
        ));
    }
    Ok(SimulationConfig { horizon_secs: sim.horizon_secs, dt_secs })
}

/// Validates `[plant]`.
pub(super) fn physics(ctx: &Ctx<'_>, rp: &RawPlant) -> Result<ArmPhysics> {
    let physics = ArmPhysics {
        link_mass_kg: ctx.positive("plant.link_mass_kg", rp.link_mass_kg)?,
        gravity_m_per_s2: ctx.positive("plant.gravity_m_per_s2", rp.gravity_m_per_s2)?,
        solver_iterations: rp.solver_iterations,
    };
    if physics.solver_iterations == 0 {
        return Err(ctx.err("plant.solver_iterations", "must be at least 1"));
    }
    Ok(physics)
}

/// Validates `[delays]` for a run from `initial_state` (the spec's, if the world has one) with
/// `input_dim` inputs and physics step `dt_secs`.
pub(super) fn delays(
    ctx: &Ctx<'_>,
    raw: &RawDelays,
    initial_state: Option<&[f64]>,
    state_set: &BoxN,
    input_dim: usize,
    dt_secs: f64,
) -> Result<Delays> {
    let delays = raw_delays(ctx, raw, input_dim)?;
    let x0 = match initial_state {
        Some(x0) => x0.to_vec(),
        None if matches!(delays.initial_history, InitialHistory::Table { .. }) => {
            return Err(ctx.err(
                "delays.initial_history",
                "a table must end at spec.initial_state, but the world has no [spec]; use \"constant\"",
            ));
        }
        // A constant history needs no particular x(0); any point of X lets the rest be checked.
        None => state_set.centre(),
    };
    delays.validate(&x0, input_dim, dt_secs).map_err(|e| ctx.rekey(e))?;
    Ok(delays)
}

/// The delays as given, with the initial history's form checked and the zero initial input as
/// default.
fn raw_delays(ctx: &Ctx<'_>, raw: &RawDelays, input_dim: usize) -> Result<Delays> {
    let initial_history = match &raw.initial_history {
        None => InitialHistory::Constant,
        Some(RawHistory::Name(name)) if name == "constant" => InitialHistory::Constant,
        Some(RawHistory::Name(name)) => {
            return Err(ctx.err(
                "delays.initial_history",
                format!("unknown form {name:?}; allowed: \"constant\" or a table {{ times_secs = [...], states = [[x1, x2], ...] }}"),
            ));
        }
        Some(RawHistory::Table(t)) => {
            InitialHistory::Table { times_secs: t.times_secs.clone(), states: t.states.clone() }
        }
    };
    Ok(Delays {
        input_delay_secs: raw.input_delay_secs,
        delayed_gain: raw.delayed_gain,
        state_delay_secs: raw.state_delay_secs,
        initial_input: raw.initial_input.clone().unwrap_or_else(|| vec![0.0; input_dim]),
        initial_history,
    })
}
