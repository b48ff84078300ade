//! The structured IPM agrees with Clarabel (objective to 1e-7
//! relative, u to 1e-4 m³/s) on random and real Lake Como instances, K ∈ {1, 10, 380, 9500},
//! and the edge cases; failures are reported, never a wrong plan.
//!
//! The reference is Clarabel on the cumul formulation with tolerances tightened to 1e-12
//! (tests/structured_common): at its default 1e-8 Clarabel's own u moves by up to 3e-3 m³/s
//! on flood/dry starts, and by 3e-4 m³/s between 1e-10 and 1e-12 (measured). Where even the
//! 1e-12 reference is not accurate to 1e-4 m³/s, the u check requires instead that the
//! independent certificate (`check_optimality`, a rigorous bound) proves the structured plan
//! the more accurate one; the test prints when that happens.

mod structured_common;

use lario::mpc::instances::lake_como_instance;
use lario::mpc::structured::StructuredBackend;
use lario::mpc::{
    certify, objective, Backend, Backends, ClarabelSolver, CostForm, Deadline, InflowScenarios,
    MpcError, PlanStatus, Presolved, ReleasePlanner, Rung, ScenarioProblem, SolverSettings,
    Termination,
};
use structured_common::*;

const OBJ_REL: f64 = 1e-7;
const U_ABS: f64 = 1e-4;
/// Tolerance of the Clarabel reference (gap and feasibility).
const REF_TOL: f64 = 1e-12;

/// Solves with the structured backend and the tightened Clarabel reference; asserts the plan is
/// certified optimal and agrees. Returns the structured plan.
fn agree(label: &str, problem: &ScenarioProblem) -> Vec<f64> {
    let plan = structured_plan(problem);
    assert_eq!(
        plan.status,
        PlanStatus::Optimal,
        "{label}: {:?}",
        plan.fallback_reason
    );
    let r = clarabel_reference(problem, REF_TOL);
    let j_ref = objective(problem, &r.u).unwrap();
    let rel = (plan.objective - j_ref).abs() / j_ref.abs().max(1e-300);
    let du = plan
        .release_plan_m3s
        .iter()
        .zip(&r.u)
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    let cert = lario::mpc::check_optimality(problem, &plan.release_plan_m3s).unwrap();
    let cert_ref = lario::mpc::check_optimality(problem, &r.u).unwrap();
    eprintln!(
        "{label}: J = {:.10} (ref {j_ref:.10}, {:?}), rel {rel:.1e}, max|Δu| {du:.1e} m³/s, {} it, \
         certified gap {cert:.1e} (ref {cert_ref:.1e})",
        plan.objective, r.status, plan.iterations
    );
    assert!(
        rel <= OBJ_REL,
        "{label}: objective differs by {rel:e} relative"
    );
    if du > U_ABS {
        // Clarabel cannot be tightened further (1e-12 already ends AlmostSolved on dry
        // starts). The u check then passes only if the independent certificate of
        // `check_optimality` proves the structured plan the more accurate one.
        let ours_better = cert <= 1e-12 && cert < cert_ref && plan.objective <= j_ref;
        eprintln!(
            "{label}: u differs from the reference by {du:.1e} m³/s; reference certified gap \
             {cert_ref:.1e}, ours {cert:.1e} → {}",
            if ours_better {
                "reference is the inaccurate side"
            } else {
                "FAIL"
            }
        );
        assert!(ours_better, "{label}: u differs by {du:e} m³/s");
    }
    for &u in &plan.release_plan_m3s {
        assert!(u >= problem.config.release_min_m3s && u <= problem.config.release_max_m3s);
    }
    plan.release_plan_m3s
}

#[test]
fn random_instances_k1_k10_k380() {
    for (k, seed) in [(1, 1), (10, 2), (380, 3)] {
        let p = lake_como_instance(k, 24, 1.0e8, seed);
        agree(&format!("lake_como_instance K={k}"), &p);
        let p = random_instance(seed + 10, 24, k, 0.4, 0.5);
        agree(&format!("random_instance K={k}"), &p);
    }
}

/// The instances `benches/structured.rs` times (seed 2026). At K = 1 the demand cone's optimum
/// sits at its apex (u = w); rebuilding the slack tails as `d + σ M u` there lost the relative
/// accuracy of the stored iterate and the solve stalled (NumericalError), which this catches.
#[test]
fn benchmark_instances_k1_k10_k380() {
    for k in [1, 10, 380] {
        let p = lake_como_instance(k, 24, 1.0e8, 2026);
        agree(&format!("benchmark instance K={k}"), &p);
    }
}

