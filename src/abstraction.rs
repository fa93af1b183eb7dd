//! The delay-free symbolic model `T_{tau,eta}(Σ)` (Section 4, eq. (10)), made sound: for every
//! (cell, input) pair a box over-approximating the set reached in one sampling period, and the
//! cells that box meets. Stored in compressed rows as SCOTS does: post lists per pair (for the
//! controller and exports) and pre lists per successor cell (for the worklist fixed points).
//! Sees cells, inputs and the dynamics; knows nothing about specifications.

use std::io::Write;
use std::time::Instant;

use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::grid::{Cell, CellId, Partition};
use crate::math::{BoxN, LinearGrowth, Rk4};
use crate::model::Dynamics;
use crate::quantize::Axis;

/// An input symbol: an index into the [`InputSet`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize)]
pub struct InputId(pub u32);

impl InputId {
    /// The id as an index.
    pub fn index(self) -> usize {
        self.0 as usize
    }
}

/// The finite input alphabet `U2`: the product of the levels of one quantizer axis per input
/// coordinate (the paper's `[U]_0.2 = 0.2Z ∩ U` is a uniform axis with `levels-in-x`).
#[derive(Debug, Clone, PartialEq)]
pub struct InputSet {
    dim: usize,
    values: Vec<f64>,
}

impl InputSet {
    /// The product of the axes' levels, first axis slowest.
    pub fn product(axes: &[Axis]) -> Result<Self> {
        if axes.is_empty() {
            return Err(Error::invalid("input", "needs at least one axis"));
        }
        let mut count: u128 = 1;
        for axis in axes {
            count = count.saturating_mul(axis.n_cells() as u128);
        }
        if count > u32::MAX as u128 {
            return Err(Error::TooLarge {
                what: "the input set (input ids are u32)".into(),
                count,
                limit: u32::MAX as u128,
            });
        }
        let mut values = Vec::with_capacity(count as usize * axes.len());
        let mut multi = vec![0usize; axes.len()];
        for _ in 0..count {
            values.extend(multi.iter().zip(axes).map(|(j, a)| a.levels()[*j]));
            for k in (0..axes.len()).rev() {
                multi[k] += 1;
                if multi[k] < axes[k].n_cells() {
                    break;
                }
                multi[k] = 0;
            }
        }
        Ok(InputSet { dim: axes.len(), values })
    }

    /// Input dimension m.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Number of inputs.
    pub fn n_inputs(&self) -> usize {
        self.values.len() / self.dim
    }

    /// The concrete input of a symbol.
    pub fn input(&self, id: InputId) -> &[f64] {
        &self.values[id.index() * self.dim..(id.index() + 1) * self.dim]
    }

    /// All input ids in order.
    pub fn input_ids(&self) -> impl Iterator<Item = InputId> + use<> {
        (0..self.n_inputs() as u32).map(InputId)
    }

    /// The input symbol whose value is nearest to `u` (infinity norm), if there is any input.
    pub fn nearest(&self, u: &[f64]) -> Option<InputId> {
        self.input_ids().min_by(|a, b| {
            let da = distance(self.input(*a), u);
            let db = distance(self.input(*b), u);
            da.total_cmp(&db)
        })
    }
}

fn distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

/// The largest number of (cell, input) pairs an abstraction may have: about 30 bytes of row
/// pointers and counters per pair, so 2^28 pairs stay within the memory of a 24 GB machine even
/// before any transition is stored. (SCOTS's vehicle benchmark has 4.5 million.)
pub const MAX_PAIRS: u128 = 1 << 28;

/// Fails if `n_cells × n_inputs` pairs exceed [`MAX_PAIRS`].
pub fn check_pairs(n_cells: usize, n_inputs: usize) -> Result<()> {
    let n_pairs = (n_cells as u128) * (n_inputs as u128);
    if n_pairs > MAX_PAIRS {
        return Err(Error::TooLarge {
            what: "the (cell, input) pairs".into(),
            count: n_pairs,
            limit: MAX_PAIRS,
        });
    }
    Ok(())
}

/// Where the nominal trajectory of a cell starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum NominalStart {
    /// At the quantized measurement `q`, as in eq. (10).
    Q,
    /// At the cell centre, as in SCOTS (smaller deviation for log cells).
    Centre,
}

