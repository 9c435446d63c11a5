//! The start-up after t0, where the inputs' kink from rest makes the acceleration grow like
//! `t` and `t^{1-a}`: its shape ([`StartUp::shape_for`]) and the mass integration's start-up
//! weights that are exact for it ([`StartUp::weight`], from Numerov's residual
//! [`numerov_residual`]).

use crate::elementary::powf;
use crate::params::Params;
use crate::special::gamma;
use serde::{Deserialize, Serialize};

/// Number of levels that get the start-up weights of the mass integration (after t0 and after
/// a kink): Numerov's residual on `t^{b+2}` decays like `n^{b-4}`, below 1e-6 of its first
/// value by n = 16 for the exponents `b = 1 - a` that occur.
pub const START_LEN: u64 = 16;

/// What the start-up after t0 needs (the inputs' kink at t0 from rest).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub(super) struct StartUp {
    /// shape of the acceleration just after t0 (`shape_for`): pairs `(b, coef_b)`
    pub(super) shape: [[f64; 2]; 3],
    /// f at level 1
    pub(super) f_first: f64,
    /// `x_i(t0) + x_i'(t0) h` (set by the first step)
    pub(super) line: [f64; 2],
}

/// Numerov's residual `R_n(b)` on `y = t^{b+2}/((b+1)(b+2))` (so `y'' = t^b`, units h) at
/// level n after a kink at level 0, with `y = 0` before it: the exact second difference
/// minus Numerov's weighted accelerations.
pub(super) fn numerov_residual(n: u64, b: f64) -> f64 {
    let n = n as f64;
    let pw = |x: f64, e: f64| if x > 0.0 { powf(x, e) } else { 0.0 };
    let d = (b + 1.0) * (b + 2.0);
    let exact = (pw(n, b + 2.0) - 2.0 * pw(n - 1.0, b + 2.0) + pw(n - 2.0, b + 2.0)) / d;
    let numerov = (pw(n, b) + 10.0 * pw(n - 1.0, b) + pw(n - 2.0, b)) / 12.0;
    exact - numerov
}

impl StartUp {
    /// The start-up of a run from rest with the sleeves at `x` (a linear shape until the
    /// first step gives the inputs' slopes).
    pub(super) fn at_rest(x: [f64; 2]) -> StartUp {
        StartUp { shape: [[1.0, 1.0], [1.0, 0.0], [1.0, 0.0]], f_first: 0.0, line: x }
    }

    /// Shape of the acceleration just after t0: from rest with input slopes `dx` it grows as
    /// `y'' ~ sum_i dx_i (k_i t + c_i t^{1-a_i}/Gamma(2-a_i))/m` (the elastic and the
    /// fractional response to the kink of the inputs at t0), i.e. `y''_1 phi(t/h)` with
    /// `phi(s) = sum_b coef_b s^b`, `phi(1) = 1`. Returns the pairs `(b, coef_b)`; without a
    /// kink (dx = 0) the shape is linear.
    pub(super) fn shape_for(p: &Params, h: f64, dx: [f64; 2]) -> [[f64; 2]; 3] {
        let mut terms = [[1.0, 0.0], [1.0 - p.alpha1, 0.0], [1.0 - p.alpha2, 0.0]];
        for (i, (k, c, a)) in [(p.k1, p.c1, p.alpha1), (p.k2, p.c2, p.alpha2)].into_iter().enumerate() {
            terms[0][1] += dx[i] * k * h;
            terms[i + 1][1] += dx[i] * c * powf(h, 1.0 - a) / gamma(2.0 - a);
        }
        let den: f64 = terms.iter().map(|t| t[1]).sum();
        // the shape needs coefficients of one sign (slopes of opposite sign on the two inputs
        // can cancel); -1e-12 lets rounding of a zero coefficient through
        let ok = den.is_finite() && den != 0.0 && terms.iter().all(|t| (t[1] / den).is_finite() && t[1] / den >= -1e-12);
        if ok {
            for t in terms.iter_mut() {
                t[1] /= den;
            }
            terms
        } else {
            [[1.0, 1.0], [1.0, 0.0], [1.0, 0.0]]
        }
    }

    /// Start-up weights of the mass integration for the acceleration shape (exact for it):
    /// level 1 is `y_1 = y_0 + h^2 w_1 y''_1` with `w_1 = int_0^1 (1-s) phi(s) ds =
    /// sum coef_b/((b+1)(b+2))` (Numerov's stencil would reach across t0 into the constant
    /// history and leave an O(h^2) global error); levels n = 2..START_LEN add
    /// `h^2 kappa_n y''_1` to Numerov, `kappa_n = sum coef_b R_n(b)` ([`numerov_residual`]).
    pub(super) fn weight(&self, level: u64) -> f64 {
        self.shape
            .iter()
            .map(|&[b, c]| {
                if c == 0.0 {
                    0.0
                } else if level == 1 {
                    c / ((b + 1.0) * (b + 2.0))
                } else {
                    c * numerov_residual(level, b)
                }
            })
            .sum()
    }
}
