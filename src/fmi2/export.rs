//! The 34 FMI 2.0 common and co-simulation functions, exported unprefixed (fmpy resolves all of
//! them, fmi2-notes.md §1.2). Every body runs inside [`guarded`]: a panic becomes fmi2Fatal with
//! a log line and never crosses the C boundary.

#![allow(non_snake_case, clippy::missing_safety_doc)]

use std::ffi::{c_char, CStr};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::ptr;

use super::instance::{DynModel, Instance, Snapshot, State};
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

/// Runs `body` on the instance behind `c` after the NULL and call-sequence checks, and turns
/// failures and panics into logged statuses.
unsafe fn guarded(
    c: fmi2Component,
    function: &str,
    allowed: &[State],
    body: impl FnOnce(&mut Instance) -> Outcome,
) -> fmi2Status {
    if c.is_null() {
        return fmi2Error;
    }
    let instance = c as *mut Instance;
    let result = catch_unwind(AssertUnwindSafe(|| {
        let instance = unsafe { &mut *instance };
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
                let instance = unsafe { &mut *instance };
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

unsafe fn c_str<'a>(text: fmi2String) -> Option<&'a str> {
    if text.is_null() {
        None
    } else {
        unsafe { CStr::from_ptr(text) }.to_str().ok()
    }
}

unsafe fn slice<'a, T>(data: *const T, n: usize) -> Result<&'a [T], Failure> {
    if n == 0 {
        return Ok(&[]);
    }
    if data.is_null() {
        return error("an array argument is NULL while its length is not zero");
    }
    Ok(unsafe { std::slice::from_raw_parts(data, n) })
}

unsafe fn slice_mut<'a, T>(data: *mut T, n: usize) -> Result<&'a mut [T], Failure> {
    if n == 0 {
        return Ok(&mut []);
    }
    if data.is_null() {
        return error("an array argument is NULL while its length is not zero");
    }
    Ok(unsafe { std::slice::from_raw_parts_mut(data, n) })
}

// ---------------------------------------------------------------------------------------------
// Inquire, instantiate, free, logging
// ---------------------------------------------------------------------------------------------

#[unsafe(no_mangle)]
pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
    c"default".as_ptr()
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi2GetVersion() -> *const c_char {
    c"2.0".as_ptr()
}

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
    catch_unwind(|| unsafe {
        instantiate(
            instanceName,
            fmuType,
            fmuGUID,
            fmuResourceLocation,
            functions,
            loggingOn,
        )
    })
    .unwrap_or(ptr::null_mut())
}

unsafe fn instantiate(
    instance_name: fmi2String,
    fmu_type: fmi2Type,
    guid: fmi2String,
    resource_location: fmi2String,
    functions: *const fmi2CallbackFunctions,
    logging_on: fmi2Boolean,
) -> fmi2Component {
    // Without callbacks there is nowhere to say what is wrong (as in the Reference FMUs).
    let Some(functions) = (unsafe { functions.as_ref() }) else {
        return ptr::null_mut();
    };
    if functions.logger.is_none() {
        return ptr::null_mut();
    }
    let name = unsafe { c_str(instance_name) }.unwrap_or("");
    let logger = Logger::new(
        functions.logger,
        functions.componentEnvironment,
        name,
        logging_on != 0,
    );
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
    let Some(guid) = (unsafe { c_str(guid) }) else {
        return fail("missing GUID".into());
    };
    let Some(entry) = crate::models::registry().iter().find(|e| e.guid() == guid) else {
        return fail(format!(
            "wrong GUID {guid}: it matches none of this library's models"
        ));
    };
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

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2FreeInstance(c: fmi2Component) {
    if c.is_null() {
        return;
    }
    let _ = catch_unwind(|| drop(unsafe { Box::from_raw(c as *mut Instance) }));
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetDebugLogging(
    c: fmi2Component,
    loggingOn: fmi2Boolean,
    nCategories: usize,
    categories: *const fmi2String,
) -> fmi2Status {
    unsafe {
        guarded(
            c,
            "fmi2SetDebugLogging",
            allowed::DEBUG_LOGGING,
            |instance| {
                let names = slice(categories, nCategories)?
                    .iter()
                    .map(|&p| {
                        c_str(p)
                            .map(str::to_string)
                            .ok_or_else(|| Failure::Error("a category is NULL or not UTF-8".into()))
                    })
                    .collect::<Result<Vec<_>, _>>()?;
                instance
                    .logger
                    .set_debug_logging(loggingOn != 0, &names)
                    .map_err(Failure::Error)?;
                Ok(fmi2OK)
            },
        )
    }
}

// ---------------------------------------------------------------------------------------------
// Experiment and initialization
// ---------------------------------------------------------------------------------------------

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetupExperiment(
    c: fmi2Component,
    _toleranceDefined: fmi2Boolean,
    _tolerance: fmi2Real,
    startTime: fmi2Real,
    stopTimeDefined: fmi2Boolean,
    stopTime: fmi2Real,
) -> fmi2Status {
    unsafe {
        guarded(c, "fmi2SetupExperiment", allowed::SETUP, |instance| {
            if !startTime.is_finite() {
                return error(format!("startTime {startTime} is not finite"));
            }
            if stopTimeDefined != 0 && !(stopTime.is_finite() && stopTime >= startTime) {
                return error(format!(
                    "stopTime {stopTime} is not a finite time after startTime {startTime}"
                ));
            }
            instance.start_time = startTime;
            instance.time = startTime;
            instance.stop_time = (stopTimeDefined != 0).then_some(stopTime);
            Ok(fmi2OK)
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2EnterInitializationMode(c: fmi2Component) -> fmi2Status {
    unsafe {
        guarded(
            c,
            "fmi2EnterInitializationMode",
            allowed::ENTER_INIT,
            |instance| {
                instance.state = State::InitializationMode;
                Ok(fmi2OK)
            },
        )
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2ExitInitializationMode(c: fmi2Component) -> fmi2Status {
    unsafe {
        guarded(
            c,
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
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2Terminate(c: fmi2Component) -> fmi2Status {
    unsafe {
        guarded(c, "fmi2Terminate", allowed::TERMINATE, |instance| {
            instance.state = State::Terminated;
            Ok(fmi2OK)
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2Reset(c: fmi2Component) -> fmi2Status {
    unsafe {
        guarded(c, "fmi2Reset", allowed::RESET, |instance| {
            instance.model =
                (instance.entry.instantiate)(&instance.resources).map_err(Failure::Error)?;
            instance.state = State::Instantiated;
            instance.start_time = 0.0;
            instance.stop_time = None;
            instance.time = 0.0;
            Ok(fmi2OK)
        })
    }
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
unsafe fn get_each<T>(
    c: fmi2Component,
    function: &str,
    var_type: VarType,
    (vr, nvr): (*const fmi2ValueReference, usize),
    value: *mut T,
    read: impl Fn(&dyn DynModel, u32) -> T,
) -> fmi2Status {
    unsafe {
        guarded(c, function, allowed::GET, |instance| {
            let (vrs, out) = (slice(vr, nvr)?, slice_mut(value, nvr)?);
            lookup(instance, vrs, var_type)?;
            for (slot, &r) in out.iter_mut().zip(vrs) {
                *slot = read(instance.model.as_ref(), r);
            }
            Ok(fmi2OK)
        })
    }
}

/// The body shared by the four setters: the checks, every value validated, then written, so a
/// call that fails changes nothing.
unsafe fn set_each<T: Copy>(
    c: fmi2Component,
    function: &str,
    var_type: VarType,
    (vr, nvr): (*const fmi2ValueReference, usize),
    value: *const T,
    validate: impl Fn(&str, T) -> Result<(), String>,
    write: impl Fn(&mut dyn DynModel, u32, T),
) -> fmi2Status {
    unsafe {
        guarded(c, function, allowed::SET, |instance| {
            let (vrs, values) = (slice(vr, nvr)?, slice(value, nvr)?);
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
}

fn any_value<T>(_name: &str, _value: T) -> Result<(), String> {
    Ok(())
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetReal(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Real,
) -> fmi2Status {
    unsafe {
        get_each(c, "fmi2GetReal", VarType::Real, (vr, nvr), value, |m, r| {
            m.get_real(r)
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetInteger(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Integer,
) -> fmi2Status {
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

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetBoolean(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Boolean,
) -> fmi2Status {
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

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetString(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2String,
) -> fmi2Status {
    unsafe {
        guarded(c, "fmi2GetString", allowed::GET, |instance| {
            let (vrs, out) = (slice(vr, nvr)?, slice_mut(value, nvr)?);
            lookup(instance, vrs, VarType::String)?;
            // The strings stay valid until the next fmi2GetString on this instance.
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
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetReal(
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

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetInteger(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Integer,
) -> fmi2Status {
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

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetBoolean(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Boolean,
) -> fmi2Status {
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

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetString(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2String,
) -> fmi2Status {
    let readable = |name: &str, p: fmi2String| match unsafe { c_str(p) } {
        Some(_) => Ok(()),
        None => Err(format!("the value for {name} is NULL or not UTF-8")),
    };
    unsafe {
        set_each(
            c,
            "fmi2SetString",
            VarType::String,
            (vr, nvr),
            value,
            readable,
            |m, r, p| m.set_string(r, c_str(p).unwrap_or_default()),
        )
    }
}

// ---------------------------------------------------------------------------------------------
// FMU state
// ---------------------------------------------------------------------------------------------

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetFMUstate(
    c: fmi2Component,
    FMUstate: *mut fmi2FMUstate,
) -> fmi2Status {
    unsafe {
        guarded(c, "fmi2GetFMUstate", allowed::GET_STATE, |instance| {
            let Some(slot) = FMUstate.as_mut() else {
                return error("FMUstate is NULL");
            };
            let snapshot = Snapshot::of(instance);
            // Reuse the importer's previous state object if it passes one (the standard allows it).
            if !slot.is_null() {
                *(*slot as *mut Snapshot) = snapshot;
            } else {
                *slot = Box::into_raw(Box::new(snapshot)) as fmi2FMUstate;
            }
            Ok(fmi2OK)
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetFMUstate(c: fmi2Component, FMUstate: fmi2FMUstate) -> fmi2Status {
    unsafe {
        guarded(c, "fmi2SetFMUstate", allowed::SET_STATE, |instance| {
            let Some(snapshot) = (FMUstate as *const Snapshot).as_ref() else {
                return error("FMUstate is NULL");
            };
            snapshot.restore(instance).map_err(Failure::Error)?;
            Ok(fmi2OK)
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2FreeFMUstate(
    c: fmi2Component,
    FMUstate: *mut fmi2FMUstate,
) -> fmi2Status {
    unsafe {
        guarded(c, "fmi2FreeFMUstate", allowed::SET_STATE, |_instance| {
            let Some(slot) = FMUstate.as_mut() else {
                return error("FMUstate is NULL");
            };
            if !slot.is_null() {
                drop(Box::from_raw(*slot as *mut Snapshot));
                *slot = ptr::null_mut();
            }
            Ok(fmi2OK)
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SerializedFMUstateSize(
    c: fmi2Component,
    FMUstate: fmi2FMUstate,
    size: *mut usize,
) -> fmi2Status {
    unsafe {
        guarded(
            c,
            "fmi2SerializedFMUstateSize",
            allowed::SET_STATE,
            |_instance| {
                let Some(snapshot) = (FMUstate as *const Snapshot).as_ref() else {
                    return error("FMUstate is NULL");
                };
                let Some(size) = size.as_mut() else {
                    return error("size is NULL");
                };
                *size = snapshot.to_bytes().map_err(Failure::Error)?.len();
                Ok(fmi2OK)
            },
        )
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SerializeFMUstate(
    c: fmi2Component,
    FMUstate: fmi2FMUstate,
    serializedState: *mut fmi2Byte,
    size: usize,
) -> fmi2Status {
    unsafe {
        guarded(
            c,
            "fmi2SerializeFMUstate",
            allowed::SET_STATE,
            |_instance| {
                let Some(snapshot) = (FMUstate as *const Snapshot).as_ref() else {
                    return error("FMUstate is NULL");
                };
                let bytes = snapshot.to_bytes().map_err(Failure::Error)?;
                if size < bytes.len() {
                    return error(format!(
                        "the buffer has {size} bytes, the state needs {}",
                        bytes.len()
                    ));
                }
                let out = slice_mut(serializedState as *mut u8, bytes.len())?;
                out.copy_from_slice(&bytes);
                Ok(fmi2OK)
            },
        )
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
    c: fmi2Component,
    serializedState: *const fmi2Byte,
    size: usize,
    FMUstate: *mut fmi2FMUstate,
) -> fmi2Status {
    unsafe {
        guarded(
            c,
            "fmi2DeSerializeFMUstate",
            allowed::SET_STATE,
            |instance| {
                let Some(slot) = FMUstate.as_mut() else {
                    return error("FMUstate is NULL");
                };
                let bytes = slice(serializedState as *const u8, size)?;
                let snapshot =
                    Snapshot::from_bytes(bytes, instance.entry).map_err(Failure::Error)?;
                if !slot.is_null() {
                    *(*slot as *mut Snapshot) = snapshot;
                } else {
                    *slot = Box::into_raw(Box::new(snapshot)) as fmi2FMUstate;
                }
                Ok(fmi2OK)
            },
        )
    }
}

// ---------------------------------------------------------------------------------------------
// Not supported by lario's models: exported, logged, fmi2Error
// ---------------------------------------------------------------------------------------------

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
    c: fmi2Component,
    _vUnknown_ref: *const fmi2ValueReference,
    _nUnknown: usize,
    _vKnown_ref: *const fmi2ValueReference,
    _nKnown: usize,
    _dvKnown: *const fmi2Real,
    _dvUnknown: *mut fmi2Real,
) -> fmi2Status {
    unsafe {
        guarded(
            c,
            "fmi2GetDirectionalDerivative",
            allowed::UNSUPPORTED,
            |_| {
                Err(Failure::Unsupported("directional derivatives are not provided (providesDirectionalDerivative=false)".into()))
            },
        )
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
    c: fmi2Component,
    _vr: *const fmi2ValueReference,
    _nvr: usize,
    _order: *const fmi2Integer,
    _value: *const fmi2Real,
) -> fmi2Status {
    unsafe {
        guarded(
            c,
            "fmi2SetRealInputDerivatives",
            allowed::UNSUPPORTED,
            |_| {
                Err(Failure::Unsupported("inputs are held constant over a step; input derivatives are not used (canInterpolateInputs=false)".into()))
            },
        )
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
    c: fmi2Component,
    _vr: *const fmi2ValueReference,
    _nvr: usize,
    _order: *const fmi2Integer,
    _value: *mut fmi2Real,
) -> fmi2Status {
    unsafe {
        guarded(
            c,
            "fmi2GetRealOutputDerivatives",
            allowed::UNSUPPORTED,
            |_| {
                Err(Failure::Unsupported(
                    "output derivatives are not provided (maxOutputDerivativeOrder=0)".into(),
                ))
            },
        )
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2CancelStep(c: fmi2Component) -> fmi2Status {
    unsafe {
        guarded(c, "fmi2CancelStep", allowed::UNSUPPORTED, |_| {
            Err(Failure::Unsupported(
                "steps are synchronous and never pending, so there is nothing to cancel".into(),
            ))
        })
    }
}

// ---------------------------------------------------------------------------------------------
// Stepping and status
// ---------------------------------------------------------------------------------------------

fn is_close(a: f64, b: f64) -> bool {
    (a - b).abs() <= TIME_TOLERANCE * (1.0 + a.abs().max(b.abs()))
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2DoStep(
    c: fmi2Component,
    currentCommunicationPoint: fmi2Real,
    communicationStepSize: fmi2Real,
    _noSetFMUStatePriorToCurrentPoint: fmi2Boolean,
) -> fmi2Status {
    unsafe {
        guarded(c, "fmi2DoStep", allowed::DO_STEP, |instance| {
            let (t, h) = (currentCommunicationPoint, communicationStepSize);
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
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetStatus(
    c: fmi2Component,
    s: fmi2StatusKind,
    value: *mut fmi2Status,
) -> fmi2Status {
    unsafe {
        guarded(c, "fmi2GetStatus", allowed::STATUS, |_| {
            let Some(value) = value.as_mut() else {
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
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetRealStatus(
    c: fmi2Component,
    s: fmi2StatusKind,
    value: *mut fmi2Real,
) -> fmi2Status {
    unsafe {
        guarded(c, "fmi2GetRealStatus", allowed::STATUS, |instance| {
            let Some(value) = value.as_mut() else {
                return error("value is NULL");
            };
            if s != fmi2LastSuccessfulTime {
                return Ok(fmi2Discard);
            }
            *value = instance.time;
            Ok(fmi2OK)
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetIntegerStatus(
    c: fmi2Component,
    _s: fmi2StatusKind,
    _value: *mut fmi2Integer,
) -> fmi2Status {
    unsafe {
        guarded(c, "fmi2GetIntegerStatus", allowed::STATUS, |_| {
            Ok(fmi2Discard)
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetBooleanStatus(
    c: fmi2Component,
    s: fmi2StatusKind,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    unsafe {
        guarded(c, "fmi2GetBooleanStatus", allowed::STATUS, |instance| {
            let Some(value) = value.as_mut() else {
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
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetStringStatus(
    c: fmi2Component,
    _s: fmi2StatusKind,
    _value: *mut fmi2String,
) -> fmi2Status {
    unsafe {
        guarded(c, "fmi2GetStringStatus", allowed::STATUS, |_| {
            Ok(fmi2Discard)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_panic_in_a_body_becomes_fatal_and_the_instance_accepts_only_free() {
        let model = (crate::models::registry()[0].instantiate)(&Resources::default()).unwrap();
        let mut instance = Box::new(Instance {
            name: "probe".into(),
            logger: Logger::new(None, ptr::null_mut(), "probe", false),
            entry: &crate::models::registry()[0],
            resources: Resources::default(),
            state: State::Instantiated,
            model,
            start_time: 0.0,
            stop_time: None,
            time: 0.0,
            string_buffer: Vec::new(),
        });
        let c = &mut *instance as *mut Instance as fmi2Component;
        let status = unsafe { guarded(c, "probe", allowed::SETUP, |_| panic!("deliberate")) };
        assert_eq!(status, fmi2Fatal);
        assert_eq!(instance.state, State::Fatal);
        let c = &mut *instance as *mut Instance as fmi2Component;
        assert_eq!(unsafe { fmi2EnterInitializationMode(c) }, fmi2Error);
        assert_eq!(unsafe { fmi2Reset(c) }, fmi2Error);
        assert_eq!(instance.state, State::Fatal);
    }

    #[test]
    fn communication_points_compare_with_a_tolerance() {
        assert!(is_close(3600.0 * 3.0, 0.1 * 3.0 * 36000.000000000001));
        assert!(!is_close(3600.0, 3601.0));
    }
}
