//! Rerun recordings of a finished run: the partition and the controller's domains (static and per
//! mode), the abstraction at work (current cell, reach box, listed successors), the trajectory,
//! the arm, the signals and the events, with a blueprint that lays them out. The only file that
//! imports `rerun`. It reads a finished [`Trace`]; it never runs the simulation.
//!
//! Coordinates: the state-space view shows x1 (rad) to the right and x2 (rad/s) upwards (the
//! `state_space/plane` entity is mirrored, since Rerun's 2-D views point y down); the arm view shows the
//! physical link in metres with gravity pointing down.

use std::path::{Path, PathBuf};
use std::time::Instant;

use rerun::blueprint::components::{PanelState, PlayState};
use rerun::blueprint::{
    Blueprint, BlueprintPanel, Horizontal, SelectionPanel, Spatial2DView, Tabs, TextDocumentView,
    TextLogView, TimePanel, TimeSeriesView, Vertical,
};
use rerun::{
    Arrows2D, Boxes2D, Color, LineStrips2D, Points2D, RecordingStream, RecordingStreamBuilder, Scalars,
    SeriesLines, TextDocument, TextLog, TextLogLevel, TimeColumn,
};

use crate::abstraction::{Abstraction, Overapproximation};
use crate::controller::{Controller, SynthesisKind};
use crate::error::{Error, Result};
use crate::grid::{CellId, Partition};
use crate::math::{BoxN, Rk4};
use crate::output::temporary_path;
use crate::plant::PlantSample;
use crate::sim::{EventKind, Trace};

/// Above this many cells the partition and the controller's domains are not drawn box by box.
pub const MAX_CELLS_DRAWN: usize = 100_000;
/// Up to this many cells, boxes carry visible labels (id and q); above it labels show on hover.
pub const MAX_CELLS_LABELLED: usize = 100;
/// Up to this many transitions, the whole transition graph is drawn as a static layer.
pub const MAX_TRANSITIONS_DRAWN: usize = 5_000;
/// Points per sampling period of the drawn concrete path.
const PATH_POINTS_PER_PERIOD: usize = 10;
/// The growing trajectory is re-sent at most this many times per recording.
pub const MAX_TRAJECTORY_UPDATES: usize = 1_000;
/// The entity under which the state plane is drawn (x2 mirrored to point up).
pub const PLANE: &str = "state_space/plane";
/// Pixels along the longer side of the rasterised controller domains.
const RASTER_PIXELS: usize = 256;

/// What a recording is made from.
pub struct RecordingInput<'a> {
    /// The world's name.
    pub world_name: &'a str,
    /// The state set X.
    pub state_set: &'a BoxN,
    /// The one-step over-approximation (for the reach boxes shown at each step).
    pub over: &'a Overapproximation<'a>,
    /// The abstraction.
    pub abstraction: &'a Abstraction,
    /// The controller.
    pub controller: &'a Controller,
    /// Whether the abstraction is sound by construction.
    pub sound_abstraction: bool,
    /// The finished run.
    pub trace: &'a Trace,
    /// Length of the drawn link, m (the Rapier arm's derived length, or 1 for the ODE plant).
    pub arm_length_m: f64,
    /// Above this many cells the partition is not drawn box by box (normally [`MAX_CELLS_DRAWN`]).
    pub max_cells_drawn: usize,
    /// Whether the controller's guarantee carries over to the plant that ran, in words.
    pub guarantee_on_plant: &'a str,
}

/// Figures of a written recording.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct RecordStats {
    /// The recording's path.
    pub path: PathBuf,
    /// Its size.
    pub bytes: u64,
    /// Wall-clock seconds spent writing it.
    pub write_secs: f64,
    /// Cells drawn as boxes (0 if the partition is too large).
    pub cells_drawn: usize,
    /// Transitions drawn in the static graph (0 if above [`MAX_TRANSITIONS_DRAWN`]).
    pub transitions_drawn: usize,
}

fn rerun_error(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::Record { file: path.to_path_buf(), message: e.to_string() }
}

/// The default recording path for a world and plant: `recordings/<world>-<plant>.rrd`.
pub fn default_path(world_name: &str, plant: &str) -> PathBuf {
    PathBuf::from("recordings").join(format!("{world_name}-{plant}.rrd"))
}

