//! Instantiation, logging, Configuration and Initialization Mode, stepping, terminate, reset.

use std::ffi::c_char;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::ptr;

use super::{allowed, guarded, instance, Instance3};
use crate::fmi2::bounds::{check_declared_bounds, check_step_advances};
use crate::fmi2::export::{c_str, error, is_close, out_value, slice, Failure};
use crate::fmi2::instance::{Instance, ModelEntry, State};
use crate::fmi2::logging::Logger;
use crate::fmi2::model::{Resources, StepOutcome};
use crate::fmi2::resources::resources_from_uri;
use crate::fmi3::table::{table_of, Causality3};
use crate::fmi3::types::*;

/// fmi3GetVersion: `"3.0"`.
pub fn get_version() -> *const c_char {
    c"3.0".as_ptr()
}

/// fmi3InstantiateCoSimulation over `models`: the instantiation token picks the model. Event
/// mode and early return are refused (the FMUs declare neither); `visible` is ignored (no user
/// interface); the intermediate-update callback is never called.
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
    early_return_allowed: fmi3Boolean,
    _required_intermediate_variables: *const fmi3ValueReference,
    n_required_intermediate_variables: usize,
    instance_environment: fmi3InstanceEnvironment,
    log_message: Option<fmi3LogMessageCallback>,
    _intermediate_update: fmi3IntermediateUpdateCallback,
) -> fmi3Instance {
    catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: part 2 for the name.
        let name = unsafe { c_str(instance_name) }.unwrap_or("");
        // SAFETY: part 6 for the callback and environment: callable until fmi3FreeInstance,
        // which drops the instance and the logger with it.
        let logger = unsafe {
            Logger::new_fmi3(log_message, instance_environment, name, logging_on != 0)
        };
        let fail = |message: String| {
            logger.error(&format!("fmi3InstantiateCoSimulation: {message}"));
            ptr::null_mut()
        };
        if name.is_empty() {
            return fail("missing instance name".into());
        }
        if event_mode_used != 0 {
            return fail("eventModeUsed is not supported: the FMU has no Event Mode (hasEventMode=\"false\")".into());
        }
        if early_return_allowed != 0 {
            return fail("earlyReturnAllowed is not supported: fmi3DoStep always completes its step (mightReturnEarlyFromDoStep=\"false\")".into());
        }
        if n_required_intermediate_variables != 0 {
            return fail("requiredIntermediateVariables must be empty: the FMU has no Intermediate Update Mode".into());
        }
        // SAFETY: part 2 for the token.
        let Some(token) = (unsafe { c_str(instantiation_token) }) else {
            return fail("missing instantiationToken".into());
        };
        let Some(entry) = models.iter().find(|e| e.guid() == token) else {
            return fail(format!("wrong instantiationToken {token}: it matches none of this library's models"));
        };
        let table = match table_of(entry) {
            Ok(table) => table,
            Err(message) => return fail(message),
        };
        // SAFETY: part 2 for the resource path.
        let resources = match unsafe { c_str(resource_path) } {
            None => Resources { dir: None },
            Some(path) => match resource_dir(path) {
                Ok(dir) => Resources { dir: Some(dir) },
                Err(message) => return fail(message),
            },
        };
        let model = match (entry.instantiate)(&resources) {
            Ok(model) => model,
            Err(message) => return fail(message),
        };
        let instance = Box::new(Instance3 {
            inner: Instance {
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
            },
            table,
        });
        instance.inner.logger.log(
            fmi3OK,
            "logEvents",
            &format!("instantiated {} (FMI 3.0)", entry.info.model_identifier),
        );
        Box::into_raw(instance) as fmi3Instance
    }))
    .unwrap_or(ptr::null_mut())
}

/// FMI 3.0 passes `resourcePath`, a file-system path to `resources/` (with a trailing
/// separator), where FMI 2.0 passed a URI; a `file:` URI is accepted too.
fn resource_dir(path: &str) -> Result<std::path::PathBuf, String> {
    if path.starts_with("file:") {
        return resources_from_uri(path);
    }
    let dir = std::path::PathBuf::from(path);
    if dir.is_dir() {
        Ok(dir)
    } else {
        Err(format!("resourcePath {path:?} is not a folder"))
    }
}

/// fmi3FreeInstance.
///
/// # Safety
///
/// Part 1 of the contract holds for `instance`, which is not used again.
pub unsafe fn free_instance(instance: fmi3Instance) {
    if instance.is_null() {
        return;
    }
    // SAFETY: part 1: the `Box<Instance3>` instantiation leaked, not yet freed, not in use.
    let boxed = unsafe { Box::from_raw(instance as *mut Instance3) };
    let _ = catch_unwind(AssertUnwindSafe(|| drop(boxed)));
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
    let instance = unsafe { instance(c) };
    guarded(instance, "fmi3SetDebugLogging", allowed::ANY, |instance| {
        // SAFETY: part 3 for the array, part 2 for each string in it.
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
            .inner
            .logger
            .set_debug_logging(logging_on != 0, &names)
            .map_err(Failure::Error)?;
        Ok(fmi3OK)
    })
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
    let instance = unsafe { instance(c) };
    guarded(
        instance,
        "fmi3EnterConfigurationMode",
        allowed::ENTER_CONFIGURATION,
        |instance| {
            if !instance.table.has_structural_parameters() {
                return error(
                    "the model has no structural parameters, so there is no Configuration Mode",
                );
            }
            instance.inner.state = State::ConfigurationMode;
            Ok(fmi3OK)
        },
    )
}

