//! Construction of the time-delay model: breadth-first from the initial state over hash-consed
//! packed states (THEORY.md 9.8: only what is reachable), with each one-period step computed once
//! per step key and cached (9.10: the box depends only on the newest cell, the applied input and
//! the oldest segment's level). Steps of a batch of states are computed in parallel; states are
//! numbered sequentially in discovery order, so the model does not depend on the thread count.
//! The memory estimate is checked after every batch: a model over its budget is refused before
//! it grows further.

use rayon::prelude::*;

use crate::abstraction::inputs::InputId;
use crate::abstraction::overapprox::{Overapproximation, Successors};
use crate::abstraction::shift_register::ShiftRegister;
use crate::abstraction::store::Abstraction;
use crate::abstraction::system::TransitionSystem;
use crate::abstraction::time_delay::cell_hull::{cell_hulls, global_hull};
use crate::abstraction::time_delay::levels::{Level, LevelLattice, LevelTable};
use crate::abstraction::time_delay::params::{DelayController, DelayRule, SegmentRanges, TimeDelayParams};
use crate::abstraction::time_delay::rule::{PaperRule, SoundRule, StepResult};
use crate::abstraction::time_delay::state::{KeyMap, StateCodec, StateId, StateView};
use crate::abstraction::time_delay::{
    CachedStep, InitialCondition, Nodes, TimeDelayModel, TimeDelayStats, appended_entry, step_key,
};
use crate::error::{Error, Result};
use crate::math::Rk4;
use crate::space::grid::CellId;

/// Levels are stored in 16 bits of a packed key.
const MAX_LEVELS: u64 = 1 << 16;

/// The stage an interrupted build names ([`crate::interrupt`]; polled per period computed and
/// per batch of states).
pub(super) const STAGE: &str = "the time-delay model";

/// States expanded per batch of parallel step computations.
const BATCH_STATES: usize = 4096;

/// Estimated bytes per hash-consed state (key, index entry, value vector of one mode) and per
/// cached step (reach box and level), for the memory budget.
pub(super) const BYTES_PER_STATE: u64 = 16 + 48 + 8;
pub(super) const BYTES_PER_STEP: u64 = 160;
/// Per pair: row pointer, nominal successor, and the reach game's two counters; per transition:
/// post and pre entries.
pub(super) const BYTES_PER_PAIR: u64 = 8 + 8 + 8;
pub(super) const BYTES_PER_TRANSITION: u64 = 8;
/// Per state of the implicit model, at the synthesis's peak: the 16-bit values of the game being
/// solved, its frontier (a 32-bit id, for the states of one level at a time: at most all of
/// them), and a byte for each of the games kept (up to six for the paper's sequence).
pub(super) const BYTES_PER_IMPLICIT_STATE: u64 = 2 + 4 + 6;

pub(super) enum Rule<'a> {
    Sound(SoundRule<'a>),
    Paper(PaperRule<'a>),
}

pub(super) struct Builder<'a> {
    pub(super) over: &'a Overapproximation<'a>,
    pub(super) rule: Rule<'a>,
    pub(super) params: &'a TimeDelayParams,
    pub(super) codec: StateCodec,
    pub(super) step_codec: StateCodec,
    pub(super) lattice: LevelLattice,
    pub(super) levels: LevelTable,
    pub(super) keys: Vec<u128>,
    pub(super) index: KeyMap<u32>,
    pub(super) steps: KeyMap<CachedStep>,
    pub(super) cell_levels: Option<Vec<u32>>,
    /// Per cell, the level ids its periods read (per cell or global; [`DelaySteps::lags_read`]).
    ///
    /// [`DelaySteps::lags_read`]: crate::abstraction::time_delay::params::DelaySteps::lags_read
    pub(super) cell_reads: Option<Vec<Vec<u32>>>,
    pub(super) post_ptr: Vec<usize>,
    pub(super) post: Vec<CellId>,
    pub(super) nominal: Vec<Option<CellId>>,
}

