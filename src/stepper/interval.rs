//! Communication intervals of several internal levels: the levels were solved with the
//! Taylor continuation of the sample at the interval's start and move with the master's
//! value and slope at its end through their response (`IntervalResponse::compute`: the input model
//! `T + e s^q + g H (s^{q+1} - s^q)`, its equation in the doc comment), applied by
//! `pending_with` and `apply_interval`.

use super::grid::snap_tolerance;
use super::kernel::RECENT;
pub(super) use super::kernel::MAX_CORRECTED_LEVELS;
use super::level::{Committed, Equations, Level, LevelContext};
use super::memory::ElementMemory;
use super::settings::Memory;
use super::start_up::StartUp;
use super::values::Input;
use serde::{Deserialize, Serialize};

/// A communication interval of several internal levels that ends on a grid node (the
/// pending level): its levels were solved with the inputs continued from the interval's
/// start along the Taylor polynomial of the sample there, and they move with the master's
/// value at the end (see [`IntervalResponse::compute`]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub(super) struct Interval {
    /// the last level before the interval (the interval holds levels n_start+1 ..= n+1)
    pub(super) n_start: u64,
    /// start time of the interval and the master's sample there
    pub(super) t_a: f64,
    pub(super) input: Input,
}

/// The response of every level of an interval to a unit mismatch `e_c` of input c at its
/// end (derived from the parameters, the grid and the interval's position; never serialized).
#[derive(Debug, PartialEq, Default)]
pub(super) struct IntervalResponse {
    /// what it was computed for: number of levels, exponent of the input shape, and (for
    /// intervals after the start-up, which all have the same response) None, else n_start
    pub(super) key: (usize, i32, Option<u64>),
    /// per level j and source c (`SOURCES`): change of v_i (element i), of y, of f = F1 + F2
    /// and of F_i
    pub(super) dv: Vec<[[f64; SOURCES]; 2]>,
    pub(super) dy: Vec<[f64; SOURCES]>,
    pub(super) df: Vec<[f64; SOURCES]>,
    pub(super) dfo: Vec<[[f64; SOURCES]; 2]>,
    /// for intervals longer than the exact recent window: change of the far-history modes
    /// (per element, per mode, per input); their sum `far` needs none, the commit that follows
    /// every `apply_interval` recomputes it from the modes
    pub(super) dmodes: [Vec<[f64; SOURCES]>; 2],
}

/// Sources of an interval's response (see [`IntervalResponse::compute`]): c = 0, 1 the
/// mismatch `e_i` of the end value of input i, c = 2, 3 the mismatch `g_i` of its end slope.
pub(super) const SOURCES: usize = 4;

/// `sum_c r_c s_c` over the sources `s = (e_1, e_2, g_1, g_2)`.
#[inline]
pub(super) fn comb_sources(r: &[f64; SOURCES], e: [f64; 2], g: [f64; 2]) -> f64 {
    (r[0] * e[0] + r[1] * e[1]) + (r[2] * g[0] + r[3] * g[1])
}

/// Levels of interval response held from the start (communication steps of up to this many
/// internal steps never allocate; longer ones grow the buffers once).
pub const PREALLOCATED_LEVELS: usize = 16;

