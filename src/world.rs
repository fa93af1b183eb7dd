//! World files (TOML) turned into a validated scenario: the system, the partition of X, the input
//! alphabet, the abstraction's parameters, and the plant's physics and delays (eq. (21)). The one
//! place that knows the file format; every error names the file and the dotted key.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::abstraction::{AbstractionParams, GrowthBound, InputSet, NominalStart, Overflow};
use crate::arm::{ArmPhysics, Rod, arm_plant};
use crate::check::CheckParams;
use crate::controller::SynthesisKind;
use crate::error::{Error, Result, number};
use crate::grid::{Partition, ZoomRefinement};
use crate::math::BoxN;
use crate::model::{Arm, DcDc, Dynamics, Vehicle};
use crate::plant::{Delays, InitialHistory, Plant, PlantKind, divergence_box};
use crate::quantize::{Axis, CellSet, Logarithmic, Quantizer};
use crate::spec::{AbstractSpec, Goal, NamedRegion, PaperMotion, Spec, paper_waypoints};

/// The raw file, as deserialized. Unknown keys are errors.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawWorld {
    system: RawSystem,
    state: RawSet,
    input: RawSet,
    abstraction: RawAbstraction,
    #[serde(default)]
    check: RawCheck,
    spec: Option<RawSpec>,
    #[serde(default)]
    simulation: RawSimulation,
    #[serde(default)]
    plant: RawPlant,
    #[serde(default)]
    delays: RawDelays,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPlant {
    #[serde(default = "default_link_mass")]
    link_mass_kg: f64,
    #[serde(default = "default_gravity")]
    gravity_m_per_s2: f64,
    #[serde(default = "default_solver_iterations")]
    solver_iterations: usize,
}

impl Default for RawPlant {
    fn default() -> Self {
        RawPlant {
            link_mass_kg: default_link_mass(),
            gravity_m_per_s2: default_gravity(),
            solver_iterations: default_solver_iterations(),
        }
    }
}

fn default_link_mass() -> f64 {
    ArmPhysics::default().link_mass_kg
}

fn default_gravity() -> f64 {
    ArmPhysics::default().gravity_m_per_s2
}

fn default_solver_iterations() -> usize {
    ArmPhysics::default().solver_iterations
}

#[derive(Debug, Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawDelays {
    #[serde(default)]
    input_delay_secs: f64,
    #[serde(default)]
    delayed_gain: f64,
    #[serde(default)]
    state_delay_secs: f64,
    initial_input: Option<Vec<f64>>,
    initial_history: Option<RawHistory>,
}

