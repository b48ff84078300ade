//! `lario`: the command line (`lario solve`, `lario forecast`, `lario verify`).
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
//! - `--out` is written to a temporary file in the same folder and renamed over the target,
//!   so a run that fails or is killed leaves the previous file as it was; a write error says
//!   "cannot write"; a closed or broken standard output is an error (exit status 1), never a
//!   silent success or a panic.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};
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

/// The most scenario values `--scenario-count` × (`--horizon` + `--horizon-days`) a forecast
/// may ask for, checked
/// before the sampler allocates them: the problem type's cap.
const MAX_FORECAST_VALUES: usize = lario::mpc::problem::MAX_SCENARIO_VALUES;

/// A parser for an integer option that reads any integer, negative ones included, and refuses
/// what lies outside `min..=max` by its range.
fn ranged<T>(min: i128, max: i128) -> impl Fn(&str) -> Result<T, String> + Clone + Send + Sync
where
    T: TryFrom<i128> + Send + Sync + Clone + 'static,
{
    move |text: &str| {
        let value: i128 = text
            .trim()
            .parse()
            .map_err(|_| format!("{text:?} is not an integer"))?;
        if !(min..=max).contains(&value) {
            return Err(format!("{value} is not in {min}..={max}"));
        }
        T::try_from(value).map_err(|_| format!("{value} is not in {min}..={max}"))
    }
}

/// The command with the integer options' parsers of [`ranged`], and negative numbers read as
/// values: one place for both subcommands, whose argument structs stay plain.
fn command() -> clap::Command {
    let usize_max = usize::MAX as i128;
    Cli::command()
        .mut_subcommand("solve", |c| {
            c.allow_negative_numbers(true)
                .mut_arg("repeat", |a| {
                    a.value_parser(clap::builder::ValueParser::new(ranged::<usize>(
                        1, usize_max,
                    )))
                })
                .mut_arg("max_iter", |a| {
                    a.value_parser(clap::builder::ValueParser::new(ranged::<u32>(
                        1,
                        u32::MAX as i128,
                    )))
                })
        })
        .mut_subcommand("forecast", |c| {
            c.allow_negative_numbers(true)
                .mut_arg("repeat", |a| {
                    a.value_parser(clap::builder::ValueParser::new(ranged::<usize>(
                        1, usize_max,
                    )))
                })
                .mut_arg("horizon", |a| {
                    a.value_parser(clap::builder::ValueParser::new(ranged::<usize>(
                        1,
                        lario::mpc::problem::MAX_HORIZON as i128,
                    )))
                })
                .mut_arg("scenario_count", |a| {
                    a.value_parser(clap::builder::ValueParser::new(ranged::<usize>(
                        1,
                        lario::mpc::problem::MAX_SCENARIO_COUNT as i128,
                    )))
                })
                .mut_arg("horizon_days", |a| {
                    a.value_parser(clap::builder::ValueParser::new(ranged::<usize>(
                        0,
                        lario::forecast::horizon::MAX_HORIZON_DAYS as i128,
                    )))
                })
                .mut_arg("path_seed", |a| {
                    a.value_parser(clap::builder::ValueParser::new(ranged::<u64>(
                        0,
                        u64::MAX as i128,
                    )))
                })
        })
}

fn parse_cli() -> Result<Cli, clap::Error> {
    parse_cli_from(std::env::args_os())
}

fn parse_cli_from<I, T>(argv: I) -> Result<Cli, clap::Error>
where
    I: IntoIterator<Item = T>,
    T: Into<std::ffi::OsString> + Clone,
{
    let mut command = command();
    let matches = command.try_get_matches_from_mut(argv)?;
    Cli::from_arg_matches(&matches).map_err(|e| e.format(&mut command))
}

