//! Issue 5, point 6 (benchmark): long runs and many instances through the exported C API.
//!
//! `cargo bench --bench fmu_long_run` (1e7 internal steps, 1000 instances);
//! `cargo bench --bench fmu_long_run -- --quick` (1e6 steps, 100 instances).
//!
//! Part 1: one instance, communication step 1e-4 s (10 internal steps of 1e-5 s per
//! fmi2DoStep), a 550 Hz input with its derivative set every step, outputs read every step.
//! Every 1e6 internal steps (1e5 in --quick) it prints RSS (VmRSS of /proc/self/status) and
//! the ns per internal step of that interval; at the end the RSS growth after warm-up (the
//! first interval) and the ratio of the slowest interval to the first.
//! Part 2: 1000 instances alive at once (instantiated, initialized, 100 steps each): RSS
//! delta / 1000 = memory per instance, next to Isolator::state_bytes and the serialized
//! FMU-state size, and the live heap bytes per instance split into the FMI side (made by
//! fmi2Instantiate) and the stepper (made by fmi2ExitInitializationMode), counted by a
//! wrapping global allocator.

use fractional_isolator::fmi::exports::*;
use fractional_isolator::fmi::instance::Instance;
use fractional_isolator::fmi::types::*;
use fractional_isolator::fmi::vars::{Var, GUID};
use libc::{c_char, c_void};
use std::ffi::CString;
use std::alloc::{GlobalAlloc, Layout, System};
use std::hint::black_box;
use std::sync::atomic::{AtomicUsize, Ordering::Relaxed};
use std::time::Instant;

/// Live heap bytes (requested sizes) and blocks: counted by a wrapper around the system
/// allocator, so part 2 can split an instance's heap into the FMI side (fmi2Instantiate)
/// and the stepper (fmi2ExitInitializationMode creates the Isolator).
struct Live;
static LIVE_BYTES: AtomicUsize = AtomicUsize::new(0);
static LIVE_BLOCKS: AtomicUsize = AtomicUsize::new(0);

// SAFETY: every call is forwarded unchanged to the system allocator; the counters are atomics.
unsafe impl GlobalAlloc for Live {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        LIVE_BYTES.fetch_add(l.size(), Relaxed);
        LIVE_BLOCKS.fetch_add(1, Relaxed);
        // SAFETY: the caller's contract, passed on.
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        LIVE_BYTES.fetch_sub(l.size(), Relaxed);
        LIVE_BLOCKS.fetch_sub(1, Relaxed);
        // SAFETY: as above.
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, new: usize) -> *mut u8 {
        LIVE_BYTES.fetch_add(new, Relaxed);
        LIVE_BYTES.fetch_sub(l.size(), Relaxed);
        // SAFETY: as above.
        unsafe { System.realloc(p, l, new) }
    }
}

#[global_allocator]
static GLOBAL: Live = Live;

fn live() -> (usize, usize) {
    (LIVE_BYTES.load(Relaxed), LIVE_BLOCKS.load(Relaxed))
}

fn rss_kib() -> u64 {
    let s = std::fs::read_to_string("/proc/self/status").expect("/proc/self/status");
    s.lines()
        .find(|l| l.starts_with("VmRSS:"))
        .and_then(|l| l.split_whitespace().nth(1))
        .and_then(|v| v.parse().ok())
        .expect("VmRSS")
}

extern "C" fn log_cb(_env: *mut c_void, _name: *const c_char, status: fmi2Status, _cat: *const c_char, msg: *const c_char) {
    if status != fmi2Status::fmi2OK && !msg.is_null() {
        eprintln!("FMU: {:?}: {}", status, unsafe { std::ffi::CStr::from_ptr(msg) }.to_string_lossy());
    }
}

/// The logger as the (variadic) C callback type: the FMU passes no variadic arguments, so
/// a non-variadic function is called correctly (as fmpy declares it; see tests/fmi_util).
fn logger() -> fmi2CallbackLogger {
    type Plain = extern "C" fn(*mut c_void, *const c_char, fmi2Status, *const c_char, *const c_char);
    let f: Plain = log_cb;
    Some(unsafe { std::mem::transmute::<Plain, unsafe extern "C" fn(*mut c_void, *const c_char, fmi2Status, *const c_char, *const c_char, ...)>(f) })
}

