//! The crate's transcendental functions come from one implementation on every platform
//! (`src/elementary.rs`, the pure-Rust `libm` crate), so the FMU's binaries for linux64,
//! win64, darwin64 and aarch64 give the same bits.
//!
//! Two guards: no file of `src/` calls a method of the standard library that goes to the
//! system's libm (`x.exp()`, `z.norm()`, ...; a new call would make the platforms drift
//! apart), and the module's functions agree with values computed by mpmath at 50 digits
//! (`scripts/elementary_reference.py` prints them; correctly rounded, so within 1 ulp).

use fractional_isolator::elementary::{atan2, cos, exp, exp_m1, hypot, ln, ln_1p, log10, norm, powf, powi, sin, tan};
use num_complex::Complex64;
use std::path::Path;

/// Methods of f64 / Complex64 that call the system libm.
const SYSTEM_LIBM: &[&str] = &[
    "exp", "exp2", "exp_m1", "ln", "ln_1p", "log2", "log10", "powf", "powc", "sin", "cos", "tan", "sin_cos",
    "asin", "acos", "atan", "atan2", "sinh", "cosh", "tanh", "asinh", "acosh", "atanh", "hypot", "cbrt", "norm", "arg",
    "to_polar", "gamma", "ln_gamma", "powi", "from_polar",
];

fn rust_files(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

#[test]
fn no_source_file_calls_the_system_libm() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = Vec::new();
    rust_files(&root.join("src"), &mut files);
    assert!(files.len() > 20, "found only {} files under src/", files.len());
    let mut found = Vec::new();
    for f in &files {
        if f.ends_with("elementary.rs") {
            continue;
        }
        let text = std::fs::read_to_string(f).unwrap();
        for (i, line) in text.lines().enumerate() {
            // a line may say why a call is not the system's (`// elementary-ok: ...`)
            if line.contains("// elementary-ok:") {
                continue;
            }
            let code = line.split("//").next().unwrap();
            for m in SYSTEM_LIBM {
                let method = format!(".{m}(");
                // `x.exp()`, and the type-qualified `f64::exp(..)`, `Complex64::from_polar(..)`
                let via_type = ["f64", "Complex64", "Complex"].iter().any(|t| code.contains(&format!("{t}::{m}(")));
                if code.contains(&method) || via_type {
                    found.push(format!("{}:{}: {}", f.strip_prefix(root).unwrap().display(), i + 1, line.trim()));
                }
            }
        }
    }
    assert!(found.is_empty(), "calls of the system libm (use crate::elementary instead):\n{}", found.join("\n"));
}

/// `|got - want| <= ulps * ulp(want)`.
fn close(name: &str, got: f64, want: f64, ulps: f64) {
    let ulp = f64::EPSILON * want.abs().max(f64::MIN_POSITIVE);
    assert!((got - want).abs() <= ulps * ulp, "{name}: {got:e} vs mpmath {want:e} ({} ulp)", (got - want).abs() / ulp);
}

#[test]
fn elementary_functions_match_mpmath() {
    // mpmath.mp.dps = 50; each value rounded to the nearest double (mpmath's float())
    close("exp(0.7)", exp(0.7), 2.0137527074704766, 1.0);
    close("exp(-30.25)", exp(-30.25), 7.287724095819692e-14, 1.0);
    close("exp_m1(1e-7)", exp_m1(1e-7), 1.0000000500000016e-07, 1.0);
    close("ln(3.5)", ln(3.5), 1.252762968495368, 1.0);
    close("ln_1p(1e-9)", ln_1p(1e-9), 9.999999995e-10, 1.0);
    close("log10(2e-5)", log10(2e-5), -4.698970004336019, 1.0);
    close("powf(1e-5, -0.15)", powf(1e-5, -0.15), 5.62341325190349, 1.0);
    close("powf(7.0, 0.85)", powf(7.0, 0.85), 5.227972976198237, 1.0);
    close("sin(2.5)", sin(2.5), 0.5984721441039565, 1.0);
    close("cos(2.5)", cos(2.5), -0.8011436155469337, 1.0);
    close("tan(0.3)", tan(0.3), 0.30933624960962325, 1.0);
    close("atan2(1, -2)", atan2(1.0, -2.0), 2.677945044588987, 1.0);
    close("hypot(3e200, 4e200)", hypot(3e200, 4e200), 5e200, 1.0);
    // complex: exp(0.3 + 2i), ln(-1 + 1i), |3 + 4i|
    let z = exp(Complex64::new(0.3, 2.0));
    close("Re exp(0.3+2i)", z.re, -0.5617394725580515, 2.0);
    close("Im exp(0.3+2i)", z.im, 1.2274231403068425, 2.0);
    let l = ln(Complex64::new(-1.0, 1.0));
    close("Re ln(-1+i)", l.re, 0.34657359027997264, 1.0);
    close("Im ln(-1+i)", l.im, 2.356194490192345, 1.0);
    close("|3+4i|", norm(Complex64::new(3.0, 4.0)), 5.0, 0.0);
}

#[test]
fn powi_is_compiler_rt_s_repeated_squaring() {
    // exact cases, and a case whose rounding shows the order of the products
    assert_eq!(powi(2.0, 10), 1024.0);
    assert_eq!(powi(2.0, -3), 0.125);
    assert_eq!(powi(-3.0, 3), -27.0);
    assert_eq!(powi(1.1, 0), 1.0);
    // __powidf2(1.1, 5): r = 1.1; a = 1.21; a = 1.4641; r = 1.1 * 1.4641 (in doubles)
    let (a1, a2, a4) = (1.1_f64, 1.1_f64 * 1.1, (1.1_f64 * 1.1) * (1.1 * 1.1));
    let _ = a2;
    assert_eq!(powi(1.1, 5).to_bits(), (a1 * a4).to_bits());
}
