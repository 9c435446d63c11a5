//! The article's relaxation estimate (Sec. 6, Eq. 16-19), for the cross-point stiffness
//! `K = K12` (the article's choice).
//!
//! * Vibratory part (Eq. 12, Laplace transform of `h_v`):
//!   `K_v(s) = R/(s - lambda) + conj(R)/(s - conj(lambda))`, `R = res_k12` (Eq. 11-a, with
//!   the corrected denominator of model.md).
//! * Relaxation part (Eq. 16): `K_r = K - K_v`; `K_r(0) = k0 + 2 Re(R/lambda)` is real.
//! * Estimate (Eq. 17): `K_r_hat(s) = h20 / (s - beta)^eta`, `h20 = (-beta)^eta Re K_r(0)`
//!   (Eq. 17-b), `beta < 0`, `eta > 0`. `beta, eta` minimise
//!   `sum_j (ln|K_r_hat(i w_j)| - ln|K_r(i w_j)|)^2` over a log-spaced band (default
//!   0.1..1000 Hz, 200 points): the magnitude fit of the article's Fig. 9.
//! * Error (Eq. 18): `epsilon = (1/(N k0^2)) sum_j |K_hat(i w_j) - K(i w_j)|^2`,
//!   `K_hat = K_v + K_r_hat`, over a stated log grid (default the same band).
//! * Impulse responses: `h_v(t) = 2 Re(R e^{lambda t})` (Eq. 12/13),
//!   `h_r_hat(t) = h20 t^(eta-1) e^(beta t) / Gamma(eta)` (Eq. 19), and the exact relaxation
//!   impulse response `h_r(t) = -(1/pi) int_0^inf Im K(l e^{i pi}) e^{-l t} dl` (Eq. 15 as
//!   corrected in model.md), by the exact reference's branch-cut quadrature.

use super::incomplete_gamma::ln_gamma;
use super::spectrum::log_grid;
use super::AnalysisError;
use crate::params::Params;
use crate::poles::Pole;
use crate::stiffness::cpow;
use crate::reference::k12_cut_impulse_responses;
use crate::tolerances::{ESTIMATE_FIT_PATIENCE, ESTIMATE_FIT_TOL};
use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
use nalgebra::{storage::Owned, DVector, Dyn, OMatrix, Vector2, U2};
use num_complex::Complex64;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;
use crate::elementary::{exp, ln, ln_1p, norm};

/// A log-spaced frequency band `f_lo..f_hi` [Hz] with `n` points.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Band {
    pub f_lo_hz: f64,
    pub f_hi_hz: f64,
    pub n: usize,
}

impl Band {
    /// 0.1..1000 Hz, 200 points (the article's Fig. 8-10 range).
    pub const DEFAULT: Band = Band { f_lo_hz: 0.1, f_hi_hz: 1000.0, n: 200 };
    /// The frequencies [Hz]; errors for a band that is not `0 < f_lo < f_hi`, `n >= 2`.
    pub fn frequencies(&self) -> Result<Vec<f64>, AnalysisError> {
        log_grid(self.f_lo_hz, self.f_hi_hz, self.n)
    }
}

/// Result of the relaxation estimate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RelaxationEstimate {
    /// estimation root beta < 0 [1/s]
    pub beta: f64,
    /// estimation exponent eta > 0
    pub eta: f64,
    /// h20 = (-beta)^eta Re K_r(0) (Eq. 17-b) [N/m s^-eta]
    pub h20: f64,
    /// K_r(0) = k0 + 2 Re(R/lambda) [N/m]
    pub kr0: f64,
    /// static stiffness k0 [N/m]
    pub k0: f64,
    /// residue of K12 at lambda, R = A + iB (Eq. 11-a)
    pub residue: Complex64,
    /// the quadrant-II pole lambda = a + ib
    pub lambda: Complex64,
    /// band over which |K_r| was fitted
    pub fit_band: Band,
    /// rms of ln|K_r_hat| - ln|K_r| over the fit band
    pub fit_rms_log_magnitude: f64,
    /// grid of Eq. 18
    pub error_grid: Band,
    /// mean-squared error of Eq. 18 (a fraction: 0.01 = 1 %)
    pub epsilon: f64,
}

/// Vibratory stiffness `K_v(s)` (Laplace transform of Eq. 12).
pub fn k_v(pole: &Pole, s: Complex64) -> Complex64 {
    let r = pole.res_k12;
    r / (s - pole.lambda) + r.conj() / (s - pole.lambda.conj())
}

