//! Controllers with modes: which waypoint is next. A sound controller maps each winning cell of
//! the current mode to inputs that strictly decrease the worst-case steps-to-go (SCOTS's static
//! controller, one per mode, chained as a backward sequence of reach games); a plan follows an
//! existential shortest path and guarantees nothing. Sees only cell and input ids.

use std::sync::Arc;
use std::time::Instant;

use crate::abstraction::system::TransitionSystem;
use crate::abstraction::{Abstraction, InputId, InputSet};
use crate::bits::NodeSet;
use crate::error::{Error, Result};
use crate::space::grid::CellId;
use crate::synthesis::games::{plan_distance, reach, safety_outside};
use crate::synthesis::spec::{AbstractSpec, CellMask};

/// How the controller was obtained.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum SynthesisKind {
    /// Game-theoretically sound: safety (Algorithm 1) or reach games (Algorithm 2) per mode.
    Sound,
    /// The paper-like existential plan (THEORY.md 7.13): a shortest path through the waypoints,
    /// re-planned at every sampling instant. Not a guarantee.
    Plan,
}

impl SynthesisKind {
    /// The name used in worlds and reports.
    pub fn name(self) -> &'static str {
        match self {
            SynthesisKind::Sound => "sound",
            SynthesisKind::Plan => "plan",
        }
    }
}

/// One mode of the controller: the target that completes it and the steps-to-go of every node.
#[derive(Debug, Clone, PartialEq)]
pub struct Stage {
    /// The waypoint's label.
    pub label: String,
    /// Nodes that complete the stage: inside the waypoint, and winning for the next stage.
    pub target: NodeSet,
    /// Worst-case (sound) or shortest existential (plan) steps to the target; `None` outside the
    /// stage's domain. For safety: `Some(0)` on the winning set. Stages whose games are the same
    /// share one (the paper's sequence visits S1 eight times in a cycle).
    pub value: Arc<Values>,
}

impl Stage {
    /// The nodes with a value.
    pub fn domain_size(&self) -> usize {
        self.value.domain_size()
    }
}

/// The steps-to-go of every node, `None` where a stage has no controller: the narrowest unsigned
/// integer per node that holds the values (its largest value stands for `None`; a value never
/// exceeds the number of nodes), or for a safety controller its winning set itself (value 0 on
/// it). A time-delay model of 10^8 states keeps a byte per state and game; for DC-DC's 639,200
/// cells a `Vec<Option<u32>>` took as long to fill as the safety game to solve.
#[derive(Debug, Clone)]
pub enum Values {
    /// A value per node, `u32::MAX` for none.
    Steps(Vec<u32>),
    /// A value per node, `u16::MAX` for none.
    Steps16(Vec<u16>),
    /// A value per node, `u8::MAX` for none.
    Steps8(Vec<u8>),
    /// Value 0 on the members, none elsewhere.
    Winning(CellMask),
    /// Value 0 on the members, none elsewhere, as bits.
    WinningSet(NodeSet),
}

impl Values {
    const NONE: u32 = u32::MAX;

    /// The value of a node.
    #[inline]
    pub fn get(&self, node: usize) -> Option<u32> {
        match self {
            Values::Steps(steps) => Some(steps[node]).filter(|v| *v != Values::NONE),
            Values::Steps16(steps) => Some(steps[node]).filter(|v| *v != u16::MAX).map(u32::from),
            Values::Steps8(steps) => Some(steps[node]).filter(|v| *v != u8::MAX).map(u32::from),
            Values::Winning(mask) => mask[node].then_some(0),
            Values::WinningSet(set) => set.contains(node).then_some(0),
        }
    }

    /// Values of 16 bits (`u16::MAX` for none) in the narrowest representation: a byte per node
    /// when every value is below 255.
    pub fn narrowest(steps: Vec<u16>) -> Values {
        let largest = steps.iter().copied().filter(|v| *v != u16::MAX).max().unwrap_or(0);
        if largest < u16::from(u8::MAX) {
            Values::Steps8(steps.into_iter().map(|v| if v == u16::MAX { u8::MAX } else { v as u8 }).collect())
        } else {
            Values::Steps16(steps)
        }
    }

    /// The number of nodes.
    pub fn len(&self) -> usize {
        match self {
            Values::Steps(steps) => steps.len(),
            Values::Steps16(steps) => steps.len(),
            Values::Steps8(steps) => steps.len(),
            Values::Winning(mask) => mask.len(),
            Values::WinningSet(set) => set.len(),
        }
    }

