//! The ScenarioMPC FMU: the paper's controller (Algorithm 1) as a co-simulation slave.
//!
//! Each `fmi2DoStep(t, h)`:
//! 1. appends the `inflow` input (the mean over the step that just ended, [t − h, t)) to the
//!    expanding history and refits the forecaster (every `retrain_interval` steps);
//! 2. builds the inflow over the horizon [t, t + H h): K sampled scenarios (`strategy` 0), the
//!    climatology (1), the forecaster's nominal forecast (2), or the `forecast[i]` inputs (3,
//!    the oracle when fed the true future);
//! 3. solves the scenario SOCP from the measured `level` and the demand over the horizon;
//! 4. outputs `release_decision`, the plan's first move, to apply over [t, t + h).
//!
//! The master therefore steps the controller before the plant in each communication step
//! (python/lario_cosim/closed_loop.py). A failed solve gives the documented fallback plan, a
//! log line and fmi2Warning; the loop goes on.

use std::time::Instant;

use chrono::{Duration, NaiveDate};
use serde::{Deserialize, Deserializer, Serialize, Serializer};

use super::resource_files;
use crate::constants as k;
use crate::data::read_day_of_year_table;
use crate::fmi2::model::{
    var, Causality::*, FmuModel, Log, ModelInfo, Resources, Start, StepOutcome, Variability::*,
    Variable,
};
use crate::forecast::{read_history_csv, Forecaster, ForecasterOptions};
use crate::mpc::DEFAULT_SOLVER;
use crate::mpc::{
    make_solver, scenario_count, CostForm, PlanStatus, ReleasePlanner, ScenarioBound,
    ScenarioProblem, SolverSettings,
};
use crate::time::{day_of_year_365, epoch_seconds, parse_timestamp};

/// Longest horizon, and so the number of `forecast[i]` inputs.
pub const HORIZON_MAX: usize = 48;

/// Value references.
pub mod vr {
    /// Real input: measured level \[m\].
    pub const LEVEL: u32 = 0;
    /// Real input: inflow over the last step [m³/s].
    pub const INFLOW: u32 = 1;
    /// Real input: demand [m³/s], used when `demand_source` = 1.
    pub const DEMAND: u32 = 2;
    /// Real inputs `forecast[1]` … `forecast[HORIZON_MAX]` [m³/s] start here.
    pub const FORECAST_1: u32 = 100;
    /// Real output: the first move of the plan [m³/s].
    pub const RELEASE_DECISION: u32 = 10;
    /// Real output: solve time of the step \[s\].
    pub const SOLVE_TIME: u32 = 11;
    /// Real output: forecaster refit time of the step \[s\].
    pub const REFIT_TIME: u32 = 12;
    /// Real output: scenario sampling time of the step \[s\].
    pub const SAMPLE_TIME: u32 = 13;
    /// Real output: mean scenario inflow of the next hour [m³/s].
    pub const INFLOW_NEXT_MEAN: u32 = 14;
    /// Real output: 10th percentile of it.
    pub const INFLOW_NEXT_P10: u32 = 15;
    /// Real output: 90th percentile of it.
    pub const INFLOW_NEXT_P90: u32 = 16;
    /// Real output: predicted minimum level over the horizon and the scenarios \[m\].
    pub const PREDICTED_MIN_LEVEL: u32 = 17;
    /// Real output: the demand w of the step [m³/s].
    pub const DEMAND_NOW: u32 = 18;
    /// Real output: objective of the plan.
    pub const PLAN_OBJECTIVE: u32 = 19;
    /// Real parameters.
    pub const EPSILON: u32 = 30;
    /// β.
    pub const BETA: u32 = 31;
    /// c.
    pub const STORAGE_WEIGHT: u32 = 32;
    /// λ.
    pub const DEMAND_WEIGHT: u32 = 33;
    /// Dry level \[m\].
    pub const DRY_LEVEL: u32 = 34;
    /// Flood level \[m\].
    pub const FLOOD_LEVEL: u32 = 35;
    /// Area \[m²\].
    pub const AREA: u32 = 36;
    /// h0 \[m\].
    pub const H0: u32 = 37;
    /// u_min [m³/s].
    pub const RELEASE_MIN: u32 = 38;
    /// u_max [m³/s].
    pub const RELEASE_MAX: u32 = 39;
    /// Solver tolerance.
    pub const SOLVER_TOLERANCE: u32 = 40;
    /// Per-step solver time limit \[s\].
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
    /// String parameters.
    pub const START_DATE: u32 = 0;
    /// History file in resources/.
    pub const HISTORY_FILE: u32 = 1;
    /// Climatology file.
    pub const CLIMATOLOGY_FILE: u32 = 2;
    /// Demand file.
    pub const DEMAND_FILE: u32 = 3;
    /// Solver name.
    pub const SOLVER: u32 = 4;
}

const M3S: Option<&str> = Some("m3/s");
const M: Option<&str> = Some("m");
const S: Option<&str> = Some("s");

