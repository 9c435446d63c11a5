//! Dynamic stiffness spectra (article Eq. 2 as corrected in docs/model.md, Fig. 4/5) and the
//! pole report (Eq. 11-13).
//!
//! `K11 = P1 (m s^2 + P2)/Z`, `K12 = P1 P2/Z`, `K22 = P2 (m s^2 + P1)/Z` at `s = i 2 pi f`,
//! reported as `|K|/k0` and phase `arg K` in degrees (the loss angle of a stiffness that
//! stays in the upper half-plane).

use super::AnalysisError;
use crate::params::Params;
use crate::poles::Pole;
use num_complex::Complex64;
use serde::{Deserialize, Serialize};
use crate::elementary::{arg, exp, ln, norm};

/// `n` log-spaced frequencies from `lo` to `hi` (inclusive). Errors unless
/// `0 < lo <= hi` finite and `n >= 1` (`n = 1` requires `lo = hi`).
pub fn log_grid(lo: f64, hi: f64, n: usize) -> Result<Vec<f64>, AnalysisError> {
    Ok(log_grid_iter(lo, hi, n)?.collect())
}

/// [`log_grid`] as an iterator (no table in memory: for long grids written as they go).
pub fn log_grid_iter(lo: f64, hi: f64, n: usize) -> Result<impl Iterator<Item = f64>, AnalysisError> {
    if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && hi >= lo) {
        return Err(AnalysisError::BadArgument(format!(
            "frequency range {lo}..{hi} Hz: need finite 0 < f_lo <= f_hi"
        )));
    }
    if n == 0 || (n == 1 && hi != lo) {
        return Err(AnalysisError::BadArgument(format!("{n} points for {lo}..{hi} Hz: need n >= 2 (or n = 1 with f_lo = f_hi)")));
    }
    let (a, b) = (ln(lo), ln(hi));
    Ok((0..n).map(move |j| if j == n - 1 { hi } else if j == 0 { lo } else { exp(a + (b - a) * j as f64 / (n - 1) as f64) }))
}

/// One row of a spectrum.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SpectrumRow {
    pub f_hz: f64,
    /// |K11|/k0
    pub k11_norm: f64,
    /// arg K11 [deg]
    pub k11_phase_deg: f64,
    pub k12_norm: f64,
    pub k12_phase_deg: f64,
    pub k22_norm: f64,
    pub k22_phase_deg: f64,
}

/// `|Kij|/k0` and phases at the frequencies `f` [Hz]. Errors: invalid parameters, a
/// frequency that is negative, not finite or too high to evaluate (see [`spectrum_at`]).
pub fn spectrum(p: &Params, f: &[f64]) -> Result<Vec<SpectrumRow>, AnalysisError> {
    p.validate().map_err(crate::Error::from)?;
    f.iter().map(|&f| spectrum_at(p, f)).collect()
}

/// Highest frequency [Hz] [`spectrum_at`] evaluates: above it `m (2 pi f)^2` leaves the
/// double-precision range.
pub const SPECTRUM_MAX_HZ: f64 = 1e150;

