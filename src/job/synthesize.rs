//! The symbolic model of a world (the delay-free abstraction, or the time-delay model when
//! `abstraction.delay_model` asks for one) and a controller for its specification: the steps
//! every command after `abstract` shares, and the words that say what the result guarantees
//! (never more than it does).

use crate::abstraction::InputId;
use crate::abstraction::shift_register::ShiftRegister;
use crate::abstraction::time_delay::{InitialCondition, TimeDelayModel};
use crate::abstraction::{
    Abstraction, AbstractionStats, Integration, NominalSuccessors, Overapproximation, TransitionSystem,
};
use crate::error::{Error, Result};
use crate::plant::PlantKind;
use crate::sim::Tracking;
use crate::space::grid::CellId;
use crate::synthesis::controller::{Controller, SynthesisKind};
use crate::synthesis::predictor::{self, Certificate};
use crate::synthesis::shift_games::time_delay_games;
use crate::world::{World, WorldSpec};

/// The transition system a controller is synthesized on.
pub enum SymbolicModel {
    /// The delay-free abstraction: nodes are cells.
    DelayFree(Box<Abstraction>),
    /// The time-delay model: nodes are its states (boxed: it is much larger than its store).
    TimeDelay(Box<TimeDelayModel>),
}

/// A world's symbolic model with the over-approximation it was built from.
pub struct Built<'w> {
    /// The one-step over-approximation (of the instantaneous dynamics, with a time-delay model).
    pub over: Overapproximation<'w>,
    /// The model.
    pub model: SymbolicModel,
}

impl Built<'_> {
    /// The transition system the controller reads (the store's cells, or the time-delay
    /// model's states).
    pub fn system(&self) -> &dyn TransitionSystem {
        match &self.model {
            SymbolicModel::DelayFree(a) => a.as_ref(),
            SymbolicModel::TimeDelay(m) => m.as_ref(),
        }
    }

    /// The delay-free store, if that is what was built.
    pub fn delay_free(&self) -> Option<&Abstraction> {
        match &self.model {
            SymbolicModel::DelayFree(a) => Some(a),
            SymbolicModel::TimeDelay(_) => None,
        }
    }

    /// The relation's figures (over cells, or over the time-delay model's states).
    pub fn stats(&self) -> AbstractionStats {
        match &self.model {
            SymbolicModel::DelayFree(a) => a.stats().clone(),
            SymbolicModel::TimeDelay(m) => m.relation_stats(),
        }
    }

    /// The time-delay model, if that is what was built.
    pub fn time_delay(&self) -> Option<&TimeDelayModel> {
        match &self.model {
            SymbolicModel::DelayFree(_) => None,
            SymbolicModel::TimeDelay(m) => Some(m.as_ref()),
        }
    }

    /// How a closed loop's abstract state follows the plant.
    pub fn tracking(&self) -> Tracking<'_> {
        match self.time_delay() {
            None => Tracking::Cells,
            Some(m) => match m.predictor() {
                Some((register, initial_pending)) => Tracking::Predictor { register, initial_pending },
                None => Tracking::TimeDelay(m),
            },
        }
    }

    /// The predictor's inner model and initial pending inputs, if the controller predicts.
    pub fn predictor(&self) -> Option<(&ShiftRegister, &[InputId])> {
        self.time_delay()?.predictor()
    }

    /// The node of the initial state: its cell, or the time-delay model's initial state.
    pub fn initial_node(&self, initial_cell: Option<CellId>) -> Option<CellId> {
        match self.time_delay() {
            None => initial_cell,
            Some(m) => (Some(m.newest(m.initial())) == initial_cell).then(|| m.initial().node()),
        }
    }
}

/// The cells a world's delay-free build skips (`abstraction.skip_avoided_cells`: its
/// specification's avoided cells); empty for none.
pub fn skipped_cells(world: &World) -> &[bool] {
    match &world.spec {
        Some(spec) if world.abstraction.skip_avoided_cells => &spec.rounded.avoid,
        _ => &[],
    }
}