/// Writes the recording to a temporary file beside `path` and renames it into place when complete.
pub fn record(path: &Path, input: &RecordingInput<'_>) -> Result<RecordStats> {
    let start = Instant::now();
    let tmp = temporary_path(path);
    let result = write(&tmp, input);
    let stats = match result {
        Ok(stats) => stats,
        Err(e) => {
            let _ = std::fs::remove_file(&tmp);
            return Err(e);
        }
    };
    std::fs::rename(&tmp, path).map_err(|source| {
        let _ = std::fs::remove_file(&tmp);
        Error::Write { file: path.to_path_buf(), source }
    })?;
    let bytes =
        std::fs::metadata(path).map_err(|source| Error::Write { file: path.to_path_buf(), source })?.len();
    Ok(RecordStats { path: path.to_path_buf(), bytes, write_secs: start.elapsed().as_secs_f64(), ..stats })
}

/// The recording's layout: the state space and the arm on the left; signals, events and the
/// legend on the right; the time panel on `sim_time`, opened at the end of the run.
pub fn blueprint() -> Blueprint {
    Blueprint::new(
        Horizontal::new([
            Vertical::new([
                Spatial2DView::new("State space (x1 rad →, x2 rad/s ↑)").with_origin("state_space").into(),
                Spatial2DView::new("Arm (m)").with_origin("arm").into(),
            ])
            .with_row_shares([3.0, 2.0])
            .into(),
            Vertical::new([
                TimeSeriesView::new("Angle and velocity").with_origin("signals/state").into(),
                TimeSeriesView::new("Inputs").with_origin("signals/input").into(),
                TimeSeriesView::new("Mode and steps-to-go").with_origin("signals/controller").into(),
                Tabs::new([
                    TextLogView::new("Events").with_origin("events").into(),
                    TextDocumentView::new("Legend").with_origin("legend").into(),
                ])
                .into(),
            ])
            .with_row_shares([2.0, 2.0, 2.0, 3.0])
            .into(),
        ])
        .with_column_shares([3.0, 2.0]),
    )
    .with_time_panel(
        TimePanel::new()
            .with_timeline("sim_time")
            .with_play_state(PlayState::Following)
            .with_state(PanelState::Collapsed),
    )
    .with_blueprint_panel(BlueprintPanel::new().with_state(PanelState::Collapsed))
    .with_selection_panel(SelectionPanel::new().with_state(PanelState::Collapsed))
}

fn p2(x: &[f64]) -> [f32; 2] {
    [x[0] as f32, x.get(1).copied().unwrap_or(0.0) as f32]
}

fn box_min_size(b: &BoxN) -> ([f32; 2], [f32; 2]) {
    let lo = p2(&b.lo);
    let hi = p2(&b.hi);
    (lo, [hi[0] - lo[0], hi[1] - lo[1]])
}

fn outline(b: &BoxN) -> Vec<[f32; 2]> {
    let (lo, hi) = (p2(&b.lo), p2(&b.hi));
    vec![lo, [hi[0], lo[1]], hi, [lo[0], hi[1]], lo]
}

/// A colour from green (0 steps) through yellow to blue (the largest value).
fn value_colour(v: u32, max: u32, alpha: u8) -> Color {
    let t = if max == 0 { 0.0 } else { f64::from(v) / f64::from(max) };
    let (r, g, b) = if t < 0.5 {
        let s = t / 0.5;
        (40.0 + 200.0 * s, 200.0, 80.0 - 40.0 * s)
    } else {
        let s = (t - 0.5) / 0.5;
        (240.0 - 190.0 * s, 200.0 - 90.0 * s, 40.0 + 190.0 * s)
    };
    Color::from_unmultiplied_rgba(r as u8, g as u8, b as u8, alpha)
}

/// The colour of refined grid cells' outlines and of zoom cells' q (the zoom cells themselves are
/// drawn darker).
fn zoom_colour() -> Color {
    Color::from_rgb(150, 230, 70)
}

const WAYPOINT_COLOURS: [(u8, u8, u8); 6] =
    [(255, 99, 71), (65, 105, 225), (255, 215, 0), (186, 85, 211), (0, 206, 209), (255, 140, 0)];

/// A rasterised map of cell colours over the domain, placed in state-space coordinates.
fn log_raster(
    rec: &RecordingStream,
    entity: &str,
    partition: &Partition,
    colour_of: &dyn Fn(CellId) -> Option<Color>,
    static_: bool,
) -> std::result::Result<(), rerun::RecordingStreamError> {
    let domain = partition.domain();
    let (w1, w2) = (domain.hi[0] - domain.lo[0], domain.hi[1] - domain.lo[1]);
    let (nx, ny) = if w1 >= w2 {
        (RASTER_PIXELS, ((RASTER_PIXELS as f64 * w2 / w1).round() as usize).max(1))
    } else {
        (((RASTER_PIXELS as f64 * w1 / w2).round() as usize).max(1), RASTER_PIXELS)
    };
    let (d1, d2) = (w1 / nx as f64, w2 / ny as f64);
    let mut rgba = Vec::with_capacity(nx * ny * 4);
    let mut x = domain.centre();
    for row in 0..ny {
        for col in 0..nx {
            x[0] = domain.lo[0] + (col as f64 + 0.5) * d1;
            x[1] = domain.lo[1] + (row as f64 + 0.5) * d2;
            let c = partition.cell_of(&x).and_then(colour_of).map_or([0, 0, 0, 0], |c| c.to_array());
            rgba.extend_from_slice(&c);
        }
    }
    let transform = rerun::Transform3D::from_translation_scale(
        [domain.lo[0] as f32, domain.lo[1] as f32, 0.0],
        [d1 as f32, d2 as f32, 1.0],
    );
    let image = rerun::Image::from_rgba32(rgba, [nx as u32, ny as u32]).with_draw_order(-10.0);
    if static_ {
        rec.log_static(entity, &transform)?;
        rec.log_static(entity, &image)
    } else {
        rec.log(entity, &transform)?;
        rec.log(entity, &image)
    }
}

