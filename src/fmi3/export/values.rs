//! fmi3Get/Set for Float64, Int32, Boolean and String, with arrays, and the variable
//! dependencies. A value reference names an FMI 3.0 variable ([`crate::fmi3::table`]); an
//! array moves all its elements, row-major, and `nValues` must be the total count. The rules of
//! get and set are the core's ([`crate::fmi::cosimulation`]).

use super::{allowed, guarded, Instance3};
use crate::fmi::cosimulation as core;
use crate::fmi::ffi::{c_str, error, out_value, slice, slice_mut, Failure};
use crate::fmi::instance::{DynModel, State};
use crate::fmi::logging::to_c_string;
use crate::fmi::model::{VarType, Variable};
use crate::fmi::Status;
use crate::fmi3::table::{type_name, Causality3, Dependency3, Variable3};
use crate::fmi3::types::*;

/// The FMI 3.0 type a get or set function moves: a base type, and whether it is the Int64 of
/// an Enumeration (FMI 3.0 reads and sets Enumerations as fmi3Int64).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Access(VarType, bool);

const FLOAT64: Access = Access(VarType::Real, false);
const INT32: Access = Access(VarType::Integer, false);
const ENUMERATION: Access = Access(VarType::Integer, true);
const BOOLEAN: Access = Access(VarType::Boolean, false);
const STRING: Access = Access(VarType::String, false);

impl Access {
    fn name(self) -> &'static str {
        if self.1 {
            "Enumeration (Int64)"
        } else {
            type_name(self.0)
        }
    }
}

/// The variables behind `vrs`, each checked to be of `access`'s type, and their total value
/// count.
fn lookup(
    instance: &Instance3,
    vrs: &[fmi3ValueReference],
    access: Access,
) -> Result<(Vec<&'static Variable3>, usize), Failure> {
    let table: &'static crate::fmi3::table::Table3 = instance.table;
    let mut found = Vec::with_capacity(vrs.len());
    let mut count = 0usize;
    for &vr in vrs {
        let Some(v) = table.by_vr(vr) else {
            return error(format!("unknown value reference {vr}"));
        };
        let found_access = Access(v.var_type, v.enumeration.is_some());
        if found_access != access {
            return error(format!(
                "value reference {vr} is the {} variable {:?}, not a {}",
                found_access.name(),
                v.name,
                access.name()
            ));
        }
        count += v.value_count();
        found.push(v);
    }
    Ok((found, count))
}

fn check_count(n_values: usize, count: usize) -> Result<(), Failure> {
    if n_values != count {
        return error(format!(
            "nValues is {n_values}, but the value references hold {count} values (an array \
             counts all its elements)"
        ));
    }
    Ok(())
}

/// The body of the getters.
///
/// # Safety
///
/// Parts 1 and 3 of the contract hold for `c` and the two arrays.
#[allow(clippy::too_many_arguments)]
unsafe fn get_each<T>(
    c: fmi3Instance,
    function: &str,
    access: Access,
    (vr, nvr): (*const fmi3ValueReference, usize),
    (values, n_values): (*mut T, usize),
    read: impl Fn(&dyn DynModel, f64, Option<&Variable>) -> T,
) -> fmi3Status {
    // SAFETY: part 1 for `c`.
    unsafe {
        guarded(c, function, allowed::GET, |instance| {
            // SAFETY: part 3: `vr` is an input array of `nvr`, `values` an output array of
            // `n_values`.
            let (vrs, out) = unsafe { (slice(vr, nvr)?, slice_mut(values, n_values)?) };
            let (variables, count) = lookup(instance, vrs, access)?;
            check_count(n_values, count)?;
            core::prepare_read(
                &mut instance.inner,
                variables.iter().flat_map(|v| v.elements.iter().copied()),
            )?;
            let model = instance.inner.model.as_ref();
            let time = instance.inner.time;
            let mut slots = out.iter_mut();
            for v in variables {
                if v.elements.is_empty() {
                    if let Some(slot) = slots.next() {
                        *slot = read(model, time, None);
                    }
                }
                for row in &v.elements {
                    if let Some(slot) = slots.next() {
                        *slot = read(model, time, Some(row));
                    }
                }
            }
            Ok(Status::Ok)
        })
    }
}

