//! The exact reference ("the oracle") for every accuracy test of the project.
//!
//! Inputs are sums of complex exponentials switched on at t = 0 on top of a static preload,
//! `x(t) = x0` for t < 0 and `x(t) = x0 + Re sum_j amp_j e^{rate_j t}` for t >= 0. The isolator
//! rests in static equilibrium with the preloads (model.md "Initial state"), so with
//! `dx = x - x0` (zero for t < 0):
//!
//! ```text
//! F1 = k0 (x2_0 - x1_0) + [-K11 dx1 + K12 dx2](t)
//! F2 = -k0 (x2_0 - x1_0) + [K12 dx1 - K22 dx2](t)
//! y  = y0 + [G1 dx1 + G2 dx2](t),     G_i = P_i / Z
//! ```
//!
//! Method (article Eq. 7, 12, 15 with the corrections of model.md): the improper part of
//! `K_ii = P_i - P_i^2/Z` is applied in closed form, `P_i[e^{pt} H(t)] = k_i e^{pt} +
//! c_i t^{-a_i} 1F1(1; 1-a_i; p t)/Gamma(1-a_i)`. Every proper transfer function
//! `H in {P1^2/Z, P1 P2/Z, P2^2/Z, P1/Z, P2/Z}` has the impulse response
//! `h(t) = 2 Re[R e^{lambda t}] + int_0^inf rho(l) e^{-l t} dl`, `rho(l) = -(1/pi) Im H(l e^{i pi})`
//! (corrected Eq. 15), R its residue at the quadrant-II root lambda of Z ([`Params::root`]).
//! The input is folded in analytically: `int_0^t e^{q tau} e^{p (t - tau)} dtau` is
//! `t e^{q t} phi1((p - q) t)` (or the mirror form), with q = lambda, conj(lambda) or -l.
//! The l-integral is a composite Gauss–Legendre rule on panels in ln l with power-law tails
//! fitted at both ends; its nodes and densities are computed once per parameter set and
//! reused for every time point ([`exact_responses`]).

use crate::error::Error;
use crate::params::Params;
use crate::special::{gamma, gauss_legendre, hyp1f1_1, phi1};
use crate::tolerances::{
    REFERENCE_CUT_GAUSS_POINTS, REFERENCE_CUT_L_MAX_REL, REFERENCE_CUT_L_MIN_REL, REFERENCE_CUT_PANEL_WIDTH,
    REFERENCE_CUT_DIRECT_MIN, REFERENCE_JUMP_REL_TOL, REFERENCE_MOMENT_SERIES_MAX_PT, REFERENCE_MOMENT_SERIES_MAX_TERMS,
    REFERENCE_MOMENT_SERIES_REL_TOL,
};
use num_complex::Complex64;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;
use crate::elementary::{exp, from_polar, ln, norm, powf};

/// One term `amp e^{rate t}` of an [`Excitation`] (only its real part is the displacement).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ExpTerm {
    /// complex amplitude [m]
    pub amp: Complex64,
    /// complex rate [1/s]
    pub rate: Complex64,
}

/// A sleeve displacement: `x(t) = x0` for t < 0, `x(t) = x0 + Re sum_j amp_j e^{rate_j t}` for
/// t >= 0 (continuous at t = 0 iff `Re sum_j amp_j = 0`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Excitation {
    /// static preload [m] (the isolator is in equilibrium with it before t = 0)
    pub x0: f64,
    /// the exponential terms switched on at t = 0
    pub terms: Vec<ExpTerm>,
}

impl Excitation {
    /// `x(t) = x0` for all t.
    pub fn constant(x0: f64) -> Self {
        Excitation { x0, terms: Vec::new() }
    }

    /// `x(t) = x0 + X (1 - e^{-t/T})` for t >= 0 (model.md reference input): terms
    /// `(X, 0)` and `(-X, -1/T)`. Continuous at t = 0.
    pub fn step_like(x0: f64, amplitude: f64, time_constant: f64) -> Self {
        let terms = vec![
            ExpTerm { amp: Complex64::new(amplitude, 0.0), rate: Complex64::new(0.0, 0.0) },
            ExpTerm { amp: Complex64::new(-amplitude, 0.0), rate: Complex64::new(-1.0 / time_constant, 0.0) },
        ];
        Excitation { x0, terms }
    }

