//! The exported C functions called directly, as an importer would: wrong GUID, NULL callbacks,
//! illegal call sequences, bad input, the FMU-state round trip, independent instances, and
//! garbage arguments that must never reach a panic or an abort.

use std::ffi::{c_void, CString};
use std::ptr;
use std::sync::atomic::{AtomicUsize, Ordering};

use fmi2_test_logger::{lario_test_logger, take, LogLine};
use lario::fmi::FmiVersion;
use lario::fmi2::types::*;
use lario::models::c_api::*;
use lario::models::{by_identifier, reservoir::vr};

static NEXT_ENVIRONMENT: AtomicUsize = AtomicUsize::new(1);

/// One instance with its own log.
struct Fmu {
    c: fmi2Component,
    env: usize,
    _callbacks: Box<fmi2CallbackFunctions>,
}

fn callbacks(env: usize) -> Box<fmi2CallbackFunctions> {
    Box::new(fmi2CallbackFunctions {
        logger: Some(lario_test_logger),
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        componentEnvironment: env as *mut c_void,
    })
}

fn reservoir_guid() -> CString {
    CString::new(by_identifier("Reservoir").unwrap().guid(FmiVersion::Fmi2)).unwrap()
}

impl Fmu {
    fn try_new(guid: &CString, fmu_type: fmi2Type) -> (Option<Fmu>, Vec<LogLine>) {
        let env = NEXT_ENVIRONMENT.fetch_add(1, Ordering::SeqCst);
        let cb = callbacks(env);
        let c = unsafe {
            fmi2Instantiate(
                c"lake".as_ptr(),
                fmu_type,
                guid.as_ptr(),
                ptr::null(),
                &*cb,
                fmi2False,
                fmi2False,
            )
        };
        let log = take(env);
        (
            (!c.is_null()).then_some(Fmu {
                c,
                env,
                _callbacks: cb,
            }),
            log,
        )
    }

    /// A Reservoir with no resources, so no inflow table (its default source): it takes the
    /// inflow input.
    fn new() -> Fmu {
        let fmu = Fmu::try_new(&reservoir_guid(), fmi2CoSimulation)
            .0
            .expect("instantiates");
        fmu.inflow_from_input();
        fmu
    }

    fn inflow_from_input(&self) {
        let off: fmi2Boolean = fmi2False;
        // SAFETY: a live instance, one value reference, one value.
        let status = unsafe { fmi2SetBoolean(self.c, &vr::INFLOW_FROM_TABLE, 1, &off) };
        assert_eq!(status, fmi2OK);
    }

    /// fmi2Reset, which restores the start values, then the inflow input again ([`Fmu::new`]).
    fn reset(&self) -> fmi2Status {
        let status = unsafe { fmi2Reset(self.c) };
        if status == fmi2OK {
            self.inflow_from_input();
        }
        status
    }

    fn initialized(stop: Option<f64>) -> Fmu {
        let fmu = Fmu::new();
        unsafe {
            assert_eq!(
                fmi2SetupExperiment(
                    fmu.c,
                    0,
                    0.0,
                    0.0,
                    stop.is_some() as i32,
                    stop.unwrap_or(0.0)
                ),
                fmi2OK
            );
            assert_eq!(fmi2EnterInitializationMode(fmu.c), fmi2OK);
            assert_eq!(fmi2ExitInitializationMode(fmu.c), fmi2OK);
        }
        fmu
    }

    fn log(&self) -> String {
        take(self.env)
            .into_iter()
            .map(|l| l.message)
            .collect::<Vec<_>>()
            .join("\n")
    }

    fn set_real(&self, vr: u32, value: f64) -> fmi2Status {
        unsafe { fmi2SetReal(self.c, &vr, 1, &value) }
    }

    fn get_real(&self, vr: u32) -> f64 {
        let mut value = f64::NAN;
        assert_eq!(unsafe { fmi2GetReal(self.c, &vr, 1, &mut value) }, fmi2OK);
        value
    }

