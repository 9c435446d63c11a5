//! Every FMI 3.0 function on an instance (71 of the 75 of fmi3Functions.h: GetVersion and the
//! three fmi3Instantiate* take none and are tested apart) in every state a co-simulation
//! instance of this FMU reaches: Instantiated, Initialization Mode, Step Mode, Intermediate
//! Update Mode (from inside the intermediate-update callback), Terminated and the code's
//! Error state. Which call is allowed where comes from the test's own table,
//! [`FMI3_CS_TABLE`], written from the standard's text, not from src/fmi/state3.rs.
//!
//! Cells: `x` allowed, `-` not allowed (an illegal call sequence: fmi3Error, "Illegal call
//! sequence" logged, the Error state). Functions of [`UNSUPPORTED`] (Model Exchange,
//! Scheduled Execution, Event / Configuration Mode, clocks, per-element dependencies) are
//! refused by this FMU: where the standard allows them, fmi3Error with a logged message and
//! the state unchanged; where it does not, fmi3Error with a logged error (the code refuses
//! them as "not supported" in some states, as illegal in others; both are counted and printed).

mod fmi3_util;
use fmi3_util::*;
use fractional_isolator::fmi::exports::{fmi2DoStep, fmi2GetReal};
use fractional_isolator::fmi::exports3::*;
use fractional_isolator::fmi::state::State;
use fractional_isolator::fmi::state3::Func3;
use fractional_isolator::fmi::types3::*;
use fractional_isolator::fmi::vars::{Var, GUID};
use std::cell::RefCell;
use std::rc::Rc;

#[path = "common/live_bytes.rs"]
mod live_bytes;
use live_bytes::{live, Counting};
#[global_allocator]
static ALLOC: Counting = Counting;

/// Columns of [`FMI3_CS_TABLE`].
const COLUMNS: [State; 6] = [State::Instantiated, State::InitializationMode, State::StepComplete, State::IntermediateUpdate, State::Terminated, State::Error];

