//! `abstraction.delay_model` and its keys: whether the abstraction models the delays of
//! `[delays]` (THEORY.md 9), validated against the system, the sets, the growth bound and the
//! initial condition, so that a world that cannot be built says which key to change.

use super::System;
use super::context::Ctx;
use super::schema::{RawAbstraction, RawDelayController, RawDelayModel, RawDelaySegments};
use super::sets::Sets;
use crate::abstraction::time_delay::params::{
    DelayController, DelayRule, DelaySteps, SegmentRanges, TimeDelayParams,
};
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
    /// The most configurations the predictor's certificate explores
    /// (`abstraction.delay_certificate_limit`; not part of the controller).
    pub certificate_limit: usize,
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
    // The same default the abstraction's keys were validated with (`RawDelayModel::of`).
    let delay_model = RawDelayModel::given_delays(a, !delays.is_delay_free());
    if delay_model == RawDelayModel::None {
        for (key, given) in [
            ("delay_segments", a.delay_segments.is_some()),
            ("delay_level_step", a.delay_level_step.is_some()),
            ("delay_controller", a.delay_controller.is_some()),
            ("delay_exact_periods", a.delay_exact_periods.is_some()),
            ("delay_certificate_limit", a.delay_certificate_limit.is_some()),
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
    let rule = match delay_model {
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
    let theta_secs = (steps.n_segments as f64 + steps.state_fraction) * abstraction.tau_secs;
    history_in_domain(ctx, sets, delays, theta_secs, initial_state)?;
    let controller = delay_controller(ctx, a, rule, segments, &steps)?;
    let params =
        TimeDelayParams { rule, steps, segments, level_step, controller, max_bytes: crate::budget::bytes() };
    let certificate_limit = certificate_limit(ctx, a, controller)?;
    Ok(Some(TimeDelayConfig {
        params,
        dynamics: DelayedDynamics::new(system.clone(), &steps),
        certificate_limit,
    }))
}

/// `abstraction.delay_segments`: per cell by default for the sound rule (the implicit model,
/// any delay), per state for the paper's rule (its knots are per state).
fn segments(ctx: &Ctx<'_>, a: &RawAbstraction, rule: DelayRule, steps: &DelaySteps) -> Result<SegmentRanges> {
    let segments = match (a.delay_segments, rule) {
        (None, DelayRule::Sound) => SegmentRanges::PerCell,
        (None, DelayRule::PaperLiteral { .. }) | (Some(RawDelaySegments::PerState), _) => {
            SegmentRanges::PerState
        }
        (Some(RawDelaySegments::PerCell), _) => SegmentRanges::PerCell,
        (Some(RawDelaySegments::Global), _) => SegmentRanges::Global,
    };
    let key = "abstraction.delay_segments";
    if segments != SegmentRanges::PerState && rule != DelayRule::Sound {
        return Err(ctx.err(key, format!("\"{}\" needs delay_model = \"sound\"", segments.name())));
    }
    if steps.is_fractional() && segments == SegmentRanges::PerState {
        let what =
            if steps.input_fraction > 0.0 { "delays.input_delay_secs" } else { "delays.state_delay_secs" };
        let by = match rule {
            DelayRule::Sound => "abstraction.delay_segments = \"per-cell\" (or \"global\")",
            DelayRule::PaperLiteral { .. } => "the sound rule (eq. (17) as printed takes whole periods)",
        };
        return Err(ctx.err(
            what,
            format!("is not a whole number of sampling periods (abstraction.tau_secs), which the time-delay model takes only with {by}"),
        ));
    }
    Ok(segments)
}

/// `abstraction.delay_controller`: `"exact"` by default; `"predictor"` needs what it predicts
/// with, the delay-free relation of (cell, applied input) and a whole number of periods of
/// input delay (THEORY.md 9.11 (b)).
fn delay_controller(
    ctx: &Ctx<'_>,
    a: &RawAbstraction,
    rule: DelayRule,
    segments: SegmentRanges,
    steps: &DelaySteps,
) -> Result<DelayController> {
    let key = "abstraction.delay_controller";
    let exact_periods = a.delay_exact_periods;
    if exact_periods.is_some() && a.delay_controller != Some(RawDelayController::Predictor) {
        return Err(ctx.err(
            "abstraction.delay_exact_periods",
            "only with delay_controller = \"predictor\" (the periods of input delay it solves exactly)",
        ));
    }
    match a.delay_controller {
        None | Some(RawDelayController::Exact) => Ok(DelayController::Exact),
        Some(RawDelayController::Predictor) => {
            let refuse = |why: &str| Err(ctx.err(key, format!("\"predictor\" {why}")));
            if rule != DelayRule::Sound {
                return refuse("needs delay_model = \"sound\"");
            }
            if segments == SegmentRanges::PerState && steps.n_segments > 0 {
                return refuse(
                    "predicts with the relation of (cell, applied input): use delay_segments = \"per-cell\" or \"global\"",
                );
            }
            if steps.window() != 1 {
                return refuse(
                    "needs delays.input_delay_secs to be a whole number of sampling periods (the applied input must not switch inside a period)",
                );
            }
            if steps.n_pending == 0 {
                return refuse(
                    "is for input delays: delays.input_delay_secs is 0, where \"exact\" is the same controller",
                );
            }
            let exact_periods = exact_periods.unwrap_or(0);
            if exact_periods >= steps.n_pending {
                return Err(ctx.err(
                    "abstraction.delay_exact_periods",
                    format!(
                        "must be less than the {} periods of input delay (the rest are predicted), got {exact_periods}",
                        steps.n_pending
                    ),
                ));
            }
            Ok(DelayController::Predictor { exact_periods })
        }
    }
}

/// `abstraction.delay_certificate_limit`: the predictor's only, at least 1.
fn certificate_limit(ctx: &Ctx<'_>, a: &RawAbstraction, controller: DelayController) -> Result<usize> {
    let key = "abstraction.delay_certificate_limit";
    match (a.delay_certificate_limit, controller) {
        (None, _) => Ok(crate::synthesis::predictor::MAX_CONFIGURATIONS),
        (Some(_), DelayController::Exact) => Err(ctx.err(
            key,
            "only with delay_controller = \"predictor\" (the configurations its certificate explores)",
        )),
        (Some(0), _) => {
            Err(ctx.err(key, "must be at least 1 (configurations the certificate explores), got 0"))
        }
        (Some(limit), _) => Ok(limit),
    }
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
