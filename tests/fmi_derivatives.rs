//! fmi2GetDirectionalDerivative and fmi2GetRealOutputDerivatives through the exported C
//! functions, against finite differences of the FMU's own outputs: in the inputs (the
//! outputs are affine in the inputs set at a communication point, so a central difference is
//! exact up to rounding) and in time (central differences of the outputs at the
//! communication points of a smooth run).

mod fmi_util;
use fmi_util::*;
use fractional_isolator::fmi::exports::*;
use fractional_isolator::fmi::vars::Var;

const OUTS: [Var; 3] = [Var::F1, Var::F2, Var::Y];

fn directional(f: &Fmu, unknown: &[Var], known: &[Var], seed: &[f64]) -> (fmi2Status, Vec<f64>) {
    let u: Vec<u32> = unknown.iter().map(|&v| vr(v)).collect();
    let k: Vec<u32> = known.iter().map(|&v| vr(v)).collect();
    let mut out = vec![f64::NAN; u.len()];
    let s = unsafe { fmi2GetDirectionalDerivative(f.c, u.as_ptr(), u.len(), k.as_ptr(), k.len(), seed.as_ptr(), out.as_mut_ptr()) };
    (s, out)
}

fn output_derivatives(f: &Fmu, vars: &[Var], order: i32) -> (fmi2Status, Vec<f64>) {
    let v: Vec<u32> = vars.iter().map(|&v| vr(v)).collect();
    let o = vec![order; v.len()];
    let mut out = vec![f64::NAN; v.len()];
    let s = unsafe { fmi2GetRealOutputDerivatives(f.c, v.as_ptr(), v.len(), o.as_ptr(), out.as_mut_ptr()) };
    (s, out)
}

/// Largest relative difference between the FMU's d(F1, F2, y)/d(x1, x2) and central
/// differences of its outputs (inputs x1, x2 moved by +-1 um and set back).
fn feedthrough_vs_differences(f: &Fmu) -> f64 {
    let (_, x) = f.get(&[Var::X1, Var::X2]);
    let mut worst: f64 = 0.0;
    for (j, &xv) in [Var::X1, Var::X2].iter().enumerate() {
        let mut seed = [0.0; 2];
        seed[j] = 1.0;
        let (s, jac) = directional(f, &OUTS, &[Var::X1, Var::X2], &seed);
        assert_eq!(s, fmi2OK, "{:?}", f.messages());
        let d = 1e-6;
        assert_eq!(f.set(&[xv], &[x[j] + d]), fmi2OK);
        let up = f.outputs();
        assert_eq!(f.set(&[xv], &[x[j] - d]), fmi2OK);
        let dn = f.outputs();
        assert_eq!(f.set(&[xv], &[x[j]]), fmi2OK);
        for r in 0..3 {
            let fd = (up[r] - dn[r]) / (2.0 * d);
            let scale = jac[r].abs().max(1e-300);
            worst = worst.max((jac[r] - fd).abs() / scale);
        }
        // a combined seed is the same linear combination
        let (_, comb) = directional(f, &OUTS, &[Var::X2, Var::X1], &[0.5, 2.0]);
        let (_, j1) = directional(f, &OUTS, &[Var::X1], &[1.0]);
        let (_, j2) = directional(f, &OUTS, &[Var::X2], &[1.0]);
        for r in 0..3 {
            let want = 2.0 * j1[r] + 0.5 * j2[r];
            assert!((comb[r] - want).abs() <= 1e-14 * want.abs().max(j1[r].abs()), "{r}: {} vs {want}", comb[r]);
        }
    }
    worst
}

