//! Soundness under random systems (issue 13 item 7): Theorem 1 as a property over families whose
//! growth bounds are known exactly, not over the shipped worlds only. Each case draws
//!
//! - a system: a random linear `x' = A x + B u` (Metzler bound `L_ii = A_ii`, `L_ij = |A_ij|`,
//!   exact), or the arm of eq. (18) with random `m` and `l` of either sign (the inverted arm and
//!   negative damping included);
//! - a quantizer per axis: uniform, logarithmic (eq. (20)), or logarithmic with random grid cells
//!   zoom-refined (eq. (7));
//! - a sampling period, a disturbance bound, and RK4 with the default margin or validated
//!   integration,
//!
//! builds the sound abstraction (Metzler growth bound, inadmissible overflow, centre start) and
//! runs the sampling checker on every admissible
//! pair. The sound modes must never produce a violation. A control test shows that the same
//! checker does find violations when the growth bound is too small, so the property can fail.
//!
//! Seeded (`SYMBENCH_PROPTEST_SEED`, default 11), so that the default suite replays the same cases.

use nalgebra::DMatrix;
use proptest::prelude::*;
use proptest::test_runner::RngSeed;
use symbench::abstraction::{
    Abstraction, AbstractionParams, GrowthBound, InputSet, Integration, NominalStart, Overapproximation,
    Overflow,
};
use symbench::check::{CheckParams, check};
use symbench::model::validated::{Rounded, Scalar, Series};
use symbench::model::{Arm, Dynamics};
use symbench::space::grid::{GridCell, Partition, ZoomRefinement};
use symbench::space::quantize::{CellSet, Logarithmic, Quantizer};

/// `x' = A x + B u` in two dimensions with one input.
#[derive(Debug, Clone)]
struct Linear {
    a: [[f64; 2]; 2],
    b: [f64; 2],
}

impl Dynamics for Linear {
    fn name(&self) -> &str {
        "linear"
    }
    fn state_dim(&self) -> usize {
        2
    }
    fn input_dim(&self) -> usize {
        1
    }
    fn rhs(&self, x: &[f64], u: &[f64], dx: &mut [f64]) {
        self.field(x, u, dx);
    }
    /// For validated integration: the same operations as Taylor series and as a running error
    /// analysis.
    fn field_series(&self, x: &[Series], u: &[f64], dx: &mut [Series]) -> bool {
        self.field(x, u, dx);
        true
    }
    fn field_rounded(&self, x: &[Rounded], u: &[f64], dx: &mut [Rounded]) -> bool {
        self.field(x, u, dx);
        true
    }
    /// The Jacobian is `A` everywhere: the Metzler bound is `A` with its off-diagonal entries
    /// made non-negative, and it is tight.
    fn growth_matrix(&self, _: &[f64]) -> DMatrix<f64> {
        let a = &self.a;
        DMatrix::from_row_slice(2, 2, &[a[0][0], a[0][1].abs(), a[1][0].abs(), a[1][1]])
    }
    fn parameters(&self) -> Vec<(String, f64)> {
        Vec::new()
    }
}

impl Linear {
    /// `A x + B u` in any arithmetic.
    fn field<S: Scalar>(&self, x: &[S], u: &[f64], dx: &mut [S]) {
        for (i, row) in self.a.iter().enumerate() {
            dx[i] = S::num(row[0]) * x[0] + S::num(row[1]) * x[1] + S::num(self.b[i]) * S::num(u[0]);
        }
    }
}

/// The system of a case.
#[derive(Debug, Clone)]
enum System {
    Linear(Linear),
    Arm(Arm),
}

impl System {
    fn dynamics(&self) -> &dyn Dynamics {
        match self {
            System::Linear(l) => l,
            System::Arm(a) => a,
        }
    }
}

fn system() -> impl Strategy<Value = System> {
    let coefficient = -2.0f64..2.0;
    prop_oneof![
        (
            [[coefficient.clone(), coefficient.clone()], [coefficient.clone(), coefficient]],
            [-1.0f64..1.0, -1.0f64..1.0]
        )
            .prop_map(|(a, b)| System::Linear(Linear { a, b })),
        (-4.0f64..4.0, -1.0f64..2.0).prop_map(|(m, l)| System::Arm(Arm { m, l })),
    ]
}

/// One axis's quantizer on `[-1, 1]`.
#[derive(Debug, Clone)]
enum AxisChoice {
    Uniform { eta: f64 },
    Logarithmic { eta: f64, a: f64 },
}

fn axis_choice() -> impl Strategy<Value = AxisChoice> {
    prop_oneof![
        (0.12f64..0.4).prop_map(|eta| AxisChoice::Uniform { eta }),
        (0.1f64..0.35, 0.05f64..0.3).prop_map(|(eta, a)| AxisChoice::Logarithmic { eta, a }),
    ]
}

fn axis(choice: &AxisChoice) -> symbench::space::quantize::Axis {
    let quantizer = match choice {
        AxisChoice::Uniform { eta } => Quantizer::uniform(*eta),
        AxisChoice::Logarithmic { eta, a } => Logarithmic::from_eta_a(*eta, *a).map(Quantizer::Logarithmic),
    };
    quantizer.and_then(|q| q.axis(-1.0, 1.0, CellSet::CoverX)).expect("a valid axis")
}

