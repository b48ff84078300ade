//! A fuzz suite over the exported C API and the readers behind the CLIs, run as ordinary tests
//! with a bounded number of cases (CI) and by `make fuzz` for long campaigns
//! (`LARIO_FUZZ_CASES`, `LARIO_FUZZ_SEED`, `LARIO_FUZZ_THREADS`).
//!
//! - **Call sequences.** Random sequences over all 34 functions on both models, with arguments
//!   drawn from boundary values, the declared bounds and their neighbours, NaN and infinities,
//!   NULL arrays with nonzero lengths, file names that try to leave `resources/` (absolute,
//!   `..`, a symlink out, a FIFO, a device, a file whose content must never reach the log), and
//!   FMU states taken, restored, serialized, mutated (with the checksum recomputed so that the
//!   mutation reaches the model's decoder and checks) and deserialized.
//! - **Malformed text** for the readers of the CLIs and the FMUs' tables.
//!
//! Every pointer passed honours the C API's contract (`lario::fmi::ffi`): the fuzzer
//! tests what an importer may do, not undefined behaviour. A case fails on a crash (the test
//! process dies), on fmi2Fatal (only a panic inside lario returns it), on a sequence that runs
//! past the hang limit (a watchdog aborts the process and prints the case's seed), and on a
//! log line that quotes the secret file's content.

use std::ffi::{c_char, c_void, CString};

use std::path::Path;
use std::ptr;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use fmi2_test_logger::{lario_test_logger, take};
use lario::fmi::instance::fnv1a64;
use lario::fmi::model::{Causality, VarType, Variable};
use lario::fmi::{FmiVersion, ModelEntry};
use lario::fmi2::types::*;
use lario::models::by_identifier;
use lario::models::c_api::*;

mod resources_folder;
use resources_folder::{Resources, SECRET};

/// A sequence running longer than this is a hang. The slowest legal sequence is a few
/// ScenarioMPC steps at the largest K, seconds on this machine; `LARIO_FUZZ_HANG_S` raises it
/// under valgrind, which runs code some fifty times slower.
fn hang_limit() -> Duration {
    Duration::from_secs(env_number("LARIO_FUZZ_HANG_S", 120))
}

fn env_number(name: &str, default: u64) -> u64 {
    std::env::var(name)
        .ok()
        .and_then(|v| v.trim().parse().ok())
        .unwrap_or(default)
}

/// SplitMix64: small, fast, and the same sequence for the same seed everywhere.
#[derive(Clone)]
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
    fn chance(&mut self, percent: u64) -> bool {
        self.next() % 100 < percent
    }
    fn pick<'a, T>(&mut self, items: &'a [T]) -> &'a T {
        &items[self.below(items.len())]
    }
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}

const FILE_NAMES: &[&str] = &[
    "history.csv",
    "inflow.csv",
    "climatology.txt",
    "demand.txt",
    "secret.txt",
    "sub/bad.csv",
    "escape",
    "fifo",
    "sub",
    "missing.csv",
    "../inflow.csv",
    "sub/../../etc/passwd",
    "/etc/passwd",
    "/proc/self/environ",
    "/dev/zero",
    "",
    "./demand.txt",
];

const OTHER_STRINGS: &[&str] = &[
    "2000-01-01T00:00:00",
    "2000-01-01",
    "1999-12-31T23:00:00",
    "tomorrow",
    "structured+clarabel",
    "structured",
    "clarabel",
    "no-such-solver",
    "",
];

/// One instance under test with what the harness knows of it.
struct Case<'a> {
    rng: Rng,
    entry: &'static ModelEntry,
    env: usize,
    c: fmi2Component,
    callbacks: Box<fmi2CallbackFunctions>,
    states: Vec<fmi2FMUstate>,
    last_bytes: Option<Vec<u8>>,
    time: f64,
    steps: usize,
    resources: &'a Resources,
    fatal: Option<String>,
}

static NEXT_ENV: AtomicUsize = AtomicUsize::new(1_000_000);

/// What the campaigns reached, so that a run shows it got past the early refusals: calls
/// made, initializations and steps that succeeded, deserialized states accepted and refused.
static CALLS: AtomicU64 = AtomicU64::new(0);
static INITIALIZED: AtomicU64 = AtomicU64::new(0);
static STEPPED: AtomicU64 = AtomicU64::new(0);
static STATES_ACCEPTED: AtomicU64 = AtomicU64::new(0);
static STATES_REFUSED: AtomicU64 = AtomicU64::new(0);

fn count(counter: &AtomicU64) {
    counter.fetch_add(1, Ordering::Relaxed);
}

fn callbacks(env: usize, logger: bool) -> Box<fmi2CallbackFunctions> {
    Box::new(fmi2CallbackFunctions {
        logger: if logger {
            Some(lario_test_logger)
        } else {
            None
        },
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        componentEnvironment: env as *mut c_void,
    })
}