    /// `x(t) = x0 + A sin(2 pi f t + phase)` for t >= 0 (jumps by `A sin(phase)` at t = 0).
    pub fn sine(x0: f64, amplitude: f64, freq_hz: f64, phase_rad: f64) -> Self {
        Self::damped_sine(x0, amplitude, freq_hz, 0.0, phase_rad)
    }

    /// `x(t) = x0 + A e^{-sigma t} sin(2 pi f t + phase)` for t >= 0:
    /// one term `amp = -i A e^{i phase}`, `rate = -sigma + i 2 pi f`.
    pub fn damped_sine(x0: f64, amplitude: f64, freq_hz: f64, decay_rate: f64, phase_rad: f64) -> Self {
        let amp = Complex64::new(0.0, -amplitude) * from_polar(1.0, phase_rad);
        let rate = Complex64::new(-decay_rate, 2.0 * PI * freq_hz);
        Excitation { x0, terms: vec![ExpTerm { amp, rate }] }
    }

    /// The superposition: preloads add, terms are concatenated.
    pub fn plus(mut self, other: Excitation) -> Self {
        self.x0 += other.x0;
        self.terms.extend(other.terms);
        self
    }

    /// `x(t)`: x0 for t < 0, `x0 + Re sum amp e^{rate t}` for t >= 0.
    pub fn value(&self, t: f64) -> f64 {
        if t < 0.0 {
            return self.x0;
        }
        self.x0 + self.terms.iter().map(|e| (e.amp * exp(e.rate * t)).re).sum::<f64>()
    }

    /// `x'(t)`: 0 for t < 0, `Re sum amp rate e^{rate t}` for t >= 0 (right derivative at 0).
    pub fn derivative(&self, t: f64) -> f64 {
        if t < 0.0 {
            return 0.0;
        }
        self.terms.iter().map(|e| (e.amp * e.rate * exp(e.rate * t)).re).sum()
    }

    /// Every number finite, else `Error::Input` naming the sleeve.
    fn validate(&self, name: &'static str) -> Result<(), Error> {
        let bad = |v: f64| Err(Error::Input { name, value: v, allowed: "finite preload, amplitudes and rates" });
        if !self.x0.is_finite() {
            return bad(self.x0);
        }
        for e in &self.terms {
            for v in [e.amp.re, e.amp.im, e.rate.re, e.rate.im] {
                if !v.is_finite() {
                    return bad(v);
                }
            }
        }
        Ok(())
    }
}

/// Outputs of the isolator at one time: forces of Eq. 1-b/1-c [N] and the internal mass [m].
#[derive(Clone, Copy, Debug, PartialEq, Default, Serialize, Deserialize)]
pub struct Response {
    pub f1: f64,
    pub f2: f64,
    pub y: f64,
}

/// One accuracy case shared by the reference, stepper and FMU tests.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Case {
    /// short identifier, also the key in tests/data/reference_cases.json
    pub name: String,
    pub params: Params,
    pub x1: Excitation,
    pub x2: Excitation,
    /// end of the simulated interval [s] (start is 0)
    pub t_end: f64,
}

/// The four accuracy cases (mirrored in scripts/reference_values.py, which computes their
/// independent mpmath values into tests/data/reference_cases.json):
/// (a) `step_like`: default bushing, x1 = 1 mm (1 - e^{-t/2 ms}), x2 = 0, 0..60 ms;
/// (b) `resonant_sine`: default bushing, x1 = 0.2 mm sin(2 pi 550 Hz t), 0..30 ms;
/// (c) `nondefault_both_sleeves`: m = 0.5, k = 3.0e6/1.2e6, c = 2.0e5/1.0e5, alpha = 0.3/0.075,
///     x1 = 1 mm (1 - e^{-t/1 ms}), x2 = 0.3 mm e^{-200 t} sin(2 pi 300 Hz t), 0..40 ms;
/// (d) `preloaded_sine`: default bushing, preloads x1(0) = 0.5 mm, x2(0) = -0.3 mm and
///     0.1 mm sin(2 pi 120 Hz t) on x1, 0..50 ms.
pub fn accuracy_cases() -> Vec<Case> {
    let nondefault = Params { m: 0.5, k1: 3.0e6, k2: 1.2e6, c1: 2.0e5, c2: 1.0e5, alpha1: 0.3, alpha2: 0.075 };
    vec![
        Case {
            name: "step_like".into(),
            params: Params::default(),
            x1: Excitation::step_like(0.0, 1e-3, 2e-3),
            x2: Excitation::constant(0.0),
            t_end: 0.06,
        },
        Case {
            name: "resonant_sine".into(),
            params: Params::default(),
            x1: Excitation::sine(0.0, 0.2e-3, 550.0, 0.0),
            x2: Excitation::constant(0.0),
            t_end: 0.03,
        },
        Case {
            name: "nondefault_both_sleeves".into(),
            params: nondefault,
            x1: Excitation::step_like(0.0, 1e-3, 1e-3),
            x2: Excitation::damped_sine(0.0, 0.3e-3, 300.0, 200.0, 0.0),
            t_end: 0.04,
        },
        Case {
            name: "preloaded_sine".into(),
            params: Params::default(),
            x1: Excitation::sine(0.5e-3, 0.1e-3, 120.0, 0.0),
            x2: Excitation::constant(-0.3e-3),
            t_end: 0.05,
        },
    ]
}

