//! A counting global allocator for the alloc-free tests (core and sim): each thread counts the
//! allocations it makes. Included by path from both crates' `tests/alloc_free.rs`.
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::Ordering;

struct Counting;

thread_local! {
    // Per thread: the test harness runs tests in parallel threads.
    static ALLOCATIONS_HERE: Cell<usize> = const { Cell::new(0) };
}

/// Allocations made by the calling thread so far.
pub struct Allocations;
impl Allocations {
    pub fn load(&self, _: Ordering) -> usize {
        ALLOCATIONS_HERE.with(|c| c.get())
    }
}
pub static ALLOCATIONS: Allocations = Allocations;

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS_HERE.with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;
