//! The time-delay symbolic model of Section 5 (eq. (13)-(17), Theorem 2) in the sound form of
//! THEORY.md 9, for eq. (21): `x_j' = f_j(x, u(t - r)) + alpha x_j(t - Theta)` with `Theta` and
//! `r` whole numbers of sampling periods.
//!
//! **State.** `(c; l_0, ..., l_{N-1}; p_1, ..., p_d)` with `N = Theta / tau` history segments and
//! `d = r / tau` pending inputs: `c` is the cell of `x(t)`, `l_i` the level (a lattice interval,
//! [`levels`]) that bounds `x_j` on the segment `[t - Theta + i tau, t - Theta + (i + 1) tau]`,
//! and `p_1..p_d` the inputs sent but not yet applied, oldest first ([`state`]).
//!
//! **Relation.** A concrete state at `t = k tau`, a history on `[t - Theta, t]` with its pending
//! inputs, is related to `(c; l; p)` when `x(t) ∈ c`, `x_j(s) ∈ l_i` on every segment `i`, and
//! the pending inputs are equal. The older knots enter only through the ranges of `x_j` around
//! them, which is all the transition reads (a sound quotient of THEORY.md 9.3's knot tuples).
//!
//! **Transition under the chosen input `u`.** The applied input is `p_1` (`u` itself when
//! `d = 0`); the delayed term over the period is a disturbance in `alpha · l_0`; the growth bound
//! with that disturbance plus `abstraction.disturbance` gives the box of `x(t + tau)` and, at every
//! RK4 substep, the reach tube, whose range of `x_j` (widened by the motion between substeps)
//! rounds outward to the new segment's level `l_new` (THEORY.md 9.10 (b)). The successors are
//! `(c'; l_1, ..., l_{N-1}, l_new; p_2, ..., p_d, u)` for every cell `c'` meeting the box, and `u` is
//! inadmissible when the box leaves the domain. With `Theta = 0` the term `alpha x_j(t)` is part
//! of the instantaneous dynamics ([`rule::DelayedDynamics`]) and there are no segments.
//!
//! The paper's eq. (17) as printed is the labelled UNSOUND variant ([`params::DelayRule`]).

pub mod params;
pub mod levels;
pub mod spline;
pub mod state;
pub mod rule;
mod validation;
pub mod cell_hull;
mod build;
mod dense;
pub mod export;

use crate::abstraction::inputs::InputId;
use crate::abstraction::shift_register::ShiftRegister;
use crate::abstraction::store::{Abstraction, AbstractionStats};
use crate::abstraction::system::TransitionSystem;
use crate::bits::NodeSet;
use crate::math::BoxN;
use crate::model::delays::InitialHistory;
use crate::space::grid::{CellId, Partition};

use levels::{LevelLattice, LevelTable};
use params::{DelayRule, DelaySteps};
use state::{KeyMap, StateCodec, StateId, StateView};

/// Where a run starts: x(0), the initial history ξ0 on `[-Theta, 0]` and the input applied
/// before the first command arrives (every pending input at time 0).
#[derive(Debug, Clone, Copy)]
pub struct InitialCondition<'a> {
    /// x(0).
    pub x0: &'a [f64],
    /// ξ0.
    pub history: &'a InitialHistory,
    /// The input applied on `[0, r)`.
    pub initial_input: &'a [f64],
}

/// One computed period, shared by every state with the same step key.
#[derive(Debug, Clone, PartialEq)]
pub struct CachedStep {
    /// The over-approximation of `x(t + tau)`.
    pub reach: BoxN,
    /// The new segment's level id (sound rule with Theta > 0).
    pub new_level: Option<u32>,
    /// The range of `x_j` over the reach tube, before rounding.
    pub tube: Option<(f64, f64)>,
    /// Whether the box lies in the domain (or meets it, with clipping).
    pub admissible: bool,
}

/// Figures of one time-delay model.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct TimeDelayStats {
    /// Abstract states reachable from the initial state.
    pub states: usize,
    /// THEORY.md 9.8's bound on the explicit knot tuples, `|cells|^K |inputs|^d`.
    pub state_bound_knots: f64,
    /// Number of inputs.
    pub inputs: usize,
    /// Transitions (state, input, successor state).
    pub transitions: usize,
    /// Pairs (state, input) with at least one successor.
    pub admissible_pairs: usize,
    /// Admissible pairs whose successors include the state itself.
    pub self_loops: usize,
    /// Distinct one-period boxes computed (step keys).
    pub steps_computed: usize,
    /// Distinct levels of the delayed component.
    pub levels: usize,
    /// Wall-clock seconds of the build.
    pub build_secs: f64,
    /// Worker threads.
    pub threads: usize,
    /// States built per second.
    pub states_per_sec: f64,
    /// Bytes of the transition store.
    pub store_bytes: usize,
    /// Store and state index bytes per state.
    pub bytes_per_state: f64,
    /// The estimate the memory budget is checked against, bytes.
    pub estimated_peak_bytes: u64,
}

