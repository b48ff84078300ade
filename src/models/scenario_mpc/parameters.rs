//! The ScenarioMPC settings, one line each ([`crate::settings!`]): the parameter struct,
//! its value references, its rows of the variable table, get/set, the range checks and the
//! initial unknowns each setting feeds all come from this table. Below it, their translation
//! into the controller's configuration. To add a setting: one line here, then its use in
//! [`Parameters::to_config`] and the controller.

use super::enums::Solver;
use super::*;
use crate::controller::record::HISTORY_DAYS_MAX;
use crate::controller::{Objective, HORIZON_DAYS_MAX};
use crate::objectives::defaults as objective_defaults;

const M3S: Option<&str> = Some("m3/s");
const M: Option<&str> = Some("m");
const M2: Option<&str> = Some("m2");
const S: Option<&str> = Some("s");
const SOLVER: SolverSettings = SolverSettings::DEFAULT;
const TOLERANCE_RANGE: (f64, f64) = SolverSettings::TOLERANCE_RANGE;

crate::settings! {
    /// The parameters as the importer set them (checked when Initialization Mode ends).
    pub struct Parameters;
    /// Value references of the parameters (FMI 2.0: unique per base type, Enumerations sharing
    /// the Integers').
    pub mod pvr;
    /// The ScenarioMPC's initial unknowns that depend on fewer settings than every one (every
    /// other output comes from the first plan, which reads them all).
    pub enum InitialGroup {
        /// The scenario count K of the first plan, `scenarios_used`.
        K,
    }
    // name (CONST = vr): kind = start, bounds, unit, variability, structural?, feeds, "description";
    strategy (STRATEGY = 0): Strategy = defaults::STRATEGY, -, None, Fixed, plain, [K], "Where the inflow over the horizon comes from (the oracle is external fed the true future)";
    horizon (HORIZON = 1): Integer = k::HORIZON_STEPS as i32, [1, HORIZON_MAX], None, Fixed, structural, [K], "Prediction horizon H [steps]";
    scenario_count (SCENARIO_COUNT = 2): Integer = k::SCENARIO_COUNT as i32, [0, SCENARIO_COUNT_MAX], None, Fixed, plain, [K], "K; 0 derives K from epsilon and beta";
    epsilon (EPSILON = 30): Real = k::SCENARIO_EPSILON, [1e-9, 0.999999], None, Fixed, plain, [K], "Tolerated violation level, used when scenario_count = 0";
    beta (BETA = 31): Real = k::SCENARIO_BETA, [1e-300, 0.999999], None, Fixed, plain, [K], "Confidence parameter: of K when scenario_count = 0, of epsilon_posterior and of the test's upper bound";
    scenario_bound (SCENARIO_BOUND = 5): ScenarioBound = defaults::SCENARIO_BOUND, -, None, Fixed, plain, [K], "How K follows from epsilon and beta when scenario_count = 0";
    storage_weight (STORAGE_WEIGHT = 32): Real = k::STORAGE_WEIGHT_C, [0, 1e6], None, Fixed, plain, [], "c, weight of the storage terms";
    demand_weight (DEMAND_WEIGHT = 33): Real = k::DEMAND_WEIGHT_LAMBDA, [0, 1e6], None, Fixed, plain, [], "lambda, weight of the demand term";
    cost_form (COST_FORM = 6): CostForm = defaults::COST_FORM, -, None, Fixed, plain, [], "Norms (paper eq. MPC) or squared norms (eq. 1/3)";
    dry_level (DRY_LEVEL = 34): Real = k::DRY_LEVEL_M, [-10, 10], M, Fixed, plain, [], "Dry level behind s_min";
    flood_level (FLOOD_LEVEL = 35): Real = k::FLOOD_LEVEL_M, [-10, 10], M, Fixed, plain, [], "Flood level behind s_max";
    area (AREA = 36): Real = k::LAKE_AREA_M2, [1, 1e12], M2, Fixed, plain, [], "Lake surface, to turn levels into storages";
    h0 (H0 = 37): Real = k::LAKE_H0_M, [-10, 10], M, Fixed, plain, [], "Level of zero storage";
    release_min (RELEASE_MIN = 38): Real = k::RELEASE_MIN_M3S, [0, 1e5], M3S, Fixed, plain, [], "Lower release bound u_min";
    sop_margin (SOP_MARGIN = 42): Real = defaults::SOP_MARGIN_M, [0, 10], M, Fixed, plain, [], "Strategy sop: the margin above dry_level the rule keeps the level at";
    release_max (RELEASE_MAX = 39): Real = k::RELEASE_MAX_M3S, [0, 1e5], M3S, Fixed, plain, [], "Upper release bound u_max";
    retrain_interval (RETRAIN_INTERVAL = 4): Integer = defaults::RETRAIN_INTERVAL as i32, [1, 100000], None, Fixed, plain, [], "Refit the forecaster every N new observations";
    seed (SEED = 3): Integer = defaults::SEED as i32, [0, i32::MAX], None, Fixed, plain, [], "Seed of the scenario sampler (each step draws from seed and step index)";
    clip_scenarios (CLIP_SCENARIOS = 0): Boolean = defaults::CLIP_SCENARIOS, -, None, Fixed, plain, [], "Clip forecasts and scenarios at 0 (an inflow cannot be negative)";
    demand_source (DEMAND_SOURCE = 7): DemandSource = defaults::DEMAND_SOURCE, -, None, Fixed, plain, [], "The daily demand table or the demand input";
    start_date (START_DATE = 0): String = k::PAPER_CASE_START, -, None, Fixed, plain, [], "Calendar time of FMI time 0 (ISO 8601)";
    history_file (HISTORY_FILE = 1): String = resource_files::HISTORY, -, None, Fixed, plain, [], "Inflow record in resources/ (timestamp,value; daily values are held hourly): the forecaster is fitted on its rows in the history_days before the start day";
    history_days (HISTORY_DAYS = 12): Integer = defaults::HISTORY_DAYS as i32, [0, HISTORY_DAYS_MAX as i32], None, Fixed, plain, [], "Days of history_file before the start day the forecaster is fitted on; 0: one calendar year (the paper's)";
    climatology_file (CLIMATOLOGY_FILE = 2): String = "", -, None, Fixed, plain, [], "Daily climatology in resources/: 365 values, day 1 to 365; empty: the day-of-year mean of history_file over 1946-1999 less the simulated years";
    demand_file (DEMAND_FILE = 3): String = resource_files::DEMAND, -, None, Fixed, plain, [], "Daily demand table in resources/: 365 values, day 1 to 365";
    solver (SOLVER = 9): Solver = Solver::default_backend(), -, None, Fixed, plain, [], "Solver backend of the scenario problem";
    solver_tolerance (SOLVER_TOLERANCE = 40): Real = SOLVER.tolerance, [TOLERANCE_RANGE.0, TOLERANCE_RANGE.1], None, Fixed, plain, [], "Interior-point tolerance";
    solver_max_iterations (SOLVER_MAX_ITERATIONS = 8): Integer = SOLVER.max_iterations as i32, [1, 100000], None, Fixed, plain, [], "Interior-point iteration limit (1 forces the fallback)";
    step_time_limit (STEP_TIME_LIMIT = 41): Real = SOLVER.time_limit_s, [1e-6, 1e9], S, Fixed, plain, [], "Solver wall-time limit per step";
    scenario_model (SCENARIO_MODEL = 10): ScenarioModel = defaults::SCENARIO_MODEL, -, None, Fixed, plain, [], "Scenario model of the scenario and deterministic-forecast strategies";
    dry_constraint (DRY_CONSTRAINT = 11): DryConstraint = defaults::DRY_CONSTRAINT, -, None, Fixed, plain, [K], "Storage above dry_level at every hour in every scenario";
    flood_constraint (FLOOD_CONSTRAINT = 10): Boolean = defaults::FLOOD_CONSTRAINT, -, None, Fixed, plain, [K], "Also storage below flood_level in every scenario, in the mode of dry_constraint (which must be on)";
    test_scenarios (TEST_SCENARIOS = 60): Integer = defaults::TEST_SCENARIOS as i32, [0, TEST_SCENARIOS_MAX], None, Fixed, plain, [], "Fresh scenarios per step for the empirical check of the plan (scenario strategy; 0 switches it off)";
    ensemble_members (ENSEMBLE_MEMBERS = 70): Integer = defaults::ENSEMBLE_MEMBERS as i32, [1, ENSEMBLE_MEMBERS_MAX], None, Fixed, structural, [K], "Members M of the external ensemble used (strategy ensemble): ensemble[1..M,1..H] with ensemble_weights[1..M]";
    objective (OBJECTIVE = 13): Objective = defaults::OBJECTIVE, -, None, Fixed, plain, [], "What the plan minimises: the paper's eq. (MPC) or the lake's operating objectives (flood, squared deficit, dry depth, terminal shortfall)";
    horizon_days (HORIZON_DAYS = 14): Integer = defaults::HORIZON_DAYS as i32, [0, HORIZON_DAYS_MAX as i32], None, Fixed, plain, [], "Objective operating: daily steps after the hourly horizon (0 with objective paper)";
    flood_weight (FLOOD_WEIGHT = 43): Real = objective_defaults::FLOOD_WEIGHT, [0, 1e12], None, Fixed, plain, [], "Objective operating: w_f, per m of mean daily level above flood_level";
    deficit_weight (DEFICIT_WEIGHT = 44): Real = objective_defaults::DEFICIT_WEIGHT, [0, 1e12], None, Fixed, plain, [], "Objective operating: w_i, per (m3/s)2 of mean daily squared deficit";
    dry_weight (DRY_WEIGHT = 45): Real = objective_defaults::DRY_WEIGHT, [0, 1e12], None, Fixed, plain, [], "Objective operating: w_dry, per m of mean daily depth below dry_level";
    terminal_weight (TERMINAL_WEIGHT = 46): Real = defaults::TERMINAL_WEIGHT, [0, 1e12], None, Fixed, plain, [], "Objective operating: w_T, per m of level below terminal_level at the horizon's end";
    terminal_level (TERMINAL_LEVEL = 47): Real = defaults::TERMINAL_LEVEL_M, [-10, 10], M, Fixed, plain, [], "Objective operating: the level the plan values the water up to at the horizon's end";
    surplus_value (SURPLUS_VALUE = 48): Real = defaults::SURPLUS_VALUE, [0, 1e12], None, Fixed, plain, [], "Objective operating: the value per m of the level above terminal_level at the horizon's end (below it, terminal_weight more)";
    ensemble_augment (ENSEMBLE_AUGMENT = 71): Integer = defaults::ENSEMBLE_AUGMENT as i32, [0, ENSEMBLE_AUGMENT_MAX], None, Fixed, plain, [K], "Own scenarios added to the ensemble members (strategy ensemble): the members share M/(M+A) of the weight, each own scenario has 1/(M+A)";
}

