//! `[spec]`: the initial state, the goal (safety, reach, a sequence of targets, or the paper's
//! periodic specification), the safe set and obstacles, and how to synthesize; then the
//! specification rounded onto the partition, with rounding errors named by their key.

use super::WorldSpec;
use super::context::Ctx;
use super::schema::{RawBox, RawQuantizer, RawSpec, RawSpecKind, RawSynthesis};
use super::sets::quantizer;
use crate::error::{Error, Result};
use crate::math::BoxN;
use crate::space::grid::Partition;
use crate::space::quantize::{CellSet, Logarithmic, Quantizer};
use crate::synthesis::controller::SynthesisKind;
use crate::synthesis::spec::{Goal, NamedRegion, PaperMotion, Spec, paper_waypoints};

/// Validates `[spec]` over the state set and rounds it onto the partition; `is_arm` because the
/// paper's specification is the arm's.
pub(super) fn world_spec(
    ctx: &Ctx<'_>,
    rs: &RawSpec,
    state_set: &BoxN,
    partition: &Partition,
    is_arm: bool,
) -> Result<WorldSpec> {
    if rs.initial_state.len() != state_set.dim() || !state_set.contains(&rs.initial_state) {
        return Err(ctx.err(
            "spec.initial_state",
            format!(
                "must be a point of the state set X = [{:?}, {:?}], got {:?}",
                state_set.lo, state_set.hi, rs.initial_state
            ),
        ));
    }
    let goal = goal(ctx, rs, state_set, is_arm)?;
    let safe = match &rs.safe {
        Some(b) => region(ctx, "spec.safe", b, state_set)?,
        None => state_set.clone(),
    };
    let obstacles = rs
        .obstacles
        .iter()
        .enumerate()
        .map(|(i, b)| region(ctx, &format!("spec.obstacles[{i}]"), b, state_set))
        .collect::<Result<Vec<_>>>()?;
    let synthesis = match rs.synthesis {
        RawSynthesis::Sound => SynthesisKind::Sound,
        RawSynthesis::Plan => SynthesisKind::Plan,
    };
    if synthesis == SynthesisKind::Plan && matches!(goal, Goal::Safety) {
        return Err(ctx.err(
            "spec.synthesis",
            "\"plan\" searches paths through waypoints; use \"sound\" for kind = \"safety\"",
        ));
    }
    let spec = Spec { goal, safe, obstacles };
    let rounded = spec.round(partition).map_err(|e| rounding_error(ctx, rs.kind, e))?;
    Ok(WorldSpec { spec, rounded, initial_state: rs.initial_state.clone(), synthesis })
}

/// The goal of each kind, from exactly the keys of that kind.
fn goal(ctx: &Ctx<'_>, rs: &RawSpec, state_set: &BoxN, is_arm: bool) -> Result<Goal> {
    let unused = |present: &[(&str, bool)], kind: &str| ctx.only_of_kind("spec", kind, present);
    let paper_only = [
        ("phi", rs.phi.is_some()),
        ("pattern", rs.pattern.is_some()),
        ("waypoint_quantizer", rs.waypoint_quantizer.is_some()),
    ];
    match rs.kind {
        RawSpecKind::Safety => {
            unused(
                &[("target", rs.target.is_some()), ("targets", rs.targets.is_some()), ("repeat", rs.repeat)],
                "safety",
            )?;
            unused(&paper_only, "safety")?;
            Ok(Goal::Safety)
        }
        RawSpecKind::Reach => {
            unused(&[("targets", rs.targets.is_some()), ("repeat", rs.repeat)], "reach")?;
            unused(&paper_only, "reach")?;
            let t = rs.target.as_ref().ok_or_else(|| {
                ctx.err("spec.target", "required for kind = \"reach\" (a box with lo and hi)")
            })?;
            let target = named(ctx, "spec.target", t, "target".into(), state_set)?;
            Ok(Goal::Sequence { targets: vec![target], repeat: false })
        }
        RawSpecKind::Sequence => {
            unused(&[("target", rs.target.is_some())], "sequence")?;
            unused(&paper_only, "sequence")?;
            let ts = rs.targets.as_ref().filter(|t| !t.is_empty()).ok_or_else(|| {
                ctx.err("spec.targets", "required for kind = \"sequence\": a non-empty list of boxes")
            })?;
            let targets = ts
                .iter()
                .enumerate()
                .map(|(i, t)| named(ctx, &format!("spec.targets[{i}]"), t, format!("target {i}"), state_set))
                .collect::<Result<Vec<_>>>()?;
            Ok(Goal::Sequence { targets, repeat: rs.repeat })
        }
        RawSpecKind::Paper => {
            unused(&[("target", rs.target.is_some()), ("targets", rs.targets.is_some())], "paper")?;
            paper_goal(ctx, rs, state_set, is_arm)
        }
    }
}

/// A target box that must meet the state set.
fn named(
    ctx: &Ctx<'_>,
    key: &str,
    raw: &RawBox,
    default_label: String,
    state_set: &BoxN,
) -> Result<NamedRegion> {
    let b = region(ctx, key, raw, state_set)?;
    if state_set.intersection(&b).is_none() {
        return Err(ctx.err(
            key,
            format!(
                "the waypoint [{:?}, {:?}] lies outside the state set X = [{:?}, {:?}]",
                b.lo, b.hi, state_set.lo, state_set.hi
            ),
        ));
    }
    Ok(NamedRegion { label: raw.label.clone().unwrap_or(default_label), region: b })
}

