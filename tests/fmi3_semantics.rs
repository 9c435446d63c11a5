//! What FMI 3.0 co-simulation computes, against the FMI 2.0 interface of the same binary:
//! (a) without the intermediate-update callback, the same run as FMI 2 without input
//! derivatives, bit for bit; (b) with the callback setting the exact input at every requested
//! time, communication steps of 1e-4 and 1e-3 s give the outputs of 1e-5 s steps, and equal
//! FMI 2 at 1e-5 s with the chord as input derivative; the requested times; (c) output,
//! directional and adjoint derivatives; (d) FMU states, and states across the two standards;
//! (e) bad input refused with FMI 2's messages, the instance usable afterwards.

mod fmi3_util;
mod fmi_util;
use fmi3_util::*;
use fmi_util::Fmu;
use fractional_isolator::fmi::vars::TIME_VR;
use fractional_isolator::fmi::exports::*;
use fractional_isolator::fmi::exports3::*;
use fractional_isolator::fmi::types::fmi2Status::{fmi2Error, fmi2OK};
use fractional_isolator::fmi::types3::*;
use fractional_isolator::fmi::vars::Var;

const H: f64 = 1e-5;
const OUTS: [Var; 3] = [Var::F1, Var::F2, Var::Y];

/// FMI 2: `n` steps of H with x1 = step_like at the points, optionally with the chord slope
/// (x(t+H) - x(t)) / H as first input derivative.
fn fmi2_run(n: usize, chord: bool) -> Vec<[f64; 3]> {
    let f = Fmu::new();
    f.init(0.0, None);
    let mut out = Vec::with_capacity(n);
    for k in 0..n {
        let t = k as f64 * H;
        let x = step_like(t);
        assert_eq!(f.set(&[Var::X1], &[x]), fmi2OK);
        if chord {
            let t1 = (k + 1) as f64 * H;
            assert_eq!(f.set_der(&[Var::X1], &[(step_like(t1) - x) / (t1 - t)]), fmi2OK);
        }
        assert_eq!(f.step(t, H), fmi2OK, "{:?}", f.messages());
        out.push(f.outputs());
    }
    out
}

#[test]
fn a_without_callback_fmi3_is_fmi2_without_input_derivatives_bit_for_bit() {
    let two = fmi2_run(2000, false);
    let f = Fmu3::new();
    f.init(0.0, None);
    let three = run3(&f, 0, H, 2000);
    let peak = two.iter().map(|o| o[0].abs()).fold(0.0, f64::max);
    println!("(a) 2000 steps of 1e-5 s, peak |F1| = {peak:.4e} N: FMI 3 = FMI 2 bit for bit");
    assert!(peak > 1.0, "the input moved the bushing");
    assert_eq!(bits(&three), bits(&two));
    assert!(f.times().is_empty(), "no callback, no intermediate update");
}

/// FMI 3 with the callback setting x1 = step_like(requested time): communication steps of
/// `hc` up to 2000 H; outputs at the communication points, and the checks of the requested
/// times and of the step report.
fn fmi3_callback_run(hc: f64) -> Vec<[f64; 3]> {
    let f = Fmu3::with_callback(|u| {
        assert!(u.set_requested && !u.get_allowed && !u.step_finished && !u.can_return_early, "{u:?}");
        assert_eq!(set_on(u.c, &[vr(Var::X1)], &[step_like(u.time)]), fmi3OK);
    });
    f.init(0.0, None);
    let n = (2000.0 * H / hc).round() as usize;
    let mut out = Vec::with_capacity(n);
    for k in 0..n {
        let (t, t1) = (k as f64 * hc, (k + 1) as f64 * hc);
        assert_eq!(f.set(&[Var::X1], &[step_like(t)]), fmi3OK);
        let before = f.times().len();
        let (s, rep) = f.step_report(t, t1 - t);
        assert_eq!(s, fmi3OK, "{:?}", f.messages());
        let want = StepOut { event_handling_needed: false, terminate: false, early_return: false, last_successful_time: f.time() };
        assert_eq!(rep, want);
        assert!((rep.last_successful_time - t1).abs() <= 1e-12 * t1, "{rep:?} at {t1}");
        let times = f.times()[before..].to_vec();
        assert!(!times.is_empty(), "a callback per step");
        assert!(times.windows(2).all(|w| w[0] < w[1]), "strictly increasing: {times:?}");
        assert!(times.iter().all(|&x| x > t && x <= t + (t1 - t)), "inside (t, t+H]: {t} {times:?}");
        assert_eq!(*times.last().unwrap(), t + (t1 - t), "the last requested time is t + H");
        let pieces = ((t1 - t) / H).round() as usize;
        assert_eq!(times.len(), pieces, "one callback per grid node");
        out.push(f.outputs());
    }
    out
}

