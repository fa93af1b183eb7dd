//! World files (TOML) turned into a validated scenario: the system, the partition of X, the input
//! alphabet, the abstraction's parameters, and the plant's physics and delays (eq. (21)). The one
//! place that knows the file format (the only importer of `toml`); every error names the file and
//! the dotted key. `schema` is the file as serde reads it; [`World::parse`] then validates it one
//! table at a time, each in a module of its own, in an order that decides which error a file with
//! several gets.

mod schema;
mod locate;
mod context;
mod system;
mod sets;
mod abstraction;
mod spec;
mod run;
mod time_delay;
mod overrides;

use std::path::{Path, PathBuf};

use crate::abstraction::{AbstractionParams, InputSet};
use crate::check::CheckParams;
use crate::error::{Error, Result};
use crate::model::expression::ExpressionSystem;
use crate::model::{Arm, DcDc, Dynamics, Vehicle};
use crate::plant::rapier::{ArmPhysics, Rod, arm_plant};
use crate::plant::{Delays, OdePlant, Plant, PlantKind, divergence_box};
use crate::space::grid::Partition;
use crate::space::quantize::Quantizer;
use crate::synthesis::controller::SynthesisKind;
use crate::synthesis::spec::{AbstractSpec, Spec};
use context::Ctx;
pub use overrides::{Override, parse_sweep};
use schema::RawWorld;
use sets::Sets;
pub use time_delay::{DEFAULT_DELAY_LEVEL_STEP, TimeDelayConfig};

/// The default `abstraction.integration_margin` (state units): it covers the nominal RK4's error
/// on the shipped arm worlds (at most 2.8e-10) with room to spare.
pub const DEFAULT_INTEGRATION_MARGIN: f64 = 1e-6;

/// The system of a world.
#[derive(Debug, Clone, PartialEq)]
pub enum System {
    /// The arm of Section 6.
    Arm(Arm),
    /// The vehicle of the SCOTS path-planning benchmark.
    Vehicle(Vehicle),
    /// The DC-DC boost converter of the SCOTS safety benchmark.
    DcDc(DcDc),
    /// A system written in the world file (`kind = "expression"`).
    Expression(Box<ExpressionSystem>),
}

impl Dynamics for System {
    fn name(&self) -> &str {
        self.dynamics().name()
    }

    fn state_dim(&self) -> usize {
        self.dynamics().state_dim()
    }

    fn input_dim(&self) -> usize {
        self.dynamics().input_dim()
    }

    fn rhs(&self, x: &[f64], u: &[f64], dx: &mut [f64]) {
        self.dynamics().rhs(x, u, dx)
    }

    fn flow(
        &self,
        x: &mut [f64],
        u: &[f64],
        duration_secs: f64,
        substeps: usize,
        rk4: &mut crate::math::Rk4,
    ) {
        self.dynamics().flow(x, u, duration_secs, substeps, rk4)
    }

    fn flow_lanes(
        &self,
        x: &mut [f64],
        u: &[f64],
        duration_secs: f64,
        substeps: usize,
        rk4: &mut crate::math::Rk4,
    ) {
        self.dynamics().flow_lanes(x, u, duration_secs, substeps, rk4)
    }

    fn invariant_coordinates(&self) -> Vec<usize> {
        self.dynamics().invariant_coordinates()
    }

    fn growth_matrix(&self, u: &[f64]) -> nalgebra::DMatrix<f64> {
        self.dynamics().growth_matrix(u)
    }

    fn derivative_bound(&self, region: &crate::math::BoxN, u: &[f64]) -> Option<Vec<f64>> {
        self.dynamics().derivative_bound(region, u)
    }

    fn field_series(
        &self,
        x: &[crate::model::validated::Series],
        u: &[f64],
        dx: &mut [crate::model::validated::Series],
    ) -> bool {
        self.dynamics().field_series(x, u, dx)
    }

    fn field_rounded(
        &self,
        x: &[crate::model::validated::Rounded],
        u: &[f64],
        dx: &mut [crate::model::validated::Rounded],
    ) -> bool {
        self.dynamics().field_rounded(x, u, dx)
    }

    fn growth_matrix_holds(&self, region: &[crate::math::interval::Interval], u: &[f64]) -> bool {
        self.dynamics().growth_matrix_holds(region, u)
    }