/// The body of the setters ([`core::set_rows`] on the arrays' elements).
///
/// # Safety
///
/// Parts 1 and 3 of the contract hold for `c` and the two arrays.
unsafe fn set_each<T: Copy>(
    c: fmi3Instance,
    function: &str,
    access: Access,
    (vr, nvr): (*const fmi3ValueReference, usize),
    (values, n_values): (*const T, usize),
    validate: impl Fn(&Variable, T) -> Result<(), String>,
    write: impl Fn(&mut dyn DynModel, &Variable, T),
) -> fmi3Status {
    // SAFETY: part 1 for `c`.
    unsafe {
        guarded(c, function, allowed::SET, |instance| {
            // SAFETY: part 3: both are input arrays of their lengths.
            let (vrs, values) = unsafe { (slice(vr, nvr)?, slice(values, n_values)?) };
            let (variables, count) = lookup(instance, vrs, access)?;
            check_count(n_values, count)?;
            if let Some(v) = variables
                .iter()
                .find(|v| v.causality == Causality3::Independent)
            {
                return error(format!(
                    "variable {:?} cannot be set: it is the independent variable",
                    v.name
                ));
            }
            let rows: Vec<&Variable> = variables
                .iter()
                .flat_map(|v| v.elements.iter().copied())
                .collect();
            core::set_rows(&mut instance.inner, &rows, values, validate, write)
        })
    }
}

/// fmi3GetFloat64 (also `time`, value reference 0).
///
/// # Safety
///
/// Parts 1 and 3 of the contract hold for the arguments.
pub unsafe fn get_float64(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    nvr: usize,
    values: *mut fmi3Float64,
    n_values: usize,
) -> fmi3Status {
    // SAFETY: the caller's parts 1 and 3.
    unsafe {
        get_each(
            c,
            "fmi3GetFloat64",
            FLOAT64,
            (vr, nvr),
            (values, n_values),
            |m, t, row| row.map_or(t, |r| m.get_real(r.vr)),
        )
    }
}

/// fmi3GetInt32.
///
/// # Safety
///
/// Parts 1 and 3 of the contract hold for the arguments.
pub unsafe fn get_int32(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    nvr: usize,
    values: *mut fmi3Int32,
    n_values: usize,
) -> fmi3Status {
    // SAFETY: the caller's parts 1 and 3.
    unsafe {
        get_each(
            c,
            "fmi3GetInt32",
            INT32,
            (vr, nvr),
            (values, n_values),
            |m, _, row| row.map_or(0, |r| m.get_integer(r.vr)),
        )
    }
}

/// fmi3GetBoolean.
///
/// # Safety
///
/// Parts 1 and 3 of the contract hold for the arguments.
pub unsafe fn get_boolean(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    nvr: usize,
    values: *mut fmi3Boolean,
    n_values: usize,
) -> fmi3Status {
    // SAFETY: the caller's parts 1 and 3.
    unsafe {
        get_each(
            c,
            "fmi3GetBoolean",
            BOOLEAN,
            (vr, nvr),
            (values, n_values),
            |m, _, row| u8::from(row.is_some_and(|r| m.get_boolean(r.vr))),
        )
    }
}

/// fmi3GetString: the strings stay valid until the next fmi3GetString on this instance.
///
/// # Safety
///
/// Parts 1 and 3 of the contract hold for the arguments.
pub unsafe fn get_string(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    nvr: usize,
    values: *mut fmi3String,
    n_values: usize,
) -> fmi3Status {
    // SAFETY: part 1 for `c`.
    unsafe {
        guarded(c, "fmi3GetString", allowed::GET, |instance| {
            // SAFETY: part 3 for both arrays.
            let (vrs, out) = unsafe { (slice(vr, nvr)?, slice_mut(values, n_values)?) };
            let (variables, count) = lookup(instance, vrs, STRING)?;
            check_count(n_values, count)?;
            let rows: Vec<&Variable> = variables
                .iter()
                .flat_map(|v| v.elements.iter().copied())
                .collect();
            core::prepare_read(&mut instance.inner, rows.iter().copied())?;
            let inner = &mut instance.inner;
            inner.string_buffer = rows
                .iter()
                .map(|r| to_c_string(&inner.model.get_string(r.vr)))
                .collect();
            for (slot, text) in out.iter_mut().zip(&inner.string_buffer) {
                *slot = text.as_ptr();
            }
            Ok(Status::Ok)
        })
    }
}

