//! The exported FMI 3.0 symbols (`fmi3Functions.h` names, no prefix): each a forward to the
//! generic function of [`super::export`], or, for what lario's FMUs do not have, to
//! [`super::export::unsupported`]. The three instantiate functions need the library's list of
//! models and come from [`export_fmi3!`](crate::fmi3::export_fmi3), invoked by the module that
//! owns the models. FMI 2.0 and FMI 3.0 names differ, so one library exports both.
//!
//! # Safety
//!
//! Every function relies on the importer keeping the
//! [C API contract](crate::fmi3::export#safety).

#![allow(non_snake_case, clippy::missing_safety_doc, clippy::too_many_arguments)]

use std::ffi::c_char;

use super::export as generic;
use super::export::why;
use super::types::*;

/// Forwards whose body is one call of a generic function with the same arguments.
macro_rules! forward {
    ($(fn $name:ident($($arg:ident: $ty:ty),* $(,)?) -> $ret:ty = $generic:ident;)*) => {$(
        #[doc = concat!("`", stringify!($name), "`.")]
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $name($($arg: $ty),*) -> $ret {
            // SAFETY: the importer's arguments are passed on unchanged.
            unsafe { generic::$generic($($arg),*) }
        }
    )*};
}

/// Functions that log `why` and return fmi3Error.
macro_rules! refuse {
    ($(fn $name:ident($($ty:ty),* $(,)?) = $why:expr;)*) => {$(
        #[doc = concat!("`", stringify!($name), "`: not supported, fmi3Error.")]
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $name(instance: fmi3Instance, $(_: $ty),*) -> fmi3Status {
            // SAFETY: part 1 for `instance`; no other argument is read.
            unsafe { generic::unsupported(instance, stringify!($name), $why) }
        }
    )*};
}

/// Get and set of base types without variables.
macro_rules! no_type {
    ($(fn $name:ident($values:ty) = $type_name:literal;)*) => {$(
        #[doc = concat!("`", stringify!($name), "`: the model has no ", $type_name, " variables.")]
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $name(
            instance: fmi3Instance,
            vr: *const fmi3ValueReference,
            nvr: usize,
            _values: $values,
            _n_values: usize,
        ) -> fmi3Status {
            // SAFETY: parts 1 and 3 for `instance` and `vr`; `values` is not touched.
            unsafe { generic::no_variables_of_type(instance, stringify!($name), $type_name, vr, nvr) }
        }
    )*};
}

/// `fmi3GetVersion`: `"3.0"`.
#[unsafe(no_mangle)]
pub extern "C" fn fmi3GetVersion() -> *const c_char {
    generic::get_version()
}

/// `fmi3FreeInstance`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3FreeInstance(instance: fmi3Instance) {
    // SAFETY: part 1.
    unsafe { generic::free_instance(instance) }
}