/// One row of [`spectrum`] (`p` already validated). Where the direct quotients of
/// `crate::stiffness` overflow (|Z|^2 beyond 1.8e308, from ~1e76 Hz for the default
/// bushing) the row is evaluated in logarithms, `ln K12 = ln P1 + ln P2 - ln Z` (and the
/// like for K11, K22), which holds up to [`SPECTRUM_MAX_HZ`].
pub fn spectrum_at(p: &Params, f: f64) -> Result<SpectrumRow, AnalysisError> {
    if !(f.is_finite() && f >= 0.0) {
        return Err(AnalysisError::BadArgument(format!("frequency {f} Hz: need finite f >= 0")));
    }
    if f > SPECTRUM_MAX_HZ {
        return Err(AnalysisError::BadArgument(format!("frequency {f:e} Hz: too high to evaluate in double precision (m (2 pi f)^2 overflows); need f <= {SPECTRUM_MAX_HZ:e} Hz")));
    }
    let k0 = p.k0();
    let row = |k11: Complex64, k12: Complex64, k22: Complex64| SpectrumRow {
        f_hz: f,
        k11_norm: norm(k11) / k0,
        k11_phase_deg: arg(k11).to_degrees(),
        k12_norm: norm(k12) / k0,
        k12_phase_deg: arg(k12).to_degrees(),
        k22_norm: norm(k22) / k0,
        k22_phase_deg: arg(k22).to_degrees(),
    };
    if f == 0.0 {
        let c = Complex64::new(k0, 0.0);
        return Ok(row(c, c, c));
    }
    let k = p.stiffness_hz(f);
    let direct = row(k.k11, k.k12, k.k22);
    if [direct.k11_norm, direct.k11_phase_deg, direct.k12_norm, direct.k12_phase_deg, direct.k22_norm, direct.k22_phase_deg].iter().all(|v| v.is_finite()) {
        return Ok(direct);
    }
    // logarithmic evaluation: every factor is finite, their quotient's norm is not
    let s = Complex64::new(0.0, 2.0 * std::f64::consts::PI * f);
    let ls = ln(s);
    let p1 = p.k1 + p.c1 * exp(ls * p.alpha1);
    let p2 = p.k2 + p.c2 * exp(ls * p.alpha2);
    let ms2 = Complex64::new(-p.m * (2.0 * std::f64::consts::PI * f).powi(2), 0.0);
    let lz = ln(ms2 + p1 + p2);
    let (l1, l2) = (ln(p1), ln(p2));
    let lk = |l: Complex64| -> (f64, f64) { (exp(l.re - ln(k0)), l.im.to_degrees()) };
    let (a11, b11) = lk(l1 + ln(ms2 + p2) - lz);
    let (a12, b12) = lk(l1 + l2 - lz);
    let (a22, b22) = lk(l2 + ln(ms2 + p1) - lz);
    let wrapped = |d: f64| (d + 180.0).rem_euclid(360.0) - 180.0;
    let r = SpectrumRow { f_hz: f, k11_norm: a11, k11_phase_deg: wrapped(b11), k12_norm: a12, k12_phase_deg: wrapped(b12), k22_norm: a22, k22_phase_deg: wrapped(b22) };
    if [r.k11_norm, r.k11_phase_deg, r.k12_norm, r.k12_phase_deg, r.k22_norm, r.k22_phase_deg].iter().all(|v| v.is_finite()) {
        Ok(r)
    } else {
        Err(AnalysisError::Numerical(format!("spectrum at {f:e} Hz is not finite")))
    }
}

/// The quadrant-II root and the K12 residue in the article's notation (Eq. 11-13).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PoleReport {
    /// a = Re lambda [1/s]
    pub a: f64,
    /// b = Im lambda [rad/s]
    pub b: f64,
    /// A = Re Res K12 [N/(m s)]
    pub res_a: f64,
    /// B = Im Res K12
    pub res_b: f64,
    /// theta = atan2(A, -B) (Eq. 13-b) [rad]
    pub theta: f64,
    /// damped period 2 pi / b [s]
    pub damped_period_s: f64,
    /// damped frequency b / (2 pi) [Hz]
    pub damped_frequency_hz: f64,
    /// damping ratio -a/|lambda|
    pub damping_ratio: f64,
    /// residue of K11 (re, im)
    pub res_k11: [f64; 2],
    /// residue of K22 (re, im)
    pub res_k22: [f64; 2],
    /// static stiffness k0 [N/m]
    pub k0: f64,
}

impl From<&Pole> for PoleReport {
    fn from(p: &Pole) -> Self {
        PoleReport {
            a: p.a(),
            b: p.b(),
            res_a: p.res_k12.re,
            res_b: p.res_k12.im,
            theta: p.theta(),
            damped_period_s: p.damped_period(),
            damped_frequency_hz: p.b() / (2.0 * std::f64::consts::PI),
            damping_ratio: p.damping_ratio(),
            res_k11: [p.res_k11().re, p.res_k11().im],
            res_k22: [p.res_k22().re, p.res_k22().im],
            k0: 0.0,
        }
    }
}

/// The pole report of `p`. Errors: invalid parameters, heavily damped (no oscillatory pole).
pub fn pole_report(p: &Params) -> Result<PoleReport, AnalysisError> {
    let pole = p.pole().map_err(crate::Error::from)?;
    Ok(PoleReport { k0: p.k0(), ..PoleReport::from(&pole) })
}