/// Forecast input names, `forecast[1]` … (static strings for the variable table).
const FORECAST_NAMES: [&str; HORIZON_MAX] = [
    "forecast[1]",
    "forecast[2]",
    "forecast[3]",
    "forecast[4]",
    "forecast[5]",
    "forecast[6]",
    "forecast[7]",
    "forecast[8]",
    "forecast[9]",
    "forecast[10]",
    "forecast[11]",
    "forecast[12]",
    "forecast[13]",
    "forecast[14]",
    "forecast[15]",
    "forecast[16]",
    "forecast[17]",
    "forecast[18]",
    "forecast[19]",
    "forecast[20]",
    "forecast[21]",
    "forecast[22]",
    "forecast[23]",
    "forecast[24]",
    "forecast[25]",
    "forecast[26]",
    "forecast[27]",
    "forecast[28]",
    "forecast[29]",
    "forecast[30]",
    "forecast[31]",
    "forecast[32]",
    "forecast[33]",
    "forecast[34]",
    "forecast[35]",
    "forecast[36]",
    "forecast[37]",
    "forecast[38]",
    "forecast[39]",
    "forecast[40]",
    "forecast[41]",
    "forecast[42]",
    "forecast[43]",
    "forecast[44]",
    "forecast[45]",
    "forecast[46]",
    "forecast[47]",
    "forecast[48]",
];

