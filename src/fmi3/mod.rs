//! The FMI 3.0 ABI layer over the FMI core ([`crate::fmi`]), beside [`crate::fmi2`] and over the
//! same models, in the role of the Reference FMUs' `fmi3Functions.c`: a model implements
//! [`crate::fmi::FmuModel`] once and is exported under both standards from one library (the C
//! names differ: `fmi2*` and `fmi3*`). The core holds what both standards share — the variable
//! table, the instance with its call-sequence state, the lifecycle, the declared bounds,
//! logging, resources and the FMU state with its bytes; this module adds what FMI 3.0 says
//! differently, and imports nothing from the FMI 2.0 layer.
//!
//! - [`types`]: the standard's C types.
//! - [`table`]: the FMI 3.0 view of a variable table: scalar families `x[i]`, `x[i,j]` become
//!   array variables, structural parameters, value references unique over all types, `time`.
//! - [`export`]: the co-simulation functions and FMI 3.0's state machine (Configuration Mode,
//!   no Event Mode, no clocks); [`c_api`] exports them, `export_fmi3!` the instantiate
//!   functions for a list of models.
//! - [`xml`]: the FMI 3.0 modelDescription.xml from the same table.

#![warn(clippy::undocumented_unsafe_blocks)]

pub mod c_api;
pub mod export;
pub mod table;
pub mod types;
pub mod xml;

pub(crate) use c_api::export_fmi3;
