//! The FMI 2.0 common and co-simulation functions, written once for every model, and
//! `export_fmi2!` (below), which exports them under the standard's unprefixed C names (fmpy
//! resolves all 34, fmi2-notes.md §1.2) for a list of models given by the module that owns
//! them. The generic functions here know models only as [`ModelEntry`] values: `instantiate`
//! receives the list and picks the entry whose GUID the importer passed; every other function
//! finds it through its instance.
//!
//! Every body runs inside `guarded` (or, for fmi2Instantiate and fmi2FreeInstance, its own
//! `catch_unwind`): a panic becomes fmi2Fatal with a log line and never crosses the C boundary.
//!
//! # Safety
//!
//! The C API trusts its caller, the importer, with the pointer rules the FMI 2.0 standard
//! implies. Each exported function lists the parts it relies on; each `unsafe` operation here
//! says which part makes it sound.
//!
//! 1. **Instance.** An `fmi2Component` argument is NULL or a value that fmi2Instantiate of
//!    this library returned and that has not yet been passed to fmi2FreeInstance. One instance
//!    is used by one call at a time (calls on different instances may run concurrently).
//! 2. **Strings.** Every `fmi2String` argument, and each `fmi2String` in an input array, is
//!    NULL or points at a NUL-terminated string that stays unchanged during the call.
//! 3. **Arrays.** A pointer that comes with a length (`vr`/`value` with `nvr`, `categories`
//!    with `nCategories`, `serializedState` with `size`) is NULL or points at that many
//!    elements that are valid for the call: initialized and readable for an input array,
//!    writable for an output array, and an output array overlaps no other argument. (A NULL
//!    pointer with a nonzero length is refused with fmi2Error, not dereferenced.)
//! 4. **Single out-values.** The `value` of the status functions, the `size` of
//!    fmi2SerializedFMUstateSize and the `FMUstate` slot of fmi2GetFMUstate,
//!    fmi2FreeFMUstate and fmi2DeSerializeFMUstate are NULL (refused with fmi2Error) or valid
//!    for reading and writing one value during the call, overlapping no other argument.
//! 5. **FMU states.** An `fmi2FMUstate`, passed by value or held in an `FMUstate` slot, is
//!    NULL or a state that fmi2GetFMUstate or fmi2DeSerializeFMUstate of this library made
//!    and that fmi2FreeFMUstate has not freed, and no other call uses it at the same time. (A
//!    state of another model of this library is refused by its GUID, not misread.)
//! 6. **Callbacks.** The `functions` argument of fmi2Instantiate is NULL or points at an
//!    `fmi2CallbackFunctions` readable during the call. Its `logger`, when not NULL, is a
//!    function with the standard's variadic signature that accepts its `componentEnvironment`
//!    and may be called from any call on the instance until fmi2FreeInstance returns.
//!
//! In return: an `fmi2Component` stays valid until fmi2FreeInstance; the strings fmi2GetString
//! hands out stay valid until the next fmi2GetString or fmi2FreeInstance on that instance;
//! fmi2GetTypesPlatform and fmi2GetVersion return static strings.

use std::ffi::{c_char, CStr};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::ptr;

use super::bounds::{check_declared_bounds, check_step_advances};
use super::instance::{DynModel, Instance, ModelEntry, Snapshot, State};
use super::logging::{to_c_string, Logger};
use super::model::{Causality, Resources, StepOutcome, VarType, Variability};
use super::resources::resources_from_uri;
use super::types::*;

/// Relative and absolute tolerance of the communication-point check (fmi2DoStep).
const TIME_TOLERANCE: f64 = 1e-9;

/// The allowed states of each function (FMI 2.0 standard, co-simulation state machine).
mod allowed {
    use super::State::{self, *};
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

/// Why a call failed; the message goes to the log.
pub(crate) enum Failure {
    /// Logged, fmi2Error, the instance goes to the error state.
    Error(String),
    /// Logged, fmi2Error, the state is kept (functions the model does not support).
    Unsupported(String),
}

pub(crate) type Outcome = Result<fmi2Status, Failure>;

pub(crate) fn error<T>(message: impl Into<String>) -> Result<T, Failure> {
    Err(Failure::Error(message.into()))
}

/// The instance behind `c`, or `None` for NULL.
///
/// # Safety
///
/// Part 1 of the contract holds for `c`, and the reference is used only during the current
/// call.
unsafe fn instance<'a>(c: fmi2Component) -> Option<&'a mut Instance> {
    // SAFETY: by part 1, a non-NULL `c` is the `Box<Instance>` that `instantiate` leaked and
    // nothing else uses it during this call, so a unique reference to it is sound.
    unsafe { (c as *mut Instance).as_mut() }
}

/// Runs `body` on `instance` after the NULL and call-sequence checks, and turns failures and
/// panics into logged statuses.
fn guarded(
    instance: Option<&mut Instance>,
    function: &str,
    allowed: &[State],
    body: impl FnOnce(&mut Instance) -> Outcome,
) -> fmi2Status {
    let Some(instance) = instance else {
        return fmi2Error;
    };
    let result = catch_unwind(AssertUnwindSafe(|| {
        if !allowed.contains(&instance.state) {
            let message = format!(
                "illegal call sequence: {function} in state {}",
                instance.state.name()
            );
            instance.logger.error(&message);
            if instance.state != State::Fatal {
                instance.state = State::Error;
            }
            return fmi2Error;
        }
        match body(instance) {
            Ok(status) => status,
            Err(Failure::Error(message)) => {
                instance.logger.error(&format!("{function}: {message}"));
                instance.state = State::Error;
                fmi2Error
            }
            Err(Failure::Unsupported(message)) => {
                instance.logger.error(&format!("{function}: {message}"));
                fmi2Error
            }
        }
    }));
    match result {
        Ok(status) => status,
        Err(payload) => {
            let what = panic_text(&payload);
            // The instance may be half-updated; only the state and logger are touched.
            let _ = catch_unwind(AssertUnwindSafe(|| {
                instance.state = State::Fatal;
                instance.logger.log(
                    fmi2Fatal,
                    "logStatusError",
                    &format!(
                        "{function}: internal error (panic): {what}; the instance cannot continue"
                    ),
                );
            }));
            fmi2Fatal
        }
    }
}

pub(crate) fn panic_text(payload: &Box<dyn std::any::Any + Send>) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".into())
}