    /// Whether there are no nodes.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The values, node by node.
    pub fn iter(&self) -> impl Iterator<Item = Option<u32>> + '_ {
        (0..self.len()).map(|c| self.get(c))
    }

    /// The values as options, node by node.
    pub fn to_vec(&self) -> Vec<Option<u32>> {
        self.iter().collect()
    }

    /// The nodes with a value (each representation read as a slice: on 10^8 states a `get`
    /// per node cost a second per stage).
    pub fn domain(&self) -> NodeSet {
        match self {
            Values::Steps(steps) => NodeSet::from_fn(steps.len(), |c| steps[c] != Values::NONE),
            Values::Steps16(steps) => NodeSet::from_fn(steps.len(), |c| steps[c] != u16::MAX),
            Values::Steps8(steps) => NodeSet::from_fn(steps.len(), |c| steps[c] != u8::MAX),
            Values::Winning(mask) => NodeSet::from_mask(mask),
            Values::WinningSet(set) => set.clone(),
        }
    }

    /// The number of nodes with a value.
    pub fn domain_size(&self) -> usize {
        match self {
            Values::Steps(steps) => steps.iter().filter(|v| **v != Values::NONE).count(),
            Values::Steps16(steps) => steps.iter().filter(|v| **v != u16::MAX).count(),
            Values::Steps8(steps) => steps.iter().filter(|v| **v != u8::MAX).count(),
            Values::Winning(mask) => mask.iter().filter(|m| **m).count(),
            Values::WinningSet(set) => set.count(),
        }
    }
}

/// Equal when every node has the same value, whatever the representation.
impl PartialEq for Values {
    fn eq(&self, other: &Values) -> bool {
        self.len() == other.len() && self.iter().eq(other.iter())
    }
}

impl From<Vec<Option<u32>>> for Values {
    fn from(values: Vec<Option<u32>>) -> Self {
        debug_assert!(!values.contains(&Some(Values::NONE)), "a value of u32::MAX steps");
        Values::Steps(values.into_iter().map(|v| v.unwrap_or(Values::NONE)).collect())
    }
}

/// The games a controller is synthesized with, on one representation of a model: the worklist
/// games on an explicit store ([`StoreGames`]), or the level-by-level games of the implicit
/// time-delay model ([`crate::synthesis::shift_games`]). Targets are sets of nodes; the avoided
/// set is the specification's, over cells (a node is avoided when its cell is).
pub trait Games {
    /// The model the games run on.
    fn system(&self) -> &dyn TransitionSystem;
    /// SCOTS's Algorithm 2: worst-case steps-to-go to `target`.
    fn reach(&self, target: &NodeSet, avoid: &[bool]) -> Result<Values>;
    /// The existential distance of the paper-like plan.
    fn plan(&self, target: &NodeSet, avoid: &[bool]) -> Result<Values>;
    /// SCOTS's Algorithm 1: the nodes some input keeps outside `avoid` forever.
    fn safety(&self, avoid: &[bool]) -> Result<Values>;
}

/// The worklist games of [`crate::synthesis::games`] on an explicit store whose nodes stand for
/// the cells `system.cell_of` says (the delay-free store: the cells themselves).
pub struct StoreGames<'a> {
    store: &'a Abstraction,
    system: &'a dyn TransitionSystem,
    /// Whether nodes are cells, so that the avoided cells need no lifting.
    nodes_are_cells: bool,
}

impl<'a> StoreGames<'a> {
    /// The games of the delay-free store, whose nodes are cells.
    pub fn delay_free(store: &'a Abstraction) -> Self {
        StoreGames { store, system: store, nodes_are_cells: true }
    }

    /// The games of a store whose node `k` is `system`'s node `k`.
    pub fn of(store: &'a Abstraction, system: &'a dyn TransitionSystem) -> Self {
        StoreGames { store, system, nodes_are_cells: false }
    }

    fn avoided_nodes<'m>(&self, avoid: &'m [bool]) -> std::borrow::Cow<'m, [bool]> {
        match self.nodes_are_cells {
            true => std::borrow::Cow::Borrowed(avoid),
            false => std::borrow::Cow::Owned(self.system.lift(avoid).to_mask()),
        }
    }
}

impl Games for StoreGames<'_> {
    fn system(&self) -> &dyn TransitionSystem {
        self.system
    }

    fn reach(&self, target: &NodeSet, avoid: &[bool]) -> Result<Values> {
        reach(self.store, &target.to_mask(), &self.avoided_nodes(avoid)).map(Values::from)
    }

    fn plan(&self, target: &NodeSet, avoid: &[bool]) -> Result<Values> {
        plan_distance(self.store, &target.to_mask(), &self.avoided_nodes(avoid)).map(Values::from)
    }

    fn safety(&self, avoid: &[bool]) -> Result<Values> {
        safety_outside(self.store, &self.avoided_nodes(avoid)).map(Values::Winning)
    }
}

