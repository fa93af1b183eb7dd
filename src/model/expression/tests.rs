use super::*;
use crate::math::SplitMix64;
use crate::math::interval::Interval;
use crate::model::expression::ExpressionSystem;
use crate::model::{Arm, Dynamics};

fn names(states: &[&str], inputs: &[&str], parameters: &[(&str, f64)]) -> Names {
    Names {
        states: states.iter().map(|s| s.to_string()).collect(),
        inputs: inputs.iter().map(|s| s.to_string()).collect(),
        parameters: parameters.iter().map(|(n, v)| (n.to_string(), *v)).collect(),
    }
}

fn program(f: &[&str], n: &Names) -> Program {
    compile(&f.iter().map(|s| s.to_string()).collect::<Vec<_>>(), n).unwrap_or_else(|e| panic!("{f:?}: {e}"))
}

fn eval(p: &Program, x: &[f64], u: &[f64]) -> Vec<f64> {
    let mut dx = vec![0.0; p.components()];
    let mut registers = vec![0.0; p.len()];
    p.eval(x, u, &mut dx, &mut registers);
    dx
}

#[test]
fn the_arm_written_as_expressions_is_the_arm() {
    let arm = Arm { m: 1.96, l: 1.5 };
    let n = names(&["x1", "x2"], &["u"], &[("m", arm.m), ("l", arm.l)]);
    let p = program(&["x2", "-m * sin(x1) - l * x2 + u"], &n);
    let mut rng = SplitMix64::new(3);
    for _ in 0..1000 {
        let (x, u) = ([rng.uniform(-1.0, 1.0), rng.uniform(-2.0, 2.0)], [rng.uniform(-1.0, 1.0)]);
        let mut expected = [0.0; 2];
        arm.rhs(&x, &u, &mut expected);
        let got = eval(&p, &x, &u);
        for (g, e) in got.iter().zip(expected) {
            assert!((g - e).abs() <= 1e-15 * (1.0 + e.abs()), "{x:?} {u:?}: {got:?} against {expected:?}");
        }
    }
}

#[test]
fn constants_fold_and_common_subexpressions_are_shared() {
    let n = names(&["x"], &[], &[("a", 2.0)]);
    // 2 * 3 + a folds to 8: the program is the constant, x, and the sum.
    assert_eq!(program(&["2 * 3 + a + x"], &n).len(), 3);
    // sin(x) computed once for both uses.
    let p = program(&["sin(x) * sin(x) + sin(x)"], &n);
    assert_eq!(p.len(), 4, "x, sin, product, sum");
    assert_eq!(eval(&p, &[0.5], &[]), [0.5f64.sin() * 0.5f64.sin() + 0.5f64.sin()]);
    // pi is enclosed, not rounded: its interval holds the real number.
    let pi = program(&["pi + 0 * x"], &n).enclose(&[Interval::point(1.0)], &[]).expect("defined");
    assert!(pi[0].lo <= std::f64::consts::PI && pi[0].hi > std::f64::consts::PI);
}

#[test]
fn bad_names_and_shapes_are_refused_with_their_place() {
    let n = names(&["x1", "x2"], &["u"], &[("m", 1.0)]);
    let refused = |f: &[&str], names: &Names, component: Option<usize>, column: Option<usize>, says: &str| {
        let e = compile(&f.iter().map(|s| s.to_string()).collect::<Vec<_>>(), names).expect_err(says);
        assert_eq!((e.component, e.column), (component, column), "{e}");
        assert!(e.to_string().contains(says), "{says}: {e}");
    };
    refused(
        &["x2", "x1 + y"],
        &n,
        Some(1),
        Some(6),
        "unknown name `y`; the names are x1, x2 (states), u (inputs), m (parameters), pi",
    );
    refused(&["x2", "sin + 1"], &n, Some(1), Some(1), "`sin` is a function");
    refused(&["x2", "max(x1)"], &n, Some(1), Some(1), "max takes 2 arguments, found 1");
    refused(&["x2", "sin(x1, x2)"], &n, Some(1), Some(1), "sin takes 1 argument, found 2");
    refused(&["x2", "sinh(x1)"], &n, Some(1), Some(1), "unknown function `sinh`");
    refused(&["x2", "x1 +"], &n, Some(1), Some(5), "expected a number");
    refused(&["x2"], &n, None, None, "1 expression for 2 states");
    refused(&["x2", "x1"], &names(&["x1", "x2"], &[], &[("x1", 1.0)]), None, None, "`x1` is given twice");
    refused(&["x2", "x1"], &names(&["x1", "x2"], &["exp"], &[]), None, None, "`exp` is a function");
    refused(&["x2", "x1"], &names(&["x1", "x2"], &[], &[("k", f64::NAN)]), None, None, "not a finite number");
}

