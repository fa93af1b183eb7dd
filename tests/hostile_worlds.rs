//! Hostile world files: a mutator over every shipped world (`worlds/*.toml`), at the TOML level
//! (delete a key, swap a value's type, extreme numbers, NaN and infinities, huge integers, empty
//! and wrongly sized arrays, unknown and duplicated keys) and at the byte level (flips,
//! truncation, inserted garbage). Each mutated text goes through `World::parse` and, when it is
//! accepted, through the cheap steps a command runs next (the over-approximation, a small
//! abstraction, the rod, both plants and one period of each); every case runs under
//! `catch_unwind` in its own thread with a time limit, so that a panic or a hang is reported with
//! the text that caused it. Every rejection must name the file, and the key when it is about one
//! (see [`judge`]).
//!
//! The default suite runs a modest proptest from a fixed seed (`SYMBENCH_PROPTEST_SEED`, default
//! 7; proptest shrinks a failing case to a small one).
//! The long fuzz is ignored by default and runs for `SYMBENCH_FUZZ_SECS` seconds (default 60)
//! from seed `SYMBENCH_FUZZ_SEED` (default 1), printing the executions, how many were accepted
//! and rejected, and the distinct error kinds:
//!
//! ```sh
//! SYMBENCH_FUZZ_SECS=600 cargo test --release --test hostile_worlds -- --ignored --nocapture
//! ```

mod common;

use std::cell::RefCell;
use std::collections::BTreeMap;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use proptest::prelude::*;
use proptest::test_runner::RngSeed;
use symbench::Error;
use symbench::abstraction::InputId;
use symbench::job::synthesize::{build, overapproximation};
use symbench::math::SplitMix64;
use symbench::plant::PlantKind;
use symbench::world::World;
use toml::{Table, Value};

/// The longest a case may take before it counts as a hang.
const CASE_LIMIT: Duration = Duration::from_secs(10);
/// A world is abstracted in full only up to this many (cell, input) pairs...
const MAX_BUILD_PAIRS: usize = 20_000;
/// ...and this many RK4 substeps over all pairs, so that a case stays cheap.
const MAX_BUILD_SUBSTEPS: usize = 2_000_000;
/// The plants are advanced one period only up to this many physics steps.
const MAX_PLANT_STEPS: f64 = 20_000.0;
/// The over-approximation precomputes one growth map per input: only up to this many.
const MAX_OVER_INPUTS: usize = 100_000;

/// The tables a world file has; a rejection's key must start with one of them.
const TABLES: [&str; 9] =
    ["system", "state", "input", "abstraction", "check", "spec", "simulation", "plant", "delays"];

/// Replacement values, as TOML text: type swaps, extremes, non-finite numbers, wrong shapes.
const RAW_VALUES: &[&str] = &[
    "0",
    "-0.0",
    "0.0",
    "-1",
    "-1.5",
    "1e308",
    "-1e308",
    "1e-308",
    "5e-324",
    "nan",
    "-nan",
    "inf",
    "-inf",
    "\"NaN\"",
    "\"inf\"",
    "9223372036854775807",
    "-9223372036854775808",
    "99999999999999999999999",
    "4294967296",
    "16777217",
    "\"x\"",
    "\"\"",
    "true",
    "false",
    "[]",
    "[1.0]",
    "[1.0, 2.0, 3.0]",
    "[[1.0, 2.0]]",
    "[\"a\"]",
    "{}",
    "{ lo = [0.0, 0.0], hi = [1.0, 1.0] }",
    "1979-05-27T07:32:00Z",
    "\"uniform\"",
    "\"logarithmic\"",
    "\"zoom\"",
    "\"arm\"",
    "\"vehicle\"",
    "\"dcdc\"",
    "\"paper\"",
    "\"sound\"",
    "\"plan\"",
    "\"per-cell\"",
    "\"global\"",
    "\"q\"",
    "\"clip\"",
    "\"scots\"",
    "\"cover-x\"",
    "\"S3\"",
    "\"constant\"",
    "{ kind = \"zoom\", lambda_delta = 1e-9, m_max = 4000000000 }",
    "{ kind = \"uniform\", eta = 1e-7 }",
    "{ kind = \"logarithmic\", eta = 0.999999, d = 1e-300 }",
    "{ times_secs = [-1.0, 0.0], states = [[0.0, 0.0], [0.0, 0.0]] }",
];

