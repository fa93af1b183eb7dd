use nalgebra::DMatrix;

use super::*;
use crate::math::interval::Interval;
use crate::math::{BoxN, Rk4, SplitMix64};
use crate::model::expression::{ExpressionSystem, Names};
use crate::model::{Arm, DcDc, Dynamics, Vehicle};

fn point(v: f64) -> Interval {
    Interval::point(v)
}

/// The series of `g(t)` at `t = 0` holds the textbook coefficients.
fn assert_series(g: impl Fn(Series) -> Series, expected: [f64; ORDER + 1], name: &str) {
    let s = g(Series::variable(point(0.0)));
    assert!(s.defined, "{name}");
    for (k, e) in expected.iter().enumerate() {
        let c = s.c[k];
        assert!(c.lo <= *e + 1e-15 && *e - 1e-15 <= c.hi, "{name}: c{k} = {c:?}, expected {e}");
        assert!(c.hi - c.lo < 1e-13, "{name}: c{k} = {c:?} is wide");
    }
}

#[test]
fn taylor_series_of_the_functions_by_hand() {
    let one = || Series::num(1.0);
    assert_series(|t| t.exp(), [1.0, 1.0, 0.5, 1.0 / 6.0, 1.0 / 24.0, 1.0 / 120.0], "exp");
    assert_series(|t| t.sin(), [0.0, 1.0, 0.0, -1.0 / 6.0, 0.0, 1.0 / 120.0], "sin");
    assert_series(|t| t.cos(), [1.0, 0.0, -0.5, 0.0, 1.0 / 24.0, 0.0], "cos");
    assert_series(|t| t.tan(), [0.0, 1.0, 0.0, 1.0 / 3.0, 0.0, 2.0 / 15.0], "tan");
    assert_series(|t| t.tanh(), [0.0, 1.0, 0.0, -1.0 / 3.0, 0.0, 2.0 / 15.0], "tanh");
    assert_series(|t| t.atan(), [0.0, 1.0, 0.0, -1.0 / 3.0, 0.0, 0.2], "atan");
    assert_series(|t| (one() + t).ln(), [0.0, 1.0, -0.5, 1.0 / 3.0, -0.25, 0.2], "ln(1 + t)");
    let sqrt = [1.0, 0.5, -1.0 / 8.0, 1.0 / 16.0, -5.0 / 128.0, 7.0 / 256.0];
    assert_series(|t| (one() + t).sqrt(), sqrt, "sqrt(1 + t)");
    assert_series(|t| one() / (one() - t), [1.0; 6], "1/(1 - t)");
    assert_series(|t| (one() + t).powi(3), [1.0, 3.0, 3.0, 1.0, 0.0, 0.0], "(1 + t)^3");
    assert_series(|t| (one() + t).powi(-1), [1.0, -1.0, 1.0, -1.0, 1.0, -1.0], "(1 + t)^-1");
    // Over a box: `(1 + x²)` keeps its constant term above 0, so that sqrt and atan stay defined.
    let x = Series::constant(Interval::new(-1.0, 1.0));
    assert!((one() + x.powi(2)).sqrt().defined && x.atan().defined && x.tan().defined);
    assert_series(|t| (t - Series::num(2.0)).abs(), [2.0, -1.0, 0.0, 0.0, 0.0, 0.0], "|t - 2|");
}

#[test]
fn functions_off_their_smooth_domain_are_undefined() {
    let t = Series::variable(point(0.0));
    assert!(!t.abs().defined, "abs at its kink");
    assert!(!t.sqrt().defined, "sqrt at 0");
    assert!(!t.ln().defined, "log at 0");
    assert!(!(Series::num(1.0) / t).defined, "division by 0");
    assert!(!t.min(Series::num(0.0)).defined, "min at its kink");
    assert!(!(t.sqrt() + Series::num(1.0)).sin().defined, "undefined stays undefined");
    assert!(Series::variable(point(1.0)).min(Series::num(0.0)).defined, "min away from its kink");
}

/// The error bound of a running analysis holds the distance of the `f64` result from the real
/// value (enclosed by intervals of the same expression at the point), on random expressions.
#[test]
fn rounding_bounds_hold_the_f64_results_error() {
    let f = [
        "sin(x) * exp(y) - x / (1.5 + y^2)",
        "sqrt(2 + cos(3 * x)) * tanh(y) + atan(x * y) - log(3 + x)",
        "x^3 - 3 * x * y^2 + 0.1 * tan(0.4 * y) - 1 / 3",
    ];
    let names =
        Names { states: vec!["x".into(), "y".into(), "z".into()], inputs: vec![], parameters: vec![] };
    let system = ExpressionSystem::new(names, &f.map(String::from)).expect("valid");
    let mut rng = SplitMix64::new(11);
    for _ in 0..2000 {
        let x = [rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0), 0.0];
        let mut computed = [0.0; 3];
        system.rhs(&x, &[], &mut computed);
        let exact = system.program().enclose(&x.map(point), &[]).expect("defined");
        let mut rounded = [Rounded::num(0.0); 3];
        let at = x.map(|v| Rounded::exact(point(v)));
        assert!(system.field_rounded(&at, &[], &mut rounded));
        for i in 0..3 {
            let gap = (computed[i] - exact[i].lo).abs().max((computed[i] - exact[i].hi).abs());
            let exact_width = exact[i].hi - exact[i].lo;
            assert!(
                rounded[i].defined && rounded[i].range.contains(exact[i])
                    || rounded[i].range.holds(exact[i].mid())
            );
            // The real value lies in `exact`; the f64 result is within `err` of it.
            assert!(gap - exact_width <= rounded[i].err, "{}: {gap} > {:e}", f[i], rounded[i].err);
            assert!(rounded[i].err < 1e-13, "{}: {:e}", f[i], rounded[i].err);
        }
    }
}

