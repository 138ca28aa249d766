//! A counting global allocator: bytes currently allocated by the process and a resettable
//! high-water mark, so a step's peak memory above the level before it (the paper's "peak memory",
//! parameters excluded) can be measured without an external profiler.
//!
//! A `#[global_allocator]` can only be declared once, in the final binary (or an integration test
//! file):
//!
//! ```ignore
//! #[global_allocator]
//! static ALLOC: hamlet::metrics::alloc::CountingAllocator = hamlet::metrics::alloc::CountingAllocator;
//! ```
//!
//! Without that line every reading is `None` and `hamlet_act_peak_memory_bytes` stays empty.
//!
//! The counters are process-wide. With one compute thread (the server's default) a step's
//! reading is exact up to whatever the async runtime allocates meanwhile (request decoding, a
//! few KiB); with several compute threads stepping at once the readings overlap and are an upper
//! bound.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

static CURRENT: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);
static INSTALLED: AtomicBool = AtomicBool::new(false);

/// The system allocator plus two atomic counters (current and peak bytes).
#[derive(Debug, Default, Clone, Copy)]
pub struct CountingAllocator;

impl CountingAllocator {
    #[inline]
    fn added(size: usize) {
        let now = CURRENT
            .fetch_add(size, Ordering::Relaxed)
            .wrapping_add(size);
        PEAK.fetch_max(now, Ordering::Relaxed);
    }

    #[inline]
    fn removed(size: usize) {
        CURRENT.fetch_sub(size, Ordering::Relaxed);
    }
}

// SAFETY: every call is forwarded unchanged to `System`; the counters only observe sizes.
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            Self::added(layout.size());
            if !INSTALLED.load(Ordering::Relaxed) {
                INSTALLED.store(true, Ordering::Relaxed);
            }
        }
        p
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { System.alloc_zeroed(layout) };
        if !p.is_null() {
            Self::added(layout.size());
        }
        p
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) };
        Self::removed(layout.size());
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let p = unsafe { System.realloc(ptr, layout, new_size) };
        if !p.is_null() {
            Self::removed(layout.size());
            Self::added(new_size);
        }
        p
    }
}

/// True once the counting allocator has served an allocation, i.e. it is the global allocator.
pub fn is_installed() -> bool {
    INSTALLED.load(Ordering::Relaxed)
}

/// Bytes allocated and not yet freed, process-wide.
pub fn current_bytes() -> usize {
    CURRENT.load(Ordering::Relaxed)
}

/// A window over which the peak is measured: opened before a step, read after it.
#[derive(Debug, Clone, Copy)]
pub struct PeakWindow {
    baseline: usize,
}

impl PeakWindow {
    /// Resets the high-water mark to the current level and remembers that level.
    pub fn start() -> Self {
        let baseline = CURRENT.load(Ordering::Relaxed);
        PEAK.store(baseline, Ordering::Relaxed);
        PeakWindow { baseline }
    }

    /// Peak bytes above the level at [`PeakWindow::start`]; `None` if the allocator is not
    /// installed (the counters would read 0 and mean nothing).
    pub fn peak_above_baseline(&self) -> Option<usize> {
        if !is_installed() {
            return None;
        }
        Some(PEAK.load(Ordering::Relaxed).saturating_sub(self.baseline))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counters_follow_direct_calls() {
        // The unit-test binary does not install the allocator; drive it by hand.
        let a = CountingAllocator;
        let w = PeakWindow::start();
        let layout = Layout::from_size_align(1 << 16, 8).unwrap();
        unsafe {
            let p = a.alloc(layout);
            assert!(!p.is_null());
            let p = a.realloc(p, layout, 1 << 17);
            assert!(!p.is_null());
            a.dealloc(p, Layout::from_size_align(1 << 17, 8).unwrap());
        }
        assert!(is_installed());
        // Other test threads allocate through `System` (not counted), so the peak is exact here.
        assert!(w.peak_above_baseline().unwrap() >= 1 << 17);
    }
}
