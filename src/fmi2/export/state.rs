//! FMU state: get, set, free, and the byte form (serialize, deserialize), each a call of the
//! core.

use super::*;

/// fmi2GetFMUstate.
///
/// # Safety
///
/// Parts 1, 4 and 5 of the contract hold for the arguments.
pub(crate) unsafe fn get_fmu_state(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
    // SAFETY: part 1 for `c`.
    unsafe {
        guarded(c, "fmi2GetFMUstate", allowed::GET_STATE, |instance| {
            // SAFETY: part 4 for the slot, part 5 for the state in it.
            unsafe { core::get_fmu_state(instance, out_value(state)) }
        })
    }
}

/// fmi2SetFMUstate.
///
/// # Safety
///
/// Parts 1 and 5 of the contract hold for the arguments.
pub(crate) unsafe fn set_fmu_state(c: fmi2Component, state: fmi2FMUstate) -> fmi2Status {
    // SAFETY: part 1 for `c`.
    unsafe {
        guarded(c, "fmi2SetFMUstate", allowed::SET_STATE, |instance| {
            // SAFETY: part 5 for `state`.
            core::set_fmu_state(instance, unsafe { ffi::snapshot(state) }.map(|s| &*s))
        })
    }
}

/// fmi2FreeFMUstate: frees the state in the slot and sets the slot to NULL.
///
/// # Safety
///
/// Parts 1, 4 and 5 of the contract hold for the arguments.
pub(crate) unsafe fn free_fmu_state(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
    // SAFETY: part 1 for `c`.
    unsafe {
        guarded(c, "fmi2FreeFMUstate", allowed::SET_STATE, |_| {
            // SAFETY: part 4 for the slot, part 5 for the state in it.
            unsafe { core::free_fmu_state(out_value(state)) }
        })
    }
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
    unsafe {
        guarded(c, "fmi2SerializedFMUstateSize", allowed::SET_STATE, |_| {
            // SAFETY: part 5 for `state`, part 4 for `size`.
            let (snapshot, size) = unsafe { (ffi::snapshot(state), out_value(size)) };
            core::serialized_size(snapshot.map(|s| &*s), size)
        })
    }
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
    unsafe {
        guarded(c, "fmi2SerializeFMUstate", allowed::SET_STATE, |_| {
            // SAFETY: part 5 for `state`, part 3 for the output array of `size` bytes.
            unsafe {
                core::serialize(
                    ffi::snapshot(state).map(|s| &*s),
                    serialized_state as *mut u8,
                    size,
                )
            }
        })
    }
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
    unsafe {
        guarded(
            c,
            "fmi2DeSerializeFMUstate",
            allowed::SET_STATE,
            |instance| {
                // SAFETY: part 3: `serialized_state` is an input array of `size` bytes.
                let bytes = unsafe { slice(serialized_state as *const u8, size) }?;
                // SAFETY: part 4 for the slot, part 5 for the state in it.
                unsafe { core::deserialize(instance, bytes, out_value(state)) }
            },
        )
    }
}
