//! A restored stepper state is checked like any other input (derived fields rebuilt, the
//! rest cross-checked), and inputs whose forces would overflow are refused before anything
//! changes.

use fractional_isolator::params::Params;
use fractional_isolator::stepper::{Input, Isolator, Settings};
use serde_json::Value;

fn running() -> Isolator {
    let mut iso = Isolator::new(&Params::default(), &Settings::default(), 0.0, 0.0, 0.0).unwrap();
    let w = 2.0 * std::f64::consts::PI * 550.0;
    for n in 0..300u64 {
        let t = n as f64 * 1e-5;
        iso.step_to(t + 1e-5, &Input { x: [2e-4 * (w * t).sin(), 0.0], dx: [2e-4 * w * (w * t).cos(), 0.0], ..Input::default() }).unwrap();
    }
    // a point between grid nodes, so `between` is set too
    iso.step_to(300.5e-5, &Input { x: [1e-5, 0.0], ..Input::default() }).unwrap();
    iso
}

fn edit(v: &Value, path: &[&str], new: Value) -> Value {
    let mut v = v.clone();
    let mut cur = &mut v;
    for k in path {
        cur = match k.parse::<usize>() {
            Ok(i) => &mut cur[i],
            Err(_) => &mut cur[*k],
        };
    }
    *cur = new;
    v
}

#[test]
fn restored_states_are_rebuilt_or_refused() {
    let iso = running();
    let json = serde_json::to_value(&iso).unwrap();
    // unchanged: accepted and bit-identical afterwards
    let back: Isolator = serde_json::from_value(json.clone()).unwrap();
    assert_eq!(back, iso);
    // derived fields are rebuilt from the parameters and settings: an edited c h^-a does not
    // survive, the run goes on as before
    let edited = edit(&json, &["grid", "ch", "0"], Value::from(1e300));
    let mut a: Isolator = serde_json::from_value(edited).unwrap();
    let mut b = iso.clone();
    let inp = Input { x: [0.0, 0.0], ..Input::default() };
    assert_eq!(a.step_to(301e-5, &inp).unwrap(), b.step_to(301e-5, &inp).unwrap());
    // inconsistent fields are refused, each with a message naming the field
    let cases: Vec<(&str, Vec<&str>, Value)> = vec![
        ("state.h", vec!["grid", "h"], Value::from(1.0)),
        ("state.h", vec!["grid", "h"], Value::from(1e-300)),
        ("state.t", vec!["now", "t"], Value::from(10.0)),
        ("state.t", vec!["committed", "n"], Value::from(10_000_000_000_000_000u64)),
        ("state", vec!["committed", "y", "0"], Value::from(f64::MAX).clone()),
        ("state", vec!["committed", "u0", "1"], Value::from(-1e305)),
        ("state.between", vec!["now", "between", "1"], Value::from(1.5)),
        ("state.kinks", vec!["kinks", "slots", "0", "level"], Value::from(100_000u64)),
        ("state.kinks", vec!["kinks", "slots", "1", "higher", "0", "0"], Value::from(1e305)),
        ("state.start_higher", vec!["kinks", "start_higher", "1", "0"], Value::from(-1e305)),
        ("state.open_jumps", vec!["kinks", "open"], serde_json::json!({"Kink": 3})),
        ("state.open_jumps", vec!["kinks", "open"], serde_json::json!({"Kink": 99})),
        ("state.mem", vec!["mem", "0", "ring", "3"], Value::from(0.123)),
        ("state.mem", vec!["mem", "1", "all"], Value::from(vec![1.0, 2.0])),
        ("mem", vec!["mem", "0", "head"], Value::from(1000u64)),
        ("max_step", vec!["settings", "max_step"], Value::from(-1.0)),
    ];
    let mut refused = 0;
    for (field, path, val) in &cases {
        let edited = edit(&json, path, val.clone());
        match serde_json::from_value::<Isolator>(edited) {
            Ok(_) => panic!("edited {path:?} = {val} was accepted"),
            Err(e) => {
                let msg = e.to_string();
                assert!(msg.contains(field), "edited {path:?}: message {msg:?} does not name {field}");
                refused += 1;
            }
        }
    }
    assert_eq!(refused, cases.len());
}

#[test]
fn overflowing_inputs_are_refused_before_anything_changes() {
    let iso = running();
    let mut a = iso.clone();
    let lim = a.input_limit();
    assert!(lim > 1e200 && lim < 1e300, "{lim:e}");
    for x in [1e302, f64::MAX, 2.0 * lim] {
        let err = a.step_to(301e-5, &Input { x: [x, 0.0], ..Input::default() }).unwrap_err().to_string();
        assert!(err.contains("at most"), "{err}");
        assert_eq!(a, iso, "a refused step changed the state");
    }
    let err = a.step_to(301e-5, &Input { dx: [0.0, f64::INFINITY], ..Input::default() }).unwrap_err().to_string();
    assert!(err.contains("der(x2)"), "{err}");
    // just below the limit: finite
    let o = a.step_to(301e-5, &Input { x: [0.5 * lim, 0.0], ..Input::default() }).unwrap();
    assert!(o.f1.is_finite() && o.f2.is_finite() && o.y.is_finite(), "{o:?}");
    assert_eq!(a.clone(), a);
}

