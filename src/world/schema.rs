//! The world file's schema as serde reads it: one `Raw*` type per table, in the order of the file,
//! with the defaults of the keys a file may omit. Every table denies unknown keys, so a misspelled
//! key is an error and never silently a default. Nothing here checks a range; the sibling modules
//! do, naming the dotted key. The only place that derives `Deserialize` for world files, so that
//! the order of fields and variants (which the parser's "expected one of" messages list) is fixed
//! in one file.

use serde::Deserialize;

use crate::plant::rapier::ArmPhysics;

/// The raw file, as deserialized. Unknown keys are errors.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawWorld {
    pub(super) system: RawSystem,
    pub(super) state: RawSet,
    pub(super) input: RawSet,
    pub(super) abstraction: RawAbstraction,
    #[serde(default)]
    pub(super) check: RawCheck,
    pub(super) spec: Option<RawSpec>,
    #[serde(default)]
    pub(super) simulation: RawSimulation,
    #[serde(default)]
    pub(super) plant: RawPlant,
    #[serde(default)]
    pub(super) delays: RawDelays,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub(super) enum SystemKind {
    Arm,
    Vehicle,
    Dcdc,
    Expression,
}

/// `[system]`: the kind and the parameters of every kind, so that a parameter of another kind is
/// reported by name rather than as an unknown key.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawSystem {
    pub(super) kind: SystemKind,
    pub(super) m: Option<f64>,
    pub(super) l: Option<f64>,
    pub(super) xc: Option<f64>,
    pub(super) xl: Option<f64>,
    pub(super) rc: Option<f64>,
    pub(super) rl: Option<f64>,
    pub(super) ro: Option<f64>,
    pub(super) vs: Option<f64>,
    /// `kind = "expression"`: the state components' names.
    pub(super) states: Option<Vec<String>>,
    /// `kind = "expression"`: the input components' names.
    pub(super) inputs: Option<Vec<String>>,
    /// `kind = "expression"`: named parameters.
    pub(super) parameters: Option<std::collections::BTreeMap<String, f64>>,
    /// `kind = "expression"`: f, one expression per state component.
    pub(super) f: Option<Vec<String>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawSet {
    pub(super) lo: Vec<f64>,
    pub(super) hi: Vec<f64>,
    #[serde(default)]
    pub(super) cell_set: RawCellSet,
    pub(super) quantizer: Option<RawQuantizer>,
    pub(super) axes: Option<Vec<RawQuantizer>>,
    /// Zoom refinements of grid cells (`[[state.refine]]`, eq. (13)); state set only.
    #[serde(default)]
    pub(super) refine: Vec<RawRefine>,
}

#[derive(Debug, Deserialize, Clone, Copy, Default)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub(super) enum RawCellSet {
    #[default]
    LevelsInX,
    CoverX,
    Scots,
}

#[derive(Debug, Deserialize, Clone, Copy)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub(super) enum QuantizerKind {
    Uniform,
    Logarithmic,
    Zoom,
}

/// A quantizer table; the keys of every kind, so that a key of another kind is reported by name.
#[derive(Debug, Deserialize, Clone)]
#[serde(
    deny_unknown_fields,
    expecting = "a quantizer table such as { kind = \"logarithmic\", eta = 0.2, a = 0.4 }, { kind = \"uniform\", eta = 0.2 } or { kind = \"zoom\", lambda_delta = 0.3, m_max = 1 }"
)]
pub(super) struct RawQuantizer {
    pub(super) kind: QuantizerKind,
    pub(super) eta: Option<f64>,
    pub(super) a: Option<f64>,
    pub(super) d: Option<f64>,
    pub(super) lambda_delta: Option<f64>,
    pub(super) m_max: Option<u32>,
}

/// One `[[state.refine]]` table: refine by the zoom quantizer the grid cell containing `cell_at`,
/// or every grid cell overlapping `region` (optionally only those wider than `min_width`).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawRefine {
    pub(super) cell_at: Option<Vec<f64>>,
    pub(super) region: Option<RawRegion>,
    pub(super) min_width: Option<f64>,
    pub(super) lambda_delta: f64,
    pub(super) m_max: Option<u32>,
}

/// A plain box `{ lo, hi }`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawRegion {
    pub(super) lo: Vec<f64>,
    pub(super) hi: Vec<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawAbstraction {
    pub(super) tau_secs: f64,
    #[serde(default = "default_substeps")]
    pub(super) nominal_substeps: usize,
    #[serde(default)]
    pub(super) nominal_start: RawNominalStart,
    #[serde(default)]
    pub(super) growth_bound: RawGrowthBound,
    pub(super) lipschitz: Option<f64>,
    #[serde(default)]
    pub(super) overflow: RawOverflow,
    pub(super) disturbance: Option<Vec<f64>>,
    pub(super) integration_margin: Option<f64>,
    pub(super) integration: Option<RawIntegration>,
    pub(super) delay_model: Option<RawDelayModel>,
    pub(super) delay_segments: Option<RawDelaySegments>,
    pub(super) delay_controller: Option<RawDelayController>,
    pub(super) delay_exact_periods: Option<usize>,
    pub(super) delay_certificate_limit: Option<usize>,
    pub(super) delay_level_step: Option<f64>,
    #[serde(default)]
    pub(super) invariant_coordinates: Vec<usize>,
    #[serde(default)]
    pub(super) skip_avoided_cells: bool,
}

/// `abstraction.integration`: RK4 with a proven error bound (the default wherever it applies),
/// or RK4 plus an estimated margin.
#[derive(Debug, Deserialize, Clone, Copy, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub(super) enum RawIntegration {
    Rk4,
    Validated,
}

