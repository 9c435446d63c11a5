//! Outputs between grid nodes (`dense_output`): cubic Lagrange through the last levels, and
//! near t0 the power laws of the response to the inputs' kink.

use super::interpolation::{lagrange, solve_small};
use crate::elementary::powf;
use crate::special::gamma;
use super::level::Committed;
use super::values::Outputs;
use crate::params::Params;

/// Outputs at `t_n + s h` (0 < s < 1) from the committed levels and the provisional level
/// n+1: cubic Lagrange through levels n-2..n+1; near t0, where the response to the inputs'
/// kink grows like `t^{1-a}` (forces) and `t^{3-a}` (mass), no node before t0 is used:
/// quadratic through levels 0, 1, 2 in the second interval and the power law itself in the
/// first.
pub(super) fn dense_output(c: &Committed, p: &Params, ch: [f64; 2], next: Outputs, s: f64) -> Outputs {
    let o = &c.outs;
    match c.n {
        0 => {
            // F_i - F_i(t0) ~ -dx_i (k_i t + c_i t^{1-a_i}/Gamma(2-a_i)): the shape
            // (k_i s + c_i h^{-a_i} s^{1-a_i}/Gamma(2-a_i)) normalized to 1 at s = 1
            
            let r = o[2];
            let shape = |k: f64, ch: f64, a: f64| {
                let fr = ch / gamma(2.0 - a);
                (k * s + fr * powf(s, 1.0 - a)) / (k + fr)
            };
            Outputs {
                f1: r.f1 + (next.f1 - r.f1) * shape(p.k1, ch[0], p.alpha1),
                f2: r.f2 + (next.f2 - r.f2) * shape(p.k2, ch[1], p.alpha2),
                y: r.y + (next.y - r.y) * powf(s, 3.0 - p.alpha1.max(p.alpha2)),
            }
        }
        1 | 2 => {
            // F_i - F_i(t0) fitted by A t + B t^{1-a_i} (+ C t^2) through levels 1..n+1
            // (times in units of h), y by a polynomial through levels 0..n+1
            let n = c.n as usize;
            
            let u = n as f64 + s;
            // levels 0..=n+1 (fixed-size: no allocation in the stepping loop)
            let all = [o[0], o[1], o[2], next];
            let pts: &[Outputs] = if n == 1 { &all[1..] } else { &all[..] };
            let values = |g: fn(&Outputs) -> f64| {
                let mut v = [0.0; 4];
                for (vi, q) in v.iter_mut().zip(pts) {
                    *vi = g(q);
                }
                v
            };
            let k = pts.len();
            let base = pts[0];
            let fit = |g: fn(&Outputs) -> f64, a: f64| {
                let basis = |t: f64| [t, powf(t, 1.0 - a), t * t];
                let m = n + 1; // unknowns: n = 1 -> A, B; n = 2 -> A, B, C
                let mut mat = [[0.0; 4]; 3];
                for (r, row) in mat.iter_mut().enumerate().take(m) {
                    let b = basis((r + 1) as f64);
                    row[..m].copy_from_slice(&b[..m]);
                    row[3] = g(&pts[r + 1]) - g(&base);
                }
                match solve_small(&mut mat, m) {
                    Some(c) => g(&base) + (0..m).map(|j| c[j] * basis(u)[j]).sum::<f64>(),
                    None => lagrange(&values(g)[..k], u),
                }
            };
            Outputs {
                f1: fit(|q| q.f1, p.alpha1),
                f2: fit(|q| q.f2, p.alpha2),
                y: lagrange(&values(|q| q.y)[..k], u),
            }
        }
        _ => {
            // cubic through levels n-2, n-1, n, n+1 at u = 2 + s
            let pts = [o[0], o[1], o[2], next];
            let f = |g: fn(&Outputs) -> f64| lagrange(&pts.map(|q| g(&q)), 2.0 + s);
            Outputs { f1: f(|q| q.f1), f2: f(|q| q.f2), y: f(|q| q.y) }
        }
    }
}
