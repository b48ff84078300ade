//! The controller's configuration: typed, validated once, with the paper's case as the
//! default.
//!
//! [`defaults`] holds one constant per default that is not a number of the paper or the lake
//! (those live in [`crate::constants`]); the ScenarioMPC settings table (its start values and
//! so the XML) and [`ControllerConfig::default`] both read them, so they cannot disagree. The
//! FMU's names, codes and declared ranges of these settings are the table's
//! (`crate::models::scenario_mpc`), not this module's: [`ControllerConfig::validate`] checks the
//! rules that involve several settings.

use serde::{Deserialize, Serialize};

use super::ControllerError;
use crate::constants as k;
pub use crate::forecast::ScenarioModel;
use crate::forecast::{DailyArOptions, InflowModelSettings};
use crate::mpc::{
    scenario_count, LakeGeometry, ProblemConfig, ScenarioBound, SolverSettings, DEFAULT_SOLVER,
};

/// Defaults of the controller's settings that are lario's choices, not the paper's numbers.
pub mod defaults {
    use super::{DemandSource, ScenarioBound, ScenarioModel, Strategy};
    use crate::mpc::{CostForm, DryConstraint};

    /// The paper's strategy.
    pub const STRATEGY: Strategy = Strategy::Scenario;
    /// Refit on every new observation (Algorithm 1 refits at every step).
    pub const RETRAIN_INTERVAL: usize = 1;
    /// Seed of the scenario sampler.
    pub const SEED: u64 = 1;
    /// Clip forecasts and scenarios at 0 m³/s (an inflow cannot be negative).
    pub const CLIP_SCENARIOS: bool = true;
    /// The daily demand table.
    pub const DEMAND_SOURCE: DemandSource = DemandSource::Table;
    /// The paper's norm cost.
    pub const COST_FORM: CostForm = CostForm::Norm;
    /// The paper's closed form for K when it is derived from ε and β.
    pub const SCENARIO_BOUND: ScenarioBound = ScenarioBound::Explicit;
    /// The scenario model (docs/scenarios.md says why).
    pub const SCENARIO_MODEL: ScenarioModel = ScenarioModel::ProphetDailyAr;
    /// Fresh inflow paths per step for the empirical check of the plan (the scenario
    /// strategy; 0 switches the check off).
    pub const TEST_SCENARIOS: usize = 10_000;
    /// Members of the external ensemble (strategy ensemble): one, so that the default is a
    /// valid configuration whatever the strategy.
    pub const ENSEMBLE_MEMBERS: usize = 1;
    /// Own scenarios added to the ensemble: none, the members alone.
    pub const ENSEMBLE_AUGMENT: usize = 0;
    /// No level rows: the paper's formulation.
    pub const DRY_CONSTRAINT: DryConstraint = DryConstraint::None;
    /// No flood rows.
    pub const FLOOD_CONSTRAINT: bool = false;
    /// The training history's window: 0, one calendar year before the start (the paper's
    /// 1999 for a start on 2000-01-01; [`crate::controller::record`]).
    pub const HISTORY_DAYS: usize = 0;
    /// The sop rule's margin above the dry level: operations.md's 2 mm.
    pub const SOP_MARGIN_M: f64 = crate::controller::sop::DEFAULT_MARGIN_M;
    /// The paper's objective, eq. (MPC).
    pub const OBJECTIVE: super::Objective = super::Objective::Paper;
    /// Daily steps after the hourly horizon: none (the paper's 24 hours).
    pub const HORIZON_DAYS: usize = 0;
    /// The terminal target of the operating objective \[m\], its weight and the value of
    /// the level above it: chosen on six training years (1976, 1987, 1993, 2002, 2003, 2005)
    /// with the deterministic twin, as the grid point whose flood days and squared deficit are
    /// furthest below the historical regulation's (the least max of the two ratios);
    /// docs/operating.md gives the grid, the rule and the command.
    pub const TERMINAL_LEVEL_M: f64 = 0.9;
    /// See [`TERMINAL_LEVEL_M`].
    pub const TERMINAL_WEIGHT: f64 = 3e3;
    /// See [`TERMINAL_LEVEL_M`] (not varied in the grid).
    pub const SURPLUS_VALUE: f64 = 100.0;
}

/// The most daily steps the operating objective's horizon may have after the hourly ones.
pub const HORIZON_DAYS_MAX: usize = 60;

