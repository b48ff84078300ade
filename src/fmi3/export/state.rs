//! The FMU state: get, set, free, and its bytes, through the FMI 2.0 layer's
//! [`Snapshot`](crate::fmi2::instance::Snapshot) (same layout, same checks).

use std::ptr;

use super::{allowed, guarded, instance};
use crate::fmi2::export::{error, out_value, slice, slice_mut, snapshot, store_snapshot, Failure};
use crate::fmi2::instance::Snapshot;
use crate::fmi3::types::*;

/// fmi3GetFMUState.
///
/// # Safety
///
/// Parts 1, 4 and 5 of the contract hold for the arguments.
pub unsafe fn get_fmu_state(c: fmi3Instance, state: *mut fmi3FMUState) -> fmi3Status {
    // SAFETY: part 1 for `c`.
    let instance = unsafe { instance(c) };
    guarded(
        instance,
        "fmi3GetFMUState",
        allowed::GET_STATE,
        |instance| {
            // SAFETY: part 4 for the slot.
            let Some(slot) = (unsafe { out_value(state) }) else {
                return error("FMUState is NULL");
            };
            // SAFETY: part 5 for the state in the slot.
            unsafe { store_snapshot(slot, Snapshot::of(&instance.inner)) };
            Ok(fmi3OK)
        },
    )
}

/// fmi3SetFMUState.
///
/// # Safety
///
/// Parts 1 and 5 of the contract hold for the arguments.
pub unsafe fn set_fmu_state(c: fmi3Instance, state: fmi3FMUState) -> fmi3Status {
    // SAFETY: part 1 for `c`.
    let instance = unsafe { instance(c) };
    guarded(
        instance,
        "fmi3SetFMUState",
        allowed::SET_STATE,
        |instance| {
            // SAFETY: part 5 for `state`.
            let Some(snapshot) = (unsafe { snapshot(state) }) else {
                return error("FMUState is NULL");
            };
            snapshot
                .restore(&mut instance.inner)
                .map_err(Failure::Error)?;
            Ok(fmi3OK)
        },
    )
}

/// fmi3FreeFMUState: frees the state in the slot and sets the slot to NULL.
///
/// # Safety
///
/// Parts 1, 4 and 5 of the contract hold for the arguments.
pub unsafe fn free_fmu_state(c: fmi3Instance, state: *mut fmi3FMUState) -> fmi3Status {
    // SAFETY: part 1 for `c`.
    let instance = unsafe { instance(c) };
    guarded(instance, "fmi3FreeFMUState", allowed::SET_STATE, |_| {
        // SAFETY: part 4 for the slot.
        let Some(slot) = (unsafe { out_value(state) }) else {
            return error("FMUState is NULL");
        };
        if !slot.is_null() {
            // SAFETY: part 5: a `Box<Snapshot>` leaked by `store_snapshot`, not yet freed; the
            // slot is cleared at once.
            drop(unsafe { Box::from_raw(*slot as *mut Snapshot) });
            *slot = ptr::null_mut();
        }
        Ok(fmi3OK)
    })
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
    let instance = unsafe { instance(c) };
    guarded(
        instance,
        "fmi3SerializedFMUStateSize",
        allowed::SET_STATE,
        |_| {
            // SAFETY: part 5 for `state`, part 4 for `size`.
            let (Some(snapshot), Some(size)) = (unsafe { (snapshot(state), out_value(size)) })
            else {
                return error("FMUState or size is NULL");
            };
            *size = snapshot.to_bytes().map_err(Failure::Error)?.len();
            Ok(fmi3OK)
        },
    )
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
    let instance = unsafe { instance(c) };
    guarded(
        instance,
        "fmi3SerializeFMUState",
        allowed::SET_STATE,
        |_| {
            // SAFETY: part 5 for `state`.
            let Some(snapshot) = (unsafe { snapshot(state) }) else {
                return error("FMUState is NULL");
            };
            let bytes = snapshot.to_bytes().map_err(Failure::Error)?;
            if size < bytes.len() {
                return error(format!(
                    "the buffer has {size} bytes, the state needs {}",
                    bytes.len()
                ));
            }
            // SAFETY: part 3: an output array of `size` ≥ `bytes.len()` bytes.
            let out = unsafe { slice_mut(serialized_state, bytes.len()) }?;
            out.copy_from_slice(&bytes);
            Ok(fmi3OK)
        },
    )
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
    let instance = unsafe { instance(c) };
    guarded(
        instance,
        "fmi3DeserializeFMUState",
        allowed::SET_STATE,
        |instance| {
            // SAFETY: part 4 for the slot.
            let Some(slot) = (unsafe { out_value(state) }) else {
                return error("FMUState is NULL");
            };
            // SAFETY: part 3: an input array of `size` bytes.
            let bytes = unsafe { slice(serialized_state, size) }?;
            let snapshot =
                Snapshot::from_bytes(bytes, instance.inner.entry).map_err(Failure::Error)?;
            // SAFETY: part 5 for the state in the slot.
            unsafe { store_snapshot(slot, snapshot) };
            Ok(fmi3OK)
        },
    )
}