/// How a time-delay model holds its states and transitions.
#[derive(Debug, Clone)]
pub enum Nodes {
    /// The reachable states, hash-consed by packed key, and their transitions in a store whose
    /// node `k` is state `k` (per-state levels, the paper's rule).
    Explicit {
        /// Packed key per state.
        keys: Vec<u128>,
        /// State id per packed key.
        index: KeyMap<u32>,
        /// The transitions.
        store: Abstraction,
    },
    /// Every state `(cell; pending inputs)`, computed from the delay-free relation of (cell,
    /// applied inputs) and never stored (per-cell or global levels, or Theta = 0; THEORY.md
    /// 9.11 (a)).
    Implicit(ShiftRegister),
}

impl Nodes {
    /// `"explicit"` or `"implicit"`, for reports.
    pub fn name(&self) -> &'static str {
        match self {
            Nodes::Explicit { .. } => "explicit",
            Nodes::Implicit(_) => "implicit",
        }
    }
}

/// The time-delay model: its states, either the part reachable from the initial state with an
/// explicit transition store (whose node `k` is state `k`, so the games of `synthesis` run on it
/// unchanged) or all of them as an implicit shift register ([`Nodes`]).
#[derive(Debug, Clone)]
pub struct TimeDelayModel {
    rule: DelayRule,
    steps: DelaySteps,
    lattice: LevelLattice,
    codec: StateCodec,
    step_codec: StateCodec,
    levels: LevelTable,
    steps_cache: KeyMap<CachedStep>,
    /// Per cell, the level id of its hull `W(c)` ([`PerCell`](params::SegmentRanges::PerCell)).
    cell_levels: Option<Vec<u32>>,
    /// Per cell, the level ids of the lags its periods read, oldest first (per cell or global).
    cell_reads: Option<Vec<Vec<u32>>>,
    initial: StateId,
    nodes: Nodes,
    /// The predictor's pending inputs at time 0, oldest first, when the controller predicts
    /// (its implicit model then has only the periods solved exactly).
    predictor_pending: Option<Vec<InputId>>,
    stats: TimeDelayStats,
}

/// The packed key of the period a state takes under a chosen input: (cell, oldest level, applied
/// input) for the sound rule, which sees no more (THEORY.md 9.5), and (every knot cell, input)
/// for the paper's.
fn step_key(rule: DelayRule, step_codec: &StateCodec, view: &StateView, input: InputId) -> u128 {
    match rule {
        DelayRule::Sound => {
            step_codec.pack_parts(view.newest, &view.older[..view.older.len().min(1)], &[view.applied(input)])
        }
        DelayRule::PaperLiteral { .. } => step_codec.pack_parts(view.newest, &view.older, &[input]),
    }
}

/// The entry a successor appends to the older entries when it lands in `cell` (THEORY.md 9.6):
/// the new segment's level (per state), the cell's hull level (per cell), or the old newest
/// cell (the paper's knots).
fn appended_entry(
    rule: DelayRule,
    cell_levels: Option<&[u32]>,
    view: &StateView,
    step: &CachedStep,
    cell: CellId,
) -> Option<u32> {
    match (rule, cell_levels) {
        (DelayRule::PaperLiteral { .. }, _) => (!view.older.is_empty()).then_some(view.newest.0),
        (DelayRule::Sound, Some(levels)) => Some(levels[cell.index()]),
        (DelayRule::Sound, None) => step.new_level,
    }
}

impl TimeDelayModel {
    /// How the states and transitions are held.
    pub fn nodes(&self) -> &Nodes {
        &self.nodes
    }

    /// With the predictor (`delay_controller = "predictor"`), its inner model and the pending
    /// inputs at time 0 (all `d` of them; the inner model keeps the last periods).
    pub fn predictor(&self) -> Option<(&ShiftRegister, &[InputId])> {
        match (&self.nodes, &self.predictor_pending) {
            (Nodes::Implicit(register), Some(pending)) => Some((register, pending)),
            _ => None,
        }
    }

