//! Relaxation estimate (Eq. 16-19), spectra and poles against tests/data/analysis_reference.json
//! (scripts/analysis_reference.py: mpmath / scipy, independent of the Rust code).
use fractional_isolator::analysis::relaxation_estimate::{estimate, h_r_exact, Band};
use fractional_isolator::analysis::spectrum::{log_grid, pole_report, spectrum};
use fractional_isolator::Params;
use serde_json::Value;

// Bounds, 3-10x the values measured today (`-- --nocapture` prints them).
/// Relaxation estimate of the default bushing vs scipy's fit (scripts/analysis_reference.py),
/// relative; measured beta 3.5e-8, eta 5.8e-9, h20 6.1e-9, kr0 4.4e-16, epsilon 1.3e-8.
const ESTIMATE_VS_SCIPY_MAX: [(&str, f64); 5] = [("beta", 2e-7), ("eta", 3e-8), ("h20", 3e-8), ("kr0", 3e-15), ("epsilon", 7e-8)];
/// Spectrum vs mpmath: K relative, |K|/k0 relative, phase [deg]; measured 1.7e-15,
/// 4.4e-16, 1.1e-13 deg.
const SPECTRUM_MAX: (f64, f64, f64) = (1e-14, 3e-15, 1e-12);
/// Pole vs mpmath (relative): a, b, A, B, measured 1.1e-16, 0, 0, 0 (the file holds
/// doubles: a few ulp); damped period vs model.md's 1.80609 ms, measured 7.7e-7 (the 6
/// digits allow 2.8e-6).
const POLE_MAX: [f64; 5] = [1e-15, 1e-15, 1e-15, 1e-15, 2.8e-6];
/// The Eq. 13 form with theta vs 2 Re(R e^{lambda t}), in units of 2|R|; measured 1.6e-16.
const THETA_MAX: f64 = 1e-15;
/// Exact relaxation impulse response h_r(t) vs mpmath, relative, worst over the t of the
/// file; measured 1.6e-15.
const H_R_MAX: f64 = 1e-14;
/// Other bushings (alpha1 = alpha2 = 0.075, 0.3) vs scipy, relative, in the order beta, eta,
/// h20, kr0, epsilon; measured 4.2e-8, 5.3e-9, 5.8e-9, 4.4e-16, 2.5e-8 (0.075) and
/// 8.1e-8, 2.1e-8, 3.0e-8, 2.2e-16, 4.7e-9 (0.3): the two fits stop ~1e-8 apart on a flat
/// minimum.
const OTHER_VS_SCIPY_MAX: [(f64, [f64; 5]); 2] = [(0.075, [2e-7, 3e-8, 3e-8, 3e-15, 1.2e-7]), (0.3, [4e-7, 1e-7, 1.5e-7, 2e-15, 3e-8])];

