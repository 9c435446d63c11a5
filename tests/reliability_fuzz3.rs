//! The FMI 3.0 counterpart of tests/reliability_fuzz.rs: seeded random call sequences
//! through the exported fmi3 functions (in-process, through the rlib), on instances with and
//! without an intermediate-update callback, and from inside the callback.
//!
//! Each case instantiates one instance (with a callback in half the cases) and makes up to
//! `FUZZ3_CALLS` random calls: any of the 71 functions on an instance with valid arguments
//! (tests/common/fmi3.rs), fmi3SetFloat64 / fmi3GetFloat64 with random value references
//! (time, inputs, outputs, parameters, unknown), random values (NaN, Inf, huge, ...), wrong
//! nValues and NULL arrays, and fmi3DoStep with random communication points and step sizes.
//! The callback, on each intermediate update, sets the inputs (sometimes to NaN), tries a
//! get, or makes a random call of any function. After every call it checks:
//! - the status and the state against the test's own table (the standard's, tests/common/fmi3.rs):
//!   a call the table forbids gives fmi3Error, "Illegal call sequence" and the Error state;
//!   an allowed call gives OK or an argument error (fmi3Error, state unchanged) and its
//!   transition; the functions this FMU does not support give fmi3Error with a message;
//!   the cells where the code is known to be more lenient than the table
//!   ([`LENIENT`], reported by tests/fmi3_state_machine.rs) are counted, not failed;
//! - every fmi3Error on a live instance logs an error naming the function (or "Illegal call");
//! - no value returned with fmi3OK by fmi3GetFloat64 is non-finite;
//! - no panic escapes, none is caught by the FMU ("caught panic"), and after each case all
//!   memory allocated on the test thread is freed (the counting allocator).
//!
//! `FUZZ3_CASES` (default 4000), `FUZZ3_SECONDS` (default 40: the run stops after that many
//! seconds, the count of cases run is printed), `FUZZ3_SEED` (default 0x5EED3),
//! `FUZZ3_CALLS` (default 60). A failure prints the case's seed: `FUZZ3_SEED=<seed>
//! FUZZ3_CASES=1` reruns it.

mod common;
mod fmi3_util;
#[path = "common/fmi3.rs"]
mod fmi3_common;
#[path = "common/live_bytes.rs"]
mod live_bytes;
use common::Rng;
use fmi3_common::*;
use fmi3_util::*;
use fractional_isolator::fmi::exports3::*;
use fractional_isolator::fmi::state::State;
use fractional_isolator::fmi::state3::Func3;
use fractional_isolator::fmi::types3::fmi3Instance;
use live_bytes::{live, Counting};
use std::cell::RefCell;
use std::rc::Rc;
use std::time::Instant;

#[global_allocator]
static ALLOC: Counting = Counting;

/// Cells where the code allows what the standard's table does not (tests/fmi3_state_machine.rs
/// lists them): GetClock / SetClock with no clock are OK outside Event Mode, the two
/// GetNumberOf* queries are answered in every state, SetDebugLogging works in the callback.
fn lenient(f: Func3, st: State) -> bool {
    matches!(f, Func3::GetClock | Func3::SetClock)
        || (matches!(f, Func3::GetNumberOfEventIndicators | Func3::GetNumberOfContinuousStates) && st != State::Instantiated)
        || (f == Func3::SetDebugLogging && st == State::IntermediateUpdate)
}

/// Value references to read: time, inputs, outputs, parameters, unknown ones.
const VRS: [u32; 16] = [0, 1, 2, 3, 4, 5, 10, 11, 12, 15, 20, 21, 30, 40, 999, 6];
/// Value references to write: no mass, max_step or horizon (a valid but tiny one makes a
/// step of billions of internal steps); k2 only to bad or plausible values.
const SET_VRS: [u32; 9] = [0, 1, 2, 3, 4, 5, 12, 999, 6];
const SPECIALS: [f64; 8] = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 0.0, -0.0, 1e308, 5e-324, -1.0];

