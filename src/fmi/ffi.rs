//! What both C APIs share at the boundary: the pointer contract the importer keeps, the
//! helpers that turn its pointers into Rust values under that contract, and the guard every
//! exported function runs its body in, so that a failure is a logged status and a panic never
//! crosses the C boundary.
//!
//! # Safety
//!
//! The C APIs trust their caller, the importer, with the pointer rules the FMI 2.0 and FMI 3.0
//! standards imply. Each exported function lists the parts it relies on; each `unsafe`
//! operation says which part makes it sound. FMI 3.0's names are given in brackets.
//!
//! 1. **Instance.** An `fmi2Component` [`fmi3Instance`] argument is NULL or a value that
//!    fmi2Instantiate [fmi3InstantiateCoSimulation] of this library returned and that has not
//!    yet been passed to fmi2FreeInstance [fmi3FreeInstance]. One instance is used by one call
//!    at a time (calls on different instances may run concurrently).
//! 2. **Strings.** Every `fmi2String` [`fmi3String`] argument, and each string in an input
//!    array, is NULL or points at a NUL-terminated string that stays unchanged during the call.
//! 3. **Arrays.** A pointer that comes with a length (`vr`/`value` with `nvr`
//!    [`valueReferences` with `nValueReferences`, `values` with `nValues`], `categories` with
//!    `nCategories`, `serializedState` with `size`, the four output arrays of
//!    fmi3GetVariableDependencies with `nDependencies`) is NULL or points at that many elements
//!    that are valid for the call: initialized and readable for an input array, writable for
//!    an output array, and an output array overlaps no other argument. (A NULL pointer with a
//!    nonzero length is refused with an error, not dereferenced.)
//! 4. **Single out-values.** The `value` of the FMI 2.0 status functions, `size` of
//!    fmi2SerializedFMUstateSize [fmi3SerializedFMUStateSize], the `FMUstate` [`FMUState`]
//!    slot of the get, free and deserialize functions [and `nDependencies` and the four
//!    out-values of fmi3DoStep] are NULL (refused with an error) or valid for reading and
//!    writing one value during the call, overlapping no other argument.
//! 5. **FMU states.** An `fmi2FMUstate` [`fmi3FMUState`], passed by value or held in a slot,
//!    is NULL or a state that this library's get or deserialize function made and its free
//!    function has not freed, and no other call uses it at the same time. (A state of another
//!    model of this library is refused by its GUID, not misread.)
//! 6. **Callbacks.** The `functions` argument of fmi2Instantiate is NULL or points at an
//!    `fmi2CallbackFunctions` readable during the call. Its `logger` [the `logMessage` argument
//!    of fmi3InstantiateCoSimulation], when not NULL, is a function with the standard's
//!    signature (FMI 2.0's variadic `fmi2CallbackLogger`, FMI 3.0's `fmi3LogMessageCallback`)
//!    that accepts its `componentEnvironment` [`instanceEnvironment`] and may be called from
//!    any call on the instance until the instance is freed.
//!
//! In return: an instance stays valid until it is freed; the strings the string getters hand
//! out stay valid until the next string getter or the free function on that instance; the
//! inquiry functions (fmi2GetTypesPlatform, fmi2GetVersion, fmi3GetVersion) return static
//! strings.

use std::ffi::{c_void, CStr};
use std::panic::{catch_unwind, AssertUnwindSafe};

use super::instance::{Instance, State};
use super::snapshot::Snapshot;
use super::Status;

/// Why a call failed; the message goes to the log.
pub enum Failure {
    /// Logged, an error status, the instance goes to the Error state.
    Error(String),
    /// Logged, an error status, the state is kept (functions the model does not support).
    Unsupported(String),
}

/// What a function body gives: a status, or why it failed.
pub type Outcome = Result<Status, Failure>;

/// A failed call with `message`, moving the instance to the Error state.
pub fn error<T>(message: impl Into<String>) -> Result<T, Failure> {
    Err(Failure::Error(message.into()))
}

/// What an exported function's instance argument points at: the core [`Instance`] itself (FMI
/// 2.0) or an ABI layer's wrapper of it (FMI 3.0 adds its view of the variables).
pub trait Component {
    /// The core instance.
    fn core(&mut self) -> &mut Instance;
}

impl Component for Instance {
    fn core(&mut self) -> &mut Instance {
        self
    }
}

/// The component behind an instance pointer, or `None` for NULL.
///
/// # Safety
///
/// Part 1 of the contract holds for `c`, which this library made as a `Box<C>`, and the
/// reference is used only during the current call.
pub unsafe fn component<'a, C>(c: *mut c_void) -> Option<&'a mut C> {
    // SAFETY: by part 1, a non-NULL `c` is the `Box<C>` that instantiation leaked and nothing
    // else uses it during this call, so a unique reference to it is sound.
    unsafe { (c as *mut C).as_mut() }
}

