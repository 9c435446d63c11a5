//! Identification of `m, k1, k2, c1, c2, alpha1, alpha2` from a measured dynamic stiffness
//! spectrum (article Sec. 3: "model parameters are acquired from measured dynamic stiffness
//! spectra").
//!
//! **Data** (CSV, [`parse_csv`]): a header line naming the columns, then one row per
//! frequency. `f_hz` is required; then any of the pairs `k12_mag,k12_phase_deg`
//! (cross-point), `k11_mag,k11_phase_deg`, `k22_mag,k22_phase_deg` (driving points), in any
//! order: magnitudes in N/m, phases in degrees. Any one column is accepted (K11 or K22
//! alone determine all seven parameters; K12 alone cannot tell element 1 from element 2).
//! Lines starting with `#` and blank lines are ignored. `fractional-isolator spectrum
//! --for-fit` writes this format.
//!
//! **Fit quality**: a fit whose residuals are above rounding and systematic (lag-1
//! autocorrelation along frequency above [`FIT_MISFIT_AUTOCORRELATION`]) does not reach the
//! data's noise level: [`FitReport::warning`] says so and `reaches_noise_level` is false.
//!
//! **Objective**: for every row j and column K present, the complex log residual
//! `ln(K_model(i w_j) / K_data_j) = ln|K_model/K_data| + i (phase difference, wrapped)`,
//! real and imaginary parts as two residuals: relative magnitude error and phase error in
//! rad weigh the same. Bounded least squares by transform: `theta = (ln m, ln k1, ln k2,
//! ln c1, ln c2, logit alpha1, logit alpha2)`, unconstrained; Levenberg–Marquardt
//! (`levenberg-marquardt` crate, MINPACK) with the analytic Jacobian
//! `d ln K = sum_F e_F dF/F` over the factors `K12 = P1 P2 Z^-1`, `K11 = P1 (m s^2+P2) Z^-1`,
//! `K22 = P2 (m s^2+P1) Z^-1`.
//!
//! **Start** ([`start_values`]): `k0` from the lowest frequency (divided by the damping
//! factor implied by the low-frequency phase), the resonance `w_r^2 = (k1+k2)/m` from the
//! peak of |K|, the anti-resonance of K11 (`w_a^2 = k2/m`) or K22 (`w_a^2 = k1/m`) if
//! present to split k1/k2, and `c_i = r k_i` with r from the phase at the lowest frequency,
//! for a few trial alphas and k1/k2 ratios. With a cross-point and a driving-point column,
//! an algebraic start comes first (`algebraic_start`: `(K11-K12)/K12 = m s^2/P2` gives
//! P2/m line by line; noise-free data give the exact parameters). Multi-start: these plus
//! variants with unequal alphas and c split are screened by a short LM on <= 300 lines,
//! the best few converged on all lines (see [`fit_with`]).
//!
//! **Error model** ([`NoiseModel`]): unweighted in `ln K` (complex relative noise, the
//! default) or with the phase residual divided by |phase| (relative phase noise);
//! [`linearised_std`] gives the Cramér–Rao standard deviations for a grid.
//!
//! **Determinability** ([`FitReport`]): standard errors from the Jacobian at the solution
//! (`cov = sigma^2 (J^T J)^+`, sigma = the residuals' own rms, no floor), the
//! singular values of J, parameter correlations; a parameter with relative standard error
//! above `FIT_UNDETERMINED_REL_STD` or loading a singular direction is reported as not
//! determined. K12 is symmetric under swapping the elements ([`Params::swapped`]), which is
//! a discrete ambiguity the Jacobian cannot show: with K12 alone the report says so and
//! gives both candidates. Directions the data leave (nearly) free are pinned by weak
//! Tikhonov rows `FIT_PRIOR_ROW_WEIGHT (theta - theta_start)`; when every direction is
//! determined, a final pass without them removes their bias.

use super::AnalysisError;
use crate::params::Params;
use crate::stiffness::cpow;
use crate::tolerances::{FIT_EQUIVALENT_CHI2, FIT_SCREEN_KEEP, FIT_SCREEN_LINES, FIT_SCREEN_PATIENCE, FIT_PATIENCE, FIT_POLISH_MAX_MOVE, FIT_PRIOR_ROW_WEIGHT, FIT_SINGULAR_RATIO, FIT_TOL, FIT_UNDETERMINED_REL_STD};
use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
use nalgebra::{storage::Owned, DMatrix, DVector, Dyn};
use num_complex::Complex64;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;
use crate::elementary::{arg, exp, ln, norm, powf, sin_cos, tan};

