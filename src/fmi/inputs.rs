//! The inputs and their derivatives: the values the master sets, the derivatives of
//! fmi2SetRealInputDerivatives (orders 1 and 2), the extrapolation of inputs without one,
//! and their continuation over a step. Nothing here knows the model: the inputs are those
//! of the generated index map ([`vars::INPUTS`]), input i at index i of every array.
//!
//! The fields live in [`Model`](super::model::Model) (they are part of the FMU state and
//! of its byte format); [`Inputs`] borrows them together.

use super::cosim::time_tol;
use super::error::{FmiError, FmiResult};
use super::lookup::lookup;
use super::vars::{self, input_of_vr, BaseType, INPUT_NAMES, N_INPUTS};

/// One value per input.
pub type PerInput<T> = [T; N_INPUTS];

/// The inputs' fields of an instance, borrowed together (see the fields of
/// [`Model`](super::model::Model) for their meaning).
pub struct Inputs<'a> {
    pub x: &'a mut PerInput<f64>,
    pub dx: &'a mut PerInput<f64>,
    pub ddx: &'a mut PerInput<f64>,
    pub dx_set: &'a mut PerInput<bool>,
    pub dx_fresh: &'a mut PerInput<bool>,
    pub samples: &'a mut [Option<(f64, PerInput<f64>)>; 2],
}

/// The input slopes the master has set since the last step (`dx_fresh`).
#[inline]
pub fn fresh_slopes(dx: &PerInput<f64>, dx_fresh: &PerInput<bool>) -> [Option<f64>; N_INPUTS] {
    let mut s = [None; N_INPUTS];
    for i in 0..N_INPUTS {
        s[i] = dx_fresh[i].then_some(dx[i]);
    }
    s
}

impl Inputs<'_> {
    /// fmi2SetRealInputDerivatives: orders 1 and 2, inputs only, finite values; everything
    /// is checked before anything is set (nothing is changed by a rejected call).
    ///
    /// An order-1 value replaces the slope and clears the second derivative (a master that
    /// sends order 1 only never keeps a stale one); order-2 values are applied after the
    /// order-1 ones, so both may come in one call, or order 2 in a call after order 1.
    ///
    /// The call of a master's stepping loop (finite slopes of inputs, resolved by comparing
    /// with their value references) is set in one pass over the arrays; any other (order 2,
    /// or something to reject) goes through [`Inputs::set_derivatives_general`] from the
    /// unchanged state.
    #[inline(always)]
    pub fn set_derivatives(&mut self, vrs: &[u32], orders: &[i32], values: &[f64]) -> FmiResult<()> {
        let saved = (*self.dx, *self.ddx, *self.dx_fresh, *self.dx_set);
        for ((&vr, &o), &v) in vrs.iter().zip(orders).zip(values) {
            match input_of_vr(vr) {
                Some(i) if o == 1 && v.is_finite() => {
                    self.dx[i] = v;
                    self.ddx[i] = 0.0;
                    self.dx_fresh[i] = true;
                    self.dx_set[i] = true;
                }
                _ => {
                    (*self.dx, *self.ddx, *self.dx_fresh, *self.dx_set) = saved;
                    return self.set_derivatives_general(vrs, orders, values);
                }
            }
        }
        Ok(())
    }

    /// [`Inputs::set_derivatives`] for any arguments: all value references looked up first
    /// (an unknown one is an error), then per element in order a non-input, the order, the
    /// value; once all are accepted the order-1 values, then the order-2 values.
    #[cold]
    #[inline(never)]
    fn set_derivatives_general(&mut self, vrs: &[u32], orders: &[i32], values: &[f64]) -> FmiResult<()> {
        let infos = lookup(vrs, BaseType::Real)?;
        for ((info, &o), &v) in infos.iter().zip(orders).zip(values) {
            if info.var.input().is_none() || (o != 1 && o != 2) || !v.is_finite() {
                return Err(derivative_error(vrs, orders, values));
            }
        }
        for pass in [1, 2] {
            for ((info, &o), &v) in infos.iter().zip(orders).zip(values) {
                if o != pass {
                    continue;
                }
                let i = info.var.input().expect("checked above");
                if o == 1 {
                    self.dx[i] = v;
                    self.ddx[i] = 0.0;
                    self.dx_fresh[i] = true;
                } else {
                    self.ddx[i] = v;
                }
                self.dx_set[i] = true;
            }
        }
        Ok(())
    }

    /// The first and second derivatives of the inputs over the step from the communication
    /// point `t`: the master's where it set them (fmi2SetRealInputDerivatives); otherwise,
    /// with `extrapolation` = 1 or 2, those of the polynomial through the inputs now and at
    /// the last one or two communication points (fewer at the start: the first step holds
    /// the input, the second is linear); with 0, the input is held.
    ///
    /// An extrapolation that would not stay finite over the step `h` (an absurd step or
    /// jump of the samples) falls back to holding that input.
    #[inline(always)]
    pub fn step_derivatives(&self, extrapolation: i32, t: f64, h: f64) -> (PerInput<f64>, PerInput<f64>) {
        let (mut d, mut dd) = (*self.dx, *self.ddx);
        if *self.dx_set == [true; N_INPUTS] {
            // the master's derivatives for all inputs: nothing to extrapolate
            return (d, dd);
        }
        for i in 0..N_INPUTS {
            if self.dx_set[i] {
                continue;
            }
            let (d1, d2) = self.extrapolate(i, extrapolation, t);
            let end = self.x[i] + d1 * h + d2 * h * h / 2.0;
            if end.is_finite() && d1.is_finite() && d2.is_finite() {
                d[i] = d1;
                dd[i] = d2;
            } else {
                d[i] = 0.0;
                dd[i] = 0.0;
            }
        }
        (d, dd)
    }

    /// The slope and curvature at `t` of input `i`'s polynomial through its value now and
    /// the last one (`extrapolation` >= 1) or two (= 2) samples; (0, 0) without samples.
    #[inline(always)]
    fn extrapolate(&self, i: usize, extrapolation: i32, t: f64) -> (f64, f64) {
        let x0 = self.x[i];
        let (mut d1, mut d2) = (0.0, 0.0);
        if extrapolation >= 1 {
            if let Some((t1, x1)) = self.samples[0].filter(|s| t - s.0 > time_tol(t)) {
                // divided differences of (t, x0), (t1, x1), (t2, x2)
                let f01 = (x0 - x1[i]) / (t - t1);
                d1 = f01;
                if extrapolation == 2 {
                    if let Some((t2, x2)) = self.samples[1].filter(|s| t1 - s.0 > time_tol(t1)) {
                        let f12 = (x1[i] - x2[i]) / (t1 - t2);
                        let f012 = (f01 - f12) / (t - t2);
                        d1 = f01 + f012 * (t - t1);
                        d2 = 2.0 * f012;
                    }
                }
            }
        }
        (d1, d2)
    }

    /// After a step from `t` of length `h` with the inputs `x_t` and derivatives `dx`, `ddx`:
    /// the sample at `t` is kept for the extrapolation, and each input continues along its
    /// Taylor polynomial (the master's derivatives or the extrapolation's) until it is set
    /// again: `x_now` is its value at the end of the step (the model's own, so that the
    /// outputs read before the next fmi2SetReal are the model's without a re-solve).
    #[inline(always)]
    pub fn continue_after_step(&mut self, t: f64, h: f64, x_t: PerInput<f64>, dx: PerInput<f64>, ddx: PerInput<f64>, x_now: PerInput<f64>) {
        *self.samples = [Some((t, x_t)), self.samples[0]];
        *self.x = x_now;
        for i in 0..N_INPUTS {
            self.dx[i] = dx[i] + ddx[i] * h;
            self.ddx[i] = ddx[i];
        }
        *self.dx_fresh = [false; N_INPUTS];
    }
}

