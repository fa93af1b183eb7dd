//! `[state]` and `[input]`: the bounds and quantizer of each axis, the partition of X with its
//! `[[state.refine]]` zoom refinements (eq. (13)), and the input alphabet. Also the quantizer
//! tables themselves, which `spec.waypoint_quantizer` shares.

use std::collections::BTreeMap;

use super::context::Ctx;
use super::schema::{QuantizerKind, RawCellSet, RawQuantizer, RawRefine, RawSet};
use crate::abstraction::InputSet;
use crate::error::{Error, Result};
use crate::math::BoxN;
use crate::model::Dynamics;
use crate::space::grid::{GridCell, Partition, ZoomRefinement};
use crate::space::quantize::{Axis, CellSet, Logarithmic, Quantizer};

/// The most grid cells one `[[state.refine]]` region may overlap (before `min_width` filters
/// them): listing them must stay cheap, and each refined cell becomes several.
const MAX_REGION_CELLS: usize = 1 << 20;

/// The validated state and input sets.
pub(super) struct Sets {
    pub(super) state_set: BoxN,
    pub(super) state_quantizers: Vec<Quantizer>,
    pub(super) partition: Partition,
    pub(super) inputs: InputSet,
}

/// Validates `[state]` and `[input]` for `dynamics`: the partition of X (refined), the input
/// alphabet, and that their pairs fit the abstraction's store.
pub(super) fn sets(ctx: &Ctx<'_>, state: &RawSet, input: &RawSet, dynamics: &dyn Dynamics) -> Result<Sets> {
    let (state_set, state_quantizers, state_axes) = set_axes(ctx, "state", state, dynamics.state_dim())?;
    let grid = Partition::new(state_axes).map_err(|e| ctx.wrap("state", e))?;
    let partition = refine(ctx, &state.refine, grid)?;
    if !input.refine.is_empty() {
        return Err(ctx.err("input.refine", "only the state set can be refined by zoom quantizers"));
    }
    let (_, _, input_axes) = set_axes(ctx, "input", input, dynamics.input_dim())?;
    let inputs = InputSet::product(&input_axes).map_err(|e| ctx.wrap("input", e))?;
    crate::abstraction::check_pairs(partition.n_cells(), inputs.n_inputs())
        .map_err(|e| ctx.wrap("state", e))?;
    Ok(Sets { state_set, state_quantizers, partition, inputs })
}

type SetAxes = (BoxN, Vec<Quantizer>, Vec<Axis>);

fn set_axes(ctx: &Ctx<'_>, key: &str, raw: &RawSet, dim: usize) -> Result<SetAxes> {
    check_bounds(ctx, key, raw, dim)?;
    let raw_quantizers = axis_quantizers(ctx, key, raw, dim)?;
    let cell_set = match raw.cell_set {
        RawCellSet::LevelsInX => CellSet::LevelsInX,
        RawCellSet::CoverX => CellSet::CoverX,
        RawCellSet::Scots => CellSet::Scots,
    };
    let mut quantizers = Vec::with_capacity(dim);
    let mut axes = Vec::with_capacity(dim);
    for (i, (qkey, rq)) in raw_quantizers.iter().enumerate() {
        let q = quantizer(ctx, qkey, rq)?;
        let axis = q.axis(raw.lo[i], raw.hi[i], cell_set).map_err(|e| match e {
            // The cell set is the table's key, not the quantizer's.
            Error::InvalidParameter { what, message } if what == "cell_set" => {
                ctx.err(&format!("{key}.cell_set"), message)
            }
            // The range is the set's [lo, hi], which the quantizer has no cell in.
            Error::InvalidParameter { what, message } if what == "range" => {
                ctx.err(qkey, format!("axis {i}: {message}"))
            }
            other => ctx.wrap(qkey, other),
        })?;
        quantizers.push(q);
        axes.push(axis);
    }
    Ok((BoxN::new(raw.lo.clone(), raw.hi.clone()), quantizers, axes))
}

fn check_bounds(ctx: &Ctx<'_>, key: &str, raw: &RawSet, dim: usize) -> Result<()> {
    if raw.lo.len() != dim || raw.hi.len() != dim {
        return Err(ctx.err(
            &format!("{key}.lo"),
            format!(
                "`lo` and `hi` need {dim} components for this system, got {} and {}",
                raw.lo.len(),
                raw.hi.len()
            ),
        ));
    }
    for (i, (lo, hi)) in raw.lo.iter().zip(&raw.hi).enumerate() {
        for (name, value) in [("lo", lo), ("hi", hi)] {
            if !value.is_finite() {
                return Err(
                    ctx.err(&format!("{key}.{name}"), format!("axis {i}: must be finite, got {value}"))
                );
            }
        }
        if lo >= hi {
            return Err(ctx.err(
                &format!("{key}.hi"),
                format!("axis {i}: the interval [{lo}, {hi}] is empty or inverted (need lo < hi)"),
            ));
        }
    }
    Ok(())
}