impl<'a> Case<'a> {
    fn variables(&self) -> &'static [Variable] {
        self.entry.variables_for(FmiVersion::Fmi2)
    }

    fn real(&mut self, variable: Option<&Variable>) -> f64 {
        if let Some(v) = variable {
            if self.rng.chance(50) {
                let (lo, hi) = (v.min.unwrap_or(-1e6), v.max.unwrap_or(1e6));
                return match self.rng.below(6) {
                    0 => lo,
                    1 => hi,
                    2 => lo - lo.abs().max(1.0) * 1e-9 - 1e-300,
                    3 => hi + hi.abs().max(1.0) * 1e-9,
                    4 => match v.start {
                        lario::fmi::Start::Real(x) => x,
                        _ => 0.0,
                    },
                    _ => lo + (hi - lo) * self.rng.unit(),
                };
            }
        }
        *self.rng.pick(&[
            0.0,
            -0.0,
            1.0,
            -1.0,
            -0.705,
            -0.5,
            -1.0,
            -1.1,
            1e-6,
            1e-9,
            1e-15,
            1e-310,
            1e300,
            -1e300,
            f64::MAX,
            f64::MIN_POSITIVE,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            3600.0,
            86_400.0,
            100.0,
            1000.0,
        ])
    }

    fn integer(&mut self, variable: Option<&Variable>) -> i32 {
        if let Some(v) = variable {
            if self.rng.chance(50) {
                let (lo, hi) = (v.min.unwrap_or(-10.0), v.max.unwrap_or(10.0));
                // The largest valid K makes a step take seconds: rare, so that a long
                // campaign still runs its million sequences.
                let hi_draw = if hi > 1000.0 && !self.rng.chance(2) {
                    400.0
                } else {
                    hi
                };
                return match self.rng.below(5) {
                    0 => lo as i32,
                    1 => hi as i32,
                    2 => (lo as i64 - 1).clamp(i32::MIN as i64, i32::MAX as i64) as i32,
                    3 => (hi as i64 + 1).clamp(i32::MIN as i64, i32::MAX as i64) as i32,
                    _ => (lo + (hi_draw - lo) * self.rng.unit()).round() as i32,
                };
            }
        }
        *self.rng.pick(&[
            0,
            1,
            -1,
            2,
            3,
            4,
            24,
            48,
            49,
            380,
            100_000,
            100_001,
            i32::MAX,
            i32::MIN,
        ])
    }

    fn string(&mut self) -> CString {
        match self.rng.below(10) {
            0..=5 => CString::new(*self.rng.pick(FILE_NAMES)).unwrap(),
            6..=8 => CString::new(*self.rng.pick(OTHER_STRINGS)).unwrap(),
            _ => {
                // Arbitrary bytes without NUL, often not UTF-8.
                let n = self.rng.below(64);
                let bytes: Vec<u8> = (0..n).map(|_| (self.rng.next() % 255 + 1) as u8).collect();
                CString::new(bytes).unwrap()
            }
        }
    }

    /// A value reference of `var_type`: mostly one the table has, sometimes any number.
    fn vr(&mut self, var_type: VarType) -> (u32, Option<Variable>) {
        if self.rng.chance(8) {
            return (self.rng.next() as u32 % 300, None);
        }
        let candidates: Vec<&Variable> = self
            .variables()
            .iter()
            .filter(|v| v.var_type() == var_type)
            .collect();
        if candidates.is_empty() {
            return (0, None);
        }
        // Parameters first: they drive what initialization and the steps do.
        let params: Vec<&&Variable> = candidates
            .iter()
            .filter(|v| v.causality == Causality::Parameter)
            .collect();
        let v = if !params.is_empty() && self.rng.chance(70) {
            **self.rng.pick(&params)
        } else {
            *self.rng.pick(&candidates)
        };
        (v.vr, Some(*v))
    }

    fn vrs(&mut self, var_type: VarType) -> (Vec<u32>, Vec<Option<Variable>>) {
        let n = self.rng.below(4);
        (0..n).map(|_| self.vr(var_type)).unzip()
    }

    fn check(&mut self, function: &str, status: fmi2Status) {
        count(&CALLS);
        if status <= fmi2Warning {
            match function {
                "fmi2ExitInitializationMode" => count(&INITIALIZED),
                "fmi2DoStep" => count(&STEPPED),
                "fmi2DeSerializeFMUstate" => count(&STATES_ACCEPTED),
                _ => {}
            }
        } else if function == "fmi2DeSerializeFMUstate" {
            count(&STATES_REFUSED);
        }
        if status == fmi2Fatal && self.fatal.is_none() {
            self.fatal = Some(format!("{function} returned fmi2Fatal"));
        }
        if !(fmi2OK..=fmi2Pending).contains(&status) {
            self.fatal = Some(format!("{function} returned the status {status}"));
        }
    }

    fn call(&mut self) {
        let c = self.c;
        let op = self.rng.below(40);
        // SAFETY (for every call below): the arguments honour the C API's contract: `c` is
        // live, arrays are real buffers of the lengths passed or NULL, strings are
        // NUL-terminated CStrings alive for the call, states are live ones of this library.
        unsafe {
            match op {
                0 => {
                    let _ = fmi2GetTypesPlatform();
                    let _ = fmi2GetVersion();
                }
                1 => {
                    let names = [
                        c"logEvents",
                        c"logStatusError",
                        c"logStatusWarning",
                        c"nope",
                    ];
                    let n = self.rng.below(3);
                    let cats: Vec<*const c_char> =
                        (0..n).map(|_| self.rng.pick(&names).as_ptr()).collect();
                    let p = if n > 0 && self.rng.chance(20) {
                        ptr::null()
                    } else {
                        cats.as_ptr()
                    };
                    let s = fmi2SetDebugLogging(c, self.rng.below(2) as i32, n, p);
                    self.check("fmi2SetDebugLogging", s);
                }
                2 => {
                    let start = if self.rng.chance(80) {
                        0.0
                    } else {
                        self.real(None)
                    };
                    let stop = self.real(None);
                    let s = fmi2SetupExperiment(
                        c,
                        self.rng.below(2) as i32,
                        self.real(None),
                        start,
                        self.rng.below(2) as i32,
                        stop,
                    );
                    self.check("fmi2SetupExperiment", s);
                    if s == fmi2OK {
                        self.time = start;
                    }
                }
                3..=4 => {
                    let s = fmi2EnterInitializationMode(c);
                    self.check("fmi2EnterInitializationMode", s);
                    let s = fmi2ExitInitializationMode(c);
                    self.check("fmi2ExitInitializationMode", s);
                }
                5 => {
                    let s = fmi2Terminate(c);
                    self.check("fmi2Terminate", s);
                }
                6 => {
                    let s = fmi2Reset(c);
                    self.check("fmi2Reset", s);
                    if s == fmi2OK {
                        self.time = 0.0;
                    }
                }
                7..=12 => self.set_values(),
                13..=15 => self.get_values(),
                16 => {
                    let mut slot: fmi2FMUstate = ptr::null_mut();
                    let reuse = !self.states.is_empty() && self.rng.chance(30);
                    if reuse {
                        slot = *self.rng.pick(&self.states);
                    }
                    let p = if self.rng.chance(5) {
                        ptr::null_mut()
                    } else {
                        &mut slot as *mut _
                    };
                    let s = fmi2GetFMUstate(c, p);
                    self.check("fmi2GetFMUstate", s);
                    if s == fmi2OK && !reuse && !p.is_null() {
                        self.states.push(slot);
                    }
                }
                17 => {
                    let state = if self.states.is_empty() || self.rng.chance(5) {
                        ptr::null_mut()
                    } else {
                        *self.rng.pick(&self.states)
                    };
                    let s = fmi2SetFMUstate(c, state);
                    self.check("fmi2SetFMUstate", s);
                }
                18 => {
                    if !self.states.is_empty() {
                        let i = self.rng.below(self.states.len());
                        let mut slot = self.states.swap_remove(i);
                        let s = fmi2FreeFMUstate(c, &mut slot);
                        self.check("fmi2FreeFMUstate", s);
                        if !slot.is_null() {
                            // Refused (e.g. in the fatal state): keep it to free at the end.
                            self.states.push(slot);
                        }
                    }
                }
                19..=20 => self.serialize(),
                21..=23 => self.deserialize(),
                24 => {
                    let unknown = [0u32];
                    let known = [1u32];
                    let dv = [1.0f64];
                    let mut out = [0.0f64];
                    let s = fmi2GetDirectionalDerivative(
                        c,
                        unknown.as_ptr(),
                        1,
                        known.as_ptr(),
                        1,
                        dv.as_ptr(),
                        out.as_mut_ptr(),
                    );
                    self.check("fmi2GetDirectionalDerivative", s);
                    let order = [1i32];
                    let s = fmi2SetRealInputDerivatives(
                        c,
                        unknown.as_ptr(),
                        1,
                        order.as_ptr(),
                        dv.as_ptr(),
                    );
                    self.check("fmi2SetRealInputDerivatives", s);
                    let s = fmi2GetRealOutputDerivatives(
                        c,
                        unknown.as_ptr(),
                        1,
                        order.as_ptr(),
                        out.as_mut_ptr(),
                    );
                    self.check("fmi2GetRealOutputDerivatives", s);
                    let s = fmi2CancelStep(c);
                    self.check("fmi2CancelStep", s);
                }
                25..=33 => self.do_step(),
                34..=37 => self.status(),
                38 => {
                    // A second instance with random arguments, freed at once.
                    let guid = if self.rng.chance(70) {
                        CString::new(self.entry.guid(FmiVersion::Fmi2)).unwrap()
                    } else {
                        self.string()
                    };
                    let location = match self.rng.below(4) {
                        0 => CString::new("http://host/x").unwrap(),
                        1 => CString::new("file:relative").unwrap(),
                        2 => self.string(),
                        _ => self.resources.uri.clone(),
                    };
                    let env = NEXT_ENV.fetch_add(1, Ordering::Relaxed);
                    let cb = callbacks(env, !self.rng.chance(10));
                    let other = fmi2Instantiate(
                        if self.rng.chance(10) {
                            ptr::null()
                        } else {
                            c"other".as_ptr()
                        },
                        self.rng.below(3) as i32,
                        if self.rng.chance(5) {
                            ptr::null()
                        } else {
                            guid.as_ptr()
                        },
                        if self.rng.chance(20) {
                            ptr::null()
                        } else {
                            location.as_ptr()
                        },
                        if self.rng.chance(5) {
                            ptr::null()
                        } else {
                            &*cb
                        },
                        fmi2False,
                        self.rng.below(2) as i32,
                    );
                    fmi2FreeInstance(other);
                    self.check_log(env);
                }
                _ => {
                    // A valid initialization, so that the steps reach the physics.
                    let _ = fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0);
                    let _ = fmi2EnterInitializationMode(c);
                    let s = fmi2ExitInitializationMode(c);
                    self.check("fmi2ExitInitializationMode", s);
                    if s == fmi2OK {
                        self.time = 0.0;
                    }
                }
            }
        }
    }

    fn set_values(&mut self) {
        let c = self.c;
        let var_type = *self.rng.pick(&[
            VarType::Real,
            VarType::Real,
            VarType::Integer,
            VarType::Integer,
            VarType::Boolean,
            VarType::String,
        ]);
        let (vrs, vars) = self.vrs(var_type);
        let n = vrs.len();
        let null_values = n > 0 && self.rng.chance(5);
        // SAFETY: `vrs` and the value buffers hold `n` elements (or the value pointer is NULL
        // with `n` > 0, which the contract allows and the layer refuses).
        unsafe {
            let s = match var_type {
                VarType::Real => {
                    let values: Vec<f64> = vars.iter().map(|v| self.real(v.as_ref())).collect();
                    let p = or_null(&values, null_values);
                    fmi2SetReal(c, vrs.as_ptr(), n, p)
                }
                VarType::Integer => {
                    let values: Vec<i32> = vars.iter().map(|v| self.integer(v.as_ref())).collect();
                    let p = or_null(&values, null_values);
                    fmi2SetInteger(c, vrs.as_ptr(), n, p)
                }
                VarType::Boolean => {
                    let values: Vec<i32> = (0..n)
                        .map(|_| *self.rng.pick(&[0, 1, 2, -1, i32::MAX]))
                        .collect();
                    let p = or_null(&values, null_values);
                    fmi2SetBoolean(c, vrs.as_ptr(), n, p)
                }
                VarType::String => {
                    let strings: Vec<CString> = (0..n).map(|_| self.string()).collect();
                    let mut pointers: Vec<*const c_char> =
                        strings.iter().map(|s| s.as_ptr()).collect();
                    if n > 0 && self.rng.chance(10) {
                        pointers[0] = ptr::null();
                    }
                    let p = or_null(&pointers, null_values);
                    fmi2SetString(c, vrs.as_ptr(), n, p)
                }
            };
            self.check("fmi2Set*", s);
        }
    }

    fn get_values(&mut self) {
        let c = self.c;
        let var_type = *self.rng.pick(&[
            VarType::Real,
            VarType::Integer,
            VarType::Boolean,
            VarType::String,
        ]);
        let (vrs, _) = self.vrs(var_type);
        let n = vrs.len();
        let null_out = n > 0 && self.rng.chance(5);
        // SAFETY: as in `set_values`, for output buffers.
        unsafe {
            let s = match var_type {
                VarType::Real => {
                    let mut out = vec![0.0f64; n];
                    let p = or_null_mut(&mut out, null_out);
                    fmi2GetReal(c, vrs.as_ptr(), n, p)
                }
                VarType::Integer => {
                    let mut out = vec![0i32; n];
                    let p = or_null_mut(&mut out, null_out);
                    fmi2GetInteger(c, vrs.as_ptr(), n, p)
                }
                VarType::Boolean => {
                    let mut out = vec![0i32; n];
                    let p = or_null_mut(&mut out, null_out);
                    fmi2GetBoolean(c, vrs.as_ptr(), n, p)
                }
                VarType::String => {
                    let mut out = vec![ptr::null::<c_char>(); n];
                    let p = or_null_mut(&mut out, null_out);
                    let s = fmi2GetString(c, vrs.as_ptr(), n, p);
                    if s == fmi2OK && !null_out {
                        for text in out {
                            assert!(!text.is_null(), "fmi2GetString handed out NULL");
                            let _ = std::ffi::CStr::from_ptr(text).to_bytes().len();
                        }
                    }
                    s
                }
            };
            self.check("fmi2Get*", s);
        }
    }

    fn serialize(&mut self) {
        let c = self.c;
        let Some(&state) = (!self.states.is_empty()).then(|| self.rng.pick(&self.states)) else {
            return;
        };
        let mut size = 0usize;
        // SAFETY: `state` is live; `size` and the buffer are real.
        unsafe {
            let s = fmi2SerializedFMUstateSize(c, state, &mut size);
            self.check("fmi2SerializedFMUstateSize", s);
            if s != fmi2OK {
                return;
            }
            let asked = match self.rng.below(5) {
                0 => size.saturating_sub(1 + self.rng.below(8)),
                1 => size + self.rng.below(16),
                _ => size,
            };
            let mut buffer = vec![0u8; asked];
            let s = fmi2SerializeFMUstate(c, state, buffer.as_mut_ptr() as *mut fmi2Byte, asked);
            self.check("fmi2SerializeFMUstate", s);
            if s == fmi2OK {
                buffer.truncate(size);
                self.last_bytes = Some(buffer);
            }
        }
    }

    fn deserialize(&mut self) {
        let c = self.c;
        let mut bytes = match &self.last_bytes {
            Some(b) if !self.rng.chance(5) => b.clone(),
            _ => (0..self.rng.below(200))
                .map(|_| self.rng.next() as u8)
                .collect(),
        };
        mutate(&mut self.rng, &mut bytes);
        let mut slot: fmi2FMUstate = ptr::null_mut();
        let reuse = !self.states.is_empty() && self.rng.chance(20);
        if reuse {
            slot = *self.rng.pick(&self.states);
        }
        // SAFETY: `bytes` holds `len` bytes (or is NULL with a nonzero length); the slot is
        // real and holds NULL or a live state.
        unsafe {
            let p = if !bytes.is_empty() && self.rng.chance(3) {
                ptr::null()
            } else {
                bytes.as_ptr() as *const fmi2Byte
            };
            let s = fmi2DeSerializeFMUstate(c, p, bytes.len(), &mut slot);
            self.check("fmi2DeSerializeFMUstate", s);
            if s == fmi2OK && !reuse {
                self.states.push(slot);
            }
            if s == fmi2OK && self.rng.chance(70) {
                let s = fmi2SetFMUstate(c, slot);
                self.check("fmi2SetFMUstate", s);
                let mut t = 0.0;
                if fmi2GetRealStatus(c, fmi2LastSuccessfulTime, &mut t) == fmi2OK {
                    self.time = t;
                }
                self.do_step();
            }
        }
    }

    fn do_step(&mut self) {
        let c = self.c;
        // The controller's step costs a solve: a few per sequence keep campaigns fast.
        let limit = if self.entry.model == "ScenarioMPC" {
            3
        } else {
            40
        };
        if self.steps >= limit {
            return;
        }
        self.steps += 1;
        let t = if self.rng.chance(85) {
            self.time
        } else {
            self.real(None)
        };
        let h = if self.rng.chance(70) {
            3600.0
        } else {
            *self.rng.pick(&[
                86_400.0,
                1.0,
                0.0,
                -1.0,
                1e-300,
                1e-9,
                1e7,
                1e300,
                f64::NAN,
                f64::INFINITY,
                7200.0,
                1800.0,
            ])
        };
        // SAFETY: `c` is live.
        let s = unsafe { fmi2DoStep(c, t, h, self.rng.below(2) as i32) };
        self.check("fmi2DoStep", s);
        if s <= fmi2Warning {
            self.time = t + h;
        }
    }

    fn status(&mut self) {
        let c = self.c;
        let kind = self.rng.below(5) as i32 - (self.rng.below(2) as i32) * 7;
        let null = self.rng.chance(10);
        // SAFETY: the out-values are real or NULL.
        unsafe {
            let mut status = 0;
            let mut real = 0.0;
            let mut integer = 0;
            let mut boolean = 0;
            let mut string: fmi2String = ptr::null();
            let s = match self.rng.below(5) {
                0 => fmi2GetStatus(c, kind, if null { ptr::null_mut() } else { &mut status }),
                1 => fmi2GetRealStatus(c, kind, if null { ptr::null_mut() } else { &mut real }),
                2 => {
                    fmi2GetIntegerStatus(c, kind, if null { ptr::null_mut() } else { &mut integer })
                }
                3 => {
                    fmi2GetBooleanStatus(c, kind, if null { ptr::null_mut() } else { &mut boolean })
                }
                _ => fmi2GetStringStatus(c, kind, if null { ptr::null_mut() } else { &mut string }),
            };
            self.check("fmi2Get*Status", s);
        }
    }

    fn check_log(&mut self, env: usize) {
        for line in take(env) {
            if line.message.contains(SECRET) {
                self.fatal = Some(format!(
                    "a log line quotes a file's content: {}",
                    line.message
                ));
            }
            if line.status == fmi2Fatal && self.fatal.is_none() {
                self.fatal = Some(format!("a fatal log line: {}", line.message));
            }
        }
    }
}

