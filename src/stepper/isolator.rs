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

use super::lanes::{run, AtWidth, Width};
use crate::elementary::powf;
use crate::error::Error;
use crate::params::Params;
use crate::tolerances::{GRID_SNAP, GRID_SNAP_MAX, GRID_SNAP_TIME_REL};
use serde::{Deserialize, Serialize};
use std::sync::Arc;
use super::settings::*;
use super::kernel::*;
use super::memory::*;
use super::level::*;
use super::interval::*;
use super::kinks::*;
use super::state::*;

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

/// [`Isolator::advance`] at the CPU's vector width (`lanes::run`): the whole step, from its
/// checks to the pending level, is compiled for the width, so the dot products and mode
/// updates of its levels inline into it and the scalar code gets the width's instructions
/// too (one dispatch per call instead of one per sum).
struct Advance<'a> {
    pub(super) iso: &'a mut Isolator,
    pub(super) t_end: f64,
    pub(super) input: &'a Input,
}

impl AtWidth for Advance<'_> {
    type Out = Result<(), Error>;
    #[inline(always)]
    fn at<W: Width>(self, w: W) -> Result<(), Error> {
        self.iso.advance_at(w, self.t_end, self.input)
    }
}

/// The stepper: parameters, settings and state of one bushing. A plain value: `Clone`,
/// serde (`IsolatorState` plus tables rebuilt on load), deterministic.
#[derive(Debug, Serialize, Deserialize)]
#[serde(try_from = "IsolatorState", into = "IsolatorState")]
pub struct Isolator {
    pub(super) st: IsolatorState,
    pub(super) kernel: Arc<Kernel>,
    /// the response of intervals after the start-up, which depends only on their length:
    /// computed once per length, used by every such interval
    pub(super) steady: IntervalResponse,
    /// the response of an interval that is not steady (the first ones, off-node starts)
    pub(super) own: IntervalResponse,
    /// which of the two belongs to `st.input.interval` (rebuilt from it on restore); the buffers
    /// are reused, so no interval allocates once they have their size
    pub(super) resp_kind: RespKind,
    /// the level coefficients after the start-up (from parameters and grid)
    pub(super) late: LateLevel,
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
    pub(super) fn build(p: &Params, s: &Settings, t0: f64, x1: f64, x2: f64, with_kink_tables: bool) -> Result<Isolator, Error> {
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
            grid: Grid { t0, h, ch: [p.c1 * powf(h, -p.alpha1), p.c2 * powf(h, -p.alpha2)], substeps },
            start: StartUp { shape: [[1.0, 1.0], [1.0, 0.0], [1.0, 0.0]], f_first: 0.0, line: [x1, x2] },
            committed: Committed { n: 0, u0: [y0 - x1, y0 - x2], y: [y0, y0], f: [0.0, 0.0], outs: [rest; 3] },
            now: Now { t: t0, x: [x1, x2], out: rest, pending: None, between: None },
            input: InputModel { interval: None, last: None },
            kinks: KinkRegistry {
                start_slope: [0.0; 2],
                start_higher: [[0.0; 2]; 2],
                open: OpenJumps::None,
                slots: [Kink::default(); MAX_KINKS],
                prev_jump: None,
                until: 0,
            },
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
        self.st.now.pending.as_ref().map_or(self.st.now.x, |p| p.x)
    }

    /// Current time [s].
    pub fn time(&self) -> f64 {
        self.st.now.t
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
        self.st.committed.n + self.st.now.pending.is_some() as u64
    }