    fn step(&self, t: f64, h: f64) -> fmi2Status {
        unsafe { fmi2DoStep(self.c, t, h, fmi2True) }
    }
}

impl Drop for Fmu {
    fn drop(&mut self) {
        unsafe { fmi2FreeInstance(self.c) };
    }
}

#[test]
fn a_wrong_guid_returns_null_and_says_why() {
    let (fmu, log) = Fmu::try_new(&CString::new("{not-a-guid}").unwrap(), fmi2CoSimulation);
    assert!(fmu.is_none());
    assert!(
        log.iter()
            .any(|l| l.message.contains("wrong GUID {not-a-guid}") && l.status == fmi2Error),
        "{log:?}"
    );
}

#[test]
fn model_exchange_is_refused() {
    let (fmu, log) = Fmu::try_new(&reservoir_guid(), fmi2ModelExchange);
    assert!(fmu.is_none());
    assert!(
        log.iter().any(|l| l.message.contains("co-simulation only")),
        "{log:?}"
    );
}

#[test]
fn null_callbacks_or_name_return_null() {
    let guid = reservoir_guid();
    let c = unsafe {
        fmi2Instantiate(
            c"x".as_ptr(),
            fmi2CoSimulation,
            guid.as_ptr(),
            ptr::null(),
            ptr::null(),
            0,
            0,
        )
    };
    assert!(c.is_null());
    let no_logger = fmi2CallbackFunctions {
        logger: None,
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        componentEnvironment: ptr::null_mut(),
    };
    let c = unsafe {
        fmi2Instantiate(
            c"x".as_ptr(),
            fmi2CoSimulation,
            guid.as_ptr(),
            ptr::null(),
            &no_logger,
            0,
            0,
        )
    };
    assert!(c.is_null());
    let cb = callbacks(999_999);
    let c = unsafe {
        fmi2Instantiate(
            ptr::null(),
            fmi2CoSimulation,
            guid.as_ptr(),
            ptr::null(),
            &*cb,
            0,
            0,
        )
    };
    assert!(c.is_null());
    assert!(take(999_999)
        .iter()
        .any(|l| l.message.contains("missing instance name")));
    let c = unsafe {
        fmi2Instantiate(
            c"x".as_ptr(),
            fmi2CoSimulation,
            ptr::null(),
            ptr::null(),
            &*cb,
            0,
            0,
        )
    };
    assert!(c.is_null());
    assert!(take(999_999)
        .iter()
        .any(|l| l.message.contains("missing GUID")));
}

#[test]
fn a_bad_resource_uri_is_refused_at_instantiation() {
    let guid = reservoir_guid();
    let cb = callbacks(888_888);
    let c = unsafe {
        fmi2Instantiate(
            c"x".as_ptr(),
            fmi2CoSimulation,
            guid.as_ptr(),
            c"http://host/resources".as_ptr(),
            &*cb,
            0,
            0,
        )
    };
    assert!(c.is_null());
    assert!(take(888_888)
        .iter()
        .any(|l| l.message.contains("not a file: URI")));
}

#[test]
fn illegal_call_sequences_are_errors_and_poison_the_instance_until_reset() {
    let fmu = Fmu::new();
    assert_eq!(fmu.step(0.0, 3600.0), fmi2Error);
    assert!(fmu
        .log()
        .contains("illegal call sequence: fmi2DoStep in state instantiated"));
    // In the error state only what the standard allows: no initialization, but Reset.
    assert_eq!(unsafe { fmi2EnterInitializationMode(fmu.c) }, fmi2Error);
    assert!(fmu
        .log()
        .contains("illegal call sequence: fmi2EnterInitializationMode in state error"));
    assert_eq!(fmu.reset(), fmi2OK);
    assert_eq!(unsafe { fmi2EnterInitializationMode(fmu.c) }, fmi2OK);
    assert_eq!(unsafe { fmi2ExitInitializationMode(fmu.c) }, fmi2OK);
    assert_eq!(unsafe { fmi2ExitInitializationMode(fmu.c) }, fmi2Error);
    assert!(fmu
        .log()
        .contains("fmi2ExitInitializationMode in state stepComplete"));

    let fmu = Fmu::new();
    let mut value = 0.0;
    // Getting before initialization is not allowed in co-simulation.
    assert_eq!(
        unsafe { fmi2GetReal(fmu.c, &vr::LEVEL, 1, &mut value) },
        fmi2Error
    );
    assert!(fmu.log().contains("fmi2GetReal in state instantiated"));
}

