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
//!
//! Modules, along the fit's seams: `measurement` (the data, the CSV format), `objective`
//! (residuals, Jacobian, error model), `start` (start values and multi-start candidates),
//! `search` (screening, converging, choosing), `report` (statistics and the report). The
//! tolerances are in [`crate::tolerances`] (`FIT_*`), each with what it trades.

mod measurement;
mod objective;
mod report;
mod search;
mod start;

pub use measurement::{parse_csv, Measurement, Which};
pub use objective::NoiseModel;
pub use report::{linearised_std, FitReport, Undetermined, FIT_EXACT_RMS, FIT_MISFIT_AUTOCORRELATION, FIT_MISFIT_MIN_LINES};
pub use start::start_values;

use super::AnalysisError;
use crate::params::Params;
use nalgebra::DVector;
use objective::to_theta;
use report::report;
use search::{choose, converge, screen, Candidate};
use start::candidate_starts;

/// Options of [`fit`].
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FitOptions {
    /// start from these parameters only (otherwise [`start_values`])
    pub start: Option<Params>,
}

/// Fits the seven parameters to `data` (module doc) with the default error model
/// [`NoiseModel::ComplexRelative`]. Errors: no start point converges to finite values.
pub fn fit(data: &Measurement, opts: &FitOptions) -> Result<FitReport, AnalysisError> {
    fit_with(data, opts, NoiseModel::ComplexRelative)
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
