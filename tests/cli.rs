//! The `fractional-isolator` command line as a user meets it: exit codes, messages,
//! output that ends quietly in a closed pipe, the spectrum -> fit round trip, parameter
//! files shared with the FMU, results that are not numbers refused.
//!
//! Expected values come from the bushing's parameters themselves (the round trips) or
//! from closed forms written here (the high-frequency limit of K11), never from the code
//! under test.

use std::io::{BufRead, BufReader, Write};
use std::path::PathBuf;
use std::process::{Command, Output, Stdio};

const BIN: &str = env!("CARGO_BIN_EXE_fractional-isolator");

fn run(args: &[&str]) -> Output {
    Command::new(BIN).args(args).stdin(Stdio::null()).output().expect("run fractional-isolator")
}

fn code(o: &Output) -> i32 {
    o.status.code().expect("exited (not killed by a signal)")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// A fresh scratch directory for one test.
fn scratch(name: &str) -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("cli-{name}"));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn write(path: &PathBuf, text: &str) -> String {
    std::fs::write(path, text).unwrap();
    path.to_str().unwrap().to_string()
}

fn json(o: &Output) -> serde_json::Value {
    serde_json::from_slice(&o.stdout).unwrap_or_else(|e| panic!("stdout is not JSON ({e}): {}", stdout(o)))
}

/// Refused with exit code 2 and an `error:` message containing every `want`.
fn assert_refused(o: &Output, want: &[&str]) {
    let e = stderr(o);
    assert_eq!(code(o), 2, "exit code; stderr: {e}");
    assert!(e.starts_with("error: "), "{e}");
    for w in want {
        assert!(e.contains(w), "stderr lacks {w:?}: {e}");
    }
}

#[test]
fn closed_pipe_ends_quietly_with_exit_code_0() {
    let mut child = Command::new(BIN).args(["spectrum", "--n", "1000000"]).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
    let mut first = String::new();
    BufReader::new(child.stdout.take().unwrap()).read_line(&mut first).unwrap();
    assert!(first.starts_with("f_hz,"), "{first}");
    // the reader is dropped here: the pipe is closed while the writer has 1e6 lines to go
    let o = child.wait_with_output().unwrap();
    assert_eq!(code(&o), 0, "stderr: {}", stderr(&o));
    assert_eq!(stderr(&o), "", "a closed pipe must end quietly");
}

#[test]
fn write_error_is_a_message_and_exit_code_1() {
    let full = std::fs::OpenOptions::new().write(true).open("/dev/full").expect("/dev/full (Linux)");
    let o = Command::new(BIN).args(["spectrum", "--n", "2000"]).stdout(full).stderr(Stdio::piped()).output().unwrap();
    let e = stderr(&o);
    assert_eq!(code(&o), 1, "stderr: {e}");
    assert!(e.starts_with("error: cannot write the output:") && e.contains("No space left on device"), "{e}");
    assert!(!e.contains("panicked"), "{e}");
}

#[test]
fn spectrum_streams_every_line() {
    // 3e5 lines, every one complete (streamed, not built in memory first)
    let o = run(&["spectrum", "--n", "300000"]);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let text = stdout(&o);
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 300001);
    assert!(lines.iter().all(|l| l.split(',').count() == 7));
    assert!(lines[1].starts_with("1e-1,") && lines[300000].starts_with("1e3,"), "{} .. {}", lines[1], lines[300000]);
}

/// Fitted parameters against the truth: largest relative error over the seven.
fn worst_rel(fit: &serde_json::Value, truth: &[(&str, f64)]) -> f64 {
    truth.iter().map(|(k, v)| (fit[*k].as_f64().unwrap() / v - 1.0).abs()).fold(0.0, f64::max)
}

const DEFAULT: [(&str, f64); 7] = [("m", 0.44), ("k1", 2.4e6), ("k2", 1.6e6), ("c1", 2.4e5), ("c2", 1.6e5), ("alpha1", 0.15), ("alpha2", 0.15)];
const ASYMMETRIC: [(&str, f64); 7] = [("m", 0.7), ("k1", 3.1e6), ("k2", 0.9e6), ("c1", 4.0e5), ("c2", 0.5e5), ("alpha1", 0.3), ("alpha2", 0.075)];

