//! `Isolator`: the time stepper for the bushing of article Eq. 1,
//! `m y'' + P1(D)(y - x1) + P2(D)(y - x2) = 0`, `Pi(D) = ki + ci D^ai`.
//!
//! Scheme, on a uniform internal grid `t_n = t0 + n h` (`h = max_step`):
//! - each fractional derivative by convolution quadrature based on BDF-`p`
//!   (`weights.rs`), `D^a v(t_n) ~ h^{-a} sum_j omega_j v_{n-j}`, applied to
//!   `v = u - u(t0)` (the history before t0 is constant: Caputo-type memory, model.md), with
//!   one Lubich starting weight per step that makes it exact for `v = t` (the kink of the
//!   inputs at t0 would otherwise leave an `O(h^2 t^{-1-a})` error);
//!   the last `L` weights are exact, the far history is the sum-of-exponentials recursion of
//!   `soe.rs` (or, in `Memory::Full`, the same weights summed over the whole history);
//! - the mass by Numerov's method (4th order; `m (y_n - 2 y_{n-1} + y_{n-2}) =
//!   -(h^2/12)(f_n + 10 f_{n-1} + f_{n-2})`, `f = F1 + F2`), which keeps the lightly damped
//!   resonance free of the dispersion that BDF2 puts there (numerics.md);
//! - each step is linear in `y_n`: one scalar solve, no iteration.
//!
//! Communication points that fall between grid nodes are served by dense output: a
//! provisional step to the next node (with the input of the current communication interval)
//! and cubic interpolation; the provisional step is recomputed with the next interval's
//! input. A communication point on a grid node leaves that node's level pending: it is
//! committed at the next step with the input value the master gives for that instant
//! (re-solved if it differs from the value continued along the derivative), so every level
//! uses the master's own samples and `outputs_with` is the true direct feedthrough. Grid
//! times are `t0 + n h` from integers, so nothing accumulates.

use super::interpolation::{lagrange, lagrange_derivatives, solve_small};
use super::lanes::{detect_simd, dot, full_sum, update_modes, Simd, LANES};
use super::soe::far_modes;
use super::starting_weights::starting_weights;
use super::weights::WeightRecursion;
use crate::special::gamma;
use crate::error::Error;
use crate::params::Params;
use crate::tolerances::GRID_SNAP;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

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
/// Number of exact recent weights `L`.
pub const RECENT: usize = 64;
const _: () = assert!(RECENT % LANES == 0);
/// Number of steps over which the starting correction is applied (it decays like n^{-1-a}).
pub const CORRECTION_LEN: usize = 1024;

/// Largest design horizon of the compressed memory [internal steps].
pub const MAX_HORIZON_STEPS: f64 = 1e15;

/// Number of levels that get the start-up weights of the mass integration.
pub const START_LEN: u64 = 16;

/// How the far history is kept.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Memory {
    /// recent exact weights + sum-of-exponentials far history: O(1) cost and memory per step
    Compressed,
    /// the same weights over the whole history: O(n) per step, for verification
    Full,
}

/// Solver settings.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Settings {
    /// internal grid step [s]
    pub max_step: f64,
    /// compressed or full memory
    pub memory: Memory,
    /// number of internal steps the compressed memory is designed for
    pub horizon_steps: f64,
}

impl Default for Settings {
    fn default() -> Self {
        Settings { max_step: 1e-5, memory: Memory::Compressed, horizon_steps: 1e9 }
    }
}

impl Settings {
    /// Checks the settings against the parameters: `max_step` finite and > 0 and inside the
    /// stability/accuracy bound `h * omega_max <= 1`, where `omega_max^2 = (k1 + k2 +
    /// sum ci (delta(-1)/h)^ai)/m` is the stiffest discrete mode (Numerov is stable up to
    /// `(omega h)^2 < 6`); `horizon_steps` finite and >= 1e3.
    pub fn validate(&self, p: &Params) -> Result<(), Error> {
        p.validate()?;
        let h = self.max_step;
        if !(h.is_finite() && h > 0.0) {
            return Err(Error::Setting { name: "max_step", value: h, allowed: "finite max_step > 0 [s]" });
        }
        // delta_p(-1): the largest value of the BDF symbol on the unit circle
        let d_nyq = |a: f64| -> f64 {
            super::weights::bdf_polynomial(bdf_order(a)).iter().enumerate().map(|(i, c)| if i % 2 == 0 { *c } else { -*c }).sum()
        };
        let w2 = (p.k1 + p.k2 + p.c1 * (d_nyq(p.alpha1) / h).powf(p.alpha1) + p.c2 * (d_nyq(p.alpha2) / h).powf(p.alpha2)) / p.m;
        if !(w2 * h * h <= 1.0) {
            return Err(Error::Setting {
                name: "max_step",
                value: h,
                allowed: "max_step * omega_max <= 1 with omega_max^2 = (k1 + k2 + c1 (10.7/h)^alpha1 + c2 (10.7/h)^alpha2)/m (stability of the mass integration)",
            });
        }
        if !(self.horizon_steps.is_finite() && self.horizon_steps >= 1e3 && self.horizon_steps <= MAX_HORIZON_STEPS) {
            return Err(Error::Setting {
                name: "horizon_steps",
                value: self.horizon_steps,
                allowed: "1e3 <= horizon_steps <= 1e15 (number of internal steps)",
            });
        }
        Ok(())
    }
}

/// Sleeve displacements at the start of a step and their first and second time
/// derivatives: over the step the inputs are the Taylor polynomial
/// `x(t) = x + dx (t - t_s) + ddx (t - t_s)^2 / 2` (held inputs: `dx = ddx = 0`).
#[derive(Clone, Copy, Debug, PartialEq, Default, Serialize, Deserialize)]
pub struct Input {
    pub x: [f64; 2],
    pub dx: [f64; 2],
    pub ddx: [f64; 2],
}

