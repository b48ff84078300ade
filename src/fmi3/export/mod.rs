//! The FMI 3.0 co-simulation functions, written once for every model, over the FMI 2.0
//! layer's instance ([`crate::fmi2::instance::Instance`]: the model behind its dynamic
//! interface, the call-sequence state, the logger, the FMU state and its bytes), which both
//! standards share. What differs is here: the C signatures, value references that may name an
//! array ([`super::table`]), Configuration Mode for structural parameters, and the FMI 3.0
//! state machine, in which lario's FMUs have no Event Mode, no Intermediate Update Mode and no
//! clocks (`hasEventMode="false"`, `providesIntermediateUpdate="false"`): those functions,
//! and the Model Exchange and Scheduled Execution ones, return fmi3Error with a log line.
//!
//! Every body runs inside `guarded` (or its own `catch_unwind`): a panic becomes fmi3Fatal
//! with a log line and never crosses the C boundary.
//!
//! # Safety
//!
//! The C API trusts its caller with the pointer rules of the FMI 2.0 layer's contract
//! ([`crate::fmi2::export#safety`]), read with FMI 3.0's names: an `fmi3Instance` is part 1
//! (made by `fmi3InstantiateCoSimulation` of this library, not yet freed); strings part 2;
//! arrays part 3 (`valueReferences` with `nValueReferences`, `values` with `nValues`, the four
//! output arrays of fmi3GetVariableDependencies with `nDependencies`, `serializedState` with
//! `size`); single out-values part 4 (`nDependencies`, `size`, the `FMUState` slot, the four
//! out-values of fmi3DoStep); FMU states part 5; and, for part 6, the `logMessage` callback of
//! fmi3InstantiateCoSimulation is NULL or a function with the standard's
//! `fmi3LogMessageCallback` signature that accepts `instanceEnvironment` until
//! fmi3FreeInstance returns.

mod lifecycle;
mod state;
mod unsupported;
mod values;

#[cfg(test)]
mod tests;

pub use lifecycle::*;
pub use state::*;
pub use unsupported::*;
pub use values::*;

use std::panic::{catch_unwind, AssertUnwindSafe};

use super::table::Table3;
use super::types::*;
use crate::fmi2::export::{panic_text, Failure, Outcome};
use crate::fmi2::instance::{Instance, State};

/// One FMI 3.0 instance: the shared instance and the model's FMI 3.0 table.
pub struct Instance3 {
    /// The state both standards share.
    pub inner: Instance,
    /// The FMI 3.0 variables.
    pub table: &'static Table3,
}

/// The states each function may be called in (FMI 3.0, §4.2 co-simulation state machine,
/// without Event Mode, Intermediate Update Mode and Reconfiguration Mode; `StepComplete` is
/// FMI 3.0's Step Mode).
mod allowed {
    use crate::fmi2::instance::State::{self, *};
    pub const ANY: &[State] = &[
        Instantiated,
        ConfigurationMode,
        InitializationMode,
        StepComplete,
        Terminated,
        Error,
    ];
    pub const ENTER_CONFIGURATION: &[State] = &[Instantiated];
    pub const EXIT_CONFIGURATION: &[State] = &[ConfigurationMode];
    pub const ENTER_INIT: &[State] = &[Instantiated];
    pub const EXIT_INIT: &[State] = &[InitializationMode];
    pub const DO_STEP: &[State] = &[StepComplete];
    pub const TERMINATE: &[State] = &[StepComplete];
    pub const GET: &[State] = &[
        Instantiated,
        InitializationMode,
        StepComplete,
        Terminated,
        Error,
    ];
    pub const SET: &[State] = &[
        Instantiated,
        ConfigurationMode,
        InitializationMode,
        StepComplete,
    ];
    pub const GET_STATE: &[State] = &[Instantiated, InitializationMode, StepComplete, Terminated];
    pub const SET_STATE: &[State] = &[
        Instantiated,
        InitializationMode,
        StepComplete,
        Terminated,
        Error,
    ];
    pub const DEPENDENCIES: &[State] =
        &[Instantiated, InitializationMode, StepComplete, Terminated];
    pub const UNSUPPORTED: &[State] = &[
        Instantiated,
        ConfigurationMode,
        InitializationMode,
        StepComplete,
        Terminated,
    ];
}

/// The standard's name of a state, for messages.
pub fn state_name(state: State) -> &'static str {
    match state {
        State::Instantiated => "Instantiated",
        State::ConfigurationMode => "Configuration Mode",
        State::InitializationMode => "Initialization Mode",
        State::StepComplete | State::StepFailed => "Step Mode",
        State::Terminated => "Terminated",
        State::Error => "Error",
        State::Fatal => "Fatal",
    }
}

/// The instance behind `instance`, or `None` for NULL.
///
/// # Safety
///
/// Part 1 of the contract holds for `instance`, and the reference is used only during the
/// current call.
unsafe fn instance<'a>(instance: fmi3Instance) -> Option<&'a mut Instance3> {
    // SAFETY: by part 1, a non-NULL `instance` is the `Box<Instance3>` that instantiation
    // leaked and nothing else uses it during this call.
    unsafe { (instance as *mut Instance3).as_mut() }
}

/// Runs `body` after the NULL and call-sequence checks, and turns failures and panics into
/// logged statuses (an error moves the instance to the Error state, an unsupported function
/// keeps its state).
fn guarded(
    instance: Option<&mut Instance3>,
    function: &str,
    allowed: &[State],
    body: impl FnOnce(&mut Instance3) -> Outcome,
) -> fmi3Status {
    let Some(instance) = instance else {
        return fmi3Error;
    };
    let result = catch_unwind(AssertUnwindSafe(|| {
        if !allowed.contains(&instance.inner.state) {
            let message = format!(
                "illegal call sequence: {function} is not allowed in state {}",
                state_name(instance.inner.state)
            );
            instance.inner.logger.error(&message);
            if instance.inner.state != State::Fatal {
                instance.inner.state = State::Error;
            }
            return fmi3Error;
        }
        match body(instance) {
            Ok(status) => status,
            Err(Failure::Error(message)) => {
                instance
                    .inner
                    .logger
                    .error(&format!("{function}: {message}"));
                instance.inner.state = State::Error;
                fmi3Error
            }
            Err(Failure::Unsupported(message)) => {
                instance
                    .inner
                    .logger
                    .error(&format!("{function}: {message}"));
                fmi3Error
            }
        }
    }));
    match result {
        Ok(status) => status,
        Err(payload) => {
            let what = panic_text(&payload);
            let _ = catch_unwind(AssertUnwindSafe(|| {
                instance.inner.state = State::Fatal;
                instance.inner.logger.log(
                    fmi3Fatal,
                    "logStatusError",
                    &format!(
                        "{function}: internal error (panic): {what}; the instance cannot continue"
                    ),
                );
            }));
            fmi3Fatal
        }
    }
}
