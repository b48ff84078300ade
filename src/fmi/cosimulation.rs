//! The co-simulation lifecycle, written once for both standards (the role of the Reference
//! FMUs' `cosimulation.c` under `fmi2Functions.c` and `fmi3Functions.c`): instantiation, the
//! experiment and Initialization Mode, the step, terminate, reset, debug logging, the FMU
//! state, and the rules of get and set. Each function works on the core [`Instance`] after the
//! ABI layer has turned its C arguments into Rust values and checked what only its standard
//! has; each runs inside [`guarded`](super::ffi::guarded), called by that layer with its own
//! table of allowed states.

use std::ffi::c_void;

use super::bounds::{check_declared_bounds, check_step_advances};
use super::ffi::{error, free_snapshot, slice_mut, store_snapshot, Failure, Outcome};
use super::instance::{DynModel, FmiVersion, Instance, ModelEntry, State};
use super::logging::Logger;
use super::model::{Causality, Resources, StepOutcome, Variability, Variable};
use super::snapshot::Snapshot;
use super::Status;

/// Relative and absolute tolerance of the communication-point check (doStep).
const TIME_TOLERANCE: f64 = 1e-9;

/// Whether two communication points are the same within [`TIME_TOLERANCE`].
pub fn is_close(a: f64, b: f64) -> bool {
    (a - b).abs() <= TIME_TOLERANCE * (1.0 + a.abs().max(b.abs()))
}

/// A new instance of the model of `models` whose GUID (FMI 3.0: instantiation token) is
/// `guid`, or `None` after logging why not through `logger` (`function` names the call).
/// `resources` is the decoded resource location, or why it does not decode.
pub fn instantiate(
    models: &'static [ModelEntry],
    version: FmiVersion,
    function: &str,
    name: &str,
    guid: Option<&str>,
    resources: Result<Resources, String>,
    logger: Logger,
) -> Option<Instance> {
    let fail = |message: String| {
        logger.error(&format!("{function}: {message}"));
        None
    };
    if name.is_empty() {
        return fail("missing instance name".into());
    }
    let Some(guid) = guid else {
        return fail(match version {
            FmiVersion::Fmi2 => "missing GUID".into(),
            FmiVersion::Fmi3 => "missing instantiationToken".into(),
        });
    };
    let Some(entry) = models
        .iter()
        .find(|e| e.serves(version) && e.guid(version) == guid)
    else {
        let what = match version {
            FmiVersion::Fmi2 => "GUID",
            FmiVersion::Fmi3 => "instantiationToken",
        };
        return fail(format!(
            "wrong {what} {guid}: it matches none of this library's models"
        ));
    };
    let resources = match resources {
        Ok(resources) => resources,
        Err(message) => return fail(message),
    };
    let model = match entry.new_model(version, &resources) {
        Ok(model) => model,
        Err(message) => return fail(message),
    };
    let instance = Instance {
        version,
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
        initial_outputs_current: false,
    };
    let standard = match version {
        FmiVersion::Fmi2 => "",
        FmiVersion::Fmi3 => " (FMI 3.0)",
    };
    instance.logger.log(
        Status::Ok,
        "logEvents",
        &format!("instantiated {}{standard}", entry.info.model_identifier),
    );
    Some(instance)
}

/// fmi2SetDebugLogging, fmi3SetDebugLogging: `categories` as given (none: every category).
pub fn set_debug_logging(instance: &mut Instance, on: bool, categories: &[String]) -> Outcome {
    instance
        .logger
        .set_debug_logging(on, categories)
        .map_err(Failure::Error)?;
    Ok(Status::Ok)
}

/// The experiment (fmi2SetupExperiment; FMI 3.0 passes it to fmi3EnterInitializationMode).
pub fn setup_experiment(
    instance: &mut Instance,
    start_time: f64,
    stop_time: Option<f64>,
) -> Outcome {
    if !start_time.is_finite() {
        return error(format!("startTime {start_time} is not finite"));
    }
    if let Some(stop) = stop_time {
        if !(stop.is_finite() && stop >= start_time) {
            return error(format!(
                "stopTime {stop} is not a finite time after startTime {start_time}"
            ));
        }
    }
    instance.start_time = start_time;
    instance.time = start_time;
    instance.stop_time = stop_time;
    Ok(Status::Ok)
}