/// One physics step as the recording draws it.
struct PhysicsRow {
    t_secs: f64,
    x1: f64,
    x2: f64,
    u_commanded: f64,
    u_applied: f64,
    delayed_term: f64,
}

impl PhysicsRow {
    fn of(s: &PlantSample) -> Self {
        PhysicsRow {
            t_secs: s.t_secs,
            x1: s.x[0],
            x2: s.x.get(1).copied().unwrap_or(0.0),
            u_commanded: s.u_commanded.first().copied().unwrap_or(0.0),
            u_applied: s.u_applied.first().copied().unwrap_or(0.0),
            delayed_term: s.delayed_term,
        }
    }

    fn initial(x: &[f64], first: Option<&PlantSample>) -> Self {
        let mut row = first.map_or(
            PhysicsRow { t_secs: 0.0, x1: 0.0, x2: 0.0, u_commanded: 0.0, u_applied: 0.0, delayed_term: 0.0 },
            PhysicsRow::of,
        );
        row.t_secs = 0.0;
        row.x1 = x[0];
        row.x2 = x.get(1).copied().unwrap_or(0.0);
        row
    }
}

fn legend(input: &RecordingInput<'_>, notes: &[String]) -> String {
    let kind = match (input.controller.kind, input.sound_abstraction) {
        (SynthesisKind::Sound, true) => {
            "a **sound controller**, guaranteed by the feedback refinement relation for the ODE model"
        }
        (SynthesisKind::Sound, false) => "a controller on an **UNSOUND abstraction** (no guarantee)",
        (SynthesisKind::Plan, _) => "a paper-like existential **plan**, NOT a guarantee",
    };
    let mut md = format!(
        "# {} on the {} plant\n\nController: {kind}. Guarantee on this plant: {}. Outcome: **{}**.\n\n\
         * grey outlines: the cells (hover for id and q); dots: the quantized measurements q, with the cell id\n\
         * white outline: the state set X; cyan: the domain (union of cells)\n\
         * shading: the current mode's winning domain, green = few worst-case steps to the waypoint, blue = many\n\
         * coloured outlines: the waypoint targets (`state_space/waypoints`); red: cells winning in no mode\n\
         * yellow: the current cell; orange: its reach box x(tau, q, u) ± radius for the chosen input; magenta: the successors the abstraction lists\n\
         * white line and dots: the trajectory and the sampled states; red dot: the state at physics resolution\n",
        input.world_name,
        input.trace.plant,
        input.guarantee_on_plant,
        input.trace.outcome.name()
    );
    let partition = input.over.partition();
    if partition.refined().is_empty() {
        md.push_str("* numbering: the paper's state k is cell id k - 1 (x1 slowest)\n");
    } else {
        let parents: Vec<String> = partition
            .refined()
            .iter()
            .map(|r| {
                format!("grid cell {} (Lambda delta = {}, {} cells)", r.parent.0, r.lambda_delta, r.n_cells())
            })
            .collect();
        md.push_str(&format!(
            "* dark green outlines, green dots: zoom cells (eq. (13)), q = k Lambda delta; bright green: the refined logarithmic cells, {}\n\
             * numbering: grid cells x1 slowest (the paper's state k is grid cell k - 1); a refined grid cell's zoom cells take its place, so later ids shift\n",
            parents.join(", ")
        ));
    }
    for note in notes {
        md.push_str(&format!("\n**Note:** {note}\n"));
    }
    md
}

