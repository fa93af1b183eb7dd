//! Model mismatch, measured: the Rapier arm against the ODE plant from the same states, inputs
//! and delays, over one sampling period from a grid of cell centres and over a long horizon, and
//! whether the abstraction's disturbance bound w covers the per-period deviation through its
//! growth bound `r' = L_M r + w` (Reissig, Weber & Rungger 2017, Thm. VIII.5). Knows plants,
//! cells and inputs, not abstractions or controllers; never prints.

use std::time::Instant;

use rayon::prelude::*;

use crate::abstraction::{InputId, InputSet};
use crate::error::{Error, Result};
use crate::math::{LinearGrowth, SplitMix64};
use crate::model::{Arm, Dynamics};
use crate::plant::rapier::{ArmPhysics, arm_plant};
use crate::plant::{Delays, PlantKind, PlantSample};
use crate::space::grid::{CellId, Partition};

/// How much to measure.
#[derive(Debug, Clone, PartialEq)]
pub struct MismatchParams {
    /// At most this many cells (evenly strided over the cell ids) start the per-period runs.
    pub max_cells: usize,
    /// The long run's length, s.
    pub horizon_secs: f64,
    /// Seed of the long run's input profile.
    pub seed: u64,
}

impl Default for MismatchParams {
    fn default() -> Self {
        MismatchParams { max_cells: 200, horizon_secs: 10.0, seed: 1 }
    }
}

/// What the comparison runs on.
pub struct MismatchSetup<'a> {
    /// The model (its growth matrix gives L_M).
    pub arm: &'a Arm,
    /// The simulated arm's physical parameters.
    pub physics: &'a ArmPhysics,
    /// The delays of eq. (21), shared by both plants.
    pub delays: &'a Delays,
    /// The partition: cell centres are the start states of the per-period runs.
    pub partition: &'a Partition,
    /// The input alphabet.
    pub inputs: &'a InputSet,
    /// Physics step, s.
    pub dt_secs: f64,
    /// Sampling period tau, s.
    pub tau_secs: f64,
    /// The abstraction's disturbance bound w.
    pub disturbance: &'a [f64],
    /// The long run's start state (its history is `delays.initial_history`).
    pub initial_state: &'a [f64],
}

/// The largest deviation over one sampling period, and whether w covers it.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PeriodMismatch {
    /// Start cells used.
    pub n_cells: usize,
    /// Inputs used from each.
    pub n_inputs: usize,
    /// Runs (cells × inputs), each on both plants.
    pub n_runs: usize,
    /// Per state component, the largest |x_rapier(t) - x_ode(t)| over all runs and physics steps
    /// of the period.
    pub max_deviation: Vec<f64>,
    /// Per component, the start state and input of the run that attained it.
    pub worst_start: Vec<Vec<f64>>,
    /// Per component, the input of that run.
    pub worst_input: Vec<Vec<f64>>,
    /// `∫_0^tau e^{L_M s} w ds`: the deviation over one period that w accounts for.
    pub bound: Vec<f64>,
    /// Whether `max_deviation <= bound` in every component.
    pub covered: bool,
    /// A w that would cover `max_deviation`: `w_i = delta_i / G_ii` with `G = ∫_0^tau e^{L_M s} ds`
    /// (entrywise non-negative for a Metzler L_M, so `G w >= delta`).
    pub suggested_disturbance: Vec<f64>,
}

/// The largest deviation over a long run of a fixed input profile.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct HorizonMismatch {
    /// Length, s.
    pub horizon_secs: f64,
    /// The start state.
    pub initial_state: Vec<f64>,
    /// Sampling periods (one input each, drawn from the alphabet with the seed).
    pub n_periods: usize,
    /// Per component, the largest deviation over all physics steps.
    pub max_deviation: Vec<f64>,
    /// Per component, when it was attained, s.
    pub at_secs: Vec<f64>,
    /// Per component, the largest |x| of the ODE run (to judge the deviation against).
    pub max_abs_state: Vec<f64>,
}

/// Both measurements.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct MismatchReport {
    /// Over one sampling period.
    pub period: PeriodMismatch,
    /// Over the long run.
    pub horizon: HorizonMismatch,
    /// Wall-clock time, s.
    pub check_secs: f64,
}

impl MismatchReport {
    /// Whether the world's w covers the per-period mismatch.
    pub fn covered(&self) -> bool {
        self.period.covered
    }
}