/// A controller with one mode per waypoint (one mode for safety).
#[derive(Debug, Clone, PartialEq)]
pub struct Controller {
    /// How it was synthesized.
    pub kind: SynthesisKind,
    /// Whether the goal is safety (one mode, no targets).
    pub safety: bool,
    /// Whether the waypoint sequence repeats.
    pub repeat: bool,
    /// The modes, in the order they are visited.
    pub stages: Vec<Stage>,
    /// Outer iterations of the repeat fixed point (1 without repeat).
    pub iterations: usize,
    /// Games solved ([`SynthesisStats::games`]).
    pub games: usize,
    /// Wall-clock seconds of the synthesis.
    pub synth_secs: f64,
}

/// The games of a synthesis by their targets: a reach game (Algorithm 2, or the plan's distance)
/// is a function of its target and the fixed avoid set, so stages with equal targets (the
/// paper's sequence visits S1 four times in a cycle) take one solution, shared. Keeps the targets
/// of the current and the previous iteration of the repeat fixed point, at most two per stage.
#[derive(Default)]
struct SolvedGames {
    previous: Vec<(NodeSet, Arc<Values>)>,
    current: Vec<(NodeSet, Arc<Values>)>,
}

impl SolvedGames {
    /// The values of the game with `target`: a stored solution, or `solve()`, stored.
    fn value_of(&mut self, target: &NodeSet, solve: impl FnOnce() -> Result<Values>) -> Result<Arc<Values>> {
        let stored = |games: &[(NodeSet, Arc<Values>)]| {
            games.iter().find(|(t, _)| t == target).map(|(_, v)| Arc::clone(v))
        };
        if let Some(value) = stored(&self.current) {
            return Ok(value);
        }
        let value = match stored(&self.previous) {
            Some(value) => value,
            None => Arc::new(solve()?),
        };
        self.current.push((target.clone(), Arc::clone(&value)));
        Ok(value)
    }

    /// Ends an iteration: its games become the ones kept for the next.
    fn keep_last_iteration(&mut self) {
        self.previous = std::mem::take(&mut self.current);
    }
}

/// Where a repeating sequence may start a new cycle in the first stage: nodes of its domain off
/// its waypoint, and nodes on the waypoint with an input whose successors all (sound) or some
/// (plan) lie in its domain, because the next visit takes at least one step.
fn restart_set(system: &dyn TransitionSystem, first: &Stage, kind: SynthesisKind) -> NodeSet {
    let domain = first.value.domain();
    let mut restart = domain.clone();
    for node in first.target.iter().filter(|n| domain.contains(*n)) {
        let cell = CellId(node as u32);
        let can_restart = system.admissible_inputs(cell).any(|u| match kind {
            SynthesisKind::Sound => system.all_successors(cell, u, |s| domain.contains(s)),
            SynthesisKind::Plan => system.best_case(cell, u, |s| domain.contains(s).then_some(0)).is_some(),
        });
        if !can_restart {
            restart.remove(node);
        }
    }
    restart
}

/// The synthesis's figures.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SynthesisStats {
    /// `sound` or `plan`.
    pub kind: &'static str,
    /// Whether the result is a guarantee (sound synthesis on a sound abstraction is; a plan never is).
    pub guaranteed: bool,
    /// Cells winning in the first mode.
    pub winning_cells: usize,
    /// Number of modes.
    pub modes: usize,
    /// Cells winning per mode.
    pub winning_per_mode: Vec<usize>,
    /// Target cells per mode.
    pub target_cells_per_mode: Vec<usize>,
    /// Outer iterations of the repeat fixed point.
    pub iterations: usize,
    /// Games solved: stages (of any iteration) whose targets are equal share one.
    pub games: usize,
    /// Wall-clock seconds.
    pub synth_secs: f64,
}

impl Controller {
    /// Synthesizes a controller for the rounded specification; [`Error::Interrupted`] if a stop
    /// is requested ([`crate::interrupt`], polled by the games).
    ///
    /// [`Error::Interrupted`]: crate::Error::Interrupted
    pub fn synthesize(
        abstraction: &Abstraction,
        spec: &AbstractSpec,
        kind: SynthesisKind,
    ) -> Result<Controller> {
        Controller::synthesize_with(&StoreGames::delay_free(abstraction), spec, kind)
    }

