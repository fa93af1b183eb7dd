//! Recordings read back with the `re_log_encoding` decoder of the pinned Rerun version: the
//! partition, the trajectory, the arm on `sim_time`, the events and the blueprint are there.

mod common;

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use common::*;
use rerun::log::{Chunk, LogMsg};

/// What a recording holds, counted per entity.
#[derive(Debug, Default)]
struct Contents {
    rows: BTreeMap<String, usize>,
    on_sim_time: BTreeSet<String>,
    on_step: BTreeSet<String>,
    /// Instances in the last row of each entity (its latest batch).
    last_batch: BTreeMap<String, usize>,
    /// Boxes per entity (all rows).
    boxes: BTreeMap<String, usize>,
    /// Box labels per entity (all rows).
    labels: BTreeMap<String, Vec<String>>,
    /// Point labels per entity (all rows).
    point_labels: BTreeMap<String, Vec<String>>,
    text_rows: Vec<String>,
    blueprint_entities: BTreeSet<String>,
    blueprint_activated: bool,
}

fn read(path: &Path) -> Contents {
    let file = std::fs::File::open(path).expect("recording exists");
    let messages = re_log_encoding::DecoderApp::decode_lazy(std::io::BufReader::new(file))
        .collect::<Result<Vec<LogMsg>, _>>()
        .expect("the recording decodes");
    let half_sizes = rerun::Boxes2D::descriptor_half_sizes().component;
    let positions = rerun::Points2D::descriptor_positions().component;
    let text = rerun::TextLog::descriptor_text().component;
    let box_labels = rerun::Boxes2D::descriptor_labels().component;
    let point_labels = rerun::Points2D::descriptor_labels().component;
    let document = rerun::TextDocument::descriptor_text().component;
    let mut c = Contents::default();
    for message in messages {
        match message {
            LogMsg::ArrowMsg(store, arrow) => {
                let chunk = Chunk::from_arrow_msg(&arrow).expect("chunk");
                let entity = chunk.entity_path().to_string();
                if store.kind() == rerun::StoreKind::Blueprint {
                    c.blueprint_entities.insert(entity);
                    continue;
                }
                *c.rows.entry(entity.clone()).or_default() += chunk.num_rows();
                for timeline in chunk.timelines().keys() {
                    if *timeline == "sim_time" {
                        c.on_sim_time.insert(entity.clone());
                    }
                    if *timeline == "step" {
                        c.on_step.insert(entity.clone());
                    }
                }
                let n_boxes = chunk
                    .iter_component::<rerun::components::HalfSize2D>(half_sizes)
                    .map(|b| b.len())
                    .sum::<usize>();
                if n_boxes > 0 {
                    *c.boxes.entry(entity.clone()).or_default() += n_boxes;
                }
                for batch in chunk.iter_component::<rerun::components::Text>(box_labels) {
                    c.labels
                        .entry(entity.clone())
                        .or_default()
                        .extend(batch.iter().map(|t| t.as_str().to_owned()));
                }
                for batch in chunk.iter_component::<rerun::components::Text>(point_labels) {
                    c.point_labels
                        .entry(entity.clone())
                        .or_default()
                        .extend(batch.iter().map(|t| t.as_str().to_owned()));
                }
                if let Some(last) = chunk.iter_component::<rerun::components::Position2D>(positions).last() {
                    c.last_batch.insert(entity.clone(), last.len());
                }
                for descriptor in [text, document] {
                    for batch in chunk.iter_component::<rerun::components::Text>(descriptor) {
                        c.text_rows.extend(batch.iter().map(|t| t.as_str().to_owned()));
                    }
                }
            }
            LogMsg::BlueprintActivationCommand(cmd) => c.blueprint_activated |= cmd.make_active,
            LogMsg::SetStoreInfo(_) => {}
        }
    }
    c
}

