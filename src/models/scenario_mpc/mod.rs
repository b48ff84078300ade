//! The ScenarioMPC FMU: the paper's controller (Algorithm 1,
//! [`crate::controller::Controller`]) as a co-simulation slave. This file maps the FMU's
//! variables to the controller and does nothing else: the settings table (parameters, their
//! checks and their value references) is in [`parameters`], its Enumerations in [`enums`], the
//! rest of the variable table in [`variables`], the step and the getters and setters here.
//!
//! Each `fmi2DoStep(t, h)` is one [`Controller::advance`]: the controller keeps its own clock
//! and plans at every multiple of the control step Δt from the first communication point
//! that falls in [t, t + h), whatever h is (up to 744 plans per step), with the inputs held,
//! and holds its decision in between (`plan_time` says which plan `release_decision` comes
//! from). With h = Δt: the `inflow` input (the mean over [t − h, t)) goes into the history, the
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
use crate::controller::record::{record_climatology, SimulatedYears};
use crate::controller::{
    defaults, Controller, ControllerConfig, ControllerData, ControllerError, DayOfYearTable,
    DemandSource, EnsembleInput, ScenarioCount, ScenarioModel, StepInput, StepReport, Strategy,
    ENSEMBLE_AUGMENT_MAX, ENSEMBLE_INFLOW_MAX_M3S, ENSEMBLE_MEMBERS_MAX, ENSEMBLE_WEIGHT_MAX,
    SCENARIO_COUNT_MAX,
};
use crate::data::parse_day_of_year_table;
use crate::fmi::model::{
    var, Causality::*, Dependencies, Fmi2Variant, FmuModel, Log, ModelInfo, Resources, Start,
    StepOutcome, Variability::*, Variable,
};
use crate::fmi::settings::FmuEnum;
use crate::forecast::csv::parse_history_csv;
use crate::forecast::history::format_epoch_s;
use crate::forecast::{ForecastError, History};
use crate::mpc::{
    CostForm, DryConstraint, LakeGeometry, PlanStatus, ProblemConfig, ScenarioBound, SolverSettings,
};
use crate::time::{epoch_seconds, parse_timestamp};

pub use crate::controller::HORIZON_MAX;

pub mod enums;
mod parameters;
mod variables;

pub use parameters::Parameters;
pub use variables::vr;
use variables::*;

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
    violation_weight: f64,
    plan_time_s: f64,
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
            plan_status: plan.status.code(),
            scenarios_used: report.scenarios_used as i32,
            support_scenarios: a.chance.support_scenarios as i32,
            epsilon_posterior: a.chance.epsilon_posterior,
            constraint_excess_m: a.chance.excess_m3 / area_m2,
            test_violation_frequency: a.test.map_or(f64::NAN, |t| t.frequency),
            test_violation_upper: a.test.map_or(f64::NAN, |t| t.upper_bound),
            test_time_s: a.test_time_s,
            external_min_level_m: a.external_min_level_m,
            violation_weight: a.chance.violation_weight,
            plan_time_s: self.plan_time_s,
        };
    }
}

