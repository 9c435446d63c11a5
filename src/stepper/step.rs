//! The step (`Isolator::step_to`): one communication step of the master, in the order it
//! always runs:
//! 1. check it and plan the grid nodes it reaches (nothing changes before every check passed);
//! 2. close the previous step: the master's sample at its end commits the pending level and
//!    moves the interval that led there (`interval.rs`);
//! 3. register the sample: kinks (`kinks.rs`), the open higher jumps, the input model;
//! 4. solve and commit the levels up to the step's end (the late levels in a tight loop);
//! 5. open the pending level at the end (or the provisional level between nodes), and the
//!    interval of the levels just solved.
//!
//! The whole step is compiled for the CPU's vector width (`lanes::run`): the dot products and
//! mode updates of its levels inline into it.

use super::input_model::SlopeJumps;
use super::interval::{apply_interval, pending_with, Interval, IntervalTargets, MAX_CORRECTED_LEVELS};
use super::isolator::{check_finite, Input, Isolator, Outputs};
use super::kernel::CORRECTION_LEN;
use super::kinks::{slope_jumps, OpenJumps};
use super::lanes::{run, AtWidth, Width};
use super::level::{Level, LevelContext};
use super::settings::{Memory, MAX_STEPS_PER_CALL};
use super::start_up::StartUp;
use super::dense_output::dense_output;
use crate::error::Error;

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

/// What the checks of a step found: the communication step `H = dt` from `t_start`, the
/// grid step, the snapping tolerance at the end and the grid node at or before the end.
#[derive(Clone, Copy)]
struct StepPlan {
    t_start: f64,
    first: bool,
    h: f64,
    tol: f64,
    n_end: u64,
    node_end: f64,
}

