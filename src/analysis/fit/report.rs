//! The report of a fit: residual statistics, linearised standard errors, undetermined
//! parameters, the misfit warning; and the linearised standard deviations for a design.

use super::super::AnalysisError;
use super::measurement::{Measurement, Which};
use super::objective::{from_theta, relative_std_factors, to_theta, NoiseModel, Problem};
use super::search::Candidate;
use crate::params::Params;
use crate::tolerances::{FIT_NULL_LOADING, FIT_NULL_SINGULAR_RATIO, FIT_NULL_VARIANCE, FIT_SINGULAR_RATIO, FIT_UNBOUNDED_REL_STD, FIT_UNDETERMINED_REL_STD};
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

/// A parameter the data do not determine, and why.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Undetermined {
    pub name: String,
    pub reason: String,
}

/// rms residual below which a fit counts as exact (noise-free data fitted to rounding):
/// no misfit warning, whatever the residuals' correlation.
pub const FIT_EXACT_RMS: f64 = 1e-9;
/// Lag-1 residual autocorrelation above which the residuals are systematic, not noise
/// (white noise on n lines gives 0 +- 1/sqrt(n): 0.07 at 200 lines, so 0.5 is 7 sigma).
pub const FIT_MISFIT_AUTOCORRELATION: f64 = 0.5;
/// Fewest lines on which the autocorrelation is judged.
pub const FIT_MISFIT_MIN_LINES: usize = 20;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FitReport {
    /// the fitted parameters (FMU names)
    pub params: Params,
    /// static stiffness of the fit k0 = k1 k2/(k1+k2) [N/m]
    pub k0: f64,
    /// linearised relative standard error of k0 (from those of k1, k2 and their
    /// correlation; k0 is often much better determined than k1, k2 themselves)
    pub k0_rel_std: f64,
    /// the start point that led to the fit
    pub start: Params,
    /// the transfer functions that were fitted
    pub columns: Vec<Which>,
    /// number of frequencies
    pub n_frequencies: usize,
    /// rms of the residuals (relative magnitude error and phase error in rad)
    pub rms_residual: f64,
    /// largest |residual|
    pub max_residual: f64,
    /// lag-1 autocorrelation of the residuals along frequency: ~0 (within a few
    /// 1/sqrt(n_frequencies)) when they are measurement noise, near 1 when the model misses
    /// the data systematically
    pub residual_autocorrelation: f64,
    /// false when the fit does not reach the data's noise level (see `warning`)
    pub reaches_noise_level: bool,
    /// why the fit is not to be trusted, when it is not: residuals above the rounding level
    /// (`FIT_EXACT_RMS`) that are systematic (`residual_autocorrelation` above
    /// `FIT_MISFIT_AUTOCORRELATION`, on at least `FIT_MISFIT_MIN_LINES` lines)
    pub warning: Option<String>,
    /// linearised standard errors, relative (sigma_p / p), in the order of Params::NAMES
    pub rel_std: [f64; 7],
    /// correlation matrix of the parameters (rows/columns in Params::NAMES order)
    pub correlation: Vec<Vec<f64>>,
    /// singular values of the Jacobian in the transformed parameters, descending
    pub singular_values: Vec<f64>,
    /// parameters the data cannot determine
    pub undetermined: Vec<Undetermined>,
    /// true when only K12 was given: elements 1 and 2 cannot be told apart
    pub interchangeable_elements: bool,
    /// the equally good alternative Params::swapped() when `interchangeable_elements`
    pub swapped_alternative: Option<Params>,
    /// rms residual of the swapped alternative (equal to rms_residual for K12-only data)
    pub swapped_rms_residual: f64,
    /// termination of the optimiser
    pub termination: String,
    /// number of start points tried
    pub starts_tried: usize,
}

