//! The long-memory time stepper: convolution-quadrature weights (`weights`), their
//! sum-of-exponentials far-history form (`soe`), and the `Isolator` itself (`isolator`).
// Comparisons are written `!(x <= bound)` on purpose: NaN fails them and is refused. Index
// loops over the two elements / lanes read as the equations they implement.
#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::needless_range_loop)]
mod interpolation;
pub mod kink_tables;
pub mod isolator;
mod lanes;
pub mod soe;
pub mod starting_weights;
pub mod weights;

pub use isolator::{cached_kernels, Input, Isolator, IsolatorState, Memory, Outputs, Settings, MAX_HORIZON_STEPS};
