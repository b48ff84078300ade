//! The getters and setters: value references checked against the variable table, types,
//! causality and variability, and non-finite Reals refused.

use super::*;

// ---------------------------------------------------------------------------------------------
// Getters and setters
// ---------------------------------------------------------------------------------------------

/// Checks that every value reference names a variable of `var_type`.
fn lookup(
    instance: &Instance,
    vrs: &[fmi2ValueReference],
    var_type: VarType,
) -> Result<(), Failure> {
    for &vr in vrs {
        if instance.entry.variable(vr, var_type).is_none() {
            return error(format!(
                "unknown value reference {vr} for type {}",
                var_type.name()
            ));
        }
    }
    Ok(())
}

/// Checks that every value reference names a variable of `var_type` that may be set now.
fn check_settable(
    instance: &Instance,
    vrs: &[fmi2ValueReference],
    var_type: VarType,
) -> Result<(), Failure> {
    for &vr in vrs {
        let Some(v) = instance.entry.variable(vr, var_type) else {
            return error(format!(
                "unknown value reference {vr} for type {}",
                var_type.name()
            ));
        };
        let initialized = matches!(instance.state, State::StepComplete | State::StepFailed);
        let settable = match (v.causality, v.variability) {
            (Causality::Input, _) => true,
            (Causality::Parameter, Variability::Tunable) => true,
            (Causality::Parameter, Variability::Fixed) => !initialized,
            _ => false,
        };
        if !settable {
            let why = if v.causality == Causality::Parameter {
                "it is a fixed parameter and the instance is already initialized"
            } else {
                "it is not an input or a parameter"
            };
            return error(format!(
                "variable {:?} (vr {vr}) cannot be set: {why}",
                v.name
            ));
        }
    }
    Ok(())
}

/// In Initialization Mode, before a read of a computed variable (an output, a calculated
/// parameter, a local), brings the model's initial outputs up to date with every value set so
/// far, so the getter reads what the parameters and inputs give (FMI 2.0: the initial unknowns
/// can be read in Initialization Mode). Reading back a parameter or an input computes nothing,
/// so it cannot fail on a parameter that is still to be corrected.
fn refresh_initial_outputs(
    instance: &mut Instance,
    vrs: &[fmi2ValueReference],
    var_type: VarType,
) -> Result<(), Failure> {
    if instance.state != State::InitializationMode {
        return Ok(());
    }
    let computed = vrs.iter().any(|&vr| {
        instance
            .entry
            .variable(vr, var_type)
            .is_some_and(|v| !matches!(v.causality, Causality::Parameter | Causality::Input))
    });
    if !computed {
        return Ok(());
    }
    instance
        .refresh_initial_outputs()
        .map_err(|e| Failure::Error(format!("the initial outputs cannot be computed: {e}")))
}

/// The body shared by fmi2GetReal, GetInteger and GetBoolean: the checks, then one read per
/// value reference.
///
/// # Safety
///
/// Parts 1 and 3 of the contract hold for `c` and the two arrays.
unsafe fn get_each<T>(
    c: fmi2Component,
    function: &str,
    var_type: VarType,
    (vr, nvr): (*const fmi2ValueReference, usize),
    value: *mut T,
    read: impl Fn(&dyn DynModel, u32) -> T,
) -> fmi2Status {
    // SAFETY: part 1 for `c`.
    let instance = unsafe { instance(c) };
    guarded(instance, function, allowed::GET, |instance| {
        // SAFETY: part 3: `vr` is an input and `value` an output array, both of `nvr`.
        let (vrs, out) = unsafe { (slice(vr, nvr)?, slice_mut(value, nvr)?) };
        lookup(instance, vrs, var_type)?;
        refresh_initial_outputs(instance, vrs, var_type)?;
        for (slot, &r) in out.iter_mut().zip(vrs) {
            *slot = read(instance.model.as_ref(), r);
        }
        Ok(fmi2OK)
    })
}

/// The body shared by the four setters: the checks, every value validated, then written, so a
/// call that fails changes nothing.
///
/// # Safety
///
/// Parts 1 and 3 of the contract hold for `c` and the two arrays.
unsafe fn set_each<T: Copy>(
    c: fmi2Component,
    function: &str,
    var_type: VarType,
    (vr, nvr): (*const fmi2ValueReference, usize),
    value: *const T,
    validate: impl Fn(&str, T) -> Result<(), String>,
    write: impl Fn(&mut dyn DynModel, u32, T),
) -> fmi2Status {
    // SAFETY: part 1 for `c`.
    let instance = unsafe { instance(c) };
    guarded(instance, function, allowed::SET, |instance| {
        // SAFETY: part 3: `vr` and `value` are input arrays of `nvr`.
        let (vrs, values) = unsafe { (slice(vr, nvr)?, slice(value, nvr)?) };
        check_settable(instance, vrs, var_type)?;
        for (&r, &v) in vrs.iter().zip(values) {
            let name = instance.entry.variable(r, var_type).map_or("?", |v| v.name);
            validate(name, v).map_err(Failure::Error)?;
        }
        for (&r, &v) in vrs.iter().zip(values) {
            write(instance.model.as_mut(), r, v);
        }
        if nvr > 0 {
            instance.initial_outputs_current = false;
        }
        Ok(fmi2OK)
    })
}

