//! The objective: the complex log residuals in the transformed parameters theta, their
//! analytic Jacobian and the error model that weights them.

use super::measurement::{Measurement, Which};
use crate::elementary::{arg, exp, ln};
use crate::params::Params;
use crate::stiffness::cpow;
use crate::tolerances::{FIT_LN_CLAMP, FIT_LOGIT_CLAMP, FIT_TINY};
use levenberg_marquardt::LeastSquaresProblem;
use nalgebra::{storage::Owned, DMatrix, DVector, Dyn};
use num_complex::Complex64;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

// ---------------------------------------------------------------- model and Jacobian

pub(super) fn to_theta(p: &Params) -> [f64; 7] {
    let lg = |a: f64| ln(a / (1.0 - a));
    [ln(p.m), ln(p.k1), ln(p.k2), ln(p.c1), ln(p.c2), lg(p.alpha1), lg(p.alpha2)]
}

pub(super) fn from_theta(t: &[f64]) -> Params {
    // the clamps keep every image valid (alpha strictly inside (0, 1), no overflow)
    let sg = |x: f64| 1.0 / (1.0 + exp(-x.clamp(-FIT_LOGIT_CLAMP, FIT_LOGIT_CLAMP)));
    let ex = |x: f64| exp(x.clamp(-FIT_LN_CLAMP, FIT_LN_CLAMP));
    Params { m: ex(t[0]), k1: ex(t[1]), k2: ex(t[2]), c1: ex(t[3]), c2: ex(t[4]), alpha1: sg(t[5]), alpha2: sg(t[6]) }
}

/// `ln K` and `d ln K / d theta` for one transfer function at `s`.
fn log_k_and_grad(p: &Params, s: Complex64, w: Which) -> (Complex64, [Complex64; 7]) {
    let z0 = Complex64::new(0.0, 0.0);
    let s2 = s * s;
    let ls = ln(s);
    let sa1 = cpow(s, p.alpha1);
    let sa2 = cpow(s, p.alpha2);
    let p1 = p.k1 + p.c1 * sa1;
    let p2 = p.k2 + p.c2 * sa2;
    let q1 = p.m * s2 + p1;
    let q2 = p.m * s2 + p2;
    let z = q1 + p2;
    // raw derivatives d/d(m,k1,k2,c1,c2,a1,a2)
    let dp1 = [z0, 1.0.into(), z0, sa1, z0, p.c1 * sa1 * ls, z0];
    let dp2 = [z0, z0, 1.0.into(), z0, sa2, z0, p.c2 * sa2 * ls];
    let mut dq1 = dp1;
    dq1[0] = s2;
    let mut dq2 = dp2;
    dq2[0] = s2;
    let mut dz = [z0; 7];
    for i in 0..7 {
        dz[i] = dp1[i] + dp2[i];
    }
    dz[0] = s2;
    let (fa, da, fb, db) = match w {
        Which::K12 => (p1, dp1, p2, dp2),
        Which::K11 => (p1, dp1, q2, dq2),
        Which::K22 => (p2, dp2, q1, dq1),
    };
    let lnk = ln(fa) + ln(fb) - ln(z);
    // d p / d theta: p for the logarithms, alpha (1 - alpha) for the logits
    let chain = [p.m, p.k1, p.k2, p.c1, p.c2, p.alpha1 * (1.0 - p.alpha1), p.alpha2 * (1.0 - p.alpha2)];
    let mut g = [z0; 7];
    for i in 0..7 {
        g[i] = (da[i] / fa + db[i] / fb - dz[i] / z) * chain[i];
    }
    (lnk, g)
}

/// The factors that turn the standard deviations of theta into relative standard deviations
/// of the parameters, `sigma_p / p = factor * sigma_theta` (Params::NAMES order): 1 for the
/// logarithms (`d ln p = dp/p`), `1 - alpha` for the logits (`d alpha = alpha (1 - alpha)
/// d logit alpha`, divided by alpha).
pub(super) fn relative_std_factors(p: &Params) -> [f64; 7] {
    [1.0, 1.0, 1.0, 1.0, 1.0, 1.0 - p.alpha1, 1.0 - p.alpha2]
}

fn wrap(x: f64) -> f64 {
    let y = (x + PI).rem_euclid(2.0 * PI) - PI;
    if y == -PI { PI } else { y }
}

pub(super) struct Problem<'a> {
    pub(super) data: &'a Measurement,
    pub(super) ln_data: Vec<Vec<Complex64>>,
    pub(super) theta: DVector<f64>,
    /// weak Tikhonov rows `w (theta - theta0)` that pin directions the data leave free
    pub(super) prior: Option<([f64; 7], f64)>,
    /// weight of each phase residual (per column, per row; magnitude rows weigh 1)
    phase_w: Vec<Vec<f64>>,
}