    /// [`Controller::synthesize`] with the given games, whose nodes need not be cells: the
    /// specification's cell sets are lifted onto the nodes ([`TransitionSystem::lift`]).
    pub fn synthesize_with(
        games: &dyn Games,
        spec: &AbstractSpec,
        kind: SynthesisKind,
    ) -> Result<Controller> {
        let start = Instant::now();
        let system = games.system();
        let n_nodes = system.n_nodes();
        if spec.safety {
            let winning = games.safety(&spec.avoid)?;
            let stage =
                Stage { label: "safe".into(), target: NodeSet::new(n_nodes), value: Arc::new(winning) };
            return Ok(Controller {
                kind: SynthesisKind::Sound,
                safety: true,
                repeat: false,
                stages: vec![stage],
                iterations: 1,
                games: 1,
                synth_secs: start.elapsed().as_secs_f64(),
            });
        }
        let solve = |target: &NodeSet| match kind {
            SynthesisKind::Sound => games.reach(target, &spec.avoid),
            SynthesisKind::Plan => games.plan(target, &spec.avoid),
        };
        // Backward chain: stage k reaches T_k ∩ dom(stage k+1). With `repeat`, the last stage must
        // end where the next cycle can start: in dom(stage 0) off its waypoint, or on the waypoint
        // with an input that stays in dom(stage 0), since a new visit takes at least one step.
        // Iterate until that set stops shrinking (a greatest fixed point; all steps are monotone).
        let mut first_domain = NodeSet::full(n_nodes);
        let (mut iterations, mut games_solved) = (0, 0);
        let mut solved = SolvedGames::default();
        let stages = loop {
            iterations += 1;
            let mut stages: Vec<Stage> = Vec::with_capacity(spec.targets.len());
            let mut after = if spec.repeat { first_domain.clone() } else { NodeSet::full(n_nodes) };
            let task = crate::progress::Task::new("synthesis: reach games", spec.targets.len() as u64);
            for (target, label) in spec.targets.iter().zip(&spec.labels).rev() {
                task.advance(1);
                // Lifted stage by stage: on a model of 10^8 states each set is 13 MB.
                let effective = system.lift(target).and(&after);
                let value = solved.value_of(&effective, || {
                    games_solved += 1;
                    solve(&effective)
                })?;
                after = value.domain();
                stages.push(Stage { label: label.clone(), target: effective, value });
            }
            solved.keep_last_iteration();
            stages.reverse();
            if !spec.repeat {
                break stages;
            }
            let domain = restart_set(system, &stages[0], kind);
            if domain == first_domain {
                break stages;
            }
            first_domain = domain;
        };
        Ok(Controller {
            kind,
            safety: false,
            repeat: spec.repeat,
            stages,
            iterations,
            games: games_solved,
            synth_secs: start.elapsed().as_secs_f64(),
        })
    }

    /// Number of modes.
    ///
    /// (A repeating sequence may start its next cycle where `restart_set` allows.)
    pub fn n_modes(&self) -> usize {
        self.stages.len()
    }

    /// The steps-to-go of a cell in a mode.
    pub fn value(&self, mode: usize, cell: CellId) -> Option<u32> {
        self.stages.get(mode).and_then(|s| s.value.get(cell.index()))
    }

    /// Whether the cell completes the mode's waypoint.
    pub fn completes(&self, mode: usize, cell: CellId) -> bool {
        self.stages.get(mode).is_some_and(|s| s.target.contains(cell.index()))
    }

    /// The inputs the controller allows at a cell in a mode, with the steps-to-go each leads to
    /// (`1 + ` worst-case successor value for a sound controller, `1 + ` best-case for a plan),
    /// ascending by input. For safety: the safe inputs, with value 0.
    pub fn allowed_inputs(
        &self,
        system: &dyn TransitionSystem,
        mode: usize,
        cell: CellId,
    ) -> Vec<(InputId, u32)> {
        let Some(stage) = self.stages.get(mode) else {
            return Vec::new();
        };
        let Some(here) = stage.value.get(cell.index()) else {
            return Vec::new();
        };
        if self.safety {
            // The winning set read off the values (building a mask here made an export of every
            // cell quadratic: hours on the DC-DC's 639,200 cells).
            let winning = |s: usize| stage.value.get(s).is_some();
            return system
                .admissible_inputs(cell)
                .filter(|u| system.all_successors(cell, *u, winning))
                .map(|u| (u, 0))
                .collect();
        }
        // On the waypoint itself (value 0: only right after a repeating sequence wrapped round)
        // the next visit must take at least one step: any input that stays in the mode's domain.
        system
            .admissible_inputs(cell)
            .filter_map(|u| {
                let v = match self.kind {
                    SynthesisKind::Sound => system.worst_case(cell, u, |c| stage.value.get(c))?,
                    SynthesisKind::Plan => system.best_case(cell, u, |c| stage.value.get(c))?,
                };
                (v < here || here == 0).then_some((u, v + 1))
            })
            .collect()
    }

