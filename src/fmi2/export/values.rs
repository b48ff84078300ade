//! The getters and setters: value references checked against the variable table (unique per
//! base type in FMI 2.0), then the core's rules of get and set.

use super::*;
use crate::fmi::instance::DynModel;
use crate::fmi::logging::to_c_string;
use crate::fmi::model::Variable;

/// The rows behind `vrs`, each a variable of `var_type`.
fn lookup(
    instance: &Instance,
    vrs: &[fmi2ValueReference],
    var_type: VarType,
) -> Result<Vec<&'static Variable>, Failure> {
    vrs.iter()
        .map(|&vr| {
            instance
                .entry
                .variable(instance.version, vr, var_type)
                .ok_or_else(|| {
                    Failure::Error(format!(
                        "unknown value reference {vr} for type {}",
                        var_type.name()
                    ))
                })
        })
        .collect()
}

/// The body shared by the getters: the checks, then one read per value reference.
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
    read: impl Fn(&mut Instance, &[&'static Variable], &mut [T]),
) -> fmi2Status {
    // SAFETY: part 1 for `c`.
    unsafe {
        guarded(c, function, allowed::GET, |instance| {
            // SAFETY: part 3: `vr` is an input and `value` an output array, both of `nvr`.
            let (vrs, out) = unsafe { (slice(vr, nvr)?, slice_mut(value, nvr)?) };
            let rows = lookup(instance, vrs, var_type)?;
            core::prepare_read(instance, rows.iter().copied())?;
            read(instance, &rows, out);
            Ok(Status::Ok)
        })
    }
}

/// The body shared by the four setters ([`core::set_rows`]).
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
    validate: impl Fn(&Variable, T) -> Result<(), String>,
    write: impl Fn(&mut dyn DynModel, &Variable, T),
) -> fmi2Status {
    // SAFETY: part 1 for `c`.
    unsafe {
        guarded(c, function, allowed::SET, |instance| {
            // SAFETY: part 3: `vr` and `value` are input arrays of `nvr`.
            let (vrs, values) = unsafe { (slice(vr, nvr)?, slice(value, nvr)?) };
            let rows = lookup(instance, vrs, var_type)?;
            core::set_rows(instance, &rows, values, validate, write)
        })
    }
}

fn any_value<T>(_row: &Variable, _value: T) -> Result<(), String> {
    Ok(())
}

/// Reads every row with `read` into `out`.
fn read_each<T>(
    instance: &mut Instance,
    rows: &[&'static Variable],
    out: &mut [T],
    read: impl Fn(&dyn DynModel, u32) -> T,
) {
    for (slot, row) in out.iter_mut().zip(rows) {
        *slot = read(instance.model.as_ref(), row.vr);
    }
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
        get_each(
            c,
            "fmi2GetReal",
            VarType::Real,
            (vr, nvr),
            value,
            |i, rows, out| read_each(i, rows, out, |m, r| m.get_real(r)),
        )
    }
}

/// fmi2GetInteger (Integer and Enumeration variables: one value-reference space, as the
/// standard has it).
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
            |i, rows, out| read_each(i, rows, out, |m, r| m.get_integer(r)),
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
            |i, rows, out| {
                read_each(i, rows, out, |m, r| {
                    if m.get_boolean(r) {
                        fmi2True
                    } else {
                        fmi2False
                    }
                })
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
    // SAFETY: the caller's parts 1 and 3, as `get_each` needs them.
    unsafe {
        get_each(
            c,
            "fmi2GetString",
            VarType::String,
            (vr, nvr),
            value,
            |i, rows, out| {
                i.string_buffer = rows
                    .iter()
                    .map(|r| to_c_string(&i.model.get_string(r.vr)))
                    .collect();
                for (slot, text) in out.iter_mut().zip(&i.string_buffer) {
                    *slot = text.as_ptr();
                }
            },
        )
    }
}

/// fmi2SetReal: every value must be finite, an input's within its declared range
/// ([`core::real_value`]).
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
    // SAFETY: the caller's parts 1 and 3, as `set_each` needs them.
    unsafe {
        set_each(
            c,
            "fmi2SetReal",
            VarType::Real,
            (vr, nvr),
            value,
            core::real_value,
            |m, r, v| m.set_real(r.vr, v),
        )
    }
}

/// fmi2SetInteger (Integer and Enumeration variables).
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
            |row, v| row.check_code(v),
            |m, r, v| m.set_integer(r.vr, v),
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
            |m, r, v| m.set_boolean(r.vr, v != 0),
        )
    }
}

/// fmi2SetString: every value must be a UTF-8 string that keeps the core's rule
/// ([`core::string_value`]).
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
    let readable = |row: &Variable, p: fmi2String| {
        // SAFETY: part 2 for each string of the input array `value`, read during this call.
        match unsafe { c_str(p) } {
            Some(text) => core::string_value(row, text),
            None => Err(format!("the value for {} is NULL or not UTF-8", row.name)),
        }
    };
    let write = |m: &mut dyn DynModel, r: &Variable, p: fmi2String| {
        // SAFETY: as in `readable`, which has accepted `p`, so the default is never used.
        m.set_string(r.vr, unsafe { c_str(p) }.unwrap_or_default())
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
