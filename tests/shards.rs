//! `compare` as a reader and a cluster use it: the default table fits 100 columns, `--columns`
//! picks others, a sweep cut into `--shard I/N` slices and joined by `--merge` gives the
//! unsharded sweep's rows (timings aside), through GNU parallel too, and bad shard arguments are
//! errors (exit 2) that say what is allowed.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::*;

/// A sweep of six small variants (two worlds, three horizons) on the ODE plant.
fn sweep_args() -> Vec<String> {
    let worlds = [world("paper-delay-free-plan.toml"), world("paper-zoom-plan.toml")];
    let mut args: Vec<String> = vec!["compare".into()];
    args.extend(worlds.iter().map(|w| arg(w).to_string()));
    args.extend(["--set", "simulation.horizon_secs=4,8,12", "--plant", "ode"].map(String::from));
    args
}

fn run(args: &[String]) -> std::process::Output {
    symbench(&args.iter().map(String::as_str).collect::<Vec<_>>())
}

fn with(mut args: Vec<String>, more: &[&str]) -> Vec<String> {
    args.extend(more.iter().map(|s| s.to_string()));
    args
}

/// The rows without the fields that measure time (seconds, and the threads they were taken on).
fn untimed(j: &serde_json::Value) -> serde_json::Value {
    let mut j = j.clone();
    for row in j["rows"].as_array_mut().expect("rows") {
        let row = row.as_object_mut().expect("a row object");
        for key in ["build_secs", "synth_secs", "threads"] {
            assert!(row.remove(key).is_some(), "a row has {key}");
        }
    }
    j
}

/// The CSV lines without the columns that measure time.
fn untimed_csv(text: &str) -> Vec<String> {
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("a header").split(',').collect();
    let timed: Vec<usize> = ["build_secs", "synth_secs", "threads"]
        .iter()
        .filter_map(|k| header.iter().position(|h| h == k))
        .collect();
    assert_eq!(timed.len(), 3, "{header:?}");
    // No field before the timings is quoted in this sweep (single-key names), so commas split.
    lines
        .map(|l| {
            l.split(',')
                .enumerate()
                .filter(|(i, _)| !timed.contains(i))
                .map(|(_, f)| f)
                .collect::<Vec<_>>()
                .join(",")
        })
        .collect()
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, bytes).expect("writable");
    path
}

#[test]
fn shards_merge_to_the_unsharded_sweep_in_json_and_csv() {
    let dir = temp_dir("shards");
    let whole = run(&with(sweep_args(), &["--json"]));
    assert_eq!(whole.status.code(), Some(0), "{}", String::from_utf8_lossy(&whole.stderr));
    let whole_json = json_of(&whole);
    assert_eq!(whole_json["sweep"]["variants"], 6);
    assert_eq!(whole_json["sweep"]["shard"], "1/1");
    let mut json_files = Vec::new();
    let mut csv_files = Vec::new();
    // Given out of order, so that the merge has to restore the sweep's.
    for i in [3, 1, 2] {
        let shard = format!("{i}/3");
        let out = run(&with(sweep_args(), &["--json", "--shard", &shard]));
        assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
        let j = json_of(&out);
        assert_eq!(j["sweep"]["shard"], shard.as_str());
        assert_eq!(j["sweep"]["id"], whole_json["sweep"]["id"]);
        let indices: Vec<u64> =
            j["rows"].as_array().expect("rows").iter().map(|r| r["index"].as_u64().expect("index")).collect();
        assert_eq!(indices, [i - 1, i + 2], "shard {shard} takes every third variant");
        json_files.push(write(&dir, &format!("{i}.json"), &out.stdout));
        let out = run(&with(sweep_args(), &["--csv", "--shard", &shard]));
        csv_files.push(write(&dir, &format!("{i}.csv"), &out.stdout));
    }
    let merged = symbench(
        &[&["compare", "--merge"][..], &json_files.iter().map(|p| arg(p)).collect::<Vec<_>>()].concat(),
    );
    assert_eq!(merged.status.code(), Some(0), "{}", String::from_utf8_lossy(&merged.stderr));
    assert_eq!(untimed(&json_of(&merged)), untimed(&whole_json));
    let whole_csv = run(&with(sweep_args(), &["--csv"]));
    let merged_csv = symbench(
        &[&["compare", "--merge"][..], &csv_files.iter().map(|p| arg(p)).collect::<Vec<_>>()].concat(),
    );
    assert_eq!(merged_csv.status.code(), Some(0), "{}", String::from_utf8_lossy(&merged_csv.stderr));
    assert_eq!(
        untimed_csv(&String::from_utf8_lossy(&merged_csv.stdout)),
        untimed_csv(&String::from_utf8_lossy(&whole_csv.stdout))
    );
}

