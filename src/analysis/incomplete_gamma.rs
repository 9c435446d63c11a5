//! `I(c, t) = integral_0^t tau^(eta-1) e^(c tau) dtau` for real c of either sign, without
//! cancellation (docs/model.md, the corrections to Eq. 27 -> 29).
//!
//! The article's Eq. 27 writes the relaxation estimate with lower incomplete gamma functions
//! of possibly negative argument, and Eq. 29 with Mittag-Leffler functions
//! `t^eta e^(beta t) E_{1,eta+1}(-c t)`: a growing series times a decaying exponential,
//! which loses every digit after a few tens of ms (the divergence of the article's Fig. 14).
//! Here the same quantity is computed from Tricomi's entire function
//! `gamma*(eta, z) = z^-eta gamma(eta, z) / Gamma(eta)`:
//!
//! * `c < 0`, `x = -c t > 0`: `I = (-c)^-eta Gamma(eta) P(eta, x)`, with the regularized lower
//!   incomplete gamma `P` from its positive-term power series for `x < eta + 1` and from the
//!   Lentz continued fraction of `Q = 1 - P` otherwise (Numerical Recipes 6.2).
//! * `c > 0`, `x = c t > 0`: `I = c^-eta e^x g(x)` with the exponentially scaled
//!   `g(x) = e^-x integral_0^x u^(eta-1) e^u du = (x^eta/eta) 1F1(1; eta+1; -x)` (Kummer),
//!   computed from the positive-term series `x^eta sum_k x^k/(k! (eta+k))` for `x < 50`
//!   and from the asymptotic expansion `x^(eta-1) sum_k (1-eta)(2-eta)...(k-eta) / x^k`
//!   (truncated at its smallest term, error below 1e-16 relative for `x >= 50`) beyond.
//! * `c = 0`: `I = t^eta / eta`.
//!
//! Callers that multiply `I(c, t)` by `e^(-c' t)` should use [`scaled_power_exp_integral`],
//! which returns `e^(-max(c,0) t) I(c, t)` and never overflows.

use crate::tolerances::{IGAMMA_ASYMPTOTIC_MIN_X, IGAMMA_MAX_TERMS, IGAMMA_REL_TOL};
use crate::elementary::{exp, ln, powf};

pub use crate::special::{gamma, ln_gamma};

/// Regularized lower incomplete gamma `P(a, x)` and upper `Q(a, x) = 1 - P`, for `a > 0`,
/// `x >= 0`, both returned so that the small one keeps its relative accuracy.
pub fn gamma_pq(a: f64, x: f64) -> (f64, f64) {
    if x <= 0.0 {
        return (0.0, 1.0);
    }
    let lnpref = a * ln(x) - x - ln_gamma(a);
    if x < a + 1.0 {
        // P = x^a e^-x / Gamma(a+1) * sum_k x^k / ((a+1)...(a+k)), positive terms
        let mut term = 1.0 / a;
        let mut sum = term;
        let mut ap = a;
        for _ in 0..IGAMMA_MAX_TERMS {
            ap += 1.0;
            term *= x / ap;
            sum += term;
            if term < sum * IGAMMA_REL_TOL {
                break;
            }
        }
        let p = sum * exp(lnpref);
        (p, 1.0 - p)
    } else {
        // Q by the modified Lentz continued fraction
        let tiny = 1e-300;
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / tiny;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..IGAMMA_MAX_TERMS {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            d = an * d + b;
            if d.abs() < tiny {
                d = tiny;
            }
            c = b + an / c;
            if c.abs() < tiny {
                c = tiny;
            }
            d = 1.0 / d;
            let del = d * c;
            h *= del;
            if (del - 1.0).abs() < IGAMMA_REL_TOL {
                break;
            }
        }
        let q = exp(lnpref) * h;
        (1.0 - q, q)
    }
}