forward! {
    fn fmi3SetDebugLogging(instance: fmi3Instance, logging_on: fmi3Boolean, n: usize, categories: *const fmi3String) -> fmi3Status = set_debug_logging;
    fn fmi3EnterConfigurationMode(instance: fmi3Instance) -> fmi3Status = enter_configuration_mode;
    fn fmi3ExitConfigurationMode(instance: fmi3Instance) -> fmi3Status = exit_configuration_mode;
    fn fmi3EnterInitializationMode(instance: fmi3Instance, tolerance_defined: fmi3Boolean, tolerance: fmi3Float64, start_time: fmi3Float64, stop_time_defined: fmi3Boolean, stop_time: fmi3Float64) -> fmi3Status = enter_initialization_mode;
    fn fmi3ExitInitializationMode(instance: fmi3Instance) -> fmi3Status = exit_initialization_mode;
    fn fmi3Terminate(instance: fmi3Instance) -> fmi3Status = terminate;
    fn fmi3Reset(instance: fmi3Instance) -> fmi3Status = reset;
    fn fmi3DoStep(instance: fmi3Instance, current_communication_point: fmi3Float64, communication_step_size: fmi3Float64, no_set_fmu_state_prior_to_current_point: fmi3Boolean, event_handling_needed: *mut fmi3Boolean, terminate_simulation: *mut fmi3Boolean, early_return: *mut fmi3Boolean, last_successful_time: *mut fmi3Float64) -> fmi3Status = do_step;
    fn fmi3GetFloat64(instance: fmi3Instance, vr: *const fmi3ValueReference, nvr: usize, values: *mut fmi3Float64, n_values: usize) -> fmi3Status = get_float64;
    fn fmi3GetInt32(instance: fmi3Instance, vr: *const fmi3ValueReference, nvr: usize, values: *mut fmi3Int32, n_values: usize) -> fmi3Status = get_int32;
    fn fmi3GetBoolean(instance: fmi3Instance, vr: *const fmi3ValueReference, nvr: usize, values: *mut fmi3Boolean, n_values: usize) -> fmi3Status = get_boolean;
    fn fmi3GetString(instance: fmi3Instance, vr: *const fmi3ValueReference, nvr: usize, values: *mut fmi3String, n_values: usize) -> fmi3Status = get_string;
    fn fmi3SetFloat64(instance: fmi3Instance, vr: *const fmi3ValueReference, nvr: usize, values: *const fmi3Float64, n_values: usize) -> fmi3Status = set_float64;
    fn fmi3SetInt32(instance: fmi3Instance, vr: *const fmi3ValueReference, nvr: usize, values: *const fmi3Int32, n_values: usize) -> fmi3Status = set_int32;
    fn fmi3GetInt64(instance: fmi3Instance, vr: *const fmi3ValueReference, nvr: usize, values: *mut fmi3Int64, n_values: usize) -> fmi3Status = get_int64;
    fn fmi3SetInt64(instance: fmi3Instance, vr: *const fmi3ValueReference, nvr: usize, values: *const fmi3Int64, n_values: usize) -> fmi3Status = set_int64;
    fn fmi3SetBoolean(instance: fmi3Instance, vr: *const fmi3ValueReference, nvr: usize, values: *const fmi3Boolean, n_values: usize) -> fmi3Status = set_boolean;
    fn fmi3SetString(instance: fmi3Instance, vr: *const fmi3ValueReference, nvr: usize, values: *const fmi3String, n_values: usize) -> fmi3Status = set_string;
    fn fmi3GetNumberOfVariableDependencies(instance: fmi3Instance, vr: fmi3ValueReference, n: *mut usize) -> fmi3Status = get_number_of_variable_dependencies;
    fn fmi3GetVariableDependencies(instance: fmi3Instance, dependent: fmi3ValueReference, element_indices_of_dependent: *mut usize, independents: *mut fmi3ValueReference, element_indices_of_independents: *mut usize, kinds: *mut fmi3DependencyKind, n: usize) -> fmi3Status = get_variable_dependencies;
    fn fmi3GetFMUState(instance: fmi3Instance, state: *mut fmi3FMUState) -> fmi3Status = get_fmu_state;
    fn fmi3SetFMUState(instance: fmi3Instance, state: fmi3FMUState) -> fmi3Status = set_fmu_state;
    fn fmi3FreeFMUState(instance: fmi3Instance, state: *mut fmi3FMUState) -> fmi3Status = free_fmu_state;
    fn fmi3SerializedFMUStateSize(instance: fmi3Instance, state: fmi3FMUState, size: *mut usize) -> fmi3Status = serialized_fmu_state_size;
    fn fmi3SerializeFMUState(instance: fmi3Instance, state: fmi3FMUState, bytes: *mut fmi3Byte, size: usize) -> fmi3Status = serialize_fmu_state;
    fn fmi3DeserializeFMUState(instance: fmi3Instance, bytes: *const fmi3Byte, size: usize, state: *mut fmi3FMUState) -> fmi3Status = deserialize_fmu_state;
}

no_type! {
    fn fmi3GetFloat32(*mut fmi3Float32) = "Float32";
    fn fmi3GetInt8(*mut fmi3Int8) = "Int8";
    fn fmi3GetUInt8(*mut fmi3UInt8) = "UInt8";
    fn fmi3GetInt16(*mut fmi3Int16) = "Int16";
    fn fmi3GetUInt16(*mut fmi3UInt16) = "UInt16";
    fn fmi3GetUInt32(*mut fmi3UInt32) = "UInt32";
    fn fmi3GetUInt64(*mut fmi3UInt64) = "UInt64";
    fn fmi3SetFloat32(*const fmi3Float32) = "Float32";
    fn fmi3SetInt8(*const fmi3Int8) = "Int8";
    fn fmi3SetUInt8(*const fmi3UInt8) = "UInt8";
    fn fmi3SetInt16(*const fmi3Int16) = "Int16";
    fn fmi3SetUInt16(*const fmi3UInt16) = "UInt16";
    fn fmi3SetUInt32(*const fmi3UInt32) = "UInt32";
    fn fmi3SetUInt64(*const fmi3UInt64) = "UInt64";
}

