//! `compare`: several worlds, and sweeps of world keys over them (`--set key=v1,v2`, several
//! giving their product), each variant run through abstraction, synthesis and the closed loop on
//! the same plant (and `check` if asked), as one row per variant in the order asked. Variants run
//! a few at a time, each on a rayon pool of its own (so that its seconds are its own work, not
//! work stolen from another variant), and at most that many models are in memory at once.
//! `shard.rs` cuts a sweep into slices for other machines and joins their rows.

pub mod shard;

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use crate::check::check;
use crate::check::time_delay::check_time_delay;
use crate::error::{Error, Result};
use crate::job::run::{Recording, run_named};
use crate::job::synthesize::{Built, SymbolicModel};
use crate::plant::PlantKind;
use crate::space::quantize::Quantizer;
use crate::synthesis::controller::Values;
use crate::world::{Override, World};

pub use shard::{Shard, Sweep};

/// One variant: a world file with some keys overridden.
#[derive(Debug, Clone, PartialEq)]
pub struct Variant {
    /// `world` or `world[key=value,...]`.
    pub name: String,
    /// The world file.
    pub file: PathBuf,
    /// Its text.
    pub text: String,
    /// The overrides.
    pub overrides: Vec<Override>,
}

/// Every world under every combination of the sweeps (the first sweep slowest).
pub fn variants(worlds: &[(PathBuf, String)], sweeps: &[(String, Vec<String>)]) -> Vec<Variant> {
    let mut combos: Vec<Vec<Override>> = vec![Vec::new()];
    for (key, values) in sweeps {
        combos = combos
            .into_iter()
            .flat_map(|c| {
                values.iter().map(move |v| {
                    let mut c = c.clone();
                    c.push(Override { key: key.clone(), value: v.clone() });
                    c
                })
            })
            .collect();
    }
    let mut out = Vec::new();
    for (file, text) in worlds {
        let stem = file.file_stem().map_or_else(|| "world".into(), |s| s.to_string_lossy().into_owned());
        for overrides in &combos {
            let name = if overrides.is_empty() {
                stem.clone()
            } else {
                let sets: Vec<String> = overrides.iter().map(|o| format!("{}={}", o.key, o.value)).collect();
                format!("{stem}[{}]", sets.join(","))
            };
            out.push(Variant { name, file: file.clone(), text: text.clone(), overrides: overrides.clone() });
        }
    }
    out
}

/// The plant a comparison runs on when none is asked for: the Rapier arm when every world is the
/// arm, else the ODE, the plant every system has ([`World::default_plant`]). A world that does
/// not parse counts as the arm here; its row reports the error.
pub fn default_plant(worlds: &[(PathBuf, String)]) -> PlantKind {
    let all_arms = worlds.iter().all(|(path, text)| {
        World::parse(text, path).map_or(true, |w| w.default_plant() == PlantKind::Rapier)
    });
    if all_arms { PlantKind::Rapier } else { PlantKind::Ode }
}

/// How to compare.
#[derive(Debug, Clone, PartialEq)]
pub struct CompareParams {
    /// The plant every variant runs on.
    pub plant: PlantKind,
    /// Whether to run `check` on each variant.
    pub check: bool,
    /// Where to write one recording per variant, if anywhere.
    pub record_dir: Option<PathBuf>,
    /// Variants in progress at once (at least 1).
    pub parallel: usize,
    /// The slice of the sweep to run ([`Shard::WHOLE`]: all of it).
    pub shard: Shard,
}

/// One variant's row.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct CompareRow {
    /// The variant's 0-based position in the whole sweep (the same in every slice of it).
    pub index: usize,
    /// The variant's name.
    pub variant: String,
    /// `delay-free` or `time-delay`.
    pub model: &'static str,
    /// The state quantizers, per axis, and the zoom refinements.
    pub quantizer: String,
    /// Cells of the partition.
    pub cells: usize,
    /// Abstract states (the cells for the delay-free model).
    pub states: usize,
    /// Inputs.
    pub inputs: usize,
    /// Transitions.
    pub transitions: usize,
    /// Transitions per admissible pair.
    pub mean_successors: f64,
    /// Admissible pairs with a self-loop.
    pub self_loops: usize,
    /// Build seconds.
    pub build_secs: f64,
    /// Synthesis seconds.
    pub synth_secs: f64,
    /// The threads of the variant's own pool, which the build and synthesis seconds were taken on.
    pub threads: usize,
    /// Nodes winning in the first mode.
    pub winning: usize,
    /// The share of X's volume covered by cells winning in the first mode (for some state).
    pub winning_share: f64,
    /// Whether the initial state wins.
    pub initial_winning: bool,
    /// Whether the specification was met on the plant.
    pub spec_met: bool,
    /// Why the run stopped.
    pub outcome: &'static str,
    /// When the last waypoint was reached, s.
    pub completion_secs: Option<f64>,
    /// Distinct cells visited at sampling instants.
    pub cells_visited: usize,
    /// `holds`, `conditional` or `none`.
    pub guarantee_on_plant: &'static str,
    /// `check` violations, when asked.
    pub check_violations: Option<usize>,
    /// The recording, when asked.
    pub recording: Option<PathBuf>,
}

