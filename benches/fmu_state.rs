//! Issue 9, point 6 (benchmark): the cost of a rollback through the exported C API,
//! fmi2GetFMUstate (into one reused state object) + fmi2SetFMUstate, next to the cost of the
//! fmi2DoStep it replaces (communication step 1e-4 s = 10 internal steps of 1e-5 s, and
//! 5e-5 s = 5 internal steps), and the heap allocations of each (a counting allocator).
//!
//! `cargo bench --bench fmu_state` (default settings, compressed memory, a 550 Hz input with
//! its derivative; fastest of 7 repetitions of 20000 operations each).

use fractional_isolator::fmi::exports::*;
use fractional_isolator::fmi::types::fmi2Status::fmi2OK;
use fractional_isolator::fmi::types::*;
use fractional_isolator::fmi::vars::{Var, GUID};
use libc::{c_char, c_void};
use std::alloc::{GlobalAlloc, Layout, System};
use std::ffi::CString;
use std::sync::atomic::{AtomicU64, Ordering::Relaxed};
use std::time::Instant;

struct Counting;
static ALLOCS: AtomicU64 = AtomicU64::new(0);
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Relaxed);
        System.alloc(l)
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        System.dealloc(p, l)
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        ALLOCS.fetch_add(1, Relaxed);
        System.realloc(p, l, n)
    }
}
#[global_allocator]
static A: Counting = Counting;

extern "C" fn log_cb(_env: *mut c_void, _name: *const c_char, status: fmi2Status, _cat: *const c_char, msg: *const c_char) {
    if status != fmi2OK && !msg.is_null() {
        eprintln!("FMU: {:?}: {}", status, unsafe { std::ffi::CStr::from_ptr(msg) }.to_string_lossy());
    }
}

/// The logger as the (variadic) C callback type (the FMU passes no variadic arguments).
fn logger() -> fmi2CallbackLogger {
    type Plain = extern "C" fn(*mut c_void, *const c_char, fmi2Status, *const c_char, *const c_char);
    let f: Plain = log_cb;
    Some(unsafe { std::mem::transmute::<Plain, unsafe extern "C" fn(*mut c_void, *const c_char, fmi2Status, *const c_char, *const c_char, ...)>(f) })
}

fn vr(v: Var) -> u32 {
    v.info().vr
}

/// Fastest ns per operation over `reps` repetitions of `n` calls of `op`, and the heap
/// allocations per operation of the last repetition.
fn measure(reps: usize, n: usize, mut op: impl FnMut(usize)) -> (f64, f64) {
    let mut best = f64::INFINITY;
    let mut allocs = 0;
    for _ in 0..reps {
        let a0 = ALLOCS.load(Relaxed);
        let t0 = Instant::now();
        for k in 0..n {
            op(k);
        }
        let ns = t0.elapsed().as_nanos() as f64 / n as f64;
        allocs = ALLOCS.load(Relaxed) - a0;
        best = best.min(ns);
    }
    (best, allocs as f64 / n as f64)
}

fn main() {
    let cb = fmi2CallbackFunctions {
        logger: logger(),
        allocateMemory: Some(libc::calloc),
        freeMemory: Some(libc::free),
        stepFinished: None,
        componentEnvironment: std::ptr::null_mut(),
    };
    let name = CString::new("bench").unwrap();
    let guid = CString::new(GUID).unwrap();
    let w = 2.0 * std::f64::consts::PI * 550.0;
    let (x1, x2) = (vr(Var::X1), vr(Var::X2));
    let ins = [x1, x2];
    let outs = [vr(Var::F1), vr(Var::F2)];
    let order = [1, 1];
    let (reps, n) = (7, 20000);
    println!("fmi2GetFMUstate + fmi2SetFMUstate vs fmi2DoStep (fastest of {reps} x {n}):");
    for h in [1e-4, 5e-5] {
        unsafe {
            let c = fmi2Instantiate(name.as_ptr(), fmi2CoSimulation, guid.as_ptr(), std::ptr::null(), &cb, fmi2False, fmi2False);
            assert!(!c.is_null());
            assert_eq!(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0), fmi2OK);
            assert_eq!(fmi2EnterInitializationMode(c), fmi2OK);
            assert_eq!(fmi2ExitInitializationMode(c), fmi2OK);
            let mut t = 0.0;
            let mut k_step = 0u64;
            let mut step = |c: fmi2Component| {
                let tt = k_step as f64 * h;
                let x = [2e-4 * (w * tt).sin(), 0.0];
                let dx = [2e-4 * w * (w * tt).cos(), 0.0];
                assert_eq!(fmi2SetReal(c, ins.as_ptr(), 2, x.as_ptr()), fmi2OK);
                assert_eq!(fmi2SetRealInputDerivatives(c, ins.as_ptr(), 2, order.as_ptr(), dx.as_ptr()), fmi2OK);
                assert_eq!(fmi2DoStep(c, tt, h, fmi2True), fmi2OK);
                let mut f = [0.0; 2];
                assert_eq!(fmi2GetReal(c, outs.as_ptr(), 2, f.as_mut_ptr()), fmi2OK);
                k_step += 1;
                t = tt + h;
            };
            for _ in 0..1000 {
                step(c);
            }
            let internal = (h / 1e-5).round();
            let (ns_step, al_step) = measure(reps, n, |_| step(c));
            let mut s: fmi2FMUstate = std::ptr::null_mut();
            assert_eq!(fmi2GetFMUstate(c, &mut s), fmi2OK);
            let (ns_get, al_get) = measure(reps, n, |_| assert_eq!(fmi2GetFMUstate(c, &mut s), fmi2OK));
            let (ns_set, al_set) = measure(reps, n, |_| assert_eq!(fmi2SetFMUstate(c, s), fmi2OK));
            let (ns_pair, al_pair) = measure(reps, n, |_| {
                assert_eq!(fmi2GetFMUstate(c, &mut s), fmi2OK);
                assert_eq!(fmi2SetFMUstate(c, s), fmi2OK);
            });
            println!(
                "  doStep of {h:e} s ({internal} internal steps, with SetReal, SetRealInputDerivatives, GetReal): {ns_step:8.0} ns, {al_step:.2} allocations"
            );
            println!("  fmi2GetFMUstate (reused state object):                                   {ns_get:8.0} ns, {al_get:.2} allocations");
            println!("  fmi2SetFMUstate:                                                         {ns_set:8.0} ns, {al_set:.2} allocations");
            println!(
                "  Get + Set:                                                               {ns_pair:8.0} ns, {al_pair:.2} allocations = {:.2} doSteps of {internal} internal steps",
                ns_pair / ns_step
            );
            let _ = t;
            assert_eq!(fmi2FreeFMUstate(c, &mut s), fmi2OK);
            fmi2FreeInstance(c);
        }
    }
}