#[test]
fn do_step_checks_time_step_and_stop_time() {
    let fmu = Fmu::initialized(Some(7200.0));
    assert_eq!(fmu.step(10.0, 3600.0), fmi2Error);
    assert!(fmu.log().contains("is not the last communication point 0"));
    let fmu = Fmu::initialized(Some(7200.0));
    assert_eq!(fmu.step(0.0, 0.0), fmi2Error);
    assert!(fmu.log().contains("must be > 0"));
    let fmu = Fmu::initialized(Some(7200.0));
    assert_eq!(fmu.step(0.0, 3600.0), fmi2OK);
    // A communication point off by float rounding is accepted.
    assert_eq!(fmu.step(3600.000000000001, 3600.0), fmi2OK);
    assert_eq!(fmu.step(7200.0, 3600.0), fmi2Error);
    assert!(fmu.log().contains("passes the stop time 7200"));
}

#[test]
fn non_finite_input_is_rejected_naming_the_variable() {
    let fmu = Fmu::initialized(None);
    assert_eq!(fmu.set_real(vr::RELEASE_DECISION, f64::NAN), fmi2Error);
    assert!(fmu
        .log()
        .contains("release_decision = NaN is not a finite number"));
    let fmu = Fmu::initialized(None);
    assert_eq!(fmu.set_real(vr::INFLOW, f64::INFINITY), fmi2Error);
    assert!(fmu.log().contains("inflow = inf"));
}

#[test]
fn setters_check_references_types_and_fixed_parameters() {
    let fmu = Fmu::initialized(None);
    assert_eq!(fmu.set_real(4242, 1.0), fmi2Error);
    assert!(fmu
        .log()
        .contains("unknown value reference 4242 for type Real"));
    let fmu = Fmu::initialized(None);
    let b = fmi2True;
    // Boolean vr 1 is an output.
    assert_eq!(
        unsafe { fmi2SetBoolean(fmu.c, &vr::BELOW_DRY, 1, &b) },
        fmi2Error
    );
    assert!(fmu
        .log()
        .contains("\"below_dry\" cannot be set: it is not an input or a parameter"));
    let fmu = Fmu::initialized(None);
    assert_eq!(fmu.set_real(vr::AREA, 1e8), fmi2Error);
    assert!(fmu.log().contains(
        "\"area\" cannot be set: it is a fixed parameter and the instance is already initialized"
    ));
    let fmu = Fmu::initialized(None);
    assert_eq!(fmu.set_real(vr::LEVEL, 1.0), fmi2Error);
    // Integer has no variables in the Reservoir.
    let fmu = Fmu::initialized(None);
    let i = 3;
    assert_eq!(unsafe { fmi2SetInteger(fmu.c, &0, 1, &i) }, fmi2Error);
    assert!(fmu
        .log()
        .contains("unknown value reference 0 for type Integer"));
}

#[test]
fn invalid_parameters_fail_exit_initialization_naming_them() {
    for (vr, value, needle) in [
        (
            vr::AREA,
            -1.0,
            "parameter area = -1 is outside its declared range [1, 1000000000000]",
        ),
        (
            vr::LEVEL_START,
            -1.5,
            "level_start = -1.5 m is below level_floor = -1 m",
        ),
        (
            vr::MAX_SUBSTEP,
            0.0,
            "parameter max_substep = 0 is outside its declared range [1, 10000000]",
        ),
    ] {
        let fmu = Fmu::new();
        assert_eq!(fmu.set_real(vr, value), fmi2OK);
        unsafe {
            assert_eq!(fmi2EnterInitializationMode(fmu.c), fmi2OK);
            assert_eq!(fmi2ExitInitializationMode(fmu.c), fmi2Error);
        }
        let log = fmu.log();
        assert!(log.contains(needle), "{log}");
    }
}

