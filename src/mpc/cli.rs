//! `lario solve`: solve one step of the scenario problem from a JSON file (format in
//! `docs/solve-cli.md`). `src/main.rs` parses the command line and writes the result.

use std::path::PathBuf;
use std::sync::OnceLock;

use clap::builder::PossibleValuesParser;
use serde::Serialize;

use super::guarantee::{chance_report, empirical_check};
use super::{
    make_solver, DryConstraint, EmpiricalCheck, FallbackSource, InflowScenarios, MpcError,
    PlanStatus, ReleasePlanner, ScenarioProblem, SolverSettings, DEFAULT_SOLVER, SOLVER_NAMES,
};
use crate::cli_io::{counts, input};
use crate::constants;

/// The arguments of `lario solve`. Every default is the library's ([`DEFAULT_SOLVER`],
/// [`SolverSettings::default`]).
#[derive(Debug, Clone, clap::Args)]
pub struct SolveArgs {
    /// PROBLEM.json (SI units; see docs/solve-cli.md); `-` reads standard input.
    #[arg(long)]
    pub input: PathBuf,
    /// Solver backend.
    #[arg(long, default_value = DEFAULT_SOLVER, value_parser = PossibleValuesParser::new(SOLVER_NAMES))]
    pub solver: String,
    /// Solve N times, re-using the built solver as the MPC loop does; `solve_time_s` is the
    /// median over the N solves (the first includes the setup).
    #[arg(long, default_value_t = 1, allow_negative_numbers = true,
          value_parser = counts::ranged::<usize>(1, counts::MAX_REPEAT as i128))]
    pub repeat: usize,
    /// RESULT.json; standard output if absent.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Interior-point stopping tolerance.
    #[arg(long, default_value = default_tolerance())]
    pub tolerance: f64,
    /// Iteration limit (1 makes the solve fail, to exercise the fallback).
    #[arg(long, default_value_t = SolverSettings::default().max_iterations,
          allow_negative_numbers = true, value_parser = counts::ranged::<u32>(1, u32::MAX as i128))]
    pub max_iter: u32,
    /// Time limit of a step, in seconds: every attempt of the planner's ladder together.
    #[arg(long, default_value_t = SolverSettings::default().time_limit_s)]
    pub time_limit: f64,
}

/// [`SolverSettings::default`]'s tolerance as `--tolerance` shows it (`1e-8`, where the
/// decimal form would be `0.00000001`); it parses back to the same number.
fn default_tolerance() -> &'static str {
    static TEXT: OnceLock<String> = OnceLock::new();
    TEXT.get_or_init(|| format!("{:e}", SolverSettings::default().tolerance))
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

/// The optional fields of PROBLEM.json besides the problem itself (docs/solve-cli.md).
#[derive(Debug, serde::Deserialize)]
struct Extras {
    /// Fresh inflow paths for the empirical check of the plan (N arrays of H numbers).
    #[serde(default)]
    test_scenarios_m3s: Option<InflowScenarios>,
    /// β of ε_posterior and of the check's Clopper–Pearson bound; default the paper's 1e-6.
    #[serde(default)]
    beta: Option<f64>,
}

impl Extras {
    /// Checks β and the test paths against the problem; the error names the field.
    fn validate(&self, problem: &ScenarioProblem) -> Result<f64, MpcError> {
        let beta = self.beta.unwrap_or(constants::SCENARIO_BETA);
        if !(beta > 0.0 && beta < 1.0) {
            return Err(MpcError::InvalidProblem {
                field: "beta".into(),
                value: beta.to_string(),
                reason: "must be in (0, 1)".into(),
            });
        }
        if let Some(test) = &self.test_scenarios_m3s {
            let h = problem.horizon();
            if test.count() > 0 && test.horizon() != h {
                return Err(MpcError::InvalidProblem {
                    field: "test_scenarios_m3s[0]".into(),
                    value: format!("{} values", test.horizon()),
                    reason: format!(
                        "every test path needs H = {h} values (the length of demand_m3s)"
                    ),
                });
            }
            if let Some(i) = test.as_slice().iter().position(|q| !q.is_finite()) {
                return Err(MpcError::InvalidProblem {
                    field: format!("test_scenarios_m3s[{}][{}]", i / h, i % h),
                    value: test.as_slice()[i].to_string(),
                    reason: "must be a finite number".into(),
                });
            }
        }
        Ok(beta)
    }
}

/// The largest flow PROBLEM.json may give, in magnitude \[m³/s\]: the controller's largest
/// accepted inflow, far above any river's, so that only a wrong unit or a corrupt value is
/// refused.
pub const FLOW_MAX_M3S: f64 = crate::controller::ENSEMBLE_INFLOW_MAX_M3S;