#[test]
fn directional_derivative_is_the_feedthrough_on_and_between_grid_nodes() {
    // initialization mode: the static equilibrium
    let f = Fmu::new();
    assert_eq!(f.setup(0.0, Some(1.0)), fmi2OK);
    assert_eq!(f.enter(), fmi2OK);
    assert_eq!(f.set(&[Var::X1, Var::X2], &[1e-3, -2e-4]), fmi2OK);
    let (s, j) = directional(&f, &[Var::F1], &[Var::X1], &[1.0]);
    assert_eq!(s, fmi2OK);
    let (k1, k2) = (2.4e6, 1.6e6);
    let want = k1 * (k1 / (k1 + k2) - 1.0);
    assert!((j[0] - want).abs() <= 1e-12 * want.abs(), "init mode: {} vs {want}", j[0]);
    assert_eq!(f.exit(), fmi2OK);
    let mut cases = vec![("start time", feedthrough_vs_differences(&f))];
    // on grid nodes: communication step = max_step
    run(&f, 0.0, 1e-5, 40);
    cases.push(("on a grid node", feedthrough_vs_differences(&f)));
    // between nodes: 0.37 max_step steps after the grid is fixed
    let g = Fmu::new();
    g.init(0.0, Some(1.0));
    run(&g, 0.0, 1e-5, 20);
    let mut t = 20.0 * 1e-5;
    for k in 0..7 {
        let (x, dx) = step_like(t);
        assert_eq!(g.set(&[Var::X1], &[x]), fmi2OK);
        assert_eq!(g.set_der(&[Var::X1], &[dx]), fmi2OK);
        assert_eq!(g.step(t, 0.37e-5), fmi2OK);
        t += 0.37e-5;
        let (x, _) = step_like(t);
        assert_eq!(g.set(&[Var::X1], &[x]), fmi2OK);
        cases.push((if k % 3 == 2 { "between nodes (late)" } else { "between nodes" }, feedthrough_vs_differences(&g)));
    }
    for (what, e) in &cases {
        println!("directional derivative vs central differences, {what}: {e:.2e} relative");
    }
    // measured 2026-12: <= 9.9e-10 (rounding of the central differences); issue 9 asks 1e-8
    for (what, e) in cases {
        assert!(e <= 3e-9, "{what}: {e:e}");
    }
}

#[test]
fn directional_derivative_rejects_what_is_not_an_output_or_input() {
    let f = Fmu::new();
    f.init(0.0, Some(1.0));
    for (u, k, msg) in [
        (Var::X1, Var::X1, "x1 is not an output"),
        (Var::K1, Var::X1, "k1 is not an output"),
        (Var::F1, Var::F2, "F2 is not an input"),
        (Var::F1, Var::M, "m is not an input"),
    ] {
        let (s, out) = directional(&f, &[u], &[k], &[1.0]);
        assert_eq!(s, fmi2Error);
        assert!(out[0].is_nan(), "nothing written");
        assert!(f.logged(&["fmi2GetDirectionalDerivative", msg]), "{msg}: {:?}", f.messages());
    }
    let (s, _) = directional(&f, &[Var::F1], &[Var::X1], &[f64::NAN]);
    assert_eq!(s, fmi2Error);
    assert!(f.logged(&["dvKnown = NaN"]));
    // the instance is usable afterwards
    assert_eq!(f.step(0.0, 1e-5), fmi2OK);
}

/// x1 = 0.2 mm sin(2 pi 550 t) with its derivative, communication step h; returns the
/// outputs and their first and second derivatives from the FMU at every point.
type Series = Vec<[f64; 3]>;

