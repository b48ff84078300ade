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
enum Failure {
    /// Logged, fmi2Error, the instance goes to the error state.
    Error(String),
    /// Logged, fmi2Error, the state is kept (functions the model does not support).
    Unsupported(String),
}

type Outcome = Result<fmi2Status, Failure>;

fn error<T>(message: impl Into<String>) -> Result<T, Failure> {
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

fn panic_text(payload: &Box<dyn std::any::Any + Send>) -> String {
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
unsafe fn c_str<'a>(text: fmi2String) -> Option<&'a str> {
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
unsafe fn slice<'a, T>(data: *const T, n: usize) -> Result<&'a [T], Failure> {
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
unsafe fn slice_mut<'a, T>(data: *mut T, n: usize) -> Result<&'a mut [T], Failure> {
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
unsafe fn out_value<'a, T>(value: *mut T) -> Option<&'a mut T> {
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
unsafe fn snapshot<'a>(state: fmi2FMUstate) -> Option<&'a mut Snapshot> {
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
unsafe fn store_snapshot(slot: &mut fmi2FMUstate, new: Snapshot) {
    // SAFETY: part 5 for the state in the slot (the caller's contract).
    match unsafe { snapshot(*slot) } {
        Some(old) => *old = new,
        None => *slot = Box::into_raw(Box::new(new)) as fmi2FMUstate,
    }
}

// ---------------------------------------------------------------------------------------------
// Inquire, instantiate, free, logging
// ---------------------------------------------------------------------------------------------

/// fmi2GetTypesPlatform.
pub(crate) fn get_types_platform() -> *const c_char {
    c"default".as_ptr()
}

/// fmi2GetVersion.
pub(crate) fn get_version() -> *const c_char {
    c"2.0".as_ptr()
}

/// fmi2Instantiate over `models`: the GUID picks the model. (`visible` is not asked for: lario
/// has no user interface.)
///
/// # Safety
///
/// Parts 2 and 6 of the contract hold for the arguments.
pub(crate) unsafe fn instantiate(
    models: &'static [ModelEntry],
    instance_name: fmi2String,
    fmu_type: fmi2Type,
    guid: fmi2String,
    resource_location: fmi2String,
    functions: *const fmi2CallbackFunctions,
    logging_on: fmi2Boolean,
) -> fmi2Component {
    catch_unwind(|| {
        // SAFETY: the caller's contract, parts 2 and 6, is what `instantiate_unguarded` needs.
        unsafe {
            instantiate_unguarded(
                models,
                instance_name,
                fmu_type,
                guid,
                resource_location,
                functions,
                logging_on,
            )
        }
    })
    .unwrap_or(ptr::null_mut())
}

/// The body of [`instantiate`].
///
/// # Safety
///
/// As for [`instantiate`].
unsafe fn instantiate_unguarded(
    models: &'static [ModelEntry],
    instance_name: fmi2String,
    fmu_type: fmi2Type,
    guid: fmi2String,
    resource_location: fmi2String,
    functions: *const fmi2CallbackFunctions,
    logging_on: fmi2Boolean,
) -> fmi2Component {
    // Without callbacks there is nowhere to say what is wrong (as in the Reference FMUs).
    // SAFETY: part 6: `functions` is NULL or readable during the call.
    let Some(functions) = (unsafe { functions.as_ref() }) else {
        return ptr::null_mut();
    };
    if functions.logger.is_none() {
        return ptr::null_mut();
    }
    // SAFETY: part 2 for the instance name.
    let name = unsafe { c_str(instance_name) }.unwrap_or("");
    // SAFETY: part 6: the logger may be called with this environment until fmi2FreeInstance,
    // which drops the instance and with it the logger.
    let logger = unsafe {
        Logger::new(
            functions.logger,
            functions.componentEnvironment,
            name,
            logging_on != 0,
        )
    };
    let fail = |message: String| {
        logger.error(&format!("fmi2Instantiate: {message}"));
        ptr::null_mut()
    };
    if instance_name.is_null() || name.is_empty() {
        return fail("missing instance name".into());
    }
    if fmu_type != fmi2CoSimulation {
        return fail(format!(
            "fmuType {fmu_type} is not supported: lario FMUs are co-simulation only"
        ));
    }
    // SAFETY: part 2 for the GUID.
    let Some(guid) = (unsafe { c_str(guid) }) else {
        return fail("missing GUID".into());
    };
    let Some(entry) = models.iter().find(|e| e.guid() == guid) else {
        return fail(format!(
            "wrong GUID {guid}: it matches none of this library's models"
        ));
    };
    // SAFETY: part 2 for the resource location.
    let resources = match unsafe { c_str(resource_location) } {
        None => Resources { dir: None },
        Some(uri) => match resources_from_uri(uri) {
            Ok(dir) => Resources { dir: Some(dir) },
            Err(message) => return fail(message),
        },
    };
    let model = match (entry.instantiate)(&resources) {
        Ok(model) => model,
        Err(message) => return fail(message),
    };
    let instance = Box::new(Instance {
        name: name.to_string(),
        logger,
        entry,
        resources,
        state: State::Instantiated,
        model,
        start_time: 0.0,
        stop_time: None,
        time: 0.0,
        string_buffer: Vec::new(),
    });
    instance.logger.log(
        fmi2OK,
        "logEvents",
        &format!("instantiated {}", entry.info.model_identifier),
    );
    Box::into_raw(instance) as fmi2Component
}

/// fmi2FreeInstance.
///
/// # Safety
///
/// Part 1 of the contract holds for `c`, which is not used again.
pub(crate) unsafe fn free_instance(c: fmi2Component) {
    if c.is_null() {
        return;
    }
    // SAFETY: part 1: a non-NULL `c` is the `Box<Instance>` `instantiate` leaked, not freed
    // yet and not in use by another call; the importer does not use it after this call.
    let instance = unsafe { Box::from_raw(c as *mut Instance) };
    let _ = catch_unwind(AssertUnwindSafe(|| drop(instance)));
}

/// fmi2SetDebugLogging.
///
/// # Safety
///
/// Parts 1, 2 and 3 of the contract hold for the arguments.
pub(crate) unsafe fn set_debug_logging(
    c: fmi2Component,
    logging_on: fmi2Boolean,
    n_categories: usize,
    categories: *const fmi2String,
) -> fmi2Status {
    // SAFETY: part 1 for `c`.
    let instance = unsafe { instance(c) };
    guarded(
        instance,
        "fmi2SetDebugLogging",
        allowed::DEBUG_LOGGING,
        |instance| {
            // SAFETY: part 3: `categories` is an input array of `n_categories` strings.
            let categories = unsafe { slice(categories, n_categories) }?;
            let names = categories
                .iter()
                .map(|&p| {
                    // SAFETY: part 2 for each string of the input array.
                    unsafe { c_str(p) }
                        .map(str::to_string)
                        .ok_or_else(|| Failure::Error("a category is NULL or not UTF-8".into()))
                })
                .collect::<Result<Vec<_>, _>>()?;
            instance
                .logger
                .set_debug_logging(logging_on != 0, &names)
                .map_err(Failure::Error)?;
            Ok(fmi2OK)
        },
    )
}

// ---------------------------------------------------------------------------------------------
// Experiment and initialization
// ---------------------------------------------------------------------------------------------

/// fmi2SetupExperiment.
///
/// # Safety
///
/// Part 1 of the contract holds for `c`.
pub(crate) unsafe fn setup_experiment(
    c: fmi2Component,
    _tolerance_defined: fmi2Boolean,
    _tolerance: fmi2Real,
    start_time: fmi2Real,
    stop_time_defined: fmi2Boolean,
    stop_time: fmi2Real,
) -> fmi2Status {
    // SAFETY: part 1 for `c`.
    let instance = unsafe { instance(c) };
    guarded(
        instance,
        "fmi2SetupExperiment",
        allowed::SETUP,
        |instance| {
            if !start_time.is_finite() {
                return error(format!("startTime {start_time} is not finite"));
            }
            if stop_time_defined != 0 && !(stop_time.is_finite() && stop_time >= start_time) {
                return error(format!(
                    "stopTime {stop_time} is not a finite time after startTime {start_time}"
                ));
            }
            instance.start_time = start_time;
            instance.time = start_time;
            instance.stop_time = (stop_time_defined != 0).then_some(stop_time);
            Ok(fmi2OK)
        },
    )
}

/// fmi2EnterInitializationMode.
///
/// # Safety
///
/// Part 1 of the contract holds for `c`.
pub(crate) unsafe fn enter_initialization_mode(c: fmi2Component) -> fmi2Status {
    // SAFETY: part 1 for `c`.
    let instance = unsafe { instance(c) };
    guarded(
        instance,
        "fmi2EnterInitializationMode",
        allowed::ENTER_INIT,
        |instance| {
            instance.state = State::InitializationMode;
            Ok(fmi2OK)
        },
    )
}

/// fmi2ExitInitializationMode.
///
/// # Safety
///
/// Part 1 of the contract holds for `c`.
pub(crate) unsafe fn exit_initialization_mode(c: fmi2Component) -> fmi2Status {
    // SAFETY: part 1 for `c`.
    let instance = unsafe { instance(c) };
    guarded(
        instance,
        "fmi2ExitInitializationMode",
        allowed::EXIT_INIT,
        |instance| {
            let mut log = Instance::model_log(&instance.logger);
            instance
                .model
                .exit_initialization(&instance.resources, &mut log)
                .map_err(Failure::Error)?;
            instance.state = State::StepComplete;
            Ok(fmi2OK)
        },
    )
}

/// fmi2Terminate.
///
/// # Safety
///
/// Part 1 of the contract holds for `c`.
pub(crate) unsafe fn terminate(c: fmi2Component) -> fmi2Status {
    // SAFETY: part 1 for `c`.
    let instance = unsafe { instance(c) };
    guarded(instance, "fmi2Terminate", allowed::TERMINATE, |instance| {
        instance.state = State::Terminated;
        Ok(fmi2OK)
    })
}

/// fmi2Reset.
///
/// # Safety
///
/// Part 1 of the contract holds for `c`.
pub(crate) unsafe fn reset(c: fmi2Component) -> fmi2Status {
    // SAFETY: part 1 for `c`.
    let instance = unsafe { instance(c) };
    guarded(instance, "fmi2Reset", allowed::RESET, |instance| {
        instance.model =
            (instance.entry.instantiate)(&instance.resources).map_err(Failure::Error)?;
        instance.state = State::Instantiated;
        instance.start_time = 0.0;
        instance.stop_time = None;
        instance.time = 0.0;
        Ok(fmi2OK)
    })
}

// ---------------------------------------------------------------------------------------------
// Getters and setters
// ---------------------------------------------------------------------------------------------

/// Checks that every value reference names a variable of `var_type`.
fn lookup(
    instance: &Instance,
    vrs: &[fmi2ValueReference],
    var_type: VarType,
) -> Result<(), Failure> {
    for &vr in vrs {
        if instance.entry.variable(vr, var_type).is_none() {
            return error(format!(
                "unknown value reference {vr} for type {}",
                var_type.name()
            ));
        }
    }
    Ok(())
}

/// Checks that every value reference names a variable of `var_type` that may be set now.
fn check_settable(
    instance: &Instance,
    vrs: &[fmi2ValueReference],
    var_type: VarType,
) -> Result<(), Failure> {
    for &vr in vrs {
        let Some(v) = instance.entry.variable(vr, var_type) else {
            return error(format!(
                "unknown value reference {vr} for type {}",
                var_type.name()
            ));
        };
        let initialized = matches!(instance.state, State::StepComplete | State::StepFailed);
        let settable = match (v.causality, v.variability) {
            (Causality::Input, _) => true,
            (Causality::Parameter, Variability::Tunable) => true,
            (Causality::Parameter, Variability::Fixed) => !initialized,
            _ => false,
        };
        if !settable {
            let why = if v.causality == Causality::Parameter {
                "it is a fixed parameter and the instance is already initialized"
            } else {
                "it is not an input or a parameter"
            };
            return error(format!(
                "variable {:?} (vr {vr}) cannot be set: {why}",
                v.name
            ));
        }
    }
    Ok(())
}

/// The body shared by fmi2GetReal, GetInteger and GetBoolean: the checks, then one read per
/// value reference.
///
/// # Safety
///
/// Parts 1 and 3 of the contract hold for `c` and the two arrays.
unsafe fn get_each<T>(
    c: fmi2Component,
    function: &str,
    var_type: VarType,
    (vr, nvr): (*const fmi2ValueReference, usize),
    value: *mut T,
    read: impl Fn(&dyn DynModel, u32) -> T,
) -> fmi2Status {
    // SAFETY: part 1 for `c`.
    let instance = unsafe { instance(c) };
    guarded(instance, function, allowed::GET, |instance| {
        // SAFETY: part 3: `vr` is an input and `value` an output array, both of `nvr`.
        let (vrs, out) = unsafe { (slice(vr, nvr)?, slice_mut(value, nvr)?) };
        lookup(instance, vrs, var_type)?;
        for (slot, &r) in out.iter_mut().zip(vrs) {
            *slot = read(instance.model.as_ref(), r);
        }
        Ok(fmi2OK)
    })
}

/// The body shared by the four setters: the checks, every value validated, then written, so a
/// call that fails changes nothing.
///
/// # Safety
///
/// Parts 1 and 3 of the contract hold for `c` and the two arrays.
unsafe fn set_each<T: Copy>(
    c: fmi2Component,
    function: &str,
    var_type: VarType,
    (vr, nvr): (*const fmi2ValueReference, usize),
    value: *const T,
    validate: impl Fn(&str, T) -> Result<(), String>,
    write: impl Fn(&mut dyn DynModel, u32, T),
) -> fmi2Status {
    // SAFETY: part 1 for `c`.
    let instance = unsafe { instance(c) };
    guarded(instance, function, allowed::SET, |instance| {
        // SAFETY: part 3: `vr` and `value` are input arrays of `nvr`.
        let (vrs, values) = unsafe { (slice(vr, nvr)?, slice(value, nvr)?) };
        check_settable(instance, vrs, var_type)?;
        for (&r, &v) in vrs.iter().zip(values) {
            let name = instance.entry.variable(r, var_type).map_or("?", |v| v.name);
            validate(name, v).map_err(Failure::Error)?;
        }
        for (&r, &v) in vrs.iter().zip(values) {
            write(instance.model.as_mut(), r, v);
        }
        Ok(fmi2OK)
    })
}

fn any_value<T>(_name: &str, _value: T) -> Result<(), String> {
    Ok(())
}

/// fmi2GetReal.
///
/// # Safety
///
/// Parts 1 and 3 of the contract hold for the arguments.
pub(crate) unsafe fn get_real(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Real,
) -> fmi2Status {
    // SAFETY: the caller's parts 1 and 3, as `get_each` needs them.
    unsafe {
        get_each(c, "fmi2GetReal", VarType::Real, (vr, nvr), value, |m, r| {
            m.get_real(r)
        })
    }
}

/// fmi2GetInteger.
///
/// # Safety
///
/// Parts 1 and 3 of the contract hold for the arguments.
pub(crate) unsafe fn get_integer(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Integer,
) -> fmi2Status {
    // SAFETY: the caller's parts 1 and 3, as `get_each` needs them.
    unsafe {
        get_each(
            c,
            "fmi2GetInteger",
            VarType::Integer,
            (vr, nvr),
            value,
            |m, r| m.get_integer(r),
        )
    }
}

/// fmi2GetBoolean.
///
/// # Safety
///
/// Parts 1 and 3 of the contract hold for the arguments.
pub(crate) unsafe fn get_boolean(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    // SAFETY: the caller's parts 1 and 3, as `get_each` needs them.
    unsafe {
        get_each(
            c,
            "fmi2GetBoolean",
            VarType::Boolean,
            (vr, nvr),
            value,
            |m, r| {
                if m.get_boolean(r) {
                    fmi2True
                } else {
                    fmi2False
                }
            },
        )
    }
}

/// fmi2GetString. The strings stay valid until the next fmi2GetString on this instance.
///
/// # Safety
///
/// Parts 1 and 3 of the contract hold for the arguments.
pub(crate) unsafe fn get_string(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2String,
) -> fmi2Status {
    // SAFETY: part 1 for `c`.
    let instance = unsafe { instance(c) };
    guarded(instance, "fmi2GetString", allowed::GET, |instance| {
        // SAFETY: part 3: `vr` is an input and `value` an output array, both of `nvr`.
        let (vrs, out) = unsafe { (slice(vr, nvr)?, slice_mut(value, nvr)?) };
        lookup(instance, vrs, VarType::String)?;
        instance.string_buffer = vrs
            .iter()
            .map(|&r| to_c_string(&instance.model.get_string(r)))
            .collect();
        for (slot, text) in out.iter_mut().zip(&instance.string_buffer) {
            *slot = text.as_ptr();
        }
        Ok(fmi2OK)
    })
}

/// fmi2SetReal: every value must be finite.
///
/// # Safety
///
/// Parts 1 and 3 of the contract hold for the arguments.
pub(crate) unsafe fn set_real(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Real,
) -> fmi2Status {
    let finite = |name: &str, v: f64| {
        if v.is_finite() {
            Ok(())
        } else {
            Err(format!("{name} = {v} is not a finite number"))
        }
    };
    // SAFETY: the caller's parts 1 and 3, as `set_each` needs them.
    unsafe {
        set_each(
            c,
            "fmi2SetReal",
            VarType::Real,
            (vr, nvr),
            value,
            finite,
            |m, r, v| m.set_real(r, v),
        )
    }
}

/// fmi2SetInteger.
///
/// # Safety
///
/// Parts 1 and 3 of the contract hold for the arguments.
pub(crate) unsafe fn set_integer(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Integer,
) -> fmi2Status {
    // SAFETY: the caller's parts 1 and 3, as `set_each` needs them.
    unsafe {
        set_each(
            c,
            "fmi2SetInteger",
            VarType::Integer,
            (vr, nvr),
            value,
            any_value,
            |m, r, v| m.set_integer(r, v),
        )
    }
}

/// fmi2SetBoolean: any nonzero value is true.
///
/// # Safety
///
/// Parts 1 and 3 of the contract hold for the arguments.
pub(crate) unsafe fn set_boolean(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Boolean,
) -> fmi2Status {
    // SAFETY: the caller's parts 1 and 3, as `set_each` needs them.
    unsafe {
        set_each(
            c,
            "fmi2SetBoolean",
            VarType::Boolean,
            (vr, nvr),
            value,
            any_value,
            |m, r, v| m.set_boolean(r, v != 0),
        )
    }
}

/// fmi2SetString: every value must be a UTF-8 string.
///
/// # Safety
///
/// Parts 1, 2 and 3 of the contract hold for the arguments.
pub(crate) unsafe fn set_string(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2String,
) -> fmi2Status {
    let readable = |name: &str, p: fmi2String| {
        // SAFETY: part 2 for each string of the input array `value`, read during this call.
        match unsafe { c_str(p) } {
            Some(_) => Ok(()),
            None => Err(format!("the value for {name} is NULL or not UTF-8")),
        }
    };
    let write = |m: &mut dyn DynModel, r: u32, p: fmi2String| {
        // SAFETY: as in `readable`, which has accepted `p`, so the default is never used.
        m.set_string(r, unsafe { c_str(p) }.unwrap_or_default())
    };
    // SAFETY: the caller's parts 1 and 3, as `set_each` needs them.
    unsafe {
        set_each(
            c,
            "fmi2SetString",
            VarType::String,
            (vr, nvr),
            value,
            readable,
            write,
        )
    }
}

// ---------------------------------------------------------------------------------------------
// FMU state
// ---------------------------------------------------------------------------------------------

/// fmi2GetFMUstate.
///
/// # Safety
///
/// Parts 1, 4 and 5 of the contract hold for the arguments.
pub(crate) unsafe fn get_fmu_state(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
    // SAFETY: part 1 for `c`.
    let instance = unsafe { instance(c) };
    guarded(
        instance,
        "fmi2GetFMUstate",
        allowed::GET_STATE,
        |instance| {
            // SAFETY: part 4 for the slot.
            let Some(slot) = (unsafe { out_value(state) }) else {
                return error("FMUstate is NULL");
            };
            // SAFETY: part 5 for the state in the slot.
            unsafe { store_snapshot(slot, Snapshot::of(instance)) };
            Ok(fmi2OK)
        },
    )
}

/// fmi2SetFMUstate.
///
/// # Safety
///
/// Parts 1 and 5 of the contract hold for the arguments.
pub(crate) unsafe fn set_fmu_state(c: fmi2Component, state: fmi2FMUstate) -> fmi2Status {
    // SAFETY: part 1 for `c`.
    let instance = unsafe { instance(c) };
    guarded(
        instance,
        "fmi2SetFMUstate",
        allowed::SET_STATE,
        |instance| {
            // SAFETY: part 5 for `state`.
            let Some(snapshot) = (unsafe { snapshot(state) }) else {
                return error("FMUstate is NULL");
            };
            snapshot.restore(instance).map_err(Failure::Error)?;
            Ok(fmi2OK)
        },
    )
}

/// fmi2FreeFMUstate: frees the state in the slot and sets the slot to NULL.
///
/// # Safety
///
/// Parts 1, 4 and 5 of the contract hold for the arguments.
pub(crate) unsafe fn free_fmu_state(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
    // SAFETY: part 1 for `c`.
    let instance = unsafe { instance(c) };
    guarded(
        instance,
        "fmi2FreeFMUstate",
        allowed::SET_STATE,
        |_instance| {
            // SAFETY: part 4 for the slot.
            let Some(slot) = (unsafe { out_value(state) }) else {
                return error("FMUstate is NULL");
            };
            if !slot.is_null() {
                // SAFETY: part 5: the state is a `Box<Snapshot>` leaked by `store_snapshot` and
                // not freed; the slot is cleared at once, so this library never frees it twice.
                drop(unsafe { Box::from_raw(*slot as *mut Snapshot) });
                *slot = ptr::null_mut();
            }
            Ok(fmi2OK)
        },
    )
}

/// fmi2SerializedFMUstateSize.
///
/// # Safety
///
/// Parts 1, 4 and 5 of the contract hold for the arguments.
pub(crate) unsafe fn serialized_fmu_state_size(
    c: fmi2Component,
    state: fmi2FMUstate,
    size: *mut usize,
) -> fmi2Status {
    // SAFETY: part 1 for `c`.
    let instance = unsafe { instance(c) };
    guarded(
        instance,
        "fmi2SerializedFMUstateSize",
        allowed::SET_STATE,
        |_instance| {
            // SAFETY: part 5 for `state`.
            let Some(snapshot) = (unsafe { snapshot(state) }) else {
                return error("FMUstate is NULL");
            };
            // SAFETY: part 4 for `size`.
            let Some(size) = (unsafe { out_value(size) }) else {
                return error("size is NULL");
            };
            *size = snapshot.to_bytes().map_err(Failure::Error)?.len();
            Ok(fmi2OK)
        },
    )
}

/// fmi2SerializeFMUstate.
///
/// # Safety
///
/// Parts 1, 3 and 5 of the contract hold for the arguments.
pub(crate) unsafe fn serialize_fmu_state(
    c: fmi2Component,
    state: fmi2FMUstate,
    serialized_state: *mut fmi2Byte,
    size: usize,
) -> fmi2Status {
    // SAFETY: part 1 for `c`.
    let instance = unsafe { instance(c) };
    guarded(
        instance,
        "fmi2SerializeFMUstate",
        allowed::SET_STATE,
        |_instance| {
            // SAFETY: part 5 for `state`.
            let Some(snapshot) = (unsafe { snapshot(state) }) else {
                return error("FMUstate is NULL");
            };
            let bytes = snapshot.to_bytes().map_err(Failure::Error)?;
            if size < bytes.len() {
                return error(format!(
                    "the buffer has {size} bytes, the state needs {}",
                    bytes.len()
                ));
            }
            // SAFETY: part 3: `serialized_state` is an output array of `size` ≥ `bytes.len()`
            // bytes.
            let out = unsafe { slice_mut(serialized_state as *mut u8, bytes.len()) }?;
            out.copy_from_slice(&bytes);
            Ok(fmi2OK)
        },
    )
}

/// fmi2DeSerializeFMUstate.
///
/// # Safety
///
/// Parts 1, 3, 4 and 5 of the contract hold for the arguments.
pub(crate) unsafe fn de_serialize_fmu_state(
    c: fmi2Component,
    serialized_state: *const fmi2Byte,
    size: usize,
    state: *mut fmi2FMUstate,
) -> fmi2Status {
    // SAFETY: part 1 for `c`.
    let instance = unsafe { instance(c) };
    guarded(
        instance,
        "fmi2DeSerializeFMUstate",
        allowed::SET_STATE,
        |instance| {
            // SAFETY: part 4 for the slot.
            let Some(slot) = (unsafe { out_value(state) }) else {
                return error("FMUstate is NULL");
            };
            // SAFETY: part 3: `serialized_state` is an input array of `size` bytes.
            let bytes = unsafe { slice(serialized_state as *const u8, size) }?;
            let snapshot = Snapshot::from_bytes(bytes, instance.entry).map_err(Failure::Error)?;
            // SAFETY: part 5 for the state in the slot.
            unsafe { store_snapshot(slot, snapshot) };
            Ok(fmi2OK)
        },
    )
}

// ---------------------------------------------------------------------------------------------
// Not supported by lario's models: exported, logged, fmi2Error
// ---------------------------------------------------------------------------------------------

/// fmi2GetDirectionalDerivative: not provided. Only `c` is read.
///
/// # Safety
///
/// Part 1 of the contract holds for `c`.
pub(crate) unsafe fn get_directional_derivative(
    c: fmi2Component,
    _v_unknown_ref: *const fmi2ValueReference,
    _n_unknown: usize,
    _v_known_ref: *const fmi2ValueReference,
    _n_known: usize,
    _dv_known: *const fmi2Real,
    _dv_unknown: *mut fmi2Real,
) -> fmi2Status {
    // SAFETY: part 1 for `c`.
    let instance = unsafe { instance(c) };
    guarded(
        instance,
        "fmi2GetDirectionalDerivative",
        allowed::UNSUPPORTED,
        |_| {
            Err(Failure::Unsupported(
                "directional derivatives are not provided (providesDirectionalDerivative=false)"
                    .into(),
            ))
        },
    )
}

/// fmi2SetRealInputDerivatives: not used. Only `c` is read.
///
/// # Safety
///
/// Part 1 of the contract holds for `c`.
pub(crate) unsafe fn set_real_input_derivatives(
    c: fmi2Component,
    _vr: *const fmi2ValueReference,
    _nvr: usize,
    _order: *const fmi2Integer,
    _value: *const fmi2Real,
) -> fmi2Status {
    // SAFETY: part 1 for `c`.
    let instance = unsafe { instance(c) };
    guarded(
        instance,
        "fmi2SetRealInputDerivatives",
        allowed::UNSUPPORTED,
        |_| {
            Err(Failure::Unsupported(
                "inputs are held constant over a step; input derivatives are not used \
                 (canInterpolateInputs=false)"
                    .into(),
            ))
        },
    )
}

/// fmi2GetRealOutputDerivatives: not provided. Only `c` is read.
///
/// # Safety
///
/// Part 1 of the contract holds for `c`.
pub(crate) unsafe fn get_real_output_derivatives(
    c: fmi2Component,
    _vr: *const fmi2ValueReference,
    _nvr: usize,
    _order: *const fmi2Integer,
    _value: *mut fmi2Real,
) -> fmi2Status {
    // SAFETY: part 1 for `c`.
    let instance = unsafe { instance(c) };
    guarded(
        instance,
        "fmi2GetRealOutputDerivatives",
        allowed::UNSUPPORTED,
        |_| {
            Err(Failure::Unsupported(
                "output derivatives are not provided (maxOutputDerivativeOrder=0)".into(),
            ))
        },
    )
}

/// fmi2CancelStep: steps are synchronous.
///
/// # Safety
///
/// Part 1 of the contract holds for `c`.
pub(crate) unsafe fn cancel_step(c: fmi2Component) -> fmi2Status {
    // SAFETY: part 1 for `c`.
    let instance = unsafe { instance(c) };
    guarded(instance, "fmi2CancelStep", allowed::UNSUPPORTED, |_| {
        Err(Failure::Unsupported(
            "steps are synchronous and never pending, so there is nothing to cancel".into(),
        ))
    })
}

// ---------------------------------------------------------------------------------------------
// Stepping and status
// ---------------------------------------------------------------------------------------------

fn is_close(a: f64, b: f64) -> bool {
    (a - b).abs() <= TIME_TOLERANCE * (1.0 + a.abs().max(b.abs()))
}

/// fmi2DoStep.
///
/// # Safety
///
/// Part 1 of the contract holds for `c`.
pub(crate) unsafe fn do_step(
    c: fmi2Component,
    current_communication_point: fmi2Real,
    communication_step_size: fmi2Real,
    _no_set_fmu_state_prior_to_current_point: fmi2Boolean,
) -> fmi2Status {
    // SAFETY: part 1 for `c`.
    let instance = unsafe { instance(c) };
    guarded(instance, "fmi2DoStep", allowed::DO_STEP, |instance| {
        let (t, h) = (current_communication_point, communication_step_size);
        if !t.is_finite() || !is_close(t, instance.time) {
            return error(format!(
                "currentCommunicationPoint {t} is not the last communication point {}",
                instance.time
            ));
        }
        if !(h.is_finite() && h > 0.0) {
            return error(format!("communicationStepSize {h} must be > 0"));
        }
        if let Some(stop) = instance.stop_time {
            if t + h > stop && !is_close(t + h, stop) {
                return error(format!("the step to {} passes the stop time {stop}", t + h));
            }
        }
        let mut log = Instance::model_log(&instance.logger);
        let outcome = instance
            .model
            .do_step(instance.time, h, &mut log)
            .map_err(Failure::Error)?;
        instance.time = t + h;
        Ok(match outcome {
            StepOutcome::Ok => fmi2OK,
            StepOutcome::Warning(message) => {
                instance.logger.log(
                    fmi2Warning,
                    "logStatusWarning",
                    &format!("fmi2DoStep: {message}"),
                );
                fmi2Warning
            }
        })
    })
}

/// fmi2GetStatus: only fmi2DoStepStatus, which is always fmi2OK (doStep is synchronous).
///
/// # Safety
///
/// Parts 1 and 4 of the contract hold for the arguments.
pub(crate) unsafe fn get_status(
    c: fmi2Component,
    s: fmi2StatusKind,
    value: *mut fmi2Status,
) -> fmi2Status {
    // SAFETY: part 1 for `c`.
    let instance = unsafe { instance(c) };
    guarded(instance, "fmi2GetStatus", allowed::STATUS, |_| {
        // SAFETY: part 4 for `value`.
        let Some(value) = (unsafe { out_value(value) }) else {
            return error("value is NULL");
        };
        if s != fmi2DoStepStatus {
            return Ok(fmi2Discard);
        }
        // doStep is synchronous: it has always finished when this is asked.
        *value = fmi2OK;
        Ok(fmi2OK)
    })
}

/// fmi2GetRealStatus: only fmi2LastSuccessfulTime.
///
/// # Safety
///
/// Parts 1 and 4 of the contract hold for the arguments.
pub(crate) unsafe fn get_real_status(
    c: fmi2Component,
    s: fmi2StatusKind,
    value: *mut fmi2Real,
) -> fmi2Status {
    // SAFETY: part 1 for `c`.
    let instance = unsafe { instance(c) };
    guarded(instance, "fmi2GetRealStatus", allowed::STATUS, |instance| {
        // SAFETY: part 4 for `value`.
        let Some(value) = (unsafe { out_value(value) }) else {
            return error("value is NULL");
        };
        if s != fmi2LastSuccessfulTime {
            return Ok(fmi2Discard);
        }
        *value = instance.time;
        Ok(fmi2OK)
    })
}

/// fmi2GetIntegerStatus: no integer status exists; fmi2Discard. Only `c` is read.
///
/// # Safety
///
/// Part 1 of the contract holds for `c`.
pub(crate) unsafe fn get_integer_status(
    c: fmi2Component,
    _s: fmi2StatusKind,
    _value: *mut fmi2Integer,
) -> fmi2Status {
    // SAFETY: part 1 for `c`.
    let instance = unsafe { instance(c) };
    guarded(instance, "fmi2GetIntegerStatus", allowed::STATUS, |_| {
        Ok(fmi2Discard)
    })
}

/// fmi2GetBooleanStatus: only fmi2Terminated.
///
/// # Safety
///
/// Parts 1 and 4 of the contract hold for the arguments.
pub(crate) unsafe fn get_boolean_status(
    c: fmi2Component,
    s: fmi2StatusKind,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    // SAFETY: part 1 for `c`.
    let instance = unsafe { instance(c) };
    guarded(
        instance,
        "fmi2GetBooleanStatus",
        allowed::STATUS,
        |instance| {
            // SAFETY: part 4 for `value`.
            let Some(value) = (unsafe { out_value(value) }) else {
                return error("value is NULL");
            };
            if s != fmi2Terminated {
                return Ok(fmi2Discard);
            }
            *value = if instance.state == State::Terminated {
                fmi2True
            } else {
                fmi2False
            };
            Ok(fmi2OK)
        },
    )
}

/// fmi2GetStringStatus: no string status exists; fmi2Discard. Only `c` is read.
///
/// # Safety
///
/// Part 1 of the contract holds for `c`.
pub(crate) unsafe fn get_string_status(
    c: fmi2Component,
    _s: fmi2StatusKind,
    _value: *mut fmi2String,
) -> fmi2Status {
    // SAFETY: part 1 for `c`.
    let instance = unsafe { instance(c) };
    guarded(instance, "fmi2GetStringStatus", allowed::STATUS, |_| {
        Ok(fmi2Discard)
    })
}

// ---------------------------------------------------------------------------------------------
// The exported symbols
// ---------------------------------------------------------------------------------------------

/// Exports the FMI 2.0 C API of a library for a list of models: invoked once, by the module that
/// owns the models, so the generic layer never names them.
///
/// ```text
/// crate::fmi2::export_fmi2! {
///     /// Every model of this library.
///     pub static MODELS = [Reservoir, ScenarioMpc];
///     /// The library's C API.
///     pub mod c_api;
/// }
/// ```
///
/// expands to
///
/// - `pub static MODELS: [ModelEntry; 2]`, one [`ModelEntry`] per model type (each an
///   [`FmuModel`](crate::fmi2::FmuModel)), in the order given;
/// - `pub mod c_api`, holding the 34 common and co-simulation functions of the standard as
///   `#[no_mangle] extern "C"` functions with its unprefixed names, each a forward to the
///   generic function of [`crate::fmi2::export`]. fmi2Instantiate passes `MODELS`, and the
///   GUID the importer gives picks the model.
///
/// Invoke it once per library: the symbols are global.
///
/// # Safety
///
/// The generated functions rely on the importer keeping the
/// [C API contract](crate::fmi2::export#safety); each one's `# Safety` section says which parts.
macro_rules! export_fmi2 {
    // One forward per function: the generic function under the standard's C name.
    (@forward $(
        $parts:literal fn $name:ident($($arg:ident: $ty:ty),* $(,)?) $(-> $ret:ty)? = $generic:ident;
    )*) => {$(
        #[doc = concat!("`", stringify!($name), "`, exported unprefixed.")]
        #[doc = ""]
        #[doc = "# Safety"]
        #[doc = ""]
        #[doc = concat!("The [C API contract](crate::fmi2::export#safety), ", $parts, ".")]
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $name($($arg: $ty),*) $(-> $ret)? {
            // SAFETY: the importer's arguments are passed on unchanged, so the parts of the
            // contract it keeps for this function are the ones the generic one needs.
            unsafe { generic::$generic($($arg),*) }
        }
    )*};
    (
        $(#[$models_attr:meta])*
        $models_vis:vis static $models:ident = [$($model:ty),+ $(,)?];
        $(#[$api_attr:meta])*
        $api_vis:vis mod $api:ident;
    ) => {
        $(#[$models_attr])*
        $models_vis static $models: [$crate::fmi2::ModelEntry; [$(stringify!($model)),+].len()] =
            [$($crate::fmi2::ModelEntry::of::<$model>()),+];

        $(#[$api_attr])*
        #[allow(non_snake_case)]
        #[warn(clippy::undocumented_unsafe_blocks)]
        $api_vis mod $api {
            use ::std::ffi::c_char;

            use $crate::fmi2::export as generic;
            use $crate::fmi2::types::*;

            /// `fmi2GetTypesPlatform`: `"default"`.
            #[unsafe(no_mangle)]
            pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
                generic::get_types_platform()
            }

            /// `fmi2GetVersion`: `"2.0"`.
            #[unsafe(no_mangle)]
            pub extern "C" fn fmi2GetVersion() -> *const c_char {
                generic::get_version()
            }

            /// `fmi2Instantiate`: the GUID picks one of the library's models; NULL, with a
            /// logged reason where a logger was given, when nothing fits.
            ///
            /// # Safety
            ///
            /// The [C API contract](crate::fmi2::export#safety), parts 2 and 6.
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2Instantiate(
                instanceName: fmi2String,
                fmuType: fmi2Type,
                fmuGUID: fmi2String,
                fmuResourceLocation: fmi2String,
                functions: *const fmi2CallbackFunctions,
                _visible: fmi2Boolean,
                loggingOn: fmi2Boolean,
            ) -> fmi2Component {
                // SAFETY: the importer's arguments are passed on unchanged, so the parts of the
                // contract it keeps for this function are the ones the generic one needs.
                unsafe {
                    generic::instantiate(
                        &super::$models,
                        instanceName,
                        fmuType,
                        fmuGUID,
                        fmuResourceLocation,
                        functions,
                        loggingOn,
                    )
                }
            }

            $crate::fmi2::export_fmi2! { @forward
                "part 1" fn fmi2FreeInstance(c: fmi2Component) = free_instance;
                "parts 1, 2 and 3" fn fmi2SetDebugLogging(
                    c: fmi2Component,
                    loggingOn: fmi2Boolean,
                    nCategories: usize,
                    categories: *const fmi2String,
                ) -> fmi2Status = set_debug_logging;
                "part 1" fn fmi2SetupExperiment(
                    c: fmi2Component,
                    toleranceDefined: fmi2Boolean,
                    tolerance: fmi2Real,
                    startTime: fmi2Real,
                    stopTimeDefined: fmi2Boolean,
                    stopTime: fmi2Real,
                ) -> fmi2Status = setup_experiment;
                "part 1" fn fmi2EnterInitializationMode(c: fmi2Component) -> fmi2Status
                    = enter_initialization_mode;
                "part 1" fn fmi2ExitInitializationMode(c: fmi2Component) -> fmi2Status
                    = exit_initialization_mode;
                "part 1" fn fmi2Terminate(c: fmi2Component) -> fmi2Status = terminate;
                "part 1" fn fmi2Reset(c: fmi2Component) -> fmi2Status = reset;
                "parts 1 and 3" fn fmi2GetReal(
                    c: fmi2Component,
                    vr: *const fmi2ValueReference,
                    nvr: usize,
                    value: *mut fmi2Real,
                ) -> fmi2Status = get_real;
                "parts 1 and 3" fn fmi2GetInteger(
                    c: fmi2Component,
                    vr: *const fmi2ValueReference,
                    nvr: usize,
                    value: *mut fmi2Integer,
                ) -> fmi2Status = get_integer;
                "parts 1 and 3" fn fmi2GetBoolean(
                    c: fmi2Component,
                    vr: *const fmi2ValueReference,
                    nvr: usize,
                    value: *mut fmi2Boolean,
                ) -> fmi2Status = get_boolean;
                "parts 1 and 3" fn fmi2GetString(
                    c: fmi2Component,
                    vr: *const fmi2ValueReference,
                    nvr: usize,
                    value: *mut fmi2String,
                ) -> fmi2Status = get_string;
                "parts 1 and 3" fn fmi2SetReal(
                    c: fmi2Component,
                    vr: *const fmi2ValueReference,
                    nvr: usize,
                    value: *const fmi2Real,
                ) -> fmi2Status = set_real;
                "parts 1 and 3" fn fmi2SetInteger(
                    c: fmi2Component,
                    vr: *const fmi2ValueReference,
                    nvr: usize,
                    value: *const fmi2Integer,
                ) -> fmi2Status = set_integer;
                "parts 1 and 3" fn fmi2SetBoolean(
                    c: fmi2Component,
                    vr: *const fmi2ValueReference,
                    nvr: usize,
                    value: *const fmi2Boolean,
                ) -> fmi2Status = set_boolean;
                "parts 1, 2 and 3" fn fmi2SetString(
                    c: fmi2Component,
                    vr: *const fmi2ValueReference,
                    nvr: usize,
                    value: *const fmi2String,
                ) -> fmi2Status = set_string;
                "parts 1, 4 and 5" fn fmi2GetFMUstate(c: fmi2Component, FMUstate: *mut fmi2FMUstate)
                    -> fmi2Status = get_fmu_state;
                "parts 1 and 5" fn fmi2SetFMUstate(c: fmi2Component, FMUstate: fmi2FMUstate)
                    -> fmi2Status = set_fmu_state;
                "parts 1, 4 and 5" fn fmi2FreeFMUstate(c: fmi2Component, FMUstate: *mut fmi2FMUstate)
                    -> fmi2Status = free_fmu_state;
                "parts 1, 4 and 5" fn fmi2SerializedFMUstateSize(
                    c: fmi2Component,
                    FMUstate: fmi2FMUstate,
                    size: *mut usize,
                ) -> fmi2Status = serialized_fmu_state_size;
                "parts 1, 3 and 5" fn fmi2SerializeFMUstate(
                    c: fmi2Component,
                    FMUstate: fmi2FMUstate,
                    serializedState: *mut fmi2Byte,
                    size: usize,
                ) -> fmi2Status = serialize_fmu_state;
                "parts 1, 3, 4 and 5" fn fmi2DeSerializeFMUstate(
                    c: fmi2Component,
                    serializedState: *const fmi2Byte,
                    size: usize,
                    FMUstate: *mut fmi2FMUstate,
                ) -> fmi2Status = de_serialize_fmu_state;
                "part 1" fn fmi2GetDirectionalDerivative(
                    c: fmi2Component,
                    vUnknown_ref: *const fmi2ValueReference,
                    nUnknown: usize,
                    vKnown_ref: *const fmi2ValueReference,
                    nKnown: usize,
                    dvKnown: *const fmi2Real,
                    dvUnknown: *mut fmi2Real,
                ) -> fmi2Status = get_directional_derivative;
                "part 1" fn fmi2SetRealInputDerivatives(
                    c: fmi2Component,
                    vr: *const fmi2ValueReference,
                    nvr: usize,
                    order: *const fmi2Integer,
                    value: *const fmi2Real,
                ) -> fmi2Status = set_real_input_derivatives;
                "part 1" fn fmi2GetRealOutputDerivatives(
                    c: fmi2Component,
                    vr: *const fmi2ValueReference,
                    nvr: usize,
                    order: *const fmi2Integer,
                    value: *mut fmi2Real,
                ) -> fmi2Status = get_real_output_derivatives;
                "part 1" fn fmi2DoStep(
                    c: fmi2Component,
                    currentCommunicationPoint: fmi2Real,
                    communicationStepSize: fmi2Real,
                    noSetFMUStatePriorToCurrentPoint: fmi2Boolean,
                ) -> fmi2Status = do_step;
                "part 1" fn fmi2CancelStep(c: fmi2Component) -> fmi2Status = cancel_step;
                "parts 1 and 4" fn fmi2GetStatus(
                    c: fmi2Component,
                    s: fmi2StatusKind,
                    value: *mut fmi2Status,
                ) -> fmi2Status = get_status;
                "parts 1 and 4" fn fmi2GetRealStatus(
                    c: fmi2Component,
                    s: fmi2StatusKind,
                    value: *mut fmi2Real,
                ) -> fmi2Status = get_real_status;
                "part 1" fn fmi2GetIntegerStatus(
                    c: fmi2Component,
                    s: fmi2StatusKind,
                    value: *mut fmi2Integer,
                ) -> fmi2Status = get_integer_status;
                "parts 1 and 4" fn fmi2GetBooleanStatus(
                    c: fmi2Component,
                    s: fmi2StatusKind,
                    value: *mut fmi2Boolean,
                ) -> fmi2Status = get_boolean_status;
                "part 1" fn fmi2GetStringStatus(
                    c: fmi2Component,
                    s: fmi2StatusKind,
                    value: *mut fmi2String,
                ) -> fmi2Status = get_string_status;
            }
        }
    };
}

pub(crate) use export_fmi2;

#[cfg(test)]
mod tests {
    use serde::{Deserialize, Serialize};

    use super::*;
    use crate::fmi2::model::{var, FmuModel, Log, ModelInfo, Start, Variable};

    /// The layer's own test model: a tunable `gain` and the output `y = gain · t`; a negative
    /// gain makes doStep panic.
    #[derive(Clone, Serialize, Deserialize)]
    struct Probe {
        gain: f64,
        y: f64,
    }

    static PROBE_VARIABLES: [Variable; 2] = [
        var(
            "gain",
            0,
            Causality::Parameter,
            Variability::Tunable,
            Start::Real(1.0),
            None,
            "gain",
        ),
        var(
            "y",
            1,
            Causality::Output,
            Variability::Continuous,
            Start::RealCalculated,
            None,
            "gain times time",
        ),
    ];

    impl FmuModel for Probe {
        const INFO: ModelInfo = ModelInfo {
            model_identifier: "Probe",
            description: "test model of the generic FMI layer",
            default_step_s: 1.0,
            default_stop_s: 10.0,
        };
        fn variables() -> &'static [Variable] {
            &PROBE_VARIABLES
        }
        fn instantiate(_resources: &Resources) -> Result<Self, String> {
            Ok(Probe { gain: 1.0, y: 0.0 })
        }
        fn get_real(&self, vr: u32) -> f64 {
            if vr == 0 {
                self.gain
            } else {
                self.y
            }
        }
        fn set_real(&mut self, vr: u32, value: f64) {
            if vr == 0 {
                self.gain = value;
            }
        }
        fn exit_initialization(
            &mut self,
            _resources: &Resources,
            _log: &mut dyn Log,
        ) -> Result<(), String> {
            Ok(())
        }
        fn do_step(
            &mut self,
            time_s: f64,
            step_s: f64,
            _log: &mut dyn Log,
        ) -> Result<StepOutcome, String> {
            assert!(self.gain >= 0.0, "deliberate: negative gain");
            self.y = self.gain * (time_s + step_s);
            Ok(StepOutcome::Ok)
        }
    }

    static MODELS: [ModelEntry; 1] = [ModelEntry::of::<Probe>()];

    /// A probe instance without a logger (a variadic logger cannot be written in Rust; the
    /// integration tests use one in C).
    fn probe() -> Box<Instance> {
        let entry = &MODELS[0];
        Box::new(Instance {
            name: "probe".into(),
            // SAFETY: no callback, so nothing is ever called.
            logger: unsafe { Logger::new(None, ptr::null_mut(), "probe", false) },
            entry,
            resources: Resources::default(),
            state: State::Instantiated,
            model: (entry.instantiate)(&Resources::default()).unwrap(),
            start_time: 0.0,
            stop_time: None,
            time: 0.0,
            string_buffer: Vec::new(),
        })
    }

    #[test]
    fn a_panic_in_a_body_becomes_fatal_and_the_instance_accepts_only_free() {
        let mut instance = probe();
        let status = guarded(Some(&mut instance), "probe", allowed::SETUP, |_| {
            panic!("deliberate")
        });
        assert_eq!(status, fmi2Fatal);
        assert_eq!(instance.state, State::Fatal);
        let c = Box::into_raw(instance) as fmi2Component;
        // SAFETY: `c` is a live instance used by this thread alone, freed once at the end.
        unsafe {
            assert_eq!(enter_initialization_mode(c), fmi2Error);
            assert_eq!(reset(c), fmi2Error);
            assert_eq!((*(c as *const Instance)).state, State::Fatal);
            free_instance(c);
        }
    }

    #[test]
    fn a_panic_in_the_model_becomes_fatal_through_the_generic_functions() {
        let c = Box::into_raw(probe()) as fmi2Component;
        let (gain_vr, y_vr) = (0, 1);
        // SAFETY: `c` is a live instance used by this thread alone, freed once at the end; the
        // arrays are locals of the lengths passed.
        unsafe {
            assert_eq!(setup_experiment(c, 0, 0.0, 0.0, 0, 0.0), fmi2OK);
            assert_eq!(enter_initialization_mode(c), fmi2OK);
            assert_eq!(exit_initialization_mode(c), fmi2OK);
            assert_eq!(do_step(c, 0.0, 2.0, 0), fmi2OK);
            let mut y = 0.0;
            assert_eq!(get_real(c, &y_vr, 1, &mut y), fmi2OK);
            assert_eq!(y, 2.0);
            assert_eq!(set_real(c, &gain_vr, 1, &-1.0), fmi2OK);
            assert_eq!(do_step(c, 2.0, 1.0, 0), fmi2Fatal);
            assert_eq!(get_real(c, &y_vr, 1, &mut y), fmi2Error);
            free_instance(c);
        }
    }

    #[test]
    fn null_instances_and_null_arrays_are_errors_not_crashes() {
        let c = Box::into_raw(probe()) as fmi2Component;
        // SAFETY: `c` is NULL or a live instance used by this thread alone, freed once at the
        // end; NULL arrays come with lengths the functions check.
        unsafe {
            assert_eq!(terminate(ptr::null_mut()), fmi2Error);
            free_instance(ptr::null_mut());
            assert_eq!(set_real(c, ptr::null(), 0, ptr::null()), fmi2OK);
            assert_eq!(set_real(c, ptr::null(), 1, ptr::null()), fmi2Error);
            free_instance(c);
        }
    }

    #[test]
    fn communication_points_compare_with_a_tolerance() {
        assert!(is_close(3600.0 * 3.0, 0.1 * 3.0 * 36000.000000000001));
        assert!(!is_close(3600.0, 3601.0));
    }
}
