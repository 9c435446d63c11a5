//! Solver settings: the internal step, the memory mode and the design horizon, their
//! validation against a bushing, and the number of internal steps per `max_step` that the
//! mass integration needs (`Settings::substeps`).

use super::weights::bdf_order;
use crate::elementary::powf;
use crate::error::Error;
use crate::params::Params;
use serde::{Deserialize, Serialize};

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

/// Largest number of internal steps one call of the step may take (`Isolator::step_to`, so
/// one fmi2DoStep): 1e7 steps are 0.4 to 1 s of work at 40 to 100 ns per step (README
/// "Speed"), so a master can always cancel a run within about a second; a longer
/// communication step is refused with the longest one that is accepted. A step of 1 s at the
/// default max_step of 1e-5 s takes 1e5.
pub const MAX_STEPS_PER_CALL: u64 = 10_000_000;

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
            return Err(Error::Setting { name: "max_step", value: h, allowed: "finite max_step > 0 [s]".into() });
        }
        if !(self.horizon_steps.is_finite() && self.horizon_steps >= 1e3 && self.horizon_steps <= MAX_HORIZON_STEPS) {
            return Err(Error::Setting {
                name: "horizon_steps",
                value: self.horizon_steps,
                allowed: "1e3 <= horizon_steps <= 1e15 (number of steps of max_step)".into(),
            });
        }
        if self.stability_ratio(p, h / MAX_SUBSTEPS as f64) > STABLE_OMEGA_H * STABLE_OMEGA_H {
            let h_max = self.stable_step(p);
            return Err(Error::Setting {
                name: "max_step",
                value: h,
                allowed: format!(
                    "max_step <= {:e} s for this bushing: its stiffest internal mode (omega_max^2 = (k1 + k2 + c1 (delta/h)^alpha1 + c2 (delta/h)^alpha2)/m) needs internal steps h <= {h_max:e} s, at most 1e4 of them per max_step",
                    h_max * MAX_SUBSTEPS as f64
                )
                .into(),
            });
        }
        Ok(())
    }

    /// The largest internal step that follows the bushing's stiffest mode,
    /// `(h omega_max)^2 <= STABLE_OMEGA_H^2` (the ratio grows with h: bisection in ln h).
    fn stable_step(&self, p: &Params) -> f64 {
        let lim = STABLE_OMEGA_H * STABLE_OMEGA_H;
        let (mut lo, mut hi) = (1e-300_f64, 1e300_f64);
        for _ in 0..200 {
            let mid = lo.sqrt() * hi.sqrt();
            if self.stability_ratio(p, mid) <= lim {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        lo
    }

    /// `(h omega_max)^2` at the internal step h (see [`Settings::substeps`]).
    pub(super) fn stability_ratio(&self, p: &Params, h: f64) -> f64 {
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
}
