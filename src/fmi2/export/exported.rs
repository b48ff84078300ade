//! `export_fmi2!`: the unprefixed C symbols for a list of models.

// ---------------------------------------------------------------------------------------------
// The exported symbols
// ---------------------------------------------------------------------------------------------

/// Exports the FMI 2.0 C API of a library for a list of models: invoked once, by the module that
/// owns the models, so the generic layer never names them.
///
/// ```text
/// crate::fmi2::export_fmi2! {
///     /// Every model of this library.
///     pub static MODELS = [Reservoir, ScenarioMpc] and fmi2_variant_of [ScenarioMpc];
///     /// The library's C API.
///     pub mod c_api;
/// }
/// ```
///
/// expands to
///
/// - `pub static MODELS: [ModelEntry; 3]`, one [`ModelEntry`](crate::fmi::ModelEntry) per model type (each an
///   [`FmuModel`](crate::fmi::FmuModel)), in the order given, then one per FMI 2.0 variant
///   (`and fmi2_variant_of [...]`, optional: models whose `ModelInfo::fmi2_variant` is set);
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
/// [C API contract](crate::fmi::ffi#safety); each one's `# Safety` section says which parts.
macro_rules! export_fmi2 {
    // One forward per function: the generic function under the standard's C name.
    (@forward $(
        $parts:literal fn $name:ident($($arg:ident: $ty:ty),* $(,)?) $(-> $ret:ty)? = $generic:ident;
    )*) => {$(
        #[doc = concat!("`", stringify!($name), "`, exported unprefixed.")]
        #[doc = ""]
        #[doc = "# Safety"]
        #[doc = ""]
        #[doc = concat!("The [C API contract](crate::fmi::ffi#safety), ", $parts, ".")]
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $name($($arg: $ty),*) $(-> $ret)? {
            // SAFETY: the importer's arguments are passed on unchanged, so the parts of the
            // contract it keeps for this function are the ones the generic one needs.
            unsafe { generic::$generic($($arg),*) }
        }
    )*};
    (
        $(#[$models_attr:meta])*
        $models_vis:vis static $models:ident = [$($model:ty),+ $(,)?]
            $(and fmi2_variant_of [$($variant:ty),+ $(,)?])?;
        $(#[$api_attr:meta])*
        $api_vis:vis mod $api:ident;
    ) => {
        $(#[$models_attr])*
        $models_vis static $models: [
            $crate::fmi::ModelEntry;
            [$(stringify!($model)),+ $($(, stringify!($variant))+)?].len()
        ] = [
            $($crate::fmi::ModelEntry::of::<$model>()),+
            $($(, $crate::fmi::ModelEntry::fmi2_variant_of::<$variant>())+)?
        ];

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
            /// The [C API contract](crate::fmi::ffi#safety), parts 2 and 6.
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
