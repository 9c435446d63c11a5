//! Parameter identification (issue 4, "fit"): synthetic spectra from known parameters,
//! fitted back.
use fractional_isolator::analysis::fit::{fit, fit_with, linearised_std, parse_csv, FitOptions, Measurement, NoiseModel, Which};
use fractional_isolator::analysis::spectrum::log_grid;
use fractional_isolator::Params;
use num_complex::Complex64;

mod common;
use common::Rng;

// Bounds of the noise-free fits (parameters fitted back from exact synthetic spectra),
// 3-10x the values measured today (`-- --nocapture` prints them). The noisy tests assert
// the issue's criterion (2 % / 5 %) and consistency with the Cramér–Rao bound instead.
/// Default bushing, K12 + K11, 200 lines: worst relative parameter error, measured 1.5e-14;
/// rms residual, measured 1.1e-15.
const NOISE_FREE_DEFAULT_MAX: (f64, f64) = (1e-13, 1e-14);
/// Asymmetric bushing: worst relative parameter error with K12 + K11, K12 + K22 and all
/// three columns; measured 3.5e-13, 9.6e-14, 2.1e-13.
const NOISE_FREE_ASYMMETRIC_MAX: f64 = 2e-12;
/// 20 random bushings: worst relative parameter error over all; measured 6.2e-13.
const NOISE_FREE_RANDOM_MAX: f64 = 5e-12;
/// Fit from the CSV text: worst relative error; measured 1.7e-14.
const CSV_ROUND_TRIP_MAX: f64 = 1e-13;
/// The CLI fit on 60 lines from a CSV file: worst relative error, measured 8.2e-13; rms
/// residual, measured 1.1e-15.
const CLI_FIT_MAX: (f64, f64) = (5e-12, 1e-14);
/// linearised_std vs numpy/mpmath (analysis_fit_cr.json), relative; measured 1.2e-10.
const LINEARISED_STD_MAX: f64 = 1e-9;

/// "1 % noise" on both measured columns: magnitude x (1 + 0.01 g1), phase x (1 + 0.01 g2),
/// g Gaussian (std 1).
fn noisy(m: &Measurement, level: f64, seed: u64) -> Measurement {
    let mut rng = Rng(seed);
    let cols = m
        .columns
        .iter()
        .map(|(w, c)| {
            (*w, c.iter().map(|v| Complex64::from_polar(v.norm() * (1.0 + level * rng.gauss()), v.arg() * (1.0 + level * rng.gauss()))).collect())
        })
        .collect();
    Measurement::new(m.f_hz.clone(), cols).unwrap()
}

/// "1 % complex relative noise": K (1 + level (g1 + i g2)).
fn noisy_complex(m: &Measurement, level: f64, seed: u64) -> Measurement {
    let mut rng = Rng(seed);
    let cols = m.columns.iter().map(|(w, c)| (*w, c.iter().map(|v| v * Complex64::new(1.0 + level * rng.gauss(), level * rng.gauss())).collect())).collect();
    Measurement::new(m.f_hz.clone(), cols).unwrap()
}

fn rel(a: f64, b: f64) -> f64 {
    (a / b - 1.0).abs()
}

fn errors(got: &Params, truth: &Params) -> [f64; 7] {
    let (g, t) = (got.as_array(), truth.as_array());
    let mut e = [0.0; 7];
    for i in 0..7 {
        e[i] = rel(g[i], t[i]);
    }
    e
}

fn grid() -> Vec<f64> {
    log_grid(0.1, 1000.0, 200).unwrap()
}

fn check_within(e: &[f64; 7], tight: f64, loose: f64) {
    for (i, (v, name)) in e.iter().zip(Params::NAMES).enumerate() {
        let tol = if i < 3 { tight } else { loose };
        assert!(*v < tol, "{name} off by {v:.3e} (> {tol})");
    }
}

