//! The robotic arm of the paper's Section 6 as a Rapier physics simulation: a fixed base and one
//! uniform rod on a revolute joint under gravity, with the joint's viscous damping as a
//! force-based joint motor and the control as a torque (eq. (18)-(19)), plus the delays of
//! eq. (21) through the delay line and history shared with the ODE plant. The only file that
//! imports Rapier; it knows nothing about cells, abstractions or controllers.

use rapier2d_f64::prelude::{
    MassProperties, MotorModel, PhysicsWorld, RevoluteJointBuilder, RigidBodyBuilder, RigidBodyHandle, Vector,
};

use crate::error::{Error, Result};
use crate::math::BoxN;
use crate::model::Arm;
use crate::plant::{DelayState, Delays, OdePlant, Plant, PlantKind, PlantSample, check_advance, steps_in};

/// The physical parameters of the simulated arm that the model coefficients do not fix (the
/// world's `[plant]` keys).
#[derive(Debug, Clone, PartialEq)]
pub struct ArmPhysics {
    /// Mass of the link, kg.
    pub link_mass_kg: f64,
    /// Gravitational acceleration, m/s^2.
    pub gravity_m_per_s2: f64,
    /// Rapier's constraint solver iterations per physics step.
    pub solver_iterations: usize,
}

impl Default for ArmPhysics {
    fn default() -> Self {
        ArmPhysics { link_mass_kg: 1.0, gravity_m_per_s2: 9.81, solver_iterations: 4 }
    }
}

/// The uniform rod whose joint obeys `theta'' = -m sin theta - l theta' + u` (eq. (18)-(19)).
///
/// A uniform rod of mass M and length L pivoted at one end has its centre of mass at L/2 and
/// I_pivot = M L²/3, so gravity gives `theta'' = -(M g L/2)/I_pivot · sin theta = -(3 g/(2 L)) sin theta`.
/// Hence `L = 3 g/(2 m)`. A viscous joint torque `-b theta'` with `b = l I_pivot` gives the
/// damping term, and a joint torque `I_pivot u` the input. For `m < 0` (the inverted arm) the rod
/// stands up from the pivot, `theta` measured from the upright: gravity then gives
/// `theta'' = +(3 g/(2 L)) sin theta = -m sin theta` with `L = 3 g/(2 |m|)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rod {
    /// Link mass M, kg.
    pub mass_kg: f64,
    /// Length L = 3 g/(2 m), m.
    pub length_m: f64,
    /// Inertia about the pivot, M L²/3, kg m².
    pub inertia_pivot_kg_m2: f64,
    /// Viscous joint damping b = l I_pivot, N m s.
    pub damping_n_m_s: f64,
    /// Gravitational acceleration g, m/s².
    pub gravity_m_per_s2: f64,
    /// Whether the rod stands up from the pivot at `theta = 0` (the inverted arm, `m < 0`).
    pub upright: bool,
}

impl Rod {
    /// Derives the rod from the model coefficients and the physical parameters. Errors name the
    /// world key.
    pub fn derive(arm: &Arm, physics: &ArmPhysics) -> Result<Rod> {
        let positive = |key: &str, v: f64| -> Result<f64> {
            if v > 0.0 && v.is_finite() {
                Ok(v)
            } else {
                Err(Error::invalid(key, format!("must be positive and finite, got {v}")))
            }
        };
        let mass_kg = positive("plant.link_mass_kg", physics.link_mass_kg)?;
        let g = positive("plant.gravity_m_per_s2", physics.gravity_m_per_s2)?;
        if physics.solver_iterations == 0 {
            return Err(Error::invalid("plant.solver_iterations", "must be at least 1"));
        }
        if !(arm.m != 0.0 && arm.m.is_finite()) {
            return Err(Error::invalid(
                "system.m",
                format!(
                    "the Rapier arm needs m != 0 (its length is L = 3 g/(2 |m|)), got {}; use --plant ode",
                    arm.m
                ),
            ));
        }
        if !(arm.l >= 0.0 && arm.l.is_finite()) {
            return Err(Error::invalid(
                "system.l",
                format!(
                    "the Rapier arm's joint damping b = l I_pivot must be non-negative, got l = {}; use --plant ode for negative damping",
                    arm.l
                ),
            ));
        }
        let length_m = 3.0 * g / (2.0 * arm.m.abs());
        let inertia_pivot_kg_m2 = mass_kg * length_m * length_m / 3.0;
        if !(length_m.is_finite() && inertia_pivot_kg_m2.is_finite() && inertia_pivot_kg_m2 > 0.0) {
            return Err(Error::invalid(
                "system.m",
                format!(
                    "gives a rod the physics cannot represent (L = 3 g/(2 m) = {length_m:e} m, I_pivot = {inertia_pivot_kg_m2:e} kg m^2); use --plant ode"
                ),
            ));
        }
        Ok(Rod {
            mass_kg,
            length_m,
            inertia_pivot_kg_m2,
            damping_n_m_s: arm.l * inertia_pivot_kg_m2,
            gravity_m_per_s2: g,
            upright: arm.m < 0.0,
        })
    }
}