fn rel_diff(a: &[[f64; 3]], b: &[[f64; 3]], peak: [f64; 3]) -> f64 {
    a.iter().zip(b).flat_map(|(x, y)| (0..3).map(move |r| (x[r] - y[r]).abs() / peak[r])).fold(0.0, f64::max)
}

#[test]
fn b_with_the_exact_input_at_each_requested_time_long_steps_equal_short_ones() {
    let fine = fmi3_callback_run(H);
    let mut peak = [0.0f64; 3];
    for o in &fine {
        for r in 0..3 {
            peak[r] = peak[r].max(o[r].abs());
        }
    }
    let chord = fmi2_run(2000, true);
    let e2 = rel_diff(&fine, &chord, peak);
    println!("(b) FMI 3 at H = 1e-5 with callback vs FMI 2 with chord derivative: {e2:.2e} relative to peak");
    assert!(e2 <= 1e-13, "{e2:e}");
    for (hc, every) in [(1e-4, 10), (1e-3, 100)] {
        let long = fmi3_callback_run(hc);
        let at: Vec<[f64; 3]> = (0..long.len()).map(|k| fine[(k + 1) * every - 1]).collect();
        let e = rel_diff(&long, &at, peak);
        let ec = rel_diff(&long, &(0..long.len()).map(|k| chord[(k + 1) * every - 1]).collect::<Vec<_>>(), peak);
        println!("(b) FMI 3 at H = {hc:e} vs H = 1e-5 at its points: {e:.2e}; vs FMI 2 chord: {ec:.2e} (relative to peak)");
        assert!(e <= 1e-13 && ec <= 1e-13, "{hc}: {e:e} {ec:e}");
    }
}

#[test]
fn b_the_requested_times_between_grid_nodes_and_an_input_not_set() {
    // communication points off the grid: 2.5 H steps -> nodes inside and t + H last
    let f = Fmu3::with_callback(|u| assert_eq!(set_on(u.c, &[vr(Var::X1)], &[step_like(u.time)]), fmi3OK));
    f.init(0.0, None);
    let mut t = 0.0;
    for _ in 0..8 {
        let before = f.times().len();
        assert_eq!(f.step(t, 2.5 * H), fmi3OK, "{:?}", f.messages());
        let times = f.times()[before..].to_vec();
        let want: Vec<f64> = (1..).map(|j| j as f64 * H).skip_while(|&n| n <= t + 1e-6 * H).take_while(|&n| n < t + 2.5 * H - 1e-6 * H).chain([t + 2.5 * H]).collect();
        assert_eq!(times.len(), want.len(), "{t}: {times:?} vs {want:?}");
        for (a, b) in times.iter().zip(&want) {
            assert!((a - b).abs() <= 1e-15, "{t}: {times:?} vs {want:?}");
        }
        t += 2.5 * H;
    }
}