/// Relaxation stiffness `K_r(s) = K12(s) - K_v(s)` (Eq. 16).
pub fn k_r(p: &Params, pole: &Pole, s: Complex64) -> Complex64 {
    p.stiffness(s).k12 - k_v(pole, s)
}

impl RelaxationEstimate {
    /// `K_r_hat(s) = h20/(s - beta)^eta` (Eq. 17-a).
    pub fn k_r_hat(&self, s: Complex64) -> Complex64 {
        self.h20 / cpow(s - self.beta, self.eta)
    }
    /// `K_hat(s) = K_v(s) + K_r_hat(s)`.
    pub fn k_hat(&self, s: Complex64) -> Complex64 {
        let r = self.residue;
        r / (s - self.lambda) + r.conj() / (s - self.lambda.conj()) + self.k_r_hat(s)
    }
    /// `h_v(t) = 2 Re(R e^{lambda t})` (Eq. 12), t >= 0.
    pub fn h_v(&self, t: f64) -> f64 {
        2.0 * (self.residue * exp(self.lambda * t)).re
    }
    /// `h_r_hat(t) = h20 t^(eta-1) e^(beta t) / Gamma(eta)` (Eq. 19), t > 0.
    pub fn h_r_hat(&self, t: f64) -> f64 {
        if t <= 0.0 {
            return f64::NAN;
        }
        self.h20.signum() * exp(ln(self.h20.abs()) + (self.eta - 1.0) * ln(t) + self.beta * t - ln_gamma(self.eta))
    }
}

/// Range of -beta [1/s] of the start grid (21 log-spaced values): the relaxation of a
/// bushing lies far inside it (the default one has -beta = 0.71 1/s).
const START_NEG_BETA: (f64, f64) = (1e-3, 1e7);
/// Values of eta of the start grid.
const START_ETA: [f64; 7] = [0.02, 0.05, 0.1, 0.2, 0.4, 0.8, 1.5];
/// Number of best grid points LM is started from.
const START_KEPT: usize = 6;

fn log_mag_residuals(kr0: f64, w: &[f64], ln_kr: &[f64], lb: f64, eta: f64, out: &mut [f64]) {
    let b = exp(lb); // -beta
    for j in 0..w.len() {
        let q = w[j] / b;
        out[j] = ln(kr0.abs()) - 0.5 * eta * ln_1p(q * q) - ln_kr[j];
    }
}

/// Fits beta, eta (Levenberg–Marquardt of the `levenberg-marquardt` crate on
/// `(ln(-beta), ln eta)` from the best of a coarse grid of starts) and evaluates epsilon. Errors: invalid parameters, no oscillatory pole,
/// bad bands, `K_r(0) = 0`.
pub fn estimate(p: &Params, fit_band: Band, error_grid: Band) -> Result<RelaxationEstimate, AnalysisError> {
    let pole = p.pole().map_err(crate::Error::from)?;
    let k0 = p.k0();
    let r = pole.res_k12;
    let kr0 = k0 + 2.0 * (r / pole.lambda).re;
    if kr0 == 0.0 || !kr0.is_finite() {
        return Err(AnalysisError::Numerical(format!("K_r(0) = {kr0}: no relaxation part to estimate")));
    }
    let f = fit_band.frequencies()?;
    let w: Vec<f64> = f.iter().map(|f| 2.0 * PI * f).collect();
    let ln_kr: Vec<f64> = w.iter().map(|&w| ln(norm(k_r(p, &pole, Complex64::new(0.0, w))))).collect();
    let n = w.len();
    let mut res = vec![0.0; n];
    let lm = LevenbergMarquardt::new().with_ftol(ESTIMATE_FIT_TOL).with_xtol(ESTIMATE_FIT_TOL).with_gtol(ESTIMATE_FIT_TOL).with_patience(ESTIMATE_FIT_PATIENCE);
    let cost = |lb: f64, eta: f64, res: &mut [f64]| {
        log_mag_residuals(kr0, &w, &ln_kr, lb, eta, res);
        res.iter().map(|r| r * r).sum::<f64>()
    };
    // coarse grid of starts (the same as scripts/analysis_reference.py's): -beta log-spaced
    // over START_NEG_BETA, eta from START_ETA; LM from the START_KEPT best of them
    let mut starts = Vec::new();
    let (lo, hi) = (ln(START_NEG_BETA.0), ln(START_NEG_BETA.1));
    for i in 0..=20 {
        let lb = lo + i as f64 * (hi - lo) / 20.0;
        for &eta in &START_ETA {
            starts.push((lb, eta, cost(lb, eta, &mut res)));
        }
    }
    starts.sort_by(|a, b| a.2.total_cmp(&b.2));
    let mut best = (starts[0].0, starts[0].1, f64::INFINITY);
    for &(lb0, eta0, _) in starts.iter().take(START_KEPT) {
        let problem = MagnitudeFit { kr0, w: &w, ln_kr: &ln_kr, theta: Vector2::new(lb0, ln(eta0)) };
        let (fitted, _) = lm.minimize(problem);
        let (lb, eta) = (fitted.theta[0], exp(fitted.theta[1]));
        let c = cost(lb, eta, &mut res);
        if c < best.2 {
            best = (lb, eta, c);
        }
    }
    let (lb, eta, c) = best;
    let beta = -exp(lb);
    let h20 = exp(lb * eta) * kr0;
    let mut est = RelaxationEstimate {
        beta,
        eta,
        h20,
        kr0,
        k0,
        residue: r,
        lambda: pole.lambda,
        fit_band,
        fit_rms_log_magnitude: (c / n as f64).sqrt(),
        error_grid,
        epsilon: f64::NAN,
    };
    est.epsilon = epsilon(p, &est, error_grid)?;
    Ok(est)
}