/// rms residual below which a fit counts as exact (noise-free data fitted to rounding):
/// no misfit warning, whatever the residuals' correlation.
pub const FIT_EXACT_RMS: f64 = 1e-9;
/// Lag-1 residual autocorrelation above which the residuals are systematic, not noise
/// (white noise on n lines gives 0 +- 1/sqrt(n): 0.07 at 200 lines, so 0.5 is 7 sigma).
pub const FIT_MISFIT_AUTOCORRELATION: f64 = 0.5;
/// Fewest lines on which the autocorrelation is judged.
pub const FIT_MISFIT_MIN_LINES: usize = 20;

/// Which transfer function a column holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Which {
    K11,
    K12,
    K22,
}

impl Which {
    /// Column-name prefix.
    pub fn name(self) -> &'static str {
        match self {
            Which::K11 => "k11",
            Which::K12 => "k12",
            Which::K22 => "k22",
        }
    }
    const ALL: [Which; 3] = [Which::K11, Which::K12, Which::K22];
}

/// A measured spectrum: frequencies [Hz] (ascending) and one or more complex stiffness
/// columns [N/m].
#[derive(Debug, Clone, PartialEq)]
pub struct Measurement {
    pub f_hz: Vec<f64>,
    pub columns: Vec<(Which, Vec<Complex64>)>,
}

impl Measurement {
    /// From magnitude / phase columns; validates and sorts by frequency.
    pub fn new(f_hz: Vec<f64>, columns: Vec<(Which, Vec<Complex64>)>) -> Result<Measurement, AnalysisError> {
        let n = f_hz.len();
        if columns.is_empty() {
            return Err(AnalysisError::Data { line: 0, message: "no stiffness column (need k12_mag,k12_phase_deg and/or k11_*/k22_*)".into() });
        }
        for (w, c) in &columns {
            if c.len() != n {
                return Err(AnalysisError::Data { line: 0, message: format!("column {} has {} values for {} frequencies", w.name(), c.len(), n) });
            }
            if let Some(j) = c.iter().position(|v| !(v.re.is_finite() && v.im.is_finite()) || norm(*v) == 0.0) {
                return Err(AnalysisError::Data { line: 0, message: format!("{} at row {}: stiffness must be finite and nonzero", w.name(), j + 1) });
            }
        }
        if let Some(j) = f_hz.iter().position(|f| !(f.is_finite() && *f > 0.0)) {
            return Err(AnalysisError::Data { line: 0, message: format!("frequency {} at row {}: need finite f > 0 Hz", f_hz[j], j + 1) });
        }
        let npar = 7;
        if 2 * n * columns.len() < 2 * npar {
            return Err(AnalysisError::Data { line: 0, message: format!("{} frequencies x {} columns: too few data for 7 parameters (need at least 7 complex values)", n, columns.len()) });
        }
        let mut idx: Vec<usize> = (0..n).collect();
        idx.sort_by(|&a, &b| f_hz[a].total_cmp(&f_hz[b]));
        if idx.windows(2).any(|w| f_hz[w[0]] == f_hz[w[1]]) {
            return Err(AnalysisError::Data { line: 0, message: "repeated frequency".into() });
        }
        let f: Vec<f64> = idx.iter().map(|&i| f_hz[i]).collect();
        let columns = columns.into_iter().map(|(w, c)| (w, idx.iter().map(|&i| c[i]).collect())).collect();
        Ok(Measurement { f_hz: f, columns })
    }

    /// Synthesises the spectrum of `p` at `f_hz` for the listed transfer functions.
    pub fn synthesize(p: &Params, f_hz: &[f64], which: &[Which]) -> Result<Measurement, AnalysisError> {
        p.validate()?;
        let cols = which
            .iter()
            .map(|&w| (w, f_hz.iter().map(|&f| pick(&p.stiffness_hz(f), w)).collect()))
            .collect();
        Measurement::new(f_hz.to_vec(), cols)
    }

