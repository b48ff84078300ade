//! `lario`: the command line (`lario solve`, `lario forecast`, `lario verify`, `lario bound`).
//!
//! One convention for every subcommand:
//! - the result is one JSON document, pretty-printed with a trailing newline, written to
//!   `--out` or to standard output;
//! - exit status 0 when it was written, 1 for an I/O failure, 2 for bad arguments or input;
//! - a failure is one line on standard error, `lario <command>: <message>`. Errors in the
//!   arguments themselves (an unknown option or subcommand, a value out of range) are clap's
//!   message with the usage, also exit status 2; `--help` exits 0. Integer options take
//!   negative numbers as numbers, which their ranges then refuse (`--repeat -1` is "-1 is
//!   not in 1..", not a missing value);
//! - `--out` is written by `lario::cli_io::output`'s rules: a regular file is replaced whole
//!   through a temporary file (keeping its mode and owner), so a run that fails or is killed
//!   leaves the previous file as it was; a symlink's target is written, not the link; character
//!   devices and FIFOs are written through; a file the process could not have written in place
//!   is refused. A write error (a full disk, a file-size limit) says "cannot write" and leaves no
//!   temporary file, nor does SIGINT, SIGTERM or SIGHUP (`lario::cli_io::interrupt`); a closed
//!   or broken standard output is an error (exit status 1), never a silent success or a panic;
//! - `--input -` and `--history -` read standard input; any other input must be a regular file
//!   (`lario::cli_io::input`), both at most 256 MiB;
//! - every count option is capped before anything is allocated (`lario::cli_io::counts`).

use std::io::Write;
use std::path::Path;
use std::process::ExitCode;

use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};
use serde::Serialize;

use lario::bound::cli::BoundArgs;
use lario::cli_io::{counts, interrupt, output};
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
    /// The perfect-foresight bound on windows of the record, beside the historical regulation
    /// and the sop rule (docs/bound.md).
    Bound(BoundArgs),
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

fn parse_cli() -> Result<Cli, clap::Error> {
    parse_cli_from(std::env::args_os())
}

fn parse_cli_from<I, T>(argv: I) -> Result<Cli, clap::Error>
where
    I: IntoIterator<Item = T>,
    T: Into<std::ffi::OsString> + Clone,
{
    let mut command = Cli::command();
    let matches = command.try_get_matches_from_mut(argv)?;
    Cli::from_arg_matches(&matches).map_err(|e| e.format(&mut command))
}

/// The cap that depends on two options (K·H of a forecast), checked before the run.
fn check_counts(command: &Command) -> Result<(), (&'static str, String)> {
    match command {
        Command::Forecast(args) => {
            // The paths hold --horizon hourly plus --horizon-days daily steps.
            let (name, steps) = if args.horizon_days > 0 {
                (
                    "(--horizon + --horizon-days)",
                    args.horizon.saturating_add(args.horizon_days),
                )
            } else {
                ("--horizon", args.horizon)
            };
            counts::check_scenario_values("--scenario-count", args.scenario_count, name, steps)
                .map_err(|e| ("forecast", e))
        }
        // lario verify's K and H caps bound K·H below the cap by themselves.
        Command::Verify(_) | Command::Solve(_) | Command::Bound(_) => Ok(()),
    }
}

fn main() -> ExitCode {
    // First: a signal from here on removes a temporary output file (cli_io::interrupt).
    interrupt::install();
    let cli = parse_cli().unwrap_or_else(|error| error.exit());
    if let Err((name, message)) = check_counts(&cli.command) {
        let _ = writeln!(std::io::stderr(), "lario {name}: {message}");
        return ExitCode::from(2);
    }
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
        Command::Bound(args) => (
            "bound",
            lario::bound::cli::run_cli(args)
                .map_err(|e| Failure {
                    bad_input: e.is_bad_input(),
                    message: e.to_string(),
                })
                .and_then(|output| {
                    for (path, text) in &output.files {
                        output::write_file(path, text.as_bytes()).map_err(|e| Failure {
                            bad_input: false,
                            message: e.to_string(),
                        })?;
                    }
                    write_json(&output.json, args.out.as_deref())
                }),
        ),
    };
    match outcome {
        Ok(()) => ExitCode::SUCCESS,
        Err(failure) => {
            // `eprintln!` panics when standard error is gone; the exit status still tells.
            let _ = writeln!(std::io::stderr(), "lario {name}: {}", failure.message);
            failure.exit_code()
        }
    }
}