/// Exact F1, F2, y at time t >= 0 (residues at lambda, conj(lambda) + branch-cut integral,
/// input folded in analytically; module doc). At t = 0 the right limit is returned.
/// Errors: invalid parameters (`Error::Param`/`Error::Pole`), non-finite excitation or t < 0 /
/// non-finite t (`Error::Input`), t = 0 with an input that jumps there while c > 0 (the
/// fractional force is unbounded), a non-finite result (growing input overflowed).
pub fn exact_response(p: &Params, x1: &Excitation, x2: &Excitation, t: f64) -> Result<Response, Error> {
    Ok(exact_responses(p, x1, x2, &[t])?[0])
}

/// [`exact_response`] at many times: the root, residues and the branch-cut quadrature
/// (nodes and densities) are computed once and reused for every t.
pub fn exact_responses(p: &Params, x1: &Excitation, x2: &Excitation, ts: &[f64]) -> Result<Vec<Response>, Error> {
    x1.validate("x1")?;
    x2.validate("x2")?;
    if let Some(&t) = ts.iter().find(|t| !(t.is_finite() && **t >= 0.0)) {
        return Err(Error::Input { name: "t", value: t, allowed: "finite t >= 0 [s]" });
    }
    let oracle = Oracle::new(p)?;
    ts.iter().map(|&t| oracle.response(x1, x2, t)).collect()
}

/// The branch-cut part of the impulse response of `K12 = P1 P2 / Z` (article Eq. 15 as
/// corrected: the relaxation impulse response of Sec. 6),
/// `h_r(t) = int_0^inf rho(l) e^{-l t} dl`, `rho(l) = -(1/pi) Im K12(l e^{i pi})`, at each
/// t > 0, with the oracle's quadrature (below its lowest node the power-law tail; above the
/// highest, `l_max = REFERENCE_CUT_L_MAX_REL |lambda|`, `e^{-l t}` is negligible for every
/// t > 60 / l_max ~ 1e-16 s). Errors: invalid parameters, t <= 0 or not finite.
pub fn k12_cut_impulse_responses(p: &Params, ts: &[f64]) -> Result<Vec<f64>, Error> {
    if let Some(&t) = ts.iter().find(|t| !(t.is_finite() && **t > 0.0)) {
        return Err(Error::Input { name: "t", value: t, allowed: "finite t > 0 [s]" });
    }
    let cut = CutQuadrature::new(p, norm(p.root()?.lambda));
    Ok(ts
        .iter()
        .map(|&t| {
            let nodes: f64 = cut.l.iter().zip(&cut.w).zip(&cut.rho).map(|((l, w), rho)| w * rho[P1P2] * exp(-l * t)).sum();
            nodes + cut.low_coef[P1P2] * exp(-cut.l_min * t)
        })
        .collect())
}

/// Index of each proper transfer function in the residue / density arrays.
const P1SQ: usize = 0;
const P1P2: usize = 1;
const P2SQ: usize = 2;
const G1: usize = 3;
const G2: usize = 4;

/// The five proper transfer functions `[P1^2/Z, P1 P2/Z, P2^2/Z, P1/Z, P2/Z]` on the upper
/// side of the cut, s = l e^{i pi} (s^a = l^a e^{i pi a}, s^2 = l^2).
fn proper_on_cut(p: &Params, l: f64) -> [Complex64; 5] {
    let p1 = p.k1 + p.c1 * from_polar(powf(l, p.alpha1), PI * p.alpha1);
    let p2 = p.k2 + p.c2 * from_polar(powf(l, p.alpha2), PI * p.alpha2);
    let z = p.m * l * l + p1 + p2;
    [p1 * p1 / z, p1 * p2 / z, p2 * p2 / z, p1 / z, p2 / z]
}