/// FMI 3.0 co-simulation with eventModeUsed = false, per state "Allowed Function Calls":
/// - Instantiated, Initialization Mode, Terminated: section 2.3.2-2.3.4 and 2.3.10 (docs/2_3_common_states.adoc);
///   the FMU-state functions, fmi3SetDebugLogging, fmi3Reset, fmi3FreeInstance: super state
///   "FMU State Settable" (2.3.1); fmi3Terminate: super state "Initialized";
/// - Step Mode and Intermediate Update Mode: section 4.2.1 and 4.2.2 (docs/4_2_co-simulation_api.adoc);
///   Intermediate Update Mode lists only fmi3Get{VariableType}, fmi3GetOutputDerivatives,
///   fmi3Set{VariableType} and the two variable-dependency queries;
/// - Error: FMI 3.0 has no Error state: "If any function called in super state FMU State
///   Settable returns fmi3Error, the FMU enters state Terminated" (2.3.1), and after fmi3Error
///   "it is possible to restore ... fmi3SetFMUState or to reset ... fmi3Reset" (2.2.3): the
///   column is the Terminated column;
/// - ME-only functions ("Not allowed in Co-Simulation"), Event-Mode-only functions (clocks,
///   EvaluateDiscreteStates, UpdateDiscreteStates, EnterStepMode), Configuration Mode and
///   Scheduled Execution functions: `-` in every column.
const FMI3_CS_TABLE: [(&str, &str); 71] = [
    //                                    inst init step iu  term err
    ("fmi3SetDebugLogging",                "x    x    x    -    x    x"),
    ("fmi3FreeInstance",                   "x    x    x    -    x    x"),
    ("fmi3EnterInitializationMode",        "x    -    -    -    -    -"),
    ("fmi3ExitInitializationMode",         "-    x    -    -    -    -"),
    ("fmi3EnterEventMode",                 "-    -    x    -    -    -"),
    ("fmi3Terminate",                      "-    -    x    -    -    -"),
    ("fmi3Reset",                          "x    x    x    -    x    x"),
    ("fmi3GetFloat32",                     "x    x    x    x    x    x"),
    ("fmi3GetFloat64",                     "x    x    x    x    x    x"),
    ("fmi3GetInt8",                        "x    x    x    x    x    x"),
    ("fmi3GetUInt8",                       "x    x    x    x    x    x"),
    ("fmi3GetInt16",                       "x    x    x    x    x    x"),
    ("fmi3GetUInt16",                      "x    x    x    x    x    x"),
    ("fmi3GetInt32",                       "x    x    x    x    x    x"),
    ("fmi3GetUInt32",                      "x    x    x    x    x    x"),
    ("fmi3GetInt64",                       "x    x    x    x    x    x"),
    ("fmi3GetUInt64",                      "x    x    x    x    x    x"),
    ("fmi3GetBoolean",                     "x    x    x    x    x    x"),
    ("fmi3GetString",                      "x    x    x    x    x    x"),
    ("fmi3GetBinary",                      "x    x    x    x    x    x"),
    ("fmi3GetClock",                       "-    -    -    -    -    -"),
    // 4.2.2: in Intermediate Update Mode only continuous inputs ("Discrete inputs must not be set")
    ("fmi3SetFloat32",                     "x    x    x    x    -    -"),
    ("fmi3SetFloat64",                     "x    x    x    x    -    -"),
    ("fmi3SetInt8",                        "x    x    x    -    -    -"),
    ("fmi3SetUInt8",                       "x    x    x    -    -    -"),
    ("fmi3SetInt16",                       "x    x    x    -    -    -"),
    ("fmi3SetUInt16",                      "x    x    x    -    -    -"),
    ("fmi3SetInt32",                       "x    x    x    -    -    -"),
    ("fmi3SetUInt32",                      "x    x    x    -    -    -"),
    ("fmi3SetInt64",                       "x    x    x    -    -    -"),
    ("fmi3SetUInt64",                      "x    x    x    -    -    -"),
    ("fmi3SetBoolean",                     "x    x    x    -    -    -"),
    ("fmi3SetString",                      "x    x    x    -    -    -"),
    ("fmi3SetBinary",                      "x    x    x    -    -    -"),
    ("fmi3SetClock",                       "-    -    -    -    -    -"),
    ("fmi3GetNumberOfVariableDependencies","x    x    x    x    x    x"),
    ("fmi3GetVariableDependencies",        "x    x    x    x    x    x"),
    ("fmi3GetFMUState",                    "x    x    x    -    x    x"),
    ("fmi3SetFMUState",                    "x    x    x    -    x    x"),
    ("fmi3FreeFMUState",                   "x    x    x    -    x    x"),
    ("fmi3SerializedFMUStateSize",         "x    x    x    -    x    x"),
    ("fmi3SerializeFMUState",              "x    x    x    -    x    x"),
    ("fmi3DeserializeFMUState",            "x    x    x    -    x    x"),
    ("fmi3GetDirectionalDerivative",       "-    x    x    -    x    x"),
    ("fmi3GetAdjointDerivative",           "-    x    x    -    x    x"),
    ("fmi3EnterConfigurationMode",         "x    -    x    -    -    -"),
    ("fmi3ExitConfigurationMode",          "-    -    -    -    -    -"),
    ("fmi3GetIntervalDecimal",             "-    x    -    -    -    -"),
    ("fmi3GetIntervalFraction",            "-    x    -    -    -    -"),
    ("fmi3GetShiftDecimal",                "-    x    -    -    -    -"),
    ("fmi3GetShiftFraction",               "-    x    -    -    -    -"),
    ("fmi3SetIntervalDecimal",             "-    x    -    -    -    -"),
    ("fmi3SetIntervalFraction",            "-    x    -    -    -    -"),
    ("fmi3SetShiftDecimal",                "-    x    -    -    -    -"),
    ("fmi3SetShiftFraction",               "-    x    -    -    -    -"),
    ("fmi3EvaluateDiscreteStates",         "-    -    -    -    -    -"),
    ("fmi3UpdateDiscreteStates",           "-    -    -    -    -    -"),
    ("fmi3EnterContinuousTimeMode",        "-    -    -    -    -    -"),
    ("fmi3CompletedIntegratorStep",        "-    -    -    -    -    -"),
    ("fmi3SetTime",                        "-    -    -    -    -    -"),
    ("fmi3SetContinuousStates",            "-    -    -    -    -    -"),
    ("fmi3GetContinuousStateDerivatives",  "-    -    -    -    -    -"),
    ("fmi3GetEventIndicators",             "-    -    -    -    -    -"),
    ("fmi3GetContinuousStates",            "-    -    -    -    -    -"),
    ("fmi3GetNominalsOfContinuousStates",  "-    -    -    -    -    -"),
    // 2.3.2 (Instantiated) and Event Mode only
    ("fmi3GetNumberOfEventIndicators",     "x    -    -    -    -    -"),
    ("fmi3GetNumberOfContinuousStates",    "x    -    -    -    -    -"),
    ("fmi3EnterStepMode",                  "-    -    -    -    -    -"),
    ("fmi3GetOutputDerivatives",           "-    -    x    x    x    x"),
    ("fmi3DoStep",                         "-    -    x    -    -    -"),
    ("fmi3ActivateModelPartition",         "-    -    -    -    -    -"),
];

