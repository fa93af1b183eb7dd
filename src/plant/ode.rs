//! The ODE plant: the model the abstraction was built from, with the delays of eq. (21),
//! integrated by RK4 by the method of steps.

use crate::error::{Error, Result};
use crate::math::{BoxN, Rk4};
use crate::model::Dynamics;
use crate::model::delays::Delays;
use crate::plant::delays::DelayState;
use crate::plant::{Plant, PlantSample, check_advance, steps_in};

/// The model `x' = f(x, u)` with the delays of eq. (21), integrated by RK4 at a fixed physics
/// step, independent of the abstraction's step count. The delayed term is read from the history
/// at every RK4 stage time; for Theta >= one step those times lie in the past (the method of
/// steps), so each step is an ODE with a known forcing. The applied input is the delay line's
/// value at the step's start.
pub struct OdePlant<'a> {
    dynamics: &'a dyn Dynamics,
    dt_secs: f64,
    t_secs: f64,
    x: Vec<f64>,
    rk4: Rk4,
    delays: DelayState,
}

impl<'a> OdePlant<'a> {
    /// A delay-free plant (eq. (18)-(19)) at state `x0`, time 0, with physics step `dt_secs`.
    pub fn new(dynamics: &'a dyn Dynamics, x0: &[f64], dt_secs: f64) -> Result<Self> {
        OdePlant::with_delays(dynamics, x0, dt_secs, &Delays::none(dynamics.input_dim()), None)
    }