    pub fn column(&self, w: Which) -> Option<&[Complex64]> {
        self.columns.iter().find(|(c, _)| *c == w).map(|(_, v)| v.as_slice())
    }

    /// CSV in the format of [`parse_csv`].
    pub fn to_csv(&self) -> String {
        let mut s = String::from("f_hz");
        for (w, _) in &self.columns {
            s += &format!(",{0}_mag,{0}_phase_deg", w.name());
        }
        s.push('\n');
        for j in 0..self.f_hz.len() {
            s += &format!("{:.17e}", self.f_hz[j]);
            for (_, c) in &self.columns {
                s += &format!(",{:.17e},{:.17e}", norm(c[j]), arg(c[j]).to_degrees());
            }
            s.push('\n');
        }
        s
    }
}

fn pick(k: &crate::stiffness::Stiffness, w: Which) -> Complex64 {
    match w {
        Which::K11 => k.k11,
        Which::K12 => k.k12,
        Which::K22 => k.k22,
    }
}

/// Parses the CSV format of the module doc. Errors name the line and the problem.
pub fn parse_csv(text: &str) -> Result<Measurement, AnalysisError> {
    let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
    let (hline, header) = lines.next().ok_or(AnalysisError::Data { line: 0, message: "empty file: expected a header line such as f_hz,k12_mag,k12_phase_deg,k11_mag,k11_phase_deg".into() })?;
    let names: Vec<String> = header.split(',').map(|s| s.trim().to_ascii_lowercase()).collect();
    let pos = |n: &str| names.iter().position(|c| c == n);
    let fcol = pos("f_hz").ok_or(AnalysisError::Data { line: hline + 1, message: format!("header {header:?} has no f_hz column") })?;
    let allowed = ["f_hz", "k11_mag", "k11_phase_deg", "k12_mag", "k12_phase_deg", "k22_mag", "k22_phase_deg"];
    if let Some(bad) = names.iter().find(|n| !allowed.contains(&n.as_str())) {
        return Err(AnalysisError::Data { line: hline + 1, message: format!("unknown column {bad:?}; allowed: {}", allowed.join(", ")) });
    }
    for n in allowed {
        if names.iter().filter(|c| *c == n).count() > 1 {
            return Err(AnalysisError::Data { line: hline + 1, message: format!("column {n} appears twice") });
        }
    }
    let mut cols = Vec::new();
    for w in Which::ALL {
        let (m, p) = (pos(&format!("{}_mag", w.name())), pos(&format!("{}_phase_deg", w.name())));
        match (m, p) {
            (Some(m), Some(p)) => cols.push((w, m, p)),
            (None, None) => {}
            _ => return Err(AnalysisError::Data { line: hline + 1, message: format!("{0}_mag and {0}_phase_deg must both be present", w.name()) }),
        }
    }
    let mut f = Vec::new();
    let mut data: Vec<Vec<Complex64>> = vec![Vec::new(); cols.len()];
    for (ln, l) in lines {
        let cells: Vec<&str> = l.split(',').map(|s| s.trim()).collect();
        if cells.len() != names.len() {
            return Err(AnalysisError::Data { line: ln + 1, message: format!("{} fields, header has {}", cells.len(), names.len()) });
        }
        let num = |i: usize| -> Result<f64, AnalysisError> {
            let v: f64 = cells[i].parse().map_err(|_| AnalysisError::Data { line: ln + 1, message: format!("{}: {:?} is not a number", names[i], cells[i]) })?;
            if !v.is_finite() {
                return Err(AnalysisError::Data { line: ln + 1, message: format!("{}: {v} is not finite", names[i]) });
            }
            Ok(v)
        };
        let fv = num(fcol)?;
        if fv <= 0.0 {
            return Err(AnalysisError::Data { line: ln + 1, message: format!("f_hz = {fv}: need f > 0") });
        }
        f.push(fv);
        for (k, &(w, mi, pi)) in cols.iter().enumerate() {
            let mag = num(mi)?;
            if mag <= 0.0 {
                return Err(AnalysisError::Data { line: ln + 1, message: format!("{}_mag = {mag}: need a magnitude > 0 N/m", w.name()) });
            }
            data[k].push(Complex64::from_polar(mag, num(pi)?.to_radians()));
        }
    }
    Measurement::new(f, cols.iter().map(|c| c.0).zip(data).collect())
}

