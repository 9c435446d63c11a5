//! The long-memory time stepper of the bushing (`Isolator`). One doStep's path through the
//! modules is drawn in `docs/architecture.md`.
//!
//! - numerics without state: convolution-quadrature weights (`weights`), their
//!   sum-of-exponentials far-history form (`soe`), Lubich's starting weights
//!   (`starting_weights`), interpolation (`interpolation`), the vector widths (`lanes`);
//! - the tables of an instance (`kernel`) and of its kinks (`kink_tables`, data only), built
//!   above the stepper and handed to it (`calibration`);
//! - the state's parts and their checks (`state`), the history of an element (`memory`), one
//!   level's equations (`level`), the start-up after t0 (`start_up`), the master's samples
//!   as input model (`input_model`), sub-stepped communication intervals (`interval`), kinks
//!   (`kinks`), dense output (`dense_output`) and what a master reads (`outputs`);
//! - `isolator`: the `Isolator` that ties them, and the step.
// Comparisons are written `!(x <= bound)` on purpose: NaN fails them and is refused. Index
// loops over the two elements / lanes read as the equations they implement.
#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::needless_range_loop)]
mod calibration;
mod dense_output;
mod grid;
mod input_model;
mod interpolation;
mod interval;
pub mod isolator;
mod kernel;
pub mod kink_tables;
mod kinks;
mod lanes;
mod level;
mod memory;
mod outputs;
mod settings;
mod shared;
pub mod soe;
mod start_up;
mod state;
mod step;
mod values;
pub mod starting_weights;
pub mod weights;

pub use isolator::{Input, Isolator, Outputs};
pub use kernel::{cached_kernels, RECENT};
pub use settings::{Memory, Settings, MAX_HORIZON_STEPS, MAX_STEPS_PER_CALL};
pub use state::IsolatorState;
pub use weights::bdf_order;
