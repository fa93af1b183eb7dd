//! `[system]`: which dynamics a world controls, with its parameters. The arm's `m` and `l` must be
//! given; the DC-DC converter's default to the SCOTS benchmark ([`DcDc::BENCHMARK`]); the vehicle
//! has none; an expression system (`kind = "expression"`) names its `states`, `inputs` and
//! `parameters` and writes `f`, one expression per state ([`ExpressionSystem`]), whose growth
//! bound [`prepare_growth`] derives once the domain, the inputs and tau are known.

use super::System;
use super::context::Ctx;
use super::schema::{RawSystem, SystemKind};
use crate::error::Result;
use crate::math::BoxN;
use crate::model::expression::{ExpressionError, ExpressionSystem, Names};
use crate::model::{Arm, DcDc, Vehicle};

/// Validates `[system]`; a parameter of another kind is an error, not silently ignored.
pub(super) fn system(ctx: &Ctx<'_>, raw: &RawSystem) -> Result<System> {
    let arm_keys = [("m", raw.m.is_some()), ("l", raw.l.is_some())];
    let dcdc_keys = [
        ("xc", raw.xc.is_some()),
        ("xl", raw.xl.is_some()),
        ("rc", raw.rc.is_some()),
        ("rl", raw.rl.is_some()),
        ("ro", raw.ro.is_some()),
        ("vs", raw.vs.is_some()),
    ];
    let expression_keys = [
        ("states", raw.states.is_some()),
        ("inputs", raw.inputs.is_some()),
        ("parameters", raw.parameters.is_some()),
        ("f", raw.f.is_some()),
    ];
    if !matches!(raw.kind, SystemKind::Expression) {
        let kind = match raw.kind {
            SystemKind::Arm => "arm",
            SystemKind::Vehicle => "vehicle",
            _ => "dcdc",
        };
        ctx.only_of_kind("system", kind, &expression_keys)?;
    }
    match raw.kind {
        SystemKind::Expression => {
            ctx.only_of_kind("system", "expression", &arm_keys)?;
            ctx.only_of_kind("system", "expression", &dcdc_keys)?;
            expression(ctx, raw).map(|e| System::Expression(Box::new(e)))
        }
        SystemKind::Vehicle => {
            ctx.only_of_kind("system", "vehicle", &arm_keys)?;
            ctx.only_of_kind("system", "vehicle", &dcdc_keys)?;
            Ok(System::Vehicle(Vehicle))
        }
        SystemKind::Dcdc => {
            ctx.only_of_kind("system", "dcdc", &arm_keys)?;
            dcdc(ctx, raw).map(System::DcDc)
        }
        SystemKind::Arm => {
            ctx.only_of_kind("system", "arm", &dcdc_keys)?;
            arm(ctx, raw).map(System::Arm)
        }
    }
}

fn arm(ctx: &Ctx<'_>, raw: &RawSystem) -> Result<Arm> {
    let m = raw
        .m
        .ok_or_else(|| ctx.err("system.m", "required for kind = \"arm\" (gravity coefficient, 1/s^2)"))?;
    let l =
        raw.l.ok_or_else(|| ctx.err("system.l", "required for kind = \"arm\" (damping coefficient, 1/s)"))?;
    // Presence of both before the range of either: the order in which errors are reported. Either
    // sign: m < 0 is the inverted arm (x1 from the upright), l < 0 negative damping.
    let m = ctx.finite("system.m", m)?;
    let l = ctx.finite("system.l", l)?;
    Ok(Arm { m, l })
}

fn dcdc(ctx: &Ctx<'_>, raw: &RawSystem) -> Result<DcDc> {
    let d = DcDc::BENCHMARK;
    let positive = |key: &str, value: Option<f64>, default: f64| {
        ctx.positive(&format!("system.{key}"), value.unwrap_or(default))
    };
    Ok(DcDc {
        xc: positive("xc", raw.xc, d.xc)?,
        xl: positive("xl", raw.xl, d.xl)?,
        rc: positive("rc", raw.rc, d.rc)?,
        rl: positive("rl", raw.rl, d.rl)?,
        ro: positive("ro", raw.ro, d.ro)?,
        vs: positive("vs", raw.vs, d.vs)?,
    })
}

/// `kind = "expression"`: the names, then f compiled against them. Errors name the key: the
/// list whose name is bad, or `system.f[i]` with the expression and the column.
fn expression(ctx: &Ctx<'_>, raw: &RawSystem) -> Result<ExpressionSystem> {
    let required = |key: &str, what: &str| {
        ctx.err(&format!("system.{key}"), format!("required for kind = \"expression\" ({what})"))
    };
    let states = raw
        .states
        .clone()
        .ok_or_else(|| required("states", "the state components' names, e.g. [\"x1\", \"x2\"]"))?;
    let f = raw
        .f
        .clone()
        .ok_or_else(|| required("f", "one expression per state, e.g. [\"x2\", \"-sin(x1) + u\"]"))?;
    let inputs = raw.inputs.clone().unwrap_or_default();
    let parameters: Vec<(String, f64)> = raw.parameters.clone().unwrap_or_default().into_iter().collect();
    // The lists one by one, so that the error names the list that holds the bad name.
    let lists = [
        ("system.states", Names { states: states.clone(), ..Names::default() }),
        ("system.inputs", Names { states: states.clone(), inputs: inputs.clone(), ..Names::default() }),
        (
            "system.parameters",
            Names { states: states.clone(), inputs: inputs.clone(), parameters: parameters.clone() },
        ),
    ];
    for (key, names) in &lists {
        names.validate().map_err(|e| ctx.err(key, e.message))?;
    }
    let names = Names { states, inputs, parameters };
    ExpressionSystem::new(names, &f).map_err(|e| expression_error(ctx, &f, &e))
}

/// An [`ExpressionError`] under its key: `system.f[i]` with the expression and the column, or
/// `system.f` for the shape of the list.
fn expression_error(ctx: &Ctx<'_>, f: &[String], e: &ExpressionError) -> crate::error::Error {
    match (e.component, e.column) {
        (Some(i), Some(column)) => {
            let text = f.get(i).map_or("", String::as_str);
            ctx.err(&format!("system.f[{i}]"), format!("\"{text}\", column {column}: {}", e.message))
        }
        (Some(i), None) => ctx.err(&format!("system.f[{i}]"), e.message.clone()),
        _ => ctx.err("system.f", e.message.clone()),
    }
}

/// Derives an expression system's growth bound over `domain` for every input (no-op for the
/// other systems); an error names `system.f[i]`, the expression, the input and the region where
/// f or its Jacobian is undefined, or says that one period's solutions could not be enclosed.
pub(super) fn prepare_growth<'a>(
    ctx: &Ctx<'_>,
    system: &mut System,
    domain: &BoxN,
    inputs: impl Iterator<Item = &'a [f64]>,
    tau_secs: f64,
) -> Result<()> {
    let System::Expression(e) = system else { return Ok(()) };
    let f = e.sources().to_vec();
    e.prepare(domain, inputs, tau_secs).map_err(|failure| {
        let mut error = failure.error.clone();
        error.message = format!(
            "{} on {}, lo {:?}, hi {:?} (deriving the growth bound for u = {:?})",
            error.message, failure.region_is, failure.region.lo, failure.region.hi, failure.input
        );
        expression_error(ctx, &f, &error)
    })
}
