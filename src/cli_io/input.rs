//! Reading a command's input file (`lario solve --input`, `lario forecast --history`).
//!
//! An input is a regular file or standard input, of at most [`MAX_INPUT_BYTES`]:
//! - `-` is standard input, and so is any other name of it (`/dev/stdin`, `/proc/self/fd/0`):
//!   read up to the cap, whatever it is (a pipe, a file, a terminal);
//! - any other path must be a regular file: a FIFO would wait for a writer for ever and a device
//!   such as `/dev/zero` never ends, so both are refused at once, as is a folder;
//! - the buffer of a regular file is reserved fallibly from its size before it is read, and a
//!   file that grows past the cap while it is read is refused.

use std::io::{Error, ErrorKind, Read};
use std::path::Path;

/// The largest input read, in bytes: the problem type's largest problem
/// ([`crate::mpc::problem::MAX_SCENARIO_VALUES`] numbers) as JSON, or 65 years of hourly rows
/// as CSV, take well under this.
pub const MAX_INPUT_BYTES: u64 = 256 * 1024 * 1024;

/// The name of standard input as an input path.
pub const STANDARD_INPUT: &str = "-";

/// The bytes of the input at `path` (see the module documentation). The error says why, for a
/// message `cannot read <path>: <error>`.
pub fn read_input(path: &Path) -> std::io::Result<Vec<u8>> {
    if path.as_os_str() == STANDARD_INPUT {
        return read_capped(std::io::stdin().lock(), 0, MAX_INPUT_BYTES);
    }
    let metadata = std::fs::metadata(path)?;
    if is_standard_input(&metadata) {
        return read_capped(std::io::stdin().lock(), 0, MAX_INPUT_BYTES);
    }
    if metadata.is_dir() {
        return Err(Error::new(ErrorKind::InvalidInput, "it is a folder"));
    }
    if !metadata.is_file() {
        return Err(Error::new(
            ErrorKind::InvalidInput,
            "not a regular file (a FIFO or a device is not read; `-` reads standard input)",
        ));
    }
    if metadata.len() > MAX_INPUT_BYTES {
        return Err(too_large(metadata.len()));
    }
    read_capped(std::fs::File::open(path)?, metadata.len(), MAX_INPUT_BYTES)
}

/// Reads `source` to its end into a buffer first reserved for `expected` bytes; an error past
/// `cap` bytes (read no further).
fn read_capped(source: impl Read, expected: u64, cap: u64) -> std::io::Result<Vec<u8>> {
    let mut bytes = Vec::new();
    bytes
        .try_reserve_exact(expected.min(cap) as usize)
        .map_err(|_| Error::new(ErrorKind::OutOfMemory, "no memory for the file"))?;
    source.take(cap + 1).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > cap {
        return Err(if expected > 0 {
            Error::new(
                ErrorKind::InvalidInput,
                "it grew past the size cap while read",
            )
        } else {
            Error::new(
                ErrorKind::InvalidInput,
                format!("more than the {cap} bytes accepted"),
            )
        });
    }
    Ok(bytes)
}

fn too_large(bytes: u64) -> Error {
    Error::new(
        ErrorKind::InvalidInput,
        format!("{bytes} bytes, more than the {MAX_INPUT_BYTES} accepted"),
    )
}

/// Whether `metadata` is the file that standard input is open on (`/dev/stdin` and the like).
fn is_standard_input(metadata: &std::fs::Metadata) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        // SAFETY: fstat on descriptor 0 writes only into `stat`.
        let mut stat: libc::stat = unsafe { std::mem::zeroed() };
        if unsafe { libc::fstat(0, &mut stat) } != 0 {
            return false;
        }
        // A regular file is read by its name like any other (it has a size to reserve).
        !metadata.is_file()
            && stat.st_dev as u64 == metadata.dev()
            && stat.st_ino as u64 == metadata.ino()
    }
    #[cfg(not(unix))]
    {
        let _ = metadata;
        false
    }
}

/// The input at `path` as UTF-8 text.
pub fn read_text(path: &Path) -> Result<String, TextError> {
    let bytes = read_input(path).map_err(TextError::Read)?;
    String::from_utf8(bytes).map_err(|e| TextError::NotUtf8(e.utf8_error()))
}

/// Why [`read_text`] returned no text.
#[derive(Debug, thiserror::Error)]
pub enum TextError {
    /// The input could not be read (an I/O failure, or not an input lario reads).
    #[error("{0}")]
    Read(std::io::Error),
    /// The bytes are not UTF-8 text.
    #[error("not UTF-8 text ({0})")]
    NotUtf8(std::str::Utf8Error),
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_folder_and_a_missing_file_are_refused() {
        let dir = std::env::temp_dir();
        let error = read_input(&dir).unwrap_err();
        assert!(error.to_string().contains("folder"), "{error}");
        let error = read_input(&dir.join("lario-no-such-input.json")).unwrap_err();
        assert_eq!(error.kind(), ErrorKind::NotFound);
    }

    #[test]
    fn a_reader_past_the_cap_is_refused_and_one_at_the_cap_is_read() {
        let at_cap = std::io::repeat(b' ').take(1000);
        assert_eq!(read_capped(at_cap, 0, 1000).unwrap().len(), 1000);
        // An endless source (standard input on /dev/zero) stops at the cap.
        let error = read_capped(std::io::repeat(0), 0, 1000).unwrap_err();
        assert!(
            error.to_string().contains("more than the 1000 bytes"),
            "{error}"
        );
        let error = read_capped(std::io::repeat(0), 10, 1000).unwrap_err();
        assert!(error.to_string().contains("grew"), "{error}");
    }
}
