//! The generic FMI 2.0 co-simulation export layer, in the style of the Modelica Reference-FMUs:
//! one layer for every model, each model a small file against [`model::FmuModel`]. The layer
//! does not know which models exist: the module that owns them lists them once in
//! `export_fmi2!`, which generates the exported C functions over that list.
//!
//! - [`types`]: the standard's C types, declared once.
//! - [`model`]: the trait and the variable table a model provides.
//! - [`instance`]: the call-sequence state machine, the FMU state and its byte layout.
//! - [`export`]: the 34 FMI functions, generic over the models, with the C API's pointer
//!   contract; `export_fmi2!` exports them for a list of models. No panic crosses them.
//! - [`logging`]: the importer's logger, by category.
//! - [`bounds`]: the declared bounds, the step and the FMU state's times, checked from the
//!   variable table.
//! - [`files`]: resource files named by parameters, confined to `resources/`.
//! - [`resources`]: decoding `fmuResourceLocation`.
//! - [`xml`]: modelDescription.xml from the variable table.
//!
//! The FMI 3.0 layer ([`crate::fmi3`]) reuses the table, the instance, the bounds, the logger
//! (with FMI 3.0's callback), the resources and the FMU state from here; the one FMI 3.0 state
//! this layer never enters is [`instance::State::ConfigurationMode`].

#![warn(clippy::undocumented_unsafe_blocks)]

pub mod bounds;
pub mod export;
pub mod files;
pub mod instance;
pub mod logging;
pub mod model;
pub mod resources;
pub mod types;
pub mod xml;

pub(crate) use export::export_fmi2;
pub use instance::ModelEntry;
pub use model::{
    var, Causality, Dependencies, FmuModel, Log, ModelInfo, Resources, Start, StepOutcome,
    Variability, Variable,
};