#[test]
fn undefined_operations_on_a_box_name_the_component_and_column() {
    let n = names(&["x"], &[], &[]);
    let unit = [Interval::new(-1.0, 1.0)];
    let at = |f: &str, x: &[Interval], jacobian: bool| {
        let p = program(&[f], &n);
        if jacobian { p.jacobian(x, &[]).map(|_| ()) } else { p.enclose(x, &[]).map(|_| ()) }
    };
    let e = at("2 + 1 / x", &unit, false).expect_err("holds 0");
    assert_eq!((e.component, e.column), (Some(0), Some(7)), "the column of the division");
    assert!(e.message.contains("division by an interval that holds 0"), "{e}");
    assert!(at("log(x)", &unit, false).expect_err("below 0").message.contains("log"));
    assert!(at("tan(x + 1)", &unit, false).expect_err("a pole").message.contains("pole"));
    assert!(at("x^(-2)", &unit, false).expect_err("holds 0").message.contains("negative power"));
    // sqrt is defined at 0 but its derivative is not bounded there.
    let zero_to_one = [Interval::new(0.0, 1.0)];
    assert!(at("sqrt(x)", &zero_to_one, false).is_ok());
    assert!(at("sqrt(x)", &zero_to_one, true).expect_err("unbounded").message.contains("derivative"));
    assert!(at("sqrt(1 + x^2) + log(2 + x)", &unit, true).is_ok());
}

#[test]
fn the_jacobian_of_a_hand_computed_case() {
    // f = (x2, -m sin(x1) - l x2 + u): J = [[0, 1], [-m cos(x1), -l]], with exact zeros kept.
    let n = names(&["x1", "x2"], &["u"], &[("m", 2.0), ("l", 0.5)]);
    let p = program(&["x2", "-m * sin(x1) - l * x2 + u"], &n);
    let j = p
        .jacobian(&[Interval::new(0.0, 0.5), Interval::new(-1.0, 1.0)], &[Interval::point(0.3)])
        .expect("defined");
    assert_eq!(j.jacobian[0][0], None, "f1 does not read x1");
    assert!(j.jacobian[0][1].expect("reads x2").holds(1.0));
    let d = j.jacobian[1][0].expect("reads x1");
    assert!(d.holds(-2.0) && d.holds(-2.0 * 0.5f64.cos()) && d.hi < -1.7 && d.lo > -2.01, "{d:?}");
    assert!(j.jacobian[1][1].expect("reads x2").holds(-0.5));
    assert_eq!(p.reads(), [vec![false, true], vec![true, true]]);
}

/// A random expression over x1, x2, x3 and u, defined everywhere on [-2, 2]^3 (denominators and
/// the arguments of log and sqrt are kept away from 0).
fn random_expression(rng: &mut SplitMix64, depth: usize) -> String {
    let leaf = |rng: &mut SplitMix64| match (rng.uniform(0.0, 6.0)) as usize {
        0 => "x1".to_string(),
        1 => "x2".to_string(),
        2 => "x3".to_string(),
        3 => "u".to_string(),
        4 => "a".to_string(),
        _ => format!("{:.2}", rng.uniform(-2.0, 2.0)),
    };
    if depth == 0 {
        return leaf(rng);
    }
    let mut sub = || random_expression(rng, depth - 1);
    let (a, b) = (sub(), sub());
    match (rng.uniform(0.0, 15.0)) as usize {
        0 => format!("({a} + {b})"),
        1 => format!("({a} - {b})"),
        2 => format!("({a} * {b})"),
        3 => format!("({a} / (2 + ({b})^2))"),
        4 => format!("sin({a})"),
        5 => format!("cos({a}) * {b}"),
        6 => format!("atan({a})"),
        7 => format!("tanh({a} - {b})"),
        8 => format!("exp(sin({a}))"),
        9 => format!("abs({a})"),
        10 => format!("min({a}, {b})"),
        11 => format!("max({a}, {b})"),
        12 => format!("sqrt(1 + ({a})^2)"),
        13 => format!("log(3 + cos({a}))"),
        _ => format!("-({a})^3"),
    }
}

