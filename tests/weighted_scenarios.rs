//! Weighted scenarios (`scenario_weights`): both backends put the weights p_k into the
//! averaged cost the same way (agreement in objective to 1e-7 relative, norm and quadratic,
//! with and without the dry rows); integer weights equal repeated scenarios; a zero-weight
//! scenario changes nothing (not in the cost, not in the rows); the chance report computes no
//! ε with weights and gives the weighted violation frequency; bad weights are refused by name.

mod structured_common;

use lario::mpc::guarantee::chance_report;
use lario::mpc::instances::lake_como_instance;
use lario::mpc::{
    objective, CostForm, DryConstraint, InflowScenarios, PlanStatus, ReleasePlan, ReleasePlanner,
    ScenarioProblem, SolverSettings,
};

const OBJ_REL: f64 = 1e-7;

/// The planner's ladder with one backend alone; a plan from the backend (not a fallback).
fn plan_with(solver: &str, settings: SolverSettings, problem: &ScenarioProblem) -> ReleasePlan {
    let plan = ReleasePlanner::with_solver(solver, settings)
        .unwrap()
        .plan(problem)
        .expect("a valid problem");
    assert_ne!(
        plan.status,
        PlanStatus::Fallback,
        "{solver}: {:?}",
        plan.fallback_reason
    );
    plan
}

/// Clarabel's own answer (one attempt, certified; no ladder): the reference, with tolerances
/// tightened.
fn clarabel(problem: &ScenarioProblem) -> structured_common::Answer {
    let settings = SolverSettings {
        tolerance: 1e-11,
        ..SolverSettings::default()
    };
    structured_common::clarabel_attempt(problem, settings)
}

fn structured(problem: &ScenarioProblem) -> ReleasePlan {
    plan_with("structured", SolverSettings::default(), problem)
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= OBJ_REL * a.abs().max(b.abs()).max(1.0)
}

/// K = 6 scenarios of 24 h, with unequal weights.
fn weighted(cost: CostForm, dry: DryConstraint, storage0_m3: f64) -> ScenarioProblem {
    let mut p = lake_como_instance(6, 24, storage0_m3, 17);
    p.config.cost = cost;
    p.config.dry_constraint = dry;
    p.scenario_weights = Some(vec![0.05, 0.4, 0.1, 0.2, 0.05, 0.2]);
    p
}

#[test]
fn both_backends_agree_on_weighted_problems() {
    // A mid storage and one near the dry level (−0.2 m is 4.38e7 m³), where the rows bind.
    for storage0_m3 in [1.0e8, 4.6e7] {
        for cost in [CostForm::Norm, CostForm::Quadratic] {
            for dry in [DryConstraint::None, DryConstraint::Scenario] {
                let p = weighted(cost, dry, storage0_m3);
                let (a, b) = (clarabel(&p), structured(&p));
                assert_eq!(b.status, PlanStatus::Optimal, "{:?}", b.fallback_reason);
                assert!(
                    close(a.objective, b.objective),
                    "{cost:?} {dry:?} s0 {storage0_m3}: clarabel {} structured {}",
                    a.objective,
                    b.objective
                );
                // The weighted problem is a different problem: the unweighted plan costs more
                // under the weighted objective (or the same, when the weights do not matter).
                let mut equal = p.clone();
                equal.scenario_weights = None;
                let u_equal = structured(&equal).release_plan_m3s;
                assert!(objective(&p, &u_equal).unwrap() >= b.objective * (1.0 - 1e-9));
            }
        }
    }
}

#[test]
fn integer_weights_equal_repeated_scenarios() {
    for cost in [CostForm::Norm, CostForm::Quadratic] {
        let mut p = lake_como_instance(3, 24, 1.0e8, 5);
        p.config.cost = cost;
        p.scenario_weights = Some(vec![2.0, 1.0, 3.0]);
        let rows: Vec<Vec<f64>> = [0, 0, 1, 2, 2, 2]
            .iter()
            .map(|&k| p.scenarios_m3s.row(k).to_vec())
            .collect();
        let repeated = ScenarioProblem {
            scenarios_m3s: InflowScenarios::from_rows(&rows).unwrap(),
            scenario_weights: None,
            ..p.clone()
        };
        let u = structured(&p).release_plan_m3s;
        let j_w = objective(&p, &u).unwrap();
        let j_r = objective(&repeated, &u).unwrap();
        assert!((j_w - j_r).abs() <= 1e-12 * j_r.abs(), "{j_w} vs {j_r}");
        let (a, b) = (structured(&repeated), clarabel(&p));
        assert!(
            close(a.objective, j_w) && close(b.objective, j_w),
            "{cost:?}"
        );
        for (x, y) in u.iter().zip(&a.release_plan_m3s) {
            assert!((x - y).abs() < 1e-3, "{cost:?}: {x} vs {y}");
        }
    }
}

