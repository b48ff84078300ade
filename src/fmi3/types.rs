//! The C types of the FMI 3.0 standard (`fmi3PlatformTypes.h`, `fmi3FunctionTypes.h`) that
//! lario's FMI 3.0 layer uses, declared once by hand. `fmi3Boolean` is C `bool`, taken as a
//! byte so that any value an importer passes is defined (nonzero is true).

#![allow(non_camel_case_types, non_upper_case_globals)]

use std::ffi::{c_char, c_void};

/// `fmi3Instance`.
pub type fmi3Instance = *mut c_void;
/// `fmi3InstanceEnvironment`.
pub type fmi3InstanceEnvironment = *mut c_void;
/// `fmi3FMUState`.
pub type fmi3FMUState = *mut c_void;
/// `fmi3ValueReference`.
pub type fmi3ValueReference = u32;
/// `fmi3Float32`.
pub type fmi3Float32 = f32;
/// `fmi3Float64`.
pub type fmi3Float64 = f64;
/// `fmi3Int8`.
pub type fmi3Int8 = i8;
/// `fmi3UInt8`.
pub type fmi3UInt8 = u8;
/// `fmi3Int16`.
pub type fmi3Int16 = i16;
/// `fmi3UInt16`.
pub type fmi3UInt16 = u16;
/// `fmi3Int32`.
pub type fmi3Int32 = i32;
/// `fmi3UInt32`.
pub type fmi3UInt32 = u32;
/// `fmi3Int64`.
pub type fmi3Int64 = i64;
/// `fmi3UInt64`.
pub type fmi3UInt64 = u64;
/// `fmi3Boolean` (C `bool`), as a byte.
pub type fmi3Boolean = u8;
/// `fmi3Char`.
pub type fmi3Char = c_char;
/// `fmi3String`.
pub type fmi3String = *const fmi3Char;
/// `fmi3Byte`.
pub type fmi3Byte = u8;
/// `fmi3Binary`.
pub type fmi3Binary = *const fmi3Byte;
/// `fmi3Clock` (C `bool`), as a byte.
pub type fmi3Clock = u8;

/// `fmi3True`.
pub const fmi3True: fmi3Boolean = 1;
/// `fmi3False`.
pub const fmi3False: fmi3Boolean = 0;

/// `fmi3Status` (enum).
pub type fmi3Status = i32;
/// `fmi3OK`.
pub const fmi3OK: fmi3Status = 0;
/// `fmi3Warning`.
pub const fmi3Warning: fmi3Status = 1;
/// `fmi3Discard`.
pub const fmi3Discard: fmi3Status = 2;
/// `fmi3Error`.
pub const fmi3Error: fmi3Status = 3;
/// `fmi3Fatal`.
pub const fmi3Fatal: fmi3Status = 4;

/// `fmi3DependencyKind` (enum).
pub type fmi3DependencyKind = i32;
/// `fmi3Independent`.
pub const fmi3Independent: fmi3DependencyKind = 0;
/// `fmi3Constant`.
pub const fmi3Constant: fmi3DependencyKind = 1;
/// `fmi3Fixed`.
pub const fmi3Fixed: fmi3DependencyKind = 2;
/// `fmi3Tunable`.
pub const fmi3Tunable: fmi3DependencyKind = 3;
/// `fmi3Discrete`.
pub const fmi3Discrete: fmi3DependencyKind = 4;
/// `fmi3Dependent`.
pub const fmi3Dependent: fmi3DependencyKind = 5;

/// `fmi3IntervalQualifier` (enum).
pub type fmi3IntervalQualifier = i32;

/// `fmi3LogMessageCallback`.
pub type fmi3LogMessageCallback = crate::fmi::logging::Fmi3LogMessageCallback;
/// `fmi3IntermediateUpdateCallback`: never called (providesIntermediateUpdate="false").
pub type fmi3IntermediateUpdateCallback = Option<
    unsafe extern "C" fn(
        fmi3InstanceEnvironment,
        fmi3Float64,
        fmi3Boolean,
        fmi3Boolean,
        fmi3Boolean,
        fmi3Boolean,
        *mut fmi3Boolean,
        *mut fmi3Float64,
    ),
>;
/// `fmi3ClockUpdateCallback`: never called.
pub type fmi3ClockUpdateCallback = Option<unsafe extern "C" fn(fmi3InstanceEnvironment)>;
/// `fmi3LockPreemptionCallback`: never called.
pub type fmi3LockPreemptionCallback = Option<unsafe extern "C" fn()>;
/// `fmi3UnlockPreemptionCallback`: never called.
pub type fmi3UnlockPreemptionCallback = Option<unsafe extern "C" fn()>;

/// The C value of a core status.
pub const fn status(s: crate::fmi::Status) -> fmi3Status {
    s.code()
}
