//! `Isolator`: the time stepper for the bushing of article Eq. 1,
//! `m y'' + P1(D)(y - x1) + P2(D)(y - x2) = 0`, `Pi(D) = ki + ci D^ai`
//! (docs/model.md: the equations, sign conventions and the article's corrections).
//!
//! Scheme, on a uniform internal grid `t_n = t0 + n h`, `h = max_step / substeps`
//! (`Settings::substeps`: more than one internal step per max_step only where the mass
//! integration needs it), or a divisor of the first communication step (`first_grid_step`):
//! - each fractional derivative by convolution quadrature based on BDF-`p`
//!   (`weights.rs`), `D^a v(t_n) ~ h^{-a} sum_j omega_j v_{n-j}`, applied to
//!   `v = u - u(t0)` (the history before t0 is constant: Caputo-type memory), with Lubich
//!   starting weights exact for `v = t` and `t^2` after the inputs' kink at t0
//!   (`starting_weights.rs`; level 1, which knows only `v_1`, gets the inputs' curvature as
//!   a separate term), and the same correction for kinks later in the run (`Kink`);
//!   the last `RECENT` weights are exact, the far history is the sum-of-exponentials
//!   recursion of `soe.rs` (or, in `Memory::Full`, the same weights summed over the whole
//!   history);
//! - the mass by Numerov's method (4th order; `m (y_n - 2 y_{n-1} + y_{n-2}) =
//!   -(h^2/12)(f_n + 10 f_{n-1} + f_{n-2})`, `f = F1 + F2`), which keeps the lightly damped
//!   resonance free of the dispersion BDF2 puts there, with start-up weights for the
//!   acceleration's `t` and `t^{1-a}` growth after t0 and after kinks;
//! - what the scheme still gets wrong right after a kink (its slope, curvature and
//!   third-derivative parts) is measured once per bushing and added to the outputs
//!   (`kink_tables.rs`; the jumps of the higher derivatives come from the master's samples,
//!   `OpenJumps`);
//! - each level is affine in its unknown `y_n`: one scalar solve, no iteration
//!   (`solve_level`).
//!
//! The master's samples. A communication point on a grid node leaves that node's level
//! pending: it is committed at the next step with the input value the master gives for that
//! instant, so every level uses the master's own samples and `outputs_with` is the true
//! direct feedthrough. When a communication step holds several internal levels, they were
//! solved with the Taylor polynomial of the sample at its start and move with the master's
//! value at its end (`interval_response`): sub-stepping loses nothing against one internal
//! step per point. Points that differ from a grid node by rounding are on it
//! (`snap_tolerance`); points genuinely between nodes get dense output from a provisional
//! level n+1. Grid times are `t0 + n h` from integers, so nothing accumulates.

use super::interpolation::{lagrange, lagrange_derivatives, solve_small};
use super::kink_tables::{self, Higher, Jumps, KinkKind, KinkTables, KINK_TABLE_LEN, PARTS};
use super::lanes::{detect_simd, full_sum, run, Aligned, AtWidth, Partial, Simd, Width, LANES};
use super::soe::far_modes;
use super::starting_weights::starting_weights;
use super::weights::WeightRecursion;
use crate::special::gamma;
use crate::error::Error;
use crate::params::Params;
use crate::tolerances::{GRID_SNAP, GRID_SNAP_MAX, GRID_SNAP_TIME_REL};
use serde::{Deserialize, Serialize};
use std::sync::Arc;
use crate::elementary::{exp, exp_m1, powf};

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
/// Number of exact recent weights `L`. The far-history modes start at lag L+1: their
/// highest rate is `SOE_HIGH_EXPONENT/(L+1)`, so a smaller L needs more modes for the fast
/// part of the kernel and a larger one a longer dot product. The branch-cut form of the
/// weights behind the modes (`soe.rs`) drops an `O(R^{-j})` part, `R` = 1.78 for BDF4, so L
/// must keep `R^{-(L+1)}` below the modes' own ~3e-9: at L = 32 it is 5.6e-9 and the
/// accuracy tests move (preloaded sine 4.5e-9 -> 2.6e-8 of peak), at L = 40 it is 5e-11 and
/// they do not (4th digit). 40 against 64 (measured before the Gauss compression of the slow
/// modes, `soe.rs`): 71 instead of 70 modes (both 9 vectors of LANES; now 56, 7 vectors) and 5
/// vectors in the dot product instead of 8, 70 -> 62 ns per internal step.
/// L = 41 = 1 + 40: the newest value's term `omega_1 v_n` is added apart from the dot product
/// over the 40 older ones (whole vectors of LANES), so only one multiply and add of the
/// history sum wait for `v_n` (the dot product and the modes run beside the step before;
/// `ElementMemory::history_at`).
pub const RECENT: usize = 41;
const _: () = assert!((RECENT - 1).is_multiple_of(LANES));
/// Number of levels over which the starting-weight and kink corrections of the convolution
/// quadrature are applied: they decay like `n^{-1-a}` (at n = 1024 to ~1e-3 of the first);
/// what is dropped there is below the scheme's own error (the accuracy tests, which see
/// every communication point, show no step at level 1025). Longer costs a table row per level.
pub const CORRECTION_LEN: usize = 1024;

/// Largest design horizon of the compressed memory [steps of max_step]: the far-history
/// modes grow like the logarithm of the horizon (56 modes per element at 1e9 steps); 1e15
/// keeps the trapezoid nodes in ln x inside the double range with room to spare.
pub const MAX_HORIZON_STEPS: f64 = 1e15;

/// Stability and resolution bound of the mass integration: `h omega_max <= STABLE_OMEGA_H`
/// (Numerov is stable up to `(omega h)^2 < 6`; 1 keeps the stiffest discrete mode resolved,
/// which the accuracy near kinks needs).
pub const STABLE_OMEGA_H: f64 = 1.0;

/// Largest number of internal steps per max_step. The extremes of the valid range that a
/// bushing model can mean need tens (m = 1e-6 kg: 31, k = 1e12 N/m: 22, alpha = 0.999: 36 at
/// max_step = 1e-5 s); 1e4 keeps a communication step of max_step below ~1 ms of work, so a
/// parameter set whose internal mode is faster than 1e-9 s is refused rather than left to
/// stall the master.
pub const MAX_SUBSTEPS: u64 = 10_000;

/// Number of levels that get the start-up weights of the mass integration (after t0 and after
/// a kink): Numerov's residual on `t^{b+2}` decays like `n^{b-4}`, below 1e-6 of its first
/// value by n = 16 for the exponents `b = 1 - a` that occur.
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
    /// Checks the settings: `max_step` finite and > 0, `horizon_steps` finite in
    /// `[1e3, MAX_HORIZON_STEPS]`. Every valid parameter set runs with every valid
    /// `max_step`: where the mass integration needs a shorter step, the stepper takes
    /// [`Settings::substeps`] internal steps per `max_step`.
    pub fn validate(&self, p: &Params) -> Result<(), Error> {
        p.validate()?;
        let h = self.max_step;
        if !(h.is_finite() && h > 0.0) {
            return Err(Error::Setting { name: "max_step", value: h, allowed: "finite max_step > 0 [s]" });
        }
        if !(self.horizon_steps.is_finite() && self.horizon_steps >= 1e3 && self.horizon_steps <= MAX_HORIZON_STEPS) {
            return Err(Error::Setting {
                name: "horizon_steps",
                value: self.horizon_steps,
                allowed: "1e3 <= horizon_steps <= 1e15 (number of steps of max_step)",
            });
        }
        if self.stability_ratio(p, h / MAX_SUBSTEPS as f64) > STABLE_OMEGA_H * STABLE_OMEGA_H {
            return Err(Error::Setting {
                name: "max_step",
                value: h,
                allowed: "a bushing whose stiffest internal mode (omega_max^2 = (k1 + k2 + c1 (delta/h)^alpha1 + c2 (delta/h)^alpha2)/m) the grid can follow with at most 1e4 internal steps per max_step: the parameters (a tiny m, a huge k or c) make it faster than that",
            });
        }
        Ok(())
    }

    /// `(h omega_max)^2` at the internal step h (see [`Settings::substeps`]).
    fn stability_ratio(&self, p: &Params, h: f64) -> f64 {
        let d_nyq = |a: f64| -> f64 {
            super::weights::bdf_polynomial(bdf_order(a)).iter().enumerate().map(|(i, c)| if i % 2 == 0 { *c } else { -*c }).sum()
        };
        h * h * (p.k1 + p.k2 + p.c1 * powf(d_nyq(p.alpha1) / h, p.alpha1) + p.c2 * powf(d_nyq(p.alpha2) / h, p.alpha2)) / p.m
    }

    /// Number of internal steps per `max_step`: the smallest `q` with
    /// `(h omega_max)^2 <= STABLE_OMEGA_H^2` at `h = max_step / q`, where
    /// `omega_max^2 = (k1 + k2 + sum_i c_i (delta_i(-1)/h)^a_i)/m` is the stiffest mode of the
    /// discrete system (`delta_i(-1)` the BDF symbol at the Nyquist point, 25/3 for BDF4:
    /// the largest `|s|` the convolution quadrature gives `s^a`). Numerov is stable for
    /// `(omega h)^2 < 6`; the bound keeps a margin and the stiff mode resolved.
    pub fn substeps(&self, p: &Params) -> u64 {
        let omega_h2 = |h: f64| self.stability_ratio(p, h);
        let lim = STABLE_OMEGA_H * STABLE_OMEGA_H;
        let mut q = 1u64;
        // omega_h2 grows at least like h^(2 - max a) > h^1: a geometric search, then exact
        while !(omega_h2(self.max_step / q as f64) <= lim) && q < MAX_SUBSTEPS {
            q = (q * 2).min(MAX_SUBSTEPS);
        }
        let mut lo = q / 2;
        while lo + 1 < q {
            let mid = (lo + q) / 2;
            if omega_h2(self.max_step / mid as f64) <= lim {
                q = mid;
            } else {
                lo = mid;
            }
        }
        q
    }

    /// The internal grid step: `max_step / substeps`.
    pub fn internal_step(&self, p: &Params) -> f64 {
        self.max_step / self.substeps(p) as f64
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

/// Immutable tables of one fractional element: they depend only on the order `a` and the
/// design horizon, so instances with equal orders and horizons share them (`shared_kernel`).
#[derive(Debug)]
struct ElementKernel {
    a: f64,
    /// BDF order of the convolution quadrature (`bdf_order`)
    order: usize,
    /// `omega_0 ..= omega_L`
    w: Vec<f64>,
    /// `2/Gamma(3-a) - 1/Gamma(2-a)`: the level-1 quadrature error on `(t/h)^2`
    curv1: f64,
    /// `omega_0 ..= omega_{MAX_CORRECTED_LEVELS}` (the interval responses)
    w_long: Vec<f64>,
    /// `E_1(m)`, m = 1..=CORRECTION_LEN: the quadrature's error on a kink `(t - t_k)_+` at
    /// m steps after it, in units of `h^{1-a}` (see `Kink`)
    kink_cq: Vec<f64>,
    /// `R_m(1 - a) / Gamma(2 - a)`, m = 1..=START_LEN: Numerov's residual on the
    /// acceleration `((t - t_k)/h)^{1-a}/Gamma(2-a)` that a kink gives through the fractional
    /// element
    kink_numerov: Vec<f64>,
    /// starting weights `(W_{n,1}, W_{n,2})` on `(v_1, v_2)` (n = 1..=CORRECTION_LEN at
    /// index n-1), dimensionless
    corr: Vec<[f64; 2]>,
    /// far-history coefficients `c_k e^{-(L+1) x_k}`
    far_c: Aligned,
    /// `d_k = -expm1(-x_k)`
    far_d: Aligned,
    /// vector width of the CPU (same arithmetic at every width)
    simd: Simd,
}

impl ElementKernel {
    fn new(a: f64, horizon: f64) -> Self {
        let order = bdf_order(a);
        let mut rec = WeightRecursion::new(a, order);
        rec.extend_to(RECENT.max(CORRECTION_LEN).max(MAX_CORRECTED_LEVELS));
        let corr = starting_weights(&rec.w, a, CORRECTION_LEN);
        let modes = far_modes(a, order, RECENT, horizon);
        let far_c: Vec<f64> = modes.iter().map(|m| m.c * exp(-(RECENT as f64 + 1.0) * m.x)).collect();
        let far_d: Vec<f64> = modes.iter().map(|m| -exp_m1(-m.x)).collect();
        // padded to whole vector lanes with inert modes (N = v each step, weight 0)
        let (far_c, far_d) = (Aligned::padded(&far_c, 0.0), Aligned::padded(&far_d, 1.0));
        let kink_cq = kink_cq_errors(&rec.w, a, CORRECTION_LEN);
        let g = gamma(2.0 - a);
        let kink_numerov = (1..=START_LEN).map(|m| numerov_residual(m, 1.0 - a) / g).collect();
        ElementKernel {
            a,
            order,
            curv1: 2.0 / gamma(3.0 - a) - 1.0 / gamma(2.0 - a),
            kink_cq,
            kink_numerov,
            w: rec.w[..=RECENT].to_vec(),
            w_long: rec.w[..=MAX_CORRECTED_LEVELS].to_vec(),
            corr,
            far_c,
            far_d,
            simd: detect_simd(),
        }
    }
}

/// `E_1(n) = n^{1-a}/Gamma(2-a) - sum_{m<n} omega_m (n-m)`: exact minus convolution
/// quadrature of `D^a` on `v = t/h` at level n (units `h^{1-a}`; the first of Lubich's
/// starting-weight errors, `starting_weights.rs`).
fn kink_cq_errors(w: &[f64], a: f64, len: usize) -> Vec<f64> {
    // sum_{m<n} omega_m (n - m) = n sum_{m<n} omega_m - sum_{m<n} m omega_m (running sums)
    let (mut sa, mut sb) = (0.0, 0.0);
    let g = gamma(2.0 - a);
    (1..=len)
        .map(|n| {
            sa += w[n - 1];
            sb += (n - 1) as f64 * w[n - 1];
            powf(n as f64, 1.0 - a) / g - (n as f64 * sa - sb)
        })
        .collect()
}

/// Numerov's residual `R_n(b)` on `y = t^{b+2}/((b+1)(b+2))` (so `y'' = t^b`, units h) at
/// level n after a kink at level 0, with `y = 0` before it: the exact second difference
/// minus Numerov's weighted accelerations.
fn numerov_residual(n: u64, b: f64) -> f64 {
    let n = n as f64;
    let pw = |x: f64, e: f64| if x > 0.0 { powf(x, e) } else { 0.0 };
    let d = (b + 1.0) * (b + 2.0);
    let exact = (pw(n, b + 2.0) - 2.0 * pw(n - 1.0, b + 2.0) + pw(n - 2.0, b + 2.0)) / d;
    let numerov = (pw(n, b) + 10.0 * pw(n - 1.0, b) + pw(n - 2.0, b)) / 12.0;
    exact - numerov
}

/// The tables for order `a` and design horizon `horizon` [internal steps], shared between
/// all live instances that use the same pair (weights and modes are immutable; building them
/// costs ~0.1 ms and ~13 kB per element). The cache holds weak references, so tables are
/// freed with the last instance that uses them.
type KernelCache = Vec<((u64, u64), std::sync::Weak<ElementKernel>)>;
static KERNEL_CACHE: std::sync::Mutex<KernelCache> = std::sync::Mutex::new(Vec::new());

fn kernel_cache() -> std::sync::MutexGuard<'static, KernelCache> {
    // a poisoned lock only means another thread panicked while holding it; the cache is a
    // plain list of weak references and stays consistent
    KERNEL_CACHE.lock().unwrap_or_else(|e| e.into_inner())
}