/// Keys added to tables: misspellings, and real keys of other tables and kinds.
const ADDED_KEYS: &[&str] = &[
    "etaa",
    "foo",
    "a",
    "d",
    "eta",
    "lambda_delta",
    "m_max",
    "phi",
    "target",
    "targets",
    "xc",
    "m",
    "lipschitz",
    "refine",
    "kind",
    "lo",
    "hi",
    "cell_at",
    "region",
    "min_width",
    "label",
    "delay_segments",
    "delay_level_step",
    "initial_history",
    "pattern",
    "repeat",
    "",
];

/// Bytes inserted by the byte-level mutations.
const GARBAGE: &[&[u8]] = &[
    b"\0",
    b"\"",
    b"[",
    b"]]",
    b"=",
    b"\n[",
    b"{",
    b"\xef\xbb\xbf",
    b"\xc3\xa9",
    b"\xff\xfe",
    b"\n[[state.refine]]\n",
    b" = = ",
    b"'''",
    b"\"\"\"",
    b"\r",
    b"\t",
    b"#",
    b"\\u0000",
    b"1e999",
    b"\n[spec]\n",
];

/// One mutation; the numbers pick a key, a value, a position, modulo what the text offers.
#[derive(Debug, Clone, Copy)]
enum Op {
    /// Remove the key (or array element) at path `.0`.
    Delete(usize),
    /// Replace the value at path `.0` by `RAW_VALUES[.1]`, or by the original value negated, or
    /// by the array with its last element dropped or its first repeated.
    Set(usize, usize),
    /// Add `ADDED_KEYS[.1] = RAW_VALUES[.2]` to the table at path `.0`.
    Add(usize, usize, usize),
    /// Repeat the key-value line `.0` of the text (a duplicate key).
    Duplicate(usize),
    /// XOR the byte at `.0` with `.1` (not zero).
    Flip(usize, u8),
    /// Cut the text at `.0`.
    Truncate(usize),
    /// Insert `GARBAGE[.1]` at `.0`.
    Insert(usize, usize),
}

impl Op {
    fn is_bytes(self) -> bool {
        matches!(self, Op::Flip(..) | Op::Truncate(_) | Op::Insert(..))
    }
}

/// A mutated world: its text and the dotted keys the TOML-level mutations touched.
struct Mutant {
    text: String,
    /// The keys mutated, each with whether the mutation leaves a value that is wrong on its own
    /// (a wrong type, a non-finite number, an unknown or duplicated key), which the error must
    /// then name.
    keys: Vec<(String, bool)>,
    /// Whether a byte-level mutation was applied (the text may then be anything).
    bytes: bool,
}

/// A path segment: a table key or an array index.
#[derive(Debug, Clone)]
enum Seg {
    Key(String),
    Index(usize),
}

fn dotted(path: &[Seg]) -> String {
    let mut s = String::new();
    for seg in path {
        match seg {
            Seg::Key(k) if s.is_empty() => s.push_str(k),
            Seg::Key(k) => {
                s.push('.');
                s.push_str(k);
            }
            Seg::Index(i) => s.push_str(&format!("[{i}]")),
        }
    }
    s
}

