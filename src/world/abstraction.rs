//! `[abstraction]` and `[check]`: the parameters of the symbolic model (sampling period, nominal
//! integration, growth bound, overflow, disturbance, integration margin) and of the checker that
//! samples it, with the bounds a world may ask for.

use super::context::Ctx;
use super::schema::{
    RawAbstraction, RawCheck, RawDelayModel, RawGrowthBound, RawIntegration, RawNominalStart, RawOverflow,
};
use super::sets::Sets;
use crate::abstraction::{AbstractionParams, GrowthBound, Integration, NominalStart, Overflow};
use crate::check::CheckParams;
use crate::error::Result;
use crate::model::Dynamics;
use crate::space::grid::Partition;
use crate::space::quantize::Quantizer;

/// The longest sampling period a world may ask for, s.
const MAX_TAU_SECS: f64 = 1e4;
/// The most RK4 substeps per sampling period a world may ask for.
const MAX_SUBSTEPS: usize = 1_000_000;

/// Validates `[abstraction]` against the state set and its quantizers.
pub(super) fn abstraction(
    ctx: &Ctx<'_>,
    a: &RawAbstraction,
    sets: &Sets,
    dynamics: &dyn Dynamics,
    delay_model: RawDelayModel,
) -> Result<AbstractionParams> {
    let tau_secs = ctx.positive("abstraction.tau_secs", a.tau_secs)?;
    if tau_secs > MAX_TAU_SECS {
        return Err(
            ctx.err("abstraction.tau_secs", format!("must be at most {MAX_TAU_SECS} s, got {tau_secs:e}"))
        );
    }
    if a.nominal_substeps == 0 || a.nominal_substeps > MAX_SUBSTEPS {
        return Err(ctx.err(
            "abstraction.nominal_substeps",
            format!("must lie in 1..={MAX_SUBSTEPS}, got {}", a.nominal_substeps),
        ));
    }
    let growth_bound = growth_bound(ctx, a, &sets.state_quantizers, &sets.partition)?;
    let nominal_start = match a.nominal_start {
        RawNominalStart::Q => NominalStart::Q,
        RawNominalStart::Centre => NominalStart::Centre,
    };
    if matches!(growth_bound, GrowthBound::PaperLiteral { .. }) && nominal_start != NominalStart::Q {
        return Err(ctx.err(
            "abstraction.nominal_start",
            "eq. (10) starts at q: set nominal_start = \"q\" with growth_bound = \"paper\"",
        ));
    }
    let disturbance = disturbance(ctx, a, sets.state_set.dim())?;
    let invariant_coordinates = invariant_coordinates(ctx, a, sets, dynamics, &growth_bound)?;
    let integration = integration(ctx, a, dynamics, &growth_bound, delay_model)?;
    // With validated integration the margin is extra (the error is proven); with RK4 it is the
    // estimate of RK4's error.
    let integration_margin = a.integration_margin.unwrap_or(match integration {
        Integration::Validated => 0.0,
        Integration::Rk4 => super::DEFAULT_INTEGRATION_MARGIN,
    });
    ctx.non_negative("abstraction.integration_margin", integration_margin)?;
    Ok(AbstractionParams {
        tau_secs,
        nominal_substeps: a.nominal_substeps,
        nominal_start,
        growth_bound,
        overflow: match a.overflow {
            RawOverflow::Inadmissible => Overflow::Inadmissible,
            RawOverflow::Clip => Overflow::Clip,
        },
        disturbance,
        integration_margin,
        integration,
        invariant_coordinates,
        skip_avoided_cells: a.skip_avoided_cells,
    })
}

/// `abstraction.integration`: `"validated"` (RK4 with a proven error bound, [`crate::model::validated`])
/// needs the Metzler growth bound, the sound time-delay model if any, and a system with the
/// Taylor and rounding arithmetic of its vector field. A world that does not say gets
/// `"validated"` wherever those hold, and `"rk4"` with the paper's growth bounds and its
/// time-delay rule (the paper's variants, which carry no proof anyway).
fn integration(
    ctx: &Ctx<'_>,
    a: &RawAbstraction,
    dynamics: &dyn Dynamics,
    growth_bound: &GrowthBound,
    delay_model: RawDelayModel,
) -> Result<Integration> {
    const KEY: &str = "abstraction.integration";
    let provable = matches!(growth_bound, GrowthBound::Metzler) && delay_model != RawDelayModel::Paper;
    match a.integration {
        Some(RawIntegration::Rk4) => return Ok(Integration::Rk4),
        None if !provable => return Ok(Integration::Rk4),
        _ => {}
    }
    if !matches!(growth_bound, GrowthBound::Metzler) {
        return Err(ctx.err(
            KEY,
            "\"validated\" needs growth_bound = \"metzler\"; allowed with this growth bound: \"rk4\"",
        ));
    }
    if delay_model == RawDelayModel::Paper {
        return Err(ctx.err(
            KEY,
            "\"validated\" needs the sound time-delay model (the paper's rule of eq. (17) has no proof to give); allowed with delay_model = \"paper\": \"rk4\"",
        ));
    }
    let n = dynamics.state_dim();
    let probe =
        vec![crate::model::validated::Series::constant(crate::math::interval::Interval::point(0.0)); n];
    let mut out = probe.clone();
    let u = vec![0.0; dynamics.input_dim()];
    if !dynamics.field_series(&probe, &u, &mut out) {
        return Err(ctx.err(
            KEY,
            format!(
                "the {} system gives no Taylor and rounding arithmetic of its vector field; allowed: \"rk4\"",
                dynamics.name()
            ),
        ));
    }
    Ok(Integration::Validated)
}

