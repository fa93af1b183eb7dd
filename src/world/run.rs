//! `[simulation]`, `[plant]` and `[delays]`: what the closed-loop run needs beyond the abstraction,
//! namely the horizon and physics step, the Rapier arm's physics, and the delays of eq. (21) that
//! both plants apply. The delays themselves are range-checked by [`Delays::validate`], which names
//! the world keys; this module supplies the point a history table must end at.

use super::context::Ctx;
use super::schema::{RawDelays, RawHistory, RawPlant, RawSimulation};
use super::{SimulationConfig, System};
use crate::error::{Result, number};
use crate::math::BoxN;
use crate::model::Dynamics;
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
    system: &System,
    dt_secs: f64,
) -> Result<Delays> {
    let input_dim = system.input_dim();
    let mut delays = raw_delays(ctx, raw, input_dim)?;
    delays.delayed_component = delayed_component(ctx, raw, &delays, system)?;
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

/// `delays.delayed_state`: the state component j of the delayed term `alpha x_j(t - Theta)`, by
/// name. The arm's is x2 (the Rapier arm's joint takes the term as a torque); an expression
/// system with a delayed term must name it; the SCOTS systems default to their last component.
fn delayed_component(
    ctx: &Ctx<'_>,
    raw: &RawDelays,
    delays: &Delays,
    system: &System,
) -> Result<Option<usize>> {
    let key = "delays.delayed_state";
    let names = system.state_names();
    let allowed = || names.iter().map(|n| format!("\"{n}\"")).collect::<Vec<_>>().join(", ");
    let Some(name) = &raw.delayed_state else {
        if matches!(system, System::Expression(_)) && delays.delayed_gain != 0.0 {
            return Err(ctx.err(
                key,
                format!(
                    "required with a delayed term (delays.delayed_gain = {}): the state x_j of x_j' = f_j + alpha x_j(t - Theta), one of {}",
                    number(delays.delayed_gain),
                    allowed()
                ),
            ));
        }
        return Ok(None);
    };
    let Some(j) = names.iter().position(|n| n == name) else {
        return Err(ctx.err(key, format!("unknown state {name:?}; allowed: {}", allowed())));
    };
    if matches!(system, System::Arm(_)) && j + 1 != names.len() {
        return Err(ctx.err(key, format!("the arm's delayed term is on its velocity: \"x2\", got {name:?}")));
    }
    Ok(Some(j))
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
        delayed_component: None,
    })
}
