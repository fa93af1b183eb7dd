//! The corpus of bad worlds: each `tests/bad_worlds/<case>.toml` is a small world with one
//! defect (its first line says which), and `tests/bad_worlds/<case>.err` holds the exact message
//! it must be rejected with. The file is parsed under its path relative to the repository
//! (`tests/bad_worlds/<case>.toml`), so that the messages do not depend on the machine. A few
//! cases also go through the binary (`symbench abstract`), which must exit 2 with the message on
//! stderr.
//!
//! To add a case, write the `.toml` and run `SYMBENCH_UPDATE_BAD_WORLDS=1 cargo test --test
//! bad_worlds`, which writes every `.err` from the current messages; then read each new or
//! changed `.err` by eye (`git diff tests/bad_worlds/`): it must name the file, the key, and the
//! allowed values or range where that applies. Without that variable nothing is written.

mod common;

use std::path::{Path, PathBuf};

use common::{root, symbench};
use symbench::world::World;

/// Set to `1` to rewrite the expected messages instead of comparing.
const UPDATE_VAR: &str = "SYMBENCH_UPDATE_BAD_WORLDS";

/// The corpus folder, relative to the repository root.
const CORPUS: &str = "tests/bad_worlds";

/// Cases that also run through the binary.
const CLI_CASES: [&str; 5] = ["unknown-key", "nan-tau", "malformed-toml", "target-outside-x", "huge-grid"];

/// Every case of the corpus, as paths relative to the repository root, sorted.
fn cases() -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(root().join(CORPUS))
        .expect("the corpus folder")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .map(|p| Path::new(CORPUS).join(p.file_name().expect("a file name")))
        .collect();
    files.sort();
    files
}

/// The message the world at `rel` is rejected with, or `None` if it is accepted.
fn message(rel: &Path) -> Option<String> {
    let text = std::fs::read_to_string(root().join(rel)).expect("read the case");
    World::parse(&text, rel).err().map(|e| e.to_string())
}

#[test]
fn every_bad_world_is_rejected_with_its_exact_message() {
    let update = std::env::var(UPDATE_VAR).is_ok_and(|v| v == "1");
    let cases = cases();
    assert!(cases.len() >= 25, "the corpus has {} cases", cases.len());
    let mut failures = Vec::new();
    for rel in &cases {
        let text = std::fs::read_to_string(root().join(rel)).expect("read the case");
        assert!(
            text.starts_with("# bad world: "),
            "{}: the first line must say what it tests",
            rel.display()
        );
        let Some(got) = message(rel) else {
            failures.push(format!("{}: accepted, but it is a bad world", rel.display()));
            continue;
        };
        assert!(
            got.contains(&rel.display().to_string()),
            "{}: the message does not name the file: {got}",
            rel.display()
        );
        let expected_file = root().join(rel.with_extension("err"));
        if update {
            std::fs::write(&expected_file, format!("{got}\n")).expect("write the expectation");
            continue;
        }
        match std::fs::read_to_string(&expected_file) {
            Err(_) => failures.push(format!("{}: no .err file (run with {UPDATE_VAR}=1)", rel.display())),
            Ok(expected) if expected.trim_end() != got => failures.push(format!(
                "{}:\n  expected: {}\n  got:      {got}",
                rel.display(),
                expected.trim_end()
            )),
            Ok(_) => {}
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} cases differ:\n{}",
        failures.len(),
        cases.len(),
        failures.join("\n")
    );
}

#[test]
fn every_message_names_a_key_unless_it_is_a_syntax_error() {
    for rel in cases() {
        let Some(got) = message(&rel) else { continue };
        let syntax = rel.ends_with("malformed-toml.toml");
        assert!(syntax || got.contains(": key `"), "{}: no key named: {got}", rel.display());
    }
}

#[test]
fn every_expectation_has_its_world() {
    for entry in std::fs::read_dir(root().join(CORPUS)).expect("the corpus folder") {
        let path = entry.expect("an entry").path();
        if path.extension().is_some_and(|e| e == "err") {
            assert!(path.with_extension("toml").exists(), "{} has no .toml", path.display());
        }
    }
}

#[test]
fn the_binary_exits_2_with_the_message() {
    for name in CLI_CASES {
        let rel = format!("{CORPUS}/{name}.toml");
        let out = symbench(&["abstract", &rel]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{name}: {stderr}");
        let expected = message(Path::new(&rel)).expect("rejected");
        assert!(stderr.contains(&expected), "{name}: stderr\n{stderr}\ndoes not contain\n{expected}");
        assert!(!stderr.contains("panicked"), "{name}: {stderr}");
    }
}
