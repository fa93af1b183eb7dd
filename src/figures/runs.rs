//! What the figures show, computed with the library's own jobs on the shipped worlds (their texts
//! built in, so `figures` works from any directory): the transition graphs of the paper's models
//! (Figs. 2 and 5) and closed-loop runs on the ODE plant (Figs. 3–4, 6–7 and the comparison).
//! Everything here is owned data taken out of the jobs' reports; nothing here draws.

use std::path::Path;

use crate::abstraction::InputId;
use crate::error::Result;
use crate::job::run::{Recording, RunReport, run};
use crate::job::synthesize::{build, world_spec};
use crate::math::BoxN;
use crate::plant::PlantKind;
use crate::sim::Trace;
use crate::space::grid::{CellId, Partition};
use crate::space::quantize::Quantizer;
use crate::synthesis::controller::SynthesisKind;
use crate::world::World;

/// A shipped world file: its path (for messages) and its text, built in.
#[derive(Debug, Clone, Copy)]
pub(super) struct Shipped {
    /// `worlds/<name>.toml`.
    pub path: &'static str,
    /// The file's text.
    pub text: &'static str,
}

macro_rules! shipped {
    ($name:literal) => {
        Shipped {
            path: concat!("worlds/", $name, ".toml"),
            text: include_str!(concat!("../../worlds/", $name, ".toml")),
        }
    };
}

/// The paper's 25-cell model T_{0.2,0.2} with sound games (Fig. 2).
pub(super) const PAPER_DELAY_FREE: Shipped = shipped!("paper-delay-free");
/// The same model controlled the paper's way, by an existential plan (Figs. 3–4).
pub(super) const PAPER_DELAY_FREE_PLAN: Shipped = shipped!("paper-delay-free-plan");
/// The refined model T_{0.2,0.2,0.3}: state 13 split into 9 zoom cells (Fig. 5).
pub(super) const PAPER_ZOOM: Shipped = shipped!("paper-zoom");
/// The refined model controlled by a plan (Figs. 6–7).
pub(super) const PAPER_ZOOM_PLAN: Shipped = shipped!("paper-zoom-plan");
/// A fine sound logarithmic grid that wins S (Figs. 3–4, comparison).
pub(super) const ARM_LOG_FINE: Shipped = shipped!("arm-log-fine");
/// The uniform baseline (comparison).
pub(super) const ARM_UNIFORM_FINE: Shipped = shipped!("arm-uniform-fine");
/// Logarithmic plus zoom (comparison).
pub(super) const ARM_LOG_ZOOM: Shipped = shipped!("arm-log-zoom");

impl Shipped {
    /// The world, parsed.
    pub fn world(self) -> Result<World> {
        World::parse(self.text, Path::new(self.path))
    }
}

/// A model's transition graph between distinct cells.
pub(super) struct ModelData {
    /// The world's name.
    pub world: String,
    /// The partition.
    pub partition: Partition,
    /// The state set X.
    pub state_set: BoxN,
    /// Each pair `(q, q')` of distinct cells with `q' ∈ Δ(q, u)` for some input u, once.
    pub edges: Vec<(CellId, CellId)>,
    /// Transitions `(q, u, q')` in all, self-loops included.
    pub transitions: usize,
    /// Admissible pairs `(q, u)`.
    pub admissible_pairs: usize,
    /// Admissible pairs with a self-loop (`q ∈ Δ(q, u)`), not drawn.
    pub self_loop_pairs: usize,
}