/// Mutates serialized-state bytes: flips, overwrites, truncations and insertions, mostly in
/// the model's part, and usually recomputes the trailing FNV-1a checksum so that the mutation
/// gets past it into the model's decoder and checks.
fn mutate(rng: &mut Rng, bytes: &mut Vec<u8>) {
    let rounds = 1 + rng.below(4);
    for _ in 0..rounds {
        if bytes.is_empty() {
            bytes.push(rng.next() as u8);
        }
        let i = rng.below(bytes.len());
        match rng.below(8) {
            0 => bytes[i] ^= 1 << rng.below(8),
            1 => bytes[i] = rng.next() as u8,
            2 => bytes[i] = *rng.pick(&[0x00, 0xff, 0x7f, 0x80]),
            3 => {
                // An f64 overwritten with a hostile value (the Reservoir's fields are f64s).
                let value: f64 =
                    *rng.pick(&[f64::NAN, f64::INFINITY, 1e300, -1e300, 1e-300, 0.0, -1.0]);
                for (k, b) in value.to_le_bytes().iter().enumerate() {
                    if i + k < bytes.len() {
                        bytes[i + k] = *b;
                    }
                }
            }
            4 => bytes.truncate(i),
            5 => bytes.insert(i, rng.next() as u8),
            6 => {
                // A postcard varint length blown up.
                bytes[i] = 0xff;
                if i + 1 < bytes.len() {
                    bytes[i + 1] = 0xff;
                }
            }
            _ => {
                let j = rng.below(bytes.len());
                bytes.swap(i, j);
            }
        }
    }
    if bytes.len() > 16 && rng.chance(85) {
        let body = bytes.len() - 8;
        let sum = fnv1a64(&bytes[..body], 0xcbf2_9ce4_8422_2325).to_le_bytes();
        bytes[body..].copy_from_slice(&sum);
    }
}

