//! Helpers shared by the integration tests: run the binary, write temporary worlds.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::atomic::{AtomicUsize, Ordering};

/// The repository root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A shipped world file.
pub fn world(name: &str) -> PathBuf {
    root().join("worlds").join(name)
}

/// Runs `symbench` with the arguments. A `run` without `--record` or `--no-record` gets
/// `--no-record`, so that tests never write into the source tree's `recordings/`.
pub fn symbench(args: &[&str]) -> Output {
    let mut args: Vec<&str> = args.to_vec();
    if args.first() == Some(&"run") && !args.iter().any(|a| *a == "--record" || *a == "--no-record") {
        args.push("--no-record");
    }
    Command::new(env!("CARGO_BIN_EXE_symbench"))
        .args(args)
        .current_dir(root())
        .output()
        .expect("the symbench binary runs")
}

/// Parses the single JSON object a `--json` command prints.
pub fn json_of(output: &Output) -> serde_json::Value {
    let text = String::from_utf8_lossy(&output.stdout);
    serde_json::from_str(text.trim())
        .unwrap_or_else(|e| panic!("stdout is not one JSON object ({e}): {text}"))
}

/// A fresh empty directory under the system's temporary directory.
pub fn temp_dir(tag: &str) -> PathBuf {
    static COUNTER: AtomicUsize = AtomicUsize::new(0);
    let n = COUNTER.fetch_add(1, Ordering::SeqCst);
    let dir = std::env::temp_dir().join(format!("symbench-test-{}-{tag}-{n}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

/// Writes `text` as a world file named `name` in a fresh directory.
pub fn write_world(name: &str, text: &str) -> PathBuf {
    let path = temp_dir("world").join(name);
    std::fs::write(&path, text).expect("write world");
    path
}

/// A shipped world's text with the first occurrence of `from` outside comment lines replaced by
/// `to` (the replacement must happen).
pub fn variant(base: &str, from: &str, to: &str) -> String {
    let text = std::fs::read_to_string(world(base)).expect("read world");
    let at = text
        .match_indices(from)
        .map(|(i, _)| i)
        .find(|i| {
            let line_start = text[..*i].rfind('\n').map_or(0, |n| n + 1);
            !text[line_start..].trim_start().starts_with('#')
        })
        .unwrap_or_else(|| panic!("{base} does not contain {from:?} outside comments"));
    format!("{}{}{}", &text[..at], to, &text[at + from.len()..])
}

/// The path as a string argument.
pub fn arg(path: &Path) -> &str {
    path.to_str().expect("utf-8 path")
}