fn directional3(f: &Fmu3, u: &[Var], k: &[Var], seed: &[f64]) -> Vec<f64> {
    let (u, k): (Vec<u32>, Vec<u32>) = (u.iter().map(|&v| vr(v)).collect(), k.iter().map(|&v| vr(v)).collect());
    let mut out = vec![f64::NAN; u.len()];
    let s = unsafe { fmi3GetDirectionalDerivative(f.c, u.as_ptr(), u.len(), k.as_ptr(), k.len(), seed.as_ptr(), seed.len(), out.as_mut_ptr(), out.len()) };
    assert_eq!(s, fmi3OK, "{:?}", f.messages());
    out
}

fn adjoint3(f: &Fmu3, u: &[Var], k: &[Var], seed: &[f64]) -> Vec<f64> {
    let (u, k): (Vec<u32>, Vec<u32>) = (u.iter().map(|&v| vr(v)).collect(), k.iter().map(|&v| vr(v)).collect());
    let mut out = vec![f64::NAN; k.len()];
    let s = unsafe { fmi3GetAdjointDerivative(f.c, u.as_ptr(), u.len(), k.as_ptr(), k.len(), seed.as_ptr(), seed.len(), out.as_mut_ptr(), out.len()) };
    assert_eq!(s, fmi3OK, "{:?}", f.messages());
    out
}

/// (adjoint vs transpose of directional, directional vs central differences), relative.
fn jacobian_checks(f: &Fmu3) -> (f64, f64) {
    const INS: [Var; 2] = [Var::X1, Var::X2];
    let (_, x) = f.get(&INS);
    let mut jac = [[0.0; 2]; 3];
    let (mut adj_err, mut fd_err) = (0.0f64, 0.0f64);
    for j in 0..2 {
        let mut seed = [0.0; 2];
        seed[j] = 1.0;
        let col = directional3(f, &OUTS, &INS, &seed);
        let d = 1e-6;
        assert_eq!(f.set(&[INS[j]], &[x[j] + d]), fmi3OK);
        let up = f.outputs();
        assert_eq!(f.set(&[INS[j]], &[x[j] - d]), fmi3OK);
        let dn = f.outputs();
        assert_eq!(f.set(&[INS[j]], &[x[j]]), fmi3OK);
        for r in 0..3 {
            jac[r][j] = col[r];
            fd_err = fd_err.max(((up[r] - dn[r]) / (2.0 * d) - col[r]).abs() / col[r].abs().max(1e-300));
        }
    }
    for r in 0..3 {
        let mut seed = [0.0; 3];
        seed[r] = 1.0;
        let row = adjoint3(f, &OUTS, &INS, &seed);
        for j in 0..2 {
            adj_err = adj_err.max((row[j] - jac[r][j]).abs() / jac[r][j].abs().max(1e-300));
        }
    }
    (adj_err, fd_err)
}

