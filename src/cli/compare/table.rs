//! `compare`'s aligned table: the columns a reader compares first by default, fitting a
//! 100-column terminal for the shipped worlds; `--columns` picks others by their JSON names. The
//! notes under the table say what the seconds are and what the shortened names stand for.

use symbench::job::compare::{CompareRow, Compared};

use crate::cli::Failure;

/// The table's default columns, by JSON name (`check_violations` is added with `--check`).
pub const DEFAULT: [&str; 8] = [
    "variant",
    "states",
    "transitions",
    "build_secs",
    "synth_secs",
    "winning_share",
    "outcome",
    "guarantee_on_plant",
];

/// A column: its JSON name, its header, and how a row fills it.
struct Column {
    name: &'static str,
    header: &'static str,
    cell: fn(&CompareRow) -> String,
}

/// Every column, in the JSON's order.
const COLUMNS: [Column; 23] = [
    Column { name: "index", header: "#", cell: |r| r.index.to_string() },
    Column { name: "variant", header: "variant", cell: |r| r.variant.clone() },
    Column { name: "model", header: "model", cell: |r| r.model.to_string() },
    Column { name: "quantizer", header: "quantizer", cell: |r| r.quantizer.clone() },
    Column { name: "cells", header: "cells", cell: |r| r.cells.to_string() },
    Column { name: "states", header: "states", cell: |r| r.states.to_string() },
    Column { name: "inputs", header: "inputs", cell: |r| r.inputs.to_string() },
    Column { name: "transitions", header: "transitions", cell: |r| r.transitions.to_string() },
    Column { name: "mean_successors", header: "succ/pair", cell: |r| format!("{:.2}", r.mean_successors) },
    Column { name: "self_loops", header: "self-loops", cell: |r| r.self_loops.to_string() },
    Column { name: "build_secs", header: "build s", cell: |r| format!("{:.3}", r.build_secs) },
    Column { name: "synth_secs", header: "synth s", cell: |r| format!("{:.3}", r.synth_secs) },
    Column { name: "threads", header: "threads", cell: |r| r.threads.to_string() },
    Column { name: "winning", header: "winning", cell: |r| r.winning.to_string() },
    Column { name: "winning_share", header: "X won", cell: |r| format!("{:.0}%", 100.0 * r.winning_share) },
    Column { name: "initial_winning", header: "init", cell: |r| yes_no(r.initial_winning) },
    Column { name: "spec_met", header: "met", cell: |r| yes_no(r.spec_met) },
    Column { name: "outcome", header: "S", cell: specification },
    Column {
        name: "completion_secs",
        header: "met at s",
        cell: |r| optional(r.completion_secs.map(|t| format!("{t:.1}"))),
    },
    Column { name: "cells_visited", header: "visited", cell: |r| r.cells_visited.to_string() },
    Column { name: "guarantee_on_plant", header: "guarantee", cell: |r| r.guarantee_on_plant.to_string() },
    Column {
        name: "check_violations",
        header: "violations",
        cell: |r| optional(r.check_violations.map(|n| n.to_string())),
    },
    Column {
        name: "recording",
        header: "recording",
        cell: |r| optional(r.recording.as_ref().map(|p| p.display().to_string())),
    },
];

fn yes_no(b: bool) -> String {
    if b { "yes" } else { "no" }.to_string()
}

fn optional(s: Option<String>) -> String {
    s.unwrap_or_else(|| "-".to_string())
}

/// The specification's column: `met 12.6 s`, `no controller` when the initial state wins in no
/// mode (the run cannot start), or why the run stopped, in words.
fn specification(r: &CompareRow) -> String {
    if r.spec_met {
        return r.completion_secs.map_or_else(|| "met".to_string(), |t| format!("met {t:.1} s"));
    }
    if !r.initial_winning {
        return "no controller".to_string();
    }
    match r.outcome {
        "left_winning_domain" => "left domain",
        "left_state_set" => "left X",
        "left_abstraction" => "left model",
        "no_common_input" => "no common u",
        other => other,
    }
    .to_string()
}

/// The columns `--columns` names (each once), or the default; an unknown name is an error that
/// lists the allowed ones.
fn chosen(names: &[String], with_check: bool) -> Result<Vec<&'static Column>, Failure> {
    let defaults: Vec<String> = DEFAULT.iter().map(|s| s.to_string()).collect();
    let mut names = if names.is_empty() { defaults } else { names.to_vec() };
    if with_check && !names.iter().any(|n| n == "check_violations") {
        names.push("check_violations".into());
    }
    let listed = || COLUMNS.iter().map(|c| c.name).collect::<Vec<_>>().join(",");
    names
        .iter()
        .map(|name| {
            COLUMNS.iter().find(|c| c.name == name.trim()).ok_or_else(|| {
                Failure(anyhow::anyhow!("--columns: unknown column {name:?}; the columns are {}", listed()))
            })
        })
        .collect()
}

/// Checks `--columns` before any variant runs.
pub fn validate(names: &[String]) -> Result<(), Failure> {
    chosen(names, false).map(|_| ())
}

