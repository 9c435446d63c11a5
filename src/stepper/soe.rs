//! Sum-of-exponentials form of the far-history convolution weights.
//!
//! For j > L the CQ weights of `delta_p(zeta)^a` (see `weights.rs`) have the exact integral
//! representation (deform the Cauchy integral for the Taylor coefficient onto the branch cut
//! `zeta = e^x`, `x > 0`, of `(1 - zeta)^a`; the representation behind Lubich and Schädle's
//! fast convolution, SIAM J. Sci. Comput. 24 (2002)):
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
//! recursions `N_k <- (N_k + v) - d_k N_k` (a fused multiply-add), `d_k = -expm1(-x_k)`:
//! the form with `r_k = 1 - d_k` would round away the slowest modes' decay.

use crate::tolerances::{SOE_GAUSS_CUT, SOE_GAUSS_NODES, SOE_HIGH_EXPONENT, SOE_LOW_CUT, SOE_STEP_LN};
use nalgebra::{DMatrix, SymmetricEigen};
use std::f64::consts::PI;
use crate::elementary::{exp, exp_m1, ln, powf, sin};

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
/// tolerances of `tolerances.rs`): the trapezoid rule's modes ([`trapezoid_modes`]) with the
/// slowest ones compressed ([`compress_slow_modes`]).
pub fn far_modes(a: f64, order: usize, recent: usize, horizon: f64) -> Vec<Mode> {
    compress_slow_modes(trapezoid_modes(a, order, recent, horizon), horizon.max(recent as f64 + 2.0))
}

/// The modes with rates below `SOE_GAUSS_CUT / horizon` replaced by the `SOE_GAUSS_NODES`-point
/// Gauss rule of the discrete measure they form.
///
/// Over the whole horizon (`j <= horizon`) such a mode sees `e^{-j x}` only for
/// `j x <= SOE_GAUSS_CUT`, where `e^{-t}` is a polynomial of low degree to ~1e-12; the
/// n-point Gauss rule of the measure `sum_m |c_m| delta(x - x_m)` sums every polynomial of
/// degree `2n - 1` exactly, so it reproduces their sum `sum_m c_m e^{-j x_m}` to
/// `~2 (C^2/16)^n / (2n)!` of their total weight (C = `SOE_GAUSS_CUT`; 1.7e-12 for C = 2,
/// n = 6; measured: the rounding of the sum) at every lag up to the horizon, with n modes instead of the ~17 that the trapezoid
/// rule spends on the three decades below `1/horizon`. All `c_m` have one sign, so the measure is positive and its Gauss nodes
/// lie inside the cluster (positive rates, coefficients of the same sign). The rule comes
/// from the Lanczos recurrence of the measure (Golub–Welsch: the nodes are the eigenvalues
/// of its Jacobi matrix, the weights the squared first components of the eigenvectors).
pub fn compress_slow_modes(modes: Vec<Mode>, horizon: f64) -> Vec<Mode> {
    let n = SOE_GAUSS_NODES;
    let scale = SOE_GAUSS_CUT / horizon;
    let (slow, mut kept): (Vec<Mode>, Vec<Mode>) = modes.into_iter().partition(|m| m.x <= scale);
    let sign = slow.first().map_or(0.0, |m| m.c.signum());
    let one_sign = slow.iter().all(|m| m.c.signum() == sign && m.c != 0.0);
    if slow.len() <= n || !one_sign {
        kept.extend(slow);
        return kept;
    }
    // Lanczos on diag(z), z = x / scale in (0, 1], from q0 ~ sqrt(|c|), fully reorthogonalized
    let z: Vec<f64> = slow.iter().map(|m| m.x / scale).collect();
    let mu0: f64 = slow.iter().map(|m| m.c.abs()).sum();
    let mut q: Vec<Vec<f64>> = vec![slow.iter().map(|m| (m.c.abs() / mu0).sqrt()).collect()];
    let (mut alpha, mut beta) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for k in 0..n {
        let mut w: Vec<f64> = z.iter().zip(&q[k]).map(|(zi, qi)| zi * qi).collect();
        alpha.push(w.iter().zip(&q[k]).map(|(a, b)| a * b).sum::<f64>());
        for _ in 0..2 {
            for qj in &q {
                let p: f64 = w.iter().zip(qj).map(|(a, b)| a * b).sum();
                w.iter_mut().zip(qj).for_each(|(a, b)| *a -= p * b);
            }
        }
        if k + 1 < n {
            let b = w.iter().map(|v| v * v).sum::<f64>().sqrt();
            beta.push(b);
            q.push(w.iter().map(|v| v / b).collect());
        }
    }
    let jacobi = DMatrix::from_fn(n, n, |i, j| if i == j { alpha[i] } else if i + 1 == j { beta[i] } else if j + 1 == i { beta[j] } else { 0.0 });
    let eig = SymmetricEigen::new(jacobi);
    for i in 0..n {
        let v0 = eig.eigenvectors[(0, i)];
        kept.push(Mode { x: eig.eigenvalues[i] * scale, c: sign * mu0 * v0 * v0 });
    }
    kept
}