/// The quantizer of every state axis, and the zoom refinements, in words.
pub fn quantizer_label(world: &World) -> String {
    let axis = |q: &Quantizer| match q {
        Quantizer::Uniform { eta } => format!("uniform {eta}"),
        Quantizer::Logarithmic(l) => format!("log eta={} a={}", l.eta(), round6(l.dead_zone())),
        Quantizer::Zoom { lambda_delta, m_max } => format!("zoom {lambda_delta} M={m_max}"),
    };
    let mut labels: Vec<String> = world.state_quantizers.iter().map(axis).collect();
    labels.dedup();
    let mut label = labels.join(" x ");
    let refined = world.partition.refined();
    if let Some(first) = refined.first() {
        label.push_str(&format!(" + zoom {} on {} cells", first.lambda_delta, refined.len()));
    }
    label
}

fn round6(x: f64) -> f64 {
    (x * 1e6).round() / 1e6
}

/// The volume share of X covered by the cells winning in the first mode.
fn winning_share(world: &World, built: &Built<'_>, value: &Values) -> f64 {
    let partition = &world.partition;
    let mut winning = vec![false; partition.n_cells()];
    for (node, v) in value.iter().enumerate() {
        if v.is_some() {
            let cell = built.system().cell_of(crate::space::grid::CellId(node as u32)).index();
            winning[cell] = true;
        }
    }
    let volume: f64 = partition
        .cell_ids()
        .filter(|c| winning[c.index()])
        .map(|c| partition.cell(c).bounds().volume())
        .sum();
    // An empty sum of f64 is -0.0; the share is never negative.
    (volume / world.state_set.volume().max(f64::MIN_POSITIVE)).max(0.0)
}

/// The variant's recording path: its name with every character a file name could trip on
/// replaced.
pub fn recording_path(dir: &Path, variant: &str) -> PathBuf {
    let slug: String = variant
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() || "-_.=".contains(c) { c } else { '_' })
        .collect();
    dir.join(format!("{slug}.rrd"))
}

/// One variant's row; `index` is its position in the sweep.
fn row(index: usize, variant: &Variant, world: &World, params: &CompareParams) -> Result<CompareRow> {
    let recording = match &params.record_dir {
        Some(dir) => Recording::To(recording_path(dir, &variant.name)),
        None => Recording::Off,
    };
    let report = run_named(world, params.plant, &recording, Some(&variant.name))?;
    let s = &report.synthesized;
    let store = s.built.stats();
    // An interrupted check's partial count would read as a result: it is left out.
    let check_violations = match (params.check && !crate::interrupt::requested(), &s.built.model) {
        (false, _) => None,
        (true, SymbolicModel::DelayFree(a)) => {
            Some(check(&s.built.over, a, &world.check)?).filter(|r| !r.interrupted).map(|r| r.violations)
        }
        (true, SymbolicModel::TimeDelay(m)) => Some(check_time_delay(&s.built.over, m, &world.check)?)
            .filter(|r| !r.interrupted)
            .map(|r| r.violations),
    };
    let controller = s.controller.stats();
    Ok(CompareRow {
        index,
        variant: variant.name.clone(),
        model: if s.built.time_delay().is_some() { "time-delay" } else { "delay-free" },
        quantizer: quantizer_label(world),
        cells: world.partition.n_cells(),
        states: store.cells,
        inputs: store.inputs,
        transitions: store.transitions,
        mean_successors: store.transitions as f64 / store.admissible_pairs.max(1) as f64,
        self_loops: store.self_loops,
        build_secs: s.built.time_delay().map_or(store.build_secs, |m| m.stats().build_secs),
        synth_secs: controller.synth_secs,
        threads: rayon::current_num_threads(),
        winning: controller.winning_cells,
        winning_share: s
            .controller
            .stages
            .first()
            .map_or(0.0, |st| winning_share(world, &s.built, &st.value)),
        initial_winning: s.initial_winning,
        spec_met: report.trace.spec_met(),
        outcome: report.trace.outcome.name(),
        completion_secs: report.trace.completion_secs.filter(|_| report.trace.spec_met()),
        cells_visited: report.trace.cells_visited(),
        guarantee_on_plant: report.guarantee.level,
        check_violations,
        recording: report.recorded.map(|r| r.path),
    })
}

/// What `compare` returns.
#[derive(Debug, Clone, PartialEq)]
pub struct Compared {
    /// The sweep and the slice run.
    pub sweep: Sweep,
    /// One row per variant of the slice that ran, in the sweep's order.
    pub rows: Vec<CompareRow>,
    /// Variants that were in progress at once.
    pub at_once: usize,
    /// The threads of each variant's own pool.
    pub threads_per_variant: usize,
    /// The threads of the global pool (`--threads`, else the cores) that the variants share out.
    pub threads_in_all: usize,
}

