//! One grid level: its equations ([`Equations::solve_level`], the affine solve of the
//! convolution quadrature plus Numerov; the equation is in its doc comment), a solved level
//! and its affine dependence on the inputs ([`Level`]), the late level's constant
//! coefficients ([`LateLevel`]) and the committed levels ([`Committed`]).

use super::grid::Grid;
use super::kernel::{ElementKernel, CORRECTION_LEN};
use super::start_up::{StartUp, START_LEN};
use super::values::Outputs;
use crate::params::Params;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// What a level's solve needs besides its inputs: a copy of the state's fields, or (for
/// `interval.rs`) their changes.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct LevelContext {
    /// `sum_{j>=1} omega_{i,j} v_{i,level-j}`: the convolution of element i over the stored history
    pub(super) history: [f64; 2],
    /// `v_i` at levels 1 and 2 (the values the starting weights act on)
    pub(super) v12: [[f64; 2]; 2],
    /// `y_n, y_{n-1}`
    pub(super) y: [f64; 2],
    /// `f_n, f_{n-1}` (f = F1 + F2)
    pub(super) f: [f64; 2],
    /// f at level 1
    pub(super) f_first: f64,
    /// `u_i(t0) = y0 - x_i(t0)`
    pub(super) u0: [f64; 2],
    /// known parts from the kink corrections: added to `E_i`, and to Numerov's right side
    pub(super) kink_known: [f64; 2],
    pub(super) kink_mass: f64,
    /// `x_i(t0) + x_i'(t0) h`: the inputs' line through the first step (level 1 only)
    pub(super) start_line: [f64; 2],
}

/// One solved grid level.
#[derive(Clone, Copy, Debug, PartialEq, Default, Serialize, Deserialize)]
pub(super) struct Level {
    /// the inputs it was solved with
    pub(super) x: [f64; 2],
    pub(super) y: f64,
    pub(super) v: [f64; 2],
    pub(super) out: Outputs,
    /// d y / d x_i at this level (the level is affine in its inputs)
    pub(super) dydx: [f64; 2],
    /// `k_i + W_i` (spring plus the weight `W_i` of the unknown in the quadrature):
    /// `d F_i / d (y - x_i)`, the interface stiffness
    pub(super) k_plus_w: [f64; 2],
    /// `-dF_i/dx_i` with y held: `k_i + W_i`, plus the level-1 curvature term (`solve_level`)
    pub(super) kx: [f64; 2],
}

impl Level {
    /// The same level solved with other inputs `x`: the level is affine in x
    /// (`dy = sum_i dy/dx_i dx_i`, `dF_i = (k_i + W_i) dy - kx_i dx_i`), so no history sums.
    #[inline(always)]
    pub(super) fn resolve(&self, x: [f64; 2], u0: [f64; 2]) -> Level {
        let d = [x[0] - self.x[0], x[1] - self.x[1]];
        let dy = self.dydx[0] * d[0] + self.dydx[1] * d[1];
        let y = self.y + dy;
        let (kw, kx) = (self.k_plus_w, self.kx);
        Level {
            x,
            y,
            v: [y - x[0] - u0[0], y - x[1] - u0[1]],
            out: Outputs { f1: self.out.f1 + kw[0] * dy - kx[0] * d[0], f2: self.out.f2 + kw[1] * dy - kx[1] * d[1], y },
            dydx: self.dydx,
            k_plus_w: kw,
            kx,
        }
    }
}

/// The committed grid levels: the two-step state of the mass integration and the outputs.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub(super) struct Committed {
    /// committed grid levels
    pub(super) n: u64,
    /// u_i(t0) = y0 - x_i(t0)
    pub(super) u0: [f64; 2],
    /// y_n, y_{n-1}
    pub(super) y: [f64; 2],
    /// f_n, f_{n-1} (total force F1 + F2 on the mass, per level)
    pub(super) f: [f64; 2],
    /// outputs at levels n-2, n-1, n
    pub(super) outs: [Outputs; 3],
}

impl Committed {
    /// Level `l` enters the two-step state and the outputs.
    #[inline(always)]
    pub(super) fn push(&mut self, l: &Level) {
        self.y = [l.y, self.y[0]];
        self.f = [l.out.f1 + l.out.f2, self.f[0]];
        self.outs = [self.outs[1], self.outs[2], l.out];
        self.n += 1;
    }
}

/// The spring constant of element `i` (0: k1, 1: k2).
pub(super) fn spring(p: &Params, i: usize) -> f64 {
    if i == 0 {
        p.k1
    } else {
        p.k2
    }
}

/// What the equations of a level read: the parameters, the grid, the element kernels and the
/// start-up's acceleration shape.
pub(super) struct Equations<'a> {
    pub(super) p: &'a Params,
    pub(super) grid: &'a Grid,
    pub(super) el: &'a [Arc<ElementKernel>; 2],
    pub(super) start: &'a StartUp,
}

