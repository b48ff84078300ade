//! `lario solve`: solve one step of the scenario problem from a JSON file (format in
//! `docs/solve-cli.md`).

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use serde::Serialize;

use super::{
    make_solver, FallbackSource, PlanStatus, ReleasePlanner, ScenarioProblem, SolverSettings,
    SOLVER_NAMES,
};

/// Solve one step of the scenario MPC problem (the paper's eq. MPC) and write the plan.
#[derive(Debug, Parser)]
#[command(name = "lario solve", about)]
struct Args {
    /// PROBLEM.json (SI units; see docs/solve-cli.md).
    #[arg(long)]
    input: PathBuf,
    /// Backend (`clarabel`).
    #[arg(long, default_value = "clarabel")]
    solver: String,
    /// Solve N times, re-using the built solver as the MPC loop does; `solve_time_s` is the
    /// median over the N solves (the first includes the setup).
    #[arg(long, default_value_t = 1)]
    repeat: usize,
    /// RESULT.json; standard output if absent.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Stopping tolerance (default 1e-8).
    #[arg(long)]
    tolerance: Option<f64>,
    /// Iteration limit (default 200; 1 makes the solve fail, to exercise the fallback).
    #[arg(long)]
    max_iter: Option<u32>,
    /// Time limit per solve \[s\] (default 300).
    #[arg(long)]
    time_limit: Option<f64>,
}

/// RESULT.json.
#[derive(Debug, Serialize)]
struct Output {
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

fn run(args: &[String]) -> Result<(), (ExitCode, String)> {
    let usage = |e: String| (ExitCode::from(2), e);
    let parsed = Args::try_parse_from(
        std::iter::once("lario solve".to_string()).chain(args.iter().cloned()),
    )
    .map_err(|e| match e.kind() {
        clap::error::ErrorKind::DisplayHelp | clap::error::ErrorKind::DisplayVersion => {
            (ExitCode::SUCCESS, e.to_string())
        }
        _ => usage(e.to_string()),
    })?;
    if parsed.repeat == 0 {
        return Err(usage("--repeat must be at least 1".into()));
    }
    if !SOLVER_NAMES.contains(&parsed.solver.as_str()) {
        return Err(usage(format!(
            "unknown --solver {:?} (available: {})",
            parsed.solver,
            SOLVER_NAMES.join(", ")
        )));
    }
    let defaults = SolverSettings::default();
    let settings = SolverSettings {
        tolerance: parsed.tolerance.unwrap_or(defaults.tolerance),
        max_iterations: parsed.max_iter.unwrap_or(defaults.max_iterations),
        time_limit_s: parsed.time_limit.unwrap_or(defaults.time_limit_s),
        ..defaults
    };
    let text = std::fs::read_to_string(&parsed.input).map_err(|e| {
        (
            ExitCode::FAILURE,
            format!("cannot read {}: {e}", parsed.input.display()),
        )
    })?;
    let problem: ScenarioProblem = serde_json::from_str(&text).map_err(|e| {
        usage(format!(
            "{}: not a valid PROBLEM.json: {e}",
            parsed.input.display()
        ))
    })?;
    problem
        .validate()
        .map_err(|e| usage(format!("{}: {e}", parsed.input.display())))?;
    let solver = make_solver(&parsed.solver, settings).map_err(|e| usage(e.to_string()))?;
    let mut planner = ReleasePlanner::new(solver);
    let mut times = Vec::with_capacity(parsed.repeat);
    let mut last = None;
    for _ in 0..parsed.repeat {
        let plan = planner.plan(&problem).map_err(|e| usage(e.to_string()))?;
        times.push(plan.solve_time_s);
        last = Some(plan);
    }
    let Some(plan) = last else {
        return Err(usage("--repeat must be at least 1".into()));
    };
    let mut sorted = times.clone();
    sorted.sort_by(f64::total_cmp);
    let n = sorted.len();
    let median = if n % 2 == 1 {
        sorted[n / 2]
    } else {
        0.5 * (sorted[n / 2 - 1] + sorted[n / 2])
    };
    let output = Output {
        release_plan_m3s: plan.release_plan_m3s,
        objective: plan.objective,
        status: plan.status,
        iterations: plan.iterations,
        solve_time_s: median,
        solve_times_s: times,
        repeat: parsed.repeat,
        solver: plan.backend,
        solver_status: plan.solver_status,
        fallback_reason: plan.fallback_reason,
        fallback_source: plan.fallback_source,
        suboptimality_bound: plan.suboptimality_bound,
        horizon: problem.horizon(),
        scenarios: problem.scenario_count(),
    };
    let json =
        serde_json::to_string_pretty(&output).map_err(|e| (ExitCode::FAILURE, e.to_string()))?;
    match &parsed.out {
        Some(path) => std::fs::write(path, json + "\n").map_err(|e| {
            (
                ExitCode::FAILURE,
                format!("cannot write {}: {e}", path.display()),
            )
        })?,
        None => println!("{json}"),
    }
    Ok(())
}

/// Runs `lario solve` with the arguments after `solve`. Exit code 0 when a RESULT.json was
/// written (whatever its status, fallback included), 2 for bad arguments or an invalid
/// problem, 1 for I/O errors.
pub fn main(args: &[String]) -> ExitCode {
    match run(args) {
        Ok(()) => ExitCode::SUCCESS,
        Err((code, message)) => {
            if code == ExitCode::SUCCESS {
                println!("{message}");
            } else {
                eprintln!("lario solve: {message}");
            }
            code
        }
    }
}
