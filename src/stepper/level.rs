//! One grid level: its equations (`Isolator::solve_level`, the affine solve of the
//! convolution quadrature plus Numerov; the equation is in its doc comment), the late level's
//! constant coefficients (`LateLevel`), and committing a level to the memory and the
//! two-step state (`commit_at`).

use super::kink_tables::{Jumps, KinkKind, KINK_TABLE_LEN};
use super::lanes::Width;
use crate::params::Params;
use serde::{Deserialize, Serialize};
use super::settings::*;
use super::kernel::*;
use super::start_up::*;
use super::isolator::*;

/// What a level's solve needs besides its inputs: a copy of the state's fields, or (for
/// `interval_response`) their changes.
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
    /// `k_i + W_i` (spring plus the weight of the unknown in the quadrature): d F_i / d (y - x_i)
    pub(super) kal: [f64; 2],
    /// `-dF_i/dx_i` with y held: `kal_i`, plus the level-1 curvature term (`solve_level`)
    pub(super) kx: [f64; 2],
}

/// The coefficients of a level once the start-up is over (level > CORRECTION_LEN, no kink
/// correction active): then `W_i`, `A` and the factor of the mass equation no longer depend
/// on the level, so [`Isolator::solve_late_at`] is [`Isolator::solve_level`] with them computed
/// once per grid (`set_grid`) instead of per step. Derived from parameters and grid, never
/// serialized.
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
    pub(super) kal: [f64; 2],
    /// [`Isolator::input_limit`]
    pub(super) input_limit: f64,
    /// `1 / h`
    pub(super) inv_h: f64,
}