/// Eq. 18: `epsilon = (1/(N k0^2)) sum_j |K_hat(i w_j) - K12(i w_j)|^2` over `grid`.
pub fn epsilon(p: &Params, est: &RelaxationEstimate, grid: Band) -> Result<f64, AnalysisError> {
    let f = grid.frequencies()?;
    let k0 = p.k0();
    let s: f64 = f
        .iter()
        .map(|&f| {
            let s = Complex64::new(0.0, 2.0 * PI * f);
            (est.k_hat(s) - p.stiffness(s).k12).norm_sqr()
        })
        .sum();
    Ok(s / (f.len() as f64 * k0 * k0))
}

/// The magnitude fit of Eq. 17 as a least-squares problem for the `levenberg-marquardt`
/// crate, in `theta = (ln(-beta), ln eta)` (so that beta < 0 and eta > 0 hold everywhere),
/// residuals `r_j = ln|K_r(0)| - (eta/2) ln(1 + (w_j/(-beta))^2) - ln|K_r(i w_j)|` and their
/// analytic Jacobian: with `q_j = w_j/(-beta)`,
/// `dr_j/d ln(-beta) = eta q_j^2/(1 + q_j^2)`, `dr_j/d ln eta = -(eta/2) ln(1 + q_j^2)`.
struct MagnitudeFit<'a> {
    kr0: f64,
    w: &'a [f64],
    ln_kr: &'a [f64],
    theta: Vector2<f64>,
}

impl MagnitudeFit<'_> {
    fn residuals_at(&self, lb: f64, eta: f64, out: &mut [f64]) {
        log_mag_residuals(self.kr0, self.w, self.ln_kr, lb, eta, out)
    }
}

impl LeastSquaresProblem<f64, Dyn, U2> for MagnitudeFit<'_> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, U2>;
    type ParameterStorage = Owned<f64, U2>;
    fn set_params(&mut self, x: &Vector2<f64>) {
        self.theta = *x;
    }
    fn params(&self) -> Vector2<f64> {
        self.theta
    }
    fn residuals(&self) -> Option<DVector<f64>> {
        let mut r = DVector::zeros(self.w.len());
        self.residuals_at(self.theta[0], exp(self.theta[1]), r.as_mut_slice());
        r.iter().all(|v| v.is_finite()).then_some(r)
    }
    fn jacobian(&self) -> Option<OMatrix<f64, Dyn, U2>> {
        let (lb, eta) = (self.theta[0], exp(self.theta[1]));
        let b = exp(lb);
        let mut jac = OMatrix::<f64, Dyn, U2>::zeros(self.w.len());
        for (j, &w) in self.w.iter().enumerate() {
            let q2 = (w / b) * (w / b);
            jac[(j, 0)] = eta * q2 / (1.0 + q2);
            jac[(j, 1)] = -0.5 * eta * ln_1p(q2);
        }
        jac.iter().all(|v| v.is_finite()).then_some(jac)
    }
}

/// Exact relaxation impulse response of K12, `h_r(t) = -(1/pi) int_0^inf Im K12(l e^{i pi})
/// e^{-l t} dl` (Eq. 15 corrected), t > 0: the branch-cut integral of the exact reference
/// ([`crate::reference::k12_cut_impulse_responses`]). NaN for t <= 0 or invalid parameters.
pub fn h_r_exact(p: &Params, t: f64) -> f64 {
    k12_cut_impulse_responses(p, &[t]).map_or(f64::NAN, |v| v[0])
}
