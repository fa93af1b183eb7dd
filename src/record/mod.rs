//! Rerun recordings of a finished run. This module is the only one that imports `rerun`; it
//! reads a finished [`Trace`] with the model that produced it, and never runs the simulation.
//!
//! It owns the file (written under a temporary name and renamed when complete, or removed when a
//! stop request abandons it between layers), the limits above
//! which a layer is summarised instead of drawn, and the order in which the layers are written.
//! It must not know what any layer draws: each layer's file owns its entity paths and labels,
//! and reports what it could not draw as a note, which the legend and the event log carry. The
//! state-space layers take their colours from `palette.rs`, the one palette that the legend
//! states. The layers, in the order they are written: `partition.rs`, `abstraction.rs`,
//! `controller.rs`, `trajectory.rs`, `delays.rs` (the state space), `legend.rs`, `events.rs`,
//! `signals.rs` and `arm.rs`. `blueprint.rs` lays out the views, `draw.rs` holds the geometry
//! the layers share (and places box labels, which Rerun 0.36.3 mirrors) and `physics.rs` the
//! physics-rate rows.
//!
//! Coordinates: the state-space view shows x1 (rad) to the right and x2 (rad/s) upwards (the
//! `state_space/plane` entity is mirrored, since Rerun's 2-D views point y down); the arm view shows the
//! physical link in metres with gravity pointing down.

mod abstraction;
mod arm;
mod blueprint;
mod controller;
mod delays;
mod draw;
mod events;
mod legend;
mod palette;
mod partition;
mod physics;
mod signals;
mod trajectory;

use std::path::{Path, PathBuf};
use std::time::Instant;

use rerun::{RecordingStream, RecordingStreamBuilder};

pub use blueprint::{Views, blueprint};
use physics::PhysicsRow;

use crate::abstraction::time_delay::TimeDelayModel;
use crate::abstraction::time_delay::state::StateId;
use crate::abstraction::{InputId, Overapproximation, TransitionSystem};
use crate::error::{Error, Result};
use crate::math::BoxN;
use crate::model::delays::Delays;
use crate::output::temporary_path;
use crate::sim::Trace;
use crate::synthesis::controller::{Controller, Values};

/// Above this many cells the partition and the controller's domains are not drawn box by box.
pub const MAX_CELLS_DRAWN: usize = 100_000;
/// Up to this many cells, boxes carry visible labels (id and q); above it labels show on hover.
pub const MAX_CELLS_LABELLED: usize = 100;
/// Up to this many transitions, the whole transition graph is drawn as a static layer.
pub const MAX_TRANSITIONS_DRAWN: usize = 5_000;
/// The growing trajectory is re-sent at most this many times per recording.
pub const MAX_TRAJECTORY_UPDATES: usize = 1_000;
/// The entity under which the state plane is drawn (x2 mirrored to point up).
pub const PLANE: &str = "state_space/plane";

/// What a recording is made from.
pub struct RecordingInput<'a> {
    /// The world's name.
    pub world_name: &'a str,
    /// The state set X.
    pub state_set: &'a BoxN,
    /// The one-step over-approximation (for the reach boxes shown at each step).
    pub over: &'a Overapproximation<'a>,
    /// The transition store the controller was synthesized on (over cells, or over the states
    /// of `time_delay`).
    pub system: &'a dyn TransitionSystem,
    /// Its number of transitions.
    pub transitions: usize,
    /// The time-delay model, when the controller was synthesized on one.
    pub time_delay: Option<&'a TimeDelayModel>,
    /// The delays of the world that ran: the signals show the applied input and the delayed
    /// term only where the world has them.
    pub delays: &'a Delays,
    /// The controller.
    pub controller: &'a Controller,
    /// Whether the abstraction is sound by construction.
    pub sound_abstraction: bool,
    /// What its soundness rests on, in words (validated integration or the RK4 margin).
    pub soundness: &'a str,
    /// The finished run.
    pub trace: &'a Trace,
    /// Length of the drawn link, m (the Rapier arm's derived length, or 1 for the ODE plant);
    /// negative when the rod stands up from the pivot at angle 0 (the inverted arm, `m < 0`);
    /// `None` for a system that is not the arm (no arm view; its signals carry its names).
    pub arm_length_m: Option<f64>,
    /// The state components' names (`Dynamics::state_names`).
    pub state_names: Vec<String>,
    /// The input components' names (`Dynamics::input_names`).
    pub input_names: Vec<String>,
    /// Above this many cells the partition is not drawn box by box (normally [`MAX_CELLS_DRAWN`]).
    pub max_cells_drawn: usize,
    /// Whether the controller's guarantee carries over to the plant that ran, in words.
    pub guarantee_on_plant: &'a str,
    /// The recording id (`compare` names each variant's recording after it, so that the viewer
    /// opens them side by side under one application id); a random one if `None`.
    pub recording_id: Option<&'a str>,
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