#[test]
fn k12_k11_noise_free_to_near_machine_precision() {
    for truth in [Params::default()] {
        let m = Measurement::synthesize(&truth, &grid(), &[Which::K12, Which::K11]).unwrap();
        let r = fit(&m, &FitOptions::default()).unwrap();
        let e = errors(&r.params, &truth);
        eprintln!("noise-free: {e:?} rms {:.2e}", r.rms_residual);
        for (i, v) in e.iter().enumerate() {
            assert!(*v <= NOISE_FREE_DEFAULT_MAX.0, "{} off by {v:e}", Params::NAMES[i]);
        }
        assert!(r.rms_residual <= NOISE_FREE_DEFAULT_MAX.1, "{:e}", r.rms_residual);
        assert!(!r.interchangeable_elements);
        assert!(r.undetermined.is_empty(), "{:?}", r.undetermined);
    }
}

/// The measurement-like grid of the noisy criterion: 8000 log-spaced lines over
/// 0.1-1000 Hz (about 2000 lines per decade; a swept-sine or stepped-sine test on a
/// servo-hydraulic machine delivers this easily).
const DENSE_LINES: usize = 8000;

/// The issue's criterion: K12 + K11, magnitude and phase, 0.1-1000 Hz, 1 % noise on both
/// (magnitude x (1 + 0.01 g1), phase x (1 + 0.01 g2)), fitted back within 2 % on m, k1, k2
/// and 5 % on c1, c2, alpha1, alpha2, for seeds 1..=6 (all of them, none left out).
///
/// The fit is weighted for that error model (`NoiseModel::RelativePhase`: the phase
/// residual divided by |phase|, i.e. the maximum-likelihood / generalised least squares
/// estimate). Information limit (Cramér–Rao, printed): at 200 lines it is 8.5 % on c1, so
/// the criterion cannot be met there; at 8000 lines it is 1.35 % on c1 (the worst), well
/// inside 5 %. (Unweighted least squares on this noise has 4-10x larger spread: 13.6 % on
/// c1 at 8000 lines; the default `fit` is the ML estimate for complex relative noise.)
#[test]
fn k12_k11_with_one_percent_noise_issue_criterion() {
    let truth = Params::default();
    let f = log_grid(0.1, 1000.0, DENSE_LINES).unwrap();
    let cols = [Which::K12, Which::K11];
    let noise = NoiseModel::RelativePhase { floor_rad: 1e-3 };
    let cr = linearised_std(&truth, &f, &cols, noise, 0.01).unwrap();
    eprintln!("{DENSE_LINES} lines, relative-phase noise 1 %: Cramér–Rao rel std {:?}", cr.map(|v| format!("{:.3}%", 100.0 * v)));
    for (i, (c, name)) in cr.iter().zip(Params::NAMES).enumerate() {
        let tol = if i < 3 { 0.02 } else { 0.05 };
        assert!(3.0 * c < tol, "{name}: CR std {c} leaves no margin");
    }
    let clean = Measurement::synthesize(&truth, &f, &cols).unwrap();
    let mut worst_sigma = 0.0f64;
    for seed in 1u64..=6 {
        let r = fit_with(&noisy(&clean, 0.01, seed), &FitOptions::default(), noise).unwrap();
        let e = errors(&r.params, &truth);
        let zs: Vec<f64> = (0..7).map(|i| e[i] / cr[i]).collect();
        worst_sigma = zs.iter().cloned().fold(worst_sigma, f64::max);
        eprintln!("seed {seed}: rel errors % {:?} (in CR std: {:?}) rms {:.2e}", e.map(|v| format!("{:.3}", 100.0 * v)), zs.iter().map(|z| format!("{z:.2}")).collect::<Vec<_>>(), r.rms_residual);
        check_within(&e, 0.02, 0.05);
    }
    eprintln!("largest error / CR std over all seeds and parameters: {worst_sigma:.2}");
}