/// fmi2EnterInitializationMode, fmi3EnterInitializationMode (after the experiment).
pub fn enter_initialization_mode(instance: &mut Instance) -> Outcome {
    instance.state = State::InitializationMode;
    instance.initial_outputs_current = false;
    Ok(Status::Ok)
}

/// fmi2ExitInitializationMode, fmi3ExitInitializationMode: every declared bound, the initial
/// outputs, the model's end of initialization, then Step Mode.
pub fn exit_initialization_mode(instance: &mut Instance) -> Outcome {
    check_declared_bounds(instance.variables(), instance.model.as_ref()).map_err(Failure::Error)?;
    instance.refresh_initial_outputs().map_err(Failure::Error)?;
    let mut log = Instance::model_log(&instance.logger);
    instance
        .model
        .exit_initialization(&instance.resources, &mut log)
        .map_err(Failure::Error)?;
    instance.state = State::StepComplete;
    Ok(Status::Ok)
}

/// One synchronous step from `t` by `h` (fmi2DoStep, fmi3DoStep, named `function` in the
/// warning it logs): `t` must be the last communication point, `h` a positive step that
/// advances time and ends by the stop time.
pub fn do_step(instance: &mut Instance, function: &str, t: f64, h: f64) -> Outcome {
    if !t.is_finite() || !is_close(t, instance.time) {
        return error(format!(
            "currentCommunicationPoint {t} is not the last communication point {}",
            instance.time
        ));
    }
    if !(h.is_finite() && h > 0.0) {
        return error(format!("communicationStepSize {h} must be > 0"));
    }
    check_step_advances(t, h).map_err(Failure::Error)?;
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
        StepOutcome::Ok => Status::Ok,
        StepOutcome::Warning(message) => {
            instance.logger.log(
                Status::Warning,
                "logStatusWarning",
                &format!("{function}: {message}"),
            );
            Status::Warning
        }
    })
}

/// fmi2Terminate, fmi3Terminate.
pub fn terminate(instance: &mut Instance) -> Outcome {
    instance.state = State::Terminated;
    Ok(Status::Ok)
}

/// fmi2Reset, fmi3Reset: a fresh model with its start values, back to Instantiated.
pub fn reset(instance: &mut Instance) -> Outcome {
    instance.model = instance
        .entry
        .new_model(instance.version, &instance.resources)
        .map_err(Failure::Error)?;
    instance.state = State::Instantiated;
    instance.start_time = 0.0;
    instance.stop_time = None;
    instance.time = 0.0;
    instance.initial_outputs_current = false;
    Ok(Status::Ok)
}

// ---------------------------------------------------------------------------------------------
// FMU state
// ---------------------------------------------------------------------------------------------

/// The get function of the FMU state: a snapshot into the importer's slot.
///
/// # Safety
///
/// Part 5 of the C API contract ([`super::ffi`]) holds for the state in `slot`.
pub unsafe fn get_fmu_state(instance: &mut Instance, slot: Option<&mut *mut c_void>) -> Outcome {
    let Some(slot) = slot else {
        return error("the FMU state slot is NULL");
    };
    // SAFETY: part 5 for the state in the slot, the caller's contract.
    unsafe { store_snapshot(slot, Snapshot::of(instance)) };
    Ok(Status::Ok)
}

/// The set function of the FMU state.
pub fn set_fmu_state(instance: &mut Instance, snapshot: Option<&Snapshot>) -> Outcome {
    let Some(snapshot) = snapshot else {
        return error("the FMU state is NULL");
    };
    snapshot.restore(instance).map_err(Failure::Error)?;
    Ok(Status::Ok)
}

/// The free function of the FMU state: frees the state in the slot, which becomes NULL.
///
/// # Safety
///
/// Part 5 of the C API contract holds for the state in `slot`.
pub unsafe fn free_fmu_state(slot: Option<&mut *mut c_void>) -> Outcome {
    let Some(slot) = slot else {
        return error("the FMU state slot is NULL");
    };
    // SAFETY: part 5, the caller's contract.
    unsafe { free_snapshot(slot) };
    Ok(Status::Ok)
}

