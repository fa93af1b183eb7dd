//! Sweeps past one machine: the I-th of N slices of a sweep's variants (`compare --shard I/N`)
//! and the merge of the slices' rows (`compare --merge`).
//!
//! There is no scheduler here: each slice is one command, which GNU parallel, a Slurm job array
//! or a shell loop runs where it likes. What this module owns is that the slices are disjoint
//! and deterministic, that each slice's output says which sweep and which slice it is, and that
//! the merge refuses anything but every slice of one sweep, each once and complete, putting the
//! rows back in the order of the unsharded sweep.

use std::fmt;
use std::path::{Path, PathBuf};

use super::Variant;
use crate::error::{Error, Result};
use crate::output::{FNV_OFFSET, fnv1a64};
use crate::plant::PlantKind;

/// The `index`-th of `count` slices of a sweep (1-based, as `--shard I/N` and Slurm's array task
/// ids count). Slice I takes the variants whose 0-based position p in the sweep has
/// p mod N = I - 1: neighbouring variants of a sweep cost alike (they share the value of the
/// slowest key), so dealing them out in turn balances the slices better than cutting the sweep
/// into runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    index: usize,
    count: usize,
}

impl Shard {
    /// The whole sweep, `1/1`.
    pub const WHOLE: Shard = Shard { index: 1, count: 1 };

    /// Slice `index` of `count`; an error unless 1 <= index <= count.
    pub fn new(index: usize, count: usize) -> Result<Shard> {
        if count == 0 {
            return Err(Error::invalid(
                "--shard",
                format!("{index}/{count}: the number of shards N must be at least 1"),
            ));
        }
        if index == 0 || index > count {
            return Err(Error::invalid(
                "--shard",
                format!(
                    "{index}/{count}: the shard I must be one of 1..={count} (shards count from 1, as Slurm array ids)"
                ),
            ));
        }
        Ok(Shard { index, count })
    }

    /// Parses `I/N`.
    pub fn parse(text: &str) -> Result<Shard> {
        let number = |part: &str| part.trim().parse::<usize>().ok();
        match text.split_once('/').map(|(i, n)| (number(i), number(n))) {
            Some((Some(index), Some(count))) => Shard::new(index, count),
            _ => Err(Error::invalid(
                "--shard",
                format!("{text:?} is not I/N (for example 2/8: the second of eight slices)"),
            )),
        }
    }

    /// The slice's number, from 1.
    pub fn index(self) -> usize {
        self.index
    }

    /// How many slices the sweep is cut into.
    pub fn count(self) -> usize {
        self.count
    }

    /// Whether the variant at 0-based `position` of the sweep belongs to this slice.
    pub fn takes(self, position: usize) -> bool {
        position % self.count == self.index - 1
    }

