//! Instantiation, logging, Configuration and Initialization Mode, stepping, terminate, reset:
//! FMI 3.0's arguments checked and turned into the core's calls.

use std::ffi::c_char;
use std::ptr;

use super::{allowed, guarded, Instance3};
use crate::fmi::bounds::check_declared_bounds;
use crate::fmi::cosimulation as core;
use crate::fmi::ffi::{self, c_str, error, out_value, slice, Failure};
use crate::fmi::instance::{FmiVersion, ModelEntry, State};
use crate::fmi::logging::Logger;
use crate::fmi::model::Resources;
use crate::fmi::resources::resources_from_path;
use crate::fmi::Status;
use crate::fmi3::table::{table_of, Causality3};
use crate::fmi3::types::*;

/// fmi3GetVersion: `"3.0"`.
pub fn get_version() -> *const c_char {
    c"3.0".as_ptr()
}

/// fmi3InstantiateCoSimulation over `models`: the instantiation token picks the model. Event
/// mode is refused (the FMUs declare none); `earlyReturnAllowed` is accepted and never used
/// (it permits an early return, and fmi3DoStep always completes its step, as
/// `mightReturnEarlyFromDoStep="false"` declares); `visible` is ignored (no user interface);
/// the intermediate-update callback is never called. The resource path follows the core's
/// rule ([`crate::fmi::resources::resources_from_path`]): absolute, a relative one refused.
///
/// # Safety
///
/// Parts 2, 3 and 6 of the contract hold for the arguments.
#[allow(clippy::too_many_arguments)]
pub unsafe fn instantiate_co_simulation(
    models: &'static [ModelEntry],
    instance_name: fmi3String,
    instantiation_token: fmi3String,
    resource_path: fmi3String,
    _visible: fmi3Boolean,
    logging_on: fmi3Boolean,
    event_mode_used: fmi3Boolean,
    _early_return_allowed: fmi3Boolean,
    _required_intermediate_variables: *const fmi3ValueReference,
    n_required_intermediate_variables: usize,
    instance_environment: fmi3InstanceEnvironment,
    log_message: Option<fmi3LogMessageCallback>,
    _intermediate_update: fmi3IntermediateUpdateCallback,
) -> fmi3Instance {
    const FUNCTION: &str = "fmi3InstantiateCoSimulation";
    std::panic::catch_unwind(|| {
        // SAFETY: part 2 for the name.
        let name = unsafe { c_str(instance_name) }.unwrap_or("");
        // SAFETY: part 6 for the callback and environment: callable until fmi3FreeInstance,
        // which drops the instance and the logger with it.
        let logger = unsafe {
            Logger::new_fmi3(log_message, instance_environment, name, logging_on != 0)
        };
        let refused = if event_mode_used != 0 {
            Some("eventModeUsed is not supported: the FMU has no Event Mode (hasEventMode=\"false\")")
        } else if n_required_intermediate_variables != 0 {
            Some("requiredIntermediateVariables must be empty: the FMU has no Intermediate Update Mode")
        } else {
            None
        };
        if let Some(why) = refused {
            logger.error(&format!("{FUNCTION}: {why}"));
            return ptr::null_mut();
        }
        // SAFETY: part 2 for the resource path.
        let resources = match unsafe { c_str(resource_path) } {
            None => Ok(Resources { dir: None }),
            Some(path) => resources_from_path(path).map(|dir| Resources { dir: Some(dir) }),
        };
        // SAFETY: part 2 for the token.
        let token = unsafe { c_str(instantiation_token) };
        let Some(inner) = core::instantiate(
            models,
            FmiVersion::Fmi3,
            FUNCTION,
            name,
            token,
            resources,
            logger,
        ) else {
            return ptr::null_mut();
        };
        match table_of(inner.entry) {
            Ok(table) => Box::into_raw(Box::new(Instance3 { inner, table })) as fmi3Instance,
            Err(message) => {
                inner.logger.error(&format!("{FUNCTION}: {message}"));
                ptr::null_mut()
            }
        }
    })
    .unwrap_or(ptr::null_mut())
}

/// fmi3FreeInstance.
///
/// # Safety
///
/// Part 1 of the contract holds for `instance`, which is not used again.
pub unsafe fn free_instance(instance: fmi3Instance) {
    // SAFETY: part 1: NULL or the `Box<Instance3>` of instantiation, not used again.
    unsafe { ffi::free_component::<Instance3>(instance) }
}

/// fmi3SetDebugLogging: the categories of modelDescription.xml.
///
/// # Safety
///
/// Parts 1, 2 and 3 of the contract hold for the arguments.
pub unsafe fn set_debug_logging(
    c: fmi3Instance,
    logging_on: fmi3Boolean,
    n_categories: usize,
    categories: *const fmi3String,
) -> fmi3Status {
    // SAFETY: part 1 for `c`.
    unsafe {
        guarded(c, "fmi3SetDebugLogging", allowed::ANY, |instance| {
            // SAFETY: part 3 for the array.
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
            core::set_debug_logging(&mut instance.inner, logging_on != 0, &names)
        })
    }
}

