//! Special functions for the exact reference (docs/model.md, "Four reference values"): Gamma, the complex phi1 function, Kummer's 1F1(1; b; z) for complex z
//! (equivalently the Mittag-Leffler function E_{1,b}(z) = 1F1(1; b; z)/Gamma(b)), and
//! Gauss–Legendre nodes.
//!
//! 1F1(1; b; z) is evaluated by one of four forms, chosen so that no form sums terms much
//! larger than its result:
//! * |z| small: the power series `sum z^n/(b)_n` (Re z >= 0) or the Kummer-transformed series
//!   `e^z sum (b-1)/(b-1+n) (-z)^n/n!` (Re z < 0, DLMF 13.2.39 with a = 1);
//! * |z| large: the exact split `1F1(1;b;z) = Gamma(b) z^(1-b) e^z + A(z)` (DLMF 13.7.2 with
//!   a = 1; the exponential series terminates) with the algebraic part
//!   `A(z) ~ -(b-1)/z sum_n (2-b)_n (-z)^(-n)` truncated at its smallest term;
//! * in between: the same split with `A(z) = (1-b) e^z z^(1-b) Gamma(b-1, z)` from the
//!   Legendre continued fraction of the upper incomplete gamma function (DLMF 8.9.2,
//!   modified Lentz), or, close to the negative real axis where that fraction converges
//!   slowly, the Kummer-transformed series (whose terms there all have one sign).

use crate::error::Error;
use crate::tolerances::{
    GAUSS_LEGENDRE_NEWTON_TOL, HYP1F1_ASYMPTOTIC_RADIUS as ASYMPTOTIC_RADIUS, HYP1F1_CF_REL_TOL, HYP1F1_KUMMER_LOSS as KUMMER_LOSS,
    HYP1F1_MAX_CF_ITER as MAX_CF_ITER, HYP1F1_MAX_TERMS as MAX_TERMS, HYP1F1_SERIES_RADIUS as SERIES_RADIUS, HYP1F1_SERIES_REL_TOL,
    PHI1_TAYLOR_RADIUS,
};
use num_complex::Complex64;
use std::f64::consts::PI;
use crate::elementary::{cos, exp, exp_m1, ln, norm, powf, sin};

/// Modified Lentz: a denominator smaller than this is replaced by it (Press et al. 5.2;
/// part of the algorithm, not a tolerance).
const LENTZ_TINY: f64 = 1e-300;

const LANCZOS_G: f64 = 7.0;
const LANCZOS: [f64; 9] = [
    0.999_999_999_999_809_9,
    676.520_368_121_885_1,
    -1_259.139_216_722_402_8,
    771.323_428_777_653_1,
    -176.615_029_162_140_6,
    12.507_343_278_686_905,
    -0.138_571_095_265_720_12,
    9.984_369_578_019_572e-6,
    1.505_632_735_149_311_6e-7,
];

/// Gamma function of a real argument (Lanczos approximation, g = 7, 9 terms, with the
/// reflection formula `Gamma(x) Gamma(1-x) = pi / sin(pi x)` for x < 1/2); relative error
/// ~1e-15. Poles (x = 0, -1, -2, ...) give an infinite or NaN value.
pub fn gamma(x: f64) -> f64 {
    if x < 0.5 {
        return PI / (sin(PI * x) * gamma(1.0 - x));
    }
    let x = x - 1.0;
    let a = lanczos_sum(x);
    let t = x + LANCZOS_G + 0.5;
    let half = powf(t, 0.5 * (x + 0.5));
    (2.0 * PI).sqrt() * half * (half * exp(-t)) * a
}

/// The Lanczos series `A_g(x) = c_0 + sum_{i>=1} c_i / (x + i)` of
/// `Gamma(x + 1) = sqrt(2 pi) (x + g + 1/2)^(x + 1/2) e^{-(x + g + 1/2)} A_g(x)`.
fn lanczos_sum(x: f64) -> f64 {
    let mut a = LANCZOS[0];
    for (i, c) in LANCZOS.iter().enumerate().skip(1) {
        a += c / (x + i as f64);
    }
    a
}

