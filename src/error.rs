//! The library's error type: every failure is a value that says what is wrong.

use crate::params::ParamError;
use crate::poles::PoleError;
use std::borrow::Cow;
use std::fmt;

/// Errors of the time stepper and of the analysis functions.
#[derive(Debug, Clone, PartialEq)]
pub enum Error {
    /// a physical parameter out of range
    Param(ParamError),
    /// a solver setting out of range
    Setting { name: &'static str, value: f64, allowed: Cow<'static, str> },
    /// a non-finite or otherwise unusable input value
    Input { name: &'static str, value: f64, allowed: &'static str },
    /// a step that cannot be taken (dt <= 0, non-finite, past the design horizon, ...)
    Step { dt: f64, reason: String },
    /// the pole computation failed
    Pole(PoleError),
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::Param(e) => write!(f, "{e}"),
            Error::Setting { name, value, allowed } => {
                write!(f, "setting {name} = {} is out of range: allowed {allowed}", num(*value))
            }
            Error::Input { name, value, allowed } => {
                write!(f, "input {name} = {} is not usable: allowed {allowed}", num(*value))
            }
            Error::Step { dt, reason } => write!(f, "step of {} s rejected: {reason}", num(*dt)),
            Error::Pole(e) => write!(f, "{e}"),
        }
    }
}
impl std::error::Error for Error {}

/// A number for a message: integers as such ("0", "3"), others in Rust's shortest form
/// ("0.15", "1e-5", "1e300"), never hundreds of digits.
pub fn num(v: f64) -> String {
    if v == v.trunc() && v.abs() < 1e15 {
        format!("{v}")
    } else {
        format!("{v:?}")
    }
}

impl From<ParamError> for Error {
    fn from(e: ParamError) -> Self { Error::Param(e) }
}
impl From<PoleError> for Error {
    fn from(e: PoleError) -> Self { Error::Pole(e) }
}
