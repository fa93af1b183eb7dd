//! The SCOTS v0.2 benchmarks (`BENCHMARKS.md`): the vehicle (reach-avoid) and the DC-DC
//! converter (safety), built with SCOTS's conventions and again with the sound default margin,
//! beside the counts and times SCOTS reaches on a machine of this project. The times of SCOTS
//! are reference figures from `BENCHMARKS.md`, not measured here; `../shared/tools/
//! scots-side-by-side.sh` measures both in one sitting.

use std::path::Path;

use std::time::Instant;

use rayon::prelude::*;

use crate::abstraction::Integration;
use crate::abstraction::invariance::ClassMotions;
use crate::error::{Error, Result};
use crate::job::synthesize::{skipped_cells, synthesize, world_spec};
use crate::math::Rk4;
use crate::model::LANES;
use crate::space::grid::{Cell, CellId};
use crate::world::World;

/// A SCOTS v0.2 benchmark and the figures `BENCHMARKS.md` gives for SCOTS on a machine of this
/// project (sparse store, g++ -O3, one thread).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ScotsFigures {
    /// Cells.
    pub cells: usize,
    /// Inputs.
    pub inputs: usize,
    /// Transitions from cells outside the obstacles (SCOTS gives obstacle cells none).
    pub transitions: usize,
    /// Winning cells, as `WinningDomain::get_size()` counts them (outside the target).
    pub winning_cells: usize,
    /// SCOTS's abstraction time, s (reference).
    pub abstraction_secs: f64,
    /// SCOTS's synthesis time, s (reference).
    pub synthesis_secs: f64,
}

/// A benchmark: the shipped world and SCOTS's figures for it.
#[derive(Debug, Clone, Copy)]
pub struct Benchmark {
    /// The shipped world file.
    pub path: &'static str,
    /// Its text, built in.
    pub text: &'static str,
    /// SCOTS's figures.
    pub scots: ScotsFigures,
    /// Whether SCOTS's example skips the avoided cells (passes `avoid` to the abstraction).
    pub skip_avoided_cells: bool,
}

/// The benchmarks, in the order `bench` runs them.
pub const BENCHMARKS: [Benchmark; 2] = [
    Benchmark {
        path: "worlds/scots-dcdc.toml",
        text: include_str!("../../worlds/scots-dcdc.toml"),
        scots: ScotsFigures {
            cells: 639_200,
            inputs: 2,
            transitions: 3_782_927,
            winning_cells: 593_089,
            abstraction_secs: 0.27,
            synthesis_secs: 0.006,
        },
        skip_avoided_cells: false,
    },
    Benchmark {
        path: "worlds/scots-vehicle.toml",
        text: include_str!("../../worlds/scots-vehicle.toml"),
        scots: ScotsFigures {
            cells: 91_035,
            inputs: 49,
            transitions: 35_772_302,
            winning_cells: 48_018,
            abstraction_secs: 2.62,
            synthesis_secs: 0.23,
        },
        skip_avoided_cells: true,
    },
];

/// The integration margin of the bench's sound variant: the default of world files.
pub const SOUND_MARGIN: f64 = crate::world::DEFAULT_INTEGRATION_MARGIN;

/// Which counts equal SCOTS's.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct EqualToScots {
    /// Cells.
    pub cells: bool,
    /// Inputs.
    pub inputs: bool,
    /// Transitions outside the obstacles.
    pub transitions: bool,
    /// Winning cells as SCOTS counts them (outside the target for a reach game).
    pub winning_cells: bool,
}

impl EqualToScots {
    /// The names of the counts that differ.
    pub fn differing(&self) -> Vec<&'static str> {
        [
            ("cells", self.cells),
            ("inputs", self.inputs),
            ("transitions", self.transitions),
            ("winning_cells", self.winning_cells),
        ]
        .into_iter()
        .filter(|(_, equal)| !equal)
        .map(|(name, _)| name)
        .collect()
    }
}

/// Build, synthesis and cost-floor seconds of one run, or the fastest of several.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Timing {
    /// Abstraction seconds.
    pub build_secs: f64,
    /// Synthesis seconds.
    pub synth_secs: f64,
    /// [`floor_secs`] on the same threads.
    pub floor_secs: f64,
}

impl Timing {
    /// One build and synthesis of the world on the current threads, then its floor; with the
    /// build's pre-relation seconds.
    fn measure(world: &World) -> Result<(Timing, f64)> {
        let s = synthesize(world)?;
        let (a, synth_secs) = (s.built.stats(), s.controller.stats().synth_secs);
        let (build_secs, pre_secs) = (a.build_secs, a.pre_secs);
        drop(s);
        Ok((Timing { build_secs, synth_secs, floor_secs: floor_secs(world)? }, pre_secs))
    }

