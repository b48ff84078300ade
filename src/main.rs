//! `lario`: the command line (`lario solve`, `lario forecast`, `lario verify`).
//!
//! One convention for every subcommand:
//! - the result is one JSON document, pretty-printed with a trailing newline, written to
//!   `--out` or to standard output;
//! - exit status 0 when it was written, 1 for an I/O failure, 2 for bad arguments or input;
//! - a failure is one line on standard error, `lario <command>: <message>`. Errors in the
//!   arguments themselves (an unknown option or subcommand, a value out of range) are clap's
//!   message with the usage, also exit status 2; `--help` exits 0.

use std::io::Write;
use std::path::Path;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use serde::Serialize;

use lario::forecast::cli::ForecastArgs;
use lario::mpc::cli::SolveArgs;
use lario::verify::cli::VerifyArgs;

/// Scenario-based MPC for water reservoirs: one step of the scenario problem, or the inflow
/// forecaster, from the command line.
#[derive(Debug, Parser)]
#[command(
    name = "lario",
    version,
    subcommand_required = true,
    arg_required_else_help = true
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Solve one step of the scenario MPC problem (the paper's eq. MPC) from PROBLEM.json and
    /// write RESULT.json (docs/solve-cli.md).
    Solve(SolveArgs),
    /// Fit Prophet's default model to a history (exact MAP), forecast it and simulate K
    /// scenario paths (docs/forecast.md).
    Forecast(ForecastArgs),
    /// Verify the scenario models' forecasts on the Lake Como record's windows: coverage,
    /// PIT, CRPS and skill against climatology and persistence (docs/scenarios.md).
    Verify(VerifyArgs),
}

/// How a subcommand failed.
struct Failure {
    /// Bad arguments or input (exit status 2) rather than I/O (exit status 1).
    bad_input: bool,
    message: String,
}

impl Failure {
    fn exit_code(&self) -> ExitCode {
        ExitCode::from(if self.bad_input { 2 } else { 1 })
    }
}

fn main() -> ExitCode {
    let cli = Cli::try_parse().unwrap_or_else(|error| error.exit());
    let (name, outcome) = match &cli.command {
        Command::Solve(args) => (
            "solve",
            lario::mpc::cli::run(args)
                .map_err(|e| Failure {
                    bad_input: e.is_bad_input(),
                    message: e.to_string(),
                })
                .and_then(|output| write_json(&output, args.out.as_deref())),
        ),
        Command::Forecast(args) => (
            "forecast",
            lario::forecast::cli::run(args)
                .map_err(|e| Failure {
                    bad_input: lario::forecast::cli::is_bad_input(&e),
                    message: e.to_string(),
                })
                .and_then(|output| write_json(&output, args.out.as_deref())),
        ),
        Command::Verify(args) => (
            "verify",
            lario::verify::cli::run_cli(args)
                .map_err(|e| Failure {
                    bad_input: e.is_bad_input(),
                    message: e.to_string(),
                })
                .and_then(|output| write_json(&output, args.out.as_deref())),
        ),
    };
    match outcome {
        Ok(()) => ExitCode::SUCCESS,
        Err(failure) => {
            eprintln!("lario {name}: {}", failure.message);
            failure.exit_code()
        }
    }
}

/// Writes `value` as pretty JSON with a trailing newline to `out`, or to standard output.
fn write_json(value: &impl Serialize, out: Option<&Path>) -> Result<(), Failure> {
    let io = |message: String| Failure {
        bad_input: false,
        message,
    };
    let mut text = serde_json::to_string_pretty(value)
        .map_err(|e| io(format!("cannot encode the result: {e}")))?;
    text.push('\n');
    match out {
        Some(path) => std::fs::write(path, text)
            .map_err(|e| io(format!("cannot write {}: {e}", path.display()))),
        None => {
            let mut stdout = std::io::stdout().lock();
            stdout
                .write_all(text.as_bytes())
                .and_then(|()| stdout.flush())
                .map_err(|e| io(format!("cannot write to standard output: {e}")))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::error::ErrorKind;
    use clap::CommandFactory;

    fn parse(argv: &[&str]) -> Result<Cli, clap::Error> {
        Cli::try_parse_from(argv)
    }

    #[test]
    fn the_command_definition_is_consistent() {
        Cli::command().debug_assert();
    }

    #[test]
    fn help_exits_0_and_lists_both_subcommands() {
        for argv in [
            &["lario", "--help"][..],
            &["lario", "help"],
            &["lario", "solve", "--help"],
            &["lario", "forecast", "--help"],
            &["lario", "verify", "--help"],
        ] {
            let error = parse(argv).unwrap_err();
            assert_eq!(error.kind(), ErrorKind::DisplayHelp, "{argv:?}");
            assert_eq!(error.exit_code(), 0, "{argv:?}");
        }
        let help = Cli::command().render_long_help().to_string();
        assert!(
            help.contains("solve") && help.contains("forecast"),
            "{help}"
        );
    }

    #[test]
    fn an_unknown_or_missing_subcommand_exits_2() {
        let error = parse(&["lario", "simulate"]).unwrap_err();
        assert_eq!(error.kind(), ErrorKind::InvalidSubcommand);
        assert_eq!(error.exit_code(), 2);
        let error = parse(&["lario"]).unwrap_err();
        assert_eq!(error.exit_code(), 2);
    }

    #[test]
    fn forecast_takes_scenarios_and_the_older_samples() {
        for flag in ["--scenarios", "--samples"] {
            let cli = parse(&["lario", "forecast", "--history", "h.csv", flag, "17"]).unwrap();
            let Command::Forecast(args) = cli.command else {
                panic!("not forecast")
            };
            assert_eq!(args.scenarios, 17, "{flag}");
        }
        let cli = parse(&["lario", "forecast", "--history", "h.csv"]).unwrap();
        let Command::Forecast(args) = cli.command else {
            panic!("not forecast")
        };
        assert_eq!(
            args.scenarios,
            lario::constants::PROPHET_UNCERTAINTY_SAMPLES
        );
        assert_eq!(args.horizon, lario::constants::HORIZON_STEPS);
        // The command's default model is Prophet's (its agreement with Prophet is tested
        // through it); --model selects the other, and an unknown one is a usage error.
        assert_eq!(args.model, lario::forecast::ScenarioModel::ProphetHourly);
        let cli = parse(&[
            "lario",
            "forecast",
            "--history",
            "h.csv",
            "--model",
            "prophet-daily-ar",
        ])
        .unwrap();
        let Command::Forecast(args) = cli.command else {
            panic!("not forecast")
        };
        assert_eq!(args.model, lario::forecast::ScenarioModel::ProphetDailyAr);
        let error = parse(&[
            "lario",
            "forecast",
            "--history",
            "h.csv",
            "--model",
            "arima",
        ])
        .unwrap_err();
        assert_eq!(error.exit_code(), 2);
        assert!(error.to_string().contains("prophet-daily-ar"), "{error}");
        // The older name works but is not advertised.
        let mut command = Cli::command();
        let help = command
            .find_subcommand_mut("forecast")
            .unwrap()
            .render_long_help()
            .to_string();
        assert!(
            help.contains("--scenarios") && !help.contains("--samples"),
            "{help}"
        );
    }

    #[test]
    fn solve_defaults_to_the_librarys_solver() {
        let cli = parse(&["lario", "solve", "--input", "p.json"]).unwrap();
        let Command::Solve(args) = cli.command else {
            panic!("not solve")
        };
        assert_eq!(args.solver, lario::mpc::DEFAULT_SOLVER);
    }
}
