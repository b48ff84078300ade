//! The level constraints (`dry_constraint`): the structured IPM agrees with Clarabel in
//! objective (1e-7 relative) on instances where the rows bind, hard and soft, with and without
//! the flood rows, norm and quadratic cost; the soft version is exact (the hard plan) wherever
//! the hard one is feasible; an infeasible start gives a degraded plan with its reason, which
//! keeps the excess at its minimum, never an error.
//!
//! The instances start near the dry level (or the flood level for the flood rows), where the
//! paper's plan takes some scenarios across the threshold, so the rows bind; each test asserts
//! that they do (the unconstrained plan breaks them), so that agreement is not trivial.

mod structured_common;

use lario::mpc::constraint::{soft_penalty_per_m3, LevelBounds};
use lario::mpc::instances::lake_como_instance;
use lario::mpc::structured::StructuredBackend;
use lario::mpc::{
    certify, check_optimality, objective, Backend, CostForm, Deadline, DryConstraint, PlanStatus,
    Presolved, ReleasePlan, ReleasePlanner, ScenarioProblem, SolverSettings,
};

const OBJ_REL: f64 = 1e-7;

/// The planner with one backend alone.
fn plan_with(solver: &str, settings: SolverSettings, problem: &ScenarioProblem) -> ReleasePlan {
    ReleasePlanner::with_solver(solver, settings)
        .unwrap()
        .plan(problem)
        .expect("a valid problem")
}

/// The structured backend alone, through the planner's ladder.
fn structured(problem: &ScenarioProblem) -> ReleasePlan {
    plan_with("structured", SolverSettings::default(), problem)
}

/// One attempt of the structured backend alone, without the ladder's retries: whether its
/// iterate is a certified plan.
fn structured_attempt_certified(problem: &ScenarioProblem) -> bool {
    let mut s = StructuredBackend::new(SolverSettings::default()).unwrap();
    let out = s.solve(&Presolved::new(problem), None, &Deadline::none());
    out.termination.has_plan()
        && certify(problem, &out.release_plan_m3s, None, s.settings()).is_ok_and(|c| c.certified())
}

/// Clarabel's own answer (one attempt, certified; no ladder), with tolerances tightened so
/// that its objective is a reference to 1e-7 relative.
fn clarabel_reference(problem: &ScenarioProblem) -> structured_common::Answer {
    let settings = SolverSettings {
        tolerance: 1e-11,
        ..SolverSettings::default()
    };
    structured_common::clarabel_attempt(problem, settings)
}

fn with_mode(problem: &ScenarioProblem, mode: DryConstraint, flood: bool) -> ScenarioProblem {
    let mut p = problem.clone();
    p.config.dry_constraint = mode;
    p.config.flood_constraint = flood;
    p
}

/// The largest excess of a plan over the rows of `problem` \[m³\].
fn excess(problem: &ScenarioProblem, plan: &[f64]) -> f64 {
    LevelBounds::of(problem)
        .unwrap()
        .excess(problem.config.dt_s, plan)
        .max_m3
}

/// Structured and Clarabel on `problem` (with rows): both certified, objectives within
/// `OBJ_REL`, plans inside the rows. Returns the structured plan.
fn agree(label: &str, problem: &ScenarioProblem) -> ReleasePlan {
    problem.validate().unwrap();
    let plan = structured(problem);
    assert_eq!(
        plan.status,
        PlanStatus::Optimal,
        "{label}: {:?}",
        plan.fallback_reason
    );
    let reference = clarabel_reference(problem);
    let rel = (plan.objective - reference.objective).abs() / reference.objective.abs();
    let du = plan
        .release_plan_m3s
        .iter()
        .zip(&reference.release_plan_m3s)
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    let cert = check_optimality(problem, &plan.release_plan_m3s).unwrap();
    eprintln!(
        "{label}: J = {:.10} (Clarabel {:.10}, {}), rel {rel:.1e}, max|Δu| {du:.1e} m³/s, {} it, \
         certified gap {cert:.1e}, excess {:.1e} m³",
        plan.objective,
        reference.objective,
        reference.solver_status,
        plan.iterations,
        excess(problem, &plan.release_plan_m3s)
    );
    assert!(
        rel <= OBJ_REL,
        "{label}: objective differs by {rel:e} relative"
    );
    plan
}

/// Instances near the dry level where the unconstrained plan breaks the dry rows.
fn dry_instances() -> Vec<(String, ScenarioProblem)> {
    let mut out = Vec::new();
    for (k, seed) in [(1, 5), (10, 6), (380, 7), (380, 8)] {
        for s0 in [4.6e7, 5.0e7, 5.6e7] {
            out.push((
                format!("K={k} seed={seed} s0={s0:e}"),
                lake_como_instance(k, 24, s0, seed),
            ));
        }
    }
    out
}

