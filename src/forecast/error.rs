//! The forecaster's error type.

use std::path::PathBuf;

/// Everything that can go wrong in [`crate::forecast`]. Bad input is reported, never panics.
#[derive(Debug, thiserror::Error)]
pub enum ForecastError {
    /// A file could not be opened or read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A line of a history CSV is malformed.
    #[error("{path}, line {line}: {message}")]
    CsvLine {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// A history file as a whole is unusable (empty, too few rows, ...).
    #[error("{path}: {message}")]
    CsvFile {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A history (from any source) breaks a rule: too few rows, ±inf, unsorted or duplicate
    /// timestamps, or an appended point that is not after the last one.
    #[error("invalid history: {0}")]
    InvalidHistory(String),
    /// An option or argument is out of its domain (negative horizon, bad prior scale, ...).
    #[error("invalid option: {0}")]
    InvalidOption(String),
    /// The MAP solver failed (should not happen; reported rather than returning a bad fit).
    #[error("fit failed: {0}")]
    Fit(String),
    /// A serialized forecaster state could not be decoded.
    #[error("invalid forecaster state: {0}")]
    State(String),
}
