//! Convolution-quadrature weights of the fractional derivative `D^a` based on BDF-p
//! (Lubich 1986, "Discretized fractional calculus", SIAM J. Math. Anal. 17).
//!
//! `D^a v(t_n) ~ h^{-a} sum_{j=0}^{n} omega_j v_{n-j}`, where `omega_j` are the Taylor
//! coefficients of `delta_p(zeta)^a`, `delta_p(zeta) = sum_{k=1}^{p} (1-zeta)^k / k`.
//! For p = 1 they are the Grünwald–Letnikov weights `(-1)^j binom(a, j)`.
//! They are computed by the recursion for the power of a polynomial (J.C.P. Miller,
//! Henrici, Applied and Computational Complex Analysis I, Sec. 1.6):
//! `f_0 = p_0^a`, `f_n = 1/(n p_0) sum_{k=1}^{min(n,p)} ((a+1) k - n) p_k f_{n-k}`.

/// Coefficients `p_0..p_p` of `delta_p(zeta)` in powers of zeta.
use crate::elementary::powf;
pub fn bdf_polynomial(order: usize) -> Vec<f64> {
    // sum_{k=1}^{p} (1 - zeta)^k / k, expanded with binomials
    let mut c = vec![0.0; order + 1];
    for k in 1..=order {
        let mut binom = 1.0; // binom(k, i)
        for i in 0..=k {
            let sign = if i % 2 == 0 { 1.0 } else { -1.0 };
            c[i] += sign * binom / k as f64;
            binom = binom * (k - i) as f64 / (i + 1) as f64;
        }
    }
    c
}

/// Generator of the weights omega_0, omega_1, ... (recursive, O(p) per weight).
#[derive(Debug, Clone)]
pub struct WeightRecursion {
    a: f64,
    poly: Vec<f64>,
    /// all weights computed so far
    pub w: Vec<f64>,
}

impl WeightRecursion {
    pub fn new(a: f64, order: usize) -> Self {
        let poly = bdf_polynomial(order);
        let w0 = powf(poly[0], a);
        WeightRecursion { a, poly, w: vec![w0] }
    }
    /// Extends the table to hold omega_0..=omega_n.
    pub fn extend_to(&mut self, n: usize) {
        let p0 = self.poly[0];
        while self.w.len() <= n {
            let m = self.w.len();
            let mut s = 0.0;
            for k in 1..self.poly.len().min(m + 1) {
                s += ((self.a + 1.0) * k as f64 - m as f64) * self.poly[k] * self.w[m - k];
            }
            self.w.push(s / (m as f64 * p0));
        }
    }
}

/// The first `n + 1` weights.
pub fn weights(a: f64, order: usize, n: usize) -> Vec<f64> {
    let mut r = WeightRecursion::new(a, order);
    r.extend_to(n);
    r.w
}

/// Order of the BDF formula behind the convolution quadrature of `D^alpha`.
///
/// CQ is stable when the sector `|arg s| <= alpha pi/2` that `s^alpha` maps the right
/// half-plane into lies inside the A(theta) stability sector of the BDF method (Lubich 1986):
/// BDF4 (theta = 73.35 deg) up to alpha = 0.81, BDF3 (86.03 deg) up to 0.95, BDF2
/// (A-stable) always. With a margin: order 4 for alpha <= 0.75, 3 for alpha <= 0.9, else 2.
pub fn bdf_order(alpha: f64) -> usize {
    if alpha <= 0.75 {
        4
    } else if alpha <= 0.9 {
        3
    } else {
        2
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn gl_weights_are_binomials() {
        let a = 0.37;
        let w = weights(a, 1, 10);
        let mut b = 1.0;
        for (j, wj) in w.iter().enumerate() {
            assert!((wj - b).abs() < 1e-15, "j={j}");
            b *= (j as f64 - a) / (j as f64 + 1.0);
        }
    }
    #[test]
    fn bdf2_polynomial() {
        let c = bdf_polynomial(2);
        assert_eq!(c, vec![1.5, -2.0, 0.5]);
        // weights of order a=1 reproduce the polynomial itself
        let w = weights(1.0, 4, 6);
        let p = bdf_polynomial(4);
        for j in 0..=4 { assert!((w[j] - p[j]).abs() < 1e-14); }
        assert!(w[5].abs() < 1e-14 && w[6].abs() < 1e-14);
    }
    #[test]
    fn weights_sum_to_zero() {
        // delta(1)^a = 0: the weights sum to zero, slowly. The partial sum is the coefficient
        // of zeta^N in delta(zeta)^a / (1 - zeta) = (1 - zeta)^(a-1) q(zeta)^a with q(1) = 1,
        // i.e. N^-a / Gamma(1-a) (1 + O(1/N)) (Darboux)
        let (a, n) = (0.5, 200_000usize);
        let w = weights(a, 3, n);
        let s: f64 = w.iter().sum();
        let expected = powf(n as f64, -a) / crate::special::gamma(1.0 - a);
        assert!(((s - expected) / expected).abs() < 1e-4, "{s} vs {expected}");
    }
}