/// Every path in the document, tables before their contents.
fn paths(table: &Table) -> Vec<Vec<Seg>> {
    fn walk(value: &Value, path: Vec<Seg>, out: &mut Vec<Vec<Seg>>) {
        out.push(path.clone());
        match value {
            Value::Table(t) => {
                for (k, v) in t {
                    let mut p = path.clone();
                    p.push(Seg::Key(k.clone()));
                    walk(v, p, out);
                }
            }
            Value::Array(a) => {
                for (i, v) in a.iter().enumerate() {
                    let mut p = path.clone();
                    p.push(Seg::Index(i));
                    walk(v, p, out);
                }
            }
            _ => {}
        }
    }
    let mut out = Vec::new();
    for (k, v) in table {
        walk(v, vec![Seg::Key(k.clone())], &mut out);
    }
    out
}

fn get_mut<'v>(table: &'v mut Table, path: &[Seg]) -> Option<&'v mut Value> {
    let (Seg::Key(first), rest) = path.split_first()? else { return None };
    let mut here = table.get_mut(first)?;
    for seg in rest {
        here = match (seg, here) {
            (Seg::Key(k), Value::Table(t)) => t.get_mut(k)?,
            (Seg::Index(i), Value::Array(a)) => a.get_mut(*i)?,
            _ => return None,
        };
    }
    Some(here)
}

fn delete(table: &mut Table, path: &[Seg]) -> bool {
    let Some((last, parent)) = path.split_last() else { return false };
    if parent.is_empty() {
        return matches!(last, Seg::Key(k) if table.remove(k).is_some());
    }
    match (last, get_mut(table, parent)) {
        (Seg::Key(k), Some(Value::Table(t))) => t.remove(k).is_some(),
        (Seg::Index(i), Some(Value::Array(a))) if *i < a.len() => {
            a.remove(*i);
            true
        }
        _ => false,
    }
}

/// The placeholder a raw value is spliced in for after serialization.
fn placeholder(n: usize) -> String {
    format!("@@HOSTILE{n}@@")
}

/// The replacement for `Set(_, pick)` of `old`: the raw TOML text and whether it is wrong on its
/// own (not a finite value of the old value's type).
fn replacement(old: &Value, pick: usize) -> (String, bool) {
    let n = RAW_VALUES.len();
    match (pick % (n + 3)).checked_sub(n) {
        None => {
            let raw = RAW_VALUES[pick % (n + 3)];
            let same_type = match toml::from_str::<Table>(&format!("v = {raw}"))
                .ok()
                .and_then(|t| t.get("v").cloned())
            {
                Some(Value::Float(f)) => f.is_finite() && matches!(old, Value::Float(_) | Value::Integer(_)),
                Some(Value::Integer(_)) => matches!(old, Value::Float(_) | Value::Integer(_)),
                // Another string is another name (of a kind, a rule): wrong only in context.
                Some(v) => v.same_type(old),
                None => false,
            };
            (raw.to_string(), !same_type)
        }
        Some(0) => match old {
            Value::Float(f) => (Value::Float(-f).to_string(), false),
            Value::Integer(i) => (format!("{}", -(*i as i128)), false),
            other => (other.to_string(), false),
        },
        Some(k) => match old {
            Value::Array(a) if !a.is_empty() => {
                let mut a = a.clone();
                if k == 1 {
                    a.pop();
                } else {
                    a.push(a[0].clone());
                }
                (Value::Array(a).to_string(), false)
            }
            other => (Value::Array(vec![other.clone()]).to_string(), true),
        },
    }
}