impl ModelData {
    /// Builds the world's abstraction and collects its graph.
    pub fn compute(shipped: Shipped) -> Result<Self> {
        let world = shipped.world()?;
        let built = build(&world)?;
        let Some(store) = built.delay_free() else {
            return Err(crate::Error::invalid(
                "figures",
                format!("{} is not a delay-free world", world.name),
            ));
        };
        let (mut edges, mut admissible_pairs, mut self_loop_pairs) = (Vec::new(), 0, 0);
        for cell in world.partition.cell_ids() {
            for input in store.admissible_inputs(cell) {
                let post = store.post(cell, input);
                admissible_pairs += 1;
                self_loop_pairs += usize::from(post.contains(cell));
                edges.extend(post.iter().filter(|s| *s != cell).map(|s| (cell, s)));
            }
        }
        edges.sort_unstable();
        edges.dedup();
        Ok(ModelData {
            world: world.name.clone(),
            partition: world.partition.clone(),
            state_set: world.state_set.clone(),
            edges,
            transitions: store.n_transitions(),
            admissible_pairs,
            self_loop_pairs,
        })
    }
}

/// A closed-loop run on the ODE plant, with what the figures need of its world.
pub(super) struct RunData {
    /// The world's name.
    pub world: String,
    /// The partition.
    pub partition: Partition,
    /// The state quantizer, in words (`logarithmic η = 0.05, a = 0.05`).
    pub quantizer: String,
    /// The state set X.
    pub state_set: BoxN,
    /// The specification's distinct waypoints, in order of first appearance, as the cells the
    /// controller must reach.
    pub waypoints: Vec<Waypoint>,
    /// The specification's waypoints, repeats included (12 for the paper's S).
    pub n_waypoints: usize,
    /// The initial state.
    pub initial_state: Vec<f64>,
    /// Sound games or the paper's existential plan.
    pub kind: SynthesisKind,
    /// Whether a controller exists from the initial state.
    pub initial_winning: bool,
    /// The closed loop's trace.
    pub trace: Trace,
    /// Waypoints reached.
    pub waypoints_reached: usize,
    /// For a plan that did not complete S: where it stalled and why, in words.
    pub stall: Option<String>,
    /// For a run whose input never changed: which and why, in words (a flat input panel).
    pub constant_input: Option<String>,
}

/// A waypoint as the controller sees it: its target cells.
pub(super) struct Waypoint {
    /// The label, such as `(-φ,0)`.
    pub label: String,
    /// The target cells' boxes.
    pub cells: Vec<BoxN>,
    /// Their hull.
    pub hull: BoxN,
    /// Whether the cells fill their hull (then the hull is drawn instead of each cell).
    pub fills_hull: bool,
}

impl Waypoint {
    fn new(label: &str, partition: &Partition, mask: &[bool]) -> Option<Waypoint> {
        let cells: Vec<BoxN> =
            partition.cell_ids().filter(|c| mask[c.index()]).map(|c| partition.cell(c).bounds()).collect();
        let first = cells.first()?;
        let mut hull = first.clone();
        for b in &cells {
            for d in 0..hull.dim() {
                hull.lo[d] = hull.lo[d].min(b.lo[d]);
                hull.hi[d] = hull.hi[d].max(b.hi[d]);
            }
        }
        let area: f64 = cells.iter().map(BoxN::volume).sum();
        let fills_hull = (area - hull.volume()).abs() <= 1e-9 * hull.volume();
        Some(Waypoint { label: label.replace("phi", "φ"), cells, hull, fills_hull })
    }
}

impl RunData {
    /// Synthesizes the world's controller and runs it on the ODE plant, without a recording.
    pub fn compute(shipped: Shipped) -> Result<Self> {
        let world = shipped.world()?;
        let report = run(&world, PlantKind::Ode, &Recording::Off)?;
        let spec = world_spec(&world)?;
        let mut waypoints: Vec<Waypoint> = Vec::new();
        for (label, mask) in spec.rounded.labels.iter().zip(&spec.rounded.targets) {
            if !waypoints.iter().any(|w| w.label == label.replace("phi", "φ")) {
                waypoints.extend(Waypoint::new(label, &world.partition, mask));
            }
        }
        let stall = stall_words(&world, &report);
        let constant_input = constant_input_words(&report);
        Ok(RunData {
            world: world.name.clone(),
            partition: world.partition.clone(),
            quantizer: quantizer_words(&world),
            state_set: world.state_set.clone(),
            waypoints,
            n_waypoints: spec.rounded.targets.len(),
            initial_state: spec.initial_state.clone(),
            kind: report.synthesized.controller.kind,
            initial_winning: report.synthesized.initial_winning,
            trace: report.trace,
            waypoints_reached: report.waypoints_reached,
            stall,
            constant_input,
        })
    }

