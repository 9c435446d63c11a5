//! Order-2 input derivatives through fmi2SetRealInputDerivatives (this FMU's extension: FMI
//! 2.0 has no attribute for it) and the substep warning, through the exported C functions,
//! against the exact reference: with a communication step of 10 internal steps the second
//! derivative brings the sub-stepped run from the O(H^3) input model to O(H^4).

mod fmi_util;
use fmi_util::*;
use fractional_isolator::fmi::exports::*;
use fractional_isolator::fmi::types::*;
use fractional_isolator::fmi::vars::Var;
use fractional_isolator::reference::{exact_responses, Excitation};
use fractional_isolator::Params;

fn set_order2(f: &Fmu, vals: [f64; 2]) -> fmi2Status {
    let v = [vr(Var::X1), vr(Var::X2)];
    unsafe { fmi2SetRealInputDerivatives(f.c, v.as_ptr(), 2, [2, 2].as_ptr(), vals.as_ptr()) }
}

/// The step-like case at communication step 1e-4 s (max_step 1e-5 s): error against the
/// exact reference with order 1 only and with orders 1 + 2.
fn run(order2: bool) -> f64 {
    let x1 = Excitation::step_like(0.0, 1e-3, 2e-3);
    let h = 1e-4;
    let n = 300;
    let f = Fmu::new();
    f.init(0.0, Some(n as f64 * h));
    let mut got = vec![f.outputs()];
    for k in 0..n {
        let t = k as f64 * h;
        assert_eq!(f.set(&[Var::X1, Var::X2], &[x1.value(t), 0.0]), fmi2OK);
        assert_eq!(f.set_der(&[Var::X1, Var::X2], &[x1.derivative(t), 0.0]), fmi2OK);
        if order2 {
            // x'' of X (1 - e^{-t/T}) is -x'/T
            assert_eq!(set_order2(&f, [-x1.derivative(t) / 2e-3, 0.0]), fmi2OK, "{:?}", f.messages());
        }
        assert_eq!(f.step(t, h), fmi2OK, "{:?}", f.messages());
        assert_eq!(f.set(&[Var::X1], &[x1.value(t + h)]), fmi2OK);
        got.push(f.outputs());
    }
    let ts: Vec<f64> = (0..=n).map(|k| k as f64 * h).collect();
    let ex = exact_responses(&Params::default(), &x1, &Excitation::constant(0.0), &ts).unwrap();
    let peak = ex.iter().map(|r| r.f1.abs().max(r.f2.abs())).fold(0.0, f64::max);
    ex.iter().zip(&got).map(|(r, o)| (o[0] - r.f1).abs().max((o[1] - r.f2).abs())).fold(0.0, f64::max) / peak
}

#[test]
fn order_two_input_derivatives_are_used() {
    let e1 = run(false);
    let e2 = run(true);
    println!("communication step 1e-4 s, step-like: order 1 {e1:.2e}, orders 1 + 2 {e2:.2e}");
    // the stepper's own test measures 5.0e-6 and 1.0e-7 for the same input model
    assert!(e1 <= 1.5e-5 && e2 <= 3e-7, "{e1:e} {e2:e}");
}

#[test]
fn substeps_are_logged_as_a_warning() {
    let f = Fmu::new();
    // logging on, every category (the warning is in logStatusWarning)
    assert_eq!(unsafe { fmi2SetDebugLogging(f.c, fmi2True, 0, std::ptr::null()) }, fmi2OK);
    assert_eq!(f.setup(0.0, Some(0.01)), fmi2OK);
    assert_eq!(f.enter(), fmi2OK);
    assert_eq!(f.set(&[Var::Alpha1, Var::Alpha2], &[0.9, 0.9]), fmi2OK);
    assert_eq!(f.exit(), fmi2OK, "{:?}", f.messages());
    assert!(f.logged(&["mass integration needs internal steps", "per max_step"]), "{:?}", f.messages());
    let g = Fmu::new();
    assert_eq!(unsafe { fmi2SetDebugLogging(g.c, fmi2True, 0, std::ptr::null()) }, fmi2OK);
    g.init(0.0, Some(0.01));
    assert!(!g.logged(&["mass integration needs internal steps"]), "{:?}", g.messages());
}