/// fmi3EnterConfigurationMode: from Instantiated, to set structural parameters. (From Step
/// Mode it would enter Reconfiguration Mode, which needs tunable structural parameters; lario's
/// are fixed, so the call sequence refuses it.)
///
/// # Safety
///
/// Part 1 of the contract holds for `c`.
pub unsafe fn enter_configuration_mode(c: fmi3Instance) -> fmi3Status {
    // SAFETY: part 1 for `c`.
    unsafe {
        guarded(
            c,
            "fmi3EnterConfigurationMode",
            allowed::ENTER_CONFIGURATION,
            |instance| {
                if !instance.table.has_structural_parameters() {
                    return error(
                        "the model has no structural parameters, so there is no Configuration Mode",
                    );
                }
                instance.inner.state = State::ConfigurationMode;
                Ok(Status::Ok)
            },
        )
    }
}

/// fmi3ExitConfigurationMode: checks the declared bounds of the structural parameters, then
/// back to Instantiated.
///
/// # Safety
///
/// Part 1 of the contract holds for `c`.
pub unsafe fn exit_configuration_mode(c: fmi3Instance) -> fmi3Status {
    // SAFETY: part 1 for `c`.
    unsafe {
        guarded(
            c,
            "fmi3ExitConfigurationMode",
            allowed::EXIT_CONFIGURATION,
            |instance| {
                let structural: Vec<_> = instance
                    .table
                    .variables
                    .iter()
                    .filter(|v| v.causality == Causality3::StructuralParameter)
                    .flat_map(|v| v.elements.iter().copied().copied())
                    .collect();
                check_declared_bounds(&structural, instance.inner.model.as_ref())
                    .map_err(Failure::Error)?;
                instance.inner.state = State::Instantiated;
                instance.inner.initial_outputs_current = false;
                Ok(Status::Ok)
            },
        )
    }
}

/// fmi3EnterInitializationMode: the experiment (FMI 2.0's fmi2SetupExperiment) and the mode.
///
/// # Safety
///
/// Part 1 of the contract holds for `c`.
pub unsafe fn enter_initialization_mode(
    c: fmi3Instance,
    _tolerance_defined: fmi3Boolean,
    _tolerance: fmi3Float64,
    start_time: fmi3Float64,
    stop_time_defined: fmi3Boolean,
    stop_time: fmi3Float64,
) -> fmi3Status {
    let stop = (stop_time_defined != 0).then_some(stop_time);
    // SAFETY: part 1 for `c`.
    unsafe {
        guarded(
            c,
            "fmi3EnterInitializationMode",
            allowed::ENTER_INIT,
            |instance| {
                core::setup_experiment(&mut instance.inner, start_time, stop)?;
                core::enter_initialization_mode(&mut instance.inner)
            },
        )
    }
}

/// fmi3ExitInitializationMode: every declared bound, the initial outputs, then Step Mode.
///
/// # Safety
///
/// Part 1 of the contract holds for `c`.
pub unsafe fn exit_initialization_mode(c: fmi3Instance) -> fmi3Status {
    // SAFETY: part 1 for `c`.
    unsafe {
        guarded(
            c,
            "fmi3ExitInitializationMode",
            allowed::EXIT_INIT,
            |instance| core::exit_initialization_mode(&mut instance.inner),
        )
    }
}

/// fmi3DoStep: one synchronous step; never an event, never an early return.
///
/// # Safety
///
/// Parts 1 and 4 of the contract hold for the arguments.
#[allow(clippy::too_many_arguments)]
pub unsafe fn do_step(
    c: fmi3Instance,
    current_communication_point: fmi3Float64,
    communication_step_size: fmi3Float64,
    _no_set_fmu_state_prior_to_current_point: fmi3Boolean,
    event_handling_needed: *mut fmi3Boolean,
    terminate_simulation: *mut fmi3Boolean,
    early_return: *mut fmi3Boolean,
    last_successful_time: *mut fmi3Float64,
) -> fmi3Status {
    // SAFETY: part 1 for `c`.
    unsafe {
        guarded(c, "fmi3DoStep", allowed::DO_STEP, |instance| {
            // SAFETY: part 4 for each of the four out-values.
            let outs = unsafe {
                (
                    out_value(event_handling_needed),
                    out_value(terminate_simulation),
                    out_value(early_return),
                    out_value(last_successful_time),
                )
            };
            let (Some(event), Some(terminate), Some(early), Some(last)) = outs else {
                return error("an out-argument (eventHandlingNeeded, terminateSimulation, earlyReturn or lastSuccessfulTime) is NULL");
            };
            *event = fmi3False;
            *terminate = fmi3False;
            *early = fmi3False;
            *last = instance.inner.time;
            let status = core::do_step(
                &mut instance.inner,
                "fmi3DoStep",
                current_communication_point,
                communication_step_size,
            )?;
            *last = instance.inner.time;
            Ok(status)
        })
    }
}

/// fmi3Terminate.
///
/// # Safety
///
/// Part 1 of the contract holds for `c`.
pub unsafe fn terminate(c: fmi3Instance) -> fmi3Status {
    // SAFETY: part 1 for `c`.
    unsafe {
        guarded(c, "fmi3Terminate", allowed::TERMINATE, |instance| {
            core::terminate(&mut instance.inner)
        })
    }
}

/// fmi3Reset: a fresh model with its start values, back to Instantiated.
///
/// # Safety
///
/// Part 1 of the contract holds for `c`.
pub unsafe fn reset(c: fmi3Instance) -> fmi3Status {
    // SAFETY: part 1 for `c`.
    unsafe {
        guarded(c, "fmi3Reset", allowed::ANY, |instance| {
            core::reset(&mut instance.inner)
        })
    }
}
