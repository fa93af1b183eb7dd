//! The feedback-refinement checker: Theorem 1 tested rather than assumed. For every admissible
//! (cell, input) pair it samples concrete states of the cell (a grid including the corners, plus
//! seeded random points), integrates each over one period with a finer RK4 than the abstraction
//! used, and verifies condition (ii) of Definition 4: every cell related to the concrete successor
//! (every closed cell containing it) is listed in `Delta2(cell, input)`. A miss is a concrete
//! counterexample. Sampling can refute soundness, never prove it.

pub mod time_delay;

use std::time::Instant;

use rayon::prelude::*;

use crate::abstraction::{Abstraction, InputId, Overapproximation};
use crate::error::{Error, Result};
use crate::math::{BoxN, Rk4, SplitMix64};
use crate::space::grid::{CellId, Partition};

/// How the checker samples.
#[derive(Debug, Clone, PartialEq)]
pub struct CheckParams {
    /// Grid points per axis in each cell, including both ends (at least 2, so corners are sampled).
    pub grid_per_axis: usize,
    /// Random points per cell in addition to the grid.
    pub random_per_cell: usize,
    /// Seed of the random points (each cell derives its own stream, so results do not depend on
    /// the thread count).
    pub seed: u64,
    /// RK4 substeps of the concrete integration over one period.
    pub substeps: usize,
    /// How many counterexamples to keep (all violations are counted).
    pub max_counterexamples: usize,
}

impl Default for CheckParams {
    fn default() -> Self {
        CheckParams { grid_per_axis: 3, random_per_cell: 16, seed: 1, substeps: 200, max_counterexamples: 20 }
    }
}

/// A concrete refutation of the refinement relation.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Counterexample {
    /// The abstract state sampled.
    pub cell: CellId,
    /// The input symbol.
    pub input: InputId,
    /// Its concrete value.
    pub u: Vec<f64>,
    /// The concrete start state (in the closed cell).
    pub x: Vec<f64>,
    /// The concrete successor `x(tau, x, u)`.
    pub successor: Vec<f64>,
    /// The cells containing the successor that are not listed (empty if it left the domain).
    pub missing: Vec<CellId>,
    /// Whether the successor left the domain.
    pub left_domain: bool,
    /// The successor cells the abstraction lists.
    pub listed: Vec<CellId>,
}

/// The checker's figures.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct CheckReport {
    /// Admissible pairs checked.
    pub pairs_checked: usize,
    /// Concrete (point, input) simulations.
    pub points_checked: usize,
    /// Simulations whose successor was not covered.
    pub violations: usize,
    /// Pairs with at least one violation.
    pub violating_pairs: usize,
    /// The first counterexamples, in (cell, input) order.
    pub counterexamples: Vec<Counterexample>,
    /// RK4 substeps of the concrete integration.
    pub substeps: usize,
    /// The largest difference, over admissible pairs, between the abstraction's nominal successor
    /// and the same start integrated with the checker's substeps: an estimate of the nominal RK4's
    /// error, which `integration_margin` must cover.
    pub max_nominal_error: f64,
    /// The abstraction's `integration_margin`.
    pub integration_margin: f64,
    /// Whether the abstraction bounds its nominal solutions' error by proof (`integration =
    /// "validated"`): then its reach boxes do not rest on the RK4 estimate above.
    pub validated: bool,
    /// With validated integration, the largest proven bound of the nominal error over the inputs
    /// and components (the estimate above must lie below it, up to the checker's own error).
    pub validated_error: Option<f64>,
    /// Wall-clock seconds.
    pub check_secs: f64,
    /// Cells whose pairs were checked (all of them unless interrupted).
    pub cells_checked: usize,
    /// Cells of the partition.
    pub cells: usize,
    /// Whether a stop request ([`crate::interrupt`]) ended the check early: the counts are those
    /// of the cells checked until then.
    pub interrupted: bool,
}

/// What one cell's pairs contributed.
#[derive(Default)]
struct CellOutcome {
    pairs: usize,
    points: usize,
    violations: usize,
    violating_pairs: usize,
    max_nominal_error: f64,
    examples: Vec<Counterexample>,
}

impl CheckReport {
    /// Whether the estimated error of the nominal integration is within the margin; always with
    /// validated integration, whose enclosure covers it.
    pub fn margin_covers_integration(&self) -> bool {
        self.validated || self.max_nominal_error <= self.integration_margin
    }
}

/// The sample points of a cell: a grid of `g` points per axis over the closed cell (corners
/// included), then random points; deterministic per (seed, cell).
pub fn sample_points(cell_box: &BoxN, cell: CellId, params: &CheckParams) -> Vec<Vec<f64>> {
    let n = cell_box.dim();
    let g = params.grid_per_axis.max(2);
    let mut points = Vec::new();
    let mut multi = vec![0usize; n];
    loop {
        points.push(
            (0..n)
                .map(|i| {
                    let t = multi[i] as f64 / (g - 1) as f64;
                    if multi[i] == g - 1 {
                        cell_box.hi[i]
                    } else {
                        cell_box.lo[i] + t * (cell_box.hi[i] - cell_box.lo[i])
                    }
                })
                .collect(),
        );
        let mut k = n;
        loop {
            if k == 0 {
                break;
            }
            k -= 1;
            multi[k] += 1;
            if multi[k] < g {
                break;
            }
            multi[k] = 0;
        }
        if multi.iter().all(|m| *m == 0) {
            break;
        }
    }
    let mut rng = SplitMix64::new(params.seed ^ (u64::from(cell.0).wrapping_mul(0x9E37_79B9_7F4A_7C15)));
    for _ in 0..params.random_per_cell {
        points.push((0..n).map(|i| rng.uniform(cell_box.lo[i], cell_box.hi[i])).collect());
    }
    points
}

