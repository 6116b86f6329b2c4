//! A counting global allocator for tests that prove "no allocation in the control loop".
//!
//! Install it in a test binary and count the allocations of the current thread only, so that
//! other test threads do not disturb the figure:
//!
//! ```ignore
//! #[global_allocator]
//! static ALLOC: denmpc::alloc_counter::CountingAllocator = denmpc::alloc_counter::CountingAllocator;
//!
//! let before = denmpc::alloc_counter::allocations();
//! // ... control updates ...
//! assert_eq!(denmpc::alloc_counter::allocations() - before, 0);
//! ```
#![allow(unsafe_code)] // GlobalAlloc is an unsafe trait; this module only forwards to System.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

thread_local! {
    // const-initialised and without destructor: reading it never allocates.
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

/// Forwards to [`System`] and counts allocations and reallocations per thread.
pub struct CountingAllocator;

// SAFETY: every method forwards to `System` with the caller's arguments unchanged.
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        bump();
        // SAFETY: forwarded contract.
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        bump();
        // SAFETY: forwarded contract.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        bump();
        // SAFETY: forwarded contract.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded contract.
        unsafe { System.dealloc(ptr, layout) }
    }
}

fn bump() {
    // `try_with` fails only during thread teardown; such allocations are not ours to count.
    let _ = ALLOCATIONS.try_with(|n| n.set(n.get() + 1));
}

/// Allocations (including reallocations) made by the current thread so far. Only meaningful
/// when [`CountingAllocator`] is the global allocator.
pub fn allocations() -> u64 {
    ALLOCATIONS.try_with(Cell::get).unwrap_or(0)
}