/// The watchdog: aborts the process, naming the case, when one runs past [`hang_limit`].
struct Watchdog {
    started_ms: Arc<AtomicU64>,
    case: Arc<AtomicU64>,
    epoch: Instant,
}

impl Watchdog {
    fn start(label: &'static str) -> Watchdog {
        let started_ms = Arc::new(AtomicU64::new(u64::MAX));
        let case = Arc::new(AtomicU64::new(0));
        let epoch = Instant::now();
        let (s, k) = (started_ms.clone(), case.clone());
        let limit = hang_limit();
        std::thread::spawn(move || loop {
            std::thread::sleep(Duration::from_millis(500));
            let started = s.load(Ordering::Relaxed);
            if started != u64::MAX {
                let now = epoch.elapsed().as_millis() as u64;
                if now.saturating_sub(started) > limit.as_millis() as u64 {
                    eprintln!(
                        "fuzz {label}: case seed {} has run for more than {limit:?}: a hang",
                        k.load(Ordering::Relaxed)
                    );
                    std::process::abort();
                }
            }
        });
        Watchdog {
            started_ms,
            case,
            epoch,
        }
    }
    fn begin(&self, case: u64) {
        self.case.store(case, Ordering::Relaxed);
        self.started_ms
            .store(self.epoch.elapsed().as_millis() as u64, Ordering::Relaxed);
    }
    fn end(&self) {
        self.started_ms.store(u64::MAX, Ordering::Relaxed);
    }
}