#[test]
fn c_output_directional_and_adjoint_derivatives() {
    let f = Fmu3::new();
    let g = Fmu::new();
    f.init(0.0, None);
    g.init(0.0, None);
    let w = 2.0 * std::f64::consts::PI * 550.0;
    let (mut worst_adj, mut worst_fd) = (0.0f64, 0.0f64);
    for k in 0..400 {
        let t = k as f64 * H;
        let x = 2e-4 * (w * t).sin();
        assert_eq!(f.set(&[Var::X1], &[x]), fmi3OK);
        assert_eq!(g.set(&[Var::X1], &[x]), fmi2OK);
        assert_eq!(f.step(t, H), fmi3OK);
        assert_eq!(g.step(t, H), fmi2OK);
        if k % 50 == 49 {
            let (a, d) = jacobian_checks(&f);
            (worst_adj, worst_fd) = (worst_adj.max(a), worst_fd.max(d));
            for order in [1, 2] {
                let vrs: Vec<u32> = OUTS.iter().map(|&v| vr(v)).collect();
                let (mut d3, mut d2) = ([f64::NAN; 3], [f64::NAN; 3]);
                let s3 = unsafe { fmi3GetOutputDerivatives(f.c, vrs.as_ptr(), 3, [order; 3].as_ptr(), d3.as_mut_ptr(), 3) };
                let s2 = unsafe { fmi2GetRealOutputDerivatives(g.c, vrs.as_ptr(), 3, [order; 3].as_ptr(), d2.as_mut_ptr()) };
                assert_eq!((s3, s2), (fmi3OK, fmi2OK));
                assert_eq!(d3.map(f64::to_bits), d2.map(f64::to_bits), "order {order} at step {k}: FMI 3 = FMI 2");
                assert!(d3.iter().all(|v| v.is_finite() && *v != 0.0));
            }
        }
    }
    println!("(c) adjoint vs transposed directional: {worst_adj:.2e}; directional vs central differences: {worst_fd:.2e}");
    // measured 2026-12: 0 and ~1e-9 (the FMI 2 test's bound for the differences is 3e-9)
    assert!(worst_adj <= 1e-15, "{worst_adj:e}");
    assert!(worst_fd <= 3e-9, "{worst_fd:e}");
    // order 3 and a non-output are refused as in FMI 2
    let (mut v, vin) = (f64::NAN, vr(Var::X1));
    assert_eq!(unsafe { fmi3GetOutputDerivatives(f.c, &vr(Var::F1), 1, &3, &mut v, 1) }, fmi3Error);
    assert!(f.logged(&["fmi3GetOutputDerivatives", "derivative order 3 of F1 is not provided"]), "{:?}", f.messages());
    assert_eq!(unsafe { fmi3GetOutputDerivatives(f.c, &vin, 1, &1, &mut v, 1) }, fmi3Error);
    assert!(f.logged(&["x1 is not an output"]));
}

fn get_state3(f: &Fmu3) -> fmi3FMUState {
    let mut s = std::ptr::null_mut();
    assert_eq!(unsafe { fmi3GetFMUState(f.c, &mut s) }, fmi3OK);
    s
}

fn serialize3(f: &Fmu3, s: fmi3FMUState) -> Vec<u8> {
    let mut n = 0;
    assert_eq!(unsafe { fmi3SerializedFMUStateSize(f.c, s, &mut n) }, fmi3OK);
    let mut b = vec![0u8; n];
    assert_eq!(unsafe { fmi3SerializeFMUState(f.c, s, b.as_mut_ptr(), n) }, fmi3OK, "{:?}", f.messages());
    b
}