    /// How the model is held, for reports: `"explicit"`, `"implicit"`, or `"predictor"` (the
    /// predictor's inner implicit model).
    pub fn representation(&self) -> &'static str {
        match self.predictor_pending {
            Some(_) => "predictor",
            None => self.nodes.name(),
        }
    }

    /// The explicit transition store, if the model has one.
    pub fn explicit_store(&self) -> Option<&Abstraction> {
        match &self.nodes {
            Nodes::Explicit { store, .. } => Some(store),
            Nodes::Implicit(_) => None,
        }
    }

    /// Number of states.
    pub fn n_states(&self) -> usize {
        match &self.nodes {
            Nodes::Explicit { keys, .. } => keys.len(),
            Nodes::Implicit(register) => register.n_nodes(),
        }
    }

    /// The initial state.
    pub fn initial(&self) -> StateId {
        self.initial
    }

    /// A state, unpacked.
    pub fn state(&self, id: StateId) -> StateView {
        match &self.nodes {
            Nodes::Explicit { keys, .. } => self.codec.unpack(keys[id.index()]),
            Nodes::Implicit(register) => {
                let newest = register.cell_of(id.node());
                let older = self.cell_reads.as_ref().map_or_else(Vec::new, |r| r[newest.index()].clone());
                StateView { newest, older, pending: register.pending(id.node()) }
            }
        }
    }

    /// The cell of a state's newest knot.
    pub fn newest(&self, id: StateId) -> CellId {
        match &self.nodes {
            Nodes::Explicit { .. } => self.state(id).newest,
            Nodes::Implicit(register) => register.cell_of(id.node()),
        }
    }

    /// The transition rule.
    pub fn rule(&self) -> DelayRule {
        self.rule
    }

    /// Whether the model is sound by construction (the sound rule; the caller checks that the
    /// delay-free parameters are sound too).
    pub fn is_sound(&self) -> bool {
        self.rule.is_sound()
    }

    /// The delays in periods.
    pub fn steps(&self) -> DelaySteps {
        self.steps
    }

    /// The interval of `x_j` a level id stands for.
    pub fn level_interval(&self, level: u32) -> (f64, f64) {
        self.lattice.interval(self.levels.level(level))
    }

    /// The level lattice.
    pub fn lattice(&self) -> LevelLattice {
        self.lattice
    }

    /// The build's figures.
    pub fn stats(&self) -> &TimeDelayStats {
        &self.stats
    }

    /// The figures of the transition relation over states, in the form of a store's (for an
    /// implicit model, counted from its delay-free relation: nothing of it is stored).
    pub fn relation_stats(&self) -> AbstractionStats {
        let s = &self.stats;
        let pre_secs = self.explicit_store().map_or(0.0, |store| store.stats().pre_secs);
        AbstractionStats {
            cells: s.states,
            inputs: s.inputs,
            transitions: s.transitions,
            admissible_pairs: s.admissible_pairs,
            self_loops: s.self_loops,
            build_secs: s.build_secs,
            pre_secs,
            threads: s.threads,
            pairs_per_sec: (s.states * s.inputs) as f64 / s.build_secs.max(1e-12),
            store_bytes: s.store_bytes,
        }
    }

    /// The period computed for a state under a chosen input (its box, tube and new level).
    pub fn step(&self, state: StateId, input: InputId) -> Option<&CachedStep> {
        self.steps_cache.get(&self.period_key(state, input))
    }

    /// The key of the period a state takes under a chosen input: (cell, the levels it reads,
    /// the inputs the plant applies) for the implicit model ([`step_key`] otherwise).
    fn period_key(&self, state: StateId, input: InputId) -> u128 {
        let view = self.state(state);
        match &self.nodes {
            Nodes::Explicit { .. } => step_key(self.rule, &self.step_codec, &view, input),
            Nodes::Implicit(register) => {
                let window = register.shape().window_inputs(register.window(state.node(), input).index());
                self.step_codec.pack_parts(view.newest, &view.older, &window)
            }
        }
    }

    /// The inputs the plant applies over the period a state takes under a chosen input, oldest
    /// first: the oldest pending one (or the chosen one without an input delay), and the next
    /// when the input delay is not a whole number of periods.
    pub fn applied_window(&self, state: StateId, input: InputId) -> Vec<InputId> {
        match &self.nodes {
            Nodes::Explicit { .. } => vec![self.state(state).applied(input)],
            Nodes::Implicit(register) => {
                register.shape().window_inputs(register.window(state.node(), input).index())
            }
        }
    }

    /// The state the controller moves to after choosing `input` at `state` and measuring `cell`
    /// at the next sampling instant: `None` when that is not a listed successor.
    pub fn successor(&self, state: StateId, input: InputId, cell: CellId) -> Option<StateId> {
        let (keys_index, store) = match &self.nodes {
            Nodes::Implicit(register) => {
                return register.successor(state.node(), input, cell).map(StateId::of_node);
            }
            Nodes::Explicit { index, store, .. } => (index, store),
        };
        let view = self.state(state);
        let step = self.step(state, input)?;
        let new_entry = appended_entry(self.rule, self.cell_levels.as_deref(), &view, step, cell);
        let key = self.codec.pack(&view.shifted(cell, new_entry, input));
        let id = StateId(*keys_index.get(&key)?);
        store.post(state.node(), input).contains(id.node()).then_some(id)
    }

    /// The range of `x_j` that a successor landing in `cell` keeps for its newest history
    /// segment (the sound rule with Theta > 0): the step's tube level, or the cell's hull. The
    /// checker verifies the concrete new segment against it.
    pub fn successor_segment(&self, key: &StateView, step: &CachedStep, cell: CellId) -> Option<(f64, f64)> {
        match self.rule {
            DelayRule::Sound => appended_entry(self.rule, self.cell_levels.as_deref(), key, step, cell)
                .map(|level| self.level_interval(level)),
            DelayRule::PaperLiteral { .. } => None,
        }
    }

    /// The knots a state stands for, oldest first, each as the box it implies: the newest is
    /// its cell; an older knot of the sound rule lies in the domain with `x_j` in the levels of
    /// the segments around it; the paper rule keeps every knot's cell.
    pub fn knot_boxes(&self, state: StateId, partition: &Partition) -> Vec<BoxN> {
        let view = self.state(state);
        let newest = partition.cell(view.newest).bounds();
        let older = match self.rule {
            DelayRule::PaperLiteral { .. } => {
                view.older.iter().map(|c| partition.cell(CellId(*c)).bounds()).collect::<Vec<_>>()
            }
            DelayRule::Sound => {
                let domain = partition.domain();
                let j = self.steps.component;
                (0..view.older.len())
                    .map(|k| {
                        let mut b = domain.clone();
                        let (mut lo, mut hi) = self.level_interval(view.older[k]);
                        if k > 0 {
                            let (l, h) = self.level_interval(view.older[k - 1]);
                            lo = lo.max(l);
                            hi = hi.min(h);
                        }
                        b.lo[j] = b.lo[j].max(lo);
                        b.hi[j] = b.hi[j].min(hi).max(b.lo[j]);
                        b
                    })
                    .collect()
            }
        };
        older.into_iter().chain(std::iter::once(newest)).collect()
    }

    /// Every computed period with its step key, in key order: for the sound rule
    /// `(cell, [oldest level], [applied input])`, for the paper rule `(cell, older knots,
    /// [input])`.
    pub fn step_entries(&self) -> Vec<(StateView, &CachedStep)> {
        let mut entries: Vec<(u128, &CachedStep)> = self.steps_cache.iter().map(|(k, v)| (*k, v)).collect();
        entries.sort_unstable_by_key(|(k, _)| *k);
        entries.into_iter().map(|(k, v)| (self.step_codec.unpack(k), v)).collect()
    }
}