const FIXED_VARIABLES: [Variable; 43] = [
    var(
        "level",
        vr::LEVEL,
        Input,
        Continuous,
        Start::Real(k::LEVEL_2000_01_01_M),
        M,
        "Measured lake level",
    ),
    var(
        "inflow",
        vr::INFLOW,
        Input,
        Continuous,
        Start::Real(0.0),
        M3S,
        "Inflow measured over the last step; appended to the history",
    ),
    var(
        "demand",
        vr::DEMAND,
        Input,
        Continuous,
        Start::Real(0.0),
        M3S,
        "Downstream demand, used over the whole horizon when demand_source = 1",
    ),
    var(
        "release_decision",
        vr::RELEASE_DECISION,
        Output,
        Discrete,
        Start::RealCalculated,
        M3S,
        "First move of the release plan, for the coming step",
    ),
    var(
        "solve_time",
        vr::SOLVE_TIME,
        Output,
        Discrete,
        Start::RealCalculated,
        S,
        "Solver time of the last step",
    ),
    var(
        "refit_time",
        vr::REFIT_TIME,
        Output,
        Discrete,
        Start::RealCalculated,
        S,
        "Forecaster refit time of the last step",
    ),
    var(
        "sample_time",
        vr::SAMPLE_TIME,
        Output,
        Discrete,
        Start::RealCalculated,
        S,
        "Scenario sampling time of the last step",
    ),
    var(
        "inflow_next_mean",
        vr::INFLOW_NEXT_MEAN,
        Output,
        Discrete,
        Start::RealCalculated,
        M3S,
        "Mean planned inflow of the next hour over the scenarios",
    ),
    var(
        "inflow_next_p10",
        vr::INFLOW_NEXT_P10,
        Output,
        Discrete,
        Start::RealCalculated,
        M3S,
        "10th percentile of the next hour's scenario inflow",
    ),
    var(
        "inflow_next_p90",
        vr::INFLOW_NEXT_P90,
        Output,
        Discrete,
        Start::RealCalculated,
        M3S,
        "90th percentile of the next hour's scenario inflow",
    ),
    var(
        "predicted_min_level",
        vr::PREDICTED_MIN_LEVEL,
        Output,
        Discrete,
        Start::RealCalculated,
        M,
        "Lowest level over the horizon and the scenarios under the plan",
    ),
    var(
        "demand_now",
        vr::DEMAND_NOW,
        Output,
        Discrete,
        Start::RealCalculated,
        M3S,
        "Demand w of the coming step, as planned for",
    ),
    var(
        "plan_objective",
        vr::PLAN_OBJECTIVE,
        Output,
        Discrete,
        Start::RealCalculated,
        None,
        "Objective of the plan (paper eq. MPC, SI units)",
    ),
    var(
        "solver_iterations",
        vr::SOLVER_ITERATIONS,
        Output,
        Discrete,
        Start::IntegerCalculated,
        None,
        "Interior-point iterations of the last solve",
    ),
    var(
        "plan_status",
        vr::PLAN_STATUS,
        Output,
        Discrete,
        Start::IntegerCalculated,
        None,
        "0 optimal, 1 degraded, 2 fallback",
    ),
    var(
        "scenarios_used",
        vr::SCENARIOS_USED,
        Output,
        Discrete,
        Start::IntegerCalculated,
        None,
        "Number of inflow scenarios K of the last solve",
    ),
    var(
        "strategy",
        vr::STRATEGY,
        Parameter,
        Fixed,
        Start::Integer(0),
        None,
        "0 scenario, 1 deterministic-climatology, 2 deterministic-forecast, 3 external (oracle)",
    )
    .bounded(0.0, 3.0),
    var(
        "horizon",
        vr::HORIZON,
        Parameter,
        Fixed,
        Start::Integer(k::HORIZON_STEPS as i32),
        None,
        "Prediction horizon H [steps]",
    )
    .bounded(1.0, HORIZON_MAX as f64),
    var(
        "scenario_count",
        vr::SCENARIO_COUNT,
        Parameter,
        Fixed,
        Start::Integer(k::SCENARIO_COUNT as i32),
        None,
        "K; 0 derives K from epsilon and beta",
    )
    .bounded(0.0, 100000.0),
    var(
        "epsilon",
        vr::EPSILON,
        Parameter,
        Fixed,
        Start::Real(k::SCENARIO_EPSILON),
        None,
        "Tolerated violation level, used when scenario_count = 0",
    )
    .bounded(1e-9, 0.999999),
    var(
        "beta",
        vr::BETA,
        Parameter,
        Fixed,
        Start::Real(k::SCENARIO_BETA),
        None,
        "Confidence parameter, used when scenario_count = 0",
    )
    .bounded(1e-300, 0.999999),
    var(
        "scenario_bound",
        vr::SCENARIO_BOUND,
        Parameter,
        Fixed,
        Start::Integer(0),
        None,
        "0 the paper's formula, 1 the exact Campi-Garatti binomial bound",
    )
    .bounded(0.0, 1.0),
    var(
        "storage_weight",
        vr::STORAGE_WEIGHT,
        Parameter,
        Fixed,
        Start::Real(k::STORAGE_WEIGHT_C),
        None,
        "c, weight of the storage terms",
    )
    .bounded(0.0, 1e6),
    var(
        "demand_weight",
        vr::DEMAND_WEIGHT,
        Parameter,
        Fixed,
        Start::Real(k::DEMAND_WEIGHT_LAMBDA),
        None,
        "lambda, weight of the demand term",
    )
    .bounded(0.0, 1e6),
    var(
        "cost_form",
        vr::COST_FORM,
        Parameter,
        Fixed,
        Start::Integer(0),
        None,
        "0 norms (paper eq. MPC), 1 squared norms (eq. 1/3)",
    )
    .bounded(0.0, 1.0),
    var(
        "dry_level",
        vr::DRY_LEVEL,
        Parameter,
        Fixed,
        Start::Real(k::DRY_LEVEL_M),
        M,
        "Dry level behind s_min",
    ),
    var(
        "flood_level",
        vr::FLOOD_LEVEL,
        Parameter,
        Fixed,
        Start::Real(k::FLOOD_LEVEL_M),
        M,
        "Flood level behind s_max",
    ),
    var(
        "area",
        vr::AREA,
        Parameter,
        Fixed,
        Start::Real(k::LAKE_AREA_M2),
        Some("m2"),
        "Lake surface, to turn levels into storages",
    )
    .bounded(1.0, 1e12),
    var(
        "h0",
        vr::H0,
        Parameter,
        Fixed,
        Start::Real(k::LAKE_H0_M),
        M,
        "Level of zero storage",
    ),
    var(
        "release_min",
        vr::RELEASE_MIN,
        Parameter,
        Fixed,
        Start::Real(k::RELEASE_MIN_M3S),
        M3S,
        "Lower release bound u_min",
    ),
    var(
        "release_max",
        vr::RELEASE_MAX,
        Parameter,
        Fixed,
        Start::Real(k::RELEASE_MAX_M3S),
        M3S,
        "Upper release bound u_max",
    ),
    var(
        "retrain_interval",
        vr::RETRAIN_INTERVAL,
        Parameter,
        Fixed,
        Start::Integer(1),
        None,
        "Refit the forecaster every N new observations",
    )
    .bounded(1.0, 100000.0),
    var(
        "seed",
        vr::SEED,
        Parameter,
        Fixed,
        Start::Integer(1),
        None,
        "Seed of the scenario sampler (each step draws from seed and step index)",
    ),
    var(
        "clip_scenarios",
        vr::CLIP_SCENARIOS,
        Parameter,
        Fixed,
        Start::Boolean(true),
        None,
        "Clip forecasts and scenarios at 0 (an inflow cannot be negative)",
    ),
    var(
        "demand_source",
        vr::DEMAND_SOURCE,
        Parameter,
        Fixed,
        Start::Integer(0),
        None,
        "0 the daily demand table, 1 the demand input",
    )
    .bounded(0.0, 1.0),
    var(
        "start_date",
        vr::START_DATE,
        Parameter,
        Fixed,
        Start::String(k::PAPER_CASE_START),
        None,
        "Calendar time of FMI time 0 (ISO 8601)",
    ),
    var(
        "history_file",
        vr::HISTORY_FILE,
        Parameter,
        Fixed,
        Start::String(resource_files::HISTORY),
        None,
        "Training inflow history in resources/ (timestamp,value; daily values are held hourly)",
    ),
    var(
        "climatology_file",
        vr::CLIMATOLOGY_FILE,
        Parameter,
        Fixed,
        Start::String(resource_files::CLIMATOLOGY),
        None,
        "Daily climatology in resources/: 365 values, day 1 to 365",
    ),
    var(
        "demand_file",
        vr::DEMAND_FILE,
        Parameter,
        Fixed,
        Start::String(resource_files::DEMAND),
        None,
        "Daily demand table in resources/: 365 values, day 1 to 365",
    ),
    var(
        "solver",
        vr::SOLVER,
        Parameter,
        Fixed,
        Start::String(DEFAULT_SOLVER),
        None,
        "Solver backend: structured+clarabel (the structured IPM; Clarabel whenever it does not certify its plan), structured, or clarabel",
    ),
    var(
        "solver_tolerance",
        vr::SOLVER_TOLERANCE,
        Parameter,
        Fixed,
        Start::Real(1e-8),
        None,
        "Interior-point tolerance",
    )
    .bounded(1e-14, 0.1),
    var(
        "solver_max_iterations",
        vr::SOLVER_MAX_ITERATIONS,
        Parameter,
        Fixed,
        Start::Integer(200),
        None,
        "Interior-point iteration limit (1 forces the fallback)",
    )
    .bounded(1.0, 100000.0),
    var(
        "step_time_limit",
        vr::STEP_TIME_LIMIT,
        Parameter,
        Fixed,
        Start::Real(300.0),
        S,
        "Solver wall-time limit per step",
    )
    .bounded(1e-6, 1e9),
];

