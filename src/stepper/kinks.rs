//! Kinks of the inputs (slope jumps at grid nodes): what a sample at a node finds against
//! the input model (`slope_jumps`), the registry of the active kinks ([`KinkRegistry`]:
//! detection, the corrections of the quadrature and of Numerov after them, and the kink
//! tables' corrections of the outputs) and the hand-over to the state where a table ends
//! ([`inject`]).

use super::grid::Grid;
use super::input_model::{InputModel, SlopeJumps, StepModel, RAMP_REL};
use super::kernel::{CORRECTION_LEN, RECENT};
use super::kink_tables::{Higher, Jumps, KinkKind, KinkTables, KINK_TABLE_LEN, PARTS};
use super::level::{spring, Committed, Equations, LevelContext};
use super::memory::ElementMemory;
use super::start_up::{numerov_residual, START_LEN};
use super::values::{Input, Outputs};
use serde::{Deserialize, Serialize};
/// A kink of the inputs at a grid node after the start: the master's slope for the step
/// that starts there differs from the slope its input model had on the way in. The scheme
/// is exact for inputs that are smooth on the grid; a slope jump `s_i` of input i at level k
/// adds `(t - t_k)_+ s_i` to the input, which the convolution quadrature gets wrong by
/// `c_i h^{1-a_i} E_1(m) s_i` at m steps after it and Numerov by its residual on the
/// acceleration the kink gives (`(1/m) s_i (k_i (t - t_k) + c_i (t - t_k)^{1-a_i}/Gamma(2-a_i))`).
/// Both are known, decay like `m^{-1-a}`, and are added to the levels after the kink
/// (CORRECTION_LEN resp. START_LEN levels), so a kink leaves no error that persists.
#[derive(Clone, Copy, Debug, PartialEq, Default, Serialize, Deserialize)]
pub(super) struct Kink {
    /// the node of the kink (0: unused slot)
    pub(super) level: u64,
    /// slope jump of each input [m/s]
    pub(super) slope: [f64; 2],
    /// jumps of the second and third derivatives of each input with a slope jump [m/s^2,
    /// m/s^3] (the kink tables' higher parts; provisional until the master's next sample, see
    /// [`OpenJumps`])
    #[serde(default)]
    pub(super) higher: Higher,
    /// the input model's second and third derivatives on the way into the kink
    #[serde(default)]
    pub(super) left: Higher,
}

/// The curvature and third derivative after a kink (t0 or a kink later) are those of the
/// input model over the step that starts there, known once the master's sample at the
/// step's end is: they stay open until then (the outputs at that end use the sample the
/// master has set).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
pub(super) enum OpenJumps {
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

/// The jumps `right - left` of the higher derivatives for the inputs with a slope jump
/// (`slope_i != 0`), zero for the others (a smooth input has none; its estimates' noise
/// would only add error).
pub(super) fn masked(slope: [f64; 2], right: Higher, left: Higher) -> Higher {
    [0, 1].map(|p| [0, 1].map(|i| if slope[i] != 0.0 { right[p][i] - left[p][i] } else { 0.0 }))
}

/// The kinks of the inputs whose corrections are active: the one at t0 and the later ones.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub(super) struct KinkRegistry {
    /// `x_i'(t0)`, the slopes of the kink at t0 (set by the first step)
    pub(super) start_slope: [f64; 2],
    /// `x_i''(t0+)`, `x_i'''(t0+)` of the inputs with a slope at t0 (see [`OpenJumps`])
    #[serde(default)]
    pub(super) start_higher: Higher,
    /// the kink (or t0) whose higher jumps await the master's next sample
    #[serde(default)]
    pub(super) open: OpenJumps,
    /// kinks of the inputs being corrected
    pub(super) slots: [Kink; MAX_KINKS],
    /// the slope jumps the input model had at the last node (kink or not)
    pub(super) prev_jump: Option<[f64; 2]>,
    /// the last level any kink correction reaches (0: no kink active)
    pub(super) until: u64,
}

impl KinkRegistry {
    /// No kink yet.
    pub(super) fn none() -> KinkRegistry {
        KinkRegistry { start_slope: [0.0; 2], start_higher: [[0.0; 2]; 2], open: OpenJumps::None, slots: [Kink::default(); MAX_KINKS], prev_jump: None, until: 0 }
    }

    /// The kink at t0: the first sample's slopes, and its curvature until the next sample.
    pub(super) fn start(&mut self, input: &Input) {
        self.start_slope = input.dx;
        self.start_higher = masked(input.dx, [input.ddx, [0.0; 2]], [[0.0; 2]; 2]);
    }