/// Forces on the sleeves and displacement of the internal mass.
#[derive(Clone, Copy, Debug, PartialEq, Default, Serialize, Deserialize)]
pub struct Outputs {
    pub f1: f64,
    pub f2: f64,
    pub y: f64,
}

/// Immutable tables of one fractional element.
#[derive(Debug)]
struct ElementKernel {
    k: f64,
    a: f64,
    /// BDF order of the convolution quadrature (`bdf_order`)
    order: usize,
    /// `omega_0 ..= omega_L`
    w: Vec<f64>,
    /// starting weights `(W_{n,1}, W_{n,2})` on `(v_1, v_2)` (n = 1..=CORRECTION_LEN at
    /// index n-1), dimensionless
    corr: Vec<[f64; 2]>,
    /// far-history coefficients `c_k e^{-(L+1) x_k}`
    far_c: Vec<f64>,
    /// `d_k = -expm1(-x_k)`
    far_d: Vec<f64>,
    /// vector width of the CPU (same arithmetic at every width)
    simd: Simd,
}

impl ElementKernel {
    fn new(k: f64, a: f64, horizon: f64) -> Self {
        let order = bdf_order(a);
        let mut rec = WeightRecursion::new(a, order);
        rec.extend_to(RECENT.max(CORRECTION_LEN));
        let corr = starting_weights(&rec.w, a, CORRECTION_LEN);
        let modes = far_modes(a, order, RECENT, horizon);
        let mut far_c: Vec<f64> = modes.iter().map(|m| m.c * (-(RECENT as f64 + 1.0) * m.x).exp()).collect();
        let mut far_d: Vec<f64> = modes.iter().map(|m| -(-m.x).exp_m1()).collect();
        // pad to whole vector lanes with inert modes (N = v each step, weight 0)
        while far_c.len() % LANES != 0 {
            far_c.push(0.0);
            far_d.push(1.0);
        }
        ElementKernel { k, a, order, w: rec.w[..=RECENT].to_vec(), corr, far_c, far_d, simd: detect_simd() }
    }
}

/// Immutable tables of an instance (rebuilt from parameters and settings, never serialized).
#[derive(Debug)]
struct Kernel {
    el: [ElementKernel; 2],
}

/// History of `v = u - u(t0)` for one element.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct ElementMemory {
    /// ring of the last L values, stored twice so the window is one slice
    ring: Vec<f64>,
    head: usize,
    /// far-history sums `N_k`
    modes: Vec<f64>,
    /// `sum_k far_c[k] N_k` for the next level
    far: f64,
    /// Memory::Full: every value v_1..v_n, and the weights extended as needed
    all: Vec<f64>,
    all_w: Vec<f64>,
    /// v at levels 1 and 2 (for the starting weights)
    v12: [f64; 2],
}

impl ElementMemory {
    fn new(nmodes: usize) -> Self {
        ElementMemory { ring: vec![0.0; 2 * RECENT], head: 0, modes: vec![0.0; nmodes], far: 0.0, all: Vec::new(), all_w: Vec::new(), v12: [0.0; 2] }
    }

    /// `sum_{j>=1} omega_j v_{n-j}` for the level n = (committed levels) + 1.
    fn history(&self, k: &ElementKernel, memory: Memory) -> f64 {
        match memory {
            Memory::Compressed => {
                dot(&k.w[1..], &self.ring[self.head..self.head + RECENT], k.simd) + self.far
            }
            Memory::Full => full_sum(&self.all_w, &self.all),
        }
    }

    /// Appends v_n (level n = committed + 1).
    fn push(&mut self, k: &ElementKernel, memory: Memory, v: f64, level: u64) {
        if level <= 2 {
            self.v12[level as usize - 1] = v;
        }
        match memory {
            Memory::Compressed => {
                let head = (self.head + RECENT - 1) % RECENT;
                let dropped = self.ring[head]; // v_{n-L}
                self.ring[head] = v;
                self.ring[head + RECENT] = v;
                self.head = head;
                self.far = update_modes(&mut self.modes, &k.far_d, &k.far_c, dropped, k.simd);
            }
            Memory::Full => {
                self.all.push(v);
                let n = self.all.len();
                if self.all_w.len() <= n {
                    let mut rec = WeightRecursion::new(k.a, k.order);
                    rec.extend_to((2 * n).max(RECENT));
                    self.all_w = rec.w;
                }
            }
        }
    }
}

/// One solved grid level.
#[derive(Clone, Copy, Debug, PartialEq, Default, Serialize, Deserialize)]
struct Level {
    /// the inputs it was solved with
    x: [f64; 2],
    y: f64,
    v: [f64; 2],
    out: Outputs,
    /// d y / d x_i at this level (the level is affine in its inputs)
    dydx: [f64; 2],
    /// k_i + alpha_i: d F_i / d (y - x_i)
    kal: [f64; 2],
}

