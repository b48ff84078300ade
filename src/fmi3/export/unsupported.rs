//! What lario's FMUs do not have: the other base types, clocks, Event Mode, derivatives, Model
//! Exchange and Scheduled Execution. Each function is exported (the standard's library exports
//! them all), logs why, and returns fmi3Error; the state is kept.

use std::ptr;

use super::{allowed, guarded};
use crate::fmi::ffi::{c_str, error, slice, Failure};
use crate::fmi::logging::Logger;
use crate::fmi::Status;
use crate::fmi3::types::*;

/// A function lario's FMUs do not provide: logged with `why`, fmi3Error, the state kept.
///
/// # Safety
///
/// Part 1 of the contract holds for `c`.
pub unsafe fn unsupported(c: fmi3Instance, function: &str, why: &str) -> fmi3Status {
    // SAFETY: part 1 for `c`.
    unsafe {
        guarded(c, function, allowed::UNSUPPORTED, |_| {
            Err(Failure::Unsupported(why.to_string()))
        })
    }
}

/// A get or set of a base type the model has no variable of: with no value references it
/// does nothing; any value reference is unknown.
///
/// # Safety
///
/// Parts 1 and 3 of the contract hold for `c` and `vr` with `nvr`.
pub unsafe fn no_variables_of_type(
    c: fmi3Instance,
    function: &str,
    type_name: &str,
    vr: *const fmi3ValueReference,
    nvr: usize,
) -> fmi3Status {
    let states = if function.starts_with("fmi3Get") {
        allowed::GET
    } else {
        allowed::SET
    };
    // SAFETY: part 1 for `c`.
    unsafe {
        guarded(c, function, states, |_| {
            // SAFETY: part 3: `vr` is an input array of `nvr`.
            let vrs = unsafe { slice(vr, nvr) }?;
            match vrs.first() {
                None => Ok(Status::Ok),
                Some(vr) => error(format!(
                    "unknown value reference {vr}: the model has no {type_name} variables"
                )),
            }
        })
    }
}

/// fmi3InstantiateModelExchange and fmi3InstantiateScheduledExecution: NULL, with a message to
/// the importer's logger if it gave one.
///
/// # Safety
///
/// Parts 2 and 6 of the contract hold for the arguments.
pub unsafe fn instantiate_other(
    interface: &str,
    instance_name: fmi3String,
    instance_environment: fmi3InstanceEnvironment,
    log_message: Option<fmi3LogMessageCallback>,
) -> fmi3Instance {
    let _ = std::panic::catch_unwind(|| {
        // SAFETY: part 2 for the name.
        let name = unsafe { c_str(instance_name) }.unwrap_or("");
        // SAFETY: part 6 for the callback; the logger lives only during this call.
        let logger = unsafe { Logger::new_fmi3(log_message, instance_environment, name, false) };
        logger.error(&format!(
            "fmi3Instantiate{interface}: the FMU implements Co-Simulation only (modelDescription.xml \
             has no <{interface}> element)"
        ));
    });
    ptr::null_mut()
}

/// Reasons, one per group of functions.
pub mod why {
    /// Clocks.
    pub const CLOCKS: &str = "the FMU has no clocks";
    /// Event Mode.
    pub const EVENT_MODE: &str =
        "the FMU has no Event Mode (hasEventMode=\"false\"; instantiate with eventModeUsed = false)";
    /// Derivatives.
    pub const DERIVATIVES: &str = "directional and adjoint derivatives are not provided \
        (providesDirectionalDerivatives=\"false\", providesAdjointDerivatives=\"false\")";
    /// Output derivatives.
    pub const OUTPUT_DERIVATIVES: &str =
        "output derivatives are not provided (maxOutputDerivativeOrder=\"0\")";
    /// Model Exchange.
    pub const MODEL_EXCHANGE: &str = "the FMU implements Co-Simulation only: Model Exchange \
        functions are not available";
    /// Scheduled Execution.
    pub const SCHEDULED_EXECUTION: &str = "the FMU implements Co-Simulation only: Scheduled \
        Execution functions are not available";
}