fn variable_table() -> &'static [Variable] {
    static TABLE: std::sync::OnceLock<Vec<Variable>> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| {
        let mut table = FIXED_VARIABLES.to_vec();
        for (i, name) in FORECAST_NAMES.iter().enumerate() {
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
        table
    })
}

/// The forecaster with its state serialized through its own byte format.
#[derive(Debug, Clone)]
struct ForecasterState(Option<Forecaster>);

impl Serialize for ForecasterState {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let bytes = match &self.0 {
            Some(f) => Some(f.to_bytes().map_err(serde::ser::Error::custom)?),
            None => None,
        };
        bytes.serialize(serializer)
    }
}

impl<'de> Deserialize<'de> for ForecasterState {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let bytes: Option<Vec<u8>> = Option::deserialize(deserializer)?;
        match bytes {
            Some(b) => Forecaster::from_bytes(&b)
                .map(|f| ForecasterState(Some(f)))
                .map_err(serde::de::Error::custom),
            None => Ok(ForecasterState(None)),
        }
    }
}

/// The solver: rebuilt on demand, never copied or serialized (it holds only caches; the plan
/// that matters for the fallback is kept in [`ScenarioMpc::last_plan_m3s`]).
#[derive(Default)]
struct PlannerSlot(Option<ReleasePlanner>);

impl Clone for PlannerSlot {
    fn clone(&self) -> Self {
        PlannerSlot(None)
    }
}

impl std::fmt::Debug for PlannerSlot {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(if self.0.is_some() {
            "PlannerSlot(built)"
        } else {
            "PlannerSlot(empty)"
        })
    }
}

/// The controller's parameters (with the defaults of the paper's case).
#[derive(Debug, Clone, Serialize, Deserialize)]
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
}

impl Default for Parameters {
    fn default() -> Self {
        Parameters {
            strategy: 0,
            horizon: k::HORIZON_STEPS as i32,
            scenario_count: k::SCENARIO_COUNT as i32,
            epsilon: k::SCENARIO_EPSILON,
            beta: k::SCENARIO_BETA,
            scenario_bound: 0,
            storage_weight: k::STORAGE_WEIGHT_C,
            demand_weight: k::DEMAND_WEIGHT_LAMBDA,
            cost_form: 0,
            dry_level_m: k::DRY_LEVEL_M,
            flood_level_m: k::FLOOD_LEVEL_M,
            area_m2: k::LAKE_AREA_M2,
            h0_m: k::LAKE_H0_M,
            release_min_m3s: k::RELEASE_MIN_M3S,
            release_max_m3s: k::RELEASE_MAX_M3S,
            retrain_interval: 1,
            seed: 1,
            clip_scenarios: true,
            demand_source: 0,
            start_date: k::PAPER_CASE_START.into(),
            history_file: resource_files::HISTORY.into(),
            climatology_file: resource_files::CLIMATOLOGY.into(),
            demand_file: resource_files::DEMAND.into(),
            solver: DEFAULT_SOLVER.into(),
            solver_tolerance: 1e-8,
            solver_max_iterations: 200,
            step_time_limit_s: 300.0,
        }
    }
}

