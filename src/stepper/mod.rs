//! The long-memory time stepper: convolution-quadrature weights (`weights`), their
//! sum-of-exponentials far-history form (`soe`), and the `Isolator` itself (`isolator`).
mod interpolation;
pub mod isolator;
mod lanes;
pub mod soe;
pub mod starting_weights;
pub mod weights;

pub use isolator::{cached_kernels, Input, Isolator, IsolatorState, Memory, Outputs, Settings, MAX_HORIZON_STEPS};
