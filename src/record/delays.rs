//! The time-delay model at work: at each sampling instant, the older knots the controller's
//! state stands for (for the sound rule the range of the delayed component its history levels
//! allow, as a bar; for the paper's rule the knot's cell), the sampled states at the knots and
//! their spline, and the pending inputs (sent, not yet applied) as signals in input units, one
//! colour per slot. Nothing is drawn for a delay-free controller.

use rerun::{LineStrips2D, Points2D, RecordingStream, Scalars};

use super::draw::{label_points, outline, p2, set_instant, ui, upper_edge};
use super::signals::series;
use super::{Logged, RecordingInput, palette};
use crate::abstraction::time_delay::TimeDelayModel;
use crate::abstraction::time_delay::spline::Hats;
use crate::abstraction::time_delay::state::StateId;
use crate::math::BoxN;
use crate::sim::Step;

const KNOTS: &str = "state_space/plane/knots";
/// The root of the pending inputs' view (`blueprint.rs`): in input units, apart from the mode.
pub(super) const PENDING: &str = "signals/pending";
/// One colour per pending slot, so that the slots can be told apart where they cross.
const PENDING_COLOURS: [(u8, u8, u8); 6] =
    [(255, 140, 60), (90, 200, 255), (255, 225, 80), (190, 140, 255), (120, 230, 140), (255, 110, 180)];

/// Logs the knots and the pending inputs of every sampling instant.
pub(super) fn log(rec: &RecordingStream, input: &RecordingInput<'_>) -> Logged {
    let Some(model) = input.time_delay else { return Ok(()) };
    for j in 1..=model.steps().n_pending {
        let colour = PENDING_COLOURS[(j - 1) % PENDING_COLOURS.len()];
        let name =
            if j == 1 { "pending input 1 (applied next)".to_string() } else { format!("pending input {j}") };
        rec.log_static(format!("{PENDING}/{j}"), &series(&name, colour))?;
    }
    for step in &input.trace.steps {
        set_instant(rec, step.k, step.t_secs);
        let Some(state) = step.state.map(StateId) else {
            rec.log(KNOTS, &rerun::Clear::recursive())?;
            continue;
        };
        log_knots(rec, input, model, state, step)?;
        for (j, u) in model.state(state).pending.iter().enumerate() {
            let value = input.over.inputs().input(*u).first().copied().unwrap_or(0.0);
            rec.log(format!("{PENDING}/{}", j + 1), &Scalars::single(value))?;
        }
    }
    Ok(())
}

/// The older knots of one instant's state (`older_knot`), their labels, the sampled states at
/// the knot times the run has reached, and the spline through them.
fn log_knots(
    rec: &RecordingStream,
    input: &RecordingInput<'_>,
    model: &TimeDelayModel,
    state: StateId,
    step: &Step,
) -> Logged {
    let steps = &input.trace.steps;
    let n_segments = model.steps().n_segments;
    let knots = model.knot_boxes(state, input.over.partition());
    // The sampled state at knot j, t - (n_segments - j) tau, looked up by instant, since a long
    // run's trace keeps only every few instants; before t = 0 the history starts at the first
    // sampled state.
    let sample = |j: usize| -> Option<&[f64]> {
        let k = step.k.checked_sub(n_segments - j)?;
        steps.binary_search_by_key(&k, |s| s.k).ok().map(|i| steps[i].x.as_slice())
    };
    let domain = input.over.partition().domain();
    let first = steps.first().map(|s| s.x.as_slice());
    let older = &knots[..knots.len() - 1];
    let strips: Vec<Vec<[f32; 2]>> =
        older.iter().enumerate().map(|(j, b)| older_knot(b, &domain, sample(j).or(first))).collect();
    let colour = palette::KNOTS.color();
    rec.log(
        format!("{KNOTS}/older"),
        &LineStrips2D::new(strips).with_colors([colour]).with_radii([ui(2.0)]),
    )?;
    let component = model.steps().component;
    let name = input.state_names.get(component).map_or("x", String::as_str);
    let labels =
        older.iter().enumerate().map(|(j, b)| knot_label(n_segments - j, b, &domain, (component, name)));
    let anchors: Vec<[f32; 2]> =
        older.iter().enumerate().map(|(j, b)| label_anchor(b, &domain, sample(j).or(first))).collect();
    rec.log(
        format!("{KNOTS}/older/label"),
        &label_points(anchors, labels, colour, ui(1.0)).with_draw_order(31.0),
    )?;
    let knot_states: Vec<&[f64]> = (0..=n_segments).filter_map(sample).collect();
    rec.log(
        format!("{KNOTS}/samples"),
        &Points2D::new(knot_states.iter().map(|x| p2(x)))
            .with_colors([colour])
            .with_radii([0.012])
            .with_draw_order(22.0),
    )?;
    rec.log(format!("{KNOTS}/spline"), &spline(&knot_states))?;
    Ok(())
}