// ---------------------------------------------------------------- model and Jacobian

fn to_theta(p: &Params) -> [f64; 7] {
    let lg = |a: f64| ln(a / (1.0 - a));
    [ln(p.m), ln(p.k1), ln(p.k2), ln(p.c1), ln(p.c2), lg(p.alpha1), lg(p.alpha2)]
}

fn from_theta(t: &[f64]) -> Params {
    // the clamps keep every image valid (alpha strictly inside (0, 1), no overflow)
    let sg = |x: f64| 1.0 / (1.0 + exp(-x.clamp(-30.0, 30.0)));
    let ex = |x: f64| exp(x.clamp(-600.0, 600.0));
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
    let chain = [p.m, p.k1, p.k2, p.c1, p.c2, p.alpha1 * (1.0 - p.alpha1), p.alpha2 * (1.0 - p.alpha2)];
    let mut g = [z0; 7];
    for i in 0..7 {
        g[i] = (da[i] / fa + db[i] / fb - dz[i] / z) * chain[i];
    }
    (lnk, g)
}

fn wrap(x: f64) -> f64 {
    let y = (x + PI).rem_euclid(2.0 * PI) - PI;
    if y == -PI { PI } else { y }
}

struct Problem<'a> {
    data: &'a Measurement,
    ln_data: Vec<Vec<Complex64>>,
    theta: DVector<f64>,
    /// weak Tikhonov rows `w (theta - theta0)` that pin directions the data leave free
    prior: Option<([f64; 7], f64)>,
    /// weight of each phase residual (per column, per row; magnitude rows weigh 1)
    phase_w: Vec<Vec<f64>>,
}

impl<'a> Problem<'a> {
    fn new(data: &'a Measurement, start: &Params, noise: NoiseModel) -> Self {
        let ln_data = data.columns.iter().map(|(_, c)| c.iter().map(|v| ln(*v)).collect()).collect();
        let phase_w = data.columns.iter().map(|(_, c)| c.iter().map(|v| noise.phase_weight(arg(*v))).collect()).collect();
        Problem { data, ln_data, theta: DVector::from_row_slice(&to_theta(start)), prior: None, phase_w }
    }
    /// rms of the data residuals (no prior rows) at theta
    fn data_rms(&self, theta: &[f64]) -> f64 {
        let n = 2 * self.data.f_hz.len() * self.data.columns.len();
        self.eval(theta, false).map_or(f64::INFINITY, |(r, _)| (r.rows(0, n).norm_squared() / n as f64).sqrt())
    }
    fn m(&self) -> usize {
        2 * self.data.f_hz.len() * self.data.columns.len() + if self.prior.is_some() { 7 } else { 0 }
    }
    fn eval(&self, theta: &[f64], want_jac: bool) -> Option<(DVector<f64>, Option<DMatrix<f64>>)> {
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

// ---------------------------------------------------------------- start values

/// Candidate start points (module doc).
pub fn start_values(data: &Measurement) -> Vec<Params> {
    let f = &data.f_hz;
    let n = f.len();
    let main = data.column(Which::K12).or(data.column(Which::K11)).or(data.column(Which::K22)).expect("validated: one column");
    let w0 = 2.0 * PI * f[0];
    let k_low = main[0];
    let phi = arg(k_low).clamp(1e-4, 1.2);
    // peak of |K| (the first resonance), on any column
    let jmax = (0..n).max_by(|&a, &b| norm(main[a]).total_cmp(&norm(main[b]))).unwrap_or(n - 1);
    let wr = if jmax + 1 == n { 2.0 * PI * f[n - 1] * 1.2 } else { 2.0 * PI * f[jmax] };
    // anti-resonance from a driving point: minimum of |K11| (w_a^2 = k2/m) or |K22| (k1/m)
    let anti = |w: Which| -> Option<f64> {
        let c = data.column(w)?;
        let j = (0..n).filter(|&j| 2.0 * PI * f[j] < wr).min_by(|&a, &b| norm(c[a]).total_cmp(&norm(c[b])))?;
        if j == 0 || j + 1 >= n || 2.0 * PI * f[j] >= 0.95 * wr { None } else { Some(2.0 * PI * f[j]) }
    };
    let mut ratios: Vec<f64> = Vec::new(); // k1/k2
    if let Some(wa) = anti(Which::K11) {
        // k2 = m wa^2, k1 + k2 = m wr^2 => k1/k2 = wr^2/wa^2 - 1
        ratios.push(wr * wr / (wa * wa) - 1.0);
    }
    if let Some(wa) = anti(Which::K22) {
        ratios.push(1.0 / (wr * wr / (wa * wa) - 1.0));
    }
    ratios.retain(|r| r.is_finite() && *r > 0.0);
    for r in [1.5, 1.0 / 1.5, 4.0, 0.25] {
        ratios.push(r);
    }
    let mut out = Vec::new();
    for &alpha in &[0.15, 0.3, 0.06, 0.5] {
        let (sn, cs) = sin_cos(0.5 * PI * alpha);
        let tp = tan(phi);
        let mut rwa = tp / (sn - tp * cs); // r w^alpha from tan(phi)
        if !(rwa.is_finite() && rwa > 0.0) {
            rwa = 0.1;
        }
        let damp = norm(Complex64::new(1.0 + rwa * cs, rwa * sn));
        let k0 = norm(k_low) / damp;
        let r = rwa / powf(w0, alpha);
        for &q in &ratios {
            let k2 = k0 * (1.0 + q) / q;
            let k1 = q * k2;
            let m = (k1 + k2) / (wr * wr);
            let p = Params { m, k1, k2, c1: r * k1, c2: r * k2, alpha1: alpha, alpha2: alpha * 1.02 };
            if p.validate().is_ok() {
                out.push(p);
            }
        }
    }
    out
}

// ---------------------------------------------------------------- the fit

/// A parameter the data do not determine, and why.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Undetermined {
    pub name: String,
    pub reason: String,
}

/// Options of [`fit`].
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FitOptions {
    /// start from these parameters only (otherwise [`start_values`])
    pub start: Option<Params>,
}

/// The result of [`fit`].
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
            NoiseModel::RelativePhase { floor_rad } => 1.0 / phase.abs().max(floor_rad).max(1e-300),
        }
    }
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
    let mut out = [0.0; 7];
    for i in 0..7 {
        let chain = match i {
            5 => 1.0 - truth.alpha1,
            6 => 1.0 - truth.alpha2,
            _ => 1.0,
        };
        out[i] = level * cov[(i, i)].sqrt() * chain;
    }
    Ok(out)
}

