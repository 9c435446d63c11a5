//! Exact forces after a unit ramp of one sleeve, by numerical inversion of the Laplace
//! transform (fixed Talbot contour; Abate & Valkó 2004, Int. J. Numer. Meth. Engng 60).
//!
//! The isolator at rest, `x_j(t) = t` for t >= 0 (the other sleeve held): with the transfer
//! functions of article Eq. 2 (docs/model.md), `F1 = -K11 x1 + K12 x2`, `F2 = K12 x1 - K22 x2`
//! and `X_j(s) = 1/s^2`. The pair of poles at the zeros `lambda, conj(lambda)` of
//! `Z = m s^2 + P1 + P2` is taken out before the inversion and added back in closed form,
//! `2 Re[R e^{lambda t}]` with `R = N(lambda)/(Z'(lambda) lambda^2)`, so the contour needs to
//! enclose only the branch cut on the negative real axis and the double pole at 0, whatever
//! the bushing's frequency. This is independent of the time stepper: the stepper uses it for
//! the response to a kink of its inputs (`stepper::kink_tables`), and the tests check it
//! against the residue + branch-cut oracle of `reference.rs`.

use crate::params::Params;
use crate::tolerances::TALBOT_NODES;
use num_complex::Complex64;
use std::f64::consts::PI;

/// The exact ramp responses of one bushing at many times.
#[derive(Debug, Clone)]
pub struct RampResponse {
    p: Params,
    /// the input is `t^k / k!` (1: the ramp), `X = 1/s^{k+1}`
    k: i32,
    lambda: Complex64,
    /// residues of `[-K11, K12, -K22, G1, G2] / s^2` at lambda (`Gi = Pi/Z`: the mass)
    res: [Complex64; 5],
}

impl RampResponse {
    /// `None` when the poles cannot be found (`Params::root` fails).
    pub fn new(p: &Params) -> Option<Self> {
        Self::power(p, 1)
    }

    /// The response to `x_j = t_+^k / k!` instead of the ramp (k >= 1).
    pub fn power(p: &Params, k: i32) -> Option<Self> {
        let pole = p.root().ok()?;
        let l = pole.lambda;
        let l2 = pole.dz * l.powi(k + 1);
        let p1 = p.p(1, l);
        let p2 = p.p(2, l);
        // at a zero of Z: m l^2 + P2 = -P1, so K11's numerator P1 (m l^2 + P2) = -P1^2
        let res = [p1 * p1 / l2, p1 * p2 / l2, p2 * p2 / l2, p1 / l2, p2 / l2];
        if res.iter().any(|r| !(r.re.is_finite() && r.im.is_finite())) {
            return None;
        }
        Some(RampResponse { p: *p, k, lambda: l, res })
    }

    /// The transforms `[-K11, K12, -K22, G1, G2](s) / s^2` minus their pole parts at lambda
    /// and conj(lambda).
    fn regular(&self, s: Complex64) -> [Complex64; 5] {
        let p = &self.p;
        // s^a on the principal branch (the contour never meets the cut): one logarithm
        let ls = s.ln();
        let p1 = p.k1 + p.c1 * (p.alpha1 * ls).exp();
        let p2 = p.k2 + p.c2 * (p.alpha2 * ls).exp();
        let ms2 = p.m * s * s;
        let inv = 1.0 / ((ms2 + p1 + p2) * s.powi(self.k + 1));
        let k = [-p1 * (ms2 + p2) * inv, p1 * p2 * inv, -p2 * (ms2 + p1) * inv, p1 * inv, p2 * inv];
        let a = 1.0 / (s - self.lambda);
        let b = 1.0 / (s - self.lambda.conj());
        let mut out = [Complex64::new(0.0, 0.0); 5];
        for j in 0..5 {
            out[j] = k[j] - self.res[j] * a - self.res[j].conj() * b;
        }
        out
    }

    /// `[F1, F2, y - y0]` at t for the unit ramp `x_j = t_+` of sleeve `sleeve` (0: x1,
    /// 1: x2) from rest [N, N, m per m/s].
    pub fn ramp(&self, sleeve: usize, t: f64) -> [f64; 3] {
        let v = self.all(t);
        if sleeve == 0 {
            [v[0], v[1], v[3]]
        } else {
            [v[1], v[2], v[4]]
        }
    }

    /// `[F1, F2]` of [`RampResponse::ramp`].
    pub fn forces(&self, sleeve: usize, t: f64) -> [f64; 2] {
        let v = self.ramp(sleeve, t);
        [v[0], v[1]]
    }

    /// `[-K11, K12, -K22, G1, G2]` applied to the unit ramp, at t > 0 (0 at t <= 0).
    fn all(&self, t: f64) -> [f64; 5] {
        if t <= 0.0 {
            return [0.0; 5];
        }
        let m = TALBOT_NODES;
        let r = 2.0 * m as f64 / (5.0 * t);
        // theta = 0: s = r, weight 1/2
        let g0 = self.regular(Complex64::new(r, 0.0));
        let e0 = (r * t).exp();
        let mut acc = g0.map(|g| 0.5 * e0 * g.re);
        for k in 1..m {
            let th = k as f64 * PI / m as f64;
            let cot = th.cos() / th.sin();
            let s = Complex64::new(r * th * cot, r * th);
            let sigma = th + (th * cot - 1.0) * cot;
            let w = (s * t).exp() * Complex64::new(1.0, sigma);
            let g = self.regular(s);
            for j in 0..5 {
                acc[j] += (w * g[j]).re;
            }
        }
        let pole = 2.0 * (self.lambda * t).exp();
        let mut out = [0.0; 5];
        for j in 0..5 {
            out[j] = acc[j] * r / m as f64 + (self.res[j] * pole).re;
        }
        out
    }
}
