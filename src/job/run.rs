//! The main job: abstraction, synthesis, a closed-loop run on the chosen plant, and a Rerun
//! recording of it, with the figures `run` reports.

use std::path::{Path, PathBuf};

use serde_json::{Value, json};

use crate::error::{Error, Result};
use crate::job::summary;
use crate::job::synthesize::{
    GuaranteeOnPlant, Synthesized, guarantee_on_plant, synthesize, with_controller,
};
use crate::model::Dynamics;
use crate::plant::PlantKind;
use crate::record::{RecordStats, RecordingInput};
use crate::sim::{Loop, SimParams, Trace};
use crate::world::World;

/// The built-in default world of `run`, identical to `worlds/arm-log-fine-time-delay.toml`: the
/// delayed arm driven by a delay-aware controller.
pub const DEFAULT_WORLD: &str = include_str!("../../worlds/arm-log-fine-time-delay.toml");
/// The path that names the built-in default world.
pub const DEFAULT_WORLD_PATH: &str = "worlds/arm-log-fine-time-delay.toml";

/// At most this many sampling instants and physics steps of an interrupted run are kept for its
/// recording (thinned evenly, the first and the last kept), so that it is written in a fraction
/// of a second and the run stops promptly; the reported counts stay exact.
pub const INTERRUPTED_RECORDED: (usize, usize) = (2_000, 20_000);

/// Where `run` writes its recording.
#[derive(Debug, Clone, PartialEq)]
pub enum Recording {
    /// `recordings/<world>-<plant>.rrd` (the folder is created if missing).
    Default,
    /// A path the user chose.
    To(PathBuf),
    /// No recording.
    Off,
}

/// A finished run.
pub struct RunReport<'w> {
    /// The abstraction and the controller.
    pub synthesized: Synthesized<'w>,
    /// The plant that ran.
    pub plant: PlantKind,
    /// The closed loop's trace.
    pub trace: Trace,
    /// The recording, if one was written.
    pub recorded: Option<RecordStats>,
    /// Waypoint visits.
    pub waypoints_reached: usize,
    /// The largest |u_applied - u_commanded| over the physics steps.
    pub max_input_difference: f64,
    /// Whether the guarantee carries over to the plant.
    pub guarantee: GuaranteeOnPlant,
    /// The exported controller that ran, if it was read instead of synthesized.
    pub controller_file: Option<PathBuf>,
    /// The recording a stop request abandoned while it was being written (its temporary file was
    /// removed; nothing is at this path).
    pub recording_removed: Option<PathBuf>,
}

impl RunReport<'_> {
    /// Whether a stop request cut the job short: the closed loop (its trace ends with
    /// [`Outcome::Interrupted`](crate::sim::Outcome::Interrupted)) or the recording.
    pub fn interrupted(&self) -> bool {
        self.trace.outcome == crate::sim::Outcome::Interrupted || self.recording_removed.is_some()
    }
}

/// The recording's path, checked writable before any computation (an unwritable path fails
/// before work and leaves nothing behind).
fn record_path(world: &World, plant: PlantKind, recording: &Recording) -> Result<Option<PathBuf>> {
    let path = match recording {
        Recording::Off => return Ok(None),
        Recording::To(p) => p.clone(),
        Recording::Default => {
            let p = crate::record::default_path(&world.name, plant.name());
            if let Some(dir) = p.parent() {
                std::fs::create_dir_all(dir).map_err(|source| Error::Write { file: p.clone(), source })?;
            }
            p
        }
    };
    crate::output::check_writable(&path)?;
    Ok(Some(path))
}

/// How to run the main job.
#[derive(Debug, Clone, PartialEq)]
pub struct RunOptions<'a> {
    /// The plant.
    pub plant: PlantKind,
    /// Where the recording goes.
    pub recording: Recording,
    /// The recording's id (`None`: a random one).
    pub recording_id: Option<&'a str>,
    /// An exported controller to run instead of synthesizing one.
    pub controller: Option<&'a Path>,
}

/// Runs the main job on a world.
pub fn run<'w>(world: &'w World, plant: PlantKind, recording: &Recording) -> Result<RunReport<'w>> {
    run_with(world, &RunOptions { plant, recording: recording.clone(), recording_id: None, controller: None })
}

/// [`run`] with the recording's id (`None`: a random one).
pub fn run_named<'w>(
    world: &'w World,
    plant: PlantKind,
    recording: &Recording,
    recording_id: Option<&str>,
) -> Result<RunReport<'w>> {
    run_with(world, &RunOptions { plant, recording: recording.clone(), recording_id, controller: None })
}

