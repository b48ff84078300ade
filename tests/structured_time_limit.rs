//! The time limit is the step's budget and is honoured inside a solve, not only between
//! iterations; long single-scenario horizons go to the backend that handles them (the
//! planner's rung 4); horizons beyond the structured solver's dense arrays are refused before
//! allocation. The tests assert the statuses and the ladder's attempts; how fast a
//! limited solve returns is measured in docs/structured-solver.md ("Time limit"), not here.

use lario::mpc::instances::lake_como_instance;
use lario::mpc::{
    is_long_horizon, FallbackSource, PlanStatus, ReleasePlanner, Rung, SolverSettings, Termination,
};

/// The structured solver alone at a horizon where one iteration's dense factorisation is long
/// (H = 1000: about 11 s for a cold solve on the development machine): with a tiny limit the
/// step ends with the time-limit status, one attempt, no retry, and the planner's fallback.
#[test]
fn a_tiny_time_limit_stops_the_structured_solver_inside_its_first_iteration() {
    let problem = lake_como_instance(1, 1000, 1.0e8, 3);
    let settings = SolverSettings {
        time_limit_s: 1e-6,
        ..SolverSettings::default()
    };
    let mut planner = ReleasePlanner::with_solver("structured", settings).unwrap();
    let plan = planner.plan(&problem).unwrap();
    assert_eq!(
        plan.status,
        PlanStatus::Fallback,
        "{:?}",
        plan.fallback_reason
    );
    assert_eq!(plan.fallback_source, Some(FallbackSource::ClampedDemand));
    assert_eq!(plan.solver_status, "TimeLimit");
    assert_eq!(plan.attempts.len(), 1, "{:?}", plan.attempts);
    assert_eq!(plan.attempts[0].termination, Termination::TimeLimit);
    assert!(
        plan.fallback_reason
            .as_deref()
            .is_some_and(|r| r.contains("time limit")),
        "{:?}",
        plan.fallback_reason
    );
    assert_eq!(plan.release_plan_m3s.len(), 1000);
}

/// Beyond the structured solver's dense work arrays the backend refuses before it allocates:
/// alone, the planner falls back with the reason; in the chain, Clarabel answers.
#[test]
fn a_horizon_beyond_the_structured_arrays_is_refused_before_allocation() {
    use lario::mpc::structured::MAX_HORIZON;
    // One scenario more than H/48 keeps the step off the long-horizon route.
    let h = MAX_HORIZON + 1;
    let problem = lake_como_instance(h / 48 + 1, h, 1.0e8, 8);
    assert!(!is_long_horizon(h, problem.scenario_count()));
    let settings = SolverSettings {
        time_limit_s: 1e-6,
        ..SolverSettings::default()
    };
    let plan = ReleasePlanner::with_solver("structured", settings)
        .unwrap()
        .plan(&problem)
        .unwrap();
    assert_eq!(plan.status, PlanStatus::Fallback);
    assert_eq!(plan.attempts[0].termination, Termination::Unsupported);
    assert_eq!(plan.solver_status, "Unsupported");
    assert!(
        plan.fallback_reason
            .as_deref()
            .is_some_and(|r| r.contains("dense work arrays")),
        "{:?}",
        plan.fallback_reason
    );
}

/// The documented maximum horizon with one scenario (the case of the issue: `lario solve
/// --time-limit 5` had not returned after 120 s): routed to Clarabel, which stops at a tiny
/// limit with its time-limit status.
#[test]
fn the_longest_single_scenario_horizon_goes_to_clarabel_and_honours_the_limit() {
    let problem = lake_como_instance(1, 8760, 1.0e8, 4);
    assert!(is_long_horizon(8760, 1));
    let settings = SolverSettings {
        time_limit_s: 1e-6,
        ..SolverSettings::default()
    };
    let plan = ReleasePlanner::with_solver("structured+clarabel", settings)
        .unwrap()
        .plan(&problem)
        .unwrap();
    assert_eq!(
        plan.status,
        PlanStatus::Fallback,
        "{:?}",
        plan.fallback_reason
    );
    assert_eq!(plan.solver_status, "MaxTime");
    assert_eq!(plan.attempts.len(), 1, "{:?}", plan.attempts);
    let attempt = &plan.attempts[0];
    assert_eq!(
        (attempt.backend.as_str(), attempt.rung, attempt.termination),
        ("clarabel", Rung::LongHorizon, Termination::TimeLimit)
    );
}

