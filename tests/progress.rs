//! Progress reporting: long work tells the installed sink how far it is (its own test binary,
//! because the sink is global to the process), and the command line stays quiet off a terminal.

mod common;

use std::sync::Mutex;

use symbench::abstraction::{Abstraction, Overapproximation};
use symbench::check::check;
use symbench::progress::{Sink, install};
use symbench::world::World;

/// Every event, as (id, label, total) for begins, advances summed per id, and ends.
#[derive(Default)]
struct Recorder {
    begun: Mutex<Vec<(u64, String, u64)>>,
    advanced: Mutex<std::collections::BTreeMap<u64, u64>>,
    ended: Mutex<Vec<u64>>,
}

impl Sink for &'static Recorder {
    fn begin(&self, id: u64, label: &str, total: u64) {
        self.begun.lock().expect("lock").push((id, label.to_string(), total));
    }
    fn advance(&self, id: u64, n: u64) {
        *self.advanced.lock().expect("lock").entry(id).or_default() += n;
    }
    fn end(&self, id: u64) {
        self.ended.lock().expect("lock").push(id);
    }
}

#[test]
fn builds_and_checks_report_every_cell_once() {
    let recorder: &'static Recorder = Box::leak(Box::default());
    assert!(install(Box::new(recorder)));
    let world = World::load(&common::world("paper-zoom.toml")).expect("world");
    let over =
        Overapproximation::new(&world.partition, world.system.dynamics(), &world.inputs, &world.abstraction)
            .expect("over");
    let abstraction = Abstraction::build(&over).expect("build");
    check(&over, &abstraction, &world.check).expect("check");
    let begun = recorder.begun.lock().expect("lock").clone();
    let advanced = recorder.advanced.lock().expect("lock").clone();
    let ended = recorder.ended.lock().expect("lock").clone();
    assert_eq!(begun.len(), 2, "{begun:?}");
    for (id, label, total) in &begun {
        assert_eq!(*total, 33, "{label}");
        assert_eq!(advanced.get(id), Some(&33), "{label}: every cell once");
        assert!(ended.contains(id), "{label} ended");
    }
    assert!(begun[0].1.contains("abstraction") && begun[1].1.contains("check"));
}

/// Off a terminal (as here, stderr is a pipe) the binary draws no bars.
#[test]
fn no_bars_when_stderr_is_not_a_terminal() {
    let out = common::symbench(&["check", common::arg(&common::world("paper-zoom.toml"))]);
    assert!(out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.is_empty(), "{err}");
}