fn callbacks() -> fmi2CallbackFunctions {
    fmi2CallbackFunctions {
        logger: logger(),
        allocateMemory: Some(libc::calloc),
        freeMemory: Some(libc::free),
        stepFinished: None,
        componentEnvironment: std::ptr::null_mut(),
    }
}

fn vr(v: Var) -> u32 {
    v.info().vr
}

fn ok(s: fmi2Status, what: &str) {
    assert_eq!(s, fmi2Status::fmi2OK, "{what}");
}

fn instantiate(cb: &fmi2CallbackFunctions, name: &str) -> fmi2Component {
    let name = CString::new(name).unwrap();
    let guid = CString::new(GUID).unwrap();
    let c = unsafe { fmi2Instantiate(name.as_ptr(), fmi2CoSimulation, guid.as_ptr(), std::ptr::null(), cb, fmi2False, fmi2False) };
    assert!(!c.is_null());
    c
}

fn init(c: fmi2Component, stop: f64) {
    unsafe {
        ok(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2True, stop), "setup");
        ok(fmi2EnterInitializationMode(c), "enter");
        ok(fmi2ExitInitializationMode(c), "exit");
    }
}

fn internal_steps(c: fmi2Component) -> u64 {
    // read through the rlib: the C API has no such getter
    unsafe { &*(c as *const Instance) }.model.isolator.as_ref().map_or(0, |i| i.internal_steps())
}