/// Every `k`-th line so that at most `max_lines` remain (always keeps the first and last).
fn decimate(data: &Measurement, max_lines: usize) -> Measurement {
    let n = data.f_hz.len();
    if n <= max_lines {
        return data.clone();
    }
    let idx: Vec<usize> = (0..max_lines).map(|i| ((i as f64) * (n - 1) as f64 / (max_lines - 1) as f64).round() as usize).collect();
    Measurement { f_hz: idx.iter().map(|&i| data.f_hz[i]).collect(), columns: data.columns.iter().map(|(w, c)| (*w, idx.iter().map(|&i| c[i]).collect())).collect() }
}

/// Weighted fit of `v_j ~ k + c s_j^a` (real k, c >= 0, 0 < a < 1) in relative terms:
/// minimises sum w_j^2 |(k + c s^a)/v_j - 1|^2; linear in (k, c) for fixed a, a by a scan
/// and golden section. Returns (k, c, a, cost).
fn fit_law(ls: &[Complex64], v: &[Complex64], w: &[f64]) -> (f64, f64, f64, f64) {
    let inv: Vec<Complex64> = v.iter().map(|x| 1.0 / x).collect();
    let solve = |a: f64| -> (f64, f64, f64) {
        // rows: w (k u_j + c t_j) ~ w, u = 1/v, t = s^a/v (complex -> two real rows)
        let (mut a11, mut a12, mut a22, mut b1, mut b2, mut bb) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        for j in 0..v.len() {
            let u = inv[j] * w[j];
            let t = exp(ls[j] * a) * inv[j] * w[j];
            let y = w[j];
            a11 += u.norm_sqr();
            a12 += u.re * t.re + u.im * t.im;
            a22 += t.norm_sqr();
            b1 += u.re * y;
            b2 += t.re * y;
            bb += y * y;
        }
        let cost = |k: f64, c: f64| bb - 2.0 * (k * b1 + c * b2) + k * k * a11 + 2.0 * k * c * a12 + c * c * a22;
        let det = a11 * a22 - a12 * a12;
        let (mut k, mut c) = ((b1 * a22 - b2 * a12) / det, (a11 * b2 - a12 * b1) / det);
        if !(k.is_finite() && c.is_finite()) || k <= 0.0 || c <= 0.0 {
            // boundary: one of them at (nearly) zero
            let ko = (b1 / a11).max(1e-300);
            let co = (b2 / a22).max(1e-300);
            let (ck, cc) = (cost(ko, 0.0), cost(0.0, co));
            if ck <= cc {
                k = ko;
                c = ko * 1e-9;
            } else {
                c = co;
                k = co * 1e-9;
            }
        }
        (k, c, cost(k, c).max(0.0))
    };
    let na = 49;
    let mut best = (0usize, f64::INFINITY);
    let grid: Vec<f64> = (0..na).map(|i| 0.01 + 0.98 * i as f64 / (na - 1) as f64).collect();
    for (i, &a) in grid.iter().enumerate() {
        let c = solve(a).2;
        if c < best.1 {
            best = (i, c);
        }
    }
    let a = golden_min(|x| solve(x).2, grid[best.0.saturating_sub(1)], grid[(best.0 + 1).min(na - 1)], 40);
    let (k, c, cost) = solve(a);
    (k, c, a, cost)
}

