//! Stage 8, jobs: what each command computes, from a validated [`World`](crate::world::World) to
//! results, statistics and the JSON objects the command line prints. The command line parses
//! arguments, calls one job and formats what it returns; nothing here prints.

pub mod synthesize;
pub mod summary;
pub mod run;
pub mod bench;
pub mod compare;