/// What a step's plan minimises.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Objective {
    /// The paper's eq. (MPC) over the hourly horizon ([`crate::mpc::problem`]).
    Paper,
    /// The lake's own objectives over the hourly horizon and `horizon_days` daily steps
    /// ([`crate::mpc::operating`]): flood exceedance, squared deficit, dry depth, the
    /// terminal shortfall, with the weights of [`ControllerConfig::operating`].
    Operating,
}

impl Objective {
    /// `"paper"` or `"operating"`.
    pub const fn name(self) -> &'static str {
        match self {
            Objective::Paper => "paper",
            Objective::Operating => "operating",
        }
    }
}

/// Longest horizon H the controller accepts, and the number of `forecast[i]` inputs of the
/// FMU.
pub const HORIZON_MAX: usize = 48;

/// The most members of an external ensemble forecast (strategy ensemble), and the number of
/// `ensemble[m,1..HORIZON_MAX]` input rows and `ensemble_weights[m]` inputs of the FMU.
/// Hydrological services publish ensembles of typically 20 to 50 members (ECMWF's medium-range
/// ensemble has 50 perturbed members); 50 holds them at 50·48 = 2400 scalar inputs.
pub const ENSEMBLE_MEMBERS_MAX: usize = 50;

/// The largest ensemble inflow the controller accepts \[m³/s\] (the declared maximum of the
/// `ensemble[m,h]` inputs): far above any river inflow, so that only a wrong unit or a
/// corrupt value is refused.
pub const ENSEMBLE_INFLOW_MAX_M3S: f64 = crate::constants::FLOW_MAX_M3S;

/// The largest ensemble weight (the declared maximum of `ensemble_weights[m]`): weights are
/// relative, and with this cap the sum of [`ENSEMBLE_MEMBERS_MAX`] of them stays finite.
pub const ENSEMBLE_WEIGHT_MAX: f64 = 1e12;

/// The most own scenarios the ensemble strategy adds to the members: with
/// [`ENSEMBLE_MEMBERS_MAX`] members, K stays within [`SCENARIO_COUNT_MAX`].
pub const ENSEMBLE_AUGMENT_MAX: usize = SCENARIO_COUNT_MAX - ENSEMBLE_MEMBERS_MAX;

/// The most scenarios K per step, fixed or derived from ε and β: the problem type's cap
/// ([`crate::mpc::problem::MAX_SCENARIO_COUNT`]), checked when the controller is built, before
/// the sampler or a backend allocates K·H values.
pub const SCENARIO_COUNT_MAX: usize = crate::mpc::problem::MAX_SCENARIO_COUNT;

/// Where a step's inflow over the horizon comes from (paper §2; Algorithm 1 for `Scenario`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Strategy {
    /// K scenarios sampled from the forecaster (the paper's scenario MPC).
    Scenario,
    /// One path, the daily climatology (paper §2, benchmark 1).
    DeterministicClimatology,
    /// One path, the forecaster's nominal forecast (paper §2, benchmark 3).
    DeterministicForecast,
    /// One path given by the caller each step (the oracle when it is the true future).
    External,
    /// The caller's ensemble forecast: `ensemble_members` weighted members each step, plus
    /// optionally `ensemble_augment` scenarios of the controller's own model (see
    /// [`ControllerConfig::ensemble_augment`] for the weights).
    Ensemble,
    /// The standard operating policy, no forecast and no optimisation
    /// ([`super::sop`]): release the demand while the level stays `sop_margin` above the dry
    /// level, never below the environmental flow, within the release curves. Its plan is the
    /// rule applied over the horizon with the last step's inflow held.
    Sop,
}

impl Strategy {
    /// Every strategy.
    pub const ALL: [Strategy; 6] = [
        Strategy::Scenario,
        Strategy::DeterministicClimatology,
        Strategy::DeterministicForecast,
        Strategy::External,
        Strategy::Ensemble,
        Strategy::Sop,
    ];

    /// The strategy's name, as `lario-cosim` and the reports call it.
    pub const fn name(self) -> &'static str {
        match self {
            Strategy::Scenario => "scenario",
            Strategy::DeterministicClimatology => "deterministic-climatology",
            Strategy::DeterministicForecast => "deterministic-forecast",
            Strategy::External => "external",
            Strategy::Ensemble => "ensemble",
            Strategy::Sop => "sop",
        }
    }

    /// Whether the strategy always needs the forecaster (and so the history); the ensemble
    /// strategy needs it only to augment ([`ControllerConfig::uses_forecaster`]).
    pub fn uses_forecaster(self) -> bool {
        matches!(self, Strategy::Scenario | Strategy::DeterministicForecast)
    }
}

