//! Dynamic stiffness in the Laplace domain (model.md "Transfer functions", article Eq. 2).
//!
//! `Z = m s^2 + P1(s) + P2(s)`, `K11 = P1 (m s^2 + P2)/Z`, `K22 = P2 (m s^2 + P1)/Z`,
//! `K12 = K21 = P1 P2 / Z`, with `Pi(s) = ki + ci s^ai` on the principal branch.
//! Forces: `F1 = -K11 x1 + K12 x2`, `F2 = K12 x1 - K22 x2`, `y = (P1 x1 + P2 x2)/Z`.

use crate::params::Params;
use num_complex::Complex64;
use crate::elementary::{powf, to_polar};

/// `s^a` on the principal branch (cut on the negative real axis); `0^a = 0`.
pub fn cpow(s: Complex64, a: f64) -> Complex64 {
    if s == Complex64::new(0.0, 0.0) {
        return Complex64::new(0.0, 0.0);
    }
    let (r, th) = to_polar(s);
    Complex64::from_polar(powf(r, a), a * th)
}

/// The four transfer functions at one value of s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stiffness {
    pub p1: Complex64,
    pub p2: Complex64,
    pub z: Complex64,
    pub k11: Complex64,
    pub k12: Complex64,
    pub k22: Complex64,
}

impl Params {
    /// `Pi(s) = ki + ci s^ai`, i = 1 or 2.
    pub fn p(&self, i: usize, s: Complex64) -> Complex64 {
        match i {
            1 => self.k1 + self.c1 * cpow(s, self.alpha1),
            _ => self.k2 + self.c2 * cpow(s, self.alpha2),
        }
    }
    /// Denominator `Z(s) = m s^2 + P1(s) + P2(s)`.
    pub fn z(&self, s: Complex64) -> Complex64 {
        self.m * s * s + self.p(1, s) + self.p(2, s)
    }
    /// `Z'(s) = 2 m s + a1 c1 s^(a1-1) + a2 c2 s^(a2-1)` (corrected Eq. 11-a).
    pub fn dz(&self, s: Complex64) -> Complex64 {
        2.0 * self.m * s
            + self.alpha1 * self.c1 * cpow(s, self.alpha1) / s
            + self.alpha2 * self.c2 * cpow(s, self.alpha2) / s
    }
    /// All transfer functions at s.
    pub fn stiffness(&self, s: Complex64) -> Stiffness {
        let p1 = self.p(1, s);
        let p2 = self.p(2, s);
        let ms2 = self.m * s * s;
        let z = ms2 + p1 + p2;
        Stiffness { p1, p2, z, k11: p1 * (ms2 + p2) / z, k12: p1 * p2 / z, k22: p2 * (ms2 + p1) / z }
    }
    /// Dynamic stiffness at a frequency `f` in Hz (s = i 2 pi f).
    pub fn stiffness_hz(&self, f: f64) -> Stiffness {
        self.stiffness(Complex64::new(0.0, 2.0 * std::f64::consts::PI * f))
    }
}

#[cfg(test)]
mod tests {
    use crate::elementary::norm;
    use super::*;
    #[test]
    fn static_limit_is_k0() {
        let p = Params::default();
        let k = p.stiffness_hz(1e-30);
        // K = k0 + O(s^alpha): at 1e-30 Hz, |s|^0.15 c/k ~ 1e-5 (c/k = 0.1 s^alpha)
        let w = 2.0 * std::f64::consts::PI * 1e-30;
        let expect = 0.1 * powf(w, p.alpha1);
        for v in [k.k11, k.k12, k.k22] {
            let d = norm(v / p.k0() - 1.0);
            eprintln!("K(1e-30 Hz)/k0 - 1 = {d:.2e} (s^alpha c/k = {expect:.2e})");
            assert!(d <= 2.0 * expect, "{v}");
        }
    }
    #[test]
    fn identities() {
        let p = Params { alpha2: 0.3, k2: 1.0e6, ..Params::default() };
        let s = Complex64::new(-3.0, 700.0);
        let k = p.stiffness(s);
        // K11 = P1 - P1^2/Z
        let d = norm(k.k11 - (k.p1 - k.p1 * k.p1 / k.z)) / norm(k.k11);
        // dz by central difference (truncation ~ h^2 |Z^(3)|/6, rounding ~ eps |Z| / h)
        let h = 1e-3;
        let num = (p.z(s + h) - p.z(s - h)) / (2.0 * h);
        let dd = norm(num - p.dz(s)) / norm(p.dz(s));
        eprintln!("K11 identity {d:.1e}, dZ/ds vs central difference {dd:.1e}");
        assert!(d <= 1e-15, "{d:e}"); // measured 2.1e-16
        assert!(dd <= 1e-9, "{dd:e}"); // measured 3.0e-10
    }
}