#[test]
fn string_parameters_round_trip_and_a_bad_start_date_is_named() {
    let fmu = Fmu::new();
    let date = c"2000-13-01";
    unsafe {
        assert_eq!(
            fmi2SetString(fmu.c, &vr::START_DATE, 1, &date.as_ptr()),
            fmi2OK
        );
        assert_eq!(fmi2EnterInitializationMode(fmu.c), fmi2OK);
        let mut out: fmi2String = ptr::null();
        assert_eq!(fmi2GetString(fmu.c, &vr::START_DATE, 1, &mut out), fmi2OK);
        assert_eq!(
            std::ffi::CStr::from_ptr(out).to_str().unwrap(),
            "2000-13-01"
        );
        assert_eq!(fmi2ExitInitializationMode(fmu.c), fmi2Error);
    }
    assert!(fmu.log().contains("parameter start_date"));
}

/// Runs `steps` hourly steps with a varying decision and inflow; returns the outputs.
fn run(fmu: &Fmu, from_step: usize, steps: usize) -> Vec<[f64; 3]> {
    (from_step..from_step + steps)
        .map(|k| {
            let t = k as f64 * 3600.0;
            assert_eq!(
                fmu.set_real(vr::INFLOW, 60.0 + 40.0 * (k as f64 / 17.0).sin()),
                fmi2OK
            );
            assert_eq!(
                fmu.set_real(vr::RELEASE_DECISION, 80.0 + 30.0 * (k as f64 / 5.0).cos()),
                fmi2OK
            );
            assert_eq!(fmu.step(t, 3600.0), fmi2OK);
            [
                fmu.get_real(vr::LEVEL),
                fmu.get_real(vr::STORAGE),
                fmu.get_real(vr::RELEASE),
            ]
        })
        .collect()
}

#[test]
fn a_serialized_state_restored_into_a_fresh_instance_continues_bit_identically() {
    let a = Fmu::initialized(None);
    run(&a, 0, 100);
    let mut state: fmi2FMUstate = ptr::null_mut();
    let mut size = 0usize;
    let bytes = unsafe {
        assert_eq!(fmi2GetFMUstate(a.c, &mut state), fmi2OK);
        assert_eq!(fmi2SerializedFMUstateSize(a.c, state, &mut size), fmi2OK);
        let mut bytes = vec![0 as fmi2Byte; size];
        assert_eq!(
            fmi2SerializeFMUstate(a.c, state, bytes.as_mut_ptr(), size),
            fmi2OK
        );
        assert_eq!(fmi2FreeFMUstate(a.c, &mut state), fmi2OK);
        assert!(state.is_null());
        bytes
    };
    let expected = run(&a, 100, 100);

    let b = Fmu::new();
    let mut restored: fmi2FMUstate = ptr::null_mut();
    unsafe {
        assert_eq!(
            fmi2DeSerializeFMUstate(b.c, bytes.as_ptr(), bytes.len(), &mut restored),
            fmi2OK
        );
        assert_eq!(fmi2SetFMUstate(b.c, restored), fmi2OK);
        assert_eq!(fmi2FreeFMUstate(b.c, &mut restored), fmi2OK);
    }
    let continued = run(&b, 100, 100);
    for (x, y) in expected.iter().zip(&continued) {
        for (p, q) in x.iter().zip(y) {
            assert_eq!(p.to_bits(), q.to_bits());
        }
    }
}