/// Whether the world's controller reads the nominal successors: only a plan's does.
pub fn nominal_successors(world: &World) -> NominalSuccessors {
    match &world.spec {
        Some(spec) if spec.synthesis == SynthesisKind::Plan => NominalSuccessors::Keep,
        _ => NominalSuccessors::Skip,
    }
}

/// The world's one-step over-approximation, with the dynamics its model uses (the delayed
/// system's instantaneous part for a time-delay model); a growth matrix refused for its system
/// is reported with the world's file and key.
pub fn overapproximation(world: &World) -> Result<Overapproximation<'_>> {
    let dynamics = world.time_delay.as_ref().map_or(world.system.dynamics(), |t| &t.dynamics);
    Overapproximation::new(&world.partition, dynamics, &world.inputs, &world.abstraction)
        .map_err(|e| e.in_world(&world.file))
}

/// Builds a world's symbolic model. A time-delay model is built from the initial state (the
/// part reachable from it), so it needs the world's `[spec]`. A non-finite value of the dynamics
/// is reported with the world's file.
pub fn build(world: &World) -> Result<Built<'_>> {
    let over = overapproximation(world)?;
    let Some(config) = &world.time_delay else {
        let abstraction = Abstraction::build_except(&over, skipped_cells(world), nominal_successors(world))
            .map_err(|e| e.in_world(&world.file))?;
        return Ok(Built { over, model: SymbolicModel::DelayFree(Box::new(abstraction)) });
    };
    let spec = world.spec.as_ref().ok_or_else(|| Error::MissingSection {
        file: world.file.clone(),
        section: "spec".into(),
        needed_by: "the time-delay model is built from spec.initial_state".into(),
    })?;
    let initial = InitialCondition {
        x0: &spec.initial_state,
        history: &world.delays.initial_history,
        initial_input: &world.delays.initial_input,
    };
    let model =
        TimeDelayModel::build(&over, &config.params, &initial).map_err(|e| e.in_world(&world.file))?;
    Ok(Built { over, model: SymbolicModel::TimeDelay(Box::new(model)) })
}

/// A world's model and a controller for its specification.
pub struct Synthesized<'w> {
    /// The model.
    pub built: Built<'w>,
    /// The controller (over the model's nodes).
    pub controller: Controller,
    /// The cell of the initial state, if it lies in the domain.
    pub initial_cell: Option<CellId>,
    /// The initial state's node of the model.
    pub initial_node: Option<CellId>,
    /// Whether the initial state is winning in the first mode (for the predictor: whether it
    /// has an input to send from the initial state).
    pub initial_winning: bool,
    /// The predictor's certificate from the initial state, if the controller is a predictor.
    pub certificate: Option<Certificate>,
}

impl Synthesized<'_> {
    /// The transition system the controller reads.
    pub fn system(&self) -> &dyn TransitionSystem {
        self.built.system()
    }

    /// The steps-to-go of the initial state in the first mode.
    pub fn initial_steps_to_go(&self) -> Option<u32> {
        self.initial_node.and_then(|c| self.controller.value(0, c))
    }
}

/// The world's specification, or an error saying that the command needs one.
pub fn world_spec(world: &World) -> Result<&WorldSpec> {
    world.spec.as_ref().ok_or_else(|| Error::MissingSection {
        file: world.file.clone(),
        section: "spec".into(),
        needed_by: "`synth` and `run` need one".into(),
    })
}

/// Builds the model and synthesizes a controller for the world's specification (lifted onto
/// the time-delay model's states, which are targets when their newest cell is).
pub fn synthesize(world: &World) -> Result<Synthesized<'_>> {
    let spec = world_spec(world)?;
    let built = build(world)?;
    let controller = match &built.model {
        SymbolicModel::DelayFree(a) => Controller::synthesize(a, &spec.rounded, spec.synthesis)?,
        SymbolicModel::TimeDelay(m) => {
            Controller::synthesize_with(time_delay_games(m).as_ref(), &spec.rounded, spec.synthesis)?
        }
    };
    finish(world, spec, built, controller)
}