    /// The input applied at a cell in a mode: least steps-to-go, then the smallest |u| (infinity
    /// norm), then the lowest id. `None` if the cell is outside the mode's domain.
    ///
    /// A plan's steps-to-go is a best case, which many inputs share (any input whose successors
    /// include a closer cell). Among those it prefers the input whose nominal successor (the
    /// cell of x(tau, s, u), the reach box's centre) is closest to the waypoint, as a planner
    /// reading the abstraction's most likely edge would; then the closest worst successor.
    pub fn choose(
        &self,
        system: &dyn TransitionSystem,
        inputs: &InputSet,
        mode: usize,
        cell: CellId,
    ) -> Option<(InputId, u32)> {
        let magnitude = |u: InputId| inputs.input(u).iter().map(|v| v.abs()).fold(0.0, f64::max);
        let plan_spread = |u: InputId| match self.kind {
            SynthesisKind::Sound => (0, 0),
            SynthesisKind::Plan => {
                let value = &self.stages[mode].value;
                let nominal =
                    system.nominal_successor(cell, u).and_then(|s| value.get(s.index())).unwrap_or(u32::MAX);
                (nominal, system.worst_case(cell, u, |c| value.get(c)).unwrap_or(u32::MAX))
            }
        };
        self.allowed_inputs(system, mode, cell).into_iter().min_by(|a, b| {
            a.1.cmp(&b.1)
                .then(plan_spread(a.0).cmp(&plan_spread(b.0)))
                .then(magnitude(a.0).total_cmp(&magnitude(b.0)))
                .then(a.0.cmp(&b.0))
        })
    }

    /// The synthesis's figures.
    pub fn stats(&self) -> SynthesisStats {
        SynthesisStats {
            kind: self.kind.name(),
            guaranteed: self.kind == SynthesisKind::Sound,
            winning_cells: self.stages.first().map_or(0, Stage::domain_size),
            modes: self.n_modes(),
            winning_per_mode: self.stages.iter().map(Stage::domain_size).collect(),
            target_cells_per_mode: self.stages.iter().map(|s| s.target.count()).collect(),
            iterations: self.iterations,
            games: self.games,
            synth_secs: self.synth_secs,
        }
    }

    /// Writes the controller as JSON: per mode, each winning node's allowed inputs and
    /// steps-to-go, with the labels of [`ExportLabels`]; only a sound controller on a sound
    /// abstraction is exported as `"guaranteed": true`. Sealed with a checksum as its last member
    /// ([`crate::output::seal`]), which [`Controller::import_json`] verifies.
    pub fn export_json(
        &self,
        out: &mut dyn std::io::Write,
        system: &dyn TransitionSystem,
        inputs: &InputSet,
        labels: &ExportLabels<'_>,
    ) -> std::io::Result<()> {
        crate::output::seal(out, |out| self.write_document(out, system, inputs, labels))
    }

    fn write_document(
        &self,
        out: &mut dyn std::io::Write,
        system: &dyn TransitionSystem,
        inputs: &InputSet,
        labels: &ExportLabels<'_>,
    ) -> std::io::Result<()> {
        // Streamed, node by node: a time-delay controller lists millions of (node, input) rows,
        // far too many to build as one JSON value in memory first.
        let head = serde_json::json!({
            "format": FORMAT,
            "version": crate::output::export_version(FORMAT),
            "kind": self.kind.name(),
            "guaranteed": self.kind == SynthesisKind::Sound && labels.sound_abstraction,
            "safety": self.safety,
            "repeat": self.repeat,
            "nodes": labels.nodes,
            "fingerprint": labels.fingerprint,
        });
        let head = serde_json::to_string(&head)?;
        write!(out, "{},\"modes\":[", head.trim_end_matches('}'))?;
        for (mode, stage) in self.stages.iter().enumerate() {
            write!(
                out,
                "{}{{\"mode\":{mode},\"waypoint\":{},\"cells\":[",
                if mode > 0 { "," } else { "" },
                serde_json::to_string(&stage.label)?
            )?;
            let mut first = true;
            for cell in (0..system.n_nodes() as u32).map(CellId) {
                let Some(value) = stage.value.get(cell.index()) else { continue };
                write!(
                    out,
                    "{}{{\"cell\":{},\"steps_to_go\":{value},\"target\":{},\"inputs\":[",
                    if first { "" } else { "," },
                    cell.0,
                    stage.target.contains(cell.index())
                )?;
                first = false;
                for (k, (u, v)) in self.allowed_inputs(system, mode, cell).into_iter().enumerate() {
                    let sep = if k > 0 { "," } else { "" };
                    write!(
                        out,
                        "{sep}{{\"input\":{},\"u\":{},\"steps_to_go\":{v}}}",
                        u.0,
                        serde_json::to_string(inputs.input(u))?
                    )?;
                }
                write!(out, "]}}")?;
            }
            write!(out, "]}}")?;
        }
        writeln!(out, "]}}")
    }
}