    /// Each time the faster of the two.
    fn fastest(self, other: Timing) -> Timing {
        Timing {
            build_secs: self.build_secs.min(other.build_secs),
            synth_secs: self.synth_secs.min(other.synth_secs),
            floor_secs: self.floor_secs.min(other.floor_secs),
        }
    }

    /// The fastest of `runs` measurements, time by time, `first` being the first of them, and the
    /// fastest pre-relation seconds.
    fn fastest_of(world: &World, (first, first_pre): (Timing, f64), runs: usize) -> Result<(Timing, f64)> {
        (1..runs).try_fold((first, first_pre), |(t, pre), _| {
            let (next, next_pre) = Timing::measure(world)?;
            Ok((t.fastest(next), pre.min(next_pre)))
        })
    }
}

/// How much faster a row ran on all its threads than on one.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Speedup {
    /// One-thread build seconds over all-thread build seconds.
    pub build: f64,
    /// The same for the cost floor: integrations that share nothing, so what the machine's cores
    /// gave at the time (a busy core gives less than one), the reference for `build`. The two are
    /// measured a few seconds apart, so noise can put `build` above it.
    pub floor: f64,
}

impl Speedup {
    /// The speed-ups from the one-thread timing to the all-thread build and floor seconds.
    fn new(one: &Timing, build_secs: f64, floor_secs: f64) -> Speedup {
        Speedup {
            build: one.build_secs / build_secs.max(1e-12),
            floor: one.floor_secs / floor_secs.max(1e-12),
        }
    }
}

/// One benchmark built one way.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct BenchRow {
    /// The world's name.
    pub benchmark: String,
    /// `scots` (RK4 with SCOTS's margin), `scots-invariant` (and one integration per class of
    /// cells that differ only in the invariant coordinates), `rk4` (RK4 with the default
    /// margin), `validated` (a proven RK4 error bound, no margin) or `validated-invariant`.
    pub variant: &'static str,
    /// `"rk4"` or `"validated"`.
    pub integration: &'static str,
    /// The integration margin used.
    pub integration_margin: f64,
    /// The invariant coordinates used (empty: every cell integrated).
    pub invariant_coordinates: Vec<usize>,
    /// Cells.
    pub cells: usize,
    /// Inputs.
    pub inputs: usize,
    /// Transitions (the obstacle cells, which SCOTS skips too, have none).
    pub transitions: usize,
    /// Winning cells (the first mode), target cells included.
    pub winning_cells: usize,
    /// Winning cells outside the target: what SCOTS's `WinningDomain::get_size()` counts, since
    /// its reachability solver marks target cells with no input.
    pub winning_cells_outside_target: usize,
    /// Abstraction seconds, on `threads` threads.
    pub build_secs: f64,
    /// Synthesis seconds, on `threads` threads.
    pub synth_secs: f64,
    /// Worker threads.
    pub threads: usize,
    /// Runs behind each time: every time in seconds is the fastest of this many (`bench
    /// --repeat`); the counts and the peak memory come from the first.
    pub repeat: usize,
    /// The same run on one thread, when `threads` > 1.
    pub one_thread: Option<Timing>,
    /// From one thread to `threads`, when `threads` > 1.
    pub speedup: Option<Speedup>,
    /// Transitions stored per second of build.
    pub transitions_per_sec: f64,
    /// Seconds of the nominal integrations and growth bounds alone, storing nothing (on
    /// `threads` threads): the floor of any build that integrates as this one does.
    pub floor_secs: f64,
    /// `build_secs / floor_secs`.
    pub overhead: f64,
    /// The part of `build_secs` that builds the pre relation; the rest of the overhead over the
    /// floor is storing the posts (their boxes or lists).
    pub pre_secs: f64,
    /// Store bytes.
    pub store_bytes: usize,
    /// Store bytes per transition.
    pub store_bytes_per_transition: f64,
    /// Peak resident memory of the process during this row, bytes (Linux only).
    pub peak_resident_bytes: Option<u64>,
    /// Which counts equal SCOTS's.
    pub equal_to_scots: EqualToScots,
    /// SCOTS's figures.
    pub scots: ScotsFigures,
    /// SCOTS's reference total (abstraction plus synthesis) over this row's total: above 1,
    /// faster than the reference figures (not measured in this run; the side-by-side script
    /// measures both).
    pub reference_speedup: f64,
}