#[test]
fn get_and_set_fmu_state_rolls_back_a_step() {
    let fmu = Fmu::initialized(None);
    run(&fmu, 0, 10);
    let mut state: fmi2FMUstate = ptr::null_mut();
    unsafe { assert_eq!(fmi2GetFMUstate(fmu.c, &mut state), fmi2OK) };
    let first = run(&fmu, 10, 5);
    unsafe { assert_eq!(fmi2SetFMUstate(fmu.c, state), fmi2OK) };
    let again = run(&fmu, 10, 5);
    assert_eq!(first, again);
    unsafe { assert_eq!(fmi2FreeFMUstate(fmu.c, &mut state), fmi2OK) };
}

#[test]
fn corrupt_or_foreign_state_buffers_are_errors_not_crashes() {
    let fmu = Fmu::initialized(None);
    run(&fmu, 0, 3);
    let mut state: fmi2FMUstate = ptr::null_mut();
    let mut size = 0usize;
    let good = unsafe {
        fmi2GetFMUstate(fmu.c, &mut state);
        fmi2SerializedFMUstateSize(fmu.c, state, &mut size);
        let mut bytes = vec![0 as fmi2Byte; size];
        fmi2SerializeFMUstate(fmu.c, state, bytes.as_mut_ptr(), size);
        fmi2FreeFMUstate(fmu.c, &mut state);
        bytes
    };
    let mut flipped = good.clone();
    flipped[size / 2] ^= 0x10;
    let garbage: Vec<fmi2Byte> = (0..size).map(|i| (i * 31 % 251) as fmi2Byte).collect();
    let cases: [(&[fmi2Byte], &str); 4] = [
        (&flipped, "checksum"),
        (&good[..size - 9], "checksum"),
        (&garbage, "marker"),
        (&good[..4], "marker"),
    ];
    for (bytes, needle) in cases {
        let target = Fmu::new();
        let mut out: fmi2FMUstate = ptr::null_mut();
        let status =
            unsafe { fmi2DeSerializeFMUstate(target.c, bytes.as_ptr(), bytes.len(), &mut out) };
        assert_eq!(status, fmi2Error);
        assert!(out.is_null());
        let log = target.log();
        assert!(log.contains(needle), "{log}");
    }
    // A buffer too small to serialize into.
    unsafe {
        fmi2GetFMUstate(fmu.c, &mut state);
        let mut small = vec![0 as fmi2Byte; 8];
        assert_eq!(
            fmi2SerializeFMUstate(fmu.c, state, small.as_mut_ptr(), 8),
            fmi2Error
        );
        // The importer owns the state: freed here, or valgrind (make memcheck) sees it leak.
        assert_eq!(fmi2FreeFMUstate(fmu.c, &mut state), fmi2OK);
    }
    assert!(fmu.log().contains("the buffer has 8 bytes"));
}

#[test]
fn two_instances_stay_independent() {
    let a = Fmu::initialized(None);
    let b = Fmu::initialized(None);
    assert_eq!(a.set_real(vr::INFLOW, 500.0), fmi2OK);
    assert_eq!(b.set_real(vr::INFLOW, 10.0), fmi2OK);
    assert_eq!(a.step(0.0, 3600.0), fmi2OK);
    assert_eq!(b.step(0.0, 3600.0), fmi2OK);
    assert!(a.get_real(vr::LEVEL) > b.get_real(vr::LEVEL));
    assert_eq!(a.step(3600.0, 3600.0), fmi2OK);
    // b is still at its first communication point.
    assert_eq!(b.step(7200.0, 3600.0), fmi2Error);
    assert_eq!(a.step(7200.0, 3600.0), fmi2OK);
}

#[test]
fn unsupported_functions_log_and_return_error() {
    let fmu = Fmu::initialized(None);
    unsafe {
        assert_eq!(fmi2CancelStep(fmu.c), fmi2Error);
        assert_eq!(
            fmi2GetDirectionalDerivative(
                fmu.c,
                ptr::null(),
                0,
                ptr::null(),
                0,
                ptr::null(),
                ptr::null_mut()
            ),
            fmi2Error
        );
        assert_eq!(
            fmi2SetRealInputDerivatives(fmu.c, ptr::null(), 0, ptr::null(), ptr::null()),
            fmi2Error
        );
        assert_eq!(
            fmi2GetRealOutputDerivatives(fmu.c, ptr::null(), 0, ptr::null(), ptr::null_mut()),
            fmi2Error
        );
    }
    let log = fmu.log();
    assert!(
        log.contains("fmi2CancelStep: steps are synchronous"),
        "{log}"
    );
    // Unsupported is not a failure of the instance: it can still step.
    assert_eq!(fmu.step(0.0, 3600.0), fmi2OK);
}

