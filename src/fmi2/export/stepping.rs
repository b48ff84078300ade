//! fmi2DoStep and the status functions, and the co-simulation functions lario's models do not
//! support (exported, logged, fmi2Error).

use super::*;

// ---------------------------------------------------------------------------------------------
// Not supported by lario's models: exported, logged, fmi2Error
// ---------------------------------------------------------------------------------------------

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
    let instance = unsafe { instance(c) };
    guarded(
        instance,
        "fmi2GetDirectionalDerivative",
        allowed::UNSUPPORTED,
        |_| {
            Err(Failure::Unsupported(
                "directional derivatives are not provided (providesDirectionalDerivative=false)"
                    .into(),
            ))
        },
    )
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
    let instance = unsafe { instance(c) };
    guarded(
        instance,
        "fmi2SetRealInputDerivatives",
        allowed::UNSUPPORTED,
        |_| {
            Err(Failure::Unsupported(
                "inputs are held constant over a step; input derivatives are not used \
                 (canInterpolateInputs=false)"
                    .into(),
            ))
        },
    )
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
    let instance = unsafe { instance(c) };
    guarded(
        instance,
        "fmi2GetRealOutputDerivatives",
        allowed::UNSUPPORTED,
        |_| {
            Err(Failure::Unsupported(
                "output derivatives are not provided (maxOutputDerivativeOrder=0)".into(),
            ))
        },
    )
}

/// fmi2CancelStep: steps are synchronous.
///
/// # Safety
///
/// Part 1 of the contract holds for `c`.
pub(crate) unsafe fn cancel_step(c: fmi2Component) -> fmi2Status {
    // SAFETY: part 1 for `c`.
    let instance = unsafe { instance(c) };
    guarded(instance, "fmi2CancelStep", allowed::UNSUPPORTED, |_| {
        Err(Failure::Unsupported(
            "steps are synchronous and never pending, so there is nothing to cancel".into(),
        ))
    })
}

// ---------------------------------------------------------------------------------------------
// Stepping and status
// ---------------------------------------------------------------------------------------------

pub(crate) fn is_close(a: f64, b: f64) -> bool {
    (a - b).abs() <= TIME_TOLERANCE * (1.0 + a.abs().max(b.abs()))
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
    let instance = unsafe { instance(c) };
    guarded(instance, "fmi2DoStep", allowed::DO_STEP, |instance| {
        let (t, h) = (current_communication_point, communication_step_size);
        if !t.is_finite() || !is_close(t, instance.time) {
            return error(format!(
                "currentCommunicationPoint {t} is not the last communication point {}",
                instance.time
            ));
        }
        if !(h.is_finite() && h > 0.0) {
            return error(format!("communicationStepSize {h} must be > 0"));
        }
        check_step_advances(t, h).map_err(Failure::Error)?;
        if let Some(stop) = instance.stop_time {
            if t + h > stop && !is_close(t + h, stop) {
                return error(format!("the step to {} passes the stop time {stop}", t + h));
            }
        }
        let mut log = Instance::model_log(&instance.logger);
        let outcome = instance
            .model
            .do_step(instance.time, h, &mut log)
            .map_err(Failure::Error)?;
        instance.time = t + h;
        Ok(match outcome {
            StepOutcome::Ok => fmi2OK,
            StepOutcome::Warning(message) => {
                instance.logger.log(
                    fmi2Warning,
                    "logStatusWarning",
                    &format!("fmi2DoStep: {message}"),
                );
                fmi2Warning
            }
        })
    })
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
    let instance = unsafe { instance(c) };
    guarded(instance, "fmi2GetStatus", allowed::STATUS, |_| {
        // SAFETY: part 4 for `value`.
        let Some(value) = (unsafe { out_value(value) }) else {
            return error("value is NULL");
        };
        if s != fmi2DoStepStatus {
            return Ok(fmi2Discard);
        }
        // doStep is synchronous: it has always finished when this is asked.
        *value = fmi2OK;
        Ok(fmi2OK)
    })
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
    let instance = unsafe { instance(c) };
    guarded(instance, "fmi2GetRealStatus", allowed::STATUS, |instance| {
        // SAFETY: part 4 for `value`.
        let Some(value) = (unsafe { out_value(value) }) else {
            return error("value is NULL");
        };
        if s != fmi2LastSuccessfulTime {
            return Ok(fmi2Discard);
        }
        *value = instance.time;
        Ok(fmi2OK)
    })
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
    let instance = unsafe { instance(c) };
    guarded(instance, "fmi2GetIntegerStatus", allowed::STATUS, |_| {
        Ok(fmi2Discard)
    })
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
    let instance = unsafe { instance(c) };
    guarded(
        instance,
        "fmi2GetBooleanStatus",
        allowed::STATUS,
        |instance| {
            // SAFETY: part 4 for `value`.
            let Some(value) = (unsafe { out_value(value) }) else {
                return error("value is NULL");
            };
            if s != fmi2Terminated {
                return Ok(fmi2Discard);
            }
            *value = if instance.state == State::Terminated {
                fmi2True
            } else {
                fmi2False
            };
            Ok(fmi2OK)
        },
    )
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
    let instance = unsafe { instance(c) };
    guarded(instance, "fmi2GetStringStatus", allowed::STATUS, |_| {
        Ok(fmi2Discard)
    })
}