/// One row of an entity as drawn in the state plane: its instant on `step` (`None` when static),
/// its boxes (centre, half size), points, strips, labels and whether labels are shown.
#[derive(Debug, Default)]
struct Drawn {
    step: Option<i64>,
    boxes: Vec<([f32; 2], [f32; 2])>,
    points: Vec<[f32; 2]>,
    strips: Vec<Vec<[f32; 2]>>,
    labels: Vec<String>,
    show_labels: Option<bool>,
}

impl Drawn {
    /// Whether `p` lies on what this row draws: inside one of its boxes, or inside the bounding
    /// box of its strips (`slack` around either, for a label at an edge).
    fn holds(&self, p: [f32; 2], slack: f32) -> bool {
        let inside =
            |lo: [f32; 2], hi: [f32; 2]| (0..2).all(|i| p[i] >= lo[i] - slack && p[i] <= hi[i] + slack);
        let in_box =
            self.boxes.iter().any(|(c, h)| inside([c[0] - h[0], c[1] - h[1]], [c[0] + h[0], c[1] + h[1]]));
        let corners = self.strips.iter().flatten();
        let lo = corners.clone().fold([f32::INFINITY; 2], |m, q| [m[0].min(q[0]), m[1].min(q[1])]);
        let hi = corners.fold([f32::NEG_INFINITY; 2], |m, q| [m[0].max(q[0]), m[1].max(q[1])]);
        in_box || inside(lo, hi)
    }
}

/// The state plane's geometry and labels, row by row, per entity.
fn read_geometry(path: &Path) -> BTreeMap<String, Vec<Drawn>> {
    use rerun::components::{HalfSize2D, LineStrip2D, Position2D, ShowLabels, Text};
    let file = std::fs::File::open(path).expect("recording exists");
    let mut by_row: BTreeMap<(String, rerun::log::RowId), Drawn> = BTreeMap::new();
    for message in re_log_encoding::DecoderApp::decode_lazy(std::io::BufReader::new(file)) {
        let LogMsg::ArrowMsg(store, arrow) = message.expect("decodes") else { continue };
        let chunk = Chunk::from_arrow_msg(&arrow).expect("chunk");
        let entity = chunk.entity_path().to_string();
        if store.kind() == rerun::StoreKind::Blueprint || !entity.starts_with("/state_space/plane") {
            continue;
        }
        let step = (!chunk.is_static()).then_some(());
        let row = |component: rerun::ComponentIdentifier| {
            let rows: Vec<_> = chunk.iter_component_indices("step".into(), component).collect();
            rows.into_iter().map(|(t, id)| (step.map(|_| t.as_i64()), id)).collect::<Vec<_>>()
        };
        macro_rules! each {
            ($descriptor:expr, $ty:ty, |$d:ident, $batch:ident| $body:expr) => {{
                let component = $descriptor.component;
                for ((t, id), $batch) in
                    row(component).into_iter().zip(chunk.iter_component::<$ty>(component))
                {
                    let $d = by_row.entry((entity.clone(), id)).or_default();
                    $d.step = t;
                    $body;
                }
            }};
        }
        each!(rerun::Boxes2D::descriptor_centers(), Position2D, |d, b| d
            .boxes
            .extend(b.iter().map(|c| (c.0.0, [0.0; 2]))));
        each!(
            rerun::Boxes2D::descriptor_half_sizes(),
            HalfSize2D,
            |d, b| for (i, h) in b.iter().enumerate() {
                if let Some(drawn) = d.boxes.get_mut(i) {
                    drawn.1 = h.0.0
                } else {
                    d.boxes.push(([0.0; 2], h.0.0))
                }
            }
        );
        each!(rerun::Points2D::descriptor_positions(), Position2D, |d, b| d
            .points
            .extend(b.iter().map(|p| p.0.0)));
        each!(rerun::LineStrips2D::descriptor_strips(), LineStrip2D, |d, b| d
            .strips
            .extend(b.iter().map(|s| s.0.iter().map(|v| v.0).collect())));
        for labels in [rerun::Boxes2D::descriptor_labels(), rerun::Points2D::descriptor_labels()] {
            each!(labels, Text, |d, b| d.labels.extend(b.iter().map(|t| t.as_str().to_owned())));
        }
        for show in [rerun::Boxes2D::descriptor_show_labels(), rerun::Points2D::descriptor_show_labels()] {
            each!(show, ShowLabels, |d, b| d.show_labels = b.first().map(|s| s.0.0));
        }
    }
    let mut drawn: BTreeMap<String, Vec<Drawn>> = BTreeMap::new();
    for ((entity, _), row) in by_row {
        drawn.entry(entity).or_default().push(row);
    }
    drawn
}

