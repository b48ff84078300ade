//! The ScenarioMPC FMU: the paper's controller (Algorithm 1,
//! [`crate::controller::Controller`]) as a co-simulation slave. This file maps the FMU's
//! variables to the controller and does nothing else.
//!
//! Each `fmi2DoStep(t, h)` is one [`Controller::advance`]: h must be a whole multiple n of the
//! control step Δt, and the controller takes n control periods at t, t + Δt, … with the inputs
//! held. With h = Δt: the `inflow` input (the mean over [t − h, t)) goes into the history, the
//! horizon's inflow comes from the `strategy`, the problem is solved from the measured `level`,
//! and `release_decision` is the plan's first move, to apply over [t, t + h). The master
//! therefore steps the controller before the plant in each communication step
//! (python/lario_cosim/closed_loop.py). A failed solve gives the documented fallback plan, a
//! log line and fmi2Warning; the loop goes on.
//!
//! In Initialization Mode the outputs follow the parameters and inputs set there
//! ([`Controller::first_plan`]), so `release_decision` holds the first plan when the
//! instance leaves it: an engine that steps every unit at once and exchanges values afterwards
//! gives the plant that plan over the first period instead of a start value.

use serde::{Deserialize, Serialize};

use super::resource_files;
use crate::constants as k;
use crate::controller::{
    defaults, Controller, ControllerConfig, ControllerData, ControllerError, DayOfYearTable,
    DemandSource, EnsembleInput, ScenarioCount, ScenarioModel, StepInput, StepReport, Strategy,
    ENSEMBLE_AUGMENT_MAX, ENSEMBLE_INFLOW_MAX_M3S, ENSEMBLE_MEMBERS_MAX, ENSEMBLE_WEIGHT_MAX,
    SCENARIO_COUNT_MAX,
};
use crate::data::parse_day_of_year_table;
use crate::fmi2::model::{
    var, Causality::*, Dependencies, FmuModel, Log, ModelInfo, Resources, Start, StepOutcome,
    Variability::*, Variable,
};
use crate::forecast::csv::parse_history_csv;
use crate::forecast::{ForecastError, History};
use crate::mpc::{
    CostForm, DryConstraint, LakeGeometry, PlanStatus, ProblemConfig, ScenarioBound,
    SolverSettings, DEFAULT_SOLVER,
};
use crate::time::{epoch_seconds, parse_timestamp};

pub use crate::controller::HORIZON_MAX;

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
const ENSEMBLE_VALUES: usize = ENSEMBLE_MEMBERS_MAX * HORIZON_MAX;

const M3S: Option<&str> = Some("m3/s");
const M: Option<&str> = Some("m");
const S: Option<&str> = Some("s");
const SOLVER: SolverSettings = SolverSettings::DEFAULT;

#[rustfmt::skip]
static FIXED_VARIABLES: [Variable; 57] = [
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
const DRY_CONSTRAINT_DEFAULT: &str = DryConstraint::None.as_str();

/// The variable table: the fixed variables, then `forecast[1]` … `forecast[HORIZON_MAX]`,
/// `ensemble[1,1]` … `ensemble[ENSEMBLE_MEMBERS_MAX,HORIZON_MAX]` (member by member) and
/// `ensemble_weights[1]` … `ensemble_weights[ENSEMBLE_MEMBERS_MAX]`.
fn variable_table() -> &'static [Variable] {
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

/// The parameters as the importer set them (checked when leaving initialization mode).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Parameters {
    strategy: i32,
    horizon: i32,
    scenario_count: i32,
    epsilon: f64,
    beta: f64,
    scenario_bound: i32,
    storage_weight: f64,
    demand_weight: f64,
    cost_form: i32,
    dry_level_m: f64,
    flood_level_m: f64,
    area_m2: f64,
    h0_m: f64,
    release_min_m3s: f64,
    release_max_m3s: f64,
    retrain_interval: i32,
    seed: i32,
    scenario_model: String,
    clip_scenarios: bool,
    demand_source: i32,
    start_date: String,
    history_file: String,
    climatology_file: String,
    demand_file: String,
    solver: String,
    solver_tolerance: f64,
    solver_max_iterations: i32,
    step_time_limit_s: f64,
    dry_constraint: String,
    flood_constraint: bool,
    test_scenarios: i32,
    #[serde(default = "default_members")]
    members: i32,
    #[serde(default)]
    ensemble_augment: i32,
}

fn default_members() -> i32 {
    defaults::ENSEMBLE_MEMBERS as i32
}