/// The arm as either plant, from the same state, physics step, delays and divergence box.
pub fn arm_plant<'a>(
    kind: PlantKind,
    arm: &'a Arm,
    physics: &ArmPhysics,
    x0: &[f64],
    dt_secs: f64,
    delays: &Delays,
    divergence_box: Option<BoxN>,
) -> Result<Box<dyn Plant + 'a>> {
    Ok(match kind {
        PlantKind::Rapier => Box::new(RapierArm::new(arm, physics, x0, dt_secs, delays, divergence_box)?),
        PlantKind::Ode => Box::new(OdePlant::with_delays(arm, x0, dt_secs, delays, divergence_box)?),
    })
}

/// The angle `wrapped` (in (-π, π]) moved continuously from the unwrapped `previous`.
fn unwrap_angle(previous: f64, wrapped: f64) -> f64 {
    let tau = std::f64::consts::TAU;
    let delta = (wrapped - previous).rem_euclid(tau);
    let delta = if delta > std::f64::consts::PI { delta - tau } else { delta };
    previous + delta
}

/// The arm in Rapier: state (theta, theta'), theta the unwrapped joint angle, 0 hanging down.
///
/// The link is a body without collider whose origin is the pivot and whose centre of mass lies
/// L/2 below it at angle 0, so the body's rotation is theta. Each physics step of length about
/// `dt_secs` resets the body's torque, adds `I_pivot (u(t - r) + alpha theta'(t - Theta))` with
/// both terms read at the step's start, and steps the world (semi-implicit Euler: first order in
/// the step).
pub struct RapierArm {
    world: PhysicsWorld,
    link: RigidBodyHandle,
    rod: Rod,
    dt_secs: f64,
    t_secs: f64,
    angle_rad: f64,
    delays: DelayState,
}

impl RapierArm {
    /// The arm at state `x0 = (theta, theta')`, time 0, with physics step `dt_secs`, the delays of
    /// eq. (21), and an optional divergence box.
    pub fn new(
        arm: &Arm,
        physics: &ArmPhysics,
        x0: &[f64],
        dt_secs: f64,
        delays: &Delays,
        divergence_box: Option<BoxN>,
    ) -> Result<Self> {
        let rod = Rod::derive(arm, physics)?;
        if x0.len() != 2 {
            return Err(Error::invalid("initial_state", format!("needs 2 components, got {}", x0.len())));
        }
        let delays = DelayState::new(delays, x0, 1, dt_secs, divergence_box)?;
        let mut world = PhysicsWorld::new();
        world.gravity = Vector::new(0.0, -rod.gravity_m_per_s2);
        world.integration_parameters.dt = dt_secs;
        world.integration_parameters.num_solver_iterations = physics.solver_iterations;
        // The arm's speeds are physical, not a game's: no caps.
        world.integration_parameters.normalized_max_linear_velocity = f64::MAX;
        let base = world.insert_body(RigidBodyBuilder::fixed());
        // The centre of mass hangs below the pivot, or stands above it for the inverted arm.
        let half = if rod.upright { -0.5 * rod.length_m } else { 0.5 * rod.length_m };
        let inertia_com = rod.mass_kg * rod.length_m * rod.length_m / 12.0;
        // Rapier's linear velocity is the centre of mass's: for a rotation about the pivot it is
        // theta' × (com - pivot), with com - pivot = (L/2) (sin theta, -cos theta) (negated upright).
        let (sin, cos) = x0[0].sin_cos();
        let com_velocity = Vector::new(cos, sin) * (half * x0[1]);
        let link = world.insert_body(
            RigidBodyBuilder::dynamic()
                .rotation(x0[0])
                .angvel(x0[1])
                .linvel(com_velocity)
                .additional_mass_properties(MassProperties::new(
                    Vector::new(0.0, -half),
                    rod.mass_kg,
                    inertia_com,
                ))
                .can_sleep(false)
                .allow_fast_rotation(true),
        );
        let joint = RevoluteJointBuilder::new()
            .local_anchor1(Vector::ZERO)
            .local_anchor2(Vector::ZERO)
            .motor_model(MotorModel::ForceBased)
            .motor_velocity(0.0, rod.damping_n_m_s);
        world.insert_impulse_joint(base, link, joint);
        Ok(RapierArm { world, link, rod, dt_secs, t_secs: 0.0, angle_rad: x0[0], delays })
    }