fn run_recorded(world_file: &Path, plant: &str, tag: &str) -> (serde_json::Value, std::path::PathBuf) {
    let path = temp_dir(tag).join("run.rrd");
    let out = symbench(&["run", arg(world_file), "--plant", plant, "--record", arg(&path), "--json"]);
    assert!(
        out.status.code() == Some(0) || out.status.code() == Some(1),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let j = json_of(&out);
    assert_eq!(j["recording"], serde_json::json!(path));
    assert_eq!(j["recording_bytes"].as_u64(), std::fs::metadata(&path).ok().map(|m| m.len()));
    (j, path)
}

#[test]
fn small_world_recording_has_every_layer() {
    let (j, path) = run_recorded(&world("paper-delay-free-plan.toml"), "ode", "plan");
    let c = read(&path);
    // One box per cell.
    assert_eq!(c.boxes["/state_space/plane/partition"], 25);
    // One trajectory point per sampling instant: the samples entity's last batch holds them all,
    // and it has one row per instant.
    let instants = j["simulation"]["steps"].as_u64().expect("steps") as usize + 1;
    assert_eq!(c.rows["/state_space/plane/samples"], instants);
    assert_eq!(c.last_batch["/state_space/plane/samples"], instants);
    assert!(c.on_step.contains("/state_space/plane/current_cell"));
    assert!(c.on_step.contains("/state_space/plane/reach_box"));
    assert!(c.on_step.contains("/state_space/plane/successors"));
    // The arm and the physics-rate signals move on sim_time.
    for entity in [
        "/arm/link",
        "/arm/torque",
        "/signals/state/theta",
        "/signals/input/commanded",
        "/state_space/plane/state",
    ] {
        assert!(c.on_sim_time.contains(entity), "{entity} not on sim_time");
        assert!(!c.on_step.contains(entity), "{entity} should not carry the step time line");
    }
    // A delay-free world has no delay line and no delayed term: their series would be a copy of
    // the commanded input and zeros (issue 28), and there are no pending inputs.
    for entity in ["/signals/input/applied", "/signals/input/delayed_term", "/signals/pending/1"] {
        assert!(!c.rows.contains_key(entity), "{entity} logged for a delay-free world");
    }
    // The last instant chooses no input; the previous one's reach box and successors stay.
    assert_eq!(c.rows["/state_space/plane/reach_box"], instants - 1);
    // 60 s at 1 ms: one arm row per physics step, the initial state, and the static styling row.
    assert_eq!(c.rows["/arm/link"], 60_000 + 1 + 1);
    // The 25-cell abstraction is small enough for the static transition graph (Figure 2).
    assert!(c.rows.contains_key("/state_space/plane/transition_graph"));
    // Events: one per waypoint reached, and the stop.
    let reached = j["simulation"]["waypoints_reached"].as_u64().expect("count") as usize;
    assert_eq!(c.text_rows.iter().filter(|t| t.contains("reached")).count(), reached);
    assert!(c.text_rows.iter().any(|t| t.contains("run stopped: horizon")), "{:?}", c.text_rows);
    // The blueprint travels with the recording.
    assert!(c.blueprint_activated);
    assert!(c.blueprint_entities.contains("/viewport"));
    assert!(c.blueprint_entities.contains("/time_panel"));
}

/// Zoom cells are drawn in their own layer, each refined grid cell's outline in another, and the
/// logarithmic layer holds only the grid cells that are not refined (issue 5: "zoom-refined cells
/// distinguishable from their log parents").
#[test]
fn zoom_cells_are_drawn_apart_from_their_log_parent() {
    let (_, path) = run_recorded(&world("paper-zoom-plan.toml"), "ode", "zoom");
    let c = read(&path);
    assert_eq!(c.boxes["/state_space/plane/partition"], 24);
    assert_eq!(c.boxes["/state_space/plane/zoom/cells"], 9);
    assert_eq!(c.boxes["/state_space/plane/zoom/parents"], 1);
    let zoom_labels = &c.labels["/state_space/plane/zoom/cells"];
    assert!(zoom_labels.iter().all(|l| l.contains("zoom cell of grid cell 12")), "{zoom_labels:?}");
    assert!(zoom_labels.iter().any(|l| l == "16: q = (0, 0), zoom cell of grid cell 12"), "{zoom_labels:?}");
    let parent = &c.labels["/state_space/plane/zoom/parents"];
    assert_eq!(parent, &vec!["grid cell 12: zoom, Lambda delta = 0.3, M = 1, 9 cells".to_string()]);
    assert!(!c.labels["/state_space/plane/partition"].iter().any(|l| l.starts_with("12: q = (0, 0)")));
    // The legend explains the layer and the numbering.
    assert!(c.text_rows.iter().any(|t| t.contains("zoom cells (eq. (13))")), "no legend line");
    // Without refinement there is no zoom layer.
    let (_, plain) = run_recorded(&world("paper-delay-free-plan.toml"), "ode", "plain");
    assert!(!read(&plain).boxes.contains_key("/state_space/plane/zoom/cells"));
}

#[test]
fn default_world_recording_on_the_rapier_arm() {
    let (j, path) = run_recorded(&world("arm-log-fine.toml"), "rapier", "default");
    assert_eq!(j["simulation"]["spec_met"], true);
    let c = read(&path);
    assert_eq!(c.boxes["/state_space/plane/partition"], 3721);
    let reached = j["simulation"]["waypoints_reached"].as_u64().expect("count") as usize;
    assert_eq!(reached, 12);
    assert!(c.text_rows.iter().filter(|t| t.contains("reached")).count() >= reached);
    assert!(c.text_rows.iter().any(|t| t.contains("specification met")));
    // Too many transitions for the static graph: a note says so.
    assert!(!c.rows.contains_key("/state_space/plane/transition_graph"));
    assert!(c.text_rows.iter().any(|t| t.contains("transition graph is drawn only up to")));
    // The controller's domain is redrawn at every mode change (12 modes).
    assert_eq!(c.rows.get("/state_space/plane/controller").copied().unwrap_or(0) / 2, 12);
    // Nothing but the recording in the folder: the temporary file was renamed.
    let dir = path.parent().expect("dir");
    let names: Vec<String> = std::fs::read_dir(dir)
        .expect("dir")
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, vec!["run.rrd".to_string()]);
}