/// How the deviation at time 0 grows over one sampling period.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
#[serde(rename_all = "kebab-case", tag = "kind")]
pub enum GrowthBound {
    /// Reissig's growth bound `e^{L_M tau} r0 + ∫ e^{L_M s} w ds` with the system's Metzler
    /// matrix (THEORY.md 7.6 (b)). Sound, componentwise; the default.
    Metzler,
    /// `e^{L tau} max_i r0_i` in every component, with an infinity-norm Lipschitz constant `L`
    /// (THEORY.md 7.6 (a)). Sound if `L` is one.
    Scalar {
        /// Infinity-norm Lipschitz constant of `f` in `x`.
        lipschitz: f64,
    },
    /// Eq. (10) exactly as printed: `theta1 e^{L1 tau} (|q_i| + [q_i = 0])` per component.
    /// UNSOUND in the dead zone and under coupling (THEORY.md 7.5, 7.6); for comparison only.
    PaperLiteral {
        /// The paper's `L1`.
        lipschitz: f64,
        /// `theta1 = eta/(1 - eta)` of each state axis's logarithmic quantizer.
        theta1: Vec<f64>,
    },
}

impl GrowthBound {
    /// Whether the bound is sound by construction (given a valid Lipschitz constant or Metzler matrix).
    pub fn is_sound(&self) -> bool {
        !matches!(self, GrowthBound::PaperLiteral { .. })
    }

    /// The short name used in world files and reports.
    pub fn name(&self) -> &'static str {
        match self {
            GrowthBound::Metzler => "metzler",
            GrowthBound::Scalar { .. } => "scalar",
            GrowthBound::PaperLiteral { .. } => "paper",
        }
    }
}

/// What happens when an over-approximation box leaves the domain (THEORY.md 7.8).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Overflow {
    /// The input is inadmissible at that cell (SCOTS; Reissig's overflow symbol). Sound.
    Inadmissible,
    /// The part outside the domain is ignored. UNSOUND: the concrete state may leave X unnoticed.
    /// The mode the paper's Figure 2 appears to use.
    Clip,
}

impl Overflow {
    /// The short name used in world files and reports.
    pub fn name(&self) -> &'static str {
        match self {
            Overflow::Inadmissible => "inadmissible",
            Overflow::Clip => "clip",
        }
    }
}

/// Parameters of the delay-free abstraction.
#[derive(Debug, Clone, PartialEq)]
pub struct AbstractionParams {
    /// Sampling period tau, s.
    pub tau_secs: f64,
    /// RK4 substeps of the nominal trajectory over one period.
    pub nominal_substeps: usize,
    /// Where the nominal trajectory starts.
    pub nominal_start: NominalStart,
    /// The growth bound.
    pub growth_bound: GrowthBound,
    /// Overflow semantics.
    pub overflow: Overflow,
    /// Componentwise disturbance bound `w` of `x' ∈ f(x, u) + [[-w, w]]` (model mismatch).
    pub disturbance: Vec<f64>,
    /// Added to every radius to cover the error of the nominal RK4 (state units).
    pub integration_margin: f64,
}

impl AbstractionParams {
    /// Whether this configuration is sound by construction (sound growth bound and overflow).
    pub fn is_sound(&self) -> bool {
        self.growth_bound.is_sound() && self.overflow == Overflow::Inadmissible
    }
}

/// The successors of one (cell, input) pair before storage.
#[derive(Debug, Clone, PartialEq)]
pub enum Successors {
    /// The box leaves the domain (with [`Overflow::Inadmissible`]) or misses it entirely.
    Inadmissible,
    /// The cells meeting the box.
    Cells(crate::grid::CellRange),
}

/// The one-step over-approximation of eq. (10), made sound: precomputed growth data per input,
/// usable for building the whole abstraction and for showing single reach boxes.
pub struct Overapproximation<'a> {
    partition: &'a Partition,
    dynamics: &'a dyn Dynamics,
    inputs: &'a InputSet,
    params: &'a AbstractionParams,
    /// Per input, for [`GrowthBound::Metzler`].
    metzler: Vec<LinearGrowth>,
    domain: BoxN,
}