/// Applies the TOML-level ops to `text`; `None` when the text is not a TOML table any more.
fn mutate_toml(text: &str, ops: &[Op], keys: &mut Vec<(String, bool)>) -> Option<String> {
    let mut doc: Table = toml::from_str(text).ok()?;
    let mut raws = Vec::new();
    for op in ops {
        let all = paths(&doc);
        if all.is_empty() {
            break;
        }
        match *op {
            Op::Delete(p) => {
                let path = &all[p % all.len()];
                if delete(&mut doc, path) {
                    keys.push((dotted(path), false));
                }
            }
            Op::Set(p, pick) => {
                let path = &all[p % all.len()];
                let Some(slot) = get_mut(&mut doc, path) else { continue };
                let (raw, wrong) = replacement(slot, pick);
                *slot = Value::String(placeholder(raws.len()));
                raws.push(raw);
                keys.push((dotted(path), wrong));
            }
            Op::Add(p, name, pick) => {
                let tables: Vec<_> = all
                    .iter()
                    .filter(|p| matches!(get_mut(&mut doc, p), Some(Value::Table(_))))
                    .cloned()
                    .collect();
                let Some(path) = tables.get(p % tables.len().max(1)) else { continue };
                let name = ADDED_KEYS[name % ADDED_KEYS.len()];
                if let Some(Value::Table(t)) = get_mut(&mut doc, path)
                    && !t.contains_key(name)
                {
                    t.insert(name.to_string(), Value::String(placeholder(raws.len())));
                    raws.push(RAW_VALUES[pick % RAW_VALUES.len()].to_string());
                    keys.push((format!("{}.{name}", dotted(path)), true));
                }
            }
            _ => {}
        }
    }
    let mut out = toml::to_string(&doc).ok()?;
    for (n, raw) in raws.iter().enumerate() {
        out = out.replacen(&format!("\"{}\"", placeholder(n)), raw, 1);
    }
    Some(out)
}

/// Repeats the `line`-th `key = value` line of `text`; returns the key's name.
fn duplicate_line(text: &mut String, line: usize) -> Option<String> {
    let lines: Vec<&str> = text.lines().collect();
    let candidates: Vec<usize> = (0..lines.len())
        .filter(|&i| {
            let l = lines[i].trim_start();
            // A whole value on the line, so that the copy is a duplicate key, not a syntax error.
            let balanced = |open: char, close: char| l.matches(open).count() == l.matches(close).count();
            !l.starts_with('#')
                && !l.starts_with('[')
                && l.contains(" = ")
                && balanced('[', ']')
                && balanced('{', '}')
        })
        .collect();
    let i = *candidates.get(line % candidates.len().max(1))?;
    let name = lines[i].split('=').next()?.trim().to_string();
    let mut out: Vec<&str> = lines.clone();
    out.insert(i + 1, lines[i]);
    *text = out.join("\n") + "\n";
    Some(name)
}

/// Applies a byte-level op.
fn mutate_bytes(text: &str, op: Op) -> String {
    let mut bytes = text.as_bytes().to_vec();
    let len = bytes.len().max(1);
    match op {
        Op::Flip(p, mask) => {
            if let Some(b) = bytes.get_mut(p % len) {
                *b ^= mask.max(1);
            }
        }
        Op::Truncate(p) => bytes.truncate(p % len),
        Op::Insert(p, g) => {
            let at = (p % len).min(bytes.len());
            bytes.splice(at..at, GARBAGE[g % GARBAGE.len()].iter().copied());
        }
        _ => {}
    }
    String::from_utf8_lossy(&bytes).into_owned()
}

/// The world text with `ops` applied in order: the TOML-level ones first, then duplicates, then
/// the byte-level ones.
fn mutate(text: &str, ops: &[Op]) -> Mutant {
    let mut keys = Vec::new();
    let toml_ops: Vec<Op> =
        ops.iter().copied().filter(|o| matches!(o, Op::Delete(_) | Op::Set(..) | Op::Add(..))).collect();
    let mut out = if toml_ops.is_empty() {
        text.to_string()
    } else {
        mutate_toml(text, &toml_ops, &mut keys).unwrap_or_else(|| text.to_string())
    };
    for op in ops {
        if let Op::Duplicate(line) = *op
            && let Some(name) = duplicate_line(&mut out, line)
        {
            keys.push((name, true));
        }
    }
    let mut bytes = false;
    for op in ops.iter().filter(|o| o.is_bytes()) {
        out = mutate_bytes(&out, *op);
        bytes = true;
    }
    Mutant { text: out, keys, bytes }
}

/// What a case came to.
enum Outcome {
    Accepted,
    /// Rejected with this error kind (for the statistics).
    Rejected(String),
    /// A panic, a hang, or a rejection that does not name the file or the key.
    Failure(String),
}

