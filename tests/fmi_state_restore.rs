//! Restored FMU states are checked, not trusted: a serialized state edited in one field and
//! re-checksummed (so that only the consistency checks can catch it) is rejected by
//! fmi2DeSerializeFMUstate with a message naming what does not fit; the instance is unchanged.
//! Fields of the FMI layer are edited through the decoded `Model`; the copies the solver
//! keeps (its parameters, settings and time) by editing their bytes in the payload.

mod fmi_util;
use fmi_util::*;
use fractional_isolator::fmi::exports::*;
use fractional_isolator::fmi::model::Model;
use fractional_isolator::fmi::snapshot::{self, HEADER};
use fractional_isolator::fmi::state::State;
use fractional_isolator::fmi::types::*;
use fractional_isolator::fmi::vars::Var;

const H: f64 = 1e-5;

/// An instance after 30 steps of the step-like input with derivatives on x1 and held
/// (extrapolated) x2, and its serialized state.
fn stepped() -> (Fmu, Vec<u8>) {
    let f = Fmu::new();
    f.init(0.0, Some(0.1));
    assert_eq!(f.set(&[Var::X2], &[2e-4]), fmi2OK);
    run(&f, 0.0, H, 30);
    let b = serialize(&f);
    (f, b)
}

/// The serialized state of `f` now (fmi2GetFMUstate, fmi2SerializeFMUstate).
fn serialize(f: &Fmu) -> Vec<u8> {
    let mut s: fmi2FMUstate = std::ptr::null_mut();
    let mut n = 0usize;
    let mut b;
    unsafe {
        assert_eq!(fmi2GetFMUstate(f.c, &mut s), fmi2OK);
        assert_eq!(fmi2SerializedFMUstateSize(f.c, s, &mut n), fmi2OK);
        b = vec![0u8; n];
        assert_eq!(fmi2SerializeFMUstate(f.c, s, b.as_mut_ptr() as *mut fmi2Byte, n), fmi2OK);
        assert_eq!(fmi2FreeFMUstate(f.c, &mut s), fmi2OK);
    }
    b
}

/// Deserializes `bytes` into `f`: the status and, on success, restores and frees the state.
fn deserialize(f: &Fmu, bytes: &[u8]) -> fmi2Status {
    let mut s: fmi2FMUstate = std::ptr::null_mut();
    let r = unsafe { fmi2DeSerializeFMUstate(f.c, bytes.as_ptr() as *const fmi2Byte, bytes.len(), &mut s) };
    if r == fmi2OK {
        unsafe {
            assert_eq!(fmi2SetFMUstate(f.c, s), fmi2OK);
            assert_eq!(fmi2FreeFMUstate(f.c, &mut s), fmi2OK);
        }
    } else {
        assert!(s.is_null(), "no state is handed out for rejected bytes");
    }
    r
}

/// The payload with a new CRC32 in the header (the edit is then invisible to the checksum).
fn rechecksum(mut b: Vec<u8>) -> Vec<u8> {
    let crc = crc32fast::hash(&b[HEADER..]);
    b[24..28].copy_from_slice(&crc.to_le_bytes());
    b
}

/// Byte offsets in the payload where the f64 `v` is stored.
fn offsets_of(b: &[u8], v: f64) -> Vec<usize> {
    let pat = v.to_le_bytes();
    (HEADER..=b.len() - 8).filter(|&i| b[i..i + 8] == pat).collect()
}

fn expect_rejected(f: &Fmu, bytes: &[u8], what: &str, reason: &str) {
    let before = f.outputs();
    f.clear_log();
    assert_eq!(deserialize(f, bytes), fmi2Error, "{what}: edited state accepted");
    // the FMI layer's cross-check, or the stepper's own check of its restored state (which
    // runs first when the edited value is inside the solver's state)
    assert!(
        f.logged(&["fmi2DeSerializeFMUstate", "serialized FMU state is inconsistent", reason])
            || f.logged(&["fmi2DeSerializeFMUstate", "cannot be decoded", reason]),
        "{what}: expected a message with {reason:?}, got {:?}",
        f.messages()
    );
    assert_eq!(f.outputs(), before, "{what}: the instance changed");
}

#[test]
fn unedited_state_is_accepted_and_resumes_identically() {
    let (f, b) = stepped();
    let g = Fmu::new();
    g.init(0.0, Some(0.1));
    assert_eq!(deserialize(&g, &b), fmi2OK, "{:?}", g.messages());
    assert_eq!(bits(&run(&g, 30.0 * H, H, 20)), bits(&run(&f, 30.0 * H, H, 20)));
}