/// The controller.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ScenarioMpc {
    p: Parameters,
    level_m: f64,
    inflow_m3s: f64,
    demand_m3s: f64,
    forecast_m3s: Vec<f64>,
    // Outputs of the last step.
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
    // State set at initialization and carried through the run.
    start_epoch_s: f64,
    scenario_count_k: usize,
    climatology_m3s: Vec<f64>,
    demand_table_m3s: Vec<f64>,
    forecaster: ForecasterState,
    last_plan_m3s: Option<Vec<f64>>,
    #[serde(skip)]
    planner: PlannerSlot,
}

fn check(
    condition: bool,
    name: &str,
    value: impl std::fmt::Display,
    rule: &str,
) -> Result<(), String> {
    if condition {
        Ok(())
    } else {
        Err(format!(
            "parameter {name} = {value} is out of range: {rule}"
        ))
    }
}

impl ScenarioMpc {
    fn horizon(&self) -> usize {
        self.p.horizon.max(1) as usize
    }

    fn validate(&self) -> Result<(), String> {
        let p = &self.p;
        check(
            (0..=3).contains(&p.strategy),
            "strategy",
            p.strategy,
            "0 scenario, 1 deterministic-climatology, 2 deterministic-forecast, 3 external",
        )?;
        check(
            (1..=HORIZON_MAX as i32).contains(&p.horizon),
            "horizon",
            p.horizon,
            &format!("1 to {HORIZON_MAX}"),
        )?;
        check(
            p.scenario_count >= 0,
            "scenario_count",
            p.scenario_count,
            ">= 0 (0 derives K from epsilon and beta)",
        )?;
        check(
            p.epsilon > 0.0 && p.epsilon < 1.0,
            "epsilon",
            p.epsilon,
            "in (0, 1)",
        )?;
        check(p.beta > 0.0 && p.beta < 1.0, "beta", p.beta, "in (0, 1)")?;
        check(
            (0..=1).contains(&p.scenario_bound),
            "scenario_bound",
            p.scenario_bound,
            "0 or 1",
        )?;
        check(
            p.storage_weight >= 0.0,
            "storage_weight",
            p.storage_weight,
            ">= 0",
        )?;
        check(
            p.demand_weight >= 0.0,
            "demand_weight",
            p.demand_weight,
            ">= 0",
        )?;
        check(
            (0..=1).contains(&p.cost_form),
            "cost_form",
            p.cost_form,
            "0 norm or 1 quadratic",
        )?;
        check(p.area_m2 > 0.0, "area", p.area_m2, "> 0")?;
        check(
            p.dry_level_m < p.flood_level_m,
            "dry_level",
            p.dry_level_m,
            "below flood_level",
        )?;
        check(
            p.dry_level_m >= p.h0_m,
            "dry_level",
            p.dry_level_m,
            "at or above h0",
        )?;
        check(
            p.release_min_m3s >= 0.0,
            "release_min",
            p.release_min_m3s,
            ">= 0",
        )?;
        check(
            p.release_min_m3s <= p.release_max_m3s,
            "release_max",
            p.release_max_m3s,
            "at least release_min",
        )?;
        check(
            p.retrain_interval >= 1,
            "retrain_interval",
            p.retrain_interval,
            ">= 1",
        )?;
        check(p.seed >= 0, "seed", p.seed, ">= 0")?;
        check(
            (0..=1).contains(&p.demand_source),
            "demand_source",
            p.demand_source,
            "0 table or 1 input",
        )?;
        check(
            p.solver_tolerance > 0.0 && p.solver_tolerance < 0.1,
            "solver_tolerance",
            p.solver_tolerance,
            "in (0, 0.1)",
        )?;
        check(
            p.solver_max_iterations >= 1,
            "solver_max_iterations",
            p.solver_max_iterations,
            ">= 1",
        )?;
        check(
            p.step_time_limit_s > 0.0,
            "step_time_limit",
            p.step_time_limit_s,
            "> 0",
        )?;
        Ok(())
    }

    fn solver_settings(&self) -> SolverSettings {
        SolverSettings {
            tolerance: self.p.solver_tolerance,
            max_iterations: self.p.solver_max_iterations as u32,
            time_limit_s: self.p.step_time_limit_s,
            ..SolverSettings::default()
        }
    }

    fn planner(&mut self) -> Result<&mut ReleasePlanner, String> {
        if self.planner.0.is_none() {
            let solver = make_solver(&self.p.solver, self.solver_settings())
                .map_err(|e| format!("parameter solver: {e}"))?;
            self.planner.0 = Some(ReleasePlanner::new(solver));
        }
        self.planner
            .0
            .as_mut()
            .ok_or_else(|| "no planner".to_string())
    }

    /// The date of FMI time `time_s`.
    fn date_at(&self, time_s: f64) -> NaiveDate {
        let days = ((self.start_epoch_s + time_s) / crate::time::SECONDS_PER_DAY).floor() as i64;
        NaiveDate::from_ymd_opt(1970, 1, 1).unwrap_or_default() + Duration::days(days)
    }