/// 1 % complex relative noise K (1 + 0.01 (g1 + i g2)) on the same 8000 lines, default
/// (unweighted = ML for this noise) fit: the errors are consistent with the Cramér–Rao
/// bound (within 4 std). The 2 %/5 % criterion is NOT asserted here: the bound at 8000
/// lines is 11.5 % on c1, 8.1 % on c2, 5.3 % on alpha1 (phase errors of 0.57 deg at every
/// line carry far less information on the damping laws than relative phase errors of
/// 0.1 deg at the low-frequency loss angles); the std scales as 1/sqrt(lines) and reaches
/// 5 %/3 on c1 only at ~3.8e5 lines (printed).
#[test]
fn k12_k11_with_one_percent_complex_noise_matches_cramer_rao() {
    let truth = Params::default();
    let f = log_grid(0.1, 1000.0, DENSE_LINES).unwrap();
    let cols = [Which::K12, Which::K11];
    let cr = linearised_std(&truth, &f, &cols, NoiseModel::ComplexRelative, 0.01).unwrap();
    let need = (DENSE_LINES as f64 * (3.0 * cr[3] / 0.05).powi(2)).ceil();
    eprintln!("{DENSE_LINES} lines, complex relative noise 1 %: CR rel std {:?}; lines for 3 std(c1) < 5 %: {need:.3e}", cr.map(|v| format!("{:.3}%", 100.0 * v)));
    let clean = Measurement::synthesize(&truth, &f, &cols).unwrap();
    for seed in 1u64..=3 {
        let r = fit(&noisy_complex(&clean, 0.01, seed), &FitOptions::default()).unwrap();
        let e = errors(&r.params, &truth);
        eprintln!("complex noise seed {seed}: rel errors % {:?} rms {:.2e}", e.map(|v| format!("{:.3}", 100.0 * v)), r.rms_residual);
        for i in 0..7 {
            assert!(e[i] < 4.0 * cr[i], "{}: error {} vs CR std {}", Params::NAMES[i], e[i], cr[i]);
            // the reported standard errors agree with the bound
            assert!((r.rel_std[i] / cr[i] - 1.0).abs() < 0.3, "{}: reported {} vs CR {}", Params::NAMES[i], r.rel_std[i], cr[i]);
        }
    }
}

/// 1 % noise: m within 2 %, k0 within 3 reported standard errors of k1/k2, the residual
/// at the noise level, and c1, c2 reported with standard errors above 5 %.
#[test]
fn k12_k11_with_one_percent_noise_is_consistent() {
    let truth = Params::default();
    let clean = Measurement::synthesize(&truth, &grid(), &[Which::K12, Which::K11]).unwrap();
    for seed in [1u64, 2, 3, 4, 5] {
        let r = fit(&noisy(&clean, 0.01, seed), &FitOptions::default()).unwrap();
        let e = errors(&r.params, &truth);
        eprintln!("1% noise seed {seed}: errors {:?}\n   rel_std {:?} rms {:.3e}", e, r.rel_std, r.rms_residual);
        assert!(e[0] < 0.02, "m off by {}", e[0]);
        assert!(rel(r.k0, truth.k0()) < 3.0 * r.rel_std[1].max(r.rel_std[2]));
        // the damping parameters are reported as poorly determined (std > 5 %)
        assert!(r.rel_std[3] > 0.05 && r.rel_std[4] > 0.05, "{:?}", r.rel_std);
        assert!(r.rms_residual > 0.004 && r.rms_residual < 0.012, "rms {}", r.rms_residual);
    }
}

/// Formerly a local minimum (rms 9.5e-5, c1 off by 100 %) from the automatic starts; the
/// algebraic start and the multi-start screening now reach the exact fit.
#[test]
fn k12_k11_noise_free_asymmetric_bushing() {
    let truth = Params { k1: 3.0e6, k2: 1.2e6, c1: 1.5e5, c2: 2.5e5, alpha1: 0.12, alpha2: 0.25, m: 0.3 };
    let m = Measurement::synthesize(&truth, &grid(), &[Which::K12, Which::K11]).unwrap();
    let r = fit(&m, &FitOptions::default()).unwrap();
    let e = errors(&r.params, &truth);
    eprintln!("asymmetric noise-free: errors {e:?} rms {:.2e}", r.rms_residual);
    for (i, v) in e.iter().enumerate() {
        assert!(*v <= NOISE_FREE_ASYMMETRIC_MAX, "{} off by {v:e}", Params::NAMES[i]);
    }
    // the same with K22 instead of K11, and with all three columns
    for cols in [vec![Which::K12, Which::K22], vec![Which::K12, Which::K11, Which::K22]] {
        let m = Measurement::synthesize(&truth, &grid(), &cols).unwrap();
        let r = fit(&m, &FitOptions::default()).unwrap();
        let e = errors(&r.params, &truth);
        eprintln!("asymmetric noise-free {cols:?}: worst error {:.2e}", e.iter().cloned().fold(0.0, f64::max));
        for (i, v) in e.iter().enumerate() {
            assert!(*v <= NOISE_FREE_ASYMMETRIC_MAX, "{cols:?}: {} off by {v:e}", Params::NAMES[i]);
        }
    }
}