impl<'a> Overapproximation<'a> {
    /// Validates dimensions and parameters and precomputes the growth bounds.
    pub fn new(
        partition: &'a Partition,
        dynamics: &'a dyn Dynamics,
        inputs: &'a InputSet,
        params: &'a AbstractionParams,
    ) -> Result<Self> {
        let n = partition.dim();
        if dynamics.state_dim() != n {
            return Err(Error::invalid(
                "state",
                format!(
                    "the partition has {n} axes but the system `{}` has {} states",
                    dynamics.name(),
                    dynamics.state_dim()
                ),
            ));
        }
        if dynamics.input_dim() != inputs.dim() {
            return Err(Error::invalid(
                "input",
                format!(
                    "the input set has {} axes but the system `{}` has {} inputs",
                    inputs.dim(),
                    dynamics.name(),
                    dynamics.input_dim()
                ),
            ));
        }
        if !(params.tau_secs > 0.0 && params.tau_secs.is_finite()) {
            return Err(Error::invalid("tau_secs", format!("must be positive, got {}", params.tau_secs)));
        }
        if params.nominal_substeps == 0 {
            return Err(Error::invalid("nominal_substeps", "must be at least 1"));
        }
        if params.disturbance.len() != n || params.disturbance.iter().any(|w| !(*w >= 0.0 && w.is_finite())) {
            return Err(Error::invalid(
                "disturbance",
                format!("must be {n} non-negative numbers, got {:?}", params.disturbance),
            ));
        }
        if !(params.integration_margin >= 0.0 && params.integration_margin.is_finite()) {
            return Err(Error::invalid("integration_margin", "must be non-negative"));
        }
        match &params.growth_bound {
            GrowthBound::Metzler => {}
            GrowthBound::Scalar { lipschitz } | GrowthBound::PaperLiteral { lipschitz, .. } => {
                if !(*lipschitz >= 0.0 && lipschitz.is_finite()) {
                    return Err(Error::invalid(
                        "lipschitz",
                        format!("must be non-negative, got {lipschitz}"),
                    ));
                }
            }
        }
        if let GrowthBound::PaperLiteral { theta1, .. } = &params.growth_bound {
            if theta1.len() != n {
                return Err(Error::invalid("growth_bound", "paper: one theta1 per state axis"));
            }
            if !partition.refined().is_empty() {
                return Err(Error::invalid(
                    "growth_bound",
                    "paper: eq. (10) has no rule for zoom sub-cells (the paper gives none for its refined model, THEORY.md 10.11); use metzler or scalar",
                ));
            }
            if params.nominal_start != NominalStart::Q {
                return Err(Error::invalid(
                    "nominal_start",
                    "eq. (10) starts the nominal trajectory at q: use `q` with growth_bound = \"paper\"",
                ));
            }
        }
        let metzler = match params.growth_bound {
            GrowthBound::Metzler => inputs
                .input_ids()
                .map(|id| {
                    let l = dynamics.growth_matrix(inputs.input(id));
                    if l.nrows() != n || l.ncols() != n || l.iter().any(|v| !v.is_finite()) {
                        return Err(Error::invalid(
                            "growth_matrix",
                            format!("the system must return a finite {n}x{n} matrix"),
                        ));
                    }
                    Ok(LinearGrowth::new(&l, &params.disturbance, params.tau_secs))
                })
                .collect::<Result<Vec<_>>>()?,
            _ => Vec::new(),
        };
        Ok(Overapproximation { partition, dynamics, inputs, params, metzler, domain: partition.domain() })
    }

    /// The partition.
    pub fn partition(&self) -> &Partition {
        self.partition
    }

    /// The inputs.
    pub fn inputs(&self) -> &InputSet {
        self.inputs
    }

    /// The parameters.
    pub fn params(&self) -> &AbstractionParams {
        self.params
    }

    /// The dynamics.
    pub fn dynamics(&self) -> &dyn Dynamics {
        self.dynamics
    }

    /// The start point of the nominal trajectory of a cell.
    pub fn nominal_start(&self, cell: &Cell) -> Vec<f64> {
        match self.params.nominal_start {
            NominalStart::Q => cell.q.clone(),
            NominalStart::Centre => cell.centre(),
        }
    }

    /// The deviation vector at time 0: `max(s_i - lo_i, hi_i - s_i)` around the start point `s`.
    /// For log cells started at `q` it equals `theta1 |q_i|` off the dead zone and the dead-zone
    /// half-width on it (THEORY.md 7.5).
    pub fn initial_radius(&self, cell: &Cell, start: &[f64]) -> Vec<f64> {
        (0..start.len()).map(|i| (start[i] - cell.lo[i]).max(cell.hi[i] - start[i]).max(0.0)).collect()
    }