/// The slope a master sets at a communication point (fmi2SetRealInputDerivatives after the
/// step, before fmi2GetReal) completes the input model of the step just done (the Hermite
/// term, `Isolator::outputs_with_slopes`): alpha = 0.8 takes 4 internal steps per 1e-5 s, and
/// the outputs read after the new sample are exactly the stepper's with that sample; setting
/// the slope changes them (by the last step's slope term: up to 0.035 N here, on forces of
/// ~1 kN), fmi2GetDirectionalDerivative is their slope in the value (central differences),
/// and fmi2GetRealOutputDerivatives is the stepper's with the same sample.
#[test]
fn the_slope_set_at_a_point_enters_the_outputs_there() {
    use fractional_isolator::stepper::{Input, Isolator, Settings};
    use fractional_isolator::Params;
    let p = Params { alpha1: 0.8, alpha2: 0.8, ..Params::default() };
    let f = Fmu::new();
    assert_eq!(f.setup(0.0, None), fmi2OK);
    assert_eq!(f.enter(), fmi2OK);
    assert_eq!(f.set(&[Var::Alpha1, Var::Alpha2], &[0.8, 0.8]), fmi2OK);
    assert_eq!(f.exit(), fmi2OK, "{:?}", f.messages());
    let mut iso = Isolator::new(&p, &Settings::default(), 0.0, 0.0, 0.0).unwrap();
    assert_eq!(Settings::default().substeps(&p), 4);
    let h = 1e-5;
    let mut worst_change: f64 = 0.0;
    for k in 0..300 {
        let t = k as f64 * h;
        let (x, dx) = step_like(t);
        assert_eq!(f.set(&[Var::X1], &[x]), fmi2OK);
        assert_eq!(f.set_der(&[Var::X1], &[dx]), fmi2OK);
        if k > 0 {
            // outputs at t with the new sample (value and slope), FMU against stepper
            let o = f.outputs();
            let want = iso.outputs_with_slopes([x, 0.0], [Some(dx), None]);
            assert_eq!([o[0], o[1], o[2]].map(f64::to_bits), [want.f1 + 0.0, want.f2 + 0.0, want.y + 0.0].map(f64::to_bits), "t = {t:e}");
            let value_only = iso.outputs_with([x, 0.0]);
            worst_change = worst_change.max((o[0] - value_only.f1).abs() / 1e3);
            if k % 50 == 0 {
                // fmi2GetRealOutputDerivatives: the stepper's with the same sample
                let (v, o) = ([vr(Var::F1), vr(Var::F2)], [1, 2]);
                let mut der = [f64::NAN; 2];
                assert_eq!(unsafe { fmi2GetRealOutputDerivatives(f.c, v.as_ptr(), 2, o.as_ptr(), der.as_mut_ptr()) }, fmi2OK);
                let want = iso.output_derivatives_with_slopes([x, 0.0], [Some(dx), None]);
                assert_eq!(der.map(f64::to_bits), [want[0].f1, want[1].f2].map(f64::to_bits), "t = {t:e}");
                // fmi2GetDirectionalDerivative in x1 is the slope of these outputs (the slope
                // term moves with the value): against central differences of fmi2GetReal
                let (u, kn) = ([vr(Var::F1), vr(Var::F2), vr(Var::Y)], [vr(Var::X1)]);
                let mut jac = [f64::NAN; 3];
                let st = unsafe { fmi2GetDirectionalDerivative(f.c, u.as_ptr(), 3, kn.as_ptr(), 1, [1.0].as_ptr(), jac.as_mut_ptr()) };
                assert_eq!(st, fmi2OK);
                let d = 1e-7;
                assert_eq!(f.set(&[Var::X1], &[x + d]), fmi2OK);
                let up = f.outputs();
                assert_eq!(f.set(&[Var::X1], &[x - d]), fmi2OK);
                let dn = f.outputs();
                assert_eq!(f.set(&[Var::X1], &[x]), fmi2OK);
                for r in 0..3 {
                    let fd = (up[r] - dn[r]) / (2.0 * d);
                    // measured 8.9e-13 relative (the outputs are affine in x: rounding only);
                    // without the slope term's dependence the Jacobian was off by 0.9 of itself
                    assert!((jac[r] - fd).abs() <= 1e-11 * jac[r].abs(), "t = {t:e}, output {r}: {} vs {fd}", jac[r]);
                }
            }
        }
        assert_eq!(f.step(t, h), fmi2OK, "{:?}", f.messages());
        iso.step_to(t + h, &Input { x: [x, 0.0], dx: [dx, 0.0], ddx: [0.0; 2] }).unwrap();
    }
    // measured 3.5e-5 (N per kN); asserted within 10x either way: the slope is used
    assert!(worst_change > 3.5e-6 && worst_change < 3.5e-4, "{worst_change:e}");
}