/// Runs the main job with every option.
///
/// On a stop request ([`crate::interrupt`]): during the abstraction or the synthesis it returns
/// [`Error::Interrupted`] and writes nothing; during the closed loop the run ends with the trace
/// so far, whose recording is written whole; during the recording of a finished run the
/// recording is abandoned (`recording_removed`).
pub fn run_with<'w>(world: &'w World, options: &RunOptions<'_>) -> Result<RunReport<'w>> {
    let (plant, recording, recording_id) = (options.plant, &options.recording, options.recording_id);
    // A system without a Rapier model, or bad physical parameters, fail before the abstraction
    // is built.
    if plant == PlantKind::Rapier {
        world.rod()?;
    }
    let record_to = record_path(world, plant, recording)?;
    let synthesized = match options.controller {
        Some(file) => with_controller(world, file)?,
        None => synthesize(world)?,
    };
    let mut simulated = world.plant(plant)?;
    let parts = Loop {
        partition: &world.partition,
        state_set: &world.state_set,
        system: synthesized.system(),
        inputs: &world.inputs,
        controller: &synthesized.controller,
        tracking: synthesized.built.tracking(),
    };
    let params = SimParams::new(world.abstraction.tau_secs, world.simulation.horizon_secs);
    let mut trace = crate::sim::run(&parts, simulated.as_mut(), &params)?;
    if trace.outcome == crate::sim::Outcome::Interrupted {
        // A stop should be prompt: the recording of an interrupted run draws fewer instants.
        trace.thin(INTERRUPTED_RECORDED.0, INTERRUPTED_RECORDED.1);
    }
    let guarantee = guarantee_on_plant(world, &synthesized, plant);
    let mut recording_removed = None;
    let recorded = match &record_to {
        Some(path) => {
            let input = RecordingInput {
                world_name: &world.name,
                state_set: &world.state_set,
                over: &synthesized.built.over,
                system: synthesized.system(),
                transitions: synthesized.built.stats().transitions,
                controller: &synthesized.controller,
                sound_abstraction: world.is_sound(),
                soundness: crate::job::synthesize::soundness_label(world),
                time_delay: synthesized.built.time_delay(),
                delays: &world.delays,
                trace: &trace,
                arm_length_m: world.arm().is_ok().then(|| {
                    world.rod().map_or(1.0, |rod| if rod.upright { -rod.length_m } else { rod.length_m })
                }),
                state_names: world.system.state_names(),
                input_names: world.system.input_names(),
                max_cells_drawn: crate::record::MAX_CELLS_DRAWN,
                guarantee_on_plant: guarantee.reason,
                recording_id,
            };
            match crate::record::record(path, &input) {
                Ok(stats) => Some(stats),
                Err(Error::Interrupted { .. }) => {
                    recording_removed = Some(path.clone());
                    None
                }
                Err(e) => return Err(e),
            }
        }
        None => None,
    };
    let waypoints_reached = trace.waypoints_reached;
    let max_input_difference = trace.max_input_difference;
    Ok(RunReport {
        synthesized,
        plant,
        trace,
        recorded,
        waypoints_reached,
        max_input_difference,
        guarantee,
        controller_file: options.controller.map(Path::to_path_buf),
        recording_removed,
    })
}

/// `run --json`.
pub fn json(world: &World, report: &RunReport<'_>) -> Value {
    let s = &report.synthesized;
    let trace = &report.trace;
    let recorded = report.recorded.as_ref();
    json!({
        "world": world.name,
        "sound_abstraction": world.is_sound(),
        "abstraction": summary::abstraction(world, &s.built),
        "synthesis": summary::synthesis(world, s),
        "simulation": {
            "plant": trace.plant,
            "spec_met": trace.spec_met(),
            "completion_secs": trace.completion_secs,
            "steps": trace.n_steps.saturating_sub(1),
            "cells_visited": trace.cells_visited(),
            "waypoints_reached": report.waypoints_reached,
            "waypoints": s.controller.n_modes(),
            "cycles": trace.cycles,
            "outcome": trace.outcome.name(),
            "final_state": trace.steps.last().map(|st| st.x.clone()),
            "dt_secs": world.simulation.dt_secs,
            "delays": summary::delays(world),
            "guarantee_on_plant": report.guarantee.level,
            "max_input_difference": report.max_input_difference,
        },
        "interrupted": report.interrupted(),
        "controller_file": report.controller_file,
        "recording": recorded.map(|r| r.path.clone()),
        "recording_bytes": recorded.map(|r| r.bytes),
        "recording_secs": recorded.map(|r| r.write_secs),
        "recording_removed": report.recording_removed,
    })
}
