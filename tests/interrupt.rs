//! Interrupted runs (issue 13, item 3): the binary is started as a child, signalled with SIGINT
//! or SIGTERM while it works, and what it left is decoded: the exit code (130, 143), the JSON,
//! the recording (complete and readable after a closed loop was cut short; none, and no
//! temporary file, after the abstraction was). The library's stop request is tested in one
//! function, since it is one flag for the whole process.

mod common;

use std::collections::BTreeMap;
use std::path::Path;
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use common::*;
use rerun::log::{Chunk, LogMsg};

/// How long a child works before it is signalled: long past its start, well inside its work.
const WORKING: Duration = Duration::from_millis(1500);
/// The longest a signalled child may take to exit. The target is a second on an idle machine;
/// the tests run the debug build (unoptimised rerun encodes the recording) on a shared machine,
/// so they allow more.
const PROMPT: Duration = Duration::from_secs(6);

fn spawn(args: &[&str]) -> Child {
    Command::new(env!("CARGO_BIN_EXE_symbench"))
        .args(args)
        .current_dir(root())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the symbench binary starts")
}

/// Lets the child work for [`WORKING`], sends it `signal` (`INT` or `TERM`), and returns its
/// output and how long it took to exit after the signal.
fn interrupt(child: Child, signal: &str) -> (Output, Duration) {
    interrupt_times(child, signal, 1)
}

/// Sends `signal` to the process `pid`.
fn kill(pid: u32, signal: &str) {
    let status =
        Command::new("kill").args([&format!("-{signal}"), &pid.to_string()]).status().expect("kill runs");
    assert!(status.success(), "kill -{signal} failed");
}

/// [`interrupt`] with `times` signals, 50 ms apart.
fn interrupt_times(mut child: Child, signal: &str, times: usize) -> (Output, Duration) {
    std::thread::sleep(WORKING);
    assert!(child.try_wait().expect("child status").is_none(), "the child finished before the signal");
    let sent = Instant::now();
    for i in 0..times {
        if i > 0 {
            std::thread::sleep(Duration::from_millis(50));
        }
        kill(child.id(), signal);
    }
    let output = child.wait_with_output().expect("the child exits");
    let latency = sent.elapsed();
    eprintln!("SIG{signal}: exited {:?} after {latency:?}", output.status.code());
    (output, latency)
}

fn stderr(output: &Output) -> String {
    String::from_utf8_lossy(&output.stderr).into_owned()
}

/// The paper's world controlled by the plan, which stalls after one waypoint: its closed loop
/// runs to the horizon, here 10^5 s, far longer than the test waits.
fn endless_world() -> std::path::PathBuf {
    let text = std::fs::read_to_string(world("paper-delay-free-plan.toml")).expect("world");
    write_world("endless.toml", &format!("{text}\n[simulation]\nhorizon_secs = 100000\n"))
}

/// `arm-log-fine` with 100 times the RK4 substeps: its abstraction takes many seconds, in small
/// steps per cell.
fn slow_abstraction_world() -> std::path::PathBuf {
    write_world(
        "slow-abstraction.toml",
        &variant("arm-log-fine.toml", "[abstraction]", "[abstraction]\nnominal_substeps = 2000"),
    )
}

/// Rows per entity and every text row of a recording; fails if it does not decode.
fn decode(path: &Path) -> (BTreeMap<String, usize>, Vec<String>) {
    let file = std::fs::File::open(path).expect("recording exists");
    let messages = re_log_encoding::DecoderApp::decode_lazy(std::io::BufReader::new(file))
        .collect::<Result<Vec<LogMsg>, _>>()
        .expect("the recording decodes");
    let text = rerun::TextLog::descriptor_text().component;
    let (mut rows, mut texts) = (BTreeMap::new(), Vec::new());
    for message in messages {
        if let LogMsg::ArrowMsg(store, arrow) = message {
            let chunk = Chunk::from_arrow_msg(&arrow).expect("chunk");
            if store.kind() == rerun::StoreKind::Blueprint {
                continue;
            }
            *rows.entry(chunk.entity_path().to_string()).or_default() += chunk.num_rows();
            for batch in chunk.iter_component::<rerun::components::Text>(text) {
                texts.extend(batch.iter().map(|t| t.as_str().to_owned()));
            }
        }
    }
    (rows, texts)
}