/// Functions this FMU does not support (co-simulation only, no Event Mode, clocks,
/// structural parameters or per-element dependencies): refused with a message.
const UNSUPPORTED: [&str; 25] = [
    "fmi3EnterEventMode", "fmi3GetClock", "fmi3SetClock", "fmi3GetNumberOfVariableDependencies", "fmi3GetVariableDependencies",
    "fmi3EnterConfigurationMode", "fmi3ExitConfigurationMode", "fmi3GetIntervalDecimal", "fmi3GetIntervalFraction",
    "fmi3GetShiftDecimal", "fmi3GetShiftFraction", "fmi3SetIntervalDecimal", "fmi3SetIntervalFraction", "fmi3SetShiftDecimal",
    "fmi3SetShiftFraction", "fmi3EvaluateDiscreteStates", "fmi3UpdateDiscreteStates", "fmi3EnterContinuousTimeMode",
    "fmi3CompletedIntegratorStep", "fmi3SetTime", "fmi3SetContinuousStates", "fmi3GetContinuousStateDerivatives",
    "fmi3GetEventIndicators", "fmi3GetContinuousStates", "fmi3GetNominalsOfContinuousStates",
];
const UNSUPPORTED_MORE: [&str; 2] = ["fmi3EnterStepMode", "fmi3ActivateModelPartition"];

fn unsupported(name: &str) -> bool {
    UNSUPPORTED.contains(&name) || UNSUPPORTED_MORE.contains(&name)
}

fn allowed(name: &str, st: State) -> bool {
    let (_, row) = FMI3_CS_TABLE.iter().find(|(n, _)| *n == name).unwrap_or_else(|| panic!("{name} not in the table"));
    let col = COLUMNS.iter().position(|&s| s == st).expect("state");
    match row.split_whitespace().nth(col) {
        Some("x") => true,
        Some("-") => false,
        c => panic!("cell {c:?} of {name}"),
    }
}

fn state_name(st: State) -> &'static str {
    match st {
        State::StepComplete => "StepMode",
        State::IntermediateUpdate => "IntermediateUpdateMode",
        State::InitializationMode => "InitializationMode",
        State::Instantiated => "Instantiated",
        State::Terminated => "Terminated",
        State::Error => "Error",
        _ => "?",
    }
}

/// A fresh instance (without callback) driven into `s` by legal calls.
fn reach(s: State) -> Fmu3 {
    let f = Fmu3::new();
    match s {
        State::Instantiated => {}
        State::InitializationMode => assert_eq!(f.enter(0.0, Some(1.0)), fmi3OK),
        State::StepComplete => {
            f.init(0.0, Some(1.0));
            assert_eq!(f.step(0.0, 1e-5), fmi3OK);
        }
        State::Terminated => {
            f.init(0.0, Some(1.0));
            assert_eq!(unsafe { fmi3Terminate(f.c) }, fmi3OK);
        }
        State::Error => assert_eq!(f.step(0.0, 1e-5), fmi3Error), // illegal: DoStep in Instantiated
        _ => unreachable!(),
    }
    assert_eq!(f.state(), s);
    f
}

/// The FMU-state functions with a state of another instance in Step Mode.
unsafe fn invoke_fmu_state(func: Func3, c: fmi3Instance) -> fmi3Status {
    let other = reach(State::StepComplete);
    let mut st: fmi3FMUState = std::ptr::null_mut();
    assert_eq!(fmi3GetFMUState(other.c, &mut st), fmi3OK);
    let mut n = 0usize;
    assert_eq!(fmi3SerializedFMUStateSize(other.c, st, &mut n), fmi3OK);
    let mut buf = vec![0u8; n];
    assert_eq!(fmi3SerializeFMUState(other.c, st, buf.as_mut_ptr(), n), fmi3OK);
    let r = match func {
        Func3::GetFMUState => {
            let mut s2 = std::ptr::null_mut();
            let r = fmi3GetFMUState(c, &mut s2);
            if r == fmi3OK {
                assert_eq!(fmi3FreeFMUState(other.c, &mut s2), fmi3OK);
            }
            r
        }
        Func3::SetFMUState => fmi3SetFMUState(c, st),
        Func3::FreeFMUState => fmi3FreeFMUState(c, &mut st),
        Func3::SerializedFMUStateSize => fmi3SerializedFMUStateSize(c, st, &mut n),
        Func3::SerializeFMUState => fmi3SerializeFMUState(c, st, buf.as_mut_ptr(), n),
        _ => {
            let mut s2 = std::ptr::null_mut();
            let r = fmi3DeserializeFMUState(c, buf.as_ptr(), n, &mut s2);
            if r == fmi3OK {
                assert_eq!(fmi3FreeFMUState(other.c, &mut s2), fmi3OK);
            }
            r
        }
    };
    if !st.is_null() {
        assert_eq!(fmi3FreeFMUState(other.c, &mut st), fmi3OK);
    }
    r
}

