//! The master's samples against the input model of the step that led to them: the value
//! and slope mismatches at a node (`slope_jumps`, `SlopeJumps`), the model's higher
//! derivatives (`StepModel`), and the end-slope mismatch `g` of the Hermite model.

use super::kink_tables::{Higher, PARTS};
use super::kinks::*;
use super::isolator::*;

/// What [`Isolator::slope_jumps`] finds at a node.
pub(super) struct SlopeJumps {
    /// the master's slope minus the input model's end slope, per input
    pub(super) jumps: [f64; 2],
    /// the jumps that are kinks (zero for the others)
    pub(super) kink: [f64; 2],
    pub(super) any: bool,
    /// the master's sample at the step's start already gave its end value (`e` = 0 to
    /// rounding, RAMP_REL): it declared the input linear over the step (a master that sends
    /// secant slopes), which the end slope must not bend
    pub(super) ramp: [bool; 2],
    /// the step's input model (for its higher derivatives, `SlopeJumps::start_higher`)
    pub(super) model: StepModel,
}

/// What the higher derivatives of a step's input model `T + e s^q + g H (s^{q+1} - s^q)`
/// (`interval_response`) need: the end-value mismatch `e`, the sample's `x''` at the start,
/// `q` and `1/H`.
#[derive(Clone, Copy)]
pub(super) struct StepModel {
    pub(super) e: [f64; 2],
    pub(super) ddx: [f64; 2],
    pub(super) q: f64,
    pub(super) inv_h: f64,
}

impl StepModel {
    /// `x''`, `x'''` at the step's start without the end-slope term: `x''_a + 2 e / H^2` and
    /// 0 (q = 2), `x''_a` and `6 e / H^3` (q = 3).
    pub(super) fn start(&self) -> Higher {
        let (d, _) = self.per_e();
        [[0, 1].map(|i| self.ddx[i] + d[0] * self.e[i]), [0, 1].map(|i| d[1] * self.e[i])]
    }

    /// `x''`, `x'''` at the step's end without the end-slope term (a kink there):
    /// `x''_a + q (q - 1) e / H^2`, and 0 (q = 2) or `6 e / H^3` (q = 3).
    pub(super) fn end(&self) -> Higher {
        let (h1, h2) = (self.inv_h, self.inv_h * self.inv_h);
        let third = if self.q == 2.0 { [0.0; 2] } else { [0, 1].map(|i| 6.0 * self.e[i] * h2 * h1) };
        [[0, 1].map(|i| self.ddx[i] + self.q * (self.q - 1.0) * self.e[i] * h2), third]
    }

    /// The end-slope term's part of `x''`, `x'''` at the start per unit `g`: `-2/H`, `6/H^2`
    /// (q = 2), `0`, `-6/H^2` (q = 3).
    pub(super) fn per_g(&self) -> [f64; PARTS - 1] {
        let h2 = self.inv_h * self.inv_h;
        if self.q == 2.0 {
            [-2.0 * self.inv_h, 6.0 * h2]
        } else {
            [0.0, -6.0 * h2]
        }
    }

    /// `d start / d e` (2/H^2, 0 for q = 2; 0, 6/H^3 for q = 3) and `d g / d e` (`-q/H`).
    pub(super) fn per_e(&self) -> ([f64; PARTS - 1], f64) {
        let h2 = self.inv_h * self.inv_h;
        let d = if self.q == 2.0 { [2.0 * h2, 0.0] } else { [0.0, 6.0 * h2 * self.inv_h] };
        (d, -self.q * self.inv_h)
    }
}

impl SlopeJumps {
    /// The end-slope mismatch of the Hermite model: the jump, for the inputs whose slope at
    /// the end is `known`, without a kink there and not declared linear (`ramp`).
    pub(super) fn hermite_g(&self, known: [bool; 2]) -> [f64; 2] {
        [0, 1].map(|i| if known[i] && self.kink[i] == 0.0 && !self.ramp[i] { self.jumps[i] } else { 0.0 })
    }

    /// The second and third derivatives of the step's input model at its start
    /// (`interval_response`'s model; with order 1 and the end slope the cubic Hermite's,
    /// without it the quadratic's; with order 2 the master's `x''_a` and the quartic's
    /// third derivative).
    pub(super) fn start_higher(&self, known: [bool; 2]) -> Higher {
        let g = self.hermite_g(known);
        let (start, per_g) = (self.model.start(), self.model.per_g());
        [0, 1].map(|p| [0, 1].map(|i| start[p][i] + per_g[p] * g[i]))
    }
}

/// [`SlopeJumps::ramp`]: `|e| <= RAMP_REL (|x_a| + |x_b| + |x'_a H|)`. A secant slope leaves
/// e at rounding (~1e-16 of that); an exact derivative leaves `x'' H^2 / 2`, ~1e-3 of it at
/// 550 Hz and H = 1e-5 s.
pub const RAMP_REL: f64 = 1e-10;

impl Isolator {
    /// The end-slope mismatch `g` of the pending step for the master's values `x` and slopes
    /// at the current time (zero for an input without a slope: not known yet); what
    /// `outputs_with_slopes`, `feedthrough_with_slopes` and `output_derivatives_with_slopes`
    /// apply.
    pub(super) fn slope_mismatch_now(&self, x: [f64; 2], slopes: [Option<f64>; 2]) -> [f64; 2] {
        if slopes == [None; 2] || self.st.input.interval.is_none() || self.resp().is_none() {
            return [0.0; 2];
        }
        self.jumps_now(x, slopes).map_or([0.0; 2], |j| j.hermite_g(slopes.map(|d| d.is_some())))
    }

    /// [`Isolator::slope_jumps`] of the master's sample `x`, `slopes` (`None`: not given) at
    /// the current time, the node that ends the pending step.
    pub(super) fn jumps_now(&self, x: [f64; 2], slopes: [Option<f64>; 2]) -> Option<SlopeJumps> {
        let sample = Input { x, dx: slopes.map(|d| d.unwrap_or(0.0)), ddx: [0.0; 2] };
        self.slope_jumps(self.st.now.t, &sample, self.st.committed.n + 1)
    }

    /// The slope jumps of the master's sample `sample` at the node `t_b` of level `n` against
    /// the input model of the step that led there, and which of them are kinks (see
    /// [`Isolator::detect_kink`]); `None` off the grid, at t0 or without a step before.
    // inlined into the step compiled for the vector width (`advance_at`)
    #[inline(always)]
    pub(super) fn slope_jumps(&self, t_b: f64, sample: &Input, n: u64) -> Option<SlopeJumps> {
        let (t_a, prev) = self.st.input.last.as_ref()?;
        let t_a = *t_a;
        let node = self.grid_time(n);
        if n == 0 || (t_b - node).abs() > snap_tolerance(self.st.grid.h, t_b) {
            return None;
        }
        let hc = t_b - t_a;
        let inv_hc = 1.0 / hc;
        let q = if prev.ddx == [0.0, 0.0] { 2.0 } else { 3.0 };
        let model = StepModel { e: [0.0; 2], ddx: prev.ddx, q, inv_h: inv_hc };
        let mut out = SlopeJumps { jumps: [0.0; 2], kink: [0.0; 2], any: false, ramp: [false; 2], model };
        let prev_jump = self.st.kinks.prev_jump;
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
    pub(super) fn end_slope_mismatch(&self, found: &Option<SlopeJumps>) -> [f64; 2] {
        if self.st.input.interval.is_none() || self.resp().is_none() {
            return [0.0; 2];
        }
        found.as_ref().map_or([0.0; 2], |j| j.hermite_g([true; 2]))
    }
}
