//! The memory budget: before a model is allocated its memory is estimated, and work whose
//! estimate exceeds the budget is refused with an error naming the keys to change, instead of
//! being killed by the operating system part way. The default is half of the machine's physical
//! memory; the program may set another (`--memory-budget`).

use std::sync::atomic::{AtomicU64, Ordering};

/// 0: not set, use the default.
static BUDGET_BYTES: AtomicU64 = AtomicU64::new(0);

/// The share of physical memory the default budget allows.
pub const DEFAULT_SHARE: f64 = 0.5;

/// The budget when physical memory cannot be read: 4 GiB.
pub const FALLBACK_BYTES: u64 = 4 << 30;

/// Physical memory, from `/proc/meminfo` (Linux), if it can be read.
pub fn physical_memory_bytes() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemTotal:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

/// Sets the budget for the rest of the program (bytes, at least 1 MiB).
pub fn set_bytes(bytes: u64) {
    BUDGET_BYTES.store(bytes.max(1 << 20), Ordering::Relaxed);
}

/// The budget, bytes.
pub fn bytes() -> u64 {
    match BUDGET_BYTES.load(Ordering::Relaxed) {
        0 => physical_memory_bytes().map_or(FALLBACK_BYTES, |m| (m as f64 * DEFAULT_SHARE) as u64),
        set => set,
    }
}

/// Resets the peak resident memory that [`peak_resident_bytes`] reports (Linux: writes 5 to
/// `/proc/self/clear_refs`); does nothing where that is not possible.
pub fn reset_peak_resident() {
    let _ = std::fs::write("/proc/self/clear_refs", "5");
}

/// The process's peak resident memory since it started or since [`reset_peak_resident`], bytes
/// (`VmHWM` of `/proc/self/status`), if it can be read.
pub fn peak_resident_bytes() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = text.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_is_a_share_of_physical_memory() {
        let default = bytes();
        assert!(default >= 1 << 20);
        if let Some(m) = physical_memory_bytes() {
            assert!(default <= m, "{default} of {m}");
        }
    }
}