#[test]
fn status_queries_answer_what_fmpy_asks_after_discard() {
    let fmu = Fmu::initialized(None);
    fmu.step(0.0, 3600.0);
    let (mut t, mut terminated) = (0.0, fmi2True);
    unsafe {
        assert_eq!(
            fmi2GetRealStatus(fmu.c, fmi2LastSuccessfulTime, &mut t),
            fmi2OK
        );
        assert_eq!(
            fmi2GetBooleanStatus(fmu.c, fmi2Terminated, &mut terminated),
            fmi2OK
        );
    }
    assert_eq!((t, terminated), (3600.0, fmi2False));
    unsafe { assert_eq!(fmi2Terminate(fmu.c), fmi2OK) };
    unsafe {
        assert_eq!(
            fmi2GetBooleanStatus(fmu.c, fmi2Terminated, &mut terminated),
            fmi2OK
        )
    };
    assert_eq!(terminated, fmi2True);
}

#[test]
fn debug_logging_categories_are_honoured() {
    let fmu = Fmu::initialized(None);
    let off = [c"logStatusError".as_ptr()];
    unsafe {
        assert_eq!(
            fmi2SetDebugLogging(fmu.c, fmi2False, 1, off.as_ptr()),
            fmi2OK
        )
    };
    assert_eq!(fmu.set_real(4242, 0.0), fmi2Error);
    assert_eq!(fmu.log(), "", "errors were switched off");
    unsafe { assert_eq!(fmi2Reset(fmu.c), fmi2OK) };
    let unknown = [c"logNothing".as_ptr()];
    unsafe {
        assert_eq!(
            fmi2SetDebugLogging(fmu.c, fmi2True, 1, unknown.as_ptr()),
            fmi2Error
        )
    };
    // The instance's error category was off, so turn it back on and try again to see the reason.
    unsafe {
        fmi2Reset(fmu.c);
        assert_eq!(fmi2SetDebugLogging(fmu.c, fmi2True, 0, ptr::null()), fmi2OK);
        assert_eq!(
            fmi2SetDebugLogging(fmu.c, fmi2True, 1, unknown.as_ptr()),
            fmi2Error
        );
    }
    assert!(fmu.log().contains("unknown log category \"logNothing\""));
}