impl IntervalResponse {
    pub(super) fn with_capacity(m: usize) -> Self {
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
pub(super) enum RespKind {
    None,
    Steady,
    Own,
}


/// The responses of the intervals and which one belongs to the pending interval: the steady
/// response (intervals after the start-up, which depends only on their length: computed once
/// per length) and the interval's own (the first ones, off-node starts). The buffers are
/// reused, so no interval allocates once they have their size. Derived, never serialized
/// (rebuilt from the interval on restore).
#[derive(Debug, Clone)]
pub(super) struct Responses {
    steady: IntervalResponse,
    own: IntervalResponse,
    kind: RespKind,
}

impl Responses {
    pub(super) fn new() -> Responses {
        Responses {
            steady: IntervalResponse::with_capacity(PREALLOCATED_LEVELS),
            own: IntervalResponse::with_capacity(PREALLOCATED_LEVELS),
            kind: RespKind::None,
        }
    }

    /// The response of the pending interval, if it has one.
    #[inline(always)]
    pub(super) fn current(&self) -> Option<&IntervalResponse> {
        match self.kind {
            RespKind::None => None,
            RespKind::Steady => Some(&self.steady),
            RespKind::Own => Some(&self.own),
        }
    }

    /// The pending interval is gone (applied or replaced).
    #[inline(always)]
    pub(super) fn clear(&mut self) {
        self.kind = RespKind::None;
    }

    /// Reuses the buffers (rollbacks allocate nothing once they have their size).
    pub(super) fn clone_from_responses(&mut self, src: &Responses) {
        self.steady.clone_from(&src.steady);
        self.own.clone_from(&src.own);
        self.kind = src.kind;
    }

    /// The response for the interval `iv`, which ends at the pending level `n + 1`: the shared
    /// steady one when the interval starts on a grid node after the start-up (levels > 2: no
    /// starting values inside, and its response depends on nothing but its length), else
    /// computed for it.
    pub(super) fn prepare(&mut self, eq: &Equations, memory: Memory, n: u64, iv: &Interval) {
        let m_lv = (n + 1 - iv.n_start) as usize;
        let q = if iv.input.ddx == [0.0, 0.0] { 2 } else { 3 };
        let node = eq.grid.time(iv.n_start);
        let on_node = iv.t_a == node || (iv.t_a - node).abs() <= snap_tolerance(eq.grid.h, iv.t_a);
        let key = (m_lv, q, if iv.n_start >= 2 && on_node { None } else { Some(iv.n_start) });
        let t_a = if on_node { node } else { iv.t_a };
        if key.2.is_none() {
            if self.steady.key != key || self.steady.dy.len() != m_lv {
                self.steady.compute(eq, memory, iv.n_start, m_lv, t_a, q, key);
            }
            self.kind = RespKind::Steady;
        } else {
            self.own.compute(eq, memory, iv.n_start, m_lv, t_a, q, key);
            self.kind = RespKind::Own;
        }
    }
}

impl IntervalResponse {
    /// The response of the levels of the communication interval just solved (levels
    /// `n_start+1 ..= n_start+m_lv`, the last one pending) to the master's value and slope at
    /// its end.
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
    /// interval (a ramp, a kink at either end: there `g = 0`, see `SlopeJumps::hermite_g`) is
    /// represented exactly, and a smooth one to `O(H^{q+2})`, so sub-stepping loses nothing
    /// against one internal step per point. Sources (`SOURCES`): `e_1, e_2, g_1, g_2`.
    ///
    /// The provisional levels were solved with `e = g = 0`; `e` is applied when the master's
    /// value at t_b is known (the outputs at t_b, [`pending_with`]), `g` when its slope there
    /// is (the next step). The scheme is linear with the history before the interval fixed,
    /// so the change of the levels for an input change `dx_j` at the interval's nodes solves
    /// the same recurrences with zero history; for each level j is
    /// [`Equations::solve_level`] itself (linear without a constant term) applied to the
    /// input change, with a context of the interval's own changes (history sums over them,
    /// their values at levels 1 and 2 and f at level 1 when the interval is the first one,
    /// the two-step state) and `u0 = 0`. Solved once per source for a unit mismatch: O(M^2)
    /// per interval of M levels. Intervals longer than the exact recent window also change
    /// the far-history modes ([`IntervalResponse::mode_changes`]).
    #[allow(clippy::too_many_arguments)]
    fn compute(&mut self, eq: &Equations, memory: Memory, n_start: u64, m_lv: usize, t_a: f64, q: i32, key: (usize, i32, Option<u64>)) {
        let hc = eq.grid.time(n_start + m_lv as u64) - t_a;
        // the buffers are reused: no allocation once they have their size
        self.key = key;
        for v in [&mut self.dy, &mut self.df] {
            v.clear();
            v.resize(m_lv, [0.0; SOURCES]);
        }
        for v in [&mut self.dv, &mut self.dfo] {
            v.clear();
            v.resize(m_lv, [[0.0; SOURCES]; 2]);
        }
        self.dmodes[0].clear();
        self.dmodes[1].clear();
        for c in 0..SOURCES {
            for j in 0..m_lv {
                let level = n_start + 1 + j as u64;
                // on a node-aligned interval the position is exact (and so the response the
                // same bits wherever the interval lies)
                let s = if key.2.is_none() { (j + 1) as f64 / m_lv as f64 } else { (eq.grid.time(level) - t_a) / hc };
                let mut dx = [0.0; 2];
                if c < 2 {
                    dx[c] = s.powi(q);
                } else {
                    // zero value at both ends, end slope 1
                    dx[c - 2] = hc * (s.powi(q + 1) - s.powi(q));
                }
                let ctx = self.context(eq, n_start, j, c);
                let d = eq.solve_level(level, dx, &ctx);
                self.dy[j][c] = d.y;
                self.df[j][c] = d.out.f1 + d.out.f2;
                self.dv[j][0][c] = d.v[0];
                self.dv[j][1][c] = d.v[1];
                self.dfo[j][0][c] = d.out.f1;
                self.dfo[j][1][c] = d.out.f2;
            }
        }
        let n_end = n_start + m_lv as u64 - 1;
        if memory == Memory::Compressed && n_end >= n_start + 1 + RECENT as u64 {
            self.mode_changes(eq, n_start, n_end);
        }
    }

    /// The context of the interval's level j for source c: the changes of its earlier levels,
    /// zero before the interval.
    fn context(&self, eq: &Equations, n_start: u64, j: usize, c: usize) -> LevelContext {
        let level = n_start + 1 + j as u64;
        let dv_at = |lv: u64, i: usize| if lv > n_start && lv < level { self.dv[(lv - n_start - 1) as usize][i][c] } else { 0.0 };
        let mut ctx = LevelContext::default();
        for i in 0..2 {
            // exact weights for every lag (the solve itself uses the far-history modes
            // beyond RECENT: the same weights to ~5e-9)
            let w = &eq.el[i].w_long;
            ctx.history[i] = (0..j).map(|l| w[j - l] * self.dv[l][i][c]).sum();
            ctx.v12[i] = [dv_at(1, i), dv_at(2, i)];
        }
        if j >= 1 {
            ctx.y[0] = self.dy[j - 1][c];
            ctx.f[0] = self.df[j - 1][c];
        }
        if j >= 2 {
            ctx.y[1] = self.dy[j - 2][c];
            ctx.f[1] = self.df[j - 2][c];
        }
        if n_start == 0 && level > 1 {
            ctx.f_first = self.df[0][c];
        }
        ctx
    }

    /// The levels l of the interval pushed out of the recent window by its end (the pushes of
    /// levels up to `n_end` drop `v_{n-L}` and older) entered the modes
    /// `N_k <- (1 - d_k) N_k + v`: `dN_k = sum_l dv_l (1 - d_k)^(n - L - l)`.
    fn mode_changes(&mut self, eq: &Equations, n_start: u64, n_end: u64) {
        for i in 0..2 {
            let k = &eq.el[i];
            let mut dm = std::mem::take(&mut self.dmodes[i]);
            dm.resize(k.far_d.len(), [0.0; SOURCES]);
            for (mi, d) in k.far_d.iter().enumerate() {
                let r = 1.0 - d;
                for c in 0..SOURCES {
                    let mut acc = 0.0;
                    // Horner from the oldest dropped level l = n_start+1 to the newest n_end - L
                    for lv in n_start + 1..=n_end - RECENT as u64 {
                        acc = acc * r + self.dv[(lv - n_start - 1) as usize][i][c];
                    }
                    dm[mi][c] = acc;
                }
            }
            self.dmodes[i] = dm;
        }
    }
}

/// The pending level `p` (level `n + 1`) with the master's value `x` at its time and the
/// end-slope mismatch `g`: through the interval's response `resp` when the interval `iv`
/// holds several levels, else the level's own affine dependence on its inputs. Inlined:
/// where only the outputs are used (fmi2GetReal after a step) the rest of the level is not
/// computed.
#[inline(always)]
pub(super) fn pending_with(iv: Option<&Interval>, resp: Option<&IntervalResponse>, n: u64, p: &Level, x: [f64; 2], g: [f64; 2], u0: [f64; 2]) -> Level {
    match (iv, resp) {
        (Some(iv), Some(r)) => {
            // the pending level holds the end value the provisional levels assumed
            let e = [x[0] - p.x[0], x[1] - p.x[1]];
            let j = (n - iv.n_start) as usize;
            let comb = |r: &[f64; SOURCES]| comb_sources(r, e, g);
            let dy = comb(&r.dy[j]);
            let y = p.y + dy;
            Level {
                x,
                y,
                v: [p.v[0] + comb(&r.dv[j][0]), p.v[1] + comb(&r.dv[j][1])],
                out: super::values::Outputs { f1: p.out.f1 + comb(&r.dfo[j][0]), f2: p.out.f2 + comb(&r.dfo[j][1]), y },
                dydx: p.dydx,
                k_plus_w: p.k_plus_w,
                kx: p.kx,
            }
        }
        _ => p.resolve(x, u0),
    }
}

/// What an interval's end moves besides the pending level: the committed levels of the
/// interval (ring of recent values or full history, far-history modes, starting values, the
/// two-step state, outputs).
pub(super) struct IntervalTargets<'a> {
    pub(super) memory: Memory,
    pub(super) committed: &'a mut Committed,
    pub(super) start: &'a mut StartUp,
    pub(super) mem: &'a mut [ElementMemory; 2],
}

/// Moves the committed levels of the interval that started after level `n_start` with the
/// master's end value: `e` the mismatch of the value (the master's against the end value the
/// provisional levels were solved with), `g` the end slope's (the pending level is done by
/// [`pending_with`]).
pub(super) fn apply_interval(r: &IntervalResponse, n_start: u64, e: [f64; 2], g: [f64; 2], t: IntervalTargets) {
    if e == [0.0, 0.0] && g == [0.0, 0.0] {
        return;
    }
    let comb = |s: &[f64; SOURCES]| comb_sources(s, e, g);
    let n = t.committed.n;
    let idx = |level: u64| (level - n_start - 1) as usize;
    match t.memory {
        Memory::Compressed => {
            // the levels still in the recent window, newest (age 0) first
            let first = (n_start + 1).max((n + 1).saturating_sub(RECENT as u64));
            if first <= n {
                for (i, mem) in t.mem.iter_mut().enumerate() {
                    for (age, dv) in r.dv[idx(first)..=idx(n)].iter().rev().enumerate() {
                        mem.add_recent(age, comb(&dv[i]));
                    }
                }
            }
        }
        Memory::Full => {
            for lv in n_start + 1..=n {
                for (i, mem) in t.mem.iter_mut().enumerate() {
                    mem.all[lv as usize - 1] += comb(&r.dv[idx(lv)][i]);
                }
            }
        }
    }
    for i in 0..2 {
        if !r.dmodes[i].is_empty() {
            for (nk, d) in t.mem[i].modes.iter_mut().zip(&r.dmodes[i]) {
                *nk += comb(d);
            }
        }
    }
    for lv in 1..=2u64 {
        if lv > n_start && lv <= n {
            for i in 0..2 {
                t.mem[i].v12[lv as usize - 1] += comb(&r.dv[idx(lv)][i]);
            }
        }
    }
    if n_start == 0 && n >= 1 {
        t.start.f_first += comb(&r.df[0]);
    }
    let c = t.committed;
    for back in 0..3u64 {
        if n > back + n_start {
            let j = idx(n - back);
            if back < 2 {
                c.y[back as usize] += comb(&r.dy[j]);
                c.f[back as usize] += comb(&r.df[j]);
            }
            let o = &mut c.outs[2 - back as usize];
            o.f1 += comb(&r.dfo[j][0]);
            o.f2 += comb(&r.dfo[j][1]);
            o.y += comb(&r.dy[j]);
        }
    }
}