/// `fmi3GetBinary`: the model has no Binary variables.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3GetBinary(
    instance: fmi3Instance,
    vr: *const fmi3ValueReference,
    nvr: usize,
    _value_sizes: *mut usize,
    _values: *mut fmi3Binary,
    _n_values: usize,
) -> fmi3Status {
    // SAFETY: parts 1 and 3 for `instance` and `vr`.
    unsafe { generic::no_variables_of_type(instance, "fmi3GetBinary", "Binary", vr, nvr) }
}

/// `fmi3SetBinary`: the model has no Binary variables.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3SetBinary(
    instance: fmi3Instance,
    vr: *const fmi3ValueReference,
    nvr: usize,
    _value_sizes: *const usize,
    _values: *const fmi3Binary,
    _n_values: usize,
) -> fmi3Status {
    // SAFETY: parts 1 and 3 for `instance` and `vr`.
    unsafe { generic::no_variables_of_type(instance, "fmi3SetBinary", "Binary", vr, nvr) }
}

refuse! {
    fn fmi3GetClock(*const fmi3ValueReference, usize, *mut fmi3Clock) = why::CLOCKS;
    fn fmi3SetClock(*const fmi3ValueReference, usize, *const fmi3Clock) = why::CLOCKS;
    fn fmi3GetIntervalDecimal(*const fmi3ValueReference, usize, *mut fmi3Float64, *mut fmi3IntervalQualifier) = why::CLOCKS;
    fn fmi3GetIntervalFraction(*const fmi3ValueReference, usize, *mut fmi3UInt64, *mut fmi3UInt64, *mut fmi3IntervalQualifier) = why::CLOCKS;
    fn fmi3GetShiftDecimal(*const fmi3ValueReference, usize, *mut fmi3Float64) = why::CLOCKS;
    fn fmi3GetShiftFraction(*const fmi3ValueReference, usize, *mut fmi3UInt64, *mut fmi3UInt64) = why::CLOCKS;
    fn fmi3SetIntervalDecimal(*const fmi3ValueReference, usize, *const fmi3Float64) = why::CLOCKS;
    fn fmi3SetIntervalFraction(*const fmi3ValueReference, usize, *const fmi3UInt64, *const fmi3UInt64) = why::CLOCKS;
    fn fmi3SetShiftDecimal(*const fmi3ValueReference, usize, *const fmi3Float64) = why::CLOCKS;
    fn fmi3SetShiftFraction(*const fmi3ValueReference, usize, *const fmi3UInt64, *const fmi3UInt64) = why::CLOCKS;
    fn fmi3EnterEventMode() = why::EVENT_MODE;
    fn fmi3EvaluateDiscreteStates() = why::EVENT_MODE;
    fn fmi3UpdateDiscreteStates(*mut fmi3Boolean, *mut fmi3Boolean, *mut fmi3Boolean, *mut fmi3Boolean, *mut fmi3Boolean, *mut fmi3Float64) = why::EVENT_MODE;
    fn fmi3EnterStepMode() = "the instance enters Step Mode at fmi3ExitInitializationMode; fmi3EnterStepMode follows Event Mode, which the FMU does not have";
    fn fmi3GetDirectionalDerivative(*const fmi3ValueReference, usize, *const fmi3ValueReference, usize, *const fmi3Float64, usize, *mut fmi3Float64, usize) = why::DERIVATIVES;
    fn fmi3GetAdjointDerivative(*const fmi3ValueReference, usize, *const fmi3ValueReference, usize, *const fmi3Float64, usize, *mut fmi3Float64, usize) = why::DERIVATIVES;
    fn fmi3GetOutputDerivatives(*const fmi3ValueReference, usize, *const fmi3Int32, *mut fmi3Float64, usize) = why::OUTPUT_DERIVATIVES;
    fn fmi3EnterContinuousTimeMode() = why::MODEL_EXCHANGE;
    fn fmi3CompletedIntegratorStep(fmi3Boolean, *mut fmi3Boolean, *mut fmi3Boolean) = why::MODEL_EXCHANGE;
    fn fmi3SetTime(fmi3Float64) = why::MODEL_EXCHANGE;
    fn fmi3SetContinuousStates(*const fmi3Float64, usize) = why::MODEL_EXCHANGE;
    fn fmi3GetContinuousStateDerivatives(*mut fmi3Float64, usize) = why::MODEL_EXCHANGE;
    fn fmi3GetEventIndicators(*mut fmi3Float64, usize) = why::MODEL_EXCHANGE;
    fn fmi3GetContinuousStates(*mut fmi3Float64, usize) = why::MODEL_EXCHANGE;
    fn fmi3GetNominalsOfContinuousStates(*mut fmi3Float64, usize) = why::MODEL_EXCHANGE;
    fn fmi3GetNumberOfEventIndicators(*mut usize) = why::MODEL_EXCHANGE;
    fn fmi3GetNumberOfContinuousStates(*mut usize) = why::MODEL_EXCHANGE;
    fn fmi3ActivateModelPartition(fmi3ValueReference, fmi3Float64) = why::SCHEDULED_EXECUTION;
}

