//! The error of an FMI call, and helpers for building its message off the hot path.

use crate::elementary::{log10, powf};

/// An error of an FMI call: the text to log and whether the instance must enter the Error
/// state (internal failures) or stays as it was (rejected arguments: nothing was changed).
#[derive(Debug, Clone, PartialEq)]
pub struct FmiError {
    pub msg: String,
    pub enter_error_state: bool,
}

impl FmiError {
    /// A rejected argument: the instance is unchanged and stays usable.
    pub fn arg(msg: impl Into<String>) -> Self {
        FmiError { msg: msg.into(), enter_error_state: false }
    }
    /// A failure that leaves the instance unusable until fmi2Reset or fmi2SetFMUstate.
    pub fn internal(msg: impl Into<String>) -> Self {
        FmiError { msg: msg.into(), enter_error_state: true }
    }
}

pub type FmiResult<T> = Result<T, FmiError>;

/// A rejected argument whose message is built only when it happens (off the hot path of the
/// function that checks it).
#[cold]
#[inline(never)]
pub(crate) fn arg_error(msg: impl FnOnce() -> String) -> FmiError {
    FmiError::arg(msg())
}

/// `x > 0` rounded up to 3 significant digits (a suggested value that works when printed
/// with `{:.3e}`).
pub(crate) fn round_up(x: f64) -> f64 {
    let e = powf(10f64, log10(x).floor() - 2.0);
    (x / e).ceil() * e
}
