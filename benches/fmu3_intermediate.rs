//! FMI 3.0 fmi3DoStep with and without the intermediate-update callback, beside FMI 2.0's
//! fmi2DoStep, in one process through the exported C functions (the rlib's `extern "C"`
//! symbols, the callback a C-ABI function that sets the two inputs with fmi3SetFloat64).
//!
//! `cargo bench --bench fmu3_intermediate` prints ns per communication step for:
//! FMI 2 at H = 1e-5 s; FMI 3 at H = 1e-5 s without callback; FMI 3 with the callback at
//! H = 1e-5 s (one callback per step) and H = 1e-3 s (100 callbacks per step; also ns per
//! internal node). Each figure is the best of ROUNDS runs of the same simulated span
//! (0.2 s), the cases interleaved in every round so that they share the machine's state.

use fractional_isolator::fmi::exports::*;
use fractional_isolator::fmi::exports3::*;
use fractional_isolator::fmi::types::*;
use fractional_isolator::fmi::types3::*;
use fractional_isolator::fmi::vars::GUID;
use std::ffi::CString;
use std::time::Instant;

const SPAN: f64 = 0.2;
const ROUNDS: usize = 7;
const IN: [u32; 2] = [1, 2];
const OUT: [u32; 2] = [3, 4];

fn x_at(t: f64) -> [f64; 2] {
    [1e-3 * (1.0 - (-t / 2e-3).exp()), 1e-4 * (2.0 * std::f64::consts::PI * 300.0 * t).sin()]
}

/// The environment of the FMI 3 callback: the instance to set the inputs on.
struct Env {
    c: fmi3Instance,
}

unsafe extern "C" fn update(env: fmi3InstanceEnvironment, t: f64, _: bool, _: bool, _: bool, _: bool, early: *mut bool, _: *mut f64) {
    let env = unsafe { &*(env as *const Env) };
    let x = x_at(t);
    let s = unsafe { fmi3SetFloat64(env.c, IN.as_ptr(), 2, x.as_ptr(), 2) };
    assert_eq!(s, fmi3Status::fmi3OK);
    unsafe { *early = false };
}

unsafe extern "C" fn log2(_: *mut libc::c_void, _: *const libc::c_char, _: fmi2Status, _: *const libc::c_char, _: *const libc::c_char) {}
unsafe extern "C" fn log3(_: fmi3InstanceEnvironment, _: fmi3Status, _: fmi3String, _: fmi3String) {}

/// FMI 2: ns per step of `h` over SPAN.
fn fmi2(h: f64) -> f64 {
    type Plain = unsafe extern "C" fn(*mut libc::c_void, *const libc::c_char, fmi2Status, *const libc::c_char, *const libc::c_char);
    type Var = unsafe extern "C" fn(*mut libc::c_void, *const libc::c_char, fmi2Status, *const libc::c_char, *const libc::c_char, ...);
    let cb = fmi2CallbackFunctions {
        logger: Some(unsafe { std::mem::transmute::<Plain, Var>(log2) }),
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        componentEnvironment: std::ptr::null_mut(),
    };
    let guid = CString::new(GUID).unwrap();
    let n = (SPAN / h).round() as usize;
    unsafe {
        let c = fmi2Instantiate(c"b2".as_ptr(), fmi2CoSimulation, guid.as_ptr(), std::ptr::null(), &cb, 0, 0);
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 1, SPAN), fmi2Status::fmi2OK);
        assert_eq!(fmi2EnterInitializationMode(c), fmi2Status::fmi2OK);
        assert_eq!(fmi2ExitInitializationMode(c), fmi2Status::fmi2OK);
        let mut out = [0.0; 2];
        let t0 = Instant::now();
        for k in 0..n {
            let t = k as f64 * h;
            let x = x_at(t);
            fmi2SetReal(c, IN.as_ptr(), 2, x.as_ptr());
            assert_eq!(fmi2DoStep(c, t, h, 1), fmi2Status::fmi2OK);
            fmi2GetReal(c, OUT.as_ptr(), 2, out.as_mut_ptr());
        }
        let ns = t0.elapsed().as_nanos() as f64 / n as f64;
        std::hint::black_box(out);
        fmi2FreeInstance(c);
        ns
    }
}

/// FMI 3: ns per step of `h` over SPAN, with or without the callback; and the callbacks made.
fn fmi3(h: f64, callback: bool) -> (f64, usize) {
    let guid = CString::new(GUID).unwrap();
    let n = (SPAN / h).round() as usize;
    let mut env = Box::new(Env { c: std::ptr::null_mut() });
    let envp = &mut *env as *mut Env as fmi3InstanceEnvironment;
    let cb: fmi3IntermediateUpdateCallback = if callback { Some(update) } else { None };
    unsafe {
        let c = fmi3InstantiateCoSimulation(c"b3".as_ptr(), guid.as_ptr(), std::ptr::null(), false, false, false, false, IN.as_ptr(), 2, envp, Some(log3), cb);
        assert!(!c.is_null());
        env.c = c;
        assert_eq!(fmi3EnterInitializationMode(c, false, 0.0, 0.0, true, SPAN), fmi3Status::fmi3OK);
        assert_eq!(fmi3ExitInitializationMode(c), fmi3Status::fmi3OK);
        let (mut e, mut term, mut early, mut last) = (false, false, false, 0.0);
        let mut out = [0.0; 2];
        let t0 = Instant::now();
        for k in 0..n {
            let t = k as f64 * h;
            let x = x_at(t);
            fmi3SetFloat64(c, IN.as_ptr(), 2, x.as_ptr(), 2);
            assert_eq!(fmi3DoStep(c, t, h, true, &mut e, &mut term, &mut early, &mut last), fmi3Status::fmi3OK);
            fmi3GetFloat64(c, OUT.as_ptr(), 2, out.as_mut_ptr(), 2);
        }
        let ns = t0.elapsed().as_nanos() as f64 / n as f64;
        std::hint::black_box(out);
        let calls = (*(c as *const fractional_isolator::fmi::instance::Instance)).intermediate.as_ref().map_or(0, |cb| cb.calls as usize);
        fmi3FreeInstance(c);
        (ns, calls)
    }
}

fn main() {
    let mut best = [f64::INFINITY; 4];
    let mut calls = [0usize; 4];
    for _ in 0..ROUNDS {
        let r = [(fmi2(1e-5), 0), fmi3(1e-5, false), fmi3(1e-5, true), fmi3(1e-3, true)];
        for i in 0..4 {
            best[i] = best[i].min(r[i].0);
            calls[i] = r[i].1;
        }
    }
    let steps3 = (SPAN / 1e-3).round() as usize;
    println!("fmu3_intermediate: best of {ROUNDS} runs of {SPAN} s simulated, ns per communication step");
    println!("  FMI 2 fmi2DoStep, H = 1e-5 s:                        {:9.1} ns", best[0]);
    println!("  FMI 3 fmi3DoStep, H = 1e-5 s, no callback:           {:9.1} ns  ({:.3}x FMI 2)", best[1], best[1] / best[0]);
    println!("  FMI 3 with callback, H = 1e-5 s ({} callbacks/step):  {:9.1} ns  ({:.3}x FMI 2)", calls[2] / (SPAN / 1e-5).round() as usize, best[2], best[2] / best[0]);
    println!(
        "  FMI 3 with callback, H = 1e-3 s ({} callbacks/step): {:9.1} ns  = {:.1} ns per internal node ({:.3}x FMI 2 per 1e-5 s)",
        calls[3] / steps3, best[3], best[3] / 100.0, best[3] / 100.0 / best[0]
    );
}
