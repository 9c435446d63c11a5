//! The numerical tolerances of the project: every stopping rule, switch point between two
//! formulas and iteration cap that trades accuracy against work, with what it trades and
//! how it was chosen. Not here: constants that belong to an algorithm rather than to an
//! accuracy choice (the Lanczos coefficients, Lentz's 1e-300 guard, the Armijo factor of
//! the damped Newton method, quadrature nodes), which stay beside their code, and the
//! stepper's own constants in src/stepper (`RECENT`, `CORRECTION_LEN`, `START_LEN`,
//! `MAX_HORIZON_STEPS` and the slacks of `isolator.rs` / `interpolation.rs`), documented
//! where they are defined. The test bounds are in the tests, one table per file.

/// Newton's method for the zero of Z: relative step size at which it stops.
pub const NEWTON_REL_TOL: f64 = 1e-15;
/// Newton's method: iteration cap per continuation stage.
pub const NEWTON_MAX_ITER: usize = 60;
/// Newton's method: a converged root is accepted when `|Z(s)| / (m |s|^2 + k1 + k2)` is
/// below this (the relative size of Z's terms; rounding gives ~1e-16).
pub const NEWTON_ACCEPT_RESIDUAL: f64 = 1e-10;
/// Newton's method: when the damped step has shrunk below `NEWTON_MIN_DAMPING`, the
/// iterate is taken as the root only if its relative residual is below this.
pub const NEWTON_STALL_RESIDUAL: f64 = 1e-12;
/// Newton's method: smallest damping factor of the step before giving up.
pub const NEWTON_MIN_DAMPING: f64 = 1e-6;
/// Root continuation in c (0 -> c): smallest continuation step before giving up (the root
/// approaches the cut or leaves the sheet).
pub const ROOT_CONTINUATION_MIN_STEP: f64 = 1e-7;
/// Root continuation: a root with `arg lambda >= pi (1 - this)` is on the cut, not above it.
pub const ROOT_ARG_MARGIN: f64 = 1e-9;

// special functions (src/special.rs)
/// 1F1(1; b; z): radius below which it is summed as a power series (plain or
/// Kummer-transformed); terms grow at most like |z|^n/n! there.
pub const HYP1F1_SERIES_RADIUS: f64 = 1.0;
/// 1F1(1; b; z): radius (plus 2b) above which the asymptotic split is used (its truncation
/// error is ~ e^{-|z|}, < 2e-22 there).
pub const HYP1F1_ASYMPTOTIC_RADIUS: f64 = 50.0;
/// 1F1(1; b; z): near the negative real axis, (Im z)^2 <= 2 KUMMER_LOSS |Re z|, the Kummer
/// series loses at most a factor e^KUMMER_LOSS to cancellation and is used instead of the
/// continued fraction (which converges slowly there).
pub const HYP1F1_KUMMER_LOSS: f64 = 2.5;
/// 1F1(1; b; z): a series stops when its term is below this fraction of the sum (below
/// half an ulp: the sum no longer changes).
pub const HYP1F1_SERIES_REL_TOL: f64 = 1e-17;
/// 1F1(1; b; z): the continued fraction stops when a convergent changes by less than this.
pub const HYP1F1_CF_REL_TOL: f64 = 1e-16;
/// 1F1(1; b; z): cap on series terms (|z| < 50 + 2b needs < 300).
pub const HYP1F1_MAX_TERMS: usize = 4000;
/// 1F1(1; b; z): cap on continued-fraction levels.
pub const HYP1F1_MAX_CF_ITER: usize = 20000;
/// phi1(z) = (e^z - 1)/z: below this |z| the Taylor series 1 + z/2 + z^2/6 (error |z|^3/24
/// < 5e-17) instead of expm1(z)/z.
pub const PHI1_TAYLOR_RADIUS: f64 = 1e-5;
/// Gauss–Legendre nodes: Newton's method on P_n stops at a step below this.
pub const GAUSS_LEGENDRE_NEWTON_TOL: f64 = 1e-16;