/// fmi3ExitConfigurationMode: checks the declared bounds of the structural parameters, then
/// back to Instantiated.
///
/// # Safety
///
/// Part 1 of the contract holds for `c`.
pub unsafe fn exit_configuration_mode(c: fmi3Instance) -> fmi3Status {
    // SAFETY: part 1 for `c`.
    let instance = unsafe { instance(c) };
    guarded(
        instance,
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
            Ok(fmi3OK)
        },
    )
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
    // SAFETY: part 1 for `c`.
    let instance = unsafe { instance(c) };
    guarded(
        instance,
        "fmi3EnterInitializationMode",
        allowed::ENTER_INIT,
        |instance| {
            if !start_time.is_finite() {
                return error(format!("startTime {start_time} is not finite"));
            }
            if stop_time_defined != 0 && !(stop_time.is_finite() && stop_time >= start_time) {
                return error(format!(
                    "stopTime {stop_time} is not a finite time after startTime {start_time}"
                ));
            }
            let inner = &mut instance.inner;
            inner.start_time = start_time;
            inner.time = start_time;
            inner.stop_time = (stop_time_defined != 0).then_some(stop_time);
            inner.state = State::InitializationMode;
            inner.initial_outputs_current = false;
            Ok(fmi3OK)
        },
    )
}

/// fmi3ExitInitializationMode: every declared bound, the initial outputs, then Step Mode.
///
/// # Safety
///
/// Part 1 of the contract holds for `c`.
pub unsafe fn exit_initialization_mode(c: fmi3Instance) -> fmi3Status {
    // SAFETY: part 1 for `c`.
    let instance = unsafe { instance(c) };
    guarded(
        instance,
        "fmi3ExitInitializationMode",
        allowed::EXIT_INIT,
        |instance| {
            let inner = &mut instance.inner;
            check_declared_bounds((inner.entry.variables)(), inner.model.as_ref())
                .map_err(Failure::Error)?;
            inner.refresh_initial_outputs().map_err(Failure::Error)?;
            let mut log = Instance::model_log(&inner.logger);
            inner
                .model
                .exit_initialization(&inner.resources, &mut log)
                .map_err(Failure::Error)?;
            inner.state = State::StepComplete;
            Ok(fmi3OK)
        },
    )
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
    let instance = unsafe { instance(c) };
    guarded(instance, "fmi3DoStep", allowed::DO_STEP, |instance| {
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
        let inner = &mut instance.inner;
        *last = inner.time;
        let (t, h) = (current_communication_point, communication_step_size);
        if !t.is_finite() || !is_close(t, inner.time) {
            return error(format!(
                "currentCommunicationPoint {t} is not the last communication point {}",
                inner.time
            ));
        }
        if !(h.is_finite() && h > 0.0) {
            return error(format!("communicationStepSize {h} must be > 0"));
        }
        check_step_advances(t, h).map_err(Failure::Error)?;
        if let Some(stop) = inner.stop_time {
            if t + h > stop && !is_close(t + h, stop) {
                return error(format!("the step to {} passes the stop time {stop}", t + h));
            }
        }
        let mut log = Instance::model_log(&inner.logger);
        let outcome = inner
            .model
            .do_step(inner.time, h, &mut log)
            .map_err(Failure::Error)?;
        inner.time = t + h;
        *last = inner.time;
        Ok(match outcome {
            StepOutcome::Ok => fmi3OK,
            StepOutcome::Warning(message) => {
                inner.logger.log(
                    fmi3Warning,
                    "logStatusWarning",
                    &format!("fmi3DoStep: {message}"),
                );
                fmi3Warning
            }
        })
    })
}

/// fmi3Terminate.
///
/// # Safety
///
/// Part 1 of the contract holds for `c`.
pub unsafe fn terminate(c: fmi3Instance) -> fmi3Status {
    // SAFETY: part 1 for `c`.
    let instance = unsafe { instance(c) };
    guarded(instance, "fmi3Terminate", allowed::TERMINATE, |instance| {
        instance.inner.state = State::Terminated;
        Ok(fmi3OK)
    })
}

/// fmi3Reset: a fresh model with its start values, back to Instantiated.
///
/// # Safety
///
/// Part 1 of the contract holds for `c`.
pub unsafe fn reset(c: fmi3Instance) -> fmi3Status {
    // SAFETY: part 1 for `c`.
    let instance = unsafe { instance(c) };
    guarded(instance, "fmi3Reset", allowed::ANY, |instance| {
        let inner = &mut instance.inner;
        inner.model = (inner.entry.instantiate)(&inner.resources).map_err(Failure::Error)?;
        inner.state = State::Instantiated;
        inner.start_time = 0.0;
        inner.stop_time = None;
        inner.time = 0.0;
        inner.initial_outputs_current = false;
        Ok(fmi3OK)
    })
}
