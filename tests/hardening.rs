//! Hostile and careless input through the exported C API, one test per kind of case: sizes that
//! would abort the importer, steps and states that would hang it, parameters outside their
//! declared bounds, file names that leave `resources/` or name what is not a regular file, and
//! the record's levels below h0. Each case must be fmi2Error with a message naming what is
//! wrong (or, for real input, accepted), returned promptly.

use std::ffi::{c_void, CString};
use std::ptr;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use fmi2_test_logger::{lario_test_logger, take};
use lario::fmi::instance::fnv1a64;
use lario::fmi::model::{Causality, VarType};
use lario::fmi::settings::FmuEnum;
use lario::fmi::FmiVersion;
use lario::fmi2::types::*;
use lario::models::c_api::*;
use lario::models::{by_identifier, reservoir, scenario_mpc};

mod resources_folder;
use resources_folder::{Resources, SECRET};

static NEXT_ENV: AtomicUsize = AtomicUsize::new(5_000_000);

/// Calls that must come back this soon (the hangs took minutes or for ever).
const PROMPT: Duration = Duration::from_secs(20);

struct Fmu {
    c: fmi2Component,
    env: usize,
    _callbacks: Box<fmi2CallbackFunctions>,
}

impl Fmu {
    fn new(model: &str, resources: Option<&Resources>) -> Fmu {
        let env = NEXT_ENV.fetch_add(1, Ordering::SeqCst);
        let callbacks = Box::new(fmi2CallbackFunctions {
            logger: Some(lario_test_logger),
            allocateMemory: None,
            freeMemory: None,
            stepFinished: None,
            componentEnvironment: env as *mut c_void,
        });
        let guid = CString::new(by_identifier(model).unwrap().guid(FmiVersion::Fmi2)).unwrap();
        // SAFETY: live CStrings and callbacks.
        let c = unsafe {
            fmi2Instantiate(
                c"hardening".as_ptr(),
                fmi2CoSimulation,
                guid.as_ptr(),
                resources.map_or(ptr::null(), |r| r.uri.as_ptr()),
                &*callbacks,
                fmi2False,
                fmi2False,
            )
        };
        assert!(!c.is_null(), "{model} instantiates");
        if model == "Reservoir" && resources.is_none() {
            // No resources, so no inflow table (the default source): the inflow input.
            let off: fmi2Boolean = fmi2False;
            // SAFETY: a live instance, one value reference, one value.
            let status = unsafe { fmi2SetBoolean(c, &reservoir::vr::INFLOW_FROM_TABLE, 1, &off) };
            assert_eq!(status, fmi2OK);
        }
        Fmu {
            c,
            env,
            _callbacks: callbacks,
        }
    }

    fn log(&self) -> String {
        take(self.env)
            .into_iter()
            .map(|l| l.message)
            .collect::<Vec<_>>()
            .join("\n")
    }

    fn set_real(&self, vr: u32, value: f64) {
        // SAFETY: one value reference, one value.
        assert_eq!(
            unsafe { fmi2SetReal(self.c, &vr, 1, &value) },
            fmi2OK,
            "{}",
            self.log()
        );
    }

    fn set_integer(&self, vr: u32, value: i32) {
        // SAFETY: as above.
        assert_eq!(
            unsafe { fmi2SetInteger(self.c, &vr, 1, &value) },
            fmi2OK,
            "{}",
            self.log()
        );
    }

    fn set_boolean(&self, vr: u32, value: bool) {
        let value = value as fmi2Boolean;
        // SAFETY: as above.
        assert_eq!(
            unsafe { fmi2SetBoolean(self.c, &vr, 1, &value) },
            fmi2OK,
            "{}",
            self.log()
        );
    }

    fn set_string(&self, vr: u32, value: &str) {
        let text = CString::new(value).unwrap();
        let p = text.as_ptr();
        // SAFETY: as above, the string alive for the call.
        assert_eq!(
            unsafe { fmi2SetString(self.c, &vr, 1, &p) },
            fmi2OK,
            "{}",
            self.log()
        );
    }

    /// Setup, enter and exit initialization; the status of exit and the log.
    fn initialize(&self) -> (fmi2Status, String) {
        // SAFETY: `c` is live.
        unsafe {
            assert_eq!(fmi2SetupExperiment(self.c, 0, 0.0, 0.0, 0, 0.0), fmi2OK);
            assert_eq!(fmi2EnterInitializationMode(self.c), fmi2OK);
            let status = fmi2ExitInitializationMode(self.c);
            (status, self.log())
        }
    }

