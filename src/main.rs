//! `lario`: command-line entry points (`lario solve`, `lario forecast`).

use std::process::ExitCode;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().collect();
    match args.get(1).map(String::as_str) {
        Some("solve") => lario::mpc::cli::main(&args[2..]),
        Some("forecast") => lario::forecast::cli::main(&args[2..]),
        _ => {
            eprintln!(
                "usage: lario <solve|forecast> [options]   (lario <command> --help for details)"
            );
            ExitCode::from(2)
        }
    }
}