#[test]
fn d_fmu_states_resume_bit_identically_and_do_not_cross_standards() {
    let f = Fmu3::new();
    f.init(0.0, None);
    run3(&f, 0, H, 300);
    let s = get_state3(&f);
    let bytes = serialize3(&f, s);
    let reference = run3(&f, 300, H, 300);
    assert_eq!(unsafe { fmi3SetFMUState(f.c, s) }, fmi3OK);
    assert_eq!(bits(&run3(&f, 300, H, 300)), bits(&reference), "after fmi3SetFMUState");
    let g = Fmu3::new();
    let mut s2 = std::ptr::null_mut();
    assert_eq!(unsafe { fmi3DeserializeFMUState(g.c, bytes.as_ptr(), bytes.len(), &mut s2) }, fmi3OK, "{:?}", g.messages());
    assert_eq!(unsafe { fmi3SetFMUState(g.c, s2) }, fmi3OK);
    assert_eq!(bits(&run3(&g, 300, H, 300)), bits(&reference), "deserialized into another instance");
    // FMI 2 bytes and states into FMI 3, and the reverse
    let two = Fmu::new();
    two.init(0.0, None);
    let mut s_2: fractional_isolator::fmi::types::fmi2FMUstate = std::ptr::null_mut();
    assert_eq!(unsafe { fmi2GetFMUstate(two.c, &mut s_2) }, fmi2OK);
    let mut n2 = 0;
    assert_eq!(unsafe { fmi2SerializedFMUstateSize(two.c, s_2, &mut n2) }, fmi2OK);
    let mut b2 = vec![0u8; n2];
    assert_eq!(unsafe { fmi2SerializeFMUstate(two.c, s_2, b2.as_mut_ptr() as *mut _, n2) }, fmi2OK);
    let mut out = std::ptr::null_mut();
    assert_eq!(unsafe { fmi3DeserializeFMUState(g.c, b2.as_ptr(), b2.len(), &mut out) }, fmi3Error);
    assert!(out.is_null());
    assert!(g.logged(&["fmi3DeserializeFMUState", "serialized state of the FMI 2.0 interface"]), "{:?}", g.messages());
    let mut out2 = std::ptr::null_mut();
    assert_eq!(unsafe { fmi2DeSerializeFMUstate(two.c, bytes.as_ptr() as *const _, bytes.len(), &mut out2) }, fmi2Error);
    assert!(two.logged(&["fmi2DeSerializeFMUstate", "serialized state of the FMI 3.0 interface"]), "{:?}", two.messages());
    assert_eq!(unsafe { fmi3SetFMUState(g.c, s_2) }, fmi3Error);
    assert!(g.logged(&["fmi3SetFMUState", "made by an Fmi2 instance"]), "{:?}", g.messages());
    assert_eq!(unsafe { fmi2SetFMUstate(two.c, s) }, fmi2Error);
    assert!(two.logged(&["fmi2SetFMUstate", "made by an Fmi3 instance"]), "{:?}", two.messages());
    // both instances still step
    assert_eq!(g.step(600.0 * H, H), fmi3OK, "{:?}", g.messages());
    assert_eq!(two.step(0.0, H), fmi2OK);
    let (mut a, mut b, mut c) = (s, s2, s_2);
    assert_eq!(unsafe { fmi3FreeFMUState(f.c, &mut a) }, fmi3OK);
    assert_eq!(unsafe { fmi3FreeFMUState(g.c, &mut b) }, fmi3OK);
    assert_eq!(unsafe { fmi2FreeFMUstate(two.c, &mut c) }, fmi2OK);
}

#[test]
fn d_a_state_with_the_callback_resumes_bit_identically() {
    let f = Fmu3::with_callback(|u| assert_eq!(set_on(u.c, &[vr(Var::X1)], &[step_like(u.time)]), fmi3OK));
    f.init(0.0, None);
    let run = |k0: usize, n: usize| -> Vec<[f64; 3]> {
        (k0..k0 + n)
            .map(|k| {
                assert_eq!(f.set(&[Var::X1], &[step_like(k as f64 * 1e-4)]), fmi3OK);
                assert_eq!(f.step(k as f64 * 1e-4, 1e-4), fmi3OK, "{:?}", f.messages());
                f.outputs()
            })
            .collect()
    };
    run(0, 30);
    let mut s = get_state3(&f);
    let reference = run(30, 30);
    assert_eq!(unsafe { fmi3SetFMUState(f.c, s) }, fmi3OK);
    assert_eq!(bits(&run(30, 30)), bits(&reference));
    assert_eq!(unsafe { fmi3FreeFMUState(f.c, &mut s) }, fmi3OK);
}

/// The text of the last error logged after "fname: ".
fn last_error(log: &[String], fname: &str) -> String {
    let m = log.iter().rev().find(|m| m.contains(fname)).unwrap_or_else(|| panic!("no message of {fname}: {log:?}"));
    m.split_once(&format!("{fname}: ")).map(|(_, r)| r.to_string()).unwrap_or_else(|| m.clone())
}