/// Gets of the types the FMU has none of, with no value reference; (name, status).
unsafe fn invoke_absent(func: Func3, c: fmi3Instance) -> Option<fmi3Status> {
    let (vr, n) = (std::ptr::null::<u32>(), 0usize);
    let (mut f32v, mut i8v, mut u8v, mut i16v, mut u16v, mut u32v, mut i64v, mut u64v) = (0f32, 0i8, 0u8, 0i16, 0u16, 0u32, 0i64, 0u64);
    let (mut b, mut s, mut bin, mut size): (bool, fmi3String, fmi3Binary, usize) = (false, std::ptr::null(), std::ptr::null(), 0);
    Some(match func {
        Func3::GetFloat32 => fmi3GetFloat32(c, vr, n, &mut f32v, 0),
        Func3::GetInt8 => fmi3GetInt8(c, vr, n, &mut i8v, 0),
        Func3::GetUInt8 => fmi3GetUInt8(c, vr, n, &mut u8v, 0),
        Func3::GetInt16 => fmi3GetInt16(c, vr, n, &mut i16v, 0),
        Func3::GetUInt16 => fmi3GetUInt16(c, vr, n, &mut u16v, 0),
        Func3::GetUInt32 => fmi3GetUInt32(c, vr, n, &mut u32v, 0),
        Func3::GetInt64 => fmi3GetInt64(c, vr, n, &mut i64v, 0),
        Func3::GetUInt64 => fmi3GetUInt64(c, vr, n, &mut u64v, 0),
        Func3::GetBoolean => fmi3GetBoolean(c, vr, n, &mut b, 0),
        Func3::GetString => fmi3GetString(c, vr, n, &mut s, 0),
        Func3::GetBinary => fmi3GetBinary(c, vr, n, &mut size, &mut bin, 0),
        Func3::GetClock => fmi3GetClock(c, vr, n, &mut b),
        Func3::SetFloat32 => fmi3SetFloat32(c, vr, n, &f32v, 0),
        Func3::SetInt8 => fmi3SetInt8(c, vr, n, &i8v, 0),
        Func3::SetUInt8 => fmi3SetUInt8(c, vr, n, &u8v, 0),
        Func3::SetInt16 => fmi3SetInt16(c, vr, n, &i16v, 0),
        Func3::SetUInt16 => fmi3SetUInt16(c, vr, n, &u16v, 0),
        Func3::SetUInt32 => fmi3SetUInt32(c, vr, n, &u32v, 0),
        Func3::SetInt64 => fmi3SetInt64(c, vr, n, &i64v, 0),
        Func3::SetUInt64 => fmi3SetUInt64(c, vr, n, &u64v, 0),
        Func3::SetBoolean => fmi3SetBoolean(c, vr, n, &b, 0),
        Func3::SetString => fmi3SetString(c, vr, n, &s, 0),
        Func3::SetBinary => fmi3SetBinary(c, vr, n, &size, &bin, 0),
        Func3::SetClock => fmi3SetClock(c, vr, n, &b),
        _ => return None,
    })
}

