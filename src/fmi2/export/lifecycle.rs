//! The lifecycle functions: inquiry, instantiation, freeing, logging, the experiment set-up
//! and Initialization Mode, terminate and reset, each a call of the core.

use super::*;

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
    std::panic::catch_unwind(|| {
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
        // SAFETY: part 6: the logger may be called with this environment until
        // fmi2FreeInstance, which drops the instance and with it the logger.
        let logger = unsafe {
            Logger::new_fmi2(
                functions.logger,
                functions.componentEnvironment,
                name,
                logging_on != 0,
            )
        };
        if fmu_type != fmi2CoSimulation {
            logger.error(&format!(
                "fmi2Instantiate: fmuType {fmu_type} is not supported: lario FMUs are \
                 co-simulation only"
            ));
            return ptr::null_mut();
        }
        // SAFETY: part 2 for the resource location.
        let resources = match unsafe { c_str(resource_location) } {
            None => Ok(Resources { dir: None }),
            Some(uri) => resources_from_uri(uri).map(|dir| Resources { dir: Some(dir) }),
        };
        // SAFETY: part 2 for the GUID.
        let guid = unsafe { c_str(guid) };
        match core::instantiate(
            models,
            FmiVersion::Fmi2,
            "fmi2Instantiate",
            name,
            guid,
            resources,
            logger,
        ) {
            Some(instance) => Box::into_raw(Box::new(instance)) as fmi2Component,
            None => ptr::null_mut(),
        }
    })
    .unwrap_or(ptr::null_mut())
}

/// fmi2FreeInstance.
///
/// # Safety
///
/// Part 1 of the contract holds for `c`, which is not used again.
pub(crate) unsafe fn free_instance(c: fmi2Component) {
    // SAFETY: part 1: `c` is NULL or the `Box<Instance>` of `instantiate`, not used again.
    unsafe { ffi::free_component::<Instance>(c) }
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
    unsafe {
        guarded(
            c,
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
                core::set_debug_logging(instance, logging_on != 0, &names)
            },
        )
    }
}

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
    let stop = (stop_time_defined != 0).then_some(stop_time);
    // SAFETY: part 1 for `c`.
    unsafe {
        guarded(c, "fmi2SetupExperiment", allowed::SETUP, |instance| {
            core::setup_experiment(instance, start_time, stop)
        })
    }
}

/// fmi2EnterInitializationMode.
///
/// # Safety
///
/// Part 1 of the contract holds for `c`.
pub(crate) unsafe fn enter_initialization_mode(c: fmi2Component) -> fmi2Status {
    // SAFETY: part 1 for `c`.
    unsafe {
        guarded(
            c,
            "fmi2EnterInitializationMode",
            allowed::ENTER_INIT,
            core::enter_initialization_mode,
        )
    }
}

/// fmi2ExitInitializationMode.
///
/// # Safety
///
/// Part 1 of the contract holds for `c`.
pub(crate) unsafe fn exit_initialization_mode(c: fmi2Component) -> fmi2Status {
    // SAFETY: part 1 for `c`.
    unsafe {
        guarded(
            c,
            "fmi2ExitInitializationMode",
            allowed::EXIT_INIT,
            core::exit_initialization_mode,
        )
    }
}

/// fmi2Terminate.
///
/// # Safety
///
/// Part 1 of the contract holds for `c`.
pub(crate) unsafe fn terminate(c: fmi2Component) -> fmi2Status {
    // SAFETY: part 1 for `c`.
    unsafe { guarded(c, "fmi2Terminate", allowed::TERMINATE, core::terminate) }
}

/// fmi2Reset.
///
/// # Safety
///
/// Part 1 of the contract holds for `c`.
pub(crate) unsafe fn reset(c: fmi2Component) -> fmi2Status {
    // SAFETY: part 1 for `c`.
    unsafe { guarded(c, "fmi2Reset", allowed::RESET, core::reset) }
}
