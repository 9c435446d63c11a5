//! The internal grid `t_n = t0 + n h`: its step (chosen by the first communication step,
//! `Grid::first_step`), the coefficients `c_i h^{-a_i}` that depend on it, node times from
//! integers (nothing accumulates) and the snapping tolerance of the master's points.

use crate::elementary::powf;
use crate::params::Params;
use crate::tolerances::{GRID_SNAP, GRID_SNAP_MAX, GRID_SNAP_TIME_REL};
use serde::{Deserialize, Serialize};

/// The internal grid of an instance.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub(super) struct Grid {
    /// start time [s]
    pub(super) t0: f64,
    /// internal grid step h (<= max_step; fixed by the first communication step)
    pub(super) h: f64,
    /// `c_i h^{-a_i}`
    pub(super) ch: [f64; 2],
    /// internal steps per max_step (`Settings::substeps`)
    pub(super) substeps: u64,
}

/// Snapping tolerance of the grid: a time within this of grid node is on it. Masters' points
/// carry rounding: relative to the step (`GRID_SNAP h`) and to the time itself
/// (`GRID_SNAP_TIME_REL |t|`: `t += H` accumulated over many steps, `t0 + n H` at a large
/// start time); capped at `GRID_SNAP_MAX h`, beyond which a point is genuinely between nodes.
#[inline]
pub(super) fn snap_tolerance(h: f64, t: f64) -> f64 {
    (GRID_SNAP * h + GRID_SNAP_TIME_REL * t.abs()).min(GRID_SNAP_MAX * h)
}

/// `[c1 h^{-a1}, c2 h^{-a2}]`
pub(super) fn ch(p: &Params, h: f64) -> [f64; 2] {
    [p.c1 * powf(h, -p.alpha1), p.c2 * powf(h, -p.alpha2)]
}

impl Grid {
    /// The grid of an instance at `t0` with `substeps` internal steps per `max_step`.
    pub(super) fn new(p: &Params, t0: f64, max_step: f64, substeps: u64) -> Grid {
        let h = max_step / substeps as f64;
        Grid { t0, h, ch: ch(p, h), substeps }
    }

    /// Time of grid level n.
    #[inline(always)]
    pub(super) fn time(&self, n: u64) -> f64 {
        self.t0 + n as f64 * self.h
    }

    /// The snapping tolerance at time `t` ([`snap_tolerance`]).
    #[inline(always)]
    pub(super) fn snap(&self, t: f64) -> f64 {
        snap_tolerance(self.h, t)
    }

    /// The grid step `h` and what depends on it.
    pub(super) fn set_step(&mut self, p: &Params, h: f64) {
        self.h = h;
        self.ch = ch(p, h);
    }

    /// The grid step for a first communication step `dt`. The base step is
    /// `hb = max_step / substeps`. A first step that is a multiple of `hb` up to rounding
    /// ([`snap_tolerance`]) keeps `h = hb`, so the grid does not depend on how the master
    /// rounds its first point; otherwise the largest `h = dt / k <= hb` (k integer) that is at
    /// least `hb / 2`, so a master with a constant step that is not a multiple of `hb` still
    /// has every point on the grid; otherwise `hb`.
    pub(super) fn first_step(&self, max_step: f64, dt: f64) -> f64 {
        let hb = max_step / self.substeps as f64;
        let k = (dt / hb).round();
        if k >= 1.0 && (dt - k * hb).abs() <= snap_tolerance(hb, self.t0 + dt) {
            return hb;
        }
        let h = dt / (dt / hb).ceil().max(1.0);
        if h >= 0.5 * hb && h <= hb {
            h
        } else {
            hb
        }
    }
}