    /// The positions of a sweep of `variants` that this slice takes, in order.
    pub fn positions(self, variants: usize) -> impl Iterator<Item = usize> {
        (self.index - 1..variants).step_by(self.count)
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// What a sweep is, as its every slice reports it.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct Sweep {
    /// 16 hex digits of 64-bit FNV-1a over the plant, whether `check` runs, and every variant's
    /// name, world text and overrides, in order ([`sweep_id`]).
    pub id: String,
    /// Variants in the whole sweep.
    pub variants: usize,
    /// The slice this output holds.
    #[serde(serialize_with = "display")]
    pub shard: Shard,
}

fn display<S: serde::Serializer>(shard: &Shard, s: S) -> std::result::Result<S::Ok, S::Error> {
    s.collect_str(shard)
}

/// The identity of a sweep. The slices of one sweep agree on it on any host (it hashes world
/// texts, not paths); another world text, key, value, order, plant or `--check` gives another.
pub fn sweep_id(variants: &[Variant], plant: PlantKind, check: bool) -> String {
    let mut hash = fnv1a64(FNV_OFFSET, plant.name().as_bytes());
    hash = fnv1a64(hash, &[u8::from(check)]);
    // Each part's length before its bytes, so that no two different lists give the same bytes.
    let mut part = |text: &str| {
        hash = fnv1a64(hash, &(text.len() as u64).to_le_bytes());
        hash = fnv1a64(hash, text.as_bytes());
    };
    for v in variants {
        part(&v.name);
        part(&v.text);
        for o in &v.overrides {
            part(&o.key);
            part(&o.value);
        }
    }
    format!("{hash:016x}")
}

/// The rows of one slice's output, read back for [`merge`]: a JSON row object or a CSV line.
#[derive(Debug, Clone, PartialEq)]
pub struct ShardOutput<R> {
    /// The file it was read from (for errors).
    pub file: PathBuf,
    /// The sweep and slice it says it is.
    pub sweep: Sweep,
    /// Whether it says a signal interrupted it.
    pub interrupted: bool,
    /// Each row with its 0-based position in the sweep.
    pub rows: Vec<(usize, R)>,
}

/// The slices of one sweep joined: its identity and every row, in the sweep's order.
#[derive(Debug, Clone, PartialEq)]
pub struct Merged<R> {
    /// The sweep (its shard is [`Shard::WHOLE`]).
    pub sweep: Sweep,
    /// The rows, by position.
    pub rows: Vec<R>,
}

/// Joins the outputs of every slice of one sweep. Refused, naming the files: outputs of
/// different sweeps, of different cuts (3 slices against 4), a slice given twice or missing,
/// an interrupted slice, and a slice whose rows are not exactly those it takes (a file cut
/// short).
pub fn merge<R>(outputs: Vec<ShardOutput<R>>) -> Result<Merged<R>> {
    let Some(first) = outputs.first() else {
        return Err(Error::invalid(
            "--merge",
            "needs the outputs of the slices (one file per `--shard I/N`)",
        ));
    };
    let (id, variants, count) = (first.sweep.id.clone(), first.sweep.variants, first.sweep.shard.count());
    let first_file = first.file.clone();
    let mut seen: Vec<Option<PathBuf>> = vec![None; count];
    let mut slots: Vec<Option<R>> = (0..variants).map(|_| None).collect();
    for output in outputs {
        same_sweep(&output, &first_file, &id, variants, count)?;
        let shard = output.sweep.shard;
        if let Some(earlier) = seen[shard.index() - 1].replace(output.file.clone()) {
            return Err(merge_error(
                &output.file,
                format!("shard {shard} again (also in {})", earlier.display()),
            ));
        }
        complete(&output)?;
        for (position, row) in output.rows {
            slots[position] = Some(row);
        }
    }
    let missing: Vec<String> =
        (1..=count).filter(|i| seen[i - 1].is_none()).map(|i| format!("{i}/{count}")).collect();
    if !missing.is_empty() {
        return Err(Error::invalid(
            "--merge",
            format!("sweep {id} is cut into {count} shards; missing: {}", missing.join(", ")),
        ));
    }
    let rows = slots.into_iter().flatten().collect();
    Ok(Merged { sweep: Sweep { id, variants, shard: Shard::WHOLE }, rows })
}

fn merge_error(file: &Path, message: String) -> Error {
    Error::invalid("--merge", format!("{}: {message}", file.display()))
}

/// Refuses an output of another sweep or another cut than the first file's.
fn same_sweep<R>(
    output: &ShardOutput<R>,
    first: &Path,
    id: &str,
    variants: usize,
    count: usize,
) -> Result<()> {
    let sweep = &output.sweep;
    if sweep.id != id || sweep.variants != variants {
        return Err(merge_error(
            &output.file,
            format!(
                "sweep {} of {} variants, but {} is sweep {id} of {variants}: shards of different sweeps \
                 (other worlds, keys, values, plant or --check) cannot be merged",
                sweep.id,
                sweep.variants,
                first.display()
            ),
        ));
    }
    if sweep.shard.count() != count {
        return Err(merge_error(
            &output.file,
            format!("shard {}, but {} is cut into {count} shards", sweep.shard, first.display()),
        ));
    }
    Ok(())
}

/// Refuses an interrupted slice and one whose rows are not exactly the positions it takes.
fn complete<R>(output: &ShardOutput<R>) -> Result<()> {
    let shard = output.sweep.shard;
    if output.interrupted {
        return Err(merge_error(&output.file, format!("shard {shard} was interrupted; run it again")));
    }
    let expected: Vec<usize> = shard.positions(output.sweep.variants).collect();
    let got: Vec<usize> = output.rows.iter().map(|(p, _)| *p).collect();
    if got != expected {
        return Err(merge_error(
            &output.file,
            format!(
                "shard {shard} of {} variants should hold {} rows (positions {}), but holds {} \
                 (a file cut short, or edited)",
                output.sweep.variants,
                expected.len(),
                list(&expected),
                got.len()
            ),
        ));
    }
    Ok(())
}

/// A few positions for a message.
fn list(positions: &[usize]) -> String {
    let shown: Vec<String> = positions.iter().take(6).map(|p| p.to_string()).collect();
    if positions.len() > shown.len() { format!("{}, ...", shown.join(", ")) } else { shown.join(", ") }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_are_disjoint_and_cover_the_sweep() {
        for count in 1..6 {
            let mut taken = vec![0; 17];
            for index in 1..=count {
                let shard = Shard::new(index, count).expect("valid");
                for p in shard.positions(17) {
                    assert!(shard.takes(p));
                    taken[p] += 1;
                }
            }
            assert!(taken.iter().all(|&n| n == 1), "{count}: {taken:?}");
        }
        assert_eq!(Shard::parse("2/3").expect("valid").positions(8).collect::<Vec<_>>(), [1, 4, 7]);
        assert_eq!(Shard::parse("3/3").expect("valid").to_string(), "3/3");
    }

    #[test]
    fn bad_shards_say_what_is_allowed() {
        for (text, says) in
            [("0/3", "1..=3"), ("4/3", "1..=3"), ("1/0", "at least 1"), ("2", "I/N"), ("a/b", "I/N")]
        {
            let message = Shard::parse(text).expect_err(text).to_string();
            assert!(message.contains("--shard") && message.contains(says), "{text}: {message}");
        }
    }

    fn output(file: &str, id: &str, shard: &str, positions: &[usize]) -> ShardOutput<usize> {
        ShardOutput {
            file: PathBuf::from(file),
            sweep: Sweep { id: id.into(), variants: 5, shard: Shard::parse(shard).expect("valid") },
            interrupted: false,
            rows: positions.iter().map(|&p| (p, 10 * p)).collect(),
        }
    }

    #[test]
    fn merge_restores_the_order_and_refuses_what_is_not_one_sweep() {
        let parts = || vec![output("b", "s", "2/2", &[1, 3]), output("a", "s", "1/2", &[0, 2, 4])];
        let merged = merge(parts()).expect("merges");
        assert_eq!(merged.rows, [0, 10, 20, 30, 40]);
        assert_eq!(merged.sweep.shard, Shard::WHOLE);
        let refused = |outputs: Vec<ShardOutput<usize>>, says: &str| {
            let message = merge(outputs).expect_err(says).to_string();
            assert!(message.contains(says), "{says}: {message}");
        };
        refused(vec![output("a", "s", "1/2", &[0, 2, 4])], "missing: 2/2");
        refused(
            vec![output("a", "s", "1/2", &[0, 2, 4]), output("b", "t", "2/2", &[1, 3])],
            "different sweeps",
        );
        refused(vec![output("a", "s", "1/2", &[0, 2, 4]), output("c", "s", "1/2", &[0, 2, 4])], "again");
        refused(vec![output("a", "s", "1/2", &[0, 2, 4]), output("b", "s", "2/3", &[1, 4])], "cut into 2");
        refused(vec![output("a", "s", "1/2", &[0, 2]), output("b", "s", "2/2", &[1, 3])], "cut short");
        let mut stopped = parts();
        stopped[0].interrupted = true;
        refused(stopped, "interrupted");
        refused(Vec::new(), "needs the outputs");
    }

    #[test]
    fn the_sweep_id_changes_with_what_the_sweep_runs() {
        let variant = |name: &str, text: &str| Variant {
            name: name.into(),
            file: PathBuf::from("w.toml"),
            text: text.into(),
            overrides: Vec::new(),
        };
        let base = sweep_id(&[variant("a", "x = 1")], PlantKind::Ode, false);
        assert_eq!(base.len(), 16);
        assert_eq!(base, sweep_id(&[variant("a", "x = 1")], PlantKind::Ode, false));
        assert_ne!(base, sweep_id(&[variant("a", "x = 2")], PlantKind::Ode, false));
        assert_ne!(base, sweep_id(&[variant("a", "x = 1")], PlantKind::Rapier, false));
        assert_ne!(base, sweep_id(&[variant("a", "x = 1")], PlantKind::Ode, true));
        assert_ne!(base, sweep_id(&[variant("ax", " = 1")], PlantKind::Ode, false));
    }
}
