//! Response of the cross-point force `F2 = K12 x1` (x2 = 0) to the step-like input
//! `x1(t) = X (1 - e^{-t/T})` (article Eq. 20-29, Fig. 12-14).
//!
//! * Vibratory part, Eq. 22-a/24 in complex form (equal to Eq. 24-a, with no phase
//!   bookkeeping): `F_v(t) = 2 X Re{ R [ (e^{lambda t} - 1)/lambda
//!   - (e^{lambda t} - e^{-t/T})/(lambda + 1/T) ] }`, every exponential decaying; the
//!   differences are taken with `expm1` when their arguments are small.
//! * Relaxation estimate, Eq. 25/27 evaluated without the Eq. 29 cancellation:
//!   `F_r_hat(t) = h20 X / Gamma(eta) [ I(beta, t) - e^{-t/T} I(beta + 1/T, t) ]` with
//!   `I(c, t) = int_0^t tau^(eta-1) e^(c tau) dtau` from
//!   [`super::incomplete_gamma::scaled_power_exp_integral`]; the product
//!   `e^{-t/T} I(beta+1/T, t)` is formed as `v e^{shift - t/T}`, so nothing overflows and
//!   nothing cancels for large t. For `t << T` the bracket is a difference of two nearly
//!   equal numbers `~ t^eta/eta`; the relative error there is about `1e-16 (eta+1) T/t`,
//!   negligible against `k0 X`.
//! * Zeroth-order response `k0 x(t)`.
//! * [`relaxation_eq29_naive`]: Eq. 29 as printed (Mittag-Leffler power series in f64), kept
//!   only to show the article's Fig. 14 divergence.

use super::incomplete_gamma::{ln_gamma, scaled_power_exp_integral};
use super::relaxation_estimate::RelaxationEstimate;
use super::AnalysisError;
use num_complex::Complex64;
use serde::{Deserialize, Serialize};
use crate::elementary::{exp, exp_m1, norm, powf, sin, sin_cos};

/// The step-like input of Eq. 20.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StepLike {
    /// step height X [m]
    pub x: f64,
    /// time constant T [s]
    pub t_const: f64,
}

impl StepLike {
    /// Errors unless X is finite and nonzero and T finite and > 0 (X = 0 has the zero
    /// response, and the errors, relative to k0 X, are undefined).
    pub fn new(x: f64, t_const: f64) -> Result<StepLike, AnalysisError> {
        if !x.is_finite() || x == 0.0 {
            return Err(AnalysisError::BadArgument(format!("step height X = {x}: need a finite, nonzero value [m] (X = 0 gives the zero response; errors are relative to k0 X)")));
        }
        if !(t_const.is_finite() && t_const > 0.0) {
            return Err(AnalysisError::BadArgument(format!("time constant T = {t_const}: need finite T > 0 [s]")));
        }
        Ok(StepLike { x, t_const })
    }
    /// `x(t) = X (1 - e^{-t/T})` for t >= 0, 0 before.
    pub fn value(&self, t: f64) -> f64 {
        if t <= 0.0 { 0.0 } else { -self.x * exp_m1(-t / self.t_const) }
    }
}

/// `e^z - 1` without cancellation for small |z|.
fn cexpm1(z: Complex64) -> Complex64 {
    let (s, c) = sin_cos(z.im);
    let half = sin(0.5 * z.im);
    let em1 = exp_m1(z.re);
    // e^re (cos + i sin) - 1 = em1 cos + (cos - 1) + i e^re sin
    Complex64::new(em1 * c - 2.0 * half * half, (em1 + 1.0) * s)
}

/// Vibratory response `F_v(t)` (Eq. 24), t >= 0.
pub fn vibratory(est: &RelaxationEstimate, input: &StepLike, t: f64) -> f64 {
    if t <= 0.0 {
        return 0.0;
    }
    let lam = est.lambda;
    let rt = 1.0 / input.t_const;
    let first = cexpm1(lam * t) / lam;
    let mu = lam + rt; // lambda + 1/T, never zero (Im lambda > 0)
    let second = if norm(mu * t) < 1.0 {
        exp(-t * rt) * cexpm1(mu * t) / mu
    } else {
        (exp(lam * t) - exp(-t * rt)) / mu
    };
    2.0 * input.x * (est.residue * (first - second)).re
}