    /// The grown radius at time tau (without the integration margin).
    pub fn grown_radius(&self, cell: &Cell, input: InputId, r0: &[f64]) -> Vec<f64> {
        let tau = self.params.tau_secs;
        let w_max = self.params.disturbance.iter().copied().fold(0.0, f64::max);
        // ∫_0^tau e^{L s} ds = (e^{L tau} - 1)/L, and tau for L = 0.
        let integral = |l: f64| {
            if l > 0.0 { ((l * tau).exp() - 1.0) / l } else { tau }
        };
        match &self.params.growth_bound {
            GrowthBound::Metzler => self.metzler[input.index()].apply(r0),
            GrowthBound::Scalar { lipschitz } => {
                let r_max = r0.iter().copied().fold(0.0, f64::max);
                let r = (lipschitz * tau).exp() * r_max + w_max * integral(*lipschitz);
                vec![r; r0.len()]
            }
            GrowthBound::PaperLiteral { lipschitz, theta1 } => cell
                .q
                .iter()
                .zip(theta1)
                .map(|(q, t)| {
                    let qbar = q.abs() + if *q == 0.0 { 1.0 } else { 0.0 };
                    t * (lipschitz * tau).exp() * qbar + w_max * integral(*lipschitz)
                })
                .collect(),
        }
    }

    /// The nominal successor `x(tau, s, u)` by RK4 from the start point `s`.
    pub fn nominal_post(&self, start: &[f64], input: InputId, rk4: &mut Rk4) -> Result<Vec<f64>> {
        let u = self.inputs.input(input);
        let mut x = start.to_vec();
        rk4.integrate(
            |x, dx| self.dynamics.rhs(x, u, dx),
            &mut x,
            self.params.tau_secs,
            self.params.nominal_substeps,
        );
        if x.iter().any(|v| !v.is_finite()) {
            return Err(Error::NonFinite { x: start.to_vec(), u: u.to_vec() });
        }
        Ok(x)
    }

    /// The closed box over-approximating every state reachable in one period from the cell under
    /// the input: nominal ± (grown radius + integration margin).
    pub fn reach_box(&self, cell: &Cell, input: InputId, rk4: &mut Rk4) -> Result<BoxN> {
        let start = self.nominal_start(cell);
        let r0 = self.initial_radius(cell, &start);
        let nominal = self.nominal_post(&start, input, rk4)?;
        let radius: Vec<f64> = self
            .grown_radius(cell, input, &r0)
            .into_iter()
            .map(|r| r + self.params.integration_margin)
            .collect();
        Ok(BoxN::around(&nominal, &radius))
    }

    /// The successor cells of a reach box under the overflow semantics.
    pub fn successors(&self, reach: &BoxN) -> Successors {
        match self.params.overflow {
            Overflow::Inadmissible if !self.domain.contains_box(reach) => Successors::Inadmissible,
            _ => match self.partition.cells_meeting(reach) {
                Some(range) => Successors::Cells(range),
                None => Successors::Inadmissible,
            },
        }
    }
}

/// The successors of one cell under every input, before storage.
struct Row {
    /// Successor count per input.
    counts: Vec<u32>,
    /// The successors, concatenated in input order, each list ascending.
    succs: Vec<CellId>,
    /// The nominal successor's cell per input.
    nominal: Vec<Option<CellId>>,
}

impl Row {
    fn with_capacity(n_inputs: usize) -> Self {
        Row { counts: Vec::with_capacity(n_inputs), succs: Vec::new(), nominal: Vec::with_capacity(n_inputs) }
    }
}

/// Figures of one abstraction build.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct AbstractionStats {
    /// Number of cells.
    pub cells: usize,
    /// Number of inputs.
    pub inputs: usize,
    /// Number of transitions (cell, input, successor).
    pub transitions: usize,
    /// Pairs (cell, input) with at least one successor.
    pub admissible_pairs: usize,
    /// Admissible pairs whose successors include the cell itself.
    pub self_loops: usize,
    /// Wall-clock seconds of the build.
    pub build_secs: f64,
    /// Worker threads used.
    pub threads: usize,
    /// Pairs (cell, input) processed per second.
    pub pairs_per_sec: f64,
    /// Bytes held by the transition store (post and pre lists with their row pointers).
    pub store_bytes: usize,
}