/// For random systems, random boxes and random points: the enclosure of f holds f at every
/// point, and the Jacobian's enclosure J gives the mean-value inclusion
/// `f(q) - f(p) ∈ Σ_j J_j (q_j - p_j)` that a growth bound rests on (up to the rounding of the
/// two `f64` evaluations).
#[test]
fn enclosures_and_jacobians_hold_on_random_systems() {
    let n = names(&["x1", "x2", "x3"], &["u"], &[("a", 0.7)]);
    let mut rng = SplitMix64::new(2026);
    for _ in 0..300 {
        let f: Vec<String> = (0..3).map(|_| random_expression(&mut rng, 3)).collect();
        let p = compile(&f, &n).unwrap_or_else(|e| panic!("{f:?}: {e}"));
        for _ in 0..5 {
            let x: Vec<Interval> = (0..3)
                .map(|_| {
                    let (c, w) = (rng.uniform(-1.5, 1.5), rng.uniform(0.0, 0.5));
                    Interval::new(c - w, c + w)
                })
                .collect();
            let u = [rng.uniform(-1.0, 1.0)];
            let box_u = [Interval::point(u[0])];
            let enclosure = p.enclose(&x, &box_u).unwrap_or_else(|e| panic!("{f:?} on {x:?}: {e}"));
            let j = p.jacobian(&x, &box_u).unwrap_or_else(|e| panic!("{f:?} on {x:?}: {e}"));
            for _ in 0..20 {
                let point =
                    |rng: &mut SplitMix64| x.iter().map(|i| rng.uniform(i.lo, i.hi)).collect::<Vec<f64>>();
                let (p0, q0) = (point(&mut rng), point(&mut rng));
                let (fp, fq) = (eval(&p, &p0, &u), eval(&p, &q0, &u));
                for i in 0..3 {
                    assert!(enclosure[i].holds(fp[i]), "{}: {:?} at {p0:?}: {}", f[i], enclosure[i], fp[i]);
                    let mut step = Interval::point(0.0);
                    for (k, d) in j.jacobian[i].iter().enumerate() {
                        if let Some(d) = d {
                            step = step + *d * Interval::point(q0[k] - p0[k]);
                        }
                    }
                    let difference = fq[i] - fp[i];
                    let slack = 1e-12 * (1.0 + fp[i].abs() + fq[i].abs());
                    assert!(
                        step.lo - slack <= difference && difference <= step.hi + slack,
                        "{}: f(q) - f(p) = {difference} outside {step:?}",
                        f[i]
                    );
                }
            }
        }
    }
}

/// The flow (state-free operations once per period, libm calls remembered), one state or
/// [`LANES`](crate::model::LANES) at once, gives the same bits as the generic RK4 of `rhs`, on
/// random systems.
#[test]
fn the_specialised_flow_is_the_generic_rk4_bit_for_bit() {
    use crate::math::Rk4;
    use crate::model::LANES;
    let mut rng = SplitMix64::new(77);
    // Three states (lanes on arrays of a fixed size) and five (lanes on slices); the random
    // expressions read x1 to x3.
    for dim in [3, 5] {
        let states = ["x1", "x2", "x3", "x4", "x5"];
        let n = names(&states[..dim], &["u"], &[("a", 0.7)]);
        for _ in 0..100 {
            let f: Vec<String> = (0..dim).map(|_| random_expression(&mut rng, 3)).collect();
            let system = ExpressionSystem::new(n.clone(), &f).unwrap_or_else(|e| panic!("{f:?}: {e}"));
            let x0: Vec<f64> = (0..dim).map(|_| rng.uniform(-1.0, 1.0)).collect();
            let u = [rng.uniform(-1.0, 1.0)];
            let (mut fast, mut generic) = (x0.clone(), x0);
            system.flow(&mut fast, &u, 0.2, 7, &mut Rk4::new(dim));
            Rk4::new(dim).integrate(|x, dx| system.rhs(x, &u, dx), &mut generic, 0.2, 7);
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&fast), bits(&generic), "{f:?}");
            // LANES states at once (two of them equal, so that a lane's remembered libm
            // argument is its own, not a neighbour's): each lane the generic RK4's bits, 1 and
            // 7 substeps.
            let mut lanes: Vec<f64> = (0..dim * LANES).map(|_| rng.uniform(-1.0, 1.0)).collect();
            lanes.copy_within(0..dim, dim);
            for substeps in [1, 7] {
                let mut together = lanes.clone();
                system.flow_lanes(&mut together, &u, 0.2, substeps, &mut Rk4::new(dim));
                let mut one_by_one = lanes.clone();
                for state in one_by_one.chunks_exact_mut(dim) {
                    Rk4::new(dim).integrate(|x, dx| system.rhs(x, &u, dx), state, 0.2, substeps);
                }
                assert_eq!(bits(&together), bits(&one_by_one), "{f:?}, {substeps} substeps");
            }
        }
    }
}