/// A run of the time-delay model shows what the controller's state holds: at every instant the
/// x2 range of the older knot (a bar, not a band over the domain), the sampled states at the
/// knots, and the pending input in a view of its own; and the delayed signals it has.
#[test]
fn time_delay_recording_shows_knots_and_pending_inputs() {
    let (j, path) = run_recorded(&world("arm-log-fine-time-delay.toml"), "ode", "delay");
    assert_eq!(j["simulation"]["spec_met"], true);
    let c = read(&path);
    let instants = j["simulation"]["steps"].as_u64().expect("steps") as usize + 1;
    // One older knot (Theta = tau): one range bar and one label per instant.
    assert_eq!(c.rows["/state_space/plane/knots/older"], instants);
    assert!(!c.boxes.contains_key("/state_space/plane/knots/older"), "a bar, not a box over the domain");
    assert_eq!(c.rows["/state_space/plane/knots/samples"], instants);
    assert_eq!(c.rows["/state_space/plane/knots/spline"], instants);
    let knot_labels = &c.point_labels["/state_space/plane/knots/older/label"];
    assert_eq!(knot_labels.len(), instants);
    assert!(knot_labels.iter().all(|l| l.starts_with("t - 1 tau: x2 in [")), "{knot_labels:?}");
    assert!(c.on_step.contains("/signals/pending/1"));
    assert_eq!(c.rows["/signals/pending/1"], instants + 1, "one per instant and the styling");
    assert!(c.on_sim_time.contains("/signals/input/applied"));
    assert!(c.on_sim_time.contains("/signals/input/delayed_term"));
    assert!(c.text_rows.iter().any(|t| t.contains("delay-aware sound controller")), "legend");
    assert!(c.text_rows.iter().any(|t| t.contains("time-delay model relates states")), "graph note");
    assert_eq!(c.boxes["/state_space/plane/partition"], 3721);
    assert_eq!(c.rows.get("/state_space/plane/controller").copied().unwrap_or(0) / 2, 12);
}

