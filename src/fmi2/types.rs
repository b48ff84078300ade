//! The C types of the FMI 2.0 standard (`fmi2TypesPlatform.h`, `fmi2FunctionTypes.h`), declared
//! once, by hand, in the shape the standard froze. C enums are integer aliases because an
//! importer may pass any value; callbacks are `Option` because importers pass NULL (fmpy's
//! `stepFinished`).

#![allow(non_camel_case_types, non_upper_case_globals, non_snake_case)]

use std::ffi::{c_char, c_int, c_uint, c_void};

use crate::fmi::Status;

/// `fmi2Component`: the instance handle.
pub type fmi2Component = *mut c_void;
/// `fmi2ComponentEnvironment`: the importer's pointer passed back to its callbacks.
pub type fmi2ComponentEnvironment = *mut c_void;
/// `fmi2FMUstate`: a saved FMU state.
pub type fmi2FMUstate = *mut c_void;
/// `fmi2ValueReference`.
pub type fmi2ValueReference = c_uint;
/// `fmi2Real`.
pub type fmi2Real = f64;
/// `fmi2Integer`.
pub type fmi2Integer = c_int;
/// `fmi2Boolean`: `fmi2True` = 1, `fmi2False` = 0.
pub type fmi2Boolean = c_int;
/// `fmi2Char`.
pub type fmi2Char = c_char;
/// `fmi2String`.
pub type fmi2String = *const fmi2Char;
/// `fmi2Byte`.
pub type fmi2Byte = c_char;

/// `fmi2True`.
pub const fmi2True: fmi2Boolean = 1;
/// `fmi2False`.
pub const fmi2False: fmi2Boolean = 0;

/// `fmi2Status` (enum, 0..5).
pub type fmi2Status = c_int;
/// `fmi2OK`.
pub const fmi2OK: fmi2Status = 0;
/// `fmi2Warning`.
pub const fmi2Warning: fmi2Status = 1;
/// `fmi2Discard`.
pub const fmi2Discard: fmi2Status = 2;
/// `fmi2Error`.
pub const fmi2Error: fmi2Status = 3;
/// `fmi2Fatal`.
pub const fmi2Fatal: fmi2Status = 4;
/// `fmi2Pending`.
pub const fmi2Pending: fmi2Status = 5;

/// `fmi2Type` (enum).
pub type fmi2Type = c_int;
/// `fmi2ModelExchange`.
pub const fmi2ModelExchange: fmi2Type = 0;
/// `fmi2CoSimulation`.
pub const fmi2CoSimulation: fmi2Type = 1;

/// `fmi2StatusKind` (enum).
pub type fmi2StatusKind = c_int;
/// `fmi2DoStepStatus`.
pub const fmi2DoStepStatus: fmi2StatusKind = 0;
/// `fmi2PendingStatus`.
pub const fmi2PendingStatus: fmi2StatusKind = 1;
/// `fmi2LastSuccessfulTime`.
pub const fmi2LastSuccessfulTime: fmi2StatusKind = 2;
/// `fmi2Terminated`.
pub const fmi2Terminated: fmi2StatusKind = 3;

/// `fmi2CallbackLogger`: variadic; lario always calls it with the format `"%s"` (declared in
/// the core, whose logger calls it).
pub type fmi2CallbackLogger = crate::fmi::logging::Fmi2CallbackLogger;
/// `fmi2CallbackAllocateMemory`.
pub type fmi2CallbackAllocateMemory = unsafe extern "C" fn(nobj: usize, size: usize) -> *mut c_void;
/// `fmi2CallbackFreeMemory`.
pub type fmi2CallbackFreeMemory = unsafe extern "C" fn(obj: *mut c_void);
/// `fmi2StepFinished`.
pub type fmi2StepFinished =
    unsafe extern "C" fn(component_environment: fmi2ComponentEnvironment, status: fmi2Status);

/// `fmi2CallbackFunctions`: five fields, in the standard's order.
#[repr(C)]
#[derive(Clone, Copy)]
pub struct fmi2CallbackFunctions {
    /// Message sink; required by the standard.
    pub logger: Option<fmi2CallbackLogger>,
    /// Unused by lario (`canNotUseMemoryManagementFunctions="true"`).
    pub allocateMemory: Option<fmi2CallbackAllocateMemory>,
    /// Unused by lario.
    pub freeMemory: Option<fmi2CallbackFreeMemory>,
    /// Unused: lario's doStep is synchronous.
    pub stepFinished: Option<fmi2StepFinished>,
    /// Passed back to the logger.
    pub componentEnvironment: fmi2ComponentEnvironment,
}

/// The C value of a core status.
pub const fn status(s: Status) -> fmi2Status {
    s.code()
}
