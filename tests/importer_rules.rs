//! The rules for what an importer hands the FMUs, through the exported FMI 2.0 functions
//! (issue 28, items 7, 8 and 9; the FMI 3.0 ones are in `src/fmi3/export/tests.rs`): inputs
//! outside their declared physical range refused at the set, flow tables with impossible
//! values refused at initialization, one whitespace rule for every String variable, capped
//! echoes of oversized values, `test_scenarios` declaring what is enforced, and a serialized
//! state that claims a state no state is taken in refused even with a correct checksum,
//! communication steps of any length planned on the controller's own clock, and (item 12) the
//! FMI 2.0 ScenarioMPC without the ensemble inputs, which its variant ScenarioMPCEnsemble has.

use std::ffi::{c_void, CString};
use std::ptr;
use std::sync::atomic::{AtomicUsize, Ordering};

use fmi2_test_logger::{lario_test_logger, take};
use lario::constants as k;
use lario::fmi::instance::fnv1a64;
use lario::fmi::FmiVersion;
use lario::fmi2::types::*;
use lario::models::c_api::*;
use lario::models::{by_identifier, reservoir, scenario_mpc};

mod resources_folder;
use resources_folder::Resources;

static NEXT_ENV: AtomicUsize = AtomicUsize::new(7_000_000);

