//! Issue 11, point 2: no heap allocation in any call of a master's stepping loop.
//!
//! A counting `#[global_allocator]` (per thread, so the test harness's own threads do not
//! enter) wraps the system allocator. After initialization each case runs a few thousand
//! communication steps through the exported C functions - fmi2SetReal (x1, x2),
//! fmi2SetRealInputDerivatives, fmi2DoStep, fmi2GetReal (F1, F2, y) - and fails on ANY
//! allocation in any of them, naming the function and the step. Cases: communication points
//! on the grid (h = max_step), 10 internal steps per call, points between grid nodes (dense
//! output, irregular steps), no stop time (default horizon), held inputs, and a run long
//! enough (> CORRECTION_LEN = 1024 steps) that the far-history modes carry the history.
//! A first test checks that the counter sees an allocation at all.

mod fmi_util;

use fmi_util::*;
use fractional_isolator::fmi::exports::*;
use fractional_isolator::fmi::types::fmi2True;
use fractional_isolator::fmi::vars::Var;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

// SAFETY: every call is forwarded unchanged to the system allocator; the counter is a
// const-initialized thread-local Cell (no allocation, no re-entry).
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.with(|c| c.set(c.get() + 1));
        // SAFETY: the caller's contract for GlobalAlloc::alloc, passed on.
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.with(|c| c.set(c.get() + 1));
        // SAFETY: as above.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.with(|c| c.set(c.get() + 1));
        // SAFETY: as above.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: as above.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations() -> u64 {
    ALLOCATIONS.with(|c| c.get())
}

/// Runs `f` and returns its result and the number of allocations it made on this thread.
fn counted<T>(f: impl FnOnce() -> T) -> (T, u64) {
    let a = allocations();
    let r = f();
    (r, allocations() - a)
}

#[test]
fn the_counter_sees_an_allocation() {
    let (v, n) = counted(|| std::hint::black_box(Vec::<u8>::with_capacity(16)));
    drop(v);
    assert_eq!(n, 1, "the counting allocator does not count: the tests below would prove nothing");
    let (_, n) = counted(|| std::hint::black_box(1.0f64).sin());
    assert_eq!(n, 0);
}

struct Case {
    name: &'static str,
    /// communication steps of the run
    steps: usize,
    /// communication step sizes, cycled
    h: &'static [f64],
    derivatives: bool,
    stop: bool,
}

/// Per function, the first step with an allocation and the total number of allocations.
#[derive(Default, Debug)]
struct Tally {
    first: Option<(usize, &'static str)>,
    count: [u64; 4],
}

const NAMES: [&str; 4] = ["fmi2SetReal", "fmi2SetRealInputDerivatives", "fmi2DoStep", "fmi2GetReal"];

fn run(case: &Case) -> Tally {
    let f = Fmu::new();
    let total: f64 = (0..case.steps).map(|k| case.h[k % case.h.len()]).sum();
    f.init(0.0, case.stop.then_some(total * 1.01));
    let ins = [vr(Var::X1), vr(Var::X2)];
    let outs = [vr(Var::F1), vr(Var::F2), vr(Var::Y)];
    let order = [1, 1];
    let mut o = [0.0; 3];
    let mut tally = Tally::default();
    let mut t = 0.0;
    let w = 2.0 * std::f64::consts::PI * 550.0;
    for k in 0..case.steps {
        let h = case.h[k % case.h.len()];
        let x = [2e-4 * (w * t).sin(), -1e-4 * (w * t).cos()];
        let dx = [2e-4 * w * (w * t).cos(), 1e-4 * w * (w * t).sin()];
        // SAFETY (the four calls): f.c is a live instance; every array holds n elements
        let calls: [(usize, u64); 4] = [
            (0, counted(|| assert_eq!(unsafe { fmi2SetReal(f.c, ins.as_ptr(), 2, x.as_ptr()) }, fmi2OK)).1),
            (1, if case.derivatives {
                counted(|| assert_eq!(unsafe { fmi2SetRealInputDerivatives(f.c, ins.as_ptr(), 2, order.as_ptr(), dx.as_ptr()) }, fmi2OK)).1
            } else {
                0
            }),
            (2, counted(|| assert_eq!(unsafe { fmi2DoStep(f.c, t, h, fmi2True) }, fmi2OK, "{:?}", f.messages())).1),
            (3, counted(|| assert_eq!(unsafe { fmi2GetReal(f.c, outs.as_ptr(), 3, o.as_mut_ptr()) }, fmi2OK)).1),
        ];
        for (i, n) in calls {
            tally.count[i] += n;
            if n > 0 && tally.first.is_none() {
                tally.first = Some((k, NAMES[i]));
            }
        }
        assert!(o.iter().all(|v| v.is_finite()), "{}: non-finite outputs at step {k}", case.name);
        t += h;
    }
    tally
}

fn check(case: Case) {
    let tally = run(&case);
    let per: Vec<String> = NAMES.iter().zip(tally.count).map(|(n, c)| format!("{n}: {c}")).collect();
    eprintln!("{}: {} communication steps, allocations {}", case.name, case.steps, per.join(", "));
    assert!(
        tally.first.is_none(),
        "{}: {} allocations in the stepping loop ({}); the first in {} at communication step {}",
        case.name,
        tally.count.iter().sum::<u64>(),
        per.join(", "),
        tally.first.unwrap().1,
        tally.first.unwrap().0
    );
}

#[test]
fn no_allocation_on_grid_points_with_derivatives() {
    check(Case { name: "h = max_step = 1e-5, derivatives, stop time", steps: 3000, h: &[1e-5], derivatives: true, stop: true });
}

#[test]
fn no_allocation_with_ten_internal_steps_per_call() {
    check(Case { name: "h = 1e-4 (10 internal steps), derivatives", steps: 500, h: &[1e-4], derivatives: true, stop: true });
}

/// Irregular steps from the 11th communication point on (the first ten on the grid).
const IRREGULAR_AFTER_START: &[f64] = &[
    1e-5, 1e-5, 1e-5, 1e-5, 1e-5, 1e-5, 1e-5, 1e-5, 1e-5, 1e-5, 0.37e-5, 1.7e-5, 0.5e-5, 0.43e-5, 2e-5, 0.6e-5, 1.4e-5,
];

#[test]
fn no_allocation_between_grid_nodes() {
    // the first step sets the grid (1e-5); after ten grid steps the points end between
    // nodes (dense output) or on them
    check(Case { name: "irregular steps between grid nodes", steps: 3000, h: IRREGULAR_AFTER_START, derivatives: true, stop: true });
}

/// The dense output at the first levels after t0 (a communication point between grid nodes
/// right after the start) works on fixed-size arrays.
#[test]
fn no_allocation_between_grid_nodes_right_after_the_start() {
    // the first step sets the grid (1e-5); the second already ends between nodes
    check(Case {
        name: "irregular steps between grid nodes from the second step on",
        steps: 3000,
        h: &[1e-5, 0.37e-5, 1.7e-5, 0.5e-5, 0.43e-5, 2e-5],
        derivatives: true,
        stop: true,
    });
}

#[test]
fn no_allocation_without_stop_time() {
    check(Case { name: "default horizon (no stop time)", steps: 3000, h: &[1e-5], derivatives: true, stop: false });
}

#[test]
fn no_allocation_with_held_inputs() {
    check(Case { name: "held inputs (no derivatives)", steps: 3000, h: &[1e-5], derivatives: false, stop: true });
}
