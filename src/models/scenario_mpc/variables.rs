//! The ScenarioMPC variable table: the inputs and outputs, the settings' rows (from the
//! settings table of [`super::parameters`]) and the generated families (`forecast[h]`,
//! `ensemble[m,h]`, `ensemble_weights[m]`), the one source of the FMI 2.0 and FMI 3.0
//! modelDescription.xml. FMI 3.0 declares every row (the families are arrays there); the FMI
//! 2.0 ScenarioMPC leaves out the ensemble families, which its FMI 2.0 variant
//! ScenarioMPCEnsemble declares ([`super::ENSEMBLE_VARIANT`]).

use super::*;
use crate::fmi::model::enumeration_output;

/// Value references of the inputs and outputs (Real unless noted), and of the parameters
/// ([`super::parameters::pvr`]).
pub mod vr {
    pub use super::super::parameters::pvr::*;

    /// Input: measured level \[m\].
    pub const LEVEL: u32 = 0;
    /// Input: inflow over the last step [m³/s].
    pub const INFLOW: u32 = 1;
    /// Input: demand [m³/s], used when `demand_source` = `input`.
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
    /// Integer output: solver iterations.
    pub const SOLVER_ITERATIONS: u32 = 50;
    /// Enumeration output ([`PlanStatus`]): how the plan was obtained.
    pub const PLAN_STATUS: u32 = 51;
    /// Integer output: K used.
    pub const SCENARIOS_USED: u32 = 52;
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
    /// Output: the weighted violation frequency in the planned scenarios.
    pub const VIOLATION_WEIGHT: u32 = 66;
    /// Output: the time of the plan `release_decision` comes from \[s\].
    pub const PLAN_TIME: u32 = 67;
}

/// The number of `ensemble[m,h]` inputs.
pub(super) const ENSEMBLE_VALUES: usize = ENSEMBLE_MEMBERS_MAX * HORIZON_MAX;

const M3S: Option<&str> = Some("m3/s");
const M: Option<&str> = Some("m");
const S: Option<&str> = Some("s");