    fn step(&self, t: f64, h: f64) -> fmi2Status {
        // SAFETY: `c` is live.
        unsafe { fmi2DoStep(self.c, t, h, fmi2True) }
    }
}

impl Drop for Fmu {
    fn drop(&mut self) {
        // SAFETY: `c` is live and not used again.
        unsafe { fmi2FreeInstance(self.c) };
    }
}

/// Asserts that initialization fails with a message holding every one of `words`, promptly.
fn refused_at_init(fmu: &Fmu, words: &[&str]) -> String {
    let started = Instant::now();
    let (status, log) = fmu.initialize();
    assert!(started.elapsed() < PROMPT, "took {:?}", started.elapsed());
    assert_eq!(status, fmi2Error, "accepted; log: {log}");
    for word in words {
        assert!(log.contains(word), "the message lacks {word:?}: {log}");
    }
    assert!(!log.contains(SECRET), "the message quotes a file: {log}");
    log
}

// ---------------------------------------------------------------------------------------------
// Sizes that aborted the importer
// ---------------------------------------------------------------------------------------------

#[test]
fn scenario_count_of_i32_max_is_refused_by_its_declared_bound() {
    let fmu = Fmu::new("ScenarioMPC", None);
    fmu.set_integer(scenario_mpc::vr::SCENARIO_COUNT, i32::MAX);
    refused_at_init(&fmu, &["scenario_count", "2147483647", "100000"]);
}

#[test]
fn a_k_derived_from_a_tiny_epsilon_is_refused_before_allocation() {
    let resources = Resources::new("tiny-epsilon");
    let fmu = Fmu::new("ScenarioMPC", Some(&resources));
    fmu.set_integer(scenario_mpc::vr::SCENARIO_COUNT, 0);
    fmu.set_real(scenario_mpc::vr::EPSILON, 1e-9);
    refused_at_init(&fmu, &["epsilon", "beta", "100000"]);
}

#[test]
fn an_inflow_scenarios_buffer_past_the_cap_is_refused() {
    let too_many = lario::mpc::problem::MAX_SCENARIO_COUNT + 1;
    let err = lario::mpc::InflowScenarios::new(1, vec![0.0; too_many]).unwrap_err();
    assert!(err.to_string().contains("scenarios"), "{err}");
    assert!(lario::mpc::problem::check_scenario_size("s", 100_000, 48).is_ok());
    assert!(lario::mpc::problem::check_scenario_size("s", 100_000, 49).is_err());
}

// ---------------------------------------------------------------------------------------------
// Hangs
// ---------------------------------------------------------------------------------------------

#[test]
fn a_reservoir_step_of_1e300_seconds_is_refused_at_once() {
    let fmu = Fmu::new("Reservoir", None);
    assert_eq!(fmu.initialize().0, fmi2OK);
    let started = Instant::now();
    assert_eq!(fmu.step(0.0, 1e300), fmi2Error);
    assert!(started.elapsed() < PROMPT);
    let log = fmu.log();
    assert!(
        log.contains("sub-steps") && log.contains("max_substep"),
        "{log}"
    );
}

#[test]
fn a_step_that_cannot_advance_time_is_refused() {
    let fmu = Fmu::new("Reservoir", None);
    // SAFETY: `c` is live.
    unsafe {
        assert_eq!(fmi2SetupExperiment(fmu.c, 0, 0.0, 1e20, 0, 0.0), fmi2OK);
        assert_eq!(fmi2EnterInitializationMode(fmu.c), fmi2OK);
        assert_eq!(fmi2ExitInitializationMode(fmu.c), fmi2OK);
    }
    assert_eq!(fmu.step(1e20, 1.0), fmi2Error);
    assert!(fmu.log().contains("too small to advance"));
}

#[test]
fn a_max_substep_below_its_declared_minimum_is_refused() {
    let fmu = Fmu::new("Reservoir", None);
    fmu.set_real(reservoir::vr::MAX_SUBSTEP, 1e-6);
    refused_at_init(&fmu, &["max_substep", "0.000001", "[1, 10000000]"]);
}

