//! A counting global allocator: bytes live on the current thread (to see whether a call
//! that returns nothing, such as fmi2FreeInstance, really freed what it held). Each test
//! crate that uses it declares `#[global_allocator] static ALLOC: Counting = Counting;`.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

pub struct Counting;
thread_local! {
    static LIVE: Cell<i64> = const { Cell::new(0) };
}
fn add_live(d: i64) {
    let _ = LIVE.try_with(|c| c.set(c.get() + d));
}
/// Bytes allocated and not yet freed by the current thread.
pub fn live() -> i64 {
    LIVE.with(|c| c.get())
}
// SAFETY: every method forwards to the system allocator with the caller's arguments and
// only adds bookkeeping in a thread-local counter.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        let p = unsafe { System.alloc(l) };
        if !p.is_null() {
            add_live(l.size() as i64);
        }
        p
    }
    unsafe fn alloc_zeroed(&self, l: Layout) -> *mut u8 {
        let p = unsafe { System.alloc_zeroed(l) };
        if !p.is_null() {
            add_live(l.size() as i64);
        }
        p
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) };
        add_live(-(l.size() as i64));
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, new: usize) -> *mut u8 {
        let q = unsafe { System.realloc(p, l, new) };
        if !q.is_null() {
            add_live(new as i64 - l.size() as i64);
        }
        q
    }
}