/// Exports the three FMI 3.0 instantiate functions for a list of models (the rest of the C API
/// is in [`crate::fmi3::c_api`]): `fmi3InstantiateCoSimulation` picks the model by its
/// instantiation token; the other two refuse. Invoke it once, in the module that owns the
/// models, beside `export_fmi2!`.
macro_rules! export_fmi3 {
    ($models:path; $(#[$api_attr:meta])* $api_vis:vis mod $api:ident;) => {
        $(#[$api_attr])*
        #[allow(non_snake_case, clippy::too_many_arguments)]
        $api_vis mod $api {
            use $crate::fmi3::export as generic;
            use $crate::fmi3::types::*;

            /// `fmi3InstantiateCoSimulation` over the library's models.
            ///
            /// # Safety
            ///
            /// The [C API contract](crate::fmi3::export#safety), parts 2, 3 and 6.
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3InstantiateCoSimulation(
                instance_name: fmi3String,
                instantiation_token: fmi3String,
                resource_path: fmi3String,
                visible: fmi3Boolean,
                logging_on: fmi3Boolean,
                event_mode_used: fmi3Boolean,
                early_return_allowed: fmi3Boolean,
                required_intermediate_variables: *const fmi3ValueReference,
                n_required_intermediate_variables: usize,
                instance_environment: fmi3InstanceEnvironment,
                log_message: Option<fmi3LogMessageCallback>,
                intermediate_update: fmi3IntermediateUpdateCallback,
            ) -> fmi3Instance {
                // SAFETY: the importer's arguments, passed on unchanged.
                unsafe {
                    generic::instantiate_co_simulation(
                        &$models,
                        instance_name,
                        instantiation_token,
                        resource_path,
                        visible,
                        logging_on,
                        event_mode_used,
                        early_return_allowed,
                        required_intermediate_variables,
                        n_required_intermediate_variables,
                        instance_environment,
                        log_message,
                        intermediate_update,
                    )
                }
            }

            /// `fmi3InstantiateModelExchange`: co-simulation only, NULL.
            ///
            /// # Safety
            ///
            /// The [C API contract](crate::fmi3::export#safety), parts 2 and 6.
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3InstantiateModelExchange(
                instance_name: fmi3String,
                _instantiation_token: fmi3String,
                _resource_path: fmi3String,
                _visible: fmi3Boolean,
                _logging_on: fmi3Boolean,
                instance_environment: fmi3InstanceEnvironment,
                log_message: Option<fmi3LogMessageCallback>,
            ) -> fmi3Instance {
                // SAFETY: parts 2 and 6.
                unsafe { generic::instantiate_other("ModelExchange", instance_name, instance_environment, log_message) }
            }

            /// `fmi3InstantiateScheduledExecution`: co-simulation only, NULL.
            ///
            /// # Safety
            ///
            /// The [C API contract](crate::fmi3::export#safety), parts 2 and 6.
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3InstantiateScheduledExecution(
                instance_name: fmi3String,
                _instantiation_token: fmi3String,
                _resource_path: fmi3String,
                _visible: fmi3Boolean,
                _logging_on: fmi3Boolean,
                instance_environment: fmi3InstanceEnvironment,
                log_message: Option<fmi3LogMessageCallback>,
                _clock_update: fmi3ClockUpdateCallback,
                _lock_preemption: fmi3LockPreemptionCallback,
                _unlock_preemption: fmi3UnlockPreemptionCallback,
            ) -> fmi3Instance {
                // SAFETY: parts 2 and 6.
                unsafe { generic::instantiate_other("ScheduledExecution", instance_name, instance_environment, log_message) }
            }
        }
    };
}

pub(crate) use export_fmi3;