/// `initial_history = "constant"` or `initial_history = { times_secs = [...], states = [...] }`.
#[derive(Debug, Deserialize)]
#[serde(
    untagged,
    expecting = "delays.initial_history: \"constant\" or a table { times_secs = [...], states = [[x1, x2], ...] }"
)]
enum RawHistory {
    Name(String),
    Table(RawHistoryTable),
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawHistoryTable {
    times_secs: Vec<f64>,
    states: Vec<Vec<f64>>,
}

#[derive(Debug, Deserialize, Clone, Copy)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
enum RawSpecKind {
    Safety,
    Reach,
    Sequence,
    Paper,
}

#[derive(Debug, Deserialize, Clone, Copy, Default)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
enum RawSynthesis {
    #[default]
    Sound,
    Plan,
}

#[derive(Debug, Deserialize, Clone)]
#[serde(deny_unknown_fields)]
struct RawBox {
    lo: Vec<f64>,
    hi: Vec<f64>,
    label: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSpec {
    kind: RawSpecKind,
    initial_state: Vec<f64>,
    #[serde(default)]
    synthesis: RawSynthesis,
    safe: Option<RawBox>,
    #[serde(default)]
    obstacles: Vec<RawBox>,
    target: Option<RawBox>,
    targets: Option<Vec<RawBox>>,
    #[serde(default)]
    repeat: bool,
    phi: Option<f64>,
    pattern: Option<Vec<String>>,
    waypoint_quantizer: Option<RawQuantizer>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSimulation {
    #[serde(default = "default_horizon")]
    horizon_secs: f64,
    #[serde(default = "default_dt")]
    dt_secs: f64,
}

impl Default for RawSimulation {
    fn default() -> Self {
        RawSimulation { horizon_secs: default_horizon(), dt_secs: default_dt() }
    }
}

fn default_horizon() -> f64 {
    60.0
}

fn default_dt() -> f64 {
    0.001
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
enum SystemKind {
    Arm,
    Vehicle,
    Dcdc,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSystem {
    kind: SystemKind,
    m: Option<f64>,
    l: Option<f64>,
    xc: Option<f64>,
    xl: Option<f64>,
    rc: Option<f64>,
    rl: Option<f64>,
    ro: Option<f64>,
    vs: Option<f64>,
}

#[derive(Debug, Deserialize, Clone, Copy)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
enum QuantizerKind {
    Uniform,
    Logarithmic,
    Zoom,
}

/// The longest sampling period a world may ask for, s.
const MAX_TAU_SECS: f64 = 1e4;
/// The most RK4 substeps per sampling period a world may ask for.
const MAX_SUBSTEPS: usize = 1_000_000;

#[derive(Debug, Deserialize, Clone)]
#[serde(
    deny_unknown_fields,
    expecting = "a quantizer table such as { kind = \"logarithmic\", eta = 0.2, a = 0.4 }, { kind = \"uniform\", eta = 0.2 } or { kind = \"zoom\", lambda_delta = 0.3, m_max = 1 }"
)]
struct RawQuantizer {
    kind: QuantizerKind,
    eta: Option<f64>,
    a: Option<f64>,
    d: Option<f64>,
    lambda_delta: Option<f64>,
    m_max: Option<u32>,
}

#[derive(Debug, Deserialize, Clone, Copy, Default)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
enum RawCellSet {
    #[default]
    LevelsInX,
    CoverX,
    Scots,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSet {
    lo: Vec<f64>,
    hi: Vec<f64>,
    #[serde(default)]
    cell_set: RawCellSet,
    quantizer: Option<RawQuantizer>,
    axes: Option<Vec<RawQuantizer>>,
    /// Zoom refinements of grid cells (`[[state.refine]]`, eq. (13)); state set only.
    #[serde(default)]
    refine: Vec<RawRefine>,
}

/// One `[[state.refine]]` table: refine by the zoom quantizer the grid cell containing `cell_at`,
/// or every grid cell overlapping `region` (optionally only those wider than `min_width`).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRefine {
    cell_at: Option<Vec<f64>>,
    region: Option<RawRegion>,
    min_width: Option<f64>,
    lambda_delta: f64,
    m_max: Option<u32>,
}

/// A plain box `{ lo, hi }`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRegion {
    lo: Vec<f64>,
    hi: Vec<f64>,
}

#[derive(Debug, Deserialize, Clone, Copy, Default)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
enum RawGrowthBound {
    #[default]
    Metzler,
    Scalar,
    Paper,
}

#[derive(Debug, Deserialize, Clone, Copy, Default)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
enum RawNominalStart {
    Q,
    #[default]
    Centre,
}

#[derive(Debug, Deserialize, Clone, Copy, Default)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
enum RawOverflow {
    #[default]
    Inadmissible,
    Clip,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawAbstraction {
    tau_secs: f64,
    #[serde(default = "default_substeps")]
    nominal_substeps: usize,
    #[serde(default)]
    nominal_start: RawNominalStart,
    #[serde(default)]
    growth_bound: RawGrowthBound,
    lipschitz: Option<f64>,
    #[serde(default)]
    overflow: RawOverflow,
    disturbance: Option<Vec<f64>>,
    #[serde(default = "default_margin")]
    integration_margin: f64,
}

fn default_substeps() -> usize {
    20
}

/// The default `abstraction.integration_margin` (state units): it covers the nominal RK4's error
/// on the shipped arm worlds (at most 2.8e-10) with room to spare.
pub const DEFAULT_INTEGRATION_MARGIN: f64 = 1e-6;

fn default_margin() -> f64 {
    DEFAULT_INTEGRATION_MARGIN
}

#[derive(Debug, Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawCheck {
    grid_per_axis: Option<usize>,
    samples: Option<usize>,
    seed: Option<u64>,
    substeps: Option<usize>,
}

/// The system of a world.
#[derive(Debug, Clone, PartialEq)]
pub enum System {
    /// The arm of Section 6.
    Arm(Arm),
    /// The vehicle of the SCOTS path-planning benchmark.
    Vehicle(Vehicle),
    /// The DC-DC boost converter of the SCOTS safety benchmark.
    DcDc(DcDc),
}

impl System {
    /// The system as dynamics.
    pub fn dynamics(&self) -> &dyn Dynamics {
        match self {
            System::Arm(arm) => arm,
            System::Vehicle(vehicle) => vehicle,
            System::DcDc(dcdc) => dcdc,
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

struct Ctx<'a> {
    file: &'a Path,
}

impl Ctx<'_> {
    fn err(&self, key: &str, message: impl Into<String>) -> Error {
        Error::InvalidWorld { file: self.file.to_path_buf(), key: key.to_string(), message: message.into() }
    }

    /// Re-labels a library error with the world key it came from.
    fn wrap(&self, key: &str, error: Error) -> Error {
        match error {
            Error::InvalidParameter { what, message } => self.err(&format!("{key}.{what}"), message),
            Error::TooLarge { what, count, limit } => self.err(
                key,
                format!("{what}: {count} exceeds the limit {limit}; coarsen the quantizer or shrink the set"),
            ),
            other => other,
        }
    }

    /// Re-labels a library error whose parameter name is already the world's dotted key.
    fn rekey(&self, error: Error) -> Error {
        match error {
            Error::InvalidParameter { what, message } => self.err(&what, message),
            other => other,
        }
    }

    fn positive(&self, key: &str, value: f64) -> Result<f64> {
        if value > 0.0 && value.is_finite() {
            Ok(value)
        } else {
            Err(self.err(key, format!("must be positive and finite, got {value}")))
        }
    }
}

impl World {
    /// Reads and validates a world file.
    pub fn load(path: &Path) -> Result<World> {
        let text = std::fs::read_to_string(path)
            .map_err(|source| Error::ReadWorld { file: path.to_path_buf(), source })?;
        World::parse(&text, path)
    }