#[test]
fn hard_rows_agree_with_clarabel_where_they_bind() {
    let mut binding = 0;
    for (label, base) in dry_instances() {
        let free = ReleasePlanner::with_solver("structured+clarabel", SolverSettings::default())
            .unwrap()
            .plan(&base)
            .unwrap();
        let p = with_mode(&base, DryConstraint::Scenario, false);
        let broken = excess(&p, &free.release_plan_m3s) > 1e3;
        binding += usize::from(broken);
        let plan = agree(&format!("hard {label}"), &p);
        assert!(
            excess(&p, &plan.release_plan_m3s) <= 20.0,
            "{label}: the hard plan breaks the rows"
        );
        // Constraining cannot lower the cost.
        assert!(plan.objective >= free.objective * (1.0 - 1e-9), "{label}");
    }
    assert!(binding >= 8, "only {binding} of 12 instances bind");
}

#[test]
fn soft_rows_are_exact_where_the_hard_rows_are_feasible() {
    for (label, base) in dry_instances() {
        let hard = with_mode(&base, DryConstraint::Scenario, false);
        let soft = with_mode(&base, DryConstraint::SoftScenario, false);
        let bounds = LevelBounds::of(&hard).unwrap();
        assert!(bounds.feasibility(&hard).margin_m3 > 0.0, "{label}");
        let plan_soft = agree(&format!("soft {label}"), &soft);
        let plan_hard = structured(&hard);
        let rel = (plan_soft.objective - plan_hard.objective).abs() / plan_hard.objective;
        assert!(
            rel <= OBJ_REL,
            "{label}: soft {} vs hard {}",
            plan_soft.objective,
            plan_hard.objective
        );
        assert!(
            excess(&soft, &plan_soft.release_plan_m3s) <= 20.0,
            "{label}: the soft plan pays a penalty where the hard rows hold"
        );
    }
}

#[test]
fn flood_rows_agree_with_clarabel() {
    let s_max = lario::mpc::ProblemConfig::default().storage_max_m3;
    let mut binding = 0;
    for (k, seed) in [(10, 11), (380, 12)] {
        let mut base = lake_como_instance(k, 24, s_max - 4.0e6, seed);
        // A wet spell: inflows well above the demand.
        for q in base.scenarios_m3s.as_mut_slice() {
            *q += 200.0;
        }
        for mode in [DryConstraint::Scenario, DryConstraint::SoftScenario] {
            let p = with_mode(&base, mode, true);
            let free = ReleasePlanner::with_solver("clarabel", SolverSettings::default())
                .unwrap()
                .plan(&base)
                .unwrap();
            binding += usize::from(excess(&p, &free.release_plan_m3s) > 1e3);
            let plan = agree(&format!("flood {mode:?} K={k}"), &p);
            assert!(excess(&p, &plan.release_plan_m3s) <= 20.0);
        }
    }
    assert!(binding >= 2, "the flood rows bind in {binding} cases");
}

#[test]
fn quadratic_cost_with_dry_rows_agrees() {
    for (k, seed) in [(10, 21), (380, 22)] {
        // A small storage weight, so that the demand term drains the lake below the dry level
        // in the driest scenarios unless the rows hold.
        let mut base = lake_como_instance(k, 24, 4.6e7, seed);
        base.config.cost = CostForm::Quadratic;
        base.config.c = 1e-12;
        let free = ReleasePlanner::with_solver("clarabel", SolverSettings::default())
            .unwrap()
            .plan(&base)
            .unwrap();
        for mode in [DryConstraint::Scenario, DryConstraint::SoftScenario] {
            let p = with_mode(&base, mode, false);
            assert!(
                excess(&p, &free.release_plan_m3s) > 1e3,
                "K={k}: the rows do not bind"
            );
            agree(&format!("quadratic {mode:?} K={k}"), &p);
        }
    }
}

/// At the dry level with every scenario's inflow below the minimum release, no plan keeps the
/// lake above it: the planner answers with the soft plan, degraded, and says why.
#[test]
fn an_infeasible_start_gives_a_degraded_plan_with_its_reason() {
    for k in [1, 380] {
        let mut p = lake_como_instance(k, 24, 0.0, 31);
        p.config.release_min_m3s = 5.0;
        p.storage0_m3 = p.config.storage_min_m3 + 2.0e4;
        for q in p.scenarios_m3s.as_mut_slice() {
            *q = (*q * 0.01).min(3.0);
        }
        let hard = with_mode(&p, DryConstraint::Scenario, false);
        assert!(LevelBounds::of(&hard).unwrap().feasibility(&hard).margin_m3 < 0.0);
        for backend in ["structured+clarabel", "clarabel", "structured"] {
            let mut planner =
                ReleasePlanner::with_solver(backend, SolverSettings::default()).unwrap();
            let plan = planner
                .plan(&hard)
                .expect("an infeasible step is not an error");
            assert_eq!(plan.status, PlanStatus::Degraded, "{backend} K={k}");
            let reason = plan.fallback_reason.clone().unwrap_or_default();
            assert!(
                reason.contains("cannot hold") && reason.contains("hour"),
                "{backend}: {reason}"
            );
            // The minimum release minimises every hour's excess at once (one side): the soft
            // plan reaches that minimum.
            let least = excess(&hard, &vec![5.0; 24]);
            let got = excess(&hard, &plan.release_plan_m3s);
            assert!(
                got <= least + 20.0,
                "{backend} K={k}: excess {got} > least {least}"
            );
            assert!(objective(&hard, &plan.release_plan_m3s).is_ok());
        }
        // Both backends agree on the soft problem itself.
        let soft = with_mode(&p, DryConstraint::SoftScenario, false);
        let plan = agree(&format!("infeasible soft K={k}"), &soft);
        let penalty = soft_penalty_per_m3(&soft)
            * LevelBounds::of(&soft)
                .unwrap()
                .excess(soft.config.dt_s, &plan.release_plan_m3s)
                .total_m3;
        assert!(
            penalty > 0.0,
            "K={k}: an infeasible step must pay a penalty"
        );
    }
}

