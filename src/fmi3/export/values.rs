//! fmi3Get/Set for Float64, Int32, Boolean and String, with arrays, and the variable
//! dependencies. A value reference names an FMI 3.0 variable ([`crate::fmi3::table`]); an
//! array moves all its elements, row-major, and `nValues` must be the total count.

use super::{allowed, guarded, instance, state_name, Instance3};
use crate::fmi2::export::{c_str, error, out_value, slice, slice_mut, Failure};
use crate::fmi2::instance::{DynModel, State};
use crate::fmi2::logging::to_c_string;
use crate::fmi2::model::{VarType, Variability, Variable};
use crate::fmi3::table::{type_name, Causality3, Dependency3, Variable3};
use crate::fmi3::types::*;

/// The variables behind `vrs`, each checked to be of `var_type`, and their total value count.
fn lookup(
    instance: &Instance3,
    vrs: &[fmi3ValueReference],
    var_type: VarType,
) -> Result<(Vec<&'static Variable3>, usize), Failure> {
    let table: &'static crate::fmi3::table::Table3 = instance.table;
    let mut found = Vec::with_capacity(vrs.len());
    let mut count = 0usize;
    for &vr in vrs {
        let Some(v) = table.by_vr(vr) else {
            return error(format!("unknown value reference {vr}"));
        };
        if v.var_type != var_type {
            return error(format!(
                "value reference {vr} is the {} variable {:?}, not a {}",
                type_name(v.var_type),
                v.name,
                type_name(var_type)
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

/// Whether `v` may be set in the current state (FMI 3.0, §2.3): structural parameters only in
/// Configuration Mode, and nothing else there; fixed parameters until initialization ends;
/// inputs and tunable parameters also in Step Mode; never `time` or a computed variable.
fn check_settable(state: State, v: &Variable3) -> Result<(), Failure> {
    let refuse = |why: String| error(format!("variable {:?} cannot be set: {why}", v.name));
    match v.causality {
        Causality3::Independent => refuse("it is the independent variable".into()),
        Causality3::StructuralParameter if state == State::ConfigurationMode => Ok(()),
        Causality3::StructuralParameter => refuse(format!(
            "it is a structural parameter, set only in Configuration Mode (call \
             fmi3EnterConfigurationMode first), and the instance is in {}",
            state_name(state)
        )),
        _ if state == State::ConfigurationMode => refuse(format!(
            "in Configuration Mode only structural parameters are set, and it is a {}",
            v.causality.name()
        )),
        Causality3::Input => Ok(()),
        Causality3::Parameter => match v.variability {
            Variability::Fixed
                if !matches!(state, State::Instantiated | State::InitializationMode) =>
            {
                refuse("it is a fixed parameter and the instance is already initialized".into())
            }
            _ => Ok(()),
        },
        _ => refuse(format!(
            "it is a {}, not an input or a parameter",
            v.causality.name()
        )),
    }
}

/// Before a read: in Instantiated only start values exist; in Initialization Mode a read of a
/// computed variable brings the initial outputs up to date first (as in the FMI 2.0 layer).
fn prepare_read(instance: &mut Instance3, variables: &[&Variable3]) -> Result<(), Failure> {
    match instance.inner.state {
        State::Instantiated => {
            if let Some(v) = variables
                .iter()
                .find(|v| !v.has_start() && v.causality != Causality3::Independent)
            {
                return error(format!(
                    "{:?} has no start value and is computed in Initialization Mode; it cannot be \
                     read before fmi3EnterInitializationMode",
                    v.name
                ));
            }
            Ok(())
        }
        State::InitializationMode => {
            let computed = variables.iter().any(|v| {
                !matches!(
                    v.causality,
                    Causality3::Parameter
                        | Causality3::StructuralParameter
                        | Causality3::Input
                        | Causality3::Independent
                )
            });
            if computed {
                instance.inner.refresh_initial_outputs().map_err(|e| {
                    Failure::Error(format!("the initial outputs cannot be computed: {e}"))
                })?;
            }
            Ok(())
        }
        _ => Ok(()),
    }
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
    var_type: VarType,
    (vr, nvr): (*const fmi3ValueReference, usize),
    (values, n_values): (*mut T, usize),
    read: impl Fn(&dyn DynModel, f64, Option<&Variable>) -> T,
) -> fmi3Status {
    // SAFETY: part 1 for `c`.
    let instance = unsafe { instance(c) };
    guarded(instance, function, allowed::GET, |instance| {
        // SAFETY: part 3: `vr` is an input array of `nvr`, `values` an output array of
        // `n_values`.
        let (vrs, out) = unsafe { (slice(vr, nvr)?, slice_mut(values, n_values)?) };
        let (variables, count) = lookup(instance, vrs, var_type)?;
        check_count(n_values, count)?;
        prepare_read(instance, &variables)?;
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
        Ok(fmi3OK)
    })
}

/// The body of the setters: all checks and every value validated before anything is written.
///
/// # Safety
///
/// Parts 1 and 3 of the contract hold for `c` and the two arrays.
unsafe fn set_each<T: Copy>(
    c: fmi3Instance,
    function: &str,
    var_type: VarType,
    (vr, nvr): (*const fmi3ValueReference, usize),
    (values, n_values): (*const T, usize),
    validate: impl Fn(&str, T) -> Result<(), String>,
    write: impl Fn(&mut dyn DynModel, u32, T),
) -> fmi3Status {
    // SAFETY: part 1 for `c`.
    let instance = unsafe { instance(c) };
    guarded(instance, function, allowed::SET, |instance| {
        // SAFETY: part 3: both are input arrays of their lengths.
        let (vrs, values) = unsafe { (slice(vr, nvr)?, slice(values, n_values)?) };
        let (variables, count) = lookup(instance, vrs, var_type)?;
        check_count(n_values, count)?;
        let state = instance.inner.state;
        let rows: Vec<&Variable> = variables
            .iter()
            .map(|v| check_settable(state, v).map(|()| v.elements.iter().copied()))
            .collect::<Result<Vec<_>, _>>()?
            .into_iter()
            .flatten()
            .collect();
        for (row, &value) in rows.iter().zip(values) {
            validate(row.name, value).map_err(Failure::Error)?;
        }
        let model = instance.inner.model.as_mut();
        for (row, &value) in rows.iter().zip(values) {
            write(model, row.vr, value);
        }
        if !rows.is_empty() {
            instance.inner.initial_outputs_current = false;
        }
        Ok(fmi3OK)
    })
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
            VarType::Real,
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
            VarType::Integer,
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
            VarType::Boolean,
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
    let instance = unsafe { instance(c) };
    guarded(instance, "fmi3GetString", allowed::GET, |instance| {
        // SAFETY: part 3 for both arrays.
        let (vrs, out) = unsafe { (slice(vr, nvr)?, slice_mut(values, n_values)?) };
        let (variables, count) = lookup(instance, vrs, VarType::String)?;
        check_count(n_values, count)?;
        prepare_read(instance, &variables)?;
        let rows: Vec<u32> = variables
            .iter()
            .flat_map(|v| v.elements.iter().map(|r| r.vr))
            .collect();
        instance.inner.string_buffer = rows
            .iter()
            .map(|&r| to_c_string(&instance.inner.model.get_string(r)))
            .collect();
        for (slot, text) in out.iter_mut().zip(&instance.inner.string_buffer) {
            *slot = text.as_ptr();
        }
        Ok(fmi3OK)
    })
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
    let finite = |name: &str, v: f64| {
        if v.is_finite() {
            Ok(())
        } else {
            Err(format!("{name} = {v} is not a finite number"))
        }
    };
    // SAFETY: the caller's parts 1 and 3.
    unsafe {
        set_each(
            c,
            "fmi3SetFloat64",
            VarType::Real,
            (vr, nvr),
            (values, n_values),
            finite,
            |m, r, v| m.set_real(r, v),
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
            VarType::Integer,
            (vr, nvr),
            (values, n_values),
            |_, _| Ok(()),
            |m, r, v| m.set_integer(r, v),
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
            VarType::Boolean,
            (vr, nvr),
            (values, n_values),
            |_, _| Ok(()),
            |m, r, v| m.set_boolean(r, v != 0),
        )
    }
}

/// fmi3SetString: every value a UTF-8 string.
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
    let readable = |name: &str, p: fmi3String| {
        // SAFETY: part 2 for each string of the input array, read during this call.
        match unsafe { c_str(p) } {
            Some(_) => Ok(()),
            None => Err(format!("the value for {name} is NULL or not UTF-8")),
        }
    };
    let write = |m: &mut dyn DynModel, r: u32, p: fmi3String| {
        // SAFETY: as in `readable`, which has accepted `p`.
        m.set_string(r, unsafe { c_str(p) }.unwrap_or_default())
    };
    // SAFETY: the caller's parts 1 and 3.
    unsafe {
        set_each(
            c,
            "fmi3SetString",
            VarType::String,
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
    let instance = unsafe { instance(c) };
    guarded(
        instance,
        "fmi3GetNumberOfVariableDependencies",
        allowed::DEPENDENCIES,
        |instance| {
            // SAFETY: part 4 for the out-value.
            let Some(n) = (unsafe { out_value(n_dependencies) }) else {
                return error("nDependencies is NULL");
            };
            *n = dependencies_of(instance, vr)?.len();
            Ok(fmi3OK)
        },
    )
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
    let instance = unsafe { instance(c) };
    guarded(
        instance,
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
            Ok(fmi3OK)
        },
    )
}
