//! The FMI 3.0 co-simulation functions, written once for every model, over the core's instance
//! and lifecycle ([`crate::fmi::cosimulation`]), which both standards share. What differs is
//! here: the C signatures, value references that may name an array ([`super::table`]),
//! Configuration Mode for structural parameters, the variable dependencies, and the FMI 3.0
//! state machine, in which lario's FMUs have no Event Mode, no Intermediate Update Mode and no
//! clocks (`hasEventMode="false"`, `providesIntermediateUpdate="false"`): those functions,
//! and the Model Exchange and Scheduled Execution ones, return fmi3Error with a log line.
//!
//! Every body runs inside the core's guard ([`crate::fmi::ffi::guarded`]): a panic becomes
//! fmi3Fatal with a log line and never crosses the C boundary.
//!
//! Each function calls its layer's `guarded` in one `unsafe` block (the instance pointer is
//! part 1 of the contract); the pointer operations inside the body keep their own `unsafe`
//! blocks, each with the part of the contract it relies on, so the lint on nested `unsafe` is
//! off here.
//!
//! # Safety
//!
//! The importer keeps the C API contract of [`crate::fmi::ffi`](crate::fmi::ffi#safety), read
//! with FMI 3.0's names; each function lists the parts it relies on.

#![allow(unused_unsafe)]

mod lifecycle;
mod state;
mod unsupported;
mod values;

#[cfg(test)]
mod tests;

pub use lifecycle::*;
pub use state::*;
pub use unsupported::*;
pub use values::*;

use super::table::Table3;
use super::types::*;
use crate::fmi::ffi::{self, Component, Outcome};
use crate::fmi::instance::{Instance, State};

/// One FMI 3.0 instance: the core instance and the model's FMI 3.0 table.
pub struct Instance3 {
    /// The state both standards share.
    pub inner: Instance,
    /// The FMI 3.0 variables.
    pub table: &'static Table3,
}

impl Component for Instance3 {
    fn core(&mut self) -> &mut Instance {
        &mut self.inner
    }
}

/// The states each function may be called in (FMI 3.0 co-simulation state machine, without
/// Event Mode, Intermediate Update Mode and Reconfiguration Mode; `StepComplete` is FMI 3.0's
/// Step Mode).
mod allowed {
    use crate::fmi::instance::State::{self, *};
    pub const ANY: &[State] = &[
        Instantiated,
        ConfigurationMode,
        InitializationMode,
        StepComplete,
        Terminated,
        Error,
    ];
    pub const ENTER_CONFIGURATION: &[State] = &[Instantiated];
    pub const EXIT_CONFIGURATION: &[State] = &[ConfigurationMode];
    pub const ENTER_INIT: &[State] = &[Instantiated];
    pub const EXIT_INIT: &[State] = &[InitializationMode];
    pub const DO_STEP: &[State] = &[StepComplete];
    pub const TERMINATE: &[State] = &[StepComplete];
    // Getters are allowed in Configuration Mode too (the Reference FMUs' masks allow them
    // there): they read start values and the structural parameters set so far.
    pub const GET: &[State] = &[
        Instantiated,
        ConfigurationMode,
        InitializationMode,
        StepComplete,
        Terminated,
        Error,
    ];
    pub const SET: &[State] = &[
        Instantiated,
        ConfigurationMode,
        InitializationMode,
        StepComplete,
    ];
    pub const GET_STATE: &[State] = &[Instantiated, InitializationMode, StepComplete, Terminated];
    pub const SET_STATE: &[State] = &[
        Instantiated,
        InitializationMode,
        StepComplete,
        Terminated,
        Error,
    ];
    pub const DEPENDENCIES: &[State] =
        &[Instantiated, InitializationMode, StepComplete, Terminated];
    pub const UNSUPPORTED: &[State] = &[
        Instantiated,
        ConfigurationMode,
        InitializationMode,
        StepComplete,
        Terminated,
    ];
}

/// Runs `body` on the instance behind `c` in the core's guard, as fmi3Status.
///
/// # Safety
///
/// Part 1 of the contract holds for `c`.
unsafe fn guarded(
    c: fmi3Instance,
    function: &str,
    allowed: &[State],
    body: impl FnOnce(&mut Instance3) -> Outcome,
) -> fmi3Status {
    // SAFETY: part 1 for `c`, a `Box<Instance3>` of `instantiate_co_simulation`.
    let instance = unsafe { ffi::component::<Instance3>(c) };
    status(ffi::guarded(instance, function, allowed, body))
}