/// Why a layer could not be drawn. Layers do not know the recording's path; `write` adds it.
enum LayerError {
    /// Rerun failed to serialise or log (the message of its error).
    Rerun(String),
    /// The model failed (a reach box could not be computed).
    Model(Error),
}

/// What a layer returns.
type Logged<T = ()> = std::result::Result<T, LayerError>;

impl LayerError {
    /// The crate's error, naming the recording's file.
    fn at(self, path: &Path) -> Error {
        match self {
            LayerError::Rerun(message) => Error::Record { file: path.to_path_buf(), message },
            LayerError::Model(e) => e,
        }
    }
}

impl From<rerun::RecordingStreamError> for LayerError {
    fn from(e: rerun::RecordingStreamError) -> Self {
        LayerError::Rerun(e.to_string())
    }
}

impl From<rerun::SerializationError> for LayerError {
    fn from(e: rerun::SerializationError) -> Self {
        LayerError::Rerun(e.to_string())
    }
}

impl From<Error> for LayerError {
    fn from(e: Error) -> Self {
        LayerError::Model(e)
    }
}

impl RecordingInput<'_> {
    /// Whether the partition is small enough to draw box by box (its cells, the controller's
    /// domains and the transition graph all depend on it).
    fn draws_cells(&self) -> bool {
        self.over.partition().n_cells() <= self.max_cells_drawn
    }

    /// Whether the controller's state holds inputs sent but not yet applied (the signals then
    /// have a view of their own for them).
    fn has_pending_inputs(&self) -> bool {
        self.time_delay.is_some_and(|m| m.steps().n_pending > 0)
    }

    /// The views the blueprint lays out for this run: the arm's titles and its arm view, or
    /// the system's component names.
    fn views(&self) -> Views {
        let name = |i: usize| self.state_names.get(i).cloned().unwrap_or_else(|| format!("x{}", i + 1));
        match self.arm_length_m {
            Some(_) => Views::arm(self.has_pending_inputs()),
            None => Views {
                state_plane: match self.state_names.len() {
                    1 => format!("State space ({} →, drawn on a band)", name(0)),
                    _ => format!("State space ({} →, {} ↑)", name(0), name(1)),
                },
                state_signals: format!("State ({})", self.state_names.join(", ")),
                input_signals: format!("Inputs ({})", self.input_names.join(", ")),
                pending_inputs: self.has_pending_inputs(),
                arm: false,
            },
        }
    }

    /// A stage's steps-to-go per cell: the node's value for the delay-free model; for a
    /// time-delay model the least over the states whose newest knot lies in the cell (the cell is
    /// winning for some history).
    fn cell_values(&self, value: &Values) -> Vec<Option<u32>> {
        let Some(model) = self.time_delay else { return value.to_vec() };
        let mut per_cell = vec![None; self.over.partition().n_cells()];
        for (s, v) in value.iter().enumerate() {
            let cell = model.newest(StateId(s as u32)).index();
            if let Some(v) = v {
                per_cell[cell] = Some(per_cell[cell].map_or(v, |w: u32| w.min(v)));
            }
        }
        per_cell
    }

    /// The cells the abstraction lists as successors of a node under an input (the newest cells
    /// of a time-delay model's successor states), ascending.
    fn successor_cells(
        &self,
        node: crate::space::grid::CellId,
        input: InputId,
    ) -> Vec<crate::space::grid::CellId> {
        let post = self.system.successors(node, input);
        let Some(model) = self.time_delay else { return post };
        let mut cells: Vec<_> = post.iter().map(|n| model.newest(StateId::of_node(*n))).collect();
        cells.sort_unstable();
        cells.dedup();
        cells
    }
}