/// The serializable part of an [`Isolator`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct IsolatorState {
    params: Params,
    settings: Settings,
    t0: f64,
    /// internal grid step h (<= max_step; fixed by the first communication step, see `step_to`)
    h: f64,
    /// `c_i h^{-a_i}`
    ch: [f64; 2],
    /// shape of the acceleration just after t0 (`start_shape`)
    start_shape: [[f64; 2]; 3],
    /// f at level 1
    f_first: f64,
    /// committed grid levels
    n: u64,
    /// current time (t0 + n h + offset, as the caller's communication points give it)
    t: f64,
    /// inputs at the current time, and the inputs the current outputs were computed with
    x_now: [f64; 2],
    /// u_i(t0) = y0 - x_i(t0)
    u0: [f64; 2],
    /// y_n, y_{n-1}
    y: [f64; 2],
    /// f_n, f_{n-1} (total force F1 + F2 on the mass, per level)
    f: [f64; 2],
    /// outputs at levels n-2, n-1, n
    outs: [Outputs; 3],
    /// outputs at the current time
    cur: Outputs,
    /// the level at the current time when that is a grid node, solved with the inputs
    /// continued along their derivatives; committed at the next step with the inputs the
    /// master gives for this instant (re-solved if they differ)
    pending: Option<Level>,
    /// when the current time lies between grid nodes: the provisional level n+1 (solved with
    /// the inputs continued along their derivatives) and the position `s` in (0, 1) of the
    /// current time between nodes n and n+1; the current outputs are its dense output
    between: Option<(Level, f64)>,
    mem: [ElementMemory; 2],
}

/// The stepper: parameters, settings and state of one bushing. A plain value: `Clone`,
/// serde (`IsolatorState` plus tables rebuilt on load), deterministic.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(try_from = "IsolatorState", into = "IsolatorState")]
pub struct Isolator {
    st: IsolatorState,
    kernel: Arc<Kernel>,
}

impl PartialEq for Isolator {
    fn eq(&self, o: &Self) -> bool {
        self.st == o.st
    }
}

impl From<Isolator> for IsolatorState {
    fn from(i: Isolator) -> Self {
        i.st
    }
}

impl TryFrom<IsolatorState> for Isolator {
    type Error = Error;
    fn try_from(st: IsolatorState) -> Result<Self, Error> {
        st.settings.validate(&st.params)?;
        let kernel = Arc::new(build_kernel(&st.params, &st.settings));
        let nm = kernel.el[0].far_c.len();
        for (m, k) in st.mem.iter().zip(&kernel.el) {
            if m.ring.len() != 2 * RECENT || m.head >= RECENT || m.modes.len() != k.far_c.len() || nm == 0 {
                return Err(Error::Setting { name: "state", value: f64::NAN, allowed: "a state written by this version of the stepper" });
            }
        }
        Ok(Isolator { st, kernel })
    }
}

fn build_kernel(p: &Params, s: &Settings) -> Kernel {
    Kernel {
        el: [
            ElementKernel::new(p.k1, p.alpha1, s.horizon_steps),
            ElementKernel::new(p.k2, p.alpha2, s.horizon_steps),
        ],
    }
}

fn check_finite(name: &'static str, v: f64) -> Result<(), Error> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(Error::Input { name, value: v, allowed: "a finite number" })
    }
}

impl Isolator {
    /// An isolator at rest in static equilibrium with the sleeves at `x1`, `x2` at time `t0`
    /// (model.md: `y0 = (k1 x1 + k2 x2)/(k1 + k2)`, `F1 = k0 (x2 - x1) = -F2`).
    pub fn new(p: &Params, s: &Settings, t0: f64, x1: f64, x2: f64) -> Result<Isolator, Error> {
        s.validate(p)?;
        check_finite("start time", t0)?;
        check_finite("x1", x1)?;
        check_finite("x2", x2)?;
        let kernel = Arc::new(build_kernel(p, s));
        let y0 = p.equilibrium_y(x1, x2);
        let f1 = p.k1 * (y0 - x1);
        let rest = Outputs { f1, f2: -f1, y: y0 };
        let nm = kernel.el[0].far_c.len();
        let nm2 = kernel.el[1].far_c.len();
        let st = IsolatorState {
            params: *p,
            settings: *s,
            t0,
            h: s.max_step,
            start_shape: [[1.0, 1.0], [1.0, 0.0], [1.0, 0.0]],
            f_first: 0.0,
            ch: [p.c1 * s.max_step.powf(-p.alpha1), p.c2 * s.max_step.powf(-p.alpha2)],
            n: 0,
            t: t0,
            x_now: [x1, x2],
            u0: [y0 - x1, y0 - x2],
            y: [y0, y0],
            f: [0.0, 0.0],
            outs: [rest; 3],
            cur: rest,
            pending: None,
            between: None,
            mem: [ElementMemory::new(nm), ElementMemory::new(nm2)],
        };
        Ok(Isolator { st, kernel })
    }

    /// Current time [s].
    pub fn time(&self) -> f64 {
        self.st.t
    }
    /// The parameters.
    pub fn params(&self) -> &Params {
        &self.st.params
    }
    /// The settings.
    pub fn settings(&self) -> &Settings {
        &self.st.settings
    }
    /// Committed internal grid steps so far.
    pub fn internal_steps(&self) -> u64 {
        self.st.n + self.st.pending.is_some() as u64
    }
    /// Number of far-history modes per element (without the padding to whole vector lanes).
    pub fn modes(&self) -> [usize; 2] {
        let n = |k: &ElementKernel| k.far_c.iter().zip(&k.far_d).filter(|(c, d)| !(**c == 0.0 && **d == 1.0)).count();
        [n(&self.kernel.el[0]), n(&self.kernel.el[1])]
    }
    /// Outputs at the current time.
    pub fn outputs(&self) -> Outputs {
        self.st.cur
    }
    /// Outputs at the current time with the inputs changed to `x` right now (direct
    /// feedthrough, history fixed; the input derivatives stay as they are). At a grid node
    /// this is the node's level solved with `x`, exactly what the next step will commit.
    /// Between nodes the outputs are the dense output through the provisional level n+1,
    /// whose inputs `x + dx (t_{n+1} - t)` move with `x`: the same level re-solved. At the
    /// start time (the history is the equilibrium) the elastic part responds at once
    /// (`F1 -= k1 dx1`, `F2 -= k2 dx2`) and the rest follows in the next step.
    /// The outputs are affine in `x`; [`Isolator::feedthrough`] is their exact slope.
    pub fn outputs_with(&self, x: [f64; 2]) -> Outputs {
        if let Some(p) = &self.st.pending {
            return if p.x == x { p.out } else { self.resolve(p, x).out };
        }
        let d = [x[0] - self.st.x_now[0], x[1] - self.st.x_now[1]];
        if let Some((prov, s)) = &self.st.between {
            if d == [0.0, 0.0] {
                return self.st.cur;
            }
            let moved = self.resolve(prov, [prov.x[0] + d[0], prov.x[1] + d[1]]);
            return self.dense_output(moved.out, *s);
        }
        let p = &self.st.params;
        let mut o = self.st.cur;
        o.f1 -= p.k1 * d[0];
        o.f2 -= p.k2 * d[1];
        o
    }