struct Fmu {
    c: fmi2Component,
    env: usize,
    guid: String,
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
        let guid = by_identifier(model).unwrap().guid(FmiVersion::Fmi2);
        let guid_c = CString::new(guid.clone()).unwrap();
        // SAFETY: live CStrings and callbacks.
        let c = unsafe {
            fmi2Instantiate(
                c"rules".as_ptr(),
                fmi2CoSimulation,
                guid_c.as_ptr(),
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
            guid,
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

    fn set_real(&self, vr: u32, value: f64) -> fmi2Status {
        // SAFETY: one value reference, one value.
        unsafe { fmi2SetReal(self.c, &vr, 1, &value) }
    }

    fn set_integer(&self, vr: u32, value: i32) -> fmi2Status {
        // SAFETY: as above.
        unsafe { fmi2SetInteger(self.c, &vr, 1, &value) }
    }

    fn set_string(&self, vr: u32, value: &str) -> fmi2Status {
        let text = CString::new(value).unwrap();
        let p = text.as_ptr();
        // SAFETY: as above, the string alive for the call.
        unsafe { fmi2SetString(self.c, &vr, 1, &p) }
    }

    fn setup(&self) {
        // SAFETY: `c` is live.
        unsafe {
            assert_eq!(fmi2SetupExperiment(self.c, 0, 0.0, 0.0, 0, 0.0), fmi2OK);
            assert_eq!(fmi2EnterInitializationMode(self.c), fmi2OK);
        }
    }

    fn exit_init(&self) -> fmi2Status {
        // SAFETY: `c` is live.
        unsafe { fmi2ExitInitializationMode(self.c) }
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

// ---------------------------------------------------------------------------------------------
// Item 7: physically impossible measurements and tables
// ---------------------------------------------------------------------------------------------

/// Each measured input outside its declared physical range is refused at the set, the message
/// naming the input, its value (short) and the range; a value inside it is taken.
#[test]
fn measured_inputs_outside_their_physical_range_are_refused_at_the_set() {
    let cases = [
        (
            "ScenarioMPC",
            scenario_mpc::vr::INFLOW,
            "inflow",
            -50.0,
            "-50",
        ),
        (
            "ScenarioMPC",
            scenario_mpc::vr::LEVEL,
            "level",
            -1e9,
            "-1000000000",
        ),
        (
            "ScenarioMPC",
            scenario_mpc::vr::LEVEL,
            "level",
            197.0,
            "197",
        ),
        (
            "ScenarioMPC",
            scenario_mpc::vr::DEMAND,
            "demand",
            -1e300,
            "-1e300",
        ),
        (
            "ScenarioMPC",
            scenario_mpc::vr::FORECAST_1,
            "forecast[1]",
            -1.0,
            "-1",
        ),
        (
            "Reservoir",
            reservoir::vr::INFLOW,
            "inflow",
            1e9,
            "1000000000",
        ),
        ("Reservoir", reservoir::vr::INFLOW, "inflow", -0.5, "-0.5"),
    ];
    for (model, vr, name, value, shown) in cases {
        let fmu = Fmu::new(model, None);
        assert_eq!(
            fmu.set_real(vr, value),
            fmi2Error,
            "{model} {name} = {value}"
        );
        let log = fmu.log();
        assert!(
            log.contains(&format!(
                "input {name} = {shown} is outside its declared range"
            )),
            "{model}: {log}"
        );
        let fresh = Fmu::new(model, None);
        let fine = if name == "level" { 0.3 } else { 120.0 };
        assert_eq!(fresh.set_real(vr, fine), fmi2OK, "{}", fresh.log());
    }
    // The range is the declared one: the table's min and max.
    let entry = by_identifier("ScenarioMPC").unwrap();
    let level = (entry.variables)()
        .iter()
        .find(|v| v.name == "level")
        .unwrap();
    assert_eq!(
        (level.min, level.max),
        (Some(k::LEVEL_RANGE_M.0), Some(k::LEVEL_RANGE_M.1))
    );
    let entry = by_identifier("Reservoir").unwrap();
    let inflow = (entry.variables)()
        .iter()
        .find(|v| v.name == "inflow")
        .unwrap();
    assert_eq!((inflow.min, inflow.max), (Some(0.0), Some(k::FLOW_MAX_M3S)));
}

/// A demand or climatology table, a history or a Reservoir inflow table holding an
/// impossible flow is refused when Initialization Mode ends, naming the parameter, the file
/// and the value.
#[test]
fn flow_tables_with_impossible_values_are_refused_at_init() {
    let resources = Resources::new("flows");
    let table: String = (0..365)
        .map(|d| {
            if d == 40 {
                "-1e300\n".to_string()
            } else {
                "100\n".to_string()
            }
        })
        .collect();
    std::fs::write(resources.dir.join("bad_table.txt"), table).unwrap();
    let mut history = String::from("ds,y\n");
    for day in 1..=31 {
        let value = if day == 7 { -50.0 } else { 100.0 };
        history.push_str(&format!("1999-12-{day:02},{value}\n"));
    }
    std::fs::write(resources.dir.join("bad_history.csv"), history).unwrap();
    std::fs::write(
        resources.dir.join("bad_inflow.csv"),
        "timestamp,inflow\n2000-01-01,100\n2000-01-02,2e6\n2000-01-03,100\n",
    )
    .unwrap();
    for (vr, parameter, file, value) in [
        (
            scenario_mpc::vr::DEMAND_FILE,
            "demand_file",
            "bad_table.txt",
            "value 41 = -1e300",
        ),
        (
            scenario_mpc::vr::CLIMATOLOGY_FILE,
            "climatology_file",
            "bad_table.txt",
            "value 41 = -1e300",
        ),
        (
            scenario_mpc::vr::HISTORY_FILE,
            "history_file",
            "bad_history.csv",
            "value 7 = -50",
        ),
    ] {
        let fmu = Fmu::new("ScenarioMPC", Some(&resources));
        assert_eq!(fmu.set_string(vr, file), fmi2OK);
        fmu.setup();
        assert_eq!(fmu.exit_init(), fmi2Error);
        let log = fmu.log();
        assert!(
            log.contains(parameter)
                && log.contains(file)
                && log.contains(value)
                && log.contains("is not a possible flow"),
            "{parameter}: {log}"
        );
    }
    let fmu = Fmu::new("Reservoir", Some(&resources));
    let on = fmi2True;
    // SAFETY: one value reference, one value.
    unsafe { fmi2SetBoolean(fmu.c, &reservoir::vr::INFLOW_FROM_TABLE, 1, &on) };
    assert_eq!(
        fmu.set_string(reservoir::vr::INFLOW_TABLE, "bad_inflow.csv"),
        fmi2OK
    );
    fmu.setup();
    assert_eq!(fmu.exit_init(), fmi2Error);
    let log = fmu.log();
    assert!(
        log.contains("inflow_table") && log.contains("value 2 = 2000000"),
        "{log}"
    );
}

// ---------------------------------------------------------------------------------------------
// Item 8: the smaller ones
// ---------------------------------------------------------------------------------------------

/// The declared maximum of `test_scenarios` is the one enforced, and a value above it is
/// refused naming `test_scenarios` (not the scenario buffer it would overflow).
#[test]
fn test_scenarios_declares_the_maximum_it_enforces() {
    let entry = by_identifier("ScenarioMPC").unwrap();
    let row = (entry.variables)()
        .iter()
        .find(|v| v.name == "test_scenarios")
        .unwrap();
    let max = lario::mpc::problem::MAX_SCENARIO_COUNT as f64;
    assert_eq!(row.max, Some(max));
    let resources = Resources::new("test-scenarios");
    let fmu = Fmu::new("ScenarioMPC", Some(&resources));
    assert_eq!(
        fmu.set_integer(scenario_mpc::vr::TEST_SCENARIOS, max as i32 + 1),
        fmi2OK
    );
    fmu.setup();
    assert_eq!(fmu.exit_init(), fmi2Error);
    let log = fmu.log();
    assert!(
        log.contains("test_scenarios = 100001 is outside its declared range [0, 100000]")
            && !log.contains("scenarios_m3s"),
        "{log}"
    );
}

/// Every String variable follows one rule: no leading or trailing whitespace, no control
/// character, at most 4096 bytes; nothing is trimmed. The refusal names the variable and
/// echoes the value capped (a 10 MB value is not logged in full).
#[test]
fn one_rule_for_every_string_variable_and_the_echo_is_capped() {
    let strings = [
        ("ScenarioMPC", scenario_mpc::vr::START_DATE, "start_date"),
        (
            "ScenarioMPC",
            scenario_mpc::vr::HISTORY_FILE,
            "history_file",
        ),
        (
            "ScenarioMPC",
            scenario_mpc::vr::CLIMATOLOGY_FILE,
            "climatology_file",
        ),
        ("ScenarioMPC", scenario_mpc::vr::DEMAND_FILE, "demand_file"),
        ("Reservoir", reservoir::vr::START_DATE, "start_date"),
        ("Reservoir", reservoir::vr::INFLOW_TABLE, "inflow_table"),
    ];
    for (model, vr, name) in strings {
        for value in [" inflow.csv", "inflow.csv ", "inflow.csv\n", "in\tflow.csv"] {
            let fmu = Fmu::new(model, None);
            assert_eq!(
                fmu.set_string(vr, value),
                fmi2Error,
                "{model} {name} = {value:?}"
            );
            let log = fmu.log();
            assert!(
                log.contains(&format!("{name} = ")) && log.contains("is refused"),
                "{log}"
            );
        }
        let fmu = Fmu::new(model, None);
        let huge = "x".repeat(10 << 20);
        assert_eq!(fmu.set_string(vr, &huge), fmi2Error);
        let log = fmu.log();
        assert!(log.len() < 1000, "{} bytes logged", log.len());
        assert!(
            log.contains("10485760 bytes") && log.contains(name),
            "{log}"
        );
    }
}

/// A number echoed in a message is short: 1e300, not its 301 digits.
#[test]
fn an_oversized_number_is_echoed_in_short_form() {
    let fmu = Fmu::new("ScenarioMPC", None);
    assert_eq!(fmu.set_real(scenario_mpc::vr::AREA, 1e300), fmi2OK);
    fmu.setup();
    assert_eq!(fmu.exit_init(), fmi2Error);
    let log = fmu.log();
    assert!(
        log.contains("area = 1e300 is outside its declared range [1, 1000000000000]"),
        "{log}"
    );
    assert!(!log.contains("00000000000000000000"), "{log}");
}

/// A serialized state whose call-sequence state byte is rewritten to Fatal or Error (the
/// checksum recomputed) is refused; the instance stays usable and the true bytes restore.
#[test]
fn a_deserialized_state_relabelled_fatal_is_refused() {
    let fmu = Fmu::new("Reservoir", None);
    fmu.setup();
    assert_eq!(fmu.exit_init(), fmi2OK, "{}", fmu.log());
    assert_eq!(fmu.step(0.0, 3600.0), fmi2OK);
    let mut state: fmi2FMUstate = ptr::null_mut();
    let mut size = 0usize;
    // SAFETY: real slots and buffers; every state handed out is freed.
    unsafe {
        assert_eq!(fmi2GetFMUstate(fmu.c, &mut state), fmi2OK);
        assert_eq!(fmi2SerializedFMUstateSize(fmu.c, state, &mut size), fmi2OK);
        let mut good = vec![0u8; size];
        assert_eq!(
            fmi2SerializeFMUstate(fmu.c, state, good.as_mut_ptr() as *mut fmi2Byte, size),
            fmi2OK
        );
        // The state byte follows the marker, the format version and the GUID.
        let at = 8 + 4 + 4 + fmu.guid.len();
        for (code, name) in [
            (6u8, "Fatal"),
            (5, "Error"),
            (7, "ConfigurationMode"),
            (3, "StepFailed"),
        ] {
            let mut bytes = good.clone();
            bytes[at] = code;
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
            assert_eq!(status, fmi2Error, "{name}: {log}");
            assert!(log.contains(&format!("it is in state {name}")), "{log}");
            assert!(restored.is_null());
            // The refusal put the instance in Error; a reset brings it back.
            assert_eq!(fmi2Reset(fmu.c), fmi2OK);
            let mut restored: fmi2FMUstate = ptr::null_mut();
            assert_eq!(
                fmi2DeSerializeFMUstate(
                    fmu.c,
                    good.as_ptr() as *const fmi2Byte,
                    good.len(),
                    &mut restored
                ),
                fmi2OK,
                "{}",
                fmu.log()
            );
            assert_eq!(fmi2SetFMUstate(fmu.c, restored), fmi2OK, "{}", fmu.log());
            assert_eq!(fmu.step(3600.0, 3600.0), fmi2OK, "{}", fmu.log());
            assert_eq!(fmi2FreeFMUstate(fmu.c, &mut restored), fmi2OK);
        }
        assert_eq!(fmi2FreeFMUstate(fmu.c, &mut state), fmi2OK);
    }
}

// ---------------------------------------------------------------------------------------------
// Item 9: the controller keeps its own clock, through fmi2DoStep
// ---------------------------------------------------------------------------------------------

/// The ScenarioMPC stepped `steps` times by `step_s` from 0 with the inputs held: after each
/// doStep, its status, `plan_time`, `release_decision`, `inflow_next_mean` and `solve_time`.
fn stepped_by(resources: &Resources, step_s: f64, steps: usize) -> Vec<(fmi2Status, [f64; 4])> {
    let fmu = Fmu::new("ScenarioMPC", Some(resources));
    assert_eq!(
        fmu.set_integer(scenario_mpc::vr::SCENARIO_COUNT, 20),
        fmi2OK
    );
    assert_eq!(fmu.set_integer(scenario_mpc::vr::TEST_SCENARIOS, 0), fmi2OK);
    assert_eq!(fmu.set_real(scenario_mpc::vr::INFLOW, 90.0), fmi2OK);
    fmu.setup();
    assert_eq!(fmu.exit_init(), fmi2OK, "{}", fmu.log());
    (0..steps)
        .map(|n| {
            let status = fmu.step(n as f64 * step_s, step_s);
            let vrs = [
                scenario_mpc::vr::PLAN_TIME,
                scenario_mpc::vr::RELEASE_DECISION,
                scenario_mpc::vr::INFLOW_NEXT_MEAN,
                scenario_mpc::vr::SOLVE_TIME,
            ];
            let mut values = [0.0; 4];
            // SAFETY: four value references, four slots.
            let got = unsafe { fmi2GetReal(fmu.c, vrs.as_ptr(), 4, values.as_mut_ptr()) };
            assert_eq!(got, fmi2OK);
            (status, values)
        })
        .collect()
}

/// The FMU Compliance Checker's default step (15 552 s) and 1 800 s steps run: the controller
/// plans at every whole hour of simulated time and holds the decision in between, and with the
/// inputs held each plan is the hourly run's plan of that hour.
#[test]
fn any_communication_step_plans_every_control_step_through_fmi2_do_step() {
    let resources = Resources::new("clock");
    let hourly = stepped_by(&resources, 3600.0, 9);
    for (n, (status, values)) in hourly.iter().enumerate() {
        assert_eq!(*status, fmi2OK, "hour {n}");
        assert_eq!(values[0], n as f64 * 3600.0, "hour {n}");
    }
    // The plans differ from hour to hour (the sampler's seed follows the plan time), so the
    // comparisons below tell which hour's plan a step reports.
    assert!(hourly.windows(2).any(|w| w[0].1[2] != w[1].1[2]));
    let plan_of = |hour: usize| &hourly[hour].1[1..3];
    // 15 552 s: plans at 0 to 4 h in the first step, 5 to 8 h in the second.
    let checker = stepped_by(&resources, 15_552.0, 2);
    for ((status, values), hour) in checker.iter().zip([4usize, 8]) {
        assert_eq!(*status, fmi2OK);
        assert_eq!(values[0], hour as f64 * 3600.0);
        assert_eq!(&values[1..3], plan_of(hour), "the plan of hour {hour}");
    }
    // 1 800 s: a plan every other step, the decision held (and no solve) in between.
    let halves = stepped_by(&resources, 1800.0, 6);
    for (n, (status, values)) in halves.iter().enumerate() {
        assert_eq!(*status, fmi2OK, "step {n}");
        assert_eq!(values[0], (n / 2) as f64 * 3600.0, "step {n}");
        assert_eq!(&values[1..3], plan_of(n / 2), "step {n}");
        if n % 2 == 1 {
            assert_eq!(values[3], 0.0, "step {n} made no plan");
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Item 12: the FMI 2.0 ScenarioMPC without the ensemble family, and its variant with it
// ---------------------------------------------------------------------------------------------

/// The ScenarioMPC (`model`) with strategy ensemble on `members` members, through
/// Initialization Mode.
fn ensemble_controller(model: &str, resources: &Resources, members: i32) -> (Fmu, fmi2Status) {
    use lario::fmi::settings::FmuEnum;
    let fmu = Fmu::new(model, Some(resources));
    let strategy = lario::controller::Strategy::Ensemble.code();
    assert_eq!(
        fmu.set_integer(scenario_mpc::vr::STRATEGY, strategy),
        fmi2OK
    );
    assert_eq!(
        fmu.set_integer(scenario_mpc::vr::ENSEMBLE_MEMBERS, members),
        fmi2OK
    );
    fmu.setup();
    let status = fmu.exit_init();
    (fmu, status)
}

/// The FMI 2.0 ScenarioMPC declares no ensemble input: setting one is an unknown value
/// reference, and strategy ensemble is refused when Initialization Mode ends with a message
/// naming the FMI 2.0 variant. ScenarioMPCEnsemble, the same library under its own GUID, takes
/// the ensemble at the same value references and plans on its members.
#[test]
fn the_fmi2_scenario_mpc_leaves_the_ensemble_to_its_variant() {
    let resources = Resources::new("variant");
    let fmu = Fmu::new("ScenarioMPC", Some(&resources));
    assert_eq!(fmu.set_real(scenario_mpc::vr::ENSEMBLE_1, 120.0), fmi2Error);
    assert!(
        fmu.log()
            .contains("unknown value reference 1000 for type Real"),
        "{}",
        fmu.log()
    );
    let weight = scenario_mpc::vr::ENSEMBLE_WEIGHTS_1;
    let fmu = Fmu::new("ScenarioMPC", Some(&resources));
    assert_eq!(fmu.set_real(weight, 1.0), fmi2Error);
    let (fmu, status) = ensemble_controller("ScenarioMPC", &resources, 2);
    assert_eq!(status, fmi2Error);
    let log = fmu.log();
    assert!(
        log.contains("strategy = ensemble")
            && log.contains("ScenarioMPCEnsemble.fmu")
            && log.contains("ScenarioMPC3.fmu"),
        "{log}"
    );
    // The variant: the members and weights at the same value references, a plan on both.
    let fmu = Fmu::new("ScenarioMPCEnsemble", Some(&resources));
    assert_eq!(fmu.set_real(scenario_mpc::vr::ENSEMBLE_1, 120.0), fmi2OK);
    drop(fmu);
    let (fmu, status) = ensemble_controller("ScenarioMPCEnsemble", &resources, 2);
    assert_eq!(status, fmi2OK, "{}", fmu.log());
    let horizon = scenario_mpc::HORIZON_MAX as u32;
    for (member, inflow) in [(0u32, 100.0), (1, 300.0)] {
        for h in 0..horizon {
            let vr = scenario_mpc::vr::ENSEMBLE_1 + member * horizon + h;
            assert_eq!(fmu.set_real(vr, inflow), fmi2OK);
        }
    }
    // Member 2 carries all the weight: the planned next-hour inflow is its.
    assert_eq!(fmu.set_real(weight, 0.0), fmi2OK);
    assert_eq!(fmu.step(0.0, 3600.0), fmi2OK, "{}", fmu.log());
    let vrs = [scenario_mpc::vr::INFLOW_NEXT_MEAN];
    let mut mean = [0.0];
    // SAFETY: one value reference, one slot.
    assert_eq!(
        unsafe { fmi2GetReal(fmu.c, vrs.as_ptr(), 1, mean.as_mut_ptr()) },
        fmi2OK
    );
    let mut used = [0];
    // SAFETY: as above.
    assert_eq!(
        unsafe {
            fmi2GetInteger(
                fmu.c,
                &scenario_mpc::vr::SCENARIOS_USED,
                1,
                used.as_mut_ptr(),
            )
        },
        fmi2OK
    );
    assert_eq!(used[0], 2);
    assert!((mean[0] - 300.0).abs() < 1e-9, "{}", mean[0]);
}
