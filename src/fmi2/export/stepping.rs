//! fmi2DoStep and the status functions, and the co-simulation functions lario's models do not
//! support (exported, logged, fmi2Error).

use super::*;

/// A function lario's models do not support: logged with `why`, fmi2Error, the state kept.
///
/// # Safety
///
/// Part 1 of the contract holds for `c`.
unsafe fn unsupported(c: fmi2Component, function: &str, why: &str) -> fmi2Status {
    // SAFETY: part 1 for `c`.
    unsafe {
        guarded(c, function, allowed::UNSUPPORTED, |_| {
            Err(Failure::Unsupported(why.to_string()))
        })
    }
}

/// fmi2GetDirectionalDerivative: not provided. Only `c` is read.
///
/// # Safety
///
/// Part 1 of the contract holds for `c`.
pub(crate) unsafe fn get_directional_derivative(
    c: fmi2Component,
    _v_unknown_ref: *const fmi2ValueReference,
    _n_unknown: usize,
    _v_known_ref: *const fmi2ValueReference,
    _n_known: usize,
    _dv_known: *const fmi2Real,
    _dv_unknown: *mut fmi2Real,
) -> fmi2Status {
    // SAFETY: part 1 for `c`.
    unsafe {
        unsupported(
            c,
            "fmi2GetDirectionalDerivative",
            "directional derivatives are not provided (providesDirectionalDerivative=false)",
        )
    }
}

/// fmi2SetRealInputDerivatives: not used. Only `c` is read.
///
/// # Safety
///
/// Part 1 of the contract holds for `c`.
pub(crate) unsafe fn set_real_input_derivatives(
    c: fmi2Component,
    _vr: *const fmi2ValueReference,
    _nvr: usize,
    _order: *const fmi2Integer,
    _value: *const fmi2Real,
) -> fmi2Status {
    // SAFETY: part 1 for `c`.
    unsafe {
        unsupported(
            c,
            "fmi2SetRealInputDerivatives",
            "inputs are held constant over a step; input derivatives are not used \
             (canInterpolateInputs=false)",
        )
    }
}

/// fmi2GetRealOutputDerivatives: not provided. Only `c` is read.
///
/// # Safety
///
/// Part 1 of the contract holds for `c`.
pub(crate) unsafe fn get_real_output_derivatives(
    c: fmi2Component,
    _vr: *const fmi2ValueReference,
    _nvr: usize,
    _order: *const fmi2Integer,
    _value: *mut fmi2Real,
) -> fmi2Status {
    // SAFETY: part 1 for `c`.
    unsafe {
        unsupported(
            c,
            "fmi2GetRealOutputDerivatives",
            "output derivatives are not provided (maxOutputDerivativeOrder=0)",
        )
    }
}

/// fmi2CancelStep: steps are synchronous.
///
/// # Safety
///
/// Part 1 of the contract holds for `c`.
pub(crate) unsafe fn cancel_step(c: fmi2Component) -> fmi2Status {
    // SAFETY: part 1 for `c`.
    unsafe {
        unsupported(
            c,
            "fmi2CancelStep",
            "steps are synchronous and never pending, so there is nothing to cancel",
        )
    }
}

/// fmi2DoStep.
///
/// # Safety
///
/// Part 1 of the contract holds for `c`.
pub(crate) unsafe fn do_step(
    c: fmi2Component,
    current_communication_point: fmi2Real,
    communication_step_size: fmi2Real,
    _no_set_fmu_state_prior_to_current_point: fmi2Boolean,
) -> fmi2Status {
    // SAFETY: part 1 for `c`.
    unsafe {
        guarded(c, "fmi2DoStep", allowed::DO_STEP, |instance| {
            core::do_step(
                instance,
                "fmi2DoStep",
                current_communication_point,
                communication_step_size,
            )
        })
    }
}

/// fmi2GetStatus: only fmi2DoStepStatus, which is always fmi2OK (doStep is synchronous).
///
/// # Safety
///
/// Parts 1 and 4 of the contract hold for the arguments.
pub(crate) unsafe fn get_status(
    c: fmi2Component,
    s: fmi2StatusKind,
    value: *mut fmi2Status,
) -> fmi2Status {
    // SAFETY: part 1 for `c`.
    unsafe {
        guarded(c, "fmi2GetStatus", allowed::STATUS, |_| {
            // SAFETY: part 4 for `value`.
            let Some(value) = (unsafe { out_value(value) }) else {
                return error("value is NULL");
            };
            if s != fmi2DoStepStatus {
                return Ok(Status::Discard);
            }
            // doStep is synchronous: it has always finished when this is asked.
            *value = fmi2OK;
            Ok(Status::Ok)
        })
    }
}

/// fmi2GetRealStatus: only fmi2LastSuccessfulTime.
///
/// # Safety
///
/// Parts 1 and 4 of the contract hold for the arguments.
pub(crate) unsafe fn get_real_status(
    c: fmi2Component,
    s: fmi2StatusKind,
    value: *mut fmi2Real,
) -> fmi2Status {
    // SAFETY: part 1 for `c`.
    unsafe {
        guarded(c, "fmi2GetRealStatus", allowed::STATUS, |instance| {
            // SAFETY: part 4 for `value`.
            let Some(value) = (unsafe { out_value(value) }) else {
                return error("value is NULL");
            };
            if s != fmi2LastSuccessfulTime {
                return Ok(Status::Discard);
            }
            *value = instance.time;
            Ok(Status::Ok)
        })
    }
}

/// fmi2GetIntegerStatus: no integer status exists; fmi2Discard. Only `c` is read.
///
/// # Safety
///
/// Part 1 of the contract holds for `c`.
pub(crate) unsafe fn get_integer_status(
    c: fmi2Component,
    _s: fmi2StatusKind,
    _value: *mut fmi2Integer,
) -> fmi2Status {
    // SAFETY: part 1 for `c`.
    unsafe {
        guarded(c, "fmi2GetIntegerStatus", allowed::STATUS, |_| {
            Ok(Status::Discard)
        })
    }
}

/// fmi2GetBooleanStatus: only fmi2Terminated.
///
/// # Safety
///
/// Parts 1 and 4 of the contract hold for the arguments.
pub(crate) unsafe fn get_boolean_status(
    c: fmi2Component,
    s: fmi2StatusKind,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    // SAFETY: part 1 for `c`.
    unsafe {
        guarded(c, "fmi2GetBooleanStatus", allowed::STATUS, |instance| {
            // SAFETY: part 4 for `value`.
            let Some(value) = (unsafe { out_value(value) }) else {
                return error("value is NULL");
            };
            if s != fmi2Terminated {
                return Ok(Status::Discard);
            }
            *value = if instance.state == State::Terminated {
                fmi2True
            } else {
                fmi2False
            };
            Ok(Status::Ok)
        })
    }
}

/// fmi2GetStringStatus: no string status exists; fmi2Discard. Only `c` is read.
///
/// # Safety
///
/// Part 1 of the contract holds for `c`.
pub(crate) unsafe fn get_string_status(
    c: fmi2Component,
    _s: fmi2StatusKind,
    _value: *mut fmi2String,
) -> fmi2Status {
    // SAFETY: part 1 for `c`.
    unsafe {
        guarded(c, "fmi2GetStringStatus", allowed::STATUS, |_| {
            Ok(Status::Discard)
        })
    }
}
