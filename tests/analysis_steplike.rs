//! Step-like response (Eq. 20-27): the stable evaluation against mpmath quadrature, and the
//! estimate against the exact response (core reference and model.md values).
use fractional_isolator::analysis::incomplete_gamma::scaled_power_exp_integral;
use fractional_isolator::analysis::relaxation_estimate::{estimate, Band, RelaxationEstimate};
use fractional_isolator::analysis::steplike::{exact, max_error, relaxation, relaxation_eq29_naive, step_response, time_grid, vibratory, StepLike};
use fractional_isolator::Params;
use num_complex::Complex64;
use serde_json::Value;

// Bounds, 3-10x the values measured today (`-- --nocapture` prints them).
/// I(c, t) (Tricomi form) vs mpmath's untransformed 1F1, relative, worst of the table;
/// measured 2.5e-15.
const INCOMPLETE_MAX: f64 = 1.5e-14;
/// F_r and F_v vs mpmath quadrature, in units of k0 X, worst over T and t; measured
/// 3.3e-16 and 4.7e-16.
const STEPLIKE_PARTS_MAX: (f64, f64) = (2e-15, 3e-15);
/// Step-like estimate at 10 s vs the static force k0 X, relative (the creep left at 10 s);
/// measured 1.1e-5.
const FINAL_VALUE_MAX: f64 = 5e-5;
/// The exact step response (the core reference) vs model.md's 15-digit values, in k0 X;
/// measured 1.6e-15.
const MODEL_MD_MAX: f64 = 1e-14;
/// The estimate F_hat vs the exact F2 over 0..60 ms, in k0 X, per T (the estimate's own
/// error, not numerics; the article's Fig. 12); measured 0.0218 (T = 2 ms), 0.0200 (5 ms):
/// 5 % is the article's claim, 2.3x and 2.5x the values.
const ESTIMATE_ERROR_MAX: [(f64, f64); 2] = [(2e-3, 0.05), (5e-3, 0.05)];

