//! Tests of the optimisation core: optimality checked independently of Clarabel's
//! status, bounds, the strategies' limiting cases, the fallback, and the scenario count.

use lario::mpc::instances::lake_como_instance;
use lario::mpc::*;

fn default_solver() -> ClarabelSolver {
    ClarabelSolver::new(SolverSettings::default()).expect("default settings are valid")
}

/// The planner's ladder with Clarabel alone.
fn solve(problem: &ScenarioProblem) -> ReleasePlan {
    ReleasePlanner::new(Box::new(default_solver()))
        .plan(problem)
        .expect("a valid problem")
}

/// One Clarabel attempt on `backend`, which must converge: its raw iterate.
fn attempt(backend: &mut ClarabelSolver, problem: &ScenarioProblem) -> Vec<f64> {
    let out = backend.solve(&Presolved::new(problem), None, &Deadline::none());
    assert_eq!(out.termination, Termination::Converged, "{out:?}");
    out.release_plan_m3s
}

/// A deterministic pseudo-random sequence in [-1, 1) (no dependence on the solver).
fn lcg(state: &mut u64) -> f64 {
    *state = state
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    ((*state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
}

/// J at the plan is no larger than J at random feasible perturbations of it, of several sizes.
fn assert_no_better_neighbour(problem: &ScenarioProblem, plan: &[f64]) {
    let j_star = objective(problem, plan).unwrap();
    let mut state = 7;
    for size in [1e-3, 1e-1, 1.0, 10.0, 100.0] {
        for _ in 0..40 {
            let trial: Vec<f64> = plan.iter().map(|u| u + size * lcg(&mut state)).collect();
            let trial = problem.clamp_plan(&trial);
            let j = objective(problem, &trial).unwrap();
            assert!(
                j >= j_star - 1e-7 * j_star.abs().max(1.0),
                "perturbation of size {size} improves J: {j} < {j_star}"
            );
        }
    }
}

#[test]
fn scenario_solution_is_optimal_by_independent_checks() {
    for cost in [CostForm::Norm, CostForm::Quadratic] {
        for storage0 in [1.0e8, 2.5e8] {
            let mut problem = lake_como_instance(380, 24, storage0, 1);
            problem.config.cost = cost;
            if cost == CostForm::Quadratic {
                problem.config.c = 1e-8; // comparable magnitude of the squared terms
            }
            let plan = solve(&problem);
            assert_eq!(
                plan.status,
                PlanStatus::Optimal,
                "{cost:?} {storage0}: {:?}",
                plan.fallback_reason
            );
            let gap = check_optimality(&problem, &plan.release_plan_m3s).unwrap();
            assert!(gap < 1e-5, "{cost:?}: certified gap {gap}");
            assert_eq!(Some(gap), plan.suboptimality_bound);
            assert_no_better_neighbour(&problem, &plan.release_plan_m3s);
            let j = objective(&problem, &plan.release_plan_m3s).unwrap();
            assert_eq!(j, plan.objective);
            assert!(
                plan.iterations > 0 && plan.iterations < 60,
                "{}",
                plan.iterations
            );
        }
    }
}

#[test]
fn plan_stays_inside_the_release_bounds() {
    for storage0 in [5.0e7, 1.0e8, 3.0e8] {
        let mut problem = lake_como_instance(50, 24, storage0, 2);
        problem.config.release_min_m3s = 100.0;
        problem.config.release_max_m3s = 200.0;
        let plan = solve(&problem);
        assert_eq!(
            plan.status,
            PlanStatus::Optimal,
            "{:?}",
            plan.fallback_reason
        );
        for &u in &plan.release_plan_m3s {
            assert!((100.0..=200.0).contains(&u), "{u}");
        }
    }
}

#[test]
fn identical_scenarios_give_the_deterministic_solution() {
    let det = lake_como_instance(1, 24, 2.0e8, 3);
    let forecast = det.scenarios_m3s.row(0).to_vec();
    let many = ScenarioProblem {
        scenarios_m3s: InflowScenarios::from_rows(&vec![forecast; 40]).unwrap(),
        ..det.clone()
    };
    let (a, b) = (solve(&det), solve(&many));
    assert_eq!(a.status, PlanStatus::Optimal);
    assert_eq!(b.status, PlanStatus::Optimal);
    for (x, y) in a.release_plan_m3s.iter().zip(&b.release_plan_m3s) {
        assert!((x - y).abs() < 1e-3, "{x} vs {y}");
    }
    assert!((a.objective - b.objective).abs() < 1e-6 * a.objective);
}

#[test]
fn comfortable_level_releases_the_demand() {
    let config = ProblemConfig::default();
    let mid = 0.5 * (config.storage_min_m3 + config.storage_max_m3);
    let demand: Vec<f64> = lake_como_instance(1, 24, mid, 4).demand_m3s;
    // Inflow equal to the demand: u = w keeps the level where it is.
    let problem = ScenarioProblem {
        storage0_m3: mid,
        config,
        scenarios_m3s: InflowScenarios::single(demand.clone()).unwrap(),
        demand_m3s: demand.clone(),
        scenario_weights: None,
    };
    let plan = solve(&problem);
    assert_eq!(
        plan.status,
        PlanStatus::Optimal,
        "{:?}",
        plan.fallback_reason
    );
    for (u, w) in plan.release_plan_m3s.iter().zip(&demand) {
        assert!((u - w).abs() < 1e-3, "u = {u}, w = {w}");
    }
}

#[test]
fn near_dry_level_releases_less_and_above_flood_releases_more() {
    let config = ProblemConfig::default();
    let base = lake_como_instance(100, 24, 1.0e8, 5);
    let total = |p: &ReleasePlan| p.release_plan_m3s.iter().sum::<f64>();
    let demand_total: f64 = base.demand_m3s.iter().sum();

    let dry = ScenarioProblem {
        storage0_m3: config.storage_min_m3 + 2.0e6,
        ..base.clone()
    };
    let plan = solve(&dry);
    assert_eq!(
        plan.status,
        PlanStatus::Optimal,
        "{:?}",
        plan.fallback_reason
    );
    assert!(
        plan.release_plan_m3s[0] < base.demand_m3s[0] - 1.0,
        "{:?}",
        plan.release_plan_m3s
    );
    assert!(total(&plan) < demand_total - 24.0);

    let flood = ScenarioProblem {
        storage0_m3: config.storage_max_m3 + 1.0e7,
        ..base.clone()
    };
    let plan = solve(&flood);
    assert_eq!(
        plan.status,
        PlanStatus::Optimal,
        "{:?}",
        plan.fallback_reason
    );
    assert!(
        plan.release_plan_m3s[0] > base.demand_m3s[0] + 1.0,
        "{:?}",
        plan.release_plan_m3s
    );
    assert!(total(&plan) > demand_total + 24.0);
}

#[test]
fn re_solve_reuses_the_solver_and_matches_a_cold_solve() {
    let mut warm = default_solver();
    let first = lake_como_instance(60, 24, 1.0e8, 6);
    attempt(&mut warm, &first);
    let second = lake_como_instance(60, 24, 1.4e8, 7);
    let reused = attempt(&mut warm, &second);
    assert_eq!(warm.builds(), 1, "same H and K must not rebuild");
    let cold = solve(&second);
    for (x, y) in reused.iter().zip(&cold.release_plan_m3s) {
        assert!((x - y).abs() < 1e-4, "{x} vs {y}");
    }
    // A different K rebuilds.
    attempt(&mut warm, &lake_como_instance(61, 24, 1.0e8, 8));
    assert_eq!(warm.builds(), 2);
    // Quadratic re-solves update P and q.
    let mut q1 = lake_como_instance(10, 24, 1.0e8, 9);
    q1.config.cost = CostForm::Quadratic;
    q1.config.c = 1e-8;
    attempt(&mut warm, &q1);
    let mut q2 = q1.clone();
    q2.config.c = 3e-8;
    q2.storage0_m3 = 2.0e8;
    let reused = attempt(&mut warm, &q2);
    assert_eq!(warm.builds(), 3);
    let cold = solve(&q2);
    for (x, y) in reused.iter().zip(&cold.release_plan_m3s) {
        assert!((x - y).abs() < 1e-4, "{x} vs {y}");
    }
}

#[test]
fn failing_solver_gives_the_flagged_fallback() {
    let problem = lake_como_instance(20, 24, 2.6e8, 10);
    let mut planner = ReleasePlanner::new(Box::new(default_solver()));
    let good = planner.plan(&problem).unwrap();
    assert_eq!(good.status, PlanStatus::Optimal);

    let failing = SolverSettings {
        max_iterations: 1,
        ..SolverSettings::default()
    };
    planner.solver_mut().set_settings(failing).unwrap();
    let fallback = planner.plan(&problem).unwrap();
    assert_eq!(fallback.status, PlanStatus::Fallback);
    assert_eq!(
        fallback.fallback_source,
        Some(FallbackSource::ShiftedPrevious)
    );
    assert_eq!(fallback.solver_status, "MaxIterations");
    assert!(fallback
        .fallback_reason
        .as_deref()
        .unwrap()
        .contains("iteration limit"));
    let mut expected = good.release_plan_m3s[1..].to_vec();
    expected.push(good.release_plan_m3s[23]);
    assert_eq!(fallback.release_plan_m3s, expected);
    assert_eq!(fallback.objective, objective(&problem, &expected).unwrap());

    // Without a previous plan: the demand clamped to the bounds.
    let mut planner = ReleasePlanner::new(Box::new(ClarabelSolver::new(failing).unwrap()));
    let mut narrow = problem.clone();
    narrow.config.release_max_m3s = 150.0;
    let fallback = planner.plan(&narrow).unwrap();
    assert_eq!(fallback.status, PlanStatus::Fallback);
    assert_eq!(
        fallback.fallback_source,
        Some(FallbackSource::ClampedDemand)
    );
    assert_eq!(
        fallback.release_plan_m3s,
        narrow.clamp_plan(&narrow.demand_m3s)
    );
    assert!(fallback.release_plan_m3s.iter().all(|&u| u <= 150.0));

    // A time limit too short to finish also falls back.
    let mut planner = ReleasePlanner::new(Box::new(
        ClarabelSolver::new(SolverSettings {
            time_limit_s: 1e-9,
            ..SolverSettings::default()
        })
        .unwrap(),
    ));
    let fallback = planner.plan(&problem).unwrap();
    assert_eq!(fallback.status, PlanStatus::Fallback);
    assert_eq!(fallback.solver_status, "MaxTime");
}

#[test]
fn bad_input_is_refused_with_the_field_named() {
    let good = lake_como_instance(3, 24, 1.0e8, 11);
    let field_of = |p: &ScenarioProblem| match p.validate() {
        Err(MpcError::InvalidProblem { field, .. }) => field,
        other => panic!("expected an invalid-problem error, got {other:?}"),
    };
    let mut p = good.clone();
    p.scenarios_m3s.row_mut(2)[5] = f64::NAN;
    assert_eq!(field_of(&p), "scenarios_m3s[2][5]");
    let mut p = good.clone();
    p.storage0_m3 = f64::INFINITY;
    assert_eq!(field_of(&p), "storage0_m3");
    let mut p = good.clone();
    p.demand_m3s[0] = f64::NEG_INFINITY;
    assert_eq!(field_of(&p), "demand_m3s[0]");
    let mut p = good.clone();
    p.config.release_min_m3s = 600.0;
    assert_eq!(field_of(&p), "release_min_m3s");
    let mut p = good.clone();
    p.demand_m3s.clear();
    assert_eq!(field_of(&p), "demand_m3s");
    let mut p = good.clone();
    p.scenarios_m3s = InflowScenarios::default();
    assert_eq!(field_of(&p), "scenarios_m3s");
    // Scenarios shorter than the demand.
    let mut p = good.clone();
    p.demand_m3s.push(100.0);
    assert_eq!(field_of(&p), "scenarios_m3s[0]");
    // A ragged scenario cannot be built; in PROBLEM.json it is refused with its row named.
    let rows: Vec<Vec<f64>> = good.scenarios_m3s.rows().map(<[f64]>::to_vec).collect();
    let mut ragged = rows.clone();
    ragged[1].pop();
    match InflowScenarios::from_rows(&ragged) {
        Err(MpcError::InvalidProblem { field, .. }) => assert_eq!(field, "scenarios_m3s[1]"),
        other => panic!("expected an invalid-problem error, got {other:?}"),
    }
    let mut json = serde_json::to_value(&good).unwrap();
    json["scenarios_m3s"][1] = serde_json::json!(ragged[1]);
    let err = serde_json::from_value::<ScenarioProblem>(json).unwrap_err();
    assert!(err.to_string().contains("scenarios_m3s[1]"), "{err}");
    let mut p = good.clone();
    p.config.dt_s = 0.0;
    assert_eq!(field_of(&p), "dt_s");

    // The planner validates: nothing is solved, and it reports the error rather than a
    // fallback.
    let mut p = good.clone();
    p.scenarios_m3s.row_mut(0)[0] = f64::NAN;
    let mut planner = ReleasePlanner::new(Box::new(default_solver()));
    let err = planner.plan(&p).unwrap_err();
    assert!(err.to_string().contains("scenarios_m3s[0][0]"), "{err}");
    assert!(planner.previous_plan_m3s().is_none());
    assert_eq!(planner.solver().name(), "clarabel");
    // A backend called directly on an unvalidated problem relies on the caller: it neither
    // panics nor leaves an iterate that certifies, and a wrong shape is refused.
    let backends: [Box<dyn Backend>; 2] = [
        Box::new(default_solver()),
        Box::new(structured::StructuredBackend::new(SolverSettings::default()).unwrap()),
    ];
    for mut backend in backends {
        let name = backend.name();
        let out = backend.solve(&Presolved::new(&p), None, &Deadline::none());
        assert!(
            !out.termination.has_plan()
                || certify(&p, &out.release_plan_m3s, None, backend.settings())
                    .map_or(true, |c| !c.certified()),
            "{name}: {out:?}"
        );
        let mut short = good.clone();
        short.demand_m3s.pop();
        let out = backend.solve(&Presolved::new(&short), None, &Deadline::none());
        assert_eq!(out.termination, Termination::Unsupported, "{name}: {out:?}");
        assert!(
            out.detail.as_deref().unwrap_or("").contains("demand_m3s")
                || out
                    .detail
                    .as_deref()
                    .unwrap_or("")
                    .contains("scenarios_m3s"),
            "{name}: {out:?}"
        );
    }
    assert!(objective(&good, &[1.0; 23]).is_err());
    assert!(objective(&good, &[f64::NAN; 24]).is_err());
}

#[test]
fn scenario_counts_match_the_formula_and_the_binomial_bound() {
    use ScenarioBound::*;
    assert_eq!(scenario_count(0.2, 1e-6, 24, Explicit).unwrap(), 379);
    assert_eq!(scenario_count(0.2, 1e-6, 24, CampiGaratti).unwrap(), 258);
    assert!(binomial_tail(258, 0.2, 24) <= 1e-6);
    assert!(binomial_tail(257, 0.2, 24) > 1e-6);
    // Table 1 of the paper: K = 9500 is not what ε = 1e-3, β = 1e-10 gives.
    assert_eq!(scenario_count(1e-3, 1e-10, 24, Explicit).unwrap(), 94_052);
    assert_eq!(scenario_count(1e-2, 1e-10, 24, Explicit).unwrap(), 9_406);
    assert_eq!(
        scenario_count(1e-3, 1e-10, 24, CampiGaratti).unwrap(),
        69_272
    );
    assert_eq!(
        scenario_count(1e-2, 1e-10, 24, CampiGaratti).unwrap(),
        6_907
    );
    assert!(binomial_tail(9500, 1e-3, 24) > 0.999);
    assert!(scenario_count(0.0, 1e-6, 24, Explicit).is_err());
    assert!(scenario_count(0.2, 1.5, 24, CampiGaratti).is_err());
    assert!(scenario_count(0.2, 1e-6, 0, Explicit).is_err());
}

#[test]
fn the_certificate_bounds_the_true_gap_and_rejects_poor_plans() {
    let problem = lake_como_instance(80, 24, 2.6e8, 12);
    let best = solve(&problem);
    let j_best = best.objective;
    let mut state = 3;
    for size in [0.1, 1.0, 10.0, 50.0] {
        let trial: Vec<f64> = best
            .release_plan_m3s
            .iter()
            .map(|u| u + size * lcg(&mut state))
            .collect();
        let trial = problem.clamp_plan(&trial);
        let j = objective(&problem, &trial).unwrap();
        let bound = check_optimality(&problem, &trial).unwrap();
        let true_gap = (j - j_best) / j;
        assert!(
            bound >= true_gap - 1e-9,
            "bound {bound} < true gap {true_gap}"
        );
        if size >= 10.0 {
            assert!(
                bound > SolverSettings::default().check_tolerance,
                "size {size}: {bound}"
            );
        }
    }
    // The demand is far from optimal above the flood level.
    let w = problem.clamp_plan(&problem.demand_m3s);
    assert!(check_optimality(&problem, &w).unwrap() > 1e-3);
    // Outside the bounds is an error, not a number.
    let mut outside = best.release_plan_m3s.clone();
    outside[3] = problem.config.release_max_m3s + 1.0;
    assert!(check_optimality(&problem, &outside).is_err());
}

/// A backend that misbehaves in a chosen way, to test the planner's guards: it panics, or it
/// claims to have converged to a plan that is not finite.
struct Broken {
    settings: SolverSettings,
    panic: bool,
}

impl Backend for Broken {
    fn name(&self) -> &'static str {
        "broken"
    }
    fn settings(&self) -> &SolverSettings {
        &self.settings
    }
    fn set_settings(&mut self, settings: SolverSettings) -> Result<(), MpcError> {
        self.settings = settings;
        Ok(())
    }
    fn solve(
        &mut self,
        problem: &Presolved<'_>,
        _warm_start: Option<&[f64]>,
        _deadline: &Deadline,
    ) -> RawOutcome {
        if self.panic {
            panic!("deliberate panic in a test backend");
        }
        RawOutcome {
            termination: Termination::Converged,
            solver_status: "lies".into(),
            release_plan_m3s: vec![f64::NAN; problem.problem().horizon()],
            residuals: Residuals::UNKNOWN,
            iterations: 1,
            solve_time_s: 0.0,
            detail: None,
        }
    }
}

#[test]
fn planner_survives_a_panicking_or_lying_backend() {
    let problem = lake_como_instance(5, 24, 1.0e8, 13);
    for panic in [true, false] {
        let mut planner = ReleasePlanner::new(Box::new(Broken {
            settings: SolverSettings::default(),
            panic,
        }));
        let plan = planner.plan(&problem).unwrap();
        assert_eq!(plan.status, PlanStatus::Fallback);
        assert_eq!(plan.fallback_source, Some(FallbackSource::ClampedDemand));
        assert!(plan.release_plan_m3s.iter().all(|u| u.is_finite()));
        assert!(plan.objective.is_finite());
        // The next step falls back to the shifted previous (fallback) plan.
        let next = planner.plan(&problem).unwrap();
        assert_eq!(next.fallback_source, Some(FallbackSource::ShiftedPrevious));
    }
}

#[test]
fn lake_como_units_are_the_measured_ones() {
    let problem = lake_como_instance(2, 24, 1.0e8, 14);
    let units = Units::for_problem(&problem);
    assert_eq!(units.flow_m3s, 100.0);
    assert_eq!(units.storage_m3, 1e6);
}

#[test]
fn degenerate_weights_and_bounds_still_solve() {
    // Fixed release (u_min = u_max): the only feasible plan.
    let mut p = lake_como_instance(10, 24, 1.0e8, 15);
    p.config.release_min_m3s = 120.0;
    p.config.release_max_m3s = 120.0;
    let plan = solve(&p);
    assert!(plan.release_plan_m3s.iter().all(|&u| u == 120.0));
    assert_ne!(plan.status, PlanStatus::Fallback);
    // No storage weight: the demand is optimal.
    let mut p = lake_como_instance(10, 24, 1.0e8, 16);
    p.config.c = 0.0;
    let plan = solve(&p);
    assert_eq!(
        plan.status,
        PlanStatus::Optimal,
        "{:?}",
        plan.fallback_reason
    );
    for (u, w) in plan.release_plan_m3s.iter().zip(&p.demand_m3s) {
        assert!((u - w).abs() < 1e-3);
    }
    // H = 1.
    let p = lake_como_instance(4, 1, 2.7e8, 17);
    let plan = solve(&p);
    assert_eq!(
        plan.status,
        PlanStatus::Optimal,
        "{:?}",
        plan.fallback_reason
    );
    assert_eq!(plan.release_plan_m3s.len(), 1);
}
