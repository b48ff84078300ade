//! Unit tests of the generic layer, on a small test model of its own.

use serde::{Deserialize, Serialize};

use super::*;
use crate::fmi::cosimulation::is_close;
use crate::fmi::model::{
    var, Causality, FmuModel, Log, ModelInfo, Start, StepOutcome, Variability, Variable,
};

/// The layer's own test model: a tunable `gain` and the output `y = gain · t`; a negative
/// gain makes doStep panic.
#[derive(Clone, Serialize, Deserialize)]
struct Probe {
    gain: f64,
    y: f64,
}

static PROBE_VARIABLES: [Variable; 2] = [
    var(
        "gain",
        0,
        Causality::Parameter,
        Variability::Tunable,
        Start::Real(1.0),
        None,
        "gain",
    ),
    var(
        "y",
        1,
        Causality::Output,
        Variability::Continuous,
        Start::RealCalculated,
        None,
        "gain times time",
    ),
];

impl FmuModel for Probe {
    const INFO: ModelInfo = ModelInfo {
        model_identifier: "Probe",
        description: "test model of the generic FMI layer",
        default_step_s: 1.0,
        default_stop_s: 10.0,
        variable_step: true,
        fmi2_variant: None,
    };
    fn variables() -> &'static [Variable] {
        &PROBE_VARIABLES
    }
    fn instantiate(_resources: &Resources) -> Result<Self, String> {
        Ok(Probe { gain: 1.0, y: 0.0 })
    }
    fn get_real(&self, vr: u32) -> f64 {
        if vr == 0 {
            self.gain
        } else {
            self.y
        }
    }
    fn set_real(&mut self, vr: u32, value: f64) {
        if vr == 0 {
            self.gain = value;
        }
    }
    fn initial_outputs(
        &mut self,
        _start_time_s: f64,
        _resources: &Resources,
        _log: &mut dyn Log,
    ) -> Result<(), String> {
        Ok(())
    }
    fn do_step(
        &mut self,
        time_s: f64,
        step_s: f64,
        _log: &mut dyn Log,
    ) -> Result<StepOutcome, String> {
        assert!(self.gain >= 0.0, "deliberate: negative gain");
        self.y = self.gain * (time_s + step_s);
        Ok(StepOutcome::Ok)
    }
}

static MODELS: [ModelEntry; 1] = [ModelEntry::of::<Probe>()];

/// A probe instance without a logger (a variadic logger cannot be written in Rust; the
/// integration tests use one in C).
fn probe() -> Box<Instance> {
    let entry = &MODELS[0];
    Box::new(Instance {
        version: FmiVersion::Fmi2,
        name: "probe".into(),
        // SAFETY: no callback, so nothing is ever called.
        logger: unsafe { Logger::new_fmi2(None, ptr::null_mut(), "probe", false) },
        entry,
        resources: Resources::default(),
        state: State::Instantiated,
        model: (entry.instantiate)(&Resources::default()).unwrap(),
        start_time: 0.0,
        stop_time: None,
        time: 0.0,
        string_buffer: Vec::new(),
        initial_outputs_current: false,
    })
}

#[test]
fn a_panic_in_a_body_becomes_fatal_and_the_instance_accepts_only_free() {
    let c = Box::into_raw(probe()) as fmi2Component;
    // SAFETY: `c` is a live instance used by this thread alone.
    let status = unsafe { guarded(c, "probe", allowed::SETUP, |_| panic!("deliberate")) };
    assert_eq!(status, fmi2Fatal);
    // SAFETY: `c` is a live instance used by this thread alone, freed once at the end.
    unsafe {
        assert_eq!(enter_initialization_mode(c), fmi2Error);
        assert_eq!(reset(c), fmi2Error);
        assert_eq!((*(c as *const Instance)).state, State::Fatal);
        free_instance(c);
    }
}

#[test]
fn a_panic_in_the_model_becomes_fatal_through_the_generic_functions() {
    let c = Box::into_raw(probe()) as fmi2Component;
    let (gain_vr, y_vr) = (0, 1);
    // SAFETY: `c` is a live instance used by this thread alone, freed once at the end; the
    // arrays are locals of the lengths passed.
    unsafe {
        assert_eq!(setup_experiment(c, 0, 0.0, 0.0, 0, 0.0), fmi2OK);
        assert_eq!(enter_initialization_mode(c), fmi2OK);
        assert_eq!(exit_initialization_mode(c), fmi2OK);
        assert_eq!(do_step(c, 0.0, 2.0, 0), fmi2OK);
        let mut y = 0.0;
        assert_eq!(get_real(c, &y_vr, 1, &mut y), fmi2OK);
        assert_eq!(y, 2.0);
        assert_eq!(set_real(c, &gain_vr, 1, &-1.0), fmi2OK);
        assert_eq!(do_step(c, 2.0, 1.0, 0), fmi2Fatal);
        assert_eq!(get_real(c, &y_vr, 1, &mut y), fmi2Error);
        free_instance(c);
    }
}

#[test]
fn null_instances_and_null_arrays_are_errors_not_crashes() {
    let c = Box::into_raw(probe()) as fmi2Component;
    // SAFETY: `c` is NULL or a live instance used by this thread alone, freed once at the
    // end; NULL arrays come with lengths the functions check.
    unsafe {
        assert_eq!(terminate(ptr::null_mut()), fmi2Error);
        free_instance(ptr::null_mut());
        assert_eq!(set_real(c, ptr::null(), 0, ptr::null()), fmi2OK);
        assert_eq!(set_real(c, ptr::null(), 1, ptr::null()), fmi2Error);
        free_instance(c);
    }
}

#[test]
fn communication_points_compare_with_a_tolerance() {
    assert!(is_close(3600.0 * 3.0, 0.1 * 3.0 * 36000.000000000001));
    assert!(!is_close(3600.0, 3601.0));
}