impl TransitionSystem for TimeDelayModel {
    fn n_nodes(&self) -> usize {
        self.n_states()
    }

    fn n_inputs(&self) -> usize {
        self.stats.inputs
    }

    fn cell_of(&self, node: CellId) -> CellId {
        self.newest(StateId::of_node(node))
    }

    fn is_admissible(&self, node: CellId, input: InputId) -> bool {
        match &self.nodes {
            Nodes::Explicit { store, .. } => store.is_admissible(node, input),
            Nodes::Implicit(register) => register.is_admissible(node, input),
        }
    }

    fn for_each_successor(&self, node: CellId, input: InputId, f: &mut dyn FnMut(CellId)) {
        match &self.nodes {
            Nodes::Explicit { store, .. } => store.post(node, input).iter().for_each(f),
            Nodes::Implicit(register) => register.for_each_successor(node, input, f),
        }
    }

    fn nominal_successor(&self, node: CellId, input: InputId) -> Option<CellId> {
        match &self.nodes {
            Nodes::Explicit { store, .. } => store.nominal_successor(node, input),
            Nodes::Implicit(register) => register.nominal_successor(node, input),
        }
    }

    fn lift(&self, cells: &[bool]) -> NodeSet {
        match &self.nodes {
            Nodes::Explicit { keys, .. } => {
                NodeSet::from_fn(keys.len(), |s| cells[self.codec.unpack(keys[s]).newest.index()])
            }
            Nodes::Implicit(register) => register.lift(cells),
        }
    }
}