/// fmi3SetFloat64: every value finite.
///
/// # Safety
///
/// Parts 1 and 3 of the contract hold for the arguments.
pub unsafe fn set_float64(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    nvr: usize,
    values: *const fmi3Float64,
    n_values: usize,
) -> fmi3Status {
    // SAFETY: the caller's parts 1 and 3.
    unsafe {
        set_each(
            c,
            "fmi3SetFloat64",
            FLOAT64,
            (vr, nvr),
            (values, n_values),
            core::real_value,
            |m, r, v| m.set_real(r.vr, v),
        )
    }
}

/// fmi3SetInt32.
///
/// # Safety
///
/// Parts 1 and 3 of the contract hold for the arguments.
pub unsafe fn set_int32(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    nvr: usize,
    values: *const fmi3Int32,
    n_values: usize,
) -> fmi3Status {
    // SAFETY: the caller's parts 1 and 3.
    unsafe {
        set_each(
            c,
            "fmi3SetInt32",
            INT32,
            (vr, nvr),
            (values, n_values),
            |row: &Variable, v| row.check_code(v),
            |m, r, v| m.set_integer(r.vr, v),
        )
    }
}

/// fmi3GetInt64: the Enumeration variables (their codes; FMI 3.0 moves an Enumeration as an
/// Int64). lario has no Int64 variables of its own.
///
/// # Safety
///
/// Parts 1 and 3 of the contract hold for the arguments.
pub unsafe fn get_int64(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    nvr: usize,
    values: *mut fmi3Int64,
    n_values: usize,
) -> fmi3Status {
    // SAFETY: the caller's parts 1 and 3.
    unsafe {
        get_each(
            c,
            "fmi3GetInt64",
            ENUMERATION,
            (vr, nvr),
            (values, n_values),
            |m, _, row| row.map_or(0, |r| i64::from(m.get_integer(r.vr))),
        )
    }
}

/// fmi3SetInt64: the Enumeration variables, each value one of its items' codes.
///
/// # Safety
///
/// Parts 1 and 3 of the contract hold for the arguments.
pub unsafe fn set_int64(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    nvr: usize,
    values: *const fmi3Int64,
    n_values: usize,
) -> fmi3Status {
    let item = |row: &Variable, v: i64| match i32::try_from(v) {
        Ok(code) => row.check_code(code),
        Err(_) => Err(format!(
            "{} = {v} is not an item of its Enumeration",
            row.name
        )),
    };
    // SAFETY: the caller's parts 1 and 3.
    unsafe {
        set_each(
            c,
            "fmi3SetInt64",
            ENUMERATION,
            (vr, nvr),
            (values, n_values),
            item,
            // `item` has accepted the value, so it fits an i32.
            |m, r, v| m.set_integer(r.vr, v as i32),
        )
    }
}

/// fmi3SetBoolean: nonzero is true.
///
/// # Safety
///
/// Parts 1 and 3 of the contract hold for the arguments.
pub unsafe fn set_boolean(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    nvr: usize,
    values: *const fmi3Boolean,
    n_values: usize,
) -> fmi3Status {
    // SAFETY: the caller's parts 1 and 3.
    unsafe {
        set_each(
            c,
            "fmi3SetBoolean",
            BOOLEAN,
            (vr, nvr),
            (values, n_values),
            |_: &Variable, _| Ok(()),
            |m, r, v| m.set_boolean(r.vr, v != 0),
        )
    }
}

/// fmi3SetString: every value a UTF-8 string that keeps the core's rule
/// ([`core::string_value`]).
///
/// # Safety
///
/// Parts 1, 2 and 3 of the contract hold for the arguments.
pub unsafe fn set_string(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    nvr: usize,
    values: *const fmi3String,
    n_values: usize,
) -> fmi3Status {
    let readable = |row: &Variable, p: fmi3String| {
        // SAFETY: part 2 for each string of the input array, read during this call.
        match unsafe { c_str(p) } {
            Some(text) => core::string_value(row, text),
            None => Err(format!("the value for {} is NULL or not UTF-8", row.name)),
        }
    };
    let write = |m: &mut dyn DynModel, r: &Variable, p: fmi3String| {
        // SAFETY: as in `readable`, which has accepted `p`.
        m.set_string(r.vr, unsafe { c_str(p) }.unwrap_or_default())
    };
    // SAFETY: the caller's parts 1 and 3.
    unsafe {
        set_each(
            c,
            "fmi3SetString",
            STRING,
            (vr, nvr),
            (values, n_values),
            readable,
            write,
        )
    }
}