/// The orders of the element tables in the shared cache (for tests and diagnostics).
pub fn cached_kernels() -> Vec<f64> {
    kernel_cache().iter().map(|((a, _), _)| f64::from_bits(*a)).collect()
}

fn shared_kernel(a: f64, horizon: f64) -> Arc<ElementKernel> {
    let key = (a.to_bits(), horizon.to_bits());
    let mut cache = kernel_cache();
    cache.retain(|(_, w)| w.strong_count() > 0);
    if let Some(k) = cache.iter().find(|(k, _)| *k == key).and_then(|(_, w)| w.upgrade()) {
        return k;
    }
    let k = Arc::new(ElementKernel::new(a, horizon));
    cache.push((key, Arc::downgrade(&k)));
    k
}

/// Immutable tables of an instance (rebuilt from parameters and settings, never serialized).
#[derive(Debug)]
struct Kernel {
    el: [Arc<ElementKernel>; 2],
    /// the scheme's error after a kink (`kink_tables.rs`), added to the outputs; `None` for
    /// the probes that measure it and where the exact ramp response is not available
    kinks: Option<Arc<KinkTables>>,
}

impl Drop for Kernel {
    /// Tables that no other instance uses leave the cache with this instance, so nothing
    /// outlives the last instance (a weak reference would keep the allocation alive).
    fn drop(&mut self) {
        if let Some(t) = &self.kinks {
            kink_tables::release(t);
        }
        let mut cache = kernel_cache();
        cache.retain(|(_, w)| {
            let mine = self.el.iter().any(|e| {
                let own = self.el.iter().filter(|x| Arc::ptr_eq(x, e)).count();
                std::ptr::eq(w.as_ptr(), Arc::as_ptr(e)) && Arc::strong_count(e) == own
            });
            !mine && w.strong_count() > 0
        });
        if cache.is_empty() {
            *cache = Vec::new();
        }
    }
}

/// History of `v = u - u(t0)` for one element.
#[derive(Debug, PartialEq, Default, Serialize, Deserialize)]
pub(super) struct ElementMemory {
    /// ring of the last L values, stored twice so the window is one slice
    ring: Vec<f64>,
    head: usize,
    /// far-history sums `N_k`
    modes: Aligned,
    /// `sum_k far_c[k] N_k` for the next level, as its LANES partial sums (`lanes::Partial`:
    /// the dot product of the recent window adds them before its tree)
    far: Partial,
    /// Memory::Full: every value v_1..v_n, and the weights extended as needed
    all: Vec<f64>,
    all_w: Vec<f64>,
    /// v at levels 1 and 2 (for the starting weights)
    v12: [f64; 2],
}

impl ElementMemory {
    fn new(nmodes: usize) -> Self {
        ElementMemory { ring: vec![0.0; 2 * RECENT], head: 0, modes: Aligned::zeros(nmodes), far: [0.0; LANES], all: Vec::new(), all_w: Vec::new(), v12: [0.0; 2] }
    }

    /// `sum_{j>=1} omega_j v_{n-j}` for the level n = (committed levels) + 1, at the vector
    /// width `w` (inside the step, `Isolator::advance_at`, the width it is compiled for;
    /// elsewhere `k.simd`, chosen per call).
    #[inline(always)]
    fn history<W: Width>(&self, k: &ElementKernel, memory: Memory, w: W) -> f64 {
        match memory {
            Memory::Compressed => self.history_at(k, w),
            Memory::Full => full_sum(&self.all_w, &self.all),
        }
    }

    /// [`ElementMemory::history`] with the compressed memory.
    #[inline(always)]
    fn history_at<W: Width>(&self, k: &ElementKernel, w: W) -> f64 {
        // the newest value apart (RECENT's doc): the rest does not wait for it
        k.w[1] * self.ring[self.head] + w.dot(&k.w[2..], &self.ring[self.head + 1..self.head + RECENT], &self.far)
    }

    /// The compressed memory's part of [`ElementMemory::push`] at the vector width `w`: the
    /// recent window takes `v`, the value it drops enters the far-history modes.
    #[inline(always)]
    fn push_late_at<W: Width>(&mut self, k: &ElementKernel, v: f64, w: W) {
        let head = if self.head == 0 { RECENT - 1 } else { self.head - 1 };
        let dropped = self.ring[head]; // v_{n-L}
        self.ring[head] = v;
        self.ring[head + RECENT] = v;
        self.head = head;
        self.far = w.update_modes(&mut self.modes, &k.far_d, &k.far_c, dropped);
    }

    /// Adds `d` to the value of age `age` (< RECENT; 0: the newest) in the recent window.
    #[inline]
    fn add_recent(&mut self, age: usize, d: f64) {
        // head + age < 2 RECENT: a subtraction, not a division
        let r = self.head + age;
        let r = if r >= RECENT { r - RECENT } else { r };
        self.ring[r] += d;
        self.ring[r + RECENT] += d;
    }

    /// Appends v_n (level n = committed + 1), at the vector width `w` (as `history`).
    #[inline(always)]
    fn push<W: Width>(&mut self, k: &ElementKernel, memory: Memory, v: f64, level: u64, w: W) {
        if level <= 2 {
            self.v12[level as usize - 1] = v;
        }
        match memory {
            Memory::Compressed => self.push_late_at(k, v, w),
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

/// What a level's solve needs besides its inputs: a copy of the state's fields, or (for
/// `interval_response`) their changes.
#[derive(Clone, Copy, Debug, Default)]
struct LevelContext {
    /// `sum_{j>=1} omega_{i,j} v_{i,level-j}`: the convolution of element i over the stored history
    history: [f64; 2],
    /// `v_i` at levels 1 and 2 (the values the starting weights act on)
    v12: [[f64; 2]; 2],
    /// `y_n, y_{n-1}`
    y: [f64; 2],
    /// `f_n, f_{n-1}` (f = F1 + F2)
    f: [f64; 2],
    /// f at level 1
    f_first: f64,
    /// `u_i(t0) = y0 - x_i(t0)`
    u0: [f64; 2],
    /// known parts from the kink corrections: added to `E_i`, and to Numerov's right side
    kink_known: [f64; 2],
    kink_mass: f64,
    /// `x_i(t0) + x_i'(t0) h`: the inputs' line through the first step (level 1 only)
    start_line: [f64; 2],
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
    /// `k_i + W_i` (spring plus the weight of the unknown in the quadrature): d F_i / d (y - x_i)
    kal: [f64; 2],
    /// `-dF_i/dx_i` with y held: `kal_i`, plus the level-1 curvature term (`solve_level`)
    kx: [f64; 2],
}

/// The coefficients of a level once the start-up is over (level > CORRECTION_LEN, no kink
/// correction active): then `W_i`, `A` and the factor of the mass equation no longer depend
/// on the level, so [`Isolator::solve_late_at`] is [`Isolator::solve_level`] with them computed
/// once per grid (`set_grid`) instead of per step. Derived from parameters and grid, never
/// serialized.
#[derive(Clone, Copy, Debug, Default)]
struct LateLevel {
    /// springs `k_i`
    k: [f64; 2],
    /// `W_i = c_i h^{-a_i} omega_{i,0}`
    w_unknown: [f64; 2],
    /// `h^2 / 12`
    h2: f64,
    /// `1 / (m + (h^2/12) A)`, `A = sum_i k_i + W_i`
    inv_den: f64,
    /// `dy/dx_i`, `k_i + W_i` of every late level (see [`Level`])
    dydx: [f64; 2],
    kal: [f64; 2],
    /// [`Isolator::input_limit`]
    input_limit: f64,
    /// `1 / h`
    inv_h: f64,
}

impl LateLevel {
    /// The late level's equations ([`Isolator::solve_level`] with this level's coefficients):
    /// `y`, `v_i` and `F_i` from the inputs `x`, the known parts `known_i` (history), the
    /// two-step state `y`, `f`, `u0` and the mass `m`.
    #[inline(always)]
    fn solve(&self, x: [f64; 2], known: [f64; 2], y: [f64; 2], f: [f64; 2], u0: [f64; 2], m: f64) -> (f64, [f64; 2], [f64; 2]) {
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

/// [`Isolator::advance`] at the CPU's vector width (`lanes::run`): the whole step, from its
/// checks to the pending level, is compiled for the width, so the dot products and mode
/// updates of its levels inline into it and the scalar code gets the width's instructions
/// too (one dispatch per call instead of one per sum).
struct Advance<'a> {
    iso: &'a mut Isolator,
    t_end: f64,
    input: &'a Input,
}

impl AtWidth for Advance<'_> {
    type Out = Result<(), Error>;
    #[inline(always)]
    fn at<W: Width>(self, w: W) -> Result<(), Error> {
        self.iso.advance_at(w, self.t_end, self.input)
    }
}

/// The serializable part of an [`Isolator`].
#[derive(Debug, PartialEq, Serialize, Deserialize)]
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
    /// internal steps per max_step (`Settings::substeps`)
    substeps: u64,
    /// `x_i(t0) + x_i'(t0) h` (set by the first step)
    start_line: [f64; 2],
    /// `x_i'(t0)`, the slopes of the kink at t0 (set by the first step)
    start_slope: [f64; 2],
    /// `x_i''(t0+)`, `x_i'''(t0+)` of the inputs with a slope at t0 (see [`OpenJumps`])
    #[serde(default)]
    start_higher: Higher,
    /// the kink (or t0) whose higher jumps await the master's next sample
    #[serde(default)]
    open_jumps: OpenJumps,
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
    /// the last communication interval when it holds several internal levels: corrected to
    /// the master's next sample by [`Isolator::correct_interval`]
    interval: Option<Interval>,
    /// the sample the current communication step started with, and its start time
    last_input: Option<(f64, Input)>,
    /// kinks of the inputs being corrected
    kinks: [Kink; MAX_KINKS],
    /// the slope jumps the input model had at the last node (kink or not)
    prev_jump: Option<[f64; 2]>,
    /// the last level any kink correction reaches (0: no kink active)
    kinks_until: u64,
    mem: [ElementMemory; 2],
}

/// A communication interval of several internal levels that ends on a grid node (the
/// pending level): its levels were solved with the inputs continued from the interval's
/// start along the Taylor polynomial of the sample there, and they move with the master's
/// value at the end (see [`Isolator::interval_response`]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
struct Interval {
    /// the last level before the interval (the interval holds levels n_start+1 ..= n+1)
    n_start: u64,
    /// start time of the interval and the master's sample there
    t_a: f64,
    input: Input,
}

/// The response of every level of an interval to a unit mismatch `e_c` of input c at its
/// end (derived from the parameters, the grid and the interval's position; never serialized).
#[derive(Debug, PartialEq, Default)]
struct IntervalResponse {
    /// what it was computed for: number of levels, exponent of the input shape, and (for
    /// intervals after the start-up, which all have the same response) None, else n_start
    key: (usize, i32, Option<u64>),
    /// per level j and source c (`SOURCES`): change of v_i (element i), of y, of f = F1 + F2
    /// and of F_i
    dv: Vec<[[f64; SOURCES]; 2]>,
    dy: Vec<[f64; SOURCES]>,
    df: Vec<[f64; SOURCES]>,
    dfo: Vec<[[f64; SOURCES]; 2]>,
    /// for intervals longer than the exact recent window: change of the far-history modes
    /// (per element, per mode, per input); their sum `far` needs none, the commit that follows
    /// every `apply_interval` recomputes it from the modes
    dmodes: [Vec<[f64; SOURCES]>; 2],
}

/// Sources of an interval's response (see [`Isolator::interval_response`]): c = 0, 1 the
/// mismatch `e_i` of the end value of input i, c = 2, 3 the mismatch `g_i` of its end slope.
const SOURCES: usize = 4;

/// `sum_c r_c s_c` over the sources `s = (e_1, e_2, g_1, g_2)`.
#[inline]
fn comb_sources(r: &[f64; SOURCES], e: [f64; 2], g: [f64; 2]) -> f64 {
    (r[0] * e[0] + r[1] * e[1]) + (r[2] * g[0] + r[3] * g[1])
}

/// Levels of interval response held from the start (communication steps of up to this many
/// internal steps never allocate; longer ones grow the buffers once).
pub const PREALLOCATED_LEVELS: usize = 16;

impl IntervalResponse {
    fn with_capacity(m: usize) -> Self {
        IntervalResponse {
            dv: Vec::with_capacity(m),
            dy: Vec::with_capacity(m),
            df: Vec::with_capacity(m),
            dfo: Vec::with_capacity(m),
            ..IntervalResponse::default()
        }
    }
}

impl Clone for IntervalResponse {
    fn clone(&self) -> Self {
        let mut r = IntervalResponse::default();
        r.clone_from(self);
        r
    }
    /// Reuses the buffers (rollbacks allocate nothing once they have their size).
    fn clone_from(&mut self, src: &Self) {
        self.key = src.key;
        self.dv.clone_from(&src.dv);
        self.dy.clone_from(&src.dy);
        self.df.clone_from(&src.df);
        self.dfo.clone_from(&src.dfo);
        self.dmodes[0].clone_from(&src.dmodes[0]);
        self.dmodes[1].clone_from(&src.dmodes[1]);
    }
}

/// Which response the pending interval uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum RespKind {
    None,
    Steady,
    Own,
}

/// What [`Isolator::slope_jumps`] finds at a node.
struct SlopeJumps {
    /// the master's slope minus the input model's end slope, per input
    jumps: [f64; 2],
    /// the jumps that are kinks (zero for the others)
    kink: [f64; 2],
    any: bool,
    /// the master's sample at the step's start already gave its end value (`e` = 0 to
    /// rounding, RAMP_REL): it declared the input linear over the step (a master that sends
    /// secant slopes), which the end slope must not bend
    ramp: [bool; 2],
    /// the step's input model (for its higher derivatives, `SlopeJumps::start_higher`)
    model: StepModel,
}

/// What the higher derivatives of a step's input model `T + e s^q + g H (s^{q+1} - s^q)`
/// (`interval_response`) need: the end-value mismatch `e`, the sample's `x''` at the start,
/// `q` and `1/H`.
#[derive(Clone, Copy)]
struct StepModel {
    e: [f64; 2],
    ddx: [f64; 2],
    q: f64,
    inv_h: f64,
}

impl StepModel {
    /// `x''`, `x'''` at the step's start without the end-slope term: `x''_a + 2 e / H^2` and
    /// 0 (q = 2), `x''_a` and `6 e / H^3` (q = 3).
    fn start(&self) -> Higher {
        let (d, _) = self.per_e();
        [[0, 1].map(|i| self.ddx[i] + d[0] * self.e[i]), [0, 1].map(|i| d[1] * self.e[i])]
    }