impl Default for Parameters {
    /// The start values of the variable table.
    fn default() -> Self {
        Parameters {
            strategy: defaults::STRATEGY.code(),
            horizon: k::HORIZON_STEPS as i32,
            scenario_count: k::SCENARIO_COUNT as i32,
            epsilon: k::SCENARIO_EPSILON,
            beta: k::SCENARIO_BETA,
            scenario_bound: defaults::SCENARIO_BOUND.code(),
            storage_weight: k::STORAGE_WEIGHT_C,
            demand_weight: k::DEMAND_WEIGHT_LAMBDA,
            cost_form: defaults::COST_FORM.code(),
            dry_level_m: k::DRY_LEVEL_M,
            flood_level_m: k::FLOOD_LEVEL_M,
            area_m2: k::LAKE_AREA_M2,
            h0_m: k::LAKE_H0_M,
            release_min_m3s: k::RELEASE_MIN_M3S,
            release_max_m3s: k::RELEASE_MAX_M3S,
            retrain_interval: defaults::RETRAIN_INTERVAL as i32,
            seed: defaults::SEED as i32,
            scenario_model: defaults::SCENARIO_MODEL.name().into(),
            clip_scenarios: defaults::CLIP_SCENARIOS,
            demand_source: defaults::DEMAND_SOURCE.code(),
            start_date: k::PAPER_CASE_START.into(),
            history_file: resource_files::HISTORY.into(),
            climatology_file: resource_files::CLIMATOLOGY.into(),
            demand_file: resource_files::DEMAND.into(),
            solver: DEFAULT_SOLVER.into(),
            solver_tolerance: SOLVER.tolerance,
            solver_max_iterations: SOLVER.max_iterations as i32,
            step_time_limit_s: SOLVER.time_limit_s,
            dry_constraint: DRY_CONSTRAINT_DEFAULT.into(),
            flood_constraint: false,
            test_scenarios: defaults::TEST_SCENARIOS as i32,
            members: default_members(),
            ensemble_augment: 0,
        }
    }
}

/// `Ok` if `condition`, else the error naming the parameter, its value and the rule.
fn check(
    condition: bool,
    name: &str,
    value: impl std::fmt::Display,
    rule: &str,
) -> Result<(), ControllerError> {
    crate::controller::config::check(condition, name, value, rule)
}