impl TimeDelayModel {
    /// Builds the part of the model reachable from the initial condition, on the
    /// over-approximation of the instantaneous dynamics (`rule::DelayedDynamics`).
    pub fn build(
        over: &Overapproximation<'_>,
        params: &TimeDelayParams,
        initial: &InitialCondition<'_>,
    ) -> Result<TimeDelayModel> {
        let start = std::time::Instant::now();
        // Without levels of their own, states are (cell, pending inputs): all of them, held
        // implicitly over the relation of (cell, applied inputs) (THEORY.md 9.10, 9.11 (a)).
        let dense = params.rule == DelayRule::Sound
            && (params.segments != SegmentRanges::PerState || params.steps.n_segments == 0);
        if params.steps.is_fractional() && !dense {
            return Err(Error::invalid(
                "delays",
                format!(
                    "delays that are not whole sampling periods need delay_model = \"sound\" with delay_segments = \"per-cell\" or \"global\" (this model is \"{}\" with \"{}\")",
                    params.rule.name(),
                    params.segments.name()
                ),
            ));
        }
        let mut builder = Builder::new(over, params)?;
        let mut initial_view = builder.initial_view(initial)?;
        if params.segments != SegmentRanges::PerState && params.steps.n_segments > 0 {
            builder.compute_cell_levels(&mut initial_view, initial)?;
        }
        if let DelayController::Predictor { exact_periods } = params.controller {
            if !dense || params.steps.window() != 1 || exact_periods >= params.steps.n_pending {
                return Err(Error::invalid(
                    "delay_controller",
                    "\"predictor\" needs delay_model = \"sound\" with per-cell or global segments and an input delay of a whole number of periods, more than delay_exact_periods",
                ));
            }
            let (register, initial_state) =
                super::dense::build_dense(&mut builder, &initial_view, exact_periods)?;
            let secs = start.elapsed().as_secs_f64();
            let mut model = builder.finish_implicit(register, initial_state, secs);
            model.predictor_pending = Some(initial_view.pending);
            return Ok(model);
        }
        if dense {
            let n_pending = params.steps.n_pending;
            let (register, initial_state) =
                super::dense::build_dense(&mut builder, &initial_view, n_pending)?;
            return Ok(builder.finish_implicit(register, initial_state, start.elapsed().as_secs_f64()));
        }
        builder.intern(&initial_view)?;
        // The reachable states are not known in advance: the task counts them as it goes.
        let task = crate::progress::Task::new("time-delay model: reachable states", 0);
        let mut next = 0;
        while next < builder.keys.len() {
            crate::interrupt::check(STAGE)?;
            let end = builder.keys.len().min(next + BATCH_STATES);
            builder.compute_steps(next..end)?;
            for s in next..end {
                builder.expand(s)?;
            }
            builder.check_budget()?;
            task.advance((end - next) as u64);
            next = end;
        }
        Ok(builder.finish(StateId(0), start.elapsed().as_secs_f64()))
    }
}

impl<'a> Builder<'a> {
    fn new(over: &'a Overapproximation<'a>, params: &'a TimeDelayParams) -> Result<Self> {
        let steps = params.steps;
        let n_cells = over.partition().n_cells();
        let n_inputs = over.inputs().n_inputs();
        let lattice = LevelLattice::new(params.level_step)?;
        let (rule, codec, step_codec) = match params.rule {
            DelayRule::Sound => {
                // A state carries a level per segment (per state) or the levels its cell's
                // period reads (per cell); a period's key, the levels it reads and its window.
                let n_read = match params.segments {
                    SegmentRanges::PerState => steps.n_segments.min(1),
                    _ => steps.lags_read().len(),
                };
                let n_older =
                    if params.segments == SegmentRanges::PerState { steps.n_segments } else { n_read };
                (
                    Rule::Sound(SoundRule::new(over, steps, lattice)?),
                    StateCodec::new(n_cells, n_older, MAX_LEVELS, steps.n_pending, n_inputs)?,
                    StateCodec::new(n_cells, n_read, MAX_LEVELS, steps.window(), n_inputs)?,
                )
            }
            DelayRule::PaperLiteral { lipschitz } => (
                Rule::Paper(PaperRule::new(over, steps, lipschitz)?),
                StateCodec::new(n_cells, steps.n_segments, n_cells as u64, 0, n_inputs)?,
                StateCodec::new(n_cells, steps.n_segments, n_cells as u64, 1, n_inputs)?,
            ),
        };
        Ok(Builder {
            over,
            rule,
            params,
            codec,
            step_codec,
            lattice,
            levels: LevelTable::default(),
            keys: Vec::new(),
            index: KeyMap::default(),
            steps: KeyMap::default(),
            cell_levels: None,
            cell_reads: None,
            post_ptr: vec![0],
            post: Vec::new(),
            nominal: Vec::new(),
        })
    }