fn params_json(p: &[(&str, f64)]) -> String {
    let m: serde_json::Map<String, serde_json::Value> = p.iter().map(|(k, v)| (k.to_string(), serde_json::json!(v))).collect();
    serde_json::Value::Object(m).to_string()
}

#[test]
fn spectrum_for_fit_round_trips_through_fit() {
    let d = scratch("roundtrip");
    for (name, truth) in [("default", DEFAULT), ("asymmetric", ASYMMETRIC)] {
        let pf = write(&d.join(format!("{name}.json")), &params_json(&truth));
        let o = run(&["spectrum", "--for-fit", "--params", &pf]);
        assert_eq!(code(&o), 0, "{}", stderr(&o));
        assert!(stdout(&o).starts_with("f_hz,k12_mag,k12_phase_deg,k11_mag,k11_phase_deg,k22_mag,k22_phase_deg\n"));
        let csv = write(&d.join(format!("{name}.csv")), &stdout(&o));
        let out = d.join(format!("{name}-fitted.json"));
        let o = run(&["fit", &csv, "--out", out.to_str().unwrap()]);
        assert_eq!(code(&o), 0, "{name}: {}", stderr(&o));
        let r = json(&o);
        // measured 2e-14 (default) and 4e-14 (asymmetric)
        let e = worst_rel(&r["params"], &truth);
        eprintln!("{name}: round trip worst relative error {e:.2e}, rms {:.2e}", r["rms_residual"].as_f64().unwrap());
        assert!(e < 1e-11, "{name}: {e:e}");
        assert_eq!(r["undetermined"].as_array().unwrap().len(), 0, "{name}: {}", r["undetermined"]);
        assert_eq!(r["reaches_noise_level"], true);
        // the standard errors of an exact fit sit at its rounding level (measured <= 1e-13)
        let worst_std = r["rel_std"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).fold(0.0, f64::max);
        assert!(worst_std < 1e-10, "{name}: rel_std {}", r["rel_std"]);
        // --out holds the parameters, and the CLI reads them back
        let back: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
        assert!(worst_rel(&back, &truth) < 1e-11);
        assert_eq!(code(&run(&["poles", "--params", out.to_str().unwrap()])), 0);
    }
}

#[test]
fn fit_accepts_k11_alone_and_reports_k12_alone_in_plain_numbers() {
    let d = scratch("columns");
    let o = run(&["spectrum", "--for-fit"]);
    let text = stdout(&o);
    let pick = |cols: [usize; 3]| text.lines().map(|l| { let c: Vec<&str> = l.split(',').collect(); cols.map(|i| c[i]).join(",") + "\n" }).collect::<String>();
    // K11 alone determines all seven parameters
    let k11 = write(&d.join("k11.csv"), &pick([0, 3, 4]));
    let o = run(&["fit", &k11]);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    assert!(worst_rel(&json(&o)["params"], &DEFAULT) < 1e-10);
    // K12 alone: elements interchangeable, m undetermined; every reason readable (no
    // 150-digit fixed-point numbers)
    let k12 = write(&d.join("k12.csv"), &pick([0, 1, 2]));
    let o = run(&["fit", &k12]);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let r = json(&o);
    assert_eq!(r["interchangeable_elements"], true);
    let und = r["undetermined"].as_array().unwrap();
    assert!(und.iter().any(|u| u["name"] == "m"), "{und:?}");
    for u in und {
        let reason = u["reason"].as_str().unwrap();
        let longest_number = reason.split(|c: char| !(c.is_ascii_digit() || c == '.')).map(str::len).max().unwrap_or(0);
        assert!(longest_number <= 12, "{reason}");
    }
}

/// splitmix64 of `i`, as a uniform number in (-0.5, 0.5): deterministic noise.
fn noise(i: u64) -> f64 {
    let mut z = i.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64 - 0.5
}

