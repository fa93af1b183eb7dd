//! Plants: what the closed loop drives. A plant holds a concrete state, receives the commanded
//! input at each sampling instant, and advances in physics steps, reporting every step. The ODE
//! plant integrates the model the abstraction was built from; the Rapier arm (`arm.rs`) is the
//! physics simulation. Knows nothing about cells, abstractions or controllers.

use crate::error::{Error, Result};
use crate::math::Rk4;
use crate::model::Dynamics;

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
    /// The delayed-state term of eq. (21) applied during the step (0 without delays).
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

    /// Holds the commanded input for `duration_secs`, stepping the physics; appends one sample per
    /// physics step. Fails if the state becomes non-finite.
    fn advance(
        &mut self,
        u_commanded: &[f64],
        duration_secs: f64,
        samples: &mut Vec<PlantSample>,
    ) -> Result<()>;
}

/// The number of physics steps of length about `dt_secs` in `duration_secs` (at least one).
pub fn steps_in(duration_secs: f64, dt_secs: f64) -> usize {
    ((duration_secs / dt_secs).round() as usize).max(1)
}

/// The model `x' = f(x, u)` integrated by RK4 at a fixed physics step, independent of the
/// abstraction's step count.
pub struct OdePlant<'a> {
    dynamics: &'a dyn Dynamics,
    dt_secs: f64,
    t_secs: f64,
    x: Vec<f64>,
    rk4: Rk4,
}

impl<'a> OdePlant<'a> {
    /// A plant at state `x0`, time 0, with physics step `dt_secs`.
    pub fn new(dynamics: &'a dyn Dynamics, x0: &[f64], dt_secs: f64) -> Result<Self> {
        if !(dt_secs > 0.0 && dt_secs.is_finite()) {
            return Err(Error::invalid("dt_secs", format!("must be positive, got {dt_secs}")));
        }
        if x0.len() != dynamics.state_dim() {
            return Err(Error::invalid(
                "initial_state",
                format!("needs {} components", dynamics.state_dim()),
            ));
        }
        Ok(OdePlant { dynamics, dt_secs, t_secs: 0.0, x: x0.to_vec(), rk4: Rk4::new(x0.len()) })
    }
}

impl Plant for OdePlant<'_> {
    fn name(&self) -> &'static str {
        "ode"
    }

    fn time_secs(&self) -> f64 {
        self.t_secs
    }

    fn state(&self) -> Vec<f64> {
        self.x.clone()
    }

    fn advance(
        &mut self,
        u_commanded: &[f64],
        duration_secs: f64,
        samples: &mut Vec<PlantSample>,
    ) -> Result<()> {
        let steps = steps_in(duration_secs, self.dt_secs);
        let h = duration_secs / steps as f64;
        let start = self.t_secs;
        for k in 1..=steps {
            let dynamics = self.dynamics;
            self.rk4.integrate(|x, dx| dynamics.rhs(x, u_commanded, dx), &mut self.x, h, 1);
            self.t_secs = start + k as f64 * h;
            if self.x.iter().any(|v| !v.is_finite()) {
                return Err(Error::NonFinite { x: self.x.clone(), u: u_commanded.to_vec() });
            }
            samples.push(PlantSample {
                t_secs: self.t_secs,
                x: self.x.clone(),
                u_commanded: u_commanded.to_vec(),
                u_applied: u_commanded.to_vec(),
                delayed_term: 0.0,
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Arm;

    #[test]
    fn ode_plant_matches_one_long_rk4() {
        let arm = Arm::PAPER;
        let mut plant = OdePlant::new(&arm, &[-0.48, 0.0], 0.001).expect("plant");
        let mut samples = Vec::new();
        plant.advance(&[1.4], 0.2, &mut samples).expect("advance");
        assert_eq!(samples.len(), 200);
        assert!((plant.time_secs() - 0.2).abs() < 1e-12);
        let mut x = vec![-0.48, 0.0];
        Rk4::new(2).integrate(|x, dx| arm.rhs(x, &[1.4], dx), &mut x, 0.2, 2000);
        let y = plant.state();
        assert!((x[0] - y[0]).abs() < 1e-10 && (x[1] - y[1]).abs() < 1e-10);
    }
}
