//! `lario solve`: solve one step of the scenario problem from a JSON file (format in
//! `docs/solve-cli.md`). `src/main.rs` parses the command line and writes the result.

use std::path::PathBuf;
use std::sync::OnceLock;

use clap::builder::{PossibleValuesParser, RangedU64ValueParser};
use serde::Serialize;

use super::{
    make_solver, FallbackSource, MpcError, PlanStatus, ReleasePlanner, ScenarioProblem,
    SolverSettings, DEFAULT_SOLVER, SOLVER_NAMES,
};

/// The arguments of `lario solve`. Every default is the library's ([`DEFAULT_SOLVER`],
/// [`SolverSettings::default`]).
#[derive(Debug, Clone, clap::Args)]
pub struct SolveArgs {
    /// PROBLEM.json (SI units; see docs/solve-cli.md).
    #[arg(long)]
    pub input: PathBuf,
    /// Solver backend.
    #[arg(long, default_value = DEFAULT_SOLVER, value_parser = PossibleValuesParser::new(SOLVER_NAMES))]
    pub solver: String,
    /// Solve N times, re-using the built solver as the MPC loop does; `solve_time_s` is the
    /// median over the N solves (the first includes the setup).
    #[arg(long, default_value_t = 1, value_parser = RangedU64ValueParser::<usize>::new().range(1..))]
    pub repeat: usize,
    /// RESULT.json; standard output if absent.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Interior-point stopping tolerance.
    #[arg(long, default_value = default_tolerance())]
    pub tolerance: f64,
    /// Iteration limit (1 makes the solve fail, to exercise the fallback).
    #[arg(long, default_value_t = SolverSettings::default().max_iterations)]
    pub max_iter: u32,
    /// Time limit per solve, in seconds.
    #[arg(long, default_value_t = SolverSettings::default().time_limit_s)]
    pub time_limit: f64,
}

/// [`SolverSettings::default`]'s tolerance as `--tolerance` shows it (`1e-8`, where the
/// decimal form would be `0.00000001`); it parses back to the same number.
fn default_tolerance() -> &'static str {
    static TEXT: OnceLock<String> = OnceLock::new();
    TEXT.get_or_init(|| format!("{:e}", SolverSettings::default().tolerance))
}

/// The largest PROBLEM.json read, in bytes: the problem type's largest problem
/// ([`crate::mpc::problem::MAX_SCENARIO_VALUES`] numbers) as JSON takes well under this.
pub const MAX_INPUT_BYTES: u64 = 256 * 1024 * 1024;

/// The text of PROBLEM.json: a regular file of at most [`MAX_INPUT_BYTES`] (a FIFO would wait
/// for a writer, a device such as `/dev/zero` never ends), read into a buffer reserved
/// fallibly.
fn read_input(path: &std::path::Path) -> std::io::Result<String> {
    use std::io::{Error, ErrorKind, Read};
    let metadata = std::fs::metadata(path)?;
    if !metadata.is_file() {
        return Err(Error::new(ErrorKind::InvalidInput, "not a regular file"));
    }
    if metadata.len() > MAX_INPUT_BYTES {
        return Err(Error::new(
            ErrorKind::InvalidInput,
            format!(
                "{} bytes, more than the {MAX_INPUT_BYTES} accepted",
                metadata.len()
            ),
        ));
    }
    let mut bytes = Vec::new();
    bytes
        .try_reserve_exact(metadata.len() as usize)
        .map_err(|_| Error::new(ErrorKind::OutOfMemory, "no memory for the file"))?;
    std::fs::File::open(path)?
        .take(MAX_INPUT_BYTES + 1)
        .read_to_end(&mut bytes)?;
    if bytes.len() as u64 > MAX_INPUT_BYTES {
        return Err(Error::new(
            ErrorKind::InvalidInput,
            "it grew past the size cap while read",
        ));
    }
    String::from_utf8(bytes).map_err(|_| Error::new(ErrorKind::InvalidData, "not UTF-8 text"))
}

/// Why `lario solve` wrote no RESULT.json.
#[derive(Debug, thiserror::Error)]
pub enum SolveError {
    /// PROBLEM.json could not be read (exit status 1).
    #[error("cannot read {path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// PROBLEM.json is not JSON of the documented shape (exit status 2).
    #[error("{path}: not a valid PROBLEM.json: {source}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// The parser's message, with line and column.
        source: serde_json::Error,
    },
    /// The problem breaks a rule, e.g. a NaN or a bound pair in the wrong order; the message
    /// names the field (exit status 2). Nothing was solved.
    #[error("{path}: {source}")]
    Problem {
        /// The file.
        path: PathBuf,
        /// The planner's error.
        source: MpcError,
    },
    /// The solver settings are out of range (exit status 2).
    #[error("{0}")]
    Settings(MpcError),
}

impl SolveError {
    /// True for bad input (exit status 2), false for an I/O failure (exit status 1).
    pub fn is_bad_input(&self) -> bool {
        !matches!(self, SolveError::Read { .. })
    }
}

/// RESULT.json.
#[derive(Debug, Serialize)]
pub struct SolveOutput {
    release_plan_m3s: Vec<f64>,
    objective: f64,
    status: PlanStatus,
    iterations: u32,
    solve_time_s: f64,
    solve_times_s: Vec<f64>,
    repeat: usize,
    solver: String,
    solver_status: String,
    fallback_reason: Option<String>,
    fallback_source: Option<FallbackSource>,
    suboptimality_bound: Option<f64>,
    horizon: usize,
    scenarios: usize,
}

