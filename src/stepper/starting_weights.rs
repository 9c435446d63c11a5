//! Lubich's starting weights for the convolution quadrature (Lubich 1986, Sec. 4; Diethelm,
//! "The Analysis of Fractional Differential Equations", Sec. 7.3).
//!
//! The CQ of `D^a` applied to `v = (t/h)^q` (v_0 = 0, constant history) is off by
//! `E_q(n) = Gamma(q+1)/Gamma(q+1-a) n^{q-a} - sum_{m<n} omega_m (n-m)^q` at level n (in units
//! of `h^{q-a}`). Adding `W_{n,1} v_1 + W_{n,2} v_2` with
//! `W_{n,1} + 2^q W_{n,2} = E_q(n)`, q = 1, 2, i.e. `W_{n,2} = (E_2 - E_1)/2`,
//! `W_{n,1} = 2 E_1 - E_2`, makes it exact for `t` and `t^2` after the kink of the inputs at
//! t0; level 1 only knows v_1 and gets `W_1 = E_1(1)` (exact for t).

use crate::special::gamma;
use crate::elementary::powf;

/// The quadrature's errors `(E_1(n), E_2(n))` on `t/h` and `(t/h)^2` at levels n = 1..=len
/// (index n-1) from the CQ weights `w` (len <= w.len()), in units of `h^{1-a}`, `h^{2-a}`.
/// `E_1` is also the quadrature's error at m steps after a kink (`ElementKernel::kink_cq`).
pub fn cq_errors(w: &[f64], a: f64, len: usize) -> Vec<[f64; 2]> {
    let c1 = 1.0 / gamma(2.0 - a);
    let c2 = 2.0 / gamma(3.0 - a);
    // sum_{m<n} omega_m (n-m)^q from the running sums of omega_m, m omega_m, m^2 omega_m
    let (mut sa, mut sb, mut sc) = (0.0, 0.0, 0.0);
    (1..=len)
        .map(|n| {
            let mf = (n - 1) as f64;
            sa += w[n - 1];
            sb += mf * w[n - 1];
            sc += mf * mf * w[n - 1];
            let nf = n as f64;
            let s1 = nf * sa - sb;
            let s2 = nf * nf * sa - 2.0 * nf * sb + sc;
            [c1 * powf(nf, 1.0 - a) - s1, c2 * powf(nf, 2.0 - a) - s2]
        })
        .collect()
}

/// `(W_{n,1}, W_{n,2})` for n = 1..=len (index n-1) from the errors of [`cq_errors`].
pub fn starting_weights(errors: &[[f64; 2]]) -> Vec<[f64; 2]> {
    errors.iter().enumerate().map(|(i, &[e1, e2])| if i == 0 { [e1, 0.0] } else { [2.0 * e1 - e2, 0.5 * (e2 - e1)] }).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stepper::weights::weights;

    /// With the starting weights the CQ is exact for t and t^2 at every level.
    #[test]
    fn exact_for_t_and_t_squared() {
        for &(a, p) in &[(0.15, 4), (0.5, 3), (0.95, 2)] {
            let w = weights(a, p, 300);
            let corr = starting_weights(&cq_errors(&w, a, 300));
            for q in [1.0f64, 2.0] {
                for n in 2..=300usize {
                    let cq: f64 = (0..n).map(|m| w[m] * powf((n - m) as f64, q)).sum();
                    let [w1, w2] = corr[n - 1];
                    let got = cq + w1 * 1.0 + w2 * powf(2f64, q);
                    let exact = gamma(q + 1.0) / gamma(q + 1.0 - a) * powf(n as f64, q - a);
                    assert!((got - exact).abs() <= 1e-9 * exact, "a={a} q={q} n={n}: {got} vs {exact}");
                }
            }
        }
    }
}