/// Refuses the values no reservoir can have, naming the field: a negative storage (a volume),
/// a negative demand (a flow drawn from the lake), and a flow (inflow scenario, test path,
/// demand, release bound) beyond [`FLOW_MAX_M3S`] in magnitude. A net inflow may be negative
/// (evaporation and seepage over a dry hour). Non-finite values are the planner's to refuse.
fn check_physical(problem: &ScenarioProblem, extras: &Extras) -> Result<(), MpcError> {
    let refuse = |field: String, value: f64, reason: &str| {
        Err(MpcError::InvalidProblem {
            field,
            value: value.to_string(),
            reason: reason.into(),
        })
    };
    let too_large = format!("is beyond the {FLOW_MAX_M3S:e} m3/s of any river (a wrong unit?)");
    if problem.storage0_m3 < 0.0 {
        return refuse(
            "storage0_m3".into(),
            problem.storage0_m3,
            "a storage cannot be negative",
        );
    }
    for (t, &w) in problem.demand_m3s.iter().enumerate() {
        if w < 0.0 {
            return refuse(format!("demand_m3s[{t}]"), w, "a demand cannot be negative");
        }
        if w > FLOW_MAX_M3S {
            return refuse(format!("demand_m3s[{t}]"), w, &too_large);
        }
    }
    let config = &problem.config;
    for (field, value) in [
        ("release_min_m3s", config.release_min_m3s),
        ("release_max_m3s", config.release_max_m3s),
    ] {
        if value.abs() > FLOW_MAX_M3S {
            return refuse(field.into(), value, &too_large);
        }
    }
    let mut paths = vec![("scenarios_m3s", &problem.scenarios_m3s)];
    paths.extend(
        extras
            .test_scenarios_m3s
            .iter()
            .map(|t| ("test_scenarios_m3s", t)),
    );
    for (field, scenarios) in paths {
        let h = scenarios.horizon().max(1);
        if let Some(i) = scenarios
            .as_slice()
            .iter()
            .position(|q| q.abs() > FLOW_MAX_M3S)
        {
            let field = format!("{field}[{}][{}]", i / h, i % h);
            return refuse(field, scenarios.as_slice()[i], &too_large);
        }
    }
    Ok(())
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
    dry_constraint: DryConstraint,
    flood_constraint: bool,
    /// Distinct scenarios attaining a level row's bound (0 without rows).
    support_scenarios: usize,
    /// The a-posteriori violation level at confidence 1 − β (null without rows).
    epsilon_posterior: Option<f64>,
    /// Whether tied scenarios made the risk-and-complexity bound replace the wait-and-judge one.
    support_degenerate: bool,
    /// The plan's largest excess over the level rows in the planned scenarios \[m³\].
    constraint_excess_m3: f64,
    /// The weighted violation frequency in the planned scenarios (null without rows).
    violation_weight: Option<f64>,
    beta: f64,
    /// The empirical check on `test_scenarios_m3s`, when given.
    test: Option<EmpiricalCheck>,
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
    let text = input::read_text(&args.input).map_err(|error| SolveError::Read {
        path: args.input.clone(),
        source: match error {
            input::TextError::Read(source) => source,
            not_text => std::io::Error::new(std::io::ErrorKind::InvalidData, not_text.to_string()),
        },
    })?;
    let problem =
        serde_json::from_str::<ScenarioProblem>(&text).map_err(|source| SolveError::Parse {
            path: args.input.clone(),
            source,
        })?;
    let extras = serde_json::from_str::<Extras>(&text).map_err(|source| SolveError::Parse {
        path: args.input.clone(),
        source,
    })?;
    let beta = extras
        .validate(&problem)
        .and_then(|beta| check_physical(&problem, &extras).map(|()| beta))
        .map_err(|source| SolveError::Problem {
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
    let chance = chance_report(&problem, &plan.release_plan_m3s, beta);
    let test = extras
        .test_scenarios_m3s
        .as_ref()
        .map(|t| empirical_check(&problem, &plan.release_plan_m3s, t, beta));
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
        dry_constraint: problem.config.dry_constraint,
        flood_constraint: problem.config.flood_constraint,
        support_scenarios: chance.support_scenarios,
        epsilon_posterior: chance
            .epsilon_posterior
            .is_finite()
            .then_some(chance.epsilon_posterior),
        support_degenerate: chance.degenerate,
        constraint_excess_m3: chance.excess_m3,
        violation_weight: chance
            .violation_weight
            .is_finite()
            .then_some(chance.violation_weight),
        beta,
        test,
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

    /// Writes `json` to a fresh PROBLEM.json and runs `lario solve` on it.
    fn solve_json(name: &str, json: &str) -> serde_json::Value {
        let dir = std::env::temp_dir().join(format!("lario-solve-{name}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let input = dir.join("problem.json");
        std::fs::write(&input, json).unwrap();
        let out = run(&SolveArgs {
            input,
            ..parse(&[]).unwrap()
        });
        std::fs::remove_dir_all(&dir).unwrap();
        serde_json::to_value(out.expect("a result, not an error")).unwrap()
    }

    const BOUNDS: &str = r#""dt_s": 3600, "release_min_m3s": 0, "release_max_m3s": 491.61,
        "storage_min_m3": 4.377e7, "storage_max_m3": 2.53866e8, "c": 1e-4, "lambda": 1"#;

    #[test]
    fn the_level_rows_report_support_posterior_level_and_the_check() {
        // 0.5e6 m³ above s_min, inflow below the demand: the paper's plan would cross it.
        let json = format!(
            r#"{{"storage0_m3": 4.427e7, {BOUNDS}, "demand_m3s": [180, 180, 180],
                "scenarios_m3s": [[100, 100, 100], [150, 140, 130], [120, 90, 60]],
                "dry_constraint": "scenario",
                "test_scenarios_m3s": [[100, 100, 100], [0, 0, 0], [200, 200, 200]]}}"#
        );
        let r = solve_json("rows", &json);
        assert_eq!(r["status"], "optimal", "{r}");
        assert_eq!(r["dry_constraint"], "scenario");
        let support = r["support_scenarios"].as_u64().unwrap();
        assert!((1..=3).contains(&support), "{r}");
        let e = r["epsilon_posterior"].as_f64().unwrap();
        assert!(e > 0.0 && e <= 1.0, "{r}");
        assert_eq!(r["test"]["scenarios"], 3);
        // The dry path (no inflow) must violate; the wet one cannot.
        let v = r["test"]["violations"].as_u64().unwrap();
        assert!((1..=2).contains(&v), "{r}");
        assert!(r["test"]["upper_bound"].as_f64().unwrap() > v as f64 / 3.0);
        // The planned scenarios stay above s_min: V_t <= s_0 - s_min + Δt·min_k Q^k_t.
        let plan: Vec<f64> = serde_json::from_value(r["release_plan_m3s"].clone()).unwrap();
        let scenarios = [
            [100.0, 100.0, 100.0],
            [150.0, 140.0, 130.0],
            [120.0, 90.0, 60.0],
        ];
        let mut v_t = 0.0;
        let mut cumulative = [0.0; 3];
        for (t, u) in plan.iter().enumerate() {
            v_t += 3600.0 * u;
            for (q, s) in cumulative.iter_mut().zip(&scenarios) {
                *q += 3600.0 * s[t];
            }
            let q_min = cumulative.iter().copied().fold(f64::INFINITY, f64::min);
            assert!(
                v_t <= 0.5e6 + q_min + 20.0,
                "hour {t}: {v_t} > {}",
                0.5e6 + q_min
            );
        }
        let none = solve_json("none", &json.replace(r#""scenario""#, r#""none""#));
        assert_eq!(none["support_scenarios"], 0);
        assert!(none["epsilon_posterior"].is_null());
    }

    #[test]
    fn an_infeasible_hard_problem_is_a_degraded_soft_plan_not_an_error() {
        // Below the dry level with no inflow: no plan keeps the storage above s_min.
        let r = solve_json(
            "infeasible",
            &format!(
                r#"{{"storage0_m3": 4.3e7, {BOUNDS}, "demand_m3s": [180, 180],
                    "scenarios_m3s": [[0, 0], [10, 10]], "dry_constraint": "scenario"}}"#
            ),
        );
        assert_eq!(r["status"], "degraded", "{r}");
        let reason = r["fallback_reason"].as_str().unwrap();
        assert!(reason.contains("cannot hold"), "{reason}");
        // The soft plan minimises the excess: it releases the minimum.
        for u in r["release_plan_m3s"].as_array().unwrap() {
            assert!(u.as_f64().unwrap() < 1e-3, "{r}");
        }
        assert!(r["constraint_excess_m3"].as_f64().unwrap() > 0.0);
    }

    #[test]
    fn median_of_odd_and_even_lists() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&[4.0, 1.0, 2.0, 3.0]), 2.5);
    }
}