/// The grid node before `n` (for the plan's rare step back, out of line).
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
fn too_many_steps(dt: f64, steps: f64, h: f64) -> Error {
    Error::Step {
        dt,
        reason: format!(
            "the step needs {steps:e} internal steps of {h:e} s, at most {MAX_STEPS_PER_CALL:e} per call (about 1 s of work): a communication step of at most {:e} s, or a larger max_step",
            MAX_STEPS_PER_CALL as f64 * h
        ),
    }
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

impl Isolator {
    /// Integrates exactly to `time() + dt` with the inputs of [`Input`] over the step (held
    /// inputs: `dx = ddx = 0`). Internal steps are the grid steps h (module doc of
    /// `isolator.rs`); a final point between grid nodes gets dense output.
    ///
    /// The time is `time() + dt` in floating point, so a long run of `step` calls carries the
    /// rounding of the sum; masters that know their communication points should call
    /// [`Isolator::step_to`] (points within the grid's snapping tolerance of a node are on it).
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

    /// [`Isolator::advance`] compiled for the vector width `w`: the five phases of the module
    /// doc.
    #[inline(always)]
    fn advance_at<W: Width>(&mut self, w: W, t_end: f64, input: &Input) -> Result<(), Error> {
        let plan = self.plan(t_end, input)?;
        if plan.first {
            self.start_grid(plan.h, input);
        }
        let n_start = self.st.committed.n + self.st.now.pending.is_some() as u64;
        // the master's slope now against the input model's at this node (n_start is the node's
        // level): kinks, and the end slope of the interval that led here
        let found = slope_jumps(&self.st.input, &self.st.grid, self.st.kinks.prev_jump, plan.t_start, input, n_start);
        self.close_previous_step(w, input, &found);
        self.register_sample(&plan, input, &found);
        let xin = |t: f64| input.at(t - plan.t_start);
        let on_grid = t_end - plan.node_end <= plan.tol;
        let last_commit = if on_grid && plan.n_end > self.st.committed.n { plan.n_end - 1 } else { plan.n_end };
        self.solve_levels(w, last_commit, &xin);
        self.st.now.out = self.open_end(w, &plan, on_grid, t_end, &xin);
        let levels = self.st.committed.n + self.st.now.pending.is_some() as u64 - n_start;
        if self.st.now.pending.is_some() && levels >= 2 && levels as usize <= MAX_CORRECTED_LEVELS {
            let iv = Interval { n_start, t_a: plan.t_start, input: *input };
            let (n, memory) = (self.st.committed.n, self.st.settings.memory);
            let eq = super::level::Equations { p: &self.st.params, grid: &self.st.grid, el: &self.kernel.el, start: &self.st.start };
            self.responses.prepare(&eq, memory, n, &iv);
            self.st.input.interval = Some(iv);
        }
        self.st.now.t = t_end;
        self.st.now.x = xin(t_end);
        Ok(())
    }

    /// Phase 1: every check before any change of the state (a rejected step leaves it as it
    /// was), and the grid node at or before `t_end`.
    #[inline(always)]
    fn plan(&self, t_end: f64, input: &Input) -> Result<StepPlan, Error> {
        let t_start = self.st.now.t;
        let dt = t_end - t_start;
        if !(dt.is_finite() && dt > 0.0) {
            return Err(bad_step_size(dt));
        }
        let g = &self.st.grid;
        let first = self.st.committed.n == 0 && self.st.now.pending.is_none() && t_start == g.t0;
        let h = if first { g.first_step(self.st.settings.max_step, dt) } else { g.h };
        let lim = self.input_limit();
        // the inputs are continued up to the grid node after t_end (a provisional level between
        // nodes, the first step's line x + x' h when it is shorter than the grid step)
        let span = dt + h;
        let reach = |i: usize| (input.x[i].abs() + span * (input.dx[i].abs() + 0.5 * span * input.ddx[i].abs())) <= lim;
        if !(reach(0) && reach(1)) {
            return Err(inputs_out_of_reach(dt, input, lim));
        }
        let tol = super::grid::snap_tolerance(h, t_end);
        // the grid node at or before t_end + tol: a multiply by 1/h and a floor, not a division
        // and two integer conversions, since the inputs of the level solved there wait for it;
        // a product (or quotient) rounded up to the next integer would put the node an ulp past
        // t_end + tol, so that case steps back (a branch out of line, not a select on the path)
        let inv_h = if first { 1.0 / h } else { self.late.inv_h };
        let mut n_end = ((t_end - g.t0 + tol) * inv_h).floor();
        if g.t0 + n_end * h > t_end + tol {
            n_end = node_before(n_end);
        }
        if !(n_end + 1.0 <= self.st.settings.horizon_steps * g.substeps as f64) {
            return Err(self.past_horizon(dt, t_end, n_end));
        }
        if !(n_end - self.st.committed.n as f64 <= MAX_STEPS_PER_CALL as f64) {
            return Err(too_many_steps(dt, n_end - self.st.committed.n as f64, h));
        }
        // the node's time from the float (an integer: the grid time without converting back)
        let node_end = g.t0 + n_end * h;
        Ok(StepPlan { t_start, first, h, tol, n_end: n_end as u64, node_end })
    }

    /// Phase 2: the master's value at the pending grid node is the input sample of its level
    /// (and the end value of the interval that led to it); its slope against the end slope of
    /// the interval's input model makes the model the Hermite polynomial through both samples,
    /// except for an input with a kink here (its slope change starts the kink correction).
    #[inline(always)]
    fn close_previous_step<W: Width>(&mut self, w: W, input: &Input, found: &Option<SlopeJumps>) {
        if let Some(p) = self.st.now.pending.take() {
            let g = self.end_slope_mismatch(found);
            let n = self.st.committed.n;
            let (iv, resp) = (self.st.input.interval, self.responses.current());
            let lvl = if p.x == input.x && g == [0.0, 0.0] { p } else { pending_with(iv.as_ref(), resp, n, &p, input.x, g, self.st.committed.u0) };
            if let (Some(iv), Some(r)) = (iv, resp) {
                let e = [input.x[0] - p.x[0], input.x[1] - p.x[1]];
                let st = &mut self.st;
                let targets = IntervalTargets { memory: st.settings.memory, committed: &mut st.committed, start: &mut st.start, mem: &mut st.mem };
                apply_interval(r, iv.n_start, e, g, targets);
            }
            self.commit_at(w, lvl);
        }
        self.st.input.interval = None;
        self.responses.clear();
    }

    /// Phase 3: the sample closes the open higher jumps, may be a kink, and is the input model
    /// of the step.
    #[inline(always)]
    fn register_sample(&mut self, plan: &StepPlan, input: &Input, found: &Option<SlopeJumps>) {
        let n = self.st.committed.n;
        self.st.kinks.close(found);
        self.st.kinks.detect(found, input.ddx, n);
        if plan.first {
            self.st.kinks.open = OpenJumps::Start;
        }
        self.st.input.last = Some((plan.t_start, *input));
    }

    /// Phase 4: solves and commits the levels up to `last`, the late ones without the
    /// start-up, kink and memory-mode branches (`advance_late_at`).
    #[inline(always)]
    fn solve_levels<W: Width>(&mut self, w: W, last: u64, xin: &impl Fn(f64) -> [f64; 2]) {
        while self.st.committed.n < last {
            if self.is_late() {
                self.advance_late_at(w, last, xin);
                break;
            }
            let lvl = self.solve_at(w, xin(self.st.grid.time(self.st.committed.n + 1)));
            self.commit_at(w, lvl);
        }
    }

    /// Phase 5: the outputs at the step's end: the pending level at a grid node (committed by
    /// the next step with the master's sample), or the dense output through the provisional
    /// level n+1 between nodes.
    #[inline(always)]
    fn open_end<W: Width>(&mut self, w: W, plan: &StepPlan, on_grid: bool, t_end: f64, xin: &impl Fn(f64) -> [f64; 2]) -> Outputs {
        self.st.now.between = None;
        if on_grid && plan.n_end > self.st.committed.n {
            let Level { x, y, v, out, dydx, k_plus_w, kx } = self.solve_at(w, xin(plan.node_end));
            // field by field (every field: the pattern above is exhaustive): moved whole, the
            // level was copied through the stack with 64-byte loads of narrower stores (a failed
            // store forwarding, ~6% of a step)
            let p = self.st.now.pending.get_or_insert_with(Level::default);
            (p.x, p.y, p.v, p.out, p.dydx, p.k_plus_w, p.kx) = (x, y, v, out, dydx, k_plus_w, kx);
            out
        } else if on_grid {
            self.st.committed.outs[2]
        } else {
            let prov = self.solve_at(w, xin(self.st.grid.time(self.st.committed.n + 1)));
            let s = (t_end - self.st.grid.time(self.st.committed.n)) / plan.h;
            self.st.now.between = Some((prov, s));
            dense_output(&self.st.committed, &self.st.params, self.st.grid.ch, prov.out, s)
        }
    }

    /// The end-slope mismatch `g_i` of the pending interval (its input model's slope at the
    /// node against the master's slope, `found` by `slope_jumps`), for the inputs without a
    /// kink there and not declared linear over the step (`SlopeJumps::ramp`); zero when the
    /// last step was not an interval of several levels.
    #[inline(always)]
    pub(super) fn end_slope_mismatch(&self, found: &Option<SlopeJumps>) -> [f64; 2] {
        if self.st.input.interval.is_none() || self.responses.current().is_none() {
            return [0.0; 2];
        }
        found.as_ref().map_or([0.0; 2], |j| j.hermite_g([true; 2]))
    }

    /// The first step's set-up: the grid (step `h`) and the start-up state from the first
    /// sample (out of line: once per run).
    #[cold]
    #[inline(never)]
    fn start_grid(&mut self, h: f64, input: &Input) {
        let p = self.st.params;
        self.st.grid.set_step(&p, h);
        self.late = super::level::LateLevel::new(&p, &self.st.grid, &self.kernel.el);
        self.st.start.shape = StartUp::shape_for(&p, h, input.dx);
        self.st.start.line = [input.x[0] + input.dx[0] * h, input.x[1] + input.dx[1] * h];
        self.st.kinks.start(input);
    }

    /// [`Isolator::advance`]'s refusal of a run past the design horizon (out of line).
    #[cold]
    #[inline(never)]
    fn past_horizon(&self, dt: f64, t_end: f64, n_end: f64) -> Error {
        let substeps = self.st.grid.substeps as f64;
        Error::Step {
            dt,
            reason: format!(
                "the run to t = {t_end:e} s would pass the design horizon of the compressed memory ({:e} steps of max_step, up to t = {:e} s); a horizon of at least {:e} steps ({:e} s) is needed",
                self.st.settings.horizon_steps,
                self.st.grid.t0 + self.st.settings.horizon_steps * self.st.settings.max_step,
                ((n_end + 1.0) / substeps).ceil(),
                t_end - self.st.grid.t0
            ),
        }
    }

    /// Solves grid level n+1 with the inputs `x` at its time (does not change the state).
    #[inline(always)]
    fn solve_at<W: Width>(&self, w: W, x: [f64; 2]) -> Level {
        let st = &self.st;
        let n = st.committed.n;
        if n >= CORRECTION_LEN as u64 && n >= st.kinks.until {
            return self.solve_late_at(w, x);
        }
        let memory = st.settings.memory;
        let el = &self.kernel.el;
        let ctx = LevelContext {
            history: [st.mem[0].history(&el[0], memory, w), st.mem[1].history(&el[1], memory, w)],
            v12: [st.mem[0].v12, st.mem[1].v12],
            y: st.committed.y,
            f: st.committed.f,
            f_first: st.start.f_first,
            u0: st.committed.u0,
            kink_known: [0.0; 2],
            kink_mass: 0.0,
            start_line: st.start.line,
        };
        let eq = self.equations();
        if n < st.kinks.until {
            let ctx = st.kinks.corrections(&eq, n + 1, ctx);
            return eq.solve_level(n + 1, x, &ctx);
        }
        eq.solve_level(n + 1, x, &ctx)
    }

    /// Commits level `l` as level n+1: its `v` to the element memories, its `y`, `f` and
    /// outputs to the committed levels; where kink tables end, their hand-over to the state.
    #[inline(always)]
    fn commit_at<W: Width>(&mut self, w: W, l: Level) {
        let level = self.st.committed.n + 1;
        let late = self.is_late();
        let el = &self.kernel.el;
        let [m1, m2] = &mut self.st.mem;
        if late {
            // what `advance_late_at` does for one level
            m1.push_late_at(&el[0], l.v[0], w);
            m2.push_late_at(&el[1], l.v[1], w);
        } else {
            let memory = self.st.settings.memory;
            m1.push(&el[0], memory, l.v[0], level, w);
            m2.push(&el[1], memory, l.v[1], level, w);
        }
        self.st.committed.push(&l);
        if late {
            return;
        }
        if level == 1 {
            self.st.start.f_first = l.out.f1 + l.out.f2;
        }
        let len = super::kink_tables::KINK_TABLE_LEN as u64;
        if level == len || (self.st.kinks.until != 0 && level > len) {
            if let Some(t) = self.kernel.kinks.as_deref().filter(|t| t.h == self.st.grid.h) {
                let st = &mut self.st;
                st.kinks.hand_over(t, level, &mut st.committed, &mut st.mem);
            }
        }
    }

    /// The next level is late (see `LateLevel`), and so is every level after it until the
    /// next kink (kinks are registered only at the start of a communication step), with the
    /// compressed memory.
    #[inline]
    fn is_late(&self) -> bool {
        let st = &self.st;
        st.committed.n >= CORRECTION_LEN as u64 && st.committed.n >= st.kinks.until && st.settings.memory == Memory::Compressed
    }

    /// Solves and commits the late levels `n+1 ..= last` with the inputs `xin(t)` at their
    /// times: [`Isolator::solve_late_at`] and [`Isolator::commit_at`] with what a late level
    /// does not need left out (no starting values, no kink table ends there: every kink is
    /// older than CORRECTION_LEN levels), the two-step state in registers.
    #[inline(always)]
    fn advance_late_at<W: Width>(&mut self, w: W, last: u64, xin: &impl Fn(f64) -> [f64; 2]) {
        debug_assert!(self.is_late());
        let (t0, h) = (self.st.grid.t0, self.st.grid.h);
        let late = self.late;
        let m = self.st.params.m;
        let u0 = self.st.committed.u0;
        let ch = self.st.grid.ch;
        let (mut y, mut f) = (self.st.committed.y, self.st.committed.f);
        let mut outs = self.st.committed.outs;
        let [el1, el2] = &self.kernel.el;
        let (el1, el2) = (&**el1, &**el2);
        let [m1, m2] = &mut self.st.mem;
        let mut n = self.st.committed.n;
        while n < last {
            let x = xin(t0 + (n + 1) as f64 * h);
            let known = [ch[0] * m1.history_at(el1, w), ch[1] * m2.history_at(el2, w)];
            let (yn, v, [f1, f2]) = late.solve(x, known, y, f, u0, m);
            m1.push_late_at(el1, v[0], w);
            m2.push_late_at(el2, v[1], w);
            y = [yn, y[0]];
            f = [f1 + f2, f[0]];
            outs = [outs[1], outs[2], Outputs { f1, f2, y: yn }];
            n += 1;
        }
        let c = &mut self.st.committed;
        (c.y, c.f, c.outs, c.n) = (y, f, outs, n);
    }

    /// The solve of the next level when it is late (see `LateLevel`): the same equations with
    /// the level's constant coefficients.
    #[inline(always)]
    fn solve_late_at<W: Width>(&self, w: W, x: [f64; 2]) -> Level {
        let st = &self.st;
        let el = &self.kernel.el;
        let memory = st.settings.memory;
        let ch = st.grid.ch;
        let known = [ch[0] * st.mem[0].history(&el[0], memory, w), ch[1] * st.mem[1].history(&el[1], memory, w)];
        let (y, v, force) = self.late.solve(x, known, st.committed.y, st.committed.f, st.committed.u0, st.params.m);
        self.late.level(x, y, v, force)
    }
}
