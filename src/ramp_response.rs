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
use crate::elementary::{cos, exp, ln, sin};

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

    /// The transforms `[-K11, K12, -K22, G1, G2](s) / s^{k+1}` minus their pole parts at
    /// lambda and conj(lambda), for each response of `rs` (one bushing, its own k each): the
    /// bushing's part is computed once.
    fn regular(rs: &[RampResponse], s: Complex64, out: &mut [[Complex64; 5]]) {
        let p = &rs[0].p;
        // s^a on the principal branch (the contour never meets the cut): one logarithm
        let ls = ln(s);
        let p1 = p.k1 + p.c1 * exp(p.alpha1 * ls);
        let p2 = p.k2 + p.c2 * exp(p.alpha2 * ls);
        let ms2 = p.m * s * s;
        let base = 1.0 / ((ms2 + p1 + p2) * s);
        let kb = [-p1 * (ms2 + p2) * base, p1 * p2 * base, -p2 * (ms2 + p1) * base, p1 * base, p2 * base];
        for (r, o) in rs.iter().zip(out.iter_mut()) {
            let sk = 1.0 / s.powi(r.k);
            let a = 1.0 / (s - r.lambda);
            let b = 1.0 / (s - r.lambda.conj());
            for j in 0..5 {
                o[j] = kb[j] * sk - r.res[j] * a - r.res[j].conj() * b;
            }
        }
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
        Self::all_of(std::slice::from_ref(self), t)[0]
    }

    /// [`RampResponse::ramp`] of both sleeves for each of `rs` (the same bushing, `t^k/k!`
    /// for their own k) at t, on one contour: what the kink tables need for every part at once.
    pub fn ramps(rs: &[RampResponse], t: f64) -> Vec<[[f64; 3]; 2]> {
        Self::all_of(rs, t).into_iter().map(|v| [[v[0], v[1], v[3]], [v[1], v[2], v[4]]]).collect()
    }

    /// [`RampResponse::all`] for each of `rs` (same parameters).
    fn all_of(rs: &[RampResponse], t: f64) -> Vec<[f64; 5]> {
        if t <= 0.0 {
            return vec![[0.0; 5]; rs.len()];
        }
        debug_assert!(rs.iter().all(|r| r.p == rs[0].p));
        let m = TALBOT_NODES;
        let r = 2.0 * m as f64 / (5.0 * t);
        let mut g = vec![[Complex64::new(0.0, 0.0); 5]; rs.len()];
        // theta = 0: s = r, weight 1/2
        Self::regular(rs, Complex64::new(r, 0.0), &mut g);
        let e0 = exp(r * t);
        let mut acc: Vec<[f64; 5]> = g.iter().map(|gi| gi.map(|x| 0.5 * e0 * x.re)).collect();
        for k in 1..m {
            let th = k as f64 * PI / m as f64;
            let cot = cos(th) / sin(th);
            let s = Complex64::new(r * th * cot, r * th);
            let sigma = th + (th * cot - 1.0) * cot;
            let w = exp(s * t) * Complex64::new(1.0, sigma);
            Self::regular(rs, s, &mut g);
            for (a, gi) in acc.iter_mut().zip(&g) {
                for j in 0..5 {
                    a[j] += (w * gi[j]).re;
                }
            }
        }
        rs.iter()
            .zip(acc)
            .map(|(resp, a)| {
                let pole = 2.0 * exp(resp.lambda * t);
                let mut out = [0.0; 5];
                for j in 0..5 {
                    out[j] = a[j] * r / m as f64 + (resp.res[j] * pole).re;
                }
                out
            })
            .collect()
    }
}
