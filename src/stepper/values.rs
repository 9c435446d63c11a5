//! The values that cross the stepper's interface: the master's input sample ([`Input`]) and
//! the outputs ([`Outputs`]).

use serde::{Deserialize, Serialize};

/// Sleeve displacements at the start of a step and their first and second time
/// derivatives: over the step the inputs are the Taylor polynomial
/// `x(t) = x + dx (t - t_s) + ddx (t - t_s)^2 / 2` (held inputs: `dx = ddx = 0`).
#[derive(Clone, Copy, Debug, PartialEq, Default, Serialize, Deserialize)]
pub struct Input {
    pub x: [f64; 2],
    pub dx: [f64; 2],
    pub ddx: [f64; 2],
}

impl Input {
    /// The Taylor polynomial at `tau` after the sample's time.
    #[inline(always)]
    pub fn at(&self, tau: f64) -> [f64; 2] {
        [self.x[0] + tau * (self.dx[0] + 0.5 * tau * self.ddx[0]), self.x[1] + tau * (self.dx[1] + 0.5 * tau * self.ddx[1])]
    }
}

/// Forces on the sleeves and displacement of the internal mass.
#[derive(Clone, Copy, Debug, PartialEq, Default, Serialize, Deserialize)]
pub struct Outputs {
    pub f1: f64,
    pub f2: f64,
    pub y: f64,
}