    /// The abstract state of the initial condition (THEORY.md 9.3): the cell of x(0), the levels
    /// of ξ0's segments (or the cells of its knots), and the initial input as every pending one.
    fn initial_view(&mut self, initial: &InitialCondition<'_>) -> Result<StateView> {
        let partition = self.over.partition();
        let steps = self.params.steps;
        let tau = self.over.params().tau_secs;
        let theta = (steps.n_segments as f64 + steps.state_fraction) * tau;
        let newest = partition.cell_of(initial.x0).ok_or_else(|| {
            Error::invalid(
                "spec.initial_state",
                format!("{:?} lies outside the partition's domain", initial.x0),
            )
        })?;
        let domain = partition.domain();
        for i in 0..initial.x0.len() {
            let (lo, hi) = initial.history.component_range(initial.x0, -theta, 0.0, i);
            if lo < domain.lo[i] || hi > domain.hi[i] {
                return Err(Error::invalid(
                    "delays.initial_history",
                    format!(
                        "component {} ranges over [{lo}, {hi}] on [-Theta, 0], outside the domain [{}, {}]",
                        i + 1,
                        domain.lo[i],
                        domain.hi[i]
                    ),
                ));
            }
        }
        let older = match self.params.rule {
            // Per cell, the levels come from the cell's hulls (`compute_cell_levels`).
            DelayRule::Sound if self.params.segments != SegmentRanges::PerState => Vec::new(),
            DelayRule::Sound => {
                let lattice = self.lattice;
                let mut older = Vec::with_capacity(steps.n_segments);
                for j in 0..steps.n_segments {
                    let t0 = -theta + j as f64 * tau;
                    let (lo, hi) = initial.history.component_range(initial.x0, t0, t0 + tau, steps.component);
                    let level = lattice.round_outward(lo, hi)?;
                    older.push(self.levels.intern(level));
                }
                older
            }
            DelayRule::PaperLiteral { .. } => (0..steps.n_segments)
                .map(|j| {
                    let t = -theta + j as f64 * tau;
                    let x: Vec<f64> = (0..initial.x0.len())
                        .map(|i| initial.history.component_at(initial.x0, t, i))
                        .collect();
                    partition.cell_of(&x).map(|c| c.0).ok_or_else(|| {
                        Error::invalid(
                            "delays.initial_history",
                            format!("the knot at t = {t} s, {x:?}, lies outside the domain"),
                        )
                    })
                })
                .collect::<Result<Vec<_>>>()?,
        };
        let pending = match self.params.rule {
            DelayRule::Sound => vec![self.initial_input(initial.initial_input)?; steps.n_pending],
            DelayRule::PaperLiteral { .. } => Vec::new(),
        };
        Ok(StateView { newest, older, pending })
    }