/// `ln Gamma(x)` for x > 0 (same Lanczos sum as [`gamma`]; no overflow for large x).
pub fn ln_gamma(x: f64) -> f64 {
    if x < 0.5 {
        return ln(PI / sin(PI * x)) - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let t = x + LANCZOS_G + 0.5;
    0.5 * ln(2.0 * PI) + (x + 0.5) * ln(t) - t + ln(lanczos_sum(x))
}

/// `e^z - 1` for complex z without cancellation near z = 0:
/// `Re = expm1(x) cos y - 2 sin^2(y/2)`, `Im = e^x sin y` (z = x + i y).
pub fn expm1(z: Complex64) -> Complex64 {
    let (x, y) = (z.re, z.im);
    let s = sin(0.5 * y);
    Complex64::new(exp_m1(x) * cos(y) - 2.0 * s * s, exp(x) * sin(y))
}

/// `phi1(z) = (e^z - 1)/z`, `phi1(0) = 1` (the exponential-integrator function), accurate to
/// a few ulps relative to |phi1| for every z (Taylor series for |z| < PHI1_TAYLOR_RADIUS, [`expm1`] else).
pub fn phi1(z: Complex64) -> Complex64 {
    if norm(z) < PHI1_TAYLOR_RADIUS {
        return Complex64::new(1.0, 0.0) + z * (0.5 + z / 6.0);
    }
    expm1(z) / z
}

/// Kummer's confluent hypergeometric function `1F1(1; b; z) = sum_n z^n/(b)_n` for real
/// b > 0 and complex z (DLMF 13.2.2), relative error ~1e-14 away from its zeros (see the
/// module doc for the four forms). `E_{1,b}(z) = 1F1(1;b;z)/Gamma(b)`.
/// Errors: b <= 0 or non-finite b, z -> `Error::Input`. A result that overflows (Re z > ~709)
/// is returned as non-finite.
pub fn hyp1f1_1(b: f64, z: Complex64) -> Result<Complex64, Error> {
    if !(b.is_finite() && b > 0.0) {
        return Err(Error::Input { name: "b", value: b, allowed: "finite b > 0 in 1F1(1; b; z)" });
    }
    if !(z.re.is_finite() && z.im.is_finite()) {
        let v = if z.re.is_finite() { z.im } else { z.re };
        return Err(Error::Input { name: "z", value: v, allowed: "finite z in 1F1(1; b; z)" });
    }
    let r = norm(z);
    let near_negative_axis = z.re < 0.0 && z.im * z.im <= 2.0 * KUMMER_LOSS * (-z.re);
    Ok(if r <= SERIES_RADIUS {
        if z.re >= 0.0 { power_series(b, z) } else { kummer_series(b, z) }
    } else if r >= ASYMPTOTIC_RADIUS + 2.0 * b {
        exponential_part(b, z) + algebraic_part_asymptotic(b, z)
    } else if near_negative_axis {
        kummer_series(b, z)
    } else {
        exponential_part(b, z) + algebraic_part_cf(b, z)
    })
}

/// Power series `sum_n z^n/(b)_n` (DLMF 13.2.2), summed until past the largest term.
fn power_series(b: f64, z: Complex64) -> Complex64 {
    let mut term = Complex64::new(1.0, 0.0);
    let mut sum = term;
    for n in 0..MAX_TERMS {
        term = term * z / (b + n as f64);
        sum += term;
        if norm(term) <= HYP1F1_SERIES_REL_TOL * norm(sum) && (n as f64) > norm(z) {
            break;
        }
    }
    sum
}

/// Kummer-transformed series `e^z 1F1(b-1; b; -z) = e^z sum_n (b-1)/(b-1+n) (-z)^n/n!`
/// (DLMF 13.2.39 with a = 1; the n = 0 coefficient is 1).
fn kummer_series(b: f64, z: Complex64) -> Complex64 {
    let w = -z;
    let mut u = Complex64::new(1.0, 0.0);
    let mut tail = Complex64::new(0.0, 0.0);
    for n in 1..MAX_TERMS {
        u = u * w / n as f64;
        let term = u / (b - 1.0 + n as f64);
        tail += term;
        if norm(term) <= HYP1F1_SERIES_REL_TOL * norm(tail) && (n as f64) > norm(w) {
            break;
        }
    }
    exp(z) * (1.0 + (b - 1.0) * tail)
}

/// `Gamma(b) z^(1-b) e^z` on the principal branch: the exponential part of 1F1(1; b; z).
fn exponential_part(b: f64, z: Complex64) -> Complex64 {
    if b == 1.0 {
        return exp(z);
    }
    gamma(b) * exp(ln(z) * (1.0 - b) + z)
}

/// Asymptotic algebraic part `-(b-1)/z sum_n (2-b)_n (-z)^(-n)` (DLMF 13.7.2, a = 1),
/// truncated before its terms start to grow.
fn algebraic_part_asymptotic(b: f64, z: Complex64) -> Complex64 {
    let mut term = Complex64::new(1.0, 0.0);
    let mut sum = term;
    let mut last = 1.0;
    for n in 0..MAX_TERMS {
        let next = term * (2.0 - b + n as f64) / (-z);
        let size = norm(next);
        if size >= last {
            break;
        }
        term = next;
        sum += term;
        last = size;
        if size <= HYP1F1_SERIES_REL_TOL * norm(sum) {
            break;
        }
    }
    -(b - 1.0) / z * sum
}

/// Algebraic part `(1-b) e^z z^(1-b) Gamma(b-1, z)` by the even contraction of Legendre's
/// continued fraction for the upper incomplete gamma function (DLMF 8.9.2), modified Lentz.
fn algebraic_part_cf(b: f64, z: Complex64) -> Complex64 {
    if b == 1.0 {
        return Complex64::new(0.0, 0.0);
    }
    let s = b - 1.0;
    let tiny = Complex64::new(LENTZ_TINY, 0.0);
    let mut bb = z + 1.0 - s;
    let mut c = Complex64::new(1.0 / LENTZ_TINY, 0.0);
    let mut d = Complex64::new(1.0, 0.0) / bb;
    let mut h = d;
    for i in 1..MAX_CF_ITER {
        let an = -(i as f64) * (i as f64 - s);
        bb += 2.0;
        d = an * d + bb;
        if norm(d) < LENTZ_TINY {
            d = tiny;
        }
        c = bb + an / c;
        if norm(c) < LENTZ_TINY {
            c = tiny;
        }
        d = Complex64::new(1.0, 0.0) / d;
        let del = d * c;
        h *= del;
        if norm(del - 1.0) < HYP1F1_CF_REL_TOL {
            break;
        }
    }
    (1.0 - b) * h
}

/// Nodes and weights of the n-point Gauss–Legendre rule on [-1, 1] (Newton's method on
/// the Legendre polynomial from the Tricomi initial guesses), n >= 1.
pub fn gauss_legendre(n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut x = vec![0.0; n];
    let mut w = vec![0.0; n];
    let nf = n as f64;
    for i in 0..n.div_ceil(2) {
        let mut r = cos(PI * (i as f64 + 0.75) / (nf + 0.5));
        let mut dp = 1.0;
        for _ in 0..100 {
            let (p, d) = legendre_and_derivative(n, r);
            dp = d;
            let dr = p / d;
            r -= dr;
            if dr.abs() < GAUSS_LEGENDRE_NEWTON_TOL {
                break;
            }
        }
        let (_, d) = legendre_and_derivative(n, r);
        dp = if d.is_finite() { d } else { dp };
        x[i] = -r;
        x[n - 1 - i] = r;
        let wi = 2.0 / ((1.0 - r * r) * dp * dp);
        w[i] = wi;
        w[n - 1 - i] = wi;
    }
    (x, w)
}

/// `(P_n(x), P_n'(x))` by the three-term recurrence.
fn legendre_and_derivative(n: usize, x: f64) -> (f64, f64) {
    let (mut p0, mut p1) = (1.0, x);
    if n == 0 {
        return (1.0, 0.0);
    }
    for k in 2..=n {
        let kf = k as f64;
        let p2 = ((2.0 * kf - 1.0) * x * p1 - (kf - 1.0) * p0) / kf;
        p0 = p1;
        p1 = p2;
    }
    let nf = n as f64;
    (p1, nf * (x * p1 - p0) / (x * x - 1.0))
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn closed_forms() {
        // b = 1: e^z; b = 2: (e^z - 1)/z
        let mut worst = (0.0f64, 0.0f64);
        for &(re, im) in &[(0.3, 0.1), (-3.0, 4.0), (20.0, -30.0), (-60.0, 1.0), (-7.0, 0.0), (2.0, 80.0)] {
            let z = Complex64::new(re, im);
            let e = hyp1f1_1(1.0, z).unwrap();
            let f = hyp1f1_1(2.0, z).unwrap();
            worst.0 = worst.0.max(norm(e - exp(z)) / norm(exp(z)));
            worst.1 = worst.1.max(norm(f - phi1(z)) / norm(phi1(z)));
        }
        eprintln!("1F1(1; 1; z) vs e^z {:.1e}, 1F1(1; 2; z) vs phi1 {:.1e}", worst.0, worst.1);
        assert!(worst.0 <= 1e-14 && worst.1 <= 1e-14, "{worst:?}"); // measured 0 and 1.4e-15
    }
    #[test]
    fn bad_b_is_an_error() {
        assert!(hyp1f1_1(0.0, Complex64::new(1.0, 0.0)).is_err());
        assert!(hyp1f1_1(0.5, Complex64::new(f64::NAN, 0.0)).is_err());
    }
    #[test]
    fn gauss_legendre_integrates_polynomials() {
        let (x, w) = gauss_legendre(12);
        let s: f64 = x.iter().zip(&w).map(|(x, w)| w * x.powi(22)).sum();
        eprintln!("Gauss-Legendre 12 points, x^22: {:.1e}", (s - 2.0 / 23.0).abs());
        assert!((s - 2.0 / 23.0).abs() < 1e-16); // measured 1.4e-17
    }
}