/// The controller export's format name.
pub const FORMAT: &str = "symbench-controller";

/// What a controller export says about the world it was made for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExportLabels<'a> {
    /// What the nodes are: `"cells"`, or `"time-delay states"` (ids of the model's export).
    pub nodes: &'a str,
    /// The world's fingerprint (`job::synthesize::fingerprint`): `run --controller` refuses an
    /// export made for another world.
    pub fingerprint: &'a str,
    /// Whether the abstraction it was synthesized on is sound.
    pub sound_abstraction: bool,
}

/// The parts of an export that `import_json` reads (serde skips the rest, the allowed inputs,
/// which follow from the values and the model).
#[derive(serde::Deserialize)]
struct ExportDoc {
    fingerprint: Option<String>,
    kind: String,
    safety: bool,
    repeat: bool,
    modes: Vec<ExportMode>,
}

#[derive(serde::Deserialize)]
struct ExportMode {
    waypoint: String,
    cells: Vec<ExportCell>,
}

#[derive(serde::Deserialize)]
struct ExportCell {
    cell: u64,
    steps_to_go: u32,
    target: bool,
}

impl Controller {
    /// A controller read back from its export (`run --controller`): the export must verify
    /// ([`crate::output::verify_export`]: format, version, checksum), the world's fingerprint
    /// must match, and every node must be one of the model's `n_nodes`.
    pub fn import_json(text: &str, fingerprint: &str, n_nodes: usize) -> Result<Controller> {
        let header = crate::output::verify_export(text).map_err(|e| Error::invalid("controller", e))?;
        if header.format != FORMAT {
            return Err(Error::invalid(
                "controller",
                format!("is a {} export, not a {FORMAT} export", header.format),
            ));
        }
        let doc: ExportDoc = serde_json::from_str(text)
            .map_err(|e| Error::invalid("controller", format!("is corrupted ({e})")))?;
        let theirs = doc.fingerprint.unwrap_or_default();
        if theirs != fingerprint {
            return Err(Error::invalid(
                "controller",
                format!(
                    "was exported for another world (fingerprint {theirs:?}, this world's is {fingerprint}): export it again with `synth --export`"
                ),
            ));
        }
        let kind = match doc.kind.as_str() {
            "sound" => SynthesisKind::Sound,
            "plan" => SynthesisKind::Plan,
            other => return Err(Error::invalid("controller", format!("has an unknown kind {other:?}"))),
        };
        let stages = doc.modes.into_iter().map(|m| import_stage(m, n_nodes)).collect::<Result<Vec<_>>>()?;
        Ok(Controller {
            kind,
            safety: doc.safety,
            repeat: doc.repeat,
            stages,
            iterations: 0,
            games: 0,
            synth_secs: 0.0,
        })
    }
}

