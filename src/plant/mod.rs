//! Plants: what the closed loop drives. A plant holds a concrete state, receives the commanded
//! input at each sampling instant, and advances in physics steps, reporting every step. This stage
//! owns the plant interface ([`Plant`]), the delays of eq. (21) that every plant shares
//! ([`delays`]: the input delay line and the history of the delayed state term), the ODE plant
//! ([`ode`]), the Rapier arm ([`rapier`], the only module that imports Rapier) and the measured
//! mismatch between the two ([`mismatch`]). Knows nothing about cells, abstractions or
//! controllers.

pub mod delays;
pub mod ode;
pub mod rapier;
pub mod mismatch;

pub use crate::model::delays::{Delays, InitialHistory, TIME_TOLERANCE_SECS};
pub use delays::{DelayLine, DelayState, StateHistory, divergence_box};
pub use ode::OdePlant;

use crate::error::{Error, Result};

/// One physics step of a plant, as recorded.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PlantSample {
    /// Time at the end of the step, s.
    pub t_secs: f64,
    /// State at `t_secs`.
    pub x: Vec<f64>,
    /// Input commanded by the controller during the step.
    pub u_commanded: Vec<f64>,
    /// Input actually applied during the step (after the input delay line).
    pub u_applied: Vec<f64>,
    /// The delayed-state term `alpha x2(t - Theta)` of eq. (21) at the start of the step, in the
    /// units of x2' (0 without delays).
    pub delayed_term: f64,
}

/// A simulated plant.
pub trait Plant {
    /// `"ode"` or `"rapier"`.
    fn name(&self) -> &'static str;

    /// Current time, s.
    fn time_secs(&self) -> f64;

    /// Current state.
    fn state(&self) -> Vec<f64>;

    /// Commands `u_commanded` now and holds it for `duration_secs`, stepping the physics; appends
    /// one sample per physics step. The input reaches the plant through the delay line. Fails with
    /// [`Error::Diverged`] if the state becomes non-finite or leaves the divergence box.
    fn advance(
        &mut self,
        u_commanded: &[f64],
        duration_secs: f64,
        samples: &mut Vec<PlantSample>,
    ) -> Result<()>;
}

/// The plants a run can drive.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlantKind {
    /// The Rapier physics simulation ([`rapier`]).
    Rapier,
    /// The model's ODE (with delays: DDE) integrated by RK4 ([`OdePlant`]).
    Ode,
}

impl PlantKind {
    /// The name in reports, equal to [`Plant::name`].
    pub fn name(self) -> &'static str {
        match self {
            PlantKind::Rapier => "rapier",
            PlantKind::Ode => "ode",
        }
    }
}

/// The number of physics steps of length about `dt_secs` in `duration_secs` (at least one).
pub fn steps_in(duration_secs: f64, dt_secs: f64) -> usize {
    ((duration_secs / dt_secs).round() as usize).max(1)
}

/// Checks the arguments of [`Plant::advance`]: an input of the plant's dimension and a positive,
/// finite duration.
pub fn check_advance(u_commanded: &[f64], input_dim: usize, duration_secs: f64) -> Result<()> {
    if u_commanded.len() != input_dim || u_commanded.iter().any(|v| !v.is_finite()) {
        return Err(Error::invalid(
            "u_commanded",
            format!("needs {input_dim} finite components, got {u_commanded:?}"),
        ));
    }
    if !(duration_secs > 0.0 && duration_secs.is_finite()) {
        return Err(Error::invalid("duration_secs", format!("must be positive, got {duration_secs}")));
    }
    Ok(())
}
