//! The master's samples as the input model of the steps ([`InputModel`]): the sample each
//! step started with and the interval it made, what a sample at a node finds against the
//! model of the step that led there ([`SlopeJumps`], found by `kinks::slope_jumps`) and the
//! model's higher derivatives ([`StepModel`]).

use super::interval::Interval;
use super::kink_tables::{Higher, PARTS};
use super::values::Input;
use serde::{Deserialize, Serialize};

/// The master's samples as the input model of the steps uses them.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub(super) struct InputModel {
    /// the last communication interval when it holds several internal levels: corrected to
    /// the master's next sample (`interval::apply_interval`)
    pub(super) interval: Option<Interval>,
    /// the sample the current communication step started with, and its start time
    pub(super) last: Option<(f64, Input)>,
}

/// What `kinks::slope_jumps` finds at a node.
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
/// (`IntervalResponse::compute`) need: the end-value mismatch `e`, the sample's `x''` at the start,
/// `q` and `1/H` (`inv_hc`).
#[derive(Clone, Copy)]
pub(super) struct StepModel {
    pub(super) e: [f64; 2],
    pub(super) ddx: [f64; 2],
    pub(super) q: f64,
    pub(super) inv_hc: f64,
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
        let (h1, h2) = (self.inv_hc, self.inv_hc * self.inv_hc);
        let third = if self.q == 2.0 { [0.0; 2] } else { [0, 1].map(|i| 6.0 * self.e[i] * h2 * h1) };
        [[0, 1].map(|i| self.ddx[i] + self.q * (self.q - 1.0) * self.e[i] * h2), third]
    }

    /// The end-slope term's part of `x''`, `x'''` at the start per unit `g`: `-2/H`, `6/H^2`
    /// (q = 2), `0`, `-6/H^2` (q = 3).
    pub(super) fn per_g(&self) -> [f64; PARTS - 1] {
        let h2 = self.inv_hc * self.inv_hc;
        if self.q == 2.0 {
            [-2.0 * self.inv_hc, 6.0 * h2]
        } else {
            [0.0, -6.0 * h2]
        }
    }

    /// `d start / d e` (2/H^2, 0 for q = 2; 0, 6/H^3 for q = 3) and `d g / d e` (`-q/H`).
    pub(super) fn per_e(&self) -> ([f64; PARTS - 1], f64) {
        let h2 = self.inv_hc * self.inv_hc;
        let d = if self.q == 2.0 { [2.0 * h2, 0.0] } else { [0.0, 6.0 * h2 * self.inv_hc] };
        (d, -self.q * self.inv_hc)
    }
}

impl SlopeJumps {
    /// The end-slope mismatch of the Hermite model: the jump, for the inputs whose slope at
    /// the end is `known`, without a kink there and not declared linear (`ramp`).
    pub(super) fn hermite_g(&self, known: [bool; 2]) -> [f64; 2] {
        [0, 1].map(|i| if known[i] && self.kink[i] == 0.0 && !self.ramp[i] { self.jumps[i] } else { 0.0 })
    }

    /// The second and third derivatives of the step's input model at its start
    /// (`IntervalResponse::compute`'s model; with order 1 and the end slope the cubic Hermite's,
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
