//! The fit itself: screening every start on a decimated spectrum, converging the best on
//! all lines, choosing the end point.

use super::super::AnalysisError;
use crate::elementary::powi;
use super::measurement::{decimate, Measurement};
use super::objective::{to_theta, NoiseModel, Problem};
use crate::params::Params;
use crate::tolerances::{FIT_EQUIVALENT_CHI2, FIT_PATIENCE, FIT_POLISH_MAX_MOVE, FIT_PRIOR_CONTINUATION, FIT_PRIOR_ROW_WEIGHT, FIT_SCREEN_GTOL, FIT_SCREEN_KEEP, FIT_SCREEN_LINES, FIT_SCREEN_PATIENCE, FIT_SCREEN_TOL, FIT_TOL};
use levenberg_marquardt::LevenbergMarquardt;
use nalgebra::DVector;

/// An end point of the multi-start search.
#[derive(Clone)]
pub(super) struct Candidate {
    /// rms of the data residuals (no prior rows) at `theta`
    pub(super) rms: f64,
    /// transformed parameters reached
    pub(super) theta: DVector<f64>,
    /// the start point it came from
    pub(super) start: Params,
    /// a primary start (algebraic or [`start_values`]) rather than a variant of one
    pub(super) primary: bool,
    /// the optimiser's termination at the last accepted stage
    pub(super) termination: String,
}

/// Stage 1: a short regularised LM from every start on a decimated spectrum; returns the
/// `FIT_SCREEN_KEEP` best end points and the best primary one in any case.
pub(super) fn screen(data: &Measurement, starts: &[(Params, bool)], noise: NoiseModel) -> Vec<Candidate> {
    let sub = decimate(data, FIT_SCREEN_LINES);
    let lm_s = LevenbergMarquardt::new().with_ftol(FIT_SCREEN_TOL).with_xtol(FIT_SCREEN_TOL).with_gtol(FIT_SCREEN_GTOL).with_patience(FIT_SCREEN_PATIENCE);
    let mut screened: Vec<Candidate> = Vec::new();
    for (st, primary) in starts {
        let mut prob = Problem::new(&sub, st, noise);
        prob.prior = Some((to_theta(st), FIT_PRIOR_ROW_WEIGHT));
        let (prob, rep) = lm_s.minimize(prob);
        let rms = prob.data_rms(prob.theta.as_slice());
        if rms.is_finite() {
            screened.push(Candidate { rms, theta: prob.theta.clone(), start: *st, primary: *primary, termination: format!("{:?}", rep.termination) });
        }
    }
    screened.sort_by(|a, b| a.rms.total_cmp(&b.rms));
    let best_primary = screened.iter().position(|c| c.primary);
    let mut keep: Vec<Candidate> = screened.iter().take(FIT_SCREEN_KEEP).cloned().collect();
    if let Some(i) = best_primary.filter(|&i| i >= FIT_SCREEN_KEEP) {
        keep.push(screened[i].clone());
    }
    keep
}

/// Stage 2: converges a screened end point on all lines: regularised LM, a polish, then
/// the continuation in the prior weight w/10, w/100, w/1e4, 0, each stage accepted only if
/// it stays within FIT_POLISH_MAX_MOVE of the previous one (along a valley the data leave
/// free, the unregularised fit drifts to degenerate limits, huge mass, alpha -> 0 or 1,
/// that fit the noise marginally better). `None` if the fit leaves the finite values.
pub(super) fn converge(data: &Measurement, c: &Candidate, noise: NoiseModel) -> Option<Candidate> {
    let lm = LevenbergMarquardt::new().with_ftol(FIT_TOL).with_xtol(FIT_TOL).with_gtol(FIT_TOL).with_patience(FIT_PATIENCE);
    let st = &c.start;
    let mut prob = Problem::new(data, st, noise);
    prob.theta = c.theta.clone();
    prob.prior = Some((to_theta(st), FIT_PRIOR_ROW_WEIGHT));
    let (prob, rep) = lm.minimize(prob);
    if !rep.objective_function.is_finite() {
        return None;
    }
    // polish from the end point (MINPACK often stops at ftol first)
    let (prob2, rep2) = lm.minimize(prob);
    let mut theta = prob2.theta.clone();
    let mut termination = format!("{:?}", rep2.termination);
    for wt in FIT_PRIOR_CONTINUATION.map(|f| FIT_PRIOR_ROW_WEIGHT * f) {
        let mut pol = Problem::new(data, st, noise);
        pol.theta = theta.clone();
        if wt > 0.0 {
            pol.prior = Some((to_theta(st), wt));
        }
        let (pol, rep) = lm.minimize(pol);
        let moved = pol.theta.iter().zip(theta.iter()).fold(0.0f64, |a, (x, y)| a.max((x - y).abs()));
        if !(rep.objective_function.is_finite() && moved <= FIT_POLISH_MAX_MOVE) {
            break;
        }
        theta = pol.theta.clone();
        termination = format!("{:?}", rep.termination);
    }
    let rms = pol_rms(data, st, noise, theta.as_slice());
    rms.is_finite().then_some(Candidate { rms, theta, start: *st, primary: c.primary, termination })
}

/// The lowest residual wins, unless a primary start's end point is not significantly
/// worse (sum of squares within FIT_EQUIVALENT_CHI2 residual variances): then the data
/// cannot tell them apart and the end point reached from a primary start is kept (the
/// variants' end points can slide along a direction the data leave free, e.g. alpha -> 0
/// with K12 alone, fitting the noise marginally better).
pub(super) fn choose(data: &Measurement, mut finals: Vec<Candidate>) -> Result<Candidate, AnalysisError> {
    let nres = (2 * data.f_hz.len() * data.columns.len()) as f64;
    let imin = (0..finals.len()).min_by(|&a, &b| finals[a].rms.total_cmp(&finals[b].rms)).ok_or_else(|| AnalysisError::Numerical("no start point led to a finite fit".into()))?;
    let ssr_min = powi(finals[imin].rms, 2) * nres;
    let var = ssr_min / (nres - 7.0).max(1.0);
    let pick = (0..finals.len())
        .filter(|&i| finals[i].primary && powi(finals[i].rms, 2) * nres <= ssr_min + FIT_EQUIVALENT_CHI2 * var)
        .min_by(|&a, &b| finals[a].rms.total_cmp(&finals[b].rms))
        .unwrap_or(imin);
    Ok(finals.swap_remove(pick))
}

fn pol_rms(data: &Measurement, st: &Params, noise: NoiseModel, theta: &[f64]) -> f64 {
    Problem::new(data, st, noise).data_rms(theta)
}
