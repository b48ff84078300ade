//! The FMU state: get, set, free, and its bytes, each a call of the core (the same snapshot and
//! byte layout as FMI 2.0's).

use super::{allowed, guarded};
use crate::fmi::cosimulation as core;
use crate::fmi::ffi::{self, out_value, slice};
use crate::fmi3::types::*;

/// fmi3GetFMUState.
///
/// # Safety
///
/// Parts 1, 4 and 5 of the contract hold for the arguments.
pub unsafe fn get_fmu_state(c: fmi3Instance, state: *mut fmi3FMUState) -> fmi3Status {
    // SAFETY: part 1 for `c`.
    unsafe {
        guarded(c, "fmi3GetFMUState", allowed::GET_STATE, |instance| {
            // SAFETY: part 4 for the slot, part 5 for the state in it.
            unsafe { core::get_fmu_state(&mut instance.inner, out_value(state)) }
        })
    }
}

/// fmi3SetFMUState.
///
/// # Safety
///
/// Parts 1 and 5 of the contract hold for the arguments.
pub unsafe fn set_fmu_state(c: fmi3Instance, state: fmi3FMUState) -> fmi3Status {
    // SAFETY: part 1 for `c`.
    unsafe {
        guarded(c, "fmi3SetFMUState", allowed::SET_STATE, |instance| {
            // SAFETY: part 5 for `state`.
            core::set_fmu_state(
                &mut instance.inner,
                unsafe { ffi::snapshot(state) }.map(|s| &*s),
            )
        })
    }
}

/// fmi3FreeFMUState: frees the state in the slot and sets the slot to NULL.
///
/// # Safety
///
/// Parts 1, 4 and 5 of the contract hold for the arguments.
pub unsafe fn free_fmu_state(c: fmi3Instance, state: *mut fmi3FMUState) -> fmi3Status {
    // SAFETY: part 1 for `c`.
    unsafe {
        guarded(c, "fmi3FreeFMUState", allowed::SET_STATE, |_| {
            // SAFETY: part 4 for the slot, part 5 for the state in it.
            unsafe { core::free_fmu_state(out_value(state)) }
        })
    }
}

/// fmi3SerializedFMUStateSize.
///
/// # Safety
///
/// Parts 1, 4 and 5 of the contract hold for the arguments.
pub unsafe fn serialized_fmu_state_size(
    c: fmi3Instance,
    state: fmi3FMUState,
    size: *mut usize,
) -> fmi3Status {
    // SAFETY: part 1 for `c`.
    unsafe {
        guarded(c, "fmi3SerializedFMUStateSize", allowed::SET_STATE, |_| {
            // SAFETY: part 5 for `state`, part 4 for `size`.
            let (snapshot, size) = unsafe { (ffi::snapshot(state), out_value(size)) };
            core::serialized_size(snapshot.map(|s| &*s), size)
        })
    }
}

/// fmi3SerializeFMUState.
///
/// # Safety
///
/// Parts 1, 3 and 5 of the contract hold for the arguments.
pub unsafe fn serialize_fmu_state(
    c: fmi3Instance,
    state: fmi3FMUState,
    serialized_state: *mut fmi3Byte,
    size: usize,
) -> fmi3Status {
    // SAFETY: part 1 for `c`.
    unsafe {
        guarded(c, "fmi3SerializeFMUState", allowed::SET_STATE, |_| {
            // SAFETY: part 5 for `state`, part 3 for the output array of `size` bytes.
            unsafe { core::serialize(ffi::snapshot(state).map(|s| &*s), serialized_state, size) }
        })
    }
}

/// fmi3DeserializeFMUState: the bytes are checked (marker, checksum, model, bounds) before a
/// state is made.
///
/// # Safety
///
/// Parts 1, 3, 4 and 5 of the contract hold for the arguments.
pub unsafe fn deserialize_fmu_state(
    c: fmi3Instance,
    serialized_state: *const fmi3Byte,
    size: usize,
    state: *mut fmi3FMUState,
) -> fmi3Status {
    // SAFETY: part 1 for `c`.
    unsafe {
        guarded(
            c,
            "fmi3DeserializeFMUState",
            allowed::SET_STATE,
            |instance| {
                // SAFETY: part 3: an input array of `size` bytes.
                let bytes = unsafe { slice(serialized_state, size) }?;
                // SAFETY: part 4 for the slot, part 5 for the state in it.
                unsafe { core::deserialize(&instance.inner, bytes, out_value(state)) }
            },
        )
    }
}
