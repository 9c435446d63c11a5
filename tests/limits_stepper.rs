//! Issue "Nothing unbounded", the stepper's part: the work of one call of the step (one
//! fmi2DoStep) is bounded by MAX_STEPS_PER_CALL internal steps; a longer step is refused
//! before anything changes, with the longest step that would be accepted (which is).

use fractional_isolator::params::Params;
use fractional_isolator::stepper::{Input, Isolator, Memory, Settings, MAX_STEPS_PER_CALL};

#[test]
fn a_step_of_more_than_the_limit_of_internal_steps_is_refused_with_advice_that_works() {
    // measured before: max_step = 1e-12 and a step of 1 s ran 1e12 internal steps (~14 h)
    let s = Settings { max_step: 1e-12, memory: Memory::Compressed, horizon_steps: 1e13 };
    let mut iso = Isolator::new(&Params::default(), &s, 0.0, 0.0, 0.0).unwrap();
    let before = iso.clone();
    let inp = Input { x: [1e-4, 0.0], ..Input::default() };
    let e = iso.step_to(1.0, &inp).unwrap_err().to_string();
    assert!(e.contains("internal steps") && e.contains("per call"), "{e}");
    assert_eq!(iso, before, "a refused step changes nothing");
    // the advice: "a communication step of at most X s"
    let x: f64 = e.split("a communication step of at most ").nth(1).and_then(|r| r.split(' ').next()).and_then(|v| v.parse().ok()).expect("advice with a step");
    assert!((x - MAX_STEPS_PER_CALL as f64 * 1e-12).abs() <= 1e-9 * x, "{x}");
    // the advised step is accepted (1e7 internal steps: about a second)
    let mut advised = before.clone();
    advised.step_to(x, &inp).unwrap();
    // one just above the limit is not
    let mut over = before.clone();
    assert!(over.step_to(x * (1.0 + 1e-6) + 2e-12, &inp).is_err());
}

#[test]
fn a_huge_max_step_is_refused_naming_the_largest_that_is_accepted() {
    // measured before: max_step = 1e300 was refused with a message blaming "a tiny m, a huge k or c"
    let p = Params::default();
    let s = Settings { max_step: 1e300, ..Settings::default() };
    let e = s.validate(&p).unwrap_err().to_string();
    assert!(e.contains("max_step <= ") && !e.contains("tiny m"), "{e}");
    let x: f64 = e.split("max_step <= ").nth(1).and_then(|r| r.split(' ').next()).and_then(|v| v.parse().ok()).expect("a bound");
    // the default bushing's stiffest mode needs h of about 3e-5 s: the bound is 1e4 of them
    assert!(x > 0.01 && x < 10.0, "{x}");
    Settings { max_step: x, ..s }.validate(&p).unwrap();
    assert!(Settings { max_step: x * 1.01, ..s }.validate(&p).is_err());
    // a bushing with a tiny mass gets a tiny bound, and the bound is accepted there too
    let light = Params { m: 1e-12, ..p };
    let e = Settings::default().validate(&light).unwrap_err().to_string();
    let x: f64 = e.split("max_step <= ").nth(1).and_then(|r| r.split(' ').next()).and_then(|v| v.parse().ok()).expect("a bound");
    Settings { max_step: x, ..Settings::default() }.validate(&light).unwrap();
}
