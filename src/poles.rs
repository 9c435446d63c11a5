//! The oscillatory pole of the isolator and its residues (article Sec. 5, Eq. 9-13,
//! with the corrected denominator of Eq. 11-a from model.md).
//!
//! The quadrant-II zero `lambda` of `Z(s) = m s^2 + c1 s^a1 + c2 s^a2 + k1 + k2` is found by
//! Newton's method, started from the undamped root `i sqrt((k1+k2)/m)` and continued in the
//! damping (c -> t c, t: 0 -> 1), so that the root followed is always the one that belongs
//! to the oscillator. If the continued root reaches the branch cut (arg s -> pi) the
//! parameters are heavily damped and there is no oscillatory pole on the principal sheet.

use crate::params::{ParamError, Params};
use crate::elementary::{arg, atan2, norm};
use crate::tolerances::{
    NEWTON_ACCEPT_RESIDUAL, NEWTON_MAX_ITER, NEWTON_MIN_DAMPING, NEWTON_REL_TOL, NEWTON_STALL_RESIDUAL, ROOT_ARG_MARGIN, ROOT_CONTINUATION_MIN_STEP,
};

/// Armijo factor of the damped Newton step: a step is taken when it reduces |Z| by at least
/// this fraction of the step length (the usual sufficient-decrease constant; part of the
/// method, not a tolerance).
const ARMIJO: f64 = 1e-4;
use num_complex::Complex64;
use std::f64::consts::PI;
use std::fmt;

/// Why no pole was returned.
#[derive(Debug, Clone, PartialEq)]
pub enum PoleError {
    /// the parameters are invalid
    Param(ParamError),
    /// heavily damped: the quadrant-II root decays faster than it oscillates
    NoOscillatoryPole { damping_ratio: f64 },
    /// Newton did not converge (never a wrong root: this is reported instead)
    NoConvergence { at: Complex64, residual: f64 },
}

impl fmt::Display for PoleError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PoleError::Param(e) => write!(f, "{e}"),
            PoleError::NoOscillatoryPole { damping_ratio } => write!(
                f,
                "no oscillatory pole on the principal sheet: the quadrant-II root has damping ratio {:.3} (>= 0.707, -Re >= Im): heavily damped isolator, the response is relaxation, not vibration",
                damping_ratio
            ),
            PoleError::NoConvergence { at, residual } => write!(
                f,
                "Newton's method did not converge to the quadrant-II zero of Z (last iterate {at}, |Z|/scale = {residual:e})"
            ),
        }
    }
}
impl std::error::Error for PoleError {}

/// The quadrant-II pole with the residues of the transfer functions at it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pole {
    /// `lambda = a + i b`, Im > 0
    pub lambda: Complex64,
    /// `Z'(lambda)`
    pub dz: Complex64,
    /// residue of K12 = P1 P2 / Z: `A + i B` (Eq. 11-a)
    pub res_k12: Complex64,
    /// residue of P1^2/Z (the proper part of K11 = P1 - P1^2/Z; Res K11 = -res_p1sq)
    pub res_p1sq: Complex64,
    /// residue of P2^2/Z (Res K22 = -res_p2sq)
    pub res_p2sq: Complex64,
    /// residue of P1/Z (y = (P1 x1 + P2 x2)/Z)
    pub res_g1: Complex64,
    /// residue of P2/Z
    pub res_g2: Complex64,
}