#[test]
fn bad_shards_and_merges_are_errors_that_say_why() {
    for (shard, says) in
        [("0/3", "1..=3"), ("4/3", "1..=3"), ("1/0", "at least 1"), ("1", "I/N"), ("1/7", "at most 6")]
    {
        let out = run(&with(sweep_args(), &["--shard", shard]));
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{shard}: {err}");
        assert!(err.contains("--shard") && err.contains(says), "{shard}: {err}");
    }
    let dir = temp_dir("bad-merges");
    let one = run(&with(sweep_args(), &["--json", "--shard", "1/2"]));
    let two = run(&with(sweep_args(), &["--json", "--shard", "2/2"]));
    let on_rapier: Vec<String> =
        sweep_args().into_iter().map(|a| if a == "ode" { "rapier".into() } else { a }).collect();
    let rapier = run(&with(on_rapier, &["--json", "--shard", "2/2"]));
    let (one, two, rapier) = (
        write(&dir, "1.json", &one.stdout),
        write(&dir, "2.json", &two.stdout),
        write(&dir, "r.json", &rapier.stdout),
    );
    let mut truncated = std::fs::read_to_string(&two).expect("written");
    let cut = truncated.find("},{").expect("two rows") + 1;
    truncated.replace_range(cut..truncated.rfind(']').expect("an array"), "");
    let truncated = write(&dir, "cut.json", truncated.as_bytes());
    let missing = dir.join("missing.json");
    for (files, says) in [
        (vec![&one], "missing: 2/2"),
        (vec![&one, &one], "again"),
        (vec![&one, &rapier], "different sweeps"),
        (vec![&one, &truncated], "cut short"),
        (vec![&one, &missing], "missing.json"),
    ] {
        let out = symbench(
            &[&["compare", "--merge"][..], &files.iter().map(|p| arg(p)).collect::<Vec<_>>()].concat(),
        );
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{says}: {err}");
        assert!(err.contains(says), "{says}: {err}");
    }
}

/// The README's GNU parallel recipe: three slices at once, then the merge. `.ci/run` installs
/// `parallel` and sets `SYMBENCH_REQUIRE_GNU_PARALLEL=1`, so there a missing tool fails the test;
/// elsewhere it is skipped with a note (the sequential test above covers the merge itself).
#[test]
fn a_sweep_sharded_through_gnu_parallel_merges_to_the_unsharded_rows() {
    let available = Command::new("parallel").arg("--version").output().is_ok_and(|o| o.status.success());
    if !available {
        assert!(
            std::env::var_os("SYMBENCH_REQUIRE_GNU_PARALLEL").is_none(),
            "GNU parallel is required here (SYMBENCH_REQUIRE_GNU_PARALLEL is set) but `parallel` does not run"
        );
        eprintln!("skipped: GNU parallel is not installed (apt-get install parallel)");
        return;
    }
    let dir = temp_dir("gnu-parallel");
    let sweep: Vec<String> = sweep_args()[1..].to_vec();
    let command = format!(
        "{} compare {} --json --shard {{}}/3 > {}/shard-{{}}.json",
        env!("CARGO_BIN_EXE_symbench"),
        sweep.join(" "),
        dir.display()
    );
    let out = Command::new("parallel")
        .args(["--will-cite", "--halt", "now,fail=1", &command, ":::", "1", "2", "3"])
        .current_dir(root())
        .output()
        .expect("parallel runs");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let files: Vec<PathBuf> = (1..=3).map(|i| dir.join(format!("shard-{i}.json"))).collect();
    let merged =
        symbench(&[&["compare", "--merge"][..], &files.iter().map(|p| arg(p)).collect::<Vec<_>>()].concat());
    assert_eq!(merged.status.code(), Some(0), "{}", String::from_utf8_lossy(&merged.stderr));
    let whole = run(&with(sweep_args(), &["--json"]));
    assert_eq!(untimed(&json_of(&merged)), untimed(&json_of(&whole)));
}

#[test]
fn the_default_table_fits_100_columns_and_says_no_controller() {
    let worlds = [
        "paper-delay-free.toml",
        "paper-zoom-plan.toml",
        "arm-log-fine.toml",
        "arm-log-fine-time-delay.toml",
    ];
    let paths: Vec<PathBuf> = worlds.iter().map(|w| world(w)).collect();
    let mut args: Vec<&str> = vec!["compare"];
    args.extend(paths.iter().map(|p| arg(p)));
    args.extend(["--plant", "ode"]);
    let out = symbench(&args);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    for line in text.lines() {
        assert!(line.chars().count() <= 100, "{} columns: {line}", line.chars().count());
    }
    let row = |name: &str| {
        text.lines().find(|l| l.starts_with(&format!("{name} "))).unwrap_or_else(|| panic!("{text}"))
    };
    assert!(row("paper-delay-free").contains("no controller"), "{text}");
    assert!(row("paper-zoom-plan").contains("met 7.2 s"), "{text}");
    assert!(
        text.contains("own 1-thread pool, 2 at a time on 2 threads") || text.contains("-thread pool"),
        "{text}"
    );
    let picked = symbench(&[
        "compare",
        arg(&paths[0]),
        "--plant",
        "ode",
        "--columns",
        "variant,initial_winning,outcome",
    ]);
    let first = String::from_utf8_lossy(&picked.stdout).lines().next().unwrap_or_default().to_string();
    assert_eq!(first.split_whitespace().collect::<Vec<_>>(), ["variant", "init", "S"]);
    let bad = symbench(&["compare", arg(&paths[0]), "--columns", "variant,speed"]);
    let err = String::from_utf8_lossy(&bad.stderr);
    assert_eq!(bad.status.code(), Some(2), "{err}");
    assert!(err.contains("\"speed\"") && err.contains("build_secs"), "{err}");
}