/// A fine solution: RK4 with many steps (truncation near 1e-20 over these periods).
fn fine(dynamics: &dyn Dynamics, x0: &[f64], u: &[f64], tau: f64) -> Vec<f64> {
    let mut x = x0.to_vec();
    Rk4::new(x.len()).integrate(|x, dx| dynamics.rhs(x, u, dx), &mut x, tau, 4000);
    x
}

/// The largest error of the build's RK4 against a fine solution from random starts of the box,
/// and the validated bound, per component.
fn observed_and_bound(
    dynamics: &dyn Dynamics,
    u: &[f64],
    region: &BoxN,
    tau: f64,
    substeps: usize,
    perturbation: f64,
) -> (Vec<f64>, Vec<f64>, bool) {
    let field = Field { dynamics, u, extra: None };
    let bound = rk4_error_bound(&field, &dynamics.growth_matrix(u), &region.intervals(), tau, substeps)
        .unwrap_or_else(|f| panic!("{}: {f:?}", dynamics.name()));
    let n = dynamics.state_dim();
    let mut rng = SplitMix64::new(5);
    let (mut worst, mut contained) = (vec![0.0f64; n], true);
    for _ in 0..300 {
        let s: Vec<f64> = (0..n).map(|i| rng.uniform(region.lo[i], region.hi[i])).collect();
        let mut x = s.clone();
        dynamics.flow(&mut x, u, tau, substeps, &mut Rk4::new(n));
        x[0] += perturbation;
        let exact = fine(dynamics, &s, u, tau);
        for i in 0..n {
            let gap = (x[i] - exact[i]).abs();
            worst[i] = worst[i].max(gap);
            // The fine solution's own rounding, some 4000 steps of a few ulps each.
            contained &= gap <= bound.end[i] + 1e-12 * (1.0 + exact[i].abs());
        }
    }
    (worst, bound.end, contained)
}

fn system(states: &[&str], inputs: &[&str], f: &[&str]) -> ExpressionSystem {
    let names = Names {
        states: states.iter().map(|s| s.to_string()).collect(),
        inputs: inputs.iter().map(|s| s.to_string()).collect(),
        parameters: vec![],
    };
    let mut system =
        ExpressionSystem::new(names, &f.iter().map(|s| s.to_string()).collect::<Vec<_>>()).expect("valid");
    let _ = &mut system;
    system
}

