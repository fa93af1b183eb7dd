//! Progress of long work (abstraction builds, checks, `plant-check`, the time-delay model,
//! `compare`), reported to one sink that the program installs: the command line draws bars on a
//! terminal, a library user may install their own, and by default nothing happens. The library
//! never prints; it only counts.
//!
//! Work runs on rayon's threads, so the sink is global rather than passed down every call; tasks
//! are told apart by id, so that concurrent ones (variants of `compare`) each get their own bar.

use std::sync::OnceLock;
use std::sync::atomic::{AtomicU64, Ordering};

/// Where progress goes.
pub trait Sink: Send + Sync {
    /// A task `id` starts, with `total` units of work (0 if unknown).
    fn begin(&self, id: u64, label: &str, total: u64);
    /// Task `id` did `n` more units.
    fn advance(&self, id: u64, n: u64);
    /// Task `id` ended.
    fn end(&self, id: u64);
}

static SINK: OnceLock<Box<dyn Sink>> = OnceLock::new();
static NEXT_ID: AtomicU64 = AtomicU64::new(0);

/// Installs the sink for the rest of the program; `false` if one was installed before.
pub fn install(sink: Box<dyn Sink>) -> bool {
    SINK.set(sink).is_ok()
}

/// A running task; it ends when dropped.
#[derive(Debug)]
pub struct Task {
    id: Option<u64>,
}

impl Task {
    /// Starts a task (nothing happens without a sink).
    pub fn new(label: &str, total: u64) -> Task {
        let Some(sink) = SINK.get() else { return Task { id: None } };
        let id = NEXT_ID.fetch_add(1, Ordering::Relaxed);
        sink.begin(id, label, total);
        Task { id: Some(id) }
    }

    /// `n` more units done.
    pub fn advance(&self, n: u64) {
        if let (Some(id), Some(sink)) = (self.id, SINK.get()) {
            sink.advance(id, n);
        }
    }
}

impl Drop for Task {
    fn drop(&mut self) {
        if let (Some(id), Some(sink)) = (self.id, SINK.get()) {
            sink.end(id);
        }
    }
}