    /// The per-cell lag hulls `W_k` (`cell_hull`, or one global range), interned in cell order;
    /// the initial history's range on each lag seeds the initial cell's, and the initial state
    /// reads its cell's levels (which contain the history's).
    fn compute_cell_levels(
        &mut self,
        initial: &mut StateView,
        condition: &InitialCondition<'_>,
    ) -> Result<()> {
        let name = self.params.segments.name();
        let Rule::Sound(rule) = &self.rule else {
            return Err(Error::invalid(
                "delay_segments",
                format!("\"{name}\" needs delay_model = \"sound\""),
            ));
        };
        let steps = self.params.steps;
        let lags = steps.lags_read();
        let n_lags = lags.iter().max().map_or(0, |k| k + 1);
        let tau = self.over.params().tau_secs;
        let theta = (steps.n_segments as f64 + steps.state_fraction) * tau;
        // The history the plant reads on lag k: [-(k+1) tau, -k tau] within [-Theta, 0].
        let seeds: Vec<Level> = (0..n_lags)
            .map(|k| {
                let (t0, t1) = ((-((k + 1) as f64) * tau).max(-theta), -(k as f64) * tau);
                let (lo, hi) = condition.history.component_range(condition.x0, t0, t1, steps.component);
                self.lattice.round_outward(lo, hi)
            })
            .collect::<Result<_>>()?;
        let window = steps.window();
        let hulls: Vec<Vec<Level>> = match self.params.segments {
            SegmentRanges::Global => {
                let range = global_hull(rule, self.lattice, n_lags, window, &seeds)?;
                vec![vec![range; n_lags]; self.over.partition().n_cells()]
            }
            _ => cell_hulls(rule, self.lattice, n_lags, window, (initial.newest, &seeds))?,
        };
        let mut ids = Vec::with_capacity(hulls.len());
        let mut reads = Vec::with_capacity(hulls.len());
        for lags_of_cell in &hulls {
            ids.push(self.levels.intern(lags_of_cell[0]));
            reads.push(lags.iter().map(|k| self.levels.intern(lags_of_cell[*k])).collect::<Vec<u32>>());
        }
        if self.levels.len() as u64 > MAX_LEVELS {
            return Err(Error::TooLarge {
                what: "levels of the delayed component (raise abstraction.delay_level_step)".into(),
                count: self.levels.len() as u128,
                limit: u128::from(MAX_LEVELS),
            });
        }
        initial.older = reads[initial.newest.index()].clone();
        self.cell_levels = Some(ids);
        self.cell_reads = Some(reads);
        Ok(())
    }

    /// The input symbol of the initial input, which must be one of the alphabet's inputs.
    fn initial_input(&self, u: &[f64]) -> Result<InputId> {
        let inputs = self.over.inputs();
        let nearest = inputs.nearest(u);
        match nearest {
            Some(id) if inputs.input(id).iter().zip(u).all(|(a, b)| (a - b).abs() <= 1e-9) => Ok(id),
            _ => Err(Error::invalid(
                "delays.initial_input",
                format!(
                    "the pending inputs of the time-delay model are input symbols: {u:?} is not one of the alphabet's inputs (nearest: {:?})",
                    nearest.map(|id| inputs.input(id).to_vec())
                ),
            )),
        }
    }

    pub(super) fn intern(&mut self, view: &StateView) -> Result<CellId> {
        self.intern_key(self.codec.pack(view))
    }

    /// The id of the state with the packed `key`, interning it if new.
    fn intern_key(&mut self, key: u128) -> Result<CellId> {
        if let Some(id) = self.index.get(&key) {
            return Ok(CellId(*id));
        }
        let id = self.keys.len();
        if id >= u32::MAX as usize {
            return Err(Error::TooLarge {
                what: "abstract states".into(),
                count: id as u128,
                limit: u32::MAX as u128,
            });
        }
        self.keys.push(key);
        self.index.insert(key, id as u32);
        Ok(CellId(id as u32))
    }

    /// The packed key of the period `view` takes under the chosen `input` ([`step_key`]).
    fn step_key(&self, view: &StateView, input: InputId) -> u128 {
        step_key(self.params.rule, &self.step_codec, view, input)
    }

    pub(super) fn run_step(&self, step: &StateView, rk4: &mut Rk4) -> Result<StepResult> {
        match &self.rule {
            Rule::Sound(rule) => {
                let lags: Vec<Level> = step.older.iter().map(|id| self.levels.level(*id)).collect();
                rule.step_pieces(step.newest, &rule.pieces(&step.pending, &lags), rk4)
            }
            Rule::Paper(rule) => {
                let mut knots: Vec<CellId> = step.older.iter().map(|c| CellId(*c)).collect();
                knots.push(step.newest);
                rule.step(&knots, step.pending[0], rk4)
            }
        }
    }