/// The transition relation in compressed rows.
#[derive(Debug, Clone, PartialEq)]
pub struct Abstraction {
    n_cells: usize,
    n_inputs: usize,
    /// Row pointers of the post lists, indexed by pair `cell * n_inputs + input`.
    post_ptr: Vec<usize>,
    /// Successor cells, ascending within each row.
    post: Vec<CellId>,
    /// Row pointers of the pre lists, indexed by successor cell.
    pre_ptr: Vec<usize>,
    /// Pairs `cell * n_inputs + input` whose post contains the row's cell, ascending.
    pre: Vec<u32>,
    /// Per pair, the cell of the nominal successor x(tau, s, u) (the reach box's centre); `None`
    /// for inadmissible pairs and hand-built abstractions.
    nominal: Vec<Option<CellId>>,
    stats: AbstractionStats,
}

impl Abstraction {
    /// Builds the transition relation for every (cell, input) pair in parallel. The result does not
    /// depend on the number of threads.
    pub fn build(over: &Overapproximation<'_>) -> Result<Self> {
        let start = Instant::now();
        let partition = over.partition();
        let n_cells = partition.n_cells();
        let n_inputs = over.inputs().n_inputs();
        check_pairs(n_cells, n_inputs)?;
        let dim = partition.dim();
        // Per cell: the successor count of each input and the successors, concatenated.
        let rows: Vec<Row> = (0..n_cells as u32)
            .into_par_iter()
            .map_init(
                || Rk4::new(dim),
                |rk4, c| -> Result<Row> {
                    let cell = partition.cell(CellId(c));
                    let mut row = Row::with_capacity(n_inputs);
                    for input in over.inputs().input_ids() {
                        let reach = over.reach_box(&cell, input, rk4)?;
                        match over.successors(&reach) {
                            Successors::Inadmissible => {
                                row.counts.push(0);
                                row.nominal.push(None);
                            }
                            Successors::Cells(range) => {
                                let before = row.succs.len();
                                partition.for_each_in_range(&range, |id| row.succs.push(id));
                                row.counts.push((row.succs.len() - before) as u32);
                                row.nominal.push(partition.cell_of(&reach.centre()));
                            }
                        }
                    }
                    Ok(row)
                },
            )
            .collect::<Result<Vec<_>>>()?;

        let mut abstraction = Abstraction::from_rows(n_cells, n_inputs, rows);
        let build_secs = start.elapsed().as_secs_f64();
        abstraction.stats.build_secs = build_secs;
        abstraction.stats.pairs_per_sec = (n_cells * n_inputs) as f64 / build_secs.max(1e-12);
        Ok(abstraction)
    }

    /// An abstraction from explicit transitions `(cell, input, successors)`, for hand-built examples
    /// and tests. Pairs not listed are inadmissible; successor lists are sorted and deduplicated.
    /// Fails if an id is out of range.
    pub fn from_transitions(
        n_cells: usize,
        n_inputs: usize,
        transitions: &[(u32, u32, Vec<u32>)],
    ) -> Result<Self> {
        let mut per_pair: Vec<Vec<CellId>> = vec![Vec::new(); n_cells * n_inputs];
        for (cell, input, succs) in transitions {
            let (c, u) = (*cell as usize, *input as usize);
            if c >= n_cells || u >= n_inputs || succs.iter().any(|s| *s as usize >= n_cells) {
                return Err(Error::invalid(
                    "transitions",
                    format!("({cell}, {input}, {succs:?}) has an id out of range"),
                ));
            }
            let row = &mut per_pair[c * n_inputs + u];
            row.extend(succs.iter().map(|s| CellId(*s)));
            row.sort_unstable();
            row.dedup();
        }
        let rows = per_pair
            .chunks(n_inputs.max(1))
            .map(|chunk| Row {
                counts: chunk.iter().map(|r| r.len() as u32).collect(),
                succs: chunk.concat(),
                nominal: vec![None; chunk.len()],
            })
            .collect();
        Ok(Abstraction::from_rows(n_cells, n_inputs, rows))
    }

