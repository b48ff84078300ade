//! What a signal does to a write in progress.
//!
//! [`output`](super::output) writes a replacement into a temporary file, which on Linux has no
//! name at all while it is written (`O_TMPFILE`): a process killed then, even by SIGKILL, leaves
//! nothing. The temporary gets a name only for the two calls that publish it (a `linkat` to
//! `.<name>.<pid>.<n>.tmp` and the `rename` over the target), and for the whole write where the
//! filesystem has no `O_TMPFILE`. That name is registered here, and the handler of SIGINT,
//! SIGTERM and SIGHUP removes it before the process dies of the signal.
//!
//! The handler does only what is async-signal-safe: an atomic load of the registered name (a C
//! string that is never freed, so a handler on any thread never reads freed memory; a process
//! writes a handful of files), `unlink`, `sigaction` back to the default action and `raise`.
//! When it returns the signal, blocked while the handler ran, is delivered with its default
//! action, so the process ends as killed by that signal (a shell reports 130 for SIGINT and 143
//! for SIGTERM), as it would without the handler. A flag that the writer polls would not do:
//! the signal mostly comes while the solver or the fit runs, far from any write loop.
//!
//! A signal that was ignored when the process started (a background job's SIGINT, `nohup`'s
//! SIGHUP) stays ignored. SIGXFSZ is ignored, so that a write past a file-size limit (`ulimit
//! -f`) fails with EFBIG, which is reported and cleaned up like any write error, instead of
//! killing the process with the temporary file left behind.

//!
//! Elsewhere than on Unix nothing is installed and a registration does nothing.

use std::ffi::c_char;
use std::path::Path;
use std::ptr;
use std::sync::atomic::{AtomicPtr, Ordering};

/// The signals whose handler removes the registered temporary file.
#[cfg(unix)]
pub const CLEANUP_SIGNALS: [libc::c_int; 3] = [libc::SIGINT, libc::SIGTERM, libc::SIGHUP];

/// The temporary file to remove on a signal: a leaked C string, or null.
static TEMPORARY: AtomicPtr<c_char> = AtomicPtr::new(ptr::null_mut());

/// The registration of a temporary file's name; dropping it unregisters the name (it does not
/// remove the file).
#[derive(Debug)]
pub struct Registration {
    name: *mut c_char,
}

/// Registers `path` as the temporary file that a signal removes, replacing any earlier
/// registration (the writer has one temporary file at a time). Register a name before the file
/// is created under it: a signal in between then unlinks a name that does not exist yet, which
/// is harmless, where the other order would leave the file.
pub fn register(path: &Path) -> Registration {
    #[cfg(unix)]
    {
        use std::os::unix::ffi::OsStrExt;
        // A path with a NUL byte cannot name a file; the open that follows fails on it.
        let name = std::ffi::CString::new(path.as_os_str().as_bytes())
            .map(|c| c.into_raw())
            .unwrap_or(ptr::null_mut());
        TEMPORARY.store(name, Ordering::SeqCst);
        Registration { name }
    }
    #[cfg(not(unix))]
    {
        let _ = path;
        Registration {
            name: ptr::null_mut(),
        }
    }
}

impl Drop for Registration {
    fn drop(&mut self) {
        // Only this registration's name: a later one stays registered.
        let _ = TEMPORARY.compare_exchange(
            self.name,
            ptr::null_mut(),
            Ordering::SeqCst,
            Ordering::SeqCst,
        );
    }
}

/// The handler of [`CLEANUP_SIGNALS`]: removes the registered temporary file and ends the
/// process by the signal's default action. Async-signal-safe calls only.
#[cfg(unix)]
extern "C" fn remove_temporary_and_die(signal: libc::c_int) {
    let name = TEMPORARY.swap(ptr::null_mut(), Ordering::SeqCst);
    // SAFETY: `name` is null or a C string that is never freed; unlink, sigaction and raise
    // are async-signal-safe (POSIX.1-2008 §2.4.3).
    unsafe {
        if !name.is_null() {
            libc::unlink(name);
        }
        let mut default: libc::sigaction = std::mem::zeroed();
        default.sa_sigaction = libc::SIG_DFL;
        libc::sigaction(signal, &default, ptr::null_mut());
        libc::raise(signal);
    }
}

/// Installs the handler of [`CLEANUP_SIGNALS`] (where the signal is not ignored) and ignores
/// SIGXFSZ. Call once, at the start of `main`.
#[cfg(unix)]
pub fn install() {
    for signal in CLEANUP_SIGNALS {
        // SAFETY: sigaction with a zeroed struct reads the current action; the new action's
        // handler only makes async-signal-safe calls.
        unsafe {
            let mut current: libc::sigaction = std::mem::zeroed();
            if libc::sigaction(signal, ptr::null(), &mut current) != 0
                || current.sa_sigaction == libc::SIG_IGN
            {
                continue;
            }
            let mut action: libc::sigaction = std::mem::zeroed();
            let handler: extern "C" fn(libc::c_int) = remove_temporary_and_die;
            action.sa_sigaction = handler as libc::sighandler_t;
            libc::sigemptyset(&mut action.sa_mask);
            for other in CLEANUP_SIGNALS {
                libc::sigaddset(&mut action.sa_mask, other);
            }
            libc::sigaction(signal, &action, ptr::null_mut());
        }
    }
    // SAFETY: setting a signal to SIG_IGN.
    unsafe {
        libc::signal(libc::SIGXFSZ, libc::SIG_IGN);
    }
}

/// Nothing to install elsewhere than on Unix.
#[cfg(not(unix))]
pub fn install() {}
