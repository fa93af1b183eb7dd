//! `abstraction.delay_model` and its keys: whether the abstraction models the delays of
//! `[delays]` (THEORY.md 9), validated against the system, the sets, the growth bound and the
//! initial condition, so that a world that cannot be built says which key to change.

use super::System;
use super::context::Ctx;
use super::schema::{RawAbstraction, RawDelayModel, RawDelaySegments};
use super::sets::Sets;
use crate::abstraction::time_delay::params::{DelayRule, DelaySteps, SegmentRanges, TimeDelayParams};
use crate::abstraction::time_delay::rule::DelayedDynamics;
use crate::abstraction::{AbstractionParams, GrowthBound};
use crate::error::Result;
use crate::plant::Delays;

/// The default `abstraction.delay_level_step`, rad/s for the arm: a tenth of the state set's
/// half-width, so that rounding a tube onto the lattice adds at most 0.1 to its range.
pub const DEFAULT_DELAY_LEVEL_STEP: f64 = 0.1;

/// The time-delay model a world asks for.
#[derive(Debug, Clone, PartialEq)]
pub struct TimeDelayConfig {
    /// The model's parameters.
    pub params: TimeDelayParams,
    /// The instantaneous part of eq. (21) (with Theta = 0, the system with `alpha x_j(t)`).
    pub dynamics: DelayedDynamics<System>,
}

/// Validates the time-delay keys; `None` when the abstraction ignores the delays.
pub(super) fn time_delay(
    ctx: &Ctx<'_>,
    a: &RawAbstraction,
    abstraction: &AbstractionParams,
    system: &System,
    sets: &Sets,
    delays: &Delays,
    initial_state: Option<&[f64]>,
) -> Result<Option<TimeDelayConfig>> {
    if a.delay_model == RawDelayModel::None {
        for (key, given) in [
            ("delay_segments", a.delay_segments.is_some()),
            ("delay_level_step", a.delay_level_step.is_some()),
        ] {
            if given {
                return Err(
                    ctx.err(&format!("abstraction.{key}"), "only with delay_model = \"sound\" or \"paper\"")
                );
            }
        }
        return Ok(None);
    }
    if abstraction.growth_bound != GrowthBound::Metzler {
        return Err(ctx.err(
            "abstraction.growth_bound",
            "the time-delay model grows the newest knot's box with the Metzler growth bound: use \"metzler\"",
        ));
    }
    let dynamics = system.dynamics();
    let steps =
        DelaySteps::new(delays, abstraction.tau_secs, dynamics.state_dim()).map_err(|e| ctx.rekey(e))?;
    let rule = match a.delay_model {
        RawDelayModel::Paper => DelayRule::PaperLiteral {
            lipschitz: ctx.non_negative(
                "abstraction.lipschitz",
                a.lipschitz.ok_or_else(|| {
                    ctx.err(
                        "abstraction.lipschitz",
                        "required for delay_model = \"paper\" (eq. (17)'s L2, 1/s)",
                    )
                })?,
            )?,
        },
        _ => DelayRule::Sound,
    };
    let segments = segments(ctx, a, rule, &steps)?;
    if rule == DelayRule::Sound
        && steps.n_segments > 0
        && dynamics
            .derivative_bound(&sets.partition.domain(), sets.inputs.input(crate::abstraction::InputId(0)))
            .is_none()
    {
        return Err(ctx.err(
            "system.kind",
            format!(
                "\"{}\" gives no derivative bound, which the time-delay model's reach tube needs",
                dynamics.name()
            ),
        ));
    }
    let level_step =
        ctx.positive("abstraction.delay_level_step", a.delay_level_step.unwrap_or(DEFAULT_DELAY_LEVEL_STEP))?;
    initial_input(ctx, sets, delays)?;
    history_in_domain(ctx, sets, delays, steps.n_segments as f64 * abstraction.tau_secs, initial_state)?;
    let params = TimeDelayParams { rule, steps, segments, level_step, max_bytes: crate::budget::bytes() };
    Ok(Some(TimeDelayConfig { params, dynamics: DelayedDynamics::new(system.clone(), &steps) }))
}

fn segments(ctx: &Ctx<'_>, a: &RawAbstraction, rule: DelayRule, steps: &DelaySteps) -> Result<SegmentRanges> {
    let segments = match a.delay_segments {
        None | Some(RawDelaySegments::PerState) => SegmentRanges::PerState,
        Some(RawDelaySegments::PerCell) => SegmentRanges::PerCell,
        Some(RawDelaySegments::Global) => SegmentRanges::Global,
    };
    let key = "abstraction.delay_segments";
    if segments != SegmentRanges::PerState && rule != DelayRule::Sound {
        return Err(ctx.err(key, format!("\"{}\" needs delay_model = \"sound\"", segments.name())));
    }
    if segments != SegmentRanges::PerState && steps.n_segments != 1 {
        return Err(ctx.err(
            key,
            format!(
                "\"{}\" needs one history segment (delays.state_delay_secs = abstraction.tau_secs), got {}; use \"per-state\"",
                segments.name(),
                steps.n_segments
            ),
        ));
    }
    Ok(segments)
}

/// The time-delay model's pending inputs are input symbols, so the initial input must be one.
fn initial_input(ctx: &Ctx<'_>, sets: &Sets, delays: &Delays) -> Result<()> {
    let u = &delays.initial_input;
    let exact = sets
        .inputs
        .nearest(u)
        .is_some_and(|id| sets.inputs.input(id).iter().zip(u).all(|(a, b)| (a - b).abs() <= 1e-9));
    if !exact {
        return Err(ctx.err(
            "delays.initial_input",
            format!("must be one of the input alphabet's values (the model's pending inputs are input symbols), got {u:?}"),
        ));
    }
    Ok(())
}

/// The initial history must lie in the partition's domain: the model's initial state takes the
/// levels of its segments and, for the paper's rule, the cells of its knots.
fn history_in_domain(
    ctx: &Ctx<'_>,
    sets: &Sets,
    delays: &Delays,
    theta_secs: f64,
    initial_state: Option<&[f64]>,
) -> Result<()> {
    let Some(x0) = initial_state else {
        return Err(
            ctx.err("spec", "the time-delay model is built from spec.initial_state: add a [spec] section")
        );
    };
    let domain = sets.partition.domain();
    for i in 0..x0.len() {
        let (lo, hi) = delays.initial_history.component_range(x0, -theta_secs, 0.0, i);
        if lo < domain.lo[i] || hi > domain.hi[i] {
            return Err(ctx.err(
                "delays.initial_history",
                format!(
                    "component {} ranges over [{lo}, {hi}] on [-Theta, 0], outside the partition's domain [{}, {}]",
                    i + 1,
                    domain.lo[i],
                    domain.hi[i]
                ),
            ));
        }
    }
    Ok(())
}