/// Where the demand w over the horizon comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DemandSource {
    /// The daily demand table, by day of the 365-day year.
    Table,
    /// The caller's demand of the step, held over the horizon.
    Input,
}

/// How many scenarios the scenario strategy samples.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ScenarioCount {
    /// Exactly K.
    Fixed(usize),
    /// K from the violation level ε, the confidence β and the horizon, by the chosen bound
    /// ([`crate::mpc::scenario_count()`]).
    FromGuarantee {
        /// ε.
        epsilon: f64,
        /// β.
        beta: f64,
        /// The bound.
        bound: ScenarioBound,
    },
}

impl ScenarioCount {
    /// K for a number of decision variables d: the horizon H, or 2H with the flood rows on
    /// ([`ControllerConfig::decision_variables`]).
    pub fn resolve(self, decision_variables: usize) -> Result<usize, ControllerError> {
        match self {
            ScenarioCount::Fixed(k) => {
                check(
                    (1..=SCENARIO_COUNT_MAX).contains(&k),
                    "scenario_count",
                    k,
                    &format!("1 to {SCENARIO_COUNT_MAX} (0 derives K from epsilon and beta)"),
                )?;
                Ok(k)
            }
            ScenarioCount::FromGuarantee {
                epsilon,
                beta,
                bound,
            } => {
                let k = scenario_count(epsilon, beta, decision_variables, bound)
                    .map_err(|e| ControllerError::Setup(format!("scenario count: {e}")))?;
                if k > SCENARIO_COUNT_MAX {
                    return Err(ControllerError::Setup(format!(
                        "parameters epsilon = {epsilon} and beta = {beta} with {decision_variables} \
                         decision variables give K = {k} scenarios, more than the {SCENARIO_COUNT_MAX} \
                         supported; raise epsilon or beta, or set scenario_count"
                    )));
                }
                Ok(k)
            }
        }
    }
}

/// Everything the controller is built from, apart from its tables and history.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ControllerConfig {
    /// The strategy.
    pub strategy: Strategy,
    /// Horizon H \[steps\], 1 to [`HORIZON_MAX`].
    pub horizon_steps: usize,
    /// K, or the rule that derives it.
    pub scenario_count: ScenarioCount,
    /// Seed of the scenario sampler; each step draws from the seed and its step index.
    pub seed: u64,
    /// The step-invariant problem: Δt (the control step), release bounds, s_min and s_max,
    /// c, λ and the cost form.
    pub problem: ProblemConfig,
    /// Turns the measured level into the storage s_0, and storages back into levels.
    pub lake: LakeGeometry,
    /// The scenario model of the strategies that use a forecaster.
    pub scenario_model: ScenarioModel,
    /// Refit the `prophet-hourly` forecaster every N new observations (≥ 1);
    /// `prophet-daily-ar` refits on every completed day.
    pub retrain_interval: usize,
    /// Clip `prophet-hourly`'s forecasts and scenarios at 0 m³/s (`prophet-daily-ar`'s are
    /// positive by construction).
    pub clip_scenarios: bool,
    /// Where the demand comes from.
    pub demand_source: DemandSource,
    /// FMI time 0 [s since 1970-01-01 UTC].
    pub start_epoch_s: f64,
    /// Backend name (one of [`crate::mpc::SOLVER_NAMES`]; checked when the controller builds
    /// it).
    pub solver: String,
    /// Backend settings.
    pub solver_settings: SolverSettings,
    /// Fresh inflow paths per step for the empirical check of the scenario strategy's plan
    /// (0: no check).
    pub test_scenarios: usize,
    /// β of the a-posteriori violation level and of the check's Clopper–Pearson bound (the
    /// FMU's `beta`).
    pub beta: f64,
    /// Members M of the external ensemble used each step (strategy ensemble), 1 to
    /// [`ENSEMBLE_MEMBERS_MAX`] (the FMU's `ensemble_members`).
    pub ensemble_members: usize,
    /// Scenarios A of the controller's own scenario model added to the M members (strategy
    /// ensemble; 0, the default, plans on the members alone). The weight rule: the members
    /// keep their relative weights and share M/(M + A) of the total, each own scenario gets
    /// 1/(M + A), i.e. an own scenario weighs as much as an average member. The FMU's
    /// `ensemble_augment`.
    pub ensemble_augment: usize,
    /// The training history's window before the start day: 0 for one calendar year, else
    /// that many days, at most [`super::record::HISTORY_DAYS_MAX`] (the FMU's
    /// `history_days`; [`super::record`]).
    pub history_days: usize,
    /// The `sop` strategy's margin above the dry level \[m\] (the FMU's `sop_margin`; its
    /// range is declared there).
    pub sop_margin_m: f64,
    /// What the plan minimises (the FMU's `objective`).
    pub objective: Objective,
    /// Daily steps after the hourly horizon, 0 to [`HORIZON_DAYS_MAX`] (the operating
    /// objective; the FMU's `horizon_days`).
    pub horizon_days: usize,
    /// The operating objective's weights and terminal target (its surrogate margin as
    /// [`crate::objectives::OperatingObjective`]'s default).
    pub operating: crate::objectives::OperatingObjective,
    /// The operating objective's value of the final level above its target, per m (the FMU's
    /// `surplus_value`; [`crate::mpc::operating::OperatingProblem::surplus_value`]).
    pub surplus_value: f64,
}

