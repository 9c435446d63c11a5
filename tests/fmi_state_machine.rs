//! Issue 5.1: every FMI 2.0 co-simulation function in every state; Reset from any state.
//! Which call is allowed where comes from the test's own copy of the standard's table
//! (`common::FMI2_CS_TABLE`), not from the code's `Func::allowed_in`.

mod common;
mod fmi_util;
use common::{fmi2_allowed, COLUMNS, FMI2_CS_TABLE};
use fmi_util::*;
use fractional_isolator::fmi::exports::*;
use fractional_isolator::fmi::state::{Func, State};
use fractional_isolator::fmi::types::*;
use fractional_isolator::fmi::vars::Var;

// counting allocator (bytes live on the current thread): tests/common/live_bytes.rs
#[path = "common/live_bytes.rs"]
mod live_bytes;
use live_bytes::{live, Counting};
#[global_allocator]
static ALLOC: Counting = Counting;

/// A fresh instance driven into `s` through legal calls.
fn reach(s: State) -> Fmu {
    let f = Fmu::new();
    match s {
        State::Instantiated => {}
        State::InitializationMode => {
            assert_eq!(f.setup(0.0, Some(1.0)), fmi2OK);
            assert_eq!(f.enter(), fmi2OK);
        }
        State::StepComplete => {
            f.init(0.0, Some(1.0));
            assert_eq!(f.step(0.0, 1e-5), fmi2OK);
        }
        State::Terminated => {
            f.init(0.0, Some(1.0));
            assert_eq!(unsafe { fmi2Terminate(f.c) }, fmi2OK);
        }
        State::Error => {
            // an illegal call sequence puts the instance into Error
            assert_eq!(f.step(0.0, 1e-5), fmi2Error);
        }
        _ => unreachable!(),
    }
    f
}

