//! A long run keeps bounded memory: a safety controller that never ends early, over 4,000 s
//! (20,000 sampling instants, 4 million physics steps, about 600 MB of trace before the trace was
//! bounded), under a 500 MB limit on the address space.

mod common;

use common::*;

const SAFETY_WORLD: &str = r#"
[system]
kind = "arm"
m = 1.96
l = 1.5

[state]
lo = [-1.0, -1.0]
hi = [1.0, 1.0]
cell_set = "cover-x"
quantizer = { kind = "uniform", eta = 0.1 }

[input]
lo = [-2.5]
hi = [2.5]
quantizer = { kind = "uniform", eta = 0.5 }

[abstraction]
tau_secs = 0.2

[spec]
kind = "safety"
initial_state = [0.3, 0.0]

[simulation]
horizon_secs = 4000.0
dt_secs = 0.001
"#;

#[test]
fn a_long_safety_run_fits_in_bounded_memory() {
    let path = write_world("long-safety.toml", SAFETY_WORLD);
    let command = format!(
        "ulimit -v 500000 && exec {} run {} --plant ode --no-record --json",
        env!("CARGO_BIN_EXE_symbench"),
        arg(&path)
    );
    let out = std::process::Command::new("sh").arg("-c").arg(&command).output().expect("sh runs");
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let j = json_of(&out);
    assert_eq!(j["simulation"]["outcome"], "met", "safety holds to the horizon");
    assert_eq!(j["simulation"]["steps"], 20_000, "every instant is counted, kept or not");
    assert!(j["simulation"]["cells_visited"].as_u64().unwrap_or(0) >= 1);
}
