//! Issue "Nothing unbounded", the FMU's part: the reproducers of the issue through the
//! exported C functions. One fmi2DoStep is bounded (refused with advice that is accepted),
//! the initialization warns with the numbers, no function returns fmi2OK with a non-finite
//! value, and the step-size messages name the real cause.

mod fmi_util;
use fmi_util::*;
use fractional_isolator::fmi::exports::*;
use fractional_isolator::fmi::types::*;
use fractional_isolator::fmi::vars::Var;

/// An instance that logs every category (warnings included).
fn logging_fmu() -> Fmu {
    let f = Fmu::new();
    assert_eq!(unsafe { fmi2SetDebugLogging(f.c, fmi2True, 0, std::ptr::null()) }, fmi2OK);
    f
}

fn number_after(msg: &str, key: &str) -> f64 {
    msg.split(key).nth(1).and_then(|r| r.split(|c: char| c == ' ' || c == ')' || c == ',').next()).and_then(|v| v.parse().ok()).unwrap_or_else(|| panic!("no number after {key:?} in {msg:?}"))
}

#[test]
fn a_tiny_max_step_is_warned_about_and_a_long_step_refused_with_advice_that_works() {
    // measured before: max_step = 1e-12, stop time 1 s: fmi2DoStep(0, 1) ran 1e12 internal steps
    let f = logging_fmu();
    assert_eq!(f.setup(0.0, Some(1.0)), fmi2OK);
    assert_eq!(f.enter(), fmi2OK);
    assert_eq!(f.set(&[Var::MaxStep], &[1e-12]), fmi2OK);
    assert_eq!(f.exit(), fmi2OK);
    assert!(f.logged(&["the run of 1e0 s takes 1e12 internal steps", "communication steps longer than 9.999999999999999e-6 s are refused"]), "{:?}", f.messages());
    f.clear_log();
    assert_eq!(f.step(0.0, 1.0), fmi2Error);
    let msg = f.messages().join("\n");
    assert!(msg.contains("at most 1e7 per call"), "{msg}");
    let advised = number_after(&msg, "a communication step of at most ");
    assert_eq!(f.step(0.0, advised), fmi2OK, "the advised step {advised:e}: {:?}", f.messages());
}

#[test]
fn without_a_stop_time_a_horizon_too_short_to_use_is_warned_about_and_the_advice_is_accepted() {
    // measured before: max_step = 1e-300 without a stop time: every step refused with
    // "set horizon = 2.010e-5 s", itself refused
    let f = logging_fmu();
    assert_eq!(f.setup(0.0, None), fmi2OK);
    assert_eq!(f.enter(), fmi2OK);
    assert_eq!(f.set(&[Var::MaxStep], &[1e-300]), fmi2OK);
    assert_eq!(f.exit(), fmi2OK);
    assert!(f.logged(&["without a stop time or parameter horizon the design horizon"]), "{:?}", f.messages());
    f.clear_log();
    assert_eq!(f.step(0.0, 1e-5), fmi2Error);
    let msg = f.messages().join("\n");
    let max_step = number_after(&msg, "raise parameter max_step to >= ");
    let horizon = number_after(&msg, "and set parameter horizon = ");
    // the advice, applied to a fresh instance, runs the step
    let g = Fmu::new();
    assert_eq!(g.setup(0.0, None), fmi2OK);
    assert_eq!(g.enter(), fmi2OK);
    assert_eq!(g.set(&[Var::MaxStep, Var::Horizon], &[max_step, horizon]), fmi2OK);
    assert_eq!(g.exit(), fmi2OK, "{:?}", g.messages());
    // (a step of 1e-5 s at that max_step is more than one call takes: a step at the limit)
    g.clear_log();
    let st = g.step(0.0, 1e-5);
    let advised = if st == fmi2OK { 1e-5 } else { number_after(&g.messages().join("\n"), "a communication step of at most ") };
    assert!(st == fmi2OK || g.step(0.0, advised) == fmi2OK, "{:?}", g.messages());
}

#[test]
fn a_step_below_the_time_resolution_is_named_as_such() {
    // measured before: "step of 0 s rejected" for a positive step
    let f = Fmu::new();
    f.init(1.0, None);
    assert_eq!(f.step(1.0, 1e-17), fmi2Error);
    assert!(f.logged(&["communicationStepSize = 1e-17 s is below the resolution of the time t = 1e0 s (t + h does not pass the FMU's time 1e0)"]), "{:?}", f.messages());
    let g = Fmu::new();
    g.init(1e15, None);
    g.clear_log();
    assert_eq!(g.step(1e15, 1e-5), fmi2Error);
    assert!(g.logged(&["below the resolution of the time"]), "{:?}", g.messages());
}

#[test]
fn the_directional_derivative_is_never_ok_with_a_non_finite_value() {
    // measured before: dvKnown = (1e308, 1e308) gave fmi2OK with -Inf
    let f = Fmu::new();
    f.init(0.0, Some(1.0));
    assert_eq!(f.step(0.0, 1e-5), fmi2OK);
    let unknown = [vr(Var::F1), vr(Var::F2), vr(Var::Y)];
    let known = [vr(Var::X1), vr(Var::X2)];
    let mut out = [0.0; 3];
    f.clear_log();
    let st = unsafe { fmi2GetDirectionalDerivative(f.c, unknown.as_ptr(), 3, known.as_ptr(), 2, [1e308, 1e308].as_ptr(), out.as_mut_ptr()) };
    assert_eq!(st, fmi2Error);
    assert!(f.logged(&["is not finite for dvKnown"]), "{:?}", f.messages());
    assert_eq!(out, [0.0; 3], "nothing written");
    // finite products are fine
    let st = unsafe { fmi2GetDirectionalDerivative(f.c, unknown.as_ptr(), 3, known.as_ptr(), 2, [1.0, 0.0].as_ptr(), out.as_mut_ptr()) };
    assert_eq!(st, fmi2OK);
    assert!(out.iter().all(|v| v.is_finite()));
}