/// Golden-section search for the minimum of `f` on `[lo, hi]` (`iters` reductions by 0.618);
/// returns the midpoint of the final bracket.
fn golden_min(f: impl Fn(f64) -> f64, mut lo: f64, mut hi: f64, iters: usize) -> f64 {
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let (mut x1, mut x2) = (hi - g * (hi - lo), lo + g * (hi - lo));
    let (mut f1, mut f2) = (f(x1), f(x2));
    for _ in 0..iters {
        if f1 <= f2 {
            hi = x2;
            x2 = x1;
            f2 = f1;
            x1 = hi - g * (hi - lo);
            f1 = f(x1);
        } else {
            lo = x1;
            x1 = x2;
            f1 = f2;
            x2 = lo + g * (hi - lo);
            f2 = f(x2);
        }
    }
    0.5 * (lo + hi)
}

/// Algebraic start from a cross-point and a driving-point column (variable projection):
/// `(K11 - K12)/K12 = m s^2/P2` gives `P2/m` at every line directly, fitted by
/// `k2/m + (c2/m) s^a2`; then for trial m, `P1 = K12 (m s^2 + P2)/(P2 - K12)` is fitted by
/// `k1 + c1 s^a1` and m is chosen by a scan + golden section on that fit's cost. With K22
/// instead of K11 the same with the elements' roles exchanged. Noise-free data give the
/// exact parameters (up to the 1-D searches' resolution); noisy data a start near them.
fn algebraic_start(data: &Measurement) -> Option<Params> {
    let k12 = data.column(Which::K12)?;
    let (kd, swap) = match (data.column(Which::K11), data.column(Which::K22)) {
        (Some(c), _) => (c, false),
        (None, Some(c)) => (c, true),
        _ => return None,
    };
    let s: Vec<Complex64> = data.f_hz.iter().map(|f| Complex64::new(0.0, 2.0 * PI * f)).collect();
    let ls: Vec<Complex64> = s.iter().map(|x| ln(*x)).collect();
    let n = s.len();
    // q = P_other/m = s^2/r, r = (Kd - K12)/K12; relative error of q ~ noise/|r|
    let mut q = Vec::with_capacity(n);
    let mut wq = Vec::with_capacity(n);
    for j in 0..n {
        let r = (kd[j] - k12[j]) / k12[j];
        q.push(s[j] * s[j] / r);
        wq.push(norm(r) / (1.0 + norm(r)));
    }
    if q.iter().any(|v| !(v.re.is_finite() && v.im.is_finite()) || norm(*v) == 0.0) {
        return None;
    }
    let (kq, cq, aq, _) = fit_law(&ls, &q, &wq);
    let k0e = norm(k12[0]);
    let cost_m = |lnm: f64| -> (f64, (f64, f64, f64)) {
        let m = exp(lnm);
        let mut p1 = Vec::with_capacity(n);
        let mut w = Vec::with_capacity(n);
        for j in 0..n {
            let p2 = m * (kq + cq * exp(ls[j] * aq));
            let v = k12[j] * (m * s[j] * s[j] + p2) / (p2 - k12[j]);
            if !(v.re.is_finite() && v.im.is_finite()) || norm(v) == 0.0 {
                return (f64::INFINITY, (0.0, 0.0, 0.0));
            }
            p1.push(v);
            w.push(norm((p2 - k12[j]) / p2).min(1.0));
        }
        let (k, c, a, cost) = fit_law(&ls, &p1, &w);
        (cost, (k, c, a))
    };
    // m > k0/kq (k2 = m kq > k0); scan ln m over three decades above that
    let lo = ln(k0e / kq * 0.5);
    let nm = 90;
    let grid: Vec<f64> = (0..nm).map(|i| lo + (3.0 * ln(10f64)) * i as f64 / (nm - 1) as f64).collect();
    let costs: Vec<f64> = grid.iter().map(|&x| cost_m(x).0).collect();
    let ib = (0..nm).min_by(|&a, &b| costs[a].total_cmp(&costs[b]))?;
    if !costs[ib].is_finite() {
        return None;
    }
    let lnm = golden_min(|x| cost_m(x).0, grid[ib.saturating_sub(1)], grid[(ib + 1).min(nm - 1)], 50);
    let (_, (k1, c1, a1)) = cost_m(lnm);
    let m = exp(lnm);
    let p = Params { m, k1, k2: m * kq, c1: c1.max(k1 * 1e-9), c2: (m * cq).max(m * kq * 1e-9), alpha1: a1, alpha2: aq };
    let p = if swap { p.swapped() } else { p };
    p.validate().ok().map(|_| p)
}