/// Runs one sequence; `Err` says what failed.
fn run_sequence(seed: u64, resources: &Resources) -> Result<(), String> {
    let mut rng = Rng(seed);
    // The controller's FMI 2.0 variant with the ensemble inputs, too.
    let model = if rng.chance(60) {
        "Reservoir"
    } else if rng.chance(70) {
        "ScenarioMPC"
    } else {
        "ScenarioMPCEnsemble"
    };
    let entry = by_identifier(model).ok_or("no such model")?;
    let env = NEXT_ENV.fetch_add(1, Ordering::Relaxed);
    let cb = callbacks(env, true);
    let guid = CString::new(entry.guid(FmiVersion::Fmi2)).unwrap();
    // SAFETY: every argument is a live CString or the callbacks box, alive past the call.
    let c = unsafe {
        fmi2Instantiate(
            c"fuzz".as_ptr(),
            fmi2CoSimulation,
            guid.as_ptr(),
            resources.uri.as_ptr(),
            &*cb,
            fmi2False,
            rng.below(2) as i32,
        )
    };
    if c.is_null() {
        return Err(format!("{model} did not instantiate: {:?}", take(env)));
    }
    let mut case = Case {
        rng,
        entry,
        env,
        c,
        callbacks: cb,
        states: Vec::new(),
        last_bytes: None,
        time: 0.0,
        steps: 0,
        resources,
        fatal: None,
    };
    // Half the sequences start from a valid initialization, so that steps, states and the
    // restored-state checks are reached as often as the refusals before initialization.
    if case.rng.chance(50) {
        // SAFETY: `c` is live.
        unsafe {
            let _ = fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0);
            let _ = fmi2EnterInitializationMode(c);
            let s = fmi2ExitInitializationMode(c);
            case.check("fmi2ExitInitializationMode", s);
        }
    }
    let length = 1 + case.rng.below(40);
    for _ in 0..length {
        case.call();
        if case.fatal.is_some() {
            break;
        }
    }
    let env = case.env;
    for mut state in std::mem::take(&mut case.states) {
        // SAFETY: each state is live and freed once.
        unsafe {
            let _ = fmi2FreeFMUstate(case.c, &mut state);
        }
    }
    // SAFETY: `c` is live and not used again.
    unsafe { fmi2FreeInstance(case.c) };
    case.check_log(env);
    let _ = &case.callbacks;
    match case.fatal {
        Some(why) => Err(format!("{model}: {why}")),
        None => Ok(()),
    }
}