    /// What the run achieved, in a few words: "S met in 9.8 s", or why not.
    pub fn outcome_words(&self) -> String {
        match (self.trace.completion_secs, self.initial_winning) {
            (Some(t), _) if self.trace.spec_met() => format!("met in {t:.1} s"),
            (_, false) => "no controller from the initial state".to_string(),
            _ => format!(
                "not met: {} of {} waypoints by {:.0} s ({})",
                self.waypoints_reached,
                self.n_waypoints,
                self.trace.steps.last().map_or(0.0, |s| s.t_secs),
                self.trace.outcome.name().replace('_', " ")
            ),
        }
    }
}

/// Where a plan that did not complete S ended and why it stayed: how many of the inputs at its
/// last cell list a target of its current waypoint among their successors (each such input is
/// one step from the waypoint in the plan's best case), and the input it kept.
fn stall_words(world: &World, report: &RunReport<'_>) -> Option<String> {
    let s = &report.synthesized;
    if s.controller.kind != SynthesisKind::Plan || report.trace.spec_met() {
        return None;
    }
    // The last instant with an input (the final one may record none).
    let last = report.trace.steps.iter().rev().find(|step| !step.u.is_empty())?;
    let (cell, u) = (last.cell?, last.u.first()?);
    let end = &report.trace.steps.last()?.x;
    let stage = s.controller.stages.get(last.mode)?;
    let system = s.system();
    let inputs: Vec<InputId> = system.admissible_inputs(cell).collect();
    let listing =
        inputs.iter().filter(|i| !system.all_successors(cell, **i, |q| !stage.target.contains(q))).count();
    Some(format!(
        "the plan ends in state {} applying u = {u}, at x = ({}, {}): {listing} of the {} inputs there list waypoint {} among their successors, one step to go in the plan's best case",
        paper_label(&world.partition, cell),
        two_decimals(end[0]),
        two_decimals(end[1]),
        inputs.len(),
        stage.label.replace("phi", "φ")
    ))
}

/// For a run that applied one input throughout, that input and why, in words: the number of
/// periods, and whether at each of them every admissible input listed a target of the current
/// waypoint among its successors (for a plan, a tie in its best case of one step, which goes to
/// the smallest |u|, `Controller::choose`).
fn constant_input_words(report: &RunReport<'_>) -> Option<String> {
    let steps: Vec<_> = report.trace.steps.iter().filter(|step| !step.u.is_empty()).collect();
    let u = steps.first()?.u.clone();
    if steps.iter().any(|step| step.u != u) {
        return None;
    }
    let u = u.iter().map(|v| format!("{v}")).collect::<Vec<_>>().join(", ");
    let s = &report.synthesized;
    let system = s.system();
    let tied = |step: &&crate::sim::Step| {
        let (Some(cell), Some(stage)) = (step.cell, s.controller.stages.get(step.mode)) else { return false };
        system.admissible_inputs(cell).all(|i| !system.all_successors(cell, i, |q| !stage.target.contains(q)))
    };
    let all_tied = s.controller.kind == SynthesisKind::Plan && steps.iter().all(tied);
    let why = if all_tied {
        ": at each, every admissible input lists the current waypoint among its successors, a tie in the plan's best case (one step) that goes to the smallest |u|"
    } else {
        ""
    };
    Some(format!("flat: u = {u} at all {} periods{why}", steps.len()))
}

/// `v` with two decimals, without the sign of a negative value that rounds to zero.
fn two_decimals(v: f64) -> String {
    let text = format!("{v:.2}");
    if text == "-0.00" { "0.00".to_string() } else { text }
}