/// Writes `value` as pretty JSON with a trailing newline to `out` (by the rules of
/// [`output`]), or to standard output.
fn write_json(value: &impl Serialize, out: Option<&Path>) -> Result<(), Failure> {
    let io = |message: String| Failure {
        bad_input: false,
        message,
    };
    let mut text = serde_json::to_string_pretty(value)
        .map_err(|e| io(format!("cannot encode the result: {e}")))?;
    text.push('\n');
    output::write_output(out, text.as_bytes()).map_err(|e| io(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::error::ErrorKind;
    use clap::CommandFactory;

    fn parse(argv: &[&str]) -> Result<Cli, clap::Error> {
        parse_cli_from(argv)
    }

    #[test]
    fn negative_numbers_parse_and_are_refused_by_their_range() {
        for argv in [
            &["lario", "solve", "--input", "p.json", "--repeat", "-1"][..],
            &["lario", "solve", "--input", "p.json", "--max-iter", "-5"],
            &[
                "lario",
                "forecast",
                "--history",
                "h.csv",
                "--scenarios",
                "-3",
            ],
            &["lario", "forecast", "--history", "h.csv", "--horizon", "-1"],
            &["lario", "forecast", "--history", "h.csv", "--repeat", "0"],
        ] {
            let error = parse(argv).unwrap_err();
            assert_eq!(error.kind(), ErrorKind::ValueValidation, "{argv:?}");
            assert!(error.to_string().contains("is not in"), "{argv:?}: {error}");
            assert_eq!(error.exit_code(), 2);
        }
        let cli = parse(&["lario", "solve", "--input", "p.json", "--repeat", "3"]).unwrap();
        let Command::Solve(args) = cli.command else {
            panic!("not solve")
        };
        assert_eq!(args.repeat, 3);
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
        for flag in ["--scenario-count", "--scenarios", "--samples"] {
            let cli = parse(&["lario", "forecast", "--history", "h.csv", flag, "17"]).unwrap();
            let Command::Forecast(args) = cli.command else {
                panic!("not forecast")
            };
            assert_eq!(args.scenario_count, 17, "{flag}");
        }
        let cli = parse(&["lario", "forecast", "--history", "h.csv"]).unwrap();
        let Command::Forecast(args) = cli.command else {
            panic!("not forecast")
        };
        assert_eq!(
            args.scenario_count,
            lario::constants::PROPHET_UNCERTAINTY_SAMPLES
        );
        assert_eq!(args.horizon, lario::constants::HORIZON_STEPS);
        // The command's default model is the controller's; --scenario-model (or the older
        // --model) selects the other, and an unknown one is a usage error.
        assert_eq!(
            args.scenario_model,
            lario::controller::defaults::SCENARIO_MODEL
        );
        for flag in ["--scenario-model", "--model"] {
            let cli = parse(&[
                "lario",
                "forecast",
                "--history",
                "h.csv",
                flag,
                "prophet-hourly",
            ])
            .unwrap();
            let Command::Forecast(args) = cli.command else {
                panic!("not forecast")
            };
            assert_eq!(
                args.scenario_model,
                lario::forecast::ScenarioModel::ProphetHourly
            );
        }
        let error = parse(&[
            "lario",
            "forecast",
            "--history",
            "h.csv",
            "--scenario-model",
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
            help.contains("--scenario-count") && !help.contains("--samples"),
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