fn reference() -> Value {
    serde_json::from_str(&std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/analysis_reference.json")).unwrap()).unwrap()
}
fn f(v: &Value, k: &str) -> f64 {
    v[k].as_f64().unwrap_or_else(|| panic!("{k}"))
}

#[test]
fn default_bushing_epsilon_below_one_percent_and_matches_scipy() {
    let r = reference();
    let e = &r["estimate"];
    let est = estimate(&Params::default(), Band::DEFAULT, Band::DEFAULT).unwrap();
    eprintln!("beta {} eta {} h20 {} epsilon {}", est.beta, est.eta, est.h20, est.epsilon);
    assert!(est.epsilon < 0.01, "epsilon = {} (the article: < 1 %)", est.epsilon);
    let rel = |got: f64, key: &str| (got / f(e, key) - 1.0).abs();
    let got = [("beta", rel(est.beta, "beta")), ("eta", rel(est.eta, "eta")), ("h20", rel(est.h20, "h20")), ("kr0", rel(est.kr0, "kr0")), ("epsilon", rel(est.epsilon, "epsilon"))];
    for ((name, d), (bname, bound)) in got.iter().zip(ESTIMATE_VS_SCIPY_MAX) {
        assert_eq!(name, &bname);
        eprintln!("{name} vs scipy: rel. difference {d:.2e} (bound {bound:.0e})");
        assert!(*d <= bound, "{name}: {d:e}");
    }
}

#[test]
fn spectrum_matches_mpmath() {
    let r = reference();
    let p = Params::default();
    let (mut wk, mut wn, mut wph) = (0.0f64, 0.0f64, 0.0f64);
    for row in r["spectrum"].as_array().unwrap() {
        let fr = f(row, "f_hz");
        let k = p.stiffness_hz(fr);
        let v = match row["which"].as_str().unwrap() { "k11" => k.k11, "k12" => k.k12, _ => k.k22 };
        let want = num_complex::Complex64::new(f(row, "re"), f(row, "im"));
        wk = wk.max((v - want).norm() / want.norm());
        let s = spectrum(&p, &[fr]).unwrap()[0];
        let (n, ph) = match row["which"].as_str().unwrap() { "k11" => (s.k11_norm, s.k11_phase_deg), "k12" => (s.k12_norm, s.k12_phase_deg), _ => (s.k22_norm, s.k22_phase_deg) };
        wn = wn.max((n / (want.norm() / p.k0()) - 1.0).abs());
        wph = wph.max((ph - want.arg().to_degrees()).abs());
    }
    eprintln!("spectrum vs mpmath: K rel. {wk:.2e}, |K|/k0 rel. {wn:.2e}, phase {wph:.2e} deg");
    assert!(wk <= SPECTRUM_MAX.0 && wn <= SPECTRUM_MAX.1 && wph <= SPECTRUM_MAX.2, "{wk:e} {wn:e} {wph:e}");
    assert!(spectrum(&p, &[f64::NAN]).is_err());
    assert!(log_grid(0.0, 10.0, 5).is_err() && log_grid(10.0, 1.0, 5).is_err() && log_grid(1.0, 10.0, 0).is_err());
}

#[test]
fn poles_match_mpmath_and_model_md() {
    let r = reference();
    let e = &r["estimate"];
    let pr = pole_report(&Params::default()).unwrap();
    let d = [
        (pr.a / f(e, "lambda_re") - 1.0).abs(),
        (pr.b / f(e, "lambda_im") - 1.0).abs(),
        (pr.res_a / f(e, "res_re") - 1.0).abs(),
        (pr.res_b / f(e, "res_im") - 1.0).abs(),
        // damped period 2 pi / b vs model.md's 1.80609 ms (6 digits)
        (pr.damped_period_s * 1e3 / 1.80609 - 1.0).abs(),
    ];
    eprintln!("pole vs mpmath: a {:.1e}, b {:.1e}, A {:.1e}, B {:.1e} (relative); period vs model.md {:.1e}", d[0], d[1], d[2], d[3], d[4]);
    for (i, (d, b)) in d.iter().zip(POLE_MAX).enumerate() {
        assert!(*d <= b, "{i}: {d:e}");
    }
    // theta is the phase of Eq. 13: 2 Re(R e^{lambda t}) = 2 |R| e^{a t} sin(b t + theta)
    let r_abs = pr.res_a.hypot(pr.res_b);
    let mut wt = 0.0f64;
    for t in [0.0, 1e-4, 3e-4, 1e-3, 2.5e-3] {
        let h_v = 2.0 * (pr.res_a * (pr.b * t).cos() - pr.res_b * (pr.b * t).sin()) * (pr.a * t).exp();
        let eq13 = 2.0 * r_abs * (pr.a * t).exp() * (pr.b * t + pr.theta).sin();
        wt = wt.max((eq13 - h_v).abs() / (2.0 * r_abs));
    }
    eprintln!("theta: Eq. 13 form vs 2 Re(R e^(lambda t)): {wt:.1e} of 2|R|");
    assert!(wt <= THETA_MAX, "{wt:e}");
    // heavily damped: a clear error, no panic
    let heavy = Params { c1: 5e7, c2: 5e7, alpha1: 0.9, alpha2: 0.9, ..Params::default() };
    assert!(pole_report(&heavy).unwrap_err().to_string().contains("no oscillatory pole"));
    assert!(estimate(&heavy, Band::DEFAULT, Band::DEFAULT).is_err());
    let bad = Params { m: -1.0, ..Params::default() };
    assert!(pole_report(&bad).unwrap_err().to_string().contains("m"));
}

#[test]
fn exact_relaxation_impulse_response_matches_mpmath() {
    let r = reference();
    let p = Params::default();
    let mut worst = 0.0f64;
    for row in r["h_r"].as_array().unwrap() {
        let (t, want) = (f(row, "t"), f(row, "h_r"));
        let got = h_r_exact(&p, t);
        let d = (got / want - 1.0).abs();
        eprintln!("h_r({t}) vs mpmath: rel. difference {d:.2e}");
        worst = worst.max(d);
    }
    assert!(worst <= H_R_MAX, "{worst:e}");
}

/// The estimate for alpha = 0.075 and 0.3 against scipy's fit of the same objective
/// (tests/data/analysis_estimate_other.json, scripts/analysis_reference.py --other-bushings).
#[test]
fn estimate_on_other_bushings_matches_scipy() {
    let data: Value = serde_json::from_str(&std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/analysis_estimate_other.json")).unwrap()).unwrap();
    let cases = data["cases"].as_array().unwrap();
    assert_eq!(cases.len(), OTHER_VS_SCIPY_MAX.len());
    for (c, (alpha, bounds)) in cases.iter().zip(OTHER_VS_SCIPY_MAX) {
        let p: Params = serde_json::from_value(c["params"].clone()).unwrap();
        assert_eq!((p.alpha1, p.alpha2), (alpha, alpha));
        let e = &c["estimate"];
        let est = estimate(&p, Band::DEFAULT, Band::DEFAULT).unwrap();
        let got = [est.beta, est.eta, est.h20, est.kr0, est.epsilon];
        for ((key, bound), v) in ["beta", "eta", "h20", "kr0", "epsilon"].iter().zip(bounds).zip(got) {
            let d = (v / f(e, key) - 1.0).abs();
            eprintln!("alpha {alpha}: {key} = {v:.10e} vs scipy: rel. difference {d:.2e} (bound {bound:.0e})");
            assert!(d <= bound, "alpha {alpha} {key}: {d:e}");
        }
    }
}