impl Default for ControllerConfig {
    /// The paper's case: scenario strategy, H = 24, K = 380, Lake Como, from 2000-01-01.
    fn default() -> Self {
        ControllerConfig {
            strategy: defaults::STRATEGY,
            horizon_steps: k::HORIZON_STEPS,
            scenario_count: ScenarioCount::Fixed(k::SCENARIO_COUNT),
            seed: defaults::SEED,
            problem: ProblemConfig::default(),
            lake: LakeGeometry::LAKE_COMO,
            scenario_model: defaults::SCENARIO_MODEL,
            retrain_interval: defaults::RETRAIN_INTERVAL,
            clip_scenarios: defaults::CLIP_SCENARIOS,
            demand_source: defaults::DEMAND_SOURCE,
            start_epoch_s: crate::time::parse_timestamp(k::PAPER_CASE_START)
                .map(crate::time::epoch_seconds)
                .unwrap_or(0.0),
            solver: DEFAULT_SOLVER.to_string(),
            solver_settings: SolverSettings::DEFAULT,
            test_scenarios: defaults::TEST_SCENARIOS,
            beta: k::SCENARIO_BETA,
            ensemble_members: defaults::ENSEMBLE_MEMBERS,
            ensemble_augment: defaults::ENSEMBLE_AUGMENT,
            history_days: defaults::HISTORY_DAYS,
            sop_margin_m: defaults::SOP_MARGIN_M,
            objective: defaults::OBJECTIVE,
            horizon_days: defaults::HORIZON_DAYS,
            operating: crate::objectives::OperatingObjective {
                terminal_weight: defaults::TERMINAL_WEIGHT,
                ..crate::objectives::OperatingObjective::with_terminal_level(
                    defaults::TERMINAL_LEVEL_M,
                )
            },
            surplus_value: defaults::SURPLUS_VALUE,
        }
    }
}

/// `Ok` if `condition`, else the error naming the parameter, its value and the rule.
pub(crate) fn check(
    condition: bool,
    name: &str,
    value: impl std::fmt::Display,
    rule: &str,
) -> Result<(), ControllerError> {
    if condition {
        Ok(())
    } else {
        Err(ControllerError::Parameter {
            name: name.to_string(),
            value: value.to_string(),
            rule: rule.to_string(),
        })
    }
}

impl ControllerConfig {
    /// The decision variables d of the scenario bound: the horizon H for the plan, and 2H when
    /// the flood rows are on (the guarantee is then on both envelopes; `crate::mpc::guarantee`).
    pub fn decision_variables(&self) -> usize {
        let sides = if self.problem.dry_constraint.is_on() && self.problem.flood_constraint {
            2
        } else {
            1
        };
        sides * self.horizon_steps
    }

    /// Whether this configuration needs the forecaster (and so the history): the strategies
    /// that always do, and the ensemble strategy when it augments the members.
    pub fn uses_forecaster(&self) -> bool {
        self.strategy.uses_forecaster()
            || (self.strategy == Strategy::Ensemble && self.ensemble_augment > 0)
    }