    /// `x''`, `x'''` at the step's end without the end-slope term (a kink there):
    /// `x''_a + q (q - 1) e / H^2`, and 0 (q = 2) or `6 e / H^3` (q = 3).
    fn end(&self) -> Higher {
        let (h1, h2) = (self.inv_h, self.inv_h * self.inv_h);
        let third = if self.q == 2.0 { [0.0; 2] } else { [0, 1].map(|i| 6.0 * self.e[i] * h2 * h1) };
        [[0, 1].map(|i| self.ddx[i] + self.q * (self.q - 1.0) * self.e[i] * h2), third]
    }

    /// The end-slope term's part of `x''`, `x'''` at the start per unit `g`: `-2/H`, `6/H^2`
    /// (q = 2), `0`, `-6/H^2` (q = 3).
    fn per_g(&self) -> [f64; PARTS - 1] {
        let h2 = self.inv_h * self.inv_h;
        if self.q == 2.0 {
            [-2.0 * self.inv_h, 6.0 * h2]
        } else {
            [0.0, -6.0 * h2]
        }
    }

    /// `d start / d e` (2/H^2, 0 for q = 2; 0, 6/H^3 for q = 3) and `d g / d e` (`-q/H`).
    fn per_e(&self) -> ([f64; PARTS - 1], f64) {
        let h2 = self.inv_h * self.inv_h;
        let d = if self.q == 2.0 { [2.0 * h2, 0.0] } else { [0.0, 6.0 * h2 * self.inv_h] };
        (d, -self.q * self.inv_h)
    }
}

impl SlopeJumps {
    /// The end-slope mismatch of the Hermite model: the jump, for the inputs whose slope at
    /// the end is `known`, without a kink there and not declared linear (`ramp`).
    fn hermite_g(&self, known: [bool; 2]) -> [f64; 2] {
        [0, 1].map(|i| if known[i] && self.kink[i] == 0.0 && !self.ramp[i] { self.jumps[i] } else { 0.0 })
    }