thread_local! {
    /// Set while a case runs: its panics are recorded here instead of printed.
    static PANIC: RefCell<Option<String>> = const { RefCell::new(None) };
    static IN_CASE: RefCell<bool> = const { RefCell::new(false) };
}

/// A panic hook that records the panics of cases (message and location) and leaves every other
/// panic to the default hook, so that the other tests' failures still print.
fn install_hook() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let default = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if IN_CASE.with(|c| *c.borrow()) {
                PANIC.with(|p| *p.borrow_mut() = Some(info.to_string()));
            } else {
                default(info);
            }
        }));
    });
}

/// Runs one case in its own thread under `catch_unwind` and the time limit.
fn run_case(file: &Path, text: &str) -> std::result::Result<std::result::Result<(), Error>, String> {
    install_hook();
    let (send, recv) = mpsc::channel();
    let (file, text) = (file.to_path_buf(), text.to_string());
    std::thread::spawn(move || {
        IN_CASE.with(|c| *c.borrow_mut() = true);
        let result = catch_unwind(AssertUnwindSafe(|| exercise(&file, &text)));
        let report = result.map_err(|_| PANIC.with(|p| p.borrow_mut().take()).unwrap_or_default());
        let _ = send.send(report);
    });
    match recv.recv_timeout(CASE_LIMIT) {
        Ok(Ok(result)) => Ok(result),
        Ok(Err(panic)) => Err(format!("panic: {panic}")),
        Err(_) => Err(format!("hang: no result within {} s", CASE_LIMIT.as_secs())),
    }
}

/// Parses the text and, when it is accepted, runs the cheap steps a command would run next.
fn exercise(file: &Path, text: &str) -> std::result::Result<(), Error> {
    let world = World::parse(text, file)?;
    let _ = (world.is_sound(), world.partition.n_cells(), world.inputs.n_inputs());
    let _ = world.spec.as_ref().map(|s| (s.rounded.clone(), s.initial_state.len()));
    let pairs = world.partition.n_cells().saturating_mul(world.inputs.n_inputs());
    if world.inputs.n_inputs() <= MAX_OVER_INPUTS {
        let over = overapproximation(&world)?;
        let substeps = pairs.saturating_mul(world.abstraction.nominal_substeps);
        if world.time_delay.is_none() && pairs <= MAX_BUILD_PAIRS && substeps <= MAX_BUILD_SUBSTEPS {
            // What `abstract` runs: the over-approximation again, then the store.
            let built = build(&world)?;
            let _ = (built.stats(), over.params());
        }
    }
    if world.arm().is_ok() && world.spec.is_some() {
        let steps = world.abstraction.tau_secs / world.simulation.dt_secs;
        for kind in [PlantKind::Ode, PlantKind::Rapier] {
            let mut plant = world.plant(kind)?;
            if steps <= MAX_PLANT_STEPS {
                let u = world.inputs.input(InputId(0)).to_vec();
                let mut samples = Vec::new();
                match plant.advance(&u, world.abstraction.tau_secs, &mut samples) {
                    // A run's outcome (exit 1), not a rejection.
                    Err(Error::Diverged { .. } | Error::NonFinite { .. }) | Ok(()) => {}
                    Err(e) => return Err(e),
                }
            }
        }
        world.rod()?;
    }
    Ok(())
}

/// Whether the key `named` is the mutated key `mutated`, inside it, or a table around it.
fn related(named: &str, mutated: &str) -> bool {
    let under = |long: &str, short: &str| {
        long.strip_prefix(short).is_some_and(|rest| rest.is_empty() || rest.starts_with(['.', '[']))
    };
    under(named, mutated) || under(mutated, named)
}

/// The last name of a dotted key (`state.axes[0].eta` -> `eta`).
fn last_name(key: &str) -> &str {
    let name = key.rsplit('.').next().unwrap_or(key);
    name.split('[').next().unwrap_or(name)
}