// stepper
/// Trapezoid step in ln x for the sum-of-exponentials far-history kernel (`stepper/soe.rs`):
/// error ~ exp(-2 pi d / eta), d ~ 1.27: measured <= 3e-9 relative per weight at 0.40
/// (j up to 1e6, a in 0.075..0.9).
pub const SOE_STEP_LN: f64 = 0.40;
/// Lowest trapezoid node at `SOE_LOW_CUT / horizon` (below it `e^{-j x} ~ 1 - j x`, error
/// ~ SOE_LOW_CUT^{3+a}).
pub const SOE_LOW_CUT: f64 = 1e-3;
/// Gauss compression of the slowest far-history modes (`stepper/soe.rs`,
/// `compress_slow_modes`): the trapezoid modes with rates below `SOE_GAUSS_CUT / horizon`
/// (`j x <= 2` over the whole horizon) ...
pub const SOE_GAUSS_CUT: f64 = 2.0;
/// ... are replaced by this many Gauss modes (error bound ~2 (C^2/16)^n / (2n)! = 1.7e-12 of
/// their weight for C = 2, n = 6; measured <= 5.6e-15 of the whole sum, horizons 2e4..1e12:
/// 71 -> 56 modes at 1e9 steps, 7 vectors of LANES instead of 9).
pub const SOE_GAUSS_NODES: usize = 6;
/// Highest node at `SOE_HIGH_EXPONENT / (L + 1)`: the neglected part is ~ e^{-34} = 2e-15.
pub const SOE_HIGH_EXPONENT: f64 = 34.0;
/// Grid snapping: a communication point closer than this fraction of the internal step to a
/// grid node is taken to be on it (masters' times carry float jitter).
pub const GRID_SNAP: f64 = 1e-6;
/// Grid snapping, part relative to the time itself: `t0 + n H` at a start time of 1e3 s is
/// off by ~1e-13 |t|, but `t += H` accumulated by a master drifts by up to ~N ulp(t) after N
/// steps (measured: 2.1e-11 |t| after 1e6 steps of 1e-5 s); 1e-10 covers 1e7 steps. A point
/// snapped this way is where the master's own rounding put the node.
pub const GRID_SNAP_TIME_REL: f64 = 1e-10;
/// Grid snapping: the tolerance never exceeds this fraction of the internal step.
pub const GRID_SNAP_MAX: f64 = 1e-2;

// analysis
/// Incomplete gamma / `int tau^(eta-1) e^(c tau)`: relative size of the last series term
/// or continued-fraction correction at which the sum stops.
pub const IGAMMA_REL_TOL: f64 = 1e-17;
/// Incomplete gamma: cap on series terms / continued-fraction levels.
pub const IGAMMA_MAX_TERMS: usize = 2000;
/// `e^-x int_0^x u^(a-1) e^u du`: above this x the asymptotic expansion is used (its
/// smallest term ~ sqrt(2 pi x) e^-x < 1e-20 there); below, the positive power series.
pub const IGAMMA_ASYMPTOTIC_MIN_X: f64 = 50.0;
/// Relaxation estimate: ftol / xtol / gtol of levenberg-marquardt for the magnitude fit.
pub const ESTIMATE_FIT_TOL: f64 = 1e-14;
/// Relaxation estimate: LM patience (function evaluations per parameter).
pub const ESTIMATE_FIT_PATIENCE: usize = 200;
/// Parameter fit: ftol / xtol / gtol of levenberg-marquardt.
pub const FIT_TOL: f64 = 1e-15;
/// Parameter fit: LM patience (function evaluations per parameter).
pub const FIT_PATIENCE: usize = 400;
/// Parameter fit: a parameter is reported as not determined by the data when its
/// linearised relative standard error exceeds this (1 = 100 %).
pub const FIT_UNDETERMINED_REL_STD: f64 = 0.25;
/// Parameter fit: singular values of the scaled Jacobian below this fraction of the largest
/// are reported as (numerically) unidentifiable directions.
pub const FIT_SINGULAR_RATIO: f64 = 1e-6;

// fmi
/// fmi2DoStep: a communication point matches the instance time t when it differs by at most
/// `FMI_TIME_REL_TOL * max(1, |t|) + f64::EPSILON` (importers such as fmpy accumulate float jitter).
pub const FMI_TIME_REL_TOL: f64 = 1e-9;