/// Validates every variant of the sweep (a bad key or value fails before anything runs, in every
/// slice alike), then runs those of `params.shard`, `params.parallel` at a time, each on a pool of
/// its own with an equal share of the global pool's threads (at least one); rows come back in the
/// order of `variants`.
///
/// After a stop request ([`crate::interrupt`]) no further variant starts, and the rows are those
/// of the variants that got as far as their closed loop (one interrupted there has outcome
/// `interrupted` and no `check` count); the variants stopped earlier have none. Without a
/// request every variant of the slice has its row.
pub fn compare(variants: &[Variant], params: &CompareParams) -> Result<Compared> {
    if variants.is_empty() {
        return Err(Error::invalid("compare", "needs at least one world"));
    }
    let worlds: Vec<World> =
        variants.iter().map(|v| World::parse_with(&v.text, &v.file, &v.overrides)).collect::<Result<_>>()?;
    if let Some(dir) = &params.record_dir {
        std::fs::create_dir_all(dir).map_err(|source| Error::Write { file: dir.clone(), source })?;
    }
    if params.shard.count() > variants.len() {
        return Err(Error::invalid(
            "--shard",
            format!(
                "{}: the sweep has {} variant{}, so N must be at most {}: a slice would be empty",
                params.shard,
                variants.len(),
                if variants.len() == 1 { "" } else { "s" },
                variants.len()
            ),
        ));
    }
    let positions: Vec<usize> = params.shard.positions(variants.len()).collect();
    let at_once = params.parallel.clamp(1, positions.len().max(1));
    let threads_in_all = rayon::current_num_threads();
    let threads_per_variant = (threads_in_all / at_once).max(1);
    let slots = run_slots(variants, &worlds, &positions, params, at_once, threads_per_variant)?;
    let rows = if crate::interrupt::requested() {
        rows_done(slots)?
    } else {
        slots
            .into_iter()
            .map(|r| r.unwrap_or_else(|| Err(Error::invalid("compare", "a variant did not run"))))
            .collect::<Result<_>>()?
    };
    let sweep = Sweep {
        id: shard::sweep_id(variants, params.plant, params.check),
        variants: variants.len(),
        shard: params.shard,
    };
    Ok(Compared { sweep, rows, at_once, threads_per_variant, threads_in_all })
}

/// Runs the variants at `positions`, `at_once` workers each with a pool of `threads` threads;
/// one slot per position, `None` for a variant that did not start.
fn run_slots(
    variants: &[Variant],
    worlds: &[World],
    positions: &[usize],
    params: &CompareParams,
    at_once: usize,
    threads: usize,
) -> Result<Vec<Option<Result<CompareRow>>>> {
    let next = AtomicUsize::new(0);
    let task = crate::progress::Task::new("compare: variants", positions.len() as u64);
    let results: Mutex<Vec<Option<Result<CompareRow>>>> =
        Mutex::new((0..positions.len()).map(|_| None).collect());
    let pools = (0..at_once)
        .map(|_| rayon::ThreadPoolBuilder::new().num_threads(threads).build())
        .collect::<std::result::Result<Vec<_>, _>>()
        .map_err(|e| Error::invalid("compare", format!("cannot start a pool of {threads} threads: {e}")))?;
    std::thread::scope(|scope| {
        for pool in &pools {
            scope.spawn(|| {
                loop {
                    let slot = next.fetch_add(1, Ordering::SeqCst);
                    if slot >= positions.len() || crate::interrupt::requested() {
                        break;
                    }
                    let i = positions[slot];
                    let name = &variants[i].name;
                    let result = pool.install(|| {
                        crate::progress::within(name, || row(i, &variants[i], &worlds[i], params))
                    });
                    task.advance(1);
                    if let Ok(mut slots) = results.lock() {
                        slots[slot] = Some(result);
                    }
                }
            });
        }
    });
    results.into_inner().map_err(|_| Error::invalid("compare", "a variant's worker failed"))
}

/// The rows of the variants that ran, in order, after a stop request: variants that did not
/// start or stopped before their closed loop are left out; any other error is still an error.
fn rows_done(slots: Vec<Option<Result<CompareRow>>>) -> Result<Vec<CompareRow>> {
    let mut rows = Vec::new();
    for slot in slots.into_iter().flatten() {
        match slot {
            Ok(row) => rows.push(row),
            Err(Error::Interrupted { .. }) => {}
            Err(e) => return Err(e),
        }
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sweeps_give_their_product_in_order() {
        let worlds = vec![(PathBuf::from("worlds/a.toml"), String::new())];
        let sweeps = vec![
            ("x.y".to_string(), vec!["1".to_string(), "2".to_string()]),
            ("z".to_string(), vec!["p".to_string(), "q".to_string()]),
        ];
        let names: Vec<String> = variants(&worlds, &sweeps).into_iter().map(|v| v.name).collect();
        assert_eq!(names, ["a[x.y=1,z=p]", "a[x.y=1,z=q]", "a[x.y=2,z=p]", "a[x.y=2,z=q]"]);
        assert_eq!(variants(&worlds, &[])[0].name, "a");
        assert_eq!(
            recording_path(Path::new("d"), "a[x.y=1,z=[0,1]]"),
            PathBuf::from("d/a_x.y=1_z=_0_1__.rrd")
        );
    }
}