    /// The compressed store from per-cell rows (successor count per input, successors
    /// concatenated in input order, each list ascending).
    fn from_rows(n_cells: usize, n_inputs: usize, rows: Vec<Row>) -> Self {
        let n_transitions: usize = rows.iter().map(|r| r.succs.len()).sum();
        let mut post_ptr = Vec::with_capacity(n_cells * n_inputs + 1);
        let mut post = Vec::with_capacity(n_transitions);
        let mut nominal = Vec::with_capacity(n_cells * n_inputs);
        post_ptr.push(0);
        for row in rows {
            let mut offset = 0usize;
            for count in row.counts {
                offset += count as usize;
                post_ptr.push(post.len() + offset);
            }
            post.extend(row.succs);
            nominal.extend(row.nominal);
        }
        // Pre lists by counting sort over the successor; pairs visited in ascending order.
        let mut pre_ptr = vec![0usize; n_cells + 1];
        for s in &post {
            pre_ptr[s.index() + 1] += 1;
        }
        for i in 0..n_cells {
            pre_ptr[i + 1] += pre_ptr[i];
        }
        let mut fill = pre_ptr.clone();
        let mut pre = vec![0u32; n_transitions];
        for pair in 0..n_cells * n_inputs {
            for s in &post[post_ptr[pair]..post_ptr[pair + 1]] {
                pre[fill[s.index()]] = pair as u32;
                fill[s.index()] += 1;
            }
        }
        let mut admissible_pairs = 0;
        let mut self_loops = 0;
        for pair in 0..n_cells * n_inputs {
            let row = &post[post_ptr[pair]..post_ptr[pair + 1]];
            if !row.is_empty() {
                admissible_pairs += 1;
                let cell = CellId((pair / n_inputs) as u32);
                if row.binary_search(&cell).is_ok() {
                    self_loops += 1;
                }
            }
        }
        let store_bytes = post_ptr.len() * size_of::<usize>()
            + post.len() * size_of::<CellId>()
            + pre_ptr.len() * size_of::<usize>()
            + pre.len() * size_of::<u32>()
            + nominal.len() * size_of::<Option<CellId>>();
        let stats = AbstractionStats {
            cells: n_cells,
            inputs: n_inputs,
            transitions: n_transitions,
            admissible_pairs,
            self_loops,
            build_secs: 0.0,
            threads: rayon::current_num_threads(),
            pairs_per_sec: 0.0,
            store_bytes,
        };
        Abstraction { n_cells, n_inputs, post_ptr, post, pre_ptr, pre, nominal, stats }
    }

    /// Number of cells.
    pub fn n_cells(&self) -> usize {
        self.n_cells
    }

    /// Number of inputs.
    pub fn n_inputs(&self) -> usize {
        self.n_inputs
    }

    /// Number of transitions.
    pub fn n_transitions(&self) -> usize {
        self.post.len()
    }

    /// The build's figures.
    pub fn stats(&self) -> &AbstractionStats {
        &self.stats
    }

    fn pair(&self, cell: CellId, input: InputId) -> usize {
        cell.index() * self.n_inputs + input.index()
    }

    /// The successors `Delta2(cell, input)`, ascending; empty if the input is inadmissible.
    pub fn post(&self, cell: CellId, input: InputId) -> &[CellId] {
        let p = self.pair(cell, input);
        &self.post[self.post_ptr[p]..self.post_ptr[p + 1]]
    }

    /// Whether the input is admissible at the cell (has successors).
    pub fn is_admissible(&self, cell: CellId, input: InputId) -> bool {
        !self.post(cell, input).is_empty()
    }

    /// The admissible inputs of a cell, ascending.
    pub fn admissible_inputs(&self, cell: CellId) -> impl Iterator<Item = InputId> + '_ {
        (0..self.n_inputs as u32).map(InputId).filter(move |u| self.is_admissible(cell, *u))
    }

    /// The pairs (cell, input) whose successors contain `succ`, ascending by pair.
    pub fn pre(&self, succ: CellId) -> impl Iterator<Item = (CellId, InputId)> + '_ {
        let n_inputs = self.n_inputs as u32;
        self.pre[self.pre_ptr[succ.index()]..self.pre_ptr[succ.index() + 1]]
            .iter()
            .map(move |p| (CellId(p / n_inputs), InputId(p % n_inputs)))
    }

    /// The cell of the nominal successor of a pair (the centre of its reach box), if known.
    pub fn nominal_successor(&self, cell: CellId, input: InputId) -> Option<CellId> {
        self.nominal[self.pair(cell, input)]
    }

    /// The number of successors of a pair (the counter of SCOTS's Algorithm 2).
    pub fn n_post(&self, cell: CellId, input: InputId) -> usize {
        self.post(cell, input).len()
    }

    /// The same relation, ignoring timing figures (for determinism comparisons).
    pub fn same_relation(&self, other: &Abstraction) -> bool {
        self.n_cells == other.n_cells
            && self.n_inputs == other.n_inputs
            && self.post_ptr == other.post_ptr
            && self.post == other.post
            && self.pre_ptr == other.pre_ptr
            && self.pre == other.pre
            && self.nominal == other.nominal
    }
}

