//! The FMI 2.0 common and co-simulation functions, written once for every model, and
//! `export_fmi2!` (below), which exports them under the standard's unprefixed C names (fmpy
//! resolves all 34) for a list of models given by the module that owns them. Each function
//! turns its C arguments into Rust values and calls the core ([`crate::fmi::cosimulation`])
//! inside the core's guard ([`crate::fmi::ffi::guarded`]): a failure is a logged fmi2Error, a
//! panic fmi2Fatal, and neither crosses the C boundary. `instantiate` receives the list of
//! models and picks the entry whose GUID the importer passed; every other function finds it
//! through its instance.
//!
//! Each function calls its layer's `guarded` in one `unsafe` block (the instance pointer is
//! part 1 of the contract); the pointer operations inside the body keep their own `unsafe`
//! blocks, each with the part of the contract it relies on, so the lint on nested `unsafe` is
//! off here.
//!
//! # Safety
//!
//! The importer keeps the C API contract of [`crate::fmi::ffi`](crate::fmi::ffi#safety); each
//! function lists the parts it relies on.

#![allow(unused_unsafe)]

use std::ffi::c_char;
use std::ptr;

use crate::fmi::cosimulation as core;
use crate::fmi::ffi::{self, c_str, error, out_value, slice, slice_mut, Failure, Outcome};
use crate::fmi::instance::{FmiVersion, Instance, ModelEntry, State};
use crate::fmi::logging::Logger;
use crate::fmi::model::{Resources, VarType};
use crate::fmi::resources::resources_from_uri;
use crate::fmi::Status;

use super::types::*;

/// The allowed states of each function (FMI 2.0 standard, co-simulation state machine).
mod allowed {
    use crate::fmi::instance::State::{self, *};
    pub const SETUP: &[State] = &[Instantiated];
    pub const ENTER_INIT: &[State] = &[Instantiated];
    pub const EXIT_INIT: &[State] = &[InitializationMode];
    pub const TERMINATE: &[State] = &[StepComplete, StepFailed];
    pub const RESET: &[State] = &[
        Instantiated,
        InitializationMode,
        StepComplete,
        StepFailed,
        Terminated,
        Error,
    ];
    pub const GET: &[State] = &[
        InitializationMode,
        StepComplete,
        StepFailed,
        Terminated,
        Error,
    ];
    pub const SET: &[State] = &[Instantiated, InitializationMode, StepComplete];
    pub const GET_STATE: &[State] = &[
        Instantiated,
        InitializationMode,
        StepComplete,
        StepFailed,
        Terminated,
    ];
    pub const SET_STATE: &[State] = &[
        Instantiated,
        InitializationMode,
        StepComplete,
        StepFailed,
        Terminated,
        Error,
    ];
    pub const DO_STEP: &[State] = &[StepComplete];
    pub const STATUS: &[State] = &[StepComplete, StepFailed, Terminated, Error];
    pub const DEBUG_LOGGING: &[State] = &[
        Instantiated,
        InitializationMode,
        StepComplete,
        StepFailed,
        Terminated,
        Error,
    ];
    pub const UNSUPPORTED: &[State] = &[
        Instantiated,
        InitializationMode,
        StepComplete,
        StepFailed,
        Terminated,
    ];
}

/// Runs `body` on the instance behind `c` in the core's guard, as fmi2Status.
///
/// # Safety
///
/// Part 1 of the contract holds for `c`.
unsafe fn guarded(
    c: fmi2Component,
    function: &str,
    allowed: &[State],
    body: impl FnOnce(&mut Instance) -> Outcome,
) -> fmi2Status {
    // SAFETY: part 1 for `c`, a `Box<Instance>` of `instantiate`.
    let instance = unsafe { ffi::component::<Instance>(c) };
    status(ffi::guarded(instance, function, allowed, body))
}

mod exported;
mod lifecycle;
mod state;
mod stepping;
mod values;

pub(crate) use exported::export_fmi2;
pub(crate) use lifecycle::*;
pub(crate) use state::*;
pub(crate) use stepping::*;
pub(crate) use values::*;

#[cfg(test)]
mod tests;