/// Branch-cut densities `rho(l) = -(1/pi) Im H(l e^{i pi})` (corrected Eq. 15).
fn cut_densities(p: &Params, l: f64) -> [f64; 5] {
    proper_on_cut(p, l).map(|h| -h.im / PI)
}

/// Local power-law exponent of each density between l and l e^{d} (None if a sign changes).
fn power_law_exponents(p: &Params, l: f64, d: f64) -> [Option<f64>; 5] {
    let (a, b) = (cut_densities(p, l), cut_densities(p, l * exp(d)));
    let mut out = [None; 5];
    for i in 0..5 {
        if a[i] != 0.0 && a[i].signum() == b[i].signum() {
            out[i] = Some(ln(b[i] / a[i]) / d);
        }
    }
    out
}

/// Composite Gauss–Legendre rule on panels in ln l for `int_0^inf rho(l) g(l) dl`, with
/// power-law tails: `int_0^lmin ~ rho(lmin) lmin/(1+beta) g(lmin)` (rho ~ l^beta, beta ~ a)
/// and `int_lmax^inf ~ rho(lmax) e^{pt}/(-beta)` (g = conv ~ e^{pt}/l, beta ~ a-2 or 2a-2).
struct CutQuadrature {
    l: Vec<f64>,
    w: Vec<f64>,
    rho: Vec<[f64; 5]>,
    l_min: f64,
    low_coef: [f64; 5],
    high_coef: [f64; 5],
}

impl CutQuadrature {
    fn new(p: &Params, scale: f64) -> Self {
        let (u0, u1) = (ln(REFERENCE_CUT_L_MIN_REL * scale), ln(REFERENCE_CUT_L_MAX_REL * scale));
        let panels = ((u1 - u0) / REFERENCE_CUT_PANEL_WIDTH).ceil() as usize;
        let h = (u1 - u0) / panels as f64;
        let (gx, gw) = gauss_legendre(REFERENCE_CUT_GAUSS_POINTS);
        let (mut l, mut w, mut rho) = (Vec::new(), Vec::new(), Vec::new());
        for k in 0..panels {
            let mid = u0 + (k as f64 + 0.5) * h;
            for (x, wx) in gx.iter().zip(&gw) {
                let lk = exp(mid + 0.5 * h * x);
                l.push(lk);
                w.push(0.5 * h * wx * lk);
                rho.push(cut_densities(p, lk));
            }
        }
        let (l_min, l_max) = (exp(u0), exp(u1));
        let (rho_lo, rho_hi) = (cut_densities(p, l_min), cut_densities(p, l_max));
        let (beta_lo, beta_hi) = (power_law_exponents(p, l_min, 0.5), power_law_exponents(p, l_max, -0.5));
        let mut low_coef = [0.0; 5];
        let mut high_coef = [0.0; 5];
        for i in 0..5 {
            if let Some(b) = beta_lo[i].filter(|b| *b > -1.0) {
                low_coef[i] = rho_lo[i] * l_min / (1.0 + b);
            }
            if let Some(b) = beta_hi[i].filter(|b| *b < 0.0) {
                high_coef[i] = rho_hi[i] / (-b);
            }
        }
        CutQuadrature { l, w, rho, l_min, low_coef, high_coef }
    }

    /// `int_0^inf rho_H(l) conv(-l, p, t) dl` for the five H.
    fn fold(&self, p: Complex64, ept: Complex64, t: f64) -> [Complex64; 5] {
        let mut acc = [Complex64::new(0.0, 0.0); 5];
        for ((l, w), rho) in self.l.iter().zip(&self.w).zip(&self.rho) {
            let c = *w * cut_mode_convolution(*l, p, ept, t);
            for (a, r) in acc.iter_mut().zip(rho) {
                *a += c * r;
            }
        }
        let c_lo = cut_mode_convolution(self.l_min, p, ept, t);
        for ((a, lo), hi) in acc.iter_mut().zip(&self.low_coef).zip(&self.high_coef) {
            *a += lo * c_lo + hi * ept;
        }
        acc
    }
}

/// `int_0^t e^{q tau} e^{p (t - tau)} dtau` without cancellation or overflow: the exponential
/// with the larger real part is factored out, `t e^{q t} phi1((p - q) t)` or `t e^{p t} phi1((q - p) t)`.
/// Equals `(e^{q t} - e^{p t})/(q - p)` (article Eq. 12 folded with the input).
fn exp_convolution(q: Complex64, p: Complex64, t: f64) -> Complex64 {
    if q.re >= p.re {
        t * exp(q * t) * phi1((p - q) * t)
    } else {
        t * exp(p * t) * phi1((q - p) * t)
    }
}