#[test]
fn unwritable_recording_path_fails_before_any_work() {
    let dir = temp_dir("unwritable");
    let target = dir.join("missing-folder").join("x.rrd");
    let out = symbench(&["run", "--plant", "ode", "--record", arg(&target)]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("x.rrd"), "{err}");
    // Before any computation: nothing of the run was printed.
    assert!(String::from_utf8_lossy(&out.stdout).is_empty());
    assert!(!target.exists());
    assert_eq!(std::fs::read_dir(&dir).expect("dir").count(), 0, "no partial file left");
}

#[test]
fn no_record_writes_nothing() {
    let out = symbench(&["run", "--plant", "ode", "--no-record", "--json"]);
    assert_eq!(out.status.code(), Some(0));
    assert!(json_of(&out)["recording"].is_null());
}

/// A partition above the drawing limit is not drawn box by box, and the recording says so.
#[test]
fn partitions_above_the_limit_are_summarised_not_drawn() {
    use symbench::abstraction::{Abstraction, Overapproximation};
    use symbench::plant::PlantKind;
    use symbench::record::{RecordingInput, record};
    use symbench::sim::{Loop, SimParams, Tracking};
    use symbench::synthesis::controller::Controller;
    use symbench::world::World;

    let world = World::load(&world("paper-delay-free-plan.toml")).expect("world");
    let over =
        Overapproximation::new(&world.partition, world.system.dynamics(), &world.inputs, &world.abstraction)
            .expect("valid");
    let abstraction = Abstraction::build(&over).expect("builds");
    let spec = world.spec.as_ref().expect("spec");
    let controller =
        Controller::synthesize(&abstraction, &spec.rounded, spec.synthesis).expect("synthesis runs");
    let mut plant = world.plant(PlantKind::Ode).expect("plant");
    let parts = Loop {
        partition: &world.partition,
        state_set: &world.state_set,
        system: &abstraction,
        inputs: &world.inputs,
        controller: &controller,
        tracking: Tracking::Cells,
    };
    let params = SimParams::new(world.abstraction.tau_secs, 2.0);
    let trace = symbench::sim::run(&parts, plant.as_mut(), &params).expect("runs");
    let path = temp_dir("limit").join("limited.rrd");
    let input = RecordingInput {
        world_name: &world.name,
        state_set: &world.state_set,
        over: &over,
        system: &abstraction,
        transitions: abstraction.n_transitions(),
        controller: &controller,
        sound_abstraction: true,
        soundness: "sound configuration (validated integration: the RK4 error is proven, so every reach box is a proof; docs/soundness.md says what it rests on)",
        trace: &trace,
        arm_length_m: Some(1.0),
        state_names: vec!["x1".into(), "x2".into()],
        input_names: vec!["u".into()],
        max_cells_drawn: 10,
        guarantee_on_plant: "none: a plan",
        time_delay: None,
        delays: &world.delays,
        recording_id: None,
    };
    let stats = record(&path, &input).expect("records");
    assert_eq!(stats.cells_drawn, 0);
    assert_eq!(stats.bytes, std::fs::metadata(&path).expect("written").len());
    let c = read(&path);
    assert_eq!(c.boxes.get("/state_space/plane/partition"), None);
    assert!(!c.rows.contains_key("/state_space/plane/partition"));
    assert!(!c.rows.contains_key("/state_space/plane/controller"));
    // What stays readable is still there, and a note explains the rest.
    assert!(c.rows.contains_key("/state_space/plane/trajectory"));
    assert!(c.rows.contains_key("/state_space/plane/current_cell"));
    assert!(c.text_rows.iter().any(|t| t.contains("25 cells, more than 10")), "{:?}", c.text_rows);
}