#[test]
fn random_instance_k9500() {
    let p = lake_como_instance(9500, 24, 1.0e8, 4);
    agree("lake_como_instance K=9500", &p);
}

#[test]
fn real_lake_como_instances() {
    for (k, level, day) in [
        (1, 0.025, 0),
        (10, 0.025, 0),
        (380, 0.6, 120),
        (380, -0.1, 250),
    ] {
        let Some(inst) = real_instance(k, level, day) else {
            return;
        };
        agree(&format!("real K={k} level={level} day={day}"), &inst);
    }
}

#[test]
fn comfortable_level_gives_u_equal_w() {
    // Mid-range level, zero-spread inflow equal to the demand: u = w exactly is optimal.
    let mut inst = random_instance(5, 24, 10, 0.5, 0.0);
    let w = inst.demand_m3s.clone();
    inst.scenarios_m3s = InflowScenarios::from_rows(&vec![w.clone(); 10]).unwrap();
    let u = agree("u = w", &inst);
    for (a, b) in u.iter().zip(&w) {
        assert!((a - b).abs() <= U_ABS, "u = {a}, w = {b}");
    }
}

#[test]
fn flood_start_releases_at_the_upper_bound() {
    let inst = random_instance(6, 24, 10, 1.6, 0.3);
    let u = agree("flood start", &inst);
    assert!(
        (u[0] - inst.config.release_max_m3s).abs() <= U_ABS,
        "u0 = {}",
        u[0]
    );
}

#[test]
fn dry_start_releases_less_than_demand() {
    let inst = random_instance(7, 24, 10, -0.35, 0.3);
    let u = agree("dry start", &inst);
    assert!(u[0] < inst.demand_m3s[0]);
}

#[test]
fn u_at_the_lower_bound() {
    // Far below the dry level with little inflow: the plan releases nothing at first.
    let mut inst = random_instance(8, 24, 10, -0.45, 0.1);
    for q in inst.scenarios_m3s.as_mut_slice() {
        *q *= 0.1;
    }
    let u = agree("lower bound", &inst);
    assert!(u[0] <= inst.config.release_min_m3s + U_ABS, "u0 = {}", u[0]);
}

#[test]
fn identical_scenarios_give_the_deterministic_solution() {
    let one = random_instance(9, 24, 1, 0.3, 0.3);
    let mut many = one.clone();
    many.scenarios_m3s = InflowScenarios::from_rows(&vec![one.scenarios_m3s.row(0); 25]).unwrap();
    let u1 = agree("K=1", &one);
    let u25 = agree("25 identical", &many);
    let du = u1
        .iter()
        .zip(&u25)
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    assert!(du <= U_ABS, "identical scenarios moved u by {du}");
}

#[test]
fn zero_spread_scenarios() {
    let mut inst = random_instance(10, 24, 10, 0.2, 0.0);
    for q in inst.scenarios_m3s.as_mut_slice() {
        *q = 120.0;
    }
    agree("zero spread", &inst);
}

#[test]
fn quadratic_cost_agrees_with_the_clarabel_backend() {
    for level in [0.3, 1.6, -0.35] {
        let mut p = lake_como_instance(50, 24, storage_at(level), 11);
        p.config.cost = CostForm::Quadratic;
        let plan = structured_plan(&p);
        assert_eq!(
            plan.status,
            PlanStatus::Optimal,
            "{:?}",
            plan.fallback_reason
        );
        let tight = SolverSettings {
            tolerance: 1e-10,
            ..SolverSettings::default()
        };
        let r = clarabel_attempt(&p, tight);
        let rel = (plan.objective - r.objective).abs() / r.objective.abs();
        let du = plan
            .release_plan_m3s
            .iter()
            .zip(&r.release_plan_m3s)
            .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        eprintln!("quadratic level {level}: rel {rel:.1e}, max|Δu| {du:.1e}");
        assert!(rel <= OBJ_REL, "quadratic: objective differs by {rel:e}");
        assert!(du <= U_ABS, "quadratic: u differs by {du:e}");
    }
}