/// A serialized Reservoir state with `max_substep` rewritten to 1e-6 and the checksum
/// recomputed (what a mutated state file looks like to the FMU) is refused on deserializing.
#[test]
fn a_deserialized_state_is_revalidated() {
    let fmu = Fmu::new("Reservoir", None);
    assert_eq!(fmu.initialize().0, fmi2OK);
    let mut state: fmi2FMUstate = ptr::null_mut();
    let mut size = 0usize;
    // SAFETY: the slot, size and buffer are real; the state is freed below.
    unsafe {
        assert_eq!(fmi2GetFMUstate(fmu.c, &mut state), fmi2OK);
        assert_eq!(fmi2SerializedFMUstateSize(fmu.c, state, &mut size), fmi2OK);
        let mut bytes = vec![0u8; size];
        assert_eq!(
            fmi2SerializeFMUstate(fmu.c, state, bytes.as_mut_ptr() as *mut fmi2Byte, size),
            fmi2OK
        );
        // The default max_substep, 3600 s, is the only 3600.0 in a state at time 0.
        let needle = 3600.0f64.to_le_bytes();
        let at = bytes
            .windows(8)
            .position(|w| w == needle)
            .expect("max_substep in the state");
        bytes[at..at + 8].copy_from_slice(&1e-6f64.to_le_bytes());
        let body = bytes.len() - 8;
        let sum = fnv1a64(&bytes[..body], 0xcbf2_9ce4_8422_2325).to_le_bytes();
        bytes[body..].copy_from_slice(&sum);
        let mut restored: fmi2FMUstate = ptr::null_mut();
        let status = fmi2DeSerializeFMUstate(
            fmu.c,
            bytes.as_ptr() as *const fmi2Byte,
            bytes.len(),
            &mut restored,
        );
        let log = fmu.log();
        assert_eq!(status, fmi2Error, "{log}");
        assert!(
            log.contains("max_substep") && log.contains("invalid"),
            "{log}"
        );
        assert!(restored.is_null());
        assert_eq!(fmi2FreeFMUstate(fmu.c, &mut state), fmi2OK);
    }
}

// ---------------------------------------------------------------------------------------------
// Declared bounds
// ---------------------------------------------------------------------------------------------

/// Every bounded Real and Integer parameter of both models, just outside each declared bound,
/// is refused at initialization with a message naming it: the check reads the same table the
/// XML's min/max come from.
#[test]
fn every_declared_bound_is_enforced_for_both_models() {
    let mut probes = 0;
    for model in ["Reservoir", "ScenarioMPC"] {
        let entry = by_identifier(model).unwrap();
        for v in entry.variables_for(FmiVersion::Fmi2) {
            if v.causality != Causality::Parameter {
                continue;
            }
            for (bound, outside) in [(v.min, -1.0), (v.max, 1.0)] {
                let Some(bound) = bound else { continue };
                let fmu = Fmu::new(model, None);
                match v.var_type() {
                    VarType::Real => {
                        let value = if bound == 0.0 {
                            outside * 1e-300
                        } else {
                            bound + outside * bound.abs() * 1e-6
                        };
                        fmu.set_real(v.vr, value);
                    }
                    VarType::Integer => {
                        let value = bound as i64 + outside as i64;
                        if value < i32::MIN as i64 || value > i32::MAX as i64 {
                            continue;
                        }
                        fmu.set_integer(v.vr, value as i32);
                    }
                    _ => continue,
                }
                refused_at_init(&fmu, &[v.name, "declared range"]);
                probes += 1;
            }
        }
    }
    assert!(probes >= 46, "only {probes} probes");
}

#[test]
fn the_probes_of_the_report_are_refused() {
    let reals: [(&str, u32, f64); 3] = [
        ("Reservoir", reservoir::vr::LEVEL_START, 100.0),
        ("Reservoir", reservoir::vr::AREA, 0.5),
        ("Reservoir", reservoir::vr::RATING_EXPONENT, 100.0),
    ];
    for (model, vr, value) in reals {
        let fmu = Fmu::new(model, None);
        fmu.set_real(vr, value);
        refused_at_init(&fmu, &["declared range"]);
    }
    for (vr, value, name) in [
        (
            scenario_mpc::vr::SOLVER_TOLERANCE,
            1e-15,
            "solver_tolerance",
        ),
        (scenario_mpc::vr::STEP_TIME_LIMIT, 1e-9, "step_time_limit"),
        (scenario_mpc::vr::BETA, 1e-310, "beta"),
    ] {
        let fmu = Fmu::new("ScenarioMPC", None);
        fmu.set_real(vr, value);
        refused_at_init(&fmu, &[name]);
    }
    let fmu = Fmu::new("ScenarioMPC", None);
    fmu.set_integer(scenario_mpc::vr::SCENARIO_COUNT, 100_001);
    refused_at_init(&fmu, &["scenario_count", "100001"]);
}