/// `abstraction.delay_model`: whether the abstraction models the delays of `[delays]`; by
/// default the sound time-delay model when a delay is non-zero ([`RawDelayModel::of`]).
#[derive(Debug, Deserialize, Clone, Copy, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub(super) enum RawDelayModel {
    None,
    Sound,
    Paper,
}

impl RawDelayModel {
    /// The model a world asks for: the one it names, or, when it names none, the sound
    /// time-delay model wherever `[delays]` has an input delay or a delayed term (a delay-free
    /// controller on a delayed plant carries no guarantee, so it must be asked for by name).
    pub(super) fn of(a: &RawAbstraction, delays: &RawDelays) -> RawDelayModel {
        RawDelayModel::given_delays(a, delays.input_delay_secs != 0.0 || delays.delayed_gain != 0.0)
    }

    /// [`RawDelayModel::of`] for a world whose delays are `delayed` or not.
    pub(super) fn given_delays(a: &RawAbstraction, delayed: bool) -> RawDelayModel {
        a.delay_model.unwrap_or(if delayed { RawDelayModel::Sound } else { RawDelayModel::None })
    }
}

/// `abstraction.delay_controller`: the exact product, or the predictor.
#[derive(Debug, Deserialize, Clone, Copy, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub(super) enum RawDelayController {
    Exact,
    Predictor,
}

/// `abstraction.delay_segments`: how the time-delay model bounds the history segments.
#[derive(Debug, Deserialize, Clone, Copy)]
#[serde(rename_all = "kebab-case")]
pub(super) enum RawDelaySegments {
    PerState,
    PerCell,
    Global,
}

fn default_substeps() -> usize {
    20
}

#[derive(Debug, Deserialize, Clone, Copy, Default)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub(super) enum RawNominalStart {
    Q,
    #[default]
    Centre,
}

#[derive(Debug, Deserialize, Clone, Copy, Default)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub(super) enum RawGrowthBound {
    #[default]
    Metzler,
    Scalar,
    Paper,
}

#[derive(Debug, Deserialize, Clone, Copy, Default)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub(super) enum RawOverflow {
    #[default]
    Inadmissible,
    Clip,
}

/// `[check]`; every key is optional because its default depends on `[abstraction]`.
#[derive(Debug, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub(super) struct RawCheck {
    pub(super) grid_per_axis: Option<usize>,
    pub(super) samples: Option<usize>,
    pub(super) seed: Option<u64>,
    pub(super) substeps: Option<usize>,
}

/// `[spec]`: the keys of every kind, so that a key of another kind is reported by name.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawSpec {
    pub(super) kind: RawSpecKind,
    pub(super) initial_state: Vec<f64>,
    #[serde(default)]
    pub(super) synthesis: RawSynthesis,
    pub(super) safe: Option<RawBox>,
    #[serde(default)]
    pub(super) obstacles: Vec<RawBox>,
    pub(super) target: Option<RawBox>,
    pub(super) targets: Option<Vec<RawBox>>,
    #[serde(default)]
    pub(super) repeat: bool,
    pub(super) phi: Option<f64>,
    pub(super) pattern: Option<Vec<String>>,
    pub(super) waypoint_quantizer: Option<RawQuantizer>,
}

#[derive(Debug, Deserialize, Clone, Copy)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub(super) enum RawSpecKind {
    Safety,
    Reach,
    Sequence,
    Paper,
}

#[derive(Debug, Deserialize, Clone, Copy, Default)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub(super) enum RawSynthesis {
    #[default]
    Sound,
    Plan,
}

/// A box of a specification: `{ lo, hi }` with an optional label.
#[derive(Debug, Deserialize, Clone)]
#[serde(deny_unknown_fields)]
pub(super) struct RawBox {
    pub(super) lo: Vec<f64>,
    pub(super) hi: Vec<f64>,
    pub(super) label: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawSimulation {
    #[serde(default = "default_horizon")]
    pub(super) horizon_secs: f64,
    #[serde(default = "default_dt")]
    pub(super) dt_secs: f64,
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

/// `[plant]`: the Rapier arm's physics; the defaults are [`ArmPhysics::default`]'s, so that the
/// file and the library cannot disagree.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawPlant {
    #[serde(default = "default_link_mass")]
    pub(super) link_mass_kg: f64,
    #[serde(default = "default_gravity")]
    pub(super) gravity_m_per_s2: f64,
    #[serde(default = "default_solver_iterations")]
    pub(super) solver_iterations: usize,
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

/// `[delays]`: eq. (21)'s delays; all zero (no delay) by default.
#[derive(Debug, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub(super) struct RawDelays {
    #[serde(default)]
    pub(super) input_delay_secs: f64,
    #[serde(default)]
    pub(super) delayed_gain: f64,
    #[serde(default)]
    pub(super) state_delay_secs: f64,
    pub(super) initial_input: Option<Vec<f64>>,
    pub(super) initial_history: Option<RawHistory>,
    pub(super) delayed_state: Option<String>,
}

/// `initial_history = "constant"` or `initial_history = { times_secs = [...], states = [...] }`.
#[derive(Debug, Deserialize)]
#[serde(
    untagged,
    expecting = "delays.initial_history: \"constant\" or a table { times_secs = [...], states = [[x1, x2], ...] }"
)]
pub(super) enum RawHistory {
    Name(String),
    Table(RawHistoryTable),
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawHistoryTable {
    pub(super) times_secs: Vec<f64>,
    pub(super) states: Vec<Vec<f64>>,
}
