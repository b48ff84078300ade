//! The ScenarioMPC variable table: value references, the fixed rows and the generated
//! families (`forecast[h]`, `ensemble[m,h]`, `ensemble_weights[m]`), the one source of the
//! FMI 2.0 and FMI 3.0 modelDescription.xml.

use super::*;

/// Value references (Real unless noted).
pub mod vr {
    /// Input: measured level \[m\].
    pub const LEVEL: u32 = 0;
    /// Input: inflow over the last step [m³/s].
    pub const INFLOW: u32 = 1;
    /// Input: demand [m³/s], used when `demand_source` = 1.
    pub const DEMAND: u32 = 2;
    /// Inputs `forecast[1]` … `forecast[HORIZON_MAX]` [m³/s] start here.
    pub const FORECAST_1: u32 = 100;
    /// Output: the first move of the plan [m³/s].
    pub const RELEASE_DECISION: u32 = 10;
    /// Output: solve time of the step \[s\].
    pub const SOLVE_TIME: u32 = 11;
    /// Output: forecaster refit time of the step \[s\].
    pub const REFIT_TIME: u32 = 12;
    /// Output: scenario sampling time of the step \[s\].
    pub const SAMPLE_TIME: u32 = 13;
    /// Output: mean scenario inflow of the next hour [m³/s].
    pub const INFLOW_NEXT_MEAN: u32 = 14;
    /// Output: 10th percentile of it.
    pub const INFLOW_NEXT_P10: u32 = 15;
    /// Output: 90th percentile of it.
    pub const INFLOW_NEXT_P90: u32 = 16;
    /// Output: predicted minimum level over the horizon and the scenarios \[m\].
    pub const PREDICTED_MIN_LEVEL: u32 = 17;
    /// Output: the demand w of the step [m³/s].
    pub const DEMAND_NOW: u32 = 18;
    /// Output: objective of the plan.
    pub const PLAN_OBJECTIVE: u32 = 19;
    /// Parameter: ε.
    pub const EPSILON: u32 = 30;
    /// Parameter: β.
    pub const BETA: u32 = 31;
    /// Parameter: c.
    pub const STORAGE_WEIGHT: u32 = 32;
    /// Parameter: λ.
    pub const DEMAND_WEIGHT: u32 = 33;
    /// Parameter: dry level \[m\].
    pub const DRY_LEVEL: u32 = 34;
    /// Parameter: flood level \[m\].
    pub const FLOOD_LEVEL: u32 = 35;
    /// Parameter: area \[m²\].
    pub const AREA: u32 = 36;
    /// Parameter: h0 \[m\].
    pub const H0: u32 = 37;
    /// Parameter: u_min [m³/s].
    pub const RELEASE_MIN: u32 = 38;
    /// Parameter: u_max [m³/s].
    pub const RELEASE_MAX: u32 = 39;
    /// Parameter: solver tolerance.
    pub const SOLVER_TOLERANCE: u32 = 40;
    /// Parameter: per-step solver time limit \[s\].
    pub const STEP_TIME_LIMIT: u32 = 41;
    /// Integer parameter: strategy.
    pub const STRATEGY: u32 = 0;
    /// Integer parameter: horizon H.
    pub const HORIZON: u32 = 1;
    /// Integer parameter: K (0 derives it from ε and β).
    pub const SCENARIO_COUNT: u32 = 2;
    /// Integer parameter: seed.
    pub const SEED: u32 = 3;
    /// Integer parameter: refit every N steps.
    pub const RETRAIN_INTERVAL: u32 = 4;
    /// Integer parameter: 0 the paper's formula, 1 the Campi–Garatti bound.
    pub const SCENARIO_BOUND: u32 = 5;
    /// Integer parameter: 0 norm, 1 quadratic.
    pub const COST_FORM: u32 = 6;
    /// Integer parameter: 0 demand table, 1 `demand` input.
    pub const DEMAND_SOURCE: u32 = 7;
    /// Integer parameter: solver iteration limit.
    pub const SOLVER_MAX_ITERATIONS: u32 = 8;
    /// Integer output: solver iterations.
    pub const SOLVER_ITERATIONS: u32 = 50;
    /// Integer output: 0 optimal, 1 degraded, 2 fallback.
    pub const PLAN_STATUS: u32 = 51;
    /// Integer output: K used.
    pub const SCENARIOS_USED: u32 = 52;
    /// Boolean parameter: clip scenarios at 0.
    pub const CLIP_SCENARIOS: u32 = 0;
    /// String parameter: FMI time 0.
    pub const START_DATE: u32 = 0;
    /// String parameter: history file in resources/.
    pub const HISTORY_FILE: u32 = 1;
    /// String parameter: climatology file.
    pub const CLIMATOLOGY_FILE: u32 = 2;
    /// String parameter: demand file.
    pub const DEMAND_FILE: u32 = 3;
    /// String parameter: solver name.
    pub const SOLVER: u32 = 4;
    /// String parameter: scenario model name.
    pub const SCENARIO_MODEL: u32 = 5;
    /// String parameter: the level constraints' mode (none, scenario, soft-scenario).
    pub const DRY_CONSTRAINT: u32 = 10;
    /// Boolean parameter: the flood rows too.
    pub const FLOOD_CONSTRAINT: u32 = 10;
    /// Integer parameter: fresh paths of the empirical check.
    pub const TEST_SCENARIOS: u32 = 60;
    /// Integer output: support scenarios of the plan's level rows.
    pub const SUPPORT_SCENARIOS: u32 = 61;
    /// Output: the a-posteriori violation level ε(s*).
    pub const EPSILON_POSTERIOR: u32 = 60;
    /// Output: the plan's largest excess over the level rows in the planned scenarios \[m\].
    pub const CONSTRAINT_EXCESS: u32 = 61;
    /// Output: violation frequency on the fresh paths.
    pub const TEST_VIOLATION_FREQUENCY: u32 = 62;
    /// Output: its Clopper–Pearson upper bound at confidence 1 − β.
    pub const TEST_VIOLATION_UPPER: u32 = 63;
    /// Output: time of the empirical check \[s\].
    pub const TEST_TIME: u32 = 64;
    /// Output: the plan's lowest level on the external path `forecast[1..H]` \[m\].
    pub const EXTERNAL_MIN_LEVEL: u32 = 65;
    /// Inputs `ensemble[m,h]` [m³/s] start here: member m (1-based) hour h at
    /// `ENSEMBLE_1 + (m − 1)·HORIZON_MAX + (h − 1)`.
    pub const ENSEMBLE_1: u32 = 1000;
    /// Inputs `ensemble_weights[1]` … `ensemble_weights[ENSEMBLE_MEMBERS_MAX]` start here.
    pub const ENSEMBLE_WEIGHTS_1: u32 = 4000;
    /// Integer parameter: members M of the ensemble used.
    pub const MEMBERS: u32 = 70;
    /// Integer parameter: own scenarios added to the ensemble.
    pub const ENSEMBLE_AUGMENT: u32 = 71;
    /// Output: the weighted violation frequency in the planned scenarios.
    pub const VIOLATION_WEIGHT: u32 = 66;
}