/// The branch-cut mode folded with the input, `int_0^t e^{-l tau} e^{p (t - tau)} dtau`:
/// `(e^{pt} - e^{-lt})/(l + p)` when |(l + p) t| >= 1 (no cancellation there; e^{pt} given),
/// the stable [`exp_convolution`] form otherwise.
fn cut_mode_convolution(l: f64, p: Complex64, ept: Complex64, t: f64) -> Complex64 {
    let lp = p + l;
    if norm(lp * t) >= REFERENCE_CUT_DIRECT_MIN {
        (ept - exp(-l * t)) / lp
    } else {
        t * ept * phi1(-lp * t)
    }
}

/// Everything that depends on the parameters only.
struct Oracle {
    p: Params,
    lambda: Complex64,
    residues: [Complex64; 5],
    cut: CutQuadrature,
}

impl Oracle {
    fn new(p: &Params) -> Result<Self, Error> {
        let pole = p.root()?;
        let residues = [pole.res_p1sq, pole.res_k12, pole.res_p2sq, pole.res_g1, pole.res_g2];
        let cut = CutQuadrature::new(p, norm(pole.lambda));
        Ok(Oracle { p: *p, lambda: pole.lambda, residues, cut })
    }

    /// Responses of the five proper H to the input `e^{pt} H(t)`: residue part
    /// `R conv(lambda) + conj(R) conv(conj lambda)` plus the folded branch-cut integral.
    fn proper_responses(&self, p: Complex64, t: f64) -> [Complex64; 5] {
        let ept = exp(p * t);
        let mut out = self.cut.fold(p, ept, t);
        let c = exp_convolution(self.lambda, p, t);
        let cb = exp_convolution(self.lambda.conj(), p, t);
        for (o, r) in out.iter_mut().zip(&self.residues) {
            *o += r * c + r.conj() * cb;
        }
        out
    }

    fn response(&self, x1: &Excitation, x2: &Excitation, t: f64) -> Result<Response, Error> {
        let p = &self.p;
        let [f1, f2, y] = p.equilibrium(x1.x0, x2.x0);
        let mut r = Response { f1, f2, y };
        for e in &x1.terms {
            let h = self.proper_responses(e.rate, t);
            let elastic = p.k1 * exp(e.rate * t);
            r.f1 += (e.amp * (h[P1SQ] - elastic)).re;
            r.f2 += (e.amp * h[P1P2]).re;
            r.y += (e.amp * h[G1]).re;
        }
        for e in &x2.terms {
            let h = self.proper_responses(e.rate, t);
            let elastic = p.k2 * exp(e.rate * t);
            r.f1 += (e.amp * h[P1P2]).re;
            r.f2 += (e.amp * (h[P2SQ] - elastic)).re;
            r.y += (e.amp * h[G2]).re;
        }
        r.f1 -= fractional_force(p.c1, p.alpha1, &x1.terms, t)?;
        r.f2 -= fractional_force(p.c2, p.alpha2, &x2.terms, t)?;
        if !(r.f1.is_finite() && r.f2.is_finite() && r.y.is_finite()) {
            return Err(Error::Input { name: "t", value: t, allowed: "times at which the response is finite (a growing input overflowed)" });
        }
        Ok(r)
    }
}