impl Parameters {
    /// The controller's configuration: the FMU's codes turned into types, levels into
    /// storages; then [`ControllerConfig::validate`].
    fn to_config(&self) -> Result<ControllerConfig, ControllerError> {
        let strategy = Strategy::from_code(self.strategy);
        check(
            strategy.is_some(),
            "strategy",
            self.strategy,
            "0 scenario, 1 deterministic-climatology, 2 deterministic-forecast, 3 external, 4 ensemble",
        )?;
        check(
            (1..=ENSEMBLE_MEMBERS_MAX as i32).contains(&self.members),
            "members",
            self.members,
            &format!("1 to {ENSEMBLE_MEMBERS_MAX}"),
        )?;
        check(
            (0..=ENSEMBLE_AUGMENT_MAX as i32).contains(&self.ensemble_augment),
            "ensemble_augment",
            self.ensemble_augment,
            &format!("0 to {ENSEMBLE_AUGMENT_MAX}"),
        )?;
        check(
            self.horizon >= 1,
            "horizon",
            self.horizon,
            &format!("1 to {HORIZON_MAX}"),
        )?;
        check(
            self.scenario_count >= 0,
            "scenario_count",
            self.scenario_count,
            ">= 0 (0 derives K from epsilon and beta)",
        )?;
        check(
            self.epsilon > 0.0 && self.epsilon < 1.0,
            "epsilon",
            self.epsilon,
            "in (0, 1)",
        )?;
        check(
            self.beta > 0.0 && self.beta < 1.0,
            "beta",
            self.beta,
            "in (0, 1)",
        )?;
        let bound = ScenarioBound::from_code(self.scenario_bound);
        check(
            bound.is_some(),
            "scenario_bound",
            self.scenario_bound,
            "0 or 1",
        )?;
        let cost = CostForm::from_code(self.cost_form);
        check(
            cost.is_some(),
            "cost_form",
            self.cost_form,
            "0 norm or 1 quadratic",
        )?;
        check(self.area_m2 > 0.0, "area", self.area_m2, "> 0")?;
        check(
            self.dry_level_m < self.flood_level_m,
            "dry_level",
            self.dry_level_m,
            "below flood_level",
        )?;
        check(
            self.dry_level_m >= self.h0_m,
            "dry_level",
            self.dry_level_m,
            "at or above h0",
        )?;
        check(
            self.retrain_interval >= 1,
            "retrain_interval",
            self.retrain_interval,
            ">= 1",
        )?;
        check(self.seed >= 0, "seed", self.seed, ">= 0")?;
        let demand_source = DemandSource::from_code(self.demand_source);
        check(
            demand_source.is_some(),
            "demand_source",
            self.demand_source,
            "0 table or 1 input",
        )?;
        check(
            self.solver_max_iterations >= 1,
            "solver_max_iterations",
            self.solver_max_iterations,
            ">= 1",
        )?;
        let scenario_model = ScenarioModel::from_name(&self.scenario_model)
            .map_err(|e| ControllerError::Setup(format!("parameter scenario_model: {e}")))?;
        let dry_constraint = DryConstraint::from_name(&self.dry_constraint);
        check(
            dry_constraint.is_some(),
            "dry_constraint",
            &self.dry_constraint,
            "none, scenario or soft-scenario",
        )?;
        check(
            self.test_scenarios >= 0,
            "test_scenarios",
            self.test_scenarios,
            ">= 0 (0 switches the check off)",
        )?;
        let start = parse_timestamp(&self.start_date)
            .map_err(|e| ControllerError::Setup(format!("parameter start_date: {e}")))?;
        let (Some(strategy), Some(bound), Some(cost), Some(demand_source), Some(dry_constraint)) =
            (strategy, bound, cost, demand_source, dry_constraint)
        else {
            return Err(ControllerError::Setup("unreachable: codes checked".into()));
        };
        let lake = LakeGeometry {
            area_m2: self.area_m2,
            h0_m: self.h0_m,
        };
        let config = ControllerConfig {
            strategy,
            horizon_steps: self.horizon as usize,
            scenario_count: if self.scenario_count > 0 {
                ScenarioCount::Fixed(self.scenario_count as usize)
            } else {
                ScenarioCount::FromGuarantee {
                    epsilon: self.epsilon,
                    beta: self.beta,
                    bound,
                }
            },
            seed: self.seed as u64,
            problem: ProblemConfig {
                dt_s: k::CONTROL_STEP_S,
                release_min_m3s: self.release_min_m3s,
                release_max_m3s: self.release_max_m3s,
                storage_min_m3: lake.storage_m3(self.dry_level_m),
                storage_max_m3: lake.storage_m3(self.flood_level_m),
                c: self.storage_weight,
                lambda: self.demand_weight,
                cost,
                dry_constraint,
                flood_constraint: self.flood_constraint,
            },
            lake,
            scenario_model,
            retrain_interval: self.retrain_interval as usize,
            clip_scenarios: self.clip_scenarios,
            demand_source,
            start_epoch_s: epoch_seconds(start),
            solver: self.solver.clone(),
            solver_settings: SolverSettings {
                tolerance: self.solver_tolerance,
                max_iterations: self.solver_max_iterations as u32,
                time_limit_s: self.step_time_limit_s,
                ..SolverSettings::DEFAULT
            },
            test_scenarios: self.test_scenarios as usize,
            beta: self.beta,
            ensemble_members: self.members as usize,
            ensemble_augment: self.ensemble_augment as usize,
        };
        config.validate()?;
        Ok(config)
    }
}

/// The outputs of the last step (or of initialization).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
struct Outputs {
    release_decision_m3s: f64,
    solve_time_s: f64,
    refit_time_s: f64,
    sample_time_s: f64,
    inflow_next_mean_m3s: f64,
    inflow_next_p10_m3s: f64,
    inflow_next_p90_m3s: f64,
    predicted_min_level_m: f64,
    demand_now_m3s: f64,
    plan_objective: f64,
    solver_iterations: i32,
    plan_status: i32,
    scenarios_used: i32,
    support_scenarios: i32,
    epsilon_posterior: f64,
    constraint_excess_m: f64,
    test_violation_frequency: f64,
    test_violation_upper: f64,
    test_time_s: f64,
    external_min_level_m: f64,
    #[serde(default)]
    violation_weight: f64,
}

