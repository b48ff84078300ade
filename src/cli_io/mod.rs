//! The file handling of the `lario` command line, one module per concern, used by every
//! subcommand (`lario solve`, `lario forecast`, `lario verify`):
//!
//! - [`input`]: reading PROBLEM.json or a history CSV: a regular file or standard input (`-`),
//!   at most [`input::MAX_INPUT_BYTES`], never a FIFO or a device that would block or not end;
//! - [`output`]: writing `--out` (and `lario verify`'s files): a regular file is replaced whole
//!   through a temporary file, keeping its mode and owner, a symlink's target is written and not
//!   the link, character devices and FIFOs are written through, and a file the process could not
//!   have written in place is refused;
//! - [`interrupt`]: the signal handling that removes a temporary file on SIGINT, SIGTERM and
//!   SIGHUP, and turns a file-size limit (SIGXFSZ) into a write error;
//! - [`counts`]: the caps of every count option, checked while the arguments are parsed, before
//!   anything is allocated.
//!
//! The rules, and why, are in docs/hardening.md ("Outputs and inputs of the command line").

pub mod counts;
pub mod input;
pub mod interrupt;
pub mod output;