/// The time of the controller's last plan: its clock's previous plan time (`time_s`, the
/// communication point, when that is within rounding of it).
fn report_plan_time(controller: &Controller, time_s: f64) -> f64 {
    let clock = controller.clock();
    let dt_s = controller.control_step_s();
    let last_s = clock.origin_s.unwrap_or(time_s) + (clock.plans.saturating_sub(1)) as f64 * dt_s;
    if crate::fmi::cosimulation::is_close(last_s, time_s) {
        time_s
    } else {
        last_s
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
    ensemble_m3s: Vec<f64>,
    /// `ensemble_weights[m]`.
    ensemble_weights: Vec<f64>,
    out: Outputs,
    controller: Option<Controller>,
    /// The experiment's stop time, as the importer gave it (the climatology leaves out the
    /// years up to it).
    stop_time_s: Option<f64>,
    /// The parameters and the experiment `controller` was built from, so initialization
    /// rebuilds it only when they change.
    built_for: Option<BuiltFor>,
    /// The inputs the outputs' first plan was made from.
    planned_for: Option<PlannedInputs>,
    /// Whether the interface the instance was made through leaves out the ensemble inputs
    /// (the FMI 2.0 ScenarioMPC: [`ENSEMBLE_VARIANT`]), so that strategy ensemble is refused.
    /// The interface's, not the state's: never serialized, set by the FMI layer on every new,
    /// reset and deserialized instance ([`FmuModel::set_variant_families`]).
    #[serde(skip)]
    ensemble_left_out: bool,
}

/// The FMI 2.0 variant with the ensemble inputs. FMI 2.0 has no arrays, so `ensemble[m,h]` and
/// `ensemble_weights[m]` are 2,450 ScalarVariables there, which importers that list or log
/// every variable at every step cannot handle: the FMI 2.0 `ScenarioMPC.fmu` leaves them out
/// (108 variables) and `ScenarioMPCEnsemble.fmu` has them, with the same value references.
pub const ENSEMBLE_VARIANT: Fmi2Variant = Fmi2Variant {
    model_identifier: "ScenarioMPCEnsemble",
    description: "Scenario-based MPC of a reservoir (Cestari, Castelletti and Formentin), Lake Como defaults; FMI 2.0 variant with the ensemble inputs of strategy ensemble",
    families: &["ensemble", "ensemble_weights"],
};

/// What a controller was built from besides the resources.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct BuiltFor {
    p: Parameters,
    start_time_s: f64,
    stop_time_s: Option<f64>,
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

    fn built_for(&self, start_time_s: f64) -> BuiltFor {
        BuiltFor {
            p: self.p.clone(),
            start_time_s,
            stop_time_s: self.stop_time_s,
        }
    }

    /// The controller from the parameters and the resources (the forecaster fitted on the
    /// record's window, the climatology of the record unless a table is given).
    fn build_controller(
        &mut self,
        start_time_s: f64,
        resources: &Resources,
        log: &mut dyn Log,
    ) -> Result<(), String> {
        self.controller = None;
        self.built_for = None;
        self.planned_for = None;
        let config = self.p.to_config().map_err(|e| e.to_string())?;
        if self.ensemble_left_out && config.strategy == Strategy::Ensemble {
            return Err(format!(
                "parameter strategy = {}: this FMI 2.0 {} has no ensemble inputs ({}[m,h] and \
                 {}[m] are left out, {} scalars, for importers that list or log every \
                 variable); run strategy {} through its FMI 2.0 variant {} \
                 ({}.fmu, the same controller with them) or the FMI 3.0 FMU ({}3.fmu)",
                Strategy::Ensemble.name(),
                Self::INFO.model_identifier,
                ENSEMBLE_VARIANT.families[0],
                ENSEMBLE_VARIANT.families[1],
                ENSEMBLE_VALUES + ENSEMBLE_MEMBERS_MAX,
                Strategy::Ensemble.name(),
                ENSEMBLE_VARIANT.model_identifier,
                ENSEMBLE_VARIANT.model_identifier,
                Self::INFO.model_identifier,
            ));
        }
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
        let table = if self.p.climatology_file.is_empty() {
            None
        } else {
            Some(Self::read_table(
                resources,
                "climatology_file",
                &self.p.climatology_file,
                "climatology",
            )?)
        };
        let from_record = table.is_none() && config.strategy == Strategy::DeterministicClimatology;
        // Resolved whatever the strategy, so that a name outside resources/ is refused even
        // where the file would not be read.
        let history_path = resources.file("history_file", &self.p.history_file)?;
        let record = if config.uses_forecaster() || from_record {
            Some(Self::read_history(resources, &self.p.history_file)?)
        } else {
            None
        };
        let climatology = match (table, &record) {
            (Some(table), _) => Some(table),
            (None, Some(record)) if from_record => {
                let simulated = SimulatedYears::of_experiment(
                    config.start_epoch_s,
                    start_time_s,
                    self.stop_time_s,
                )
                .map_err(|e| e.to_string())?;
                let climatology = record_climatology(record, &simulated)
                    .map_err(|e| format!("history_file {}: {e}", history_path.display()))?;
                log.event(&format!(
                    "climatology: the day-of-year mean of {} over {} ({} years; simulated: {})",
                    self.p.history_file,
                    climatology.years_label(),
                    climatology.years.len(),
                    simulated.label()
                ));
                Some(climatology.table)
            }
            _ => None,
        };
        let data = ControllerData {
            climatology,
            demand,
            history: record,
        };
        let (controller, start) = Controller::new(config, data).map_err(|e| match e {
            ControllerError::History(why) => format!("history {}: {why}", history_path.display()),
            other => other.to_string(),
        })?;
        if let Some(model) = controller.inflow_model() {
            self.out.refit_time_s = start.fit_time_s;
            let span = start.history_span_s.map_or(String::new(), |(first, last)| {
                format!(
                    " from {} to {}",
                    format_epoch_s(first),
                    format_epoch_s(last)
                )
            });
            log.event(&format!(
                "fitted the {} scenario model on {} of {}{span} in {:.3} s",
                model.model(),
                model.rows_description(),
                self.p.history_file,
                start.fit_time_s
            ));
        }
        self.controller = Some(controller);
        self.built_for = Some(self.built_for(start_time_s));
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
        // A demand or a climatological inflow is a flow: impossible values are refused here,
        // when Initialization Mode ends, not planned with.
        super::check_flows(parameter, &path, &values)?;
        DayOfYearTable::new(what, values).map_err(|e| e.to_string())
    }

    /// The training history named by `history_file`. A malformed line is reported by file and
    /// line with what was expected: the parser's own message quotes the line, and the file
    /// may be anything a careless parameter named.
    fn read_history(resources: &Resources, file: &str) -> Result<History, String> {
        let (path, text) = resources.read_text("history_file", file)?;
        let history = parse_history_csv(&text, &path).map_err(|e| match e {
            ForecastError::CsvLine { path, line, .. } => format!(
                "parameter history_file: {}, line {line}: expected `timestamp,value` (an \
                 ISO-8601 timestamp and a number, rows sorted by time, no duplicates)",
                path.display()
            ),
            other => format!("parameter history_file: {other}"),
        })?;
        super::check_flows("history_file", &path, history.values())?;
        Ok(history)
    }
}