/// Whether `word` appears in `text` as a whole word.
fn has_word(text: &str, word: &str) -> bool {
    let ident = |c: char| c.is_alphanumeric() || c == '_';
    text.match_indices(word).any(|(i, _)| {
        let before = text[..i].chars().next_back().is_none_or(|c| !ident(c));
        let after = text[i + word.len()..].chars().next().is_none_or(|c| !ident(c));
        before && after
    })
}

/// Judges a rejection of `mutant` (parsed as `file`): the message names the file; a world error
/// names a key of a world table; a parser error about a mutated key names that key (or a table
/// around it, or a key inside it); a world error after a mutation whose value is wrong on its own
/// names the mutated key's last name in its message. A parser error without a key is allowed only
/// after a byte-level mutation (a syntax error need not be about a key).
fn judge(file: &Path, mutant: &Mutant, error: &Error) -> std::result::Result<String, String> {
    let shown = error.to_string();
    if !shown.contains(&file.display().to_string()) {
        return Err(format!("the message does not name the file: {shown}"));
    }
    let key = match error {
        Error::ParseWorld { key, .. } => key.clone(),
        Error::InvalidWorld { key, .. } => Some(key.clone()),
        Error::MissingSection { section, .. } => Some(section.clone()),
        // Building the model integrates the dynamics: the message names the keys to check.
        Error::NonFinite { .. } => return Ok("NonFinite (building the abstraction)".into()),
        other => return Err(format!("not a world error ({other:?}): {shown}")),
    };
    let Some(key) = key else {
        return if mutant.bytes {
            Ok("ParseWorld (syntax)".into())
        } else {
            Err(format!("no key named: {shown}"))
        };
    };
    if !TABLES.iter().any(|t| related(&key, t)) && !mutant.bytes {
        return Err(format!("the key `{key}` is not a world key: {shown}"));
    }
    let kind = error_kind(error, &key);
    if mutant.bytes || mutant.keys.is_empty() {
        return Ok(kind);
    }
    let parse_error = matches!(error, Error::ParseWorld { .. });
    if parse_error && !mutant.keys.iter().any(|(k, _)| related(&key, k) || last_name(&key) == last_name(k)) {
        return Err(format!(
            "the parser's error names `{key}`, not a mutated key {:?}: {shown}",
            mutant.keys
        ));
    }
    if !parse_error && mutant.keys.len() == 1 {
        let (mutated, wrong) = &mutant.keys[0];
        if *wrong && !related(&key, mutated) && !has_word(&shown, last_name(mutated)) {
            return Err(format!("the error does not name the mutated key `{mutated}`: {shown}"));
        }
    }
    Ok(kind)
}

/// The kind of a rejection, for the statistics: the variant with the key (indices as `[i]`), or
/// with the parser's description (its key may be garbage after a byte-level mutation).
fn error_kind(error: &Error, key: &str) -> String {
    let mut key = key.to_string();
    for d in '0'..='9' {
        key = key.replace(d, "");
    }
    let key = key.replace("[]", "[i]");
    match error {
        Error::ParseWorld { message, .. } => {
            let what = message.lines().last().unwrap_or_default();
            format!("ParseWorld: {}", what.split([':', '`', '"']).next().unwrap_or_default().trim())
        }
        Error::InvalidWorld { .. } => format!("InvalidWorld {key}"),
        _ => format!("MissingSection {key}"),
    }
}

/// The shipped worlds: (file as passed to the parser, text).
fn shipped() -> Vec<(PathBuf, String)> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(common::root().join("worlds"))
        .expect("worlds/")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    files.sort();
    files
        .into_iter()
        .map(|p| {
            let text = std::fs::read_to_string(&p).expect("read world");
            (PathBuf::from("worlds").join(p.file_name().expect("name")), text)
        })
        .collect()
}