/// Relaxation estimate `F_r_hat(t)` (Eq. 25/27, evaluated stably), t >= 0.
pub fn relaxation(est: &RelaxationEstimate, input: &StepLike, t: f64) -> f64 {
    if t <= 0.0 {
        return 0.0;
    }
    let eta = est.eta;
    let rt = 1.0 / input.t_const;
    let (i1, s1) = scaled_power_exp_integral(eta, est.beta, t); // s1 = 0 (beta < 0)
    let (i2, s2) = scaled_power_exp_integral(eta, est.beta + rt, t);
    let bracket = i1 * exp(s1) - i2 * exp(s2 - t * rt);
    est.h20 * input.x * bracket / exp(ln_gamma(eta))
}

/// Eq. 29 as printed, `h20 X t^eta e^{beta t} [E_{1,eta+1}(-beta t) - E_{1,eta+1}(-(beta+1/T) t)]`
/// with the Mittag-Leffler functions summed as power series in f64 (Eq. 28-b). Diverges for
/// large t: for illustration only (Fig. 14).
pub fn relaxation_eq29_naive(est: &RelaxationEstimate, input: &StepLike, t: f64) -> f64 {
    if t <= 0.0 {
        return 0.0;
    }
    let ml = |z: f64| {
        // E_{1,b}(z) = sum_j z^j / Gamma(j + b), b = eta + 1
        let mut sum = 0.0;
        let mut term = 1.0 / exp(ln_gamma(est.eta + 1.0));
        for j in 0..500 {
            sum += term;
            term *= z / (est.eta + 1.0 + j as f64);
            if term.abs() < 1e-17 * sum.abs() && j > (z.abs() as usize) {
                break;
            }
        }
        sum
    };
    let z1 = -est.beta * t;
    let z2 = -(est.beta + 1.0 / input.t_const) * t;
    est.h20 * input.x * powf(t, est.eta) * exp(est.beta * t) * (ml(z1) - ml(z2))
}

/// One sample of the step-like response.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StepSample {
    /// time [s]
    pub t: f64,
    /// input x1(t) [m]
    pub x1: f64,
    /// vibratory response F_v (Eq. 24) [N]
    pub f_v: f64,
    /// relaxation estimate F_r_hat (Eq. 27, stable) [N]
    pub f_r: f64,
    /// F_hat = F_v + F_r_hat [N]
    pub f_hat: f64,
    /// zeroth-order response k0 x1 [N]
    pub k0x: f64,
}

/// The estimate at the times `ts` (each finite and >= 0).
pub fn step_response(est: &RelaxationEstimate, input: &StepLike, ts: &[f64]) -> Result<Vec<StepSample>, AnalysisError> {
    ts.iter()
        .map(|&t| {
            if !(t.is_finite() && t >= 0.0) {
                return Err(AnalysisError::BadArgument(format!("time {t} s: need finite t >= 0")));
            }
            let f_v = vibratory(est, input, t);
            let f_r = relaxation(est, input, t);
            Ok(StepSample { t, x1: input.value(t), f_v, f_r, f_hat: f_v + f_r, k0x: est.k0 * input.value(t) })
        })
        .collect()
}

/// Linear time grid `0..=t_end` with `n` intervals.
pub fn time_grid(t_end: f64, n: usize) -> Result<Vec<f64>, AnalysisError> {
    if !(t_end.is_finite() && t_end > 0.0) || n == 0 {
        return Err(AnalysisError::BadArgument(format!("time grid 0..{t_end} s with {n} intervals: need finite t_end > 0, n >= 1")));
    }
    Ok((0..=n).map(|j| t_end * j as f64 / n as f64).collect())
}

/// Exact F1, F2 [N] for the step-like x1 (x2 = 0) from the core library's reference
/// (`crate::reference::exact_responses`: residues + branch-cut integral, input folded in).
pub fn exact(p: &crate::params::Params, input: &StepLike, ts: &[f64]) -> Result<Vec<(f64, f64)>, AnalysisError> {
    use crate::reference::{exact_responses, Excitation};
    let x1 = Excitation::step_like(0.0, input.x, input.t_const);
    let x2 = Excitation::constant(0.0);
    let r = exact_responses(p, &x1, &x2, ts)?;
    Ok(r.iter().map(|r| (r.f1, r.f2)).collect())
}

/// `max_t |F_hat(t) - F2_exact(t)| / (k0 |X|)` over the samples: the estimate's maximum error.
pub fn max_error(samples: &[StepSample], exact_f2: &[f64], k0: f64, x: f64) -> f64 {
    samples.iter().zip(exact_f2).fold(0.0f64, |a, (s, e)| a.max((s.f_hat - e).abs())) / (k0 * x.abs())
}