/// Seeded random bushings in the plausible range (m 0.1-2 kg, k 5e5-5e6 N/m, c 1e4-5e5
/// N s^a/m log-uniform, alpha 0.05-0.6 uniform), K12 + K11 noise-free: every one fitted back
/// to 1e-8 relative.
#[test]
fn random_bushings_noise_free() {
    let mut rng = Rng(20240604);
    let lu = |rng: &mut Rng, lo: f64, hi: f64| (lo.ln() + (hi / lo).ln() * rng.open_unit()).exp();
    let n = 20;
    let mut ok = 0;
    let mut failures = Vec::new();
    for set in 0..n {
        let truth = Params {
            m: lu(&mut rng, 0.1, 2.0),
            k1: lu(&mut rng, 5e5, 5e6),
            k2: lu(&mut rng, 5e5, 5e6),
            c1: lu(&mut rng, 1e4, 5e5),
            c2: lu(&mut rng, 1e4, 5e5),
            alpha1: 0.05 + 0.55 * rng.open_unit(),
            alpha2: 0.05 + 0.55 * rng.open_unit(),
        };
        let m = Measurement::synthesize(&truth, &grid(), &[Which::K12, Which::K11]).unwrap();
        let r = fit(&m, &FitOptions::default()).unwrap();
        let e = errors(&r.params, &truth);
        let worst = e.iter().cloned().fold(0.0, f64::max);
        eprintln!("random set {set}: worst rel error {worst:.2e} rms {:.2e} {truth:?}", r.rms_residual);
        if worst <= NOISE_FREE_RANDOM_MAX {
            ok += 1;
        } else {
            failures.push((set, worst, truth));
        }
    }
    eprintln!("random sets: {ok} of {n} fitted back to {NOISE_FREE_RANDOM_MAX:e}");
    assert!(failures.is_empty(), "{failures:?}");
}

#[test]
fn csv_round_trip_and_fit_from_csv() {
    let truth = Params::default();
    let m = Measurement::synthesize(&truth, &grid(), &[Which::K12, Which::K11]).unwrap();
    let text = m.to_csv();
    assert!(text.starts_with("f_hz,k12_mag,k12_phase_deg,k11_mag,k11_phase_deg\n"));
    let back = parse_csv(&text).unwrap();
    let r = fit(&back, &FitOptions::default()).unwrap();
    let worst = errors(&r.params, &truth).iter().cloned().fold(0.0, f64::max);
    eprintln!("fit from CSV text: worst error {worst:.2e}");
    assert!(worst <= CSV_ROUND_TRIP_MAX, "{worst:e}");
}

#[test]
fn k12_only_reports_interchangeable_elements() {
    let truth = Params::default();
    let m = noisy(&Measurement::synthesize(&truth, &grid(), &[Which::K12]).unwrap(), 0.01, 7);
    let r = fit(&m, &FitOptions::default()).unwrap();
    assert!(r.interchangeable_elements);
    assert!(r.swapped_alternative.is_some());
    assert!((r.swapped_rms_residual - r.rms_residual).abs() < 1e-12 * r.rms_residual.max(1e-300) + 1e-15);
    for n in ["k1", "k2", "c1", "c2", "alpha1", "alpha2"] {
        let u = r.undetermined.iter().find(|u| u.name == n).unwrap_or_else(|| panic!("{n} not reported"));
        assert!(u.reason.contains("swapping"), "{}", u.reason);
    }
    // K12 of the default bushing (equal damping laws c_i/k_i, alpha_i) depends on k1, k2,
    // m only through k1 k2/m and (k1+k2)/m: m is reported as undetermined. k0 trades off
    // against a damping law with small alpha (c s^alpha ~ c: an extra static stiffness),
    // so with K12 alone and 1 % noise on 200 lines it is poorly determined: end points with
    // k0 from 0.92e6 to 0.96e6 fit these data equally well (sum of squares within 0.2 %),
    // the reported linearised std is ~12 %; asserted: within 3 reported standard errors
    eprintln!("K12-only k0 {:.4e} (truth {:.4e}), reported rel std {:.3e}", r.k0, truth.k0(), r.k0_rel_std);
    assert!(rel(r.k0, truth.k0()) < 3.0 * r.k0_rel_std, "k0 {} rel std {}", r.k0, r.k0_rel_std);
    assert!(r.undetermined.iter().any(|u| u.name == "m"), "{:?}", r.undetermined);
    eprintln!("K12-only: {:?} rel_std {:?}", r.params, r.rel_std);
}

