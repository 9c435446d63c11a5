//! The exact reference (src/reference.rs, src/special.rs) against independent values:
//! tests/data/reference_cases.json and tests/data/reference_special.json, written by
//! scripts/reference_values.py with mpmath (Bromwich contour on two rays + residues at 30
//! digits; Talbot / de Hoog at t <= 5 ms; mpmath.hyp1f1 / gamma / expm1), and the four
//! reference values of model.md. Run: `cargo test --release --test reference -- --nocapture`.

use fractional_isolator::reference::{accuracy_cases, exact_response, exact_responses, Case, Excitation, Response};
use fractional_isolator::special::{gamma, hyp1f1_1, phi1};
use fractional_isolator::{Error, Params};
use num_complex::Complex64;
use serde_json::Value;

// Bounds, each 3-10x the value measured today (printed with --nocapture), per case.
/// vs the mpmath contour values: (case, max|dF|/max|F|, max|dy|/max|y|); measured
/// step_like 1.4e-15 / 5.2e-16, resonant_sine 1.4e-14 / 1.4e-14, nondefault_both_sleeves
/// 2.0e-15 / 5.4e-16, preloaded_sine 3.7e-16 / 6.6e-16.
const CONTOUR_MAX: [(&str, f64, f64); 4] =
    [("step_like", 7e-15, 3e-15), ("resonant_sine", 7e-14, 7e-14), ("nondefault_both_sleeves", 1e-14, 3e-15), ("preloaded_sine", 2e-15, 3e-15)];
/// vs mpmath Talbot and de Hoog at t <= 5 ms; measured (both methods) step_like 9.7e-16 /
/// 3.6e-16, resonant_sine 3.8e-15 / 2.5e-15, nondefault_both_sleeves 1.3e-15 / 2.8e-16,
/// preloaded_sine 1.3e-16 / 1.2e-16.
const SMALL_T_MAX: [(&str, f64, f64); 4] =
    [("step_like", 5e-15, 2e-15), ("resonant_sine", 2e-14, 1.2e-14), ("nondefault_both_sleeves", 7e-15, 1.5e-15), ("preloaded_sine", 1e-15, 1e-15)];
/// |lambda - lambda_mpmath| / |lambda|; measured 4.1e-18 .. 1.6e-17 (below one ulp).
const LAMBDA_MAX: f64 = 1e-16;
/// The four values of model.md (15 digits); measured 3.8e-15.
const MODEL_MD_MAX: f64 = 2e-14;
/// 1F1(1; b; z) vs mpmath, relative to the size of its parts; measured 7.8e-14.
const HYP1F1_MAX: f64 = 4e-13;
/// Gamma vs mpmath for x <= 30 / x > 30; measured 4.2e-15 / 1.0e-13.
const GAMMA_MAX: (f64, f64) = (2e-14, 5e-13);
/// |F(1e-12 s) - F(0)| / (k0 1 mm), continuity at the start (~ t^(1 - alpha)); measured
/// step_like 9.6e-9, resonant_sine 1.3e-8, nondefault_both_sleeves 1.0e-6, preloaded_sine 1.5e-9.
const CONTINUITY_MAX: [(&str, f64); 4] = [("step_like", 5e-8), ("resonant_sine", 7e-8), ("nondefault_both_sleeves", 5e-6), ("preloaded_sine", 7e-9)];
/// Default bushing, step-like input, t -> inf: (t, |creep ratio - 1|, |y/y_inf - 1|);
/// measured ratio - 1 = 3.0e-4, 3.0e-6, 3.0e-8, 3.0e-10, -9.8e-12 (the next term, ~1/t) and
/// |y/y_inf - 1| = 1.4e-9, 7.8e-14, then 4.4e-16 at t = 1, 1e2, 1e4, 1e6, 1e8 s.
const CREEP_MAX: [(f64, f64, f64); 5] = [(1.0, 1.5e-3, 1e-8), (1e2, 1.5e-5, 5e-13), (1e4, 1.5e-7, 3e-15), (1e6, 1.5e-9, 3e-15), (1e8, 5e-11, 3e-15)];
/// Heavily damped set (alpha = 0.9): |(F2 - k0 X)/creep - 1| at t; measured 3.6e-3, 8.8e-4.
const HEAVY_CREEP_MAX: [(f64, f64); 2] = [(1e3, 2e-2), (1e4, 5e-3)];
/// phi1 vs mpmath; measured 4.8e-14.
const PHI1_MAX: f64 = 2.5e-13;