/// Runs one input profile (one input per period of `tau_secs`) on both plants from `x0`; the
/// samples of the Rapier run and of the ODE run.
fn both_runs(
    setup: &MismatchSetup<'_>,
    delays: &Delays,
    x0: &[f64],
    profile: &[&[f64]],
) -> Result<[Vec<PlantSample>; 2]> {
    let mut out = [Vec::new(), Vec::new()];
    for (kind, samples) in [PlantKind::Rapier, PlantKind::Ode].into_iter().zip(out.iter_mut()) {
        let mut plant = arm_plant(kind, setup.arm, setup.physics, x0, setup.dt_secs, delays, None)?;
        for u in profile {
            crate::interrupt::check("plant-check")?;
            plant.advance(u, setup.tau_secs, samples)?;
        }
    }
    Ok(out)
}

/// Per component, the largest deviation and the index of the sample attaining it.
fn deviation(a: &[PlantSample], b: &[PlantSample], n: usize) -> (Vec<f64>, Vec<usize>) {
    let mut worst = vec![0.0; n];
    let mut at = vec![0; n];
    for (k, (p, q)) in a.iter().zip(b).enumerate() {
        for i in 0..n {
            let d = (p.x[i] - q.x[i]).abs();
            if d > worst[i] {
                worst[i] = d;
                at[i] = k;
            }
        }
    }
    (worst, at)
}

/// Measures the mismatch between the Rapier arm and the ODE plant (`symbench plant-check`).
///
/// Per period: from the centres of at most `max_cells` cells (every k-th cell id), with every
/// input, one period on both plants with the world's delays and the start state held as history.
/// The growth bound covers a mismatch δ over one period if `δ_i <= (∫_0^tau e^{L_M s} w ds)_i`;
/// this is necessary for `x' ∈ f(x, u) + [-w, w]` to describe the Rapier arm, not sufficient.
/// Long run: `horizon_secs` from `initial_state` with the world's initial history, one seeded
/// random input of the alphabet per period.
pub fn plant_check(setup: &MismatchSetup<'_>, params: &MismatchParams) -> Result<MismatchReport> {
    let started = Instant::now();
    validate(setup, params)?;
    let period = period_mismatch(setup, params)?;
    let horizon = horizon_mismatch(setup, params)?;
    Ok(MismatchReport { period, horizon, check_secs: started.elapsed().as_secs_f64() })
}

fn validate(setup: &MismatchSetup<'_>, params: &MismatchParams) -> Result<()> {
    let n = setup.arm.state_dim();
    if params.max_cells == 0 {
        return Err(Error::invalid("cells", "must be at least 1"));
    }
    if !(params.horizon_secs.is_finite() && params.horizon_secs >= 0.0) {
        return Err(Error::invalid(
            "horizon_secs",
            format!("must be non-negative, got {}", params.horizon_secs),
        ));
    }
    if setup.inputs.n_inputs() == 0 || setup.partition.n_cells() == 0 {
        return Err(Error::invalid("input", "plant-check needs at least one cell and one input"));
    }
    if setup.disturbance.len() != n {
        return Err(Error::invalid("abstraction.disturbance", format!("needs {n} components")));
    }
    Ok(())
}

/// One period from every k-th cell centre with every input, on both plants, and whether the
/// disturbance's growth bound covers the largest deviation.
fn period_mismatch(setup: &MismatchSetup<'_>, params: &MismatchParams) -> Result<PeriodMismatch> {
    let n = setup.arm.state_dim();
    let n_cells_all = setup.partition.n_cells();
    let stride = n_cells_all.div_ceil(params.max_cells).max(1);
    let cells: Vec<CellId> = (0..n_cells_all).step_by(stride).map(|i| CellId(i as u32)).collect();
    let inputs: Vec<InputId> = setup.inputs.input_ids().collect();
    let pairs: Vec<(CellId, InputId)> =
        cells.iter().flat_map(|c| inputs.iter().map(move |u| (*c, *u))).collect();
    let held = setup.delays.with_constant_history();
    let task = crate::progress::Task::new("plant-check: one period on both plants", pairs.len() as u64);
    let runs: Vec<(Vec<f64>, Vec<f64>)> = pairs
        .par_iter()
        .map(|(cell, input)| {
            let x0 = setup.partition.cell(*cell).centre();
            let u = setup.inputs.input(*input);
            let [a, b] = both_runs(setup, &held, &x0, &[u])?;
            task.advance(1);
            Ok((x0, deviation(&a, &b, n).0))
        })
        .collect::<Result<Vec<_>>>()?;
    let mut max_deviation = vec![0.0; n];
    let mut worst_start = vec![Vec::new(); n];
    let mut worst_input = vec![Vec::new(); n];
    for ((x0, dev), (_, input)) in runs.iter().zip(&pairs) {
        for i in 0..n {
            if dev[i] > max_deviation[i] || worst_start[i].is_empty() {
                max_deviation[i] = dev[i];
                worst_start[i] = x0.clone();
                worst_input[i] = setup.inputs.input(*input).to_vec();
            }
        }
    }
    let (bound, suggested_disturbance) = covering(setup, &max_deviation);
    let covered = max_deviation.iter().zip(&bound).all(|(d, b)| d <= b);
    Ok(PeriodMismatch {
        n_cells: cells.len(),
        n_inputs: inputs.len(),
        n_runs: pairs.len(),
        max_deviation,
        worst_start,
        worst_input,
        bound,
        covered,
        suggested_disturbance,
    })
}