#[test]
fn non_convergence_is_reported_and_falls_back_to_clarabel() {
    let p = lake_como_instance(20, 24, 1.0e8, 12);
    let capped = SolverSettings {
        max_iterations: 2,
        ..SolverSettings::default()
    };
    // The structured backend alone: no plan, so the planner's fallback, with the status said.
    let plan = plan_with("structured", capped, &p);
    assert_eq!(plan.status, PlanStatus::Fallback);
    assert_eq!(plan.solver_status, "MaxIterations");
    assert_eq!(plan.attempts.len(), 1, "{:?}", plan.attempts);
    assert_eq!(plan.attempts[0].termination, Termination::IterationLimit);
    // The chain: structured capped, Clarabel with its default settings, which answers.
    let switching = |max_iter| {
        let mut s = StructuredBackend::new(SolverSettings::default()).unwrap();
        s.solver_mut().settings.max_iter = max_iter;
        ReleasePlanner::new(Backends::with_switch(
            Box::new(s),
            Box::new(ClarabelSolver::new(SolverSettings::default()).unwrap()),
        ))
    };
    let plan = switching(2).plan(&p).unwrap();
    assert_eq!(plan.backend, "clarabel");
    assert_eq!(plan.status, PlanStatus::Optimal);
    let rungs: Vec<(String, Rung, Termination)> = plan
        .attempts
        .iter()
        .map(|a| (a.backend.clone(), a.rung, a.termination))
        .collect();
    assert_eq!(
        rungs,
        vec![
            (
                "structured".into(),
                Rung::First,
                Termination::IterationLimit
            ),
            ("clarabel".into(), Rung::Switch, Termination::Converged),
        ]
    );
    assert_eq!(plan.attempts[0].solver_status, "MaxIterations");
    // Without the cap the structured solver answers and Clarabel is not called.
    let plan = switching(60).plan(&p).unwrap();
    assert_eq!(plan.backend, "structured");
    assert_eq!(plan.attempts.len(), 1);
}

#[test]
fn bad_input_is_an_error_not_a_plan() {
    let mut p = lake_como_instance(5, 24, 1.0e8, 13);
    p.scenarios_m3s.row_mut(2)[3] = f64::NAN;
    for name in ["structured", "structured+clarabel"] {
        let mut planner = ReleasePlanner::with_solver(name, SolverSettings::default()).unwrap();
        match planner.plan(&p) {
            Err(MpcError::InvalidProblem { field, .. }) => {
                assert_eq!(field, "scenarios_m3s[2][3]", "{name}")
            }
            other => panic!("{name}: expected an invalid-problem error, got {other:?}"),
        }
    }
    // Called directly (no validation), the structured backend gives no certified plan rather
    // than a wrong one, and refuses a wrong shape.
    let mut s = StructuredBackend::new(SolverSettings::default()).unwrap();
    let out = s.solve(&Presolved::new(&p), None, &Deadline::none());
    assert!(
        !out.termination.has_plan()
            || certify(&p, &out.release_plan_m3s, None, &SolverSettings::default())
                .map_or(true, |c| !c.certified()),
        "{out:?}"
    );
    let mut short = lake_como_instance(5, 24, 1.0e8, 13);
    short.demand_m3s.pop();
    let out = s.solve(&Presolved::new(&short), None, &Deadline::none());
    assert_eq!(out.termination, Termination::Unsupported, "{out:?}");
}

#[test]
fn warm_started_sequence_agrees() {
    // One planner over a closed-loop-like sequence: each step warm-starts from the previous
    // plan shifted by one step; every step must still agree with the reference and with a
    // cold solve.
    let mut planner = ReleasePlanner::with_solver("structured", SolverSettings::default()).unwrap();
    let mut storage = storage_at(1.3);
    let mut warm_iterations = 0;
    let mut cold_iterations = 0;
    for step in 0..6 {
        let p = lake_como_instance(40, 24, storage, 200 + step);
        let plan = planner.plan(&p).unwrap();
        assert_eq!(plan.status, PlanStatus::Optimal);
        // Every step after the first starts from the previous plan.
        assert_eq!(plan.attempts[0].warm, step > 0, "step {step}");
        let cold_plan = structured_plan(&p);
        if step > 0 {
            warm_iterations += plan.iterations;
            cold_iterations += cold_plan.iterations;
        }
        let r = clarabel_reference(&p, REF_TOL);
        let j_ref = objective(&p, &r.u).unwrap();
        assert!(
            (plan.objective - j_ref).abs() <= OBJ_REL * j_ref,
            "step {step}"
        );
        let du = plan
            .release_plan_m3s
            .iter()
            .zip(&cold_plan.release_plan_m3s)
            .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        assert!(
            du <= U_ABS,
            "step {step}: warm and cold plans differ by {du}"
        );
        storage += 3600.0 * (p.scenarios_m3s.row(0)[0] - plan.release_plan_m3s[0]);
    }
    // The warm start reaches the solver: the warm steps differ from cold ones.
    assert_ne!(warm_iterations, cold_iterations);
}