#[test]
fn spectrum_to_600_hz_recovers_k0_and_damping_law() {
    let truth = Params::default();
    let f = log_grid(0.1, 600.0, 100).unwrap();
    let m = noisy(&Measurement::synthesize(&truth, &f, &[Which::K12]).unwrap(), 0.01, 11);
    let r = fit(&m, &FitOptions::default()).unwrap();
    eprintln!("600 Hz: {:?} k0 {} rel_std {:?}", r.params, r.k0, r.rel_std);
    assert!(rel(r.k0, truth.k0()) < 0.01, "k0 {} vs {}", r.k0, truth.k0());
    // the damping law: the low-frequency (damping-controlled, < 100 Hz) stiffness,
    // magnitude and loss angle, matches the truth
    for fr in log_grid(0.1, 100.0, 30).unwrap() {
        let (a, b) = (r.params.stiffness_hz(fr).k12, truth.stiffness_hz(fr).k12);
        assert!(rel(a.norm(), b.norm()) < 0.005, "|K12| at {fr} Hz: {} vs {}", a.norm(), b.norm());
        assert!((a.arg() - b.arg()).abs().to_degrees() < 0.3, "phase at {fr} Hz");
    }
}

#[test]
fn bad_csv_is_reported_with_line_numbers() {
    let cases = [
        ("", "empty"),
        ("f_hz,k12_mag\n1,2\n", "k12_phase_deg"),
        ("f_hz,k12_mag,k12_phase_deg,zzz\n", "unknown column"),
        ("k12_mag,k12_phase_deg\n", "f_hz"),
        ("f_hz,k12_mag,k12_phase_deg\n1,2,x\n", "line 2"),
        ("f_hz,k12_mag,k12_phase_deg\n1,-2,3\n", "magnitude"),
        ("f_hz,k12_mag,k12_phase_deg\n-1,2,3\n", "f > 0"),
        ("f_hz,k12_mag,k12_phase_deg\n1,2\n", "fields"),
        ("f_hz,k12_mag,k12_phase_deg\n1,2,3\n2,2,3\n", "too few"),
    ];
    for (text, want) in cases {
        let e = parse_csv(text).unwrap_err().to_string();
        assert!(e.contains(want), "{text:?}: {e}");
    }
}

