//! Progress of long work (abstraction builds, checks, `plant-check`, the time-delay model,
//! `compare`), reported to one sink that the program installs: the command line draws bars on a
//! terminal, a library user may install their own, and by default nothing happens. The library
//! never prints; it only counts.
//!
//! Work runs on rayon's threads, so the sink is global rather than passed down every call; tasks
//! are told apart by id, so that concurrent ones (variants of `compare`) each get their own bar,
//! and [`within`] names the work a task belongs to (the variant), so that their bars say whose
//! they are.

use std::cell::RefCell;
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

thread_local! {
    /// What the tasks begun on this thread belong to (see [`within`]).
    static CONTEXT: RefCell<Option<String>> = const { RefCell::new(None) };
}

/// Runs `work` with the tasks it begins on this thread labelled `context: label` (a task begun
/// inside a parallel iterator, on another thread, keeps its bare label). Restores the outer
/// context afterwards, even if `work` panics.
pub fn within<R>(context: &str, work: impl FnOnce() -> R) -> R {
    struct Restore(Option<String>);
    impl Drop for Restore {
        fn drop(&mut self) {
            CONTEXT.with(|c| *c.borrow_mut() = self.0.take());
        }
    }
    let _restore = Restore(CONTEXT.with(|c| c.borrow_mut().replace(context.to_string())));
    work()
}

/// `label` with this thread's context, if any.
fn in_context(label: &str) -> String {
    CONTEXT.with(|c| match c.borrow().as_deref() {
        Some(context) => format!("{context}: {label}"),
        None => label.to_string(),
    })
}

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
        sink.begin(id, &in_context(label), total);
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tasks_are_labelled_with_their_context_on_this_thread_only() {
        assert_eq!(in_context("cells"), "cells");
        within("variant a", || {
            assert_eq!(in_context("cells"), "variant a: cells");
            within("b", || assert_eq!(in_context("cells"), "b: cells"));
            assert_eq!(in_context("cells"), "variant a: cells");
            std::thread::scope(|s| {
                s.spawn(|| assert_eq!(in_context("cells"), "cells"));
            });
        });
        assert_eq!(in_context("cells"), "cells");
    }
}
