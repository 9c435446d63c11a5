//! Heap allocations of rollbacks and of the coupling calls, counted per thread by a counting
//! global allocator, through the exported C functions.
//!
//! - a master's step with the coupling calls (SetReal, SetRealInputDerivatives, DoStep,
//!   GetReal, GetDirectionalDerivative, GetRealOutputDerivatives) allocates only what the
//!   same steps of a bare `Isolator` allocate (0 with the stepper of 2026-12-16 13:00; the
//!   stepper of 13:50 allocates in some steps and in `output_derivatives_with`);
//! - fmi2GetFMUstate into an existing state object and fmi2SetFMUstate copy the state with
//!   `clone_from` (buffers reused): the FMI layer allocates nothing of its own; what is left
//!   is what copying the stepper's `Isolator` into an existing one allocates (`Isolator::
//!   clone_from`, measured here too).

mod fmi_util;
use fmi_util::*;
use fractional_isolator::fmi::exports::*;
use fractional_isolator::fmi::types::*;
use fractional_isolator::fmi::vars::Var;
use fractional_isolator::stepper::{Input, Isolator, Settings};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

thread_local! {
    static COUNT: Cell<u64> = const { Cell::new(0) };
}

struct Counting;
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        COUNT.with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        COUNT.with(|c| c.set(c.get() + 1));
        unsafe { System.realloc(p, l, n) }
    }
}
#[global_allocator]
static A: Counting = Counting;

fn allocations(f: impl FnOnce()) -> u64 {
    let a = COUNT.with(|c| c.get());
    f();
    COUNT.with(|c| c.get()) - a
}

fn coupling_step(f: &Fmu, k: usize, h: f64, output_derivatives: bool) {
    let w = 2.0 * std::f64::consts::PI * 550.0;
    let t = k as f64 * h;
    let ins = [vr(Var::X1), vr(Var::X2)];
    let outs = [vr(Var::F1), vr(Var::F2), vr(Var::Y)];
    let x = [2e-4 * (w * t).sin(), 1e-5];
    let dx = [2e-4 * w * (w * t).cos(), 0.0];
    let mut o = [0.0; 3];
    let mut j = [0.0; 3];
    unsafe {
        assert_eq!(fmi2SetReal(f.c, ins.as_ptr(), 2, x.as_ptr()), fmi2OK);
        assert_eq!(fmi2SetRealInputDerivatives(f.c, ins.as_ptr(), 2, [1, 1].as_ptr(), dx.as_ptr()), fmi2OK);
        assert_eq!(fmi2GetReal(f.c, outs.as_ptr(), 3, o.as_mut_ptr()), fmi2OK);
        assert_eq!(fmi2GetDirectionalDerivative(f.c, outs.as_ptr(), 3, ins.as_ptr(), 2, [1.0, 0.0].as_ptr(), j.as_mut_ptr()), fmi2OK);
        if output_derivatives {
            assert_eq!(fmi2GetRealOutputDerivatives(f.c, outs.as_ptr(), 3, [1, 2, 1].as_ptr(), j.as_mut_ptr()), fmi2OK);
        }
        assert_eq!(fmi2DoStep(f.c, t, h, fmi2True), fmi2OK);
    }
}

/// The same steps (from rest at x = 0, the inputs of `coupling_step`) on a bare `Isolator`:
/// the allocations of its steps `n0..n1` (and of its output derivatives at each point).
fn stepper_allocations(n0: usize, n1: usize, h: f64, output_derivatives: bool) -> u64 {
    let s = Settings { horizon_steps: fractional_isolator::fmi::model::horizon_steps(10.0, 1e-5), ..Settings::default() };
    let mut iso = Isolator::new(&Default::default(), &s, 0.0, 0.0, 0.0).unwrap();
    let w = 2.0 * std::f64::consts::PI * 550.0;
    let mut n = 0;
    for k in 0..n1 {
        let t = k as f64 * h;
        let x = [2e-4 * (w * t).sin(), 1e-5];
        let inp = Input { x, dx: [2e-4 * w * (w * t).cos(), 0.0], ddx: [0.0; 2] };
        let a = allocations(|| {
            if output_derivatives {
                std::hint::black_box(iso.output_derivatives_with(x));
            }
            iso.step_to((k + 1) as f64 * h, &inp).unwrap();
        });
        if k >= n0 {
            n += a;
        }
    }
    n
}

#[test]
fn coupling_calls_allocate_nothing_beyond_the_stepper() {
    for od in [false, true] {
        let f = Fmu::new();
        f.init(0.0, Some(10.0));
        for k in 0..200 {
            coupling_step(&f, k, 5e-5, od);
        }
        let n = allocations(|| {
            for k in 200..2200 {
                coupling_step(&f, k, 5e-5, od);
            }
        });
        let stepper = stepper_allocations(200, 2200, 5e-5, od);
        println!(
            "allocations in 2000 coupling steps{}: {n}; the stepper's own (step_to{}): {stepper}",
            if od { " with fmi2GetRealOutputDerivatives" } else { "" },
            if od { ", output_derivatives_with" } else { "" }
        );
        assert_eq!(n, stepper, "the FMI glue allocates in the coupling calls");
    }
}

/// What `Isolator::clone_from` into an existing isolator of the same settings allocates.
fn isolator_clone_from_allocations() -> u64 {
    let p = Default::default();
    let s = Settings::default();
    let mut a = Isolator::new(&p, &s, 0.0, 0.0, 0.0).unwrap();
    let mut b = a.clone();
    let inp = Input { x: [1e-4, 0.0], dx: [0.0; 2], ddx: [0.0; 2] };
    for k in 1..=100 {
        a.step_to(k as f64 * 1e-5, &inp).unwrap();
    }
    b.clone_from(&a);
    allocations(|| b.clone_from(&a))
}

#[test]
fn rollbacks_allocate_nothing_beyond_the_isolator_copy() {
    let f = Fmu::new();
    f.init(0.0, Some(10.0));
    for k in 0..200 {
        coupling_step(&f, k, 5e-5, false);
    }
    let mut s: fmi2FMUstate = std::ptr::null_mut();
    assert_eq!(unsafe { fmi2GetFMUstate(f.c, &mut s) }, fmi2OK);
    let mut get = 0;
    let mut set = 0;
    for k in 200..1200 {
        get += allocations(|| assert_eq!(unsafe { fmi2GetFMUstate(f.c, &mut s) }, fmi2OK));
        coupling_step(&f, k, 5e-5, false);
        set += allocations(|| assert_eq!(unsafe { fmi2SetFMUstate(f.c, s) }, fmi2OK));
        coupling_step(&f, k, 5e-5, false);
    }
    let iso = isolator_clone_from_allocations();
    println!("allocations per rollback (1000 rollbacks): fmi2GetFMUstate {}, fmi2SetFMUstate {}; Isolator::clone_from {iso}", get as f64 / 1e3, set as f64 / 1e3);
    assert_eq!(get, 1000 * iso, "fmi2GetFMUstate allocates beyond the isolator copy");
    assert_eq!(set, 1000 * iso, "fmi2SetFMUstate allocates beyond the isolator copy");
    // Isolator::clone_from reuses the history buffers: a rollback allocates nothing
    assert_eq!(iso, 0, "{iso}");
    assert_eq!(unsafe { fmi2FreeFMUstate(f.c, &mut s) }, fmi2OK);
}