/// The clock, Model Exchange and configuration functions.
unsafe fn invoke_unsupported(func: Func3, c: fmi3Instance) -> Option<fmi3Status> {
    let (vr, n) = (std::ptr::null::<u32>(), 0usize);
    let (mut x, mut u, mut u2, mut q, mut nn) = (0.0, 0u64, 0u64, 0i32, 0usize);
    let (mut b1, mut b2, mut b3, mut b4, mut b5) = (false, false, false, false, false);
    let mut kind = 0i32;
    Some(match func {
        Func3::EnterEventMode => fmi3EnterEventMode(c),
        Func3::GetNumberOfVariableDependencies => fmi3GetNumberOfVariableDependencies(c, 3, &mut nn),
        Func3::GetVariableDependencies => fmi3GetVariableDependencies(c, 3, &mut nn, &mut u32::MAX.clone(), &mut nn.clone(), &mut kind, 0),
        Func3::EnterConfigurationMode => fmi3EnterConfigurationMode(c),
        Func3::ExitConfigurationMode => fmi3ExitConfigurationMode(c),
        Func3::GetIntervalDecimal => fmi3GetIntervalDecimal(c, vr, n, &mut x, &mut q),
        Func3::GetIntervalFraction => fmi3GetIntervalFraction(c, vr, n, &mut u, &mut u2, &mut q),
        Func3::GetShiftDecimal => fmi3GetShiftDecimal(c, vr, n, &mut x),
        Func3::GetShiftFraction => fmi3GetShiftFraction(c, vr, n, &mut u, &mut u2),
        Func3::SetIntervalDecimal => fmi3SetIntervalDecimal(c, vr, n, &x),
        Func3::SetIntervalFraction => fmi3SetIntervalFraction(c, vr, n, &u, &u2),
        Func3::SetShiftDecimal => fmi3SetShiftDecimal(c, vr, n, &x),
        Func3::SetShiftFraction => fmi3SetShiftFraction(c, vr, n, &u, &u2),
        Func3::EvaluateDiscreteStates => fmi3EvaluateDiscreteStates(c),
        Func3::UpdateDiscreteStates => fmi3UpdateDiscreteStates(c, &mut b1, &mut b2, &mut b3, &mut b4, &mut b5, &mut x),
        Func3::EnterContinuousTimeMode => fmi3EnterContinuousTimeMode(c),
        Func3::CompletedIntegratorStep => fmi3CompletedIntegratorStep(c, true, &mut b1, &mut b2),
        Func3::SetTime => fmi3SetTime(c, 0.0),
        Func3::SetContinuousStates => fmi3SetContinuousStates(c, &x, 0),
        Func3::GetContinuousStateDerivatives => fmi3GetContinuousStateDerivatives(c, &mut x, 0),
        Func3::GetEventIndicators => fmi3GetEventIndicators(c, &mut x, 0),
        Func3::GetContinuousStates => fmi3GetContinuousStates(c, &mut x, 0),
        Func3::GetNominalsOfContinuousStates => fmi3GetNominalsOfContinuousStates(c, &mut x, 0),
        Func3::GetNumberOfEventIndicators => fmi3GetNumberOfEventIndicators(c, &mut nn),
        Func3::GetNumberOfContinuousStates => fmi3GetNumberOfContinuousStates(c, &mut nn),
        Func3::EnterStepMode => fmi3EnterStepMode(c),
        Func3::ActivateModelPartition => fmi3ActivateModelPartition(c, 0, 0.0),
        _ => return None,
    })
}

/// Calls `func` on `c` with valid arguments: (status, whether the instance was freed).
unsafe fn invoke(func: Func3, c: fmi3Instance) -> (fmi3Status, bool) {
    if let Some(s) = invoke_absent(func, c).or_else(|| invoke_unsupported(func, c)) {
        return (s, false);
    }
    let (v1, vm, f1) = (vr(Var::X1), vr(Var::Memory), vr(Var::F1));
    let (mut x, mut i) = (0.0, 0i32);
    let (mut e, mut t, mut r, mut last) = (false, false, false, 0.0);
    let s = match func {
        Func3::SetDebugLogging => fmi3SetDebugLogging(c, false, 0, std::ptr::null()),
        Func3::FreeInstance => {
            let before = live();
            fmi3FreeInstance(c);
            let freed = before - live();
            let size = std::mem::size_of::<fractional_isolator::fmi::instance::Instance>() as i64;
            return if freed >= size { (fmi3OK, true) } else { (fmi3Error, false) };
        }
        Func3::EnterInitializationMode => fmi3EnterInitializationMode(c, false, 0.0, 0.0, true, 1.0),
        Func3::ExitInitializationMode => fmi3ExitInitializationMode(c),
        Func3::Terminate => fmi3Terminate(c),
        Func3::Reset => fmi3Reset(c),
        Func3::GetFloat64 => fmi3GetFloat64(c, &v1, 1, &mut x, 1),
        Func3::GetInt32 => fmi3GetInt32(c, &vm, 1, &mut i, 1),
        Func3::SetFloat64 => fmi3SetFloat64(c, &v1, 1, &1e-6, 1),
        Func3::SetInt32 => fmi3SetInt32(c, &vm, 1, &1, 1),
        Func3::GetFMUState
        | Func3::SetFMUState
        | Func3::FreeFMUState
        | Func3::SerializedFMUStateSize
        | Func3::SerializeFMUState
        | Func3::DeserializeFMUState => invoke_fmu_state(func, c),
        Func3::GetDirectionalDerivative => fmi3GetDirectionalDerivative(c, &f1, 1, &v1, 1, &1.0, 1, &mut x, 1),
        Func3::GetAdjointDerivative => fmi3GetAdjointDerivative(c, &f1, 1, &v1, 1, &1.0, 1, &mut x, 1),
        Func3::GetOutputDerivatives => fmi3GetOutputDerivatives(c, &f1, 1, &1, &mut x, 1),
        Func3::DoStep => {
            let now = (*(c as *const fractional_isolator::fmi::instance::Instance)).model.time;
            fmi3DoStep(c, now, 1e-5, true, &mut e, &mut t, &mut r, &mut last)
        }
        f => panic!("{f:?} not handled"),
    };
    (s, false)
}