impl LateLevel {
    /// The late level's equations ([`Isolator::solve_level`] with this level's coefficients):
    /// `y`, `v_i` and `F_i` from the inputs `x`, the known parts `known_i` (history), the
    /// two-step state `y`, `f`, `u0` and the mass `m`.
    #[inline(always)]
    pub(super) fn solve(&self, x: [f64; 2], known: [f64; 2], y: [f64; 2], f: [f64; 2], u0: [f64; 2], m: f64) -> (f64, [f64; 2], [f64; 2]) {
        // the history sums `known` arrive last (they wait for the newest v): they enter last,
        // an add, a multiply by h2, a subtraction and the multiply by inv_den before y_n
        let mut offset = 0.0;
        for i in 0..2 {
            offset += -self.k[i] * x[i] - self.w_unknown[i] * (x[i] + u0[i]);
        }
        let base = m * (2.0 * y[0] - y[1]) - self.h2 * (offset + 10.0 * f[0] + f[1]);
        let yn = (base - self.h2 * (known[0] + known[1])) * self.inv_den;
        let v = [yn - x[0] - u0[0], yn - x[1] - u0[1]];
        let force = [self.k[0] * (yn - x[0]) + self.w_unknown[0] * v[0] + known[0], self.k[1] * (yn - x[1]) + self.w_unknown[1] * v[1] + known[1]];
        (yn, v, force)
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

impl Isolator {
    /// Solves grid level n+1 with the inputs `x` at its time (does not change the state).
    #[inline(always)]
    pub(super) fn solve_at<W: Width>(&self, w: W, x: [f64; 2]) -> Level {
        let st = &self.st;
        if st.committed.n >= CORRECTION_LEN as u64 && st.committed.n >= st.kinks.until {
            return self.solve_late_at(w, x);
        }
        let memory = st.settings.memory;
        let ctx = LevelContext {
            history: [st.mem[0].history(&self.kernel.el[0], memory, w), st.mem[1].history(&self.kernel.el[1], memory, w)],
            v12: [st.mem[0].v12, st.mem[1].v12],
            y: st.committed.y,
            f: st.committed.f,
            f_first: st.start.f_first,
            u0: st.committed.u0,
            kink_known: [0.0; 2],
            kink_mass: 0.0,
            start_line: st.start.line,
        };
        if st.committed.n < st.kinks.until {
            let ctx = self.with_kinks(st.committed.n + 1, ctx);
            return self.solve_level(st.committed.n + 1, x, &ctx);
        }
        self.solve_level(st.committed.n + 1, x, &ctx)
    }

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
    /// (`kappa` the start-up weights of `start_weight`, zero after START_LEN levels), gives
    /// `y = (m (2 y_n - y_{n-1}) - (h^2/12)(B + 10 f_n + f_{n-1}) - h^2 kappa f_1) / (m + (h^2/12) A)`
    /// (m factored out: `2 m` overflows for a mass near the largest double).
    /// Level 1 replaces Numerov (whose stencil would reach across t0 into the constant
    /// history) by `y_1 = y_0 + h^2 int_0^1 (1-s) y''(s h) ds` with
    /// `y'' = -(f_0 (1 - phi) + f_1 phi)/m`, `phi` the acceleration shape after the inputs'
    /// kink at t0 (`start_shape`), `w = int (1-s) phi = start_weight(1)`:
    /// `y_1 = (m y_0 - h^2 (w B + (1/2 - w) f_0)) / (m + h^2 w A)`.
    ///
    /// Everything is linear in `(x, c)` without a constant term, which `interval_response`
    /// uses to get the levels' change for an input change from the same function.
    #[inline]
    pub(super) fn solve_level(&self, level: u64, x: [f64; 2], c: &LevelContext) -> Level {
        let st = &self.st;
        let p = &st.params;
        let mut slope = 0.0; // A
        let mut offset = 0.0; // B
        let mut w_unknown = [0.0; 2]; // W_i
        let mut known = [0.0; 2]; // E_i
        let mut w_curv = [0.0; 2]; // level 1: weight of the inputs' curvature term
        for i in 0..2 {
            let k = &self.kernel.el[i];
            let ch = st.grid.ch[i];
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
            slope += ki + w_unknown[i];
            offset += -ki * x[i] - w_unknown[i] * (x[i] + c.u0[i]) + known[i];
        }
        let hh = st.grid.h * st.grid.h;
        let m = p.m;
        // the factor of f_{n+1} in the mass equation: y = (rest - g0 B)/(m + g0 A)
        let (y, g0) = if level == 1 {
            let w = self.start_weight(1);
            ((m * c.y[0] - hh * (w * offset + (0.5 - w) * c.f[0])) / (m + hh * w * slope), hh * w)
        } else {
            let h2 = hh / 12.0;
            let kappa = if level <= START_LEN { self.start_weight(level) * c.f_first } else { 0.0 };
            ((m * (2.0 * c.y[0] - c.y[1]) - h2 * (offset + 10.0 * c.f[0] + c.f[1]) - hh * kappa + hh * c.kink_mass) / (m + h2 * slope), h2)
        };
        let mut v = [0.0; 2];
        let mut force = [0.0; 2];
        for i in 0..2 {
            v[i] = y - x[i] - c.u0[i];
            force[i] = spring(p, i) * (y - x[i]) + w_unknown[i] * v[i] + known[i];
        }
        let kal = [p.k1 + w_unknown[0], p.k2 + w_unknown[1]];
        let kx = [kal[0] + w_curv[0], kal[1] + w_curv[1]];
        let dydx = [g0 * kx[0] / (m + g0 * slope), g0 * kx[1] / (m + g0 * slope)];
        Level { x, y, v, out: Outputs { f1: force[0], f2: force[1], y }, dydx, kal, kx }
    }

    /// The same level solved with other inputs `x`: the level is affine in x
    /// (`dy = sum_i dy/dx_i dx_i`, `dF_i = (k_i + alpha_i)(dy - dx_i)`), so no history sums.
    // inlined into the step compiled for the vector width (`advance_at`)
    #[inline(always)]
    pub(super) fn resolve(&self, l: &Level, x: [f64; 2]) -> Level {
        let d = [x[0] - l.x[0], x[1] - l.x[1]];
        let dy = l.dydx[0] * d[0] + l.dydx[1] * d[1];
        let y = l.y + dy;
        let u0 = self.st.committed.u0;
        Level {
            x,
            y,
            v: [y - x[0] - u0[0], y - x[1] - u0[1]],
            out: Outputs { f1: l.out.f1 + l.kal[0] * dy - l.kx[0] * d[0], f2: l.out.f2 + l.kal[1] * dy - l.kx[1] * d[1], y },
            dydx: l.dydx,
            kal: l.kal,
            kx: l.kx,
        }
    }

    #[inline(always)]
    pub(super) fn commit_at<W: Width>(&mut self, w: W, l: Level) {
        let level = self.st.committed.n + 1;
        let late = self.is_late();
        let el = &self.kernel.el;
        let [m0, m1] = &mut self.st.mem;
        if late {
            // what `advance_late_at` does for one level
            m0.push_late_at(&el[0], l.v[0], w);
            m1.push_late_at(&el[1], l.v[1], w);
        } else {
            let memory = self.st.settings.memory;
            m0.push(&el[0], memory, l.v[0], level, w);
            m1.push(&el[1], memory, l.v[1], level, w);
        }
        let st = &mut self.st;
        st.committed.y = [l.y, st.committed.y[0]];
        st.committed.f = [l.out.f1 + l.out.f2, st.committed.f[0]];
        st.committed.outs = [st.committed.outs[1], st.committed.outs[2], l.out];
        st.committed.n = level;
        if late {
            return;
        }
        if level == 1 {
            st.start.f_first = l.out.f1 + l.out.f2;
        }
        // the kinks whose tables end here hand over to the state
        let len = KINK_TABLE_LEN as u64;
        if (level == len || (self.st.kinks.until != 0 && level > len)) && self.kernel.kinks.as_ref().is_some_and(|t| t.h == self.st.grid.h) {
            if level == len {
                self.inject_kink(KinkKind::Start, 0, Jumps { slope: self.st.kinks.start_slope, higher: self.st.kinks.start_higher });
            }
            for k in self.st.kinks.slots {
                if k.level > 0 && k.level + len == level {
                    self.inject_kink(KinkKind::at_level(k.level), k.level, Jumps { slope: k.slope, higher: k.higher });
                }
            }
        }
    }

    /// The coefficients of [`LateLevel`] for the current grid: `solve_level`'s for a level
    /// past the start-up, with no kink correction.
    pub(super) fn late_level(&self) -> LateLevel {
        let st = &self.st;
        let p = &st.params;
        let k = [spring(p, 0), spring(p, 1)];
        let w_unknown = [st.grid.ch[0] * self.kernel.el[0].w[0], st.grid.ch[1] * self.kernel.el[1].w[0]];
        let slope = k[0] + w_unknown[0] + k[1] + w_unknown[1];
        let h2 = st.grid.h * st.grid.h / 12.0;
        let den = p.m + h2 * slope;
        let kal = [p.k1 + w_unknown[0], p.k2 + w_unknown[1]];
        LateLevel {
            k,
            w_unknown,
            h2,
            inv_den: 1.0 / den,
            dydx: [h2 * kal[0] / den, h2 * kal[1] / den],
            kal,
            input_limit: 1e280 / (1.0 + p.k1 + p.k2 + 10.0 * (st.grid.ch[0] + st.grid.ch[1]) + p.m / (st.grid.h * st.grid.h)),
            inv_h: 1.0 / st.grid.h,
        }
    }

    /// The next level is late (see [`LateLevel`]), and so is every level after it until the
    /// next kink (kinks are registered only at the start of a communication step), with the
    /// compressed memory.
    #[inline]
    pub(super) fn is_late(&self) -> bool {
        let st = &self.st;
        st.committed.n >= CORRECTION_LEN as u64 && st.committed.n >= st.kinks.until && st.settings.memory == Memory::Compressed
    }

    /// Solves and commits the late levels `n+1 ..= last` with the inputs `xin(t)` at their
    /// times: [`Isolator::solve_late_at`] and [`Isolator::commit_at`] with what a late level does
    /// not need left out (no starting values, no kink table ends there: every kink is older
    /// than CORRECTION_LEN levels), the two-step state in registers.
    #[inline(always)]
    pub(super) fn advance_late_at<W: Width>(&mut self, w: W, last: u64, xin: &impl Fn(f64) -> [f64; 2]) {
        debug_assert!(self.is_late());
        let (t0, h) = (self.st.grid.t0, self.st.grid.h);
        let c = self.late;
        let m = self.st.params.m;
        let u0 = self.st.committed.u0;
        let ch = self.st.grid.ch;
        let (mut y, mut f) = (self.st.committed.y, self.st.committed.f);
        let mut outs = self.st.committed.outs;
        let [k0, k1] = &self.kernel.el;
        let (k0, k1) = (&**k0, &**k1);
        let [m0, m1] = &mut self.st.mem;
        let mut n = self.st.committed.n;
        while n < last {
            let x = xin(t0 + (n + 1) as f64 * h);
            let known = [ch[0] * m0.history_at(k0, w), ch[1] * m1.history_at(k1, w)];
            let (yn, v, [f1, f2]) = c.solve(x, known, y, f, u0, m);
            m0.push_late_at(k0, v[0], w);
            m1.push_late_at(k1, v[1], w);
            y = [yn, y[0]];
            f = [f1 + f2, f[0]];
            outs = [outs[1], outs[2], Outputs { f1, f2, y: yn }];
            n += 1;
        }
        let st = &mut self.st;
        (st.committed.y, st.committed.f, st.committed.outs, st.committed.n) = (y, f, outs, n);
    }

    /// [`Isolator::solve_level`] for the next level when it is late (see [`LateLevel`]):
    /// the same equations with the level's constant coefficients.
    #[inline(always)]
    pub(super) fn solve_late_at<W: Width>(&self, w: W, x: [f64; 2]) -> Level {
        let st = &self.st;
        let c = &self.late;
        let el = &self.kernel.el;
        let memory = st.settings.memory;
        let known = [st.grid.ch[0] * st.mem[0].history(&el[0], memory, w), st.grid.ch[1] * st.mem[1].history(&el[1], memory, w)];
        let (y, v, force) = c.solve(x, known, st.committed.y, st.committed.f, st.committed.u0, st.params.m);
        Level { x, y, v, out: Outputs { f1: force[0], f2: force[1], y }, dydx: c.dydx, kal: c.kal, kx: c.kal }
    }
}
