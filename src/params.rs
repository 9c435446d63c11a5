//! Physical parameters of the isolator (article Eq. 1) and their validation.
//!
//! `m y'' + P1(D)(y - x1) + P2(D)(y - x2) = 0`, `Pi(D) = ki + ci D^ai` (model.md).

use serde::{Deserialize, Serialize};
use std::fmt;

/// Parameters of the two fractional Kelvin–Voigt elements and the internal mass.
/// Field names are the FMU parameter names (so a JSON file can be fed to fmpy as
/// `start_values`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Params {
    /// internal mass [kg]
    pub m: f64,
    /// stiffness of element 1 (inner sleeve) [N/m]
    pub k1: f64,
    /// stiffness of element 2 (outer sleeve) [N/m]
    pub k2: f64,
    /// fractional damper coefficient of element 1 [N s^alpha1 / m]
    pub c1: f64,
    /// fractional damper coefficient of element 2 [N s^alpha2 / m]
    pub c2: f64,
    /// fractional order of element 1, 0 < alpha1 < 1
    pub alpha1: f64,
    /// fractional order of element 2, 0 < alpha2 < 1
    pub alpha2: f64,
}

impl Default for Params {
    /// The default bushing of model.md (reproduces the article's 1.8 ms period).
    fn default() -> Self {
        Params { m: 0.44, k1: 2.4e6, k2: 1.6e6, c1: 2.4e5, c2: 1.6e5, alpha1: 0.15, alpha2: 0.15 }
    }
}

/// A parameter outside its allowed range.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamError {
    /// parameter name (as in the FMU / JSON)
    pub name: &'static str,
    /// the rejected value
    pub value: f64,
    /// the allowed range, in words
    pub allowed: &'static str,
}

impl fmt::Display for ParamError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "parameter {} = {} is out of range: allowed {}", self.name, self.value, self.allowed)
    }
}
impl std::error::Error for ParamError {}

impl Params {
    /// Names in the order of [`Params::as_array`].
    pub const NAMES: [&'static str; 7] = ["m", "k1", "k2", "c1", "c2", "alpha1", "alpha2"];

    /// The parameters as an array, in the order of [`Params::NAMES`].
    pub fn as_array(&self) -> [f64; 7] {
        [self.m, self.k1, self.k2, self.c1, self.c2, self.alpha1, self.alpha2]
    }

    /// Inverse of [`Params::as_array`] (not validated).
    pub fn from_array(a: [f64; 7]) -> Self {
        Params { m: a[0], k1: a[1], k2: a[2], c1: a[3], c2: a[4], alpha1: a[5], alpha2: a[6] }
    }

    /// Checks every parameter; the first violation is returned, naming the parameter and
    /// the allowed range: all finite; m > 0; k1, k2 > 0; c1, c2 >= 0; 0 < alpha < 1.
    pub fn validate(&self) -> Result<(), ParamError> {
        let chk = |name: &'static str, v: f64, ok: bool, allowed: &'static str| {
            if v.is_finite() && ok { Ok(()) } else { Err(ParamError { name, value: v, allowed }) }
        };
        chk("m", self.m, self.m > 0.0, "finite m > 0 [kg]")?;
        chk("k1", self.k1, self.k1 > 0.0, "finite k1 > 0 [N/m]")?;
        chk("k2", self.k2, self.k2 > 0.0, "finite k2 > 0 [N/m]")?;
        chk("c1", self.c1, self.c1 >= 0.0, "finite c1 >= 0 [N s^alpha1/m]")?;
        chk("c2", self.c2, self.c2 >= 0.0, "finite c2 >= 0 [N s^alpha2/m]")?;
        chk("alpha1", self.alpha1, self.alpha1 > 0.0 && self.alpha1 < 1.0, "0 < alpha1 < 1")?;
        chk("alpha2", self.alpha2, self.alpha2 > 0.0 && self.alpha2 < 1.0, "0 < alpha2 < 1")?;
        Ok(())
    }

    /// Static stiffness `k0 = k1 k2 / (k1 + k2)` (article Sec. 3).
    pub fn k0(&self) -> f64 {
        self.k1 * self.k2 / (self.k1 + self.k2)
    }

    /// Static equilibrium of the internal mass: `y0 = (k1 x1 + k2 x2)/(k1 + k2)` (model.md).
    pub fn equilibrium_y(&self, x1: f64, x2: f64) -> f64 {
        (self.k1 * x1 + self.k2 * x2) / (self.k1 + self.k2)
    }

    /// The static equilibrium with the sleeves at `x1`, `x2`: `[F1, F2, y]` with
    /// `F1 = k1 (y0 - x1) = k0 (x2 - x1)`, `F2 = -F1` (no force on the mass) and
    /// `y0 = equilibrium_y(x1, x2)`. The one place the formula is written: the exact
    /// reference, the stepper's initial state and the FMU before initialization use it.
    pub fn equilibrium(&self, x1: f64, x2: f64) -> [f64; 3] {
        let f1 = self.k0() * (x2 - x1);
        [f1, -f1, self.equilibrium_y(x1, x2)]
    }

    /// Parameters with element 1 and element 2 swapped (K12 is invariant under this).
    pub fn swapped(&self) -> Self {
        Params { m: self.m, k1: self.k2, k2: self.k1, c1: self.c2, c2: self.c1, alpha1: self.alpha2, alpha2: self.alpha1 }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn default_is_valid_and_k0() {
        let p = Params::default();
        p.validate().unwrap();
        assert!((p.k0() - 9.6e5).abs() < 1e-6);
    }
    #[test]
    fn each_violation_names_the_parameter() {
        let base = Params::default();
        type Violation = (&'static str, fn(&mut Params));
        let cases: [Violation; 9] = [
            ("m", |p| p.m = 0.0),
            ("k1", |p| p.k1 = -1.0),
            ("k2", |p| p.k2 = f64::NAN),
            ("c1", |p| p.c1 = -1e-3),
            ("c2", |p| p.c2 = f64::INFINITY),
            ("alpha1", |p| p.alpha1 = 1.0),
            ("alpha2", |p| p.alpha2 = 0.0),
            ("alpha1", |p| p.alpha1 = -0.5),
            ("m", |p| p.m = f64::NEG_INFINITY),
        ];
        for (name, f) in cases {
            let mut p = base;
            f(&mut p);
            let e = p.validate().unwrap_err();
            assert_eq!(e.name, name);
            assert!(e.to_string().contains(name) && e.to_string().contains("allowed"));
        }
    }
}
