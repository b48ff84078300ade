//! The three control strategies of the paper (Section 2), as plain functions that build the
//! step's [`ScenarioProblem`]. They differ only in the inflow they plan for:
//! - [`scenario_problem`]: K scenarios from the forecaster (the paper's scenario MPC);
//! - [`deterministic_problem`]: one forecast, the climatology (daily cyclostationary mean)
//!   or the forecaster's nominal forecast ([`ForecastKind`]);
//! - [`oracle_problem`]: the true future inflow.
//!
//! The deterministic and oracle problems are the K = 1 case of the same problem and go to the
//! same solver.

use serde::{Deserialize, Serialize};

use super::{CostForm, MpcError, ScenarioProblem};
use crate::constants;

/// Storage \[m³\] at a lake level \[m\]: s = A·(h − h0), the constant-area relation of the Lake
/// Como model (lake-como-model.md §3.2; MG `src/lakecomo.cpp` l.26-36).
pub fn storage_from_level_m3(level_m: f64) -> f64 {
    constants::LAKE_AREA_M2 * (level_m - constants::LAKE_H0_M)
}

/// Everything in a step's problem that does not change from step to step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ControllerConfig {
    /// Step Δt \[s\].
    pub dt_s: f64,
    /// Release bounds \[m³/s\].
    pub release_min_m3s: f64,
    /// Release bounds \[m³/s\].
    pub release_max_m3s: f64,
    /// Storage at the dry threshold \[m³\].
    pub storage_min_m3: f64,
    /// Storage at the flood threshold \[m³\].
    pub storage_max_m3: f64,
    /// Storage weight c.
    pub c: f64,
    /// Demand weight λ.
    pub lambda: f64,
    /// Cost form.
    pub cost: CostForm,
}

impl Default for ControllerConfig {
    /// The paper's Lake Como case: Δt = 3600 s, u ∈ [0, 491.61] m³/s, s_min and s_max at
    /// the dry (−0.2 m) and flood (1.24 m) levels, c = 1e-4, λ = 1, norm cost (sources in
    /// [`crate::constants`]).
    fn default() -> Self {
        ControllerConfig {
            dt_s: constants::CONTROL_STEP_S,
            release_min_m3s: constants::RELEASE_MIN_M3S,
            release_max_m3s: constants::RELEASE_MAX_M3S,
            storage_min_m3: storage_from_level_m3(constants::DRY_LEVEL_M),
            storage_max_m3: storage_from_level_m3(constants::FLOOD_LEVEL_M),
            c: constants::STORAGE_WEIGHT_C,
            lambda: constants::DEMAND_WEIGHT_LAMBDA,
            cost: CostForm::Norm,
        }
    }
}

/// The strategy a controller runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Strategy {
    /// K forecaster scenarios.
    Scenario,
    /// One forecast.
    Deterministic(ForecastKind),
    /// The true future inflow.
    Oracle,
}

/// The single forecast of the deterministic strategy.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ForecastKind {
    /// The daily cyclostationary mean inflow (paper §2, benchmark 1).
    Climatology,
    /// The forecaster's nominal forecast (paper §2, benchmark 3).
    Nominal,
}

fn build(
    config: &ControllerConfig,
    storage0_m3: f64,
    demand_m3s: &[f64],
    scenarios_m3s: Vec<Vec<f64>>,
) -> Result<ScenarioProblem, MpcError> {
    let problem = ScenarioProblem {
        storage0_m3,
        dt_s: config.dt_s,
        scenarios_m3s,
        demand_m3s: demand_m3s.to_vec(),
        release_min_m3s: config.release_min_m3s,
        release_max_m3s: config.release_max_m3s,
        storage_min_m3: config.storage_min_m3,
        storage_max_m3: config.storage_max_m3,
        c: config.c,
        lambda: config.lambda,
        cost: config.cost,
    };
    problem.validate()?;
    Ok(problem)
}

/// The scenario strategy's problem: plan against all K scenarios (each H inflows \[m³/s\]).
pub fn scenario_problem(
    config: &ControllerConfig,
    storage0_m3: f64,
    demand_m3s: &[f64],
    scenarios_m3s: Vec<Vec<f64>>,
) -> Result<ScenarioProblem, MpcError> {
    build(config, storage0_m3, demand_m3s, scenarios_m3s)
}

/// The deterministic strategy's problem: plan against one forecast (H inflows \[m³/s\]),
/// the climatology or the nominal forecast. K = 1.
pub fn deterministic_problem(
    config: &ControllerConfig,
    storage0_m3: f64,
    demand_m3s: &[f64],
    forecast_m3s: &[f64],
) -> Result<ScenarioProblem, MpcError> {
    build(config, storage0_m3, demand_m3s, vec![forecast_m3s.to_vec()])
}

/// The oracle strategy's problem: plan against the inflow that will actually happen
/// (H values \[m³/s\]). K = 1.
pub fn oracle_problem(
    config: &ControllerConfig,
    storage0_m3: f64,
    demand_m3s: &[f64],
    true_inflow_m3s: &[f64],
) -> Result<ScenarioProblem, MpcError> {
    build(
        config,
        storage0_m3,
        demand_m3s,
        vec![true_inflow_m3s.to_vec()],
    )
}