impl Pole {
    /// Real part `a` of the pole.
    pub fn a(&self) -> f64 { self.lambda.re }
    /// Imaginary part `b` of the pole [rad/s].
    pub fn b(&self) -> f64 { self.lambda.im }
    /// Damped period `2 pi / b` [s].
    pub fn damped_period(&self) -> f64 { 2.0 * PI / self.lambda.im }
    /// Phase of the K12 vibratory impulse response, Eq. 13-b: `theta = atan2(A, -B)`, so that
    /// `h_v(t) = 2 sqrt(A^2+B^2) e^{a t} sin(b t + theta)`.
    pub fn theta(&self) -> f64 { atan2(self.res_k12.re, -self.res_k12.im) }
    /// Damping ratio `-Re lambda / |lambda|`.
    pub fn damping_ratio(&self) -> f64 { -self.lambda.re / norm(self.lambda) }
    /// Residue of K11 (= -res_p1sq).
    pub fn res_k11(&self) -> Complex64 { -self.res_p1sq }
    /// Residue of K22 (= -res_p2sq).
    pub fn res_k22(&self) -> Complex64 { -self.res_p2sq }
}

fn newton(p: &Params, mut s: Complex64) -> Result<Complex64, (Complex64, f64)> {
    let scale = p.m * s.norm_sqr() + p.k1 + p.k2;
    for _ in 0..NEWTON_MAX_ITER {
        let z = p.z(s);
        let ds = z / p.dz(s);
        // damped Newton: never jump across the cut or by more than half the modulus
        let mut step = ds;
        let mut lam = 1.0;
        loop {
            let cand = s - lam * step;
            if cand.im > 0.0 && norm(cand - s) <= 0.5 * norm(s) && norm(p.z(cand)) < norm(z) * (1.0 - ARMIJO * lam) + f64::MIN_POSITIVE {
                s = cand;
                break;
            }
            lam *= 0.5;
            if lam < NEWTON_MIN_DAMPING {
                // accept a tiny step only if we are already at the root
                if norm(z) <= NEWTON_STALL_RESIDUAL * scale { return Ok(s); }
                return Err((s, norm(z) / scale));
            }
            step = ds;
        }
        if norm(lam * ds) <= NEWTON_REL_TOL * norm(s) {
            let res = norm(p.z(s)) / (p.m * s.norm_sqr() + p.k1 + p.k2);
            if res < NEWTON_ACCEPT_RESIDUAL { return Ok(s); }
        }
    }
    Err((s, norm(p.z(s)) / scale))
}

impl Params {
    /// The oscillatory pole: [`Params::root`], rejected as `NoOscillatoryPole` when the
    /// isolator is heavily damped, i.e. the pole decays faster than it turns
    /// (`-Re lambda >= Im lambda`, arg lambda >= 135 deg: less than 1/(2 pi) of an
    /// oscillation per e-fold, nothing that rings).
    pub fn pole(&self) -> Result<Pole, PoleError> {
        let p = self.root()?;
        if -p.lambda.re >= p.lambda.im {
            return Err(PoleError::NoOscillatoryPole { damping_ratio: p.damping_ratio() });
        }
        Ok(p)
    }