/// The certificate does not ignore the rows: the unconstrained optimum is refused as a plan of
/// the hard problem, and the hard optimum is not certified for the problem without rows.
#[test]
fn the_certificate_sees_the_rows() {
    let base = lake_como_instance(380, 24, 5.0e7, 7);
    let hard = with_mode(&base, DryConstraint::Scenario, false);
    let free = structured(&base);
    let constrained = structured(&hard);
    assert!(check_optimality(&hard, &free.release_plan_m3s).is_err());
    let gap_free = check_optimality(&base, &constrained.release_plan_m3s).unwrap();
    assert!(gap_free > 1e-4, "{gap_free}");
    let gap = check_optimality(&hard, &constrained.release_plan_m3s).unwrap();
    assert!(gap <= 1e-6, "{gap}");
}

/// Measurement, not a test (`cargo test --release --test chance_agreement explore_iterations --
/// --ignored --nocapture`): structured iterations without rows, with hard rows and with soft
/// rows on instances near the dry level, several seeds per K.
#[test]
#[ignore]
fn explore_iterations() {
    for k in [1, 10, 380, 2000] {
        let mut sums = [0u32; 3];
        let mut worst = [0.0f64; 3];
        let n = 12;
        for seed in 0..n {
            let s0 = 4.6e7 + 1.0e6 * seed as f64;
            let base = lake_como_instance(k, 24, s0, 100 + seed);
            let mut its = [0u32; 3];
            for (i, mode) in DryConstraint::ALL.into_iter().enumerate() {
                let p = with_mode(&base, mode, false);
                let plan = structured(&p);
                if plan.status == PlanStatus::Optimal {
                    its[i] = plan.iterations;
                    sums[i] += plan.iterations;
                } else {
                    eprintln!("K={k} seed={seed} {mode:?}: {:?}", plan.fallback_reason);
                    its[i] = 1;
                }
            }
            for i in 1..3 {
                worst[i] = worst[i].max(its[i] as f64 / its[0] as f64);
            }
        }
        eprintln!(
            "K={k}: mean iterations none {:.1}, scenario {:.1}, soft-scenario {:.1}; \
             worst ratio to none: scenario {:.2}, soft {:.2}",
            sums[0] as f64 / n as f64,
            sums[1] as f64 / n as f64,
            sums[2] as f64 / n as f64,
            worst[1],
            worst[2]
        );
    }
}

/// How often the structured backend ends uncertified near the dry level, by mode, on the
/// instances whose hard rows have room (the others the planner hands over soft): one attempt
/// alone, and through the planner's ladder with the structured backend alone (its retry in
/// the other mode, rung 7):
/// `cargo test --release --test chance_agreement failure_rates -- --ignored --nocapture`.
#[test]
#[ignore]
fn failure_rates() {
    use lario::mpc::constraint::room_slack_m3;
    for k in [1usize, 10, 380] {
        let mut fails = [0; 3];
        let mut ladder_fails = [0; 3];
        let mut counted = 0;
        let n = if k == 380 { 30 } else { 100 };
        for seed in 0..n {
            let s0 = 4.4e7 + 2.0e5 * seed as f64;
            let base = lake_como_instance(k, 24, s0, 500 + seed);
            let hard = with_mode(&base, DryConstraint::Scenario, false);
            let bounds = LevelBounds::of(&hard).unwrap();
            if !bounds.feasibility(&hard).has_room(room_slack_m3(&hard)) {
                continue;
            }
            counted += 1;
            for (i, mode) in DryConstraint::ALL.into_iter().enumerate() {
                let p = with_mode(&base, mode, false);
                if !structured_attempt_certified(&p) {
                    fails[i] += 1;
                }
                if structured(&p).status != PlanStatus::Optimal {
                    ladder_fails[i] += 1;
                }
            }
        }
        eprintln!(
            "K={k}: of {counted} instances near the dry level with room for the hard rows, not \
             certified optimal by one structured attempt: none {}, scenario {}, soft {}; by the \
             ladder with the structured backend alone: none {}, scenario {}, soft {}",
            fails[0], fails[1], fails[2], ladder_fails[0], ladder_fails[1], ladder_fails[2]
        );
    }
}