fn files_in(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .expect("dir")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

/// SIGINT during the closed loop: exit 130 promptly, the JSON says interrupted with the steps
/// done, and the recording is complete: it decodes, holds every layer of a run, and its events
/// end with the interruption.
#[test]
fn sigint_in_the_closed_loop_leaves_a_complete_recording() {
    let dir = temp_dir("interrupt-run");
    let path = dir.join("run.rrd");
    let world = endless_world();
    let child = spawn(&["run", arg(&world), "--plant", "ode", "--record", arg(&path), "--json"]);
    let (out, latency) = interrupt(child, "INT");
    assert_eq!(out.status.code(), Some(130), "{}", stderr(&out));
    assert!(latency < PROMPT, "took {latency:?} to stop");
    assert!(stderr(&out).contains("interrupted by SIGINT"), "{}", stderr(&out));
    let j = json_of(&out);
    assert_eq!(j["interrupted"], true);
    assert_eq!(j["simulation"]["outcome"], "interrupted");
    assert_eq!(j["simulation"]["spec_met"], false);
    let steps = j["simulation"]["steps"].as_u64().expect("steps");
    assert!(steps > 0 && steps < 500_000, "{steps} steps of a 10^5 s horizon");
    assert_eq!(j["recording"], serde_json::json!(path));
    assert_eq!(j["recording_removed"], serde_json::Value::Null);
    assert_eq!(files_in(&dir), ["run.rrd"], "no temporary file is left");
    let (rows, texts) = decode(&path);
    for entity in [
        "/state_space/plane/partition",
        "/state_space/plane/samples",
        "/state_space/plane/current_cell",
        "/arm/link",
        "/signals/state/theta",
        "/events",
    ] {
        assert!(rows.contains_key(entity), "{entity} missing: {:?}", rows.keys());
    }
    // The instants kept for the recording (one current cell each): at most 2,000 of them and
    // the last; the physics steps (one arm row each, plus the initial state and the styling):
    // at most 20,000 and the last.
    let kept = rows["/state_space/plane/current_cell"] as u64;
    assert!(kept >= 2 && kept <= (steps + 1).min(2_001), "{kept} of {} instants", steps + 1);
    let physics = rows["/arm/link"];
    assert!(physics > 2 && physics <= 20_001 + 2, "{physics} arm rows");
    assert!(texts.iter().any(|t| t.contains("run stopped: interrupted")), "{texts:?}");
}

/// A second SIGINT while the interrupted run's recording is written abandons it: exit 130, the
/// JSON names the removed recording, and nothing is left in the folder.
#[test]
fn a_second_sigint_abandons_the_recording_of_an_interrupted_run() {
    let dir = temp_dir("interrupt-twice");
    let path = dir.join("run.rrd");
    let world = endless_world();
    let child = spawn(&["run", arg(&world), "--plant", "ode", "--record", arg(&path), "--json"]);
    let (out, latency) = interrupt_times(child, "INT", 2);
    assert_eq!(out.status.code(), Some(130), "{}", stderr(&out));
    assert!(latency < PROMPT, "took {latency:?} to stop");
    let j = json_of(&out);
    assert_eq!(j["interrupted"], true);
    assert_eq!(j["simulation"]["outcome"], "interrupted");
    assert_eq!(j["recording"], serde_json::Value::Null);
    assert_eq!(j["recording_removed"], serde_json::json!(path));
    assert!(files_in(&dir).is_empty(), "left {:?}", files_in(&dir));
}

/// SIGTERM during the abstraction: exit 143 promptly, the stage named, and neither a recording
/// nor its temporary file.
#[test]
fn sigterm_in_the_abstraction_leaves_no_recording() {
    let dir = temp_dir("interrupt-abstraction");
    let path = dir.join("run.rrd");
    let world = slow_abstraction_world();
    let child = spawn(&["run", arg(&world), "--plant", "ode", "--record", arg(&path), "--json"]);
    let (out, latency) = interrupt(child, "TERM");
    assert_eq!(out.status.code(), Some(143), "{}", stderr(&out));
    assert!(latency < PROMPT, "took {latency:?} to stop");
    assert!(stderr(&out).contains("interrupted by SIGTERM during the abstraction"), "{}", stderr(&out));
    assert!(out.stdout.is_empty(), "no JSON without a result");
    assert!(files_in(&dir).is_empty(), "left {:?}", files_in(&dir));
}

/// SIGINT during `check`: exit 130 with the counts of the cells checked so far.
#[test]
fn sigint_in_check_reports_the_cells_checked() {
    let child = spawn(&["check", arg(&world("arm-log-fine.toml")), "--json"]);
    let (out, latency) = interrupt(child, "INT");
    assert_eq!(out.status.code(), Some(130), "{}", stderr(&out));
    assert!(latency < PROMPT, "took {latency:?} to stop");
    let j = json_of(&out);
    assert_eq!(j["interrupted"], true);
    let (done, cells) = (j["cells_checked"].as_u64().expect("done"), j["cells"].as_u64().expect("cells"));
    assert_eq!(cells, 3721);
    assert!(done > 0 && done < cells, "{done} of {cells} cells");
    assert!(j["pairs_checked"].as_u64().expect("pairs") >= done, "every cell has admissible pairs");
    assert_eq!(j["violations"], 0, "the sound world has none");
}

/// SIGINT during `compare`: exit 130 with the rows of the variants done, in order, and the
/// number of variants asked.
#[test]
fn sigint_in_compare_prints_the_rows_done() {
    let (fast, slow) = (world("paper-delay-free.toml"), slow_abstraction_world());
    let child = spawn(&["compare", arg(&fast), arg(&slow), "--plant", "ode", "--parallel", "1", "--json"]);
    let (out, latency) = interrupt(child, "INT");
    assert_eq!(out.status.code(), Some(130), "{}", stderr(&out));
    assert!(latency < PROMPT, "took {latency:?} to stop");
    let j = json_of(&out);
    assert_eq!(j["interrupted"], true);
    assert_eq!(j["variants"], 2);
    let rows = j["rows"].as_array().expect("rows");
    assert_eq!(rows.len(), 1, "{rows:?}");
    assert_eq!(rows[0]["variant"], "paper-delay-free");
    assert!(stderr(&out).contains("1 of 2 variants have a row"), "{}", stderr(&out));
}

/// SIGTERM during `bench`: exit 143 with the rows done so far (fewer than all five).
#[test]
fn sigterm_in_bench_prints_the_rows_done() {
    let child = spawn(&["bench", "--json"]);
    let (out, latency) = interrupt(child, "TERM");
    assert_eq!(out.status.code(), Some(143), "{}", stderr(&out));
    assert!(latency < PROMPT, "took {latency:?} to stop");
    let j = json_of(&out);
    assert_eq!(j["interrupted"], true);
    assert!(j["benchmarks"].as_array().expect("rows").len() < 5);
}

/// The library's stop request, in one test because it is one flag for the process: the
/// abstraction, the time-delay model and the games stop with `Interrupted`, the checker returns no cells, the closed
/// loop ends with outcome `interrupted`, and the recording of a finished run is abandoned
/// without leaving a file. After `reset` the same work runs again.
#[test]
fn a_stop_request_interrupts_the_library() {
    use symbench::abstraction::{Abstraction, Overapproximation};
    use symbench::job::run::{Recording, run};
    use symbench::plant::PlantKind;
    use symbench::{Error, interrupt, world::World};

    let world = World::load(&world("paper-delay-free-plan.toml")).expect("world");
    let over =
        Overapproximation::new(&world.partition, world.system.dynamics(), &world.inputs, &world.abstraction)
            .expect("valid");
    let dir = temp_dir("interrupt-library");
    let path = dir.join("finished.rrd");
    // A finished run, before any request.
    let finished = run(&world, PlantKind::Ode, &Recording::Off).expect("runs");
    assert_eq!(finished.trace.outcome.name(), "horizon");
    interrupt::request();
    let built = Abstraction::build(&over);
    assert!(matches!(built, Err(Error::Interrupted { stage: "the abstraction" })), "{built:?}");
    let delayed = World::load(&common::world("paper-time-delay.toml")).expect("world");
    let built = symbench::job::synthesize::build(&delayed).map(|_| ());
    assert!(matches!(built, Err(Error::Interrupted { stage: "the time-delay model" })), "{built:?}");
    let spec = world.spec.as_ref().expect("spec");
    let abstraction = finished.synthesized.built.delay_free().expect("delay-free");
    let controller =
        symbench::synthesis::controller::Controller::synthesize(abstraction, &spec.rounded, spec.synthesis);
    assert!(matches!(controller, Err(Error::Interrupted { stage: "synthesis" })), "{:?}", controller.err());
    let check = symbench::check::check(&over, abstraction, &world.check).expect("check");
    assert!(check.interrupted && check.cells_checked == 0 && check.pairs_checked == 0);
    let recorded = symbench::record::record(&path, &recording_input(&world, &finished));
    assert!(matches!(recorded, Err(Error::Interrupted { stage: "the recording" })), "{recorded:?}");
    assert!(files_in(&dir).is_empty(), "left {:?}", files_in(&dir));
    let stopped = closed_loop(&world, &finished);
    assert_eq!(stopped.outcome.name(), "interrupted");
    assert_eq!(stopped.n_steps, 0, "stopped at the first instant");
    interrupt::reset();
    assert!(Abstraction::build(&over).is_ok());
    assert_eq!(closed_loop(&world, &finished).outcome.name(), "horizon");
    symbench::record::record(&path, &recording_input(&world, &finished)).expect("records");
    assert_eq!(files_in(&dir), ["finished.rrd"]);
}

fn recording_input<'a>(
    world: &'a symbench::world::World,
    report: &'a symbench::job::run::RunReport<'a>,
) -> symbench::record::RecordingInput<'a> {
    let s = &report.synthesized;
    symbench::record::RecordingInput {
        world_name: &world.name,
        state_set: &world.state_set,
        over: &s.built.over,
        system: s.system(),
        transitions: s.built.stats().transitions,
        time_delay: None,
        delays: &world.delays,
        controller: &s.controller,
        sound_abstraction: world.is_sound(),
        soundness: symbench::job::synthesize::soundness_label(world),
        trace: &report.trace,
        arm_length_m: Some(1.0),
        state_names: vec!["x1".into(), "x2".into()],
        input_names: vec!["u".into()],
        max_cells_drawn: symbench::record::MAX_CELLS_DRAWN,
        guarantee_on_plant: report.guarantee.reason,
        recording_id: None,
    }
}

fn closed_loop(
    world: &symbench::world::World,
    report: &symbench::job::run::RunReport<'_>,
) -> symbench::sim::Trace {
    let s = &report.synthesized;
    let parts = symbench::sim::Loop {
        partition: &world.partition,
        state_set: &world.state_set,
        system: s.system(),
        inputs: &world.inputs,
        controller: &s.controller,
        tracking: s.built.tracking(),
    };
    let mut plant = world.plant(symbench::plant::PlantKind::Ode).expect("plant");
    let params = symbench::sim::SimParams::new(world.abstraction.tau_secs, world.simulation.horizon_secs);
    symbench::sim::run(&parts, plant.as_mut(), &params).expect("runs")
}
