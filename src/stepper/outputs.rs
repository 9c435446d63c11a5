//! What a master reads: the outputs at the current time with the inputs it sets now
//! (`outputs_with`, `outputs_with_slopes`), their exact slope in the inputs (the direct
//! feedthrough, `feedthrough`, `feedthrough_with_slopes`), and the outputs' time derivatives
//! (`output_derivatives_with_slopes`); with the kink tables' part of each.

use super::dense_output::dense_output;
use super::input_model::SlopeJumps;
use super::interpolation::lagrange_derivatives;
use super::interval::{comb_sources, pending_with};
use super::isolator::{Input, Isolator, Outputs};
use super::kink_tables::{Higher, KinkKind, KINK_TABLE_LEN, PARTS};
use super::kinks::{slope_jumps, OpenJumps};
use super::level::Level;

impl Isolator {
    /// `o` (the scheme's outputs at `level` levels from t0) plus the kink tables' corrections
    /// for the kink at t0 and the kinks since (`KinkRegistry::corrected`).
    #[inline(always)]
    fn corrected(&self, o: Outputs, level: f64, open: Option<Higher>) -> Outputs {
        self.st.kinks.corrected(self.kernel.kinks.as_deref(), self.st.committed.n, self.st.grid.h, o, level, open)
    }

    /// The pending level with the master's value `x` and end-slope mismatch `g`
    /// (`interval::pending_with`).
    #[inline(always)]
    fn pending_with(&self, p: &Level, x: [f64; 2], g: [f64; 2]) -> Level {
        pending_with(self.st.input.interval.as_ref(), self.responses.current(), self.st.committed.n, p, x, g, self.st.committed.u0)
    }

    /// Dense output at `s` between nodes n and n+1 with the provisional outputs `next`.
    fn dense_output(&self, next: Outputs, s: f64) -> Outputs {
        dense_output(&self.st.committed, &self.st.params, self.st.grid.ch, next, s)
    }

    /// Outputs at the current time.
    pub fn outputs(&self) -> Outputs {
        self.corrected(self.st.now.out, self.level_now(), None)
    }