// ---------------------------------------------------------------------------------------------
// Files
// ---------------------------------------------------------------------------------------------

const CONTROLLER_FILES: [(u32, &str); 3] = [
    (scenario_mpc::vr::HISTORY_FILE, "history_file"),
    (scenario_mpc::vr::CLIMATOLOGY_FILE, "climatology_file"),
    (scenario_mpc::vr::DEMAND_FILE, "demand_file"),
];

/// Each file parameter of each model given `name`, initialized: refused naming the parameter.
fn every_file_parameter_refuses(resources: &Resources, name: &str, words: &[&str]) {
    for (vr, parameter) in CONTROLLER_FILES {
        let fmu = Fmu::new("ScenarioMPC", Some(resources));
        fmu.set_string(vr, name);
        let mut all = vec![parameter];
        all.extend_from_slice(words);
        refused_at_init(&fmu, &all);
    }
    let fmu = Fmu::new("Reservoir", Some(resources));
    fmu.set_boolean(reservoir::vr::INFLOW_FROM_TABLE, true);
    fmu.set_string(reservoir::vr::INFLOW_TABLE, name);
    let mut all = vec!["inflow_table"];
    all.extend_from_slice(words);
    refused_at_init(&fmu, &all);
}

#[test]
fn the_fuzz_style_resources_initialize_both_models_with_their_defaults() {
    let resources = Resources::new("defaults");
    for model in ["Reservoir", "ScenarioMPC"] {
        let fmu = Fmu::new(model, Some(&resources));
        if model == "Reservoir" {
            fmu.set_boolean(reservoir::vr::INFLOW_FROM_TABLE, true);
        }
        let (status, log) = fmu.initialize();
        assert_eq!(status, fmi2OK, "{model}: {log}");
    }
}

#[test]
fn absolute_and_parent_paths_are_refused() {
    let resources = Resources::new("paths");
    for name in ["/etc/passwd", "../history.csv", "sub/../../inflow.csv"] {
        every_file_parameter_refuses(&resources, name, &[name]);
    }
}

#[test]
fn proc_self_environ_is_refused_and_never_reaches_the_log() {
    let resources = Resources::new("environ");
    // The name is refused before anything is opened, so no environment reaches the log.
    every_file_parameter_refuses(&resources, "/proc/self/environ", &["absolute path"]);
}

#[test]
fn a_symlink_out_of_resources_is_refused() {
    let resources = Resources::new("symlink");
    every_file_parameter_refuses(&resources, "escape", &["outside resources/"]);
}

#[test]
fn a_fifo_and_a_folder_are_refused_without_blocking() {
    let resources = Resources::new("fifo");
    every_file_parameter_refuses(&resources, "fifo", &["not a regular file"]);
    every_file_parameter_refuses(&resources, "sub", &["not a regular file"]);
}

#[cfg(unix)]
#[test]
fn a_link_to_dev_zero_is_refused() {
    let resources = Resources::new("zero");
    std::os::unix::fs::symlink("/dev/zero", resources.dir.join("zero")).unwrap();
    every_file_parameter_refuses(&resources, "zero", &["outside resources/"]);
    every_file_parameter_refuses(&resources, "/dev/zero", &["absolute path"]);
}

#[test]
fn a_malformed_file_is_reported_by_file_and_line_without_its_content() {
    let resources = Resources::new("content");
    // `refused_at_init` asserts that SECRET, the files' content, is not in the message.
    for name in ["secret.txt", "sub/bad.csv"] {
        for (vr, parameter) in CONTROLLER_FILES {
            let fmu = Fmu::new("ScenarioMPC", Some(&resources));
            fmu.set_string(vr, name);
            let log = refused_at_init(&fmu, &[parameter, name]);
            assert!(log.contains("line") || log.contains("values"), "{log}");
        }
        let fmu = Fmu::new("Reservoir", Some(&resources));
        fmu.set_boolean(reservoir::vr::INFLOW_FROM_TABLE, true);
        fmu.set_string(reservoir::vr::INFLOW_TABLE, name);
        refused_at_init(&fmu, &["inflow_table", name, "line"]);
    }
}