/// The fractional part of the improper term, `c D^a[dx](t) = c Re sum_j amp_j t^{-a}
/// E_{1,1-a}(p_j t)` with `E_{1,b}(z) = 1F1(1; b; z)/Gamma(b)` (model.md; Riemann–Liouville =
/// Caputo here since the history is constant). For `max |p_j| t <= 1/2` the sum is taken
/// over moments, `t^{-a} sum_n (sum_j amp_j p_j^n) t^n / Gamma(1-a+n)`, so that the t^{-a}
/// singularities of a continuous input cancel exactly; at t = 0 the limit (0 for a continuous
/// input) is returned, and an input that jumps at t = 0 is an `Error::Input`.
fn fractional_force(c: f64, a: f64, terms: &[ExpTerm], t: f64) -> Result<f64, Error> {
    if c == 0.0 || terms.is_empty() {
        return Ok(0.0);
    }
    let b = 1.0 - a;
    let pmax = terms.iter().map(|e| norm(e.rate)).fold(0.0, f64::max);
    if t == 0.0 {
        let jump: f64 = terms.iter().map(|e| e.amp.re).sum();
        let scale: f64 = terms.iter().map(|e| norm(e.amp)).sum();
        if jump.abs() <= REFERENCE_JUMP_REL_TOL * scale {
            return Ok(0.0);
        }
        return Err(Error::Input {
            name: "t",
            value: t,
            allowed: "t > 0 for an input that jumps at t = 0 (the fractional force is unbounded there)",
        });
    }
    let sum = if pmax * t <= REFERENCE_MOMENT_SERIES_MAX_PT {
        moment_series(b, terms, t)
    } else {
        let mut s = Complex64::new(0.0, 0.0);
        for e in terms {
            s += e.amp * hyp1f1_1(b, e.rate * t)?;
        }
        s / gamma(b)
    };
    Ok(c * powf(t, -a) * sum.re)
}

/// `sum_n (sum_j amp_j p_j^n) t^n / Gamma(b+n)`, for `max |p_j| t <= 1/2`.
fn moment_series(b: f64, terms: &[ExpTerm], t: f64) -> Complex64 {
    let mut powers: Vec<Complex64> = terms.iter().map(|e| e.amp).collect();
    let scale: f64 = terms.iter().map(|e| norm(e.amp)).sum();
    let mut g = 1.0 / gamma(b);
    let mut sum = Complex64::new(0.0, 0.0);
    for n in 0..REFERENCE_MOMENT_SERIES_MAX_TERMS {
        let mu: Complex64 = powers.iter().sum();
        sum += mu * g;
        let bound = powers.iter().map(|v| norm(*v)).sum::<f64>() * g;
        if n > 0 && bound <= REFERENCE_MOMENT_SERIES_REL_TOL * scale {
            break;
        }
        for (v, e) in powers.iter_mut().zip(terms) {
            *v *= e.rate * t;
        }
        g /= b + n as f64;
    }
    sum
}

#[cfg(test)]
mod tests {
    use crate::elementary::sin;
    use super::*;
    #[test]
    fn excitation_values() {
        let x = Excitation::step_like(0.1, 2.0, 0.5);
        assert_eq!(x.value(-1.0), 0.1);
        assert!((x.value(0.0) - 0.1).abs() < 1e-15);
        assert!((x.value(0.5) - (0.1 + 2.0 * (1.0 - exp(-1.0f64)))).abs() < 1e-14);
        assert!((x.derivative(0.0) - 4.0).abs() < 1e-14);
        let s = Excitation::sine(0.0, 1.0, 1.0, 0.3);
        assert!((s.value(0.1) - sin(2.0 * PI * 0.1 + 0.3)).abs() < 1e-15);
        let d = Excitation::damped_sine(0.0, 1.0, 2.0, 3.0, 0.0).plus(Excitation::constant(1.0));
        assert!((d.value(0.2) - (1.0 + exp(-0.6f64) * sin(0.8 * PI))).abs() < 1e-15);
    }
    #[test]
    fn convolution_forms_agree() {
        let q = Complex64::new(-105.6, 3478.9);
        let p = Complex64::new(0.0, 3455.8);
        let mut worst = 0.0f64;
        for &t in &[1e-6, 1e-3, 0.05] {
            let direct = (exp(q * t) - exp(p * t)) / (q - p);
            for v in [exp_convolution(q, p, t), exp_convolution(p, q, t)] {
                worst = worst.max(norm(v - direct) / norm(direct));
            }
        }
        // the direct form cancels: |q - p| t ~ 0.02 at t = 1e-6 costs ~eps / 0.02
        eprintln!("exp_convolution vs the direct form: {worst:.1e}");
        assert!(worst <= 1.5e-12, "{worst:e}"); // measured 3.2e-13
        let p = Complex64::new(-500.0, 0.0);
        let mut worst = 0.0f64;
        for &l in &[1.0, 499.9999, 500.0, 500.1, 1e6] {
            let t = 0.01;
            let ept = exp(p * t);
            let want = exp_convolution(Complex64::new(-l, 0.0), p, t);
            worst = worst.max(norm(cut_mode_convolution(l, p, ept, t) - want) / norm(want));
        }
        eprintln!("cut_mode_convolution vs exp_convolution: {worst:.1e}");
        assert!(worst <= 5e-15, "{worst:e}"); // measured 6.0e-16
    }
}