/// The trapezoid rule's modes for `recent < j <= horizon` (module doc), fastest first, and
/// the one mode that stands for the nodes below the last.
pub fn trapezoid_modes(a: f64, order: usize, recent: usize, horizon: f64) -> Vec<Mode> {
    let g0 = -sin(PI * a) / PI;
    let g = |x: f64| g0 * powf(exp_m1(x), a) * powf(q_factor(order, exp(x)), a);
    let eta = SOE_STEP_LN;
    let x_hi = SOE_HIGH_EXPONENT / (recent as f64 + 1.0);
    let x_lo = SOE_LOW_CUT / horizon.max(recent as f64 + 2.0);
    let s_hi = ln(x_hi);
    let m_last = ((s_hi - ln(x_lo)) / eta).ceil() as usize;
    let mut modes = Vec::with_capacity(m_last + 2);
    for m in 0..=m_last {
        let x = exp(s_hi - m as f64 * eta);
        modes.push(Mode { x, c: eta * x * g(x) });
    }
    // tail of the trapezoid sum below the last node: sum_{m>M} eta g0 x_m^{1+a} e^{-j x_m}
    // ~ T0 (1 - j x*) with T_p = eta g0 x_M^{p+a} / (e^{(p+a) eta} - 1)
    let xm = exp(s_hi - m_last as f64 * eta);
    let t0 = eta * g0 * powf(xm, 1.0 + a) / exp_m1((1.0 + a) * eta);
    let t1 = eta * g0 * powf(xm, 2.0 + a) / exp_m1((2.0 + a) * eta);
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
    use crate::stepper::kernel::RECENT;
    use crate::stepper::weights::weights;

    fn check(a: f64, order: usize, recent: usize, horizon: f64, nmax: usize) -> f64 {
        let modes = far_modes(a, order, recent, horizon);
        let w = weights(a, order, nmax);
        let mut worst: f64 = 0.0;
        let mut j = recent + 1;
        while j <= nmax {
            let approx: f64 = modes.iter().map(|m| m.c * exp(-(j as f64) * m.x)).sum();
            worst = worst.max(((approx - w[j]) / w[j]).abs());
            j += 1 + j / 50;
        }
        worst
    }
    /// The Gauss compression against the trapezoid modes it replaces, at lags up to the
    /// horizon (the exact weights are out of reach there; the trapezoid rule's own error is
    /// the test below).
    #[test]
    fn gauss_compression_keeps_the_trapezoid_sum_up_to_the_horizon() {
        for &horizon in &[2e4, 1e6, 1e9, 1e12] {
            for &(a, p) in &[(0.075, 4), (0.15, 4), (0.5, 4), (0.65, 4), (0.85, 3), (0.95, 2)] {
                let full = trapezoid_modes(a, p, RECENT, horizon);
                let comp = far_modes(a, p, RECENT, horizon);
                assert!(comp.len() + 8 <= full.len(), "horizon {horizon}: {} -> {} modes", full.len(), comp.len());
                assert!(comp.iter().all(|m| m.x > 0.0 && m.c < 0.0));
                let sum = |ms: &[Mode], j: f64| ms.iter().map(|m| m.c * exp(-j * m.x)).sum::<f64>();
                let mut worst: f64 = 0.0;
                let mut j = RECENT as f64 + 1.0;
                while j <= horizon {
                    let (f, c) = (sum(&full, j), sum(&comp, j));
                    worst = worst.max(((c - f) / f).abs());
                    j *= 1.01;
                }
                eprintln!("horizon {horizon:e} a={a} p={p}: modes {} -> {}, max rel change {worst:e}", full.len(), comp.len());
                // measured today: <= 5.6e-15 (the rounding of the sums; horizon 1e12)
                assert!(worst < 2e-14, "horizon {horizon}, a={a}: {worst:e}");
            }
        }
    }

    /// With a horizon of 1e6 steps the exact weights are known over all of it, so this sees
    /// the compressed modes where they matter most.
    #[test]
    fn soe_matches_recursive_weights_over_the_whole_horizon() {
        for &(a, p, today) in &[(0.15, 4, 6.8e-10), (0.5, 4, 1.7e-9), (0.9, 2, 4.8e-9)] {
            let e = check(a, p, RECENT, 1e6, 1_000_000);
            eprintln!("a={a} p={p}: modes {} max rel err {e:e}", far_modes(a, p, RECENT, 1e6).len());
            assert!(e < 3.0 * today, "a={a} p={p}: {e:e}");
        }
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
