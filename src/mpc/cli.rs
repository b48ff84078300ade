//! Command-line entry point (placeholder until this module's issue lands).

use std::process::ExitCode;

/// Runs the subcommand with the arguments after its name.
pub fn main(_args: &[String]) -> ExitCode {
    eprintln!("not built yet");
    ExitCode::from(2)
}