/// The quantizer table of each axis with the key that names it in errors.
fn axis_quantizers(
    ctx: &Ctx<'_>,
    key: &str,
    raw: &RawSet,
    dim: usize,
) -> Result<Vec<(String, RawQuantizer)>> {
    match (&raw.quantizer, &raw.axes) {
        (Some(q), None) => Ok((0..dim).map(|_| (format!("{key}.quantizer"), q.clone())).collect()),
        (None, Some(axes)) if axes.len() == dim => {
            Ok(axes.iter().enumerate().map(|(i, q)| (format!("{key}.axes[{i}]"), q.clone())).collect())
        }
        (None, Some(axes)) => Err(ctx.err(
            &format!("{key}.axes"),
            format!("needs {dim} quantizers (one per axis), got {}", axes.len()),
        )),
        (Some(_), Some(_)) => {
            Err(ctx.err(key, "give either `quantizer` (all axes) or `axes` (one per axis), not both"))
        }
        (None, None) => Err(ctx.err(
            &format!("{key}.quantizer"),
            "missing: give `quantizer` (all axes) or `axes` (one per axis)",
        )),
    }
}

/// Applies the `[[state.refine]]` tables to the grid; errors name `state.refine[i].<key>`.
fn refine(ctx: &Ctx<'_>, raw: &[RawRefine], grid: Partition) -> Result<Partition> {
    if raw.is_empty() {
        return Ok(grid);
    }
    let mut requests = Vec::new();
    // The table of each request, to name it in errors of the whole refinement.
    let mut table_of = Vec::new();
    // The table that selected each grid cell, to report a cell selected twice.
    let mut selected_by = BTreeMap::new();
    for (i, r) in raw.iter().enumerate() {
        let key = format!("state.refine[{i}]");
        for parent in parents(ctx, &key, r, &grid)? {
            if let Some(first) = selected_by.insert(parent, i) {
                return Err(ctx.err(
                    &key,
                    format!(
                        "grid cell {} is already refined by state.refine[{first}]; a grid cell is refined once",
                        parent.0
                    ),
                ));
            }
            let request = ZoomRefinement { parent, lambda_delta: r.lambda_delta, m_max: r.m_max };
            grid.check_refinement(&request).map_err(|e| ctx.wrap(&key, e))?;
            requests.push(request);
            table_of.push(i);
        }
    }
    grid.refine(&requests).map_err(|e| match e {
        // The library names request j as `refine[j].<field>`; name its table instead.
        Error::InvalidParameter { what, message } => {
            let table = what
                .strip_prefix("refine[")
                .and_then(|rest| rest.split_once(']'))
                .and_then(|(j, field)| Some((table_of.get(j.parse::<usize>().ok()?)?, field)));
            match table {
                Some((i, field)) => ctx.err(&format!("state.refine[{i}]{field}"), message),
                None => ctx.err("state.refine", message),
            }
        }
        other => ctx.wrap("state.refine", other),
    })
}

/// The grid cells one `[[state.refine]]` table (named `key`) selects.
fn parents(ctx: &Ctx<'_>, key: &str, r: &RawRefine, grid: &Partition) -> Result<Vec<GridCell>> {
    match (&r.cell_at, &r.region) {
        (Some(point), None) => {
            if r.min_width.is_some() {
                return Err(ctx.err(
                    &format!("{key}.min_width"),
                    "only with `region` (it filters the grid cells a region selects)",
                ));
            }
            let parent = grid.grid_cell_of(point).ok_or_else(|| {
                let domain = grid.domain();
                ctx.err(
                    &format!("{key}.cell_at"),
                    format!(
                        "must be a point of the partition's domain [{:?}, {:?}] ({} components), got {point:?}",
                        domain.lo,
                        domain.hi,
                        grid.dim()
                    ),
                )
            })?;
            Ok(vec![parent])
        }
        (None, Some(region)) => region_parents(ctx, key, &region.lo, &region.hi, r.min_width, grid),
        _ => Err(ctx.err(
            key,
            "give exactly one of `cell_at` (a point: its grid cell) or `region` (a box { lo, hi }: every grid cell overlapping it)",
        )),
    }
}

