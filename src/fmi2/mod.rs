//! The generic FMI 2.0 co-simulation export layer, in the style of the Modelica Reference-FMUs:
//! one layer for every model, each model a small file against [`model::FmuModel`].
//!
//! - [`types`]: the standard's C types, declared once.
//! - [`model`]: the trait and the variable table a model provides.
//! - [`instance`]: the call-sequence state machine, the FMU state and its byte layout.
//! - [`export`]: the 34 exported C functions; no panic crosses them.
//! - [`logging`]: the importer's logger, by category.
//! - [`resources`]: decoding `fmuResourceLocation`.
//! - [`xml`]: modelDescription.xml from the variable table.

pub mod export;
pub mod instance;
pub mod logging;
pub mod model;
pub mod resources;
pub mod types;
pub mod xml;

pub use instance::ModelEntry;
pub use model::{
    var, Causality, FmuModel, Log, ModelInfo, Resources, Start, StepOutcome, Variability, Variable,
};