/// Runs `ops` on the world `which`; the outcome with the mutated text in any failure.
fn case(worlds: &[(PathBuf, String)], which: usize, ops: &[Op]) -> Outcome {
    let (file, text) = &worlds[which % worlds.len()];
    let mutant = mutate(text, ops);
    let report = |what: String| {
        Outcome::Failure(format!(
            "{what}\n  world {}, ops {ops:?}\n--- mutated text ---\n{}\n---",
            file.display(),
            mutant.text
        ))
    };
    match run_case(file, &mutant.text) {
        Err(what) => report(what),
        Ok(Ok(())) => Outcome::Accepted,
        Ok(Err(e)) => match judge(file, &mutant, &e) {
            Ok(kind) => Outcome::Rejected(kind),
            Err(what) => report(what),
        },
    }
}

fn op_strategy() -> impl Strategy<Value = Op> {
    let n = 1usize << 16;
    // Mostly TOML-level: a byte-level mutation mostly makes a syntax error.
    prop_oneof![
        2 => (0..n).prop_map(Op::Delete),
        5 => (0..n, 0..n).prop_map(|(p, v)| Op::Set(p, v)),
        2 => (0..n, 0..n, 0..n).prop_map(|(p, k, v)| Op::Add(p, k, v)),
        1 => (0..n).prop_map(Op::Duplicate),
        1 => (0..n, any::<u8>()).prop_map(|(p, m)| Op::Flip(p, m)),
        1 => (0..n).prop_map(Op::Truncate),
        1 => (0..n, 0..n).prop_map(|(p, g)| Op::Insert(p, g)),
    ]
}

/// A seeded op, for the long fuzz (the same kinds as [`op_strategy`]).
fn random_op(rng: &mut SplitMix64) -> Op {
    let mut n = || (rng.next_u64() % (1 << 16)) as usize;
    match n() % 13 {
        0..=1 => Op::Delete(n()),
        2..=6 => Op::Set(n(), n()),
        7..=8 => Op::Add(n(), n(), n()),
        9 => Op::Duplicate(n()),
        10 => Op::Flip(n(), (n() % 255 + 1) as u8),
        11 => Op::Truncate(n()),
        _ => Op::Insert(n(), n()),
    }
}

proptest! {
    // A fixed seed: the default suite gates every commit, so it replays the same 256 cases each
    // time; new cases come from the long fuzz and from `SYMBENCH_PROPTEST_SEED`, and every
    // failure they find is fixed and pinned by a test of its own.
    #![proptest_config(ProptestConfig {
        cases: 256,
        failure_persistence: None,
        rng_seed: RngSeed::Fixed(env("SYMBENCH_PROPTEST_SEED", 7)),
        ..ProptestConfig::default()
    })]
    /// No mutation of a shipped world panics or hangs, and every rejection names the file and the
    /// key.
    #[test]
    fn mutated_worlds_are_rejected_cleanly(which in 0usize..64, ops in proptest::collection::vec(op_strategy(), 1..4)) {
        let worlds = &*WORLDS;
        if let Outcome::Failure(what) = case(worlds, which, &ops) {
            prop_assert!(false, "{}", what);
        }
    }
}

/// A number from the environment, or `default`.
fn env(name: &str, default: u64) -> u64 {
    std::env::var(name).ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}

static WORLDS: std::sync::LazyLock<Vec<(PathBuf, String)>> = std::sync::LazyLock::new(shipped);

/// The extreme numbers (±1e308, ±inf, NaN, 0) in every value of every shipped world, one at a
/// time: the deterministic sweep that pins what the fuzz found (an obstacle reaching to 1e308
/// overflowed the index arithmetic of `Axis::cells_meeting`).
#[test]
fn every_value_of_every_world_survives_the_extremes() {
    let worlds = &*WORLDS;
    let extremes: Vec<usize> = ["1e308", "-1e308", "inf", "nan", "0"]
        .iter()
        .map(|v| RAW_VALUES.iter().position(|r| r == v).expect("a raw value"))
        .collect();
    let mut failures = Vec::new();
    for which in 0..worlds.len() {
        let doc: Table = toml::from_str(&worlds[which].1).expect("toml");
        for p in 0..paths(&doc).len() {
            for v in &extremes {
                if let Outcome::Failure(what) = case(worlds, which, &[Op::Set(p, *v)]) {
                    failures.push(what.lines().take(3).collect::<Vec<_>>().join(" | "));
                }
            }
        }
    }
    assert!(failures.is_empty(), "{} failures:\n{}", failures.len(), failures.join("\n"));
}