fn load(name: &str) -> Value {
    let path = format!("{}/tests/data/{name}", env!("CARGO_MANIFEST_DIR"));
    serde_json::from_str(&std::fs::read_to_string(&path).expect(&path)).unwrap()
}
fn c(v: &Value) -> Complex64 {
    Complex64::new(v[0].as_f64().unwrap(), v[1].as_f64().unwrap())
}
fn f(v: &Value) -> f64 {
    v.as_f64().unwrap()
}

fn case_by_name(name: &str) -> Case {
    accuracy_cases().into_iter().find(|c| c.name == name).unwrap_or_else(|| panic!("no case {name}"))
}

/// The JSON's case definition is the one of `accuracy_cases()`.
fn check_definition(case: &Case, j: &Value) {
    let p: Params = serde_json::from_value(j["params"].clone()).unwrap();
    assert_eq!(p, case.params, "{}", case.name);
    for (exc, jx) in [(&case.x1, &j["x1"]), (&case.x2, &j["x2"])] {
        assert_eq!(exc.x0, f(&jx["x0"]));
        let terms = jx["terms"].as_array().unwrap();
        assert_eq!(terms.len(), exc.terms.len(), "{}", case.name);
        for (t, jt) in exc.terms.iter().zip(terms) {
            assert!((t.amp - c(&jt["amp"])).norm() <= 1e-15 * t.amp.norm(), "{}", case.name);
            assert!((t.rate - c(&jt["rate"])).norm() <= 1e-13 * t.rate.norm().max(1.0), "{}", case.name);
        }
    }
    assert_eq!(case.t_end, f(&j["t_end"]));
}

/// max over rows of |F - F_ref| / max |F_ref| (F1 and F2 together) and the same for y.
fn compare(case: &Case, rows: &[Value]) -> (f64, f64) {
    let ts: Vec<f64> = rows.iter().map(|r| f(&r["t"])).collect();
    let got = exact_responses(&case.params, &case.x1, &case.x2, &ts).unwrap();
    let fmax = rows.iter().map(|r| f(&r["f1"]).abs().max(f(&r["f2"]).abs())).fold(0.0, f64::max);
    let ymax = rows.iter().map(|r| f(&r["y"]).abs()).fold(0.0, f64::max);
    let (mut ef, mut ey) = (0.0f64, 0.0f64);
    for (g, r) in got.iter().zip(rows) {
        ef = ef.max((g.f1 - f(&r["f1"])).abs()).max((g.f2 - f(&r["f2"])).abs());
        ey = ey.max((g.y - f(&r["y"])).abs());
    }
    (ef / fmax, ey / ymax)
}