fn sine_run(h: f64, n: usize) -> (Series, Series, Series) {
    let f = Fmu::new();
    f.init(0.0, Some(1.0));
    let w = 2.0 * std::f64::consts::PI * 550.0;
    let (mut o, mut d1, mut d2) = (Vec::new(), Vec::new(), Vec::new());
    for k in 0..=n {
        let t = k as f64 * h;
        assert_eq!(f.set(&[Var::X1], &[2e-4 * (w * t).sin()]), fmi2OK);
        assert_eq!(f.set_der(&[Var::X1], &[2e-4 * w * (w * t).cos()]), fmi2OK);
        o.push(f.outputs());
        if k > 0 {
            let (s1, a) = output_derivatives(&f, &OUTS, 1);
            let (s2, b) = output_derivatives(&f, &OUTS, 2);
            assert_eq!((s1, s2), (fmi2OK, fmi2OK), "{:?}", f.messages());
            d1.push([a[0], a[1], a[2]]);
            d2.push([b[0], b[1], b[2]]);
        } else {
            d1.push([0.0; 3]);
            d2.push([0.0; 3]);
        }
        if k < n {
            assert_eq!(f.step(t, h), fmi2OK);
        }
    }
    (o, d1, d2)
}

#[test]
fn output_derivatives_match_central_differences_in_time() {
    let h = 1e-5;
    let n = 1500;
    let (o, d1, d2) = sine_run(h, n);
    // fourth-order central differences; error (w h)^4 / 30 ~ 5e-8 of the derivative
    let (mut e1, mut e2, mut s1, mut s2) = ([0.0f64; 3], [0.0f64; 3], [0.0f64; 3], [0.0f64; 3]);
    for k in 500..n - 2 {
        for r in 0..3 {
            let f = |i: usize| o[i][r];
            let fd1 = (-f(k + 2) + 8.0 * f(k + 1) - 8.0 * f(k - 1) + f(k - 2)) / (12.0 * h);
            let fd2 = (-f(k + 2) + 16.0 * f(k + 1) - 30.0 * f(k) + 16.0 * f(k - 1) - f(k - 2)) / (12.0 * h * h);
            e1[r] = e1[r].max((d1[k][r] - fd1).abs());
            e2[r] = e2[r].max((d2[k][r] - fd2).abs());
            s1[r] = s1[r].max(fd1.abs());
            s2[r] = s2[r].max(fd2.abs());
        }
    }
    let rel1: Vec<f64> = (0..3).map(|r| e1[r] / s1[r]).collect();
    let rel2: Vec<f64> = (0..3).map(|r| e2[r] / s2[r]).collect();
    println!("output derivatives vs central differences (5..15 ms, 550 Hz), F1 F2 y: order 1 {:.2e} {:.2e} {:.2e}, order 2 {:.2e} {:.2e} {:.2e}", rel1[0], rel1[1], rel1[2], rel2[0], rel2[1], rel2[2]);
    for r in 0..3 {
        assert!(rel1[r] <= BOUND1[r], "order 1, output {r}: {:e}", rel1[r]);
        assert!(rel2[r] <= BOUND2[r], "order 2, output {r}: {:e}", rel2[r]);
    }
}

// bounds ~5x the values measured 2026-12 (F1, F2, y: 1.03e-5 each for order 1, 1.10e-3 each
// for order 2; the central differences themselves are good to ~5e-8)
const BOUND1: [f64; 3] = [5e-5, 5e-5, 5e-5];
const BOUND2: [f64; 3] = [5e-3, 5e-3, 5e-3];

#[test]
fn output_derivatives_reject_orders_and_variables_not_provided() {
    let f = Fmu::new();
    f.init(0.0, Some(1.0));
    assert_eq!(f.step(0.0, 1e-5), fmi2OK);
    for order in [0, 3, -1] {
        let (s, out) = output_derivatives(&f, &[Var::F1], order);
        assert_eq!(s, fmi2Error);
        assert!(out[0].is_nan());
        assert!(f.logged(&["fmi2GetRealOutputDerivatives", &format!("derivative order {order} of F1 is not provided")]));
    }
    let (s, _) = output_derivatives(&f, &[Var::F2, Var::X1], 1);
    assert_eq!(s, fmi2Error);
    assert!(f.logged(&["x1 is not an output"]));
    let (s, v) = output_derivatives(&f, &[Var::F2, Var::Y], 1);
    assert_eq!(s, fmi2OK);
    assert!(v.iter().all(|x| x.is_finite()));
}