#[test]
fn garbage_arguments_never_panic_across_the_boundary() {
    let null: fmi2Component = ptr::null_mut();
    unsafe {
        // A NULL instance: every function refuses it.
        assert_eq!(fmi2DoStep(null, 0.0, 1.0, 0), fmi2Error);
        assert_eq!(
            fmi2GetReal(null, ptr::null(), 1, ptr::null_mut()),
            fmi2Error
        );
        assert_eq!(fmi2SetupExperiment(null, 0, 0.0, 0.0, 0, 0.0), fmi2Error);
        assert_eq!(fmi2Terminate(null), fmi2Error);
        fmi2FreeInstance(null);
    }
    let fmu = Fmu::initialized(None);
    unsafe {
        // NULL arrays with a non-zero length.
        assert_eq!(
            fmi2GetReal(fmu.c, ptr::null(), 3, ptr::null_mut()),
            fmi2Error
        );
        fmi2Reset(fmu.c);
        assert_eq!(fmi2SetReal(fmu.c, ptr::null(), 2, ptr::null()), fmi2Error);
        fmi2Reset(fmu.c);
        // A zero-length call is a no-op.
        assert_eq!(fmi2SetReal(fmu.c, ptr::null(), 0, ptr::null()), fmi2OK);
        // A string that is not UTF-8, and a NULL string.
        let bad = [0xffu8 as fmi2Char, 0xfe_u8 as fmi2Char, 0];
        assert_eq!(
            fmi2SetString(fmu.c, &vr::START_DATE, 1, &bad.as_ptr()),
            fmi2Error
        );
        fmi2Reset(fmu.c);
        let null_string: fmi2String = ptr::null();
        assert_eq!(
            fmi2SetString(fmu.c, &vr::START_DATE, 1, &null_string),
            fmi2Error
        );
        fmi2Reset(fmu.c);
        // Non-finite experiment times.
        assert_eq!(
            fmi2SetupExperiment(fmu.c, 0, 0.0, f64::NAN, 0, 0.0),
            fmi2Error
        );
        fmi2Reset(fmu.c);
        // NULL state pointers.
        assert_eq!(fmi2GetFMUstate(fmu.c, ptr::null_mut()), fmi2Error);
        fmi2Reset(fmu.c);
        assert_eq!(fmi2SetFMUstate(fmu.c, ptr::null_mut()), fmi2Error);
        fmi2Reset(fmu.c);
        assert_eq!(
            fmi2DeSerializeFMUstate(fmu.c, ptr::null(), 100, &mut ptr::null_mut()),
            fmi2Error
        );
        fmu.reset();
        // Unknown status kinds.
        let mut value = 0.0;
        fmi2EnterInitializationMode(fmu.c);
        fmi2ExitInitializationMode(fmu.c);
        assert_eq!(fmi2GetRealStatus(fmu.c, 77, &mut value), fmi2Discard);
    }
    // The instance still works after all that.
    fmu.reset();
    unsafe {
        fmi2EnterInitializationMode(fmu.c);
        assert_eq!(fmi2ExitInitializationMode(fmu.c), fmi2OK);
    }
    assert_eq!(fmu.step(0.0, 3600.0), fmi2OK);
}

#[test]
fn inquiry_functions() {
    let version = unsafe { std::ffi::CStr::from_ptr(fmi2GetVersion()) };
    assert_eq!(version.to_str().unwrap(), "2.0");
    let platform = unsafe { std::ffi::CStr::from_ptr(fmi2GetTypesPlatform()) };
    assert_eq!(platform.to_str().unwrap(), "default");
}

#[test]
fn initialization_mode_getters_follow_what_was_set_there() {
    let fmu = Fmu::new();
    unsafe {
        assert_eq!(fmi2SetupExperiment(fmu.c, 0, 0.0, 0.0, 0, 0.0), fmi2OK);
        assert_eq!(fmi2EnterInitializationMode(fmu.c), fmi2OK);
    }
    assert_eq!(fmu.set_real(vr::INFLOW, 40.8), fmi2OK);
    assert_eq!(fmu.get_real(vr::INFLOW_MEAN), 40.8);
    assert_eq!(fmu.set_real(vr::LEVEL_START, 0.5), fmi2OK);
    assert!((fmu.get_real(vr::LEVEL) - 0.5).abs() < 1e-12);
    assert_eq!(fmu.set_real(vr::INFLOW, 12.0), fmi2OK);
    assert_eq!(fmu.get_real(vr::INFLOW_MEAN), 12.0);
    // A bad parameter makes the initial outputs uncomputable: the getter says which.
    assert_eq!(fmu.set_real(vr::AREA, -1.0), fmi2OK);
    let mut value = 0.0;
    let status = unsafe { fmi2GetReal(fmu.c, &vr::LEVEL, 1, &mut value) };
    assert_eq!(status, fmi2Error);
    assert!(fmu.log().contains("area"));
}

#[test]
fn the_reservoir_takes_any_positive_step() {
    let fmu = Fmu::initialized(None);
    let mut t = 0.0;
    for h in [3600.0, 5000.0, 86_400.0, 0.5, 14_400.0] {
        assert_eq!(fmu.step(t, h), fmi2OK, "{h}");
        t += h;
    }
    assert!(fmu.get_real(vr::LEVEL).is_finite());
}
