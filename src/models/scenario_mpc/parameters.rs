//! The ScenarioMPC parameters as the importer sets them, and their translation into the
//! controller's configuration, checked when initialization ends.

use super::*;

/// The parameters as the importer set them (checked when leaving initialization mode).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(super) struct Parameters {
    pub(super) strategy: i32,
    pub(super) horizon: i32,
    pub(super) scenario_count: i32,
    pub(super) epsilon: f64,
    pub(super) beta: f64,
    pub(super) scenario_bound: i32,
    pub(super) storage_weight: f64,
    pub(super) demand_weight: f64,
    pub(super) cost_form: i32,
    pub(super) dry_level_m: f64,
    pub(super) flood_level_m: f64,
    pub(super) area_m2: f64,
    pub(super) h0_m: f64,
    pub(super) release_min_m3s: f64,
    pub(super) release_max_m3s: f64,
    pub(super) retrain_interval: i32,
    pub(super) seed: i32,
    pub(super) scenario_model: String,
    pub(super) clip_scenarios: bool,
    pub(super) demand_source: i32,
    pub(super) start_date: String,
    pub(super) history_file: String,
    pub(super) climatology_file: String,
    pub(super) demand_file: String,
    pub(super) solver: String,
    pub(super) solver_tolerance: f64,
    pub(super) solver_max_iterations: i32,
    pub(super) step_time_limit_s: f64,
    pub(super) dry_constraint: String,
    pub(super) flood_constraint: bool,
    pub(super) test_scenarios: i32,
    #[serde(default = "default_members")]
    pub(super) members: i32,
    #[serde(default)]
    pub(super) ensemble_augment: i32,
}

pub(super) fn default_members() -> i32 {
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
pub(super) fn check(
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
    pub(super) fn to_config(&self) -> Result<ControllerConfig, ControllerError> {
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