    /// Parses and validates world text; `file` names it in errors and gives the world its name.
    pub fn parse(text: &str, file: &Path) -> Result<World> {
        let raw: RawWorld = toml::from_str(text).map_err(|e| Error::ParseWorld {
            file: file.to_path_buf(),
            message: e.to_string().trim_end().to_string(),
        })?;
        let ctx = Ctx { file };
        let name =
            file.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "world".into());

        let rs = &raw.system;
        let arm_keys = [("m", rs.m.is_some()), ("l", rs.l.is_some())];
        let dcdc_keys = [
            ("xc", rs.xc.is_some()),
            ("xl", rs.xl.is_some()),
            ("rc", rs.rc.is_some()),
            ("rl", rs.rl.is_some()),
            ("ro", rs.ro.is_some()),
            ("vs", rs.vs.is_some()),
        ];
        let unused = |keys: &[(&str, bool)], kind: &str| match keys.iter().find(|k| k.1) {
            Some((key, _)) => {
                Err(ctx.err(&format!("system.{key}"), format!("not a parameter of kind = \"{kind}\"")))
            }
            None => Ok(()),
        };
        let system = match raw.system.kind {
            SystemKind::Vehicle => {
                unused(&arm_keys, "vehicle")?;
                unused(&dcdc_keys, "vehicle")?;
                System::Vehicle(Vehicle)
            }
            SystemKind::Dcdc => {
                unused(&arm_keys, "dcdc")?;
                let d = DcDc::BENCHMARK;
                let positive = |key: &str, value: Option<f64>, default: f64| -> Result<f64> {
                    let v = value.unwrap_or(default);
                    if v > 0.0 && v.is_finite() {
                        Ok(v)
                    } else {
                        Err(ctx
                            .err(&format!("system.{key}"), format!("must be positive and finite, got {v}")))
                    }
                };
                System::DcDc(DcDc {
                    xc: positive("xc", rs.xc, d.xc)?,
                    xl: positive("xl", rs.xl, d.xl)?,
                    rc: positive("rc", rs.rc, d.rc)?,
                    rl: positive("rl", rs.rl, d.rl)?,
                    ro: positive("ro", rs.ro, d.ro)?,
                    vs: positive("vs", rs.vs, d.vs)?,
                })
            }
            SystemKind::Arm => {
                unused(&dcdc_keys, "arm")?;
                let m = raw.system.m.ok_or_else(|| {
                    ctx.err("system.m", "required for kind = \"arm\" (gravity coefficient, 1/s^2)")
                })?;
                let l = raw.system.l.ok_or_else(|| {
                    ctx.err("system.l", "required for kind = \"arm\" (damping coefficient, 1/s)")
                })?;
                if !(m.is_finite() && m >= 0.0) {
                    return Err(ctx.err("system.m", format!("must be non-negative and finite, got {m}")));
                }
                if !(l.is_finite() && l >= 0.0) {
                    return Err(ctx.err("system.l", format!("must be non-negative and finite, got {l}")));
                }
                System::Arm(Arm { m, l })
            }
        };
        let dynamics = system.dynamics();
        let n = dynamics.state_dim();

        let (state_set, state_quantizers, state_axes) = set_axes(&ctx, "state", &raw.state, n)?;
        let grid = Partition::new(state_axes).map_err(|e| ctx.wrap("state", e))?;
        let partition = refine(&ctx, &raw.state.refine, grid)?;
        if !raw.input.refine.is_empty() {
            return Err(ctx.err("input.refine", "only the state set can be refined by zoom quantizers"));
        }
        let (_, _, input_axes) = set_axes(&ctx, "input", &raw.input, dynamics.input_dim())?;
        let inputs = InputSet::product(&input_axes).map_err(|e| ctx.wrap("input", e))?;
        crate::abstraction::check_pairs(partition.n_cells(), inputs.n_inputs())
            .map_err(|e| ctx.wrap("state", e))?;