impl FmuModel for ScenarioMpc {
    const INFO: ModelInfo = ModelInfo {
        model_identifier: "ScenarioMPC",
        description: "Scenario-based MPC of a reservoir (Cestari, Castelletti and Formentin), Lake Como defaults",
        default_step_s: k::CONTROL_STEP_S,
        default_stop_s: k::CONTROL_STEP_S * k::PAPER_CASE_HOURS as f64,
        // Any step: the controller plans on its own clock (see the module documentation).
        variable_step: true,
        fmi2_variant: Some(ENSEMBLE_VARIANT),
    };

    fn variables() -> &'static [Variable] {
        variable_table()
    }

    /// No output changes at a communication point without a doStep (the plan is made inside
    /// it), so none has direct feedthrough. In Initialization Mode every output comes from the
    /// first plan, which reads every input and parameter, apart from K, which only the
    /// settings the table marks as feeding it decide (`[K]` in [`parameters`]).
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
                initial: match v.name {
                    "scenarios_used" => Parameters::scenario_count_settings(),
                    // The experiment's start time, which is no variable.
                    "plan_time" => Vec::new(),
                    _ => knowns.clone(),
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
            stop_time_s: None,
            built_for: None,
            planned_for: None,
            ensemble_left_out: false,
        })
    }

    fn get_real(&self, vr: u32) -> f64 {
        if let Some(value) = self.p.get_real(vr) {
            return value;
        }
        let o = &self.out;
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
            vr::PLAN_TIME => o.plan_time_s,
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
        if self.p.set_real(vr, value) {
            return;
        }
        let slot = match vr {
            vr::LEVEL => &mut self.level_m,
            vr::INFLOW => &mut self.inflow_m3s,
            vr::DEMAND => &mut self.demand_m3s,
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
        if let Some(value) = self.p.get_integer(vr) {
            return value;
        }
        let o = &self.out;
        match vr {
            vr::SOLVER_ITERATIONS => o.solver_iterations,
            vr::PLAN_STATUS => o.plan_status,
            vr::SCENARIOS_USED => o.scenarios_used,
            vr::SUPPORT_SCENARIOS => o.support_scenarios,
            _ => 0,
        }
    }

    fn set_integer(&mut self, vr: u32, value: i32) {
        self.p.set_integer(vr, value);
    }

    fn get_boolean(&self, vr: u32) -> bool {
        self.p.get_boolean(vr).unwrap_or(false)
    }

    fn set_boolean(&mut self, vr: u32, value: bool) {
        self.p.set_boolean(vr, value);
    }

    fn get_string(&self, vr: u32) -> String {
        self.p.get_string(vr).unwrap_or_default()
    }

    fn set_string(&mut self, vr: u32, value: &str) {
        self.p.set_string(vr, value);
    }

    fn set_stop_time(&mut self, stop_time_s: Option<f64>) {
        self.stop_time_s = stop_time_s;
    }

    fn set_variant_families(&mut self, declared: bool) {
        self.ensemble_left_out = !declared;
    }

    /// The controller (rebuilt when a parameter or the experiment changed) and its first plan (made again when
    /// an input changed), recorded as the outputs.
    fn initial_outputs(
        &mut self,
        start_time_s: f64,
        resources: &Resources,
        log: &mut dyn Log,
    ) -> Result<(), String> {
        if self.controller.is_none()
            || self.built_for.as_ref() != Some(&self.built_for(start_time_s))
        {
            self.build_controller(start_time_s, resources, log)?;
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
                    self.p.ensemble_members,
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
        self.out.plan_time_s = start_time_s;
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
                    self.p.ensemble_members,
                    &self.ensemble_m3s,
                    &self.ensemble_weights,
                )),
            })
            .map_err(|e| e.to_string())?;
        let Some(report) = report else {
            // No plan time in the step: the decision and the plan's diagnostics hold, and the
            // step spent no time refitting, sampling, solving or checking.
            let o = &mut self.out;
            (
                o.solve_time_s,
                o.refit_time_s,
                o.sample_time_s,
                o.test_time_s,
            ) = (0.0, 0.0, 0.0, 0.0);
            return Ok(StepOutcome::Ok);
        };
        let plan_time_s = report_plan_time(controller, time_s);
        let day = controller.date_at(plan_time_s);
        self.out.record(&report, controller.config().lake.area_m2);
        self.out.plan_time_s = plan_time_s;
        let plan = report.plan;
        let reason = plan.fallback_reason.unwrap_or_default();
        Ok(match plan.status {
            PlanStatus::Optimal => StepOutcome::Ok,
            PlanStatus::Degraded => {
                log.warning(&format!(
                    "t = {plan_time_s} s ({day}): degraded plan from {}: {reason}",
                    plan.backend
                ));
                StepOutcome::Warning(format!("degraded plan: {reason}"))
            }
            PlanStatus::Fallback => StepOutcome::Warning(format!(
                "t = {plan_time_s} s ({day}): the solver failed ({reason}); applying the fallback plan ({:?})",
                plan.fallback_source
            )),
        })
    }

    fn check_restored(&self) -> Result<(), String> {
        let config = self.p.to_config().map_err(|e| e.to_string())?;
        if self.controller.is_none() {
            return Err("the controller of an initialized instance is missing".into());
        }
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