/// The synthesized world's initial state: its node, whether it wins, and for a predictor its
/// certificate (the configurations the closed loop reaches, explored forward).
fn finish<'w>(
    world: &'w World,
    spec: &WorldSpec,
    built: Built<'w>,
    controller: Controller,
) -> Result<Synthesized<'w>> {
    let initial_cell = world.partition.cell_of(&spec.initial_state);
    let initial_node = built.initial_node(initial_cell);
    let mut initial_winning = initial_node.is_some_and(|c| controller.value(0, c).is_some());
    let mut certificate = None;
    if let (Some((register, pending)), Some(cell)) = (built.predictor(), initial_cell) {
        let mode = predictor::advance(&controller, 0, predictor::node(register, cell, pending)).unwrap_or(0);
        initial_winning =
            predictor::choose(register, &controller, &world.inputs, cell, mode, pending).is_ok();
        let limit = world.time_delay.as_ref().map_or(predictor::MAX_CONFIGURATIONS, |t| t.certificate_limit);
        certificate = Some(predictor::certify(register, &controller, &world.inputs, (cell, pending), limit)?);
    }
    Ok(Synthesized { built, controller, initial_cell, initial_node, initial_winning, certificate })
}

/// A fingerprint of what a controller depends on: the system, the partition, the inputs, the
/// abstraction's parameters, the time-delay model and its initial condition, and the rounded
/// specification with its initial state (not the horizon, the physics step or the plant's
/// physics, which a saved controller may be run under). FNV-1a over their debug text, in hex.
pub fn fingerprint(world: &World) -> String {
    let spec = world.spec.as_ref().map(|s| (&s.rounded, &s.initial_state, s.synthesis));
    let delays = world.time_delay.as_ref().map(|t| (&t.params, &t.dynamics, &world.delays));
    let text = format!(
        "{:?}",
        (&world.system, &world.state_set, &world.partition, &world.inputs, &world.abstraction, delays, spec)
    );
    let hash =
        text.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| (h ^ u64::from(b)).wrapping_mul(0x100_0000_01b3));
    format!("{hash:016x}")
}

/// Reads an exported controller (`run --controller`) for the world's model, instead of
/// synthesizing one; errors name the file.
pub fn load_controller(world: &World, built: &Built<'_>, file: &std::path::Path) -> Result<Controller> {
    // A controller runs against the world's specification: without one, the same error as `synth`.
    world_spec(world)?;
    let text = std::fs::read_to_string(file).map_err(|e| {
        Error::invalid(file.display().to_string(), format!("cannot read the controller: {e}"))
    })?;
    Controller::import_json(&text, &fingerprint(world), built.system().n_nodes()).map_err(|e| match e {
        Error::InvalidParameter { message, .. } => {
            Error::invalid(file.display().to_string(), format!("the controller {message}"))
        }
        other => other,
    })
}

/// Builds the model and takes the controller from an export instead of synthesizing one.
pub fn with_controller<'w>(world: &'w World, file: &std::path::Path) -> Result<Synthesized<'w>> {
    let spec = world_spec(world)?;
    let built = build(world)?;
    let controller = load_controller(world, &built, file)?;
    finish(world, spec, built, controller)
}

/// Whether the world's model is sound by construction, in words, with what that rests on.
pub fn soundness_label(world: &World) -> &'static str {
    match (world.is_sound(), world.abstraction.integration) {
        (true, Integration::Validated) => {
            "sound configuration (validated integration: the RK4 error is proven, so every reach box is a proof; docs/soundness.md says what it rests on)"
        }
        (true, Integration::Rk4) => {
            "sound configuration (given that integration_margin covers the RK4 error, which `check` estimates)"
        }
        (false, _) => "UNSOUND configuration (paper-literal variant, for comparison only)",
    }
}