impl Equations<'_> {
    /// Solves grid level `level` with the inputs `x` at its time and the context `c`.
    ///
    /// Element i: `F_i = k_i (y - x_i) + c_i D^{a_i} v_i` with `v_i = y - x_i - u0_i` (the
    /// memory acts on the deviation from the initial equilibrium). The convolution quadrature
    /// at this level is `c_i D^{a_i} v_i = W_i v_i + E_i`, where
    /// - `W_i = c_i h^{-a_i} (omega_0 + S_{level,level})` is the weight of the unknown
    ///   `v_i` (`S` the Lubich starting weight on it: levels 1 and 2 are themselves the
    ///   starting values),
    /// - `E_i = c_i h^{-a_i} (sum_{j>=1} omega_j v_{level-j} + S_{level,1} v_1 + S_{level,2} v_2)`
    ///   the known part: history and the starting correction, which decays like
    ///   `level^{-1-a}` and is dropped after CORRECTION_LEN levels.
    ///
    /// So `F_i = (k_i + W_i) y + B_i` and the total `f = F1 + F2 = A y + B` is affine in the
    /// unknown `y`. Numerov's step for `m y'' = -f`,
    /// `m (y_{n+1} - 2 y_n + y_{n-1}) = -(h^2/12)(f_{n+1} + 10 f_n + f_{n-1}) - h^2 kappa_{n+1} f_1`
    /// (`kappa` the start-up weights of `StartUp::weight`, zero after START_LEN levels), gives
    /// `y = (m (2 y_n - y_{n-1}) - (h^2/12)(B + 10 f_n + f_{n-1}) - h^2 kappa f_1) / (m + (h^2/12) A)`
    /// (m factored out: `2 m` overflows for a mass near the largest double).
    /// Level 1 replaces Numerov (whose stencil would reach across t0 into the constant
    /// history) by `y_1 = y_0 + h^2 int_0^1 (1-s) y''(s h) ds` with
    /// `y'' = -(f_0 (1 - phi) + f_1 phi)/m`, `phi` the acceleration shape after the inputs'
    /// kink at t0 (`StartUp::shape_for`), `w = int (1-s) phi = StartUp::weight(1)`:
    /// `y_1 = (m y_0 - h^2 (w B + (1/2 - w) f_0)) / (m + h^2 w A)`.
    ///
    /// Everything is linear in `(x, c)` without a constant term, which `interval.rs` uses to
    /// get the levels' change for an input change from the same function.
    #[inline]
    pub(super) fn solve_level(&self, level: u64, x: [f64; 2], c: &LevelContext) -> Level {
        let p = self.p;
        let mut coef_a = 0.0; // A of f = A y + B
        let mut coef_b = 0.0; // B
        let mut w_unknown = [0.0; 2]; // W_i
        let mut known = [0.0; 2]; // E_i
        let mut w_curv = [0.0; 2]; // level 1: weight of the inputs' curvature term
        for i in 0..2 {
            let k = &self.el[i];
            let ch = self.grid.ch[i];
            w_unknown[i] = ch * k.w[0];
            known[i] = ch * c.history[i] + c.kink_known[i];
            if level as usize <= CORRECTION_LEN {
                let [s1, s2] = k.corr[level as usize - 1];
                let [v1, v2] = c.v12[i];
                match level {
                    1 => w_unknown[i] += ch * s1,
                    2 => {
                        w_unknown[i] += ch * s2;
                        known[i] += ch * s1 * v1;
                    }
                    _ => known[i] += ch * (s1 * v1 + s2 * v2),
                }
            }
            if level == 1 {
                // the starting weight at level 1 is exact for t only; the inputs' curvature
                // over the first step, the t^2 part of v = y - x - u0 (y starts like t^{3-a}),
                // is (x_1 - line) (t/h)^2 with `line` the straight continuation of the first
                // sample: its quadrature error is `c_i h^{-a_i} K2 (-(x_1 - line))`,
                // `K2 = 2/Gamma(3-a) - 1/Gamma(2-a)` (exact minus corrected CQ on (t/h)^2)
                w_curv[i] = ch * k.curv1;
                known[i] -= w_curv[i] * (x[i] - c.start_line[i]);
            }
            let ki = spring(p, i);
            coef_a += ki + w_unknown[i];
            coef_b += -ki * x[i] - w_unknown[i] * (x[i] + c.u0[i]) + known[i];
        }
        let hh = self.grid.h * self.grid.h;
        let m = p.m;
        // the factor of f_{n+1} in the mass equation: y = (rest - g0 B)/(m + g0 A)
        let (y, g0) = if level == 1 {
            let w = self.start.weight(1);
            ((m * c.y[0] - hh * (w * coef_b + (0.5 - w) * c.f[0])) / (m + hh * w * coef_a), hh * w)
        } else {
            let h2 = hh / 12.0;
            let kappa = if level <= START_LEN { self.start.weight(level) * c.f_first } else { 0.0 };
            ((m * (2.0 * c.y[0] - c.y[1]) - h2 * (coef_b + 10.0 * c.f[0] + c.f[1]) - hh * kappa + hh * c.kink_mass) / (m + h2 * coef_a), h2)
        };
        let mut v = [0.0; 2];
        let mut force = [0.0; 2];
        for i in 0..2 {
            v[i] = y - x[i] - c.u0[i];
            force[i] = spring(p, i) * (y - x[i]) + w_unknown[i] * v[i] + known[i];
        }
        let k_plus_w = [p.k1 + w_unknown[0], p.k2 + w_unknown[1]];
        let kx = [k_plus_w[0] + w_curv[0], k_plus_w[1] + w_curv[1]];
        let dydx = [g0 * kx[0] / (m + g0 * coef_a), g0 * kx[1] / (m + g0 * coef_a)];
        Level { x, y, v, out: Outputs { f1: force[0], f2: force[1], y }, dydx, k_plus_w, kx }
    }
}