/// Runs `cases` sequences from `seed` on `threads` threads; panics naming the first failures.
fn campaign(
    label: &'static str,
    cases: u64,
    seed: u64,
    threads: u64,
    run: fn(u64, &Resources) -> Result<(), String>,
) {
    let started = Instant::now();
    let done = AtomicU64::new(0);
    let finished = std::sync::atomic::AtomicBool::new(false);
    let failures: Vec<String> = std::thread::scope(|scope| {
        // A long campaign (`make fuzz`) says how far it is every 30 s; CI's short runs stay quiet.
        if cases > 20_000 {
            let (done, finished) = (&done, &finished);
            scope.spawn(move || {
                let mut last = Instant::now();
                while !finished.load(Ordering::Relaxed) {
                    std::thread::sleep(Duration::from_millis(200));
                    if last.elapsed() >= Duration::from_secs(30) {
                        last = Instant::now();
                        let (n, t) = (
                            done.load(Ordering::Relaxed),
                            started.elapsed().as_secs_f64(),
                        );
                        eprintln!(
                            "fuzz {label}: {n} of {cases} cases, {t:.0} s, {:.0} cases/s",
                            n as f64 / t
                        );
                    }
                }
            });
        }
        let done = &done;
        let workers: Vec<_> = (0..threads.max(1))
            .map(|worker| {
                scope.spawn(move || {
                    let resources = Resources::new(&format!("{label}-{worker}"));
                    let watchdog = Watchdog::start(label);
                    let mut failures = Vec::new();
                    let mut case = worker;
                    while case < cases {
                        let case_seed = seed.wrapping_mul(0x1000_0000_01b3).wrapping_add(case);
                        watchdog.begin(case_seed);
                        if let Err(why) = run(case_seed, &resources) {
                            // Said at once, so that a long campaign shows a finding while it runs.
                            eprintln!("fuzz {label}: seed {case_seed}: {why}");
                            failures.push(format!("seed {case_seed}: {why}"));
                        }
                        watchdog.end();
                        done.fetch_add(1, Ordering::Relaxed);
                        case += threads.max(1);
                    }
                    failures
                })
            })
            .collect();
        let failures = workers
            .into_iter()
            .flat_map(|w| {
                w.join()
                    .unwrap_or_else(|_| vec!["a worker panicked".into()])
            })
            .collect();
        finished.store(true, Ordering::Relaxed);
        failures
    });
    eprintln!(
        "fuzz {label}: {cases} cases, {} failures, {:.1} s (all campaigns so far: {} calls, {} \
         initializations, {} steps, {} deserialized states accepted, {} refused)",
        failures.len(),
        started.elapsed().as_secs_f64(),
        CALLS.load(Ordering::Relaxed),
        INITIALIZED.load(Ordering::Relaxed),
        STEPPED.load(Ordering::Relaxed),
        STATES_ACCEPTED.load(Ordering::Relaxed),
        STATES_REFUSED.load(Ordering::Relaxed),
    );
    assert!(
        failures.is_empty(),
        "fuzz {label}: {} failures, first: {:?}",
        failures.len(),
        &failures[..failures.len().min(5)]
    );
}