/// The number of `ensemble[m,h]` inputs.
pub(super) const ENSEMBLE_VALUES: usize = ENSEMBLE_MEMBERS_MAX * HORIZON_MAX;

pub(super) const M3S: Option<&str> = Some("m3/s");
pub(super) const M: Option<&str> = Some("m");
pub(super) const S: Option<&str> = Some("s");
pub(super) const SOLVER: SolverSettings = SolverSettings::DEFAULT;

#[rustfmt::skip]
pub(super) static FIXED_VARIABLES: [Variable; 57] = [
    var("level", vr::LEVEL, Input, Continuous, Start::Real(k::LEVEL_2000_01_01_M), M, "Measured lake level"),
    var("inflow", vr::INFLOW, Input, Continuous, Start::Real(0.0), M3S, "Inflow measured over the last step; appended to the history"),
    var("demand", vr::DEMAND, Input, Continuous, Start::Real(0.0), M3S, "Downstream demand, used over the whole horizon when demand_source = 1"),
    var("release_decision", vr::RELEASE_DECISION, Output, Discrete, Start::RealCalculated, M3S, "First move of the release plan, for the coming step"),
    var("solve_time", vr::SOLVE_TIME, Output, Discrete, Start::RealCalculated, S, "Solver time of the last step"),
    var("refit_time", vr::REFIT_TIME, Output, Discrete, Start::RealCalculated, S, "Forecaster refit time of the last step"),
    var("sample_time", vr::SAMPLE_TIME, Output, Discrete, Start::RealCalculated, S, "Scenario sampling time of the last step"),
    var("inflow_next_mean", vr::INFLOW_NEXT_MEAN, Output, Discrete, Start::RealCalculated, M3S, "Mean planned inflow of the next hour over the scenarios"),
    var("inflow_next_p10", vr::INFLOW_NEXT_P10, Output, Discrete, Start::RealCalculated, M3S, "10th percentile of the next hour's scenario inflow"),
    var("inflow_next_p90", vr::INFLOW_NEXT_P90, Output, Discrete, Start::RealCalculated, M3S, "90th percentile of the next hour's scenario inflow"),
    var("predicted_min_level", vr::PREDICTED_MIN_LEVEL, Output, Discrete, Start::RealCalculated, M, "Lowest level over the horizon and the scenarios under the plan"),
    var("demand_now", vr::DEMAND_NOW, Output, Discrete, Start::RealCalculated, M3S, "Demand w of the coming step, as planned for"),
    var("plan_objective", vr::PLAN_OBJECTIVE, Output, Discrete, Start::RealCalculated, None, "Objective of the plan (paper eq. MPC, SI units)"),
    var("solver_iterations", vr::SOLVER_ITERATIONS, Output, Discrete, Start::IntegerCalculated, None, "Interior-point iterations of the last solve"),
    var("plan_status", vr::PLAN_STATUS, Output, Discrete, Start::IntegerCalculated, None, "0 optimal, 1 degraded, 2 fallback"),
    var("scenarios_used", vr::SCENARIOS_USED, Output, Discrete, Start::IntegerCalculated, None, "Number of inflow scenarios K of the last solve"),
    var("strategy", vr::STRATEGY, Parameter, Fixed, Start::Integer(defaults::STRATEGY.code()), None, "0 scenario, 1 deterministic-climatology, 2 deterministic-forecast, 3 external (oracle), 4 ensemble").bounded(0.0, 4.0),
    var("horizon", vr::HORIZON, Parameter, Fixed, Start::Integer(k::HORIZON_STEPS as i32), None, "Prediction horizon H [steps]").bounded(1.0, HORIZON_MAX as f64).structural(),
    var("scenario_count", vr::SCENARIO_COUNT, Parameter, Fixed, Start::Integer(k::SCENARIO_COUNT as i32), None, "K; 0 derives K from epsilon and beta").bounded(0.0, SCENARIO_COUNT_MAX as f64),
    var("epsilon", vr::EPSILON, Parameter, Fixed, Start::Real(k::SCENARIO_EPSILON), None, "Tolerated violation level, used when scenario_count = 0").bounded(1e-9, 0.999999),
    var("beta", vr::BETA, Parameter, Fixed, Start::Real(k::SCENARIO_BETA), None, "Confidence parameter: of K when scenario_count = 0, of epsilon_posterior and of the test's upper bound").bounded(1e-300, 0.999999),
    var("scenario_bound", vr::SCENARIO_BOUND, Parameter, Fixed, Start::Integer(defaults::SCENARIO_BOUND.code()), None, "0 the paper's formula, 1 the exact Campi-Garatti binomial bound").bounded(0.0, 1.0),
    var("storage_weight", vr::STORAGE_WEIGHT, Parameter, Fixed, Start::Real(k::STORAGE_WEIGHT_C), None, "c, weight of the storage terms").bounded(0.0, 1e6),
    var("demand_weight", vr::DEMAND_WEIGHT, Parameter, Fixed, Start::Real(k::DEMAND_WEIGHT_LAMBDA), None, "lambda, weight of the demand term").bounded(0.0, 1e6),
    var("cost_form", vr::COST_FORM, Parameter, Fixed, Start::Integer(defaults::COST_FORM.code()), None, "0 norms (paper eq. MPC), 1 squared norms (eq. 1/3)").bounded(0.0, 1.0),
    var("dry_level", vr::DRY_LEVEL, Parameter, Fixed, Start::Real(k::DRY_LEVEL_M), M, "Dry level behind s_min").bounded(-10.0, 10.0),
    var("flood_level", vr::FLOOD_LEVEL, Parameter, Fixed, Start::Real(k::FLOOD_LEVEL_M), M, "Flood level behind s_max").bounded(-10.0, 10.0),
    var("area", vr::AREA, Parameter, Fixed, Start::Real(k::LAKE_AREA_M2), Some("m2"), "Lake surface, to turn levels into storages").bounded(1.0, 1e12),
    var("h0", vr::H0, Parameter, Fixed, Start::Real(k::LAKE_H0_M), M, "Level of zero storage").bounded(-10.0, 10.0),
    var("release_min", vr::RELEASE_MIN, Parameter, Fixed, Start::Real(k::RELEASE_MIN_M3S), M3S, "Lower release bound u_min").bounded(0.0, 1e5),
    var("release_max", vr::RELEASE_MAX, Parameter, Fixed, Start::Real(k::RELEASE_MAX_M3S), M3S, "Upper release bound u_max").bounded(0.0, 1e5),
    var("retrain_interval", vr::RETRAIN_INTERVAL, Parameter, Fixed, Start::Integer(defaults::RETRAIN_INTERVAL as i32), None, "Refit the forecaster every N new observations").bounded(1.0, 100000.0),
    var("seed", vr::SEED, Parameter, Fixed, Start::Integer(defaults::SEED as i32), None, "Seed of the scenario sampler (each step draws from seed and step index)").bounded(0.0, i32::MAX as f64),
    var("clip_scenarios", vr::CLIP_SCENARIOS, Parameter, Fixed, Start::Boolean(defaults::CLIP_SCENARIOS), None, "Clip forecasts and scenarios at 0 (an inflow cannot be negative)"),
    var("demand_source", vr::DEMAND_SOURCE, Parameter, Fixed, Start::Integer(defaults::DEMAND_SOURCE.code()), None, "0 the daily demand table, 1 the demand input").bounded(0.0, 1.0),
    var("start_date", vr::START_DATE, Parameter, Fixed, Start::String(k::PAPER_CASE_START), None, "Calendar time of FMI time 0 (ISO 8601)"),
    var("history_file", vr::HISTORY_FILE, Parameter, Fixed, Start::String(resource_files::HISTORY), None, "Training inflow history in resources/ (timestamp,value; daily values are held hourly)"),
    var("climatology_file", vr::CLIMATOLOGY_FILE, Parameter, Fixed, Start::String(resource_files::CLIMATOLOGY), None, "Daily climatology in resources/: 365 values, day 1 to 365"),
    var("demand_file", vr::DEMAND_FILE, Parameter, Fixed, Start::String(resource_files::DEMAND), None, "Daily demand table in resources/: 365 values, day 1 to 365"),
    var("solver", vr::SOLVER, Parameter, Fixed, Start::String(DEFAULT_SOLVER), None, "Solver backend: structured+clarabel (the structured IPM; Clarabel whenever it does not certify its plan), structured, or clarabel"),
    var("solver_tolerance", vr::SOLVER_TOLERANCE, Parameter, Fixed, Start::Real(SOLVER.tolerance), None, "Interior-point tolerance").bounded(1e-14, 0.1),
    var("solver_max_iterations", vr::SOLVER_MAX_ITERATIONS, Parameter, Fixed, Start::Integer(SOLVER.max_iterations as i32), None, "Interior-point iteration limit (1 forces the fallback)").bounded(1.0, 100000.0),
    var("step_time_limit", vr::STEP_TIME_LIMIT, Parameter, Fixed, Start::Real(SOLVER.time_limit_s), S, "Solver wall-time limit per step").bounded(1e-6, 1e9),
    var("scenario_model", vr::SCENARIO_MODEL, Parameter, Fixed, Start::String(defaults::SCENARIO_MODEL.name()), None, "Scenario model of strategies 0 and 2: prophet-daily-ar (Prophet on daily log means, AR errors, held hourly) or prophet-hourly (the paper's Prophet on the hourly series)"),
    var("dry_constraint", vr::DRY_CONSTRAINT, Parameter, Fixed, Start::String(DRY_CONSTRAINT_DEFAULT), None, "Storage above dry_level at every hour in every scenario: none (the paper's formulation), scenario (hard; an infeasible step solves the soft version and reports a degraded plan), soft-scenario (exact l1 penalty)"),
    var("flood_constraint", vr::FLOOD_CONSTRAINT, Parameter, Fixed, Start::Boolean(false), None, "Also storage below flood_level in every scenario, in the mode of dry_constraint (which must be on)"),
    var("test_scenarios", vr::TEST_SCENARIOS, Parameter, Fixed, Start::Integer(defaults::TEST_SCENARIOS as i32), None, "Fresh scenarios per step for the empirical check of the plan (scenario strategy; 0 switches it off)").bounded(0.0, 1000000.0),
    var("support_scenarios", vr::SUPPORT_SCENARIOS, Output, Discrete, Start::IntegerCalculated, None, "Support scenarios of the plan's level rows: distinct scenarios with the least (most) cumulative inflow at some hour; 0 when dry_constraint = none"),
    var("epsilon_posterior", vr::EPSILON_POSTERIOR, Output, Discrete, Start::RealCalculated, None, "A-posteriori violation level (wait-and-judge, Campi and Garatti 2018) of the plan at confidence 1 - beta; NaN when dry_constraint = none, and with weighted scenarios (strategy 4: the theorem needs equally likely i.i.d. scenarios)"),
    var("constraint_excess", vr::CONSTRAINT_EXCESS, Output, Discrete, Start::RealCalculated, M, "Largest excess of the plan over the level rows in the planned scenarios, as a level (0 when every scenario stays inside)"),
    var("test_violation_frequency", vr::TEST_VIOLATION_FREQUENCY, Output, Discrete, Start::RealCalculated, None, "Fraction of the test_scenarios fresh scenarios in which the plan takes the lake below dry_level (or above flood_level with flood_constraint) within the horizon; NaN without the check"),
    var("test_violation_upper", vr::TEST_VIOLATION_UPPER, Output, Discrete, Start::RealCalculated, None, "One-sided Clopper-Pearson upper bound of that frequency at confidence 1 - beta; NaN without the check"),
    var("test_time", vr::TEST_TIME, Output, Discrete, Start::RealCalculated, S, "Time of the empirical check of the last step"),
    var("external_min_level", vr::EXTERNAL_MIN_LEVEL, Output, Discrete, Start::RealCalculated, M, "Lowest level over the horizon under the plan with the inflow on forecast[1..H] (the true future when the master feeds it: the plan's realized check)"),
    var("members", vr::MEMBERS, Parameter, Fixed, Start::Integer(defaults::ENSEMBLE_MEMBERS as i32), None, "Members M of the external ensemble used (strategy 4): ensemble[1..M,1..H] with ensemble_weights[1..M]").bounded(1.0, ENSEMBLE_MEMBERS_MAX as f64).structural(),
    var("ensemble_augment", vr::ENSEMBLE_AUGMENT, Parameter, Fixed, Start::Integer(0), None, "Own scenarios added to the ensemble members (strategy 4): the members share M/(M+A) of the weight, each own scenario has 1/(M+A)").bounded(0.0, ENSEMBLE_AUGMENT_MAX as f64),
    var("violation_weight", vr::VIOLATION_WEIGHT, Output, Discrete, Start::RealCalculated, None, "Weighted share of the planned scenarios (their weights, 1/K each without) that the plan takes below dry_level (or above flood_level with flood_constraint): the a-posteriori check that stands in for epsilon_posterior with weights; NaN when dry_constraint = none"),
];