/// Status of an allowed call with `invoke`'s arguments (the per-call conditions).
fn expected_allowed(func: Func3, st: State) -> fmi3Status {
    match func {
        // memory is a fixed parameter: not settable after initialization (argument error)
        Func3::SetInt32 if st == State::StepComplete => fmi3Error,
        // output derivatives need the solver, not there in an Error state entered before initialization
        Func3::GetOutputDerivatives if st == State::Error => fmi3Error,
        // the callback has intermediateVariableGetAllowed = false (the node is not solved yet)
        Func3::GetFloat64 | Func3::GetInt32 | Func3::GetOutputDerivatives if st == State::IntermediateUpdate => fmi3Error,
        _ => fmi3OK,
    }
}

/// One call in `st` (Intermediate Update Mode: from inside the first callback of a step):
/// status, state right after the call, whether freed, the log.
fn call_in(func: Func3, st: State) -> (fmi3Status, State, bool, Vec<String>, bool) {
    if st != State::IntermediateUpdate {
        let mut f = reach(st);
        f.clear_log();
        let (s, freed) = unsafe { invoke(func, f.c) };
        if freed {
            f.c = std::ptr::null_mut();
            return (s, State::StartAndEnd, true, vec![], false);
        }
        return (s, f.state(), false, f.messages(), f.logged_error());
    }
    let got: Rc<RefCell<Option<(fmi3Status, State, bool, State)>>> = Rc::default();
    let g = got.clone();
    let mut f = Fmu3::with_callback(move |u| {
        if g.borrow().is_none() {
            let before = state_of(u.c);
            let (s, freed) = unsafe { invoke(func, u.c) };
            let after = if freed { State::StartAndEnd } else { state_of(u.c) };
            *g.borrow_mut() = Some((s, after, freed, before));
        }
    });
    f.init(0.0, Some(1.0));
    f.clear_log();
    let _ = f.step(0.0, 1e-5);
    let (s, after, freed, before) = got.borrow().expect("the callback ran");
    assert_eq!(before, State::IntermediateUpdate);
    if freed {
        f.c = std::ptr::null_mut();
        std::mem::forget(f); // the env must outlive nothing more; leak the box of a broken run
        return (s, after, true, vec![], false);
    }
    (s, after, false, f.messages(), f.logged_error())
}

/// The verdict of one cell: None if the FMU does what the test expects, else why not.
fn check_cell(func: Func3, st: State, stats: &mut [usize; 2]) -> Option<String> {
    let name = func.name();
    let (s, after, freed, log, err_logged) = call_in(func, st);
    let want_allowed = allowed(name, st);
    let illegal = format!("Illegal call sequence: {name} not allowed in state {}", state_name(st));
    let has = |p: &str| log.iter().any(|m| m.contains(p));
    let cell = format!("{name} in {}", state_name(st));
    match (want_allowed, unsupported(name)) {
        (true, false) => {
            let want = expected_allowed(func, st);
            if s != want {
                return Some(format!("{cell}: {s:?}, expected {want:?} (allowed) {log:?}"));
            }
            if want == fmi3Error && (!err_logged || after != st) {
                return Some(format!("{cell}: refusal without message or with a state change to {after:?} {log:?}"));
            }
            if func == Func3::FreeInstance && !freed {
                return Some(format!("{cell}: not freed"));
            }
        }
        (true, true) => {
            if s != fmi3Error || !err_logged || has("Illegal call sequence") || after != st {
                return Some(format!("{cell}: unsupported, expected fmi3Error + message + state kept; got {s:?}, {after:?} {log:?}"));
            }
        }
        (false, false) => {
            if s != fmi3Error || !has(&illegal) || after != State::Error {
                return Some(format!("{cell}: expected an illegal call (fmi3Error, {illegal:?}, Error); got {s:?}, {after:?} {log:?}"));
            }
        }
        (false, true) => {
            if s != fmi3Error || !err_logged {
                return Some(format!("{cell}: not allowed and unsupported: expected fmi3Error + message; got {s:?}, {after:?} {log:?}"));
            }
            stats[has(&illegal) as usize] += 1;
            if has(&illegal) != (after == State::Error) {
                return Some(format!("{cell}: {log:?} but state {after:?}"));
            }
        }
    }
    None
}