/// Multi-start candidates: the algebraic start (when a cross-point and a driving-point
/// column are present), the [`start_values`], and for each of the latter variants with
/// unequal damping laws (alpha pairs (a/2, 2a) and (2a, a/2), the c split 1:4 and 4:1).
fn candidate_starts(data: &Measurement) -> Vec<(Params, bool)> {
    let mut out = Vec::new();
    if let Some(p) = algebraic_start(data) {
        out.push((p, true));
    }
    let base = start_values(data);
    for p in &base {
        out.push((*p, true));
    }
    for p in base {
        let a = p.alpha1;
        for (a1, a2) in [(0.5 * a, (2.0 * a).min(0.9)), ((2.0 * a).min(0.9), 0.5 * a)] {
            out.push((Params { alpha1: a1, alpha2: a2, ..p }, false));
        }
        for f in [0.25f64, 4.0] {
            out.push((Params { c1: p.c1 * f.sqrt(), c2: p.c2 / f.sqrt(), ..p }, false));
        }
    }
    out.retain(|p| p.0.validate().is_ok());
    out
}

/// Fits the seven parameters to `data` (module doc) with the default error model
/// [`NoiseModel::ComplexRelative`]. Errors: no start point converges to finite values.
pub fn fit(data: &Measurement, opts: &FitOptions) -> Result<FitReport, AnalysisError> {
    fit_with(data, opts, NoiseModel::ComplexRelative)
}

/// An end point of the multi-start search.
#[derive(Clone)]
struct Candidate {
    /// rms of the data residuals (no prior rows) at `theta`
    rms: f64,
    /// transformed parameters reached
    theta: DVector<f64>,
    /// the start point it came from
    start: Params,
    /// a primary start (algebraic or [`start_values`]) rather than a variant of one
    primary: bool,
    /// the optimiser's termination at the last accepted stage
    termination: String,
}

/// [`fit`] with the residuals weighted for the error model `noise`.
///
/// Strategy: every candidate start (or `opts.start`) is run through a short regularised
/// LM on at most `FIT_SCREEN_LINES` lines ([`screen`]); the `FIT_SCREEN_KEEP` best end
/// points (by data residual) are then converged on all lines, regularised and then with the
/// prior weight continued to zero ([`converge`]); the best final data residual wins
/// ([`choose`]).
pub fn fit_with(data: &Measurement, opts: &FitOptions, noise: NoiseModel) -> Result<FitReport, AnalysisError> {
    let starts = match opts.start {
        Some(p) => {
            p.validate()?;
            vec![(p, true)]
        }
        None => candidate_starts(data),
    };
    let screened = if starts.len() > 1 {
        screen(data, &starts, noise)
    } else {
        vec![Candidate { rms: 0.0, theta: DVector::from_row_slice(&to_theta(&starts[0].0)), start: starts[0].0, primary: true, termination: String::new() }]
    };
    let finals: Vec<Candidate> = screened.iter().filter_map(|c| converge(data, c, noise)).collect();
    let best = choose(data, finals)?;
    report(data, best, noise, starts.len())
}