    /// Registers a kink at the current node when the master's slope for the step starting
    /// now differs from the slope its input model had on the way in (see [`Kink`]). The
    /// model over the last step `[t_a, t_b]` is the Taylor polynomial of the sample at t_a
    /// plus `e s^q` (`IntervalResponse::compute`), whose slope at t_b is `T'(t_b) + q e / H`. For a
    /// smooth input sampled with its derivative the jump is `O(H^2 x''')`, a small fraction
    /// of the change of the slope over the step; a kink makes it the whole change
    /// (KINK_SLOPE_RATIO between). A master that gives secant slopes (a table with a node at
    /// every point) has a jump of `x'' H` at every node, `omega H` of the slope for a sine:
    /// a kink there is a jump of at least KINK_SLOPE_FRACTION of the slope and KINK_OUTLIER
    /// times the jump at the node before.
    // inlined into the step compiled for the vector width (`advance_at`)
    #[inline(always)]
    pub(super) fn detect(&mut self, found: &Option<SlopeJumps>, ddx: [f64; 2], level: u64) {
        let Some(SlopeJumps { jumps, kink: slope, any, model, .. }) = *found else { return };
        self.prev_jump = Some(jumps);
        if any {
            // slots whose corrections have decayed are free; else the oldest is replaced
            for k in self.slots.iter_mut() {
                if k.level > 0 && level - k.level > CORRECTION_LEN as u64 {
                    *k = Kink::default();
                }
            }
            let slot = (0..MAX_KINKS).min_by_key(|&j| self.slots[j].level).unwrap_or(0);
            // the higher jumps of the inputs with a kink: provisional (the master's second
            // derivative, 0 with order 1) until the next sample (`KinkRegistry::close`)
            let left = masked(slope, model.end(), [[0.0; 2]; 2]);
            let higher = masked(slope, [ddx, [0.0; 2]], left);
            self.slots[slot] = Kink { level, slope, higher, left };
            self.open = OpenJumps::Kink(slot);
            self.until = level + CORRECTION_LEN as u64;
        } else if self.until != 0 && level > self.until {
            self.slots = [Kink::default(); MAX_KINKS];
            self.until = 0;
        }
    }

    /// The open higher jumps (see [`OpenJumps`]) from the master's sample at the end of the
    /// step that started at it (`found` by `slope_jumps` at that end; `None` off the grid,
    /// where it keeps its provisional value).
    #[inline]
    pub(super) fn close(&mut self, found: &Option<SlopeJumps>) {
        if self.open == OpenJumps::None {
            return;
        }
        let open = std::mem::take(&mut self.open);
        let Some(j) = found else { return };
        let right = j.start_higher([true; 2]);
        match open {
            OpenJumps::None => {}
            OpenJumps::Start => self.start_higher = masked(self.start_slope, right, [[0.0; 2]; 2]),
            OpenJumps::Kink(slot) => {
                let k = &mut self.slots[slot];
                k.higher = masked(k.slope, right, k.left);
            }
        }
    }

    /// The kink corrections (see [`Kink`]) for level `level` added to the context.
    pub(super) fn corrections(&self, eq: &Equations, level: u64, mut c: LevelContext) -> LevelContext {
        let p = eq.p;
        let h = eq.grid.h;
        for kink in self.slots.iter().filter(|k| k.level > 0 && level > k.level) {
            let m = level - kink.level;
            for i in 0..2 {
                let el = &eq.el[i];
                // v_i = y - x_i - u0: its slope jumps by -s_i
                // (a kink at level 1 ends with the starting weights, at level CORRECTION_LEN:
                // a ramp over the first step is the difference of the two, and ending them one
                // level apart would leave a one-point step of their truncation there)
                if m as usize <= CORRECTION_LEN && (kink.level > 1 || level as usize <= CORRECTION_LEN) {
                    c.kink_known[i] += eq.grid.ch[i] * (-kink.slope[i] * h) * el.kink_cq[m as usize - 1];
                }
                if kink.level == 1 && (level as usize) <= CORRECTION_LEN {
                    // a kink at level 1 puts `-s_i h` into v_2, which the starting weights
                    // (made for `t`, `t^2` from t0) would extend as if smooth: that part of
                    // their correction is taken back
                    c.kink_known[i] += eq.grid.ch[i] * el.corr[level as usize - 1][1] * kink.slope[i] * h;
                }
                if m <= START_LEN {
                    // m y'' gains s_i k_i (t - t_k) + s_i c_i (t - t_k)^{1-a}/Gamma(2-a); in
                    // units of h: c_i h^{1-a} = (c_i h^{-a}) h, and the table holds R_m/Gamma.
                    // The linear part's residual is nonzero only at m = 1 (Numerov is exact
                    // for a linear acceleration once its stencil is past the kink)
                    let lin = if m == 1 { numerov_residual(1, 1.0) } else { 0.0 };
                    c.kink_mass += kink.slope[i] * h * (spring(p, i) * lin + eq.grid.ch[i] * el.kink_numerov[m as usize - 1]);
                }
            }
        }
        c
    }