/// Runs `body` after the NULL and call-sequence checks, and turns failures and panics into
/// logged statuses: an error moves the instance to the Error state, an unsupported function
/// keeps its state, a panic makes it Fatal. `function` is the exported name, for the messages.
pub fn guarded<C: Component>(
    component: Option<&mut C>,
    function: &str,
    allowed: &[State],
    body: impl FnOnce(&mut C) -> Outcome,
) -> Status {
    let Some(component) = component else {
        return Status::Error;
    };
    let result = catch_unwind(AssertUnwindSafe(|| {
        let instance = component.core();
        if !allowed.contains(&instance.state) {
            let message = format!(
                "illegal call sequence: {function} in state {}",
                instance.state.name(instance.version)
            );
            instance.logger.error(&message);
            if instance.state != State::Fatal {
                instance.state = State::Error;
            }
            return Status::Error;
        }
        match body(component) {
            Ok(status) => status,
            Err(Failure::Error(message)) => {
                let instance = component.core();
                instance.logger.error(&format!("{function}: {message}"));
                instance.state = State::Error;
                Status::Error
            }
            Err(Failure::Unsupported(message)) => {
                let instance = component.core();
                instance.logger.error(&format!("{function}: {message}"));
                Status::Error
            }
        }
    }));
    match result {
        Ok(status) => status,
        Err(payload) => {
            let what = panic_text(&payload);
            // The instance may be half-updated; only the state and logger are touched.
            let _ = catch_unwind(AssertUnwindSafe(|| {
                let instance = component.core();
                instance.state = State::Fatal;
                instance.logger.log(
                    Status::Fatal,
                    "logStatusError",
                    &format!(
                        "{function}: internal error (panic): {what}; the instance cannot continue"
                    ),
                );
            }));
            Status::Fatal
        }
    }
}

/// The text of a panic's payload.
pub fn panic_text(payload: &Box<dyn std::any::Any + Send>) -> String {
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
pub unsafe fn c_str<'a>(text: *const std::ffi::c_char) -> Option<&'a str> {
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
pub unsafe fn slice<'a, T>(data: *const T, n: usize) -> Result<&'a [T], Failure> {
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
pub unsafe fn slice_mut<'a, T>(data: *mut T, n: usize) -> Result<&'a mut [T], Failure> {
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
pub unsafe fn out_value<'a, T>(value: *mut T) -> Option<&'a mut T> {
    // SAFETY: part 4: a non-NULL `value` is valid for reading and writing one `T` during the
    // call, and no other argument overlaps it.
    unsafe { value.as_mut() }
}

/// The snapshot behind an FMU state pointer, or `None` for NULL.
///
/// # Safety
///
/// Part 5 of the contract holds for `state`, for the lifetime `'a` the caller picks (at most
/// the current call).
pub unsafe fn snapshot<'a>(state: *mut c_void) -> Option<&'a mut Snapshot> {
    // SAFETY: part 5: a non-NULL state is a `Box<Snapshot>` this library leaked in
    // `store_snapshot`, not freed and not used by any other call now.
    unsafe { (state as *mut Snapshot).as_mut() }
}

/// Puts `snapshot` in the importer's FMU-state slot: into the state the slot already holds
/// (the standards let an importer pass its previous state back for reuse), else into a new one.
///
/// # Safety
///
/// Parts 4 and 5 of the contract hold for the slot and the state in it.
pub unsafe fn store_snapshot(slot: &mut *mut c_void, new: Snapshot) {
    // SAFETY: part 5 for the state in the slot (the caller's contract).
    match unsafe { snapshot(*slot) } {
        Some(old) => *old = new,
        None => *slot = Box::into_raw(Box::new(new)) as *mut c_void,
    }
}

/// Frees the state in the importer's slot and sets the slot to NULL.
///
/// # Safety
///
/// Part 5 of the contract holds for the state in the slot.
pub unsafe fn free_snapshot(slot: &mut *mut c_void) {
    if !slot.is_null() {
        // SAFETY: part 5: the state is a `Box<Snapshot>` leaked by `store_snapshot` and not
        // freed; the slot is cleared at once, so this library never frees it twice.
        drop(unsafe { Box::from_raw(*slot as *mut Snapshot) });
        *slot = std::ptr::null_mut();
    }
}

/// Frees an instance this library made as a `Box<C>`; NULL does nothing.
///
/// # Safety
///
/// Part 1 of the contract holds for `c`, which is not used again.
pub unsafe fn free_component<C>(c: *mut c_void) {
    if c.is_null() {
        return;
    }
    // SAFETY: part 1: a non-NULL `c` is the `Box<C>` instantiation leaked, not freed yet and
    // not in use by another call; the importer does not use it after this call.
    let boxed = unsafe { Box::from_raw(c as *mut C) };
    let _ = catch_unwind(AssertUnwindSafe(|| drop(boxed)));
}