/// The variants of a benchmark: SCOTS's conventions (RK4 with SCOTS's margin), the same with
/// the system's invariant coordinates when it declares any, RK4 with the sound default margin
/// (an estimate), and validated integration with no margin (a proof), with the invariant
/// coordinates too. Each skips the avoided cells where SCOTS's example does (the vehicle's
/// obstacles).
pub fn variants(shipped: &World, skip_avoided_cells: bool) -> Vec<(&'static str, World)> {
    let mut scots = shipped.clone();
    scots.abstraction.skip_avoided_cells = skip_avoided_cells;
    scots.abstraction.integration = Integration::Rk4;
    let invariant = shipped.system.dynamics().invariant_coordinates();
    let with_invariant = |w: &World| {
        let mut w = w.clone();
        w.abstraction.invariant_coordinates = invariant.clone();
        w
    };
    let mut rk4 = scots.clone();
    rk4.abstraction.integration_margin = SOUND_MARGIN;
    let mut validated = scots.clone();
    validated.abstraction.integration = Integration::Validated;
    validated.abstraction.integration_margin = 0.0;
    let mut out = vec![("scots", scots.clone())];
    if !invariant.is_empty() {
        out.push(("scots-invariant", with_invariant(&scots)));
    }
    out.push(("rk4", rk4));
    out.push(("validated", validated.clone()));
    if !invariant.is_empty() {
        out.push(("validated-invariant", with_invariant(&validated)));
    }
    out
}

/// Seconds of the work no build can avoid: the nominal integration and the growth bound of
/// every pair it builds (of every class and input, with invariant coordinates), by the build's
/// own allocation-free [`Overapproximation::reach_bounds_lanes`](crate::abstraction::Overapproximation::reach_bounds_lanes)
/// on groups of [`LANES`] cells, storing nothing.
pub fn floor_secs(world: &World) -> Result<f64> {
    let over = crate::job::synthesize::overapproximation(world)?;
    let start = Instant::now();
    let invariant = &world.abstraction.invariant_coordinates;
    if !invariant.is_empty() {
        std::hint::black_box(ClassMotions::new(&over, invariant)?);
        return Ok(start.elapsed().as_secs_f64());
    }
    let skip = skipped_cells(world);
    let built: Vec<u32> =
        (0..world.partition.n_cells() as u32).filter(|c| skip.get(*c as usize) != Some(&true)).collect();
    let dim = world.partition.dim();
    let sum: f64 = built
        .par_chunks(LANES)
        .map_init(
            || {
                let cells: [Cell; LANES] = std::array::from_fn(|_| world.partition.cell(CellId(0)));
                (Rk4::new(dim), cells, vec![0.0; LANES * dim], vec![0.0; LANES * dim])
            },
            |(rk4, cells, lo, hi), group| -> Result<f64> {
                for (cell, id) in cells.iter_mut().zip(group) {
                    world.partition.cell_into(CellId(*id), cell);
                }
                let mut sum = 0.0;
                for input in world.inputs.input_ids() {
                    over.reach_bounds_lanes(&cells[..group.len()], input, rk4, lo, hi)?;
                    sum += hi[0];
                }
                Ok(sum)
            },
        )
        .try_reduce(|| 0.0, |a, b| Ok(a + b))?;
    std::hint::black_box(sum);
    Ok(start.elapsed().as_secs_f64())
}