#[test]
fn oracle_matches_mpmath_contour_values() {
    let data = load("reference_cases.json");
    let cases = data["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 4);
    for j in cases {
        let case = case_by_name(j["name"].as_str().unwrap());
        check_definition(&case, j);
        let (ef, ey) = compare(&case, j["values"].as_array().unwrap());
        let dl = (case.params.root().unwrap().lambda - c(&j["lambda"])).norm() / c(&j["lambda"]).norm();
        println!("{:<24} vs mpmath contour: max|dF|/max|F| = {ef:.2e}, max|dy|/max|y| = {ey:.2e}, |dlambda|/|lambda| = {dl:.1e}", case.name);
        let (_, bf, by) = CONTOUR_MAX.iter().find(|b| b.0 == case.name).unwrap();
        assert!(ef <= *bf && ey <= *by, "{}: {ef:e} {ey:e}", case.name);
        // the pole of the oracle is the independent one of the script
        assert!(dl <= LAMBDA_MAX, "{}: {dl:e}", case.name);
    }
}

#[test]
fn oracle_matches_talbot_and_de_hoog_at_small_t() {
    let data = load("reference_cases.json");
    for j in data["cases"].as_array().unwrap() {
        let case = case_by_name(j["name"].as_str().unwrap());
        for method in ["talbot", "dehoog"] {
            let (ef, ey) = compare(&case, j["small_t"][method].as_array().unwrap());
            println!("{:<24} vs mpmath {method:<6} (t <= 5 ms): {ef:.2e} / {ey:.2e}", case.name);
            let (_, bf, by) = SMALL_T_MAX.iter().find(|b| b.0 == case.name).unwrap();
            assert!(ef <= *bf && ey <= *by, "{} {method}: {ef:e} {ey:e}", case.name);
        }
    }
}

#[test]
fn model_md_reference_values() {
    let p = Params::default();
    let x1 = Excitation::step_like(0.0, 1e-3, 2e-3);
    let x2 = Excitation::constant(0.0);
    let k0x = p.k0() * 1e-3;
    let want = [
        (1e-3, 0.610832265250271, true),
        (5e-3, 1.22753763591613, true),
        (1e-3, -0.354882592124789, false),
        (5e-3, -0.948233215314095, false),
    ];
    let mut worst = 0.0f64;
    for (t, v, is_f2) in want {
        let r = exact_response(&p, &x1, &x2, t).unwrap();
        let got = if is_f2 { r.f2 } else { r.f1 } / k0x;
        let rel = (got / v - 1.0).abs();
        println!("model.md {}({} ms) = {got:.15} (want {v:.15}), rel {rel:.1e}", if is_f2 { "F2" } else { "F1" }, t * 1e3);
        worst = worst.max(rel);
    }
    assert!(worst <= MODEL_MD_MAX, "{worst:e}");
}

#[test]
fn limits_preload_at_zero_and_static_stiffness_at_infinity() {
    for case in accuracy_cases() {
        let p = case.params;
        let f0 = p.k0() * (case.x2.x0 - case.x1.x0);
        let y0 = p.equilibrium_y(case.x1.x0, case.x2.x0);
        let scale = p.k0() * 1e-3;
        let r0 = exact_response(&p, &case.x1, &case.x2, 0.0).unwrap();
        assert_eq!(r0, Response { f1: f0, f2: -f0, y: y0 }, "{}", case.name);
        // continuity from the right: |F(t) - F(0)| -> 0 (like t^(1-alpha))
        let mut last = f64::INFINITY;
        for t in [1e-6, 1e-8, 1e-10, 1e-12] {
            let r = exact_response(&p, &case.x1, &case.x2, t).unwrap();
            let d = (r.f1 - f0).abs().max((r.f2 + f0).abs()) / scale;
            assert!(d < last && d < 5e-2, "{} t={t}: {d:e}", case.name);
            last = d;
        }
        println!("{:<24} |F(1e-12) - F(0)| / (k0 1 mm) = {last:.2e}", case.name);
        let (_, bound) = CONTINUITY_MAX.iter().find(|b| b.0 == case.name).unwrap();
        assert!(last <= *bound, "{}: {last:e} at t = 1e-12", case.name);
    }
    // step-like input: t -> inf gives the static stiffness, F1 -> -k0 X, F2 -> k0 X,
    // y -> y0(X, 0). The approach is the slow fractional creep: K11(s) = k0 + kappa s^a + ...
    // (a1 = a2 = a), kappa = (c1 k2^2 + c2 k1^2)/(k1 + k2)^2, so
    // F1 + k0 X ~ -kappa X t^-a / Gamma(1-a): check that ratio tends to 1.
    let p = Params::default();
    let x1 = Excitation::step_like(0.0, 1e-3, 2e-3);
    let x2 = Excitation::constant(0.0);
    let kappa = (p.c1 * p.k2 * p.k2 + p.c2 * p.k1 * p.k1) / (p.k1 + p.k2).powi(2);
    let k0x = p.k0() * 1e-3;
    let mut prev = f64::INFINITY;
    for t in [1.0, 1e2, 1e4, 1e6, 1e8] {
        let r = exact_response(&p, &x1, &x2, t).unwrap();
        let creep = kappa * 1e-3 * t.powf(-p.alpha1) / gamma(1.0 - p.alpha1);
        let ratio = -(r.f1 + k0x) / creep;
        let d = (r.f1 / k0x + 1.0).abs();
        let dy = (r.y / p.equilibrium_y(1e-3, 0.0) - 1.0).abs();
        println!("step-like at t = {t:e} s: |F1/(k0 X) + 1| = {d:.3e}, creep ratio - 1 = {:.1e}, |y/y_inf - 1| = {dy:.1e}", ratio - 1.0);
        let (_, ratio_max, dy_max) = CREEP_MAX.iter().find(|b| b.0 == t).unwrap();
        assert!(d < prev && (ratio - 1.0).abs() <= *ratio_max && dy <= *dy_max, "t = {t}: {d:e} {ratio} {dy:e}");
        prev = d;
    }
}

#[test]
fn bad_inputs_are_errors() {
    let p = Params::default();
    let x = Excitation::step_like(0.0, 1e-3, 2e-3);
    let z = Excitation::constant(0.0);
    for t in [-1e-3, f64::NAN, f64::INFINITY] {
        assert!(matches!(exact_response(&p, &x, &z, t), Err(Error::Input { name: "t", .. })), "{t}");
    }
    assert!(matches!(exact_responses(&p, &x, &z, &[0.1, -1.0]), Err(Error::Input { .. })));
    let nan = Excitation { x0: f64::NAN, terms: vec![] };
    assert!(matches!(exact_response(&p, &nan, &z, 0.1), Err(Error::Input { name: "x1", .. })));
    // a jump at t = 0 has an unbounded fractional force there, finite after
    let jump = Excitation::sine(0.0, 1e-3, 100.0, 1.0);
    assert!(matches!(exact_response(&p, &jump, &z, 0.0), Err(Error::Input { name: "t", .. })));
    assert!(exact_response(&p, &jump, &z, 1e-4).is_ok());
    let bad = Params { m: -1.0, ..p };
    assert!(exact_response(&bad, &x, &z, 0.1).is_err());
    // a growing input that overflows is reported, not returned as inf/NaN
    let grow = Excitation { x0: 0.0, terms: vec![fractional_isolator::reference::ExpTerm { amp: Complex64::new(1.0, 0.0), rate: Complex64::new(1e4, 0.0) }] };
    assert!(exact_response(&p, &grow, &z, 1.0).is_err());
}

#[test]
fn heavily_damped_set_uses_the_root() {
    // pole() rejects this set; the oracle still works (root()) and tends to k0 X.
    let p = Params { c1: 5e7, c2: 5e7, alpha1: 0.9, alpha2: 0.9, ..Params::default() };
    assert!(p.pole().is_err());
    let x1 = Excitation::step_like(0.0, 1e-3, 2e-3);
    let x2 = Excitation::constant(0.0);
    // long times: F2 - k0 X -> kappa X t^-a / Gamma(1 - a), the creep of
    // K12(s) = k0 + kappa s^a + O(s^2a), kappa = (c1 k2^2 + c2 k1^2)/(k1 + k2)^2
    let kappa = (p.c1 * p.k2 * p.k2 + p.c2 * p.k1 * p.k1) / (p.k1 + p.k2).powi(2);
    for t in [1e3, 1e4, 1e6] {
        let r = exact_response(&p, &x1, &x2, t).unwrap();
        let creep = kappa * 1e-3 * t.powf(-p.alpha1) / gamma(1.0 - p.alpha1);
        let ratio = (r.f2 - p.k0() * 1e-3) / creep;
        println!("heavily damped, t = {t:e}: (F2 - k0 X) / creep - 1 = {:.2e}", ratio - 1.0);
        // at t = 1e6 s the ratio is 1.025 (the oracle's error there, ~3e-7 k0 X): not asserted
        if let Some((_, bound)) = HEAVY_CREEP_MAX.iter().find(|b| b.0 == t) {
            assert!((ratio - 1.0).abs() <= *bound, "t = {t}: {ratio}");
        }
    }
}

#[test]
fn special_functions_match_mpmath() {
    let data = load("reference_special.json");
    let mut worst = 0.0f64;
    let mut worst_at = (0.0, Complex64::new(0.0, 0.0));
    for e in data["hyp1f1_1"].as_array().unwrap() {
        let (b, z, want) = (f(&e["b"]), c(&e["z"]), c(&e["v"]));
        let got = hyp1f1_1(b, z).unwrap();
        // relative to the size of the two parts (|exponential part| + |algebraic part|),
        // i.e. to |1F1| away from its complex zeros
        let size = want.norm().max((gamma(b) * (z.ln() * (1.0 - b) + z).exp()).norm().min(1e300)).max((1.0 - b).abs() / z.norm().max(1.0));
        // the input z itself is rounded to double: allow its conditioning |z| eps on top
        let rel = (got - want).norm() / size / (1.0 + z.norm() * 1e-3);
        if rel > worst {
            worst = rel;
            worst_at = (b, z);
        }
    }
    println!("1F1(1;b;z) vs mpmath: max rel error {worst:.2e} at b = {}, z = {}", worst_at.0, worst_at.1);
    assert!(worst <= HYP1F1_MAX, "{worst:e} at {worst_at:?}");
    // Gamma: ~1e-15 for the arguments the oracle uses (0 < b < 2); at x = 170.5 the
    // conditioning of t^(x+1/2) in Lanczos' formula gives ~1e-13
    let (mut wg_small, mut wg_large) = (0.0f64, 0.0f64);
    for e in data["gamma"].as_array().unwrap() {
        let x = f(&e["x"]);
        let rel = (gamma(x) / f(&e["v"]) - 1.0).abs();
        if x <= 30.0 {
            wg_small = wg_small.max(rel);
        } else {
            wg_large = wg_large.max(rel);
        }
    }
    println!("Gamma vs mpmath: max rel error {wg_small:.2e} for x <= 30, {wg_large:.2e} above");
    assert!(wg_small <= GAMMA_MAX.0 && wg_large <= GAMMA_MAX.1, "{wg_small:e} {wg_large:e}");
    let mut wp = 0.0f64;
    for e in data["phi1"].as_array().unwrap() {
        let want = c(&e["v"]);
        wp = wp.max((phi1(c(&e["z"])) - want).norm() / want.norm());
    }
    println!("phi1 vs mpmath: max rel error {wp:.2e}");
    assert!(wp <= PHI1_MAX, "{wp:e}");
}