    /// The quadrant-II zero of Z and the residues there (see the module doc), whatever its
    /// damping. For valid parameters it always exists: on the cut, `Im Z(l e^{+-i pi}) =
    /// +-(c1 l^a1 sin(pi a1) + c2 l^a2 sin(pi a2)) != 0`, so the continued root can never
    /// reach it; the exact responses use this root.
    pub fn root(&self) -> Result<Pole, PoleError> {
        self.validate().map_err(PoleError::Param)?;
        let w0 = ((self.k1 + self.k2) / self.m).sqrt();
        let mut s = Complex64::new(0.0, w0);
        let mut t = 0.0_f64;
        let mut dt = 0.125_f64;
        while t < 1.0 {
            let tn = (t + dt).min(1.0);
            let q = Params { c1: self.c1 * tn, c2: self.c2 * tn, ..*self };
            match newton(&q, s) {
                Ok(r) if arg(r) < PI * (1.0 - ROOT_ARG_MARGIN) && norm(r - s) < 0.5 * norm(s) => {
                    s = r;
                    t = tn;
                    dt = (dt * 2.0).min(0.25);
                }
                _ => {
                    dt *= 0.25;
                    if dt < ROOT_CONTINUATION_MIN_STEP {
                        // the root approaches the cut (arg -> pi) or vanishes from the sheet
                        let res = norm(q.z(s)) / (self.m * s.norm_sqr() + self.k1 + self.k2);
                        return Err(PoleError::NoConvergence { at: s, residual: res });
                    }
                }
            }
        }
        if !(s.im > 0.0 && s.re <= 0.0) {
            let res = norm(self.z(s)) / (self.m * s.norm_sqr() + self.k1 + self.k2);
            return Err(PoleError::NoConvergence { at: s, residual: res });
        }
        let dz = self.dz(s);
        let p1 = self.p(1, s);
        let p2 = self.p(2, s);
        Ok(Pole {
            lambda: s,
            dz,
            res_k12: p1 * p2 / dz,
            res_p1sq: p1 * p1 / dz,
            res_p2sq: p2 * p2 / dz,
            res_g1: p1 / dz,
            res_g2: p2 / dz,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn default_pole_matches_model_md() {
        let p = Params::default();
        let pole = p.pole().unwrap();
        // model.md: lambda = -105.614131515 + 3478.88560182 i, period 1.80609 ms
        let d = [
            (pole.lambda.re + 105.614131515).abs(),
            (pole.lambda.im - 3478.88560182).abs(),
            (pole.damped_period() * 1e3 - 1.80609).abs(),
            norm(p.z(pole.lambda)) / (p.m * pole.lambda.norm_sqr() + p.k1 + p.k2),
        ];
        eprintln!("pole vs model.md: |d re| {:.1e}, |d im| {:.1e}, |d period| {:.1e} ms; |Z|/scale {:.1e}", d[0], d[1], d[2], d[3]);
        // bounds: half a unit of the last digit model.md gives (measured 2.5e-10, 4.8e-10,
        // 1.4e-6) and 10x the residual measured (5e-17)
        for (i, b) in [5e-10, 5e-9, 5e-6, 5e-16].iter().enumerate() {
            assert!(d[i] <= *b, "{i}: {:e} {}", d[i], pole.lambda);
        }
    }
    #[test]
    fn heavily_damped_has_no_oscillatory_pole() {
        let p = Params { c1: 5e7, c2: 5e7, alpha1: 0.9, alpha2: 0.9, ..Params::default() };
        match p.pole() {
            Err(e @ PoleError::NoOscillatoryPole { .. }) => assert!(e.to_string().contains("no oscillatory pole")),
            other => panic!("expected NoOscillatoryPole, got {other:?}"),
        }
        // the root itself still exists and is a zero of Z in quadrant II
        let r = p.root().unwrap();
        assert!(r.lambda.re < 0.0 && r.lambda.im > 0.0);
        let res = norm(p.z(r.lambda)) / (p.m * r.lambda.norm_sqr() + p.k1 + p.k2);
        eprintln!("heavily damped root: |Z|/scale {res:.1e}");
        assert!(res <= 1e-15, "{res:e}"); // measured 1.8e-16
    }
    #[test]
    fn roots_over_a_parameter_sweep_are_zeros() {
        let mut worst = 0.0f64;
        for &a in &[0.01, 0.1, 0.3, 0.5, 0.7, 0.95] {
            for &c in &[0.0, 1e3, 1e5, 1e6, 1e7] {
                let p = Params { alpha1: a, alpha2: a * 0.5, c1: c, c2: 2.0 * c, ..Params::default() };
                let r = p.root().unwrap();
                let scale = p.m * r.lambda.norm_sqr() + p.k1 + p.k2;
                let res = norm(p.z(r.lambda)) / scale;
                worst = worst.max(res);
                assert!(res <= 1e-15, "a={a} c={c} {}: {res:e}", r.lambda);
                assert!(r.lambda.im > 0.0 && r.lambda.re <= 0.0);
            }
        }
        eprintln!("parameter sweep: worst |Z|/scale {worst:.1e}"); // measured 2.7e-16
    }
}