/// `abstraction.invariant_coordinates`: state indices, each one that the system declares its
/// vector field independent of, on a partition without zoom refinement, with a growth bound that
/// does not depend on the cell.
fn invariant_coordinates(
    ctx: &Ctx<'_>,
    a: &RawAbstraction,
    sets: &Sets,
    dynamics: &dyn Dynamics,
    growth_bound: &GrowthBound,
) -> Result<Vec<usize>> {
    const KEY: &str = "abstraction.invariant_coordinates";
    let allowed = dynamics.invariant_coordinates();
    let mut coords = a.invariant_coordinates.clone();
    coords.sort_unstable();
    coords.dedup();
    if let Some(c) = coords.iter().find(|c| !allowed.contains(c)) {
        return Err(ctx.err(
            KEY,
            format!(
                "the {} system's vector field depends on state coordinate {c}; allowed: {allowed:?} (0-based state indices)",
                dynamics.name()
            ),
        ));
    }
    if !coords.is_empty() && !sets.partition.refined().is_empty() {
        return Err(ctx.err(KEY, "needs a partition without [[state.refine]] (zoom cells break the classes)"));
    }
    if !coords.is_empty() && matches!(growth_bound, GrowthBound::PaperLiteral { .. }) {
        return Err(
            ctx.err(KEY, "growth_bound = \"paper\" depends on each cell's q; use \"metzler\" or \"scalar\"")
        );
    }
    Ok(coords)
}

fn growth_bound(
    ctx: &Ctx<'_>,
    a: &RawAbstraction,
    state_quantizers: &[Quantizer],
    partition: &Partition,
) -> Result<GrowthBound> {
    let lipschitz = |purpose: &str| -> Result<f64> {
        let l = a.lipschitz.ok_or_else(|| {
            ctx.err("abstraction.lipschitz", format!("required for growth_bound = \"{purpose}\" (an infinity-norm Lipschitz constant of f in x, 1/s)"))
        })?;
        ctx.non_negative("abstraction.lipschitz", l)
    };
    match a.growth_bound {
        RawGrowthBound::Metzler => Ok(GrowthBound::Metzler),
        RawGrowthBound::Scalar => Ok(GrowthBound::Scalar { lipschitz: lipschitz("scalar")? }),
        RawGrowthBound::Paper if !partition.refined().is_empty() => Err(ctx.err(
            "abstraction.growth_bound",
            "\"paper\" (eq. (10)) has no rule for zoom sub-cells (the paper gives none for its refined model, THEORY.md 10.11); use \"metzler\" or \"scalar\", or remove [[state.refine]]",
        )),
        RawGrowthBound::Paper => {
            let theta1 = state_quantizers
                .iter()
                .map(|q| match q {
                    Quantizer::Logarithmic(log) => Ok(log.theta1()),
                    _ => Err(ctx.err(
                        "abstraction.growth_bound",
                        "\"paper\" (eq. (10)) needs a logarithmic quantizer on every state axis",
                    )),
                })
                .collect::<Result<Vec<_>>>()?;
            Ok(GrowthBound::PaperLiteral { lipschitz: lipschitz("paper")?, theta1 })
        }
    }
}

/// The disturbance bound of each state, none by default.
fn disturbance(ctx: &Ctx<'_>, a: &RawAbstraction, n: usize) -> Result<Vec<f64>> {
    let disturbance = a.disturbance.clone().unwrap_or_else(|| vec![0.0; n]);
    if disturbance.len() != n {
        return Err(ctx.err(
            "abstraction.disturbance",
            format!("needs {n} components (one per state), got {}", disturbance.len()),
        ));
    }
    if let Some(w) = disturbance.iter().find(|w| !(w.is_finite() && **w >= 0.0)) {
        return Err(ctx
            .err("abstraction.disturbance", format!("components must be non-negative and finite, got {w}")));
    }
    Ok(disturbance)
}

/// Validates `[check]`; its default substeps follow the abstraction's, so that the checker always
/// integrates more finely than the model it checks.
pub(super) fn check(ctx: &Ctx<'_>, c: &RawCheck, nominal_substeps: usize) -> Result<CheckParams> {
    let defaults = CheckParams::default();
    let grid_per_axis = c.grid_per_axis.unwrap_or(defaults.grid_per_axis);
    if !(2..=64).contains(&grid_per_axis) {
        return Err(ctx.err(
            "check.grid_per_axis",
            format!("must lie in 2..=64 (at least 2, so that corners are sampled), got {grid_per_axis}"),
        ));
    }
    if c.samples.is_some_and(|n| n > 1_000_000) {
        return Err(ctx.err("check.samples", "must be at most 1000000 random points per cell"));
    }
    let substeps = c.substeps.unwrap_or((10 * nominal_substeps).max(defaults.substeps));
    if substeps > 10 * MAX_SUBSTEPS {
        return Err(
            ctx.err("check.substeps", format!("must be at most {}, got {substeps}", 10 * MAX_SUBSTEPS))
        );
    }
    if substeps <= nominal_substeps {
        return Err(ctx.err(
            "check.substeps",
            format!("must exceed abstraction.nominal_substeps = {nominal_substeps} (the checker integrates more finely), got {substeps}"),
        ));
    }
    Ok(CheckParams {
        grid_per_axis,
        random_per_cell: c.samples.unwrap_or(defaults.random_per_cell),
        seed: c.seed.unwrap_or(defaults.seed),
        substeps,
        max_counterexamples: defaults.max_counterexamples,
    })
}
