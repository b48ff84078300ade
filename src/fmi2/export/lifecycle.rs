//! The lifecycle functions: inquiry, instantiation, freeing, logging, the experiment set-up
//! and initialization mode, terminate and reset.

use super::*;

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
        initial_outputs_current: false,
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
            instance.initial_outputs_current = false;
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
            check_declared_bounds((instance.entry.variables)(), instance.model.as_ref())
                .map_err(Failure::Error)?;
            instance.refresh_initial_outputs().map_err(Failure::Error)?;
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
        instance.initial_outputs_current = false;
        Ok(fmi2OK)
    })
}