    /// `o` (the scheme's outputs at `level` levels from t0) plus the kink tables' corrections
    /// for the kink at t0 and the kinks since (`kink_tables.rs`).
    /// `open`: the higher derivatives after the open kink (or t0) from the master's sample at the
    /// current node (`open_jumps_now`), `None` for its provisional value.
    #[inline(always)]
    pub(super) fn corrected(&self, tables: Option<&KinkTables>, n: u64, h: f64, o: Outputs, level: f64, open: Option<Higher>) -> Outputs {
        // past the table of t0 (level >= n >= its length) with no kink active: nothing to add
        if self.until == 0 && n >= KINK_TABLE_LEN as u64 {
            return o;
        }
        self.add_kink_tables(tables, n, h, o, level, open)
    }

    /// [`Isolator::corrected`] where a table may be active.
    #[inline(never)]
    fn add_kink_tables(&self, tables: Option<&KinkTables>, n: u64, h: f64, mut o: Outputs, level: f64, open: Option<Higher>) -> Outputs {
        let Some(t) = tables else { return o };
        let start = level <= KINK_TABLE_LEN as f64;
        if !(start || self.until != 0) || t.h != h {
            return o;
        }
        let len = KINK_TABLE_LEN as u64;
        if start && n < len {
            let higher = match (self.open, open) {
                (OpenJumps::Start, Some(c)) => masked(self.start_slope, c, [[0.0; 2]; 2]),
                _ => self.start_higher,
            };
            t.at(KinkKind::Start, level, &Jumps { slope: self.start_slope, higher }, &mut o);
        }
        if self.until != 0 {
            for (slot, k) in self.slots.iter().enumerate().filter(|(_, k)| k.level > 0 && n < k.level + len) {
                let higher = match (self.open, open) {
                    (OpenJumps::Kink(i), Some(c)) if i == slot => masked(k.slope, c, k.left),
                    _ => k.higher,
                };
                t.at(KinkKind::at_level(k.level), level - k.level as f64, &Jumps { slope: k.slope, higher }, &mut o);
            }
        }
        o
    }
    /// At level `level`: the kinks whose tables end here hand over to the state (see
    /// [`inject`]), the one at t0 at KINK_TABLE_LEN.
    #[inline(always)]
    pub(super) fn hand_over(&self, t: &KinkTables, level: u64, committed: &mut Committed, mem: &mut [ElementMemory; 2]) {
        let len = KINK_TABLE_LEN as u64;
        if level == len {
            inject(t, KinkKind::Start, 0, Jumps { slope: self.start_slope, higher: self.start_higher }, committed, mem);
        }
        for k in self.slots {
            if k.level > 0 && k.level + len == level {
                inject(t, KinkKind::at_level(k.level), k.level, Jumps { slope: k.slope, higher: k.higher }, committed, mem);
            }
        }
    }
}

/// The slope jumps of the master's sample `sample` at the node `t_b` of level `n` against
/// the input model of the step that led there, and which of them are kinks (see
/// [`KinkRegistry::detect`]); `None` off the grid, at t0 or without a step before.
// inlined into the step compiled for the vector width (`advance_at`)
#[inline(always)]
pub(super) fn slope_jumps(input: &InputModel, grid: &Grid, prev_jump: Option<[f64; 2]>, t_b: f64, sample: &Input, n: u64) -> Option<SlopeJumps> {
    let (t_a, prev) = input.last.as_ref()?;
    let t_a = *t_a;
    let node = grid.time(n);
    if n == 0 || (t_b - node).abs() > grid.snap(t_b) {
        return None;
    }
    let hc = t_b - t_a;
    let inv_hc = 1.0 / hc;
    let q = if prev.ddx == [0.0, 0.0] { 2.0 } else { 3.0 };
    let model = StepModel { e: [0.0; 2], ddx: prev.ddx, q, inv_hc };
    let mut out = SlopeJumps { jumps: [0.0; 2], kink: [0.0; 2], any: false, ramp: [false; 2], model };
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

/// At the level KINK_TABLE_LEN after a kink: the state becomes the exact one for the
/// kink's part of the input (`KinkTables::delta`), and the table stops.
pub(super) fn inject(t: &KinkTables, kind: KinkKind, kink_level: u64, jumps: Jumps, committed: &mut Committed, mem: &mut [ElementMemory; 2]) {
    for (part, j) in (0..PARTS).flat_map(|p| [(p, 0), (p, 1)]) {
        let s = jumps.of(part)[j];
        if s == 0.0 {
            continue;
        }
        let (rows, d) = t.delta(part, kind, j);
        let r = |i: usize| rows[i][j];
        committed.y[0] += s * r(2).y;
        committed.y[1] += s * r(1).y;
        committed.f[0] += s * (r(2).f1 + r(2).f2);
        committed.f[1] += s * (r(1).f1 + r(1).f2);
        for (o, r) in committed.outs.iter_mut().zip(rows.iter().map(|r| r[j])) {
            o.f1 += s * r.f1;
            o.f2 += s * r.f2;
            o.y += s * r.y;
        }
        for (m, dm) in mem.iter_mut().zip(&d.mem) {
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
