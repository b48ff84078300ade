//! The FMI 3.0 state machine through the exported functions, in process: wrong call orders are
//! refused with fmi3Error and a plain message; structural parameters only in Configuration
//! Mode, with their bounds; arrays move all their elements; the FMU state round-trips.

use std::ffi::{c_char, c_void, CStr, CString};
use std::ptr;
use std::sync::Mutex;

use crate::fmi3::c_api::*;
use crate::fmi3::table::table_of;
use crate::fmi3::types::*;
use crate::models::c_api3::fmi3InstantiateCoSimulation;

thread_local! {
    /// Each test's messages: the tests run on their own threads and call on them.
    static LOG: Mutex<Vec<String>> = const { Mutex::new(Vec::new()) };
}

unsafe extern "C" fn logger(
    _env: *mut c_void,
    status: i32,
    _category: *const c_char,
    message: *const c_char,
) {
    // SAFETY: the layer passes a NUL-terminated message.
    let text = unsafe { CStr::from_ptr(message) }
        .to_string_lossy()
        .into_owned();
    LOG.with(|log| log.lock().unwrap().push(format!("{status}: {text}")));
}

fn last_log() -> String {
    LOG.with(|log| log.lock().unwrap().last().cloned().unwrap_or_default())
}

fn instantiate(model: &str) -> fmi3Instance {
    let entry = crate::models::by_identifier(model).unwrap();
    let name = CString::new("probe").unwrap();
    let token = CString::new(entry.guid(crate::fmi::FmiVersion::Fmi3)).unwrap();
    // SAFETY: valid strings and a logger of the right signature.
    // SAFETY: an instance of this library, local buffers of the lengths passed.
    let i = unsafe {
        fmi3InstantiateCoSimulation(
            name.as_ptr(),
            token.as_ptr(),
            ptr::null(),
            0,
            0,
            0,
            0,
            ptr::null(),
            0,
            ptr::null_mut(),
            Some(logger),
            None,
        )
    };
    if model == "Reservoir" && !i.is_null() {
        inflow_from_input(i);
    }
    i
}

/// A Reservoir instantiated with no resources has no inflow table (its default source): the
/// inflow input instead. Called again after each fmi3Reset, which restores the start values.
fn inflow_from_input(i: fmi3Instance) {
    let vr = vr_of("Reservoir", "inflow_from_table");
    let off: fmi3Boolean = 0;
    // SAFETY: an instance of this library, one value reference, one value.
    assert_eq!(unsafe { fmi3SetBoolean(i, &vr, 1, &off, 1) }, fmi3OK);
}

fn vr_of(model: &str, name: &str) -> u32 {
    let table = table_of(crate::models::by_identifier(model).unwrap()).unwrap();
    table.variables.iter().find(|v| v.name == name).unwrap().vr
}