impl Outputs {
    fn record(&mut self, report: &StepReport, area_m2: f64) {
        let plan = &report.plan;
        let a = &report.assessment;
        *self = Outputs {
            release_decision_m3s: report.release_decision_m3s,
            solve_time_s: plan.solve_time_s,
            refit_time_s: report.refit_time_s,
            sample_time_s: report.sample_time_s,
            inflow_next_mean_m3s: report.next_inflow.mean_m3s,
            inflow_next_p10_m3s: report.next_inflow.p10_m3s,
            inflow_next_p90_m3s: report.next_inflow.p90_m3s,
            predicted_min_level_m: report.predicted_min_level_m,
            demand_now_m3s: report.demand_now_m3s,
            plan_objective: plan.objective,
            solver_iterations: plan.iterations as i32,
            plan_status: match plan.status {
                PlanStatus::Optimal => 0,
                PlanStatus::Degraded => 1,
                PlanStatus::Fallback => 2,
            },
            scenarios_used: report.scenarios_used as i32,
            support_scenarios: a.chance.support_scenarios as i32,
            epsilon_posterior: a.chance.epsilon_posterior,
            constraint_excess_m: a.chance.excess_m3 / area_m2,
            test_violation_frequency: a.test.map_or(f64::NAN, |t| t.frequency),
            test_violation_upper: a.test.map_or(f64::NAN, |t| t.upper_bound),
            test_time_s: a.test_time_s,
            external_min_level_m: a.external_min_level_m,
            violation_weight: a.chance.violation_weight,
        };
    }
}

/// The inputs a first plan was made from, compared bit for bit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct PlannedInputs {
    level_m: f64,
    inflow_m3s: f64,
    demand_m3s: f64,
    forecast_m3s: Vec<f64>,
    ensemble_m3s: Vec<f64>,
    ensemble_weights: Vec<f64>,
}

/// The ScenarioMPC FMU: its parameters and inputs as set, its outputs, and the controller
/// built in initialization mode.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ScenarioMpc {
    p: Parameters,
    level_m: f64,
    inflow_m3s: f64,
    demand_m3s: f64,
    forecast_m3s: Vec<f64>,
    /// `ensemble[m,h]`, member after member, [`HORIZON_MAX`] values each.
    #[serde(default = "default_ensemble")]
    ensemble_m3s: Vec<f64>,
    /// `ensemble_weights[m]`.
    #[serde(default = "default_ensemble_weights")]
    ensemble_weights: Vec<f64>,
    out: Outputs,
    controller: Option<Controller>,
    /// The parameters `controller` was built from, so initialization rebuilds it only when
    /// they change.
    built_for: Option<Parameters>,
    /// The inputs the outputs' first plan was made from.
    planned_for: Option<PlannedInputs>,
}

/// The first `members` members of the ensemble inputs and their weights (the controller
/// checks them when the strategy uses them).
fn ensemble_input<'a>(
    members: i32,
    inflow_m3s: &'a [f64],
    weights: &'a [f64],
) -> EnsembleInput<'a> {
    let members = (members.max(0) as usize).min(ENSEMBLE_MEMBERS_MAX);
    EnsembleInput {
        inflow_m3s: &inflow_m3s[..(members * HORIZON_MAX).min(inflow_m3s.len())],
        stride: HORIZON_MAX,
        weights: &weights[..members.min(weights.len())],
    }
}

fn default_ensemble() -> Vec<f64> {
    vec![0.0; ENSEMBLE_VALUES]
}

fn default_ensemble_weights() -> Vec<f64> {
    vec![1.0; ENSEMBLE_MEMBERS_MAX]
}

impl ScenarioMpc {
    fn planned_inputs(&self) -> PlannedInputs {
        PlannedInputs {
            level_m: self.level_m,
            inflow_m3s: self.inflow_m3s,
            demand_m3s: self.demand_m3s,
            forecast_m3s: self.forecast_m3s.clone(),
            ensemble_m3s: self.ensemble_m3s.clone(),
            ensemble_weights: self.ensemble_weights.clone(),
        }
    }

    /// Whether the ensemble inputs have their sizes (a restored state may not).
    fn check_ensemble_sizes(&self) -> Result<(), String> {
        if self.ensemble_m3s.len() != ENSEMBLE_VALUES
            || self.ensemble_weights.len() != ENSEMBLE_MEMBERS_MAX
        {
            return Err(format!(
                "the ensemble inputs are {} values and {} weights, {ENSEMBLE_VALUES} and \
                 {ENSEMBLE_MEMBERS_MAX} expected (a corrupt FMU state)",
                self.ensemble_m3s.len(),
                self.ensemble_weights.len()
            ));
        }
        Ok(())
    }