fn any_value<T>(_name: &str, _value: T) -> Result<(), String> {
    Ok(())
}

/// fmi2GetReal.
///
/// # Safety
///
/// Parts 1 and 3 of the contract hold for the arguments.
pub(crate) unsafe fn get_real(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Real,
) -> fmi2Status {
    // SAFETY: the caller's parts 1 and 3, as `get_each` needs them.
    unsafe {
        get_each(c, "fmi2GetReal", VarType::Real, (vr, nvr), value, |m, r| {
            m.get_real(r)
        })
    }
}

/// fmi2GetInteger.
///
/// # Safety
///
/// Parts 1 and 3 of the contract hold for the arguments.
pub(crate) unsafe fn get_integer(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Integer,
) -> fmi2Status {
    // SAFETY: the caller's parts 1 and 3, as `get_each` needs them.
    unsafe {
        get_each(
            c,
            "fmi2GetInteger",
            VarType::Integer,
            (vr, nvr),
            value,
            |m, r| m.get_integer(r),
        )
    }
}

/// fmi2GetBoolean.
///
/// # Safety
///
/// Parts 1 and 3 of the contract hold for the arguments.
pub(crate) unsafe fn get_boolean(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    // SAFETY: the caller's parts 1 and 3, as `get_each` needs them.
    unsafe {
        get_each(
            c,
            "fmi2GetBoolean",
            VarType::Boolean,
            (vr, nvr),
            value,
            |m, r| {
                if m.get_boolean(r) {
                    fmi2True
                } else {
                    fmi2False
                }
            },
        )
    }
}

/// fmi2GetString. The strings stay valid until the next fmi2GetString on this instance.
///
/// # Safety
///
/// Parts 1 and 3 of the contract hold for the arguments.
pub(crate) unsafe fn get_string(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2String,
) -> fmi2Status {
    // SAFETY: part 1 for `c`.
    let instance = unsafe { instance(c) };
    guarded(instance, "fmi2GetString", allowed::GET, |instance| {
        // SAFETY: part 3: `vr` is an input and `value` an output array, both of `nvr`.
        let (vrs, out) = unsafe { (slice(vr, nvr)?, slice_mut(value, nvr)?) };
        lookup(instance, vrs, VarType::String)?;
        refresh_initial_outputs(instance, vrs, VarType::String)?;
        instance.string_buffer = vrs
            .iter()
            .map(|&r| to_c_string(&instance.model.get_string(r)))
            .collect();
        for (slot, text) in out.iter_mut().zip(&instance.string_buffer) {
            *slot = text.as_ptr();
        }
        Ok(fmi2OK)
    })
}

/// fmi2SetReal: every value must be finite.
///
/// # Safety
///
/// Parts 1 and 3 of the contract hold for the arguments.
pub(crate) unsafe fn set_real(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Real,
) -> fmi2Status {
    let finite = |name: &str, v: f64| {
        if v.is_finite() {
            Ok(())
        } else {
            Err(format!("{name} = {v} is not a finite number"))
        }
    };
    // SAFETY: the caller's parts 1 and 3, as `set_each` needs them.
    unsafe {
        set_each(
            c,
            "fmi2SetReal",
            VarType::Real,
            (vr, nvr),
            value,
            finite,
            |m, r, v| m.set_real(r, v),
        )
    }
}

/// fmi2SetInteger.
///
/// # Safety
///
/// Parts 1 and 3 of the contract hold for the arguments.
pub(crate) unsafe fn set_integer(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Integer,
) -> fmi2Status {
    // SAFETY: the caller's parts 1 and 3, as `set_each` needs them.
    unsafe {
        set_each(
            c,
            "fmi2SetInteger",
            VarType::Integer,
            (vr, nvr),
            value,
            any_value,
            |m, r, v| m.set_integer(r, v),
        )
    }
}

/// fmi2SetBoolean: any nonzero value is true.
///
/// # Safety
///
/// Parts 1 and 3 of the contract hold for the arguments.
pub(crate) unsafe fn set_boolean(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Boolean,
) -> fmi2Status {
    // SAFETY: the caller's parts 1 and 3, as `set_each` needs them.
    unsafe {
        set_each(
            c,
            "fmi2SetBoolean",
            VarType::Boolean,
            (vr, nvr),
            value,
            any_value,
            |m, r, v| m.set_boolean(r, v != 0),
        )
    }
}

/// fmi2SetString: every value must be a UTF-8 string.
///
/// # Safety
///
/// Parts 1, 2 and 3 of the contract hold for the arguments.
pub(crate) unsafe fn set_string(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2String,
) -> fmi2Status {
    let readable = |name: &str, p: fmi2String| {
        // SAFETY: part 2 for each string of the input array `value`, read during this call.
        match unsafe { c_str(p) } {
            Some(_) => Ok(()),
            None => Err(format!("the value for {name} is NULL or not UTF-8")),
        }
    };
    let write = |m: &mut dyn DynModel, r: u32, p: fmi2String| {
        // SAFETY: as in `readable`, which has accepted `p`, so the default is never used.
        m.set_string(r, unsafe { c_str(p) }.unwrap_or_default())
    };
    // SAFETY: the caller's parts 1 and 3, as `set_each` needs them.
    unsafe {
        set_each(
            c,
            "fmi2SetString",
            VarType::String,
            (vr, nvr),
            value,
            readable,
            write,
        )
    }
}