/// Calls `func` on `f` with valid arguments; returns the status.
fn invoke(func: Func, f: &mut Fmu) -> fmi2Status {
    let c = f.c;
    let mut x = 0.0;
    let mut i = 0;
    let mut s = fmi2OK;
    let mut cs: fmi2String = std::ptr::null();
    let v1 = vr(Var::X1);
    let vm = vr(Var::Memory);
    unsafe {
        match func {
            Func::GetTypesPlatform | Func::GetVersion | Func::Instantiate => fmi2OK,
            Func::SetDebugLogging => fmi2SetDebugLogging(c, 0, 0, std::ptr::null()),
            Func::FreeInstance => {
                // FreeInstance returns nothing: it freed the instance when the bytes live on
                // this thread drop by at least the size of the instance
                let before = live();
                fmi2FreeInstance(c);
                let freed = before - live();
                if freed >= std::mem::size_of::<fractional_isolator::fmi::instance::Instance>() as i64 {
                    f.c = std::ptr::null_mut();
                    fmi2OK
                } else {
                    assert_eq!(freed, 0, "FreeInstance freed part of the instance");
                    fmi2Error
                }
            }
            Func::SetupExperiment => fmi2SetupExperiment(c, 0, 0.0, 0.0, 1, 1.0),
            Func::EnterInitializationMode => fmi2EnterInitializationMode(c),
            Func::ExitInitializationMode => fmi2ExitInitializationMode(c),
            Func::Terminate => fmi2Terminate(c),
            Func::Reset => fmi2Reset(c),
            Func::GetReal => fmi2GetReal(c, &v1, 1, &mut x),
            Func::GetInteger => fmi2GetInteger(c, &vm, 1, &mut i),
            Func::GetBoolean => fmi2GetBoolean(c, std::ptr::null(), 0, &mut i),
            Func::GetString => fmi2GetString(c, std::ptr::null(), 0, &mut cs),
            Func::SetReal => fmi2SetReal(c, &v1, 1, &1e-6),
            // memory is a fixed parameter: in StepComplete an argument error (expected_allowed)
            Func::SetInteger => fmi2SetInteger(c, &vm, 1, &1),
            Func::SetBoolean => fmi2SetBoolean(c, std::ptr::null(), 0, &i),
            Func::SetString => fmi2SetString(c, std::ptr::null(), 0, &cs),
            Func::GetFMUstate => {
                let mut st = std::ptr::null_mut();
                let r = fmi2GetFMUstate(c, &mut st);
                if r == fmi2OK {
                    assert_eq!(fmi2FreeFMUstate(c, &mut st), fmi2OK);
                }
                r
            }
            Func::SetFMUstate | Func::FreeFMUstate | Func::SerializedFMUstateSize | Func::SerializeFMUstate | Func::DeSerializeFMUstate => {
                // a state from another instance in StepComplete (states move between instances)
                let other = reach(State::StepComplete);
                let mut st = std::ptr::null_mut();
                assert_eq!(fmi2GetFMUstate(other.c, &mut st), fmi2OK);
                let mut n = 0usize;
                assert_eq!(fmi2SerializedFMUstateSize(other.c, st, &mut n), fmi2OK);
                let mut buf = vec![0 as fmi2Byte; n];
                assert_eq!(fmi2SerializeFMUstate(other.c, st, buf.as_mut_ptr(), n), fmi2OK);
                let r = match func {
                    Func::SetFMUstate => fmi2SetFMUstate(c, st),
                    Func::FreeFMUstate => fmi2FreeFMUstate(c, &mut st),
                    Func::SerializedFMUstateSize => fmi2SerializedFMUstateSize(c, st, &mut n),
                    Func::SerializeFMUstate => fmi2SerializeFMUstate(c, st, buf.as_mut_ptr(), n),
                    _ => {
                        let mut st2 = std::ptr::null_mut();
                        let r = fmi2DeSerializeFMUstate(c, buf.as_ptr(), n, &mut st2);
                        if r == fmi2OK {
                            assert_eq!(fmi2FreeFMUstate(other.c, &mut st2), fmi2OK);
                        }
                        r
                    }
                };
                if !st.is_null() {
                    assert_eq!(fmi2FreeFMUstate(other.c, &mut st), fmi2OK);
                }
                r
            }
            Func::GetDirectionalDerivative => fmi2GetDirectionalDerivative(c, &3, 1, &1, 1, &1.0, &mut x),
            Func::SetRealInputDerivatives => fmi2SetRealInputDerivatives(c, &v1, 1, &1, &0.0),
            Func::GetRealOutputDerivatives => fmi2GetRealOutputDerivatives(c, &3, 1, &1, &mut x),
            Func::DoStep => {
                let t = (*(c as *const fractional_isolator::fmi::instance::Instance)).model.time;
                fmi2DoStep(c, t, 1e-5, 1)
            }
            Func::CancelStep => fmi2CancelStep(c),
            Func::GetStatus => fmi2GetStatus(c, fmi2DoStepStatus, &mut s),
            Func::GetRealStatus => fmi2GetRealStatus(c, fmi2LastSuccessfulTime, &mut x),
            Func::GetIntegerStatus => fmi2GetIntegerStatus(c, fmi2DoStepStatus, &mut i),
            Func::GetBooleanStatus => fmi2GetBooleanStatus(c, fmi2Terminated, &mut i),
            Func::GetStringStatus => fmi2GetStringStatus(c, fmi2PendingStatus, &mut cs),
        }
    }
}

/// The state of an instance, read through a snapshot (the test sees only the C API).
fn state_of(f: &Fmu) -> State {
    let i = unsafe { &*(f.c as *const fractional_isolator::fmi::instance::Instance) };
    i.model.state
}

/// Status the standard prescribes for an allowed call with the arguments `invoke` gives.
fn expected_allowed(func: Func, st: State) -> fmi2Status {
    match func {
        // the only Integer variables, memory and input_extrapolation, are fixed parameters:
        // not settable after initialization (an argument error, not an illegal call)
        Func::SetInteger if st == State::StepComplete => fmi2Error,
        // output derivatives need the solver: not in an Error state entered before initialization
        Func::GetRealOutputDerivatives if st == State::Error => fmi2Error,
        // status kinds that cannot be retrieved (steps are synchronous): fmi2Discard
        Func::GetStatus | Func::GetIntegerStatus | Func::GetStringStatus => fmi2Discard,
        _ => fmi2OK,
    }
}

const STATES: [State; 5] = [State::Instantiated, State::InitializationMode, State::StepComplete, State::Terminated, State::Error];