/// The size of a state's bytes.
pub fn serialized_size(snapshot: Option<&Snapshot>, size: Option<&mut usize>) -> Outcome {
    let (Some(snapshot), Some(size)) = (snapshot, size) else {
        return error("the FMU state or size is NULL");
    };
    *size = snapshot.to_bytes().map_err(Failure::Error)?.len();
    Ok(Status::Ok)
}

/// A state's bytes into the importer's buffer `out` of `size` bytes.
///
/// # Safety
///
/// Part 3 of the C API contract holds for `out` and `size` (an output array).
pub unsafe fn serialize(snapshot: Option<&Snapshot>, out: *mut u8, size: usize) -> Outcome {
    let Some(snapshot) = snapshot else {
        return error("the FMU state is NULL");
    };
    let bytes = snapshot.to_bytes().map_err(Failure::Error)?;
    if size < bytes.len() {
        return error(format!(
            "the buffer has {size} bytes, the state needs {}",
            bytes.len()
        ));
    }
    // SAFETY: part 3: `out` is an output array of `size` ≥ `bytes.len()` bytes.
    unsafe { slice_mut(out, bytes.len()) }?.copy_from_slice(&bytes);
    Ok(Status::Ok)
}

/// A state read back from bytes (checked: marker, checksum, model, bounds) into the slot.
///
/// # Safety
///
/// Part 5 of the C API contract holds for the state in `slot`.
pub unsafe fn deserialize(
    instance: &Instance,
    bytes: &[u8],
    slot: Option<&mut *mut c_void>,
) -> Outcome {
    let Some(slot) = slot else {
        return error("the FMU state slot is NULL");
    };
    let snapshot =
        Snapshot::from_bytes(bytes, instance.entry, instance.version).map_err(Failure::Error)?;
    // SAFETY: part 5 for the state in the slot, the caller's contract.
    unsafe { store_snapshot(slot, snapshot) };
    Ok(Status::Ok)
}

// ---------------------------------------------------------------------------------------------
// Get and set
// ---------------------------------------------------------------------------------------------

/// Whether `v` may be set in `state`: inputs and tunable parameters at any settable point,
/// fixed parameters until initialization ends; in FMI 3.0 a structural parameter only in
/// Configuration Mode, and nothing else there (FMI 2.0 has no structural parameters: it sets
/// them as fixed ones). The error names the variable and why.
pub fn check_settable(version: FmiVersion, state: State, v: &Variable) -> Result<(), Failure> {
    let refuse = |why: String| error(format!("variable {:?} cannot be set: {why}", v.name));
    let structural = version == FmiVersion::Fmi3 && v.structural;
    if structural {
        if state == State::ConfigurationMode {
            return Ok(());
        }
        return refuse(format!(
            "it is a structural parameter, set only in Configuration Mode (call \
             fmi3EnterConfigurationMode first), and the instance is in {}",
            state.name(version)
        ));
    }
    if state == State::ConfigurationMode {
        return refuse(
            "in Configuration Mode only structural parameters are set, and it is not one".into(),
        );
    }
    let initialized = !matches!(state, State::Instantiated | State::InitializationMode);
    match (v.causality, v.variability) {
        (Causality::Input, _) | (Causality::Parameter, Variability::Tunable) => Ok(()),
        (Causality::Parameter, Variability::Fixed) if !initialized => Ok(()),
        (Causality::Parameter, _) => {
            refuse("it is a fixed parameter and the instance is already initialized".into())
        }
        _ => refuse("it is not an input or a parameter".into()),
    }
}