/// Builds and solves one benchmark world `repeat` times on the current threads and, when there
/// are several, `repeat` times on one, and measures the floor after each build.
fn row(world: &World, variant: &'static str, scots: &ScotsFigures, repeat: usize) -> Result<BenchRow> {
    crate::budget::reset_peak_resident();
    let s = synthesize(world)?;
    let peak_resident_bytes = crate::budget::peak_resident_bytes();
    let a = s.built.stats();
    let synthesis = s.controller.stats();
    let target = world_spec(world)?.rounded.targets.first();
    let winning_cells_outside_target = world
        .partition
        .cell_ids()
        .filter(|c| s.controller.value(0, *c).is_some() && !target.is_some_and(|t| t[c.index()]))
        .count();
    drop(s);
    let first =
        Timing { build_secs: a.build_secs, synth_secs: synthesis.synth_secs, floor_secs: floor_secs(world)? };
    let (fastest, pre_secs) = Timing::fastest_of(world, (first, a.pre_secs), repeat)?;
    let Timing { build_secs, synth_secs, floor_secs } = fastest;
    let one_thread =
        if rayon::current_num_threads() > 1 { Some(one_thread_timing(world, repeat)?) } else { None };
    let winning_reported =
        if target.is_some() { winning_cells_outside_target } else { synthesis.winning_cells };
    Ok(BenchRow {
        benchmark: world.name.clone(),
        variant,
        integration: world.abstraction.integration.name(),
        integration_margin: world.abstraction.integration_margin,
        invariant_coordinates: world.abstraction.invariant_coordinates.clone(),
        cells: a.cells,
        inputs: a.inputs,
        transitions: a.transitions,
        winning_cells: synthesis.winning_cells,
        winning_cells_outside_target,
        build_secs,
        synth_secs,
        threads: a.threads,
        repeat,
        one_thread,
        speedup: one_thread.as_ref().map(|one| Speedup::new(one, build_secs, floor_secs)),
        transitions_per_sec: a.transitions as f64 / build_secs.max(1e-12),
        floor_secs,
        overhead: build_secs / floor_secs.max(1e-12),
        pre_secs,
        store_bytes: a.store_bytes,
        store_bytes_per_transition: a.store_bytes as f64 / a.transitions.max(1) as f64,
        peak_resident_bytes,
        equal_to_scots: EqualToScots {
            cells: a.cells == scots.cells,
            inputs: a.inputs == scots.inputs,
            transitions: a.transitions == scots.transitions,
            winning_cells: winning_reported == scots.winning_cells,
        },
        scots: *scots,
        reference_speedup: (scots.abstraction_secs + scots.synthesis_secs)
            / (build_secs + synth_secs).max(1e-12),
    })
}

/// Build, synthesis and floor seconds in a one-thread pool, each the fastest of `repeat` runs.
fn one_thread_timing(world: &World, repeat: usize) -> Result<Timing> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .map_err(|e| Error::invalid("threads", e.to_string()))?;
    pool.install(|| Ok(Timing::fastest_of(world, Timing::measure(world)?, repeat)?.0))
}

/// Runs every variant of every benchmark, each time the fastest of `repeat` runs (at least 1).
///
/// After a stop request ([`crate::interrupt`]) it returns the rows finished until then.
pub fn bench(repeat: usize) -> Result<Vec<BenchRow>> {
    let repeat = repeat.max(1);
    let mut rows = Vec::new();
    for b in &BENCHMARKS {
        let shipped = World::parse(b.text, Path::new(b.path))?;
        for (variant, world) in variants(&shipped, b.skip_avoided_cells) {
            match row(&world, variant, &b.scots, repeat) {
                Ok(r) => rows.push(r),
                Err(Error::Interrupted { .. }) => return Ok(rows),
                Err(e) => return Err(e),
            }
            if crate::interrupt::requested() {
                return Ok(rows);
            }
        }
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A one-thread timing carries the floor of the same world, and a speed-up divides the
    /// one-thread seconds by the all-thread ones.
    #[test]
    fn one_thread_timing_measures_the_floor_too() {
        let text = include_str!("../../worlds/paper-delay-free.toml");
        let world = World::parse(text, Path::new("worlds/paper-delay-free.toml")).expect("world");
        let one = one_thread_timing(&world, 1).expect("timing");
        assert!(one.build_secs > 0.0 && one.floor_secs > 0.0, "{one:?}");
        let s = Speedup::new(&Timing { build_secs: 3.0, synth_secs: 9.0, floor_secs: 2.0 }, 1.5, 0.5);
        assert_eq!((s.build, s.floor), (2.0, 4.0));
    }

    /// With `repeat`, each time is the fastest of its runs, taken figure by figure, and the counts
    /// are those of one run.
    #[test]
    fn repeated_rows_keep_the_counts_and_the_fastest_of_each_time() {
        let a = Timing { build_secs: 3.0, synth_secs: 1.0, floor_secs: 2.0 };
        let b = Timing { build_secs: 2.0, synth_secs: 4.0, floor_secs: 2.5 };
        assert_eq!(a.fastest(b), Timing { build_secs: 2.0, synth_secs: 1.0, floor_secs: 2.0 });
        let text = include_str!("../../worlds/paper-delay-free.toml");
        let world = World::parse(text, Path::new("worlds/paper-delay-free.toml")).expect("world");
        let scots = BENCHMARKS[0].scots;
        let (once, thrice) =
            (row(&world, "sound", &scots, 1).expect("row"), row(&world, "sound", &scots, 3).expect("row"));
        assert_eq!((once.repeat, thrice.repeat), (1, 3));
        assert_eq!(
            (once.cells, once.transitions, once.winning_cells),
            (thrice.cells, thrice.transitions, thrice.winning_cells)
        );
        assert!(thrice.build_secs > 0.0 && thrice.floor_secs > 0.0 && thrice.overhead > 0.0, "{thrice:?}");
    }
}