/// The most fresh scenarios of the empirical check per step (the declared maximum of
/// `test_scenarios`): the most scenarios a problem may have ([`SCENARIO_COUNT_MAX`]), the
/// cap the check's scenario buffer is held to, so the declared maximum is the one enforced
/// and a larger value is refused naming `test_scenarios` when Initialization Mode ends.
pub const TEST_SCENARIOS_MAX: usize = SCENARIO_COUNT_MAX;

impl Parameters {
    /// The settings whose value `scenarios_used` depends on in Initialization Mode.
    pub fn scenario_count_settings() -> Vec<&'static str> {
        Parameters::feeding(InitialGroup::K)
    }

    /// The controller's configuration: levels turned into storages, K into its rule; the
    /// declared ranges are checked first ([`Parameters::check_ranges`]), the rules between
    /// settings by [`ControllerConfig::validate`].
    pub(super) fn to_config(&self) -> Result<ControllerConfig, ControllerError> {
        self.check_ranges().map_err(ControllerError::Setup)?;
        let start = parse_timestamp(&self.start_date)
            .map_err(|e| ControllerError::Setup(format!("parameter start_date: {e}")))?;
        let lake = LakeGeometry {
            area_m2: self.area,
            h0_m: self.h0,
        };
        let config = ControllerConfig {
            strategy: self.strategy,
            horizon_steps: self.horizon as usize,
            scenario_count: if self.scenario_count > 0 {
                ScenarioCount::Fixed(self.scenario_count as usize)
            } else {
                ScenarioCount::FromGuarantee {
                    epsilon: self.epsilon,
                    beta: self.beta,
                    bound: self.scenario_bound,
                }
            },
            seed: self.seed as u64,
            problem: ProblemConfig {
                dt_s: k::CONTROL_STEP_S,
                release_min_m3s: self.release_min,
                release_max_m3s: self.release_max,
                storage_min_m3: lake.storage_m3(self.dry_level),
                storage_max_m3: lake.storage_m3(self.flood_level),
                c: self.storage_weight,
                lambda: self.demand_weight,
                cost: self.cost_form,
                dry_constraint: self.dry_constraint,
                flood_constraint: self.flood_constraint,
            },
            lake,
            scenario_model: self.scenario_model,
            retrain_interval: self.retrain_interval as usize,
            clip_scenarios: self.clip_scenarios,
            demand_source: self.demand_source,
            start_epoch_s: epoch_seconds(start),
            solver: self.solver.name().to_string(),
            solver_settings: SolverSettings {
                tolerance: self.solver_tolerance,
                max_iterations: self.solver_max_iterations as u32,
                time_limit_s: self.step_time_limit,
                ..SolverSettings::DEFAULT
            },
            test_scenarios: self.test_scenarios as usize,
            beta: self.beta,
            ensemble_members: self.ensemble_members as usize,
            ensemble_augment: self.ensemble_augment as usize,
            history_days: self.history_days as usize,
            sop_margin_m: self.sop_margin,
            objective: self.objective,
            horizon_days: self.horizon_days as usize,
            operating: crate::objectives::OperatingObjective {
                flood_weight: self.flood_weight,
                deficit_weight: self.deficit_weight,
                dry_weight: self.dry_weight,
                terminal_weight: self.terminal_weight,
                ..crate::objectives::OperatingObjective::with_terminal_level(self.terminal_level)
            },
            surplus_value: self.surplus_value,
        };
        config.validate()?;
        Ok(config)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::models::settings_checks;

    #[test]
    fn every_setting_round_trips_through_get_and_set_by_its_value_reference() {
        let rows = Parameters::rows();
        assert!(rows.len() >= 30, "{}", rows.len());
        settings_checks::every_setting_round_trips::<ScenarioMpc>(&rows);
    }

    #[test]
    fn every_setting_appears_in_both_xmls_with_its_bounds() {
        let entry = crate::models::by_identifier("ScenarioMPC").unwrap();
        settings_checks::every_setting_appears_in_both_xmls(entry, &Parameters::rows());
    }

    #[test]
    fn the_solver_tolerance_is_declared_with_the_solvers_one_range() {
        let rows = Parameters::rows();
        let row = rows.iter().find(|v| v.name == "solver_tolerance").unwrap();
        let (min, max) = SolverSettings::TOLERANCE_RANGE;
        assert_eq!((row.min, row.max), (Some(min), Some(max)));
        // What the table lets through, the backends take, at both ends.
        for tolerance in [min, max] {
            let p = Parameters {
                solver_tolerance: tolerance,
                ..Parameters::default()
            };
            let config = p.to_config().unwrap();
            assert!(config.solver_settings.validate().is_ok(), "{tolerance}");
        }
    }

    #[test]
    fn a_setting_out_of_its_declared_range_is_named() {
        let mut p = Parameters::default();
        assert!(p.check_ranges().is_ok());
        p.solver_tolerance = 0.5;
        let err = p.check_ranges().unwrap_err();
        assert!(
            err.contains("solver_tolerance = 0.5") && err.contains("0.1"),
            "{err}"
        );
        let p = Parameters {
            ensemble_members: 0,
            ..Parameters::default()
        };
        assert!(p
            .to_config()
            .unwrap_err()
            .to_string()
            .contains("ensemble_members = 0"));
    }

    #[test]
    fn k_depends_on_the_level_rows_and_the_ensemble() {
        let k = Parameters::scenario_count_settings();
        for name in [
            "strategy",
            "horizon",
            "scenario_count",
            "epsilon",
            "beta",
            "scenario_bound",
            "ensemble_members",
            "ensemble_augment",
            "dry_constraint",
            "flood_constraint",
        ] {
            assert!(k.contains(&name), "{name}");
        }
        assert_eq!(k.len(), 10, "{k:?}");
        // The model declares exactly that list for scenarios_used, and every input and
        // parameter for the outputs of the first plan.
        let declared = ScenarioMpc::dependencies();
        let of = |name: &str| &declared.iter().find(|d| d.output == name).unwrap().initial;
        assert_eq!(of("scenarios_used"), &k);
        let knowns = variable_table()
            .iter()
            .filter(|v| matches!(v.causality, Input | Parameter))
            .count();
        assert_eq!(of("release_decision").len(), knowns);
        assert!(of("release_decision").contains(&"storage_weight"));
    }
}