impl<'a> Problem<'a> {
    pub(super) fn new(data: &'a Measurement, start: &Params, noise: NoiseModel) -> Self {
        let ln_data = data.columns.iter().map(|(_, c)| c.iter().map(|v| ln(*v)).collect()).collect();
        let phase_w = data.columns.iter().map(|(_, c)| c.iter().map(|v| noise.phase_weight(arg(*v))).collect()).collect();
        Problem { data, ln_data, theta: DVector::from_row_slice(&to_theta(start)), prior: None, phase_w }
    }
    /// rms of the data residuals (no prior rows) at theta
    pub(super) fn data_rms(&self, theta: &[f64]) -> f64 {
        let n = 2 * self.data.f_hz.len() * self.data.columns.len();
        self.eval(theta, false).map_or(f64::INFINITY, |(r, _)| (r.rows(0, n).norm_squared() / n as f64).sqrt())
    }
    fn m(&self) -> usize {
        2 * self.data.f_hz.len() * self.data.columns.len() + if self.prior.is_some() { 7 } else { 0 }
    }
    pub(super) fn eval(&self, theta: &[f64], want_jac: bool) -> Option<(DVector<f64>, Option<DMatrix<f64>>)> {
        let p = from_theta(theta);
        if p.validate().is_err() {
            return None;
        }
        let m = self.m();
        let mut r = DVector::zeros(m);
        let mut jac = if want_jac { Some(DMatrix::zeros(m, 7)) } else { None };
        let mut row = 0;
        for (k, (w, _)) in self.data.columns.iter().enumerate() {
            for (j, &f) in self.data.f_hz.iter().enumerate() {
                let s = Complex64::new(0.0, 2.0 * PI * f);
                let (lnk, g) = log_k_and_grad(&p, s, *w);
                let d = lnk - self.ln_data[k][j];
                let pw = self.phase_w[k][j];
                r[row] = d.re;
                r[row + 1] = pw * wrap(d.im);
                if let Some(jm) = jac.as_mut() {
                    for i in 0..7 {
                        jm[(row, i)] = g[i].re;
                        jm[(row + 1, i)] = pw * g[i].im;
                    }
                }
                row += 2;
            }
        }
        if let Some((t0, w)) = self.prior {
            for i in 0..7 {
                r[row + i] = w * (theta[i] - t0[i]);
                if let Some(jm) = jac.as_mut() {
                    jm[(row + i, i)] = w;
                }
            }
        }
        if r.iter().any(|v| !v.is_finite()) {
            return None;
        }
        Some((r, jac))
    }
}

impl<'a> LeastSquaresProblem<f64, Dyn, Dyn> for Problem<'a> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, Dyn>;
    type ParameterStorage = Owned<f64, Dyn>;
    fn set_params(&mut self, x: &DVector<f64>) {
        self.theta.copy_from(x);
    }
    fn params(&self) -> DVector<f64> {
        self.theta.clone()
    }
    fn residuals(&self) -> Option<DVector<f64>> {
        self.eval(self.theta.as_slice(), false).map(|(r, _)| r)
    }
    fn jacobian(&self) -> Option<DMatrix<f64>> {
        self.eval(self.theta.as_slice(), true).and_then(|(_, j)| j)
    }
}

/// The measurement-error model the residuals are weighted for (generalised least squares:
/// each residual divided by its standard deviation, up to the common noise level).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub enum NoiseModel {
    /// relative error of the complex value: `K (1 + eps (g1 + i g2))`, i.e. the same
    /// standard deviation for the relative magnitude error and the phase error in rad
    /// (the default; unweighted least squares in `ln K`)
    #[default]
    ComplexRelative,
    /// relative errors of magnitude and of the phase angle: `|K| (1 + eps g1)`,
    /// `phase (1 + eps g2)`; the phase residual is divided by `max(|phase|, floor_rad)`
    RelativePhase { floor_rad: f64 },
}

impl NoiseModel {
    fn phase_weight(self, phase: f64) -> f64 {
        match self {
            NoiseModel::ComplexRelative => 1.0,
            NoiseModel::RelativePhase { floor_rad } => 1.0 / phase.abs().max(floor_rad).max(FIT_TINY),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::elementary::norm;
    #[test]
    fn jacobian_matches_differences() {
        let p = Params { alpha2: 0.3, k2: 1.0e6, ..Params::default() };
        let th = to_theta(&p);
        for w in Which::ALL {
            for &f in &[0.3, 50.0, 700.0] {
                let s = Complex64::new(0.0, 2.0 * PI * f);
                let (_, g) = log_k_and_grad(&p, s, w);
                for i in 0..7 {
                    let h = 1e-6;
                    let mut a = th;
                    a[i] += h;
                    let mut b = th;
                    b[i] -= h;
                    let num = (log_k_and_grad(&from_theta(&a), s, w).0 - log_k_and_grad(&from_theta(&b), s, w).0) / (2.0 * h);
                    assert!(norm(num - g[i]) < 1e-6 * (1.0 + norm(g[i])), "{w:?} f={f} i={i}: {num} vs {}", g[i]);
                }
            }
        }
    }
}