    /// Computes, in parallel, the steps the states `range` need and the cache lacks.
    fn compute_steps(&mut self, range: std::ops::Range<usize>) -> Result<()> {
        let n_inputs = self.over.inputs().n_inputs() as u32;
        let mut missing: Vec<u128> = Vec::new();
        for s in range {
            let view = self.codec.unpack(self.keys[s]);
            for u in 0..n_inputs {
                let key = self.step_key(&view, InputId(u));
                if !self.steps.contains_key(&key) {
                    missing.push(key);
                }
            }
        }
        missing.sort_unstable();
        missing.dedup();
        let dim = self.over.partition().dim();
        let this = &*self;
        let results: Vec<StepResult> = missing
            .par_iter()
            .map_init(
                || Rk4::new(dim),
                |rk4, key| {
                    crate::interrupt::check(STAGE)?;
                    this.run_step(&this.step_codec.unpack(*key), rk4)
                },
            )
            .collect::<Result<Vec<_>>>()?;
        for (key, result) in missing.into_iter().zip(results) {
            self.insert_step(key, result)?;
        }
        Ok(())
    }

    /// Caches a computed period under its step key, interning its new level.
    pub(super) fn insert_step(&mut self, key: u128, result: StepResult) -> Result<()> {
        let new_level = match result.new_level {
            Some(level) => {
                let id = self.levels.intern(level);
                if u64::from(id) >= MAX_LEVELS {
                    return Err(Error::TooLarge {
                        what: "levels of the delayed component (raise abstraction.delay_level_step)".into(),
                        count: u128::from(id) + 1,
                        limit: u128::from(MAX_LEVELS),
                    });
                }
                Some(id)
            }
            None => None,
        };
        let admissible = matches!(result.successors, Successors::Cells(_));
        self.steps.insert(key, CachedStep { reach: result.reach, new_level, tube: result.tube, admissible });
        Ok(())
    }

    /// Appends the rows of state `s`: per input, its successor states, ascending.
    fn expand(&mut self, s: usize) -> Result<()> {
        let view = self.codec.unpack(self.keys[s]);
        let over = self.over;
        let partition = over.partition();
        let (mut cells, mut keys, mut succ) = (Vec::new(), Vec::new(), Vec::new());
        for u in over.inputs().input_ids() {
            let key = self.step_key(&view, u);
            let step = &self.steps[&key];
            let range = match over.successors(&step.reach) {
                Successors::Cells(range) if step.admissible => range,
                _ => {
                    self.post_ptr.push(self.post.len());
                    self.nominal.push(None);
                    continue;
                }
            };
            let nominal_cell = partition.cell_of(&step.reach.centre());
            cells.clear();
            partition.for_each_in_range(&range, |c| cells.push(c));
            keys.clear();
            keys.extend(cells.iter().map(|c| {
                let new_entry =
                    appended_entry(self.params.rule, self.cell_levels.as_deref(), &view, step, *c);
                self.codec.pack_shifted(&view, *c, new_entry, u)
            }));
            succ.clear();
            let mut nominal = None;
            for (c, key) in cells.iter().zip(&keys) {
                let id = self.intern_key(*key)?;
                if Some(*c) == nominal_cell {
                    nominal = Some(id);
                }
                succ.push(id);
            }
            succ.sort_unstable();
            self.post.extend_from_slice(&succ);
            self.post_ptr.push(self.post.len());
            self.nominal.push(nominal);
        }
        Ok(())
    }

    fn estimated_bytes(&self) -> u64 {
        let pairs = self.keys.len() as u64 * self.over.inputs().n_inputs() as u64;
        self.keys.len() as u64 * BYTES_PER_STATE
            + self.steps.len() as u64 * BYTES_PER_STEP
            + pairs * BYTES_PER_PAIR
            + self.post.len() as u64 * BYTES_PER_TRANSITION
    }

    pub(super) fn check_budget(&self) -> Result<()> {
        let bytes = self.estimated_bytes();
        if bytes > self.params.max_bytes {
            return Err(Error::TooLarge {
                what: format!(
                    "the time-delay model's memory (after {} states and {} transitions; coarsen state.quantizer, input.quantizer or abstraction.delay_level_step, shorten delays.input_delay_secs or delays.state_delay_secs, or raise --memory-budget; bytes)",
                    self.keys.len(),
                    self.post.len()
                ),
                count: u128::from(bytes),
                limit: u128::from(self.params.max_bytes),
            });
        }
        Ok(())
    }