/// Writes the abstraction as JSON (`"format": "symbench-abstraction", "version": 1`): the cells with
/// bounds, `q` and, for zoom cells, `zoom_parent` (the grid cell they refine); the inputs; and one
/// `[cell, input, [succ, ...]]` row per admissible pair, so that the relation can be verified
/// independently.
pub fn export_json(
    out: &mut dyn Write,
    over: &Overapproximation<'_>,
    abstraction: &Abstraction,
) -> std::io::Result<()> {
    let partition = over.partition();
    let params = over.params();
    let dynamics = over.dynamics();
    let parameters: serde_json::Map<String, serde_json::Value> =
        dynamics.parameters().into_iter().map(|(k, v)| (k, serde_json::json!(v))).collect();
    let header = serde_json::json!({
        "name": dynamics.name(),
        "state_dim": dynamics.state_dim(),
        "input_dim": dynamics.input_dim(),
        "parameters": parameters,
    });
    writeln!(out, "{{")?;
    writeln!(out, "  \"format\": \"symbench-abstraction\",")?;
    writeln!(out, "  \"version\": 1,")?;
    writeln!(out, "  \"tau_secs\": {},", json(&params.tau_secs))?;
    writeln!(out, "  \"system\": {},", header)?;
    writeln!(
        out,
        "  \"growth_bound\": {}, \"overflow\": {}, \"nominal_start\": {}, \"sound\": {},",
        json(&params.growth_bound.name()),
        json(&params.overflow.name()),
        json(&params.nominal_start),
        params.is_sound()
    )?;
    writeln!(out, "  \"domain\": {},", json(&partition.domain()))?;
    writeln!(out, "  \"cells\": [")?;
    for id in partition.cell_ids() {
        let cell = partition.cell(id);
        let sep = if id.index() + 1 < partition.n_cells() { "," } else { "" };
        let zoom = match cell.zoom_parent {
            Some(g) => format!(", \"zoom_parent\": {}", g.0),
            None => String::new(),
        };
        writeln!(
            out,
            "    {{\"id\": {}, \"lo\": {}, \"hi\": {}, \"q\": {}{zoom}}}{sep}",
            id.0,
            json(&cell.lo),
            json(&cell.hi),
            json(&cell.q)
        )?;
    }
    writeln!(out, "  ],")?;
    let inputs: Vec<&[f64]> = over.inputs().input_ids().map(|u| over.inputs().input(u)).collect();
    writeln!(out, "  \"inputs\": {},", json(&inputs))?;
    writeln!(out, "  \"transitions\": [")?;
    let mut first = true;
    for cell in partition.cell_ids() {
        for input in over.inputs().input_ids() {
            let succ = abstraction.post(cell, input);
            if succ.is_empty() {
                continue;
            }
            if !first {
                writeln!(out, ",")?;
            }
            first = false;
            let ids: Vec<u32> = succ.iter().map(|s| s.0).collect();
            write!(out, "    [{}, {}, {}]", cell.0, input.0, json(&ids))?;
        }
    }
    writeln!(out, "\n  ]")?;
    writeln!(out, "}}")?;
    Ok(())
}