    /// The controller from the parameters and the resources (the forecaster fitted).
    fn build_controller(&mut self, resources: &Resources, log: &mut dyn Log) -> Result<(), String> {
        self.controller = None;
        self.built_for = None;
        self.planned_for = None;
        let config = self.p.to_config().map_err(|e| e.to_string())?;
        if self.forecast_m3s.len() != HORIZON_MAX {
            return Err(format!(
                "the forecast inputs are {} values, {HORIZON_MAX} expected (a corrupt FMU state)",
                self.forecast_m3s.len()
            ));
        }
        self.check_ensemble_sizes()?;
        let demand = Self::read_table(
            resources,
            "demand_file",
            &self.p.demand_file,
            "demand table",
        )?;
        let climatology = Self::read_table(
            resources,
            "climatology_file",
            &self.p.climatology_file,
            "climatology",
        )?;
        // Resolved whatever the strategy, so that a name outside resources/ is refused even
        // where the file would not be read.
        let history_path = resources.file("history_file", &self.p.history_file)?;
        let history = if config.uses_forecaster() {
            Some(Self::read_history(resources, &self.p.history_file)?)
        } else {
            None
        };
        let data = ControllerData {
            climatology,
            demand,
            history,
        };
        let (controller, start) = Controller::new(config, data).map_err(|e| match e {
            ControllerError::History(why) => format!("history {}: {why}", history_path.display()),
            other => other.to_string(),
        })?;
        if let Some(model) = controller.inflow_model() {
            self.out.refit_time_s = start.fit_time_s;
            log.event(&format!(
                "fitted the {} scenario model on {} in {:.3} s",
                model.model(),
                model.rows_description(),
                start.fit_time_s
            ));
        }
        self.controller = Some(controller);
        self.built_for = Some(self.p.clone());
        Ok(())
    }

    fn read_table(
        resources: &Resources,
        parameter: &str,
        file: &str,
        what: &str,
    ) -> Result<DayOfYearTable, String> {
        let (path, text) = resources.read_text(parameter, file)?;
        let values = parse_day_of_year_table(&text, &path)
            .map_err(|e| format!("parameter {parameter} ({what}): {e}"))?;
        DayOfYearTable::new(what, values).map_err(|e| e.to_string())
    }

    /// The training history named by `history_file`. A malformed line is reported by file and
    /// line with what was expected: the parser's own message quotes the line, and the file
    /// may be anything a careless parameter named.
    fn read_history(resources: &Resources, file: &str) -> Result<History, String> {
        let (path, text) = resources.read_text("history_file", file)?;
        parse_history_csv(&text, &path).map_err(|e| match e {
            ForecastError::CsvLine { path, line, .. } => format!(
                "parameter history_file: {}, line {line}: expected `timestamp,value` (an \
                 ISO-8601 timestamp and a number, rows sorted by time, no duplicates)",
                path.display()
            ),
            other => format!("parameter history_file: {other}"),
        })
    }
}

impl FmuModel for ScenarioMpc {
    const INFO: ModelInfo = ModelInfo {
        model_identifier: "ScenarioMPC",
        description: "Scenario-based MPC of a reservoir (Cestari, Castelletti and Formentin), Lake Como defaults",
        default_step_s: k::CONTROL_STEP_S,
        default_stop_s: k::CONTROL_STEP_S * k::PAPER_CASE_HOURS as f64,
        // Any whole multiple of the control step, from one doStep to the next.
        variable_step: true,
    };