/// Stage 1: a short regularised LM from every start on a decimated spectrum; returns the
/// `FIT_SCREEN_KEEP` best end points and the best primary one in any case.
fn screen(data: &Measurement, starts: &[(Params, bool)], noise: NoiseModel) -> Vec<Candidate> {
    let sub = decimate(data, FIT_SCREEN_LINES);
    let lm_s = LevenbergMarquardt::new().with_ftol(1e-10).with_xtol(1e-10).with_gtol(1e-12).with_patience(FIT_SCREEN_PATIENCE);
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
fn converge(data: &Measurement, c: &Candidate, noise: NoiseModel) -> Option<Candidate> {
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
    for &wt in &[FIT_PRIOR_ROW_WEIGHT * 0.1, FIT_PRIOR_ROW_WEIGHT * 0.01, FIT_PRIOR_ROW_WEIGHT * 1e-4, 0.0] {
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
fn choose(data: &Measurement, mut finals: Vec<Candidate>) -> Result<Candidate, AnalysisError> {
    let nres = (2 * data.f_hz.len() * data.columns.len()) as f64;
    let imin = (0..finals.len()).min_by(|&a, &b| finals[a].rms.total_cmp(&finals[b].rms)).ok_or_else(|| AnalysisError::Numerical("no start point led to a finite fit".into()))?;
    let ssr_min = finals[imin].rms.powi(2) * nres;
    let var = ssr_min / (nres - 7.0).max(1.0);
    let pick = (0..finals.len())
        .filter(|&i| finals[i].primary && finals[i].rms.powi(2) * nres <= ssr_min + FIT_EQUIVALENT_CHI2 * var)
        .min_by(|&a, &b| finals[a].rms.total_cmp(&finals[b].rms))
        .unwrap_or(imin);
    Ok(finals.swap_remove(pick))
}

/// The report of the chosen end point: statistics ([`assess`]), the K12-only ambiguity,
/// the misfit warning.
fn report(data: &Measurement, best: Candidate, noise: NoiseModel, starts_tried: usize) -> Result<FitReport, AnalysisError> {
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

fn pol_rms(data: &Measurement, st: &Params, noise: NoiseModel, theta: &[f64]) -> f64 {
    Problem::new(data, st, noise).data_rms(theta)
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
        let inv = if s > smax * 1e-14 { sigma * sigma / (s * s) } else { 1e300 };
        cov += (&v * v.transpose()) * inv;
    }
    let chain_rel = |i: usize| match i {
        5 => 1.0 - params.alpha1,
        6 => 1.0 - params.alpha2,
        _ => 1.0,
    };
    let mut rel_std = [0.0; 7];
    for i in 0..7 {
        rel_std[i] = cov[(i, i)].sqrt() * chain_rel(i);
    }
    let correlation: Vec<Vec<f64>> = (0..7).map(|i| (0..7).map(|j| cov[(i, j)] / (cov[(i, i)] * cov[(j, j)]).sqrt()).collect()).collect();
    let mut undetermined = Vec::new();
    for i in 0..7 {
        let mut why = Vec::new();
        if rel_std[i].is_nan() || rel_std[i] > FIT_UNDETERMINED_REL_STD {
            if rel_std[i] > 1e100 {
                why.push("relative standard error unbounded (the parameter moves along an exact null direction of the Jacobian)".to_string());
            } else {
                why.push(format!("relative standard error {:.3e} (> {})", rel_std[i], FIT_UNDETERMINED_REL_STD));
            }
        }
        for &(s, k) in &sv {
            if s < smax * FIT_SINGULAR_RATIO && vt[(k, i)].abs() > 0.3 {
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

#[cfg(test)]
mod tests {
    use super::*;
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
