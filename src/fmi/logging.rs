//! Messages to the importer's logger callback, by category, honouring fmi2SetDebugLogging and
//! fmi3SetDebugLogging. The two standards' callbacks differ (FMI 2.0's is variadic and takes the
//! instance name, FMI 3.0's takes the message itself); both are declared here, in their C form,
//! so that the ABI layers alias them and the core never depends on either layer.

use std::ffi::{c_char, c_int, c_void, CString};

use super::Status;

/// The log categories declared in modelDescription.xml, with their descriptions.
pub const LOG_CATEGORIES: [(&str, &str); 4] = [
    (
        "logEvents",
        "Events and progress messages (shown when debug logging is on)",
    ),
    ("logStatusWarning", "Warnings, e.g. a solver fallback"),
    (
        "logStatusError",
        "Errors: bad input, illegal calls, failed steps",
    ),
    ("logAll", "All of the above"),
];

/// `fmi2CallbackLogger` (FMI 2.0, `fmi2FunctionTypes.h`): variadic; lario always calls it with
/// the format `"%s"`.
pub type Fmi2CallbackLogger = unsafe extern "C" fn(
    component_environment: *mut c_void,
    instance_name: *const c_char,
    status: c_int,
    category: *const c_char,
    message: *const c_char,
    ...
);

/// `fmi3LogMessageCallback` (FMI 3.0, `fmi3FunctionTypes.h`): not variadic, no instance name.
pub type Fmi3LogMessageCallback = unsafe extern "C" fn(
    instance_environment: *mut c_void,
    status: c_int,
    category: *const c_char,
    message: *const c_char,
);

/// The importer's callback, in the form of the standard the instance was made by.
#[derive(Clone, Copy)]
enum Sink {
    Fmi2(Fmi2CallbackLogger),
    Fmi3(Fmi3LogMessageCallback),
}

/// The importer's logger and which categories are on.
#[derive(Clone)]
pub struct Logger {
    callback: Option<Sink>,
    environment: *mut c_void,
    instance_name: CString,
    /// logEvents.
    pub events: bool,
    /// logStatusWarning.
    pub warnings: bool,
    /// logStatusError.
    pub errors: bool,
}

// SAFETY: the environment pointer is the importer's and is never dereferenced here, only
// passed back to the importer's own callback, which the C API contract (part 6, see
// `crate::fmi::ffi`) lets any call on the instance make, whichever thread the importer calls
// from.
unsafe impl Send for Logger {}

impl Logger {
    /// A logger for one FMI 2.0 instance. Warnings and errors are on from the start (an FMU
    /// that cannot go on says why); events follow `logging_on`, as in the Reference FMUs.
    ///
    /// # Safety
    ///
    /// `callback`, if any, and `environment` are an importer's and keep part 6 of the C API
    /// contract ([`ffi`](super::ffi#safety)) while the logger lives: the callback has the
    /// standard's variadic signature and may be called with `environment`.
    pub unsafe fn new_fmi2(
        callback: Option<Fmi2CallbackLogger>,
        environment: *mut c_void,
        instance_name: &str,
        logging_on: bool,
    ) -> Logger {
        Logger {
            callback: callback.map(Sink::Fmi2),
            environment,
            instance_name: to_c_string(instance_name),
            events: logging_on,
            warnings: true,
            errors: true,
        }
    }

    /// A logger for one FMI 3.0 instance: the same categories and rules as [`Logger::new_fmi2`].
    ///
    /// # Safety
    ///
    /// `callback`, if any, and `environment` are an importer's and keep part 6 of the C API
    /// contract as FMI 3.0 reads it ([`ffi`](super::ffi#safety)) while the logger lives: the
    /// callback has the standard's `fmi3LogMessageCallback` signature and may be called with
    /// `environment`.
    pub unsafe fn new_fmi3(
        callback: Option<Fmi3LogMessageCallback>,
        environment: *mut c_void,
        instance_name: &str,
        logging_on: bool,
    ) -> Logger {
        Logger {
            callback: callback.map(Sink::Fmi3),
            environment,
            instance_name: to_c_string(instance_name),
            events: logging_on,
            warnings: true,
            errors: true,
        }
    }

    /// Sends `message` if its category is on.
    pub fn log(&self, status: Status, category: &str, message: &str) {
        let enabled = match category {
            "logEvents" => self.events,
            "logStatusWarning" => self.warnings,
            _ => self.errors,
        };
        if !enabled {
            return;
        }
        let category = to_c_string(category);
        let message = to_c_string(&capped(message));
        match self.callback {
            None => {}
            Some(Sink::Fmi3(callback)) => {
                // SAFETY: the FMI 3.0 callback contract, as `Logger::new_fmi3` requires; both
                // strings are NUL-terminated and live during the call (FMI 3.0 passes the
                // message itself, no format).
                unsafe {
                    callback(
                        self.environment,
                        status as c_int,
                        category.as_ptr(),
                        message.as_ptr(),
                    )
                }
            }
            Some(Sink::Fmi2(callback)) => {
                // "%s" keeps a '%' inside a message harmless.
                // SAFETY: part 6 of the contract, as `Logger::new` requires; the three strings are
                // NUL-terminated and live during the call, and "%s" consumes exactly the one
                // `char*` that follows it.
                unsafe {
                    callback(
                        self.environment,
                        self.instance_name.as_ptr(),
                        status as c_int,
                        category.as_ptr(),
                        c"%s".as_ptr(),
                        message.as_ptr(),
                    )
                };
            }
        }
    }

    /// An error (category logStatusError).
    pub fn error(&self, message: &str) {
        self.log(Status::Error, "logStatusError", message);
    }

    /// fmi2SetDebugLogging and fmi3SetDebugLogging: with no categories, every category follows
    /// `on`; otherwise only the named ones. An unknown name is an error.
    pub fn set_debug_logging(&mut self, on: bool, categories: &[String]) -> Result<(), String> {
        if categories.is_empty() {
            self.events = on;
            self.warnings = on;
            self.errors = on;
            return Ok(());
        }
        for category in categories {
            match category.as_str() {
                "logEvents" => self.events = on,
                "logStatusWarning" => self.warnings = on,
                "logStatusError" => self.errors = on,
                "logAll" => {
                    self.events = on;
                    self.warnings = on;
                    self.errors = on;
                }
                other => {
                    return Err(format!(
                        "unknown log category {other:?}; the categories are logEvents, \
                         logStatusWarning, logStatusError and logAll"
                    ))
                }
            }
        }
        Ok(())
    }
}

/// The longest message passed to the importer \[bytes\]: every echo of a value is capped where
/// it is made ([`crate::text`]), and this catches what a message could still carry (a long
/// path, a parser's quote).
pub const MESSAGE_MAX_BYTES: usize = 4096;

/// `message`, cut at [`MESSAGE_MAX_BYTES`] (on a character boundary) with its length noted.
pub fn capped(message: &str) -> std::borrow::Cow<'_, str> {
    if message.len() <= MESSAGE_MAX_BYTES {
        return message.into();
    }
    let mut cut = MESSAGE_MAX_BYTES;
    while !message.is_char_boundary(cut) {
        cut -= 1;
    }
    format!(
        "{}… (message of {} bytes cut at {MESSAGE_MAX_BYTES})",
        &message[..cut],
        message.len()
    )
    .into()
}

/// A C string of `text`, with interior NULs replaced so no message is lost.
pub fn to_c_string(text: &str) -> CString {
    CString::new(text.replace('\0', "\\0")).unwrap_or_default()
}