#[test]
fn every_function_in_every_state() {
    let mut checked = 0;
    for &st in &STATES {
        for &func in Func::ALL {
            if matches!(func, Func::GetTypesPlatform | Func::GetVersion | Func::Instantiate) {
                continue;
            }
            let mut f = reach(st);
            assert_eq!(state_of(&f), st);
            f.clear_log();
            let r = invoke(func, &mut f);
            if fmi2_allowed(func.name(), st) {
                let want = expected_allowed(func, st);
                assert_eq!(r, want, "{} in {st}: {:?}", func.name(), if f.c.is_null() { vec![] } else { f.messages() });
                if want == fmi2Error && func == Func::SetInteger {
                    assert!(f.logged(&["memory", "fixed parameter"]), "{:?}", f.messages());
                    assert_eq!(state_of(&f), st, "an argument error keeps the state");
                }
            } else {
                assert_eq!(r, fmi2Error, "{} in {st}", func.name());
                let msg = format!("Illegal call sequence: {} not allowed in state {st}", func.name());
                assert!(f.logged(&[&msg]), "{:?}", f.messages());
                assert_eq!(state_of(&f), State::Error, "{} in {st}", func.name());
            }
            checked += 1;
        }
    }
    assert_eq!(checked, 5 * 31);
}

/// The code's table (which the FMU enforces) against the test's copy of the standard, for
/// all ten states, including those a synchronous FMU never reaches (StepInProgress, ...).
#[test]
fn the_fmus_table_is_the_standards_table() {
    let names: Vec<&str> = Func::ALL.iter().map(|f| f.name()).collect();
    let table: Vec<&str> = FMI2_CS_TABLE.iter().map(|(n, _)| *n).collect();
    assert_eq!(names, table, "the 34 functions, in the order of fmi2Functions.h");
    let mut wrong = Vec::new();
    for &func in Func::ALL {
        for st in COLUMNS {
            if func.allowed_in(st) != fmi2_allowed(func.name(), st) {
                wrong.push(format!("{} in {st}: FMU {}, standard {}", func.name(), func.allowed_in(st), fmi2_allowed(func.name(), st)));
            }
        }
    }
    assert!(wrong.is_empty(), "{wrong:#?}");
}

#[test]
fn after_error_only_allowed_functions_work() {
    let f = reach(State::Error);
    assert_eq!(f.set(&[Var::X1], &[0.0]), fmi2Error);
    assert_eq!(unsafe { fmi2Terminate(f.c) }, fmi2Error);
    assert_eq!(f.get(&[Var::M]).0, fmi2OK);
    assert_eq!(unsafe { fmi2Reset(f.c) }, fmi2OK);
    f.init(0.0, None);
    assert_eq!(f.step(0.0, 1e-5), fmi2OK);
}

#[test]
fn gettypesplatform_version_work_without_instance() {
    assert!(!fmi2GetTypesPlatform().is_null());
    assert!(!fmi2GetVersion().is_null());
}

#[test]
fn reset_from_any_state_restores_start_values_time_and_gives_bit_identical_rerun() {
    let reference = {
        let f = Fmu::new();
        f.init(0.0, Some(0.01));
        run(&f, 0.0, 1e-5, 300)
    };
    for &st in &STATES {
        let f = reach(st);
        if st == State::InitializationMode || st == State::Instantiated {
            assert_eq!(f.set(&[Var::M, Var::X1], &[0.9, 3e-4]), fmi2OK, "{st}");
        }
        if st == State::StepComplete {
            // a run away from the start (run asserts every step OK)
            run(&f, 1e-5, 1e-5, 20);
        }
        assert_eq!(unsafe { fmi2Reset(f.c) }, fmi2OK, "{st}");
        assert_eq!(state_of(&f), State::Instantiated);
        assert_eq!(f.setup(0.0, Some(0.01)), fmi2OK);
        assert_eq!(f.enter(), fmi2OK);
        let (_, v) = f.get(&[Var::M, Var::X1, Var::X2, Var::MaxStep]);
        assert_eq!(v, vec![0.44, 0.0, 0.0, 1e-5], "{st}");
        assert_eq!(f.exit(), fmi2OK);
        let mut t = f64::NAN;
        assert_eq!(unsafe { fmi2GetRealStatus(f.c, fmi2LastSuccessfulTime, &mut t) }, fmi2OK);
        assert_eq!(t, 0.0);
        let rerun = run(&f, 0.0, 1e-5, 300);
        assert_eq!(bits(&rerun), bits(&reference), "rerun after Reset from {st} differs");
    }
}

#[test]
fn every_row_of_the_table_has_ten_cells() {
    for (name, row) in FMI2_CS_TABLE {
        assert_eq!(row.split_whitespace().count(), COLUMNS.len(), "{name}");
        assert!(row.split_whitespace().all(|c| c == "x" || c == "-"), "{name}");
    }
}
