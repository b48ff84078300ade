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