// ---------------------------------------------------------------------------------------------
// The record below h0
// ---------------------------------------------------------------------------------------------

#[test]
fn the_record_minimum_below_h0_is_a_valid_start_and_the_floor_holds() {
    let fmu = Fmu::new("Reservoir", None);
    fmu.set_real(reservoir::vr::LEVEL_START, -0.705);
    fmu.set_boolean(reservoir::vr::IDEAL_ACTUATOR, true);
    let (status, log) = fmu.initialize();
    assert_eq!(status, fmi2OK, "{log}");
    // Releasing far more than there is for a day empties the lake down to the floor, no lower.
    fmu.set_real(reservoir::vr::RELEASE_DECISION, 1e5);
    assert_eq!(fmu.step(0.0, 86_400.0), fmi2OK);
    let mut level = f64::NAN;
    // SAFETY: one value reference, one value.
    unsafe { fmi2GetReal(fmu.c, &reservoir::vr::LEVEL, 1, &mut level) };
    assert!(
        (level - lario::constants::LEVEL_FLOOR_M).abs() < 1e-9,
        "{level}"
    );
    let below = Fmu::new("Reservoir", None);
    below.set_real(reservoir::vr::LEVEL_START, -1.2);
    refused_at_init(&below, &["level_start", "level_floor"]);
}

/// A start time (or a restored state's time) far outside any calendar: the controller's first
/// plan, made when initialization ends, is fmi2Error naming the time, not a date overflow (a
/// panic, fmi2Fatal).
#[test]
fn a_controller_step_at_a_time_outside_the_calendar_is_an_error() {
    let resources = Resources::new("calendar");
    for start in [1e15, -1e15, 3e11] {
        let fmu = Fmu::new("ScenarioMPC", Some(&resources));
        fmu.set_integer(scenario_mpc::vr::STRATEGY, 1);
        // SAFETY: `c` is live.
        unsafe {
            assert_eq!(fmi2SetupExperiment(fmu.c, 0, 0.0, start, 0, 0.0), fmi2OK);
            assert_eq!(fmi2EnterInitializationMode(fmu.c), fmi2OK);
            assert_eq!(
                fmi2ExitInitializationMode(fmu.c),
                fmi2Error,
                "start {start}: {}",
                fmu.log()
            );
        }
        let log = fmu.log();
        assert!(log.contains("outside the years 1 to 9999"), "{log}");
    }
}

/// A start time off the history's hourly grid (0.001 s): with `prophet-hourly`, the first
/// measurement is appended a millisecond after the history's last hour, the history's step
/// becomes a millisecond, and the sampler would draw 3.6e6 steps for each of the K paths (the
/// fuzz campaign's 30 GB allocation, an abort). The first plan (at fmi2ExitInitializationMode)
/// is refused with a message before anything of that size is allocated. (`prophet-daily-ar` aggregates per day and has no such
/// step.)
#[test]
fn a_sampling_size_from_an_off_grid_time_is_refused_before_allocation() {
    let resources = Resources::new("off-grid");
    let fmu = Fmu::new("ScenarioMPC", Some(&resources));
    fmu.set_integer(
        scenario_mpc::vr::SCENARIO_MODEL,
        lario::controller::ScenarioModel::ProphetHourly.code(),
    );
    // The first plan, made when initialization ends, is the first step to sample.
    let started = Instant::now();
    // SAFETY: `c` is live.
    unsafe {
        assert_eq!(fmi2SetupExperiment(fmu.c, 0, 0.0, 0.001, 0, 0.0), fmi2OK);
        assert_eq!(fmi2EnterInitializationMode(fmu.c), fmi2OK);
        assert_eq!(
            fmi2ExitInitializationMode(fmu.c),
            fmi2Error,
            "{}",
            fmu.log()
        );
    }
    assert!(started.elapsed() < PROMPT);
    let log = fmu.log();
    assert!(
        log.contains("history ends") && log.contains("supported"),
        "{log}"
    );
}

// ---------------------------------------------------------------------------------------------
// Restored states
// ---------------------------------------------------------------------------------------------