fn cases(default: u64) -> u64 {
    env_number("LARIO_FUZZ_CASES", default)
}

#[test]
fn random_fmi_call_sequences_never_crash_hang_or_leak_file_content() {
    campaign(
        "sequences",
        cases(2000),
        env_number("LARIO_FUZZ_SEED", 17),
        env_number("LARIO_FUZZ_THREADS", 1),
        run_sequence,
    );
}

/// Mutated states of an initialized, stepped instance of each model: every one is refused
/// with fmi2Error or, if accepted, steps without a crash or a hang.
fn run_state_case(seed: u64, resources: &Resources) -> Result<(), String> {
    let mut rng = Rng(seed ^ 0x5eed);
    let model = if rng.chance(70) {
        "Reservoir"
    } else {
        "ScenarioMPC"
    };
    let entry = by_identifier(model).ok_or("no such model")?;
    let env = NEXT_ENV.fetch_add(1, Ordering::Relaxed);
    let cb = callbacks(env, true);
    let guid = CString::new(entry.guid(FmiVersion::Fmi2)).unwrap();
    // SAFETY: as in `run_sequence`.
    let c = unsafe {
        fmi2Instantiate(
            c"state".as_ptr(),
            fmi2CoSimulation,
            guid.as_ptr(),
            resources.uri.as_ptr(),
            &*cb,
            fmi2False,
            fmi2False,
        )
    };
    if c.is_null() {
        return Err("no instance".into());
    }
    let mut case = Case {
        rng,
        entry,
        env,
        c,
        callbacks: cb,
        states: Vec::new(),
        last_bytes: None,
        time: 0.0,
        steps: 0,
        resources,
        fatal: None,
    };
    // SAFETY: `c` is live; the slot is real.
    unsafe {
        if model == "ScenarioMPC" {
            // The climatology strategy with a small horizon: no forecaster fit per case.
            let (vrs, values) = ([0u32, 1], [1i32, 6]);
            fmi2SetInteger(c, vrs.as_ptr(), 2, values.as_ptr());
        }
        fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0);
        fmi2EnterInitializationMode(c);
        if fmi2ExitInitializationMode(c) != fmi2OK {
            return Err(format!("{model} did not initialize: {:?}", take(env)));
        }
        let mut slot: fmi2FMUstate = ptr::null_mut();
        fmi2DoStep(c, 0.0, 3600.0, fmi2True);
        case.time = 3600.0;
        fmi2GetFMUstate(c, &mut slot);
        case.states.push(slot);
    }
    case.serialize();
    for _ in 0..4 {
        case.deserialize();
        if case.fatal.is_some() {
            break;
        }
    }
    for mut state in std::mem::take(&mut case.states) {
        // SAFETY: each state is live and freed once.
        unsafe {
            let _ = fmi2FreeFMUstate(case.c, &mut state);
        }
    }
    // SAFETY: `c` is live and not used again.
    unsafe { fmi2FreeInstance(case.c) };
    case.check_log(env);
    match case.fatal {
        Some(why) => Err(format!("{model}: {why}")),
        None => Ok(()),
    }
}

#[test]
fn mutated_fmu_states_are_refused_or_step_safely() {
    campaign(
        "states",
        cases(1000),
        env_number("LARIO_FUZZ_SEED", 17) ^ 0xabcdef,
        env_number("LARIO_FUZZ_THREADS", 1),
        run_state_case,
    );
}

/// The valid texts the malformed ones are mutated from: a history CSV of each header, a
/// day-of-year table, and a PROBLEM.json.
fn text_seeds() -> [String; 4] {
    [
        "ds,y\n2000-01-01,1\n2000-01-02,2\n2000-01-03,3\n".to_string(),
        "timestamp,inflow\n2000-01-01,1\n2000-01-02,2\n".to_string(),
        (0..365).map(|d| format!("{d}\n")).collect::<String>(),
        // docs/solve-cli.md's PROBLEM.json example, so that mutations reach the validation.
        r#"{"storage0_m3": 1.0e8, "dt_s": 3600, "scenarios_m3s": [[100, 100, 100], [150, 140, 130]], "demand_m3s": [180, 180, 180], "release_min_m3s": 0, "release_max_m3s": 491.61, "storage_min_m3": 4.377e7, "storage_max_m3": 2.53866e8, "c": 1e-4, "lambda": 1, "cost": "norm"}"#.to_string(),
    ]
}