/// The default recording path for a world and plant: `recordings/<world>-<plant>.rrd`.
pub fn default_path(world_name: &str, plant: &str) -> PathBuf {
    PathBuf::from("recordings").join(format!("{world_name}-{plant}.rrd"))
}

/// The stage an abandoned recording names.
const STAGE: &str = "the recording";

/// Writes the recording to a temporary file beside `path` and renames it into place when complete.
///
/// A stop request ([`crate::interrupt`], polled between layers and once the file is flushed)
/// abandons it with
/// [`Error::Interrupted`] and removes the temporary file, so that `path` is a complete recording
/// or untouched. The recording of an interrupted run (its trace ends with
/// [`Outcome::Interrupted`](crate::sim::Outcome::Interrupted)) is still written: only a second
/// request (since the start or [`crate::interrupt::reset`]) abandons it.
pub fn record(path: &Path, input: &RecordingInput<'_>) -> Result<RecordStats> {
    let start = Instant::now();
    // The first request interrupted the run; a second one, even if it came before the
    // recording started, abandons its recording.
    let seen = match input.trace.outcome {
        crate::sim::Outcome::Interrupted => 1,
        _ => 0,
    };
    let tmp = temporary_path(path);
    let result = write(&tmp, input, seen);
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

/// Writes the recording to `path`, abandoning it on a stop request beyond the `seen` first ones;
/// `record` fills in the size and the time.
fn write(path: &Path, input: &RecordingInput<'_>, seen: u32) -> Result<RecordStats> {
    let mut builder = RecordingStreamBuilder::new("symbench").with_blueprint(blueprint(&input.views()));
    if let Some(id) = input.recording_id {
        builder = builder.recording_id(id);
    }
    let rec = builder.save(path).map_err(|e| rerun_error(path, e))?;
    rec.set_log_time_enabled(false);
    let (cells_drawn, transitions_drawn) = match log_layers(&rec, input, seen) {
        Ok(drawn) => drawn,
        Err(e) => {
            // Close the file before `record` removes it, so that nothing writes to it afterwards.
            let _ = rec.flush_blocking();
            drop(rec);
            return Err(e.at(path));
        }
    };
    rec.flush_blocking().map_err(|e| rerun_error(path, e))?;
    drop(rec);
    // Encoding and writing take most of the time, after the last layer: a request then counts too.
    crate::interrupt::check_since(seen, STAGE)?;
    Ok(RecordStats { path: path.to_path_buf(), bytes: 0, write_secs: 0.0, cells_drawn, transitions_drawn })
}

/// Every layer, once, each after a poll of the stop request; returns the cells and the
/// transitions drawn. The legend and the events come after the layers whose notes they carry.
fn log_layers(rec: &RecordingStream, input: &RecordingInput<'_>, seen: u32) -> Logged<(usize, usize)> {
    let stop = || crate::interrupt::check_since(seen, STAGE).map_err(LayerError::Model);
    let mut notes = Vec::new();
    let rows = PhysicsRow::of_trace(input.trace);
    stop()?;
    let cells_drawn = partition::log(rec, input, &mut notes)?;
    stop()?;
    let transitions_drawn = abstraction::log(rec, input, &mut notes)?;
    stop()?;
    controller::log(rec, input)?;
    stop()?;
    trajectory::log(rec, input.trace, &rows)?;
    stop()?;
    delays::log(rec, input)?;
    stop()?;
    legend::log(rec, input, &notes)?;
    stop()?;
    events::log(rec, input, &notes)?;
    stop()?;
    signals::log(rec, input, &rows)?;
    stop()?;
    if let Some(length_m) = input.arm_length_m {
        arm::log(rec, &rows, length_m)?;
        stop()?;
    }
    Ok((cells_drawn, transitions_drawn))
}