#[rustfmt::skip]
pub(super) static INPUTS_AND_OUTPUTS: [Variable; 25] = [
    var("level", vr::LEVEL, Input, Continuous, Start::Real(k::LEVEL_2000_01_01_M), M, "Measured lake level").bounded(k::LEVEL_RANGE_M.0, k::LEVEL_RANGE_M.1),
    var("inflow", vr::INFLOW, Input, Continuous, Start::Real(0.0), M3S, "Inflow measured over the last step; appended to the history").bounded(0.0, k::FLOW_MAX_M3S),
    var("demand", vr::DEMAND, Input, Continuous, Start::Real(0.0), M3S, "Downstream demand, used over the whole horizon when demand_source = input").bounded(0.0, k::FLOW_MAX_M3S),
    var("release_decision", vr::RELEASE_DECISION, Output, Discrete, Start::RealCalculated, M3S, "First move of the release plan, for the coming step"),
    var("plan_time", vr::PLAN_TIME, Output, Discrete, Start::RealCalculated, S, "Time of the plan release_decision comes from: the controller plans at every multiple of the control step from the start, whatever the communication steps, and holds its decision in between"),
    var("solve_time", vr::SOLVE_TIME, Output, Discrete, Start::RealCalculated, S, "Solver time of the last step (0 when it made no plan)"),
    var("refit_time", vr::REFIT_TIME, Output, Discrete, Start::RealCalculated, S, "Forecaster refit time of the last step (0 when it made no plan)"),
    var("sample_time", vr::SAMPLE_TIME, Output, Discrete, Start::RealCalculated, S, "Scenario sampling time of the last step (0 when it made no plan)"),
    var("inflow_next_mean", vr::INFLOW_NEXT_MEAN, Output, Discrete, Start::RealCalculated, M3S, "Mean planned inflow of the next hour over the scenarios"),
    var("inflow_next_p10", vr::INFLOW_NEXT_P10, Output, Discrete, Start::RealCalculated, M3S, "10th percentile of the next hour's scenario inflow"),
    var("inflow_next_p90", vr::INFLOW_NEXT_P90, Output, Discrete, Start::RealCalculated, M3S, "90th percentile of the next hour's scenario inflow"),
    var("predicted_min_level", vr::PREDICTED_MIN_LEVEL, Output, Discrete, Start::RealCalculated, M, "Lowest level over the horizon and the scenarios under the plan"),
    var("demand_now", vr::DEMAND_NOW, Output, Discrete, Start::RealCalculated, M3S, "Demand w of the coming step, as planned for"),
    var("plan_objective", vr::PLAN_OBJECTIVE, Output, Discrete, Start::RealCalculated, None, "Objective of the plan (paper eq. MPC, SI units)"),
    var("solver_iterations", vr::SOLVER_ITERATIONS, Output, Discrete, Start::IntegerCalculated, None, "Interior-point iterations of the last solve"),
    enumeration_output::<PlanStatus>("plan_status", vr::PLAN_STATUS, "How the plan of the last step was obtained"),
    var("scenarios_used", vr::SCENARIOS_USED, Output, Discrete, Start::IntegerCalculated, None, "Number of inflow scenarios K of the last solve"),
    var("support_scenarios", vr::SUPPORT_SCENARIOS, Output, Discrete, Start::IntegerCalculated, None, "Support scenarios of the plan's level rows: distinct scenarios with the least (most) cumulative inflow at some hour; 0 when dry_constraint = none"),
    var("epsilon_posterior", vr::EPSILON_POSTERIOR, Output, Discrete, Start::RealCalculated, None, "A-posteriori violation level (wait-and-judge, Campi and Garatti 2018) of the plan at confidence 1 - beta; NaN when dry_constraint = none, and with weighted scenarios (strategy ensemble: the theorem needs equally likely i.i.d. scenarios)"),
    var("constraint_excess", vr::CONSTRAINT_EXCESS, Output, Discrete, Start::RealCalculated, M, "Largest excess of the plan over the level rows in the planned scenarios, as a level (0 when every scenario stays inside)"),
    var("test_violation_frequency", vr::TEST_VIOLATION_FREQUENCY, Output, Discrete, Start::RealCalculated, None, "Fraction of the test_scenarios fresh scenarios in which the plan takes the lake below dry_level (or above flood_level with flood_constraint) within the horizon; NaN without the check"),
    var("test_violation_upper", vr::TEST_VIOLATION_UPPER, Output, Discrete, Start::RealCalculated, None, "One-sided Clopper-Pearson upper bound of that frequency at confidence 1 - beta; NaN without the check"),
    var("test_time", vr::TEST_TIME, Output, Discrete, Start::RealCalculated, S, "Time of the empirical check of the last step (0 when it made no plan)"),
    var("external_min_level", vr::EXTERNAL_MIN_LEVEL, Output, Discrete, Start::RealCalculated, M, "Lowest level over the horizon under the plan with the inflow on forecast[1..H] (the true future when the master feeds it: the plan's realized check)"),
    var("violation_weight", vr::VIOLATION_WEIGHT, Output, Discrete, Start::RealCalculated, None, "Weighted share of the planned scenarios (their weights, 1/K each without) that the plan takes below dry_level (or above flood_level with flood_constraint): the a-posteriori check that stands in for epsilon_posterior with weights; NaN when dry_constraint = none"),
];

/// The variable table: the inputs and outputs, the settings, then `forecast[1]` … `forecast[HORIZON_MAX]`,
/// `ensemble[1,1]` … `ensemble[ENSEMBLE_MEMBERS_MAX,HORIZON_MAX]` (member by member) and
/// `ensemble_weights[1]` … `ensemble_weights[ENSEMBLE_MEMBERS_MAX]`.
pub(super) fn variable_table() -> &'static [Variable] {
    static TABLE: std::sync::OnceLock<Vec<Variable>> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| {
        let mut table = INPUTS_AND_OUTPUTS.to_vec();
        table.extend(Parameters::rows());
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
                "External inflow forecast for hour i of the horizon (strategy external; the oracle when it is the true future)",
            ).bounded(0.0, k::FLOW_MAX_M3S));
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
                        "Member m of the external ensemble inflow forecast, hour h of the horizon (strategy ensemble)",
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
                    "Weight of ensemble member m (strategy ensemble): relative, normalised over members 1..M; 0 leaves the member out",
                )
                .bounded(0.0, ENSEMBLE_WEIGHT_MAX),
            );
        }
        table
    })
}