    fn variables() -> &'static [Variable] {
        variable_table()
    }

    /// No output changes at a communication point without a doStep (the plan is made inside
    /// it), so none has direct feedthrough. In Initialization Mode every output comes from the
    /// first plan, which reads every input and parameter, apart from K, which only the
    /// strategy and the scenario-count settings decide.
    fn dependencies() -> Vec<Dependencies> {
        let knowns: Vec<&'static str> = variable_table()
            .iter()
            .filter(|v| matches!(v.causality, Input | Parameter))
            .map(|v| v.name)
            .collect();
        variable_table()
            .iter()
            .filter(|v| v.causality == Output)
            .map(|v| Dependencies {
                output: v.name,
                feedthrough: Vec::new(),
                initial: if v.name == "scenarios_used" {
                    vec![
                        "strategy",
                        "horizon",
                        "scenario_count",
                        "epsilon",
                        "beta",
                        "scenario_bound",
                        "members",
                        "ensemble_augment",
                    ]
                } else {
                    knowns.clone()
                },
            })
            .collect()
    }

    fn instantiate(_resources: &Resources) -> Result<Self, String> {
        Ok(ScenarioMpc {
            p: Parameters::default(),
            level_m: k::LEVEL_2000_01_01_M,
            inflow_m3s: 0.0,
            demand_m3s: 0.0,
            forecast_m3s: vec![0.0; HORIZON_MAX],
            ensemble_m3s: default_ensemble(),
            ensemble_weights: default_ensemble_weights(),
            out: Outputs {
                predicted_min_level_m: k::LEVEL_2000_01_01_M,
                epsilon_posterior: f64::NAN,
                test_violation_frequency: f64::NAN,
                test_violation_upper: f64::NAN,
                external_min_level_m: f64::NAN,
                violation_weight: f64::NAN,
                ..Outputs::default()
            },
            controller: None,
            built_for: None,
            planned_for: None,
        })
    }

    fn get_real(&self, vr: u32) -> f64 {
        let (p, o) = (&self.p, &self.out);
        match vr {
            vr::LEVEL => self.level_m,
            vr::INFLOW => self.inflow_m3s,
            vr::DEMAND => self.demand_m3s,
            vr::RELEASE_DECISION => o.release_decision_m3s,
            vr::SOLVE_TIME => o.solve_time_s,
            vr::REFIT_TIME => o.refit_time_s,
            vr::SAMPLE_TIME => o.sample_time_s,
            vr::INFLOW_NEXT_MEAN => o.inflow_next_mean_m3s,
            vr::INFLOW_NEXT_P10 => o.inflow_next_p10_m3s,
            vr::INFLOW_NEXT_P90 => o.inflow_next_p90_m3s,
            vr::PREDICTED_MIN_LEVEL => o.predicted_min_level_m,
            vr::DEMAND_NOW => o.demand_now_m3s,
            vr::PLAN_OBJECTIVE => o.plan_objective,
            vr::EPSILON_POSTERIOR => o.epsilon_posterior,
            vr::CONSTRAINT_EXCESS => o.constraint_excess_m,
            vr::TEST_VIOLATION_FREQUENCY => o.test_violation_frequency,
            vr::TEST_VIOLATION_UPPER => o.test_violation_upper,
            vr::TEST_TIME => o.test_time_s,
            vr::EXTERNAL_MIN_LEVEL => o.external_min_level_m,
            vr::VIOLATION_WEIGHT => o.violation_weight,
            vr::EPSILON => p.epsilon,
            vr::BETA => p.beta,
            vr::STORAGE_WEIGHT => p.storage_weight,
            vr::DEMAND_WEIGHT => p.demand_weight,
            vr::DRY_LEVEL => p.dry_level_m,
            vr::FLOOD_LEVEL => p.flood_level_m,
            vr::AREA => p.area_m2,
            vr::H0 => p.h0_m,
            vr::RELEASE_MIN => p.release_min_m3s,
            vr::RELEASE_MAX => p.release_max_m3s,
            vr::SOLVER_TOLERANCE => p.solver_tolerance,
            vr::STEP_TIME_LIMIT => p.step_time_limit_s,
            // `get`: a state restored from bytes before initialization may hold fewer values
            // (initialization refuses it); reading one is NaN, not a panic.
            r if (vr::FORECAST_1..vr::FORECAST_1 + HORIZON_MAX as u32).contains(&r) => self
                .forecast_m3s
                .get((r - vr::FORECAST_1) as usize)
                .copied()
                .unwrap_or(f64::NAN),
            r if (vr::ENSEMBLE_1..vr::ENSEMBLE_1 + ENSEMBLE_VALUES as u32).contains(&r) => self
                .ensemble_m3s
                .get((r - vr::ENSEMBLE_1) as usize)
                .copied()
                .unwrap_or(f64::NAN),
            r if (vr::ENSEMBLE_WEIGHTS_1..vr::ENSEMBLE_WEIGHTS_1 + ENSEMBLE_MEMBERS_MAX as u32)
                .contains(&r) =>
            {
                self.ensemble_weights
                    .get((r - vr::ENSEMBLE_WEIGHTS_1) as usize)
                    .copied()
                    .unwrap_or(f64::NAN)
            }
            _ => f64::NAN,
        }
    }

    fn set_real(&mut self, vr: u32, value: f64) {
        let p = &mut self.p;
        let slot = match vr {
            vr::LEVEL => &mut self.level_m,
            vr::INFLOW => &mut self.inflow_m3s,
            vr::DEMAND => &mut self.demand_m3s,
            vr::EPSILON => &mut p.epsilon,
            vr::BETA => &mut p.beta,
            vr::STORAGE_WEIGHT => &mut p.storage_weight,
            vr::DEMAND_WEIGHT => &mut p.demand_weight,
            vr::DRY_LEVEL => &mut p.dry_level_m,
            vr::FLOOD_LEVEL => &mut p.flood_level_m,
            vr::AREA => &mut p.area_m2,
            vr::H0 => &mut p.h0_m,
            vr::RELEASE_MIN => &mut p.release_min_m3s,
            vr::RELEASE_MAX => &mut p.release_max_m3s,
            vr::SOLVER_TOLERANCE => &mut p.solver_tolerance,
            vr::STEP_TIME_LIMIT => &mut p.step_time_limit_s,
            r if (vr::FORECAST_1..vr::FORECAST_1 + HORIZON_MAX as u32).contains(&r) => {
                match self.forecast_m3s.get_mut((r - vr::FORECAST_1) as usize) {
                    Some(slot) => slot,
                    None => return,
                }
            }
            r if (vr::ENSEMBLE_1..vr::ENSEMBLE_1 + ENSEMBLE_VALUES as u32).contains(&r) => {
                match self.ensemble_m3s.get_mut((r - vr::ENSEMBLE_1) as usize) {
                    Some(slot) => slot,
                    None => return,
                }
            }
            r if (vr::ENSEMBLE_WEIGHTS_1..vr::ENSEMBLE_WEIGHTS_1 + ENSEMBLE_MEMBERS_MAX as u32)
                .contains(&r) =>
            {
                match self
                    .ensemble_weights
                    .get_mut((r - vr::ENSEMBLE_WEIGHTS_1) as usize)
                {
                    Some(slot) => slot,
                    None => return,
                }
            }
            _ => return,
        };
        *slot = value;
    }

    fn get_integer(&self, vr: u32) -> i32 {
        let (p, o) = (&self.p, &self.out);
        match vr {
            vr::STRATEGY => p.strategy,
            vr::HORIZON => p.horizon,
            vr::SCENARIO_COUNT => p.scenario_count,
            vr::SEED => p.seed,
            vr::RETRAIN_INTERVAL => p.retrain_interval,
            vr::SCENARIO_BOUND => p.scenario_bound,
            vr::COST_FORM => p.cost_form,
            vr::DEMAND_SOURCE => p.demand_source,
            vr::SOLVER_MAX_ITERATIONS => p.solver_max_iterations,
            vr::SOLVER_ITERATIONS => o.solver_iterations,
            vr::PLAN_STATUS => o.plan_status,
            vr::SCENARIOS_USED => o.scenarios_used,
            vr::TEST_SCENARIOS => p.test_scenarios,
            vr::SUPPORT_SCENARIOS => o.support_scenarios,
            vr::MEMBERS => p.members,
            vr::ENSEMBLE_AUGMENT => p.ensemble_augment,
            _ => 0,
        }
    }

    fn set_integer(&mut self, vr: u32, value: i32) {
        let p = &mut self.p;
        let slot = match vr {
            vr::STRATEGY => &mut p.strategy,
            vr::HORIZON => &mut p.horizon,
            vr::SCENARIO_COUNT => &mut p.scenario_count,
            vr::SEED => &mut p.seed,
            vr::RETRAIN_INTERVAL => &mut p.retrain_interval,
            vr::SCENARIO_BOUND => &mut p.scenario_bound,
            vr::COST_FORM => &mut p.cost_form,
            vr::DEMAND_SOURCE => &mut p.demand_source,
            vr::SOLVER_MAX_ITERATIONS => &mut p.solver_max_iterations,
            vr::TEST_SCENARIOS => &mut p.test_scenarios,
            vr::MEMBERS => &mut p.members,
            vr::ENSEMBLE_AUGMENT => &mut p.ensemble_augment,
            _ => return,
        };
        *slot = value;
    }

    fn get_boolean(&self, vr: u32) -> bool {
        match vr {
            vr::CLIP_SCENARIOS => self.p.clip_scenarios,
            vr::FLOOD_CONSTRAINT => self.p.flood_constraint,
            _ => false,
        }
    }

    fn set_boolean(&mut self, vr: u32, value: bool) {
        match vr {
            vr::CLIP_SCENARIOS => self.p.clip_scenarios = value,
            vr::FLOOD_CONSTRAINT => self.p.flood_constraint = value,
            _ => {}
        }
    }

    fn get_string(&self, vr: u32) -> String {
        let p = &self.p;
        match vr {
            vr::START_DATE => p.start_date.clone(),
            vr::HISTORY_FILE => p.history_file.clone(),
            vr::CLIMATOLOGY_FILE => p.climatology_file.clone(),
            vr::DEMAND_FILE => p.demand_file.clone(),
            vr::SOLVER => p.solver.clone(),
            vr::SCENARIO_MODEL => p.scenario_model.clone(),
            vr::DRY_CONSTRAINT => p.dry_constraint.clone(),
            _ => String::new(),
        }
    }

    fn set_string(&mut self, vr: u32, value: &str) {
        let p = &mut self.p;
        let slot = match vr {
            vr::START_DATE => &mut p.start_date,
            vr::HISTORY_FILE => &mut p.history_file,
            vr::CLIMATOLOGY_FILE => &mut p.climatology_file,
            vr::DEMAND_FILE => &mut p.demand_file,
            vr::SOLVER => &mut p.solver,
            vr::SCENARIO_MODEL => &mut p.scenario_model,
            vr::DRY_CONSTRAINT => &mut p.dry_constraint,
            _ => return,
        };
        *slot = value.to_string();
    }

    /// The controller (rebuilt when a parameter changed) and its first plan (made again when
    /// an input changed), recorded as the outputs.
    fn initial_outputs(
        &mut self,
        start_time_s: f64,
        resources: &Resources,
        log: &mut dyn Log,
    ) -> Result<(), String> {
        if self.controller.is_none() || self.built_for.as_ref() != Some(&self.p) {
            self.build_controller(resources, log)?;
        }
        let inputs = self.planned_inputs();
        if self.planned_for.as_ref() == Some(&inputs) {
            return Ok(());
        }
        let controller = self
            .controller
            .as_ref()
            .ok_or("the controller is not initialized")?;
        let report = controller
            .first_plan(&StepInput {
                time_s: start_time_s,
                step_s: controller.control_step_s(),
                level_m: self.level_m,
                inflow_m3s: self.inflow_m3s,
                demand_m3s: self.demand_m3s,
                forecast_m3s: Some(&self.forecast_m3s),
                ensemble: Some(ensemble_input(
                    self.p.members,
                    &self.ensemble_m3s,
                    &self.ensemble_weights,
                )),
            })
            .map_err(|e| format!("the first plan: {e}"))?;
        if report.plan.status != PlanStatus::Optimal {
            log.warning(&format!(
                "the first plan is {:?} ({})",
                report.plan.status,
                report.plan.fallback_reason.clone().unwrap_or_default()
            ));
        }
        self.out.record(&report, controller.config().lake.area_m2);
        self.planned_for = Some(inputs);
        Ok(())
    }

    fn do_step(
        &mut self,
        time_s: f64,
        step_s: f64,
        log: &mut dyn Log,
    ) -> Result<StepOutcome, String> {
        let controller = self
            .controller
            .as_mut()
            .ok_or("the controller is not initialized")?;
        let report = controller
            .advance(&StepInput {
                time_s,
                step_s,
                level_m: self.level_m,
                inflow_m3s: self.inflow_m3s,
                demand_m3s: self.demand_m3s,
                forecast_m3s: Some(&self.forecast_m3s),
                ensemble: Some(ensemble_input(
                    self.p.members,
                    &self.ensemble_m3s,
                    &self.ensemble_weights,
                )),
            })
            .map_err(|e| e.to_string())?;
        let day = controller.date_at(time_s);
        self.out.record(&report, controller.config().lake.area_m2);
        let plan = report.plan;
        let reason = plan.fallback_reason.unwrap_or_default();
        Ok(match plan.status {
            PlanStatus::Optimal => StepOutcome::Ok,
            PlanStatus::Degraded => {
                log.warning(&format!(
                    "t = {time_s} s ({day}): degraded plan from {}: {reason}",
                    plan.backend
                ));
                StepOutcome::Warning(format!("degraded plan: {reason}"))
            }
            PlanStatus::Fallback => StepOutcome::Warning(format!(
                "t = {time_s} s ({day}): the solver failed ({reason}); applying the fallback plan ({:?})",
                plan.fallback_source
            )),
        })
    }

    fn check_restored(&self) -> Result<(), String> {
        let config = self.p.to_config().map_err(|e| e.to_string())?;
        for (name, value) in [
            ("level", self.level_m),
            ("inflow", self.inflow_m3s),
            ("demand", self.demand_m3s),
        ] {
            if !value.is_finite() {
                return Err(format!("input {name} = {value} is not finite"));
            }
        }
        if self.forecast_m3s.len() != HORIZON_MAX
            || self.forecast_m3s.iter().any(|v| !v.is_finite())
        {
            return Err(format!(
                "the forecast inputs are {} values or hold a non-finite one; {HORIZON_MAX} \
                 finite values are expected",
                self.forecast_m3s.len()
            ));
        }
        self.check_ensemble_sizes()?;
        if self.ensemble_m3s.iter().any(|v| !v.is_finite())
            || self.ensemble_weights.iter().any(|v| !v.is_finite())
        {
            return Err("the ensemble inputs hold a non-finite value".into());
        }
        if let Some(controller) = &self.controller {
            if controller.config() != &config {
                return Err("the controller's configuration is not the parameters'".into());
            }
            controller.check_restored().map_err(|e| e.to_string())?;
        }
        Ok(())
    }
}