    fn demand_over_horizon(&self, time_s: f64, step_s: f64) -> Vec<f64> {
        (0..self.horizon())
            .map(|i| {
                if self.p.demand_source == 1 {
                    self.demand_m3s
                } else {
                    self.demand_table_m3s
                        [day_of_year_365(self.date_at(time_s + i as f64 * step_s)) - 1]
                }
            })
            .collect()
    }

    fn climatology_over_horizon(&self, time_s: f64, step_s: f64) -> Vec<f64> {
        (0..self.horizon())
            .map(|i| {
                self.climatology_m3s[day_of_year_365(self.date_at(time_s + i as f64 * step_s)) - 1]
            })
            .collect()
    }

    /// The inflow paths the step plans for: K rows of H values.
    fn inflow_paths(&mut self, time_s: f64, step_s: f64) -> Result<Vec<Vec<f64>>, String> {
        let horizon = self.horizon();
        match self.p.strategy {
            1 => Ok(vec![self.climatology_over_horizon(time_s, step_s)]),
            3 => Ok(vec![self.forecast_m3s[..horizon].to_vec()]),
            strategy => {
                let forecaster = self
                    .forecaster
                    .0
                    .as_ref()
                    .ok_or("the forecaster is not initialized")?;
                // Steps from the newest observation to time_s (1 when the history is current).
                let next = forecaster.history().last_time_s() + forecaster.step_s();
                let skip = ((self.start_epoch_s + time_s - next) / forecaster.step_s())
                    .round()
                    .max(0.0) as usize;
                if strategy == 2 {
                    let forecast = forecaster
                        .forecast(skip + horizon)
                        .map_err(|e| format!("forecast: {e}"))?;
                    return Ok(vec![forecast.yhat[skip..].to_vec()]);
                }
                let step_index = (time_s / step_s).round() as u64;
                let seed = (self.p.seed as u64)
                    .wrapping_mul(0x9E37_79B9_7F4A_7C15)
                    .wrapping_add(step_index);
                let scenarios = forecaster
                    .sample(skip + horizon, self.scenario_count_k, seed)
                    .map_err(|e| format!("scenario sampling: {e}"))?;
                Ok((0..self.scenario_count_k)
                    .map(|kk| {
                        (skip..skip + horizon)
                            .map(|h| scenarios.yhat[(h, kk)])
                            .collect()
                    })
                    .collect())
            }
        }
    }

    fn append_measurement(&mut self, time_s: f64, step_s: f64) -> Result<(), String> {
        let Some(forecaster) = self.forecaster.0.as_mut() else {
            return Ok(());
        };
        // The inflow input is the mean over [t − h, t); it is stamped at t − h.
        let stamp = self.start_epoch_s + time_s - step_s;
        if stamp > forecaster.history().last_time_s() {
            forecaster
                .append_epoch_s(stamp, self.inflow_m3s)
                .map_err(|e| format!("cannot append the inflow measurement: {e}"))?;
        }
        Ok(())
    }
}

fn percentile(sorted: &[f64], q: f64) -> f64 {
    let position = q * (sorted.len() - 1) as f64;
    let (low, high) = (position.floor() as usize, position.ceil() as usize);
    sorted[low] + (sorted[high] - sorted[low]) * (position - low as f64)
}

impl FmuModel for ScenarioMpc {
    const INFO: ModelInfo = ModelInfo {
        model_identifier: "ScenarioMPC",
        description: "Scenario-based MPC of a reservoir (Cestari, Castelletti and Formentin), Lake Como defaults",
        default_step_s: k::CONTROL_STEP_S,
        default_stop_s: k::CONTROL_STEP_S * k::PAPER_CASE_HOURS as f64,
    };

