//! The FMI core both standards' C APIs sit on, in the shape of the Modelica Reference-FMUs (one
//! `cosimulation.c` under `fmi2Functions.c` and `fmi3Functions.c`): [`crate::fmi2`] and
//! [`crate::fmi3`] are thin ABI layers that turn their C arguments into Rust values and call
//! this module, and neither imports the other. The core names no model: each model is a small
//! file against [`FmuModel`], and the module that owns the models lists them once.
//!
//! - [`model`]: the trait and the variable table a model provides.
//! - [`settings`]: `settings!`, the declarative table of a model's settings (one line each),
//!   which generates the parameter struct, its value references, rows, get/set and checks;
//!   `fmu_enum!`, a Rust enum's FMI Enumeration type.
//! - [`instance`]: one instance, the call-sequence states, the list of models.
//! - [`cosimulation`]: the lifecycle, written once: instantiate, the experiment,
//!   Initialization Mode, doStep, terminate, reset, the FMU state, the rules of get and set.
//! - [`ffi`]: the C API's pointer contract, the pointer helpers, and the guard every exported
//!   function runs in (no panic crosses it).
//! - [`snapshot`]: the FMU state and its byte layout.
//! - [`logging`]: the importer's logger (either standard's callback), by category.
//! - [`bounds`]: the declared bounds, the step and the FMU state's times, checked from the
//!   variable table.
//! - [`files`], [`resources`]: resource files named by parameters, confined to `resources/`,
//!   and the decoding of the resource location.
//! - [`xml`]: what both modelDescription.xml writers share, and the README's variable tables.

#![warn(clippy::undocumented_unsafe_blocks)]

pub mod bounds;
pub mod cosimulation;
pub mod ffi;
pub mod files;
pub mod instance;
pub mod logging;
pub mod model;
pub mod resources;
pub mod settings;
pub mod snapshot;
pub mod xml;

pub use instance::{FmiVersion, Interface, ModelEntry};
pub use model::{
    var, Causality, Dependencies, Fmi2Variant, FmuModel, Log, ModelInfo, Resources, Start,
    StepOutcome, Variability, Variable,
};

/// The status of a call, with the numbering `fmi2Status` and `fmi3Status` share (OK 0,
/// Warning 1, Discard 2, Error 3, Fatal 4), so each ABI layer passes it on as its C integer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(i32)]
pub enum Status {
    /// fmi2OK, fmi3OK.
    Ok = 0,
    /// fmi2Warning, fmi3Warning.
    Warning = 1,
    /// fmi2Discard, fmi3Discard.
    Discard = 2,
    /// fmi2Error, fmi3Error.
    Error = 3,
    /// fmi2Fatal, fmi3Fatal.
    Fatal = 4,
}

impl Status {
    /// The C value.
    pub const fn code(self) -> i32 {
        self as i32
    }
}
