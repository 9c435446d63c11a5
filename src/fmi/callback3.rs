//! The importer's FMI 3.0 intermediate-update callback as an instance keeps it (used by
//! `instance.rs`, which creates it, and `intermediate.rs`, which calls it).

use super::types3::*;
use super::vars::N_INPUTS;

/// The importer's intermediate-update callback and what it may do while it runs.
pub struct Callback {
    pub f: unsafe extern "C" fn(fmi3InstanceEnvironment, fmi3Float64, fmi3Boolean, fmi3Boolean, fmi3Boolean, fmi3Boolean, *mut fmi3Boolean, *mut fmi3Float64),
    pub env: fmi3InstanceEnvironment,
    /// the current call allows fmi3Set{VariableType} of inputs
    pub set_requested: bool,
    /// the current call allows fmi3Get{VariableType} and fmi3GetOutputDerivatives
    pub get_allowed: bool,
    /// callbacks made since the instance was created (a test's and a benchmark's figure)
    pub calls: u64,
    /// the inputs at the start of the current piece, and which inputs the importer set in
    /// the current callback (fmi3SetFloat64 marks them)
    pub start_inputs: [f64; N_INPUTS],
    pub inputs_set: [bool; N_INPUTS],
}

// SAFETY: the callback and its environment are the importer's; FMI 3.0 lets an instance be
// used by one thread at a time, which is all that moving it between threads needs.
unsafe impl Send for Callback {}