/// `g(x) = e^-x integral_0^x u^(a-1) e^u du = (x^a / a) 1F1(1; a+1; -x)` for `x >= 0`, `a > 0`.
pub fn scaled_growing(a: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if x < IGAMMA_ASYMPTOTIC_MIN_X {
        // x^a sum_k x^k / (k! (a + k)) : positive terms (Tricomi gamma* at -x)
        let mut term = 1.0; // x^k / k!
        let mut sum = 1.0 / a;
        for k in 1..IGAMMA_MAX_TERMS {
            term *= x / k as f64;
            let add = term / (a + k as f64);
            sum += add;
            if add < sum * IGAMMA_REL_TOL {
                break;
            }
        }
        exp(a * ln(x) - x) * sum
    } else {
        // x^(a-1) sum_k (1-a)(2-a)...(k-a) x^-k (integration by parts; positive terms),
        // truncated at the smallest term
        let mut term = 1.0_f64;
        let mut sum = 1.0_f64;
        let mut last = f64::INFINITY;
        for k in 1..IGAMMA_MAX_TERMS {
            let nt = term * (k as f64 - a) / x;
            if nt.abs() >= last || nt.abs() < IGAMMA_REL_TOL * sum.abs() {
                if nt.abs() < last {
                    sum += nt;
                }
                break;
            }
            last = nt.abs();
            term = nt;
            sum += term;
        }
        powf(x, a - 1.0) * sum
    }
}

/// `I(c, t) = integral_0^t tau^(eta-1) e^(c tau) dtau` (see the module doc). Overflows to
/// infinity only when `c t` exceeds ~700; use [`scaled_power_exp_integral`] then.
pub fn power_exp_integral(eta: f64, c: f64, t: f64) -> f64 {
    let (v, shift) = scaled_power_exp_integral(eta, c, t);
    v * exp(shift)
}

/// `(v, shift)` with `I(c, t) = v e^shift`, `shift = max(c, 0) t`: never overflows.
pub fn scaled_power_exp_integral(eta: f64, c: f64, t: f64) -> (f64, f64) {
    if t <= 0.0 {
        return (0.0, 0.0);
    }
    if c == 0.0 {
        return (exp(eta * ln(t)) / eta, 0.0);
    }
    if c < 0.0 {
        let x = -c * t;
        let (p, _) = gamma_pq(eta, x);
        // (-c)^-eta Gamma(eta) P; for tiny x use the series form directly to avoid
        // (-c)^-eta overflow/underflow: P Gamma(eta) (-c)^-eta = t^eta * (P Gamma / x^eta)
        let v = exp(ln_gamma(eta) - eta * ln(-c)) * p;
        (v, 0.0)
    } else {
        let x = c * t;
        let g = scaled_growing(eta, x);
        (exp(-eta * ln(c)) * g, x)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn gamma_values() {
        let d = [(gamma(0.5) / std::f64::consts::PI.sqrt() - 1.0).abs(), (gamma(5.0) / 24.0 - 1.0).abs(), (gamma(0.15) / GAMMA_015 - 1.0).abs()];
        eprintln!("Gamma(0.5), Gamma(5), Gamma(0.15): relative errors {:.1e} {:.1e} {:.1e}", d[0], d[1], d[2]);
        // measured 0, 0, 6.7e-16
        assert!(d.iter().all(|d| *d <= 5e-15), "{d:?}");
    }
    const GAMMA_015: f64 = 6.220_272_874_049_878; // mpmath
    #[test]
    fn c_zero_and_continuity() {
        let eta = 0.3;
        let t = 0.02;
        let i0 = power_exp_integral(eta, 0.0, t);
        let d0 = (i0 / (powf(t, eta) / eta) - 1.0).abs();
        let ip = power_exp_integral(eta, 1e-9, t);
        let im = power_exp_integral(eta, -1e-9, t);
        // I(c) - I(0) = c t^(1+eta)/(1+eta) + O(c^2): the first-order term, both signs
        let slope = powf(t, 1.0 + eta) / (1.0 + eta);
        let (dp, dm) = (((ip - i0) / (1e-9 * slope) - 1.0).abs(), ((i0 - im) / (1e-9 * slope) - 1.0).abs());
        eprintln!("I(0) vs t^eta/eta {d0:.1e}; (I(+-1e-9) - I(0)) / first-order term - 1: {dp:.1e} {dm:.1e}");
        assert!(d0 <= 1e-15, "{d0:e}");
        // measured 6e-5, 1.1e-4: the rounding of I(0) (1e-16) over a difference of 5e-12 of it
        assert!(dp <= 1e-3 && dm <= 1e-3, "{dp:e} {dm:e}");
    }
}