#[test]
fn equal_explicit_weights_equal_no_weights() {
    let p = lake_como_instance(5, 24, 1.0e8, 9);
    let mut w = p.clone();
    w.scenario_weights = Some(vec![3.0; 5]);
    let (a, b) = (structured(&p), structured(&w));
    assert!(close(a.objective, b.objective));
    for (x, y) in a.release_plan_m3s.iter().zip(&b.release_plan_m3s) {
        assert!((x - y).abs() < 1e-4, "{x} vs {y}");
    }
    // The objective of one plan: the same to rounding.
    let u = &a.release_plan_m3s;
    let (ja, jb) = (objective(&p, u).unwrap(), objective(&w, u).unwrap());
    assert!((ja - jb).abs() <= 1e-12 * ja, "{ja} vs {jb}");
}

#[test]
fn a_zero_weight_scenario_changes_nothing() {
    // Near the dry level with the rows on: the zero-weight scenario is the driest, so if it
    // constrained anything the plan would differ.
    for dry in [DryConstraint::None, DryConstraint::Scenario] {
        let mut one = lake_como_instance(1, 24, 4.6e7, 21);
        one.config.dry_constraint = dry;
        let dry_row: Vec<f64> = one.scenarios_m3s.row(0).iter().map(|q| q * 0.2).collect();
        let two = ScenarioProblem {
            scenarios_m3s: InflowScenarios::from_rows(&[
                one.scenarios_m3s.row(0).to_vec(),
                dry_row,
            ])
            .unwrap(),
            scenario_weights: Some(vec![1.0, 0.0]),
            ..one.clone()
        };
        let plan_and_objective = |p: &ScenarioProblem| {
            let plan = structured(p);
            (plan.release_plan_m3s, plan.objective)
        };
        let reference = |p: &ScenarioProblem| {
            let answer = clarabel(p);
            (answer.release_plan_m3s, answer.objective)
        };
        for (a, b) in [
            (plan_and_objective(&one), plan_and_objective(&two)),
            (reference(&one), reference(&two)),
        ] {
            assert_eq!(a.0, b.0, "{dry:?}");
            assert_eq!(a.1, b.1);
        }
        // The zero-weight scenario is no support scenario and carries no violation weight.
        if dry.is_on() {
            let u = structured(&two).release_plan_m3s;
            let report = chance_report(&two, &u, 1e-6);
            assert!(report.epsilon_posterior.is_nan());
            assert_eq!(report.violation_weight, 0.0);
            assert_eq!(report.support_scenarios, 1);
            // The same plan on the dry scenario alone would violate: the weight is what hides it.
            let mut counted = two.clone();
            counted.scenario_weights = Some(vec![0.5, 0.5]);
            let r = chance_report(&counted, &u, 1e-6);
            assert_eq!(r.violation_weight, 0.5, "{r:?}");
        }
    }
}

#[test]
fn unweighted_reports_keep_epsilon() {
    let mut p = lake_como_instance(20, 24, 4.6e7, 3);
    p.config.dry_constraint = DryConstraint::Scenario;
    let u = structured(&p).release_plan_m3s;
    let r = chance_report(&p, &u, 1e-6);
    assert!(
        r.epsilon_posterior > 0.0 && r.epsilon_posterior < 1.0,
        "{r:?}"
    );
    assert_eq!(r.violation_weight, 0.0);
}

#[test]
fn bad_weights_are_refused_by_name() {
    let p = lake_como_instance(3, 12, 1.0e8, 1);
    for (weights, field) in [
        (vec![1.0, f64::NAN, 1.0], "scenario_weights[1]"),
        (vec![1.0, 1.0, -0.5], "scenario_weights[2]"),
        (vec![0.0, 0.0, 0.0], "scenario_weights"),
        (vec![1.0, 1.0], "scenario_weights"),
        (vec![f64::MAX, f64::MAX, 1.0], "scenario_weights"),
    ] {
        let mut bad = p.clone();
        bad.scenario_weights = Some(weights.clone());
        let err = bad.validate().unwrap_err().to_string();
        assert!(err.contains(field), "{weights:?}: {err}");
        assert!(
            ReleasePlanner::with_solver("clarabel", SolverSettings::default())
                .unwrap()
                .plan(&bad)
                .is_err()
        );
    }
}

#[test]
fn the_json_form_takes_optional_weights() {
    let p = lake_como_instance(2, 4, 1.0e8, 1);
    let json = serde_json::to_value(&p).unwrap();
    assert!(json.get("scenario_weights").is_none());
    let mut with = json.clone();
    with["scenario_weights"] = serde_json::json!([0.25, 0.75]);
    let back: ScenarioProblem = serde_json::from_value(with).unwrap();
    assert_eq!(back.scenario_weights, Some(vec![0.25, 0.75]));
    assert_eq!(back.scenario_probabilities(), Some(vec![0.25, 0.75]));
}