        let a = &raw.abstraction;
        let tau_secs = ctx.positive("abstraction.tau_secs", a.tau_secs)?;
        if tau_secs > MAX_TAU_SECS {
            return Err(ctx
                .err("abstraction.tau_secs", format!("must be at most {MAX_TAU_SECS} s, got {tau_secs:e}")));
        }
        if a.nominal_substeps == 0 || a.nominal_substeps > MAX_SUBSTEPS {
            return Err(ctx.err(
                "abstraction.nominal_substeps",
                format!("must lie in 1..={MAX_SUBSTEPS}, got {}", a.nominal_substeps),
            ));
        }
        let lipschitz = |purpose: &str| -> Result<f64> {
            let l = a.lipschitz.ok_or_else(|| {
                ctx.err("abstraction.lipschitz", format!("required for growth_bound = \"{purpose}\" (an infinity-norm Lipschitz constant of f in x, 1/s)"))
            })?;
            if l.is_finite() && l >= 0.0 {
                Ok(l)
            } else {
                Err(ctx.err("abstraction.lipschitz", format!("must be non-negative and finite, got {l}")))
            }
        };
        let growth_bound = match a.growth_bound {
            RawGrowthBound::Metzler => GrowthBound::Metzler,
            RawGrowthBound::Scalar => GrowthBound::Scalar { lipschitz: lipschitz("scalar")? },
            RawGrowthBound::Paper if !partition.refined().is_empty() => {
                return Err(ctx.err(
                    "abstraction.growth_bound",
                    "\"paper\" (eq. (10)) has no rule for zoom sub-cells (the paper gives none for its refined model, THEORY.md 10.11); use \"metzler\" or \"scalar\", or remove [[state.refine]]",
                ));
            }
            RawGrowthBound::Paper => {
                let theta1 = state_quantizers
                    .iter()
                    .map(|q| match q {
                        Quantizer::Logarithmic(log) => Ok(log.theta1()),
                        _ => Err(ctx.err(
                            "abstraction.growth_bound",
                            "\"paper\" (eq. (10)) needs a logarithmic quantizer on every state axis",
                        )),
                    })
                    .collect::<Result<Vec<_>>>()?;
                GrowthBound::PaperLiteral { lipschitz: lipschitz("paper")?, theta1 }
            }
        };
        let nominal_start = match a.nominal_start {
            RawNominalStart::Q => NominalStart::Q,
            RawNominalStart::Centre => NominalStart::Centre,
        };
        if matches!(growth_bound, GrowthBound::PaperLiteral { .. }) && nominal_start != NominalStart::Q {
            return Err(ctx.err(
                "abstraction.nominal_start",
                "eq. (10) starts at q: set nominal_start = \"q\" with growth_bound = \"paper\"",
            ));
        }
        let disturbance = a.disturbance.clone().unwrap_or_else(|| vec![0.0; n]);
        if disturbance.len() != n {
            return Err(ctx.err(
                "abstraction.disturbance",
                format!("needs {n} components (one per state), got {}", disturbance.len()),
            ));
        }
        if let Some(w) = disturbance.iter().find(|w| !(w.is_finite() && **w >= 0.0)) {
            return Err(ctx.err(
                "abstraction.disturbance",
                format!("components must be non-negative and finite, got {w}"),
            ));
        }
        if !(a.integration_margin.is_finite() && a.integration_margin >= 0.0) {
            return Err(ctx.err(
                "abstraction.integration_margin",
                format!("must be non-negative and finite, got {}", a.integration_margin),
            ));
        }
        let abstraction = AbstractionParams {
            tau_secs,
            nominal_substeps: a.nominal_substeps,
            nominal_start,
            growth_bound,
            overflow: match a.overflow {
                RawOverflow::Inadmissible => Overflow::Inadmissible,
                RawOverflow::Clip => Overflow::Clip,
            },
            disturbance,
            integration_margin: a.integration_margin,
        };

        let defaults = CheckParams::default();
        let c = &raw.check;
        let grid_per_axis = c.grid_per_axis.unwrap_or(defaults.grid_per_axis);
        if !(2..=64).contains(&grid_per_axis) {
            return Err(ctx.err(
                "check.grid_per_axis",
                format!("must lie in 2..=64 (at least 2, so that corners are sampled), got {grid_per_axis}"),
            ));
        }
        if c.samples.is_some_and(|n| n > 1_000_000) {
            return Err(ctx.err("check.samples", "must be at most 1000000 random points per cell"));
        }
        let substeps = c.substeps.unwrap_or((10 * abstraction.nominal_substeps).max(defaults.substeps));
        if substeps > 10 * MAX_SUBSTEPS {
            return Err(
                ctx.err("check.substeps", format!("must be at most {}, got {substeps}", 10 * MAX_SUBSTEPS))
            );
        }
        if substeps <= abstraction.nominal_substeps {
            return Err(ctx.err(
                "check.substeps",
                format!("must exceed abstraction.nominal_substeps = {} (the checker integrates more finely), got {substeps}", abstraction.nominal_substeps),
            ));
        }
        let check = CheckParams {
            grid_per_axis,
            random_per_cell: c.samples.unwrap_or(defaults.random_per_cell),
            seed: c.seed.unwrap_or(defaults.seed),
            substeps,
            max_counterexamples: defaults.max_counterexamples,
        };

        let sim = &raw.simulation;
        if !(sim.horizon_secs.is_finite() && sim.horizon_secs >= 0.0) {
            return Err(ctx.err(
                "simulation.horizon_secs",
                format!("must be non-negative and finite, got {}", sim.horizon_secs),
            ));
        }
        let dt_secs = ctx.positive("simulation.dt_secs", sim.dt_secs)?;
        if dt_secs > tau_secs {
            return Err(ctx.err(
                "simulation.dt_secs",
                format!(
                    "must not exceed abstraction.tau_secs = {}, got {}",
                    number(tau_secs),
                    number(dt_secs)
                ),
            ));
        }
        let simulation = SimulationConfig { horizon_secs: sim.horizon_secs, dt_secs };
        let spec = match &raw.spec {
            Some(rs) => Some(world_spec(&ctx, rs, &state_set, &partition, matches!(system, System::Arm(_)))?),
            None => None,
        };