#[derive(Default)]
struct Stats {
    calls: u64,
    illegal: u64,
    refused: u64,
    lenient: u64,
    steps_ok: u64,
    callbacks: u64,
    in_callback: u64,
    non_finite: u64,
    non_finite_first: String,
}

/// One fuzz case's world: the instance, its shadow state, the case's random numbers.
struct Case {
    f: Option<Fmu3>,
    shadow: State,
    rng: Rc<RefCell<Rng>>,
    seed: u64,
    stats: Rc<RefCell<Stats>>,
    /// set by the callback: it made a call the table forbids (the step must fail)
    cb_illegal: Rc<RefCell<bool>>,
}

fn fail(seed: u64, msg: String) -> ! {
    panic!("FUZZ3_SEED={seed} FUZZ3_CASES=1: {msg}");
}

/// The checks of one call on a live instance `c` in shadow state `st`: returns the state
/// the instance must be in afterwards (None: freed).
fn check(seed: u64, func: Func3, st: State, s: fmi3Status, after: Option<State>, log: &[String], stats: &mut Stats) -> Option<State> {
    stats.calls += 1;
    let name = func.name();
    let errored = log.iter().any(|m| m.contains(name) || m.contains("Illegal call"));
    if s == fmi3Error && after.is_some() && !errored {
        fail(seed, format!("{name} in {st:?}: fmi3Error without a message: {log:?}"));
    }
    if log.iter().any(|m| m.contains("caught panic")) {
        fail(seed, format!("{name}: a caught panic: {log:?}"));
    }
    let illegal = log.iter().any(|m| m.contains("Illegal call sequence"));
    let (ok_by_table, unsup) = (allowed(name, st), unsupported(name));
    if lenient(func, st) && !ok_by_table {
        stats.lenient += 1;
        return after;
    }
    if !ok_by_table && !unsup {
        stats.illegal += 1;
        if s != fmi3Error || !illegal || after != Some(State::Error) {
            fail(seed, format!("{name} in {st:?}: expected an illegal call, got {s:?}, {after:?}, {log:?}"));
        }
        return after;
    }
    if unsup {
        stats.refused += 1;
        if s != fmi3Error || after != Some(if illegal { State::Error } else { st }) {
            fail(seed, format!("{name} (unsupported) in {st:?}: {s:?}, {after:?}, {log:?}"));
        }
        return after;
    }
    if s == fmi3Error && illegal && func != Func3::DoStep {
        fail(seed, format!("{name} allowed in {st:?} but refused as illegal: {log:?}"));
    }
    after
}

/// The state an allowed call that returned OK leads to.
fn transition(func: Func3, st: State) -> State {
    match func {
        Func3::EnterInitializationMode => State::InitializationMode,
        Func3::ExitInitializationMode | Func3::DoStep | Func3::SetFMUState => State::StepComplete,
        Func3::Terminate => State::Terminated,
        Func3::Reset => State::Instantiated,
        _ => st,
    }
}

impl Case {
    fn new(seed: u64, stats: Rc<RefCell<Stats>>) -> Case {
        let rng = Rc::new(RefCell::new(Rng(seed)));
        let cb_illegal = Rc::new(RefCell::new(false));
        let with_cb = rng.borrow_mut().chance(0.5);
        let f = if with_cb {
            let (r, st, ill) = (rng.clone(), stats.clone(), cb_illegal.clone());
            Fmu3::with_callback(move |u| in_callback(seed, u, &r, &st, &ill))
        } else {
            Fmu3::new()
        };
        Case { f: Some(f), shadow: State::Instantiated, rng, seed, stats, cb_illegal }
    }

    fn c(&self) -> fmi3Instance {
        self.f.as_ref().unwrap().c
    }