    /// The direct feedthrough at the current time: `J[r][j] = d out_r / d x_j` with
    /// `out = (F1, F2, y)`, the exact slope of [`Isolator::outputs_with`] (history fixed).
    ///
    /// At a grid node (the regular case: every communication point of a master whose points
    /// are multiples of the internal step) the level is affine in its inputs,
    /// `dy = sum_j (dy/dx_j) dx_j`, `dF_i = (k_i + c_i h^{-a_i} W_i)(dy - dx_i)` with `W_i` the
    /// weight of the unknown in the convolution quadrature: the interface stiffness a master
    /// sees over the next step of the same size. Between nodes the same level enters through
    /// the dense-output weight of node n+1; at the start time only the springs respond.
    pub fn feedthrough(&self) -> [[f64; 2]; 3] {
        let level_slope = |l: &Level, j: usize| -> Outputs {
            let dy = l.dydx[j];
            let e = |i: usize| if i == j { 1.0 } else { 0.0 };
            Outputs { f1: l.kal[0] * (dy - e(0)), f2: l.kal[1] * (dy - e(1)), y: dy }
        };
        let mut jac = [[0.0; 2]; 3];
        for j in 0..2 {
            let col = if let Some(p) = &self.st.pending {
                level_slope(p, j)
            } else if let Some((prov, s)) = &self.st.between {
                // the dense output is affine in the level n+1: its slope is the difference of
                // two evaluations (exact up to rounding)
                let ds = level_slope(prov, j);
                let moved = Outputs { f1: prov.out.f1 + ds.f1, f2: prov.out.f2 + ds.f2, y: prov.out.y + ds.y };
                let a = self.dense_output(moved, *s);
                let b = self.dense_output(prov.out, *s);
                Outputs { f1: a.f1 - b.f1, f2: a.f2 - b.f2, y: a.y - b.y }
            } else {
                let p = &self.st.params;
                Outputs { f1: if j == 0 { -p.k1 } else { 0.0 }, f2: if j == 1 { -p.k2 } else { 0.0 }, y: 0.0 }
            };
            jac[0][j] = col.f1;
            jac[1][j] = col.f2;
            jac[2][j] = col.y;
        }
        jac
    }

    /// First and second time derivatives of the outputs `(F1, F2, y)` at the current time:
    /// the derivatives of the interpolation polynomial through the last grid levels (up to
    /// four: levels n-2..n and the pending or provisional level n+1) at the current time.
    /// Third order in h for the first derivative where the solution is smooth; just after a
    /// kink of the inputs (t0 included) the forces grow like `t^{1-a}` and the values are
    /// those of the polynomial through the kink.
    pub fn output_derivatives(&self) -> [Outputs; 2] {
        self.output_derivatives_with(self.st.x_now)
    }

    /// [`Isolator::output_derivatives`] with the inputs changed to `x` right now (as
    /// [`Isolator::outputs_with`]).
    pub fn output_derivatives_with(&self, x: [f64; 2]) -> [Outputs; 2] {
        let st = &self.st;
        let d = [x[0] - st.x_now[0], x[1] - st.x_now[1]];
        let (next, u_rel) = match (&st.pending, &st.between) {
            (Some(p), _) => (Some(self.resolve(p, x).out), 1.0),
            (None, Some((prov, s))) => (Some(self.resolve(prov, [prov.x[0] + d[0], prov.x[1] + d[1]]).out), *s),
            _ => (None, 0.0),
        };
        // nodes available: levels max(0, n-2)..=n (committed) and possibly n+1
        let committed = (st.n.min(2) + 1) as usize;
        let mut pts: [Outputs; 4] = [Outputs::default(); 4];
        let mut m = 0;
        for q in &st.outs[3 - committed..] {
            pts[m] = *q;
            m += 1;
        }
        if let Some(nx) = next {
            pts[m] = nx;
            m += 1;
        }
        if m < 2 {
            return [Outputs::default(); 2];
        }
        // position of the current time on the node axis 0..m-1
        let u = if next.is_some() { (m - 2) as f64 + u_rel } else { (m - 1) as f64 };
        let h = st.h;
        let d = |g: fn(&Outputs) -> f64| {
            let v: Vec<f64> = pts[..m].iter().map(g).collect();
            let (d1, d2) = lagrange_derivatives(&v, u);
            (d1 / h, d2 / (h * h))
        };
        let (f1, f2, y) = (d(|q| q.f1), d(|q| q.f2), d(|q| q.y));
        [Outputs { f1: f1.0, f2: f2.0, y: y.0 }, Outputs { f1: f1.1, f2: f2.1, y: y.1 }]
    }