/// Linearised standard deviations of the weighted least-squares estimate, relative
/// (`sigma_p / p`, Params::NAMES order), for spectra of `truth` at `f_hz` (columns `which`)
/// measured with the error model `noise` at noise level `level` (e.g. 0.01): `level *
/// sqrt(diag((J^T J)^-1))` with J the weighted Jacobian at the truth. For the weighting
/// that matches the noise this is the Cramér–Rao bound.
pub fn linearised_std(truth: &Params, f_hz: &[f64], which: &[Which], noise: NoiseModel, level: f64) -> Result<[f64; 7], AnalysisError> {
    let data = Measurement::synthesize(truth, f_hz, which)?;
    let prob = Problem::new(&data, truth, noise);
    let (_, jac) = prob.eval(&to_theta(truth), true).ok_or_else(|| AnalysisError::Numerical("invalid parameters".into()))?;
    let jac = jac.expect("requested");
    let info = jac.transpose() * &jac;
    let cov = info.try_inverse().ok_or_else(|| AnalysisError::Numerical("singular Fisher information".into()))?;
    let factor = relative_std_factors(truth);
    let mut out = [0.0; 7];
    for i in 0..7 {
        out[i] = level * cov[(i, i)].sqrt() * factor[i];
    }
    Ok(out)
}

/// The report of the chosen end point: statistics ([`assess`]), the K12-only ambiguity,
/// the misfit warning.
pub(super) fn report(data: &Measurement, best: Candidate, noise: NoiseModel, starts_tried: usize) -> Result<FitReport, AnalysisError> {
    let prob = Problem::new(data, &best.start, noise);
    let Assessment { params, rms, max_residual, rel_std, correlation, singular_values, mut undetermined, m, autocorrelation } = assess(&prob, best.theta.as_slice())?;
    let columns: Vec<Which> = data.columns.iter().map(|c| c.0).collect();
    let interchangeable = columns.iter().all(|w| *w == Which::K12);
    let swapped = params.swapped();
    let swapped_rms = prob.eval(&to_theta(&swapped), false).map_or(f64::NAN, |(r, _)| (r.norm_squared() / m as f64).sqrt());
    if interchangeable {
        for name in ["k1", "k2", "c1", "c2", "alpha1", "alpha2"] {
            let reason = "K12 is symmetric under swapping element 1 and element 2 (Params::swapped()): cross-point data cannot tell which element is which; the swapped parameter set fits equally well".to_string();
            match undetermined.iter_mut().find(|u| u.name == name) {
                Some(u) => u.reason = format!("{}; {}", reason, u.reason),
                None => undetermined.push(Undetermined { name: name.to_string(), reason }),
            }
        }
    }
    let lines = data.f_hz.len();
    let warning = (rms > FIT_EXACT_RMS && lines >= FIT_MISFIT_MIN_LINES && autocorrelation > FIT_MISFIT_AUTOCORRELATION).then(|| {
        format!(
            "the fit does not reach the data's noise level: its residuals (rms {rms:.2e}) are systematic, not noise (lag-1 autocorrelation {autocorrelation:.2} along frequency; measurement noise gives ~0 +- {:.2}); the model, the error model or the start does not fit these data and the parameters are not to be trusted",
            1.0 / (lines as f64).sqrt()
        )
    });
    Ok(FitReport {
        params,
        k0: params.k0(),
        k0_rel_std: {
            let (w1, w2) = (params.k2 / (params.k1 + params.k2), params.k1 / (params.k1 + params.k2));
            let (s1, s2) = (rel_std[1], rel_std[2]);
            (w1 * w1 * s1 * s1 + w2 * w2 * s2 * s2 + 2.0 * w1 * w2 * s1 * s2 * correlation[1][2]).max(0.0).sqrt()
        },
        start: best.start,
        columns,
        n_frequencies: lines,
        rms_residual: rms,
        max_residual,
        residual_autocorrelation: autocorrelation,
        reaches_noise_level: warning.is_none(),
        warning,
        rel_std,
        correlation,
        singular_values,
        undetermined,
        interchangeable_elements: interchangeable,
        swapped_alternative: if interchangeable { Some(swapped) } else { None },
        swapped_rms_residual: swapped_rms,
        termination: best.termination,
        starts_tried,
    })
}

struct Assessment {
    params: Params,
    rms: f64,
    max_residual: f64,
    rel_std: [f64; 7],
    correlation: Vec<Vec<f64>>,
    singular_values: Vec<f64>,
    undetermined: Vec<Undetermined>,
    m: usize,
    /// lag-1 autocorrelation of the data residuals along frequency (pooled over the
    /// columns and the magnitude / phase parts)
    autocorrelation: f64,
}

