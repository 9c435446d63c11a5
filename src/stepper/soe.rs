//! Sum-of-exponentials form of the far-history convolution weights.
//!
//! For j > L the CQ weights of `delta_p(zeta)^a` (see `weights.rs`) have the exact integral
//! representation (deform the Cauchy integral for the Taylor coefficient onto the branch cut
//! `zeta = e^x`, `x > 0`, of `(1 - zeta)^a`; numerics.md, Lubich–Schädle fast convolution):
//!
//! `omega_j = -(sin(pi a)/pi) int_0^X (e^x - 1)^a Q(e^x)^a e^{-j x} dx + O(R^{-j})`,
//!
//! `Q(zeta) = delta_p(zeta)/(1 - zeta)`, `R = e^X` below the smallest root of Q (1.78 for
//! p = 4, 2.35 for p = 3, 3 for p = 2). With `x = e^s` the integrand decays
//! double-exponentially for large s and like `x^{1+a}` for small s, so the trapezoid rule in
//! s converges exponentially (strip half-width just under pi/2). The nodes give
//! `omega_j ~ sum_k c_k r_k^j`, `r_k = e^{-x_k}`, `c_k < 0`; the part of the rule below the
//! last node (x < x_M, where `e^{-j x} ~ 1 - j x` for every j up to the horizon) is summed as
//! a geometric series and folded into one extra mode. Far history then is a set of scalar
//! recursions `N_k <- N_k + (v - d_k N_k)`, `d_k = -expm1(-x_k)` (numerics.md).

use crate::tolerances::{SOE_HIGH_EXPONENT, SOE_LOW_CUT, SOE_STEP_LN};
use std::f64::consts::PI;

/// One decaying mode of the far-history kernel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mode {
    /// rate per step `x_k` (`r_k = e^{-x_k}`)
    pub x: f64,
    /// coefficient `c_k` in `omega_j ~ sum c_k e^{-j x_k}`
    pub c: f64,
}

/// `Q(zeta) = sum_{k=1}^{p} (1 - zeta)^{k-1}/k`.
fn q_factor(order: usize, zeta: f64) -> f64 {
    let w = 1.0 - zeta;
    let mut s = 0.0;
    let mut wp = 1.0;
    for k in 1..=order {
        s += wp / k as f64;
        wp *= w;
    }
    s
}

/// Modes approximating omega_j for `recent < j <= horizon` (relative accuracy ~1e-9 with the
/// tolerances of `tolerances.rs`).
pub fn far_modes(a: f64, order: usize, recent: usize, horizon: f64) -> Vec<Mode> {
    let g0 = -(PI * a).sin() / PI;
    let g = |x: f64| g0 * x.exp_m1().powf(a) * q_factor(order, x.exp()).powf(a);
    let eta = SOE_STEP_LN;
    let x_hi = SOE_HIGH_EXPONENT / (recent as f64 + 1.0);
    let x_lo = SOE_LOW_CUT / horizon.max(recent as f64 + 2.0);
    let s_hi = x_hi.ln();
    let m_last = ((s_hi - x_lo.ln()) / eta).ceil() as usize;
    let mut modes = Vec::with_capacity(m_last + 2);
    for m in 0..=m_last {
        let x = (s_hi - m as f64 * eta).exp();
        modes.push(Mode { x, c: eta * x * g(x) });
    }
    // tail of the trapezoid sum below the last node: sum_{m>M} eta g0 x_m^{1+a} e^{-j x_m}
    // ~ T0 (1 - j x*) with T_p = eta g0 x_M^{p+a} / (e^{(p+a) eta} - 1)
    let xm = (s_hi - m_last as f64 * eta).exp();
    let t0 = eta * g0 * xm.powf(1.0 + a) / ((1.0 + a) * eta).exp_m1();
    let t1 = eta * g0 * xm.powf(2.0 + a) / ((2.0 + a) * eta).exp_m1();
    // for orders so small that the tail underflows (a = 5e-324: t0 = t1 = 0) the tail mode is
    // inert instead of 0/0
    if t0 != 0.0 && (t1 / t0).is_finite() && t1 / t0 > 0.0 {
        modes.push(Mode { x: t1 / t0, c: t0 });
    } else {
        modes.push(Mode { x: xm, c: 0.0 });
    }
    modes
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stepper::isolator::RECENT;
    use crate::stepper::weights::weights;

    fn check(a: f64, order: usize, recent: usize, horizon: f64, nmax: usize) -> f64 {
        let modes = far_modes(a, order, recent, horizon);
        let w = weights(a, order, nmax);
        let mut worst: f64 = 0.0;
        let mut j = recent + 1;
        while j <= nmax {
            let approx: f64 = modes.iter().map(|m| m.c * (-(j as f64) * m.x).exp()).sum();
            worst = worst.max(((approx - w[j]) / w[j]).abs());
            j += 1 + j / 50;
        }
        worst
    }
    #[test]
    fn soe_matches_recursive_weights() {
        // (a, BDF order, measured today): asserted at 3x
        for &(a, p, today) in &[(0.15, 4, 6.8e-10), (0.3, 4, 1.1e-9), (0.075, 4, 7.7e-10), (0.15, 3, 6.8e-10), (0.9, 4, 4.8e-9), (0.5, 2, 1.7e-9)] {
            let e = check(a, p, RECENT, 1e9, 1_000_000);
            eprintln!("a={a} p={p}: modes {} max rel err {e:e}", far_modes(a, p, RECENT, 1e9).len());
            assert!(e < 3.0 * today, "a={a} p={p}: {e:e}");
        }
    }
}
