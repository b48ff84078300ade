//! The level constraints of every strategy: the deterministic strategies' single path, the
//! scenario strategy's support, posterior level and empirical check, infeasible starts, and K
//! from the guarantee.

use super::*;

/// A controller of `strategy` with the level constraints in `mode`, K = 20, a small empirical
/// check.
fn constrained(strategy: Strategy, mode: crate::mpc::DryConstraint) -> Controller {
    let mut c = config(strategy);
    c.problem.dry_constraint = mode;
    c.test_scenarios = 500;
    build(c)
}

/// A step near the dry level: `level_m` with the external path `forecast`.
fn near_dry(level_m: f64, forecast: &[f64]) -> StepInput<'_> {
    StepInput {
        level_m,
        forecast_m3s: Some(forecast),
        ..input(0, None)
    }
}

#[test]
fn the_dry_constraint_of_the_deterministic_strategies_is_on_their_single_path() {
    use crate::mpc::DryConstraint;
    let dry_level = crate::constants::DRY_LEVEL_M;
    // 5 mm above the dry level with a low inflow: the paper's plan follows the demand and
    // takes the lake below the dry level; the constrained plan must not on its own path.
    let forecast = vec![40.0; HORIZON_MAX];
    let step = near_dry(dry_level + 0.005, &forecast);
    for strategy in [
        Strategy::DeterministicClimatology,
        Strategy::DeterministicForecast,
        Strategy::External,
    ] {
        let free = constrained(strategy, DryConstraint::None)
            .step(&step)
            .unwrap();
        let hard = constrained(strategy, DryConstraint::Scenario)
            .step(&step)
            .unwrap();
        let name = strategy.name();
        assert_eq!(hard.scenarios_used, 1, "{name}");
        assert_eq!(
            hard.plan.status,
            PlanStatus::Optimal,
            "{name}: {:?}",
            hard.plan.fallback_reason
        );
        // One path: its storage is the predicted one; it stays above s_min up to the plans'
        // slack (18 m³, about 1e-7 m).
        assert!(
            hard.predicted_min_level_m >= dry_level - 1e-6,
            "{name}: {}",
            hard.predicted_min_level_m
        );
        assert!(
            hard.plan.objective >= free.plan.objective * (1.0 - 1e-9),
            "{name}"
        );
        // The single path supports the rows; the check on fresh paths is the scenario
        // strategy's only.
        assert_eq!(hard.assessment.chance.support_scenarios, 1, "{name}");
        assert!(hard.assessment.test.is_none(), "{name}");
        assert!(free.assessment.chance.epsilon_posterior.is_nan(), "{name}");
        if strategy == Strategy::External {
            // The paper's plan ends 1.1e-5 m below the dry level here (measured), the
            // constrained one at most 1e-6 m (the plans' slack is 1.2e-7 m).
            assert!(
                free.predicted_min_level_m < dry_level - 5e-6,
                "{name}: {}",
                free.predicted_min_level_m
            );
            assert!(hard.plan.objective > free.plan.objective, "{name}");
        }
    }
}

#[test]
fn the_scenario_strategy_reports_its_support_its_posterior_level_and_its_check() {
    use crate::mpc::DryConstraint;
    let forecast = vec![0.0; HORIZON_MAX];
    let step = near_dry(crate::constants::DRY_LEVEL_M + 0.02, &forecast);
    for mode in [DryConstraint::Scenario, DryConstraint::SoftScenario] {
        let report = constrained(Strategy::Scenario, mode).step(&step).unwrap();
        let a = report.assessment;
        let s = a.chance.support_scenarios;
        assert!(s >= 1 && s <= 24, "{mode:?}: {s} support scenarios");
        let e = a.chance.epsilon_posterior;
        assert!(e > 0.0 && e <= 1.0, "{mode:?}: {e}");
        let test = a.test.expect("the check runs for the scenario strategy");
        assert_eq!(test.scenarios, 500);
        assert_eq!(test.frequency, test.violations as f64 / 500.0);
        assert!(test.upper_bound > test.frequency && test.upper_bound <= 1.0);
        // The plan keeps all K planned scenarios above the dry level.
        assert!(
            a.chance.excess_m3 <= 20.0,
            "{mode:?}: {}",
            a.chance.excess_m3
        );
    }
    // Without rows: no support, no posterior level, the check still measured.
    let report = constrained(Strategy::Scenario, DryConstraint::None)
        .step(&step)
        .unwrap();
    assert_eq!(report.assessment.chance.support_scenarios, 0);
    assert!(report.assessment.chance.epsilon_posterior.is_nan());
    assert!(report.assessment.test.is_some());
}

#[test]
fn an_infeasible_start_gives_a_degraded_plan_with_its_reason_not_an_error() {
    use crate::mpc::DryConstraint;
    // Below the dry level with no inflow: no release keeps the lake above it.
    let forecast = vec![0.0; HORIZON_MAX];
    let step = near_dry(crate::constants::DRY_LEVEL_M - 0.001, &forecast);
    for strategy in [Strategy::External, Strategy::Scenario] {
        let report = constrained(strategy, DryConstraint::Scenario)
            .step(&step)
            .expect("an infeasible start is not an error");
        assert_eq!(
            report.plan.status,
            PlanStatus::Degraded,
            "{}",
            strategy.name()
        );
        let reason = report.plan.fallback_reason.unwrap_or_default();
        assert!(
            reason.contains("cannot hold"),
            "{}: {reason}",
            strategy.name()
        );
        assert!(report.assessment.chance.excess_m3 > 0.0);
    }
}

#[test]
fn k_from_the_guarantee_counts_both_sides_with_the_flood_rows() {
    use crate::mpc::{scenario_count, DryConstraint};
    for bound in [ScenarioBound::Explicit, ScenarioBound::CampiGaratti] {
        let mut c = ControllerConfig {
            scenario_count: ScenarioCount::FromGuarantee {
                epsilon: 0.2,
                beta: 1e-6,
                bound,
            },
            ..ControllerConfig::default()
        };
        c.problem.dry_constraint = DryConstraint::Scenario;
        let one_side = Controller::new(c.clone(), data())
            .unwrap()
            .0
            .scenarios_per_step();
        c.problem.flood_constraint = true;
        let both = Controller::new(c, data()).unwrap().0.scenarios_per_step();
        assert_eq!(one_side, scenario_count(0.2, 1e-6, 24, bound).unwrap());
        assert_eq!(both, scenario_count(0.2, 1e-6, 48, bound).unwrap());
        assert!(both > one_side);
    }
    // The paper's closed form K >= (2/eps)(ln(1/beta) + d), d = 48 here.
    let closed = (2.0 / 0.2 * ((1.0f64 / 1e-6).ln() + 48.0)).ceil() as usize;
    assert_eq!(
        scenario_count(0.2, 1e-6, 48, ScenarioBound::Explicit).unwrap(),
        closed
    );
}