    /// Bytes of state of this instance (inline + heap, tables included).
    pub fn state_bytes(&self) -> usize {
        let mem: usize = self
            .st
            .mem
            .iter()
            .map(|m| 8 * (m.ring.capacity() + m.modes.capacity() + m.all.capacity() + m.all_w.capacity()))
            .sum();
        let ker: usize = self.kernel.el.iter().map(|k| 8 * (k.w.capacity() + k.corr.capacity() + k.far_c.capacity() + k.far_d.capacity())).sum();
        std::mem::size_of::<Self>() + std::mem::size_of::<Kernel>() + mem + ker
    }

    /// Solves grid level n+1 with the inputs `x` at its time (does not change the state).
    fn solve(&self, x: [f64; 2]) -> Level {
        let st = &self.st;
        let p = &st.params;
        let level = st.n + 1;
        let mut a_coef = 0.0;
        let mut b_coef = 0.0;
        let mut parts = [(0.0, 0.0); 2];
        for i in 0..2 {
            let k = &self.kernel.el[i];
            let m = &st.mem[i];
            let ch = st.ch[i];
            let hist = m.history(k, st.settings.memory);
            let mut alpha = ch * k.w[0];
            let mut extra = ch * hist;
            if level as usize <= CORRECTION_LEN {
                let [w1, w2] = k.corr[level as usize - 1];
                match level {
                    1 => alpha += ch * w1,
                    2 => {
                        alpha += ch * w2;
                        extra += ch * w1 * m.v12[0];
                    }
                    _ => extra += ch * (w1 * m.v12[0] + w2 * m.v12[1]),
                }
            }
            // v = y - x - u0 ;  F = k (y - x) + alpha v + extra
            let base = x[i] + st.u0[i];
            a_coef += k.k + alpha;
            b_coef += -k.k * x[i] - alpha * base + extra;
            parts[i] = (alpha, extra);
        }
        let hh = st.h * st.h;
        let m = p.m;
        // y = (r - g0 B)/(m + g0 A): g0 = h^2 w_1 at level 1, h^2/12 after
        let g0 = if level == 1 { hh * self.start_weight(1) } else { hh / 12.0 };
        let y = if level == 1 {
            // first step from rest (y' = 0, history constant): y_1 = y_0 + int_0^h (h-s) y'' ds
            // with y'' = y''_1 phi(s/h) of the shape the inputs' kink at t0 gives (see
            // `start_weight`), not Numerov's stencil, which would reach across t0 into the
            // constant history and leave an O(h^2) global error
            let w = self.start_weight(1);
            (m * st.y[0] - hh * (b_coef * w + st.f[0] * (0.5 - w))) / (m + hh * w * a_coef)
        } else {
            let h2 = hh / 12.0;
            let kappa = if level <= START_LEN { self.start_weight(level) * st.f_first } else { 0.0 };
            (2.0 * m * st.y[0] - m * st.y[1] - h2 * (b_coef + 10.0 * st.f[0] + st.f[1]) - hh * kappa) / (m + h2 * a_coef)
        };
        let mut v = [0.0; 2];
        let mut fo = [0.0; 2];
        for i in 0..2 {
            v[i] = y - x[i] - st.u0[i];
            fo[i] = self.kernel.el[i].k * (y - x[i]) + parts[i].0 * v[i] + parts[i].1;
        }
        let kal = [self.kernel.el[0].k + parts[0].0, self.kernel.el[1].k + parts[1].0];
        Level { x, y, v, out: Outputs { f1: fo[0], f2: fo[1], y }, dydx: [g0 * kal[0] / (m + g0 * a_coef), g0 * kal[1] / (m + g0 * a_coef)], kal }
    }

    /// The same level solved with other inputs `x`: the level is affine in x
    /// (`dy = sum_i dy/dx_i dx_i`, `dF_i = (k_i + alpha_i)(dy - dx_i)`), so no history sums.
    fn resolve(&self, l: &Level, x: [f64; 2]) -> Level {
        let d = [x[0] - l.x[0], x[1] - l.x[1]];
        let dy = l.dydx[0] * d[0] + l.dydx[1] * d[1];
        let y = l.y + dy;
        let u0 = self.st.u0;
        Level {
            x,
            y,
            v: [y - x[0] - u0[0], y - x[1] - u0[1]],
            out: Outputs { f1: l.out.f1 + l.kal[0] * (dy - d[0]), f2: l.out.f2 + l.kal[1] * (dy - d[1]), y },
            dydx: l.dydx,
            kal: l.kal,
        }
    }

    fn commit(&mut self, l: Level) {
        let level = self.st.n + 1;
        for i in 0..2 {
            let memory = self.st.settings.memory;
            self.st.mem[i].push(&self.kernel.el[i], memory, l.v[i], level);
        }
        let st = &mut self.st;
        st.y = [l.y, st.y[0]];
        st.f = [l.out.f1 + l.out.f2, st.f[0]];
        st.outs = [st.outs[1], st.outs[2], l.out];
        if level == 1 {
            st.f_first = l.out.f1 + l.out.f2;
        }
        st.n = level;
    }