/// Every model and run the figures show, computed once.
pub(super) struct Runs {
    /// The 25-cell model (Fig. 2).
    pub paper_model: ModelData,
    /// The 33-cell refined model (Fig. 5).
    pub zoom_model: ModelData,
    /// The sound games on the 25 cells (no controller).
    pub paper_sound: RunData,
    /// The plan on the 25 cells (Figs. 3–4).
    pub paper_plan: RunData,
    /// The plan on the 33 cells (Figs. 6–7).
    pub zoom_plan: RunData,
    /// The sound games on the 33 cells (no controller).
    pub zoom_sound: RunData,
    /// The sound controllers that win S, by quantizer (Figs. 3–4, comparison).
    pub log_fine: RunData,
    /// The uniform grid.
    pub uniform_fine: RunData,
    /// Logarithmic plus zoom.
    pub log_zoom: RunData,
}

impl Runs {
    /// Builds the models and runs the closed loops (about a second in all).
    pub fn compute() -> Result<Self> {
        Ok(Runs {
            paper_model: ModelData::compute(PAPER_DELAY_FREE)?,
            zoom_model: ModelData::compute(PAPER_ZOOM)?,
            paper_sound: RunData::compute(PAPER_DELAY_FREE)?,
            paper_plan: RunData::compute(PAPER_DELAY_FREE_PLAN)?,
            zoom_plan: RunData::compute(PAPER_ZOOM_PLAN)?,
            zoom_sound: RunData::compute(PAPER_ZOOM)?,
            log_fine: RunData::compute(ARM_LOG_FINE)?,
            uniform_fine: RunData::compute(ARM_UNIFORM_FINE)?,
            log_zoom: RunData::compute(ARM_LOG_ZOOM)?,
        })
    }
}

/// The world's state quantizer in words: the first axis's quantizer (the shipped worlds use one
/// for both), and the zoom refinement if any.
fn quantizer_words(world: &World) -> String {
    let axis = match world.state_quantizers.first() {
        Some(Quantizer::Logarithmic(l)) => format!("logarithmic η = {}, a = {}", l.eta(), l.dead_zone()),
        Some(Quantizer::Uniform { eta }) => format!("uniform, step {eta}"),
        Some(Quantizer::Zoom { lambda_delta, .. }) => format!("zoom Λδ = {lambda_delta}"),
        None => "no quantizer".to_string(),
    };
    match world.partition.refined() {
        [] => axis,
        refined => format!("{axis} + zoom Λδ = {} in {} cells", refined[0].lambda_delta, refined.len()),
    }
}

/// A cell's name as the paper numbers states: grid cell g is state `g + 1` (x1 slowest, so
/// state 1 is q = (-0.72, -0.72)); zoom cell j (x1 slowest, from 1) of grid cell g is `"g+1.j"`,
/// so the paper's state 13 refined by Lambda delta = 0.3 gives 13.1 to 13.9.
pub(super) fn paper_label(partition: &Partition, id: CellId) -> String {
    let cell = partition.cell(id);
    match cell.zoom_parent {
        Some(parent) => {
            let local = partition
                .refined()
                .iter()
                .find(|r| r.parent == parent)
                .and_then(|r| r.cell_ids().position(|c| c == id))
                .unwrap_or(0);
            format!("{}.{}", parent.0 + 1, local + 1)
        }
        None => partition
            .grid_cell_of(&cell.centre())
            .map_or_else(|| format!("#{}", id.0), |g| (g.0 + 1).to_string()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_paper_numbers_its_states_with_x1_slowest_and_zoom_cells_after_their_parent() {
        let world = PAPER_ZOOM.world().expect("the shipped world parses");
        let p = &world.partition;
        assert_eq!(p.n_cells(), 33);
        let names: Vec<String> = p.cell_ids().map(|id| paper_label(p, id)).collect();
        assert_eq!(names[0], "1");
        assert_eq!(names[11], "12");
        assert_eq!(names[12], "13.1");
        assert_eq!(names[20], "13.9");
        assert_eq!(names[21], "14");
        assert_eq!(names[32], "25");
        assert_eq!(p.cell(CellId(0)).q, vec![-0.72, -0.72]);
    }
}