/// The CLI: `fractional-isolator fit data.csv --out p.json` on a small synthesised CSV
/// writes JSON that reads back as Params (FMU names) and equals the truth; the report on
/// stdout is JSON; bad input exits non-zero with a clear message on stderr.
#[test]
fn cli_fit_writes_params_json_and_rejects_bad_input() {
    use std::process::Command;
    let exe = env!("CARGO_BIN_EXE_fractional-isolator");
    let dir = std::env::temp_dir().join(format!("fi_fit_cli_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let truth = Params { k1: 3.0e6, k2: 1.2e6, c1: 1.5e5, c2: 2.5e5, alpha1: 0.12, alpha2: 0.25, m: 0.3 };
    let m = Measurement::synthesize(&truth, &log_grid(0.1, 1000.0, 60).unwrap(), &[Which::K12, Which::K11]).unwrap();
    let csv = dir.join("spectrum.csv");
    std::fs::write(&csv, format!("# synthesised K12 + K11\n{}", m.to_csv())).unwrap();
    let out = dir.join("fitted.json");
    let o = Command::new(exe).arg("fit").arg(&csv).arg("--out").arg(&out).output().unwrap();
    assert!(o.status.success(), "stderr: {}", String::from_utf8_lossy(&o.stderr));
    let p: Params = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let e = errors(&p, &truth);
    eprintln!("CLI fit: worst error {:.2e}", e.iter().cloned().fold(0.0, f64::max));
    for (i, v) in e.iter().enumerate() {
        assert!(*v <= CLI_FIT_MAX.0, "CLI fit: {} off by {v:e}", Params::NAMES[i]);
    }
    // the parameter file has exactly the FMU parameter names
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let mut keys: Vec<&str> = v.as_object().unwrap().keys().map(|k| k.as_str()).collect();
    keys.sort();
    let mut names = Params::NAMES.to_vec();
    names.sort();
    assert_eq!(keys, names);
    let rep: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    eprintln!("CLI fit: rms residual {:.2e}", rep["rms_residual"].as_f64().unwrap());
    assert!(rep["rms_residual"].as_f64().unwrap() <= CLI_FIT_MAX.1);
    // element 1 of this bushing (c1 = 1.5e5 at alpha1 = 0.12 in series with the stiffer
    // k1) is weakly identified: with 60 lines and the assumed 1e-3 data error floor the
    // report flags c1 (and at most alpha1) by its standard error, and names the reason
    let und = rep["undetermined"].as_array().unwrap();
    eprintln!("CLI report undetermined: {und:?}; rel_std {}", rep["rel_std"]);
    for u in und {
        let n = u["name"].as_str().unwrap();
        assert!(n == "c1" || n == "alpha1", "{u}");
        assert!(u["reason"].as_str().unwrap().contains("standard error"), "{u}");
    }
    assert_eq!(rep["interchangeable_elements"], serde_json::Value::Bool(false));
    // the fitted file is accepted back as a parameter file
    let o = Command::new(exe).args(["spectrum", "--params"]).arg(&out).output().unwrap();
    assert!(o.status.success(), "spectrum --params fitted.json: {}", String::from_utf8_lossy(&o.stderr));

    let bad = [
        ("missing_column.csv", "f_hz,k12_mag\n1,2\n2,3\n", "k12_phase_deg"),
        ("non_numeric.csv", "f_hz,k12_mag,k12_phase_deg\n1,9.6e5,1.0\n2,abc,1.0\n", "line 3"),
        ("negative_f.csv", "f_hz,k12_mag,k12_phase_deg\n-1,9.6e5,1.0\n", "f > 0"),
    ];
    for (name, text, want) in bad {
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        let o = Command::new(exe).arg("fit").arg(&path).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        eprintln!("{name}: exit {:?}, stderr {err}", o.status.code());
        assert!(!o.status.success(), "{name} accepted");
        assert!(err.contains("error") && err.contains(want) && err.contains(name), "{name}: {err}");
    }
    let o = Command::new(exe).arg("fit").arg(dir.join("does_not_exist.csv")).output().unwrap();
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("cannot read"));
    std::fs::remove_dir_all(&dir).ok();
}

/// `linearised_std` against the independent numpy/mpmath values of
/// scripts/analysis_reference.py --fit-cr (tests/data/analysis_fit_cr.json).
#[test]
fn linearised_std_matches_independent_reference() {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/analysis_fit_cr.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let mut worst = 0.0f64;
    for c in v["cases"].as_array().unwrap() {
        let p: Params = serde_json::from_value(c["params"].clone()).unwrap();
        let n = c["lines"].as_u64().unwrap() as usize;
        let f = log_grid(0.1, 1000.0, n).unwrap();
        for (key, noise) in [("iid", NoiseModel::ComplexRelative), ("relphase", NoiseModel::RelativePhase { floor_rad: 1e-12 })] {
            let got = linearised_std(&p, &f, &[Which::K12, Which::K11], noise, 0.01).unwrap();
            for i in 0..7 {
                let want = c[key][i].as_f64().unwrap();
                eprintln!("{} {n} {key} {}: {:.5e} vs {:.5e}", c["case"], Params::NAMES[i], got[i], want);
                assert!(rel(got[i], want) <= LINEARISED_STD_MAX, "{} {n} {key} {}: {} vs {}", c["case"], Params::NAMES[i], got[i], want);
                worst = worst.max(rel(got[i], want));
            }
        }
    }
    eprintln!("linearised_std vs the independent reference: worst rel. difference {worst:.2e}");
}