#[test]
fn fit_says_when_it_does_not_reach_the_noise_level() {
    let d = scratch("misfit");
    // alpha = 0.999: the fit ends at rms ~1e-3 on noise-free data (measured 8.6e-4, lag-1
    // autocorrelation 0.97): exit code 3, the report written, the warning on stderr
    let pf = write(&d.join("a999.json"), r#"{"alpha1": 0.999, "alpha2": 0.999}"#);
    let o = run(&["spectrum", "--for-fit", "--params", &pf]);
    let csv = write(&d.join("a999.csv"), &stdout(&o));
    let o = run(&["fit", &csv]);
    let e = stderr(&o);
    assert_eq!(code(&o), 3, "{e}");
    assert!(e.starts_with("warning: the fit does not reach the data's noise level"), "{e}");
    let r = json(&o);
    assert_eq!(r["reaches_noise_level"], false);
    assert!(r["residual_autocorrelation"].as_f64().unwrap() > 0.9);
    // the right model on 1 % complex relative noise: residuals are noise, no warning
    let o = run(&["spectrum", "--for-fit"]);
    let mut noisy = String::new();
    for (j, l) in stdout(&o).lines().enumerate() {
        if j == 0 {
            noisy += "f_hz,k12_mag,k12_phase_deg,k11_mag,k11_phase_deg\n";
            continue;
        }
        let c: Vec<f64> = l.split(',').map(|v| v.parse().unwrap()).collect();
        let g = |k: u64| 0.02 * 3f64.sqrt() * noise(4 * j as u64 + k); // std 0.01
        noisy += &format!("{:e},{:e},{:e},{:e},{:e}\n", c[0], c[1] * (1.0 + g(0)), c[2] + g(1).to_degrees(), c[3] * (1.0 + g(2)), c[4] + g(3).to_degrees());
    }
    let csv = write(&d.join("noisy.csv"), &noisy);
    let o = run(&["fit", &csv]);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let r = json(&o);
    let rho = r["residual_autocorrelation"].as_f64().unwrap();
    eprintln!("1 % noise: rms {:.3e}, lag-1 autocorrelation {rho:.3}", r["rms_residual"].as_f64().unwrap());
    assert_eq!(r["reaches_noise_level"], true);
    assert!(rho.abs() < 0.25, "{rho}");
    assert!((r["rms_residual"].as_f64().unwrap() / 0.01 - 1.0).abs() < 0.2, "rms {} for 1 % noise", r["rms_residual"]);
}

#[test]
fn results_that_are_not_numbers_are_refused() {
    let d = scratch("nan");
    let c0 = write(&d.join("c0.json"), r#"{"c1": 0, "c2": 0}"#);
    assert_refused(&run(&["estimate", "--params", &c0]), &["c1 = c2 = 0", "no relaxation part"]);
    assert_refused(&run(&["steplike", "--params", &c0]), &["c1 = c2 = 0"]);
    assert_refused(&run(&["steplike", "--x", "0"]), &["X = 0", "nonzero"]);
    assert_refused(&run(&["spectrum", "--freqs", "1e200"]), &["1e200 Hz", "too high", "f <= 1e150 Hz"]);
    assert_refused(&run(&["spectrum", "--freqs", "nan"]), &["frequency NaN Hz"]);
}

#[test]
fn spectrum_at_very_high_frequency_is_its_limit() {
    // f -> inf: m s^2 dominates Z, so K11 -> P1 = k1 + c1 (i w)^alpha1 and K22 -> P2
    let o = run(&["spectrum", "--freqs", "1e100,1e80"]);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let (k1, k2, c1, c2, a, k0) = (2.4e6f64, 1.6e6f64, 2.4e5f64, 1.6e5f64, 0.15f64, 9.6e5f64);
    for l in stdout(&o).lines().skip(1) {
        let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
        let w = 2.0 * std::f64::consts::PI * v[0];
        let (re_rel, arg) = (w.powf(a), a * std::f64::consts::FRAC_PI_2);
        let p = |k: f64, c: f64| ((k + c * re_rel * arg.cos()).hypot(c * re_rel * arg.sin()) / k0, (c * re_rel * arg.sin()).atan2(k + c * re_rel * arg.cos()).to_degrees());
        let (n11, ph11) = p(k1, c1);
        let (n22, ph22) = p(k2, c2);
        assert!((v[1] / n11 - 1.0).abs() < 1e-12 && (v[2] - ph11).abs() < 1e-9, "{l}: K11 -> {n11}, {ph11}");
        assert!((v[5] / n22 - 1.0).abs() < 1e-12 && (v[6] - ph22).abs() < 1e-9, "{l}: K22 -> {n22}, {ph22}");
        assert!(v[3] > 0.0 && v[3] < 1e-100, "{l}: |K12| ~ P1 P2/(m w^2)");
    }
}

#[test]
fn negative_values_are_values() {
    // where negative means something: a step the other way
    let o = run(&["steplike", "--x", "-1e-3", "--n", "20", "--no-exact"]);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let last: Vec<f64> = stdout(&o).lines().last().unwrap().split(',').map(|x| x.parse().unwrap()).collect();
    assert!(last[1] < 0.0 && last[4] < 0.0, "x1 and F_hat negative: {last:?}");
    // where it does not: the message says why, not "unexpected argument"
    assert_refused(&run(&["spectrum", "--freqs", "-5"]), &["frequency -5 Hz", "f >= 0"]);
    assert_refused(&run(&["spectrum", "--freqs", "-5,10"]), &["frequency -5 Hz"]);
    assert_refused(&run(&["spectrum", "--f-lo", "-1"]), &["0 < f_lo"]);
    assert_refused(&run(&["steplike", "--tc", "-2e-3"]), &["T = -0.002", "T > 0"]);
    assert_refused(&run(&["estimate", "--impulse", "-1"]), &["t_end > 0"]);
}

#[test]
fn poles_use_one_name_for_the_residue() {
    let csv = stdout(&run(&["poles"]));
    let keys: Vec<&str> = csv.lines().skip(1).map(|l| l.split(',').next().unwrap()).collect();
    let j = json(&run(&["poles", "--format", "json"]));
    for k in &keys {
        assert!(j.get(*k).is_some(), "CSV quantity {k} is not a JSON key: {j}");
    }
    assert!(keys.contains(&"res_a") && keys.contains(&"res_b"), "{keys:?}");
}

#[test]
fn parameter_files_take_every_fmu_parameter_name() {
    let d = scratch("params");
    // the file fmpy's start_values take: physical parameters and solver settings
    let pf = write(&d.join("fmu.json"), r#"{"m": 0.5, "k1": 2.4e6, "k2": 1.6e6, "c1": 2.4e5, "c2": 1.6e5, "alpha1": 0.15, "alpha2": 0.15, "max_step": 1e-5, "horizon": 0.5, "memory": 1}"#);
    let o = run(&["poles", "--params", &pf, "--format", "json"]);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    // the mass of the file is used: b^2 ~ (k1 + k2)/m, so b(m = 0.5) ~ b(0.44) sqrt(0.44/0.5)
    let b = json(&o)["b"].as_f64().unwrap();
    let b0 = json(&run(&["poles", "--format", "json"]))["b"].as_f64().unwrap();
    assert!((b / (b0 * (0.44f64 / 0.5).sqrt()) - 1.0).abs() < 0.01, "{b} vs {b0}");
    // a partial file: the others are the default bushing's
    let part = write(&d.join("part.json"), r#"{"m": 0.5}"#);
    assert_eq!(json(&run(&["poles", "--params", &part, "--format", "json"]))["b"], json(&o)["b"]);
    // a name the FMU does not have: refused, the FMU's names listed
    let bad = write(&d.join("bad.json"), r#"{"mass": 0.5}"#);
    assert_refused(&run(&["poles", "--params", &bad]), &["unknown parameter \"mass\"", "m, k1, k2, c1, c2, alpha1, alpha2, max_step, horizon"]);
    let badv = write(&d.join("badv.json"), r#"{"k1": "stiff"}"#);
    assert_refused(&run(&["poles", "--params", &badv]), &["k1", "need a number"]);
    let range = write(&d.join("range.json"), r#"{"alpha1": 1.5}"#);
    assert_refused(&run(&["poles", "--params", &range]), &["alpha1 = 1.5", "out of range"]);
    assert_refused(&run(&["poles", "--params", "/nonexistent/p.json"]), &["cannot read parameter file /nonexistent/p.json"]);
}

#[test]
fn help_says_how_to_install_and_the_exit_codes() {
    let o = run(&["--help"]);
    assert_eq!(code(&o), 0);
    let h = stdout(&o);
    assert!(h.contains("cargo install --path ."), "{h}");
    assert!(h.contains("Exit codes: 0"), "{h}");
    let mut child = Command::new(BIN).arg("--version").stdout(Stdio::piped()).spawn().unwrap();
    let mut s = String::new();
    BufReader::new(child.stdout.take().unwrap()).read_line(&mut s).unwrap();
    assert!(child.wait().unwrap().success());
    assert!(s.starts_with("fractional-isolator "), "{s}");
    let _ = std::io::stderr().flush();
}
