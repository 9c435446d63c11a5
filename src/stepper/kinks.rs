//! Kinks of the inputs (slope jumps at grid nodes): their detection (`detect_kink`), the
//! registry of the active ones (`KinkRegistry` in `state.rs`, slots of `Kink`), the
//! corrections of the quadrature and of Numerov after them (`with_kinks`), and the kink
//! tables' corrections of the outputs (`corrected`) and of the state where a table ends
//! (`inject_kink`).

use super::kink_tables::{Higher, Jumps, KinkKind, KINK_TABLE_LEN, PARTS};
use serde::{Deserialize, Serialize};
use super::kernel::*;
use super::start_up::*;
use super::level::*;
use super::input_model::*;
use super::isolator::*;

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

impl Isolator {
    /// At the level KINK_TABLE_LEN after a kink: the state becomes the exact one for the
    /// kink's part of the input (`KinkTables::delta`), and the table stops.
    pub(super) fn inject_kink(&mut self, kind: KinkKind, kink_level: u64, jumps: Jumps) {
        let Some(t) = &self.kernel.kinks else { return };
        let st = &mut self.st;
        for (part, j) in (0..PARTS).flat_map(|p| [(p, 0), (p, 1)]) {
            let s = jumps.of(part)[j];
            if s == 0.0 {
                continue;
            }
            let (rows, d) = t.delta(part, kind, j);
            let r = |i: usize| rows[i][j];
            st.committed.y[0] += s * r(2).y;
            st.committed.y[1] += s * r(1).y;
            st.committed.f[0] += s * (r(2).f1 + r(2).f2);
            st.committed.f[1] += s * (r(1).f1 + r(1).f2);
            for (o, r) in st.committed.outs.iter_mut().zip(rows.iter().map(|r| r[j])) {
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

    /// `o` (the scheme's outputs at `level` levels from t0) plus the kink tables' corrections
    /// for the kink at t0 and the kinks since (`kink_tables.rs`).
    /// `open`: the higher derivatives after the open kink (or t0) from the master's sample at the
    /// current node (`open_jumps_now`), `None` for its provisional value.
    #[inline(always)]
    pub(super) fn corrected(&self, o: Outputs, level: f64, open: Option<Higher>) -> Outputs {
        // past the table of t0 (level >= n >= its length) with no kink active: nothing to add
        if self.st.kinks.until == 0 && self.st.committed.n >= KINK_TABLE_LEN as u64 {
            return o;
        }
        self.add_kink_tables(o, level, open)
    }

    /// [`Isolator::corrected`] where a table may be active.
    #[inline(never)]
    pub(super) fn add_kink_tables(&self, mut o: Outputs, level: f64, open: Option<Higher>) -> Outputs {
        let st = &self.st;
        let Some(t) = &self.kernel.kinks else { return o };
        let start = level <= KINK_TABLE_LEN as f64;
        if !(start || st.kinks.until != 0) || t.h != st.grid.h {
            return o;
        }
        let len = KINK_TABLE_LEN as u64;
        if start && st.committed.n < len {
            let higher = match (st.kinks.open, open) {
                (OpenJumps::Start, Some(c)) => masked(st.kinks.start_slope, c, [[0.0; 2]; 2]),
                _ => st.kinks.start_higher,
            };
            t.at(KinkKind::Start, level, &Jumps { slope: st.kinks.start_slope, higher }, &mut o);
        }
        if st.kinks.until != 0 {
            for (slot, k) in st.kinks.slots.iter().enumerate().filter(|(_, k)| k.level > 0 && st.committed.n < k.level + len) {
                let higher = match (st.kinks.open, open) {
                    (OpenJumps::Kink(i), Some(c)) if i == slot => masked(k.slope, c, k.left),
                    _ => k.higher,
                };
                t.at(KinkKind::at_level(k.level), level - k.level as f64, &Jumps { slope: k.slope, higher }, &mut o);
            }
        }
        o
    }

    /// The kink tables' part of the feedthrough: right after a kink (or t0) the jumps of the
    /// higher derivatives are those of the input model of the step just done, which moves
    /// with the master's value at its end (`d x''/d e = 2/H^2`, and with the end slope
    /// `6/H^2`, `d x'''/d e = -12/H^3`; see `SlopeJumps::start_higher`).
    pub(super) fn add_open_correction_slope(&self, jac: &mut [[f64; 2]; 3], x: [f64; 2], slopes: [Option<f64>; 2]) {
        let st = &self.st;
        let Some(t) = &self.kernel.kinks else { return };
        if st.kinks.open == OpenJumps::None || st.now.pending.is_none() || t.h != st.grid.h {
            return;
        }
        let (kind, level, slope) = match st.kinks.open {
            OpenJumps::Start if st.committed.n < KINK_TABLE_LEN as u64 => (KinkKind::Start, 0, st.kinks.start_slope),
            OpenJumps::Kink(i) => (KinkKind::at_level(st.kinks.slots[i].level), st.kinks.slots[i].level, st.kinks.slots[i].slope),
            _ => return,
        };
        let Some(found) = self.jumps_now(x, slopes) else { return };
        let g_on = found.hermite_g(slopes.map(|d| d.is_some())).map(|g| g != 0.0);
        let ((per_e, g_e), per_g) = (found.model.per_e(), found.model.per_g());
        let m = st.committed.n + 1 - level;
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

    /// The open higher jumps (see [`OpenJumps`]) from the master's sample at the end of the
    /// step that started at it (`found` by `slope_jumps` at that end; `None` off the grid,
    /// where it keeps its provisional value).
    #[inline]
    pub(super) fn close_jumps(&mut self, found: &Option<SlopeJumps>) {
        if self.st.kinks.open == OpenJumps::None {
            return;
        }
        let open = std::mem::take(&mut self.st.kinks.open);
        let Some(j) = found else { return };
        let right = j.start_higher([true; 2]);
        match open {
            OpenJumps::None => {}
            OpenJumps::Start => self.st.kinks.start_higher = masked(self.st.kinks.start_slope, right, [[0.0; 2]; 2]),
            OpenJumps::Kink(slot) => {
                let k = &mut self.st.kinks.slots[slot];
                k.higher = masked(k.slope, right, k.left);
            }
        }
    }

    /// The second and third derivatives after the open kink (or t0) if the master's sample at
    /// the current node were `x` with `slopes` (`None`: not given), for the outputs here;
    /// `None` when no jumps are open or the current time is not the node that ends its step.
    #[inline(always)]
    pub(super) fn open_jumps_now(&self, x: [f64; 2], slopes: [Option<f64>; 2]) -> Option<Higher> {
        if self.st.kinks.open == OpenJumps::None || self.st.now.pending.is_none() {
            return None;
        }
        self.open_jumps_at(x, slopes)
    }

    /// [`Isolator::open_jumps_now`] when jumps are open.
    #[inline(never)]
    pub(super) fn open_jumps_at(&self, x: [f64; 2], slopes: [Option<f64>; 2]) -> Option<Higher> {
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
    pub(super) fn detect_kink(&mut self, found: &Option<SlopeJumps>, ddx: [f64; 2]) {
        let Some(SlopeJumps { jumps, kink: slope, any, model, .. }) = *found else { return };
        self.st.kinks.prev_jump = Some(jumps);
        if any {
            let level = self.st.committed.n;
            // slots whose corrections have decayed are free; else the oldest is replaced
            for k in self.st.kinks.slots.iter_mut() {
                if k.level > 0 && level - k.level > CORRECTION_LEN as u64 {
                    *k = Kink::default();
                }
            }
            let slot = (0..MAX_KINKS).min_by_key(|&j| self.st.kinks.slots[j].level).unwrap_or(0);
            // the higher jumps of the inputs with a kink: provisional (the master's second
            // derivative, 0 with order 1) until the next sample (`close_jumps`)
            let left = masked(slope, model.end(), [[0.0; 2]; 2]);
            let higher = masked(slope, [ddx, [0.0; 2]], left);
            self.st.kinks.slots[slot] = Kink { level, slope, higher, left };
            self.st.kinks.open = OpenJumps::Kink(slot);
            self.st.kinks.until = level + CORRECTION_LEN as u64;
        } else if self.st.kinks.until != 0 && self.st.committed.n > self.st.kinks.until {
            self.st.kinks.slots = [Kink::default(); MAX_KINKS];
            self.st.kinks.until = 0;
        }
    }

    /// The kink corrections (see [`Kink`]) for level `level` added to the context.
    pub(super) fn with_kinks(&self, level: u64, mut c: LevelContext) -> LevelContext {
        let st = &self.st;
        let p = &st.params;
        let h = st.grid.h;
        for kink in st.kinks.slots.iter().filter(|k| k.level > 0 && level > k.level) {
            let m = level - kink.level;
            for i in 0..2 {
                let el = &self.kernel.el[i];
                // v_i = y - x_i - u0: its slope jumps by -s_i
                // (a kink at level 1 ends with the starting weights, at level CORRECTION_LEN:
                // a ramp over the first step is the difference of the two, and ending them one
                // level apart would leave a one-point step of their truncation there)
                if m as usize <= CORRECTION_LEN && (kink.level > 1 || level as usize <= CORRECTION_LEN) {
                    c.kink_known[i] += st.grid.ch[i] * (-kink.slope[i] * h) * el.kink_cq[m as usize - 1];
                }
                if kink.level == 1 && (level as usize) <= CORRECTION_LEN {
                    // a kink at level 1 puts `-s_i h` into v_2, which the starting weights
                    // (made for `t`, `t^2` from t0) would extend as if smooth: that part of
                    // their correction is taken back
                    c.kink_known[i] += st.grid.ch[i] * el.corr[level as usize - 1][1] * kink.slope[i] * h;
                }
                if m <= START_LEN {
                    // m y'' gains s_i k_i (t - t_k) + s_i c_i (t - t_k)^{1-a}/Gamma(2-a); in
                    // units of h: c_i h^{1-a} = (c_i h^{-a}) h, and the table holds R_m/Gamma.
                    // The linear part's residual is nonzero only at m = 1 (Numerov is exact
                    // for a linear acceleration once its stencil is past the kink)
                    let lin = if m == 1 { numerov_residual(1, 1.0) } else { 0.0 };
                    c.kink_mass += kink.slope[i] * h * (spring(p, i) * lin + st.grid.ch[i] * el.kink_numerov[m as usize - 1]);
                }
            }
        }
        c
    }
}