/// Without a binding limit the routed step is solved, and certified, by Clarabel.
#[test]
fn a_long_single_scenario_horizon_is_solved_by_clarabel() {
    let problem = lake_como_instance(1, 1000, 1.0e8, 5);
    let plan = ReleasePlanner::with_solver("structured+clarabel", SolverSettings::default())
        .unwrap()
        .plan(&problem)
        .unwrap();
    assert_eq!(
        plan.status,
        PlanStatus::Optimal,
        "{:?}",
        plan.fallback_reason
    );
    assert_eq!(plan.backend, "clarabel");
    assert_eq!(plan.attempts.len(), 1);
    assert_eq!(plan.attempts[0].rung, Rung::LongHorizon);
}

/// The paper's horizon is never routed, whatever K; the rule scales with K.
#[test]
fn the_paper_horizon_stays_with_the_structured_solver() {
    for k in [1, 10, 380, 9500] {
        assert!(!is_long_horizon(24, k), "K = {k}");
    }
    assert!(is_long_horizon(10 * 48, 10));
    assert!(!is_long_horizon(10 * 48 - 1, 10));
    let plan = ReleasePlanner::with_solver("structured+clarabel", SolverSettings::default())
        .unwrap()
        .plan(&lake_como_instance(1, 24, 1.0e8, 6))
        .unwrap();
    assert_eq!(plan.attempts[0].rung, Rung::First);
    assert_eq!(plan.attempts[0].backend, "structured");
}

/// The budget is the step's: after an attempt that ran out of time no rung is climbed, so a
/// structured attempt that runs out leaves the switch backend unused.
#[test]
fn no_rung_after_the_budget_is_spent() {
    let problem = lake_como_instance(20, 400, 1.0e8, 7);
    assert!(!is_long_horizon(400, 20));
    let settings = SolverSettings {
        time_limit_s: 1e-6,
        ..SolverSettings::default()
    };
    let plan = ReleasePlanner::with_solver("structured+clarabel", settings)
        .unwrap()
        .plan(&problem)
        .unwrap();
    assert_eq!(plan.status, PlanStatus::Fallback);
    let rungs: Vec<(&str, Termination)> = plan
        .attempts
        .iter()
        .map(|a| (a.backend.as_str(), a.termination))
        .collect();
    assert_eq!(rungs, vec![("structured", Termination::TimeLimit)]);
}

/// Wall time a `lario solve` of these tests may take beyond its `--time-limit`: starting the
/// process, reading the problem, validating and certifying, the chance report and RESULT.json.
/// At H = 8760 all that took 0.6 s in total on the loaded 2-core development machine; the margin
/// is for a busier one.
const OVERHEAD: f64 = 10.0;