    /// One random call and its checks.
    fn step_once(&mut self) {
        let pick = self.rng.borrow_mut().below(10);
        match pick {
            0..=3 => self.lifecycle_call(),
            4 | 5 => self.set_random(),
            6 => self.get_random(),
            _ => self.do_step(),
        }
    }

    /// The calls that move the instance along (biased towards a running simulation), or any.
    fn lifecycle_call(&mut self) {
        let func = {
            let mut r = self.rng.borrow_mut();
            if r.chance(0.6) {
                match self.shadow {
                    State::Instantiated => Func3::EnterInitializationMode,
                    State::InitializationMode => Func3::ExitInitializationMode,
                    State::Error => r.pick(&[Func3::Reset, Func3::SetFMUState]),
                    _ => r.pick(&[Func3::DoStep, Func3::GetFMUState, Func3::SetFMUState, Func3::GetOutputDerivatives, Func3::Terminate, Func3::Reset]),
                }
            } else {
                loop {
                    let f = r.pick(Func3::ALL);
                    if !matches!(f, Func3::GetVersion | Func3::InstantiateModelExchange | Func3::InstantiateCoSimulation | Func3::InstantiateScheduledExecution) {
                        break f;
                    }
                }
            }
        };
        self.f.as_ref().unwrap().clear_log();
        *self.cb_illegal.borrow_mut() = false;
        let (s, freed) = unsafe { invoke(func, self.c()) };
        if freed {
            self.f.as_mut().unwrap().c = std::ptr::null_mut();
            self.f = None;
            let mut st = self.stats.borrow_mut();
            check(self.seed, func, self.shadow, s, None, &[], &mut st);
            return;
        }
        let f = self.f.as_ref().unwrap();
        let after = f.state();
        let log = f.messages();
        let st0 = self.shadow;
        let want = {
            let mut stats = self.stats.borrow_mut();
            check(self.seed, func, st0, s, Some(after), &log, &mut stats)
        };
        let expected = if !allowed(func.name(), st0) || unsupported(func.name()) || lenient(func, st0) {
            want.unwrap()
        } else if s == fmi3OK {
            transition(func, st0)
        } else if func == Func3::DoStep && *self.cb_illegal.borrow() {
            State::Error
        } else {
            st0
        };
        if after != expected {
            fail(self.seed, format!("{} in {st0:?} gave {s:?}: state {after:?}, expected {expected:?}: {log:?}", func.name()));
        }
        self.shadow = after;
    }

    fn set_random(&mut self) {
        let (vrs, vals, nv) = {
            let mut r = self.rng.borrow_mut();
            let n = 1 + r.below(3);
            let vrs: Vec<u32> = (0..n).map(|_| r.pick(&SET_VRS)).collect();
            let vals: Vec<f64> = vrs
                .iter()
                .map(|&v| match v {
                    12 => r.pick(&[-1.0, f64::NAN, 1.6e6, 2.2e6]),
                    _ if r.chance(0.2) => r.pick(&SPECIALS),
                    _ => r.range(-1e-3, 1e-3),
                })
                .collect();
            let nv = if r.chance(0.1) { n + 1 } else { n };
            (vrs, vals, nv)
        };
        let mut vals = vals;
        vals.resize(nv, 0.0);
        self.arg_call(Func3::SetFloat64, |c| unsafe { fmi3SetFloat64(c, vrs.as_ptr(), vrs.len(), vals.as_ptr(), nv) });
    }