#[test]
fn e_bad_input_is_refused_with_fmi2s_messages_and_the_instance_goes_on() {
    let f = Fmu3::new();
    let g = Fmu::new();
    f.init(0.0, None);
    g.init(0.0, None);
    let (x1, f1, m) = (vr(Var::X1), vr(Var::F1), vr(Var::M));
    let cases: [(&str, u32, f64, &str); 4] =
        [("NaN input", x1, f64::NAN, "NaN"), ("unknown vr", 999, 1.0, "unknown value reference 999"), ("an output", f1, 1.0, "F1"), ("a parameter after init", m, 1.0, "m")];
    for (what, r, v, frag) in cases {
        f.clear_log();
        g.clear_log();
        assert_eq!(set_on(f.c, &[r], &[v]), fmi3Error, "{what}");
        assert_eq!(unsafe { fmi2SetReal(g.c, &r, 1, &v) }, fmi2Error, "{what}");
        let (m3, m2) = (last_error(&f.messages(), "fmi3SetFloat64"), last_error(&g.messages(), "fmi2SetReal"));
        println!("(e) {what}: FMI 3 {m3:?}");
        assert_eq!(m3, m2, "{what}: FMI 3 and FMI 2 messages");
        assert!(m3.contains(frag), "{what}: {m3}");
        assert_eq!(f.state(), fractional_isolator::fmi::state::State::StepComplete, "{what}");
    }
    f.clear_log();
    assert_eq!(unsafe { fmi3SetFloat64(f.c, [x1, 2].as_ptr(), 2, [0.0].as_ptr(), 1) }, fmi3Error);
    assert!(f.logged(&["fmi3SetFloat64", "nValues = 1 but nValueReferences = 2"]), "{:?}", f.messages());
    assert_eq!(set_on(f.c, &[TIME_VR], &[1.0]), fmi3Error);
    assert!(f.logged(&["fmi3SetFloat64", "time (value reference 0)"]), "{:?}", f.messages());
    // steps: a wrong communication point, h = 0, h < 0
    for (t, h, frag) in [(3e-5, H, "currentCommunicationPoint"), (0.0, 0.0, "communicationStepSize"), (0.0, -H, "communicationStepSize")] {
        f.clear_log();
        g.clear_log();
        let (s3, rep) = f.step_report(t, h);
        assert_eq!(s3, fmi3Error);
        assert_eq!(g.step(t, h), fmi2Error);
        assert_eq!(rep.last_successful_time, 0.0, "the time reached: still 0");
        let (m3, m2) = (last_error(&f.messages(), "fmi3DoStep"), last_error(&g.messages(), "fmi2DoStep"));
        println!("(e) DoStep({t:e}, {h:e}): {m3:?}");
        assert_eq!(m3, m2);
        assert!(m3.contains(frag) || m3.contains("h ="), "{m3}");
    }
    assert_eq!(f.step(0.0, H), fmi3OK, "usable after the refusals: {:?}", f.messages());
    assert_eq!(g.step(0.0, H), fmi2OK);
    assert_eq!(f.time(), H);
}

#[test]
fn e_bad_parameters_are_refused_at_exit_initialization_mode() {
    let f = Fmu3::new();
    let g = Fmu::new();
    assert_eq!(f.enter(0.0, None), fmi3OK);
    assert_eq!(g.setup(0.0, None), fmi2OK);
    assert_eq!(g.enter(), fmi2OK);
    assert_eq!(f.set(&[Var::K2], &[-1.0]), fmi3OK);
    assert_eq!(g.set(&[Var::K2], &[-1.0]), fmi2OK);
    assert_eq!(f.exit(), fmi3Error);
    assert_eq!(g.exit(), fmi2Error);
    let (m3, m2) = (last_error(&f.messages(), "fmi3ExitInitializationMode"), last_error(&g.messages(), "fmi2ExitInitializationMode"));
    println!("(e) k2 = -1 at exit: {m3:?}");
    assert_eq!(m3, m2);
    assert!(m3.contains("k2"), "{m3}");
    // still in Initialization Mode: fix the parameter and go on
    assert_eq!(f.state(), fractional_isolator::fmi::state::State::InitializationMode, "{:?}", f.messages());
    assert_eq!(f.set(&[Var::K2], &[1.6e6]), fmi3OK);
    assert_eq!(f.exit(), fmi3OK, "{:?}", f.messages());
    assert_eq!(f.step(0.0, H), fmi3OK);
}