/// `lario solve` on a problem given on standard input, stopped if it has not returned after
/// `watchdog`: RESULT.json as JSON and the wall time, or a panic naming what went wrong. Its
/// standard output and error are drained on threads while it runs (RESULT.json at H = 8760 is
/// larger than a pipe's buffer: left unread, it would block the child).
fn lario_solve(
    problem: &lario::mpc::ScenarioProblem,
    args: &[&str],
) -> (serde_json::Value, std::time::Duration) {
    use std::io::{Read, Write};
    use std::process::{Command, Stdio};
    use std::time::{Duration, Instant};
    let watchdog = Duration::from_secs(120);
    let json = serde_json::to_vec(problem).unwrap();
    let start = Instant::now();
    let mut child = Command::new(env!("CARGO_BIN_EXE_lario"))
        .args(["solve", "--input", "-"])
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("lario starts");
    let drain = |mut pipe: Box<dyn Read + Send>| {
        std::thread::spawn(move || {
            let mut bytes = Vec::new();
            pipe.read_to_end(&mut bytes).map(|_| bytes)
        })
    };
    let stdout = drain(Box::new(child.stdout.take().unwrap()));
    let stderr = drain(Box::new(child.stderr.take().unwrap()));
    let mut stdin = child.stdin.take().unwrap();
    let feed = std::thread::spawn(move || stdin.write_all(&json));
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        if start.elapsed() > watchdog {
            let _ = child.kill();
            let _ = child.wait();
            panic!("lario solve {args:?} had not returned after {watchdog:?}");
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    let wall = start.elapsed();
    feed.join()
        .unwrap()
        .expect("the problem is written to lario's standard input");
    let stdout = stdout.join().unwrap().unwrap();
    let stderr = stderr.join().unwrap().unwrap();
    assert!(
        status.success(),
        "{status:?}: {}",
        String::from_utf8_lossy(&stderr)
    );
    (serde_json::from_slice(&stdout).expect("RESULT.json"), wall)
}

/// The case of the issue through the command line: H = 8760 (the documented maximum), K = 1,
/// `--time-limit 5` returns with a plan of Clarabel's (the step is routed there), and the
/// structured solver alone refuses the horizon at once, naming why. Both return within the
/// limit plus [`OVERHEAD`] of wall time, process start and RESULT.json included (how long they
/// take is measured in docs/structured-solver.md, "Time limit").
#[test]
fn lario_solve_at_the_longest_horizon_returns_with_a_clear_status() {
    let problem = lake_como_instance(1, 8760, 1.0e8, 4);
    let (routed, wall) = lario_solve(&problem, &["--time-limit", "5"]);
    eprintln!(
        "H = 8760, K = 1, --time-limit 5: {wall:?}, {}",
        routed["status"]
    );
    assert!(wall.as_secs_f64() < 5.0 + OVERHEAD, "{wall:?}");
    assert_eq!(
        routed["solver"], "clarabel",
        "{:?}",
        routed["fallback_reason"]
    );
    assert!(
        ["optimal", "degraded", "fallback"].contains(&routed["status"].as_str().unwrap()),
        "{}",
        routed["status"]
    );
    assert_eq!(routed["release_plan_m3s"].as_array().unwrap().len(), 8760);
    let (alone, wall) = lario_solve(&problem, &["--time-limit", "5", "--solver", "structured"]);
    eprintln!("H = 8760, K = 1, --time-limit 5 --solver structured: {wall:?}");
    assert!(wall.as_secs_f64() < 5.0 + OVERHEAD, "{wall:?}");
    assert_eq!(alone["status"], "fallback");
    assert_eq!(alone["solver_status"], "Unsupported");
    assert!(
        alone["fallback_reason"]
            .as_str()
            .is_some_and(|r| r.contains("H ≤ 2048")),
        "{}",
        alone["fallback_reason"]
    );
}

/// The structured solver alone at the longest horizon it takes (H = 2048, K = 1, minutes for
/// a full solve): `--time-limit 1` stops it inside its iterations with the time-limit status
/// and the fallback, within the limit plus [`OVERHEAD`].
#[test]
fn lario_solve_stops_the_structured_solver_at_its_time_limit() {
    use lario::mpc::structured::MAX_HORIZON;
    let problem = lake_como_instance(1, MAX_HORIZON, 1.0e8, 4);
    let (result, wall) = lario_solve(&problem, &["--time-limit", "1", "--solver", "structured"]);
    eprintln!("H = 2048, K = 1, --time-limit 1 --solver structured: {wall:?}");
    assert!(wall.as_secs_f64() < 1.0 + OVERHEAD, "{wall:?}");
    assert_eq!(
        result["status"], "fallback",
        "{}",
        result["fallback_reason"]
    );
    assert_eq!(result["solver_status"], "TimeLimit");
    assert!(
        result["fallback_reason"]
            .as_str()
            .is_some_and(|r| r.contains("time limit reached")),
        "{}",
        result["fallback_reason"]
    );
    let solve_time_s = result["solve_time_s"].as_f64().unwrap();
    // Its own time runs from just after the step's budget started.
    assert!(
        solve_time_s > 0.9,
        "stopped well before its limit: {solve_time_s} s"
    );
}