/// The cells whose closed box contains `x` (the cells related to `x` under `x ∈ cell`).
pub fn related_cells(partition: &Partition, x: &[f64]) -> Vec<CellId> {
    let point = BoxN::new(x.to_vec(), x.to_vec());
    let mut cells = Vec::new();
    if let Some(range) = partition.cells_meeting(&point) {
        partition.for_each_in_range(&range, |id| cells.push(id));
    }
    cells
}

/// Checks the abstraction against sampled concrete trajectories of the (disturbance-free) system.
/// A stop request ([`crate::interrupt`], polled per cell) skips the cells not yet started; the
/// report then counts the cells checked and says `interrupted`.
pub fn check(
    over: &Overapproximation<'_>,
    abstraction: &Abstraction,
    params: &CheckParams,
) -> Result<CheckReport> {
    if params.substeps == 0 {
        return Err(Error::invalid("substeps", "must be at least 1"));
    }
    let start = Instant::now();
    let partition = over.partition();
    let dim = partition.dim();
    let task = crate::progress::Task::new("check: cells", partition.n_cells() as u64);
    let per_cell: Vec<Option<CellOutcome>> = (0..partition.n_cells() as u32)
        .into_par_iter()
        .map_init(
            || Rk4::new(dim),
            |rk4, c| {
                if crate::interrupt::requested() {
                    return None;
                }
                let out = check_cell(over, abstraction, params, CellId(c), rk4);
                task.advance(1);
                Some(out)
            },
        )
        .collect();
    let mut report = CheckReport {
        pairs_checked: 0,
        points_checked: 0,
        violations: 0,
        violating_pairs: 0,
        counterexamples: Vec::new(),
        substeps: params.substeps,
        max_nominal_error: 0.0,
        integration_margin: over.params().integration_margin,
        validated: over.is_validated(),
        validated_error: over.is_validated().then(|| {
            over.inputs()
                .input_ids()
                .filter_map(|u| over.validated_error(u))
                .flat_map(|e| e.into_iter())
                .fold(0.0, f64::max)
        }),
        check_secs: 0.0,
        cells_checked: per_cell.iter().flatten().count(),
        cells: partition.n_cells(),
        interrupted: per_cell.iter().any(Option::is_none),
    };
    for out in per_cell.into_iter().flatten() {
        report.pairs_checked += out.pairs;
        report.points_checked += out.points;
        report.violations += out.violations;
        report.violating_pairs += out.violating_pairs;
        report.max_nominal_error = report.max_nominal_error.max(out.max_nominal_error);
        let room = params.max_counterexamples.saturating_sub(report.counterexamples.len());
        report.counterexamples.extend(out.examples.into_iter().take(room));
    }
    report.check_secs = start.elapsed().as_secs_f64();
    Ok(report)
}

/// Every admissible pair of one cell: the nominal RK4's own error against the checker's finer
/// integration, and each sample point's concrete successor against the listed cells.
fn check_cell(
    over: &Overapproximation<'_>,
    abstraction: &Abstraction,
    params: &CheckParams,
    cell_id: CellId,
    rk4: &mut Rk4,
) -> CellOutcome {
    let (partition, inputs, dynamics) = (over.partition(), over.inputs(), over.dynamics());
    let tau = over.params().tau_secs;
    let cell = partition.cell(cell_id);
    let points = sample_points(&cell.bounds(), cell_id, params);
    let mut out = CellOutcome::default();
    let start_point = over.nominal_start(&cell);
    for input in inputs.input_ids() {
        let listed = abstraction.post(cell_id, input);
        if listed.is_empty() {
            continue;
        }
        out.pairs += 1;
        let u = inputs.input(input);
        if let Ok(nominal) = over.nominal_post(&start_point, input, rk4) {
            let mut fine = start_point.clone();
            rk4.integrate(|x, dx| dynamics.rhs(x, u, dx), &mut fine, tau, params.substeps);
            let error = nominal.iter().zip(&fine).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
            out.max_nominal_error = out.max_nominal_error.max(error);
        }
        let mut pair_bad = false;
        for x in &points {
            out.points += 1;
            let mut y = x.clone();
            rk4.integrate(|x, dx| dynamics.rhs(x, u, dx), &mut y, tau, params.substeps);
            let related = related_cells(partition, &y);
            let missing: Vec<CellId> = related.iter().copied().filter(|s| !listed.contains(*s)).collect();
            if !related.is_empty() && missing.is_empty() {
                continue;
            }
            out.violations += 1;
            pair_bad = true;
            if out.examples.len() < params.max_counterexamples {
                out.examples.push(Counterexample {
                    cell: cell_id,
                    input,
                    u: u.to_vec(),
                    x: x.clone(),
                    successor: y,
                    missing,
                    left_domain: related.is_empty(),
                    listed: listed.to_vec(),
                });
            }
        }
        out.violating_pairs += usize::from(pair_bad);
    }
    out
}