/// Prints the table and the notes under it. `sweep_keys` are the swept keys, which the variant
/// column shortens to their last segment when that stays unambiguous.
pub fn print(compared: &Compared, plant: &str, names: &[String], with_check: bool, sweep_keys: &[String]) {
    let Ok(columns) = chosen(names, with_check) else { return };
    let short = short_keys(sweep_keys);
    let header: Vec<String> = columns.iter().map(|c| c.header.to_string()).collect();
    let body = compared.rows.iter().map(|r| {
        columns
            .iter()
            .map(|c| if c.name == "variant" { shorten(&r.variant, &short) } else { (c.cell)(r) })
            .collect::<Vec<String>>()
    });
    let table: Vec<Vec<String>> = std::iter::once(header).chain(body).collect();
    for line in aligned(&table, &columns) {
        println!("{line}");
    }
    for note in notes(compared, plant, &columns, &short) {
        println!("{note}");
    }
}

/// The width the default table keeps to, so that a 100-column terminal shows each row on one line.
pub const FIT_COLUMNS: usize = 100;

/// The rows as lines: text columns left-aligned, figures right-aligned, two spaces apart, or one
/// where two would pass [`FIT_COLUMNS`].
fn aligned(table: &[Vec<String>], columns: &[&Column]) -> Vec<String> {
    let widths: Vec<usize> = (0..columns.len())
        .map(|c| table.iter().map(|row| row[c].chars().count()).max().unwrap_or(0))
        .collect();
    let wide = widths.iter().sum::<usize>() + 2 * widths.len().saturating_sub(1);
    let gap = if wide > FIT_COLUMNS { " " } else { "  " };
    let left = |c: usize| {
        matches!(
            columns[c].name,
            "variant" | "model" | "quantizer" | "outcome" | "guarantee_on_plant" | "recording"
        )
    };
    table
        .iter()
        .map(|row| {
            let cells: Vec<String> = row
                .iter()
                .zip(&widths)
                .enumerate()
                .map(|(c, (cell, w))| if left(c) { format!("{cell:<w$}") } else { format!("{cell:>w$}") })
                .collect();
            cells.join(gap).trim_end().to_string()
        })
        .collect()
}

/// Each swept key and its last segment, when no two keys share one (`state.quantizer.eta` ->
/// `eta`); keys whose last segment is ambiguous stay whole.
fn short_keys(keys: &[String]) -> Vec<(String, String)> {
    let last = |k: &str| k.rsplit('.').next().unwrap_or(k).to_string();
    keys.iter()
        .filter(|k| keys.iter().filter(|other| last(other) == last(k)).count() == 1 && last(k) != **k)
        .map(|k| (k.clone(), last(k)))
        .collect()
}

/// A variant's name with its swept keys shortened: `w[state.quantizer.eta=0.03]` -> `w[eta=0.03]`.
fn shorten(variant: &str, short: &[(String, String)]) -> String {
    let mut name = variant.to_string();
    for (key, last) in short {
        for before in ['[', ','] {
            name = name.replace(&format!("{before}{key}="), &format!("{before}{last}="));
        }
    }
    name
}

/// What the seconds are, what the columns mean, and the shortened keys.
fn notes(compared: &Compared, plant: &str, columns: &[&Column], short: &[(String, String)]) -> Vec<String> {
    let has = |name: &str| columns.iter().any(|c| c.name == name);
    let mut notes = Vec::new();
    if has("build_secs") || has("synth_secs") {
        notes.push(seconds_note(compared));
    }
    if has("winning_share") {
        notes.push("X won: the share of X's volume in cells that win in the first mode".to_string());
    }
    if has("outcome") || has("guarantee_on_plant") {
        notes.push(format!("S, guarantee: the closed loop on the {plant} plant"));
    }
    for (key, last) in short {
        notes.push(format!("{last} = {key}"));
    }
    notes
}

/// The seconds' meaning: each variant on a pool of its own, and how many ran at once.
fn seconds_note(c: &Compared) -> String {
    let mut note =
        format!("build s, synth s: seconds of each variant on its own {}-thread pool", c.threads_per_variant);
    if c.at_once > 1 {
        note.push_str(&format!(", {} at a time on {} threads", c.at_once, c.threads_in_all));
    }
    if c.at_once * c.threads_per_variant > c.threads_in_all {
        note.push_str(" (oversubscribed: they include waiting)");
    }
    note
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn swept_keys_shorten_only_when_unambiguous() {
        let keys = vec![
            "state.quantizer.eta".to_string(),
            "input.quantizer.eta".to_string(),
            "delays.alpha".to_string(),
        ];
        let short = short_keys(&keys);
        assert_eq!(short, [("delays.alpha".to_string(), "alpha".to_string())]);
        assert_eq!(
            shorten("w[state.quantizer.eta=0.1,delays.alpha=0.2]", &short),
            "w[state.quantizer.eta=0.1,alpha=0.2]"
        );
        let short = short_keys(&["state.quantizer.eta".to_string()]);
        assert_eq!(shorten("arm-log-fine[state.quantizer.eta=0.03]", &short), "arm-log-fine[eta=0.03]");
    }

    #[test]
    fn unknown_columns_list_the_allowed_ones() {
        let Err(Failure(e)) = chosen(&["variant".into(), "speed".into()], false) else { panic!("accepted") };
        let message = e.to_string();
        assert!(message.contains("\"speed\"") && message.contains("build_secs"), "{message}");
        assert_eq!(chosen(&[], true).map(|c| c.len()).ok(), Some(DEFAULT.len() + 1));
    }
}