/// Instances with equal orders and horizons share their tables, and the tables go with the
/// last instance that uses them (nothing stays allocated in the cache).
#[test]
fn shared_tables_do_not_outlive_their_instances() {
    // an order no other test uses (tests run in parallel threads of this process)
    let p = Params { alpha1: 0.4321, alpha2: 0.4321, ..Params::default() };
    let s = Settings::default();
    let a = Isolator::new(&p, &s, 0.0, 0.0, 0.0).unwrap();
    let b = Isolator::new(&p, &s, 0.0, 1e-3, 0.0).unwrap();
    assert_eq!(fractional_isolator::stepper::cached_kernels().iter().filter(|&&x| x == 0.4321).count(), 1);
    // the per-instance bytes count the shared tables once per instance: an upper bound
    assert!(a.state_bytes() > 20_000 && a.state_bytes() < 80_000, "{}", a.state_bytes());
    drop(a);
    drop(b);
    assert!(!fractional_isolator::stepper::cached_kernels().contains(&0.4321));
}

/// The smallest valid order (alpha = 5e-324, the smallest positive double, which the FMU
/// declares as its min) runs finite: the far-history tail, which underflows there, is inert
/// (found by the fuzzer: it was 0/0).
#[test]
fn the_smallest_order_runs_finite() {
    let p = Params { alpha1: 5e-324, c1: 0.0, ..Params::default() };
    let s = Settings { max_step: 1.786286122040533e-5, ..Settings::default() };
    let mut iso = Isolator::new(&p, &s, 0.0, -3.7e-4, 0.0).unwrap();
    let mut t = 0.0;
    for h in [7.3e-7, 3.87e-5, 3.7e-6, 1.687e-4, 2.5e-4, 9.57e-6] {
        t += h;
        let o = iso.step_to(t, &Input { x: [-3.7e-4, 0.0], ..Input::default() }).unwrap();
        assert!(o.f1.is_finite() && o.f2.is_finite() && o.y.is_finite(), "t = {t}: {o:?}");
        // held input at equilibrium: nothing moves
        assert!((o.f1 + o.f2).abs() <= 1e-9 * o.f1.abs(), "{o:?}");
    }
}

/// The largest mass the parameters allow (found by the FMI fuzz test, seed
/// 0xcc26d754008c4f0e: `2 m` overflowed to inf and `inf * 0` made Numerov's step NaN, and the
/// instance went on with a NaN state that its own serialized FMU state then refused): the
/// mass holds still, the forces stay finite and the state round-trips. (Its input limit is
/// 0: a nonzero displacement is refused with the overflow message.)
#[test]
fn the_largest_mass_runs_finite() {
    let p = Params { m: f64::MAX, ..Params::default() };
    let mut iso = Isolator::new(&p, &Settings::default(), 0.0, 0.0, 0.0).unwrap();
    let y0 = iso.outputs().y;
    for n in 1..=2000u64 {
        let o = iso.step_to(n as f64 * 1e-5, &Input { x: [0.0, 0.0], ..Input::default() }).unwrap();
        assert!(o.f1.is_finite() && o.f2.is_finite() && o.y.is_finite(), "n = {n}: {o:?}");
        assert_eq!(o.y, y0, "n = {n}");
    }
    let json = serde_json::to_value(&iso).unwrap();
    let back: Isolator = serde_json::from_value(json).unwrap();
    assert_eq!(back, iso);
}

/// A first step shorter than half the grid step keeps the grid step, and the inputs are
/// continued to its first node (`x + x' h`, and between nodes to the next one): the input
/// check covers that reach, not the step's own length (found by the FMI fuzz test, seed
/// 0x356be2e58ef9407f: such a line had grown past what a restored state may hold, so the
/// instance's own serialized state was refused). The step is refused before anything
/// changes; the instance goes on.
#[test]
fn the_input_check_covers_the_continuation_to_the_next_grid_node() {
    let p = Params::default();
    let mut iso = Isolator::new(&p, &Settings::default(), 0.0, 0.0, 0.0).unwrap();
    let before = iso.clone();
    let (dt, h) = (1e-30, iso.grid_step());
    let dx = 2.0 * iso.input_limit() / h;
    // within the limit over dt alone, beyond it over the grid step
    assert!(dt * dx <= iso.input_limit());
    match iso.step_to(dt, &Input { x: [0.0; 2], dx: [dx, 0.0], ..Input::default() }) {
        Err(e) => assert!(e.to_string().contains("the forces would overflow"), "{e}"),
        Ok(o) => panic!("accepted: {o:?}"),
    }
    assert_eq!(iso, before);
    let o = iso.step_to(1e-5, &Input { x: [0.0; 2], dx: [1e-3, 0.0], ..Input::default() }).unwrap();
    assert!(o.f1.is_finite());
    let back: Isolator = serde_json::from_value(serde_json::to_value(&iso).unwrap()).unwrap();
    assert_eq!(back, iso);
}