    pub(super) fn finish(self, initial: StateId, build_secs: f64) -> TimeDelayModel {
        let n_states = self.keys.len();
        let n_inputs = self.over.inputs().n_inputs();
        let store = Abstraction::from_post_lists(n_states, n_inputs, self.post_ptr, self.post, self.nominal);
        let index_bytes = n_states * (size_of::<u128>() + 48);
        let counts = (store.n_transitions(), store.stats().admissible_pairs, store.stats().self_loops);
        let store_bytes = store.stats().store_bytes;
        let estimated_peak_bytes = n_states as u64 * BYTES_PER_STATE
            + self.steps.len() as u64 * BYTES_PER_STEP
            + (n_states * n_inputs) as u64 * BYTES_PER_PAIR
            + store.n_transitions() as u64 * BYTES_PER_TRANSITION;
        let sizes = Sizes { n_states, counts, store_bytes, index_bytes, estimated_peak_bytes };
        let stats = stats(self.over, self.params, self.steps.len(), self.levels.len(), build_secs, sizes);
        TimeDelayModel {
            rule: self.params.rule,
            steps: self.params.steps,
            lattice: self.lattice,
            codec: self.codec,
            step_codec: self.step_codec,
            levels: self.levels,
            steps_cache: self.steps,
            cell_levels: self.cell_levels,
            cell_reads: self.cell_reads,
            initial,
            nodes: Nodes::Explicit { keys: self.keys, index: self.index, store },
            predictor_pending: None,
            stats,
        }
    }

    /// The model held as a shift register ([`Nodes::Implicit`]).
    pub(super) fn finish_implicit(
        self,
        register: ShiftRegister,
        initial: StateId,
        build_secs: f64,
    ) -> TimeDelayModel {
        let n_states = register.n_nodes();
        let store_bytes = register.bytes();
        let estimated_peak_bytes = n_states as u64 * BYTES_PER_IMPLICIT_STATE
            + self.steps.len() as u64 * BYTES_PER_STEP
            + store_bytes as u64;
        let sizes =
            Sizes { n_states, counts: register.counts(), store_bytes, index_bytes: 0, estimated_peak_bytes };
        let stats = stats(self.over, self.params, self.steps.len(), self.levels.len(), build_secs, sizes);
        TimeDelayModel {
            rule: self.params.rule,
            steps: self.params.steps,
            lattice: self.lattice,
            codec: self.codec,
            step_codec: self.step_codec,
            levels: self.levels,
            steps_cache: self.steps,
            cell_levels: self.cell_levels,
            cell_reads: self.cell_reads,
            initial,
            nodes: Nodes::Implicit(register),
            predictor_pending: None,
            stats,
        }
    }
}

/// What a finished model measures of itself.
struct Sizes {
    n_states: usize,
    /// Transitions, admissible pairs, self-loops.
    counts: (usize, usize, usize),
    store_bytes: usize,
    index_bytes: usize,
    estimated_peak_bytes: u64,
}

fn stats(
    over: &Overapproximation<'_>,
    params: &TimeDelayParams,
    steps_computed: usize,
    levels: usize,
    build_secs: f64,
    sizes: Sizes,
) -> TimeDelayStats {
    let n_inputs = over.inputs().n_inputs();
    let n_cells = over.partition().n_cells();
    let steps = params.steps;
    let state_bound =
        (n_cells as f64).powi(steps.n_knots() as i32) * (n_inputs as f64).powi(steps.n_pending as i32);
    let (transitions, admissible_pairs, self_loops) = sizes.counts;
    TimeDelayStats {
        states: sizes.n_states,
        state_bound_knots: state_bound,
        inputs: n_inputs,
        transitions,
        admissible_pairs,
        self_loops,
        steps_computed,
        levels,
        build_secs,
        threads: rayon::current_num_threads(),
        states_per_sec: sizes.n_states as f64 / build_secs.max(1e-12),
        store_bytes: sizes.store_bytes,
        bytes_per_state: (sizes.store_bytes + sizes.index_bytes) as f64 / sizes.n_states.max(1) as f64,
        estimated_peak_bytes: sizes.estimated_peak_bytes,
    }
}