/// Before a read of `rows`: in Instantiated and FMI 3.0's Configuration Mode only start values
/// (and the parameters set so far) exist, so a row without one is refused; in Initialization Mode a read of a computed variable (an output, a calculated
/// parameter, a local) brings the initial outputs up to date with every value set so far.
/// Reading back a parameter or an input computes nothing, so it cannot fail on a parameter
/// that is still to be corrected.
pub fn prepare_read<'a>(
    instance: &mut Instance,
    mut rows: impl Iterator<Item = &'a Variable>,
) -> Result<(), Failure> {
    match instance.state {
        State::Instantiated | State::ConfigurationMode => match rows.find(|v| !v.has_start()) {
            Some(v) => error(format!(
                "{:?} has no start value and is computed in Initialization Mode; it cannot be \
                 read before Initialization Mode",
                v.name
            )),
            None => Ok(()),
        },
        State::InitializationMode => {
            if rows.any(|v| !matches!(v.causality, Causality::Parameter | Causality::Input)) {
                instance.refresh_initial_outputs().map_err(|e| {
                    Failure::Error(format!("the initial outputs cannot be computed: {e}"))
                })?;
            }
            Ok(())
        }
        _ => Ok(()),
    }
}

/// The body shared by every setter of both standards: each row checked settable, each value
/// validated, and only then every value written, so a call that fails changes nothing.
pub fn set_rows<T: Copy>(
    instance: &mut Instance,
    rows: &[&Variable],
    values: &[T],
    validate: impl Fn(&Variable, T) -> Result<(), String>,
    write: impl Fn(&mut dyn DynModel, &Variable, T),
) -> Outcome {
    for row in rows {
        check_settable(instance.version, instance.state, row)?;
    }
    for (row, &value) in rows.iter().zip(values) {
        validate(row, value).map_err(Failure::Error)?;
    }
    for (row, &value) in rows.iter().zip(values) {
        write(instance.model.as_mut(), row, value);
    }
    if !rows.is_empty() {
        instance.initial_outputs_current = false;
    }
    Ok(Status::Ok)
}

/// A Real value an importer may set: finite, and, for an input, within the range the
/// variable table declares (a parameter's range is checked when Initialization Mode ends, so
/// that parameters may be set in any order; an input's value is used as soon as it is set).
/// The error names the variable, the value (short, [`crate::text::short_number`]) and the
/// range.
pub fn real_value(row: &Variable, value: f64) -> Result<(), String> {
    if !value.is_finite() {
        return Err(format!("{} = {value} is not a finite number", row.name));
    }
    if row.causality == Causality::Input {
        check_input_range(row, value)?;
    }
    Ok(())
}

/// An input's value within its declared `[min, max]` (a NaN is refused too).
pub fn check_input_range(row: &Variable, value: f64) -> Result<(), String> {
    let min = row.min.unwrap_or(f64::NEG_INFINITY);
    let max = row.max.unwrap_or(f64::INFINITY);
    if min <= value && value <= max {
        return Ok(());
    }
    let bound = |b: Option<f64>| b.map_or_else(|| "unbounded".into(), crate::text::short_number);
    Err(format!(
        "input {} = {} is outside its declared range [{}, {}]",
        row.name,
        crate::text::short_number(value),
        bound(row.min),
        bound(row.max)
    ))
}

/// The longest String value an importer may set \[bytes\]: file names and dates are short, and
/// a parameter is copied into the FMU state.
pub const STRING_MAX_BYTES: usize = 4096;

/// A String value an importer may set, one rule for every String variable (file names, dates):
/// at most [`STRING_MAX_BYTES`], no leading or trailing whitespace and no control character.
/// Nothing is trimmed or changed: a value that breaks the rule is refused with a message naming
/// the variable and echoing the value capped ([`crate::text::echo`]). (Enumerations are set by
/// code, so no name is parsed.)
pub fn string_value(row: &Variable, value: &str) -> Result<(), String> {
    let refuse = |why: &str| {
        Err(format!(
            "{} = {} is refused: {why}",
            row.name,
            crate::text::echo(value)
        ))
    };
    if value.len() > STRING_MAX_BYTES {
        return refuse(&format!(
            "{} bytes, more than the {STRING_MAX_BYTES} a String variable takes",
            value.len()
        ));
    }
    if value.trim() != value {
        return refuse("it has leading or trailing whitespace (String values are not trimmed)");
    }
    if value.chars().any(char::is_control) {
        return refuse("it holds a control character");
    }
    Ok(())
}