fn main() -> ExitCode {
    let cli = parse_cli().unwrap_or_else(|error| error.exit());
    if let Command::Forecast(args) = &cli.command {
        let steps = args.horizon.saturating_add(args.horizon_days);
        if args.scenario_count.saturating_mul(steps) > MAX_FORECAST_VALUES {
            eprintln!(
                "lario forecast: --scenario-count {} × (--horizon + --horizon-days) {} is {} \
                 values, more than the {} supported",
                args.scenario_count,
                steps,
                args.scenario_count.saturating_mul(steps),
                MAX_FORECAST_VALUES
            );
            return ExitCode::from(2);
        }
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
        Some(path) => write_atomically(path, text.as_bytes()).map_err(io),
        None => {
            if !stdout_is_open() {
                return Err(io("cannot write to standard output: it is closed".into()));
            }
            let mut stdout = std::io::stdout().lock();
            stdout
                .write_all(text.as_bytes())
                .and_then(|()| stdout.flush())
                .map_err(|e| io(format!("cannot write to standard output: {e}")))
        }
    }
}

/// Whether standard output was open when lario started. A closed descriptor 1 is not seen
/// as closed here: Rust's runtime opens `/dev/null` read-write on a closed standard descriptor
/// at start-up, so writes would vanish and lario would exit 0 with no output. That descriptor
/// is recognised as `/dev/null` open for reading and writing, which a shell's `>/dev/null`
/// (write-only) is not.
fn stdout_is_open() -> bool {
    #[cfg(unix)]
    {
        // SAFETY: F_GETFL on a descriptor number reads its flags and touches no memory.
        let flags = unsafe { libc::fcntl(1, libc::F_GETFL) };
        if flags == -1 {
            return false;
        }
        if flags & libc::O_ACCMODE != libc::O_RDWR {
            return true;
        }
        let (Ok(fd1), Ok(null)) = (
            std::fs::metadata("/proc/self/fd/1").or_else(|_| std::fs::metadata("/dev/stdout")),
            std::fs::metadata("/dev/null"),
        ) else {
            return true;
        };
        use std::os::unix::fs::MetadataExt;
        !(fd1.rdev() == null.rdev() && fd1.dev() == null.dev() && fd1.ino() == null.ino())
    }
    #[cfg(not(unix))]
    {
        true
    }
}

/// Writes `bytes` to `path` through a temporary file in the same folder, synced and then
/// renamed over `path`: a rename within a folder is atomic, so a reader (or a run killed
/// half-way) sees either the previous file or the whole new one. The temporary file is
/// removed when anything fails.
fn write_atomically(path: &Path, bytes: &[u8]) -> Result<(), String> {
    let fail = |e: std::io::Error| format!("cannot write {}: {e}", path.display());
    let file_name = path
        .file_name()
        .ok_or_else(|| format!("cannot write {}: it names no file", path.display()))?;
    let folder = match path.parent() {
        Some(parent) if !parent.as_os_str().is_empty() => parent.to_path_buf(),
        _ => PathBuf::from("."),
    };
    if path.is_dir() {
        return Err(format!("cannot write {}: it is a folder", path.display()));
    }
    let mut temporary_name = std::ffi::OsString::from(".");
    temporary_name.push(file_name);
    temporary_name.push(format!(".{}.tmp", std::process::id()));
    let temporary = folder.join(temporary_name);
    let written = (|| {
        let mut file = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&temporary)?;
        file.write_all(bytes)?;
        file.sync_all()?;
        std::fs::rename(&temporary, path)
    })();
    written.map_err(|e| {
        let _ = std::fs::remove_file(&temporary);
        fail(e)
    })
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

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("lario-main-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn an_atomic_write_replaces_the_file_whole_and_leaves_no_temporary() {
        let dir = scratch("atomic");
        let path = dir.join("out.json");
        std::fs::write(&path, "old").unwrap();
        write_atomically(&path, b"new").unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "new");
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_failed_write_says_cannot_write_and_keeps_the_previous_file() {
        let dir = scratch("failed");
        let err = write_atomically(&dir.join("missing/out.json"), b"x").unwrap_err();
        assert!(err.starts_with("cannot write"), "{err}");
        let err = write_atomically(&dir, b"x").unwrap_err();
        assert!(
            err.contains("cannot write") && err.contains("folder"),
            "{err}"
        );
        let _ = std::fs::remove_dir_all(&dir);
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