#[test]
fn wrong_call_orders_are_refused_with_a_plain_message() {
    let i = instantiate("Reservoir");
    assert!(!i.is_null());
    // SAFETY: an instance of this library, local buffers of the lengths passed.
    unsafe {
        let (mut e, mut t, mut r, mut last) = (0u8, 0u8, 0u8, 0.0);
        assert_eq!(
            fmi3DoStep(i, 0.0, 3600.0, 1, &mut e, &mut t, &mut r, &mut last),
            fmi3Error
        );
        let message = last_log();
        assert!(
            message.contains("illegal call sequence: fmi3DoStep in state Instantiated"),
            "{message}"
        );
        // The error state allows reset, which makes a fresh instance.
        assert_eq!(fmi3ExitInitializationMode(i), fmi3Error);
        assert_eq!(fmi3Reset(i), fmi3OK);
        assert_eq!(fmi3EnterInitializationMode(i, 0, 0.0, 0.0, 0, 0.0), fmi3OK);
        assert_eq!(
            fmi3EnterInitializationMode(i, 0, 0.0, 0.0, 0, 0.0),
            fmi3Error
        );
        assert!(last_log().contains("fmi3EnterInitializationMode in state Initialization Mode"));
        assert_eq!(fmi3Reset(i), fmi3OK);
        // Reservoir has no structural parameter: no Configuration Mode.
        assert_eq!(fmi3EnterConfigurationMode(i), fmi3Error);
        assert!(
            last_log().contains("no structural parameters"),
            "{}",
            last_log()
        );
        assert_eq!(fmi3Reset(i), fmi3OK);
        // Event mode and clocks do not exist; the state is kept.
        assert_eq!(fmi3EnterEventMode(i), fmi3Error);
        assert!(last_log().contains("no Event Mode"), "{}", last_log());
        inflow_from_input(i);
        assert_eq!(
            fmi3EnterInitializationMode(i, 0, 0.0, 0.0, 1, 7200.0),
            fmi3OK
        );
        assert_eq!(fmi3ExitInitializationMode(i), fmi3OK);
        assert_eq!(
            fmi3DoStep(i, 0.0, 3600.0, 1, &mut e, &mut t, &mut r, &mut last),
            fmi3OK
        );
        assert_eq!((e, t, r, last), (0, 0, 0, 3600.0));
        let time = 0u32;
        let mut now = 0.0;
        assert_eq!(fmi3GetFloat64(i, &time, 1, &mut now, 1), fmi3OK);
        assert_eq!(now, 3600.0);
        // A fixed parameter after initialization, and the independent variable, cannot be set.
        let area = vr_of("Reservoir", "area");
        assert_eq!(fmi3SetFloat64(i, &area, 1, &1.0, 1), fmi3Error);
        assert!(
            last_log().contains("fixed parameter and the instance is already initialized"),
            "{}",
            last_log()
        );
        fmi3FreeInstance(i);
    }
}

#[test]
fn structural_parameters_are_set_in_configuration_mode_within_their_bounds() {
    let i = instantiate("ScenarioMPC");
    assert!(!i.is_null());
    let horizon = vr_of("ScenarioMPC", "horizon");
    // SAFETY: an instance of this library, local buffers of the lengths passed.
    unsafe {
        assert_eq!(fmi3SetInt32(i, &horizon, 1, &24, 1), fmi3Error);
        assert!(
            last_log().contains("structural parameter, set only in Configuration Mode"),
            "{}",
            last_log()
        );
        assert_eq!(fmi3Reset(i), fmi3OK);
        assert_eq!(fmi3EnterConfigurationMode(i), fmi3OK);
        let strategy = vr_of("ScenarioMPC", "strategy");
        // An Enumeration moves as an Int64 in FMI 3.0.
        assert_eq!(fmi3SetInt32(i, &strategy, 1, &1, 1), fmi3Error);
        assert!(last_log().contains("not a Int32"), "{}", last_log());
        assert_eq!(fmi3Reset(i), fmi3OK);
        assert_eq!(fmi3EnterConfigurationMode(i), fmi3OK);
        assert_eq!(fmi3SetInt64(i, &strategy, 1, &1, 1), fmi3Error);
        assert!(
            last_log().contains("only structural parameters"),
            "{}",
            last_log()
        );
        assert_eq!(fmi3Reset(i), fmi3OK);
        assert_eq!(fmi3EnterConfigurationMode(i), fmi3OK);
        assert_eq!(fmi3SetInt32(i, &horizon, 1, &100_000, 1), fmi3OK);
        assert_eq!(fmi3ExitConfigurationMode(i), fmi3Error);
        assert!(
            last_log().contains("parameter horizon = 100000 is outside its declared range"),
            "{}",
            last_log()
        );
        assert_eq!(fmi3Reset(i), fmi3OK);
        assert_eq!(fmi3EnterConfigurationMode(i), fmi3OK);
        assert_eq!(fmi3SetInt32(i, &horizon, 1, &24, 1), fmi3OK);
        assert_eq!(fmi3ExitConfigurationMode(i), fmi3OK);
        let mut h = 0;
        assert_eq!(fmi3GetInt32(i, &horizon, 1, &mut h, 1), fmi3OK);
        assert_eq!(h, 24);
        // The forecast array: nValues is all its elements.
        let forecast = vr_of("ScenarioMPC", "forecast");
        let n = crate::models::scenario_mpc::HORIZON_MAX;
        let values: Vec<f64> = (0..n).map(|k| k as f64).collect();
        assert_eq!(
            fmi3SetFloat64(i, &forecast, 1, values.as_ptr(), n - 1),
            fmi3Error
        );
        assert!(
            last_log().contains(&format!("hold {n} values")),
            "{}",
            last_log()
        );
        assert_eq!(fmi3Reset(i), fmi3OK);
        assert_eq!(fmi3SetFloat64(i, &forecast, 1, values.as_ptr(), n), fmi3OK);
        let mut back = vec![-1.0; n];
        assert_eq!(
            fmi3GetFloat64(i, &forecast, 1, back.as_mut_ptr(), n),
            fmi3OK
        );
        assert_eq!(back, values);
        // Wrong type for the value reference.
        assert_eq!(
            fmi3GetFloat64(i, &horizon, 1, back.as_mut_ptr(), 1),
            fmi3Error
        );
        assert!(
            last_log().contains("is the Int32 variable \"horizon\", not a Float64"),
            "{}",
            last_log()
        );
        fmi3FreeInstance(i);
    }
}