#[test]
fn every_edited_field_of_the_fmi_layer_is_rejected() {
    let (f, b) = stepped();
    let m = snapshot::from_bytes(&b).unwrap();
    assert!(m.isolator.is_some() && m.samples[1].is_some());
    type Edit = (&'static str, &'static str, fn(&mut Model));
    let edits: [Edit; 29] = [
        ("k1 = 1", "parameters of the FMU do not match", |m| m.params.k1 = 1.0),
        ("k2 * 2", "parameters of the FMU do not match", |m| m.params.k2 *= 2.0),
        ("c1 = 0", "parameters of the FMU do not match", |m| m.params.c1 = 0.0),
        ("c2 * 2", "parameters of the FMU do not match", |m| m.params.c2 *= 2.0),
        ("alpha1", "parameters of the FMU do not match", |m| m.params.alpha1 = 0.3),
        ("alpha2", "parameters of the FMU do not match", |m| m.params.alpha2 = 0.3),
        ("m = 1", "parameters of the FMU do not match", |m| m.params.m = 1.0),
        ("m = -1", "m", |m| m.params.m = -1.0),
        ("k1 = 1e300 * 1e10", "k1 = inf is not finite", |m| m.params.k1 = f64::INFINITY),
        ("max_step", "solver settings", |m| m.max_step = 2e-5),
        ("max_step = 0", "max_step", |m| m.max_step = 0.0),
        ("horizon", "solver settings", |m| m.horizon = 10.0),
        ("memory = 2", "solver settings", |m| m.memory = 2),
        ("memory = 7", "memory = 7 is out of range", |m| m.memory = 7),
        ("input_extrapolation = 3", "input_extrapolation = 3 is out of range", |m| m.extrapolation = 3),
        ("stop time", "solver settings", |m| m.stop_time = Some(1000.0)),
        ("stop time before start", "before the start time", |m| m.stop_time = Some(-1.0)),
        ("start time", "time", |m| m.start_time = 1.0),
        ("time", "time of the isolator does not match", |m| m.time += 1e-3),
        ("x1 = NaN", "x1 = NaN is not finite", |m| m.x[0] = f64::NAN),
        ("der(x2) = inf", "der(x2) = inf is not finite", |m| m.dx[1] = f64::INFINITY),
        ("tolerance < 0", "tolerance", |m| m.tolerance = Some(-1.0)),
        ("last sample in the future", "input sample at t = 1e0", |m| m.samples[0] = Some((1.0, [0.0; 2]))),
        ("samples out of order", "is not between", |m| m.samples.swap(0, 1)),
        ("sample NaN", "input sample is not finite", |m| m.samples[1] = Some((0.0, [f64::NAN, 0.0]))),
        ("der(x1, 2) = NaN", "der(x1, 2) = NaN is not finite", |m| m.ddx[0] = f64::NAN),
        ("input_extrapolation = -1", "input_extrapolation = -1 is out of range", |m| m.extrapolation = -1),
        ("state StartAndEnd", "cannot be restored", |m| m.state = State::StartAndEnd),
        ("isolator before initialization", "isolator present before initialization", |m| m.state = State::Instantiated),
    ];
    for (what, reason, edit) in edits {
        let mut e = m.clone();
        edit(&mut e);
        let bytes = snapshot::to_bytes(&e).unwrap();
        expect_rejected(&f, &bytes, what, reason);
    }
    let mut e = m.clone();
    e.isolator = None;
    expect_rejected(&f, &snapshot::to_bytes(&e).unwrap(), "no isolator", "no isolator in state StepComplete");
    // and the instance still takes the unedited state
    assert_eq!(deserialize(&f, &b), fmi2OK);
}

#[test]
fn edited_copies_inside_the_solver_state_are_rejected() {
    let (f, b) = stepped();
    let m = snapshot::from_bytes(&b).unwrap();
    // the payload holds the FMU's parameters first and the solver's copy inside the isolator
    for (name, v) in [("k1", m.params.k1), ("k2", m.params.k2), ("c1", m.params.c1), ("m", m.params.m)] {
        let at = offsets_of(&b, v);
        assert!(at.len() >= 2, "{name}: FMU and solver copy expected, found {at:?}");
        for new in [1.0, v * (1.0 + 1e-15), f64::NAN] {
            let mut e = b.clone();
            e[at[1]..at[1] + 8].copy_from_slice(&new.to_le_bytes());
            let e = rechecksum(e);
            let st = deserialize(&f, &e);
            assert_eq!(st, fmi2Error, "solver's {name} = {new} accepted");
        }
    }
    // max_step: the FMU's, then the solver settings' copy
    let at = offsets_of(&b, m.max_step);
    assert!(at.len() >= 2, "{at:?}");
    let mut e = b.clone();
    e[at[1]..at[1] + 8].copy_from_slice(&2e-5f64.to_le_bytes());
    expect_rejected(&f, &rechecksum(e), "solver's max_step", "solver settings");
    // the solver's time
    let at = offsets_of(&b, m.time);
    assert!(at.len() >= 2, "{at:?}");
    let mut e = b.clone();
    e[at[1]..at[1] + 8].copy_from_slice(&(m.time + 1e-5).to_le_bytes());
    expect_rejected(&f, &rechecksum(e), "solver's time", "time");
    assert_eq!(deserialize(&f, &b), fmi2OK);
}

/// What the instance itself produces is restorable (found by the FMI fuzz test, seed
/// 0x6dec87b1b736bfbf): a step from a communication point one ulp after the FMU's time with a
/// step size below the time's rounding (`t + h == t`) leaves an input sample at the time
/// itself, which the restore check took for a sample from the future.
#[test]
fn a_step_below_the_times_rounding_leaves_a_restorable_state() {
    let (f, _) = stepped();
    let t = 30.0 * H;
    let tp = f64::from_bits(t.to_bits() + 1);
    let h = tp * 1e-17;
    assert_eq!(tp + h, tp);
    assert_eq!(f.step(tp, h), fmi2OK, "{:?}", f.messages());
    let b = serialize(&f);
    let m = snapshot::from_bytes(&b).unwrap();
    assert!(m.samples[0].is_some_and(|(ts, _)| ts == m.time), "{:?} {}", m.samples, m.time);
    let g = Fmu::new();
    g.init(0.0, Some(0.1));
    assert_eq!(deserialize(&g, &b), fmi2OK, "{:?}", g.messages());
    assert_eq!(bits(&run(&g, tp, H, 10)), bits(&run(&f, tp, H, 10)));
}