#[test]
fn every_function_in_every_state_against_the_standards_table() {
    let mut wrong = Vec::new();
    let mut stats = [0usize; 2];
    let mut cells = 0;
    for &st in &COLUMNS {
        for &func in Func3::ALL {
            if matches!(func, Func3::GetVersion | Func3::InstantiateModelExchange | Func3::InstantiateCoSimulation | Func3::InstantiateScheduledExecution) {
                continue;
            }
            cells += 1;
            if let Some(w) = check_cell(func, st, &mut stats) {
                wrong.push(w);
            }
        }
    }
    eprintln!("{cells} cells; unsupported and not allowed: {} refused as unsupported, {} as illegal", stats[0], stats[1]);
    eprintln!("{} cells differ from the standard's table:\n{}", wrong.len(), wrong.join("\n"));
    assert_eq!(cells, 6 * 71);
    assert!(wrong.is_empty(), "{} cells differ (listed above)", wrong.len());
}

#[test]
fn every_row_has_six_cells_and_the_table_lists_the_header_in_order() {
    let names: Vec<&str> = Func3::ALL.iter().map(|f| f.name()).filter(|n| !n.starts_with("fmi3Instantiate") && *n != "fmi3GetVersion").collect();
    let table: Vec<&str> = FMI3_CS_TABLE.iter().map(|(n, _)| *n).collect();
    assert_eq!(names, table);
    for (name, row) in FMI3_CS_TABLE {
        assert_eq!(row.split_whitespace().count(), COLUMNS.len(), "{name}");
    }
    assert_eq!(Func3::ALL.len(), 75);
}

#[test]
fn reset_and_set_fmu_state_recover_from_the_error_state() {
    let good = reach(State::StepComplete);
    let mut saved: fmi3FMUState = std::ptr::null_mut();
    assert_eq!(unsafe { fmi3GetFMUState(good.c, &mut saved) }, fmi3OK);
    let reference = run3(&good, 1, 1e-5, 50);
    // fmi3SetFMUState out of Error
    let f = reach(State::Error);
    assert_eq!(f.set(&[Var::X1], &[0.0]), fmi3Error, "Set not allowed in Error");
    assert_eq!(unsafe { fmi3Terminate(f.c) }, fmi3Error);
    assert_eq!(f.get(&[Var::M]).0, fmi3OK, "Get allowed in Error");
    assert_eq!(unsafe { fmi3SetFMUState(f.c, saved) }, fmi3OK, "{:?}", f.messages());
    assert_eq!(f.state(), State::StepComplete);
    assert_eq!(bits(&run3(&f, 1, 1e-5, 50)), bits(&reference), "resumed from the state set in Error");
    // fmi3Reset out of Error, then a full run
    let g = reach(State::Error);
    assert_eq!(unsafe { fmi3Reset(g.c) }, fmi3OK);
    assert_eq!(g.state(), State::Instantiated);
    g.init(0.0, Some(1.0));
    assert_eq!(g.step(0.0, 1e-5), fmi3OK);
    assert_eq!(bits(&run3(&g, 1, 1e-5, 50)), bits(&reference), "rerun after fmi3Reset from Error");
    assert_eq!(unsafe { fmi3FreeFMUState(good.c, &mut saved) }, fmi3OK);
}

#[test]
fn version_and_the_refused_instantiation_functions() {
    let v = unsafe { std::ffi::CStr::from_ptr(fmi3GetVersion()) };
    assert_eq!(v.to_str().unwrap(), "3.0");
    let token = std::ffi::CString::new(GUID).unwrap();
    let p: fmi3InstanceEnvironment = std::ptr::null_mut(); // logger3 keeps a thread-local log
    let me = unsafe { fmi3InstantiateModelExchange(c"me".as_ptr(), token.as_ptr(), std::ptr::null(), false, false, p, Some(logger3)) };
    let se = unsafe { fmi3InstantiateScheduledExecution(c"se".as_ptr(), token.as_ptr(), std::ptr::null(), false, false, p, Some(logger3), None, None, None) };
    assert!(me.is_null() && se.is_null());
    let msgs = LOG3.with(|l| l.borrow().clone());
    assert!(msgs.iter().any(|m| m.contains("fmi3InstantiateModelExchange") && m.contains("co-simulation only")), "{msgs:?}");
    assert!(msgs.iter().any(|m| m.contains("fmi3InstantiateScheduledExecution") && m.contains("co-simulation only")), "{msgs:?}");
    // refused co-simulation instantiations: wrong or NULL token, eventModeUsed, a required
    // intermediate variable that is a parameter; each with a message
    for (o, what) in [
        (Options { token: "{wrong}", ..Options::default() }, "wrong instantiationToken"),
        (Options { event_mode_used: true, ..Options::default() }, "eventModeUsed = true"),
        (Options { required: &[10], ..Options::default() }, "value reference 10 is not an input or output"),
    ] {
        let e = Fmu3::try_new(o).err().expect("refused");
        let log = e.log.lock().unwrap();
        assert!(log.iter().any(|(s, _, m)| *s == fmi3Error && m.contains(what)), "{what}: {log:?}");
    }
    let c = unsafe { fmi3InstantiateCoSimulation(c"x".as_ptr(), std::ptr::null(), std::ptr::null(), false, false, false, false, std::ptr::null(), 0, p, Some(logger3), None) };
    assert!(c.is_null());
    assert!(LOG3.with(|l| l.borrow().iter().any(|m| m.contains("instantiationToken is NULL"))));
}