/// Every label in the state plane sits on what it names (issue 28). Rerun 0.36.3 draws a
/// `Boxes2D` label at the mirror image of its box under the plane's (1, -1, 1) scale, so boxes
/// carry labels for hovering only, and each visible label is a point of `<entity>/label` that
/// lies on `<entity>`'s boxes or outline at the same instant. The current cell's label names the
/// cell its box hovers as.
#[test]
fn labels_sit_on_what_they_name() {
    for (world_file, tag) in
        [("arm-log-fine-time-delay.toml", "labels-delay"), ("paper-zoom-plan.toml", "labels-zoom")]
    {
        let (_, path) = run_recorded(&world(world_file), "ode", tag);
        let checked = assert_labels_on_what_they_name(&path);
        assert!(checked > 2 * 10, "{world_file}: the current cell's and the waypoints' labels: {checked}");
    }
}

/// Checks a recording's labels (`labels_sit_on_what_they_name`); returns the labels checked.
fn assert_labels_on_what_they_name(path: &Path) -> usize {
    let drawn = read_geometry(path);
    for (entity, rows) in &drawn {
        for row in rows.iter().filter(|r| !r.boxes.is_empty() && !r.labels.is_empty()) {
            assert_eq!(row.show_labels, Some(false), "{entity} shows box labels, mirrored: {:?}", row.labels);
        }
    }
    let mut checked = 0;
    for (entity, labels) in drawn.iter().filter(|(e, _)| e.ends_with("/label")) {
        let parent = &drawn[entity.trim_end_matches("/label")];
        for label in labels {
            let named =
                parent.iter().find(|r| r.step == label.step).expect("the named entity at the same instant");
            for (p, text) in label.points.iter().zip(&label.labels) {
                assert!(
                    named.holds(*p, 1e-4),
                    "{entity} at step {:?}: {text:?} at {p:?} is off {named:?}",
                    label.step
                );
                checked += 1;
            }
        }
    }
    let current = &drawn["/state_space/plane/current_cell/label"];
    assert!(current.len() > 10, "a label per instant: {}", current.len());
    for label in current {
        let named =
            drawn["/state_space/plane/current_cell"].iter().find(|r| r.step == label.step).expect("box");
        assert_eq!(named.labels, vec![format!("current {}", label.labels[0])]);
    }
    checked
}

/// A system of three states and two inputs written as expressions: near rest from a displaced
/// state, on its ODE.
const THREE_STATES: &str = r#"
[system]
kind = "expression"
states = ["p", "v", "w"]
inputs = ["a", "b"]
parameters = { k = 1.0, c = 0.8 }
f = ["v", "-k * sin(p) - c * v + a", "-w + b"]