/// Whether an older knot's box is a band over the whole domain in x1 (the sound rule keeps only
/// the x2 range of a history segment) rather than a cell (the paper's rule).
fn is_band(b: &BoxN, domain: &BoxN) -> bool {
    b.dim() > 1 && b.lo[0] <= domain.lo[0] && b.hi[0] >= domain.hi[0]
}

/// An older knot as the relation keeps it: a band becomes a vertical bar over its x2 range,
/// capped, at the x1 of the knot's sampled state (drawn over the whole domain the band showed
/// as a stray line, issue 28); a cell is its outline.
fn older_knot(b: &BoxN, domain: &BoxN, sample: Option<&[f64]>) -> Vec<[f32; 2]> {
    if !is_band(b, domain) {
        return outline(b);
    }
    let x1 = bar_x1(domain, sample);
    let (lo, hi) = (p2(&b.lo)[1], p2(&b.hi)[1]);
    let cap = (0.015 * (domain.hi[0] - domain.lo[0])) as f32;
    vec![[x1 - cap, lo], [x1 + cap, lo], [x1, lo], [x1, hi], [x1 - cap, hi], [x1 + cap, hi]]
}

/// The x1 at which a band's bar stands: its sampled state's, or the domain's centre.
fn bar_x1(domain: &BoxN, sample: Option<&[f64]>) -> f32 {
    sample.map_or(domain.centre()[0], |x| x[0]) as f32
}

/// Where an older knot's label stands: low on a bar (its upper end tends to meet the waypoint
/// labels, which stand high in their targets), but high enough above the domain's lower edge
/// that the label drawn below it is not cut by the view; or on a cell's upper edge (the current
/// cell's label stands on its lower edge, and an older knot's cell may be the current cell).
fn label_anchor(b: &BoxN, domain: &BoxN, sample: Option<&[f64]>) -> [f32; 2] {
    if !is_band(b, domain) {
        return upper_edge(b);
    }
    let clear_of_edge = domain.lo[1] + 0.08 * (domain.hi[1] - domain.lo[1]);
    let x2 = p2(&b.lo)[1].max(clear_of_edge as f32).min(p2(&b.hi)[1]);
    [bar_x1(domain, sample), x2]
}

/// "t - j tau", with the range of the delayed component `(index, name)` for a band.
fn knot_label(periods_back: usize, b: &BoxN, domain: &BoxN, (j, name): (usize, &str)) -> String {
    if is_band(b, domain) && b.dim() > 1 && j < b.dim() {
        format!("t - {periods_back} tau: {name} in [{:.2}, {:.2}]", b.lo[j], b.hi[j])
    } else {
        format!("t - {periods_back} tau")
    }
}

/// The paper's spline through the sampled knots (eq. (16), the hat functions of THEORY.md 7.10):
/// `Σ_j x(t_j) s_j`, drawn at ten points per segment.
fn spline(knots: &[&[f64]]) -> LineStrips2D {
    let hats = Hats { start_secs: 0.0, spacing_secs: 1.0, n_knots: knots.len().max(1) };
    let component =
        |i: usize| -> Vec<f64> { knots.iter().map(|x| x.get(i).copied().unwrap_or(0.0)).collect() };
    let (x1, x2) = (component(0), component(1));
    let n = 10 * knots.len().saturating_sub(1);
    let points: Vec<[f32; 2]> = (0..=n)
        .filter(|_| !knots.is_empty())
        .map(|k| {
            let t = k as f64 / 10.0;
            [hats.interpolate(&x1, t) as f32, hats.interpolate(&x2, t) as f32]
        })
        .collect();
    let colour = palette::KNOTS;
    LineStrips2D::new([points])
        .with_colors([rerun::Color::from_unmultiplied_rgba(colour.rgb.0, colour.rgb.1, colour.rgb.2, 160)])
        .with_radii([0.003])
}
