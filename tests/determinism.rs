//! Exports are byte-identical across runs and thread counts (issue 13, item 10): the abstraction
//! (`abstract --export`) and the controller (`synth --export`) of each world, built on 1, 2 and 4
//! threads, twice on 2. The Rapier plant's determinism on one machine is pinned by the golden
//! suite (the same steps, completion and cells visited on every run).

mod common;

use common::{symbench, temp_dir, world};

/// The export files of one world on `threads` threads, read back (no controller for a world
/// without a `[spec]`, no abstraction for a time-delay model too large to export).
fn exports(name: &str, threads: usize, tag: &str) -> (Vec<u8>, Vec<u8>) {
    let dir = temp_dir(&format!("determinism-{name}-{threads}-{tag}"));
    let (abstraction, controller) = (dir.join("abstraction.json"), dir.join("controller.json"));
    let (t, path) = (threads.to_string(), world(name));
    let path = path.to_str().expect("utf-8");
    let has_spec = std::fs::read_to_string(path).expect("shipped").contains("\n[spec]");
    let commands: &[(&str, &std::path::PathBuf)] = if has_spec {
        &[("abstract", &abstraction), ("synth", &controller)]
    } else {
        &[("abstract", &abstraction)]
    };
    let mut abstraction_exported = true;
    for (command, file) in commands {
        let out = symbench(&["--threads", &t, command, path, "--export", file.to_str().expect("utf-8")]);
        let err = String::from_utf8_lossy(&out.stderr);
        // The time-delay models above the export limit (10 million transitions) are refused.
        if *command == "abstract" && out.status.code() == Some(2) && err.contains("model to export") {
            abstraction_exported = false;
            continue;
        }
        assert!(out.status.code().is_some_and(|c| c <= 1), "{name} {command}: {err}");
    }
    let read = |p: &std::path::Path| std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    let abstraction = if abstraction_exported { read(&abstraction) } else { Vec::new() };
    (abstraction, if has_spec { read(&controller) } else { Vec::new() })
}

fn assert_identical_exports(name: &str) {
    let reference = exports(name, 2, "a");
    assert!(!reference.0.is_empty() || !reference.1.is_empty(), "{name}");
    for (threads, tag) in [(1, "b"), (2, "c"), (4, "d")] {
        let other = exports(name, threads, tag);
        assert!(other.0 == reference.0, "{name}: the abstraction export differs on {threads} threads");
        assert!(other.1 == reference.1, "{name}: the controller export differs on {threads} threads");
    }
}

#[test]
fn exports_are_identical_across_threads() {
    for name in [
        "paper-delay-free.toml",
        "paper-delay-free-literal.toml",
        "paper-delay-free-plan.toml",
        "paper-zoom.toml",
        "paper-zoom-plan.toml",
        "paper-time-delay.toml",
        "paper-time-delay-literal.toml",
        "arm-log-fine.toml",
        "arm-log-zoom.toml",
        "arm-uniform-fine.toml",
        "arm-inverted.toml",
    ] {
        assert_identical_exports(name);
    }
}

#[test]
#[ignore = "heavy (large exports in the debug profile); run with `cargo test --release --test determinism -- --ignored`"]
fn heavy_exports_are_identical_across_threads() {
    for name in [
        "arm-log-fine-delayed.toml",
        "arm-log-fine-rapier.toml",
        "arm-log-fine-time-delay.toml",
        "arm-log-fine-input-delay.toml",
        "arm-uniform-fine-strong-delay.toml",
        "scots-dcdc.toml",
        "scots-vehicle.toml",
    ] {
        assert_identical_exports(name);
    }
}