fn region(ctx: &Ctx<'_>, key: &str, raw: &RawBox, state_set: &BoxN) -> Result<BoxN> {
    let n = state_set.dim();
    if raw.lo.len() != n || raw.hi.len() != n {
        return Err(ctx.err(
            key,
            format!("`lo` and `hi` need {n} components, got {} and {}", raw.lo.len(), raw.hi.len()),
        ));
    }
    if (0..n).any(|i| !(raw.lo[i].is_finite() && raw.hi[i].is_finite()) || raw.lo[i] > raw.hi[i]) {
        return Err(ctx.err(
            key,
            format!("the box [{:?}, {:?}] is inverted or not finite (need lo <= hi)", raw.lo, raw.hi),
        ));
    }
    Ok(BoxN::new(raw.lo.clone(), raw.hi.clone()))
}

/// The paper's periodic specification: its waypoints for `phi`, in the order of `pattern`, each
/// the coarse cell of `waypoint_quantizer` around it.
fn paper_goal(ctx: &Ctx<'_>, rs: &RawSpec, state_set: &BoxN, is_arm: bool) -> Result<Goal> {
    if state_set.dim() != 2 || !is_arm {
        return Err(
            ctx.err("spec.kind", "\"paper\" is the periodic specification of the paper's 2-state arm")
        );
    }
    let phi = rs.phi.unwrap_or(0.48);
    if !(phi.is_finite() && phi > 0.0) {
        return Err(ctx.err("spec.phi", format!("must be positive, got {phi}")));
    }
    if let Some(p) = paper_points(phi).iter().find(|p| !state_set.contains(*p)) {
        return Err(ctx.err(
            "spec.phi",
            format!(
                "the waypoint {p:?} lies outside the state set X = [{:?}, {:?}]",
                state_set.lo, state_set.hi
            ),
        ));
    }
    let pattern = paper_pattern(ctx, rs.pattern.as_deref())?;
    let targets = paper_targets(ctx, rs.waypoint_quantizer.as_ref(), phi, &pattern)?;
    Ok(Goal::Sequence { targets, repeat: rs.repeat })
}

/// The paper's five waypoint points for `phi`.
fn paper_points(phi: f64) -> [[f64; 2]; 5] {
    [[-phi, 0.0], [0.0, 0.0], [0.0, phi], [phi, 0.0], [0.0, -phi]]
}

/// The motions of `pattern`; the paper's S1, S1, S2, S1, S1 by default.
fn paper_pattern(ctx: &Ctx<'_>, pattern: Option<&[String]>) -> Result<Vec<PaperMotion>> {
    match pattern {
        None => Ok(vec![PaperMotion::S1, PaperMotion::S1, PaperMotion::S2, PaperMotion::S1, PaperMotion::S1]),
        Some([]) => Err(ctx.err("spec.pattern", "must not be empty")),
        Some(p) => p
            .iter()
            .map(|m| match m.as_str() {
                "S1" => Ok(PaperMotion::S1),
                "S2" => Ok(PaperMotion::S2),
                other => {
                    Err(ctx.err("spec.pattern", format!("unknown motion {other:?}; allowed: \"S1\", \"S2\"")))
                }
            })
            .collect(),
    }
}

/// The waypoints of `pattern`, each the coarse cell around its point; the paper's coarse
/// quantizer (eta = 0.2, a = 0.4) by default.
fn paper_targets(
    ctx: &Ctx<'_>,
    waypoint_quantizer: Option<&RawQuantizer>,
    phi: f64,
    pattern: &[PaperMotion],
) -> Result<Vec<NamedRegion>> {
    let coarse = match waypoint_quantizer {
        Some(q) => quantizer(ctx, "spec.waypoint_quantizer", q)?,
        None => Quantizer::Logarithmic(
            Logarithmic::from_eta_a(0.2, 0.4).map_err(|e| ctx.wrap("spec.waypoint_quantizer", e))?,
        ),
    };
    // The coarse cell containing a point: per coordinate, the closed region of its level.
    let reach = 2.0 * phi + 1.0;
    let coarse_axis =
        coarse.axis(-reach, reach, CellSet::CoverX).map_err(|e| ctx.wrap("spec.waypoint_quantizer", e))?;
    let mut uncovered = None;
    let targets = paper_waypoints(phi, pattern, |p| {
        let (lo, hi): (Vec<f64>, Vec<f64>) = p
            .iter()
            .map(|v| {
                coarse_axis.index_of(*v).map(|j| coarse_axis.cell_bounds(j)).unwrap_or_else(|| {
                    uncovered = Some(*v);
                    (*v, *v)
                })
            })
            .unzip();
        BoxN::new(lo, hi)
    });
    if let Some(v) = uncovered {
        return Err(ctx.err("spec.waypoint_quantizer", format!("has no cell containing {v}")));
    }
    Ok(targets)
}

/// Names a rounding error by the key of the region that rounded to nothing.
fn rounding_error(ctx: &Ctx<'_>, kind: RawSpecKind, e: Error) -> Error {
    match e {
        Error::InvalidParameter { what, message } => {
            let key = match kind {
                _ if what == "safe" => "spec.safe".to_string(),
                RawSpecKind::Reach => "spec.target".to_string(),
                // The paper's waypoints come from the pattern, not from boxes in the file.
                RawSpecKind::Paper => {
                    format!("spec.pattern, waypoint {}", what.trim_start_matches("targets"))
                }
                _ => format!("spec.{what}"),
            };
            ctx.err(&key, message)
        }
        other => other,
    }
}
