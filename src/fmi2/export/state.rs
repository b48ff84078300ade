//! FMU state: get, set, free, and the byte form (serialize, deserialize).

use super::*;

// ---------------------------------------------------------------------------------------------
// FMU state
// ---------------------------------------------------------------------------------------------

/// fmi2GetFMUstate.
///
/// # Safety
///
/// Parts 1, 4 and 5 of the contract hold for the arguments.
pub(crate) unsafe fn get_fmu_state(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
    // SAFETY: part 1 for `c`.
    let instance = unsafe { instance(c) };
    guarded(
        instance,
        "fmi2GetFMUstate",
        allowed::GET_STATE,
        |instance| {
            // SAFETY: part 4 for the slot.
            let Some(slot) = (unsafe { out_value(state) }) else {
                return error("FMUstate is NULL");
            };
            // SAFETY: part 5 for the state in the slot.
            unsafe { store_snapshot(slot, Snapshot::of(instance)) };
            Ok(fmi2OK)
        },
    )
}

/// fmi2SetFMUstate.
///
/// # Safety
///
/// Parts 1 and 5 of the contract hold for the arguments.
pub(crate) unsafe fn set_fmu_state(c: fmi2Component, state: fmi2FMUstate) -> fmi2Status {
    // SAFETY: part 1 for `c`.
    let instance = unsafe { instance(c) };
    guarded(
        instance,
        "fmi2SetFMUstate",
        allowed::SET_STATE,
        |instance| {
            // SAFETY: part 5 for `state`.
            let Some(snapshot) = (unsafe { snapshot(state) }) else {
                return error("FMUstate is NULL");
            };
            snapshot.restore(instance).map_err(Failure::Error)?;
            Ok(fmi2OK)
        },
    )
}

/// fmi2FreeFMUstate: frees the state in the slot and sets the slot to NULL.
///
/// # Safety
///
/// Parts 1, 4 and 5 of the contract hold for the arguments.
pub(crate) unsafe fn free_fmu_state(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
    // SAFETY: part 1 for `c`.
    let instance = unsafe { instance(c) };
    guarded(
        instance,
        "fmi2FreeFMUstate",
        allowed::SET_STATE,
        |_instance| {
            // SAFETY: part 4 for the slot.
            let Some(slot) = (unsafe { out_value(state) }) else {
                return error("FMUstate is NULL");
            };
            if !slot.is_null() {
                // SAFETY: part 5: the state is a `Box<Snapshot>` leaked by `store_snapshot` and
                // not freed; the slot is cleared at once, so this library never frees it twice.
                drop(unsafe { Box::from_raw(*slot as *mut Snapshot) });
                *slot = ptr::null_mut();
            }
            Ok(fmi2OK)
        },
    )
}

/// fmi2SerializedFMUstateSize.
///
/// # Safety
///
/// Parts 1, 4 and 5 of the contract hold for the arguments.
pub(crate) unsafe fn serialized_fmu_state_size(
    c: fmi2Component,
    state: fmi2FMUstate,
    size: *mut usize,
) -> fmi2Status {
    // SAFETY: part 1 for `c`.
    let instance = unsafe { instance(c) };
    guarded(
        instance,
        "fmi2SerializedFMUstateSize",
        allowed::SET_STATE,
        |_instance| {
            // SAFETY: part 5 for `state`.
            let Some(snapshot) = (unsafe { snapshot(state) }) else {
                return error("FMUstate is NULL");
            };
            // SAFETY: part 4 for `size`.
            let Some(size) = (unsafe { out_value(size) }) else {
                return error("size is NULL");
            };
            *size = snapshot.to_bytes().map_err(Failure::Error)?.len();
            Ok(fmi2OK)
        },
    )
}

/// fmi2SerializeFMUstate.
///
/// # Safety
///
/// Parts 1, 3 and 5 of the contract hold for the arguments.
pub(crate) unsafe fn serialize_fmu_state(
    c: fmi2Component,
    state: fmi2FMUstate,
    serialized_state: *mut fmi2Byte,
    size: usize,
) -> fmi2Status {
    // SAFETY: part 1 for `c`.
    let instance = unsafe { instance(c) };
    guarded(
        instance,
        "fmi2SerializeFMUstate",
        allowed::SET_STATE,
        |_instance| {
            // SAFETY: part 5 for `state`.
            let Some(snapshot) = (unsafe { snapshot(state) }) else {
                return error("FMUstate is NULL");
            };
            let bytes = snapshot.to_bytes().map_err(Failure::Error)?;
            if size < bytes.len() {
                return error(format!(
                    "the buffer has {size} bytes, the state needs {}",
                    bytes.len()
                ));
            }
            // SAFETY: part 3: `serialized_state` is an output array of `size` ≥ `bytes.len()`
            // bytes.
            let out = unsafe { slice_mut(serialized_state as *mut u8, bytes.len()) }?;
            out.copy_from_slice(&bytes);
            Ok(fmi2OK)
        },
    )
}

/// fmi2DeSerializeFMUstate.
///
/// # Safety
///
/// Parts 1, 3, 4 and 5 of the contract hold for the arguments.
pub(crate) unsafe fn de_serialize_fmu_state(
    c: fmi2Component,
    serialized_state: *const fmi2Byte,
    size: usize,
    state: *mut fmi2FMUstate,
) -> fmi2Status {
    // SAFETY: part 1 for `c`.
    let instance = unsafe { instance(c) };
    guarded(
        instance,
        "fmi2DeSerializeFMUstate",
        allowed::SET_STATE,
        |instance| {
            // SAFETY: part 4 for the slot.
            let Some(slot) = (unsafe { out_value(state) }) else {
                return error("FMUstate is NULL");
            };
            // SAFETY: part 3: `serialized_state` is an input array of `size` bytes.
            let bytes = unsafe { slice(serialized_state as *const u8, size) }?;
            let snapshot = Snapshot::from_bytes(bytes, instance.entry).map_err(Failure::Error)?;
            // SAFETY: part 5 for the state in the slot.
            unsafe { store_snapshot(slot, snapshot) };
            Ok(fmi2OK)
        },
    )
}