        let rp = &raw.plant;
        let physics = ArmPhysics {
            link_mass_kg: ctx.positive("plant.link_mass_kg", rp.link_mass_kg)?,
            gravity_m_per_s2: ctx.positive("plant.gravity_m_per_s2", rp.gravity_m_per_s2)?,
            solver_iterations: rp.solver_iterations,
        };
        if physics.solver_iterations == 0 {
            return Err(ctx.err("plant.solver_iterations", "must be at least 1"));
        }
        let delays = world_delays(&ctx, &raw.delays, dynamics.input_dim())?;
        let x0 = match &spec {
            Some(s) => s.initial_state.clone(),
            None if matches!(delays.initial_history, InitialHistory::Table { .. }) => {
                return Err(ctx.err(
                    "delays.initial_history",
                    "a table must end at spec.initial_state, but the world has no [spec]; use \"constant\"",
                ));
            }
            None => state_set.centre(),
        };
        delays.validate(&x0, dynamics.input_dim(), dt_secs).map_err(|e| ctx.rekey(e))?;

        Ok(World {
            file: file.to_path_buf(),
            name,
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
        })
    }

    /// The uniform rod the Rapier arm is built from (`arm::Rod::derive`); errors name the file
    /// and key (for example `system.m`, which must be positive for the Rapier arm).
    pub fn rod(&self) -> Result<Rod> {
        let ctx = Ctx { file: &self.file };
        Rod::derive(self.arm()?, &self.physics).map_err(|e| ctx.rekey(e))
    }

    /// The arm, or an error naming `system.kind` for the other systems: the plants (`run`,
    /// `plant-check`) model the arm only.
    pub fn arm(&self) -> Result<&Arm> {
        match &self.system {
            System::Arm(arm) => Ok(arm),
            other => Err(Ctx { file: &self.file }.err(
                "system.kind",
                format!(
                    "\"{}\" has no plant: `run` and `plant-check` drive the arm (kind = \"arm\"); use abstract, check, synth or bench",
                    other.dynamics().name()
                ),
            )),
        }
    }