/// The UTF-8 text of a C string, or `None` for NULL or invalid UTF-8.
///
/// # Safety
///
/// Part 2 of the contract holds for `text`, for the lifetime `'a` the caller picks (at most
/// the current call).
pub(crate) unsafe fn c_str<'a>(text: fmi2String) -> Option<&'a str> {
    if text.is_null() {
        None
    } else {
        // SAFETY: part 2: a non-NULL `text` is NUL-terminated and unchanged during the call.
        unsafe { CStr::from_ptr(text) }.to_str().ok()
    }
}

/// An input array of the importer as a slice; NULL with a nonzero length is an error.
///
/// # Safety
///
/// Part 3 of the contract holds for `data` and `n` (an input array), for the lifetime `'a` the
/// caller picks (at most the current call).
pub(crate) unsafe fn slice<'a, T>(data: *const T, n: usize) -> Result<&'a [T], Failure> {
    if n == 0 {
        return Ok(&[]);
    }
    if data.is_null() {
        return error("an array argument is NULL while its length is not zero");
    }
    // SAFETY: part 3: a non-NULL input array holds `n` initialized elements, readable during
    // the call.
    Ok(unsafe { std::slice::from_raw_parts(data, n) })
}

/// An output array of the importer as a slice; NULL with a nonzero length is an error.
///
/// # Safety
///
/// Part 3 of the contract holds for `data` and `n` (an output array), for the lifetime `'a` the
/// caller picks (at most the current call).
pub(crate) unsafe fn slice_mut<'a, T>(data: *mut T, n: usize) -> Result<&'a mut [T], Failure> {
    if n == 0 {
        return Ok(&mut []);
    }
    if data.is_null() {
        return error("an array argument is NULL while its length is not zero");
    }
    // SAFETY: part 3: a non-NULL output array holds `n` writable elements and overlaps no
    // other argument, so a unique slice of it is sound for the call; its elements are only
    // written, never read.
    Ok(unsafe { std::slice::from_raw_parts_mut(data, n) })
}

/// The importer's single out-value, or `None` for NULL.
///
/// # Safety
///
/// Part 4 of the contract holds for `value`, for the lifetime `'a` the caller picks (at most
/// the current call).
pub(crate) unsafe fn out_value<'a, T>(value: *mut T) -> Option<&'a mut T> {
    // SAFETY: part 4: a non-NULL `value` is valid for reading and writing one `T` during the
    // call, and no other argument overlaps it.
    unsafe { value.as_mut() }
}

/// The snapshot behind an `fmi2FMUstate`, or `None` for NULL.
///
/// # Safety
///
/// Part 5 of the contract holds for `state`, for the lifetime `'a` the caller picks (at most
/// the current call).
pub(crate) unsafe fn snapshot<'a>(state: fmi2FMUstate) -> Option<&'a mut Snapshot> {
    // SAFETY: part 5: a non-NULL state is a `Box<Snapshot>` this library leaked in
    // `store_snapshot`, not freed and not used by any other call now.
    unsafe { (state as *mut Snapshot).as_mut() }
}

/// Puts `snapshot` in the importer's `FMUstate` slot: into the state the slot already holds
/// (the standard lets an importer pass its previous state back for reuse), else into a new one.
///
/// # Safety
///
/// Parts 4 and 5 of the contract hold for the slot and the state in it.
pub(crate) unsafe fn store_snapshot(slot: &mut fmi2FMUstate, new: Snapshot) {
    // SAFETY: part 5 for the state in the slot (the caller's contract).
    match unsafe { snapshot(*slot) } {
        Some(old) => *old = new,
        None => *slot = Box::into_raw(Box::new(new)) as fmi2FMUstate,
    }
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