    fn get_random(&mut self) {
        let vrs: Vec<u32> = {
            let mut r = self.rng.borrow_mut();
            (0..1 + r.below(4)).map(|_| r.pick(&VRS)).collect()
        };
        let mut out = vec![f64::NAN; vrs.len()];
        let p = out.as_mut_ptr();
        let s = self.arg_call(Func3::GetFloat64, |c| unsafe { fmi3GetFloat64(c, vrs.as_ptr(), vrs.len(), p, vrs.len()) });
        if s == fmi3OK && out.iter().any(|v| !v.is_finite()) {
            // collected and failed at the end of the run (the other invariants keep running)
            let mut st = self.stats.borrow_mut();
            st.non_finite += 1;
            if st.non_finite_first.is_empty() {
                let x = self.f.as_ref().unwrap().get(&[fractional_isolator::fmi::vars::Var::X1, fractional_isolator::fmi::vars::Var::X2]).1;
                let m = format!("FUZZ3_SEED={} FUZZ3_CASES=1: fmi3GetFloat64 OK in {:?} with {vrs:?} -> {out:?} (inputs {x:?})", self.seed, self.shadow);
                st.non_finite_first.push_str(&m[..m.len().min(4000)]); // into reserved room: no allocation counted as a leak
            }
        }
    }

    fn do_step(&mut self) {
        let (t, h) = {
            let mut r = self.rng.borrow_mut();
            let now = if self.shadow == State::StepComplete { self.f.as_ref().unwrap().time() } else { 0.0 };
            let t = if r.chance(0.9) { now } else { now + r.pick(&[1e-5, -1e-5, f64::NAN]) };
            let h = if r.chance(0.9) { r.pick(&[1e-5, 2.5e-5, 1e-4, 3.3e-4]) } else { r.pick(&[0.0, -1e-5, f64::NAN, f64::INFINITY]) };
            (t, h)
        };
        *self.cb_illegal.borrow_mut() = false;
        let (mut a, mut b, mut e, mut last) = (false, false, false, 0.0);
        let s = self.arg_call(Func3::DoStep, |c| unsafe { fmi3DoStep(c, t, h, true, &mut a, &mut b, &mut e, &mut last) });
        if s == fmi3OK {
            self.stats.borrow_mut().steps_ok += 1;
            if a || b || e || !last.is_finite() {
                fail(self.seed, format!("fmi3DoStep OK with report {a} {b} {e} {last}"));
            }
        }
    }

    /// A call with random arguments: OK, or an argument error (state unchanged, logged),
    /// or illegal by the table; DoStep may end in Error when the callback misbehaved.
    fn arg_call(&mut self, func: Func3, call: impl FnOnce(fmi3Instance) -> fmi3Status) -> fmi3Status {
        let f = self.f.as_ref().unwrap();
        f.clear_log();
        let st0 = self.shadow;
        let s = call(f.c);
        let after = f.state();
        let log = f.messages();
        {
            let mut stats = self.stats.borrow_mut();
            check(self.seed, func, st0, s, Some(after), &log, &mut stats);
        }
        let expected = if !allowed(func.name(), st0) {
            State::Error
        } else if s == fmi3OK {
            transition(func, st0)
        } else if func == Func3::DoStep && *self.cb_illegal.borrow() {
            State::Error
        } else {
            st0
        };
        if after != expected {
            fail(self.seed, format!("{} in {st0:?} gave {s:?}: state {after:?}, expected {expected:?}: {log:?}", func.name()));
        }
        self.shadow = after;
        s
    }
}