/// Reads PROBLEM.json, solves it `--repeat` times and returns RESULT.json. A fallback plan is
/// a result (`Ok`); the planner validates the problem and refuses an invalid one.
pub fn run(args: &SolveArgs) -> Result<SolveOutput, SolveError> {
    let settings = SolverSettings {
        tolerance: args.tolerance,
        max_iterations: args.max_iter,
        time_limit_s: args.time_limit,
        ..SolverSettings::default()
    };
    let text = read_input(&args.input).map_err(|source| SolveError::Read {
        path: args.input.clone(),
        source,
    })?;
    let problem =
        serde_json::from_str::<ScenarioProblem>(&text).map_err(|source| SolveError::Parse {
            path: args.input.clone(),
            source,
        })?;
    let solver = make_solver(&args.solver, settings).map_err(SolveError::Settings)?;
    let mut planner = ReleasePlanner::new(solver);
    let mut times = Vec::with_capacity(args.repeat);
    let mut last = None;
    for _ in 0..args.repeat.max(1) {
        let plan = planner
            .plan(&problem)
            .map_err(|source| SolveError::Problem {
                path: args.input.clone(),
                source,
            })?;
        times.push(plan.solve_time_s);
        last = Some(plan);
    }
    let plan = last.expect("at least one solve ran");
    Ok(SolveOutput {
        release_plan_m3s: plan.release_plan_m3s,
        objective: plan.objective,
        status: plan.status,
        iterations: plan.iterations,
        solve_time_s: median(&times),
        repeat: times.len(),
        solve_times_s: times,
        solver: plan.backend,
        solver_status: plan.solver_status,
        fallback_reason: plan.fallback_reason,
        fallback_source: plan.fallback_source,
        suboptimality_bound: plan.suboptimality_bound,
        horizon: problem.horizon(),
        scenarios: problem.scenario_count(),
    })
}

/// The median of a non-empty list (the mean of the two middle values for an even length).
fn median(values: &[f64]) -> f64 {
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let n = sorted.len();
    if n % 2 == 1 {
        sorted[n / 2]
    } else {
        0.5 * (sorted[n / 2 - 1] + sorted[n / 2])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::{CommandFactory, Parser};

    #[derive(Debug, Parser)]
    struct Wrapper {
        #[command(flatten)]
        args: SolveArgs,
    }

    fn parse(extra: &[&str]) -> Result<SolveArgs, clap::Error> {
        let argv = ["lario solve", "--input", "p.json"].iter().chain(extra);
        Wrapper::try_parse_from(argv).map(|w| w.args)
    }

    #[test]
    fn defaults_are_the_librarys() {
        let args = parse(&[]).unwrap();
        let defaults = SolverSettings::default();
        assert_eq!(args.solver, DEFAULT_SOLVER);
        assert_eq!(args.tolerance, defaults.tolerance);
        assert_eq!(args.max_iter, defaults.max_iterations);
        assert_eq!(args.time_limit, defaults.time_limit_s);
        assert_eq!(args.repeat, 1);
    }

    #[test]
    fn every_solver_name_is_accepted_and_listed_and_others_are_refused() {
        for name in SOLVER_NAMES {
            assert_eq!(parse(&["--solver", name]).unwrap().solver, *name);
        }
        let error = parse(&["--solver", "simplex"]).unwrap_err();
        assert_eq!(error.exit_code(), 2);
        let help = Wrapper::command().render_long_help().to_string();
        for name in SOLVER_NAMES {
            assert!(help.contains(name), "{name} missing from\n{help}");
        }
        assert!(
            help.contains(&format!("[default: {DEFAULT_SOLVER}]")),
            "{help}"
        );
        assert!(help.contains("[default: 1e-8]"), "{help}");
    }

    #[test]
    fn repeat_zero_is_a_usage_error() {
        let error = parse(&["--repeat", "0"]).unwrap_err();
        assert_eq!(error.exit_code(), 2);
    }

    #[test]
    fn an_invalid_problem_is_refused_once_naming_the_field() {
        let dir = std::env::temp_dir().join(format!("lario-solve-cli-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let input = dir.join("problem.json");
        std::fs::write(
            &input,
            r#"{"storage0_m3": 1e8, "dt_s": 3600, "scenarios_m3s": [[100, 100], [100]],
                "demand_m3s": [180, 180], "release_min_m3s": 0, "release_max_m3s": 491.61,
                "storage_min_m3": 4.377e7, "storage_max_m3": 2.53866e8, "c": 1e-4, "lambda": 1}"#,
        )
        .unwrap();
        let args = SolveArgs {
            input: input.clone(),
            ..parse(&[]).unwrap()
        };
        let error = run(&args).unwrap_err();
        assert!(error.is_bad_input());
        let message = error.to_string();
        assert!(message.contains("scenarios_m3s[1]"), "{message}");
        assert!(
            message.starts_with(&input.display().to_string()),
            "{message}"
        );

        let missing = SolveArgs {
            input: dir.join("no-such-file.json"),
            ..args
        };
        assert!(!run(&missing).unwrap_err().is_bad_input());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn median_of_odd_and_even_lists() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&[4.0, 1.0, 2.0, 3.0]), 2.5);
    }
}
