//! The checks the generic layer makes from the variable table alone, so that the bounds the
//! XML declares (`Variable::min`/`max`, written by [`super::xml`]) are the bounds enforced:
//! both read the same rows and cannot drift apart.
//!
//! - [`check_declared_bounds`]: every bounded parameter and input within its `[min, max]`, at
//!   fmi2ExitInitializationMode and whenever an FMU state is restored or deserialized (a
//!   state's bytes are input too, and may come from a file). An input's range is also checked
//!   at every set (`crate::fmi::cosimulation::real_value`), a parameter's only here, so
//!   parameters may be set in any order.
//! - [`check_step_advances`]: a communication step that moves time forward in floating point
//!   and stays finite, for fmi2DoStep.
//! - [`check_snapshot_times`]: the times a (deserialized) FMU state carries.

use super::instance::DynModel;
use super::model::{Causality, VarType, Variable};

/// The value of a bounded parameter as the model holds it, or `None` for types without bounds.
fn current_value(model: &dyn DynModel, variable: &Variable) -> Option<f64> {
    match variable.var_type() {
        VarType::Real => Some(model.get_real(variable.vr)),
        VarType::Integer => Some(f64::from(model.get_integer(variable.vr))),
        VarType::Boolean | VarType::String => None,
    }
}

/// Checks every parameter and input of `variables` that declares a `min` or `max` against the
/// value the model holds. The error names the variable, its value and its declared range.
pub fn check_declared_bounds(variables: &[Variable], model: &dyn DynModel) -> Result<(), String> {
    for variable in variables {
        if !matches!(variable.causality, Causality::Parameter | Causality::Input)
            || (variable.min.is_none() && variable.max.is_none())
        {
            continue;
        }
        let Some(value) = current_value(model, variable) else {
            continue;
        };
        let min = variable.min.unwrap_or(f64::NEG_INFINITY);
        let max = variable.max.unwrap_or(f64::INFINITY);
        // `!(a <= b)` rather than `a > b` so that a NaN, which no setter lets in but a
        // deserialized state could carry, is refused too.
        if !(min <= value && value <= max) {
            return Err(format!(
                "{} {} = {} is outside its declared range [{}, {}]",
                if variable.causality == Causality::Input {
                    "input"
                } else {
                    "parameter"
                },
                variable.name,
                crate::text::short_number(value),
                fmt_bound(variable.min),
                fmt_bound(variable.max)
            ));
        }
    }
    Ok(())
}

fn fmt_bound(bound: Option<f64>) -> String {
    bound.map_or_else(|| "unbounded".to_string(), crate::text::short_number)
}

/// Checks that a step of `step_s` from `time_s` is a finite step whose end is a later
/// floating-point time than its start: a step so small against `time_s` that `time_s + step_s`
/// rounds back to `time_s` would leave the communication point where it is, and a sum that
/// overflows has no end at all.
pub fn check_step_advances(time_s: f64, step_s: f64) -> Result<(), String> {
    let end = time_s + step_s;
    if !end.is_finite() {
        return Err(format!(
            "the step from {time_s} s by communicationStepSize {step_s} s ends past the largest \
             representable time"
        ));
    }
    if end <= time_s {
        return Err(format!(
            "communicationStepSize {step_s} s is too small to advance time {time_s} s in \
             floating point"
        ));
    }
    Ok(())
}

/// Checks the times of an FMU state read back from bytes: finite, the stop time (if any) not
/// before the start, the communication point between the start and the stop time.
pub fn check_snapshot_times(
    start_time: f64,
    stop_time: Option<f64>,
    time: f64,
) -> Result<(), String> {
    if !start_time.is_finite() || !time.is_finite() {
        return Err(format!(
            "its start time {start_time} or its communication point {time} is not finite"
        ));
    }
    if time < start_time {
        return Err(format!(
            "its communication point {time} is before its start time {start_time}"
        ));
    }
    if let Some(stop) = stop_time {
        if !(stop.is_finite() && stop >= start_time) {
            return Err(format!(
                "its stop time {stop} is not a finite time after its start time {start_time}"
            ));
        }
        if time > stop && !super::cosimulation::is_close(time, stop) {
            return Err(format!(
                "its communication point {time} is past its stop time {stop}"
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_step_that_cannot_advance_or_overflows_is_refused() {
        assert!(check_step_advances(0.0, 3600.0).is_ok());
        assert!(check_step_advances(1e20, 1.0)
            .unwrap_err()
            .contains("too small"));
        assert!(check_step_advances(1e308, 1e308)
            .unwrap_err()
            .contains("largest"));
        assert!(
            check_step_advances(0.0, 1e300).is_ok(),
            "the model caps its own sub-steps"
        );
    }

    #[test]
    fn snapshot_times_must_be_ordered_and_finite() {
        assert!(check_snapshot_times(0.0, Some(10.0), 5.0).is_ok());
        assert!(check_snapshot_times(f64::NAN, None, 0.0).is_err());
        assert!(check_snapshot_times(0.0, None, -1.0).is_err());
        assert!(check_snapshot_times(0.0, Some(-1.0), 0.0).is_err());
        assert!(check_snapshot_times(0.0, Some(f64::INFINITY), 0.0).is_err());
        assert!(check_snapshot_times(0.0, Some(10.0), 11.0).is_err());
    }
}