    fn parameters(&self) -> Vec<(String, f64)> {
        self.dynamics().parameters()
    }

    fn state_names(&self) -> Vec<String> {
        self.dynamics().state_names()
    }

    fn input_names(&self) -> Vec<String> {
        self.dynamics().input_names()
    }

    fn expressions(&self) -> Option<Vec<String>> {
        self.dynamics().expressions()
    }
}

impl System {
    /// The system as dynamics.
    pub fn dynamics(&self) -> &dyn Dynamics {
        match self {
            System::Arm(arm) => arm,
            System::Vehicle(vehicle) => vehicle,
            System::DcDc(dcdc) => dcdc,
            System::Expression(e) => e.as_ref(),
        }
    }
}

/// A validated world.
#[derive(Debug, Clone)]
pub struct World {
    /// The file it came from (or a built-in name).
    pub file: PathBuf,
    /// The file stem, used to name outputs.
    pub name: String,
    /// The system.
    pub system: System,
    /// The state set X as given.
    pub state_set: crate::math::BoxN,
    /// The state quantizer of each axis.
    pub state_quantizers: Vec<Quantizer>,
    /// The partition of X.
    pub partition: Partition,
    /// The input alphabet.
    pub inputs: InputSet,
    /// The abstraction's parameters.
    pub abstraction: AbstractionParams,
    /// The checker's parameters.
    pub check: CheckParams,
    /// The specification and how to synthesize for it, if the world has one.
    pub spec: Option<WorldSpec>,
    /// The closed-loop simulation's parameters.
    pub simulation: SimulationConfig,
    /// The simulated arm's physical parameters (`[plant]`).
    pub physics: ArmPhysics,
    /// The delays of eq. (21) (`[delays]`), shared by both plants.
    pub delays: Delays,
    /// The time-delay model of the delays, if `abstraction.delay_model` asks for one.
    pub time_delay: Option<TimeDelayConfig>,
}

/// A world's specification.
#[derive(Debug, Clone)]
pub struct WorldSpec {
    /// Over continuous regions.
    pub spec: Spec,
    /// Rounded onto the partition.
    pub rounded: AbstractSpec,
    /// The initial state x(0).
    pub initial_state: Vec<f64>,
    /// Sound games or the paper-like plan.
    pub synthesis: SynthesisKind,
}

/// Closed-loop simulation parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct SimulationConfig {
    /// Stop after this time, s.
    pub horizon_secs: f64,
    /// Physics step of the plant, s.
    pub dt_secs: f64,
}

impl World {
    /// Reads and validates a world file.
    pub fn load(path: &Path) -> Result<World> {
        let text = std::fs::read_to_string(path)
            .map_err(|source| Error::ReadWorld { file: path.to_path_buf(), source })?;
        World::parse(&text, path)
    }

    /// Parses world text with `overrides` applied to its keys first (`compare --set`); a bad key or
    /// value gets the error a file with it would get.
    pub fn parse_with(text: &str, file: &Path, overrides: &[Override]) -> Result<World> {
        if overrides.is_empty() {
            return World::parse(text, file);
        }
        World::parse(&overrides::apply(text, file, overrides)?, file)
    }