#[test]
fn the_fmu_state_round_trips_through_its_bytes() {
    let i = instantiate("Reservoir");
    let level = vr_of("Reservoir", "level");
    let inflow = vr_of("Reservoir", "inflow");
    // SAFETY: an instance of this library, local buffers of the lengths passed.
    unsafe {
        assert_eq!(fmi3EnterInitializationMode(i, 0, 0.0, 0.0, 0, 0.0), fmi3OK);
        assert_eq!(fmi3ExitInitializationMode(i), fmi3OK);
        let (mut e, mut t, mut r, mut last) = (0u8, 0u8, 0u8, 0.0);
        assert_eq!(fmi3SetFloat64(i, &inflow, 1, &400.0, 1), fmi3OK);
        assert_eq!(
            fmi3DoStep(i, 0.0, 3600.0, 1, &mut e, &mut t, &mut r, &mut last),
            fmi3OK
        );
        let mut state: fmi3FMUState = ptr::null_mut();
        assert_eq!(fmi3GetFMUState(i, &mut state), fmi3OK);
        let mut size = 0usize;
        assert_eq!(fmi3SerializedFMUStateSize(i, state, &mut size), fmi3OK);
        let mut bytes = vec![0u8; size];
        assert_eq!(
            fmi3SerializeFMUState(i, state, bytes.as_mut_ptr(), size),
            fmi3OK
        );
        let mut at_state = 0.0;
        assert_eq!(fmi3GetFloat64(i, &level, 1, &mut at_state, 1), fmi3OK);
        for k in 1..4 {
            assert_eq!(
                fmi3DoStep(
                    i,
                    3600.0 * k as f64,
                    3600.0,
                    1,
                    &mut e,
                    &mut t,
                    &mut r,
                    &mut last
                ),
                fmi3OK
            );
        }
        let mut later = 0.0;
        assert_eq!(fmi3GetFloat64(i, &level, 1, &mut later, 1), fmi3OK);
        assert_ne!(later, at_state, "the inflow raises the lake");
        let mut restored: fmi3FMUState = ptr::null_mut();
        assert_eq!(
            fmi3DeserializeFMUState(i, bytes.as_ptr(), size, &mut restored),
            fmi3OK
        );
        assert_eq!(fmi3SetFMUState(i, restored), fmi3OK);
        let mut back = 0.0;
        assert_eq!(fmi3GetFloat64(i, &level, 1, &mut back, 1), fmi3OK);
        assert_eq!(back.to_bits(), at_state.to_bits());
        // A corrupted byte is refused.
        bytes[size / 2] ^= 0xff;
        let mut bad: fmi3FMUState = ptr::null_mut();
        assert_eq!(
            fmi3DeserializeFMUState(i, bytes.as_ptr(), size, &mut bad),
            fmi3Error
        );
        assert!(last_log().contains("checksum"), "{}", last_log());
        assert!(bad.is_null());
        fmi3FreeFMUState(i, &mut state);
        fmi3FreeFMUState(i, &mut restored);
        fmi3FreeInstance(i);
    }
}