fn write(path: &Path, input: &RecordingInput<'_>) -> Result<RecordStats> {
    let err = |e: rerun::RecordingStreamError| rerun_error(path, e);
    let rec = RecordingStreamBuilder::new("symbench")
        .with_blueprint(blueprint())
        .save(path)
        .map_err(|e| rerun_error(path, e))?;
    rec.set_log_time_enabled(false);
    let partition = input.over.partition();
    let trace = input.trace;
    let controller = input.controller;
    let n_cells = partition.n_cells();
    let mut notes = Vec::new();
    if partition.dim() != 2 {
        notes.push(format!("the state space has {} dimensions; the view shows (x1, x2)", partition.dim()));
    }
    let draw_cells = n_cells <= input.max_cells_drawn;

    // The plane under the view's origin is mirrored so that x2 points up (a transform at the
    // origin itself would define the view's frame and have no effect).
    rec.log_static(PLANE, &rerun::Transform3D::from_scale([1.0, -1.0, 1.0])).map_err(err)?;
    rec.log_static(
        "state_space/plane/state_set",
        &LineStrips2D::new([outline(input.state_set)]).with_colors([Color::WHITE]).with_radii([0.006]),
    )
    .map_err(err)?;
    rec.log_static(
        "state_space/plane/domain",
        &LineStrips2D::new([outline(&partition.domain())])
            .with_colors([Color::from_rgb(0, 200, 220)])
            .with_radii([0.004]),
    )
    .map_err(err)?;

    let mut cells_drawn = 0;
    if draw_cells {
        let cells: Vec<_> = partition.cell_ids().map(|id| partition.cell(id)).collect();
        let thin = (0.002
            * partition
                .domain()
                .hi
                .iter()
                .zip(&partition.domain().lo)
                .map(|(h, l)| h - l)
                .fold(0.0, f64::max)) as f32;
        let label = |c: &crate::grid::Cell| {
            let q: Vec<String> = c.q.iter().map(|v| format!("{v}")).collect();
            match c.zoom_parent {
                None => format!("{}: q = ({})", c.id.0, q.join(", ")),
                Some(g) => format!("{}: q = ({}), zoom cell of grid cell {}", c.id.0, q.join(", "), g.0),
            }
        };
        // The logarithmic (grid) cells that are not refined, grey.
        let grid_cells: Vec<_> = cells.iter().filter(|c| c.zoom_parent.is_none()).collect();
        let (mins, sizes): (Vec<[f32; 2]>, Vec<[f32; 2]>) =
            grid_cells.iter().map(|c| box_min_size(&c.bounds())).unzip();
        rec.log_static(
            "state_space/plane/partition",
            &Boxes2D::from_mins_and_sizes(mins, sizes)
                .with_colors([Color::from_rgb(110, 110, 130)])
                .with_labels(grid_cells.iter().map(|c| label(c)))
                .with_show_labels(false)
                .with_radii([thin])
                .with_draw_order(1.0),
        )
        .map_err(err)?;
        // Zoom sub-cells (eq. (13)) in their own colour, and each refined parent's outline, thicker,
        // so that a refined cell is never mistaken for a logarithmic one.
        if !partition.refined().is_empty() {
            let zoom_cells: Vec<_> = cells.iter().filter(|c| c.zoom_parent.is_some()).collect();
            let (mins, sizes): (Vec<[f32; 2]>, Vec<[f32; 2]>) =
                zoom_cells.iter().map(|c| box_min_size(&c.bounds())).unzip();
            rec.log_static(
                "state_space/plane/zoom/cells",
                &Boxes2D::from_mins_and_sizes(mins, sizes)
                    .with_colors([Color::from_rgb(80, 150, 55)])
                    .with_labels(zoom_cells.iter().map(|c| label(c)))
                    .with_show_labels(false)
                    .with_radii([thin * 0.75])
                    .with_draw_order(1.2),
            )
            .map_err(err)?;
            let parents = partition.refined();
            let (mins, sizes): (Vec<[f32; 2]>, Vec<[f32; 2]>) =
                parents.iter().map(|r| box_min_size(&partition.grid_cell_bounds(r.parent))).unzip();
            rec.log_static(
                "state_space/plane/zoom/parents",
                &Boxes2D::from_mins_and_sizes(mins, sizes)
                    .with_colors([zoom_colour()])
                    .with_labels(parents.iter().map(|r| {
                        format!(
                            "grid cell {}: zoom, Lambda delta = {}, M = {}, {} cells",
                            r.parent.0,
                            r.lambda_delta,
                            r.m_max,
                            r.n_cells()
                        )
                    }))
                    .with_show_labels(false)
                    .with_radii([thin * 1.5])
                    .with_draw_order(1.3),
            )
            .map_err(err)?;
        }
        // Small partitions show each cell's id at its q (not the centre for log cells); the boxes
        // carry "id: q = (...)" for hovering.
        rec.log_static(
            "state_space/plane/q",
            &Points2D::new(cells.iter().map(|c| p2(&c.q)))
                .with_colors(cells.iter().map(|c| {
                    if c.zoom_parent.is_some() { zoom_colour() } else { Color::from_rgb(170, 170, 190) }
                }))
                .with_radii([thin * 1.5])
                .with_labels(cells.iter().map(|c| c.id.0.to_string()))
                .with_show_labels(n_cells <= MAX_CELLS_LABELLED)
                .with_draw_order(2.0),
        )
        .map_err(err)?;
        cells_drawn = n_cells;

        // Waypoint targets, one colour per distinct waypoint.
        let mut labels_seen: Vec<&str> = Vec::new();
        for stage in &controller.stages {
            if controller.safety || labels_seen.contains(&stage.label.as_str()) {
                continue;
            }
            let colour = WAYPOINT_COLOURS[labels_seen.len() % WAYPOINT_COLOURS.len()];
            labels_seen.push(&stage.label);
            let target: Vec<_> = cells.iter().filter(|c| stage.target[c.id.index()]).collect();
            let (mins, sizes): (Vec<_>, Vec<_>) = target.iter().map(|c| box_min_size(&c.bounds())).unzip();
            let slug: String =
                stage.label.chars().map(|ch| if ch.is_ascii_alphanumeric() { ch } else { '_' }).collect();
            let region_colour = Color::from_rgb(colour.0, colour.1, colour.2);
            rec.log_static(
                format!("state_space/plane/waypoints/{slug}"),
                &Boxes2D::from_mins_and_sizes(mins, sizes)
                    .with_colors([region_colour])
                    .with_radii([thin * 1.5])
                    .with_draw_order(3.0),
            )
            .map_err(err)?;
            // One label per waypoint, centred in x1 over its target cells and three quarters up
            // in x2, clear of the cell-id labels at q (a batch label on the boxes would sit
            // beside one of them).
            let n_target = target.len().max(1) as f64;
            let x1 = target.iter().map(|c| c.centre()[0]).sum::<f64>() / n_target;
            let x2 = |v: &[f64]| v.get(1).copied().unwrap_or(0.0);
            let bottom = target.iter().map(|c| x2(&c.lo)).fold(f64::INFINITY, f64::min);
            let top = target.iter().map(|c| x2(&c.hi)).fold(f64::NEG_INFINITY, f64::max);
            let x2 = if top >= bottom { bottom + 0.75 * (top - bottom) } else { 0.0 };
            rec.log_static(
                format!("state_space/plane/waypoints/{slug}/label"),
                &Points2D::new([[x1 as f32, x2 as f32]])
                    .with_colors([region_colour])
                    .with_radii([thin])
                    .with_labels([stage.label.clone()])
                    .with_show_labels(true)
                    .with_draw_order(30.0),
            )
            .map_err(err)?;
        }
        // Cells with no controller in any mode.
        let losing: Vec<_> = cells
            .iter()
            .filter(|c| controller.stages.iter().all(|s| s.value[c.id.index()].is_none()))
            .collect();
        let (mins, sizes): (Vec<_>, Vec<_>) = losing.iter().map(|c| box_min_size(&c.bounds())).unzip();
        rec.log_static(
            "state_space/plane/no_controller",
            &Boxes2D::from_mins_and_sizes(mins, sizes)
                .with_colors([Color::from_unmultiplied_rgba(220, 50, 50, 160)])
                .with_radii([thin])
                .with_draw_order(1.5),
        )
        .map_err(err)?;
    } else {
        notes.push(format!(
            "the partition has {n_cells} cells, more than {}: cells, targets and domains are not drawn box by box; only outlines, the trajectory and the abstraction at the current cell are shown",
            input.max_cells_drawn
        ));
    }

    let mut transitions_drawn = 0;
    if draw_cells && input.abstraction.n_transitions() <= MAX_TRANSITIONS_DRAWN {
        let (mut origins, mut vectors) = (Vec::new(), Vec::new());
        for cell in partition.cell_ids() {
            let from = p2(&partition.cell(cell).q);
            let mut succs: Vec<CellId> = (0..input.abstraction.n_inputs() as u32)
                .flat_map(|u| input.abstraction.post(cell, crate::abstraction::InputId(u)).iter().copied())
                .collect();
            succs.sort_unstable();
            succs.dedup();
            for s in succs.into_iter().filter(|s| *s != cell) {
                let to = p2(&partition.cell(s).q);
                origins.push(from);
                vectors.push([to[0] - from[0], to[1] - from[1]]);
            }
        }
        transitions_drawn = origins.len();
        rec.log_static(
            "state_space/plane/transition_graph",
            &Arrows2D::from_vectors(vectors)
                .with_origins(origins)
                .with_colors([Color::from_unmultiplied_rgba(150, 150, 255, 60)])
                .with_radii([0.002]),
        )
        .map_err(err)?;
    } else {
        notes.push(format!(
            "the static transition graph is drawn only up to {MAX_TRANSITIONS_DRAWN} transitions (this abstraction has {}); the successors of the current cell are shown at every step",
            input.abstraction.n_transitions()
        ));
    }
    rec.log_static("legend", &TextDocument::from_markdown(legend(input, &notes))).map_err(err)?;

    // Per sampling instant: mode domain (on mode changes), current cell, reach box, successors,
    // trajectory, events.
    let mut rk4 = Rk4::new(partition.dim());
    let mut path_points: Vec<[f32; 2]> = Vec::new();
    let trajectory_stride = trace.steps.len().div_ceil(MAX_TRAJECTORY_UPDATES).max(1);
    // The concrete path at physics resolution, thinned to about PATH_POINTS_PER_PERIOD points per
    // sampling period, so the line shows how the state moves between sampling instants.
    let per_period = (trace.samples.len() / trace.steps.len().max(1)).max(1);
    let thin_every = (per_period / PATH_POINTS_PER_PERIOD).max(1);
    let mut fine_path: Vec<[f32; 2]> = Vec::new();
    let mut fine_cursor = 0usize;
    let mut last_mode = None;
    let max_value: Vec<u32> =
        controller.stages.iter().map(|s| s.value.iter().flatten().copied().max().unwrap_or(0)).collect();
    for step in &trace.steps {
        rec.set_time_sequence("step", step.k as i64);
        rec.set_duration_secs("sim_time", step.t_secs);
        if draw_cells && last_mode != Some(step.mode) && step.mode < controller.n_modes() {
            let stage = &controller.stages[step.mode];
            let max = max_value[step.mode];
            log_raster(
                &rec,
                "state_space/plane/controller",
                partition,
                &|c| stage.value[c.index()].map(|v| value_colour(v, max, 110)),
                false,
            )
            .map_err(err)?;
            last_mode = Some(step.mode);
        }
        path_points.push(p2(&step.x));
        while fine_cursor < trace.samples.len() && trace.samples[fine_cursor].t_secs <= step.t_secs + 1e-9 {
            if fine_cursor % thin_every == thin_every - 1 {
                fine_path.push(p2(&trace.samples[fine_cursor].x));
            }
            fine_cursor += 1;
        }
        if fine_path.is_empty() {
            fine_path.push(p2(&step.x));
        }
        // The growing line is re-sent whole, so long runs send it at most MAX_TRAJECTORY_UPDATES
        // times (and always at the last instant) to keep the recording linear in the run.
        let last = step.k + 1 == trace.steps.len();
        if step.k % trajectory_stride == 0 || last {
            let mut line = fine_path.clone();
            line.push(p2(&step.x));
            rec.log(
                "state_space/plane/trajectory",
                &LineStrips2D::new([line])
                    .with_colors([Color::WHITE])
                    .with_radii([0.004])
                    .with_draw_order(20.0),
            )
            .map_err(err)?;
            rec.log(
                "state_space/plane/samples",
                &Points2D::new(path_points.clone())
                    .with_colors([Color::WHITE])
                    .with_radii([0.008])
                    .with_draw_order(21.0),
            )
            .map_err(err)?;
        }
        match step.cell {
            Some(cell) => {
                let c = partition.cell(cell);
                let (min, size) = box_min_size(&c.bounds());
                rec.log(
                    "state_space/plane/current_cell",
                    &Boxes2D::from_mins_and_sizes([min], [size])
                        .with_colors([Color::from_rgb(255, 230, 0)])
                        .with_radii([0.006])
                        .with_labels([cell.0.to_string()])
                        .with_draw_order(15.0),
                )
                .map_err(err)?;
                if let Some(input_id) = step.input {
                    let reach = input.over.reach_box(&c, input_id, &mut rk4)?;
                    let (min, size) = box_min_size(&reach);
                    rec.log(
                        "state_space/plane/reach_box",
                        &Boxes2D::from_mins_and_sizes([min], [size])
                            .with_colors([Color::from_rgb(255, 140, 0)])
                            .with_radii([0.005])
                            .with_draw_order(16.0),
                    )
                    .map_err(err)?;
                    let succ = input.abstraction.post(cell, input_id);
                    let (mins, sizes): (Vec<_>, Vec<_>) =
                        succ.iter().map(|s| box_min_size(&partition.cell(*s).bounds())).unzip();
                    rec.log(
                        "state_space/plane/successors",
                        &Boxes2D::from_mins_and_sizes(mins, sizes)
                            .with_colors([Color::from_rgb(255, 0, 255)])
                            .with_radii([0.003])
                            .with_draw_order(14.0),
                    )
                    .map_err(err)?;
                } else {
                    rec.log("state_space/plane/reach_box", &rerun::Clear::flat()).map_err(err)?;
                    rec.log("state_space/plane/successors", &rerun::Clear::flat()).map_err(err)?;
                }
            }
            None => {
                for e in [
                    "state_space/plane/current_cell",
                    "state_space/plane/reach_box",
                    "state_space/plane/successors",
                ] {
                    rec.log(e, &rerun::Clear::flat()).map_err(err)?;
                }
            }
        }
    }
    for event in &trace.events {
        rec.set_time_sequence("step", event.step as i64);
        rec.set_duration_secs("sim_time", event.t_secs);
        let (level, text) = match &event.kind {
            EventKind::WaypointReached { mode, waypoint } => {
                (TextLogLevel::INFO, format!("waypoint {} reached (mode {mode})", waypoint))
            }
            EventKind::ModeChange { from, to } => {
                let label = controller.stages.get(*to).map_or("-", |s| s.label.as_str());
                (TextLogLevel::DEBUG, format!("mode {from} -> {to}: next waypoint {label}"))
            }
            EventKind::SpecMet => (TextLogLevel::INFO, "specification met".to_string()),
            EventKind::LeftWinningDomain => {
                (TextLogLevel::ERROR, "left the controller's winning domain".to_string())
            }
            EventKind::LeftStateSet => (TextLogLevel::ERROR, "left the state set X".to_string()),
            EventKind::Diverged => (TextLogLevel::ERROR, "the simulation diverged".to_string()),
            EventKind::Stopped { outcome } => {
                (TextLogLevel::INFO, format!("run stopped: {}", outcome.name()))
            }
        };
        rec.log("events", &TextLog::new(format!("t = {:.2} s: {text}", event.t_secs)).with_level(level))
            .map_err(err)?;
    }
    for note in &notes {
        rec.set_time_sequence("step", 0);
        rec.set_duration_secs("sim_time", 0.0);
        rec.log("events", &TextLog::new(format!("note: {note}")).with_level(TextLogLevel::WARN))
            .map_err(err)?;
    }

    // Step-rate signals as columns on both time lines.
    let steps_k: Vec<i64> = trace.steps.iter().map(|s| s.k as i64).collect();
    let steps_t: Vec<f64> = trace.steps.iter().map(|s| s.t_secs).collect();
    let step_columns = || {
        [
            TimeColumn::new_sequence("step", steps_k.clone()),
            TimeColumn::new_duration_secs("sim_time", steps_t.clone()),
        ]
    };
    let series = |name: &str, colour: (u8, u8, u8)| {
        SeriesLines::new()
            .with_colors([Color::from_rgb(colour.0, colour.1, colour.2)])
            .with_names([name.to_string()])
            .with_widths([2.0])
    };
    rec.log_static("signals/controller/mode", &series("mode", (200, 200, 255))).map_err(err)?;
    rec.log_static("signals/controller/steps_to_go", &series("worst-case steps-to-go", (120, 220, 120)))
        .map_err(err)?;
    let modes: Vec<f64> = trace.steps.iter().map(|s| s.mode as f64).collect();
    rec.send_columns(
        "signals/controller/mode",
        step_columns(),
        Scalars::new(modes).columns_of_unit_batches().map_err(|e| rerun_error(path, e))?,
    )
    .map_err(err)?;
    let valued: Vec<(i64, f64, f64)> = trace
        .steps
        .iter()
        .filter_map(|s| s.steps_to_go.map(|v| (s.k as i64, s.t_secs, f64::from(v))))
        .collect();
    rec.send_columns(
        "signals/controller/steps_to_go",
        [
            TimeColumn::new_sequence("step", valued.iter().map(|v| v.0).collect::<Vec<_>>()),
            TimeColumn::new_duration_secs("sim_time", valued.iter().map(|v| v.1).collect::<Vec<_>>()),
        ],
        Scalars::new(valued.iter().map(|v| v.2).collect::<Vec<_>>())
            .columns_of_unit_batches()
            .map_err(|e| rerun_error(path, e))?,
    )
    .map_err(err)?;

    // Physics-rate data: the arm, the state and the inputs on `sim_time`. The row at t = 0 takes
    // the inputs of the first physics step.
    let rows: Vec<PhysicsRow> = trace
        .steps
        .first()
        .map(|s| PhysicsRow::initial(&s.x, trace.samples.first()))
        .into_iter()
        .chain(trace.samples.iter().map(PhysicsRow::of))
        .collect();
    let times: Vec<f64> = rows.iter().map(|r| r.t_secs).collect();
    let sim_column = || [TimeColumn::new_duration_secs("sim_time", times.clone())];
    let scalar_column =
        |values: Vec<f64>| Scalars::new(values).columns_of_unit_batches().map_err(|e| rerun_error(path, e));
    let column = |f: fn(&PhysicsRow) -> f64| rows.iter().map(f).collect::<Vec<f64>>();
    let signals = [
        ("signals/state/theta", "theta (rad)", (255, 160, 0), column(|r| r.x1)),
        ("signals/state/omega", "theta' (rad/s)", (0, 180, 255), column(|r| r.x2)),
        ("signals/input/commanded", "commanded u", (255, 60, 200), column(|r| r.u_commanded)),
        (
            "signals/input/applied",
            "applied u (after the delay line)",
            (120, 255, 120),
            column(|r| r.u_applied),
        ),
        (
            "signals/input/delayed_term",
            "delayed term alpha x2(t - Theta)",
            (200, 200, 200),
            column(|r| r.delayed_term),
        ),
    ];
    for (entity, name, colour, values) in signals {
        rec.log_static(entity, &series(name, colour)).map_err(err)?;
        rec.send_columns(entity, sim_column(), scalar_column(values)?).map_err(err)?;
    }
    // Columns need one value per row, so the constant styling is logged once, statically.
    rec.log_static(
        "state_space/plane/state",
        &Points2D::update_fields().with_colors([Color::from_rgb(255, 40, 40)]).with_radii([0.012]),
    )
    .map_err(err)?;
    let state_points: Vec<[f32; 2]> = rows.iter().map(|r| [r.x1 as f32, r.x2 as f32]).collect();
    rec.send_columns(
        "state_space/plane/state",
        sim_column(),
        Points2D::new(state_points).columns_of_unit_batches().map_err(|e| rerun_error(path, e))?,
    )
    .map_err(err)?;

    // The arm: y points down in the view, so the link hangs at (L sin theta, L cos theta).
    let l = input.arm_length_m as f32;
    rec.log_static(
        "arm/base",
        &LineStrips2D::new([[[-0.3 * l, 0.0], [0.3 * l, 0.0]]])
            .with_colors([Color::from_rgb(150, 150, 150)])
            .with_radii([0.02 * l]),
    )
    .map_err(err)?;
    rec.log_static(
        "arm/frame",
        &LineStrips2D::new([[
            [-1.2 * l, -1.2 * l],
            [1.2 * l, -1.2 * l],
            [1.2 * l, 1.2 * l],
            [-1.2 * l, 1.2 * l],
            [-1.2 * l, -1.2 * l],
        ]])
        .with_colors([Color::from_rgb(50, 50, 50)])
        .with_radii([0.003 * l]),
    )
    .map_err(err)?;
    rec.log_static(
        "arm/pivot",
        &Points2D::new([[0.0f32, 0.0]]).with_radii([0.04 * l]).with_colors([Color::WHITE]),
    )
    .map_err(err)?;
    rec.log_static(
        "arm/link",
        &LineStrips2D::update_fields().with_colors([Color::from_rgb(220, 220, 220)]).with_radii([0.02 * l]),
    )
    .map_err(err)?;
    rec.log_static("arm/torque", &Arrows2D::update_fields().with_colors([Color::from_rgb(255, 60, 200)]))
        .map_err(err)?;
    let tips: Vec<[f32; 2]> =
        rows.iter().map(|r| [l * (r.x1.sin() as f32), l * (r.x1.cos() as f32)]).collect();
    let links: Vec<Vec<[f32; 2]>> = tips.iter().map(|t| vec![[0.0, 0.0], *t]).collect();
    rec.send_columns(
        "arm/link",
        sim_column(),
        LineStrips2D::new(links).columns_of_unit_batches().map_err(|e| rerun_error(path, e))?,
    )
    .map_err(err)?;
    // The applied torque (per unit inertia) as an arrow at the tip, perpendicular to the link,
    // pointing where it accelerates theta.
    let torques: Vec<[f32; 2]> = rows
        .iter()
        .map(|r| {
            let (c, sn, u) = (r.x1.cos() as f32, r.x1.sin() as f32, r.u_applied as f32);
            [0.15 * l * u * c, -0.15 * l * u * sn]
        })
        .collect();
    rec.send_columns(
        "arm/torque",
        sim_column(),
        Arrows2D::from_vectors(torques)
            .with_origins(tips)
            .columns_of_unit_batches()
            .map_err(|e| rerun_error(path, e))?,
    )
    .map_err(err)?;

    rec.flush_blocking().map_err(|e| rerun_error(path, e))?;
    drop(rec);
    Ok(RecordStats { path: path.to_path_buf(), bytes: 0, write_secs: 0.0, cells_drawn, transitions_drawn })
}