/// The disturbance's bound over one period, `∫_0^tau e^{L_M s} w ds`, and the w that would
/// cover `deviation`: `w_i = δ_i / G_ii` with `G = ∫_0^tau e^{L_M s} ds` (non-negative).
fn covering(setup: &MismatchSetup<'_>, deviation: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let n = deviation.len();
    let growth_matrix = setup.arm.growth_matrix(&vec![0.0; setup.inputs.dim()]);
    let bound = LinearGrowth::new(&growth_matrix, setup.disturbance, setup.tau_secs).disturbance_term;
    let suggested = (0..n)
        .map(|i| {
            let mut unit = vec![0.0; n];
            unit[i] = 1.0;
            let g_ii = LinearGrowth::new(&growth_matrix, &unit, setup.tau_secs).disturbance_term[i];
            deviation[i] / g_ii
        })
        .collect();
    (bound, suggested)
}

/// The long run from the initial state with seeded inputs of the alphabet.
fn horizon_mismatch(setup: &MismatchSetup<'_>, params: &MismatchParams) -> Result<HorizonMismatch> {
    let n = setup.arm.state_dim();
    let n_periods = (params.horizon_secs / setup.tau_secs).round() as usize;
    let mut rng = SplitMix64::new(params.seed);
    let n_inputs = setup.inputs.n_inputs();
    let profile: Vec<&[f64]> = (0..n_periods)
        .map(|_| {
            let k = ((rng.next_f64() * n_inputs as f64) as usize).min(n_inputs - 1);
            setup.inputs.input(InputId(k as u32))
        })
        .collect();
    let [a, b] = both_runs(setup, setup.delays, setup.initial_state, &profile)?;
    let (max_dev, at) = deviation(&a, &b, n);
    let max_abs_state =
        (0..n).map(|i| b.iter().map(|s| s.x[i].abs()).fold(0.0, f64::max)).collect::<Vec<_>>();
    Ok(HorizonMismatch {
        horizon_secs: n_periods as f64 * setup.tau_secs,
        initial_state: setup.initial_state.to_vec(),
        n_periods,
        max_deviation: max_dev,
        at_secs: at.iter().map(|k| a.get(*k).map_or(0.0, |s| s.t_secs)).collect(),
        max_abs_state,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::space::quantize::{CellSet, Quantizer};

    fn setup_parts() -> (Partition, InputSet) {
        let q = Quantizer::uniform(0.5).expect("quantizer");
        let axis = q.axis(-1.0, 1.0, CellSet::CoverX).expect("axis");
        let partition = Partition::new(vec![axis.clone(), axis]).expect("partition");
        let uq = Quantizer::uniform(1.0).expect("quantizer");
        let inputs =
            InputSet::product(&[uq.axis(-2.0, 2.0, CellSet::CoverX).expect("axis")]).expect("inputs");
        (partition, inputs)
    }

    #[test]
    fn deviation_is_small_and_a_large_w_covers_it() {
        let (partition, inputs) = setup_parts();
        let delays = Delays::none(1);
        let physics = ArmPhysics::default();
        let arm = Arm::PAPER;
        let mut setup = MismatchSetup {
            arm: &arm,
            physics: &physics,
            delays: &delays,
            partition: &partition,
            inputs: &inputs,
            dt_secs: 0.001,
            tau_secs: 0.2,
            disturbance: &[0.0, 0.0],
            initial_state: &[-0.48, 0.0],
        };
        let params = MismatchParams { max_cells: 5, horizon_secs: 1.0, seed: 1 };
        let report = plant_check(&setup, &params).expect("runs");
        assert_eq!(report.period.n_runs, report.period.n_cells * report.period.n_inputs);
        assert!(report.period.n_cells <= 5);
        assert!(!report.covered(), "w = 0 covers no mismatch: {:?}", report.period);
        for i in 0..2 {
            assert!(
                report.period.max_deviation[i] > 0.0 && report.period.max_deviation[i] < 1e-3,
                "{:?}",
                report
            );
            assert!(report.horizon.max_deviation[i] < 1e-3);
        }
        assert_eq!(report.horizon.n_periods, 5);
        // The suggested w covers the measurement by construction.
        let w = report.period.suggested_disturbance.clone();
        setup.disturbance = &w;
        let again = plant_check(&setup, &params).expect("runs");
        assert_eq!(again.period.max_deviation, report.period.max_deviation, "deterministic");
        assert!(again.covered(), "{:?}", again.period);
    }
}