#[test]
fn dependencies_tell_what_the_model_declares() {
    let i = instantiate("Reservoir");
    let level = vr_of("Reservoir", "level");
    // SAFETY: an instance of this library, local buffers of the lengths passed.
    unsafe {
        assert_eq!(fmi3EnterInitializationMode(i, 0, 0.0, 0.0, 0, 0.0), fmi3OK);
        let mut n = 99usize;
        assert_eq!(
            fmi3GetNumberOfVariableDependencies(i, level, &mut n),
            fmi3OK
        );
        assert_eq!(n, 3, "level_start, area, h0 in Initialization Mode");
        let (mut de, mut vrs, mut el, mut kinds) =
            (vec![9; n], vec![0u32; n], vec![9; n], vec![0; n]);
        assert_eq!(
            fmi3GetVariableDependencies(
                i,
                level,
                de.as_mut_ptr(),
                vrs.as_mut_ptr(),
                el.as_mut_ptr(),
                kinds.as_mut_ptr(),
                n
            ),
            fmi3OK
        );
        let mut expected: Vec<u32> = ["level_start", "area", "h0"]
            .iter()
            .map(|v| vr_of("Reservoir", v))
            .collect();
        expected.sort_unstable();
        assert_eq!(vrs, expected);
        assert!(kinds.iter().all(|&k| k == fmi3Dependent));
        assert_eq!(fmi3ExitInitializationMode(i), fmi3OK);
        assert_eq!(
            fmi3GetNumberOfVariableDependencies(i, level, &mut n),
            fmi3OK
        );
        assert_eq!(
            n, 0,
            "no direct feedthrough: level changes only in fmi3DoStep"
        );
        let area = vr_of("Reservoir", "area");
        assert_eq!(
            fmi3GetNumberOfVariableDependencies(i, area, &mut n),
            fmi3Error
        );
        assert!(last_log().contains("not an unknown"), "{}", last_log());
        fmi3FreeInstance(i);
    }
}

/// fmi3InstantiateCoSimulation of `model` with `resource_path` and `early_return_allowed`.
fn instantiate_with(model: &str, resource_path: Option<&str>, early_return: bool) -> fmi3Instance {
    let entry = crate::models::by_identifier(model).unwrap();
    let name = CString::new("probe").unwrap();
    let token = CString::new(entry.guid(crate::fmi::FmiVersion::Fmi3)).unwrap();
    let path = resource_path.map(|p| CString::new(p).unwrap());
    // SAFETY: valid strings and a logger of the right signature.
    unsafe {
        fmi3InstantiateCoSimulation(
            name.as_ptr(),
            token.as_ptr(),
            path.as_ref().map_or(ptr::null(), |p| p.as_ptr()),
            0,
            0,
            0,
            early_return as fmi3Boolean,
            ptr::null(),
            0,
            ptr::null_mut(),
            Some(logger),
            None,
        )
    }
}

#[test]
fn early_return_allowed_is_accepted_and_a_step_still_completes() {
    let i = instantiate_with("Reservoir", None, true);
    assert!(!i.is_null(), "{}", last_log());
    inflow_from_input(i);
    // SAFETY: an instance of this library, local buffers of the lengths passed.
    unsafe {
        assert_eq!(fmi3EnterInitializationMode(i, 0, 0.0, 0.0, 0, 0.0), fmi3OK);
        assert_eq!(fmi3ExitInitializationMode(i), fmi3OK);
        let (mut e, mut t, mut early, mut last) = (1u8, 1u8, 1u8, -1.0);
        assert_eq!(
            fmi3DoStep(i, 0.0, 3600.0, 1, &mut e, &mut t, &mut early, &mut last),
            fmi3OK
        );
        assert_eq!((e, t, early, last), (0, 0, 0, 3600.0));
        fmi3FreeInstance(i);
    }
}