/// Every single TOML-level mutation of every key of the paper world, one by one (the
/// deterministic core of the mutator).
#[test]
fn every_key_of_the_paper_world_survives_every_kind_of_value() {
    let worlds = &*WORLDS;
    let which = worlds.iter().position(|(f, _)| f.ends_with("paper-zoom.toml")).expect("paper-zoom");
    let doc: Table = toml::from_str(&worlds[which].1).expect("toml");
    let n_paths = paths(&doc).len();
    let mut failures = Vec::new();
    for p in 0..n_paths {
        let ops = [Op::Delete(p)].into_iter().chain((0..RAW_VALUES.len() + 3).map(|v| Op::Set(p, v)));
        for op in ops {
            if let Outcome::Failure(what) = case(worlds, which, &[op]) {
                failures.push(what);
            }
        }
    }
    let heads: Vec<String> =
        failures.iter().map(|f| f.lines().take(2).collect::<Vec<_>>().join(" | ")).collect();
    assert!(
        failures.is_empty(),
        "{} failures:\n{}\nthe first in full:\n{}",
        failures.len(),
        heads.join("\n"),
        failures[0]
    );
}

/// The long fuzz: `SYMBENCH_FUZZ_SECS` seconds (default 60) of seeded mutations from
/// `SYMBENCH_FUZZ_SEED` (default 1); prints the counts and the distinct error kinds, and fails
/// if any case panicked, hung or was rejected without naming the file or the key.
#[test]
#[ignore = "long: SYMBENCH_FUZZ_SECS=600 cargo test --release --test hostile_worlds -- --ignored --nocapture"]
fn fuzz_for_a_while() {
    let (secs, seed) = (env("SYMBENCH_FUZZ_SECS", 60), env("SYMBENCH_FUZZ_SEED", 1));
    let worlds = &*WORLDS;
    let mut rng = SplitMix64::new(seed);
    let (start, mut executions, mut accepted) = (Instant::now(), 0u64, 0u64);
    let mut kinds: BTreeMap<String, u64> = BTreeMap::new();
    let mut failures = Vec::new();
    while start.elapsed() < Duration::from_secs(secs) && failures.len() < 20 {
        let which = (rng.next_u64() % worlds.len() as u64) as usize;
        let n_ops = 1 + (rng.next_u64() % 3) as usize;
        let ops: Vec<Op> = (0..n_ops).map(|_| random_op(&mut rng)).collect();
        executions += 1;
        match case(worlds, which, &ops) {
            Outcome::Accepted => accepted += 1,
            Outcome::Rejected(kind) => *kinds.entry(kind).or_default() += 1,
            Outcome::Failure(what) => {
                let hang = what.starts_with("hang");
                failures.push(what);
                if hang {
                    break; // the hung thread keeps a core busy: stop here
                }
            }
        }
    }
    let rejected: u64 = kinds.values().sum();
    println!(
        "hostile worlds: seed {seed}, {:.0} s, {executions} executions, {accepted} accepted, {rejected} rejected, {} failures",
        start.elapsed().as_secs_f64(),
        failures.len()
    );
    println!("{} distinct error kinds (variant, key, parser message):", kinds.len());
    for (kind, count) in &kinds {
        println!("{count:>9}  {kind}");
    }
    for f in &failures {
        println!("FAILURE: {f}");
    }
    assert!(failures.is_empty(), "{} failures, printed above", failures.len());
}