[state]
lo = [-1.0, -1.0, -1.0]
hi = [1.0, 1.0, 1.0]
cell_set = "cover-x"
axes = [
  { kind = "uniform", eta = 0.05 },
  { kind = "uniform", eta = 0.05 },
  { kind = "uniform", eta = 0.2 },
]

[input]
lo = [-1.0, -1.0]
hi = [1.0, 1.0]
axes = [{ kind = "uniform", eta = 1.0 }, { kind = "uniform", eta = 1.0 }]

[abstraction]
tau_secs = 0.2

[spec]
kind = "reach"
initial_state = [0.75, 0.0, 0.7]
target = { lo = [-0.3, -0.3, -0.4], hi = [0.3, 0.3, 0.4], label = "near rest" }

[simulation]
horizon_secs = 20.0
dt_secs = 0.01
"#;

/// A system that is not the arm runs on its ODE by default, and its recording names its own
/// components (one series per state and per input, under their names), shows the plane of its
/// first two, and has no arm view.
#[test]
fn a_system_written_as_expressions_records_its_own_components() {
    let world = write_world("three-states.toml", THREE_STATES);
    let path = temp_dir("three-states").join("three.rrd");
    let out = symbench(&["run", arg(&world), "--json", "--record", arg(&path)]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let j = json_of(&out);
    assert_eq!(
        (j["simulation"]["plant"].as_str(), j["simulation"]["outcome"].as_str()),
        (Some("ode"), Some("met"))
    );
    let c = read(&path);
    for entity in [
        "/signals/state/p",
        "/signals/state/v",
        "/signals/state/w",
        "/signals/input/commanded/a",
        "/signals/input/commanded/b",
        "/state_space/plane/state",
    ] {
        assert!(c.on_sim_time.contains(entity), "{entity} on sim_time: {:?}", c.on_sim_time);
    }
    assert!(!c.rows.keys().any(|e| e.starts_with("/arm")), "no arm: {:?}", c.rows.keys());
    assert!(!c.rows.contains_key("/signals/state/theta"));
    assert!(c.text_rows.iter().any(|t| t.contains("3 dimensions; the view shows (p, v)")));
}

/// A tank of one state (its level h, draining as sqrt(h), filled at the rate q) with an input
/// delay and a delayed term on h: the plane draws its cells on a band, and nothing in the
/// recording assumes a second state.
const ONE_STATE: &str = r#"
[system]
kind = "expression"
states = ["h"]
inputs = ["q"]
f = ["-0.5 * sqrt(h) + q"]

[state]
lo = [1.0]
hi = [4.0]
quantizer = { kind = "uniform", eta = 0.05 }

[input]
lo = [0.0]
hi = [1.5]
quantizer = { kind = "uniform", eta = 0.25 }

[abstraction]
tau_secs = 0.5

[spec]
kind = "reach"
initial_state = [3.5]
target = { lo = [1.2], hi = [1.6], label = "level" }

[delays]
input_delay_secs = 0.5
delayed_gain = 0.1
state_delay_secs = 0.5
delayed_state = "h"
"#;

#[test]
fn a_system_of_one_state_with_delays_records() {
    let world = write_world("one-state.toml", ONE_STATE);
    let path = temp_dir("one-state").join("one.rrd");
    let out = symbench(&["run", arg(&world), "--json", "--record", arg(&path)]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let j = json_of(&out);
    assert_eq!(
        (j["abstraction"]["model"].as_str(), j["simulation"]["outcome"].as_str()),
        (Some("time-delay"), Some("met"))
    );
    assert_eq!(j["simulation"]["delays"]["delayed_state"], "h");
    let c = read(&path);
    assert!(c.on_sim_time.contains("/signals/state/h"), "{:?}", c.on_sim_time);
    assert!(c.boxes.get("/state_space/plane/partition").is_some_and(|n| *n > 0));
}