// SAFETY (every unsafe block below): the C API is called as FMI 2.0 prescribes (live
// components, arrays of the given lengths, NUL-terminated strings); the `Instance` casts
// read a component this process created and still owns.
fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    let total: u64 = if quick { 1_000_000 } else { 10_000_000 };
    let interval: u64 = total / 10;
    let n_inst = if quick { 100 } else { 1000 };
    let cb = callbacks();
    let h: f64 = 1e-4;
    let max_step: f64 = 1e-5;
    let per_call = (h / max_step).round() as u64;
    let calls = total / per_call;
    let stop = calls as f64 * h;

    println!("== part 1: {total:e} internal steps through fmi2DoStep (h = {h:e} s, max_step = {max_step:e} s, simulated {stop} s)");
    let rss0 = rss_kib();
    let c = instantiate(&cb, "long");
    init(c, stop);
    let (x1, f1, f2, y) = (vr(Var::X1), vr(Var::F1), vr(Var::F2), vr(Var::Y));
    let outs = [f1, f2, y];
    let w = 2.0 * std::f64::consts::PI * 550.0;
    let (cr, sr) = ((w * h).cos(), (w * h).sin());
    let (mut sn, mut cs) = (0.0f64, 1.0f64);
    let mut o = [0.0f64; 3];
    let mut acc = 0.0;
    let mut t_int = Instant::now();
    let mut steps_int = 0u64;
    let mut rows: Vec<(u64, u64, f64)> = Vec::new();
    println!("{:>12} {:>12} {:>10} {:>12}", "steps", "sim time s", "RSS KiB", "ns/step");
    println!("{:>12} {:>12} {:>10} {:>12}", 0, 0.0, rss_kib(), "-");
    let t_all = Instant::now();
    for k in 0..calls {
        let t = k as f64 * h;
        let x = 2e-4 * sn;
        let dx = 2e-4 * w * cs;
        (sn, cs) = (sn * cr + cs * sr, cs * cr - sn * sr);
        unsafe {
            ok(fmi2SetReal(c, &x1, 1, &x), "set");
            ok(fmi2SetRealInputDerivatives(c, &x1, 1, &1, &dx), "der");
            ok(fmi2DoStep(c, t, h, fmi2True), "step");
            ok(fmi2GetReal(c, outs.as_ptr(), 3, o.as_mut_ptr()), "get");
        }
        acc += o[1];
        let n = internal_steps(c);
        if n >= steps_int + interval || k + 1 == calls {
            let dt = t_int.elapsed().as_secs_f64();
            let ns = dt * 1e9 / (n - steps_int) as f64;
            let rss = rss_kib();
            println!("{:>12} {:>12.3} {:>10} {:>12.1}", n, (k + 1) as f64 * h, rss, ns);
            rows.push((n, rss, ns));
            steps_int = n;
            t_int = Instant::now();
        }
    }
    black_box(acc);
    let secs = t_all.elapsed().as_secs_f64();
    let n = internal_steps(c);
    assert!(n >= total, "{n} internal steps");
    let warm = rows[0].1;
    let rss_max = rows.iter().map(|r| r.1).max().unwrap();
    let first_ns = rows[0].2;
    let worst = rows.iter().map(|r| r.2).fold(0.0, f64::max);
    let best = rows.iter().map(|r| r.2).fold(f64::INFINITY, f64::min);
    println!(
        "summary: {n} internal steps in {secs:.2} s ({:.1} ns/step overall, real-time factor {:.1}); RSS before the instance {rss0} KiB, after warm-up {warm} KiB, max {rss_max} KiB: growth after warm-up {} KiB; ns/step per interval {best:.1} .. {worst:.1} (last/first {:.2})",
        secs * 1e9 / n as f64,
        stop / secs,
        rss_max as i64 - warm as i64,
        rows.last().unwrap().2 / first_ns
    );
    let state_bytes = unsafe { &*(c as *const Instance) }.model.isolator.as_ref().unwrap().state_bytes();
    unsafe {
        ok(fmi2Terminate(c), "terminate");
        fmi2FreeInstance(c);
    }

    println!("== part 2: {n_inst} instances alive at once (each initialized and stepped 100 times)");
    let rss_a = rss_kib();
    let mut all = Vec::with_capacity(n_inst);
    let names: Vec<String> = (0..n_inst).map(|i| format!("i{i}")).collect();
    let (mut fmi_bytes, mut fmi_blocks, mut iso_bytes, mut iso_blocks) = (0, 0, 0, 0);
    for (i, name) in names.iter().enumerate() {
        let l0 = live();
        let c = instantiate(&cb, name);
        let l1 = live();
        init(c, 0.06);
        let l2 = live();
        (fmi_bytes, fmi_blocks) = (fmi_bytes + l1.0 - l0.0, fmi_blocks + l1.1 - l0.1);
        (iso_bytes, iso_blocks) = (iso_bytes + l2.0 - l1.0, iso_blocks + l2.1 - l1.1);
        for k in 0..100 {
            let x = 1e-4 * (i as f64 + 1.0) * (k as f64 * 1e-3).sin();
            unsafe {
                ok(fmi2SetReal(c, &x1, 1, &x), "set");
                ok(fmi2DoStep(c, k as f64 * 1e-5, 1e-5, fmi2True), "step");
            }
        }
        all.push(c);
    }
    let rss_b = rss_kib();
    let per = (rss_b as f64 - rss_a as f64) * 1024.0 / n_inst as f64;
    let one = unsafe { &*(all[0] as *const Instance) };
    let sb = one.model.isolator.as_ref().unwrap().state_bytes();
    let mut s: fmi2FMUstate = std::ptr::null_mut();
    let mut ser = 0usize;
    unsafe {
        ok(fmi2GetFMUstate(all[0], &mut s), "get state");
        ok(fmi2SerializedFMUstateSize(all[0], s, &mut ser), "size");
        ok(fmi2FreeFMUstate(all[0], &mut s), "free state");
    }
    println!(
        "RSS {rss_a} KiB -> {rss_b} KiB with {n_inst} instances: {:.0} bytes per instance (RSS delta / {n_inst}); Isolator::state_bytes = {sb} (stop time 0.06 s), {state_bytes} for the long run's instance; std::mem::size_of::<Instance>() = {}; serialized FMU state {ser} bytes",
        per,
        std::mem::size_of::<Instance>()
    );
    println!(
        "heap per instance (requested bytes, live): FMI side (fmi2Instantiate: Instance box, logger) {} bytes in {} blocks; stepper (fmi2ExitInitializationMode: Isolator tables and history) {} bytes in {} blocks",
        fmi_bytes / n_inst,
        fmi_blocks / n_inst,
        iso_bytes / n_inst,
        iso_blocks / n_inst
    );
    for c in all {
        unsafe { fmi2FreeInstance(c) };
    }
    let rss_c = rss_kib();
    // glibc keeps freed small blocks in its arenas; malloc_trim returns them to the system
    let trimmed = unsafe { libc::malloc_trim(0) };
    println!("RSS after freeing them: {rss_c} KiB; after malloc_trim(0) (returned memory: {trimmed}): {} KiB", rss_kib());
}