    /// The plant of a closed-loop run: `kind` at `spec.initial_state` with the world's physics
    /// step, delays and initial history, stopping as diverged far outside X
    /// ([`divergence_box`]).
    pub fn plant(&self, kind: PlantKind) -> Result<Box<dyn Plant + '_>> {
        let ctx = Ctx { file: &self.file };
        let Some(spec) = &self.spec else {
            return Err(ctx.err("spec", "a run needs a [spec] section with initial_state"));
        };
        if kind == PlantKind::Rapier {
            self.rod()?;
        }
        let arm = self.arm()?;
        arm_plant(
            kind,
            arm,
            &self.physics,
            &spec.initial_state,
            self.simulation.dt_secs,
            &self.delays,
            Some(divergence_box(&self.state_set)),
        )
        .map_err(|e| ctx.rekey(e))
    }
}

fn world_delays(ctx: &Ctx<'_>, raw: &RawDelays, input_dim: usize) -> Result<Delays> {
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

type SetAxes = (crate::math::BoxN, Vec<Quantizer>, Vec<Axis>);

fn set_axes(ctx: &Ctx<'_>, key: &str, raw: &RawSet, dim: usize) -> Result<SetAxes> {
    if raw.lo.len() != dim || raw.hi.len() != dim {
        return Err(ctx.err(
            &format!("{key}.lo"),
            format!(
                "`lo` and `hi` need {dim} components for this system, got {} and {}",
                raw.lo.len(),
                raw.hi.len()
            ),
        ));
    }
    for i in 0..dim {
        let (lo, hi) = (raw.lo[i], raw.hi[i]);
        if !(lo.is_finite() && hi.is_finite()) || lo >= hi {
            return Err(ctx.err(
                &format!("{key}.hi"),
                format!("axis {i}: the interval [{lo}, {hi}] is empty or inverted (need lo < hi)"),
            ));
        }
    }
    let raw_quantizers: Vec<(String, RawQuantizer)> = match (&raw.quantizer, &raw.axes) {
        (Some(q), None) => (0..dim).map(|_| (format!("{key}.quantizer"), q.clone())).collect(),
        (None, Some(axes)) if axes.len() == dim => {
            axes.iter().enumerate().map(|(i, q)| (format!("{key}.axes[{i}]"), q.clone())).collect()
        }
        (None, Some(axes)) => {
            return Err(ctx.err(
                &format!("{key}.axes"),
                format!("needs {dim} quantizers (one per axis), got {}", axes.len()),
            ));
        }
        (Some(_), Some(_)) => {
            return Err(ctx.err(key, "give either `quantizer` (all axes) or `axes` (one per axis), not both"));
        }
        (None, None) => {
            return Err(ctx.err(
                &format!("{key}.quantizer"),
                "missing: give `quantizer` (all axes) or `axes` (one per axis)",
            ));
        }
    };
    let cell_set = match raw.cell_set {
        RawCellSet::LevelsInX => CellSet::LevelsInX,
        RawCellSet::CoverX => CellSet::CoverX,
        RawCellSet::Scots => CellSet::Scots,
    };
    let mut quantizers = Vec::with_capacity(dim);
    let mut axes = Vec::with_capacity(dim);
    for (i, (qkey, rq)) in raw_quantizers.iter().enumerate() {
        let q = quantizer(ctx, qkey, rq)?;
        let axis = q.axis(raw.lo[i], raw.hi[i], cell_set).map_err(|e| match e {
            Error::InvalidParameter { what, message } if what == "cell_set" => {
                ctx.err(&format!("{key}.cell_set"), message)
            }
            other => ctx.wrap(qkey, other),
        })?;
        quantizers.push(q);
        axes.push(axis);
    }
    Ok((crate::math::BoxN::new(raw.lo.clone(), raw.hi.clone()), quantizers, axes))
}

/// Applies the `[[state.refine]]` tables to the grid; errors name `state.refine[i].<key>`.
fn refine(ctx: &Ctx<'_>, raw: &[RawRefine], grid: Partition) -> Result<Partition> {
    if raw.is_empty() {
        return Ok(grid);
    }
    let domain = grid.domain();
    let mut requests = Vec::new();
    // The table of each request, to name it in errors of the whole refinement.
    let mut table_of = Vec::new();
    // The table that selected each grid cell, to report a cell selected twice.
    let mut selected_by = std::collections::BTreeMap::new();
    for (i, r) in raw.iter().enumerate() {
        let key = format!("state.refine[{i}]");
        let parents = match (&r.cell_at, &r.region) {
            (Some(point), None) => {
                if r.min_width.is_some() {
                    return Err(ctx.err(
                        &format!("{key}.min_width"),
                        "only with `region` (it filters the grid cells a region selects)",
                    ));
                }
                let parent = grid.grid_cell_of(point).ok_or_else(|| {
                    ctx.err(
                        &format!("{key}.cell_at"),
                        format!(
                            "must be a point of the partition's domain [{:?}, {:?}] ({} components), got {point:?}",
                            domain.lo,
                            domain.hi,
                            grid.dim()
                        ),
                    )
                })?;
                vec![parent]
            }
            (None, Some(region)) => {
                let n = grid.dim();
                let ok = region.lo.len() == n
                    && region.hi.len() == n
                    && region.lo.iter().zip(&region.hi).all(|(l, h)| l.is_finite() && h.is_finite() && l < h);
                if !ok {
                    return Err(ctx.err(
                        &format!("{key}.region"),
                        format!("needs `lo` and `hi` with {n} finite components each and lo < hi, got {:?} and {:?}", region.lo, region.hi),
                    ));
                }
                let min_width = r.min_width.unwrap_or(0.0);
                if !(min_width >= 0.0 && min_width.is_finite()) {
                    return Err(ctx.err(
                        &format!("{key}.min_width"),
                        format!("must be non-negative and finite, got {min_width}"),
                    ));
                }
                let b = BoxN::new(region.lo.clone(), region.hi.clone());
                let parents: Vec<_> = grid
                    .grid_cells_overlapping(&b)
                    .into_iter()
                    .filter(|g| {
                        let c = grid.grid_cell_bounds(*g);
                        c.lo.iter().zip(&c.hi).any(|(l, h)| h - l > min_width)
                    })
                    .collect();
                if parents.is_empty() {
                    return Err(ctx.err(
                        &format!("{key}.region"),
                        format!(
                            "selects no grid cell: none overlaps [{:?}, {:?}] with a side longer than min_width = {min_width}",
                            region.lo, region.hi
                        ),
                    ));
                }
                parents
            }
            _ => {
                return Err(ctx.err(
                    &key,
                    "give exactly one of `cell_at` (a point: its grid cell) or `region` (a box { lo, hi }: every grid cell overlapping it)",
                ));
            }
        };
        for parent in parents {
            if let Some(first) = selected_by.insert(parent, i) {
                return Err(ctx.err(
                    &key,
                    format!(
                        "grid cell {} is already refined by state.refine[{first}]; a grid cell is refined once",
                        parent.0
                    ),
                ));
            }
            let request = ZoomRefinement { parent, lambda_delta: r.lambda_delta, m_max: r.m_max };
            grid.check_refinement(&request).map_err(|e| ctx.wrap(&key, e))?;
            requests.push(request);
            table_of.push(i);
        }
    }
    grid.refine(&requests).map_err(|e| match e {
        // The library names request j as `refine[j].<field>`; name its table instead.
        Error::InvalidParameter { what, message } => {
            let table = what
                .strip_prefix("refine[")
                .and_then(|rest| rest.split_once(']'))
                .and_then(|(j, field)| Some((table_of.get(j.parse::<usize>().ok()?)?, field)));
            match table {
                Some((i, field)) => ctx.err(&format!("state.refine[{i}]{field}"), message),
                None => ctx.err("state.refine", message),
            }
        }
        other => ctx.wrap("state.refine", other),
    })
}

fn quantizer(ctx: &Ctx<'_>, key: &str, raw: &RawQuantizer) -> Result<Quantizer> {
    let unused = |names: &[(&str, bool)]| -> Result<()> {
        match names.iter().find(|(_, present)| *present) {
            Some((name, _)) => Err(ctx.err(
                &format!("{key}.{name}"),
                format!("not a parameter of kind = \"{}\"", kind_name(raw.kind)),
            )),
            None => Ok(()),
        }
    };
    let eta = || raw.eta.ok_or_else(|| ctx.err(&format!("{key}.eta"), "required"));
    match raw.kind {
        QuantizerKind::Uniform => {
            unused(&[
                ("a", raw.a.is_some()),
                ("d", raw.d.is_some()),
                ("lambda_delta", raw.lambda_delta.is_some()),
                ("m_max", raw.m_max.is_some()),
            ])?;
            Quantizer::uniform(eta()?).map_err(|e| ctx.wrap(key, e))
        }
        QuantizerKind::Logarithmic => {
            unused(&[("lambda_delta", raw.lambda_delta.is_some()), ("m_max", raw.m_max.is_some())])?;
            let eta = eta()?;
            let log = match (raw.a, raw.d) {
                (Some(a), None) => Logarithmic::from_eta_a(eta, a),
                (None, Some(d)) => Logarithmic::from_eta_d(eta, d),
                _ => return Err(ctx.err(
                    &format!("{key}.a"),
                    "give exactly one of `a` (dead-zone half-width, eq. (20)) or `d` (first level, eq. (2))",
                )),
            };
            log.map(Quantizer::Logarithmic).map_err(|e| ctx.wrap(key, e))
        }
        QuantizerKind::Zoom => {
            unused(&[("eta", raw.eta.is_some()), ("a", raw.a.is_some()), ("d", raw.d.is_some())])?;
            let ld = raw.lambda_delta.ok_or_else(|| {
                ctx.err(&format!("{key}.lambda_delta"), "required (Lambda delta, the zoom step)")
            })?;
            let m = raw
                .m_max
                .ok_or_else(|| ctx.err(&format!("{key}.m_max"), "required (M, the largest level index)"))?;
            Quantizer::zoom(ld, m).map_err(|e| ctx.wrap(key, e))
        }
    }
}

fn kind_name(kind: QuantizerKind) -> &'static str {
    match kind {
        QuantizerKind::Uniform => "uniform",
        QuantizerKind::Logarithmic => "logarithmic",
        QuantizerKind::Zoom => "zoom",
    }
}

fn region(ctx: &Ctx<'_>, key: &str, raw: &RawBox, state_set: &BoxN) -> Result<BoxN> {
    let n = state_set.dim();
    if raw.lo.len() != n || raw.hi.len() != n {
        return Err(ctx.err(
            key,
            format!("`lo` and `hi` need {n} components, got {} and {}", raw.lo.len(), raw.hi.len()),
        ));
    }
    if (0..n).any(|i| !(raw.lo[i].is_finite() && raw.hi[i].is_finite()) || raw.lo[i] > raw.hi[i]) {
        return Err(ctx.err(
            key,
            format!("the box [{:?}, {:?}] is inverted or not finite (need lo <= hi)", raw.lo, raw.hi),
        ));
    }
    Ok(BoxN::new(raw.lo.clone(), raw.hi.clone()))
}

/// The paper's five waypoint points for `phi`.
fn paper_points(phi: f64) -> [[f64; 2]; 5] {
    [[-phi, 0.0], [0.0, 0.0], [0.0, phi], [phi, 0.0], [0.0, -phi]]
}

fn world_spec(
    ctx: &Ctx<'_>,
    rs: &RawSpec,
    state_set: &BoxN,
    partition: &Partition,
    is_arm: bool,
) -> Result<WorldSpec> {
    let n = state_set.dim();
    if rs.initial_state.len() != n || !state_set.contains(&rs.initial_state) {
        return Err(ctx.err(
            "spec.initial_state",
            format!(
                "must be a point of the state set X = [{:?}, {:?}], got {:?}",
                state_set.lo, state_set.hi, rs.initial_state
            ),
        ));
    }
    let unused = |present: &[(&str, bool)], kind: &str| -> Result<()> {
        match present.iter().find(|p| p.1) {
            Some((name, _)) => {
                Err(ctx.err(&format!("spec.{name}"), format!("not a parameter of kind = \"{kind}\"")))
            }
            None => Ok(()),
        }
    };
    let named = |key: String, raw: &RawBox, default_label: String| -> Result<NamedRegion> {
        let b = region(ctx, &key, raw, state_set)?;
        if state_set.intersection(&b).is_none() {
            return Err(ctx.err(
                &key,
                format!(
                    "the waypoint [{:?}, {:?}] lies outside the state set X = [{:?}, {:?}]",
                    b.lo, b.hi, state_set.lo, state_set.hi
                ),
            ));
        }
        Ok(NamedRegion { label: raw.label.clone().unwrap_or(default_label), region: b })
    };
    let paper_only = [
        ("phi", rs.phi.is_some()),
        ("pattern", rs.pattern.is_some()),
        ("waypoint_quantizer", rs.waypoint_quantizer.is_some()),
    ];
    let goal = match rs.kind {
        RawSpecKind::Safety => {
            unused(
                &[("target", rs.target.is_some()), ("targets", rs.targets.is_some()), ("repeat", rs.repeat)],
                "safety",
            )?;
            unused(&paper_only, "safety")?;
            Goal::Safety
        }
        RawSpecKind::Reach => {
            unused(&[("targets", rs.targets.is_some()), ("repeat", rs.repeat)], "reach")?;
            unused(&paper_only, "reach")?;
            let t = rs.target.as_ref().ok_or_else(|| {
                ctx.err("spec.target", "required for kind = \"reach\" (a box with lo and hi)")
            })?;
            Goal::Sequence { targets: vec![named("spec.target".into(), t, "target".into())?], repeat: false }
        }
        RawSpecKind::Sequence => {
            unused(&[("target", rs.target.is_some())], "sequence")?;
            unused(&paper_only, "sequence")?;
            let ts = rs.targets.as_ref().filter(|t| !t.is_empty()).ok_or_else(|| {
                ctx.err("spec.targets", "required for kind = \"sequence\": a non-empty list of boxes")
            })?;
            let targets = ts
                .iter()
                .enumerate()
                .map(|(i, t)| named(format!("spec.targets[{i}]"), t, format!("target {i}")))
                .collect::<Result<Vec<_>>>()?;
            Goal::Sequence { targets, repeat: rs.repeat }
        }
        RawSpecKind::Paper => {
            unused(&[("target", rs.target.is_some()), ("targets", rs.targets.is_some())], "paper")?;
            if n != 2 || !is_arm {
                return Err(ctx
                    .err("spec.kind", "\"paper\" is the periodic specification of the paper's 2-state arm"));
            }
            let phi = rs.phi.unwrap_or(0.48);
            if !(phi.is_finite() && phi > 0.0) {
                return Err(ctx.err("spec.phi", format!("must be positive, got {phi}")));
            }
            if let Some(p) = paper_points(phi).iter().find(|p| !state_set.contains(*p)) {
                return Err(ctx.err(
                    "spec.phi",
                    format!(
                        "the waypoint {p:?} lies outside the state set X = [{:?}, {:?}]",
                        state_set.lo, state_set.hi
                    ),
                ));
            }
            let pattern = match &rs.pattern {
                None => {
                    vec![PaperMotion::S1, PaperMotion::S1, PaperMotion::S2, PaperMotion::S1, PaperMotion::S1]
                }
                Some(p) if p.is_empty() => return Err(ctx.err("spec.pattern", "must not be empty")),
                Some(p) => p
                    .iter()
                    .map(|m| match m.as_str() {
                        "S1" => Ok(PaperMotion::S1),
                        "S2" => Ok(PaperMotion::S2),
                        other => Err(ctx.err(
                            "spec.pattern",
                            format!("unknown motion {other:?}; allowed: \"S1\", \"S2\""),
                        )),
                    })
                    .collect::<Result<Vec<_>>>()?,
            };
            let coarse = match &rs.waypoint_quantizer {
                Some(q) => quantizer(ctx, "spec.waypoint_quantizer", q)?,
                None => Quantizer::Logarithmic(
                    Logarithmic::from_eta_a(0.2, 0.4).map_err(|e| ctx.wrap("spec.waypoint_quantizer", e))?,
                ),
            };
            // The coarse cell containing a point: per coordinate, the closed region of its level.
            let reach = 2.0 * phi + 1.0;
            let coarse_axis = coarse
                .axis(-reach, reach, CellSet::CoverX)
                .map_err(|e| ctx.wrap("spec.waypoint_quantizer", e))?;
            let mut uncovered = None;
            let targets = paper_waypoints(phi, &pattern, |p| {
                let (lo, hi): (Vec<f64>, Vec<f64>) = p
                    .iter()
                    .map(|v| {
                        coarse_axis.index_of(*v).map(|j| coarse_axis.cell_bounds(j)).unwrap_or_else(|| {
                            uncovered = Some(*v);
                            (*v, *v)
                        })
                    })
                    .unzip();
                BoxN::new(lo, hi)
            });
            if let Some(v) = uncovered {
                return Err(ctx.err("spec.waypoint_quantizer", format!("has no cell containing {v}")));
            }
            Goal::Sequence { targets, repeat: rs.repeat }
        }
    };
    let safe = match &rs.safe {
        Some(b) => region(ctx, "spec.safe", b, state_set)?,
        None => state_set.clone(),
    };
    let obstacles = rs
        .obstacles
        .iter()
        .enumerate()
        .map(|(i, b)| region(ctx, &format!("spec.obstacles[{i}]"), b, state_set))
        .collect::<Result<Vec<_>>>()?;
    let synthesis = match rs.synthesis {
        RawSynthesis::Sound => SynthesisKind::Sound,
        RawSynthesis::Plan => SynthesisKind::Plan,
    };
    if synthesis == SynthesisKind::Plan && matches!(goal, Goal::Safety) {
        return Err(ctx.err(
            "spec.synthesis",
            "\"plan\" searches paths through waypoints; use \"sound\" for kind = \"safety\"",
        ));
    }
    let spec = Spec { goal, safe, obstacles };
    let rounded = spec.round(partition).map_err(|e| match e {
        Error::InvalidParameter { what, message } => {
            let key = match rs.kind {
                _ if what == "safe" => "spec.safe".to_string(),
                RawSpecKind::Reach => "spec.target".to_string(),
                RawSpecKind::Paper => {
                    format!("spec.pattern, waypoint {}", what.trim_start_matches("targets"))
                }
                _ => format!("spec.{what}"),
            };
            ctx.err(&key, message)
        }
        other => other,
    })?;
    Ok(WorldSpec { spec, rounded, initial_state: rs.initial_state.clone(), synthesis })
}
