//! A real variadic FMI 2.0 logger (in C) for tests that call the exported functions directly,
//! and a store of what it received. Kept out of the lario library so no test symbol reaches it.

use std::ffi::{c_char, c_int, c_void, CStr};
use std::sync::Mutex;

/// One message an FMU logged.
#[derive(Debug, Clone)]
pub struct LogLine {
    /// The componentEnvironment the test passed (used to tell instances apart).
    pub environment: usize,
    /// Instance name.
    pub instance: String,
    /// fmi2Status of the message.
    pub status: i32,
    /// Category.
    pub category: String,
    /// The formatted message.
    pub message: String,
}

static LINES: Mutex<Vec<LogLine>> = Mutex::new(Vec::new());

extern "C" {
    /// The variadic logger to put in `fmi2CallbackFunctions.logger`.
    pub fn lario_test_logger(
        env: *mut c_void,
        instance: *const c_char,
        status: c_int,
        category: *const c_char,
        message: *const c_char,
        ...
    );
}

fn text(p: *const c_char) -> String {
    if p.is_null() {
        "<NULL>".into()
    } else {
        unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
    }
}

/// Called by the C logger with the formatted message.
#[unsafe(no_mangle)]
pub extern "C" fn lario_test_log_sink(
    env: *mut c_void,
    instance: *const c_char,
    status: c_int,
    category: *const c_char,
    message: *const c_char,
) {
    let line = LogLine {
        environment: env as usize,
        instance: text(instance),
        status,
        category: text(category),
        message: text(message),
    };
    if let Ok(mut lines) = LINES.lock() {
        lines.push(line);
    }
}

/// Takes the messages logged with this environment so far.
pub fn take(environment: usize) -> Vec<LogLine> {
    let mut lines = LINES.lock().unwrap_or_else(|e| e.into_inner());
    let (mine, rest): (Vec<_>, Vec<_>) =
        lines.drain(..).partition(|l| l.environment == environment);
    *lines = rest;
    mine
}