thread_local! {
    static LOG3: RefCell<Vec<String>> = const { RefCell::new(Vec::new()) };
}
unsafe extern "C" fn logger3(_: fmi3InstanceEnvironment, _: fmi3Status, _: fmi3String, m: fmi3String) {
    let m = unsafe { std::ffi::CStr::from_ptr(m) }.to_string_lossy().into_owned();
    LOG3.with(|l| l.borrow_mut().push(m));
}

#[test]
fn an_instance_of_one_standard_is_refused_by_the_functions_of_the_other() {
    let f3 = reach(State::StepComplete);
    f3.clear_log();
    let mut x = f64::NAN;
    let vr1 = vr(Var::X1);
    assert_eq!(unsafe { fmi2GetReal(f3.c, &vr1, 1, &mut x) }, fractional_isolator::fmi::types::fmi2Status::fmi2Error);
    assert_eq!(unsafe { fmi2DoStep(f3.c, 1e-5, 1e-5, 1) }, fractional_isolator::fmi::types::fmi2Status::fmi2Error);
    assert!(f3.logged(&["fmi2GetReal", "created by fmi3InstantiateCoSimulation"]), "{:?}", f3.messages());
    assert_eq!(f3.state(), State::StepComplete, "the refusal changes nothing");
    assert_eq!(f3.step(1e-5, 1e-5), fmi3OK);
    // an FMI 2 instance into fmi3 functions (tests/fmi_util is FMI 2's harness)
    let f2 = fmi2_instance();
    let mut e = (false, false, false, 0.0);
    unsafe {
        assert_eq!(fmi3GetFloat64(f2.0, &vr1, 1, &mut x, 1), fmi3Error);
        assert_eq!(fmi3DoStep(f2.0, 0.0, 1e-5, true, &mut e.0, &mut e.1, &mut e.2, &mut e.3), fmi3Error);
        fmi3FreeInstance(f2.0); // refused: the FMI 2 instance stays alive
        assert_eq!(fractional_isolator::fmi::exports::fmi2DoStep(f2.0, 0.0, 1e-5, 1), fractional_isolator::fmi::types::fmi2Status::fmi2OK);
    }
    let log = f2.1.lock().unwrap().clone();
    for name in ["fmi3GetFloat64", "fmi3DoStep", "fmi3FreeInstance"] {
        assert!(log.iter().any(|m| m.contains(name) && m.contains("created by fmi2Instantiate")), "{name}: {log:?}");
    }
    unsafe { fractional_isolator::fmi::exports::fmi2FreeInstance(f2.0) };
}

type Log2 = std::sync::Mutex<Vec<String>>;
extern "C" fn log2(env: *mut libc::c_void, _: *const libc::c_char, _: fractional_isolator::fmi::types::fmi2Status, _: *const libc::c_char, m: *const libc::c_char) {
    let log = unsafe { &*(env as *const Log2) };
    log.lock().unwrap().push(unsafe { std::ffi::CStr::from_ptr(m) }.to_string_lossy().into_owned());
}

/// An FMI 2 instance in StepComplete, with its log.
fn fmi2_instance() -> (fmi3Instance, Box<Log2>) {
    use fractional_isolator::fmi::exports::*;
    use fractional_isolator::fmi::types::*;
    type Plain = extern "C" fn(*mut libc::c_void, *const libc::c_char, fmi2Status, *const libc::c_char, *const libc::c_char);
    let log: Box<Log2> = Box::default();
    let cb = fmi2CallbackFunctions {
        logger: Some(unsafe { std::mem::transmute::<Plain, unsafe extern "C" fn(*mut libc::c_void, *const libc::c_char, fmi2Status, *const libc::c_char, *const libc::c_char, ...)>(log2) }),
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        componentEnvironment: &*log as *const Log2 as *mut libc::c_void,
    };
    let guid = std::ffi::CString::new(GUID).unwrap();
    let c = unsafe { fmi2Instantiate(c"f2".as_ptr(), fmi2CoSimulation, guid.as_ptr(), std::ptr::null(), &cb, 0, 0) };
    assert!(!c.is_null());
    unsafe {
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), fmi2Status::fmi2OK);
        assert_eq!(fmi2EnterInitializationMode(c), fmi2Status::fmi2OK);
        assert_eq!(fmi2ExitInitializationMode(c), fmi2Status::fmi2OK);
    }
    (c, log)
}