/// What a controller is, in words that never overstate it.
pub fn controller_label(world: &World, controller: &Controller, certificate: Option<&Certificate>) -> String {
    let model = match world.time_delay {
        None => format!("the {}'s ODE model", world.system.dynamics().name()),
        Some(_) => format!("the {}'s delay equation (21)", world.system.dynamics().name()),
    };
    match certificate {
        Some(c) if c.holds && world.is_sound() => {
            return format!(
                "PREDICTOR for the input delay, certified from the initial state ({} configurations explored; guaranteed by the feedback refinement relation for {model})",
                c.configurations
            );
        }
        Some(c) => {
            return format!(
                "PREDICTOR for the input delay, NOT certified from the initial state ({}; not a guarantee)",
                if c.truncated {
                    "the exploration stopped at its limit"
                } else {
                    "a reachable configuration has no common input"
                }
            );
        }
        None => {}
    }
    match (controller.kind, world.is_sound()) {
        (SynthesisKind::Sound, true) => {
            format!("sound controller (guaranteed by the feedback refinement relation for {model})")
        }
        (SynthesisKind::Sound, false) => "controller on an UNSOUND abstraction (no guarantee)".into(),
        (SynthesisKind::Plan, _) => {
            "paper-like existential PLAN (not a guarantee; validated only by simulation)".into()
        }
    }
}

/// Whether a controller's guarantee carries over to a plant.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GuaranteeOnPlant {
    /// `holds`, `conditional` or `none`.
    pub level: &'static str,
    /// The reason, in words.
    pub reason: &'static str,
}

/// Whether the controller's guarantee carries over to the plant that ran: `holds` on the model
/// it was built from (the ODE, delayed when the time-delay model models the delays),
/// `conditional` on the Rapier arm when the world's disturbance bound w is meant to cover the
/// mismatch (which `plant-check` measures), `none` otherwise (no controller from the initial
/// state, a plan, an unsound model, delays the abstraction ignores, or w = 0 on Rapier).
pub fn guarantee_on_plant(world: &World, s: &Synthesized<'_>, plant: PlantKind) -> GuaranteeOnPlant {
    if !s.initial_winning {
        return GuaranteeOnPlant {
            level: "none",
            reason: "none: there is no controller from the initial state",
        };
    }
    let controller = &s.controller;
    if s.certificate.as_ref().is_some_and(|c| !c.holds) {
        return GuaranteeOnPlant {
            level: "none",
            reason: "none: the predictor is not certified from the initial state (some reachable configuration has no common input, or the exploration stopped at its limit)",
        };
    }
    let guaranteed = controller.kind == SynthesisKind::Sound && world.is_sound();
    let covered_by_w = world.abstraction.disturbance.iter().any(|w| *w > 0.0);
    let delays_modelled = world.delays.is_delay_free() || world.time_delay.is_some();
    let (level, reason) = match (guaranteed, delays_modelled, plant) {
        (false, _, _) => ("none", "none: the controller is not a guarantee"),
        (true, false, _) => (
            "none",
            "none: the plant has delays that the delay-free abstraction does not model (an experiment)",
        ),
        (true, true, PlantKind::Ode) => {
            ("holds", "holds: this plant is the model the abstraction was built from")
        }
        (true, true, PlantKind::Rapier) if covered_by_w => (
            "conditional",
            "conditional: holds if abstraction.disturbance covers the Rapier arm's mismatch (measure it with plant-check)",
        ),
        (true, true, PlantKind::Rapier) => (
            "none",
            "none on the Rapier arm: it differs from the ODE by O(dt) and abstraction.disturbance is 0 (see plant-check)",
        ),
    };
    GuaranteeOnPlant { level, reason }
}

/// Why there is no controller from the initial state, in words.
pub fn no_controller_message(world: &World, s: &Synthesized<'_>) -> String {
    let spec = world.spec.as_ref().map(|w| w.initial_state.clone()).unwrap_or_default();
    match s.initial_cell {
        None => format!("the initial state {spec:?} lies outside the partition's domain: no controller"),
        Some(c) => format!(
            "no controller exists from the initial state {spec:?} (cell {}, q = {:?}) for the first waypoint {}",
            c.0,
            world.partition.cell(c).q,
            s.controller.stages.first().map_or("-", |st| st.label.as_str())
        ),
    }
}