/// The partition of a case: its two axes, then zoom refinements of grid cells picked by
/// `zoom` (fractions of the grid cell count, each with its `Lambda delta`).
fn partition(axes: &[AxisChoice; 2], zoom: &[(f64, f64)]) -> Partition {
    let grid = Partition::new(axes.iter().map(axis).collect()).expect("partition");
    let n = grid.n_cells();
    let mut requests: Vec<ZoomRefinement> = zoom
        .iter()
        .map(|(at, lambda_delta)| ZoomRefinement {
            parent: GridCell(((at * n as f64) as usize).min(n - 1) as u32),
            lambda_delta: *lambda_delta,
            m_max: None,
        })
        .collect();
    requests.sort_by_key(|r| r.parent.0);
    requests.dedup_by_key(|r| r.parent.0);
    grid.refine(&requests).expect("refined")
}

fn inputs() -> InputSet {
    let axis = Quantizer::uniform(0.5).and_then(|q| q.axis(-1.0, 1.0, CellSet::LevelsInX)).expect("axis");
    InputSet::product(&[axis]).expect("inputs")
}

fn sound_params_with(tau_secs: f64, disturbance: f64, integration: Integration) -> AbstractionParams {
    AbstractionParams { integration, ..sound_params(tau_secs, disturbance) }
}

fn sound_params(tau_secs: f64, disturbance: f64) -> AbstractionParams {
    AbstractionParams {
        tau_secs,
        nominal_substeps: 10,
        nominal_start: NominalStart::Centre,
        growth_bound: GrowthBound::Metzler,
        overflow: Overflow::Inadmissible,
        disturbance: vec![disturbance; 2],
        integration_margin: 1e-6,
        invariant_coordinates: Vec::new(),
        skip_avoided_cells: false,
        integration: Integration::Rk4,
    }
}

/// The checker's sampling: the corners and midpoints of every cell plus two random points, RK4
/// at 20 times the abstraction's substeps. The disturbance is not sampled (the checker
/// integrates the nominal vector field), so a case with `w > 0` is only more conservative.
fn check_params(seed: u64) -> CheckParams {
    CheckParams { grid_per_axis: 3, random_per_cell: 2, seed, substeps: 200, max_counterexamples: 3 }
}

fn seed() -> u64 {
    std::env::var("SYMBENCH_PROPTEST_SEED").ok().and_then(|v| v.parse().ok()).unwrap_or(11)
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 96,
        failure_persistence: None,
        rng_seed: RngSeed::Fixed(seed()),
        ..ProptestConfig::default()
    })]
    /// No violation of the feedback refinement relation on any admissible pair, whatever the
    /// system, quantizers, zoom cells, period and disturbance.
    #[test]
    fn the_sound_abstraction_of_a_random_system_has_no_violation(
        system in system(),
        axes in [axis_choice(), axis_choice()],
        zoom in proptest::collection::vec((0.0f64..1.0, 0.04f64..0.3), 0..3),
        tau_secs in 0.05f64..0.4,
        disturbance in prop_oneof![Just(0.0), 0.0f64..0.05],
        integration in prop_oneof![Just(Integration::Rk4), Just(Integration::Validated)],
        check_seed in any::<u64>(),
    ) {
        let partition = partition(&axes, &zoom);
        let inputs = inputs();
        let params = sound_params_with(tau_secs, disturbance, integration);
        let over = Overapproximation::new(&partition, system.dynamics(), &inputs, &params).expect("valid");
        let abstraction = Abstraction::build(&over).expect("builds");
        let report = check(&over, &abstraction, &check_params(check_seed)).expect("checks");
        prop_assert_eq!(report.violations, 0, "{:?}", report.counterexamples.first());
    }
}

/// The control: the same cases with the growth bound replaced by a scalar Lipschitz constant of
/// 0 (no growth at all, unsound for every expanding system) give violations, so the property
/// above is one the checker can refute.
#[test]
fn an_unsound_growth_bound_on_the_same_families_is_caught() {
    let systems = [
        System::Linear(Linear { a: [[1.5, 0.5], [-0.5, 1.0]], b: [0.3, -0.2] }),
        System::Arm(Arm { m: -3.0, l: -0.5 }),
    ];
    let axes = [AxisChoice::Uniform { eta: 0.2 }, AxisChoice::Logarithmic { eta: 0.2, a: 0.1 }];
    let partition = partition(&axes, &[(0.5, 0.1)]);
    let inputs = inputs();
    for system in systems {
        let params = AbstractionParams {
            growth_bound: GrowthBound::Scalar { lipschitz: 0.0 },
            integration_margin: 0.0,
            ..sound_params(0.3, 0.0)
        };
        let over = Overapproximation::new(&partition, system.dynamics(), &inputs, &params).expect("valid");
        let abstraction = Abstraction::build(&over).expect("builds");
        let report = check(&over, &abstraction, &check_params(1)).expect("checks");
        assert!(report.violations > 0, "{system:?}: {} pairs checked", report.pairs_checked);
        let sound = sound_params(0.3, 0.0);
        let over = Overapproximation::new(&partition, system.dynamics(), &inputs, &sound).expect("valid");
        let abstraction = Abstraction::build(&over).expect("builds");
        let report = check(&over, &abstraction, &check_params(1)).expect("checks");
        assert_eq!(report.violations, 0, "{system:?}");
        assert!(report.pairs_checked > 0);
    }
}