/// The coefficients of a level once the start-up is over (level > CORRECTION_LEN, no kink
/// correction active): then `W_i`, `A` and the factor of the mass equation no longer depend
/// on the level, so the late solve is [`Equations::solve_level`] with them computed once per
/// grid instead of per step. Derived from parameters and grid, never serialized.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct LateLevel {
    /// springs `k_i`
    pub(super) k: [f64; 2],
    /// `W_i = c_i h^{-a_i} omega_{i,0}`
    pub(super) w_unknown: [f64; 2],
    /// `h^2 / 12`
    pub(super) h2: f64,
    /// `1 / (m + (h^2/12) A)`, `A = sum_i k_i + W_i`
    pub(super) inv_den: f64,
    /// `dy/dx_i`, `k_i + W_i` of every late level (see [`Level`])
    pub(super) dydx: [f64; 2],
    pub(super) k_plus_w: [f64; 2],
    /// the largest input displacement (`Isolator::input_limit`)
    pub(super) input_limit: f64,
    /// `1 / h`
    pub(super) inv_h: f64,
}

impl LateLevel {
    /// The coefficients for the grid `grid`: `solve_level`'s for a level past the start-up,
    /// with no kink correction.
    pub(super) fn new(p: &Params, grid: &Grid, el: &[Arc<ElementKernel>; 2]) -> LateLevel {
        let k = [spring(p, 0), spring(p, 1)];
        let w_unknown = [grid.ch[0] * el[0].w[0], grid.ch[1] * el[1].w[0]];
        let coef_a = k[0] + w_unknown[0] + k[1] + w_unknown[1];
        let h2 = grid.h * grid.h / 12.0;
        let den = p.m + h2 * coef_a;
        let k_plus_w = [p.k1 + w_unknown[0], p.k2 + w_unknown[1]];
        LateLevel {
            k,
            w_unknown,
            h2,
            inv_den: 1.0 / den,
            dydx: [h2 * k_plus_w[0] / den, h2 * k_plus_w[1] / den],
            k_plus_w,
            input_limit: 1e280 / (1.0 + p.k1 + p.k2 + 10.0 * (grid.ch[0] + grid.ch[1]) + p.m / (grid.h * grid.h)),
            inv_h: 1.0 / grid.h,
        }
    }

    /// The late level's equations ([`Equations::solve_level`] with this level's
    /// coefficients): `y`, `v_i` and `F_i` from the inputs `x`, the known parts `known_i`
    /// (history), the two-step state `y`, `f`, `u0` and the mass `m`.
    #[inline(always)]
    pub(super) fn solve(&self, x: [f64; 2], known: [f64; 2], y: [f64; 2], f: [f64; 2], u0: [f64; 2], m: f64) -> (f64, [f64; 2], [f64; 2]) {
        // the history sums `known` arrive last (they wait for the newest v): they enter last,
        // an add, a multiply by h2, a subtraction and the multiply by inv_den before y_n
        let mut coef_b = 0.0;
        for i in 0..2 {
            coef_b += -self.k[i] * x[i] - self.w_unknown[i] * (x[i] + u0[i]);
        }
        let base = m * (2.0 * y[0] - y[1]) - self.h2 * (coef_b + 10.0 * f[0] + f[1]);
        let yn = (base - self.h2 * (known[0] + known[1])) * self.inv_den;
        let v = [yn - x[0] - u0[0], yn - x[1] - u0[1]];
        let force = [self.k[0] * (yn - x[0]) + self.w_unknown[0] * v[0] + known[0], self.k[1] * (yn - x[1]) + self.w_unknown[1] * v[1] + known[1]];
        (yn, v, force)
    }

    /// The level these coefficients solve, from the outputs of [`LateLevel::solve`].
    #[inline(always)]
    pub(super) fn level(&self, x: [f64; 2], y: f64, v: [f64; 2], force: [f64; 2]) -> Level {
        Level { x, y, v, out: Outputs { f1: force[0], f2: force[1], y }, dydx: self.dydx, k_plus_w: self.k_plus_w, kx: self.k_plus_w }
    }
}
