//! Large zeroed arrays in memory of their own, on transparent huge pages where the kernel offers
//! them.
//!
//! A build writes a few arrays of megabytes once: the store's boxes and the pre index. Heap
//! memory that fresh comes in 4 KiB pages, each faulted in on its first write, about 3 µs a page
//! on these machines (DC-DC's store and index: some 3,500 pages, 7 % of the build). An array of at
//! least [`MAPPED_BYTES`] gets an anonymous map of its own, rounded up to whole huge pages, with
//! `madvise(MADV_HUGEPAGE)`, so that one fault brings 2 MiB (Linux with transparent huge pages
//! set to `always` or `madvise`). Where the map or the advice is refused (another system, huge
//! pages off), the array is an ordinary map or a `Vec`: the contents are the same, only the
//! first writes are slower. With the kernel's default `defrag` setting (`madvise`) a fault in
//! such a map may compact memory before it finds a huge page; on these machines none did
//! (`compact_stall` 0 and `thp_fault_fallback` 0 in `/proc/vmstat` after some 18,000 huge-page
//! faults).

use std::ops::{Deref, DerefMut};

use bytemuck::Pod;

/// The size of a transparent huge page on x86-64 and most aarch64 kernels.
pub const HUGE_PAGE_BYTES: usize = 2 << 20;

/// Arrays from this size on get a map of their own: below it, one huge page would be mostly
/// unused and the heap's pages are few.
pub const MAPPED_BYTES: usize = HUGE_PAGE_BYTES;

/// An array of `len` elements of `T`, all bits zero when made: a `Vec` below [`MAPPED_BYTES`],
/// an anonymous map with huge pages asked for from there on. It derefs to `[T]`.
pub struct ZeroedArray<T: Pod> {
    storage: Storage<T>,
}

enum Storage<T> {
    Heap(Vec<T>),
    /// The map (whole huge pages) and the number of elements in use.
    Mapped(memmap2::MmapMut, usize),
}

impl<T: Pod> ZeroedArray<T> {
    /// `len` zeroed elements.
    pub fn new(len: usize) -> Self {
        let bytes = len.saturating_mul(size_of::<T>());
        // A map starts on a page, which no `Pod` type's alignment exceeds.
        if bytes >= MAPPED_BYTES && align_of::<T>() <= 4096 {
            let rounded = bytes.next_multiple_of(HUGE_PAGE_BYTES);
            if let Ok(map) = memmap2::MmapOptions::new().len(rounded).map_anon() {
                // Advice only: where it is refused the pages are the ordinary ones.
                #[cfg(unix)]
                let _ = map.advise(memmap2::Advice::HugePage);
                return ZeroedArray { storage: Storage::Mapped(map, len) };
            }
        }
        ZeroedArray { storage: Storage::Heap(vec![T::zeroed(); len]) }
    }

    /// Whether the array has a map of its own (false below [`MAPPED_BYTES`] or if the system
    /// refused the map).
    pub fn is_mapped(&self) -> bool {
        matches!(self.storage, Storage::Mapped(..))
    }
}

impl<T: Pod> From<Vec<T>> for ZeroedArray<T> {
    /// The vector as it is (on the heap), whatever its size.
    fn from(v: Vec<T>) -> Self {
        ZeroedArray { storage: Storage::Heap(v) }
    }
}

impl<T: Pod> Deref for ZeroedArray<T> {
    type Target = [T];

    #[inline(always)]
    fn deref(&self) -> &[T] {
        match &self.storage {
            Storage::Heap(v) => v,
            Storage::Mapped(map, len) => bytemuck::cast_slice(&map[..len * size_of::<T>()]),
        }
    }
}

impl<T: Pod> DerefMut for ZeroedArray<T> {
    #[inline(always)]
    fn deref_mut(&mut self) -> &mut [T] {
        match &mut self.storage {
            Storage::Heap(v) => v,
            Storage::Mapped(map, len) => bytemuck::cast_slice_mut(&mut map[..*len * size_of::<T>()]),
        }
    }
}

impl<T: Pod> Clone for ZeroedArray<T> {
    fn clone(&self) -> Self {
        let mut copy = ZeroedArray::new(self.len());
        copy.copy_from_slice(self);
        copy
    }
}

impl<T: Pod + PartialEq> PartialEq for ZeroedArray<T> {
    fn eq(&self, other: &Self) -> bool {
        **self == **other
    }
}

impl<T: Pod + Eq> Eq for ZeroedArray<T> {}

impl<T: Pod + std::fmt::Debug> std::fmt::Debug for ZeroedArray<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_list().entries(self.iter()).finish()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn small_arrays_are_on_the_heap_and_large_ones_mapped_all_zero() {
        let small = ZeroedArray::<u32>::new(MAPPED_BYTES / 4 - 1);
        assert!(!small.is_mapped());
        assert_eq!(small.len(), MAPPED_BYTES / 4 - 1);
        // Not a multiple of the huge page: the map is rounded up, the slice is not.
        let large = ZeroedArray::<u32>::new(MAPPED_BYTES / 4 + 3);
        assert!(large.is_mapped(), "an anonymous map is refused on this system");
        assert_eq!(large.len(), MAPPED_BYTES / 4 + 3);
        assert!(small.iter().chain(large.iter()).all(|x| *x == 0));
    }

    #[test]
    fn a_mapped_array_keeps_what_is_written_and_clones_equal() {
        let mut a = ZeroedArray::<u32>::new(1 << 20);
        for (i, x) in a.iter_mut().enumerate() {
            *x = i as u32 * 3;
        }
        let b = a.clone();
        assert!(b.is_mapped());
        assert_eq!(a, b);
        assert_eq!(b[12345], 37035);
        assert_eq!(*b.last().expect("non-empty"), ((1 << 20) - 1) * 3);
        let heap = ZeroedArray::from(b.to_vec());
        assert!(!heap.is_mapped());
        assert_eq!(heap, a);
        a[7] = 1;
        assert_ne!(a, b);
    }

    #[test]
    fn empty_and_byte_arrays() {
        let empty = ZeroedArray::<u8>::new(0);
        assert!(empty.is_empty());
        assert_eq!(format!("{empty:?}"), "[]");
        let bytes = ZeroedArray::<u8>::new(MAPPED_BYTES);
        assert!(bytes.is_mapped());
        assert_eq!(bytes.len(), MAPPED_BYTES);
    }
}
