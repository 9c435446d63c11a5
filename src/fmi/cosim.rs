//! Co-simulation time: the experiment (fmi2SetupExperiment), the checks of a communication
//! step against the instance's time and stop time, and the consistency of restored times.
//! Nothing here knows the model.

use super::error::{arg_error, FmiError, FmiResult};
use crate::tolerances::FMI_TIME_REL_TOL;

/// Tolerance for comparing communication points with the instance time.
pub fn time_tol(t: f64) -> f64 {
    FMI_TIME_REL_TOL * t.abs().max(1.0) + f64::EPSILON
}

/// The arguments of fmi2SetupExperiment: a finite start, a finite stop time >= start, a
/// finite tolerance > 0 (the optional ones when given).
pub fn check_experiment(tolerance: Option<f64>, start: f64, stop: Option<f64>) -> FmiResult<()> {
    if !start.is_finite() {
        return Err(FmiError::arg(format!("startTime = {start} is not finite")));
    }
    if let Some(t) = stop {
        if !t.is_finite() || t < start {
            return Err(FmiError::arg(format!("stopTime = {t} is not usable: allowed a finite stopTime >= startTime = {start}")));
        }
    }
    if let Some(tol) = tolerance {
        if !tol.is_finite() || tol <= 0.0 {
            return Err(FmiError::arg(format!("tolerance = {tol} is not usable: allowed a finite tolerance > 0")));
        }
    }
    Ok(())
}

/// The arguments of fmi2DoStep against the instance's `time` and `stop_time`: the
/// communication point `t` matches the time (within [`time_tol`]), the step `h` is finite
/// and > 0 and does not pass the stop time. Inline checks, messages built in cold code.
#[inline(always)]
pub fn check_step(time: f64, stop_time: Option<f64>, t: f64, h: f64) -> FmiResult<()> {
    if !t.is_finite() || (t - time).abs() > time_tol(time) {
        return Err(arg_error(|| format!(
            "currentCommunicationPoint = {t:e} does not match the time of the FMU {time:e}"
        )));
    }
    if !(h > 0.0 && h < f64::INFINITY) {
        // (finite and > 0)
        return Err(arg_error(|| format!(
            "communicationStepSize = {h:e} is not usable: allowed a finite step > 0"
        )));
    }
    if !(t + h > time) {
        // a positive step whose end the time's resolution cannot tell from the FMU's time
        return Err(arg_error(|| format!(
            "communicationStepSize = {h:e} s is below the resolution of the time t = {t:e} s (t + h does not pass the FMU's time {time:e}): allowed steps of at least {:e} s at this time",
            (t.abs() * f64::EPSILON).max(f64::MIN_POSITIVE)
        )));
    }
    if let Some(stop) = stop_time {
        if time + h > stop + time_tol(stop) {
            return Err(arg_error(|| format!(
                "a step of {h:e} s from t = {time:e} would pass the stop time {stop:e} given in fmi2SetupExperiment"
            )));
        }
    }
    Ok(())
}

/// The times of an instance, as a restored FMU state holds them.
#[derive(Clone, Copy)]
pub struct Times {
    pub start_time: f64,
    pub stop_time: Option<f64>,
    pub tolerance: Option<f64>,
    pub time: f64,
}

impl Times {
    /// The values that must be finite, named as in the messages of a rejected state.
    pub fn values(&self) -> [(&'static str, f64); 4] {
        [
            ("time", self.time),
            ("start time", self.start_time),
            ("stop time", self.stop_time.unwrap_or(0.0)),
            ("tolerance", self.tolerance.unwrap_or(1.0)),
        ]
    }

    /// Ordered times: the stop time not before the start time, a tolerance > 0, the time
    /// not before the start time.
    pub fn check_order(&self) -> Result<(), String> {
        if self.stop_time.is_some_and(|t| t < self.start_time) {
            return Err(format!("stop time {:e} is before the start time {:e}", self.stop_time.unwrap_or(0.0), self.start_time));
        }
        if self.tolerance.is_some_and(|t| t <= 0.0) {
            return Err("tolerance <= 0".into());
        }
        if self.time < self.start_time - time_tol(self.start_time) {
            return Err(format!("time {:e} is before the start time {:e}", self.time, self.start_time));
        }
        Ok(())
    }
}

/// Number of internal steps for a time span: enough for every communication step to add one
/// partial internal step (up to one per max_step) plus a margin.
pub fn horizon_steps(span: f64, max_step: f64) -> f64 {
    2.0 * (span / max_step).ceil() + 1024.0
}