    /// The derived rod.
    pub fn rod(&self) -> &Rod {
        &self.rod
    }

    fn measured(&mut self) -> Vec<f64> {
        let body = &self.world.bodies[self.link];
        self.angle_rad = unwrap_angle(self.angle_rad, body.rotation().angle());
        vec![self.angle_rad, body.angvel()]
    }

    fn current(&self) -> Vec<f64> {
        vec![self.angle_rad, self.world.bodies[self.link].angvel()]
    }
}

impl Plant for RapierArm {
    fn name(&self) -> &'static str {
        "rapier"
    }

    fn time_secs(&self) -> f64 {
        self.t_secs
    }

    fn state(&self) -> Vec<f64> {
        self.current()
    }

    fn advance(
        &mut self,
        u_commanded: &[f64],
        duration_secs: f64,
        samples: &mut Vec<PlantSample>,
    ) -> Result<()> {
        check_advance(u_commanded, 1, duration_secs)?;
        let steps = steps_in(duration_secs, self.dt_secs);
        let h = duration_secs / steps as f64;
        self.world.integration_parameters.dt = h;
        let start = self.t_secs;
        self.delays.command(start, u_commanded);
        for k in 1..=steps {
            let t0 = self.t_secs;
            let x = self.current();
            let u_applied = self.delays.applied_input(t0);
            let delayed_term = self.delays.delayed_term(t0, &x);
            let torque = self.rod.inertia_pivot_kg_m2 * (u_applied[0] + delayed_term);
            if let Some(body) = self.world.bodies.get_mut(self.link) {
                body.reset_torques(true);
                body.add_torque(torque, true);
            }
            self.world.step();
            self.t_secs = start + k as f64 * h;
            let x = self.measured();
            self.delays.record(self.t_secs, &x)?;
            samples.push(PlantSample {
                t_secs: self.t_secs,
                x,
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

    #[test]
    fn paper_rod_is_about_seven_and_a_half_metres() {
        let rod = Rod::derive(&Arm::PAPER, &ArmPhysics::default()).expect("rod");
        assert!((rod.length_m - 3.0 * 9.81 / 3.92).abs() < 1e-12);
        // m = M g (L/2) / I_pivot holds back.
        let m = rod.mass_kg * rod.gravity_m_per_s2 * 0.5 * rod.length_m / rod.inertia_pivot_kg_m2;
        assert!((m - 1.96).abs() < 1e-12);
        assert!((rod.damping_n_m_s / rod.inertia_pivot_kg_m2 - 1.5).abs() < 1e-12);
    }

    #[test]
    fn bad_physics_names_its_key() {
        let key = |arm: Arm, physics: ArmPhysics| match Rod::derive(&arm, &physics) {
            Err(Error::InvalidParameter { what, .. }) => what,
            other => panic!("expected an error, got {other:?}"),
        };
        let p = ArmPhysics::default();
        assert_eq!(key(Arm::PAPER, ArmPhysics { link_mass_kg: 0.0, ..p.clone() }), "plant.link_mass_kg");
        assert_eq!(
            key(Arm::PAPER, ArmPhysics { gravity_m_per_s2: -9.8, ..p.clone() }),
            "plant.gravity_m_per_s2"
        );
        assert_eq!(
            key(Arm::PAPER, ArmPhysics { solver_iterations: 0, ..p.clone() }),
            "plant.solver_iterations"
        );
        assert_eq!(key(Arm { m: 0.0, l: 1.5 }, p), "system.m");
    }

    #[test]
    fn wrong_input_dimension_is_an_error() {
        let mut arm =
            RapierArm::new(&Arm::PAPER, &ArmPhysics::default(), &[0.0, 0.0], 0.001, &Delays::none(1), None)
                .expect("arm");
        assert!(matches!(arm.advance(&[], 0.2, &mut Vec::new()), Err(Error::InvalidParameter { .. })));
    }

    #[test]
    fn unwrapping_follows_full_turns() {
        let mut a = 3.0;
        for k in 1..=100 {
            let true_angle = 3.0 + 0.1 * k as f64;
            let wrapped =
                (true_angle + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
            a = unwrap_angle(a, wrapped);
            assert!((a - true_angle).abs() < 1e-9, "{k}: {a} vs {true_angle}");
        }
    }

    /// Pins the start velocity: Rapier's linear velocity belongs to the centre of mass, so a start
    /// with theta' != 0 must give the centre of mass theta' × (com - pivot), or the joint
    /// corrects the mismatch with an impulse (0.66 rad/s of error over one period before).
    #[test]
    fn moving_start_rotates_about_the_pivot() {
        let arm = Arm::PAPER;
        let x0 = [-0.875, -0.875];
        let mut rapier =
            RapierArm::new(&arm, &ArmPhysics::default(), &x0, 0.001, &Delays::none(1), None).expect("arm");
        let mut ode = OdePlant::new(&arm, &x0, 0.001).expect("ode");
        let (mut a, mut b) = (Vec::new(), Vec::new());
        rapier.advance(&[2.0], 0.2, &mut a).expect("rapier");
        ode.advance(&[2.0], 0.2, &mut b).expect("ode");
        let (p, q) = (&a[0].x, &b[0].x);
        assert!((p[1] - q[1]).abs() < 1e-4, "first step: {p:?} vs {q:?}");
        let (p, q) = (rapier.state(), ode.state());
        // Measured: 8.9e-5 rad and 1.5e-4 rad/s (semi-implicit Euler, first order in dt).
        assert!((p[0] - q[0]).abs() < 5e-4 && (p[1] - q[1]).abs() < 5e-4, "{p:?} vs {q:?}");
        let pivot = rapier.world.bodies[rapier.link].translation();
        assert!(pivot.length() < 1e-9, "the pivot moved to {pivot:?}");
    }

    /// The arm released at rest from `x0` with no input: the Rapier samples over `secs`, and
    /// their largest deviation from the ODE plant's.
    fn released(arm: &Arm, x0: &[f64], secs: f64) -> (Vec<crate::plant::PlantSample>, f64) {
        let delays = Delays::none(1);
        let mut rapier = RapierArm::new(arm, &ArmPhysics::default(), x0, 0.001, &delays, None).expect("arm");
        let mut ode = OdePlant::new(arm, x0, 0.001).expect("ode");
        let (mut a, mut b) = (Vec::new(), Vec::new());
        rapier.advance(&[0.0], secs, &mut a).expect("rapier");
        ode.advance(&[0.0], secs, &mut b).expect("ode");
        let worst = a
            .iter()
            .zip(&b)
            .map(|(p, q)| (p.x[0] - q.x[0]).abs().max((p.x[1] - q.x[1]).abs()))
            .fold(0.0, f64::max);
        (a, worst)
    }

    /// The free arm released at rest from 0.5 rad: Rapier and the ODE agree over 4 s.
    #[test]
    fn released_arm_swings_like_the_ode() {
        let (a, worst) = released(&Arm::PAPER, &[0.5, 0.0], 4.0);
        assert!(worst < 1e-3, "worst {worst}");
        // It swings: the angle changes sign.
        assert!(
            a.iter().any(|s| s.x[0] < -0.05),
            "the overshoot of damping ratio 0.54 is about 0.07 rad at 2.7 s"
        );
    }

    /// The inverted arm (m < 0): the upright rod falls away from the upright as the ODE
    /// `x2' = |m| sin x1 - l x2` does; negative damping is refused on Rapier.
    #[test]
    fn inverted_arm_falls_like_the_ode() {
        let arm = Arm { m: -1.96, l: 1.5 };
        let rod = Rod::derive(&arm, &ArmPhysics::default()).expect("rod");
        assert!(rod.upright && (rod.length_m - 3.0 * 9.81 / (2.0 * 1.96)).abs() < 1e-12);
        let (a, worst) = released(&arm, &[0.1, 0.0], 1.5);
        assert!(worst < 1e-3, "worst {worst}");
        assert!(
            a.last().is_some_and(|s| s.x[0] > 0.2),
            "it falls away from 0.1, a hanging arm would settle: {:?}",
            a.last()
        );
        let l_negative = Rod::derive(&Arm { m: -1.96, l: -0.1 }, &ArmPhysics::default());
        assert!(l_negative.is_err_and(|e| e.to_string().contains("--plant ode")));
    }
}