/// The callback's side: set the inputs, try a get, or make any call, each checked against
/// the table in Intermediate Update Mode.
fn in_callback(seed: u64, u: &Update, rng: &Rc<RefCell<Rng>>, stats: &Rc<RefCell<Stats>>, illegal: &Rc<RefCell<bool>>) {
    stats.borrow_mut().callbacks += 1;
    if *illegal.borrow() || state_of(u.c) != State::IntermediateUpdate {
        return; // an earlier call of this step already broke it
    }
    let (what, x) = {
        let mut r = rng.borrow_mut();
        (r.below(10), if r.chance(0.1) { f64::NAN } else { r.range(-1e-3, 1e-3) })
    };
    match what {
        0..=6 => {
            let s = set_on(u.c, &[1, 2], &[x, 0.5 * x]);
            if (s == fmi3OK) == x.is_nan() || state_of(u.c) != State::IntermediateUpdate {
                fail(seed, format!("fmi3SetFloat64 of inputs = {x} in the callback: {s:?}, {:?}", state_of(u.c)));
            }
        }
        7 => {
            let (s, _) = get_on(u.c, &[3]);
            if s != fmi3Error || state_of(u.c) != State::IntermediateUpdate {
                fail(seed, format!("fmi3GetFloat64 in the callback: {s:?} (get not allowed)"));
            }
        }
        _ => {
            let func = loop {
                let f = rng.borrow_mut().pick(Func3::ALL);
                if !matches!(f, Func3::GetVersion | Func3::InstantiateModelExchange | Func3::InstantiateCoSimulation | Func3::InstantiateScheduledExecution) {
                    break f;
                }
            };
            let (s, freed) = unsafe { invoke(func, u.c) };
            if freed {
                fail(seed, format!("{} freed the instance from inside its callback", func.name()));
            }
            let after = state_of(u.c);
            stats.borrow_mut().in_callback += 1;
            let ok_here = allowed(func.name(), State::IntermediateUpdate) || lenient(func, State::IntermediateUpdate);
            if !ok_here && !unsupported(func.name()) && (s != fmi3Error || after != State::Error) {
                fail(seed, format!("{} in the callback: {s:?}, {after:?}: expected an illegal call", func.name()));
            }
            if after == State::Error {
                *illegal.borrow_mut() = true;
            } else if after != State::IntermediateUpdate {
                fail(seed, format!("{} in the callback left the state {after:?}", func.name()));
            }
        }
    }
}

fn env_u64(name: &str, default: u64) -> u64 {
    std::env::var(name).ok().map(|v| if let Some(h) = v.strip_prefix("0x") { u64::from_str_radix(h, 16).unwrap() } else { v.parse().unwrap() }).unwrap_or(default)
}

#[test]
fn random_fmi3_call_sequences_through_the_c_api() {
    let cases = env_u64("FUZZ3_CASES", 4000);
    let seconds = env_u64("FUZZ3_SECONDS", 40);
    let seed0 = env_u64("FUZZ3_SEED", 0x5EED3);
    let max_calls = env_u64("FUZZ3_CALLS", 60) as usize;
    let stats = Rc::new(RefCell::new(Stats { non_finite_first: String::with_capacity(4096), ..Stats::default() }));
    let t0 = Instant::now();
    let mut run = 0;
    for i in 0..cases {
        if t0.elapsed().as_secs() >= seconds {
            break;
        }
        let seed = if cases == 1 { seed0 } else { Rng(seed0 ^ i).next() };
        let before = live();
        {
            let mut case = Case::new(seed, stats.clone());
            let n = 1 + case.rng.borrow_mut().below(max_calls);
            for _ in 0..n {
                if case.f.is_none() {
                    break;
                }
                case.step_once();
            }
        }
        let leaked = live() - before;
        if leaked != 0 {
            fail(seed, format!("{leaked} bytes not freed after the case"));
        }
        run += 1;
    }
    let s = stats.borrow();
    println!(
        "fuzz3: {run} cases in {:.1} s: {} checked calls ({} illegal, {} unsupported refused, {} lenient cells), {} steps OK, {} callbacks, {} random calls from inside them",
        t0.elapsed().as_secs_f64(), s.calls, s.illegal, s.refused, s.lenient, s.steps_ok, s.callbacks, s.in_callback
    );
    assert!(run >= 100.min(cases), "only {run} cases in {seconds} s");
    assert!(s.non_finite == 0, "{} fmi3GetFloat64 calls returned a non-finite value with fmi3OK; first: {}", s.non_finite, s.non_finite_first);
    assert!(s.steps_ok > 0 && s.callbacks > 0 && s.in_callback > 0, "the run reached stepping and the callback");
}
