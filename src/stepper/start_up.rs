//! The start-up after t0, where the inputs' kink from rest makes the acceleration grow like
//! `t` and `t^{1-a}`: its shape (`start_shape`), the mass integration's start-up weights that
//! are exact for it (`start_weight`, from Numerov's residual `numerov_residual`), and the grid
//! chosen by the first communication step (`first_grid_step`).

use crate::elementary::powf;
use crate::special::gamma;
use super::kinks::*;
use super::isolator::*;

/// Number of levels that get the start-up weights of the mass integration (after t0 and after
/// a kink): Numerov's residual on `t^{b+2}` decays like `n^{b-4}`, below 1e-6 of its first
/// value by n = 16 for the exponents `b = 1 - a` that occur.
pub const START_LEN: u64 = 16;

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

impl Isolator {
    /// Shape of the acceleration just after t0: from rest with input slopes `dx` it grows as
    /// `y'' ~ sum_i dx_i (k_i t + c_i t^{1-a_i}/Gamma(2-a_i))/m` (the elastic and the
    /// fractional response to the kink of the inputs at t0), i.e. `y''_1 phi(t/h)` with
    /// `phi(s) = sum_b coef_b s^b`, `phi(1) = 1`. Returns the pairs `(b, coef_b)`; without a
    /// kink (dx = 0) the shape is linear.
    pub(super) fn start_shape(&self, dx: [f64; 2]) -> [[f64; 2]; 3] {
        let p = &self.st.params;
        let h = self.st.grid.h;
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

    /// Start-up weights of the mass integration for the acceleration shape of
    /// [`Isolator::start_shape`] (exact for it): level 1 is `y_1 = y_0 + h^2 w_1 y''_1` with
    /// `w_1 = int_0^1 (1-s) phi(s) ds = sum coef_b/((b+1)(b+2))` (Numerov's stencil would reach
    /// across t0 into the constant history and leave an O(h^2) global error); levels
    /// n = 2..START_LEN add `h^2 kappa_n y''_1` to Numerov, `kappa_n = sum coef_b R_n(b)`,
    /// `R_n(b)` = Numerov's residual on `y = t^{b+2}/((b+1)(b+2))`.
    pub(super) fn start_weight(&self, level: u64) -> f64 {
        let n = level as f64;
        let pw = |x: f64, e: f64| if x > 0.0 { powf(x, e) } else { 0.0 };
        self.st
            .start
            .shape
            .iter()
            .map(|&[b, c]| {
                if c == 0.0 {
                    return 0.0;
                }
                let d = (b + 1.0) * (b + 2.0);
                if level == 1 {
                    c / d
                } else {
                    let exact = (pw(n, b + 2.0) - 2.0 * pw(n - 1.0, b + 2.0) + pw(n - 2.0, b + 2.0)) / d;
                    let numerov = (pw(n, b) + 10.0 * pw(n - 1.0, b) + pw(n - 2.0, b)) / 12.0;
                    c * (exact - numerov)
                }
            })
            .sum()
    }

    /// The grid step for a first communication step `dt`. The base step is
    /// `hb = max_step / substeps` ([`Settings::internal_step`]). A first step that is a
    /// multiple of `hb` up to rounding ([`snap_tolerance`]) keeps `h = hb`, so the grid does
    /// not depend on how the master rounds its first point; otherwise the largest `h = dt / k
    /// <= hb` (k integer) that is at least `hb / 2`, so a master with a constant step that is
    /// not a multiple of `hb` still has every point on the grid; otherwise `hb`.
    pub(super) fn first_grid_step(&self, dt: f64) -> f64 {
        // max_step / substeps (cached: no allocation in the stepping loop)
        let hb = self.st.settings.max_step / self.st.grid.substeps as f64;
        let k = (dt / hb).round();
        if k >= 1.0 && (dt - k * hb).abs() <= snap_tolerance(hb, self.st.grid.t0 + dt) {
            return hb;
        }
        let h = dt / (dt / hb).ceil().max(1.0);
        if h >= 0.5 * hb && h <= hb {
            h
        } else {
            hb
        }
    }

    /// The first step's set-up: the grid (step `h`) and the start-up state from the first
    /// sample (out of line: once per run).
    #[cold]
    #[inline(never)]
    pub(super) fn start_grid(&mut self, h: f64, input: &Input) {
        self.set_grid(h);
        self.st.start.shape = self.start_shape(input.dx);
        self.st.start.line = [input.x[0] + input.dx[0] * h, input.x[1] + input.dx[1] * h];
        self.st.kinks.start_slope = input.dx;
        self.st.kinks.start_higher = masked(input.dx, [input.ddx, [0.0; 2]], [[0.0; 2]; 2]);
    }
}
