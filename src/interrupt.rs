//! A stop request that long work polls: the abstraction build (per cell), the time-delay model
//! (per period), the checkers (per cell or period), `plant-check`, the games (per worklist pop),
//! the closed loop (per sampling instant), the recording (between layers) and the jobs that run
//! several worlds (between variants). It is one process-wide counter, because that work runs on
//! rayon's threads and a request must reach all of them.
//!
//! The library never installs a signal handler: the program decides what asks to stop (the
//! command line's SIGINT and SIGTERM handler calls [`request`]). Polling is a relaxed atomic load,
//! so a check per cell or per instant costs nothing measurable; ordering does not matter, since a
//! request only has to be seen soon, not in step with other memory.
//!
//! Work that has nothing useful to return stops with [`Error::Interrupted`] naming its stage;
//! work with a partial result (the closed loop's trace, the checkers' counts, the rows of
//! `compare` and `bench`) returns it, marked as interrupted.

use std::sync::atomic::{AtomicU32, Ordering};

use crate::error::{Error, Result};

/// How many stops were requested since the start (or the last [`reset`]).
static REQUESTS: AtomicU32 = AtomicU32::new(0);

/// Asks every running and future piece of work to stop; returns how many requests there have
/// been, this one included (a program may act on a repeated request, for example exit at once).
pub fn request() -> u32 {
    REQUESTS.fetch_add(1, Ordering::Relaxed).saturating_add(1)
}

/// Whether a stop was requested.
#[inline]
pub fn requested() -> bool {
    requests() > 0
}

/// How many stops were requested. Work that starts after a request and must still be done (the
/// recording of an interrupted run) remembers this count and stops only on a newer request.
#[inline]
pub fn requests() -> u32 {
    REQUESTS.load(Ordering::Relaxed)
}

/// `Err(Error::Interrupted)` naming `stage` if a stop was requested.
#[inline]
pub fn check(stage: &'static str) -> Result<()> {
    if requested() { Err(Error::Interrupted { stage }) } else { Ok(()) }
}

/// `Err(Error::Interrupted)` naming `stage` if a stop was requested after `seen` requests.
#[inline]
pub fn check_since(seen: u32, stage: &'static str) -> Result<()> {
    if requests() > seen { Err(Error::Interrupted { stage }) } else { Ok(()) }
}

/// Forgets every request, so that new work runs again (for tests and for programs that keep
/// running after an interrupted job).
pub fn reset() {
    REQUESTS.store(0, Ordering::Relaxed);
}