// reference
/// Exact reference (src/reference.rs): lower end of the branch-cut quadrature in l, relative
/// to |lambda| (below it a fitted power-law tail rho ~ l^alpha is added).
pub const REFERENCE_CUT_L_MIN_REL: f64 = 1e-16;
/// Exact reference: upper end of the branch-cut quadrature relative to |lambda| (above it a
/// fitted power-law tail; 1e14 keeps the tail error ~1e-12 of k0 X even at alpha = 0.95,
/// where rho ~ l^(2 alpha - 2) decays slowly; 1e11 gave 1e-9).
pub const REFERENCE_CUT_L_MAX_REL: f64 = 1e14;
/// Exact reference: width of the Gauss–Legendre panels in ln l (halving it changes the
/// results by < 1e-11 relative on the test sets).
pub const REFERENCE_CUT_PANEL_WIDTH: f64 = 0.2;
/// Exact reference: Gauss–Legendre points per panel.
pub const REFERENCE_CUT_GAUSS_POINTS: usize = 12;
/// Exact reference: an input is continuous at t = 0 when |Re sum amp| <= this * sum |amp|.
pub const REFERENCE_JUMP_REL_TOL: f64 = 1e-14;
/// Exact reference, fractional force: the moment series (which cancels the t^-a
/// singularities of a continuous input exactly) is used while `max |p_j| t <=` this, 1F1
/// beyond (the series' terms then shrink at least like 2^-n).
pub const REFERENCE_MOMENT_SERIES_MAX_PT: f64 = 0.5;
/// Exact reference, moment series: stops when the bound on its next term is below this
/// fraction of sum |amp_j| (below half an ulp of the force).
pub const REFERENCE_MOMENT_SERIES_REL_TOL: f64 = 1e-18;
/// Exact reference, moment series: cap on terms (at p t <= 0.5, 60 reach 1e-18).
pub const REFERENCE_MOMENT_SERIES_MAX_TERMS: usize = 200;
/// Exact reference: a branch-cut mode folded with the input uses the direct form
/// `(e^{pt} - e^{-lt})/(l + p)` when `|(l + p) t| >=` this (no cancellation), phi1 below.
pub const REFERENCE_CUT_DIRECT_MIN: f64 = 1.0;

// analysis (continued)
/// Parameter fit: weight of the Tikhonov rows `w (theta - theta_start)` that pin
/// directions the data do not determine (data rows are relative errors ~1e-2 each; a
/// weight of 1e-3 let noisy K12-only fits drift into a degenerate huge-mass limit).
pub const FIT_PRIOR_ROW_WEIGHT: f64 = 1e-2;
/// Parameter fit: the final unregularised polish is accepted only if no transformed
/// parameter (ln p, logit alpha) moves by more than this.
pub const FIT_POLISH_MAX_MOVE: f64 = 0.5;