/// The values of a restored state that must be finite, in the order they are checked:
/// the inputs, their derivatives, their second derivatives (`x1`, `der(x1)`, `der(x1, 2)`).
pub fn check_finite(x: &PerInput<f64>, dx: &PerInput<f64>, ddx: &PerInput<f64>) -> Result<(), String> {
    let groups: [(&str, &str, &PerInput<f64>); 3] = [("", "", x), ("der(", ")", dx), ("der(", ", 2)", ddx)];
    for (pre, post, v) in groups {
        if let Some(i) = v.iter().position(|a| !a.is_finite()) {
            return Err(format!("{pre}{}{post} = {} is not finite", INPUT_NAMES[i], v[i]));
        }
    }
    Ok(())
}

/// The samples of a restored state: finite, most recent first, between the start time
/// and the time.
pub fn check_samples(samples: &[Option<(f64, PerInput<f64>)>; 2], start_time: f64, time: f64) -> Result<(), String> {
    let mut later = time;
    for (t, x) in samples.iter().flatten() {
        if !(t.is_finite() && x.iter().all(|v| v.is_finite())) {
            return Err("an input sample is not finite".into());
        }
        // a step shorter than the time's rounding leaves a sample at the time itself
        if *t < start_time - time_tol(start_time) || *t > later {
            return Err(format!("the input sample at t = {t:e} is not between the start time and the time {later:e} after it"));
        }
        later = *t;
    }
    if samples[0].is_none() && samples[1].is_some() {
        return Err("an older input sample without the last one".into());
    }
    Ok(())
}

/// The error of a rejected fmi2SetRealInputDerivatives (known value references, at least one
/// element rejected): the first in the array, per element a non-input, then the order, then
/// the value.
#[cold]
#[inline(never)]
fn derivative_error(vrs: &[u32], orders: &[i32], values: &[f64]) -> FmiError {
    for ((&vr, &o), &v) in vrs.iter().zip(orders).zip(values) {
        let info = vars::real_var(vr).expect("checked by the caller");
        if info.var.input().is_none() {
            return FmiError::arg(format!("{} is not an input: derivatives can only be set for {}", info.name, INPUT_NAMES.join(", ")));
        }
        if o != 1 && o != 2 {
            return FmiError::arg(format!(
                "derivative order {o} of {} is not supported: allowed orders 1 and 2 (canInterpolateInputs; order 2 is this FMU's extension, see its documentation)",
                info.name
            ));
        }
        if !v.is_finite() {
            return FmiError::arg(format!("derivative of {} = {v} is not usable: allowed a finite value", info.name));
        }
    }
    FmiError::internal("fmi2SetRealInputDerivatives: rejected without a reason (a bug of the FMU)")
}