fn reference() -> Value {
    serde_json::from_str(&std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/analysis_reference.json")).unwrap()).unwrap()
}
fn f(v: &Value, k: &str) -> f64 {
    v[k].as_f64().unwrap()
}
/// the estimate with exactly the reference script's beta, eta, h20 (decouples the test of
/// the time-domain formulas from the optimiser)
fn ref_estimate(r: &Value) -> RelaxationEstimate {
    let e = &r["estimate"];
    let mut est = estimate(&Params::default(), Band::DEFAULT, Band::DEFAULT).unwrap();
    est.beta = f(e, "beta");
    est.eta = f(e, "eta");
    est.h20 = f(e, "h20");
    est.lambda = Complex64::new(f(e, "lambda_re"), f(e, "lambda_im"));
    est.residue = Complex64::new(f(e, "res_re"), f(e, "res_im"));
    est
}

#[test]
fn incomplete_integral_matches_mpmath_for_both_signs_of_c() {
    let r = reference();
    let mut worst = 0.0f64;
    for row in r["incomplete"].as_array().unwrap() {
        let (eta, c, t, want) = (f(row, "eta"), f(row, "c"), f(row, "t"), f(row, "scaled"));
        let (v, _) = scaled_power_exp_integral(eta, c, t);
        let e = (v - want).abs() / want.abs();
        worst = worst.max(e);
    }
    eprintln!("worst relative error of I(c,t): {worst:.2e}");
    assert!(worst <= INCOMPLETE_MAX, "{worst:e}");
}

#[test]
fn relaxation_and_vibratory_parts_match_mpmath_up_to_10_s_and_t_down_to_0_1_ms() {
    let r = reference();
    let est = ref_estimate(&r);
    let xx = f(&r, "X");
    let scale = est.k0 * xx;
    let mut worst = (0.0f64, 0.0f64);
    for row in r["steplike"].as_array().unwrap() {
        let (tc, t) = (f(row, "T"), f(row, "t"));
        let inp = StepLike::new(xx, tc).unwrap();
        let (fr, fv) = (relaxation(&est, &inp, t), vibratory(&est, &inp, t));
        let er = (fr - f(row, "f_r")).abs() / scale;
        let ev = (fv - f(row, "f_v")).abs() / scale;
        assert!(er.is_finite() && ev.is_finite(), "T={tc} t={t}: {fr} {fv}");
        worst = (worst.0.max(er), worst.1.max(ev));
    }
    eprintln!("worst |F_r - mpmath|/(k0 X) = {:.2e}, |F_v - mpmath|/(k0 X) = {:.2e}", worst.0, worst.1);
    assert!(worst.0 <= STEPLIKE_PARTS_MAX.0 && worst.1 <= STEPLIKE_PARTS_MAX.1, "{worst:?}");
}

#[test]
fn no_divergence_at_t_1ms_where_eq29_as_printed_fails() {
    let est = estimate(&Params::default(), Band::DEFAULT, Band::DEFAULT).unwrap();
    let inp = StepLike::new(1e-3, 1e-3).unwrap();
    let ts = time_grid(10.0, 20000).unwrap();
    let s = step_response(&est, &inp, &ts).unwrap();
    for q in &s {
        assert!(q.f_hat.is_finite() && q.f_hat.abs() < 3.0 * est.k0 * 1e-3, "t={} {}", q.t, q.f_hat);
    }
    // the final value is the static force k0 X
    let last = s.last().unwrap();
    let d = (last.f_hat / (est.k0 * 1e-3) - 1.0).abs();
    eprintln!("F_hat(10 s) / (k0 X) - 1 = {d:.2e}");
    assert!(d <= FINAL_VALUE_MAX, "{}", last.f_hat);
    // the printed Eq. 29 loses all digits by 0.1 s
    let naive = relaxation_eq29_naive(&est, &inp, 0.1);
    let good = relaxation(&est, &inp, 0.1);
    let lost = (naive - good).abs() / good.abs();
    eprintln!("Eq. 29 as printed at 0.1 s: {naive:e} vs {good:e} (relative difference {lost:e})");
    assert!(lost.is_nan() || lost >= 1e-3, "naive {naive} vs {good}");
}

#[test]
fn estimate_error_against_model_md_and_core_reference() {
    let p = Params::default();
    let est = estimate(&p, Band::DEFAULT, Band::DEFAULT).unwrap();
    let inp = StepLike::new(1e-3, 2e-3).unwrap();
    // model.md exact values F2/(k0 X) at 1 ms and 5 ms
    let s = step_response(&est, &inp, &[1e-3, 5e-3]).unwrap();
    let e1 = (s[0].f_hat / (p.k0() * 1e-3) - 0.610832265250271).abs();
    let e5 = (s[1].f_hat / (p.k0() * 1e-3) - 1.22753763591613).abs();
    eprintln!("estimate error at 1 ms {e1:.4}, 5 ms {e5:.4} (k0 X)");
    // the core reference agrees with model.md
    let ex = exact(&p, &inp, &[1e-3, 5e-3]).unwrap();
    let d = (ex[0].1 / (p.k0() * 1e-3) - 0.610832265250271).abs().max((ex[1].0 / (p.k0() * 1e-3) + 0.948233215314095).abs());
    eprintln!("exact vs model.md: {d:.1e} k0 X");
    assert!(d <= MODEL_MD_MAX, "{d:e}");
    for (tc, bound) in ESTIMATE_ERROR_MAX {
        let inp = StepLike::new(1e-3, tc).unwrap();
        let ts = time_grid(0.06, 600).unwrap();
        let s = step_response(&est, &inp, &ts).unwrap();
        let ex: Vec<f64> = exact(&p, &inp, &ts).unwrap().iter().map(|e| e.1).collect();
        let me = max_error(&s, &ex, p.k0(), 1e-3);
        eprintln!("T = {} ms: max |F_hat - F2| / (k0 X) over 0..60 ms = {me:.4}", tc * 1e3);
        assert!(me <= bound, "{me}");
    }
}

#[test]
fn bad_inputs_are_errors() {
    assert!(StepLike::new(1e-3, 0.0).is_err());
    assert!(StepLike::new(f64::NAN, 1e-3).is_err());
    assert!(time_grid(-1.0, 10).is_err());
    let est = estimate(&Params::default(), Band::DEFAULT, Band::DEFAULT).unwrap();
    assert!(step_response(&est, &StepLike::new(1e-3, 1e-3).unwrap(), &[f64::NAN]).is_err());
}