    /// Checks the rules that involve several settings; a setting's own range is declared and
    /// checked where the setting is declared (the ScenarioMPC settings table), and the sizes
    /// the controller allocates from are capped by [`ControllerConfig::check_capacity`]. The
    /// problem's thresholds and bounds are checked in storage and flow units.
    pub fn validate(&self) -> Result<(), ControllerError> {
        let p = &self.problem;
        check(
            !p.flood_constraint || p.dry_constraint.is_on(),
            "flood_constraint",
            p.flood_constraint,
            "needs dry_constraint scenario or soft-scenario",
        )?;
        check(
            p.storage_min_m3 < p.storage_max_m3,
            "dry_level",
            self.lake.level_m(p.storage_min_m3),
            "below flood_level",
        )?;
        check(
            p.storage_min_m3 >= 0.0,
            "dry_level",
            self.lake.level_m(p.storage_min_m3),
            "at or above h0",
        )?;
        check(
            p.release_min_m3s <= p.release_max_m3s,
            "release_max",
            p.release_max_m3s,
            "at least release_min",
        )?;
        if self.objective == Objective::Operating {
            self.operating
                .check()
                .map_err(|e| ControllerError::Setup(format!("the operating objective: {e}")))?;
        }
        check(
            self.horizon_days == 0 || self.objective == Objective::Operating,
            "horizon_days",
            self.horizon_days,
            "0 unless objective = operating (the paper's problem is hourly)",
        )?;
        check(
            self.horizon_days == 0
                || !matches!(self.strategy, Strategy::External | Strategy::Ensemble),
            "horizon_days",
            self.horizon_days,
            "0 for strategies external and ensemble (their inputs cover the hourly horizon only)",
        )?;
        check(
            !(self.objective == Objective::Operating && self.strategy == Strategy::Ensemble),
            "objective",
            self.objective.name(),
            "paper with strategy ensemble (the operating objective does not weigh ensemble members yet)",
        )?;
        let per_day = crate::time::SECONDS_PER_DAY / p.dt_s;
        check(
            self.horizon_days == 0 || (per_day.fract() == 0.0 && per_day >= 1.0),
            "horizon_days",
            self.horizon_days,
            "0 unless the control step divides a day",
        )?;
        Ok(())
    }

    /// The sizes the controller allocates and indexes from, whoever built the configuration:
    /// the horizon (at most the [`HORIZON_MAX`] values of an external forecast), the ensemble's
    /// members and own scenarios (their caps keep K within [`SCENARIO_COUNT_MAX`]), and a
    /// positive control step and refit interval.
    pub fn check_capacity(&self) -> Result<(), ControllerError> {
        check(
            (1..=HORIZON_MAX).contains(&self.horizon_steps),
            "horizon",
            self.horizon_steps,
            &format!("1 to {HORIZON_MAX}"),
        )?;
        check(
            (1..=ENSEMBLE_MEMBERS_MAX).contains(&self.ensemble_members),
            "ensemble_members",
            self.ensemble_members,
            &format!("1 to {ENSEMBLE_MEMBERS_MAX}"),
        )?;
        check(
            self.ensemble_augment <= ENSEMBLE_AUGMENT_MAX,
            "ensemble_augment",
            self.ensemble_augment,
            &format!("0 to {ENSEMBLE_AUGMENT_MAX}"),
        )?;
        check(
            self.problem.dt_s.is_finite() && self.problem.dt_s > 0.0,
            "control_step",
            self.problem.dt_s,
            "> 0",
        )?;
        check(
            self.horizon_days <= HORIZON_DAYS_MAX,
            "horizon_days",
            self.horizon_days,
            &format!("0 to {HORIZON_DAYS_MAX}"),
        )?;
        check(
            self.history_days <= super::record::HISTORY_DAYS_MAX,
            "history_days",
            self.history_days,
            &format!(
                "0 (one calendar year) to {}",
                super::record::HISTORY_DAYS_MAX
            ),
        )?;
        check(
            self.test_scenarios <= SCENARIO_COUNT_MAX,
            "test_scenarios",
            self.test_scenarios,
            &format!("0 to {SCENARIO_COUNT_MAX} (the fresh scenarios are one scenario buffer)"),
        )?;
        check(
            self.retrain_interval >= 1,
            "retrain_interval",
            self.retrain_interval,
            ">= 1",
        )?;
        Ok(())
    }

    /// The forecaster's options: Prophet's model (spec §8) with the refit interval and the
    /// clipping of this configuration.
    pub fn forecaster_options(&self) -> crate::forecast::ForecasterOptions {
        crate::forecast::ForecasterOptions {
            retrain_interval: self.retrain_interval,
            lower_bound: self.clip_scenarios.then_some(0.0),
            ..crate::forecast::ForecasterOptions::default()
        }
    }

    /// The scenario model and the options of both models.
    pub fn inflow_model_settings(&self) -> InflowModelSettings {
        InflowModelSettings {
            model: self.scenario_model,
            hourly: self.forecaster_options(),
            daily: DailyArOptions::default(),
            seasonal: None,
        }
    }
}
