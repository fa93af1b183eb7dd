//! `symbench`: a simulation-in-the-loop testbench for symbolic controllers built on feedback
//! refinement relations, implementing Ren & Dimarogonas, "Symbolic abstractions for nonlinear
//! control systems via feedback refinement relation" (Automatica 2020), with the sound choices of
//! `THEORY.md` as defaults and the paper's literal formulas as labelled variants.
//!
//! A world file goes through the stages below, in order; each module uses only those above it.
//!
//! ```
//! use std::path::Path;
//! use symbench::{job, plant::PlantKind, world::World};
//! let world = World::load(Path::new("worlds/paper-delay-free-plan.toml"))?;
//! let model = job::synthesize::build(&world)?; // the abstraction: 25 cells, 1831 transitions
//! assert_eq!(model.stats().transitions, 1831);
//! let run = job::run::run(&world, PlantKind::Ode, &job::run::Recording::Off)?; // synthesis, closed loop
//! println!("{}: {} waypoints", run.trace.outcome.name(), run.waypoints_reached);
//! # Ok::<(), symbench::Error>(())
//! ```

pub mod error; //           one error type: file, key, allowed values
pub mod output; //          files written whole or not at all
pub mod progress; //        counts of long work, for a sink the program installs
pub mod interrupt; //       a stop request long work polls (the program installs the signal handler)
pub mod budget; //          the memory budget work is refused beyond
pub mod zeroed; //          large zeroed arrays on huge pages (the store, the pre index)
pub mod bits; //            sets of node ids as bits (the games' targets and winning sets)
pub mod math; //            boxes, RK4, growth-bound exponentials, seeded RNG
pub mod space; //           quantizers and the partition (zoom refinement)
pub mod model; //           systems x' = f(x, u) and the delays of eq. (21)
pub mod abstraction; //     the delay-free model, the time-delay model, the transition store
pub mod check; //           the refinement checkers: sampled concrete trajectories
pub mod synthesis; //       specifications on cells, fixed points, controllers with modes
pub mod plant; //           the ODE plant, the Rapier arm, delay lines, plant-check
pub mod sim; //             the closed loop and its trace
pub mod record; //          Rerun recordings (the only importer of rerun)
pub mod world; //           world files (the only importer of toml)
pub mod job; //             what each command computes, and its JSON
pub mod figures; //         the paper's figures as SVG and PNG (the only importer of plotters)

pub use error::{Error, Result};