    /// A plant with the delays of eq. (21) and an optional divergence box.
    pub fn with_delays(
        dynamics: &'a dyn Dynamics,
        x0: &[f64],
        dt_secs: f64,
        delays: &Delays,
        divergence_box: Option<BoxN>,
    ) -> Result<Self> {
        if x0.len() != dynamics.state_dim() {
            return Err(Error::invalid(
                "initial_state",
                format!("needs {} components", dynamics.state_dim()),
            ));
        }
        let delays = DelayState::new(delays, x0, dynamics.input_dim(), dt_secs, divergence_box)?;
        Ok(OdePlant { dynamics, dt_secs, t_secs: 0.0, x: x0.to_vec(), rk4: Rk4::new(x0.len()), delays })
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
        check_advance(u_commanded, self.dynamics.input_dim(), duration_secs)?;
        let steps = steps_in(duration_secs, self.dt_secs);
        let h = duration_secs / steps as f64;
        let start = self.t_secs;
        self.delays.command(start, u_commanded);
        let j = self.delays.component();
        for k in 1..=steps {
            let t0 = self.t_secs;
            let u_applied = self.delays.applied_input(t0);
            let delayed_term = self.delays.delayed_term(t0, &self.x);
            let dynamics = self.dynamics;
            let delays = &self.delays;
            self.rk4.step_timed(
                |t, x, dx| {
                    dynamics.rhs(x, &u_applied, dx);
                    dx[j] += delays.delayed_term(t, x);
                },
                t0,
                &mut self.x,
                h,
            );
            self.t_secs = start + k as f64 * h;
            self.delays.record(self.t_secs, &self.x)?;
            samples.push(PlantSample {
                t_secs: self.t_secs,
                x: self.x.clone(),
                u_commanded: u_commanded.to_vec(),
                u_applied,
                delayed_term,
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Arm;
    use crate::plant::divergence_box;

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

    /// eq. (21) on the ODE plant: a step commanded at t0 is applied from exactly t0 + r.
    #[test]
    fn ode_plant_applies_a_step_input_r_later() {
        let arm = Arm::PAPER;
        let delays = Delays { input_delay_secs: 0.05, ..Delays::none(1) };
        let mut plant = OdePlant::with_delays(&arm, &[0.0, 0.0], 0.001, &delays, None).expect("plant");
        let mut samples = Vec::new();
        plant.advance(&[0.0], 0.2, &mut samples).expect("advance");
        plant.advance(&[1.0], 0.2, &mut samples).expect("advance");
        let first = samples.iter().position(|s| s.u_applied == [1.0]).expect("applied");
        // Sample k covers [k dt, (k + 1) dt): the step starting at 0.25 s is index 250.
        assert_eq!(first, 250);
        assert!(samples[..first].iter().all(|s| s.u_applied == [0.0]));
        assert!(samples[first..].iter().all(|s| s.u_applied == [1.0] && s.u_commanded == [1.0]));
        assert_eq!(plant.state(), samples[399].x);
        // Nothing moves before the input arrives (the arm hangs at rest).
        assert!(samples[first - 1].x.iter().all(|v| v.abs() < 1e-15));
    }

    /// With Theta = 0 the delayed term is alpha x2(t): the ODE with damping l - alpha.
    #[test]
    fn zero_state_delay_is_a_damping_change() {
        let delays = Delays { delayed_gain: 0.5, ..Delays::none(1) };
        let arm = Arm::PAPER;
        let mut plant = OdePlant::with_delays(&arm, &[0.3, 0.0], 0.001, &delays, None).expect("plant");
        plant.advance(&[0.4], 1.0, &mut Vec::new()).expect("advance");
        let mut x = vec![0.3, 0.0];
        let less_damped = Arm { m: 1.96, l: 1.0 };
        Rk4::new(2).integrate(|x, dx| less_damped.rhs(x, &[0.4], dx), &mut x, 1.0, 1000);
        let y = plant.state();
        assert!((x[0] - y[0]).abs() < 1e-12 && (x[1] - y[1]).abs() < 1e-12, "{x:?} {y:?}");
    }

    /// The method of steps against an independent fine solution: with a constant history the
    /// delayed term over [0, Theta] is alpha x2(0), a known constant, so the first Theta of the
    /// DDE is an ODE with a constant extra input.
    #[test]
    fn first_delay_interval_is_an_ode_with_the_history_as_input() {
        let (alpha, theta) = (0.3, 0.1);
        let x0 = [0.2, 0.5];
        let delays = Delays { delayed_gain: alpha, state_delay_secs: theta, ..Delays::none(1) };
        let arm = Arm::PAPER;
        let mut plant = OdePlant::with_delays(&arm, &x0, 0.001, &delays, None).expect("plant");
        let mut samples = Vec::new();
        plant.advance(&[1.0], theta, &mut samples).expect("advance");
        let mut x = x0.to_vec();
        Rk4::new(2).integrate(|x, dx| arm.rhs(x, &[1.0 + alpha * x0[1]], dx), &mut x, theta, 1000);
        let y = plant.state();
        assert!((x[0] - y[0]).abs() < 1e-12 && (x[1] - y[1]).abs() < 1e-12, "{x:?} {y:?}");
        assert!(samples.iter().all(|s| (s.delayed_term - alpha * x0[1]).abs() < 1e-15));
    }

    #[test]
    fn bad_advance_arguments_are_errors_not_panics() {
        let arm = Arm::PAPER;
        let mut plant = OdePlant::new(&arm, &[0.0, 0.0], 0.001).expect("plant");
        for (u, duration) in [(vec![], 0.2), (vec![1.0, 2.0], 0.2), (vec![f64::NAN], 0.2), (vec![1.0], 0.0)] {
            let result = plant.advance(&u, duration, &mut Vec::new());
            assert!(matches!(result, Err(Error::InvalidParameter { .. })), "{u:?} {duration}: {result:?}");
        }
    }

    #[test]
    fn diverging_plant_reports_it() {
        // alpha = 1e3 with Theta = one step: x2 grows like e^{1000 t}.
        let delays = Delays { delayed_gain: 1e3, state_delay_secs: 0.001, ..Delays::none(1) };
        let arm = Arm::PAPER;
        let bound = divergence_box(&BoxN::new(vec![-1.0, -1.0], vec![1.0, 1.0]));
        let mut plant = OdePlant::with_delays(&arm, &[0.0, 0.1], 0.001, &delays, Some(bound)).expect("plant");
        let result = plant.advance(&[0.0], 0.2, &mut Vec::new());
        assert!(matches!(result, Err(Error::Diverged { .. })), "{result:?}");
    }
}