/// The `dry_constraint` start value: the paper's formulation.
pub(super) const DRY_CONSTRAINT_DEFAULT: &str = DryConstraint::None.as_str();

/// The variable table: the fixed variables, then `forecast[1]` … `forecast[HORIZON_MAX]`,
/// `ensemble[1,1]` … `ensemble[ENSEMBLE_MEMBERS_MAX,HORIZON_MAX]` (member by member) and
/// `ensemble_weights[1]` … `ensemble_weights[ENSEMBLE_MEMBERS_MAX]`.
pub(super) fn variable_table() -> &'static [Variable] {
    static TABLE: std::sync::OnceLock<Vec<Variable>> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| {
        let mut table = FIXED_VARIABLES.to_vec();
        for i in 0..HORIZON_MAX {
            // The names live as long as the process, as the table does.
            let name: &'static str = Box::leak(format!("forecast[{}]", i + 1).into_boxed_str());
            table.push(var(
                name,
                vr::FORECAST_1 + i as u32,
                Input,
                Continuous,
                Start::Real(0.0),
                M3S,
                "External inflow forecast for hour i of the horizon (strategy 3; the oracle when it is the true future)",
            ));
        }
        for m in 0..ENSEMBLE_MEMBERS_MAX {
            for h in 0..HORIZON_MAX {
                let name: &'static str =
                    Box::leak(format!("ensemble[{},{}]", m + 1, h + 1).into_boxed_str());
                table.push(
                    var(
                        name,
                        vr::ENSEMBLE_1 + (m * HORIZON_MAX + h) as u32,
                        Input,
                        Continuous,
                        Start::Real(0.0),
                        M3S,
                        "Member m of the external ensemble inflow forecast, hour h of the horizon (strategy 4)",
                    )
                    .bounded(0.0, ENSEMBLE_INFLOW_MAX_M3S),
                );
            }
        }
        for m in 0..ENSEMBLE_MEMBERS_MAX {
            let name: &'static str =
                Box::leak(format!("ensemble_weights[{}]", m + 1).into_boxed_str());
            table.push(
                var(
                    name,
                    vr::ENSEMBLE_WEIGHTS_1 + m as u32,
                    Input,
                    Continuous,
                    Start::Real(1.0),
                    None,
                    "Weight of ensemble member m (strategy 4): relative, normalised over members 1..M; 0 leaves the member out",
                )
                .bounded(0.0, ENSEMBLE_WEIGHT_MAX),
            );
        }
        table
    })
}