/// A stiff field, x' = -20 x over a period of 0.3 s: one Picard enclosure over the whole period
/// cannot settle (tau |f'| = 6), pieces of the period do, and the derived bound is the exact
/// L = -20 (within rounding).
#[test]
fn a_stiff_field_is_enclosed_over_pieces_of_the_period() {
    use crate::math::BoxN;
    use crate::model::validated::apriori_box;
    let n = names(&["x"], &[], &[]);
    let system = ExpressionSystem::new(n, &["-20 * x".to_string()]).expect("valid");
    let domain = BoxN::new(vec![-1.0], vec![1.0]);
    let whole = apriori_box(&[Interval::new(-1.0, 1.0)], 0.3, |e| system.program().enclose(e, &[]));
    assert_eq!(whole, Ok(None), "one piece does not settle");
    let l = system.derive_growth(&domain, &[], 0.3).expect("pieces settle");
    assert!((l[(0, 0)] + 20.0).abs() < 1e-12, "{l}");
}

/// `kernel.rs` by hand: DC-DC's two modes written `(2 - u) * (...) + (u - 1) * (...)` run one
/// mode's field per input (the other multiplied by 0 is dropped, the factor 1 too), and
/// `cos(x1 + u)` with `sin(x1 + u)` is one `sin_cos`.
#[test]
fn a_kernel_runs_only_what_its_input_leaves() {
    let n = names(&["x1", "x2"], &["u"], &[]);
    let p = program(&["(2 - u) * (-0.5 * x1 + 1) + (u - 1) * (-2 * x1 - 3 * x2 + 1)", "x2"], &n);
    // Reading x1 and x2, then u = 1: -0.5 * x1 + 1 (a product and a sum); u = 2:
    // -2 * x1 - 3 * x2 + 1 (two products, a difference and a sum).
    for (u, operations, x, expected) in [(1.0, 4, [2.0, 4.0], [0.0, 4.0]), (2.0, 6, [2.0, 4.0], [-15.0, 4.0])]
    {
        let kernel = p.kernel(&[u]);
        assert_eq!(kernel.operations(), operations, "u = {u}: {kernel:?}");
        let mut registers = vec![0.0; kernel.len];
        kernel.set_constants(&mut registers);
        let mut dx = [0.0; 2];
        kernel.eval_memo(&x, &[u], &mut dx, &mut registers, &mut vec![None; kernel.len]);
        assert_eq!(dx, expected, "u = {u}");
    }
    let p = program(&["cos(x1 + u) * x2", "sin(x1 + u)"], &names(&["x1", "x2"], &["u"], &[]));
    // Reading x1 and x2, x1 + u, one sin_cos, the product.
    assert_eq!(p.kernel(&[0.3]).operations(), 5);
}

/// On random systems and inputs that switch terms off (0, 1) or not, a kernel's f is the full
/// program's as real numbers (equal with `==`: a zero's sign may differ), one state at a time and
/// on lanes.
#[test]
fn a_kernel_computes_the_full_program() {
    use crate::model::LANES;
    let n = names(&["x1", "x2", "x3"], &["u"], &[("a", 0.7)]);
    let mut rng = SplitMix64::new(99);
    for trial in 0..300 {
        let f: Vec<String> = (0..3).map(|_| random_expression(&mut rng, 3)).collect();
        let p = compile(&f, &n).unwrap_or_else(|e| panic!("{f:?}: {e}"));
        let u = [[0.0, 1.0, -1.0, rng.uniform(-1.0, 1.0)][trial % 4]];
        let kernel = p.kernel(&u);
        let mut registers = vec![0.0; kernel.len];
        kernel.set_constants(&mut registers);
        let mut lanes = vec![[0.0; LANES]; kernel.len];
        kernel.set_constants_lanes(&mut lanes);
        let xs: Vec<[f64; 3]> = (0..LANES).map(|_| [0; 3].map(|_| rng.uniform(-1.0, 1.0))).collect();
        let mut x_lanes = [[0.0; LANES]; 3];
        for (lane, x) in xs.iter().enumerate() {
            for i in 0..3 {
                x_lanes[i][lane] = x[i];
            }
        }
        let mut dx_lanes = [[0.0; LANES]; 3];
        kernel.eval_lanes(&x_lanes, &u, &mut dx_lanes, &mut lanes, &mut vec![[None; LANES]; kernel.len]);
        for (lane, x) in xs.iter().enumerate() {
            let full = eval(&p, x, &u);
            let mut dx = [0.0; 3];
            kernel.eval_memo(x, &u, &mut dx, &mut registers, &mut vec![None; kernel.len]);
            for i in 0..3 {
                let same = |a: f64, b: f64| a == b || (a.is_nan() && b.is_nan());
                assert!(
                    same(dx[i], full[i]) && same(dx_lanes[i][lane], full[i]),
                    "{f:?} at {x:?}, u = {u:?}: {dx:?} lanes {:?} against {full:?}",
                    dx_lanes.map(|d| d[lane])
                );
            }
        }
    }
}