/// Residual statistics, linearised standard errors and undetermined parameters at theta.
fn assess(prob: &Problem, theta: &[f64]) -> Result<Assessment, AnalysisError> {
    let (r, jac) = prob.eval(theta, true).ok_or_else(|| AnalysisError::Numerical("fit ended at invalid parameters".into()))?;
    let jac = jac.expect("requested");
    let params = from_theta(theta);
    let m = r.len();
    let rms = (r.norm_squared() / m as f64).sqrt();
    let max_residual = r.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    let dof = (m as f64 - 7.0).max(1.0);
    // the residuals' own level (no floor: a noise-free fit has standard errors at its
    // rounding level, not at an assumed measurement noise)
    let sigma = (r.norm_squared() / dof).sqrt().max(f64::MIN_POSITIVE);
    let svd = jac.svd(false, true);
    let mut sv: Vec<(f64, usize)> = svd.singular_values.iter().cloned().zip(0..).collect();
    sv.sort_by(|a, b| b.0.total_cmp(&a.0));
    let smax = sv[0].0;
    let vt = svd.v_t.as_ref().expect("requested");
    let mut cov = DMatrix::<f64>::zeros(7, 7);
    for &(s, k) in &sv {
        let v = vt.row(k).transpose();
        // null directions get an infinite variance (reported as undetermined)
        let inv = if s > smax * FIT_NULL_SINGULAR_RATIO { sigma * sigma / (s * s) } else { FIT_NULL_VARIANCE };
        cov += (&v * v.transpose()) * inv;
    }
    let factor = relative_std_factors(&params);
    let mut rel_std = [0.0; 7];
    for i in 0..7 {
        rel_std[i] = cov[(i, i)].sqrt() * factor[i];
    }
    let correlation: Vec<Vec<f64>> = (0..7).map(|i| (0..7).map(|j| cov[(i, j)] / (cov[(i, i)] * cov[(j, j)]).sqrt()).collect()).collect();
    let mut undetermined = Vec::new();
    for i in 0..7 {
        let mut why = Vec::new();
        if rel_std[i].is_nan() || rel_std[i] > FIT_UNDETERMINED_REL_STD {
            if rel_std[i] > FIT_UNBOUNDED_REL_STD {
                why.push("relative standard error unbounded (the parameter moves along an exact null direction of the Jacobian)".to_string());
            } else {
                why.push(format!("relative standard error {:.3e} (> {})", rel_std[i], FIT_UNDETERMINED_REL_STD));
            }
        }
        for &(s, k) in &sv {
            if s < smax * FIT_SINGULAR_RATIO && vt[(k, i)].abs() > FIT_NULL_LOADING {
                why.push(format!("loads a near-null direction of the Jacobian (singular value {:.2e} of {:.2e})", s, smax));
            }
        }
        if !why.is_empty() {
            undetermined.push(Undetermined { name: Params::NAMES[i].to_string(), reason: why.join("; ") });
        }
    }
    let autocorrelation = residual_autocorrelation(&r, prob.data.f_hz.len(), prob.data.columns.len());
    Ok(Assessment { params, rms, max_residual, rel_std, correlation, singular_values: sv.iter().map(|s| s.0).collect(), undetermined, m, autocorrelation })
}

/// Lag-1 autocorrelation `sum r_j r_{j+1} / sum r_j^2` of the data residuals along
/// frequency, pooled over the `ncol` columns and the two parts (rows are laid out column
/// by column, then frequency by frequency, magnitude then phase).
fn residual_autocorrelation(r: &DVector<f64>, nf: usize, ncol: usize) -> f64 {
    let (mut num, mut den) = (0.0, 0.0);
    for k in 0..ncol {
        for part in 0..2 {
            let at = |j: usize| r[2 * (k * nf + j) + part];
            for j in 0..nf {
                den += at(j) * at(j);
                if j + 1 < nf {
                    num += at(j) * at(j + 1);
                }
            }
        }
    }
    if den > 0.0 { num / den } else { 0.0 }
}