/// The bytes of `state`, serialized by `fmu`.
fn serialized(fmu: &Fmu, state: fmi2FMUstate) -> Vec<u8> {
    let mut size = 0usize;
    // SAFETY: `state` is live; the size slot and the buffer are real.
    unsafe {
        assert_eq!(fmi2SerializedFMUstateSize(fmu.c, state, &mut size), fmi2OK);
        let mut bytes = vec![0u8; size];
        assert_eq!(
            fmi2SerializeFMUstate(fmu.c, state, bytes.as_mut_ptr() as *mut fmi2Byte, size),
            fmi2OK
        );
        bytes
    }
}

/// Replaces the first `from` in `bytes` by `to` and recomputes the checksum, as a deliberate
/// or corrupting editor of a state file would.
fn rewrite_f64(bytes: &mut [u8], from: f64, to: f64) {
    let at = bytes
        .windows(8)
        .position(|w| w == from.to_le_bytes())
        .unwrap_or_else(|| panic!("{from} in the state"));
    bytes[at..at + 8].copy_from_slice(&to.to_le_bytes());
    let body = bytes.len() - 8;
    let sum = fnv1a64(&bytes[..body], 0xcbf2_9ce4_8422_2325).to_le_bytes();
    bytes[body..].copy_from_slice(&sum);
}

/// A ScenarioMPC state past initialization whose `area` parameter is rewritten to 0.5 m²
/// (declared min 1) is refused on deserializing, naming the parameter and its bounds.
#[test]
fn a_deserialized_controller_state_with_a_parameter_out_of_bounds_is_refused() {
    let resources = Resources::new("controller-state");
    let fmu = Fmu::new("ScenarioMPC", Some(&resources));
    fmu.set_integer(scenario_mpc::vr::STRATEGY, 1);
    let (status, log) = fmu.initialize();
    assert_eq!(status, fmi2OK, "{log}");
    let mut state: fmi2FMUstate = ptr::null_mut();
    // SAFETY: the slot is real; the state is freed below.
    unsafe { assert_eq!(fmi2GetFMUstate(fmu.c, &mut state), fmi2OK) };
    let good = serialized(&fmu, state);
    let mut bytes = good.clone();
    rewrite_f64(&mut bytes, lario::constants::LAKE_AREA_M2, 0.5);
    // SAFETY: the buffers are real; a state handed out is freed.
    unsafe {
        let mut restored: fmi2FMUstate = ptr::null_mut();
        let status = fmi2DeSerializeFMUstate(
            fmu.c,
            bytes.as_ptr() as *const fmi2Byte,
            bytes.len(),
            &mut restored,
        );
        let log = fmu.log();
        assert_eq!(status, fmi2Error, "{log}");
        assert!(
            log.contains("area") && log.contains("0.5") && log.contains("declared range"),
            "{log}"
        );
        assert!(restored.is_null());
        // The unmodified bytes are accepted and restore.
        let status = fmi2DeSerializeFMUstate(
            fmu.c,
            good.as_ptr() as *const fmi2Byte,
            good.len(),
            &mut restored,
        );
        assert_eq!(status, fmi2OK, "{}", fmu.log());
        assert_eq!(fmi2SetFMUstate(fmu.c, restored), fmi2OK, "{}", fmu.log());
        assert_eq!(fmi2FreeFMUstate(fmu.c, &mut restored), fmi2OK);
        assert_eq!(fmi2FreeFMUstate(fmu.c, &mut state), fmi2OK);
    }
}