/// One mode of an export: its waypoint and every listed node's steps-to-go and target flag.
fn import_stage(mode: ExportMode, n_nodes: usize) -> Result<Stage> {
    let mut value = vec![None; n_nodes];
    let mut target = NodeSet::new(n_nodes);
    for cell in mode.cells {
        let id = usize::try_from(cell.cell).ok().filter(|c| *c < n_nodes).ok_or_else(|| {
            Error::invalid(
                "controller",
                format!("is corrupted: node {} is not one of the model's {n_nodes}", cell.cell),
            )
        })?;
        if cell.steps_to_go == u32::MAX {
            return Err(Error::invalid(
                "controller",
                format!("is corrupted: node {} has steps_to_go {} (u32::MAX)", cell.cell, cell.steps_to_go),
            ));
        }
        value[id] = Some(cell.steps_to_go);
        if cell.target {
            target.insert(id);
        }
    }
    Ok(Stage { label: mode.waypoint, target, value: Arc::new(value.into()) })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::space::quantize::{CellSet, Quantizer};
    use crate::synthesis::games::fixtures::game;

    /// Both representations read alike, and compare equal when every cell's value is the same.
    #[test]
    fn values_read_alike_in_both_representations() {
        let winning = Values::Winning(vec![true, false, true]);
        let steps = Values::from(vec![Some(0), None, Some(0)]);
        assert_eq!((winning.get(0), winning.get(1), winning.get(2)), (Some(0), None, Some(0)));
        assert_eq!(winning, steps);
        assert_eq!(steps.to_vec(), vec![Some(0), None, Some(0)]);
        assert_ne!(winning, Values::from(vec![Some(0), None, Some(1)]));
        assert_ne!(winning, Values::from(vec![Some(0), None]));
        assert_eq!(Values::from(vec![Some(u32::MAX - 1)]).get(0), Some(u32::MAX - 1));
    }

    fn spec(targets: &[&[usize]], repeat: bool) -> AbstractSpec {
        AbstractSpec {
            avoid: vec![false; 6],
            targets: targets.iter().map(|t| (0..6).map(|i| t.contains(&i)).collect()).collect(),
            labels: (0..targets.len()).map(|i| format!("T{i}")).collect(),
            repeat,
            safety: false,
        }
    }

    fn inputs() -> InputSet {
        let axis = Quantizer::uniform(1.0).expect("valid").axis(-0.5, 1.5, CellSet::LevelsInX);
        InputSet::product(&[axis.expect("axis")]).expect("inputs")
    }

    #[test]
    fn sequence_chains_backwards() {
        let g = game();
        // T0 = {1}, then T1 = {0}: stage 0 may only end in cells winning for stage 1.
        let c = Controller::synthesize(&g, &spec(&[&[1], &[0]], false), SynthesisKind::Sound)
            .expect("not interrupted");
        assert_eq!(c.stages[1].value.to_vec(), vec![Some(0), Some(1), Some(2), None, Some(2), None]);
        assert_eq!(c.stages[0].value.to_vec(), vec![None, Some(0), None, None, Some(1), None]);
        assert_eq!(c.choose(&g, &inputs(), 0, CellId(4)), Some((InputId(1), 1)));
        // T0 = {3} is not winning for stage 1 (a trap), so nothing wins stage 0.
        let c = Controller::synthesize(&g, &spec(&[&[3], &[0]], false), SynthesisKind::Sound)
            .expect("not interrupted");
        assert_eq!(c.stats().winning_cells, 0);
        // The plan accepts cell 3 (its input 1 may reach 0).
        let p = Controller::synthesize(&g, &spec(&[&[3], &[0]], false), SynthesisKind::Plan)
            .expect("not interrupted");
        assert_eq!(p.stages[0].value.get(3), Some(0));
        assert!(!p.stats().guaranteed);
    }

    /// Stages with equal targets share one game, and every stage's values are those of a game
    /// solved afresh on its target, in sequences and repeating ones, sound and plan.
    #[test]
    fn stages_with_equal_targets_share_one_game() {
        let g = game();
        let avoid = vec![false; 6];
        // {0} three times: one game. {1}, {0}, {1}, {0}: {0}, then {1}, then the empty target
        // twice (cell 1 is not winning for stage 2 after {1}'s domain {1, 4}), three games.
        for (targets, games) in [(&[&[0][..], &[0], &[0]][..], 1), (&[&[1][..], &[0], &[1], &[0]][..], 3)] {
            let c = Controller::synthesize(&g, &spec(targets, false), SynthesisKind::Sound)
                .expect("not interrupted");
            assert_eq!((c.stats().games, c.n_modes()), (games, targets.len()), "{targets:?}");
        }
        let specs = [
            spec(&[&[1], &[0], &[1], &[0]], false),
            spec(&[&[0], &[2], &[0]], true),
            spec(&[&[0], &[0]], true),
        ];
        for (spec, kind) in specs.iter().flat_map(|s| [(s, SynthesisKind::Sound), (s, SynthesisKind::Plan)]) {
            let c = Controller::synthesize(&g, spec, kind).expect("not interrupted");
            for stage in &c.stages {
                let fresh = match kind {
                    SynthesisKind::Sound => {
                        crate::synthesis::games::reach(&g, &stage.target.to_mask(), &avoid)
                    }
                    SynthesisKind::Plan => {
                        crate::synthesis::games::plan_distance(&g, &stage.target.to_mask(), &avoid)
                    }
                };
                assert_eq!(
                    stage.value.to_vec(),
                    fresh.expect("not interrupted"),
                    "{kind:?}, {}",
                    stage.label
                );
            }
            assert!(c.stats().games <= c.n_modes() * c.stats().iterations);
        }
    }

    #[test]
    fn repeat_is_a_greatest_fixed_point() {
        let g = game();
        // {1} then {0} forever: from 0 nothing leads back to 1, so the cycle is not winnable.
        let c = Controller::synthesize(&g, &spec(&[&[1], &[0]], true), SynthesisKind::Sound)
            .expect("not interrupted");
        assert_eq!(c.stats().winning_cells, 0);
        // {1} forever is not: cell 1's only input leads to 0, outside the domain, so no second
        // visit can start (a plain reach game would call cells 1 and 4 winning).
        let c =
            Controller::synthesize(&g, &spec(&[&[1]], true), SynthesisKind::Sound).expect("not interrupted");
        assert_eq!(c.stats().winning_cells, 0);
        assert_eq!(
            Controller::synthesize(&g, &spec(&[&[1]], false), SynthesisKind::Sound)
                .expect("not interrupted")
                .stats()
                .winning_cells,
            2
        );
        // {0} forever is winnable from 0, 1, 2 and 4 (0 stays in 0).
        let c =
            Controller::synthesize(&g, &spec(&[&[0]], true), SynthesisKind::Sound).expect("not interrupted");
        assert_eq!(c.stats().winning_per_mode, vec![4]);
        // On the waypoint right after a wrap, the controller takes the input that stays.
        assert_eq!(c.choose(&g, &inputs(), 0, CellId(0)), Some((InputId(0), 1)));
    }

    /// An export reads back as the same controller; another fingerprint, version or a corrupted
    /// node is refused.
    #[test]
    fn exports_round_trip_and_mismatches_are_refused() {
        let g = game();
        let c = Controller::synthesize(&g, &spec(&[&[1], &[0]], false), SynthesisKind::Sound)
            .expect("not interrupted");
        let labels = ExportLabels { nodes: "cells", fingerprint: "abc", sound_abstraction: true };
        let mut out = Vec::new();
        c.export_json(&mut out, &g, &inputs(), &labels).expect("export");
        let text = String::from_utf8(out).expect("utf-8");
        let back = Controller::import_json(&text, "abc", 6).expect("import");
        assert_eq!(back.stages, c.stages);
        assert_eq!((back.kind, back.safety, back.repeat), (c.kind, c.safety, c.repeat));
        assert!(Controller::import_json(&text, "abd", 6).is_err());
        assert!(Controller::import_json(&text, "abc", 3).is_err(), "node 4 of 3");
        let import =
            |text: &str| Controller::import_json(text, "abc", 6).map(|_| ()).map_err(|e| e.to_string());
        let message = import(&text.replace("\"version\":2", "\"version\":3")).expect_err("version");
        assert!(message.contains("version 3; this symbench reads version 2"), "{message}");
        let message = import(&text[..text.len() / 2]).expect_err("truncated");
        assert!(message.contains("truncated"), "{message}");
        // An edit that keeps the JSON valid and every node in range: only the checksum sees it.
        let edited = text.replacen("\"steps_to_go\":1", "\"steps_to_go\":0", 1);
        assert_ne!(edited, text);
        let message = import(&edited).expect_err("edited");
        assert!(message.contains("does not match its checksum"), "{message}");
        // A value that would read as "no value" is refused even with a valid checksum.
        let reseal = |text: &str| {
            let body = format!("{}}}", &text[..text.rfind(",\n  \"checksum\"").expect("sealed")]);
            let mut out = Vec::new();
            crate::output::seal(&mut out, |w| w.write_all(body.as_bytes())).expect("seal");
            String::from_utf8(out).expect("utf-8")
        };
        assert_eq!(reseal(&text).trim_end(), text.trim_end(), "resealing an export gives it back");
        let huge = reseal(&text.replacen("\"steps_to_go\":1", "\"steps_to_go\":4294967295", 1));
        let message = import(&huge).expect_err("u32::MAX steps");
        assert!(message.contains("has steps_to_go 4294967295"), "{message}");
    }

    #[test]
    fn ties_prefer_small_inputs() {
        // Two inputs with the same worst case: the one nearer zero wins.
        let g = Abstraction::from_transitions(2, 2, &[(1, 0, vec![0]), (1, 1, vec![0])]).expect("game");
        let s = AbstractSpec {
            avoid: vec![false; 2],
            targets: vec![vec![true, false]],
            labels: vec!["T".into()],
            repeat: false,
            safety: false,
        };
        let c = Controller::synthesize(&g, &s, SynthesisKind::Sound).expect("not interrupted");
        // inputs() has levels 0 and 1: input 0 is u = 0.
        assert_eq!(c.choose(&g, &inputs(), 0, CellId(1)), Some((InputId(0), 1)));
    }
}