/// The property the validated mode rests on: on the built-in systems and on expression systems
/// with stiff, oscillating and saturating terms, every computed RK4 solution from the region
/// lies within the bound of the fine solution; the bound is not vacuous (within a factor of
/// the worst error seen, where RK4's error is well above rounding).
#[test]
fn validated_bounds_hold_the_rk4_error_on_random_systems() {
    let arm =
        (Box::new(Arm::PAPER) as Box<dyn Dynamics>, vec![1.2], BoxN::new(vec![-1.0, -1.0], vec![1.0, 1.0]));
    let vehicle = (
        Box::new(Vehicle) as Box<dyn Dynamics>,
        vec![0.9, -0.6],
        BoxN::new(vec![0.0, 0.0, -3.4], vec![10.0, 10.0, 3.4]),
    );
    let dcdc = (
        Box::new(DcDc::BENCHMARK) as Box<dyn Dynamics>,
        vec![2.0],
        BoxN::new(vec![1.15, 5.45], vec![1.55, 5.85]),
    );
    let mut cases = vec![arm, vehicle, dcdc];
    type Case<'a> = (&'a [&'a str], &'a [&'a str], BoxN, Vec<f64>);
    let expression_cases: [Case<'_>; 3] = [
        (
            &["-8 * x + y^2", "-0.5 * y + sin(3 * x) + u"],
            &["x", "y"],
            BoxN::new(vec![-1.0, -1.0], vec![1.0, 1.0]),
            vec![0.7],
        ),
        (
            &["y", "-25 * sin(x) - 0.1 * y + u"],
            &["x", "y"],
            BoxN::new(vec![-0.5, -1.0], vec![0.5, 1.0]),
            vec![-1.0],
        ),
        (
            &["tanh(2 * y) - 0.3 * x * sqrt(1 + x^2)", "exp(-x) * u - y / (2 + cos(x))", "atan(x) - z"],
            &["x", "y", "z"],
            BoxN::new(vec![-1.0, -1.0, -1.0], vec![1.0, 1.0, 1.0]),
            vec![0.5],
        ),
    ];
    for (f, states, region, u) in expression_cases {
        let mut s = system(states, &["u"], f);
        s.prepare(&region, std::iter::once(u.as_slice()), 0.3).expect("growth bound");
        cases.push((Box::new(s) as Box<dyn Dynamics>, u, region));
    }
    for (dynamics, u, region) in &cases {
        for substeps in [10, 20] {
            let (worst, bound, contained) =
                observed_and_bound(dynamics.as_ref(), u, region, 0.3, substeps, 0.0);
            assert!(
                contained,
                "{} ({substeps} substeps): worst {worst:?} beyond the bound {bound:?}",
                dynamics.name()
            );
            if substeps == 10 {
                let (w, b) =
                    (worst.iter().copied().fold(0.0, f64::max), bound.iter().copied().fold(0.0, f64::max));
                assert!(
                    b <= 1e4 * w.max(1e-14),
                    "{}: bound {b:e} against a worst error of {w:e}",
                    dynamics.name()
                );
            }
        }
    }
}

/// A nominal moved by three times the bound is caught: the fine solution leaves the box.
#[test]
fn a_perturbed_nominal_leaves_the_validated_box() {
    let region = BoxN::new(vec![-1.0, -1.0], vec![1.0, 1.0]);
    let field = Field { dynamics: &Arm::PAPER, u: &[0.5], extra: None };
    let bound = rk4_error_bound(&field, &Arm::PAPER.growth_matrix(&[0.5]), &region.intervals(), 0.2, 20)
        .expect("bound");
    let (_, _, unperturbed) = observed_and_bound(&Arm::PAPER, &[0.5], &region, 0.2, 20, 0.0);
    assert!(unperturbed);
    let (_, _, perturbed) = observed_and_bound(&Arm::PAPER, &[0.5], &region, 0.2, 20, 3.0 * bound.end[0]);
    assert!(!perturbed, "a nominal off by 3 E must leave the box");
}

/// Without the growth matrix's validity (a matrix below the Jacobian on the reached box) or
/// with an f that is not smooth there, the bound refuses rather than guess.
#[test]
fn the_bound_refuses_what_it_cannot_prove() {
    let start = [Interval::new(-1.0, 1.0)];
    let mut kink = system(&["x"], &[], &["-abs(x)"]);
    kink.prepare(&BoxN::new(vec![-1.0], vec![1.0]), std::iter::once(&[][..]), 0.2).expect("growth");
    let field = Field { dynamics: &kink, u: &[], extra: None };
    let growth = kink.growth_matrix(&[]);
    assert_eq!(rk4_error_bound(&field, &growth, &start, 0.2, 10), Err(BoundFailure::Undefined(0.0)));
    let mut linear = system(&["x"], &[], &["-x"]);
    linear.prepare(&BoxN::new(vec![-1.0], vec![1.0]), std::iter::once(&[][..]), 0.2).expect("growth");
    let wrong = DMatrix::from_element(1, 1, -2.0);
    let field = Field { dynamics: &linear, u: &[], extra: None };
    assert!(rk4_error_bound(&field, &wrong, &start, 0.2, 10).is_ok(), "the matrix passed is only the carry");
    // A start region outside the one the system's L was derived on.
    let far = [Interval::new(-50.0, 50.0)];
    let mut cubic = system(&["x"], &[], &["-x^3"]);
    cubic.prepare(&BoxN::new(vec![-1.0], vec![1.0]), std::iter::once(&[][..]), 0.05).expect("growth");
    let field = Field { dynamics: &cubic, u: &[], extra: None };
    let growth = cubic.growth_matrix(&[]);
    assert!(rk4_error_bound(&field, &growth, &far, 0.001, 1).is_err());
}

/// A constant added to one component (the time-delay model's nominal delayed term) counts.
#[test]
fn an_added_constant_is_part_of_the_field() {
    let region = BoxN::new(vec![-1.0, -1.0], vec![1.0, 1.0]);
    let plain = Field { dynamics: &Arm::PAPER, u: &[0.0], extra: None };
    let shifted = Field { dynamics: &Arm::PAPER, u: &[0.0], extra: Some((1, Interval::new(-0.3, 0.3))) };
    let growth = Arm::PAPER.growth_matrix(&[0.0]);
    let a = rk4_error_bound(&plain, &growth, &region.intervals(), 0.2, 20).expect("bound");
    let b = rk4_error_bound(&shifted, &growth, &region.intervals(), 0.2, 20).expect("bound");
    assert!(b.end[1] >= a.end[1], "{a:?} {b:?}");
    for i in 0..2 {
        assert!(b.reach[i].contains(a.reach[i]), "{a:?} {b:?}");
    }
}