#[test]
fn getters_work_in_configuration_mode_and_leave_it_usable() {
    let i = instantiate("ScenarioMPC");
    let horizon = vr_of("ScenarioMPC", "horizon");
    let count = vr_of("ScenarioMPC", "scenario_count");
    let strategy = vr_of("ScenarioMPC", "strategy");
    let level = vr_of("ScenarioMPC", "level");
    // SAFETY: an instance of this library, local buffers of the lengths passed.
    unsafe {
        assert_eq!(fmi3EnterConfigurationMode(i), fmi3OK);
        assert_eq!(fmi3SetInt32(i, &horizon, 1, &12, 1), fmi3OK);
        let (mut h, mut k, mut s, mut l) = (0, 0, -1i64, 0.0);
        assert_eq!(
            fmi3GetInt32(i, &horizon, 1, &mut h, 1),
            fmi3OK,
            "{}",
            last_log()
        );
        assert_eq!(
            fmi3GetInt32(i, &count, 1, &mut k, 1),
            fmi3OK,
            "{}",
            last_log()
        );
        assert_eq!(
            fmi3GetInt64(i, &strategy, 1, &mut s, 1),
            fmi3OK,
            "{}",
            last_log()
        );
        assert_eq!(
            fmi3GetFloat64(i, &level, 1, &mut l, 1),
            fmi3OK,
            "{}",
            last_log()
        );
        assert_eq!((h, k, s, l), (12, 380, 0, 0.025));
        // An output has no value before initialization: refused, as in Instantiated.
        let decision = vr_of("ScenarioMPC", "release_decision");
        assert_eq!(fmi3GetFloat64(i, &decision, 1, &mut l, 1), fmi3Error);
        assert!(last_log().contains("no start value"), "{}", last_log());
        fmi3FreeInstance(i);
    }
    let i = instantiate("ScenarioMPC");
    // SAFETY: as above.
    unsafe {
        assert_eq!(fmi3EnterConfigurationMode(i), fmi3OK);
        let mut h = 0;
        assert_eq!(fmi3GetInt32(i, &horizon, 1, &mut h, 1), fmi3OK);
        assert_eq!(fmi3ExitConfigurationMode(i), fmi3OK, "{}", last_log());
        fmi3FreeInstance(i);
    }
}

#[test]
fn a_relative_resource_path_is_refused_as_fmi_2_0_refuses_a_relative_uri() {
    let dir = std::env::temp_dir();
    let absolute = format!("{}/", dir.display());
    let i = instantiate_with("Reservoir", Some(&absolute), false);
    assert!(!i.is_null(), "{}", last_log());
    // SAFETY: an instance of this library.
    unsafe { fmi3FreeInstance(i) };
    for relative in ["resources/", "./resources", "file:resources"] {
        let i = instantiate_with("Reservoir", Some(relative), false);
        assert!(i.is_null(), "{relative}");
        let message = last_log();
        assert!(
            message.contains("relative path") || message.contains("not an absolute path"),
            "{relative}: {message}"
        );
    }
}

/// Issue 28.12: the FMI 2.0 variant ScenarioMPCEnsemble is FMI 2.0's only, and the FMI 2.0
/// ScenarioMPC (without the ensemble inputs) has a GUID of its own: neither is an FMI 3.0
/// instantiation token, and ScenarioMPC's token still instantiates the FMI 3.0 FMU with its
/// `ensemble` array.
#[test]
fn fmi2_only_guids_are_no_instantiation_tokens() {
    use crate::fmi::FmiVersion;
    for model in ["ScenarioMPC", "ScenarioMPCEnsemble"] {
        let entry = crate::models::by_identifier(model).unwrap();
        let name = CString::new("probe").unwrap();
        let token = CString::new(entry.guid(FmiVersion::Fmi2)).unwrap();
        // SAFETY: valid strings and a logger of the right signature.
        let i = unsafe {
            fmi3InstantiateCoSimulation(
                name.as_ptr(),
                token.as_ptr(),
                ptr::null(),
                0,
                0,
                0,
                0,
                ptr::null(),
                0,
                ptr::null_mut(),
                Some(logger),
                None,
            )
        };
        assert!(
            i.is_null(),
            "{model}'s FMI 2.0 GUID instantiated an FMI 3.0 instance"
        );
        assert!(
            last_log().contains("wrong instantiationToken"),
            "{}",
            last_log()
        );
    }
    let i = instantiate("ScenarioMPC");
    assert!(!i.is_null(), "{}", last_log());
    let ensemble = table_of(crate::models::by_identifier("ScenarioMPC").unwrap())
        .unwrap()
        .variables
        .iter()
        .find(|v| v.name == "ensemble")
        .map(|v| v.dimensions.clone());
    assert_eq!(ensemble, Some(vec![50, 48]));
    // SAFETY: an instance of this library, not used again.
    unsafe { fmi3FreeInstance(i) };
}