/// The dependencies of the unknown `vr` in the current state: in Instantiated and
/// Initialization Mode those of its InitialUnknown element, afterwards those of its Output
/// element (direct feedthrough at a communication point), as modelDescription.xml declares.
fn dependencies_of(
    instance: &Instance3,
    vr: fmi3ValueReference,
) -> Result<Vec<Dependency3>, Failure> {
    let Some(v) = instance.table.by_vr(vr) else {
        return error(format!("unknown value reference {vr}"));
    };
    if !matches!(
        v.causality,
        Causality3::Output | Causality3::CalculatedParameter
    ) {
        return error(format!(
            "{:?} is a {}, not an unknown of ModelStructure (an output or a calculated \
             parameter), so it has no dependencies",
            v.name,
            v.causality.name()
        ));
    }
    let initial = matches!(
        instance.inner.state,
        State::Instantiated | State::InitializationMode
    );
    let declared = (instance.inner.entry.dependencies)();
    Ok(instance
        .table
        .declared_dependencies(&declared, v, initial)
        .unwrap_or_else(|| instance.table.all_knowns(initial)))
}

/// fmi3GetNumberOfVariableDependencies.
///
/// # Safety
///
/// Parts 1 and 4 of the contract hold for the arguments.
pub unsafe fn get_number_of_variable_dependencies(
    c: fmi3Instance,
    vr: fmi3ValueReference,
    n_dependencies: *mut usize,
) -> fmi3Status {
    // SAFETY: part 1 for `c`.
    unsafe {
        guarded(
            c,
            "fmi3GetNumberOfVariableDependencies",
            allowed::DEPENDENCIES,
            |instance| {
                // SAFETY: part 4 for the out-value.
                let Some(n) = (unsafe { out_value(n_dependencies) }) else {
                    return error("nDependencies is NULL");
                };
                *n = dependencies_of(instance, vr)?.len();
                Ok(Status::Ok)
            },
        )
    }
}

/// fmi3GetVariableDependencies: `nDependencies` must be what
/// fmi3GetNumberOfVariableDependencies gave. Every kind is `fmi3Dependent` (lario declares no
/// finer `dependenciesKind`).
///
/// # Safety
///
/// Parts 1 and 3 of the contract hold for the arguments.
pub unsafe fn get_variable_dependencies(
    c: fmi3Instance,
    dependent: fmi3ValueReference,
    element_indices_of_dependent: *mut usize,
    independents: *mut fmi3ValueReference,
    element_indices_of_independents: *mut usize,
    dependency_kinds: *mut fmi3DependencyKind,
    n_dependencies: usize,
) -> fmi3Status {
    // SAFETY: part 1 for `c`.
    unsafe {
        guarded(
            c,
            "fmi3GetVariableDependencies",
            allowed::DEPENDENCIES,
            |instance| {
                let list = dependencies_of(instance, dependent)?;
                if n_dependencies != list.len() {
                    return error(format!(
                    "nDependencies is {n_dependencies}, but value reference {dependent} has {} \
                 dependencies (fmi3GetNumberOfVariableDependencies)",
                    list.len()
                ));
                }
                // SAFETY: part 3: four output arrays of `n_dependencies`.
                let (dep_elements, vrs, elements, kinds) = unsafe {
                    (
                        slice_mut(element_indices_of_dependent, n_dependencies)?,
                        slice_mut(independents, n_dependencies)?,
                        slice_mut(element_indices_of_independents, n_dependencies)?,
                        slice_mut(dependency_kinds, n_dependencies)?,
                    )
                };
                for (i, d) in list.iter().enumerate() {
                    dep_elements[i] = 0;
                    vrs[i] = d.vr;
                    elements[i] = d.element;
                    kinds[i] = fmi3Dependent;
                }
                Ok(Status::Ok)
            },
        )
    }
}