/// A state taken before initialization, holding `max_substep = 1e-6` (declared min 1), set on
/// an initialized instance that has stepped: the instance goes back to before initialization
/// with the state's parameters and initializing refuses them; through serialized bytes into a
/// fresh, initialized instance, no step runs with them.
#[test]
fn a_state_from_before_initialization_is_checked_again_when_it_is_set() {
    let fmu = Fmu::new("Reservoir", None);
    fmu.set_real(reservoir::vr::MAX_SUBSTEP, 1e-6);
    let mut early: fmi2FMUstate = ptr::null_mut();
    // SAFETY: the slot is real; the state is freed below.
    unsafe { assert_eq!(fmi2GetFMUstate(fmu.c, &mut early), fmi2OK, "{}", fmu.log()) };
    let bytes = serialized(&fmu, early);
    fmu.set_real(reservoir::vr::MAX_SUBSTEP, 3600.0);
    assert_eq!(fmu.initialize().0, fmi2OK);
    assert_eq!(fmu.step(0.0, 3600.0), fmi2OK);
    // SAFETY: `early` is live.
    unsafe { assert_eq!(fmi2SetFMUstate(fmu.c, early), fmi2OK, "{}", fmu.log()) };
    refused_at_init(&fmu, &["max_substep", "0.000001", "[1, 10000000]"]);

    let fresh = Fmu::new("Reservoir", None);
    assert_eq!(fresh.initialize().0, fmi2OK);
    // SAFETY: the buffers are real; the states are freed once.
    unsafe {
        let mut restored: fmi2FMUstate = ptr::null_mut();
        assert_eq!(
            fmi2DeSerializeFMUstate(
                fresh.c,
                bytes.as_ptr() as *const fmi2Byte,
                bytes.len(),
                &mut restored
            ),
            fmi2OK,
            "{}",
            fresh.log()
        );
        assert_eq!(fmi2SetFMUstate(fresh.c, restored), fmi2OK);
        assert_eq!(
            fresh.step(0.0, 3600.0),
            fmi2Error,
            "a step ran on a state from before initialization"
        );
        let log = fresh.log();
        assert!(log.contains("fmi2DoStep"), "{log}");
        assert_eq!(fmi2FreeFMUstate(fresh.c, &mut restored), fmi2OK);
        assert_eq!(fmi2FreeFMUstate(fmu.c, &mut early), fmi2OK);
    }
}

// ---------------------------------------------------------------------------------------------
// Below h0 through the C API
// ---------------------------------------------------------------------------------------------

/// At -0.6 m (below h0 = -0.5 m, above the floor) the real release curves release nothing and
/// the storage grows by the inflow; the ideal actuator releases what it is told.
#[test]
fn below_h0_the_curves_release_nothing_and_the_ideal_actuator_what_it_is_told() {
    let get = |fmu: &Fmu, vr: u32| {
        let mut value = f64::NAN;
        // SAFETY: one value reference, one value.
        assert_eq!(unsafe { fmi2GetReal(fmu.c, &vr, 1, &mut value) }, fmi2OK);
        value
    };
    for ideal in [false, true] {
        let fmu = Fmu::new("Reservoir", None);
        fmu.set_real(reservoir::vr::LEVEL_START, -0.6);
        fmu.set_boolean(reservoir::vr::IDEAL_ACTUATOR, ideal);
        let (status, log) = fmu.initialize();
        assert_eq!(status, fmi2OK, "{log}");
        let storage_before = get(&fmu, reservoir::vr::STORAGE);
        assert!(storage_before < 0.0, "{storage_before}");
        fmu.set_real(reservoir::vr::INFLOW, 20.0);
        fmu.set_real(reservoir::vr::RELEASE_DECISION, 100.0);
        assert_eq!(fmu.step(0.0, 3600.0), fmi2OK, "{}", fmu.log());
        let release = get(&fmu, reservoir::vr::RELEASE);
        let change = get(&fmu, reservoir::vr::STORAGE) - storage_before;
        let expected_release = if ideal { 100.0 } else { 0.0 };
        assert!(
            (release - expected_release).abs() < 1e-9,
            "ideal {ideal}: release {release}"
        );
        assert!(
            (change - 3600.0 * (20.0 - expected_release)).abs() < 1e-3,
            "ideal {ideal}: change {change}"
        );
    }
}

/// A communication step past the cap of control periods per doStep names the count as a count
/// (745, not 7.45e2).
#[test]
fn a_step_past_the_period_cap_names_the_period_count_as_an_integer() {
    let resources = Resources::new("periods");
    let fmu = Fmu::new("ScenarioMPC", Some(&resources));
    fmu.set_integer(scenario_mpc::vr::STRATEGY, 1);
    let (status, log) = fmu.initialize();
    assert_eq!(status, fmi2OK, "{log}");
    let started = Instant::now();
    assert_eq!(fmu.step(0.0, 745.0 * 3600.0), fmi2Error);
    assert!(started.elapsed() < PROMPT);
    let log = fmu.log();
    assert!(log.contains("spans 745 control steps"), "{log}");
    assert!(!log.contains("e2"), "{log}");
}