    /// Parses and validates world text; `file` names it in errors and gives the world its name.
    pub fn parse(text: &str, file: &Path) -> Result<World> {
        let raw: RawWorld = toml::from_str(text).map_err(|e| locate::parse_error(file, text, &e))?;
        let ctx = Ctx::new(file);
        let mut system = system::system(&ctx, &raw.system)?;
        let sets = sets::sets(&ctx, &raw.state, &raw.input, system.dynamics())?;
        let delay_model = schema::RawDelayModel::of(&raw.abstraction, &raw.delays);
        let abstraction =
            abstraction::abstraction(&ctx, &raw.abstraction, &sets, system.dynamics(), delay_model)?;
        let inputs = sets.inputs.input_ids().map(|u| sets.inputs.input(u));
        system::prepare_growth(&ctx, &mut system, &sets.partition.domain(), inputs, abstraction.tau_secs)?;
        let check = abstraction::check(&ctx, &raw.check, abstraction.nominal_substeps)?;
        let simulation = run::simulation(&ctx, &raw.simulation, abstraction.tau_secs)?;
        // The paper's pattern of waypoints (±phi, 0), (0, ±phi) is for the arm's plane, and for
        // a 2-state system written as expressions (the arm among them).
        let is_arm = matches!(system, System::Arm(_) | System::Expression(_));
        let spec = match &raw.spec {
            Some(rs) => Some(spec::world_spec(&ctx, rs, &sets.state_set, &sets.partition, is_arm)?),
            None => None,
        };
        let physics = run::physics(&ctx, &raw.plant)?;
        let initial_state = spec.as_ref().map(|s| s.initial_state.as_slice());
        let delays =
            run::delays(&ctx, &raw.delays, initial_state, &sets.state_set, &system, simulation.dt_secs)?;
        let time_delay = time_delay::time_delay(
            &ctx,
            &raw.abstraction,
            &abstraction,
            &system,
            &sets,
            &delays,
            initial_state,
        )?;

        if abstraction.skip_avoided_cells && (spec.is_none() || time_delay.is_some()) {
            return Err(ctx.err(
                "abstraction.skip_avoided_cells",
                "needs a [spec] (whose avoided cells it skips) and the delay-free model (delay_model = \"none\")",
            ));
        }
        let Sets { state_set, state_quantizers, partition, inputs } = sets;
        Ok(World {
            file: file.to_path_buf(),
            name: file
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "world".into()),
            system,
            state_set,
            state_quantizers,
            partition,
            inputs,
            abstraction,
            check,
            spec,
            simulation,
            physics,
            delays,
            time_delay,
        })
    }

    /// Whether the world's symbolic model is sound by construction: a sound growth bound and
    /// overflow, and, with a time-delay model, its sound rule.
    pub fn is_sound(&self) -> bool {
        self.abstraction.is_sound() && self.time_delay.as_ref().is_none_or(|t| t.params.rule.is_sound())
    }

    /// The uniform rod the Rapier arm is built from (`arm::Rod::derive`); errors name the file
    /// and key (for example `system.m`, which must be positive for the Rapier arm).
    pub fn rod(&self) -> Result<Rod> {
        let ctx = Ctx::new(&self.file);
        Rod::derive(self.arm()?, &self.physics).map_err(|e| ctx.rekey(e))
    }

    /// The arm, or an error naming `system.kind` for the other systems: the Rapier plant and
    /// `plant-check` model the arm only (the ODE plant runs any system).
    pub fn arm(&self) -> Result<&Arm> {
        match &self.system {
            System::Arm(arm) => Ok(arm),
            other => Err(Ctx::new(&self.file).err(
                "system.kind",
                format!(
                    "\"{}\" has no Rapier model: the Rapier plant and `plant-check` are the arm's (kind = \"arm\"); run it on its ODE with `--plant ode`",
                    other.dynamics().name()
                ),
            )),
        }
    }

    /// The plant `run` drives when none is asked for: the Rapier arm for the arm, the ODE for
    /// every other system (which has no Rapier model).
    pub fn default_plant(&self) -> PlantKind {
        match self.system {
            System::Arm(_) => PlantKind::Rapier,
            _ => PlantKind::Ode,
        }
    }

    /// The plant of a closed-loop run: `kind` at `spec.initial_state` with the world's physics
    /// step, delays and initial history, stopping as diverged far outside X
    /// ([`divergence_box`]).
    pub fn plant(&self, kind: PlantKind) -> Result<Box<dyn Plant + '_>> {
        let ctx = Ctx::new(&self.file);
        let Some(spec) = &self.spec else {
            return Err(ctx.err("spec", "a run needs a [spec] section with initial_state"));
        };
        let (x0, dt_secs, divergence) =
            (&spec.initial_state, self.simulation.dt_secs, Some(divergence_box(&self.state_set)));
        let plant: Result<Box<dyn Plant + '_>> = match kind {
            PlantKind::Rapier => {
                self.rod()?;
                arm_plant(kind, self.arm()?, &self.physics, x0, dt_secs, &self.delays, divergence)
            }
            PlantKind::Ode => {
                OdePlant::with_delays(self.system.dynamics(), x0, dt_secs, &self.delays, divergence)
                    .map(|p| Box::new(p) as Box<dyn Plant + '_>)
            }
        };
        plant.map_err(|e| ctx.rekey(e))
    }
}