// analysis fit
/// Parameter fit, multi-start screening: every candidate start is first run on at most
/// this many (evenly decimated) spectral lines.
pub const FIT_SCREEN_LINES: usize = 300;
/// Parameter fit, screening: LM patience (function evaluations per parameter).
pub const FIT_SCREEN_PATIENCE: usize = 30;
/// Parameter fit, screening: number of best screened end points converged on all lines.
pub const FIT_SCREEN_KEEP: usize = 3;
/// Parameter fit: an end point reached from a primary start (algebraic or `start_values`)
/// is preferred to a lower one from a multi-start variant when its sum of squares exceeds
/// the lowest by at most this many residual variances (chi^2 with 7 dof at 99 %: 18.5).
pub const FIT_EQUIVALENT_CHI2: f64 = 18.5;
/// Fit with `--noise relative-phase`: phases below this [rad] are weighted as if they were
/// this large (a 1 % error of a zero phase is not a zero error).
pub const FIT_PHASE_FLOOR_RAD: f64 = 1e-3;
/// Parameter fit, screening: ftol and xtol of the short LM runs. Screening only ranks the
/// starts (the best are converged with `FIT_TOL` afterwards), so it stops at 1e-10 relative
/// change rather than spending evaluations on digits the ranking does not use.
pub const FIT_SCREEN_TOL: f64 = 1e-10;
/// Parameter fit, screening: gtol of the short LM runs (the gradient test, two decades
/// below `FIT_SCREEN_TOL` so that a slow valley is not taken for a minimum).
pub const FIT_SCREEN_GTOL: f64 = 1e-12;
/// Parameter fit: the prior weights after the regularised run, as factors of
/// `FIT_PRIOR_ROW_WEIGHT`, ending with 0 (no prior). Each stage starts at the previous end
/// point and must stay within `FIT_POLISH_MAX_MOVE` of it: steps of 10x keep each stage
/// close to the last; four stages cost four LM runs.
pub const FIT_PRIOR_CONTINUATION: [f64; 4] = [0.1, 0.01, 1e-4, 0.0];
/// Parameter fit: logit alpha is clamped to +-this before the logistic (1/(1 + e^-30) =
/// 1 - 9e-14: alpha stays strictly inside (0, 1) in double precision, where at ~37 it rounds
/// to 1; no spectrum tells alpha = 1 - 1e-13 from 1 - 1e-14).
pub const FIT_LOGIT_CLAMP: f64 = 30.0;
/// Parameter fit: ln m, ln k_i, ln c_i are clamped to +-this before the exponential (e^600 =
/// 4e260: finite, so a wild LM trial gives non-finite residuals, which LM rejects, rather
/// than infinite parameters).
pub const FIT_LN_CLAMP: f64 = 600.0;
/// Parameter fit: the smallest positive value kept where a division or a logarithm needs a
/// positive value (the divisor of a phase weight, `--noise relative-phase` with a floor of 0 at a zero
/// phase; a coefficient of the damping-law fit at its bound): a guard, not a tolerance.
pub const FIT_TINY: f64 = 1e-300;
/// Parameter fit, start values: the phase at the lowest frequency is clamped to this range
/// [rad] before the damping is derived from tan(phase): below 1e-4 rad the phase is at the
/// noise level of any measurement (tan -> 0 would give c = 0), above 1.2 rad (69 deg) tan
/// grows without bound; the fit corrects the start either way.
pub const FIT_START_PHASE_RANGE_RAD: (f64, f64) = (1e-4, 1.2);
/// Parameter fit, start values: a spring or damping coefficient the damping-law fit puts at
/// its bound 0 is set to this fraction of the other coefficient (the ln transform needs a
/// positive value; 1e-9 of the other is below any measurement's resolution). Values the least squares
/// itself gives are floored at `FIT_TINY` first.
pub const FIT_START_BOUND_RATIO: f64 = 1e-9;
/// Parameter fit, start values: points of the scan of the damping-law exponent on
/// [0.01, 0.99] before the golden section (49: steps of 0.02, finer than the basin of a
/// single exponent; each point is a 2x2 least squares over all lines).
pub const FIT_START_ALPHA_SCAN: usize = 49;
/// Parameter fit, start values: golden-section reductions after the exponent scan
/// (0.618^40 of a 0.04 bracket: 2e-10, below the start's accuracy needs; 40 cheap
/// evaluations).
pub const FIT_START_ALPHA_GOLDEN: usize = 40;
/// Parameter fit, algebraic start: points of the scan of ln m over three decades (90: 30 per
/// decade, several inside the basin of the mass on the test spectra).
pub const FIT_START_MASS_SCAN: usize = 90;
/// Parameter fit, algebraic start: golden-section reductions after the mass scan (0.618^50 of
/// a bracket of two scan steps: 5e-12 in ln m, so noise-free data give the exact mass to
/// the fit's rounding level).
pub const FIT_START_MASS_GOLDEN: usize = 50;
/// Parameter fit, standard errors: singular values below this fraction of the largest are
/// exact null directions (at the rounding of the Jacobian, ~100 eps): their variance is
/// `FIT_NULL_VARIANCE`, not 1/s^2 of a rounding error.
pub const FIT_NULL_SINGULAR_RATIO: f64 = 1e-14;
/// Parameter fit, standard errors: the variance given to a null direction (effectively
/// infinite, but finite so that the correlations stay computable).
pub const FIT_NULL_VARIANCE: f64 = 1e300;
/// Parameter fit: a relative standard error above this comes from a null direction
/// (`FIT_NULL_VARIANCE`) and is reported as unbounded rather than as a number.
pub const FIT_UNBOUNDED_REL_STD: f64 = 1e100;
/// Parameter fit: a parameter whose component in a near-null singular vector (unit length)
/// exceeds this loads that direction and is reported as undetermined (0.3: about 10 % of
/// the direction's weight; smaller components are shared by many parameters).
pub const FIT_NULL_LOADING: f64 = 0.3;

/// Nodes of the fixed Talbot contour of `ramp_response.rs`: the truncation error falls like
/// `10^{-0.6 M}` and the rounding grows like `e^{0.4 M}` eps (Abate & Valkó 2004); 24 gives
/// ~1e-12 relative in double precision.
pub const TALBOT_NODES: usize = 24;