    /// Number of far-history modes per element (without the padding to whole vector lanes).
    pub fn modes(&self) -> [usize; 2] {
        let n = |k: &ElementKernel| k.far_c.iter().zip(k.far_d.iter()).filter(|(c, d)| !(**c == 0.0 && **d == 1.0)).count();
        [n(&self.kernel.el[0]), n(&self.kernel.el[1])]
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

    /// The internal grid step h.
    pub fn grid_step(&self) -> f64 {
        self.st.grid.h
    }

    /// Internal steps per max_step (`Settings::substeps`).
    pub fn substeps(&self) -> u64 {
        self.st.grid.substeps
    }

    pub(super) fn set_grid(&mut self, h: f64) {
        let p = &self.st.params;
        self.st.grid.h = h;
        self.st.grid.ch = [p.c1 * powf(h, -p.alpha1), p.c2 * powf(h, -p.alpha2)];
        self.late = self.late_level();
    }

    /// [`Isolator::advance`]'s refusal of a run past the design horizon (out of line).
    #[cold]
    #[inline(never)]
    fn past_horizon(&self, dt: f64, t_end: f64, n_end: f64) -> Error {
        let q = self.st.grid.substeps as f64;
        Error::Step {
            dt,
            reason: format!(
                "the run to t = {t_end:e} s would pass the design horizon of the compressed memory ({:e} steps of max_step, up to t = {:e} s); a horizon of at least {:e} steps ({:e} s) is needed",
                self.st.settings.horizon_steps,
                self.st.grid.t0 + self.st.settings.horizon_steps * self.st.settings.max_step,
                ((n_end + 1.0) / q).ceil(),
                t_end - self.st.grid.t0
            ),
        }
    }

    /// Time of grid level n.
    pub(super) fn grid_time(&self, n: u64) -> f64 {
        self.st.grid.t0 + n as f64 * self.st.grid.h
    }

    /// Integrates exactly to `time() + dt` with the inputs of [`Input`] over the step (held
    /// inputs: `dx = ddx = 0`). Internal steps are the grid steps h (module doc); a final
    /// point between grid nodes gets dense output.
    ///
    /// The time is `time() + dt` in floating point, so a long run of `step` calls carries the
    /// rounding of the sum; masters that know their communication points should call
    /// [`Isolator::step_to`] (points within [`snap_tolerance`] of a node are on it).
    pub fn step(&mut self, dt: f64, input: &Input) -> Result<Outputs, Error> {
        self.step_to(self.st.now.t + dt, input)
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
        let t_start = self.st.now.t;
        let dt = t_end - t_start;
        if !(dt.is_finite() && dt > 0.0) {
            return Err(bad_step_size(dt));
        }
        let first = self.st.committed.n == 0 && self.st.now.pending.is_none() && t_start == self.st.grid.t0;
        let h = if first { self.first_grid_step(dt) } else { self.st.grid.h };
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
        let mut n_end = ((t_end - self.st.grid.t0 + tol) * inv_h).floor();
        if self.st.grid.t0 + n_end * h > t_end + tol {
            n_end = node_before(n_end);
        }
        let q = self.st.grid.substeps as f64;
        if !(n_end + 1.0 <= self.st.settings.horizon_steps * q) {
            return Err(self.past_horizon(dt, t_end, n_end));
        }
        // the node's time from the float (an integer: grid_time's value without converting back)
        let node_end = self.st.grid.t0 + n_end * h;
        let n_end = n_end as u64;
        if first {
            self.start_grid(h, input);
        }
        let n_start = self.st.committed.n + self.st.now.pending.is_some() as u64;
        // the master's slope now against the input model's at this node (n_start is the node's
        // level): kinks, and the end slope of the interval that led here
        let found = self.slope_jumps(t_start, input, n_start);
        if let Some(p) = self.st.now.pending.take() {
            // the master's value at this grid node is the input sample of its level (and the
            // end value of the interval that led to it)
            // the master's slope now against the end slope of the interval's input model: the
            // model becomes the Hermite polynomial through both samples, except for an input
            // with a kink here (its slope change starts the kink correction instead)
            let g = self.end_slope_mismatch(&found);
            let lvl = if p.x == input.x && g == [0.0, 0.0] { p } else { self.pending_with(&p, input.x, g) };
            if self.st.input.interval.is_some() {
                self.apply_interval(input.x, p.x, g);
            }
            self.commit_at(w, lvl);
        }
        self.st.input.interval = None;
        self.resp_kind = RespKind::None;
        self.close_jumps(&found);
        self.detect_kink(&found, input.ddx);
        if first {
            self.st.kinks.open = OpenJumps::Start;
        }
        self.st.input.last = Some((t_start, *input));
        let xin = |t: f64| {
            let tau = t - t_start;
            [
                input.x[0] + tau * (input.dx[0] + 0.5 * tau * input.ddx[0]),
                input.x[1] + tau * (input.dx[1] + 0.5 * tau * input.ddx[1]),
            ]
        };
        let on_grid = t_end - node_end <= tol;
        let last_commit = if on_grid && n_end > self.st.committed.n { n_end - 1 } else { n_end };
        while self.st.committed.n < last_commit {
            if self.is_late() {
                // the run of late levels: solve and commit without the start-up, kink and
                // memory-mode branches (`advance_late_at`)
                self.advance_late_at(w, last_commit, &xin);
                break;
            }
            let lvl = self.solve_at(w, xin(self.grid_time(self.st.committed.n + 1)));
            self.commit_at(w, lvl);
        }
        self.st.now.between = None;
        self.st.now.out = if on_grid && n_end > self.st.committed.n {
            let Level { x, y, v, out, dydx, kal, kx } = self.solve_at(w, xin(node_end));
            // field by field (every field: the pattern above is exhaustive): moved whole, the
            // level was copied through the stack with 64-byte loads of narrower stores (a failed
            // store forwarding, ~6% of a step)
            let p = self.st.now.pending.get_or_insert_with(Level::default);
            (p.x, p.y, p.v, p.out, p.dydx, p.kal, p.kx) = (x, y, v, out, dydx, kal, kx);
            out
        } else if on_grid {
            self.st.committed.outs[2]
        } else {
            let prov = self.solve_at(w, xin(self.grid_time(self.st.committed.n + 1)));
            let s = (t_end - self.grid_time(self.st.committed.n)) / h;
            self.st.now.between = Some((prov, s));
            self.dense_output(prov.out, s)
        };
        let levels = self.st.committed.n + self.st.now.pending.is_some() as u64 - n_start;
        if self.st.now.pending.is_some() && levels >= 2 && levels as usize <= MAX_CORRECTED_LEVELS {
            let iv = Interval { n_start, t_a: t_start, input: *input };
            self.response_for(&iv);
            self.st.input.interval = Some(iv);
        }
        self.st.now.t = t_end;
        self.st.now.x = xin(t_end);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use crate::elementary::{cos, exp, sin};
    use crate::stepper::weights::bdf_order;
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
            let x = iso.st.now.x;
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
                ("value only", iso.feedthrough(), Box::new(|xx| iso.outputs_with(xx)), iso.st.now.x),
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