/// One value as compact JSON (non-finite numbers become `null`).
fn json<T: serde::Serialize + ?Sized>(value: &T) -> String {
    serde_json::to_string(value).unwrap_or_else(|_| "null".into())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Arm;
    use crate::quantize::{CellSet, Logarithmic, Quantizer};

    fn paper_partition() -> Partition {
        let q = Quantizer::Logarithmic(Logarithmic::from_eta_a(0.2, 0.4).expect("valid"));
        let axis = q.axis(-1.0, 1.0, CellSet::LevelsInX).expect("axis");
        Partition::new(vec![axis.clone(), axis]).expect("partition")
    }

    fn paper_inputs() -> InputSet {
        let axis = Quantizer::uniform(0.2).expect("valid").axis(-2.5, 2.5, CellSet::LevelsInX);
        InputSet::product(&[axis.expect("axis")]).expect("inputs")
    }

    fn params(growth_bound: GrowthBound) -> AbstractionParams {
        AbstractionParams {
            tau_secs: 0.2,
            nominal_substeps: 20,
            nominal_start: NominalStart::Q,
            growth_bound,
            overflow: Overflow::Inadmissible,
            disturbance: vec![0.0, 0.0],
            integration_margin: 0.0,
        }
    }

    /// THEORY.md 7.5: the deviation around q is theta1 |q_i| off the dead zone (0.18 for 0.72) and the
    /// dead-zone half-width on it (0.4, not eq. (10)'s theta1 · 1 = 0.25).
    #[test]
    fn initial_radius_is_the_true_deviation_around_q() {
        let (p, inputs) = (paper_partition(), paper_inputs());
        let params = params(GrowthBound::Metzler);
        let over = Overapproximation::new(&p, &Arm::PAPER, &inputs, &params).expect("valid");
        let cell = p.cell(CellId(22)); // q = (0.72, 0)
        let r0 = over.initial_radius(&cell, &cell.q);
        assert!((r0[0] - 0.18).abs() < 1e-12 && (r0[1] - 0.4).abs() < 1e-12, "{r0:?}");
        let centre = cell.centre();
        let r_centre = over.initial_radius(&cell, &centre);
        assert!((r_centre[0] - 0.15).abs() < 1e-12, "{r_centre:?}");
    }

    /// THEORY.md 8.2: eq. (10) with L1 = 6 gives 0.5976 for |q| = 0.72, 0.3984 for 0.48 and 0.8300 for 0.
    #[test]
    fn paper_radius_matches_the_printed_formula() {
        let (p, inputs) = (paper_partition(), paper_inputs());
        let params = params(GrowthBound::PaperLiteral { lipschitz: 6.0, theta1: vec![0.25, 0.25] });
        let over = Overapproximation::new(&p, &Arm::PAPER, &inputs, &params).expect("valid");
        let cell = p.cell(CellId(19)); // q = (0.48, 0.72)
        let r = over.grown_radius(&cell, InputId(0), &[0.0, 0.0]);
        assert!((r[0] - 0.3984).abs() < 1e-4 && (r[1] - 0.5976).abs() < 1e-4, "{r:?}");
        let centre = p.cell(CellId(12));
        let r = over.grown_radius(&centre, InputId(0), &[0.0, 0.0]);
        assert!((r[0] - 0.8300).abs() < 1e-4, "{r:?}");
    }

    #[test]
    fn metzler_radius_is_the_matrix_exponential() {
        let (p, inputs) = (paper_partition(), paper_inputs());
        let params = params(GrowthBound::Metzler);
        let over = Overapproximation::new(&p, &Arm::PAPER, &inputs, &params).expect("valid");
        let cell = p.cell(CellId(12));
        let r = over.grown_radius(&cell, InputId(12), &[0.4, 0.4]);
        // e^{0.2 L_M} (0.4, 0.4) with THEORY.md 8.2's matrix.
        assert!((r[0] - 0.4 * (1.03579 + 0.17505)).abs() < 1e-4, "{r:?}");
        assert!((r[1] - 0.4 * (0.34310 + 0.77321)).abs() < 1e-4, "{r:?}");
    }

    #[test]
    fn boxes_leaving_the_domain_are_inadmissible_or_clipped() {
        let (p, inputs) = (paper_partition(), paper_inputs());
        let sound = params(GrowthBound::Metzler);
        let over = Overapproximation::new(&p, &Arm::PAPER, &inputs, &sound).expect("valid");
        let outside = BoxN::new(vec![0.8, 0.0], vec![1.0, 0.1]);
        assert_eq!(over.successors(&outside), Successors::Inadmissible);
        let clip = AbstractionParams { overflow: Overflow::Clip, ..sound.clone() };
        let over = Overapproximation::new(&p, &Arm::PAPER, &inputs, &clip).expect("valid");
        assert!(matches!(over.successors(&outside), Successors::Cells(_)));
        let far = BoxN::new(vec![2.0, 2.0], vec![3.0, 3.0]);
        assert_eq!(over.successors(&far), Successors::Inadmissible);
    }

    #[test]
    fn from_transitions_rejects_bad_ids() {
        assert!(Abstraction::from_transitions(2, 1, &[(0, 0, vec![2])]).is_err());
        let a = Abstraction::from_transitions(2, 1, &[(0, 0, vec![1, 0, 1])]).expect("valid");
        assert_eq!(a.post(CellId(0), InputId(0)), &[CellId(0), CellId(1)]);
        assert_eq!(a.stats().self_loops, 1);
    }
}