/// Malformed text for the readers behind `lario solve`, `lario forecast` and the FMUs'
/// tables: each returns an error or a value, never panics, and the FMUs' readers never quote
/// the text.
fn run_text_case(seed: u64, _resources: &Resources) -> Result<(), String> {
    let mut rng = Rng(seed ^ 0x7e47);
    let seeds = text_seeds();
    let mut text = rng.pick(&seeds).clone().into_bytes();
    let rounds = rng.below(6);
    for _ in 0..rounds {
        let i = rng.below(text.len().max(1));
        let pieces: &[&[u8]] = &[
            b"\n",
            b",",
            b"nan",
            b"inf",
            b"-1e400",
            b"\"",
            b"{",
            b"]",
            b"9999-99-99",
            SECRET.as_bytes(),
            b"\xff",
            b"1e308",
            b"[[]]",
            b"-0",
            b"\r\n",
        ];
        match rng.below(3) {
            0 if i < text.len() => {
                text.remove(i);
            }
            1 => {
                let piece = rng.pick(pieces);
                text.splice(i.min(text.len())..i.min(text.len()), piece.iter().copied());
            }
            _ if i < text.len() => text[i] = rng.next() as u8,
            _ => {}
        }
    }
    let text = String::from_utf8_lossy(&text).into_owned();
    let path = Path::new("fuzz.txt");
    let outcome = std::panic::catch_unwind(|| {
        let mut quoted = Vec::new();
        if let Err(e) = lario::data::timeseries::StepTable::parse_csv(&text, path) {
            quoted.push(e.to_string());
        }
        if let Err(e) = lario::data::parse_day_of_year_table(&text, path) {
            quoted.push(e.to_string());
        }
        let _ = lario::forecast::csv::parse_history_csv(&text, path);
        if let Ok(problem) = serde_json::from_str::<lario::mpc::ScenarioProblem>(&text) {
            let _ = problem.validate();
        }
        quoted
    });
    match outcome {
        Err(_) => Err("a reader panicked".into()),
        Ok(messages) => match messages.iter().find(|m| m.contains(SECRET)) {
            Some(m) => Err(format!("an FMU table reader quoted its input: {m}")),
            None => Ok(()),
        },
    }
}

#[test]
fn malformed_text_for_the_readers_is_an_error_never_a_panic_or_a_quote() {
    campaign(
        "text",
        cases(2000),
        env_number("LARIO_FUZZ_SEED", 17) ^ 0x1234,
        1,
        run_text_case,
    );
}

/// The seeds of the malformed texts are valid, so that their mutations reach past the parsers'
/// first line into the checks.
#[test]
fn the_text_seeds_are_valid_input() {
    let seeds = text_seeds();
    let path = Path::new("seed");
    assert!(lario::forecast::csv::parse_history_csv(&seeds[0], path).is_ok());
    assert!(lario::data::parse_day_of_year_table(&seeds[2], path).is_ok());
    let problem: lario::mpc::ScenarioProblem = serde_json::from_str(&seeds[3]).unwrap();
    assert!(problem.validate().is_ok());
}

/// The fuzz resources are valid for both models with their start values: initialization and
/// a step succeed, so the campaigns reach the physics and the solver, not only refusals.
#[test]
fn the_fuzz_resources_initialize_and_step_both_models() {
    let resources = Resources::new("smoke");
    for model in ["Reservoir", "ScenarioMPC"] {
        let entry = by_identifier(model).unwrap();
        let env = NEXT_ENV.fetch_add(1, Ordering::Relaxed);
        let cb = callbacks(env, true);
        let guid = CString::new(entry.guid(FmiVersion::Fmi2)).unwrap();
        // SAFETY: live CStrings and callbacks; `c` is freed once.
        unsafe {
            let c = fmi2Instantiate(
                c"smoke".as_ptr(),
                fmi2CoSimulation,
                guid.as_ptr(),
                resources.uri.as_ptr(),
                &*cb,
                fmi2False,
                fmi2False,
            );
            assert!(!c.is_null());
            assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), fmi2OK);
            assert_eq!(fmi2EnterInitializationMode(c), fmi2OK);
            let status = fmi2ExitInitializationMode(c);
            let log: Vec<String> = take(env).into_iter().map(|l| l.message).collect();
            assert_eq!(status, fmi2OK, "{model}: {log:?}");
            assert!(
                fmi2DoStep(c, 0.0, 3600.0, fmi2True) <= fmi2Warning,
                "{model}: {:?}",
                take(env)
            );
            fmi2FreeInstance(c);
        }
    }
}

/// Sequences that failed in long campaigns (`make fuzz`), replayed on every run: a ScenarioMPC
/// state deserialized before initialization with no forecast inputs, whose fmi2GetReal of a
/// forecast input indexed past the end (a panic, fmi2Fatal).
#[test]
fn the_long_campaigns_findings_stay_fixed() {
    let resources = Resources::new("findings");
    for seed in [5_950_961_558_616_792_296u64] {
        if let Err(why) = run_sequence(seed, &resources) {
            panic!("seed {seed}: {why}");
        }
    }
}

/// `values`' pointer, or NULL when `null` (the fuzzer's way of passing a NULL buffer).
fn or_null<T>(values: &[T], null: bool) -> *const T {
    if null {
        ptr::null()
    } else {
        values.as_ptr()
    }
}

/// `out`'s pointer, or NULL when `null`.
fn or_null_mut<T>(out: &mut [T], null: bool) -> *mut T {
    if null {
        ptr::null_mut()
    } else {
        out.as_mut_ptr()
    }
}