    /// The second and third derivatives of the step's input model at its start
    /// (`interval_response`'s model; with order 1 and the end slope the cubic Hermite's,
    /// without it the quadratic's; with order 2 the master's `x''_a` and the quartic's
    /// third derivative).
    fn start_higher(&self, known: [bool; 2]) -> Higher {
        let g = self.hermite_g(known);
        let (start, per_g) = (self.model.start(), self.model.per_g());
        [0, 1].map(|p| [0, 1].map(|i| start[p][i] + per_g[p] * g[i]))
    }
}

/// [`SlopeJumps::ramp`]: `|e| <= RAMP_REL (|x_a| + |x_b| + |x'_a H|)`. A secant slope leaves
/// e at rounding (~1e-16 of that); an exact derivative leaves `x'' H^2 / 2`, ~1e-3 of it at
/// 550 Hz and H = 1e-5 s.
pub const RAMP_REL: f64 = 1e-10;

/// A kink of the inputs at a grid node after the start: the master's slope for the step
/// that starts there differs from the slope its input model had on the way in. The scheme
/// is exact for inputs that are smooth on the grid; a slope jump `s_i` of input i at level k
/// adds `(t - t_k)_+ s_i` to the input, which the convolution quadrature gets wrong by
/// `c_i h^{1-a_i} E_1(m) s_i` at m steps after it and Numerov by its residual on the
/// acceleration the kink gives (`(1/m) s_i (k_i (t - t_k) + c_i (t - t_k)^{1-a_i}/Gamma(2-a_i))`).
/// Both are known, decay like `m^{-1-a}`, and are added to the levels after the kink
/// (CORRECTION_LEN resp. START_LEN levels), so a kink leaves no error that persists.
#[derive(Clone, Copy, Debug, PartialEq, Default, Serialize, Deserialize)]
struct Kink {
    /// the node of the kink (0: unused slot)
    level: u64,
    /// slope jump of each input [m/s]
    slope: [f64; 2],
    /// jumps of the second and third derivatives of each input with a slope jump [m/s^2,
    /// m/s^3] (the kink tables' higher parts; provisional until the master's next sample, see
    /// [`OpenJumps`])
    #[serde(default)]
    higher: Higher,
    /// the input model's second and third derivatives on the way into the kink
    #[serde(default)]
    left: Higher,
}

/// The curvature and third derivative after a kink (t0 or a kink later) are those of the
/// input model over the step that starts there, known once the master's sample at the
/// step's end is: they stay open until then (the outputs at that end use the sample the
/// master has set).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
enum OpenJumps {
    #[default]
    None,
    Start,
    /// the kink in this slot of `kinks`
    Kink(usize),
}

/// A slope jump is a kink when it is at least this fraction of the change of the slope over
/// the step (smooth inputs: at most ~1/3, at an inflection point; a kink: ~1).
pub const KINK_SLOPE_RATIO: f64 = 0.6;
/// ... and when `|jump| H` is at least this fraction of the input's size (rounding noise).
pub const KINK_MIN_REL: f64 = 1e-9;

/// ... and at least this fraction of the slope on either side (a sine sampled with secant
/// slopes has jumps of `omega H` of its slope: 0.035 at 550 Hz and 1e-5 s) ...
pub const KINK_SLOPE_FRACTION: f64 = 0.25;
/// ... and at least this many times the jump at the node before (secant-slope masters).
pub const KINK_OUTLIER: f64 = 8.0;

/// Number of kinks corrected at once (the newest are kept: a new kink replaces the oldest).
pub const MAX_KINKS: usize = 4;

/// Largest number of internal levels of one communication interval that are corrected to
/// the master's next sample (communication steps up to 256 internal steps); longer intervals
/// keep the Taylor continuation of the sample at their start. The response of an interval
/// costs O(M^2) to build (once per length after the start-up) and O(M + modes) to apply.
pub const MAX_CORRECTED_LEVELS: usize = 256;

impl Clone for ElementMemory {
    fn clone(&self) -> Self {
        let mut m = ElementMemory::default();
        m.clone_from(self);
        m
    }
    /// Reuses the buffers: a rollback (fmi2SetFMUstate into an existing state) allocates
    /// nothing once the buffers have their size.
    fn clone_from(&mut self, src: &Self) {
        self.ring.clone_from(&src.ring);
        self.head = src.head;
        self.modes.clone_from(&src.modes);
        self.far = src.far;
        self.all.clone_from(&src.all);
        self.all_w.clone_from(&src.all_w);
        self.v12 = src.v12;
    }
}

impl Clone for IsolatorState {
    fn clone(&self) -> Self {
        let IsolatorState { params, settings, t0, h, ch, start_shape, f_first, substeps, start_line, start_slope, start_higher, open_jumps, n, t, x_now, u0, y, f, outs, cur, pending, between, interval, last_input, kinks, prev_jump, kinks_until, mem } = self;
        IsolatorState {
            params: *params,
            settings: *settings,
            t0: *t0,
            h: *h,
            ch: *ch,
            start_shape: *start_shape,
            f_first: *f_first,
            substeps: *substeps,
            start_line: *start_line,
            start_slope: *start_slope,
            start_higher: *start_higher,
            open_jumps: *open_jumps,
            n: *n,
            t: *t,
            x_now: *x_now,
            u0: *u0,
            y: *y,
            f: *f,
            outs: *outs,
            cur: *cur,
            pending: *pending,
            between: *between,
            interval: *interval,
            last_input: *last_input,
            kinks: *kinks,
            prev_jump: *prev_jump,
            kinks_until: *kinks_until,
            mem: mem.clone(),
        }
    }
    /// Field by field, reusing the history buffers (the destructuring names every field, so
    /// a new one cannot be forgotten here).
    fn clone_from(&mut self, src: &Self) {
        let IsolatorState { params, settings, t0, h, ch, start_shape, f_first, substeps, start_line, start_slope, start_higher, open_jumps, n, t, x_now, u0, y, f, outs, cur, pending, between, interval, last_input, kinks, prev_jump, kinks_until, mem } = src;
        self.params = *params;
        self.settings = *settings;
        self.t0 = *t0;
        self.h = *h;
        self.ch = *ch;
        self.start_shape = *start_shape;
        self.f_first = *f_first;
        self.substeps = *substeps;
        self.start_line = *start_line;
        self.start_slope = *start_slope;
        self.start_higher = *start_higher;
        self.open_jumps = *open_jumps;
        self.n = *n;
        self.t = *t;
        self.x_now = *x_now;
        self.u0 = *u0;
        self.y = *y;
        self.f = *f;
        self.outs = *outs;
        self.cur = *cur;
        self.pending = *pending;
        self.between = *between;
        self.interval = *interval;
        self.last_input = *last_input;
        self.kinks = *kinks;
        self.prev_jump = *prev_jump;
        self.kinks_until = *kinks_until;
        for (m, s) in self.mem.iter_mut().zip(mem) {
            m.clone_from(s);
        }
    }
}

/// The stepper: parameters, settings and state of one bushing. A plain value: `Clone`,
/// serde (`IsolatorState` plus tables rebuilt on load), deterministic.
#[derive(Debug, Serialize, Deserialize)]
#[serde(try_from = "IsolatorState", into = "IsolatorState")]
pub struct Isolator {
    st: IsolatorState,
    kernel: Arc<Kernel>,
    /// the response of intervals after the start-up, which depends only on their length:
    /// computed once per length, used by every such interval
    steady: IntervalResponse,
    /// the response of an interval that is not steady (the first ones, off-node starts)
    own: IntervalResponse,
    /// which of the two belongs to `st.interval` (rebuilt from it on restore); the buffers
    /// are reused, so no interval allocates once they have their size
    resp_kind: RespKind,
    /// the level coefficients after the start-up (from parameters and grid)
    late: LateLevel,
}

impl Clone for Isolator {
    fn clone(&self) -> Self {
        Isolator { st: self.st.clone(), kernel: self.kernel.clone(), steady: self.steady.clone(), own: self.own.clone(), resp_kind: self.resp_kind, late: self.late }
    }
    /// Reuses the history buffers (no allocation for a rollback into an existing copy).
    fn clone_from(&mut self, src: &Self) {
        self.st.clone_from(&src.st);
        if !Arc::ptr_eq(&self.kernel, &src.kernel) {
            self.kernel = src.kernel.clone();
        }
        self.steady.clone_from(&src.steady);
        self.own.clone_from(&src.own);
        self.resp_kind = src.resp_kind;
        self.late = src.late;
    }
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
    /// A restored state is an input like any other: everything derived from the parameters
    /// and settings is rebuilt (tables, `c_i h^{-a_i}`, substeps, the full-memory weights), the
    /// rest is cross-checked (sizes, finiteness, the grid step against max_step, the time
    /// against the grid, levels and indices in range), and an inconsistent state is refused
    /// with the name of the field.
    fn try_from(mut st: IsolatorState) -> Result<Self, Error> {
        st.settings.validate(&st.params)?;
        let kernel = Arc::new(build_kernel(&st.params, &st.settings, st.settings.substeps(&st.params), true));
        for (m, k) in st.mem.iter().zip(&kernel.el) {
            if m.ring.len() != 2 * RECENT || m.head >= RECENT || m.modes.len() != k.far_c.len() {
                return Err(bad_state("mem", f64::NAN, "ring, head and modes of the sizes this build uses"));
            }
        }
        check_state(&mut st)?;
        let mut iso = Isolator {
            st,
            kernel,
            steady: IntervalResponse::with_capacity(PREALLOCATED_LEVELS),
            own: IntervalResponse::with_capacity(PREALLOCATED_LEVELS),
            resp_kind: RespKind::None,
            late: LateLevel::default(),
        };
        iso.late = iso.late_level();
        if let Some(iv) = iso.st.interval {
            iso.response_for(&iv);
        }
        Ok(iso)
    }
}

fn build_kernel(p: &Params, s: &Settings, substeps: u64, with_kink_tables: bool) -> Kernel {
    // the design horizon in internal steps: horizon_steps counts steps of max_step
    let horizon = s.horizon_steps * substeps as f64;
    let kinks = if with_kink_tables { kink_tables::shared(p, s) } else { None };
    Kernel { el: [shared_kernel(p.alpha1, horizon), shared_kernel(p.alpha2, horizon)], kinks }
}

fn bad_state(name: &'static str, value: f64, allowed: &'static str) -> Error {
    Error::Setting { name, value, allowed }
}

/// The checks and rebuilds of a restored state (see `TryFrom<IsolatorState>`).
fn check_state(st: &mut IsolatorState) -> Result<(), Error> {
    let p = st.params;
    let s = st.settings;
    // derived: rebuilt
    st.substeps = s.substeps(&p);
    let hb = s.max_step / st.substeps as f64;
    // 1e-12: rounding of h = dt / k against max_step / substeps
    if !(st.h.is_finite() && st.h <= hb * (1.0 + 1e-12) && st.h >= 0.5 * hb * (1.0 - 1e-12)) {
        return Err(bad_state("state.h", st.h, "the internal step: max_step / substeps, or a divisor of the first step between half and all of it"));
    }
    st.ch = [p.c1 * powf(st.h, -p.alpha1), p.c2 * powf(st.h, -p.alpha2)];
    // finite, and far enough from overflow that the next step stays finite
    let finite = |v: &[f64]| v.iter().all(|x| x.is_finite() && x.abs() <= 1e300);
    let out = |o: &Outputs| [o.f1, o.f2, o.y];
    let level = |l: &Level| {
        let mut v = vec![l.y, l.out.f1, l.out.f2, l.out.y];
        v.extend(l.x);
        v.extend(l.v);
        v.extend(l.dydx);
        v.extend(l.kal);
        v
    };
    let n_max = s.horizon_steps * st.substeps as f64;
    if !(st.t0.is_finite() && st.t.is_finite() && (st.n as f64) <= n_max) {
        return Err(bad_state("state.t", st.t, "finite times and at most the design horizon of committed levels"));
    }
    let tol = snap_tolerance(st.h, st.t) + 1e-12 * st.h;
    let node = st.t0 + st.n as f64 * st.h;
    if !(st.t >= node - tol && st.t <= node + st.h + tol) {
        return Err(bad_state("state.t", st.t, "a time between the last committed grid node and the next one"));
    }
    let outs: Vec<f64> = st.outs.iter().chain([&st.cur]).flat_map(out).collect();
    let shape: Vec<f64> = st.start_shape.iter().flatten().copied().collect();
    for (name, v) in [
        ("state.f_first", &[st.f_first][..]),
        ("state.start_line", &st.start_line[..]),
        ("state.start_slope", &st.start_slope[..]),
        ("state.start_higher", st.start_higher.as_flattened()),
        ("state.start_shape", &shape[..]),
        ("state.x_now", &st.x_now[..]),
        ("state.u0", &st.u0[..]),
        ("state.y", &st.y[..]),
        ("state.f", &st.f[..]),
        ("state.outs", &outs[..]),
    ] {
        if !finite(v) {
            return Err(bad_state(name, v.iter().copied().find(|x| !(x.is_finite() && x.abs() <= 1e300)).unwrap_or(f64::NAN), "finite values"));
        }
    }
    if let Some(l) = &st.pending {
        if !finite(&level(l)) {
            return Err(bad_state("state.pending", f64::NAN, "finite values"));
        }
    }
    if let Some((l, u)) = &st.between {
        if !(finite(&level(l)) && *u > 0.0 && *u < 1.0) {
            return Err(bad_state("state.between", *u, "finite values and a position in (0, 1)"));
        }
    }
    if let Some(iv) = &st.interval {
        let levels = st.n + 1 - iv.n_start.min(st.n + 1);
        if !(st.pending.is_some() && iv.n_start <= st.n && levels >= 2 && levels as usize <= MAX_CORRECTED_LEVELS && iv.t_a.is_finite()) {
            return Err(bad_state("state.interval", iv.n_start as f64, "an interval of 2..=MAX_CORRECTED_LEVELS levels ending at the pending level"));
        }
        let i = &iv.input;
        if !finite(&[i.x, i.dx, i.ddx].concat()) {
            return Err(bad_state("state.interval", f64::NAN, "finite inputs"));
        }
    }
    if let Some((t, i)) = &st.last_input {
        if !(t.is_finite() && finite(&[i.x, i.dx, i.ddx].concat())) {
            return Err(bad_state("state.last_input", *t, "finite values"));
        }
    }
    let until = st.kinks.iter().filter(|k| k.level > 0).map(|k| k.level + CORRECTION_LEN as u64).max().unwrap_or(0);
    if st.kinks_until != until {
        return Err(bad_state("state.kinks_until", st.kinks_until as f64, "the last level the kinks reach"));
    }
    if let OpenJumps::Kink(i) = st.open_jumps {
        if !(i < MAX_KINKS && st.kinks[i].level > 0) {
            return Err(bad_state("state.open_jumps", i as f64, "the slot of a registered kink"));
        }
    }
    for k in &st.kinks {
        if !(k.level <= st.n && finite(&k.slope) && finite(k.higher.as_flattened()) && finite(k.left.as_flattened())) {
            return Err(bad_state("state.kinks", k.level as f64, "kinks at committed levels with finite slopes"));
        }
    }
    if let Some(j) = &st.prev_jump {
        if !finite(j) {
            return Err(bad_state("state.prev_jump", f64::NAN, "finite values"));
        }
    }
    for (i, m) in st.mem.iter_mut().enumerate() {
        if !(finite(&m.ring) && finite(&m.modes) && finite(&m.far) && finite(&m.v12) && finite(&m.all)) {
            return Err(bad_state("state.mem", f64::NAN, "finite history values"));
        }
        if m.ring[..RECENT] != m.ring[RECENT..] {
            return Err(bad_state("state.mem", f64::NAN, "the two copies of the recent window equal"));
        }
        match s.memory {
            Memory::Full => {
                if m.all.len() as u64 != st.n {
                    return Err(bad_state("state.mem", m.all.len() as f64, "one full-memory value per committed level"));
                }
                // derived: rebuilt
                let a = if i == 0 { p.alpha1 } else { p.alpha2 };
                let mut rec = WeightRecursion::new(a, bdf_order(a));
                rec.extend_to((2 * m.all.len() + 2).max(RECENT));
                m.all_w = rec.w;
            }
            Memory::Compressed => {
                if !(m.all.is_empty() && m.all_w.is_empty()) {
                    return Err(bad_state("state.mem", m.all.len() as f64, "no full-memory history with the compressed memory"));
                }
            }
        }
    }
    Ok(())
}

/// The spring constant of element `i` (0: k1, 1: k2).
fn spring(p: &Params, i: usize) -> f64 {
    if i == 0 {
        p.k1
    } else {
        p.k2
    }
}


/// The jumps `right - left` of the higher derivatives for the inputs with a slope jump
/// (`slope_i != 0`), zero for the others (a smooth input has none; its estimates' noise
/// would only add error).
fn masked(slope: [f64; 2], right: Higher, left: Higher) -> Higher {
    [0, 1].map(|p| [0, 1].map(|i| if slope[i] != 0.0 { right[p][i] - left[p][i] } else { 0.0 }))
}

/// Snapping tolerance of the grid: a time within this of grid node is on it. Masters' points
/// carry rounding: relative to the step (`GRID_SNAP h`) and to the time itself
/// (`GRID_SNAP_TIME_REL |t|`: `t += H` accumulated over many steps, `t0 + n H` at a large
/// start time); capped at `GRID_SNAP_MAX h`, beyond which a point is genuinely between nodes.
pub fn snap_tolerance(h: f64, t: f64) -> f64 {
    (GRID_SNAP * h + GRID_SNAP_TIME_REL * t.abs()).min(GRID_SNAP_MAX * h)
}

/// The grid node before `n` (for [`Isolator::advance`]'s rare step back, out of line).
#[cold]
#[inline(never)]
fn node_before(n: f64) -> f64 {
    n - 1.0
}

// The step's refusals, out of line (`#[cold]`): the checks of every step stay a few compares
// and branches, the messages' formatting away from them.
#[cold]
#[inline(never)]
fn bad_step_size(dt: f64) -> Error {
    Error::Step { dt, reason: "the step size must be finite and > 0".into() }
}

#[cold]
#[inline(never)]
fn inputs_out_of_reach(dt: f64, input: &Input, lim: f64) -> Error {
    for (name, v) in [
        ("x1", input.x[0]),
        ("x2", input.x[1]),
        ("der(x1)", input.dx[0]),
        ("der(x2)", input.dx[1]),
        ("der(x1, 2)", input.ddx[0]),
        ("der(x2, 2)", input.ddx[1]),
    ] {
        if let Err(e) = check_finite(name, v) {
            return e;
        }
    }
    Error::Step {
        dt,
        reason: format!(
            "the inputs reach {:e} m over the step: at most {:e} m (beyond, the forces would overflow)",
            input.x[0].abs().max(input.x[1].abs()) + dt * input.dx[0].abs().max(input.dx[1].abs()),
            lim
        ),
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
        Self::build(p, s, t0, x1, x2, true)
    }

    /// [`Isolator::new`] without the kink tables (the probes that measure them).
    pub(super) fn without_kink_tables(p: &Params, s: &Settings, t0: f64, x1: f64, x2: f64) -> Result<Isolator, Error> {
        Self::build(p, s, t0, x1, x2, false)
    }

    fn build(p: &Params, s: &Settings, t0: f64, x1: f64, x2: f64, with_kink_tables: bool) -> Result<Isolator, Error> {
        s.validate(p)?;
        check_finite("start time", t0)?;
        check_finite("x1", x1)?;
        check_finite("x2", x2)?;
        let substeps = s.substeps(p);
        let h = s.max_step / substeps as f64;
        let kernel = Arc::new(build_kernel(p, s, substeps, with_kink_tables));
        // the static equilibrium, written once (Params::equilibrium)
        let [f1, f2, y0] = p.equilibrium(x1, x2);
        let rest = Outputs { f1, f2, y: y0 };
        let nm = kernel.el[0].far_c.len();
        let nm2 = kernel.el[1].far_c.len();
        let st = IsolatorState {
            params: *p,
            settings: *s,
            t0,
            h,
            start_shape: [[1.0, 1.0], [1.0, 0.0], [1.0, 0.0]],
            f_first: 0.0,
            substeps,
            start_line: [x1, x2],
            start_slope: [0.0; 2],
            start_higher: [[0.0; 2]; 2],
            open_jumps: OpenJumps::None,
            ch: [p.c1 * powf(h, -p.alpha1), p.c2 * powf(h, -p.alpha2)],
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
            interval: None,
            last_input: None,
            kinks: [Kink::default(); MAX_KINKS],
            prev_jump: None,
            kinks_until: 0,
            mem: [ElementMemory::new(nm), ElementMemory::new(nm2)],
        };
        let iso = Isolator {
            st,
            kernel,
            steady: IntervalResponse::with_capacity(PREALLOCATED_LEVELS),
            own: IntervalResponse::with_capacity(PREALLOCATED_LEVELS),
            resp_kind: RespKind::None,
            late: LateLevel::default(),
        };
        let iso = Isolator { late: iso.late_level(), ..iso };
        // the same bound as every step's inputs: the initial forces stay far from overflow
        let lim = iso.input_limit();
        for (name, v) in [("x1", x1), ("x2", x2)] {
            if !(v.abs() <= lim) {
                return Err(Error::Input { name, value: v, allowed: "an initial displacement below the input limit (beyond, the forces would overflow)" });
            }
        }
        Ok(iso)
    }

    /// The largest input displacement [m] (value plus its continuation over a step) the
    /// stepper takes: the forces stay finite below it with a wide margin
    /// (`1e280 / (k1 + k2 + 10 sum_i c_i h^{-a_i} + m / h^2)`; physically irrelevant, it
    /// keeps a finite but absurd input from turning the state into inf/NaN).
    pub fn input_limit(&self) -> f64 {
        self.late.input_limit
    }

    /// The inputs the last step continued to (its input model there): at a grid node the
    /// pending level's, the values its outputs were solved with (at the node's time, within
    /// `snap_tolerance` of the current time), so a master that reads the outputs before
    /// setting new inputs gets them as they are; off the grid the model's value at the
    /// current time.
    pub fn inputs_now(&self) -> [f64; 2] {
        self.st.pending.as_ref().map_or(self.st.x_now, |p| p.x)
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
        let n = |k: &ElementKernel| k.far_c.iter().zip(k.far_d.iter()).filter(|(c, d)| !(**c == 0.0 && **d == 1.0)).count();
        [n(&self.kernel.el[0]), n(&self.kernel.el[1])]
    }
    /// The history a sequence `dv` of changes of `v` at levels 1..=dv.len() (the same for both
    /// elements) leaves in each element's memory, pushed as the scheme pushes `v`: what turns
    /// a probe's history into the exact one (`kink_tables.rs`).
    pub(super) fn memory_delta(&self, dv: &[f64]) -> [ElementMemory; 2] {
        let memory = self.st.settings.memory;
        [0, 1].map(|i| {
            let k = &self.kernel.el[i];
            let mut m = ElementMemory::new(k.far_c.len());
            for (j, &v) in dv.iter().enumerate() {
                m.push(k, memory, v, j as u64 + 1, k.simd);
            }
            m
        })
    }

    /// At the level KINK_TABLE_LEN after a kink: the state becomes the exact one for the
    /// kink's part of the input (`KinkTables::delta`), and the table stops.
    fn inject_kink(&mut self, kind: KinkKind, kink_level: u64, jumps: Jumps) {
        let Some(t) = &self.kernel.kinks else { return };
        let st = &mut self.st;
        for (part, j) in (0..PARTS).flat_map(|p| [(p, 0), (p, 1)]) {
            let s = jumps.of(part)[j];
            if s == 0.0 {
                continue;
            }
            let (rows, d) = t.delta(part, kind, j);
            let r = |i: usize| rows[i][j];
            st.y[0] += s * r(2).y;
            st.y[1] += s * r(1).y;
            st.f[0] += s * (r(2).f1 + r(2).f2);
            st.f[1] += s * (r(1).f1 + r(1).f2);
            for (o, r) in st.outs.iter_mut().zip(rows.iter().map(|r| r[j])) {
                o.f1 += s * r.f1;
                o.f2 += s * r.f2;
                o.y += s * r.y;
            }
            for (m, dm) in st.mem.iter_mut().zip(&d.mem) {
                for q in 0..RECENT {
                    let add = s * dm.ring[dm.head + q];
                    let i = (m.head + q) % RECENT;
                    m.ring[i] += add;
                    m.ring[i + RECENT] += add;
                }
                for (a, b) in m.modes.iter_mut().zip(dm.modes.iter()) {
                    *a += s * b;
                }
                for (a, b) in m.far.iter_mut().zip(&dm.far) {
                    *a += s * b;
                }
                m.v12[0] += s * dm.v12[0];
                m.v12[1] += s * dm.v12[1];
                let off = d.probe_level as usize;
                for (a, b) in m.all.iter_mut().skip(kink_level as usize).zip(dm.all.iter().skip(off)) {
                    *a += s * b;
                }
            }
        }
    }

    /// Outputs at the current time.
    pub fn outputs(&self) -> Outputs {
        self.corrected(self.st.cur, self.level_now(), None)
    }

    /// Position of the current time on the grid, in levels from t0.
    fn level_now(&self) -> f64 {
        let st = &self.st;
        if st.pending.is_some() {
            (st.n + 1) as f64
        } else if let Some((_, s)) = &st.between {
            st.n as f64 + s
        } else {
            st.n as f64
        }
    }

    /// `o` (the scheme's outputs at `level` levels from t0) plus the kink tables' corrections
    /// for the kink at t0 and the kinks since (`kink_tables.rs`).
    /// `open`: the higher derivatives after the open kink (or t0) from the master's sample at the
    /// current node (`open_jumps_now`), `None` for its provisional value.
    #[inline(always)]
    fn corrected(&self, o: Outputs, level: f64, open: Option<Higher>) -> Outputs {
        // past the table of t0 (level >= n >= its length) with no kink active: nothing to add
        if self.st.kinks_until == 0 && self.st.n >= KINK_TABLE_LEN as u64 {
            return o;
        }
        self.add_kink_tables(o, level, open)
    }

    /// [`Isolator::corrected`] where a table may be active.
    #[inline(never)]
    fn add_kink_tables(&self, mut o: Outputs, level: f64, open: Option<Higher>) -> Outputs {
        let st = &self.st;
        let Some(t) = &self.kernel.kinks else { return o };
        let start = level <= KINK_TABLE_LEN as f64;
        if !(start || st.kinks_until != 0) || t.h != st.h {
            return o;
        }
        let len = KINK_TABLE_LEN as u64;
        if start && st.n < len {
            let higher = match (st.open_jumps, open) {
                (OpenJumps::Start, Some(c)) => masked(st.start_slope, c, [[0.0; 2]; 2]),
                _ => st.start_higher,
            };
            t.at(KinkKind::Start, level, &Jumps { slope: st.start_slope, higher }, &mut o);
        }
        if st.kinks_until != 0 {
            for (slot, k) in st.kinks.iter().enumerate().filter(|(_, k)| k.level > 0 && st.n < k.level + len) {
                let higher = match (st.open_jumps, open) {
                    (OpenJumps::Kink(i), Some(c)) if i == slot => masked(k.slope, c, k.left),
                    _ => k.higher,
                };
                t.at(KinkKind::at_level(k.level), level - k.level as f64, &Jumps { slope: k.slope, higher }, &mut o);
            }
        }
        o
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
        self.corrected(self.outputs_with_raw(x), self.level_now(), self.open_jumps_now(x, [None; 2]))
    }

    /// [`Isolator::outputs_with`] with the master's slopes for the current time where it
    /// has given them (`None`: not known yet). At the end of a communication step of several
    /// internal levels a slope completes the step's input model (the Hermite term of
    /// `interval_response`, which the next step applies anyway), so the outputs are those the
    /// next step will commit; without it the last step's slope term is missing from them
    /// (measured: 5.6e-6 of the peak instead of 3.1e-8 at t >= 1 ms on the step-like input at
    /// alpha = 0.8, `tests/stepper_orders_and_kinks.rs`). Elsewhere, and for an input with a
    /// kink here, the same as `outputs_with(x)`.
    pub fn outputs_with_slopes(&self, x: [f64; 2], slopes: [Option<f64>; 2]) -> Outputs {
        let raw = match &self.st.pending {
            Some(p) if slopes.iter().any(Option::is_some) => {
                let g = self.slope_mismatch_now(x, slopes);
                if p.x == x && g == [0.0, 0.0] {
                    p.out
                } else {
                    self.pending_with(p, x, g).out
                }
            }
            _ => self.outputs_with_raw(x),
        };
        self.corrected(raw, self.level_now(), self.open_jumps_now(x, slopes))
    }

    /// The exact slope of [`Isolator::outputs_with_slopes`] in the values `x` (slopes and
    /// history fixed): [`Isolator::feedthrough`] plus, for each input whose slope is given at
    /// the end of a sub-stepped step, the slope term's own dependence on the value (the end
    /// slope of the step's model moves with `e`: `dg_j/dx_j = -q/H`).
    pub fn feedthrough_with_slopes(&self, x: [f64; 2], slopes: [Option<f64>; 2]) -> [[f64; 2]; 3] {
        let mut jac = self.scheme_feedthrough();
        self.add_open_correction_slope(&mut jac, x, slopes);
        if let (Some(_), Some(iv), Some(r)) = (&self.st.pending, &self.st.interval, self.resp()) {
            if slopes.iter().any(Option::is_some) {
                let g = self.slope_mismatch_now(x, slopes);
                let jl = (self.st.n - iv.n_start) as usize;
                let q = if iv.input.ddx == [0.0, 0.0] { 2.0 } else { 3.0 };
                let dg = -q / (self.st.t - iv.t_a);
                for j in 0..2 {
                    // an input whose g is zero here (no slope given, a kink, a ramp) has none
                    if g[j] != 0.0 {
                        jac[0][j] += dg * r.dfo[jl][0][2 + j];
                        jac[1][j] += dg * r.dfo[jl][1][2 + j];
                        jac[2][j] += dg * r.dy[jl][2 + j];
                    }
                }
            }
        }
        jac
    }

    /// The end-slope mismatch `g` of the pending step for the master's values `x` and slopes
    /// at the current time (zero for an input without a slope: not known yet); what
    /// `outputs_with_slopes`, `feedthrough_with_slopes` and `output_derivatives_with_slopes`
    /// apply.
    fn slope_mismatch_now(&self, x: [f64; 2], slopes: [Option<f64>; 2]) -> [f64; 2] {
        if slopes == [None; 2] || self.st.interval.is_none() || self.resp().is_none() {
            return [0.0; 2];
        }
        self.jumps_now(x, slopes).map_or([0.0; 2], |j| j.hermite_g(slopes.map(|d| d.is_some())))
    }

    /// [`Isolator::slope_jumps`] of the master's sample `x`, `slopes` (`None`: not given) at
    /// the current time, the node that ends the pending step.
    fn jumps_now(&self, x: [f64; 2], slopes: [Option<f64>; 2]) -> Option<SlopeJumps> {
        let sample = Input { x, dx: slopes.map(|d| d.unwrap_or(0.0)), ddx: [0.0; 2] };
        self.slope_jumps(self.st.t, &sample, self.st.n + 1)
    }

    /// [`Isolator::outputs_with`] of the scheme alone (no kink tables).
    fn outputs_with_raw(&self, x: [f64; 2]) -> Outputs {
        if let Some(p) = &self.st.pending {
            // the master's end slope is not known before its next step: g = 0 until then
            return if p.x == x { p.out } else { self.pending_with(p, x, [0.0; 2]).out };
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
        let mut jac = self.scheme_feedthrough();
        self.add_open_correction_slope(&mut jac, self.st.x_now, [None; 2]);
        jac
    }

    /// The kink tables' part of the feedthrough: right after a kink (or t0) the jumps of the
    /// higher derivatives are those of the input model of the step just done, which moves
    /// with the master's value at its end (`d x''/d e = 2/H^2`, and with the end slope
    /// `6/H^2`, `d x'''/d e = -12/H^3`; see `SlopeJumps::start_higher`).
    fn add_open_correction_slope(&self, jac: &mut [[f64; 2]; 3], x: [f64; 2], slopes: [Option<f64>; 2]) {
        let st = &self.st;
        let Some(t) = &self.kernel.kinks else { return };
        if st.open_jumps == OpenJumps::None || st.pending.is_none() || t.h != st.h {
            return;
        }
        let (kind, level, slope) = match st.open_jumps {
            OpenJumps::Start if st.n < KINK_TABLE_LEN as u64 => (KinkKind::Start, 0, st.start_slope),
            OpenJumps::Kink(i) => (KinkKind::at_level(st.kinks[i].level), st.kinks[i].level, st.kinks[i].slope),
            _ => return,
        };
        let Some(found) = self.jumps_now(x, slopes) else { return };
        let g_on = found.hermite_g(slopes.map(|d| d.is_some())).map(|g| g != 0.0);
        let ((per_e, g_e), per_g) = (found.model.per_e(), found.model.per_g());
        let m = st.n + 1 - level;
        for j in 0..2 {
            if slope[j] == 0.0 {
                continue;
            }
            for part in 1..PARTS {
                let p = part - 1;
                let d = per_e[p] + if g_on[j] { per_g[p] * g_e } else { 0.0 };
                let r = t.row(part, kind, m, j);
                jac[0][j] += d * r.f1;
                jac[1][j] += d * r.f2;
                jac[2][j] += d * r.y;
            }
        }
    }

    /// [`Isolator::feedthrough`] of the scheme alone (no kink tables).
    fn scheme_feedthrough(&self) -> [[f64; 2]; 3] {
        let level_slope = |l: &Level, j: usize| -> Outputs {
            let dy = l.dydx[j];
            let e = |i: usize| if i == j { 1.0 } else { 0.0 };
            Outputs { f1: l.kal[0] * dy - l.kx[0] * e(0), f2: l.kal[1] * dy - l.kx[1] * e(1), y: dy }
        };
        let mut jac = [[0.0; 2]; 3];
        for j in 0..2 {
            let col = if let (Some(_), Some(iv), Some(r)) = (&self.st.pending, &self.st.interval, self.resp()) {
                let jl = (self.st.n - iv.n_start) as usize;
                Outputs { f1: r.dfo[jl][0][j], f2: r.dfo[jl][1][j], y: r.dy[jl][j] }
            } else if let Some(p) = &self.st.pending {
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
        self.output_derivatives_with_slopes(x, [None; 2])
    }

    /// [`Isolator::output_derivatives_with`] with the master's slopes at the current time
    /// where given (see [`Isolator::outputs_with_slopes`]). At the end of a sub-stepped
    /// communication step the step's own levels before the last move with the master's value
    /// and slope too (their response to `e` and `g`): they enter the differences moved.
    pub fn output_derivatives_with_slopes(&self, x: [f64; 2], slopes: [Option<f64>; 2]) -> [Outputs; 2] {
        let st = &self.st;
        let d = [x[0] - st.x_now[0], x[1] - st.x_now[1]];
        // the sources (e, g) of the step that ends at the pending level, when it has several
        let moved = match (&st.pending, &st.interval, self.resp()) {
            (Some(p), Some(iv), Some(r)) => {
                let g = self.slope_mismatch_now(x, slopes);
                Some((iv.n_start, r, [x[0] - p.x[0], x[1] - p.x[1]], g))
            }
            _ => None,
        };
        let (next, u_rel) = match (&st.pending, &st.between) {
            (Some(p), _) => (Some(self.pending_with(p, x, moved.map_or([0.0; 2], |m| m.3)).out), 1.0),
            (None, Some((prov, s))) => (Some(self.resolve(prov, [prov.x[0] + d[0], prov.x[1] + d[1]]).out), *s),
            _ => (None, 0.0),
        };
        // nodes available: levels max(0, n-2)..=n (committed) and possibly n+1
        let open = self.open_jumps_now(x, slopes);
        let committed = (st.n.min(2) + 1) as usize;
        let mut pts: [Outputs; 4] = [Outputs::default(); 4];
        let mut m = 0;
        let first = (st.n + 1 - committed as u64) as f64;
        for q in &st.outs[3 - committed..] {
            let level = first as u64 + m as u64;
            let mut o = *q;
            if let Some((n_start, r, e, g)) = moved {
                if level > n_start {
                    let j = (level - n_start - 1) as usize;
                    o.f1 += comb_sources(&r.dfo[j][0], e, g);
                    o.f2 += comb_sources(&r.dfo[j][1], e, g);
                    o.y += comb_sources(&r.dy[j], e, g);
                }
            }
            pts[m] = self.corrected(o, first + m as f64, open);
            m += 1;
        }
        if let Some(nx) = next {
            pts[m] = self.corrected(nx, (st.n + 1) as f64, open);
            m += 1;
        }
        if m < 2 {
            return [Outputs::default(); 2];
        }
        // position of the current time on the node axis 0..m-1
        let u = if next.is_some() { (m - 2) as f64 + u_rel } else { (m - 1) as f64 };
        let h = st.h;
        let d = |g: fn(&Outputs) -> f64| {
            let mut v = [0.0; 4];
            for (vi, q) in v.iter_mut().zip(&pts[..m]) {
                *vi = g(q);
            }
            let (d1, d2) = lagrange_derivatives(&v[..m], u);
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
            .map(|m| 8 * (m.ring.capacity() + m.all.capacity() + m.all_w.capacity()) + m.modes.capacity_bytes())
            .sum();
        // tables shared with other instances count once per instance here (an upper bound)
        let ker: usize = self
            .kernel
            .el
            .iter()
            .map(|k| std::mem::size_of::<ElementKernel>() + 8 * (k.w.capacity() + 2 * k.corr.capacity()) + k.far_c.capacity_bytes() + k.far_d.capacity_bytes())
            .sum();
        std::mem::size_of::<Self>() + std::mem::size_of::<Kernel>() + mem + ker
    }

    /// Solves grid level n+1 with the inputs `x` at its time (does not change the state).
    #[inline(always)]
    fn solve_at<W: Width>(&self, w: W, x: [f64; 2]) -> Level {
        let st = &self.st;
        if st.n >= CORRECTION_LEN as u64 && st.n >= st.kinks_until {
            return self.solve_late_at(w, x);
        }
        let memory = st.settings.memory;
        let ctx = LevelContext {
            history: [st.mem[0].history(&self.kernel.el[0], memory, w), st.mem[1].history(&self.kernel.el[1], memory, w)],
            v12: [st.mem[0].v12, st.mem[1].v12],
            y: st.y,
            f: st.f,
            f_first: st.f_first,
            u0: st.u0,
            kink_known: [0.0; 2],
            kink_mass: 0.0,
            start_line: st.start_line,
        };
        if st.n < st.kinks_until {
            let ctx = self.with_kinks(st.n + 1, ctx);
            return self.solve_level(st.n + 1, x, &ctx);
        }
        self.solve_level(st.n + 1, x, &ctx)
    }

    /// The slope jumps of the master's sample `sample` at the node `t_b` of level `n` against
    /// the input model of the step that led there, and which of them are kinks (see
    /// [`Isolator::detect_kink`]); `None` off the grid, at t0 or without a step before.
    // inlined into the step compiled for the vector width (`advance_at`)
    #[inline(always)]
    fn slope_jumps(&self, t_b: f64, sample: &Input, n: u64) -> Option<SlopeJumps> {
        let (t_a, prev) = self.st.last_input.as_ref()?;
        let t_a = *t_a;
        let node = self.grid_time(n);
        if n == 0 || (t_b - node).abs() > snap_tolerance(self.st.h, t_b) {
            return None;
        }
        let hc = t_b - t_a;
        let inv_hc = 1.0 / hc;
        let q = if prev.ddx == [0.0, 0.0] { 2.0 } else { 3.0 };
        let model = StepModel { e: [0.0; 2], ddx: prev.ddx, q, inv_h: inv_hc };
        let mut out = SlopeJumps { jumps: [0.0; 2], kink: [0.0; 2], any: false, ramp: [false; 2], model };
        let prev_jump = self.st.prev_jump;
        for i in 0..2 {
            let taylor = prev.x[i] + hc * (prev.dx[i] + 0.5 * hc * prev.ddx[i]);
            let e = sample.x[i] - taylor;
            let left = prev.dx[i] + hc * prev.ddx[i] + q * e * inv_hc;
            let jump = sample.dx[i] - left;
            let change = (sample.dx[i] - prev.dx[i]).abs();
            out.jumps[i] = jump;
            out.model.e[i] = e;
            out.ramp[i] = e.abs() <= RAMP_REL * (sample.x[i].abs() + prev.x[i].abs() + (hc * prev.dx[i]).abs());
            // at the first node the jump before is the kink at t0 itself (handled by the
            // start-up weights): there a kink is a jump of at least half the slope
            let outlier = match prev_jump {
                Some(pj) => jump.abs() >= KINK_OUTLIER * pj[i].abs(),
                None => n == 1 && jump.abs() >= 0.5 * prev.dx[i].abs().max(sample.dx[i].abs()),
            };
            let sharp = jump.abs() >= KINK_SLOPE_FRACTION * prev.dx[i].abs().max(sample.dx[i].abs());
            if jump != 0.0
                && outlier
                && sharp
                && jump.abs() >= KINK_SLOPE_RATIO * change
                && jump.abs() * hc > KINK_MIN_REL * (sample.x[i].abs() + prev.x[i].abs() + f64::MIN_POSITIVE)
            {
                out.kink[i] = jump;
                out.any = true;
            }
        }
        Some(out)
    }

    /// The end-slope mismatch `g_i` of the pending interval (its input model's slope at the
    /// node against the master's slope, `found` by `slope_jumps`), for the inputs without a
    /// kink there and not declared linear over the step (`SlopeJumps::ramp`); zero when the
    /// last step was not an interval of several levels.
    // inlined into the step compiled for the vector width (`advance_at`)
    #[inline(always)]
    fn end_slope_mismatch(&self, found: &Option<SlopeJumps>) -> [f64; 2] {
        if self.st.interval.is_none() || self.resp().is_none() {
            return [0.0; 2];
        }
        found.as_ref().map_or([0.0; 2], |j| j.hermite_g([true; 2]))
    }

    /// The open higher jumps (see [`OpenJumps`]) from the master's sample at the end of the
    /// step that started at it (`found` by `slope_jumps` at that end; `None` off the grid,
    /// where it keeps its provisional value).
    #[inline]
    fn close_jumps(&mut self, found: &Option<SlopeJumps>) {
        if self.st.open_jumps == OpenJumps::None {
            return;
        }
        let open = std::mem::take(&mut self.st.open_jumps);
        let Some(j) = found else { return };
        let right = j.start_higher([true; 2]);
        match open {
            OpenJumps::None => {}
            OpenJumps::Start => self.st.start_higher = masked(self.st.start_slope, right, [[0.0; 2]; 2]),
            OpenJumps::Kink(slot) => {
                let k = &mut self.st.kinks[slot];
                k.higher = masked(k.slope, right, k.left);
            }
        }
    }

    /// The second and third derivatives after the open kink (or t0) if the master's sample at
    /// the current node were `x` with `slopes` (`None`: not given), for the outputs here;
    /// `None` when no jumps are open or the current time is not the node that ends its step.
    #[inline(always)]
    fn open_jumps_now(&self, x: [f64; 2], slopes: [Option<f64>; 2]) -> Option<Higher> {
        if self.st.open_jumps == OpenJumps::None || self.st.pending.is_none() {
            return None;
        }
        self.open_jumps_at(x, slopes)
    }

    /// [`Isolator::open_jumps_now`] when jumps are open.
    #[inline(never)]
    fn open_jumps_at(&self, x: [f64; 2], slopes: [Option<f64>; 2]) -> Option<Higher> {
        Some(self.jumps_now(x, slopes)?.start_higher(slopes.map(|d| d.is_some())))
    }

    /// Registers a kink at the current node when the master's slope for the step starting
    /// now differs from the slope its input model had on the way in (see [`Kink`]). The
    /// model over the last step `[t_a, t_b]` is the Taylor polynomial of the sample at t_a
    /// plus `e s^q` (`interval_response`), whose slope at t_b is `T'(t_b) + q e / H`. For a
    /// smooth input sampled with its derivative the jump is `O(H^2 x''')`, a small fraction
    /// of the change of the slope over the step; a kink makes it the whole change
    /// (KINK_SLOPE_RATIO between). A master that gives secant slopes (a table with a node at
    /// every point) has a jump of `x'' H` at every node, `omega H` of the slope for a sine:
    /// a kink there is a jump of at least KINK_SLOPE_FRACTION of the slope and KINK_OUTLIER
    /// times the jump at the node before.
    // inlined into the step compiled for the vector width (`advance_at`)
    #[inline(always)]
    fn detect_kink(&mut self, found: &Option<SlopeJumps>, ddx: [f64; 2]) {
        let Some(SlopeJumps { jumps, kink: slope, any, model, .. }) = *found else { return };
        self.st.prev_jump = Some(jumps);
        if any {
            let level = self.st.n;
            // slots whose corrections have decayed are free; else the oldest is replaced
            for k in self.st.kinks.iter_mut() {
                if k.level > 0 && level - k.level > CORRECTION_LEN as u64 {
                    *k = Kink::default();
                }
            }
            let slot = (0..MAX_KINKS).min_by_key(|&j| self.st.kinks[j].level).unwrap_or(0);
            // the higher jumps of the inputs with a kink: provisional (the master's second
            // derivative, 0 with order 1) until the next sample (`close_jumps`)
            let left = masked(slope, model.end(), [[0.0; 2]; 2]);
            let higher = masked(slope, [ddx, [0.0; 2]], left);
            self.st.kinks[slot] = Kink { level, slope, higher, left };
            self.st.open_jumps = OpenJumps::Kink(slot);
            self.st.kinks_until = level + CORRECTION_LEN as u64;
        } else if self.st.kinks_until != 0 && self.st.n > self.st.kinks_until {
            self.st.kinks = [Kink::default(); MAX_KINKS];
            self.st.kinks_until = 0;
        }
    }

    /// The kink corrections (see [`Kink`]) for level `level` added to the context.
    fn with_kinks(&self, level: u64, mut c: LevelContext) -> LevelContext {
        let st = &self.st;
        let p = &st.params;
        let h = st.h;
        for kink in st.kinks.iter().filter(|k| k.level > 0 && level > k.level) {
            let m = level - kink.level;
            for i in 0..2 {
                let el = &self.kernel.el[i];
                // v_i = y - x_i - u0: its slope jumps by -s_i
                // (a kink at level 1 ends with the starting weights, at level CORRECTION_LEN:
                // a ramp over the first step is the difference of the two, and ending them one
                // level apart would leave a one-point step of their truncation there)
                if m as usize <= CORRECTION_LEN && (kink.level > 1 || level as usize <= CORRECTION_LEN) {
                    c.kink_known[i] += st.ch[i] * (-kink.slope[i] * h) * el.kink_cq[m as usize - 1];
                }
                if kink.level == 1 && (level as usize) <= CORRECTION_LEN {
                    // a kink at level 1 puts `-s_i h` into v_2, which the starting weights
                    // (made for `t`, `t^2` from t0) would extend as if smooth: that part of
                    // their correction is taken back
                    c.kink_known[i] += st.ch[i] * el.corr[level as usize - 1][1] * kink.slope[i] * h;
                }
                if m <= START_LEN {
                    // m y'' gains s_i k_i (t - t_k) + s_i c_i (t - t_k)^{1-a}/Gamma(2-a); in
                    // units of h: c_i h^{1-a} = (c_i h^{-a}) h, and the table holds R_m/Gamma.
                    // The linear part's residual is nonzero only at m = 1 (Numerov is exact
                    // for a linear acceleration once its stencil is past the kink)
                    let lin = if m == 1 { numerov_residual(1, 1.0) } else { 0.0 };
                    c.kink_mass += kink.slope[i] * h * (spring(p, i) * lin + st.ch[i] * el.kink_numerov[m as usize - 1]);
                }
            }
        }
        c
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
    fn solve_level(&self, level: u64, x: [f64; 2], c: &LevelContext) -> Level {
        let st = &self.st;
        let p = &st.params;
        let mut slope = 0.0; // A
        let mut offset = 0.0; // B
        let mut w_unknown = [0.0; 2]; // W_i
        let mut known = [0.0; 2]; // E_i
        let mut w_curv = [0.0; 2]; // level 1: weight of the inputs' curvature term
        for i in 0..2 {
            let k = &self.kernel.el[i];
            let ch = st.ch[i];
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
        let hh = st.h * st.h;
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
    fn resolve(&self, l: &Level, x: [f64; 2]) -> Level {
        let d = [x[0] - l.x[0], x[1] - l.x[1]];
        let dy = l.dydx[0] * d[0] + l.dydx[1] * d[1];
        let y = l.y + dy;
        let u0 = self.st.u0;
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
    fn commit_at<W: Width>(&mut self, w: W, l: Level) {
        let level = self.st.n + 1;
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
        st.y = [l.y, st.y[0]];
        st.f = [l.out.f1 + l.out.f2, st.f[0]];
        st.outs = [st.outs[1], st.outs[2], l.out];
        st.n = level;
        if late {
            return;
        }
        if level == 1 {
            st.f_first = l.out.f1 + l.out.f2;
        }
        // the kinks whose tables end here hand over to the state
        let len = KINK_TABLE_LEN as u64;
        if (level == len || (self.st.kinks_until != 0 && level > len)) && self.kernel.kinks.as_ref().is_some_and(|t| t.h == self.st.h) {
            if level == len {
                self.inject_kink(KinkKind::Start, 0, Jumps { slope: self.st.start_slope, higher: self.st.start_higher });
            }
            for k in self.st.kinks {
                if k.level > 0 && k.level + len == level {
                    self.inject_kink(KinkKind::at_level(k.level), k.level, Jumps { slope: k.slope, higher: k.higher });
                }
            }
        }
    }

    /// The response of the levels of the communication interval just solved (levels
    /// `n_start+1 ..= n+1`, the last one pending) to the master's value and slope at its end.
    ///
    /// Input model: over `[t_a, t_b]` (`H = t_b - t_a`, `s = (t - t_a)/H`) the inputs are the
    /// Taylor polynomial `T(t)` of the sample at `t_a` (value, derivative, and second
    /// derivative when given) plus `e s^q` plus `g H (s^{q+1} - s^q)`, where
    /// `e = x(t_b) - T(t_b)` is the mismatch of the value at the end, `q` = 2 (order-1
    /// sample) or 3 (order 2), and `g = x'(t_b) - (T'(t_b) + q e / H)` the mismatch of the
    /// slope there (the second term has zero value at both ends and slope 1 at t_b). With
    /// order 1 this is the cubic Hermite polynomial through `x_a, x'_a, x_b, x'_b`, with
    /// order 2 the quartic through `x_a, x'_a, x''_a, x_b, x'_b`. The end value and slope are
    /// the master's own samples, so nothing accumulates; an input that is linear over the
    /// interval (a ramp, a kink at either end: there `g = 0`, see `end_slope_mismatch`) is
    /// represented exactly, and a smooth one to `O(H^{q+2})`, so sub-stepping loses nothing
    /// against one internal step per point. Sources (`SOURCES`): `e_1, e_2, g_1, g_2`.
    ///
    /// The provisional levels were solved with `e = g = 0`; `e` is applied when the master's
    /// value at t_b is known (the outputs at t_b, `pending_with`), `g` when its slope there is
    /// (the next step). The scheme is linear with the history
    /// before the interval fixed, so the change of the levels for an input change `dx_j` at
    /// the interval's nodes solves the same recurrences with zero history; for each level j
    /// is [`Isolator::solve_level`] itself (linear without a constant term) applied to the
    /// input change, with a context of the interval's own changes (history sums over them,
    /// their values at levels 1 and 2 and f at level 1 when the interval is the first one,
    /// the two-step state) and `u0 = 0`.
    /// Solved once per source for a unit mismatch: O(M^2) per interval of M levels. The interval is
    /// shorter than the exact recent window, so the far-history modes have not seen it.
    fn interval_response(&self, iv: &mut IntervalResponse, n_start: u64, m_lv: usize, t_a: f64, q: i32, key: (usize, i32, Option<u64>)) {
        let hc = self.grid_time(n_start + m_lv as u64) - t_a;
        // the buffers are reused: no allocation once they have their size
        iv.key = key;
        for v in [&mut iv.dy, &mut iv.df] {
            v.clear();
            v.resize(m_lv, [0.0; SOURCES]);
        }
        for v in [&mut iv.dv, &mut iv.dfo] {
            v.clear();
            v.resize(m_lv, [[0.0; SOURCES]; 2]);
        }
        iv.dmodes[0].clear();
        iv.dmodes[1].clear();
        for c in 0..SOURCES {
            for j in 0..m_lv {
                let level = n_start + 1 + j as u64;
                // on a node-aligned interval the position is exact (and so the response the
                // same bits wherever the interval lies)
                let s = if key.2.is_none() { (j + 1) as f64 / m_lv as f64 } else { (self.grid_time(level) - t_a) / hc };
                let mut dx = [0.0; 2];
                if c < 2 {
                    dx[c] = s.powi(q);
                } else {
                    // zero value at both ends, end slope 1
                    dx[c - 2] = hc * (s.powi(q + 1) - s.powi(q));
                }
                // the context of level j: changes of the interval's earlier levels, zero before
                let before = |back: usize| j >= back;
                let dv_at = |lv: u64, i: usize| if lv > n_start && lv < level { iv.dv[(lv - n_start - 1) as usize][i][c] } else { 0.0 };
                let mut ctx = LevelContext::default();
                for i in 0..2 {
                    // exact weights for every lag (the solve itself uses the far-history modes
                    // beyond RECENT: the same weights to ~5e-9)
                    let w = &self.kernel.el[i].w_long;
                    ctx.history[i] = (0..j).map(|l| w[j - l] * iv.dv[l][i][c]).sum();
                    ctx.v12[i] = [dv_at(1, i), dv_at(2, i)];
                }
                if before(1) {
                    ctx.y[0] = iv.dy[j - 1][c];
                    ctx.f[0] = iv.df[j - 1][c];
                }
                if before(2) {
                    ctx.y[1] = iv.dy[j - 2][c];
                    ctx.f[1] = iv.df[j - 2][c];
                }
                if n_start == 0 && level > 1 {
                    ctx.f_first = iv.df[0][c];
                }
                let d = self.solve_level(level, dx, &ctx);
                iv.dy[j][c] = d.y;
                iv.df[j][c] = d.out.f1 + d.out.f2;
                iv.dv[j][0][c] = d.v[0];
                iv.dv[j][1][c] = d.v[1];
                iv.dfo[j][0][c] = d.out.f1;
                iv.dfo[j][1][c] = d.out.f2;
            }
        }
        // levels l of the interval pushed out of the recent window by the end (the pushes of
        // levels up to n = n_start + M - 1 drop v_{n-L} and older) entered the modes
        // `N_k <- (1 - d_k) N_k + v`: `dN_k = sum_l dv_l (1 - d_k)^(n - L - l)`
        let n_end = n_start + m_lv as u64 - 1;
        if self.st.settings.memory == Memory::Compressed && n_end >= n_start + 1 + RECENT as u64 {
            for i in 0..2 {
                let k = &self.kernel.el[i];
                let mut dm = std::mem::take(&mut iv.dmodes[i]);
                dm.resize(k.far_d.len(), [0.0; SOURCES]);
                for (mi, d) in k.far_d.iter().enumerate() {
                    let r = 1.0 - d;
                    for c in 0..SOURCES {
                        let mut acc = 0.0;
                        // Horner from the oldest dropped level l = n_start+1 to the newest n_end - L
                        for lv in n_start + 1..=n_end - RECENT as u64 {
                            acc = acc * r + iv.dv[(lv - n_start - 1) as usize][i][c];
                        }
                        dm[mi][c] = acc;
                    }
                }
                iv.dmodes[i] = dm;
            }
        }
    }

    /// The response of the pending interval, if it has one.
    fn resp(&self) -> Option<&IntervalResponse> {
        match self.resp_kind {
            RespKind::None => None,
            RespKind::Steady => Some(&self.steady),
            RespKind::Own => Some(&self.own),
        }
    }

    /// The response for the interval `iv` (which ends at the pending level n+1): the shared
    /// steady one when the interval starts on a grid node after the start-up (levels > 2: no
    /// starting values inside, and its response depends on nothing but its length), else
    /// computed for it.
    fn response_for(&mut self, iv: &Interval) {
        let m_lv = (self.st.n + 1 - iv.n_start) as usize;
        let q = if iv.input.ddx == [0.0, 0.0] { 2 } else { 3 };
        let on_node = iv.t_a == self.grid_time(iv.n_start) || (iv.t_a - self.grid_time(iv.n_start)).abs() <= snap_tolerance(self.st.h, iv.t_a);
        let key = (m_lv, q, if iv.n_start >= 2 && on_node { None } else { Some(iv.n_start) });
        let t_a = if on_node { self.grid_time(iv.n_start) } else { iv.t_a };
        if key.2.is_none() {
            if self.steady.key != key || self.steady.dy.len() != m_lv {
                let mut buf = std::mem::take(&mut self.steady);
                self.interval_response(&mut buf, iv.n_start, m_lv, t_a, q, key);
                self.steady = buf;
            }
            self.resp_kind = RespKind::Steady;
        } else {
            let mut buf = std::mem::take(&mut self.own);
            self.interval_response(&mut buf, iv.n_start, m_lv, t_a, q, key);
            self.own = buf;
            self.resp_kind = RespKind::Own;
        }
    }

    /// The pending level with the master's value `x` at its time: through the interval's
    /// response when the interval holds several levels, else the level's own affine
    /// dependence on its inputs. Inlined: where only the outputs are used (fmi2GetReal after
    /// a step, `outputs_with_raw`) the rest of the level is not computed.
    // inlined into the step compiled for the vector width (`advance_at`)
    #[inline(always)]
    fn pending_with(&self, p: &Level, x: [f64; 2], g: [f64; 2]) -> Level {
        match (&self.st.interval, self.resp()) {
            (Some(iv), Some(iv_resp)) => {
                // the pending level holds the end value the provisional levels assumed
                let e = [x[0] - p.x[0], x[1] - p.x[1]];
                let j = (self.st.n - iv.n_start) as usize;
                let iv = iv_resp;
                let comb = |r: &[f64; SOURCES]| comb_sources(r, e, g);
                let dy = comb(&iv.dy[j]);
                let y = p.y + dy;
                Level {
                    x,
                    y,
                    v: [p.v[0] + comb(&iv.dv[j][0]), p.v[1] + comb(&iv.dv[j][1])],
                    out: Outputs { f1: p.out.f1 + comb(&iv.dfo[j][0]), f2: p.out.f2 + comb(&iv.dfo[j][1]), y },
                    dydx: p.dydx,
                    kal: p.kal,
                    kx: p.kx,
                }
            }
            _ => self.resolve(p, x),
        }
    }

    /// The committed levels of the interval with the master's end value `x` (the pending
    /// level is done by `pending_with`): ring of recent values, two-step state, outputs;
    /// `assumed` is the end value the provisional levels were solved with (the pending
    /// level's inputs).
    fn apply_interval(&mut self, x: [f64; 2], assumed: [f64; 2], g: [f64; 2]) {
        let kind = std::mem::replace(&mut self.resp_kind, RespKind::None);
        let Some(rec) = self.st.interval.take() else { return };
        let iv = match kind {
            RespKind::None => return,
            RespKind::Steady => &self.steady,
            RespKind::Own => &self.own,
        };
        let e = [x[0] - assumed[0], x[1] - assumed[1]];
        if e == [0.0, 0.0] && g == [0.0, 0.0] {
            return;
        }
        let n_start = rec.n_start;
        let comb = |r: &[f64; SOURCES]| comb_sources(r, e, g);
        let n = self.st.n;
        let idx = |level: u64| (level - n_start - 1) as usize;
        match self.st.settings.memory {
            Memory::Compressed => {
                // the levels still in the recent window, newest (age 0) first
                let first = (n_start + 1).max((n + 1).saturating_sub(RECENT as u64));
                if first <= n {
                    for (i, mem) in self.st.mem.iter_mut().enumerate() {
                        for (age, dv) in iv.dv[idx(first)..=idx(n)].iter().rev().enumerate() {
                            mem.add_recent(age, comb(&dv[i]));
                        }
                    }
                }
            }
            Memory::Full => {
                for lv in n_start + 1..=n {
                    for (i, mem) in self.st.mem.iter_mut().enumerate() {
                        mem.all[lv as usize - 1] += comb(&iv.dv[idx(lv)][i]);
                    }
                }
            }
        }
        for i in 0..2 {
            if !iv.dmodes[i].is_empty() {
                let mem = &mut self.st.mem[i];
                for (nk, d) in mem.modes.iter_mut().zip(&iv.dmodes[i]) {
                    *nk += comb(d);
                }
            }
        }
        for lv in 1..=2u64 {
            if lv > n_start && lv <= n {
                for i in 0..2 {
                    self.st.mem[i].v12[lv as usize - 1] += comb(&iv.dv[idx(lv)][i]);
                }
            }
        }
        if n_start == 0 && n >= 1 {
            self.st.f_first += comb(&iv.df[0]);
        }
        for back in 0..3u64 {
            if n > back + n_start {
                let j = idx(n - back);
                if back < 2 {
                    self.st.y[back as usize] += comb(&iv.dy[j]);
                    self.st.f[back as usize] += comb(&iv.df[j]);
                }
                let o = &mut self.st.outs[2 - back as usize];
                o.f1 += comb(&iv.dfo[j][0]);
                o.f2 += comb(&iv.dfo[j][1]);
                o.y += comb(&iv.dy[j]);
            }
        }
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
                    (k * s + fr * powf(s, 1.0 - a)) / (k + fr)
                };
                Outputs {
                    f1: r.f1 + (next.f1 - r.f1) * shape(p.k1, self.st.ch[0], p.alpha1),
                    f2: r.f2 + (next.f2 - r.f2) * shape(p.k2, self.st.ch[1], p.alpha2),
                    y: r.y + (next.y - r.y) * powf(s, 3.0 - p.alpha1.max(p.alpha2)),
                }
            }
            1 | 2 => {
                // F_i - F_i(t0) fitted by A t + B t^{1-a_i} (+ C t^2) through levels 1..n+1
                // (times in units of h), y by a polynomial through levels 0..n+1
                let n = self.st.n as usize;
                let p = &self.st.params;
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
    fn start_weight(&self, level: u64) -> f64 {
        let n = level as f64;
        let pw = |x: f64, e: f64| if x > 0.0 { powf(x, e) } else { 0.0 };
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

    /// The grid step for a first communication step `dt`. The base step is
    /// `hb = max_step / substeps` ([`Settings::internal_step`]). A first step that is a
    /// multiple of `hb` up to rounding ([`snap_tolerance`]) keeps `h = hb`, so the grid does
    /// not depend on how the master rounds its first point; otherwise the largest `h = dt / k
    /// <= hb` (k integer) that is at least `hb / 2`, so a master with a constant step that is
    /// not a multiple of `hb` still has every point on the grid; otherwise `hb`.
    fn first_grid_step(&self, dt: f64) -> f64 {
        // max_step / substeps (cached: no allocation in the stepping loop)
        let hb = self.st.settings.max_step / self.st.substeps as f64;
        let k = (dt / hb).round();
        if k >= 1.0 && (dt - k * hb).abs() <= snap_tolerance(hb, self.st.t0 + dt) {
            return hb;
        }
        let h = dt / (dt / hb).ceil().max(1.0);
        if h >= 0.5 * hb && h <= hb {
            h
        } else {
            hb
        }
    }

    /// The internal grid step h.
    pub fn grid_step(&self) -> f64 {
        self.st.h
    }

    /// Internal steps per max_step (`Settings::substeps`).
    pub fn substeps(&self) -> u64 {
        self.st.substeps
    }

    fn set_grid(&mut self, h: f64) {
        let p = &self.st.params;
        self.st.h = h;
        self.st.ch = [p.c1 * powf(h, -p.alpha1), p.c2 * powf(h, -p.alpha2)];
        self.late = self.late_level();
    }

    /// The coefficients of [`LateLevel`] for the current grid: `solve_level`'s for a level
    /// past the start-up, with no kink correction.
    fn late_level(&self) -> LateLevel {
        let st = &self.st;
        let p = &st.params;
        let k = [spring(p, 0), spring(p, 1)];
        let w_unknown = [st.ch[0] * self.kernel.el[0].w[0], st.ch[1] * self.kernel.el[1].w[0]];
        let slope = k[0] + w_unknown[0] + k[1] + w_unknown[1];
        let h2 = st.h * st.h / 12.0;
        let den = p.m + h2 * slope;
        let kal = [p.k1 + w_unknown[0], p.k2 + w_unknown[1]];
        LateLevel {
            k,
            w_unknown,
            h2,
            inv_den: 1.0 / den,
            dydx: [h2 * kal[0] / den, h2 * kal[1] / den],
            kal,
            input_limit: 1e280 / (1.0 + p.k1 + p.k2 + 10.0 * (st.ch[0] + st.ch[1]) + p.m / (st.h * st.h)),
            inv_h: 1.0 / st.h,
        }
    }

    /// The next level is late (see [`LateLevel`]), and so is every level after it until the
    /// next kink (kinks are registered only at the start of a communication step), with the
    /// compressed memory.
    #[inline]
    fn is_late(&self) -> bool {
        let st = &self.st;
        st.n >= CORRECTION_LEN as u64 && st.n >= st.kinks_until && st.settings.memory == Memory::Compressed
    }

    /// Solves and commits the late levels `n+1 ..= last` with the inputs `xin(t)` at their
    /// times: [`Isolator::solve_late_at`] and [`Isolator::commit_at`] with what a late level does
    /// not need left out (no starting values, no kink table ends there: every kink is older
    /// than CORRECTION_LEN levels), the two-step state in registers.
    #[inline(always)]
    fn advance_late_at<W: Width>(&mut self, w: W, last: u64, xin: &impl Fn(f64) -> [f64; 2]) {
        debug_assert!(self.is_late());
        let (t0, h) = (self.st.t0, self.st.h);
        let c = self.late;
        let m = self.st.params.m;
        let u0 = self.st.u0;
        let ch = self.st.ch;
        let (mut y, mut f) = (self.st.y, self.st.f);
        let mut outs = self.st.outs;
        let [k0, k1] = &self.kernel.el;
        let (k0, k1) = (&**k0, &**k1);
        let [m0, m1] = &mut self.st.mem;
        let mut n = self.st.n;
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
        (st.y, st.f, st.outs, st.n) = (y, f, outs, n);
    }

    /// [`Isolator::solve_level`] for the next level when it is late (see [`LateLevel`]):
    /// the same equations with the level's constant coefficients.
    #[inline(always)]
    fn solve_late_at<W: Width>(&self, w: W, x: [f64; 2]) -> Level {
        let st = &self.st;
        let c = &self.late;
        let el = &self.kernel.el;
        let memory = st.settings.memory;
        let known = [st.ch[0] * st.mem[0].history(&el[0], memory, w), st.ch[1] * st.mem[1].history(&el[1], memory, w)];
        let (y, v, force) = c.solve(x, known, st.y, st.f, st.u0, st.params.m);
        Level { x, y, v, out: Outputs { f1: force[0], f2: force[1], y }, dydx: c.dydx, kal: c.kal, kx: c.kal }
    }

    /// [`Isolator::advance`]'s refusal of a run past the design horizon (out of line).
    #[cold]
    #[inline(never)]
    fn past_horizon(&self, dt: f64, t_end: f64, n_end: f64) -> Error {
        let q = self.st.substeps as f64;
        Error::Step {
            dt,
            reason: format!(
                "the run to t = {t_end:e} s would pass the design horizon of the compressed memory ({:e} steps of max_step, up to t = {:e} s); a horizon of at least {:e} steps ({:e} s) is needed",
                self.st.settings.horizon_steps,
                self.st.t0 + self.st.settings.horizon_steps * self.st.settings.max_step,
                ((n_end + 1.0) / q).ceil(),
                t_end - self.st.t0
            ),
        }
    }

    /// The first step's set-up: the grid (step `h`) and the start-up state from the first
    /// sample (out of line: once per run).
    #[cold]
    #[inline(never)]
    fn start_grid(&mut self, h: f64, input: &Input) {
        self.set_grid(h);
        self.st.start_shape = self.start_shape(input.dx);
        self.st.start_line = [input.x[0] + input.dx[0] * h, input.x[1] + input.dx[1] * h];
        self.st.start_slope = input.dx;
        self.st.start_higher = masked(input.dx, [input.ddx, [0.0; 2]], [[0.0; 2]; 2]);
    }

    /// Time of grid level n.
    fn grid_time(&self, n: u64) -> f64 {
        self.st.t0 + n as f64 * self.st.h
    }

    /// Integrates exactly to `time() + dt` with the inputs of [`Input`] over the step (held
    /// inputs: `dx = ddx = 0`). Internal steps are the grid steps h (module doc); a final
    /// point between grid nodes gets dense output.
    ///
    /// The time is `time() + dt` in floating point, so a long run of `step` calls carries the
    /// rounding of the sum; masters that know their communication points should call
    /// [`Isolator::step_to`] (points within [`snap_tolerance`] of a node are on it).
    pub fn step(&mut self, dt: f64, input: &Input) -> Result<Outputs, Error> {
        self.step_to(self.st.t + dt, input)
    }

    /// Integrates exactly to the absolute time `t_end` (> time()), as [`Isolator::step`]; a
    /// master that computes its communication points as `t0 + k H` passes them here so no
    /// rounding accumulates in the time either.
    pub fn step_to(&mut self, t_end: f64, input: &Input) -> Result<Outputs, Error> {
        self.advance(t_end, input)?;
        Ok(self.outputs())
    }

    /// [`Isolator::step_to`] without computing the outputs at `t_end` (for callers that read
    /// them later with the master's values at the point, as the FMU does).
    pub fn advance_to(&mut self, t_end: f64, input: &Input) -> Result<(), Error> {
        self.advance(t_end, input)
    }

    /// The step of [`Isolator::step_to`] and [`Isolator::advance_to`], at the CPU's vector
    /// width ([`Advance`]: one call per step into the width's entry point of `lanes::run`,
    /// which as a target-feature function is not inlined into its callers).
    #[inline(always)]
    fn advance(&mut self, t_end: f64, input: &Input) -> Result<(), Error> {
        run(self.kernel.el[0].simd, Advance { iso: self, t_end, input })
    }

    /// [`Isolator::advance`] compiled for the vector width `w`.
    #[inline(always)]
    fn advance_at<W: Width>(&mut self, w: W, t_end: f64, input: &Input) -> Result<(), Error> {
        let t_start = self.st.t;
        let dt = t_end - t_start;
        if !(dt.is_finite() && dt > 0.0) {
            return Err(bad_step_size(dt));
        }
        let first = self.st.n == 0 && self.st.pending.is_none() && t_start == self.st.t0;
        let h = if first { self.first_grid_step(dt) } else { self.st.h };
        let lim = self.input_limit();
        // the inputs are continued up to the grid node after t_end (a provisional level between
        // nodes, the first step's line x + x' h when it is shorter than the grid step)
        let span = dt + h;
        let reach = |i: usize| (input.x[i].abs() + span * (input.dx[i].abs() + 0.5 * span * input.ddx[i].abs())) <= lim;
        if !(reach(0) && reach(1)) {
            return Err(inputs_out_of_reach(dt, input, lim));
        }
        // every check before any change of the state: a rejected step leaves it as it was
        let tol = snap_tolerance(h, t_end);
        // the grid node at or before t_end + tol: a multiply by 1/h and a floor, not a division
        // and two integer conversions, since the inputs of the level solved there wait for it;
        // a product (or quotient) rounded up to the next integer would put the node an ulp past
        // t_end + tol, so that case steps back (a branch out of line, not a select on the path)
        let inv_h = if first { 1.0 / h } else { self.late.inv_h };
        let mut n_end = ((t_end - self.st.t0 + tol) * inv_h).floor();
        if self.st.t0 + n_end * h > t_end + tol {
            n_end = node_before(n_end);
        }
        let q = self.st.substeps as f64;
        if !(n_end + 1.0 <= self.st.settings.horizon_steps * q) {
            return Err(self.past_horizon(dt, t_end, n_end));
        }
        // the node's time from the float (an integer: grid_time's value without converting back)
        let node_end = self.st.t0 + n_end * h;
        let n_end = n_end as u64;
        if first {
            self.start_grid(h, input);
        }
        let n_start = self.st.n + self.st.pending.is_some() as u64;
        // the master's slope now against the input model's at this node (n_start is the node's
        // level): kinks, and the end slope of the interval that led here
        let found = self.slope_jumps(t_start, input, n_start);
        if let Some(p) = self.st.pending.take() {
            // the master's value at this grid node is the input sample of its level (and the
            // end value of the interval that led to it)
            // the master's slope now against the end slope of the interval's input model: the
            // model becomes the Hermite polynomial through both samples, except for an input
            // with a kink here (its slope change starts the kink correction instead)
            let g = self.end_slope_mismatch(&found);
            let lvl = if p.x == input.x && g == [0.0, 0.0] { p } else { self.pending_with(&p, input.x, g) };
            if self.st.interval.is_some() {
                self.apply_interval(input.x, p.x, g);
            }
            self.commit_at(w, lvl);
        }
        self.st.interval = None;
        self.resp_kind = RespKind::None;
        self.close_jumps(&found);
        self.detect_kink(&found, input.ddx);
        if first {
            self.st.open_jumps = OpenJumps::Start;
        }
        self.st.last_input = Some((t_start, *input));
        let xin = |t: f64| {
            let tau = t - t_start;
            [
                input.x[0] + tau * (input.dx[0] + 0.5 * tau * input.ddx[0]),
                input.x[1] + tau * (input.dx[1] + 0.5 * tau * input.ddx[1]),
            ]
        };
        let on_grid = t_end - node_end <= tol;
        let last_commit = if on_grid && n_end > self.st.n { n_end - 1 } else { n_end };
        while self.st.n < last_commit {
            if self.is_late() {
                // the run of late levels: solve and commit without the start-up, kink and
                // memory-mode branches (`advance_late_at`)
                self.advance_late_at(w, last_commit, &xin);
                break;
            }
            let lvl = self.solve_at(w, xin(self.grid_time(self.st.n + 1)));
            self.commit_at(w, lvl);
        }
        self.st.between = None;
        self.st.cur = if on_grid && n_end > self.st.n {
            let Level { x, y, v, out, dydx, kal, kx } = self.solve_at(w, xin(node_end));
            // field by field (every field: the pattern above is exhaustive): moved whole, the
            // level was copied through the stack with 64-byte loads of narrower stores (a failed
            // store forwarding, ~6% of a step)
            let p = self.st.pending.get_or_insert_with(Level::default);
            (p.x, p.y, p.v, p.out, p.dydx, p.kal, p.kx) = (x, y, v, out, dydx, kal, kx);
            out
        } else if on_grid {
            self.st.outs[2]
        } else {
            let prov = self.solve_at(w, xin(self.grid_time(self.st.n + 1)));
            let s = (t_end - self.grid_time(self.st.n)) / h;
            self.st.between = Some((prov, s));
            self.dense_output(prov.out, s)
        };
        let levels = self.st.n + self.st.pending.is_some() as u64 - n_start;
        if self.st.pending.is_some() && levels >= 2 && levels as usize <= MAX_CORRECTED_LEVELS {
            let iv = Interval { n_start, t_a: t_start, input: *input };
            self.response_for(&iv);
            self.st.interval = Some(iv);
        }
        self.st.t = t_end;
        self.st.x_now = xin(t_end);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use crate::elementary::{cos, sin};
    use super::*;

    /// The compressed history against the full sum with the same exact weights over 1e6
    /// steps; the full sum is evaluated at 60 sampled levels (O(n) each).
    #[test]
    fn compressed_history_matches_full_sum_over_1e6_steps() {
        for &a in &[0.15, 0.3, 0.075] {
            let k = ElementKernel::new(a, 1e9);
            let mut mem = ElementMemory::new(k.far_c.len());
            let n_total = 1_000_000usize;
            let w = crate::stepper::weights::weights(a, bdf_order(a), n_total);
            let sig = |n: usize| {
                let t = n as f64 * 1e-5;
                (1.0 - exp(-t / 2e-3)) + 0.3 * sin(2.0 * std::f64::consts::PI * 550.0 * t) + 0.1 * sin(t / 3.0)
            };
            let v: Vec<f64> = (0..=n_total).map(sig).collect();
            let mut worst: f64 = 0.0;
            let mut scale: f64 = 0.0;
            let mut next_check = 100usize;
            for n in 1..=n_total {
                // level n: history from v_1..v_{n-1} (v_0 = 0)
                if n == next_check || n == n_total {
                    let comp = mem.history(&k, Memory::Compressed, k.simd) + w[0] * v[n];
                    let full: f64 = (0..n).map(|j| w[j] * v[n - j]).sum::<f64>();
                    worst = worst.max((comp - full).abs());
                    scale = scale.max(full.abs());
                    next_check = (next_check as f64 * 1.17) as usize;
                }
                mem.push(&k, Memory::Compressed, v[n], n as u64, k.simd);
            }
            println!("a = {a}: compressed vs full convolution over {n_total} steps: {:.3e} relative", worst / scale);
            // measured 1.1e-11 .. 3.6e-11 (a = 0.075 .. 0.3)
            assert!(worst / scale <= 1.2e-10, "a = {a}: {:e}", worst / scale);
        }
    }

    /// The reported feedthrough is the slope of `outputs_with`, on a grid node, between
    /// nodes and at the start time; central differences of an affine map agree to rounding.
    #[test]
    fn feedthrough_is_the_slope_of_outputs_with() {
        let p = Params::default();
        let mut iso = Isolator::new(&p, &Settings::default(), 0.0, 0.0, 0.0).unwrap();
        let w = 2.0 * std::f64::consts::PI * 550.0;
        let inp = |t: f64| Input { x: [2e-4 * sin(w * t), 1e-4 * sin(0.3 * w * t)], dx: [2e-4 * w * cos(w * t), 0.3e-4 * w * cos(0.3 * w * t)], ..Input::default() };
        let check = |iso: &Isolator, what: &str| {
            let jac = iso.feedthrough();
            let x = iso.st.x_now;
            for j in 0..2 {
                let dlt = 1e-6;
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

    /// Right after a kink (t0, and one in the middle of the run) the kink tables' correction
    /// moves with the master's value (the higher derivatives of the step's input model): the
    /// Jacobian includes that, with and without the slope at the point.
    #[test]
    fn feedthrough_right_after_kinks_is_the_slope_of_the_outputs() {
        let p = Params { alpha1: 0.65, alpha2: 0.65, ..Params::default() };
        let mut iso = Isolator::new(&p, &Settings::default(), 0.0, 0.0, 0.0).unwrap();
        let h = 1e-5;
        let tk = 50.0 * h;
        let part = |t: f64, a: f64, tc: f64| if t >= 0.0 { (a * (1.0 - exp(-t / tc)), a / tc * exp(-t / tc)) } else { (0.0, 0.0) };
        let x = |t: f64| part(t, 1e-3, 1e-3).0 + part(t - tk, 5e-4, 1e-3).0;
        let dx = |t: f64| part(t, 1e-3, 1e-3).1 + part(t - tk, 5e-4, 1e-3).1;
        let fd = |f: &dyn Fn([f64; 2]) -> Outputs, x0: [f64; 2], j: usize| {
            let dlt = 1e-9;
            let (mut xp, mut xm) = (x0, x0);
            xp[j] += dlt;
            xm[j] -= dlt;
            let (a, b) = (f(xp), f(xm));
            [(a.f1 - b.f1) / (2.0 * dlt), (a.f2 - b.f2) / (2.0 * dlt), (a.y - b.y) / (2.0 * dlt)]
        };
        let mut checked = 0;
        for n in 1..=52u64 {
            let t = (n - 1) as f64 * h;
            iso.step_to(n as f64 * h, &Input { x: [x(t), 0.0], dx: [dx(t), 0.0], ..Input::default() }).unwrap();
            if n != 1 && n != 51 {
                continue;
            }
            let xb = [x(n as f64 * h), 0.0];
            let sl = [Some(dx(n as f64 * h)), Some(0.0)];
            type Case<'a> = (&'a str, [[f64; 2]; 3], Box<dyn Fn([f64; 2]) -> Outputs + 'a>, [f64; 2]);
            let cases: [Case; 2] = [
                ("value only", iso.feedthrough(), Box::new(|xx| iso.outputs_with(xx)), iso.st.x_now),
                ("value and slope", iso.feedthrough_with_slopes(xb, sl), Box::new(|xx| iso.outputs_with_slopes(xx, sl)), xb),
            ];
            let raw = iso.scheme_feedthrough();
            for (what, jac, f, x0) in &cases {
                let d = fd(f.as_ref(), *x0, 0);
                for r in 0..3 {
                    let rel = (d[r] - jac[r][0]).abs() / jac[r][0].abs().max(1e-300);
                    assert!(rel <= 1e-6, "n = {n}, {what}: J[{r}][0] = {:e}, finite difference {:e} ({rel:e})", jac[r][0], d[r]);
                }
                // the tables' part is there (the scheme's alone is off by more)
                assert!((raw[0][0] - jac[0][0]).abs() > 1e-5 * jac[0][0].abs(), "n = {n}, {what}: {:e} {:e}", raw[0][0], jac[0][0]);
                checked += 1;
            }
        }
        assert_eq!(checked, 4);
    }

    /// `output_derivatives` against central differences in time of the outputs of a run at
    /// a 100x finer communication step (550 Hz sine on x1).
    #[test]
    fn output_derivatives_match_differences_in_time() {
        let p = Params::default();
        let w = 2.0 * std::f64::consts::PI * 550.0;
        let inp = |t: f64| Input { x: [2e-4 * sin(w * t), 0.0], dx: [2e-4 * w * cos(w * t), 0.0], ..Input::default() };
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