    fn variables() -> &'static [Variable] {
        variable_table()
    }

    fn instantiate(_resources: &Resources) -> Result<Self, String> {
        Ok(ScenarioMpc {
            p: Parameters::default(),
            level_m: k::LEVEL_2000_01_01_M,
            inflow_m3s: 0.0,
            demand_m3s: 0.0,
            forecast_m3s: vec![0.0; HORIZON_MAX],
            release_decision_m3s: 0.0,
            solve_time_s: 0.0,
            refit_time_s: 0.0,
            sample_time_s: 0.0,
            inflow_next_mean_m3s: 0.0,
            inflow_next_p10_m3s: 0.0,
            inflow_next_p90_m3s: 0.0,
            predicted_min_level_m: k::LEVEL_2000_01_01_M,
            demand_now_m3s: 0.0,
            plan_objective: 0.0,
            solver_iterations: 0,
            plan_status: 0,
            scenarios_used: 0,
            start_epoch_s: 0.0,
            scenario_count_k: 0,
            climatology_m3s: Vec::new(),
            demand_table_m3s: Vec::new(),
            forecaster: ForecasterState(None),
            last_plan_m3s: None,
            planner: PlannerSlot(None),
        })
    }

    fn get_real(&self, vr: u32) -> f64 {
        let p = &self.p;
        match vr {
            vr::LEVEL => self.level_m,
            vr::INFLOW => self.inflow_m3s,
            vr::DEMAND => self.demand_m3s,
            vr::RELEASE_DECISION => self.release_decision_m3s,
            vr::SOLVE_TIME => self.solve_time_s,
            vr::REFIT_TIME => self.refit_time_s,
            vr::SAMPLE_TIME => self.sample_time_s,
            vr::INFLOW_NEXT_MEAN => self.inflow_next_mean_m3s,
            vr::INFLOW_NEXT_P10 => self.inflow_next_p10_m3s,
            vr::INFLOW_NEXT_P90 => self.inflow_next_p90_m3s,
            vr::PREDICTED_MIN_LEVEL => self.predicted_min_level_m,
            vr::DEMAND_NOW => self.demand_now_m3s,
            vr::PLAN_OBJECTIVE => self.plan_objective,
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
            r if (vr::FORECAST_1..vr::FORECAST_1 + HORIZON_MAX as u32).contains(&r) => {
                self.forecast_m3s[(r - vr::FORECAST_1) as usize]
            }
            _ => f64::NAN,
        }
    }

    fn set_real(&mut self, vr: u32, value: f64) {
        let p = &mut self.p;
        match vr {
            vr::LEVEL => self.level_m = value,
            vr::INFLOW => self.inflow_m3s = value,
            vr::DEMAND => self.demand_m3s = value,
            vr::EPSILON => p.epsilon = value,
            vr::BETA => p.beta = value,
            vr::STORAGE_WEIGHT => p.storage_weight = value,
            vr::DEMAND_WEIGHT => p.demand_weight = value,
            vr::DRY_LEVEL => p.dry_level_m = value,
            vr::FLOOD_LEVEL => p.flood_level_m = value,
            vr::AREA => p.area_m2 = value,
            vr::H0 => p.h0_m = value,
            vr::RELEASE_MIN => p.release_min_m3s = value,
            vr::RELEASE_MAX => p.release_max_m3s = value,
            vr::SOLVER_TOLERANCE => p.solver_tolerance = value,
            vr::STEP_TIME_LIMIT => p.step_time_limit_s = value,
            r if (vr::FORECAST_1..vr::FORECAST_1 + HORIZON_MAX as u32).contains(&r) => {
                self.forecast_m3s[(r - vr::FORECAST_1) as usize] = value
            }
            _ => {}
        }
    }

    fn get_integer(&self, vr: u32) -> i32 {
        let p = &self.p;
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
            vr::SOLVER_ITERATIONS => self.solver_iterations,
            vr::PLAN_STATUS => self.plan_status,
            vr::SCENARIOS_USED => self.scenarios_used,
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
            _ => return,
        };
        *slot = value;
    }

    fn get_boolean(&self, vr: u32) -> bool {
        vr == vr::CLIP_SCENARIOS && self.p.clip_scenarios
    }

    fn set_boolean(&mut self, vr: u32, value: bool) {
        if vr == vr::CLIP_SCENARIOS {
            self.p.clip_scenarios = value;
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
            _ => return,
        };
        *slot = value.to_string();
    }

    fn exit_initialization(
        &mut self,
        resources: &Resources,
        log: &mut dyn Log,
    ) -> Result<(), String> {
        self.validate()?;
        let start = parse_timestamp(&self.p.start_date)
            .map_err(|e| format!("parameter start_date: {e}"))?;
        self.start_epoch_s = epoch_seconds(start);
        self.scenario_count_k = if self.p.scenario_count > 0 {
            self.p.scenario_count as usize
        } else {
            let bound = if self.p.scenario_bound == 1 {
                ScenarioBound::CampiGaratti
            } else {
                ScenarioBound::Explicit
            };
            scenario_count(self.p.epsilon, self.p.beta, self.horizon(), bound)
                .map_err(|e| format!("scenario count: {e}"))?
        };
        let demand_path = resources.file(&self.p.demand_file)?;
        self.demand_table_m3s =
            read_day_of_year_table(&demand_path).map_err(|e| format!("demand table: {e}"))?;
        let climatology_path = resources.file(&self.p.climatology_file)?;
        self.climatology_m3s =
            read_day_of_year_table(&climatology_path).map_err(|e| format!("climatology: {e}"))?;
        self.forecaster = ForecasterState(None);
        if matches!(self.p.strategy, 0 | 2) {
            let history_path = resources.file(&self.p.history_file)?;
            let history = read_history_csv(&history_path)
                .map_err(|e| format!("history {}: {e}", history_path.display()))?;
            // Daily values are held for each hour of an hourly control step.
            let history = if history.step_s() > k::CONTROL_STEP_S {
                history
                    .held_hourly()
                    .map_err(|e| format!("history {}: {e}", history_path.display()))?
            } else {
                history
            };
            if history.last_time_s() >= self.start_epoch_s {
                return Err(format!(
                    "history {} runs past start_date {}: it must end before FMI time 0",
                    history_path.display(),
                    self.p.start_date
                ));
            }
            let options = ForecasterOptions {
                refit_every: self.p.retrain_interval as usize,
                lower_bound: self.p.clip_scenarios.then_some(0.0),
                ..ForecasterOptions::default()
            };
            let started = Instant::now();
            let forecaster =
                Forecaster::new(history, options).map_err(|e| format!("forecaster fit: {e}"))?;
            self.refit_time_s = started.elapsed().as_secs_f64();
            log.event(&format!(
                "fitted the forecaster on {} hourly points in {:.3} s",
                forecaster.history().len(),
                self.refit_time_s
            ));
            self.forecaster = ForecasterState(Some(forecaster));
        }
        self.last_plan_m3s = None;
        self.planner = PlannerSlot(None);
        self.planner()?;
        self.scenarios_used = if self.p.strategy == 0 {
            self.scenario_count_k as i32
        } else {
            1
        };
        Ok(())
    }

    fn do_step(
        &mut self,
        time_s: f64,
        step_s: f64,
        log: &mut dyn Log,
    ) -> Result<StepOutcome, String> {
        if (step_s - k::CONTROL_STEP_S).abs() > 1e-6 {
            return Err(format!(
                "the communication step {step_s} s must equal the control step {} s of the plan",
                k::CONTROL_STEP_S
            ));
        }
        let started = Instant::now();
        self.append_measurement(time_s, step_s)?;
        self.refit_time_s = started.elapsed().as_secs_f64();
        let sampling = Instant::now();
        let paths = self.inflow_paths(time_s, step_s)?;
        self.sample_time_s = sampling.elapsed().as_secs_f64();
        let demand = self.demand_over_horizon(time_s, step_s);
        let p = &self.p;
        let storage = |level: f64| p.area_m2 * (level - p.h0_m);
        let problem = ScenarioProblem {
            storage0_m3: storage(self.level_m),
            dt_s: step_s,
            scenarios_m3s: paths,
            demand_m3s: demand,
            release_min_m3s: p.release_min_m3s,
            release_max_m3s: p.release_max_m3s,
            storage_min_m3: storage(p.dry_level_m),
            storage_max_m3: storage(p.flood_level_m),
            c: p.storage_weight,
            lambda: p.demand_weight,
            cost: if p.cost_form == 1 {
                CostForm::Quadratic
            } else {
                CostForm::Norm
            },
        };
        let previous = self.last_plan_m3s.clone();
        let planner = self.planner()?;
        planner.set_previous_plan(previous);
        let plan = planner
            .plan(&problem)
            .map_err(|e| format!("the step's problem is invalid: {e}"))?;

        let mut next_hour: Vec<f64> = problem.scenarios_m3s.iter().map(|row| row[0]).collect();
        next_hour.sort_by(f64::total_cmp);
        self.inflow_next_mean_m3s = next_hour.iter().sum::<f64>() / next_hour.len() as f64;
        self.inflow_next_p10_m3s = percentile(&next_hour, 0.1);
        self.inflow_next_p90_m3s = percentile(&next_hour, 0.9);
        let lowest_storage = (0..problem.scenario_count())
            .flat_map(|kk| problem.storage_trajectory_m3(kk, &plan.release_plan_m3s))
            .fold(f64::INFINITY, f64::min);
        self.predicted_min_level_m = lowest_storage / self.p.area_m2 + self.p.h0_m;
        self.release_decision_m3s = plan.release_plan_m3s[0];
        self.demand_now_m3s = problem.demand_m3s[0];
        self.plan_objective = plan.objective;
        self.solve_time_s = plan.solve_time_s;
        self.solver_iterations = plan.iterations as i32;
        self.scenarios_used = problem.scenario_count() as i32;
        self.plan_status = match plan.status {
            PlanStatus::Optimal => 0,
            PlanStatus::Degraded => 1,
            PlanStatus::Fallback => 2,
        };
        self.last_plan_m3s = Some(plan.release_plan_m3s.clone());
        let day = self.date_at(time_s);
        Ok(match plan.status {
            PlanStatus::Optimal => StepOutcome::Ok,
            PlanStatus::Degraded => {
                let reason = plan.fallback_reason.unwrap_or_default();
                log.warning(&format!(
                    "t = {time_s} s ({day}): degraded plan from {}: {reason}",
                    plan.backend
                ));
                StepOutcome::Warning(format!("degraded plan: {reason}"))
            }
            PlanStatus::Fallback => {
                let reason = plan.fallback_reason.unwrap_or_default();
                StepOutcome::Warning(format!(
                    "t = {time_s} s ({day}): the solver failed ({reason}); applying the fallback plan ({:?})",
                    plan.fallback_source
                ))
            }
        })
    }
}