    /// Position of the current time on the grid, in levels from t0.
    pub(super) fn level_now(&self) -> f64 {
        let st = &self.st;
        if st.now.pending.is_some() {
            (st.committed.n + 1) as f64
        } else if let Some((_, s)) = &st.now.between {
            st.committed.n as f64 + s
        } else {
            st.committed.n as f64
        }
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
    /// `IntervalResponse::compute`, which the next step applies anyway), so the outputs are those the
    /// next step will commit; without it the last step's slope term is missing from them
    /// (measured: 5.6e-6 of the peak instead of 3.1e-8 at t >= 1 ms on the step-like input at
    /// alpha = 0.8, `tests/stepper_orders_and_kinks.rs`). Elsewhere, and for an input with a
    /// kink here, the same as `outputs_with(x)`.
    pub fn outputs_with_slopes(&self, x: [f64; 2], slopes: [Option<f64>; 2]) -> Outputs {
        let raw = match &self.st.now.pending {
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
        if let (Some(_), Some(iv), Some(r)) = (&self.st.now.pending, &self.st.input.interval, self.responses.current()) {
            if slopes.iter().any(Option::is_some) {
                let g = self.slope_mismatch_now(x, slopes);
                let jl = (self.st.committed.n - iv.n_start) as usize;
                let q = if iv.input.ddx == [0.0, 0.0] { 2.0 } else { 3.0 };
                let dg = -q / (self.st.now.t - iv.t_a);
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

    /// [`Isolator::outputs_with`] of the scheme alone (no kink tables).
    pub(super) fn outputs_with_raw(&self, x: [f64; 2]) -> Outputs {
        if let Some(p) = &self.st.now.pending {
            // the master's end slope is not known before its next step: g = 0 until then
            return if p.x == x { p.out } else { self.pending_with(p, x, [0.0; 2]).out };
        }
        let d = [x[0] - self.st.now.x[0], x[1] - self.st.now.x[1]];
        if let Some((prov, s)) = &self.st.now.between {
            if d == [0.0, 0.0] {
                return self.st.now.out;
            }
            let moved = prov.resolve([prov.x[0] + d[0], prov.x[1] + d[1]], self.st.committed.u0);
            return self.dense_output(moved.out, *s);
        }
        let p = &self.st.params;
        let mut o = self.st.now.out;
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
        self.add_open_correction_slope(&mut jac, self.st.now.x, [None; 2]);
        jac
    }

    /// [`Isolator::feedthrough`] of the scheme alone (no kink tables).
    pub(super) fn scheme_feedthrough(&self) -> [[f64; 2]; 3] {
        let level_slope = |l: &Level, j: usize| -> Outputs {
            let dy = l.dydx[j];
            let e = |i: usize| if i == j { 1.0 } else { 0.0 };
            Outputs { f1: l.k_plus_w[0] * dy - l.kx[0] * e(0), f2: l.k_plus_w[1] * dy - l.kx[1] * e(1), y: dy }
        };
        let mut jac = [[0.0; 2]; 3];
        for j in 0..2 {
            let col = if let (Some(_), Some(iv), Some(r)) = (&self.st.now.pending, &self.st.input.interval, self.responses.current()) {
                let jl = (self.st.committed.n - iv.n_start) as usize;
                Outputs { f1: r.dfo[jl][0][j], f2: r.dfo[jl][1][j], y: r.dy[jl][j] }
            } else if let Some(p) = &self.st.now.pending {
                level_slope(p, j)
            } else if let Some((prov, s)) = &self.st.now.between {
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
        let d = [x[0] - st.now.x[0], x[1] - st.now.x[1]];
        // the sources (e, g) of the step that ends at the pending level, when it has several
        let moved = match (&st.now.pending, &st.input.interval, self.responses.current()) {
            (Some(p), Some(iv), Some(r)) => {
                let g = self.slope_mismatch_now(x, slopes);
                Some((iv.n_start, r, [x[0] - p.x[0], x[1] - p.x[1]], g))
            }
            _ => None,
        };
        let (next, u_rel) = match (&st.now.pending, &st.now.between) {
            (Some(p), _) => (Some(self.pending_with(p, x, moved.map_or([0.0; 2], |m| m.3)).out), 1.0),
            (None, Some((prov, s))) => (Some(prov.resolve([prov.x[0] + d[0], prov.x[1] + d[1]], self.st.committed.u0).out), *s),
            _ => (None, 0.0),
        };
        // nodes available: levels max(0, n-2)..=n (committed) and possibly n+1
        let open = self.open_jumps_now(x, slopes);
        let committed = (st.committed.n.min(2) + 1) as usize;
        let mut pts: [Outputs; 4] = [Outputs::default(); 4];
        let mut m = 0;
        let first = (st.committed.n + 1 - committed as u64) as f64;
        for q in &st.committed.outs[3 - committed..] {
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
            pts[m] = self.corrected(nx, (st.committed.n + 1) as f64, open);
            m += 1;
        }
        if m < 2 {
            return [Outputs::default(); 2];
        }
        // position of the current time on the node axis 0..m-1
        let u = if next.is_some() { (m - 2) as f64 + u_rel } else { (m - 1) as f64 };
        let h = st.grid.h;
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

    /// The kink tables' part of the feedthrough: right after a kink (or t0) the jumps of the
    /// higher derivatives are those of the input model of the step just done, which moves
    /// with the master's value at its end (`d x''/d e = 2/H^2`, and with the end slope
    /// `6/H^2`, `d x'''/d e = -12/H^3`; see `SlopeJumps::start_higher`).
    pub(super) fn add_open_correction_slope(&self, jac: &mut [[f64; 2]; 3], x: [f64; 2], slopes: [Option<f64>; 2]) {
        let st = &self.st;
        let Some(t) = self.kernel.kinks.as_deref() else { return };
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

    /// The end-slope mismatch `g` of the pending step for the master's values `x` and slopes
    /// at the current time (zero for an input without a slope: not known yet); what
    /// `outputs_with_slopes`, `feedthrough_with_slopes` and `output_derivatives_with_slopes`
    /// apply.
    pub(super) fn slope_mismatch_now(&self, x: [f64; 2], slopes: [Option<f64>; 2]) -> [f64; 2] {
        if slopes == [None; 2] || self.st.input.interval.is_none() || self.responses.current().is_none() {
            return [0.0; 2];
        }
        self.jumps_now(x, slopes).map_or([0.0; 2], |j| j.hermite_g(slopes.map(|d| d.is_some())))
    }

    /// `kinks::slope_jumps` of the master's sample `x`, `slopes` (`None`: not given) at
    /// the current time, the node that ends the pending step.
    pub(super) fn jumps_now(&self, x: [f64; 2], slopes: [Option<f64>; 2]) -> Option<SlopeJumps> {
        let sample = Input { x, dx: slopes.map(|d| d.unwrap_or(0.0)), ddx: [0.0; 2] };
        slope_jumps(&self.st.input, &self.st.grid, self.st.kinks.prev_jump, self.st.now.t, &sample, self.st.committed.n + 1)
    }
}