/// The grid cells overlapping the box [`lo`, `hi`] with a side longer than `min_width`.
fn region_parents(
    ctx: &Ctx<'_>,
    key: &str,
    lo: &[f64],
    hi: &[f64],
    min_width: Option<f64>,
    grid: &Partition,
) -> Result<Vec<GridCell>> {
    let n = grid.dim();
    let ok = lo.len() == n
        && hi.len() == n
        && lo.iter().zip(hi).all(|(l, h)| l.is_finite() && h.is_finite() && l < h);
    if !ok {
        return Err(ctx.err(
            &format!("{key}.region"),
            format!("needs `lo` and `hi` with {n} finite components each and lo < hi, got {lo:?} and {hi:?}"),
        ));
    }
    let min_width = ctx.non_negative(&format!("{key}.min_width"), min_width.unwrap_or(0.0))?;
    let region = BoxN::new(lo.to_vec(), hi.to_vec());
    let n_overlapping = grid.n_grid_cells_overlapping(&region);
    if n_overlapping > MAX_REGION_CELLS {
        return Err(ctx.err(
            &format!("{key}.region"),
            format!(
                "overlaps {n_overlapping} grid cells, more than the {MAX_REGION_CELLS} a region may select; shrink the region or coarsen state.quantizer"
            ),
        ));
    }
    let parents: Vec<_> = grid
        .grid_cells_overlapping(&region)
        .into_iter()
        .filter(|g| {
            let c = grid.grid_cell_bounds(*g);
            c.lo.iter().zip(&c.hi).any(|(l, h)| h - l > min_width)
        })
        .collect();
    if parents.is_empty() {
        return Err(ctx.err(
            &format!("{key}.region"),
            format!(
                "selects no grid cell: none overlaps [{lo:?}, {hi:?}] with a side longer than min_width = {min_width}"
            ),
        ));
    }
    Ok(parents)
}

/// Validates one quantizer table (named `key`): exactly the parameters of its kind.
pub(super) fn quantizer(ctx: &Ctx<'_>, key: &str, raw: &RawQuantizer) -> Result<Quantizer> {
    let unused = |present: &[(&str, bool)]| ctx.only_of_kind(key, kind_name(raw.kind), present);
    let eta = || raw.eta.ok_or_else(|| ctx.err(&format!("{key}.eta"), "required"));
    match raw.kind {
        QuantizerKind::Uniform => {
            unused(&[
                ("a", raw.a.is_some()),
                ("d", raw.d.is_some()),
                ("lambda_delta", raw.lambda_delta.is_some()),
                ("m_max", raw.m_max.is_some()),
            ])?;
            Quantizer::uniform(eta()?).map_err(|e| ctx.wrap(key, e))
        }
        QuantizerKind::Logarithmic => {
            unused(&[("lambda_delta", raw.lambda_delta.is_some()), ("m_max", raw.m_max.is_some())])?;
            let eta = eta()?;
            let log = match (raw.a, raw.d) {
                (Some(a), None) => Logarithmic::from_eta_a(eta, a),
                (None, Some(d)) => Logarithmic::from_eta_d(eta, d),
                _ => return Err(ctx.err(
                    &format!("{key}.a"),
                    "give exactly one of `a` (dead-zone half-width, eq. (20)) or `d` (first level, eq. (2))",
                )),
            };
            log.map(Quantizer::Logarithmic).map_err(|e| ctx.wrap(key, e))
        }
        QuantizerKind::Zoom => {
            unused(&[("eta", raw.eta.is_some()), ("a", raw.a.is_some()), ("d", raw.d.is_some())])?;
            let ld = raw.lambda_delta.ok_or_else(|| {
                ctx.err(&format!("{key}.lambda_delta"), "required (Lambda delta, the zoom step)")
            })?;
            let m = raw
                .m_max
                .ok_or_else(|| ctx.err(&format!("{key}.m_max"), "required (M, the largest level index)"))?;
            Quantizer::zoom(ld, m).map_err(|e| ctx.wrap(key, e))
        }
    }
}

fn kind_name(kind: QuantizerKind) -> &'static str {
    match kind {
        QuantizerKind::Uniform => "uniform",
        QuantizerKind::Logarithmic => "logarithmic",
        QuantizerKind::Zoom => "zoom",
    }
}