    /// Outputs at `t_n + s h` (0 < s < 1) from the committed levels and the provisional level
    /// n+1: cubic Lagrange through levels n-2..n+1; near t0, where the response to the inputs'
    /// kink grows like `t^{1-a}` (forces) and `t^{3-a}` (mass), no node before t0 is used:
    /// quadratic through levels 0, 1, 2 in the second interval and the power law itself in the
    /// first.
    fn dense_output(&self, next: Outputs, s: f64) -> Outputs {
        let o = &self.st.outs;
        match self.st.n {
            0 => {
                // F_i - F_i(t0) ~ -dx_i (k_i t + c_i t^{1-a_i}/Gamma(2-a_i)): the shape
                // (k_i s + c_i h^{-a_i} s^{1-a_i}/Gamma(2-a_i)) normalized to 1 at s = 1
                let p = &self.st.params;
                let r = o[2];
                let shape = |k: f64, ch: f64, a: f64| {
                    let fr = ch / gamma(2.0 - a);
                    (k * s + fr * s.powf(1.0 - a)) / (k + fr)
                };
                Outputs {
                    f1: r.f1 + (next.f1 - r.f1) * shape(p.k1, self.st.ch[0], p.alpha1),
                    f2: r.f2 + (next.f2 - r.f2) * shape(p.k2, self.st.ch[1], p.alpha2),
                    y: r.y + (next.y - r.y) * s.powf(3.0 - p.alpha1.max(p.alpha2)),
                }
            }
            1 | 2 => {
                // F_i - F_i(t0) fitted by A t + B t^{1-a_i} (+ C t^2) through levels 1..n+1
                // (times in units of h), y by a polynomial through levels 0..n+1
                let n = self.st.n as usize;
                let p = &self.st.params;
                let u = n as f64 + s;
                let pts: Vec<Outputs> = if n == 1 { vec![o[1], o[2], next] } else { vec![o[0], o[1], o[2], next] };
                let base = pts[0];
                let fit = |g: fn(&Outputs) -> f64, a: f64| {
                    let basis = |t: f64| [t, t.powf(1.0 - a), t * t];
                    let m = n + 1; // unknowns: n = 1 -> A, B; n = 2 -> A, B, C
                    let mut mat = [[0.0; 4]; 3];
                    for (r, row) in mat.iter_mut().enumerate().take(m) {
                        let b = basis((r + 1) as f64);
                        row[..m].copy_from_slice(&b[..m]);
                        row[3] = g(&pts[r + 1]) - g(&base);
                    }
                    match solve_small(&mut mat, m) {
                        Some(c) => g(&base) + (0..m).map(|j| c[j] * basis(u)[j]).sum::<f64>(),
                        None => lagrange(&pts.iter().map(g).collect::<Vec<_>>(), u),
                    }
                };
                Outputs {
                    f1: fit(|q| q.f1, p.alpha1),
                    f2: fit(|q| q.f2, p.alpha2),
                    y: lagrange(&pts.iter().map(|q| q.y).collect::<Vec<_>>(), u),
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

    /// Shape of the acceleration just after t0: from rest with input slopes `dx` it grows as
    /// `y'' ~ sum_i dx_i (k_i t + c_i t^{1-a_i}/Gamma(2-a_i))/m` (the elastic and the
    /// fractional response to the kink of the inputs at t0), i.e. `y''_1 phi(t/h)` with
    /// `phi(s) = sum_b coef_b s^b`, `phi(1) = 1`. Returns the pairs `(b, coef_b)`; without a
    /// kink (dx = 0) the shape is linear.
    fn start_shape(&self, dx: [f64; 2]) -> [[f64; 2]; 3] {
        let p = &self.st.params;
        let h = self.st.h;
        let mut terms = [[1.0, 0.0], [1.0 - p.alpha1, 0.0], [1.0 - p.alpha2, 0.0]];
        for (i, (k, c, a)) in [(p.k1, p.c1, p.alpha1), (p.k2, p.c2, p.alpha2)].into_iter().enumerate() {
            terms[0][1] += dx[i] * k * h;
            terms[i + 1][1] += dx[i] * c * h.powf(1.0 - a) / gamma(2.0 - a);
        }
        let den: f64 = terms.iter().map(|t| t[1]).sum();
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
    fn start_weight(&self, level: u64) -> f64 {
        let n = level as f64;
        let pw = |x: f64, e: f64| if x > 0.0 { x.powf(e) } else { 0.0 };
        self.st
            .start_shape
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

    /// The grid step for a first communication step `dt`: the largest `h = dt / k <= max_step`
    /// (k integer), so a master with a constant communication step has every point on the
    /// grid; a first step shorter than max_step/2 keeps `h = max_step`.
    fn first_grid_step(&self, dt: f64) -> f64 {
        let hmax = self.st.settings.max_step;
        let k = (dt / hmax * (1.0 - 1e-12)).ceil().max(1.0);
        let h = dt / k;
        if h >= 0.5 * hmax && h <= hmax {
            h
        } else {
            hmax
        }
    }

    fn set_grid(&mut self, h: f64) {
        let p = &self.st.params;
        self.st.h = h;
        self.st.ch = [p.c1 * h.powf(-p.alpha1), p.c2 * h.powf(-p.alpha2)];
    }

    /// Time of grid level n.
    fn grid_time(&self, n: u64) -> f64 {
        self.st.t0 + n as f64 * self.st.h
    }

    /// Integrates exactly to `time() + dt` with `x(t) = input.x + input.dx (t - time())`
    /// over the step (held inputs: `dx = 0`). Internal steps are the grid steps `h =
    /// max_step`; a final point between grid nodes gets dense output (see the module doc).
    ///
    /// The time is `time() + dt` in floating point, so a long run of `step` calls carries the
    /// rounding of the sum; masters that know their communication points should call
    /// [`Isolator::step_to`] (points within 1e-6 of a grid step of a node are on it).
    pub fn step(&mut self, dt: f64, input: &Input) -> Result<Outputs, Error> {
        self.step_to(self.st.t + dt, input)
    }

    /// Integrates exactly to the absolute time `t_end` (> time()), as [`Isolator::step`]; a
    /// master that computes its communication points as `t0 + k H` passes them here so no
    /// rounding accumulates in the time either.
    pub fn step_to(&mut self, t_end: f64, input: &Input) -> Result<Outputs, Error> {
        let t_start = self.st.t;
        let dt = t_end - t_start;
        if !(dt.is_finite() && dt > 0.0) {
            return Err(Error::Step { dt, reason: "the step size must be finite and > 0".into() });
        }
        for (name, v) in [
            ("x1", input.x[0]),
            ("x2", input.x[1]),
            ("der(x1)", input.dx[0]),
            ("der(x2)", input.dx[1]),
            ("der(x1, 2)", input.ddx[0]),
            ("der(x2, 2)", input.ddx[1]),
        ] {
            check_finite(name, v)?;
        }
        // every check before any change of the state: a rejected step leaves it as it was
        let first = self.st.n == 0 && self.st.pending.is_none() && t_start == self.st.t0;
        let h = if first { self.first_grid_step(dt) } else { self.st.h };
        let tol = GRID_SNAP * h;
        let n_end = ((t_end - self.st.t0 + tol) / h).floor();
        if !(n_end + 1.0 <= self.st.settings.horizon_steps) {
            return Err(Error::Step {
                dt,
                reason: format!(
                    "the run would pass the design horizon of the compressed memory ({:e} internal steps); raise horizon_steps",
                    self.st.settings.horizon_steps
                ),
            });
        }
        let n_end = n_end as u64;
        if first {
            self.set_grid(h);
            self.st.start_shape = self.start_shape(input.dx);
        }
        if let Some(p) = self.st.pending.take() {
            // the master's value at this grid node is the input sample of its level
            let lvl = if p.x == input.x { p } else { self.resolve(&p, input.x) };
            self.commit(lvl);
        }
        let xin = |t: f64| {
            let tau = t - t_start;
            [
                input.x[0] + tau * (input.dx[0] + 0.5 * tau * input.ddx[0]),
                input.x[1] + tau * (input.dx[1] + 0.5 * tau * input.ddx[1]),
            ]
        };
        let on_grid = t_end - self.grid_time(n_end) <= tol;
        let last_commit = if on_grid && n_end > self.st.n { n_end - 1 } else { n_end };
        while self.st.n < last_commit {
            let lvl = self.solve(xin(self.grid_time(self.st.n + 1)));
            self.commit(lvl);
        }
        self.st.between = None;
        self.st.cur = if on_grid && n_end > self.st.n {
            let lvl = self.solve(xin(self.grid_time(n_end)));
            self.st.pending = Some(lvl);
            lvl.out
        } else if on_grid {
            self.st.outs[2]
        } else {
            let prov = self.solve(xin(self.grid_time(self.st.n + 1)));
            let s = (t_end - self.grid_time(self.st.n)) / h;
            self.st.between = Some((prov, s));
            self.dense_output(prov.out, s)
        };
        self.st.t = t_end;
        self.st.x_now = xin(t_end);
        Ok(self.st.cur)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The compressed history against the full sum with the same exact weights over 1e6
    /// steps; the full sum is evaluated at 60 sampled levels (O(n) each).
    #[test]
    fn compressed_history_matches_full_sum_over_1e6_steps() {
        for &a in &[0.15, 0.3, 0.075] {
            let k = ElementKernel::new(1.0, a, 1e9);
            let mut mem = ElementMemory::new(k.far_c.len());
            let n_total = 1_000_000usize;
            let w = crate::stepper::weights::weights(a, bdf_order(a), n_total);
            let sig = |n: usize| {
                let t = n as f64 * 1e-5;
                (1.0 - (-t / 2e-3).exp()) + 0.3 * (2.0 * std::f64::consts::PI * 550.0 * t).sin() + 0.1 * (t / 3.0).sin()
            };
            let v: Vec<f64> = (0..=n_total).map(sig).collect();
            let mut worst: f64 = 0.0;
            let mut scale: f64 = 0.0;
            let mut next_check = 100usize;
            for n in 1..=n_total {
                // level n: history from v_1..v_{n-1} (v_0 = 0)
                if n == next_check || n == n_total {
                    let comp = mem.history(&k, Memory::Compressed) + w[0] * v[n];
                    let full: f64 = (0..n).map(|j| w[j] * v[n - j]).sum::<f64>();
                    worst = worst.max((comp - full).abs());
                    scale = scale.max(full.abs());
                    next_check = (next_check as f64 * 1.17) as usize;
                }
                mem.push(&k, Memory::Compressed, v[n], n as u64);
            }
            println!("a = {a}: compressed vs full convolution over {n_total} steps: {:.3e} relative", worst / scale);
            assert!(worst / scale <= 1e-8, "a = {a}: {:e}", worst / scale);
        }
    }

    /// The reported feedthrough is the slope of `outputs_with`, on a grid node, between
    /// nodes and at the start time; central differences of an affine map agree to rounding.
    #[test]
    fn feedthrough_is_the_slope_of_outputs_with() {
        let p = Params::default();
        let mut iso = Isolator::new(&p, &Settings::default(), 0.0, 0.0, 0.0).unwrap();
        let w = 2.0 * std::f64::consts::PI * 550.0;
        let inp = |t: f64| Input { x: [2e-4 * (w * t).sin(), 1e-4 * (0.3 * w * t).sin()], dx: [2e-4 * w * (w * t).cos(), 0.3e-4 * w * (0.3 * w * t).cos()], ..Input::default() };
        let check = |iso: &Isolator, what: &str| {
            let jac = iso.feedthrough();
            let x = iso.st.x_now;
            for j in 0..2 {
                let dlt = 1e-7;
                let mut xp = x;
                xp[j] += dlt;
                let mut xm = x;
                xm[j] -= dlt;
                let (op, om) = (iso.outputs_with(xp), iso.outputs_with(xm));
                let fd = [(op.f1 - om.f1) / (2.0 * dlt), (op.f2 - om.f2) / (2.0 * dlt), (op.y - om.y) / (2.0 * dlt)];
                for r in 0..3 {
                    let scale = jac[r][0].abs().max(jac[r][1].abs()).max(1e-300);
                    let rel = (fd[r] - jac[r][j]).abs() / scale;
                    assert!(rel <= 1e-8, "{what}: J[{r}][{j}] = {:e}, finite difference {:e} ({rel:e})", jac[r][j], fd[r]);
                }
            }
            jac
        };
        let j0 = check(&iso, "start");
        assert_eq!(j0[0][0], -p.k1);
        let h = 1e-5;
        for n in 1..=300u64 {
            iso.step_to(n as f64 * h, &inp((n - 1) as f64 * h)).unwrap();
        }
        let on = check(&iso, "grid node");
        // |dF1/dx1| is the spring plus the fractional element's weight of the unknown
        assert!(on[0][0] < -p.k1 && on[0][0] > -10.0 * p.k1, "{:e}", on[0][0]);
        iso.step_to(300.5 * h, &inp(300.0 * h)).unwrap();
        check(&iso, "between nodes");
    }

    /// `output_derivatives` against central differences in time of the outputs of a run at
    /// a 100x finer communication step (550 Hz sine on x1).
    #[test]
    fn output_derivatives_match_differences_in_time() {
        let p = Params::default();
        let w = 2.0 * std::f64::consts::PI * 550.0;
        let inp = |t: f64| Input { x: [2e-4 * (w * t).sin(), 0.0], dx: [2e-4 * w * (w * t).cos(), 0.0], ..Input::default() };
        let h = 1e-5;
        let mut iso = Isolator::new(&p, &Settings::default(), 0.0, 0.0, 0.0).unwrap();
        let mut outs = vec![iso.outputs()];
        let mut ders = vec![];
        for n in 1..=1000u64 {
            iso.step_to(n as f64 * h, &inp((n - 1) as f64 * h)).unwrap();
            // the master's own sample at the point (what fmi2SetReal gives before fmi2GetReal)
            let x = inp(n as f64 * h).x;
            outs.push(iso.outputs_with(x));
            ders.push(iso.output_derivatives_with(x));
        }
        let (mut worst1, mut worst2, mut s1, mut s2): (f64, f64, f64, f64) = (0.0, 0.0, 0.0, 0.0);
        for n in 100..999usize {
            let c1 = (outs[n + 1].f1 - outs[n - 1].f1) / (2.0 * h);
            let c2 = (outs[n + 1].f1 - 2.0 * outs[n].f1 + outs[n - 1].f1) / (h * h);
            worst1 = worst1.max((ders[n - 1][0].f1 - c1).abs());
            worst2 = worst2.max((ders[n - 1][1].f1 - c2).abs());
            s1 = s1.max(c1.abs());
            s2 = s2.max(c2.abs());
        }
        println!("dF1/dt vs central difference: {:.2e} relative; d2F1/dt2: {:.2e}", worst1 / s1, worst2 / s2);
        // central differences themselves are off by (w h)^2/6 = 2e-4 (first) and /12 (second)
        assert!(worst1 / s1 <= 1e-3, "{:e}", worst1 / s1);
        assert!(worst2 / s2 <= 1e-2, "{:e}", worst2 / s2);
    }

    #[test]
    fn settings_errors_name_the_setting() {
        let p = Params::default();
        for (s, name) in [
            (Settings { max_step: 0.0, ..Settings::default() }, "max_step"),
            (Settings { max_step: f64::NAN, ..Settings::default() }, "max_step"),
            (Settings { max_step: 1e-2, ..Settings::default() }, "max_step"),
            (Settings { horizon_steps: 10.0, ..Settings::default() }, "horizon_steps"),
        ] {
            match Isolator::new(&p, &s, 0.0, 0.0, 0.0) {
                Err(Error::Setting { name: n, .. }) => assert_eq!(n, name),
                other => panic!("{other:?}"),
            }
        }
        let bad = Params { alpha1: 1.5, ..p };
        assert!(matches!(Isolator::new(&bad, &Settings::default(), 0.0, 0.0, 0.0), Err(Error::Param(_))));
        let mut iso = Isolator::new(&p, &Settings::default(), 0.0, 0.0, 0.0).unwrap();
        assert!(iso.step(-1.0, &Input::default()).is_err());
        assert!(iso.step(1e-5, &Input { x: [f64::NAN, 0.0], ..Input::default() }).is_err());
        // the instance stays usable after rejected calls
        assert!(iso.step(1e-5, &Input::default()).is_ok());
    }

    #[test]
    fn static_equilibrium_and_time_without_drift() {
        let p = Params::default();
        let mut iso = Isolator::new(&p, &Settings::default(), 0.5, 1e-3, -2e-3).unwrap();
        let o = iso.outputs();
        assert!((o.f1 - p.k0() * (-2e-3 - 1e-3)).abs() < 1e-9);
        assert!((o.f1 + o.f2).abs() < 1e-9);
        // held inputs at equilibrium: nothing moves
        let inp = Input { x: [1e-3, -2e-3], ..Input::default() };
        for k in 1..=10_000u64 {
            iso.step_to(0.5 + k as f64 * 1e-5, &inp).unwrap();
        }
        assert_eq!(iso.internal_steps(), 10_000);
        assert!((iso.outputs().f1 - o.f1).abs() < 1e-9 * o.f1.abs());
        assert_eq!(iso.time(), 0.5 + 10_000.0 * 1e-5);
    }
}
